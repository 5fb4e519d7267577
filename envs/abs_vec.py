"""Batched ``tirenet/ABS-v0`` for training: a stable-baselines3 ``VecEnv`` of n vehicles.

:class:`ABSVecEnv` runs ``num_envs`` cars of :class:`envs.abs.ABSEnv` in one compiled
call per control step (:func:`envs.abs.step_kernel`, which runs the physics loop of
:class:`tirenet.vehicle.LongitudinalVehicle`: the same kernels as ABS-v0, not a copy).
Observation and action spaces, reward, termination and truncation are those of ABS-v0.

Differences from a ``DummyVecEnv`` of ABS-v0:

- each vehicle is reset automatically when its episode ends, SB3 style: ``dones[i]`` is
  True, ``infos[i]["terminal_observation"]`` holds its last observation,
  ``infos[i]["TimeLimit.truncated"]`` tells truncation, and ``obs[i]`` is the first
  observation of the next episode;
- the conditions of each episode (surface, jump-mu road, initial speed, mass) are drawn
  per vehicle (domain randomisation) from a ``numpy.random.Generator`` seeded by
  ``seed()`` (or ``seed=``), which also draws the sensor noise;
- ``friction_info`` is ``"none"``, ``"oracle"`` or ``"estimated"`` (the
  RealtimeEstimator of ABS-v0, same window, update rate and feed, inside the compiled
  step, :mod:`envs._abs_meas`); ``speed_signal="observer"`` and ``sensors="car"`` as in
  ABS-v0 (the observer without its upper speed bound, which is not batched);
- with any of these three (estimated friction, observer, car sensors) every episode of
  every car draws its noise as ``ABSEnv.reset(seed=s)`` does, from its own episode seed
  ``s`` (the sampler's ``"seed"`` key, else drawn from the env's generator): a car's
  episode is then the scalar env's for the same seed, plant and conditions (to rounding;
  ``tests/test_abs_vec.py``). Without them the noise stream is the env's own generator for every car (the
  stream of the env before per-episode seeds);
- infos are empty dicts except at an episode's end (``terminal_observation``,
  ``TimeLimit.truncated``, ``stopping_distance_m``, ``stopping_time_s``, ``conditions``),
  and there is no ``bound_m`` per step (see :meth:`ABSVecEnv.bound`);
- ``plant``: None (the nominal car, as before) or one fixed
  :class:`~tirenet.vehicle.plants.Plant` driven by every sub-env (its tire, brake gains,
  mass, CoG height and rolling radius; a ``mass_kg`` draw scales the plant's mass by
  ``mass_kg / nominal mass``). ``"population"`` (a plant per sub-env) is refused: the
  batched kernel shares one tire table, one set of brake gains and one wheel inertia
  across its vehicles (:class:`~tirenet.vehicle.LongitudinalVehicle`), so sub-envs cannot
  drive different tires; use several ``ABSVecEnv`` (one per plant: training does, in
  ``train.policy``'s plant-population sub-batches) or :class:`~envs.abs.ABSEnv` with
  ``plant="population"``;
- :meth:`ABSVecEnv.estimate_flags`: the estimate's validity and sigma per car (estimated mode);
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env import VecEnv

from envs.abs import (
    _ACCEL_RANGE_G,
    _OBSERVER_ACCEL_NOISE_FLOOR_MPS2,
    _MU_RANGE,
    _SPEED_RANGE,
    FRICTION_MODES,
    N_OUT,
    O_REWARD,
    O_STOPT,
    O_STOPX,
    O_TERM,
    O_TRUNC,
    _check_abs_numbers,
    _check_accel_bias,
    _feed_params,
    _MeasArrays,
    env_constants,
    step_kernel,
)
from envs._config import check_count, check_number, check_real
from tirenet.errors import ConfigError, InputError
from tirenet.estimation import _kernels as EK
from tirenet.estimation.observers import SpeedObserver
from tirenet.estimation.realtime import RealtimeEstimator
from tirenet.tire.surfaces import SURFACES
from tirenet.tire.tables import load_tire
from tirenet.vehicle.longitudinal import (
    G_MPS2,
    LongitudinalVehicle,
    RoadProfile,
    VehicleParams,
    stopping_bound,
)
from tirenet.vehicle.plants import Plant
from tirenet.vehicle.sensors import CanWheelSpeeds, PressureSensors

__all__ = ["ABSVecEnv", "CATALOGUE"]

CATALOGUE = ("dry_asphalt", "wet_asphalt", "gravel", "packed_snow", "ice")
"""The default surfaces drawn by :class:`ABSVecEnv`."""

Range = float | tuple[float, float]


def _draw(rng: np.random.Generator, r: Range | None) -> float | None:
    if r is None:
        return None
    if isinstance(r, (int, float)):
        return float(r)
    lo, hi = r
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


class BatchedVecEnv(VecEnv):
    """A VecEnv that is one batched env, not a list of envs: its attributes and methods are the
    batch's, so ``get_attr``/``env_method`` answer the same for every index and nothing is
    wrapped. Shared by :class:`ABSVecEnv` and the training's plant mix (``train/policy.py``)."""

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(self, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


class ABSVecEnv(BatchedVecEnv):
    """``num_envs`` ABS-v0 vehicles in one numba kernel, as an SB3 ``VecEnv``.

    Parameters
    ----------
    num_envs : int
    surfaces : sequence of str
        Surfaces drawn (uniformly) for the start of each episode.
    jump_prob : float
        Probability of a jump-mu road per episode.
    surfaces_after : sequence of str
        Surfaces drawn for after the jump (default: ``surfaces``).
    jump_at_m : float or (lo, hi)
        Jump distance [m] (uniform in the range).
    v0_kmh : float or (lo, hi)
        Initial speed [km/h] (uniform in the range).
    mass_kg : float, (lo, hi) or None
        Vehicle mass [kg] (uniform); None keeps ``vehicle``'s. The axle loads, the load
        transfer, rolling resistance and the rolling radius follow the mass. Pitfall: with
        ``friction_info="estimated"`` the drawn mass is a *known* loading (the estimator's
        nominal car is told it, as a car told its payload would be); for a mass the car
        does not know, draw it with ``plant=`` (a :class:`~tirenet.vehicle.plants.Plant`
        mass factor), which the estimator never sees.
    sampler : callable, optional
        ``sampler(rng, i) -> dict`` replacing the draws above; keys ``surface``,
        ``surface_after`` (None for a uniform road), ``jump_at_m``, ``v0_kmh``,
        ``mass_kg`` (None: the base vehicle's), and ``seed`` (the episode's noise seed,
        with the estimated friction, observer or car sensors). The per-vehicle
        randomisation hook.
    max_mass_kg : float, optional
        Heaviest mass the tire table must carry (default: the largest of ``mass_kg`` and
        the base vehicle's; set it when a ``sampler`` draws heavier cars).
    friction_info : {"none", "oracle", "estimated"}
    speed_signal : {"noisy_truth", "observer"}
    sensors : {"ideal", "car"}
    estimator_change_points : int or None
        As in :class:`~envs.abs.ABSEnv`.
    plant : Plant or None
        The plant every sub-env drives (None: ``vehicle`` on ``tire``, the nominal car);
        the observations convert wheel spin with the nominal car's rolling radius. The
        oracle friction is the plant tire's peak. ``"population"`` raises (see the module
        doc).
    seed : int, optional
        Seeds the generator (as :meth:`seed`).
    assumed_mu, speed_noise_mps, accel_noise_mps2, accel_bias_mps2, substeps, physics_dt,
    max_time_s, lock_penalty, v_stop_mps, vehicle, tire
        As in :class:`~envs.abs.ABSEnv` (``accel_bias_mps2``: the same constant
        accelerometer offset for every vehicle and episode).
    """

    def __init__(self, num_envs: int = 256, *, surfaces: Sequence[str] = CATALOGUE,
                 jump_prob: float = 0.0, surfaces_after: Sequence[str] | None = None,
                 jump_at_m: Range = (5.0, 30.0), v0_kmh: Range = (60.0, 120.0),
                 mass_kg: Range | None = None, max_mass_kg: float | None = None,
                 sampler: Callable[[np.random.Generator, int], dict[str, Any]] | None = None,
                 friction_info: str = "none", seed: int | None = None, assumed_mu: float = 0.8,
                 speed_noise_mps: float = 0.05, accel_noise_mps2: float = 0.05,
                 accel_bias_mps2: float = 0.0, substeps: int = 10, physics_dt: float = 1.0e-3, max_time_s: float = 10.0,
                 lock_penalty: float = 0.5, v_stop_mps: float = 1.0,
                 vehicle: VehicleParams | None = None, tire: Any = None,
                 plant: Plant | None = None, speed_signal: str = "noisy_truth",
                 sensors: str = "ideal", estimator_change_points: int | None = None) -> None:
        check_count("ABSVecEnv", "num_envs", num_envs)
        n = int(num_envs)
        if friction_info not in FRICTION_MODES:
            raise ConfigError(f"friction_info must be one of {FRICTION_MODES}, got {friction_info!r}")
        if speed_signal not in ("noisy_truth", "observer"):
            raise ConfigError(f"speed_signal must be 'noisy_truth' or 'observer', got {speed_signal!r}")
        if sensors not in ("ideal", "car"):
            raise ConfigError(f"sensors must be 'ideal' or 'car', got {sensors!r}")
        ecp = estimator_change_points
        if ecp is not None and not (isinstance(ecp, int) and not isinstance(ecp, bool) and 3 <= ecp <= 200):
            raise ConfigError(f"estimator_change_points must be None or an int in [3, 200], got {ecp!r}")
        if isinstance(plant, str) and plant == "population":
            raise ConfigError("ABSVecEnv: plant='population' is not batched (the kernel shares one "
                              "tire table and one set of brake gains across its vehicles); pass one "
                              "Plant per ABSVecEnv, or use envs.abs.ABSEnv(plant='population')")
        if not (plant is None or isinstance(plant, Plant)):
            raise ConfigError(f"ABSVecEnv: plant must be None or a tirenet.vehicle.plants.Plant, "
                              f"got {plant!r}")
        surfaces_after = tuple(surfaces if surfaces_after is None else surfaces_after)
        for name in (*surfaces, *surfaces_after):
            if name not in SURFACES:
                raise ConfigError(f"{name!r} is not a catalogue surface; known: {', '.join(SURFACES)}")
        check_real("ABSVecEnv", {"jump_prob": jump_prob, "assumed_mu": assumed_mu, "max_time_s": max_time_s},
                   ("jump_prob", "assumed_mu", "max_time_s"))
        check_count("ABSVecEnv", "substeps", substeps)
        if not 0.0 <= jump_prob <= 1.0:
            raise ConfigError(f"jump_prob must be in [0, 1], got {jump_prob}")
        if not (0.0 < assumed_mu <= _MU_RANGE):
            raise ConfigError(f"assumed_mu must be in (0, {_MU_RANGE}], got {assumed_mu}")
        if int(substeps) < 1 or not max_time_s > 0:
            raise ConfigError("substeps must be >= 1 and max_time_s > 0")
        _check_accel_bias(accel_bias_mps2)
        _check_abs_numbers("ABSVecEnv", {
            "assumed_mu": assumed_mu, "speed_noise_mps": speed_noise_mps,
            "accel_noise_mps2": accel_noise_mps2, "lock_penalty": lock_penalty,
            "substeps": substeps, "physics_dt": physics_dt, "max_time_s": max_time_s,
            "v_stop_mps": v_stop_mps, "vehicle": vehicle})
        for key, rng in (("jump_at_m", jump_at_m), ("v0_kmh", v0_kmh), ("mass_kg", mass_kg)):
            if rng is None and key == "mass_kg":
                continue
            vals = np.atleast_1d(np.asarray(rng, dtype=float)) if not isinstance(rng, str) else None
            if vals is None or vals.size == 0 or not np.isfinite(vals).all() or (vals < 0).any():
                raise ConfigError(f"ABSVecEnv: {key} must be finite numbers >= 0 (a value or a "
                                  f"(low, high) range), got {rng!r}")
        check_number("ABSVecEnv", "max_mass_kg", max_mass_kg, lo=0.0, lo_open=True, none_ok=True)
        self.surfaces, self.surfaces_after = tuple(surfaces), surfaces_after
        self.jump_prob, self.jump_at_m, self.v0_kmh, self.mass_kg = jump_prob, jump_at_m, v0_kmh, mass_kg
        self.sampler = sampler
        self.mode = friction_info
        self.assumed_mu = float(assumed_mu)
        self.nominal = vehicle or VehicleParams()
        self.plant = plant
        self._nominal_tire = load_tire(tire)
        self.re_m = float(self.nominal.rolling_radius_m(self._nominal_tire))
        self.base_params = self.nominal if plant is None else plant.vehicle_params(self.nominal)
        self._mass_factor = self.base_params.mass_kg / self.nominal.mass_kg
        if plant is not None:
            tire = plant.tire_model()
        masses = [self.base_params.mass_kg]
        if mass_kg is not None:
            masses += [m * self._mass_factor for m in np.atleast_1d(mass_kg)]
        self._mass_cap = max(masses) if max_mass_kg is None else float(max_mass_kg)
        self.vehicle = LongitudinalVehicle(
            self.base_params, RoadProfile.uniform(self.surfaces[0]), n, tire=tire, dt=physics_dt,
            v_stop_mps=v_stop_mps, surfaces=sorted(set(self.surfaces) | set(surfaces_after)),
            max_segments=2, fz_max_n=0.5 * self._mass_cap * G_MPS2 * 1.05)
        veh = self.vehicle
        self.substeps = int(substeps)
        self.dt = self.substeps * veh.dt
        self.p_max = self.base_params.brakes.p_max_pa
        self.max_time_s = float(max_time_s)
        # peak force per tabulated surface on the load grid (for the oracle at any mass)
        tt = veh.tire_table
        self._peak_rows = []
        for k in range(len(veh.table_surfaces)):
            neg = tt.table[k][:, : tt.n_s // 2 + 1]
            self._peak_rows.append(-neg[np.arange(tt.n_fz), np.argmin(neg, axis=1)])

        self.render_mode = None
        low = np.array([0, 0, 0, -_ACCEL_RANGE_G, 0, 0, 0, 0, 0, 0], dtype=np.float32)
        high = np.array([_SPEED_RANGE] * 3 + [_ACCEL_RANGE_G, 1, 1, _MU_RANGE, 1, 1, 1], dtype=np.float32)
        super().__init__(n, spaces.Box(low, high, dtype=np.float32),
                         spaces.Box(-1.0, 1.0, (2,), np.float32))
        self._onehot = np.eye(3, dtype=np.float32)[FRICTION_MODES.index(self.mode)]
        self._env_consts = env_constants(self.p_max, speed_noise_mps, accel_noise_mps2,
                                         lock_penalty, max_time_s, self.dt, self.mode,
                                         accel_bias=float(accel_bias_mps2))
        self._v0 = np.zeros(n)
        self._mu_tab = np.zeros((n, 2))
        self._re_meas = np.full(n, self.re_m)
        self._car = sensors == "car"
        self._use_obs = speed_signal == "observer"
        self._use_est = friction_info == "estimated"
        self._episodes = self._car or self._use_obs or self._use_est
        self._w_hist = np.zeros((n, self.substeps if self._car else 0, 2))
        self.accel_noise_mps2 = float(accel_noise_mps2)
        if self._episodes:
            # per-episode noise as ABSEnv.reset(seed=...) draws it (see the module doc)
            self._noise_rows = int(math.ceil(max_time_s / self.dt)) + 2
            self._ep_noise = np.zeros((n, self._noise_rows, 2))
            self._k = np.zeros(n, dtype=np.intp)
            self._rows = np.arange(n)
            self._m = _MeasArrays(n, self._car, self._use_obs, self._use_est,
                                  self.substeps if self._car else 0, 200)
            self._est_template = (RealtimeEstimator("fx", mu0=self.assumed_mu, change_points=ecp)
                                  if self._use_est else None)
            self._sel_all = np.ones(n, dtype=bool)
        self._out = np.zeros(N_OUT * n)
        self._obs = np.zeros((n, 10), dtype=np.float32)
        self._zero_actions = np.zeros(2 * n)
        self._actions: np.ndarray | None = None
        self.conditions: list[dict[str, Any]] = [{} for _ in range(n)]
        self._rng = np.random.default_rng(seed)
        self._ready = False

    # -- episodes ----------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Re-seed the generator of the randomisation and the noise (now)."""
        self._rng = np.random.default_rng(seed)
        return [seed] * self.num_envs

    def _sample(self, i: int) -> dict[str, Any]:
        rng = self._rng
        if self.sampler is not None:
            c = dict(self.sampler(rng, i))
            c.setdefault("surface_after", None)
            c.setdefault("jump_at_m", None)
            c.setdefault("mass_kg", None)
            return c
        surface = self.surfaces[int(rng.integers(len(self.surfaces)))]
        after, at = None, None
        if self.jump_prob > 0 and rng.random() < self.jump_prob:
            after = self.surfaces_after[int(rng.integers(len(self.surfaces_after)))]
            at = _draw(rng, self.jump_at_m)
        return {"surface": surface, "surface_after": after, "jump_at_m": at,
                "v0_kmh": _draw(rng, self.v0_kmh), "mass_kg": _draw(rng, self.mass_kg)}

    def _start(self, idx: Sequence[int] | np.ndarray) -> None:
        """New conditions and initial state for vehicles ``idx`` (not yet measured)."""
        veh = self.vehicle
        v0s = []
        for i in idx:
            c = self._sample(i)
            v0 = float(c["v0_kmh"]) / 3.6
            if not (math.isfinite(v0) and v0 > veh.v_stop_mps):
                raise ConfigError(f"v0_kmh must be above v_stop, got {c['v0_kmh']}")
            road = (RoadProfile.uniform(c["surface"]) if c["surface_after"] is None
                    else RoadProfile.jump(c["surface"], c["surface_after"], float(c["jump_at_m"])))
            params = self._params(c)
            veh.set_vehicle(i, road=road, params=params)
            # the car converts wheel spin with its own (nominal) radius: the sampled car's
            # for the nominal plant (as before), the nominal car of that mass for a plant
            self._re_meas[i] = (veh.vehicle_rows[i, 0] if self.plant is None
                                else self._nominal_car(c).rolling_radius_m(self._nominal_tire))
            if self.mode == "oracle":
                fz_ref = params.mass_kg * G_MPS2 / 4.0
                tt = veh.tire_table
                mus = [float(np.interp(fz_ref, tt.fz_grid, self._peak_rows[veh.table_index(s)]) / fz_ref)
                       for s in road.surfaces]
            else:
                mus = [self.assumed_mu] * len(road.surfaces)
            self._mu_tab[i] = mus[-1]
            self._mu_tab[i, :len(mus)] = mus
            self._v0[i] = v0
            self.conditions[i] = c
            v0s.append(v0)
            if self._episodes:
                self._start_measurement(i, c, v0)
        veh.reset(np.array(v0s), idx=np.asarray(idx, dtype=np.intp))

    def _start_measurement(self, i: int, c: dict[str, Any], v0: float) -> None:
        """Car ``i``'s episode noise, sensors, observer and estimator, drawn as
        ``ABSEnv.reset(seed=c["seed"])`` draws them (from the car's nominal data only)."""
        seed = c.get("seed")
        if seed is None:
            seed = int(self._rng.integers(2 ** 63))
            c["seed"] = seed
        gen, _ = seeding.np_random(int(seed))
        self._ep_noise[i] = gen.standard_normal((self._noise_rows, 2))
        self._k[i] = 0
        re = float(self._re_meas[i])
        m = self._m
        if self._car:
            rng = np.random.default_rng(int(gen.integers(2 ** 63)))
            ws = CanWheelSpeeds(2, re, rng=rng)
            ps = PressureSensors(2, rng=rng)
            ws.reset(0.0, np.full(2, v0 / re))
            m.start_car(i, ws, ps)
        if self._use_obs:
            noise = max(self.accel_noise_mps2, _OBSERVER_ACCEL_NOISE_FLOOR_MPS2)
            m.start_observer(i, SpeedObserver(re, self.dt, accel_noise_mps2=noise))
        if self._est_template is not None:
            m.start_estimator(i, self._est_template, self.assumed_mu)
            m.feed_p[i] = _feed_params(self._nominal_car(c))

    def _nominal_car(self, c: dict[str, Any]) -> VehicleParams:
        """The nominal car of conditions ``c`` (its sampled mass, no plant factors)."""
        return self.nominal if c["mass_kg"] is None else replace(self.nominal, mass_kg=float(c["mass_kg"]))

    def _params(self, c: dict[str, Any]) -> VehicleParams:
        """The simulated car of conditions ``c`` (a mass draw scales the plant's mass)."""
        if c["mass_kg"] is None:
            return self.base_params
        return replace(self.base_params, mass_kg=float(c["mass_kg"]) * self._mass_factor)

    def _measure(self, n_steps: int, actions: np.ndarray, sel: np.ndarray | None) -> np.ndarray:
        veh = self.vehicle
        if self._episodes:
            if n_steps > 0:
                self._k += 1
            noise = self._ep_noise[self._rows, self._k]
        else:
            noise = self._rng.standard_normal((self.num_envs, 2))
        obs = np.empty((self.num_envs, 10), dtype=np.float32)
        if sel is not None:                     # keep the others' observations
            obs[:] = self._obs
        # float64 actions, as the single env passes them: one compiled specialisation of the
        # kernel for both envs (it reads each action as float64 anyway; the cast is exact)
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        out_prev = self._out.copy() if (sel is not None and self._episodes) else None
        code = step_kernel(n_steps, actions, noise, 0, self._env_consts, self._v0, self._mu_tab,
                           self._onehot, obs.reshape(-1), self._out, self._re_meas, self._w_hist,
                           veh.consts, *veh.kernel_args)
        if code == 1:
            raise InputError("actions must be finite and in [-1, 1], shape (num_envs, 2)")
        if code:
            raise InputError(f"a tire load exceeded the tire table's {veh.tire_table.fz_max_n:.0f} N")
        if self._episodes:
            which = self._sel_all
            if sel is not None:
                which = np.zeros(self.num_envs, dtype=bool)
                which[sel] = True
            self._m.run(n_steps, veh.dt, self.dt, veh.v_stop_mps, self.p_max, self._use_obs,
                        self._use_est, which, self._out, obs.reshape(-1), self._w_hist, self._v0,
                        self._re_meas)
        if sel is not None:
            keep = np.ones(self.num_envs, dtype=bool)
            keep[sel] = False
            obs[keep] = self._obs[keep]
            if out_prev is not None:       # the others' measured signals stay theirs
                out = self._out.reshape(self.num_envs, N_OUT)
                out[keep] = out_prev.reshape(self.num_envs, N_OUT)[keep]
        return obs

    def reset(self) -> np.ndarray:
        """Reset every vehicle (new conditions); returns the observations (n, 10)."""
        self._start(range(self.num_envs))
        self._obs = self._measure(0, self._zero_actions, None)
        self._ready = True
        self.reset_infos = [{"conditions": c} for c in self.conditions]
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        a = np.asarray(self._actions)
        if a.size != 2 * n or a.dtype.kind not in "fiu":
            raise InputError(f"actions must have shape ({n}, 2), got {a.shape}")
        obs = self._measure(self.substeps, a.reshape(-1), None)
        out = self._out.reshape(n, N_OUT)
        rewards = out[:, O_REWARD].astype(np.float32)
        term = out[:, O_TERM] > 0.0
        trunc = out[:, O_TRUNC] > 0.0
        dones = term | trunc
        infos: list[dict[str, Any]] = [{} for _ in range(n)]
        if dones.any():
            done_idx = np.flatnonzero(dones)
            for i in done_idx:
                infos[i] = {"terminal_observation": obs[i].copy(),
                            "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                            "stopping_distance_m": float(out[i, O_STOPX]) if term[i] else float("nan"),
                            "stopping_time_s": float(out[i, O_STOPT]) if term[i] else float("nan"),
                            "conditions": self.conditions[i]}
            self._obs = obs
            self._start(done_idx)
            obs = self._measure(0, self._zero_actions, done_idx)
        self._obs = obs
        return obs.copy(), rewards, dones, infos

    def estimate_flags(self) -> tuple[np.ndarray, np.ndarray]:
        """The friction estimate's validity (bool, (n,)) and sigma [-] ((n,), inf before a fit)
        of every car now (``friction_info="estimated"``; as ABS-v0's ``info["mu_valid"]`` and
        ``info["mu_std"]``). After an automatic reset: the new episode's (not valid, inf).

        Raises
        ------
        ConfigError
            Not in estimated mode.
        """
        if not self._use_est:
            raise ConfigError("ABSVecEnv.estimate_flags needs friction_info='estimated'")
        ef = self._m.est_ef
        return ef[:, EK.EF_VALID] > 0.0, ef[:, EK.EF_STD].copy()

    def bound(self, i: int) -> float:
        """Stopping-distance bound [m] of vehicle ``i``'s current episode (as ABS-v0's ``bound_m``)."""
        c = self.conditions[i]
        road = (RoadProfile.uniform(c["surface"]) if c["surface_after"] is None
                else RoadProfile.jump(c["surface"], c["surface_after"], float(c["jump_at_m"])))
        params = self._params(c)
        one = LongitudinalVehicle(params, road, 1, tire=self.vehicle.tire, dt=self.vehicle.dt,
                                  v_stop_mps=self.vehicle.v_stop_mps)
        return stopping_bound(one, float(c["v0_kmh"]) / 3.6).distance_m

    # -- VecEnv plumbing (one batched env: attributes are the batch's) ------------------
    def close(self) -> None:
        pass

