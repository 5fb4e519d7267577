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
