"""Collision-mitigation braking: knowing the friction against assuming it (``tirenet eval cmbs``).

The paper's scenario (section 8): host and lead at 27.8 m/s, 50 m apart, the
lead brakes at its friction limit, the host's driver is unaware; on mu = 0.25
a CMBS that assumes mu = 0.8 hit the lead at 14.5 m/s, one that knew mu at
9.5 m/s (a 34 % reduction). Here the same scenario runs in
``tirenet/CMBS-v0`` with tirenet's CMBS logic (:mod:`tirenet.control.cmbs`)
on the paper's mu and on catalogue surfaces, with friction information
``none`` (assumed 0.8), ``oracle`` and ``estimated`` (the host's intelligent
tire: the shipped CNN and the fusion on the simulated inner-liner signal of the
cruise before the event; see :class:`envs.cmbs.CMBSEnv`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from tirenet.bench.envs import make_env  # noqa: E402
from tirenet.bench.results import Progress, ticks  # noqa: E402
from tirenet.control.cmbs import CMBSController  # noqa: E402
from tirenet.friction_info import FRICTION_MODES  # noqa: E402
from tirenet.vehicle.plants import Plant  # noqa: E402

__all__ = ["PAPER_CMBS", "run_cmbs_eval", "format_cmbs", "plot_cmbs", "run_cmbs_population",
           "format_cmbs_population", "CUT_TARGET", "AVOID_SHARE_TARGET"]

PAPER_CMBS = {"mu_road": 0.25, "assumed_v_rel_mps": 14.5, "known_v_rel_mps": 9.5}
"""The paper's figures (section 8): impact relative speeds on mu = 0.25."""

SCENARIOS = (("paper mu = 0.25", {"mu_road": PAPER_CMBS["mu_road"]}),
             ("dry_asphalt", {"surface": "dry_asphalt"}),
             ("wet_asphalt", {"surface": "wet_asphalt"}),
             ("packed_snow", {"surface": "packed_snow"}),
             ("ice", {"surface": "ice"}))


def run_cmbs_eval(seed: int = 0, classifier: str | Path | None = None,
                  progress: Progress | None = None) -> dict:
    """Every scenario x friction mode; returns a JSON-ready dict (traces for the paper case).

    ``progress``: wraps an iterable over the runs (``tqdm``), advanced as each one finishes.

    ``classifier``: the surface-CNN checkpoint folder of the "estimated" mode (default:
    CMBS-v0's, :data:`tirenet.checkpoint.DEFAULT_SURFACE_CNN`).
    """
    rows = []
    traces = {}
    tick = ticks(progress, len(SCENARIOS) * len(FRICTION_MODES))
    for name, cfg in SCENARIOS:
        for mode in FRICTION_MODES:
            extra = {"classifier": str(classifier)} if classifier and mode == "estimated" else {}
            env = make_env("CMBS", config={**cfg, "friction_info": mode, **extra})
            info = env.run_controller(CMBSController(), seed=seed)
            trace = info.pop("trace")
            if name.startswith("paper"):
                traces[mode] = trace
            rows.append({"scenario": name, "friction_info": mode, **info})
            tick()
    paper = {r["friction_info"]: r for r in rows if r["scenario"].startswith("paper")}
    v_none = paper["none"]["v_rel_impact_mps"] or 0.0
    v_or = paper["oracle"]["v_rel_impact_mps"] or 0.0
    reduction = 1.0 - v_or / v_none if v_none > 0 else None
    v_est = paper["estimated"]["v_rel_impact_mps"] or 0.0
    reduction_est = 1.0 - v_est / v_none if v_none > 0 else None
    return {
        "rows": rows,
        "paper": PAPER_CMBS,
        "paper_reduction": 1.0 - PAPER_CMBS["known_v_rel_mps"] / PAPER_CMBS["assumed_v_rel_mps"],
        "reduction": reduction,
        "reduction_estimated": reduction_est,
        "traces": traces,
        "classifier": str(classifier) if classifier else None,
    }


def format_cmbs(res: dict) -> str:
    """Markdown table of :func:`run_cmbs_eval`."""
    def mu_txt(r):
        a, b = r.get("mu_given_start", r["mu_given"]), r["mu_given"]
        return f"{b:.2f}" if abs(a - b) < 0.005 else f"{a:.2f} -> {b:.2f}"

    lines = ["| scenario | mu road | friction info (mu given: start -> end) | surface estimated | collision | "
             "impact rel. speed | impact time | min gap |",
             "|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        v = "-" if r["v_rel_impact_mps"] is None else f"{r['v_rel_impact_mps']:.1f} m/s"
        t = "-" if r["t_impact_s"] is None else f"{r['t_impact_s']:.2f} s"
        lines.append(f"| {r['scenario']} | {r['mu_road']:.2f} | {r['friction_info']} ({mu_txt(r)}) | "
                     f"{r.get('surface_estimated') or '-'} | "
                     f"{'yes' if r['collision'] else 'no'} | {v} | {t} | {r['min_gap_m']:.1f} m |")
    def said(red):
        if red is None:
            return "n/a"
        return "collision avoided" if red >= 1.0 else f"{100 * red:.0f} %"

    lines.append("")
    lines.append(
        f"Paper scenario: impact speed reduction by knowing mu: {said(res['reduction'])}; "
        f"with the intelligent tire's estimate: {said(res.get('reduction_estimated'))} "
        f"(paper: {PAPER_CMBS['assumed_v_rel_mps']} -> {PAPER_CMBS['known_v_rel_mps']} m/s, "
        f"{100 * res['paper_reduction']:.0f} %)."
    )
    if res.get("classifier"):
        lines.append(f"Estimated friction from the surface classifier `{res['classifier']}`.")
    return "\n".join(lines)


def plot_cmbs(res: dict, path: Path) -> Path:
    """Gap and speeds before impact in the paper scenario, assumed vs known mu."""
    from tirenet.bench.figures import save_figure

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    labels = {"none": "assumed mu = 0.8", "oracle": "known mu", "estimated": "estimated mu (intelligent tire)"}
    for mode, color in (("none", "C3"), ("oracle", "C0"), ("estimated", "C2")):
        if mode not in res["traces"]:
            continue
        tr = res["traces"][mode]
        label = labels[mode]
        axes[0].plot(tr["t_s"], tr["gap_m"], color=color, label=label)
        axes[1].plot(tr["t_s"], tr["host_speed_mps"], color=color, label=f"host, {label}")
        if mode == "none":
            axes[1].plot(tr["t_s"], tr["lead_speed_mps"], color="k", ls="--", label="lead")
    axes[0].axhline(0, color="k", lw=0.8)
    axes[0].set(xlabel="time [s]", ylabel="gap to the lead car [m]",
                title="gap to the lead (road mu = 0.25)")
    axes[1].set(xlabel="time [s]", ylabel="speed [m/s]", title="host and lead speeds")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


PAPER_SCENARIO = {"mu_road": PAPER_CMBS["mu_road"]}
"""The paper's scenario (section 8) as CMBS-v0 config."""

CUT_TARGET = 0.34
"""Target: the impact-speed cut of estimated friction against ``none`` (the paper's 34 %,
[SinghTaheri2015] section 8)."""

AVOID_SHARE_TARGET = 0.90
"""Target (the project's specification): a seed succeeds with a cut >= :data:`CUT_TARGET` or no collision; the target is
met when at least this share of the seeds succeeds."""


def _cut(v_none: float | None, v_mode: float | None) -> float:
    """Impact-speed cut against ``none`` [-] (1: collision avoided; 0 when ``none`` did not
    collide and the mode did not either)."""
    vn = v_none or 0.0
    vm = v_mode or 0.0
    if vn <= 0.0:
        return 0.0 if vm <= 0.0 else -math.inf
    return 1.0 - vm / vn


def _population_seed(args: tuple) -> dict[str, dict]:
    """Every friction mode of one seed and plant (a task of :func:`run_cmbs_population`)."""
    s, p, modes, classifier, road_grade, config = args
    per: dict[str, dict] = {}
    for mode in modes:
        extra = {"classifier": str(classifier)} if classifier and mode == "estimated" else {}
        env = make_env("CMBS", config={**PAPER_SCENARIO, **(config or {}), "friction_info": mode,
                                       "plant": p, "host_sensors": "production",
                                       "road_grade": road_grade, **extra})
        info = env.run_controller(CMBSController(), seed=s)
        info.pop("trace")
        per[mode] = info
    return per


def run_cmbs_population(seeds: Sequence[int] | None = None, *, plant: str | Plant = "population",
                        modes: Sequence[str] = ("none", "oracle", "estimated"),
                        classifier: str | Path | None = None, road_grade: float | str = "random",
                        config: dict | None = None, workers: int = 1) -> dict:
    """The paper scenario on report seeds with population plants.

    Every seed drives its plant (:func:`tirenet.vehicle.plants.plant_for_seed`, or the
    given ``plant`` for all) in every mode with the same seed, the host's production
    sensors in every mode (``host_sensors="production"``) and a random road grade
    (+/-4 %); the cut is ``1 - v_impact(mode) / v_impact(none)`` of the same seed and plant.

    Parameters
    ----------
    seeds : sequence of int, optional
        Default: :data:`tirenet.seeds.REPORT_SEEDS` (checked); any other seeds are taken as
        given (tuning runs).
    plant : "population", "nominal" or Plant
        The plants: drawn per seed, the exact model (a labelled comparison), or one plant.
    modes : sequence of str
        Friction modes (``none`` is always run: the cut refers to it).
    classifier : path, optional
        Surface-CNN checkpoint of the estimated mode.
    road_grade : float or "random"
    config : dict, optional
        More CMBS-v0 config.
    workers : int
        Parallel workers of the sweep engine (:func:`tirenet.parallel.map_cases`, one
        task per seed; 1: serial in this process; identical results).

    Returns
    -------
    dict
        ``rows`` (per seed and mode), ``summary`` per mode (cut: :func:`summarize` with
        ``worse="low"``, collision share), ``targets``, ``runtime_s``.
    """
    import time

    from tirenet.bench.stats import summarize
    from tirenet.seeds import REPORT_SEEDS, check_report_seeds
    from tirenet.vehicle.plants import bench_plant

    seeds = check_report_seeds(REPORT_SEEDS) if seeds is None else tuple(int(s) for s in seeds)
    modes = tuple(dict.fromkeys(("none",) + tuple(modes)))
    from tirenet.parallel import check_workers, map_cases

    t0 = time.perf_counter()
    rows = []
    runs = [(s, bench_plant(plant, s), modes, classifier, road_grade, config) for s in seeds]
    for (s, p, *_), per in zip(runs, map_cases(_population_seed, runs, workers=check_workers(workers))):
        for mode, info in per.items():
            rows.append({"seed": s, "plant": p.label, "friction_info": mode,
                         "collision": bool(info["collision"]),
                         "v_rel_impact_mps": info["v_rel_impact_mps"],
                         "cut": _cut(per["none"]["v_rel_impact_mps"], info["v_rel_impact_mps"]),
                         "mu_host": info["mu_host"], "road_grade": info["road_grade"],
                         "mu_given_start": info["mu_given_start"], "mu_given_end": info["mu_given"],
                         "min_gap_m": info["min_gap_m"],
                         "surface_estimated": info.get("surface_estimated")})
    summary: dict[str, dict[str, Any]] = {}
    for mode in modes:
        rs = [r for r in rows if r["friction_info"] == mode]
        cuts = [max(r["cut"], -10.0) for r in rs]
        summary[mode] = {"cut": summarize(cuts, worse="low"),
                         "avoided_share": float(np.mean([not r["collision"] for r in rs])),
                         "success_share": float(np.mean([(not r["collision"]) or r["cut"] >= CUT_TARGET
                                                         for r in rs])),
                         "v_rel_impact": summarize([r["v_rel_impact_mps"] or 0.0 for r in rs])}
    est = summary.get("estimated")
    met = None if est is None else bool(est["success_share"] >= AVOID_SHARE_TARGET)
    return {"rows": rows, "summary": summary, "seeds": list(seeds),
            "plant": plant if isinstance(plant, str) else plant.describe(),
            "road_grade": road_grade,
            "targets": {"cut": CUT_TARGET, "avoided_share": AVOID_SHARE_TARGET},
            "target_met": met, "runtime_s": time.perf_counter() - t0}


def format_cmbs_population(res: dict) -> str:
    """Markdown tables of :func:`run_cmbs_population`."""
    from tirenet.bench.stats import format_summary

    lines = ["| friction info | impact-speed cut vs none: median [90 % CI] (worst) | "
             "no collision | cut >= 34 % or no collision | impact rel. speed [m/s]: median (worst) |",
             "|---|---|---|---|---|"]
    for mode, s in res["summary"].items():
        v = s["v_rel_impact"]
        lines.append(f"| {mode} | {format_summary(s['cut'], '.2f')} | {100 * s['avoided_share']:.0f} % | "
                     f"{100 * s['success_share']:.0f} % | {v['median']:.1f} ({v['worst']:.1f}) |")
    lines.append("")
    lines.append("| seed | plant tire | mu host | grade | " + " | ".join(
        f"{m}: v_impact, cut" for m in res["summary"]) + " | estimated mu: start -> end |")
    lines.append("|" + "---|" * (4 + len(res["summary"]) + 1))
    by_seed: dict[int, dict[str, dict]] = {}
    for r in res["rows"]:
        by_seed.setdefault(r["seed"], {})[r["friction_info"]] = r
    for s, per in by_seed.items():
        n = per["none"]
        cells = []
        for m in res["summary"]:
            r = per[m]
            v = "none" if r["v_rel_impact_mps"] is None else f"{r['v_rel_impact_mps']:.1f}"
            cells.append(f"{v}, {100 * r['cut']:.0f} %")
        e = per.get("estimated")
        mu_txt = "-" if e is None else f"{e['mu_given_start']:.2f} -> {e['mu_given_end']:.2f}"
        lines.append(f"| {s} | {n['plant']} | {n['mu_host']:.3f} | {100 * n['road_grade']:+.1f} % | "
                     + " | ".join(cells) + f" | {mu_txt} |")
    lines.append("")
    t = res["targets"]
    if res["target_met"] is not None:
        est = res["summary"]["estimated"]
        lines.append(f"Target: estimated friction cuts the impact speed by >= "
                     f"{100 * t['cut']:.0f} % against none, or avoids the collision, on >= "
                     f"{100 * t['avoided_share']:.0f} % of the seeds: "
                     f"{'met' if res['target_met'] else 'missed'} ({100 * est['success_share']:.0f} %; "
                     f"median cut {100 * est['cut']['median']:.0f} %, worst "
                     f"{100 * est['cut']['worst']:.0f} %, no collision on "
                     f"{100 * est['avoided_share']:.0f} %). "
                     f"{len(res['seeds'])} seeds, {res['runtime_s']:.0f} s.")
    return "\n".join(lines)
