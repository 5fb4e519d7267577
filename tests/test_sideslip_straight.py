"""The sideslip EKF's straight-driving bound (fusion cycles: slip-angle runaway)."""

import math

import numpy as np

from tirenet.estimation import observers as ob
from tirenet.estimation import vehicle_state as vs
from tirenet.estimation.vehicle_state import SensorFrame, VehicleStateEstimator
from tirenet.vehicle.sensors import specific_force


def _straight(est, v, n, r=0.0, steer=0.0):
    prm = ob.ObserverParams()
    f = specific_force(0.0, r * v, 0.0, 0.0, pitch_rad=0.0, roll_rad=prm.roll_gradient * r * v)
    e = None
    for _ in range(n):
        e = est.step(SensorFrame(np.array([0.0, 0.0, r]), f, np.full(4, v / est.re), steer,
                                 np.zeros(4)))
    return e


def _diverge(est, vy, mu):
    """The state the fusion cycle's tuning seed 3 reached after a bend near the limit."""
    x, P = est._st[6], est._st[7]
    x[0], x[2] = vy, mu
    P[0, 0] = 4.0


def test_runaway_sideslip_on_a_straight_is_pulled_back():
    est = VehicleStateEstimator()
    v = 25.0
    _straight(est, v, 300)
    _diverge(est, 4.0, 0.145)
    e = _straight(est, v, 50)                       # 0.5 s
    assert abs(e.vy_mps) <= vs.VY_STRAIGHT_GATE * vs.VY_STRAIGHT_STD_MPS
    assert abs(e.slip_angle_rad[0]) < 0.02          # was 0.16 rad and growing
    e = _straight(est, v, 500)
    assert abs(e.slip_angle_rad[0]) < 0.02


def test_the_bound_leaves_cornering_alone():
    # cornering (yaw rate above VY_STRAIGHT_R_RADPS): a large vy is not reset by the bound
    c = VehicleStateEstimator()
    _straight(c, 20.0, 300)
    c._st[6][0] = 2.0
    c._st[7][0, 0] = 1e-6                           # the EKF itself barely moves it
    ec = _straight(c, 20.0, 1, r=0.2, steer=0.05 * c.params.planar.steering_ratio)
    assert ec.vy_mps > 1.5                         # the bound would take it to ~0
    assert math.isfinite(ec.mu_scale)


RUNAWAY_STREAM_PIN = "6c6926da9bd71a8f"
"""SHA-256 (first 16 hex digits) of every field of every estimate of the runaway scenario
below: a bit-identity pin of the straight-road correction, which the observer-bench pins
(``tests/test_stream_pins.py``) do not reach. A deliberate change of the estimator
re-records it in its own commit, saying why."""


def test_runaway_stream_is_pinned():
    import dataclasses
    import hashlib

    m = hashlib.sha256()
    est = VehicleStateEstimator()
    v = 25.0
    f = specific_force(0.0, 0.0, 0.0, 0.0, pitch_rad=0.0, roll_rad=0.0)

    def run(n):
        for _ in range(n):
            e = est.step(SensorFrame(np.zeros(3), f, np.full(4, v / est.re), 0.0, np.zeros(4)))
            for fld in dataclasses.fields(e):
                val = getattr(e, fld.name)
                m.update(fld.name.encode())
                m.update(val.tobytes() if isinstance(val, np.ndarray) else repr(val).encode())

    run(300)
    _diverge(est, 4.0, 0.145)
    run(550)
    assert m.hexdigest()[:16] == RUNAWAY_STREAM_PIN
