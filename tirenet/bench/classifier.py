"""Road-surface classifiers on held-out operating conditions (``tirenet bench classifier``).

For a CNN checkpoint (and the fuzzy classifier fitted beside it on the same
training runs), fresh runs are simulated with seeds the training never saw:

- ``train-like``: the training ranges (40-100 km/h, 3-5 kN, 2.0-2.6 bar, 205/55R16);
- ``held-out speed+load``: 100-130 km/h, 5-6.5 kN, 1.8-2.9 bar;
- ``held-out low speed``: 20-40 km/h, 5-6.5 kN;
- ``second tire``: 255/55R19 at 40-100 km/h, 4-7 kN;

(the three sets after the first are held out for the shipped checkpoints; for any
checkpoint, a set whose ranges overlap its card's training ranges, see :func:`is_held_out`, is
marked "not held out" and left out of the targets and the pooled confusions),
each once under free rolling / low slip (|slip ratio| < 3 %, |slip angle| < 1 deg)
and once at high slip (5-15 % slip ratio or 3-6 deg slip angle). Accuracy is per
revolution over all the checkpoint's classes; confusion matrices and the per-class
accuracy (recall) are pooled over the three held-out sets, and where the classes go
beyond the paper's five the accuracy on the paper's five surfaces alone (still choosing
among all classes) is given too. Beside
the per-revolution figures (the
targets, :data:`TARGETS`), the CNN's accuracy with its probabilities averaged over the current and
two previous revolutions of a run (causal, what a vehicle would act on) is shown. The
sensitivity to sensor noise (extra white noise added to the recorded signals),
speed and tire size is reported beside it, and the per-revolution costs:
signal processing + CNN in ONNX Runtime (one thread), the fuzzy classifier, and
the simulator's speed against real time.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tirenet.classify.dataset import (PAPER_CLASSES, DatasetSpec, add_sensor_noise,  # noqa: E402
                                      revolutions_from_runs, simulate_runs)
from tirenet.classify.fuzzy import FuzzyClassifier  # noqa: E402
from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier  # noqa: E402
from tirenet.sensing.dsp import process_run  # noqa: E402
from tirenet.tire.surfaces import get_surface  # noqa: E402

__all__ = ["HELD_OUT_SETS", "TARGETS", "run_classifier_bench", "format_classifier", "plot_confusions",
           "training_ranges", "is_held_out", "mu_overestimate_rate"]

HELD_OUT_SETS: dict[str, dict[str, Any]] = {
    "train-like": {},
    "held-out speed+load": dict(speed_kmh=(100.0, 130.0), fz_n=(5000.0, 6500.0), pressure_bar=(1.8, 2.9)),
    "held-out low speed": dict(speed_kmh=(20.0, 40.0), fz_n=(5000.0, 6500.0), pressure_bar=(1.8, 2.9)),
    "second tire": dict(speed_kmh=(40.0, 100.0), fz_n=(4000.0, 7000.0), pressure_bar=(2.2, 2.8),
                        tire="255/55R19"),
}
TARGETS = {"cnn_low": 0.97, "cnn_high": 0.90, "fuzzy_low": 0.85, "dsp_cnn_ms": 2.0, "fuzzy_ms": 0.1,
           "sim_x_realtime": 50.0}
"""Targets (accuracy on held-out conditions, per-revolution costs)."""

NOISE_LEVELS_MG = (0.0, 20.0, 60.0)  # extra sensor noise density [mg/sqrt(Hz)] on top of the simulator's 5


def training_ranges(card: dict) -> dict | None:
    """The operating ranges a checkpoint was trained on, from its card.

    ``card["data"]["ranges"]`` (written by the trainer from the training revolutions)
    or, on older cards of simulated data, the ranges of ``card["data"]["spec"]``; None
    when the card records neither (a user's rig file before ranges were recorded).
    """
    data = card.get("data") or {}
    if data.get("ranges"):
        return data["ranges"]
    spec = data.get("spec")
    if spec:
        return {"speed_kmh": list(spec["speed_kmh"]), "fz_n": list(spec["fz_n"]),
                "pressure_bar": list(spec["pressure_bar"]), "tires": [spec["tire"]]}
    return None


def is_held_out(set_kwargs: dict, ranges: dict | None) -> bool | None:
    """Whether a bench set lies outside the training ranges (None: ranges unknown).

    A set is held out when its tire was not trained on, or its speed or its load range
    does not overlap the training range (touching at one end counts as outside; a
    zero-width range, e.g. rig data at one fixed load, overlaps a range it lies in).
    Any overlap counts: a set only partly inside the training ranges is not held out.
    Pressure is not used: the held-out sets widen it on purpose, inside and outside.
    """
    if ranges is None:
        return None
    spec = DatasetSpec(**set_kwargs)
    if spec.tire not in ranges["tires"]:
        return True

    def overlap(a, b):
        lo, hi = max(a[0], b[0]), min(a[1], b[1])
        return hi > lo or (hi == lo and (a[0] == a[1] or b[0] == b[1]))

    return not (overlap(spec.speed_kmh, ranges["speed_kmh"]) and overlap(spec.fz_n, ranges["fz_n"]))


def _confusion(y_true: np.ndarray, y_pred: np.ndarray, classes: list[str]) -> np.ndarray:
    k = len(classes)
    idx = {c: i for i, c in enumerate(classes)}
    m = np.zeros((k, k), dtype=int)
    for t, p in zip(y_true, y_pred):
        m[idx[t], idx[p]] += 1
    return m


MU_OVER_MARGIN = 0.2
"""A confusion is counted as dangerous when the predicted surface's nominal peak friction
exceeds the true surface's by more than this (e.g. packed snow 0.3 taken for smooth asphalt
0.9, wet asphalt 0.7 for regular 1.0): a controller would brake or steer for grip the road
does not have. Catalogue values, :data:`tirenet.tire.surfaces.SURFACES`."""


def mu_overestimate_rate(confusion: np.ndarray, classes: list[str],
                         margin: float = MU_OVER_MARGIN) -> float:
    """Fraction of revolutions whose predicted surface's ``mu_peak`` exceeds the truth's by > ``margin``.

    ``confusion[i, j]`` counts true class ``i`` predicted as ``j`` (:func:`_confusion`).
    """
    mu = np.array([get_surface(c).mu_peak for c in classes])
    bad = (mu[None, :] - mu[:, None]) > margin + 1e-9  # 0.9 - 0.7 is not "more than 0.2"
    m = np.asarray(confusion, dtype=float)
    return float(m[bad].sum() / m.sum()) if m.sum() else float("nan")


def _windowed(p: np.ndarray, run_ids: np.ndarray, k: int = 3) -> np.ndarray:
    """Mean probabilities over each revolution and the ``k - 1`` before it in its run (causal)."""
    out = np.empty_like(p)
    for rid in np.unique(run_ids):
        idx = np.flatnonzero(run_ids == rid)
        c = np.cumsum(np.vstack([np.zeros((1, p.shape[1])), p[idx]]), axis=0)
        j = np.arange(1, idx.size + 1)
        lo = np.maximum(j - k, 0)
        out[idx] = (c[j] - c[lo]) / (j - lo)[:, None]
    return out


def run_classifier_bench(checkpoint: str | Path, *, runs_per_class: int = 30, n_rev: int = 8,
                         seed: int = 10_000,
                         progress: Callable[[Iterable], Iterable] | None = None) -> dict:
    """Evaluate the checkpoint's CNN and fuzzy classifiers; returns a JSON-ready dict."""
    ckpt = Path(checkpoint)
    cnn = OnnxSurfaceClassifier(ckpt)
    fuzzy = FuzzyClassifier.load_json(ckpt / cnn.card["files"]["fuzzy"])
    classes = list(cnn.classes)
    ranges = training_ranges(cnn.card)
    held_out = {name: is_held_out(kw, ranges) for name, kw in HELD_OUT_SETS.items() if name != "train-like"}
    acc: dict = {}
    pooled: dict = {}
    speed_rows = []
    t_sim = cpu_sim = dur = 0.0
    jobs = [(name, slip) for name in HELD_OUT_SETS for slip in ("low", "high")]
    for k, (name, slip) in enumerate(progress(jobs) if progress else jobs):
        spec = DatasetSpec(classes=tuple(classes), runs_per_class=runs_per_class, n_rev=n_rev,
                           high_slip_fraction=0.0 if slip == "low" else 1.0, seed=seed + k,
                           **HELD_OUT_SETS[name])
        t0, c0 = time.perf_counter(), time.process_time()
        runs, _truth = simulate_runs(spec)
        t_sim += time.perf_counter() - t0
        cpu_sim += time.process_time() - c0
        dur += sum(r.duration_s for r in runs)
        ds = revolutions_from_runs(runs, classes, features=cnn.features)
        prob = cnn.predict_proba(ds)
        p_cnn = np.asarray(classes, dtype=object)[prob.argmax(1)]
        p_fz = fuzzy.predict(ds.fuzzy_table())
        p_cnn3 = np.asarray(classes, dtype=object)[_windowed(prob, ds.run_ids).argmax(1)]
        acc[f"{name}/{slip}"] = {"cnn": float(np.mean(p_cnn == ds.labels)),
                                 "fuzzy": float(np.mean(p_fz == ds.labels)),
                                 "cnn_3rev": float(np.mean(p_cnn3 == ds.labels)),
                                 "revolutions": len(ds), "rejected": dict(ds.rejected)}
        paper = np.isin(ds.labels, PAPER_CLASSES)
        if not paper.all() and paper.any():
            acc[f"{name}/{slip}"].update(cnn_paper5=float(np.mean(p_cnn[paper] == ds.labels[paper])),
                                         fuzzy_paper5=float(np.mean(p_fz[paper] == ds.labels[paper])))
        if name != "train-like":
            acc[f"{name}/{slip}"]["held_out"] = held_out[name]
        if name != "train-like" and held_out[name] is not False:
            for clf, pred in (("cnn", p_cnn), ("fuzzy", p_fz)):
                m = _confusion(ds.labels, pred, classes)
                key = f"{clf}/{slip}"
                pooled[key] = pooled.get(key, 0) + m
        if slip == "low":
            for v, ok_c, ok_f in zip(ds.meta["speed_mps"], p_cnn == ds.labels, p_fz == ds.labels):
                speed_rows.append((v * 3.6, ok_c, ok_f))
    # accuracy by speed (low slip, all sets)
    sr = np.array(speed_rows, dtype=float)
    edges = np.array([20, 40, 60, 80, 100, 130])
    by_speed = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (sr[:, 0] >= lo) & (sr[:, 0] < hi)
        if m.any():
            by_speed.append({"speed_kmh": [float(lo), float(hi)], "cnn": float(sr[m, 1].mean()),
                             "fuzzy": float(sr[m, 2].mean()), "revolutions": int(m.sum())})
    # sensor noise (train-like, low slip)
    rng = np.random.default_rng(seed + 99)
    base_runs, _ = simulate_runs(DatasetSpec(classes=tuple(classes), runs_per_class=runs_per_class,
                                             n_rev=n_rev, high_slip_fraction=0.0, seed=seed + 50))
    by_noise = []
    for dens in NOISE_LEVELS_MG:
        ds = revolutions_from_runs(add_sensor_noise(base_runs, dens, rng), classes, features=cnn.features)
        by_noise.append({"extra_noise_mg_per_rthz": dens,
                         "cnn": float(np.mean(cnn.predict(ds) == ds.labels)),
                         "fuzzy": float(np.mean(fuzzy.predict(ds.fuzzy_table()) == ds.labels))})
    costs = _costs(cnn, fuzzy, base_runs)
    costs["sim_x_realtime"] = dur / t_sim
    # CPU time of this process too: on a shared machine the wall clock also counts other jobs
    costs["sim_x_realtime_cpu"] = dur / cpu_sim if cpu_sim > 0 else float("nan")
    costs["load_average_1min"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    # the targets are on held-out conditions: sets inside the training ranges do not count
    held = [k for k in acc if not k.startswith("train-like") and acc[k]["held_out"] is not False]
    worst = lambda key, slip: min((acc[k][key] for k in held if k.endswith(slip)), default=None)  # noqa: E731
    summary = {
        "cnn_low_min": worst("cnn", "/low"),
        "cnn_high_min": worst("cnn", "/high"),
        "fuzzy_low_min": worst("fuzzy", "/low"),
        "fuzzy_high_min": worst("fuzzy", "/high"),
        "training_ranges": ranges,
        "sets_not_held_out": sorted(n for n, h in held_out.items() if h is False),
    }
    if held and all("fuzzy_paper5" in acc[k] for k in held):
        summary["fuzzy_paper5_low_min"] = min(acc[k]["fuzzy_paper5"] for k in held if k.endswith("/low"))
        summary["cnn_paper5_low_min"] = min(acc[k]["cnn_paper5"] for k in held if k.endswith("/low"))
    mu_over = {k: mu_overestimate_rate(m, classes) for k, m in pooled.items()}
    per_class = {k: {c: (float(m[i, i] / m[i].sum()) if m[i].sum() else None)
                     for i, c in enumerate(classes)} for k, m in pooled.items()}
    return {"checkpoint": str(ckpt), "classes": classes, "accuracy": acc, "summary": summary,
            "targets": TARGETS, "confusion": {k: v.tolist() for k, v in pooled.items()},
            "per_class": per_class, "mu_overestimate": mu_over, "features": cnn.features.to_dict(),
            "by_speed": by_speed, "by_noise": by_noise, "costs": costs,
            "card_metrics": cnn.card["metrics"]}


def _costs(cnn: OnnxSurfaceClassifier, fuzzy: FuzzyClassifier, runs) -> dict:
    """Median per-revolution costs [ms]: DSP + CNN (one revolution at a time), fuzzy."""
    run = runs[0]
    t_dsp = []
    for _ in range(5):
        t0 = time.perf_counter()
        res = process_run(run.radial, run.circumferential, run.fs_hz, speed_mps=run.meta.speed_mps,
                          **cnn.features.process_kwargs())
        t_dsp.append((time.perf_counter() - t0) / max(res.n_accepted, 1))
    ds = revolutions_from_runs(runs[:3], cnn.classes, features=cnn.features)
    spec, side = ds.cnn_inputs()
    one = {"spectrogram": spec[:1], "conditions": side[:1]}
    cnn.predict_proba(one)
    t_cnn = []
    for _ in range(200):
        t0 = time.perf_counter()
        cnn.predict_proba(one)
        t_cnn.append(time.perf_counter() - t0)
    tab = {k: v[:1] for k, v in ds.fuzzy_table().items()}
    t_fz = []
    for _ in range(200):
        t0 = time.perf_counter()
        fuzzy.predict_proba(tab)
        t_fz.append(time.perf_counter() - t0)
    d, c, f = (1e3 * float(np.median(x)) for x in (t_dsp, t_cnn, t_fz))
    return {"dsp_ms_per_rev": d, "cnn_onnx_ms_per_rev": c, "dsp_cnn_ms_per_rev": d + c,
            "fuzzy_ms_per_rev": f}


def format_classifier(res: dict) -> str:
    """Markdown tables of :func:`run_classifier_bench`."""
    t = res["targets"]
    lines = ["| conditions | slip | CNN | fuzzy | CNN, mean of the last 3 revolutions | revolutions |",
             "|---|---|---|---|---|---|"]
    for k, v in res["accuracy"].items():
        name, slip = k.split("/")
        if v.get("held_out") is False:
            name += " (inside the training ranges: not held out)"
        lines.append(f"| {name} | {slip} | {100 * v['cnn']:.1f} % | {100 * v['fuzzy']:.1f} % | "
                     f"{100 * v['cnn_3rev']:.1f} % | {v['revolutions']} |")
    s, c = res["summary"], res["costs"]
    ok = lambda b: "yes" if b else "NO"  # noqa: E731

    def acc_row(label: str, key: str, target: str | None) -> str:
        v = s.get(key)
        if v is None:
            return f"| {label} | no held-out set | - | - |"
        if target is None:
            return f"| {label} | {100 * v:.1f} % | (drop shown) | - |"
        return f"| {label} | {100 * v:.1f} % | >= {100 * t[target]:.0f} % | {ok(v >= t[target])} |"

    lines += [
        "",
        "| target (held-out conditions) | measured | target | met |",
        "|---|---|---|---|",
        acc_row("CNN, low slip (worst set)", "cnn_low_min", "cnn_low"),
        acc_row("CNN, high slip (worst set)", "cnn_high_min", "cnn_high"),
        acc_row("fuzzy, low slip (worst set)", "fuzzy_low_min", "fuzzy_low"),
        acc_row("fuzzy, high slip (worst set)", "fuzzy_high_min", None),
        *([acc_row("fuzzy, low slip, the paper's five surfaces only (worst set)", "fuzzy_paper5_low_min",
                   "fuzzy_low"),
           acc_row("CNN, low slip, the paper's five surfaces only (worst set)", "cnn_paper5_low_min",
                   "cnn_low")] if "fuzzy_paper5_low_min" in s else []),
        f"| DSP + CNN (ONNX, 1 thread) per revolution | {c['dsp_cnn_ms_per_rev']:.2f} ms | "
        f"<= {t['dsp_cnn_ms']:.0f} ms | {ok(c['dsp_cnn_ms_per_rev'] <= t['dsp_cnn_ms'])} |",
        f"| fuzzy per revolution | {c['fuzzy_ms_per_rev']:.3f} ms | <= {t['fuzzy_ms']} ms | "
        f"{ok(c['fuzzy_ms_per_rev'] <= t['fuzzy_ms'])} |",
        f"| simulator speed | {c['sim_x_realtime']:.0f}x real time (wall clock) | >= {t['sim_x_realtime']:.0f}x | "
        f"{ok(c['sim_x_realtime'] >= t['sim_x_realtime'])} |",
        *([f"| simulator speed, CPU time of this process (load average {c['load_average_1min']:.1f}) | "
           f"{c['sim_x_realtime_cpu']:.0f}x real time | >= {t['sim_x_realtime']:.0f}x | "
           f"{ok(c['sim_x_realtime_cpu'] >= t['sim_x_realtime'])} |"] if "sim_x_realtime_cpu" in c else []),
        "",
        "Accuracy by speed (low slip, all sets): "
        + ", ".join(f"{int(b['speed_kmh'][0])}-{int(b['speed_kmh'][1])} km/h CNN {100 * b['cnn']:.0f} % / "
                    f"fuzzy {100 * b['fuzzy']:.0f} %" for b in res["by_speed"]),
        "",
        "Accuracy with extra sensor noise (train-like, low slip): "
        + ", ".join(f"+{b['extra_noise_mg_per_rthz']:.0f} mg/sqrt(Hz): CNN {100 * b['cnn']:.0f} % / "
                    f"fuzzy {100 * b['fuzzy']:.0f} %" for b in res["by_noise"]),
    ]
    if res.get("mu_overestimate"):
        mo = res["mu_overestimate"]
        lines += ["", f"Dangerous errors (held-out sets pooled): predicted surface's peak friction above "
                  f"the true one's by more than {MU_OVER_MARGIN} in "
                  + ", ".join(f"{k.replace('/', ' ')} slip {100 * v:.1f} %" for k, v in mo.items())
                  + " of revolutions."]
    if s.get("sets_not_held_out"):
        lines += ["", "Not held out for this checkpoint (its training ranges "
                  f"{s['training_ranges']} overlap them), so left out of the targets and the "
                  "pooled confusions: " + ", ".join(s["sets_not_held_out"]) + "."]
    elif s.get("training_ranges") is None:
        lines += ["", "The card records no training ranges: the sets are assumed held out."]
    if res.get("per_class"):
        keys = [k for k in ("cnn/low", "cnn/high", "fuzzy/low", "fuzzy/high") if k in res["per_class"]]
        lines += ["", "Per class (held-out sets pooled, recall):", "",
                  "| class | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
        for c in res["classes"]:
            cells = [res["per_class"][k][c] for k in keys]
            lines.append(f"| {c} | " + " | ".join("-" if v is None else f"{100 * v:.0f} %" for v in cells) + " |")
    return "\n".join(lines)


def plot_confusions(res: dict, out_dir: Path) -> list[Path]:
    """PNG confusion matrices (pooled held-out sets) per classifier and slip level."""
    classes = res["classes"]
    short = [c.replace("_asphalt", "").replace("_", " ") for c in classes]
    from tirenet.bench.figures import save_figure

    fig, axes = plt.subplots(1, 4, figsize=(18, 5.0))
    for ax, key in zip(axes, ("cnn/low", "cnn/high", "fuzzy/low", "fuzzy/high")):
        if key not in res["confusion"]:
            ax.set_axis_off()
            ax.set_title(f"{key}: no held-out set")
            continue
        m = np.asarray(res["confusion"][key], dtype=float)
        norm = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        ax.imshow(norm, vmin=0, vmax=1, cmap="Blues")
        for i in range(len(classes)):
            for j in range(len(classes)):
                ax.text(j, i, f"{100 * norm[i, j]:.0f}", ha="center", va="center", fontsize=8,
                        color="white" if norm[i, j] > 0.5 else "black")
        # horizontal, two-word names on two lines: rotated labels' boxes overlap
        ax.set_xticks(range(len(classes)), [c.replace(" ", "\n") for c in short], fontsize=8)
        ax.set_yticks(range(len(classes)), short, fontsize=8)
        clf, slip = key.split("/")
        ax.set_title(f"{clf.upper() if clf == 'cnn' else 'fuzzy'}, {slip} slip "
                     f"({100 * np.trace(m) / max(m.sum(), 1):.0f} %)")
        ax.set_xlabel("predicted surface")
        ax.set_ylabel("true surface")
    fig.suptitle("Held-out conditions (pooled): % of each true surface's revolutions")
    fig.tight_layout()
    return [save_figure(fig, Path(out_dir) / "classifier_confusion.png", dpi=110)]
