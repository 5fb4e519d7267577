"""Run a learned (reinforcement-learning) controller from its checkpoint, without SB3 or torch.

A policy checkpoint is a folder ``checkpoints/<name>/`` written by ``python -m
train.policy`` with

- ``card.json``: kind ``"policy"``, the env id, algorithm, friction information, the
  command, seed, the full training config, the observation features, the files with
  their SHA-256, and metrics (training speed, held-out evaluation, ONNX parity);
- ``actor.onnx``: the deterministic actor: input ``obs`` (n, k) **normalised
  features**, output ``action`` (n, 2) in [-1, 1] (the Gaussian mean of PPO clipped to
  the action box, or SAC's tanh-squashed mean);
- ``normalization.json``: the observation statistics of SB3's ``VecNormalize`` (mean,
  var, epsilon, clip) as JSON, never a pickle;
- ``model.zip``: the SB3 model, to resume training or compare with SB3
  (:func:`load_sb3`; SB3 zips hold pickles: load only checkpoints we wrote ourselves,
  and only after the card's hashes verify, which :func:`load_sb3` does).

Observation features of ABS policies (:func:`abs_features`, the card's
``observation.features`` lists the columns): the ABS-v0 observation (see
:class:`envs.abs.ABSEnv`) without the constant friction-mode one-hot, plus the slip
of each axle computed from the (normalised) wheel speed and vehicle-speed signal,
``(w - v)/max(v, 0.05)`` clipped to [-1.5, 0.5]. A friction-**unaware** policy has no
friction column at all (``friction_info`` ``"none"``: it never sees mu).

:class:`OnnxPolicy` maps raw env observations to actions; :class:`LearnedABS` is a
rule-based-style controller (``reset()``, ``act(Measurements) -> pressure [Pa]``) for
:func:`envs.abs.run_episode` and :mod:`tirenet.bench.abs_eval`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from tirenet.checkpoint import CheckpointError
from tirenet.checkpoint import read_card as _read_card
from tirenet.control.abs import Measurements
from tirenet.vehicle.longitudinal import G_MPS2

__all__ = ["POLICY_CARD_VERSION", "ABS_FEATURES", "abs_features", "read_policy_card", "OnnxPolicy",
           "LearnedABS", "load_sb3", "CheckpointError"]

POLICY_CARD_VERSION = 1
_REQUIRED = ("format", "version", "kind", "name", "env_id", "algo", "friction_info", "command", "seed",
             "config", "observation", "files", "sha256", "metrics")
_ROLES = ("onnx", "normalization", "sb3")

# ABS-v0 observation columns (envs.abs.ABSEnv docstring) and the derived features
_ABS_RAW = ("wheel_speed_f", "wheel_speed_r", "vehicle_speed", "accel_g", "pressure_f", "pressure_r", "mu")
ABS_FEATURES = {
    "abs_slip_v1": _ABS_RAW + ("slip_f", "slip_r"),
    "abs_slip_nomu_v1": _ABS_RAW[:6] + ("slip_f", "slip_r"),
}
"""Feature sets of ABS policies: name -> column names."""
_SLIP_V_MIN = 0.05   # slip denominator floor, in units of v0
_SPEED_RANGE, _ACCEL_RANGE_G, _MU_RANGE = 1.5, 2.0, 2.5   # as envs.abs
_MODES = ("none", "oracle", "estimated")


def abs_features(obs: np.ndarray, features: str = "abs_slip_v1") -> np.ndarray:
    """ABS-v0 observations (n, 10) or (10,) -> policy features (n, k) float32."""
    if features not in ABS_FEATURES:
        raise ValueError(f"unknown ABS feature set {features!r}; known: {sorted(ABS_FEATURES)}")
    o = np.asarray(obs, dtype=np.float32)
    if o.ndim == 1:
        o = o[None]
    if o.ndim != 2 or o.shape[1] != 10:
        raise ValueError(f"ABS-v0 observations have shape (n, 10), got {np.shape(obs)}")
    v = np.maximum(o[:, 2:3], np.float32(_SLIP_V_MIN))
    slip = np.clip((o[:, 0:2] - o[:, 2:3]) / v, -1.5, 0.5)
    cols = 7 if features == "abs_slip_v1" else 6
    return np.concatenate([o[:, :cols], slip], axis=1).astype(np.float32)


def read_policy_card(folder: str | Path, *, verify: bool = True) -> dict:
    """Read and validate ``<folder>/card.json`` of a policy checkpoint (and the files' SHA-256).

    Raises
    ------
    CheckpointError
        Missing folder/card/file, invalid JSON, a missing key, wrong format, kind or
        version, an unknown feature set, or a hash mismatch.
    """
    folder = Path(folder)
    card_path = folder / "card.json"
    card = _read_card(folder, kind="policy", version=POLICY_CARD_VERSION, required=_REQUIRED,
                      verify=verify)
    if card["friction_info"] not in _MODES:
        raise CheckpointError(f"{card_path}: friction_info {card['friction_info']!r} not in {_MODES}")
    feats = card["observation"].get("features") if isinstance(card["observation"], dict) else None
    if feats not in ABS_FEATURES:
        raise CheckpointError(f"{card_path}: unknown observation features {feats!r}")
    if any(r not in card["files"] for r in _ROLES[:2]):
        raise CheckpointError(f"{card_path}: files must name at least {list(_ROLES[:2])}")
    return card


def read_normalization(path: str | Path) -> dict[str, Any]:
    """The observation statistics JSON (``mean``, ``var``, ``epsilon``, ``clip_obs``, ``norm_obs``)."""
    d = json.loads(Path(path).read_text())
    for k in ("mean", "var", "epsilon", "clip_obs", "norm_obs"):
        if k not in d:
            raise CheckpointError(f"{path}: missing key {k!r}")
    return d


def normalize(x: np.ndarray, stats: dict[str, Any]) -> np.ndarray:
    """SB3 ``VecNormalize.normalize_obs`` with the JSON statistics (float32)."""
    if not stats["norm_obs"]:
        return np.asarray(x, dtype=np.float32)
    mean = np.asarray(stats["mean"], dtype=np.float64)
    var = np.asarray(stats["var"], dtype=np.float64)
    z = np.clip((x - mean) / np.sqrt(var + stats["epsilon"]), -stats["clip_obs"], stats["clip_obs"])
    return z.astype(np.float32)


class OnnxPolicy:
    """The deterministic actor of a policy checkpoint, run by ONNX Runtime (no SB3, no torch).

    Parameters
    ----------
    folder : path
        Checkpoint folder (module docstring); the card and hashes are validated first.
    threads : int
        ONNX Runtime intra-op threads (1 by default).

    ``act(obs)``: raw ABS-v0 observations (10,) or (n, 10) -> actions (2,) or (n, 2)
    float32 in [-1, 1].
    """

    def __init__(self, folder: str | Path, *, threads: int = 1) -> None:
        import onnxruntime as ort

        self.folder = Path(folder)
        self.card = read_policy_card(self.folder)
        self.features = self.card["observation"]["features"]
        self.friction_info = self.card["friction_info"]
        self.stats = read_normalization(self.folder / self.card["files"]["normalization"])
        n_feat = len(ABS_FEATURES[self.features])
        if len(self.stats["mean"]) != n_feat:
            raise CheckpointError(f"{self.folder}: normalisation has {len(self.stats['mean'])} columns, "
                                  f"features {self.features!r} have {n_feat}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(self.folder / self.card["files"]["onnx"]), opts,
                                            providers=["CPUExecutionProvider"])
        self._input = self.session.get_inputs()[0].name

    def features_of(self, obs: np.ndarray) -> np.ndarray:
        """Normalised policy input (n, k) of raw observations."""
        return normalize(abs_features(obs, self.features), self.stats)

    def act_normalized(self, z: np.ndarray) -> np.ndarray:
        """Actions (n, 2) of already normalised features (n, k)."""
        return self.session.run(None, {self._input: np.ascontiguousarray(z, dtype=np.float32)})[0]

    def act(self, obs: np.ndarray) -> np.ndarray:
        single = np.ndim(obs) == 1
        a = self.act_normalized(self.features_of(obs))
        return a[0] if single else a


class LearnedABS:
    """A learned ABS policy as a controller of :func:`envs.abs.run_episode` / the ABS eval.

    ``act(Measurements)`` rebuilds the ABS-v0 observation from the measurements (the
    layout of :class:`envs.abs.ABSEnv`: speeds over ``v0``, acceleration over g,
    pressures over ``p_max``, the friction information and the one-hot of
    ``friction_info``), runs the policy and returns the pressure command [Pa] (2,).

    Parameters
    ----------
    policy : OnnxPolicy (or any object with ``act(obs) -> action``) or a checkpoint folder
    env : ABSEnv
        The environment it drives (``v0``, rolling radius, ``p_max``, friction mode).
    """

    def __init__(self, policy: OnnxPolicy | str | Path, env: Any) -> None:
        self.policy = OnnxPolicy(policy) if isinstance(policy, (str, Path)) else policy
        base = getattr(env, "unwrapped", env)
        self.v0 = float(base.v0_mps)
        self.re_m = float(base.vehicle.re_m)
        self.p_max = float(base.p_max)
        self.onehot = np.eye(3, dtype=np.float32)[_MODES.index(base.mode)]

    def reset(self) -> None:
        pass

    def observation(self, m: Measurements) -> np.ndarray:
        """The ABS-v0 observation (10,) float32 of one measurement."""
        obs = np.empty(10, dtype=np.float32)
        w = np.asarray(m.wheel_speed_radps, dtype=np.float64) * self.re_m / self.v0
        obs[0:2] = np.clip(w, 0.0, _SPEED_RANGE)
        obs[2] = min(max(m.speed_mps, 0.0), _SPEED_RANGE * self.v0) / self.v0
        obs[3] = min(max(m.accel_mps2, -_ACCEL_RANGE_G * G_MPS2), _ACCEL_RANGE_G * G_MPS2) / G_MPS2
        obs[4:6] = np.asarray(m.pressure_pa, dtype=np.float64) / self.p_max
        obs[6] = min(float(m.mu), _MU_RANGE)
        obs[7:10] = self.onehot
        return obs

    def act(self, m: Measurements) -> np.ndarray:
        a = self.policy.act(self.observation(m)).astype(np.float64)
        return (np.clip(a, -1.0, 1.0) + 1.0) * 0.5 * self.p_max


def load_sb3(folder: str | Path, *, device: str = "cpu"):
    """The SB3 model of a checkpoint we wrote (hashes verified before the zip is unpickled)."""
    folder = Path(folder)
    card = read_policy_card(folder)
    if "sb3" not in card["files"]:
        raise CheckpointError(f"{folder}: the card lists no SB3 model")
    from stable_baselines3 import PPO, SAC

    cls = {"ppo": PPO, "sac": SAC}.get(card["algo"])
    if cls is None:
        raise CheckpointError(f"{folder}: unknown algo {card['algo']!r}")
    return cls.load(str(folder / card["files"]["sb3"]), device=device)
