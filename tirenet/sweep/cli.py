"""``tirenet sweep eval ...`` (and the place where ``train`` adds ``tirenet sweep train``).

Only argparse here: Ray, pyarrow and the benches are imported when a sweep runs, so
``tirenet --help`` stays fast (``benchmarks/bench_cli_help.py``).
"""

from __future__ import annotations

import argparse
from typing import Any

from tirenet.clikit import finite_float, int_at_least

__all__ = ["add_sweep_command", "sweep_subparsers"]

ADDRESS_HELP = ("join a running Ray cluster at ADDR (HOST:6379, or 'auto' for the one started on this "
                "machine with 'ray start --head'); default: a local Ray instance on this machine")


def _cmd_sweep_eval(args: argparse.Namespace) -> int:
    from tirenet.sweep.config import load_eval_sweep
    from tirenet.sweep.engine import run_eval_sweep

    sweep = load_eval_sweep(args.config)
    s = run_eval_sweep(sweep, args.out, address=args.address, workers=args.workers, serial=args.serial,
                       progress=not args.no_progress, allow_mixed_versions=args.allow_mixed_versions,
                       flush_s=args.flush_s)
    print(f"{sweep.name}: {s.n_cells} cells, {s.n_skipped} already in the table, {s.n_ok} run now, "
          f"{s.n_failed} failed; {s.n_rows} rows in {s.path} ({s.wall_s:.1f} s)")
    return 1 if s.n_failed else 0


def add_sweep_command(sub: Any) -> None:
    """Add ``sweep`` (with ``eval``) to the ``tirenet`` subcommands ``sub``."""
    sw = sub.add_parser("sweep", help="evaluation matrices and training runs as Ray tasks (local or a cluster)",
                        description="Sweeps on Ray: 'sweep eval' runs an evaluation matrix into a Parquet "
                                    "table; 'sweep train' (from the train package) runs training seeds x "
                                    "configs and an optional Ray Tune search. Needs the 'sweep' extra.")
    ssub = sw.add_subparsers(dest="sweep_job", required=True, metavar="JOB")
    ev = ssub.add_parser(
        "eval", help="an evaluation matrix (axes and values in one YAML file) into one Parquet table",
        description="Run every cell of the matrix in CONFIG (bench abs, esc or cmbs; see tirenet.sweep.config) "
                    "as Ray tasks, one row per cell in the Parquet table --out. Resumable: cells already in "
                    "the table are skipped. A failing cell is retried, then recorded with its error. Exit "
                    "code 1 when a cell failed.")
    ev.add_argument("config", help="the sweep's YAML file")
    ev.add_argument("--out", required=True, help="the Parquet table (created or resumed)")
    ev.add_argument("--address", default=None, metavar="ADDR", help=ADDRESS_HELP)
    ev.add_argument("--workers", type=int_at_least(1), default=None, metavar="N",
                    help="CPUs of the local Ray instance (default: all cores); with --address, the cap on "
                         "cells in flight")
    ev.add_argument("--serial", action="store_true", help="run the cells in this process, without Ray")
    ev.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    ev.add_argument("--allow-mixed-versions", action="store_true",
                    help="resume a table whose rows came from another code version")
    ev.add_argument("--flush-s", type=finite_float(0.0), default=5.0, metavar="S",
                    help="seconds between journal writes (default 5; 0: after every cell); a killed sweep "
                         "loses at most the cells of the last S seconds")
    ev.set_defaults(func=_cmd_sweep_eval)


def sweep_subparsers(sub: Any) -> Any:
    """The subparsers of ``tirenet sweep`` (for a plugin that adds a job, e.g. ``train``)."""
    parser = sub.choices.get("sweep")
    if parser is None:
        raise RuntimeError("the tirenet parser has no 'sweep' command")
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action
    raise RuntimeError("'tirenet sweep' has no subcommands")  # pragma: no cover
