"""ABS stopping distances against the physical bound (``tirenet/ABS-v0``).

Every case is one straight-line stop from 100 km/h in :class:`envs.abs.ABSEnv` with a
rule-based controller (:mod:`tirenet.control.abs`): Bosch-style (no friction
information, run once per case), the friction-aware ABS per friction mode, and locked
wheels (full pressure, no ABS) as the reference a Bosch ABS must beat. Reported per case:
stopping distance, the bound of :func:`tirenet.vehicle.stopping_bound`, their ratio, the
time with an axle locked (true slip < -0.5) and whether the car stopped.
``max_time_s`` is 40 s so that ice (about 21 s from 100 km/h at the bound) stops.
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
from tirenet.bench.figures import readable, save_figure  # noqa: E402
from tirenet.control.abs import BoschABS, FrictionAwareABS  # noqa: E402
from tirenet.friction_info import FRICTION_MODES  # noqa: E402
from tirenet.errors import InputError  # noqa: E402

__all__ = ["run_abs_eval", "format_abs", "plot_abs", "JUMP_AT_M", "V0_KMH", "PROBE"]

V0_KMH = 100.0
JUMP_AT_M = 15.0
"""Distance of the friction jump [m] in the jump-mu cases."""
PROBE: dict[str, Any] = {"probe_interval_s": 0.5, "probe_duration_s": 0.1}
"""Speed-reference probe of the friction-aware ABS when ``speed_signal="observer"``: rear
axle, at most every 0.5 s, 0.1 s at zero command, conditional on the drift rule of
:class:`~tirenet.control.abs.FrictionAwareABS` (never on dry or wet asphalt until the
last metres of the stop). Not used with ``speed_signal="noisy_truth"``."""


class _Locked:
    """Full pressure on both axles (no ABS)."""

    def __init__(self, p: float) -> None:
        self.p = p

    def reset(self) -> None:
        pass

    def act(self, m) -> np.ndarray:
        return np.full(2, self.p)


def _controller(name: str, env: Any):
    re = env.vehicle.re_m
    if name == "bosch":
        return BoschABS(env.params, re_m=re)
    if name == "friction_aware":
        if env.config["speed_signal"] == "observer":
            # speed-reference probe (FrictionAwareABS docstring): only on the observer's
            # speed, which re-anchors only on free-rolling wheels; with the noisy true
            # speed a probe only costs distance, so those results are unchanged
            return FrictionAwareABS(env.params, re_m=re, **PROBE)
        return FrictionAwareABS(env.params, re_m=re)
    if name == "locked":
        return _Locked(env.p_max)
    raise InputError(f"unknown controller {name!r}")


def _episode(env: Any, ctrl, seed: int, trace: bool) -> dict[str, Any]:
    _, info = env.reset(seed=seed)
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
    row = {"stopping_distance_m": dist, "bound_m": info["bound_m"], "ratio": dist / info["bound_m"],
           "locked_time_s": locked, "stopped": bool(terminated), "steps": steps,
           "stopping_time_s": info.get("stopping_time_s", float("nan"))}
    if trace:
        row["trace"] = {"time_s": tr_t, "speed_mps": tr_v, "slip_front": tr_sf, "slip_rear": tr_sr}
    return row


def run_abs_eval(surfaces: Sequence[str] = ("dry_asphalt", "wet_asphalt", "gravel", "packed_snow", "ice"),
                 jumps: Sequence[tuple[str, str]] = (("dry_asphalt", "packed_snow"),
                                                     ("packed_snow", "dry_asphalt")),
                 controllers: Sequence[str] = ("bosch", "friction_aware"),
                 friction_info: Sequence[str] = FRICTION_MODES,
                 seeds: Sequence[int] = (0,), *, include_locked: bool = True,
                 trace_case: str | None = None,
                 env_options: dict[str, Any] | None = None,
                 extra_controllers: Mapping[str, tuple[str, Callable[[Any], Any]]] | None = None,
                 progress: Progress | None = None,
                 ) -> dict[str, Any]:
    """Run every case; returns a JSON-ready dict.

    Parameters
    ----------
    surfaces : uniform roads; jumps : (before, after) jump-mu roads (jump at 15 m);
    controllers : "bosch", "friction_aware" (and "locked"); friction_info : modes of the
    friction-aware ABS (Bosch uses no friction information and runs once per case);
    seeds : sensor-noise seeds; include_locked : add the locked-wheel reference;
    env_options : extra ABSEnv options for every case (e.g. ``{"speed_signal": "observer"}``);
    trace_case : case name whose slip/speed traces are kept (default: the first jump, else
    the first surface); extra_controllers : ``{label: (friction_info, factory(env) ->
    controller)}`` run after ``controllers`` on every case (e.g. learned policies,
    :mod:`tirenet.bench.policy_eval`); their rows have ``controller`` = label and
    ``friction_info`` None; progress : wraps an iterable over the stops (``tqdm``), advanced
    as each one finishes.

    Returns
    -------
    dict
        ``{"v0_kmh", "jump_at_m", "cases": [{"case", "surface", "surface_after",
        "controller", "friction_info", "seed", "stopping_distance_m", "bound_m", "ratio",
        "locked_time_s", "stopped", "steps", "stopping_time_s"}, ...],
        "traces": {controller label: {...}}, "trace_case": name}``.
    """
    cases = [(s, None) for s in surfaces] + [tuple(j) for j in jumps]
    names = [s if a is None else f"{s}->{a}" for s, a in cases]
    if trace_case is None:
        trace_case = names[len(surfaces)] if jumps else (names[0] if names else None)
    ctrls = list(controllers) + (["locked"] if include_locked and "locked" not in controllers else [])
    extra = dict(extra_controllers or {})
    ctrls += list(extra)
    rows, traces = [], {}

    def modes_of(ctrl: str) -> list:
        return (list(friction_info) if ctrl == "friction_aware"
                else [extra[ctrl][0]] if ctrl in extra else ["none"])

    tick = ticks(progress, len(cases) * sum(len(modes_of(c)) for c in ctrls) * len(seeds))
    for (surf, after), name in zip(cases, names):
        for ctrl in ctrls:
            for mode in modes_of(ctrl):
                kw = {} if after is None else {"surface_after": after, "jump_at_m": JUMP_AT_M}
                env = make_env("ABS", v0_kmh=V0_KMH, surface=surf, friction_info=mode, max_time_s=40.0,
                             **kw, **(env_options or {}))
                c = extra[ctrl][1](env) if ctrl in extra else _controller(ctrl, env)
                for seed in seeds:
                    label = ctrl if ctrl != "friction_aware" else f"{ctrl}/{mode}"
                    want = name == trace_case and seed == seeds[0] and label not in traces
                    r = _episode(env, c, int(seed), want)
                    if want:
                        traces[label] = r.pop("trace")
                    rows.append({"case": name, "surface": surf, "surface_after": after,
                                 "controller": ctrl, "friction_info": mode if ctrl == "friction_aware" else None,
                                 "seed": int(seed), **r})
                    tick()
    return {"v0_kmh": V0_KMH, "jump_at_m": JUMP_AT_M, "cases": rows, "traces": traces,
            "trace_case": trace_case}


def _mean(rows: list[dict], key: str) -> float:
    vals = [r[key] for r in rows]
    return float(np.mean(vals)) if vals else float("nan")


def _label(r: dict) -> str:
    return r["controller"] if r["friction_info"] is None else f"{r['controller']}/{r['friction_info']}"


def format_abs(res: dict) -> str:
    """Markdown: ratio to the bound per case and controller; jump-mu % shorter than Bosch."""
    rows = res["cases"]
    case_names = list(dict.fromkeys(r["case"] for r in rows))
    labels = list(dict.fromkeys(_label(r) for r in rows))
    by = {(c, lab): [r for r in rows if r["case"] == c and _label(r) == lab] for c in case_names for lab in labels}
    out = [f"Stopping distance / physical bound, {res['v0_kmh']:.0f} km/h "
           f"(jump at {res['jump_at_m']:.0f} m; mean over seeds; locked time [s] in brackets)", ""]
    out.append("| case | bound [m] | " + " | ".join(labels) + " |")
    out.append("|---|---|" + "---|" * len(labels))
    for c in case_names:
        bound = next(r["bound_m"] for r in rows if r["case"] == c)
        cells = []
        for lab in labels:
            rs = by[(c, lab)]
            if not rs:
                cells.append("")
                continue
            ratio = _mean(rs, "ratio")
            cell = f"{ratio:.3f}" if math.isfinite(ratio) else "no stop"
            cells.append(f"{cell} ({_mean(rs, 'locked_time_s'):.2f})")
        out.append(f"| {c} | {bound:.1f} | " + " | ".join(cells) + " |")
    jumps = [c for c in case_names if "->" in c]
    fa = [lab for lab in labels if lab.startswith("friction_aware")]
    if jumps and fa and "bosch" in labels:
        out += ["", "Jump-mu: stopping distance [m] and % shorter than Bosch-style", ""]
        out.append("| case | bosch [m] | " + " | ".join(fa) + " |")
        out.append("|---|---|" + "---|" * len(fa))
        for c in jumps:
            b = _mean(by[(c, "bosch")], "stopping_distance_m")
            cells = []
            for lab in fa:
                d = _mean(by[(c, lab)], "stopping_distance_m")
                cells.append(f"{d:.1f} ({100.0 * (b - d) / b:+.1f} %)")
            out.append(f"| {c} | {b:.1f} | " + " | ".join(cells) + " |")
    if "locked" in labels and "bosch" in labels:
        out += ["", "Bosch-style vs locked wheels: % shorter than locked", ""]
        out.append("| case | locked [m] | bosch [m] | % shorter |")
        out.append("|---|---|---|---|")
        for c in case_names:
            lk = _mean(by[(c, "locked")], "stopping_distance_m")
            b = _mean(by[(c, "bosch")], "stopping_distance_m")
            out.append(f"| {c} | {lk:.1f} | {b:.1f} | {100.0 * (lk - b) / lk:+.1f} % |")
    return "\n".join(out) + "\n"


def plot_abs(res: dict, out_dir: Path | str, *, traces_name: str = "abs_traces.png",
             bars_name: str | None = "abs_stopping_distance.png") -> list[Path]:
    """Slip and speed traces of the trace case (one line per controller) and a bar chart
    of the stopping distance by surface and controller; PNG files in ``out_dir``.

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
        ax[0].set_title(f"ABS-v0, {readable(res['trace_case'])}, from {res['v0_kmh']:.0f} km/h")
        fig.tight_layout()
        paths.append(save_figure(fig, out_dir / traces_name, dpi=120))
    if bars_name is None:
        return paths
    rows = res["cases"]
    case_names = list(dict.fromkeys(r["case"] for r in rows))
    labels = list(dict.fromkeys(_label(r) for r in rows))
    fig, ax = plt.subplots(figsize=(11, 4.5))
    w = 0.8 / (len(labels) + 1)
    x = np.arange(len(case_names))
    bounds = [next(r["bound_m"] for r in rows if r["case"] == c) for c in case_names]
    ax.bar(x, bounds, w, label="physical bound", color="0.7")
    for j, lab in enumerate(labels):
        vals = [_mean([r for r in rows if r["case"] == c and _label(r) == lab], "stopping_distance_m")
                for c in case_names]
        ax.bar(x + (j + 1) * w, vals, w, label=readable(lab))
    ax.set_xticks(x + 0.4 - w / 2)
    ax.set_xticklabels([readable(c).replace(" -> ", "\n-> ") for c in case_names], fontsize=8)
    ax.set_ylabel("stopping distance [m]")
    ax.set_title(f"ABS-v0 stops from {res['v0_kmh']:.0f} km/h (bound: the physical limit)")
    ax.legend(fontsize=7, ncol=1, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    paths.append(save_figure(fig, out_dir / bars_name, dpi=120))
    return paths
