"""Step time of ``tirenet/ABS-v0`` vs gymnasium's ``CartPole-v1``, and ABSVecEnv throughput.

    python benchmarks/bench_abs_speed.py
    python benchmarks/bench_abs_speed.py --steps 2000 --repeats 7 --n-envs 64 256 1024

Prints the median time per step [us] over ``--repeats`` runs of ``--steps`` steps for
ABS-v0 in each friction mode and CartPole-v1, measured in the same process, both
unwrapped and through ``gymnasium.make`` (its checker/order wrappers), with the ratio
ABS/CartPole; then control steps per second of :class:`envs.abs_vec.ABSVecEnv`
(random actions in [-1, 1], auto-reset, jump-mu and mass randomised) in each of
``--vec-modes``.

Modes: ``none``, ``oracle``, ``estimated`` (ideal sensors, noisy true speed: the
env's defaults besides the friction) and ``estimated-car`` (estimated friction with change
detection on 20 points, the speed observer and the car sensors: what the benches and
``tirenet eval abs`` run).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers tirenet/ABS-v0)
from envs.abs_vec import ABSVecEnv


def _us_per_step(env, action, steps: int, repeats: int) -> float:
    env.reset(seed=0)
    for _ in range(50):                        # warm-up (numba dispatch, caches)
        _, _, te, tr, _ = env.step(action)
        if te or tr:
            env.reset()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, te, tr, _ = env.step(action)
            if te or tr:
                env.reset()
        times.append((time.perf_counter() - t0) / steps * 1e6)
    return float(np.median(times))


CAR = dict(friction_info="estimated", speed_signal="observer", sensors="car", estimator_change_points=20)


def _options(mode: str) -> dict:
    return dict(CAR) if mode == "estimated-car" else {"friction_info": mode}


def _vec_steps_per_s(n: int, steps: int, repeats: int, mode: str = "oracle",
                     actions: str = "random") -> float:
    venv = ABSVecEnv(n, seed=0, jump_prob=0.3, mass_kg=(1300.0, 1800.0), **_options(mode))
    venv.reset()
    if actions == "random":
        acts = np.random.default_rng(0).uniform(-1, 1, (64, n, 2)).astype(np.float32)
    else:       # the single env's partial braking: wheels rolling with slip, fed every step
        acts = np.broadcast_to(np.array([0.2, -0.3], dtype=np.float32), (64, n, 2))
    for k in range(20):
        venv.step(acts[k])
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(steps):
            venv.step(acts[k % 64])
        rates.append(steps * n / (time.perf_counter() - t0))
    return float(np.median(rates))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=2000, help="steps per repeat (single envs)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--modes", nargs="+", default=["none", "oracle", "estimated", "estimated-car"])
    p.add_argument("--vec-modes", nargs="+", default=["oracle", "estimated", "estimated-car"])
    p.add_argument("--n-envs", type=int, nargs="+", default=[256], help="ABSVecEnv batch sizes")
    p.add_argument("--vec-steps", type=int, default=200, help="ABSVecEnv steps per repeat")
    p.add_argument("--vec-actions", nargs="+", default=["random", "constant"],
                   help="ABSVecEnv actions: uniform random in [-1, 1] (often locked or unbraked "
                        "wheels, which the estimator is not fed), or the single env's constant "
                        "partial braking (0.2, -0.3)")
    args = p.parse_args(argv)

    act = np.array([0.2, -0.3], dtype=np.float32)   # partial braking: long episodes, few resets
    rows = []
    for wrapped in (False, True):
        cp = gym.make("CartPole-v1")
        cp = cp if wrapped else cp.unwrapped
        cp_us = _us_per_step(cp, 1, args.steps, args.repeats)
        tag = "gym.make" if wrapped else "unwrapped"
        rows.append((f"CartPole-v1 ({tag})", cp_us, 1.0))
        for mode in args.modes:
            env = gym.make("tirenet/ABS-v0", **_options(mode))
            env = env if wrapped else env.unwrapped
            steps = args.steps
            us = _us_per_step(env, act, steps, args.repeats)
            rows.append((f"ABS-v0 {mode} ({tag})", us, us / cp_us))
    print(f"{'env':34s} {'us/step':>9s} {'x CartPole':>11s}")
    for name, us, ratio in rows:
        print(f"{name:34s} {us:9.1f} {ratio:11.2f}")
    print()
    print(f"{'ABSVecEnv mode':>16s} {'actions':>9s} {'n_envs':>8s} {'steps/s':>12s} {'us/step/env':>12s}")
    for acts in args.vec_actions:
        for mode in args.vec_modes:
            for n in args.n_envs:
                rate = _vec_steps_per_s(n, args.vec_steps, args.repeats, mode, acts)
                print(f"{mode:>16s} {acts:>9s} {n:8d} {rate:12.0f} {1e6 / rate:12.2f}")


if __name__ == "__main__":
    main()
