"""Common interface of road-surface classifiers (fuzzy now, a CNN later)."""

from __future__ import annotations

from typing import Protocol, Sequence, runtime_checkable

import numpy as np

__all__ = ["SurfaceClassifier", "BaseSurfaceClassifier"]


@runtime_checkable
class SurfaceClassifier(Protocol):
    """Anything that maps per-revolution inputs to surface-class probabilities.

    ``classes`` are catalogue surface names (:mod:`tirenet.tire.surfaces`);
    ``predict_proba(features)`` returns an (n, len(classes)) array whose rows sum to 1.
    What ``features`` is depends on the classifier (a band-level table for the fuzzy
    classifier, spectrograms for a CNN); each documents it.
    """

    classes: Sequence[str]

    def predict_proba(self, features) -> np.ndarray: ...

    def predict(self, features) -> np.ndarray: ...


class BaseSurfaceClassifier:
    """Mix-in giving ``predict`` (arg-max of ``predict_proba``) and ``score``."""

    classes: list[str]

    def predict_proba(self, features) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def predict(self, features) -> np.ndarray:
        """Most probable class name per row."""
        p = self.predict_proba(features)
        return np.asarray(self.classes, dtype=object)[np.argmax(p, axis=1)]

    def score(self, features, labels) -> float:
        """Accuracy against ``labels`` (class names)."""
        labels = np.asarray(labels, dtype=object)
        return float(np.mean(self.predict(features) == labels)) if len(labels) else float("nan")
