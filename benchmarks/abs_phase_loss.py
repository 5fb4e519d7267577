"""Where the bench's friction-aware ABS loses distance (tuning seeds only).

For each stop the deceleration deficit against the plant's bound deceleration
(``(mu_peak + f_r)*g + K*v^2``, the bound of :func:`tirenet.vehicle.stopping_bound`) is
integrated into distance, ``sum(v*dt - v*dv/a_bound)``, and split into three phases: the
first second (first pressure rise and the peak-seeking transient; the bound charges its
dead time ``v0*t_delay`` here), from 1 s down to 5 m/s (steady slip control), and below
5 m/s (the low-speed end). Printed as medians over the seeds in % of the bound, with the
speed-signal error at 5 m/s. Truth is read for scoring only, after the controller acted.

``python benchmarks/abs_phase_loss.py --speed 60 --seeds 0-19``; ``--fa '{"seek_initial": 1.3}'``
overrides :data:`tirenet.bench.abs_eval.FA_ADAPTIVE` (a design study, never a report figure).
"""

from __future__ import annotations

import argparse
import json
from multiprocessing import Pool
from typing import Any

import numpy as np

from tirenet.bench import abs_eval
from tirenet.bench.envs import make_env
from tirenet.seeds import TUNING_SEEDS
from tirenet.truth import scoring
from tirenet.constants import G_MPS2
from tirenet.vehicle.plants import plant_for_seed

_END_SPEED_MPS = 5.0
_FIRST_S = 1.0


def stop_phases(surface: str, mode: str, seed: int, v0_kmh: float) -> dict[str, Any]:
    """One stop of the bench's friction-aware ABS; its distance lost per phase [m]."""
    env = make_env("ABS", v0_kmh=v0_kmh, surface=surface, friction_info=mode, **abs_eval.ENV_DEFAULTS)
    ctrl = abs_eval._controller("friction_aware", env)
    _, info = env.reset(seed=seed, options={"plant": plant_for_seed(seed)})
    ctrl.reset()
    t_l, v_l, e_l = [], [], []
    term = trunc = False
    while not (term or trunc):
        m = env.measurements()
        t_l.append(info["time_s"])
        v_l.append(info["speed_mps"])
        e_l.append(m.speed_mps - info["speed_mps"])
        p = ctrl.act(m)
        _, _, term, trunc, info = env.step(env.pressure_to_action(np.clip(p, 0.0, env.p_max)))
    with scoring():
        prm = env.truth.vehicle.params
    t, v, err = np.array(t_l), np.array(v_l), np.array(e_l)
    kq = 0.5 * prm.air_density_kgm3 * prm.drag_area_m2 / prm.mass_kg
    a_bound = (info["mu_peak"][0] + prm.rolling_resistance) * G_MPS2 + kq * v[:-1] ** 2
    loss = v[:-1] * np.diff(t) - v[:-1] * (-np.diff(v)) / a_bound
    first = t[:-1] < _FIRST_S
    end = ~first & (v[:-1] < _END_SPEED_MPS)
    dist = info.get("stopping_distance_m", float("nan"))
    return {"surface": surface, "mode": mode, "seed": seed, "bound_m": info["bound_m"],
            "ratio": dist / info["bound_m"], "excess_m": dist - info["bound_m"],
            "dead_time_m": v0_kmh / 3.6 * info["t_delay_s"], "first_m": float(loss[first].sum()),
            "steady_m": float(loss[~first & ~end].sum()), "end_m": float(loss[end].sum()),
            "speed_error_at_end_mps": float(np.interp(-_END_SPEED_MPS, -v, err))}


def _one(args: tuple[str, str, int, float, dict[str, Any]]) -> dict[str, Any]:
    surface, mode, seed, v0, fa = args
    abs_eval.FA_ADAPTIVE.update(fa)
    return stop_phases(surface, mode, seed, v0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--surfaces", default="dry_asphalt,packed_snow,ice")
    ap.add_argument("--modes", default="oracle,estimated")
    ap.add_argument("--speed", type=float, default=60.0, help="initial speed [km/h]")
    ap.add_argument("--seeds", default="0-19", help="tuning seeds, 'a-b' inclusive")
    ap.add_argument("--fa", default="{}", help="JSON overrides of FA_ADAPTIVE")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="JSON rows")
    a = ap.parse_args()
    lo, hi = (int(x) for x in a.seeds.split("-"))
    seeds = list(range(lo, hi + 1))
    if not set(seeds) <= set(TUNING_SEEDS):
        raise SystemExit("design studies use tuning seeds only")
    fa = json.loads(a.fa)
    jobs = [(s, m, k, a.speed, fa) for s in a.surfaces.split(",") for m in a.modes.split(",") for k in seeds]
    with Pool(a.workers) as pool:
        rows = pool.map(_one, jobs, chunksize=1)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(rows, f)
    print("| case | mode | ratio median w worst | excess | first 1 s (bound's dead time) | "
          "1 s to 5 m/s | below 5 m/s | speed error at 5 m/s [m/s] |")
    print("|---|---|---|---|---|---|---|---|")
    for s in a.surfaces.split(","):
        for m in a.modes.split(","):
            r = [x for x in rows if x["surface"] == s and x["mode"] == m]

            def pc(k: str, r: list[dict[str, Any]] = r) -> float:
                return float(np.median([x[k] / x["bound_m"] * 100.0 for x in r]))

            ratios = [x["ratio"] for x in r]
            print(f"| {s} @{a.speed:.0f} | {m} | {np.median(ratios):.3f} w {max(ratios):.3f} | "
                  f"{pc('excess_m'):+.1f} % | {pc('first_m'):+.1f} % ({pc('dead_time_m'):.1f} %) | "
                  f"{pc('steady_m'):+.1f} % | {pc('end_m'):+.1f} % | "
                  f"{np.median([abs(x['speed_error_at_end_mps']) for x in r]):.3f} |")


if __name__ == "__main__":
    main()
