"""Citations a reader can open: the package's docstrings, comments and printed strings name no project issue
("issue 14") and no private notes ("field notes"), and every ``BENCHMARKS.md, "..."`` they
cite names text that exists there (a heading or a bold lead-in).

Issue trackers and notes are not shipped with the package; a result is cited by the
BENCHMARKS.md section that holds it, a source by its ``docs/references.md`` key.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("tirenet", "envs", "train")
# a project issue ("issue 14", "issues 14 and 15", "issue-14"); "issues #82" of another
# project's tracker, written with its "#", is a link a reader can follow and is allowed
PROJECT_ISSUE = re.compile(r"\b[Ii]ssues?[- ]\d+")
FIELD_NOTES = re.compile(r"field[- _]?notes", re.IGNORECASE)
CITE = re.compile(r'BENCHMARKS\.md,?\s*\(?\s*((?:"[^"]+"\s*(?:,\s*(?:paragraph\s+)?)?)+)')
QUOTED = re.compile(r'"([^"]+)"')


def _files() -> list[Path]:
    out: list[Path] = []
    for pkg in PACKAGES:
        out += sorted(p for p in (ROOT / pkg).rglob("*.py") if "__pycache__" not in p.parts)
    return out


def _texts(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every docstring (module, class, function and attribute strings:
    every bare string statement), every other string constant (``--help`` texts, the report's
    and benches' printed text) and every run of consecutive comment lines of a file."""
    src = path.read_text(encoding="utf-8")
    out: list[tuple[int, str]] = []
    tree = ast.parse(src)
    for node in ast.walk(tree):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            out.append((node.lineno, node.value.value))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):     # --help, report text
            out.append((node.lineno, node.value))
    run: list[str] = []
    start = last = 0
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type != tokenize.COMMENT:
            continue
        line = tok.start[0]
        if run and line != last + 1:
            out.append((start, " ".join(run)))
            run = []
        if not run:
            start = line
        run.append(tok.string.lstrip("#").strip())
        last = line
    if run:
        out.append((start, " ".join(run)))
    return out


def _norm(s: str) -> str:
    return " ".join(s.split())


def _benchmarks_targets() -> list[str]:
    """Headings (outside code blocks) and bold text of BENCHMARKS.md, whitespace-normalised."""
    text = (ROOT / "BENCHMARKS.md").read_text(encoding="utf-8")
    heads: list[str] = []
    fenced = False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and line.startswith("#"):
            heads.append(_norm(line.lstrip("#")))
    bold = [_norm(b) for b in re.findall(r"\*\*(.+?)\*\*", text, flags=re.DOTALL)]
    return heads + bold


def test_no_project_issue_or_field_notes_in_docstrings_and_comments():
    hits = []
    for path in _files():
        for line, text in _texts(path):
            for rx in (PROJECT_ISSUE, FIELD_NOTES):
                for m in rx.finditer(text):
                    hits.append(f"{path.relative_to(ROOT)}:{line}: {m.group(0)!r}")
    assert not hits, "cite what a reader can open (BENCHMARKS.md heading, docs/references.md):\n" + "\n".join(hits)


def test_benchmarks_citations_resolve():
    targets = _benchmarks_targets()
    n = 0
    missing = []
    for path in _files():
        for line, text in _texts(path):
            for m in CITE.finditer(_norm(text)):
                for q in QUOTED.findall(m.group(1)):
                    n += 1
                    q = _norm(q).rstrip(".")
                    if q.endswith("..."):
                        q = q[:-3].rstrip()
                    if not any(q in t for t in targets):
                        missing.append(f"{path.relative_to(ROOT)}:{line}: {q!r}")
    assert n > 20, f"only {n} BENCHMARKS.md citations found: the pattern no longer matches the code's style"
    assert not missing, "BENCHMARKS.md has no heading or bold text containing:\n" + "\n".join(missing)


@pytest.mark.parametrize("text, bad", [("see issue 14", True), ("issues 14 and 15", True),
                                       ("the issue-14 target", True), ("Field notes say", True),
                                       ("scikit-fuzzy issues #82 and #106", False),
                                       ("tissue 3", False)])
def test_the_scan_finds_what_it_should(text, bad):
    assert bool(PROJECT_ISSUE.search(text) or FIELD_NOTES.search(text)) is bad
