"""Integrated vehicle-state estimator (the paper's Figure 2 chain) on sensor readings only.

:class:`VehicleStateEstimator` takes one :class:`SensorFrame` per control step (six-axis
IMU, four wheel speeds, steering-wheel angle, four brake pressures, optionally the drive
torques from the powertrain) and returns a :class:`StateEstimate`: speed, sideslip, yaw
rate, road grade and bank, body roll and pitch, loads, tire forces, slip ratios and slip
angles, the EKF's friction scale, and the sensor faults it detected.

Order per step (blocks of :mod:`tirenet.estimation.observers`): signal checks -> (a) body
roll / pitch -> (c) speed filter (with (b) pitch compensation) -> (b) gravity-compensated
``ax``, ``ay`` -> (d) loads -> (e) wheel Fx filters, reconciled with their sum from the
accelerometer, and axle Fy filter -> (f) sideslip EKF
(vy, r, friction scale, slip-angle scale; road-wheel angle = steering / ratio + the ESC's
own steering correction ``SensorFrame.afs_rad``)
-> (e) per-wheel Fy (axle force split by the tire model's shares at the EKF state) ->
(a) bank update -> (g) slips; yaw-rate-gyro offset learned against the rear wheel-speed
difference while both rear wheels roll freely (bounded, :data:`YAW_BIAS_MAX_RADPS`).

Speed plausibility (block (c), :func:`~tirenet.estimation.observers.speed_update_wheels_chain`):
a wheel is a free-rolling reference when it is valid, its own pressure is below
``brake_threshold_pa``, it has no drive torque above 50 N m, and its circumferential
acceleration (first-order filtered, gain 0.3 per sample) is within 3 m/s^2 of the car's;
braked wheels in such a quasi-steady state are slip-compensated with the force from the
spin balance with the measured pressure; a forward acceleration reading more than
1 m/s^2 above the learned offset while braking and undriven is bounded there (a car
braked on its wheels cannot gain speed; such readings are shock / aliasing spikes).
Wheel readings are advanced to the present by their age (``wheel_reading_lag`` plus one
read period per sample the reading has repeated unchanged: no new tooth edge), and the
braking plausibility rules stay on for 0.1 s after the last braked sample (a released
wheel's reading can still carry its braked spin that long at walking speed).

Sensor checks (:func:`monitor_step`), each reported by name and reason in
``StateEstimate.faults`` and counted in ``fault_counts``:

- ``nan`` (not finite) and ``range`` (outside the sensor range) on every channel;
- ``stuck`` (IMU and wheel-speed channels): a channel that was changing from sample to
  sample (as a noisy sensor does) repeats exactly the same value for ``stuck_samples``
  samples (wheel speeds: not at 0). Not applied to the steering angle and pressures, which
  legitimately hold quantised values. The yaw rate (``gyro_r``) also holds legitimately
  when it is quantised (the RAV4's CAN yaw rate, 0.244 deg/s per bit, holds one value for
  up to 82 frames in straight driving, comma2k19): it is stuck only when it has held for
  ``stuck_samples`` *and* has differed, for the last ``stuck_samples`` samples in a row,
  from the rear wheel-speed yaw rate ``(w_RR - w_RL)*Re/t_r`` (low-passed,
  :data:`YAW_STUCK_WHEEL_TAU_S`) by more than :data:`YAW_STUCK_TOL_RADPS` (rear wheels
  read without a fault, unbraked, car above 3 m/s; otherwise the count restarts);
- wheel ``jump``: a wheel-speed change faster than ``wheel_accel_max`` (800 m/s^2, more
  than a wheel locking at full brake pressure);
- wheel ``dropout``: reads 0 while unbraked and the car moves (> 3 m/s).

Degraded modes: a bad wheel is left out of the speed filter and its force filter only
predicts (its slip and Fx are reported but ``wheel_valid`` is False); bad ``f_x``: the
speed filter follows the wheels with a random-walk acceleration; bad ``f_y``: the EKF and
the lateral filter run on the yaw rate only, bank held; bad yaw-rate gyro: the rear
wheel-speed yaw rate replaces it; bad steering angle or pressure: the last good value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from tirenet.estimation import observers as ob
from tirenet.estimation.observers import ObserverParams
from tirenet.estimation.observers import _linalg as la
from tirenet.estimation.observers.speed import _median
from tirenet.tire.tables import SlipTable, TireModelStack
from tirenet.errors import InputError
from tirenet.vehicle.sensors import SensorFrame  # re-exported (the readings, with the sensors)

__all__ = ["SensorFrame", "StateEstimate", "VehicleStateEstimator", "EstimatorTuning",
           "monitor_step", "CHANNELS", "REASONS", "YAW_STUCK_TOL_RADPS",
           "YAW_STUCK_WHEEL_TAU_S"]

DEG = math.pi / 180.0
CHANNELS = ("gyro_p", "gyro_q", "gyro_r", "acc_x", "acc_y", "acc_z",
            "wheel_FL", "wheel_FR", "wheel_RL", "wheel_RR", "steering",
            "p_FL", "p_FR", "p_RL", "p_RR")


@dataclass
class StateEstimate:
    """Output of one :meth:`VehicleStateEstimator.step` (SI units, wheel order FL, FR, RL, RR).

    ``mu_scale`` is the EKF's friction scale (relative to the ``.tir`` file),
    ``mu_scale_std`` its one-sigma uncertainty (the EKF's own variance plus the tire-model
    error ``(MU_MODEL_REL_STD * mu_scale)^2``) and ``mu_scale_valid`` its validity flag:
    True only while the friction scale is excited (a one-sigma change of it moves the
    tire model's lateral acceleration by more than the lateral measurement noise
    ``EstimatorTuning.ekf_r_std[1]``, or the lateral tire-force acceleration exceeds
    :data:`MU_EXCITATION_AY_MPS2`; held for :data:`MU_EXCITATION_HOLD_S`), its standard
    deviation is below :data:`MU_VALID_REL_STD` of itself, it is off its bounds (the lower one includes
    the carried-acceleration floor) and the lateral innovations are consistent (low-passed
    NIS below :data:`MU_NIS_MAX`). ``stiffness_scale`` is the EKF's slip-angle
    (cornering-stiffness) scale of the nominal tire (1: the file's; the plant's tire may
    have another), estimated beside the friction so that a stiffness mismatch at low
    utilisation is not read as friction. Without excitation the EKF holds the friction scale (its
    variance grows, its correlations with ``vy``, ``r`` are cut): in straight or gentle
    driving it is not observable from the yaw rate and lateral acceleration.
    ``wheel_glitch`` (4,) flags wheels that are unbraked and undriven but not rolling with
    the car at this step (a wheel-speed excursion: the EKF takes them at zero slip);
    slips and forces are unreliable around such a step. ``carried_g`` is what the road has
    carried [g]: the held peak (:data:`MU_EXCITATION_HOLD_S`) of the low-passed
    (:data:`MU_CARRIED_TAU_S`) tire-force acceleration magnitude, less the accelerometer's
    margins (:data:`MU_CARRIED_MARGIN_G`, :data:`MU_CARRIED_SCALE_MARGIN`), over g: a lower
    bound of the road's friction (the friction scale's floor is it over the file's mu_y).
    """

    speed_mps: float
    vy_mps: float
    sideslip_rad: float
    yaw_rate_radps: float
    ax_mps2: float
    ay_mps2: float
    grade_rad: float
    bank_rad: float
    roll_rad: float
    pitch_rad: float
    fz_n: np.ndarray
    fx_n: np.ndarray
    fy_n: np.ndarray
    fy_axle_n: np.ndarray
    slip_ratio: np.ndarray
    slip_angle_rad: np.ndarray
    mu_scale: float
    wheel_valid: np.ndarray
    faults: dict = field(default_factory=dict)
    mu_scale_std: float = math.inf
    mu_scale_valid: bool = False
    wheel_glitch: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=bool))
    stiffness_scale: float = 1.0
    carried_g: float = 0.0


@dataclass(frozen=True)
class EstimatorTuning:
    """Noise levels / gates of the chain (defaults tuned in ``tirenet bench observers``).

    ``wheel_slope_n`` is the effective slip stiffness per unit load [1/1] of the wheel
    force filters' first-order force dynamics (:func:`~tirenet.estimation.observers.wheel_kf_step`),
    ``wheel_substeps`` their sub-steps per update (pressure ramp). The tire file's
    stiffness at zero slip is 24-32 per unit load; ABS and ESC interventions run the
    tire near its force peak where the curve is much flatter. 3 is an *effective* value
    chosen on the observer bench (dry stops prefer a larger, snow stops a smaller one).
    ``wheel_slip_gate``: the force dynamics are used while a wheel's estimated slip is
    within this multiple of the dry file's peak slip (0.17): ABS cycles stay inside 2x,
    while a wheel spun up by drive torque on snow or locked by ESC runs to |slip| ~1,
    where the force saturates instead of following the torque. ``wheel_slope_n`` 0 and
    ``wheel_substeps`` 1 give a pure random-walk force filter. Figures of both choices:
    BENCHMARKS.md, "Vehicle-state observers", "Wheel force filters with force dynamics
    (session 3)", and "Design-choice measurements (moved from docstrings)".

    ``wheel_force_rel`` [1/1 of Fz] is the error level assumed for a *braked* wheel's
    filtered force when the four forces are reconciled with their sum from the
    accelerometer (:func:`~tirenet.estimation.observers.reconcile_wheel_forces`; 0 turns
    the reconciliation off). Unbraked wheels rolling freely are taken at 1 % and wheels
    past the slip gate (locked, spun up) at 30 % of their load (ours), so the correction
    goes to the braked and the unobserved wheels. ``wheel_sum_sigma_mps2`` is the noise of
    that sum in acceleration units (the IMU's 0.015 g per sample,
    :class:`tirenet.vehicle.sensors.IMUSpec`). ``wheel_force_rel`` was chosen on the
    observer bench (figures in BENCHMARKS.md, "Vehicle-state observers", "Force
    reconciliation, road gravity (session 4)", and "Design-choice measurements (moved
    from docstrings)"). Driven wheels count as rolling freely: their torque comes from the
    powertrain. Wheels with an invalid speed reading take the 30 % weight (their force
    is only predicted).

    The sum uses the tire forces' acceleration ``ax_kin + g*sin(grade)`` (the road's
    gravity is carried by the tires; the estimated grade cancels, the accelerometer's
    bias does not), as do the lateral filter and the EKF with ``ay_kin +
    g*cos(grade)*sin(bank)``.

    ``lat_q_fy`` [N^2/s] is the random-walk intensity of the axle lateral forces. Too
    large a value passes the lateral accelerometer's noise (about 220 N per sample on
    this car) nearly unfiltered into the forces; too small a value makes Fy lag the slip
    angle in a bend entry, which the Fy-slip friction fit of ``tirenet bench fusion``
    pays for. The default (1e8) is the compromise chosen on the observer and fusion
    benches; the sweep is in BENCHMARKS.md, "Vehicle-state observers", "Force
    reconciliation, road gravity (session 4)", and the fusion figures in "Design-choice
    measurements (moved from docstrings)".

    ``ekf_q`` are the sideslip EKF's random-walk intensities of ``(vy [m/s], r [rad/s],
    mu [-])`` per square-root second. The friction term (0.02) is large enough for the
    friction scale to follow a dry -> wet change quickly (a slower one lags by seconds and
    under-reads the slip angles of a wet bend through the tire model), at a small cost in sideslip accuracy in the
    sine with dwell (target: sideslip RMS <= 0.5 deg on dry asphalt); figures in
    BENCHMARKS.md, "Design-choice measurements (moved from docstrings)".

    The EKF's fourth state is the slip-angle (cornering-stiffness) scale ``cs`` of the
    nominal tire (:func:`~tirenet.estimation.observers.model_accels`): ``ekf_q_cs`` its
    random-walk intensity per square-root second (0.01, ours: a tire constant that only
    drifts with temperature and wear), ``cs_prior_std`` its prior sigma (0.3) and
    ``cs_bounds`` its bounds (0.2, 1.5). Ours, from the plant population: the tires' pure
    cornering stiffness at 4 kN is 0.28-1.07 of the nominal MF 6.1 sample's (tuning seeds
    0-99, ``plant_for_seed(s).tire_model().cornering_stiffness(4000)``; LKY +-20 % included).
    Without it, a plant tire with half the nominal stiffness drove the friction scale to its
    bound in the first steering lobe (tuning seed 5; BENCHMARKS.md, "ESC-v0 with honest
    estimated friction").

    ``cs_rebase_ratio`` [1/1]: once the friction scale falls below this fraction of its value
    when the slip-angle scale began learning (or was last rebased), the slip-angle scale goes
    back to the nominal tire's (1) with its prior sigma ``cs_prior_std`` (0: never). On a
    low-friction road first steered on the dry prior, the nominal tire at friction 1 is still
    linear where the real one is at its peak, so the EKF reads the missing force as a soft
    tire (the friction scale has no sensitivity there) and keeps that stiffness once the
    friction has come down: a stiffness below the tire's makes the model less saturated than
    the tire and the friction over-reads. Ours, 0.5, chosen on tuning seeds (ESC-v0 FMVSS 126)
    against 0.7, which also fires on dry plants and deepens the dry under-read. Figures:
    BENCHMARKS.md, "The ESC's friction on packed snow (session 10)".
    """

    accel_noise_mps2: float = 0.15
    gyro_noise_radps: float = 0.1 * DEG
    wheel_sigma_mps: float = 0.05
    speed_bias_rate: float = 0.1
    brake_threshold_pa: float = 0.3e6
    wheel_q_fx: float = 4.0e5 ** 2
    wheel_slope_n: float = 3.0
    wheel_substeps: int = 5
    wheel_slip_gate: float = 2.0
    wheel_force_rel: float = 0.05
    wheel_sum_sigma_mps2: float = 0.15
    wheel_r_rel: float = 0.003
    wheel_r_abs: float = 0.05
    lat_q_fy: float = 1.0e4 ** 2
    ekf_q: tuple = (0.3, 0.05, 0.02)
    ekf_r_std: tuple = (0.2 * DEG, 0.25)
    mu_bounds: tuple = (0.08, 1.2)
    ekf_q_cs: float = 0.01
    cs_prior_std: float = 0.3
    cs_bounds: tuple = (0.2, 1.5)
    cs_rebase_ratio: float = 0.5
    bank_q: float = (1.5 * DEG) ** 2
    yaw_bias_tau_s: float = 2.0
    stuck_samples: int = 25
    wheel_accel_max: float = 800.0


MU_EXCITATION_RATIO = 1.0
"""The friction scale is excited when a one-sigma change of it moves the EKF model's
lateral acceleration by more than this multiple of the lateral measurement noise."""
MU_EXCITATION_AY_MPS2 = 1.0
"""Lateral tire-force acceleration [m/s^2] above which the friction scale counts as
excited whatever the model's sensitivity (ours: 0.1 g, the limit on the catalogue's ice,
mu 0.1; a wrong prior, e.g. dry on snow, has a small sensitivity at its own operating
point, so the measured demand decides)."""
MU_EXCITATION_HOLD_S = 2.0
"""How long an excitation keeps the friction scale valid [s] (ours: the EKF's friction
random walk, 0.02/sqrt(s), adds 0.03 of std in 2 s)."""
MU_VALID_REL_STD = 0.2
"""Largest relative standard deviation ``mu_scale_std / mu_scale`` of a valid friction
scale [1/1] (ours, chosen on tuning seeds 0-49 among 0.2, 0.3 and 0.4). ``mu_scale_std``
includes the model error :data:`MU_MODEL_REL_STD` (0.15) of the scale itself, so the
relative sigma is at least 0.15 whatever the data and the EKF's own relative sigma must be
below ``sqrt(0.2^2 - 0.15^2) = 0.13``; it is below 0.27, the relative sigma of the prior
(scale 1, EKF sigma ``sqrt(0.05)`` = 0.22, with the model error 0.27), so the prior is
never valid. An absolute bound (sigma < 0.1) would need a scale below 0.667 for any
validity, because the model error alone is 0.15 x scale. The sweep (dry asphalt and
packed snow, FMVSS 126 6.5A; a looser bound lets the still-dry prior become valid on an
excited snow road): BENCHMARKS.md, "ESC-v0 with a relative friction validity", paragraph
"Choosing the bound". The guarantee "no friction output valid with sigma < 0.1
without excitation" is the excitation gate's, not this bound's."""
MU_MODEL_REL_STD = 0.15
"""Relative model error of the friction scale [1/1], added to the EKF's variance in
``StateEstimate.mu_scale_std`` (ours, from tuning seeds 0-9, ESC-v0 FMVSS 126 5A and 6.5A
on dry asphalt: a tire of the plant population identified through the nominal tire's
curve, with its own cornering-stiffness scale, reads below the plant's true peak friction
by far more than the EKF's own sigma; the error is systematic, so more data does not
shrink it; figures: BENCHMARKS.md, "ESC-v0 with honest estimated friction")."""
MU_IDENT_AY_MIN_MPS2 = 0.5
"""Smallest model lateral acceleration [m/s^2] in the denominator of the diagnostic
elasticity ``d ln ay / d ln mu`` (scalar ``SC_ELA``; ours: keeps it finite in straight
driving)."""
MU_CARRIED_TAU_S = 0.1
"""Low-pass time constant of the carried acceleration magnitude [s] (ours: takes the
IMU's 0.015 g per-sample noise at 100 Hz to about 0.003 g, and a road's friction is not
carried for less)."""
MU_CARRIED_MARGIN_G = 0.04
"""Accelerometer error margin of the carried acceleration [g] (ours: 3 sigma of the IMU's
0.01 g bias, :class:`tirenet.vehicle.sensors.IMUSpec`, plus 0.01 g for the low-passed
noise and the estimated road gravity)."""
MU_CARRIED_SCALE_MARGIN = 0.015
"""Accelerometer scale-error margin of the carried acceleration [1/1] (ours: 3 sigma of
the IMU's 0.5 % scale error)."""
MU_NIS_TAU_S = 0.5
"""Low-pass time constant of the lateral NIS [s] (ours: about 50 samples at 10 ms)."""
MU_NIS_MAX = 4.0
"""Largest low-passed lateral NIS of a valid friction scale (ours: a consistent filter
averages 1; 4 is far outside the spread of a 50-sample mean of a chi-square(1), so the
innovations disagree with the model: the friction is not trusted)."""

VY_STRAIGHT_STD_MPS = 0.15
"""Standard deviation of the straight-driving pseudo-measurement ``vy = 0`` [m/s] (ours: on
a straight (see :data:`VY_STRAIGHT_AY_MPS2`) the axles carry under 0.5 m/s^2 of lateral
acceleration, a slip angle of about ``m*0.5/sum(C)`` = 0.002-0.003 rad for the nominal car,
0.09 m/s of ``vy`` at 35 m/s; 0.15 covers it with the cornering-stiffness spread)."""
VY_STRAIGHT_GATE = 3.0
"""The pseudo-measurement is applied only while ``|vy|`` exceeds this many
:data:`VY_STRAIGHT_STD_MPS` (ours: a bound, not a measurement at every step, so a healthy
estimate is untouched; it catches the runaway after a bend near the limit, where the
nominal tire's falling curve past its peak and a friction scale driven down let ``vy`` grow
on the straight without a force to stop it: fusion cycle tuning seed 3, 0.17 -> 0.6 rad of
front-left slip angle with the true angle 0.002 rad and Fy about 0)."""
VY_STRAIGHT_AY_MPS2 = 0.5
"""Largest lateral tire-force acceleration [m/s^2] of straight driving (ours: above the IMU
noise and bias, 0.015 g and 0.01 g, and below the 1 m/s^2 a sliding tire carries on ice,
the catalogue's lowest friction, 0.1; a car sliding sideways carries its friction)."""
VY_STRAIGHT_R_RADPS = 0.03
"""Largest measured yaw rate [rad/s] of straight driving (ours: 1.7 deg/s; a bend of the
random cycles at 0.1 g and 30 m/s has 0.033 rad/s)."""
VY_STRAIGHT_DELTA_RAD = 0.01
"""Largest road-wheel angle [rad] of straight driving (ours: 0.57 deg)."""

YAW_STUCK_TOL_RADPS = 0.05
"""A held yaw-rate reading is stuck when it is this far from the rear wheel-speed yaw rate
[rad/s] (ours: 2.9 deg/s, 12 steps of the RAV4's CAN yaw rate; above the wheel-speed yaw
rate's error in free rolling, a few hundredths of a rad/s at 0.3 % wheel-speed noise, and
far below the 0.3-0.6 rad/s of a sine with dwell or a lane change)."""
YAW_STUCK_WHEEL_TAU_S = 0.1
"""Low-pass time constant of the rear wheel-speed yaw rate of the stuck check [s] (ours: on
the comma2k19 minute the raw wheel-speed yaw rate scatters 0.03 rad/s rms about the CAN
yaw rate, with 20-50 ms wheel glitches up to 0.49 rad/s; low-passed at 0.1 s it is within
0.05 rad/s except for runs of at most 3 samples, far from the 25 a verdict needs)."""

WHEEL_FREE_ACCEL_MPS2 = 3.0
"""Largest gap between a wheel's filtered circumferential acceleration and the car's
[m/s^2] for the wheel to count as rolling freely (speed-filter reference, quasi-steady
braked wheel, yaw-rate offset learning; ours: the sample-to-sample difference of a
48-tooth wheel speed has about 2 m/s^2 of noise, a wheel recovering from a lock 20-50)."""
WHEEL_ACCEL_GAIN = 0.3
"""Gain per sample of the first-order filter of each wheel's circumferential acceleration
[1/1] (ours: about 3 samples, against the ~2 m/s^2 of sample-to-sample noise)."""
YAW_BIAS_MAX_RADPS = 1.5 * DEG
"""Bound of the learned yaw-rate gyro offset [rad/s] (ours: 5 sigma of the IMU's 0.3 deg/s
offset, :class:`tirenet.vehicle.sensors.IMUSpec`; a larger gap between the gyro and the
rear wheel-speed yaw rate is the wheels', not the gyro's)."""

REASONS = ("", "nan", "range", "stuck", "jump", "dropout")
# monitor array layout
M_PREV, M_SAME, M_MOVING, M_WBAD, M_LAST, M_COUNT = 0, 15, 30, 45, 49, 64
M_RWF = M_COUNT + 15 * 6    # low-passed rear wheel-speed yaw rate [rad/s] (yaw stuck check)
M_RWN = M_RWF + 1           # samples in a row the yaw rate has disagreed with it
M_SIZE = M_RWN + 1
# scalar state layout (``sc``, and ``ms`` above, are two arrays of ChainState laid out once by
# offsets, each slot named by its constant: about 30 mutable scalars that every kernel of the
# chain reads and updates in place; a named tuple of one-element arrays would hold the same
# values with no gain in safety, the layout being written in one place)
# SC_W0..+3: last wheel speeds [rad/s]; SC_AW0..+3: filtered wheel accelerations [m/s^2]
SC_INIT, SC_YAWB, SC_VYP, SC_VYD, SC_RP, SC_RD, SC_AXK, SC_W0 = range(8)
SC_AW0 = SC_W0 + 4
SC_P0 = SC_AW0 + 4       # last pressure readings [Pa] (wheel force filters' ramp)
SC_NR0 = SC_P0 + 4       # samples each wheel reading has repeated unchanged (no new edge)
SC_TBRK = SC_NR0 + 4     # time since a wheel was last braked [s]
SC_MUEX = SC_TBRK + 1    # the friction scale was excited at this step (1) or not (0)
SC_GL0 = SC_MUEX + 1     # per wheel: 1 if its reading looked like a glitch at this step
SC_ALP = SC_GL0 + 4      # low-passed magnitude of the tire-force acceleration [m/s^2]
SC_APK = SC_ALP + 1      # held peak of what the road has carried, less the sensor margin [m/s^2]
SC_TPK = SC_APK + 1      # time the held peak has been held [s]
SC_NIS = SC_TPK + 1      # low-passed normalised innovation squared of the lateral acceleration
SC_ELA = SC_NIS + 1      # elasticity of the model's lateral acceleration in the friction scale
SC_MUB = SC_ELA + 1      # 1 when the friction scale sits on a bound (floor included) at this step
SC_MUCS = SC_MUB + 1     # friction scale when the slip-angle scale began learning (0: not yet)
N_SC = SC_MUCS + 1
N_OUT = 33


class ChainState(NamedTuple):
    """The chain's filter states and covariances (arrays, updated in place by the kernel).

    ``xs`` (2,) speed [m/s] and accelerometer offset [m/s^2], ``Ps`` (2, 2); ``xw`` (4, 2)
    per wheel spin [rad/s] and force [N], ``Pw`` (4, 2, 2); ``xl`` (3,) yaw rate [rad/s]
    and axle lateral forces [N], ``Pl`` (3, 3); ``xe`` (4,) the EKF's ``vy`` [m/s], ``r``
    [rad/s], friction and slip-angle scales, ``Pe`` (4, 4); ``xroll``, ``xpitch`` (2,)
    angle [rad] and gyro offset [rad/s], ``Proll``, ``Ppitch`` (2, 2); ``xbank`` (1,) [rad],
    ``Pbank`` (1,); ``sc`` (``N_SC``,) the scalar state (``SC_*`` layout); ``ms``
    (``M_SIZE``,) the signal checks' memory (``M_*`` layout, :func:`monitor_step`).
    """

    xs: np.ndarray
    Ps: np.ndarray
    xw: np.ndarray
    Pw: np.ndarray
    xl: np.ndarray
    Pl: np.ndarray
    xe: np.ndarray
    Pe: np.ndarray
    xroll: np.ndarray
    Proll: np.ndarray
    xpitch: np.ndarray
    Ppitch: np.ndarray
    xbank: np.ndarray
    Pbank: np.ndarray
    sc: np.ndarray
    ms: np.ndarray


class ChainModel(NamedTuple):
    """The nominal car and tire the chain knows (read only).

    ``prm`` the car's design data (:class:`~tirenet.estimation.observers.params.CarDesign`,
    :meth:`ObserverParams.design`); ``tires`` the EKF's tire tables
    (:class:`~tirenet.tire.tables.TireModelStack`); ``wheel_x_m``, ``wheel_y_m`` (4,) the
    wheel positions from the CG [m]; ``slip`` the braking slip table
    (:class:`~tirenet.tire.tables.SlipTable`).
    """

    prm: ob.CarDesign
    tires: TireModelStack
    wheel_x_m: np.ndarray
    wheel_y_m: np.ndarray
    slip: SlipTable


class ChainTuning(NamedTuple):
    """The kernel's view of :class:`EstimatorTuning` (floats; the same names and units, the
    tuples split: ``ekf_q`` into ``ekf_q_vy``, ``ekf_q_r``, ``ekf_q_mu``, ``ekf_r_std[1]``
    is ``ekf_r_ay``, ``mu_bounds`` ``mu_lo``, ``mu_hi``, ``cs_bounds`` ``cs_lo``,
    ``cs_hi``), plus the update period ``dt`` [s] and the nominal file's lateral peak
    friction at the mean static load ``mu_file`` [-]. Built by :meth:`of`."""

    accel_noise_mps2: float
    gyro_noise_radps: float
    wheel_sigma_mps: float
    speed_bias_rate: float
    brake_threshold_pa: float
    wheel_q_fx: float
    wheel_r_rel: float
    wheel_r_abs: float
    lat_q_fy: float
    ekf_q_vy: float
    ekf_q_r: float
    ekf_q_mu: float
    ekf_q_cs: float
    ekf_r_ay: float
    mu_lo: float
    mu_hi: float
    cs_lo: float
    cs_hi: float
    cs_rebase_ratio: float
    cs_prior_std: float
    bank_q: float
    yaw_bias_tau_s: float
    stuck_samples: float
    wheel_accel_max: float
    wheel_slope_n: float
    wheel_substeps: float
    wheel_slip_gate: float
    wheel_force_rel: float
    wheel_sum_sigma_mps2: float
    dt: float
    mu_file: float

    @classmethod
    def of(cls, tu: "EstimatorTuning", dt: float, mu_file: float) -> "ChainTuning":
        """The kernel tuning of ``tu`` at the update period ``dt`` [s]."""
        return cls(
            accel_noise_mps2=float(tu.accel_noise_mps2), gyro_noise_radps=float(tu.gyro_noise_radps),
            wheel_sigma_mps=float(tu.wheel_sigma_mps), speed_bias_rate=float(tu.speed_bias_rate),
            brake_threshold_pa=float(tu.brake_threshold_pa), wheel_q_fx=float(tu.wheel_q_fx),
            wheel_r_rel=float(tu.wheel_r_rel), wheel_r_abs=float(tu.wheel_r_abs),
            lat_q_fy=float(tu.lat_q_fy), ekf_q_vy=float(tu.ekf_q[0]), ekf_q_r=float(tu.ekf_q[1]),
            ekf_q_mu=float(tu.ekf_q[2]), ekf_q_cs=float(tu.ekf_q_cs),
            ekf_r_ay=float(tu.ekf_r_std[1]), mu_lo=float(tu.mu_bounds[0]),
            mu_hi=float(tu.mu_bounds[1]), cs_lo=float(tu.cs_bounds[0]),
            cs_hi=float(tu.cs_bounds[1]), cs_rebase_ratio=float(tu.cs_rebase_ratio),
            cs_prior_std=float(tu.cs_prior_std), bank_q=float(tu.bank_q),
            yaw_bias_tau_s=float(tu.yaw_bias_tau_s), stuck_samples=float(tu.stuck_samples),
            wheel_accel_max=float(tu.wheel_accel_max), wheel_slope_n=float(tu.wheel_slope_n),
            wheel_substeps=float(tu.wheel_substeps), wheel_slip_gate=float(tu.wheel_slip_gate),
            wheel_force_rel=float(tu.wheel_force_rel),
            wheel_sum_sigma_mps2=float(tu.wheel_sum_sigma_mps2), dt=float(dt),
            mu_file=float(mu_file))
@njit(cache=True)
def monitor_step(raw, ms, reason, re, v_car, n_stuck, a_max, dt, acc_range, gyro_range,
                 track_rear=1.5):
    """Signal checks (module docstring) in place: ``reason`` (15,) codes of ``REASONS``.

    ``track_rear`` [m] scales the rear wheel-speed yaw rate of the yaw-rate stuck check.
    """
    for i in range(15):
        v = raw[i]
        reason[i] = 0
        if not math.isfinite(v):
            reason[i] = 1
            continue
        if (i < 3 and abs(v) >= gyro_range) or (3 <= i < 6 and abs(v) >= acc_range):
            reason[i] = 2
        prev = ms[M_PREV + i]
        if v == prev:
            ms[M_SAME + i] += 1
        else:
            if math.isfinite(prev):
                ms[M_MOVING + i] = min(ms[M_MOVING + i] + 1, 1000.0)
            ms[M_SAME + i] = 0
        if (i < 10 and i != 2 and ms[M_SAME + i] >= n_stuck and ms[M_MOVING + i] >= 10
                and not (6 <= i < 10 and v == 0.0)):
            reason[i] = 3
    for k in range(4):
        i = 6 + k
        w = raw[i]
        if reason[i] != 0:
            ms[M_WBAD + k] = reason[i]
        else:
            prev = ms[M_PREV + i]
            jump = math.isfinite(prev) and abs(w - prev) * re > a_max * dt
            drop = w == 0.0 and v_car > 3.0 and raw[11 + k] < 0.3e6
            if jump or drop:
                ms[M_WBAD + k] = 5 if w == 0.0 else 4
            elif ms[M_WBAD + k] > 0 and w > 0.0 and abs(w * re - v_car) < 0.3 * v_car + 1.0:
                ms[M_WBAD + k] = 0
        reason[i] = int(ms[M_WBAD + k])
    # yaw rate stuck: held, and away from the rear wheel-speed yaw rate for n_stuck samples
    v = raw[2]
    if (reason[8] == 0 and reason[9] == 0 and math.isfinite(v) and v_car > 3.0
            and raw[8] > 0.0 and raw[9] > 0.0 and raw[13] < 0.3e6 and raw[14] < 0.3e6):
        a = min(dt / YAW_STUCK_WHEEL_TAU_S, 1.0)
        ms[M_RWF] += a * ((raw[9] - raw[8]) * re / track_rear - ms[M_RWF])
        if abs(v - ms[M_RWF]) > YAW_STUCK_TOL_RADPS:
            ms[M_RWN] += 1.0
        else:
            ms[M_RWN] = 0.0
    else:
        ms[M_RWN] = 0.0
    if (reason[2] == 0 and ms[M_SAME + 2] >= n_stuck and ms[M_MOVING + 2] >= 10
            and ms[M_RWN] >= n_stuck):
        reason[2] = 3
    for i in range(15):
        if math.isfinite(raw[i]):
            ms[M_PREV + i] = raw[i]
        if reason[i] != 0:
            ms[M_COUNT + 6 * i + reason[i]] += 1
    return reason


@njit(cache=True)
def _chain_step(raw, td, afs, st, out, reason, car, tun):
    """The whole chain (module docstring), in place: ``st`` a :class:`ChainState`, ``car``
    a :class:`ChainModel`, ``tun`` a :class:`ChainTuning`; ``out`` layout: see ``step``."""
    xs, Ps, xw, Pw, xl, Pl = st.xs, st.Ps, st.xw, st.Pw, st.xl, st.Pl
    xe, Pe, xroll, Proll, xpitch, Ppitch = st.xe, st.Pe, st.xroll, st.Proll, st.xpitch, st.Ppitch
    xbank, Pbank, sc, ms = st.xbank, st.Pbank, st.sc, st.ms
    prm, tires, wx, wy = car.prm, car.tires, car.wheel_x_m, car.wheel_y_m
    stz, stk, stf = car.slip.fz, car.slip.kappa, car.slip.fx
    dt, g = tun.dt, prm.g_mps2
    re = prm.rolling_radius_m
    monitor_step(raw, ms, reason, re, xs[0], tun.stuck_samples, tun.wheel_accel_max, dt, 5.0 * g, 300.0 * DEG,
                 prm.track_rear_m)
    clean = np.empty(15)
    first = sc[SC_INIT] == 0.0
    for i in range(15):
        if reason[i] != 0:
            clean[i] = ms[M_LAST + i] if not first else (raw[i] if math.isfinite(raw[i]) else 0.0)
        else:
            clean[i] = raw[i]
        ms[M_LAST + i] = clean[i]
    wvalid = np.empty(4, dtype=np.bool_)
    w = np.empty(4)
    p = np.empty(4)
    for k in range(4):
        wvalid[k] = reason[6 + k] == 0
        w[k] = clean[6 + k]
        p[k] = max(clean[11 + k], 0.0)
    delta = clean[10] / prm.steering_ratio + afs
    ok_p, ok_q, ok_r = reason[0] == 0, reason[1] == 0, reason[2] == 0
    ok_ax, ok_ay = reason[3] == 0, reason[4] == 0
    fx_m, fy_m = clean[3], clean[4]
    pbrk = tun.brake_threshold_pa
    if first:
        n = 0
        vals = np.zeros(4)
        for k in range(4):
            if wvalid[k]:
                vals[n] = w[k] * re
                n += 1
        xs[0] = _median(vals[:n]) if n > 0 else 0.0
        for k in range(4):
            xw[k, 0] = w[k]
        sc[SC_INIT] = 1.0
    vx = xs[0]
    vy, r_est = xe[0], xe[1]
    # rear-wheel yaw rate (unbraked, undriven): gyro offset learning and fallback
    r_wheel = math.nan
    if (wvalid[2] and wvalid[3] and p[2] < pbrk and p[3] < pbrk and vx > 3.0
            and abs(td[2]) + abs(td[3]) == 0.0):
        r_wheel = (w[3] - w[2]) * re / prm.track_rear_m
    if ok_r:
        # the offset is learned only while both rear wheels roll freely by the speed
        # filter's test (filtered spin accelerations, with this step's reading, within
        # WHEEL_FREE_ACCEL_MPS2 of the car's; no brake within the braking rules' 0.1 s):
        # a rear wheel released by the ESC recovers its spin for a few tenths of a second
        # below the pressure threshold, and its speed difference is not a yaw rate (tuning
        # seed 32, packed snow: 3 rad/s of error, an offset of -0.24 rad/s learned in
        # 0.15 s); bounded to YAW_BIAS_MAX_RADPS
        rear_free = sc[SC_TBRK] >= 0.1 and not first
        for k in (2, 3):
            a_w = sc[SC_AW0 + k] + WHEEL_ACCEL_GAIN * ((w[k] - sc[SC_W0 + k]) * re / dt
                                                        - sc[SC_AW0 + k])
            rear_free = rear_free and abs(a_w - sc[SC_AXK]) < WHEEL_FREE_ACCEL_MPS2
        if math.isfinite(r_wheel) and abs(delta) < 0.2 and rear_free:
            sc[SC_YAWB] += dt / tun.yaw_bias_tau_s * (clean[2] - r_wheel - sc[SC_YAWB])
            sc[SC_YAWB] = min(max(sc[SC_YAWB], -YAW_BIAS_MAX_RADPS), YAW_BIAS_MAX_RADPS)
        r_meas = clean[2] - sc[SC_YAWB]
        r_var = tun.gyro_noise_radps ** 2 * 4.0
    else:
        r_meas = r_wheel
        r_var = 0.03 ** 2
    r_ok = math.isfinite(r_meas)
    # (a) roll and pitch
    kr, kp = prm.roll_gradient, prm.pitch_gradient
    bank = xbank[0]
    sa = tun.accel_noise_mps2
    z_roll = kr * (fy_m - g * math.sin(bank)) / (1.0 + kr * g) if ok_ay else math.nan
    ob.tilt_kf_step(xroll, Proll, clean[0] if ok_p else xroll[1], z_roll, dt, (0.5 * DEG) ** 2,
                    (0.01 * DEG) ** 2, (1.0 * DEG) ** 2 + (kr * sa) ** 2)
    z_pitch = kp * (fx_m - xs[1]) / (1.0 + kp * g) if ok_ax else math.nan
    ob.tilt_kf_step(xpitch, Ppitch, -clean[1] if ok_q else xpitch[1], z_pitch, dt, (0.5 * DEG) ** 2,
                    (0.01 * DEG) ** 2, (1.0 * DEG) ** 2 + (kp * sa) ** 2)
    roll, pitch = xroll[0], xpitch[0]
    # (c) speed
    braking = False
    driven = np.empty(4, dtype=np.bool_)
    for k in range(4):
        if p[k] > pbrk:
            braking = True
        driven[k] = abs(td[k]) > 50.0
    if ok_ax:
        fxc = fx_m - g * math.sin(pitch)
        if braking and not driven.any():
            # braked and undriven, the car cannot gain speed beyond the road slope: a
            # forward reading is a shock / aliasing spike (seen when a wheel locks at
            # walking speed); bound it at 1 m/s^2 above the learned offset
            fxc = min(fxc, xs[1] + 1.0)
        qv = sa * sa * dt * 4.0 + (0.09 * dt if braking else 0.0)
    else:
        fxc = xs[1] + sc[SC_AXK]
        qv = 25.0 * dt
    ob.speed_predict(xs, Ps, fxc, r_est, vy, dt, qv, tun.speed_bias_rate ** 2)
    # wheel speeds brought to the present: a reading is a mean over tooth edges, about
    # wheel_reading_lag old (tens of ms at walking speed); advance it with the car's
    # acceleration of the last step. A reading exactly equal to the last one is the
    # sensor holding its value (no tooth edge since the previous read, as at walking
    # speed where the tooth interval exceeds the read period): it is one read period
    # older per repeat.
    wm = np.empty(4)
    for k in range(4):
        if first or w[k] <= 0.0 or w[k] != sc[SC_W0 + k]:
            sc[SC_NR0 + k] = 0.0
        else:
            sc[SC_NR0 + k] += 1.0
        age = min(ob.wheel_reading_lag(w[k], dt, prm.tooth_angle_rad) + sc[SC_NR0 + k] * dt, 0.2)
        wm[k] = w[k] * re + sc[SC_AXK] * age
    vcg = ob.wheel_to_cg_speed(wm, r_meas if r_ok else r_est, vy, delta, wx, wy)
    # free-rolling reference wheels: unbraked, undriven, and not spinning up or down:
    # the wheel's circumferential acceleration (first-order filtered over ~3 samples,
    # the sample-to-sample difference of the wheel speed has ~2 m/s^2 of noise at
    # 48 teeth) within 3 m/s^2 of the car's. A wheel just released by ABS is still
    # recovering (20-50 m/s^2) and is not a reference yet.
    ref = np.empty(4, dtype=np.bool_)
    for k in range(4):
        if first:
            sc[SC_AW0 + k] = 0.0
        else:
            a_w = (w[k] - sc[SC_W0 + k]) * re / dt
            sc[SC_AW0 + k] += WHEEL_ACCEL_GAIN * (a_w - sc[SC_AW0 + k])
        ref[k] = (wvalid[k] and p[k] <= pbrk and not driven[k] and not first
                  and abs(sc[SC_AW0 + k] - sc[SC_AXK]) < WHEEL_FREE_ACCEL_MPS2)
        sc[SC_W0 + k] = w[k]
    # braked wheels in a quasi-steady state (spin acceleration within 3 m/s^2 of the
    # car's): their force from the spin balance with the *measured* pressure, no filter
    # lag, Fx = (T_drive - gain*p - Iw*a_w/Re)/Re; the least slip the tire file allows
    # for that force at the last step's load bounds the wheel's slip, and the wheel's
    # speed / (1 + bound) the car's speed from below. Wheels spinning up or down: no
    # compensation (their force is not known without lag).
    vbd = np.empty(4)
    varb = np.zeros(4)
    for k in range(4):
        vbd[k] = vcg[k]
        if (p[k] > pbrk and out[11 + k] > 0.0 and not first
                and abs(sc[SC_AW0 + k] - sc[SC_AXK]) < WHEEL_FREE_ACCEL_MPS2):
            gain = prm.brake_gain_front_nm_per_pa if k < 2 else prm.brake_gain_rear_nm_per_pa
            fx_qs = (td[k] - gain * p[k] - prm.wheel_inertia_kgm2 * sc[SC_AW0 + k] / re) / re
            kb = max(ob.braking_slip_bound(fx_qs, out[11 + k], stz, stk, stf), -0.03)
            vbd[k] = vcg[k] / (1.0 + kb)
            varb[k] = (0.3 * kb * vbd[k]) ** 2
    # a wheel reading is a mean over the tooth edges since the last read, up to ~0.1 s
    # old at walking speed (wheel_reading_lag): for that long after the last braked
    # sample a wheel released by ABS can still report its braked spin (while its
    # filtered spin acceleration already looks free-rolling), so the braking rules of the
    # plausibility checks stay on
    sc[SC_TBRK] = 0.0 if (braking or first) else sc[SC_TBRK] + dt
    brk_rules = braking or sc[SC_TBRK] < 0.1
    ob.speed_update_wheels_chain(xs, Ps, vcg, wvalid, ref, brk_rules, tun.wheel_sigma_mps, 2.0, 0.15,
                                 vbd, varb)
    xs[0] = max(xs[0], 0.0)
    vx = xs[0]
    grade = math.asin(min(max(xs[1] / g, -0.5), 0.5))
    # (b) gravity compensation
    ax_kin, ay_kin = ob.gravity_compensate(fx_m, fy_m, grade, bank, pitch, roll, g)
    sc[SC_AXK] = ax_kin
    # the tire forces' accelerations (sum F_body / m): kinematic plus the road's gravity
    # (the estimated grade and bank cancel to first order: what the body axes feel)
    gx_road = g * math.sin(grade)
    gy_road = g * math.cos(grade) * math.sin(bank)
    ax_tire = ax_kin + gx_road
    ay_tire = ay_kin + gy_road
    # (d) loads
    fz = ob.normal_loads(ax_kin, ay_kin if ok_ay else r_est * vx, grade, bank, prm)
    # (e) forces
    # wheel force filters: force dynamics through the slip stiffness (pressure ramped
    # from the last reading) for wheels whose slip (last step's estimate) is within
    # wheel_slip_gate times the dry tire file's peak slip; beyond it (a wheel spinning
    # up under drive torque, or locking under an ESC / brake pressure above what the
    # road carries: the slip runs towards +-1) the force no longer follows the slip:
    # random walk only
    p_prev = np.empty(4)
    slope = np.empty(4)
    k_pk = abs(stk[stk.shape[0] - 1])
    for k in range(4):
        p_prev[k] = p[k] if first else sc[SC_P0 + k]
        sc[SC_P0 + k] = p[k]
        slope[k] = tun.wheel_slope_n if abs(out[25 + k]) < tun.wheel_slip_gate * k_pk else 0.0
    ob.wheel_kf_step(xw, Pw, w, wvalid, p, p_prev, td, ax_kin, vx, fz, dt, prm, tun.wheel_q_fx,
                     tun.wheel_r_rel, tun.wheel_r_abs, slope, tun.wheel_substeps)
    cd, sd = math.cos(delta), math.sin(delta)
    if ok_ax and not first and tun.wheel_force_rel > 0.0:
        # second stage: the wheel forces reconciled with their sum from the
        # accelerometer, sum_k bx_k = m*(ax + g*sin(grade)) + drag + rolling resistance
        # (front bx = Fx*cos - Fy*sin(delta), last step's front Fy). Error model of the
        # wheel filters (per unit load): wheel_force_rel braked, 1 % (ours) rolling freely
        # or driven, 30 % past the slip gate (locked or spun up: unobserved by the spin
        # balance) or with an invalid wheel-speed reading (force only predicted)
        mass = prm.mass_kg
        z = mass * ax_tire + prm.drag_coef_kg_per_m * vx * abs(vx)
        if vx > 0.1:
            z += prm.rolling_resistance * mass * g
        z += sd * (out[19] + out[20])
        csum = np.array([cd, cd, 1.0, 1.0])
        sig = np.empty(4)
        for k in range(4):
            if (slope[k] == 0.0 and tun.wheel_slope_n > 0.0) or not wvalid[k]:
                rel = 0.3
            elif p[k] > pbrk:
                rel = tun.wheel_force_rel
            else:
                rel = 0.01
            sig[k] = rel * max(fz[k], 0.0)
        rsum = (mass * tun.wheel_sum_sigma_mps2) ** 2
        fxr = xw[:, 1].copy()
        ob.reconcile_wheel_forces(fxr, sig, z, rsum, csum)
        for k in range(4):
            xw[k, 1] = fxr[k]
    mz_x = 0.0
    for k in range(4):
        bxk = xw[k, 1] * cd if k < 2 else xw[k, 1]
        mz_x -= wy[k] * bxk
    ob.lateral_kf_step(xl, Pl, r_meas, ay_tire, mz_x, dt, prm, tun.lat_q_fy, r_var, sa * sa,
                       r_ok, ok_ay)
    fyf_b, fyr_b = xl[1], xl[2]
    # (f) sideslip EKF
    omega = xw[:, 0].copy()
    omega_ekf = omega.copy()
    # an unbraked, undriven wheel that is not rolling with the car (its spin
    # acceleration off the car's: not a reference wheel) is a wheel-speed glitch (real
    # CAN data: 20-50 ms front-wheel excursions of up to 1.2 m/s, comma2k19): such a
    # wheel carries no drive or brake force, so the EKF's tire model takes it at zero
    # slip instead of the phantom force the glitch's slip ratio would give (which the
    # friction scale, the only state that can shrink it, was driven to its bound by)
    for k in range(4):
        sc[SC_GL0 + k] = 0.0
    if not first:
        for k in range(4):
            if not ref[k] and p[k] <= pbrk and not driven[k]:
                sc[SC_GL0 + k] = 1.0
                vxw = vx - r_est * wy[k]
                if k < 2:
                    vxw = vxw * cd + (vy + r_est * wx[k]) * sd
                omega_ekf[k] = max(vxw, 0.0) / re
    sc[SC_MUEX] = 0.0
    sc[SC_MUB] = 0.0
    # what the road has carried: the tire-force acceleration's magnitude, low-passed
    # (MU_CARRIED_TAU_S) and less the accelerometer's error margin, held for
    # MU_EXCITATION_HOLD_S; the road's friction is at least that over g, so the friction
    # scale (relative to the nominal file's mu_y at the mean static load) is at least
    # that over g*mu_file (a physical lower bound; sum_k mu(Fz_k)*Fz_k <= mu(mean Fz)*m*g
    # for a friction that falls with load)
    if ok_ax and ok_ay:
        a_mag = math.sqrt(ax_tire * ax_tire + ay_tire * ay_tire)
        sc[SC_ALP] += min(dt / MU_CARRIED_TAU_S, 1.0) * (a_mag - sc[SC_ALP])
    a_car = max(sc[SC_ALP] * (1.0 - MU_CARRIED_SCALE_MARGIN) - MU_CARRIED_MARGIN_G * g, 0.0)
    sc[SC_TPK] += dt
    if a_car >= sc[SC_APK] or sc[SC_TPK] > MU_EXCITATION_HOLD_S:
        sc[SC_APK] = a_car
        sc[SC_TPK] = 0.0
    mu_lo = min(max(tun.mu_lo, sc[SC_APK] / (g * tun.mu_file)), tun.mu_hi)
    if vx > 2.0:
        Q = np.array([tun.ekf_q_vy ** 2, tun.ekf_q_r ** 2, tun.ekf_q_mu ** 2, tun.ekf_q_cs ** 2])
        R = np.array([r_var, tun.ekf_r_ay ** 2])
        # excitation of the friction scale: a one-sigma change of it would move the
        # model's lateral acceleration by more than the measurement's noise. Without it
        # the friction is not observable and is held ("considered": its variance keeps
        # growing, its correlations are cut), so model mismatch (real car vs nominal
        # tire and steering) cannot drive it to a bound through the small sensitivities
        # of straight driving
        ay_m, _, Jm = ob._ekf_jac(xe, vx, delta, omega_ekf, fz, prm, tires)
        exc = abs(Jm[0, 2]) * math.sqrt(max(Pe[2, 2], 0.0)) / tun.ekf_r_ay
        # (diagnostic) the share of the model's lateral force that the friction scale sets,
        # d ln ay / d ln mu: ~0 in the tire's linear range, -> 1 at the limit
        sc[SC_ELA] = abs(Jm[0, 2]) * xe[2] / max(abs(ay_m), MU_IDENT_AY_MIN_MPS2)
        excited = exc > MU_EXCITATION_RATIO or (ok_ay and abs(ay_tire) > MU_EXCITATION_AY_MPS2)
        # the slip-angle (cornering-stiffness) scale, likewise: updated only while a
        # one-sigma change of it moves the model's lateral acceleration by more than the
        # noise (cornering), held otherwise
        cs_exc = abs(Jm[0, 3]) * math.sqrt(max(Pe[3, 3], 0.0)) / tun.ekf_r_ay > MU_EXCITATION_RATIO
        held = (xe[2], xe[3])
        if cs_exc and sc[SC_MUCS] == 0.0:
            sc[SC_MUCS] = xe[2]
        ob.ekf_predict(xe, Pe, vx, delta, omega_ekf, fz, dt, Q, prm, tires, mu_lo, tun.mu_hi,
                       gy_road)
        for i, on in ((2, excited), (3, cs_exc)):
            if not on:
                for j in range(4):
                    if j != i:
                        Pe[i, j] = Pe[j, i] = 0.0
        innov = ob.ekf_update(xe, Pe, r_meas, ay_tire, R, r_ok, ok_ay, vx, delta, omega_ekf, fz,
                              prm, tires, -math.inf, math.inf)[2]
        for i, on in ((2, excited), (3, cs_exc)):
            if not on:
                xe[i] = held[i - 2]
                for j in range(4):
                    if j != i:
                        Pe[i, j] = Pe[j, i] = 0.0
        # straight driving bounds the body slip: no lateral force, no yaw rate, no steer
        # means (for any friction above zero) slip angles near zero, so vy near zero. An
        # estimate outside the bound (VY_STRAIGHT_GATE) takes the pseudo-measurement vy = 0
        # (VY_STRAIGHT_STD_MPS); it is otherwise unobservable there (the tire model's force
        # is flat past its peak and vanishes with a friction scale driven down)
        if (ok_ay and r_ok and abs(ay_tire) < VY_STRAIGHT_AY_MPS2
                and abs(r_meas) < VY_STRAIGHT_R_RADPS and abs(delta) < VY_STRAIGHT_DELTA_RAD
                and abs(xe[0]) > VY_STRAIGHT_GATE * VY_STRAIGHT_STD_MPS):
            s_vy = Pe[0, 0] + VY_STRAIGHT_STD_MPS * VY_STRAIGHT_STD_MPS
            k_vy = Pe[:, 0] / s_vy
            la.correct(xe, Pe, k_vy, Pe[0, :].copy(), 0.0 - xe[0])
            la.symmetrize(Pe, Pe)
        # a slip-angle scale learned while the friction scale was more than 1/cs_rebase_ratio
        # times today's was learned on the wrong curve (the friction's error read as a soft
        # tire): back to the nominal tire's (1) with its prior sigma, correlations cut
        if sc[SC_MUCS] > 0.0 and xe[2] < tun.cs_rebase_ratio * sc[SC_MUCS]:
            xe[3] = 1.0
            for j in range(4):
                Pe[3, j] = Pe[j, 3] = 0.0
            Pe[3, 3] = tun.cs_prior_std * tun.cs_prior_std
            sc[SC_MUCS] = xe[2]
        cs_c = min(max(xe[3], tun.cs_lo), tun.cs_hi)
        if cs_c != xe[3]:
            Pe[3, 3] = max(Pe[3, 3], (cs_c - xe[3]) ** 2)
            xe[3] = cs_c
        # the bounds (the floor included): a state moved onto a bound keeps at least the
        # move as its uncertainty (a clamp is not a measurement: the covariance must not
        # collapse there), and a friction scale on a bound is never valid
        mu_c = min(max(xe[2], mu_lo), tun.mu_hi)
        if mu_c != xe[2]:
            d = mu_c - xe[2]
            Pe[2, 2] = max(Pe[2, 2], d * d)
            xe[2] = mu_c
        if xe[2] <= mu_lo + 1e-9 or xe[2] >= tun.mu_hi - 1e-9:
            sc[SC_MUB] = 1.0
        # consistency: the lateral innovations normalised by their predicted variance,
        # low-passed over MU_NIS_TAU_S (1 for a consistent filter)
        if ok_ay and innov[3] > 0.0:
            nis = innov[1] * innov[1] / innov[3]
            sc[SC_NIS] += min(dt / MU_NIS_TAU_S, 1.0) * (nis - sc[SC_NIS])
        sc[SC_MUEX] = 1.0 if excited else 0.0
    else:
        xe[0] *= 0.9
        xe[1] = r_meas if r_ok else 0.0
    vy, r_est = xe[0], xe[1]
    a = dt / 0.05
    sc[SC_VYD] += a * ((vy - sc[SC_VYP]) / dt - sc[SC_VYD])
    sc[SC_RD] += a * ((r_est - sc[SC_RP]) / dt - sc[SC_RD])
    sc[SC_VYP], sc[SC_RP] = vy, r_est
    # (a) bank, kinematic, gated on quasi-steady motion
    if ok_ay and vx > 3.0:
        ay_k = sc[SC_VYD] + r_est * vx
        z = math.asin(min(max((fy_m - ay_k) / (g * math.cos(grade + pitch)), -0.5), 0.5)) - roll
        rb = (0.02 + 0.5 * abs(sc[SC_VYD]) + 2.0 * abs(sc[SC_RD]) + 2.0 * abs(r_est)) ** 2
        ob.bank_kf_step(xbank, Pbank, z, tun.bank_q * dt, rb)
    # (e) per-wheel lateral forces: each axle's force split by the tire model's shares
    # at the EKF's state (load shares where the axle force is small)
    if vx > 2.0:
        shares = ob.axle_lateral_shares(vy, r_est, xe[2], vx, delta, omega, fz, prm, tires, 0.1,
                                        xe[3])
    else:
        shares = np.empty(4)
        for k in range(4):
            s_ax = fz[0] + fz[1] if k < 2 else fz[2] + fz[3]
            shares[k] = fz[k] / s_ax if s_ax > 0 else 0.5
    for k in range(4):
        by = (fyf_b if k < 2 else fyr_b) * shares[k]
        out[19 + k] = (by - xw[k, 1] * sd) / cd if k < 2 else by
    # (g) slips
    kap, alp = ob.wheel_slips(vx, vy, r_est, delta, omega, prm)
    out[0], out[1], out[2], out[3] = vx, vy, math.atan2(vy, max(vx, 0.1)), r_est
    out[4], out[5], out[6], out[7] = ax_kin, ay_kin, grade, xbank[0]
    out[8], out[9], out[10] = roll, pitch, xe[2]
    for k in range(4):
        out[11 + k] = fz[k]
        out[15 + k] = xw[k, 1]
        out[25 + k] = kap[k]
        out[29 + k] = alp[k]
    out[23], out[24] = fyf_b, fyr_b
    return out


class VehicleStateEstimator:
    """The chained observers (module docstring) at a fixed update period ``dt``.

    Parameters
    ----------
    params : ObserverParams, optional
        The car's design data (default: the two-track simulator's car and tire).
    dt : float
        Update period [s] (0.01: the 10 ms ESC loop).
    mu0 : float
        Initial friction scale of the EKF's tire model (relative to the ``.tir`` file).
    tuning : EstimatorTuning, optional
    """

    def __init__(self, params: ObserverParams | None = None, dt: float = 0.01, *,
                 mu0: float = 1.0, tuning: EstimatorTuning | None = None) -> None:
        if not 0 < dt <= 0.05:
            raise InputError(f"dt must be in (0, 0.05] s, got {dt}")
        self.params = params or ObserverParams()
        self.tuning = tuning or EstimatorTuning()
        if not 0.0 <= self.tuning.cs_rebase_ratio < 1.0:
            raise InputError(f"cs_rebase_ratio must be in [0, 1), got {self.tuning.cs_rebase_ratio!r}")
        self.prm = self.params.design()
        self.re = float(self.prm.rolling_radius_m)
        self.tires = ob.tire_stack(self.params.tir_path)
        self._slip = ob.slip_table(self.params.tir_path)
        from tirenet.tire.tables import load_tire
        m = self.params.planar.vehicle.mass_kg
        self._mu_file = float(load_tire(str(self.params.tir_path)).peak_friction(
            m * float(self.prm.g_mps2) / 4.0, direction="y"))
        self.dt = float(dt)
        self.mu0 = float(mu0)
        #: the nominal file's lateral peak friction at the mean static load [-]: a friction
        #: scale times this is a friction coefficient
        self.mu_file = self._mu_file
        pl = self.params.planar
        self._car = ChainModel(self.prm, self.tires, pl.wheel_x_m, pl.wheel_y_m, self._slip)
        self.reset()

    def reset(self) -> None:
        """Forget everything (the next frame initialises the speed from the wheels)."""
        tu = self.tuning
        self._tun = ChainTuning.of(tu, self.dt, self._mu_file)
        ms = np.zeros(M_SIZE)
        ms[M_PREV:M_PREV + 15] = np.nan
        self._st = ChainState(
            xs=np.zeros(2), Ps=np.diag([1.0, 0.05]),
            xw=np.zeros((4, 2)), Pw=np.tile(np.diag([1.0, 1e6]), (4, 1, 1)),
            xl=np.zeros(3), Pl=np.diag([1e-4, 1e6, 1e6]),
            xe=np.array([0.0, 0.0, self.mu0, 1.0]),                  # (vy, r, mu, cs)
            Pe=np.diag([0.05, 1e-4, 0.05, tu.cs_prior_std ** 2]),
            xroll=np.zeros(2), Proll=np.diag([1e-4, 1e-5]),
            xpitch=np.zeros(2), Ppitch=np.diag([1e-4, 1e-5]),
            xbank=np.zeros(1), Pbank=np.array([(2 * DEG) ** 2]),
            sc=np.zeros(N_SC), ms=ms)
        self._raw = np.zeros(15)
        self._zero4 = np.zeros(4)
        self._out = np.zeros(N_OUT)
        self._reason = np.zeros(15, dtype=np.int64)
        self.n_steps = 0
        self._t_excited = -math.inf

    # ------------------------------------------------------------------------------------
    def step(self, f: SensorFrame) -> StateEstimate:
        """One update from one frame of readings (validated, see the module docstring)."""
        raw = self._raw
        raw[0:3] = f.gyro_radps
        raw[3:6] = f.accel_mps2
        raw[6:10] = f.wheel_speed_radps
        raw[10] = f.steering_wheel_rad
        raw[11:15] = f.pressure_pa
        td = self._zero4 if f.drive_torque_nm is None else np.asarray(f.drive_torque_nm, float)
        out, reason = self._out, self._reason
        afs = float(f.afs_rad)
        if not math.isfinite(afs):
            raise InputError(f"afs_rad must be finite, got {f.afs_rad!r}")
        _chain_step(raw, td, afs, self._st, out, reason, self._car, self._tun)
        faults = {}
        if reason.any():
            for i in np.nonzero(reason)[0]:
                faults[CHANNELS[i]] = REASONS[reason[i]]
        self.n_steps += 1
        # the EKF's variance plus the nominal tire's model error: a friction identified
        # through the nominal tire's curve on another tire is off by about
        # MU_MODEL_REL_STD of itself whatever the data
        mu_std = math.sqrt(max(float(self._st.Pe[2, 2]), 0.0)
                           + (MU_MODEL_REL_STD * float(out[10])) ** 2)
        t_now = self.n_steps * self.dt
        if self._st.sc[SC_MUEX] > 0.0:
            self._t_excited = t_now
        sc = self._st.sc
        mu_valid = (t_now - self._t_excited <= MU_EXCITATION_HOLD_S
                    and mu_std < MU_VALID_REL_STD * float(out[10])
                    and sc[SC_MUB] == 0.0 and sc[SC_NIS] < MU_NIS_MAX)
        return StateEstimate(
            speed_mps=out[0], vy_mps=out[1], sideslip_rad=out[2], yaw_rate_radps=out[3],
            ax_mps2=out[4], ay_mps2=out[5], grade_rad=out[6], bank_rad=out[7], roll_rad=out[8],
            pitch_rad=out[9], mu_scale=out[10], fz_n=out[11:15].copy(), fx_n=out[15:19].copy(),
            fy_n=out[19:23].copy(), fy_axle_n=out[23:25].copy(), slip_ratio=out[25:29].copy(),
            slip_angle_rad=out[29:33].copy(), wheel_valid=reason[6:10] == 0, faults=faults,
            mu_scale_std=mu_std, mu_scale_valid=bool(mu_valid),
            wheel_glitch=sc[SC_GL0:SC_GL0 + 4] > 0.0,
            stiffness_scale=float(self._st.xe[3]),
            carried_g=float(sc[SC_APK]) / float(self.prm.g_mps2))

    def speed_measurement_update(self, speed_mps: float, sigma_mps: float) -> None:
        """Correct the speed filter with a direct speed measurement (e.g. GNSS).

        Parameters
        ----------
        speed_mps : float
            Measured longitudinal speed [m/s], brought to the present by the caller
            (a delayed fix: add the estimator's own speed change since the fix time).
        sigma_mps : float
            Its one-sigma error [m/s], > 0.
        """
        if not (math.isfinite(speed_mps) and speed_mps >= 0.0):
            raise InputError(f"speed_mps must be finite and >= 0, got {speed_mps!r}")
        if not (math.isfinite(sigma_mps) and sigma_mps > 0.0):
            raise InputError(f"sigma_mps must be finite and > 0, got {sigma_mps!r}")
        ob.speed_update(self._st.xs, self._st.Ps, float(speed_mps), float(sigma_mps) ** 2)

    @property
    def fault_counts(self) -> dict:
        """Samples flagged per ``channel:reason`` since :meth:`reset`."""
        c = self._st.ms[M_COUNT:M_COUNT + 15 * 6].reshape(15, 6)
        return {f"{CHANNELS[i]}:{REASONS[j]}": int(c[i, j]) for i in range(15) for j in range(1, 6)
                if c[i, j] > 0}

    @property
    def state(self) -> dict:
        """The filters' states and covariances (views)."""
        st = self._st
        return {"speed": (st.xs, st.Ps), "wheels": (st.xw, st.Pw), "lateral": (st.xl, st.Pl),
                "ekf": (st.xe, st.Pe), "roll": (st.xroll, st.Proll),
                "pitch": (st.xpitch, st.Ppitch), "bank": (st.xbank, st.Pbank),
                "scalars": st.sc}
