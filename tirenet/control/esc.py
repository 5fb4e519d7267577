"""Rule-based electronic stability control (ESC): reference model, SMC steering, yaw braking.

After the ESC of Singh & Taheri (2015), section 8 and Table 4
[SinghTaheri2015], using **measurable signals only** (yaw rate, lateral
acceleration, steering-wheel angle, vehicle-speed signal, wheel speeds, brake
pressures) and the friction coefficient the controller is *told*.

Elements
--------
Reference model
    Linear bicycle steady-state yaw rate with understeer gradient [Rajamani2012, ch. 8]::

        r_lin = vx*delta_driver/(L + K*vx^2),  K = m*(lr/C_f - lf/C_r)/L,
        r_ref = clip(r_lin, -0.85*mu*g/vx, +0.85*mu*g/vx)

    and the sideslip bound ``beta_max = atan(0.02*mu*g)`` (the reference-model
    bounds of [Rajamani2012], ch. 8), ``mu`` being the friction the controller is told.
Sideslip estimate
    Kinematic ``dbeta/dt = ay/vx - r`` integrated with a leak (time constant
    ``beta_leak_s``) against drift. *Simplified*: the paper uses an EKF observer on a
    nonlinear vehicle model with friction adaptation.
Active front steering (AFS)
    Sliding mode on the yaw-rate error ``s = r - r_ref`` with a boundary layer::

        delta_c = -(Iz/(lf*C_f)) * (lambda*s + eta*sat(s/phi)),  |delta_c| <= 5 deg

    *Simplified*: the equivalent control uses the nominal linear front cornering
    stiffness, not the tire-force feedback of the paper's 8-DOF model; ``dr_ref/dt``
    is not fed forward.
Direct yaw control (DYC), rule based
    Outside a dead band on ``s`` (or when the sideslip estimate exceeds its bound):
    oversteer (``|r| > |r_ref|``, or ``|beta| > beta_max``) brakes the **outer front**
    wheel, understeer (``|r| < |r_ref|``) the **inner rear** wheel, with the pressure
    that gives the sliding-mode yaw moment ``M = Iz*(lambda*s + eta*sat(s/phi))`` through
    ``Fx = 2*M/track``, capped at the pressure that would lock the wheel at the told
    friction (``1.5*mu*Fz_static*Re/gain``), and released while the wheel's measured slip
    is below ``-slip_release``. One wheel at a time, as in the paper's DYC.

Controllers
-----------
:class:`FrictionAwareESC` uses the friction in the measurements (oracle or estimated)
while it is valid (``ESCMeasurements.mu_valid``; at estimates from ``MU_RAISE_FROM`` up raised by
up to ``MU_SIGMA_K`` of its sigma ``ESCMeasurements.mu_std``, to at most ``FALLBACK_MU``) and
otherwise the last valid one (for ``FRICTION_HOLD_S``) or the fallback ``FALLBACK_MU``, bounded below by the held peak
``|a_y|/g`` (:meth:`RuleBasedESC.friction`);
:class:`FrictionUnawareESC` always assumes ``mu = 0.8``; :class:`NoESC` does nothing.

[Rajamani2012] R. Rajamani, *Vehicle Dynamics and Control*, 2nd ed., Springer 2012.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tirenet.estimation.vehicle_state import (MU_CARRIED_MARGIN_G, MU_CARRIED_SCALE_MARGIN,
                                              MU_CARRIED_TAU_S, MU_EXCITATION_HOLD_S)
from tirenet.tire.tables import load_tire
from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.vehicle.plants import NOMINAL_TIRE
from tirenet.vehicle.two_track import PlanarParams
from tirenet.errors import InputError

__all__ = [
    "ESCMeasurements",
    "ESCGains",
    "ReferenceModel",
    "RuleBasedESC",
    "FrictionAwareESC",
    "FrictionUnawareESC",
    "NoESC",
    "make_controller",
    "nominal_reference",
    "nominal_rolling_radius",
    "CONTROLLERS",
    "FALLBACK_MU",
    "CARRIED_HOLD_S",
    "FRICTION_HOLD_S",
    "MU_SIGMA_K",
    "MU_RAISE_FROM",
    "MU_RAISE_FULL",
]

CONTROLLERS = ("none", "unaware", "aware")

FALLBACK_MU = 1.0
"""Friction the friction-aware ESC assumes while the told friction is not valid [-]: the
catalogue's dry asphalt (:mod:`tirenet.tire.surfaces`, mu_peak 1.0), the nominal high-mu
assumption of an ESC that has not identified the road."""
FRICTION_HOLD_S = 5.0
"""How long the friction-aware ESC keeps the last valid friction once the estimate stops
being valid [s] (ours). Provenance: first added after a report-seed run (packed snow,
the ESC falling back to dry while the estimate was briefly invalid); then swept on tuning
seeds only (seeds 0-19, FMVSS 126 6A, packed snow and dry asphalt, holds 2.5, 5 and 10 s):
5 s is kept as the shortest of the holds that do not add fallback time on snow, short
enough that a car leaving a low-friction patch is back on the high-friction assumption
within seconds. Figures: BENCHMARKS.md, "ESC-v0 with a relative friction validity",
"The hold"."""
MU_SIGMA_K = 1.0
"""How many of its sigmas (``ESCMeasurements.mu_std``) the friction-aware ESC adds to a
valid told friction at or above :data:`MU_RAISE_FULL` (a part of it between
:data:`MU_RAISE_FROM` and :data:`MU_RAISE_FULL`, none below), bounded by the fallback
(:data:`FALLBACK_MU`) and never lowering it [1/1] (ours). The estimator's friction on a
tire that is not its nominal one reads low on dry asphalt (its sigma carries the model
error ``MU_MODEL_REL_STD``), which bounds the yaw reference low and lets the ESC take the
lateral displacement of FMVSS 126 away.

Pitfall: this is the unsafe direction. The ESC believes more grip than estimated, so its
yaw-reference bound is higher and it steps in later; a valid estimate has sigma below
``MU_VALID_REL_STD`` (0.2) of itself, so the raise is at most 1.2 x the estimate. It is
applied only where the estimate is high (dry asphalt), where the tuning seeds show the
under-read; on dry the raised value is still above the plant's true peak on part of the
valid steps (the sections named below). Chosen on tuning seeds (dry and packed snow), with
sideslip as its measured cost: BENCHMARKS.md, "ESC-v0 after the free-rolling
yaw-rate offset (session 9)"; limited by :data:`MU_RAISE_FROM` (BENCHMARKS.md, "The ESC's
friction on packed snow (session 10)"), where before it raised the snow estimate above the
truth on every valid step. On smooth asphalt (not in that study) it often puts the belief above the
truth: a known defect, same section, "Wider check after the audit"."""
MU_RAISE_FROM = 0.7
"""Valid told friction [-] at and below which the friction-aware ESC adds none of its sigma
(:data:`MU_SIGMA_K`); the raise grows linearly to its full value at :data:`MU_RAISE_FULL`
(ours). Chosen on tuning seeds (ESC-v0 FMVSS 126) from the share of valid steps whose
estimate is above the plant's true peak, by the estimate's value: the under-read that the raise
answers was shown only from 0.8 up (dry asphalt); below, a raise believes more grip than an
estimate that is as often above the truth as below. Figures, and the smooth-asphalt case where
the threshold does not hold: BENCHMARKS.md, "The ESC's friction on packed snow (session 10)"."""
MU_RAISE_FULL = 0.8
"""Valid told friction [-] from which the friction-aware ESC adds the whole
:data:`MU_SIGMA_K` of its sigma (see :data:`MU_RAISE_FROM`; ours)."""
CARRIED_HOLD_S = MU_EXCITATION_HOLD_S
"""How long the friction-aware ESC holds the carried acceleration that bounds its fallback
from below [s]: the estimator's excitation hold,
:data:`tirenet.estimation.vehicle_state.MU_EXCITATION_HOLD_S` (imported, not repeated)."""


@dataclass(frozen=True)
class ESCMeasurements:
    """What the ESC unit reads in one control step.

    Attributes
    ----------
    yaw_rate_radps, ay_mps2, steering_wheel_rad, speed_mps : float
        Yaw-rate sensor, lateral accelerometer, steering-wheel angle sensor, vehicle-speed
        signal (left turn positive).
    wheel_speeds_mps : numpy.ndarray, shape (4,)
        ``omega*Re`` of FL, FR, RL, RR [m/s].
    pressures_pa : numpy.ndarray, shape (4,)
        Measured wheel brake pressures [Pa].
    mu : float
        The friction information the car has (assumed, oracle or estimated) [-].
    mu_valid : bool
        Whether ``mu`` may be trusted (default True: an assumed or oracle friction). An
        estimator's validity flag (``StateEstimate.mu_scale_valid``: excited, consistent,
        small sigma, off its bounds); when False the friction-aware ESC uses its fallback
        (:attr:`RuleBasedESC.fallback_mu`, bounded below by what the road has carried).
    carried_g : float
        What the road has carried [g], a lower bound of its friction: the estimator's
        margin-corrected held peak (``StateEstimate.carried_g``). NaN (default): the ESC
        forms it from ``ay_mps2`` with the estimator's low-pass and margins
        (:meth:`RuleBasedESC.friction`).
    mu_std : float
        One-sigma uncertainty of ``mu`` [-] (an estimator's, ``StateEstimate.mu_scale_std``
        on the same scale as ``mu``; its model error included). 0 (default): an assumed
        or oracle friction, taken as it is.
    """

    yaw_rate_radps: float
    ay_mps2: float
    steering_wheel_rad: float
    speed_mps: float
    wheel_speeds_mps: np.ndarray
    pressures_pa: np.ndarray
    mu: float
    mu_valid: bool = True
    carried_g: float = float("nan")
    mu_std: float = 0.0


@dataclass(frozen=True)
class ESCGains:
    """Controller calibration (ours: chosen by hand on the dry sine-with-dwell, not tuned
    per surface).

    Attributes
    ----------
    lam : float
        Sliding-surface convergence rate ``lambda`` [1/s]: 8.
    eta : float
        Switching gain ``eta`` [rad/s^2]: 2.
    phi : float
        Boundary layer width [rad/s]: 0.1.
    afs_max_rad : float
        Steering correction limit [rad]: 5 deg.
    dead_band_radps : float
        DYC dead band on the yaw-rate error [rad/s]: 0.05.
    beta_leak_s : float
        Leak time constant of the sideslip integrator [s]: 3.
    slip_release : float
        Measured slip below which a braked wheel's pressure is released [-]: 0.15.
    lock_factor : float
        Pressure cap factor over the wheel's lock pressure at the told friction: 1.5.
    beta_gain : float
        Yaw moment per sideslip excess, over ``Iz`` [1/s^2]: 40.
    """

    lam: float = 8.0
    eta: float = 2.0
    phi: float = 0.1
    afs_max_rad: float = math.radians(5.0)
    dead_band_radps: float = 0.05
    beta_leak_s: float = 3.0
    slip_release: float = 0.15
    lock_factor: float = 1.5
    beta_gain: float = 40.0


@dataclass(frozen=True)
class ReferenceModel:
    """Linear bicycle yaw-rate reference bounded by friction (see the module docstring).

    Attributes
    ----------
    params : PlanarParams
    c_front_npr, c_rear_npr : float
        Axle cornering stiffnesses [N/rad] (nominal, at static load).
    """

    params: PlanarParams
    c_front_npr: float
    c_rear_npr: float

    @property
    def understeer_gradient(self) -> float:
        """``K = m*(lr/C_f - lf/C_r)/L`` [rad s^2/m] (> 0: understeer)."""
        v = self.params.vehicle
        return v.mass_kg * (v.cg_to_rear_m / self.c_front_npr
                            - v.cg_to_front_m / self.c_rear_npr) / v.wheelbase_m

    def yaw_rate(self, road_wheel_angle_rad: float, vx_mps: float, mu: float) -> float:
        """Bounded reference yaw rate [rad/s]."""
        vx = max(vx_mps, 1.0)
        r_lin = vx * road_wheel_angle_rad / (self.params.vehicle.wheelbase_m
                                             + self.understeer_gradient * vx ** 2)
        bound = 0.85 * mu * G_MPS2 / vx
        return float(min(max(r_lin, -bound), bound))

    @staticmethod
    def sideslip_bound(mu: float) -> float:
        """``atan(0.02*mu*g)`` [rad]."""
        return math.atan(0.02 * mu * G_MPS2)


def nominal_reference(params: PlanarParams | None = None,
                      tir_path: str | None = None) -> ReferenceModel:
    """The reference model a car's ESC is calibrated with: the nominal car and tire.

    Parameters
    ----------
    params : PlanarParams, optional
        The nominal car (default :class:`PlanarParams()`), never a simulated plant's.
    tir_path : str, optional
        The nominal tire (default :data:`~tirenet.vehicle.plants.NOMINAL_TIRE`, the MF
        6.1 sample).

    Returns
    -------
    ReferenceModel
        With the axle cornering stiffnesses [N/rad] of the nominal tire at the nominal
        static axle loads (two tires per axle).
    """
    p = params if params is not None else PlanarParams()
    f, r = p.vehicle.static_axle_loads_n / 2.0
    c = load_tire(tir_path if tir_path is not None else NOMINAL_TIRE).cornering_stiffness(
        np.array([f, r]))
    return ReferenceModel(p, float(2.0 * c[0]), float(2.0 * c[1]))


def nominal_rolling_radius(params: PlanarParams | None = None, tir_path: str | None = None) -> float:
    """The nominal car's rolling radius on its nominal tire [m] (what its ESC scales wheel
    speeds with)."""
    p = params if params is not None else PlanarParams()
    return float(p.vehicle.rolling_radius_m(load_tire(tir_path if tir_path is not None
                                                      else NOMINAL_TIRE)))


class RuleBasedESC:
    """Sliding-mode AFS + rule-based one-wheel DYC (see the module docstring).

    Parameters
    ----------
    reference : ReferenceModel
    gains : ESCGains, optional
    fixed_mu : float or None
        None: use ``ESCMeasurements.mu``; a number: always assume it.
    p_max_pa, rolling_radius_m : float
        Brake system limit and tire rolling radius (for the pressure of a moment).
    use_afs, use_dyc : bool
        Enable the steering / braking parts.
    fallback_mu : float, optional
        The friction assumed while the told friction is not valid
        (``ESCMeasurements.mu_valid`` False; only with ``fixed_mu`` None) and has not been
        valid for :data:`FRICTION_HOLD_S` [-]: the nominal high-friction assumption,
        :data:`FALLBACK_MU`, as a production ESC runs before it has identified the road.
        Within the hold the last valid friction is kept instead; both are bounded below by
        what the road has carried (``ESCMeasurements.carried_g``, or the ESC's own
        margin-corrected held peak of ``|a_y|/g``); :meth:`friction`.
    mu_sigma_k : float
        A valid told friction is raised by this many of its sigmas
        (``ESCMeasurements.mu_std``), to at most ``fallback_mu``, in full from
        :data:`MU_RAISE_FULL` up, by a linearly smaller part down to :data:`MU_RAISE_FROM`,
        not below (default :data:`MU_SIGMA_K`; 0: the told friction as it is).
    """

    def __init__(self, reference: ReferenceModel, *, gains: ESCGains | None = None,
                 fixed_mu: float | None = None, p_max_pa: float = 16.0e6,
                 rolling_radius_m: float = 0.39, use_afs: bool = True,
                 use_dyc: bool = True, fallback_mu: float | None = None,
                 mu_sigma_k: float = MU_SIGMA_K) -> None:
        if not (math.isfinite(mu_sigma_k) and mu_sigma_k >= 0):
            raise InputError(f"mu_sigma_k must be finite and >= 0, got {mu_sigma_k}")
        self.mu_sigma_k = float(mu_sigma_k)
        if fixed_mu is not None and not fixed_mu > 0:
            raise InputError(f"fixed_mu must be > 0 or None, got {fixed_mu}")
        fallback_mu = FALLBACK_MU if fallback_mu is None else float(fallback_mu)
        if not (math.isfinite(fallback_mu) and fallback_mu > 0):
            raise InputError(f"fallback_mu must be finite and > 0, got {fallback_mu}")
        self.fallback_mu = fallback_mu
        self.ref = reference
        self.gains = gains if gains is not None else ESCGains()
        self.fixed_mu = fixed_mu
        self.p_max_pa = float(p_max_pa)
        self.re = float(rolling_radius_m)
        self.use_afs, self.use_dyc = bool(use_afs), bool(use_dyc)
        p = reference.params
        self._gains_w = p.brake_gains_nm_per_pa
        self._fz0 = p.static_wheel_loads_n
        self.reset()

    def reset(self) -> None:
        """Clear the sideslip estimate and the carried-friction memory."""
        self.beta_hat = 0.0
        self.last_r_ref = 0.0
        self.mode = "off"
        self.last_mu = float("nan")
        self.used_fallback = False
        self.used_fallback_mu = False
        self._ay_peak_g = 0.0
        self._ay_lp = 0.0
        self._t_peak = 0.0
        self._mu_valid_last = float("nan")
        self._t_valid = math.inf

    def friction(self, m: ESCMeasurements, dt: float) -> float:
        """The friction this step acts on [-] (fixed, told, or the fallback; see the class).

        A valid told friction is raised by :attr:`mu_sigma_k` of its sigmas, to at most
        :attr:`fallback_mu` (never lowered), in full from :data:`MU_RAISE_FULL` up, by a
        linearly smaller part down to :data:`MU_RAISE_FROM`, not at all below. While the told
        friction is not valid: the last valid one (so raised) for
        :data:`FRICTION_HOLD_S` after it was last valid, then :attr:`fallback_mu`; either
        bounded below by what the road has carried: ``ESCMeasurements.carried_g`` where
        given (the estimator's), else the ESC's own, formed as the estimator forms it
        (``|a_y|`` low-passed over ``MU_CARRIED_TAU_S``, less the accelerometer margins
        ``MU_CARRIED_SCALE_MARGIN`` and ``MU_CARRIED_MARGIN_G``, peak held for
        :data:`CARRIED_HOLD_S`), over g. Updates :attr:`used_fallback` (the told friction
        is not valid) and :attr:`used_fallback_mu` (and the hold has run out: the
        fallback's level, :attr:`fallback_mu`, bounded below by the carried friction).
        """
        self._ay_lp += min(dt / MU_CARRIED_TAU_S, 1.0) * (abs(m.ay_mps2) - self._ay_lp)
        a = max(self._ay_lp * (1.0 - MU_CARRIED_SCALE_MARGIN) / G_MPS2 - MU_CARRIED_MARGIN_G, 0.0)
        self._t_peak += dt
        if a >= self._ay_peak_g or self._t_peak > CARRIED_HOLD_S:
            self._ay_peak_g, self._t_peak = a, 0.0
        carried = m.carried_g if math.isfinite(m.carried_g) else self._ay_peak_g
        self.used_fallback = self.used_fallback_mu = False
        if self.fixed_mu is not None:
            return self.fixed_mu
        self._t_valid += dt
        if m.mu_valid and math.isfinite(m.mu):
            mu = float(m.mu)
            if self.mu_sigma_k > 0.0 and math.isfinite(m.mu_std) and m.mu_std > 0.0:
                w = min(max((mu - MU_RAISE_FROM) / (MU_RAISE_FULL - MU_RAISE_FROM), 0.0), 1.0)
                mu = max(mu, min(mu + w * self.mu_sigma_k * float(m.mu_std), self.fallback_mu))
            self._mu_valid_last, self._t_valid = mu, 0.0
            return mu
        self.used_fallback = True
        self.used_fallback_mu = not self._t_valid <= FRICTION_HOLD_S
        held = self.fallback_mu if self.used_fallback_mu else self._mu_valid_last
        return max(held, carried)

    def __call__(self, m: ESCMeasurements, dt: float) -> tuple[float, np.ndarray]:
        """One control step: ``(steering correction [rad], pressures (4,) [Pa])``."""
        g = self.gains
        p = self.ref.params
        mu = max(self.friction(m, dt), 0.05)
        self.last_mu = mu
        vx = max(m.speed_mps, 1.0)
        r = m.yaw_rate_radps
        delta_drv = m.steering_wheel_rad / p.steering_ratio
        r_ref = self.ref.yaw_rate(delta_drv, vx, mu)
        self.last_r_ref = r_ref
        # kinematic sideslip estimate with a leak
        self.beta_hat += dt * (m.ay_mps2 / vx - r - self.beta_hat / g.beta_leak_s)
        beta_max = self.ref.sideslip_bound(mu)
        s = r - r_ref
        u = g.lam * s + g.eta * max(-1.0, min(1.0, s / g.phi))  # required -dr/dt
        iz = p.yaw_inertia_kgm2
        delta_c = 0.0
        if self.use_afs:
            delta_c = -iz * u / (p.vehicle.cg_to_front_m * self.ref.c_front_npr)
            delta_c = max(-g.afs_max_rad, min(g.afs_max_rad, delta_c))
        pres = np.zeros(4)
        self.mode = "off"
        if self.use_dyc:
            over_beta = abs(self.beta_hat) > beta_max
            if abs(s) > g.dead_band_radps or over_beta:
                moment = -iz * u                                   # desired yaw moment
                if over_beta:
                    # counter the sideslip: a left-turn oversteer has beta < 0 (rear out
                    # to the right) and needs a negative (clockwise) yaw moment
                    moment += g.beta_gain * iz * (self.beta_hat
                                                  - math.copysign(beta_max, self.beta_hat))
                oversteer = over_beta or (abs(r) > abs(r_ref) and r * r_ref >= 0.0) or r * r_ref < 0.0
                # moment < 0 needs braking on the right (y < 0), > 0 on the left
                left = moment > 0.0
                if oversteer:
                    k = 0 if left else 1          # outer front of the turn being corrected
                    self.mode = "oversteer"
                else:
                    k = 2 if left else 3          # inner rear
                    self.mode = "understeer"
                half_track = (p.track_front_m if k < 2 else p.track_rear_m) / 2.0
                fx = abs(moment) / half_track
                pk = fx * self.re / self._gains_w[k]
                p_lock = g.lock_factor * mu * self._fz0[k] * self.re / self._gains_w[k]
                pk = min(pk, p_lock, self.p_max_pa)
                slip = (m.wheel_speeds_mps[k] - vx) / vx
                if slip < -g.slip_release:
                    pk = 0.0
                pres[k] = pk
        return float(delta_c), pres


class FrictionAwareESC(RuleBasedESC):
    """:class:`RuleBasedESC` using the friction it is told (``ESCMeasurements.mu``)."""

    def __init__(self, reference: ReferenceModel, **kwargs: Any) -> None:
        kwargs.pop("fixed_mu", None)
        super().__init__(reference, fixed_mu=None, **kwargs)


class FrictionUnawareESC(RuleBasedESC):
    """:class:`RuleBasedESC` that always assumes ``mu = assumed_mu`` (0.8)."""

    def __init__(self, reference: ReferenceModel, assumed_mu: float = 0.8,
                 **kwargs: Any) -> None:
        kwargs.pop("fixed_mu", None)
        super().__init__(reference, fixed_mu=assumed_mu, **kwargs)


class NoESC:
    """No intervention: zero steering correction, zero brake pressure."""

    mode = "off"
    last_r_ref = 0.0

    def reset(self) -> None:
        """Nothing to reset."""

    def __call__(self, m: ESCMeasurements, dt: float) -> tuple[float, np.ndarray]:
        return 0.0, np.zeros(4)


def make_controller(name: str, reference: ReferenceModel, **kwargs: Any):
    """``"none"`` -> :class:`NoESC`, ``"unaware"`` -> :class:`FrictionUnawareESC`,
    ``"aware"`` -> :class:`FrictionAwareESC`."""
    if name == "none":
        return NoESC()
    if name == "unaware":
        return FrictionUnawareESC(reference, **kwargs)
    if name == "aware":
        return FrictionAwareESC(reference, **kwargs)
    raise InputError(f"unknown ESC controller {name!r}; expected one of {CONTROLLERS}")
