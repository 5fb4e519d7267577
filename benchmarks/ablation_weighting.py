"""Ablation of the real-time estimator's settings on the Table 3 sweeps (BENCHMARKS.md).

    python benchmarks/ablation_weighting.py --signal fx --weight-power 0 2 4 8
    python benchmarks/ablation_weighting.py --signal fy --weight-power 0

Prints, per setting, the median/worst utilisation [%] over the seeds for
MF 6.1 high/low and MF 5.2 high/low friction (no fixed slip threshold; the paper's
line through the origin in the nonlinearity test unless --intercept).
"""

from __future__ import annotations

import argparse

import numpy as np

from tirenet.bench.table3 import Table3Config, _stream, make_sweep, score_utilization
from tirenet.estimation import RealtimeEstimator
from tirenet.tire import SAMPLE_TIR_52, SAMPLE_TIR_61, MagicFormula, get_surface


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--signal", choices=("fx", "fy"), default="fx")
    p.add_argument("--weight-power", type=float, nargs="+", default=[0.0, 2.0, 4.0, 8.0])
    p.add_argument("--window", type=int, nargs="+", default=[200])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--intercept", action="store_true",
                   help="linear reference with an intercept (the estimator's default); "
                   "without it the paper's line through the origin, as in BENCHMARKS.md")
    args = p.parse_args(argv)
    cfg = Table3Config()
    levels = (("high", get_surface(cfg.high_surface).mf_mu_scale),
              ("low", get_surface(cfg.low_surface).mf_mu_scale))
    tires = {"MF61": MagicFormula.from_tir(SAMPLE_TIR_61), "MF52": MagicFormula.from_tir(SAMPLE_TIR_52)}
    for wp in args.weight_power:
        for w in args.window:
            cells = []
            for name, mf in tires.items():
                for lvl, scale in levels:
                    us = []
                    for seed in range(args.seeds):
                        d = make_sweep(mf, args.signal, scale, mf.fnomin_n, np.random.default_rng([seed, 7]), cfg)
                        # wp and w bound as defaults (B023); _stream calls the factory at once, so unchanged
                        mu, valid = _stream(lambda wp=wp, w=w: RealtimeEstimator(args.signal, weight_power=wp, window=w,
                                                                                 line_intercept=args.intercept),
                                            d, None)
                        u = score_utilization(mu, valid, d.mu_true, d.utilization, cfg.band)
                        us.append(np.inf if u is None else 100 * u)
                    cells.append(f"{name} {lvl}: {np.median(us):.0f}/{max(us):.0f}")
            print(f"weight_power={wp:g} window={w}: " + " | ".join(cells))


if __name__ == "__main__":
    main()
