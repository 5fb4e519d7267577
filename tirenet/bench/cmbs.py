"""Collision-mitigation braking: knowing the friction against assuming it (``tirenet eval cmbs``).

The paper's scenario (section 8): host and lead at 27.8 m/s, 50 m apart, the
lead brakes at its friction limit, the host's driver is unaware; on mu = 0.25
a CMBS that assumes mu = 0.8 hit the lead at 14.5 m/s, one that knew mu at
9.5 m/s (a 34 % reduction). Here the same scenario runs in
``tirenet/CMBS-v0`` with tirenet's CMBS logic (:mod:`tirenet.control.cmbs`)
on the paper's mu and on catalogue surfaces, with friction information
``none`` (assumed 0.8), ``oracle`` and ``estimated`` (the host's intelligent
tire: the shipped CNN and the fusion on the simulated inner-liner signal of the
cruise before the event; see :class:`envs.cmbs.CMBSEnv`).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from tirenet.bench.envs import make_env  # noqa: E402
from tirenet.bench.results import Progress, ticks  # noqa: E402
from tirenet.control.cmbs import CMBSController  # noqa: E402
from tirenet.friction_info import FRICTION_MODES  # noqa: E402

__all__ = ["PAPER_CMBS", "run_cmbs_eval", "format_cmbs", "plot_cmbs"]

PAPER_CMBS = {"mu_road": 0.25, "assumed_v_rel_mps": 14.5, "known_v_rel_mps": 9.5}
"""The paper's figures (section 8): impact relative speeds on mu = 0.25."""

SCENARIOS = (("paper mu = 0.25", {"mu_road": PAPER_CMBS["mu_road"]}),
             ("dry_asphalt", {"surface": "dry_asphalt"}),
             ("wet_asphalt", {"surface": "wet_asphalt"}),
             ("packed_snow", {"surface": "packed_snow"}),
             ("ice", {"surface": "ice"}))


def run_cmbs_eval(seed: int = 0, classifier: str | Path | None = None,
                  progress: Progress | None = None) -> dict:
    """Every scenario x friction mode; returns a JSON-ready dict (traces for the paper case).

    ``progress``: wraps an iterable over the runs (``tqdm``), advanced as each one finishes.

    ``classifier``: the surface-CNN checkpoint folder of the "estimated" mode (default:
    CMBS-v0's, :data:`tirenet.checkpoint.DEFAULT_SURFACE_CNN`).
    """
    rows = []
    traces = {}
    tick = ticks(progress, len(SCENARIOS) * len(FRICTION_MODES))
    for name, cfg in SCENARIOS:
        for mode in FRICTION_MODES:
            extra = {"classifier": str(classifier)} if classifier and mode == "estimated" else {}
            env = make_env("CMBS", config={**cfg, "friction_info": mode, **extra})
            info = env.run_controller(CMBSController(), seed=seed)
            trace = info.pop("trace")
            if name.startswith("paper"):
                traces[mode] = trace
            rows.append({"scenario": name, "friction_info": mode, **info})
            tick()
    paper = {r["friction_info"]: r for r in rows if r["scenario"].startswith("paper")}
    v_none = paper["none"]["v_rel_impact_mps"] or 0.0
    v_or = paper["oracle"]["v_rel_impact_mps"] or 0.0
    reduction = 1.0 - v_or / v_none if v_none > 0 else None
    v_est = paper["estimated"]["v_rel_impact_mps"] or 0.0
    reduction_est = 1.0 - v_est / v_none if v_none > 0 else None
    return {
        "rows": rows,
        "paper": PAPER_CMBS,
        "paper_reduction": 1.0 - PAPER_CMBS["known_v_rel_mps"] / PAPER_CMBS["assumed_v_rel_mps"],
        "reduction": reduction,
        "reduction_estimated": reduction_est,
        "traces": traces,
        "classifier": str(classifier) if classifier else None,
    }


def format_cmbs(res: dict) -> str:
    """Markdown table of :func:`run_cmbs_eval`."""
    def mu_txt(r):
        a, b = r.get("mu_given_start", r["mu_given"]), r["mu_given"]
        return f"{b:.2f}" if abs(a - b) < 0.005 else f"{a:.2f} -> {b:.2f}"

    lines = ["| scenario | mu road | friction info (mu given: start -> end) | surface estimated | collision | "
             "impact rel. speed | impact time | min gap |",
             "|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        v = "-" if r["v_rel_impact_mps"] is None else f"{r['v_rel_impact_mps']:.1f} m/s"
        t = "-" if r["t_impact_s"] is None else f"{r['t_impact_s']:.2f} s"
        lines.append(f"| {r['scenario']} | {r['mu_road']:.2f} | {r['friction_info']} ({mu_txt(r)}) | "
                     f"{r.get('surface_estimated') or '-'} | "
                     f"{'yes' if r['collision'] else 'no'} | {v} | {t} | {r['min_gap_m']:.1f} m |")
    def said(red):
        if red is None:
            return "n/a"
        return "collision avoided" if red >= 1.0 else f"{100 * red:.0f} %"

    lines.append("")
    lines.append(
        f"Paper scenario: impact speed reduction by knowing mu: {said(res['reduction'])}; "
        f"with the intelligent tire's estimate: {said(res.get('reduction_estimated'))} "
        f"(paper: {PAPER_CMBS['assumed_v_rel_mps']} -> {PAPER_CMBS['known_v_rel_mps']} m/s, "
        f"{100 * res['paper_reduction']:.0f} %)."
    )
    if res.get("classifier"):
        lines.append(f"Estimated friction from the surface classifier `{res['classifier']}`.")
    return "\n".join(lines)


def plot_cmbs(res: dict, path: Path) -> Path:
    """Gap and speeds before impact in the paper scenario, assumed vs known mu."""
    from tirenet.bench.figures import save_figure

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    labels = {"none": "assumed mu = 0.8", "oracle": "known mu", "estimated": "estimated mu (intelligent tire)"}
    for mode, color in (("none", "C3"), ("oracle", "C0"), ("estimated", "C2")):
        if mode not in res["traces"]:
            continue
        tr = res["traces"][mode]
        label = labels[mode]
        axes[0].plot(tr["t_s"], tr["gap_m"], color=color, label=label)
        axes[1].plot(tr["t_s"], tr["host_speed_mps"], color=color, label=f"host, {label}")
        if mode == "none":
            axes[1].plot(tr["t_s"], tr["lead_speed_mps"], color="k", ls="--", label="lead")
    axes[0].axhline(0, color="k", lw=0.8)
    axes[0].set(xlabel="time [s]", ylabel="gap to the lead car [m]",
                title="gap to the lead (road mu = 0.25)")
    axes[1].set(xlabel="time [s]", ylabel="speed [m/s]", title="host and lead speeds")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
