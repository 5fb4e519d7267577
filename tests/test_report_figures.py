"""The bar charts of the full report (17 ABS cases) pass the figure check.

The quick report's cases (a few) never crowded the x tick labels; the full run's 15 uniform
cases at three speeds and two jumps did (both charts, beside their legends), and the report
marked the ``abs`` and ``policies`` sections "figure check failed". The summaries here have
the cases, labels and groups of that run with made-up ratios (the layout does not read them).
"""

from __future__ import annotations

import numpy as np
import pytest

from tirenet.bench.figures import collect_figure_problems

SURFACES = ("dry_asphalt", "wet_asphalt", "gravel", "packed_snow", "ice")
FULL_CASES = ([f"{s} @{v}" for v in (60, 100, 130) for s in SURFACES]
              + ["dry_asphalt->packed_snow @100", "packed_snow->dry_asphalt @100"])


def _ratios(n: int, seed: int) -> np.ndarray:
    return 1.0 + np.random.default_rng(seed).uniform(0.0, 0.5, n)


@pytest.mark.parametrize("labels", [("bosch", "friction_aware/estimated", "friction_aware/oracle"),
                                    ("bosch", "friction_aware/none", "friction_aware/estimated",
                                     "friction_aware/oracle", "locked")])
def test_abs_bars_of_the_full_run_pass_the_check(tmp_path, labels):
    from tirenet.bench.abs_eval import plot_abs

    med = _ratios(len(FULL_CASES) * len(labels), 0)
    summ = {c: {lab: {"median": float(med[i * len(labels) + j]), "worst": float(med[i * len(labels) + j]) + 0.1}
                for j, lab in enumerate(labels)} for i, c in enumerate(FULL_CASES)}
    with collect_figure_problems() as problems:
        paths = plot_abs({"summary": summ}, tmp_path)
    assert [p.name for p in paths] == ["abs_stopping_distance.png"]
    assert problems == []


def test_policy_bars_of_the_full_run_pass_the_check(tmp_path):
    from tirenet.bench.policy_eval import GROUPS, plot_policy_eval

    m = _ratios(len(FULL_CASES) * len(GROUPS), 1)
    summ = {c: {g: {"ratio_mean": float(m[i * len(GROUPS) + j]), "ratio_std": 0.05}
                for j, g in enumerate(GROUPS)} for i, c in enumerate(FULL_CASES)}
    with collect_figure_problems() as problems:
        paths = plot_policy_eval({"summary": summ, "speeds_kmh": [60.0, 100.0, 130.0], "v0_kmh": 100.0}, tmp_path)
    assert [p.name for p in paths] == ["abs_policy_ratio.png"]
    assert problems == []


def test_widening_stops_at_its_bound_and_the_check_still_reports(tmp_path):
    import matplotlib.pyplot as plt

    from tirenet.bench.figures import save_figure, widen_for_xticklabels

    fig, ax = plt.subplots(figsize=(4.0, 3.0))
    ax.bar(np.arange(40), np.ones(40))
    ax.set_xticks(np.arange(40))
    ax.set_xticklabels([f"a long case label {k}" for k in range(40)])
    assert widen_for_xticklabels(fig, ax, max_width_in=6.0) == pytest.approx(6.0)
    with collect_figure_problems() as problems:
        save_figure(fig, tmp_path / "crowded.png", dpi=120)
    assert any("overlap" in p for p in problems)


def test_sweep_bars_of_the_esc_controllers_pass_the_check(tmp_path):
    from tirenet.sweep.cells import BENCHES
    from tirenet.sweep.figures import _plot_metric

    xs = list(BENCHES["esc"].axes["controller"].default())
    groups = {(x, "none"): {"kind": "number", "median": 1.0, "ci_lo": 0.9, "ci_hi": 1.1, "values": [1.0]} for x in xs}
    with collect_figure_problems() as problems:
        _plot_metric("ratio", "controller", groups, xs, ["none"], tmp_path / "sweep_ratio.png")
    assert problems == []
