"""CNN classifier: training entry point (dry run), checkpoint card, ONNX parity, runtime without torch."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _extras import require_train

from tirenet.classify.onnx_cnn import CheckpointError, OnnxSurfaceClassifier, read_card


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> Path:
    require_train()
    from train.classifier import cli

    out = tmp_path_factory.mktemp("ckpt")
    cli(["--simulate", "--dry-run", "--name", "tiny", "--out-dir", str(out), "--seed", "3"])
    return out / "tiny"


@pytest.mark.slow
def test_dry_run_writes_a_complete_checkpoint(ckpt):
    card = read_card(ckpt)
    assert set(card["files"].values()) == {"model.safetensors", "model.onnx", "fuzzy.json"}
    assert card["command"].startswith("python -m train.classifier ")
    assert card["seed"] == 3 and len(card["data"]["sha256"]) == 64
    assert card["metrics"]["onnx_max_abs_diff"] <= 1e-5
    assert card["model"]["parameters"] < 20000  # a small model
    from tirenet.classify.dataset import DEFAULT_CLASSES, FeatureSettings

    assert card["classes"] == list(DEFAULT_CLASSES)  # the paper's five + packed snow and ice
    feats = FeatureSettings.from_dict(card["features"]["settings"])
    # the trainer's defaults: the dataclass's (what old cards mean) with the levels'
    # noise floor taken out
    assert feats == FeatureSettings(level_noise_floor=True) and feats.spectrogram_domain == "distance"
    assert card["features"]["conditions"] == list(feats.side_names)


@pytest.mark.slow
def test_onnx_runtime_classifier_gives_probabilities(ckpt):
    clf = OnnxSurfaceClassifier(ckpt)
    rng = np.random.default_rng(0)
    spec = rng.normal(4.0, 1.5, (7, 32, 16)).astype(np.float32)
    n_cond = len(clf.card["features"]["conditions"])
    cond = np.tile(np.array([0.01, 0.5] + [-1.0] * (n_cond - 2), np.float32), (7, 1))
    p = clf.predict_proba({"spectrogram": spec, "conditions": cond})
    assert p.shape == (7, len(clf.classes))
    assert np.allclose(p.sum(axis=1), 1.0, atol=1e-5) and np.all(p >= 0)
    assert set(clf.predict({"spectrogram": spec, "conditions": cond})) <= set(clf.classes)
    with pytest.raises(ValueError, match="expected spectrogram"):
        clf.predict_proba({"spectrogram": spec[:, :16], "conditions": cond})
    with pytest.raises(ValueError, match="finite"):
        bad = spec.copy()
        bad[0, 0, 0] = np.nan
        clf.predict_proba({"spectrogram": bad, "conditions": cond})


@pytest.mark.slow
def test_export_reproduces_parity(ckpt, tmp_path):
    from train.export import get_args_parser, main

    diff = main(get_args_parser().parse_args(["--checkpoint", str(ckpt), "--out", str(tmp_path / "m.onnx"),
                                               "--n-check", "64"]))
    assert diff <= 1e-5


@pytest.mark.slow
def test_runtime_does_not_need_torch(ckpt):
    """The vehicle side: import and run the classifier with torch made unimportable."""
    code = (
        "import sys, importlib.abc\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name == 'torch' or name.startswith('torch.'):\n"
        "            raise ImportError('torch is blocked in this test')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import numpy as np\n"
        "from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier\n"
        f"clf = OnnxSurfaceClassifier({str(ckpt)!r})\n"
        "n_cond = len(clf.card['features']['conditions'])\n"
        "p = clf.predict_proba({'spectrogram': np.zeros((2, 32, 16), np.float32) + 4,"
        " 'conditions': np.ones((2, n_cond), np.float32)})\n"
        "assert p.shape == (2, len(clf.classes))\n"
        "assert 'torch' not in sys.modules\n"
        "print('ok')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "ok" in r.stdout


def _copy(ckpt, tmp_path):
    dst = tmp_path / "c"
    shutil.copytree(ckpt, dst)
    return dst


@pytest.mark.slow
def test_tampered_file_is_rejected(ckpt, tmp_path):
    dst = _copy(ckpt, tmp_path)
    with open(dst / "model.onnx", "ab") as f:
        f.write(b"\0")
    with pytest.raises(CheckpointError, match="SHA-256"):
        OnnxSurfaceClassifier(dst)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda c: c.pop("classes"), "missing key"),
        (lambda c: c.__setitem__("classes", ["dry_asphalt", "lava"]), "not in the surface catalogue"),
        (lambda c: c.__setitem__("format", "pickle"), "format"),
        (lambda c: c.__setitem__("kind", "policy"), "kind"),
    ],
)
@pytest.mark.slow
def test_bad_cards_are_rejected(ckpt, tmp_path, edit, match):
    dst = _copy(ckpt, tmp_path)
    card = json.loads((dst / "card.json").read_text())
    edit(card)
    (dst / "card.json").write_text(json.dumps(card))
    with pytest.raises(CheckpointError, match=match):
        read_card(dst)


def test_missing_folder_and_bad_json(tmp_path):
    with pytest.raises(CheckpointError, match="no card.json"):
        read_card(tmp_path)
    (tmp_path / "card.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        read_card(tmp_path)


@pytest.mark.slow
def test_inputs_follow_the_card_feature_settings(ckpt):
    """Inputs made from a raw run with the card's settings work; other settings are refused."""
    from tirenet.classify.dataset import FeatureSettings, revolutions_from_runs
    from tirenet.sensing.rig import RunConditions, simulate_run

    clf = OnnxSurfaceClassifier(ckpt)
    run, _ = simulate_run(RunConditions("packed_snow", 50 / 3.6), np.random.default_rng(5), n_rev=5)
    inputs, res = clf.inputs_from_run(run.radial, run.circumferential, run.fs_hz,
                                      speed_mps=run.meta.speed_mps)
    assert inputs["spectrogram"].shape == (res.n_accepted, 32, 16)
    p = clf.predict_proba(inputs)
    assert p.shape == (res.n_accepted, len(clf.classes))
    ds = revolutions_from_runs([run], clf.classes, features=clf.features)
    assert np.allclose(clf.predict_proba(ds), p, atol=1e-6)
    other = FeatureSettings(spectrogram_domain="time")
    with pytest.raises(ValueError, match="trained on features"):
        clf.predict_proba(revolutions_from_runs([run], clf.classes, features=other))
    with pytest.raises(ValueError, match="trained on features"):
        clf.predict_proba({**inputs, "settings": other})


@pytest.mark.slow
def test_legacy_and_bad_feature_settings(ckpt, tmp_path):
    from tirenet.classify.dataset import LEGACY_FEATURES, SIDE_NAMES
    from tirenet.classify.onnx_cnn import card_features

    dst = _copy(ckpt, tmp_path)
    card = json.loads((dst / "card.json").read_text())
    legacy = {**card, "features": {k: v for k, v in card["features"].items() if k != "settings"}}
    legacy["features"]["conditions"] = list(SIDE_NAMES)
    assert card_features(legacy) == LEGACY_FEATURES  # an old card reads as time-domain
    assert LEGACY_FEATURES.side_names == SIDE_NAMES
    for feats, match in (({**card["features"], "settings": {"spectrogram_domain": "order"}}, "settings"),
                         ({**card["features"], "settings": {"bins": 3}}, "unknown feature settings"),
                         ({**card["features"], "conditions": list(SIDE_NAMES)}, "do not match")):
        (dst / "card.json").write_text(json.dumps({**card, "features": feats}))
        with pytest.raises(CheckpointError, match=match):
            read_card(dst)


@pytest.mark.slow
def test_dry_run_with_the_noise_floor_records_it_and_the_runtime_applies_it(tmp_path):
    """``--noise-floor``: the card's settings say so, the ONNX classifier builds its inputs
    from a raw run with the compensation (its spectrogram differs from one made without
    it), and inputs made without it are refused."""
    require_train()
    from tirenet.classify.dataset import FeatureSettings
    from tirenet.sensing.rig import RunConditions, simulate_run
    from train.classifier import cli

    cli(["--simulate", "--dry-run", "--name", "nf", "--out-dir", str(tmp_path), "--seed", "1",
         "--noise-floor"])
    clf = OnnxSurfaceClassifier(tmp_path / "nf")
    assert clf.features == FeatureSettings(spec_noise_floor=True, level_noise_floor=True)
    run, _ = simulate_run(RunConditions("regular_asphalt", 25 / 3.6), np.random.default_rng(2), n_rev=6)
    inputs, res = clf.inputs_from_run(run.radial, run.circumferential, run.fs_hz,
                                      speed_mps=run.meta.speed_mps)
    assert res.n_accepted >= 3
    p = clf.predict_proba(inputs)
    assert p.shape == (res.n_accepted, len(clf.classes))
    from tirenet.sensing.dsp import process_run
    plain = process_run(run.radial, run.circumferential, run.fs_hz, speed_mps=run.meta.speed_mps,
                        **FeatureSettings().process_kwargs())
    assert plain.n_accepted == res.n_accepted
    assert not np.allclose(plain.spectrogram, res.spectrogram)
    with pytest.raises(ValueError, match="trained on features"):
        clf.predict_proba({**inputs, "settings": FeatureSettings()})
    with pytest.raises(ValueError, match="raw"):
        FeatureSettings(spec_noise_floor=True, spectrogram_source="residual")


@pytest.mark.slow
def test_dry_run_without_the_level_noise_floor_keeps_the_plain_levels(tmp_path):
    """``--no-level-noise-floor``: the settings of checkpoints before it, plain level inputs
    for both classifiers (the fuzzy rules name them)."""
    require_train()
    from tirenet.classify.dataset import FeatureSettings
    from tirenet.classify.fuzzy import DEFAULT_INPUTS, FuzzyClassifier
    from train.classifier import cli

    cli(["--simulate", "--dry-run", "--name", "plain", "--out-dir", str(tmp_path), "--seed", "1",
         "--classes", "wet_asphalt", "gravel", "--no-level-noise-floor"])
    clf = OnnxSurfaceClassifier(tmp_path / "plain")
    assert clf.features == FeatureSettings()
    fz = FuzzyClassifier.load_json(tmp_path / "plain" / "fuzzy.json")
    assert tuple(fz.rules.inputs) == DEFAULT_INPUTS
    cli(["--simulate", "--dry-run", "--name", "lnf", "--out-dir", str(tmp_path), "--seed", "1",
         "--classes", "wet_asphalt", "gravel"])
    fz = FuzzyClassifier.load_json(tmp_path / "lnf" / "fuzzy.json")
    assert tuple(fz.rules.inputs) == FeatureSettings(level_noise_floor=True).fuzzy_inputs
