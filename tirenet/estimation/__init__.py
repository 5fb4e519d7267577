"""Friction estimation: batch LM fit, the paper's real-time scheme.

Public names: :func:`fit_brush`, :class:`BrushFit`, :class:`RealtimeEstimator`,
:class:`Estimate`.
"""

from tirenet.estimation.fit import MODES, BrushFit, fit_brush
from tirenet.estimation.realtime import PAPER_SLIP_THRESHOLDS, Estimate, RealtimeEstimator

__all__ = [
    "MODES",
    "BrushFit",
    "fit_brush",
    "Estimate",
    "RealtimeEstimator",
    "PAPER_SLIP_THRESHOLDS",
]
