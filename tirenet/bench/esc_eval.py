"""FMVSS 126 sine-with-dwell evaluation of the rule-based ESC controllers on ``ESC-v0``.

``run_esc_eval`` runs every (surface, controller, first-lobe direction, amplitude factor)
case once (seed 0: the sensor noise; FMVSS 126 S7.9 runs the series with the first lobe
counter-clockwise (left) and clockwise (right), and a vehicle passes only if it passes
both), ``format_esc`` makes the Markdown summary, ``plot_esc`` the
yaw-rate traces at the largest amplitude. The friction-aware controller is told the
oracle friction (``friction_info="oracle"``), ``aware_estimated`` is the same controller
told the friction the vehicle-state estimator adapts from production-grade sensors
(``friction_info="estimated"``); the unaware one and "no ESC" run with
``friction_info="none"`` (assumed 0.8).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tirenet.bench.envs import make_env
from tirenet.bench.results import Progress, ticks
from tirenet.control.esc import CONTROLLERS, make_controller
from tirenet.errors import InputError

__all__ = ["run_esc_eval", "esc_case_row", "esc_summary", "format_esc", "format_esc_cases", "plot_esc",
           "AMPLITUDE_FACTORS",
           "FIRST_LOBES"]

AMPLITUDE_FACTORS = tuple(1.5 + 0.5 * k for k in range(11))   # 1.5 ... 6.5
FIRST_LOBES = ("left", "right")                                 # FMVSS 126 S7.9: both directions


def _num(x: Any) -> float | None:
    if x is None:
        return None
    x = float(x)
    return None if not math.isfinite(x) else x


def esc_case_row(surface: str, controller: str, amplitude_factor: float, env: Any,
                 info: dict[str, Any], runtime_s: float) -> dict[str, Any]:
    """One JSON-ready case of a sine-with-dwell series from :func:`run_esc_episode`'s info."""
    f = info["fmvss126"]
    return {
        "surface": surface, "controller": controller, "first_lobe": env.config["first_lobe"],
        "amplitude_factor": float(amplitude_factor),
        "amplitude_deg": env.amplitude_deg,
        "yrr_1_0": _num(f["yrr_1_0"]), "yrr_1_75": _num(f["yrr_1_75"]),
        "lateral_displacement_m": _num(f["lateral_displacement_m"]),
        "lateral_applies": f["lateral_applies"],
        "pass_yrr_1_0": f["pass_yrr_1_0"], "pass_yrr_1_75": f["pass_yrr_1_75"],
        "pass_lateral": f["pass_lateral"], "passed": f["passed"], "spun": f["spun"],
        "max_abs_beta_deg": math.degrees(info["max_abs_beta_rad"]),
        "rms_yaw_error_radps": info["rms_yaw_error_radps"],
        "runtime_s": runtime_s,
    }


def esc_summary(cases: list[dict[str, Any]], surface: str, controller: str) -> dict[str, Any]:
    """Summary of one (surface, controller) series over its amplitudes and directions.

    ``passed_all`` (every case passed), ``passed_yaw_all`` (both YRR criteria at every
    amplitude), ``passed_by_lobe`` (direction -> all passed), ``n_passed``, ``n``,
    ``worst_yrr_1_0`` / ``worst_yrr_1_75`` (the largest signed ratios, which the
    criteria bound), ``min_yrr_1_0`` (the most negative ratio at 1.0 s: a yaw rate
    swinging back past zero, which the signed criterion lets pass),
    ``min_lateral_displacement_m`` (over the amplitudes >= 5A), ``any_spun``,
    ``max_abs_beta_deg``.
    """
    cs = [x for x in cases if x["surface"] == surface and x["controller"] == controller]
    y1 = [x["yrr_1_0"] for x in cs]
    y2 = [x["yrr_1_75"] for x in cs]
    lat = [x["lateral_displacement_m"] for x in cs if x["lateral_applies"]]
    lobes = dict.fromkeys(x["first_lobe"] for x in cs)
    return {
        "passed_all": all(x["passed"] for x in cs),
        "passed_yaw_all": all(x["pass_yrr_1_0"] and x["pass_yrr_1_75"] for x in cs),
        "passed_by_lobe": {d: all(x["passed"] for x in cs if x["first_lobe"] == d) for d in lobes},
        "n_passed": sum(x["passed"] for x in cs), "n": len(cs),
        "worst_yrr_1_0": None if any(v is None for v in y1) else max(y1),
        "worst_yrr_1_75": None if any(v is None for v in y2) else max(y2),
        "min_yrr_1_0": None if any(v is None for v in y1) else min(y1),
        "min_lateral_displacement_m": None if not lat or any(v is None for v in lat) else min(lat),
        "any_spun": any(x["spun"] for x in cs),
        "max_abs_beta_deg": max(x["max_abs_beta_deg"] for x in cs),
    }


def run_esc_eval(surfaces: Sequence[str] = ("dry_asphalt", "packed_snow"),
                 controllers: Sequence[str] = ("none", "unaware", "aware", "aware_estimated"),
                 amplitude_factors: Sequence[float] = AMPLITUDE_FACTORS, *,
                 first_lobes: Sequence[str] = FIRST_LOBES,
                 seed: int = 0, keep_traces: bool = True,
                 progress: Progress | None = None) -> dict[str, Any]:
    """Run the sine-with-dwell series; returns a JSON-ready dict.

    Parameters
    ----------
    first_lobes : sequence of {"left", "right"}
        Directions of the first steering lobe (both by default, as FMVSS 126 S7.9).
    progress : callable, optional
        Wraps an iterable over the runs (``tqdm``), advanced as each one finishes.

    Returns
    -------
    dict
        ``cases``: one dict per run (``surface``, ``controller``, ``first_lobe``,
        ``amplitude_factor``, ``amplitude_deg``, the FMVSS 126 criteria, ``spun``,
        ``max_abs_beta_deg``, ``rms_yaw_error_radps``, ``runtime_s``); ``A``: per
        surface ``A_deg``, ``target_g``; ``summary``: per surface and controller
        :func:`esc_summary`; ``traces`` (largest amplitude, first lobe of
        ``first_lobes[0]``, per surface and controller: ``t_s``, ``yaw_rate_radps``,
        ``steering_wheel_rad``) when ``keep_traces``; ``runtime_s``.
    """
    for c in controllers:
        if c not in CONTROLLERS + ("aware_estimated",):
            raise InputError(f"unknown controller {c!r}; expected some of "
                             f"{CONTROLLERS + ('aware_estimated',)}")
    if not amplitude_factors:
        raise InputError("amplitude_factors must not be empty")
    check_first_lobes(first_lobes)
    t_all = time.perf_counter()
    cases: list[dict[str, Any]] = []
    a_info: dict[str, Any] = {}
    traces: dict[str, Any] = {}
    af_max = max(amplitude_factors)
    tick = ticks(progress, len(surfaces) * len(controllers) * len(first_lobes) * len(amplitude_factors))
    for s in surfaces:
        traces[s] = {}
        for c in controllers:
            for lobe in first_lobes:
                for af in amplitude_factors:
                    mode = {"aware": "oracle", "aware_estimated": "estimated"}.get(c, "none")
                    env = make_env("ESC", surface=s, amplitude_factor=float(af), friction_info=mode,
                                 first_lobe=lobe)
                    a_info[s] = {"A_deg": env.a_deg, "target_g": env.a_target_g}
                    ctl = make_controller("aware" if c == "aware_estimated" else c, env.reference,
                                          p_max_pa=env.p_max,
                                          rolling_radius_m=env.vehicle.rolling_radius_m)
                    t0 = time.perf_counter()
                    info = env.run_controller(ctl, seed=seed)
                    dt = time.perf_counter() - t0
                    cases.append(esc_case_row(s, c, af, env, info, dt))
                    tick()
                    if keep_traces and af == af_max and lobe == first_lobes[0]:
                        tr = info["trace"]
                        traces[s][c] = {k: tr[k] for k in ("t_s", "yaw_rate_radps",
                                                           "steering_wheel_rad")}
    summary = {s: {c: esc_summary(cases, s, c) for c in controllers} for s in surfaces}
    out: dict[str, Any] = {"A": a_info, "cases": cases, "summary": summary,
                           "runtime_s": time.perf_counter() - t_all}
    if keep_traces:
        out["traces"] = traces
    return out


def check_first_lobes(first_lobes: Sequence[str]) -> None:
    if not first_lobes or any(d not in FIRST_LOBES for d in first_lobes):
        raise InputError(f"first_lobes must be a non-empty selection of {FIRST_LOBES}, got {first_lobes!r}")


def _f(x: float | None, fmt: str = "{:.3f}") -> str:
    return "n/a" if x is None else fmt.format(x)


def format_esc(res: dict[str, Any], *, per_case: bool = True) -> str:
    """Markdown: a summary table (surface x controller) and the per-amplitude table.

    "FMVSS 126" is a pass only when every amplitude passes in every direction run (the
    failing directions are named); "min YRR 1.0 s" is the most negative ratio.
    ``per_case=False`` leaves the per-amplitude table out (:func:`format_esc_cases`
    gives it alone; the report puts it in an appendix).
    """
    lines = ["| surface | A [deg] (at [g]) | controller | FMVSS 126 | passed cases | yaw criteria | "
             "worst YRR 1.0 s | worst YRR 1.75 s | min YRR 1.0 s | min lat. disp. >= 5A [m] | "
             "max |beta| [deg] |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s, per in res["summary"].items():
        a = res["A"][s]
        for c, v in per.items():
            failed = [d for d, ok in v.get("passed_by_lobe", {}).items() if not ok]
            verdict = "pass" if v["passed_all"] else "FAIL" + (f" ({', '.join(failed)})" if failed else "")
            lines.append(
                f"| {s} | {a['A_deg']:.1f} ({a['target_g']:.3f}) | {c} | {verdict} | "
                f"{v.get('n_passed', 'n/a')}/{v.get('n', 'n/a')} | "
                f"{'pass' if v['passed_yaw_all'] else 'FAIL'} | {_f(v['worst_yrr_1_0'])} | "
                f"{_f(v['worst_yrr_1_75'])} | {_f(v.get('min_yrr_1_0'))} | "
                f"{_f(v['min_lateral_displacement_m'], '{:.2f}')} | {v['max_abs_beta_deg']:.1f} |")
    if not per_case:
        return "\n".join(lines)
    return "\n".join(lines) + "\n\n" + format_esc_cases(res)


def format_esc_cases(res: dict[str, Any]) -> str:
    """Markdown table of every case (surface, controller, first lobe, amplitude) of
    :func:`run_esc_eval`: its yaw-rate ratios, lateral displacement and result."""
    lines = ["| surface | controller | first lobe | factor | amplitude [deg] | YRR 1.0 s | YRR 1.75 s | "
              "lat. disp. [m] | spun | result |", "|---|---|---|---|---|---|---|---|---|---|"]
    for x in res["cases"]:
        lines.append(
            f"| {x['surface']} | {x['controller']} | {x.get('first_lobe', 'left')} | {x['amplitude_factor']:.1f} | "
            f"{x['amplitude_deg']:.1f} | {_f(x['yrr_1_0'])} | {_f(x['yrr_1_75'])} | "
            f"{_f(x['lateral_displacement_m'], '{:.2f}')}"
            f"{'' if x['lateral_applies'] else ' (n/a)'} | {'yes' if x['spun'] else 'no'} | "
            f"{'pass' if x['passed'] else 'FAIL'} |")
    return "\n".join(lines)


def plot_esc(res: dict[str, Any], out_dir: str | Path, *, stem: str = "esc_swd") -> list[Path]:
    """PNG yaw-rate traces at the largest amplitude, one per surface (``<stem>_<surface>.png``);
    returns the paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tirenet.bench.figures import readable, save_figure

    if "traces" not in res:
        raise InputError("res has no traces: run run_esc_eval(..., keep_traces=True)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for s, per in res["traces"].items():
        fig, ax = plt.subplots(figsize=(8, 4.5))
        ax2 = ax.twinx()
        for c, tr in per.items():
            ax.plot(tr["t_s"], [math.degrees(r) for r in tr["yaw_rate_radps"]], label=readable(c))
        if per:
            tr = next(iter(per.values()))
            ax2.plot(tr["t_s"], [math.degrees(d) for d in tr["steering_wheel_rad"]], "k:",
                     lw=0.8, label="steering wheel")
            ax2.set_ylabel("steering-wheel angle [deg]")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("yaw rate [deg/s]")
        ax.set_title(f"FMVSS 126 sine with dwell, largest amplitude, {readable(s)}")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=7)
        fig.tight_layout()
        paths.append(save_figure(fig, out / f"{stem}_{s}.png", dpi=100))
    return paths
