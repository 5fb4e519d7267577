"""Rule-based controllers (no gymnasium import)."""

from tirenet.control.abs import (
    BoschABS,
    BoschParams,
    FrictionAwareABS,
    Measurements,
    PeakMap,
    Phase,
)

__all__ = ["BoschABS", "BoschParams", "FrictionAwareABS", "Measurements", "PeakMap", "Phase"]
