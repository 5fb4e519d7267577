"""Production-grade chassis sensor models: six-axis IMU, wheel-speed sensors, steering, pressure.

They turn the *truth* of a simulator (:mod:`tirenet.vehicle.two_track`,
:mod:`tirenet.vehicle.longitudinal`) into what an ESC/ABS control unit reads. Every random
draw comes from the ``numpy.random.Generator`` given to the sensor; the constant errors
(biases, scale errors) are drawn once at construction, the noise at every sample.

Frames and signs (one place, used by :mod:`tirenet.estimation.observers`)
--------------------------------------------------------------------------
Body axes ISO 8855: x forward, y left, z up. Angles in this module and the observers:

- ``grade_rad``: road slope along the car's x axis, **positive uphill** (nose up);
- ``bank_rad``: road slope across the car, **positive when the left side is higher**;
- ``pitch_rad``: body pitch relative to the road, **positive nose up** (braking gives a
  negative pitch: dive);
- ``roll_rad``: body roll relative to the road, **positive left side up** (a left turn,
  ``ay > 0``, rolls the body to the right: ``roll > 0``).

The accelerometer measures the specific force (kinematic acceleration minus gravity) in
body axes; with ``theta = grade + pitch`` and ``phi = bank + roll``::

    f_x = (dvx/dt - r*vy) + g*sin(theta)
    f_y = (dvy/dt + r*vx) + g*cos(theta)*sin(phi)
    f_z =  0              + g*cos(theta)*cos(phi)

(the simulators' ``ax_mps2``, ``ay_mps2`` are the kinematic terms). The gyroscope
measures ISO body rates ``(p, q, r)``: ``p = d(phi)/dt``, ``q = -d(theta)/dt`` (ISO
pitch rate is positive nose *down*), ``r`` the yaw rate.

The planar simulators have no roll or pitch degree of freedom: :class:`BodyAttitudeModel`
is a truth-side stand-in (quasi-static roll and pitch gradients through a first-order lag)
that gives the IMU a body attitude to see.

Sensor values (defaults) and sources
------------------------------------
- IMU: gyro noise 0.1 deg/s rms, accelerometer noise 0.015 g rms per sample, gyro bias
  (1 sigma) 0.3 deg/s, accelerometer bias (1 sigma) 0.01 g, scale error (1 sigma) 0.5 %,
  100 Hz (the 10 ms ESC loop). These are the "production ESC sensor cluster" levels the
  project chose (ours; Bosch SMI-series combined inertial sensors: the SMI650 yaw-rate/acceleration
  sensor of Bosch ESP generation 9, press release 16 Nov 2012; the SMI130 6-DoF datasheet
  1 279 929 819, 2015). The datasheet numbers themselves were *not* re-read for this
  module: the values are ours, chosen as typical of such sensors.
- Wheel-speed sensor: active (Hall / magnetoresistive) sensor on a 48-tooth encoder
  ring (ours: 48-100 teeth are usual; 48 is common on passenger cars). The control unit times
  the tooth edges (1 us timer, edge jitter 2 us rms, ours) and reports the mean angular
  speed over the edges of the last sample period; with no edge in a period it reports
  ``min(previous, pitch / time since the last edge)`` and 0 below one edge per
  ``min_edge_rate`` period (the sensor's lower speed limit, about 0.1 m/s here). Tooth
  pitch errors of the ring (0.1 % rms, ours) make a periodic error.
- Steering-wheel angle: 0.1 deg resolution, 0.05 deg noise (typical optical steering
  angle sensors, ours), no offset by default. 0.1 deg is also the resolution of the
  Toyota RAV4's steering angle on CAN (frame 0x25, ``STEER_FRACTION``; measured in
  ``../shared/data/real/comma2k19``, :data:`RAV4_STEERING_LSB_RAD`).
- Quantisation as the ESC cluster reports it (``IMUSpec.yaw_rate_lsb_radps``,
  ``accel_lsb_mps2``; 0 = none, the default): :meth:`IMUSpec.production_can` gives the
  Toyota RAV4's ESC cluster on CAN (frame 0x24 ``KINEMATICS``: yaw rate 0.244 deg/s and
  lateral / longitudinal acceleration 0.03589 m/s^2 per bit; opendbc's DBC, measured in
  the comma2k19 minute: the smallest step between distinct values, and the yaw rate holds
  one value for up to 82 frames, 1 s, in straight driving). A control unit that reads the
  sensor over CAN sees these steps; one that reads it directly may see finer ones, so
  this is the conservative case.
- Brake pressure (per wheel, ESC hydraulic unit): noise 0.02 MPa rms, 0.5 % scale
  (ours; ABS-v0 uses them with ``sensors="car"``, no pressure noise with its default
  ``sensors="ideal"``).
- CAN wheel speeds as a car broadcasts them (:class:`CanWheelSpeeds`, ABS-v0
  ``sensors="car"``): measured on the Toyota RAV4 minute of comma2k19
  (``../shared/data/real/comma2k19/wheel_speeds.csv``, frame 0xAA ``WHEEL_SPEEDS``, its
  README): 0.01 km/h resolution; frames logged in bursts, 4974 frames in 59.99 s
  (82.9 Hz), time between frames mean 12.06 ms, standard deviation 4.14 ms, 5-95 %
  5.5-18.8 ms, 0.2-26.5 ms overall (modelled as a gamma renewal process with that mean and
  standard deviation); noise about a local quadratic fit over 21 frames (0.25 s) 0.025-0.030
  m/s robust sigma (1.4826 x median absolute deviation; 0.040-0.056 m/s plain standard
  deviation, the difference being tails from road excitation and the 20-50 ms front-wheel
  excursions the README lists), modelled as 0.03 m/s white noise per frame. Measured with
  the script in BENCHMARKS.md, "report seeds, mismatched plants", "ABS (ABS-v0, `tirenet eval
  abs`)".

Faults (:func:`inject_fault`) for the tests and the bench: ``"nan"``, ``"stuck"`` (the
value freezes), ``"dropout"`` (wheel-speed signal reads 0), ``"spike"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.errors import InputError

__all__ = [
    "IMUSpec",
    "IMUReading",
    "IMU",
    "WheelSpeedSpec",
    "WheelSpeedSensors",
    "SteeringSensor",
    "PressureSensors",
    "CanWheelSpeedSpec",
    "CanWheelSpeeds",
    "BodyAttitudeModel",
    "specific_force",
    "inject_fault",
    "quantise",
    "FAULT_KINDS",
    "RAV4_YAW_RATE_LSB_RADPS",
    "RAV4_ACCEL_LSB_MPS2",
    "RAV4_STEERING_LSB_RAD",
    "SensorFrame",
    "CarSensorSuite",
    "DRAW_ORDERS",
]

DEG = math.pi / 180.0
FAULT_KINDS = ("nan", "stuck", "dropout", "spike")

RAV4_YAW_RATE_LSB_RADPS = 0.244 * DEG
"""Yaw-rate resolution of the Toyota RAV4's ESC cluster on CAN (frame 0x24 ``YAW_RATE``,
0.244 deg/s per bit; opendbc ``toyota_rav4_2017_pt.dbc``, measured in comma2k19) [rad/s]."""
RAV4_ACCEL_LSB_MPS2 = 0.03589
"""Acceleration resolution of the same frame (``ACCEL_X``, ``ACCEL_Y``) [m/s^2]."""
RAV4_STEERING_LSB_RAD = 0.1 * DEG
"""Steering-wheel angle resolution of the RAV4 on CAN (frame 0x25, measured in comma2k19) [rad]."""


def quantise(x: np.ndarray | float, lsb: float) -> np.ndarray | float:
    """``x`` rounded to a multiple of ``lsb`` (no rounding for ``lsb`` = 0)."""
    if lsb <= 0.0:
        return x
    return np.round(np.asarray(x, dtype=float) / lsb) * lsb if isinstance(x, np.ndarray) \
        else round(float(x) / lsb) * lsb


def _check_rng(rng: np.random.Generator) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng


@dataclass(frozen=True)
class IMUSpec:
    """Error budget of a six-axis automotive IMU (see the module docstring for sources).

    ``*_noise`` are rms per sample, ``*_bias_sigma`` the 1-sigma of the constant bias drawn
    at construction, ``scale_sigma`` the 1-sigma relative scale error, ``*_range`` the
    saturation of the outputs; ``yaw_rate_lsb_radps`` [rad/s] and ``accel_lsb_mps2``
    [m/s^2] the output resolution of the yaw rate and of the longitudinal and lateral
    accelerations (0: not quantised; :meth:`production_can`).
    """

    gyro_noise_radps: float = 0.1 * DEG
    gyro_bias_sigma_radps: float = 0.3 * DEG
    accel_noise_mps2: float = 0.015 * G_MPS2
    accel_bias_sigma_mps2: float = 0.01 * G_MPS2
    scale_sigma: float = 0.005
    gyro_range_radps: float = 300.0 * DEG
    accel_range_mps2: float = 5.0 * G_MPS2
    yaw_rate_lsb_radps: float = 0.0
    accel_lsb_mps2: float = 0.0

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"IMUSpec.{k} must be finite and >= 0, got {v}")

    @classmethod
    def ideal(cls) -> "IMUSpec":
        """No noise, no bias, no scale error (for convergence tests)."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0)

    @classmethod
    def production_can(cls) -> "IMUSpec":
        """The default error budget with the RAV4 ESC cluster's CAN resolution (yaw rate
        :data:`RAV4_YAW_RATE_LSB_RADPS`, accelerations :data:`RAV4_ACCEL_LSB_MPS2`)."""
        return cls(yaw_rate_lsb_radps=RAV4_YAW_RATE_LSB_RADPS, accel_lsb_mps2=RAV4_ACCEL_LSB_MPS2)


@dataclass(frozen=True)
class IMUReading:
    """One IMU sample: ``gyro_radps`` = (p, q, r), ``accel_mps2`` = (f_x, f_y, f_z)."""

    gyro_radps: np.ndarray
    accel_mps2: np.ndarray


def specific_force(ax_kin: float, ay_kin: float, grade_rad: float, bank_rad: float,
                   pitch_rad: float = 0.0, roll_rad: float = 0.0) -> np.ndarray:
    """Ideal accelerometer output ``(f_x, f_y, f_z)`` [m/s^2] (module docstring formula)."""
    th = grade_rad + pitch_rad
    ph = bank_rad + roll_rad
    return np.array([ax_kin + G_MPS2 * math.sin(th),
                     ay_kin + G_MPS2 * math.cos(th) * math.sin(ph),
                     G_MPS2 * math.cos(th) * math.cos(ph)])


class IMU:
    """Six-axis IMU at the centre of gravity.

    Parameters
    ----------
    spec : IMUSpec
    rng : numpy.random.Generator
        Draws the biases and scale errors now and the noise per :meth:`measure`.
    """

    def __init__(self, spec: IMUSpec | None = None, *, rng: np.random.Generator) -> None:
        self.spec = spec or IMUSpec()
        self.rng = _check_rng(rng)
        s = self.spec
        self.gyro_bias = s.gyro_bias_sigma_radps * self.rng.standard_normal(3)
        self.accel_bias = s.accel_bias_sigma_mps2 * self.rng.standard_normal(3)
        self.gyro_scale = 1.0 + s.scale_sigma * self.rng.standard_normal(3)
        self.accel_scale = 1.0 + s.scale_sigma * self.rng.standard_normal(3)

    def measure(self, *, ax_kin: float, ay_kin: float, yaw_rate: float,
                grade_rad: float = 0.0, bank_rad: float = 0.0, pitch_rad: float = 0.0,
                roll_rad: float = 0.0, roll_rate: float = 0.0, pitch_rate: float = 0.0
                ) -> IMUReading:
        """One sample from the truth (kinematic accelerations, rates, angles: see module).

        ``roll_rate`` and ``pitch_rate`` are the total rates of ``bank+roll`` and
        ``grade+pitch`` (pitch rate positive nose up; the gyro reports ISO ``q = -rate``).
        """
        s = self.spec
        f = specific_force(ax_kin, ay_kin, grade_rad, bank_rad, pitch_rad, roll_rad)
        w = np.array([roll_rate, -pitch_rate, yaw_rate])
        gyro = self.gyro_scale * w + self.gyro_bias + s.gyro_noise_radps * self.rng.standard_normal(3)
        acc = self.accel_scale * f + self.accel_bias + s.accel_noise_mps2 * self.rng.standard_normal(3)
        gyro = np.clip(gyro, -s.gyro_range_radps, s.gyro_range_radps)
        acc = np.clip(acc, -s.accel_range_mps2, s.accel_range_mps2)
        if s.yaw_rate_lsb_radps > 0.0:
            gyro[2] = quantise(float(gyro[2]), s.yaw_rate_lsb_radps)
        if s.accel_lsb_mps2 > 0.0:
            acc[:2] = quantise(acc[:2], s.accel_lsb_mps2)
        return IMUReading(gyro, acc)


@dataclass(frozen=True)
class WheelSpeedSpec:
    """Tooth-timing wheel-speed sensor (see the module docstring).

    teeth : encoder teeth per revolution (48); timer_s : edge timer resolution (1 us);
    jitter_s : rms edge-timing jitter (2 us); pitch_error : rms relative tooth pitch error
    of the ring (0.001); min_edge_rate_hz : below this many edges per second the sensor
    reports 0 (10 Hz: 0.08 m/s at R 0.39 m with 48 teeth).
    """

    teeth: int = 48
    timer_s: float = 1.0e-6
    jitter_s: float = 2.0e-6
    pitch_error: float = 0.001
    min_edge_rate_hz: float = 10.0

    def __post_init__(self) -> None:
        if not (isinstance(self.teeth, (int, np.integer)) and 4 <= self.teeth <= 1000):
            raise InputError(f"WheelSpeedSpec.teeth must be an integer in [4, 1000], got {self.teeth}")
        for k in ("timer_s", "jitter_s", "pitch_error", "min_edge_rate_hz"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"WheelSpeedSpec.{k} must be finite and >= 0, got {v}")

    @classmethod
    def ideal(cls, teeth: int = 48) -> "WheelSpeedSpec":
        return cls(teeth, 0.0, 0.0, 0.0, 0.0)


class WheelSpeedSensors:
    """``n`` tooth-timing wheel-speed sensors.

    Feed the true spin at the physics rate with :meth:`advance` (angle integrated with the
    step's mean spin, edge times interpolated inside the step), read at the control rate
    with :meth:`read` (rad/s, one value per wheel: the mean speed over the tooth edges
    since the previous read).
    """

    def __init__(self, n: int = 4, spec: WheelSpeedSpec | None = None, *,
                 rng: np.random.Generator) -> None:
        self.spec = spec or WheelSpeedSpec()
        self.rng = _check_rng(rng)
        self.n = int(n)
        tz = self.spec.teeth
        pitch = 2.0 * math.pi / tz
        err = self.spec.pitch_error * self.rng.standard_normal((self.n, tz))
        err -= err.mean(axis=1, keepdims=True)           # the ring closes: 2*pi per turn
        self._edges = np.cumsum(pitch * (1.0 + err), axis=1)   # edge angles within a turn
        self._edges -= self._edges[:, -1:] - 2.0 * math.pi
        self.pitch = pitch
        self.reset()

    def reset(self, omega_radps: np.ndarray | float = 0.0) -> None:
        """Start at ``t = 0`` with the wheels turning at ``omega_radps``."""
        self.t = 0.0
        self.angle = self.rng.uniform(0.0, 2.0 * math.pi, self.n)
        self._turn = np.zeros(self.n, dtype=np.int64)
        self._next = np.searchsorted(self._edges[0], 0.0) * np.ones(self.n, dtype=np.int64)
        for i in range(self.n):
            self._next[i] = int(np.searchsorted(self._edges[i], self.angle[i], side="right"))
        self._last_edge_t = np.full(self.n, np.nan)
        self._last_edge_a = np.full(self.n, np.nan)
        self._read_edge_t = np.full(self.n, np.nan)
        self._read_edge_a = np.full(self.n, np.nan)
        w = np.broadcast_to(np.asarray(omega_radps, float), (self.n,)).copy()
        self._omega0 = w
        self._prev = w.copy()
        self._noise = np.empty(0)
        self._noise_i = 0

    def _edge_angle(self, i: int, k: int, turn: int) -> float:
        return turn * 2.0 * math.pi + self._edges[i, k]

    def advance(self, omega_radps: np.ndarray, dt: float) -> None:
        """Integrate the true spin (rad/s, >= 0) over ``dt`` and time the tooth edges.

        The edge loop is compiled (:func:`_advance_edges`); the edge-timing jitter comes
        from a buffer of standard normals drawn from the sensor's ``rng`` (refilled
        before it can run out), one draw per edge.
        """
        w = np.asarray(omega_radps, dtype=float)
        if w.shape != (self.n,):
            raise InputError(f"omega_radps must have shape ({self.n},), got {w.shape}")
        s = self.spec
        if s.jitter_s > 0:
            need = self.n * (int(max(float(np.max(w)), 0.0) * dt / self.pitch) + 2)
            if self._noise_i + need > self._noise.size:
                self._noise = self.rng.standard_normal(max(4096, need))
                self._noise_i = 0
        self._noise_i = _advance_edges(w, float(dt), self.t, self.angle, self._turn, self._next,
                                       self._edges, self._last_edge_t, self._last_edge_a,
                                       int(s.teeth), self.pitch, float(s.jitter_s),
                                       float(s.timer_s), self._noise, self._noise_i)
        self.t += dt

    def read(self) -> np.ndarray:
        """Mean spin over the edges since the previous read [rad/s], per wheel."""
        out = np.empty(self.n)
        s = self.spec
        for i in range(self.n):
            t1, a1 = self._last_edge_t[i], self._last_edge_a[i]
            t0, a0 = self._read_edge_t[i], self._read_edge_a[i]
            if not math.isnan(t0) and not math.isnan(t1) and t1 > t0 and a1 > a0:
                w = (a1 - a0) / (t1 - t0)
            elif math.isnan(t1):
                w = self._omega0[i]                 # no edge yet: the initial speed
            else:                                   # no new edge: bounded by the gap
                gap = max(self.t - t1, 1e-9)
                w = min(self._prev[i], self.pitch / gap)
            if s.min_edge_rate_hz > 0 and w < self.pitch * s.min_edge_rate_hz:
                w = 0.0
            out[i] = w
            self._prev[i] = w
            if not math.isnan(t1):
                self._read_edge_t[i], self._read_edge_a[i] = t1, a1
        return out


@njit(cache=True)
def _advance_edges(w, dt, t, angle, turn, nxt, edges, last_t, last_a, teeth, pitch, jitter_s,
                   timer_s, noise, ni):
    """Edge timing of :meth:`WheelSpeedSensors.advance` (arrays updated in place).

    ``w`` (n,) true spins [rad/s] over the step ``dt`` [s] from time ``t`` [s];
    ``angle``, ``turn``, ``nxt`` (n,) the ring positions; ``edges`` (n, teeth) edge
    angles within a turn; ``last_t``, ``last_a`` (n,) time and nominal angle of the last
    edge; ``noise`` standard normals for the jitter, ``ni`` the next unused one.
    Returns the new ``ni``.
    """
    two_pi = 2.0 * math.pi
    for i in range(w.shape[0]):
        wi = max(w[i], 0.0)
        a0 = angle[i] + turn[i] * two_pi
        a1 = a0 + wi * dt
        while True:
            k, tn = nxt[i], turn[i]
            if k >= teeth:
                k, tn = 0, tn + 1
                nxt[i], turn[i] = 0, tn
            ea = tn * two_pi + edges[i, k]
            if ea > a1:
                break
            te = t + (ea - a0) / wi if wi > 0 else t
            if jitter_s > 0:
                te += jitter_s * noise[ni]
                ni += 1
            if timer_s > 0:
                te = math.floor(te / timer_s) * timer_s
            last_t[i] = te
            last_a[i] = (tn * teeth + k) * pitch   # nominal angle
            nxt[i] = k + 1
        angle[i] = a1 - turn[i] * two_pi
    return ni


class SteeringSensor:
    """Steering-wheel angle sensor: ``offset`` + quantisation + noise [rad]."""

    def __init__(self, resolution_rad: float = 0.1 * DEG, noise_rad: float = 0.05 * DEG,
                 offset_rad: float = 0.0, *, rng: np.random.Generator) -> None:
        self.rng = _check_rng(rng)
        self.resolution, self.noise, self.offset = float(resolution_rad), float(noise_rad), float(offset_rad)

    def measure(self, angle_rad: float) -> float:
        v = angle_rad + self.offset + self.noise * float(self.rng.standard_normal())
        return round(v / self.resolution) * self.resolution if self.resolution > 0 else v


class PressureSensors:
    """Wheel brake-pressure sensors: scale error (drawn once) and noise [Pa], clipped at >= 0."""

    def __init__(self, n: int = 4, noise_pa: float = 0.02e6, scale_sigma: float = 0.005, *,
                 rng: np.random.Generator) -> None:
        self.rng = _check_rng(rng)
        self.noise = float(noise_pa)
        self.scale = 1.0 + float(scale_sigma) * self.rng.standard_normal(int(n))

    def measure(self, pressure_pa: np.ndarray) -> np.ndarray:
        p = self.scale * np.asarray(pressure_pa, float) + self.noise * self.rng.standard_normal(self.scale.size)
        return np.maximum(p, 0.0)


@dataclass(frozen=True)
class CanWheelSpeedSpec:
    """Wheel speeds as a car's CAN frame carries them (RAV4 in comma2k19, module doc).

    Attributes
    ----------
    resolution_mps : float
        Quantisation of the wheel (circumferential) speed [m/s]: 0.01 km/h.
    noise_mps : float
        White noise per frame [m/s] (0.03, measured; module doc).
    interval_mean_s, interval_std_s : float
        Mean and standard deviation of the time between frames [s] (12.06 ms, 4.14 ms,
        measured; gamma-distributed).
    """

    resolution_mps: float = 0.01 / 3.6
    noise_mps: float = 0.03
    interval_mean_s: float = 0.01206
    interval_std_s: float = 0.00414

    def __post_init__(self) -> None:
        for name in ("resolution_mps", "noise_mps", "interval_std_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise InputError(f"CanWheelSpeedSpec.{name} must be finite and >= 0, got {getattr(self, name)}")
        if not (math.isfinite(self.interval_mean_s) and self.interval_mean_s > 0):
            raise InputError(f"CanWheelSpeedSpec.interval_mean_s must be > 0, got {self.interval_mean_s}")


class CanWheelSpeeds:
    """Wheel speeds of ``n`` wheels sampled in CAN frames (bursty timing, noise, 0.01 km/h).

    A frame carries every wheel (one ``WHEEL_SPEEDS`` frame). Frame times are a renewal
    process with gamma intervals (:class:`CanWheelSpeedSpec`); a frame takes the wheel
    speed at the first simulator sample at or after its time, converts it with the car's
    (nominal) rolling radius ``re_m``, adds the noise, quantises and clips at 0. A reader
    sees the latest frame (:meth:`sample` returns it and its time), so a control step
    may see the same frame twice or skip frames.

    Parameters
    ----------
    n : int
        Wheels (or axles) in a frame.
    re_m : float
        Rolling radius [m] the control unit converts with (the car's nominal one).
    spec : CanWheelSpeedSpec, optional
    rng : numpy.random.Generator
    """

    def __init__(self, n: int, re_m: float, spec: CanWheelSpeedSpec | None = None, *,
                 rng: np.random.Generator) -> None:
        self.rng = _check_rng(rng)
        self.spec = spec or CanWheelSpeedSpec()
        self.n = int(n)
        self.re_m = float(re_m)
        m, sd = self.spec.interval_mean_s, self.spec.interval_std_s
        self._k = (m / sd) ** 2 if sd > 0 else math.inf
        self._theta = sd * sd / m if sd > 0 else 0.0
        self.reset(0.0, np.zeros(self.n))

    def _interval(self) -> float:
        if self._theta == 0.0:
            return self.spec.interval_mean_s
        return float(self.rng.gamma(self._k, self._theta))

    def _frame(self, omega: np.ndarray) -> np.ndarray:
        q = self.spec.resolution_mps
        v = np.asarray(omega, float) * self.re_m + self.spec.noise_mps * self.rng.standard_normal(self.n)
        if q > 0:
            v = np.round(v / q) * q
        return np.maximum(v, 0.0) / self.re_m

    def reset(self, t_s: float, omega_radps: np.ndarray) -> None:
        """A frame at ``t_s`` [s] of ``omega_radps`` (n,) [rad/s]; the next one after a
        uniform fraction of an interval (an arbitrary phase)."""
        self.value = self._frame(omega_radps)
        self.t_frame = float(t_s)
        self._next = float(t_s) + float(self.rng.uniform()) * self._interval()

    def sample(self, times_s: np.ndarray, omega_radps: np.ndarray) -> tuple[np.ndarray, float]:
        """Advance over simulator samples and return the latest frame.

        Parameters
        ----------
        times_s : numpy.ndarray
            Sample times [s], shape (m,), increasing.
        omega_radps : numpy.ndarray
            Wheel spin at those times [rad/s], shape (m, n).

        Returns
        -------
        (numpy.ndarray, float)
            The latest frame's wheel spin [rad/s], shape (n,), and its time [s].
        """
        t = np.asarray(times_s, float)
        for j in range(t.size):
            if t[j] >= self._next - 1e-12:
                self.value = self._frame(omega_radps[j])
                self.t_frame = float(t[j])
                self._next += self._interval()
                while self._next <= t[j]:       # several frames within one sample: the last
                    self._next += self._interval()
        return self.value, self.t_frame


@dataclass
class BodyAttitudeModel:
    """Truth-side body roll and pitch for the planar simulators (ours).

    Quasi-static gradients through a first-order lag: ``roll -> roll_gradient*ay``
    (4 deg/g, Gillespie 1992 gives 3-7 deg/g for passenger cars), ``pitch ->
    pitch_gradient*ax`` (1.5 deg/g, so braking dives the nose), time constant ``tau_s``
    (0.08 s, a ~2 Hz body mode). :meth:`step` returns ``(roll, pitch, roll_rate,
    pitch_rate)``.
    """

    roll_gradient_rad_per_mps2: float = 4.0 * DEG / G_MPS2
    pitch_gradient_rad_per_mps2: float = 1.5 * DEG / G_MPS2
    tau_s: float = 0.08
    roll: float = 0.0
    pitch: float = 0.0

    def step(self, ax_kin: float, ay_kin: float, dt: float) -> tuple[float, float, float, float]:
        a = 1.0 - math.exp(-dt / self.tau_s) if self.tau_s > 0 else 1.0
        r_new = self.roll + a * (self.roll_gradient_rad_per_mps2 * ay_kin - self.roll)
        p_new = self.pitch + a * (self.pitch_gradient_rad_per_mps2 * ax_kin - self.pitch)
        rr, pr = (r_new - self.roll) / dt, (p_new - self.pitch) / dt
        self.roll, self.pitch = r_new, p_new
        return r_new, p_new, rr, pr


def inject_fault(value: np.ndarray | float, kind: str, *, held: np.ndarray | float | None = None,
                 index: int | None = None) -> np.ndarray | float:
    """Corrupt a reading: ``"nan"``, ``"stuck"`` (returns ``held``), ``"dropout"`` (0),
    ``"spike"`` (x10). ``index`` selects one element of an array reading."""
    if kind not in FAULT_KINDS:
        raise InputError(f"unknown fault kind {kind!r}; expected one of {FAULT_KINDS}")
    if kind == "stuck" and held is None:
        raise InputError("a 'stuck' fault needs the held value (held=...)")
    arr = np.array(value, dtype=float, copy=True)
    tgt = arr if index is None else arr[index:index + 1]
    if kind == "nan":
        tgt[...] = np.nan
    elif kind == "dropout":
        tgt[...] = 0.0
    elif kind == "spike":
        tgt[...] *= 10.0
    else:
        h = np.asarray(held, float)
        tgt[...] = h if index is None or h.ndim == 0 else h[index]
    return float(arr) if np.ndim(value) == 0 else arr


@dataclass
class SensorFrame:
    """One control step of sensor readings (SI; signs: the module docstring).

    gyro_radps (p, q, r); accel_mps2 (f_x, f_y, f_z); wheel_speed_radps (FL, FR, RL, RR);
    steering_wheel_rad; pressure_pa (4,); drive_torque_nm (4,), default zeros (coasting);
    ``afs_rad``: the road-wheel angle [rad] an active front steering adds to the driver's
    (steering-wheel angle / ratio), 0 without one. The ESC knows it (its own actuator's
    position); the road wheels' angle is ``steering_wheel_rad / ratio + afs_rad``.
    Read by :class:`tirenet.estimation.vehicle_state.VehicleStateEstimator`.
    """

    gyro_radps: np.ndarray
    accel_mps2: np.ndarray
    wheel_speed_radps: np.ndarray
    steering_wheel_rad: float
    pressure_pa: np.ndarray
    drive_torque_nm: np.ndarray | None = None
    afs_rad: float = 0.0


DRAW_ORDERS = ("benches", "esc")
"""Orders in which :class:`CarSensorSuite` draws from its generator (same statistics)."""


class CarSensorSuite:
    """The car's sensors on a simulated :class:`~tirenet.vehicle.two_track.TwoTrackVehicle`:
    IMU (with the body's roll and pitch of :class:`BodyAttitudeModel` and the road's grade
    and bank), four wheel-speed encoders, steering-angle and brake-pressure sensors, all
    drawn from one generator. Used by ESC-v0 with estimated friction and by the observer,
    fusion and random-cycle benches.

    Parameters
    ----------
    veh : TwoTrackVehicle
        The simulated car (its wheel spin starts the encoders).
    rng : numpy.random.Generator
        The run's sensor-noise stream.
    imu : IMUSpec, optional
        Default :class:`IMUSpec` (``noise=False``: :meth:`IMUSpec.ideal`).
    noise : bool
        False: ideal sensors (IMU and encoders ideal, steering and pressure without
        quantisation, noise or scale error; the generator is drawn from all the same).
    draw_order : {"benches", "esc"}
        The order of the draws. ``"benches"``: steering before pressure sensor at
        construction, pressure before steering per frame; ``"esc"``: the reverse (ESC-v0's
        order since it has had sensors; keeps its recorded episodes). Same statistics, other
        streams.
    """

    def __init__(self, veh, rng: np.random.Generator, *, imu: IMUSpec | None = None,
                 noise: bool = True, draw_order: str = "benches") -> None:
        if draw_order not in DRAW_ORDERS:
            raise InputError(f"draw_order must be one of {DRAW_ORDERS}, got {draw_order!r}")
        self.draw_order = draw_order
        if noise:
            self.imu = IMU(imu, rng=rng)
            self.wss = WheelSpeedSensors(4, WheelSpeedSpec(), rng=rng)
        else:
            self.imu = IMU(IMUSpec.ideal() if imu is None else imu, rng=rng)
            self.wss = WheelSpeedSensors(4, WheelSpeedSpec.ideal(), rng=rng)
        self.wss.reset(veh.omega_radps)

        def steering() -> SteeringSensor:
            return SteeringSensor(rng=rng) if noise else SteeringSensor(0.0, 0.0, rng=rng)

        def pressure() -> PressureSensors:
            return (PressureSensors(rng=rng) if noise
                    else PressureSensors(noise_pa=0.0, scale_sigma=0.0, rng=rng))

        if draw_order == "benches":
            self.sws = steering()
            self.prs = pressure()
        else:
            self.prs = pressure()
            self.sws = steering()
        self.body = BodyAttitudeModel()

    def advance(self, veh) -> None:
        """The encoders over one physics step of ``veh`` (call after each ``veh.step``)."""
        self.wss.advance(veh.omega_radps, veh.dt)

    def frame(self, veh, steering_wheel_rad: float, dt: float, *,
              drive_torque_nm: np.ndarray | None = None, afs_rad: float = 0.0,
              grade_rad: float = 0.0, bank_rad: float = 0.0,
              road_rates_radps: tuple[float, float] | None = None) -> SensorFrame:
        """The readings at the end of a control step of ``dt`` [s].

        Parameters
        ----------
        veh : TwoTrackVehicle
            The car now.
        steering_wheel_rad : float
            The true steering-wheel angle [rad].
        dt : float
            Control period [s] (the body attitude's step).
        drive_torque_nm : ndarray (4,), optional
            Drive torques known from the powertrain [N m] (copied; None: none given).
        afs_rad : float
            The ESC's own steering correction (:class:`SensorFrame`).
        grade_rad, bank_rad : float
            Road angles the IMU feels (module docstring).
        road_rates_radps : (float, float), optional
            Rates of change of ``grade_rad`` and ``bank_rad`` [rad/s], added to the
            body's pitch and roll rates.
        """
        roll, pitch, rr, pr = self.body.step(veh.ax_mps2, veh.ay_mps2, dt)
        if road_rates_radps is not None:
            rr += road_rates_radps[1]
            pr += road_rates_radps[0]
        im = self.imu.measure(ax_kin=veh.ax_mps2, ay_kin=veh.ay_mps2, yaw_rate=veh.yaw_rate_radps,
                              grade_rad=grade_rad, bank_rad=bank_rad, pitch_rad=pitch,
                              roll_rad=roll, roll_rate=rr, pitch_rate=pr)
        rd = self.wss.read()
        if self.draw_order == "benches":
            pm = self.prs.measure(veh.pressure_pa)
            sw = self.sws.measure(steering_wheel_rad)
        else:
            sw = self.sws.measure(steering_wheel_rad)
            pm = self.prs.measure(veh.pressure_pa)
        td = None if drive_torque_nm is None else np.array(drive_torque_nm, dtype=float)
        return SensorFrame(im.gyro_radps, im.accel_mps2, rd, sw, pm, td, afs_rad=afs_rad)
