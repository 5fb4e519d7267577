"""Electronic stability control environment ``tirenet/ESC-v0``: FMVSS 126 sine with dwell and
the ISO 3888-2 obstacle-avoidance lane change."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from tirenet.control.esc import ESCMeasurements, nominal_reference, nominal_rolling_radius
from tirenet.friction_info import FRICTION_MODES
from tirenet.truth import Truth, scoring
from tirenet.tire.surfaces import SURFACES, get_surface
from tirenet.vehicle.driver import (BodyFootprint, CourseMonitor, DriverParams, ISO3888Course,
                                    PreviewDriver)
from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.vehicle.protocols import (A_TARGET_G, A_UTILISATION, LAT_DISP_FROM_FACTOR,  # noqa: F401
                                       LAT_DISP_MIN_M, LAT_DISP_T_S, RAMP_RATE_DPS, STEER_START_S,
                                       SWD_DWELL_S, SWD_FREQ_HZ, TAIL_S, YRR_1_0_MAX, YRR_1_75_MAX,
                                       SteeringAmplitude, find_steering_amplitude,
                                       fmvss126_criteria, sine_with_dwell_angle)
from tirenet.vehicle.plants import NOMINAL_TIRE, Plant, draw_plant
from tirenet.vehicle.sensors import RAV4_STEERING_LSB_RAD, CarSensorSuite, IMUSpec, quantise
from tirenet.vehicle.two_track import PlanarParams, TwoTrackVehicle

from envs._config import check_number, check_plant
from tirenet.errors import ConfigError, InputError

if TYPE_CHECKING:
    from tirenet.estimation.vehicle_state import VehicleStateEstimator

__all__ = [
    "ESCEnv",
    "SineWithDwellEnv",
    "LaneChangeEnv",
    "FRICTION_MODES",
    "MANOEUVRES",
    "SteeringAmplitude",
    "find_steering_amplitude",
    "sine_with_dwell_angle",
    "fmvss126_criteria",
    "run_esc_episode",
]

MANOEUVRES = ("sine_with_dwell", "iso3888_2")
SENSOR_MODELS = ("ideal", "production")


# ISO 3888-2 lane change (ours: run-up, limits)
LC_RUN_UP_M = 10.0            # front bumper this far before the entry gate at reset
LC_OFF_COURSE_M = 5.0         # |y - centreline| beyond this (outside the 6 m wide course)
LC_TIME_FACTOR = 2.0          # time limit: this x the time to clear the course at v0, + 1 s
CRUISE_GAIN_NM_PER_MPS = 4000.0   # run-up speed hold on the front wheels (ideal cruise)
DRIVER_DT_S = 0.005           # driver update period (held between updates; << its 0.1 s lag)

# termination limits (the observation bounds are built from them, cartpole style)
BETA_LIMIT_RAD = math.radians(45.0)   # spun out
YAW_RATE_LIMIT_RADPS = 2.0
_ACCEL_RANGE_G = 2.0
_SPEED_RANGE = 1.5
_MU_RANGE = 2.5


class ESCEnv(gym.Env):
    """FMVSS 126 sine with dwell or ISO 3888-2 lane change of a car with stability control.

    ## Description

    A planar two-track car (:class:`tirenet.vehicle.two_track.TwoTrackVehicle`:
    1500 kg, Iz 2873 kg m^2, tracks 1.5 m, steering ratio 16, quasi-static load
    transfer, four wheel-spin states, combined-slip Magic Formula 6.1 tires from the
    sample ``.tir`` file scaled by the surface's friction, per-wheel brake hydraulics)
    coasts at ``speed_kmh`` (80 km/h) on one catalogue surface. After ``0.5 s`` of
    straight running a robot driver steers the FMVSS 126 **sine with dwell**: 0.7 Hz,
    amplitude ``amplitude_factor*A`` (first lobe to the left, or to the right with
    ``first_lobe="right"``: FMVSS 126 S7.9 runs both series), 500 ms dwell at the
    second peak. ``A`` is found once per surface and car by the **slowly increasing
    steer** (13.5 deg/s) as the steering-wheel angle at 0.3 g lateral acceleration; on
    surfaces where 0.3 g is more than a third of the maximum lateral acceleration (packed
    snow, ice) A is defined at a third of that maximum instead (see
    :func:`find_steering_amplitude`). The agent is the ESC: it adds a front steering
    correction and sets the four wheel brake pressures. Physics at 1 kHz, control at
    100 Hz (``substeps`` = 10).

    With ``manoeuvre="iso3888_2"`` the car drives the **ISO 3888-2:2011 obstacle-avoidance
    course** instead (:class:`tirenet.vehicle.driver.ISO3888Course`: 12 m entry lane
    ``1.1*w + 0.25`` wide, 13.5 m open, 11 m side lane ``w + 1`` wide 1 m to the left of
    the entry lane, 12.5 m open, 12 m exit lane ``max(1.3*w + 0.25, 3)`` wide, ``w`` the
    car's width, 1.80 m by default: :class:`~tirenet.vehicle.driver.BodyFootprint`). It
    starts with its front bumper 10 m before the entry gate at ``speed_kmh``, held by an
    ideal cruise control until the front bumper reaches the gate; then the accelerator is
    released (the car coasts), as the standard prescribes. The steering is a closed-loop
    driver (:class:`~tirenet.vehicle.driver.PreviewDriver`: single-point preview of the
    course's centreline, 0.1 s reaction delay, 0.1 s neuromuscular lag, 720 deg/s rate
    limit, 450 deg angle limit) updated every 5 ms; the agent's steering
    correction and wheel brakes act on top of it (the driver reacts to what they do).
    A cone hit is a crossing of one of the six cone lines (left/right limits of the
    entry, side and exit lanes) by the body rectangle; ``speed_kmh`` is the entry speed
    (the standard's test speed is 80 km/h on dry asphalt; lower ones find the highest
    passing speed, e.g. on packed snow).

    ## Action Space

    ``Box(-1, 1, (5,), float32)``: ``a[0]*afs_max`` is the road-wheel steering
    correction (``afs_max`` = 5 deg) added to the driver's ``delta_sw/16``;
    ``a[1:5]`` the brake pressure commands of FL, FR, RL, RR, ``p = (a + 1)/2*p_max``
    (``p_max`` = 16 MPa). "No ESC" is ``[0, -1, -1, -1, -1]``. Actions outside [-1, 1]
    raise ValueError.

    ## Observation Space

    ``Box(float32, (17,))``, measurable signals in SI units:

    | idx  | observation                                       | min        | max       |
    |------|---------------------------------------------------|------------|-----------|
    | 0    | yaw rate [rad/s]                                  | -4         | 4         |
    | 1    | lateral acceleration [m/s^2]                      | -2 g       | 2 g       |
    | 2    | steering-wheel angle [rad]                        | -2*amp     | 2*amp     |
    | 3    | vehicle-speed signal [m/s]                        | 0          | 1.5*v0    |
    | 4-7  | wheel speeds ``omega*Re`` FL, FR, RL, RR [m/s]     | 0          | 1.5*v0    |
    | 8-11 | brake pressures FL, FR, RL, RR [Pa]               | 0          | p_max     |
    | 12   | friction information ``mu`` [-]                   | 0          | 2.5       |
    | 13   | manoeuvre time / episode length, or course progress [-] | 0    | 1         |
    | 14-16| one-hot friction mode (none, oracle, estimated)   | 0          | 1         |

    Index 13 is ``step / n_steps`` for the sine with dwell and, for ``iso3888_2``, the
    course progress: the CG's distance from the entry gate over the course length (61 m),
    clipped to [0, 1]. Index 2 is bounded by twice the steering amplitude (sine with
    dwell) or by the driver's angle limit (450 deg, lane change).

    The yaw-rate bound is twice the termination limit (cartpole style); the others are
    sensor ranges, at which the signals saturate. Noise (Gaussian, ``np_random``): yaw
    rate ``yaw_rate_noise_radps``, lateral acceleration ``accel_noise_mps2``, vehicle
    speed ``speed_noise_mps`` (the speed signal is the true speed plus noise: a
    stand-in for a state observer).

    Friction information (``friction_info``): ``"none"``: ``assumed_mu`` (0.8);
    ``"oracle"``: the tire's true lateral peak friction on the surface at the static
    mean tire load, ``MagicFormula.peak_friction(m*g/4, direction="y")`` with the
    catalogue scaling; ``"estimated"``: the friction adapted by the sideslip EKF of
    :class:`~tirenet.estimation.VehicleStateEstimator` from production-grade sensor
    models (IMU, 48-tooth wheel speeds, steering, pressures), which also gives the
    speed, yaw-rate, lateral-acceleration and wheel-speed signals of the observation.

    ## Rewards

    Per step ``-((r - r_ref)/0.1)^2 - w_beta*max(0, |beta|/beta_max - 1)^2
    - w_u*((delta_c/afs_max)^2 + mean((p/p_max)^2))`` with ``r_ref`` and
    ``beta_max = atan(0.02*mu*g)`` from :class:`tirenet.control.esc.ReferenceModel`
    at the surface's oracle friction, ``w_beta`` = 1, ``w_u`` = 0.01 (options
    ``sideslip_weight``, ``effort_weight``); ``beta`` is the true body sideslip.
    ``r_ref`` follows the driver's steering-wheel angle in both manoeuvres. For
    ``iso3888_2`` each newly hit cone line costs a further ``cone_penalty`` (10).

    ## Starting State

    Straight running at ``speed_kmh``, wheels rolling, no brake pressure, at the origin
    heading along x (``iso3888_2``: on the entry lane's centre line, front bumper 10 m
    before the entry gate). ``reset(seed=...)`` seeds ``np_random`` (all sensor noise;
    the driver and the physics are deterministic).

    ## Episode End

    Terminated when the car spins out (``|beta| > 45 deg`` or ``|r| > 2 rad/s``);
    truncated 2 s after the completion of steer (1.75 s is needed for the criteria):
    ``0.5 + 1/0.7 + 0.5 + 2.0`` = 4.43 s, 443 steps.

    ``iso3888_2``: terminated when the whole car is past the exit gate (rear bumper beyond
    61 m), when it spins out (as above) or when its CG is more than 5 m from the
    centreline (off the road); truncated at ``2*(10 + 61 + length)/v0 + 1`` s (a car
    braked to a stop).

    ## Arguments

    ``ESCEnv(surface="dry_asphalt", manoeuvre="sine_with_dwell", amplitude_factor=6.5,
    speed_kmh=80.0, friction_info="none", assumed_mu=0.8, steering_amplitude_deg=None,
    afs_max_deg=5.0, yaw_rate_noise_radps=0.002, accel_noise_mps2=0.05,
    speed_noise_mps=0.05, sideslip_weight=1.0, effort_weight=0.01, substeps=10,
    physics_dt=1e-3, vehicle=None, tir_path=None, footprint=None, driver=None,
    cone_penalty=10.0, first_lobe="left", plant=None, sensors="ideal")``; see
    :meth:`default_config`.
    ``plant``: None (the exact model, today's episodes bit for bit), ``"population"`` (a
    plant of :mod:`tirenet.vehicle.plants` drawn from ``np_random`` at every reset) or a
    :class:`~tirenet.vehicle.plants.Plant`. ``vehicle`` and ``tir_path`` are then the
    *nominal* car and tire: the ESC's reference model (:attr:`reference`), the state
    estimator, the wheel-speed scaling (:attr:`nominal_rolling_radius_m`) and the
    friction-scale conversion use them, never the plant. A is found on the car driven (the
    FMVSS 126 slowly increasing steer is run on the vehicle under test); with
    ``"population"`` the observation bound of index 2 stays that of the exact model's A.
    The simulated car and its truth (``plant``, ``params``, ``mu_peak``, rolling radius)
    are in :attr:`truth` (:class:`tirenet.truth.Truth`): :attr:`vehicle` and
    :attr:`mu_true` read it and raise outside :func:`tirenet.truth.scoring`; rewards,
    termination and ``info`` are computed inside it.
    ``sensors``: ``"ideal"`` (default, as before) or ``"production"``: yaw rate, lateral
    acceleration and steering angle quantised as the Toyota RAV4 reports them on CAN
    (0.244 deg/s, 0.03589 m/s^2, 0.1 deg; :mod:`tirenet.vehicle.sensors`), in both the
    noisy-truth and the ``"estimated"`` sensor paths.
    ``first_lobe`` (sine with dwell): ``"left"`` (counter-clockwise first, default) or
    ``"right"``; the criteria are evaluated toward the first lobe either way.
    ``steering_amplitude_deg`` None finds A on ``surface``; a number sets A [deg].
    ``amplitude_factor`` in (0, 6.5]; FMVSS uses 1.5 to 6.5 in 0.5 steps (amplitudes
    above 270 deg raise). ``manoeuvre``: ``"sine_with_dwell"`` (default) or
    ``"iso3888_2"``; anything else raises ValueError. Lane-change options (ignored by
    the sine with dwell): ``footprint`` (a
    :class:`~tirenet.vehicle.driver.BodyFootprint`, None: 1.80 x 4.70 m), ``driver``
    (:class:`~tirenet.vehicle.driver.DriverParams`, None: the defaults),
    ``cone_penalty`` (>= 0). ``amplitude_factor`` and ``steering_amplitude_deg`` are
    validated but unused by ``iso3888_2``; ``speed_kmh`` must be in (0, 200].

    ## info

    Every step: ``time_s``, ``steering_wheel_rad``, ``afs_rad`` (applied correction),
    ``r_ref_radps``, ``beta_rad`` (true), ``ay_mps2``, ``y_m`` (lateral position),
    ``speed_mps``, ``surface``, ``mu_info``, ``A_deg``, ``amplitude_deg``,
    ``A_target_g``. At the end of the episode ``fmvss126``: the dict of
    :func:`fmvss126_criteria` plus ``spun`` (terminated by spin-out), and ``trace``:
    ``t_s``, ``yaw_rate_radps``, ``steering_wheel_rad``, ``y_m`` lists at 100 Hz.

    ``iso3888_2``: ``A_deg``, ``amplitude_deg``, ``A_target_g`` are None; every step adds
    ``x_course_m`` (CG from the entry gate), ``course_progress``, ``cone_hits`` (so far)
    and ``deviation_m`` (CG from the centreline, left positive). At the end,
    ``iso3888_2`` (instead of ``fmvss126``): ``cone_hits`` (cone lines crossed, 0..6),
    ``cone_lines_hit`` (e.g. ``"3 left"``), ``max_penetration_m`` (deepest crossing),
    ``passed`` (reached the end, no cone hit, no spin, not off course), ``finished``,
    ``max_deviation_m`` (largest |CG - centreline| on the course), ``entry_speed_kmh``,
    ``exit_speed_kmh`` (front bumper at the exit gate; None if not reached),
    ``max_abs_beta_deg``, ``spun``, ``off_course``, ``timed_out``, ``course_progress``;
    ``trace`` adds ``x_m`` (course frame), ``psi_rad``, ``speed_mps``.
    """

    metadata = {"render_modes": []}

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """The default options."""
        return {
            "surface": "dry_asphalt",
            "manoeuvre": cls.MANOEUVRE or "sine_with_dwell",
            "amplitude_factor": 6.5,
            "speed_kmh": 80.0,
            "friction_info": "none",
            "assumed_mu": 0.8,
            "steering_amplitude_deg": None,
            "afs_max_deg": 5.0,
            "yaw_rate_noise_radps": 0.002,
            "accel_noise_mps2": 0.05,
            "speed_noise_mps": 0.05,
            "sideslip_weight": 1.0,
            "effort_weight": 0.01,
            "substeps": 10,
            "physics_dt": 1e-3,
            "vehicle": None,
            "tir_path": None,
            "footprint": None,
            "driver": None,
            "cone_penalty": 10.0,
            "first_lobe": "left",
            "plant": None,
            "sensors": "ideal",
        }

    MANOEUVRE: str | None = None
    """The manoeuvre of a subclass (None on the factory class itself)."""
    lane_change: bool = False
    """True for the ISO 3888-2 lane change (kept for scripts that read it)."""
    # set by each manoeuvre's _setup_manoeuvre
    n_steps: int
    _sw_bound: float
    a_deg: float | None
    a_target_g: float | None
    amplitude_deg: float | None
    amplitude_rad: float | None

    def __new__(cls, **options: Any):
        # ESCEnv(...) (and gymnasium.make("tirenet/ESC-v0", ...)) is a factory: the
        # ``manoeuvre`` option picks the subclass, one class per manoeuvre
        if cls is ESCEnv:
            m = options.get("manoeuvre", "sine_with_dwell")
            if m not in _MANOEUVRE_CLASSES:
                raise ConfigError(f"manoeuvre must be one of {MANOEUVRES}, got {m!r}")
            cls = _MANOEUVRE_CLASSES[m]
        return super().__new__(cls)

    def __init__(self, **options: Any) -> None:
        cfg = self.default_config()
        unknown = set(options) - set(cfg)
        if unknown:
            raise ConfigError(f"unknown ESCEnv option(s) {sorted(unknown)}; known: {sorted(cfg)}")
        cfg.update(options)
        self.config = cfg
        if cfg["surface"] not in SURFACES:
            raise ConfigError(f"unknown surface {cfg['surface']!r}; known: {', '.join(SURFACES)}")
        if cfg["manoeuvre"] not in MANOEUVRES:
            raise ConfigError(f"manoeuvre must be one of {MANOEUVRES}, got {cfg['manoeuvre']!r}")
        if cfg["manoeuvre"] != self.MANOEUVRE:
            raise ConfigError(f"{type(self).__name__} drives {self.MANOEUVRE!r}, got manoeuvre="
                             f"{cfg['manoeuvre']!r} (ESCEnv(manoeuvre=...) picks the class)")
        if cfg["friction_info"] not in FRICTION_MODES:
            raise ConfigError(f"friction_info must be one of {FRICTION_MODES}, "
                             f"got {cfg['friction_info']!r}")
        if cfg["first_lobe"] not in ("left", "right"):
            raise ConfigError(f"first_lobe must be 'left' or 'right', got {cfg['first_lobe']!r}")
        self.first_lobe_sign = 1.0 if cfg["first_lobe"] == "left" else -1.0
        af = cfg["amplitude_factor"]
        if not (isinstance(af, (int, float)) and 0.0 < af <= 6.5):
            raise ConfigError(f"amplitude_factor must be a number in (0, 6.5], got {af!r}")
        for key in ("speed_kmh", "assumed_mu", "afs_max_deg"):
            if not (isinstance(cfg[key], (int, float)) and cfg[key] > 0):
                raise ConfigError(f"{key} must be a positive number, got {cfg[key]!r}")
        if cfg["speed_kmh"] > 200:
            raise ConfigError(f"speed_kmh must be <= 200, got {cfg['speed_kmh']}")
        for key in ("yaw_rate_noise_radps", "accel_noise_mps2", "speed_noise_mps",
                    "sideslip_weight", "effort_weight", "cone_penalty"):
            if not (isinstance(cfg[key], (int, float)) and cfg[key] >= 0):
                raise ConfigError(f"{key} must be a number >= 0, got {cfg[key]!r}")
        if not (isinstance(cfg["substeps"], int) and cfg["substeps"] >= 1):
            raise ConfigError(f"substeps must be an int >= 1, got {cfg['substeps']!r}")
        if cfg["vehicle"] is not None and not isinstance(cfg["vehicle"], PlanarParams):
            raise ConfigError("vehicle must be a PlanarParams or None")
        if cfg["steering_amplitude_deg"] is not None and not (
                isinstance(cfg["steering_amplitude_deg"], (int, float))
                and cfg["steering_amplitude_deg"] > 0):
            raise ConfigError("steering_amplitude_deg must be a positive number or None")
        if cfg["footprint"] is not None and not isinstance(cfg["footprint"], BodyFootprint):
            raise ConfigError("footprint must be a tirenet.vehicle.driver.BodyFootprint or None")
        if cfg["driver"] is not None and not isinstance(cfg["driver"], DriverParams):
            raise ConfigError("driver must be a tirenet.vehicle.driver.DriverParams or None")
        # every number finite and in range (NaN / inf would give NaN rewards or infos)
        check_number("ESCEnv", "assumed_mu", cfg["assumed_mu"], lo=0.0, lo_open=True, hi=_MU_RANGE)
        check_number("ESCEnv", "afs_max_deg", cfg["afs_max_deg"], lo=0.0, lo_open=True, hi=90.0)
        for key in ("yaw_rate_noise_radps", "accel_noise_mps2", "speed_noise_mps",
                    "sideslip_weight", "effort_weight", "cone_penalty"):
            check_number("ESCEnv", key, cfg[key], lo=0.0)
        check_number("ESCEnv", "physics_dt", cfg["physics_dt"], lo=0.0, lo_open=True, hi=0.1)
        check_number("ESCEnv", "steering_amplitude_deg", cfg["steering_amplitude_deg"], lo=0.0,
                     lo_open=True, hi=720.0, none_ok=True)

        plant = cfg["plant"]
        check_plant(plant)
        if cfg["sensors"] not in SENSOR_MODELS:
            raise ConfigError(f"sensors must be one of {SENSOR_MODELS}, got {cfg['sensors']!r}")

        self.surface = get_surface(cfg["surface"])
        # the car's own description (what its ESC and estimators are calibrated with): the
        # nominal car and tire, never the simulated plant (design.md, "Truth, plants and seeds")
        self.params = cfg["vehicle"] if cfg["vehicle"] is not None else PlanarParams()
        self.nominal_tir_path = str(cfg["tir_path"]) if cfg["tir_path"] is not None else NOMINAL_TIRE
        self.reference = nominal_reference(self.params, self.nominal_tir_path)
        self.nominal_rolling_radius_m = nominal_rolling_radius(self.params, self.nominal_tir_path)
        cf, cr = self.reference.c_front_npr, self.reference.c_rear_npr
        self.dt_control = cfg["substeps"] * cfg["physics_dt"]
        self.v0 = cfg["speed_kmh"] / 3.6
        self.afs_max_rad = math.radians(cfg["afs_max_deg"])
        self.truth = Truth("ESCEnv")
        self._production = cfg["sensors"] == "production"
        # the first plant: the exact model (None), the fixed one, or (population) the exact
        # model until the first reset draws one; validates physics_dt
        self._set_plant(plant if isinstance(plant, Plant) else None)
        self._setup_manoeuvre(cf, cr)
        self.p_max = self._sim.p_max_pa
        self._vse: VehicleStateEstimator | None = None
        if cfg["friction_info"] == "estimated":
            from tirenet.estimation.observers import ObserverParams
            from tirenet.estimation.vehicle_state import VehicleStateEstimator

            self._vse = VehicleStateEstimator(
                ObserverParams(self.params, self.nominal_tir_path, self.nominal_rolling_radius_m),
                dt=self.dt_control)
            # the estimator's friction is a scale on the nominal tire file's own:
            # mu = scale * mu_y(nominal file) at the nominal mean load (the estimator's)
            self._mu_y_file = self._vse.mu_file
        self.mu_info = float(cfg["assumed_mu"])
        if cfg["friction_info"] == "oracle":
            self.mu_info = self._mu_oracle
        self._mode_onehot = np.zeros(3)
        self._mode_onehot[FRICTION_MODES.index(cfg["friction_info"])] = 1.0

        vmax = _SPEED_RANGE * self.v0
        amax = _ACCEL_RANGE_G * G_MPS2
        swmax = self._sw_bound
        rmax = 2.0 * YAW_RATE_LIMIT_RADPS
        lo = np.array([-rmax, -amax, -swmax, 0.0] + [0.0] * 4 + [0.0] * 4 + [0.0, 0.0] + [0.0] * 3)
        hi = np.array([rmax, amax, swmax, vmax] + [vmax] * 4 + [self.p_max] * 4
                      + [_MU_RANGE, 1.0] + [1.0] * 3)
        self._obs_lo, self._obs_hi = lo, hi
        self.observation_space = spaces.Box(lo.astype(np.float32), hi.astype(np.float32),
                                            dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (5,), dtype=np.float32)
        self._k = 0
        self._done = True

    # ------------------------------------------------------------------------------------
    @property
    def vehicle(self) -> TwoTrackVehicle:
        """The simulated car (truth: its ``params``, tire and state are the plant's); readable
        inside :func:`tirenet.truth.scoring` only."""
        return cast(TwoTrackVehicle, self.truth.vehicle)

    @property
    def mu_true(self) -> float:
        """The plant's lateral peak friction on the surface at its static mean load [-]
        (truth; inside :func:`tirenet.truth.scoring` only)."""
        return float(self.truth.mu_peak)

    def _set_plant(self, plant: Plant | None) -> None:
        """Build the simulator of ``plant`` (None: the exact model) and its truth record."""
        cfg = self.config
        if plant is None:
            sim = TwoTrackVehicle(cfg["vehicle"], self.surface, cfg["tir_path"], dt=cfg["physics_dt"])
        else:
            # the plant perturbs the nominal car and brings its own tire
            sim = TwoTrackVehicle(cfg["vehicle"], self.surface, None, dt=cfg["physics_dt"], plant=plant)
        self._sim = sim
        self._plant = plant
        fz_mean = sim.params.vehicle.mass_kg * G_MPS2 / 4.0
        mu = float(sim.tire.peak_friction(fz_mean, direction="y", mu_scale=self.surface.mf_mu_scale))
        # the oracle is told the truth by definition (friction_info="oracle" only)
        self._mu_oracle = mu
        self.truth.update(vehicle=sim, plant=sim.plant, params=sim.params, mu_peak=mu,
                          rolling_radius_m=sim.rolling_radius_m, tir_path=sim.tir_path)

    def _plant_changed(self) -> None:
        """Plant-dependent parts of the manoeuvre after a new plant (subclasses)."""

    def _setup_manoeuvre(self, cf: float, cr: float) -> None:
        """Manoeuvre set-up (subclasses): amplitudes or course, ``n_steps``, ``_sw_bound``."""
        raise NotImplementedError

    def _steer(self, t: float) -> float:
        """The driver's steering-wheel angle [rad] at time ``t`` (subclasses)."""
        raise NotImplementedError

    def measurements(self) -> ESCMeasurements:
        """The noisy sensor signals of the current state (draws from ``np_random``).

        With ``friction_info="estimated"`` the sensors are the production-grade models of
        :mod:`tirenet.vehicle.sensors` and the speed and friction come from
        :class:`~tirenet.estimation.VehicleStateEstimator` (its sideslip EKF adapts the
        friction); call it once per control step (a wheel-speed read consumes the
        period's tooth edges).
        """
        c = self.config
        v = self._sim
        rng = self.np_random
        if self._vse is not None:
            return self._estimated_measurements()
        r = v.yaw_rate_radps + c["yaw_rate_noise_radps"] * rng.standard_normal()
        ay = v.ay_mps2 + c["accel_noise_mps2"] * rng.standard_normal()
        sw = self._steer(v.t_s)
        if self._production:
            r = float(quantise(r, IMUSpec.production_can().yaw_rate_lsb_radps))
            ay = float(quantise(ay, IMUSpec.production_can().accel_lsb_mps2))
            sw = float(quantise(sw, RAV4_STEERING_LSB_RAD))
        return ESCMeasurements(
            yaw_rate_radps=r,
            ay_mps2=ay,
            steering_wheel_rad=sw,
            speed_mps=max(0.0, v.vx_mps + c["speed_noise_mps"] * rng.standard_normal()),
            # the car scales its wheel speeds with its nominal rolling radius
            wheel_speeds_mps=v.omega_radps * self.nominal_rolling_radius_m,
            pressures_pa=v.pressure_pa.copy(),
            mu=self.mu_info,
        )

    def _estimated_measurements(self) -> ESCMeasurements:
        v = self._sim
        frame = self._sensors.frame(v, self._steer(v.t_s), self.dt_control,
                                    afs_rad=self._afs_applied)
        e = cast("VehicleStateEstimator", self._vse).step(frame)  # called only with an estimator
        self.mu_info = float(e.mu_scale) * self._mu_y_file
        return ESCMeasurements(
            yaw_rate_radps=float(frame.gyro_radps[2]),
            ay_mps2=float(frame.accel_mps2[1]),
            steering_wheel_rad=float(frame.steering_wheel_rad),
            speed_mps=float(e.speed_mps),
            wheel_speeds_mps=frame.wheel_speed_radps * self.nominal_rolling_radius_m,
            pressures_pa=frame.pressure_pa,
            mu=self.mu_info,
            mu_valid=bool(e.mu_scale_valid),
            carried_g=float(e.carried_g),
            mu_std=float(e.mu_scale_std) * self._mu_y_file,
        )

    def _obs(self) -> np.ndarray:
        m = self._meas
        o = np.concatenate([[m.yaw_rate_radps, m.ay_mps2, m.steering_wheel_rad, m.speed_mps],
                            m.wheel_speeds_mps, m.pressures_pa,
                            [m.mu, self._progress()], self._mode_onehot])
        return np.clip(o, self._obs_lo, self._obs_hi).astype(np.float32)

    def _progress(self) -> float:
        """Observation 13: manoeuvre time / episode length (the lane change: course progress)."""
        return self._k / self.n_steps

    def _info(self, afs: float = 0.0) -> dict[str, Any]:
        """The step's ``info`` (scoring: reads the truth; call inside :func:`scoring`)."""
        v = self.vehicle
        out = {
            "time_s": v.t_s, "steering_wheel_rad": self._steer(v.t_s), "afs_rad": afs,
            "r_ref_radps": self._r_ref(), "beta_rad": v.beta_rad, "ay_mps2": v.ay_mps2,
            "y_m": v.y_m, "speed_mps": v.vx_mps, "surface": self.surface.name,
            "mu_info": self.mu_info, "A_deg": self.a_deg, "amplitude_deg": self.amplitude_deg,
            "A_target_g": self.a_target_g,
        }
        return out

    def _r_ref(self) -> float:
        """Reward reference yaw rate: the nominal reference model at the true friction
        (scoring; inside :func:`scoring`)."""
        v = self.vehicle
        return self.reference.yaw_rate(self._steer(v.t_s) / self.params.steering_ratio,
                                       v.vx_mps, self.mu_true)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options:
            raise ConfigError(f"ESCEnv.reset takes no options (set them in the constructor), "
                             f"got {options}")
        if self.config["plant"] == "population":
            # a plant of the population per episode, drawn from np_random
            self._set_plant(draw_plant(self.np_random, label="population"))
            self._plant_changed()
            if self.config["friction_info"] == "oracle":
                self.mu_info = self._mu_oracle
        self._sim.reset(self.v0)
        if self._vse is not None:
            # ESC-v0's draw order (pressure before steering sensor at construction, steering
            # before pressure per frame): its recorded episodes stay bit for bit
            self._sensors = CarSensorSuite(
                self._sim, self.np_random,
                imu=IMUSpec.production_can() if self._production else None, draw_order="esc")
            self._vse.reset()
        self._k = 0
        self._done = False
        self._afs_applied = 0.0
        self._trace = {"t_s": [0.0], "yaw_rate_radps": [0.0], "steering_wheel_rad": [0.0],
                       "y_m": [0.0]}
        self._reset_manoeuvre()
        self._meas = self.measurements()
        with scoring():
            info = self._info()
        return self._obs(), info

    def _reset_manoeuvre(self) -> None:
        """Manoeuvre state at reset (subclasses; after the vehicle and the sensors)."""

    def step(self, action):
        if self._done:
            raise RuntimeError("step() called on a finished episode; call reset()")
        a = np.asarray(action, dtype=float)
        if a.shape != (5,) or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1.0 + 1e-6):
            raise InputError(f"action must be 5 finite values in [-1, 1], got {action!r}")
        a = np.clip(a, -1.0, 1.0)
        afs = float(a[0]) * self.afs_max_rad
        p_cmd = (a[1:] + 1.0) / 2.0 * self.p_max
        sub = self.config["substeps"]
        self._substeps(afs, p_cmd, sub)
        # the ESC's own steering actuator: the state estimator is told its angle
        self._afs_applied = afs
        self._k += 1
        tr = self._trace
        c = self.config
        with scoring():
            # reward, termination, trace and info are scoring: they read the truth
            v = self.vehicle
            tr["t_s"].append(v.t_s)
            tr["yaw_rate_radps"].append(v.yaw_rate_radps)
            tr["steering_wheel_rad"].append(self._steer(v.t_s))
            tr["y_m"].append(v.y_m)
            mu = self.mu_true
            e_r = v.yaw_rate_radps - self._r_ref()
            beta_max = self.reference.sideslip_bound(mu)
            reward = (-(e_r / 0.1) ** 2
                      - c["sideslip_weight"] * max(0.0, abs(v.beta_rad) / beta_max - 1.0) ** 2
                      - c["effort_weight"] * ((afs / self.afs_max_rad) ** 2
                                              + float(np.mean((p_cmd / self.p_max) ** 2))))
            spun = abs(v.beta_rad) > BETA_LIMIT_RAD or abs(v.yaw_rate_radps) > YAW_RATE_LIMIT_RADPS
            reward, terminated = self._manoeuvre_step(reward, bool(spun))
        truncated = bool(not terminated and self._k >= self.n_steps)
        self._meas = self.measurements()
        with scoring():
            info = self._info(afs)
            if terminated or truncated:
                self._done = True
                self._manoeuvre_result(info, bool(spun), truncated)
                info["trace"] = {k: list(map(float, x)) for k, x in tr.items()}
        return self._obs(), float(reward), terminated, truncated, info

    def _substeps(self, afs: float, p_cmd: np.ndarray, sub: int) -> None:
        """The physics steps of one control step (subclasses)."""
        raise NotImplementedError

    def _manoeuvre_step(self, reward: float, spun: bool) -> tuple[float, bool]:
        """Manoeuvre part of a step after the physics: (reward, terminated)."""
        return reward, spun

    def _manoeuvre_result(self, info: dict[str, Any], spun: bool, truncated: bool) -> None:
        """The manoeuvre's result in the last ``info`` (subclasses)."""
        raise NotImplementedError

    def run_controller(self, controller, seed: int = 0) -> dict[str, Any]:
        """Run one episode with a :mod:`tirenet.control.esc` controller; returns the last info.

        The last info gets ``max_abs_beta_rad`` (true sideslip), ``rms_yaw_error_radps``
        (true yaw rate against the reference at the true friction) and ``return``; for a
        controller with a fallback (``used_fallback``, ``used_fallback_mu``) also
        ``not_valid_share`` (share of control steps whose told friction was not valid)
        and ``fallback_share`` (share on the fallback's level, the hold run out).

        The controller maps :class:`ESCMeasurements` to (steering correction [rad],
        pressures (4,) [Pa]), converted to the env's normalised action.
        """
        self.reset(seed=seed)
        controller.reset()
        done = False
        info: dict[str, Any] = {}
        beta_max, err2, n, ret = 0.0, 0.0, 0, 0.0
        n_nv, n_fb = 0, 0
        has_fb = hasattr(controller, "used_fallback_mu")
        while not done:
            d, p = controller(self._meas, self.dt_control)
            if has_fb:
                n_nv += bool(controller.used_fallback)
                n_fb += bool(controller.used_fallback_mu)
            a = np.empty(5)
            a[0] = np.clip(d / self.afs_max_rad, -1.0, 1.0)
            a[1:] = np.clip(2.0 * np.asarray(p) / self.p_max - 1.0, -1.0, 1.0)
            _, rew, te, tr, info = self.step(a)
            done = te or tr
            beta_max = max(beta_max, abs(info["beta_rad"]))
            with scoring():
                err2 += (self.vehicle.yaw_rate_radps - info["r_ref_radps"]) ** 2
            n += 1
            ret += rew
        info["max_abs_beta_rad"] = beta_max
        info["rms_yaw_error_radps"] = math.sqrt(err2 / max(n, 1))
        info["return"] = ret
        if has_fb:
            info["not_valid_share"] = n_nv / max(n, 1)
            info["fallback_share"] = n_fb / max(n, 1)
        return info


class SineWithDwellEnv(ESCEnv):
    """``tirenet/ESC-v0`` with ``manoeuvre="sine_with_dwell"``: FMVSS 126 sine with dwell.

    The robot steers the FMVSS 126 profile; the episode ends at completion of steer plus
    ``TAIL_S``; the last ``info`` holds ``fmvss126`` (:func:`fmvss126_criteria`). See
    :class:`ESCEnv` for the options, spaces and rewards.
    """

    MANOEUVRE = "sine_with_dwell"

    def _setup_manoeuvre(self, cf: float, cr: float) -> None:
        self._plant_changed()
        self.t_cos = STEER_START_S + 1.0 / SWD_FREQ_HZ + SWD_DWELL_S
        self.n_steps = int(round((self.t_cos + TAIL_S) / self.dt_control))
        # the observation bound: twice the amplitude of the car at construction (with
        # plant="population" the exact model's; the plants' A stay well inside it)
        self._sw_bound = 2.0 * cast(float, self.amplitude_rad)

    def _plant_changed(self) -> None:
        """A of the car driven (FMVSS 126 S7.6, a test-protocol step run on the vehicle
        under test: :func:`find_steering_amplitude` with the plant), and the amplitude."""
        cfg = self.config
        af = cfg["amplitude_factor"]
        if cfg["steering_amplitude_deg"] is None:
            if self._plant is None:
                sa = find_steering_amplitude(cfg["surface"], cfg["vehicle"], cfg["tir_path"],
                                             float(cfg["speed_kmh"]))
            else:
                sa = find_steering_amplitude(cfg["surface"], cfg["vehicle"], None,
                                             float(cfg["speed_kmh"]), plant=self._plant)
            self.a_deg, self.a_target_g = sa.a_deg, sa.target_g
        else:
            self.a_deg, self.a_target_g = float(cfg["steering_amplitude_deg"]), float("nan")
        self.amplitude_deg = af * self.a_deg
        if self.amplitude_deg > 270.0:
            raise ConfigError(f"steering amplitude {self.amplitude_deg:.0f} deg (factor {af} x "
                             f"A {self.a_deg:.1f} deg) exceeds FMVSS 126's 270 deg")
        self.amplitude_rad = math.radians(self.amplitude_deg)

    def _steer(self, t: float) -> float:
        """The FMVSS 126 profile at time ``t`` [rad of steering wheel]."""
        # _setup_manoeuvre set amplitude_rad
        return self.first_lobe_sign * float(sine_with_dwell_angle(t, cast(float, self.amplitude_rad)))

    def _substeps(self, afs: float, p_cmd: np.ndarray, sub: int) -> None:
        # the robot's angle is updated every physics step (smooth robot steering)
        v = self._sim
        ratio = self.params.steering_ratio
        for _ in range(sub):
            delta = float(self._steer(v.t_s) / ratio + afs)
            if not abs(delta) < 0.6:      # TwoTrackVehicle.step's check (p_cmd checked in step)
                v.step(delta, p_cmd, 1)   # raises
            v._step_checked(delta, p_cmd, 1)
            if self._vse is not None:
                self._sensors.advance(v)

    def _manoeuvre_result(self, info: dict[str, Any], spun: bool, truncated: bool) -> None:
        tr, c = self._trace, self.config
        crit = fmvss126_criteria(np.array(tr["t_s"]), np.array(tr["yaw_rate_radps"]),
                                 np.array(tr["y_m"]), first_lobe_sign=self.first_lobe_sign,
                                 lateral_applies=c["amplitude_factor"] >= LAT_DISP_FROM_FACTOR)
        crit["spun"] = bool(spun)
        if spun:
            crit["passed"] = False
        info["fmvss126"] = crit


class LaneChangeEnv(ESCEnv):
    """``tirenet/ESC-v0`` with ``manoeuvre="iso3888_2"``: the ISO 3888-2 lane change.

    A preview driver steers through the course (speed held by an ideal cruise control
    until the front bumper reaches the entry gate, then coasting); cone hits cost
    ``cone_penalty``; the episode ends when the car leaves the course, spins or finishes;
    the last ``info`` holds ``iso3888_2`` (the course monitor's summary). See
    :class:`ESCEnv` for the options, spaces and rewards.
    """

    MANOEUVRE = "iso3888_2"
    lane_change = True

    def _setup_manoeuvre(self, cf: float, cr: float) -> None:
        cfg = self.config
        # None, not NaN: info dicts must compare equal for equal seeds (gymnasium's check_env)
        self.a_deg = None
        self.a_target_g = None
        self.amplitude_deg = None
        self.amplitude_rad = None
        self.footprint = cfg["footprint"] if cfg["footprint"] is not None else BodyFootprint()
        self.course = ISO3888Course(self.footprint.width_m)
        # the driver acts every DRIVER_DT_S (or every physics step if that is longer)
        self._n_driver = max(1, int(round(DRIVER_DT_S / self._sim.dt)))
        self.driver = PreviewDriver(self.course, self.params, cf, cr, cfg["driver"],
                                    dt=self._n_driver * self._sim.dt)
        self.monitor = CourseMonitor(self.course, self.footprint, self.params,
                                     lane_use=self.driver.cfg.lane_use)
        front, rear = self.footprint.front_rear_m(self.params)   # validates the length
        if self.driver.cfg.max_angle_rad / self.params.steering_ratio + self.afs_max_rad >= 0.6:
            raise ConfigError("driver max_angle_rad/steering_ratio + afs_max must stay below the "
                             "0.6 rad road-wheel limit of TwoTrackVehicle")
        # course x of the CG = vehicle x + x0 (front bumper LC_RUN_UP_M before the entry gate)
        self._x0 = -(LC_RUN_UP_M + front)
        dist = LC_RUN_UP_M + self.course.length_m + self.footprint.length_m
        self.n_steps = int(math.ceil((LC_TIME_FACTOR * dist / self.v0 + 1.0) / self.dt_control))
        self._sw_bound = self.driver.cfg.max_angle_rad

    def _x_course(self) -> float:
        """CG position along the ISO 3888-2 course (from the entry gate) [m]."""
        return self._sim.x_m + self._x0

    def _steer(self, t: float) -> float:
        """The lane-change driver's current angle [rad] (``t`` unused)."""
        return self.driver.angle_rad

    def _progress(self) -> float:
        return self.monitor.progress(self._x_course())

    def _info(self, afs: float = 0.0) -> dict[str, Any]:
        out = super()._info(afs)
        x = self._x_course()
        out.update({"x_course_m": x, "course_progress": self.monitor.progress(x),
                    "cone_hits": self.monitor.cone_hits,
                    "deviation_m": self.monitor.deviation(x, self.vehicle.y_m)})
        return out

    def _reset_manoeuvre(self) -> None:
        self.driver.reset()
        self.monitor.reset()
        self._coasting = False
        self._off = False
        self._trace.update({"x_m": [self._x_course()], "psi_rad": [0.0],
                            "speed_mps": [self.v0]})

    def _substeps(self, afs: float, p_cmd: np.ndarray, sub: int) -> None:
        """ISO 3888-2 physics steps: the preview driver steers every step; the speed is held
        (ideal cruise on the front wheels) until the front bumper reaches the entry gate,
        then the car coasts (accelerator released, as the standard prescribes)."""
        v = self._sim
        zero = np.zeros(4)
        front = self.monitor.front_m
        done = 0
        while done < sub:
            n = min(self._n_driver, sub - done)
            x = self._x_course()
            sw = self.driver.step(x, v.y_m, v.psi_rad, v.vx_mps)
            if not self._coasting and x + front * math.cos(v.psi_rad) >= 0.0:
                self._coasting = True
            if self._coasting:
                drive = zero
            else:
                t = CRUISE_GAIN_NM_PER_MPS * max(0.0, self.v0 - v.vx_mps)
                drive = np.array([t, t, 0.0, 0.0])
            if self._vse is None:
                v.step(sw / self.params.steering_ratio + afs, p_cmd, n, drive)
            else:
                for _ in range(n):
                    v.step(sw / self.params.steering_ratio + afs, p_cmd, 1, drive)
                    self._sensors.advance(v)
            done += n

    def _manoeuvre_step(self, reward: float, spun: bool) -> tuple[float, bool]:
        v, tr = self.vehicle, self._trace
        x = self._x_course()
        new_hits = self.monitor.update(x, v.y_m, v.psi_rad, v.vx_mps, v.beta_rad)
        reward -= self.config["cone_penalty"] * new_hits
        tr["x_m"].append(x)
        tr["psi_rad"].append(v.psi_rad)
        tr["speed_mps"].append(v.vx_mps)
        self._off = off = abs(self.monitor.deviation(x, v.y_m)) > LC_OFF_COURSE_M
        return reward, bool(spun or off or self.monitor.finished)

    def _manoeuvre_result(self, info: dict[str, Any], spun: bool, truncated: bool) -> None:
        off = self._off
        res = self.monitor.summary()
        res.update({"spun": bool(spun), "off_course": bool(off),
                    "timed_out": bool(truncated), "course_progress": self._progress()})
        res["passed"] = bool(res["passed"] and not spun and not off)
        info["iso3888_2"] = res


_MANOEUVRE_CLASSES: dict[str, type[ESCEnv]] = {"sine_with_dwell": SineWithDwellEnv,
                                               "iso3888_2": LaneChangeEnv}


def run_esc_episode(env: ESCEnv, controller, seed: int = 0) -> dict[str, Any]:
    """Run one episode with a :mod:`tirenet.control.esc` controller (:meth:`ESCEnv.run_controller`)."""
    return env.run_controller(controller, seed=seed)
