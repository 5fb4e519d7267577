"""Rule-based ABS controllers working from measurable signals only.

Both controllers take a :class:`Measurements` per control step and return the brake
pressure command per axle [Pa], shape (2,) (front, rear). They never see the true slip,
forces or friction: slip is computed from the wheel speeds and the vehicle-speed
signal, wheel accelerations from successive wheel-speed samples.

- :class:`BoschABS`: the wheel-deceleration / slip-threshold cycle of the Bosch
  Automotive Handbook [BoschHandbook]: hold when the wheel
  deceleration passes ``-a``; reduce while the slip exceeds ``lambda1``; hold; hold while
  the wheel acceleration exceeds ``+A``; stepwise re-apply (much slower than the first
  rise) until ``-a`` is passed again, then reduce. The thresholds are OEM calibrations;
  the values here are **our own calibration** (see :class:`BoschParams`).
- :class:`FrictionAwareABS`: the friction-aware scheme of the paper (section 8
  [SinghTaheri2015]): the slip target is the slip of the Magic Formula force peak of the tire scaled to
  the estimated friction (a lookup, :class:`PeakMap`), tracked by a PI controller on the
  brake pressure, with feed-forward of the pressure that holds the peak force
  (brake pre-conditioning: the first command is already the pressure of the estimated
  optimal deceleration). Options (used by the ABS bench): peak seeking on the
  measured force-slip points (the slip target adapts to the tire driven) and a fallback
  for an estimate that is not valid or too uncertain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from tirenet.tire.magic_formula import MagicFormula
from tirenet.tire.tables import PeakMap, load_tire
from tirenet.vehicle.longitudinal import G_MPS2, VehicleParams
from tirenet.errors import InputError

__all__ = ["Measurements", "BoschParams", "BoschABS", "PeakMap", "FrictionAwareABS", "Phase"]


@dataclass(frozen=True)
class Measurements:
    """What the car's sensors give a controller at one control step.

    Attributes
    ----------
    time_s : float
        Time [s].
    wheel_speed_radps : numpy.ndarray
        Wheel spin (front, rear) [rad/s], shape (2,).
    speed_mps : float
        Vehicle-speed signal [m/s] (in the ABS env: a stand-in for a state observer).
    accel_mps2 : float
        Longitudinal accelerometer [m/s^2], negative when braking.
    pressure_pa : numpy.ndarray
        Measured brake pressure (front, rear) [Pa], shape (2,).
    mu : float
        Friction information available to the car [-] (assumed, known or estimated).
    wheel_speed_time_s : float or None
        Time [s] of the wheel-speed sample (a CAN frame, ABS-v0 ``sensors="car"``); None:
        sampled at ``time_s``. Differentiators use it (a repeated frame is no new sample).
    mu_valid : bool or None
        Whether an estimated ``mu`` comes from a fit that passed the estimator's tests
        (:class:`~tirenet.estimation.Estimate` ``valid``); None when ``mu`` is no estimate.
    mu_std : float or None
        One-sigma uncertainty of an estimated ``mu`` [-] (``inf`` before a valid fit);
        None when ``mu`` is no estimate.
    mu_used : float or None
        Friction the tires use now, ``|Fx|/Fz`` from the wheels' moment balance
        (smoothed; ABS-v0 estimated mode) [-]; None when not given.
    """

    time_s: float
    wheel_speed_radps: np.ndarray
    speed_mps: float
    accel_mps2: float
    pressure_pa: np.ndarray
    mu: float
    wheel_speed_time_s: float | None = None
    mu_valid: bool | None = None
    mu_std: float | None = None
    mu_used: float | None = None


class _Differentiator:
    """Wheel circumferential acceleration from successive samples [m/s^2]."""

    def __init__(self, re_m: float) -> None:
        self.re_m = re_m
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self._w = np.zeros(2)
        self._acc: np.ndarray | None = None

    def __call__(self, m: Measurements) -> np.ndarray:
        w = np.asarray(m.wheel_speed_radps, dtype=float)
        t = m.time_s if m.wheel_speed_time_s is None else m.wheel_speed_time_s
        if m.wheel_speed_time_s is not None and self._t is not None and t <= self._t \
                and self._acc is not None:
            return self._acc.copy()                 # the same frame again: no new sample
        if self._t is None or t <= self._t:
            acc = np.full(2, float(m.accel_mps2))   # first sample: assume the body's
        else:
            acc = self.re_m * (w - self._w) / (t - self._t)
        self._t, self._w, self._acc = float(t), w.copy(), acc
        return acc


def _slip(m: Measurements, re_m: float, v_min: float = 1.0) -> np.ndarray:
    v = max(float(m.speed_mps), v_min)
    return (np.asarray(m.wheel_speed_radps) * re_m - v) / v


# ---------------------------------------------------------------------------------------
# Bosch cycle
# ---------------------------------------------------------------------------------------

class Phase(IntEnum):
    """Phases of the Bosch cycle (per axle)."""

    RISE = 1        # first pressure rise at full rate
    HOLD = 2        # -a passed: hold, watch the slip
    REDUCE = 3      # slip beyond lambda1 (or -a in re-apply): dump pressure
    HOLD_LOW = 4    # wheel no longer decelerating: hold, wait for +A
    HOLD_HIGH = 5   # wheel acceleration above +A: keep holding
    REAPPLY = 6     # stepwise re-apply until -a is passed again


@dataclass(frozen=True)
class BoschParams:
    """Thresholds of :class:`BoschABS` (our own calibration, not an OEM's).

    Attributes
    ----------
    decel_threshold_mps2 : float
        ``a``: wheel circumferential deceleration that starts a hold [m/s^2] (20, ~2 g:
        above any vehicle deceleration, so only a wheel running into lock passes it;
        a lower value holds the first rise far below the pressure the peak needs on dry
        asphalt, and the slow re-apply then loses time; figures: BENCHMARKS.md,
        "Design-choice measurements (moved from docstrings)").
    accel_threshold_mps2 : float
        ``A``: wheel acceleration that marks a strongly recovering wheel [m/s^2] (10).
    slip_threshold : float
        ``lambda1``: slip magnitude that starts a reduction [-] (0.10, near the force
        peak of the sample tire on dry asphalt).
    lock_slip : float
        Slip magnitude that always starts a reduction [-] (0.30).
    hold_timeout_s : float
        Hold without +A before the pressure is reduced again if the slip is still
        beyond ``lambda1`` [s] (0.03).
    reapply_step_pa, reapply_period_s : float
        Stepwise re-apply: ``step`` [Pa] every ``period`` [s]; 0.3 MPa / 20 ms =
        15 MPa/s, ~7x slower than the first rise of the default hydraulics (the handbook:
        5-10x slower on high friction).
    high_increase_pa : float
        Pressure step [Pa] per ``reapply_period_s`` while the wheel acceleration stays
        above ``+A`` (the handbook's "increase above +A"); 0 (default) holds instead: on
        the catalogue surfaces an increase there made the stops no shorter (ours, ABS
        bench; figures in BENCHMARKS.md, "Design-choice measurements (moved from
        docstrings)").

    Calibration (ours, on the ABS bench ``tirenet.bench.abs_eval``; results in
    BENCHMARKS.md, "ABS", and the calibration figures in "Design-choice measurements
    (moved from docstrings)"): a premature hold during the first rise (``-a`` passed,
    slip still inside ``lambda1``) resumes the full-rate rise (only after the first
    reduction is re-apply stepwise); a larger ``-a`` is shorter on dry asphalt but locks
    the wheels at a dry -> snow jump.
    """

    decel_threshold_mps2: float = 20.0
    accel_threshold_mps2: float = 10.0
    slip_threshold: float = 0.10
    lock_slip: float = 0.30
    hold_timeout_s: float = 0.03
    reapply_step_pa: float = 0.3e6
    reapply_period_s: float = 0.02
    high_increase_pa: float = 0.0


class BoschABS:
    """Bosch-style ABS cycle per axle (see the module docstring).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Design data of the car (brake limits); default :class:`VehicleParams`.
    re_m : float
        Rolling radius of the wheels [m] (a known design value).
    params : BoschParams, optional
    """

    def __init__(self, vehicle: VehicleParams | None = None, *, re_m: float,
                 params: BoschParams | None = None) -> None:
        self.vehicle = vehicle or VehicleParams()
        self.params = params or BoschParams()
        self.re_m = float(re_m)
        self._diff = _Differentiator(self.re_m)
        self.reset()

    def reset(self) -> None:
        """Forget the cycle state (call at the start of each stop)."""
        self.phase = [Phase.RISE, Phase.RISE]
        self._cycled = [False, False]   # a reduction has happened (first cycle over)
        self._p_hold = np.zeros(2)
        self._t_phase = np.zeros(2)
        self._t_step = np.zeros(2)
        self._diff.reset()

    def _enter(self, a: int, phase: Phase, m: Measurements) -> None:
        self.phase[a] = phase
        self._t_phase[a] = m.time_s
        self._t_step[a] = m.time_s
        self._p_hold[a] = float(m.pressure_pa[a])

    def act(self, m: Measurements) -> np.ndarray:
        """Pressure command (front, rear) [Pa], shape (2,)."""
        q = self.params
        p_max = self.vehicle.brakes.p_max_pa
        acc = self._diff(m)
        slip = _slip(m, self.re_m)
        out = np.zeros(2)
        for a in range(2):
            ph = self.phase[a]
            locking = slip[a] < -q.lock_slip
            if ph is Phase.RISE:
                if acc[a] < -q.decel_threshold_mps2:
                    self._enter(a, Phase.HOLD, m)
            elif ph is Phase.HOLD:
                if slip[a] < -q.slip_threshold or locking:
                    self._enter(a, Phase.REDUCE, m)
                elif acc[a] > -q.decel_threshold_mps2:
                    # -a passed while the pressure was still building (the wheel's own
                    # spin-down), not an instability: the first rise goes on at full rate
                    # before the first reduction, stepwise re-apply after it
                    self._enter(a, Phase.RISE if not self._cycled[a] else Phase.REAPPLY, m)
            elif ph is Phase.REDUCE:
                self._cycled[a] = True
                if acc[a] > -q.decel_threshold_mps2 and not locking:
                    self._enter(a, Phase.HOLD_LOW, m)
            elif ph is Phase.HOLD_LOW:
                if acc[a] > q.accel_threshold_mps2:
                    self._enter(a, Phase.HOLD_HIGH, m)
                elif locking or (slip[a] < -q.slip_threshold
                                 and m.time_s - self._t_phase[a] >= q.hold_timeout_s):
                    self._enter(a, Phase.REDUCE, m)
                elif slip[a] > -q.slip_threshold and acc[a] > -q.decel_threshold_mps2 \
                        and m.time_s - self._t_phase[a] >= q.hold_timeout_s:
                    # recovered without reaching +A: the wheel is stable again (it may
                    # decelerate with the car; requiring acc > 0 here left a recovered
                    # wheel at the low hold pressure for the rest of the stop)
                    self._enter(a, Phase.REAPPLY, m)
            elif ph is Phase.HOLD_HIGH:
                if acc[a] < q.accel_threshold_mps2:
                    self._enter(a, Phase.REAPPLY, m)
                elif q.high_increase_pa > 0 and m.time_s - self._t_step[a] >= q.reapply_period_s - 1e-9:
                    # +A exceeded: the wheel runs up fast (more friction than the pressure
                    # uses), increase the pressure while it lasts
                    self._p_hold[a] = min(self._p_hold[a] + q.high_increase_pa, p_max)
                    self._t_step[a] = m.time_s
            elif ph is Phase.REAPPLY:
                if acc[a] < -q.decel_threshold_mps2 or locking:
                    self._enter(a, Phase.REDUCE, m)
                elif m.time_s - self._t_step[a] >= q.reapply_period_s - 1e-9:
                    self._p_hold[a] = min(self._p_hold[a] + q.reapply_step_pa, p_max)
                    self._t_step[a] = m.time_s
            ph = self.phase[a]
            if ph is Phase.RISE:
                out[a] = p_max
            elif ph is Phase.REDUCE:
                out[a] = 0.0
            else:
                out[a] = self._p_hold[a]
        return out


# ---------------------------------------------------------------------------------------
# Friction-aware
# ---------------------------------------------------------------------------------------

class FrictionAwareABS:
    """Slip control at the estimated friction peak with brake pre-conditioning.

    Per axle::

        lambda* = target_fraction * slip_of_peak(mu, Fz_est)
        p_ff    = (Fpk(mu, Fz_est)*Re + I*|ax|/Re) / gain      (holds the peak force)
        p       = p_ff * (1 + kp*e + ki*integral(e dt)),  e = (lambda_meas - lambda*)/|lambda*|

    ``Fz_est`` is the static load plus the load transfer at the optimal deceleration
    for ``mu`` (:meth:`optimal_decel`), the deceleration the controller aims at.
    The command is saturated at ``[0, p_max]`` with the integrator frozen there
    (anti-windup).

    Parameters
    ----------
    vehicle : VehicleParams, optional
    re_m : float
        Rolling radius [m].
    tire : MagicFormula, path or None
        The car's tire model (default ``SAMPLE_TIR_61``).
    kp, ki : float
        Proportional [-] and integral [1/s] gains on the normalised slip error (ours:
        0.6/8 gave a 100 ms limit cycle through the lock region with the default
        hydraulics; 0.2/3 does not).
    target_fraction : float
        Fraction of the peak slip used as target (< 1 stays on the stable side).
    probe_interval_s : float or None
        Speed-reference probe (None, default: off, the controller as before). A
        continuous slip controller never releases a wheel, so a speed observer that
        re-anchors only on free-rolling wheels (:class:`~tirenet.estimation.observers.
        SpeedObserver`) integrates an unknown accelerometer offset for the whole stop.
        With a probe, once the probed axle has been braked for ``probe_interval_s``
        without a release (its own command below ``probe_release_pa``; the start of the
        stop counts, so never in the first cycle) and the speed signal is above
        ``probe_min_speed_mps``, its command is 0 for ``probe_duration_s``: the wheel
        spins up to the car's speed and runs free and steady long enough for the
        observer's reference test (pressure below its 0.3 MPa braked threshold, spin
        acceleration within 3 m/s^2 of the car's for 3 samples), then the PI resumes
        from its integrator, which is frozen for that axle during the probe. Production
        ABS do the same when every wheel is in slip control (a brief pressure reduction
        on one wheel, usually a rear one, as a reference-speed test); the sizing here is
        ours, after common practice (no source with figures was found).
    probe_duration_s : float
        Length of the zero command [s] (0.1: with the default hydraulics, 5 ms delay
        and 20 ms lag, a rear pressure of 1-3 MPa (ice, snow) falls below 0.3 MPa in
        30-50 ms, the wheel spins up, then 3 steady 10 ms samples; chosen on ABS-v0,
        figures in BENCHMARKS.md, "Design-choice measurements (moved from docstrings)").
    probe_axle : int
        Axle probed (1: rear, which carries the smaller share of the braking).
    probe_min_speed_mps : float
        No probe below this speed signal [m/s] (3).
    probe_release_pa : float
        A command below it counts as a release of the probed axle [Pa] (0.3 MPa, the
        observer's braked threshold); it restarts the interval.
    probe_offset_mps2, probe_slip_fraction : float
        The probe is also conditional: due only once an accelerometer offset of
        ``probe_offset_mps2`` (0.1 m/s^2) integrated since the last release would make a
        speed error of ``probe_slip_fraction`` (0.5) of the axle's slip target,
        ``offset * t_held >= fraction * |lambda*| * v``. A probe costs braking (BENCHMARKS.md,
        "ABS", "Speed-reference probe"), and the error it removes
        matters only where the target slip is small and the stop long: with the
        defaults the probe never fires on dry or wet asphalt (due after 9-19 s at the
        start of the stop), and on snow and ice it fires more often as the car slows.
        0 makes the probe purely periodic.
    peak_seeking : bool
        Adapt the slip target to the tire actually driven (False, default: the nominal
        tire's peak slip, as before). The target is multiplied by a learned factor
        :attr:`slip_gain` (see :meth:`_seek`): a square dither of +/- ``seek_amplitude``
        (0.1) on the target, half period ``seek_half_period_s`` (0.08 s) times
        ``clip(seek_mu_ref/mu, 1, 4)`` (low friction: longer halves against the same force
        noise), the measured force-slip elasticity between the halves drives
        ``log(slip_gain)`` with ``seek_gain`` [-] towards the elasticity
        ``seek_elasticity`` [-], bounded by ``seek_bounds`` [-]. Ours, chosen on tuning
        seeds 0-7 at 100 km/h (BENCHMARKS.md, "ABS after peak seeking, the untrusted-estimate
        fallback and change detection").
    seek_half_period_s, seek_amplitude, seek_elasticity, seek_gain, seek_bounds, seek_mu_ref
        See ``peak_seeking``.
    untrusted_rel_std : float or None
        Fallback for an estimate that is not valid or has ``mu_std > untrusted_rel_std*mu``
        (None, default: the friction given is always used). Such a value is used only
        until the wheels contradict it (speed signal above ``untrusted_min_speed_mps``
        [m/s], an axle's slip beyond ``untrusted_slip_factor`` times the target of that
        value while the tires use less than 0.7 of it, ``Measurements.mu_used``); from
        then on the friction is ``max(untrusted_floor, untrusted_margin*mu_used)``
        (a ratchet that climbs while the force follows the slip) until a trusted
        estimate arrives.
    untrusted_margin, untrusted_floor, untrusted_slip_factor, untrusted_min_speed_mps
        See ``untrusted_rel_std`` (the bench: 1.5, 0.3, 1.0, 5 m/s).
    """

    def __init__(self, vehicle: VehicleParams | None = None, *, re_m: float,
                 tire: MagicFormula | str | None = None, kp: float = 0.2, ki: float = 3.0,
                 target_fraction: float = 0.9, probe_interval_s: float | None = None,
                 probe_duration_s: float = 0.1, probe_axle: int = 1,
                 probe_min_speed_mps: float = 3.0, probe_release_pa: float = 0.3e6,
                 probe_offset_mps2: float = 0.1, probe_slip_fraction: float = 0.5,
                 peak_seeking: bool = False, seek_half_period_s: float = 0.08,
                 seek_amplitude: float = 0.1, seek_elasticity: float = 0.08,
                 seek_gain: float = 0.6, seek_bounds: tuple[float, float] = (0.6, 3.0),
                 seek_mu_ref: float = 0.0, untrusted_rel_std: float | None = None,
                 untrusted_margin: float = 1.25, untrusted_floor: float = 0.3,
                 untrusted_slip_factor: float = 1.5,
                 untrusted_min_speed_mps: float = 5.0) -> None:
        if probe_interval_s is not None and not (probe_interval_s > 0 and probe_duration_s > 0):
            raise InputError("probe_interval_s and probe_duration_s must be > 0, got "
                             f"{probe_interval_s}, {probe_duration_s}")
        if probe_axle not in (0, 1):
            raise InputError(f"probe_axle must be 0 (front) or 1 (rear), got {probe_axle}")
        self.probe_interval_s = None if probe_interval_s is None else float(probe_interval_s)
        self.probe_duration_s = float(probe_duration_s)
        self.probe_axle = int(probe_axle)
        self.probe_min_speed_mps = float(probe_min_speed_mps)
        self.probe_release_pa = float(probe_release_pa)
        if not (probe_offset_mps2 > 0 and probe_slip_fraction >= 0):
            raise InputError("probe_offset_mps2 must be > 0 and probe_slip_fraction >= 0, got "
                             f"{probe_offset_mps2}, {probe_slip_fraction}")
        self.probe_offset_mps2 = float(probe_offset_mps2)
        self.probe_slip_fraction = float(probe_slip_fraction)
        self.vehicle = vehicle or VehicleParams()
        self.re_m = float(re_m)
        self.tire = load_tire(tire)
        w = self.vehicle.mass_kg * G_MPS2
        self.peaks = PeakMap(self.tire, fz_ref_n=w / 4.0, fz_max_n=0.55 * w)
        self.kp, self.ki, self.target_fraction = float(kp), float(ki), float(target_fraction)
        self._decel_cache: dict[float, float] = {}
        if not (seek_half_period_s > 0 and 0 < seek_amplitude < 0.5 and seek_gain >= 0
                and 0 < seek_bounds[0] <= 1.0 <= seek_bounds[1]):
            raise InputError("peak seeking needs seek_half_period_s > 0, 0 < seek_amplitude < 0.5, "
                             "seek_gain >= 0 and seek_bounds around 1, got "
                             f"{seek_half_period_s}, {seek_amplitude}, {seek_gain}, {seek_bounds}")
        self.peak_seeking = bool(peak_seeking)
        self.seek_half_period_s = float(seek_half_period_s)
        self.seek_amplitude = float(seek_amplitude)
        self.seek_elasticity = float(seek_elasticity)
        self.seek_gain = float(seek_gain)
        self.seek_bounds = (float(seek_bounds[0]), float(seek_bounds[1]))
        self.seek_mu_ref = float(seek_mu_ref)
        self.untrusted_rel_std = None if untrusted_rel_std is None else float(untrusted_rel_std)
        self.untrusted_margin = float(untrusted_margin)
        self.untrusted_floor = float(untrusted_floor)
        self.untrusted_slip_factor = float(untrusted_slip_factor)
        self.untrusted_min_speed_mps = float(untrusted_min_speed_mps)
        self._seek_T = self.seek_half_period_s
        self._diff = _Differentiator(self.re_m)
        self.reset()

    def reset(self) -> None:
        """Clear the integrators (call at the start of each stop)."""
        self._integral = np.zeros(2)
        self._contradicted = False              # an untrusted friction value was contradicted
        self.slip_gain = 1.0                    # peak seeking: learned peak-slip factor [-]
        self.slip_gain_trace: list[tuple[float, float]] = []
        self._diff.reset()
        self._seek_t0: float | None = None      # start of the dither clock [s]
        self._seek_half = -1                    # index of the running half period
        self._seek_acc = np.zeros((2, 3))       # per axle: sum |F|, sum |slip|, count
        self._seek_prev: np.ndarray | None = None   # (2, 2) averages of the previous half
        self._t: float | None = None
        self._t_release: float | None = None    # last release of the probed axle [s]
        self._probe_until: float | None = None  # end of the running probe [s]
        self.probe_times: list[float] = []      # start times of the probes of this stop

    def optimal_decel(self, mu: float) -> float:
        """Acceleration [m/s^2] (< 0) with both axles at the peak of friction ``mu``.

        Fixed point of ``a = -2*(Fpk(Fz_f(a)) + Fpk(Fz_r(a)))/m`` under load transfer.
        """
        if mu in self._decel_cache:
            return self._decel_cache[mu]
        v = self.vehicle
        a = 0.0
        for _ in range(30):
            a = -2.0 * float(np.sum(self.peaks(mu, v.axle_loads_n(a) / 2.0)[0])) / v.mass_kg
        if len(self._decel_cache) > 4096:
            self._decel_cache.clear()
        self._decel_cache[mu] = a
        return a

    def targets(self, mu: float, accel_mps2: float) -> tuple[np.ndarray, np.ndarray]:
        """Slip target [-] and feed-forward pressure [Pa] per axle, shape (2,) each."""
        v = self.vehicle
        fz = v.axle_loads_n(accel_mps2) / 2.0
        fpk, spk = self.peaks(mu, fz)
        torque = fpk * self.re_m + v.wheel_inertia_kgm2 * abs(accel_mps2) / self.re_m
        return self.target_fraction * spk, torque / v.brakes.gains_nm_per_pa

    def _seek(self, m: Measurements, slip: np.ndarray, target: np.ndarray, mu: float) -> np.ndarray:
        """Peak seeking: update :attr:`slip_gain`; the target factor per axle (2,).

        A square dither of +/- ``seek_amplitude`` on the slip target, half period
        ``seek_half_period_s``; in the second half of each half period the measured
        braking force ``|F| = (gain*p + I*dw/dt)/Re`` (nominal gains and inertia: their
        errors scale F and cancel in the ratio below) and ``|slip|`` are averaged per
        axle. After each half period the secant elasticity of the force against the slip
        between the last two halves, ``eps = (dF/F)/(dslip/slip)``, is averaged over the
        axles and ``log(slip_gain) += seek_gain * clip(eps - seek_elasticity, -0.5, 0.5)``
        (bounded by ``seek_bounds``): the target rises while the force still grows with
        the slip and falls past the peak, so it settles where the plant's curve has the
        elasticity ``seek_elasticity`` (0.08: 0.8 of the peak slip, 99 % of the peak
        force, on the nominal tire; ours).
        """
        t = float(m.time_s)
        acc = self._diff(m)
        if self._seek_t0 is None:
            self._seek_t0 = t
            # low friction: smaller forces against the same sensor noise and a slower wheel,
            # longer halves (fixed for the stop so that the dither stays a square wave)
            self._seek_T = self.seek_half_period_s * float(np.clip(self.seek_mu_ref / mu, 1.0, 4.0))
        half = self._seek_T
        k = int((t - self._seek_t0 + 1e-9) // half)
        if k != self._seek_half:
            acc_s = self._seek_acc
            if self._seek_half >= 0 and np.all(acc_s[:, 2] > 0):
                cur = acc_s[:, :2] / acc_s[:, 2:3]
                prev = self._seek_prev
                self._seek_prev = cur
                vs = float(m.speed_mps)
                if prev is not None and vs > 3.0 and self._probe_until is None:
                    # which half had the larger dither
                    hi, lo = (cur, prev) if self._seek_half % 2 == 0 else (prev, cur)
                    f_m = 0.5 * (hi[:, 0] + lo[:, 0])
                    s_m = 0.5 * (hi[:, 1] + lo[:, 1])
                    ds = (hi[:, 1] - lo[:, 1]) / np.maximum(s_m, 1e-6)
                    ok = (f_m > 0) & (ds > 0.25 * self.seek_amplitude) \
                        & (s_m > 0.5 * np.abs(target) * self.slip_gain)
                    if np.any(ok):
                        eps = ((hi[:, 0] - lo[:, 0]) / np.maximum(f_m, 1e-9)) / np.maximum(ds, 1e-9)
                        step = self.seek_gain * float(np.clip(np.mean(eps[ok]) - self.seek_elasticity,
                                                              -0.5, 0.5))
                        lo_b, hi_b = self.seek_bounds
                        self.slip_gain = float(np.clip(self.slip_gain * math.exp(step), lo_b, hi_b))
                        self.slip_gain_trace.append((t, self.slip_gain))
            else:
                self._seek_prev = None
            self._seek_half = k
            self._seek_acc = np.zeros((2, 3))
        if (t - self._seek_t0) - k * half >= 0.5 * half - 1e-9:
            v = self.vehicle
            f = (v.brakes.gains_nm_per_pa * np.asarray(m.pressure_pa, dtype=float)
                 + v.wheel_inertia_kgm2 * acc / self.re_m) / self.re_m
            self._seek_acc[:, 0] += f
            self._seek_acc[:, 1] += np.abs(slip)
            self._seek_acc[:, 2] += 1.0
        sign = 1.0 if k % 2 == 0 else -1.0
        return np.full(2, self.slip_gain * (1.0 + sign * self.seek_amplitude))

    def act(self, m: Measurements) -> np.ndarray:
        """Pressure command (front, rear) [Pa], shape (2,)."""
        v = self.vehicle
        mu = float(m.mu)
        if not (math.isfinite(mu) and mu > 0):
            raise InputError(f"friction information must be finite and > 0, got {mu}")
        if self.untrusted_rel_std is not None and m.mu_valid is not None and (
                not m.mu_valid or m.mu_std is None
                or not float(m.mu_std) <= self.untrusted_rel_std * mu):
            # an estimate that is not valid or too uncertain is not trusted: the road is
            # assumed to give what the tires use now plus a margin (a ratchet that climbs
            # while the force still follows the slip), never less than the floor
            used = 0.0 if m.mu_used is None else float(m.mu_used)
            if not self._contradicted and float(m.speed_mps) > self.untrusted_min_speed_mps:
                # the assumed/held value stands until the wheels contradict it: a slip
                # well beyond its target while the tires use much less than it
                tgt0, _ = self.targets(mu, self.optimal_decel(mu))
                beyond = np.abs(_slip(m, self.re_m)) > self.untrusted_slip_factor * np.abs(tgt0)
                self._contradicted = bool(np.any(beyond) and used < 0.7 * mu)
            if self._contradicted:
                mu = min(mu, max(self.untrusted_floor, self.untrusted_margin * used))
        target, p_ff = self.targets(mu, self.optimal_decel(mu))
        slip = _slip(m, self.re_m)
        if self.peak_seeking:
            target = target * self._seek(m, slip, target, mu)
        e = (slip - target) / np.abs(target)
        dt = 0.0 if self._t is None else max(m.time_s - self._t, 0.0)
        self._t = float(m.time_s)
        trial = self._integral + e * dt
        p = p_ff * (1.0 + self.kp * e + self.ki * trial)
        p_max = v.brakes.p_max_pa
        ok = (p > 0.0) & (p < p_max) | ((p <= 0.0) & (e > 0)) | ((p >= p_max) & (e < 0))
        if self.probe_interval_s is None:
            self._integral = np.where(ok, trial, self._integral)
            return np.clip(p, 0.0, p_max)
        a, t = self.probe_axle, float(m.time_s)
        if self._t_release is None:
            self._t_release = t                     # the stop starts: a release
        if self._probe_until is not None and t >= self._probe_until - 1e-9:
            self._probe_until = None                # probe over: resume, interval restarts
            self._t_release = t
        held = t - self._t_release
        vs = float(m.speed_mps)
        if (self._probe_until is None and held >= self.probe_interval_s - 1e-9
                and vs > self.probe_min_speed_mps
                and self.probe_offset_mps2 * held >= self.probe_slip_fraction * abs(target[a]) * vs):
            self._probe_until = t + self.probe_duration_s
            self.probe_times.append(t)
        if self._probe_until is not None:
            ok[a] = False                           # integrator of the probed axle frozen
        self._integral = np.where(ok, trial, self._integral)
        out = np.clip(p, 0.0, p_max)
        if self._probe_until is not None:
            out[a] = 0.0
        elif out[a] < self.probe_release_pa:
            self._t_release = t                     # the PI released the wheel itself
        return out
