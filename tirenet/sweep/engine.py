"""The sweep engine: cells as Ray tasks (or in this process), rows into the sweep table.

:func:`ray_session` starts Ray on this machine (``num_cpus`` = ``workers``) or joins a
cluster (``address``); :func:`run_eval_sweep` runs the cells of an
:class:`~tirenet.sweep.config.EvalSweep` that the table does not hold yet, as Ray tasks of a
batch of cells each (one CPU each; :func:`cell_batches`: one group's seeds together, a whole
group per task when the matrix has enough groups, else even splits), retries a failed cell
``retries`` times (an exception inside the task; Ray's task retries when a worker process or
node dies) and then records it with its error, so one bad cell never ends the sweep.
Rows are flushed to the table's journal every ``flush_s`` seconds (and every
``flush_rows`` rows) and merged into the table at the end (:mod:`tirenet.sweep.table`).

``serial=True`` runs the same cells through the same function in this process, without Ray
(the reference of the identity test and of ``benchmarks/bench_sweep.py``).
"""

from __future__ import annotations

import datetime as _dt
import subprocess
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tirenet.errors import ConfigError, InputError
from tirenet.parallel import ray_session
from tirenet.sweep.cells import cell_checkpoint, run_cell
from tirenet.sweep.config import EvalSweep, cell_id
from tirenet.sweep.table import SweepTable

__all__ = ["ray_session", "run_eval_sweep", "SweepSummary", "code_version", "cell_row", "attempt_cell",
           "attempt_cells", "cell_batches"]

def code_version() -> str:
    """``git describe --always --dirty --tags`` of the source tree, else ``tirenet <version>``."""
    import tirenet

    root = Path(tirenet.__file__).resolve().parents[1]
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--tags"], cwd=root,
                             capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        if out:
            return out
    except (OSError, subprocess.SubprocessError):
        pass
    return f"tirenet {tirenet.__version__}"


def _node() -> str:
    try:
        import ray

        if ray.is_initialized():
            return str(ray.get_runtime_context().get_node_id())
    except ImportError:  # pragma: no cover
        pass
    return "local"


def cell_row(bench: str, cell: dict[str, Any], options: dict[str, Any], meta: dict[str, Any]) -> dict[str, Any]:
    """The table row of a cell that succeeds (raises what the cell raises).

    ``meta`` holds ``code_version`` and ``tirenet_version`` (the driver's, fixed per sweep).
    """
    t0 = time.perf_counter()
    metrics = run_cell(bench, cell, options)
    clash = sorted(set(metrics) & (set(cell) | set(meta) | {"cell_id", "status", "error"}))
    if clash:
        raise InputError(f"bench {bench!r} returned metrics named like columns: {clash}")
    return {"cell_id": cell_id(bench, cell, options), "bench": bench, **cell, "status": "ok", "error": None,
            **metrics, "checkpoint_sha256": cell_checkpoint(bench, cell, options), **meta,
            "runtime_s": time.perf_counter() - t0, "node": _node(),
            "finished_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}


def _failed_row(bench: str, cell: dict[str, Any], options: dict[str, Any], meta: dict[str, Any],
                error: str, attempts: int) -> dict[str, Any]:
    return {"cell_id": cell_id(bench, cell, options), "bench": bench, **cell, "status": "failed",
            "error": error[-2000:], "attempts": attempts, **meta,
            "finished_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


@dataclass
class SweepSummary:
    """What a sweep did: ``n_cells`` in the matrix, ``n_skipped`` already in the table,
    ``n_ok`` and ``n_failed`` run now, ``n_rows`` in the table, ``path``, ``wall_s``."""

    n_cells: int
    n_skipped: int
    n_ok: int
    n_failed: int
    n_rows: int
    path: Path
    wall_s: float


def run_eval_sweep(sweep: EvalSweep, out: str | Path, *, address: str | None = None,
                   workers: int | None = None, serial: bool = False, progress: bool = True,
                   flush_s: float = 5.0, flush_rows: int = 64, allow_mixed_versions: bool = False,
                   on_row: Callable[[dict[str, Any]], None] | None = None) -> SweepSummary:
    """Run the cells of ``sweep`` that the table ``out`` lacks; returns a :class:`SweepSummary`.

    Parameters
    ----------
    sweep : EvalSweep
        The matrix (:func:`tirenet.sweep.config.load_eval_sweep`).
    out : str or Path
        The Parquet table; created, or resumed: its ``ok`` cells are skipped, its
        ``failed`` ones run again (and their rows replaced).
    address, workers : see :func:`ray_session`. With ``address``, ``workers`` caps the cells
        in flight (default: twice the cluster's CPUs).
    serial : bool
        Run in this process without Ray (same cells, same function, same rows).
    progress : bool
        A tqdm bar on stderr: cells done, failed, ETA.
    flush_s, flush_rows : float, int
        Journal flush interval and row count.
    allow_mixed_versions : bool
        Resume a table whose rows came from another code version (refused by default: a
        table is one code version's numbers).
    on_row : callable, optional
        Called with every row recorded (tests interrupt a sweep from it).
    """
    from tqdm.auto import tqdm

    import tirenet

    t_start = time.perf_counter()
    table = SweepTable(out)
    cells = sweep.cells()
    ids = [cell_id(sweep.bench, c, sweep.options) for c in cells]
    meta = {"code_version": code_version(), "tirenet_version": tirenet.__version__}
    existing = table.rows()
    if existing and not allow_mixed_versions:
        other = sorted({r.get("code_version") for r in existing} - {meta["code_version"]}, key=str)
        if other:
            raise ConfigError(f"{table.path} holds rows of code version {other[0]!r}, this is "
                              f"{meta['code_version']!r}: write a new table or pass --allow-mixed-versions")
    done = {r["cell_id"] for r in existing if r.get("status") == "ok"}
    todo = [(i, c) for i, c in zip(ids, cells) if i not in done]
    n_ok = n_failed = 0
    pending_rows: list[dict[str, Any]] = []
    last_flush = time.monotonic()

    bar = tqdm(total=len(todo), desc=f"sweep {sweep.name}", unit="cell", file=sys.stderr,
               disable=not progress, dynamic_ncols=True)
    if len(todo) < len(cells):
        bar.write(f"{len(cells) - len(todo)} of {len(cells)} cells already in {table.path}", file=sys.stderr)

    def record(row: dict[str, Any]) -> None:
        nonlocal n_ok, n_failed, last_flush
        if row["status"] == "ok":
            n_ok += 1
        else:
            n_failed += 1
            bar.write(f"cell failed: {row['cell_id']} {({k: row[k] for k in sweep.axes})}: {row['error'][:300]}",
                      file=sys.stderr)
        pending_rows.append(row)
        bar.update(1)
        bar.set_postfix(ok=n_ok, failed=n_failed, refresh=False)
        if len(pending_rows) >= flush_rows or time.monotonic() - last_flush >= flush_s:
            table.append(pending_rows)
            pending_rows.clear()
            last_flush = time.monotonic()
        if on_row is not None:
            on_row(row)

    try:
        if serial:
            _run_serial(sweep, todo, meta, record)
        else:
            _run_ray(sweep, todo, meta, record, address, workers)
    finally:
        table.append(pending_rows)
        pending_rows.clear()
        bar.close()
        n_rows = table.consolidate(ids)
    return SweepSummary(n_cells=len(cells), n_skipped=len(cells) - len(todo), n_ok=n_ok, n_failed=n_failed,
                        n_rows=n_rows, path=table.path, wall_s=time.perf_counter() - t_start)


def attempt_cell(bench: str, cell: dict[str, Any], options: dict[str, Any], meta: dict[str, Any],
                 retries: int) -> dict[str, Any]:
    """The row of a cell after up to ``1 + retries`` attempts: ``ok``, or ``failed`` with the
    last exception and its traceback's last frames. Never raises an ``Exception``."""
    err = ""
    for attempt in range(retries + 1):
        try:
            row = cell_row(bench, cell, options, meta)
            row["attempts"] = attempt + 1
            return row
        except Exception as exc:  # a cell's failure is recorded, never the sweep's end
            err = _describe(exc) + "\n" + traceback.format_exc(limit=-3)
    return _failed_row(bench, cell, options, meta, err, retries + 1)


def attempt_cells(bench: str, cells: list[dict[str, Any]], options: dict[str, Any], meta: dict[str, Any],
                  retries: int) -> list[dict[str, Any]]:
    """The rows of ``cells``, one :func:`attempt_cell` each, in order (one Ray task: a batch)."""
    return [attempt_cell(bench, c, options, meta, retries) for c in cells]


MAX_CELLS_PER_TASK = 16
"""Batch size when a matrix has too few cell groups to keep the CPUs busy one group per task
(ours: 16 ABS stops are about 2 s, short enough for the progress bar and the tail, long
enough that Ray's per-task cost is small beside it)."""

MAX_GROUP_PER_TASK = 64
"""Largest cell group that runs as one Ray task when the matrix has enough groups (beyond it
the group is split evenly)."""

TASKS_PER_CPU = 8
"""Tasks per CPU that :func:`cell_batches` aims for: enough for the last ones to even out
the workers' finishing times."""


def _split_evenly(group: list[dict[str, Any]], cap: int) -> list[list[dict[str, Any]]]:
    """``group`` in ``ceil(len / cap)`` consecutive batches whose sizes differ by one at most."""
    k = -(-len(group) // max(cap, 1))
    q, r = divmod(len(group), k)
    out, i = [], 0
    for j in range(k):
        n = q + (1 if j < r else 0)
        out.append(group[i:i + n])
        i += n
    return out


def cell_batches(todo: list[tuple[str, dict[str, Any]]], cpus: int,
                 per_task: int | None = None) -> list[list[dict[str, Any]]]:
    """The cells of ``todo`` in batches, one Ray task each.

    Cells that differ only in ``seed`` (one group: the same env and controller) go together,
    in the order of their first cell, so that a worker reuses the group's env as
    :func:`run_abs_eval <tirenet.bench.abs_eval.run_abs_eval>` does. With at least
    :data:`TASKS_PER_CPU` groups per CPU, a group is one task (up to
    :data:`MAX_GROUP_PER_TASK` cells): it builds its env once, as the serial bench does (a
    group split over two workers builds it twice). With fewer groups, or with ``per_task``,
    a group is split evenly into batches of at most ``per_task`` cells (default: enough for
    :data:`TASKS_PER_CPU` per CPU, at most :data:`MAX_CELLS_PER_TASK`). The results do not
    depend on the batching: each cell's row is computed from its own axis values alone.
    """
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for _, cell in todo:
        key = tuple(sorted((k, repr(v)) for k, v in cell.items() if k != "seed"))
        groups.setdefault(key, []).append(cell)
    if per_task is None:
        if len(groups) >= TASKS_PER_CPU * max(cpus, 1):
            per_task = MAX_GROUP_PER_TASK
        else:
            per_task = max(1, min(MAX_CELLS_PER_TASK, len(todo) // (TASKS_PER_CPU * max(cpus, 1))))
    return [b for g in groups.values() for b in _split_evenly(g, per_task)]


def _run_serial(sweep: EvalSweep, todo, meta, record) -> None:
    for _, cell in todo:
        record(attempt_cell(sweep.bench, cell, sweep.options, meta, sweep.retries))


def _run_ray(sweep: EvalSweep, todo, meta, record, address: str | None, workers: int | None) -> None:
    with ray_session(address, workers) as ray:
        # exceptions are retried inside the task (attempt_cell); Ray retries the task when its
        # worker process or node dies (a crash, out of memory, a lost node)
        task = ray.remote(num_cpus=1, max_retries=sweep.retries)(attempt_cells)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        window = max(2, 2 * cpus if (address is None or workers is None) else workers)
        it = iter(cell_batches(todo, cpus))
        inflight: dict[Any, list[dict[str, Any]]] = {}

        def submit() -> None:
            if len(inflight) >= window:
                return
            for batch in it:
                inflight[task.remote(sweep.bench, batch, sweep.options, meta, sweep.retries)] = batch
                if len(inflight) >= window:
                    return

        try:
            submit()
            while inflight:
                ready, _ = ray.wait(list(inflight), num_returns=1)
                for ref in ready:
                    batch = inflight.pop(ref)
                    try:
                        rows = ray.get(ref)
                    except ray.exceptions.RayError as exc:   # the worker or node lost, retries spent
                        rows = [_failed_row(sweep.bench, cell, sweep.options, meta, _describe(exc),
                                            sweep.retries + 1) for cell in batch]
                    for row in rows:
                        record(row)
                submit()
        finally:
            for ref in inflight:
                ray.cancel(ref, force=True)
