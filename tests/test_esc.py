"""ESC env (FMVSS 126 sine with dwell), criteria and rule-based controllers."""

import math

import numpy as np
import pytest

from envs.esc import (
    ESCEnv,
    find_steering_amplitude,
    fmvss126_criteria,
    run_esc_episode,
    sine_with_dwell_angle,
)
from tirenet.control.esc import ReferenceModel, make_controller
from tirenet.vehicle.two_track import PlanarParams


# check_env and same-seed determinism run for every registered id in tests/test_envs.py


def test_sine_with_dwell_profile():
    a = 1.0
    t0 = 0.5
    f = 0.7
    assert sine_with_dwell_angle(t0 + 0.25 / f, a, t_start_s=t0) == pytest.approx(a)
    for t in (t0 + 0.75 / f + 0.01, t0 + 0.75 / f + 0.49):
        assert sine_with_dwell_angle(t, a, t_start_s=t0) == pytest.approx(-a)
    assert sine_with_dwell_angle(t0 + 1 / f + 0.5 + 0.01, a, t_start_s=t0) == 0.0
    assert sine_with_dwell_angle(t0 - 0.1, a, t_start_s=t0) == 0.0


def test_fmvss126_criteria_synthetic_trace():
    t0, f, dwell = 0.5, 0.7, 0.5
    t_cos = t0 + 1 / f + dwell
    t_sign = t0 + 0.5 / f
    # yaw rate: +0.3 in the first lobe, first negative peak -0.5 at t_sign + 0.6,
    # then -0.1 at t_cos + 1.0 (YRR 0.2) and -0.06 at t_cos + 1.75 (YRR 0.12)
    knots_t = [0.0, t0, t0 + 0.4, t_sign, t_sign + 0.6, t_cos + 1.0, t_cos + 1.75, t_cos + 2.0]
    knots_r = [0.0, 0.0, 0.3, 0.0, -0.5, -0.1, -0.06, -0.05]
    t = np.unique(np.concatenate([np.arange(0.0, t_cos + 2.0, 0.01), knots_t]))
    r = np.interp(t, knots_t, knots_r)
    y = 2.0 * np.clip(t - t0, 0, None)       # 2.14 m at 1.07 s after BOS
    c = fmvss126_criteria(t, r, y)
    assert c["r_peak_radps"] == pytest.approx(0.5, abs=1e-9)
    assert c["yrr_1_0"] == pytest.approx(0.2, abs=1e-6)
    assert c["yrr_1_75"] == pytest.approx(0.12, abs=1e-6)
    assert c["lateral_displacement_m"] == pytest.approx(2.14, abs=1e-6)
    assert c["passed"]
    # a yaw rate that does not decay fails; a small displacement fails the responsiveness
    r2 = np.interp(t, knots_t, [0.0, 0.0, 0.3, 0.0, -0.5, -0.3, -0.06, -0.05])
    c2 = fmvss126_criteria(t, r2, 0.5 * y)
    assert c2["yrr_1_0"] == pytest.approx(0.6, abs=1e-6)
    assert not c2["pass_yrr_1_0"] and c2["pass_yrr_1_75"] and not c2["pass_lateral"]
    assert not c2["passed"]
    # mirrored manoeuvre (first lobe to the right) gives the same numbers
    c3 = fmvss126_criteria(t, -r, -y, first_lobe_sign=-1.0)
    assert c3["yrr_1_0"] == pytest.approx(c["yrr_1_0"]) and c3["passed"]
    # a run that ends early has no YRR and fails
    c4 = fmvss126_criteria(t[t < t_cos], r[t < t_cos], y[t < t_cos])
    assert c4["yrr_1_0"] is None and not c4["passed"]


def test_amplitude_on_dry_and_snow():
    dry = find_steering_amplitude("dry_asphalt")
    snow = find_steering_amplitude("packed_snow")
    assert dry.target_g == pytest.approx(0.3)
    assert snow.target_g == pytest.approx(snow.ay_max_g / 3)   # 0.3 g not a third of max
    assert 0 < snow.a_deg < dry.a_deg


def test_reference_bounds():
    ref = ReferenceModel(PlanarParams(), 1.9e5, 1.4e5)
    assert ref.understeer_gradient > 0
    v = 22.0
    assert ref.yaw_rate(0.2, v, 0.3) == pytest.approx(0.85 * 0.3 * 9.81 / v)
    assert ref.yaw_rate(-0.2, v, 0.3) == pytest.approx(-0.85 * 0.3 * 9.81 / v)
    assert ref.sideslip_bound(1.0) == pytest.approx(math.atan(0.02 * 9.81))


def test_esc_reduces_yaw_rate_ratio_on_dry():
    res = {}
    for c in ("none", "aware"):
        env = ESCEnv(amplitude_factor=6.5, friction_info="oracle")
        ctl = make_controller(c, env.reference, p_max_pa=env.p_max,
                              rolling_radius_m=env.nominal_rolling_radius_m)
        res[c] = run_esc_episode(env, ctl)["fmvss126"]
    assert res["none"]["yrr_1_0"] > res["aware"]["yrr_1_0"]


def test_right_first_lobe_mirrors_the_manoeuvre():
    """FMVSS 126 S7.9 runs both directions; the symmetric car without ESC mirrors exactly."""
    out = {}
    for lobe in ("left", "right"):
        env = ESCEnv(amplitude_factor=4.0, first_lobe=lobe, yaw_rate_noise_radps=0.0,
                     accel_noise_mps2=0.0, speed_noise_mps=0.0)
        ctl = make_controller("none", env.reference, p_max_pa=env.p_max,
                              rolling_radius_m=env.nominal_rolling_radius_m)
        out[lobe] = run_esc_episode(env, ctl)
    tl, tr = out["left"]["trace"], out["right"]["trace"]
    assert max(tl["steering_wheel_rad"]) > 0 and tl["steering_wheel_rad"][60] > 0 > tr["steering_wheel_rad"][60]
    np.testing.assert_allclose(tr["steering_wheel_rad"], -np.asarray(tl["steering_wheel_rad"]), atol=1e-12)
    np.testing.assert_allclose(tr["yaw_rate_radps"], -np.asarray(tl["yaw_rate_radps"]), atol=1e-6)
    fl, fr = out["left"]["fmvss126"], out["right"]["fmvss126"]
    assert fl["lateral_displacement_m"] > 1.0       # toward the first lobe in both directions
    for k in ("yrr_1_0", "yrr_1_75", "lateral_displacement_m"):
        assert fr[k] == pytest.approx(fl[k], abs=1e-4)
    with pytest.raises(ValueError, match="first_lobe"):
        ESCEnv(first_lobe="up")


def test_esc_eval_runs_both_directions_and_summarises_them():
    from tirenet.bench.esc_eval import format_esc, run_esc_eval

    res = run_esc_eval(surfaces=("dry_asphalt",), controllers=("aware",), amplitude_factors=(2.0,),
                       seeds=(1000,), keep_traces=False)
    cases = res["cases"]
    assert [c["first_lobe"] for c in cases] == ["left", "right"]
    v = res["summary"]["dry_asphalt"]["aware"]["per_seed"]["1000"]
    assert v["n"] == 2 and set(v["passed_by_lobe"]) == {"left", "right"}
    assert v["passed_all"] == all(c["passed"] for c in cases)
    assert v["min_yrr_1_0"] == min(c["yrr_1_0"] for c in cases)
    assert "| dry_asphalt | aware |" in format_esc(res)
    with pytest.raises(ValueError, match="first_lobes"):
        run_esc_eval(first_lobes=("up",))


def test_episode_info_and_observation_space():
    env = ESCEnv(amplitude_factor=1.5)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    a = np.array([0, -1, -1, -1, -1], dtype=np.float32)
    n = 0
    te = tr = False
    while not (te or tr):
        obs, _, te, tr, info = env.step(a)
        assert env.observation_space.contains(obs)
        n += 1
    assert tr and n == env.n_steps == 443
    for k in ("yrr_1_0", "yrr_1_75", "lateral_displacement_m", "passed", "spun"):
        assert k in info["fmvss126"]
    with pytest.raises(RuntimeError):
        env.step(a)


@pytest.mark.parametrize("kwargs", [
    dict(surface="tarmac"), dict(friction_info="psychic"),
    dict(amplitude_factor=0.0), dict(amplitude_factor=7.0), dict(manoeuvre="moose_test"),
    dict(speed_kmh=-5.0), dict(substeps=0), dict(vehicle="sedan"), dict(colour="red"),
    dict(steering_amplitude_deg=-1.0), dict(physics_dt=0.01),
])
def test_bad_options(kwargs):
    with pytest.raises(ValueError):
        ESCEnv(**kwargs)


def test_bad_action():
    env = ESCEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(np.array([2.0, 0, 0, 0, 0]))
    with pytest.raises(ValueError):
        env.step(np.zeros(4))
    with pytest.raises(ValueError):
        make_controller("magic", env.reference)


@pytest.mark.slow
def test_estimated_friction_comes_from_the_state_estimator_and_is_deterministic():
    """friction_info="estimated": production-grade sensors -> VehicleStateEstimator (EKF mu)."""
    def run():
        env = ESCEnv(surface="packed_snow", friction_info="estimated", amplitude_factor=4.0)
        ctl = make_controller("aware", env.reference, p_max_pa=env.p_max)
        info = run_esc_episode(env, ctl, seed=3)
        return info, env
    (a, env), (b, _) = run(), run()
    assert a["fmvss126"] == b["fmvss126"]
    assert a["fmvss126"]["pass_yrr_1_0"] and a["fmvss126"]["pass_yrr_1_75"]
    # the adapted friction moved from the prior towards the snow's (0.3 x the file's)
    assert 0.1 < env.mu_info < 0.7 * env._mu_y_file


def test_esc_env_is_a_factory_of_one_class_per_manoeuvre():
    import gymnasium as gym

    from envs.esc import ESCEnv, LaneChangeEnv, SineWithDwellEnv

    assert type(ESCEnv(surface="dry_asphalt", steering_amplitude_deg=20.0)) is SineWithDwellEnv
    lc = gym.make("tirenet/ESC-v0", manoeuvre="iso3888_2").unwrapped
    assert type(lc) is LaneChangeEnv and isinstance(lc, ESCEnv) and lc.lane_change
    assert type(LaneChangeEnv()) is LaneChangeEnv
    with pytest.raises(ValueError, match="drives 'iso3888_2'"):
        LaneChangeEnv(manoeuvre="sine_with_dwell")
    with pytest.raises(ValueError, match="manoeuvre must be one of"):
        ESCEnv(manoeuvre="slalom")
