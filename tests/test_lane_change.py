"""ISO 3888-2 course, preview driver and the lane change of ESC-v0."""

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from envs.esc import ESCEnv, run_esc_episode
from tirenet.bench.lane_change import format_lane_change, run_lane_change
from tirenet.control.esc import make_controller
from tirenet.vehicle.driver import (BodyFootprint, CourseMonitor, DriverParams, ISO3888Course,
                                    PreviewDriver)
from tirenet.vehicle.two_track import PlanarParams, TwoTrackVehicle


def _run(surface, speed_kmh, controller="none", seed=0, **kw):
    mode = {"aware": "oracle"}.get(controller, "none")
    env = ESCEnv(surface=surface, manoeuvre="iso3888_2", speed_kmh=speed_kmh,
                 friction_info=mode, **kw)
    ctl = make_controller(controller, env.reference, p_max_pa=env.p_max,
                          rolling_radius_m=env.nominal_rolling_radius_m)
    return run_esc_episode(env, ctl, seed=seed)


@pytest.mark.parametrize("w", [1.6, 1.8, 2.5])
def test_course_geometry_matches_iso3888_2_table1(w):
    c = ISO3888Course(w)
    assert c.lengths_m == (12.0, 13.5, 11.0, 12.5, 12.0)
    assert c.length_m == pytest.approx(61.0)
    np.testing.assert_allclose(c.starts_m, [0, 12, 25.5, 36.5, 49, 61])
    w1, w3, w5 = c.widths_m
    assert w1 == pytest.approx(1.1 * w + 0.25)
    assert w3 == pytest.approx(w + 1.0)
    assert w5 == pytest.approx(max(1.3 * w + 0.25, 3.0))
    (r1, l1), (r3, l3), (r5, l5) = c.lane_limits_m
    assert (r1, l1) == pytest.approx((-w1 / 2, w1 / 2))
    assert r3 == pytest.approx(l1 + 1.0) and l3 - r3 == pytest.approx(w3)   # 1 m offset
    assert r5 == pytest.approx(r1) and l5 - r5 == pytest.approx(w5)         # common right line
    right, left = c.limits(np.array([-1.0, 6.0, 20.0, 30.0, 40.0, 55.0, 62.0]))
    assert np.isnan(right[[0, 2, 4, 6]]).all() and np.isnan(left[[0, 2, 4, 6]]).all()
    assert right[1] == pytest.approx(r1) and left[3] == pytest.approx(l3)
    assert left[5] == pytest.approx(l5)


def test_exit_lane_minimum_width():
    # 1.3*1.8 + 0.25 = 2.59 m < 3 m: the exit lane is 3 m wide
    assert ISO3888Course(1.8).widths_m[2] == pytest.approx(3.0)


def test_centreline_keeps_the_car_inside_the_lanes():
    fp = BodyFootprint()
    c = ISO3888Course(fp.width_m)
    for lane, (xa, xb) in enumerate(((0.0, 12.0), (25.5, 36.5), (49.0, 61.0))):
        x = np.linspace(xa, xb, 200)
        y = c.centreline(x)
        right_m, left_m = c.lane_limits_m[lane]
        assert np.all(y - fp.width_m / 2 >= right_m - 1e-9) and np.all(y + fp.width_m / 2 <= left_m + 1e-9)
    assert c.centreline(-5.0) == pytest.approx(0.0)
    assert c.centreline(30.0) == pytest.approx(c.lane_centres_m[1])


def test_violations_of_a_body_rectangle():
    fp, p = BodyFootprint(), PlanarParams()
    c = ISO3888Course(fp.width_m)
    assert c.violations(fp.corners(6.0, 0.0, 0.0, p)) == []
    hit = c.violations(fp.corners(6.0, 0.3, 0.0, p))
    assert [(s, side) for s, side, _ in hit] == [(1, "left")]
    assert hit[0][2] == pytest.approx(0.3 + fp.width_m / 2 - c.widths_m[0] / 2)
    # only the part of the body inside a coned section counts: a car in section 2
    # (open) far to the left hits nothing
    assert c.violations(fp.corners(19.0, 2.0, 0.0, p)) == []


def test_slow_straight_drive_through_the_entry_lane_hits_no_cone():
    veh = TwoTrackVehicle(None, "dry_asphalt")
    fp = BodyFootprint()
    course = ISO3888Course(fp.width_m)
    mon = CourseMonitor(course, fp, veh.params)
    veh.reset(30.0 / 3.6)
    x0 = -(2.0 + mon.front_m)
    while veh.x_m + x0 < 12.0:
        veh.step(0.0, None, 10)
        mon.update(veh.x_m + x0, veh.y_m, veh.psi_rad, veh.vx_mps, veh.beta_rad)
    assert mon.cone_hits == 0 and mon.max_penetration_m == 0.0
    assert mon.entry_speed_mps == pytest.approx(30.0 / 3.6, rel=0.01)


def test_driver_rate_limit_and_delay():
    veh = TwoTrackVehicle()
    cf, cr = veh.axle_cornering_stiffness_npr()
    dp = DriverParams()
    drv = PreviewDriver(ISO3888Course(), veh.params, cf, cr, dp, dt=1e-3)
    # 2 m right of a straight line: the driver steers left, but only after the delay
    first = [drv.step(-20.0, -2.0, 0.0, 20.0) for _ in range(300)]
    n_delay = int(round(dp.delay_s / 1e-3))
    assert all(a == 0.0 for a in first[:n_delay]) and first[-1] > 0.0
    assert np.max(np.abs(np.diff(first))) <= dp.rate_limit_radps * 1e-3 + 1e-12


def test_driver_alone_passes_at_low_speed_on_dry():
    r = _run("dry_asphalt", 40.0)["iso3888_2"]
    assert r["passed"] and r["finished"] and r["cone_hits"] == 0
    assert r["entry_speed_kmh"] == pytest.approx(40.0, rel=0.01)
    assert r["exit_speed_kmh"] < r["entry_speed_kmh"]           # coasting
    assert r["max_deviation_m"] < 0.6 and r["max_abs_beta_deg"] < 5.0


def test_fast_entry_on_packed_snow_hits_cones_without_esc():
    r = _run("packed_snow", 55.0)["iso3888_2"]
    assert not r["passed"] and r["cone_hits"] >= 1
    assert r["max_deviation_m"] > 1.0       # the car cannot follow the line on snow


def test_observation_and_progress():
    lc = ESCEnv(manoeuvre="iso3888_2", speed_kmh=60.0)
    swd = ESCEnv(steering_amplitude_deg=20.0)
    assert lc.observation_space.shape == swd.observation_space.shape == (17,)
    obs, info = lc.reset(seed=0)
    assert obs[13] == 0.0 and info["course_progress"] == 0.0
    a = np.array([0.0, -1, -1, -1, -1], dtype=np.float32)
    prog = []
    for _ in range(150):
        obs, _, te, tr, info = lc.step(a)
        assert lc.observation_space.contains(obs)
        prog.append(obs[13])
        if te or tr:
            break
    assert np.all(np.diff(prog) >= 0.0) and prog[-1] > 0.15     # 1.5 s at 60 km/h: 13 m in
    assert info["A_deg"] is None


def test_check_env_and_same_seed_same_rollout():
    env = ESCEnv(manoeuvre="iso3888_2", speed_kmh=50.0, surface="packed_snow")
    check_env(env, skip_render_check=True)

    def roll():
        env.action_space.seed(3)
        out = [env.reset(seed=7)[0]]
        for _ in range(80):
            o, r, te, tr, _ = env.step(env.action_space.sample())
            out.append(np.append(o, r))
            if te or tr:
                break
        return out

    a, b = roll(), roll()
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("kwargs", [
    dict(manoeuvre="moose_test"), dict(manoeuvre="iso3888_2", speed_kmh=-10.0),
    dict(manoeuvre="iso3888_2", speed_kmh=0.0), dict(manoeuvre="iso3888_2", footprint="wide"),
    dict(manoeuvre="iso3888_2", driver={"preview_time_s": 1.0}),
    dict(manoeuvre="iso3888_2", cone_penalty=-1.0),
    dict(manoeuvre="iso3888_2", footprint=BodyFootprint(length_m=3.0)),
    dict(manoeuvre="iso3888_2", driver=DriverParams(max_angle_rad=math.radians(720.0))),
])
def test_bad_options(kwargs):
    with pytest.raises(ValueError):
        ESCEnv(**kwargs)


@pytest.mark.parametrize("make", [
    lambda: ISO3888Course(vehicle_width_m=0.1), lambda: ISO3888Course(vehicle_width_m=float("nan")),
    lambda: BodyFootprint(width_m=-1.8), lambda: DriverParams(preview_time_s=0.0),
    lambda: DriverParams(delay_s=-0.1), lambda: DriverParams(lane_use=1.5),
    lambda: ISO3888Course().centreline(1.0, lane_use=-0.1),
    lambda: run_lane_change(controllers=("psychic",)),
    lambda: run_lane_change(speeds_kmh=[-30.0]),
    lambda: run_lane_change(speeds_kmh={"packed_snow": [30.0]}),
])
def test_bad_course_driver_and_bench_options(make):
    with pytest.raises(ValueError):
        make()


def test_lane_change_bench_small_sweep():
    res = run_lane_change(surfaces=("dry_asphalt",), controllers=("none",),
                          speeds_kmh=[40.0, 70.0], plants="exact", seeds=(1000,))
    s = res["summary"]["dry_asphalt"]["none"]["per_seed"]["1000"]
    assert s["max_pass_kmh"] == 40.0 and s["clean_up_to_kmh"] == 40.0 and s["n_runs"] == 2
    assert res["summary"]["dry_asphalt"]["none"]["max_pass"]["median"] == 40.0
    assert res["traces"]["dry_asphalt"]["speed_kmh"] == 70.0    # the first failing speed
    md = format_lane_change(res)
    assert "| dry_asphalt | none | 40 [40, 40] (worst 40, n=1) |" in md and "exact model" in md
    assert "Entry speeds run: dry_asphalt 40, 70 km/h." in md     # the grid is stated
