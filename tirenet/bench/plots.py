"""Figures of the Table 3 benchmark (matplotlib, Agg backend, PNG files).

Both go through :func:`tirenet.bench.figures.save_figure` (layout check: no text outside
the canvas, no overlapping tick labels).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from tirenet.bench.figures import save_figure  # noqa: E402

from tirenet.bench.table3 import Table3Config, make_sweep  # noqa: E402
from tirenet.estimation import fit_brush  # noqa: E402
from tirenet.tire import brush  # noqa: E402
from tirenet.tire.magic_formula import MagicFormula  # noqa: E402
from tirenet.tire.surfaces import get_surface  # noqa: E402

__all__ = ["plot_fits", "plot_convergence"]

_SIG_LABEL = {"fx": ("slip ratio [-]", "Fx [N]"), "fy": ("slip angle [deg]", "Fy [N]"),
              "mz": ("slip angle [deg]", "Mz [N m]")}

_SIGNALS: tuple[Literal["fx", "fy", "mz"], ...] = ("fx", "fy", "mz")


def plot_fits(cfg: Table3Config, path: Path, seed: int = 0) -> Path:
    """Figure-4-style plot: noisy MF data and the batch brush fit, per signal and friction level."""
    mf = MagicFormula.from_tir(cfg.tir_path)
    fz = float(cfg.fz_n or mf.fnomin_n)
    a_geom = mf.contact_half_length(fz)
    a = float(a_geom) if a_geom is not None else 3.0 * float(mf.pneumatic_trail(1e-4, fz))
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for row, surf in enumerate((cfg.high_surface, cfg.low_surface)):
        scale = get_surface(surf).mf_mu_scale
        for col, sig in enumerate(_SIGNALS):
            ax = axes[row, col]
            d = make_sweep(mf, sig, scale, fz, np.random.default_rng(seed), cfg)
            r = fit_brush(sig, d.slip, d.measured, fz, a=a if sig == "mz" else None,
                          weights=(d.slip / np.max(np.abs(d.slip))) ** 2)
            x = d.slip if sig == "fx" else np.degrees(d.slip)
            if sig == "fx":
                model = brush.fx(d.slip, fz, r.stiffness, r.mu)
            elif sig == "fy":
                model = brush.fy(d.slip, fz, r.stiffness, r.mu)
            else:
                model = brush.mz(d.slip, fz, r.stiffness, r.mu, a)
            ax.plot(x, d.measured, ".", ms=2, color="0.6", label="MF data + noise")
            ax.plot(x, d.clean, "-", color="k", lw=1, label="Magic Formula")
            ax.plot(x, model, "--", color="C3", lw=1.5,
                    label=f"brush fit: mu={r.mu:.2f} (true {d.mu_true:.2f})")
            ax.set_xlabel(_SIG_LABEL[sig][0])
            ax.set_ylabel(_SIG_LABEL[sig][1])
            ax.set_title(f"{sig}, {get_surface(surf).label}")
            ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
    fig.suptitle(f"Brush fits (weighted LM, whole sweep) to {Path(cfg.tir_path).name} at Fz = {fz:.0f} N")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


_STYLES = (("-", 2.6), ("--", 1.8), (":", 1.8), ("-.", 1.4), ((0, (5, 1, 1, 1)), 1.2),
           ((0, (1, 1)), 1.0))
"""Line style and width per method: identical traces (a method and its origin-line variant
often agree) stay visible, the wide solid line under the narrower dashed one."""


def plot_convergence(result: dict, path: Path) -> Path:
    """Figures-6-8-style plot: real-time estimate / true friction against utilisation (seed 0).

    One column per signal, one row per friction level; the legend of a column sits below
    its bottom panel (it would cover the traces inside), each method with its own line
    style so that methods with the same trace do not hide each other.
    """
    band = result["config"]["band"]
    fig, axes = plt.subplots(2, 3, figsize=(14, 9.5), sharey=True)
    for col, sig in enumerate(("fx", "fy", "mz")):
        for row, lvl in enumerate(("high", "low")):
            ax = axes[row, col]
            ax.axhspan(1 - band, 1 + band, color="C2", alpha=0.15, label=f"+/-{band:.0%} band")
            paper = result["paper"][sig][row]
            ax.axvline(paper, color="k", ls=":", lw=1, label="the paper's utilisation (this panel's level)")
            for k, r in enumerate(x for x in result["results"] if x["signal"] == sig and x["level"] == lvl):
                u = 100 * np.maximum.accumulate(np.asarray(r["trace_util"]))
                ls, lw = _STYLES[k % len(_STYLES)]
                ax.plot(u, np.asarray(r["trace_mu"]) / r["mu_true"], lw=lw, ls=ls, color=f"C{k}",
                        label=r["method"], zorder=3 + k)
            ax.set_ylim(0.4, 1.6)
            ax.set_xlim(0, 101)
            ax.set_title(f"{sig}, {lvl} friction")
            ax.set_xlabel("utilisation reached so far [%]")
            ax.set_ylabel("estimated / true peak friction [-]")
            ax.grid(alpha=0.3)
        axes[1, col].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=1,
                            frameon=False)
    fig.suptitle(f"Real-time estimates on {Path(result['tire']['path']).name} (seed 0)")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
