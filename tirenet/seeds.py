"""Tuning seeds and report seeds, declared once (design.md, "Truth, plants and seeds").

Every random draw in tirenet takes a :class:`numpy.random.Generator`; the integers here
seed them.

- **Tuning seeds** (:data:`TUNING_SEEDS`): every seed the project used before this module
  existed, and every seed a design choice (a threshold, a gain, a network size) may be
  made on from now on. The benches' historical defaults (0-4), the training seeds of the
  shipped policies (0-2) and the classifier bench's held-out rig draws (``10_000`` and
  up) were all used while the code was tuned, so none of them is a report seed.
- **Report seeds** (:data:`REPORT_SEEDS`): the seeds of every figure in BENCHMARKS.md and
  the report from the commit that introduced this module on. They are disjoint from
  every seed used before (checked by :func:`check_report_seeds` and a test) and are never
  changed afterwards: a result that is not good enough on them is reported as it is, not
  moved to other seeds. There are 20 (the minimum for a stochastic case).

The plant population (:mod:`tirenet.vehicle.plants`) draws a case's plant from a report
seed through its own stream (:data:`PLANT_STREAM`), so the plant and the sensor noise of
one seed are independent draws.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Final

from tirenet.errors import InputError

__all__ = ["TUNING_SEEDS", "REPORT_SEEDS", "USED_BEFORE", "PLANT_STREAM", "check_report_seeds",
           "report_seeds"]

TUNING_SEEDS: Final[tuple[int, ...]] = tuple(range(100))
"""Seeds design choices are made on: 0-99 (the benches' defaults 0-4 and the training
seeds 0-2 among them)."""

USED_BEFORE: Final[tuple[range, ...]] = (range(0, 100), range(10_000, 10_200), range(12_345, 12_346))
"""Seed ranges used before the report seeds were declared (the tuning seeds, the
classifier bench's rig draws ``10_000 + k`` and ``+99``, ``train.policy``'s evaluation
seed 12345); no report seed may lie in them."""

REPORT_SEEDS: Final[tuple[int, ...]] = tuple(range(1000, 1020))
"""The 20 report seeds, 1000-1019. Never change them."""

PLANT_STREAM: Final[int] = 0x91A7
"""Second entry of ``numpy.random.default_rng([seed, PLANT_STREAM])``: the plant draw of
a seed, independent of the sensor-noise stream ``default_rng(seed)``."""


def check_report_seeds(seeds: Iterable[int]) -> tuple[int, ...]:
    """The seeds as a tuple, after checking that none was used for design.

    Raises
    ------
    InputError
        If a seed is not an integer >= 0 or lies in :data:`USED_BEFORE`.
    """
    out = []
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise InputError(f"a seed must be an integer >= 0, got {s!r}")
        if any(s in r for r in USED_BEFORE):
            raise InputError(f"seed {s} was used for design (tirenet.seeds.USED_BEFORE); "
                             f"report figures use tirenet.seeds.REPORT_SEEDS")
        out.append(int(s))
    return tuple(out)


def report_seeds(n: int | None = None) -> tuple[int, ...]:
    """The first ``n`` report seeds (all 20 by default).

    Fewer than 20 is for smoke runs (``--quick``) only, never a reported figure.
    """
    if n is None:
        return REPORT_SEEDS
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= len(REPORT_SEEDS):
        raise InputError(f"n must be an integer in 1..{len(REPORT_SEEDS)}, got {n!r}")
    return REPORT_SEEDS[:n]
