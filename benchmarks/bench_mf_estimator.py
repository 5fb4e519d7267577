"""Time per update of :class:`tirenet.estimation.MFEstimator` against scipy, same run.

    python benchmarks/bench_mf_estimator.py
    python benchmarks/bench_mf_estimator.py --updates 400 --scipy-updates 20 --json out.json

For each mode (fx, fy, mz, fy+mz) a noisy Table 3 sweep (``tirenet.bench.table3``
defaults: 400 points to 1.5x the peak slip, dry asphalt, noise 1 % of Fz and 1 N m) from
the shipped MF 5.2 tire (the plant) is streamed into the estimator on the nominal MF 6.1
tire. After the 200-point window is full, every further update is timed (each iterates
over the full window: ``max_iter`` passes of the LM, none skipped): median, 90th and 99th
percentile [us]. The baseline is the same fit done by scipy, :func:`mf_fit_scipy`
(``least_squares``, trf, bounds, the model evaluated by ``MagicFormula`` itself,
finite-difference Jacobian), warm-started on the same window at each of
``--scipy-updates`` updates; the ratio is scipy median / kernel median in this process.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np

from tirenet.bench.table3 import Table3Config, make_sweep
from tirenet.estimation import MFEstimator
from tirenet.estimation.mf_estimator import mf_fit_scipy
from tirenet.tire.tables import load_tire
from tirenet.tire.tir import SAMPLE_TIR_52, SAMPLE_TIR_61

MODES = ("fx", "fy", "mz", "fy+mz")


def bench_mode(mode: str, updates: int, scipy_updates: int, seed: int = 0) -> dict:
    cfg = Table3Config(n_points=200 + updates)
    plant, model = load_tire(SAMPLE_TIR_52), load_tire(SAMPLE_TIR_61)
    fz = plant.fnomin_n
    signal = "mz" if "mz" in mode else mode
    d = make_sweep(plant, signal, 1.0, fz, np.random.default_rng(seed), cfg)
    aux = d.aux_fy if mode == "fy+mz" else None
    est = MFEstimator(mode, model, sigma_force=cfg.noise_force_frac * fz,
                      sigma_mz=cfg.noise_mz_nm)
    w = est.state.params.window
    s_list, y_list = d.slip.tolist(), d.measured.tolist()
    f_list = aux.tolist() if aux is not None else [None] * len(s_list)
    for k in range(w):
        est.update(s_list[k], y_list[k], fz, f_list[k])
    times = np.empty(updates)
    for i in range(updates):
        k = w + i
        t0 = time.perf_counter()
        est.update(s_list[k], y_list[k], fz, f_list[k])
        times[i] = time.perf_counter() - t0
    # scipy, warm-started, on the same windows (points w .. w + scipy_updates)
    p = np.zeros(1 + len(est.nuisance))
    t_sc = np.empty(scipy_updates)
    for i in range(scipy_updates):
        k = w + i
        sl = slice(k - w + 1, k + 1)
        t0 = time.perf_counter()
        p, _ = mf_fit_scipy(model, mode, d.slip[sl], d.measured[sl], fz,
                            None if aux is None else aux[sl], p0=p,
                            sigma_force=cfg.noise_force_frac * fz, sigma_mz=cfg.noise_mz_nm,
                            tight=False)
        t_sc[i] = time.perf_counter() - t0
    med = float(np.median(times)) * 1e6
    med_sc = float(np.median(t_sc)) * 1e6
    return {
        "mode": mode, "window": w, "updates": updates, "max_iter": est.state.params.max_iter,
        "median_us": med, "p90_us": float(np.percentile(times, 90)) * 1e6,
        "p99_us": float(np.percentile(times, 99)) * 1e6,
        "scipy_median_us": med_sc, "speedup": med_sc / med,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=400, help="timed updates per mode")
    ap.add_argument("--scipy-updates", type=int, default=20, help="timed scipy refits per mode")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    # compile (or load from the cache) before timing
    bench_mode("fx", 5, 1)
    rows = [bench_mode(m, args.updates, args.scipy_updates) for m in MODES]
    print("| mode | window | LM passes/update | median us | p90 us | p99 us | scipy median us "
          "| speed-up |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['mode']} | {r['window']} | {r['max_iter']} | {r['median_us']:.1f} | "
              f"{r['p90_us']:.1f} | {r['p99_us']:.1f} | {r['scipy_median_us']:.0f} | "
              f"{r['speedup']:.0f}x |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
