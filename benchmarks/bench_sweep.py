"""Sweep scaling: the same ABS cells serially and on a local Ray instance, in one run.

    python benchmarks/bench_sweep.py [--workers 2] [--seeds 4] [--cases dry_asphalt packed_snow ...]
                                     [--no-engine-serial]

Times (1) the serial ``tirenet eval abs`` of the cells (``run_abs_eval``), (2) the engine's
serial runner (``tirenet sweep eval --serial``: the same cells plus the table), and (3) the
sweep on a local Ray instance with ``--workers`` CPUs, whose wall time includes Ray's
start-up and each worker's first imports and numba cache loads. The numba kernels are
compiled (and cached) before the timings by a warm-up cell. It checks that the sweep's
metrics equal the serial ones and prints the ratio serial / sweep (the project's target: >= 1.8
with 2 workers, measured on an otherwise idle machine; the load average is printed beside
the figures: a loaded machine's ratio means nothing).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seeds", type=int, default=4, help="report seeds per case (1..20, default 4)")
    p.add_argument("--cases", nargs="+", default=["dry_asphalt", "wet_asphalt", "packed_snow", "ice",
                                                 "dry_asphalt->packed_snow"])
    p.add_argument("--no-engine-serial", action="store_true",
                   help="skip timing (2), the engine's serial runner (the ratio does not use it)")
    args = p.parse_args(argv)

    from tirenet.bench.abs_eval import run_abs_eval
    from tirenet.seeds import report_seeds
    from tirenet.sweep.config import parse_eval_sweep
    from tirenet.sweep.engine import run_eval_sweep
    from tirenet.sweep.table import read_table_rows

    seeds = report_seeds(args.seeds)
    surfaces = [c for c in args.cases if "->" not in c]
    jumps = [tuple(c.split("->")) for c in args.cases if "->" in c]
    sweep = parse_eval_sweep({"bench": "abs", "axes": {"case": list(args.cases), "seed": list(seeds),
                                                       "controller": ["bosch", "friction_aware"],
                                                       "friction_info": ["none", "oracle"]}})
    n = len(sweep.cells())
    run_abs_eval(surfaces=surfaces[:1] or ["dry_asphalt"], jumps=(), controllers=("bosch",), seeds=seeds[:1],
                 include_locked=False, speeds_kmh=(100.0,))                # warm-up: compile / load kernels
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    # the bench's defaults (population plants, car sensors, speed observer) at 100 km/h, as the
    # sweep's axis defaults
    ref = run_abs_eval(surfaces=surfaces, jumps=jumps, controllers=("bosch", "friction_aware"),
                       friction_info=("none", "oracle"), seeds=seeds, include_locked=False,
                       speeds_kmh=(100.0,), env_options={"accel_bias_mps2": 0.0})
    t_serial = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        s_local = (None if args.no_engine_serial else
                   run_eval_sweep(sweep, Path(tmp) / "serial.parquet", serial=True, progress=False))
        s_ray = run_eval_sweep(sweep, Path(tmp) / "ray.parquet", workers=args.workers, progress=False)
        rows = read_table_rows(Path(tmp) / "ray.parquet")
    by = {(r["case"], r["controller"], r["friction_info"] or "none", r["seed"]): r for r in ref["cases"]}
    same = all(r["ratio"] == by[(f"{r['case']} @{r['v0_kmh']:.0f}", r["controller"], r["friction_info"],
                                 r["seed"])]["ratio"]
               or (r["ratio"] != r["ratio"]) for r in rows)
    load1 = os.getloadavg()[0]
    print(f"{n} cells (ABS, {len(args.cases)} roads x 3 controller/modes x {len(seeds)} seeds), "
          f"{os.cpu_count()} cores, load average {load0:.1f} -> {load1:.1f}")
    print(f"serial tirenet eval abs:          {t_serial:7.2f} s")
    if s_local is not None:
        print(f"sweep eval --serial (with table): {s_local.wall_s:7.2f} s")
    print(f"sweep eval --workers {args.workers} (Ray):    {s_ray.wall_s:7.2f} s   "
          f"ratio serial/sweep {t_serial / s_ray.wall_s:.3f} (target >= 1.8 with 2 workers, idle machine: "
          f"{'met' if t_serial / s_ray.wall_s >= 1.8 else 'missed'})")
    print(f"sweep metrics identical to the serial eval: {same}; nodes used: {len({r['node'] for r in rows})}")
    return 0 if same and s_ray.n_failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
