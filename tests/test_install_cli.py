"""First use: the install (extras named when missing, shipped data found), every option of
the command line documented, progress output of the long commands."""

from __future__ import annotations

import argparse
import fnmatch
import importlib
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from tirenet.cli import REPORT_SECTIONS, build_parser, main
from tirenet.errors import MissingExtraError

ROOT = Path(__file__).resolve().parents[1]
JOB_PARSERS = ("train.classifier", "train.policy", "train.export")


def _parsers():
    """Every (command path, parser) of ``tirenet``, the training jobs' parsers included."""
    def walk(p, path):
        yield " ".join(path), p
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sp in a.choices.items():
                    yield from walk(sp, path + [name])
    yield from walk(build_parser(), ["tirenet"])
    for mod in JOB_PARSERS:
        yield f"python -m {mod}", importlib.import_module(mod).get_args_parser()


def test_every_option_has_help():
    missing = [(path, a.option_strings or a.dest) for path, p in _parsers() for a in p._actions
               if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))
               and not (a.help or "").strip()]
    assert not missing, f"options without help: {missing}"


def test_help_texts_show_no_doubled_percent():
    bad = [path for path, p in _parsers() if "%%" in p.format_help()]
    assert not bad, f"'%%' in the help of {bad}"


def test_reproduce_lists_its_sections():
    from tirenet.report import SECTIONS

    assert list(REPORT_SECTIONS) == list(SECTIONS)
    (r,) = [p for path, p in _parsers() if path == "tirenet reproduce"]
    assert all(name in r.format_help() for name in REPORT_SECTIONS)


# ---- extras ------------------------------------------------------------------------------
def _one_line_error(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tirenet: error: "), err
    for n in needles:
        assert n in err[0], (n, err[0])
    return err[0]


def test_eval_cmbs_names_the_envs_extra(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "highway_env", None)          # import fails: not installed
    _one_line_error(capsys, ["eval", "cmbs", "--out", str(tmp_path)], "highway-env", "tirenet[envs]")
    _one_line_error(capsys, ["reproduce", "--only", "cmbs", "--out", str(tmp_path)], "tirenet[envs]")


def test_training_names_the_train_extra_and_the_cpu_build(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "torch", None)
    line = _one_line_error(capsys, ["train", "classifier", "--simulate", "--dry-run", "--out-dir", str(tmp_path)],
                           "torch", "tirenet[train]", "download.pytorch.org/whl/cpu")
    assert "Traceback" not in line
    assert not list(tmp_path.iterdir())                              # refused before anything ran


def test_mdf_import_names_the_mdf_extra(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "asammdf", None)
    f = tmp_path / "r.mf4"
    f.write_bytes(b"MDF     ")
    m = tmp_path / "m.json"
    m.write_text('{"radial": "a", "circumferential": "b"}')
    _one_line_error(capsys, ["rig", "import", str(f), "--mapping", str(m), "--surface", "gravel", "--speed-kmh", "40",
                             "--fz", "4000", "--pressure-bar", "2", "--out", str(tmp_path / "o.h5")], "tirenet[mdf]")
    with pytest.raises(ImportError):                                 # still an ImportError in Python
        from tirenet.extras import require
        require("asammdf", "x")


def test_a_missing_module_of_the_package_itself_keeps_its_traceback():
    from tirenet.clikit import run_parsed

    def broken(args):
        raise ModuleNotFoundError("No module named 'tirenet.nope'", name="tirenet.nope")

    with pytest.raises(ModuleNotFoundError):
        run_parsed(argparse.Namespace(func=broken))
    err = MissingExtraError("x", name="torch")
    assert isinstance(err, ImportError) and err.name == "torch"


def test_base_dependencies_hold_no_torch():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    names = [d.split(">")[0].split("=")[0].strip() for d in meta["dependencies"]]
    assert "onnxruntime" in names and "torch" not in names
    extras = meta["optional-dependencies"]
    assert not any(d.startswith(("torch", "stable-baselines3", "safetensors")) for d in extras["test"])
    assert any(d.startswith("torch") for d in extras["train"])


# ---- shipped data ------------------------------------------------------------------------
def test_the_wheel_carries_every_shipped_checkpoint_file():
    """The package-data globs of pyproject.toml match every file under checkpoints/."""
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert tool["package-dir"]["tirenet._checkpoints"] == "checkpoints"
    assert "tirenet._checkpoints" in tool["packages"]
    globs = tool["package-data"]["tirenet._checkpoints"]
    files = [p.relative_to(ROOT / "checkpoints").as_posix() for p in (ROOT / "checkpoints").rglob("*")
             if p.is_file()]
    assert files
    left = [f for f in files if not any(fnmatch.fnmatch(f, g) for g in globs)]
    assert not left, f"not in the wheel: {left}"


def test_checkpoint_lookup(monkeypatch, tmp_path):
    code = "import tirenet.checkpoint as c; print(c.CHECKPOINTS_DIR); print(c.DEFAULT_SURFACE_CNN.is_dir())"
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "TIRENET_CHECKPOINTS": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path,
                         check=True).stdout.split()
    assert out == [str(tmp_path.resolve()), "False"]
    env.pop("TIRENET_CHECKPOINTS")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path,
                         check=True).stdout.split()
    assert out == [str(ROOT / "checkpoints"), "True"]              # a source checkout, from another folder


# ---- progress ----------------------------------------------------------------------------
def test_ticks_drive_a_progress_bar_to_its_total():
    from tirenet.bench.results import ticks

    seen = []

    def progress(it):
        for x in it:
            seen.append(x)
            yield x
        seen.append("closed")

    tick = ticks(progress, 3)
    assert seen == [0]
    for _ in range(3):
        tick()
    assert seen == [0, 1, 2, "closed"]
    ticks(None, 3)()                                                # silent


def test_eval_esc_shows_progress_on_stderr(capsys, tmp_path):
    assert main(["eval", "esc", "--manoeuvre", "iso3888_2", "--speeds", "40", "--surfaces", "dry_asphalt",
                 "--controllers", "none", "--seeds", "1000", "--out", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    assert "eval esc iso3888_2" in cap.err and "1/1" in cap.err
    assert "1/1" not in cap.out                                     # the table on stdout stays clean


def test_building_the_parser_imports_no_numerics():
    """``tirenet --help`` stays fast (benchmarks/bench_cli_help.py measures it): building the
    whole parser, rig import's mapping help included, imports neither numpy nor the package's
    numerics (a regression of this kind made every call take ~3 s)."""
    code = ("import sys; from tirenet.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numpy', 'scipy', 'h5py', 'tirenet.sensing.rigdata') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}).stdout.strip()
    assert out == "[]"
