"""ISO 3888-2 obstacle-avoidance lane change of the rule-based ESC controllers on ``ESC-v0``.

``run_lane_change`` drives the course (``ESCEnv(manoeuvre="iso3888_2")``: the preview
driver of :mod:`tirenet.vehicle.driver`, accelerator released at the entry gate) once per
(surface, controller, plant, entry speed) and finds the highest entry speed each
controller passes at (no cone line crossed) on each plant. By default the plants are the
population on the report seeds (seed ``s``: ``plant_for_seed(s)``, sensor-noise seed ``s``;
``plants="exact"``: the labelled exact-model comparison), the sensors the production
models, and the controllers keep the nominal car and tire; the summary gives
:func:`~tirenet.bench.stats.summarize` of the per-plant highest passing speed. The driver
is tuned for the nominal car and drives every plant the same way. Controllers and friction
information as in :mod:`tirenet.bench.esc_eval`: ``none`` and ``unaware`` (assumes 0.8)
with ``friction_info="none"``, ``aware`` told the oracle friction, ``aware_estimated``
the same controller told the friction of the vehicle-state estimator
(``friction_info="estimated"``). ``format_lane_change`` makes the Markdown tables,
``plot_lane_change`` the paths against the cones at one entry speed per surface.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tirenet.bench.envs import make_env
from tirenet.bench.results import Progress, ticks
from tirenet.bench.esc_eval import check_bench_seeds, plant_of, seed_set
from tirenet.bench.stats import format_summary, summarize
from tirenet.control.esc import CONTROLLERS, make_controller
from tirenet.errors import InputError
from tirenet.seeds import REPORT_SEEDS

__all__ = ["run_lane_change", "format_lane_change", "plot_lane_change", "DEFAULT_SPEEDS_KMH",
           "LANE_CHANGE_CONTROLLERS"]

LANE_CHANGE_CONTROLLERS = CONTROLLERS + ("aware_estimated",)

DEFAULT_SPEEDS_KMH: dict[str, tuple[float, ...]] = {
    "dry_asphalt": tuple(float(v) for v in range(30, 101, 5)),
    "packed_snow": tuple(float(v) for v in range(20, 71, 5)),
}
"""Entry-speed sweeps [km/h] (other surfaces: 20..100 in 5 km/h steps)."""

_FALLBACK_SPEEDS = tuple(float(v) for v in range(20, 101, 5))


def _speeds_for(surface: str, speeds: Mapping[str, Sequence[float]] | Sequence[float] | None
                ) -> tuple[float, ...]:
    if speeds is None:
        out = DEFAULT_SPEEDS_KMH.get(surface, _FALLBACK_SPEEDS)
    elif isinstance(speeds, Mapping):
        if surface not in speeds:
            raise InputError(f"no entry speeds given for surface {surface!r}")
        out = tuple(speeds[surface])
    else:
        out = tuple(speeds)
    if not out:
        raise InputError(f"empty entry-speed list for {surface!r}")
    for v in out:
        if not (isinstance(v, (int, float)) and 0.0 < v <= 200.0):
            raise InputError(f"entry speeds must be numbers in (0, 200] km/h, got {v!r}")
    return tuple(sorted(float(v) for v in out))


def _lane_case(args: tuple) -> tuple[dict[str, Any], dict[str, Any] | None, dict[str, Any]]:
    """One lane-change run of :func:`run_lane_change`: its case row, its path (when kept) and
    the course geometry (a task of :func:`tirenet.parallel.map_cases`)."""
    s, c, sd, v, plants, sensors, keep = args
    mode = {"aware": "oracle", "aware_estimated": "estimated"}.get(c, "none")
    env = make_env("ESC", surface=s, manoeuvre="iso3888_2", speed_kmh=v, friction_info=mode,
                   plant=plant_of(sd, plants), sensors=sensors)
    course_info = {
        "vehicle_width_m": env.course.vehicle_width_m,
        "vehicle_length_m": env.footprint.length_m,
        "widths_m": list(env.course.widths_m),
        "starts_m": [float(x) for x in env.course.starts_m],
        "lane_limits_m": [list(x) for x in env.course.lane_limits_m],
    }
    # the controller is calibrated on the nominal car and tire
    ctl = make_controller("aware" if c == "aware_estimated" else c, env.reference,
                          p_max_pa=env.p_max,
                          rolling_radius_m=env.nominal_rolling_radius_m)
    t0 = time.perf_counter()
    info = env.run_controller(ctl, seed=sd)
    r = info["iso3888_2"]
    case = {
        "surface": s, "controller": c, "seed": sd, "speed_kmh": v,
        "passed": r["passed"], "cone_hits": r["cone_hits"],
        "cone_lines_hit": r["cone_lines_hit"],
        "max_penetration_m": r["max_penetration_m"],
        "max_deviation_m": r["max_deviation_m"],
        "exit_speed_kmh": r["exit_speed_kmh"],
        "max_abs_beta_deg": r["max_abs_beta_deg"],
        "spun": r["spun"], "off_course": r["off_course"],
        "timed_out": r["timed_out"], "course_progress": r["course_progress"],
        "runtime_s": time.perf_counter() - t0,
    }
    trace = {k: info["trace"][k] for k in ("x_m", "y_m", "psi_rad")} if keep else None
    return case, trace, course_info


def run_lane_change(surfaces: Sequence[str] = ("dry_asphalt", "packed_snow"),
                    controllers: Sequence[str] = LANE_CHANGE_CONTROLLERS,
                    speeds_kmh: Mapping[str, Sequence[float]] | Sequence[float] | None = None, *,
                    seeds: Sequence[int] = REPORT_SEEDS, plants: str = "population",
                    sensors: str = "production", seed: int | None = None,
                    plot_speeds_kmh: Mapping[str, float] | None = None,
                    keep_traces: bool = True, progress: Progress | None = None,
                    workers: int = 1) -> dict[str, Any]:
    """Run the ISO 3888-2 speed sweeps; returns a JSON-ready dict (``progress``: wraps an
    iterable over the runs, e.g. ``tqdm``, advanced as each one finishes).

    Parameters
    ----------
    surfaces : sequence of str
        Catalogue surfaces.
    controllers : sequence of str
        Some of ``none``, ``unaware``, ``aware``, ``aware_estimated``.
    speeds_kmh : mapping or sequence, optional
        Entry speeds [km/h]: per surface (mapping), one list for all, or None for
        :data:`DEFAULT_SPEEDS_KMH`.
    seeds : sequence of int
        Plant and sensor-noise seeds (the 20 report seeds by default).
    plants : {"population", "exact"}
        ``plant_for_seed(seed)`` (default) or the exact model (labelled comparison).
    sensors : {"production", "ideal"}
        ESC-v0's sensor models.
    seed : int, optional
        Old single-seed form: ``seeds=(seed,)``.
    plot_speeds_kmh : mapping, optional
        Entry speed per surface whose paths are kept for :func:`plot_lane_change`; default
        the lowest swept speed at which the first controller (``none``) fails on the
        first seed, else the highest swept speed (paths of the first seed).
    keep_traces : bool
        Keep the paths at the plot speed.
    workers : int
        Parallel workers of the sweep engine (:func:`tirenet.parallel.map_cases`; 1:
        serial in this process; identical results).

    Returns
    -------
    dict
        ``cases``: one dict per run (``surface``, ``controller``, ``seed``, ``speed_kmh``,
        ``passed``, ``cone_hits``, ``cone_lines_hit``, ``max_penetration_m``,
        ``max_deviation_m``, ``exit_speed_kmh`` (None if the exit gate was not reached),
        ``max_abs_beta_deg``, ``spun``, ``off_course``, ``timed_out``,
        ``course_progress``, ``runtime_s``); ``summary``: per surface and controller
        ``per_seed`` (seed -> ``max_pass_kmh``: highest passing entry speed, None if none
        passes; ``clean_up_to_kmh``: highest speed below which every swept speed passes,
        None if the lowest fails; ``n_passed``, ``n_runs``), ``max_pass`` and
        ``clean_up_to`` (:func:`summarize` over the plants, worse low, a plant passing no
        speed counted as 0 km/h), ``n_plants``; ``speeds_kmh`` per surface;
        ``course`` (lane widths, section starts, lane limits for the default car);
        ``traces`` (per surface: ``speed_kmh`` and, per controller, ``x_m``, ``y_m``,
        ``psi_rad``) when ``keep_traces``; ``seeds``, ``seed_set``, ``plants_mode``,
        ``sensors``, ``runtime_s``.
    """
    for c in controllers:
        if c not in LANE_CHANGE_CONTROLLERS:
            raise InputError(f"unknown controller {c!r}; expected some of {LANE_CHANGE_CONTROLLERS}")
    if not controllers:
        raise InputError("controllers must not be empty")
    if seed is not None:
        seeds = (seed,)
    seeds = check_bench_seeds(seeds)
    plant_of(seeds[0], plants)
    if sensors not in ("production", "ideal"):
        raise InputError(f"sensors must be 'production' or 'ideal', got {sensors!r}")
    from tirenet.parallel import check_workers, map_cases

    workers = check_workers(workers)
    t_all = time.perf_counter()
    cases: list[dict[str, Any]] = []
    traces: dict[str, Any] = {}
    sweep = {s: _speeds_for(s, speeds_kmh) for s in surfaces}
    course_info: dict[str, Any] = {}
    tick = ticks(progress, sum(len(sweep[s]) for s in surfaces) * len(controllers) * len(seeds))
    for s in surfaces:
        raw: dict[tuple[str, float], dict[str, Any]] = {}
        runs = [(s, c, sd, v, plants, sensors, sd == seeds[0])
                for c, sd, v in ((c, sd, v) for c in controllers for sd in seeds for v in sweep[s])]
        for (_, c, _sd, v, *_rest), (case, trace, course) in zip(
                runs, map_cases(_lane_case, runs, workers=workers, tick=tick)):
            course_info = course_info or course
            cases.append(case)
            if trace is not None:
                raw[(c, v)] = trace
        if keep_traces:
            if plot_speeds_kmh is not None and s in plot_speeds_kmh:
                vp = float(plot_speeds_kmh[s])
                if vp not in sweep[s]:
                    raise InputError(f"plot speed {vp} km/h for {s!r} is not in its sweep {sweep[s]}")
            else:
                first = [x for x in cases if x["surface"] == s and x["controller"] == controllers[0]
                         and x["seed"] == seeds[0]]
                fails = [x["speed_kmh"] for x in first if not x["passed"]]
                vp = min(fails) if fails else max(sweep[s])
            traces[s] = {"speed_kmh": vp, "paths": {c: raw[(c, vp)] for c in controllers}}
    summary: dict[str, Any] = {}
    for s in surfaces:
        summary[s] = {}
        for c in controllers:
            per: dict[str, Any] = {}
            for sd in seeds:
                cs = sorted((x for x in cases if x["surface"] == s and x["controller"] == c
                             and x["seed"] == sd), key=lambda x: x["speed_kmh"])
                passed = [x["speed_kmh"] for x in cs if x["passed"]]
                clean = None
                for x in cs:
                    if not x["passed"]:
                        break
                    clean = x["speed_kmh"]
                per[str(sd)] = {"max_pass_kmh": max(passed) if passed else None,
                                "clean_up_to_kmh": clean, "n_passed": len(passed),
                                "n_runs": len(cs)}
            mp = [0.0 if v["max_pass_kmh"] is None else v["max_pass_kmh"] for v in per.values()]
            cl = [0.0 if v["clean_up_to_kmh"] is None else v["clean_up_to_kmh"] for v in per.values()]
            summary[s][c] = {"n_plants": len(per), "max_pass": summarize(mp, worse="low"),
                             "clean_up_to": summarize(cl, worse="low"), "per_seed": per}
    out: dict[str, Any] = {"cases": cases, "summary": summary,
                           "speeds_kmh": {s: list(v) for s, v in sweep.items()},
                           "course": course_info, "seeds": list(seeds), "seed_set": seed_set(seeds),
                           "plants_mode": plants, "sensors": sensors,
                           "runtime_s": time.perf_counter() - t_all}
    if keep_traces:
        out["traces"] = traces
    return out


def _kmh(x: float | None) -> str:
    return "none passes" if x is None else f"{x:.0f} km/h"


def format_lane_change(res: dict[str, Any]) -> str:
    """Markdown: the highest passing entry speeds over the plants (median [bootstrap 90 %]
    (worst)), then the per-speed results of the first seed.

    "Highest passing" and "passes every speed up to" are among the entry speeds run (listed
    first): a coarser or narrower grid than :data:`DEFAULT_SPEEDS_KMH` can give another
    figure than the full sweep.
    """
    def grid(v: Sequence[float]) -> str:
        steps = {round(b - a, 6) for a, b in zip(v, v[1:])}
        if len(v) > 2 and len(steps) == 1:
            return f"{v[0]:.0f}..{v[-1]:.0f} km/h in {steps.pop():g} km/h steps"
        return ", ".join(f"{x:.0f}" for x in v) + " km/h"

    label = {"population": "population plants", "exact": "exact model (nominal plant)"}.get(
        res.get("plants_mode", "exact"), "plants")
    seeds = res.get("seeds", [0])
    lines = ["Entry speeds run: " + "; ".join(f"{s} {grid(v)}" for s, v in res["speeds_kmh"].items())
             + ". The highest passing speed is the highest of these that passes.", "",
             f"Plants: {label}; seeds {res.get('seed_set', 'n/a')} ({len(seeds)}); sensors "
             f"{res.get('sensors', 'ideal')}. Speeds in km/h; a plant passing no speed counts 0.", "",
             "| surface | controller | highest passing entry speed | passes every speed up to | "
             "plants passing no speed |", "|---|---|---|---|---|"]
    for s, per in res["summary"].items():
        for c, v in per.items():
            none = sum(x["max_pass_kmh"] is None for x in v["per_seed"].values())
            lines.append(f"| {s} | {c} | {format_summary(v['max_pass'], '.0f')} | "
                         f"{format_summary(v['clean_up_to'], '.0f')} | {none} / {v['n_plants']} |")
    for s in res["summary"]:
        ctrls = list(res["summary"][s])
        lines += ["", f"{s}, seed {seeds[0]}: cone lines hit (0 = pass), exit speed [km/h], max |beta| [deg]", "",
                  "| entry [km/h] | " + " | ".join(ctrls) + " |",
                  "|---|" + "---|" * len(ctrls)]
        for v in res["speeds_kmh"][s]:
            cells = []
            for c in ctrls:
                x = next(x for x in res["cases"] if x["surface"] == s and x["controller"] == c
                         and x["speed_kmh"] == v and x.get("seed", seeds[0]) == seeds[0])
                tag = "pass" if x["passed"] else f"{x['cone_hits']} hit"
                extra = " spun" if x["spun"] else (" off" if x["off_course"] else "")
                ex = "n/a" if x["exit_speed_kmh"] is None else f"{x['exit_speed_kmh']:.0f}"
                cells.append(f"{tag}{extra}, {ex}, {x['max_abs_beta_deg']:.1f}")
            lines.append(f"| {v:.0f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_lane_change(res: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """PNG of the CG paths against the cones at the plot speed, one per surface."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tirenet.bench.figures import readable, save_figure
    from tirenet.vehicle.driver import ISO3888Course

    if "traces" not in res:
        raise InputError("res has no traces: run run_lane_change(..., keep_traces=True)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    course = ISO3888Course(res["course"]["vehicle_width_m"])
    cones = course.cone_positions()
    paths = []
    for s, tr in res["traces"].items():
        fig, ax = plt.subplots(figsize=(9, 3.6))
        ax.plot(cones[:, 0], cones[:, 1], "^", color="tab:orange", ms=5, label="cones")
        starts = course.starts_m
        for lane, sec in enumerate((0, 2, 4)):
            for yv in course.lane_limits_m[lane]:
                ax.plot([starts[sec], starts[sec + 1]], [yv, yv], color="tab:orange", lw=0.8)
        colours = ("tab:blue", "tab:green", "tab:purple", "tab:red", "tab:brown", "tab:gray")
        for k, (c, p) in enumerate(tr["paths"].items()):
            case = next(x for x in res["cases"] if x["surface"] == s and x["controller"] == c
                        and x["speed_kmh"] == tr["speed_kmh"]
                        and x.get("seed", res.get("seeds", [0])[0]) == res.get("seeds", [0])[0])
            n = case["cone_hits"]
            tag = "pass" if case["passed"] else f"{n} cone line{'' if n == 1 else 's'} crossed"
            ax.plot(p["x_m"], p["y_m"], color=colours[k % len(colours)], label=f"{readable(c)} ({tag})")
        xs = [x / 2.0 for x in range(-20, 2 * int(course.length_m) + 21)]
        ax.plot(xs, course.centreline(xs), "k:", lw=0.8, label="driver's line")
        ax.set_xlim(-10, course.length_m + 10)
        ax.set_ylim(-3, 7)
        ax.set_xlabel("x from the entry gate [m]")
        ax.set_ylabel("y of the CG [m] (cones: body)")
        ax.set_title(f"ISO 3888-2 lane change, {readable(s)}, entry {tr['speed_kmh']:.0f} km/h")
        ax.legend(loc="upper right", fontsize=7, ncol=2)
        fig.tight_layout()
        paths.append(save_figure(fig, out / f"esc_iso3888_2_{s}.png", dpi=100))
    return paths
