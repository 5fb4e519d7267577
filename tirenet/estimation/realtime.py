"""The paper's real-time friction estimation scheme (section 5), fed one point at a time.

At each new (slip, measurement, load) point the estimator

1. appends it to a window of the latest ``window`` points (ring buffer);
2. (paper scheme only) waits until the slip exceeds ``slip_threshold``;
3. fits a straight line (``y = k*s``, through the origin as in the paper, or
   ``y = a + k*s`` with ``line_intercept``, the default) and the brush model by a
   warm-started, bounded Levenberg-Marquardt, both with the residual weights
   ``(|s|/max|s|)**weight_power``;
4. compares the mean squared errors of the two fits over the window: if the
   line's error exceeds the brush fit's by the factor ``nonlinearity_ratio``,
   the window holds at least three distinct slips, the fit is inside its box and
   physically consistent (utilisation ``max|F|/(mu*Fz) <= max_utilization``) and its
   ``mu_std`` is finite, the data carry friction information and ``mu`` is updated;
   otherwise the previous ``mu`` is held.

Everything numeric runs in one compiled call (:func:`._kernels.realtime_step`).

Differences from the paper, each measured in ``tirenet bench table3``
(see BENCHMARKS.md):

- the default has no fixed slip threshold (``slip_threshold=None``): the paper's
  thresholds (0.1 slip ratio, 2 deg, 0.5 deg) suit the paper's tire but start
  after the low-friction force peak of the sample ``.tir`` tires; the
  nonlinearity test alone decides. ``RealtimeEstimator.paper(mode)`` gives the
  paper's settings;
- residuals are weighted towards high slip (``weight_power=2``), where the
  friction information is; ``weight_power=0`` is the paper's unweighted fit;
- ``mu`` and ``C`` are bounded (``mu_bounds``, ``c_bounds``): a warm-started
  unbounded fit diverges on near-linear data;
- the linear reference has an intercept (``line_intercept=True``), so a force
  offset at zero slip is not mistaken for nonlinearity.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tirenet.estimation import _kernels as K
from tirenet.estimation._validate import (HALF_CONTACT_MAX_M, MU_MAX, STIFFNESS_MAX,
                                          EstimationInputError, check_int, check_point,
                                          check_real)
from tirenet.estimation.fit import MAX_UTILIZATION, MODES

__all__ = ["Estimate", "RealtimeEstimator", "PAPER_SLIP_THRESHOLDS"]

PAPER_SLIP_THRESHOLDS = {"fx": 0.1, "fy": math.radians(2.0), "mz": math.radians(0.5)}
"""The paper's start thresholds (section 5): slip ratio 0.1, slip angle 2 deg and 0.5 deg."""
WINDOW_MAX = 1_000_000
"""Largest window accepted [points] (ours: 10 s at 100 kHz)."""
WEIGHT_POWER_MAX = 16.0
"""Largest residual-weight exponent accepted (ours: at 16 the weights of points below
half the window's largest slip are already below 2e-5)."""


class Estimate(NamedTuple):
    """Current output of a :class:`RealtimeEstimator`.

    Attributes
    ----------
    mu : float
        Friction estimate [-] (``mu0`` until the first valid update, then the
        latest accepted value, held while the data are too linear).
    mu_std : float
        One-sigma uncertainty of ``mu`` at its last update (``inf`` before).
    valid : bool
        ``mu`` comes from data that passed the nonlinearity test.
    updated : bool
        ``mu`` was updated at this point (False: held).
    stiffness : float
        Slip stiffness of the last accepted fit [N or N/rad] (``c0`` before).
    nonlinearity : float
        Ratio of the line's to the brush fit's mean squared error on the
        window at this point (1 = perfectly linear data; 0 before any fit).
    n_points : int
        Points in the window.
    utilization : float
        Friction utilisation ``max |F|/(mu*Fz)`` the window reached at the last
        accepted fit (0 before; NaN for ``mz``). The brush fit on real (Magic
        Formula) curves is biased low until the utilisation nears 1 (BENCHMARKS.md,
        Table 3): consumers such as the fusion widen their trust accordingly.
    """

    mu: float
    mu_std: float
    valid: bool
    updated: bool
    stiffness: float
    nonlinearity: float
    n_points: int
    utilization: float = 0.0


class RealtimeEstimator:
    """Streaming brush-model friction estimator (the paper's real-time scheme).

    Parameters
    ----------
    mode : {"fx", "fy", "mz"}
        Which measurement is used (see :func:`~tirenet.estimation.fit_brush`).
    window : int
        Number of latest points kept and fitted (N), >= 5.
    mu0, c0 : float
        Start values of friction [-] and stiffness [N or N/rad].
    a : float, optional
        Half contact length [m] for ``mz`` (may also be passed per update).
    slip_threshold : float, optional
        Do nothing until ``max |slip|`` in the window exceeds this (slip ratio
        or slip angle in rad). None (default): no threshold.
    nonlinearity_ratio : float
        Update ``mu`` only when ``mse_line > nonlinearity_ratio * mse_fit``.
    min_points : int
        Points needed before the first fit.
    weight_power : float
        Residual weights ``(|s|/max|s|)**weight_power``; 0 for unweighted.
    mu_bounds, c_bounds : tuple of float
        Box for the fit (friction [-], stiffness).
    max_iter : int
        LM iterations per update (warm-started).
    max_utilization : float
        A fit is accepted only if the friction it finds carries the largest force in
        the window, ``max |F|/(mu*Fz) <= max_utilization`` (default
        :data:`~tirenet.estimation.fit.MAX_UTILIZATION`): a brush tire cannot carry more
        than ``mu*Fz``, so a fit below the measured forces is the model bent to noise or
        to a force bias (real data: BENCHMARKS.md, "Real-data replay (comma2k19)"). Fits on
        fewer than three distinct slip values are never accepted (not identifiable).
    change_points : int or None
        Change detection (None, default: off, the estimator as before). With ``k`` here,
        a valid estimate (held or just updated) is contradicted when the mean force
        error of the latest ``k`` points under the brush model with its mu and the
        stiffness C of the first valid fit since the last reset or trim (a later fit on a
        window mixing two surfaces bends C) exceeds
        ``change_ratio*mu*Fz`` and 3 noise sigmas of the window over sqrt(k), either
        sign (a friction drop leaves them below a held fit, or above a fit that bent its
        stiffness to a window mixing both surfaces). The window is then trimmed to those
        ``k`` points, the
        estimate is flagged not valid (``mu_std`` inf, ``mu`` held until a new fit passes
        the tests) and the fit restarts from the friction those points use.
        :attr:`n_changes` counts the trims.
    change_ratio : float
        Tolerance of the mean force error, as a fraction of ``mu*Fz``, in (0, 1) (0.15:
        ours, above the brush model's shape error on Magic Formula curves).
    line_intercept : bool
        Compare the brush fit with a straight line *with* an intercept (default)
        rather than the paper's line through the origin: measured forces have an
        offset at zero slip (Magic Formula shifts SHx, SVx; force-estimator bias)
        that a line through the origin misfits, which passes the nonlinearity test
        on linear data and lets the fit bend to the offset at low utilisation.

    Examples
    --------
    >>> est = RealtimeEstimator("fx")
    >>> for lam, f in zip(slip_ratio, fx_measured):      # doctest: +SKIP
    ...     e = est.update(lam, f, fz)
    >>> e.mu, e.mu_std, e.valid                           # doctest: +SKIP
    """

    def __init__(
        self,
        mode: str,
        *,
        window: int = 200,
        mu0: float = 0.8,
        c0: float = 110000.0,
        a: float | None = None,
        slip_threshold: float | None = None,
        nonlinearity_ratio: float = 1.5,
        min_points: int = 10,
        weight_power: float = 2.0,
        mu_bounds: tuple[float, float] = (0.05, 2.5),
        c_bounds: tuple[float, float] = (1.0e3, 1.0e7),
        max_iter: int = 10,
        line_intercept: bool = True,
        max_utilization: float = MAX_UTILIZATION,
        change_points: int | None = None,
        change_ratio: float = 0.15,
    ) -> None:
        if mode not in MODES:
            raise EstimationInputError(f"unknown mode {mode!r}; expected one of {MODES}")
        window = check_int("window", window, lo=5, hi=WINDOW_MAX)
        mu0 = check_real("mu0", mu0, lo=0.0, hi=MU_MAX, lo_open=True)
        c0 = check_real("c0", c0, lo=0.0, hi=STIFFNESS_MAX, lo_open=True)
        try:
            mlo, mhi = mu_bounds
            clo, chi = c_bounds
        except (TypeError, ValueError):
            raise EstimationInputError(
                f"mu_bounds and c_bounds must be (low, high) pairs, got {mu_bounds!r}, "
                f"{c_bounds!r}") from None
        mlo = check_real("mu_bounds[0]", mlo, lo=0.0, hi=MU_MAX, lo_open=True)
        mhi = check_real("mu_bounds[1]", mhi, lo=0.0, hi=MU_MAX, lo_open=True)
        clo = check_real("c_bounds[0]", clo, lo=0.0, hi=STIFFNESS_MAX, lo_open=True)
        chi = check_real("c_bounds[1]", chi, lo=0.0, hi=STIFFNESS_MAX, lo_open=True)
        if not (mlo < mhi and clo < chi):
            raise EstimationInputError(
                f"bounds must be 0 < low < high, got mu_bounds={mu_bounds!r}, "
                f"c_bounds={c_bounds!r}")
        mu_bounds, c_bounds = (mlo, mhi), (clo, chi)
        if not (mu_bounds[0] <= mu0 <= mu_bounds[1]):
            raise EstimationInputError(f"mu0={mu0} outside mu_bounds={mu_bounds}")
        nonlinearity_ratio = check_real("nonlinearity_ratio", nonlinearity_ratio, lo=1.0)
        weight_power = check_real("weight_power", weight_power, lo=0.0, hi=WEIGHT_POWER_MAX)
        if a is not None:
            a = check_real("a", a, lo=0.0, hi=HALF_CONTACT_MAX_M, lo_open=True, unit="m")
        min_points = check_int("min_points", min_points, lo=3, hi=WINDOW_MAX)
        max_iter = check_int("max_iter", max_iter, lo=1, hi=10000)
        if slip_threshold is not None:
            slip_threshold = check_real("slip_threshold", slip_threshold, lo=0.0,
                                        hi=1.0 if mode == "fx" else math.pi / 2)
        max_utilization = check_real("max_utilization", max_utilization, lo=1.0, hi=MU_MAX)
        if change_points is not None:
            change_points = check_int("change_points", change_points, lo=3, hi=window)
        change_ratio = check_real("change_ratio", change_ratio, lo=0.0, hi=1.0, lo_open=True,
                                  hi_open=True)
        self.change_points = change_points
        self.change_ratio = float(change_ratio)
        self.max_utilization = float(max_utilization)
        self.mode = mode
        self.window = int(window)
        self.mu0 = float(mu0)
        self.c0 = float(c0)
        self.a = None if a is None else float(a)
        self.slip_threshold = slip_threshold
        self.nonlinearity_ratio = float(nonlinearity_ratio)
        self.min_points = int(min_points)
        self.weight_power = float(weight_power)
        self.max_iter = int(max_iter)
        self.line_intercept = bool(line_intercept)
        self._kind = K.KIND_MOMENT if mode == "mz" else K.KIND_FORCE
        self._sign = -1.0 if mode == "fy" else 1.0
        # rows s, y, fz, a, sw (see _kernels.ROW_*); raw slip kept for the threshold
        self._buf = np.ones((5, self.window))
        self._slip = np.zeros(self.window)
        self._state = np.zeros(K.N_STATE)
        self._state[K.ST_LO0:K.ST_LO1 + 1] = np.log([mu_bounds[0], c_bounds[0]])
        self._state[K.ST_HI0:K.ST_HI1 + 1] = np.log([mu_bounds[1], c_bounds[1]])
        self._lo_mu = float(self._state[K.ST_LO0])
        self._hi_mu = float(self._state[K.ST_HI0])
        # the settings as the compiled update reads them
        cfg = K.RealtimeConfig(
            kind=float(self._kind), sign=float(self._sign), fx=float(mode == "fx"),
            window=float(self.window), min_points=float(self.min_points),
            slip_threshold=math.nan if slip_threshold is None else float(slip_threshold),
            nonlinearity_ratio=float(self.nonlinearity_ratio), weight_power=float(self.weight_power),
            max_iter=float(self.max_iter), line_intercept=float(self.line_intercept),
            max_utilization=float(self.max_utilization),
            change_points=0.0 if change_points is None else float(change_points),
            change_ratio=float(self.change_ratio), log_mu_lo=self._lo_mu, log_mu_hi=self._hi_mu)
        self._cfg = cfg
        self._ef = np.zeros(K.N_EF)
        self.reset()

    @classmethod
    def paper(cls, mode: str, **kwargs) -> "RealtimeEstimator":
        """The paper's settings: fixed slip thresholds, unweighted fit."""
        kwargs.setdefault("slip_threshold", PAPER_SLIP_THRESHOLDS[mode] if mode in MODES else None)
        kwargs.setdefault("weight_power", 0.0)
        kwargs.setdefault("line_intercept", False)
        return cls(mode, **kwargs)

    def reset(self) -> None:
        """Forget all data; back to ``mu0``."""
        self._buf[:] = 1.0
        self._state[K.ST_J00:] = 0.0  # no curvature information left from before
        self._state[K.ST_P0] = math.log(self.mu0)
        self._state[K.ST_P1] = math.log(self.c0)
        ef = self._ef
        ef[:] = 0.0
        ef[K.EF_MU], ef[K.EF_STD], ef[K.EF_C] = self.mu0, math.inf, self.c0
        ef[K.EF_CREF] = math.nan
        self._estimate = Estimate(self.mu0, math.inf, False, False, self.c0, 0.0, 0)

    @property
    def n_changes(self) -> int:
        """Window trims by the change detection since the last :meth:`reset`."""
        return int(self._ef[K.EF_NCHANGES])

    @property
    def estimate(self) -> Estimate:
        """The latest :class:`Estimate`."""
        return self._estimate

    def kernel_arrays(self) -> tuple[K.RealtimeConfig, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(cfg, buf, slip, state, ef)``: what :func:`._kernels.realtime_update` works on
        (settings, a :class:`~._kernels.RealtimeConfig`; the arrays of the window, raw slips, fit
        state, estimate), live: a compiled caller (the ABS
        envs' step) updates this estimator through them, and :meth:`sync` reads the result."""
        return self._cfg, self._buf, self._slip, self._state, self._ef

    def sync(self) -> Estimate:
        """Re-read :attr:`estimate` from the kernel arrays (after a compiled caller's updates)."""
        ef = self._ef
        self._estimate = Estimate(float(ef[K.EF_MU]), float(ef[K.EF_STD]), bool(ef[K.EF_VALID]),
                                  bool(ef[K.EF_UPDATED]), float(ef[K.EF_C]),
                                  float(ef[K.EF_NONLIN]), int(ef[K.EF_NPTS]),
                                  float(ef[K.EF_UTIL]))
        return self._estimate

    def update(self, slip: float, measured: float, fz: float, a: float | None = None) -> Estimate:
        """Add one point and return the current estimate.

        Parameters
        ----------
        slip : float
            Slip ratio [-] (``fx``) or slip angle [rad] (``fy``, ``mz``).
        measured : float
            Fx or Fy [N], or Mz [N*m] (paper sign convention).
        fz : float
            Normal load [N], > 0.
        a : float, optional
            Half contact length [m] (``mz``; default: the constructor's ``a``).

        Notes
        -----
        The arithmetic is one compiled call (:func:`._kernels.realtime_update`), the same
        one the batched ABS env runs for each of its cars.
        """
        slip, measured, fz = check_point(slip, measured, fz, self.mode == "fx")
        av = 1.0
        if self._kind != K.KIND_FORCE:
            a_mz: float | None = self.a if a is None else a
            if a_mz is None:
                raise EstimationInputError("mode 'mz' needs a half contact length a > 0 m")
            av = check_real("a", a_mz, lo=0.0, hi=HALF_CONTACT_MAX_M, lo_open=True, unit="m")
        K.realtime_update(self._cfg, self._buf, self._slip, self._state, self._ef,
                          slip, measured, fz, av)
        return self.sync()

