"""Compiled (numba) kernels of the brush-model estimators.

Parameters are estimated in log space, ``p = (log mu, log C)``, which keeps both
positive (the reparameterisation asked for by scipy's bound-less ``lm``), and
the model is the one of :mod:`tirenet.tire.brush` (its scalar kernels are reused,
not rewritten). ``kind`` selects the model:

- ``KIND_FORCE`` (0): ``y = F(s)`` with ``s`` the theoretical slip; the caller
  maps Fx (``s = lam/(1+lam)``, ``y = Fx``) and Fy (``s = tan(alpha)``, ``y = -Fy``);
- ``KIND_MOMENT`` (1): ``y = Mz(u)`` with ``u = tan(alpha)`` and the half contact
  length ``a`` per point.

Pitfall for developers: numba's on-disk cache (``cache=True``) is keyed by this
file, not by the brush kernels it inlines. ``import tirenet`` therefore points
numba's cache at a folder keyed by every tirenet/envs source file
(``tirenet._set_numba_cache_dir``), so an edit anywhere starts a fresh cache.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from tirenet.tire.brush import _force, _moment

KIND_FORCE = 0
KIND_MOMENT = 1


@numba.njit(cache=True, inline="always")
def _model(kind, s, c, m, a):
    """``(value, d/dC, d/dm)`` of the selected brush model at one point."""
    if kind == KIND_FORCE:
        return _force(s, c, m)
    return _moment(s, c, m, a)


@numba.njit(cache=True)
def model_and_jacobian(kind, s, fz, a, p, f_out, j_out):
    """Evaluate the model and its Jacobian w.r.t. ``(log mu, log C)`` in place.

    ``s, fz, a, f_out`` have shape (n,); ``j_out`` (n, 2).
    """
    mu = math.exp(p[0])
    c = math.exp(p[1])
    for i in range(s.shape[0]):
        m = mu * fz[i]
        f, dfdc, dfdm = _model(kind, s[i], c, m, a[i])
        f_out[i] = f
        j_out[i, 0] = dfdm * m  # dF/dlog(mu) = dF/dm * mu*Fz
        j_out[i, 1] = dfdc * c  # dF/dlog(C)


@numba.njit(cache=True)
def _normal_equations(kind, s, y, fz, a, sw, p, jtj, jtr):
    """Fill ``J^T J`` (2x2) and ``J^T r`` (2,) of the weighted problem; return the cost."""
    mu = math.exp(p[0])
    c = math.exp(p[1])
    j00 = j01 = j11 = g0 = g1 = acc = 0.0
    for i in range(s.shape[0]):
        m = mu * fz[i]
        f, dfdc, dfdm = _model(kind, s[i], c, m, a[i])
        w = sw[i]
        r = w * (y[i] - f)
        d0 = w * dfdm * m
        d1 = w * dfdc * c
        j00 += d0 * d0
        j01 += d0 * d1
        j11 += d1 * d1
        g0 += d0 * r
        g1 += d1 * r
        acc += r * r
    jtj[0, 0] = j00
    jtj[0, 1] = j01
    jtj[1, 0] = j01
    jtj[1, 1] = j11
    jtr[0] = g0
    jtr[1] = g1
    return 0.5 * acc


@numba.njit(cache=True)
def sandwich_terms(kind, s, y, fz, a, sw, p):
    """``(B00, B01, B11, sse)``: ``B = J^T W^2 J`` (``W = sw**2``) and the *unweighted*
    residual sum of squares at ``p``, for the sandwich covariance of a weighted fit
    whose weights are not inverse variances (see :func:`tirenet.estimation.fit.covariance_std`)."""
    mu = math.exp(p[0])
    c = math.exp(p[1])
    b00 = b01 = b11 = sse = 0.0
    for i in range(s.shape[0]):
        m = mu * fz[i]
        f, dfdc, dfdm = _model(kind, s[i], c, m, a[i])
        w2 = sw[i] * sw[i]
        w2 *= w2
        d0 = dfdm * m
        d1 = dfdc * c
        b00 += w2 * d0 * d0
        b01 += w2 * d0 * d1
        b11 += w2 * d1 * d1
        r = y[i] - f
        sse += r * r
    return b00, b01, b11, sse


@numba.njit(cache=True)
def lm_solve(kind, s, y, fz, a, sw, p, lo, hi, max_iter, xtol, lam0, jtj_out):
    """Bounded Levenberg-Marquardt (Marquardt's diagonal scaling) on two parameters.

    ``p`` (2,) is the start and is overwritten with the solution; steps are
    projected onto the box ``[lo, hi]`` (log space). ``sw`` are the square roots
    of the weights. Returns ``(cost, n_iter, converged)`` and leaves ``J^T J`` at
    the solution in ``jtj_out`` (for the covariance).
    """
    jtj = np.empty((2, 2))
    jtr = np.empty(2)
    jtj_n = np.empty((2, 2))
    jtr_n = np.empty(2)
    pn = np.empty(2)
    cost = _normal_equations(kind, s, y, fz, a, sw, p, jtj, jtr)
    lam = lam0
    converged = False
    it = 0
    while it < max_iter:
        it += 1
        d0 = max(jtj[0, 0], 1e-12 * (jtj[1, 1] + 1e-300))
        d1 = max(jtj[1, 1], 1e-12 * (jtj[0, 0] + 1e-300))
        a00 = jtj[0, 0] + lam * d0
        a11 = jtj[1, 1] + lam * d1
        a01 = jtj[0, 1]
        det = a00 * a11 - a01 * a01
        if not (det > 0.0) or not math.isfinite(det):
            lam *= 10.0
            if lam > 1e12:
                break
            continue
        st0 = (a11 * jtr[0] - a01 * jtr[1]) / det
        st1 = (a00 * jtr[1] - a01 * jtr[0]) / det
        pn[0] = min(max(p[0] + st0, lo[0]), hi[0])
        pn[1] = min(max(p[1] + st1, lo[1]), hi[1])
        # one pass gives the trial cost and, if accepted, the next normal equations
        cn = _normal_equations(kind, s, y, fz, a, sw, pn, jtj_n, jtr_n)
        if cn <= cost:
            step = abs(pn[0] - p[0]) + abs(pn[1] - p[1])
            rel = (cost - cn) / (cost + 1e-300)
            p[0] = pn[0]
            p[1] = pn[1]
            cost = cn
            for i in range(2):  # element by element: no broadcasting checks to compile
                jtr[i] = jtr_n[i]
                for j in range(2):
                    jtj[i, j] = jtj_n[i, j]
            lam = max(lam * 0.3, 1e-9)
            if step < xtol or rel < 1e-12:
                converged = True
                break
        else:
            lam *= 4.0
            if lam > 1e12:
                converged = True  # no descent direction left: at a (bounded) minimum
                break
    for i in range(2):
        for j in range(2):
            jtj_out[i, j] = jtj[i, j]
    return cost, it, converged


# Layout of the real-time buffers (rows of ``buf``) and of the ``state`` vector. State
# (``st``, ``ef``) stays in arrays laid out by offsets: its scalars are mutable and shared in
# place by every kernel that updates them (a named tuple is immutable in numba).
ROW_S, ROW_Y, ROW_FZ, ROW_A, ROW_SW = 0, 1, 2, 3, 4
SLIP_FLOOR = 1e-12
"""Largest window slip below which a window carries no information (ours: the slip
resolution of any wheel-speed sensor is ~1e-4; below 1e-12 the weights underflow)."""
XTOL_REALTIME = 1e-5  # step in log(mu), log(C): 1e-5 relative, far below the noise
ST_P0, ST_P1, ST_LO0, ST_LO1, ST_HI0, ST_HI1, ST_J00, ST_J01, ST_J11 = range(9)
ST_B00, ST_B01, ST_B11, ST_SSE = range(9, 13)
N_STATE = 13


@numba.njit(cache=True)
def realtime_step(kind, buf, n, weight_power, state, max_iter, intercept):
    """One real-time estimator step on the first ``n`` window points.

    ``buf`` (5, N) holds the rows ``s, y, fz, a, sw`` (see ``ROW_*``); ``state``
    (``N_STATE``,) the parameters, their box, ``J^T W J``, ``J^T W^2 J`` and the
    unweighted residual sum of squares (see ``ST_*``), updated in place. A window
    without any slip carries no information: ``mse_fit`` is then NaN.
    Computes the square-root weights ``(|s|/max|s|)**(weight_power/2)`` into the
    ``sw`` row, the weighted least-squares line through the origin ``y = k*s``
    and its mean squared error, then the warm-started bounded LM fit and its
    mean squared error. Returns ``(mse_line, mse_fit, k_line, sum_of_weights,
    utilisation, distinct3)``: the utilisation is ``max |y|/(mu*Fz)`` over the window
    under the fit (meaningful for forces; for the moment it is a moment/force ratio, not
    a utilisation); ``distinct3`` says the window holds at least three distinct slip
    values (with two, however often repeated, the two parameters fit exactly: not
    identifiable). A window whose largest slip is below ``SLIP_FLOOR`` carries no
    information either (``mse_fit`` NaN).
    """
    s = buf[ROW_S, :n]
    y = buf[ROW_Y, :n]
    sw = buf[ROW_SW, :n]
    smax = 0.0
    s_lo = math.inf
    s_hi = -math.inf
    for i in range(n):
        v = abs(s[i])
        if v > smax:
            smax = v
        s_lo = min(s_lo, s[i])
        s_hi = max(s_hi, s[i])
    if smax <= SLIP_FLOOR:
        return 0.0, math.nan, 0.0, 0.0, 0.0, False
    # identifiability: two parameters plus one residual degree of freedom need three
    # distinct slip values (two values, however often repeated, are fitted exactly)
    eps = 1e-9 * smax
    distinct3 = False
    if s_hi - s_lo > eps:
        for i in range(n):
            if s[i] - s_lo > eps and s_hi - s[i] > eps:
                distinct3 = True
                break
    half = 0.5 * weight_power
    inv = 1.0 / smax
    sxx = sxy = wsum = sx = sy = 0.0
    for i in range(n):
        if half == 0.0:
            w = 1.0
        elif half == 1.0:  # the default weight_power = 2: skip pow()
            w = abs(s[i]) * inv
        else:
            w = (abs(s[i]) * inv) ** half
        sw[i] = w
        ww = w * w
        sxx += ww * s[i] * s[i]
        sxy += ww * s[i] * y[i]
        sx += ww * s[i]
        sy += ww * y[i]
        wsum += ww
    # weighted least-squares line: y = k*s, or y = a0 + k*s with the intercept
    a0 = 0.0
    if not sxx > 0.0:  # weights underflowed (slips near SLIP_FLOOR): no information
        return 0.0, math.nan, 0.0, 0.0, 0.0, False
    k = sxy / sxx
    if intercept:
        det = wsum * sxx - sx * sx
        if det > 1e-12 * wsum * sxx:
            k = (wsum * sxy - sx * sy) / det
            a0 = (sy - k * sx) / wsum
    acc = 0.0
    for i in range(n):
        r = sw[i] * (y[i] - a0 - k * s[i])
        acc += r * r
    mse_line = acc / wsum
    p = state[ST_P0:ST_P1 + 1]
    jtj = np.empty((2, 2))
    cost, _it, _conv = lm_solve(
        kind, s, y, buf[ROW_FZ, :n], buf[ROW_A, :n], sw, p,
        state[ST_LO0:ST_LO1 + 1], state[ST_HI0:ST_HI1 + 1], max_iter, XTOL_REALTIME, 1e-3, jtj,
    )
    state[ST_J00] = jtj[0, 0]
    state[ST_J01] = jtj[0, 1]
    state[ST_J11] = jtj[1, 1]
    b00, b01, b11, sse = sandwich_terms(kind, s, y, buf[ROW_FZ, :n], buf[ROW_A, :n], sw, p)
    state[ST_B00] = b00
    state[ST_B01] = b01
    state[ST_B11] = b11
    state[ST_SSE] = sse
    # friction utilisation the window reached under the fitted mu: max |y| / (mu*Fz)
    mu = math.exp(p[0])
    fz = buf[ROW_FZ, :n]
    util = 0.0
    for i in range(n):
        u = abs(y[i]) / (mu * fz[i])
        if u > util:
            util = u
    return mse_line, 2.0 * cost / wsum, k, wsum, util, distinct3


# ---------------------------------------------------------------------------------------
# The whole real-time update (RealtimeEstimator.update, callable from the ABS envs'
# compiled step). Config ``cfg`` (RealtimeConfig), estimate and bookkeeping ``ef`` (EF_*).
# ---------------------------------------------------------------------------------------


class RealtimeConfig(NamedTuple):
    """Settings of :func:`realtime_update` (floats; built by keyword in
    :class:`~tirenet.estimation.realtime.RealtimeEstimator`, read by field name): ``kind``
    (``KIND_*``), the measurement ``sign``, ``fx`` mode (1/0), ``window`` and ``min_points``
    [points], ``slip_threshold`` (NaN: none), ``nonlinearity_ratio``, ``weight_power``,
    ``max_iter`` (LM iterations), ``line_intercept`` (1/0), ``max_utilization``,
    ``change_points`` (0: off), ``change_ratio``, and the bounds of log mu ``log_mu_lo``,
    ``log_mu_hi``."""

    kind: float
    sign: float
    fx: float
    window: float
    min_points: float
    slip_threshold: float
    nonlinearity_ratio: float
    weight_power: float
    max_iter: float
    line_intercept: float
    max_utilization: float
    change_points: float
    change_ratio: float
    log_mu_lo: float
    log_mu_hi: float


EF_MU, EF_STD, EF_VALID, EF_UPDATED, EF_C, EF_NONLIN, EF_NPTS, EF_UTIL = range(8)
EF_COUNT, EF_HEAD, EF_NCHANGES, EF_CREF = range(8, 12)
N_EF = 12
"""Estimate layout: the :class:`~tirenet.estimation.realtime.Estimate` fields, then the
window's point count and ring head, the change count and the reference stiffness of the
change detection (NaN: none)."""


@numba.njit(cache=True)
def covariance_std(j00, j01, j11, b00, b01, b11, sse, n, mu, c):  # pragma: no cover
    """See :func:`tirenet.estimation.fit.covariance_std` (the one implementation)."""
    if n - 2 < 1 or not (math.isfinite(sse) and math.isfinite(j00) and math.isfinite(j11)):
        return math.inf, math.inf
    s2 = sse / (n - 2)
    det = j00 * j11 - j01 * j01
    if det > 1e-10 * j00 * j11 and det > 0.0:
        a00, a01, a11 = j11 / det, -j01 / det, j00 / det
        v0 = a00 * (a00 * b00 + a01 * b01) + a01 * (a00 * b01 + a01 * b11)
        v1 = a01 * (a01 * b00 + a11 * b01) + a11 * (a01 * b01 + a11 * b11)
        return mu * math.sqrt(max(s2 * v0, 0.0)), c * math.sqrt(max(s2 * v1, 0.0))
    if j00 > 0.0 and j11 <= 1e-12 * j00:
        return mu * math.sqrt(s2 * b00) / j00, math.inf
    return math.inf, math.inf


@numba.njit(cache=True)
def np_sum(a):  # pragma: no cover
    """``numpy.sum`` of a contiguous 1-D float64 array, bit for bit (numpy's pairwise
    summation: a plain loop below 8 values, eight accumulators up to 128, halves above)."""
    n = a.shape[0]
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = a[0], a[1], a[2], a[3]
        r4, r5, r6, r7 = a[4], a[5], a[6], a[7]
        i = 8
        while i < n - (n % 8):
            r0 += a[i]
            r1 += a[i + 1]
            r2 += a[i + 2]
            r3 += a[i + 3]
            r4 += a[i + 4]
            r5 += a[i + 5]
            r6 += a[i + 6]
            r7 += a[i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return np_sum(a[:n2]) + np_sum(a[n2:])


@numba.njit(cache=True)
def _detect_change(cfg, buf, slip, st, ef):  # pragma: no cover
    """Change detection of :meth:`RealtimeEstimator.update` (see ``change_points``)."""
    k = int(cfg.change_points)
    win = int(cfg.window)
    head = int(ef[EF_HEAD])
    idx = np.empty(k, dtype=np.int64)
    for j in range(k):
        idx[j] = (head - 1 - j) % win
    mu = ef[EF_MU]
    c = ef[EF_C] if math.isnan(ef[EF_CREF]) else ef[EF_CREF]
    err = np.empty(k)
    mm = np.empty(k)
    used_max = -math.inf
    for j in range(k):
        s = buf[ROW_S, idx[j]]
        y = buf[ROW_Y, idx[j]]
        fz = buf[ROW_FZ, idx[j]]
        m = mu * fz
        theta = c / (3.0 * m)
        a = abs(s)
        if a >= 1.0 / theta:
            u = 1.0
        else:
            u = 1.0 - math.pow(1.0 - theta * a, 3.0)
        err[j] = abs(y) - m * u
        mm[j] = m
        used = abs(y) / fz
        if used > used_max:
            used_max = used
    bias = np_sum(err) / k
    noise = math.sqrt(max(st[ST_SSE], 0.0) / max(ef[EF_COUNT], 1.0))
    tol = max(cfg.change_ratio * (np_sum(mm) / k), 3.0 * noise / math.sqrt(k))
    if not abs(bias) > tol:
        return
    ef[EF_NCHANGES] += 1.0
    tmp = np.empty((buf.shape[0], k))
    tsl = np.empty(k)
    for j in range(k):                  # oldest first
        src = idx[k - 1 - j]
        for r in range(buf.shape[0]):
            tmp[r, j] = buf[r, src]
        tsl[j] = slip[src]
    for j in range(k):
        for r in range(buf.shape[0]):
            buf[r, j] = tmp[r, j]
        slip[j] = tsl[j]
    for j in range(k, win):
        for r in range(buf.shape[0]):
            buf[r, j] = 1.0
    ef[EF_COUNT] = k
    ef[EF_HEAD] = k % win
    for q in range(ST_J00, st.shape[0]):
        st[q] = 0.0
    lo, hi = cfg.log_mu_lo, cfg.log_mu_hi
    st[ST_P0] = min(max(math.log(max(used_max, 1e-9)), lo + 1e-6), hi - 1e-6)
    ef[EF_CREF] = math.nan
    ef[EF_STD] = math.inf
    ef[EF_VALID] = 0.0
    ef[EF_UPDATED] = 0.0
    ef[EF_NPTS] = k


@numba.njit(cache=True)
def realtime_update(cfg, buf, slip_raw, st, ef, slip, measured, fz, av):  # pragma: no cover
    """One point into a real-time estimator, in place (:meth:`RealtimeEstimator.update`).

    Parameters
    ----------
    cfg : RealtimeConfig
        The estimator's settings.
    buf : ndarray (5, window)
        Window rows ``s, y, fz, a, sw`` (``ROW_*``); ``slip_raw`` (window,) the raw slips.
    st : ndarray (N_STATE,)
        Fit state (``ST_*``); ``ef`` (N_EF,) the estimate and bookkeeping (``EF_*``).
    slip, measured, fz, av : float
        The point: slip ratio [-] or slip angle [rad], Fx / Fy [N] or Mz [N m], load [N],
        half contact length [m] (``mz``; 1 otherwise). Checked by the caller.
    """
    kind = int(cfg.kind)
    if kind == KIND_FORCE:
        if cfg.fx > 0.0:
            s = slip / (1.0 + slip)
        else:
            s = math.tan(slip)
    else:
        s = math.tan(slip)
    win = int(cfg.window)
    i = int(ef[EF_HEAD])
    buf[0, i] = s
    buf[1, i] = cfg.sign * measured
    buf[2, i] = fz
    buf[3, i] = av
    slip_raw[i] = slip
    ef[EF_HEAD] = (i + 1) % win
    if ef[EF_COUNT] < win:
        ef[EF_COUNT] += 1.0
    n = int(ef[EF_COUNT])
    thr = cfg.slip_threshold
    below = False
    if not math.isnan(thr):
        smax = 0.0
        for j in range(n):
            smax = max(smax, abs(slip_raw[j]))
        below = smax < thr
    if n < cfg.min_points or below:
        ef[EF_UPDATED] = 0.0
        ef[EF_NONLIN] = 0.0
        ef[EF_NPTS] = n
        return
    lo, hi = cfg.log_mu_lo, cfg.log_mu_hi
    if st[0] <= lo or st[0] >= hi:
        st[0] = math.log(ef[EF_MU])       # the last fit stuck on a bound: restart
    mse_line, mse_fit, _k, _wsum, util, distinct3 = realtime_step(
        kind, buf, n, cfg.weight_power, st, int(cfg.max_iter), cfg.line_intercept > 0.0)
    if not mse_fit >= 0.0:
        ratio = 0.0
    elif mse_fit > 0.0:
        ratio = mse_line / mse_fit
    else:
        ratio = math.inf if mse_line > 0.0 else 0.0
    p0 = st[0]
    physical = kind != KIND_FORCE or util <= cfg.max_utilization
    accepted = False
    if ratio > cfg.nonlinearity_ratio and lo + 1e-9 < p0 < hi - 1e-9 and distinct3 and physical:
        mu = math.exp(p0)
        c = math.exp(st[1])
        mu_std, _cs = covariance_std(st[ST_J00], st[ST_J01], st[ST_J11], st[ST_B00],
                                     st[ST_B01], st[ST_B11], st[ST_SSE], n, mu, c)
        if kind != KIND_FORCE:
            util = math.nan
        if math.isfinite(mu_std):
            was_valid = ef[EF_VALID] > 0.0
            ef[EF_MU] = mu
            ef[EF_STD] = mu_std
            ef[EF_VALID] = 1.0
            ef[EF_UPDATED] = 1.0
            ef[EF_C] = c
            ef[EF_NONLIN] = ratio
            ef[EF_NPTS] = n
            ef[EF_UTIL] = util
            if not was_valid:
                ef[EF_CREF] = c
            accepted = True
    if not accepted:
        ef[EF_UPDATED] = 0.0
        ef[EF_NONLIN] = ratio
        ef[EF_NPTS] = n
    cp = cfg.change_points
    if cp > 0.0 and ef[EF_VALID] > 0.0 and kind == KIND_FORCE and n >= cp:
        _detect_change(cfg, buf, slip_raw, st, ef)
