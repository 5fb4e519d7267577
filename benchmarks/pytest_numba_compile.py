"""A pytest plugin that records numba's compile events over a test run (top-level totals).

    NUMBA_CACHE_DIR=$(mktemp -d) PYTHONPATH=benchmarks python -m pytest -q -p pytest_numba_compile

writes ``numba_compile.json`` (or ``$NUMBA_COMPILE_OUT``): the seconds spent compiling each
top-level kernel in the test process (callees counted in their caller), to see which
kernels a cold suite pays for. Ray workers and subprocesses are not seen.
"""

from __future__ import annotations

import atexit
import json
import os
import time

from numba.core import event as ev

_stack: list[tuple[str, float]] = []
_top: dict[str, float] = {}


class _Listener(ev.Listener):
    def on_start(self, event):
        d = event.data.get("dispatcher")
        name = f"{d.py_func.__module__}.{d.py_func.__qualname__}" if d is not None else "?"
        _stack.append((name, time.perf_counter()))

    def on_end(self, event):
        name, t0 = _stack.pop()
        if not _stack:
            _top[name] = _top.get(name, 0.0) + time.perf_counter() - t0


ev.register("numba:compile", _Listener())


@atexit.register
def _dump() -> None:
    out = os.environ.get("NUMBA_COMPILE_OUT", "numba_compile.json")
    with open(out, "w", encoding="utf-8") as fh:
        json.dump({"total_s": sum(_top.values()),
                   "top_level_s": dict(sorted(_top.items(), key=lambda kv: -kv[1]))}, fh, indent=1)
