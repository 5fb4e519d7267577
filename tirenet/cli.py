"""The ``tirenet`` command line: ``tirenet <command> [options]``, ``--help`` on each."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ["main", "build_parser", "run_parsed", "report_error", "ArgumentParser", "DEFAULT_CNN",
           "USER_ERRORS"]

from tirenet.checkpoint import DEFAULT_SURFACE_CNN as DEFAULT_CNN  # noqa: E402
"""The shipped CNN checkpoint (see its card.json and the README for the command behind it)."""
from tirenet.bench.results import write_json  # noqa: E402
from tirenet.clikit import (USER_ERRORS, ArgumentParser, finite_float,  # noqa: E402
                            float_in_range, int_at_least, report_error, run_parsed, surface_name)
from tirenet.errors import InputError  # noqa: E402


def _bar(desc: str, unit: str = "run"):
    """A progress wrapper for a bench: a tqdm bar on stderr, so the table on stdout stays clean."""
    from tqdm.auto import tqdm

    return lambda it: tqdm(it, desc=desc, unit=unit, file=sys.stderr, mininterval=1.0)


_SEED = int_at_least(0)
_POS = finite_float(0.0, strict=True)
_NONNEG = finite_float(0.0)


REPORT_SECTIONS = ("table3", "speed", "classifier", "fusion", "abs", "policies", "esc", "cmbs", "observers")
"""The report's sections in order (``tirenet.report.SECTIONS``, listed here so that building
the parser does not import the report; a test keeps the two equal)."""

_SECTION_NEEDS = {"cmbs": ("highway_env", "the report's cmbs section (tirenet/CMBS-v0)")}
"""Report sections that need an optional dependency: checked before anything runs."""

_SECTION_NEEDS_SHARED = ("fusion", "abs", "policies", "esc", "cmbs", "observers")
"""Report sections that drive population plants (tire files of the shared data folder):
the folder is checked before anything runs."""


WORKERS_HELP = ("run the cases on N workers of the sweep engine (Ray tasks, as 'tirenet sweep eval'; "
                "a process pool without the sweep extra); identical numbers; default 1: serial")


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from tirenet.extras import require
    from tirenet.report import reproduce

    sections = (args.only or []) if args.from_sweep else (args.only or REPORT_SECTIONS)
    if args.from_sweep or (args.workers or 1) > 1:
        require("pyarrow" if args.from_sweep else "ray",
                "tirenet reproduce --from-sweep (a Parquet table)" if args.from_sweep
                else "tirenet reproduce --workers N (Ray)")
    for name in sections:
        if name in _SECTION_NEEDS:
            module, purpose = _SECTION_NEEDS[name]
            require(module, purpose)
    if set(sections) & set(_SECTION_NEEDS_SHARED):
        from tirenet.shared_data import require_shared_data

        require_shared_data("tir-wild")
    res = reproduce(args.out, quick=args.quick, only=args.only, workers=args.workers,
                    from_sweep=args.from_sweep)
    print(f"report written to {res.path}")
    for name, why in res.failed.items():
        print(f"tirenet: report section {name}: {why} (see {res.path})", file=sys.stderr)
    return 1 if res.failed else 0


def _cmd_table3(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tqdm.auto import tqdm

    from tirenet.bench.table3 import Table3Config, format_table, run_table3, save_json
    from tirenet.seeds import REPORT_SEEDS
    from tirenet.tire.tir import SAMPLE_TIR_61 as NOMINAL_TIRE  # plants.NOMINAL_TIRE

    cfg = Table3Config()
    mismatch = args.plant_tir is not None or args.model_tir is not None or args.plants is not None
    if args.plants is not None and args.plant_tir is not None:
        return report_error("--plants and --plant-tir exclude each other (the population's "
                            "plants are the plant tires)")
    if args.tir is not None and mismatch:
        return report_error("--tir is the exact-model table; under mismatch use --plant-tir "
                            "and --model-tir")
    over = {
        "tir_path": args.plant_tir or args.tir,
        "model_tir_path": args.model_tir or (str(NOMINAL_TIRE) if mismatch else None),
        "seeds": tuple(args.seeds) if args.seeds else (REPORT_SEEDS if mismatch else None),
        "noise_force_frac": args.noise_force_frac,
        "noise_mz_nm": args.noise_mz,
        "n_points": args.n_points,
        "window": args.window,
        "fz_n": args.fz,
        "high_surface": args.high,
        "low_surface": args.low,
        "sweep_beyond_peak": args.sweep_beyond_peak,
    }
    cfg = replace(cfg, **{k: v for k, v in over.items() if v is not None})
    for path in (cfg.tir_path, cfg.model_tir_path):
        if path is not None and not Path(path).is_file():
            return report_error(f".tir file not found: {path}")
    if args.plants is not None:
        plant_seeds = tuple(args.plant_seeds) if args.plant_seeds else REPORT_SEEDS[:3]
        runs = [replace(cfg, plant_seed=int(s)) for s in plant_seeds]
    else:
        if args.plant_seeds:
            return report_error("--plant-seeds needs --plants population")
        runs = [cfg]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for run in runs:
        res = run_table3(run, progress=lambda it: tqdm(it, desc="table3"))
        tire = res["tire"]
        if run.plant_seed is not None:
            stem = f"plant{run.plant_seed}_model_{Path(tire['model']).stem}"
            title = (f"{tire['plant']} ({tire['plant_tire']['tir_path']}, MF {tire['version']}) "
                     f"as plant, {Path(tire['model']).name} as model")
        elif not run.exact_model:
            stem = f"{Path(run.tir_path).stem}_model_{Path(tire['model']).stem}"
            title = f"{run.tir_path} (MF {tire['version']}) as plant, {tire['model']} as model"
        else:
            stem = Path(run.tir_path).stem
            title = f"{run.tir_path} (MF {tire['version']})"
        save_json(res, out / f"table3_{stem}.json")
        written.append(f"table3_{stem}.json")
        print(f"\nTable 3 on {title}, Fz = {tire['fz_n']:.0f} N, noise seeds "
              f"{run.seeds[0]}..{run.seeds[-1]} ({len(run.seeds)})")
        print(format_table(res))
        if not args.no_plots:
            from tirenet.bench.plots import plot_convergence, plot_fits

            if run.exact_model:
                plot_fits(run, out / f"fits_{stem}.png")
            plot_convergence(res, out / f"convergence_{stem}.png")
    print(f"\nresults in {out}/ ({', '.join(written)}{'' if args.no_plots else ', PNG figures'})")
    return 0


def _cmd_speed(args: argparse.Namespace) -> int:
    from tirenet.bench.speed import format_speed, run_speed

    r = run_speed(repeat=args.repeat, baseline_repeat=args.baseline_repeat, progress=_bar("bench speed", "part"))
    print(format_speed(r))
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=1))
    return 0 if (r["update_meets_target"] and r["fit_meets_target"]) or not args.strict else 1


def _cmd_eval_cmbs(args: argparse.Namespace) -> int:
    from tirenet.extras import require

    require("highway_env", "tirenet eval cmbs (tirenet/CMBS-v0)")
    from tirenet.bench.cmbs import (format_cmbs, format_cmbs_population, plot_cmbs, run_cmbs_eval,
                                    run_cmbs_population)

    if args.catalogue:
        res = run_cmbs_eval(seed=args.seed, classifier=args.classifier, progress=_bar("eval cmbs"))
        return _emit(res, "Exact model (the nominal plant), one seed:\n\n" + format_cmbs(res), args.out,
                     "cmbs.json", lambda r, out: plot_cmbs(r, out / "cmbs_paper_scenario.png"))
    res = run_cmbs_population(seeds=tuple(args.seeds) if args.seeds else None, plant=args.plant,
                              classifier=args.classifier, workers=args.workers)
    head = ("Paper scenario (mu 0.25), " + ("population plants" if args.plant == "population"
                                             else "exact model (nominal plant)")
            + ", production host sensors, road grade +/-4 %:\n\n")
    return _emit(res, head + format_cmbs_population(res), args.out, "cmbs_population.json")


def _emit(res: dict, text: str, out_dir: str, json_name: str, plot=None) -> int:
    """Print a result's table, write its JSON (without traces) and figures under ``out_dir``."""
    print(text)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if plot is not None:
        plot(res, out)
    write_json(out / json_name, res)
    print(f"\nresults in {out}/ ({json_name}{', PNG figures' if plot else ''})")
    return 0


def _cmd_eval_abs(args: argparse.Namespace) -> int:
    from tirenet.bench.abs_eval import SPEEDS_KMH, format_abs, plot_abs, quick_seeds, run_abs_eval

    env_options = {"speed_signal": args.speed_signal, "accel_bias_mps2": args.accel_bias,
                   "sensors": args.sensors}
    seeds = tuple(args.seeds) if args.seeds else (quick_seeds() if args.quick else None)
    speeds = tuple(args.speeds) if args.speeds else ((100.0,) if args.quick else None)
    plants = "exact" if args.exact_model else "population"
    if args.learned_aware or args.learned_unaware or args.learned_aware_estimated:
        from tirenet.bench.policy_eval import format_policy_eval, plot_policy_eval, run_policy_eval

        # the estimated-friction policies at every speed, without the oracle reference
        est = tuple(args.learned_aware_estimated or ())
        kw = {"speeds_kmh": SPEEDS_KMH if speeds is None else speeds, "workers": args.workers} if est else {}
        res = run_policy_eval(aware=args.learned_aware or (), unaware=args.learned_unaware or (),
                              aware_estimated=est, oracle=not est or "oracle" in args.friction_info,
                              seeds=seeds, surfaces=tuple(args.surfaces),
                              env_options=env_options, plants=plants, progress=_bar("eval abs"), **kw)
        return _emit(res, format_policy_eval(res), args.out, "abs_policies.json", plot_policy_eval)

    res = run_abs_eval(surfaces=args.surfaces, controllers=tuple(args.controllers),
                       friction_info=tuple(args.friction_info), seeds=seeds, plants=plants,
                       env_options=env_options, include_locked=args.locked, workers=args.workers,
                       speeds_kmh=SPEEDS_KMH if speeds is None else speeds, progress=_bar("eval abs"))
    return _emit(res, format_abs(res), args.out, "abs.json", plot_abs)


def _cmd_eval_compare(args: argparse.Namespace) -> int:
    from tirenet.bench.compare import format_comparison, run_comparison

    res = run_comparison(quick=args.quick, root=args.checkpoints, seeds=args.seeds, workers=args.workers)
    out = {"table": res["table"], "policies": res["policies"], "abs_seeds": res["abs"]["seeds"],
           "esc_seeds": res["esc"]["seeds"], "quick": args.quick,
           # every run behind the cells, so that the table can be re-derived from this file
           "abs_cases": res["abs"].get("cases", []), "esc_cases": res["esc"].get("cases", [])}
    return _emit(out, format_comparison(res["table"]), args.out, "compare.json")


def _esc_seeds(args: argparse.Namespace) -> tuple[int, ...]:
    """``--seeds`` / ``--seed`` / ``--quick`` of ``eval esc`` (default the 20 report seeds)."""
    from tirenet.bench.esc_eval import QUICK_SEEDS
    from tirenet.seeds import REPORT_SEEDS

    if args.seed is not None and args.seeds:
        raise InputError("give --seeds or --seed, not both")
    if args.seed is not None:
        return (args.seed,)
    if args.seeds:
        return tuple(args.seeds)
    return QUICK_SEEDS if args.quick else REPORT_SEEDS


def _esc_amplitudes(args: argparse.Namespace) -> tuple[float, ...]:
    """FMVSS 126 amplitude factors: 1.5A..6.5A, or 1.5A, 4A, 6.5A with ``--quick``."""
    from tirenet.bench.esc_eval import AMPLITUDE_FACTORS, QUICK_AMPLITUDES

    return QUICK_AMPLITUDES if args.quick else AMPLITUDE_FACTORS


def _cmd_eval_esc(args: argparse.Namespace) -> int:
    from tirenet.bench.esc_eval import format_esc, plot_esc, run_esc_eval

    try:
        seeds = _esc_seeds(args)
    except InputError as exc:
        return report_error(str(exc))
    if args.jobs is not None:
        if args.workers is not None and args.workers != args.jobs:
            return report_error(f"--jobs {args.jobs} and --workers {args.workers}: give --workers only "
                                "(--jobs is its deprecated alias)")
        print("tirenet: warning: --jobs is deprecated, use --workers (the same engine and numbers)",
              file=sys.stderr)
    workers = args.workers or args.jobs or 1
    if args.learned_aware and args.manoeuvre != "sine_with_dwell":
        return report_error("--learned-aware runs the sine with dwell only (no --manoeuvre iso3888_2)")
    if args.learned_aware:
        from tirenet.bench.esc_policy import format_esc_policy, plot_esc_policy, run_esc_policy_eval

        res = run_esc_policy_eval(args.learned_aware, surfaces=tuple(args.surfaces),
                                  controllers=tuple(args.controllers or ["aware"]),
                                  first_lobes=tuple(args.first_lobe), seeds=seeds,
                                  plants=args.plants, sensors=args.sensors,
                                  amplitude_factors=_esc_amplitudes(args),
                                  progress=_bar("eval esc"))
        return _emit(res, format_esc_policy(res), args.out, "esc_policies.json", plot_esc_policy)
    if args.manoeuvre == "iso3888_2":
        from tirenet.bench.lane_change import format_lane_change, plot_lane_change, run_lane_change

        res = run_lane_change(surfaces=tuple(args.surfaces),
                              controllers=tuple(args.controllers or ["none", "unaware", "aware",
                                                                     "aware_estimated"]),
                              speeds_kmh=(tuple(args.speeds) if args.speeds else
                                          ((50.0,) if args.quick else None)),
                              seeds=seeds, plants=args.plants, sensors=args.sensors,
                              progress=_bar("eval esc iso3888_2"), workers=workers)
        return _emit(res, format_lane_change(res), args.out, "esc_iso3888_2.json", plot_lane_change)
    if args.speeds:
        return report_error("--speeds applies to --manoeuvre iso3888_2 only")
    res = run_esc_eval(surfaces=tuple(args.surfaces),
                       controllers=tuple(args.controllers or ["none", "unaware", "aware", "aware_estimated"]),
                       first_lobes=tuple(args.first_lobe), seeds=seeds, plants=args.plants,
                       sensors=args.sensors, workers=workers, amplitude_factors=_esc_amplitudes(args),
                       progress=_bar("eval esc"))
    return _emit(res, format_esc(res), args.out, "esc.json", plot_esc)


def _cmd_bench_classifier(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from tirenet.bench.classifier import format_classifier, plot_confusions, run_classifier_bench

    if args.spread:
        from tirenet.bench.classifier_spread import format_spread, run_spread_bench
        from tirenet.checkpoint import SPREAD_SURFACE_CNN
        from tirenet.seeds import report_seeds

        res = run_spread_bench(args.checkpoint or SPREAD_SURFACE_CNN, seeds=tuple(args.seeds or report_seeds()),
                               runs_per_class=args.runs_per_class or 3, n_rev=args.n_rev or 12,
                               progress=lambda it: tqdm(it, desc="report seeds x sets"))
        return _emit(res, format_spread(res), args.out, "classifier_spread.json")
    if args.seeds:
        raise InputError("--seeds is for --spread (the default bench has its own fixed seeds)")
    res = run_classifier_bench(args.checkpoint or DEFAULT_CNN, runs_per_class=args.runs_per_class or 30,
                               n_rev=args.n_rev or 8, progress=lambda it: tqdm(it, desc="held-out sets"))
    return _emit(res, format_classifier(res), args.out, "classifier.json", plot_confusions)


def _cmd_bench_fusion(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tqdm.auto import tqdm

    from tirenet.bench.fusion import CycleConfig, format_fusion, plot_fusion, run_fusion_bench

    if args.cycle == "random":
        fixed_only = [o for o, v in (("--route", args.route), ("--speed-kmh", args.speed_kmh),
                                     ("--segment-s", args.segment_s), ("--force-source", args.force_source),
                                     ("--force-noise-frac", args.force_noise_frac)) if v is not None]
        if fixed_only:
            return report_error(f"{', '.join(fixed_only)} {'applies' if len(fixed_only) == 1 else 'apply'} "
                                "only with --cycle fixed")
        from tirenet.bench.fusion_cycles import format_cycle_population, run_cycle_population

        seeds = [args.seed] if args.seed is not None else args.seeds
        res = run_cycle_population(args.checkpoint, tuple(seeds) if seeds else None, plant=args.plant,
                                   cache=args.cache, progress=lambda it: tqdm(it, desc="cycles"))
        head = ("Random cycles, " + ("population plants" if args.plant == "population" else
                                     "exact model (nominal plant)")
                + " on " + ("the report seeds" if not seeds else f"seeds {list(seeds)}") + ":\n\n")
        return _emit(res, head + format_cycle_population(res), args.out, "fusion_cycles.json")
    cfg = CycleConfig()
    over = {"route": tuple(args.route) if args.route else None, "speed_kmh": args.speed_kmh,
            "segment_s": args.segment_s, "force_noise_frac": args.force_noise_frac, "seed": args.seed,
            "force_source": args.force_source}
    if args.force_noise_frac is not None and (args.force_source or cfg.force_source) != "direct":
        return report_error("--force-noise-frac applies only with --force-source direct "
                            "(the observers' force errors come from their sensor models)")
    cfg = replace(cfg, **{k: v for k, v in over.items() if v is not None})
    if args.seed is not None or cfg.force_source == "direct":
        # one seed (the earlier bench, with its plot): the seed's plant or the exact model
        plant = None
        if args.plant == "population" and cfg.force_source == "observers":
            from tirenet.vehicle.plants import plant_for_seed
            plant = plant_for_seed(cfg.seed)
        res = run_fusion_bench(args.checkpoint, cfg, progress=lambda it: tqdm(it, desc="accelerometer"),
                               plant=plant)
        head = ("One seed, " + (f"plant {plant.label}" if plant else "exact model (nominal plant)")
                + ":\n\n")
        return _emit(res, head + format_fusion(res), args.out, "fusion.json",
                     lambda r, out: plot_fusion(r, out / "fusion_cycle.png"))
    from tirenet.bench.fusion import format_fusion_population, run_fusion_population

    res = run_fusion_population(args.checkpoint, tuple(args.seeds) if args.seeds else None, cfg,
                                plant=args.plant, progress=lambda it: tqdm(it, desc="seeds"))
    head = (("Population plants" if args.plant == "population" else "Exact model (nominal plant)")
            + " on " + ("the report seeds" if not args.seeds else f"seeds {args.seeds}") + ":\n\n")
    return _emit(res, head + format_fusion_population(res), args.out, "fusion_population.json")


def _cmd_bench_observers(args: argparse.Namespace) -> int:
    from tirenet.bench.observers import (format_observer_population, format_observers, plot_observers,
                                         run_observer_bench, run_observer_population)

    if args.seed is not None:
        # one seed with traces and plots (the earlier bench): the seed's plant or the exact model
        plant = None
        if args.plant == "population":
            from tirenet.vehicle.plants import plant_for_seed
            plant = plant_for_seed(args.seed)
        res = run_observer_bench(surfaces=tuple(args.surfaces), seed=args.seed, plant=plant,
                                 progress=_bar("bench observers"))
        head = ("One seed, " + (f"plant {plant.label}" if plant else "exact model (nominal plant)")
                + ":\n\n")
        return _emit(res, head + format_observers(res), args.out, "observers.json", plot_observers)
    res = run_observer_population(tuple(args.seeds) if args.seeds else None, tuple(args.surfaces),
                                  plant=args.plant, workers=args.workers)
    head = (("Population plants" if args.plant == "population" else "Exact model (nominal plant)")
            + " on " + ("the report seeds" if not args.seeds else f"seeds {args.seeds}") + ":\n\n")
    return _emit(res, head + format_observer_population(res), args.out, "observers_population.json")


def _braking_peak(mf, fz: float) -> float:
    """Largest |Fx|/Fz of the pure braking curve (slip ratio 0 to -0.6, 0.001 steps) [-]."""
    import numpy as np

    from tirenet.tire.tables import pure_slip_forces

    return float(np.max(pure_slip_forces(mf, fz, None, "x", 0.6, 601)[1]) / fz)


def _cmd_tire_info(args: argparse.Namespace) -> int:
    import warnings

    from tirenet.tire.magic_formula import MagicFormula

    # problems that refuse the file are raised (main prints them, all at once); the
    # harmless ones and the plausibility findings are warnings, printed below the figures
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mf = MagicFormula.from_tir(args.path)
    fz = args.fz if args.fz is not None else mf.fnomin_n
    a = mf.contact_half_length(fz)
    rows = [
        ("file", str(args.path)),
        ("Magic Formula version", mf.version),
        ("FNOMIN [N]", f"{mf.fnomin_n:g}"),
        ("unloaded radius [m]", f"{mf.r0_m:g}"),
        ("largest load accepted [N]", f"{mf.max_load_n:.0f} ({mf.max_load_reason})"),
        ("load for the figures below [N]", f"{fz:g}"),
        ("slip stiffness Kxk [N]", f"{float(mf.slip_stiffness(fz)):.0f}"),
        ("cornering stiffness |Kya| [N/rad]", f"{float(mf.cornering_stiffness(fz)):.0f}"),
        ("peak factor D/Fz mu_x / mu_y [-]",
         f"{float(mf.peak_friction(fz, direction='x')):.3f} / {float(mf.peak_friction(fz, direction='y')):.3f} "
         "(Magic Formula D over the load)"),
        ("braking peak max|Fx|/Fz [-]",
         f"{_braking_peak(mf, fz):.3f} (peak of the pure braking curve: bench table3's true friction)"),
        ("contact half length a [m]", "n/a (no Q_RA1/Q_RA2)" if a is None else f"{float(a):.4f}"),
        ("zero-slip pneumatic trail t0 [m]", f"{float(mf.pneumatic_trail(1e-4, fz)):.4f}"),
    ]
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{w}}  {v}")
    notes = [f"{c.category.__name__}: {c.message}" for c in caught]
    print(f"{'plausibility checks':<{w}}  "
          + ("passed" if not mf.findings else f"{len(mf.findings)} finding(s), see below"))
    for note in notes:
        print(f"warning: {note}")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from tirenet.replay import comma2k19_report

    rep = comma2k19_report(args.folder, progress=_bar("replay", "s of data"))
    raw = rep["raw_wheel_mean"]
    print(f"raw four-wheel mean: speed RMS {raw['rms_pct']:.3f} %, max at glitches "
          f"{max(raw['window_max_pct']):.2f} %")
    for mode in ("no_gnss", "gnss"):
        r = rep[mode]
        sp = r["speed"]
        bad = sum(v["valid_sigma_below_0.1"] for v in r["friction"].values())
        print(f"{mode:8s}: speed RMS {sp['rms_pct']:.3f} % (bias {sp['bias_pct']:+.3f} %), max at "
              f"glitches {max(sp['window_max_pct']):.2f} %, sideslip max "
              f"{r['sideslip_max_deg']:.2f} deg, NaN {r['nan']}, friction outputs valid with "
              f"sigma < 0.1: {bad}")
    if args.json:
        Path(args.json).write_text(json.dumps(rep, indent=2))
        print(f"figures in {args.json}")
    return 0


def _cmd_surfaces(args: argparse.Namespace) -> int:
    from tirenet.tire.surfaces import SURFACES

    print(f"{'name':<16} {'mu_peak':>7} {'range':>11} {'MF scale':>8} {'MPD mm':>6}  source")
    for s in SURFACES.values():
        print(f"{s.name:<16} {s.mu_peak:7.2f} {s.mu_range[0]:5.2f}-{s.mu_range[1]:<5.2f} "
              f"{s.mf_mu_scale:8.2f} {s.mpd_mm:6.1f}  {s.source}")
    return 0



def _add_population_options(p: argparse.ArgumentParser) -> None:
    """``--seeds`` and ``--plant`` of the benches that run on the plant population."""
    p.add_argument("--seeds", type=_SEED, nargs="+",
                   help="seeds of the population run (default: the 20 report seeds); each draws "
                   "its plant and its noise")
    p.add_argument("--plant", choices=("population", "nominal"), default="population",
                   help="plants driven: drawn per seed (default) or the exact model (a labelled "
                   "comparison)")

def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``tirenet`` command."""
    p = ArgumentParser(
        prog="tirenet",
        description="Tire-road friction estimation and friction-aware chassis control "
        "(after Singh & Taheri 2015).",
    )
    from tirenet import __version__

    p.add_argument("--version", action="version", version=f"tirenet {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("reproduce", help="run every experiment with shipped defaults, write report/",
                       description="Run every experiment with shipped defaults and write a Markdown "
                       "report with PNG figures and JSON results.")
    r.add_argument("--out", default="report", help="output folder (default: report)")
    r.add_argument("--quick", action="store_true",
                   help="smoke run: 2-3 report seeds, fewer cases and points (never a reported figure)")
    r.add_argument("--only", nargs="+", metavar="SECTION", choices=REPORT_SECTIONS,
                   help="run only these sections, of: " + ", ".join(REPORT_SECTIONS))
    r.add_argument("--workers", type=int_at_least(1), default=None, metavar="N",
                   help="run the report on N workers: this process and N-1 Ray workers of the sweep "
                        "engine, each taking the next section with its cases (the speed section first "
                        "and alone; needs the sweep extra); "
                        "1: everything serially in this process; identical numbers either way; "
                        "default: the sections in order, the full run's ABS and ESC cases on every core")
    r.add_argument("--from-sweep", default=None, metavar="TABLE",
                   help="draw the report from a Parquet table of 'tirenet sweep eval' (one figure per "
                        "metric over the axes) instead of rerunning; with --only, those sections as well")
    r.set_defaults(func=_cmd_reproduce)

    b = sub.add_parser("bench", help="benchmarks (Table 3, speed, classifier, fusion, observers)",
                       description="Benchmarks; results are recorded in BENCHMARKS.md.")
    bsub = b.add_subparsers(dest="bench", required=True, metavar="BENCH")
    t3 = bsub.add_parser(
        "table3", help="the paper's Table 3 on Magic Formula data",
        description="Friction utilisation at which each real-time estimator enters and stays "
        "within +/-10 % of the true peak friction, on noisy pure-slip Magic Formula sweeps "
        "from a .tir file, at high and low friction; printed beside the paper's Table 3.",
    )
    t3.add_argument("--tir", help="Magic Formula .tir file of the exact-model table (data and "
                    "estimators; default: shipped MF 6.1 sample)")
    t3.add_argument("--plant-tir", metavar="FILE",
                    help="mismatch: the .tir file that generates the data (the plant)")
    t3.add_argument("--model-tir", metavar="FILE",
                    help="mismatch: the estimators' (nominal) .tir file (default with "
                    "--plant-tir/--plants: the nominal MF 6.1 sample)")
    t3.add_argument("--plants", choices=["population"],
                    help="mismatch: the data come from plants of the population "
                    "(plant_for_seed(s).tire_model()), the estimators keep --model-tir")
    t3.add_argument("--plant-seeds", type=_SEED, nargs="+", metavar="S",
                    help="plant seeds of --plants (default: the first three report seeds)")
    t3.add_argument("--out", default="bench_out", help="output folder (default: bench_out)")
    t3.add_argument("--seeds", type=_SEED, nargs="+",
                    help="noise seeds (default: 0 1 2 3 4; under mismatch the 20 report seeds)")
    t3.add_argument("--noise-force-frac", type=_NONNEG, help="force noise std / Fz (default 0.01)")
    t3.add_argument("--noise-mz", type=_NONNEG, help="Mz noise std [N m] (default 1.0)")
    t3.add_argument("--n-points", type=int_at_least(10), help="points per sweep (default 400, at least 10)")
    t3.add_argument("--window", type=int_at_least(5), help="real-time window N (default 200)")
    t3.add_argument("--fz", type=_POS, help="normal load [N] (default: FNOMIN of the file)")
    t3.add_argument("--high", type=surface_name, help="surface of the high-friction case (default dry_asphalt)")
    t3.add_argument("--low", type=surface_name, help="surface of the low-friction case (default packed_snow)")
    t3.add_argument("--sweep-beyond-peak", type=_POS,
                    help="sweep end as a multiple of the peak slip (default 1.5)")
    t3.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    t3.set_defaults(func=_cmd_table3)
    sp = bsub.add_parser("speed", help="estimator timings against scipy baselines",
                         description="Median/p99 time of RealtimeEstimator.update (window 200) and "
                         "fit_brush (200 points), with scipy finite-difference baselines timed "
                         "in the same run.")
    sp.add_argument("--repeat", type=int_at_least(1), default=2000, help="timed updates (default 2000)")
    sp.add_argument("--baseline-repeat", type=int_at_least(1), default=200, help="timed baseline refits")
    sp.add_argument("--json", help="also write the results to this JSON file")
    sp.add_argument("--strict", action="store_true", help="exit 1 if a target is missed")
    sp.set_defaults(func=_cmd_speed)
    bc = bsub.add_parser("classifier", help="fuzzy and CNN road classifiers on held-out conditions",
                         description="Accuracy of a checkpoint's CNN and fuzzy classifiers on freshly "
                         "simulated held-out conditions (speeds, loads, second tire) at low and high "
                         "slip, confusion matrices, sensitivity to noise and speed, per-revolution costs.")
    bc.add_argument("--checkpoint", default=None,
                    help=f"checkpoint folder (default {DEFAULT_CNN}; with --spread checkpoints/cnn_surface_spread7_v1)")
    bc.add_argument("--runs-per-class", type=int_at_least(1), default=None,
                    help="runs per class and set (default 30; per-class recalls move by about +-10 points "
                         "at 30, +-17 at 10); with --spread: per class, set and seed at low slip (default 3; "
                         "high slip 2)")
    bc.add_argument("--n-rev", type=int_at_least(1), default=None,
                    help="revolutions per run (default 8; with --spread 12)")
    bc.add_argument("--spread", action="store_true",
                    help="a checkpoint trained over the real-world spread (train.classifier "
                         "--spread) on sets held out of it (sizes 225/45R17 and 185/60R14, 140-160 km/h, "
                         "1.6-1.8 and 3.0-3.2 bar) on the report seeds; accuracy per causal 3-revolution "
                         "decision and per revolution, dangerous over-estimates, DSP + CNN cost")
    bc.add_argument("--seeds", type=_SEED, nargs="+", help="--spread: report seeds (default all 20)")
    bc.add_argument("--out", default="bench_out", help="output folder (default: bench_out)")
    bc.set_defaults(func=_cmd_bench_classifier)
    bf = bsub.add_parser("fusion", help="integrated friction estimate over a drive cycle",
                         description="A drive cycle over surface changes with free rolling, braking and "
                         "cornering: LM-only, classifier-only and fused estimates against the truth.")
    bf.add_argument("--checkpoint", default=str(DEFAULT_CNN), help=f"CNN checkpoint (default {DEFAULT_CNN})")
    bf.add_argument("--cycle", choices=("random", "fixed"), default="random",
                    help="'random' (default): one random cycle per seed "
                    "(tirenet.bench.cycles), driven by the seed's plant; 'fixed': the earlier "
                    "fixed cycle of five 20 s segments at 80 km/h (the options below marked fixed)")
    bf.add_argument("--route", nargs="+", type=surface_name,
                    help="fixed cycle: surfaces of the segments (classes of the checkpoint)")
    bf.add_argument("--speed-kmh", type=float_in_range(20.0, 250.0),
                    help="fixed cycle: vehicle speed [km/h], 20 to 250 (default 80)")
    bf.add_argument("--segment-s", type=float_in_range(2.0, 600.0),
                    help="fixed cycle: segment duration [s], 2 to 600 (default 20)")
    bf.add_argument("--force-source", choices=("observers", "direct"),
                    help="fixed cycle: where the estimators' forces and slips come from: 'observers' (default: "
                    "VehicleStateEstimator on production sensor models of a two-track car) or 'direct' "
                    "(Magic Formula forces plus noise, the earlier stand-in)")
    bf.add_argument("--force-noise-frac", type=_NONNEG,
                    help="force noise / Fz with --force-source direct (default 0.03)")
    _add_population_options(bf)
    bf.add_argument("--seed", type=_SEED,
                    help="instead: one run with this seed (its plant, or the exact model with "
                    "--plant nominal); with --cycle fixed also the cycle plot")
    bf.add_argument("--cache", help="random cycles: folder keeping the simulated cycles (measurements "
                    "and truth; .npz arrays read without pickle plus a JSON key, validated on read), so "
                    "that a change of the estimators is re-scored without driving again; an entry is "
                    "used only while seed, cycle, plant, checkpoint card and the tirenet code are "
                    "unchanged (content hash); old .pkl files are ignored")
    bf.add_argument("--out", default="bench_out", help="output folder (default: bench_out)")
    bf.set_defaults(func=_cmd_bench_fusion)
    bo = bsub.add_parser("observers", help="vehicle-state observers on standard manoeuvres",
                         description="Estimation error of the vehicle-state observer chain (speed, "
                         "sideslip, tire forces and loads) from simulated production sensors over "
                         "an ABS stop, sine with dwell, a lane change and a grade/bank drive.")
    bo.add_argument("--surfaces", nargs="+", type=surface_name, default=["dry_asphalt", "packed_snow"],
                    help="catalogue surfaces of the manoeuvres (default: dry_asphalt packed_snow)")
    _add_population_options(bo)
    bo.add_argument("--seed", type=_SEED,
                    help="instead: one run with this seed (its plant, or the exact model with "
                    "--plant nominal), with traces and plots")
    bo.add_argument("--workers", type=int_at_least(1), default=1, metavar="N", help=WORKERS_HELP)
    bo.add_argument("--out", default="bench_out", help="output folder (default: bench_out)")
    bo.set_defaults(func=_cmd_bench_observers)

    ev = sub.add_parser("eval", help="evaluate controllers in the gym environments",
                        description="Run controllers in the tirenet environments and compare them.")
    esub = ev.add_subparsers(dest="eval", required=True, metavar="ENV")
    ea = esub.add_parser("abs", help="ABS: Bosch-style vs friction-aware on surfaces and jump-mu",
                         description="Straight-line ABS stops on catalogue surfaces at 60, 100 and 130 km/h "
                         "and jump-mu roads at 100 km/h, on the 20 report seeds, each seed driving its "
                         "own population plant with the car's sensors and the speed observer; "
                         "stopping distance as a ratio to the bound of the plant driven (median, "
                         "worst, 90 % interval).")
    ea.add_argument("--surfaces", nargs="+", type=surface_name, default=["dry_asphalt", "wet_asphalt", "gravel",
                                                      "packed_snow", "ice"], help="uniform roads")
    ea.add_argument("--speeds", nargs="+", type=finite_float(), metavar="KMH",
                    help="initial speeds of the uniform roads [km/h] (default 60 100 130; --quick: 100)")
    ea.add_argument("--controllers", nargs="+", default=["bosch", "friction_aware"],
                    help="controllers (bosch, friction_aware)")
    ea.add_argument("--friction-info", nargs="+", default=["estimated", "oracle"],
                    help="friction modes of the friction-aware ABS (default: estimated, and oracle "
                    "as a labelled reference)")
    ea.add_argument("--seeds", type=_SEED, nargs="+",
                    help="seeds (default: the 20 report seeds 1000-1019; each also draws the plant)")
    ea.add_argument("--quick", action="store_true",
                    help="smoke run: 3 report seeds, 100 km/h only (never a reported figure)")
    ea.add_argument("--exact-model", action="store_true",
                    help="drive the nominal plant on every seed (the labelled exact-model comparison)")
    ea.add_argument("--sensors", choices=("car", "ideal"), default="car",
                    help="ABS-v0 sensors: car (CAN wheel-speed frames, pressure noise; default) or ideal")
    ea.add_argument("--speed-signal", choices=("noisy_truth", "observer"), default="observer",
                    help="vehicle-speed signal: tirenet's speed observer (default) or true speed + noise")
    ea.add_argument("--accel-bias", type=finite_float(), default=0.0, metavar="MPS2",
                    help="constant accelerometer offset [m/s^2] (ABS-v0 accel_bias_mps2; default 0)")
    ea.add_argument("--locked", action="store_true", help="add the locked-wheel reference")
    ea.add_argument("--workers", type=int_at_least(1), default=2, metavar="N",
                    help=WORKERS_HELP.replace("default 1", "default 2"))
    ea.add_argument("--learned-aware", nargs="+", metavar="CKPT",
                    help="friction-aware learned policies (one checkpoint per training seed): "
                    "compare them with the rule-based controllers")
    ea.add_argument("--learned-unaware", nargs="+", metavar="CKPT",
                    help="friction-unaware learned policies (one checkpoint per training seed)")
    ea.add_argument("--learned-aware-estimated", nargs="+", metavar="CKPT",
                    help="friction-aware learned policies on the estimated friction (one checkpoint "
                    "per training seed): against Bosch and the rule-based friction-aware ABS on the estimated "
                    "friction, at every speed (--speeds), on --workers; the oracle reference unless "
                    "--friction-info estimated")
    ea.add_argument("--out", default="bench_out", help="output folder (default: bench_out)")
    ea.set_defaults(func=_cmd_eval_abs)
    eq = esub.add_parser("compare", help="one table: every learned and rule-based ABS and ESC controller",
                         description="The report's comparison table: ABS on every surface at "
                         "60, 100 and 130 km/h and every jump-mu road, ESC on FMVSS 126 (dry asphalt, packed "
                         "snow), over the report seeds' population plants; Bosch, rule-based and learned "
                         "friction-aware on the estimated friction, learned unaware, and the oracle versions "
                         "as a reference; learned checkpoints found by their cards.")
    eq.add_argument("--quick", action="store_true",
                    help="smoke run: the benches' quick seeds, ABS on dry asphalt and packed snow only, ESC "
                    "amplitudes 1.5A, 4A, 6.5A (never a reported figure)")
    eq.add_argument("--seeds", type=_SEED, nargs="+", help="seeds of both benches (default: the 20 report seeds)")
    eq.add_argument("--checkpoints", default=None, metavar="DIR",
                    help="folder of checkpoint folders (default: the shipped checkpoints/)")
    eq.add_argument("--workers", type=int_at_least(1), default=1, metavar="N", help=WORKERS_HELP)
    eq.add_argument("--out", default="bench_out", help="output folder (default: bench_out)")
    eq.set_defaults(func=_cmd_eval_compare)
    ee = esub.add_parser("esc", help="ESC: FMVSS 126 sine-with-dwell or ISO 3888-2 lane change, "
                         "dry and packed snow",
                         description="Sine-with-dwell series (1.5A..6.5A) at 80 km/h per surface and "
                         "controller (none, friction-unaware, friction-aware) with the FMVSS 126 criteria; "
                         "with --manoeuvre iso3888_2 the ISO 3888-2 obstacle-avoidance lane change "
                         "(preview driver, accelerator released at the entry gate) over a sweep of "
                         "entry speeds, with the highest passing entry speed per controller.")
    ee.add_argument("--manoeuvre", choices=("sine_with_dwell", "iso3888_2"), default="sine_with_dwell",
                    help="sine_with_dwell (FMVSS 126, default) or iso3888_2 (obstacle-avoidance lane "
                    "change)")
    ee.add_argument("--speeds", type=_POS, nargs="+", metavar="KMH",
                    help="iso3888_2 only: entry speeds [km/h] for every surface (default 30..100 "
                    "on dry asphalt, 20..70 on packed snow, 5 km/h steps)")
    ee.add_argument("--surfaces", nargs="+", type=surface_name, default=["dry_asphalt", "packed_snow"],
                    help="catalogue surfaces (default: dry_asphalt packed_snow)")
    ee.add_argument("--controllers", nargs="+", default=None,
                    help="none, unaware (assumes 0.8), aware (oracle friction), aware_estimated "
                    "(friction from the vehicle-state estimator); default all four, or only aware "
                    "with --learned-aware")
    ee.add_argument("--learned-aware", nargs="+", metavar="CKPT",
                    help="learned friction-aware ESC policies (checkpoints of python -m train.policy "
                    "--env tirenet/ESC-v0): their FMVSS 126 series beside the rule-based controllers")
    ee.add_argument("--first-lobe", nargs="+", choices=("left", "right"), default=["left", "right"],
                    help="sine with dwell: direction(s) of the first steering lobe (default both, as "
                    "FMVSS 126 S7.9; a controller passes only if it passes every direction run)")
    ee.add_argument("--seeds", type=_SEED, nargs="+", metavar="SEED",
                    help="plant and sensor-noise seeds (default the 20 report seeds 1000-1019; "
                    "seed s drives plant_for_seed(s); tuning seeds 0-99 for design work only)")
    ee.add_argument("--seed", type=_SEED, default=None,
                    help="one seed (the same as --seeds SEED)")
    ee.add_argument("--plants", choices=("population", "exact"), default="population",
                    help="population (default: a plant of the population per seed) or exact "
                    "(the nominal car and tire: a labelled exact-model comparison)")
    ee.add_argument("--sensors", choices=("production", "ideal"), default="production",
                    help="ESC-v0 sensor models: production (default; the RAV4's CAN quantisation "
                    "of yaw rate, acceleration and steering angle) or ideal")
    ee.add_argument("--workers", type=int_at_least(1), default=None, metavar="N", help=WORKERS_HELP)
    ee.add_argument("--jobs", type=int_at_least(1), default=None, metavar="N",
                    help="deprecated alias of --workers (kept for existing scripts)")
    ee.add_argument("--quick", action="store_true",
                    help="smoke run: 2 report seeds, amplitudes 1.5A, 4A, 6.5A (lane change: "
                    "50 km/h only); never a reported figure")
    ee.add_argument("--out", default="bench_out", help="output folder (default: bench_out)")
    ee.set_defaults(func=_cmd_eval_esc)
    ec = esub.add_parser("cmbs", help="collision-mitigation braking: assumed vs known friction",
                         description="The paper's CMBS scenario (27.8 m/s, 50 m, lead brakes hard, "
                         "mu = 0.25) on the report seeds with population host plants and the host's "
                         "production sensors, friction assumed (0.8), known or estimated: impact "
                         "speeds and the cut against the assumed friction. --catalogue: the "
                         "earlier one-seed table on catalogue surfaces (exact model) with a plot.")
    ec.add_argument("--out", default="bench_out", help="output folder (default: bench_out)")
    ec.add_argument("--workers", type=int_at_least(1), default=1, metavar="N",
                    help=WORKERS_HELP + "; the paper-scenario run, one task per seed")
    ec.add_argument("--seeds", type=_SEED, nargs="+",
                    help="seeds of the paper-scenario run (default: the 20 report seeds, "
                    "tirenet.seeds.REPORT_SEEDS); each seed draws its plant and its noise")
    ec.add_argument("--plant", choices=("population", "nominal"), default="population",
                    help="host plants: drawn per seed from the population (default) or the exact "
                    "model (a labelled comparison)")
    ec.add_argument("--catalogue", action="store_true",
                    help="instead: the paper scenario and the catalogue surfaces on the exact model "
                    "with one seed (--seed), the earlier table")
    ec.add_argument("--seed", type=_SEED, default=1000,
                    help="radar-noise seed of --catalogue (default 1000, the first report seed)")
    ec.add_argument("--classifier", default=None,
                    help="surface-CNN checkpoint folder for the estimated friction "
                         "(default: CMBS-v0's, the shipped one)")
    ec.set_defaults(func=_cmd_eval_cmbs)

    tire = sub.add_parser("tire", help="tire property files", description="Inspect .tir files.")
    tsub = tire.add_subparsers(dest="tire", required=True, metavar="ACTION")
    ti = tsub.add_parser("info", help="summary of a .tir file",
                         description="Version, stiffnesses, peak friction and contact length "
                         "implied by a Magic Formula .tir file (MF 5.0, 5.2, 6.1, 6.2, "
                         "PAC2002), and what its plausibility checks found.")
    ti.add_argument("path", help=".tir file")
    ti.add_argument("--fz", type=_POS, help="load [N] (default FNOMIN; must be > 0)")
    ti.set_defaults(func=_cmd_tire_info)

    from tirenet.sensing.cli import add_rig_parser

    add_rig_parser(sub)

    rp = sub.add_parser("replay", help="replay a recorded drive (comma2k19 CSV folder) through "
                        "the estimators", description="Replay the timestamped CSV streams of a "
                        "comma2k19-format folder (wheel speeds, IMU, steering, GNSS) through the "
                        "state estimator, friction estimators and fusion, with and without GNSS; "
                        "scored against its pose.csv speed.")
    rp.add_argument("folder", help="folder with wheel_speeds.csv, imu_*.csv, steering_angle.csv, "
                    "gnss_ublox.csv, pose.csv (e.g. ../shared/data/real/comma2k19)")
    rp.add_argument("--json", default=None, help="write the figures to this JSON file")
    rp.set_defaults(func=_cmd_replay)

    s = sub.add_parser("surfaces", help="list the road-surface catalogue",
                       description="The catalogue of road surfaces with peak friction and sources.")
    s.set_defaults(func=_cmd_surfaces)
    from tirenet.sweep.cli import add_sweep_command

    add_sweep_command(sub)
    _add_plugin_commands(sub)
    return p


PLUGIN_GROUP = "tirenet.commands"
"""Entry-point group of commands that other packages add to ``tirenet`` (``train``, ``export``)."""


def _add_plugin_commands(sub) -> None:
    """Add the commands registered under :data:`PLUGIN_GROUP` (entry points in pyproject.toml).

    Each entry point is a function ``register(subparsers)``. The training and export jobs
    live in the top-level ``train`` package, which the core ``tirenet`` package does not
    import: ``train`` registers ``tirenet train ...`` and ``tirenet export`` this way
    (``[project.entry-points."tirenet.commands"]``), as gymnasium environments are found by
    id. A plugin that fails to load is reported on stderr and left out; the other commands
    still work.
    """
    from importlib.metadata import entry_points

    for ep in sorted(entry_points(group=PLUGIN_GROUP), key=lambda e: e.name):
        try:
            register = ep.load()
        except ImportError as exc:  # e.g. an extra that is not installed
            print(f"tirenet: warning: commands of {ep.value!r} not available ({exc})", file=sys.stderr)
            continue
        register(sub)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tirenet`` console script."""
    args = build_parser().parse_args(argv)
    return run_parsed(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
