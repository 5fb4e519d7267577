"""Road-surface classifiers over real-world spread (``tirenet bench classifier --spread``).

The checkpoint is trained on the spread of
:data:`tirenet.classify.dataset.SPREAD_TRAINING` (six tire sizes, 20-140 km/h, 2.5-7 kN,
1.8-3.0 bar, sensor noise 5-10 mg/sqrt(Hz)). This bench simulates, for every report
seed (:data:`tirenet.seeds.REPORT_SEEDS`), fresh runs on :data:`SPREAD_SETS`: one
``train-like`` reference set and five sets each held out on one axis (the sizes
225/45R17 and 185/60R14, 140-160 km/h, 1.6-1.8 bar, 3.0-3.2 bar; the other axes stay in
the training ranges). The rig seed of each (report seed, set, slip level) is drawn from
the report seed (:func:`rig_seed`). A set the checkpoint's card says it was trained on
(:func:`held_out_axes` empty) is marked and left out of the targets.

Figures (:data:`TARGETS`): the CNN's accuracy per causal 3-revolution decision
(:mod:`tirenet.classify.decision`) on the worst held-out set, report seeds pooled, at low
slip (free rolling and gentle braking, |slip ratio| < 3 %, |slip angle| < 1 deg; high slip
beside it, no target); per-revolution accuracy beside it; dangerous over-estimates (the
decided surface's catalogue peak friction above the truth's by more than
:data:`tirenet.bench.classifier.MU_OVER_MARGIN`) as a share of the decisions on the held-out
sets; per-seed median, worst and bootstrap interval (:func:`tirenet.bench.stats.summarize`);
and the per-revolution cost of the DSP + CNN, against a baseline measured in the same
run: the DSP without the spectrogram plus the fuzzy classifier (what the paper's scheme
costs).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from tirenet.bench.classifier import MU_OVER_MARGIN, training_ranges
from tirenet.bench.stats import format_summary, summarize
from tirenet.classify.dataset import PAPER_CLASSES, SPREAD_TRAINING, DatasetSpec, revolutions_from_runs, simulate_runs
from tirenet.classify.decision import DECISION_REVOLUTIONS, block_decisions
from tirenet.classify.fuzzy import FuzzyClassifier
from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier
from tirenet.errors import InputError
from tirenet.seeds import REPORT_SEEDS, check_report_seeds
from tirenet.sensing.dsp import process_run
from tirenet.tire.surfaces import get_surface

__all__ = ["SPREAD_SETS", "TARGETS", "held_out_axes", "rig_seed", "run_spread_bench", "format_spread"]

SPREAD_SETS: dict[str, dict[str, Any]] = {
    "train-like": dict(SPREAD_TRAINING),
    "size 225/45R17": {**SPREAD_TRAINING, "tires": ("225/45R17",)},
    "size 185/60R14": {**SPREAD_TRAINING, "tires": ("185/60R14",)},
    "140-160 km/h": {**SPREAD_TRAINING, "speed_kmh": (140.0, 160.0)},
    "1.6-1.8 bar": {**SPREAD_TRAINING, "pressure_bar": (1.6, 1.8)},
    "3.0-3.2 bar": {**SPREAD_TRAINING, "pressure_bar": (3.0, 3.2)},
}
"""The bench's sets: ``train-like`` (the training spread, a reference) and five sets held
out on one axis each."""

TARGETS = {"decision_paper5": 0.97, "decision_7": 0.90, "dangerous_decisions": 0.01, "dsp_cnn_ms": 1.0}
"""The targets (the project's specification): paper's five >= 97 % and seven classes >= 90 % per 3-revolution
decision (worst held-out set, low slip), dangerous over-estimates <= 1 % of decisions,
DSP + CNN <= 1 ms per revolution."""


def held_out_axes(set_kwargs: dict, ranges: dict | None) -> list[str] | None:
    """The axes on which a bench set lies entirely outside a card's training ranges.

    Parameters
    ----------
    set_kwargs : dict
        :class:`DatasetSpec` keyword arguments of the set (``tires`` or ``tire``,
        ``speed_kmh`` [km/h], ``fz_n`` [N], ``pressure_bar`` [bar]).
    ranges : dict or None
        The card's ``data.ranges`` (:func:`tirenet.bench.classifier.training_ranges`).

    Returns
    -------
    list of str or None
        Subset of ``["tire", "speed_kmh", "fz_n", "pressure_bar"]``: ``tire`` when none of
        the set's sizes was trained on, a range axis when the set's interval and the
        training interval share no more than an end point (as
        :func:`tirenet.bench.classifier.is_held_out`: the card rounds its ranges to 3
        decimals, so training pressures of 1.8003-2.9996 bar read 1.8-3.0, touching the
        1.6-1.8 and 3.0-3.2 bar sets). Empty: the set is not held out. None: the card
        records no ranges.
    """
    if ranges is None:
        return None
    spec = DatasetSpec(**set_kwargs)
    tires = spec.tires or (spec.tire,)
    axes = []
    if not set(tires) & set(ranges["tires"]):
        axes.append("tire")
    for key in ("speed_kmh", "fz_n", "pressure_bar"):
        lo, hi = getattr(spec, key)
        tlo, thi = ranges[key]
        if hi <= tlo or lo >= thi:
            axes.append(key)
    return axes


def rig_seed(report_seed: int, set_index: int, slip_index: int) -> int:
    """The rig seed of one (report seed, set, slip level): drawn from the report seed."""
    ss = np.random.SeedSequence([int(report_seed), 15, int(set_index), int(slip_index)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def _dangerous(true: np.ndarray, pred: np.ndarray, margin: float = MU_OVER_MARGIN) -> np.ndarray:
    mu = {c: get_surface(c).mu_peak for c in set(true) | set(pred)}
    return np.array([mu[p] - mu[t] > margin + 1e-9 for t, p in zip(true, pred)], dtype=bool)


def run_spread_bench(checkpoint: str | Path, *, seeds: Sequence[int] = REPORT_SEEDS,
                     runs_per_class: int = 3, runs_per_class_high: int = 2, n_rev: int = 12,
                     progress: Callable[[Iterable], Iterable] | None = None) -> dict:
    """Evaluate a spread-trained checkpoint on :data:`SPREAD_SETS`; returns a JSON-ready dict.

    Parameters
    ----------
    checkpoint : path
        Checkpoint folder (CNN + fuzzy classifier, card).
    seeds : sequence of int
        Report seeds (checked by :func:`tirenet.seeds.check_report_seeds`).
    runs_per_class, runs_per_class_high : int
        Runs per class, set and seed at low and at high slip.
    n_rev : int
        Revolutions simulated per run (about ``n_rev - 1`` accepted; a decision per 3).
    """
    seeds = check_report_seeds(seeds)
    ckpt = Path(checkpoint)
    cnn = OnnxSurfaceClassifier(ckpt)
    fuzzy = FuzzyClassifier.load_json(ckpt / cnn.card["files"]["fuzzy"])
    classes = list(cnn.classes)
    ranges = training_ranges(cnn.card)
    axes = {name: held_out_axes(kw, ranges) for name, kw in SPREAD_SETS.items()}
    held = [n for n in SPREAD_SETS if n != "train-like" and axes[n] != []]
    cls = np.asarray(classes, dtype=object)
    rows: dict[tuple[str, str], dict[str, list]] = {}
    jobs = [(s, j, name, slip) for s in seeds for j, name in enumerate(SPREAD_SETS)
            for slip in ("low", "high")]
    t0 = time.perf_counter()
    for s, j, name, slip in (progress(jobs) if progress else jobs):
        rpc = runs_per_class if slip == "low" else runs_per_class_high
        spec = DatasetSpec(classes=tuple(classes), runs_per_class=rpc, n_rev=n_rev,
                           high_slip_fraction=0.0 if slip == "low" else 1.0,
                           seed=rig_seed(s, j, 0 if slip == "low" else 1), **SPREAD_SETS[name])
        runs, _truth = simulate_runs(spec)
        for r in runs:
            r.run_id = f"{s}/{r.run_id}"
        ds = revolutions_from_runs(runs, classes, features=cnn.features)
        prob = cnn.predict_proba(ds)
        dec, last = block_decisions(prob, ds.run_ids, DECISION_REVOLUTIONS)
        acc = rows.setdefault((name, slip), {k: [] for k in ("seed", "rev_true", "rev_cnn", "rev_fuzzy",
                                                               "rev_seed", "dec_true", "dec_cnn")})
        acc["rev_true"] += list(ds.labels)
        acc["rev_cnn"] += list(cls[prob.argmax(1)])
        acc["rev_fuzzy"] += list(fuzzy.predict(ds.fuzzy_table()))
        acc["rev_seed"] += [s] * len(ds)
        acc["dec_true"] += list(ds.labels[last])
        acc["dec_cnn"] += list(cls[dec.argmax(1)])
        acc["seed"] += [s] * len(last)
    wall = time.perf_counter() - t0

    def figures(r: dict, mask_rev=None, mask_dec=None) -> dict:
        rt, rc, rf = (np.asarray(r[k], dtype=object) for k in ("rev_true", "rev_cnn", "rev_fuzzy"))
        dt, dc = np.asarray(r["dec_true"], dtype=object), np.asarray(r["dec_cnn"], dtype=object)
        mr = np.ones(rt.size, bool) if mask_rev is None else mask_rev
        md = np.ones(dt.size, bool) if mask_dec is None else mask_dec
        return {"decision": float(np.mean(dc[md] == dt[md])) if md.any() else None,
                "revolution": float(np.mean(rc[mr] == rt[mr])) if mr.any() else None,
                "fuzzy_revolution": float(np.mean(rf[mr] == rt[mr])) if mr.any() else None,
                "dangerous_decisions": float(np.mean(_dangerous(dt[md], dc[md]))) if md.any() else None,
                "dangerous_revolutions": float(np.mean(_dangerous(rt[mr], rc[mr]))) if mr.any() else None,
                "decisions": int(md.sum()), "revolutions": int(mr.sum())}

    per_set: dict[str, dict] = {}
    for (name, slip), rr in rows.items():
        f = figures(rr)
        if set(classes) != set(PAPER_CLASSES) and set(PAPER_CLASSES) <= set(classes):
            p5r = np.isin(np.asarray(rr["rev_true"], dtype=object), PAPER_CLASSES)
            p5d = np.isin(np.asarray(rr["dec_true"], dtype=object), PAPER_CLASSES)
            g = figures(rr, p5r, p5d)
            f["paper5_decision"], f["paper5_revolution"] = g["decision"], g["revolution"]
        f["held_out_axes"] = axes[name] if name != "train-like" else []
        per_set[f"{name}/{slip}"] = f

    # held-out sets pooled: overall and per seed
    pooled: dict[str, dict] = {}
    per_seed: dict[str, dict] = {}
    for slip in ("low", "high"):
        if not held:
            continue
        pr: dict[str, list] = {k: sum((rows[(n, slip)][k] for n in held), []) for k in rows[(held[0], slip)]}
        pooled[slip] = figures(pr)
        dt, dc = np.asarray(pr["dec_true"], dtype=object), np.asarray(pr["dec_cnn"], dtype=object)
        conf = np.array([[int(np.sum((dt == a) & (dc == b))) for b in classes] for a in classes])
        pooled[slip]["decision_confusion"] = conf.tolist()   # rows: true class, columns: decided
        pooled[slip]["decision_recall"] = {c: (float(conf[i, i] / conf[i].sum()) if conf[i].sum() else None)
                                           for i, c in enumerate(classes)}
        pooled[slip]["dangerous_pairs"] = {f"{a}->{b}": int(conf[i, j]) for i, a in enumerate(classes)
                                           for j, b in enumerate(classes)
                                           if get_surface(b).mu_peak - get_surface(a).mu_peak > MU_OVER_MARGIN + 1e-9
                                           and conf[i, j] > 0}
        ds_, rs_ = np.asarray(pr["seed"]), np.asarray(pr["rev_seed"])
        vals: dict[str, list] = {"decision": [], "revolution": [], "dangerous_decisions": []}
        for s in seeds:
            g = figures(pr, rs_ == s, ds_ == s)
            for k in vals:
                vals[k].append(g[k])
        per_seed[slip] = {"decision": summarize(vals["decision"], worse="low"),
                          "revolution": summarize(vals["revolution"], worse="low"),
                          "dangerous_decisions": summarize(vals["dangerous_decisions"], worse="high")}
    worst = {slip: {k: min((per_set[f"{n}/{slip}"][k] for n in held), default=None)
                    for k in ("decision", "revolution")} for slip in ("low", "high")}
    for slip in ("low", "high"):
        worst[slip]["set"] = min(held, key=lambda n: per_set[f"{n}/{slip}"]["decision"]) if held else None
    paper5 = set(classes) == set(PAPER_CLASSES)
    costs = _costs(cnn, fuzzy)
    return {"checkpoint": str(ckpt), "classes": classes, "seeds": list(seeds),
            "runs_per_class": runs_per_class, "runs_per_class_high": runs_per_class_high, "n_rev": n_rev,
            "decision_revolutions": DECISION_REVOLUTIONS, "training_ranges": ranges,
            "training_spec": (cnn.card.get("data") or {}).get("spec"), "held_out_sets": held,
            "sets_not_held_out": [n for n in SPREAD_SETS if n != "train-like" and axes[n] == []],
            "per_set": per_set, "pooled": pooled, "per_seed": per_seed, "worst_set": worst,
            "target_decision": TARGETS["decision_paper5" if paper5 else "decision_7"],
            "targets": TARGETS, "costs": costs, "wall_s": wall,
            "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")}


_N_INFER = 500  # timed inferences of one revolution (the CPU clock ticks at ~10 ms)


def _timed(fn, clock) -> float:
    c0 = clock()
    fn()
    return clock() - c0


def _costs(cnn: OnnxSurfaceClassifier, fuzzy: FuzzyClassifier, n_runs: int = 6, repeat: int = 5) -> dict:
    """Per-revolution costs [ms] (medians over runs at 20-160 km/h): DSP + CNN (ONNX, one
    revolution per call) and the baseline DSP without the spectrogram + fuzzy, same runs.

    Each is timed on the wall clock and on this process's CPU time
    (``time.process_time``): on a shared machine the wall clock also counts the other
    jobs' time slices, the CPU time does not (at ~10 ms resolution, hence the repeats).
    """
    classes = list(cnn.classes)
    kw = {**SPREAD_TRAINING, "speed_kmh": (20.0, 160.0)}
    runs, _ = simulate_runs(DatasetSpec(classes=tuple(classes[:1]), runs_per_class=n_runs, n_rev=8,
                                        high_slip_fraction=0.0, seed=rig_seed(REPORT_SEEDS[0], 99, 0), **kw))
    full = cnn.features.process_kwargs()
    base = {**full, "spectrogram": False}
    out: dict[str, Any] = {"runs_timed": len(runs), "speeds_kmh": [round(r.meta.speed_mps * 3.6, 1) for r in runs]}
    ds = revolutions_from_runs(runs[:2], classes, features=cnn.features)
    spec, side = ds.cnn_inputs()
    one = {"spectrogram": spec[:1], "conditions": side[:1]}
    tab = {k: v[:1] for k, v in ds.fuzzy_table().items()}
    cnn.predict_proba(one)
    for clock, tag in ((time.perf_counter, ""), (time.process_time, "_cpu")):
        t_full: list[float] = []
        t_base: list[float] = []
        for run in runs:
            n_acc = process_run(run.radial, run.circumferential, run.fs_hz, speed_mps=run.meta.speed_mps,
                                **full).n_accepted
            for store, opts in ((t_full, full), (t_base, base)):
                def go(opts=opts, run=run):
                    process_run(run.radial, run.circumferential, run.fs_hz, speed_mps=run.meta.speed_mps, **opts)
                store.append(sum(_timed(go, clock) for _ in range(repeat)) / repeat / max(n_acc, 1))
        t_cnn = _timed(lambda: [cnn.predict_proba(one) for _ in range(_N_INFER)], clock) / _N_INFER
        t_fz = _timed(lambda: [fuzzy.predict_proba(tab) for _ in range(_N_INFER)], clock) / _N_INFER
        dsp, dsp_base = 1e3 * float(np.median(t_full)), 1e3 * float(np.median(t_base))
        c, f = 1e3 * t_cnn, 1e3 * t_fz
        out.update({f"dsp_ms_per_rev{tag}": dsp, f"dsp_ms_per_rev_max_run{tag}": 1e3 * max(t_full),
                    f"cnn_onnx_ms_per_rev{tag}": c, f"dsp_cnn_ms_per_rev{tag}": dsp + c,
                    f"baseline_dsp_levels_ms_per_rev{tag}": dsp_base, f"fuzzy_ms_per_rev{tag}": f,
                    f"baseline_ms_per_rev{tag}": dsp_base + f,
                    f"ratio_to_baseline{tag}": (dsp + c) / (dsp_base + f)})
    return out


def format_spread(res: dict) -> str:
    """Markdown tables of :func:`run_spread_bench`."""
    t = res["targets"]
    tgt = res["target_decision"]
    p = lambda v: "-" if v is None else f"{100 * v:.1f} %"  # noqa: E731
    ok = lambda b: "yes" if b else "**no**"  # noqa: E731
    w, c = res["worst_set"], res["costs"]
    dang = res["pooled"].get("low", {}).get("dangerous_decisions")
    lines = [
        "| target (held-out sets, report seeds pooled) | measured | target | met |",
        "|---|---|---|---|",
        f"| CNN per 3-revolution decision, low slip, worst set ({w['low']['set']}) | "
        f"{p(w['low']['decision'])} | >= {100 * tgt:.0f} % | "
        f"{ok(w['low']['decision'] is not None and w['low']['decision'] >= tgt)} |",
        f"| dangerous over-estimates (> {MU_OVER_MARGIN} peak mu), low slip, share of decisions | "
        f"{p(dang)} | <= {100 * t['dangerous_decisions']:.0f} % | "
        f"{ok(dang is not None and dang <= t['dangerous_decisions'])} |",
        f"| DSP + CNN per revolution, CPU time (ONNX, 1 thread; median over {c['runs_timed']} runs at "
        f"20-160 km/h) | {c['dsp_cnn_ms_per_rev_cpu']:.2f} ms | <= {t['dsp_cnn_ms']:.0f} ms | "
        f"{ok(c['dsp_cnn_ms_per_rev_cpu'] <= t['dsp_cnn_ms'])} |",
        f"| the same, wall clock | {c['dsp_cnn_ms_per_rev']:.2f} ms | <= {t['dsp_cnn_ms']:.0f} ms | "
        f"{ok(c['dsp_cnn_ms_per_rev'] <= t['dsp_cnn_ms'])} |",
        "",
        f"Beside them: per revolution, low slip, worst set {p(w['low']['revolution'])}; high slip "
        f"(no target) worst set {p(w['high']['decision'])} per decision, {p(w['high']['revolution'])} per "
        f"revolution, dangerous {p(res['pooled'].get('high', {}).get('dangerous_decisions'))} of decisions. "
        f"Cost (CPU time): DSP {c['dsp_ms_per_rev_cpu']:.2f} ms (slowest run, {min(c['speeds_kmh']):.0f} km/h: "
        f"{c['dsp_ms_per_rev_max_run_cpu']:.2f} ms) + CNN {c['cnn_onnx_ms_per_rev_cpu']:.3f} ms; baseline in the "
        f"same run (DSP without the spectrogram + fuzzy) {c['baseline_ms_per_rev_cpu']:.2f} ms, ratio "
        f"{c['ratio_to_baseline_cpu']:.2f} (wall clock: {c['ratio_to_baseline']:.2f}). Load average "
        f"{res['load_average_1min']:.1f}; bench wall time {res['wall_s']:.0f} s (costs not included).",
        "",
        "| set | slip | held out on | CNN per decision | CNN per revolution | fuzzy per revolution | "
        "dangerous decisions | decisions | revolutions |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for k, v in res["per_set"].items():
        name, slip = k.rsplit("/", 1)
        on = "(reference)" if name == "train-like" else (", ".join(v["held_out_axes"]) or "NOT held out")
        extra = (f" (paper's five: {p(v['paper5_decision'])})" if "paper5_decision" in v else "")
        lines.append(f"| {name} | {slip} | {on} | {p(v['decision'])}{extra} | {p(v['revolution'])} | "
                     f"{p(v['fuzzy_revolution'])} | {p(v['dangerous_decisions'])} | {v['decisions']} | "
                     f"{v['revolutions']} |")
    lines += ["", f"Per report seed (held-out sets pooled, n = {len(res['seeds'])}): median [90 % bootstrap "
              "interval] (worst seed)", "", "| slip | CNN per decision | CNN per revolution | dangerous decisions |",
              "|---|---|---|---|"]
    for slip, s in res["per_seed"].items():
        lines.append(f"| {slip} | {format_summary(s['decision'])} | {format_summary(s['revolution'])} | "
                     f"{format_summary(s['dangerous_decisions'])} |")
    for slip, pl in res["pooled"].items():
        if "decision_recall" in pl:
            lines += ["", f"Per class, {slip} slip, per decision (held-out sets pooled, recall): "
                      + ", ".join(f"{c} {p(v)}" for c, v in pl["decision_recall"].items())
                      + ". Dangerous decisions by (true -> decided): "
                      + (", ".join(f"{k} {v}" for k, v in pl["dangerous_pairs"].items()) or "none") + "."]
    if res["sets_not_held_out"]:
        lines += ["", "Inside the card's training ranges, so not held out and left out of the targets: "
                  + ", ".join(res["sets_not_held_out"]) + "."]
    return "\n".join(lines)


def check_spread_card(card: dict) -> None:
    """Raise InputError unless the card's training ranges leave every held-out set out."""
    ranges = training_ranges(card)
    bad = [n for n, kw in SPREAD_SETS.items() if n != "train-like" and not held_out_axes(kw, ranges)]
    if ranges is None or bad:
        raise InputError(f"checkpoint {card.get('name')!r}: sets {bad or list(SPREAD_SETS)} are not held "
                         "out of its training ranges")
