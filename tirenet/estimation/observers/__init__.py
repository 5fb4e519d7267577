"""Vehicle-state observers (the paper's Figure 2 blocks), functional core + thin classes.

Each block is a pure, numba-compiled function ``(state, covariance, inputs, params) ->
new state`` (arrays updated in place and returned, filterpy style: ``x, P =
speed_predict(x, P, ...)``), usable on its own; :class:`SideslipEKF`, :class:`SpeedObserver`,
... wrap one block each, and :class:`tirenet.estimation.vehicle_state.VehicleStateEstimator`
chains them in the paper's order (section 2, Figure 2):

(a) road grade / bank (kinematic) and body roll / pitch (Kalman filters on the roll and
    pitch gyros with quasi-static pseudo-measurements): :func:`tilt_kf_step`,
    :func:`bank_kf_step`; the grade is the slow offset state of the speed filter (c).
(b) gravity compensation of the accelerometers: :func:`gravity_compensate`.
(c) longitudinal speed: Kalman filter on ``vx`` and the accelerometer offset
    ``b = g*sin(grade) + bias`` driven by the compensated ``f_x``, corrected by the wheel
    speeds mapped to the CG and brought forward by their reading age
    (:func:`wheel_reading_lag`), gated by plausibility: free-rolling reference wheels
    (unbraked, undriven, not spinning up: an ABS release phase, the non-driven axle)
    weighted by their consensus; under braking without one, the fastest wheel by its
    slip-compensated lower bound (:func:`braking_slip_bound`), one-sided, with ``b``
    held (:func:`speed_update_held_bias`): :func:`speed_predict`,
    :func:`speed_update_wheels_chain` (:class:`SpeedObserver`: the straight-road,
    n-wheel variant).
(d) normal loads from the compensated accelerations and the road angles:
    :func:`normal_loads`.
(e) tire forces: per wheel a Kalman filter on the spin balance
    ``Iw*domega/dt = -Fx*Re - gain*p + T_drive`` (pressure ramped over the period) with
    ``Fx`` a first-order lag towards the quasi-steady force of the wheel-mode
    (slip-stiffness) dynamics plus a random walk (:func:`wheel_kf_step`); axle lateral forces
    from a linear Kalman filter on
    ``[r, Fy_front, Fy_rear]`` with ``m*ay`` and the yaw-moment balance
    (:func:`lateral_kf_step`), split between the wheels of an axle by the tire model's
    shares at the EKF state (:func:`axle_lateral_shares`).
(f) lateral velocity / sideslip: EKF on ``[vy, r, mu]`` with the combined-slip Magic
    Formula of the car's ``.tir`` file (tables at several friction scales, interpolated:
    friction adaptation), measurements yaw rate and compensated ``ay``:
    :func:`ekf_predict`, :func:`ekf_update`, :class:`SideslipEKF`.
(g) slip ratio and slip angle per wheel from the estimated motion: :func:`wheel_slips`.

The paper (section 2) names a sliding-mode force observer, a UKF for the velocities and a
Luenberger slip observer; here (e) and (f) are Kalman filters (the paper's Table 4 uses an
EKF sideslip observer with friction adaptation) and (g) is the kinematic map.

Signs and frames: :mod:`tirenet.vehicle.sensors` (ISO axes; grade + uphill, bank + left
side up, roll + left side up, pitch + nose up) and the package convention for slips and
forces (slip ratio ``(omega*Re - v)/v``; ``Fy`` opposes the slip angle).

Parameters: :class:`ObserverParams` (design data of the car the control unit knows: mass,
inertias, geometry, rolling radius, brake gains, roll/pitch gradients, the tire file); the
kernels take its :class:`CarDesign` (:meth:`ObserverParams.design`, a named tuple of floats
read by field name: ``prm.mass_kg``).

Modules (one job each): :mod:`.params` (the car's design data),
:mod:`.attitude` (a, b), :mod:`.speed` (c, kernels), :mod:`.speed_observer` (c as a class),
:mod:`.forces` (d, e), :mod:`.sideslip` (f, g and :class:`SideslipEKF`). Every name is
importable from this package as before.
"""

from __future__ import annotations

from tirenet.estimation.observers.attitude import bank_kf_step, gravity_compensate, tilt_kf_step
from tirenet.estimation.observers.forces import (lateral_kf_step, normal_loads, reconcile_wheel_forces,
                                                 wheel_kf_step)
from tirenet.estimation.observers.params import DEG  # noqa: F401
from tirenet.estimation.observers.params import (MU_GRID, CarDesign, ObserverParams, observer_params,
                                                tire_stack)
from tirenet.estimation.observers.sideslip import (SideslipEKF, _ekf_jac, _lookup_mu,  # noqa: F401
                                                   axle_lateral_shares, ekf_predict, ekf_update,
                                                   model_accels, wheel_slips)
from tirenet.estimation.observers.speed import (_bracket, braking_slip_bound,  # noqa: F401
                                                speed_predict, speed_update, speed_update_held_bias,
                                                speed_update_wheels_chain, wheel_reading_lag,
                                                wheel_to_cg_speed)
from tirenet.estimation.observers.speed_observer import SpeedObserver
from tirenet.tire.tables import SlipTable, TireModelStack, slip_table

__all__ = [
    "ObserverParams",
    "CarDesign",
    "observer_params",
    "TireModelStack",
    "tire_stack",
    "tilt_kf_step",
    "bank_kf_step",
    "gravity_compensate",
    "speed_predict",
    "speed_update",
    "speed_update_held_bias",
    "SlipTable",
    "slip_table",
    "braking_slip_bound",
    "wheel_reading_lag",
    "speed_update_wheels_chain",
    "normal_loads",
    "wheel_kf_step",
    "reconcile_wheel_forces",
    "lateral_kf_step",
    "ekf_predict",
    "ekf_update",
    "wheel_slips",
    "model_accels",
    "axle_lateral_shares",
    "SpeedObserver",
    "SideslipEKF",
    "MU_GRID",
]
