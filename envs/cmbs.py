"""``tirenet/CMBS-v0``: collision-mitigation braking behind a hard-braking lead car."""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle

from tirenet.control.cmbs import ABSUnitMonitor
from tirenet.friction_info import FRICTION_MODES
from tirenet.tire.surfaces import get_surface
from tirenet.tire.tables import braking_curve, load_tire
from tirenet.truth import Truth, scoring
from tirenet.vehicle.longitudinal import G_MPS2, VehicleParams
from tirenet.vehicle.plants import NOMINAL_TIRE, Plant, draw_plant
from tirenet.vehicle.point_mass import BrakeResponse, BrakingSlip, PointMass
from tirenet.vehicle.sensors import IMU, BodyAttitudeModel, IMUSpec, WheelSpeedSensors

from envs._config import check_count, check_number, check_plant, check_real
from tirenet.errors import ConfigError, InputError

__all__ = ["CMBSEnv", "FRICTION_MODES"]

"""Friction information this env can give (see ``friction_info`` in :class:`CMBSEnv`)."""

# The host's intelligent tire (front left): a 205/55R16 at the static corner load of the
# 1500 kg car of tirenet.vehicle.VehicleParams and 2.3 bar (the rig's default pressure,
# tirenet.sensing.rig.RunConditions).
_SENSOR_TIRE = "205/55R16"
_SENSOR_PRESSURE_PA = 2.3e5
# Wheel-speed based slip the car measures while cruising: 48-tooth sensor noise gives
# about 0.2 % (tirenet.vehicle.sensors); the classifier's slip input is drawn from it.
_CRUISE_SLIP_STD = 0.002
# The friction read from an ABS-regulated stop: the accelerometer's readings while the ABS
# unit regulates, averaged with a 0.5 s time constant (ours: a few ABS cycles, short enough
# to follow a friction change within a second); its standard deviation combines the
# accelerometer noise over the samples averaged, its bias (IMUSpec, 1 sigma) and a 3 %
# spread of the ABS efficiency (ours: "a few %", BrakeResponse).
_ABS_READ_TAU_S = 0.5
_ABS_ETA_SPREAD = 0.03
# Production host sensors (tirenet.vehicle.sensors): the IMU's accelerometer at its
# 100 Hz (IMUSpec: noise 0.015 g per sample, bias 0.01 g and scale 0.5 % at 1 sigma);
# the wheel-speed sensor of the front left wheel (48-tooth ring) read at the physics rate.
_IMU_PERIOD_S = 0.01
# Road grade drawn with road_grade="random": uniform +/-4 % (ours; within the 3-6 %
# maximum grades of freeways, AASHTO "A Policy on Geometric Design of Highways and
# Streets", 2011, section 8.2).
_GRADE_RANGE = 0.04
# Below this speed the rig simulator's revolution is too long for a useful chunk (ours).
_SENSE_MIN_SPEED_MPS = 3.0

# Radar noise: Bosch LRR3 long-range radar datasheet, range accuracy +/-0.1 m and
# speed accuracy +/-0.12 m/s; read as 1-sigma 0.05 m and 0.06 m/s (ours).
_RADAR_GAP_STD_M = 0.05
_RADAR_RATE_STD_MPS = 0.06
# Observation scales and termination limits (they also build the observation space).
_GAP_MAX_M = 200.0
_SPEED_MAX_MPS = 50.0
_MU_MAX = 2.5   # highest friction value accepted for mu_road / assumed_mu (as the other envs)
_DECEL_MAX_MPS2 = 15.0


def _curve_peak(tire, fz_n: float, mu_scale: float) -> float:
    """Longitudinal peak ``max |Fx|/Fz`` [-] of a tire's pure-slip curve at a load and scale."""
    return float(np.max(braking_curve(tire, fz_n, mu_scale)[1]))


class _PointMassVehicle(Vehicle):
    """highway-env vehicle whose longitudinal motion is a friction-limited :class:`PointMass`.

    highway-env's own kinematics (``speed += acceleration*dt``) know no friction;
    the road, lanes and rendering stay highway-env's.
    """

    def __init__(self, road: Road, x_m: float, speed_mps: float, mu_peak: float, dt_s: float,
                 brake: BrakeResponse, *, decel_gain: float = 1.0, grade_rad: float = 0.0) -> None:
        super().__init__(road, np.array([x_m, 0.0]), 0.0, speed_mps)
        self.dyn = PointMass(x_m, speed_mps, mu_peak, dt_s, brake, decel_gain=decel_gain,
                             grade_rad=grade_rad)
        self.command_mps2 = 0.0

    def act(self, action=None) -> None:  # commands are set by the env
        pass

    def step(self, dt: float) -> None:
        self.dyn.step(self.command_mps2)
        self.position = np.array([self.dyn.x_m, 0.0])
        self.speed = self.dyn.speed_mps
        self.on_state_update()


class CMBSEnv(AbstractEnv):
    """Collision-mitigation braking: the lead car brakes hard, the host's driver is unaware.

    Description
    -----------
    The paper's test (Singh & Taheri 2015, section 8): host and lead drive at
    27.8 m/s, 50 m apart, on one lane; at ``lead_brake_time_s`` the lead brakes
    with full force (its deceleration limited by the road friction); the host's
    driver does nothing, the host's brake is the agent's. Both cars are
    friction-limited point masses with brake build-up
    (:mod:`tirenet.vehicle.point_mass`) inside highway-env's road and
    rendering (highway-env itself has no friction model). Physics and
    collision detection run at ``simulation_frequency`` (200 Hz by default, the
    impact instant interpolated inside the step), the agent at
    ``policy_frequency`` (20 Hz).

    Action Space
    ------------
    ``Box(-1, 1, (1,), float32)``: host brake command, mapped linearly to
    0..``max_command_mps2`` (12 m/s^2) of deceleration demand.

    Observation Space
    -----------------
    ``Box(float32, (8,))``, all from what the host measures:

    ====  =====================================  ===========================
    idx   observation                            range
    ====  =====================================  ===========================
    0     radar gap / 200 m                      [0, 1]
    1     radar range rate / 50 m/s              [-1, 1]
    2     host speed / 50 m/s                    [0, 1]
    3     host deceleration / 15 m/s^2           [0, 1]
    4     friction the host is given [-]         [0, 2]
    5-7   one-hot friction mode: none, oracle,   {0, 1}
          estimated
    ====  =====================================  ===========================

    Rewards
    -------
    At a collision: ``-(v_rel_impact / 10 m/s)^2 - 1``; every step: ``-0.001 *
    (a_host / g)^2`` (a small braking-comfort cost). Avoiding the crash scores
    about zero.

    Starting State
    --------------
    Both cars at ``speed_mps``, gap ``gap_m`` (bumper to bumper), no braking.

    Episode End
    -----------
    Terminated at a collision or when both cars stand still; truncated after
    ``duration_s``.

    Arguments (``config``)
    ----------------------
    surface : str
        Catalogue surface (default ``"packed_snow"``).
    mu_road : float or None
        Road peak friction overriding the surface's (the paper uses 0.25).
    friction_info : {"none", "oracle", "estimated"}
        ``none``: the host is given ``assumed_mu``; ``oracle``: the true road mu;
        ``estimated``: what the host's intelligent tire tells: at reset, the
        inner-liner accelerometer signal of ``estimation_revolutions`` revolutions of
        cruising (the rig simulator, :func:`tirenet.sensing.rig.simulate_run`, on
        ``surface`` at ``speed_mps``, static load, free rolling) goes through the
        checkpoint's signal processing and CNN and the fusion's surface posterior
        (:class:`tirenet.classify.onboard.SurfaceFrictionSensor`); the host is given
        the fused friction, held through the event (a cruising car's tires carry no
        force information). Once the host brakes hard enough for its ABS to regulate
        (``PointMass.abs_active``, the flag an ABS unit reports), its measured
        deceleration tells the friction it is using, ``mu = a_meas / (eta_abs * g)``
        (``eta_abs``, the ABS efficiency of :class:`~tirenet.vehicle.point_mass.BrakeResponse`),
        which enters the same fusion as a force-based estimate, so the friction
        given follows the road from then on. The classifier knows
        the surface only through the signal: ``mu_road`` (an override of the
        friction, e.g. the paper's 0.25) is invisible to it, and the friction it
        gives is the catalogue friction of the classes it believes in.
    classifier : str or None
        CNN checkpoint folder for ``estimated`` (default: the shipped
        :data:`tirenet.checkpoint.DEFAULT_SURFACE_CNN`).
    estimation_revolutions : int
        Revolutions classified before the event (default 24, about 1.7 s at 100 km/h).
    assumed_mu : float
        Friction given in mode ``none`` (default 0.8, the paper's assumption).
    speed_mps, gap_m, lead_brake_time_s, duration_s : float
        Scenario (27.8 m/s, 50 m, 1.0 s, 20 s).
    radar_noise : bool
        Add radar noise (``self.np_random``).
    plant : None, "population" or Plant
        The host car the simulator drives: None, the nominal car and tire
        (exactly the earlier behaviour); ``"population"``, drawn at each reset from
        ``self.np_random`` (:func:`tirenet.vehicle.plants.draw_plant`); a
        :class:`~tirenet.vehicle.plants.Plant`, fixed. The plant sets the host's mass and
        brake gain (the nominal car's brake pressure for a commanded deceleration gives
        ``gain/mass`` times it), rolling radius (its wheel-speed sensor) and its tire's
        peak friction on the road (the plant tire's longitudinal peak at the plant's static
        corner load relative to the nominal tire's, times the road friction ``mu_road``,
        which is the nominal tire's). The controller and the estimators keep the nominal
        car. The lead car is the road friction's nominal car.
    road_grade : float or "random"
        Road grade (rise over run, positive uphill; default 0), or ``"random"``: uniform
        within +/-4 % drawn at each reset (both cars; gravity along the road acts on the
        braking cars, the friction limit has the ``cos(grade)``).
    host_sensors : None, "ideal" or "production"
        What observations 2-3 and the estimated friction are made of. ``"ideal"``: the
        host's true speed and deceleration (the earlier behaviour). ``"production"``: the
        host's own sensors (:mod:`tirenet.vehicle.sensors`): a longitudinal accelerometer
        (IMU spec: noise, bias, scale error, the body's pitch, at 100 Hz), a 48-tooth
        wheel-speed sensor on a wheel whose slip is the plant tire's at the used friction
        (:class:`~tirenet.vehicle.point_mass.BrakingSlip`), and the ABS unit's reference
        speed, slip and regulating flag computed from them
        (:class:`~tirenet.control.cmbs.ABSUnitMonitor`, nominal rolling radius). The host
        speed observed is the ABS unit's reference speed, the deceleration the
        accelerometer's. None (default): ``"production"`` with ``friction_info="estimated"``,
        ``"ideal"`` otherwise; benches comparing modes give ``"production"`` to all.
    simulation_frequency, policy_frequency : int
        Rates [Hz] (200, 20).

    Info keys
    ---------
    ``collision`` (bool), ``t_impact_s`` and ``v_rel_impact_mps`` (None until a
    collision), ``min_gap_m``, ``gap_m``, ``host_speed_mps``, ``lead_speed_mps``,
    ``host_decel_mps2``, ``mu_road``, ``mu_host`` (the host plant tire's peak friction on
    the road), ``road_grade``, ``mu_given``, ``friction_info``, ``time_s``;
    with ``estimated`` also ``mu_sigma`` (the fusion's standard deviation),
    ``surface_estimated`` (the most probable class) and ``revolutions_classified``.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        cfg.update(
            {
                "surface": "packed_snow",
                "mu_road": None,
                "friction_info": "none",
                "assumed_mu": 0.8,
                "speed_mps": 27.8,
                "gap_m": 50.0,
                "lead_brake_time_s": 1.0,
                "duration_s": 20.0,
                "radar_noise": True,
                "classifier": None,
                "estimation_revolutions": 24,
                "simulation_frequency": 200,
                "policy_frequency": 20,
                "brake": BrakeResponse(),
                "plant": None,
                "road_grade": 0.0,
                "host_sensors": None,
                "screen_width": 900,
                "screen_height": 120,
                "scaling": 4.0,
            }
        )
        return cfg

    # ------------------------------------------------------------------ configuration
    def configure(self, config: dict) -> None:
        """highway-env's ``configure``, then the checks of :meth:`_validate` (at construction,
        before highway-env's first ``reset`` uses the frequencies)."""
        super().configure(config)
        self._validate()

    def _validate(self) -> None:
        c = self.config
        try:
            get_surface(c["surface"])
        except KeyError as exc:
            raise ConfigError(str(exc).strip('"')) from None
        if c["friction_info"] not in FRICTION_MODES:
            raise ConfigError(f"unknown friction_info {c['friction_info']!r}; "
                             f"expected one of {FRICTION_MODES}")
        for key in ("speed_mps", "gap_m", "duration_s"):
            if not (isinstance(c[key], (int, float)) and c[key] > 0):
                raise ConfigError(f"{key} must be a number > 0, got {c[key]!r}")
        check_real("CMBSEnv", c, ("lead_brake_time_s", "mu_road", "assumed_mu", "simulation_frequency",
                                  "policy_frequency"), none_ok=("mu_road",))
        if c["speed_mps"] > _SPEED_MAX_MPS or c["gap_m"] > _GAP_MAX_M:
            raise ConfigError(f"speed_mps <= {_SPEED_MAX_MPS} and gap_m <= {_GAP_MAX_M} required")
        if c["lead_brake_time_s"] < 0:
            raise ConfigError("lead_brake_time_s must be >= 0")
        if c["mu_road"] is not None and not c["mu_road"] > 0:
            raise ConfigError(f"mu_road must be > 0, got {c['mu_road']!r}")
        if not (isinstance(c["estimation_revolutions"], int) and c["estimation_revolutions"] >= 3):
            raise ConfigError("estimation_revolutions must be an int >= 3 (the segmentation needs "
                             f"neighbouring revolutions), got {c['estimation_revolutions']!r}")
        if not c["assumed_mu"] > 0:
            raise ConfigError(f"assumed_mu must be > 0, got {c['assumed_mu']!r}")
        check_number("CMBSEnv", "speed_mps", c["speed_mps"], lo=0.0, lo_open=True)
        check_number("CMBSEnv", "gap_m", c["gap_m"], lo=0.0, lo_open=True)
        check_number("CMBSEnv", "duration_s", c["duration_s"], lo=0.0, lo_open=True)
        check_number("CMBSEnv", "lead_brake_time_s", c["lead_brake_time_s"], lo=0.0)
        check_number("CMBSEnv", "mu_road", c["mu_road"], lo=0.0, lo_open=True, hi=_MU_MAX,
                     none_ok=True)
        check_number("CMBSEnv", "assumed_mu", c["assumed_mu"], lo=0.0, lo_open=True, hi=_MU_MAX)
        check_count("CMBSEnv", "simulation_frequency", c["simulation_frequency"])
        check_number("CMBSEnv", "scaling", c["scaling"], lo=0.0, lo_open=True)  # rendering
        check_count("CMBSEnv", "screen_width", c["screen_width"])
        check_count("CMBSEnv", "screen_height", c["screen_height"])
        check_count("CMBSEnv", "policy_frequency", c["policy_frequency"])
        check_plant(c["plant"])
        if c["road_grade"] != "random":
            check_number("CMBSEnv", "road_grade", c["road_grade"], lo=-0.15, hi=0.15)
        if c["host_sensors"] not in (None, "ideal", "production"):
            raise ConfigError(f"host_sensors must be None, 'ideal' or 'production', got "
                              f"{c['host_sensors']!r}")
        if c["friction_info"] == "estimated" and c["host_sensors"] == "ideal":
            raise ConfigError("friction_info='estimated' reads the host's production sensors; "
                              "host_sensors='ideal' would hand it the true deceleration")
        sf, pf = c["simulation_frequency"], c["policy_frequency"]
        if sf < 100 or sf % pf:
            raise ConfigError("simulation_frequency must be >= 100 Hz and a multiple of policy_frequency")

    @property
    def mu_road(self) -> float:
        """The road's peak friction [-] for the nominal tire (hidden from the agent unless
        ``oracle``)."""
        c = self.config
        return float(c["mu_road"]) if c["mu_road"] is not None else get_surface(c["surface"]).mu_peak

    @property
    def mu_given(self) -> float:
        """The friction the host system is told [-]."""
        mode = self.config["friction_info"]
        if mode == "oracle":
            return self._mu_host        # the oracle is told the truth (its definition)
        if mode == "estimated":
            return self._estimate.mu
        return float(self.config["assumed_mu"])

    @property
    def production_sensors(self) -> bool:
        """True when the host observes through its production sensor models."""
        hs = self.config["host_sensors"]
        if hs is None:
            return self.config["friction_info"] == "estimated"
        return hs == "production"

    def _sensor(self):
        """The host's classifier + fusion, loaded once per env (ONNX Runtime session)."""
        from tirenet.checkpoint import DEFAULT_SURFACE_CNN
        from tirenet.classify.onboard import SurfaceFrictionSensor
        from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier

        folder = self.config["classifier"] or DEFAULT_SURFACE_CNN
        if getattr(self, "_sensor_obj", None) is None or self._sensor_folder != str(folder):
            self._sensor_obj = SurfaceFrictionSensor(OnnxSurfaceClassifier(folder))
            self._sensor_folder = str(folder)
        return self._sensor_obj

    def _sense_chunk(self, t0_s: float, speed_true: float, slip_true: float, speed_meas: float,
                     slip_meas: float, n_rev: int, at_s: float | None = None):
        """Simulate ``n_rev`` revolutions of the host's inner-liner signal and classify them.

        The simulator (the hardware's stand-in) gets the road, the true speed and the true
        slip; the sensor gets only the signal and the car's measured speed and slip.
        """
        from tirenet.sensing.rig import TIRES, RunConditions, simulate_run

        c, rng = self.config, self.np_random
        fz = self._host_mass_kg * G_MPS2 / 4.0
        cond = RunConditions(c["surface"], float(speed_true), fz_n=fz,
                             pressure_pa=_SENSOR_PRESSURE_PA, slip_ratio=float(slip_true),
                             tire=TIRES[_SENSOR_TIRE])
        run, _truth = simulate_run(cond, rng, n_rev=n_rev)   # the truth is not used
        out = self._sensor_obj.update(t0_s, run.radial, run.circumferential, run.fs_hz,
                                      speed_mps=float(speed_meas), slip_ratio=float(slip_meas),
                                      at_s=at_s)
        return out, run.duration_s

    def _estimate_friction(self):
        """Classify the cruise before the event (speed and slip as the wheel-speed sensor
        gives them: the nominal rolling radius on the plant's wheel, 0.2 % noise)."""
        c = self.config
        sensor = self._sensor()
        sensor.reset()
        t0, out = 0.0, None
        v_wheel = c["speed_mps"] * self._re_nominal / self._re_plant
        while sensor.revolutions < c["estimation_revolutions"]:
            slip_true = float(self.np_random.normal(0.0, _CRUISE_SLIP_STD))
            slip_meas = float(slip_true + self.np_random.normal(0.0, _CRUISE_SLIP_STD))
            v_meas = v_wheel * (1.0 + float(self.np_random.normal(0.0, _CRUISE_SLIP_STD)))
            res, dur = self._sense_chunk(t0, c["speed_mps"], slip_true, v_meas, slip_meas, 8)
            out = res or out
            t0 += dur
            if t0 > 60.0 and out is None:
                raise RuntimeError("the intelligent tire accepted no revolution in 60 s of signal")
        self._t_fusion0 = t0
        self._next_sense_s = 0.0
        return out

    def _sense_during_event(self) -> None:
        """The intelligent tire keeps classifying while the car drives (chunks of 4 revolutions,
        fed when each chunk is complete); at high slip the fusion's gate ignores it."""
        dyn = self.host.dyn
        if self.sim_time < self._next_sense_s or self._abs_unit.v_ref_mps < _SENSE_MIN_SPEED_MPS:
            return
        t_now = self._t_fusion0 + self.sim_time
        unit = self._abs_unit
        # while the ABS unit regulates, the tire is at its limit, outside the classifier's
        # free-rolling range: the fusion's slip gate is given the limit's slip (10 %)
        slip_meas = -0.1 if unit.active else -unit.slip
        out, dur = self._sense_chunk(t_now, dyn.speed_mps, -self._slip_true,
                                     unit.v_ref_mps, slip_meas, 4, at_s=t_now)
        self._next_sense_s = self.sim_time + dur
        if out is not None:
            self._estimate = out

    def _abs_friction_update(self) -> None:
        """Feed the fusion with the friction an ABS-regulated stop reveals (estimated mode):
        the accelerometer's specific force while the ABS unit reports regulation, averaged
        (``_ABS_READ_TAU_S``) with its standard deviation from the sensor spec."""
        unit = self._abs_unit
        if not unit.active or unit.v_ref_mps < 2.0:
            return
        scale = self.config["brake"].abs_efficiency * G_MPS2
        mu_obs = -self._accel_x / scale
        if self._abs_n == 0:
            self._abs_mean = mu_obs
        else:
            self._abs_mean += (1.0 - math.exp(-_IMU_PERIOD_S / _ABS_READ_TAU_S)) * (mu_obs - self._abs_mean)
        self._abs_n += 1
        spec = IMUSpec()
        n_eff = min(self._abs_n, _ABS_READ_TAU_S / _IMU_PERIOD_S)
        sd = math.sqrt((spec.accel_noise_mps2 / scale) ** 2 / n_eff + (spec.accel_bias_sigma_mps2 / scale) ** 2
                       + (_ABS_ETA_SPREAD * self._abs_mean) ** 2)
        out = self._sensor_obj.fusion.update(self._t_fusion0 + self.sim_time,
                                             estimates={"fx": (self._abs_mean, sd)},
                                             slip_ratio=-0.1)
        self._estimate = out

    def define_spaces(self) -> None:
        # highway-env calls this at every reset: build the spaces once, so that a seeded
        # action_space (env.action_space.seed(...)) keeps its generator
        if getattr(self, "_spaces_built", False):
            return
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        low = np.array([0, -1, 0, 0, 0, 0, 0, 0], dtype=np.float32)
        high = np.array([1, 1, 1, 1, 2, 1, 1, 1], dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.observation_type = self  # observe() below
        self.action_type = None
        self._spaces_built = True

    # ------------------------------------------------------------------ scene
    def _host_plant(self) -> Plant | None:
        p = self.config["plant"]
        if p == "population":
            return draw_plant(self.np_random)
        return p

    def _setup_plant(self, plant: Plant | None) -> tuple[float, float]:
        """Host parameters of the plant; returns ``(decel_gain, mu_host)``."""
        nom = VehicleParams()
        self._re_nominal = float(nom.rolling_radius_m(load_tire(NOMINAL_TIRE)))
        self._plant = plant
        if plant is None or plant.is_nominal:
            self._host_mass_kg = nom.mass_kg
            self._re_plant = self._re_nominal
            self._host_tire = load_tire(NOMINAL_TIRE)
            self._host_fz = nom.mass_kg * G_MPS2 / 4.0
            return 1.0, self.mu_road
        vp = plant.vehicle_params(nom)
        b, bn = vp.brakes, nom.brakes
        gain = ((b.gain_front_nm_per_pa + b.gain_rear_nm_per_pa)
                / (bn.gain_front_nm_per_pa + bn.gain_rear_nm_per_pa))
        self._host_mass_kg = vp.mass_kg
        self._re_plant = float(cast(float, vp.effective_radius_m))
        self._host_tire = plant.tire_model()
        self._host_fz = vp.mass_kg * G_MPS2 / 4.0
        return gain / plant.mass_factor, self.mu_road * self._peak_ratio()

    def _road_scale(self) -> float:
        """The road's friction scale on the nominal tire (the catalogue's, or the one that
        gives the nominal tire ``mu_road``)."""
        c = self.config
        nom_fz = VehicleParams().mass_kg * G_MPS2 / 4.0
        if c["mu_road"] is None:
            return get_surface(c["surface"]).mf_mu_scale
        return float(c["mu_road"]) / _curve_peak(load_tire(NOMINAL_TIRE), nom_fz, 1.0)

    def _peak_ratio(self) -> float:
        s = self._road_scale()
        nom_fz = VehicleParams().mass_kg * G_MPS2 / 4.0
        return (_curve_peak(self._host_tire, self._host_fz, s)
                / _curve_peak(load_tire(NOMINAL_TIRE), nom_fz, s))

    def _reset(self) -> None:
        self._validate()
        c = self.config
        dt = 1.0 / c["simulation_frequency"]
        plant = self._host_plant()
        grade = c["road_grade"]
        grade = float(self.np_random.uniform(-_GRADE_RANGE, _GRADE_RANGE)) if grade == "random" else float(grade)
        self._grade_rad = math.atan(grade)
        gain, self._mu_host = self._setup_plant(plant)
        self.road = Road(network=RoadNetwork.straight_road_network(lanes=1, length=2000.0),
                         np_random=self.np_random, record_history=False)
        x0 = 20.0
        self.host = _PointMassVehicle(self.road, x0, c["speed_mps"], self._mu_host, dt, c["brake"],
                                      decel_gain=gain, grade_rad=self._grade_rad)
        self.lead = _PointMassVehicle(self.road, x0 + c["gap_m"] + Vehicle.LENGTH, c["speed_mps"],
                                      self.mu_road, dt, c["brake"], grade_rad=self._grade_rad)
        self.road.vehicles = [self.host, self.lead]
        self.controlled_vehicles = [self.host]
        self.sim_time = 0.0
        self.collision = False
        self.t_impact: float | None = None
        self.v_rel_impact: float | None = None
        self.min_gap = self._gap()
        self._slip_true = 0.0
        if self.production_sensors:
            srng = np.random.default_rng(int(self.np_random.integers(2**63)))
            self._imu = IMU(IMUSpec(), rng=srng)
            self._wss = WheelSpeedSensors(1, rng=srng)
            w0 = c["speed_mps"] / self._re_plant
            self._wss.reset(np.array([w0]))
            self._body = BodyAttitudeModel()
            self._abs_unit = ABSUnitMonitor(self._re_nominal)
            self._abs_unit.reset(w0)
            self._slip_model = BrakingSlip.from_tire(self._host_tire, self._host_fz,
                                                     self._road_scale())
            self._accel_x = 0.0
            self._abs_n, self._abs_mean = 0, 0.0
            self._next_imu_s = 0.0
            self._measure(0.0)
        self.truth = Truth("CMBSEnv", mu_road=self.mu_road, mu_host=self._mu_host,
                           plant=plant, road_grade=grade)
        self._update_truth()
        if c["friction_info"] == "estimated":
            self._estimate = self._estimate_friction()

    def set_mu_road(self, mu: float) -> None:
        """Change the road's friction now (both cars; simulator side, for tests of what the
        estimate follows). ``mu`` is the nominal tire's [-]; the host's tire keeps its
        ratio to it."""
        check_number("CMBSEnv", "mu", mu, lo=0.0, lo_open=True, hi=_MU_MAX)
        ratio = self._mu_host / self.mu_road
        self.config["mu_road"] = float(mu)
        self._mu_host = float(mu) * ratio
        self.host.dyn.mu_peak = self._mu_host
        self.lead.dyn.mu_peak = float(mu)
        if self.production_sensors:
            self._slip_model = BrakingSlip.from_tire(self._host_tire, self._host_fz,
                                                     self._road_scale())
        self.truth.update(mu_road=self.mu_road, mu_host=self._mu_host)

    def _update_truth(self) -> None:
        self.truth.update(host_speed_mps=self.host.dyn.speed_mps, lead_speed_mps=self.lead.dyn.speed_mps,
                          host_decel_mps2=self.host.dyn.decel_mps2, gap_m=self._gap(),
                          abs_regulating=self.host.dyn.abs_active, wheel_slip=self._slip_true)

    def _measure(self, dt: float) -> None:
        """The host's production sensors after a physics step of ``dt`` [s] (simulator side:
        the sensor models read the physics; what leaves is measurements)."""
        dyn = self.host.dyn
        cap = dyn.max_decel_mps2 / dyn.brake.abs_efficiency      # mu*g*cos(grade)
        self._slip_true = self._slip_model.slip(dyn.brake_decel_mps2 / cap, dyn.abs_active,
                                                self.sim_time) if dyn.speed_mps > 0 else 0.0
        if dt > 0:
            omega = dyn.speed_mps * (1.0 - self._slip_true) / self._re_plant
            self._wss.advance(np.array([omega]), dt)
        if self.sim_time >= self._next_imu_s - 1e-9:
            self._next_imu_s += _IMU_PERIOD_S
            _roll, pitch, _rr, pr = self._body.step(-dyn.decel_mps2, 0.0, _IMU_PERIOD_S)
            im = self._imu.measure(ax_kin=-dyn.decel_mps2, ay_kin=0.0, yaw_rate=0.0,
                                   grade_rad=self._grade_rad, pitch_rad=pitch, pitch_rate=pr)
            self._accel_x = float(im.accel_mps2[0])
            self._imu_new = True
        else:
            self._imu_new = False
        if dt > 0:
            w_meas = float(self._wss.read()[0])
            self._abs_unit.update(w_meas, self._accel_x, self.host.command_mps2 > 0.0, dt)

    def _gap(self) -> float:
        return self.lead.dyn.x_m - self.host.dyn.x_m - Vehicle.LENGTH

    # ------------------------------------------------------------------ stepping
    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (1,) or not np.all(np.isfinite(a)):
            raise InputError(f"action must be one finite number in [-1, 1], got {action!r}")
        u = float(np.clip(a[0], -1.0, 1.0))
        self.host.command_mps2 = 0.5 * (u + 1.0) * self.config["brake"].max_command_mps2
        return super().step(action)

    def _simulate(self, action=None) -> None:
        c = self.config
        dt = 1.0 / c["simulation_frequency"]
        prod = self.production_sensors
        for _ in range(int(c["simulation_frequency"] // c["policy_frequency"])):
            if self.collision:
                break
            self.lead.command_mps2 = math.inf if self.sim_time >= c["lead_brake_time_s"] else 0.0
            g0 = self._gap()
            vrel0 = self.host.speed - self.lead.speed
            self.road.step(dt)
            self.sim_time += dt
            self.steps += 1
            if prod:
                self._measure(dt)
            if c["friction_info"] == "estimated":
                self._sense_during_event()
                if self._imu_new:
                    self._abs_friction_update()
            g1 = self._gap()
            self.min_gap = min(self.min_gap, max(g1, 0.0))
            if g1 <= 0.0:
                f = g0 / (g0 - g1) if g0 > g1 else 1.0
                vrel1 = self.host.speed - self.lead.speed
                self.collision = True
                self.t_impact = self.sim_time - dt + f * dt
                self.v_rel_impact = vrel0 + f * (vrel1 - vrel0)
                self.host.crashed = self.lead.crashed = True
        self._update_truth()

    def observe(self) -> np.ndarray:
        """The observation vector (see the class docstring)."""
        gap, rate = self._gap(), self.lead.speed - self.host.speed
        if self.config["radar_noise"]:
            gap += self.np_random.normal(0.0, _RADAR_GAP_STD_M)
            rate += self.np_random.normal(0.0, _RADAR_RATE_STD_MPS)
        if self.production_sensors:
            v_host, a_host = self._abs_unit.v_ref_mps, -self._accel_x
        else:
            v_host, a_host = self.host.speed, self.host.dyn.decel_mps2
        mode = self.config["friction_info"]
        obs = np.array(
            [gap / _GAP_MAX_M, rate / _SPEED_MAX_MPS, v_host / _SPEED_MAX_MPS,
             a_host / _DECEL_MAX_MPS2, self.mu_given,
             mode == "none", mode == "oracle", mode == "estimated"],
            dtype=np.float32,
        )
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    def _reward(self, action) -> float:
        with scoring():
            comfort = -0.001 * (self.truth.host_decel_mps2 / G_MPS2) ** 2
        if self.collision:
            # set together with collision = True
            return comfort - 1.0 - (cast(float, self.v_rel_impact) / 10.0) ** 2
        return comfort

    def _is_terminated(self) -> bool:
        return self.collision or (self.host.speed <= 0.0 and self.lead.speed <= 0.0)

    def _is_truncated(self) -> bool:
        return self.sim_time >= self.config["duration_s"] - 1e-9

    def _info(self, obs, action=None) -> dict:
        with scoring():
            tr = self.truth
            info = {
                "collision": self.collision,
                "t_impact_s": self.t_impact,
                "v_rel_impact_mps": self.v_rel_impact,
                "min_gap_m": self.min_gap,
                "gap_m": tr.gap_m,
                "host_speed_mps": tr.host_speed_mps,
                "lead_speed_mps": tr.lead_speed_mps,
                "host_decel_mps2": tr.host_decel_mps2,
                "mu_road": tr.mu_road,
                "mu_host": tr.mu_host,
                "road_grade": tr.road_grade,
                "mu_given": self.mu_given,
                "friction_info": self.config["friction_info"],
                "time_s": self.sim_time,
            }
        if self.config["friction_info"] == "estimated":
            info.update({"mu_sigma": self._estimate.sigma, "surface_estimated": self._estimate.surface,
                         "revolutions_classified": self._sensor_obj.revolutions})
        return info

    def run_controller(self, controller, seed: int | None = None) -> dict:
        """Run a :class:`~tirenet.control.cmbs.CMBSController` in the env; returns the final info.

        The controller sees only the observation (radar gap and range rate, host
        speed and deceleration, the friction it is given).
        """
        obs, info = self.reset(seed=seed)
        mu_start = float(info["mu_given"])
        controller.reset()
        dt = 1.0 / self.config["policy_frequency"]
        a_max = self.config["brake"].max_command_mps2
        stages: list[str] = []
        trace: dict[str, list[Any]] = {"t_s": [], "gap_m": [], "host_speed_mps": [], "lead_speed_mps": [], "stage": []}
        done = False
        while not done:
            gap, rate = obs[0] * _GAP_MAX_M, obs[1] * _SPEED_MAX_MPS
            v, a_host, mu = obs[2] * _SPEED_MAX_MPS, obs[3] * _DECEL_MAX_MPS2, float(obs[4])
            cmd = controller.act(gap, rate, v, a_host, mu, dt)
            u = 2.0 * min(cmd, a_max) / a_max - 1.0
            obs, _r, term, trunc, info = self.step(np.array([u], dtype=np.float32))
            stages.append(controller.stage)
            for key, val in (("t_s", info["time_s"]), ("gap_m", info["gap_m"]),
                             ("host_speed_mps", info["host_speed_mps"]),
                             ("lead_speed_mps", info["lead_speed_mps"]), ("stage", controller.stage)):
                trace[key].append(val)
            done = term or trunc
        info = dict(info)
        info["mu_given_start"] = mu_start
        info["stage_onset_s"] = {
            s: next((trace["t_s"][i] for i, x in enumerate(stages) if x == s), None)
            for s in ("warning", "light", "strong")
        }
        info["trace"] = trace
        return info


def run_cmbs_episode(env: CMBSEnv, controller, seed: int | None = None) -> dict:
    """Run a :class:`~tirenet.control.cmbs.CMBSController` in the env (:meth:`CMBSEnv.run_controller`)."""
    return env.run_controller(controller, seed=seed)
