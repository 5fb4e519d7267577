"""Model-based streaming friction estimator on the car's *nominal* Magic Formula tire.

The brush estimators (:class:`~tirenet.estimation.RealtimeEstimator`, the paper's) fit a
two-parameter physical model; this one fits the scale factors of a full Magic Formula
``.tir`` model that the car carries as its nominal description of its tires (the MF 6.1
sample by default, :data:`tirenet.vehicle.plants.NOMINAL_TIRE`): the friction scaling
(``LMUX`` for ``fx``, ``LMUY`` for ``fy``, ``mz`` and ``fy+mz``) is the estimate, the
stiffness and trail scalings (``LKX``, ``LKY``, ``LTR``) are nuisance parameters that
absorb the difference between the nominal tire and the one on the road (size, wear,
pressure, another make). The reported friction is the peak ``|F|/Fz`` of the fitted
curve in the direction of the data at the newest point's load.

Each update (the paper's scheme, section 5, as in ``RealtimeEstimator``):

1. the point enters a window of the latest ``window`` points (ring buffer); the terms of
   the Magic Formula that do not depend on the scalings are computed once for it;
2. a straight line with intercept and the Magic Formula are fitted to the window with the
   residual weights ``(|s|/max|s|)**2`` (the fit: a warm-started, bounded
   Levenberg-Marquardt in the log scale factors; every update iterates over the whole
   window, none is skipped);
3. the friction is updated only if the line's mean squared error on the primary channel
   (Fx, Fy, or Mz for the moment modes) exceeds the fit's by ``nonlinearity_ratio``, the
   window holds more distinct slips than parameters, the friction factor is inside its
   box, the fit can carry the largest measured force (utilisation at most
   ``max_utilization``) and its relative standard deviation is at most
   ``max_rel_std``; otherwise the previous friction is held.

``mu_std`` is the sandwich covariance of the weighted fit (weights that are not inverse
noise variances) with the noise variance of each channel estimated from the unweighted
residuals with ``n - p`` degrees of freedom, mapped to ``mu`` by the delta method; where
the window does not determine the friction scaling (linear data, too few distinct slips)
it is ``inf`` or large and the estimate is not valid.

Functional core :func:`mf_init` / :func:`mf_update` (the state is a plain
:class:`MFState`), thin stateful class :class:`MFEstimator` (filterpy style). All
arithmetic of an update runs in one compiled call (:mod:`._mf_kernels`); the scipy
reference of the same fit is :func:`mf_fit_scipy` (``benchmarks/bench_mf_estimator.py``
times both in one run).

Scope: pure slip at zero camber and the file's inflation pressure (the Table 3 setting);
combined slip and camber are not modelled (their terms are those of the fitted tire at
zero camber and zero other slip).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np

from tirenet.estimation import _mf_kernels as K
from tirenet.estimation._validate import (MU_MAX, EstimationInputError, check_int,
                                          check_point, check_real)
from tirenet.estimation.fit import MAX_UTILIZATION
from tirenet.tire.magic_formula import MagicFormula
from tirenet.tire.tables import load_tire

__all__ = ["MF_MODES", "DEFAULT_NUISANCE", "MFEstimate", "MFParams", "MFState", "MFEstimator",
           "mf_init", "mf_update", "mf_fit_scipy", "pack_coefficients"]

MF_MODES: tuple[str, ...] = ("fx", "fy", "mz", "fy+mz")
"""Modes: which measurement is fitted (``fy+mz``: the lateral force and the aligning moment
together)."""

DEFAULT_NUISANCE: dict[str, tuple[str, ...]] = {
    "fx": ("LKX", "SHIFT"), "fy": ("LKY", "SHIFT"), "mz": ("LKY",), "fy+mz": ("LKY", "LTR"),
}
"""Nuisance parameters fitted beside the friction scaling, per mode: scale-factor
multipliers (``LKX``, ``LKY``, ``LTR``) and ``SHIFT``, an additive slip offset [- or rad]
on top of the nominal tire's horizontal shift (``SHx``/``SHy``, 4.E17/4.E27): the shifts
of one tire (ply-steer, conicity, rolling resistance) do not carry over to another, and
at low friction a shift error of a few thousandths is a tenth of the slip at the peak
(BENCHMARKS.md, "Table 3 under mismatch"). The aligning moment alone cannot separate ``LTR`` from ``LKY``
and ``LMUY`` (``Mz`` keeps its shape when the three scale together), so ``mz`` fits
``LKY`` only."""

_ALLOWED_NUISANCE = {
    "fx": (("LKX", "SHIFT"), ("LKX",)), "fy": (("LKY", "SHIFT"), ("LKY",)),
    "mz": (("LKY",),), "fy+mz": (("LKY", "LTR"), ("LKY",)),
}
SHIFT_BOUND = 0.02
"""Largest slip offset fitted [- or rad] (ours: a 2 % rolling-radius error offsets the slip
ratio by 0.02; 0.02 rad = 1.1 deg covers the ply-steer and conicity shifts of passenger
tires, a few tenths of a degree)."""
_MODE_ID = {"fx": K.MODE_FX, "fy": K.MODE_FY, "mz": K.MODE_MZ, "fy+mz": K.MODE_FYMZ}
_FRICTION = {"fx": "LMUX", "fy": "LMUY", "mz": "LMUY", "fy+mz": "LMUY"}

WINDOW_MAX = 100_000
"""Largest window accepted [points] (ours: 1 s at 100 kHz; an update costs a pass over it)."""
NOISE_FORCE_FRAC = 0.01
"""Default force-channel noise scale as a fraction of the point's load (ours: the Table 3
noise level, 1 % of Fz). Only the ratio of the force and moment scales matters, in
``fy+mz``; the uncertainty is estimated from the residuals."""
NOISE_MZ_NM = 1.0
"""Default moment-channel noise scale [N m] (ours: the Table 3 noise level)."""
MAX_REL_STD = 0.1
"""Largest relative standard deviation ``mu_std/mu`` of an accepted update (ours: the
Table 3 band is +/-10 %; a looser gate accepted fits on barely bending data far from the
truth, tuning seeds: BENCHMARKS.md, "Moved with the citation clean-up")."""
NONLINEARITY_RATIO = 1.2
"""Default of the paper's line-versus-model test (ours; the paper gives no number; 1.5 in
``RealtimeEstimator``): with the relative-spread gate above, 1.2 reaches the band at lower
utilisation at low friction and changes no high-friction cell (Table 3 under mismatch, tuning
seeds: BENCHMARKS.md, "Moved with the citation clean-up (session 10)")."""
MAX_ITER = 1
"""Default LM iterations per update (ours: each is a pass over the window; warm-started,
more iterations gave the same Table 3 cells on the tuning seeds, BENCHMARKS.md, "Table 3 under
mismatch")."""


class MFEstimate(NamedTuple):
    """Output of :class:`MFEstimator` (and :func:`mf_update`).

    Attributes
    ----------
    mu : float
        Friction estimate [-]: the peak ``|F|/Fz`` of the fitted curve in the data's
        direction at the load of the point of the last accepted update (``mu0`` before
        any), held while the data are too linear.
    mu_std : float
        One-sigma uncertainty of ``mu`` [-] at its last update (``inf`` before).
    valid : bool
        ``mu`` comes from an accepted update (see the module docstring).
    updated : bool
        ``mu`` was updated at this point (False: held).
    scale : float
        The fitted friction-scale multiplier of the file's ``LMUX``/``LMUY`` [-] at the
        last accepted update (1 before).
    nuisance : tuple of float
        The fitted nuisance multipliers (``MFEstimator.nuisance`` order) at the last
        accepted update.
    nonlinearity : float
        Ratio of the line's to the fit's mean squared error on the primary channel at this
        point (0 before any fit).
    n_points : int
        Points in the window.
    utilization : float
        ``max |F|/F_peak`` of the force channel under the last accepted fit (NaN for
        ``mz``; 0 before).
    """

    mu: float
    mu_std: float
    valid: bool
    updated: bool
    scale: float
    nuisance: tuple[float, ...]
    nonlinearity: float
    n_points: int
    utilization: float = 0.0


@dataclass(frozen=True)
class MFParams:
    """Settings of the estimator (defaults: ours unless noted; see :class:`MFEstimator`)."""

    mode: str
    nuisance: tuple[str, ...]
    window: int = 200
    min_points: int = 10
    nonlinearity_ratio: float = NONLINEARITY_RATIO
    mu0: float = 0.8
    scale_bounds: tuple[float, float] = (0.05, 3.0)
    nuisance_bounds: tuple[float, float] = (0.05, 5.0)
    max_iter: int = MAX_ITER
    xtol: float = 1e-5
    sigma_force: float | None = None
    sigma_mz: float = NOISE_MZ_NM
    max_utilization: float = MAX_UTILIZATION
    max_rel_std: float = MAX_REL_STD


class MFKernelConfig(NamedTuple):
    """The compiled step's settings (:func:`mf_init` builds them by keyword): the kernel
    mode (``_mf_kernels.MODE_*``), the number of fitted parameters ``n_params`` (friction
    plus nuisances), the third parameter's kind ``p3`` (``_mf_kernels.P3_*``), the nominal
    file's friction scale coefficient ``friction_scale0`` (``LMUX`` or ``LMUY``), its
    friction-decay ``a_mu`` (4.E8), the LM iterations per update ``max_iter`` and the step
    tolerance ``xtol``."""

    mode: int
    n_params: int
    p3: int
    friction_scale0: float
    a_mu: float
    max_iter: int
    xtol: float


@dataclass
class MFState:
    """Mutable state of the estimator (create with :func:`mf_init`).

    ``buf`` (``_mf_kernels.N_ROWS``, window) holds the window points and their model
    terms; ``kstate`` the log factors, their box and the last covariance; ``cf`` the
    packed coefficients of the nominal tire.
    """

    params: MFParams
    tire: MagicFormula
    cf: np.ndarray
    cfg: MFKernelConfig
    buf: np.ndarray
    kstate: np.ndarray
    res: np.ndarray = field(default_factory=lambda: np.zeros(K.N_STEP))
    count: int = 0
    head: int = 0
    estimate: MFEstimate | None = None


def pack_coefficients(tire: MagicFormula) -> np.ndarray:
    """The tire's coefficients in the order of :data:`._mf_kernels.CF_NAMES`.

    ``DPI`` is the relative inflation pressure of 4.E2b at the file's ``INFLPRES`` (else
    ``NOMPRES``; 0 for MF 5.x, which have no pressure terms) and ``A_MU`` the model's
    friction-decay constant (4.E8).
    """
    c = tire.coefficients
    vals = []
    for name in K.CF_NAMES:
        if name == "DPI":
            if tire.has_pressure_terms:
                p0 = c["NOMPRES"]
                vals.append((c.get("INFLPRES", p0) - p0) / p0)
            else:
                vals.append(0.0)
        elif name == "A_MU":
            vals.append(tire.a_mu)
        else:
            vals.append(float(c[name]))
    return np.asarray(vals, dtype=float)


def _check_pair(name: str, value, lo: float, hi: float) -> tuple[float, float]:
    try:
        a, b = value
    except (TypeError, ValueError):
        raise EstimationInputError(f"{name} must be a (low, high) pair, got {value!r}") from None
    a = check_real(f"{name}[0]", a, lo=lo, hi=hi, lo_open=True)
    b = check_real(f"{name}[1]", b, lo=lo, hi=hi, lo_open=True)
    if not a < b:
        raise EstimationInputError(f"{name} must be 0 < low < high, got {value!r}")
    return a, b


def mf_init(tire: MagicFormula | str | Path | None = None, mode: str = "fy", *,
            nuisance: tuple[str, ...] | None = None, window: int = 200, min_points: int = 10,
            nonlinearity_ratio: float = NONLINEARITY_RATIO, mu0: float = 0.8,
            scale_bounds: tuple[float, float] = (0.05, 3.0),
            nuisance_bounds: tuple[float, float] = (0.05, 5.0), max_iter: int = MAX_ITER,
            xtol: float = 1e-5, sigma_force: float | None = None,
            sigma_mz: float = NOISE_MZ_NM, max_utilization: float = MAX_UTILIZATION,
            max_rel_std: float = MAX_REL_STD) -> MFState:
    """A fresh estimator state (see :class:`MFEstimator` for the parameters)."""
    if mode not in MF_MODES:
        raise EstimationInputError(f"unknown mode {mode!r}; expected one of {MF_MODES}")
    nuis = DEFAULT_NUISANCE[mode] if nuisance is None else tuple(nuisance)
    if nuis not in _ALLOWED_NUISANCE[mode]:
        raise EstimationInputError(f"nuisance {nuis!r} not available in mode {mode!r}; "
                                   f"use one of {_ALLOWED_NUISANCE[mode]}")
    try:
        mf = load_tire(tire)
    except (OSError, ValueError) as exc:
        raise EstimationInputError(f"tire {tire!r}: {exc}") from None
    window = check_int("window", window, lo=5, hi=WINDOW_MAX)
    min_points = check_int("min_points", min_points, lo=3, hi=WINDOW_MAX)
    nonlinearity_ratio = check_real("nonlinearity_ratio", nonlinearity_ratio, lo=1.0)
    mu0 = check_real("mu0", mu0, lo=0.0, hi=MU_MAX, lo_open=True)
    sb = _check_pair("scale_bounds", scale_bounds, 0.0, 100.0)
    nb = _check_pair("nuisance_bounds", nuisance_bounds, 0.0, 100.0)
    if not (sb[0] < 1.0 < sb[1] and nb[0] < 1.0 < nb[1]):
        raise EstimationInputError("scale_bounds and nuisance_bounds must contain 1 (the "
                                   "nominal tire), got {sb!r}, {nb!r}")
    max_iter = check_int("max_iter", max_iter, lo=1, hi=1000)
    xtol = check_real("xtol", xtol, lo=0.0, hi=1.0, lo_open=True)
    if sigma_force is not None:
        sigma_force = check_real("sigma_force", sigma_force, lo=0.0, lo_open=True, unit="N")
    sigma_mz = check_real("sigma_mz", sigma_mz, lo=0.0, lo_open=True, unit="N m")
    max_utilization = check_real("max_utilization", max_utilization, lo=1.0, hi=MU_MAX)
    max_rel_std = check_real("max_rel_std", max_rel_std, lo=0.0, lo_open=True)
    params = MFParams(mode, nuis, window, min_points, nonlinearity_ratio, mu0, sb, nb,
                      max_iter, xtol, sigma_force, sigma_mz, max_utilization, max_rel_std)
    cf = pack_coefficients(mf)
    npar = 1 + len(nuis)
    ls0 = float(mf.coefficients[_FRICTION[mode]])
    p3 = (K.P3_SHIFT if "SHIFT" in nuis else K.P3_TRAIL if "LTR" in nuis else K.P3_NONE)
    cfg = MFKernelConfig(mode=_MODE_ID[mode], n_params=npar, p3=p3, friction_scale0=ls0,
                         a_mu=float(mf.a_mu), max_iter=int(max_iter), xtol=float(xtol))
    kstate = np.zeros(K.N_KSTATE)
    kstate[K.K_LO] = math.log(sb[0])
    kstate[K.K_HI] = math.log(sb[1])
    kstate[K.K_LO + 1:K.K_LO + 3] = math.log(nb[0])
    kstate[K.K_HI + 1:K.K_HI + 3] = math.log(nb[1])
    if p3 == K.P3_SHIFT:
        kstate[K.K_LO + 2] = -SHIFT_BOUND
        kstate[K.K_HI + 2] = SHIFT_BOUND
    st = MFState(params, mf, cf, cfg, np.ones((K.N_ROWS, window)), kstate)
    mf_reset(st)
    return st


def mf_reset(state: MFState) -> None:
    """Forget all data (back to the nominal tire and ``mu0``)."""
    state.count = 0
    state.head = 0
    state.buf[:] = 1.0
    state.kstate[K.K_P:K.K_P + 3] = 0.0
    state.kstate[K.K_COV:K.K_COV + 9] = math.nan
    state.kstate[K.K_BASE:K.K_BASE + K.N_SUMS] = 0.0
    state.kstate[K.K_BASE_OK] = 0.0
    state.kstate[K.K_LAM] = 1e-3
    state.estimate = MFEstimate(state.params.mu0, math.inf, False, False, 1.0,
                                tuple(0.0 if v == "SHIFT" else 1.0
                                      for v in state.params.nuisance), 0.0, 0)


@numba.njit(cache=True)
def _insert_and_step(cf, cfg, buf, col, full, step, slip, yf, ym, fz, isf, ism, n, kstate,
                     res):
    """Write the new point into column ``col``; then (``step``) run one estimator step."""
    mode = int(cfg.mode)
    npar = int(cfg.n_params)
    p3 = int(cfg.p3)
    K.insert_point(cf, mode, p3, cfg.friction_scale0, cfg.a_mu, buf, col, full, slip, yf, ym, fz,
                   isf, ism, kstate)
    if step:
        K.estimator_step(buf, n, col, mode, npar, p3, cfg.friction_scale0, cfg.a_mu, kstate,
                         int(cfg.max_iter), cfg.xtol, res)


def mf_update(state: MFState, slip: float, measured: float, fz: float,
              fy: float | None = None) -> MFEstimate:
    """Add one point to the estimator ``state`` and return the current estimate.

    Parameters
    ----------
    state : MFState
        From :func:`mf_init`; updated in place.
    slip : float
        Slip ratio [-] (``fx``, > -1) or slip angle [rad] (others, in (-pi/2, pi/2)).
    measured : float
        Fx [N] (``fx``), Fy [N] (``fy``) or Mz [N m] (``mz``, ``fy+mz``), paper sign
        convention.
    fz : float
        Normal load [N], > 0.
    fy : float, optional
        The lateral force [N] beside the moment (``fy+mz`` only; required there).

    Returns
    -------
    MFEstimate
    """
    p = state.params
    mode = p.mode
    fx_mode = mode == "fx"
    slip, measured, fz = check_point(slip, measured, fz, fx_mode)
    if mode == "fy+mz":
        if fy is None:
            raise EstimationInputError("mode 'fy+mz' fits Fy and Mz together: pass fy")
        fy = check_real("fy", fy, unit="N")
    sigma_f = p.sigma_force if p.sigma_force is not None else NOISE_FORCE_FRAC * fz
    mirror = state.tire.mirrored and not fx_mode
    s_iso = -slip if mirror else slip
    sign = -1.0 if mirror else 1.0
    if mode == "mz":
        yf, ym = 0.0, sign * measured
    elif mode == "fy+mz":
        yf, ym = sign * float(fy), sign * measured  # type: ignore[arg-type]
    else:
        yf, ym = sign * measured, 0.0
    col = state.head
    state.head = (col + 1) % p.window
    full = state.count == p.window
    if not full:
        state.count += 1
    n = state.count
    prev = state.estimate
    assert prev is not None
    ks = state.kstate
    lo0, hi0 = ks[K.K_LO], ks[K.K_HI]
    step = n >= p.min_points
    if step and not (lo0 < ks[0] < hi0):
        # the last fit stuck on a bound (linear data): restart from the held friction
        # factor and the nominal nuisance factors
        ks[0] = math.log(prev.scale) if prev.valid else 0.0
        ks[1:3] = 0.0
        ks[K.K_BASE_OK] = 0.0
    res = state.res
    _insert_and_step(state.cf, state.cfg, state.buf, col, full, step, s_iso, yf, ym, fz,
                     1.0 / sigma_f, 1.0 / p.sigma_mz, n, ks, res)
    if not step:
        state.estimate = prev._replace(updated=False, nonlinearity=0.0, n_points=n)
        return state.estimate
    ratio = float(res[K.S_RATIO])
    if res[K.S_NOINFO]:
        state.estimate = prev._replace(updated=False, nonlinearity=0.0, n_points=n)
        return state.estimate
    p0 = ks[0]
    inside = lo0 + 1e-9 < p0 < hi0 - 1e-9
    var0 = float(res[K.S_VAR0])
    mu = float(res[K.S_MUDIR])
    mu_std = abs(float(res[K.S_DMUDIR])) * math.sqrt(var0) if var0 >= 0.0 else math.inf
    util = float(res[K.S_UTIL])
    physical = mode == "mz" or util <= p.max_utilization
    if (ratio > p.nonlinearity_ratio and inside and res[K.S_DISTINCT] and physical
            and math.isfinite(mu_std) and mu > 0.0 and mu_std <= p.max_rel_std * mu):
        nuis = tuple(float(ks[1 + j]) if name == "SHIFT" else math.exp(float(ks[1 + j]))
                     for j, name in enumerate(p.nuisance))
        state.estimate = MFEstimate(mu, mu_std, True, True, math.exp(p0), nuis, ratio, n,
                                    util)
    else:
        state.estimate = prev._replace(updated=False, nonlinearity=ratio, n_points=n)
    return state.estimate


class MFEstimator:
    """Streaming Magic Formula friction-scale estimator on a nominal tire.

    Parameters
    ----------
    mode : {"fx", "fy", "mz", "fy+mz"}
        Which measurement is fitted; ``fy+mz`` fits the lateral force and the aligning
        moment together (pass ``fy=`` to :meth:`update`).
    tire : MagicFormula or str or Path, optional
        The car's nominal tire (default: the MF 6.1 sample, the project's nominal tire).
    nuisance : tuple of str, optional
        Nuisance scale factors (default :data:`DEFAULT_NUISANCE`): ``("LKX",)`` for
        ``fx``, ``("LKY",)`` for ``fy``, ``("LKY", "LTR")`` or ``("LKY",)`` for the
        moment modes.
    window : int
        Points kept and fitted (N), >= 5.
    min_points : int
        Points needed before the first fit.
    nonlinearity_ratio : float
        Update only when ``mse_line > nonlinearity_ratio * mse_fit`` on the primary
        channel (the paper's test).
    mu0 : float
        Friction reported before the first accepted update [-] (``valid`` False).
    scale_bounds, nuisance_bounds : tuple of float
        Box of the friction and of the nuisance multipliers (must contain 1).
    max_iter : int
        LM iterations per update (each a pass over the window; warm-started).
    xtol : float
        Convergence tolerance on the step in the log factors.
    sigma_force : float, optional
        Noise scale of the force channel [N] (default 1 % of each point's load). Only
        its ratio to ``sigma_mz`` matters (``fy+mz``).
    sigma_mz : float
        Noise scale of the moment channel [N m].
    max_utilization : float
        An update is accepted only if the fitted curve carries the largest measured force
        (``max|F|/F_peak <= max_utilization``; force channels).
    max_rel_std : float
        An update is accepted only if ``mu_std <= max_rel_std * mu``.

    Examples
    --------
    >>> est = MFEstimator("fy")                                   # nominal MF 6.1 tire
    >>> for a, f in zip(slip_angle, fy_measured):                # doctest: +SKIP
    ...     e = est.update(a, f, fz)
    >>> e.mu, e.mu_std, e.valid                                   # doctest: +SKIP
    """

    def __init__(self, mode: str, tire: MagicFormula | str | Path | None = None,
                 **kwargs) -> None:
        self.state = mf_init(tire, mode, **kwargs)

    @property
    def mode(self) -> str:
        return self.state.params.mode

    @property
    def nuisance(self) -> tuple[str, ...]:
        return self.state.params.nuisance

    @property
    def tire(self) -> MagicFormula:
        return self.state.tire

    @property
    def estimate(self) -> MFEstimate:
        """The latest :class:`MFEstimate`."""
        assert self.state.estimate is not None
        return self.state.estimate

    def reset(self) -> None:
        """Forget all data."""
        mf_reset(self.state)

    def update(self, slip: float, measured: float, fz: float,
               fy: float | None = None) -> MFEstimate:
        """Add one point; see :func:`mf_update`."""
        return mf_update(self.state, slip, measured, fz, fy)


# ---------------------------------------------------------------------------------------
# scipy reference of the same fit (tests, benchmark)
# ---------------------------------------------------------------------------------------

def mf_fit_scipy(tire: MagicFormula, mode: str, slip: np.ndarray, measured: np.ndarray,
                 fz: np.ndarray | float, fy: np.ndarray | None = None, *,
                 nuisance: tuple[str, ...] | None = None, p0: np.ndarray | None = None,
                 scale_bounds: tuple[float, float] = (0.05, 3.0),
                 nuisance_bounds: tuple[float, float] = (0.05, 5.0),
                 sigma_force: float | None = None, sigma_mz: float = NOISE_MZ_NM,
                 max_nfev: int | None = None, tight: bool = True) -> tuple[np.ndarray, float]:
    """The estimator's weighted fit on one window with scipy's ``least_squares`` (trf).

    The model is evaluated with :class:`MagicFormula` itself (``with_scaling``), not with
    the kernels: an independent reference for the kernels' values, Jacobian and solver.
    ``tight`` (default) converges to 1e-12 (tests); False uses scipy's default
    tolerances (the speed baseline). The Jacobian is scipy's finite difference.

    Returns
    -------
    p : ndarray
        The parameters: log friction and stiffness multipliers, then the log trail
        multiplier or the slip offset (as the kernels' ``p``).
    cost : float
        ``0.5 * sum(r^2)`` at ``p`` (the kernels' cost).
    """
    from scipy.optimize import least_squares

    nuis = DEFAULT_NUISANCE[mode] if nuisance is None else tuple(nuisance)
    slip = np.asarray(slip, dtype=float)
    y = np.asarray(measured, dtype=float)
    fzv = np.broadcast_to(np.asarray(fz, dtype=float), slip.shape)
    sw = np.abs(slip) / np.max(np.abs(slip))
    sf = (NOISE_FORCE_FRAC * fzv) if sigma_force is None else np.full(slip.shape, sigma_force)
    fric = _FRICTION[mode]

    names = [fric, *nuis]

    def resid(p: np.ndarray) -> np.ndarray:
        factors = {n: math.exp(v) for n, v in zip(names, p) if n != "SHIFT"}
        shift = sum(float(v) for n, v in zip(names, p) if n == "SHIFT")
        t = tire.with_scaling(**factors)
        x = slip + shift
        if mode == "fx":
            return sw * (y - t.pure_fx(x, fzv)) / sf
        if mode == "fy":
            return sw * (y - t.pure_fy(x, fzv)) / sf
        rm = sw * (y - t.pure_mz(slip, fzv)) / sigma_mz
        if mode == "mz":
            return rm
        assert fy is not None
        return np.concatenate([sw * (np.asarray(fy) - t.pure_fy(slip, fzv)) / sf, rm])

    npar = len(names)
    lo = np.array([math.log(scale_bounds[0])] + [
        -SHIFT_BOUND if n == "SHIFT" else math.log(nuisance_bounds[0]) for n in nuis])
    hi = np.array([math.log(scale_bounds[1])] + [
        SHIFT_BOUND if n == "SHIFT" else math.log(nuisance_bounds[1]) for n in nuis])
    start = np.zeros(npar) if p0 is None else np.clip(np.asarray(p0, float)[:npar],
                                                      lo + 1e-9, hi - 1e-9)
    tol = 1e-12 if tight else 1e-8
    r = least_squares(resid, start, method="trf", bounds=(lo, hi), x_scale="jac",
                      xtol=tol, ftol=tol, gtol=tol, max_nfev=max_nfev)
    return r.x, float(r.cost)
