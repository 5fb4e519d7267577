"""Blocks (f) and (g): the sideslip EKF with friction adaptation, and the wheel slips."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tirenet.estimation.observers._linalg import assign, correct, symmetrize
from tirenet.tire.tables import tire_lookup as _tire_lookup
from tirenet.estimation.observers.params import DEG, ObserverParams, tire_stack
from tirenet.estimation.observers.speed import _bracket


# ---------------------------------------------------------------------------------------
# (f) sideslip EKF with the tire model
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def _lookup_mu(tires, kappa, alpha, fz, mirrored, mu):
    """Forces of :class:`~tirenet.tire.tables.TireModelStack` ``tires`` at the friction
    scale ``mu``, interpolated between its tables."""
    tfx, tfy, g = tires.fx, tires.fy, tires.grid
    j, w = _bracket(tires.mu_grid, mu)
    fx0, fy0, _ = _tire_lookup(tfx[j], tfy[j], g, kappa, alpha, fz, mirrored)
    fx1, fy1, _ = _tire_lookup(tfx[j + 1], tfy[j + 1], g, kappa, alpha, fz, mirrored)
    return (1 - w) * fx0 + w * fx1, (1 - w) * fy0 + w * fy1


@njit(cache=True, inline="always")
def _wheel_slip(k, vx, vy, r, cd, sd, omega_k, prm):
    """Slip ratio and slip angle of wheel ``k`` (FL, FR, RL, RR) as the two-track model
    defines them; ``cd, sd`` the cosine and sine of the front road-wheel angle."""
    re, vg = prm.rolling_radius_m, prm.v_guard_mps
    xk = prm.cg_to_front_m if k < 2 else -prm.cg_to_rear_m
    half = (prm.track_front_m if k < 2 else prm.track_rear_m) / 2.0
    yk = half if k % 2 == 0 else -half
    ux = vx - r * yk
    uy = vy + r * xk
    if k < 2:
        vwx = ux * cd + uy * sd
        vwy = -ux * sd + uy * cd
    else:
        vwx, vwy = ux, uy
    den = max(abs(vwx), vg)
    kap = min(max((omega_k * re - vwx) / den, -1.0), 1.0)
    return kap, math.atan2(vwy, max(vwx, vg))


@njit(cache=True)
def model_accels(vy, r, mu, vx, delta, omega, fz, prm, tires, cs=1.0):
    """Tire-model ``(sum Fy_body/m, yaw acceleration, sum Fx_body/m)`` at a state.

    ``tires``: the car's :class:`~tirenet.tire.tables.TireModelStack`.

    ``mu`` is the friction scale (the tire file's force peaks times ``mu``), ``cs`` the
    slip-angle (cornering-stiffness) scale: every tire is evaluated at ``cs`` times its
    slip angle, so its cornering stiffness is ``cs`` times the file's while its force
    peak is unchanged (the peak moves to ``1/cs`` of the file's slip angle).
    """
    lf, lr, tf2, tr2 = prm.cg_to_front_m, prm.cg_to_rear_m, prm.track_front_m / 2.0, prm.track_rear_m / 2.0
    cd, sd = math.cos(delta), math.sin(delta)
    sfx = 0.0
    sfy = 0.0
    mz = 0.0
    for k in range(4):
        xk = lf if k < 2 else -lr
        yk = (tf2 if k % 2 == 0 else -tf2) if k < 2 else (tr2 if k % 2 == 0 else -tr2)
        kap, alp = _wheel_slip(k, vx, vy, r, cd, sd, omega[k], prm)
        fx, fy = _lookup_mu(tires, kap, cs * alp, fz[k], tires.left_mirrored and (k % 2 == 0), mu)
        if k < 2:
            bx = fx * cd - fy * sd
            by = fx * sd + fy * cd
        else:
            bx, by = fx, fy
        sfx += bx
        sfy += by
        mz += xk * by - yk * bx
    m = prm.mass_kg
    return sfy / m, mz / prm.yaw_inertia_kgm2, sfx / m


@njit(cache=True)
def axle_lateral_shares(vy, r, mu, vx, delta, omega, fz, prm, tires, blend_frac, cs=1.0):
    """Left/right shares (4,) of each axle's body-frame lateral force, from the tire model.

    The combined-slip MF forces of the four wheels at the estimated motion ``(vx, vy,
    r)``, friction scale ``mu``, spins ``omega`` (4,) [rad/s] and loads ``fz`` (4,) [N]
    give each wheel's body-frame lateral force ``by_k``; the share of wheel ``k`` in
    its axle is ``by_k / (by_left + by_right)`` (clipped to [0, 1]). The tire model
    knows what the load split does not: near the limit the inner, unloaded tire
    saturates first and the outer one carries more than its load share. With a small
    model axle force the ratio is ill-conditioned; the shares then blend towards the
    load shares ``fz_k / (fz_left + fz_right)``, fully model-based from an axle force of
    ``blend_frac`` times the axle load. ``tires``, ``cs``: as in :func:`model_accels`.
    """
    cd, sd = math.cos(delta), math.sin(delta)
    by = np.empty(4)
    for k in range(4):
        kap, alp = _wheel_slip(k, vx, vy, r, cd, sd, omega[k], prm)
        fx, fy = _lookup_mu(tires, kap, cs * alp, fz[k], tires.left_mirrored and (k % 2 == 0), mu)
        by[k] = fx * sd + fy * cd if k < 2 else fy
    out = np.empty(4)
    for a in range(2):
        i, j = 2 * a, 2 * a + 1
        fza = fz[i] + fz[j]
        li = fz[i] / fza if fza > 0 else 0.5
        s_m = by[i] + by[j]
        w = min(abs(s_m) / (blend_frac * fza), 1.0) if fza > 0 else 0.0
        mi = min(max(by[i] / s_m, 0.0), 1.0) if s_m != 0.0 else li
        out[i] = w * mi + (1.0 - w) * li
        out[j] = 1.0 - out[i]
    return out


@njit(cache=True)
def _ekf_jac(x, vx, delta, omega, fz, prm, tires):
    """Model ``(ay, dr/dt)`` and their Jacobian (2, n) in the state ``x`` = (vy, r, mu)
    or (vy, r, mu, cs) (``cs``: the slip-angle scale of :func:`model_accels`, 1 when
    absent), by forward differences."""
    n = x.shape[0]
    cs0 = x[3] if n > 3 else 1.0
    a0, b0, _ = model_accels(x[0], x[1], x[2], vx, delta, omega, fz, prm, tires, cs0)
    J = np.zeros((2, n))
    eps = (1e-3, 1e-4, 2e-3, 2e-3)
    for i in range(n):
        xp = x.copy()
        xp[i] += eps[i]
        a1, b1, _ = model_accels(xp[0], xp[1], xp[2], vx, delta, omega, fz, prm, tires,
                                 xp[3] if n > 3 else 1.0)
        J[0, i] = (a1 - a0) / eps[i]
        J[1, i] = (b1 - b0) / eps[i]
    return a0, b0, J


@njit(cache=True)
def ekf_predict(x, P, vx, delta, omega, fz, dt, Q, prm, tires, mu_lo, mu_hi, road_gy):
    """EKF time update of ``x`` = (vy, r, mu) or (vy, r, mu, cs) (in place); returns ``(x, P)``.

    ``dvy/dt = sum Fy_body/m - road_gy - r*vx``, ``dr/dt = Mz/Iz`` with the
    combined-slip MF forces of every wheel (slip from the wheel spins ``omega`` and the
    state), ``road_gy = g*cos(grade)*sin(bank)`` [m/s^2] the road's lateral gravity (0
    on a flat road), ``mu`` (and the slip-angle scale ``cs``, :func:`model_accels`) random
    walks, ``mu`` bounded to ``[mu_lo, mu_hi]``. ``Q`` (n,) intensities per second;
    ``tires`` the car's :class:`~tirenet.tire.tables.TireModelStack`.
    """
    ay, rdot, J = _ekf_jac(x, vx, delta, omega, fz, prm, tires)
    n = x.shape[0]
    F = np.eye(n)
    for j in range(n):
        F[0, j] += dt * J[0, j]
        F[1, j] += dt * J[1, j]
    F[0, 1] -= dt * vx
    x[0] += dt * (ay - road_gy - x[1] * vx)
    x[1] += dt * rdot
    x[2] = min(max(x[2], mu_lo), mu_hi)
    Pn = F @ P @ F.T
    for i in range(n):
        Pn[i, i] += Q[i] * dt
    assign(P, Pn)
    return x, P


@njit(cache=True)
def ekf_update(x, P, r_meas, ay_meas, R, use_r, use_ay, vx, delta, omega, fz, prm, tires,
               mu_lo, mu_hi):
    """EKF measurement update with the yaw rate and the lateral tire-force acceleration.

    ``h(x) = (r, sum Fy_body(x)/m)``; ``ay_meas`` is the measured ``sum Fy_body/m``, the
    kinematic lateral acceleration plus the road's lateral gravity (on a flat road the
    kinematic one); ``R`` (2,) variances; ``use_r``/``use_ay`` skip a
    missing measurement. Returns ``(x, P, innov (4,))``: the innovations of the yaw rate
    [rad/s] and of the lateral acceleration [m/s^2], then their predicted variances
    (``s = h P h' + R``; 0 for a skipped measurement), for a consistency (NIS) test.
    """
    innov = np.zeros(4)
    if use_r:
        s = P[1, 1] + R[0]
        K = P[:, 1] / s
        y = r_meas - x[1]
        innov[0] = y
        innov[2] = s
        correct(x, P, K, P[1, :].copy(), y)
    if use_ay:
        ay, _, J = _ekf_jac(x, vx, delta, omega, fz, prm, tires)
        h = J[0, :].copy()
        ph = P @ h
        s = h @ ph + R[1]
        K = ph / s
        y = ay_meas - ay
        innov[1] = y
        innov[3] = s
        correct(x, P, K, ph, y)
    x[2] = min(max(x[2], mu_lo), mu_hi)
    symmetrize(P, P)
    return x, P, innov


# ---------------------------------------------------------------------------------------
# (g) slips
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def wheel_slips(vx, vy, r, delta, omega, prm):
    """Slip ratio and slip angle (4,) each, as the two-track model defines them."""
    cd, sd = math.cos(delta), math.sin(delta)
    kap = np.empty(4)
    alp = np.empty(4)
    for k in range(4):
        kap[k], alp[k] = _wheel_slip(k, vx, vy, r, cd, sd, omega[k], prm)
    return kap, alp



class SideslipEKF:
    """Block (f) alone: EKF on ``(vy, r, mu)`` with the car's MF tires (see module).

    :meth:`step` ``(vx, road_wheel_angle, omega (4,), fz (4,), r_meas, ay_kin) -> (vy, r, mu)``;
    pass ``nan`` for a missing measurement. On a banked road pass ``road_gy_mps2 =
    g*cos(grade)*sin(bank)``; ``ay_kin`` is then the kinematic lateral acceleration (the
    filter adds ``road_gy_mps2`` to compare it with the tire forces).
    """

    def __init__(self, params: ObserverParams | None = None, dt: float = 0.01, *,
                 mu0: float = 1.0, q=(0.5, 0.05, 0.02), r_std=(0.1 * DEG * 2, 0.2),
                 mu_bounds=(0.08, 1.2)) -> None:
        self.params = params or ObserverParams()
        self.prm = self.params.design()
        self.tires = tire_stack(self.params.tir_path)
        self.dt = float(dt)
        self.Q = np.array(q, float) ** 2
        self.R = np.array(r_std, float) ** 2
        self.mu_bounds = (float(mu_bounds[0]), float(mu_bounds[1]))
        self.mu0 = float(mu0)
        self.reset()

    def reset(self) -> None:
        self.x = np.array([0.0, 0.0, self.mu0])
        self.P = np.diag([0.05, 1e-4, 0.05])

    def step(self, vx, delta, omega, fz, r_meas, ay_kin, road_gy_mps2: float = 0.0):
        t = self.tires
        om = np.asarray(omega, float)
        fzz = np.asarray(fz, float)
        gy = float(road_gy_mps2)
        ekf_predict(self.x, self.P, float(vx), float(delta), om, fzz, self.dt, self.Q, self.prm,
                    t, *self.mu_bounds, gy)
        ekf_update(self.x, self.P, float(r_meas), float(ay_kin) + gy, self.R,
                   math.isfinite(r_meas), math.isfinite(ay_kin), float(vx), float(delta), om,
                   fzz, self.prm, t, *self.mu_bounds)
        return float(self.x[0]), float(self.x[1]), float(self.x[2])
