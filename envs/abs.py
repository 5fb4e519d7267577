"""Straight-line ABS braking environment ``tirenet/ABS-v0``."""

from __future__ import annotations

import math
from typing import Any, NamedTuple, Protocol, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit

from envs import _abs_meas as AM
from envs._config import check_count, check_instance, check_number, check_plant, check_real
from tirenet.control.abs import Measurements
from tirenet.friction_info import FRICTION_MODES
from tirenet.estimation import _kernels as EK
from tirenet.estimation.observers import speed as _SO
from tirenet.estimation.realtime import RealtimeEstimator
from tirenet.estimation.observers import SpeedObserver
from tirenet.tire.surfaces import SURFACES
from tirenet.tire.tables import load_tire
from tirenet.truth import Truth, scoring
from tirenet.vehicle.longitudinal import (
    G_MPS2,
    LongitudinalVehicle,
    RoadProfile,
    StoppingBound,
    VehicleParams,
    _integrate,
    stopping_bound,
)
from tirenet.vehicle.plants import NOMINAL_PLANT, Plant, draw_plant
from tirenet.vehicle.sensors import CanWheelSpeeds, PressureSensors
from tirenet.errors import ConfigError, InputError

__all__ = ["ABSEnv", "run_episode", "FRICTION_MODES", "step_kernel", "env_constants"]


# sensor ranges: the observation bounds and the saturation of the signals (cartpole style)
_SPEED_RANGE = 1.5      # wheel / vehicle speed signals in [0, 1.5*v0]
_ACCEL_RANGE_G = 2.0    # accelerometer range +/- 2 g
_MU_RANGE = 2.5         # friction information in [0, 2.5] (the estimator's upper bound)


_V0_MAX_KMH = 400.0
"""Highest initial speed [km/h] (a road car; far beyond it the kinematics overflow)."""
_PHYSICS_DT_MIN = 1e-5
"""Smallest physics step [s] (1e-3 by default; a smaller one only multiplies the steps)."""


def _check_abs_numbers(env: str, cfg: dict) -> None:
    """The finite-and-in-range checks of the ABS options (ABSEnv and the batched env)."""
    check_number(env, "assumed_mu", cfg["assumed_mu"], lo=0.0, lo_open=True, hi=_MU_RANGE)
    for key in ("speed_noise_mps", "accel_noise_mps2", "lock_penalty"):
        check_number(env, key, cfg[key], lo=0.0)
    check_count(env, "substeps", cfg["substeps"])
    check_number(env, "physics_dt", cfg["physics_dt"], lo=_PHYSICS_DT_MIN, hi=0.1)
    check_number(env, "max_time_s", cfg["max_time_s"], lo=0.0, lo_open=True)
    check_number(env, "jump_at_m", cfg.get("jump_at_m"), lo=0.0, none_ok=True)
    check_number(env, "v_stop_mps", cfg["v_stop_mps"], lo=0.0, lo_open=True)
    check_instance(env, "vehicle", cfg["vehicle"], VehicleParams,
                   "a tirenet.vehicle.VehicleParams (there are no vehicle names)")


_SIM_CACHE = 64
"""Simulators kept per env (one per plant driven; a bench's 20 report-seed plants fit)."""


class _Sim(NamedTuple):
    """One plant's simulator and what scoring needs of it."""

    vehicle: LongitudinalVehicle
    bound: StoppingBound
    oracle_mu: list[float]
    mu_tab: np.ndarray
    info_const: dict[str, Any]


class ABSEnv(gym.Env):
    """Straight-line emergency braking of a car with ABS.

    ## Description

    A two-axle car (:class:`tirenet.vehicle.LongitudinalVehicle`: 1500 kg, quasi-static
    load transfer, one wheel-spin state per axle, Magic Formula 6.1 tires from the
    sample ``.tir`` file, brake hydraulics with delay, lag and rate limits) brakes from
    ``v0_kmh`` on a straight road. The agent sets the brake pressure of each axle to stop
    as short as possible without locking the wheels. The road is one catalogue surface,
    or jumps to ``surface_after`` at ``jump_at_m``. Physics runs at ``1/physics_dt``
    (1 kHz) with ``substeps`` physics steps per control step (10: control at 100 Hz).

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: brake pressure command of the (front, rear) axle,
    mapped linearly to ``[0, p_max]`` (``p = (a + 1)/2 * p_max``, ``p_max`` = 16 MPa).
    Actions outside [-1, 1] raise ValueError.

    ## Observation Space

    ``Box(float32, (10,))``, every signal one the car can measure, normalised:

    | idx | observation                                          | min | max  |
    |-----|------------------------------------------------------|-----|------|
    | 0   | front wheel speed ``omega_f*Re / v0``                | 0   | 1.5  |
    | 1   | rear wheel speed ``omega_r*Re / v0``                 | 0   | 1.5  |
    | 2   | vehicle-speed signal ``v_meas / v0``                 | 0   | 1.5  |
    | 3   | longitudinal acceleration ``ax / g`` (accelerometer) | -2  | 2    |
    | 4   | front brake pressure ``p_f / p_max``                 | 0   | 1    |
    | 5   | rear brake pressure ``p_r / p_max``                  | 0   | 1    |
    | 6   | friction information ``mu`` [-]                      | 0   | 2.5  |
    | 7-9 | one-hot friction mode (none, oracle, estimated)      | 0   | 1    |

    The signals saturate at these bounds like sensors at the end of their range. The
    wheel speeds are the wheel spin times the car's *nominal* rolling radius (what the
    car knows; the plant's own radius may differ, see ``plant``).
    The vehicle-speed signal (``speed_signal``) is either ``"noisy_truth"`` (default:
    the true speed plus Gaussian noise ``speed_noise_mps``, what the shipped learned
    policies were trained on) or ``"observer"``: tirenet's speed observer
    (:class:`tirenet.estimation.observers.SpeedObserver`, a Kalman filter on the
    accelerometer with plausibility-gated wheel speeds), which reads only the wheel
    speeds, the accelerometer and the brake pressures. The accelerometer (idx 3, and what
    the observer reads) is the true deceleration plus ``accel_noise_mps2`` white noise
    plus a constant offset ``accel_bias_mps2`` (default 0: what the shipped learned
    policies were trained on). A real longitudinal accelerometer keeps a residual offset
    after the car's offset learning (about +/-0.1 m/s^2), and a road grade of a few %
    enters it as ``g*sin(grade)`` (0.1-0.5 m/s^2): the offset models either. ABS-v0 brakes
    from t = 0, so the car has no free-rolling time to learn it before the stop.
    ``observer_speed_bound=True`` gives the observer the car's nominal brake gains, wheel
    inertia, loads and tire file for an upper speed bound from lightly braked wheels
    (:class:`~tirenet.estimation.observers.SpeedObserver`). It is off by default: with an
    accelerometer offset it helps Bosch-style ABS a little but costs the friction-aware
    ABS much more, because the chord bound of an unknown-friction tire lets the speed
    over-read by about the whole peak slip of ice (figures in BENCHMARKS.md, "ABS",
    "An upper speed bound was built and is off by default").

    Friction information (``friction_info``):

    - ``"none"``: a fixed assumed friction ``assumed_mu`` (default 0.8);
    - ``"oracle"``: the tire's true peak friction on the surface under the car,
      ``max|Fx|/Fz`` of the scaled MF tire at the mean static tire load ``m*g/4``
      (catalogue scaling ``mf_mu_scale``); it changes at a friction jump;
    - ``"estimated"``: tirenet's :class:`~tirenet.estimation.RealtimeEstimator`
      (``"fx"`` mode; its compiled update runs inside the env's compiled measurement stage,
      :mod:`envs._abs_meas`, shared with :class:`envs.abs_vec.ABSVecEnv`)
      fed once per control step and axle with what the car computes:
      ``Fx = -(gain*p_meas + I*domega_meas/dt)/Re`` (the wheel's moment balance),
      ``Fz`` = static load + load transfer from the measured deceleration, slip from
      the wheel speed and the vehicle-speed signal. Points from a wheel turning
      slower than 10% of the vehicle-speed signal (brake torque not transmitted) are
      not fed. The friction given is at least the friction the tires are using now
      (``|Fx|/Fz``, smoothed over about 3 steps): the road must be able to give it, so
      a held estimate below it (after a jump to a grippier surface) is raised.

    Plant and sensors:

    - ``plant``: the car and tire simulated. None (default): the nominal car
      (``vehicle``) on the nominal tire (``tire``), exactly the env as before;
      ``"population"``: a plant of :mod:`tirenet.vehicle.plants` drawn at each reset from
      ``np_random`` (``draw_plant``); a :class:`~tirenet.vehicle.plants.Plant`: that
      plant at every reset. ``reset(options={"plant": ...})`` overrides it for one
      episode (the benches' ``plant_for_seed(seed)``). The simulated car is
      ``plant.vehicle_params(vehicle)`` on ``plant.tire_model()`` (built once per plant
      and kept). Everything the car computes keeps the nominal car and tire: the
      wheel-speed conversion (:attr:`re_m`), the estimator feed, the speed observer,
      and the controllers the benches build from :attr:`params` / :attr:`re_m` /
      :attr:`nominal_tire`. ``info`` reports the bound of the plant driven; the oracle
      friction is the plant's true peak (a labelled reference, not a measurement).
    - ``sensors``: ``"ideal"`` (default) or ``"car"``. ``"ideal"``: the wheel speeds and
      brake pressures are the simulator's at the control step, exactly (the signals the
      shipped learned policies were trained on: their cards, ``checkpoints/abs_ppo_*``,
      record ``tirenet/ABS-v0`` with these signals; the default keeps them and the
      default episodes bit-identical). ``"car"``: the wheel speeds come in CAN frames as
      on the Toyota RAV4 of comma2k19 (:class:`tirenet.vehicle.sensors.CanWheelSpeeds`:
      0.01 km/h, 0.03 m/s noise, bursty 12.1 +- 4.1 ms frame timing, measured there) and
      the brake pressures through :class:`tirenet.vehicle.sensors.PressureSensors`
      (0.02 MPa rms noise, 0.5 % scale error drawn per episode: ours, the project's ESC
      hydraulic-unit sensor). The car's own computations (observer, estimator feed,
      differentiation) use the frame times (``Measurements.wheel_speed_time_s``). The
      benches use ``"car"``.
    - ``estimator_change_points``: None (default: the estimator as before) or ``k``: the
      estimated mode's RealtimeEstimator runs with change detection on its latest ``k``
      points (``RealtimeEstimator(change_points=k)``: a contradicted estimate is
      flagged not valid and the window trimmed; 20 points are 100 ms of both axles at
      100 Hz). The benches use 20.

    Compiled measurement stage: with car sensors, the observer or the estimated
    friction, those run in one compiled call after the physics
    (:func:`envs._abs_meas.measure_kernel`, the same one :class:`~envs.abs_vec.ABSVecEnv`
    runs for each of its cars), drawing the car sensors' noise from the same generator in
    the same order as the Python sensor classes (trajectories bit-identical to before). With
    ``observer_speed_bound=True`` the Python path (sensor objects, SpeedObserver with the
    tire data, RealtimeEstimator.update) is kept: the bound is not compiled.

    Truth (``env.truth``, a :class:`tirenet.truth.Truth`): the plant, the simulator
    (:attr:`vehicle`), the bound, the oracle friction and the true speed, distance and
    slips. Reading it outside :func:`tirenet.truth.scoring` raises; ``info`` is built
    inside scoring. The estimated mode and the observer read none of it (the firewall
    test, ``tests/test_abs_plants.py``).

    ## Rewards

    Per step ``-(distance travelled in the step)/(v0*dt_control)`` (-1 per step at
    full speed, 0 when stopped: the integral is the stopping distance) minus
    ``lock_penalty`` (0.5) per locked axle, an axle being locked when its true slip
    is below -0.5.

    ## Starting State

    ``x = 0``, speed ``v0``, both wheels rolling freely (slip 0), no brake pressure,
    road surface under the car as given. ``reset(seed=...)`` seeds ``np_random``, which
    draws every sensor noise.

    ## Episode End

    Terminated when the vehicle speed drops below ``v_stop_mps`` (1 m/s, the low-speed
    guard of the slip; the remaining distance is extrapolated at the last deceleration).
    Truncated after ``max_time_s`` (default 10 s; the slowest stop from 100 km/h on the
    catalogue's ice would need ~11 s, use a longer limit there).

    ## Arguments

    ``gymnasium.make("tirenet/ABS-v0", v0_kmh=100.0, surface="dry_asphalt",
    surface_after=None, jump_at_m=None, friction_info="none", assumed_mu=0.8,
    speed_noise_mps=0.05, speed_signal="noisy_truth", accel_noise_mps2=0.05,
    accel_bias_mps2=0.0, observer_speed_bound=False, substeps=10, physics_dt=1e-3,
    max_time_s=10.0, lock_penalty=0.5, vehicle=None, tire=None, plant=None,
    sensors="ideal", estimator_change_points=None)``; see
    :meth:`default_config`. Unknown surfaces, non-positive speeds, unknown friction
    modes, a non-finite ``accel_bias_mps2`` or one beyond 0.5 g, a non-bool
    ``observer_speed_bound``, a ``plant`` that is not None, ``"population"`` or a
    ``Plant``, ``sensors`` other than ``"ideal"``/``"car"`` raise ValueError.

    ## info

    ``time_s``, ``distance_m`` (so far), ``speed_mps`` (true), ``slip`` (true slip,
    (front, rear)), ``surface`` (name under the car), ``mu_info`` (the friction
    information observed), ``bound_m`` (``v0^2/(2*g*mu_peak) + v0*t_delay``, piecewise
    for a jump, see :func:`tirenet.vehicle.stopping_bound`: ``mu_peak`` is the
    vehicle-level peak deceleration/g of the tire under load transfer, ``t_delay`` the
    brake actuator's dead time; of the plant driven), ``mu_peak`` (per road surface),
    ``t_delay_s``, ``oracle_mu`` (the plant's true peak per surface), ``plant`` (its
    label), ``mu_valid`` and ``mu_std`` (estimated mode: the estimate's flags), and,
    once stopped, ``stopping_distance_m`` and ``stopping_time_s``.
    """

    metadata = {"render_modes": []}

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """The default options (highway-env style)."""
        return {
            "v0_kmh": 100.0,
            "surface": "dry_asphalt",
            "surface_after": None,
            "jump_at_m": None,
            "friction_info": "none",
            "assumed_mu": 0.8,
            "speed_noise_mps": 0.05,
            "speed_signal": "noisy_truth",
            "accel_noise_mps2": 0.05,
            "accel_bias_mps2": 0.0,
            "observer_speed_bound": False,
            "substeps": 10,
            "physics_dt": 1.0e-3,
            "max_time_s": 10.0,
            "lock_penalty": 0.5,
            "v_stop_mps": 1.0,
            "vehicle": None,
            "tire": None,
            "plant": None,
            "sensors": "ideal",
            "estimator_change_points": None,
        }

    # per-episode state, set in reset()
    _prev_w: np.ndarray | None
    _prev_t: float
    _v_hat: float
    _util_ema: float
    _last_mu: float

    def __init__(self, **options: Any) -> None:
        cfg = self.default_config()
        unknown = set(options) - set(cfg)
        if unknown:
            raise ConfigError(f"unknown ABSEnv options {sorted(unknown)}; known: {sorted(cfg)}")
        cfg.update(options)
        self.config = cfg
        for key in ("surface", "surface_after"):
            name = cfg[key]
            if name is None and key == "surface_after":
                continue
            if name not in SURFACES:
                raise ConfigError(f"{key}={name!r} is not a catalogue surface; known: {', '.join(SURFACES)}")
        check_real("ABSEnv", cfg, ("v0_kmh", "assumed_mu", "speed_noise_mps", "accel_noise_mps2",
                                   "lock_penalty", "max_time_s", "physics_dt",
                                   "v_stop_mps", "jump_at_m"), none_ok=("jump_at_m",))
        check_count("ABSEnv", "substeps", cfg["substeps"])
        check_number("ABSEnv", "v_stop_mps", cfg["v_stop_mps"], lo=0.0, lo_open=True)
        check_number("ABSEnv", "v0_kmh", cfg["v0_kmh"], lo=0.0, lo_open=True, hi=_V0_MAX_KMH)
        if not (isinstance(cfg["v0_kmh"], (int, float)) and math.isfinite(cfg["v0_kmh"])
                and cfg["v0_kmh"] * (1 / 3.6) > cfg["v_stop_mps"]):
            raise ConfigError(f"v0_kmh must be a finite speed above v_stop "
                             f"({cfg['v_stop_mps'] * 3.6:.1f} km/h), got {cfg['v0_kmh']}")
        if not isinstance(cfg["observer_speed_bound"], bool):
            raise ConfigError(f"observer_speed_bound must be a bool, got {cfg['observer_speed_bound']!r}")
        if cfg["speed_signal"] not in ("noisy_truth", "observer"):
            raise ConfigError(f"speed_signal must be 'noisy_truth' or 'observer', got {cfg['speed_signal']!r}")
        if cfg["friction_info"] not in FRICTION_MODES:
            raise ConfigError(f"friction_info must be one of {FRICTION_MODES}, got {cfg['friction_info']!r}")
        if (cfg["surface_after"] is None) != (cfg["jump_at_m"] is None):
            raise ConfigError("a jump-mu road needs both surface_after and jump_at_m")
        if not (0.0 < cfg["assumed_mu"] <= _MU_RANGE):
            raise ConfigError(f"assumed_mu must be in (0, {_MU_RANGE}], got {cfg['assumed_mu']}")
        for key in ("speed_noise_mps", "accel_noise_mps2", "lock_penalty"):
            if not cfg[key] >= 0:
                raise ConfigError(f"{key} must be >= 0, got {cfg[key]}")
        if int(cfg["substeps"]) < 1 or not cfg["max_time_s"] > 0:
            raise ConfigError("substeps must be >= 1 and max_time_s > 0")
        _check_accel_bias(cfg["accel_bias_mps2"])
        _check_abs_numbers("ABSEnv", cfg)

        if cfg["sensors"] not in ("ideal", "car"):
            raise ConfigError(f"sensors must be 'ideal' or 'car', got {cfg['sensors']!r}")
        check_plant(cfg["plant"])
        ecp = cfg["estimator_change_points"]
        if ecp is not None and not (isinstance(ecp, int) and not isinstance(ecp, bool) and 3 <= ecp <= 200):
            raise ConfigError(f"estimator_change_points must be None or an int in [3, 200], got {ecp!r}")

        self._road = road = (RoadProfile.uniform(cfg["surface"]) if cfg["surface_after"] is None
                             else RoadProfile.jump(cfg["surface"], cfg["surface_after"],
                                                   float(cfg["jump_at_m"])))
        # the car's nominal design data: everything the car computes uses these
        self.params: VehicleParams = cfg["vehicle"] or VehicleParams()
        self.nominal_tire = load_tire(cfg["tire"])
        self.re_m = float(self.params.rolling_radius_m(self.nominal_tire))
        self.v0_mps = float(cfg["v0_kmh"]) / 3.6
        self.substeps = int(cfg["substeps"])
        self.dt = self.substeps * float(cfg["physics_dt"])
        self.p_max = self.params.brakes.p_max_pa
        self.mode = cfg["friction_info"]
        self._v_stop = float(cfg["v_stop_mps"])
        self._sims: dict[Plant | None, _Sim] = {}
        fixed = cfg["plant"] if isinstance(cfg["plant"], Plant) else None
        sim = self._sim_for(fixed)
        self._sim = sim
        self.truth = Truth("ABSEnv", plant=fixed if fixed is not None else NOMINAL_PLANT,
                           vehicle=sim.vehicle, bound=sim.bound, oracle_mu=tuple(sim.oracle_mu),
                           speed_mps=self.v0_mps, distance_m=0.0, slip=np.zeros(2))

        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        low = np.array([0, 0, 0, -_ACCEL_RANGE_G, 0, 0, 0, 0, 0, 0], dtype=np.float32)
        high = np.array([_SPEED_RANGE] * 3 + [_ACCEL_RANGE_G, 1, 1, _MU_RANGE, 1, 1, 1],
                        dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._onehot = np.eye(3, dtype=np.float32)[FRICTION_MODES.index(self.mode)]
        self._estimator: RealtimeEstimator | None = None
        self._meas: Measurements | None = None
        self._v0 = np.array([self.v0_mps])
        self._env_consts = env_constants(self.p_max, cfg["speed_noise_mps"], cfg["accel_noise_mps2"],
                                         cfg["lock_penalty"], cfg["max_time_s"], self.dt, self.mode,
                                         accel_bias=float(cfg["accel_bias_mps2"]))
        self._re_meas = np.array([self.re_m])
        self._car = cfg["sensors"] == "car"
        self._w_hist = np.zeros((1, self.substeps if self._car else 0, 2))
        self._out = np.zeros(N_OUT)
        self._o: list[float] = []                  # the latest self._out as floats
        self._ready = False
        self._noise = np.zeros((0, 2))
        self._k = 0                                # row of self._noise of the latest measurement
        self._noise_rows = int(math.ceil(cfg["max_time_s"] / self.dt)) + 2
        self._names = tuple(s.name for s in road.surfaces)
        self._zero_action = np.zeros(2)
        self._wheel_sensor: CanWheelSpeeds | None = None
        self._pressure_sensor: PressureSensors | None = None
        self._t_wheel = 0.0
        self._mu_valid = False
        self._mu_std = math.inf
        # the compiled measurement stage (envs._abs_meas): car sensors, observer, estimator
        # feed; off for the default signals (then nothing changes) and for the observer's
        # upper speed bound (kept in Python: SpeedObserver with tire data)
        self._use_obs = cfg["speed_signal"] == "observer"
        self._compiled = (self._car or self._use_obs or self.mode == "estimated") \
            and not cfg["observer_speed_bound"]
        self._m = _MeasArrays(1, self._car, self._use_obs, self.mode == "estimated",
                              self.substeps if self._car else 0, 200)
        self._sel = np.ones(1, dtype=bool)

    def _sim_for(self, plant: Plant | None) -> _Sim:
        """The simulator of ``plant`` (None: the nominal car), built once and kept."""
        sim = self._sims.get(plant)
        if sim is not None:
            return sim
        cfg = self.config
        if plant is None:
            veh = LongitudinalVehicle(self.params, self._road, 1, tire=cfg["tire"],
                                      dt=cfg["physics_dt"], v_stop_mps=cfg["v_stop_mps"])
        else:
            veh = LongitudinalVehicle(plant.vehicle_params(self.params), self._road, 1,
                                      tire=plant.tire_model(), dt=cfg["physics_dt"],
                                      v_stop_mps=cfg["v_stop_mps"])
        bound = stopping_bound(veh, self.v0_mps)
        # oracle: the plant tire's peak friction max|Fx|/Fz per surface at the mean static load
        fz_ref = np.array([veh.params.mass_kg * G_MPS2 / 4.0])
        oracle = [float(veh.tire_table.peak_brake_force(k, fz_ref)[0][0] / fz_ref[0])
                  for k in range(len(self._road.surfaces))]
        n_seg = veh.road_starts_m.shape[1]
        mu_info = (oracle if self.mode == "oracle"
                   else [float(cfg["assumed_mu"])] * len(self._road.surfaces))
        mu_tab = np.zeros((1, n_seg))
        mu_tab[0, :len(mu_info)] = mu_info
        info_const = {"bound_m": bound.distance_m, "mu_peak": bound.mu_peak,
                      "t_delay_s": bound.t_delay_s, "oracle_mu": tuple(oracle),
                      "plant": "exact model" if plant is None else plant.label}
        sim = _Sim(veh, bound, oracle, mu_tab, info_const)
        if len(self._sims) >= _SIM_CACHE:
            self._sims.pop(next(iter(self._sims)))
        self._sims[plant] = sim
        return sim

    @property
    def vehicle(self) -> LongitudinalVehicle:
        """The simulator driven (truth: readable only inside :func:`tirenet.truth.scoring`)."""
        return cast(LongitudinalVehicle, self.truth.vehicle)

    @property
    def bound(self) -> StoppingBound:
        """The stopping bound of the plant driven (truth, see :attr:`vehicle`)."""
        return cast(StoppingBound, self.truth.bound)

    # -- signals -----------------------------------------------------------------------
    def _kernel(self, n_steps: int, action: np.ndarray) -> np.ndarray:
        """One compiled control step (``n_steps`` physics steps, then the measurement)."""
        veh = self._sim.vehicle
        obs = np.empty(10, dtype=np.float32)
        code = step_kernel(n_steps, action, self._noise, self._k, self._env_consts, self._v0,
                           self._sim.mu_tab, self._onehot, obs, self._out, self._re_meas,
                           self._w_hist, veh.consts, *veh.kernel_args)
        if code:
            if code == 1:
                raise InputError(f"action must be 2 finite values in [-1, 1], got {action!r}")
            raise InputError(f"a tire load exceeded the tire table's {veh.tire_table.fz_max_n:.0f} N")
        if self._compiled:
            m = self._m
            m.run(n_steps, veh.dt, self.dt, self._v_stop, self.p_max, self._use_obs,
                  self.mode == "estimated", self._sel, self._out, obs, self._w_hist, self._v0,
                  self._re_meas)
            self._o = o = self._out.tolist()
            self._meas = None
            self.truth.update(speed_mps=o[O_V], distance_m=o[O_X],
                              slip=np.array(o[O_SLIP:O_SLIP + 2]))
            if self._car:
                self._t_wheel = float(m.car[0, AM.CAR_T])
            if self._use_obs:
                self._v_hat = o[O_VMEAS]
            if self.mode == "estimated":
                self._last_mu = o[O_MU]
                self._util_ema = float(m.feed[0, AM.FD_UTIL])
                ef = m.est_ef[0]
                self._mu_valid, self._mu_std = bool(ef[EK.EF_VALID]), float(ef[EK.EF_STD])
            return obs
        self._o = o = self._out.tolist()
        self._meas = None
        self.truth.update(speed_mps=o[O_V], distance_m=o[O_X], slip=np.array(o[O_SLIP:O_SLIP + 2]))
        new_frame = True
        if self._car:
            new_frame = self._car_sensors(n_steps, o, obs)
        if self._speed_obs is not None:
            # every control step (the accelerometer and pressures are sampled each step;
            # the wheel speeds are the latest frame's)
            self._v_hat = self._speed_obs.update(o[O_W:O_W + 2], o[O_AMEAS], o[O_P:O_P + 2])
            o[O_VMEAS] = self._v_hat
            obs[2] = min(self._v_hat / self.v0_mps, _SPEED_RANGE)
        if self.mode == "estimated":
            mu = self._estimated_mu(o) if new_frame else self._last_mu
            o[O_MU] = mu
            obs[6] = min(mu, _MU_RANGE)
        return obs

    def _car_sensors(self, n_steps: int, o: list[float], obs: np.ndarray) -> bool:
        """Replace the ideal wheel speeds and pressures by the car's sensors (in ``o`` and
        ``obs``); True when a new wheel-speed frame arrived in this step."""
        ws, ps = self._wheel_sensor, self._pressure_sensor
        assert ws is not None and ps is not None
        t_prev = self._t_wheel
        if n_steps > 0:
            t_end = o[O_T]
            times = t_end - self._sim.vehicle.dt * np.arange(n_steps - 1, -1, -1)
            w, t_frame = ws.sample(times, self._w_hist[0, :n_steps])
        else:
            w, t_frame = ws.value, ws.t_frame
        self._t_wheel = t_frame
        p = ps.measure(np.array(o[O_P:O_P + 2]))
        p = np.minimum(p, self.p_max)
        o[O_W], o[O_W + 1] = float(w[0]), float(w[1])
        o[O_P], o[O_P + 1] = float(p[0]), float(p[1])
        for a in range(2):
            obs[a] = min(max(w[a] * self.re_m / self.v0_mps, 0.0), _SPEED_RANGE)
            obs[4 + a] = p[a] / self.p_max
        return n_steps == 0 or t_frame > t_prev

    def _estimated_mu(self, o: list[float]) -> float:
        """Feed the RealtimeEstimator with this step's measured points (see the class doc).

        Uses only measurements and the nominal car (:attr:`params`, :attr:`re_m`).
        """
        est = self._estimator
        assert est is not None
        w = np.array(o[O_W:O_W + 2])
        v_meas, a_meas = o[O_VMEAS], o[O_AMEAS]
        p = np.array(o[O_P:O_P + 2])
        prev_w, prev_t = self._prev_w, self._prev_t
        t_now = self._t_wheel if self._car else o[O_T]
        self._prev_w, self._prev_t = w, t_now
        mu = self._last_mu
        if prev_w is not None and v_meas > self._v_stop and t_now > prev_t:
            re = self.re_m
            domega = (w - prev_w) / (t_now - prev_t if self._car else self.dt)
            fx = -(self.params.brakes.gains_nm_per_pa * p + self.params.wheel_inertia_kgm2 * domega) / re
            fz = self.params.axle_loads_n(min(a_meas, 0.0)) / 2.0
            slip = (w * re - v_meas) / v_meas
            util = 0.0
            for a in range(2):
                if w[a] * re > 0.1 * v_meas and fz[a] > 0:
                    e = est.update(float(slip[a]), float(fx[a]), float(fz[a]))
                    mu = e.mu
                    self._mu_valid, self._mu_std = bool(e.valid), float(e.mu_std)
                    util = max(util, abs(float(fx[a])) / float(fz[a]))
            # the road gives at least the friction the tires are using now: a held
            # estimate below it (e.g. after a jump to a grippier surface) is raised
            self._util_ema += 0.3 * (util - self._util_ema)
            mu = max(mu, self._util_ema)
        self._last_mu = float(mu)
        return float(mu)

    def measurements(self) -> Measurements:
        """The latest measurements (what a rule-based controller sees), unnormalised."""
        if not self._ready:
            raise RuntimeError("call reset() first")
        if self._meas is None:
            o = self._o
            self._meas = Measurements(o[O_T], np.array(o[O_W:O_W + 2]), o[O_VMEAS], o[O_AMEAS],
                                      np.array(o[O_P:O_P + 2]), o[O_MU],
                                      wheel_speed_time_s=self._t_wheel if self._car else None,
                                      mu_valid=self._mu_valid if self.mode == "estimated" else None,
                                      mu_std=self._mu_std if self.mode == "estimated" else None,
                                      mu_used=self._util_ema if self.mode == "estimated" else None)
        return self._meas

    def _info(self) -> dict[str, Any]:
        o = self._o
        with scoring():
            tr = self.truth
            info: dict[str, Any] = {
                "time_s": o[O_T],
                "distance_m": tr.distance_m,
                "speed_mps": tr.speed_mps,
                "slip": tr.slip,
                "surface": self._names[int(o[O_SEG])],
                "mu_info": o[O_MU],
                **self._sim.info_const,
            }
        if self.mode == "estimated":
            info["mu_valid"] = self._mu_valid
            info["mu_std"] = self._mu_std
        if o[O_TERM]:
            info["stopping_distance_m"] = o[O_STOPX]
            info["stopping_time_s"] = o[O_STOPT]
        return info

    # -- gym API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        opts = dict(options or {})
        unknown = set(opts) - {"plant"}
        if unknown:
            raise ConfigError(f"unknown ABSEnv reset options {sorted(unknown)}; known: ['plant']")
        choice = opts.get("plant", self.config["plant"])
        check_plant(choice)
        plant: Plant | None
        if choice == "population":
            plant = draw_plant(self.np_random)
        else:
            plant = cast("Plant | None", choice)
        self._sim = sim = self._sim_for(plant)
        self.truth.update(plant=plant if plant is not None else NOMINAL_PLANT, vehicle=sim.vehicle,
                          bound=sim.bound, oracle_mu=tuple(sim.oracle_mu))
        sim.vehicle.reset(self.v0_mps)
        if self.mode == "estimated":
            self._estimator = RealtimeEstimator(
                "fx", mu0=float(self.config["assumed_mu"]),
                change_points=self.config["estimator_change_points"])
        self._prev_w = None
        self._prev_t = -math.inf
        self._util_ema = 0.0
        self._last_mu = float(self.config["assumed_mu"])
        self._mu_valid, self._mu_std = False, math.inf
        self._speed_obs = None
        self._v_hat = self.v0_mps
        if self.config["speed_signal"] == "observer":
            bound: dict[str, Any] = {}
            if self.config["observer_speed_bound"]:
                # the car's nominal design data for the observer's upper speed bound (brake
                # gains, wheel inertia, tire file, axle loads): known to the car, not the state
                prm = self.params
                k_tr = prm.mass_kg * prm.cg_height_m / prm.wheelbase_m / 2.0
                bound = dict(tire=self.nominal_tire, brake_gain_nm_per_pa=prm.brakes.gains_nm_per_pa,
                             wheel_inertia_kgm2=prm.wheel_inertia_kgm2,
                             static_load_n=prm.static_axle_loads_n / 2.0,
                             load_transfer_kg=np.array([-k_tr, k_tr]))
            self._speed_obs = SpeedObserver(
                self.re_m, self.dt,
                accel_noise_mps2=max(self.config["accel_noise_mps2"], _OBSERVER_ACCEL_NOISE_FLOOR_MPS2), **bound)
        # the sensor noise of a whole episode at once (same stream as one draw per signal)
        self._noise = self.np_random.standard_normal((self._noise_rows, 2))
        self._k = 0
        self._t_wheel = 0.0
        if self._car:
            # the car sensors' own stream, drawn after the ideal noise (the ideal stream of
            # a seed is the same with either setting)
            rng = np.random.default_rng(int(self.np_random.integers(2 ** 63)))
            self._wheel_sensor = CanWheelSpeeds(2, self.re_m, rng=rng)
            self._pressure_sensor = PressureSensors(2, rng=rng)
            self._wheel_sensor.reset(0.0, np.full(2, self.v0_mps / self.re_m))
        if self._compiled:
            m = self._m
            if self._car:
                assert self._wheel_sensor is not None and self._pressure_sensor is not None
                m.start_car(0, self._wheel_sensor, self._pressure_sensor)
            if self._speed_obs is not None:
                m.start_observer(0, self._speed_obs)
            if self._estimator is not None:
                m.start_estimator(0, self._estimator, float(self.config["assumed_mu"]))
                m.feed_p[0] = _feed_params(self.params)
        obs = self._kernel(0, self._zero_action)
        self._ready = True
        return obs, self._info()

    def step(self, action: np.ndarray):
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        a = action if type(action) is np.ndarray else np.asarray(action, dtype=np.float64)
        if a.size != 2 or a.dtype.kind not in "fiu":
            raise InputError(f"action must be 2 finite values in [-1, 1], got {action!r}")
        k = self._k + 1
        if k >= self._noise.shape[0]:    # stepping on past max_time_s: draw more noise
            self._noise = self.np_random.standard_normal((self._noise_rows, 2))
            k = 0
        self._k = k
        obs = self._kernel(self.substeps, a.reshape(-1))
        o = self._o
        return obs, o[O_REWARD], bool(o[O_TERM]), bool(o[O_TRUNC]), self._info()

    def pressure_to_action(self, pressure_pa: np.ndarray) -> np.ndarray:
        """Inverse of the action mapping: pressure [Pa] (2,) -> action in [-1, 1] (float32)."""
        return (2.0 * np.asarray(pressure_pa) / self.p_max - 1.0).astype(np.float32)


# ---------------------------------------------------------------------------------------
# Compiled control step, shared with envs.abs_vec.ABSVecEnv
# ---------------------------------------------------------------------------------------

# per-vehicle outputs of step_kernel (row of N_OUT floats)
O_REWARD, O_TERM, O_TRUNC, O_T, O_X, O_V, O_SLIP, O_SEG, O_MU = 0, 1, 2, 3, 4, 5, 6, 8, 9
O_STOPX, O_STOPT, O_VMEAS, O_AMEAS, O_W, O_P, O_LOCKED = 10, 11, 12, 13, 14, 16, 18
N_OUT = 19

_OBSERVER_ACCEL_NOISE_FLOOR_MPS2 = 0.05
"""The speed observer's accelerometer-noise setting never below this [m/s^2] (ours: the
env's default accelerometer noise; an observer tuned for a quieter sensor than that
over-trusts the integrated acceleration). ABS-v0 and ABSVecEnv share it."""


_ACCEL_BIAS_MAX_G = 0.5   # largest accepted accelerometer offset (a 50 % grade is ~0.45 g)


def _check_accel_bias(bias: Any) -> None:
    """ValueError unless ``bias`` is a finite number of at most 0.5 g [m/s^2]."""
    if not (isinstance(bias, (int, float, np.floating, np.integer)) and not isinstance(bias, bool)
            and math.isfinite(bias) and abs(cast(float, bias)) <= _ACCEL_BIAS_MAX_G * G_MPS2):
        raise ConfigError(f"accel_bias_mps2 must be a finite offset within +/-{_ACCEL_BIAS_MAX_G} g "
                         f"[m/s^2], got {bias!r}")


def env_constants(p_max: float, speed_noise: float, accel_noise: float, lock_penalty: float,
                  max_time_s: float, dt_control: float, mode: str,
                  accel_bias: float = 0.0) -> np.ndarray:
    """The shared constants of :func:`step_kernel` (an array)."""
    return np.array([p_max, speed_noise, accel_noise, lock_penalty, max_time_s, dt_control,
                     _SPEED_RANGE, _ACCEL_RANGE_G * G_MPS2, _MU_RANGE, G_MPS2,
                     float(FRICTION_MODES.index(mode)), float(accel_bias)])


@njit(cache=True)
def step_kernel(n_steps, action, noise, k0, e, v0, mu_tab, onehot, obs, out, re_meas, w_hist,
                c, starts, road_k, rows, table, n_s, n_fz, buf, head, pres, x, v, ax, t, omega,
                stopped, stop_x, stop_t, fx_out, fz_out):  # pragma: no cover
    """One ABS control step of ``n`` vehicles, in place; returns 0, 1 (bad action), 2 (load).

    ``action`` (2n,) in [-1, 1] -> pressure ``(a+1)/2*p_max``; ``n_steps`` physics steps
    (:func:`tirenet.vehicle.longitudinal._integrate`); then per vehicle the measurement
    with the noise ``noise[k0 + i]`` (standard normals, speed and accelerometer; the
    accelerometer also gets the constant offset ``e[11]``), the
    observation ``obs`` (10n,), and ``out`` (N_OUT*n,): reward, terminated, truncated,
    true time, distance, speed and slip, road segment, friction information, stop
    distance and time, measured speed, acceleration, wheel spin and pressure, locked axles.
    ``e``: :func:`env_constants`; ``v0`` (n,); ``mu_tab`` (n, k) friction information per
    road segment; ``re_meas`` (n,) the rolling radius the car converts wheel spin to speed
    with (its nominal one; the plant's own is ``rows[:, 0]``); ``w_hist`` (n, h, 2): the
    wheel spin after each physics step of this call is written to ``w_hist[:, j]`` when
    ``h >= n_steps`` (the car sensors' frames), else nothing is recorded. The physics runs
    one step per :func:`_integrate` call (the same arithmetic as one call of ``n_steps``).
    The rest: :attr:`LongitudinalVehicle.kernel_args`.
    """
    n = x.shape[0]
    p_max, sd_v, sd_a, lock_pen, t_max, dt_c = e[0], e[1], e[2], e[3], e[4], e[5]
    v_rng, a_rng, mu_rng, g = e[6], e[7], e[8], e[9]
    a_bias = e[11]
    v_stop = c[2]
    n_seg = starts.shape[1]
    cmd = np.empty((n, 2))
    for i in range(n):
        for a in range(2):
            ai = float(action[2 * i + a])
            if not abs(ai) <= 1.0 + 1e-6:
                return 1
            cmd[i, a] = (min(max(ai, -1.0), 1.0) + 1.0) * 0.5 * p_max
    x0 = x.copy()
    record = w_hist.shape[1] >= n_steps
    for j in range(n_steps):
        if not _integrate(1, c, cmd, starts, road_k, rows, table, n_s, n_fz, buf, head,
                          pres, x, v, ax, t, omega, stopped, stop_x, stop_t, fx_out, fz_out):
            return 2
        if record:
            for i in range(n):
                w_hist[i, j, 0] = omega[i, 0]
                w_hist[i, j, 1] = omega[i, 1]
    for i in range(n):
        re = rows[i, 0]
        re_m = re_meas[i]
        v0i = v0[i]
        # sensors
        vm = v[i] + sd_v * noise[k0 + i, 0]
        am = ax[i] + a_bias + sd_a * noise[k0 + i, 1]
        vm = min(max(vm, 0.0), v_rng * v0i)
        am = min(max(am, -a_rng), a_rng)
        kk = 0
        while kk + 1 < n_seg and x[i] >= starts[i, kk + 1]:
            kk += 1
        mu = mu_tab[i, kk]
        # true slip and lock
        vg = max(v[i], v_stop)
        locked = 0
        o = N_OUT * i
        for a in range(2):
            s = (omega[i, a] * re - v[i]) / vg
            out[o + O_SLIP + a] = s
            if s < -0.5:
                locked += 1
            obs[10 * i + a] = min(max(omega[i, a] * re_m / v0i, 0.0), v_rng)
            obs[10 * i + 4 + a] = pres[i, a] / p_max
            out[o + O_W + a] = omega[i, a]
            out[o + O_P + a] = pres[i, a]
        obs[10 * i + 2] = vm / v0i
        obs[10 * i + 3] = am / g
        obs[10 * i + 6] = min(mu, mu_rng)
        for j in range(3):
            obs[10 * i + 7 + j] = onehot[j]
        moved = x[i] - x0[i]
        out[o + O_REWARD] = -moved / (v0i * dt_c) - lock_pen * locked
        term = stopped[i]
        out[o + O_TERM] = 1.0 if term else 0.0
        out[o + O_TRUNC] = 1.0 if (not term) and t[i] >= t_max - 1e-9 else 0.0
        out[o + O_T] = t[i]
        out[o + O_X] = x[i]
        out[o + O_V] = v[i]
        out[o + O_SEG] = kk
        out[o + O_MU] = mu
        out[o + O_STOPX] = stop_x[i]
        out[o + O_STOPT] = stop_t[i]
        out[o + O_VMEAS] = vm
        out[o + O_AMEAS] = am
        out[o + O_LOCKED] = locked
    return 0


def _feed_params(p: VehicleParams) -> np.ndarray:
    """The nominal car data of the estimator feed (envs._abs_meas.N_FP layout)."""
    st = p.static_axle_loads_n
    g = p.brakes.gains_nm_per_pa
    return np.array([g[0], g[1], p.wheel_inertia_kgm2, st[0], st[1], p.mass_kg, p.cg_height_m,
                     p.wheelbase_m])


class _MeasArrays:
    """Per-car arrays of :func:`envs._abs_meas.measure_kernel` for ``n`` cars (ABSEnv: 1)."""

    def __init__(self, n: int, car: bool, observer: bool, estimated: bool, hist: int,
                 window: int) -> None:
        self.n = n
        m_car, m_obs, m_est = (n if car else 1), (n if observer else 1), (n if estimated else 1)
        self.gens: Any = AM.make_generators(np.random.default_rng(0), n) if car else None
        self.car = np.zeros((m_car, AM.N_CAR))
        # the car sensors' settings (one for every car), a placeholder until start_car
        self.cc = AM.CarSensorConfig._make([0.0] * len(AM.CarSensorConfig._fields))
        self.obs_cfg = np.zeros((m_obs, _SO.N_OC))
        self.obs_st = np.zeros((m_obs, _SO.speed_observer_state_size(2)))
        self.obs_x = np.zeros((m_obs, 2))
        self.obs_p = np.zeros((m_obs, 2, 2))
        # the estimator's settings (one for every car), a placeholder until start_estimator
        self.est_cfg = EK.RealtimeConfig._make([0.0] * len(EK.RealtimeConfig._fields))
        self.est_buf = np.ones((m_est, 5, window))
        self.est_slip = np.zeros((m_est, window))
        self.est_st = np.zeros((m_est, EK.N_STATE))
        self.est_ef = np.zeros((m_est, EK.N_EF))
        self.feed_p = np.zeros((m_est, AM.N_FP))
        self.feed = np.zeros((m_est, AM.N_FD))
        self._args: tuple | None = None

    def args(self) -> tuple:
        """The per-car arguments of :func:`envs._abs_meas.measure_kernel`; with car sensors
        those of :func:`~envs._abs_meas.measure_kernel_car` (the generators first)."""
        rest = (self.car, self.cc, self.obs_cfg, self.obs_st, self.obs_x, self.obs_p,
                self.est_cfg, self.est_buf, self.est_slip, self.est_st, self.est_ef, self.feed_p,
                self.feed)
        return rest if self.gens is None else (self.gens, *rest)

    def run(self, n_steps: int, phys_dt: float, dt_ctrl: float, v_stop: float, p_max: float,
            use_obs: bool, use_est: bool, sel: np.ndarray, out: np.ndarray, obs: np.ndarray,
            w_hist: np.ndarray, v0: np.ndarray, re: np.ndarray) -> None:
        """One compiled measurement stage (with or without car sensors)."""
        args = self._args
        if args is None:                   # rebuilt when start_car/start_estimator replace a part
            args = self._args = self.args()
        kernel = AM.measure_kernel if self.gens is None else AM.measure_kernel_car
        kernel(n_steps, phys_dt, dt_ctrl, v_stop, p_max, _SPEED_RANGE, _MU_RANGE, use_obs,
               use_est, sel, out, obs, w_hist, v0, re, *args)

    def start_car(self, i: int, ws: CanWheelSpeeds, ps: PressureSensors) -> None:
        """Car ``i``'s sensors from freshly reset sensor objects (their generator goes on)."""
        AM.set_generator(self.gens, i, ws.rng)
        c = self.car[i]
        c[AM.CAR_W:AM.CAR_W + 2] = ws.value
        c[AM.CAR_T], c[AM.CAR_NEXT] = ws.t_frame, ws._next
        c[AM.CAR_SCALE:AM.CAR_SCALE + 2] = ps.scale
        sp = ws.spec
        self.cc = AM.CarSensorConfig(
            interval_shape=float(ws._k) if math.isfinite(ws._k) else 0.0,
            interval_scale_s=float(ws._theta), wheel_noise_mps=float(sp.noise_mps),
            wheel_lsb_mps=float(sp.resolution_mps), interval_mean_s=float(sp.interval_mean_s),
            pressure_noise_pa=float(ps.noise))
        self._args = None

    def start_observer(self, i: int, so: SpeedObserver) -> None:
        """Car ``i``'s speed observer from a fresh :class:`SpeedObserver` (no upper bound)."""
        self.obs_cfg[i] = so._cfg
        self.obs_st[i] = so.kernel_state(2)
        self.obs_x[i] = so.x
        self.obs_p[i] = so.P

    def start_estimator(self, i: int, est: RealtimeEstimator, mu0: float) -> None:
        """Car ``i``'s estimator from a fresh :class:`RealtimeEstimator` and the feed state."""
        cfg, buf, slip, st, ef = est.kernel_arrays()
        self.est_cfg = cfg
        self._args = None
        if buf.shape[1] != self.est_buf.shape[2]:
            self.est_buf = np.ones((self.est_buf.shape[0], 5, buf.shape[1]))
            self.est_slip = np.zeros((self.est_buf.shape[0], buf.shape[1]))
        self.est_buf[i], self.est_slip[i], self.est_st[i], self.est_ef[i] = buf, slip, st, ef
        self.feed[i] = 0.0
        self.feed[i, AM.FD_LAST_MU] = mu0


class Controller(Protocol):
    """A rule-based controller: ``reset()`` and ``act(Measurements) -> pressure [Pa] (2,)``."""

    def reset(self) -> None: ...

    def act(self, m: Measurements) -> np.ndarray: ...


def run_episode(env: gym.Env, controller: Controller, seed: int | None = None) -> dict[str, Any]:
    """Run one stop of a rule-based controller in an :class:`ABSEnv`.

    Parameters
    ----------
    env : gymnasium.Env
        An ``ABSEnv`` (possibly wrapped).
    controller : Controller
    seed : int, optional
        Passed to ``reset``.

    Returns
    -------
    dict
        ``stopping_distance_m`` (NaN if truncated), ``stopping_time_s``, ``bound_m``,
        ``ratio`` (distance/bound), ``stopped``, ``return``, ``locked_time_s`` (time with
        an axle's true slip below -0.5), ``steps``, ``max_slip`` (largest |slip|); the
        last two leave out the final step, which ends below ``v_stop``.
    """
    base: ABSEnv = env.unwrapped  # type: ignore[assignment]
    _, info = env.reset(seed=seed)
    controller.reset()
    total, steps, locked, max_slip = 0.0, 0, 0.0, 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        p = controller.act(base.measurements())
        _, r, terminated, truncated, info = env.step(base.pressure_to_action(np.clip(p, 0.0, base.p_max)))
        total += cast(float, r)  # the reward is a float
        steps += 1
        if terminated:      # the last step ends below v_stop, where wheels may lock
            break
        if np.any(info["slip"] < -0.5):
            locked += base.dt
        max_slip = max(max_slip, float(np.max(np.abs(info["slip"]))))
    dist = info.get("stopping_distance_m", float("nan"))
    return {
        "stopping_distance_m": dist,
        "stopping_time_s": info.get("stopping_time_s", float("nan")),
        "bound_m": info["bound_m"],
        "ratio": dist / info["bound_m"],
        "stopped": bool(terminated),
        "return": total,
        "locked_time_s": locked,
        "steps": steps,
        "max_slip": max_slip,
    }
