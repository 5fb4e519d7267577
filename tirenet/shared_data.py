"""Where the shared data are: real inputs nobody in this project wrote.

Public ``.tir`` files from other projects (``tir-wild/``) and a real drive's CAN, IMU and
GNSS (``real/comma2k19/``) live outside the repository, in the workplace's ``shared/data``
folder beside the clone; they are read from there, never copied into the project. One
setting finds them: the environment variable ``TIRENET_SHARED_DATA``; without it
``<repository>/../shared/data`` (a source checkout or ``pip install -e``), else
``./../shared/data`` beside the current directory (a non-editable install run from the
clone), else ``./shared/data``. Where the files come from: the README, "Shared data".
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Final

from tirenet.errors import InputError

__all__ = ["SHARED_DATA_ENV", "shared_data_dir", "require_shared_data"]

SHARED_DATA_ENV: Final = "TIRENET_SHARED_DATA"
_REPO_ROOT: Final = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """The shared data folder: ``$TIRENET_SHARED_DATA``, else the first existing of
    ``<repo>/../shared/data``, ``./../shared/data`` and ``./shared/data`` (the first when
    none exists, for the error message)."""
    env = os.environ.get(SHARED_DATA_ENV)
    if env:
        return Path(env)
    candidates = [_REPO_ROOT.parent / "shared" / "data", Path.cwd().parent / "shared" / "data",
                  Path.cwd() / "shared" / "data"]
    return next((c for c in candidates if c.is_dir()), candidates[0])


def require_shared_data(sub: str = "") -> Path:
    """``shared_data_dir() / sub``, or an :class:`~tirenet.errors.InputError` naming the
    setting when it is not there."""
    path = shared_data_dir() / sub
    if not path.exists():
        raise InputError(f"shared data {path} not found: set {SHARED_DATA_ENV} to the folder "
                         "that holds tir-wild/ and real/ (README, \"Shared data\": what they are "
                         "and where they come from)")
    return path
