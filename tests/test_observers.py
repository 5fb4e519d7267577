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
    for _ in range(100):                       # free rolling, ideal signals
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


def test_speed_observer_does_not_follow_wheels_slipping_for_the_whole_stop():
    """Ice under a slip controller: both wheels 1.5 % slow for 20 s, never released."""
    re, dt = 0.39, 0.01
    obs = ob.SpeedObserver(re, dt, accel_noise_mps2=0.05)
    rng = np.random.default_rng(1)
    v = 27.8
    obs.update(np.full(2, v / re), 0.0)
    errs = []
    for _ in range(2000):
        v -= 1.1 * dt
        w = np.full(2, v * (1.0 - 0.015) / re) + rng.normal(0, 0.01 / re, 2)
        errs.append(obs.update(w, -1.1 + rng.normal(0, 0.05), np.full(2, 0.8e6)) - v)
    # integrated accelerometer noise: 0.02 m/s rms at the end; following the wheels
    # (the previous plausibility rule): 0.41 m/s low, which in closed loop made the
    # controller brake harder and lock on ice
    assert np.max(np.abs(errs)) < 0.15
    assert abs(obs.x[1]) < 1e-9                  # offset held while braked
    # release to free rolling: the wheels re-anchor the speed
    for _ in range(30):
        v -= 0.1 * dt
        obs.update(np.full(2, v / re), -0.1, np.zeros(2))
    assert obs.speed_mps == pytest.approx(v, abs=0.02)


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
                     "ay_stuck": dict(seed=2, faults={"kind": "stuck", "channel": "acc_y", "t0": 3.0, "t1": 3.6}),
                     }.items():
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
    from tirenet.bench.observers import truth_of
    assert abs(tr["est_beta"][-1] - truth_of(tr)["true_beta"][-1]) < 1.0 * DEG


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


def test_held_bias_update_leaves_the_offset_and_keeps_p_consistent():
    x, P = np.array([10.0, 0.2]), np.array([[0.04, -0.01], [-0.01, 0.02]])
    ob.speed_update_held_bias(x, P, 10.5, 0.01)
    assert x[1] == 0.2 and 10.0 < x[0] < 10.5
    assert P[1, 1] == 0.02 and P[0, 1] == P[1, 0]
    assert np.all(np.linalg.eigvalsh(P) > 0)


def test_chain_speed_update_prefers_free_rolling_reference_wheels():
    valid = np.ones(4, dtype=bool)
    none = np.zeros(4, dtype=bool)
    z4 = np.zeros(4)

    def upd(x, P, v, ref, braking, v_bound=None):
        v = np.asarray(v, float)
        vb = v if v_bound is None else np.asarray(v_bound, float)
        return ob.speed_update_wheels_chain(x, P, v, valid, ref, braking, 0.05, 2.0, 0.15, vb, z4)

    # traction: driven front wheels 10 % fast, rear (reference) wheels at 20 m/s
    x, P = np.array([19.0, 0.0]), np.diag([1.0, 0.05])
    for _ in range(20):
        upd(x, P, [22.0, 22.0, 20.0, 20.0], np.array([False, False, True, True]), False)
    assert x[0] == pytest.approx(20.0, abs=0.02)
    # ABS release: front wheels released (references), rear braked and slow; the offset
    # is held while braking
    x, P = np.array([2.2, 0.1]), np.diag([0.01, 0.05])
    upd(x, P, [2.0, 2.0, 1.7, 1.7], np.array([True, True, False, False]), True)
    assert x[0] == pytest.approx(2.0, abs=0.05) and x[1] == 0.1
    # ... but a released wheel far below the prediction (stale reading) is not used
    x, P = np.array([1.6, 0.0]), np.diag([0.01, 0.05])
    upd(x, P, [1.6, 1.6, 0.6, 0.6], np.array([False, False, True, True]), True)
    assert x[0] > 1.5
    # braking, no reference: a slow (braked) fastest wheel barely moves the estimate ...
    x, P = np.array([20.0, 0.0]), np.diag([0.01, 0.05])
    upd(x, P, [19.0, 18.0, 19.2, 19.1], none, True)
    assert x[0] > 19.95 and x[1] == 0.0
    # ... its slip-compensated bound above the prediction pulls it up
    x, P = np.array([19.0, 0.0]), np.diag([0.01, 0.05])
    upd(x, P, [19.0, 18.0, 19.2, 19.1], none, True, v_bound=[19.6, 18.5, 19.8, 19.7])
    assert 19.5 < x[0] < 19.8                                      # K = 0.01/(0.01+0.05**2)
    # big re-synchronisation after braking: not learnt as a grade
    x, P = np.array([2.0, 0.0]), np.array([[0.001, -0.01], [-0.01, 0.2]])
    upd(x, P, [2.5, 2.5, 2.5, 2.5], np.ones(4, dtype=bool), False)
    assert x[1] == 0.0


def test_braking_slip_bound_inverts_the_dry_curve():
    st = ob.slip_table()
    from tirenet.tire.magic_formula import MagicFormula
    mf = MagicFormula.from_tir(ob.ObserverParams().tir_path)
    for k, fz in ((-0.01, 3000.0), (-0.03, 4500.0)):
        fx = float(mf.pure_fx(k, fz))
        assert ob.braking_slip_bound(fx, fz, st.fz, st.kappa, st.fx) == pytest.approx(k, abs=1e-3)
    assert ob.braking_slip_bound(50.0, 3000.0, st.fz, st.kappa, st.fx) == 0.0
    assert ob.braking_slip_bound(-1e5, 3000.0, st.fz, st.kappa, st.fx) == st.kappa[-1]


def test_wheel_reading_lag():
    pitch = 2 * math.pi / 48
    assert ob.wheel_reading_lag(64.0, 0.01, pitch) == pytest.approx(0.005 + 0.5 * pitch / 64.0)
    assert ob.wheel_reading_lag(2.0, 0.01, pitch) == pytest.approx(pitch / 2.0)
    assert ob.wheel_reading_lag(0.0, 0.01, pitch) == 0.0
    assert ob.wheel_reading_lag(0.5, 0.01, pitch) == 0.1           # capped


def test_axle_lateral_shares():
    est = VehicleStateEstimator()
    t = est.tires
    fz = np.array([4500.0, 3500.0, 3200.0, 2800.0])
    om = np.full(4, 20.0 / est.re)
    straight = ob.axle_lateral_shares(0.0, 0.0, 1.0, 20.0, 0.0, om, fz, est.prm, t, 0.1)
    np.testing.assert_allclose(straight, [4500 / 8000, 3500 / 8000, 3200 / 6000, 2800 / 6000],
                               atol=0.02)
    turn = ob.axle_lateral_shares(-0.3, 0.3, 1.0, 20.0, 0.04, om, fz, est.prm, t, 0.1)
    np.testing.assert_allclose(turn[0::2] + turn[1::2], 1.0)
    assert np.all((turn >= 0) & (turn <= 1))
    with pytest.raises(ValueError, match="wheel_teeth"):
        ob.ObserverParams(wheel_teeth=2)


@pytest.mark.parametrize("seed", [0, 3])
def test_abs_stop_speed_target_dry(seed):
    """Speed RMS <= 2 % (the target) in a full ABS stop (seed 3 was 4.4 % before the
    reference-wheel gate and the slip compensation)."""
    from tirenet.bench.observers import score, simulate
    s = score(simulate("abs_stop", "dry_asphalt", seed=seed), "abs_stop")
    assert s["speed_err_rms_pct"] <= 2.0


def test_per_wheel_lateral_force_target_in_sine_with_dwell():
    from tirenet.bench.observers import score, simulate
    s = score(simulate("sine_with_dwell", "dry_asphalt", seed=0), "sine_with_dwell")
    assert s["fy_rms_pct_fz"] <= 5.0 and s["fy_axle_rms_pct_fz"] <= 5.0


def test_wheel_kf_step_tracks_steady_braking_force():
    """Noise-free wheel decelerating with the car under a constant pressure: the force
    filter converges on the spin-balance force with and without the slip-stiffness lag."""
    import numpy as np
    from tirenet.estimation import observers as ob
    prm = ob.ObserverParams().design()
    re, iw, g = prm.rolling_radius_m, prm.wheel_inertia_kgm2, prm.brake_gain_front_nm_per_pa
    dt, a_car, p = 0.01, -6.0, 4.0e6
    fx_true = -(g * p + iw * a_car / re) / re          # wheel decelerating with the car
    for slope, nsub in ((0.0, 1), (3.0, 5)):
        x = np.array([[20.0 / re, 0.0]] * 4)
        P = np.tile(np.diag([1.0, 1e6]), (4, 1, 1))
        pv = np.full(4, p)
        for i in range(1, 200):
            v = 20.0 + a_car * i * dt
            w = np.full(4, (v - 0.5 * a_car * dt) / re)  # mean over the last period
            ob.wheel_kf_step(x, P, w, np.ones(4, bool), pv, pv, np.zeros(4), a_car, v,
                             np.full(4, 4000.0), dt, prm, 4.0e5 ** 2, 0.003, 0.05,
                             np.full(4, slope), nsub)
        assert abs(x[0, 1] - fx_true) < 0.01 * abs(fx_true)


def _bound_observer(re, dt):
    """SpeedObserver with the car's nominal data for the upper speed bound (ABS-v0's car)."""
    from tirenet.vehicle.longitudinal import VehicleParams, load_tire

    prm = VehicleParams()
    k_tr = prm.mass_kg * prm.cg_height_m / prm.wheelbase_m / 2.0
    return ob.SpeedObserver(re, dt, accel_noise_mps2=0.05, tire=load_tire(None),
                            brake_gain_nm_per_pa=prm.brakes.gains_nm_per_pa,
                            wheel_inertia_kgm2=prm.wheel_inertia_kgm2,
                            static_load_n=prm.static_axle_loads_n / 2.0,
                            load_transfer_kg=np.array([-k_tr, k_tr])), prm


def _stable_slip(tire, force_n, fz_n, mu_scale):
    """Braking slip (< 0) on the stable side of the scaled MF curve at ``force_n``."""
    s = np.linspace(-0.3, 0.0, 30001)
    fx = tire.pure_fx(s, np.full_like(s, fz_n), mu_scale=mu_scale)
    k = int(np.argmin(fx))
    return float(np.interp(-force_n, fx[k:], s[k:]))


def test_speed_bound_chord_holds_on_every_catalogue_surface():
    """Stable side: |slip| <= |s_pk,dry| * F / F_pk,dry on any mu-scaled road (sample tire)."""
    from tirenet.tire.surfaces import SURFACES
    from tirenet.vehicle.longitudinal import load_tire

    tire = load_tire(None)
    s = np.linspace(-0.5, 0.0, 20001)
    for fz in (1500.0, 3000.0, 6000.0):
        fd = tire.pure_fx(s, np.full_like(s, fz))
        kd = int(np.argmin(fd))
        for surf in SURFACES.values():
            f = tire.pure_fx(s, np.full_like(s, fz), mu_scale=surf.mf_mu_scale)
            k = int(np.argmin(f))
            chord = abs(s[kd]) * np.maximum(-f[k:], 0.0) / -fd[kd]
            assert np.max(np.abs(s[k:]) - chord) < 0.002, (surf.name, fz)   # margin 0.003
    # the slip at a force is NOT at most the dry slip at that force: ice needs more
    f = tire.pure_fx(s, np.full_like(s, 3000.0), mu_scale=SURFACES["ice"].mf_mu_scale)
    f_ice = -0.95 * float(np.min(f))                       # 95 % of the ice peak
    assert abs(_stable_slip(tire, f_ice, 3000.0, SURFACES["ice"].mf_mu_scale)) > \
        1.2 * abs(_stable_slip(tire, f_ice, 3000.0, 1.0))


def test_speed_bound_limits_the_over_read_of_an_accelerometer_offset_on_snow():
    """Bosch-like holds at low pressure on snow, +0.1 m/s^2 unlearnt offset, never released."""
    from tirenet.tire.surfaces import SURFACES
    from tirenet.vehicle.longitudinal import load_tire

    re, dt = 0.39, 0.01
    mu = SURFACES["packed_snow"].mf_mu_scale
    rng = np.random.default_rng(3)
    results = {}
    for bounded in (False, True):
        obs, prm = _bound_observer(re, dt)
        if not bounded:
            obs = ob.SpeedObserver(re, dt, accel_noise_mps2=0.05)
        tire = load_tire(None)
        v, a = 25.0, -2.5
        obs.update(np.full(2, v / re), 0.0, np.zeros(2))
        errs = []
        for k in range(900):                  # 9 s, down to 2.5 m/s
            v += a * dt
            # hold at ~half the snow peak; every 0.8 s a 50 ms dip to 0.35 MPa (still
            # "braked": no free-rolling reference ever), as a Bosch cycle's pressure drop
            low = k % 80 < 5
            p = np.array([0.35e6, 0.35e6]) if low else np.array([1.1e6, 2.2e6])
            fz = prm.axle_loads_n(a) / 2.0
            f = (prm.brakes.gains_nm_per_pa * p + prm.wheel_inertia_kgm2 * a / re) / re
            slip = np.array([_stable_slip(tire, f[i], fz[i], mu) for i in range(2)])
            w = v * (1.0 + slip) / re
            est = obs.update(w, a + 0.1 + rng.normal(0, 0.05), p)
            errs.append(est / v - 1.0)
        results[bounded] = np.array(errs)
    # without the bound the offset integrates: +0.9 m/s at 2.5 m/s (+36 %)
    assert results[False][-1] > 0.25
    # with it the speed stays within the chord's slack above the truth (the looser of
    # the two wheels' bounds is used: the rear's chord slip at 2.2 MPa is ~4.6 %), never
    # below
    assert np.max(results[True]) < 0.05
    assert np.min(results[True]) > -0.005


def test_speed_bound_needs_both_tire_and_gains():
    from tirenet.vehicle.longitudinal import load_tire

    with pytest.raises(ValueError, match="both tire"):
        ob.SpeedObserver(0.39, 0.01, brake_gain_nm_per_pa=[2e-4, 1e-4])
    with pytest.raises(ValueError, match="static_load_n"):
        ob.SpeedObserver(0.39, 0.01, tire=load_tire(None), brake_gain_nm_per_pa=[2e-4, 1e-4])


def test_reconcile_wheel_forces_moves_the_uncertain_wheels_onto_the_sum():
    """The second-stage reconciliation: a consistent set is left alone; a residual goes
    to the wheels in proportion to their error variance; the constraint is met when the
    sum is exact (r = 0) and the result never moves a wheel with zero uncertainty."""
    import numpy as np
    from tirenet.estimation import observers as ob
    c = np.array([1.0, 1.0, 1.0, 1.0])
    fx = np.array([-3000.0, -3000.0, -1500.0, -1500.0])
    same = fx.copy()
    assert ob.reconcile_wheel_forces(same, np.full(4, 100.0), fx.sum(), 100.0 ** 2, c) == 0.0
    np.testing.assert_array_equal(same, fx)
    # a locked front wheel whose force the filters lost: only it is uncertain
    out = fx.copy()
    out[0] = -1000.0
    y = ob.reconcile_wheel_forces(out, np.array([1200.0, 0.0, 0.0, 0.0]), fx.sum(), 0.0, c)
    assert y == pytest.approx(-2000.0)
    np.testing.assert_allclose(out, fx, atol=1e-9)
    # two equally uncertain wheels share the residual; a noisy sum moves them less
    out = fx.copy()
    ob.reconcile_wheel_forces(out, np.array([100.0, 100.0, 0.0, 0.0]), fx.sum() - 400.0,
                              100.0 ** 2, c)
    np.testing.assert_allclose(out[:2], fx[:2] - 400.0 / 3.0)
    np.testing.assert_array_equal(out[2:], fx[2:])


def test_force_reconciliation_lowers_the_abs_stop_fx_error():
    """With the accelerometer's force sum the dry ABS stop's wheel Fx error is
    below the 5 % target on seed 6 (session 3, before the reconciliation: 5.48 % of Fz,
    the worst of seeds 0-7), and more than a point below the same chain without it."""
    import functools
    import tirenet.bench.observers as bo
    from tirenet.estimation.vehicle_state import EstimatorTuning, VehicleStateEstimator
    s = bo.score(bo.simulate("abs_stop", "dry_asphalt", seed=6), "abs_stop")
    assert s["fx_rms_pct_fz"] <= 5.0
    orig = bo.VehicleStateEstimator
    try:
        bo.VehicleStateEstimator = functools.partial(
            VehicleStateEstimator, tuning=EstimatorTuning(wheel_force_rel=0.0))
        s_off = bo.score(bo.simulate("abs_stop", "dry_asphalt", seed=6), "abs_stop")
    finally:
        bo.VehicleStateEstimator = orig
    assert s["fx_rms_pct_fz"] < s_off["fx_rms_pct_fz"] - 1.0


# ---- nominal design data, plants, the truth firewall -------------------------------------

def test_observer_bench_firewall_on_a_population_plant():
    """The truth firewall: a run on a population plant with the truth strict completes, no
    read outside scoring; the truth holds the plant and is not in the run's arrays."""
    from tirenet.bench.observers import score, simulate
    from tirenet.truth import TruthAccessError, reads_outside_scoring
    from tirenet.vehicle.plants import plant_for_seed

    reads_outside_scoring()
    p = plant_for_seed(1001)
    tr = simulate("sine_with_dwell", "dry_asphalt", seed=1001, plant=p)
    assert reads_outside_scoring() == []
    assert not any(k.startswith("true_") for k in tr)
    with pytest.raises(TruthAccessError):
        _ = tr["truth"].plant
    assert reads_outside_scoring() == [("observer bench", "plant")]   # counted, then cleared
    s = score(tr, "sine_with_dwell")
    assert np.isfinite(s["sideslip_rms_deg"]) and reads_outside_scoring() == []


def test_observer_bench_esc_acts_on_the_estimators_friction(monkeypatch):
    """The sine-with-dwell ESC is given the state estimator's friction (its EKF scale on
    the nominal tire's mu_y), not the surface's true friction, and is built on the
    nominal car."""
    import tirenet.control.esc as esc_mod
    from tirenet.bench.observers import simulate
    from tirenet.tire.surfaces import get_surface
    from tirenet.vehicle.two_track import PlanarParams

    seen, refs = [], []
    orig = esc_mod.RuleBasedESC

    class Spy(orig):
        def __init__(self, ref, **kw):
            refs.append((ref, kw))
            super().__init__(ref, **kw)

        def __call__(self, m, dt):
            seen.append(m.mu)
            return super().__call__(m, dt)

    monkeypatch.setattr(esc_mod, "RuleBasedESC", Spy)
    from tirenet.vehicle.plants import plant_for_seed
    simulate("sine_with_dwell", "packed_snow", seed=2, plant=plant_for_seed(2))
    assert refs and refs[0][1]["fixed_mu"] is None
    assert refs[0][0].params == PlanarParams()
    mu = np.array(seen)
    assert mu.size > 100 and np.ptp(mu) > 0.01              # it moves with the estimate
    assert not np.allclose(mu, get_surface("packed_snow").mu_peak, atol=0.02)


def test_observer_population_smoke():
    from tirenet.bench.observers import format_observer_population, run_observer_population

    res = run_observer_population(seeds=(4,), surfaces=("dry_asphalt",), manoeuvres=("lane_change",))
    e = res["runs"]["lane_change/dry_asphalt"]
    assert e["per_seed"][0]["plant"] == "population seed 4"
    assert e["summary"]["load_err_rms_pct"]["n"] == 1
    assert "lane_change/dry_asphalt" in format_observer_population(res)


def test_car_design_is_built_by_name_and_array_is_a_deprecated_alias():
    """The kernels read the car's design data by field name (no order to keep in step with
    index constants); ``ObserverParams.array()``, the old name, warns and returns the same."""
    p = ob.ObserverParams()
    prm = p.design()
    v = p.planar.vehicle
    assert isinstance(prm, ob.CarDesign)
    assert prm.mass_kg == v.mass_kg and prm.cg_to_rear_m == v.cg_to_rear_m
    assert prm.rolling_radius_m == p.radius() and prm.g_mps2 == G_MPS2
    assert prm.static_axle_load_front_n + prm.static_axle_load_rear_n == pytest.approx(v.mass_kg * G_MPS2)
    assert all(isinstance(x, float) for x in prm)       # one numba type for every car
    with pytest.warns(DeprecationWarning, match="design"):
        assert p.array() == prm
