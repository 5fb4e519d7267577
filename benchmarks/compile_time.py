"""Numba compile time of the estimator kernels from an empty cache, and where it goes.

Each kernel is compiled in a fresh process with its own empty ``NUMBA_CACHE_DIR`` (so the
figure is the compile a fresh clone pays, not a cache load); CPU seconds of the first call,
wall beside them. ``--profile`` adds numba's ``numba:compile`` events of the run: the time
of every function compiled under the kernel (callees and numba's own overloads included,
nested times counted in their callers too), the largest first.

    python benchmarks/compile_time.py --repeat 3                 # chain, two-track, realtime, ABS-v0
    python benchmarks/compile_time.py --kernel chain --profile   # where the chain's compile goes
    PYTHONPATH=/path/to/other/checkout python benchmarks/compile_time.py   # another commit

Run the commits to compare alternately, on an otherwise idle machine, and record the load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

KERNELS = ("chain", "two_track", "realtime", "abs_estimated")


def _first_call(kernel: str) -> None:
    """The first call of ``kernel`` (compiles it and its callees)."""
    import numpy as np

    if kernel == "chain":
        from tirenet.estimation.vehicle_state import SensorFrame, VehicleStateEstimator

        VehicleStateEstimator().step(SensorFrame(
            gyro_radps=np.zeros(3), accel_mps2=np.array([0.0, 0.0, 9.81]),
            wheel_speed_radps=np.full(4, 60.0), steering_wheel_rad=0.0, pressure_pa=np.zeros(4)))
    elif kernel == "two_track":
        from tirenet.vehicle.two_track import TwoTrackVehicle

        TwoTrackVehicle().step(0.0, None, 1)
    elif kernel == "realtime":
        from tirenet.estimation import RealtimeEstimator

        RealtimeEstimator("fx").update(0.01, 100.0, 4000.0)
    elif kernel == "abs_estimated":
        import gymnasium as gym

        import envs  # noqa: F401  (registers the ids)

        env = gym.make("tirenet/ABS-v0", friction_info="estimated")
        env.reset(seed=0)
        env.step(env.action_space.sample())
    else:
        raise SystemExit(f"unknown kernel {kernel!r}; one of {', '.join(KERNELS)}")


def _child(kernel: str, profile: bool) -> None:
    """In the fresh process: time the first call, print one JSON line."""
    import contextlib

    from numba.core import event as ev

    with (ev.install_recorder("numba:compile") if profile else contextlib.nullcontext()) as rec:
        w0, c0 = time.perf_counter(), time.process_time()
        _first_call(kernel)
        out: dict = {"kernel": kernel, "cpu_s": time.process_time() - c0, "wall_s": time.perf_counter() - w0}
    if rec is not None:
        stack: list[tuple[str, float]] = []
        tot: dict[str, float] = {}
        for ts, e in rec.buffer:
            d = e.data.get("dispatcher")
            name = f"{d.py_func.__module__}.{d.py_func.__qualname__}" if d is not None else "?"
            if e.is_start:
                stack.append((name, ts))
            else:
                n, t0 = stack.pop()
                tot[n] = tot.get(n, 0.0) + ts - t0
        out["profile"] = sorted(tot.items(), key=lambda kv: -kv[1])
    print(json.dumps(out))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kernel", nargs="+", choices=KERNELS, default=list(KERNELS))
    ap.add_argument("--repeat", type=int, default=1, help="fresh processes per kernel")
    ap.add_argument("--profile", action="store_true", help="print the compile events' times too")
    ap.add_argument("--top", type=int, default=15, help="rows of the profile")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child, args.profile)
        return
    print(f"load average before: {' / '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    for k in args.kernel:
        for _ in range(args.repeat):
            with tempfile.TemporaryDirectory() as cache:
                env = dict(os.environ, NUMBA_CACHE_DIR=cache)
                # this checkout's package unless PYTHONPATH names another
                env.setdefault("PYTHONPATH", str(Path(__file__).resolve().parents[1]))
                cmd = [sys.executable, __file__, "--child", k] + (["--profile"] if args.profile else [])
                p = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if p.returncode != 0:
                raise SystemExit(f"{k}: the child failed:\n{p.stderr[-2000:]}")
            res = json.loads(p.stdout.strip().splitlines()[-1])
            print(f"{k}: {res['cpu_s']:.1f} s CPU ({res['wall_s']:.1f} s wall)", flush=True)
            for name, secs in res.get("profile", [])[: args.top]:
                print(f"    {secs:7.2f} s  {name}")
    print(f"load average after: {' / '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
