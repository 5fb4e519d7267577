"""Saving benchmark figures with an automatic layout check, and readable names for them.

Every figure of the report goes through :func:`save_figure`, which draws the figure and
runs :func:`figure_problems` before writing the PNG:

- no visible text (titles, axis labels, tick labels, legend entries, annotations) may lie,
  even partly, outside the canvas (it would be cut off in the PNG);
- no two drawn tick labels may overlap (crowded or rotated ticks).

A problem does not stop the figure from being written (a reader can look at it); it is
recorded in the innermost :func:`collect_figure_problems` block (the report uses one per
section and marks the section failed) or, outside any block, issued as a
:class:`FigureLayoutWarning`.

:func:`readable` turns the identifiers of the benches (``friction_aware/none``,
``dry_asphalt->packed_snow``) into the words a figure shows.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.text import Text  # noqa: E402

__all__ = ["FigureLayoutWarning", "collect_figure_problems", "figure_problems", "readable",
           "save_figure", "widen_for_xticklabels", "CONTROLLER_NAMES"]


class FigureLayoutWarning(UserWarning):
    """A saved figure has text outside its canvas or overlapping tick labels."""


_COLLECTORS: list[list[str]] = []

_TOL_PX = 0.5
"""Tolerance [px] of both checks (antialiasing, rounding of the extents)."""
_MIN_GAP_PX = 4.0
"""Smallest gap [px] between two tick labels (closer ones read as one label)."""


def _tick_label_groups(fig: Any) -> list[list[Text]]:
    """The tick labels matplotlib actually draws (inside the view interval, visible,
    non-empty), one group per axis side (an axes' bottom x labels, its top ones, left y,
    right y): labels of one group must not touch; the two axes' labels meeting at a
    corner may."""
    groups: list[list[Text]] = []
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison:
            continue
        for axis in (ax.xaxis, ax.yaxis):
            if not axis.get_visible():
                continue
            lo, hi = sorted(axis.get_view_interval())
            span = abs(hi - lo) or 1.0
            side1: list[Text] = []
            side2: list[Text] = []
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                loc = tick.get_loc()
                if loc is None or not (lo - 1e-9 * span <= loc <= hi + 1e-9 * span):
                    continue
                for lab, side in ((tick.label1, side1), (tick.label2, side2)):
                    if lab.get_visible() and lab.get_text().strip():
                        side.append(lab)
            groups += [g for g in (side1, side2) if g]
    return groups


def _tick_labels(fig: Any) -> list[Text]:
    """Every drawn tick label (see :func:`_tick_label_groups`)."""
    return [t for g in _tick_label_groups(fig) for t in g]


def _all_tick_label_objects(fig: Any) -> set[int]:
    ids: set[int] = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                ids.update((id(tick.label1), id(tick.label2)))
    return ids


def _shown(t: Text) -> bool:
    """True when ``t`` is drawn: visible, non-empty, its axes visible, and, for an axis
    label or offset text, its axes' axis lines on (``set_axis_off`` hides them)."""
    if not t.get_visible() or not t.get_text().strip():
        return False
    ax = t.axes
    if ax is None:
        return True
    if not ax.get_visible():
        return False
    axis_texts = {id(a.label) for a in (ax.xaxis, ax.yaxis)} | {
        id(a.offsetText) for a in (ax.xaxis, ax.yaxis)}
    return ax.axison or id(t) not in axis_texts


def figure_problems(fig: Any) -> list[str]:
    """Layout problems of a figure: text outside the canvas, overlapping tick labels.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure, with everything drawn on it (it is drawn here at its own dpi).

    Returns
    -------
    list of str
        One line per problem (empty when the figure is clean), naming the text.
    """
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    problems: list[str] = []
    ticks = _tick_labels(fig)
    tick_ids = _all_tick_label_objects(fig)
    texts = [t for t in fig.findobj(Text) if id(t) not in tick_ids and _shown(t)] + ticks
    for t in texts:
        bb = t.get_window_extent(renderer)
        if (bb.x0 < canvas.x0 - _TOL_PX or bb.y0 < canvas.y0 - _TOL_PX
                or bb.x1 > canvas.x1 + _TOL_PX or bb.y1 > canvas.y1 + _TOL_PX):
            problems.append(f"text {t.get_text()!r} lies outside the canvas "
                            f"(extent x {bb.x0:.0f}..{bb.x1:.0f}, y {bb.y0:.0f}..{bb.y1:.0f} px; "
                            f"canvas {canvas.width:.0f} x {canvas.height:.0f} px)")
    # labels of one axis side must keep a clear gap: closer than _MIN_GAP_PX they read as one
    # label; labels of different axes (x and y at a corner) or axes are compared by overlap
    groups = _tick_label_groups(fig)
    gid = {id(t): k for k, g in enumerate(groups) for t in g}
    boxes = [(t, t.get_window_extent(renderer)) for t in ticks]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            (ta, a), (tb, b) = boxes[i], boxes[j]
            same = gid.get(id(ta)) == gid.get(id(tb))
            pad = _MIN_GAP_PX / 2.0 if same else -_TOL_PX
            if a.padded(pad).overlaps(b.padded(pad)):
                problems.append(f"tick labels {ta.get_text()!r} and {tb.get_text()!r} overlap"
                                + (f" or lie closer than {_MIN_GAP_PX:g} px" if same else ""))
    return problems


def _xtick_crowding(fig: Any, ax: Any) -> float:
    """The largest ratio, over neighbouring bottom x tick labels of ``ax``, of the room they
    need (half widths plus :data:`_MIN_GAP_PX`) to the distance of their centres (> 1:
    they touch or overlap); 0 with fewer than two labels."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    bottom = {id(tick.label1) for tick in ax.xaxis.get_major_ticks() + ax.xaxis.get_minor_ticks()}
    labs = [t for t in _tick_labels(fig) if id(t) in bottom]
    boxes = sorted((t.get_window_extent(renderer) for t in labs), key=lambda b: b.x0 + b.x1)
    worst = 0.0
    for a, b in zip(boxes, boxes[1:]):
        dist = max((b.x0 + b.x1 - a.x0 - a.x1) / 2.0, 1e-9)
        worst = max(worst, ((a.width + b.width) / 2.0 + _MIN_GAP_PX + _TOL_PX) / dist)
    return worst


def widen_for_xticklabels(fig: Any, ax: Any, *, max_width_in: float = 40.0, dpi: int = 120) -> float:
    """Widen ``fig`` (and lay it out again with ``tight_layout``) until the bottom x tick
    labels of ``ax`` keep the gap :func:`figure_problems` asks for.

    For bar charts with one labelled group per case, whose case count differs between a
    quick and a full run: a width fixed per case cannot know how much of the figure the
    legend and the y label take.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure, drawn at ``dpi`` for the check (the dpi :func:`save_figure` will use).
    ax : matplotlib.axes.Axes
        The axes whose x tick labels must not touch.
    max_width_in : float
        Largest width [in]; beyond it the labels are left as they are (the saved figure's
        check then reports them).
    dpi : int
        Resolution of the check [dots per inch].

    Returns
    -------
    float
        The figure's width [in].
    """
    fig.set_dpi(dpi)
    fig.tight_layout()
    for _ in range(8):
        need = _xtick_crowding(fig, ax)
        width = float(fig.get_figwidth())
        if need <= 1.0 or width >= max_width_in:
            break
        fig.set_figwidth(min(max_width_in, width * max(1.05, need)))
        fig.tight_layout()
    return float(fig.get_figwidth())


@contextmanager
def collect_figure_problems() -> Iterator[list[str]]:
    """Collect the problems :func:`save_figure` finds inside the block (instead of warning).

    Yields
    ------
    list of str
        Filled with ``"<file name>: <problem>"`` lines as figures are saved.
    """
    found: list[str] = []
    _COLLECTORS.append(found)
    try:
        yield found
    finally:
        _COLLECTORS.remove(found)


def save_figure(fig: Any, path: str | Path, *, dpi: int = 110) -> Path:
    """Check ``fig`` with :func:`figure_problems`, write it as PNG, close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The finished figure (``tight_layout`` or a constrained layout already applied).
    path : path
        PNG file to write.
    dpi : int
        Resolution of the PNG; the check runs at the same dpi.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    fig.set_dpi(dpi)
    problems = figure_problems(fig)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    lines = [f"{path.name}: {p}" for p in problems]
    if lines:
        if _COLLECTORS:
            _COLLECTORS[-1].extend(lines)
        else:
            for line in lines:
                warnings.warn(line, FigureLayoutWarning, stacklevel=2)
    return path


CONTROLLER_NAMES: dict[str, str] = {
    "bosch": "Bosch-style ABS",
    "friction_aware/none": "friction-aware ABS, mu assumed 0.8",
    "friction_aware/oracle": "friction-aware ABS, true mu",
    "friction_aware/estimated": "friction-aware ABS, estimated mu",
    "locked": "locked wheels (no ABS)",
    "learned_unaware": "learned ABS, friction-unaware",
    "learned_aware": "learned ABS, friction-aware",
    "none": "no ESC",
    "unaware": "ESC, friction-unaware",
    "aware": "ESC, friction-aware (true mu)",
    "aware_estimated": "ESC, friction-aware (estimated mu)",
}
"""Readable names of the controller identifiers of the ABS and ESC benches."""


def readable(name: str) -> str:
    """Readable words for a bench identifier (controller, surface, jump case, checkpoint label).

    Parameters
    ----------
    name : str
        ``"friction_aware/none"``, ``"dry_asphalt"``, ``"dry_asphalt->packed_snow"``,
        ``"learned_aware@esc_ppo_aware_s0"``, ...

    Returns
    -------
    str
        E.g. ``"friction-aware ABS, mu assumed 0.8"``, ``"dry asphalt"``,
        ``"dry asphalt -> packed snow"``, ``"learned ESC, friction-aware (esc_ppo_aware_s0)"``;
        an unknown identifier with its underscores turned into spaces.
    """
    if name in CONTROLLER_NAMES:
        return CONTROLLER_NAMES[name]
    road, sep, speed = name.partition(" @")
    if sep:
        return f"{readable(road)} at {speed} km/h"
    if "->" in name:
        return " -> ".join(readable(p) for p in name.split("->"))
    if name.startswith("learned_aware@"):
        return f"learned ESC, friction-aware ({name.split('@', 1)[1]})"
    return name.replace("_", " ")
