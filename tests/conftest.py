"""Test configuration: a deterministic hypothesis profile in CI (CI=true).

Locally hypothesis explores new examples each run (and stores failures); in CI the
examples are derived from the test itself, so a run is repeatable and a failure
reproduces from the log.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


# --- shared data -------------------------------------------------------------------------
# Real inputs nobody in this project wrote (public .tir files, a real drive's CAN/IMU/GNSS)
# live outside the repository, in the workplace's shared/data folder beside the clone. One
# setting finds them: the environment variable TIRENET_SHARED_DATA, defaulting to
# ../shared/data relative to the repository root. A test that needs them fails (never skips)
# when they are missing, so CI cannot pass by not looking.

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[1]
from tirenet.shared_data import SHARED_DATA_ENV, shared_data_dir  # noqa: E402,F401


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path of the shared data folder; fails the test when it is not there."""
    path = shared_data_dir()
    if not path.is_dir():
        pytest.fail(
            f"shared data folder {path} not found: set {SHARED_DATA_ENV} to the folder that "
            "holds tir-wild/ and real/ (tests that need it fail rather than skip)"
        )
    return path
