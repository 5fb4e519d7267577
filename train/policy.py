"""Train a learned ABS or ESC controller with stable-baselines3 (``tirenet/ABS-v0``, ``tirenet/ESC-v0``).

Usage::

    python -m train.policy --env tirenet/ABS-v0 --algo ppo --config train/configs/abs_ppo_aware.yaml --seed 0
    python -m train.policy --env tirenet/ESC-v0 --algo ppo --config train/configs/esc_ppo_aware.yaml --seed 0 \\
        --time-limit-min 27
    python -m train.policy --env tirenet/ABS-v0 --algo ppo --config train/configs/abs_ppo_unaware.yaml \\
        --seed 0 --timesteps 500000 --name abs_ppo_unaware_s0      # override the budget / name
    python -m train.policy --env tirenet/ABS-v0 --algo ppo --config train/configs/abs_ppo_aware.yaml --dry-run

The environment is :class:`envs.abs_vec.ABSVecEnv` (one numba kernel for all vehicles)
with domain randomisation drawn from the config's ``env.train`` ranges (surfaces,
jump-mu roads, speed, mass; ranges may be unions of intervals so that conditions can be
held out), the policy features of :func:`tirenet.control.learned.abs_features` (the
observation plus per-axle slip; no friction column for an unaware policy) and SB3's
``VecNormalize`` (observations and rewards). ``env.action`` names the action map
(:data:`tirenet.control.learned.ABS_ACTIONS`): ``abs_pressure_v1`` (default) maps the
actor's output linearly to ``[0, p_max]``; ``abs_pressure_mu_v1`` (friction-aware policies
only) scales that range with the observed friction. Every ``eval.freq`` env steps the
deterministic policy stops once in each held-out condition (``env.heldout``: every
surface and jump at speeds/masses/jump distances outside the training ranges); the
stopping distance over the physical bound goes to TensorBoard (``--tb-dir``) and the card.

ESC-v0 (:mod:`train.esc`): :class:`train.esc.ESCTrainEnv` (a wrapper building a fresh
``ESCEnv`` per episode with the surface, speed and sine-with-dwell amplitude factor drawn
from ``env.train``, half the episodes mirrored left/right) in SB3's ``DummyVecEnv``; the
features of :class:`tirenet.control.learned.ESCFeatures` (yaw-rate error against the
friction-bounded reference, a sideslip estimate, speed, steering, slips, pressures, mu);
3 actions (:func:`tirenet.control.learned.esc_action`: steering correction, front and rear
differential braking); the env's reward minus ``reward.spin_penalty`` at a spin-out; the
held-out evaluation is FMVSS 126 (``env.heldout``: surfaces x speed x amplitude factors;
the final one over ``final_surfaces`` x ``final_amplitude_factors``).

Estimated friction (``train/configs/abs_ppo_estimated.yaml``): ``env.friction_info:
estimated`` with ``speed_signal``, ``sensors`` and ``estimator_change_points`` passed to the
ABSVecEnv; features ``abs_slip_est_v1`` (the estimate's validity and sigma appended,
:func:`with_estimate`). ``env.plants`` (:class:`PlantSpec`, estimated mode only): the cars are
K sub-batches, each an ABSVecEnv driving one plant ``plant_for_seed(s, tires="train")`` of a
tuning seed, one sub-batch re-drawn every ``redraw_every_steps`` vector steps (its running
episodes end as truncations); the card's ``plants`` records the distribution and every seed
drawn.

The ABS and ESC specifics live in ``_ABSTask`` / ``_ESCTask``; the rest (VecNormalize,
PPO/SAC, callbacks, export, parity, card) is shared.

Writes ``<out-dir>/<name>/`` (``--out-dir`` default ``runs``, in the current folder; an existing
checkpoint is replaced only with ``--overwrite``; default name ``<config name>_s<seed>``): ``model.zip``
(SB3), ``normalization.json`` (observation statistics, JSON), ``actor.onnx`` (the
deterministic actor on normalised features; checked against SB3's deterministic
``predict``: max |difference| <= 1e-5) and ``card.json`` (command, seed, config,
features, files + SHA-256, metrics: env steps, wall time, steps/s, held-out results,
parity). Configs are plain YAML (``yaml.safe_load``; activation functions by name).
``--dry-run``: a few thousand steps (ESC: 1024) on 8 vehicles into ``<out-dir>/<name>`` (CI, < 1 min).
"""

from __future__ import annotations

import argparse
import copy
import datetime as _dt
import json
import os
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

import numpy as np

from tirenet.checkpoint import CARD_FORMAT, CARD_HASH_KEY, new_checkpoint_folder, seal_card, sha256_file
from tirenet.clikit import ArgumentParser, finite_float, int_at_least, int_in_range
from tirenet.control.learned import (ABS_ACTIONS, ABS_FEATURES, POLICY_CARD_VERSION, OnnxPolicy,
                                     abs_env_action, abs_estimate_columns, abs_features, abs_obs_width,
                                     normalize, read_policy_card)
from tirenet.errors import InputError

PARITY_TOL = 1e-5
ENV_IDS = ("tirenet/ABS-v0", "tirenet/ESC-v0")
_ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "silu")


# -- config --------------------------------------------------------------------------------
def load_config(path: str | Path) -> dict[str, Any]:
    """Read a plain-YAML training config (``yaml.safe_load``) and check its sections."""
    import yaml   # the train extra (pyyaml); imported here so that --help works without it

    cfg = yaml.safe_load(Path(path).read_text())
    if not isinstance(cfg, dict):
        raise InputError(f"{path}: a config is a YAML mapping")
    for key in ("env", "algo"):
        if key not in cfg:
            raise InputError(f"{path}: missing section {key!r}")
    env = cfg["env"]
    if env.get("friction_info") not in ("none", "oracle", "estimated"):
        raise InputError(f"{path}: env.friction_info must be 'none', 'oracle' or 'estimated'")
    if env.get("plants") is not None and env.get("friction_info") != "estimated":
        raise InputError(f"{path}: env.plants (a plant population) needs friction_info 'estimated' "
                         "(the oracle is a property of the plant driven)")
    for key in ("train", "heldout"):
        if key not in env:
            raise InputError(f"{path}: missing env.{key}")
    return cfg


def _intervals(r: Any) -> list[tuple[float, float]] | None:
    """A scalar, [lo, hi] or [[lo, hi], ...] -> list of intervals."""
    if r is None:
        return None
    if isinstance(r, (int, float)):
        return [(float(r), float(r))]
    if len(r) == 2 and all(isinstance(x, (int, float)) for x in r):
        return [(float(r[0]), float(r[1]))]
    out = [(float(a), float(b)) for a, b in r]
    if any(b < a for a, b in out):
        raise InputError(f"interval with hi < lo in {r}")
    return out


def _draw(rng: np.random.Generator, iv: list[tuple[float, float]] | None) -> float | None:
    if iv is None:
        return None
    w = np.array([b - a for a, b in iv])
    k = int(rng.choice(len(iv), p=w / w.sum())) if w.sum() > 0 else int(rng.integers(len(iv)))
    a, b = iv[k]
    return float(rng.uniform(a, b)) if b > a else a


class TrainSampler:
    """Per-episode conditions of the training env (``ABSVecEnv(sampler=...)``)."""

    def __init__(self, spec: dict[str, Any]) -> None:
        self.surfaces = list(spec["surfaces"])
        self.after = list(spec.get("surfaces_after") or self.surfaces)
        self.jump_prob = float(spec.get("jump_prob", 0.0))
        self.v0 = _intervals(spec["v0_kmh"])
        self.mass = _intervals(spec.get("mass_kg"))
        self.jump_at = _intervals(spec.get("jump_at_m", [5.0, 30.0]))

    def __call__(self, rng: np.random.Generator, i: int) -> dict[str, Any]:
        s = self.surfaces[int(rng.integers(len(self.surfaces)))]
        after = at = None
        if self.jump_prob > 0 and rng.random() < self.jump_prob:
            after = self.after[int(rng.integers(len(self.after)))]
            at = _draw(rng, self.jump_at)
        return {"surface": s, "surface_after": after, "jump_at_m": at, "v0_kmh": _draw(rng, self.v0),
                "mass_kg": _draw(rng, self.mass)}

    def max_mass(self) -> float | None:
        return None if self.mass is None else max(b for _, b in self.mass)


def heldout_conditions(spec: dict[str, Any]) -> list[dict[str, Any]]:
    """Every (surface or jump) x v0 x mass of ``env.heldout``."""
    roads = [(s, None) for s in spec.get("surfaces", [])] + [tuple(j) for j in spec.get("jumps", [])]
    v0s = spec["v0_kmh"] if isinstance(spec["v0_kmh"], list) else [spec["v0_kmh"]]
    masses = spec.get("mass_kg", [None])
    masses = masses if isinstance(masses, list) else [masses]
    out = []
    for s, a in roads:
        for v0 in v0s:
            for m in masses:
                out.append({"surface": s, "surface_after": a,
                            "jump_at_m": None if a is None else float(spec.get("jump_at_m", 15.0)),
                            "v0_kmh": float(v0), "mass_kg": None if m is None else float(m)})
    return out


def _case_name(c: dict[str, Any]) -> str:
    road = c["surface"] if c["surface_after"] is None else f"{c['surface']}->{c['surface_after']}"
    m = "" if c["mass_kg"] is None else f"/{c['mass_kg']:.0f}kg"
    return f"{road}@{c['v0_kmh']:.0f}{m}"


def _surfaces_of(cfg_env: dict[str, Any]) -> list[str]:
    tr, ho = cfg_env["train"], cfg_env["heldout"]
    names = set(tr["surfaces"]) | set(tr.get("surfaces_after") or []) | set(ho.get("surfaces", []))
    for j in ho.get("jumps", []):
        names |= set(j)
    return sorted(names)


def features_name(friction_info: str) -> str:
    return {"oracle": "abs_slip_v1", "estimated": "abs_slip_est_v1"}.get(friction_info, "abs_slip_nomu_v1")


def with_estimate(venv, obs: np.ndarray, features: str) -> np.ndarray:
    """The observation a feature set reads: ABS-v0's (n, 10), plus the estimate's flags
    (:func:`~tirenet.control.learned.abs_estimate_columns`) of ``venv`` (an ABSVecEnv)
    for ``abs_slip_est_v1``."""
    if abs_obs_width(features) == 10:
        return obs
    return np.concatenate([obs, abs_estimate_columns(*venv.estimate_flags())], axis=1)


# -- plant population: K sub-batches, one tuning-seed plant each -------------------
class PlantSpec:
    """The training plants of ``env.plants``: ``plant_for_seed(s, tires=...)`` of tuning seeds.

    Keys: ``seeds`` (``tuning``: :data:`tirenet.seeds.TUNING_SEEDS`, or a list of them; report
    seeds are refused), ``tires`` (``train``: the population without
    :data:`~tirenet.vehicle.plants.HELD_OUT_TIRES`, default; or ``all``), ``sub_batches`` K
    (each an ABSVecEnv of n_envs/K cars driving one plant) and ``redraw_every_steps`` (vector
    steps between re-drawing one sub-batch's plant, round robin).
    """

    def __init__(self, spec: dict[str, Any]) -> None:
        from tirenet.seeds import REPORT_SEEDS, TUNING_SEEDS

        seeds = spec.get("seeds", "tuning")
        self.seeds = tuple(TUNING_SEEDS) if seeds == "tuning" else tuple(int(x) for x in seeds)
        if not self.seeds or any(x not in TUNING_SEEDS for x in self.seeds) or set(self.seeds) & set(REPORT_SEEDS):
            raise InputError(f"env.plants.seeds must be 'tuning' or tuning seeds (0-99), got {seeds!r}")
        self.tires = str(spec.get("tires", "train"))
        if self.tires not in ("train", "all"):
            raise InputError(f"env.plants.tires must be 'train' or 'all', got {self.tires!r}")
        self.sub_batches = int(spec.get("sub_batches", 8))
        self.redraw_every = int(spec.get("redraw_every_steps", 256))
        if self.sub_batches < 1 or self.redraw_every < 1:
            raise InputError("env.plants.sub_batches and redraw_every_steps must be >= 1")

    def plant(self, seed: int):
        from tirenet.vehicle.plants import plant_for_seed

        return plant_for_seed(int(seed), tires=self.tires)  # type: ignore[arg-type]

    def card(self, drawn: list[int]) -> dict[str, Any]:
        """The plant distribution as recorded on the checkpoint card."""
        from tirenet.vehicle.plants import HELD_OUT_TIRES, POPULATION_TIRES, RANGES

        tires = [t if t.startswith("shared:") else f"package:{Path(t).name}"
                 for t in POPULATION_TIRES if self.tires == "all" or t not in HELD_OUT_TIRES]
        return {"distribution": f"tirenet.vehicle.plants.plant_for_seed(seed, tires={self.tires!r})",
                "seeds": list(self.seeds), "tires": tires, "ranges": {k: list(v) for k, v in RANGES.items()},
                "sub_batches": self.sub_batches, "redraw_every_steps": self.redraw_every,
                "drawn_seeds": drawn, "n_drawn": len(drawn)}


def _plant_mix_env():
    from envs.abs_vec import BatchedVecEnv

    class PlantMixVecEnv(BatchedVecEnv):
        """K vector envs (one plant each) as one VecEnv; every ``redraw_every`` steps one of
        them is rebuilt on a new plant (round robin), its running episodes ended as truncated
        (``terminal_observation`` = the last observation, so PPO bootstraps them)."""

        def __init__(self, make_sub, n_envs: int, spec: PlantSpec, seed: int) -> None:
            k = min(spec.sub_batches, n_envs)
            self.sizes = [n_envs // k + (1 if j < n_envs % k else 0) for j in range(k)]
            self.edges = np.cumsum([0] + self.sizes)
            self.spec, self.make_sub = spec, make_sub
            self.rng = np.random.default_rng([int(seed), 16])
            self.drawn: list[int] = []
            self.subs = [self._new(j) for j in range(k)]
            self._t, self._next = 0, 0
            self._actions: np.ndarray | None = None
            super().__init__(n_envs, self.subs[0].observation_space, self.subs[0].action_space)

        def _new(self, j: int):
            s = int(self.spec.seeds[int(self.rng.integers(len(self.spec.seeds)))])
            self.drawn.append(s)
            return self.make_sub(self.sizes[j], int(self.rng.integers(2 ** 31)), self.spec.plant(s))

        def reset(self):
            return np.concatenate([e.reset() for e in self.subs])

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.asarray(actions)

        def step_wait(self):
            a = cast(np.ndarray, self._actions)
            parts = []
            for j, e in enumerate(self.subs):
                e.step_async(a[self.edges[j]:self.edges[j + 1]])
                parts.append(e.step_wait())
            obs = np.concatenate([p[0] for p in parts])
            rew = np.concatenate([p[1] for p in parts])
            dones = np.concatenate([p[2] for p in parts])
            infos = [dict(i) for p in parts for i in p[3]]
            self._t += 1
            if self._t % self.spec.redraw_every == 0:
                j = self._next % len(self.subs)
                self._next += 1
                self.subs[j].close()
                self.subs[j] = self._new(j)
                lo, hi = self.edges[j], self.edges[j + 1]
                for i in range(lo, hi):
                    if not dones[i]:          # cut: a truncation, bootstrapped from the last obs
                        infos[i] = {"terminal_observation": obs[i].copy(), "TimeLimit.truncated": True}
                        dones[i] = True
                obs[lo:hi] = self.subs[j].reset()
            return obs, rew, dones, infos

        def close(self) -> None:
            for e in self.subs:
                e.close()

    return PlantMixVecEnv


# -- environments --------------------------------------------------------------------------
def _feature_wrapper():
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class AbsFeatures(VecEnvWrapper):
        """Raw ABS-v0 observations -> :func:`abs_features` (terminal observations too)."""

        def __init__(self, venv, features: str) -> None:
            self.features = features
            k = len(ABS_FEATURES[features])
            space = spaces.Box(-np.inf, np.inf, (k,), np.float32)
            super().__init__(venv, observation_space=space)

        def reset(self):
            return abs_features(self.venv.reset(), self.features)

        def step_wait(self):
            obs, rew, done, infos = self.venv.step_wait()
            for info in infos:
                if "terminal_observation" in info:
                    info["terminal_observation"] = abs_features(info["terminal_observation"], self.features)[0]
            return abs_features(obs, self.features), rew, done, infos

    return AbsFeatures


def _estimate_wrapper():
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class AbsEstimate(VecEnvWrapper):
        """ABSVecEnv observations (n, 10) -> (n, 12) with the estimate's flags (:func:`with_estimate`).

        A terminal observation gets the flags after the automatic reset (not valid, capped
        sigma): the kernel has restarted the car's estimator by then (only truncated episodes
        use it, for PPO's bootstrap).
        """

        def __init__(self, venv) -> None:
            space = spaces.Box(-np.inf, np.inf, (12,), np.float32)
            super().__init__(venv, observation_space=space)
            self.raw = venv.unwrapped

        def reset(self):
            return with_estimate(self.raw, self.venv.reset(), "abs_slip_est_v1")

        def step_wait(self):
            obs, rew, done, infos = self.venv.step_wait()
            obs = with_estimate(self.raw, obs, "abs_slip_est_v1")
            for i, info in enumerate(infos):
                if "terminal_observation" in info:
                    info["terminal_observation"] = np.concatenate([info["terminal_observation"], obs[i, 10:]])
            return obs, rew, done, infos

    return AbsEstimate


def _action_map_wrapper():
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class AbsActionMap(VecEnvWrapper):
        """Actor outputs -> ABS-v0 actions by :func:`abs_env_action` at the friction last observed."""

        def __init__(self, venv, action: str) -> None:
            super().__init__(venv)
            self.action = action
            self.mu = np.zeros(self.num_envs, dtype=np.float32)

        def reset(self):
            obs = self.venv.reset()
            self.mu = obs[:, 6].copy()
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self.venv.step_async(abs_env_action(actions, self.mu, self.action))

        def step_wait(self):
            obs, rew, done, infos = self.venv.step_wait()
            self.mu = obs[:, 6].copy()      # after a reset: the new episode's first observation
            return obs, rew, done, infos

    return AbsActionMap


def _decel_reward_wrapper():
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from envs.abs import N_OUT, O_LOCKED
    from tirenet.vehicle.longitudinal import G_MPS2, LongitudinalVehicle, RoadProfile, stopping_bound

    class DecelReward(VecEnvWrapper):
        """Training reward: the deceleration shortfall, weighted by speed.

        ``r = -(1 - clip(dv/(dt*mu_peak*g), 0, 1.2)) * v/v0 - lock_coef * locked_axles``
        with ``dv`` the speed lost in the control step and ``mu_peak`` the vehicle-level
        peak friction of the surface under the car (of :func:`stopping_bound`, for the
        episode's mass). A deceleration deficit at speed v costs about v/a of extra
        distance per unit of deficit, hence the weight; unlike the env's reward
        (-distance per step) its scale is the same on every surface, so ice is not
        drowned by the discount. The last step of an episode gets 0.
        """

        def __init__(self, venv, lock_coef: float) -> None:
            super().__init__(venv)
            self.raw = venv.unwrapped
            self.lock_coef = float(lock_coef)
            n = self.num_envs
            self._cache: dict[tuple[str, int], float] = {}
            self.mu0, self.mu1, self.jump, self.v0 = (np.zeros(n), np.zeros(n), np.full(n, np.inf), np.ones(n))
            self.v_prev = np.zeros(n)

        def _mu(self, surface: str, mass: float | None) -> float:
            key = (surface, int(round((mass or self.raw.base_params.mass_kg) / 25.0)))
            if key not in self._cache:
                raw = self.raw
                params = raw.base_params if mass is None else replace(raw.base_params, mass_kg=25.0 * key[1])
                one = LongitudinalVehicle(params, RoadProfile.uniform(surface), 1, tire=raw.vehicle.tire,
                                          dt=raw.vehicle.dt, v_stop_mps=raw.vehicle.v_stop_mps)
                self._cache[key] = float(stopping_bound(one, 20.0).mu_peak[0])
            return self._cache[key]

        def _new(self, idx) -> None:
            for i in idx:
                c = self.raw.conditions[i]
                self.mu0[i] = self._mu(c["surface"], c["mass_kg"])
                after = c["surface_after"]
                self.mu1[i] = self.mu0[i] if after is None else self._mu(after, c["mass_kg"])
                self.jump[i] = np.inf if after is None else float(c["jump_at_m"])
                self.v0[i] = float(c["v0_kmh"]) / 3.6
            self.v_prev[idx] = self.raw.vehicle.vx_mps[idx]

        def reset(self):
            obs = self.venv.reset()
            self._new(range(self.num_envs))
            return obs

        def step_wait(self):
            raw = self.raw
            x_before = raw.vehicle.x_m.copy()
            obs, _, dones, infos = self.venv.step_wait()
            mu = np.where(x_before >= self.jump, self.mu1, self.mu0)
            dv = self.v_prev - raw.vehicle.vx_mps
            frac = np.clip(dv / (raw.dt * mu * G_MPS2), 0.0, 1.2)
            locked = raw._out.reshape(self.num_envs, N_OUT)[:, O_LOCKED]
            rew = -(1.0 - frac) * (self.v_prev / self.v0) - self.lock_coef * locked
            rew[dones] = 0.0
            self.v_prev = raw.vehicle.vx_mps.copy()
            if dones.any():
                self._new(np.flatnonzero(dones))
            return obs, rew.astype(np.float32), dones, infos

    return DecelReward


def make_vec_env(cfg_env: dict[str, Any], n_envs: int, seed: int, sampler, max_mass: float | None,
                 plant=None):
    """The ABSVecEnv of a config: ``friction_info``, ``speed_signal``, ``sensors``,
    ``estimator_change_points`` of ``env`` (defaults: ABS-v0's), on ``plant`` (None: nominal)."""
    from envs.abs_vec import ABSVecEnv

    if plant is not None and max_mass is not None:
        max_mass = max_mass * float(plant.mass_factor)      # a mass draw scales the plant's mass
    return ABSVecEnv(n_envs, sampler=sampler, surfaces=_surfaces_of(cfg_env), friction_info=cfg_env["friction_info"],
                     seed=seed, max_time_s=float(cfg_env.get("max_time_s", 40.0)),
                     lock_penalty=float(cfg_env.get("lock_penalty", 0.5)), max_mass_kg=max_mass,
                     speed_signal=str(cfg_env.get("speed_signal", "noisy_truth")),
                     sensors=str(cfg_env.get("sensors", "ideal")),
                     estimator_change_points=cfg_env.get("estimator_change_points"), plant=plant)


def _bound(venv, c: dict[str, Any]) -> float:
    from tirenet.vehicle.longitudinal import LongitudinalVehicle, RoadProfile, stopping_bound

    road = (RoadProfile.uniform(c["surface"]) if c["surface_after"] is None
            else RoadProfile.jump(c["surface"], c["surface_after"], float(c["jump_at_m"])))
    params = venv.base_params if c["mass_kg"] is None else replace(venv.base_params, mass_kg=float(c["mass_kg"]))
    one = LongitudinalVehicle(params, road, 1, tire=venv.vehicle.tire, dt=venv.vehicle.dt,
                              v_stop_mps=venv.vehicle.v_stop_mps)
    return stopping_bound(one, float(c["v0_kmh"]) / 3.6).distance_m


def evaluate_heldout(act, cfg_env: dict[str, Any], conditions: list[dict[str, Any]], features: str,
                     seed: int = 12345, action: str = "abs_pressure_v1") -> dict[str, Any]:
    """One deterministic stop per condition (all at once in one ABSVecEnv).

    ``act(features (n, k)) -> actor outputs (n, 2)``: raw features, normalisation is the
    caller's; the outputs go to the env through the action map ``action``
    (:func:`abs_env_action`).
    Returns per-case ratio to the bound (NaN: not stopped) and summary statistics.
    """
    from envs.abs import O_LOCKED

    n = len(conditions)
    max_mass = max([c["mass_kg"] or 1500.0 for c in conditions])
    venv = make_vec_env(cfg_env, n, seed, lambda rng, i: conditions[i], max(max_mass, 1500.0))
    obs = with_estimate(venv, venv.reset(), features)
    result: list[float | None] = [None] * n
    locked = np.zeros(n)
    while any(r is None for r in result):
        a = abs_env_action(act(abs_features(obs, features)), obs[:, 6], action)
        obs, _, dones, infos = venv.step(a)
        obs = with_estimate(venv, obs, features)
        locked += (venv._out.reshape(n, -1)[:, O_LOCKED] > 0) * venv.dt * np.array([r is None for r in result])
        for i in np.flatnonzero(dones):
            if result[i] is None:
                result[i] = infos[i]["stopping_distance_m"] / _bound(venv, conditions[i])
    ratios = np.array(result, dtype=float)
    cases = {_case_name(c): float(r) for c, r in zip(conditions, ratios)}
    ok = np.isfinite(ratios)
    return {"mean_ratio": float(np.mean(ratios[ok])) if ok.any() else float("nan"),
            "max_ratio": float(np.max(ratios[ok])) if ok.any() else float("nan"),
            "stopped_fraction": float(ok.mean()), "mean_locked_time_s": float(locked.mean()), "cases": cases}


# -- tasks: what differs between ABS-v0 and ESC-v0 -------------------------------------------
class _ABSTask:
    """ABS-v0: the batched env, stopping-distance held-out evaluation, 2 pressure actions."""

    env_id = "tirenet/ABS-v0"
    observation_note = None

    def __init__(self, cfg: dict[str, Any], dry_run: bool) -> None:
        self.cfg, self.cfg_env = cfg, cfg["env"]
        self.action_name = str(self.cfg_env.get("action", "abs_pressure_v1"))
        if self.action_name not in ABS_ACTIONS:
            raise InputError(f"env.action must be one of {sorted(ABS_ACTIONS)}, got {self.action_name!r}")
        if self.action_name != "abs_pressure_v1" and self.cfg_env["friction_info"] == "none":
            raise InputError(f"env.action {self.action_name!r} scales with the observed friction: "
                             "it needs friction_info 'oracle' or 'estimated'")
        self.action = {"name": self.action_name, "shape": [2], "low": -1.0, "high": 1.0,
                       "meaning": ABS_ACTIONS[self.action_name]}
        self.features = features_name(self.cfg_env["friction_info"])
        self.columns = list(ABS_FEATURES[self.features])
        conditions = heldout_conditions(self.cfg_env["heldout"])
        if dry_run:
            conditions = [c for c in conditions if c["surface_after"] is None][:1]
            conditions = [dict(conditions[0], v0_kmh=40.0, mass_kg=None)]
        self.conditions = self.final_conditions = conditions
        plants = self.cfg_env.get("plants")
        self.plants = None if plants is None else PlantSpec(plants)
        self.mix = None

    def build(self, n_envs: int, seed: int):
        sampler = TrainSampler(self.cfg_env["train"])
        max_mass = max([sampler.max_mass() or 1500.0] + [c["mass_kg"] or 1500.0 for c in self.conditions])

        def sub(n: int, sub_seed: int, plant=None):
            from stable_baselines3.common.vec_env import VecMonitor

            raw = make_vec_env(self.cfg_env, n, sub_seed, sampler, max_mass, plant)
            if abs_obs_width(self.features) > 10:
                raw = _estimate_wrapper()(raw)
            if self.action_name != "abs_pressure_v1":
                raw = _action_map_wrapper()(raw, self.action_name)
            rcfg = self.cfg.get("reward", {"kind": "env"})
            inner = VecMonitor(raw)       # episode statistics of the env's own reward (-distance)
            if rcfg.get("kind", "env") == "decel":
                inner = _decel_reward_wrapper()(inner, float(rcfg.get("lock_coef", 0.1)))
            elif rcfg.get("kind", "env") != "env":
                raise InputError(f"reward.kind must be 'env' or 'decel', got {rcfg.get('kind')!r}")
            return inner

        if self.plants is None:
            return _feature_wrapper()(sub(n_envs, seed), self.features)
        self.mix = _plant_mix_env()(sub, n_envs, self.plants, seed)
        return _feature_wrapper()(self.mix, self.features)

    def card_extra(self) -> dict[str, Any]:
        """What the card records beyond the shared keys: the plant distribution trained on."""
        if self.plants is None:
            return {"plants": None}
        return {"plants": self.plants.card(list(self.mix.drawn) if self.mix is not None else [])}

    def evaluate(self, act, conditions) -> dict[str, Any]:
        return evaluate_heldout(act, self.cfg_env, conditions, self.features, action=self.action_name)

    @staticmethod
    def scalars(r: dict[str, Any]) -> dict[str, float]:
        return {k: r[k] for k in ("mean_ratio", "max_ratio", "stopped_fraction", "mean_locked_time_s")}

    @staticmethod
    def summary(r: dict[str, Any]) -> str:
        return (f"held-out ratio mean {r['mean_ratio']:.3f} max {r['max_ratio']:.3f} "
                f"stopped {r['stopped_fraction']:.2f}")


class _ESCTask:
    """ESC-v0: :class:`train.esc.ESCTrainEnv` in a DummyVecEnv, FMVSS 126 held-out evaluation."""

    env_id = "tirenet/ESC-v0"

    def __init__(self, cfg: dict[str, Any], dry_run: bool) -> None:
        from tirenet.control.learned import ESC_ACTION, ESC_FEATURES
        from train import esc

        self.esc = esc
        self.cfg, self.cfg_env = cfg, cfg["env"]
        esc.check_env_config(self.cfg_env)
        self.features = esc.FEATURES
        self.columns = list(ESC_FEATURES[self.features])
        self.action = dict(ESC_ACTION)
        self.observation_note = (
            "tirenet.control.learned.ESCFeatures: yaw rate, its friction-bounded reference (ReferenceModel at "
            "the told mu) and error, steering-wheel angle, ay/g, kinematic sideslip estimate (leaky "
            "integrator, 3 s) and its ratio to atan(0.02*mu*g), speed/(80 km/h), 4 wheel slips, 4 pressures "
            f"/p_max, mu (friction_info {self.cfg_env['friction_info']!r}); not the manoeuvre clock")
        ho = self.cfg_env["heldout"]
        self.conditions = esc.heldout_conditions(ho)
        self.final_conditions = esc.heldout_conditions(
            {**ho, "surfaces": ho.get("final_surfaces", ho["surfaces"])}, ho.get("final_amplitude_factors"))
        if dry_run:
            self.conditions = self.final_conditions = [dict(self.conditions[0], amplitude_factor=2.0)]

    def build(self, n_envs: int, seed: int):
        from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

        rcfg = self.cfg.get("reward", {"kind": "env"})
        if rcfg.get("kind", "env") != "env":
            raise InputError(f"ESC: reward.kind must be 'env', got {rcfg.get('kind')!r}")
        penalty = float(rcfg.get("spin_penalty", 0.0))
        cfg_env = self.cfg_env
        venv = DummyVecEnv([lambda: self.esc.ESCTrainEnv(cfg_env, penalty) for _ in range(n_envs)])
        venv.seed(seed)
        return VecMonitor(venv)

    def evaluate(self, act, conditions) -> dict[str, Any]:
        return self.esc.evaluate_heldout(act, self.cfg_env, conditions, self.features)

    @staticmethod
    def scalars(r: dict[str, Any]) -> dict[str, float]:
        out = {"passed_fraction": r["passed_fraction"], "mean_return": r["mean_return"]}
        for s, v in r["surfaces"].items():
            out[f"{s}_n_passed"] = v["n_passed"]
            if v["worst_yrr_1_0"] is not None:
                out[f"{s}_worst_yrr_1_0"] = v["worst_yrr_1_0"]
        return out

    @staticmethod
    def summary(r: dict[str, Any]) -> str:
        def f(x):
            return "n/a" if x is None else f"{x:.3f}"

        per = ", ".join(f"{s} {v['n_passed']}/{v['n']} (worst YRR {f(v['worst_yrr_1_0'])}/{f(v['worst_yrr_1_75'])})"
                        for s, v in r["surfaces"].items())
        return f"held-out FMVSS 126 passed {r['passed_fraction']:.2f}: {per}"


_TASKS: dict[str, type[_ABSTask] | type[_ESCTask]] = {"tirenet/ABS-v0": _ABSTask, "tirenet/ESC-v0": _ESCTask}


# -- training ------------------------------------------------------------------------------
def _callbacks(total: int, task, vecnorm, eval_freq: int, history: list, time_limit_s: float | None = None,
               on_eval=None):
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm.auto import tqdm

    class Progress(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total, unit="step", unit_scale=True, desc="train", mininterval=2.0)
            self.t0 = time.perf_counter()
            self.stopped_early = False

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            if time_limit_s is not None and time.perf_counter() - self.t0 > time_limit_s:
                self.stopped_early = True
                return False
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    class HeldOut(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.last = 0

        def run(self) -> None:
            model = self.model

            def act(f):
                return model.predict(normalize(f, _stats(vecnorm)), deterministic=True)[0]

            t = time.perf_counter()
            r = task.evaluate(act, task.conditions)
            steps = int(self.num_timesteps)
            scalars = task.scalars(r)
            for k, v in scalars.items():
                self.logger.record(f"heldout/{k}", v)
            history.append({"timesteps": steps, "wall_s": time.perf_counter() - cbs_t0[0], **scalars})
            if on_eval is not None:     # a hook for the caller (train.sweep reports to Ray Tune)
                on_eval(history[-1])
            tqdm.write(f"[{steps:>9d} steps] {task.summary(r)} ({time.perf_counter() - t:.1f} s)")

        def _on_step(self) -> bool:
            if self.num_timesteps - self.last >= eval_freq:
                self.last = self.num_timesteps
                self.run()
            return True

    cbs_t0 = [time.perf_counter()]
    return [Progress(), HeldOut()]


def _stats(vecnorm) -> dict[str, Any]:
    rms = vecnorm.obs_rms
    return {"norm_obs": bool(vecnorm.norm_obs), "mean": rms.mean.tolist(), "var": rms.var.tolist(),
            "count": float(rms.count), "epsilon": float(vecnorm.epsilon), "clip_obs": float(vecnorm.clip_obs),
            "norm_reward": bool(vecnorm.norm_reward), "ret_var": float(vecnorm.ret_rms.var),
            "clip_reward": float(vecnorm.clip_reward), "gamma": float(vecnorm.gamma)}


def _activation(name: str):
    import torch.nn as nn

    table = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU, "silu": nn.SiLU}
    if name not in table:
        raise InputError(f"activation_fn must be one of {_ACTIVATIONS}, got {name!r}")
    return table[name]


# -- ONNX export -----------------------------------------------------------------------------
def export_actor(model, path: Path, n_features: int) -> None:
    """Export the deterministic actor (normalised features -> action in [-1, 1]) to ONNX."""
    import torch

    class Actor(torch.nn.Module):
        def __init__(self, policy, algo: str) -> None:
            super().__init__()
            self.policy, self.algo = policy, algo

        def forward(self, obs):
            if self.algo == "sac":
                # the deterministic action is tanh(mean); actor(obs, deterministic=True) builds
                # a torch Normal whose argument validation torch.export cannot trace
                mean, _, _ = self.policy.actor.get_action_dist_params(obs)
                return torch.tanh(mean)                              # tanh-squashed, in [-1, 1]
            feat = self.policy.extract_features(obs, self.policy.pi_features_extractor)
            mean = self.policy.action_net(self.policy.mlp_extractor.forward_actor(feat))
            return torch.clamp(mean, -1.0, 1.0)

    algo = "sac" if type(model).__name__ == "SAC" else "ppo"
    actor = Actor(model.policy, algo).eval()
    x = torch.zeros(2, n_features)
    batch = torch.export.Dim("batch", min=1, max=65536)
    with torch.no_grad():
        prog = torch.onnx.export(actor, (x,), dynamo=True, opset_version=20, input_names=["obs"],
                                 output_names=["action"], dynamic_shapes={"obs": {0: batch}})
    cast("torch.onnx.ONNXProgram", prog).save(str(path))  # dynamo=True returns a program


def parity(model, onnx_policy: OnnxPolicy, z: np.ndarray) -> float:
    """Largest |a_onnx - a_sb3| of the deterministic action on normalised features ``z``."""
    a_sb3 = model.predict(z, deterministic=True)[0]
    a_onnx = onnx_policy.act_normalized(z)
    return float(np.max(np.abs(a_sb3 - a_onnx)))


# -- entry point ---------------------------------------------------------------------------
def get_args_parser(add_help: bool = True, prog: str | None = None) -> argparse.ArgumentParser:
    p = ArgumentParser(prog=prog or "python -m train.policy", description=__doc__, add_help=add_help,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="tirenet/ABS-v0", choices=ENV_IDS,
                   help="environment id (default tirenet/ABS-v0)")
    p.add_argument("--algo", default="ppo", choices=("ppo", "sac"),
                   help="stable-baselines3 algorithm (default ppo)")
    p.add_argument("--config", required=True, help="plain-YAML config (train/configs/*.yaml)")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="training seed (default 0)")
    p.add_argument("--name", default=None, help="checkpoint name (default <config name>_s<seed>)")
    p.add_argument("--out-dir", default="runs",
                   help="folder the checkpoint <name>/ is written under (default: runs, in the current "
                        "folder; the repository's shipped checkpoints/ only when named here)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing checkpoint <out-dir>/<name> (refused otherwise)")
    p.add_argument("--tb-dir", default="runs/tensorboard",
                   help="TensorBoard log folder (default runs/tensorboard; '' for none)")
    p.add_argument("--timesteps", type=int_at_least(1), default=None, help="override algo.<algo>.total_timesteps")
    p.add_argument("--n-envs", type=int_in_range(1, 4096), default=None, help="override env.n_envs")
    p.add_argument("--eval-freq", type=int_at_least(1), default=None, help="override eval.freq (env steps)")
    p.add_argument("--time-limit-min", type=finite_float(0.0, strict=True), default=None,
                   help="stop training after this many minutes of wall time (the card records it)")
    p.add_argument("--dry-run", action="store_true", help="tiny smoke run (CI, < 1 min)")
    return p


def train(args: argparse.Namespace) -> dict[str, Any]:
    """Train, export and write the checkpoint; returns the card."""
    from tirenet.extras import require

    require("yaml", "training a policy")
    cfg = load_config(args.config)
    if args.algo not in cfg["algo"]:
        raise InputError(f"{args.config}: no algo.{args.algo} section (has {sorted(cfg['algo'])})")
    if cfg["env"].get("id", args.env) != args.env:
        raise InputError(f"{args.config} is for {cfg['env']['id']}, not {args.env}")
    acfg = copy.deepcopy(cfg["algo"][args.algo])
    cfg_env = cfg["env"]
    task = _TASKS[args.env](cfg, bool(args.dry_run))
    n_envs = args.n_envs or int(cfg_env.get("n_envs", 32))
    total = int(args.timesteps or acfg["total_timesteps"])
    eval_freq = int(args.eval_freq or cfg.get("eval", {}).get("freq", 100_000))
    hyper = dict(acfg.get("hyperparams", {}))
    if args.dry_run:
        n_envs = min(n_envs, 8)
        total = min(total, 4096 if args.env == "tirenet/ABS-v0" else 1024)
        eval_freq = total // 2
        if args.algo == "ppo":
            hyper.update(n_steps=min(hyper.get("n_steps", 256), 128 if args.env == "tirenet/ABS-v0" else 64),
                         batch_size=256 if args.env == "tirenet/ABS-v0" else 128, n_epochs=2)
        else:
            hyper.update(learning_starts=256, buffer_size=min(hyper.get("buffer_size", 10_000), 10_000),
                         gradient_steps=1)
    name = args.name or f"{cfg.get('name', 'policy')}_s{args.seed}"
    folder = new_checkpoint_folder(args.out_dir, name, overwrite=args.overwrite)  # before training
    require(("torch", "stable_baselines3", "onnx", "onnxscript"), "training a policy")
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(int(cfg.get("torch_threads", 1)))
    features, columns = task.features, task.columns

    norm = acfg.get("normalize", {})
    vecnorm = VecNormalize(task.build(n_envs, args.seed), norm_obs=bool(norm.get("norm_obs", True)),
                           norm_reward=bool(norm.get("norm_reward", True)),
                           clip_obs=float(norm.get("clip_obs", 10.0)), gamma=float(hyper.get("gamma", 0.99)))
    pk = dict(acfg.get("policy_kwargs", {}))
    if "activation_fn" in pk:
        pk["activation_fn"] = _activation(pk["activation_fn"])
    cls = {"ppo": PPO, "sac": SAC}[args.algo]
    tb = (args.tb_dir or None) if not args.dry_run else None
    model = cls(acfg.get("policy", "MlpPolicy"), vecnorm, seed=args.seed, device="cpu", verbose=0,
                tensorboard_log=tb, policy_kwargs=pk, **hyper)
    history: list[dict] = []
    limit = None if args.time_limit_min is None else 60.0 * args.time_limit_min
    cbs = _callbacks(total, task, vecnorm, eval_freq, history, limit, getattr(args, "on_eval", None))
    t0 = time.perf_counter()
    model.learn(total_timesteps=total, callback=cbs, tb_log_name=name, progress_bar=False)
    wall = time.perf_counter() - t0
    steps = int(model.num_timesteps)

    # final held-out evaluation, frozen statistics
    stats = _stats(vecnorm)
    t1 = time.perf_counter()
    final = task.evaluate(lambda f: model.predict(normalize(f, stats), deterministic=True)[0],
                          task.final_conditions)
    eval_s = time.perf_counter() - t1

    folder.mkdir(parents=True, exist_ok=True)
    files = {"sb3": "model.zip", "normalization": "normalization.json", "onnx": "actor.onnx"}
    model.save(str(folder / files["sb3"]), exclude=["env", "replay_buffer"])
    (folder / files["normalization"]).write_text(json.dumps({**stats, "features": features,
                                                             "columns": columns}, indent=1))
    export_actor(model, folder / files["onnx"], len(columns))
    for extra in folder.glob("actor.onnx.data"):
        extra.unlink()

    observation = {"features": features, "columns": columns,
                   "normalization": "VecNormalize obs statistics (normalization.json)"}
    if task.observation_note:
        observation["description"] = task.observation_note
    card = {
        "format": CARD_FORMAT, "version": POLICY_CARD_VERSION, "kind": "policy", "name": name,
        "env_id": args.env, "algo": args.algo, "friction_info": cfg_env["friction_info"],
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "command": "python -m train.policy " + " ".join(shlex.quote(a) for a in args._argv),
        "seed": args.seed, "dry_run": bool(args.dry_run),
        "config": cfg, "config_file": str(args.config),
        "observation": observation,
        "action": task.action,
        "files": files, "sha256": {},
        "metrics": {"env_steps": steps, "train_wall_s": wall, "env_steps_per_s": steps / wall,
                    "n_envs": n_envs, "total_timesteps_requested": total,
                    "time_limit_min": args.time_limit_min, "stopped_by_time_limit": cbs[0].stopped_early,
                    "cpu_count": os.cpu_count(), "torch_threads": int(cfg.get("torch_threads", 1)),
                    "heldout_final": final, "heldout_eval_s": eval_s,
                    "heldout_history": history},
        "versions": _versions(),
    }
    if hasattr(task, "card_extra"):
        card.update(task.card_extra())
    _write_card(folder, card)
    # parity: deterministic SB3 action vs ONNX on features seen in held-out runs + random ones
    onnx_policy = OnnxPolicy(folder)
    rng = np.random.default_rng(args.seed)
    seen: list[np.ndarray] = []

    def act_and_record(f):
        seen.append(f)
        return model.predict(normalize(f, stats), deterministic=True)[0]

    task.evaluate(act_and_record, task.conditions[:4])
    z = np.concatenate([normalize(np.concatenate(seen)[::7], stats),
                        rng.normal(0, 2, (512, len(columns))).astype(np.float32)])
    diff = parity(model, onnx_policy, z)
    card["metrics"]["onnx_max_abs_diff"] = diff
    card["metrics"]["onnx_parity_n"] = int(z.shape[0])
    _write_card(folder, card)
    read_policy_card(folder)
    if not diff <= PARITY_TOL:
        raise RuntimeError(f"ONNX parity failed: max |diff| {diff:.2e} > {PARITY_TOL}")
    size = sum(p.stat().st_size for p in folder.iterdir())
    print(f"{name}: {steps} env steps in {wall:.0f} s ({steps / wall:.0f} steps/s); {task.summary(final)}; "
          f"ONNX parity {diff:.1e}; {folder} ({size / 1024:.0f} KiB)")
    return card


def _write_card(folder: Path, card: dict) -> None:
    card["sha256"] = {n: sha256_file(folder / n) for n in card["files"].values()}
    card.pop(CARD_HASH_KEY, None)
    card[CARD_HASH_KEY] = seal_card(card)[CARD_HASH_KEY]   # the card's own hash, last
    (folder / "card.json").write_text(json.dumps(card, indent=1, allow_nan=True))


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    return {"python": sys.version.split()[0], "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__, "numpy": np.__version__}


def main(argv: Sequence[str] | None = None, prog: str | None = None) -> dict[str, Any]:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = get_args_parser(prog=prog).parse_args(argv)
    args._argv = argv
    return train(args)


if __name__ == "__main__":
    from tirenet.clikit import run_guarded

    raise SystemExit(run_guarded(main))
