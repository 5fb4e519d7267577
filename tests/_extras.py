"""Tests that need an optional extra: skipped where it is missing, failed in CI.

The default suite runs on the base install plus the ``test`` extra (no torch). Tests of
training and export need the ``train`` extra (torch, stable-baselines3, ONNX export): they
call :func:`require_train`, which skips them when it is missing, unless
``TIRENET_REQUIRE_TRAIN=1`` (set by ``.ci/run``, which installs torch first), where a
missing module fails the test instead, so CI cannot pass by skipping them.
"""

from __future__ import annotations

import importlib
import os

import pytest

TRAIN_MODULES = ("torch", "safetensors", "onnx", "onnxscript", "stable_baselines3")
REQUIRE_ENV = "TIRENET_REQUIRE_TRAIN"


def require_train(modules: tuple[str, ...] = TRAIN_MODULES, *, module_level: bool = False) -> None:
    """Skip the calling test (or module) unless ``modules`` import; fail instead in CI."""
    for mod in modules:
        try:
            importlib.import_module(mod)
        except ImportError as exc:
            if os.environ.get(REQUIRE_ENV) == "1":
                pytest.fail(f"{mod} is missing but {REQUIRE_ENV}=1 ({exc})", pytrace=False)
            pytest.skip(f"needs the train extra ({mod}): pip install 'tirenet[train]'",
                        allow_module_level=module_level)
