"""Learned ABS policies against the rule-based ABS: stopping distance over the physical bound.

The cases and the episode code are :func:`tirenet.bench.abs_eval.run_abs_eval`'s (one stop
from 100 km/h per surface and jump-mu road, jump at 15 m, default 1500 kg nominal car; these
speed, mass and jump distance are held out of the shipped policies' training ranges), with
its defaults: the report seeds, a population plant per seed, the car's sensors and
the speed observer (the shipped policies were trained on the ideal sensors, the noisy true
speed and the nominal plant: this is a test off their training distribution;
``env_options={"sensors": "ideal", "speed_signal": "noisy_truth"}`` and ``plants="exact"``
give their training conditions). ``bound_m`` per case is the first seed's (each seed drives
its own plant; the ratios are to each plant's own bound).
Controllers: Bosch-style, the friction-aware rule-based ABS with the oracle friction,
the learned friction-unaware policies (``friction_info`` none) and the learned
friction-aware ones (oracle), each through :class:`tirenet.control.learned.LearnedABS`
(ONNX Runtime, no SB3/torch). A learned controller is reported as mean +- std over its
checkpoints (one per training seed; each checkpoint's value is its mean over the
seeds); a rule-based one as mean +- std over the seeds (report seeds, each driving its
own population plant).

Targets checked: learned aware within 2 % of the friction-aware rule-based ABS
on every case, and shorter than Bosch-style on every jump-mu case.

Estimated friction (``aware_estimated``): learned friction-aware policies trained on the estimated
friction (``friction_info`` estimated, features ``abs_slip_est_v1``) against the rule-based
friction-aware ABS on the same estimated friction (``friction_aware/estimated``, the
bench's friction-aware controller) and Bosch; targets: median ratio over the plants (all rows of
the group: seeds x checkpoints) <= 1.05 on every uniform case, mean within 2 % of the
rule-based ABS on estimated friction, shorter than Bosch on every jump. ``oracle=False``
leaves out the oracle reference (``friction_aware/oracle``) when no oracle policy is given.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tirenet.bench.abs_eval import V0_KMH, plot_abs, run_abs_eval  # noqa: E402
from tirenet.bench.figures import readable, save_figure, widen_for_xticklabels  # noqa: E402
from tirenet.control.learned import LearnedABS, OnnxPolicy  # noqa: E402
from tirenet.errors import InputError  # noqa: E402

__all__ = ["run_policy_eval", "format_policy_eval", "plot_policy_eval", "GROUPS"]

GROUPS = ("bosch", "friction_aware/oracle", "learned_unaware", "learned_aware", "friction_aware/estimated",
          "learned_aware_estimated")
_TARGET_MEDIAN = 1.05
_TOL = 0.02


def _group(r: dict) -> tuple[str, str | None]:
    """(group, checkpoint) of a row of run_abs_eval."""
    c = r["controller"]
    if c.startswith("learned_"):
        g, _, ck = c.partition("@")
        return g, ck
    return (c if r["friction_info"] is None else f"{c}/{r['friction_info']}"), None


def _mean_std(vals: Sequence[float]) -> tuple[float, float, int]:
    v = np.asarray(vals, dtype=float)
    if v.size == 0:
        return float("nan"), float("nan"), 0
    return float(np.mean(v)), float(np.std(v, ddof=1)) if v.size > 1 else 0.0, int(v.size)


_POLICIES: dict[str, Any] = {}
"""ONNX policies loaded in this process, by folder (a worker loads each once)."""


class LearnedABSFactory:
    """``factory(env) -> LearnedABS`` of one checkpoint folder, picklable (the folder only), so
    that :func:`run_abs_eval` can run the learned groups on the sweep engine's workers."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = str(folder)

    def __call__(self, env: Any) -> LearnedABS:
        if self.folder not in _POLICIES:
            _POLICIES[self.folder] = OnnxPolicy(self.folder)
        return LearnedABS(_POLICIES[self.folder], env)


def run_policy_eval(aware: Sequence[str | Path] = (), unaware: Sequence[str | Path] = (),
                    seeds: Sequence[int] | None = None, *, aware_estimated: Sequence[str | Path] = (),
                    oracle: bool = True, estimated: bool = False, **abs_eval_kw: Any) -> dict[str, Any]:
    """Evaluate learned ABS checkpoints next to the rule-based controllers.

    Parameters
    ----------
    aware, unaware : checkpoint folders (one per training seed) of friction-aware
        (oracle) and friction-unaware (none) policies.
    aware_estimated : checkpoint folders of friction-aware policies on the estimated
        friction; adds the rule-based ``friction_aware/estimated``.
    oracle : run the rule-based ABS on the oracle friction too (a labelled reference;
        always when ``aware`` is given).
    estimated : run the rule-based ABS on the estimated friction (always when
        ``aware_estimated`` is given).
    seeds : seeds of every case (sensor noise and plant; default the 20 report seeds).
    abs_eval_kw : passed to :func:`run_abs_eval` (``surfaces``, ``jumps``, ``env_options``,
        ``plants``, ``workers``); the speed is 100 km/h unless ``speeds_kmh`` is given.

    Returns
    -------
    dict
        ``run_abs_eval``'s result (``cases`` rows, ``traces``) plus ``summary``:
        ``{case: {group: {"ratio_mean", "ratio_std", "distance_mean", "distance_std",
        "n", "stopped"}}}``, ``checkpoints`` ``{group: [names]}``, ``bound_m`` per case and
        ``targets`` (per case and overall).
    """
    extra: dict[str, tuple[str, Any]] = {}
    names: dict[str, list[str]] = {"learned_unaware": [], "learned_aware": [], "learned_aware_estimated": []}
    for group, mode, folders in (("learned_unaware", "none", unaware), ("learned_aware", "oracle", aware),
                                 ("learned_aware_estimated", "estimated", aware_estimated)):
        for folder in folders:
            pol = OnnxPolicy(folder)
            if pol.friction_info != mode:
                raise InputError(f"{folder}: a {pol.friction_info!r} policy given as {group} ({mode!r})")
            label = f"{group}@{Path(folder).name}"
            if label in extra:
                raise InputError(f"checkpoint {Path(folder).name!r} given twice")
            _POLICIES.setdefault(str(folder), pol)
            extra[label] = (mode, LearnedABSFactory(folder))
            names[group].append(Path(folder).name)
    abs_eval_kw.setdefault("speeds_kmh", (V0_KMH,))
    modes = (("estimated",) if aware_estimated or estimated else ()) + (("oracle",) if oracle or aware else ())
    if not modes and not unaware:
        raise InputError("run_policy_eval: no policies given and the oracle reference left out")
    res = run_abs_eval(controllers=("bosch", "friction_aware") if modes else ("bosch",), friction_info=modes,
                       seeds=None if seeds is None else tuple(seeds),
                       include_locked=False, extra_controllers=extra, **abs_eval_kw)
    rows = res["cases"]
    cases = list(dict.fromkeys(r["case"] for r in rows))
    summary: dict[str, dict[str, dict[str, float]]] = {}
    bounds = {}
    for case in cases:
        cr = [r for r in rows if r["case"] == case]
        bounds[case] = cr[0]["bound_m"]
        summary[case] = {}
        for g in GROUPS:
            gr = [r for r in cr if _group(r)[0] == g]
            if not gr:
                continue
            if g.startswith("learned_"):     # per checkpoint: mean over noise seeds
                cks = list(dict.fromkeys(_group(r)[1] for r in gr))
                ratio = [float(np.mean([r["ratio"] for r in gr if _group(r)[1] == ck])) for ck in cks]
                dist = [float(np.mean([r["stopping_distance_m"] for r in gr if _group(r)[1] == ck])) for ck in cks]
            else:
                ratio = [r["ratio"] for r in gr]
                dist = [r["stopping_distance_m"] for r in gr]
            rm, rs, n = _mean_std(ratio)
            dm, ds, _ = _mean_std(dist)
            summary[case][g] = {"ratio_mean": rm, "ratio_std": rs, "distance_mean": dm, "distance_std": ds,
                                "ratio_median": float(np.median([r["ratio"] for r in gr])),
                                "ratio_worst": float(np.max([r["ratio"] for r in gr])),
                                "n": n, "stopped": float(np.mean([r["stopped"] for r in gr])),
                                "locked_time_s": float(np.mean([r["locked_time_s"] for r in gr]))}
    targets = {}
    for case, s in summary.items():
        la, fa, bo = s.get("learned_aware"), s.get("friction_aware/oracle"), s.get("bosch")
        t: dict[str, Any] = {}
        if la and fa:
            t["within_2pct_of_friction_aware"] = bool(la["ratio_mean"] <= fa["ratio_mean"] * (1 + _TOL))
            t["gap_to_friction_aware_pct"] = 100.0 * (la["ratio_mean"] / fa["ratio_mean"] - 1.0)
        if la and bo and "->" in case:
            n_short, n_runs = _shorter_runs(rows, case, "learned_aware")   # per run, as below
            t["shorter_than_bosch"] = n_runs > 0 and n_short == n_runs
            t["shorter_than_bosch_runs"] = f"{n_short}/{n_runs}"
            t["vs_bosch_pct"] = 100.0 * (bo["distance_mean"] - la["distance_mean"]) / bo["distance_mean"]
        le, fe = s.get("learned_aware_estimated"), s.get("friction_aware/estimated")
        if le and "->" not in case:
            t["est_median_le_1_05"] = bool(le["ratio_median"] <= _TARGET_MEDIAN)
        if le and fe:
            t["est_within_2pct_of_friction_aware_estimated"] = bool(le["ratio_mean"] <= fe["ratio_mean"] * (1 + _TOL))
            t["est_gap_to_friction_aware_estimated_pct"] = 100.0 * (le["ratio_mean"] / fe["ratio_mean"] - 1.0)
        if le and bo and "->" in case:
            # per checkpoint and per plant (seed): every learned stop shorter than Bosch's on
            # the same seed, not a mean pooled over the checkpoints
            n_short, n_runs = _shorter_runs(rows, case, "learned_aware_estimated")
            t["est_shorter_than_bosch"] = n_runs > 0 and n_short == n_runs
            t["est_shorter_than_bosch_runs"] = f"{n_short}/{n_runs}"
            t["est_vs_bosch_pct"] = 100.0 * (bo["distance_mean"] - le["distance_mean"]) / bo["distance_mean"]
        targets[case] = t
    flags = [(k, v) for t in targets.values() for k, v in t.items() if isinstance(v, bool)]
    overall = {k: all(v for kk, v in flags if kk == k) for k in dict.fromkeys(k for k, _ in flags)}
    res.update(summary=summary, checkpoints=names, bound_m=bounds, seeds=res["seeds"],
               targets={"cases": targets, "all": overall})
    return res


def _shorter_runs(rows: list[dict], case: str, group: str) -> tuple[int, int]:
    """(runs of ``group`` shorter than Bosch on the same seed, runs compared) in ``case``:
    every checkpoint's every seed is one run."""
    cr = [r for r in rows if r["case"] == case]
    bos = {r["seed"]: r["stopping_distance_m"] for r in cr if _group(r)[0] == "bosch"}
    pairs = [(r["stopping_distance_m"], bos[r["seed"]]) for r in cr
             if _group(r)[0] == group and r["seed"] in bos]
    return sum(1 for d, b in pairs if d < b), len(pairs)


def _cell(s: dict | None, digits: int = 3) -> str:
    if s is None:
        return ""
    if not math.isfinite(s["ratio_mean"]):
        return f"no stop ({s['stopped']:.0%} stopped)"
    return f"{s['ratio_mean']:.{digits}f} ± {s['ratio_std']:.{digits}f}"


def format_policy_eval(res: dict) -> str:
    """Markdown: ratio to the bound (mean ± std) per case and controller, then the targets."""
    summ = res["summary"]
    groups = [g for g in GROUPS if any(g in s for s in summ.values())]
    ck = res.get("checkpoints", {})
    head = []
    for g in groups:
        n = len(ck.get(g, [])) if g.startswith("learned_") else len(res.get("seeds", []))
        head.append(f"{g} (n={n})")
    speeds = "/".join(f"{v:.0f}" for v in res.get("speeds_kmh", [res["v0_kmh"]]))
    out = [f"Stopping distance / physical bound, uniform roads at {speeds} km/h, jumps at {res['v0_kmh']:.0f} km/h "
           f"(jump at {res['jump_at_m']:.0f} m); "
           "learned: mean ± std over training seeds (checkpoints); rule-based: over the seeds (report "
           "seeds, each driving its own population plant)", ""]
    out.append("| case | bound [m] | " + " | ".join(head) + " |")
    out.append("|---|---|" + "---|" * len(groups))
    for case, s in summ.items():
        out.append(f"| {case} | {res['bound_m'][case]:.1f} | " + " | ".join(_cell(s.get(g)) for g in groups) + " |")
    tg = res["targets"]["cases"]
    if any("est_gap_to_friction_aware_estimated_pct" in t or "est_median_le_1_05" in t for t in tg.values()):
        out += ["", "Targets (learned aware on estimated friction): median ratio over plants x checkpoints "
                "<= 1.05 on every uniform case; mean at most 2 % longer than the rule-based friction-aware ABS "
                "on the same estimated friction; jump-mu shorter than Bosch on every run (checkpoint x plant)", ""]
        out.append("| case | learned est. median (worst) | median <= 1.05 | gap to friction-aware/estimated [%] "
                   "| within 2 % | vs Bosch [% shorter] | shorter than Bosch |")
        out.append("|---|---|---|---|---|---|---|")

        def yn(t: dict, k: str) -> str:
            return "" if k not in t else ("yes" if t[k] else "NO")

        def runs(t: dict) -> str:
            return f" ({t['est_shorter_than_bosch_runs']} runs)" if "est_shorter_than_bosch_runs" in t else ""
        for case, t in tg.items():
            le = summ[case].get("learned_aware_estimated")
            med = "" if le is None else f"{le['ratio_median']:.3f} ({le['ratio_worst']:.3f})"
            gap, vb = t.get("est_gap_to_friction_aware_estimated_pct"), t.get("est_vs_bosch_pct")
            out.append(f"| {case} | {med} | {yn(t, 'est_median_le_1_05')} | {'' if gap is None else f'{gap:+.1f}'} | "
                       f"{yn(t, 'est_within_2pct_of_friction_aware_estimated')} | "
                       f"{'' if vb is None else f'{vb:+.1f}'} | {yn(t, 'est_shorter_than_bosch')}"
                       f"{runs(t)} |")
    if any(k in t for t in tg.values() for k in ("gap_to_friction_aware_pct", "vs_bosch_pct")):
        out += ["", "Targets (learned aware): at most 2 % longer than the friction-aware rule-based ABS ('within 2 %'; "
                "shorter counts as within); jump-mu shorter than Bosch", ""]
        out.append("| case | gap to friction-aware [%] | within 2 % | vs Bosch [% shorter] | shorter than Bosch |")
        out.append("|---|---|---|---|---|")
        for case, t in tg.items():
            gap = t.get("gap_to_friction_aware_pct")
            vb = t.get("vs_bosch_pct")
            within = ('' if 'within_2pct_of_friction_aware' not in t
                      else ('yes' if t['within_2pct_of_friction_aware'] else 'NO'))
            out.append(f"| {case} | {'' if gap is None else f'{gap:+.1f}'} | "
                       f"{within} | "
                       f"{'' if vb is None else f'{vb:+.1f}'} | "
                       f"{'' if 'shorter_than_bosch' not in t else ('yes' if t['shorter_than_bosch'] else 'NO')}"
                       f"{' (' + t['shorter_than_bosch_runs'] + ' runs)' if 'shorter_than_bosch_runs' in t else ''} |")
    if res["targets"]["all"]:
        words = {"within_2pct_of_friction_aware": "learned aware at most 2 % longer than the rule-based "
                 "friction-aware ABS on every case",
                 "shorter_than_bosch": "learned aware shorter than Bosch on every jump case, "
                 "every checkpoint and plant",
                 "est_median_le_1_05": "learned aware (estimated) median <= 1.05 on every uniform case",
                 "est_within_2pct_of_friction_aware_estimated": "learned aware (estimated) at most 2 % longer "
                 "than the rule-based friction-aware ABS (estimated) on every case",
                 "est_shorter_than_bosch": "learned aware (estimated) shorter than Bosch on every jump case, "
                 "every checkpoint and plant"}
        out += ["", "All met: " + "; ".join(f"{words.get(k, k.replace('_', ' '))}: {'yes' if v else 'NO'}"
                                            for k, v in res["targets"]["all"].items())]
    return "\n".join(out) + "\n"


def plot_policy_eval(res: dict, out_dir: Path | str) -> list[Path]:
    """Bar chart of the ratio to the bound (error bars: std) per case and controller group,
    and the slip/speed traces of :func:`~tirenet.bench.abs_eval.plot_abs` as
    ``abs_policy_traces.png`` (its bar chart is not drawn)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summ = res["summary"]
    cases = list(summ)
    groups = [g for g in GROUPS if any(g in s for s in summ.values())]
    fig, ax = plt.subplots(figsize=(max(12.0, 1.1 * len(cases)), 4.8))   # every case label readable
    w = 0.8 / max(len(groups), 1)
    x = np.arange(len(cases))
    lo, hi = [1.0], [1.1]
    for j, g in enumerate(groups):
        m = np.array([summ[c].get(g, {}).get("ratio_mean", np.nan) for c in cases], dtype=float)
        s = np.nan_to_num(np.array([summ[c].get(g, {}).get("ratio_std", 0.0) for c in cases], dtype=float))
        ax.bar(x + j * w, m, w, yerr=s, capsize=2, label=readable(g))
        ok = np.isfinite(m)
        lo += list(m[ok] - s[ok])
        hi += list(m[ok] + s[ok])
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(x + 0.4 - w / 2)
    ax.set_xticklabels([readable(c).replace(" -> ", "\n-> ").replace(" at ", "\nat ") for c in cases], fontsize=8)
    ax.set_ylabel("stopping distance / physical bound [-]")
    # the whole error bar in view: from below the lowest mean - std to above the highest mean + std
    span = max(hi) - min(lo)
    ax.set_ylim(min(0.95, min(lo) - 0.05 * span), max(hi) + 0.05 * span)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"ABS-v0, uniform at {'/'.join(f'{v:.0f}' for v in res.get('speeds_kmh', [res['v0_kmh']]))} km/h, "
                 f"jumps at {res['v0_kmh']:.0f} km/h: learned vs rule-based (error bars: std)")
    widen_for_xticklabels(fig, ax, dpi=120)      # the full run's 17 cases beside the legend
    paths = [save_figure(fig, out_dir / "abs_policy_ratio.png", dpi=120)]
    paths += plot_abs(res, out_dir, traces_name="abs_policy_traces.png", bars_name=None)
    return paths
