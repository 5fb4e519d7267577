"""Block (c): the longitudinal speed filter and its wheel-speed plausibility chain (kernels)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit



@njit(cache=True)
def _bracket(grid, x):
    """Interval ``i`` and weight ``w`` of ``x`` on an ascending ``grid`` (clamped at the ends)."""
    n = grid.shape[0]
    if x <= grid[0]:
        return 0, 0.0
    if x >= grid[n - 1]:
        return n - 2, 1.0
    i = 0
    while grid[i + 1] < x:
        i += 1
    return i, (x - grid[i]) / (grid[i + 1] - grid[i])


@njit(cache=True)
def braking_slip_bound(fx, fz, tz, tk, tf):
    """Least braking slip (<= 0) that can produce the force ``fx`` [N] at the load ``fz`` [N].

    Inverts the dry pure-slip curve of :class:`SlipTable` (``tz``, ``tk``, ``tf``): no
    road is stiffer than the tire file at friction scale 1 (in the Magic Formula the
    friction scale does not change the slip stiffness; a lower friction only bends the
    curve earlier), so the true slip is at least this negative, and a braked wheel's
    speed divided by ``1 + bound`` is still a lower bound of the speed over ground.
    Beyond the dry peak the bound is the slip at that peak. Returns 0 for a force
    that is not a braking force.
    """
    nz, nk = tf.shape
    i, w = _bracket(tz, fz)
    prev = (1.0 - w) * tf[i, 0] + w * tf[i + 1, 0]
    if fx >= prev:
        return 0.0
    for j in range(1, nk):
        cur = (1.0 - w) * tf[i, j] + w * tf[i + 1, j]
        if cur <= fx:
            u = (fx - prev) / (cur - prev) if cur != prev else 1.0
            return tk[j - 1] + u * (tk[j] - tk[j - 1])
        prev = cur
    return tk[nk - 1]



# ---------------------------------------------------------------------------------------
# (c) longitudinal speed
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def speed_predict(x, P, fx_comp, r, vy, dt, q_v, q_b):
    """``x`` = (vx, b): ``vx += dt*(fx_comp - b + r*vy)``, ``b`` random walk; in place.

    ``fx_comp`` is ``f_x`` with the body pitch removed (``f_x - g*sin(pitch)``).
    """
    x[0] += dt * (fx_comp - x[1] + r * vy)
    p00 = P[0, 0] - dt * (P[0, 1] + P[1, 0]) + dt * dt * P[1, 1] + q_v * dt
    p01 = P[0, 1] - dt * P[1, 1]
    P[0, 0], P[0, 1], P[1, 0], P[1, 1] = p00, p01, p01, P[1, 1] + q_b * dt
    return x, P


@njit(cache=True)
def speed_update(x, P, z, r):
    """Scalar measurement of ``vx`` with variance ``r``; in place."""
    s = P[0, 0] + r
    k0, k1 = P[0, 0] / s, P[1, 0] / s
    y = z - x[0]
    x[0] += k0 * y
    x[1] += k1 * y
    p00, p01, p11 = P[0, 0], P[0, 1], P[1, 1]
    P[0, 0] = (1 - k0) * p00
    P[0, 1] = (1 - k0) * p01
    P[1, 0] = P[0, 1]
    P[1, 1] = p11 - k1 * p01
    return x, P


@njit(cache=True)
def wheel_reading_lag(omega, dt, pitch):
    """Age [s] of a tooth-timing wheel-speed reading (mean over tooth edges).

    The reading of :class:`tirenet.vehicle.sensors.WheelSpeedSensors` is the mean spin
    between the last edge before the previous read and the last edge before this one:
    a window of about ``max(dt, pitch/omega)`` that ends, on average, half a tooth
    interval ``pitch/(2*omega)`` before the read. Its centre is therefore about
    ``max(dt, T)/2 + T/2`` old, ``T = pitch/omega`` (``pitch`` = 2*pi/teeth [rad],
    ``omega`` [rad/s], ``dt`` the read period [s]); capped at 0.1 s (below ~0.4 m/s at
    48 teeth the sensor reads 0 anyway). At 25 m/s with 48 teeth this is 5.3 ms, at
    2 m/s 28 ms: while the car decelerates at 3 m/s^2 the reading is then 0.08 m/s
    above the car's speed, 4 %.
    """
    if omega <= 0.0:
        return 0.0
    tt = pitch / omega
    return min(0.5 * max(dt, tt) + 0.5 * tt, 0.1)


@njit(cache=True)
def wheel_to_cg_speed(w_mps, r, vy, delta, xs, ys):
    """Per wheel the CG ``vx`` a free-rolling wheel implies (4,)."""
    out = np.empty(4)
    cd, sd = math.cos(delta), math.sin(delta)
    for k in range(4):
        uy = vy + r * xs[k]
        if k < 2:
            out[k] = (w_mps[k] - uy * sd) / cd + r * ys[k]
        else:
            out[k] = w_mps[k] + r * ys[k]
    return out


@njit(cache=True)
def speed_update_held_bias(x, P, z, r):
    """Scalar measurement of ``vx`` that leaves the offset ``b`` alone (Schmidt update).

    ``x`` (2,) = (vx, b), ``P`` (2, 2), in place. The gain on ``b`` is zero and the
    covariance is the Joseph form for that suboptimal gain, so ``P`` stays consistent.
    Used while braking: a braked wheel's speed is biased low by its slip, and letting
    such corrections move ``b`` (grade + accelerometer bias, observable only while the
    wheels roll freely) turns a slip bias into a slope error of the speed.
    """
    p00, p01, p11 = P[0, 0], P[0, 1], P[1, 1]
    k0 = p00 / (p00 + r)
    x[0] += k0 * (z - x[0])
    P[0, 0] = (1.0 - k0) ** 2 * p00 + k0 * k0 * r
    P[0, 1] = (1.0 - k0) * p01
    P[1, 0] = P[0, 1]
    P[1, 1] = p11
    return x, P


@njit(cache=True)
def speed_update_wheels_chain(x, P, v_wheel, valid, ref, braking, sigma_w, k_slip, gate,
                              v_bound, var_bound):
    """Wheel-speed correction of the four-wheel chain's speed filter; returns wheels used.

    Parameters
    ----------
    x, P : ndarray (2,), (2, 2)
        Speed filter state ``(vx [m/s], b [m/s^2])`` and covariance, updated in place.
    v_wheel : ndarray (4,)
        CG speeds implied by the wheels [m/s] (:func:`wheel_to_cg_speed`).
    valid : ndarray (4,) bool
        Wheels that passed the signal checks.
    ref : ndarray (4,) bool
        Free-rolling reference wheels: valid, unbraked (own pressure below the braking
        threshold), undriven, and stable (spin acceleration consistent with the car's).
    braking : bool
        Any wheel braked.
    v_bound : ndarray (4,)
        Braked wheels' CG speeds divided by ``1 + kappa_min`` (:func:`braking_slip_bound`
        of the wheel's estimated Fx and load): lower bounds of the car's speed [m/s];
        ``var_bound`` (4,) their extra variance [m^2/s^2] (uncertainty of the
        compensation). Unbraked wheels: ``v_bound = v_wheel``, ``var_bound = 0``.
    sigma_w : float
        Wheel-speed noise [m/s]; ``k_slip`` robust-weighting factor [-]; ``gate``
        relative plausibility gate [-] (at least 0.5 m/s).

    Notes
    -----
    Plausibility rules, in order:

    1. **Reference wheels** (e.g. the released wheels of an ABS release phase, the
       non-driven axle under traction): their median is the consensus; each one is
       weighted by its distance from the consensus (variance ``sigma_w^2 +
       (k_slip*(v_k - median))^2``), not by the innovation, so that after a braking
       or spinning phase the filter snaps back to wheels that roll freely and agree
       with each other instead of creeping back; a wheel beyond the gate from the
       consensus is ignored, and while other wheels brake also one beyond the gate from
       the prediction (a wheel released at walking speed reads its stale, locked value
       until its next tooth edge). While other wheels brake, and for an innovation beyond
       3 sigma (re-synchronising after braking or spinning), the offset ``b`` is held
       (:func:`speed_update_held_bias`): such an error is a speed error, and learning it
       as a grade would make the prediction dive.
    2. **Braking, no reference wheel:** only the fastest valid wheel by its slip-
       compensated lower bound ``v_bound`` (the least-braked one), full weight if
       faster than the prediction, else down-weighted by its deficit and rejected
       beyond the gate; ``b`` held: between releases the speed is the accelerometer
       integrated with the offset learned before the stop (a braked wheel's slip must
       not be learnt as a road grade). When ABS keeps every wheel at a few per cent of
       slip (no release to free rolling), the slip compensation is what keeps the
       wheel bound within a per cent or so of the car's speed.
    3. **Not braking, no reference wheel** (all driven or spinning up): every valid
       wheel within the gate of the prediction, weighted by the innovation
       (``2*k_slip``); none inside: a down-weighted update with the median wheel
       (recovery, returns -1).
    """
    v = x[0]
    n = v_wheel.shape[0]
    tol = max(0.5, gate * abs(v))
    vals = np.empty(n)
    m = 0
    for k in range(n):
        if ref[k]:
            vals[m] = v_wheel[k]
            m += 1
    if m > 0:
        med = _median(vals[:m])
        tol_c = max(0.5, gate * abs(med))
        used = 0
        for k in range(n):
            if not ref[k]:
                continue
            dc = v_wheel[k] - med
            y = v_wheel[k] - x[0]
            if abs(dc) > tol_c or (braking and abs(y) > tol):
                continue
            rr = sigma_w * sigma_w + (k_slip * dc) ** 2
            if braking or y * y > 9.0 * (P[0, 0] + rr):
                # an innovation beyond 3 sigma (re-synchronising after a braking or
                # spinning phase) is a speed error, not evidence of a grade
                speed_update_held_bias(x, P, v_wheel[k], rr)
            else:
                speed_update(x, P, v_wheel[k], rr)
            used += 1
        return used
    if braking:
        best = -1.0
        vb = 0.0
        for k in range(n):
            if valid[k] and v_bound[k] > best:
                best = v_bound[k]
                vb = var_bound[k]
        if best < 0.0:
            return 0
        d = best - v
        if d >= 0.0:
            speed_update_held_bias(x, P, best, sigma_w * sigma_w + vb)
            return 1
        if -d > tol:
            return 0
        rr = sigma_w * sigma_w + vb + (k_slip * d) ** 2 + (4.0 * k_slip * d) ** 2
        speed_update_held_bias(x, P, best, rr)
        return 1
    used = 0
    for k in range(n):
        if valid[k]:
            vals[m] = v_wheel[k]
            m += 1
            d = v_wheel[k] - v
            if abs(d) <= tol:
                speed_update(x, P, v_wheel[k], sigma_w * sigma_w + (2.0 * k_slip * d) ** 2)
                used += 1
    if used == 0 and m > 0:
        med = _median(vals[:m])
        speed_update(x, P, med, sigma_w * sigma_w + (0.5 * (med - x[0])) ** 2)
        used = -1
    return used


# ---------------------------------------------------------------------------------------
# SpeedObserver (straight road, no upper bound) as one compiled update (the ABS envs
# call it from their compiled step; SpeedObserver.update calls it too)
# ---------------------------------------------------------------------------------------
OC_RE, OC_DT, OC_SIGMA_W, OC_K_SLIP, OC_GATE, OC_Q_V, OC_Q_B, OC_P_BRAKE = range(8)
OC_REF_TOL, OC_RELEASE_HOLD, OC_REF_STEPS, OC_RA_MIN, OC_RA_VAR, OC_RA_BMAX = range(8, 14)
OC_RA_SPREAD = 14
N_OC = 15
"""Settings of :func:`speed_observer_update` (SpeedObserver's attributes of the same names).

They stay an array laid out by these offsets: the ABS envs keep one row per car in a
batched (n, N_OC) array that their compiled step
indexes per car; the state (``OS_*``) is an array because its scalars are mutable and
updated in place by every kernel (a named tuple is immutable in numba)."""
OS_INIT, OS_N_USED, OS_SINCE_BRAKE, OS_VI, OS_TI, OS_EP_D, OS_EP_T, OS_EP_N = range(8)
OS_N_REANCHOR, OS_WHEELS = 8, 9
"""State layout: init flag, wheels used, time since the last braked sample [s], the
accelerometer integrated since the last anchor [m/s] and its time [s], the re-anchor
episode sums, re-anchor count; then per wheel ``w_prev`` [m/s], ``aw`` [m/s^2] and
``n_stable`` (3 blocks of n)."""


def speed_observer_state_size(n_wheels: int) -> int:
    """Length of the state vector of :func:`speed_observer_update` for ``n_wheels``."""
    return OS_WHEELS + 3 * int(n_wheels)


@njit(cache=True)
def _median(v):  # pragma: no cover
    """``numpy.median`` of a few values, bit for bit (sorted copy; even: the mean of the
    two middle values as numpy computes it), without numba's general median (slow to
    compile)."""
    m = v.shape[0]
    a = v.copy()
    for i in range(1, m):                       # insertion sort
        x = a[i]
        j = i - 1
        while j >= 0 and a[j] > x:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = x
    h = m // 2
    if m % 2 == 1:
        return a[h]
    return (0.0 + a[h - 1] + a[h]) / 2.0


@njit(cache=True)
def _reanchor(cfg, st, x, P, v_w, ref, braking):  # pragma: no cover
    """SpeedObserver._reanchor_step (see its doc)."""
    if not braking:
        st[OS_EP_N] = 0.0
        st[OS_EP_D] = 0.0
        st[OS_EP_T] = 0.0
        return
    n = v_w.shape[0]
    m = 0
    vmax = -math.inf
    vmin = math.inf
    for k in range(n):
        if ref[k]:
            m += 1
            vmax = max(vmax, v_w[k])
            vmin = min(vmin, v_w[k])
    if m > 0:
        if math.isfinite(st[OS_VI]) and st[OS_TI] >= cfg[OC_RA_MIN] and vmax - vmin <= cfg[OC_RA_SPREAD]:
            vr = np.empty(m)
            j = 0
            for k in range(n):
                if ref[k]:
                    vr[j] = v_w[k]
                    j += 1
            st[OS_EP_D] += st[OS_VI] - _median(vr)
            st[OS_EP_T] += st[OS_TI]
            st[OS_EP_N] += 1.0
        return
    ep_n = st[OS_EP_N]
    if ep_n >= 2.0:
        ni = int(ep_n)
        t = st[OS_EP_T] / ni
        e = (st[OS_EP_D] / ni) / t
        sw = cfg[OC_SIGMA_W]
        r = (sw * sw / ni + cfg[OC_RA_VAR] + cfg[OC_Q_V] * t / cfg[OC_DT]) / (t * t)
        p11 = P[1, 1]
        kk = p11 / (p11 + r)
        bmax = cfg[OC_RA_BMAX]
        x[1] = min(max(x[1] + kk * e, -bmax), bmax)
        P[1, 1] = (1.0 - kk) * p11
        P[0, 1] *= (1.0 - kk)
        P[1, 0] = P[0, 1]
        st[OS_N_REANCHOR] += 1.0
    if ep_n > 0.0 or not math.isfinite(st[OS_VI]):
        st[OS_VI] = x[0]
        st[OS_TI] = 0.0
    st[OS_EP_N] = 0.0
    st[OS_EP_D] = 0.0
    st[OS_EP_T] = 0.0


@njit(cache=True)
def speed_observer_update(cfg, st, x, P, w, a, p):  # pragma: no cover
    """One :meth:`SpeedObserver.update` without the upper speed bound, in place.

    Parameters
    ----------
    cfg : ndarray (N_OC,)
        Settings (``OC_*``).
    st : ndarray
        State (``OS_*``, :func:`speed_observer_state_size`); ``x`` (2,) the speed [m/s] and
        accelerometer offset [m/s^2], ``P`` (2, 2) their covariance.
    w : ndarray (n,)
        Wheel spin [rad/s] (NaN or < 0: invalid).
    a : float
        Longitudinal acceleration measured [m/s^2] (NaN: none).
    p : ndarray (n,)
        Brake pressures [Pa].

    Returns
    -------
    float
        The speed estimate [m/s].
    """
    n = w.shape[0]
    re, dt = cfg[OC_RE], cfg[OC_DT]
    o_w, o_aw, o_ns = OS_WHEELS, OS_WHEELS + n, OS_WHEELS + 2 * n
    valid = np.empty(n, dtype=np.bool_)
    v_w = np.empty(n)
    any_valid = False
    for k in range(n):
        valid[k] = math.isfinite(w[k]) and w[k] >= 0
        v_w[k] = w[k] * re if valid[k] else 0.0
        any_valid = any_valid or valid[k]
    if st[OS_INIT] == 0.0:
        best = -math.inf
        for k in range(n):
            if valid[k] and v_w[k] > best:
                best = v_w[k]
        x[0] = best
        st[OS_INIT] = 1.0
        for k in range(n):
            st[o_w + k] = v_w[k]
            st[o_aw + k] = 0.0
            st[o_ns + k] = 0.0
        return x[0]
    fin = math.isfinite(a)
    a_car = a - x[1] if fin else 0.0
    speed_predict(x, P, a if fin else x[1], 0.0, 0.0, dt, cfg[OC_Q_V] if fin else 25.0 * dt,
                  cfg[OC_Q_B])
    if math.isfinite(st[OS_VI]):
        st[OS_VI] += dt * ((a if fin else x[1]) - x[1])
        st[OS_TI] += dt
        if not fin:
            st[OS_VI] = math.nan
    any_braked = False
    braked = np.empty(n, dtype=np.bool_)
    for k in range(n):
        braked[k] = p[k] > cfg[OC_P_BRAKE]
        any_braked = any_braked or braked[k]
    st[OS_SINCE_BRAKE] = 0.0 if any_braked else st[OS_SINCE_BRAKE] + dt
    braking = st[OS_SINCE_BRAKE] <= cfg[OC_RELEASE_HOLD]
    ref = np.empty(n, dtype=np.bool_)
    any_ref = False
    tol = cfg[OC_REF_TOL]
    for k in range(n):
        aw_raw = (v_w[k] - st[o_w + k]) / dt
        st[o_aw + k] += 0.3 * (aw_raw - st[o_aw + k])
        st[o_w + k] = v_w[k]
        ok = abs(st[o_aw + k] - a_car) < tol and abs(aw_raw - a_car) < tol
        st[o_ns + k] = st[o_ns + k] + 1.0 if ok else 0.0
        ref[k] = valid[k] and not braked[k] and st[o_ns + k] >= cfg[OC_REF_STEPS]
        any_ref = any_ref or ref[k]
    _reanchor(cfg, st, x, P, v_w, ref, braking)
    sw = cfg[OC_SIGMA_W]
    if braking and not any_ref:
        st[OS_N_USED] = 0.0
        if any_valid:
            best = -math.inf
            for k in range(n):
                if valid[k] and v_w[k] > best:
                    best = v_w[k]
            if best > x[0]:
                speed_update_held_bias(x, P, best, sw * sw)
                st[OS_N_USED] = 1.0
        x[0] = max(x[0], 0.0)
        return x[0]
    st[OS_N_USED] = speed_update_wheels_chain(x, P, v_w, valid, ref, braking, sw,
                                              cfg[OC_K_SLIP], cfg[OC_GATE], v_w, np.zeros(n))
    x[0] = max(x[0], 0.0)
    if not braking:
        st[OS_VI] = x[0]
        st[OS_TI] = 0.0
    return x[0]
