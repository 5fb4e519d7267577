"""The main job: run every experiment with shipped defaults and write a report.

``tirenet reproduce`` calls :func:`reproduce`, which runs each registered section in turn.
Each section writes its figures, JSON and appendices into its own subfolder
``<out>/<section>/`` (so no section can delete or overwrite another's files) and returns
its Markdown, whose links are relative to that subfolder. After every section
``<out>/README.md`` is rewritten: a status table (done / failed / not run yet, wall time,
the machine load and CPU count) and the Markdown of every finished section, its links
prefixed with the subfolder. A section that raises is recorded with its error in one
paragraph and its traceback in ``<section>/error.txt``; the other sections still run.
Every figure is saved through :func:`tirenet.bench.figures.save_figure`, whose layout
problems (text outside the canvas, overlapping tick labels) are listed under the section
and count as a failure. At the end every link of the report is checked
(:func:`check_links`). A section is a function ``(out_dir, quick) -> markdown``; later parts
of tirenet add theirs to :data:`SECTIONS`.

``workers`` (``tirenet reproduce --workers N``): with N >= 2 the report
runs on N workers of the sweep engine: this process and a local Ray instance with N - 1
CPUs, each taking the next section (longest expected first) when it is free, a section's
case loops in the worker that runs it, in order (nested tasks made Ray start a new worker
process, which imports and loads every kernel and policy again, each time a section waited
for its cases; BENCHMARKS.md, "reproduce --workers 2"); this process starts on its first
section while Ray starts. The ``speed`` section, whose figures are timings, runs first and
alone in this process. The numbers are those of the
serial run (``--workers 1``: every section and case in this process, in order); only the
wall times differ. Without ``workers`` the sections run in order as before (the full run's
ABS and ESC case loops on every core, through the same engine).

``from_sweep`` (``tirenet reproduce --from-sweep TABLE.parquet``): a
section ``sweep`` drawn from a table of ``tirenet sweep eval`` (one figure per metric over
the axes, :mod:`tirenet.sweep.figures`), instead of running the benches again.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import re
import time
import traceback
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable

from tqdm.auto import tqdm

from tirenet import __version__
from tirenet.errors import InputError

__all__ = ["SECTIONS", "ReportResult", "check_links", "reproduce"]

Section = Callable[[Path, bool], str]

_WORKERS: int | None = None
"""The ``workers`` of the running report (set in the process that runs a section)."""


def _workers(default: int) -> int:
    """The case-loop workers of a section: the report's ``workers``, else ``default``."""
    return default if _WORKERS is None else _WORKERS


def _columns(items: Iterable[tuple[str, str]], what: str = "Columns") -> str:
    """One paragraph explaining every column (or abbreviation) of a table."""
    return f"{what}: " + "; ".join(f"**{k}**: {v}" for k, v in items) + "."


def _appendix(out: Path, stem: str, title: str, intro: str, table: str,
              rows: list[dict] | None = None) -> str:
    """Write ``<stem>.md`` (title, intro, table) and, with ``rows``, ``<stem>.csv`` into ``out``;
    returns the Markdown line that links them."""
    import csv

    (out / f"{stem}.md").write_text(f"# {title}\n\n{intro}\n\n{table}\n", encoding="utf-8")
    link = f"[{stem}.md]({stem}.md)"
    if rows:
        # flat columns only; the run time of each case is left out (it is in the JSON), so
        # that two reports of the same code have identical CSV files
        keys = [k for k in rows[0] if k != "runtime_s"
                and all(not isinstance(r.get(k), (dict, list)) for r in rows)]
        with open(out / f"{stem}.csv", "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        link += f" (also as CSV: [{stem}.csv]({stem}.csv))"
    return link


def _names(keys: Iterable[str]) -> str:
    """Glossary of the controller identifiers used in a table."""
    from tirenet.bench.figures import CONTROLLER_NAMES

    return _columns([(f"`{k}`", CONTROLLER_NAMES[k]) for k in dict.fromkeys(keys)
                     if k in CONTROLLER_NAMES], "Names")


def _table3_section(out: Path, quick: bool) -> str:
    from dataclasses import replace

    from tirenet.bench.plots import plot_convergence, plot_fits
    from tirenet.bench.table3 import Table3Config, format_table, run_table3, save_json
    from tirenet.tire.tir import SAMPLE_TIR_52, SAMPLE_TIR_61

    parts = [
        "## Table 3: friction utilisation needed for a +/-10 % estimate",
        "",
        "Pure-slip Magic Formula data from the shipped `.tir` files at FNOMIN (the file's "
        "nominal load), high friction = dry asphalt scaling, low = packed snow (catalogue), "
        "white noise 1 % of Fz on forces and 1 N m on Mz, upward sweeps to 1.5x the slip at "
        "the force peak, streamed into the real-time estimators (window 200 points; quick "
        "run: 100 points, one seed). See `tirenet bench table3 --help`.",
        "",
        _columns([
            ("method", "signal and estimator: `fx`/`fy`/`mz` = the longitudinal force, lateral "
             "force or aligning moment it reads; `paper` = the paper's real-time scheme, "
             "`tirenet` = tirenet's `RealtimeEstimator` (its own linear-range test and fit "
             "acceptance), `origin line` = the same with the linear-range line through the "
             "origin; `brush` = brush-model fit of Mz with the contact half-length `a` from the "
             "`.tir` file or `a = 3 t0` (t0: the pneumatic trail at zero slip, t(0) = a/3 in the "
             "brush model); `MF-scale LMUY+LKY` = a fit of the Magic Formula scaling factors "
             "LMUY (friction) and LKY (cornering stiffness), `+LTR` with the trail scaling and "
             "Fy as well; `(same tire)` = the data come from the estimator's own tire, "
             "`(LKY 0.85, LTR 1.15 tire)` = from a tire whose stiffness and trail differ"),
            ("high mu / low mu: util. %", "utilisation |F| / (mu Fz) in % at which the "
             "estimate enters and stays within +/-10 % of the true peak friction: median "
             "over seeds (worst seed); 'never' = did not settle by the end of the sweep"),
            ("paper", "the paper's Table 3 figure for the same signal and level [%]"),
            ("meets paper", "yes when the worst seed needs at most the paper's utilisation at "
             "both levels"),
        ]),
        "",
    ]
    for tir in (SAMPLE_TIR_61, SAMPLE_TIR_52):
        cfg = Table3Config(tir_path=str(tir))
        if quick:
            cfg = replace(cfg, seeds=(0,), n_points=200, window=100)
        def progress(it: Iterable, tir: Path = tir) -> Iterable:
            return tqdm(it, desc=f"table3 {tir.name}", leave=False)

        res = run_table3(cfg, progress=progress)
        stem = tir.stem
        save_json(res, out / f"table3_{stem}.json")
        plot_fits(cfg, out / f"fits_{stem}.png")
        plot_convergence(res, out / f"convergence_{stem}.png")
        parts += [
            f"### {tir.name} (MF {res['tire']['version']}, Fz = {res['tire']['fz_n']:.0f} N)",
            "",
            format_table(res),
            "",
            f"![brush fits](fits_{stem}.png)",
            "",
            f"![real-time estimates](convergence_{stem}.png)",
            "",
        ]
    return "\n".join(parts)


def _speed_section(out: Path, quick: bool) -> str:
    from tirenet.bench.results import load_note, machine_load
    from tirenet.bench.speed import format_speed, run_speed

    r = run_speed(repeat=500 if quick else 2000, baseline_repeat=50 if quick else 200)
    r["load"] = machine_load()
    (out / "speed.json").write_text(json.dumps(r, indent=1))
    return "\n".join(
        [
            "## Estimator speed",
            "",
            "Wall-clock time per call against scipy `least_squares` with a finite-difference "
            f"Jacobian, timed in the same run (`tirenet bench speed`), at {load_note(r['load'])}.",
            "",
            format_speed(r),
            "",
            _columns([
                ("median, p99", "median and 99th percentile of the wall time of one call"),
                ("baseline", "the same work done by `scipy.optimize.least_squares` with a "
                 "finite-difference (FD) Jacobian"),
                ("speed-up", "baseline median / tirenet median"),
                ("target, met", "the issue's time budget and whether the median meets it"),
            ]),
            "",
        ]
    )


def _cmbs_section(out: Path, quick: bool) -> str:
    from tirenet.bench.cmbs import (format_cmbs, format_cmbs_population, plot_cmbs, run_cmbs_eval,
                                    run_cmbs_population)
    from tirenet.seeds import REPORT_SEEDS, report_seeds

    pop = run_cmbs_population(seeds=report_seeds(2) if quick else None, workers=_workers(1))
    _write(out, "cmbs_population.json", pop)
    res = run_cmbs_eval(seed=REPORT_SEEDS[0])
    plot_cmbs(res, out / "cmbs_paper_scenario.png")
    (out / "cmbs.json").write_text(json.dumps({k: v for k, v in res.items() if k != "traces"}, indent=1))
    return "\n".join(
        [
            "## Collision-mitigation braking: assumed against known friction",
            "",
            "### The paper scenario on population plants (headline)",
            "",
            ("`tirenet eval cmbs --seeds 1000 1001`: a smoke run on 2 report seeds, not a reported "
             "figure." if quick else "`tirenet eval cmbs`: the 20 report seeds, each driving its own "
             "population plant, production host sensors, a random road grade."),
            "",
            format_cmbs_population(pop),
            "",
            f"### Every scenario, nominal car, one report seed ({REPORT_SEEDS[0]})",
            "",
            "`tirenet/CMBS-v0`: host and lead at 27.8 m/s, 50 m apart, the lead brakes at its "
            "friction limit 1 s in, the host's driver is unaware; tirenet's CMBS stage logic "
            "(`tirenet.control.cmbs`) with the friction assumed (0.8), known, or estimated by the host's "
            "intelligent tire (the shipped CNN and the fusion on the cruise before the event; "
            f"`tirenet eval cmbs --seed {REPORT_SEEDS[0]} --catalogue`).",
            "",
            format_cmbs(res),
            "",
            _columns([
                ("scenario", "the road (`paper mu = 0.25`: the paper's scenario)"),
                ("mu road", "the road's true peak friction"),
                ("friction info", "what the CMBS is told: `none` = an assumed 0.8, `oracle` = "
                 "the true friction, `estimated` = the intelligent tire's estimate; in brackets "
                 "the friction it was given at the start -> at the end of the event"),
                ("surface estimated", "the surface class the estimate believed at the end"),
                ("impact rel. speed", "host speed minus lead speed at the collision"),
                ("impact time", "time of the collision from the start of the run"),
                ("min gap", "smallest distance between the cars"),
                ("reduction", "1 - (impact speed with that friction information) / (impact "
                 "speed with the assumed 0.8), in the paper's scenario"),
            ]),
            "",
            "![CMBS paper scenario](cmbs_paper_scenario.png)",
            "",
        ]
    )


def _write(out: Path, name: str, res: dict) -> None:
    from tirenet.bench.results import write_json

    write_json(out / name, res)


def _checkpoint(folder: Path | None = None) -> Path:
    """A shipped CNN checkpoint (default: the default one), checked to be there."""
    from tirenet.checkpoint import DEFAULT_SURFACE_CNN as DEFAULT_CNN

    folder = DEFAULT_CNN if folder is None else folder
    if not (folder / "card.json").is_file():
        raise FileNotFoundError(f"the shipped CNN checkpoint is missing: {folder}")
    return folder


def _bench_classifier(ckpt: Path, out: Path, quick: bool, desc: str) -> tuple[dict, str]:
    """``tirenet bench classifier`` on ``ckpt``: JSON and confusion PNG into ``out``; the
    result and the machine load at its end."""
    from tirenet.bench.classifier import plot_confusions, run_classifier_bench
    from tirenet.bench.results import load_note

    out.mkdir(parents=True, exist_ok=True)
    res = run_classifier_bench(ckpt, runs_per_class=4 if quick else 30, n_rev=6 if quick else 8,
                               progress=lambda it: tqdm(it, desc=desc, leave=False))
    load = load_note()
    plot_confusions(res, out)
    _write(out, "classifier.json", res)
    return res, load


_CLASSIFIER_COLUMNS = [
    ("conditions", "the simulated test set: `train-like` = speeds, loads and tire inside the "
     "training ranges; `held-out speed+load` = speeds and loads outside them; `held-out low "
     "speed` = below the training speeds; `second tire` = another tire's rig model"),
    ("slip", "`low` = free rolling and gentle braking, `high` = strong braking or cornering "
     "slip (the signal changes with slip)"),
    ("CNN, fuzzy", "share of single revolutions whose surface the classifier gets right"),
    ("CNN, mean of the last 3 revolutions", "the same when the CNN's class probabilities of 3 "
     "consecutive revolutions are averaged"),
    ("revolutions", "number of revolutions in the set"),
    ("worst set", "the lowest accuracy over the held-out sets (the target is on it)"),
    ("DSP", "the signal processing from the raw accelerations to the CNN's spectrogram"),
    ("ONNX", "the CNN run by ONNX Runtime on one thread"),
    ("mg/sqrt(Hz)", "density of white sensor noise added to the accelerometer signal"),
    ("per class (recall)", "share of the revolutions of that true surface classified as it"),
]


def _classifier_section(out: Path, quick: bool) -> str:
    from tirenet.bench.classifier import format_classifier

    ckpt = _checkpoint()
    res, load = _bench_classifier(ckpt, out, quick, "classifier sets")
    card = res["card_metrics"]
    return "\n".join([
        "## Intelligent tire: road-surface classifiers",
        "",
        f"Checkpoint `{ckpt.name}` (CNN on pre-trailing spectrograms, classes "
        f"{', '.join(res['classes'])}, and the paper's fuzzy "
        f"classifier fitted on the same training runs; card: CNN accuracy on the validation "
        f"runs that chose its epoch, {100 * card['cnn_selection_accuracy_low_slip']:.1f} % low slip / "
        f"{100 * card['cnn_selection_accuracy_high_slip']:.1f} % high slip, optimistic). Freshly "
        "simulated held-out conditions, per revolution (`tirenet bench classifier`); the "
        f"timings (ms per revolution, simulator speed) are wall-clock times at {load}.",
        "",
        format_classifier(res),
        "",
        _columns(_CLASSIFIER_COLUMNS, "Columns and abbreviations"),
        "",
        "![confusion matrices](classifier_confusion.png)",
        "",
    ] + _paper5_classifier_lines(out, quick) + _spread_classifier_lines(out, quick))


def _spread_classifier_lines(out: Path, quick: bool) -> list[str]:
    """The checkpoints trained over the real-world spread, on its held-out sets."""
    from tirenet.bench.classifier_spread import format_spread, run_spread_bench
    from tirenet.bench.results import load_note
    from tirenet.checkpoint import SPREAD5_SURFACE_CNN, SPREAD_SURFACE_CNN
    from tirenet.seeds import report_seeds

    lines = ["### Over real-world spread: tire sizes, speed, pressure, load, sensor noise", "",
             "Trained on six tire sizes, 20-140 km/h, 2.5-7 kN, 1.8-3.0 bar and 5-10 mg/sqrt(Hz) of "
             "sensor noise; each set below is held out on one axis (sizes 225/45R17 and 185/60R14, "
             "140-160 km/h, 1.6-1.8 and 3.0-3.2 bar); a decision per 3 revolutions (causal, the "
             "product of their probabilities) as a car acts, per-revolution figures beside it "
             "(`tirenet bench classifier --spread`"
             f"{'; --quick: 2 report seeds, 1 run per class' if quick else ', the 20 report seeds'}).",
             ""]
    for ckpt, sub in ((SPREAD_SURFACE_CNN, "classifier_spread7"), (SPREAD5_SURFACE_CNN, "classifier_spread5")):
        res = run_spread_bench(_checkpoint(ckpt), seeds=report_seeds(2 if quick else None),
                               runs_per_class=1 if quick else 3, runs_per_class_high=1 if quick else 2,
                               progress=functools.partial(tqdm, desc=f"classifier spread ({ckpt.name})",
                                                          leave=False))
        (out / sub).mkdir(parents=True, exist_ok=True)
        _write(out / sub, "classifier_spread.json", res)
        lines += [f"#### `{ckpt.name}` ({len(res['classes'])} classes; timings at {load_note()})", "",
                  format_spread(res), ""]
    return lines


def _paper5_classifier_lines(out: Path, quick: bool) -> list[str]:
    """The same bench on the checkpoint trained on the paper's five surfaces only."""
    from tirenet.bench.classifier import format_classifier
    from tirenet.checkpoint import PAPER5_SURFACE_CNN

    res, load = _bench_classifier(_checkpoint(PAPER5_SURFACE_CNN), out / "classifier_paper5", quick,
                                  "classifier sets (paper's 5)")
    return [
        f"### The paper's own problem: `{PAPER5_SURFACE_CNN.name}` (its five surfaces only)",
        "",
        "The same bench on the checkpoint trained on smooth, regular and rough asphalt, wet "
        "asphalt and gravel (the paper's section 7). `benchmarks/classifier_ceiling.py` bounds "
        "the accuracy on the three dry asphalts, which the rig separates only by texture level, "
        "by that of a classifier that knew each run's texture level exactly (its figure in "
        "BENCHMARKS.md, not measured by this report). Columns "
        f"as above; timings at {load}.",
        "",
        format_classifier(res),
        "",
        "![confusion matrices](classifier_paper5/classifier_confusion.png)",
        "",
    ]


def _fusion_part(args: tuple) -> tuple[dict, float]:
    """One run of the fusion section and its wall time [s]: the random cycles or the fixed
    cycle's population run (report seeds; 2 with ``quick``), or the one fixed cycle of the
    figures (``cfg``)."""
    from tirenet.bench.fusion import run_fusion_bench, run_fusion_population
    from tirenet.seeds import report_seeds

    which, quick, cfg = args
    t0 = time.perf_counter()
    if which == "random":
        from tirenet.bench.fusion_cycles import run_cycle_population

        res = run_cycle_population(_checkpoint(), seeds=report_seeds(2) if quick else None)
    elif which == "population":
        res = run_fusion_population(_checkpoint(), seeds=report_seeds(2) if quick else None)
    else:
        res = run_fusion_bench(_checkpoint(), cfg)
    return res, time.perf_counter() - t0


def _fusion_section(out: Path, quick: bool) -> str:
    from tirenet.bench.fusion import CycleConfig, format_fusion, plot_fusion
    from tirenet.bench.results import load_note

    from tirenet.bench.fusion import format_fusion_population
    from tirenet.bench.fusion_cycles import format_cycle_population
    from tirenet.seeds import REPORT_SEEDS

    # 20 s segments even with quick: shorter ones spin the cycle's car; the one-cycle run of
    # the figures on the first report seed, the nominal car (the population table is the
    # headline)
    cfg = replace(CycleConfig(), seed=REPORT_SEEDS[0])
    from tirenet.parallel import map_cases

    # the random cycles are the headline; the fixed-cycle population run and the
    # one-cycle run follow: three tasks of the engine with --workers
    parts = [("random", quick, cfg), ("population", quick, cfg), ("cycle", quick, cfg)]
    (rnd, rnd_wall), (pop, pop_wall), (res, wall) = map_cases(_fusion_part, parts,
                                                              workers=_workers(1))
    load = load_note()
    _write(out, "fusion_cycles.json", rnd)
    _write(out, "fusion_population.json", pop)
    plot_fusion(res, out / "fusion_cycle.png")
    _write(out, "fusion.json", res)
    fused, tg = res["scores"]["fused"], res["targets"]

    def worst(key: str) -> float | None:
        vals = fused[key]
        return None if any(v is None for v in vals) else max(vals)

    def verdict(v: float | None, limit: float) -> str:
        return "**MISSED**" if v is None or v > limit else "met"

    first, settle = worst("first_entry_s"), worst("reconverge_s")
    txt = lambda v: "never" if v is None else f"{v:.2f} s"  # noqa: E731
    targets = [
        "| target | measured (fused) | target | met |", "|---|---|---|---|",
        f"| within +/-10 % of the true friction | {100 * fused['within_frac']:.1f} % of the cycle | "
        f">= {100 * tg['within_frac']:.0f} % | "
        f"{'met' if fused['within_frac'] >= tg['within_frac'] else '**MISSED**'} |",
        f"| first inside after a surface change (worst change) | {txt(first)} | "
        f"<= {tg['reconverge_s']:.0f} s | {verdict(first, tg['reconverge_s'])} |",
        f"| settled (inside to the segment's end) after a change (worst change) | {txt(settle)} | "
        f"<= {tg['reconverge_s']:.0f} s | {verdict(settle, tg['reconverge_s'])} |",
    ]
    return "\n".join([
        "## Integrated friction estimate over a drive cycle",
        "",
        "### Random cycles on population plants (headline)",
        "",
        ("`tirenet bench fusion --seeds 1000 1001`: a smoke run on 2 report seeds, not a reported "
         "figure" if quick else "`tirenet bench fusion`: one random cycle (`tirenet.bench.cycles`) "
         "per report seed, each driving its own population plant") + f" ({rnd_wall:.0f} s wall time).",
        "",
        format_cycle_population(rnd),
        "",
        "### The fixed cycle on population plants",
        "",
        ("`tirenet bench fusion --cycle fixed --seeds 1000 1001`: a smoke run on 2 report seeds, not "
         "a reported figure" if quick else "`tirenet bench fusion --cycle fixed`: the 20 report seeds, "
         "each driving its own population plant") + f" ({pop_wall:.0f} s wall time at {load}).",
        "",
        format_fusion_population(pop),
        "",
        f"### The fixed cycle, nominal car, report seed {REPORT_SEEDS[0]} (the figures)",
        "",
        f"{len(cfg.route)} segments of {cfg.segment_s:.0f} s at {cfg.speed_kmh:.0f} km/h "
        f"({', '.join(cfg.route)}), each with free rolling, gentle braking, hard braking and "
        "cornering; "
        + ("force and slip inputs from the vehicle-state observers on simulated production "
           "sensors" if cfg.force_source == "observers" else
           f"force noise {100 * cfg.force_noise_frac:.0f} % of Fz")
        + f" (`tirenet bench fusion --cycle fixed --seed {REPORT_SEEDS[0]} --plant nominal`; "
        f"{wall:.0f} s wall time at {load}).",
        "",
        format_fusion(res),
        "",
        *targets,
        "",
        _columns([
            ("estimator", "`fx`/`fy` = tirenet's real-time brush estimator on the longitudinal / "
             "lateral force of the front-left wheel alone (its last valid value held between "
             "excitations); `classifier` = the surface CNN's class probabilities mapped to "
             "friction; `fused` = the fusion of all three (`tirenet.estimation.fusion`)"),
            ("within +/-10 %", "share of the cycle's time with the estimate within +/-10 % of "
             "the true peak friction"),
            ("RMSE", "root-mean-square error of the friction estimate over the cycle [-]"),
            ("first inside", "seconds after each of the four surface changes until the "
             "estimate first enters +/-10 %"),
            ("settled", "seconds after each change until it enters +/-10 % and stays inside to "
             "the segment's end; 'never' = it was outside at the end"),
            ("dominant source share", "share of the time each source carries the largest "
             "weight in the fusion"),
        ]),
        "",
        "![fusion](fusion_cycle.png)",
        "",
    ])


_ABS_COLUMNS = [
    ("case", "the road and the initial speed: one surface `@ km/h`, or `before->after` with the "
     "friction jump at 15 m"),
    ("ratio cells", "stopping distance / bound of the plant actually driven (1.000 = the bound: "
     "the stop at the road's peak friction on both axles, `tirenet.vehicle.stopping_bound`), "
     "median over the seeds [bootstrap 90 % interval of the median] and the worst seed"),
    ("seeds", "report seeds (`tirenet.seeds.REPORT_SEEDS`); each drives its own population "
     "plant (`tirenet.vehicle.plants.plant_for_seed`) with the car's sensors; the estimators "
     "and controllers keep the nominal car and tire"),
]


def _abs_section(out: Path, quick: bool) -> str:
    from tirenet.bench.abs_eval import format_abs, plot_abs, quick_seeds, run_abs_eval

    if quick:
        res = run_abs_eval(surfaces=("dry_asphalt", "packed_snow"), seeds=quick_seeds(),
                           speeds_kmh=(100.0,), workers=_workers(1))
    else:
        res = run_abs_eval(workers=_workers(os.cpu_count() or 1))
    figs = plot_abs(res, out)
    _write(out, "abs.json", res)
    labels = [r["controller"] if r["friction_info"] is None else f"{r['controller']}/{r['friction_info']}"
              for r in res["cases"]]
    cmd = ("tirenet eval abs --quick --surfaces dry_asphalt packed_snow" if quick
           else "tirenet eval abs --friction-info estimated oracle")
    return "\n".join(["## ABS: Bosch-style against friction-aware", "",
                      f"`tirenet/ABS-v0` (`{cmd}`)" + (": a smoke run on 3 seeds, not a reported "
                                                      "figure." if quick else "."), "",
                      format_abs(res), "", _columns(_ABS_COLUMNS), "", _names(labels), ""]
                     + [f"![abs]({Path(f).name})" for f in figs] + [""])


_ESC_COLUMNS = [
    ("plants passing FMVSS 126", "plants (one per seed, `plant_for_seed`) on which every "
     "amplitude (1.5A..6.5A, A the plant's steering amplitude at 0.3 g) passes in both "
     "first-lobe directions / plants run"),
    ("YRR 1.0 s / 1.75 s", "yaw-rate ratio: the yaw rate 1.0 s / 1.75 s after the end of the "
     "steer over its first peak (FMVSS 126 limits: <= 0.35 / <= 0.20); per plant the worst "
     "(largest) ratio, then median [bootstrap 90 % interval] (worst) over the plants"),
    ("lat. disp.", "lateral displacement of the centre of gravity 1.07 s after the steer "
     "began (>= 1.83 m required for amplitudes from 5A on); per plant the smallest at >= 5A"),
    ("max abs(beta)", "the largest vehicle sideslip angle [deg]"),
    ("failing plants by criterion", "how many plants fail each criterion (lateral "
     "displacement, yaw-rate ratios, spin)"),
]


def _esc_section(out: Path, quick: bool) -> str:
    from tirenet.bench.esc_eval import format_esc, format_esc_cases, plot_esc, run_esc_eval

    from tirenet.bench.esc_eval import QUICK_AMPLITUDES, QUICK_SEEDS

    kw: dict[str, Any] = ({"amplitude_factors": QUICK_AMPLITUDES, "seeds": QUICK_SEEDS,
                           "workers": _workers(1)} if quick
                          else {"workers": _workers(os.cpu_count() or 1)})
    res = run_esc_eval(**kw)
    figs = plot_esc(res, out)
    _write(out, "esc.json", res)
    ctrls = list(dict.fromkeys(x["controller"] for x in res["cases"]))
    link = _appendix(out, "esc_cases", "ESC: every FMVSS 126 case",
                     "One row per surface, controller, first-lobe direction and amplitude factor "
                     "(`tirenet eval esc`); columns as in the report's ESC section.",
                     format_esc_cases(res), res["cases"])
    md = ["## ESC: FMVSS 126 sine with dwell", "",
          "`tirenet/ESC-v0`, 80 km/h, dry asphalt and packed snow (`tirenet eval esc"
          + (" --quick`): a smoke run on 2 seeds, not a reported figure." if quick else "`)."), "",
          format_esc(res, per_case=False), "",
          f"Every case ({len(res['cases'])} rows): {link}.", "",
          _columns(_ESC_COLUMNS), "", _names(ctrls), ""] + [f"![esc]({Path(f).name})" for f in figs] + [""]
    return "\n".join(md + _lane_change_part(out, quick))


def _lane_change_part(out: Path, quick: bool) -> list[str]:
    """ISO 3888-2 lane change: the full run sweeps the CLI's speeds; the quick run a 5 km/h
    grid around the passing speeds."""
    from tirenet.bench.esc_eval import QUICK_SEEDS
    from tirenet.bench.lane_change import (DEFAULT_SPEEDS_KMH, format_lane_change, plot_lane_change,
                                           run_lane_change)
    from tirenet.seeds import REPORT_SEEDS

    speeds: dict[str, tuple[float, ...]]
    if quick:
        speeds = {"dry_asphalt": (40.0, 45.0, 50.0, 55.0), "packed_snow": (25.0, 30.0, 35.0, 40.0)}
        ctrls: tuple[str, ...] = ("none", "aware")
        seeds: tuple[int, ...] = QUICK_SEEDS[:1]
        grid = ("Quick run: a 5 km/h grid around the passing speeds (the full report sweeps "
                "30..100 km/h on dry asphalt and 20..70 km/h on packed snow, as "
                "`tirenet eval esc --manoeuvre iso3888_2` and BENCHMARKS.md do).")
    else:
        speeds = {s: DEFAULT_SPEEDS_KMH[s] for s in ("dry_asphalt", "packed_snow")}
        ctrls = ("none", "unaware", "aware", "aware_estimated")
        seeds = REPORT_SEEDS
        grid = ("The entry speeds of `tirenet eval esc --manoeuvre iso3888_2` (the sweep behind "
                "BENCHMARKS.md's figures).")
    res = run_lane_change(controllers=ctrls, speeds_kmh=speeds, seeds=seeds, workers=_workers(1))
    figs = plot_lane_change(res, out)
    _write(out, "esc_iso3888_2.json", res)
    return ["### ESC: ISO 3888-2 obstacle-avoidance lane change", "",
            f"Preview driver, accelerator released at the entry gate. {grid}", "",
            format_lane_change(res), "",
            _columns([
                ("highest passing entry speed", "the highest entry speed run that passes"),
                ("passes every speed up to", "the highest speed run such that it and every "
                 "lower speed run pass"),
                ("pass / N hit", "a run passes when the body crosses none of the six cone "
                 "lines; otherwise the number of cone lines crossed (`spun`: the car spun, "
                 "`off`: it left the course)"),
                ("exit speed", "speed at the exit gate"), ("max |beta|", "largest sideslip angle"),
            ]), "", _names(ctrls), ""] + [f"![iso3888-2]({Path(f).name})" for f in figs] + [""]


_COMPARE_COLUMNS = [
    ("case", "ABS: `surface @speed` (a uniform road from that speed [km/h]) or `before->after @100` "
     "(the jump-mu road, jump at 15 m); ESC: the FMVSS 126 sine with dwell at 80 km/h, every "
     "criterion or the yaw-rate criteria only"),
    ("ABS cells", "stopping distance / bound of the plant driven: median [min-max] over every run "
     "of the column (rule-based: the plants, one per seed; learned: plants x checkpoints, one "
     "checkpoint per training seed); `no stop`: a stop that did not end within the episode"),
    ("ESC cells", "plants on which every amplitude passes in both first-lobe directions / plants "
     "(learned: plants x checkpoints, [range of the pass rate over the checkpoints])"),
    ("Bosch (ESC: rule-based unaware)", "the Bosch-style ABS; in the ESC rows the rule-based "
     "friction-unaware ESC (`unaware`)"),
    ("estimated / oracle", "the friction the controller sees: the real-time estimate (what a car "
     "has) or the plant's true peak (a labelled reference, no car has it)"),
    ("not built", "no such controller exists in `checkpoints/` (no learned ESC on the estimated "
     "friction, no learned friction-unaware ESC); `-`: it exists but has no result in this run"),
]


def _policy_section(out: Path, quick: bool) -> str:
    from tirenet.bench.compare import QUICK_AMPLITUDES, format_comparison, run_comparison
    from tirenet.bench.policy_eval import format_policy_eval, plot_policy_eval
    from tirenet.checkpoint import DEFAULT_SURFACE_CNN as DEFAULT_CNN
    from tirenet.seeds import REPORT_SEEDS

    root = DEFAULT_CNN.parent
    res = run_comparison(quick=quick, root=root, workers=_workers(1 if quick else (os.cpu_count() or 1)))
    ab, esc, pol, table = res["abs"], res["esc"], res["policies"], res["table"]
    figs = plot_policy_eval(ab, out)
    _write(out, "abs_policies.json", ab)
    _write(out, "compare.json", {"table": table, "policies": pol, "abs_seeds": ab["seeds"],
                                 "esc_seeds": esc["seeds"], "quick": quick})
    used = [n for g in pol["abs"].values() for n in g]
    abs_seeds, esc_seeds = " ".join(map(str, ab["seeds"])), " ".join(map(str, esc["seeds"]))
    surfaces = list(dict.fromkeys(r["surface"] for r in ab["cases"] if r["surface_after"] is None))
    speeds = "/".join(f"{v:.0f}" for v in ab["speeds_kmh"])
    smoke = (f": a smoke run (ABS on {', '.join(surfaces)} only at {speeds} km/h and every jump, report "
             f"seeds {abs_seeds}; ESC report seeds {esc_seeds}, amplitudes "
             f"{', '.join(f'{a:g}A' for a in QUICK_AMPLITUDES)}), not a "
             "reported figure" if quick else
             f" (the {len(REPORT_SEEDS)} report seeds, each driving its own population plant; ABS at "
             f"{speeds} km/h, jumps at {ab['jump_speed_kmh']:.0f} km/h)")
    md = ["## Learned and rule-based controllers: one comparison table", "",
          f"Every controller on held-out plants{smoke}. Checkpoints found by their cards' `env_id` and "
          f"`friction_info` (`tirenet.bench.compare.find_policies`): ABS {', '.join(used) or 'none'}; "
          f"ESC {', '.join(n for g in pol['esc'].values() for n in g) or 'none'} "
          f"(`tirenet eval compare{' --quick' if quick else ''}`; the table also as JSON: "
          "[compare.json](compare.json)).", "",
          format_comparison(table), "", _columns(_COMPARE_COLUMNS), "",
          "### Learned ABS (stable-baselines3) against rule-based, with its targets", "",
          f"`tirenet eval abs --learned-aware ... --learned-unaware ... --learned-aware-estimated ... "
          f"--friction-info estimated oracle --surfaces {' '.join(surfaces)} --speeds "
          f"{' '.join(f'{v:.0f}' for v in ab['speeds_kmh'])} --seeds {abs_seeds}`.", "",
          format_policy_eval(ab), "",
          _columns(_ABS_COLUMNS[:1] + [
              ("ratio cells", "stopping distance / bound of the plant driven, mean +- "
               "std: a learned controller over its checkpoints (one per training seed; "
               "each checkpoint's figure is its mean over the seeds), a rule-based one "
               "over the seeds (report seeds, each driving its own population plant); "
               "`n` = how many"),
              ("gap to friction-aware", "(learned aware - rule-based friction-aware) / "
               "rule-based friction-aware, on the same friction information"),
              ("vs Bosch", "% shorter than the Bosch-style ABS (jump cases only)"),
          ]), "", _names(["bosch", "friction_aware/estimated", "friction_aware/oracle", "learned_unaware",
                          "learned_aware"]), ""]
    md += [f"![policies]({Path(f).name})" for f in figs] + [""]
    return "\n".join(md + _learned_esc_lines(out, esc))


def _learned_esc_lines(out: Path, res: dict[str, Any]) -> list[str]:
    """The FMVSS 126 series behind the table's ESC rows (learned ESC beside the rule-based
    controllers on the same plants)."""
    from tirenet.bench.esc_eval import format_esc_cases
    from tirenet.bench.esc_policy import format_esc_policy
    from tirenet.bench.results import load_note

    _write(out, "esc_policies.json", res)
    if not res.get("checkpoints"):
        return ["### ESC", "", "No learned ESC checkpoints under `checkpoints/`; the table's ESC rows are "
                "the rule-based controllers only (their full tables are in the ESC section).", ""]
    link = _appendix(out, "esc_policy_cases", "Learned ESC: every FMVSS 126 case",
                     "One row per surface, controller, first-lobe direction and amplitude factor "
                     "(`tirenet eval esc --learned-aware ...`); columns as in the report's ESC section.",
                     format_esc_cases(res), res["cases"])
    return ["### Learned ESC (stable-baselines3 PPO), FMVSS 126 sine with dwell", "",
            f"Policies: {', '.join(res['checkpoints'])}, friction-aware (oracle friction), 80 km/h "
            "(held out of training), beside the rule-based ESC on the same plants "
            "(`tirenet eval esc --learned-aware ...`).", "", format_esc_policy(res, per_case=False), "",
            f"Every case ({len(res['cases'])} rows): {link}.", "",
            _columns([
                ("checkpoint", "`learned_aware@<folder>`: the friction-aware policy of that "
                 "checkpoint folder"),
                ("env steps, training steps/s, training wall", "from the checkpoint's card: "
                 "environment steps of its training, their rate and the training's wall time "
                 "(other jobs shared the machine while they trained; the card's numbers, not "
                 f"this run's; this run ended at {load_note()})"),
            ] + _ESC_COLUMNS[1:]), "", _names(["unaware", "aware", "aware_estimated"]), ""]


def _observer_section(out: Path, quick: bool) -> str:
    from tirenet.bench.observers import (OBSERVER_COLUMNS, format_observers, plot_observers,
                                         run_observer_bench)

    from tirenet.bench.observers import format_observer_population, run_observer_population
    from tirenet.seeds import REPORT_SEEDS, report_seeds

    surfaces = ("dry_asphalt",) if quick else ("dry_asphalt", "packed_snow")
    pop = run_observer_population(seeds=report_seeds(1) if quick else None, surfaces=surfaces,
                                  workers=_workers(1))
    _write(out, "observers_population.json", pop)
    res = run_observer_bench(surfaces=surfaces, seed=REPORT_SEEDS[0])
    figs = plot_observers(res, out)
    _write(out, "observers.json", res)
    return "\n".join(["## Vehicle-state observers", "",
                      "### On population plants (headline)", "",
                      ("`tirenet bench observers --seeds 1000 --surfaces dry_asphalt`: a smoke run on "
                       "one report seed, not a reported figure." if quick else
                       "`tirenet bench observers`: the 20 report seeds, each driving its own "
                       "population plant."), "",
                      format_observer_population(pop), "",
                      f"### Nominal car, report seed {REPORT_SEEDS[0]} (the figures)", "",
                      "Production-grade simulated sensors -> observer chain "
                      "(`tirenet bench observers`); one row per manoeuvre/surface, errors of the "
                      "estimates against the simulator's truth.", "",
                      format_observers(res), "",
                      _columns([(h, w) for _, h, w in OBSERVER_COLUMNS]), "",
                      "Figures (estimate against truth, one per run):", ""]
                     + [f"![observers {Path(f).stem}]({Path(f).name})" for f in figs] + [""])


SECTIONS: dict[str, Section] = {
    "table3": _table3_section,
    "speed": _speed_section,
    "classifier": _classifier_section,
    "fusion": _fusion_section,
    "abs": _abs_section,
    "policies": _policy_section,
    "esc": _esc_section,
    "cmbs": _cmbs_section,
    "observers": _observer_section,
}
"""Report sections in order: name -> function(out_dir, quick) returning Markdown."""

_LINK = re.compile(r"(!?\[[^\]\n]*\]\()([^)\s]+)(\))")


def _is_local(target: str) -> bool:
    return not (target.startswith(("#", "/", "mailto:")) or "://" in target)


def _prefix_links(md: str, prefix: str) -> str:
    """Prefix every relative link target of ``md`` (markdown links and images) with ``prefix/``."""
    return _LINK.sub(lambda m: m.group(1) + (f"{prefix}/{m.group(2)}" if _is_local(m.group(2))
                                             else m.group(2)) + m.group(3), md)


def check_links(folder: str | Path) -> list[str]:
    """Relative links (``[text](file)``, ``![alt](file)``) of every ``.md`` file under
    ``folder`` whose target does not exist.

    Parameters
    ----------
    folder : path
        A report folder.

    Returns
    -------
    list of str
        ``"<md file>: <target>"`` per broken link (empty when every link resolves); a
        ``#fragment`` is ignored, web and absolute links are not checked.
    """
    folder = Path(folder)
    broken = []
    for md in sorted(folder.rglob("*.md")):
        for m in _LINK.finditer(md.read_text(encoding="utf-8")):
            target = m.group(2).split("#", 1)[0]
            if target and _is_local(m.group(2)) and not (md.parent / target).exists():
                broken.append(f"{md.relative_to(folder)}: {m.group(2)}")
    return broken


@dataclass
class _Status:
    state: str = "not run yet"   # "running", "done", "failed", "figure check failed"
    error: str = ""              # "<exception type>: <first line>" of a failed section
    seconds: float | None = None
    load: str = ""
    markdown: str = ""
    problems: list[str] = field(default_factory=list)


@dataclass
class ReportResult:
    """What :func:`reproduce` wrote.

    Attributes
    ----------
    path : Path
        ``<out>/README.md``.
    failed : dict of str to str
        Section name (or ``"links"``) -> why it failed; empty when everything passed.
    """

    path: Path
    failed: dict[str, str]

    @property
    def ok(self) -> bool:
        """True when no section failed and every link resolves."""
        return not self.failed


def _run_section(name: str, fn: Section, out: Path, quick: bool, workers: int | None = None) -> _Status:
    global _WORKERS
    from tirenet.bench.figures import collect_figure_problems
    from tirenet.bench.results import load_note

    _WORKERS = workers
    sub = out / name
    sub.mkdir(parents=True, exist_ok=True)
    (sub / "error.txt").unlink(missing_ok=True)     # this section's own, from an earlier run
    st = _Status(state="running")
    t0 = time.perf_counter()
    with collect_figure_problems() as problems:
        try:
            md = fn(sub, quick)
            st.state = "done"
        except Exception as e:      # noqa: BLE001 - recorded in the report, the rest stands
            (sub / "error.txt").write_text(traceback.format_exc(), encoding="utf-8")
            first = (str(e).strip().splitlines() or [""])[0]
            md = (f"## Section `{name}`: FAILED\n\nThe section raised `{type(e).__name__}: {first}` "
                  f"after {time.perf_counter() - t0:.1f} s, so its results are missing from this report. "
                  "Traceback: [error.txt](error.txt). The other sections are unaffected.\n")
            st.state = "failed"
            st.error = f"{type(e).__name__}: {first}"
    _WORKERS = None
    st.seconds = time.perf_counter() - t0
    st.load = load_note()
    st.problems = list(dict.fromkeys(problems))     # one line per distinct problem
    if st.problems:
        md += ("\n**Figure check failed** (text outside the canvas or overlapping tick labels, "
               "`tirenet.bench.figures.figure_problems`):\n\n"
               + "\n".join(f"- {p}" for p in st.problems) + "\n")
        if st.state == "done":
            st.state = "figure check failed"
    md += f"\n_section `{name}`: {st.seconds:.1f} s wall time; at its end {st.load}_\n"
    st.markdown = _prefix_links(md, name)
    return st


def _write_index(out: Path, names: list[str], status: dict[str, _Status], quick: bool,
                 t_start: float, extra: Iterable[str] = (), workers: int | None = None,
                 from_sweep: str | None = None) -> Path:
    from tirenet.bench.results import load_note

    rows = ["| section | status | wall time [s] | machine load at its end |", "|---|---|---|---|"]
    for n in names:
        st = status[n]
        secs = "" if st.seconds is None else f"{st.seconds:.1f}"
        rows.append(f"| [{n}](#{n}) | {st.state} | {secs} | {st.load} |")
    head = [
        "# tirenet report",
        "",
        f"tirenet {__version__}, Python {platform.python_version()} on {platform.machine()}, "
        f"{'quick run' if quick else 'full run'}, {time.perf_counter() - t_start:.0f} s so far; "
        f"{load_note()} when this file was written. Generated by `tirenet reproduce"
        f"{' --quick' if quick else ''}{f' --workers {workers}' if workers else ''}"
        f"{f' --from-sweep {from_sweep}' if from_sweep else ''}`. Timings are wall-clock times on this machine: "
        "a load average above the CPU count means they shared the cores with other work."
        + (f" The sections ran at the same time on {workers} workers (this process and "
           f"{workers - 1} Ray worker{'s' if workers > 2 else ''}; the `speed` section first and alone), "
           "so their wall times overlap and each includes waiting for a CPU."
           if workers and workers > 1 else ""),
        "",
        "Each section's figures, JSON results and appendices are in its own folder "
        "(`<section>/`). This file is rewritten after every section.",
        "",
        *rows,
        "",
        *extra,
    ]
    body = []
    for n in names:
        if status[n].markdown:
            body += [f'<a id="{n}"></a>', "", status[n].markdown]
    path = out / "README.md"
    tmp = out / "README.md.tmp"
    tmp.write_text("\n".join(head + body), encoding="utf-8")
    tmp.replace(path)
    return path


_EXPECTED_S = {
    True: {"policies": 75.8, "fusion": 51.6, "esc": 17.6, "classifier": 16.7, "abs": 10.6,
           "observers": 8.2, "cmbs": 6.8, "table3": 5.9},
    False: {"policies": 1813.5, "esc": 1067.6, "fusion": 466.9, "abs": 259.9, "classifier": 203.2,
            "observers": 144.2, "cmbs": 24.2, "table3": 7.8},
}
"""Expected wall time [s] of each section, quick (True) and full (False) report: the serial
runs' section times on this 2-core machine (quick: ae2f169, full: 00bc98c; BENCHMARKS.md,
"Session 13: the quick report with this process as one of the workers" and "Session 12: the
full report on 2 workers, its serial run, and what caps the ratio here"). A parallel report
takes its sections longest first; sections not listed go last. Only the order matters (it
sets how well the workers' finishing times even out), never a number of the report. Refresh
these times when a section's cost changes much (a stale order left a 17 s section last)."""


def _longest_first(names: list[str], quick: bool) -> list[str]:
    """``names`` in the order a parallel report takes them (:data:`_EXPECTED_S`)."""
    t = _EXPECTED_S[bool(quick)]
    return sorted(names, key=lambda n: -t.get(n, -1.0))


def _section_task(name: str, fn: Section, out: Path, quick: bool) -> _Status:
    """One section in a Ray worker, its case loops in this worker (no nested tasks, see the
    module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    return _run_section(name, fn, out, quick, 1)


def _run_parallel(names: list[str], fns: dict[str, Section], out: Path, quick: bool, workers: int,
                  status: dict[str, _Status], write: Callable[[], Path]) -> None:
    """The sections on ``workers`` CPUs: this process is one worker, a local Ray instance
    with ``workers - 1`` CPUs the others (``speed`` first, alone, in this process);
    ``status`` updated and ``write`` called as each one ends.

    Every worker takes the next section of one queue (longest expected first) when it is
    free. This process starts on the first section at once, while Ray starts (about 4 s)
    and its first worker process imports tirenet (about 1 s): the fixed cost of the engine
    that kept the quick report under 1.8x on 2 CPUs (BENCHMARKS.md, "reproduce --workers
    2"). The section in this process runs in a thread, the Ray side in the main thread;
    both update ``status`` under one lock. A section's exception is its own failure, as
    serially (on Ray, a ``SystemExit`` in a section too: it returns as a lost worker); what
    escapes the thread (``SystemExit``, ``KeyboardInterrupt``, a failed write) stops the
    report and is raised here, the Ray side's sections cancelled; an error of the Ray side
    (its start, a submit) is raised once the thread's section has ended, and no further
    section starts.
    """
    import threading

    from tirenet.parallel import ray_session

    if "speed" in names:      # timings: before Ray starts and alone
        status["speed"] = _run_section("speed", fns["speed"], out, quick, 1)
        write()
    todo = _longest_first([n for n in names if n != "speed"], quick)
    if not todo:
        return
    lock = threading.Lock()
    stop = threading.Event()                 # set: no worker takes another section
    errors: list[BaseException] = []         # what escaped the thread (a section's own are caught)

    def claim() -> str | None:
        with lock:
            if not todo or stop.is_set():
                return None
            n = todo.pop(0)
            status[n].state = "running"
            write()
            return n

    def finish(n: str, st: _Status) -> None:
        with lock:
            status[n] = st
            write()

    def here() -> None:
        try:
            while (n := claim()) is not None:
                finish(n, _section_task(n, fns[n], out, quick))
        except BaseException as exc:   # a section's own exceptions are caught inside it (as
            # serially); what escapes (SystemExit, KeyboardInterrupt, a failed write) stops the report
            with lock:
                errors.append(exc)
                stop.set()

    local = threading.Thread(target=here, name="tirenet-report-section", daemon=True)
    local.start()
    try:
        with ray_session(None, workers - 1) as ray:
            task = ray.remote(num_cpus=1, max_retries=0)(_section_task)
            refs: dict[Any, str] = {}

            def submit() -> None:
                n = claim()
                if n is not None:
                    refs[task.remote(n, fns[n], out, quick)] = n

            for _ in range(workers - 1):
                submit()
            try:
                _collect(ray, refs, errors, finish, submit)
            finally:
                for ref in refs:             # stopped early: on a cluster that outlives this
                    ray.cancel(ref, force=True)   # call, no section of ours keeps running
        while local.is_alive() and not errors:
            local.join(timeout=0.5)
    except Exception:
        stop.set()                           # Ray failed here (its start, a submit, a write): the
        local.join()                         # thread's section ends and is recorded, then the error
        raise
    finally:
        stop.set()          # however the Ray side ended (done, an error, an interrupt), the
        # thread takes no further section (a daemon: an interrupt does not wait for it)
    if errors:
        raise errors[0]


def _collect(ray: Any, refs: dict[Any, str], errors: list[BaseException],
             finish: Callable[[str, _Status], None], submit: Callable[[], None]) -> None:
    """The Ray side of :func:`_run_parallel`: each finished section recorded and the next one
    submitted, until none is left or the thread has stopped the report (``errors``)."""
    while refs and not errors:
        ready, _ = ray.wait(list(refs), num_returns=1, timeout=0.5)
        for ref in ready:
            n = refs.pop(ref)
            try:
                st = ray.get(ref)
            except ray.exceptions.RayError as exc:     # the worker died (the section's own
                # exceptions are caught inside it, as serially)
                first = (str(exc).strip().splitlines() or [""])[0]
                st = _Status(state="failed", error=f"{type(exc).__name__}: {first}",
                             markdown=f"## Section `{n}`: FAILED\n\nIts Ray worker was lost: "
                                      f"`{first}`.\n")
            finish(n, st)
            submit()


def reproduce(out: str | Path = "report", *, quick: bool = False,
              only: list[str] | None = None, workers: int | None = None,
              from_sweep: str | Path | None = None) -> ReportResult:
    """Run the sections and write ``<out>/README.md`` after each; see the module docstring.

    Parameters
    ----------
    out : path
        Output folder (created); each section writes into ``<out>/<section>/``.
    quick : bool
        Fewer seeds and points (a smoke run, minutes -> seconds).
    only : list of str, optional
        Run only these sections (names in :data:`SECTIONS`).
    workers : int, optional
        None: the sections in order, as before. 1: every section and case in this process.
        N >= 2: on N workers, this process and N - 1 of the sweep engine's Ray (module docstring); same numbers.
    from_sweep : path, optional
        A Parquet table of ``tirenet sweep eval``: the report is its section ``sweep`` (one
        figure per metric over the axes), plus the sections of ``only`` if given.

    Returns
    -------
    ReportResult
        The README path and the failed sections (a failing section does not stop the others).
    """
    from functools import partial

    out = Path(out).resolve()      # absolute: Ray workers write into it too
    out.mkdir(parents=True, exist_ok=True)
    fns: dict[str, Section] = dict(SECTIONS)
    if from_sweep is not None:
        from tirenet.sweep.figures import check_sweep_table

        check_sweep_table(from_sweep)
        fns["sweep"] = partial(_sweep_section, table=str(from_sweep))
        names = ["sweep"] + list(dict.fromkeys(only or []))
    else:
        names = list(SECTIONS) if not only else list(dict.fromkeys(only))
    unknown = [n for n in names if n not in fns]
    if unknown:
        raise InputError(f"unknown report section(s) {unknown}; known: {list(SECTIONS)}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(f"workers must be an integer >= 1, got {workers!r}")
    t_start = time.perf_counter()
    status = {n: _Status() for n in names}
    sweep_name = None if from_sweep is None else str(from_sweep)

    def write(extra: Iterable[str] = ()) -> Path:
        return _write_index(out, names, status, quick, t_start, extra, workers, sweep_name)

    path = write()
    if workers is not None and workers > 1 and len([n for n in names if n != "speed"]) > 1:
        _run_parallel(names, fns, out, quick, workers, status, write)
    else:
        for name in tqdm(names, desc="tirenet reproduce"):
            status[name].state = "running"
            write()
            status[name] = _run_section(name, fns[name], out, quick, workers)
            path = write()
    failed = {n: (f"{st.state} ({st.error})" if st.error else st.state)
              for n, st in status.items() if st.state != "done"}
    broken = check_links(out)
    if broken:
        failed["links"] = f"{len(broken)} broken link(s)"
    note = (["Link check: every link of this report resolves.", ""] if not broken else
            ["**Link check failed**: " + "; ".join(broken), ""])
    path = write(note)
    if check_links(out) and not broken:     # the index itself must not add a broken link
        failed["links"] = "the index has a broken link"
    return ReportResult(path, failed)


def _sweep_section(out: Path, quick: bool, *, table: str) -> str:
    """The section of a sweep table: its figures and tables (:func:`tirenet.sweep.figures.sweep_report`)."""
    from tirenet.sweep.figures import sweep_report

    return sweep_report(table, out)
