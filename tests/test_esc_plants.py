"""ESC-v0 with plants: bit-identity of the default episodes, the truth
firewall of ``friction_info="estimated"``, the nominal calibration of every car-side part,
production sensor quantisation and the yaw-rate stuck check on quantised signals."""

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from envs.esc import ESCEnv
from tirenet.control.esc import make_controller, nominal_reference, nominal_rolling_radius
from tirenet.estimation.vehicle_state import M_SIZE, M_PREV, REASONS, monitor_step
from tirenet.truth import TruthAccessError, reads_outside_scoring, scoring
from tirenet.vehicle.plants import NOMINAL_PLANT, Plant, plant_for_seed
from tirenet.vehicle.sensors import (RAV4_ACCEL_LSB_MPS2, RAV4_STEERING_LSB_RAD,
                                     RAV4_YAW_RATE_LSB_RADPS)

MAIN_EPISODES = Path(__file__).parent / "data" / "esc_v0_main_episodes.json"
"""Observation and reward hashes of ESC-v0 episodes recorded on main at 79152f2 (before
``plant=``), by /tmp-script: the rule-based friction-aware ESC, fixed seeds. The three
``friction_info="estimated"`` entries (2-4) were re-recorded on branch i14-esc-friction
(their ``recorded`` field): the state estimator changed on purpose there (told the ESC's
steering correction, a cornering-stiffness scale, friction validity) and the ESC falls
back when the estimate is not valid; entries 2-3 again on branch i14-esc-valid (relative
friction validity, the ESC's carried floor from the estimator; entry 4 did not change);
entries 2-4 again on branch s9-esc (the yaw-rate gyro offset learned only while the rear
wheels roll freely; the ESC's valid friction raised by one sigma); entry 3 again on branch
s10-esc (the EKF's slip-angle scale back to the nominal tire's when the friction scale halves,
the ESC's raise only from ``MU_RAISE_FROM``; entries 2 and 4 did not change); the others are
main's."""


def _controller(env, name="aware"):
    return make_controller(name, env.reference, p_max_pa=env.p_max,
                           rolling_radius_m=env.nominal_rolling_radius_m)


def _episode_hashes(cfg, ctl_name, seed):
    env = ESCEnv(**cfg)
    ctl = _controller(env, ctl_name)
    obs, _ = env.reset(seed=seed)
    ctl.reset()
    obs_l, rew_l, done = [obs], [], False
    while not done:
        d, p = ctl(env._meas, env.dt_control)
        a = np.empty(5)
        a[0] = np.clip(d / env.afs_max_rad, -1, 1)
        a[1:] = np.clip(2 * np.asarray(p) / env.p_max - 1, -1, 1)
        obs, r, te, tr, _ = env.step(a)
        obs_l.append(obs)
        rew_l.append(r)
        done = te or tr
    return (len(rew_l), hashlib.sha256(np.asarray(obs_l, np.float32).tobytes()).hexdigest(),
            hashlib.sha256(np.asarray(rew_l, np.float64).tobytes()).hexdigest())


@pytest.mark.parametrize("k", [0, 3, 4])   # none dry; estimated snow right-first; lane change estimated
def test_default_episodes_bit_identical_to_main(k):
    case = json.loads(MAIN_EPISODES.read_text())[k]
    n, h_obs, h_rew = _episode_hashes(case["cfg"], case["controller"], case["seed"])
    assert n == case["n"]
    assert h_obs == case["obs_sha256"]
    assert h_rew == case["rewards_sha256"]


def test_nominal_plant_instance_matches_the_exact_model():
    a = ESCEnv(amplitude_factor=3.0, friction_info="none")
    b = ESCEnv(amplitude_factor=3.0, friction_info="none", plant=NOMINAL_PLANT)
    ia = a.run_controller(_controller(a), seed=7)
    ib = b.run_controller(_controller(b), seed=7)
    assert ia["trace"] == ib["trace"] and ia["return"] == ib["return"]
    assert a.a_deg == b.a_deg


def test_estimated_episode_on_a_population_plant_with_strict_truth():
    """The truth firewall: the truth raises on any read outside scoring; the episode completes."""
    plant = plant_for_seed(1003)
    assert not plant.is_nominal
    reads_outside_scoring()                      # clear
    env = ESCEnv(amplitude_factor=6.5, friction_info="estimated", plant=plant, sensors="production")
    ctl = _controller(env)
    info = env.run_controller(ctl, seed=1003)     # the Truth is strict (default)
    assert "fmvss126" in info and info["fmvss126"]["r_peak_radps"] is not None
    assert reads_outside_scoring() == []
    with pytest.raises(TruthAccessError):
        _ = env.vehicle                          # the simulator is truth
    with pytest.raises(TruthAccessError):
        _ = env.mu_true


def test_car_side_parts_are_nominal_not_the_plant():
    """Leak test: on main the estimator got ``ObserverParams(veh.params, veh.tir_path,
    veh.rolling_radius_m)`` and the bench gave the ESC ``veh.rolling_radius_m``: the plant's."""
    plant = plant_for_seed(1001)
    env = ESCEnv(amplitude_factor=2.0, friction_info="estimated", plant=plant)
    with scoring():
        re_plant = env.vehicle.rolling_radius_m
        m_plant = env.vehicle.params.vehicle.mass_kg
        tir_plant = env.vehicle.tir_path
    re_nom = nominal_rolling_radius()
    assert abs(re_plant / re_nom - 1.0) > 1e-3 and abs(m_plant / 1500.0 - 1.0) > 1e-3
    assert env.nominal_rolling_radius_m == re_nom
    op = env._vse.params
    assert op.rolling_radius_m == re_nom
    assert op.planar.vehicle.mass_kg == 1500.0
    assert Path(op.tir_path) != Path(tir_plant)
    ref = nominal_reference()
    assert (env.reference.c_front_npr, env.reference.c_rear_npr) == (ref.c_front_npr, ref.c_rear_npr)
    assert env.params.vehicle.mass_kg == 1500.0
    # the wheel-speed signal is scaled with the nominal radius
    env.reset(seed=0)
    with scoring():
        omega = env.vehicle.omega_radps.copy()
    m = env._meas
    ideal = ESCEnv(amplitude_factor=2.0, plant=plant)
    ideal.reset(seed=0)
    with scoring():
        w = ideal.vehicle.omega_radps.copy()
    np.testing.assert_allclose(ideal._meas.wheel_speeds_mps, w * re_nom)
    assert m.wheel_speeds_mps.shape == (4,) and np.all(omega > 0)


def test_amplitude_is_found_on_the_plant():
    """FMVSS 126 measures A on the vehicle under test: a plant has its own A."""
    a_nom = ESCEnv(amplitude_factor=2.0).a_deg
    a = [ESCEnv(amplitude_factor=2.0, plant=plant_for_seed(s)).a_deg for s in (1000, 1001, 1002)]
    assert all(x > 0 for x in a) and max(abs(x / a_nom - 1.0) for x in a) > 0.02


def test_population_draws_a_plant_per_reset():
    env = ESCEnv(amplitude_factor=2.0, plant="population")
    env.reset(seed=1)
    p1, a1 = env._plant, env.a_deg
    env.reset(seed=2)
    p2 = env._plant
    env.reset(seed=1)
    assert isinstance(p1, Plant) and p1 != p2 and env._plant == p1 and env.a_deg == a1
    with pytest.raises(ValueError, match="plant"):
        ESCEnv(plant="mismatched")
    with pytest.raises(ValueError, match="sensors"):
        ESCEnv(sensors="perfect")


def _multiple_of(x, lsb):
    q = np.asarray(x) / lsb
    return np.allclose(q, np.round(q), atol=1e-6)


def test_production_sensors_are_quantised():
    for mode in ("none", "estimated"):
        env = ESCEnv(amplitude_factor=4.0, friction_info=mode, sensors="production")
        env.reset(seed=3)
        r, ay, sw = [], [], []
        for _ in range(150):
            env.step(np.array([0.0, -1, -1, -1, -1]))
            m = env._meas
            r.append(m.yaw_rate_radps)
            ay.append(m.ay_mps2)
            sw.append(m.steering_wheel_rad)
        assert _multiple_of(r, RAV4_YAW_RATE_LSB_RADPS), mode
        assert _multiple_of(ay, RAV4_ACCEL_LSB_MPS2), mode
        assert _multiple_of(sw, RAV4_STEERING_LSB_RAD), mode
        assert len(set(r)) > 5                   # it moves
    ideal = ESCEnv(amplitude_factor=4.0)
    ideal.reset(seed=3)
    ideal.step(np.array([0.0, -1, -1, -1, -1]))
    assert not _multiple_of([ideal._meas.yaw_rate_radps], RAV4_YAW_RATE_LSB_RADPS)


STUCK = REASONS.index("stuck")


def _monitor(gyro_r, wheels_mps, re=0.3, track=1.5):
    """Run monitor_step over samples; returns the yaw-rate channel's reason codes."""
    ms = np.zeros(M_SIZE)
    ms[M_PREV:M_PREV + 15] = np.nan
    reason = np.zeros(15, dtype=np.int64)
    out = []
    for r, w in zip(gyro_r, wheels_mps):
        raw = np.zeros(15)
        raw[0:3] = (0.001 * np.sin(len(out)), 0.0, r)
        raw[3:6] = (0.1 * np.sin(len(out)), 0.1 * np.cos(len(out)), 9.81)
        raw[6:10] = np.asarray(w) / re
        monitor_step(raw, ms, reason, re, float(np.mean(w)), 25.0, 800.0, 0.012, 49.0, 5.2, track)
        out.append(int(reason[2]))
    return np.array(out)


def _holds(x):
    runs, c = [], 1
    for a, b in zip(x[:-1], x[1:]):
        if a == b:
            c += 1
        else:
            runs.append(c)
            c = 1
    return max(runs + [c])


def test_yaw_stuck_check_quiet_on_the_rav4_can_yaw_rate(shared_data):
    """The RAV4's CAN yaw rate (0.244 deg/s steps) holds one value up to 82 frames while
    driving straight; the stuck check must not fire on it."""
    from tirenet.sensing.rigdata import read_csv_table

    d = shared_data / "real" / "comma2k19"
    _, kin = read_csv_table(d / "can_kinematics_0x24.csv")
    _, ws = read_csv_table(d / "wheel_speeds.csv")
    t_k, yaw = kin[:, 0], np.radians(kin[:, 1])
    wheels = np.column_stack([np.interp(t_k, ws[:, 0], ws[:, k]) for k in range(1, 5)])
    assert _holds(yaw) >= 80                    # the real signal does hold (else no test)
    # the quantum, measured
    steps = np.diff(np.unique(kin[:, 1]))
    assert np.allclose(steps, 0.244, atol=1e-6)
    assert RAV4_YAW_RATE_LSB_RADPS == pytest.approx(math.radians(0.244))
    codes = _monitor(yaw, wheels)
    assert not np.any(codes == STUCK)


def test_yaw_stuck_check_quiet_on_a_simulated_quantised_signal_and_fires_on_a_stuck_one():
    rng = np.random.default_rng(0)
    n = 600
    t = np.arange(n) * 0.01
    r_true = np.where(t < 3.0, 0.004, 0.3 * np.sin(2 * np.pi * 0.2 * (t - 3.0)))
    # a quiet sensor (0.02 deg/s noise) quantised at the RAV4's step: long legitimate holds
    r_q = np.round((r_true + math.radians(0.02) * rng.standard_normal(n)) / RAV4_YAW_RATE_LSB_RADPS) \
        * RAV4_YAW_RATE_LSB_RADPS
    v, track = 20.0, 1.5
    wheels = np.column_stack([np.full(n, v), np.full(n, v), v - r_true * track / 2, v + r_true * track / 2])
    wheels += 0.003 * rng.standard_normal(wheels.shape)
    assert _holds(r_q[:300]) >= 60
    assert not np.any(_monitor(r_q, wheels, track=track) == STUCK)
    # the sensor freezes at 3.5 s while the car turns: flagged
    r_stuck = r_q.copy()
    r_stuck[350:] = r_stuck[350]
    codes = _monitor(r_stuck, wheels, track=track)
    assert np.any(codes[350 + 25:] == STUCK) and not np.any(codes[:350] == STUCK)


def test_yaw_stuck_check_quiet_in_a_production_sensor_episode():
    env = ESCEnv(amplitude_factor=6.5, friction_info="estimated", sensors="production",
                 plant=plant_for_seed(1000))
    env.run_controller(_controller(env), seed=1000)
    assert not any(k.startswith("gyro_r:stuck") for k in env._vse.fault_counts)


def test_esc_bench_population_and_exact():
    from tirenet.bench.esc_eval import format_esc, run_esc_eval

    res = run_esc_eval(surfaces=("dry_asphalt",), controllers=("aware_estimated",),
                       amplitude_factors=(2.0,), first_lobes=("left",), seeds=(1000,),
                       keep_traces=False)
    v = res["summary"]["dry_asphalt"]["aware_estimated"]
    assert res["seed_set"] == "report" and res["plants_mode"] == "population"
    assert v["n_plants"] == 1 and v["yrr_1_0"]["n"] == 1
    assert res["plants"]["1000"]["tire"]["tir_path"] != "MagicFormula61_Parameters.tir"
    assert "population plants" in format_esc(res)
    ex = run_esc_eval(surfaces=("dry_asphalt",), controllers=("none",), amplitude_factors=(2.0,),
                      first_lobes=("left",), seeds=(1000,), plants="exact", keep_traces=False)
    assert ex["plants"]["1000"]["label"] == "nominal" and "exact model" in format_esc(ex)
    with pytest.raises(ValueError, match="plants"):
        run_esc_eval(plants="nominal")
