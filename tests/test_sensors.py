"""Sensor models: gravity components, noise statistics, wheel-speed quantisation, faults."""

import math

import numpy as np
import pytest

from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.vehicle.sensors import (IMU, IMUSpec, PressureSensors, SteeringSensor,
                                     WheelSpeedSensors, WheelSpeedSpec, inject_fault,
                                     specific_force)


def test_specific_force_grade_bank_roll_pitch():
    th, ph = math.radians(3.0), math.radians(2.0)
    f = specific_force(0.0, 0.0, th, ph)
    assert f[0] == pytest.approx(G_MPS2 * math.sin(th))            # uphill: +x
    assert f[1] == pytest.approx(G_MPS2 * math.cos(th) * math.sin(ph))  # left side up: +y
    assert np.linalg.norm(f) == pytest.approx(G_MPS2)
    # body angles add to the road's
    f2 = specific_force(-3.0, 1.0, 0.0, 0.0, pitch_rad=th, roll_rad=ph)
    assert f2[0] == pytest.approx(-3.0 + G_MPS2 * math.sin(th))
    assert f2[1] == pytest.approx(1.0 + G_MPS2 * math.cos(th) * math.sin(ph))


def test_imu_ideal_and_iso_pitch_rate():
    imu = IMU(IMUSpec.ideal(), rng=np.random.default_rng(0))
    m = imu.measure(ax_kin=-2.0, ay_kin=0.5, yaw_rate=0.1, pitch_rate=0.2, roll_rate=-0.1)
    np.testing.assert_allclose(m.gyro_radps, [-0.1, -0.2, 0.1])     # ISO q = -nose-up rate
    np.testing.assert_allclose(m.accel_mps2, [-2.0, 0.5, G_MPS2])


def test_imu_noise_bias_statistics_and_seed():
    spec = IMUSpec()
    a, b = IMU(spec, rng=np.random.default_rng(5)), IMU(spec, rng=np.random.default_rng(5))
    xa = np.array([a.measure(ax_kin=0.0, ay_kin=0.0, yaw_rate=0.0).gyro_radps for _ in range(4000)])
    xb = np.array([b.measure(ax_kin=0.0, ay_kin=0.0, yaw_rate=0.0).gyro_radps for _ in range(4000)])
    np.testing.assert_array_equal(xa, xb)                           # Generator only
    assert np.std(xa[:, 2]) == pytest.approx(spec.gyro_noise_radps, rel=0.1)
    np.testing.assert_allclose(np.mean(xa, axis=0), a.gyro_bias, atol=5e-4)
    with pytest.raises(ValueError):
        IMU(spec, rng=np.random.RandomState(0))


def _run_wheel(spec, omega, n_read=50, dt=1e-3, sub=10, seed=0):
    s = WheelSpeedSensors(1, spec, rng=np.random.default_rng(seed))
    s.reset(omega[0])
    out = []
    for k in range(n_read):
        for j in range(sub):
            s.advance(np.array([omega[min(k * sub + j, len(omega) - 1)]]), dt)
        out.append(s.read()[0])
    return np.array(out)


def test_wheel_speed_quantisation_and_noise():
    w = 50.0                                                       # ~19.5 m/s at R 0.39 m
    ideal = _run_wheel(WheelSpeedSpec.ideal(48), [w])
    np.testing.assert_allclose(ideal[2:], w, rtol=2e-3)
    noisy = _run_wheel(WheelSpeedSpec(), [w])
    err = noisy[2:] / w - 1.0
    assert np.std(err) < 0.01 and abs(np.mean(err)) < 2e-3
    # a very slow wheel (fewer edges than reads) is bounded by the edge gap, then 0
    slow = _run_wheel(WheelSpeedSpec.ideal(48), [0.0], n_read=20)
    assert slow[-1] == 0.0


def test_steering_pressure_and_faults():
    rng = np.random.default_rng(1)
    st = SteeringSensor(rng=rng)
    assert abs(st.measure(0.3) - 0.3) < math.radians(0.5)
    pr = PressureSensors(rng=rng)
    assert np.all(pr.measure(np.zeros(4)) >= 0.0)
    x = np.array([1.0, 2.0, 3.0])
    assert np.isnan(inject_fault(x, "nan", index=1)[1])
    assert inject_fault(x, "dropout", index=0)[0] == 0.0
    assert inject_fault(x, "stuck", held=np.array([9.0, 9.0, 9.0]), index=2)[2] == 9.0
    with pytest.raises(ValueError):
        inject_fault(x, "melted")


def test_wheel_speed_reading_lag_matches_the_observer_model():
    """A decelerating wheel reads high by about accel * wheel_reading_lag."""
    from tirenet.estimation.observers import wheel_reading_lag

    re, dt, a = 0.39, 0.01, -3.0                                   # m, s, m/s^2
    n = 120
    v = 4.0 + a * 1e-3 * np.arange(n * 10)                         # 4 -> 0.4 m/s in 1.2 s
    omega = v / re
    s = WheelSpeedSensors(1, WheelSpeedSpec.ideal(48), rng=np.random.default_rng(0))
    s.reset(omega[0])
    bias, pred = [], []
    for k in range(n):
        for j in range(10):
            s.advance(np.array([omega[k * 10 + j]]), 1e-3)
        w = s.read()[0]
        if 30 <= k < 90 and w > 0:                                 # 3.1 -> 1.3 m/s
            bias.append(w * re - v[k * 10 + 9])
            pred.append(-a * wheel_reading_lag(w, dt, 2 * math.pi / 48))
    bias, pred = np.array(bias), np.array(pred)
    assert np.mean(bias) > 0.03                                    # the reading lags
    assert abs(np.mean(bias - pred)) < 0.3 * np.mean(bias)         # the model explains it


def test_wheel_speed_advance_checks_shape():
    s = WheelSpeedSensors(4, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="shape"):
        s.advance(np.zeros(3), 1e-3)


@pytest.mark.parametrize("order", ["benches", "esc"])
def test_car_sensor_suite_draws_as_the_sensors_wired_by_hand(order):
    """The suite's readings equal the four sensors wired by hand in its documented draw
    order (``benches``: steering before pressure sensor at construction, pressure before
    steering per frame; ``esc`` the reverse), bit for bit; the two orders differ."""
    from tirenet.errors import InputError
    from tirenet.vehicle.sensors import BodyAttitudeModel, CarSensorSuite
    from tirenet.vehicle.two_track import TwoTrackVehicle

    veh = TwoTrackVehicle()
    veh.reset(20.0)
    suite = CarSensorSuite(veh, np.random.default_rng(5), draw_order=order)
    rng = np.random.default_rng(5)
    imu, wss = IMU(rng=rng), WheelSpeedSensors(4, rng=rng)
    wss.reset(veh.omega_radps)
    if order == "benches":
        sws, prs = SteeringSensor(rng=rng), PressureSensors(rng=rng)
    else:
        prs, sws = PressureSensors(rng=rng), SteeringSensor(rng=rng)
    body = BodyAttitudeModel()
    other = CarSensorSuite(veh, np.random.default_rng(5),
                           draw_order="esc" if order == "benches" else "benches")
    differs = False
    for k in range(5):
        for _ in range(10):
            veh.step(0.02, np.full(4, 1.0e6 * (k % 2)), 1)     # braked in every other frame
            suite.advance(veh)
            other.advance(veh)
            wss.advance(veh.omega_radps, veh.dt)
        f = suite.frame(veh, 0.3, 0.01, afs_rad=0.01)
        g = other.frame(veh, 0.3, 0.01, afs_rad=0.01)
        roll, pitch, rr, pr = body.step(veh.ax_mps2, veh.ay_mps2, 0.01)
        im = imu.measure(ax_kin=veh.ax_mps2, ay_kin=veh.ay_mps2, yaw_rate=veh.yaw_rate_radps,
                         pitch_rad=pitch, roll_rad=roll, roll_rate=rr, pitch_rate=pr)
        rd = wss.read()
        if order == "benches":
            pm, sw = prs.measure(veh.pressure_pa), sws.measure(0.3)
        else:
            sw, pm = sws.measure(0.3), prs.measure(veh.pressure_pa)
        assert np.array_equal(f.gyro_radps, im.gyro_radps) and np.array_equal(f.accel_mps2, im.accel_mps2)
        assert np.array_equal(f.wheel_speed_radps, rd) and np.array_equal(f.pressure_pa, pm)
        assert f.steering_wheel_rad == sw and f.afs_rad == 0.01 and f.drive_torque_nm is None
        differs = differs or not (np.array_equal(f.pressure_pa, g.pressure_pa)
                                  and f.steering_wheel_rad == g.steering_wheel_rad)
    assert differs
    with pytest.raises(InputError, match="draw_order"):
        CarSensorSuite(veh, np.random.default_rng(0), draw_order="random")
