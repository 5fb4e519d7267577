"""One comparison table of every ABS and ESC controller over held-out plants.

Rows are cases, columns controllers; the controllers see the measurements and the nominal
car and tire only, each seed drives its own population plant
(:func:`tirenet.vehicle.plants.plant_for_seed`), by default on the report seeds.

- **ABS rows**: every uniform surface at every speed of
  :data:`tirenet.bench.abs_eval.SPEEDS_KMH` and every jump-mu road of
  :data:`tirenet.bench.abs_eval.JUMPS` (:func:`tirenet.bench.policy_eval.run_policy_eval`,
  the episodes of :func:`tirenet.bench.abs_eval.run_abs_eval`). A cell is the stopping
  distance over the bound of the plant driven: median [min-max] over every run of the
  column (plants for a rule-based controller, plants x checkpoints for a learned one). A
  stop that does not end within the episode counts as an infinite ratio.
- **ESC rows**: FMVSS 126 sine with dwell (ESC-v0's speed) on dry asphalt and packed snow
  (:func:`tirenet.bench.esc_policy.run_esc_policy_eval` with the rule-based controllers
  of :func:`tirenet.bench.esc_eval.run_esc_eval`), once with every criterion and once with
  the yaw-rate criteria only (:func:`tirenet.bench.esc_eval.esc_summary`: ``passed_all``,
  ``passed_yaw_all``). A cell is the share of plants on which every amplitude passes in
  both directions; for a learned column pooled over plants x checkpoints, with the range
  over the checkpoints.

Columns (:data:`COLUMNS`): the Bosch-style ABS (ESC: the rule-based friction-unaware
ESC), the rule-based friction-aware controllers and the learned friction-aware policy on
the *estimated* friction, the learned friction-unaware policy, and the oracle versions
(the plant's true friction: a labelled reference, not a car's controller). A learned
column whose checkpoints do not exist reads ``not built`` (there is no learned ESC on the
estimated friction nor a learned friction-unaware ESC); a column that exists but has no
result reads ``-``.

The checkpoints are found by their cards (:func:`find_policies`: ``env_id`` and
``friction_info``), not by their folder names.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tirenet.bench.esc_eval import QUICK_AMPLITUDES
from tirenet.errors import InputError

__all__ = ["COLUMNS", "QUICK_SURFACES", "QUICK_AMPLITUDES", "NOT_BUILT", "MISSING", "find_policies", "build_comparison",
           "format_comparison", "run_comparison"]

COLUMNS: tuple[dict[str, Any], ...] = (
    {"key": "bosch", "title": "Bosch (ESC: rule-based unaware)", "learned": False,
     "abs": "bosch", "esc": "unaware"},
    {"key": "rule_aware_estimated", "title": "rule-based aware, estimated", "learned": False,
     "abs": "friction_aware/estimated", "esc": "aware_estimated"},
    {"key": "learned_aware_estimated", "title": "learned aware, estimated", "learned": True,
     "abs": "learned_aware_estimated", "esc": "learned_aware_estimated"},
    {"key": "learned_unaware", "title": "learned unaware", "learned": True,
     "abs": "learned_unaware", "esc": "learned_unaware"},
    {"key": "rule_aware_oracle", "title": "rule-based aware, oracle (reference)", "learned": False,
     "abs": "friction_aware/oracle", "esc": "aware"},
    {"key": "learned_aware_oracle", "title": "learned aware, oracle (reference)", "learned": True,
     "abs": "learned_aware", "esc": "learned_aware"},
)
"""The table's columns: ``key``, ``title``, whether ``learned``, and the controller group of
the ABS rows (:data:`tirenet.bench.policy_eval.GROUPS`) and of the ESC rows (a rule-based
controller of :func:`~tirenet.bench.esc_eval.run_esc_eval`, or the learned group whose rows
are ``<group>@<checkpoint>``)."""

QUICK_SURFACES = ("dry_asphalt", "packed_snow")
"""Uniform ABS surfaces of the quick (smoke) table, each at every speed; the ESC surfaces too."""

NOT_BUILT = "not built"
"""Cell of a learned column without checkpoints."""
MISSING = "-"
"""Cell of a column that exists but has no result in this run."""

_ESC_SURFACES = ("dry_asphalt", "packed_snow")
_ESC_RULE_BASED = ("unaware", "aware_estimated", "aware")
_GROUP_OF_MODE = {"abs": {"none": "learned_unaware", "oracle": "learned_aware",
                          "estimated": "learned_aware_estimated"},
                  "esc": {"none": "learned_unaware", "oracle": "learned_aware",
                          "estimated": "learned_aware_estimated"}}
_ENV_TASK = {"tirenet/ABS-v0": "abs", "tirenet/ESC-v0": "esc"}


def find_policies(root: str | Path) -> dict[str, dict[str, list[str]]]:
    """Learned checkpoints under ``root``, grouped by the ``env_id`` and ``friction_info`` of their cards.

    Parameters
    ----------
    root : path
        Folder whose sub-folders are checkpoints (``card.json`` each); sub-folders without
        a card, and cards of other kinds (classifiers) or other environments, are skipped.

    Returns
    -------
    dict
        ``{"abs": {group: [folder, ...]}, "esc": {group: [...]}}`` with the groups
        ``learned_unaware`` (``friction_info`` none), ``learned_aware`` (oracle) and
        ``learned_aware_estimated`` (estimated), each sorted by folder name.

    Raises
    ------
    tirenet.errors.CheckpointError
        A policy card that does not validate (:func:`tirenet.control.learned.read_policy_card`).
    """
    from tirenet.control.learned import read_policy_card

    out: dict[str, dict[str, list[str]]] = {t: {g: [] for g in _GROUP_OF_MODE[t].values()} for t in _GROUP_OF_MODE}
    for card_path in sorted(Path(root).glob("*/card.json")):
        try:
            head = json.loads(card_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if not isinstance(head, dict) or head.get("kind") != "policy" or head.get("env_id") not in _ENV_TASK:
            continue
        card = read_policy_card(card_path.parent)
        task = _ENV_TASK[card["env_id"]]
        out[task][_GROUP_OF_MODE[task][card["friction_info"]]].append(str(card_path.parent))
    return out


def _group(controller: str, friction_info: str | None) -> str:
    """Group of a row: ``learned_x@ckpt`` -> ``learned_x``, ``friction_aware`` -> ``friction_aware/<mode>``."""
    if controller.startswith("learned_"):
        return controller.partition("@")[0]
    return controller if friction_info is None or controller != "friction_aware" else f"{controller}/{friction_info}"


def _abs_cell(rows: list[dict[str, Any]]) -> dict[str, Any]:
    r = np.array([x["ratio"] for x in rows], dtype=float)
    cks = list(dict.fromkeys(x["controller"].partition("@")[2] or None for x in rows))
    return {"median": float(np.median(r)), "min": float(np.min(r)), "max": float(np.max(r)),
            "n": int(r.size), "n_stopped": int(np.isfinite(r).sum()),
            "n_checkpoints": len([c for c in cks if c is not None])}


def _esc_cell(rows: list[dict[str, Any]], surface: str, key: str) -> dict[str, Any]:
    from tirenet.bench.esc_eval import esc_summary

    per_ck: dict[str, list[bool]] = {}
    for ctrl in dict.fromkeys(x["controller"] for x in rows):
        for sd in dict.fromkeys(x.get("seed", 0) for x in rows if x["controller"] == ctrl):
            sc = [x for x in rows if x["controller"] == ctrl and x.get("seed", 0) == sd]
            per_ck.setdefault(ctrl, []).append(bool(esc_summary(sc, surface, ctrl)[key]))
    passed = [p for v in per_ck.values() for p in v]
    cell: dict[str, Any] = {"n_passed": int(sum(passed)), "n": len(passed),
                            "pass_rate": sum(passed) / len(passed)}
    if any("@" in c for c in per_ck):
        cell["per_checkpoint"] = {c.partition("@")[2]: sum(v) / len(v) for c, v in per_ck.items()}
    return cell


def build_comparison(abs_res: Mapping[str, Any] | None, esc_res: Mapping[str, Any] | None,
                     built: Mapping[str, Mapping[str, Sequence[str]]] | None = None) -> dict[str, Any]:
    """The comparison table (JSON-ready) from the ABS and ESC results.

    Parameters
    ----------
    abs_res : dict or None
        :func:`tirenet.bench.policy_eval.run_policy_eval`'s result; its ``cases`` rows
        (``case``, ``controller``, ``friction_info``, ``ratio``) are read.
    esc_res : dict or None
        :func:`tirenet.bench.esc_policy.run_esc_policy_eval`'s (or
        :func:`~tirenet.bench.esc_eval.run_esc_eval`'s) result; its ``cases`` rows
        (``surface``, ``controller``, ``seed``, the FMVSS 126 pass flags) are read.
    built : dict, optional
        ``{"abs"|"esc": {learned group: [checkpoint, ...]}}`` (:func:`find_policies`): a
        learned column with no checkpoint reads ``not built``. Default: a learned column
        is built where it has rows.

    Returns
    -------
    dict
        ``columns`` (:data:`COLUMNS`), ``spread`` (what the brackets are), ``rows``: one
        per case, ``{"task": "abs"|"esc", "case", "criteria" (ESC: "all"|"yaw_rate"),
        "cells": {column key: cell dict, or the string "not built" / "-"}}``. An ABS cell
        has ``median``, ``min``, ``max`` (ratios to the bound), ``n`` (runs),
        ``n_stopped``, ``n_checkpoints``; an ESC cell ``n_passed``, ``n`` (plants, x
        checkpoints for a learned column), ``pass_rate`` and, learned, ``per_checkpoint``.
    """
    rows_out: list[dict[str, Any]] = []

    def status(task: str, col: dict[str, Any]) -> str:
        if col["learned"] and (built is None or not built.get(task, {}).get(col[task])):
            return NOT_BUILT
        return MISSING

    abs_rows = list(abs_res["cases"]) if abs_res else []
    for case in dict.fromkeys(r["case"] for r in abs_rows):
        cr = [r for r in abs_rows if r["case"] == case]
        cells: dict[str, Any] = {}
        for col in COLUMNS:
            gr = [r for r in cr if _group(r["controller"], r.get("friction_info")) == col["abs"]]
            cells[col["key"]] = _abs_cell(gr) if gr else status("abs", col)
        rows_out.append({"task": "abs", "case": case, "cells": cells})
    esc_rows = list(esc_res["cases"]) if esc_res else []
    for surface in [s for s in _ESC_SURFACES if any(r["surface"] == s for r in esc_rows)]:
        sr = [r for r in esc_rows if r["surface"] == surface]
        for crit, key in (("all", "passed_all"), ("yaw_rate", "passed_yaw_all")):
            cells = {}
            for col in COLUMNS:
                gr = [r for r in sr if _group(r["controller"], None) == col["esc"]]
                cells[col["key"]] = _esc_cell(gr, surface, key) if gr else status("esc", col)
            rows_out.append({"task": "esc", "case": f"FMVSS 126 {surface}", "criteria": crit,
                             "cells": cells})
    if not rows_out:
        raise InputError("build_comparison: no ABS and no ESC rows")
    return {"columns": [dict(c) for c in COLUMNS], "rows": rows_out,
            "spread": {"abs": "median [min-max] of the ratio to the bound over every run: plants "
                              "(rule-based) or plants x checkpoints (learned)",
                       "esc": "plants passing / plants (learned: plants x checkpoints, with the "
                              "range of the pass rate over the checkpoints)"}}


def _ratio(x: float) -> str:
    return f"{x:.3f}" if math.isfinite(x) else "no stop"


def format_cell(cell: Any) -> str:
    """Markdown of one cell: ``median [min-max]`` (ABS), ``k/n (p %)`` (ESC), or the status string."""
    if isinstance(cell, str):
        return cell
    if "median" in cell:
        s = f"{_ratio(cell['median'])} [{_ratio(cell['min'])}-{_ratio(cell['max'])}]"
        return s if cell["n_stopped"] == cell["n"] else f"{s}, {cell['n'] - cell['n_stopped']}/{cell['n']} not stopped"
    s = f"{cell['n_passed']}/{cell['n']} ({100.0 * cell['pass_rate']:.0f} %)"
    if "per_checkpoint" in cell and len(cell["per_checkpoint"]) > 1:
        v = list(cell["per_checkpoint"].values())
        s += f" [{100.0 * min(v):.0f}-{100.0 * max(v):.0f} %]"
    return s


def format_comparison(table: Mapping[str, Any]) -> str:
    """Markdown: one table, a row per case, a column per controller (:data:`COLUMNS`)."""
    cols = table["columns"]
    out = ["| case | " + " | ".join(c["title"] for c in cols) + " |", "|---|" + "---|" * len(cols)]
    for row in table["rows"]:
        name = row["case"] if row["task"] == "abs" else (
            f"{row['case']}, {'every criterion' if row['criteria'] == 'all' else 'yaw-rate criteria'}")
        out.append(f"| {name} | " + " | ".join(format_cell(row["cells"][c["key"]]) for c in cols) + " |")
    return "\n".join(out) + "\n"


def run_comparison(*, quick: bool = False, root: str | Path | None = None, seeds: Sequence[int] | None = None,
                   workers: int = 1) -> dict[str, Any]:
    """Run every controller of the table and build it.

    Parameters
    ----------
    quick : bool
        Smoke run (never a reported figure): the quick seeds of each bench
        (:func:`tirenet.bench.abs_eval.quick_seeds`, :data:`tirenet.bench.esc_eval.QUICK_SEEDS`),
        the ABS on :data:`QUICK_SURFACES` only (every speed, every jump), ESC amplitudes 1.5A,
        4A, 6.5A (:data:`QUICK_AMPLITUDES`).
    root : path, optional
        Checkpoint folder (default the shipped ``checkpoints/``; :func:`find_policies`).
    seeds : sequence of int, optional
        Seeds of both benches (default: the report seeds, or the quick ones).
    workers : int
        Workers of the sweep engine for the case loops (1: serial; identical numbers).

    Returns
    -------
    dict
        ``abs`` (:func:`~tirenet.bench.policy_eval.run_policy_eval`), ``esc``
        (:func:`~tirenet.bench.esc_policy.run_esc_policy_eval` or, without learned ESC
        checkpoints, :func:`~tirenet.bench.esc_eval.run_esc_eval`), ``policies``
        (:func:`find_policies`, folder names) and ``table`` (:func:`build_comparison`).
    """
    from tirenet.bench.abs_eval import JUMPS, SPEEDS_KMH, SURFACES, quick_seeds
    from tirenet.bench.esc_eval import QUICK_SEEDS, run_esc_eval
    from tirenet.bench.esc_policy import run_esc_policy_eval
    from tirenet.bench.policy_eval import run_policy_eval
    from tirenet.seeds import REPORT_SEEDS

    if root is None:
        from tirenet.checkpoint import DEFAULT_SURFACE_CNN

        root = DEFAULT_SURFACE_CNN.parent
    pol = find_policies(root)
    a = pol["abs"]
    abs_seeds = tuple(seeds) if seeds is not None else (quick_seeds() if quick else REPORT_SEEDS)
    esc_seeds = tuple(seeds) if seeds is not None else (QUICK_SEEDS if quick else REPORT_SEEDS)
    abs_res = run_policy_eval(aware=a["learned_aware"], unaware=a["learned_unaware"],
                              aware_estimated=a["learned_aware_estimated"], oracle=True, estimated=True,
                              seeds=abs_seeds,
                              surfaces=QUICK_SURFACES if quick else SURFACES, jumps=JUMPS,
                              speeds_kmh=SPEEDS_KMH, workers=workers)
    esc_kw: dict[str, Any] = {"amplitude_factors": QUICK_AMPLITUDES} if quick else {}
    if pol["esc"]["learned_aware"]:
        esc_res = run_esc_policy_eval(pol["esc"]["learned_aware"], surfaces=_ESC_SURFACES,
                                      controllers=_ESC_RULE_BASED, seeds=esc_seeds, keep_traces=False,
                                      workers=workers, **esc_kw)
    else:
        esc_res = run_esc_eval(surfaces=_ESC_SURFACES, controllers=_ESC_RULE_BASED, seeds=esc_seeds,
                               keep_traces=False, workers=workers, **esc_kw)
    names = {t: {g: [Path(f).name for f in fs] for g, fs in d.items()} for t, d in pol.items()}
    return {"abs": abs_res, "esc": esc_res, "policies": names, "table": build_comparison(abs_res, esc_res, pol)}
