"""Compare two report folders (``tirenet reproduce --out A`` and ``--out B``) for identity.

Used to show that a change which should not change behaviour (a refactor) leaves every
number and figure of the report as it was. Timings and the machine load are left out,
since they differ from run to run:

- JSON files: compared value by value after dropping the timing keys below (``speed.json``
  is timings only and is skipped); floats must be equal bit for bit;
- PNG files: compared pixel by pixel (decoded, so metadata does not count);
- ``README.md``: line by line; the differing lines are printed for a reader to check
  (timing rows differ; the script says which lines contain no timing word).

Usage::

    python benchmarks/compare_reports.py /tmp/report_before /tmp/report_after \
        --root-a /path/to/checkout_before --root-b /path/to/checkout_after

``--root-a/--root-b``: the checkouts the reports were made from (paths of files in the
checkout are written into the JSON; they are compared relative to their root). In
``README.md`` a line that differs only in timing words (section times) or, in a table
row, only in the columns whose header names a timing (``[us]``, ``p99``, ``[ms]``,
``load``, ``real time``) counts as a timing difference.

Exit status 0 when everything but timings is identical, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

TIMING_KEYS = {
    "costs", "cnn_onnx_ms_per_rev", "dsp_cnn_ms", "dsp_cnn_ms_per_rev", "dsp_ms_per_rev",
    "env_steps_per_s", "fit_speedup", "fuzzy_ms", "fuzzy_ms_per_rev", "load_average_1min",
    "median_us", "p99_us", "runtime_s", "sim_x_realtime", "sim_x_realtime_cpu",
    "train_seconds", "train_wall_s", "update", "update_baseline_scipy_fd",
    "update_meets_target", "update_speedup", "update_us", "update_us_median", "update_us_p99",
    "wall_s", "elapsed_s", "seconds",
}
TIMING_SUFFIXES = (" cost", " load")
SKIP_FILES = {"speed.json"}
TIMING_WORDS = re.compile(r"\b(us|ms|µs|load average|real time|x real|per revolution|seconds|"
                          r"runtime|wall|cost|speedup|[0-9.]+ ?s\b)", re.IGNORECASE)


TIMING_CELL = re.compile(r"[0-9.]+ (us|ms|s)|[0-9.]+x( real time.*)?|yes|NO")
TIMING_COLUMN = re.compile(r"\[us\]|\[ms\]|p99|\bload\b|real time|per rev|wall time", re.IGNORECASE)


def _strip(x, root: str | None = None):
    if isinstance(x, dict):
        return {k: _strip(v, root) for k, v in x.items()
                if k not in TIMING_KEYS and not k.endswith(TIMING_SUFFIXES)}
    if isinstance(x, list):
        return [_strip(v, root) for v in x]
    if root and isinstance(x, str) and x.startswith(root):
        return "<root>" + x[len(root):]
    return x


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _timing_only_row(lines: list[str], i: int, u: str, v: str) -> bool:
    """Both lines are rows of one markdown table and differ only in its timing columns."""
    if not (u.startswith("|") and v.startswith("|")):
        return False
    cu, cv = _cells(u), _cells(v)
    if len(cu) != len(cv):
        return False
    j = i
    while j > 0 and lines[j - 1].startswith("|"):
        j -= 1
    header = _cells(lines[j]) if j < i else []
    if len(header) < len(cu):
        header = [""] * len(cu)
    # a header cell may hold a "|" (e.g. "|beta| max"): align the columns from the right
    header = header[len(header) - len(cu):]
    diff = [k for k, (a, b) in enumerate(zip(cu, cv)) if a != b]
    return all(TIMING_COLUMN.search(header[k]) or TIMING_CELL.fullmatch(cu[k]) for k in diff)


def _diff(a, b, path: str, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{path}/{k}: only in {'B' if k not in a else 'A'}")
            else:
                _diff(a[k], b[k], f"{path}/{k}", out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: length {len(a)} != {len(b)}")
        for i, (u, v) in enumerate(zip(a, b)):
            _diff(u, v, f"{path}[{i}]", out)
    elif a != b and not (isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b)):
        out.append(f"{path}: {a!r} != {b!r}")


def compare(a_dir: Path, b_dir: Path, root_a: str | None = None, root_b: str | None = None,
            quiet: bool = False) -> int:
    bad = 0
    files = sorted({p.relative_to(a_dir) for p in a_dir.rglob("*") if p.is_file()}
                   | {p.relative_to(b_dir) for p in b_dir.rglob("*") if p.is_file()})
    for rel in files:
        a, b = a_dir / rel, b_dir / rel
        if not a.exists() or not b.exists():
            print(f"{rel}: only in {'B' if not a.exists() else 'A'}")
            bad += 1
            continue
        if rel.name in SKIP_FILES:
            continue
        if rel.suffix == ".json":
            out: list[str] = []
            _diff(_strip(json.loads(a.read_text()), root_a), _strip(json.loads(b.read_text()), root_b),
                  "", out)
            for line in out[:20]:
                print(f"{rel}{line}")
            bad += bool(out)
        elif rel.suffix == ".png":
            import matplotlib.image as mpimg

            ia, ib = mpimg.imread(a), mpimg.imread(b)
            if ia.shape != ib.shape or not np.array_equal(ia, ib):
                print(f"{rel}: pixels differ")
                bad += 1
        elif rel.suffix == ".md":
            la, lb = a.read_text().splitlines(), b.read_text().splitlines()
            if len(la) != len(lb):
                print(f"{rel}: {len(la)} != {len(lb)} lines")
                bad += 1
            for i, (u, v) in enumerate(zip(la, lb)):
                if u != v:
                    label = _cells(u)[0] if u.startswith("|") else u
                    timing = bool(TIMING_WORDS.search(label)) or \
                        _timing_only_row(la, i, u, v) or bool(re.fullmatch(r"_section `\w+`: [0-9.]+ s_", u))
                    if not (quiet and timing):
                        print(f"{rel}:{i + 1}: {'(timing) ' if timing else 'DIFFERS '}\n  A: {u}\n  B: {v}")
                    bad += not timing
        elif a.read_bytes() != b.read_bytes():
            print(f"{rel}: bytes differ")
            bad += 1
    print(f"{len(files)} files compared, {bad} with differences beyond timings")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("a", type=Path, help="first report folder")
    p.add_argument("b", type=Path, help="second report folder")
    p.add_argument("--root-a", help="checkout the first report was made from")
    p.add_argument("--root-b", help="checkout the second report was made from")
    p.add_argument("-q", "--quiet", action="store_true", help="do not print timing differences")
    args = p.parse_args(argv)
    return compare(args.a, args.b, args.root_a, args.root_b, quiet=args.quiet)


if __name__ == "__main__":
    sys.exit(main())
