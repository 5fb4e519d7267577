"""Collision-mitigation braking (CMBS) with friction-dependent critical distances.

The paper (section 8) states that the warning and braking critical distances
depend on the decelerations the vehicles can reach, hence on mu, but does not
publish its logic. This is ours, in the spirit of the distance-based
algorithms it cites (Honda CMBS: warning, light braking, strong braking):

- lead deceleration ``a_l``: measured from the radar's range rate (the host
  knows its own deceleration; ``a_l = a_host - d(v_rel)/dt``, low-pass filtered);
- host capability ``a_h = eta * mu * g`` with ``mu`` the friction the system
  believes (assumed constant, the oracle, or an estimate) and ``eta`` a margin;
- braking critical distance: the gap below which the host, braking at ``a_h``
  after the system delay ``tau``, would no longer stop ``d0`` behind a lead that
  keeps braking at ``a_l`` to a stop::

      d_brake = v_h*tau + v_h^2/(2*a_h) - v_l^2/(2*a_l) + d0    (a_l > 0)

  (with ``a_l <= 0`` the lead's stopping distance is unbounded: the closing-speed
  form ``d_brake = v_r*tau + v_r^2/(2*a_h) + d0`` with ``v_r = v_h - v_l`` is used);
- warning distance ``d_warn = d_brake + v_h * t_driver``;
- light braking (``light_fraction`` of ``a_h``) once the gap is below
  ``d_brake + v_h * t_light``, strong braking (the full command) below ``d_brake``.

A system that assumes a higher friction than the road has computes a shorter
``d_brake`` and brakes too late; that is the effect the paper measures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.errors import InputError

__all__ = ["CMBSParams", "CMBSController", "STAGES", "ABSUnitParams", "ABSUnitMonitor"]

STAGES = ("none", "warning", "light", "strong")


@dataclass(frozen=True)
class CMBSParams:
    """Tuning of :class:`CMBSController` (all ours; see the module docstring).

    Attributes
    ----------
    tau_s : float
        System delay assumed in the critical distance (sensing + brake build-up) [s].
    d0_m : float
        Gap to keep at standstill [m].
    eta : float
        Fraction of ``mu*g`` the host counts on [-].
    t_driver_s : float
        Driver reaction time behind the warning distance [s].
    t_light_s : float
        Time headway of the light-braking stage [s].
    light_fraction : float
        Light braking as a fraction of ``a_h`` [-].
    lead_filter_s : float
        Time constant of the lead-deceleration filter [s].
    """

    tau_s: float = 0.3
    d0_m: float = 2.0
    eta: float = 0.9
    t_driver_s: float = 1.0
    t_light_s: float = 0.5
    light_fraction: float = 0.4
    lead_filter_s: float = 0.1


class CMBSController:
    """Stage logic of a friction-aware collision-mitigation brake.

    Parameters
    ----------
    params : CMBSParams, optional

    Notes
    -----
    Call :meth:`act` at a fixed rate with measurable quantities only: the gap
    and range rate from the radar, the host speed and deceleration, and the
    friction the system believes.
    """

    def __init__(self, params: CMBSParams | None = None) -> None:
        self.params = params or CMBSParams()
        self.reset()

    def reset(self) -> None:
        """Forget the lead-deceleration filter."""
        self._prev_vrel: float | None = None
        self._a_lead = 0.0
        self.stage = "none"

    def critical_distances(self, v_host: float, v_lead: float, a_lead: float, mu: float) -> tuple[float, float]:
        """``(d_brake, d_warn)`` [m] for the given speeds [m/s], lead decel [m/s^2] and mu."""
        p = self.params
        a_h = p.eta * mu * G_MPS2
        if a_lead > 0.05:
            d_b = v_host * p.tau_s + v_host**2 / (2 * a_h) - v_lead**2 / (2 * a_lead) + p.d0_m
        else:
            v_r = max(v_host - v_lead, 0.0)
            d_b = v_r * p.tau_s + v_r**2 / (2 * a_h) + p.d0_m
        return d_b, d_b + v_host * p.t_driver_s

    def act(self, gap_m: float, range_rate_mps: float, v_host: float, a_host: float,
            mu: float, dt_s: float) -> float:
        """Deceleration command [m/s^2] for this step (``inf`` = full braking); sets :attr:`stage`.

        Parameters
        ----------
        gap_m : float
            Radar gap to the lead [m].
        range_rate_mps : float
            d(gap)/dt = v_lead - v_host [m/s].
        v_host : float
            Host speed [m/s].
        a_host : float
            Host deceleration (positive when braking) [m/s^2].
        mu : float
            Friction the system believes [-].
        dt_s : float
            Control period [s].
        """
        for name, v in (("gap_m", gap_m), ("range_rate_mps", range_rate_mps), ("v_host", v_host),
                        ("a_host", a_host), ("mu", mu)):
            if not math.isfinite(v):
                raise InputError(f"{name} must be finite, got {v}")
        if not mu > 0:
            raise InputError(f"mu must be > 0, got {mu}")
        p = self.params
        if self._prev_vrel is not None:
            # a_lead = a_host - d(v_rel)/dt  (decelerations positive)
            raw = a_host - (range_rate_mps - self._prev_vrel) / dt_s
            k = 1.0 - math.exp(-dt_s / p.lead_filter_s)
            self._a_lead += k * (raw - self._a_lead)
        self._prev_vrel = range_rate_mps
        v_lead = max(v_host + range_rate_mps, 0.0)
        d_b, d_w = self.critical_distances(v_host, v_lead, self._a_lead, mu)
        a_h = p.eta * mu * G_MPS2
        if gap_m <= d_b:
            self.stage = "strong"
            return math.inf  # full braking: the brake and the road limit it
        if gap_m <= d_b + v_host * p.t_light_s:
            self.stage = "light"
            return p.light_fraction * a_h
        self.stage = "warning" if gap_m <= d_w else "none"
        return 0.0


@dataclass(frozen=True)
class ABSUnitParams:
    """Tuning of :class:`ABSUnitMonitor` (ours; see its notes).

    Attributes
    ----------
    slip_on : float
        Measured braking slip [-] above which the unit's slip control regulates: 0.015
        (ours: below the slip swing of an ABS cycle on a 0.25 road, where the population's
        tires peak at 0.025-0.05 slip, and above the slip noise of a 48-tooth sensor, 0.2 %).
    hold_s : float
        The flag stays set this long after the last exceedance [s]: 0.3 (ours: longer than
        one 5 Hz ABS cycle, so that the flag does not drop while the wheel recovers).
    ref_margin_mps2 : float
        The reference speed falls this much faster than the accelerometer says while the
        car brakes [m/s^2]: 0.5 (ours: covers a 5 % road grade, which the accelerometer
        does not see, and its bias, so that the reference stays below the car's speed).
    min_speed_mps : float
        Below this reference speed the unit reports no slip [m/s]: 2.0.
    """

    slip_on: float = 0.015
    hold_s: float = 0.3
    ref_margin_mps2: float = 0.3
    min_speed_mps: float = 2.0


class ABSUnitMonitor:
    """The host ABS unit's view of its wheels: reference speed, braking slip, regulating flag.

    Parameters
    ----------
    rolling_radius_m : float
        The *nominal* car's rolling radius [m] (the unit's calibration, not the plant's).
    params : ABSUnitParams, optional

    Notes
    -----
    Measurements only: the wheel speed [rad/s] of the wheel-speed sensor, the
    longitudinal accelerometer's specific force ``f_x`` [m/s^2] and whether the brake is
    applied (the controller's own command). The reference speed follows the wheel while
    the brake is released; while it is applied it is the larger of the wheel's speed and
    the previous reference moved by the accelerometer less ``ref_margin_mps2`` (the
    classic ABS reference: the wheels recover towards the car's speed in every ABS cycle).
    The slip is ``1 - v_wheel/v_ref`` and the flag ("ABS regulating", what an ABS unit
    reports on the bus) is set while it exceeds ``slip_on`` (held ``hold_s``).
    """

    def __init__(self, rolling_radius_m: float, params: ABSUnitParams | None = None) -> None:
        if not (math.isfinite(rolling_radius_m) and rolling_radius_m > 0):
            raise InputError(f"rolling_radius_m must be finite and > 0, got {rolling_radius_m}")
        self.re = float(rolling_radius_m)
        self.params = params or ABSUnitParams()
        self.reset(0.0)

    def reset(self, wheel_radps: float) -> None:
        """Start with the wheel turning at ``wheel_radps`` [rad/s] (free rolling)."""
        self.v_ref_mps = max(float(wheel_radps), 0.0) * self.re
        self.slip = 0.0
        self.active = False
        self._since_on = math.inf

    def update(self, wheel_radps: float, accel_x_mps2: float, braking: bool, dt_s: float) -> bool:
        """One sample; returns the regulating flag (also :attr:`active`).

        Parameters
        ----------
        wheel_radps : float
            Measured wheel speed [rad/s].
        accel_x_mps2 : float
            Longitudinal specific force [m/s^2] (negative when braking).
        braking : bool
            The brake is applied.
        dt_s : float
            Time since the previous sample [s].
        """
        p = self.params
        v_w = max(float(wheel_radps), 0.0) * self.re
        if not braking:
            self.v_ref_mps = v_w
        else:
            v_pred = self.v_ref_mps + (float(accel_x_mps2) - p.ref_margin_mps2) * dt_s
            self.v_ref_mps = max(v_w, v_pred, 0.0)
        if self.v_ref_mps > p.min_speed_mps:
            self.slip = max(0.0, 1.0 - v_w / self.v_ref_mps)
        else:
            self.slip = 0.0
        self._since_on = 0.0 if self.slip > p.slip_on else self._since_on + dt_s
        self.active = braking and self._since_on <= p.hold_s
        return self.active
