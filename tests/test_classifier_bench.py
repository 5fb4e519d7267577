"""Classifier bench helpers: training ranges on the card and held-out sets, dangerous confusions, noise augmentation."""

import json

import pytest
from _extras import require_train

from tirenet.bench.classifier import HELD_OUT_SETS, is_held_out, training_ranges
from tirenet.classify.dataset import DatasetSpec
from tirenet.errors import InputError


@pytest.mark.slow
def test_simulated_ranges_reach_the_spec_and_the_card(tmp_path):
    require_train()
    from train.classifier import cli

    cli(["--simulate", "--dry-run", "--name", "tire2", "--out-dir", str(tmp_path), "--seed", "2",
         "--classes", "wet_asphalt", "gravel", "--speed-kmh", "40", "100", "--fz-n", "4000", "7000",
         "--pressure-bar", "1.8", "2.9", "--tire", "255/55R19"])
    card = json.loads((tmp_path / "tire2" / "card.json").read_text())
    spec = card["data"]["spec"]
    assert spec["speed_kmh"] == [40.0, 100.0] and spec["fz_n"] == [4000.0, 7000.0]
    assert spec["pressure_bar"] == [1.8, 2.9] and spec["tire"] == "255/55R19"
    rng = card["data"]["ranges"]  # measured on the training revolutions, inside the spec
    assert 40.0 <= rng["speed_kmh"][0] < rng["speed_kmh"][1] <= 100.0
    assert 4000.0 <= rng["fz_n"][0] < rng["fz_n"][1] <= 7000.0
    assert 1.8 <= rng["pressure_bar"][0] < rng["pressure_bar"][1] <= 2.9
    assert rng["tires"] == ["255/55R19"]
    assert training_ranges(card) == rng
    # trained on the second tire's own set: that set is no longer held out, the others are
    # (another tire, or speeds outside)
    held = {n: is_held_out(kw, rng) for n, kw in HELD_OUT_SETS.items() if n != "train-like"}
    assert held == {"held-out speed+load": True, "held-out low speed": True, "second tire": False}


def test_default_training_ranges_hold_out_every_bench_set():
    spec = DatasetSpec()
    card = {"data": {"spec": {"speed_kmh": spec.speed_kmh, "fz_n": spec.fz_n,
                              "pressure_bar": spec.pressure_bar, "tire": spec.tire}}}
    rng = training_ranges(card)  # an older card: the ranges come from its spec
    assert rng["tires"] == ["205/55R16"]
    for name, kw in HELD_OUT_SETS.items():
        assert is_held_out(kw, rng) is (name != "train-like"), name


def test_wide_training_ranges_are_not_held_out_and_unknown_ranges_say_so():
    wide = {"speed_kmh": [20.0, 130.0], "fz_n": [3000.0, 6500.0], "pressure_bar": [1.8, 2.9],
            "tires": ["205/55R16"]}
    assert not is_held_out(HELD_OUT_SETS["held-out low speed"], wide)
    assert not is_held_out(HELD_OUT_SETS["held-out speed+load"], wide)
    assert is_held_out(HELD_OUT_SETS["second tire"], wide)  # another tire is always held out
    assert training_ranges({"data": {"path": "rig.h5"}}) is None
    assert is_held_out(HELD_OUT_SETS["second tire"], None) is None


@pytest.mark.parametrize("bad", [dict(speed_kmh=(40.0, 20.0)), dict(fz_n=(0.0, 5000.0)),
                                 dict(pressure_bar=(2.0, float("nan")))])
def test_dataset_spec_rejects_bad_ranges(bad):
    with pytest.raises(ValueError, match="range"):
        DatasetSpec(**bad)


def test_add_sensor_noise_adds_white_noise_of_the_stated_density():
    import numpy as np

    from tirenet.classify.dataset import add_sensor_noise
    from tirenet.constants import G_UNIT_MPS2
    from tirenet.sensing.rigdata import RigMeta, RigRun

    fs, n = 20000.0, 200_000
    meta = RigMeta(surface="gravel", speed_mps=20.0, fz_n=4000.0, pressure_pa=2.3e5)
    zero = np.zeros(n, dtype=np.float32)
    runs = [RigRun("a", zero, zero, fs, meta), RigRun("b", zero, zero, fs, meta)]
    out = add_sensor_noise(runs, [10.0, 0.0], np.random.default_rng(0), suffix="+n")
    rms = 10e-3 * G_UNIT_MPS2 * np.sqrt(fs / 2)  # white to Nyquist
    assert np.std(out[0].circumferential) == pytest.approx(rms, rel=0.01)
    assert np.std(out[0].radial) == pytest.approx(rms, rel=0.01)
    assert not np.any(out[1].radial) and [r.run_id for r in out] == ["a+n", "b+n"]
    assert not np.any(runs[0].radial)  # the inputs are left alone
    for bad in (float("nan"), -1.0):
        with pytest.raises(ValueError, match="finite and >= 0"):
            add_sensor_noise(runs, bad, np.random.default_rng(0))


@pytest.mark.slow
def test_dry_run_with_noise_augmentation_counts_the_augmented_revolutions(tmp_path, capsys):
    require_train()
    from train.classifier import cli

    card = cli(["--simulate", "--dry-run", "--name", "aug", "--out-dir", str(tmp_path), "--seed", "4",
                "--classes", "wet_asphalt", "gravel", "--augment-noise", "15"])
    m = card["metrics"]
    assert 0 < m["augmented_revolutions"] <= m["train_revolutions"]  # one copy per training run
    assert "--augment-noise 15" in card["command"]
    # a negative noise density is refused while the options are parsed (one line, exit 2)
    with pytest.raises(SystemExit) as exc:
        cli(["--simulate", "--dry-run", "--name", "bad", "--out-dir", str(tmp_path), "--augment-noise", "-1"])
    assert exc.value.code == 2
    assert "--augment-noise" in capsys.readouterr().err


def test_mu_overestimate_counts_only_confusions_towards_more_grip():
    import numpy as np

    from tirenet.bench.classifier import mu_overestimate_rate

    classes = ["packed_snow", "smooth_asphalt", "gravel", "wet_asphalt"]  # mu 0.3, 0.9, 0.55, 0.7
    m = np.zeros((4, 4), dtype=int)
    m[0, 0], m[0, 1] = 6, 2   # snow taken for smooth asphalt: +0.6, dangerous
    m[1, 0] = 5               # smooth asphalt taken for snow: conservative
    m[2, 3] = 3               # gravel for wet asphalt: +0.15, inside the margin
    m[3, 1] = 4               # wet asphalt for smooth: +0.2, not more than the margin
    assert mu_overestimate_rate(m, classes) == pytest.approx(2 / 20)
    assert mu_overestimate_rate(m, classes, margin=0.1) == pytest.approx((2 + 3 + 4) / 20)


def test_a_zero_width_training_range_overlaps_the_sets_it_lies_in():
    """Rig data at one fixed load (lo == hi) still marks the sets it was trained on."""
    fixed = {"speed_kmh": [20.0, 130.0], "fz_n": [5500.0, 5500.0], "pressure_bar": [2.3, 2.3],
             "tires": ["205/55R16"]}
    assert not is_held_out(HELD_OUT_SETS["held-out low speed"], fixed)      # 5-6.5 kN holds 5.5
    assert is_held_out({}, fixed)                                           # 3-5 kN does not
    one_speed = {**fixed, "speed_kmh": [30.0, 30.0], "fz_n": [3000.0, 6500.0]}
    assert not is_held_out(HELD_OUT_SETS["held-out low speed"], one_speed)
    assert is_held_out(HELD_OUT_SETS["held-out speed+load"], one_speed)


def _fake_bench_result(held_out: bool | None) -> dict:
    classes = ["wet_asphalt", "gravel"]
    acc = {"train-like/low": {"cnn": 0.9, "fuzzy": 0.8, "cnn_3rev": 0.95, "revolutions": 10}}
    acc["second tire/low"] = {**acc["train-like/low"], "held_out": held_out}
    conf = {} if held_out is False else {k: [[5, 1], [0, 4]] for k in
                                         ("cnn/low", "cnn/high", "fuzzy/low", "fuzzy/high")}
    worst = None if held_out is False else 0.9
    return {"classes": classes, "accuracy": acc, "targets": {"cnn_low": 0.97, "cnn_high": 0.9,
            "fuzzy_low": 0.85, "dsp_cnn_ms": 2.0, "fuzzy_ms": 0.1, "sim_x_realtime": 50.0},
            "summary": {"cnn_low_min": worst, "cnn_high_min": worst, "fuzzy_low_min": worst,
                        "fuzzy_high_min": worst, "training_ranges": {"speed_kmh": [40, 100]},
                        "sets_not_held_out": ["second tire"] if held_out is False else []},
            "confusion": conf, "per_class": {}, "mu_overestimate": {},
            "costs": {"dsp_cnn_ms_per_rev": 1.0, "fuzzy_ms_per_rev": 0.05, "sim_x_realtime": 70.0},
            "by_speed": [], "by_noise": []}


def test_format_and_plots_say_when_no_set_is_held_out(tmp_path):
    from tirenet.bench.classifier import format_classifier, plot_confusions

    text = format_classifier(_fake_bench_result(False))
    assert "second tire (inside the training ranges: not held out)" in text
    assert "| CNN, low slip (worst set) | no held-out set | - | - |" in text
    assert "left out of the targets" in text
    assert plot_confusions(_fake_bench_result(False), tmp_path)[0].is_file()   # empty panels, no KeyError
    held = format_classifier(_fake_bench_result(True))
    assert "not held out" not in held and "| CNN, low slip (worst set) | 90.0 % | >= 97 % | NO |" in held


def test_bad_training_ranges_stop_with_a_message(tmp_path):
    require_train()
    from train.classifier import cli

    with pytest.raises(InputError, match="speed_kmh must be a range"):
        cli(["--simulate", "--dry-run", "--out-dir", str(tmp_path), "--speed-kmh", "100", "40"])


@pytest.mark.slow
def test_the_card_command_states_the_level_floor_either_way(tmp_path):
    require_train()
    from train.classifier import cli

    card = cli(["--simulate", "--dry-run", "--name", "c", "--out-dir", str(tmp_path),
                "--classes", "wet_asphalt", "gravel"])
    assert card["command"].endswith("--level-noise-floor")   # the default, written out
