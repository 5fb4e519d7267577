"""The report of a sweep table: one figure per metric over the axes.

``tirenet reproduce --from-sweep TABLE.parquet`` draws the report from the rows that
``tirenet sweep eval`` wrote instead of running the benches again. The axes of a table are
the columns its bench declares (:data:`tirenet.sweep.cells.BENCHES`); the ``seed`` axis is
the replicate: every other combination of axis values is summarised over its seeds
(:func:`tirenet.bench.stats.summarize`: median and bootstrap 90 % interval of the median;
the smallest and largest seed beside them). A metric is every other column with numbers
(``runtime_s``, ``attempts`` and the bookkeeping columns excepted); a true/false metric is
shown as the share of seeds where it is true.

In each figure the x axis is the first axis with more than one value (the bench's axis
order, the seed left out), one bar series per combination of the other varying axes;
a bar is the median, its error bar the 90 % interval, the dots the single seeds. Figures are
saved through :func:`tirenet.bench.figures.save_figure`, so the report's figure checks
(text outside the canvas, overlapping tick labels) apply to them. Failed cells are counted
and listed, never plotted; non-finite values (an ABS stop that never ended: ratio ``inf``)
are left out of the median and counted.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tirenet.errors import InputError

__all__ = ["check_sweep_table", "sweep_metrics", "sweep_groups", "sweep_report", "META_COLUMNS"]

META_COLUMNS = ("cell_id", "bench", "status", "error", "attempts", "checkpoint_sha256", "code_version",
                "tirenet_version", "runtime_s", "node", "finished_utc")
"""Bookkeeping columns of a sweep table (never a metric)."""


def check_sweep_table(path: str | Path) -> list[dict[str, Any]]:
    """The rows of the sweep table ``path`` (its journal included); an
    :class:`~tirenet.errors.InputError` naming it when it is missing, unreadable or empty."""
    from tirenet.sweep.table import read_table_rows

    p = Path(path)
    if not p.is_file():
        raise InputError(f"--from-sweep {str(p)!r}: no such file (a table of 'tirenet sweep eval')")
    try:
        rows = read_table_rows(p)
    except Exception as exc:  # pyarrow's errors are many; the message names the file
        raise InputError(f"--from-sweep {str(p)!r}: not a readable sweep table ({exc})") from exc
    if not rows or any("cell_id" not in r or "bench" not in r for r in rows):
        raise InputError(f"--from-sweep {str(p)!r}: no sweep rows (cell_id, bench) in it")
    return rows


def _axes(bench: str, rows: list[dict[str, Any]]) -> list[str]:
    from tirenet.sweep.cells import BENCHES

    declared = list(BENCHES[bench].axes) if bench in BENCHES else []
    return [a for a in declared if any(a in r for r in rows)]


def _is_number(v: Any) -> bool:
    return isinstance(v, bool | int | float) and v is not None


def sweep_metrics(rows: list[dict[str, Any]], axes: Sequence[str]) -> list[str]:
    """The metric columns of ``rows``: numeric (or true/false) in every ok row that has them,
    not an axis, not bookkeeping; in column order."""
    ok = [r for r in rows if r.get("status") == "ok"]
    cols = list(dict.fromkeys(k for r in ok for k in r))
    out = []
    for c in cols:
        if c in axes or c in META_COLUMNS:
            continue
        vals = [r.get(c) for r in ok if r.get(c) is not None]
        if vals and all(_is_number(v) for v in vals):
            out.append(c)
    return out


def sweep_groups(rows: list[dict[str, Any]], axes: Sequence[str]
                 ) -> tuple[str | None, list[str], dict[tuple[Any, str], list[dict[str, Any]]]]:
    """Group the ok rows for plotting.

    Returns
    -------
    x_axis : str or None
        The first varying axis other than ``seed`` (None: every cell has the same values).
    series_axes : list of str
        The other varying axes (``seed`` left out).
    groups : dict
        ``(x value, series label) -> rows`` (over the seeds), in the order of the table.
    """
    ok = [r for r in rows if r.get("status") == "ok"]
    varying = [a for a in axes if a != "seed" and len({repr(r.get(a)) for r in ok}) > 1]
    x_axis = varying[0] if varying else None
    series_axes = varying[1:]
    groups: dict[tuple[Any, str], list[dict[str, Any]]] = {}
    for r in ok:
        x = r.get(x_axis) if x_axis else "all cells"
        label = ", ".join(f"{a} {r.get(a)}" for a in series_axes) or "all"
        groups.setdefault((x, label), []).append(r)
    return x_axis, series_axes, groups


def _stat(vals: list[Any]) -> dict[str, Any]:
    """Median, 90 % interval, min, max of the finite values; the share for true/false ones."""
    from tirenet.bench.stats import summarize

    if vals and all(isinstance(v, bool) for v in vals):
        share = sum(vals) / len(vals)
        return {"kind": "share", "median": share, "n": len(vals), "n_finite": len(vals),
                "values": [float(v) for v in vals]}
    x = [float(v) for v in vals]
    fin = [v for v in x if math.isfinite(v)]
    if not fin:
        return {"kind": "number", "median": math.nan, "n": len(x), "n_finite": 0, "values": []}
    s = summarize(fin, worse="high")
    return {"kind": "number", "median": s["median"], "ci_lo": s["ci_lo"], "ci_hi": s["ci_hi"],
            "min": min(fin), "max": max(fin), "n": len(x), "n_finite": len(fin), "values": fin}


def _cell(st: dict[str, Any]) -> str:
    if st["kind"] == "share":
        return f"{100 * st['median']:.0f} % of {st['n']}"
    if not st["n_finite"]:
        return f"none finite (0/{st['n']})"
    n = f"{st['n']}" if st["n_finite"] == st["n"] else f"{st['n_finite']} finite of {st['n']}"
    return f"{st['median']:.4g} [{st['ci_lo']:.4g}, {st['ci_hi']:.4g}] ({st['min']:.4g}..{st['max']:.4g}, n {n})"


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "metric"


def _plot_metric(metric: str, x_axis: str | None, groups: dict[tuple[Any, str], dict[str, Any]],
                 xs: list[Any], labels: list[str], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from tirenet.bench.figures import readable, save_figure, widen_for_xticklabels

    fig, ax = plt.subplots(figsize=(max(7.0, 1.2 * len(xs) * max(1, len(labels)) ** 0.5 + 4.0), 4.6))
    w = 0.8 / max(len(labels), 1)
    pos = np.arange(len(xs))
    share = False
    for j, lab in enumerate(labels):
        med, lo, hi = [], [], []
        for k, x in enumerate(xs):
            st = groups.get((x, lab))
            if st is None:
                med.append(np.nan)
                lo.append(0.0)
                hi.append(0.0)
                continue
            share = share or st["kind"] == "share"
            m = st["median"]
            med.append(m)
            lo.append(max(0.0, m - st.get("ci_lo", m)) if math.isfinite(m) else 0.0)
            hi.append(max(0.0, st.get("ci_hi", m) - m) if math.isfinite(m) else 0.0)
            if st["kind"] == "number" and st["values"]:
                ax.plot(np.full(len(st["values"]), pos[k] + j * w), st["values"], ".", color="k", ms=2.5,
                        alpha=0.6, zorder=3, label="single seeds" if (j == 0 and k == 0) else None)
        ax.bar(pos + j * w, med, w, yerr=[lo, hi], capsize=2, color=f"C{j % 10}", label=lab)
    ax.set_xticks(pos + 0.4 - w / 2)
    ax.set_xticklabels([readable(str(x)).replace(" -> ", "\n-> ") for x in xs], fontsize=7)
    ax.set_xlabel(x_axis or "")
    ax.set_ylabel(f"{metric}" + (" (share of seeds)" if share else ""))
    ax.set_title(f"{metric}: median over seeds, 90 % interval", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    widen_for_xticklabels(fig, ax, dpi=110)
    return save_figure(fig, path, dpi=110)


def sweep_report(path: str | Path, out: str | Path) -> str:
    """Figures (``sweep_<metric>.png``) and tables of the sweep table ``path`` into ``out``;
    returns the section's Markdown (links relative to ``out``).

    Parameters
    ----------
    path : path
        A Parquet table of ``tirenet sweep eval``.
    out : path
        Folder of the figures (created).
    """
    rows = check_sweep_table(path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md = [f"## Sweep table `{Path(path).name}`", ""]
    for bench in dict.fromkeys(str(r["bench"]) for r in rows):
        md += _bench_part(bench, [r for r in rows if r["bench"] == bench], out, Path(path).name)
    return "\n".join(md)


def _bench_part(bench: str, rows: list[dict[str, Any]], out: Path, table: str) -> list[str]:
    axes = _axes(bench, rows)
    ok = [r for r in rows if r.get("status") == "ok"]
    failed = [r for r in rows if r.get("status") != "ok"]
    versions = sorted({str(r.get("code_version")) for r in rows})
    seeds = sorted({int(r["seed"]) for r in ok if r.get("seed") is not None})
    values = {a: list(dict.fromkeys(r.get(a) for r in rows)) for a in axes}
    md = [f"### Bench `{bench}`: {len(rows)} cells, {len(ok)} ok, {len(failed)} failed", "",
          f"From the table `{table}` (`tirenet sweep eval`), not rerun; code version "
          f"{', '.join(f'`{v}`' for v in versions)}. Axes: "
          + "; ".join(f"**{a}** {', '.join(map(str, v[:8]))}{' ...' if len(v) > 8 else ''} ({len(v)})"
                      for a, v in values.items())
          + f". Each value below is over the {len(seeds)} seed(s) of its cell: median [bootstrap 90 % "
          "interval of the median] (smallest..largest seed, n); true/false metrics as the share of seeds.",
          ""]
    if failed:
        md += ["Failed cells (not plotted):", ""]
        md += [f"- {', '.join(f'{a} {r.get(a)}' for a in axes)}: {str(r.get('error') or '')[:160]}"
               for r in failed[:10]]
        if len(failed) > 10:
            md.append(f"- ... and {len(failed) - 10} more")
        md.append("")
    if not ok:
        return md + ["No ok cells: nothing to plot.", ""]
    x_axis, series_axes, groups = sweep_groups(rows, axes)
    xs = list(dict.fromkeys(x for x, _ in groups))
    labels = list(dict.fromkeys(lab for _, lab in groups))
    for metric in sweep_metrics(rows, axes):
        stats = {k: _stat([r[metric] for r in g if r.get(metric) is not None]) for k, g in groups.items()}
        stats = {k: v for k, v in stats.items() if v["n"]}
        if not stats:
            continue
        png = _plot_metric(metric, x_axis, stats, xs, labels, out / f"sweep_{bench}_{_slug(metric)}.png")
        md += [f"#### {metric}", "",
               f"| {x_axis or 'cells'} | " + " | ".join(labels) + " |",
               "|---|" + "---|" * len(labels)]
        for x in xs:
            md.append(f"| {x} | " + " | ".join(_cell(stats[(x, lab)]) if (x, lab) in stats else ""
                                               for lab in labels) + " |")
        md += ["", f"![{metric}]({png.name})", ""]
    if series_axes:
        md += [f"Series: one per combination of {', '.join(series_axes)}.", ""]
    return md
