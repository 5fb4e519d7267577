"""Blocks (d) and (e): normal loads and the wheel / axle force filters (kernels)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tirenet.estimation.observers._linalg import correct, symmetrize


# ---------------------------------------------------------------------------------------
# (d) normal loads
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def normal_loads(ax, ay, grade, bank, prm):
    """Tire loads (FL, FR, RL, RR) [N], quasi-static, from kinematic accelerations.

    Weight normal to the road ``m*g*cos(grade)*cos(bank)``; the load transfer follows the
    accelerations plus the road's gravity components ``g*sin(grade)``, ``g*sin(bank)``
    (the same lumped model as the two-track simulator, whose CG height includes the roll
    and pitch of the body).
    """
    m, g, h = prm.mass_kg, prm.g_mps2, prm.cg_height_m
    lf, lr = prm.cg_to_front_m, prm.cg_to_rear_m
    L = lf + lr
    w = m * g * math.cos(grade) * math.cos(bank)
    fxs = ax + g * math.sin(grade)
    fys = ay + g * math.sin(bank)
    ff = w * lr / L - m * fxs * h / L
    fr = w * lf / L + m * fxs * h / L
    dlf = prm.roll_share_front * m * fys * h / prm.track_front_m
    dlr = (1.0 - prm.roll_share_front) * m * fys * h / prm.track_rear_m
    out = np.empty(4)
    out[0] = max(ff / 2.0 - dlf, 0.0)
    out[1] = max(ff / 2.0 + dlf, 0.0)
    out[2] = max(fr / 2.0 - dlr, 0.0)
    out[3] = max(fr / 2.0 + dlr, 0.0)
    return out


# ---------------------------------------------------------------------------------------
# (e) tire forces
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def wheel_kf_step(x, P, omega_meas, valid, p_brake, p_prev, t_drive, a_car, v, fz, dt, prm,
                  q_fx, r_rel, r_abs, slope_n, n_sub):
    """Per-wheel ``[omega, Fx]`` Kalman filters (``x`` (4, 2), ``P`` (4, 2, 2)), in place.

    Spin balance ``Iw*domega/dt = -Fx*Re - gain*p + T_drive`` (brake torque opposes the
    spin; a wheel at rest stays at rest), integrated in ``n_sub`` sub-steps with the
    pressure ramped linearly from the last reading ``p_prev`` to this one ``p_brake``
    (the hydraulics move several MPa within one 10 ms period in an ABS cycle; holding
    the new reading over the whole period makes a released wheel look braked harder).

    Tire force: a wheel's force follows its slip, ``dFx/dt = (dFx/dkappa)/v *
    (Re*domega/dt - (1 + kappa)*dv/dt)``; with the spin balance this is a first-order
    lag of ``Fx`` towards the quasi-steady force ``Fqs = (T_drive - gain*p -
    Iw*a_car/Re)/Re`` (the force of a wheel that decelerates with the car, ``a_car``
    [m/s^2]) with the wheel-mode time constant ``tau = Iw*v/(C*Re^2)``, ``C =
    slope_n[k]*fz`` the effective slip stiffness near the force peak (``slope_n`` (4,)
    per unit load, per wheel: the caller sets 0 for a wheel past the tire's force
    peak, where the force no longer follows the slip), ``fz`` (4,) the loads [N],
    ``v`` the speed [m/s] (>= 1 in the formula). Without it (``slope_n`` 0:
    ``Fx`` a pure random walk) the force is only learned from the wheel-speed readings,
    whose tooth-timing means are 5-10 ms old, so the estimate lags the true force
    through every ABS pressure step (figures in BENCHMARKS.md, "Design-choice
    measurements (moved from docstrings)"). ``q_fx``
    [N^2/s] is the random-walk intensity on top of the lag (unmodelled force changes) at
    the mean static wheel load; it scales with ``(fz[k]/fz_static_mean)^2`` (a force
    error grows with the load the tire carries: the front wheels in braking).

    The wheel-speed reading is the mean over the last period: it is compared with the
    state half a period back. Invalid wheels are predicted only.
    """
    re, iw = prm.rolling_radius_m, prm.wheel_inertia_kgm2
    m = max(int(n_sub), 1)
    h = dt / m
    a = -h * re / iw
    vv = max(v, 1.0)
    fzn = 0.25 * (prm.static_axle_load_front_n + prm.static_axle_load_rear_n)
    for k in range(4):
        gain = prm.brake_gain_front_nm_per_pa if k < 2 else prm.brake_gain_rear_nm_per_pa
        om, fx = x[k, 0], x[k, 1]
        p00, p01, p11 = P[k, 0, 0], P[k, 0, 1], P[k, 1, 1]
        c = max(slope_n[k], 0.0) * max(fz[k], 0.0) * re * re / (iw * vv)
        qs = (max(fz[k], 0.0) / fzn) ** 2
        e = math.exp(-h * c)
        om_mid = om
        half = 0.5 * m
        acc = 0.0
        for s in range(m):
            ps = p_prev[k] + (p_brake[k] - p_prev[k]) * (s + 1) / m
            tb = gain * ps
            acc = (-fx * re - tb + t_drive[k]) / iw
            om_prev = om
            om = om + h * acc
            if om < 0.0:
                om = 0.0
            fqs = (t_drive[k] - tb - iw * a_car / re) / re
            fx = fqs + (fx - fqs) * e
            # P <- A P A' + Q, A = [[1, a], [0, e]]
            n00 = p00 + 2 * a * p01 + a * a * p11
            n01 = e * (p01 + a * p11)
            n11 = e * e * p11 + q_fx * h * qs
            p00, p01, p11 = n00, n01, n11
            if s + 1 >= half and s < half:
                # state half a period back (linear between sub-steps)
                u = half - s
                om_mid = om_prev + u * (om - om_prev)
        if m == 1:
            om_mid = om - 0.5 * dt * acc
        x[k, 0], x[k, 1] = om, fx
        if valid[k] and math.isfinite(omega_meas[k]):
            # h = omega - dt/2*domega/dt  ->  H = [1, dt/2*Re/Iw]
            hb = 0.5 * dt * re / iw
            rr = (r_rel * omega_meas[k] + r_abs) ** 2
            sv = p00 + 2 * hb * p01 + hb * hb * p11 + rr
            k0 = (p00 + hb * p01) / sv
            k1 = (p01 + hb * p11) / sv
            y = omega_meas[k] - om_mid
            x[k, 0] = max(x[k, 0] + k0 * y, 0.0)
            x[k, 1] += k1 * y
            # P = (I - K H) P
            m00 = p00 - k0 * (p00 + hb * p01)
            m01 = p01 - k0 * (p01 + hb * p11)
            m11 = p11 - k1 * (p01 + hb * p11)
            p00, p01, p11 = m00, m01, m11
        P[k, 0, 0], P[k, 0, 1], P[k, 1, 0], P[k, 1, 1] = p00, p01, p01, p11
    return x, P


@njit(cache=True)
def reconcile_wheel_forces(fx, sigma, z, r, c):
    """Reconcile the wheel forces with their sum measured by the accelerometer, in place.

    Newton on the body weighs every tire at once: ``sum_k c[k]*Fx[k] = z`` [N], variance
    ``r`` [N^2], with ``z = m*ax_kin + drag + rolling resistance (+ the front lateral
    forces' share through the steering angle)`` and ``c`` (4,) the wheels' projections
    on the body x axis (``cos(delta)`` front, 1 rear). The wheel filters' forces ``fx``
    (4,) [N] with error standard deviations ``sigma`` (4,) [N] are moved to the
    minimum-variance estimate under that constraint (weighted least squares, a
    second stage after the per-wheel filters): ``Fx[k] += sigma[k]^2*c[k]*y/S``, ``y =
    z - sum c*Fx``, ``S = sum sigma^2*c^2 + r``. The correction goes to the wheels whose
    force the spin balance knows least: braked wheels (brake gain and pressure), and
    wheels locked or spun past the force peak, where the spin balance says nothing (a
    locked wheel at rest: the brake holds whatever the tire transmits); an unbraked
    rolling wheel's force is known to a few newtons and keeps it. ``sigma`` comes from
    the caller's error model, not from the wheel filters' covariances, which are
    deliberately loose (their force random walk is sized for ABS pressure steps).
    Returns the residual ``y`` [N].
    """
    s = r
    y = z
    for k in range(4):
        s += c[k] * c[k] * sigma[k] * sigma[k]
        y -= c[k] * fx[k]
    if not (s > 0.0) or not math.isfinite(y):
        return 0.0
    for k in range(4):
        fx[k] += sigma[k] * sigma[k] * c[k] * y / s
    return y


@njit(cache=True)
def lateral_kf_step(x, P, r_meas, ay_kin, mz_x, dt, prm, q_fy, r_r, r_ay, use_r, use_ay):
    """``x`` = (r, Fy_front, Fy_rear) (body-frame axle forces): linear Kalman filter, in place.

    ``Iz*dr/dt = lf*Fyf - lr*Fyr + mz_x`` (``mz_x``: yaw moment of the longitudinal
    forces), ``Fy`` random walks (``q_fy`` [N^2/s]); measurements yaw rate
    (``r_meas``, variance ``r_r``) and ``m*ay`` (``r_ay`` on ``ay``), ``ay_kin`` being the
    axle forces' acceleration ``(Fyf + Fyr)/m``: the kinematic lateral acceleration plus
    the road's lateral gravity on a banked road.
    """
    iz, lf, lr, m = prm.yaw_inertia_kgm2, prm.cg_to_front_m, prm.cg_to_rear_m, prm.mass_kg
    F = np.eye(3)
    F[0, 1] = dt * lf / iz
    F[0, 2] = -dt * lr / iz
    x0 = x[0] + dt * (lf * x[1] - lr * x[2] + mz_x) / iz
    x[0] = x0
    Pn = F @ P @ F.T
    Pn[1, 1] += q_fy * dt
    Pn[2, 2] += q_fy * dt
    Pn[0, 0] += 1e-6 * dt
    if use_r:
        s = Pn[0, 0] + r_r
        K = Pn[:, 0] / s
        y = r_meas - x[0]
        correct(x, Pn, K, Pn[0, :].copy(), y)
    if use_ay:
        h = np.array([0.0, 1.0 / m, 1.0 / m])
        ph = Pn @ h
        s = h @ ph + r_ay
        K = ph / s
        y = ay_kin - (x[1] + x[2]) / m
        correct(x, Pn, K, ph, y)
    symmetrize(P, Pn)
    return x, P
