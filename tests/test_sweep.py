"""Sweeps on Ray: the evaluation matrix, resume, failures, training sweeps.

One local Ray instance with 2 CPUs is shared by the tests of this module (its start-up is
seconds); the two-node test starts its own head and worker node (``ray start``) and is slow.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import ray
import yaml

from tirenet.bench.abs_eval import run_abs_eval
from tirenet.bench.esc_eval import run_esc_eval
from tirenet.errors import ConfigError
from tirenet.sweep.config import load_eval_sweep, parse_eval_sweep
from tirenet.sweep.engine import run_eval_sweep
from tirenet.sweep.table import read_table_rows

ROOT = Path(__file__).resolve().parents[1]
ABS_METRICS = ("stopping_distance_m", "bound_m", "ratio", "locked_time_s", "stopped", "steps", "stopping_time_s")
ESC_METRICS = ("amplitude_deg", "yrr_1_0", "yrr_1_75", "lateral_displacement_m", "passed", "spun",
               "max_abs_beta_deg", "rms_yaw_error_radps")

TINY_ABS = {"bench": "abs", "axes": {"case": ["dry_asphalt", "dry_asphalt->packed_snow"],
                                     "controller": ["bosch", "friction_aware"],
                                     "friction_info": ["none", "oracle"], "seed": [1000, 1001]}}
"""2 roads x (Bosch + friction-aware x 2 modes) x 2 seeds = 12 cells (Bosch once per road and seed)."""


@pytest.fixture(scope="module")
def cluster():
    ray.init(address="local", num_cpus=2, include_dashboard=False, object_store_memory=256 * 1024 ** 2,
             log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def _same(a, b) -> bool:
    """Bit-identical (NaN equal to NaN)."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a.hex() == b.hex()
    return a == b


def _abs_serial(seeds=(1000, 1001)):
    """The serial ``tirenet eval abs`` of TINY_ABS's cells, keyed like the sweep's rows."""
    res = run_abs_eval(surfaces=("dry_asphalt",), jumps=(("dry_asphalt", "packed_snow"),),
                       controllers=("bosch", "friction_aware"), friction_info=("none", "oracle"),
                       seeds=seeds, include_locked=False,
                       speeds_kmh=(100.0,), env_options={"accel_bias_mps2": 0.0})
    return {(r["case"], r["controller"], r["friction_info"] or "none", r["seed"]): r for r in res["cases"]}


def _key(r):
    """A sweep row's key in the serial bench's terms (its case names carry the speed)."""
    return (f"{r['case']} @{r['v0_kmh']:.0f}", r["controller"], r["friction_info"], r["seed"])


def _write(tmp_path: Path, data: dict, name: str = "sweep.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


# -- the YAML file ------------------------------------------------------------------------------------


@pytest.mark.parametrize("data, match", [
    ({"bench": "abs", "axes": {"speed": [100]}}, "unknown axis 'speed'"),
    ({"bench": "abs", "axes": {"case": []}}, "axis 'case' has no values"),
    ({"bench": "abs", "axes": {"seed": [1000, "x"]}}, "axis 'seed'.*integer"),
    ({"bench": "abs", "axes": {"seed": [1.5]}}, "axis 'seed'"),
    ({"bench": "abs", "axes": {"case": ["dry_asphalt->moon"]}}, "axis 'case'.*moon"),
    ({"bench": "abs", "axes": {"friction_info": ["psychic"]}}, "axis 'friction_info'.*psychic"),
    ({"bench": "abs", "axes": {"plant": ["heavy"]}}, "axis 'plant'.*population"),
    ({"bench": "abs", "axes": {"seed": [1000, 1000]}}, "twice"),
    ({"bench": "abs", "axes": {"controller": ["learned:/no/such/dir"]}}, "no card.json"),
    ({"bench": "esc", "axes": {"amplitude_factor": [float("nan")]}}, "finite"),
    ({"bench": "lks"}, "bench must be one of"),
    ({"bench": "abs", "axis": {}}, "unknown keys \\['axis'\\]"),
    ({"bench": "abs", "retries": -1}, "retries"),
    ({"bench": "abs", "options": {"classifier": "x"}}, "unknown option 'classifier'"),
    (["bench", "abs"], "expected a mapping"),
])
def test_bad_sweep_files_are_clear_errors(data, match):
    with pytest.raises(ConfigError, match=match):
        parse_eval_sweep(data, "s.yaml")


def test_defaults_are_the_serial_benches_and_the_report_seeds(tmp_path):
    sw = load_eval_sweep(_write(tmp_path, {"bench": "abs"}))
    assert sw.axes["seed"] == tuple(range(1000, 1020))
    assert sw.axes["plant"] == ("population",)
    # Bosch-style and locked run once per road and seed (no friction information), as serially
    cells = sw.cells()
    n_roads, n_modes, n_seeds = len(sw.axes["case"]), len(sw.axes["friction_info"]), 20
    assert len(cells) == n_roads * n_seeds * (2 + n_modes)
    assert {c["friction_info"] for c in cells if c["controller"] != "friction_aware"} == {"none"}


def test_cli_reports_a_bad_file_in_one_line(tmp_path):
    cfg = _write(tmp_path, {"bench": "abs", "axes": {"speed": [1]}})
    p = subprocess.run([sys.executable, "-m", "tirenet.cli", "sweep", "eval", str(cfg), "--out",
                        str(tmp_path / "t.parquet")], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip().splitlines()[-1].startswith("tirenet: error:") and "unknown axis 'speed'" in p.stderr
    assert "Traceback" not in p.stderr


# -- the matrix on Ray ---------------------------------------------------------------------------------


def test_sweep_on_ray_is_bit_identical_to_the_serial_eval(cluster, tmp_path):
    out = tmp_path / "abs.parquet"
    s = run_eval_sweep(parse_eval_sweep(TINY_ABS), out, progress=False)
    assert (s.n_cells, s.n_ok, s.n_failed, s.n_rows) == (12, 12, 0, 12)
    rows = read_table_rows(out)
    assert not out.with_name(out.name + ".parts").exists()      # journal merged
    serial = _abs_serial()
    assert sorted(map(_key, rows)) == sorted(serial)
    for r in rows:
        ref = serial[_key(r)]
        for k in ABS_METRICS:
            assert _same(r[k], ref[k]), (k, _key(r), r[k], ref[k])
        assert r["status"] == "ok" and r["error"] is None and r["checkpoint_sha256"] is None
        assert r["code_version"] and r["tirenet_version"] and r["plant"] == "population"
        assert r["node"] != "local"                  # ran in a Ray worker
    # the same cells in this process (the engine's serial runner) give the same rows
    out2 = tmp_path / "abs_serial.parquet"
    run_eval_sweep(parse_eval_sweep(TINY_ABS), out2, serial=True, progress=False)
    by = {r["cell_id"]: r for r in read_table_rows(out2)}
    assert all(_same(r[k], by[r["cell_id"]][k]) for r in rows for k in ABS_METRICS)


def test_esc_cell_is_bit_identical_to_the_serial_eval(cluster, tmp_path):
    sw = parse_eval_sweep({"bench": "esc", "axes": {"surface": ["dry_asphalt"], "controller": ["aware"],
                                                    "first_lobe": ["left"], "amplitude_factor": [6.5],
                                                    "seed": [1000]}})
    run_eval_sweep(sw, tmp_path / "esc.parquet", progress=False)
    (row,) = read_table_rows(tmp_path / "esc.parquet")
    (ref,) = run_esc_eval(surfaces=("dry_asphalt",), controllers=("aware",), amplitude_factors=(6.5,),
                          first_lobes=("left",), seed=1000, keep_traces=False)["cases"]
    assert row["status"] == "ok", row["error"]
    for k in ESC_METRICS:
        assert _same(row[k], ref[k]), (k, row[k], ref[k])


def test_resume_after_a_killed_sweep(cluster, tmp_path):
    """kill -9 after some cells; the rerun skips them, adds the rest, no duplicates, same numbers."""
    cfg = _write(tmp_path, TINY_ABS)
    out = tmp_path / "t.parquet"
    parts = out.with_name(out.name + ".parts")
    proc = subprocess.Popen([sys.executable, "-m", "tirenet.cli", "sweep", "eval", str(cfg), "--out", str(out),
                             "--serial", "--no-progress", "--flush-s", "0"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.monotonic()
        while len(list(parts.glob("part-*.parquet"))) < 3 and time.monotonic() - t0 < 240:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert not out.exists()                           # killed: never merged
    k = len(read_table_rows(out))
    assert 3 <= k < 12
    s = run_eval_sweep(parse_eval_sweep(TINY_ABS, str(cfg)), out, progress=False)
    assert (s.n_skipped, s.n_ok, s.n_rows) == (k, 12 - k, 12)
    rows = read_table_rows(out)
    assert len({r["cell_id"] for r in rows}) == 12 == len(rows)
    serial = _abs_serial()
    assert all(_same(r[m], serial[_key(r)][m]) for r in rows for m in ABS_METRICS)
    assert {r["node"] for r in rows} >= {"local"} and len({r["node"] for r in rows}) == 2   # both runs
    # nothing left to do: a third run skips every cell and leaves the table as it is
    before = sorted((r["cell_id"], r["ratio"]) for r in rows)
    s3 = run_eval_sweep(parse_eval_sweep(TINY_ABS, str(cfg)), out, progress=False)
    assert (s3.n_skipped, s3.n_ok) == (12, 0)
    assert sorted((r["cell_id"], r["ratio"]) for r in read_table_rows(out)) == before


def test_interrupted_in_process_keeps_the_finished_cells(cluster, tmp_path):
    out = tmp_path / "t.parquet"
    sw = parse_eval_sweep({**TINY_ABS, "axes": {**TINY_ABS["axes"], "case": ["dry_asphalt"]}})
    n = [0]

    def stop(row):
        n[0] += 1
        if n[0] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_eval_sweep(sw, out, progress=False, on_row=stop)
    assert out.is_file() and len(read_table_rows(out)) == 2
    s = run_eval_sweep(sw, out, progress=False)
    assert (s.n_skipped, s.n_rows) == (2, s.n_cells)


def test_a_failing_cell_is_recorded_and_the_sweep_goes_on(cluster, tmp_path):
    bad = tmp_path / "broken_policy"
    bad.mkdir()
    (bad / "card.json").write_text(json.dumps({"kind": "policy", "friction_info": "oracle"}))
    sw = parse_eval_sweep({"bench": "abs", "retries": 1,
                           "axes": {"case": ["dry_asphalt"], "controller": ["bosch", f"learned:{bad}"],
                                    "seed": [1000, 1001]}})
    out = tmp_path / "t.parquet"
    s = run_eval_sweep(sw, out, progress=False)
    assert (s.n_cells, s.n_ok, s.n_failed) == (4, 2, 2)
    rows = read_table_rows(out)
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 2 and all(r["controller"] == f"learned:{bad}" for r in failed)
    assert all("CheckpointError" in r["error"] and r["attempts"] == 2 for r in failed)
    assert all(r["stopping_distance_m"] is None for r in failed)
    ok = [r for r in rows if r["status"] == "ok"]
    serial = _abs_serial()
    assert all(_same(r["ratio"], serial[_key(r)]["ratio"]) for r in ok)
    # a rerun tries the failed cells again (and only them), replacing their rows
    s2 = run_eval_sweep(sw, out, progress=False)
    assert (s2.n_skipped, s2.n_failed, s2.n_rows) == (2, 2, 4)


def test_mixed_code_versions_refused(cluster, tmp_path, monkeypatch):
    sw = parse_eval_sweep({"bench": "abs", "axes": {"case": ["dry_asphalt"], "controller": ["bosch"],
                                                    "seed": [1000]}})
    out = tmp_path / "t.parquet"
    run_eval_sweep(sw, out, serial=True, progress=False)
    import tirenet.sweep.engine as eng

    monkeypatch.setattr(eng, "code_version", lambda: "v9.9-other")
    with pytest.raises(ConfigError, match="code version"):
        run_eval_sweep(sw, out, serial=True, progress=False)
    assert run_eval_sweep(sw, out, serial=True, progress=False, allow_mixed_versions=True).n_skipped == 1


# -- training sweeps -------------------------------------------------------------------------------------


def _train_file(tmp_path: Path, extra: dict | None = None, seeds=(5,)) -> Path:
    return _write(tmp_path, {"env": "tirenet/ABS-v0", "configs": [str(ROOT / "train/configs/abs_ppo_aware.yaml")],
                             "seeds": list(seeds), "out_dir": str(tmp_path / "ck"),
                             "options": {"dry_run": True, "timesteps": 256, "tb_dir": ""}, **(extra or {})},
                  "train.yaml")


def test_tiny_training_sweep_writes_checkpoints_as_train_policy(cluster, tmp_path):
    from tirenet.control.learned import read_policy_card
    from train.sweep import load_train_sweep, run_train_sweep

    rows = run_train_sweep(load_train_sweep(_train_file(tmp_path)), progress=False)
    assert [r["status"] for r in rows] == ["ok"], rows
    folder = Path(rows[0]["folder"])
    card = read_policy_card(folder)                     # sealed, every file hashed
    assert card["seed"] == 5 and card["command"].startswith("python -m train.policy ")
    assert {"model.zip", "actor.onnx", "normalization.json", "card.json"} <= {p.name for p in folder.iterdir()}
    assert rows[0]["card_sha256"] == card["card_sha256"]


def test_training_sweep_file_errors(tmp_path):
    from train.sweep import load_train_sweep

    with pytest.raises(ConfigError, match="not valid train.policy options"):
        load_train_sweep(_write(tmp_path, {"configs": [str(ROOT / "train/configs/abs_ppo_aware.yaml")],
                                           "options": {"no_such_option": 1}}))
    with pytest.raises(ConfigError, match="not a hyperparameter"):
        load_train_sweep(_train_file(tmp_path, {"tune": {"space": {"lr": {"uniform": [0, 1]}}}}))
    with pytest.raises(ConfigError, match="config file not found"):
        load_train_sweep(_write(tmp_path, {"configs": ["nope.yaml"]}))


@pytest.mark.slow
def test_tune_search_writes_the_best_config(cluster, tmp_path):
    from train.policy import load_config
    from train.sweep import load_train_sweep, run_tune_search

    best = tmp_path / "best.yaml"
    run = load_train_sweep(_train_file(tmp_path, {"tune": {
        "num_samples": 2, "best_config": str(best),
        "space": {"learning_rate": {"loguniform": [1e-4, 1e-3]}, "clip_range": {"choice": [0.1, 0.2]}}}}))
    res = run_tune_search(run)
    assert res["n_trials"] == 2 and res["n_errors"] == 0
    cfg = load_config(best)
    hp = cfg["algo"]["ppo"]["hyperparams"]
    assert hp["learning_rate"] == res["best_params"]["learning_rate"] and 1e-4 <= hp["learning_rate"] <= 1e-3
    assert hp["clip_range"] in (0.1, 0.2) and cfg["name"] == "abs_ppo_aware_tuned"


# -- two nodes -----------------------------------------------------------------------------------------------


_ISSUED_PORTS: set[int] = set()


def _free_port() -> int:
    """A free port not handed out before in this process: the OS may give a just-closed port
    again, and two components of one ``ray start`` on one port make it refuse to start (seen in
    a CI dry run: the dashboard agent's grpc and http ports both 55047)."""
    while True:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port not in _ISSUED_PORTS:
            _ISSUED_PORTS.add(port)
            return port


def _alive_nodes(addr: str, n: int, env: dict[str, str], timeout_s: float = 120.0) -> bool:
    """Wait until the cluster at ``addr`` has ``n`` live nodes whose CPUs are registered
    (one each), as a driver started with ``env`` sees them."""
    code = ("import ray; ray.init(address=%r, log_to_driver=False, configure_logging=False); "
            "print(sum(x['Alive'] for x in ray.nodes()), int(ray.cluster_resources().get('CPU', 0)))" % addr)
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
        if p.returncode == 0 and p.stdout.strip().splitlines()[-1:] == [f"{n} {n}"]:
            return True
        time.sleep(2)
    return False


def _node_ports() -> list[str]:
    """Ports of one ``ray start`` node that default to fixed numbers (the dashboard agent's
    52365) or to a shared range (workers 10002-19999): free ones of its own, so that the
    head, the worker node and other Ray instances on this machine never collide."""
    return [f"--dashboard-agent-listen-port={_free_port()}", f"--dashboard-agent-grpc-port={_free_port()}",
            f"--metrics-export-port={_free_port()}", f"--runtime-env-agent-port={_free_port()}",
            f"--node-manager-port={_free_port()}", f"--object-manager-port={_free_port()}",
            "--min-worker-port=0", "--max-worker-port=0"]


@pytest.mark.slow
def test_two_nodes_on_one_machine_share_the_cells(tmp_path):
    """A head and a worker node (``ray start --address``); the cells run on both.

    It was flaky beside other Ray instances on the same machine (every cell on one node,
    then the driver could not reach the head): the cluster shared with every other Ray
    instance of the machine the token file of Ray's token authentication
    (``~/.ray/auth_token``: a ``ray start`` elsewhere replaces it, and the drivers here are
    then refused), ``/tmp/ray`` (its ``session_latest``) and fixed default ports (the
    dashboard agent's 52365, the worker range 10002-19999). Now it has a token of its own
    (``RAY_AUTH_TOKEN``), its own temporary folder (``--temp-dir`` and ``RAY_TMPDIR``) for
    every process of it, the drivers included, and free ports of its own, and the test
    waits until both nodes' CPUs are registered before it runs the sweep. Left outside the
    test's control: a ``ray stop`` run by someone else on the machine stops every Ray
    process, this test's included.
    """
    import secrets
    import shutil
    import tempfile

    ray_bin = str(Path(sys.executable).with_name("ray"))
    port = _free_port()
    from ray.util import get_node_ip_address

    addr = f"{get_node_ip_address()}:{port}"       # where ray start binds the head
    # short (Unix socket paths have a length limit) and unique to this test run
    temp = tempfile.mkdtemp(prefix="rt2n", dir="/tmp")
    # Ray 2.60's token authentication: a token of this cluster's own for every process of it
    # (the default token file ~/.ray/auth_token is shared by every Ray user of the machine)
    env = {**os.environ, "RAY_TMPDIR": temp, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    common = ["--num-cpus=1", "--block", "--disable-usage-stats", f"--temp-dir={temp}"]
    logs = [open(tmp_path / "head.log", "w"), open(tmp_path / "worker.log", "w")]
    procs = [subprocess.Popen([ray_bin, "start", "--head", f"--port={port}", "--include-dashboard=false",
                               f"--ray-client-server-port={_free_port()}", *common, *_node_ports()],
                              start_new_session=True, stdout=logs[0], stderr=subprocess.STDOUT, env=env)]
    try:
        assert _alive_nodes(addr, 1, env), ("the head node did not start: "
                                            + (tmp_path / "head.log").read_text()[-1500:])
        procs.append(subprocess.Popen([ray_bin, "start", f"--address={addr}", *common, *_node_ports()],
                                      start_new_session=True, stdout=logs[1], stderr=subprocess.STDOUT, env=env))
        assert _alive_nodes(addr, 2, env), ("the worker node did not join the head: "
                                            + (tmp_path / "worker.log").read_text()[-1500:])
        cfg = _write(tmp_path, {**TINY_ABS, "axes": {**TINY_ABS["axes"], "seed": [1000, 1001, 1002]}})
        out = tmp_path / "t.parquet"
        p = subprocess.run([sys.executable, "-m", "tirenet.cli", "sweep", "eval", str(cfg), "--out", str(out),
                            "--address", addr, "--no-progress"], cwd=ROOT, capture_output=True, text=True,
                           timeout=600, env=env)
        assert p.returncode == 0, p.stderr[-2000:]
        rows = read_table_rows(out)
        assert len(rows) == 18 and all(r["status"] == "ok" for r in rows)
        assert len({r["node"] for r in rows}) == 2, "the cells did not spread over both nodes"
        serial = _abs_serial(seeds=(1000, 1001, 1002))
        assert all(_same(r[m], serial[_key(r)][m]) for r in rows for m in ABS_METRICS)
    finally:
        for pr in reversed(procs):
            try:
                os.killpg(pr.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for pr in procs:
            try:
                pr.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(pr.pid, signal.SIGKILL)
        for f in logs:
            f.close()
        shutil.rmtree(temp, ignore_errors=True)


def test_cell_batches_keep_a_group_together_and_every_cell_once():
    from tirenet.sweep.engine import MAX_CELLS_PER_TASK, MAX_GROUP_PER_TASK, TASKS_PER_CPU, cell_batches

    def key(c):
        return tuple(sorted((k, repr(v)) for k, v in c.items() if k != "seed"))

    def check(todo, batches, cap):
        flat = [c for b in batches for c in b]
        assert sorted(map(repr, flat)) == sorted(repr(c) for _, c in todo)      # every cell once
        assert max(map(len, batches)) <= cap
        for b in batches:                                                         # one group per batch
            assert len({key(c) for c in b}) == 1

    # few groups (4 < 8 per CPU): each group of 20 seeds split evenly, at most 16 a batch
    sweep = parse_eval_sweep({"bench": "abs", "axes": {"case": ["dry_asphalt", "ice"], "seed": list(range(1000, 1020)),
                                                       "controller": ["bosch", "friction_aware"]}})
    todo = [(str(k), c) for k, c in enumerate(sweep.cells())]
    batches = cell_batches(todo, cpus=2)
    check(todo, batches, MAX_CELLS_PER_TASK)
    n_groups = len(todo) // 20
    assert n_groups < TASKS_PER_CPU * 2
    per = min(MAX_CELLS_PER_TASK, len(todo) // (TASKS_PER_CPU * 2))
    k = -(-20 // per)                                                         # batches a group, sizes within one
    assert [len(b) for b in batches] == [20 // k + (j < 20 % k) for j in range(k)] * n_groups
    assert [len(b) for b in cell_batches(todo, cpus=2, per_task=16)] == [10, 10] * n_groups   # even, not 16 + 4
    assert [len(b) for b in cell_batches(todo[:6], cpus=2)] == [1] * 6     # a tiny matrix: a cell per task

    # many groups (20 >= 8 per CPU): a group is one task, built once
    cases = ["dry_asphalt", "wet_asphalt", "gravel", "packed_snow", "ice"]
    sweep = parse_eval_sweep({"bench": "abs", "axes": {"case": cases, "seed": list(range(1000, 1020)),
                                                       "controller": ["bosch", "friction_aware"],
                                                       "v0_kmh": [60.0, 100.0]}})
    todo = [(str(k), c) for k, c in enumerate(sweep.cells())]
    batches = cell_batches(todo, cpus=2)
    check(todo, batches, MAX_GROUP_PER_TASK)
    n_groups = len(todo) // 20
    assert n_groups >= TASKS_PER_CPU * 2
    assert len(batches) == n_groups and {len(b) for b in batches} == {20}
    assert len({key(b[0]) for b in batches}) == n_groups                     # every group in one batch
    first = []                                                               # groups in the order of their first cell
    for _, c in todo:
        if key(c) not in first:
            first.append(key(c))
    assert [key(b[0]) for b in batches] == first

    # many groups, each larger than MAX_GROUP_PER_TASK: split evenly under the cap
    seeds = list(range(1000, 1000 + MAX_GROUP_PER_TASK + 6))
    sweep = parse_eval_sweep({"bench": "abs", "axes": {"case": cases, "seed": seeds,
                                                       "controller": ["bosch", "friction_aware"],
                                                       "v0_kmh": [60.0, 100.0]}})
    todo = [(str(k), c) for k, c in enumerate(sweep.cells())]
    batches = cell_batches(todo, cpus=2)
    check(todo, batches, MAX_GROUP_PER_TASK)
    n = MAX_GROUP_PER_TASK + 6
    assert [len(b) for b in batches] == [n - n // 2, n // 2] * (len(todo) // n)
