"""The report's one comparison table (tirenet.bench.compare): builder on synthetic results,
discovery of checkpoints by their cards."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from tirenet.bench.compare import (COLUMNS, MISSING, NOT_BUILT, build_comparison, find_policies,
                                   format_cell, format_comparison)
from tirenet.errors import InputError

CKPTS = Path(__file__).resolve().parents[1] / "checkpoints"


def _abs_row(case: str, controller: str, seed: int, ratio: float, mode: str | None = None) -> dict:
    return {"case": case, "controller": controller, "friction_info": mode, "seed": seed, "ratio": ratio,
            "surface": case.split(" ")[0], "surface_after": None}


def _esc_rows(surface: str, controller: str, seed: int, passed: bool, yaw: bool) -> list[dict]:
    """Two amplitudes of one plant; the second fails (every criterion, or lateral only) unless ``passed``."""
    base = {"surface": surface, "controller": controller, "seed": seed, "first_lobe": "left",
            "yrr_1_0": 0.1, "yrr_1_75": 0.05, "lateral_displacement_m": 2.0, "lateral_applies": True,
            "spun": False, "max_abs_beta_deg": 3.0}
    ok = {**base, "amplitude_factor": 1.5, "pass_yrr_1_0": True, "pass_yrr_1_75": True,
          "pass_lateral": True, "passed": True}
    second = {**base, "amplitude_factor": 6.5, "pass_yrr_1_0": yaw, "pass_yrr_1_75": yaw,
              "pass_lateral": passed, "passed": passed and yaw}
    return [ok, second]


def _synthetic() -> tuple[dict, dict]:
    case = "dry_asphalt @100"
    rows = []
    for sd, (b, fe, fo) in zip((1000, 1001, 1002), ((1.30, 1.05, 1.02), (1.40, 1.10, 1.03), (1.35, 1.07, 1.01))):
        rows += [_abs_row(case, "bosch", sd, b), _abs_row(case, "friction_aware", sd, fe, "estimated"),
                 _abs_row(case, "friction_aware", sd, fo, "oracle")]
        rows += [_abs_row(case, "learned_aware_estimated@e0", sd, fe + 0.02),
                 _abs_row(case, "learned_aware_estimated@e1", sd, fe + 0.04 if sd != 1002 else math.inf)]
        rows += [_abs_row(case, "learned_aware@a0", sd, fo + 0.01)]
    esc = []
    for sd in (1000, 1001):
        esc += _esc_rows("dry_asphalt", "unaware", sd, passed=sd == 1000, yaw=True)
        esc += _esc_rows("dry_asphalt", "aware_estimated", sd, passed=True, yaw=True)
        esc += _esc_rows("dry_asphalt", "aware", sd, passed=True, yaw=True)
        esc += _esc_rows("dry_asphalt", "learned_aware@s0", sd, passed=True, yaw=True)
        esc += _esc_rows("dry_asphalt", "learned_aware@s1", sd, passed=False, yaw=sd == 1000)
    return {"cases": rows}, {"cases": esc}


def test_abs_cells_give_median_and_range_over_plants_and_checkpoints():
    ab, esc = _synthetic()
    built = {"abs": {"learned_aware_estimated": ["e0", "e1"], "learned_aware": ["a0"], "learned_unaware": []},
             "esc": {"learned_aware": ["s0", "s1"]}}
    t = build_comparison(ab, esc, built)
    assert [c["key"] for c in t["columns"]] == [c["key"] for c in COLUMNS]
    row = t["rows"][0]
    assert row["task"] == "abs" and row["case"] == "dry_asphalt @100"
    assert set(row["cells"]) == {c["key"] for c in COLUMNS}
    bosch = row["cells"]["bosch"]
    assert (bosch["median"], bosch["min"], bosch["max"], bosch["n"]) == (1.35, 1.30, 1.40, 3)
    est = row["cells"]["learned_aware_estimated"]           # 2 checkpoints x 3 plants, one no-stop
    assert est["n"] == 6 and est["n_stopped"] == 5 and est["n_checkpoints"] == 2
    assert est["median"] == pytest.approx(1.105) and math.isinf(est["max"])
    assert row["cells"]["rule_aware_oracle"]["median"] == pytest.approx(1.02)
    # a learned column without checkpoints is "not built"
    assert row["cells"]["learned_unaware"] == NOT_BUILT
    assert format_cell(bosch) == "1.350 [1.300-1.400]"
    assert format_cell(est) == "1.105 [1.070-no stop], 1/6 not stopped"


def test_esc_cells_pass_rates_and_not_built_columns():
    ab, esc = _synthetic()
    built = {"abs": {"learned_aware_estimated": ["e0", "e1"], "learned_aware": ["a0"]},
             "esc": {"learned_aware": ["s0", "s1"], "learned_aware_estimated": [], "learned_unaware": []}}
    t = build_comparison(ab, esc, built)
    esc_rows = [r for r in t["rows"] if r["task"] == "esc"]
    assert [r["criteria"] for r in esc_rows] == ["all", "yaw_rate"]
    every, yaw = esc_rows[0]["cells"], esc_rows[1]["cells"]
    assert every["bosch"]["n_passed"] == 1 and every["bosch"]["n"] == 2       # the unaware ESC
    assert every["rule_aware_oracle"]["pass_rate"] == 1.0
    la = every["learned_aware_oracle"]                     # s0 passes both plants, s1 neither
    assert (la["n_passed"], la["n"]) == (2, 4) and la["per_checkpoint"] == {"s0": 1.0, "s1": 0.0}
    assert format_cell(la) == "2/4 (50 %) [0-100 %]"
    assert yaw["learned_aware_oracle"]["n_passed"] == 3    # s1 passes the yaw-rate criteria on one plant
    assert yaw["bosch"]["pass_rate"] == 1.0
    assert every["learned_aware_estimated"] == NOT_BUILT and every["learned_unaware"] == NOT_BUILT
    md = format_comparison(t)
    lines = md.splitlines()
    assert len(lines) == 2 + 3
    assert all(line.count("|") == len(COLUMNS) + 2 for line in lines)
    assert "FMVSS 126 dry_asphalt, every criterion" in md and NOT_BUILT in md


def test_a_built_column_without_results_reads_missing_and_no_rows_is_an_error():
    ab, _ = _synthetic()
    ab["cases"] = [r for r in ab["cases"] if r["controller"] != "friction_aware"]
    t = build_comparison(ab, None, {"abs": {"learned_aware_estimated": ["e0"], "learned_aware": ["a0"],
                                             "learned_unaware": ["u0"]}})
    cells = t["rows"][0]["cells"]
    assert cells["rule_aware_estimated"] == MISSING and cells["rule_aware_oracle"] == MISSING
    assert cells["learned_unaware"] == MISSING            # built, but not in these results
    assert all(r["task"] == "abs" for r in t["rows"])
    # without ``built``: a learned column with no rows is not built
    assert build_comparison(ab, None)["rows"][0]["cells"]["learned_unaware"] == NOT_BUILT
    with pytest.raises(InputError):
        build_comparison({"cases": []}, {"cases": []})
    json.dumps(t)   # JSON-ready


def test_find_policies_reads_the_cards_not_the_folder_names(tmp_path):
    # an estimated-friction ABS checkpoint under a misleading folder name, a classifier card, a stray folder
    shutil.copytree(CKPTS / "abs_ppo_estimated_s0", tmp_path / "abs_ppo_aware_s9")
    shutil.copytree(CKPTS / "esc_ppo_aware_s0", tmp_path / "other")
    (tmp_path / "cnn").mkdir()
    (tmp_path / "cnn" / "card.json").write_text(json.dumps({"kind": "classifier"}))
    (tmp_path / "empty").mkdir()
    pol = find_policies(tmp_path)
    assert [Path(p).name for p in pol["abs"]["learned_aware_estimated"]] == ["abs_ppo_aware_s9"]
    assert pol["abs"]["learned_aware"] == [] and pol["abs"]["learned_unaware"] == []
    assert [Path(p).name for p in pol["esc"]["learned_aware"]] == ["other"]


def test_shipped_checkpoints_fill_every_learned_abs_group():
    pol = find_policies(CKPTS)
    for group in ("learned_unaware", "learned_aware", "learned_aware_estimated"):
        assert len(pol["abs"][group]) == 3, group
    assert len(pol["esc"]["learned_aware"]) == 3 and pol["esc"]["learned_aware_estimated"] == []


def test_cli_eval_compare_prints_the_table_and_writes_its_json(tmp_path, monkeypatch, capsys):
    import tirenet.bench.compare as compare
    from tirenet.cli import main

    ab, esc = _synthetic()
    seen = {}

    def fake(**kw):
        seen.update(kw)
        return {"abs": {"seeds": [1000, 1001, 1002]}, "esc": {"seeds": [1000, 1001]}, "policies": {},
                "table": build_comparison(ab, esc)}

    monkeypatch.setattr(compare, "run_comparison", fake)
    assert main(["eval", "compare", "--quick", "--out", str(tmp_path)]) == 0
    assert seen["quick"] is True and seen["seeds"] is None and seen["workers"] == 1
    out = capsys.readouterr().out
    assert "| case | Bosch (ESC: rule-based unaware) |" in out and "1.350 [1.300-1.400]" in out
    data = json.loads((tmp_path / "compare.json").read_text())
    assert data["quick"] is True and data["table"]["rows"][0]["case"] == "dry_asphalt @100"


@pytest.mark.slow
def test_quick_policies_section_writes_the_table(tmp_path):
    from tirenet import report

    res = report.reproduce(tmp_path, quick=True, only=["policies"])
    assert res.ok, res.failed
    assert report.check_links(tmp_path) == []
    text = res.path.read_text()
    assert "one comparison table" in text and NOT_BUILT in text
    table = json.loads((tmp_path / "policies" / "compare.json").read_text())["table"]
    cases = [r["case"] for r in table["rows"] if r["task"] == "abs"]
    assert {c.split(" @")[1] for c in cases} == {"60", "100", "130"}
    assert any("->" in c for c in cases)
    for row in table["rows"]:
        if row["task"] == "abs":
            assert all(isinstance(v, dict) for k, v in row["cells"].items()), row


def test_rule_based_columns_run_without_any_checkpoint(tmp_path):
    from tirenet.bench.policy_eval import run_policy_eval

    ab = run_policy_eval(seeds=(1000,), surfaces=("dry_asphalt",), jumps=(), speeds_kmh=(100.0,),
                         oracle=False, estimated=True)
    t = build_comparison(ab, None, find_policies(tmp_path))
    cells = t["rows"][0]["cells"]
    assert set(k for k, v in cells.items() if isinstance(v, dict)) == {"bosch", "rule_aware_estimated"}
    assert cells["rule_aware_oracle"] == MISSING
    assert all(cells[k] == NOT_BUILT for k in ("learned_aware_estimated", "learned_unaware", "learned_aware_oracle"))
    assert 1.0 < cells["rule_aware_estimated"]["median"] < cells["bosch"]["median"]
