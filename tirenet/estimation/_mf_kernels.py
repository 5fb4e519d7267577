"""Compiled (numba) kernels of the Magic Formula friction-scale estimator.

The model is the pure-slip Magic Formula of :mod:`tirenet.tire.magic_formula` (Pacejka
2012 eqs. 4.E9-4.E47 as MFeval's ``calculateFx0``, ``calculateFy0``, ``calculateMz0``) at
zero camber, written again here as scalar code with analytic derivatives with respect to
the logarithms of three scale-factor multipliers ``(m, k, t)``:

- ``m`` multiplies the file's friction scaling (``LMUX`` for Fx, ``LMUY`` for Fy and Mz);
- ``k`` multiplies the file's stiffness scaling (``LKX`` for Fx, ``LKY`` for Fy and Mz);
- ``t`` multiplies the file's trail scaling ``LTR`` (Mz only).

``tests/test_mf_estimator.py`` checks values and Jacobians against
:class:`~tirenet.tire.magic_formula.MagicFormula` with ``with_scaling`` (to ~1e-12) and
finite differences: the two transcriptions are independent.

Everything that does not depend on ``(m, k, t)`` (the load terms, the pressure terms at
the file's inflation pressure, the shifts) is computed once per point when the point
arrives (:func:`point_constants`), so that one pass over the window costs two or three
``atan`` and one ``sin``/``cos`` pair per point and channel.

Layout: ``cf`` holds the file's coefficients in the order of :data:`CF_NAMES` (built by
name by :func:`tirenet.estimation.mf_estimator.pack_coefficients`; the ``C_*`` offsets list
the same order, checked against :data:`CF_NAMES` by the test suite); ``buf`` has the rows
``R_*`` below, one column per window point.

ISO-W inputs throughout (tirenet's convention for a tire evaluated as measured; the
caller mirrors the lateral channels for a mirrored tire).
"""

from __future__ import annotations

import math

import numba
import numpy as np

EPS = 1e-6
"""MFeval's epsilon against 0/0 (``magic_formula._EPS``)."""

CF_NAMES: tuple[str, ...] = tuple("""
FNOMIN LFZO UNLOADED_RADIUS
PCX1 LCX PDX1 PDX2 PPX3 PPX4 PKX1 PKX2 PKX3 PPX1 PPX2 LKX PHX1 PHX2 LHX PVX1 PVX2 LVX
PEX1 PEX2 PEX3 PEX4 LEX LMUX
PKY1 PKY2 PKY4 PPY1 PPY2 LKY PHY1 PHY2 LHY PVY1 PVY2 LVY PCY1 LCY PDY1 PDY2 PPY3 PPY4
PEY1 PEY2 PEY3 LEY LMUY
QHZ1 QHZ2 QDZ1 QDZ2 PPZ1 LTR QBZ1 QBZ2 QBZ3 QCZ1 QEZ1 QEZ2 QEZ3 QEZ4 QDZ6 QDZ7 LRES
QBZ9 QBZ10
DPI A_MU
""".split())
"""Coefficients the kernels read (``DPI``: the relative inflation pressure ``dpi`` of
4.E2b at the file's pressure, 0 for MF 5.x; ``A_MU``: the friction-decay ``A_mu`` of 4.E8)."""

(C_FNOMIN, C_LFZO, C_R0,
 C_PCX1, C_LCX, C_PDX1, C_PDX2, C_PPX3, C_PPX4, C_PKX1, C_PKX2, C_PKX3, C_PPX1, C_PPX2, C_LKX,
 C_PHX1, C_PHX2, C_LHX, C_PVX1, C_PVX2, C_LVX,
 C_PEX1, C_PEX2, C_PEX3, C_PEX4, C_LEX, C_LMUX,
 C_PKY1, C_PKY2, C_PKY4, C_PPY1, C_PPY2, C_LKY, C_PHY1, C_PHY2, C_LHY, C_PVY1, C_PVY2, C_LVY,
 C_PCY1, C_LCY, C_PDY1, C_PDY2, C_PPY3, C_PPY4,
 C_PEY1, C_PEY2, C_PEY3, C_LEY, C_LMUY,
 C_QHZ1, C_QHZ2, C_QDZ1, C_QDZ2, C_PPZ1, C_LTR, C_QBZ1, C_QBZ2, C_QBZ3, C_QCZ1, C_QEZ1, C_QEZ2,
 C_QEZ3, C_QEZ4, C_QDZ6, C_QDZ7, C_LRES,
 C_QBZ9, C_QBZ10,
 C_DPI, C_A_MU) = range(len(CF_NAMES))

# modes
MODE_FX, MODE_FY, MODE_MZ, MODE_FYMZ = 0, 1, 2, 3

# rows of the window buffer
(R_X, R_D1, R_K1, R_C, R_EP, R_EN, R_E0, R_SV1, R_DTOP,  # force (x: shifted slip; E for
                                                         # x > 0, x < 0, x = 0)
 R_AT, R_DT1, R_BT1, R_CT, R_ET1, R_EQ4, R_DR1, R_BR9, R_Q10, R_AR0,   # moment
 R_YF, R_YM, R_S, R_FZ, R_ISF, R_ISM, R_SW) = range(26)
N_ROWS = 26

# what the third parameter is: nothing, log of the LTR multiplier, or a slip offset
P3_NONE, P3_TRAIL, P3_SHIFT = 0, 1, 2

# the sums of one pass over the window (the normal equations and what the
# covariance and the hold test need); ``A``, ``BF``, ``BM`` upper triangles in the order
# 00 01 02 11 12 22
(Q_A, Q_G, Q_BF, Q_BM) = (0, 6, 9, 15)
(Q_COST, Q_WSSE_F, Q_WSSE_M, Q_SSE_F, Q_SSE_M) = range(21, 26)
N_SUMS = 26

# the kernel state vector: log factors, their box, the covariance of the last step
# (row-major 3x3), the pass sums at ``p`` for the window (the "base"), whether the base is
# current, and the LM damping carried between updates
K_P, K_LO, K_HI, K_COV, K_BASE, K_BASE_OK, K_LAM = 0, 3, 6, 9, 18, 18 + N_SUMS, 19 + N_SUMS
N_KSTATE = 20 + N_SUMS

(S_MSE_LINE, S_MSE_FIT, S_RATIO, S_UTIL, S_DISTINCT, S_ITER, S_CONV, S_VAR0, S_MUDIR,
 S_DMUDIR, S_NOINFO) = range(11)
N_STEP = 11
SLIP_FLOOR = 1e-12
"""Largest window slip below which the window carries no information (as the brush kernels)."""


@numba.njit(cache=True, inline="always")
def _sgn_nz(x):
    """``sign(x)`` with ``sign(0) = 1`` (MFeval's guard)."""
    return math.copysign(1.0, x + 0.0)


@numba.njit(cache=True, inline="always")
def _sgn(x):
    """numpy's ``sign`` (0 at 0)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@numba.njit(cache=True)
def point_constants(cf, mode, slip, fz, col):
    """Fill the model rows of one window column for a point (ISO-W slip, load ``fz``).

    ``slip`` is the slip ratio ``kappa`` (``MODE_FX``) or the slip angle ``alpha`` [rad];
    ``col`` is the column (a view of ``N_ROWS`` values); rows ``R_X .. R_AR0`` are written.
    """
    fz0p = cf[C_LFZO] * cf[C_FNOMIN]                          # 4.E1
    dfz = (fz - fz0p) / fz0p                                  # 4.E2a
    dpi = cf[C_DPI]
    if mode == MODE_FX:
        cx = cf[C_PCX1] * cf[C_LCX]                           # 4.E11
        mux1 = (cf[C_PDX1] + cf[C_PDX2] * dfz) * (1.0 + cf[C_PPX3] * dpi
                                                  + cf[C_PPX4] * dpi * dpi)   # 4.E13 / lmux*
        kxk = (fz * (cf[C_PKX1] + cf[C_PKX2] * dfz) * math.exp(cf[C_PKX3] * dfz)
               * (1.0 + cf[C_PPX1] * dpi + cf[C_PPX2] * dpi * dpi) * cf[C_LKX])   # 4.E15
        shx = (cf[C_PHX1] + cf[C_PHX2] * dfz) * cf[C_LHX]     # 4.E17
        kx = slip + shx                                       # 4.E10
        # 4.E14 for each sign of kappa_x (a fitted slip offset may move a point across 0)
        ex1 = (cf[C_PEX1] + cf[C_PEX2] * dfz + cf[C_PEX3] * dfz * dfz) * cf[C_LEX]
        col[R_X] = kx
        col[R_D1] = mux1 * fz
        col[R_K1] = kxk
        col[R_C] = cx
        col[R_EP] = min(ex1 * (1.0 - cf[C_PEX4]), 1.0)
        col[R_EN] = min(ex1 * (1.0 + cf[C_PEX4]), 1.0)
        col[R_E0] = min(ex1, 1.0)
        col[R_SV1] = fz * (cf[C_PVX1] + cf[C_PVX2] * dfz) * cf[C_LVX]         # 4.E18 / lmux'
        # the largest value of sin(C*atan(.)) (1 once C >= 1): the peak is D*top + SV
        col[R_DTOP] = mux1 * fz * math.sin(min(cx, 1.0) * 0.5 * math.pi)
        return
    # lateral, gamma = 0 (every camber term vanishes)
    load = (fz / fz0p) / (cf[C_PKY2] * (1.0 + cf[C_PPY2] * dpi))
    kya = (cf[C_PKY1] * fz0p * (1.0 + cf[C_PPY1] * dpi) * math.sin(cf[C_PKY4] * math.atan(load))
           * cf[C_LKY])                                       # 4.E25
    shy = (cf[C_PHY1] + cf[C_PHY2] * dfz) * cf[C_LHY]         # 4.E27 (MF 5.2 alike), gamma 0
    ay = slip + shy                                           # 4.E20
    cy = cf[C_PCY1] * cf[C_LCY]                               # 4.E21
    muy1 = (cf[C_PDY1] + cf[C_PDY2] * dfz) * (1.0 + cf[C_PPY3] * dpi + cf[C_PPY4] * dpi * dpi)
    ey1 = (cf[C_PEY1] + cf[C_PEY2] * dfz) * cf[C_LEY]        # 4.E24, sgn(0) = 1
    col[R_X] = ay
    col[R_D1] = muy1 * fz
    col[R_K1] = kya
    col[R_C] = cy
    col[R_EP] = min(ey1 * (1.0 - cf[C_PEY3]), 1.0)
    col[R_EN] = min(ey1 * (1.0 + cf[C_PEY3]), 1.0)
    col[R_E0] = col[R_EP]
    col[R_SV1] = fz * (cf[C_PVY1] + cf[C_PVY2] * dfz) * cf[C_LVY]             # 4.E29 / lmuy'
    col[R_DTOP] = muy1 * fz * math.sin(min(cy, 1.0) * 0.5 * math.pi)
    if mode == MODE_FY:
        return
    r0 = cf[C_R0]
    ca = math.cos(slip)
    sht = cf[C_QHZ1] + cf[C_QHZ2] * dfz                       # 4.E35
    col[R_AT] = slip + sht                                    # 4.E34
    col[R_DT1] = ((cf[C_QDZ1] + cf[C_QDZ2] * dfz) * (1.0 - cf[C_PPZ1] * dpi) * fz * (r0 / fz0p)
                  * cf[C_LTR] * ca)                           # A60 times cos(alpha') of 4.E33
    col[R_BT1] = (cf[C_QBZ1] + cf[C_QBZ2] * dfz + cf[C_QBZ3] * dfz * dfz) * cf[C_LKY]   # A58
    col[R_CT] = cf[C_QCZ1]                                    # 4.E41
    et1 = cf[C_QEZ1] + cf[C_QEZ2] * dfz + cf[C_QEZ3] * dfz * dfz
    col[R_ET1] = et1                                          # 4.E44
    col[R_EQ4] = et1 * cf[C_QEZ4] * (2.0 / math.pi)
    col[R_DR1] = fz * r0 * (cf[C_QDZ6] + cf[C_QDZ7] * dfz) * cf[C_LRES] * ca * ca   # 4.E47, 4.E36
    col[R_BR9] = cf[C_QBZ9] * cf[C_LKY]                       # 4.E45
    col[R_Q10] = cf[C_QBZ10]
    col[R_AR0] = slip + shy                                   # 4.E37 without SVy/Kya'


@numba.njit(cache=True, inline="always")
def _force(buf, i, ls, lp, dlp, k, shift):
    """Pure Fx0/Fy0 (4.E9 / 4.E19) at column ``i`` (its slip offset by ``shift``) and its
    derivatives.

    Returns ``(f, f_m, f_k, f_s, d, b, b_m, sv, sv_m, kk)``: the force, its derivatives
    w.r.t. ``log m``, ``log k`` and the slip offset, and the intermediates the moment needs.
    """
    c = buf[R_C, i]
    x = buf[R_X, i] + shift
    if x > 0.0:
        e = buf[R_EP, i]
    elif x < 0.0:
        e = buf[R_EN, i]
    else:
        e = buf[R_E0, i]
    d = buf[R_D1, i] * ls
    kk = buf[R_K1, i] * k
    den = c * d + EPS * _sgn_nz(d)
    b = kk / den
    b_m = -b * c * d / den
    sv = buf[R_SV1, i] * lp
    sv_m = buf[R_SV1, i] * dlp
    u = b * x
    au = math.atan(u)
    phi = u - e * (u - au)
    th = c * math.atan(phi)
    sth = math.sin(th)
    # cos(th) from sin(th) (one libm call less; its sign: th beyond pi/2 past the peak).
    # Near |th| = pi/2 this cos is good to ~1e-8 absolute: it enters only the Jacobian.
    cth = math.copysign(math.sqrt(max(1.0 - sth * sth, 0.0)), 0.5 * math.pi - abs(th))
    gu = d * cth * c / (1.0 + phi * phi) * (1.0 - e * (1.0 - 1.0 / (1.0 + u * u)))  # df/du
    dfdb = gu * x
    f = d * sth + sv
    return f, d * sth + dfdb * b_m + sv_m, dfdb * b, gu * b, d, b, b_m, sv, sv_m, kk


@numba.njit(cache=True, inline="always")
def _moment(buf, i, ls, k, t, fy, fy_m, fy_k, b, b_m, sv, sv_m, kk, c):
    """Pure Mz0 (4.E31) at column ``i`` and its derivatives w.r.t. ``log m, log k, log t``."""
    at = buf[R_AT, i]
    ct = buf[R_CT, i]
    bt = buf[R_BT1, i] * k / ls
    w = bt * ct * at
    et_raw = buf[R_ET1, i] + buf[R_EQ4, i] * math.atan(w)
    if et_raw < 1.0:
        et = et_raw
        det_dbt = buf[R_EQ4, i] * ct * at / (1.0 + w * w)
    else:
        et = 1.0
        det_dbt = 0.0
    v = bt * at
    av = math.atan(v)
    psi = v - et * (v - av)
    tht = ct * math.atan(psi)
    dt = buf[R_DT1, i] * t
    ctt = math.cos(tht)
    trail = dt * ctt
    dpsi_dbt = at * (1.0 - et * (1.0 - 1.0 / (1.0 + v * v))) - det_dbt * (v - av)
    stt = math.copysign(math.sqrt(max(1.0 - ctt * ctt, 0.0)), tht)   # sin(tht), Jacobian only
    dtr_dbt = -dt * stt * ct / (1.0 + psi * psi) * dpsi_dbt
    tr_m = -dtr_dbt * bt
    tr_k = dtr_dbt * bt
    # Mz0' = -t*Fy0 (4.E32)
    mzp = -trail * fy
    mzp_m = -(tr_m * fy + trail * fy_m)
    mzp_k = -(tr_k * fy + trail * fy_k)
    mzp_t = mzp
    # residual moment Mzr0 = Dr*cos(atan(Br*alpha_r))*cos(alpha') (4.E36, 4.E45, 4.E37)
    kp = kk + EPS * _sgn_nz(kk)
    br9 = buf[R_BR9, i] * k / ls
    q10 = buf[R_Q10, i] * c
    br = br9 + q10 * b
    br_m = -br9 + q10 * b_m
    br_k = br9 + q10 * b
    ar = buf[R_AR0, i] + sv / kp
    ar_m = sv_m / kp
    ar_k = -sv * kk / (kp * kp)
    g = br * ar
    q = 1.0 / (1.0 + g * g)
    h = math.sqrt(q)
    dh = -g * q * h
    dr = buf[R_DR1, i] * ls
    mzr = dr * h
    mzr_m = mzr + dr * dh * (br_m * ar + br * ar_m)
    mzr_k = dr * dh * (br_k * ar + br * ar_k)
    return mzp + mzr, mzp_m + mzr_m, mzp_k + mzr_k, mzp_t


@numba.njit(cache=True, inline="always")
def _factors(p, p3, ls0, a_mu):
    """``(ls, lp, dlp, k, t, shift)``: the friction scaling ``lmu* = ls0*m``, ``lmu'`` of
    4.E8 and its derivative w.r.t. ``log m``, the stiffness and trail multipliers and the
    slip offset (``p3``: what ``p[2]`` is, ``P3_*``)."""
    ls = ls0 * math.exp(p[0])
    den = 1.0 + (a_mu - 1.0) * ls
    lp = a_mu * ls / den
    dlp = a_mu * ls / (den * den)
    k = math.exp(p[1])
    t = math.exp(p[2]) if p3 == P3_TRAIL else 1.0
    shift = p[2] if p3 == P3_SHIFT else 0.0
    return ls, lp, dlp, k, t, shift


@numba.njit(cache=True)
def model_point(buf, i, mode, p3, ls0, a_mu, p, out):
    """Model values and Jacobian at column ``i`` (for tests): ``out`` (2, 4) gets
    ``[force, d/dp0, d/dp1, d/dp2]`` in row 0 and the same for the moment in row 1
    (``p3``: what ``p[2]`` is, ``P3_*``)."""
    ls, lp, dlp, k, t, shift = _factors(p, p3, ls0, a_mu)
    f, f_m, f_k, f_s, d, b, b_m, sv, sv_m, kk = _force(buf, i, ls, lp, dlp, k, shift)
    out[0, 0] = f
    out[0, 1] = f_m
    out[0, 2] = f_k
    out[0, 3] = f_s if p3 == P3_SHIFT else 0.0
    out[1, :] = 0.0
    if mode >= MODE_MZ:
        mz, mz_m, mz_k, mz_t = _moment(buf, i, ls, k, t, f, f_m, f_k, b, b_m, sv, sv_m, kk,
                                       buf[R_C, i])
        out[1, 0] = mz
        out[1, 1] = mz_m
        out[1, 2] = mz_k
        out[1, 3] = mz_t if p3 == P3_TRAIL else 0.0


@numba.njit(cache=True, inline="always")
def _rows(buf, i, mode, p3, ls, lp, dlp, k, t, shift):
    """Normalised Jacobian rows and residuals of column ``i`` for both channels.

    Returns ``(jf0, jf1, jf2, rf, ef, jm0, jm1, jm2, rm, em)``: ``r = (y - f)/sigma``,
    ``e = y - f``, ``j = df/dp/sigma``; zeros for a channel the mode does not fit and for
    a third parameter the channel does not depend on.
    """
    f, f_m, f_k, f_s, d, b, b_m, sv, sv_m, kk = _force(buf, i, ls, lp, dlp, k, shift)
    jf0 = jf1 = jf2 = rf = ef = 0.0
    if mode != MODE_MZ:
        isf = buf[R_ISF, i]
        ef = buf[R_YF, i] - f
        rf = ef * isf
        jf0 = f_m * isf
        jf1 = f_k * isf
        jf2 = f_s * isf if p3 == P3_SHIFT else 0.0
    jm0 = jm1 = jm2 = rm = em = 0.0
    if mode >= MODE_MZ:
        mz, mz_m, mz_k, mz_t = _moment(buf, i, ls, k, t, f, f_m, f_k, b, b_m, sv, sv_m, kk,
                                       buf[R_C, i])
        ism = buf[R_ISM, i]
        em = buf[R_YM, i] - mz
        rm = em * ism
        jm0 = mz_m * ism
        jm1 = mz_k * ism
        jm2 = mz_t * ism if p3 == P3_TRAIL else 0.0
    return jf0, jf1, jf2, rf, ef, jm0, jm1, jm2, rm, em


@numba.njit(cache=True)
def window_sums(buf, n, mode, npar, p3, ls0, a_mu, p, sums):
    """One pass over the ``n`` window points at the parameters ``p``, into ``sums`` (``Q_*``).

    With the weights ``q = s^2`` (``s`` the slip of the point; the estimator's weights
    ``(|s|/max|s|)^2`` up to a factor common to the window, which cancels in every use):
    ``A = sum q J J^T`` and ``g = sum q J r`` (the normal equations), ``BF``, ``BM`` =
    ``sum q^2 J J^T`` per channel (force, moment; the sandwich covariance), the cost
    ``0.5 sum q r^2``, the weighted sums of squared raw residuals per channel
    ``sum q e^2`` and the unweighted sums of squared normalised residuals ``sum r^2``.
    Only the upper triangles are kept. Returns the cost.
    """
    ls, lp, dlp, k, t, shift = _factors(p, p3, ls0, a_mu)
    a00 = a01 = a02 = a11 = a12 = a22 = g0 = g1 = g2 = 0.0
    f00 = f01 = f02 = f11 = f12 = f22 = 0.0
    m00 = m01 = m02 = m11 = m12 = m22 = 0.0
    cost = wsf = wsm = sf = sm = 0.0
    for i in range(n):
        q = buf[R_SW, i]
        q = q * q
        jf0, jf1, jf2, rf, ef, jm0, jm1, jm2, rm, em = _rows(buf, i, mode, p3, ls, lp, dlp, k,
                                                             t, shift)
        qf0 = q * jf0
        qf1 = q * jf1
        qf2 = q * jf2
        qm0 = q * jm0
        qm1 = q * jm1
        qm2 = q * jm2
        a00 += qf0 * jf0 + qm0 * jm0
        a01 += qf0 * jf1 + qm0 * jm1
        a02 += qf0 * jf2 + qm0 * jm2
        a11 += qf1 * jf1 + qm1 * jm1
        a12 += qf1 * jf2 + qm1 * jm2
        a22 += qf2 * jf2 + qm2 * jm2
        g0 += qf0 * rf + qm0 * rm
        g1 += qf1 * rf + qm1 * rm
        g2 += qf2 * rf + qm2 * rm
        f00 += qf0 * qf0
        f01 += qf0 * qf1
        f02 += qf0 * qf2
        f11 += qf1 * qf1
        f12 += qf1 * qf2
        f22 += qf2 * qf2
        m00 += qm0 * qm0
        m01 += qm0 * qm1
        m02 += qm0 * qm2
        m11 += qm1 * qm1
        m12 += qm1 * qm2
        m22 += qm2 * qm2
        cost += q * (rf * rf + rm * rm)
        wsf += q * ef * ef
        wsm += q * em * em
        sf += rf * rf
        sm += rm * rm
    sums[Q_A + 0] = a00
    sums[Q_A + 1] = a01
    sums[Q_A + 2] = a02
    sums[Q_A + 3] = a11
    sums[Q_A + 4] = a12
    sums[Q_A + 5] = a22
    sums[Q_G + 0] = g0
    sums[Q_G + 1] = g1
    sums[Q_G + 2] = g2
    sums[Q_BF + 0] = f00
    sums[Q_BF + 1] = f01
    sums[Q_BF + 2] = f02
    sums[Q_BF + 3] = f11
    sums[Q_BF + 4] = f12
    sums[Q_BF + 5] = f22
    sums[Q_BM + 0] = m00
    sums[Q_BM + 1] = m01
    sums[Q_BM + 2] = m02
    sums[Q_BM + 3] = m11
    sums[Q_BM + 4] = m12
    sums[Q_BM + 5] = m22
    sums[Q_COST] = 0.5 * cost
    sums[Q_WSSE_F] = wsf
    sums[Q_WSSE_M] = wsm
    sums[Q_SSE_F] = sf
    sums[Q_SSE_M] = sm
    return 0.5 * cost


@numba.njit(cache=True)
def add_point(buf, i, mode, p3, ls0, a_mu, p, sums, sign):
    """Add (``sign`` 1) or remove (-1) column ``i``'s terms at ``p`` to/from ``sums``."""
    ls, lp, dlp, k, t, shift = _factors(p, p3, ls0, a_mu)
    qa = buf[R_SW, i]
    qa = qa * qa
    q = qa * sign
    q2 = qa * qa * sign
    jf0, jf1, jf2, rf, ef, jm0, jm1, jm2, rm, em = _rows(buf, i, mode, p3, ls, lp, dlp, k, t,
                                                         shift)
    jf = (jf0, jf1, jf2)
    jm = (jm0, jm1, jm2)
    h = 0
    for u in range(3):
        sums[Q_G + u] += q * (jf[u] * rf + jm[u] * rm)
        for v in range(u, 3):
            sums[Q_A + h] += q * (jf[u] * jf[v] + jm[u] * jm[v])
            sums[Q_BF + h] += q2 * jf[u] * jf[v]
            sums[Q_BM + h] += q2 * jm[u] * jm[v]
            h += 1
    sums[Q_COST] += 0.5 * q * (rf * rf + rm * rm)
    sums[Q_WSSE_F] += q * ef * ef
    sums[Q_WSSE_M] += q * em * em
    sums[Q_SSE_F] += sign * rf * rf
    sums[Q_SSE_M] += sign * rm * rm


@numba.njit(cache=True, inline="always")
def _tri(u, v):
    """Index of ``(u, v)`` in the packed upper triangle 00 01 02 11 12 22."""
    if u > v:
        u, v = v, u
    return u * 3 - (u * (u - 1)) // 2 + v - u


@numba.njit(cache=True)
def _solve_damped(sums, npar, lam, step):
    """Solve ``(A + lam*diag(A)) step = g`` by Cholesky (``A``, ``g`` from ``sums``).

    Returns False where the damped matrix is not positive definite.
    """
    lmat = np.zeros((3, 3))
    for u in range(npar):
        for v in range(u + 1):
            s = sums[Q_A + _tri(u, v)]
            if u == v:
                s += lam * max(sums[Q_A + _tri(u, u)], 1e-300)
            for w in range(v):
                s -= lmat[u, w] * lmat[v, w]
            if u == v:
                if not (s > 0.0) or not math.isfinite(s):
                    return False
                lmat[u, u] = math.sqrt(s)
            else:
                lmat[u, v] = s / lmat[v, v]
    z = np.zeros(3)
    for u in range(npar):
        s = sums[Q_G + u]
        for w in range(u):
            s -= lmat[u, w] * z[w]
        z[u] = s / lmat[u, u]
    for u in range(npar - 1, -1, -1):
        s = z[u]
        for w in range(u + 1, npar):
            s -= lmat[w, u] * step[w]
        step[u] = s / lmat[u, u]
    return True


COND_MIN = 1e-12
"""Smallest determinant of the correlation form of ``A`` accepted as invertible (ours:
below it a parameter is a combination of the others to ~1e-6, i.e. not determined)."""


@numba.njit(cache=True)
def symmetric_inverse(sums, off, npar, inv):
    """Inverse of the packed symmetric matrix ``sums[off:off+6]`` (first ``npar`` rows).

    Returns False (``inv`` untouched) where the matrix is singular to working precision
    relative to its diagonal (a parameter the data do not determine).
    """
    d = np.zeros(3)
    for u in range(npar):
        auu = sums[off + _tri(u, u)]
        if not (auu > 0.0) or not math.isfinite(auu):
            return False
        d[u] = 1.0 / math.sqrt(auu)
    c = np.eye(3)
    for u in range(npar):
        for v in range(npar):
            c[u, v] = sums[off + _tri(u, v)] * d[u] * d[v]
    c00 = c[1, 1] * c[2, 2] - c[1, 2] * c[2, 1]
    c01 = -(c[1, 0] * c[2, 2] - c[1, 2] * c[2, 0])
    c02 = c[1, 0] * c[2, 1] - c[1, 1] * c[2, 0]
    det = c[0, 0] * c00 + c[0, 1] * c01 + c[0, 2] * c02
    if not det > COND_MIN:
        return False
    ci = np.empty((3, 3))
    ci[0, 0] = c00
    ci[0, 1] = -(c[0, 1] * c[2, 2] - c[0, 2] * c[2, 1])
    ci[0, 2] = c[0, 1] * c[1, 2] - c[0, 2] * c[1, 1]
    ci[1, 1] = c[0, 0] * c[2, 2] - c[0, 2] * c[2, 0]
    ci[1, 2] = -(c[0, 0] * c[1, 2] - c[0, 2] * c[1, 0])
    ci[2, 2] = c[0, 0] * c[1, 1] - c[0, 1] * c[1, 0]
    for u in range(npar):
        for v in range(u, npar):
            val = ci[u, v] / det * d[u] * d[v]
            inv[u, v] = val
            inv[v, u] = val
    return True


@numba.njit(cache=True)
def lm_iterate(buf, n, mode, npar, p3, ls0, a_mu, p, lo, hi, max_iter, xtol, lam0, sums):
    """Bounded Levenberg-Marquardt (Marquardt's diagonal scaling) from ``p``, whose pass
    sums over the window are ``sums`` on entry.

    ``p`` (3,) and ``sums`` are overwritten with the solution and its sums; steps are
    projected onto the box ``[lo, hi]`` (log factors). Every iteration is one full pass
    over the window. Returns ``(n_iter, converged, lam)``.
    """
    trial = np.empty(N_SUMS)
    pn = np.empty(3)
    step = np.zeros(3)
    cost = sums[Q_COST]
    lam = lam0
    it = 0
    converged = False
    while it < max_iter:
        it += 1
        if not _solve_damped(sums, npar, lam, step):
            lam *= 10.0
            if lam > 1e12:
                break
            continue
        moved = 0.0
        for u in range(3):
            pn[u] = p[u]
        for u in range(npar):
            pn[u] = min(max(p[u] + step[u], lo[u]), hi[u])
            moved += abs(pn[u] - p[u])
        cn = window_sums(buf, n, mode, npar, p3, ls0, a_mu, pn, trial)
        if cn <= cost:
            rel = (cost - cn) / (cost + 1e-300)
            for u in range(3):
                p[u] = pn[u]
            for u in range(N_SUMS):
                sums[u] = trial[u]
            cost = cn
            lam = max(lam * 0.3, 1e-9)
            if moved < xtol or rel < 1e-12:
                converged = True
                break
        else:
            lam *= 4.0
            if lam > 1e12:
                converged = True  # no descent direction left: at a (bounded) minimum
                break
    return it, converged, lam


@numba.njit(cache=True)
def insert_point(cf, mode, p3, ls0, a_mu, buf, col, full, slip, yf, ym, fz, isf, ism,
                 kstate):
    """Write a new point into column ``col`` (replacing the oldest one when ``full``) and
    keep the base sums of ``kstate`` current (the old column's terms out, the new in)."""
    base = kstate[K_BASE:K_BASE + N_SUMS]
    ok = kstate[K_BASE_OK] > 0.0
    p = kstate[K_P:K_P + 3]
    if ok and full:
        add_point(buf, col, mode, p3, ls0, a_mu, p, base, -1.0)
    c = buf[:, col]
    point_constants(cf, mode, slip, fz, c)
    buf[R_YF, col] = yf
    buf[R_YM, col] = ym
    buf[R_S, col] = slip
    buf[R_FZ, col] = fz
    buf[R_ISF, col] = isf
    buf[R_ISM, col] = ism
    buf[R_SW, col] = abs(slip)
    if ok:
        add_point(buf, col, mode, p3, ls0, a_mu, p, base, 1.0)


@numba.njit(cache=True)
def estimator_step(buf, n, newest, mode, npar, p3, ls0, a_mu, kstate, max_iter, xtol, res):
    """One update of the streaming estimator on the first ``n`` window columns.

    ``kstate`` (``K_*``): the log factors ``p``, their box, the covariance of the last
    step (NaN where not identifiable), the base sums at ``p`` (recomputed by a full pass
    when not current), the LM damping. ``newest`` is the column of the newest point (the
    load at which the friction is reported). Computes the weighted straight line with
    intercept on the primary channel (Fx, Fy, or Mz for the moment modes), iterates the
    warm-started LM (each iteration a pass over the window), and fills ``res`` (``S_*``):
    mean squared errors of the line and of the fit on the primary channel and their
    ratio, the force utilisation ``max|F|/F_peak`` under the fit (NaN for ``mz``), whether
    the window holds ``npar + 1`` distinct slips, iterations, convergence, the variance
    of ``log m``, the fitted peak friction in the data's direction at the newest load
    and its derivative w.r.t. ``log m``, and a no-information flag (no slip at all).
    """
    for u in range(N_STEP):
        res[u] = 0.0
    for u in range(K_COV, K_COV + 9):
        kstate[u] = math.nan
    s = buf[R_S]
    smax = 0.0
    imax = 0
    for i in range(n):
        v = abs(s[i])
        if v > smax:
            smax = v
            imax = i
    if not smax > SLIP_FLOOR:
        res[S_NOINFO] = 1.0
        res[S_MSE_FIT] = math.nan
        kstate[K_BASE_OK] = 0.0
        return
    # distinct slips (the parameters plus one residual degree of freedom)
    need = npar + 1
    vals = np.empty(4)
    nd = 0
    tol = 1e-9 * smax
    for i in range(n):
        new = True
        for j in range(nd):
            if abs(s[i] - vals[j]) <= tol:
                new = False
                break
        if new:
            vals[nd] = s[i]
            nd += 1
            if nd >= need:
                break
    res[S_DISTINCT] = 1.0 if nd >= need else 0.0
    # the weighted straight line with intercept on the primary channel
    prim = R_YM if mode >= MODE_MZ else R_YF
    sxx = sxy = sx = sy = wsum = 0.0
    for i in range(n):
        x = s[i]
        ww = x * x
        y = buf[prim, i]
        sxx += ww * x * x
        sxy += ww * x * y
        sx += ww * x
        sy += ww * y
        wsum += ww
    kl = sxy / sxx
    a0 = 0.0
    det = wsum * sxx - sx * sx
    if det > 1e-12 * wsum * sxx:
        kl = (wsum * sxy - sx * sy) / det
        a0 = (sy - kl * sx) / wsum
    acc = 0.0
    for i in range(n):
        r = s[i] * (buf[prim, i] - a0 - kl * s[i])
        acc += r * r
    mse_line = acc / wsum
    # the fit, from the base sums at p
    p = kstate[K_P:K_P + 3]
    base = kstate[K_BASE:K_BASE + N_SUMS]
    if kstate[K_BASE_OK] <= 0.0:
        window_sums(buf, n, mode, npar, p3, ls0, a_mu, p, base)
        kstate[K_BASE_OK] = 1.0
    it, conv, lam = lm_iterate(buf, n, mode, npar, p3, ls0, a_mu, p, kstate[K_LO:K_LO + 3],
                               kstate[K_HI:K_HI + 3], max_iter, xtol, kstate[K_LAM], base)
    kstate[K_LAM] = lam
    mse_fit = (base[Q_WSSE_M] if mode >= MODE_MZ else base[Q_WSSE_F]) / wsum
    res[S_MSE_LINE] = mse_line
    res[S_MSE_FIT] = mse_fit
    if mse_fit > 0.0:
        res[S_RATIO] = mse_line / mse_fit
    elif mse_line > 0.0:
        res[S_RATIO] = math.inf
    res[S_ITER] = it
    res[S_CONV] = 1.0 if conv else 0.0
    # sandwich covariance A^-1 (v_f BF + v_m BM) A^-1: v_f, v_m are the variances of the
    # normalised residuals per channel, estimated from the unweighted residuals with
    # n - npar degrees of freedom in all (the weights are not inverse variances)
    nf = n if mode != MODE_MZ else 0
    nm = n if mode >= MODE_MZ else 0
    ntot = nf + nm
    dof = ntot - npar
    ainv = np.zeros((3, 3))
    if dof >= 1 and symmetric_inverse(base, Q_A, npar, ainv):
        vf = base[Q_SSE_F] / nf * ntot / dof if nf > 0 else 0.0
        vm = base[Q_SSE_M] / nm * ntot / dof if nm > 0 else 0.0
        mid = np.zeros((3, 3))
        for u in range(npar):
            for v in range(npar):
                h = _tri(u, v)
                mid[u, v] = vf * base[Q_BF + h] + vm * base[Q_BM + h]
        for u in range(npar):
            for v in range(npar):
                acc2 = 0.0
                for w in range(npar):
                    for z in range(npar):
                        acc2 += ainv[u, w] * mid[w, z] * ainv[z, v]
                kstate[K_COV + 3 * u + v] = acc2
        res[S_VAR0] = kstate[K_COV]
    else:
        res[S_VAR0] = math.inf
    # the fitted peak friction at the newest load, in the direction of the data's force
    ls, lp, dlp, k, t, shift = _factors(p, p3, ls0, a_mu)
    sgn = _sgn_nz(buf[R_X, imax]) * _sgn_nz(buf[R_K1, imax])
    fzn = buf[R_FZ, newest]
    res[S_MUDIR] = (buf[R_DTOP, newest] * ls + sgn * buf[R_SV1, newest] * lp) / fzn
    res[S_DMUDIR] = (buf[R_DTOP, newest] * ls + sgn * buf[R_SV1, newest] * dlp) / fzn
    # utilisation of the force channel under the fit, each point's force less three
    # standard deviations of its noise (estimated from the residuals): a fit whose peak
    # the data exceed by more than the noise is the model bent to something else
    if mode == MODE_MZ:
        res[S_UTIL] = math.nan
    else:
        vfn = base[Q_SSE_F] / max(n - npar, 1)
        sd = math.sqrt(max(vfn, 0.0))
        util = 0.0
        for i in range(n):
            pk = abs(buf[R_DTOP, i] * ls + sgn * buf[R_SV1, i] * lp)
            uu = (abs(buf[R_YF, i]) - 3.0 * sd / buf[R_ISF, i]) / pk
            if uu > util:
                util = uu
        res[S_UTIL] = util
