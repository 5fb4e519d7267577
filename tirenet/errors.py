"""The exception types tirenet raises for bad input (one module, one small hierarchy).

Every error a user can cause with a bad file, argument or configuration is one of these.
They subclass the built-in exception a user's script would already catch, so existing
``except ValueError`` / ``except OSError`` clauses keep working, and they share the base
:class:`TirenetError`, which the ``tirenet`` command line turns into a one-line
``tirenet: error: ...`` message with exit code 2 (never a traceback).

- :class:`InputError` (``ValueError``): a bad argument or array (NaN, out of range,
  wrong shape, unknown name);
- :class:`ConfigError` (an :class:`InputError`): a bad configuration value, checked when
  the object is constructed (the environments);
- :class:`FileFormatError` (``ValueError``): a file that is readable but malformed;
- :class:`RigFormatError` (a :class:`FileFormatError`): a malformed rig file, run or
  channel mapping (:mod:`tirenet.sensing.rigdata`);
- :class:`CheckpointError` (a :class:`FileFormatError`): a malformed checkpoint folder,
  card or model file (:mod:`tirenet.checkpoint`);
- :class:`UnreadableFileError` (a :class:`FileFormatError` **and** an ``OSError``): a file
  its third-party reader (h5py, asammdf) cannot open or read: corrupt, truncated, of
  another format; :class:`RigFileUnreadable` is the rig-file one (also a
  :class:`RigFormatError`);
- :class:`MissingExtraError` (an ``ImportError``): an optional dependency a command needs is
  not installed; the message names the pip extra that brings it (``tirenet[train]``).

Every message names the file, key or argument and the offending value. The ``.tir``
reader's :class:`tirenet.tire.tir.TirFormatError` is a :class:`FileFormatError` and the
estimators' :class:`tirenet.estimation.EstimationInputError` an :class:`InputError`. A bare
``ValueError`` is not a tirenet input error: the command line shows its traceback (a bug).
"""

from __future__ import annotations

__all__ = ["TirenetError", "InputError", "ConfigError", "FileFormatError", "RigFormatError",
           "RigFileUnreadable", "CheckpointError", "UnreadableFileError", "MissingExtraError",
           "parse_json_bytes"]


class TirenetError(Exception):
    """Base of every tirenet error caused by bad input (never raised itself)."""


class InputError(TirenetError, ValueError):
    """A bad argument value or array; the message names the argument and the value."""


class ConfigError(InputError):
    """A bad configuration value (checked when the object is constructed)."""


class FileFormatError(TirenetError, ValueError):
    """A file (or the dict read from it) is malformed; the message names the file and key."""


class RigFormatError(FileFormatError):
    """A rig file, run or channel mapping is malformed; the message names file, run and field."""


class CheckpointError(FileFormatError):
    """A checkpoint folder, card or model file is malformed; the message says what and where."""


class MissingExtraError(TirenetError, ImportError):
    """An optional dependency is not installed; the message names the pip extra to install.

    Also an ``ImportError`` (``name`` is the missing module), so ``except ImportError``
    clauses keep working.
    """


class UnreadableFileError(FileFormatError, OSError):
    """A file that its reader (h5py, asammdf, ...) cannot open or read: corrupt, truncated or
    of another format. Both a ``ValueError`` and an ``OSError`` (what the reader raised)."""

    def __str__(self) -> str:  # OSError would format (errno, strerror) pairs
        return str(self.args[0]) if self.args else ""


class RigFileUnreadable(UnreadableFileError, RigFormatError):
    """A rig (HDF5) or import (CSV, MDF) file that cannot be read at all."""


def parse_json_bytes(path, data: bytes, error: type[FileFormatError] = FileFormatError):
    """``json.loads`` of a file's bytes, every decoding problem as ``error`` naming the file.

    Parameters
    ----------
    path : str or pathlib.Path
        The file the bytes came from (for the message).
    data : bytes
        Its content.
    error : type
        The :class:`FileFormatError` subclass to raise (e.g. :class:`CheckpointError`).

    Raises
    ------
    FileFormatError
        (of type ``error``) not UTF-8, not JSON, or nested too deeply to parse.
    """
    import json

    try:
        return json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not valid JSON (not UTF-8 text: {exc})") from None
    except json.JSONDecodeError as exc:
        raise error(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise error(f"{path}: not valid JSON (nested too deeply)") from None
