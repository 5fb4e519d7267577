"""ABS stopping distances against the physical bound of the plant driven (``tirenet/ABS-v0``).

The regime of design.md, "Truth, plants and seeds": every case is a straight-line stop
in :class:`envs.abs.ABSEnv` on the **report seeds** (:data:`tirenet.seeds.REPORT_SEEDS`,
20), each seed driving its own **plant** from the population
(:func:`tirenet.vehicle.plants.plant_for_seed`: tire file and scalings, mass, CoG, brake
gains, rolling radius) with the **car's sensors** (ABS-v0 ``sensors="car"``: CAN
wheel-speed frames as on the RAV4 of comma2k19, brake-pressure noise) and the **speed
observer** (``speed_signal="observer"``: no true speed anywhere in the loop). The
controllers are built from the nominal car and tire only (:attr:`ABSEnv.params`,
:attr:`ABSEnv.re_m`, :attr:`ABSEnv.nominal_tire`). ``plants="exact"`` runs the nominal
plant on every seed instead: the labelled "exact model" comparison, never the headline.

Cases: every uniform surface at each speed of ``speeds_kmh`` (60, 100, 130 km/h), and the
jump-mu roads at ``jump_speed_kmh`` (100 km/h, jump at 15 m). Controllers: Bosch-style
(no friction information), the friction-aware ABS per friction mode (``estimated``: the
target; ``oracle``: the plant's true peak, a labelled reference), optionally
locked wheels. Per case and controller the ratio distance / bound of the plant driven is
summarised over the seeds (:func:`tirenet.bench.stats.summarize`: median, worst, bootstrap
90 % interval of the median); a stop that does not end within ``max_time_s`` counts as an
infinite ratio (and makes the worst infinite).

Targets (the project's specification, :func:`abs_targets`): friction-aware with estimated
friction <= 1.05x the bound (median) and <= 1.10x (worst) on every uniform case; shorter
than Bosch on every jump-mu case (reported per seed: the seed and plant are the same for
both controllers).

Runtime: about 1 ms per control step in one process; ``workers`` > 1 runs the (case,
controller) groups as tasks of the sweep engine (:func:`tirenet.parallel.map_cases`: Ray
workers, or a process pool without Ray) with identical results (each episode depends only
on its seed and plant).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tirenet.bench.envs import make_env  # noqa: E402
from tirenet.bench.results import Progress, ticks  # noqa: E402
from tirenet.bench.figures import readable, save_figure, widen_for_xticklabels  # noqa: E402
from tirenet.bench.stats import summarize  # noqa: E402
from tirenet.control.abs import BoschABS, FrictionAwareABS  # noqa: E402
from tirenet.errors import InputError  # noqa: E402
from tirenet.seeds import REPORT_SEEDS, report_seeds  # noqa: E402
from tirenet.vehicle.plants import Plant, plant_for_seed  # noqa: E402

__all__ = ["run_abs_eval", "format_abs", "plot_abs", "JUMP_AT_M", "V0_KMH", "PROBE", "SPEEDS_KMH",
           "SURFACES", "JUMPS", "QUICK_SEEDS", "ENV_DEFAULTS", "FA_ADAPTIVE", "abs_targets"]

V0_KMH = 100.0
"""Speed of the jump-mu cases [km/h] (and of the earlier bench, before plants and report seeds)."""
SPEEDS_KMH = (60.0, 100.0, 130.0)
"""Initial speeds of the uniform cases [km/h] (the targets hold at each)."""
JUMP_AT_M = 15.0
"""Distance of the friction jump [m] in the jump-mu cases."""
SURFACES = ("dry_asphalt", "wet_asphalt", "gravel", "packed_snow", "ice")
"""The uniform catalogue surfaces of the bench."""
JUMPS = (("dry_asphalt", "packed_snow"), ("packed_snow", "dry_asphalt"))
"""The jump-mu roads (before, after)."""
QUICK_SEEDS = 3
"""Report seeds of ``--quick`` (a smoke run, never a reported figure)."""
ENV_DEFAULTS: dict[str, Any] = {"sensors": "car", "speed_signal": "observer", "max_time_s": 90.0,
                                "estimator_change_points": 20}
"""ABS-v0 options of every case (``env_options`` overrides them): the car's sensors, the
speed observer, the estimator's change detection on its latest 20 points (100 ms), and
90 s (a population plant on ice from 130 km/h at the bound needs about
45 s)."""
PROBE: dict[str, Any] = {"probe_interval_s": 0.5, "probe_duration_s": 0.1}
"""Speed-reference probe of the friction-aware ABS when ``speed_signal="observer"``: rear
axle, at most every 0.5 s, 0.1 s at zero command, conditional on the drift rule of
:class:`~tirenet.control.abs.FrictionAwareABS` (never on dry or wet asphalt until the
last metres of the stop). Not used with ``speed_signal="noisy_truth"``."""
FA_ADAPTIVE: dict[str, Any] = {"peak_seeking": True, "seek_mu_ref": 0.4, "seek_gain": 0.3,
                               "untrusted_rel_std": 0.1, "untrusted_floor": 0.3,
                               "untrusted_slip_factor": 1.0,
                               "untrusted_margin": 1.5}
"""Options of the friction-aware ABS in the bench (with the observer speed, as
:data:`PROBE`): peak seeking on the measured force-slip elasticity (the slip target adapts
to the plant's tire), and, in estimated mode, an estimate that is not valid or has a
relative sigma above 0.1 is trusted only until the wheels contradict it, then replaced by
the friction the tires use x 1.5 (floor 0.3). Chosen on tuning seeds 0-7 at 100 km/h
(BENCHMARKS.md, "report seeds, mismatched plants", "ABS (ABS-v0, `tirenet eval abs`)")."""
_TARGET_MEDIAN, _TARGET_WORST = 1.05, 1.10


class _Locked:
    """Full pressure on both axles (no ABS)."""

    def __init__(self, p: float) -> None:
        self.p = p

    def reset(self) -> None:
        pass

    def act(self, m) -> np.ndarray:
        return np.full(2, self.p)


def _controller(name: str, env: Any):
    # the car's nominal design data only (never the simulator: env.vehicle is truth)
    re = env.re_m
    if name == "bosch":
        return BoschABS(env.params, re_m=re)
    if name == "friction_aware":
        if env.config["speed_signal"] == "observer":
            # speed-reference probe (FrictionAwareABS docstring): only on the observer's
            # speed, which re-anchors only on free-rolling wheels; with the noisy true
            # speed a probe only costs distance, so those results are unchanged
            return FrictionAwareABS(env.params, re_m=re, tire=env.nominal_tire, **PROBE,
                                    **FA_ADAPTIVE)
        return FrictionAwareABS(env.params, re_m=re, tire=env.nominal_tire)
    if name == "locked":
        return _Locked(env.p_max)
    raise InputError(f"unknown controller {name!r}")


def _episode(env: Any, ctrl, seed: int, trace: bool, plant: Plant | None = None) -> dict[str, Any]:
    _, info = env.reset(seed=seed, options={"plant": plant})
    ctrl.reset()
    locked, steps = 0.0, 0
    tr_t, tr_v, tr_sf, tr_sr = [], [], [], []
    terminated = truncated = False
    while not (terminated or truncated):
        if trace:
            tr_t.append(info["time_s"])
            tr_v.append(info["speed_mps"])
            tr_sf.append(float(info["slip"][0]))
            tr_sr.append(float(info["slip"][1]))
        p = ctrl.act(env.measurements())
        _, _, terminated, truncated, info = env.step(env.pressure_to_action(np.clip(p, 0.0, env.p_max)))
        steps += 1
        if not terminated and np.any(info["slip"] < -0.5):
            locked += env.dt
    dist = info.get("stopping_distance_m", float("nan"))
    row = {"stopping_distance_m": dist, "bound_m": info["bound_m"],
           "ratio": dist / info["bound_m"] if terminated else math.inf,
           "locked_time_s": locked, "stopped": bool(terminated), "steps": steps,
           "stopping_time_s": info.get("stopping_time_s", float("nan")),
           "mu_peak": list(info["mu_peak"]), "plant": info["plant"]}
    if trace:
        row["trace"] = {"time_s": tr_t, "speed_mps": tr_v, "slip_front": tr_sf, "slip_rear": tr_sr}
    return row


def _case_name(surf: str, after: str | None, v0: float) -> str:
    road = surf if after is None else f"{surf}->{after}"
    return f"{road} @{v0:.0f}"


def _run_group(g: dict[str, Any]) -> list[dict[str, Any]]:
    """Every seed of one (case, controller, mode) group (a task of :func:`run_abs_eval`)."""
    env = make_env("ABS", **g["env"])
    ctrl = g["factory"](env) if g["factory"] is not None else _controller(g["controller"], env)
    out = []
    for seed, plant in zip(g["seeds"], g["plants"]):
        want = g["trace"] and seed == g["seeds"][0]
        r = _episode(env, ctrl, int(seed), want, plant)
        out.append({"case": g["case"], "surface": g["surface"], "surface_after": g["after"],
                    "v0_kmh": g["v0"], "controller": g["controller"],
                    "friction_info": g["mode"] if g["controller"] == "friction_aware" else None,
                    "seed": int(seed), **r})
    return out


def _picklable(obj: Any) -> bool:
    import pickle

    try:
        pickle.dumps(obj)
    except Exception:  # closures, lambdas, objects holding sessions
        return False
    return True


def run_abs_eval(surfaces: Sequence[str] = SURFACES, jumps: Sequence[tuple[str, str]] = JUMPS,
                 controllers: Sequence[str] = ("bosch", "friction_aware"),
                 friction_info: Sequence[str] = ("estimated", "oracle"),
                 seeds: Sequence[int] | None = None, *, speeds_kmh: Sequence[float] = SPEEDS_KMH,
                 jump_speed_kmh: float = V0_KMH, plants: str = "population",
                 include_locked: bool = False, trace_case: str | None = None,
                 env_options: dict[str, Any] | None = None,
                 extra_controllers: Mapping[str, tuple[str, Callable[[Any], Any]]] | None = None,
                 workers: int = 1, progress: Progress | None = None) -> dict[str, Any]:
    """Run every case on every seed; returns a JSON-ready dict.

    Parameters
    ----------
    surfaces : uniform roads, each at every speed of ``speeds_kmh`` [km/h];
    jumps : (before, after) jump-mu roads at ``jump_speed_kmh`` (jump at 15 m);
    controllers : "bosch", "friction_aware", "locked"; friction_info : modes of the
        friction-aware ABS (Bosch uses no friction information);
    seeds : seeds (sensor noise ``default_rng(seed)`` and, with ``plants="population"``,
        the plant ``plant_for_seed(seed)``); default the 20 report seeds;
    plants : ``"population"`` (default) or ``"exact"`` (the nominal plant on every seed:
        the labelled exact-model comparison);
    include_locked : add the locked-wheel reference;
    env_options : ABS-v0 options over :data:`ENV_DEFAULTS` (e.g. ``{"sensors": "ideal"}``);
    trace_case : case whose first-seed slip/speed traces are kept (default: the first
        jump, else the first case);
    extra_controllers : ``{label: (friction_info, factory(env) -> controller)}`` run on
        every case (e.g. learned policies, :mod:`tirenet.bench.policy_eval`);
    workers : parallel workers of the sweep engine (:func:`tirenet.parallel.map_cases`;
        1: serial in this process; identical results either way; extra controllers run
        there only when their factories pickle, else serially);
    progress : wraps an iterable over the (case, controller, mode) groups of seeds
        (``tqdm``), advanced as each group finishes.

    Returns
    -------
    dict
        ``{"jump_at_m", "speeds_kmh", "jump_speed_kmh", "plants", "seeds", "env_options",
        "cases": [row per case, controller and seed], "summary": {case: {label:
        summarize(...) + n_stopped, locked_time_s}}, "targets", "traces", "trace_case"}``.
    """
    if plants not in ("population", "exact"):
        raise InputError(f"plants must be 'population' or 'exact', got {plants!r}")
    seeds = tuple(REPORT_SEEDS if seeds is None else seeds)
    if not seeds:
        raise InputError("run_abs_eval needs at least one seed")
    plant_list = [plant_for_seed(int(s)) if plants == "population" else None for s in seeds]
    opts = {**ENV_DEFAULTS, **(env_options or {})}
    cases = ([(s, None, float(v)) for v in speeds_kmh for s in surfaces]
             + [(a, b, float(jump_speed_kmh)) for a, b in jumps])
    names = [_case_name(*c) for c in cases]
    if trace_case is None:
        trace_case = names[len(cases) - len(jumps)] if jumps else (names[0] if names else None)
    ctrls = list(controllers) + (["locked"] if include_locked and "locked" not in controllers else [])
    extra = dict(extra_controllers or {})
    tasks: list[dict[str, Any]] = []
    traced: set[str] = set()
    for (surf, after, v0), name in zip(cases, names):
        for ctrl in ctrls + list(extra):
            modes = (list(friction_info) if ctrl == "friction_aware"
                     else [extra[ctrl][0]] if ctrl in extra else ["none"])
            for mode in modes:
                kw = {} if after is None else {"surface_after": after, "jump_at_m": JUMP_AT_M}
                label = ctrl if ctrl != "friction_aware" else f"{ctrl}/{mode}"
                want = name == trace_case and label not in traced
                if want:
                    traced.add(label)
                tasks.append({"env": dict(v0_kmh=v0, surface=surf, friction_info=mode, **kw, **opts),
                              "factory": extra[ctrl][1] if ctrl in extra else None,
                              "controller": ctrl, "mode": mode, "case": name, "surface": surf,
                              "after": after, "v0": v0, "seeds": seeds, "plants": plant_list,
                              "trace": want, "label": label})
    from tirenet.parallel import check_workers, map_cases

    tick = ticks(progress, len(tasks))
    # extra controllers are factories of the caller: on the workers only when they pickle
    # (tirenet.bench.policy_eval.LearnedABSFactory does; a closure runs in this process)
    parallel = all(_picklable(f) for _, f in extra.values())
    groups = map_cases(_run_group, tasks, workers=check_workers(workers) if parallel else 1, tick=tick)
    rows, traces = [], {}
    for t, g in zip(tasks, groups):
        for r in g:
            if "trace" in r:
                traces[t["label"]] = r.pop("trace")
            rows.append(r)
    res = {"v0_kmh": float(jump_speed_kmh), "speeds_kmh": [float(v) for v in speeds_kmh],
           "jump_speed_kmh": float(jump_speed_kmh), "jump_at_m": JUMP_AT_M, "plants": plants,
           "seeds": [int(s) for s in seeds], "env_options": opts, "cases": rows,
           "traces": traces, "trace_case": trace_case}
    res["summary"] = _summaries(rows)
    res["targets"] = abs_targets(res)
    return res


def _label(r: dict) -> str:
    return r["controller"] if r["friction_info"] is None else f"{r['controller']}/{r['friction_info']}"


def _summary(vals: Sequence[float]) -> dict[str, float]:
    """summarize() of ratios, with non-stops (inf) counted: worst inf, median over all."""
    x = np.asarray(vals, dtype=float)
    fin = x[np.isfinite(x)]
    if fin.size == 0:
        return {"n": int(x.size), "median": math.inf, "worst": math.inf, "best": math.inf,
                "ci_lo": math.inf, "ci_hi": math.inf, "n_stopped": 0}
    s = summarize(fin, worse="high") if fin.size == x.size else {**summarize(fin, worse="high"),
                                                                  "n": int(x.size), "worst": math.inf,
                                                                  "median": float(np.median(x))}
    s["n_stopped"] = int(fin.size)
    return s


def _summaries(rows: list[dict]) -> dict[str, dict[str, dict[str, float]]]:
    out: dict[str, dict[str, dict[str, float]]] = {}
    for case in dict.fromkeys(r["case"] for r in rows):
        cr = [r for r in rows if r["case"] == case]
        out[case] = {}
        for lab in dict.fromkeys(_label(r) for r in cr):
            lr = [r for r in cr if _label(r) == lab]
            s = _summary([r["ratio"] for r in lr])
            s["locked_time_s"] = float(np.median([r["locked_time_s"] for r in lr]))
            out[case][lab] = s
    return out


def abs_targets(res: dict, label: str = "friction_aware/estimated") -> dict[str, Any]:
    """The ABS targets of a result: per uniform case median <= 1.05 and worst <=
    1.10 of ``label``; per jump case ``label`` shorter than Bosch (per seed, same plant)."""
    summ, rows = res["summary"], res["cases"]
    out: dict[str, Any] = {"cases": {}}
    for case, s in summ.items():
        if label not in s:
            continue
        t: dict[str, Any] = {}
        if "->" not in case:
            t["median"], t["worst"] = s[label]["median"], s[label]["worst"]
            t["median_met"] = bool(s[label]["median"] <= _TARGET_MEDIAN)
            t["worst_met"] = bool(s[label]["worst"] <= _TARGET_WORST)
        elif "bosch" in s:
            fa = {r["seed"]: r["stopping_distance_m"] for r in rows if r["case"] == case and _label(r) == label}
            bo = {r["seed"]: r["stopping_distance_m"] for r in rows if r["case"] == case and r["controller"] == "bosch"}
            pct = [100.0 * (bo[k] - fa[k]) / bo[k] for k in fa if k in bo]
            pct = [p if math.isfinite(p) else -math.inf for p in pct]
            t["pct_shorter_median"] = float(np.median(pct))
            t["pct_shorter_worst"] = float(np.min(pct))
            t["seeds_shorter"] = int(sum(p > 0 for p in pct))
            t["n"] = len(pct)
            t["shorter_met"] = bool(all(p > 0 for p in pct))
        out["cases"][case] = t
    flags = [(k, v) for t in out["cases"].values() for k, v in t.items() if k.endswith("_met")]
    out["all"] = {k: all(v for kk, v in flags if kk == k) for k in dict.fromkeys(k for k, _ in flags)}
    return out


def _fmt(s: dict | None) -> str:
    if s is None:
        return ""
    if not math.isfinite(s["median"]):
        return f"no stop ({s['n_stopped']}/{s['n']} stopped)"
    worst = "no stop" if not math.isfinite(s["worst"]) else f"{s['worst']:.3f}"
    return f"{s['median']:.3f} [{s['ci_lo']:.3f}, {s['ci_hi']:.3f}] w {worst}"


def format_abs(res: dict) -> str:
    """Markdown: per case and controller the median ratio to the plant's bound, its 90 %
    interval and the worst seed; then the targets."""
    summ = res["summary"]
    labels = list(dict.fromkeys(lab for s in summ.values() for lab in s))
    n = len(res.get("seeds", []))
    plants = ("population plants (plant_for_seed)" if res.get("plants", "population") == "population"
              else "EXACT MODEL (nominal plant; a labelled comparison)")
    opts = res.get("env_options", {})
    out = [f"Stopping distance / bound of the plant driven; {n} seeds, {plants}; sensors "
           f"{opts.get('sensors', 'ideal')}, speed signal {opts.get('speed_signal', 'noisy_truth')}; "
           f"median [90 % bootstrap interval] w worst; jump at {res['jump_at_m']:.0f} m", ""]
    out.append("| case | " + " | ".join(labels) + " |")
    out.append("|---|" + "---|" * len(labels))
    for case, s in summ.items():
        out.append(f"| {case} | " + " | ".join(_fmt(s.get(lab)) for lab in labels) + " |")
    tg = res.get("targets", {}).get("cases", {})
    if tg:
        out += ["", "Targets (friction-aware, estimated friction): median <= 1.05, worst <= 1.10; "
                "jump-mu shorter than Bosch on every seed", ""]
        out.append("| case | median | worst | met | % shorter than Bosch: median / worst seed | seeds shorter |")
        out.append("|---|---|---|---|---|---|")
        for case, t in tg.items():
            if "median" in t:
                met = "yes" if t["median_met"] and t["worst_met"] else "NO"
                out.append(f"| {case} | {t['median']:.3f} | {t['worst']:.3f} | {met} | | |")
            else:
                met = "yes" if t["shorter_met"] else "NO"
                out.append(f"| {case} | | | {met} | {t['pct_shorter_median']:+.1f} / "
                           f"{t['pct_shorter_worst']:+.1f} | {t['seeds_shorter']}/{t['n']} |")
        words = {"median_met": "median <= 1.05 on every uniform case",
                 "worst_met": "worst seed <= 1.10 on every uniform case",
                 "shorter_met": "shorter than Bosch on every jump case and seed"}
        out += ["", "All met: " + "; ".join(f"{words.get(k, k.replace('_', ' '))}: {'yes' if v else 'NO'}"
                                            for k, v in res["targets"]["all"].items())]
    return "\n".join(out) + "\n"


def plot_abs(res: dict, out_dir: Path | str, *, traces_name: str = "abs_traces.png",
             bars_name: str | None = "abs_stopping_distance.png") -> list[Path]:
    """Slip and speed traces of the trace case (one line per controller, first seed) and the
    median ratio to the plant's bound per case and controller (bars; the worst seed as a
    marker); PNG files in ``out_dir``.

    Parameters
    ----------
    res : dict
        :func:`run_abs_eval` result.
    out_dir : path
        Folder of the PNG files (created).
    traces_name, bars_name : str
        File names of the two figures; ``bars_name=None`` leaves the bar chart out.

    Returns
    -------
    list of Path
        The files written.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    traces = res.get("traces", {})
    if traces:
        fig, ax = plt.subplots(3, 1, figsize=(8, 8.5), sharex=True)
        for k, (lab, tr) in enumerate(traces.items()):
            t = np.asarray(tr["time_s"])
            style = {"label": readable(lab), "color": f"C{k}", "lw": 1.2}
            ax[0].plot(t, tr["speed_mps"], **style)
            ax[1].plot(t, tr["slip_front"], **style)
            ax[2].plot(t, tr["slip_rear"], **style)
        ax[0].set_ylabel("vehicle speed [m/s]")
        ax[1].set_ylabel("front slip ratio [-]")
        ax[2].set_ylabel("rear slip ratio [-]")
        ax[2].set_xlabel("time [s]")
        for a in ax[1:]:
            a.set_ylim(-1.05, 0.05)
        ax[0].legend(fontsize=8, loc="upper right")
        ax[0].set_title(f"ABS-v0, {readable(res['trace_case'])} (first seed)")
        fig.tight_layout()
        paths.append(save_figure(fig, out_dir / traces_name, dpi=120))
    if bars_name is None:
        return paths
    summ = res["summary"]
    cases = list(summ)
    labels = list(dict.fromkeys(lab for s in summ.values() for lab in s))
    fig, ax = plt.subplots(figsize=(max(11.0, 0.75 * len(cases) + 3.0), 4.8))
    w = 0.8 / max(len(labels), 1)
    x = np.arange(len(cases))
    for j, lab in enumerate(labels):
        med = [summ[c].get(lab, {}).get("median", np.nan) for c in cases]
        worst = [summ[c].get(lab, {}).get("worst", np.nan) for c in cases]
        med = [m if math.isfinite(m) else np.nan for m in med]
        worst = [m if math.isfinite(m) else np.nan for m in worst]
        ax.bar(x + j * w, med, w, label=readable(lab), color=f"C{j}")
        ax.plot(x + j * w, worst, "k_", ms=6, label="worst seed" if j == 0 else None)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhline(_TARGET_MEDIAN, color="0.5", lw=0.6, ls="--", label="target (median)")
    ax.set_xticks(x + 0.4 - w / 2)
    ax.set_xticklabels([readable(c).replace(" at ", "\nat ").replace(" -> ", "\n-> ") for c in cases],
                       fontsize=7)
    ax.set_ylabel("stopping distance / bound [-]")
    ax.set_ylim(0.9, None)
    ax.legend(fontsize=7, ncol=1, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    widen_for_xticklabels(fig, ax, dpi=120)      # the full run's 17 cases beside the legend
    paths.append(save_figure(fig, out_dir / bars_name, dpi=120))
    return paths


def quick_seeds() -> tuple[int, ...]:
    """The seeds of a ``--quick`` smoke run (the first :data:`QUICK_SEEDS` report seeds)."""
    return report_seeds(QUICK_SEEDS)


