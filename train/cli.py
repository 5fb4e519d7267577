"""The training and export jobs as subcommands of the ``tirenet`` command.

``tirenet train classifier ...``, ``tirenet train policy ...`` and ``tirenet export ...`` run
exactly what ``python -m train.classifier``, ``python -m train.policy`` and
``python -m train.export`` run, with the same options; ``tirenet sweep train`` runs training
sweeps (:mod:`train.sweep`) (``tirenet train classifier --help``
shows them). Registered through the ``tirenet.commands`` entry point in pyproject.toml: the
core ``tirenet`` package never imports ``train``. The job modules (torch, stable-baselines3)
are imported only when a job runs, so ``tirenet --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["JOBS", "register"]


def _classifier(argv: list[str]) -> Any:
    return importlib.import_module("train.classifier").cli(argv, prog="tirenet train classifier")


def _policy(argv: list[str]) -> Any:
    return importlib.import_module("train.policy").main(argv, prog="tirenet train policy")


def _export(argv: list[str]) -> Any:
    mod = importlib.import_module("train.export")
    return mod.main(mod.get_args_parser(prog="tirenet export").parse_args(argv))


JOBS: dict[str, tuple[Callable[[list[str]], Any], str]] = {
    "classifier": (_classifier, "train the CNN road-surface classifier (and the fuzzy one) on a rig "
                                "file or simulated runs; writes a checkpoint folder with its card"),
    "policy": (_policy, "train a PPO/SAC ABS or ESC policy (stable-baselines3) and export its ONNX "
                        "actor; writes a checkpoint folder with its card"),
}
"""``tirenet train <job>``: the function that runs it on its own argument list, and its help."""

EXPORT_HELP = "re-export a CNN checkpoint to ONNX and check it against PyTorch"


def _passthrough(sub, name: str, help_text: str, run: Callable[[list[str]], Any],
                 module: str) -> None:
    p = sub.add_parser(name, help=help_text, add_help=False, prefix_chars="\0",
                       description=f"{help_text}. Options: as 'python -m {module} --help' "
                                   f"(run 'tirenet ... {name} --help' for them).")
    p.add_argument("job_args", nargs=argparse.REMAINDER, metavar="...",
                   help=f"the options of python -m {module} (listed by --help after {name!r})")

    def func(args: argparse.Namespace) -> int:
        run(list(args.job_args))
        return 0

    p.set_defaults(func=func)


def register(sub: Any, _jobs: Sequence[str] | None = None) -> None:
    """Add ``train`` (with its jobs) and ``export`` to the ``tirenet`` subcommands ``sub``."""
    t = sub.add_parser("train", help="train a classifier or a policy (python -m train.*)",
                       description="Training jobs; each takes the options of its python -m "
                                   "train.<job> entry point ('tirenet train <job> --help').")
    tsub = t.add_subparsers(dest="job", required=True, metavar="JOB")
    for name, (run, help_text) in JOBS.items():
        _passthrough(tsub, name, help_text, run, f"train.{name}")
    _passthrough(sub, "export", EXPORT_HELP, _export, "train.export")
    if "sweep" in sub.choices:      # tirenet sweep train (train.sweep imports Ray only when it runs)
        importlib.import_module("train.sweep").register(sub)
