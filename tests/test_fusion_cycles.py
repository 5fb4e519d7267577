"""The fusion bench on random cycles: truth firewall and scoring."""

from pathlib import Path

import numpy as np
import pytest

from tirenet.bench.cycles import CycleEvent, CycleSegment, DriveCycle


def _short_cycle():
    return DriveCycle((
        CycleSegment("regular_asphalt", 9.0, 70.0, 1.1,
                     (CycleEvent("corner", 1.5, 1.6, 0.8, 0.8),)),
        CycleSegment("packed_snow", 8.0, 60.0, 0.9,
                     (CycleEvent("brake", 1.5, 0.3, 0.6, 0.7),)),
    ), "255/55R19", "test cycle")


def test_cycle_bench_firewall_truth_is_the_plants_and_scores_are_complete():
    """The estimators run with the truth strict (no read outside scoring); the truth per
    segment is the plant tire's peak times the segment's factor; every figure is there."""
    from tirenet.bench.fusion_cycles import estimate_cycle, score_cycle, simulate_cycle
    from tirenet.tire.tables import pure_slip_peak
    from tirenet.checkpoint import DEFAULT_SURFACE_CNN
    from tirenet.tire.surfaces import get_surface
    from tirenet.truth import reads_outside_scoring, scoring
    from tirenet.vehicle.plants import plant_for_seed
    from tirenet.vehicle.two_track import PlanarParams

    if not Path(DEFAULT_SURFACE_CNN).is_dir():
        pytest.skip("no shipped CNN checkpoint")
    p = plant_for_seed(1002)
    cyc = _short_cycle()
    reads_outside_scoring()
    meas, truth = simulate_cycle(DEFAULT_SURFACE_CNN, cyc, p, 1002)
    assert "mu_true" not in meas and "utilization" not in meas
    est = estimate_cycle(meas)
    assert reads_outside_scoring() == []
    res = score_cycle(est, truth, meas["t"])
    fz = float(p.planar_params(PlanarParams()).static_wheel_loads_n[0])
    with scoring():
        mu_seg = truth.mu_true_segments
    for k, sg in enumerate(cyc.segments):
        want = pure_slip_peak(p.tire_model(), fz, get_surface(sg.surface).mf_mu_scale * sg.mu_factor, "x")[1]
        assert mu_seg[k] == pytest.approx(want)
    assert mu_seg[1] < mu_seg[0] and res["lower_changes"] == 1
    f = res["scores"]["fused"]
    assert set(f) >= {"within_frac", "after_event_within", "coverage_2sigma", "lower_change_s", "rmse"}
    assert 0.0 <= f["coverage_2sigma"] <= 1.0 and len(f["lower_change_s"]) == 1
    assert res["segments_with_event_above_50"] >= 1 and 0.0 < res["after_event_share"] < 1.0
    assert np.all(np.isfinite(est["fused"])) and np.all(est["fused_sigma"] > 0)
    assert meas["rev_t"].size > 20


def test_lag_filter_is_a_first_order_lag():
    from tirenet.bench.fusion_cycles import lag_filter

    x = np.r_[np.zeros(10), np.ones(200)]
    y = lag_filter(x, 0.1, 0.01)
    assert y[9] == 0.0 and y[10 + 9] == pytest.approx(1 - np.exp(-1.0), abs=1e-9)   # 10 steps = tau
    assert np.array_equal(lag_filter(x, 0.0, 0.01), x)
