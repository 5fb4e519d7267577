"""Run a trained CNN road-surface classifier from its checkpoint, without torch.

A checkpoint is a folder ``checkpoints/<name>/`` with

- ``card.json``: what it is and how it was made (command, seed, data hash,
  classes, feature settings, metrics) and the SHA-256 of every file;
- ``model.safetensors``: the PyTorch weights (safe format, no pickle);
- ``model.onnx``: the exported inference graph (standardisation and softmax
  inside): inputs ``spectrogram`` (n, 32, 16) and ``conditions`` (n, 12: slip and
  log10 band levels; see :func:`~tirenet.classify.dataset.cnn_inputs`),
  output ``probabilities`` (n, k);
- ``fuzzy.json``: the paper's fuzzy classifier fitted on the same data.

:func:`read_card` validates the card and the files' hashes before anything is
loaded; :class:`OnnxSurfaceClassifier` runs ``model.onnx`` in ONNX Runtime (one
thread by default: two threads gave a 4 ms p99, field-notes).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Mapping

import numpy as np

from tirenet.classify.base import BaseSurfaceClassifier
from tirenet.classify.dataset import SIDE_NAMES, RevolutionDataset
from tirenet.tire.surfaces import SURFACES

__all__ = ["CARD_FORMAT", "CheckpointError", "read_card", "OnnxSurfaceClassifier", "sha256_file"]

CARD_FORMAT = "tirenet-checkpoint"
CARD_VERSION = 1
_REQUIRED = ("format", "version", "kind", "name", "command", "seed", "data", "classes",
             "features", "files", "sha256", "metrics")


class CheckpointError(ValueError):
    """A checkpoint folder or card is malformed; the message says what and where."""


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_card(folder: str | Path, *, kind: str = "surface-cnn", verify: bool = True) -> dict:
    """Read and validate ``<folder>/card.json`` (and the listed files' SHA-256).

    Raises
    ------
    CheckpointError
        Missing folder/card/file, invalid JSON, a missing key, wrong format, kind
        or version, classes outside the surface catalogue, or a hash mismatch.
    """
    folder = Path(folder)
    card_path = folder / "card.json"
    if not card_path.is_file():
        raise CheckpointError(f"{folder}: no card.json (is this a tirenet checkpoint folder?)")
    try:
        card = json.loads(card_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{card_path}: not valid JSON ({exc})") from None
    if not isinstance(card, dict):
        raise CheckpointError(f"{card_path}: the card must be a JSON object")
    missing = [k for k in _REQUIRED if k not in card]
    if missing:
        raise CheckpointError(f"{card_path}: missing key(s) {missing}")
    if card["format"] != CARD_FORMAT or card["version"] != CARD_VERSION:
        raise CheckpointError(f"{card_path}: format {card['format']!r} v{card['version']}, "
                              f"expected {CARD_FORMAT!r} v{CARD_VERSION}")
    if card["kind"] != kind:
        raise CheckpointError(f"{card_path}: kind {card['kind']!r}, expected {kind!r}")
    unknown = [c for c in card["classes"] if c not in SURFACES]
    if unknown:
        raise CheckpointError(f"{card_path}: classes not in the surface catalogue: {unknown}")
    for role, name in card["files"].items():
        p = folder / name
        if not p.is_file():
            raise CheckpointError(f"{folder}: file {name!r} ({role}) listed on the card is missing")
        if verify:
            want = card["sha256"].get(name)
            if want is None:
                raise CheckpointError(f"{card_path}: no sha256 recorded for {name!r}")
            got = sha256_file(p)
            if got != want:
                raise CheckpointError(f"{p}: SHA-256 {got[:12]}... does not match the card "
                                      f"({want[:12]}...): the file was changed or corrupted")
    return card


class OnnxSurfaceClassifier(BaseSurfaceClassifier):
    """The CNN classifier of a checkpoint, run by ONNX Runtime (no torch needed).

    Parameters
    ----------
    folder : path
        Checkpoint folder (see the module docstring).
    threads : int
        ONNX Runtime intra-op threads (1 by default).

    ``predict_proba(features)`` takes a :class:`~tirenet.classify.dataset.RevolutionDataset`
    or a mapping with ``spectrogram`` (n, 32, 16) and ``conditions`` (n, 12), the two
    outputs of :func:`~tirenet.classify.dataset.cnn_inputs`; returns (n, k).
    """

    def __init__(self, folder: str | Path, *, threads: int = 1) -> None:
        import onnxruntime as ort

        self.folder = Path(folder)
        self.card = read_card(self.folder)
        self.classes = list(self.card["classes"])
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(self.folder / self.card["files"]["onnx"]), opts,
                                            providers=["CPUExecutionProvider"])
        shape = self.card["features"]["spectrogram_shape"]
        self._shape = (int(shape[0]), int(shape[1]))
        self._n_cond = len(self.card["features"]["conditions"])

    def predict_proba(self, features: RevolutionDataset | Mapping[str, np.ndarray]) -> np.ndarray:
        if isinstance(features, RevolutionDataset):
            spec, cond = features.cnn_inputs()
        else:
            try:
                spec, cond = features["spectrogram"], features["conditions"]
            except (KeyError, TypeError):
                raise ValueError("features must be a RevolutionDataset or a mapping with "
                                 "'spectrogram' and 'conditions'") from None
        spec = np.ascontiguousarray(spec, dtype=np.float32)
        cond = np.ascontiguousarray(cond, dtype=np.float32)
        if spec.ndim == 2:
            spec, cond = spec[None], np.atleast_2d(cond)
        if spec.shape[1:] != self._shape or cond.shape != (spec.shape[0], self._n_cond):
            raise ValueError(f"expected spectrogram (n, {self._shape[0]}, {self._shape[1]}) and "
                             f"conditions (n, {self._n_cond}) [{', '.join(SIDE_NAMES)}]; got "
                             f"{spec.shape} and {cond.shape}")
        if not (np.all(np.isfinite(spec)) and np.all(np.isfinite(cond))):
            raise ValueError("spectrogram and conditions must be finite")
        return self.session.run(None, {"spectrogram": spec, "conditions": cond})[0]
