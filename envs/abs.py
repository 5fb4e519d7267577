"""Straight-line ABS braking environment ``tirenet/ABS-v0``."""

from __future__ import annotations

import math
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from tirenet.control.abs import Measurements
from tirenet.estimation.realtime import RealtimeEstimator
from tirenet.tire.surfaces import SURFACES, get_surface
from tirenet.vehicle.longitudinal import (
    G_MPS2,
    LongitudinalVehicle,
    RoadProfile,
    VehicleParams,
    stopping_bound,
)

__all__ = ["ABSEnv", "run_episode", "FRICTION_MODES"]

FRICTION_MODES = ("none", "oracle", "estimated")

# sensor ranges: the observation bounds and the saturation of the signals (cartpole style)
_SPEED_RANGE = 1.5      # wheel / vehicle speed signals in [0, 1.5*v0]
_ACCEL_RANGE_G = 2.0    # accelerometer range +/- 2 g
_MU_RANGE = 2.5         # friction information in [0, 2.5] (the estimator's upper bound)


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

    The signals saturate at these bounds like sensors at the end of their range.
    The **vehicle-speed signal is the true speed plus Gaussian noise**
    (``speed_noise_mps``): a stand-in for the vehicle-state observer of a later
    issue. The accelerometer has ``accel_noise_mps2`` noise.

    Friction information (``friction_info``):

    - ``"none"``: a fixed assumed friction ``assumed_mu`` (default 0.8);
    - ``"oracle"``: the tire's true peak friction on the surface under the car,
      ``max|Fx|/Fz`` of the scaled MF tire at the mean static tire load ``m*g/4``
      (catalogue scaling ``mf_mu_scale``); it changes at a friction jump;
    - ``"estimated"``: tirenet's :class:`~tirenet.estimation.RealtimeEstimator`
      (``"fx"`` mode) fed once per control step and axle with what the car computes:
      ``Fx = -(gain*p_meas + I*domega_meas/dt)/Re`` (the wheel's moment balance),
      ``Fz`` = static load + load transfer from the measured deceleration, slip from
      the wheel speed and the vehicle-speed signal. Points from a wheel turning
      slower than 10% of the vehicle-speed signal (brake torque not transmitted) are
      not fed.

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
    speed_noise_mps=0.05, accel_noise_mps2=0.05, substeps=10, physics_dt=1e-3,
    max_time_s=10.0, lock_penalty=0.5, vehicle=None, tire=None)``; see
    :meth:`default_config`. Unknown surfaces, non-positive speeds, unknown friction
    modes raise ValueError.

    ## info

    ``time_s``, ``distance_m`` (so far), ``speed_mps`` (true), ``slip`` (true slip,
    (front, rear)), ``surface`` (name under the car), ``mu_info`` (the friction
    information observed), ``bound_m`` (``v0^2/(2*g*mu_peak) + v0*t_delay``, piecewise
    for a jump, see :func:`tirenet.vehicle.stopping_bound`: ``mu_peak`` is the
    vehicle-level peak deceleration/g of the tire under load transfer, ``t_delay`` the
    brake actuator's dead time), ``mu_peak`` (per road surface), ``t_delay_s``, and,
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
            "accel_noise_mps2": 0.05,
            "substeps": 10,
            "physics_dt": 1.0e-3,
            "max_time_s": 10.0,
            "lock_penalty": 0.5,
            "v_stop_mps": 1.0,
            "vehicle": None,
            "tire": None,
        }

    def __init__(self, **options: Any) -> None:
        cfg = self.default_config()
        unknown = set(options) - set(cfg)
        if unknown:
            raise ValueError(f"unknown ABSEnv options {sorted(unknown)}; known: {sorted(cfg)}")
        cfg.update(options)
        self.config = cfg
        for key in ("surface", "surface_after"):
            name = cfg[key]
            if name is None and key == "surface_after":
                continue
            if name not in SURFACES:
                raise ValueError(f"{key}={name!r} is not a catalogue surface; known: {', '.join(SURFACES)}")
        if not (isinstance(cfg["v0_kmh"], (int, float)) and math.isfinite(cfg["v0_kmh"])
                and cfg["v0_kmh"] * (1 / 3.6) > cfg["v_stop_mps"]):
            raise ValueError(f"v0_kmh must be a finite speed above v_stop "
                             f"({cfg['v_stop_mps'] * 3.6:.1f} km/h), got {cfg['v0_kmh']}")
        if cfg["friction_info"] not in FRICTION_MODES:
            raise ValueError(f"friction_info must be one of {FRICTION_MODES}, got {cfg['friction_info']!r}")
        if (cfg["surface_after"] is None) != (cfg["jump_at_m"] is None):
            raise ValueError("a jump-mu road needs both surface_after and jump_at_m")
        if not (0.0 < cfg["assumed_mu"] <= _MU_RANGE):
            raise ValueError(f"assumed_mu must be in (0, {_MU_RANGE}], got {cfg['assumed_mu']}")
        for key in ("speed_noise_mps", "accel_noise_mps2", "lock_penalty"):
            if not cfg[key] >= 0:
                raise ValueError(f"{key} must be >= 0, got {cfg[key]}")
        if int(cfg["substeps"]) < 1 or not cfg["max_time_s"] > 0:
            raise ValueError("substeps must be >= 1 and max_time_s > 0")

        road = (RoadProfile.uniform(cfg["surface"]) if cfg["surface_after"] is None
                else RoadProfile.jump(cfg["surface"], cfg["surface_after"], float(cfg["jump_at_m"])))
        self.vehicle = LongitudinalVehicle(cfg["vehicle"] or VehicleParams(), road, 1,
                                           tire=cfg["tire"], dt=cfg["physics_dt"],
                                           v_stop_mps=cfg["v_stop_mps"])
        self.params: VehicleParams = self.vehicle.params
        self.v0_mps = float(cfg["v0_kmh"]) / 3.6
        self.substeps = int(cfg["substeps"])
        self.dt = self.substeps * self.vehicle.dt
        self.p_max = self.params.brakes.p_max_pa
        self.mode = cfg["friction_info"]
        bound = stopping_bound(self.vehicle, self.v0_mps)
        self.bound = bound
        # oracle: the tire's peak friction max|Fx|/Fz per surface at the mean static load
        fz_ref = np.array([self.params.mass_kg * G_MPS2 / 4.0])
        self._oracle_mu = [float(self.vehicle.tire_table.peak_brake_force(k, fz_ref)[0][0] / fz_ref[0])
                           for k in range(len(road.surfaces))]

        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        low = np.array([0, 0, 0, -_ACCEL_RANGE_G, 0, 0, 0, 0, 0, 0], dtype=np.float32)
        high = np.array([_SPEED_RANGE] * 3 + [_ACCEL_RANGE_G, 1, 1, _MU_RANGE, 1, 1, 1],
                        dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._onehot = np.eye(3, dtype=np.float32)[FRICTION_MODES.index(self.mode)]
        self._estimator: RealtimeEstimator | None = None
        self._meas: Measurements | None = None

    # -- signals -----------------------------------------------------------------------
    def _measure(self) -> Measurements:
        veh, cfg, rng = self.vehicle, self.config, self.np_random
        v_meas = float(veh.vx_mps[0] + cfg["speed_noise_mps"] * rng.standard_normal())
        a_meas = float(veh.ax_mps2[0] + cfg["accel_noise_mps2"] * rng.standard_normal())
        v_meas = float(np.clip(v_meas, 0.0, _SPEED_RANGE * self.v0_mps))
        a_meas = float(np.clip(a_meas, -_ACCEL_RANGE_G * G_MPS2, _ACCEL_RANGE_G * G_MPS2))
        w = veh.omega_radps[0].copy()
        p = veh.pressure_pa[0].copy()
        mu = self._friction_info(w, v_meas, a_meas, p)
        return Measurements(float(veh.t_s[0]), w, v_meas, a_meas, p, mu)

    def _friction_info(self, w: np.ndarray, v_meas: float, a_meas: float, p: np.ndarray) -> float:
        if self.mode == "none":
            return float(self.config["assumed_mu"])
        if self.mode == "oracle":
            return self._oracle_mu[int(self.vehicle.road.index(self.vehicle.x_m)[0])]
        est = self._estimator
        assert est is not None
        prev = self._meas
        mu = self._last_mu
        if prev is not None and v_meas > self.vehicle.v_stop_mps:
            re = self.vehicle.re_m
            domega = (w - prev.wheel_speed_radps) / self.dt
            fx = -(self.params.brakes.gains_nm_per_pa * p + self.params.wheel_inertia_kgm2 * domega) / re
            fz = self.params.axle_loads_n(min(a_meas, 0.0)) / 2.0
            slip = (w * re - v_meas) / v_meas
            for a in range(2):
                if w[a] * re > 0.1 * v_meas and fz[a] > 0:
                    mu = est.update(float(slip[a]), float(fx[a]), float(fz[a])).mu
        self._last_mu = float(mu)
        return float(mu)

    def _obs(self, m: Measurements) -> np.ndarray:
        re, v0 = self.vehicle.re_m, self.v0_mps
        obs = np.empty(10, dtype=np.float32)
        obs[0:2] = np.clip(m.wheel_speed_radps * re / v0, 0.0, _SPEED_RANGE)
        obs[2] = m.speed_mps / v0
        obs[3] = m.accel_mps2 / G_MPS2
        obs[4:6] = m.pressure_pa / self.p_max
        obs[6] = min(m.mu, _MU_RANGE)
        obs[7:] = self._onehot
        return obs

    def measurements(self) -> Measurements:
        """The latest measurements (what a rule-based controller sees), unnormalised."""
        if self._meas is None:
            raise RuntimeError("call reset() first")
        return self._meas

    def _info(self) -> dict[str, Any]:
        veh = self.vehicle
        info: dict[str, Any] = {
            "time_s": float(veh.t_s[0]),
            "distance_m": float(veh.x_m[0]),
            "speed_mps": float(veh.vx_mps[0]),
            "slip": veh.slip()[0].copy(),
            "surface": veh.road.surface_at(float(veh.x_m[0])).name,
            "mu_info": self._meas.mu if self._meas else float("nan"),
            "bound_m": self.bound.distance_m,
            "mu_peak": self.bound.mu_peak,
            "t_delay_s": self.bound.t_delay_s,
        }
        if veh.stopped[0]:
            info["stopping_distance_m"] = float(veh.stop_distance_m[0])
            info["stopping_time_s"] = float(veh.stop_time_s[0])
        return info

    # -- gym API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.vehicle.reset(self.v0_mps)
        if self.mode == "estimated":
            self._estimator = RealtimeEstimator("fx", mu0=float(self.config["assumed_mu"]))
        self._meas = None
        self._last_mu = float(self.config["assumed_mu"])
        self._meas = self._measure()
        return self._obs(self._meas), self._info()

    def step(self, action: np.ndarray):
        if self._meas is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1.0 + 1e-6):
            raise ValueError(f"action must be 2 finite values in [-1, 1], got {action!r}")
        cmd = (np.clip(a, -1.0, 1.0) + 1.0) * 0.5 * self.p_max
        veh = self.vehicle
        x0 = float(veh.x_m[0])
        veh.step(cmd[None, :], self.substeps)
        self._meas = self._measure()
        moved = float(veh.x_m[0]) - x0
        locked = int(np.sum(veh.slip()[0] < -0.5))
        reward = -moved / (self.v0_mps * self.dt) - self.config["lock_penalty"] * locked
        terminated = bool(veh.stopped[0])
        truncated = (not terminated) and veh.t_s[0] >= self.config["max_time_s"] - 1e-9
        return self._obs(self._meas), float(reward), terminated, bool(truncated), self._info()

    def pressure_to_action(self, pressure_pa: np.ndarray) -> np.ndarray:
        """Inverse of the action mapping: pressure [Pa] (2,) -> action in [-1, 1] (float32)."""
        return (2.0 * np.asarray(pressure_pa) / self.p_max - 1.0).astype(np.float32)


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
        total += r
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
