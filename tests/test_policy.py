"""Learned ABS policies: training entry point (dry run), checkpoint card, ONNX parity, inference, eval."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from _extras import require_train

from envs.abs import ABSEnv, run_episode
from tirenet.control.learned import (ABS_MIN_RANGE, ABS_MU_FULL_RANGE, CheckpointError, LearnedABS,
                                     OnnxPolicy, abs_action_name, abs_env_action, abs_features, load_sb3,
                                     read_policy_card)
from tirenet.errors import InputError
from train.policy import PARITY_TOL, TrainSampler, heldout_conditions, load_config, main

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {"aware": ROOT / "train/configs/abs_ppo_aware.yaml", "unaware": ROOT / "train/configs/abs_ppo_unaware.yaml"}
SHIPPED = [ROOT / "checkpoints/abs_ppo_aware_s0", ROOT / "checkpoints/abs_ppo_unaware_s0"]


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory):
    require_train()
    out = tmp_path_factory.mktemp("policies")
    cards = {}
    for kind, cfg in CONFIGS.items():
        cards[kind] = main(["--env", "tirenet/ABS-v0", "--algo", "ppo", "--config", str(cfg), "--seed", "3",
                            "--dry-run", "--out-dir", str(out), "--name", f"tiny_{kind}"])
    return {kind: out / f"tiny_{kind}" for kind in CONFIGS}, cards


@pytest.mark.slow
def test_dry_run_writes_a_complete_checkpoint(ckpts):
    folders, cards = ckpts
    for kind, folder in folders.items():
        card = read_policy_card(folder)
        assert card == json.loads((folder / "card.json").read_text())
        assert set(card["files"]) == {"sb3", "onnx", "normalization"}
        assert card["seed"] == 3 and card["dry_run"] and card["algo"] == "ppo"
        assert card["friction_info"] == ("oracle" if kind == "aware" else "none")
        assert "--dry-run" in card["command"] and card["config"]["env"]["friction_info"] == card["friction_info"]
        m = card["metrics"]
        assert m["env_steps"] >= 4096 and m["env_steps_per_s"] > 0
        assert m["heldout_final"]["stopped_fraction"] == 1.0
        assert m["onnx_max_abs_diff"] <= PARITY_TOL
        assert sum(p.stat().st_size for p in folder.iterdir()) < 2 * 1024 * 1024
    # the unaware policy has no friction input
    assert "mu" not in cards["unaware"]["observation"]["columns"]
    assert "mu" in cards["aware"]["observation"]["columns"]


@pytest.mark.slow
def test_card_detects_changed_files(ckpts, tmp_path):
    folder = ckpts[0]["aware"]
    bad = tmp_path / "bad"
    shutil.copytree(folder, bad)
    with open(bad / "actor.onnx", "ab") as f:
        f.write(b"\0")
    with pytest.raises(CheckpointError, match="SHA-256"):
        OnnxPolicy(bad)
    with pytest.raises(CheckpointError, match="SHA-256"):
        load_sb3(bad)
    (bad / "actor.onnx").unlink()
    with pytest.raises(CheckpointError, match="missing"):
        read_policy_card(bad)
    with pytest.raises(CheckpointError, match="no card.json"):
        read_policy_card(tmp_path)


def _parity(folder):
    require_train()
    pol = OnnxPolicy(folder)
    model = load_sb3(folder)
    rng = np.random.default_rng(0)
    obs = np.concatenate([rng.uniform(ABSEnv().observation_space.low, ABSEnv().observation_space.high, (256, 10)),
                          np.tile([1.0, 1.0, 1.0, 0, 0, 0, 0.8, 1, 0, 0], (1, 1))]).astype(np.float32)
    z = pol.features_of(obs)
    a_sb3 = model.predict(z, deterministic=True)[0]
    assert float(np.max(np.abs(a_sb3 - pol.act_normalized(z)))) <= PARITY_TOL
    a_onnx = pol.act(obs)       # through the card's action map
    assert a_onnx.shape == (obs.shape[0], 2) and a_onnx.dtype == np.float32
    assert np.all(np.abs(a_onnx) <= 1.0)
    a_env = abs_env_action(a_sb3, obs[:, 6], abs_action_name(pol.card))
    assert float(np.max(np.abs(a_env - a_onnx))) <= PARITY_TOL


def test_abs_action_maps():
    a = np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.5], [3.0, -7.0]], np.float32)
    mu = np.array([0.1, 0.1, 2.0, 0.4], np.float32)
    np.testing.assert_array_equal(abs_env_action(a, mu), np.clip(a, -1, 1))
    env = abs_env_action(a, mu, "abs_pressure_mu_v1")
    p = (env + 1.0) / 2.0                               # fraction of p_max the env applies
    s = np.clip(mu / ABS_MU_FULL_RANGE, ABS_MIN_RANGE, 1.0)
    np.testing.assert_allclose(p, (np.clip(a, -1, 1) + 1.0) / 2.0 * s[:, None], atol=1e-6)
    assert p[0].tolist() == [0.0, 0.0] and np.allclose(p[1], 0.125) and np.allclose(p[2], [0.5, 0.75])
    assert np.allclose(abs_env_action(np.ones(2), 0.0, "abs_pressure_mu_v1"), 2 * ABS_MIN_RANGE - 1)
    with pytest.raises(ValueError, match="unknown ABS action map"):
        abs_env_action(a, mu, "pressure_rate")


def test_mu_scaled_action_needs_a_friction_input(tmp_path):
    cfg = load_config(CONFIGS["unaware"])
    cfg["env"]["action"] = "abs_pressure_mu_v1"
    path = tmp_path / "bad.yaml"
    path.write_text(json.dumps(cfg))          # JSON is YAML
    with pytest.raises(InputError, match="needs friction_info"):
        main(["--env", "tirenet/ABS-v0", "--config", str(path), "--dry-run", "--out-dir", str(tmp_path)])


@pytest.mark.slow
def test_card_with_an_unknown_action_map_is_refused(ckpts, tmp_path):
    from tirenet.checkpoint import sha256_file

    bad = tmp_path / "bad"
    shutil.copytree(ckpts[0]["aware"], bad)
    card = json.loads((bad / "card.json").read_text())
    assert card["action"]["name"] == load_config(CONFIGS["aware"])["env"]["action"]
    card["action"]["name"] = "pressure_rate"
    card["sha256"] = {n: sha256_file(bad / n) for n in card["files"].values()}
    (bad / "card.json").write_text(json.dumps(card))
    with pytest.raises(CheckpointError, match="unknown ABS action map"):
        OnnxPolicy(bad)


@pytest.mark.slow
def test_onnx_actor_parity(ckpts):
    for folder in ckpts[0].values():
        _parity(folder)


@pytest.mark.parametrize("mode", ["none", "oracle"])
def test_learned_abs_rebuilds_the_env_observation(mode):
    env = ABSEnv(surface="dry_asphalt", surface_after="ice", jump_at_m=10.0, friction_info=mode, v0_kmh=80.0)

    class Zero:
        def act(self, obs):
            return np.zeros(2, np.float32)

    learned = LearnedABS(Zero(), env)
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(2)
    for _ in range(300):
        np.testing.assert_allclose(learned.observation(env.measurements()), obs, rtol=0, atol=2e-7)
        obs, _, te, tr, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        if te or tr:
            break


@pytest.mark.slow
def test_policies_act_deterministically(ckpts):
    folder = ckpts[0]["aware"]
    pol = OnnxPolicy(folder)
    env = ABSEnv(surface="wet_asphalt", friction_info="oracle", v0_kmh=60.0)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(pol.act(obs), pol.act(obs.copy()))
    assert pol.act(obs).shape == (2,)
    r1 = run_episode(env, LearnedABS(pol, env), seed=4)
    r2 = run_episode(env, LearnedABS(folder, env), seed=4)
    assert r1["stopping_distance_m"] == r2["stopping_distance_m"] and r1["stopped"]
    model = load_sb3(folder)
    z = pol.features_of(obs)
    np.testing.assert_array_equal(model.predict(z, deterministic=True)[0], model.predict(z, deterministic=True)[0])


@pytest.mark.slow
def test_policy_eval_table(ckpts, tmp_path):
    from tirenet.bench.policy_eval import format_policy_eval, plot_policy_eval, run_policy_eval

    folders = ckpts[0]
    res = run_policy_eval(aware=[folders["aware"]], unaware=[folders["unaware"]], seeds=(0,),
                          surfaces=("dry_asphalt",), jumps=(("dry_asphalt", "packed_snow"),))
    s = res["summary"]
    assert set(s) == {"dry_asphalt @100", "dry_asphalt->packed_snow @100"}
    assert set(s["dry_asphalt @100"]) == {"bosch", "friction_aware/oracle", "learned_unaware", "learned_aware"}
    assert s["dry_asphalt @100"]["learned_aware"]["n"] == 1
    assert "shorter_than_bosch" in res["targets"]["cases"]["dry_asphalt->packed_snow @100"]
    text = format_policy_eval(res)
    assert "learned_aware (n=1)" in text and "All met" in text
    paths = plot_policy_eval(res, tmp_path)
    assert all(p.is_file() for p in paths)
    with pytest.raises(ValueError, match="given as"):
        run_policy_eval(aware=[folders["unaware"]], surfaces=("dry_asphalt",), jumps=())
    # the env options reach the learned rows too (speed observer, accelerometer offset)
    obs = run_policy_eval(aware=[folders["aware"]], seeds=(0,), surfaces=("dry_asphalt",), jumps=(),
                          env_options={"speed_signal": "observer", "accel_bias_mps2": 0.1})
    assert obs["summary"]["dry_asphalt @100"]["learned_aware"]["stopped"] == 1.0
    assert (obs["summary"]["dry_asphalt @100"]["bosch"]["ratio_mean"]
            != s["dry_asphalt @100"]["bosch"]["ratio_mean"])          # another speed signal: another stop


def test_configs_are_plain_yaml_and_hold_out_the_benchmark_conditions():
    for cfg_path in CONFIGS.values():
        cfg = load_config(cfg_path)
        sampler = TrainSampler(cfg["env"]["train"])
        rng = np.random.default_rng(0)
        draws = [sampler(rng, 0) for _ in range(3000)]
        v0 = np.array([d["v0_kmh"] for d in draws])
        mass = np.array([d["mass_kg"] for d in draws])
        jumps = np.array([d["jump_at_m"] for d in draws if d["surface_after"] is not None])
        assert not np.any((v0 > 90) & (v0 < 110)) and not np.any((mass > 1450) & (mass < 1550))
        assert not np.any((jumps > 12) & (jumps < 18)) and 0.25 < len(jumps) / len(draws) < 0.45
        held = heldout_conditions(cfg["env"]["heldout"])
        assert any(c["v0_kmh"] == 100.0 and c["mass_kg"] == 1500.0 for c in held)


@pytest.mark.parametrize("folder", SHIPPED, ids=lambda p: p.name)
def test_shipped_policy_checkpoints(folder):
    if not (folder / "card.json").is_file():
        pytest.skip(f"{folder.name} not trained in this checkout")
    card = read_policy_card(folder)
    assert not card["dry_run"] and card["metrics"]["onnx_max_abs_diff"] <= PARITY_TOL
    assert sum(p.stat().st_size for p in folder.iterdir()) < 2 * 1024 * 1024
    _parity(folder)
    feats = abs_features(np.zeros((3, 10), np.float32), card["observation"]["features"])
    assert feats.shape == (3, len(card["observation"]["columns"]))


@pytest.mark.slow
def test_sac_dry_run_trains_exports_and_acts(tmp_path):
    require_train()
    card = main(["--env", "tirenet/ABS-v0", "--algo", "sac", "--config", str(CONFIGS["aware"]), "--seed", "1",
                 "--dry-run", "--out-dir", str(tmp_path), "--name", "tiny_sac"])
    folder = tmp_path / "tiny_sac"
    assert card["algo"] == "sac" and read_policy_card(folder)["algo"] == "sac"
    assert card["metrics"]["onnx_max_abs_diff"] <= PARITY_TOL
    assert type(load_sb3(folder)).__name__ == "SAC"
    _parity(folder)
    env = ABSEnv(surface="gravel", friction_info="oracle", v0_kmh=50.0)
    r = run_episode(env, LearnedABS(folder, env), seed=0)
    assert r["stopped"] or r["truncated"]
