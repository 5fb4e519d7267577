"""``tirenet sweep train CONFIG.yaml``: training runs (configs x seeds) and a Ray Tune search.

Every run is one Ray task with ``cpus_per_run`` CPUs that calls :func:`train.policy.main`
with the options ``python -m train.policy`` takes, so each writes its checkpoint folder and
sealed card exactly as that command does (the card's ``command`` is that command line).
A run that fails is recorded with its error in the summary; the others go on.

With a ``tune:`` section the file describes a Ray Tune search instead: trials sample the
PPO hyperparameters of one config (``algo.<algo>.hyperparams``) from ``space`` with the
Optuna search algorithm; every held-out evaluation of a trial is reported to Tune
(through :func:`train.policy.train`'s ``on_eval`` hook), so ASHA stops the trials that are
behind after ``grace_period`` evaluations; the best trial's config is written back as YAML
(``best_config``), ready for ``python -m train.policy --config``.

::

    env: tirenet/ABS-v0
    algo: ppo
    configs: [train/configs/abs_ppo_aware.yaml]
    seeds: [0, 1, 2]
    cpus_per_run: 1
    out_dir: checkpoints
    options: {time_limit_min: 30, tb_dir: runs}   # further train.policy options
    # tune:                        # optional: a search over the first config instead
    #   num_samples: 16
    #   metric: mean_ratio         # a held-out scalar (ABS: mean_ratio, max_ratio; ESC: passed_fraction)
    #   mode: min
    #   space:
    #     learning_rate: {loguniform: [1.0e-5, 1.0e-3]}
    #     n_epochs: {choice: [2, 5, 10]}
    #     clip_range: {uniform: [0.1, 0.3]}
    #   grace_period: 2
    #   best_config: train/configs/abs_ppo_aware_tuned.yaml

Relative paths are taken from the directory the command runs in.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tirenet.clikit import int_at_least
from tirenet.errors import ConfigError, InputError
from tirenet.sweep.cli import ADDRESS_HELP, sweep_subparsers

__all__ = ["load_train_sweep", "run_train_sweep", "run_tune_search", "register", "main"]

_KEYS = ("env", "algo", "configs", "seeds", "cpus_per_run", "out_dir", "options", "retries", "tune")
_TUNE_KEYS = ("num_samples", "metric", "mode", "space", "grace_period", "best_config", "seed",
              "max_concurrent")
_DISTS = ("loguniform", "uniform", "choice", "randint")
_DEFAULT_METRIC = {"tirenet/ABS-v0": ("mean_ratio", "min"), "tirenet/ESC-v0": ("passed_fraction", "max")}


def _option_args(options: dict[str, Any], source: str) -> list[str]:
    """``{"time_limit_min": 30, "dry_run": true}`` -> ``["--time-limit-min", "30", "--dry-run"]``."""
    out: list[str] = []
    for k, v in options.items():
        if k in ("env", "algo", "config", "seed", "out_dir"):
            raise ConfigError(f"{source}: options.{k}: set it at the top level of the file")
        flag = "--" + str(k).replace("_", "-")
        if v is True:
            out.append(flag)
        elif v is False or v is None:
            continue
        elif isinstance(v, int | float | str):
            out += [flag, str(v)]
        else:
            raise ConfigError(f"{source}: options.{k} must be a number, string or bool, got {v!r:.80}")
    return out


def load_train_sweep(path: str | Path) -> dict[str, Any]:
    """Read and check a training sweep file (module doc); returns the normalised mapping."""
    from tirenet.sweep.config import read_yaml
    from train.policy import ENV_IDS

    source = str(path)
    d = read_yaml(path)
    if not isinstance(d, dict):
        raise ConfigError(f"{source}: expected a mapping, got {type(d).__name__}")
    bad = sorted(set(d) - set(_KEYS))
    if bad:
        raise ConfigError(f"{source}: unknown keys {bad}; known: {list(_KEYS)}")
    env = d.get("env", "tirenet/ABS-v0")
    if env not in ENV_IDS:
        raise ConfigError(f"{source}: env must be one of {list(ENV_IDS)}, got {env!r}")
    algo = d.get("algo", "ppo")
    if algo not in ("ppo", "sac"):
        raise ConfigError(f"{source}: algo must be 'ppo' or 'sac', got {algo!r}")
    configs = d.get("configs")
    if isinstance(configs, str):
        configs = [configs]
    if not isinstance(configs, list) or not configs or not all(isinstance(c, str) for c in configs):
        raise ConfigError(f"{source}: configs must be a non-empty list of train config files, got {configs!r}")
    for c in configs:
        if not Path(c).is_file():
            raise ConfigError(f"{source}: config file not found: {c!r}")
    seeds = d.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or any(isinstance(s, bool) or not isinstance(s, int) or s < 0
                                                       for s in seeds):
        raise ConfigError(f"{source}: seeds must be a non-empty list of integers >= 0, got {seeds!r}")
    cpus = d.get("cpus_per_run", 1)
    if isinstance(cpus, bool) or not isinstance(cpus, int | float) or not cpus > 0:
        raise ConfigError(f"{source}: cpus_per_run must be a number > 0, got {cpus!r}")
    retries = d.get("retries", 0)
    if isinstance(retries, bool) or not isinstance(retries, int) or not 0 <= retries <= 5:
        raise ConfigError(f"{source}: retries must be an integer in 0..5, got {retries!r}")
    options = d.get("options") or {}
    if not isinstance(options, dict):
        raise ConfigError(f"{source}: options must be a mapping of train.policy options, got {options!r:.80}")
    out = {"env": env, "algo": algo, "configs": [str(Path(c).resolve()) for c in configs],
           "seeds": [int(s) for s in seeds], "cpus_per_run": float(cpus), "retries": retries,
           "out_dir": str(Path(d.get("out_dir", "checkpoints")).resolve()),
           "options": _option_args(options, source), "tune": None, "source": source}
    # the options must parse as train.policy's (a typo is an error now, not in every task)
    from train.policy import get_args_parser

    try:
        get_args_parser().parse_args(["--config", out["configs"][0], *out["options"]])
    except SystemExit:
        raise ConfigError(f"{source}: options {options!r} are not valid train.policy options "
                          "('python -m train.policy --help')") from None
    if d.get("tune") is not None:
        out["tune"] = _check_tune(d["tune"], out, source)
    return out


def _check_tune(t: Any, run: dict[str, Any], source: str) -> dict[str, Any]:
    if not isinstance(t, dict):
        raise ConfigError(f"{source}: tune must be a mapping, got {t!r:.80}")
    bad = sorted(set(t) - set(_TUNE_KEYS))
    if bad:
        raise ConfigError(f"{source}: unknown tune keys {bad}; known: {list(_TUNE_KEYS)}")
    if len(run["configs"]) != 1:
        raise ConfigError(f"{source}: a tune search is over one config, got {len(run['configs'])}")
    from train.policy import load_config

    base = load_config(run["configs"][0])
    hyper = base.get("algo", {}).get(run["algo"], {}).get("hyperparams", {})
    space = t.get("space")
    if not isinstance(space, dict) or not space:
        raise ConfigError(f"{source}: tune.space must map hyperparameters to distributions, got {space!r:.80}")
    for k, dist in space.items():
        if k not in hyper:
            raise ConfigError(f"{source}: tune.space.{k}: not a hyperparameter of algo.{run['algo']} in "
                              f"{run['configs'][0]} (has {sorted(hyper)})")
        if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in _DISTS:
            raise ConfigError(f"{source}: tune.space.{k} must be one of {{{', '.join(_DISTS)}: ...}}, got {dist!r}")
        kind, arg = next(iter(dist.items()))
        if not isinstance(arg, list) or (kind != "choice" and len(arg) != 2) or not arg:
            raise ConfigError(f"{source}: tune.space.{k}.{kind} needs {'a list' if kind == 'choice' else '[lo, hi]'}"
                              f", got {arg!r}")
    metric, mode = _DEFAULT_METRIC[run["env"]]
    metric = t.get("metric", metric)
    mode = t.get("mode", mode)
    if mode not in ("min", "max"):
        raise ConfigError(f"{source}: tune.mode must be 'min' or 'max', got {mode!r}")
    n = t.get("num_samples", 8)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"{source}: tune.num_samples must be an integer >= 1, got {n!r}")
    gp = t.get("grace_period", 1)
    if isinstance(gp, bool) or not isinstance(gp, int) or gp < 1:
        raise ConfigError(f"{source}: tune.grace_period must be an integer >= 1, got {gp!r}")
    best = t.get("best_config") or str(Path(run["out_dir"]) / f"{base.get('name', 'policy')}_tuned.yaml")
    return {"space": space, "metric": str(metric), "mode": mode, "num_samples": n, "grace_period": gp,
            "best_config": str(Path(best).resolve()), "seed": int(t.get("seed", run["seeds"][0])),
            "max_concurrent": t.get("max_concurrent"), "base": base}


# -- runs -------------------------------------------------------------------------------------------


def _run_argv(run: dict[str, Any], config: str, seed: int) -> list[str]:
    return ["--env", run["env"], "--algo", run["algo"], "--config", config, "--seed", str(seed),
            "--out-dir", run["out_dir"], *run["options"]]


def _train_one(argv: list[str], retries: int) -> dict[str, Any]:
    """One training run (train.policy.main); its summary, or its error after the retries."""
    err = ""
    for attempt in range(retries + 1):
        t0 = time.perf_counter()
        try:
            from train.policy import main as policy_main

            card = policy_main(argv)
            m = card["metrics"]
            final = m.get("heldout_final", {})
            return {"status": "ok", "argv": argv, "name": card["name"], "seed": card["seed"],
                    "folder": str(Path(argv[argv.index("--out-dir") + 1]) / card["name"]),
                    "card_sha256": card.get("card_sha256"), "env_steps": m["env_steps"],
                    "train_wall_s": m["train_wall_s"], "attempts": attempt + 1,
                    "heldout_final": {k: v for k, v in final.items() if isinstance(v, int | float)}}
        except Exception as exc:  # recorded; the other runs go on
            err = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=-3)}"
            wall = time.perf_counter() - t0
    return {"status": "failed", "argv": argv, "error": err[-2000:], "attempts": retries + 1, "wall_s": wall}


def run_train_sweep(run: dict[str, Any], *, address: str | None = None, workers: int | None = None,
                    progress: bool = True) -> list[dict[str, Any]]:
    """Every config x seed as one Ray task (``cpus_per_run`` CPUs); returns one summary per run."""
    from tqdm.auto import tqdm

    from tirenet.sweep.engine import ray_session

    jobs = [_run_argv(run, c, s) for c in run["configs"] for s in run["seeds"]]
    out: list[dict[str, Any]] = []
    with ray_session(address, workers) as ray:
        task = ray.remote(num_cpus=run["cpus_per_run"], max_retries=run["retries"])(_train_one)
        refs = {task.remote(a, run["retries"]): a for a in jobs}
        with tqdm(total=len(refs), desc="sweep train", unit="run", file=sys.stderr, disable=not progress) as bar:
            failed = 0
            while refs:
                ready, _ = ray.wait(list(refs), num_returns=1)
                for ref in ready:
                    argv = refs.pop(ref)
                    try:
                        r = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        r = {"status": "failed", "argv": argv, "error": f"{type(exc).__name__}: {exc}"}
                    failed += r["status"] != "ok"
                    if r["status"] != "ok":
                        bar.write(f"run failed: {' '.join(argv)}: {r['error'][:300]}", file=sys.stderr)
                    out.append(r)
                    bar.update(1)
                    bar.set_postfix(failed=failed, refresh=False)
    order = {tuple(a): i for i, a in enumerate(jobs)}
    return sorted(out, key=lambda r: order[tuple(r["argv"])])


# -- tune -------------------------------------------------------------------------------------------


def _space(space: dict[str, Any]) -> dict[str, Any]:
    from ray import tune

    out = {}
    for k, dist in space.items():
        kind, arg = next(iter(dist.items()))
        out[k] = (tune.choice(arg) if kind == "choice" else tune.loguniform(*arg) if kind == "loguniform"
                  else tune.uniform(*arg) if kind == "uniform" else tune.randint(int(arg[0]), int(arg[1])))
    return out


def _with_params(base: dict[str, Any], algo: str, params: dict[str, Any]) -> dict[str, Any]:
    cfg = copy.deepcopy(base)
    cfg["algo"][algo]["hyperparams"].update({k: (v.item() if hasattr(v, "item") else v) for k, v in params.items()})
    return cfg


def _trial(params: dict[str, Any], run: dict[str, Any]) -> None:
    """One Tune trial: train with the sampled hyperparameters, reporting every held-out evaluation."""
    import yaml
    from ray import tune

    from train.policy import get_args_parser, train

    t = run["tune"]
    trial = tune.get_context().get_trial_id()
    folder = Path(run["out_dir"]) / "tune_trials"
    folder.mkdir(parents=True, exist_ok=True)
    cfg_path = folder / f"{trial}.yaml"
    cfg_path.write_text(yaml.safe_dump(_with_params(t["base"], run["algo"], params), sort_keys=False))
    argv = ["--env", run["env"], "--algo", run["algo"], "--config", str(cfg_path), "--seed", str(t["seed"]),
            "--out-dir", str(folder), "--name", trial, "--tb-dir", "", *run["options"]]
    args = get_args_parser().parse_args(argv)
    args._argv = argv
    metric = t["metric"]

    def on_eval(h: dict[str, Any]) -> None:
        if metric not in h:
            raise InputError(f"tune.metric {metric!r} is not a held-out scalar (have {sorted(h)})")
        tune.report({metric: float(h[metric]), "timesteps": int(h["timesteps"])})

    args.on_eval = on_eval
    card = train(args)
    final = card["metrics"]["heldout_final"]
    tune.report({metric: float(final[metric]), "timesteps": int(card["metrics"]["env_steps"]), "final": 1})


def run_tune_search(run: dict[str, Any], *, address: str | None = None, workers: int | None = None
                    ) -> dict[str, Any]:
    """The Ray Tune search of ``run["tune"]``; writes the best config as YAML, returns a summary."""
    import yaml
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search import ConcurrencyLimiter
    from ray.tune.search.optuna import OptunaSearch

    from tirenet.sweep.engine import ray_session

    t = run["tune"]
    with ray_session(address, workers):
        search: Any = OptunaSearch(seed=t["seed"])
        if t["max_concurrent"]:
            search = ConcurrencyLimiter(search, max_concurrent=int(t["max_concurrent"]))
        tuner = tune.Tuner(
            tune.with_resources(tune.with_parameters(_trial, run=run), {"cpu": run["cpus_per_run"]}),
            param_space=_space(t["space"]),
            tune_config=tune.TuneConfig(metric=t["metric"], mode=t["mode"], search_alg=search,
                                        scheduler=ASHAScheduler(grace_period=t["grace_period"]),
                                        num_samples=t["num_samples"]),
            run_config=tune.RunConfig(name="tune", storage_path=str(Path(run["out_dir"]) / "ray_tune"),
                                      verbose=0))
        results = tuner.fit()
        best = results.get_best_result(metric=t["metric"], mode=t["mode"], scope="last")
        errors = [str(results[i].error) for i in range(len(results)) if results[i].error is not None]
    if best.config is None or best.metrics is None:
        raise RuntimeError(f"no Tune trial finished ({len(errors)} failed: {errors[:1]})")
    params = {k: best.config[k] for k in t["space"]}
    cfg = _with_params(t["base"], run["algo"], params)
    cfg["name"] = f"{t['base'].get('name', 'policy')}_tuned"
    header = (f"# written by tirenet sweep train {run['source']} (Ray Tune, Optuna search, ASHA): best of "
              f"{t['num_samples']} trials by held-out {t['metric']} ({t['mode']}) = {best.metrics[t['metric']]:.6g}\n"
              f"# tuned: {json.dumps(params)}\n")
    path = Path(t["best_config"])
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(header + yaml.safe_dump(cfg, sort_keys=False))
    return {"best_config": str(path), "best_params": params, "best_metric": float(best.metrics[t["metric"]]),
            "n_trials": len(results), "n_errors": len(errors), "errors": errors[:3]}


# -- command line -------------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """``tirenet sweep train CONFIG.yaml [--address ADDR] [--workers N]``."""
    p = argparse.ArgumentParser(prog="tirenet sweep train", description=__doc__.split("\n")[0])
    p.add_argument("config", help="the training sweep's YAML file (train/sweep.py)")
    p.add_argument("--address", default=None, metavar="ADDR", help=ADDRESS_HELP)
    p.add_argument("--workers", type=int_at_least(1), default=None, metavar="N",
                   help="CPUs of the local Ray instance (default: all cores)")
    p.add_argument("--summary", default=None, help="JSON summary of the runs (default OUT_DIR/sweep_train.json)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    args = p.parse_args(list(sys.argv[1:] if argv is None else argv))
    return _run(args)


def _run(args: argparse.Namespace) -> int:
    run = load_train_sweep(args.config)
    if run["tune"] is not None:
        res = run_tune_search(run, address=args.address, workers=args.workers)
        print(f"best of {res['n_trials']} trials ({res['n_errors']} failed): {res['best_params']} "
              f"({run['tune']['metric']} {res['best_metric']:.4g}); config written to {res['best_config']}")
        return 0
    rows = run_train_sweep(run, address=args.address, workers=args.workers, progress=not args.no_progress)
    summary = Path(args.summary or Path(run["out_dir"]) / "sweep_train.json")
    summary.parent.mkdir(parents=True, exist_ok=True)
    summary.write_text(json.dumps(rows, indent=1))
    for r in rows:
        what = (f"{r['folder']} ({r['env_steps']} steps, {r['train_wall_s']:.0f} s)" if r["status"] == "ok"
                else f"FAILED: {r['error'].splitlines()[0]}")
        print(f"{' '.join(r['argv'][:8])}: {what}")
    n_failed = sum(r["status"] != "ok" for r in rows)
    print(f"{len(rows)} runs, {n_failed} failed; summary in {summary}")
    return 1 if n_failed else 0


def register(sub: Any) -> None:
    """Add ``tirenet sweep train`` (``sub``: the top-level subparsers with ``sweep`` in them)."""
    p = sweep_subparsers(sub).add_parser(
        "train", help="training runs (configs x seeds) or a Ray Tune search as Ray tasks",
        description="Run every config x seed of CONFIG as a Ray task calling python -m train.policy (each "
                    "writes its checkpoint folder and card), or, with a 'tune:' section, a Ray Tune search "
                    "(Optuna, ASHA) over the PPO hyperparameters writing the best config as YAML.")
    p.add_argument("config", help="the training sweep's YAML file (see train/sweep.py)")
    p.add_argument("--address", default=None, metavar="ADDR", help=ADDRESS_HELP)
    p.add_argument("--workers", type=int_at_least(1), default=None, metavar="N",
                   help="CPUs of the local Ray instance (default: all cores)")
    p.add_argument("--summary", default=None, help="JSON summary of the runs (default OUT_DIR/sweep_train.json)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=_run)


if __name__ == "__main__":
    from tirenet.clikit import run_guarded

    raise SystemExit(run_guarded(main))
