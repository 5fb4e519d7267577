"""Friction estimation: batch LM fit, the paper's real-time scheme, fusion.

Public names: :func:`fit_brush`, :class:`BrushFit`, :class:`RealtimeEstimator`,
:class:`Estimate`, :class:`MFEstimator` (the Magic Formula friction-scale fit on the car's
nominal tire; functional core :func:`mf_init` / :func:`mf_update`),
:class:`FrictionFusion` (functional core :func:`fusion_step`),
:class:`VehicleStateEstimator` (sensor readings -> speed, slips, loads, forces, sideslip;
the observer blocks are in :mod:`tirenet.estimation.observers`).
"""

from tirenet.estimation._validate import EstimationInputError
from tirenet.estimation.fit import MODES, BrushFit, fit_brush
from tirenet.estimation.fusion import (
    FrictionFusion,
    FusionOutput,
    FusionParams,
    class_friction_map,
    fusion_init,
    fusion_step,
)
from tirenet.estimation.mf_estimator import (MF_MODES, MFEstimate, MFEstimator, MFState,
                                             mf_init, mf_update)
from tirenet.estimation.realtime import PAPER_SLIP_THRESHOLDS, Estimate, RealtimeEstimator
from tirenet.estimation.vehicle_state import SensorFrame, StateEstimate, VehicleStateEstimator

__all__ = [
    "EstimationInputError",
    "MODES",
    "BrushFit",
    "fit_brush",
    "Estimate",
    "RealtimeEstimator",
    "PAPER_SLIP_THRESHOLDS",
    "MF_MODES",
    "MFEstimate",
    "MFEstimator",
    "MFState",
    "mf_init",
    "mf_update",
    "FrictionFusion",
    "FusionOutput",
    "FusionParams",
    "class_friction_map",
    "fusion_init",
    "fusion_step",
    "VehicleStateEstimator",
    "SensorFrame",
    "StateEstimate",
]
