"""``tirenet reproduce --workers 2`` against the serial report (the project's target: >= 1.8x).

Runs ``tirenet reproduce [--quick] --workers 1`` and ``--workers 2`` one after the other
(the order alternates with ``--repeat``), records the wall time of each and the machine's
load averages before and after, and compares every JSON file the two reports wrote: the
numbers must be identical except the timings (``runtime_s``, wall times, loads, the speed
section and the classifier's timings and simulator speed ``sim_x_realtime``, the worker
count ``jobs``), which are counted separately. Prints one Markdown table and writes ``--json``.

    python benchmarks/bench_reproduce_workers.py --quick --out /tmp/rw
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

TIMING_KEY = re.compile(r"(runtime|wall|load|_ms|_us|per_s|per_rev|timing|seconds|jobs|elapsed|realtime)", re.I)
"""Keys whose values are timings of the run, not results (ours: the keys of the report's JSON)."""


def _load() -> str:
    a, b, c = os.getloadavg()
    return f"{a:.2f} / {b:.2f} / {c:.2f}"


def _diff(a, b, path="") -> tuple[list[str], list[str]]:
    """(result paths that differ, timing paths that differ) between two JSON values."""
    res: list[str] = []
    tim: list[str] = []
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            p = f"{path}.{k}"
            if k not in a or k not in b:
                (tim if TIMING_KEY.search(k) else res).append(p + " (missing on one side)")
                continue
            r, t = _diff(a[k], b[k], p)
            if TIMING_KEY.search(k):
                tim += r + t
            else:
                res += r
                tim += t
        return res, tim
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path} (lengths {len(a)} / {len(b)})"], []
        for i, (x, y) in enumerate(zip(a, b)):
            r, t = _diff(x, y, f"{path}[{i}]")
            res += r
            tim += t
        return res, tim
    same = (a == b) or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)
    return ([] if same else [path]), []


def compare(a: Path, b: Path) -> dict:
    """Compare every JSON file of report folders ``a`` and ``b``."""
    out: dict = {"files": 0, "result_diffs": [], "timing_diffs": 0, "skipped": []}
    for fa in sorted(a.rglob("*.json")):
        rel = fa.relative_to(a)
        fb = b / rel
        if rel.parts[0] == "speed":              # timings only
            out["skipped"].append(str(rel))
            continue
        if not fb.is_file():
            out["result_diffs"].append(f"{rel} missing in {b}")
            continue
        out["files"] += 1
        r, t = _diff(json.loads(fa.read_text()), json.loads(fb.read_text()), str(rel))
        out["result_diffs"] += r
        out["timing_diffs"] += len(t)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="/tmp/reproduce_workers")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1, help="pairs of runs (the order alternates)")
    ap.add_argument("--only-parallel", action="store_true", help="time --workers N alone (the full run)")
    ap.add_argument("--parallel-first", action="store_true", help="start with the --workers N run")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    root = Path(args.out)
    runs = []
    order = [args.workers] if args.only_parallel else ([args.workers, 1] if args.parallel_first
                                                        else [1, args.workers])
    for k in range(args.repeat):
        for w in (order if k % 2 == 0 else order[::-1]):
            out = root / f"w{w}_{k}"
            cmd = [sys.executable, "-m", "tirenet.cli", "reproduce", "--out", str(out), "--workers", str(w)]
            cmd += ["--quick"] if args.quick else []
            before = _load()
            t0 = time.perf_counter()
            p = subprocess.run(cmd, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            runs.append({"workers": w, "repeat": k, "wall_s": wall, "rc": p.returncode, "load_before": before,
                         "load_after": _load(), "out": str(out), "stderr_tail": p.stderr[-600:]})
            print(f"workers {w} (pair {k}): {wall:.1f} s, rc {p.returncode}, load {before} -> {runs[-1]['load_after']}",
                  flush=True)
    res: dict = {"quick": args.quick, "cpus": os.cpu_count(), "runs": runs}
    ser = [r for r in runs if r["workers"] == 1]
    par = [r for r in runs if r["workers"] == args.workers]
    if ser and par:
        res["compare"] = compare(Path(ser[0]["out"]), Path(par[0]["out"]))
        res["speedup"] = [s["wall_s"] / p["wall_s"] for s, p in zip(ser, par)]
    print("\n| run | workers | wall [s] | load before | load after | exit |\n|---|---|---|---|---|---|")
    for r in runs:
        print(f"| {r['repeat']} | {r['workers']} | {r['wall_s']:.1f} | {r['load_before']} | "
              f"{r['load_after']} | {r['rc']} |")
    if "compare" in res:
        c = res["compare"]
        print(f"\nspeed-up serial / {args.workers} workers: " + ", ".join(f"{x:.2f}" for x in res["speedup"]))
        print(f"JSON files compared: {c['files']}; result values that differ: {len(c['result_diffs'])}; "
              f"timing values that differ: {c['timing_diffs']}; skipped: {c['skipped']}")
        for d in c["result_diffs"][:30]:
            print("  differs:", d)
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))
    return 0 if all(r["rc"] == 0 for r in runs) and not res.get("compare", {}).get("result_diffs") else 1


if __name__ == "__main__":
    sys.exit(main())
