"""Road-surface classifiers on intelligent-tire features, with one common interface."""

from tirenet.classify.base import BaseSurfaceClassifier, SurfaceClassifier
from tirenet.classify.fuzzy import FuzzyClassifier, FuzzyRules

__all__ = ["SurfaceClassifier", "BaseSurfaceClassifier", "FuzzyClassifier", "FuzzyRules"]
