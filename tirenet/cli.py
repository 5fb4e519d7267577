"""The ``tirenet`` command line: ``tirenet <command> [options]``, ``--help`` on each."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ["main", "build_parser"]


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from tirenet.report import reproduce

    path = reproduce(args.out, quick=args.quick, only=args.only)
    print(f"report written to {path}")
    return 0


def _cmd_table3(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tqdm.auto import tqdm

    from tirenet.bench.table3 import Table3Config, format_table, run_table3, save_json

    cfg = Table3Config()
    over = {
        "tir_path": args.tir,
        "seeds": tuple(args.seeds) if args.seeds else None,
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
    if not Path(cfg.tir_path).is_file():
        print(f"error: .tir file not found: {cfg.tir_path}", file=sys.stderr)
        return 2
    res = run_table3(cfg, progress=lambda it: tqdm(it, desc="table3"))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(cfg.tir_path).stem
    save_json(res, out / f"table3_{stem}.json")
    print(f"\nTable 3 on {cfg.tir_path} (MF {res['tire']['version']}, Fz = {res['tire']['fz_n']:.0f} N)")
    print(format_table(res))
    if not args.no_plots:
        from tirenet.bench.plots import plot_convergence, plot_fits

        plot_fits(cfg, out / f"fits_{stem}.png")
        plot_convergence(res, out / f"convergence_{stem}.png")
    print(f"\nresults in {out}/ (table3_{stem}.json{'' if args.no_plots else ', PNG figures'})")
    return 0


def _cmd_speed(args: argparse.Namespace) -> int:
    from tirenet.bench.speed import format_speed, run_speed

    r = run_speed(repeat=args.repeat, baseline_repeat=args.baseline_repeat)
    print(format_speed(r))
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=1))
    return 0 if (r["update_meets_target"] and r["fit_meets_target"]) or not args.strict else 1


def _cmd_eval_cmbs(args: argparse.Namespace) -> int:
    from tirenet.bench.cmbs import format_cmbs, plot_cmbs, run_cmbs_eval

    res = run_cmbs_eval(seed=args.seed)
    print(format_cmbs(res))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot_cmbs(res, out / "cmbs_paper_scenario.png")
    (out / "cmbs.json").write_text(json.dumps({k: v for k, v in res.items() if k != "traces"}, indent=1))
    print(f"\nresults in {out}/ (cmbs.json, cmbs_paper_scenario.png)")
    return 0


def _cmd_tire_info(args: argparse.Namespace) -> int:
    from tirenet.tire.magic_formula import MagicFormula

    mf = MagicFormula.from_tir(args.path)
    fz = args.fz or mf.fnomin_n
    a = mf.contact_half_length(fz)
    rows = [
        ("file", str(args.path)),
        ("Magic Formula version", mf.version),
        ("FNOMIN [N]", f"{mf.fnomin_n:g}"),
        ("unloaded radius [m]", f"{mf.r0_m:g}"),
        ("load for the figures below [N]", f"{fz:g}"),
        ("slip stiffness Kxk [N]", f"{float(mf.slip_stiffness(fz)):.0f}"),
        ("cornering stiffness |Kya| [N/rad]", f"{float(mf.cornering_stiffness(fz)):.0f}"),
        ("peak friction mu_x / mu_y [-]",
         f"{float(mf.peak_friction(fz, direction='x')):.3f} / {float(mf.peak_friction(fz, direction='y')):.3f}"),
        ("contact half length a [m]", "n/a (no Q_RA1/Q_RA2)" if a is None else f"{float(a):.4f}"),
        ("zero-slip pneumatic trail t0 [m]", f"{float(mf.pneumatic_trail(1e-4, fz)):.4f}"),
    ]
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{w}}  {v}")
    return 0


def _cmd_surfaces(args: argparse.Namespace) -> int:
    from tirenet.tire.surfaces import SURFACES

    print(f"{'name':<16} {'mu_peak':>7} {'range':>11} {'MF scale':>8} {'MPD mm':>6}  source")
    for s in SURFACES.values():
        print(f"{s.name:<16} {s.mu_peak:7.2f} {s.mu_range[0]:5.2f}-{s.mu_range[1]:<5.2f} "
              f"{s.mf_mu_scale:8.2f} {s.mpd_mm:6.1f}  {s.source}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``tirenet`` command."""
    p = argparse.ArgumentParser(
        prog="tirenet",
        description="Tire-road friction estimation and friction-aware chassis control "
        "(after Singh & Taheri 2015).",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("reproduce", help="run every experiment with shipped defaults, write report/",
                       description="Run every experiment with shipped defaults and write a Markdown "
                       "report with PNG figures and JSON results.")
    r.add_argument("--out", default="report", help="output folder (default: report)")
    r.add_argument("--quick", action="store_true", help="smoke run: one seed, fewer points")
    r.add_argument("--only", nargs="+", metavar="SECTION", help="run only these sections")
    r.set_defaults(func=_cmd_reproduce)

    b = sub.add_parser("bench", help="benchmarks (Table 3, speed)",
                       description="Benchmarks; results are recorded in BENCHMARKS.md.")
    bsub = b.add_subparsers(dest="bench", required=True, metavar="BENCH")
    t3 = bsub.add_parser(
        "table3", help="the paper's Table 3 on Magic Formula data",
        description="Friction utilisation at which each real-time estimator enters and stays "
        "within +/-10%% of the true peak friction, on noisy pure-slip Magic Formula sweeps "
        "from a .tir file, at high and low friction; printed beside the paper's Table 3.",
    )
    t3.add_argument("--tir", help="Magic Formula .tir file (default: shipped MF 6.1 sample)")
    t3.add_argument("--out", default="bench_out", help="output folder (default: bench_out)")
    t3.add_argument("--seeds", type=int, nargs="+", help="noise seeds (default: 0 1 2 3 4)")
    t3.add_argument("--noise-force-frac", type=float, help="force noise std / Fz (default 0.01)")
    t3.add_argument("--noise-mz", type=float, help="Mz noise std [N m] (default 1.0)")
    t3.add_argument("--n-points", type=int, help="points per sweep (default 400)")
    t3.add_argument("--window", type=int, help="real-time window N (default 200)")
    t3.add_argument("--fz", type=float, help="normal load [N] (default: FNOMIN of the file)")
    t3.add_argument("--high", help="surface of the high-friction case (default dry_asphalt)")
    t3.add_argument("--low", help="surface of the low-friction case (default packed_snow)")
    t3.add_argument("--sweep-beyond-peak", type=float,
                    help="sweep end as a multiple of the peak slip (default 1.5)")
    t3.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    t3.set_defaults(func=_cmd_table3)
    sp = bsub.add_parser("speed", help="estimator timings against scipy baselines",
                         description="Median/p99 time of RealtimeEstimator.update (window 200) and "
                         "fit_brush (200 points), with scipy finite-difference baselines timed "
                         "in the same run.")
    sp.add_argument("--repeat", type=int, default=2000, help="timed updates (default 2000)")
    sp.add_argument("--baseline-repeat", type=int, default=200, help="timed baseline refits")
    sp.add_argument("--json", help="also write the results to this JSON file")
    sp.add_argument("--strict", action="store_true", help="exit 1 if a target is missed")
    sp.set_defaults(func=_cmd_speed)

    ev = sub.add_parser("eval", help="evaluate controllers in the gym environments",
                        description="Run controllers in the tirenet environments and compare them.")
    esub = ev.add_subparsers(dest="eval", required=True, metavar="ENV")
    ec = esub.add_parser("cmbs", help="collision-mitigation braking: assumed vs known friction",
                         description="The paper's CMBS scenario (27.8 m/s, 50 m, lead brakes hard) "
                         "on mu = 0.25 and catalogue surfaces, with the friction assumed (0.8) or "
                         "known; prints impact speeds and writes a gap/speed plot.")
    ec.add_argument("--out", default="bench_out", help="output folder (default: bench_out)")
    ec.add_argument("--seed", type=int, default=0, help="radar-noise seed (default 0)")
    ec.set_defaults(func=_cmd_eval_cmbs)

    tire = sub.add_parser("tire", help="tire property files", description="Inspect .tir files.")
    tsub = tire.add_subparsers(dest="tire", required=True, metavar="ACTION")
    ti = tsub.add_parser("info", help="summary of a .tir file",
                         description="Version, stiffnesses, peak friction and contact length "
                         "implied by a Magic Formula .tir file.")
    ti.add_argument("path", help=".tir file")
    ti.add_argument("--fz", type=float, help="load [N] (default FNOMIN)")
    ti.set_defaults(func=_cmd_tire_info)

    s = sub.add_parser("surfaces", help="list the road-surface catalogue",
                       description="The catalogue of road surfaces with peak friction and sources.")
    s.set_defaults(func=_cmd_surfaces)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tirenet`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, KeyError, FileNotFoundError) as exc:
        # bad input (a broken .tir file, an unknown surface, ...): a message, not a traceback
        print(f"tirenet: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
