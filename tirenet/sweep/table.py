"""The sweep table: one Parquet file, one row per cell, written as the cells finish.

Rows are streamed into a journal next to the table, ``TABLE.parquet.parts/``: every flush
writes one small Parquet file there (written to a temporary name, then renamed, so a file
in the journal is always complete). At the end of a sweep (and when it is interrupted) the
table and the journal are merged into ``TABLE.parquet`` (again through a temporary file and
an atomic rename) and the journal is removed. A sweep killed outright (``kill -9``, a lost
machine) leaves the journal; the next run of the same sweep reads the table *and* the
journal, so the cells finished before the kill are not run again.

A cell appears once: a later row of the same ``cell_id`` replaces an earlier one (a failed
cell that succeeds on a rerun).

Columns: ``cell_id``, ``bench``, the axis values, ``status`` (``"ok"`` or ``"failed"``),
``error`` (the exception of a failed cell after its retries, else null), ``attempts``, the
metrics (null in a failed row), ``checkpoint_sha256`` (the ``card_sha256`` of the checkpoint
a cell uses, else null), ``code_version`` (``git describe`` of the source tree, or
``tirenet <version>`` outside a git checkout), ``tirenet_version``, ``runtime_s``, ``node``
(the Ray node id, ``"local"`` in the serial runner) and ``finished_utc``.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from tirenet.errors import ConfigError

__all__ = ["SweepTable", "read_table_rows"]


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - the sweep extra installs it
        raise ConfigError("sweep tables need pyarrow: pip install 'tirenet[sweep]'") from exc
    return pa, pq


def _concat(tables: list[Any]) -> Any:
    pa, _ = _pa()
    return pa.concat_tables(tables, promote_options="permissive")


class SweepTable:
    """The Parquet table of a sweep and its journal.

    Parameters
    ----------
    path : str or Path
        The table (``.parquet``); its journal is ``<path>.parts/``.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.suffix != ".parquet":
            raise ConfigError(f"--out must be a .parquet file, got {str(self.path)!r}")
        if self.path.exists() and not self.path.is_file():
            raise ConfigError(f"--out {str(self.path)!r} exists and is not a file")
        self.parts = self.path.with_name(self.path.name + ".parts")

    def _part_files(self) -> list[Path]:
        return sorted(self.parts.glob("part-*.parquet")) if self.parts.is_dir() else []

    def _read_all(self) -> Any | None:
        """The table and the journal as one pyarrow table (later rows of a cell last)."""
        _, pq = _pa()
        tables = []
        if self.path.is_file():
            try:
                tables.append(pq.read_table(self.path))
            except Exception as exc:
                raise ConfigError(f"{self.path}: not a readable Parquet table ({exc})") from exc
        tables += [pq.read_table(p) for p in self._part_files()]
        return _concat(tables) if tables else None

    def rows(self) -> list[dict[str, Any]]:
        """Every row, one per cell (the last one recorded)."""
        t = self._read_all()
        if t is None:
            return []
        last: dict[str, dict[str, Any]] = {}
        for r in t.to_pylist():
            last.pop(r["cell_id"], None)
            last[r["cell_id"]] = r
        return list(last.values())

    def append(self, rows: Sequence[dict[str, Any]]) -> None:
        """Write ``rows`` to the journal as one complete Parquet file."""
        if not rows:
            return
        pa, pq = _pa()
        self.parts.mkdir(parents=True, exist_ok=True)
        n = len(self._part_files())
        final = self.parts / f"part-{n:06d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = final.with_name("." + final.name + ".tmp")
        pq.write_table(pa.Table.from_pylist(list(rows)), tmp)
        os.replace(tmp, final)

    def consolidate(self, order: Iterable[str] = ()) -> int:
        """Merge the table and its journal into the table file; returns the number of rows.

        Rows are sorted by ``order`` (cell ids; the sweep's cell order), unknown ones after.
        """
        pa, pq = _pa()
        rows = self.rows()
        if not rows and not self.path.exists():
            return 0
        rank = {cid: i for i, cid in enumerate(order)}
        rows.sort(key=lambda r: rank.get(r["cell_id"], len(rank)))
        t = self._read_all()
        assert t is not None
        by_id = {r["cell_id"]: r for r in rows}
        table = pa.Table.from_pylist([by_id[r["cell_id"]] for r in rows], schema=t.schema)
        tmp = self.path.with_name("." + self.path.name + ".tmp")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, tmp)
        os.replace(tmp, self.path)
        for p in self._part_files():
            p.unlink()
        for p in self.parts.glob(".*.tmp") if self.parts.is_dir() else ():
            p.unlink()
        if self.parts.is_dir() and not any(self.parts.iterdir()):
            self.parts.rmdir()
        return len(rows)


def read_table_rows(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a sweep table (with its journal, if a sweep was killed) as dicts."""
    return SweepTable(path).rows()
