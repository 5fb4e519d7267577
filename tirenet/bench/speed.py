"""Speed of the estimators, as ratios against scipy baselines timed in the same run.

- ``RealtimeEstimator.update`` with a 200-point window, against the naive
  real-time implementation: scipy ``least_squares`` (``method="lm"``,
  finite-difference Jacobian) refitting the same window at every point.
- ``fit_brush`` on 200 points (analytic Jacobian), against the same call with
  scipy's finite-difference Jacobian (``jac="2-point"``).
- ``FrictionFusion.update`` with 7 classes and three estimates (no baseline).

Targets: update <= 25 us median, fit_brush <= 2 ms median. The data
are a noisy brush-model braking sweep (1 % of Fz noise) whose last 200 points
bend (the estimator works on every update).
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
from scipy.optimize import least_squares

from tirenet.bench.results import Progress, ticks
from tirenet.estimation import RealtimeEstimator, fit_brush
from tirenet.estimation.fit import prepare_brush_data
from tirenet.tire import brush

__all__ = ["run_speed", "TARGET_UPDATE_US", "TARGET_FIT_MS", "TARGET_FUSION_US"]

TARGET_UPDATE_US = 25.0
TARGET_FIT_MS = 2.0
TARGET_FUSION_US = 50.0  # target: one fusion update <= 50 us
FZ_N = 4500.0  # benchmark load [N]; any car-tire load gives the same timings


def _sweep(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    lam = np.linspace(0.0, -0.2, n)
    return lam, brush.fx(lam, FZ_N, 90000.0, 0.9) + rng.normal(0.0, 0.01 * FZ_N, n)


def _times(fn: Callable[[], object], repeat: int) -> np.ndarray:
    out = np.empty(repeat)
    for i in range(repeat):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out


def _stats(t: np.ndarray) -> dict:
    return {
        "median_us": float(np.median(t) * 1e6),
        "p99_us": float(np.percentile(t, 99) * 1e6),
        "n": int(t.size),
    }


def run_speed(repeat: int = 2000, baseline_repeat: int = 200, seed: int = 0,
              progress: Progress | None = None) -> dict:
    """Time the estimators and their baselines; returns a JSON-ready dict.

    ``progress`` wraps an iterable over the five timed parts (``tqdm``), advanced between
    them, never inside a timed loop.
    """
    tick = ticks(progress, 5)
    rng = np.random.default_rng(seed)
    window = 200
    lam, fx = _sweep(window + repeat, rng)

    # --- RealtimeEstimator.update, timed one point at a time once the window is full
    est = RealtimeEstimator("fx", window=window)
    for k in range(window):
        est.update(float(lam[k]), float(fx[k]), FZ_N)
    pts = list(zip(lam[window:].tolist(), fx[window:].tolist()))
    t_upd = np.empty(len(pts))
    for i, (s, f) in enumerate(pts):
        t0 = time.perf_counter()
        est.update(s, f, FZ_N)
        t_upd[i] = time.perf_counter() - t0

    tick()
    # --- baseline: scipy LM with finite differences, refitting the window per point
    kind, s_all, y_all, fz_all, _a = prepare_brush_data("fx", lam, fx, FZ_N, None)

    def scipy_update(k: int, p0: np.ndarray) -> np.ndarray:
        s = s_all[k - window : k]
        y = y_all[k - window : k]
        w = np.abs(s) / np.max(np.abs(s))

        def res(p):
            return w * (brush._force_ufunc(s, np.exp(p[1]), np.exp(p[0]) * FZ_N) - y)

        return least_squares(res, p0, method="lm", jac="2-point").x

    p = np.log([0.8, 110000.0])
    t_base = np.empty(baseline_repeat)
    for i in range(baseline_repeat):
        k = window + i
        t0 = time.perf_counter()
        p = scipy_update(k, p)
        t_base[i] = time.perf_counter() - t0

    tick()
    # --- fit_brush on 200 points, analytic vs finite-difference Jacobian
    sl, yl = lam[-window:], fx[-window:]
    fit_brush("fx", sl, yl, FZ_N)  # warm the compiled kernels
    t_fit = _times(lambda: fit_brush("fx", sl, yl, FZ_N), max(repeat // 10, 50))
    tick()
    t_fd = _times(lambda: fit_brush("fx", sl, yl, FZ_N, jac="2-point"), max(repeat // 10, 50))
    tick()

    # --- one fusion update (classifier probabilities + three estimates)
    from tirenet.estimation.fusion import FrictionFusion

    classes = ["smooth_asphalt", "regular_asphalt", "rough_asphalt", "wet_asphalt", "gravel",
               "packed_snow", "ice"]
    fusion = FrictionFusion(classes)
    proba = [0.7, 0.1, 0.05, 0.05, 0.04, 0.03, 0.03]
    ests = {"fx": est.estimate, "fy": (0.9, 0.02), "mz": (0.95, 0.05)}
    clock = iter(np.arange(repeat + 1) * 0.01)
    t_fus = _times(lambda: fusion.update(next(clock), class_proba=proba, slip_ratio=-0.01,
                                         estimates=ests), repeat)
    tick()

    upd, base, fit, fd = _stats(t_upd), _stats(t_base), _stats(t_fit), _stats(t_fd)
    return {
        "update": upd,
        "update_baseline_scipy_fd": base,
        "update_speedup": base["median_us"] / upd["median_us"],
        "update_target_us": TARGET_UPDATE_US,
        "update_meets_target": upd["median_us"] <= TARGET_UPDATE_US,
        "fit_brush": fit,
        "fit_brush_baseline_scipy_fd": fd,
        "fit_speedup": fd["median_us"] / fit["median_us"],
        "fit_target_ms": TARGET_FIT_MS,
        "fit_meets_target": fit["median_us"] <= TARGET_FIT_MS * 1e3,
        "fusion": _stats(t_fus),
        "fusion_target_us": TARGET_FUSION_US,
        "fusion_meets_target": float(np.median(t_fus) * 1e6) <= TARGET_FUSION_US,
    }


def format_speed(r: dict) -> str:
    """Markdown table of :func:`run_speed`."""
    u, b, f, d = r["update"], r["update_baseline_scipy_fd"], r["fit_brush"], r["fit_brush_baseline_scipy_fd"]
    ok = lambda v: "yes" if v else "NO"  # noqa: E731
    return "\n".join(
        [
            "| what | median | p99 | baseline (scipy, FD Jacobian) median | speed-up | target | met |",
            "|---|---|---|---|---|---|---|",
            f"| RealtimeEstimator.update, window 200 | {u['median_us']:.1f} us | {u['p99_us']:.1f} us | "
            f"{b['median_us']:.0f} us | {r['update_speedup']:.0f}x | <= {r['update_target_us']:.0f} us | "
            f"{ok(r['update_meets_target'])} |",
            f"| fit_brush, 200 points | {f['median_us'] / 1e3:.3f} ms | {f['p99_us'] / 1e3:.3f} ms | "
            f"{d['median_us'] / 1e3:.3f} ms | {r['fit_speedup']:.1f}x | <= {r['fit_target_ms']:.0f} ms | "
            f"{ok(r['fit_meets_target'])} |",
            f"| FrictionFusion.update, 7 classes + 3 estimates | {r['fusion']['median_us']:.1f} us | "
            f"{r['fusion']['p99_us']:.1f} us | - | - | <= {r['fusion_target_us']:.0f} us | "
            f"{ok(r['fusion_meets_target'])} |",
        ]
    )
