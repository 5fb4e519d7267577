"""Batch Levenberg-Marquardt fit of the brush model (paper sections 4-6).

``fit_brush`` fits ``(mu, C)`` of :mod:`tirenet.tire.brush` to force-slip or
moment-slip data with scipy's MINPACK Levenberg-Marquardt (``least_squares(
method="lm")``) and an analytic Jacobian. Positivity comes from the
reparameterisation ``mu = exp(p0)``, ``C = exp(p1)`` (``lm`` takes no bounds).

Pitfall: on data that do not yet bend (low friction utilisation) the peak is
not observable and an unbounded fit lets ``mu`` run away (to 1e9 and beyond);
``mu_std`` then is huge, which is the honest answer, and ``valid`` is False.

Honesty of the result (``BrushFit.identifiable`` / ``valid``): two parameters need at
least three distinct slip values (two points, or one slip value repeated, fit exactly and
leave no residual to estimate the noise from: ``mu_std`` is then ``inf``, never 0); a
rank-deficient Jacobian gives ``inf`` unless every point is in full sliding (only the
friction is then identifiable); a fitted friction that cannot carry the largest measured
force (utilisation ``max|F|/(mu*Fz)`` above :data:`MAX_UTILIZATION`) or that ran
outside ``(0, MU_MAX]`` is not valid. Use
:class:`~tirenet.estimation.RealtimeEstimator` for streaming data: it tests for
nonlinearity and holds its estimate until the data carry information.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares

from tirenet.estimation import _kernels as K
from tirenet.estimation._validate import (FZ_MAX_N, HALF_CONTACT_MAX_M, MU_MAX, STIFFNESS_MAX,
                                          EstimationInputError, check_real)
from tirenet.tire.brush import longitudinal_theoretical_slip

__all__ = ["BrushFit", "fit_brush", "MODES", "MAX_UTILIZATION", "prepare_brush_data"]

MAX_UTILIZATION = 1.1
"""Largest friction utilisation ``max|F|/(mu*Fz)`` a fit may leave and be valid (ours): a
brush tire carries at most ``mu*Fz``; the 10 % margin covers measurement noise and the
Magic Formula's force peak above the brush fit's sliding level (Table 3 data, BENCHMARKS.md)."""

Mode = Literal["fx", "fy", "mz"]
MODES: tuple[str, ...] = ("fx", "fy", "mz")


@dataclass(frozen=True)
class BrushFit:
    """Result of :func:`fit_brush`.

    Attributes
    ----------
    mode : str
        ``"fx"``, ``"fy"`` or ``"mz"``.
    mu : float
        Estimated friction coefficient [-].
    stiffness : float
        Estimated slip stiffness: ``Cx`` [N] for ``fx``, ``Cy`` [N/rad] otherwise.
    mu_std, stiffness_std : float
        One-sigma uncertainties from the Jacobian at the solution (the sandwich
        covariance of :func:`covariance_std`, in log space mapped by the delta
        method; ``inf`` where the problem is singular).
    converged : bool
        The solver reported convergence (MINPACK ``status > 0``).
    rmse : float
        Root mean squared (weighted) residual [N or N*m].
    n_points : int
        Number of data points.
    nfev : int
        Model evaluations used.
    message : str
        Solver message.
    identifiable : bool
        The data determine ``mu``: at least three distinct slip values (one residual
        degree of freedom) and a finite ``mu_std``.
    utilization : float
        ``max |F| / (mu*Fz)`` over the data under the fitted ``mu`` (NaN for ``mz``).
    valid : bool
        ``converged and identifiable``, ``mu`` inside ``(0, MU_MAX]`` and physically
        consistent: the utilisation at most :data:`MAX_UTILIZATION` (a brush tire
        cannot carry more than ``mu*Fz``).
    """

    mode: str
    mu: float
    stiffness: float
    mu_std: float
    stiffness_std: float
    converged: bool
    rmse: float
    n_points: int
    nfev: int
    message: str
    identifiable: bool = True
    utilization: float = math.nan
    valid: bool = True


def _as_1d(name: str, value: ArrayLike) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise EstimationInputError(f"{name} must be numbers, got {value!r:.60}") from None
    if arr.ndim != 1:
        raise EstimationInputError(f"{name} must be 1-D (or a scalar), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise EstimationInputError(f"{name} contains {bad} NaN/inf value(s)")
    return arr


def _per_point(name: str, value: ArrayLike, n: int, unit: str, hi: float) -> np.ndarray:
    """A positive scalar or ``n`` positive values (at most ``hi``), as ``n`` values."""
    arr = _as_1d(name, value)
    if arr.size == 1:
        arr = np.full(n, arr[0])
    elif arr.size != n:
        raise EstimationInputError(f"{name} must be a scalar or have {n} values, got {arr.size}")
    if np.any(arr <= 0):
        raise EstimationInputError(f"{name} must be > 0 {unit}; got min {arr.min():g}")
    if np.any(arr > hi):
        raise EstimationInputError(f"{name} must be <= {hi:g} {unit}; got max {arr.max():g}")
    return arr


def prepare_brush_data(
    mode: str, slip: ArrayLike, measured: ArrayLike, fz: ArrayLike, a: ArrayLike | None
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Validate inputs and map them to the kernels' form.

    Returns ``(kind, s, y, fz, a)`` as float arrays of one length ``n``: ``s`` the
    theoretical slip (``lam/(1+lam)`` or ``tan(alpha)``), ``y`` the measurement in
    the model's sign (``-Fy`` for ``fy``).
    """
    if mode not in MODES:
        raise EstimationInputError(f"unknown mode {mode!r}; expected one of {MODES}")
    slip_a = _as_1d("slip", slip)
    y = _as_1d("measured", measured)
    if slip_a.size == 0:
        raise EstimationInputError("no data: slip is empty")
    if y.size != slip_a.size:
        raise EstimationInputError(
            f"slip and measured differ in length ({slip_a.size} vs {y.size})"
        )
    n = slip_a.size
    fz_a = _per_point("fz", fz, n, "N", FZ_MAX_N)
    if mode == "mz":
        if a is None:
            raise EstimationInputError(
                "mode 'mz' needs the half contact length a [m] (e.g. "
                "MagicFormula.contact_half_length or 3 * pneumatic trail at zero slip)"
            )
        a_a = _per_point("a", a, n, "m", HALF_CONTACT_MAX_M)
    else:
        a_a = np.ones(n)
    if mode == "fx":
        s = longitudinal_theoretical_slip(slip_a)
        if np.any(~np.isfinite(s)):
            raise EstimationInputError(
                "fx data contain a locked wheel (slip ratio <= -1): s = -inf")
        return K.KIND_FORCE, s, y, fz_a, a_a
    if np.any(np.abs(slip_a) >= np.pi / 2):
        bad = float(slip_a[np.argmax(np.abs(slip_a))])
        raise EstimationInputError(f"slip angles must lie in (-pi/2, pi/2) rad, got {bad!r}")
    u = np.tan(slip_a)
    if mode == "fy":
        return K.KIND_FORCE, u, -y, fz_a, a_a
    return K.KIND_MOMENT, u, y, fz_a, a_a


def covariance_std(
    j00: float, j01: float, j11: float, b00: float, b01: float, b11: float,
    sse: float, n: int, mu: float, c: float,
) -> tuple[float, float]:
    """One-sigma ``(mu_std, C_std)`` of a (weighted) fit in log space, mapped by the delta method.

    The weights ``w`` of tirenet's fits down-weight the low-slip points; they are not
    inverse noise variances (the noise is the same on every point). The covariance is
    therefore the sandwich ``s^2 A B A`` with ``A = (J^T W J)^-1``, ``B = J^T W^2 J``
    and ``s^2 = sum(y - f)^2 / (n - 2)`` from the unweighted residuals; with ``w = 1`` it
    is the usual ``s^2 (J^T J)^-1``. (The plain weighted formula understates the
    spread for ``(|s|/max|s|)^2`` weights; figure: BENCHMARKS.md, "Design-choice
    measurements (moved from docstrings)".)

    Parameters
    ----------
    j00, j01, j11 : float
        ``J^T W J`` (symmetric 2x2), ``J`` the Jacobian in ``(log mu, log C)``.
    b00, b01, b11 : float
        ``J^T W^2 J``.
    sse : float
        Unweighted residual sum of squares.
    n : int
        Number of points.
    mu, c : float
        The estimates (for the delta method).

    Returns
    -------
    mu_std, c_std : float
        ``inf`` where not identifiable: fewer than one residual degree of freedom
        (``n <= 2``), or a rank-deficient Jacobian (e.g. one slip value repeated). Where the
        stiffness is not identifiable (every
        point in full sliding, ``dF/dC = 0``) the friction still is: its variance
        ``s^2 b00 / j00^2`` is returned and the stiffness std is ``inf``.
    """
    # one implementation: the compiled one the real-time estimator runs (_kernels)
    mu_std, c_std = K.covariance_std(float(j00), float(j01), float(j11), float(b00), float(b01),
                                     float(b11), float(sse), int(n), float(mu), float(c))
    return float(mu_std), float(c_std)


def fit_brush(
    mode: Mode,
    slip: ArrayLike,
    measured: ArrayLike,
    fz: ArrayLike,
    *,
    a: ArrayLike | None = None,
    mu0: float = 0.8,
    c0: float = 110000.0,
    weights: ArrayLike | None = None,
    jac: Literal["analytic", "2-point"] = "analytic",
    max_nfev: int | None = None,
) -> BrushFit:
    """Fit brush friction ``mu`` and slip stiffness to force- or moment-slip data.

    Parameters
    ----------
    mode : {"fx", "fy", "mz"}
        ``fx``: ``slip`` is the slip ratio [-] and ``measured`` Fx [N] (eq. 1);
        ``fy``: ``slip`` is the slip angle [rad], ``measured`` Fy [N] (eq. 2);
        ``mz``: ``slip`` is the slip angle [rad], ``measured`` Mz [N*m] (eq. 3).
    slip, measured : array_like, shape (n,)
        Data points (paper sign convention, see :mod:`tirenet`).
    fz : float or array_like, shape (n,)
        Normal load [N], > 0.
    a : float or array_like, shape (n,), optional
        Half contact length [m]; required for ``mz``.
    mu0, c0 : float
        Start values (the paper's 0.8 and 110000).
    weights : array_like, shape (n,), optional
        Non-negative residual weights (e.g. ``(|s|/max|s|)**2`` to favour the
        bending part of the curve); only their ratios matter (they are divided by
        their maximum).
    jac : {"analytic", "2-point"}
        Analytic Jacobian (default) or scipy finite differences (the benchmark
        baseline).
    max_nfev : int, optional
        Evaluation budget passed to scipy.

    Returns
    -------
    BrushFit

    Raises
    ------
    EstimationInputError
        (a ``ValueError``) Unknown mode, empty or mismatched inputs, NaN/inf,
        non-positive or implausible load / contact length (``FZ_MAX_N``,
        ``HALF_CONTACT_MAX_M``), missing ``a`` for ``mz``, bad weights or start
        values (``mu0`` in ``(0, MU_MAX]``, ``c0`` in ``(0, STIFFNESS_MAX]``).
        Data that do not determine the friction are no error: the result has
        ``mu_std = inf`` and ``valid`` False.
    """
    kind, s, y, fz_a, a_a = prepare_brush_data(mode, slip, measured, fz, a)
    n = s.size
    if n < 2:
        raise EstimationInputError(f"need at least 2 points to fit 2 parameters, got {n}")
    mu0 = check_real("mu0", mu0, lo=0.0, hi=MU_MAX, lo_open=True)
    c0 = check_real("c0", c0, lo=0.0, hi=STIFFNESS_MAX, lo_open=True)
    if weights is None:
        sw = np.ones(n)
    else:
        w = _as_1d("weights", weights)
        if w.size != n:
            raise EstimationInputError(f"weights must have {n} values, got {w.size}")
        if np.any(w < 0) or not np.any(w > 0):
            raise EstimationInputError("weights must be >= 0 and not all zero")
        sw = np.sqrt(w / w.max())  # only the ratios matter; keeps J^T W^2 J finite
    if jac not in ("analytic", "2-point"):
        raise EstimationInputError(f"jac must be 'analytic' or '2-point', got {jac!r}")
    if max_nfev is not None:
        max_nfev = int(check_real("max_nfev", max_nfev, lo=1.0))

    f_buf = np.empty(n)
    j_buf = np.empty((n, 2))

    def residual(p: np.ndarray) -> np.ndarray:
        K.model_and_jacobian(kind, s, fz_a, a_a, p, f_buf, j_buf)
        return sw * (f_buf - y)

    def jacobian(p: np.ndarray) -> np.ndarray:
        K.model_and_jacobian(kind, s, fz_a, a_a, p, f_buf, j_buf)
        return sw[:, None] * j_buf

    p0 = np.array([math.log(mu0), math.log(c0)])
    with np.errstate(over="ignore", invalid="ignore"):
        res = least_squares(
            residual,
            p0,
            jac=jacobian if jac == "analytic" else "2-point",
            method="lm",
            max_nfev=max_nfev,
        )
    p = res.x
    jw = jacobian(p)  # sqrt(w) * J at the solution
    jtj = jw.T @ jw
    b00, b01, b11, sse = K.sandwich_terms(kind, s, y, fz_a, a_a, sw, p)
    mu_std, c_std = covariance_std(
        jtj[0, 0], jtj[0, 1], jtj[1, 1], b00, b01, b11, sse, n, math.exp(p[0]), math.exp(p[1])
    )
    wsum = float(np.sum(sw * sw))
    mu = float(np.exp(p[0]))
    n_distinct = int(np.unique(s[sw > 0]).size)
    identifiable = n_distinct >= 3 and math.isfinite(mu_std)
    converged = bool(res.status > 0)
    util = math.nan
    physical = 0.0 < mu <= MU_MAX
    if kind == K.KIND_FORCE and physical:
        util = float(np.max(np.abs(y) / (mu * fz_a)))
        physical = util <= MAX_UTILIZATION
    return BrushFit(
        mode=mode,
        mu=mu,
        stiffness=float(np.exp(p[1])),
        mu_std=mu_std if identifiable else math.inf,
        stiffness_std=c_std if identifiable else math.inf,
        converged=converged,
        rmse=math.sqrt(2.0 * res.cost / wsum),
        n_points=n,
        nfev=int(res.nfev),
        message=str(res.message),
        identifiable=identifiable,
        utilization=util,
        valid=bool(converged and identifiable and physical),
    )
