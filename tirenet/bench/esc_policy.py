"""Learned ESC policies beside the rule-based ESC: the FMVSS 126 sine-with-dwell series.

The learned friction-aware policies (checkpoints of ``python -m train.policy --env
tirenet/ESC-v0``, ``friction_info`` oracle) run through
:class:`tirenet.control.learned.LearnedESC` (ONNX Runtime, no SB3/torch) in the plain
:class:`envs.esc.ESCEnv` via :func:`envs.esc.run_esc_episode`: 80 km/h, A found on the
surface by the slowly increasing steer, first lobe to the left and to the right (FMVSS 126
S7.9), amplitudes 1.5A..6.5A, on the population plants of the report seeds by default
(``plants="exact"``: the labelled exact-model comparison; see :mod:`tirenet.bench.esc_eval`).
80 km/h is held out of the shipped policies' training speeds; the policies were trained on
the exact model, so every population plant is a car they have not seen.
The rule-based controllers come from :func:`tirenet.bench.esc_eval.run_esc_eval` (same
cases, same seed); :func:`format_esc_policy` uses its table format.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tirenet.bench.envs import make_env
from tirenet.bench.results import Progress, ticks
from tirenet.bench.esc_eval import (AMPLITUDE_FACTORS, FIRST_LOBES, check_bench_seeds, check_first_lobes,
                                    esc_case_row, format_esc, plant_of, plot_esc, population_summary,
                                    run_esc_eval, seed_set)
from tirenet.seeds import REPORT_SEEDS
from tirenet.control.learned import LearnedESC, OnnxPolicy
from tirenet.errors import InputError

__all__ = ["run_esc_policy_eval", "format_esc_policy", "plot_esc_policy"]


_POLICIES: dict[str, OnnxPolicy] = {}
"""ONNX policies loaded in this process, by folder (a worker loads each once)."""


def _learned_run(args: tuple) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any], dict[str, Any] | None]:
    """One sine-with-dwell run of a learned ESC policy: (case row, A, plant, trace or None)."""
    folder, name, s, sd, lobe, af, plants, sensors, keep = args
    if folder not in _POLICIES:
        _POLICIES[folder] = OnnxPolicy(folder)
    plant = plant_of(sd, plants)
    env = make_env("ESC", surface=s, amplitude_factor=float(af), friction_info="oracle",
                   first_lobe=lobe, plant=plant, sensors=sensors)
    ctl = LearnedESC.for_env(_POLICIES[folder], env)
    t0 = time.perf_counter()
    info = env.run_controller(ctl, seed=sd)
    row = esc_case_row(s, name, af, env, info, time.perf_counter() - t0)
    row["seed"] = sd
    trace = None
    if keep:
        tr = info["trace"]
        trace = {k: tr[k] for k in ("t_s", "yaw_rate_radps", "steering_wheel_rad")}
    return row, {"A_deg": env.a_deg, "target_g": env.a_target_g}, plant.describe(), trace


def run_esc_policy_eval(aware: Sequence[str | Path], *,
                        surfaces: Sequence[str] = ("dry_asphalt", "packed_snow"),
                        controllers: Sequence[str] = ("aware",),
                        amplitude_factors: Sequence[float] = AMPLITUDE_FACTORS,
                        first_lobes: Sequence[str] = FIRST_LOBES,
                        seeds: Sequence[int] = REPORT_SEEDS, plants: str = "population",
                        sensors: str = "production", seed: int | None = None,
                        keep_traces: bool = True, progress: Progress | None = None,
                        workers: int = 1) -> dict[str, Any]:
    """FMVSS 126 series of learned friction-aware ESC checkpoints next to rule-based controllers.

    Parameters
    ----------
    aware : sequence of path
        Learned ESC checkpoint folders (``friction_info`` oracle); each is reported as the
        controller ``learned_aware@<checkpoint name>``.
    surfaces, amplitude_factors, first_lobes, seeds, plants, sensors, seed
        The cases (as :func:`run_esc_eval`).
    controllers : sequence of str
        Rule-based controllers of :func:`run_esc_eval` run on the same cases (may be empty).
    keep_traces : bool
        Keep the yaw-rate traces at the largest amplitude (for :func:`plot_esc_policy`).
    progress : callable, optional
        Wraps an iterable over the learned runs (``tqdm``), advanced as each one finishes.
    workers : int
        Parallel workers of the sweep engine (:func:`tirenet.parallel.map_cases`, one task
        per run; 1: serial in this process; identical results).

    Returns
    -------
    dict
        :func:`run_esc_eval`'s layout (``A``, ``cases``, ``summary``, ``traces``,
        ``runtime_s``) with the learned rows added, plus ``checkpoints`` (name -> folder,
        training steps, steps/s from the card).

    Raises
    ------
    ValueError
        A checkpoint that is not a friction-aware (oracle) ESC policy, or no checkpoint.
    """
    if not aware:
        raise InputError("give at least one learned ESC checkpoint")
    check_first_lobes(first_lobes)
    if seed is not None:
        seeds = (seed,)
    seeds = check_bench_seeds(seeds)
    plant_of(seeds[0], plants)
    from tirenet.parallel import check_workers, map_cases

    workers = check_workers(workers)
    t_all = time.perf_counter()
    if controllers:
        res = run_esc_eval(surfaces=tuple(surfaces), controllers=tuple(controllers),
                           amplitude_factors=tuple(amplitude_factors), first_lobes=tuple(first_lobes),
                           seeds=seeds, plants=plants, sensors=sensors, keep_traces=keep_traces,
                           workers=workers)
    else:
        res = {"A": {s: {} for s in surfaces}, "cases": [], "summary": {s: {} for s in surfaces},
               "traces": {s: {} for s in surfaces}, "plants": {}, "seeds": list(seeds),
               "seed_set": seed_set(seeds), "plants_mode": plants, "sensors": sensors}
    res.setdefault("traces", {s: {} for s in surfaces})
    af_max = max(amplitude_factors)
    ckpts: dict[str, Any] = {}
    tick = ticks(progress, len(aware) * len(surfaces) * len(seeds) * len(first_lobes) * len(amplitude_factors))
    for folder in aware:
        pol = OnnxPolicy(folder)
        if pol.card["env_id"] != "tirenet/ESC-v0":
            raise InputError(f"{folder}: an {pol.card['env_id']} policy, not an ESC one")
        if pol.friction_info != "oracle":
            raise InputError(f"{folder}: a {pol.friction_info!r} policy given as friction-aware (oracle)")
        name = f"learned_aware@{pol.card['name']}"
        m = pol.card["metrics"]
        ckpts[name] = {"folder": str(folder), "env_steps": m.get("env_steps"),
                       "env_steps_per_s": m.get("env_steps_per_s"), "train_wall_s": m.get("train_wall_s")}
        _POLICIES.setdefault(str(folder), pol)
        runs = [(str(folder), name, s, sd, lobe, af, plants, sensors,
                 keep_traces and af == af_max and lobe == first_lobes[0] and sd == seeds[0])
                for s, sd, lobe, af in ((s, sd, lobe, af) for s in surfaces for sd in seeds
                                        for lobe in first_lobes for af in amplitude_factors)]
        for (_, _, s, sd, *_), (row, a_info, plant_desc, trace) in zip(
                runs, map_cases(_learned_run, runs, workers=workers, tick=tick)):
            res["A"].setdefault(s, {})[str(sd)] = a_info
            res["plants"][str(sd)] = plant_desc
            res["cases"].append(row)
            if trace is not None:
                res["traces"].setdefault(s, {})[name] = trace
    names = list(dict.fromkeys(list(controllers) + list(ckpts)))
    res["summary"] = {s: {c: population_summary(res["cases"], s, c) for c in names} for s in surfaces}
    res["checkpoints"] = ckpts
    if not keep_traces:
        res.pop("traces", None)
    res["runtime_s"] = time.perf_counter() - t_all
    return res


def format_esc_policy(res: dict[str, Any], *, per_case: bool = True) -> str:
    """Markdown: the checkpoints (training steps, steps/s) and :func:`format_esc`'s tables
    (``per_case=False``: without the per-amplitude table, see :func:`format_esc_cases`)."""
    lines = ["| checkpoint | env steps | training steps/s | training wall [min] |", "|---|---|---|---|"]
    for name, c in res.get("checkpoints", {}).items():
        steps = "n/a" if c["env_steps"] is None else f"{c['env_steps']:,}"
        sps = "n/a" if c["env_steps_per_s"] is None else f"{c['env_steps_per_s']:.0f}"
        wall = "n/a" if c["train_wall_s"] is None else f"{c['train_wall_s'] / 60:.1f}"
        lines.append(f"| {name} | {steps} | {sps} | {wall} |")
    return "\n".join(lines) + "\n\n" + format_esc(res, per_case=per_case)


def plot_esc_policy(res: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Yaw-rate traces at the largest amplitude (:func:`plot_esc`) as ``esc_policy_swd_<surface>.png``."""
    return plot_esc(res, Path(out_dir), stem="esc_policy_swd")
