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
    res = process_run(run.radial, run.circumferential, run.fs_hz, speed_mps=60 / 3.6, spectrogram=True)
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


def _with_spatial_line(kmh, n_cpm, rel_amp, seed=7):
    """A nominal run on ice (little texture) plus a pure road-fixed line of wavenumber
    ``n_cpm`` [cycles/m]: acceleration ``rel_amp * a_c * sin(2 pi n v t)`` (kinematic: a
    road profile seen at speed v gives accelerations ~ v^2 ~ a_c)."""
    v = kmh / 3.6
    run, tr = simulate_run(RunConditions("ice", v), np.random.default_rng(seed), n_rev=6,
                           nuisance=False)
    t = np.arange(run.circumferential.size) / run.fs_hz
    line = rel_amp * tr.centripetal_mps2 * np.sin(2 * np.pi * n_cpm * v * t)
    return run, run.circumferential + line, v


@pytest.mark.parametrize("n_cpm", [45.0, 120.0])
def test_distance_spectrogram_puts_a_spatial_line_in_one_bin_at_every_speed(n_cpm):
    from tirenet.sensing.dsp import wavenumbers_cpm

    peaks, levels, peaks_t = [], [], []
    for kmh in (40.0, 120.0):
        run, circ, v = _with_spatial_line(kmh, n_cpm, 0.05)
        kw = dict(speed_mps=v, spectrogram=True, spectrogram_source="raw")
        line = process_run(run.radial, circ, run.fs_hz, **kw)
        base = process_run(run.radial, run.circumferential, run.fs_hz, **kw)
        diff = np.mean(10 ** line.spectrogram, axis=(0, 2)) - np.mean(10 ** base.spectrogram, axis=(0, 2))
        peaks.append(int(np.argmax(diff)))
        # spectrogram of a / a_c on the distance axis: the same power at both speeds
        k = peaks[-1]
        levels.append(np.median(line.spectrogram[:, k, :]) - 2 * np.log10(np.median(line.centripetal_mps2)))
        tline = process_run(run.radial, circ, run.fs_hz, spectrogram_domain="time", **kw)
        tbase = process_run(run.radial, run.circumferential, run.fs_hz, spectrogram_domain="time", **kw)
        peaks_t.append(int(np.argmax(np.mean(10 ** tline.spectrogram, axis=(0, 2))
                                     - np.mean(10 ** tbase.spectrogram, axis=(0, 2)))))
    n = wavenumbers_cpm()
    assert peaks[0] == peaks[1] == int(np.argmin(np.abs(n - n_cpm)))
    assert abs(levels[0] - levels[1]) < 0.1          # log10 power: within 25 %
    assert peaks_t[0] != peaks_t[1]                   # on the time axis the line moves with v


def test_distance_spectrogram_errors():
    from tirenet.sensing.dsp import distance_spectrogram

    run, _ = simulate_run(RunConditions("regular_asphalt", 60 / 3.6), np.random.default_rng(0), n_rev=4)
    with pytest.raises(ValueError, match="speed_mps"):
        process_run(run.radial, run.circumferential, run.fs_hz, spectrogram=True)
    ok = process_run(run.radial, run.circumferential, run.fs_hz, radius_m=0.316, spectrogram=True)
    assert ok.spectrogram.shape == (ok.n_accepted, 32, 16)
    with pytest.raises(ValueError, match="spectrogram_domain"):
        process_run(run.radial, run.circumferential, run.fs_hz, speed_mps=16.7, spectrogram=True,
                    spectrogram_domain="order")
    seg = np.zeros((2, 4000))
    with pytest.raises(ValueError, match="Nyquist"):  # 240 cycles/m at 60 m/s is 14.4 kHz
        distance_spectrogram(seg, np.full(2, 3000.0), np.full(2, 0.1), 25600.0, travel_m=6.0)
    with pytest.raises(ValueError, match="must be > 0"):
        distance_spectrogram(seg, np.full(2, 3000.0), np.full(2, 0.1), 25600.0, travel_m=0.0)


def test_noise_floor_compensation_removes_white_noise_and_keeps_the_texture():
    """``floor_deg``: a floor measured in the quiet part of the revolution is subtracted:
    white noise alone goes to the kept fraction of the floor, and a band-limited pattern
    confined to the spectrogram's region keeps its power above the floor."""
    from tirenet.sensing.dsp import FLOOR_KEEP, NOISE_FLOOR_DEG, distance_spectrogram

    rng = np.random.default_rng(0)
    fs, t_rev, travel = 25600.0, 0.1, 2.0          # 20 m/s, 2 m per revolution
    L = int(t_rev * fs)
    te = np.full(12, 0.55 * L)
    noise = rng.normal(0.0, 1.0, (12, L))
    kw = dict(travel_m=travel, floor_deg=NOISE_FLOOR_DEG)
    plain = 10 ** distance_spectrogram(noise, te, np.full(12, t_rev), fs, travel_m=travel)
    comp = 10 ** distance_spectrogram(noise, te, np.full(12, t_rev), fs, **kw)
    # white noise: the compensated power is at most the kept fraction of the floor
    # for most cells (the rest are the noise's own fluctuations above its mean)
    assert np.median(comp / plain.mean(axis=(0, 2))[None, :, None]) <= 1.5 * FLOOR_KEEP
    # a 100 cycles/m line in the pre-trailing region only: the noise's share of its bin
    # (as much as the line's own power there) is mostly taken out; the clipped noise
    # cells keep a bias of about 0.4 floor
    from tirenet.sensing.dsp import wavenumbers_cpm
    s = np.arange(L) / L * travel
    region = (np.arange(L) > te[0] - 0.1 * L) & (np.arange(L) < te[0] + 0.02 * L)
    line = np.tile(np.where(region, 0.3 * np.sin(2 * np.pi * 100.0 * s), 0.0), (12, 1))
    ref = 10 ** distance_spectrogram(line, te, np.full(12, t_rev), fs, travel_m=travel)
    k = int(np.argmax(ref.mean(axis=(0, 2))))
    assert abs(wavenumbers_cpm()[k] - 100.0) < 10.0
    raw = 10 ** distance_spectrogram(noise + line, te, np.full(12, t_rev), fs, travel_m=travel)
    both = 10 ** distance_spectrogram(noise + line, te, np.full(12, t_rev), fs, **kw)
    assert np.mean(raw[:, k]) / np.mean(ref[:, k]) > 1.7
    assert 0.8 < np.mean(both[:, k]) / np.mean(ref[:, k]) < 1.4
    with pytest.raises(ValueError, match="distance"):
        process_run(np.zeros(1000), np.zeros(1000), fs, spectrogram=True,
                    spectrogram_domain="time", spec_noise_floor=True)


def test_pre_leading_window_sees_the_water_wedge():
    # the water wedge in front of the patch (rig model, after Hanatsuka et al. 2013) shows
    # in the pre-leading window more than in the pre-trailing one
    def med(surface, key):
        vals = []
        for s in range(3):
            run, _ = simulate_run(RunConditions(surface, 60 / 3.6), np.random.default_rng(s), n_rev=6)
            vals.append(np.median(process_run(run.radial, run.circumferential, run.fs_hz,
                                              speed_mps=60 / 3.6).levels[key]))
        return np.median(vals)

    rise_lead = med("wet_asphalt", "c_top_lead_n") / med("regular_asphalt", "c_top_lead_n")
    rise_pre = med("wet_asphalt", "c_top_n") / med("regular_asphalt", "c_top_n")
    assert rise_lead > rise_pre > 0


def test_level_noise_floor_takes_added_sensor_noise_out_of_the_band_levels():
    """``level_noise_floor``: on a slow smooth-asphalt run, where the sensor noise is a large
    part of the high band, extra white noise raises the plain level a lot and the
    compensated one much less; without the option there are no ``*_nf``/``*_tf`` levels."""
    from tirenet.classify.dataset import add_sensor_noise

    cond = RunConditions("smooth_asphalt", 30 / 3.6, 5500.0, 2.3e5)
    run, _ = simulate_run(cond, np.random.default_rng(3), n_rev=10)
    noisy = add_sensor_noise([run], 15.0, np.random.default_rng(1))[0]
    kw = dict(speed_mps=cond.speed_mps, level_noise_floor=True)
    clean = process_run(run.radial, run.circumferential, run.fs_hz, **kw)
    dirty = process_run(noisy.radial, noisy.circumferential, run.fs_hz, **kw)
    assert clean.n_accepted >= 6 and dirty.n_accepted >= 6
    for band in ("c_high", "r_high"):
        rise_plain = np.median(dirty.levels[f"{band}_n"]) / np.median(clean.levels[f"{band}_n"])
        rise_comp = np.median(dirty.levels[f"{band}_nf"]) / np.median(clean.levels[f"{band}_nf"])
        assert rise_plain > 1.5, band          # the noise dominates the plain level
        assert abs(np.log(rise_comp)) < 0.5 * np.log(rise_plain), band
        assert np.all(clean.levels[f"{band}_tf"] > 0)
    # the top band and the pre-leading window: texture below the floor, so the clamp
    # (FLOOR_KEEP x floor) takes over and grows with the noise; the compensation helps less
    for lvl in ("c_top", "r_top", "c_high_lead"):
        rise_plain = np.median(dirty.levels[f"{lvl}_n"]) / np.median(clean.levels[f"{lvl}_n"])
        rise_comp = np.median(dirty.levels[f"{lvl}_nf"]) / np.median(clean.levels[f"{lvl}_nf"])
        assert 1.0 < rise_comp < rise_plain, lvl
    plain = process_run(run.radial, run.circumferential, run.fs_hz, speed_mps=cond.speed_mps)
    assert not any(k.endswith(("_nf", "_tf")) for k in plain.levels)
    assert "c_low_nf" not in clean.levels   # the low band's quiet region is not noise


def test_feature_settings_route_the_compensated_levels_to_both_classifiers():
    from tirenet.classify.dataset import FeatureSettings
    from tirenet.classify.fuzzy import DEFAULT_INPUTS

    on = FeatureSettings(level_noise_floor=True)
    off = FeatureSettings()
    # the high and top bands switch to the compensated levels; the low band and the ratios stay
    assert [a for a, b in zip(on.level_names, off.level_names) if a != b] == [
        "c_high_tf", "c_top_tf", "r_high_tf", "r_top_tf",
        "c_high_lead_tf", "c_top_lead_tf", "r_high_lead_tf", "r_top_lead_tf"]
    assert on.fuzzy_inputs == tuple(n if "_low" in n else n + "f" for n in DEFAULT_INPUTS)
    assert on.process_kwargs()["level_noise_floor"] is True
    assert FeatureSettings().fuzzy_inputs == DEFAULT_INPUTS
    old_card = {k: v for k, v in FeatureSettings().to_dict().items() if k != "level_noise_floor"}
    assert FeatureSettings.from_dict(old_card).level_noise_floor is False   # cards before the key
    with pytest.raises(ValueError, match="level_noise_floor"):
        FeatureSettings(level_noise_floor=1)
