"""Friction-limited longitudinal point mass with brake build-up (for car-following scenarios).

highway-env moves its vehicles by ``speed += acceleration*dt`` with no tire or
friction model; the collision-mitigation environment uses this model instead:
the commanded deceleration reaches the road after a dead time and a first-order
build-up, and the realised deceleration can never exceed what the surface
allows, ``mu_peak * g`` (an ABS-equipped car braking at the friction limit).

Parameters and sources
----------------------
- ``dead_time_s = 0.1``: brake response (threshold) time of a hydraulic passenger-car
  brake, 0.05-0.2 s in accident-reconstruction practice (Burg & Moser,
  *Handbook of Accident Reconstruction*, 2009; "Ansprechzeit"); ours within it.
- ``build_up_s = 0.15``: time constant of the deceleration build-up ("Schwellzeit"
  0.1-0.3 s, same source; a first-order lag with tau = 0.15 s reaches 86 % in 0.3 s).
- ``g``: :data:`tirenet.vehicle.longitudinal.G_MPS2`.
- ``abs_efficiency = 0.95``: mean deceleration of an ABS stop as a fraction of
  mu_peak*g (ABS cycles around the peak slip; Bosch Automotive Handbook, 9th ed.,
  brake control systems: ABS stopping distances within a few % of the optimum); ours.

Plant options (defaults give the exact model, bit for bit):
``decel_gain`` is the realised brake deceleration per commanded one (a plant whose
brake gain or mass differs from the nominal car's turns the nominal car's pressure for a
command into another deceleration: ``gain_factor / mass_factor``); ``grade_rad`` the road
grade (positive uphill): gravity along the road adds ``g*sin(grade)`` to the deceleration
while the car brakes (unbraked, the driver holds the speed: ours) and the friction limit
is ``eta*mu*g*cos(grade)``.

No gymnasium import (physics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tirenet.tire.tables import braking_curve
from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.errors import InputError

__all__ = ["BrakeResponse", "PointMass", "BrakingSlip"]


@dataclass(frozen=True)
class BrakeResponse:
    """Brake response of :class:`PointMass` (sources in the module docstring).

    Attributes
    ----------
    dead_time_s : float
        Transport delay from command to build-up start [s].
    build_up_s : float
        First-order time constant of the deceleration build-up [s].
    abs_efficiency : float
        Realised fraction of ``mu_peak * g`` at full braking [-].
    max_command_mps2 : float
        Largest deceleration that can be commanded [m/s^2].
    """

    dead_time_s: float = 0.1
    build_up_s: float = 0.15
    abs_efficiency: float = 0.95
    max_command_mps2: float = 12.0

    def __post_init__(self) -> None:
        if self.dead_time_s < 0 or self.build_up_s <= 0:
            raise InputError("dead_time_s must be >= 0 and build_up_s > 0")
        if not 0 < self.abs_efficiency <= 1:
            raise InputError("abs_efficiency must lie in (0, 1]")


class PointMass:
    """One vehicle moving forward on a straight road.

    Parameters
    ----------
    x_m, speed_mps : float
        Initial position [m] and speed [m/s] (>= 0).
    mu_peak : float
        Peak friction of the road [-] (> 0).
    dt_s : float
        Integration step [s].
    brake : BrakeResponse, optional
    decel_gain : float
        Realised brake deceleration per commanded deceleration [-] (1: the nominal car).
    grade_rad : float
        Road grade [rad], positive uphill (0: level).

    Notes
    -----
    State: position ``x_m`` [m], speed ``speed_mps`` [m/s], brake deceleration
    demand ``demand_mps2`` [m/s^2] (after build-up), realised deceleration
    ``decel_mps2`` [m/s^2] (kinematic: ``-dv/dt``; with a grade it includes gravity along
    the road), the tire's braking force per mass ``brake_decel_mps2`` [m/s^2] (what a
    longitudinal accelerometer measures, less its errors). The dead time is a FIFO of
    commands at ``dt_s``.
    The speed never goes below zero (a stopped car stays stopped).
    """

    def __init__(self, x_m: float, speed_mps: float, mu_peak: float, dt_s: float,
                 brake: BrakeResponse | None = None, *, decel_gain: float = 1.0,
                 grade_rad: float = 0.0) -> None:
        if speed_mps < 0 or not math.isfinite(speed_mps):
            raise InputError(f"speed must be finite and >= 0 m/s, got {speed_mps}")
        if not mu_peak > 0:
            raise InputError(f"mu_peak must be > 0, got {mu_peak}")
        if not dt_s > 0:
            raise InputError("dt_s must be > 0")
        if not (math.isfinite(decel_gain) and decel_gain > 0):
            raise InputError(f"decel_gain must be finite and > 0, got {decel_gain}")
        if not (math.isfinite(grade_rad) and abs(grade_rad) < 0.3):
            raise InputError(f"grade_rad must be finite with |grade| < 0.3 rad, got {grade_rad}")
        self.decel_gain = float(decel_gain)
        self.grade_rad = float(grade_rad)
        self._g_along = G_MPS2 * math.sin(self.grade_rad)
        self._cos_grade = math.cos(self.grade_rad)
        self.brake = brake or BrakeResponse()
        self.x_m = float(x_m)
        self.speed_mps = float(speed_mps)
        self.mu_peak = float(mu_peak)
        self.dt_s = float(dt_s)
        self.demand_mps2 = 0.0
        self.decel_mps2 = 0.0
        self.brake_decel_mps2 = 0.0
        n = max(int(round(self.brake.dead_time_s / dt_s)), 0)
        self._queue = [0.0] * n
        self._alpha = 1.0 - math.exp(-dt_s / self.brake.build_up_s)

    @property
    def max_decel_mps2(self) -> float:
        """Deceleration the road allows at full braking [m/s^2]."""
        return self.brake.abs_efficiency * self.mu_peak * G_MPS2 * self._cos_grade

    @property
    def abs_active(self) -> bool:
        """True while the brake demand exceeds what the road gives: the ABS regulates
        the wheel slip at the friction peak. Truth (it is computed from the road's
        friction): a car knows it only through its ABS unit's wheel-speed logic
        (:class:`tirenet.control.cmbs.ABSUnitMonitor`)."""
        return self.speed_mps > 0 and self.demand_mps2 > self.max_decel_mps2

    def step(self, command_mps2: float) -> None:
        """Advance one step with a commanded deceleration [m/s^2].

        Negative commands are 0 and commands above ``max_command_mps2`` (``inf``
        included: full braking) are clipped to it.
        """
        if math.isnan(command_mps2):
            raise InputError("command must not be NaN")
        cmd = min(max(command_mps2, 0.0), self.brake.max_command_mps2)
        if self._queue:
            self._queue.append(cmd)
            cmd = self._queue.pop(0)
        self.demand_mps2 += self._alpha * (cmd * self.decel_gain - self.demand_mps2)
        a_brake = min(self.demand_mps2, self.max_decel_mps2) if self.speed_mps > 0 else 0.0
        # gravity along the road (0.0 on the level: the exact model's arithmetic) acts
        # while the car brakes; unbraked, the driver's throttle holds the speed on the
        # grade (ours); a stopped car stays stopped (its brake holds it)
        a = a_brake + self._g_along if a_brake > 0 else 0.0
        # exact integration within the step, stopping at zero speed
        dt = self.dt_s
        if a > 0 and self.speed_mps - a * dt < 0:
            t_stop = self.speed_mps / a
            self.x_m += 0.5 * self.speed_mps * t_stop
            self.speed_mps = 0.0
        else:
            self.x_m += self.speed_mps * dt - 0.5 * a * dt * dt
            self.speed_mps -= a * dt
        self.decel_mps2 = a
        self.brake_decel_mps2 = a_brake


class BrakingSlip:
    """Truth-side braking slip of a point-mass car's wheels (for its wheel-speed sensors).

    Parameters
    ----------
    slip_grid : array_like, shape (n,)
        Braking slip magnitudes [-] from 0 to the tire's peak slip, increasing.
    mu_grid : array_like, shape (n,)
        Used friction ``|Fx|/Fz`` [-] of the tire at those slips (increasing to the peak).
    abs_cycle_hz : float
        Frequency of the ABS pressure cycles around the peak slip [Hz]: 5 Hz (ours; ABS
        control cycles are 4-10 Hz, Bosch Automotive Handbook, 9th ed., brake control
        systems).
    abs_cycle_mean, abs_cycle_amplitude : float
        Mean and half amplitude of the slip cycles as fractions of the peak slip [-]: 0.8
        and 0.7 (ours: the ABS lets the slip run to 1.5 times the peak and, in its
        pressure-reduction phase, the wheel recovers to near the car's speed, 0.1 times
        the peak; the cycle diagrams of the Bosch Automotive Handbook, 9th ed.).

    Notes
    -----
    Below the limit the wheels run at the slip where the tire gives the used friction
    (the tire's own curve, inverted); while the ABS regulates (the brake demand exceeds
    what the road gives, :attr:`PointMass.abs_active`) the slip cycles around the peak
    slip. The wheel's angular speed is ``v*(1 - slip)/R``.
    """

    def __init__(self, slip_grid, mu_grid, *, abs_cycle_hz: float = 5.0,
                 abs_cycle_mean: float = 0.8, abs_cycle_amplitude: float = 0.7) -> None:
        self._s = np.asarray(slip_grid, float)
        self._mu = np.asarray(mu_grid, float)
        if (self._s.ndim != 1 or self._s.shape != self._mu.shape or self._s.size < 2
                or np.any(np.diff(self._mu) <= 0) or np.any(np.diff(self._s) <= 0)):
            raise InputError("slip_grid and mu_grid must be 1-D, of one length >= 2 and increasing")
        self.peak_slip = float(self._s[-1])
        self.peak_mu = float(self._mu[-1])
        self.cycle_hz = float(abs_cycle_hz)
        self.cycle_mean = float(abs_cycle_mean)
        self.cycle_amp = float(abs_cycle_amplitude)

    @classmethod
    def from_tire(cls, tire, fz_n: float, mu_scale: float, **kwargs) -> "BrakingSlip":
        """The slip curve of a :class:`~tirenet.tire.magic_formula.MagicFormula` at a load [N]
        and friction scale [-] (pure longitudinal slip, up to its peak)."""
        k, mu = braking_curve(tire, fz_n, mu_scale)
        i_pk = int(np.argmax(mu))
        mu_up = np.maximum.accumulate(mu[:i_pk + 1])
        keep = np.concatenate([[True], np.diff(mu_up) > 0])
        return cls(k[:i_pk + 1][keep], mu_up[keep], **kwargs)

    def slip(self, used_fraction: float, regulating: bool, t_s: float) -> float:
        """Braking slip magnitude [-] at a used fraction of the peak friction [-].

        ``regulating``: the ABS cycles the slip around the peak (time ``t_s`` [s] sets
        the phase of the cycle).
        """
        if regulating:
            return self.peak_slip * (self.cycle_mean
                                     + self.cycle_amp * math.sin(2.0 * math.pi * self.cycle_hz * t_s))
        u = min(max(used_fraction, 0.0), 1.0) * self.peak_mu
        return float(np.interp(u, self._mu, self._s))
