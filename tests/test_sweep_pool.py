"""Benches and the report on the sweep engine.

``--workers N`` runs the case loops of the benches as Ray tasks (:mod:`tirenet.parallel`)
with bit-identical numbers to the serial run; ``tirenet reproduce --from-sweep`` draws the
report of a sweep table. One local Ray instance with 2 CPUs is shared by the tests that
need one (as ``tests/test_sweep.py``).
"""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from tirenet import parallel as pool  # noqa: E402

# the case functions below live in this test module, which Ray's workers cannot import
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def cluster():
    started = not ray.is_initialized()
    if started:
        ray.init(address="local", num_cpus=2, include_dashboard=False, object_store_memory=256 * 1024 ** 2,
                 log_to_driver=False, configure_logging=False)
    yield ray
    if started:
        ray.shutdown()


def _canon(x):
    """JSON text with floats as their hex (bit-identical comparison; NaN and inf included),
    timings of the run left out (``runtime_s``, the observers' ``update_us`` figures)."""
    def conv(v):
        if isinstance(v, float):
            return v.hex()
        if isinstance(v, dict):
            return {k: conv(w) for k, w in v.items() if k != "runtime_s" and "update_us" not in k}
        if isinstance(v, list | tuple):
            return [conv(w) for w in v]
        return v
    return json.dumps(conv(x), sort_keys=True, default=str)


def _square_node(x: int) -> tuple[int, str]:
    import os

    return x * x, str(os.getpid())


def _fails_on_three(x: int) -> int:
    if x == 3:
        raise KeyError(f"case {x}")
    return x


def test_map_cases_keeps_the_order_and_runs_in_ray_workers(cluster):
    import os

    out = pool.map_cases(_square_node, list(range(8)), workers=2)
    assert [v for v, _ in out] == [x * x for x in range(8)]
    assert str(os.getpid()) not in {p for _, p in out}          # not in this process
    serial = pool.map_cases(_square_node, list(range(8)), workers=1)
    assert {p for _, p in serial} == {str(os.getpid())}          # workers=1: here, even beside Ray


def test_a_case_error_is_raised_as_itself(cluster):
    with pytest.raises(KeyError, match="case 3"):
        pool.map_cases(_fails_on_three, [1, 2, 3, 4], workers=2)
    with pytest.raises(KeyError, match="case 3"):
        pool.map_cases(_fails_on_three, [1, 2, 3, 4], workers=1)


def test_without_ray_a_process_pool_gives_the_same(monkeypatch):
    monkeypatch.setattr(pool, "in_ray", lambda: False)
    monkeypatch.setattr(pool, "ray_available", lambda: False)
    ticks = []
    out = pool.map_cases(_square_node, list(range(5)), workers=2, tick=lambda: ticks.append(1))
    assert [v for v, _ in out] == [x * x for x in range(5)] and len(ticks) == 5


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_bad_workers_are_input_errors(bad):
    from tirenet.errors import InputError

    with pytest.raises(InputError, match="workers"):
        pool.map_cases(_square_node, [1, 2], workers=bad)


# -- the benches: serial against 2 workers, bit for bit ------------------------------------------------


def test_abs_eval_serial_and_two_workers_identical(cluster):
    from tirenet.bench.abs_eval import run_abs_eval

    kw = dict(surfaces=("packed_snow",), jumps=(("dry_asphalt", "packed_snow"),), seeds=(1000, 1001),
              speeds_kmh=(100.0,), friction_info=("estimated",))
    a, b = run_abs_eval(workers=1, **kw), run_abs_eval(workers=2, **kw)
    assert len(a["cases"]) == 8
    assert _canon(a["cases"]) == _canon(b["cases"]) and _canon(a["summary"]) == _canon(b["summary"])
    assert _canon(a["traces"]) == _canon(b["traces"])


def test_esc_eval_serial_two_workers_and_the_jobs_alias_identical(cluster):
    from tirenet.bench.esc_eval import run_esc_eval

    kw = dict(surfaces=("packed_snow",), controllers=("unaware", "aware"), amplitude_factors=(6.5,),
              first_lobes=("left",), seeds=(1000, 1001))
    a, b = run_esc_eval(workers=1, **kw), run_esc_eval(workers=2, **kw)
    with pytest.warns(DeprecationWarning, match="workers"):
        c = run_esc_eval(jobs=2, **kw)
    assert len(a["cases"]) == 4 and c["jobs"] == 2
    for x in (b, c):
        assert _canon(a["cases"]) == _canon(x["cases"]) and _canon(a["traces"]) == _canon(x["traces"])


def test_lane_change_serial_and_two_workers_identical(cluster):
    from tirenet.bench.lane_change import run_lane_change

    kw = dict(surfaces=("packed_snow",), controllers=("none", "aware"), speeds_kmh=(30.0, 45.0),
              seeds=(1000,))
    a, b = run_lane_change(workers=1, **kw), run_lane_change(workers=2, **kw)
    assert len(a["cases"]) == 4
    for k in ("cases", "summary", "traces", "course"):
        assert _canon(a[k]) == _canon(b[k]), k


def test_cmbs_and_observer_populations_serial_and_two_workers_identical(cluster):
    from tirenet.bench.cmbs import run_cmbs_population
    from tirenet.bench.observers import run_observer_population

    kw = dict(seeds=(1000, 1001), modes=("none", "oracle"))
    a, b = run_cmbs_population(workers=1, **kw), run_cmbs_population(workers=2, **kw)
    assert len(a["rows"]) == 4 and _canon(a["rows"]) == _canon(b["rows"])
    kw2 = dict(seeds=(1000,), surfaces=("dry_asphalt",), manoeuvres=("abs_stop",), no_esc_extra=False)
    o1, o2 = run_observer_population(workers=1, **kw2), run_observer_population(workers=2, **kw2)
    assert _canon(o1["runs"]) == _canon(o2["runs"])


def test_cli_esc_jobs_is_a_deprecated_alias(tmp_path, capsys):
    from tirenet.cli import main

    args = ["eval", "esc", "--surfaces", "packed_snow", "--controllers", "aware", "--seeds", "1000",
            "--first-lobe", "left", "--quick"]
    assert main(args + ["--jobs", "2", "--workers", "3", "--out", str(tmp_path / "x")]) == 2
    assert "--jobs" in capsys.readouterr().err
    assert main(args + ["--jobs", "1", "--out", str(tmp_path / "a")]) == 0
    assert "deprecated" in capsys.readouterr().err
    assert main(args + ["--workers", "1", "--out", str(tmp_path / "b")]) == 0
    ja = json.loads((tmp_path / "a" / "esc.json").read_text())
    jb = json.loads((tmp_path / "b" / "esc.json").read_text())
    assert _canon(ja["cases"]) == _canon(jb["cases"])


# -- the report of a sweep table -----------------------------------------------------------------------


def _tiny_table(path: Path) -> list[dict]:
    from tirenet.sweep.table import SweepTable

    rows = []
    k = 0
    for case in ("dry_asphalt", "packed_snow"):
        for ctrl, fi in (("bosch", "none"), ("friction_aware", "oracle")):
            for seed in (1000, 1001, 1002):
                k += 1
                ratio = 1.0 + 0.01 * k if (case, ctrl, seed) != ("packed_snow", "bosch", 1002) else math.inf
                rows.append({"cell_id": f"c{k:03d}", "bench": "abs", "case": case, "controller": ctrl,
                             "friction_info": fi, "v0_kmh": 100.0, "seed": seed, "plant": "population",
                             "status": "ok", "error": None, "ratio": ratio, "stopped": math.isfinite(ratio),
                             "steps": 100 + k, "runtime_s": 0.5, "code_version": "v-test",
                             "tirenet_version": "0", "node": "n"})
    rows.append({"cell_id": "c999", "bench": "abs", "case": "ice", "controller": "bosch", "friction_info": "none",
                 "v0_kmh": 100.0, "seed": 1000, "plant": "population", "status": "failed",
                 "error": "RuntimeError: boom", "code_version": "v-test", "tirenet_version": "0"})
    t = SweepTable(path)
    t.append(rows)
    t.consolidate([r["cell_id"] for r in rows])
    return rows


def test_sweep_report_draws_one_figure_per_metric_with_the_report_checks(tmp_path):
    from tirenet import report
    from tirenet.sweep.figures import sweep_metrics

    table = tmp_path / "t.parquet"
    rows = _tiny_table(table)
    axes = ["case", "controller", "friction_info", "v0_kmh", "seed", "plant"]
    assert sweep_metrics(rows, axes) == ["ratio", "stopped", "steps"]
    res = report.reproduce(tmp_path / "r", from_sweep=table)
    assert res.ok, res.failed
    figs = sorted(p.name for p in (tmp_path / "r" / "sweep").glob("*.png"))
    assert figs == ["sweep_abs_ratio.png", "sweep_abs_steps.png", "sweep_abs_stopped.png"]
    text = res.path.read_text()
    assert "| [sweep](#sweep) | done |" in text and "Link check: every link of this report resolves." in text
    assert "1 failed" in text and "RuntimeError: boom" in text
    # dry asphalt, Bosch: ratios 1.01, 1.02, 1.03 -> median 1.02; packed snow Bosch: one never stopped
    line = next(x for x in text.splitlines() if x.startswith("| dry_asphalt |") and "1.02 [" in x)
    assert "n 3" in line
    assert "2 finite of 3" in text and "67 % of 3" in text
    assert "table3" not in text                      # nothing else was run


def test_sweep_report_figure_problems_fail_the_section(tmp_path, monkeypatch):
    """The figure checks apply: a figure with overlapping tick labels fails the section."""
    import tirenet.bench.figures as bf
    from tirenet import report

    table = tmp_path / "t.parquet"
    _tiny_table(table)

    monkeypatch.setattr(bf, "readable", lambda s: "a very long label that cannot fit " * 4)
    res = report.reproduce(tmp_path / "r", from_sweep=table)
    assert "sweep" in res.failed and "figure check failed" in res.failed["sweep"]


def test_from_sweep_errors_are_one_line(tmp_path, capsys):
    from tirenet.cli import main

    assert main(["reproduce", "--from-sweep", str(tmp_path / "none.parquet"), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tirenet: error:") and "none.parquet" in err and "Traceback" not in err
    bad = tmp_path / "bad.parquet"
    bad.write_text("not parquet")
    assert main(["reproduce", "--from-sweep", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "not a readable sweep table" in capsys.readouterr().err


def test_report_on_two_workers_runs_sections_as_ray_tasks(tmp_path):
    """``--workers 2``: the speed section first in this process, the others on this process
    and a Ray worker; the numbers of the sweep section are those of the serial report."""
    from tirenet import report

    table = tmp_path / "t.parquet"
    _tiny_table(table)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        par = report.reproduce(tmp_path / "p", from_sweep=table, only=["speed"], workers=2, quick=True)
    ser = report.reproduce(tmp_path / "s", from_sweep=table, workers=1)
    assert par.ok and ser.ok, (par.failed, ser.failed)
    text = par.path.read_text()
    assert "--workers 2" in text and "at the same time on 2 workers (this process and 1 Ray worker;" in text
    assert "| [speed](#speed) | done |" in text and "| [sweep](#sweep) | done |" in text
    sec = lambda t: t.split('<a id="sweep"></a>')[1].split("_section `sweep`")[0]  # noqa: E731
    assert sec(text) == sec(ser.path.read_text())


def test_learned_policies_serial_and_two_workers_identical(cluster):
    """The learned ABS groups (picklable factories) and the learned ESC runs on the workers."""
    from tirenet.bench.esc_policy import run_esc_policy_eval
    from tirenet.bench.policy_eval import run_policy_eval
    from tirenet.checkpoint import DEFAULT_SURFACE_CNN

    root = DEFAULT_SURFACE_CNN.parent
    kw = dict(aware=[str(root / "abs_ppo_aware_s0")], seeds=(1000, 1001), surfaces=("packed_snow",),
              jumps=())
    a, b = run_policy_eval(workers=1, **kw), run_policy_eval(workers=2, **kw)
    assert any(r["controller"].startswith("learned_aware@") for r in a["cases"])
    assert _canon(a["cases"]) == _canon(b["cases"]) and _canon(a["summary"]) == _canon(b["summary"])
    kw2 = dict(controllers=(), amplitude_factors=(6.5,), first_lobes=("left",), seeds=(1000, 1001),
               surfaces=("packed_snow",))
    e1 = run_esc_policy_eval([str(root / "esc_ppo_aware_s0")], workers=1, **kw2)
    e2 = run_esc_policy_eval([str(root / "esc_ppo_aware_s0")], workers=2, **kw2)
    assert len(e1["cases"]) == 2
    for k in ("cases", "A", "plants", "traces", "summary"):
        assert _canon(e1[k]) == _canon(e2[k]), k


def test_a_closure_factory_still_runs_serially(cluster):
    from tirenet.bench.abs_eval import _picklable
    from tirenet.bench.policy_eval import LearnedABSFactory

    assert _picklable(LearnedABSFactory("x")) and not _picklable(lambda env: env)


def test_a_parallel_reports_section_runs_its_cases_in_its_own_worker(tmp_path):
    """A section task of ``reproduce --workers N`` runs its case loops in order inside its
    worker (``_workers`` is 1 there), not as nested Ray tasks; serially the default stands."""
    from tirenet import report

    seen: list[int] = []

    def section(out, quick):
        seen.append(report._workers(7))
        return "## s\n"

    st = report._section_task("s", section, tmp_path, True)
    assert st.state == "done" and seen == [1]
    report._run_section("s", section, tmp_path, True, None)
    assert seen == [1, 7]


def test_parallel_report_takes_sections_longest_first():
    """The order of a parallel report: the expected section times of its mode, longest
    first (quick and full differ: fusion before esc when quick, after it in full);
    sections without an expected time go last, in the order given."""
    from tirenet import report

    names = ["table3", "classifier", "fusion", "abs", "policies", "esc", "cmbs", "observers", "mine"]
    quick = report._longest_first(names, True)
    full = report._longest_first(names, False)
    assert quick[0] == full[0] == "policies" and quick[-1] == full[-1] == "mine"
    assert quick.index("fusion") < quick.index("esc") and full.index("esc") < full.index("fusion")
    for mode, order in ((True, quick), (False, full)):
        t = [report._EXPECTED_S[mode][n] for n in order[:-1]]
        assert t == sorted(t, reverse=True)
    assert sorted(quick) == sorted(full) == sorted(names)


def _held_sections(folder):
    """Two report sections (closures: Ray pickles them by value), each writing its process id
    to ``folder/<name>.pid`` and then waiting (at most 120 s) until the other has written its
    own: they can only both finish by running at the same time, in two processes."""
    def make(me, other):
        def section(out, quick):
            import os
            import time

            (folder / f"{me}.pid").write_text(str(os.getpid()))
            t0 = time.monotonic()
            while not (folder / f"{other}.pid").exists() and time.monotonic() - t0 < 120:
                time.sleep(0.05)
            return f"## {me}\n\npid {os.getpid()}, saw {other}: {(folder / f'{other}.pid').exists()}\n"
        return section

    return {"a": make("a", "b"), "b": make("b", "a")}


def test_report_on_two_workers_runs_one_section_here_and_one_on_ray(tmp_path, monkeypatch):
    """``--workers 2``: one section in this process's thread and one on the Ray worker, at the
    same time (each waits until the other has started; which side takes which does not
    matter: on a Ray instance already up, the Ray side may claim first)."""
    import os

    from tirenet import report

    monkeypatch.setattr(report, "SECTIONS", _held_sections(tmp_path))
    r = report.reproduce(tmp_path / "r", workers=2, quick=True)
    assert r.ok, r.failed
    text = r.path.read_text()
    pids = {n: int((tmp_path / f"{n}.pid").read_text()) for n in "ab"}
    assert os.getpid() in pids.values()                              # one here
    assert len(set(pids.values())) == 2                               # two processes
    assert f"pid {pids['a']}, saw b: True" in text and f"pid {pids['b']}, saw a: True" in text


def test_report_on_two_workers_a_systemexit_in_the_thread_stops_the_report(tmp_path, monkeypatch):
    """What escapes a section of this process's thread (here ``SystemExit``) stops the report
    as it would serially: it is raised, not lost with the thread, and no other section
    starts on either side."""
    import contextlib
    import threading

    from tirenet import parallel, report

    started, go = threading.Event(), threading.Event()

    def a(out, quick):
        started.set()                 # in this process's thread (the Events are not picklable)
        go.wait(60)                   # the Ray side is up and waiting for work
        raise SystemExit(3)

    real_session = parallel.ray_session

    @contextlib.contextmanager
    def session(address=None, workers=None):   # Ray starts once the thread holds a
        started.wait(60)
        with real_session(address, workers) as ray:
            yield ray

    def later(out, quick):
        return "## later\n"

    real = report._collect

    def collect(*args):               # the Ray loop starts: let a raise now
        go.set()
        return real(*args)

    monkeypatch.setattr(report, "_collect", collect)
    monkeypatch.setattr(parallel, "ray_session", session)
    monkeypatch.setattr(report, "SECTIONS", {"a": a, "b": later, "c": later, "d": later, "e": later})
    with pytest.raises(SystemExit) as info:
        report.reproduce(tmp_path / "r", workers=2, quick=True)
    assert info.value.code == 3
    text = (tmp_path / "r" / "README.md").read_text()
    assert "| [a](#a) | running |" in text
    assert sum(f"| [{n}](#{n}) | not run yet |" in text for n in "bcde") >= 3    # the Ray side took one at most


def test_report_on_two_workers_a_failing_ray_start_waits_for_the_threads_section(tmp_path, monkeypatch):
    """Ray failing to start: the error is raised once the section running in this process's
    thread has ended and been recorded, and no further section starts."""
    import contextlib
    import time

    from tirenet import parallel, report

    def slow(out, quick):
        time.sleep(1.0)
        return "## a\n"

    @contextlib.contextmanager
    def broken(address=None, workers=None):
        raise RuntimeError("no Ray here")
        yield

    monkeypatch.setattr(parallel, "ray_session", broken)
    monkeypatch.setattr(report, "SECTIONS", {"a": slow, "b": slow, "c": slow})
    with pytest.raises(RuntimeError, match="no Ray here"):
        report.reproduce(tmp_path / "r", workers=2, quick=True)
    text = (tmp_path / "r" / "README.md").read_text()
    assert "| [a](#a) | done |" in text
    assert "| [b](#b) | not run yet |" in text and "| [c](#c) | not run yet |" in text
