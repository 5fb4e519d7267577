"""FMVSS 126 sine-with-dwell evaluation of the rule-based ESC controllers on ``ESC-v0``.

``run_esc_eval`` runs every (surface, controller, plant, first-lobe direction, amplitude
factor) case. By default the plants are the population (:mod:`tirenet.vehicle.plants`) on
the report seeds (:data:`tirenet.seeds.REPORT_SEEDS`, 20): seed ``s`` drives
``plant_for_seed(s)`` with sensor-noise seed ``s``, and the controllers keep the nominal
car and tire (``ESCEnv.reference``, ``ESCEnv.nominal_rolling_radius_m``); sensors are the
production models (``sensors="production"``: the RAV4's CAN quantisation). ``plants="exact"``
is the labelled exact-model comparison (the nominal car on the nominal tire, same seeds).
FMVSS 126 S7.9 runs the series with the first lobe counter-clockwise (left) and clockwise
(right); a plant passes only if it passes every amplitude in both. ``A`` is found on each
plant by the slowly increasing steer (a step of the test protocol, run on the vehicle under
test). ``format_esc`` makes the Markdown summary (pass rate over plants, ``summarize`` of
the per-plant worst ratios, the failures and why), ``plot_esc`` the yaw-rate traces at the
largest amplitude of the first seed. The friction-aware controller is told the oracle
friction (``friction_info="oracle"``), ``aware_estimated`` is the same controller told the
friction the vehicle-state estimator adapts from the sensors (``friction_info="estimated"``);
the unaware one and "no ESC" run with ``friction_info="none"`` (assumed 0.8).
``workers`` > 1 runs the (surface, controller, seed) series as tasks of the sweep engine
(:func:`tirenet.parallel.map_cases`: Ray workers, or a process pool without Ray) with
results identical to a serial run (``jobs``, the earlier name, is a deprecated alias).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tirenet.bench.envs import make_env
from tirenet.bench.results import Progress, ticks
from tirenet.bench.stats import format_summary, summarize
from tirenet.control.esc import CONTROLLERS, make_controller
from tirenet.errors import InputError
from tirenet.seeds import REPORT_SEEDS, TUNING_SEEDS, check_report_seeds
from tirenet.vehicle.plants import bench_plant

__all__ = ["run_esc_eval", "esc_case_row", "esc_summary", "population_summary", "format_esc", "plot_esc",
           "AMPLITUDE_FACTORS", "FIRST_LOBES", "PLANT_MODES", "QUICK_SEEDS", "check_bench_seeds",
           "plant_of", "series_failures", "format_esc_cases"]

PLANT_MODES = ("population", "exact")
"""``population``: ``plant_for_seed(seed)`` per seed (the headline); ``exact``: the nominal
car on the nominal tire (a labelled comparison)."""
QUICK_SEEDS = REPORT_SEEDS[:2]
"""The ``--quick`` smoke path's seeds (never a reported figure)."""

AMPLITUDE_FACTORS = tuple(1.5 + 0.5 * k for k in range(11))   # 1.5 ... 6.5
QUICK_AMPLITUDES = AMPLITUDE_FACTORS[::5]
"""FMVSS 126 amplitude factors of the quick (smoke) runs: 1.5A, 4A, 6.5A."""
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
        **{k: info[k] for k in ("not_valid_share", "fallback_share") if k in info},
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


def check_bench_seeds(seeds: Sequence[int]) -> tuple[int, ...]:
    """The seeds as a tuple of ints >= 0 (report seeds, or tuning seeds for design work)."""
    out = []
    for x in seeds:
        if isinstance(x, bool) or not isinstance(x, int) or x < 0:
            raise InputError(f"a seed must be an integer >= 0, got {x!r}")
        out.append(int(x))
    if not out:
        raise InputError("seeds must not be empty")
    return tuple(out)


def seed_set(seeds: Sequence[int]) -> str:
    """``"report"`` when every seed is a report seed, ``"tuning"`` when every one is a
    tuning seed, else ``"other"`` (only report-seed figures are reported)."""
    if all(x in REPORT_SEEDS for x in seeds):
        check_report_seeds(seeds)
        return "report"
    return "tuning" if all(x in TUNING_SEEDS for x in seeds) else "other"


def plant_of(seed: int, plants: str):
    """The plant a bench drives for ``seed``: ``plant_for_seed(seed)`` or the exact model."""
    if plants not in PLANT_MODES:
        raise InputError(f"plants must be one of {PLANT_MODES}, got {plants!r}")
    return bench_plant("nominal" if plants == "exact" else plants, seed)


def _friction_mode(controller: str) -> str:
    return {"aware": "oracle", "aware_estimated": "estimated"}.get(controller, "none")


def _run_series(surface: str, controller: str, seed: int, plants: str, first_lobes: tuple[str, ...],
                amplitude_factors: tuple[float, ...], sensors: str, keep_trace: bool
                ) -> dict[str, Any]:
    """One plant's FMVSS 126 series (every direction and amplitude) of one controller."""
    plant = plant_of(seed, plants)
    rows: list[dict[str, Any]] = []
    a_info: dict[str, Any] = {}
    trace = None
    af_max = max(amplitude_factors)
    for lobe in first_lobes:
        for af in amplitude_factors:
            env = make_env("ESC", surface=surface, amplitude_factor=float(af),
                           friction_info=_friction_mode(controller), first_lobe=lobe,
                           plant=plant, sensors=sensors)
            a_info = {"A_deg": env.a_deg, "target_g": env.a_target_g}
            # the controller is calibrated on the nominal car and tire (never the plant's)
            ctl = make_controller("aware" if controller == "aware_estimated" else controller,
                                  env.reference, p_max_pa=env.p_max,
                                  rolling_radius_m=env.nominal_rolling_radius_m)
            t0 = time.perf_counter()
            info = env.run_controller(ctl, seed=seed)
            row = esc_case_row(surface, controller, af, env, info, time.perf_counter() - t0)
            row["seed"] = seed
            rows.append(row)
            if keep_trace and af == af_max and lobe == first_lobes[0]:
                tr = info["trace"]
                trace = {k: tr[k] for k in ("t_s", "yaw_rate_radps", "steering_wheel_rad")}
    return {"rows": rows, "A": a_info, "trace": trace, "plant": plant.describe()}


def _run_series_args(args: tuple) -> dict[str, Any]:
    return _run_series(*args)


def run_esc_eval(surfaces: Sequence[str] = ("dry_asphalt", "packed_snow"),
                 controllers: Sequence[str] = ("none", "unaware", "aware", "aware_estimated"),
                 amplitude_factors: Sequence[float] = AMPLITUDE_FACTORS, *,
                 first_lobes: Sequence[str] = FIRST_LOBES,
                 seeds: Sequence[int] = REPORT_SEEDS, plants: str = "population",
                 sensors: str = "production", workers: int = 1, seed: int | None = None,
                 keep_traces: bool = True, progress: Progress | None = None,
                 jobs: int | None = None) -> dict[str, Any]:
    """Run the sine-with-dwell series on every plant; returns a JSON-ready dict.

    Parameters
    ----------
    surfaces : sequence of str
        Catalogue surfaces.
    controllers : sequence of str
        Some of ``none``, ``unaware``, ``aware``, ``aware_estimated``.
    amplitude_factors : sequence of float
        Multiples of A (1.5 ... 6.5 by default, FMVSS 126).
    first_lobes : sequence of {"left", "right"}
        Directions of the first steering lobe (both by default, as FMVSS 126 S7.9).
    seeds : sequence of int
        One plant and sensor-noise seed each (the 20 report seeds by default; fewer is a
        smoke run, tuning seeds are for design work only).
    plants : {"population", "exact"}
        ``plant_for_seed(seed)`` (default) or the exact model (labelled comparison).
    sensors : {"production", "ideal"}
        ESC-v0's sensor models (default production: RAV4 CAN quantisation).
    workers : int
        Parallel workers of the sweep engine (:func:`tirenet.parallel.map_cases`; 1:
        serial in this process; the results are identical).
    seed : int, optional
        Old single-seed form: ``seeds=(seed,)``.
    progress : callable, optional
        Wraps an iterable over the series (surface x controller x plant; ``tqdm``),
        advanced as each one finishes.
    jobs : int, optional
        Deprecated alias of ``workers`` (a :class:`DeprecationWarning`).

    Returns
    -------
    dict
        ``cases``: one dict per run (``surface``, ``controller``, ``seed``, ``first_lobe``,
        ``amplitude_factor``, ``amplitude_deg``, the FMVSS 126 criteria, ``spun``,
        ``max_abs_beta_deg``, ``rms_yaw_error_radps``, ``runtime_s``); ``A``: per surface
        and seed ``A_deg``, ``target_g``; ``plants``: seed -> :meth:`Plant.describe`;
        ``summary``: per surface and controller :func:`population_summary`; ``traces``
        (largest amplitude, first lobe of ``first_lobes[0]``, first seed, per surface and
        controller: ``t_s``, ``yaw_rate_radps``, ``steering_wheel_rad``) when
        ``keep_traces``; ``seeds``, ``seed_set``, ``plants_mode``, ``sensors``, ``jobs`` (the
        workers; the key keeps its earlier name), ``runtime_s``.
    """
    for c in controllers:
        if c not in CONTROLLERS + ("aware_estimated",):
            raise InputError(f"unknown controller {c!r}; expected some of "
                             f"{CONTROLLERS + ('aware_estimated',)}")
    if not amplitude_factors:
        raise InputError("amplitude_factors must not be empty")
    check_first_lobes(first_lobes)
    if seed is not None:
        seeds = (seed,)
    seeds = check_bench_seeds(seeds)
    plant_of(seeds[0], plants)
    if sensors not in ("production", "ideal"):
        raise InputError(f"sensors must be 'production' or 'ideal', got {sensors!r}")
    from tirenet.parallel import check_workers, map_cases

    if jobs is not None:
        warnings.warn("run_esc_eval(jobs=...) is deprecated: use workers=", DeprecationWarning, stacklevel=2)
        workers = check_workers(jobs, "jobs")
    workers = check_workers(workers)
    t_all = time.perf_counter()
    tasks = [(s, c, sd, plants, tuple(first_lobes), tuple(float(a) for a in amplitude_factors),
              sensors, keep_traces and sd == seeds[0])
             for s in surfaces for c in controllers for sd in seeds]
    tick = ticks(progress, len(tasks))
    results = map_cases(_run_series_args, tasks, workers=workers, tick=tick)
    cases: list[dict[str, Any]] = []
    a_info: dict[str, Any] = {s: {} for s in surfaces}
    plant_desc: dict[str, Any] = {}
    traces: dict[str, Any] = {s: {} for s in surfaces}
    for t, r in zip(tasks, results):
        s, c, sd = t[0], t[1], t[2]
        cases.extend(r["rows"])
        a_info[s][str(sd)] = r["A"]
        plant_desc[str(sd)] = r["plant"]
        if r["trace"] is not None:
            traces[s][c] = r["trace"]
    summary = {s: {c: population_summary(cases, s, c) for c in controllers} for s in surfaces}
    out: dict[str, Any] = {"A": a_info, "cases": cases, "summary": summary, "plants": plant_desc,
                           "seeds": list(seeds), "seed_set": seed_set(seeds), "plants_mode": plants,
                           "sensors": sensors, "jobs": workers, "runtime_s": time.perf_counter() - t_all}
    if keep_traces:
        out["traces"] = traces
    return out


def series_failures(cs: list[dict[str, Any]]) -> list[str]:
    """Why one plant's series fails: ``"yrr_1_0 at 6.5A right (0.41)"``, ... (empty: passed)."""
    out = []
    for x in cs:
        if x["passed"]:
            continue
        why = []
        if x["spun"]:
            why.append("spun")
        if not x["pass_yrr_1_0"]:
            why.append(f"YRR 1.0 s {_f(x['yrr_1_0'])}")
        if not x["pass_yrr_1_75"]:
            why.append(f"YRR 1.75 s {_f(x['yrr_1_75'])}")
        if not x["pass_lateral"]:
            why.append(f"lateral {_f(x['lateral_displacement_m'], '{:.2f}')} m")
        out.append(f"{x['amplitude_factor']:.1f}A {x['first_lobe']}: {', '.join(why)}")
    return out


def population_summary(cases: list[dict[str, Any]], surface: str, controller: str) -> dict[str, Any]:
    """One (surface, controller) over its plants.

    ``n_plants``, ``n_passed`` (plants that pass every amplitude in every direction),
    ``pass_rate``; per plant (``per_seed``: seed -> :func:`esc_summary` plus ``failures``,
    :func:`series_failures`); :func:`~tirenet.bench.stats.summarize` over the plants of
    the per-plant worst YRR at 1.0 s and 1.75 s (``yrr_1_0``, ``yrr_1_75``, worse high),
    the smallest lateral displacement at >= 5A (``lateral_m``, worse low) and the largest
    sideslip (``beta_deg``, worse high); ``fail_reasons``: criterion -> number of
    failing plants (``yrr_1_0``, ``yrr_1_75``, ``lateral``, ``spun``).
    """
    cs = [x for x in cases if x["surface"] == surface and x["controller"] == controller]
    seeds = list(dict.fromkeys(x.get("seed", 0) for x in cs))
    per: dict[str, Any] = {}
    reasons = {"yrr_1_0": 0, "yrr_1_75": 0, "lateral": 0, "spun": 0}
    for sd in seeds:
        sc = [x for x in cs if x.get("seed", 0) == sd]
        v = esc_summary(sc, surface, controller)
        v["failures"] = series_failures(sc)
        per[str(sd)] = v
        if not v["passed_all"]:
            reasons["yrr_1_0"] += any(not x["pass_yrr_1_0"] for x in sc)
            reasons["yrr_1_75"] += any(not x["pass_yrr_1_75"] for x in sc)
            reasons["lateral"] += any(not x["pass_lateral"] for x in sc)
            reasons["spun"] += any(x["spun"] for x in sc)
    n_pass = sum(v["passed_all"] for v in per.values())

    def summ(key: str, worse: str, missing: float) -> dict[str, float] | None:
        vals = [missing if v[key] is None else v[key] for v in per.values()]
        return summarize(vals, worse=worse) if vals else None   # type: ignore[arg-type]

    return {"n_plants": len(per), "n_passed": n_pass,
            "pass_rate": n_pass / len(per) if per else float("nan"),
            "yrr_1_0": summ("worst_yrr_1_0", "high", 9.99),
            "yrr_1_75": summ("worst_yrr_1_75", "high", 9.99),
            "lateral_m": summ("min_lateral_displacement_m", "low", 0.0),
            "beta_deg": summ("max_abs_beta_deg", "high", 90.0),
            "fail_reasons": reasons, "per_seed": per}


def check_first_lobes(first_lobes: Sequence[str]) -> None:
    if not first_lobes or any(d not in FIRST_LOBES for d in first_lobes):
        raise InputError(f"first_lobes must be a non-empty selection of {FIRST_LOBES}, got {first_lobes!r}")


def _f(x: float | None, fmt: str = "{:.3f}") -> str:
    return "n/a" if x is None else fmt.format(x)


def format_esc(res: dict[str, Any], *, per_case: bool = True) -> str:
    """Markdown: plants passing FMVSS 126 per (surface, controller), the summaries over the
    plants (median [bootstrap 90 %] (worst)), and each failing plant with its reasons.

    A plant passes only when every amplitude passes in every direction run. YRR are the
    per-plant worst (largest) ratios; "lat. disp." the per-plant smallest displacement at
    >= 5A (9.99 / 0 stand for a missing ratio / displacement, i.e. a spin).
    ``per_case=False`` leaves the per-run table out (:func:`format_esc_cases` gives it
    alone; the report puts it in an appendix).
    """
    label = {"population": "population plants", "exact": "exact model (nominal plant)"}.get(
        res.get("plants_mode", "exact"), "plants")
    lines = [f"Plants: {label}; seeds {res.get('seed_set', 'n/a')} "
             f"({len(res.get('seeds', []))}); sensors {res.get('sensors', 'ideal')}.", "",
             "| surface | controller | plants passing FMVSS 126 | worst YRR 1.0 s | "
             "worst YRR 1.75 s | min lat. disp. >= 5A [m] | max abs(beta) [deg] | failing plants by criterion |",
             "|---|---|---|---|---|---|---|---|"]
    for s, per in res["summary"].items():
        for c, v in per.items():
            fr = v["fail_reasons"]
            why = ", ".join(f"{k} {n}" for k, n in fr.items() if n) or "-"
            lines.append(
                f"| {s} | {c} | {v['n_passed']}/{v['n_plants']} ({100 * v['pass_rate']:.0f} %) | "
                f"{format_summary(v['yrr_1_0'])} | {format_summary(v['yrr_1_75'])} | "
                f"{format_summary(v['lateral_m'], '.2f')} | {format_summary(v['beta_deg'], '.1f')} | "
                f"{why} |")
    fails = []
    for s, per in res["summary"].items():
        for c, v in per.items():
            for sd, pv in v["per_seed"].items():
                if pv["failures"]:
                    a = res["A"].get(s, {}).get(sd, {})
                    tire = res.get("plants", {}).get(sd, {}).get("tire", {}).get("tir_path", "?")
                    fails.append(f"- {s}, {c}, seed {sd} ({tire}, A {a.get('A_deg', float('nan')):.1f} deg): "
                                 f"{pv['n_passed']}/{pv['n']} runs pass; "
                                 + "; ".join(pv["failures"][:4])
                                 + (f"; ... ({len(pv['failures'])} failing runs)" if len(pv["failures"]) > 4 else ""))
    shares = []
    for s, per in res["summary"].items():
        for c in per:
            cs = [x for x in res.get("cases", []) if x["surface"] == s and x["controller"] == c
                  and "fallback_share" in x]
            if cs and any(x["not_valid_share"] > 0 for x in cs):
                nv = summarize([x["not_valid_share"] for x in cs], worse="high")
                fb = summarize([x["fallback_share"] for x in cs], worse="high")
                shares.append(f"- {s}, {c}: share of control steps with the friction not valid "
                              f"{format_summary(nv, '.3f')}, on the fallback's level (hold run out) "
                              f"{format_summary(fb, '.3f')} (over the {len(cs)} runs)")
    if shares:
        lines += ["", "Friction validity (median [bootstrap 90 %] (worst) over the runs):", ""] + shares
    if fails:
        lines += ["", "Failing plants:", ""] + fails
    if not per_case:
        return "\n".join(lines)
    return "\n".join(lines) + "\n\n" + format_esc_cases(res)


def format_esc_cases(res: dict[str, Any]) -> str:
    """Markdown table of every run (surface, controller, seed, first lobe, amplitude) of
    :func:`run_esc_eval`: its yaw-rate ratios, lateral displacement and result."""
    lines = ["| surface | controller | seed | first lobe | factor | amplitude [deg] | YRR 1.0 s | "
             "YRR 1.75 s | lat. disp. [m] | spun | result |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for x in res["cases"]:
        lines.append(
            f"| {x['surface']} | {x['controller']} | {x.get('seed', '')} | {x.get('first_lobe', 'left')} | "
            f"{x['amplitude_factor']:.1f} | {x['amplitude_deg']:.1f} | {_f(x['yrr_1_0'])} | {_f(x['yrr_1_75'])} | "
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
        ax.set_title(f"FMVSS 126 sine with dwell, largest amplitude, {readable(s)}, seed "
                     f"{res.get('seeds', ['?'])[0]}")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=7)
        fig.tight_layout()
        paths.append(save_figure(fig, out / f"{stem}_{s}.png", dpi=100))
    return paths
