"""The own-data path of the README, end to end: CSV recordings with a logger's jittery time
column -> ``tirenet rig import`` (a folder, one call) -> ``tirenet train classifier`` (a
tiny dry run) -> ONNX inference with the README's snippet. Also the channel-mapping example
of the README and ``rig import --help``, the time-base handling and the trainer's classes."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from _extras import require_train

from tirenet.cli import main
from tirenet.errors import InputError, RigFormatError
from tirenet.sensing.rig import RunConditions, simulate_run
from tirenet.sensing.rigdata import MAPPING_EXAMPLE, import_csv, load_mapping, read_rig, time_base

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
FS = 25600.0
G = 9.80665
SURFACES = ("wet_asphalt", "gravel")


def _readme_block(heading: str, lang: str) -> str:
    """The first ``lang`` code block under the README heading ``heading``."""
    section = README.split(heading, 1)[1]
    m = re.search(rf"```{lang}\n(.*?)```", section, re.S)
    assert m, f"no {lang} block under {heading!r}"
    return m.group(1)


def _write_recording(path: Path, surface: str, seed: int, n_rev: int = 8) -> None:
    """A simulated run written as a logger would: accelerations in g, time in seconds
    rounded to whole microseconds (25.6 kHz: intervals of 39 and 40 us, 2.6 % jitter)."""
    run, _ = simulate_run(RunConditions(surface, 60 / 3.6, fz_n=4000.0, pressure_pa=2.3e5),
                          np.random.default_rng(seed), n_rev=n_rev, fs_hz=FS, run_id=path.stem)
    t = np.round(np.arange(len(run.radial)) / FS * 1e6) / 1e6
    rows = np.column_stack([t, run.radial / G, run.circumferential / G])
    np.savetxt(path, rows, delimiter=",", header="t,AccZ,AccX", comments="", fmt="%.6f,%.7g,%.7g")


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> Path:
    """A folder ``recordings/`` of 6 CSV files (2 surfaces x 3 runs), ``map.json`` (the
    README's example mapping) and ``runs.csv`` (the metadata table) beside it."""
    root = tmp_path_factory.mktemp("own_data")
    rec = root / "recordings"
    rec.mkdir()
    lines = ["file,surface,speed_kmh,fz_n,pressure_bar"]
    for i, surface in enumerate(s for s in SURFACES for _ in range(3)):
        name = f"rec_{i:03d}.csv"
        _write_recording(rec / name, surface, seed=i)
        lines.append(f"{name},{surface},60,4000,2.3")
    (root / "runs.csv").write_text("\n".join(lines) + "\n")
    (root / "map.json").write_text(_readme_block("### Channel mapping", "json"))
    return root


def test_the_mapping_example_is_the_one_in_the_readme_and_the_help(capsys):
    assert json.loads(_readme_block("### Channel mapping", "json")) == json.loads(MAPPING_EXAMPLE)
    assert load_mapping(json.loads(MAPPING_EXAMPLE))["radial"] == "AccZ"
    with pytest.raises(SystemExit):
        main(["rig", "import", "--help"])
    out = capsys.readouterr().out
    assert MAPPING_EXAMPLE in out and "time_unit" in out and "fs_hz" in out


def test_rig_import_of_a_folder_with_a_jittery_time_column(recordings, capsys, monkeypatch):
    monkeypatch.chdir(recordings)
    cmd = _readme_block("## Your own rig data", "bash").split("\n")[0].split()
    assert cmd[:3] == ["tirenet", "rig", "import"]
    assert main(cmd[1:]) == 0
    out = capsys.readouterr().out
    runs = read_rig(recordings / "rig.h5")
    assert [r.run_id for r in runs] == [f"rec_{i:03d}" for i in range(6)]
    assert [r.meta.surface for r in runs] == [s for s in SURFACES for _ in range(3)]
    for r in runs:
        assert r.fs_hz == pytest.approx(FS, rel=1e-6)
        assert "time stamps rounded" in r.meta.source
    # the note says what was done and the measured jitter, once per file
    assert out.count("note: time column jitter 2.6%") == 6 and "samples kept" in out
    assert "wrote 6 run(s)" in out
    # the samples are those simulated (kept, not interpolated), scaled from g to m/s^2
    raw = np.loadtxt(recordings / "recordings" / "rec_000.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(runs[0].radial, (raw[:, 1] * G).astype(np.float32), rtol=1e-6)


def test_the_readme_path_trains_and_infers(recordings, capsys, monkeypatch):
    """CSV -> rig file (above) -> tiny training -> ONNX inference, as the README says."""
    require_train()
    monkeypatch.chdir(recordings)
    if not (recordings / "rig.h5").exists():
        assert main(_readme_block("## Your own rig data", "bash").split("\n")[0].split()[1:]) == 0
    train = _readme_block("## Your own rig data", "bash").split("\n")[1].split()
    assert train[:3] == ["tirenet", "train", "classifier"] and "--classes" not in train
    # the README's command with a tiny dry run kept under runs/ (the default folder)
    assert main(train[1:] + ["--dry-run", "--out-dir", "runs"]) == 0
    card = json.loads((recordings / "runs" / "my_cnn" / "card.json").read_text())
    assert card["classes"] == list(SURFACES)      # the classes in the data, not the default seven
    snippet = _readme_block("## Your own rig data", "python")
    scope: dict = {}
    exec(compile(snippet, "README.md", "exec"), scope)   # noqa: S102 - the README's own snippet
    p, clf, x = scope["p"], scope["clf"], scope["x"]
    assert p.shape == (len(x["spectrogram"]), 2) and np.allclose(p.sum(axis=1), 1.0, atol=1e-5)
    assert set(clf.predict(x)) <= set(SURFACES)


def test_classes_with_too_few_revolutions_stop_before_training(recordings, tmp_path, capsys, monkeypatch):
    require_train()
    from train.classifier import cli

    monkeypatch.chdir(recordings)
    rig = tmp_path / "rig3.h5"
    assert main(["rig", "import", "recordings", "--mapping", "map.json", "--meta", "runs.csv",
                 "--out", str(rig)]) == 0
    # a third surface with one short run: too few revolutions to train on
    _write_recording(tmp_path / "ice_1.csv", "ice", seed=9, n_rev=3)
    assert main(["rig", "import", str(tmp_path / "ice_1.csv"), "--mapping", "map.json", "--surface", "ice",
                 "--speed-kmh", "60", "--fz", "4000", "--pressure-bar", "2.3", "--append",
                 "--out", str(rig)]) == 0

    def no_training(*a, **k):  # pragma: no cover - reached only if the check comes too late
        raise AssertionError("trained before refusing the classes")

    monkeypatch.setattr("tirenet.classify.cnn.train_cnn", no_training)
    with pytest.raises(InputError, match=r"too few low-slip training revolutions .*\['ice'\].*"
                                         r"--classes wet_asphalt gravel"):
        cli(["--data", str(rig), "--name", "x", "--dry-run", "--out-dir", str(tmp_path / "o")])
    assert not (tmp_path / "o").exists()           # refused before anything was written


def test_classes_default_to_the_data_and_left_out_runs_are_counted(capsys):
    from types import SimpleNamespace

    from train.classifier import _class_list

    runs = [SimpleNamespace(meta=SimpleNamespace(surface=s)) for s in ("ice", "gravel", "gravel", "wet_asphalt")]
    classes, kept = _class_list(SimpleNamespace(classes=None, simulate=False), runs)
    assert classes == ["wet_asphalt", "gravel", "ice"] and len(kept) == 4      # catalogue order
    classes, kept = _class_list(SimpleNamespace(classes=["gravel", "wet_asphalt"], simulate=False), runs)
    assert classes == ["gravel", "wet_asphalt"] and len(kept) == 3
    assert "1 run(s) of ['ice'] left out" in capsys.readouterr().err
    with pytest.raises(InputError, match="--classes smooth_asphalt"):
        _class_list(SimpleNamespace(classes=["smooth_asphalt", "gravel"], simulate=False), runs)


def test_dry_run_leaves_nothing_in_the_temp_folder(tmp_path, monkeypatch, capsys):
    require_train()
    import tempfile

    from train.classifier import cli

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.chdir(tmp_path)
    card = cli(["--simulate", "--dry-run", "--name", "smoke", "--classes", "wet_asphalt", "gravel",
                "--runs-per-class", "4"])
    assert card["name"] == "smoke"
    assert list(tmp.iterdir()) == []                 # no tirenet_dry_run_* / tirenet_rig_* left
    assert not (tmp_path / "runs").exists()          # a dry run without --out-dir keeps nothing
    assert "removed" in capsys.readouterr().out


def test_training_never_writes_into_the_shipped_checkpoints_by_default(tmp_path):
    from train.classifier import get_args_parser
    from train.policy import get_args_parser as policy_parser

    assert get_args_parser().parse_args(["--simulate"]).out_dir is None   # -> runs/ (or a temp dir)
    assert policy_parser().parse_args(["--config", "x.yaml"]).out_dir == "runs"


def test_an_existing_checkpoint_is_not_overwritten(tmp_path):
    from tirenet.checkpoint import new_checkpoint_folder

    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "card.json").write_text("{}")
    with pytest.raises(InputError, match="--overwrite"):
        new_checkpoint_folder(tmp_path, "a")
    assert new_checkpoint_folder(tmp_path, "a", overwrite=True) == tmp_path / "a"
    for bad in ("", "..", "x/y"):
        with pytest.raises(InputError, match="--name"):
            new_checkpoint_folder(tmp_path, bad)


# ---- the time base ----------------------------------------------------------------------
def test_rounded_time_stamps_keep_the_samples():
    t = np.round(np.arange(4096) / FS * 1e6) / 1e6
    tb = time_base(t, "x.csv")
    assert tb.grid_s is None and tb.fs_hz == pytest.approx(FS, rel=1e-6)
    assert tb.jitter == pytest.approx(1 / 39, rel=1e-3) and "samples kept" in tb.note
    # the same in microseconds, with time_unit
    assert time_base(t * 1e6 * 1e-6, "x.csv").fs_hz == pytest.approx(FS, rel=1e-6)


def test_random_jitter_is_resampled_onto_a_uniform_grid():
    rng = np.random.default_rng(0)
    n, f_sig = 8192, 500.0
    t = np.arange(n) / FS + rng.uniform(-0.2, 0.2, n) / FS        # +-20 % sampling jitter
    x = np.sin(2 * np.pi * f_sig * t)
    tb = time_base(t, "x.csv")
    assert tb.grid_s is not None and "resampled" in tb.note and '"fs_hz"' in tb.note
    y = tb.apply(t, x)
    assert len(y) == len(tb.grid_s)
    truth = np.sin(2 * np.pi * f_sig * tb.grid_s)
    rms_resampled = np.sqrt(np.mean((y - truth) ** 2))           # linear interpolation error
    # treated as uniform instead, the same samples are off by the jitter itself
    rms_as_uniform = np.sqrt(np.mean((x - np.sin(2 * np.pi * f_sig * (t[0] + np.arange(n) / FS))) ** 2))
    assert rms_resampled < 0.005 and rms_resampled < rms_as_uniform / 3


@pytest.mark.parametrize("edit, match", [
    (lambda t: np.delete(t, 100), "gap"),
    (lambda t: np.insert(t, 100, t[100]), "not strictly increasing"),
    (lambda t: t[::-1], "not strictly increasing"),
])
def test_gaps_and_disorder_are_refused_and_fs_hz_is_offered(edit, match):
    t = edit(np.round(np.arange(4096) / FS * 1e6) / 1e6)
    with pytest.raises(RigFormatError, match=match) as info:
        time_base(t, "x.csv")
    assert '"time": null' in str(info.value) and '"fs_hz"' in str(info.value)


def test_time_unit_in_the_mapping(tmp_path):
    t_us = np.round(np.arange(2048) / FS * 1e6)          # integer microseconds
    rows = np.column_stack([t_us, np.ones(2048), np.zeros(2048)])
    p = tmp_path / "us.csv"
    np.savetxt(p, rows, delimiter=",", header="t,AccZ,AccX", comments="")
    meta = dict(surface="gravel", speed_mps=10.0, fz_n=4000.0, pressure_pa=2.3e5)
    notes: list[str] = []
    run = import_csv(p, {"radial": "AccZ", "circumferential": "AccX", "time": "t", "time_unit": "us"},
                     notes=notes, **meta)
    assert run.fs_hz == pytest.approx(FS, rel=1e-6) and len(notes) == 1
    with pytest.raises(RigFormatError, match="time_unit"):
        load_mapping({"radial": "a", "circumferential": "b", "time_unit": "minutes"})


def test_bulk_import_metadata_errors(recordings, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(recordings)
    out = tmp_path / "o.h5"
    # without a table, the required metadata must come from the options (named)
    assert main(["rig", "import", "recordings", "--mapping", "map.json", "--out", str(out)]) == 2
    assert "--surface" in capsys.readouterr().err
    (tmp_path / "t.csv").write_text("file,surface,speed_kmh,fz_n,pressure_bar\nrec_000.csv,gravel,60,4000,2.3\n")
    assert main(["rig", "import", "recordings", "--mapping", "map.json", "--meta", str(tmp_path / "t.csv"),
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "rec_001.csv" in err and "no row" in err
    assert not out.exists()                      # all or nothing


@pytest.mark.skipif(os.name != "posix", reason="posix paths")
def test_python_m_snippet_uses_the_default_runs_folder():
    assert "runs/my_cnn" in _readme_block("## Your own rig data", "python")
