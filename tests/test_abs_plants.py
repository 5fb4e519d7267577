"""ABS-v0 with plants, car sensors and the truth firewall."""

from pathlib import Path

import numpy as np
import pytest

from envs.abs import ABSEnv
from tirenet.control.abs import BoschABS, FrictionAwareABS
from tirenet.truth import TruthAccessError, reads_outside_scoring, scoring
from tirenet.vehicle.plants import NOMINAL_PLANT, Plant, plant_for_seed

DATA = Path(__file__).parent / "data" / "abs_v0_main_79152f2.npz"

# the cases recorded on main at 79152f2 (before plants and sensors) with seed 1234
MAIN_CASES = {
    "none_dry_bosch": dict(friction_info="none"),
    "oracle_snow_fa": dict(friction_info="oracle", surface="packed_snow"),
    "est_dry_snow_fa": dict(friction_info="estimated", surface="dry_asphalt", surface_after="packed_snow",
                            jump_at_m=15.0),
    "est_ice_obs_fa": dict(friction_info="estimated", surface="ice", speed_signal="observer",
                           accel_bias_mps2=0.1, max_time_s=3.0),
}


def _roll(env: ABSEnv, ctl, seed: int, options=None):
    obs, info = env.reset(seed=seed, options=options)
    ctl.reset()
    out, rew = [obs], []
    done = False
    while not done:
        p = ctl.act(env.measurements())
        obs, r, te, tr, info = env.step(env.pressure_to_action(np.clip(p, 0, env.p_max)))
        out.append(obs)
        rew.append(r)
        done = te or tr
    return np.array(out), np.array(rew), info


def _ctl(name: str, env: ABSEnv):
    if name.endswith("bosch"):
        return BoschABS(env.params, re_m=env.re_m)
    return FrictionAwareABS(env.params, re_m=env.re_m, tire=env.nominal_tire)


@pytest.mark.parametrize("name", list(MAIN_CASES))
def test_plant_none_is_bit_identical_to_main(name):
    """plant=None (and sensors="ideal") keeps the episodes of main at 79152f2 (before plants): the
    observations and rewards of tests/data/abs_v0_main_79152f2.npz, recorded there with
    the same controllers and seed."""
    ref = np.load(DATA)
    env = ABSEnv(**MAIN_CASES[name])
    obs, rew, _ = _roll(env, _ctl(name, env), 1234)
    assert np.array_equal(obs, ref[name + "_obs"])
    assert np.array_equal(rew, ref[name + "_rew"])


def test_nominal_plant_instance_equals_plant_none():
    a = ABSEnv(surface="wet_asphalt", friction_info="estimated")
    b = ABSEnv(surface="wet_asphalt", friction_info="estimated", plant=NOMINAL_PLANT)
    oa, ra, ia = _roll(a, _ctl("fa", a), 5)
    ob, rb, ib = _roll(b, _ctl("fa", b), 5)
    np.testing.assert_allclose(oa, ob, rtol=0, atol=1e-6)
    assert ia["bound_m"] == pytest.approx(ib["bound_m"], rel=1e-12)


def test_population_plants_drive_their_own_car_and_report_their_bound():
    env = ABSEnv(surface="packed_snow", friction_info="oracle", plant="population")
    bounds, oracles = set(), set()
    for seed in range(3):
        _, info = env.reset(seed=seed)
        bounds.add(round(info["bound_m"], 6))
        oracles.add(round(info["oracle_mu"][0], 6))
        assert info["plant"] == "population"
        assert info["mu_info"] == pytest.approx(info["oracle_mu"][0])     # the plant's true peak
        with scoring():
            assert not env.truth.plant.is_nominal
            assert env.vehicle.params.mass_kg == pytest.approx(env.params.mass_kg * env.truth.plant.mass_factor)
    assert len(bounds) == 3 and len(oracles) == 3
    # the car keeps the nominal: its rolling radius and params do not follow the plant
    assert env.params.mass_kg == 1500.0
    nominal = ABSEnv(surface="packed_snow")
    assert env.re_m == nominal.re_m
    # a fixed plant per reset (the benches' plant_for_seed), simulator built once and kept
    p = plant_for_seed(1000)
    _, i1 = env.reset(seed=1, options={"plant": p})
    with scoring():
        v1 = env.vehicle
    _, i2 = env.reset(seed=2, options={"plant": p})
    with scoring():
        assert env.vehicle is v1
    assert i1["bound_m"] == i2["bound_m"] and i1["plant"] == p.label
    with pytest.raises(ValueError, match="plant"):
        ABSEnv(plant="mars")
    with pytest.raises(ValueError, match="reset options"):
        env.reset(seed=0, options={"surface": "ice"})


def test_same_seed_population_rollouts_repeat():
    env = ABSEnv(surface="gravel", friction_info="estimated", plant="population", sensors="car",
                 speed_signal="observer")
    a = _roll(env, _ctl("fa", env), 11)
    b = _roll(env, _ctl("fa", env), 11)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def _firewall_episode(env: ABSEnv, ctl) -> dict:
    with scoring():
        env.truth.set_strict(True)
    reads_outside_scoring()                    # clear
    _, _, info = _roll(env, ctl, 1000, options={"plant": plant_for_seed(1000)})
    return info


@pytest.mark.parametrize("sensors", ["ideal", "car"])
def test_truth_firewall_estimated_episode_on_a_population_plant(sensors):
    """The truth firewall: estimated friction and observer speed on a population plant, with
    the truth strict: the stop completes and nothing read the truth outside scoring."""
    env = ABSEnv(surface="packed_snow", friction_info="estimated", speed_signal="observer",
                 sensors=sensors, max_time_s=30.0, plant="population")
    ctl = FrictionAwareABS(env.params, re_m=env.re_m, tire=env.nominal_tire)
    info = _firewall_episode(env, ctl)
    assert "stopping_distance_m" in info
    assert reads_outside_scoring() == []


class _PeekingABS(FrictionAwareABS):
    """A friction-aware ABS that reads the true speed (what the firewall must catch)."""

    def __init__(self, env: ABSEnv) -> None:
        super().__init__(env.params, re_m=env.re_m, tire=env.nominal_tire)
        self.env = env

    def act(self, m):
        v = self.env.truth.speed_mps
        return super().act(type(m)(m.time_s, m.wheel_speed_radps, v, m.accel_mps2, m.pressure_pa, m.mu))


def test_truth_firewall_catches_a_controller_that_reads_the_truth():
    env = ABSEnv(surface="packed_snow", friction_info="estimated", speed_signal="observer",
                 sensors="car", max_time_s=30.0)
    with pytest.raises(TruthAccessError, match="speed_mps"):
        _firewall_episode(env, _PeekingABS(env))
    assert reads_outside_scoring() == [("ABSEnv", "speed_mps")]
    # ... and the old way of building the controllers (from the simulator) as well
    with pytest.raises(TruthAccessError, match="vehicle"):
        BoschABS(env.params, re_m=env.vehicle.re_m)
    assert reads_outside_scoring() == [("ABSEnv", "vehicle")]
    # counted, not raised, when not strict
    with scoring():
        env.truth.set_strict(False)
    _ = env.vehicle
    assert reads_outside_scoring() == [("ABSEnv", "vehicle")]


def test_car_sensors_quantised_bursty_and_noisy():
    env = ABSEnv(surface="dry_asphalt", sensors="car", max_time_s=1.0)
    env.reset(seed=3)
    ideal = ABSEnv(surface="dry_asphalt", max_time_s=1.0)
    ideal.reset(seed=3)
    frames, speeds, p_err = [], [], []
    a = env.pressure_to_action(np.full(2, 4e6))
    for _ in range(80):
        env.step(a)
        o, _, _, _, _ = ideal.step(a)
        m, mi = env.measurements(), ideal.measurements()
        frames.append(m.wheel_speed_time_s)
        speeds.append(m.wheel_speed_radps * env.re_m * 3.6 * 100.0)
        p_err.append(m.pressure_pa - mi.pressure_pa)
    speeds = np.array(speeds)
    assert np.allclose(speeds, np.round(speeds), atol=1e-6)             # 0.01 km/h steps
    t = np.unique(frames)
    gaps = np.diff(t)
    assert 0.009 < gaps.mean() < 0.016 and gaps.std() > 0.002           # bursty, ~12 ms
    assert len(t) < len(frames)                                          # some steps see no new frame
    p_err = np.array(p_err)
    assert 0.005e6 < np.std(p_err) < 0.1e6                               # pressure noise and scale
    # the ideal default has none of it
    mi = ideal.measurements()
    assert mi.wheel_speed_time_s is None
    with pytest.raises(ValueError, match="sensors"):
        ABSEnv(sensors="perfect")


def test_can_wheel_speed_sensor_statistics():
    from tirenet.vehicle.sensors import CanWheelSpeeds

    s = CanWheelSpeeds(2, 0.3, rng=np.random.default_rng(0))
    s.reset(0.0, np.full(2, 20.0 / 0.3))
    t = np.arange(1, 60001) * 1e-3
    times, vals = [], []
    for k in range(t.size):                    # read at every 1 ms sample: every frame seen
        w, tf = s.sample(t[k:k + 1], np.full((1, 2), 20.0 / 0.3))
        if not times or tf > times[-1]:
            times.append(tf)
            vals.append(w[0] * 0.3)
    gaps = np.diff(times)
    assert gaps.mean() == pytest.approx(0.01206, rel=0.05)             # comma2k19: 12.06 ms
    assert gaps.std() == pytest.approx(0.00414, rel=0.2)               # 4.14 ms
    assert np.std(vals) == pytest.approx(0.03, rel=0.15)


def test_vec_env_plant_fixed_and_population_refused():
    from envs.abs_vec import ABSVecEnv

    with pytest.raises(ValueError, match="population"):
        ABSVecEnv(4, plant="population")
    p = plant_for_seed(1001)
    venv = ABSVecEnv(4, plant=p, friction_info="oracle", speed_noise_mps=0.0, accel_noise_mps2=0.0,
                     surfaces=("wet_asphalt",), v0_kmh=80.0, seed=0)
    single = ABSEnv(surface="wet_asphalt", v0_kmh=80.0, plant=p, friction_info="oracle",
                    speed_noise_mps=0.0, accel_noise_mps2=0.0)
    o1, info = single.reset(seed=0)
    ov = venv.reset()
    np.testing.assert_allclose(ov[0], o1, rtol=0, atol=1e-6)             # nominal-radius speeds, oracle
    assert venv.bound(0) == pytest.approx(info["bound_m"], rel=1e-9)
    a = np.tile(single.pressure_to_action(np.full(2, 3e6)), (4, 1))
    for _ in range(50):
        o1, *_ = single.step(a[0])
        ov, *_ = venv.step(a)
    np.testing.assert_allclose(ov[0], o1, rtol=0, atol=1e-5)
    assert isinstance(p, Plant)


_EST_MAIN = Path(__file__).parent / "data" / "abs_v0_main_fbfb540_estimated.npz"
_EST_CASES = {
    "est_car_obs_jump": (dict(surface="dry_asphalt", surface_after="packed_snow", jump_at_m=15.0), None),
    "est_car_obs_pop": (dict(surface="wet_asphalt", accel_bias_mps2=0.1), 1003),
}


@pytest.mark.parametrize("name", sorted(_EST_CASES))
def test_compiled_measurement_stage_gives_mains_episodes(name):
    """ABS-v0's estimated friction, observer and car sensors run compiled
    (envs._abs_meas); the episodes are bit-identical to main at fbfb540 (Python estimator
    feed and sensors), recorded with the friction-aware ABS on seed 1000: a jump and a
    population plant with an accelerometer offset."""
    kw, plant_seed = _EST_CASES[name]
    env = ABSEnv(friction_info="estimated", sensors="car", speed_signal="observer",
                 estimator_change_points=20, **kw)
    ctl = FrictionAwareABS(env.params, re_m=env.re_m, tire=env.nominal_tire)
    opts = {"plant": plant_for_seed(plant_seed)} if plant_seed is not None else None
    obs, _ = env.reset(seed=1000, options=opts)
    ctl.reset()
    got, rew = [obs], [0.0]
    done = False
    while not done:
        p = ctl.act(env.measurements())
        obs, r, te, tr, _ = env.step(env.pressure_to_action(np.clip(p, 0, env.p_max)))
        got.append(obs)
        rew.append(r)
        done = te or tr
    ref = np.load(_EST_MAIN)
    np.testing.assert_array_equal(np.array(got), ref[name + "_obs"])
    np.testing.assert_array_equal(np.array(rew), ref[name + "_reward"])
