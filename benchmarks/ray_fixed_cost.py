"""What a local Ray instance costs before and after the work: the engine's fixed part.

    python benchmarks/ray_fixed_cost.py [--workers 2] [--idle-s 30]

In a fresh process, through :func:`tirenet.parallel.ray_session` (the settings of
``tirenet sweep eval`` and ``tirenet reproduce --workers N``), it times:

1. ``ray.init`` of a local instance with ``--workers`` CPUs;
2. the first ``--workers`` ABS cells at once (each worker process imports tirenet and loads
   the numba kernels from the cache) against the next ``--workers`` cells of the same
   groups (the same worker processes, warm): the difference is each worker's start-up;
3. the CPU time that Ray's own processes (GCS, raylet, agents, idle workers) take while the
   instance idles for ``--idle-s`` seconds, as a share of the machine;
4. ``ray.shutdown``.

These are the parts of a parallel run that the serial run has not (the serial bench's
process has imported and loaded everything before its clock starts). The numba kernels
are compiled (and cached) by a warm-up cell in this process first.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def _ray_cpu_s(me: int) -> dict[int, tuple[str, float]]:
    import psutil

    out: dict[int, tuple[str, float]] = {}
    for p in psutil.process_iter(["pid", "cmdline"]):
        cl = " ".join(p.info["cmdline"] or [])
        if p.pid != me and ("/ray/" in cl or cl.startswith("ray::")):
            try:
                t = p.cpu_times()
                out[p.pid] = (cl[:60], t.user + t.system)
            except psutil.Error:
                pass
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--idle-s", type=float, default=30.0)
    args = p.parse_args(argv)

    from tirenet.parallel import ray_session
    from tirenet.seeds import report_seeds
    from tirenet.sweep.config import parse_eval_sweep
    from tirenet.sweep.engine import attempt_cell

    n = args.workers
    sweep = parse_eval_sweep({"bench": "abs", "axes": {"case": ["dry_asphalt"], "seed": list(report_seeds(2 * n)),
                                                       "controller": ["bosch"], "friction_info": ["none"]}})
    cells = sweep.cells()
    meta = {"code_version": "bench", "tirenet_version": "bench"}
    attempt_cell(sweep.bench, cells[0], sweep.options, meta, 0)          # warm-up: compile / cache
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    with ray_session(None, n) as ray:
        t_init = time.perf_counter() - t0
        task = ray.remote(num_cpus=1, max_retries=0)(attempt_cell)

        def batch(cs) -> float:
            t = time.perf_counter()
            rows = ray.get([task.remote(sweep.bench, c, sweep.options, meta, 0) for c in cs])
            if any(r["status"] != "ok" for r in rows):
                raise RuntimeError([r.get("error") for r in rows])
            return time.perf_counter() - t

        t_first = batch(cells[:n])
        t_warm = batch(cells[n:2 * n])
        a = _ray_cpu_s(os.getpid())
        time.sleep(args.idle_s)
        b = _ray_cpu_s(os.getpid())
        idle_cpu = sum(b[k][1] - a[k][1] for k in b if k in a)
        t1 = time.perf_counter()
    t_shut = time.perf_counter() - t1
    cores = os.cpu_count() or 1
    print(f"local Ray, {n} CPUs, {cores} cores, load average {load0:.2f} -> {os.getloadavg()[0]:.2f}")
    print(f"ray.init:                                {t_init:6.2f} s")
    print(f"first {n} ABS cells (worker start-up):     {t_first:6.2f} s")
    print(f"next {n} ABS cells (warm workers):         {t_warm:6.2f} s")
    print(f"  start-up per worker, first - warm:     {t_first - t_warm:6.2f} s")
    print(f"ray.shutdown:                            {t_shut:6.2f} s")
    print(f"fixed part (init + start-up + shutdown): {t_init + t_first - t_warm + t_shut:6.2f} s")
    print(f"Ray's processes idling {args.idle_s:.0f} s: {idle_cpu:.2f} s CPU = "
          f"{100 * idle_cpu / (args.idle_s * cores):.1f} % of the machine")
    return 0


if __name__ == "__main__":
    sys.exit(main())
