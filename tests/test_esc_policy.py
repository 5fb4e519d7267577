"""Learned ESC policies: training entry point (dry run), card, ONNX parity, LearnedESC, FMVSS 126 eval."""

import json
from pathlib import Path

import numpy as np
import pytest
from _extras import require_train
import yaml

from envs.esc import ESCEnv, run_esc_episode
from tirenet.checkpoint import sha256_file
from tirenet.control.learned import (ESC_FEATURES, ESCFeatures, LearnedESC, OnnxPolicy, esc_action,
                                     esc_env_action, load_sb3, normalize, read_policy_card)
from train.esc import ESCTrainEnv, _mirror_obs, check_env_config, heldout_conditions
from train.policy import PARITY_TOL, load_config, main

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "train/configs/esc_ppo_aware.yaml"
SHIPPED = ROOT / "checkpoints/esc_ppo_aware_s0"


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    require_train()
    out = tmp_path_factory.mktemp("esc_policies")
    card = main(["--env", "tirenet/ESC-v0", "--algo", "ppo", "--config", str(CONFIG), "--seed", "1",
                 "--dry-run", "--out-dir", str(out), "--name", "tiny_esc"])
    return out / "tiny_esc", card


def _parity(folder):
    require_train()
    pol = OnnxPolicy(folder)
    model = load_sb3(folder)
    k = len(ESC_FEATURES[pol.features])
    z = np.random.default_rng(0).normal(0, 2, (256, k)).astype(np.float32)
    a_onnx = pol.act_normalized(z)
    assert a_onnx.shape == (256, 3) and a_onnx.dtype == np.float32 and np.all(np.abs(a_onnx) <= 1.0)
    assert float(np.max(np.abs(model.predict(z, deterministic=True)[0] - a_onnx))) <= PARITY_TOL


@pytest.mark.slow
def test_dry_run_writes_a_complete_esc_checkpoint(ckpt):
    folder, card = ckpt
    assert card == json.loads((folder / "card.json").read_text()) == read_policy_card(folder)
    assert card["env_id"] == "tirenet/ESC-v0" and card["friction_info"] == "oracle" and card["dry_run"]
    assert set(card["files"]) == {"sb3", "onnx", "normalization"}
    for name in card["files"].values():
        assert card["sha256"][name] == sha256_file(folder / name)
    assert card["observation"]["columns"] == list(ESC_FEATURES["esc_ref_v1"])
    assert "t" not in card["observation"]["columns"] and "mu" in card["observation"]["columns"]
    assert card["action"]["shape"] == [3]
    m = card["metrics"]
    assert m["env_steps"] >= 1024 and m["env_steps_per_s"] > 0
    assert m["onnx_max_abs_diff"] <= PARITY_TOL
    assert set(m["heldout_final"]["surfaces"]) == {"dry_asphalt"}
    assert sum(p.stat().st_size for p in folder.iterdir()) < 2 * 1024 * 1024
    with pytest.raises(ValueError, match="stateful"):
        OnnxPolicy(folder).features_of(np.zeros(17, np.float32))


@pytest.mark.slow
def test_esc_onnx_actor_parity(ckpt):
    _parity(ckpt[0])


def test_learned_esc_rebuilds_the_env_features():
    env = ESCEnv(surface="wet_asphalt", amplitude_factor=4.0, friction_info="oracle")
    f_obs = ESCFeatures(env.reference, env.dt_control, env.p_max)
    f_meas = ESCFeatures(env.reference, env.dt_control, env.p_max)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = f_obs(obs)
        b = f_meas(ESCFeatures.observation_of(env._meas))
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-5)
        assert a.shape == (17,) and np.all(np.isfinite(a))
        obs, _, te, tr, _ = env.step(esc_env_action(rng.uniform(-0.3, 0.3, 3)))
        if te or tr:
            break
    with pytest.raises(ValueError, match="shape"):
        f_obs(np.zeros(5))


def test_esc_action_mapping_and_mirror():
    d, p = esc_action(np.array([0.5, 0.25, -1.0]), 0.1, 16e6)
    assert d == pytest.approx(0.05)
    np.testing.assert_allclose(p, [4e6, 0.0, 0.0, 16e6])
    np.testing.assert_allclose(esc_env_action([0.0, 0.0, 0.0]), [0, -1, -1, -1, -1])   # no ESC
    np.testing.assert_allclose(esc_env_action([0.2, -0.5, 0.5]), [0.2, -1, 0, 0, -1])
    with pytest.raises(ValueError, match="3 values"):
        esc_action(np.zeros(5), 0.1, 1.0)
    o = np.arange(17, dtype=np.float32)
    m = _mirror_obs(o)
    np.testing.assert_array_equal(m[[0, 1, 2]], -o[[0, 1, 2]])
    np.testing.assert_array_equal(m[4:12], o[[5, 4, 7, 6, 9, 8, 11, 10]])
    np.testing.assert_array_equal(_mirror_obs(m), o)


def test_esc_config_holds_out_the_fmvss_speed():
    cfg = load_config(CONFIG)
    env = cfg["env"]
    check_env_config(env)
    assert {"dry_asphalt", "wet_asphalt", "packed_snow"} <= set(env["train"]["surfaces"])
    assert 80 not in env["train"]["speed_kmh"] and env["friction_info"] == "oracle"
    assert all(c["speed_kmh"] == 80.0 for c in heldout_conditions(env["heldout"]))
    tenv = ESCTrainEnv(env, 10.0)
    seen = set()
    for s in range(6):
        obs, info = tenv.reset(seed=s)
        seen.add(info["speed_kmh"])
        assert obs.shape == (17,) and 1.0 <= info["amplitude_factor"] <= 6.5
    assert 80.0 not in seen
    with pytest.raises(ValueError, match="speed_kmh"):
        check_env_config({**env, "train": {**env["train"], "speed_kmh": 80}})


@pytest.mark.slow
def test_learned_esc_is_deterministic_and_evaluates(ckpt, tmp_path):
    from tirenet.bench.esc_policy import format_esc_policy, plot_esc_policy, run_esc_policy_eval

    folder = ckpt[0]
    env = ESCEnv(surface="dry_asphalt", amplitude_factor=2.0, friction_info="oracle")
    r1 = run_esc_episode(env, LearnedESC.for_env(folder, env), seed=5)
    r2 = run_esc_episode(env, LearnedESC.for_env(OnnxPolicy(folder), env), seed=5)
    assert r1["trace"] == r2["trace"] and r1["fmvss126"] == r2["fmvss126"]
    ctl = LearnedESC.for_env(folder, env)
    env.reset(seed=0)
    out = [ctl(env._meas, env.dt_control) for _ in range(2)]
    ctl.reset()
    again = ctl(env._meas, env.dt_control)
    assert out[0][0] == again[0] and np.array_equal(out[0][1], again[1])
    # the SB3 model gives the same action on the same features
    model = load_sb3(folder)
    z = normalize(ESCFeatures(env.reference, env.dt_control, env.p_max)(env.reset(seed=0)[0])[None],
                  ctl.policy.stats)
    np.testing.assert_array_equal(model.predict(z, deterministic=True)[0], model.predict(z, deterministic=True)[0])
    res = run_esc_policy_eval([folder], surfaces=("dry_asphalt",), controllers=("aware",),
                              amplitude_factors=(2.0,), seeds=(1000,))
    assert set(res["summary"]["dry_asphalt"]) == {"aware", "learned_aware@tiny_esc"}
    text = format_esc_policy(res)
    assert "learned_aware@tiny_esc" in text and "| dry_asphalt |" in text
    assert all(p.is_file() for p in plot_esc_policy(res, tmp_path))
    with pytest.raises(ValueError, match="at least one"):
        run_esc_policy_eval([])


def test_cli_has_the_learned_esc_flag():
    from tirenet.cli import build_parser

    args = build_parser().parse_args(["eval", "esc", "--learned-aware", "checkpoints/esc_ppo_aware_s0"])
    assert args.learned_aware == ["checkpoints/esc_ppo_aware_s0"] and args.controllers is None


def test_abs_checkpoint_is_rejected_by_learned_esc():
    abs_ck = ROOT / "checkpoints/abs_ppo_aware_s0"
    if not (abs_ck / "card.json").is_file():
        pytest.skip("no ABS checkpoint")
    env = ESCEnv(friction_info="oracle")
    with pytest.raises(Exception, match="not an ESC policy"):
        LearnedESC.for_env(abs_ck, env)


def test_shipped_esc_checkpoint():
    require_train()
    if not (SHIPPED / "card.json").is_file():
        pytest.skip(f"{SHIPPED.name} not trained in this checkout")
    card = read_policy_card(SHIPPED)          # verifies every file's SHA-256
    assert not card["dry_run"] and card["friction_info"] == "oracle"
    assert card["config"] == yaml.safe_load((ROOT / card["config_file"]).read_text())
    m = card["metrics"]
    assert m["onnx_max_abs_diff"] <= PARITY_TOL and m["train_wall_s"] <= 30 * 60
    assert {"dry_asphalt", "packed_snow"} <= set(m["heldout_final"]["surfaces"])
    assert sum(p.stat().st_size for p in SHIPPED.iterdir()) < 2 * 1024 * 1024
    _parity(SHIPPED)
