"""The report (``tirenet reproduce``): per-section folders, failures recorded, links, figure checks."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from tirenet import report  # noqa: E402
from tirenet.bench.figures import (FigureLayoutWarning, collect_figure_problems,  # noqa: E402
                                   figure_problems, readable, save_figure)

_IMG = re.compile(r"!\[[^\]]*\]\(([^)\s]+)\)")


# --- figure check ------------------------------------------------------------------------

def test_figure_check_passes_a_clean_figure():
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1], [0, 1], label="a line")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="clean")
    ax.legend()
    fig.tight_layout()
    assert figure_problems(fig) == []
    plt.close(fig)


def test_figure_check_finds_text_outside_the_canvas():
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("an x label that the missing layout cuts off [m]")
    fig.subplots_adjust(bottom=0.0)          # the axes reach the bottom edge: labels fall off
    problems = figure_problems(fig)
    assert any("outside the canvas" in p and "x label" in p for p in problems)
    plt.close(fig)


def test_figure_check_finds_overlapping_tick_labels_but_not_undrawn_ones():
    fig, ax = plt.subplots(figsize=(3, 3))
    ax.plot(np.linspace(-0.15, 0, 5), np.arange(5))
    ax.set_xticks(np.linspace(-0.15, 0, 16))
    fig.tight_layout()
    assert any("overlap" in p for p in figure_problems(fig))
    plt.close(fig)
    # matplotlib keeps tick labels outside the view interval that it does not draw; they
    # must not count (default ticks of a plain line plot include such ones)
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1], [0, 1])
    fig.tight_layout()
    assert figure_problems(fig) == []
    plt.close(fig)
    # axes from (0, 0): the x and y labels "0.0" meet at the corner; different axes, fine
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1], [0, 1])
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    fig.tight_layout()
    assert figure_problems(fig) == []
    plt.close(fig)


@pytest.mark.parametrize("gap_px, flagged", [(1.5, True), (8.0, False)])
def test_figure_check_wants_a_gap_between_tick_labels_of_one_axis(gap_px, flagged):
    """Two x labels that do not overlap but nearly touch read as one: flagged under 4 px."""
    fig, ax = plt.subplots(figsize=(4, 3), dpi=100)
    ax.set_xlim(0, 1)
    ax.set_xticks([0.3, 0.7])
    ax.set_xticklabels(["a long left label", "a long right label"])
    ax.set_yticks([])
    fig.tight_layout()
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    a, b = (t.get_window_extent(r) for t in ax.get_xticklabels())
    # move the ticks so that the labels' boxes are gap_px apart
    width_data = (ax.transData.inverted().transform((a.x1, 0))[0]
                  - ax.transData.inverted().transform((a.x0, 0))[0])
    px = ax.transData.inverted().transform((1, 0))[0] - ax.transData.inverted().transform((0, 0))[0]
    wb = (b.x1 - b.x0) * px
    c = 0.3 + width_data / 2 + gap_px * px + wb / 2
    ax.set_xticks([0.3, c])
    ax.set_xticklabels(["a long left label", "a long right label"])
    problems = figure_problems(fig)
    assert any("closer than" in p or "overlap" in p for p in problems) == flagged, problems
    plt.close(fig)


def test_save_figure_collects_problems_in_a_block_and_warns_outside(tmp_path):
    def bad():
        fig, ax = plt.subplots(figsize=(2, 2))
        ax.set_xticks(np.linspace(0, 1, 30))
        return fig

    with collect_figure_problems() as found:
        p = save_figure(bad(), tmp_path / "bad.png")
    assert p.is_file() and found and all(x.startswith("bad.png: ") for x in found)
    with pytest.warns(FigureLayoutWarning):
        save_figure(bad(), tmp_path / "bad2.png")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig, ax = plt.subplots(figsize=(4, 3))
        ax.plot([0, 1])
        fig.tight_layout()
        save_figure(fig, tmp_path / "good.png")


def test_readable_names():
    assert readable("friction_aware/none") == "friction-aware ABS, mu assumed 0.8"
    assert readable("dry_asphalt->packed_snow") == "dry asphalt -> packed snow"
    assert readable("learned_aware@esc_ppo_aware_s0") == "learned ESC, friction-aware (esc_ppo_aware_s0)"
    assert "_" not in readable("some_new_thing")


# --- report machinery (fake sections, no physics) ----------------------------------------

def _figure_section(out: Path, quick: bool) -> str:
    """Writes ``fig.png`` (the same name as the other fake section) and links it."""
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1], [0, 1] if out.name == "one" else [1, 0])
    ax.set(xlabel="x [m]", ylabel="y [m]")
    fig.tight_layout()
    save_figure(fig, out / "fig.png")
    return f"## {out.name}\n\n![a figure](fig.png)\n"


def test_sections_write_into_their_own_folders_and_a_failure_stands_alone(tmp_path, monkeypatch):
    seen_after_first: list[str] = []

    def boom(out: Path, quick: bool) -> str:
        seen_after_first.append((out.parent / "README.md").read_text())
        raise RuntimeError("simulated failure\nsecond line")

    monkeypatch.setattr(report, "SECTIONS", {"one": _figure_section, "boom": boom, "two": _figure_section})
    res = report.reproduce(tmp_path, quick=True)
    text = res.path.read_text()
    # the index was rewritten after the first section, before the second ran
    assert "## one" in seen_after_first[0] and "| [boom](#boom) | running |" in seen_after_first[0]
    # the failing section: one paragraph with its error, the traceback in a linked file
    assert res.failed == {"boom": "failed (RuntimeError: simulated failure)"} and not res.ok
    assert "RuntimeError: simulated failure`" in text and "[error.txt](boom/error.txt)" in text
    assert "Traceback" in (tmp_path / "boom" / "error.txt").read_text()
    # the sections after it still ran; same file names in different folders, both kept
    assert "## two" in text and "| [two](#two) | done |" in text
    a, b = (tmp_path / "one" / "fig.png").read_bytes(), (tmp_path / "two" / "fig.png").read_bytes()
    assert a != b
    assert "![a figure](one/fig.png)" in text and "![a figure](two/fig.png)" in text
    assert report.check_links(tmp_path) == []
    assert "load average" in text and "CPUs" in text


def test_figure_problems_fail_the_section_but_keep_its_text(tmp_path, monkeypatch):
    def crowded(out: Path, quick: bool) -> str:
        fig, ax = plt.subplots(figsize=(2, 2))
        ax.set_xticks(np.linspace(0, 1, 30))
        save_figure(fig, out / "crowded.png")
        return "## crowded\n\nits table\n\n![crowded](crowded.png)\n"

    monkeypatch.setattr(report, "SECTIONS", {"crowded": crowded})
    res = report.reproduce(tmp_path, quick=True)
    text = res.path.read_text()
    assert res.failed == {"crowded": "figure check failed"}
    assert "its table" in text and "**Figure check failed**" in text and "crowded.png: tick labels" in text


def test_cli_exit_status_says_a_section_failed(tmp_path, monkeypatch, capsys):
    from tirenet.cli import main

    def boom(out: Path, quick: bool) -> str:
        raise ValueError("no")

    monkeypatch.setattr(report, "SECTIONS", {"speed": _figure_section, "boom": boom})
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 1
    assert "report section boom: failed" in capsys.readouterr().err
    assert main(["reproduce", "--quick", "--only", "speed", "--out", str(tmp_path / "b")]) == 0


def test_link_check_finds_broken_links(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.png").write_bytes(b"x")
    (tmp_path / "README.md").write_text("![ok](sub/a.png) [ok](sub/a.png#x) [web](https://x.org/y) "
                                        "[anchor](#top) ![gone](sub/b.png) [gone too](c.json)\n")
    assert report.check_links(tmp_path) == ["README.md: sub/b.png", "README.md: c.json"]


# --- a real quick report of cheap sections -------------------------------------------------

def _check_written_report(out: Path) -> None:
    text = (out / "README.md").read_text()
    assert report.check_links(out) == []
    linked = {(out / m).resolve() for m in _IMG.findall(text)}
    for md in out.rglob("*.md"):
        linked |= {(md.parent / m).resolve() for m in _IMG.findall(md.read_text())}
    written = {p.resolve() for p in out.rglob("*.png")}
    assert written and written <= linked, f"figures written but not linked: {sorted(written - linked)}"
    assert "(k/r)" not in text


def test_quick_report_of_cheap_sections_has_no_broken_link(tmp_path):
    res = report.reproduce(tmp_path, quick=True, only=["speed", "cmbs", "observers"])
    assert res.ok, res.failed
    _check_written_report(tmp_path)
    text = res.path.read_text()
    assert "Update-time check (a timing, not an estimation result)" in text
    assert "**mu end [-]**" in text and "**min gap**" in text and "**speed-up**" in text


@pytest.mark.slow
def test_full_quick_report_has_no_broken_link_and_no_failed_section(tmp_path):
    res = report.reproduce(tmp_path, quick=True)
    assert res.ok, res.failed
    _check_written_report(tmp_path)


def test_reproduce_checks_the_shared_data_before_anything_runs(tmp_path, monkeypatch, capsys):
    from tirenet.cli import main

    monkeypatch.setenv("TIRENET_SHARED_DATA", str(tmp_path / "nowhere"))
    assert main(["reproduce", "--quick", "--only", "abs", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "TIRENET_SHARED_DATA" in err and "Shared data" in err
    assert not (tmp_path / "r").exists()              # stopped before any section ran
