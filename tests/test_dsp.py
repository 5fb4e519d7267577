import numpy as np
import pytest

from tirenet.sensing.dsp import process_run, welch_psd
from tirenet.sensing.rig import RunConditions, simulate_run

TOL_S = 0.3e-3  # stated edge tolerance (speeds >= 40 km/h)


@pytest.mark.parametrize("surface,kmh", [("smooth_asphalt", 40), ("regular_asphalt", 80),
                                         ("wet_asphalt", 120), ("gravel", 60)])
def test_edges_within_tolerance_of_truth(surface, kmh):
    run, tr = simulate_run(RunConditions(surface, kmh / 3.6), np.random.default_rng(1), n_rev=6)
    res = process_run(run.radial, run.circumferential, run.fs_hz, speed_mps=kmh / 3.6,
                      spectrogram=True)
    assert res.n_accepted >= 5  # all complete revolutions, gravel too (stone gaps merged)
    for est, true in ((res.leading_idx, tr.leading_idx), (res.trailing_idx, tr.trailing_idx)):
        err = np.array([np.min(np.abs(true - x)) for x in est]) / run.fs_hz
        assert err.max() < TOL_S
    assert np.median(res.contact_time_s) == pytest.approx(tr.contact_time_s, rel=0.05)
    assert res.spectrogram.shape == (res.n_accepted, 32, 16)
    assert np.all(np.isfinite(res.matrix()))


def test_corrupted_revolutions_are_counted():
    run, tr = simulate_run(RunConditions("regular_asphalt", 60 / 3.6), np.random.default_rng(2),
                           n_rev=10, nuisance=False)
    r = run.radial.astype(float).copy()
    c = run.circumferential.astype(float).copy()
    fs = run.fs_hz
    per = int(tr.rev_period_s * fs)
    te = tr.trailing_idx.astype(int)
    r[te[3] + per // 3: te[3] + per // 3 + int(0.004 * fs)] = 0.0      # spurious second dip
    r[te[6] - per // 4] = np.nan                                       # NaN in a revolution
    res = process_run(r, c, fs, speed_mps=60 / 3.6)
    assert res.rejected["edge_count"] >= 1
    assert res.rejected["nan"] == 1
    clean = process_run(run.radial, run.circumferential, fs, speed_mps=60 / 3.6)
    assert res.n_accepted <= clean.n_accepted - 2
    # wrong speed: contact lengths implausible
    bad = process_run(run.radial, run.circumferential, fs, speed_mps=0.5)
    assert bad.n_accepted == 0 and bad.rejected["contact_time"] > 0


def test_welch():
    fs = 25600.0
    t = np.arange(8192) / fs
    f, p = welch_psd(np.sin(2 * np.pi * 1000 * t), fs)
    assert abs(f[np.argmax(p)] - 1000) < 30


def test_cost_per_revolution():
    import time
    run, _ = simulate_run(RunConditions("regular_asphalt", 60 / 3.6), np.random.default_rng(0),
                          n_rev=10)
    process_run(run.radial, run.circumferential, run.fs_hz)
    t0 = time.perf_counter()
    res = process_run(run.radial, run.circumferential, run.fs_hz, spectrogram=True)
    per_rev = (time.perf_counter() - t0) / res.n_accepted
    assert per_rev < 0.02  # generous on a shared machine; typical ~2 ms


def test_merge_gaps_and_kinematic_fix():
    from tirenet.sensing.dsp import _kinematic_fix, _merge_gaps

    s, e = _merge_gaps(np.array([0, 12, 100]), np.array([10, 20, 110]), 5)
    assert s.tolist() == [0, 100] and e.tolist() == [20, 110]
    pos = 50.0 + 1000.0 * np.arange(6)
    pos[3] += 40.0                                  # a stone taken for the edge peak
    fixed, mask = _kinematic_fix(pos, 1000.0, 10.0)
    assert mask.tolist() == [False, False, False, True, False, False]
    assert fixed[3] == pytest.approx(3050.0)


def test_synchronous_average_removes_deformation_at_high_speed():
    # nominal tire, smooth road, 130 km/h: the deformation peaks dominate the raw window
    run, _ = simulate_run(RunConditions("smooth_asphalt", 130 / 3.6), np.random.default_rng(4),
                          n_rev=8, nuisance=False)
    kw = dict(speed_mps=130 / 3.6)
    raw = process_run(run.radial, run.circumferential, run.fs_hz, sync=False, **kw)
    syn = process_run(run.radial, run.circumferential, run.fs_hz, **kw)
    assert syn.levels["sync"].all() and not raw.levels["sync"].any()
    assert np.median(syn.levels["c_low_n"]) < 0.5 * np.median(raw.levels["c_low_n"])
    # the residual's high band: same order as the texture part alone (below the raw one)
    assert np.median(syn.levels["c_high_n"]) < np.median(raw.levels["c_high_n"])
    # spectrogram keeps its shape and meaning (raw circumferential signal)
    syn2 = process_run(run.radial, run.circumferential, run.fs_hz, spectrogram=True, **kw)
    assert syn2.spectrogram.shape == (syn2.n_accepted, 32, 16)
