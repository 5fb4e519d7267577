"""Point-mass brake physics, the CMBS logic and the CMBS-v0 environment."""

import math

import numpy as np
import pytest

from envs.cmbs import CMBSEnv, run_cmbs_episode
from tirenet.control.cmbs import CMBSController
from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.vehicle.point_mass import BrakeResponse, PointMass


def test_point_mass_stops_at_the_friction_limit_with_delays():
    brake = BrakeResponse()
    car = PointMass(0.0, 27.8, 0.25, 0.001, brake)
    while car.speed_mps > 0:
        car.step(math.inf)
    a = brake.abs_efficiency * 0.25 * G_MPS2
    ideal = 27.8**2 / (2 * a)
    # the dead time adds v0*dead_time; the build-up toward the full command adds
    # less than v0*build_up (the road limit is reached early in the build-up)
    assert ideal + 27.8 * brake.dead_time_s < car.x_m
    assert car.x_m < ideal + 27.8 * (brake.dead_time_s + brake.build_up_s)
    assert car.decel_mps2 <= a + 1e-12


def test_point_mass_never_reverses_or_gains_energy():
    car = PointMass(0.0, 5.0, 1.0, 0.01)
    speeds = []
    for _ in range(300):
        car.step(8.0)
        speeds.append(car.speed_mps)
    assert min(speeds) == 0.0 and all(b <= a for a, b in zip(speeds, speeds[1:]))


def test_critical_distance_grows_when_less_friction_is_believed():
    c = CMBSController()
    d_low, _ = c.critical_distances(27.8, 20.0, 2.4, mu=0.25)
    d_high, _ = c.critical_distances(27.8, 20.0, 2.4, mu=0.8)
    assert d_low > d_high


# check_env and same-seed determinism run for every registered id in tests/test_envs.py


def test_knowing_mu_mitigates_the_paper_crash():
    """Paper scenario (mu = 0.25): assumed 0.8 -> crash; known mu -> 34 % slower impact or none."""
    assumed = run_cmbs_episode(CMBSEnv(config={"mu_road": 0.25, "friction_info": "none"}),
                               CMBSController(), seed=0)
    known = run_cmbs_episode(CMBSEnv(config={"mu_road": 0.25, "friction_info": "oracle"}),
                             CMBSController(), seed=0)
    assert assumed["collision"] and assumed["v_rel_impact_mps"] > 5.0
    if known["collision"]:
        assert known["v_rel_impact_mps"] <= (1 - 0.34) * assumed["v_rel_impact_mps"]
    assert known["min_gap_m"] >= 0.0


def test_impact_speed_is_taken_at_first_contact():
    """Without any braking of the host, the impact speed is the closing speed at contact."""
    env = CMBSEnv(config={"mu_road": 0.25, "radar_noise": False})
    env.reset(seed=0)
    done = False
    while not done:
        _o, _r, term, trunc, info = env.step(np.array([-1.0], dtype=np.float32))
        done = term or trunc
    assert info["collision"]
    # lead decelerates at ~0.95*mu*g from t = 1 s (+ dead time, build-up); host keeps 27.8 m/s
    assert 0 < info["v_rel_impact_mps"] < 27.8
    assert info["host_speed_mps"] == pytest.approx(27.8)
    assert info["v_rel_impact_mps"] == pytest.approx(27.8 - info["lead_speed_mps"], abs=0.05)


@pytest.mark.parametrize(
    "config, match",
    [
        ({"surface": "lava"}, "unknown surface"),
        ({"speed_mps": -5.0}, "speed_mps must be"),
        ({"friction_info": "psychic"}, "unknown friction_info"),
        ({"friction_info": "estimated", "estimation_revolutions": 2}, "estimation_revolutions"),
        ({"mu_road": 0.0}, "mu_road must be > 0"),
    ],
)
def test_bad_options(config, match):
    with pytest.raises(ValueError, match=match):
        CMBSEnv(config=config)


def test_estimated_friction_reads_the_signal_not_the_hidden_friction():
    """The intelligent tire sees the surface only through its signal: changing the hidden
    ``mu_road`` of the same surface (same seed, same signal) changes nothing it says."""
    def given(cfg):
        env = CMBSEnv(config={"surface": "wet_asphalt", "friction_info": "estimated", **cfg})
        _obs, info = env.reset(seed=3)
        return info["mu_given"], info["surface_estimated"], info["revolutions_classified"]

    a, b = given({}), given({"mu_road": 0.25})
    assert a == b
    assert a[2] >= 24
    assert 0.05 < a[0] < 1.5


# ---- measurements only, plants, the truth firewall ------------------------------------

def _full_braking(env, n):
    info = None
    for _ in range(n):
        _o, _r, term, trunc, info = env.step(np.array([1.0], dtype=np.float32))
        if term or trunc:
            break
    return info


@pytest.mark.parametrize("freeze", [False, True])
def test_estimated_friction_follows_the_road_only_through_the_accelerometer(freeze):
    """mu_road changes during an ABS stop: the estimate follows it through the host's
    accelerometer (and its ABS unit's wheel-speed flag); with the accelerometer frozen at
    its last reading it does not."""
    env = CMBSEnv(config={"mu_road": 0.25, "friction_info": "estimated", "lead_brake_time_s": 0.0,
                          "gap_m": 150.0})
    env.reset(seed=5)
    before = _full_braking(env, 60)["mu_given"]          # 3 s of full braking on 0.25
    env.set_mu_road(0.7)
    if freeze:
        held = env._imu.measure(ax_kin=-env.host.dyn.decel_mps2, ay_kin=0.0, yaw_rate=0.0)
        env._imu.measure = lambda **kw: held
    after = _full_braking(env, 30)["mu_given"]
    if freeze:      # it stays with the frozen reading's friction (about 0.25), below 0.7
        assert after < before + 0.02
    else:
        assert after > before + 0.12


def test_abs_unit_flag_comes_from_the_wheel_speed_not_the_road():
    """The ABS unit's flag is set by the measured slip swing of a regulated stop and not
    by steady braking below the limit."""
    from tirenet.control.cmbs import ABSUnitMonitor

    re, dt = 0.31, 0.005
    m = ABSUnitMonitor(re)
    m.reset(25.0 / re)
    v = 25.0
    flags = []
    for _k in range(200):       # steady 0.2 g below the limit: 1 % slip, constant
        v -= 0.2 * 9.81 * dt
        flags.append(m.update(v * 0.99 / re, -0.2 * 9.81, True, dt))
    assert not any(flags[20:])
    for k in range(200):        # ABS cycles at 5 Hz around a 3 % peak slip
        v -= 0.24 * 9.81 * dt
        s = 0.03 * (0.8 + 0.7 * math.sin(2 * math.pi * 5 * k * dt))
        flags.append(m.update(v * (1 - s) / re, -0.24 * 9.81, True, dt))
    assert np.mean(flags[250:]) > 0.9
    assert not m.update(v / re, 0.0, False, dt)          # brake released


def test_cmbs_plant_sets_the_host_car_and_keeps_the_nominal_estimators():
    from tirenet.vehicle.plants import plant_for_seed

    p = plant_for_seed(1000)
    env = CMBSEnv(config={"mu_road": 0.25, "plant": p, "host_sensors": "production"})
    _o, info = env.reset(seed=0)
    gain = env.host.dyn.decel_gain
    assert gain != 1.0 and info["mu_host"] != 0.25 and info["mu_road"] == 0.25
    assert env._abs_unit.re == pytest.approx(env._re_nominal) != env._re_plant
    pop = CMBSEnv(config={"mu_road": 0.25, "plant": "population"})
    a = pop.reset(seed=1)[1]["mu_host"]
    b = pop.reset(seed=2)[1]["mu_host"]
    assert a != b
    with pytest.raises(ValueError, match="plant"):
        CMBSEnv(config={"plant": "mine"})
    with pytest.raises(ValueError, match="host_sensors"):
        CMBSEnv(config={"friction_info": "estimated", "host_sensors": "ideal"})


def test_cmbs_estimated_firewall_on_a_population_plant():
    """The truth firewall: the episode runs with the truth strict and completes; nothing
    outside scoring read it."""
    from tirenet.truth import reads_outside_scoring
    from tirenet.vehicle.plants import plant_for_seed

    reads_outside_scoring()
    env = CMBSEnv(config={"mu_road": 0.25, "friction_info": "estimated", "plant": plant_for_seed(1003),
                          "road_grade": "random", "duration_s": 6.0})
    info = env.run_controller(CMBSController(), seed=7)
    assert info["time_s"] > 1.0 and env.truth.fields()
    assert reads_outside_scoring() == []
    assert "mu_host" in info and info["mu_host"] != info["mu_road"]


def test_cmbs_firewall_catches_a_controller_that_reads_the_truth():
    """The firewall test can fail: code that reads env.truth during the episode raises."""
    from tirenet.truth import TruthAccessError, reads_outside_scoring

    env = CMBSEnv(config={"mu_road": 0.25, "friction_info": "estimated", "duration_s": 2.0})
    env.reset(seed=0)
    with pytest.raises(TruthAccessError):
        _ = env.truth.mu_host
    assert reads_outside_scoring() == [("CMBSEnv", "mu_host")]


def test_cmbs_population_bench_smoke():
    from tirenet.bench.cmbs import format_cmbs_population, run_cmbs_population

    res = run_cmbs_population(seeds=(3,), modes=("none", "oracle"))
    assert {r["friction_info"] for r in res["rows"]} == {"none", "oracle"}
    assert res["summary"]["none"]["cut"]["median"] == 0.0
    assert "oracle" in format_cmbs_population(res)
