"""Optional dependencies: which pip extra of tirenet brings which module.

The base install (``pip install tirenet``) runs the estimators, the benches, the rig tools
and every shipped ONNX model (onnxruntime); the extras add the rest:

==========  ==============================================================  ===========================
extra       modules                                                         needed by
==========  ==============================================================  ===========================
``train``   torch, safetensors, onnx, onnxscript, stable_baselines3, yaml,  training and export
            tensorboard                                                     (``tirenet train``, ``export``)
``envs``    highway_env                                                     ``tirenet/CMBS-v0``, ``eval cmbs``
``mdf``     asammdf                                                         ``rig import`` of MDF files
==========  ==============================================================  ===========================

A command that needs a missing one raises :class:`~tirenet.errors.MissingExtraError`
(:func:`require`), or its ``ModuleNotFoundError`` is turned into one
(:func:`missing_extra`), so the command line prints one line naming the extra instead of a
traceback. Install torch before ``tirenet[train]`` from the index of the build you want:
a plain ``torch`` requirement resolves to the multi-GB CUDA build on PyPI
(:data:`TORCH_HINT`).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable

from tirenet.errors import MissingExtraError

__all__ = ["EXTRA_OF", "TORCH_HINT", "require", "missing_extra"]

EXTRA_OF: dict[str, str | None] = {
    "torch": "train", "safetensors": "train", "onnx": "train", "onnxscript": "train",
    "stable_baselines3": "train", "yaml": "train", "tensorboard": "train",
    "highway_env": "envs", "asammdf": "mdf",
    "onnxruntime": None,   # a base dependency: a broken or partial install
}
"""Top-level module -> the tirenet extra that installs it (None: a base dependency)."""

_PIP_NAME = {"yaml": "pyyaml", "highway_env": "highway-env", "stable_baselines3": "stable-baselines3"}

TORCH_HINT = ("install torch first: CPU build 'pip install torch==2.13.0 --index-url "
              "https://download.pytorch.org/whl/cpu', GPU build: the command for your CUDA "
              "version at https://pytorch.org/get-started/locally/")
"""How to get torch without pulling the CUDA build by accident (README, "Install")."""


def _message(module: str, purpose: str | None) -> str:
    extra = EXTRA_OF.get(module)
    pip = _PIP_NAME.get(module, module)
    what = f"{purpose} needs" if purpose else "needs"
    if extra is None:
        return (f"{what} {pip}, a dependency of tirenet that is not installed: "
                f"pip install {pip} (or reinstall tirenet)")
    text = f"{what} {pip}, which is not installed: pip install 'tirenet[{extra}]'"
    if extra == "train":
        text += f" ({TORCH_HINT})"
    return text


def require(modules: str | Iterable[str], purpose: str) -> None:
    """Import ``modules`` (top-level names) or raise :class:`MissingExtraError` naming the extra.

    Parameters
    ----------
    modules : str or iterable of str
        Module names, e.g. ``("torch", "onnx")``.
    purpose : str
        What needs them, for the message (``"tirenet train classifier"``).

    Raises
    ------
    MissingExtraError
        The first module that cannot be imported; ``name`` is the module.
    """
    for mod in [modules] if isinstance(modules, str) else list(modules):
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            err = missing_extra(exc, purpose)
            if err is None:   # a module of the package itself is missing: a broken install
                raise
            raise err from None


def missing_extra(exc: ModuleNotFoundError, purpose: str | None = None) -> MissingExtraError | None:
    """The :class:`MissingExtraError` for a ``ModuleNotFoundError`` of an optional
    dependency (:data:`EXTRA_OF`), or None when the missing module is not one of them."""
    top = (exc.name or "").split(".")[0]
    if top not in EXTRA_OF:
        return None
    return MissingExtraError(_message(top, purpose), name=top)
