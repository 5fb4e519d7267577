"""Summaries of a figure over report seeds: median, worst and a bootstrap 90 % interval.

Every stochastic figure in BENCHMARKS.md and the report is a distribution over the report
seeds (:mod:`tirenet.seeds`); :func:`summarize` reduces it the same way everywhere.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from tirenet.errors import InputError

__all__ = ["summarize", "BOOTSTRAP_RESAMPLES", "format_summary"]

BOOTSTRAP_RESAMPLES = 2000
"""Resamples of the percentile bootstrap of the median."""

_BOOTSTRAP_STREAM = 0xB007
"""Seed of the bootstrap's own generator: the interval of the same values is always the
same (it resamples results, it draws no experiment)."""


def summarize(values: Sequence[float] | np.ndarray, *, worse: Literal["high", "low"] = "high",
              level: float = 0.90) -> dict[str, float]:
    """Median, worst value and a bootstrap interval of the median.

    Parameters
    ----------
    values : sequence of float, shape (n,)
        One figure per seed (finite; n >= 1).
    worse : {"high", "low"}
        Which end is the worst case (``"high"`` for a stopping-distance ratio, ``"low"``
        for a success rate).
    level : float
        Coverage of the percentile-bootstrap interval of the median (0.90).

    Returns
    -------
    dict
        ``n``, ``median``, ``worst``, ``best``, ``ci_lo``, ``ci_hi`` (floats; the interval
        collapses to the value for ``n = 1``).
    """
    x = np.asarray(values, dtype=float).ravel()
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise InputError(f"summarize needs finite values, got {x!r}")
    if worse not in ("high", "low"):
        raise InputError(f"worse must be 'high' or 'low', got {worse!r}")
    if not 0.0 < level < 1.0:
        raise InputError(f"level must be in (0, 1), got {level!r}")
    med = float(np.median(x))
    if x.size > 1:
        rng = np.random.default_rng(_BOOTSTRAP_STREAM)
        idx = rng.integers(0, x.size, size=(BOOTSTRAP_RESAMPLES, x.size))
        meds = np.median(x[idx], axis=1)
        lo, hi = np.quantile(meds, [(1 - level) / 2, (1 + level) / 2])
    else:
        lo = hi = med
    worst = float(x.max() if worse == "high" else x.min())
    best = float(x.min() if worse == "high" else x.max())
    return {"n": int(x.size), "median": med, "worst": worst, "best": best,
            "ci_lo": float(lo), "ci_hi": float(hi)}


def format_summary(s: dict[str, float], fmt: str = ".3f") -> str:
    """``median [ci_lo, ci_hi] (worst w, n=n)`` for tables."""
    return (f"{s['median']:{fmt}} [{s['ci_lo']:{fmt}}, {s['ci_hi']:{fmt}}] "
            f"(worst {s['worst']:{fmt}}, n={s['n']})")
