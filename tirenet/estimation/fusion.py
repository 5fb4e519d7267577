"""Fusion of the road-surface classifier with the model-based friction estimators.

The paper's integrated scheme (Figs. 10 and 20): the intelligent-tire classifier
knows the surface under free rolling and low slip, the force/moment estimators
know the friction once the tire is pushed; together they give friction
knowledge over the whole range of excitation.

Algorithm (functional core :func:`fusion_step`, stateful wrapper :class:`FrictionFusion`)
--------------------------------------------------------------------------------------
1. **Surface posterior** (a hidden-Markov forward filter over the surface
   classes). Between updates the posterior relaxes toward uniform with the
   switching rate ``switch_rate_hz`` (a surface can change at any time). Each
   classifier output ``p`` is used as a likelihood, flattened by the slip gate
   ``g = exp(-(|slip_ratio|/slip_ratio_gate)^2 - (|slip_angle|/slip_angle_gate)^2)``:
   posterior ∝ prior · p**(g * classifier_trust). At high slip the tread's
   stick-slip vibration spoils the classifier (paper section 7), so ``g -> 0``
   and the classifier is ignored.
2. **Class friction**: the posterior mixture of the class-to-friction map
   (mean and spread per class, from the surface catalogue scaled to the tire,
   see :func:`class_friction_map`) gives ``mu_c`` with variance ``var_c``.
3. **Model-based estimates**: the latest *fresh* value of each force/moment
   estimator (``Estimate.updated``) is kept with its time; its variance grows
   with its age, ``var = max(mu_std, std_floor)^2 + drift_rate * age``, so a
   held value loses weight within about a second and never locks the output
   on a stale surface; an estimate made below the friction peak is widened by
   its model bias, ``bias_per_headroom * (1 - utilization)``, and one from
   barely bending data by ``nonlinearity_scale / (ratio - 1)``, and one that is
   still moving by ``settle_time_s`` times its rate of change. A kept value that disagrees with the classifier by more
   than ``reject_sigma`` combined standard deviations from the class friction
   at a low-slip revolution (gate > 0.5) is dropped (change detection).
4. **Output**: the precision-weighted mean of the class friction and the kept
   estimates, ``mu_hat`` and ``sigma``, and the dominant source (the largest
   weight).

All numbers of this module are tuning choices of ours, documented on
:class:`FusionParams`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy.typing as npt

import numpy as np

from tirenet.estimation._validate import FZ_MAX_N, MU_MAX, EstimationInputError, check_real
from tirenet.tire.surfaces import get_surface

__all__ = [
    "FusionParams",
    "FusionState",
    "FusionOutput",
    "class_friction_map",
    "fusion_init",
    "fusion_step",
    "FrictionFusion",
    "SOURCES",
]

SOURCES = ("prior", "classifier", "fx", "fy", "mz")
"""Names of the sources the output may be dominated by."""


@dataclass(frozen=True)
class FusionParams:
    """Tuning of the fusion (all values are ours; see the module docstring).

    Attributes
    ----------
    switch_rate_hz : float
        Expected surface changes per second (HMM transition rate), 1/s.
    classifier_trust : float
        Exponent on the classifier probabilities (< 1 tempers an over-confident
        classifier whose revolutions are correlated).
    slip_ratio_gate, slip_angle_gate_rad : float
        Slip scales of the classifier gate (3 % slip ratio and 2 deg by default,
        the low-slip range of the classifier benchmark).
    std_floor : float
        Smallest standard deviation granted to a model-based estimate.
    bias_per_headroom : float
        Model error of a brush estimate per unit of utilisation headroom: its
        std is at least ``bias_per_headroom * (1 - utilization)``. Calibrated on
        the Table 3 benchmark (BENCHMARKS.md): the brush fit on Magic Formula
        curves reads 10-30 % low at 60-80 % utilisation and converges near the
        peak, i.e. about 0.5 per unit of headroom. (The utilisation is the
        estimator's own, ``max|F|/(mu_hat*Fz)``: a ``mu_hat`` that is too low
        overstates it, hence also the next term.)
    nonlinearity_scale : float
        A fresh estimate's std is at least ``nonlinearity_scale / (ratio - 1)``
        with ``ratio`` its nonlinearity test statistic (line MSE over fit MSE):
        barely bending data (ratio near the 1.5 threshold) carry little
        information about the peak; strongly bending data (ratio > 5) a lot.
    settle_time_s, rate_smoothing : float
        A fresh estimate's std is at least ``settle_time_s * rate`` with ``rate`` the
        exponentially smoothed (factor ``rate_smoothing`` per update) rate of change of
        that source's fresh values [1/s]: an estimate still converging on a braking
        ramp moves by tens of % per 0.1 s and is not yet trusted.
    drift_rate : float
        Growth of a held estimate's variance per second of age [1/s].
    reject_sigma : float
        Disagreement (in combined sigmas) at which a held estimate is dropped
        once the classifier has changed its mind.
    prior_mu, prior_std : float
        Friction assumed with no information at all.
    change_rel : float
        Surface-change detection on the class friction: a held estimate is dropped at a
        low-slip revolution when the class-mixture friction has moved by more than this
        fraction (``|log(mu_c/mu_c_then)|``) since the estimate was made (default inf:
        off, the fixed-cycle behaviour). A class says which range the friction is in,
        not its value: a move of the class friction says the surface changed, whatever
        the held estimate's distance from it.
    sigma_scale : float
        Factor on the output ``sigma`` (its calibration; default 1).
    rel_std_floor : float
        A fresh model-based estimate's std is at least this fraction of its value
        (default 0): the error of the estimate's inputs (the observers' forces and slips
        on a car that is not the nominal one) that its own fit sigma does not carry.
    """

    switch_rate_hz: float = 0.2
    classifier_trust: float = 0.5
    slip_ratio_gate: float = 0.03
    slip_angle_gate_rad: float = math.radians(2.0)
    std_floor: float = 0.03
    bias_per_headroom: float = 0.5
    nonlinearity_scale: float = 0.05
    settle_time_s: float = 0.2
    rate_smoothing: float = 0.3
    drift_rate: float = 0.09
    reject_sigma: float = 3.0
    prior_mu: float = 0.8
    prior_std: float = 0.4
    change_rel: float = math.inf
    sigma_scale: float = 1.0
    rel_std_floor: float = 0.0

    def __post_init__(self) -> None:
        inf = math.inf
        # (name, low, high, low open): every field finite and in its range
        for name, lo, hi, lo_open in (
            ("switch_rate_hz", 0.0, inf, False), ("classifier_trust", 0.0, inf, False),
            ("slip_ratio_gate", 0.0, inf, True), ("slip_angle_gate_rad", 0.0, math.pi / 2, True),
            ("std_floor", 0.0, inf, True), ("bias_per_headroom", 0.0, inf, False),
            ("nonlinearity_scale", 0.0, inf, False), ("settle_time_s", 0.0, inf, False),
            ("rate_smoothing", 0.0, 1.0, False), ("drift_rate", 0.0, inf, False),
            ("reject_sigma", 0.0, inf, True), ("prior_mu", 0.0, MU_MAX, True),
            ("prior_std", 0.0, inf, True), ("sigma_scale", 0.0, inf, True),
            ("rel_std_floor", 0.0, inf, False),
        ):
            check_real(f"FusionParams.{name}", getattr(self, name), lo=lo, hi=hi, lo_open=lo_open)
        if not (isinstance(self.change_rel, (int, float)) and self.change_rel > 0):
            raise EstimationInputError(f"FusionParams.change_rel must be > 0 (inf: off), got "
                                       f"{self.change_rel!r}")


@dataclass
class FusionState:
    """Mutable state of the fusion (create with :func:`fusion_init`)."""

    classes: tuple[str, ...]
    class_mu: list[float]  # (k,) peak friction per class [-]
    class_var: list[float]  # (k,) its variance
    posterior: list[float]  # (k,) surface probabilities
    t: float = 0.0
    has_classifier: bool = False
    estimates: dict[str, tuple[float, float, float]] = field(default_factory=dict)  # name -> (mu, var, t)
    rates: dict[str, tuple[float, float, float]] = field(default_factory=dict)  # name -> (mu, t, rate EMA)
    anchors: dict[str, float] = field(default_factory=dict)  # name -> class friction when made


@dataclass(frozen=True)
class FusionOutput:
    """Fused friction at one instant.

    Attributes
    ----------
    mu : float
        Fused peak-friction estimate [-].
    sigma : float
        Its standard deviation [-].
    dominant : str
        The source with the largest weight (one of :data:`SOURCES`).
    weights : dict
        Normalised weight of each contributing source.
    surface : str or None
        Most probable surface class (None without classifier data).
    valid : bool
        The output carries information beyond the no-information prior (the classifier
        or a model-based estimate dominates). False means ``mu`` is
        ``FusionParams.prior_mu`` with ``sigma`` near ``prior_std``: nothing excited or
        observed the friction.
    """

    mu: float
    sigma: float
    dominant: str
    weights: dict[str, float]
    surface: str | None
    valid: bool = True


def class_friction_map(
    classes: Sequence[str], *, tire=None, fz_n: float | None = None,
    extra_rel_std: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Peak friction mean and variance of each surface class, from the catalogue.

    Parameters
    ----------
    classes : sequence of str
        Catalogue surface names (the classifier's class list).
    tire : MagicFormula, optional
        If given, the friction is the tire's own: ``mf_mu_scale * mu_x(fz)`` (the
        tire on that surface), and the spread is scaled alike.
    fz_n : float, optional
        Load for ``tire`` [N] (default: its FNOMIN).
    extra_rel_std : float
        Relative spread added (in quadrature) to each class's: what a class does not tell
        about the friction beyond the catalogue's range, e.g. the spread of the car's
        actual tire about the nominal one and of the road about the catalogue value
        (default 0: the catalogue's spread alone) [-].

    Returns
    -------
    mean, var : ndarray, shape (k,)
    """
    try:
        surfaces = [get_surface(c) for c in classes]
    except KeyError as exc:  # an unknown surface name
        raise EstimationInputError(str(exc).strip("'\"")) from None
    if fz_n is not None:
        check_real("fz_n", fz_n, lo=0.0, hi=FZ_MAX_N, lo_open=True, unit="N")
    mean = np.array([s.mu_peak for s in surfaces])
    std = np.array([s.mu_std for s in surfaces])
    if tire is not None:
        mu_tire = float(tire.peak_friction(fz_n or tire.fnomin_n, direction="x"))
        scale = np.array([s.mf_mu_scale for s in surfaces]) * mu_tire / mean
        mean, std = mean * scale, std * scale
    if extra_rel_std:
        check_real("extra_rel_std", extra_rel_std, lo=0.0)
        std = np.hypot(std, extra_rel_std * mean)
    return mean, std**2


def fusion_init(
    classes: Sequence[str], class_mu: npt.ArrayLike | None = None,
    class_var: npt.ArrayLike | None = None,
) -> FusionState:
    """A fresh state (uniform surface posterior, no estimates)."""
    if len(classes) < 1:
        raise EstimationInputError("need at least one surface class")
    if class_mu is None or class_var is None:
        class_mu, class_var = class_friction_map(classes)
    try:
        cm = [float(v) for v in np.asarray(class_mu, dtype=float).ravel()]
        cv = [float(v) for v in np.asarray(class_var, dtype=float).ravel()]
    except (TypeError, ValueError):
        raise EstimationInputError(
            f"class_mu/class_var must be numbers, got {class_mu!r:.60}, {class_var!r:.60}") from None
    k = len(classes)
    if len(cm) != k or len(cv) != k:
        raise EstimationInputError(f"class_mu/class_var must have {k} values (one per class)")
    for i in range(k):
        check_real(f"class_mu[{i}] ({classes[i]})", cm[i], lo=0.0, hi=MU_MAX, lo_open=True)
        check_real(f"class_var[{i}] ({classes[i]})", cv[i], lo=0.0, lo_open=True)
    return FusionState(tuple(classes), cm, cv, [1.0 / k] * k)


def _check_proba(p, k: int) -> list[float]:
    try:
        p = [float(v) for v in p]
    except TypeError:
        raise EstimationInputError("class_proba must be a sequence of probabilities") from None
    if len(p) != k:
        raise EstimationInputError(f"class_proba must have {k} values (one per class), got {len(p)}")
    s = math.fsum(p)
    if not math.isfinite(s) or min(p) < 0.0:
        raise EstimationInputError("class_proba must be finite and >= 0")
    if abs(s - 1.0) > 1e-3:
        raise EstimationInputError(f"class_proba must sum to 1 (got {s:.6f})")
    return p


def fusion_step(
    state: FusionState,
    t: float,
    *,
    class_proba=None,
    slip_ratio: float = 0.0,
    slip_angle: float = 0.0,
    estimates: Mapping[str, Any] | None = None,
    params: FusionParams = FusionParams(),
) -> FusionOutput:
    """Advance the fusion to time ``t`` [s] with whatever is available now.

    Parameters
    ----------
    state : FusionState
        Updated in place.
    t : float
        Time [s], non-decreasing.
    class_proba : array_like, shape (k,), optional
        Classifier probabilities of one revolution (sum to 1).
    slip_ratio, slip_angle : float
        Current slip of the sensed wheel (for the classifier gate) [-], [rad].
    estimates : mapping, optional
        ``{"fx"|"fy"|"mz": estimate}`` where ``estimate`` has ``mu``, ``mu_std``
        and ``updated`` (a :class:`~tirenet.estimation.Estimate`) or is a
        ``(mu, mu_std)`` pair (taken as fresh).

    Returns
    -------
    FusionOutput

    Notes
    -----
    The class count is small (< 10), so the arithmetic is plain Python floats:
    numpy's per-call overhead would dominate (measured; BENCHMARKS.md, "Design-choice
    measurements (moved from docstrings)").
    """
    t = check_real("t", t)
    if t < state.t - 1e-12:
        raise EstimationInputError(f"time must be non-decreasing (got {t} after {state.t})")
    slip_ratio = check_real("slip_ratio", slip_ratio, lo=-1.0)
    slip_angle = check_real("slip_angle", slip_angle, lo=-math.pi / 2, hi=math.pi / 2,
                            lo_open=True, hi_open=True, unit="rad")
    dt = t - state.t
    state.t = t
    k = len(state.classes)
    post = state.posterior
    heard = False
    # 1. HMM prediction: relax toward uniform with the switching rate
    if dt > 0 and k > 1:
        stay = math.exp(-params.switch_rate_hz * dt)
        leak = (1.0 - stay) / k
        post = [stay * q + leak for q in post]
    if class_proba is not None:
        p = _check_proba(class_proba, k)
        # capped at 30 gate widths (exp(-900) = 0): a spinning wheel's huge slip ratio
        # must not overflow the square
        xr = min(abs(slip_ratio) / params.slip_ratio_gate, 30.0)
        xa = min(abs(slip_angle) / params.slip_angle_gate_rad, 30.0)
        g = math.exp(-xr * xr - xa * xa)
        expo = g * params.classifier_trust
        heard = g > 0.5  # a low-slip revolution: the classifier can be believed
        if expo > 1e-6:
            post = [q * max(v, 1e-6) ** expo for q, v in zip(post, p)]
            s = sum(post)
            post = [q / s for q in post]
            state.has_classifier = True
    state.posterior = post
    # 2. class friction (posterior mixture)
    cm, cv = state.class_mu, state.class_var
    mu_c = sum(q * m for q, m in zip(post, cm))
    var_c = sum(q * (v + m * m) for q, m, v in zip(post, cm, cv)) - mu_c * mu_c
    map_k = max(range(k), key=post.__getitem__)
    # 3. model-based estimates: keep fresh values with their time
    if estimates is not None and not isinstance(estimates, Mapping):
        raise EstimationInputError(f"estimates must be a mapping of source name to estimate, "
                                   f"got {type(estimates).__name__} {estimates!r:.40}")
    if estimates:
        for name, e in estimates.items():
            if name not in ("fx", "fy", "mz"):
                raise EstimationInputError(
                    f"unknown estimate source {name!r}; expected fx, fy or mz")
            if hasattr(e, "updated"):  # an Estimate (a NamedTuple, so test this first)
                mu, sd, fresh = float(e.mu), float(e.mu_std), bool(e.updated)
                u = float(getattr(e, "utilization", math.nan))
                if math.isfinite(u):
                    sd = math.hypot(sd, params.bias_per_headroom * max(0.0, 1.0 - u))
                nl = float(getattr(e, "nonlinearity", math.inf))
                if fresh and math.isfinite(nl):
                    sd = math.hypot(sd, params.nonlinearity_scale / max(nl - 1.0, 1e-3))
            else:
                try:
                    mu_e, sd_e = e
                except (TypeError, ValueError):
                    raise EstimationInputError(
                        f"estimates[{name!r}] must be an Estimate or a (mu, mu_std) pair, "
                        f"got {e!r:.60}") from None
                try:
                    mu, sd = float(mu_e), float(sd_e)
                except (TypeError, ValueError):
                    raise EstimationInputError(
                        f"estimates[{name!r}] must hold numbers, got {e!r:.60}") from None
                fresh = True
            if fresh:
                if not (math.isfinite(mu) and 0 < mu <= MU_MAX) or math.isnan(sd) or sd < 0:
                    raise EstimationInputError(
                        f"bad estimate from {name}: mu={mu} (must be in (0, {MU_MAX:g}]), "
                        f"mu_std={sd} (must be >= 0)")
                # a converging estimate moves; one that has settled does not: widen by
                # the smoothed rate of change of the fresh values (times settle_time_s)
                prev = state.rates.get(name)
                if prev is not None and t > prev[1]:
                    rate = abs(mu - prev[0]) / (t - prev[1])
                    r_ema = prev[2] + params.rate_smoothing * (rate - prev[2])
                else:
                    r_ema = 0.0 if prev is None else prev[2]
                state.rates[name] = (mu, t, r_ema)
                sd = math.hypot(sd, params.settle_time_s * r_ema)
                if params.rel_std_floor:
                    sd = max(sd, params.rel_std_floor * mu)
                state.estimates[name] = (mu, max(sd, params.std_floor) ** 2, t)
                state.anchors[name] = mu_c
    # change detection: a low-slip revolution that contradicts a *held* estimate
    # (one not refreshed at this step) drops it
    if heard:
        fresh_now = set(estimates or ())
        for name in list(state.estimates):
            mu, var, t_e = state.estimates[name]
            if name in fresh_now and t_e == t:
                continue
            var_t = var + params.drift_rate * (t - t_e)
            moved = abs(math.log(mu_c / state.anchors.get(name, mu_c))) > params.change_rel
            if moved or abs(mu - mu_c) > params.reject_sigma * math.sqrt(var_t + var_c):
                del state.estimates[name]
    # 4. precision-weighted combination
    if state.has_classifier:
        srcs = {"classifier": (mu_c, max(var_c, 1e-6))}
    else:
        srcs = {"prior": (params.prior_mu, params.prior_std**2)}
    for name, (mu, var, t_e) in state.estimates.items():
        srcs[name] = (mu, var + params.drift_rate * (t - t_e))
    total = 0.0
    acc = 0.0
    weights = {}
    for n, (m, v) in srcs.items():
        w = 1.0 / v
        weights[n] = w
        total += w
        acc += w * m
    for n in weights:
        weights[n] /= total
    dominant = max(weights, key=weights.__getitem__)
    return FusionOutput(
        mu=acc / total,
        sigma=params.sigma_scale * math.sqrt(1.0 / total),
        dominant=dominant,
        weights=weights,
        surface=state.classes[map_k] if state.has_classifier else None,
        valid=dominant != "prior",
    )


class FrictionFusion:
    """Stateful wrapper of :func:`fusion_step`.

    Parameters
    ----------
    classes : sequence of str
        The classifier's classes (catalogue surface names).
    tire : MagicFormula, optional
        Scales the class friction to the tire (see :func:`class_friction_map`).
    params : FusionParams, optional

    Examples
    --------
    >>> fusion = FrictionFusion(["dry_asphalt", "wet_asphalt", "packed_snow"])
    >>> out = fusion.update(0.1, class_proba=[0.9, 0.08, 0.02])
    >>> round(out.mu, 2), out.dominant
    (0.87, 'classifier')
    """

    def __init__(self, classes: Sequence[str], *, tire=None, fz_n: float | None = None,
                 params: FusionParams | None = None) -> None:
        self.params = params or FusionParams()
        mean, var = class_friction_map(classes, tire=tire, fz_n=fz_n)
        self._init = (tuple(classes), mean, var)
        self.reset()

    def reset(self) -> None:
        """Forget everything (uniform posterior, no estimates)."""
        self.state = fusion_init(*self._init)

    def update(self, t: float, **kwargs) -> FusionOutput:
        """See :func:`fusion_step` for the keyword arguments."""
        return fusion_step(self.state, t, params=self.params, **kwargs)
