"""Per-revolution cost of signal processing + CNN: old path against new, same process.

    .venv/bin/python benchmarks/bench_dsp.py
    .venv/bin/python benchmarks/bench_dsp.py --reps 40 --runs 6
    .venv/bin/python benchmarks/bench_dsp.py --blas-default     # OpenBLAS's own thread count

OpenBLAS is limited to one thread unless ``--blas-default`` is given (or
``OPENBLAS_NUM_THREADS`` is set): the old spectrogram's complex matrix product takes
OpenBLAS's threaded path at low speeds (about 18 ms per call on the 2 loaded cores of
this machine), and its worker threads then slow every later call of *both* paths in
the process, so interleaved timings measure that contamination rather than the code.
The new path makes no threaded BLAS call; ``tirenet bench classifier`` runs with the
default thread count but times the 75 km/h run, where the old product stays
single-threaded.

What is timed is what ``tirenet bench classifier`` times (``tirenet.bench.classifier._costs``):
``process_run`` on a whole simulated run with the checkpoint's feature settings, divided by
its accepted revolutions, plus ``OnnxSurfaceClassifier.predict_proba`` on one revolution
(ONNX Runtime, one thread).  The old path is ``tirenet/sensing/dsp.py`` at git revision
``REFERENCE_REV`` (before the speed-ups, read with ``git show``: the script needs the
checkout's history) and the old ``predict_proba``
body (copied below); the new path is the package.  Runs: the bench's own cost run
(train-like set, seed 10 050, first run) plus ``--runs - 1`` more over 20-130 km/h and
both tires of ``tirenet.sensing.rig.TIRES``.  Old and new are interleaved (alternating
order every repetition) so that load changes hit both; the medians per revolution and
the ratio old/new are printed, with the load average before and after.  Before timing,
the outputs of both paths are compared (levels, edges, spectrograms, probabilities).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

if "--blas-default" not in sys.argv:  # before numpy loads OpenBLAS (see the docstring)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REFERENCE_REV = "052eb26"   # the last commit of tirenet/sensing/dsp.py before the speed-ups


def _load_reference(rev: str = REFERENCE_REV):
    """``tirenet/sensing/dsp.py`` at git revision ``rev`` as a module (the old path)."""
    import importlib.util
    import subprocess
    import tempfile

    try:
        src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:tirenet/sensing/dsp.py"],
                             check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        raise SystemExit(f"bench_dsp needs the git history of {ROOT} (git show {rev}:tirenet/sensing/dsp.py "
                         f"failed: {e})") from e
    path = Path(tempfile.mkdtemp(prefix="tirenet_dsp_ref_")) / "dsp_reference.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("dsp_reference", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["dsp_reference"] = mod
    spec.loader.exec_module(mod)
    return mod


old_dsp = _load_reference()

from tirenet.classify.dataset import DatasetSpec, cnn_inputs, simulate_runs  # noqa: E402
from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier  # noqa: E402
from tirenet.sensing import dsp as new_dsp  # noqa: E402


def old_predict_proba(cnn: OnnxSurfaceClassifier, features) -> np.ndarray:
    """``OnnxSurfaceClassifier.predict_proba`` before the speed-ups (mapping inputs)."""
    spec, cond = features["spectrogram"], features["conditions"]
    spec = np.ascontiguousarray(spec, dtype=np.float32)
    cond = np.ascontiguousarray(cond, dtype=np.float32)
    if spec.ndim == 2:
        spec, cond = spec[None], np.atleast_2d(cond)
    if spec.shape[1:] != cnn._shape or cond.shape != (spec.shape[0], cnn._n_cond):
        raise ValueError("shape")
    if not (np.all(np.isfinite(spec)) and np.all(np.isfinite(cond))):
        raise ValueError("spectrogram and conditions must be finite")
    if spec.shape[0] == 0:
        return np.zeros((0, len(cnn.classes)), np.float32)
    return cnn.session.run(None, {"spectrogram": spec, "conditions": cond})[0]


def _runs(cnn, n_runs: int):
    classes = tuple(cnn.classes)
    # the run tirenet bench classifier times (base_runs[0] of its noise set)
    base, _ = simulate_runs(DatasetSpec(classes=classes, runs_per_class=10, n_rev=8,
                                        high_slip_fraction=0.0, seed=10_000 + 50))
    runs = [base[0]]
    more = [dict(speed_kmh=(20.0, 40.0)), dict(speed_kmh=(100.0, 130.0)),
            dict(speed_kmh=(40.0, 100.0), tire="255/55R19"), dict(speed_kmh=(100.0, 130.0), tire="255/55R19"),
            dict(speed_kmh=(20.0, 40.0), tire="255/55R19")]
    for k, s in enumerate(more * 4):
        if len(runs) >= n_runs:
            break
        r, _ = simulate_runs(DatasetSpec(classes=classes, runs_per_class=1, n_rev=8,
                                         high_slip_fraction=0.0, seed=20_000 + k, **s))
        runs.append(r[k % len(r)])
    return runs


def _check(cnn, runs, kw) -> str:
    worst, dprob = 0.0, 0.0
    for r in runs:
        a = old_dsp.process_run(r.radial, r.circumferential, r.fs_hz, speed_mps=r.meta.speed_mps, **kw)
        b = new_dsp.process_run(r.radial, r.circumferential, r.fs_hz, speed_mps=r.meta.speed_mps, **kw)
        assert a.rejected == b.rejected and a.n_accepted == b.n_accepted
        pairs = [(a.levels[k], b.levels[k]) for k in a.levels] + [
            (a.spectrogram, b.spectrogram), (a.leading_idx, b.leading_idx),
            (a.trailing_idx, b.trailing_idx), (a.centripetal_mps2, b.centripetal_mps2)]
        for x, y in pairs:
            worst = max(worst, float(np.max(np.abs(x - y) / np.maximum(np.abs(x), 1e-12), initial=0.0)))
        ins = [cnn_inputs(res.spectrogram, res.centripetal_mps2, r.meta.slip_ratio, r.meta.slip_angle_rad,
                          res.levels, settings=cnn.features) for res in (a, b)]
        p_old = old_predict_proba(cnn, {"spectrogram": ins[0][0], "conditions": ins[0][1]})
        p_new = cnn.predict_proba({"spectrogram": ins[1][0], "conditions": ins[1][1]})
        dprob = max(dprob, float(np.max(np.abs(p_old - p_new))))
    assert worst <= 1e-6 and dprob <= 1e-6, (worst, dprob)
    return f"outputs: max relative difference {worst:.1e}, max |probability difference| {dprob:.1e}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=str(ROOT / "checkpoints" / "cnn_surface_v3"))
    ap.add_argument("--runs", type=int, default=4, help="simulated runs (the first is the bench's)")
    ap.add_argument("--reps", type=int, default=30, help="timed repetitions per run and path")
    ap.add_argument("--cnn-calls", type=int, default=200, help="predict_proba calls per repetition block")
    ap.add_argument("--blas-default", action="store_true",
                    help="leave OpenBLAS's thread count as it is (default: 1 thread)")
    args = ap.parse_args(argv)

    cnn = OnnxSurfaceClassifier(args.checkpoint)
    kw = cnn.features.process_kwargs()
    runs = _runs(cnn, args.runs)
    print(_check(cnn, runs, kw))
    paths = {"old": old_dsp.process_run, "new": new_dsp.process_run}
    for f in paths.values():  # warm-up (filter designs, DFT bases)
        for r in runs:
            f(r.radial, r.circumferential, r.fs_hz, speed_mps=r.meta.speed_mps, **kw)
    load0 = os.getloadavg()
    t_dsp = {p: [[] for _ in runs] for p in paths}
    for rep in range(args.reps):
        order = list(paths) if rep % 2 == 0 else list(paths)[::-1]
        for i, r in enumerate(runs):
            for p in order:
                t0 = time.perf_counter()
                res = paths[p](r.radial, r.circumferential, r.fs_hz, speed_mps=r.meta.speed_mps, **kw)
                t_dsp[p][i].append((time.perf_counter() - t0) / max(res.n_accepted, 1))
    # CNN on one revolution (the bench's input: the first revolution of its runs)
    res = new_dsp.process_run(runs[0].radial, runs[0].circumferential, runs[0].fs_hz,
                              speed_mps=runs[0].meta.speed_mps, **kw)
    spec, cond = cnn_inputs(res.spectrogram, res.centripetal_mps2, runs[0].meta.slip_ratio,
                            runs[0].meta.slip_angle_rad, res.levels, settings=cnn.features)
    one = {"spectrogram": spec[:1], "conditions": cond[:1]}
    cnn_paths = {"old": lambda: old_predict_proba(cnn, one), "new": lambda: cnn.predict_proba(one)}
    t_cnn = {p: [] for p in cnn_paths}
    for blk in range(10):
        order = list(cnn_paths) if blk % 2 == 0 else list(cnn_paths)[::-1]
        for p in order:
            f = cnn_paths[p]
            f()
            for _ in range(args.cnn_calls // 10):
                t0 = time.perf_counter()
                f()
                t_cnn[p].append(time.perf_counter() - t0)
    load1 = os.getloadavg()

    print(f"load average before {load0[0]:.2f} / after {load1[0]:.2f} (1 min); cores {os.cpu_count()}; "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset)')}")
    print(f"{args.reps} interleaved repetitions per run and path; medians per revolution [ms]")
    print("| run | speed km/h | tire | revolutions | DSP old | DSP new | old/new |")
    print("|---|---|---|---|---|---|---|")
    for i, r in enumerate(runs):
        n = new_dsp.process_run(r.radial, r.circumferential, r.fs_hz, speed_mps=r.meta.speed_mps,
                                **kw).n_accepted
        o, w = (1e3 * float(np.median(t_dsp[p][i])) for p in ("old", "new"))
        tag = " (bench's run)" if i == 0 else ""
        print(f"| {r.run_id}{tag} | {3.6 * r.meta.speed_mps:.0f} | {getattr(r.meta, 'tire_id', '?')} | {n} | "
              f"{o:.3f} | {w:.3f} | {o / w:.2f} |")
    c_old, c_new = (1e3 * float(np.median(t_cnn[p])) for p in ("old", "new"))
    d_old, d_new = (1e3 * float(np.median(t_dsp[p][0])) for p in ("old", "new"))
    print(f"CNN predict_proba, one revolution: old {c_old:.3f} ms, new {c_new:.3f} ms, "
          f"ratio {c_old / c_new:.2f}")
    print(f"DSP + CNN per revolution on the bench's run (what `tirenet bench classifier` reports): "
          f"old {d_old + c_old:.3f} ms, new {d_new + c_new:.3f} ms, ratio "
          f"{(d_old + c_old) / (d_new + c_new):.2f}")
    all_o = np.median([np.median(t) for t in t_dsp["old"]]) * 1e3
    all_n = np.median([np.median(t) for t in t_dsp["new"]]) * 1e3
    print(f"DSP, median over the {len(runs)} runs of the per-run medians: old {all_o:.3f} ms, "
          f"new {all_n:.3f} ms, ratio {all_o / all_n:.2f}")


if __name__ == "__main__":
    main()
