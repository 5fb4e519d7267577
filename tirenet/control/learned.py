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

ESC policies (``env_id`` ``tirenet/ESC-v0``) see the features of :class:`ESCFeatures`
(``ESC_FEATURES``): the yaw rate against the friction-bounded reference of
:class:`tirenet.control.esc.ReferenceModel` at the friction the car is told, a kinematic
sideslip estimate (a leaky integrator, so the features carry state: one
:class:`ESCFeatures` per vehicle, reset with the episode), the speed, steering, wheel
slips, pressures and the told friction. They act through :func:`esc_action` (3 numbers:
steering correction and signed front / rear differential braking, see ``ESC_ACTION``).
:class:`LearnedESC` is a controller like :class:`tirenet.control.esc.FrictionAwareESC`
(``reset()``, ``__call__(ESCMeasurements, dt) -> (steering correction [rad], pressures
(4,) [Pa])``) for :func:`envs.esc.run_esc_episode`.
"""

from __future__ import annotations

import math
import reprlib
from pathlib import Path
from typing import Any, cast

import numpy as np

from tirenet.checkpoint import CheckpointError, onnx_session
from tirenet.checkpoint import read_card as _read_card
from tirenet.errors import InputError
from tirenet.control.abs import Measurements
from tirenet.friction_info import FRICTION_MODES
from tirenet.vehicle.longitudinal import G_MPS2

__all__ = ["POLICY_CARD_VERSION", "ABS_FEATURES", "ABS_ACTIONS", "abs_features", "abs_env_action",
           "ABS_ESTIMATE_COLUMNS", "abs_estimate_columns", "abs_obs_width",
           "abs_action_name", "read_policy_card", "OnnxPolicy",
           "LearnedABS", "load_sb3", "CheckpointError", "ESC_FEATURES", "ESC_ACTION", "ESCFeatures",
           "esc_action", "esc_env_action", "LearnedESC"]

POLICY_CARD_VERSION = 1
_REQUIRED = ("format", "version", "kind", "name", "env_id", "algo", "friction_info", "command", "seed",
             "config", "observation", "files", "sha256", "metrics")
_ROLES = ("onnx", "normalization", "sb3")

# ABS-v0 observation columns (envs.abs.ABSEnv docstring) and the derived features
_ABS_RAW = ("wheel_speed_f", "wheel_speed_r", "vehicle_speed", "accel_g", "pressure_f", "pressure_r", "mu")
ABS_ESTIMATE_COLUMNS = ("mu_valid", "mu_std")
"""The estimate's flags appended to the ABS-v0 observation for ``abs_slip_est_v1``
(:func:`abs_estimate_columns`): validity (0/1) and sigma [-] capped at the mu range."""
ABS_FEATURES = {
    "abs_slip_v1": _ABS_RAW + ("slip_f", "slip_r"),
    "abs_slip_nomu_v1": _ABS_RAW[:6] + ("slip_f", "slip_r"),
    "abs_slip_est_v1": _ABS_RAW + ("slip_f", "slip_r") + ABS_ESTIMATE_COLUMNS,
}
"""Feature sets of ABS policies: name -> column names. ``abs_slip_est_v1`` (estimated
friction) reads the ABS-v0 observation extended by :func:`abs_estimate_columns`
(12 columns); the others read the 10 columns of the ABS-v0 observation."""
_SLIP_V_MIN = 0.05   # slip denominator floor, in units of v0
_SPEED_RANGE, _ACCEL_RANGE_G, _MU_RANGE = 1.5, 2.0, 2.5   # as envs.abs
_MODES = FRICTION_MODES


ABS_MU_FULL_RANGE = 0.8
"""Friction at and above which ``abs_pressure_mu_v1`` spans the full ``[0, p_max]`` (ours).

Chosen from the friction-aware rule-based ABS on ABS-v0 (100 km/h, 1500 kg, oracle mu):
it regulates at 6.7-10 MPa per unit of the observed mu (front 10.0 MPa on dry asphalt,
mu 1.15; rear 1.15 MPa on ice, mu 0.115), so a range of ``16 MPa * mu/0.8`` leaves at
least twice the regulated pressure on every catalogue surface."""
ABS_MIN_RANGE = 0.1
"""Smallest fraction of ``p_max`` of ``abs_pressure_mu_v1`` (1.6 MPa; ours: three times what
ice at mu 0.05 needs, and a floor when a friction estimate reads near zero)."""
ABS_ACTIONS = {
    "abs_pressure_v1": "brake pressure (front, rear): p = (a + 1)/2 * p_max",
    "abs_pressure_mu_v1": (f"brake pressure (front, rear): p = (a + 1)/2 * s * p_max with "
                           f"s = clip(mu/{ABS_MU_FULL_RANGE}, {ABS_MIN_RANGE}, 1), mu the observed "
                           "friction information (obs[6]); the ABS-v0 action is (a + 1)*s - 1"),
}
"""Action maps of ABS policies (the card's ``action.name``): name -> meaning.

``abs_pressure_mu_v1`` is for friction-aware policies: the actor's range is scaled with
the friction it is told, so the same action resolution (and exploration noise) covers
ice's 1 MPa as well as dry asphalt's 10 MPa. A card without a name is ``abs_pressure_v1``.
"""


def abs_env_action(a: np.ndarray, mu: np.ndarray | float, action: str = "abs_pressure_v1") -> np.ndarray:
    """Actor outputs ``a`` (n, 2) or (2,) in [-1, 1] -> ABS-v0 actions in [-1, 1] (float32).

    Parameters
    ----------
    a : array
        Actor outputs (clipped to [-1, 1] here).
    mu : float or array (n,)
        The friction information of the ABS-v0 observation (column 6) [-]; unused by
        ``abs_pressure_v1``.
    action : str
        A key of :data:`ABS_ACTIONS`.
    """
    if action not in ABS_ACTIONS:
        raise InputError(f"unknown ABS action map {action!r}; known: {sorted(ABS_ACTIONS)}")
    a = np.clip(np.asarray(a, dtype=np.float32), -1.0, 1.0)
    if action == "abs_pressure_v1":
        return a
    s = np.clip(np.asarray(mu, dtype=np.float32) / np.float32(ABS_MU_FULL_RANGE),
                np.float32(ABS_MIN_RANGE), np.float32(1.0))
    if a.ndim == 2:
        s = np.reshape(s, (-1, 1))
    return ((a + 1.0) * s - 1.0).astype(np.float32)


def abs_estimate_columns(mu_valid: Any, mu_std: Any) -> np.ndarray:
    """The estimate's flags as observation columns (n, 2) float32 (:data:`ABS_ESTIMATE_COLUMNS`).

    Parameters
    ----------
    mu_valid : bool or array (n,)
        The estimate's validity flag (``Measurements.mu_valid``, ABS-v0 ``info["mu_valid"]``;
        None counts as not valid).
    mu_std : float or array (n,)
        Its sigma [-] (inf before the first fit; None counts as inf), capped at the friction
        range 2.5 (no information).
    """
    valid = np.atleast_1d(np.asarray(False if mu_valid is None else mu_valid, dtype=np.float64))
    std = np.atleast_1d(np.asarray(math.inf if mu_std is None else mu_std, dtype=np.float64))
    std = np.where(np.isnan(std), _MU_RANGE, np.minimum(std, _MU_RANGE))
    return np.stack(np.broadcast_arrays((valid > 0).astype(np.float64), std), axis=1).astype(np.float32)


def abs_obs_width(features: str) -> int:
    """Columns of the observation a feature set reads: 10 (ABS-v0), 12 with the estimate's flags."""
    return 12 if features == "abs_slip_est_v1" else 10


def abs_features(obs: np.ndarray, features: str = "abs_slip_v1") -> np.ndarray:
    """ABS-v0 observations (n, 10) or (10,) -> policy features (n, k) float32.

    ``abs_slip_est_v1`` reads (n, 12): the ABS-v0 observation, then
    :func:`abs_estimate_columns` (passed through as the last two features).
    """
    if features not in ABS_FEATURES:
        raise InputError(f"unknown ABS feature set {features!r}; known: {sorted(ABS_FEATURES)}")
    o = np.asarray(obs, dtype=np.float32)
    if o.ndim == 1:
        o = o[None]
    width = abs_obs_width(features)
    if o.ndim != 2 or o.shape[1] != width:
        raise InputError(f"ABS-v0 observations for {features!r} have shape (n, {width}), got {np.shape(obs)}")
    v = np.maximum(o[:, 2:3], np.float32(_SLIP_V_MIN))
    slip = np.clip((o[:, 0:2] - o[:, 2:3]) / v, -1.5, 0.5)
    cols = 6 if features == "abs_slip_nomu_v1" else 7
    return np.concatenate([o[:, :cols], slip, o[:, 10:width]], axis=1).astype(np.float32)


def read_policy_card(folder: str | Path, *, verify: bool = True) -> dict:
    """Read and validate ``<folder>/card.json`` of a policy checkpoint (and the files' SHA-256).

    Raises
    ------
    CheckpointError
        Missing folder/card/file, invalid JSON, a missing key, wrong format, kind or
        version, an unknown feature set, or a hash mismatch.
    """
    return _read_card(folder, kind="policy", version=POLICY_CARD_VERSION, required=_REQUIRED,
                      verify=verify, check=_check_policy_card)


def _check_policy_card(card: dict, card_path: Path) -> None:
    """The policy checks of :func:`read_policy_card` (before the hashes are compared)."""
    if not isinstance(card["friction_info"], str) or card["friction_info"] not in _MODES:
        raise CheckpointError(f"{card_path}: friction_info {card['friction_info']!r:.80} not in {_MODES}")
    feats = card["observation"].get("features") if isinstance(card["observation"], dict) else None
    if not isinstance(feats, str) or (feats not in ABS_FEATURES and feats not in ESC_FEATURES):
        raise CheckpointError(f"{card_path}: unknown observation features {feats!r:.80}; known: "
                              f"{sorted(ABS_FEATURES) + sorted(ESC_FEATURES)}")
    if any(r not in card["files"] for r in _ROLES[:2]):
        raise CheckpointError(f"{card_path}: files must name at least {list(_ROLES[:2])}")
    if feats in ABS_FEATURES:
        name = abs_action_name(card)
        if not isinstance(name, str) or name not in ABS_ACTIONS:
            raise CheckpointError(f"{card_path}: unknown ABS action map {name!r:.80}; "
                                  f"known: {sorted(ABS_ACTIONS)}")


def abs_action_name(card: dict) -> str:
    """The action map of an ABS policy card (``abs_pressure_v1`` when the card names none)."""
    action = card.get("action")
    return (action.get("name") if isinstance(action, dict) else None) or "abs_pressure_v1"


def read_normalization(path: str | Path) -> dict[str, Any]:
    """The observation statistics JSON (``mean``, ``var``, ``epsilon``, ``clip_obs``, ``norm_obs``).

    Raises
    ------
    CheckpointError
        Not JSON, a missing key, ``mean``/``var`` that are not equally long lists of finite
        numbers (``var`` >= 0), ``epsilon`` not finite and > 0, ``clip_obs`` not > 0
        (``inf`` allowed: no clipping) or ``norm_obs`` not a boolean.
    """
    from tirenet.checkpoint import read_json

    d = read_json(path, "normalisation statistics")
    if not isinstance(d, dict):
        raise CheckpointError(f"{path}: must be a JSON object")
    for k in ("mean", "var", "epsilon", "clip_obs", "norm_obs"):
        if k not in d:
            raise CheckpointError(f"{path}: missing key {k!r}")
    def numbers(k):
        v = d[k]
        if not (isinstance(v, list) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                  for x in v)):
            raise CheckpointError(f"{path}: {k!r} must be a non-empty list of numbers")
        a = np.asarray(v, dtype=np.float64)
        if not np.isfinite(a).all():
            raise CheckpointError(f"{path}: {k!r} has non-finite values")
        return a
    mean, var = numbers("mean"), numbers("var")
    if len(mean) != len(var):
        raise CheckpointError(f"{path}: 'mean' has {len(mean)} values, 'var' {len(var)}")
    if (var < 0).any():
        raise CheckpointError(f"{path}: 'var' has negative values (first at index "
                              f"{int(np.argmax(var < 0))}: {var[var < 0][0]})")
    eps, clip = d["epsilon"], d["clip_obs"]
    if isinstance(eps, bool) or not isinstance(eps, (int, float)) or not (np.isfinite(eps) and eps > 0):
        raise CheckpointError(f"{path}: 'epsilon' must be a finite number > 0, got {eps!r:.80}")
    if isinstance(clip, bool) or not isinstance(clip, (int, float)) or not clip > 0:
        raise CheckpointError(f"{path}: 'clip_obs' must be a number > 0, got {clip!r:.80}")
    if not isinstance(d["norm_obs"], bool):
        raise CheckpointError(f"{path}: 'norm_obs' must be true or false, got {d['norm_obs']!r:.80}")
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

    ``act(obs)``: raw ABS-v0 observations (10,) or (n, 10) (12 columns for ``abs_slip_est_v1``:
    :func:`abs_features`) -> ABS-v0 actions (2,) or
    (n, 2) float32 in [-1, 1], through the card's action map (:func:`abs_env_action`;
    :meth:`act_normalized` gives the actor's own output). ESC policies have stateful features: use :class:`LearnedESC`
    (or :class:`ESCFeatures` and :meth:`act_normalized`).
    """

    def __init__(self, folder: str | Path, *, threads: int = 1) -> None:
        import onnxruntime as ort

        self.folder = Path(folder)
        self.card = read_policy_card(self.folder)
        self.features = self.card["observation"]["features"]
        self.action = abs_action_name(self.card) if self.features in ABS_FEATURES else None
        self.friction_info = self.card["friction_info"]
        self.stats = read_normalization(self.folder / self.card["files"]["normalization"])
        n_feat = len(ABS_FEATURES.get(self.features) or ESC_FEATURES[self.features])
        if len(self.stats["mean"]) != n_feat:
            raise CheckpointError(f"{self.folder}: normalisation has {len(self.stats['mean'])} columns, "
                                  f"features {self.features!r} have {n_feat}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        self.session = onnx_session(self.folder / self.card["files"]["onnx"], opts, n_inputs=1)
        self._input = self.session.get_inputs()[0].name

    def features_of(self, obs: np.ndarray) -> np.ndarray:
        """Normalised policy input (n, k) of raw ABS-v0 observations."""
        if self.features not in ABS_FEATURES:
            raise InputError(f"{self.folder}: features {self.features!r} are stateful (ESC); "
                             "use LearnedESC or ESCFeatures + act_normalized")
        return normalize(abs_features(obs, self.features), self.stats)

    def act_normalized(self, z: np.ndarray) -> np.ndarray:
        """Actions (n, m) of already normalised features (n, k)."""
        return self.session.run(None, {self._input: np.ascontiguousarray(z, dtype=np.float32)})[0]

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions of raw ABS-v0 observations (10,) or (n, 10) (12 columns for ``abs_slip_est_v1``);
        non-finite ones are refused.

        Raises
        ------
        InputError
            An observation with NaN or inf (a policy has no answer for it).
        """
        # check in float64 (any dtype, objects included) before the float32 cast of the
        # features: a finite value beyond float32's range would become inf there
        try:
            if np.iscomplexobj(obs):
                raise TypeError("complex")
            o = np.asarray(obs, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{self.folder.name}: observations must be real numbers, got "
                             f"{reprlib.repr(obs)}") from None
        bad = ~(np.abs(o) <= np.finfo(np.float32).max)  # NaN, inf and beyond float32
        if bad.any():
            raise InputError(f"{self.folder.name}: observations must be finite and within "
                             f"float32 range; {int(bad.sum())} NaN/inf/out-of-range value(s)")
        single = np.ndim(obs) == 1
        a = self.act_normalized(self.features_of(obs))
        # features_of raised unless these are ABS features, which have an action map
        a = abs_env_action(a, np.reshape(np.asarray(obs, dtype=np.float32), (a.shape[0], -1))[:, 6],
                           cast(str, self.action))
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
        self.re_m = float(base.re_m)         # the car's nominal rolling radius
        self.p_max = float(base.p_max)
        self.onehot = np.eye(3, dtype=np.float32)[_MODES.index(base.mode)]

    def reset(self) -> None:
        pass

    def observation(self, m: Measurements) -> np.ndarray:
        """The ABS-v0 observation (10,) float32 of one measurement; (12,) with the estimate's
        flags (:func:`abs_estimate_columns`) for a policy whose features read them."""
        obs = np.empty(10, dtype=np.float32)
        w = np.asarray(m.wheel_speed_radps, dtype=np.float64) * self.re_m / self.v0
        obs[0:2] = np.clip(w, 0.0, _SPEED_RANGE)
        obs[2] = min(max(m.speed_mps, 0.0), _SPEED_RANGE * self.v0) / self.v0
        obs[3] = min(max(m.accel_mps2, -_ACCEL_RANGE_G * G_MPS2), _ACCEL_RANGE_G * G_MPS2) / G_MPS2
        obs[4:6] = np.asarray(m.pressure_pa, dtype=np.float64) / self.p_max
        obs[6] = min(float(m.mu), _MU_RANGE)
        obs[7:10] = self.onehot
        if abs_obs_width(getattr(self.policy, "features", "")) > 10:    # the estimate's flags too
            return np.concatenate([obs, abs_estimate_columns(m.mu_valid, m.mu_std)[0]])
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

    algos: dict[str, type[PPO] | type[SAC]] = {"ppo": PPO, "sac": SAC}
    cls = algos.get(card["algo"])
    if cls is None:
        raise CheckpointError(f"{folder}: unknown algo {card['algo']!r}")
    return cls.load(str(folder / card["files"]["sb3"]), device=device)


# -- ESC policies ---------------------------------------------------------------------------
_ESC_V_SCALE_MPS = 80.0 / 3.6       # speed feature unit: the FMVSS 126 test speed
_ESC_BETA_LEAK_S = 3.0              # as tirenet.control.esc.ESCGains.beta_leak_s
_ESC_SLIP_V_MIN_MPS = 1.0
ESC_FEATURES = {
    "esc_ref_v1": ("yaw_rate", "yaw_rate_ref", "yaw_rate_error", "steering_wheel", "ay_g", "beta_hat",
                   "beta_hat_over_bound", "speed_over_80kmh", "slip_fl", "slip_fr", "slip_rl", "slip_rr",
                   "pressure_fl", "pressure_fr", "pressure_rl", "pressure_rr", "mu"),
}
"""Feature sets of ESC policies: name -> column names (see :class:`ESCFeatures`)."""
ESC_ACTION = {
    "name": "esc_afs_diffbrake_v1", "shape": [3], "low": -1.0, "high": 1.0,
    "meaning": "u[0]*afs_max: road-wheel steering correction (afs_max 5 deg); u[1]: front axle, "
               "u[2]: rear axle differential braking, pressure max(0, u)*p_max on the left wheel and "
               "max(0, -u)*p_max on the right one (u > 0 brakes the left wheel: a positive, "
               "counter-clockwise yaw moment); no ESC is u = 0",
}
"""The action of ESC policies (:func:`esc_action`), as written on the card."""


class ESCFeatures:
    """Policy features of an ESC-v0 vehicle, one control step at a time (stateful).

    Columns (``ESC_FEATURES["esc_ref_v1"]``), all from the ESC-v0 observation (the
    measurements of :class:`tirenet.control.esc.ESCMeasurements`) and the car's design
    data in ``reference`` (no simulator truth beyond the friction the car is told):

    - ``yaw_rate`` r [rad/s] (yaw-rate sensor);
    - ``yaw_rate_ref`` r_ref [rad/s]: :meth:`ReferenceModel.yaw_rate` of the driver's
      road-wheel angle ``steering_wheel/steering_ratio`` at the speed signal, bounded by
      ``0.85*mu*g/vx`` with the told ``mu``;
    - ``yaw_rate_error`` r - r_ref [rad/s];
    - ``steering_wheel`` [rad]; ``ay_g`` lateral acceleration over g;
    - ``beta_hat`` [rad]: the kinematic sideslip estimate of the rule-based ESC,
      ``dbeta/dt = ay/vx - r - beta/3 s`` (leaky integrator, Euler, one step per call);
    - ``beta_hat_over_bound``: ``beta_hat/atan(0.02*mu*g)``;
    - ``speed_over_80kmh``: speed signal over 22.2 m/s;
    - ``slip_fl`` ... ``slip_rr``: ``(omega*Re - vx)/max(vx, 1 m/s)`` clipped to [-1.5, 0.5];
    - ``pressure_fl`` ... ``pressure_rr``: measured brake pressures over ``p_max``;
    - ``mu``: the friction information (oracle, estimated or the assumed 0.8).

    The manoeuvre clock and the friction-mode one-hot of the observation are not used (a
    real ESC knows neither).

    Parameters
    ----------
    reference : tirenet.control.esc.ReferenceModel
        The car's reference model (``ESCEnv.reference``).
    dt_s : float
        Control period [s] (``ESCEnv.dt_control``, 0.01).
    p_max_pa : float
        Brake pressure limit [Pa] (``ESCEnv.p_max``).
    features : str
        Feature-set name (``ESC_FEATURES``).
    """

    def __init__(self, reference: Any, dt_s: float, p_max_pa: float, features: str = "esc_ref_v1") -> None:
        if features not in ESC_FEATURES:
            raise InputError(f"unknown ESC feature set {features!r}; known: {sorted(ESC_FEATURES)}")
        if not dt_s > 0 or not p_max_pa > 0:
            raise InputError(f"dt_s and p_max_pa must be > 0, got {dt_s}, {p_max_pa}")
        self.reference = reference
        self.features = features
        self.dt = float(dt_s)
        self.p_max = float(p_max_pa)
        self.ratio = float(reference.params.steering_ratio)
        self.reset()

    def reset(self) -> None:
        """Clear the sideslip estimate (start of an episode)."""
        self.beta_hat = 0.0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """ESC-v0 observation (>= 13 values: the layout of :class:`envs.esc.ESCEnv`) -> features (17,)."""
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim != 1 or o.shape[0] < 13:
            raise InputError(f"an ESC-v0 observation has shape (17,), got {np.shape(obs)}")
        r, ay, sw, v = float(o[0]), float(o[1]), float(o[2]), float(o[3])
        mu = max(float(o[12]), 0.05)
        vx = max(v, _ESC_SLIP_V_MIN_MPS)
        r_ref = self.reference.yaw_rate(sw / self.ratio, vx, mu)
        self.beta_hat += self.dt * (ay / vx - r - self.beta_hat / _ESC_BETA_LEAK_S)
        beta_max = self.reference.sideslip_bound(mu)
        out = np.empty(17, dtype=np.float32)
        out[0:8] = (r, r_ref, r - r_ref, sw, ay / G_MPS2, self.beta_hat, self.beta_hat / beta_max,
                    v / _ESC_V_SCALE_MPS)
        out[8:12] = np.clip((o[4:8] - vx) / vx, -1.5, 0.5)
        out[12:16] = o[8:12] / self.p_max
        out[16] = float(o[12])
        return out

    @staticmethod
    def observation_of(m: Any, onehot: np.ndarray | None = None) -> np.ndarray:
        """The ESC-v0 observation layout (17,) of an :class:`ESCMeasurements` (clock 0)."""
        o = np.zeros(17, dtype=np.float64)
        o[0:4] = (m.yaw_rate_radps, m.ay_mps2, m.steering_wheel_rad, m.speed_mps)
        o[4:8] = np.asarray(m.wheel_speeds_mps, dtype=np.float64)
        o[8:12] = np.asarray(m.pressures_pa, dtype=np.float64)
        o[12] = m.mu
        if onehot is not None:
            o[14:17] = onehot
        return o


def esc_action(u: np.ndarray, afs_max_rad: float, p_max_pa: float) -> tuple[float, np.ndarray]:
    """Policy action (3,) in [-1, 1] -> (steering correction [rad], pressures FL, FR, RL, RR [Pa]).

    See ``ESC_ACTION``: ``u[0]*afs_max_rad``; front ``u[1]`` and rear ``u[2]``
    differential braking (``u > 0`` brakes the left wheel with ``u*p_max``, ``u < 0``
    the right one with ``-u*p_max``). Values are clipped to [-1, 1].
    """
    a = np.clip(np.asarray(u, dtype=np.float64).reshape(-1), -1.0, 1.0)
    if a.shape != (3,):
        raise InputError(f"an ESC policy action has 3 values, got shape {np.shape(u)}")
    p = np.array([max(a[1], 0.0), max(-a[1], 0.0), max(a[2], 0.0), max(-a[2], 0.0)]) * p_max_pa
    return float(a[0]) * afs_max_rad, p


def esc_env_action(u: np.ndarray) -> np.ndarray:
    """Policy action (3,) -> the ESC-v0 action (5,) (``[afs, 2*p/p_max - 1 for the 4 wheels]``)."""
    a = np.clip(np.asarray(u, dtype=np.float64).reshape(-1), -1.0, 1.0)
    if a.shape != (3,):
        raise InputError(f"an ESC policy action has 3 values, got shape {np.shape(u)}")
    p = np.array([max(a[1], 0.0), max(-a[1], 0.0), max(a[2], 0.0), max(-a[2], 0.0)])
    return np.concatenate([[a[0]], 2.0 * p - 1.0])


class LearnedESC:
    """A learned ESC policy as a controller of :func:`envs.esc.run_esc_episode`.

    Used like :class:`tirenet.control.esc.FrictionAwareESC`: ``reset()`` at the start
    of an episode, then once per control step ``ctl(ESCMeasurements, dt) ->
    (steering correction [rad], pressures (4,) [Pa])``. It rebuilds the ESC-v0
    observation from the measurements, computes :class:`ESCFeatures` (stateful),
    normalises them with the checkpoint's statistics and runs the ONNX actor (ONNX
    Runtime; no SB3, no torch). Deterministic: the same measurements give the same
    commands.

    Parameters
    ----------
    policy : OnnxPolicy or path
        An ESC policy checkpoint (``env_id`` ``tirenet/ESC-v0``) or its folder.
    reference : tirenet.control.esc.ReferenceModel
        The car's reference model (``ESCEnv.reference``).
    p_max_pa : float
        Brake pressure limit [Pa] (``ESCEnv.p_max``).
    afs_max_rad : float
        Steering correction limit [rad] (``ESCEnv.afs_max_rad``; the card's 5 deg).
    dt_s : float
        Control period [s] (``ESCEnv.dt_control``).
    """

    mode = "learned"

    def __init__(self, policy: OnnxPolicy | str | Path, reference: Any, *, p_max_pa: float = 16.0e6,
                 afs_max_rad: float = np.radians(5.0), dt_s: float = 0.01) -> None:
        self.policy = OnnxPolicy(policy) if isinstance(policy, (str, Path)) else policy
        card = self.policy.card
        if card["env_id"] != "tirenet/ESC-v0" or self.policy.features not in ESC_FEATURES:
            raise CheckpointError(f"{self.policy.folder}: not an ESC policy (env {card['env_id']!r}, "
                                  f"features {self.policy.features!r})")
        self.friction_info = self.policy.friction_info
        self.afs_max_rad = float(afs_max_rad)
        self.p_max = float(p_max_pa)
        self.feat = ESCFeatures(reference, dt_s, p_max_pa, self.policy.features)
        self.last_r_ref = 0.0
        self.last_action = np.zeros(3, dtype=np.float32)

    @classmethod
    def for_env(cls, policy: OnnxPolicy | str | Path, env: Any) -> "LearnedESC":
        """The controller for an :class:`envs.esc.ESCEnv` (its reference, limits and period)."""
        base = getattr(env, "unwrapped", env)
        return cls(policy, base.reference, p_max_pa=base.p_max, afs_max_rad=base.afs_max_rad,
                   dt_s=base.dt_control)

    def reset(self) -> None:
        """Clear the feature state (sideslip estimate)."""
        self.feat.reset()
        self.last_r_ref = 0.0

    def __call__(self, m: Any, dt: float | None = None) -> tuple[float, np.ndarray]:
        if dt is not None and abs(dt - self.feat.dt) > 1e-9:
            raise InputError(f"control period {dt} s differs from the policy's {self.feat.dt} s")
        f = self.feat(ESCFeatures.observation_of(m))
        self.last_r_ref = float(f[1])
        u = self.policy.act_normalized(normalize(f[None], self.policy.stats))[0]
        self.last_action = u
        return esc_action(u, self.afs_max_rad, self.p_max)
