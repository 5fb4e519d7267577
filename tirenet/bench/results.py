"""Writing bench results: one JSON writer for the CLI and the report; progress ticks."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

__all__ = ["write_json", "Progress", "ticks"]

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
