"""Table 3 scoring, a tiny benchmark run, the speed benchmark and the CLI."""

import json

import numpy as np
import pytest

from tirenet.bench.table3 import (
    Table3Config,
    format_table,
    make_sweep,
    run_table3,
    score_utilization,
    summarize,
)
from tirenet.cli import main
from tirenet.tire import SAMPLE_TIR_52, SAMPLE_TIR_61, MagicFormula


def test_score_enters_and_stays():
    u = np.linspace(0.0, 1.0, 11)
    mu = np.array([0.5, 0.5, 1.0, 1.2, 1.0, 1.05, 1.0, 1.0, 0.95, 1.0, 1.0])
    valid = np.ones(11, dtype=bool)
    # inside from index 4 on (the 1.2 at index 3 is outside): utilisation 0.4
    assert score_utilization(mu, valid, 1.0, u, 0.1) == pytest.approx(0.4)
    # leaving the band at the end = never settled
    assert score_utilization(np.r_[mu[:-1], 1.5], valid, 1.0, u, 0.1) is None
    # invalid (held mu0) points do not count as inside
    v2 = valid.copy()
    v2[:6] = False
    assert score_utilization(mu, v2, 1.0, u, 0.1) == pytest.approx(0.6)


def test_score_uses_running_max_of_utilisation():
    """Past the peak the utilisation falls: the score is the excitation reached so far."""
    u = np.array([0.2, 0.6, 1.0, 0.9, 0.8])
    mu = np.array([0.0, 0.0, 0.0, 1.0, 1.0])
    assert score_utilization(mu, np.ones(5, bool), 1.0, u, 0.1) == pytest.approx(1.0)


def test_sweep_truth_and_noise():
    mf = MagicFormula.from_tir(SAMPLE_TIR_61)
    cfg = Table3Config(n_points=300)
    d = make_sweep(mf, "fx", 0.3, mf.fnomin_n, np.random.default_rng(0), cfg)
    assert np.all(d.slip <= 0) and d.slip[-1] < d.slip[0]  # braking, upward sweep
    assert d.utilization.max() == pytest.approx(1.0, abs=1e-3)
    assert d.mu_true == pytest.approx(0.3 * float(mf.peak_friction(mf.fnomin_n, direction="x")), rel=0.1)
    noise = d.measured - d.clean
    assert np.std(noise) == pytest.approx(0.01 * mf.fnomin_n, rel=0.15)
    dm = make_sweep(mf, "mz", 1.0, mf.fnomin_n, np.random.default_rng(0), cfg)
    assert dm.aux_fy is not None and np.all(dm.clean[1:20] > 0)


def test_mf_scale_recovers_friction_on_its_own_tire():
    """Noise-free Mz from the same tire: the friction-scale fit (the public
    MFEstimator that table3 calls) finds LMUY."""
    from tirenet.estimation import MFEstimator

    mf = MagicFormula.from_tir(SAMPLE_TIR_52)
    fz = mf.fnomin_n
    est = MFEstimator("mz", mf, window=80)
    alpha = np.linspace(0.0, 0.08, 80)
    mz = mf.pure_mz(alpha, fz, mu_scale=0.5)
    for a_, m_ in zip(alpha, mz):
        e = est.update(float(a_), float(m_), fz)
    assert e.valid
    assert e.scale == pytest.approx(0.5, rel=1e-3)


def test_table3_under_mismatch_cli(tmp_path, capsys):
    """``--plant-tir A --model-tir B``: the data from A, the estimators on B, recorded."""
    out = tmp_path / "t3"
    assert main(["bench", "table3", "--plant-tir", str(SAMPLE_TIR_52), "--model-tir",
                 str(SAMPLE_TIR_61), "--seeds", "1000", "--n-points", "120", "--window", "60",
                 "--no-plots", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "as plant" in text and "| fx MF-scale LMUX+LKX+shift |" in text
    res = json.loads((out / "table3_MagicFormula52_Parameters_model_MagicFormula61_Parameters.json")
                     .read_text())
    assert res["tire"]["model"].endswith("MagicFormula61_Parameters.tir")
    assert res["tire"]["version"] == "5.2" and res["tire"]["model_version"] == "6.1"
    assert res["config"]["seeds"] == [1000]
    assert main(["bench", "table3", "--plants", "population", "--plant-tir",
                 str(SAMPLE_TIR_52), "--no-plots", "--out", str(out)]) == 2


@pytest.mark.slow
def test_tiny_table3_run_reports_every_method():
    cfg = Table3Config(tir_path=str(SAMPLE_TIR_52), seeds=(0,), n_points=120, window=60)
    res = run_table3(cfg)
    rows = summarize(res)
    names = {r["method"] for r in rows}
    assert {"fx paper", "fx tirenet", "fy paper", "fy tirenet"} <= names
    assert all(set(r) >= {"high", "low"} for r in rows)
    assert "| fx tirenet |" in format_table(res)
    json.dumps(res, default=float)  # JSON-ready


def test_cli_help_and_tire_info(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "table3", "--help"])
    assert exc.value.code == 0
    assert "utilisation" in capsys.readouterr().out
    assert main(["tire", "info", str(SAMPLE_TIR_61)]) == 0
    out = capsys.readouterr().out
    assert "6.1" in out and "contact half length" in out
    assert main(["surfaces"]) == 0
    assert "packed_snow" in capsys.readouterr().out


def test_cli_bad_tir_file_gives_message_not_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.tir"
    bad.write_text("[MODEL]\nFITTYP = 61\n")
    assert main(["tire", "info", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "tirenet: error" in err and "bad.tir" in err
    assert main(["bench", "table3", "--tir", str(tmp_path / "missing.tir"), "--no-plots"]) == 2


def test_speed_benchmark_smoke():
    from tirenet.bench.speed import format_speed, run_speed

    r = run_speed(repeat=50, baseline_repeat=5)
    assert r["update"]["median_us"] > 0 and r["update_speedup"] > 1
    assert "RealtimeEstimator.update" in format_speed(r)


@pytest.mark.slow
def test_report_classifier_section_benches_both_shipped_checkpoints(tmp_path):
    """``tirenet reproduce --quick --only classifier``: the 7-class and the paper's
    five-surface checkpoints, each with its table, JSON and confusion PNG."""
    from tirenet.cli import main

    assert main(["reproduce", "--quick", "--only", "classifier", "--out", str(tmp_path)]) in (0, None)
    text = (tmp_path / "README.md").read_text()
    assert "cnn_surface_v5" in text and "cnn_surface_paper5_v3" in text
    assert text.count("| conditions | slip | CNN | fuzzy |") == 2
    for sub in (tmp_path / "classifier", tmp_path / "classifier" / "classifier_paper5"):
        assert (sub / "classifier.json").is_file() and (sub / "classifier_confusion.png").is_file()
    # the spread-trained checkpoints on their held-out sets, per 3-revolution decision
    assert "cnn_surface_spread7_v1" in text and "cnn_surface_spread5_v1" in text
    assert text.count("| CNN per 3-revolution decision, low slip, worst set") == 2
    for sub in ("classifier_spread7", "classifier_spread5"):
        assert (tmp_path / "classifier" / sub / "classifier_spread.json").is_file()
