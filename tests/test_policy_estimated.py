"""Learned ABS on the estimated friction: features with the estimate's flags,
training over the plant population (tuning seeds only), the card's plant distribution."""

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from _extras import require_train

from envs.abs import ABSEnv
from tirenet.control.learned import (ABS_FEATURES, LearnedABS, abs_estimate_columns, abs_features,
                                     read_policy_card)
from tirenet.errors import InputError
from tirenet.seeds import REPORT_SEEDS, TUNING_SEEDS
from tirenet.vehicle.plants import HELD_OUT_TIRES
from train.policy import PlantSpec, load_config, main

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "train/configs/abs_ppo_estimated.yaml"


def test_estimate_columns_cap_sigma_and_read_validity():
    cols = abs_estimate_columns(np.array([True, False, True]), np.array([0.02, math.inf, np.nan]))
    np.testing.assert_array_equal(cols, np.array([[1, 0.02], [0, 2.5], [1, 2.5]], np.float32))
    np.testing.assert_array_equal(abs_estimate_columns(None, None), [[0.0, 2.5]])
    obs = np.arange(12, dtype=np.float32)[None] / 10
    f = abs_features(obs, "abs_slip_est_v1")
    assert f.shape == (1, len(ABS_FEATURES["abs_slip_est_v1"])) == (1, 11)
    np.testing.assert_array_equal(f[0, -2:], obs[0, 10:])
    np.testing.assert_array_equal(f[0, :9], abs_features(obs[:, :10], "abs_slip_v1")[0])
    with pytest.raises(InputError, match="shape"):
        abs_features(obs[:, :10], "abs_slip_est_v1")     # the flags are required


def test_learned_abs_rebuilds_the_estimated_observation():
    env = ABSEnv(surface="wet_asphalt", friction_info="estimated", v0_kmh=80.0, sensors="car",
                 speed_signal="observer", estimator_change_points=20)

    class Zero:
        features = "abs_slip_est_v1"

        def act(self, obs):
            return np.zeros(2, np.float32)

    learned = LearnedABS(Zero(), env)
    obs, info = env.reset(seed=1)
    rng = np.random.default_rng(2)
    valid_seen = False
    for _ in range(200):
        want = np.concatenate([obs, abs_estimate_columns(info["mu_valid"], info["mu_std"])[0]])
        np.testing.assert_allclose(learned.observation(env.measurements()), want, rtol=0, atol=2e-7)
        valid_seen |= bool(info["mu_valid"])
        obs, _, te, tr, info = env.step(rng.uniform(-1, 0.2, 2).astype(np.float32))
        if te or tr:
            break
    assert valid_seen        # the flags changed during the stop (not a constant column)


def test_plant_spec_uses_tuning_seeds_and_training_tires_only():
    spec = PlantSpec({"seeds": "tuning", "tires": "train", "sub_batches": 4, "redraw_every_steps": 10})
    assert spec.seeds == tuple(TUNING_SEEDS)
    card = spec.card([3, 7])
    assert card["seeds"] == list(TUNING_SEEDS) and card["drawn_seeds"] == [3, 7]
    assert not set(card["tires"]) & set(HELD_OUT_TIRES) and len(card["tires"]) >= 2
    assert "plant_for_seed" in card["distribution"] and card["ranges"]["mass"] == [0.8, 1.2]
    for bad in ({"seeds": [REPORT_SEEDS[0]]}, {"seeds": []}, {"tires": "held_out"}, {"sub_batches": 0}):
        with pytest.raises(InputError):
            PlantSpec(bad)


def test_config_trains_on_what_the_car_has(tmp_path):
    cfg = load_config(CONFIG)
    env = cfg["env"]
    assert (env["friction_info"], env["speed_signal"], env["sensors"]) == ("estimated", "observer", "car")
    assert env["action"] == "abs_pressure_mu_v1" and env["plants"]["seeds"] == "tuning"
    assert env["train"]["v0_kmh"] == [40, 140]
    bad = tmp_path / "bad.yaml"
    bad.write_text(CONFIG.read_text().replace("friction_info: estimated", "friction_info: oracle"))
    with pytest.raises(InputError, match="plants"):
        load_config(bad)


def test_plant_mix_redraws_a_sub_batch_as_truncation():
    require_train()
    from train.policy import _ABSTask

    cfg = load_config(CONFIG)
    cfg["env"]["plants"] = {"seeds": [5, 6, 7], "sub_batches": 2, "redraw_every_steps": 3}
    task = _ABSTask(cfg, dry_run=True)
    venv = task.build(4, seed=0)
    obs = venv.reset()
    assert obs.shape == (4, 11)
    mix = task.mix
    assert len(mix.subs) == 2 and mix.drawn[:2] and set(mix.drawn) <= {5, 6, 7}
    for t in range(1, 7):
        obs, rew, dones, infos = venv.step(np.zeros((4, 2), np.float32))
        cut = t % 3 == 0
        sub = slice(0, 2) if t == 3 else slice(2, 4)
        if cut:
            assert dones[sub].all() and all(i["TimeLimit.truncated"] for i in infos[sub])
            assert all(i["terminal_observation"].shape == (11,) for i in infos[sub])
        else:
            assert not dones.any()
    assert len(mix.drawn) == 4 and task.card_extra()["plants"]["n_drawn"] == 4


@pytest.mark.slow
def test_dry_run_of_the_estimated_config_records_the_plants(tmp_path):
    """The CI smoke training of the new config (well under a minute on an idle core)."""
    require_train()
    t0 = time.perf_counter()
    card = main(["--config", str(CONFIG), "--seed", "1", "--dry-run", "--out-dir", str(tmp_path), "--name", "est"])
    assert time.perf_counter() - t0 < 60.0
    on_disk = read_policy_card(tmp_path / "est")
    assert on_disk == json.loads((tmp_path / "est/card.json").read_text()) and on_disk["plants"] == card["plants"]
    p = card["plants"]
    assert p["n_drawn"] >= 8 and set(p["drawn_seeds"]) <= set(TUNING_SEEDS)
    assert card["friction_info"] == "estimated" and card["observation"]["features"] == "abs_slip_est_v1"
    assert card["observation"]["columns"][-2:] == ["mu_valid", "mu_std"]
    assert card["metrics"]["onnx_max_abs_diff"] <= 1e-5


SHIPPED = [ROOT / f"checkpoints/abs_ppo_estimated_s{s}" for s in range(3)]


@pytest.mark.parametrize("folder", SHIPPED, ids=lambda p: p.name)
def test_shipped_cards_record_the_plant_distribution(folder):
    card = read_policy_card(folder)
    assert card["friction_info"] == "estimated" and card["observation"]["features"] == "abs_slip_est_v1"
    assert card["config"]["env"]["speed_signal"] == "observer" and card["config"]["env"]["sensors"] == "car"
    assert "--time-limit-min 30" in card["command"] and not card["dry_run"]
    p = card["plants"]
    assert p["distribution"] == "tirenet.vehicle.plants.plant_for_seed(seed, tires='train')"
    assert set(p["seeds"]) == set(TUNING_SEEDS) and set(p["drawn_seeds"]) <= set(TUNING_SEEDS)
    assert p["n_drawn"] == len(p["drawn_seeds"]) > 50           # many plants over a training run
    assert not {t.removeprefix("shared:") for t in p["tires"]} & {t.removeprefix("shared:") for t in HELD_OUT_TIRES}
    assert sum(f.stat().st_size for f in folder.iterdir()) < 2 * 1024 * 1024


def test_jump_target_counts_every_checkpoint_and_plant():
    """The learned-vs-Bosch jump target is per run (checkpoint x seed), not a pooled mean: one
    checkpoint longer than Bosch on one seed fails it even when the mean is shorter."""
    from tirenet.bench.policy_eval import _shorter_runs

    def row(ctrl, seed, d):
        return {"case": "a->b", "controller": ctrl, "friction_info": None, "seed": seed,
                "stopping_distance_m": d}
    rows = [row("bosch", 0, 50.0), row("bosch", 1, 50.0),
            row("learned_aware_estimated@s0", 0, 30.0), row("learned_aware_estimated@s0", 1, 30.0),
            row("learned_aware_estimated@s1", 0, 55.0), row("learned_aware_estimated@s1", 1, 30.0),
            row("bosch", 0, 1.0) | {"case": "other"}]
    assert _shorter_runs(rows, "a->b", "learned_aware_estimated") == (3, 4)   # mean 36 < 50
    assert _shorter_runs(rows, "a->b", "learned_aware") == (0, 0)
