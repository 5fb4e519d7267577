"""Writing bench results: one JSON writer for the CLI and the report; progress ticks."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

__all__ = ["write_json", "Progress", "ticks", "machine_load", "load_note"]

Progress = Callable[[Iterable], Iterable]
"""A progress wrapper of an iterable, e.g. ``lambda it: tqdm(it, desc="eval abs")``."""


def ticks(progress: Progress | None, total: int) -> Callable[[], None]:
    """A function to call once per finished case of a bench's (nested) loops.

    Parameters
    ----------
    progress : callable or None
        Wraps an iterable and reports as it is consumed (``tqdm``); None: silent.
    total : int
        Number of cases.

    Returns
    -------
    callable
        ``tick()``: one more case done (the bar shows ``done/total`` and closes at ``total``).
    """
    if progress is None:
        return lambda: None
    it = iter(progress(range(total)))
    next(it, None)                     # the bar starts at 0/total

    def tick() -> None:
        next(it, None)
    return tick


def machine_load() -> dict[str, float | int | None]:
    """The machine's load now: 1/5/15-minute load averages and the CPU count.

    Returns
    -------
    dict
        ``{"load_1min", "load_5min", "load_15min", "cpus"}``; the load averages are NaN
        where ``os.getloadavg`` does not exist (Windows), ``cpus`` None where unknown.
    """
    try:
        l1, l5, l15 = os.getloadavg()
    except (AttributeError, OSError):
        l1 = l5 = l15 = math.nan
    return {"load_1min": l1, "load_5min": l5, "load_15min": l15, "cpus": os.cpu_count()}


def load_note(load: dict[str, Any] | None = None) -> str:
    """``"load average 1.23 / 0.98 / 0.80 (1/5/15 min) on 2 CPUs"``, for beside a timing.

    Parameters
    ----------
    load : dict, optional
        A :func:`machine_load` result (default: measured now).

    Returns
    -------
    str
        The note; a load above the CPU count means the timing shared the cores.
    """
    ld = machine_load() if load is None else load
    cpus = ld.get("cpus")
    vals = [ld.get("load_1min"), ld.get("load_5min"), ld.get("load_15min")]
    if any(v is None or not math.isfinite(v) for v in vals):
        txt = "load average unknown"
    else:
        txt = f"load average {vals[0]:.2f} / {vals[1]:.2f} / {vals[2]:.2f} (1/5/15 min)"
    return f"{txt} on {cpus if cpus else 'an unknown number of'} CPUs"


def _json_default(o: Any) -> Any:
    return o.tolist() if hasattr(o, "tolist") else float(o)


def write_json(path: Path, res: dict, drop: tuple[str, ...] = ("traces", "trace")) -> None:
    """Write a result dict as JSON without its (large) traces, at any nesting depth.

    Parameters
    ----------
    path : pathlib.Path
        Output file.
    res : dict
        Result of a bench (numpy arrays and scalars are converted).
    drop : tuple of str
        Keys left out wherever they occur.
    """
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k not in drop}
        return x

    path.write_text(json.dumps(strip(res), indent=1, default=_json_default))
