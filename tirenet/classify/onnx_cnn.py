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

from pathlib import Path
from typing import Mapping

import numpy as np

from tirenet.checkpoint import CARD_FORMAT, CheckpointError, sha256_file
from tirenet.checkpoint import read_card as _read_card
from tirenet.classify.base import BaseSurfaceClassifier
from tirenet.classify.dataset import SIDE_NAMES, RevolutionDataset
from tirenet.tire.surfaces import SURFACES

__all__ = ["CARD_FORMAT", "CheckpointError", "read_card", "OnnxSurfaceClassifier", "sha256_file"]

CARD_VERSION = 1
_REQUIRED = ("format", "version", "kind", "name", "command", "seed", "data", "classes",
             "features", "files", "sha256", "metrics")


def read_card(folder: str | Path, *, kind: str = "surface-cnn", verify: bool = True) -> dict:
    """Read and validate ``<folder>/card.json`` (and the listed files' SHA-256).

    The checks shared by every checkpoint (:func:`tirenet.checkpoint.read_card`), plus:
    the classes are catalogue surfaces.

    Raises
    ------
    CheckpointError
        Missing folder/card/file, invalid JSON, a missing key, wrong format, kind
        or version, classes outside the surface catalogue, or a hash mismatch.
    """
    card = _read_card(folder, kind=kind, version=CARD_VERSION, required=_REQUIRED, verify=verify)
    where = Path(folder) / "card.json"
    classes = card["classes"]
    if not (isinstance(classes, list) and classes and all(isinstance(c, str) for c in classes)):
        raise CheckpointError(f"{where}: 'classes' must be a non-empty list of surface names")
    feats = card["features"]
    if not (isinstance(feats, dict) and "spectrogram_shape" in feats and "conditions" in feats):
        raise CheckpointError(f"{where}: 'features' must give spectrogram_shape and conditions")
    if "onnx" not in card["files"]:
        raise CheckpointError(f"{where}: 'files' must name the 'onnx' model")
    unknown = [c for c in classes if c not in SURFACES]
    if unknown:
        raise CheckpointError(f"{Path(folder) / 'card.json'}: classes not in the surface catalogue: {unknown}")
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
