"""How much two processes at once get out of this machine: the ceiling of any 2-worker speed-up.

    python benchmarks/core_scaling.py [--procs 2] [--repeat 3]

Runs one fixed workload in one process, then the same workload in ``--procs`` processes at
once (forked after the warm-up, so no process imports or compiles inside the clock), and
prints the throughput of the pair over that of the single process: 2.0 on two idle,
independent cores; less where the processes share a physical core (SMT siblings under the
hypervisor), caches or memory bandwidth. No Ray is involved: this is the ceiling a 2-worker
sweep or report could reach if the engine cost nothing.

Workloads: ``python`` (an integer loop: the interpreter alone, almost no memory traffic),
``abs`` (stops of ``tirenet eval abs``: its numba kernels, the cells of ``bench_sweep.py``)
and ``fusion`` (a short drive-cycle run of ``tirenet bench fusion``: signal processing, CNN
inference, estimators).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time

import numpy as np


def _python_work() -> None:
    s = 0
    for i in range(12_000_000):
        s += i * i % 7
    if s < 0:  # pragma: no cover - keeps the loop from being optimised away
        print(s)


def _abs_work() -> None:
    from tirenet.bench.abs_eval import run_abs_eval
    from tirenet.seeds import report_seeds

    run_abs_eval(surfaces=["dry_asphalt", "packed_snow"], jumps=(), controllers=("bosch", "friction_aware"),
                 friction_info=("none", "oracle"), seeds=report_seeds(3), include_locked=False, speeds_kmh=(100.0,))


def _fusion_work() -> None:
    from tirenet.bench.fusion import CycleConfig, run_fusion_bench
    from tirenet.checkpoint import DEFAULT_SURFACE_CNN

    run_fusion_bench(DEFAULT_SURFACE_CNN, CycleConfig(route=("regular_asphalt", "packed_snow"), segment_s=6.0))


WORKLOADS = {"python": _python_work, "abs": _abs_work, "fusion": _fusion_work}


def _timed(name: str, start, out) -> None:
    start.wait()
    t = time.perf_counter()
    WORKLOADS[name]()
    out.put(time.perf_counter() - t)


def _together(name: str, procs: int) -> float:
    ctx = mp.get_context("fork")
    start = ctx.Event()
    out = ctx.Queue()
    ps = [ctx.Process(target=_timed, args=(name, start, out)) for _ in range(procs)]
    for p in ps:
        p.start()
    time.sleep(0.5)
    t = time.perf_counter()
    start.set()
    times = [out.get() for _ in ps]
    wall = time.perf_counter() - t
    for p in ps:
        p.join()
    return max(wall, max(times))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--procs", type=int, default=2)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--workloads", nargs="+", default=list(WORKLOADS), choices=list(WORKLOADS))
    args = p.parse_args(argv)
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; "
          f"throughput of {args.procs} processes at once over one alone (ideal {args.procs:.1f})")
    for name in args.workloads:
        WORKLOADS[name]()                              # warm-up: imports, kernel loads
        alone, pair = [], []
        for _ in range(args.repeat):                   # alternated, one of each per round
            alone.append(_together(name, 1))
            pair.append(_together(name, args.procs))
        ratios = [args.procs * a / b for a, b in zip(alone, pair)]
        print(f"{name:7s} alone {min(alone):6.2f}-{max(alone):6.2f} s, {args.procs} at once "
              f"{min(pair):6.2f}-{max(pair):6.2f} s: throughput x{min(ratios):.2f}-{max(ratios):.2f} "
              f"(median x{float(np.median(ratios)):.2f})")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
