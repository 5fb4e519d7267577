"""The truth firewall: a simulator's truth, readable only by scoring.

design.md ("Truth, plants and seeds")::

    simulator(plant, seed) -> (measurements, truth)      truth: read only by scoring

A simulator (an env, a bench's drive) keeps what estimators must not see (the true
speed, the true friction, the plant it drives, true slips and forces) in a :class:`Truth`
record. Reading a field raises :class:`TruthAccessError` unless the read happens inside
:func:`scoring` (rewards, ``info``, termination on true quantities, bench scores), so an
estimator or controller that reaches for the truth fails loudly instead of looking good.
Tests run every "estimated" mode with the firewall in place and count the reads outside
scoring (:func:`reads_outside_scoring`).

The simulator writes its truth with :meth:`Truth.update` (always allowed: writing is the
simulator's job) and its own physics keeps its state where it likes (numba arrays); the
record is what leaves the simulator.

Example
-------
>>> t = Truth(speed_mps=27.8)
>>> with scoring():
...     t.speed_mps
27.8
"""

from __future__ import annotations

import contextvars
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["Truth", "TruthAccessError", "scoring", "in_scoring", "reads_outside_scoring"]

_SCORING: contextvars.ContextVar[int] = contextvars.ContextVar("tirenet_scoring", default=0)


class TruthAccessError(RuntimeError):
    """A simulator's truth was read outside :func:`scoring`."""


@contextmanager
def scoring() -> Iterator[None]:
    """Allow reading :class:`Truth` records inside the ``with`` block (nests)."""
    token = _SCORING.set(_SCORING.get() + 1)
    try:
        yield
    finally:
        _SCORING.reset(token)


def in_scoring() -> bool:
    """True inside :func:`scoring`."""
    return _SCORING.get() > 0


class Truth:
    """A read-guarded record of a simulator's truth.

    Parameters
    ----------
    owner : str
        Who holds it (for the error message), e.g. ``"ABSEnv"``.
    **values
        Initial fields.

    Notes
    -----
    Reading a field outside :func:`scoring` raises :class:`TruthAccessError` (and is
    counted, see :func:`reads_outside_scoring`); :meth:`update` and :meth:`fields` are
    always allowed. ``strict=False`` (tests that want to *count* reads without stopping
    an episode) records the read and returns the value.
    """

    __slots__ = ("_owner", "_values", "_strict")

    def __init__(self, owner: str, /, **values: Any) -> None:
        object.__setattr__(self, "_owner", owner)
        object.__setattr__(self, "_values", dict(values))
        object.__setattr__(self, "_strict", True)

    def update(self, **values: Any) -> None:
        """Write fields (the simulator's side; always allowed)."""
        self._values.update(values)

    def fields(self) -> tuple[str, ...]:
        """The names of the fields (not their values)."""
        return tuple(self._values)

    def set_strict(self, strict: bool) -> None:
        """Raise on a read outside scoring (True, default) or only count it (False)."""
        object.__setattr__(self, "_strict", bool(strict))

    def __getattr__(self, name: str) -> Any:
        values = object.__getattribute__(self, "_values")
        if name not in values:
            raise AttributeError(f"{object.__getattribute__(self, '_owner')} truth has no "
                                 f"field {name!r}")
        if not in_scoring():
            _OUTSIDE.append((object.__getattribute__(self, "_owner"), name))
            if object.__getattribute__(self, "_strict"):
                raise TruthAccessError(
                    f"{object.__getattribute__(self, '_owner')} truth {name!r} read outside "
                    "scoring: estimators and controllers see measurements only "
                    "(tirenet.truth)")
        return values[name]

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("write truth with Truth.update(...)")

    def __repr__(self) -> str:
        return f"Truth({self._owner}: {', '.join(self._values)})"


_OUTSIDE: list[tuple[str, str]] = []


def reads_outside_scoring(clear: bool = True) -> list[tuple[str, str]]:
    """The ``(owner, field)`` reads outside scoring since the last call (then cleared)."""
    out = list(_OUTSIDE)
    if clear:
        _OUTSIDE.clear()
    return out
