"""Drive-cycle benchmark of the integrated friction estimator (``tirenet bench fusion``).

A simulated car drives a route at constant speed (80 km/h by default) over
segments of different surfaces; in each segment the driver rolls freely, brakes
gently, brakes hard, and corners (the slip profile is scaled to the surface so
that the excitation is comparable). Two measurement streams are produced:

- the inner-liner accelerometer of one tire (:func:`tirenet.sensing.rig.simulate_run`
  in chunks of a few revolutions at the current conditions), processed by the
  signal chain and the CNN classifier of a checkpoint into per-revolution class
  probabilities;
- 100 Hz slip ratio, slip angle, Fx, Fy, Mz and load of the same tire from the
  Magic Formula (the tire's ``.tir`` file, the surface's friction scaling), with
  the noise an on-board force estimator would have (``force_noise_frac`` of Fz,
  the target of the vehicle-state observer issue being 5 %; slip noise
  ``slip_noise``).

The force estimators (:class:`~tirenet.estimation.RealtimeEstimator` fx, fy and
mz), the classifier alone and the fusion (:class:`~tirenet.estimation.FrictionFusion`
on the classifier, fx and fy) run on these measurements only; the truth (the
tire's peak friction on the current surface, ``mu_x``) is read by the scoring
alone. The fy estimate is mapped to the longitudinal peak with the tire's own
``mu_x/mu_y`` ratio at the load (a property of the tire file, not of the road).

Limitations (stated): constant speed (no deceleration while braking), one
tire, no load transfer; the Mz estimator is scored but not fused (the brush
moment model does not settle on Magic Formula tires, BENCHMARKS.md Table 3).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tirenet.classify.dataset import cnn_inputs  # noqa: E402
from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier  # noqa: E402
from tirenet.estimation import FrictionFusion, RealtimeEstimator  # noqa: E402
from tirenet.estimation.fusion import class_friction_map  # noqa: E402
from tirenet.sensing.dsp import process_run  # noqa: E402
from tirenet.sensing.rig import TIRES, RunConditions, simulate_run  # noqa: E402
from tirenet.tire.magic_formula import MagicFormula  # noqa: E402
from tirenet.tire.surfaces import get_surface  # noqa: E402
from tirenet.tire.tir import SAMPLE_TIR_61  # noqa: E402

__all__ = ["CycleConfig", "run_fusion_bench", "format_fusion", "plot_fusion", "TARGETS"]

TARGETS = {"within_frac": 0.95, "reconverge_s": 1.0, "update_us": 50.0}
"""Issue 4 targets: fused within +/-10 % for >= 95 % of the cycle, re-convergence <= 1 s."""


@dataclass(frozen=True)
class CycleConfig:
    """The drive cycle.

    Attributes
    ----------
    route : tuple of str
        Surfaces of the segments, in order (must be classes of the checkpoint).
    segment_s : float
        Duration of each segment [s].
    speed_kmh : float
        Vehicle speed [km/h].
    fz_n : float
        Wheel load [N].
    pressure_pa : float
        Inflation pressure [Pa].
    rate_hz : float
        Force/slip measurement rate [Hz].
    force_noise_frac : float
        Std of the Fx, Fy measurement noise as a fraction of Fz.
    mz_noise_nm : float
        Std of the Mz measurement noise [N m].
    slip_noise : float
        Std of the slip-ratio and slip-angle [rad] measurement noise.
    tir_path : str
        Tire model of the force data.
    rig_tire : str
        Tire of the accelerometer simulation (:data:`tirenet.sensing.rig.TIRES`).
    chunk_rev : int
        Revolutions per accelerometer simulation chunk.
    band : float
        Accuracy band for the scoring (0.1 = +/-10 %).
    seed : int
    """

    route: tuple[str, ...] = ("regular_asphalt", "wet_asphalt", "gravel", "smooth_asphalt", "rough_asphalt")
    segment_s: float = 20.0
    speed_kmh: float = 80.0
    fz_n: float = 4000.0
    pressure_pa: float = 2.3e5
    rate_hz: float = 100.0
    force_noise_frac: float = 0.03
    mz_noise_nm: float = 2.0
    slip_noise: float = 0.002
    tir_path: str = str(SAMPLE_TIR_61)
    rig_tire: str = "205/55R16"
    chunk_rev: int = 3
    band: float = 0.10
    seed: int = 0


def _profile(t: np.ndarray, seg_s: float, kappa_pk: np.ndarray, alpha_pk: np.ndarray):
    """Slip ratio and slip angle of the manoeuvres within each segment (fractions of the peak slips)."""
    u = (t % seg_s) / seg_s  # phase within the segment
    sr = np.zeros_like(t)
    sa = np.zeros_like(t)

    def bump(lo, hi, ramp):  # trapezoid 0 -> 1 -> 0 over [lo, hi] (phase units)
        up = np.clip((u - lo) / ramp, 0, 1)
        down = np.clip((hi - u) / ramp, 0, 1)
        return np.minimum(up, down)

    sr -= 0.08 * kappa_pk * bump(0.20, 0.35, 0.05)  # gentle braking (~30 % utilisation)
    sr -= 1.3 * kappa_pk * bump(0.50, 0.65, 0.06)   # hard braking (past the peak, ABS-like)
    sa += 0.9 * alpha_pk * bump(0.75, 0.95, 0.08)   # cornering
    return sr, sa


def _peak_slips(mf: MagicFormula, fz: float, scale: float) -> tuple[float, float]:
    k = np.linspace(0, 0.5, 5001)
    a = np.linspace(0, 0.4, 4001)
    kp = k[np.argmax(np.abs(mf.pure_fx(-k, fz, mu_scale=scale)))]
    ap = a[np.argmax(np.abs(mf.pure_fy(a, fz, mu_scale=scale)))]
    return float(kp), float(ap)


def run_fusion_bench(checkpoint: str | Path, cfg: CycleConfig = CycleConfig(),
                     progress: Callable[[Iterable], Iterable] | None = None) -> dict:
    """Simulate the cycle, run every estimator, score them; returns a JSON-ready dict."""
    rng = np.random.default_rng(cfg.seed)
    clf = OnnxSurfaceClassifier(checkpoint)
    missing = [s for s in cfg.route if s not in clf.classes]
    if missing:
        raise ValueError(f"route surfaces {missing} are not classes of the classifier {clf.classes}")
    mf = MagicFormula.from_tir(cfg.tir_path)
    fz = cfg.fz_n
    v = cfg.speed_kmh / 3.6
    n_seg = len(cfg.route)
    dt = 1.0 / cfg.rate_hz
    t = np.arange(int(round(n_seg * cfg.segment_s * cfg.rate_hz))) * dt
    seg = np.minimum((t // cfg.segment_s).astype(int), n_seg - 1)
    scales = np.array([get_surface(s).mf_mu_scale for s in cfg.route])
    peaks = np.array([_peak_slips(mf, fz, s) for s in scales])
    sr, sa = _profile(t, cfg.segment_s, peaks[seg, 0], peaks[seg, 1])
    mu_x_file = float(mf.peak_friction(fz, direction="x"))
    # truth: the tire's longitudinal peak friction on each surface (scoring only)
    mu_true_seg = np.array([float(np.max(np.abs(mf.pure_fx(-np.linspace(0, 0.5, 5001), fz, mu_scale=s)))) / fz
                            for s in scales])
    mu_y_seg = np.array([float(np.max(np.abs(mf.pure_fy(np.linspace(0, 0.4, 4001), fz, mu_scale=s)))) / fz
                         for s in scales])
    ratio_xy = float(np.median(mu_true_seg / mu_y_seg))  # tire property (it does not vary with the scale)
    mu_true = mu_true_seg[seg]
    # force measurements (MF combined slip, package convention)
    f = mf.forces(sr, sa, fz, mu_scale=scales[seg])
    fx_m = f.fx + rng.normal(0, cfg.force_noise_frac * fz, t.size)
    fy_m = f.fy + rng.normal(0, cfg.force_noise_frac * fz, t.size)
    mz_m = f.mz + rng.normal(0, cfg.mz_noise_nm, t.size)
    sr_m = sr + rng.normal(0, cfg.slip_noise, t.size)
    sa_m = sa + rng.normal(0, cfg.slip_noise, t.size)

    # accelerometer -> per-revolution class probabilities (chunks at the current conditions)
    tire = TIRES[cfg.rig_tire]
    period = 2 * math.pi * tire.radius_m / v
    chunk_s = cfg.chunk_rev * period
    rev_t, rev_p = [], []
    starts = np.arange(0.0, t[-1], chunk_s)
    for t0 in (progress(starts) if progress else starts):
        i = min(int(t0 * cfg.rate_hz), t.size - 1)
        j = min(int((t0 + chunk_s) * cfg.rate_hz), t.size)
        cond = RunConditions(cfg.route[seg[i]], v, fz_n=fz, pressure_pa=cfg.pressure_pa,
                             slip_ratio=float(np.clip(np.mean(sr[i:j]), -0.85, 0.95)),
                             slip_angle_rad=float(np.clip(np.mean(sa[i:j]), -0.34, 0.34)), tire=tire)
        run, _truth = simulate_run(cond, rng, n_rev=cfg.chunk_rev + 1)
        res = process_run(run.radial, run.circumferential, run.fs_hz, speed_mps=v, spectrogram=True,
                          spectrogram_source="raw")
        if res.n_accepted == 0:
            continue
        # conditions as the car measures them (slip from the measured streams)
        spec, side = cnn_inputs(res.spectrogram, res.centripetal_mps2, np.mean(sr_m[i:j]),
                                np.mean(sa_m[i:j]), res.levels)
        p = clf.predict_proba({"spectrogram": spec, "conditions": side})
        for k in range(res.n_accepted):
            rev_t.append(t0 + res.trailing_idx[k] / run.fs_hz)
            rev_p.append(p[k])
    rev_t = np.asarray(rev_t)
    rev_p = np.asarray(rev_p)
    order = np.argsort(rev_t)
    rev_t, rev_p = rev_t[order], rev_p[order]

    # estimators on the measurements
    ests = {m: RealtimeEstimator(m, a=float(mf.contact_half_length(fz)) if m == "mz" else None)
            for m in ("fx", "fy", "mz")}
    cm, cv = class_friction_map(clf.classes, tire=mf, fz_n=fz)
    fusion = FrictionFusion(clf.classes)
    fusion.state.class_mu, fusion.state.class_var = list(cm), list(cv)
    clf_only = FrictionFusion(clf.classes)
    clf_only.state.class_mu, clf_only.state.class_var = list(cm), list(cv)
    out = {k: np.empty(t.size) for k in ("fx", "fy", "mz", "classifier", "fused", "fused_sigma")}
    dominant = []
    r = 0
    for i in range(t.size):
        e_fx = ests["fx"].update(float(sr_m[i]), float(fx_m[i]), fz)
        e_fy = ests["fy"].update(float(sa_m[i]), float(fy_m[i]), fz)
        e_mz = ests["mz"].update(float(sa_m[i]), float(mz_m[i]), fz)
        fy_as_x = e_fy._replace(mu=e_fy.mu * ratio_xy, mu_std=e_fy.mu_std * ratio_xy)
        fused_out = clf_out = None
        while r < rev_t.size and rev_t[r] <= t[i]:
            fused_out = fusion.update(float(rev_t[r]), class_proba=rev_p[r], slip_ratio=float(sr_m[i]),
                                      slip_angle=float(sa_m[i]))
            clf_out = clf_only.update(float(rev_t[r]), class_proba=rev_p[r], slip_ratio=float(sr_m[i]),
                                      slip_angle=float(sa_m[i]))
            r += 1
        fused_out = fusion.update(float(t[i]), slip_ratio=float(sr_m[i]), slip_angle=float(sa_m[i]),
                                  estimates={"fx": e_fx, "fy": fy_as_x})
        clf_out = clf_only.update(float(t[i]))
        out["fx"][i], out["fy"][i], out["mz"][i] = e_fx.mu, fy_as_x.mu, e_mz.mu
        out["classifier"][i] = clf_out.mu
        out["fused"][i], out["fused_sigma"][i] = fused_out.mu, fused_out.sigma
        dominant.append(fused_out.dominant)

    # scoring
    scores = {}
    changes = [k * cfg.segment_s for k in range(1, n_seg)]
    for name in ("fx", "fy", "mz", "classifier", "fused"):
        err = out[name] / mu_true - 1.0
        inside = np.abs(err) <= cfg.band
        reconv, first = [], []
        for tc in changes:
            m = (t >= tc) & (t < tc + cfg.segment_s)
            idx = np.flatnonzero(m)
            bad = idx[~inside[idx]]
            good = idx[inside[idx]]
            first.append(float(t[good[0]] - tc) if good.size else None)
            if bad.size == 0:
                reconv.append(0.0)
            elif bad[-1] == idx[-1]:
                reconv.append(None)  # not inside at the end of the segment
            else:
                reconv.append(float(t[bad[-1] + 1] - tc))
        scores[name] = {"within_frac": float(inside.mean()),
                        "rmse": float(np.sqrt(np.mean((out[name] - mu_true) ** 2))),
                        "reconverge_s": reconv, "first_entry_s": first}
    util = np.hypot(f.fx, f.fy) / (mu_true * fz)
    dom = {s: float(np.mean(np.asarray(dominant) == s)) for s in set(dominant)}
    return {
        "config": asdict(cfg),
        "classes": list(clf.classes),
        "mu_true_segments": mu_true_seg.tolist(),
        "mu_x_over_mu_y": ratio_xy,
        "mu_x_file": mu_x_file,
        "scores": scores,
        "dominant_share": dom,
        "revolutions": int(rev_t.size),
        "targets": TARGETS,
        "trace": {"t_s": t.tolist(), "mu_true": mu_true.tolist(), "utilization": util.tolist(),
                  "segment": seg.tolist(), "dominant": dominant,
                  **{k: v.tolist() for k, v in out.items()}},
    }


def format_fusion(res: dict) -> str:
    """Markdown table of :func:`run_fusion_bench`."""
    def rc(v):
        return "never" if v is None else f"{v:.2f}"

    lines = ["| estimator | within +/-10 % | RMSE | first inside after each change [s] | "
             "settled (inside to the segment's end) after each change [s] |",
             "|---|---|---|---|---|"]
    for name, s in res["scores"].items():
        lines.append(f"| {name} | {100 * s['within_frac']:.1f} % | {s['rmse']:.3f} | "
                     f"{', '.join(rc(v) for v in s['first_entry_s'])} | "
                     f"{', '.join(rc(v) for v in s['reconverge_s'])} |")
    fused = res["scores"]["fused"]
    def worst(key):
        vals = fused[key]
        return "never" if any(v is None for v in vals) else f"{max(vals):.2f} s"

    lines += ["", f"Fused: {100 * fused['within_frac']:.1f} % of the cycle within +/-10 % (target >= "
                  f"{100 * res['targets']['within_frac']:.0f} %); after a surface change, worst first "
                  f"entry {worst('first_entry_s')} and worst settling {worst('reconverge_s')} "
                  f"(target <= {res['targets']['reconverge_s']:.0f} s). Dominant source share: "
              + ", ".join(f"{k} {100 * v:.0f} %" for k, v in sorted(res["dominant_share"].items()))]
    return "\n".join(lines)


def plot_fusion(res: dict, path: Path) -> Path:
    """mu_hat +/- sigma over the truth, with utilisation and the surface segments."""
    tr = {k: np.asarray(v) for k, v in res["trace"].items() if k != "dominant"}
    t = tr["t_s"]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(13, 7), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    seg_s = res["config"]["segment_s"]
    for k, s in enumerate(res["config"]["route"]):
        ax.axvspan(k * seg_s, (k + 1) * seg_s, color=f"C{k}", alpha=0.06)
        ax.text(k * seg_s + 0.5, 0.05, get_surface(s).label, fontsize=8)
    ax.plot(t, tr["mu_true"], "k", lw=2, label="true peak friction")
    ax.fill_between(t, tr["mu_true"] * 0.9, tr["mu_true"] * 1.1, color="k", alpha=0.08, label="+/-10 %")
    ax.plot(t, tr["classifier"], color="C2", lw=1, alpha=0.8, label="classifier only")
    ax.plot(t, tr["fx"], color="C1", lw=1, alpha=0.6, label="LM fx only (held)")
    ax.plot(t, tr["fy"], color="C4", lw=1, alpha=0.6, label="LM fy only (held)")
    ax.plot(t, tr["fused"], color="C3", lw=1.6, label="fused")
    ax.fill_between(t, tr["fused"] - tr["fused_sigma"], tr["fused"] + tr["fused_sigma"], color="C3", alpha=0.2)
    ax.set_ylim(0, 1.6)
    ax.set_ylabel("peak friction [-]")
    ax.legend(fontsize=8, ncol=3, loc="upper right")
    ax.grid(alpha=0.3)
    ax2.plot(t, tr["utilization"], color="0.3")
    ax2.set_ylabel("utilisation")
    ax2.set_xlabel("time [s]")
    ax2.grid(alpha=0.3)
    fig.suptitle(f"Integrated friction estimate over the drive cycle ({res['config']['speed_kmh']:.0f} km/h)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
