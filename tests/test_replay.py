"""Replay of the real comma2k19 minute through the public replay API.

The data are read from the shared folder (``shared_data`` fixture; the test fails, never
skips, without them). The reference speed (``pose.csv``) is read only for scoring.
"""

import math

import numpy as np
import pytest

from tirenet.replay import (
    DriveLog,
    Stream,
    load_comma2k19,
    load_comma2k19_reference,
    replay,
    score_speed,
)
from tirenet.estimation.observers import observer_params
from tirenet.vehicle.presets import PRESETS, TOYOTA_RAV4, get_preset

T_FIRST_WHEEL_S = 46408.5895  # README: "t = x s" is relative to the first wheel-speed sample
GLITCHES_S = ((1.4, 1.8), (5.7, 6.6), (34.2, 34.5), (38.2, 38.9))  # README, front wheels
WINDOWS = tuple((T_FIRST_WHEEL_S + a - 0.2, T_FIRST_WHEEL_S + b + 0.2) for a, b in GLITCHES_S)


@pytest.fixture(scope="module")
def comma(shared_data):
    folder = shared_data / "real" / "comma2k19"
    log = load_comma2k19(folder)
    ref = load_comma2k19_reference(folder)
    return log, ref, replay(log, use_gnss=False), replay(log, use_gnss=True)


def test_speed_without_gnss_no_worse_than_raw_wheel_mean(comma):
    log, ref, r, _ = comma
    w = log.wheel_speed_mps
    raw = score_speed(w.t_s, w.values.mean(axis=1), ref, t_windows=WINDOWS)
    est = score_speed(r.t_s, r.speed_mps, ref, t_windows=WINDOWS)
    assert 0.85 < raw["rms_pct"] < 0.95  # the README's 0.92 % (ours: at the pose times)
    assert est["rms_pct"] <= raw["rms_pct"]
    assert max(est["window_max_pct"]) <= 3.0


def test_speed_with_gnss_within_half_percent(comma):
    _, ref, _, r = comma
    assert score_speed(r.t_s, r.speed_mps, ref)["rms_pct"] <= 0.5
    assert 1.0 < r.wheel_scale[-1] < 1.02  # the wheels read 0.87 % low (README)


def test_no_friction_output_claims_certainty(comma):
    *_, r_off, r_on = comma
    for r in (r_off, r_on):
        for name, (value, sigma, valid) in r.friction_outputs().items():
            assert np.all(np.isfinite(value)), name
            assert not np.any(valid & (sigma < 0.1)), name


def test_sideslip_small_and_no_nan(comma):
    *_, r_off, r_on = comma
    for r in (r_off, r_on):
        for arr in (r.speed_mps, r.sideslip_rad, r.yaw_rate_radps, r.mu_scale, r.mu_scale_std):
            assert np.all(np.isfinite(arr))
        assert np.max(np.abs(r.sideslip_rad)) < math.radians(1.0)


def test_loader_frames(comma):
    log, *_ = comma
    # ISO axes after the mount alignment: f_z about +g, mean f_x near zero
    f = log.accel_mps2.values.mean(axis=0)
    assert 9.5 < f[2] < 9.9 and abs(f[0]) < 0.2 and abs(f[1]) < 0.2
    assert -4.5 < log.notes["mount_pitch_deg"] < -2.5  # README: ~3.8 deg nose-down
    # GNSS available only after it was logged (0.2 s after the fix)
    assert np.all(log.gnss_logged_s > log.gnss_speed_mps.t_s)


def test_replay_takes_unsorted_streams_and_rejects_bad_ones(comma):
    log, _, r, _ = comma
    idx = np.random.default_rng(0).permutation(log.wheel_speed_mps.t_s.size)
    shuffled = DriveLog(Stream(log.wheel_speed_mps.t_s[idx], log.wheel_speed_mps.values[idx]),
                        log.accel_mps2, log.gyro_radps, log.steering_wheel_rad)
    r2 = replay(shuffled, use_gnss=False, friction=False)
    assert np.allclose(r2.speed_mps, r.speed_mps)
    with pytest.raises(ValueError, match="gnss"):
        replay(shuffled, use_gnss=True)
    bad = DriveLog(Stream(log.wheel_speed_mps.t_s, log.wheel_speed_mps.values[:, :3]),
                   log.accel_mps2, log.gyro_radps, log.steering_wheel_rad)
    with pytest.raises(ValueError, match="wheel_speed_mps"):
        replay(bad, use_gnss=False)


def test_rav4_preset():
    p = get_preset("toyota_rav4")
    assert p is TOYOTA_RAV4 and "sedan" in PRESETS
    v = p.planar.vehicle
    assert v.wheelbase_m == pytest.approx(2.66) and p.planar.steering_ratio == 16.88
    assert {"cg_height_m", "yaw_inertia_kgm2"} <= set(p.estimated)
    assert observer_params(p).radius() == pytest.approx(0.35)
    with pytest.raises(ValueError, match="unknown car preset"):
        get_preset("rav5")


def test_cli_replay(shared_data, tmp_path, capsys):
    import json

    from tirenet.cli import main

    out = tmp_path / "replay.json"
    assert main(["replay", str(shared_data / "real" / "comma2k19"), "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["gnss"]["speed"]["rms_pct"] <= 0.5 and rep["no_gnss"]["nan"] == 0
    assert "speed RMS" in capsys.readouterr().out
    assert main(["replay", str(tmp_path / "missing")]) == 2
    assert "wheel_speeds.csv" in capsys.readouterr().err
