"""Case loops of the benches and the report on the sweep engine.

:func:`map_cases` is the one way a bench (``tirenet eval abs | esc | cmbs``, the observer
bench) or ``tirenet reproduce --workers N`` runs its independent cases in parallel: one Ray
task per case (one CPU each) on the Ray instance of :func:`ray_session` (the session of
``tirenet sweep eval``'s engine, :mod:`tirenet.sweep.engine`), the results returned in the
order of the cases. The module sits outside :mod:`tirenet.sweep` (whose cells import the
benches) so that the benches can use it without an import circle.
Each case depends only on its own arguments (seed, plant, options), so the results are
identical to the serial loop (``tests/test_sweep_pool.py`` checks it bit for bit).

- ``workers=1``: the plain serial loop, in this process, as before (also inside a Ray
  worker or beside a Ray instance: 1 means serial).
- ``workers>1``: a local Ray instance with ``workers`` CPUs, started for the call and shut
  down after it, unless one is already initialised in this process (the report's, a test's,
  or the worker process of an enclosing Ray task: the cases then run as nested tasks on the
  same CPUs; Ray lends a task's CPU back while it waits for its nested tasks).
- Without Ray installed (the ``sweep`` extra), ``workers>1`` falls back to a process pool of
  the standard library (fork), with the same results; nothing else differs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from tirenet.errors import ConfigError, InputError

__all__ = ["map_cases", "check_workers", "ray_available", "in_ray", "ray_session"]

T = TypeVar("T")
R = TypeVar("R")

_OBJECT_STORE_BYTES = 256 * 1024 ** 2
"""Object store of a local Ray instance: the cells return small dicts."""


def _ray():
    try:
        import ray
    except ImportError as exc:
        raise ConfigError("sweeps on Ray need the 'sweep' extra: pip install 'tirenet[sweep]'") from exc
    return ray


@contextlib.contextmanager
def ray_session(address: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """Ray, initialised for the duration of the block (shut down after, if started here).

    Parameters
    ----------
    address : str, optional
        A running cluster (``"HOST:6379"``, ``"auto"``). None: a local instance on this
        machine with ``workers`` CPUs (all its cores when None).
    workers : int, optional
        CPUs of the local instance; ignored (the cluster's CPUs count) with ``address``.

    An instance already initialised in this process (a test's shared cluster, a user's
    own ``ray.init``) is used as it is and left running.
    """
    ray = _ray()
    if ray.is_initialized():
        yield ray
        return
    if address is None:
        # address="local": always a new instance, never a cluster that 'ray start' left on
        # this machine (ray.init() alone would join that one)
        ray.init(address="local", num_cpus=workers, include_dashboard=False, object_store_memory=_OBJECT_STORE_BYTES,
                 log_to_driver=False, configure_logging=False)
    else:
        try:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        except (ConnectionError, RuntimeError) as exc:
            raise ConfigError(f"--address {address!r}: no Ray cluster reachable there "
                              f"({' '.join(str(exc).split())[:200]})") from exc
    try:
        yield ray
    finally:
        ray.shutdown()


_REMOTE: dict[Any, Any] = {}
"""Ray remote wrappers of the case functions, made once per function and process."""


def check_workers(workers: Any, what: str = "workers") -> int:
    """``workers`` as an int >= 1, else :class:`~tirenet.errors.InputError` naming ``what``."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"{what} must be an integer >= 1, got {workers!r}")
    return int(workers)


def ray_available() -> bool:
    """True when Ray (the ``sweep`` extra) can be imported."""
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def in_ray() -> bool:
    """True when a Ray instance is initialised in this process (a driver or a Ray worker)."""
    import sys

    ray = sys.modules.get("ray")
    return bool(ray is not None and ray.is_initialized())


def _remote(ray: Any, fn: Callable[..., Any]) -> Any:
    key = (fn, id(ray))
    if key not in _REMOTE:
        _REMOTE[key] = ray.remote(num_cpus=1, max_retries=0)(fn)
    return _REMOTE[key]


def _ray_map(ray: Any, fn: Callable[[T], R], items: Sequence[T], tick: Callable[[], None]) -> list[R]:
    task = _remote(ray, fn)
    refs = [task.remote(x) for x in items]
    index = {r: k for k, r in enumerate(refs)}
    out: list[Any] = [None] * len(refs)
    pending = list(refs)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    out[index[ref]] = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:    # the case's own exception, as serially
                    cause = getattr(exc, "cause", None)
                    if isinstance(cause, BaseException):
                        raise cause from None
                    raise
                tick()
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
    return out


def map_cases(fn: Callable[[T], R], items: Sequence[T], *, workers: int = 1,
              tick: Callable[[], None] | None = None) -> list[R]:
    """``[fn(x) for x in items]``, serially or as Ray tasks; results in the order of ``items``.

    Parameters
    ----------
    fn : callable
        A module-level function of one argument (pickled by reference into the workers).
    items : sequence
        The cases (picklable).
    workers : int
        1: the serial loop in this process; > 1: that many Ray workers (CPUs) of a local
        instance started for the call, or the workers of the instance already initialised
        in this process (its CPUs count, not ``workers``).
    tick : callable, optional
        Called once per finished case (a progress bar).

    Returns
    -------
    list
        ``fn(x)`` per item, in order. A case's exception is raised as in the serial loop
        (the first one to finish failing; the other cases are cancelled).
    """
    workers = check_workers(workers)
    tick = tick or (lambda: None)
    items = list(items)
    if len(items) <= 1 or workers == 1:
        out = []
        for x in items:
            out.append(fn(x))
            tick()
        return out
    if in_ray():
        import ray

        return _ray_map(ray, fn, items, tick)
    if ray_available():
        with ray_session(None, workers) as ray:
            return _ray_map(ray, fn, items, tick)
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    res = []
    with ProcessPoolExecutor(max_workers=min(workers, os.cpu_count() or 1),
                             mp_context=get_context("fork")) as pool:
        for r in pool.map(fn, items):
            res.append(r)
            tick()
    return res
