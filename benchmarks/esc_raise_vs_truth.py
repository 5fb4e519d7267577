"""How far above the plant's true peak friction the friction-aware ESC believes the road is.

ESC-v0 FMVSS 126 with ``friction_info="estimated"`` on population plants of the TUNING seeds
(never report seeds), production sensors: at every control step where the ESC uses a valid
estimate (not its fallback) it records the friction it believes (the estimate raised by
``tirenet.control.esc.MU_SIGMA_K`` of its sigma where ``MU_RAISE_FROM`` lets it) and the
estimate itself, against the plant's true peak (the told friction of the same run in
``friction_info="oracle"`` mode, read only here, for scoring). Prints, per surface: the largest
ratio per run (median, worst over runs), the runs above 1.0 and 1.1, the share of valid steps
above the truth (median over runs), and, pooled over every valid step of every run, the shares
of the believed friction, the estimate and the estimate less two of its sigmas above the
truth. ``by_estimate``: the same shares of the estimate and of the believed friction
per bin of the estimate's value (:data:`BIN_EDGES`), per surface.

    python benchmarks/esc_raise_vs_truth.py packed_snow dry_asphalt --seeds 0-19
"""

from __future__ import annotations

import argparse

import numpy as np

from tirenet.bench.envs import make_env
from tirenet.bench.esc_eval import plant_of
from tirenet.control.esc import make_controller
from tirenet.seeds import TUNING_SEEDS


class _Recorder:
    """The controller, recording (believed, estimate) at every step that uses a valid estimate."""

    def __init__(self, ctl):
        self.ctl, self.used = ctl, []

    def __getattr__(self, k):
        return getattr(self.ctl, k)

    def reset(self, *a, **k):
        return self.ctl.reset(*a, **k)

    def __call__(self, m, dt):
        out = self.ctl(m, dt)
        if not self.ctl.used_fallback and m.mu_valid:
            self.used.append((self.ctl.last_mu, m.mu, m.mu_std))
        return out


BIN_EDGES = (0.0, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 9.9)
"""Bins of the valid estimate's value [-] for the shares above the truth (by_estimate)."""


def surface_stats(surface: str, seeds, amplitude_factors=(3.0, 5.0), lobes=("left", "right")) -> dict:
    runs, steps = [], []
    for seed in seeds:
        plant = plant_of(seed, "population")
        for lobe in lobes:
            for af in amplitude_factors:
                kw = dict(surface=surface, amplitude_factor=af, first_lobe=lobe, plant=plant,
                          sensors="production")
                oracle = make_env("ESC", friction_info="oracle", **kw)
                oracle.reset(seed=seed)
                mu_true = float(oracle.measurements().mu)
                env = make_env("ESC", friction_info="estimated", **kw)
                rec = _Recorder(make_controller("aware", env.reference, p_max_pa=env.p_max,
                                                rolling_radius_m=env.nominal_rolling_radius_m))
                env.run_controller(rec, seed=seed)
                raw = np.array(rec.used, float).reshape(-1, 3)
                u = raw / mu_true
                steps += [(e, b > mu_true, e > mu_true) for b, e, _ in raw]
                runs.append((u[:, 0].max(), u[:, 1].max(), np.mean(u[:, 0] > 1), np.mean(u[:, 1] > 1),
                             len(u), np.sum(u[:, 0] > 1), np.sum(u[:, 1] > 1),
                             np.sum(u[:, 1] - 2.0 * u[:, 2] > 1))
                            if len(u) else (np.nan,) * 4 + (0,) * 4)
    r = np.array(runs, float)
    st = np.array(steps, float).reshape(-1, 3)
    bins = {}
    for lo, hi in zip(BIN_EDGES[:-1], BIN_EDGES[1:]):
        sel = (st[:, 0] >= lo) & (st[:, 0] < hi)
        if sel.any():
            bins[f"{lo:.1f}-{hi:.1f}"] = {"steps": int(sel.sum()), "estimate_above": round(float(st[sel, 2].mean()), 3),
                                          "believed_above": round(float(st[sel, 1].mean()), 3)}
    return {"by_estimate": bins, "runs": len(runs), "with_valid": int(np.isfinite(r[:, 0]).sum()),
            "believed_max_median": float(np.nanmedian(r[:, 0])), "believed_max_worst": float(np.nanmax(r[:, 0])),
            "believed_runs_above_1": int(np.nansum(r[:, 0] > 1.0)),
            "believed_runs_above_1_1": int(np.nansum(r[:, 0] > 1.1)),
            "estimate_max_median": float(np.nanmedian(r[:, 1])), "estimate_max_worst": float(np.nanmax(r[:, 1])),
            "believed_share_above": float(np.nanmedian(r[:, 2])),
            "estimate_share_above": float(np.nanmedian(r[:, 3])),
            "valid_steps": int(r[:, 4].sum()),
            "pooled_believed_above": float(r[:, 5].sum() / max(r[:, 4].sum(), 1)),
            "pooled_estimate_above": float(r[:, 6].sum() / max(r[:, 4].sum(), 1)),
            "pooled_estimate_less_2_sigma_above": float(r[:, 7].sum() / max(r[:, 4].sum(), 1))}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("surfaces", nargs="+", help="catalogue surfaces, e.g. packed_snow dry_asphalt")
    p.add_argument("--seeds", default="0-19", help="tuning seeds, a range lo-hi (default 0-19)")
    a = p.parse_args(argv)
    lo, hi = (int(x) for x in a.seeds.split("-"))
    seeds = range(lo, hi + 1)
    if not set(seeds) <= set(TUNING_SEEDS):
        raise SystemExit("design studies run on tuning seeds only (tirenet.seeds.TUNING_SEEDS)")
    for s in a.surfaces:
        print(s, surface_stats(s, seeds))


if __name__ == "__main__":
    main()
