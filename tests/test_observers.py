"""Observers: convergence on noise-free data, robustness to noise/bias, grade/bank
separation, fault detection and graceful degradation."""

import math

import numpy as np
import pytest

from tirenet.estimation import observers as ob
from tirenet.estimation.vehicle_state import SensorFrame, VehicleStateEstimator
from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.vehicle.sensors import specific_force

DEG = math.pi / 180.0


def test_speed_observer_noise_free_and_abs_like_slip():
    re, dt = 0.39, 0.01
    obs = ob.SpeedObserver(re, dt)
    v = 25.0
    for k in range(100):                       # free rolling, ideal signals
        obs.update(np.full(2, v / re), 0.0)
    assert obs.speed_mps == pytest.approx(v, rel=1e-6)
    # ABS: -8 m/s^2, wheels 5-20 % slow with a short recovery every 0.12 s
    rng = np.random.default_rng(0)
    errs = []
    for k in range(250):
        v -= 8.0 * dt
        if v < 3.0:
            break
        slip = 0.02 if k % 12 < 2 else 0.05 + 0.15 * rng.random()
        w = np.full(2, v * (1 - slip) / re) + rng.normal(0, 0.05 / re, 2)
        errs.append(obs.update(w, -8.0 + rng.normal(0, 0.15), np.full(2, 8e6)) / v - 1)
    assert np.max(np.abs(errs)) < 0.02


def test_tilt_kf_converges_and_learns_gyro_bias():
    x, P = np.zeros(2), np.diag([1e-4, 1e-4])
    for _ in range(3000):
        ob.tilt_kf_step(x, P, 0.01, 0.05, 0.01, 1e-4, 1e-8, 1e-4)   # gyro bias 0.01 rad/s
    assert x[0] == pytest.approx(0.05, abs=2e-3)
    assert x[1] == pytest.approx(0.01, abs=2e-3)


def _frame(v, ax, grade, bank, re, r=0.0):
    # steady body attitude of the observer's model (pitch/roll gradients of ObserverParams)
    prm = ob.ObserverParams()
    f = specific_force(ax, r * v, grade, bank, pitch_rad=prm.pitch_gradient * ax,
                       roll_rad=prm.roll_gradient * r * v)
    return SensorFrame(np.array([0.0, 0.0, r]), f, np.full(4, v / re), 0.0, np.zeros(4))


def test_grade_and_bank_separated_from_acceleration():
    est = VehicleStateEstimator()
    re, dt = est.re, est.dt
    v, grade, bank = 25.0, 3.0 * DEG, 2.0 * DEG
    for k in range(1500):                      # 15 s: accelerate, then decelerate
        ax = 1.0 if k < 700 else -1.5
        v += ax * dt
        e = est.step(_frame(v, ax, grade, bank, re))
    assert math.degrees(e.grade_rad) == pytest.approx(3.0, abs=0.2)
    assert math.degrees(e.bank_rad) == pytest.approx(2.0, abs=0.3)
    assert e.ax_mps2 == pytest.approx(-1.5, abs=0.05)
    assert abs(e.ay_mps2) < 0.1
    assert e.speed_mps == pytest.approx(v, rel=2e-3)
    # road-gravity load terms: total normal load m*g*cos(grade)*cos(bank)
    m = est.params.planar.vehicle.mass_kg
    assert e.fz_n.sum() == pytest.approx(m * G_MPS2 * math.cos(grade) * math.cos(bank), rel=1e-4)
    assert not e.faults


@pytest.fixture(scope="module")
def swd_runs():
    from tirenet.bench.observers import score, simulate
    out = {}
    for name, kw in {"ideal": dict(noise=False), "noisy": dict(seed=3),
                     "gyro_nan": dict(seed=1, faults={"kind": "nan", "channel": "gyro_r", "t0": 2.5, "t1": 3.0}),
                     "ay_stuck": dict(seed=2, faults={"kind": "stuck", "channel": "acc_y", "t0": 3.0, "t1": 3.6})}.items():
        tr = simulate("sine_with_dwell", "dry_asphalt", **kw)
        out[name] = (tr, score(tr, "sine_with_dwell"))
    return out


def test_chain_converges_noise_free(swd_runs):
    tr, s = swd_runs["ideal"]
    assert s["sideslip_rms_deg"] < 0.5        # systematic: roll-lag and transient model error
    assert s["speed_err_max_pct"] < 0.5
    assert s["load_err_rms_pct"] < 3.0
    assert s["fy_axle_rms_pct_fz"] < 5.0
    assert s["kappa_rms"] < 0.01
    assert s["bank_rms_deg"] < 1.0
    assert not tr["fault_counts"]


def test_bias_and_noise_do_not_diverge(swd_runs):
    tr, s = swd_runs["noisy"]
    assert s["sideslip_rms_deg"] < 0.8
    assert s["speed_err_max_pct"] < 1.0
    assert s["load_err_rms_pct"] < 5.0
    assert np.all(np.isfinite(tr["est_beta"]))
    assert abs(tr["est_beta"][-1] - tr["true_beta"][-1]) < 1.0 * DEG


def test_gyro_nan_reported_and_degrades_gracefully(swd_runs):
    tr, s = swd_runs["gyro_nan"]
    assert tr["fault_counts"].get("gyro_r:nan", 0) == 50
    assert np.all(np.isfinite(tr["est_beta"]))
    assert s["sideslip_rms_deg"] < 1.5


def test_stuck_lateral_accelerometer_reported(swd_runs):
    tr, s = swd_runs["ay_stuck"]
    assert tr["fault_counts"].get("acc_y:stuck", 0) > 0
    assert np.all(np.isfinite(tr["est_beta"]))
    assert s["sideslip_rms_deg"] < 1.5


def test_wheel_dropout_in_abs_stop():
    from tirenet.bench.observers import score, simulate
    tr = simulate("abs_stop", "dry_asphalt", seed=4,
                  faults={"kind": "dropout", "channel": "wheel_RL", "t0": 0.5, "t1": 2.0})
    assert tr["fault_counts"].get("wheel_RL:dropout", 0) > 0
    t = tr["t"]
    assert not tr["wheel_valid"][(t > 0.6) & (t < 1.0), 2].any()
    s = score(tr, "abs_stop")
    assert s["speed_err_max_pct"] < 3.0


def test_bad_input_shapes_and_dt():
    with pytest.raises(ValueError):
        VehicleStateEstimator(dt=0.5)
    with pytest.raises(ValueError):
        ob.SpeedObserver(0.0, 0.01)
