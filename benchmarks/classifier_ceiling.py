"""Upper bound on road-surface accuracy from texture level alone, on the rig simulator.

    .venv/bin/python benchmarks/classifier_ceiling.py
    .venv/bin/python benchmarks/classifier_ceiling.py --runs 4000 --classes smooth_asphalt regular_asphalt rough_asphalt

In :func:`tirenet.sensing.rig.simulate_run` the dry asphalts (and, at low slip, packed
snow against them) differ in their texture excitation only through its level: the
spectral shape of the texture does not depend on the surface's macrotexture depth, and
the per-run draws of the depth (lognormal about the catalogue's MPD) and the tread
temperature scale that level. A classifier that measured each run's texture level
*exactly* (no sensor noise, no estimation variance, known speed, load and tire) could
still not tell two surfaces apart where their level distributions overlap. This script
estimates that Bayes limit: it simulates ``--runs`` runs per class at one fixed operating
point (60 km/h, 4 kN, 2.3 bar, 205/55R16, free rolling), reads the true texture rms
level of each run from the simulator's truth (its nuisance draws through
:func:`tirenet.sensing.rig.texture_rms_level`, an analysis of the simulator, never a
classifier input), and classifies it with the
Bayes rule (equal priors, class densities by histogram of ``log`` level, fitted on one
half of the runs, scored on the other). It is an upper bound for the surfaces that
differ only by texture; other cues (water, stones, stick-slip at high slip, the snow
patch) are outside it, so classes with such cues are better separated than this.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tirenet.sensing.rig import LINER_OFFSET_M, TIRES, RunConditions, simulate_run, texture_rms_level

DEFAULT_CLASSES = ("smooth_asphalt", "regular_asphalt", "rough_asphalt", "packed_snow")


def texture_levels(surface: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """True texture rms level [m/s^2] of ``n`` simulated runs (one revolution each)."""
    tire = TIRES["205/55R16"]
    cond = RunConditions(surface, 60 / 3.6, 4000.0, 2.3e5, tire=tire)
    out = np.empty(n)
    for i in range(n):
        _, truth = simulate_run(cond, rng, n_rev=1)
        nz = truth.nuisance
        out[i] = texture_rms_level(nz["mpd_mm"], nz["temperature_c"], cond.speed_mps,
                                   tire.radius_m - LINER_OFFSET_M)
    return out


def bayes_accuracy(levels: dict[str, np.ndarray], bins: int = 80) -> dict[str, float]:
    """Per-class recall of the histogram Bayes rule on ``log(level)``; fit on even, score on odd."""
    names = list(levels)
    logs = {k: np.log(v) for k, v in levels.items()}
    lo = min(x.min() for x in logs.values())
    hi = max(x.max() for x in logs.values())
    edges = np.linspace(lo, hi + 1e-9, bins + 1)
    dens = np.array([np.histogram(logs[k][0::2], bins=edges, density=True)[0] for k in names])
    dens += 1e-9 * np.arange(len(names))[:, None]  # ties (empty bins): the last class
    rec = {}
    for i, k in enumerate(names):
        test = logs[k][1::2]
        b = np.clip(np.searchsorted(edges, test, side="right") - 1, 0, bins - 1)
        rec[k] = float(np.mean(dens[:, b].argmax(0) == i))
    return rec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--classes", nargs="+", default=list(DEFAULT_CLASSES),
                    help="catalogue surfaces (default: the three dry asphalts and packed snow)")
    ap.add_argument("--runs", type=int, default=2000, help="runs per class (default 2000)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.runs < 20:
        ap.error("--runs must be >= 20")
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    levels = {c: texture_levels(c, args.runs, rng) for c in args.classes}
    print(f"simulated {args.runs} runs per class in {time.perf_counter() - t0:.0f} s")
    print("| class | texture rms median [m/s^2] | 5-95 % | Bayes recall, level alone |")
    print("|---|---|---|---|")
    rec = bayes_accuracy(levels)
    for c in args.classes:
        q = np.percentile(levels[c], [5, 50, 95])
        print(f"| {c} | {q[1]:.2f} | {q[0]:.2f}-{q[2]:.2f} | {100 * rec[c]:.1f} % |")
    print(f"\nmean recall over these classes: {100 * np.mean(list(rec.values())):.1f} %")
    if len(args.classes) > 1:
        for c in args.classes:
            others = {k: v for k, v in levels.items() if k != c}
            if len(others) > 1:
                r = bayes_accuracy(others)
                print(f"without {c}: mean {100 * np.mean(list(r.values())):.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
