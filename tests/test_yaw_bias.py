"""The yaw-rate gyro offset is learned from the rear wheels only while they roll freely."""

import math

import numpy as np

from tirenet.bench.observers import score, simulate
from tirenet.estimation.vehicle_state import (SC_YAWB, YAW_BIAS_MAX_RADPS, SensorFrame,
                                              VehicleStateEstimator)
from tirenet.vehicle.plants import bench_plant

G = 9.81


def _straight(est, n, v, gyro_r, rl_slip=None, p_rl=0.0):
    """``n`` frames of straight driving at ``v`` [m/s]; ``rl_slip(i)`` the rear-left wheel's
    slip ratio at frame ``i`` (its reading only; a wheel recovering below the pressure
    threshold)."""
    re = est.re
    for i in range(n):
        w = np.full(4, v / re)
        if rl_slip is not None:
            w[2] *= 1.0 + rl_slip(i)
        est.step(SensorFrame(np.array([0.0, 0.0, gyro_r]), np.array([0.0, 0.0, G]), w, 0.0,
                             np.array([0.0, 0.0, p_rl, 0.0])))
    return float(est.state["scalars"][SC_YAWB])


def test_offset_learned_in_free_rolling():
    est = VehicleStateEstimator()
    b = _straight(est, 1500, 20.0, math.radians(0.5))
    assert abs(b - math.radians(0.5)) < math.radians(0.05)


def test_recovering_rear_wheel_is_not_a_gyro_offset():
    # a rear wheel released at slip -0.4 below the pressure threshold, recovering over
    # 0.3 s (as the ESC's inner-rear braking on snow, tuning seed 32): its speed difference
    # is up to 10 rad/s of "yaw rate"; the gyro has no offset
    est = VehicleStateEstimator()
    _straight(est, 200, 20.0, 0.0)
    b = _straight(est, 40, 20.0, 0.0, rl_slip=lambda i: -0.4 * max(1.0 - i / 30.0, 0.0),
                  p_rl=0.2e6)
    assert abs(b) < math.radians(0.05)


def test_offset_is_bounded():
    est = VehicleStateEstimator()
    b = _straight(est, 1500, 20.0, math.radians(5.0))
    assert abs(b) <= YAW_BIAS_MAX_RADPS + 1e-12


def test_snow_sine_with_dwell_tuning_seed_32_sideslip():
    # main at a3044ab: sideslip RMS 8.2 deg (an offset of -0.24 rad/s learned from the
    # ESC's released inner rear wheel); target 1 deg on packed snow
    run = simulate("sine_with_dwell", "packed_snow", seed=32, plant=bench_plant("population", 32))
    sc = score(run, "sine_with_dwell")
    assert sc["sideslip_rms_deg"] < 1.0
    assert sc["yaw_rate_rms_dps"] < 0.5
