"""Shared command-line plumbing: the one error path and the argparse value types.

Used by :mod:`tirenet.cli` and the subcommand modules (:mod:`tirenet.sensing.cli`, plugins);
it imports no subcommand, so every subcommand module can import it without an import circle.
"""

from __future__ import annotations

import argparse
import sys

from tirenet.errors import TirenetError

__all__ = ["USER_ERRORS", "report_error", "ArgumentParser", "run_parsed", "run_guarded", "int_at_least",
           "finite_float", "int_in_range", "float_in_range", "surface_name"]

# ---- the one error path of the command line ---------------------------------------------
# A user error (a bad option, file or value) ends every command the same way: one line
# ``tirenet: error: <what>`` on stderr and exit code 2, never a traceback. User errors are
# tirenet's own exception types (tirenet.errors: every input check of the library raises
# one, the .tir reader's TirFormatError and the estimators' EstimationInputError among them)
# and the OS's "no such file / not allowed" errors; anything else (a bare ValueError from
# numpy, a KeyError, ...) is a bug and keeps its traceback.
USER_ERRORS = (TirenetError, FileNotFoundError, IsADirectoryError, NotADirectoryError,
               PermissionError)
"""The exceptions the command line reports as user errors (exit 2, one line)."""


def report_error(message: str) -> int:
    """Print ``tirenet: error: <message>`` (one line) on stderr and return the exit code 2."""
    text = " ".join(str(message).split())  # one line, whatever the message held
    print(f"tirenet: error: {text}", file=sys.stderr)
    return 2


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose usage errors have the CLI's one-line format (exit 2).

    The message names the subcommand and the option, e.g. ``tirenet: error: bench table3:
    argument --n-points: must be an integer >= 1, got '0' (see 'tirenet bench table3 --help')``.
    """

    def error(self, message: str):  # noqa: D102 (argparse API)
        sub = self.prog.split(" ", 1)[1] if " " in self.prog else ""
        report_error(f"{sub + ': ' if sub else ''}{message} (see '{self.prog} --help')")
        raise SystemExit(2)


def _missing_extra(exc: ModuleNotFoundError) -> int:
    """One line naming the pip extra for a missing optional dependency; any other missing
    module (a broken install, a bug) is re-raised with its traceback."""
    from tirenet.extras import missing_extra

    err = missing_extra(exc)
    if err is None:
        raise exc
    return report_error(str(err))


def run_parsed(args: argparse.Namespace) -> int:
    """Run a parsed command; a user error (:data:`USER_ERRORS`) becomes one line and exit 2,
    as does a missing optional dependency (the line names its extra, :mod:`tirenet.extras`)."""
    try:
        return int(args.func(args) or 0)
    except USER_ERRORS as exc:
        return report_error(str(exc) or type(exc).__name__)
    except ModuleNotFoundError as exc:
        return _missing_extra(exc)


def run_guarded(func, *args) -> int:
    """Run ``func(*args)`` as a command (a ``python -m`` entry point): exit code 0, or one line
    and 2 on a user error (:data:`USER_ERRORS`) or a missing extra, as ``tirenet`` does."""
    try:
        func(*args)
        return 0
    except USER_ERRORS as exc:
        return report_error(str(exc) or type(exc).__name__)
    except ModuleNotFoundError as exc:
        return _missing_extra(exc)


def int_at_least(lo: int):
    """An argparse ``type``: an integer >= ``lo``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}")
        return v
    return parse


def finite_float(lo: float | None = None, *, strict: bool = False):
    """An argparse ``type``: a finite number (>= ``lo``, or > ``lo`` with ``strict``)."""
    import math

    need = "a finite number" + ("" if lo is None else f" {'>' if strict else '>='} {lo:g}")

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {need}, got {text!r}") from None
        if not math.isfinite(v) or (lo is not None and (v <= lo if strict else v < lo)):
            raise argparse.ArgumentTypeError(f"must be {need}, got {text!r}")
        return v
    return parse


def int_in_range(lo: int, hi: int):
    """An argparse ``type``: an integer in ``[lo, hi]`` (a physical or memory limit)."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be an integer in [{lo}, {hi}], got {text!r}")
        return v
    return parse


def float_in_range(lo: float, hi: float, *, strict_lo: bool = False):
    """An argparse ``type``: a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``strict_lo``)."""
    import math

    need = f"a number in {'(' if strict_lo else '['}{lo:g}, {hi:g}]"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {need}, got {text!r}") from None
        if not (math.isfinite(v) and (v > lo if strict_lo else v >= lo) and v <= hi):
            raise argparse.ArgumentTypeError(f"must be {need}, got {text!r}")
        return v
    return parse


def surface_name(text: str) -> str:
    """An argparse ``type``: a name of the road-surface catalogue."""
    from tirenet.tire.surfaces import SURFACES

    if text not in SURFACES:
        raise argparse.ArgumentTypeError(f"unknown surface {text!r}; known: {', '.join(SURFACES)}")
    return text
