"""Vehicle models (no gymnasium import): straight-line braking with brake hydraulics."""

from tirenet.vehicle.brakes import BrakeHydraulics, BrakeParams
from tirenet.vehicle.longitudinal import (
    G_MPS2,
    LongitudinalVehicle,
    RoadProfile,
    StoppingBound,
    TireTable,
    VehicleParams,
    load_tire,
    stopping_bound,
    vehicle_peak_decel,
)

__all__ = [
    "G_MPS2",
    "BrakeHydraulics",
    "BrakeParams",
    "LongitudinalVehicle",
    "RoadProfile",
    "StoppingBound",
    "TireTable",
    "VehicleParams",
    "load_tire",
    "stopping_bound",
    "vehicle_peak_decel",
]
