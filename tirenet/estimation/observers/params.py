"""Design data of the car the observers know (:class:`ObserverParams`) and the kernels' view
of it (:class:`CarDesign`, a named tuple of floats read by field name)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from tirenet.tire import tables as _tables
from tirenet.tire.magic_formula import MagicFormula
from tirenet.tire.tables import TireModelStack
from tirenet.tire.tir import SAMPLE_TIR_61
from tirenet.vehicle.longitudinal import G_MPS2
from tirenet.vehicle.presets import CarPreset, get_preset
from tirenet.vehicle.two_track import PlanarParams
from tirenet.errors import InputError

DEG = math.pi / 180.0
MU_GRID = (0.08, 0.15, 0.25, 0.35, 0.5, 0.65, 0.8, 1.0, 1.2)
"""Friction scales (MF ``mu_scale`` relative to the ``.tir`` file) of the EKF's tire tables."""


class CarDesign(NamedTuple):
    """The numba kernels' view of :class:`ObserverParams` (floats, SI units), built by
    :meth:`ObserverParams.design` and read by field name (``prm.mass_kg``).

    ``mass_kg``, ``yaw_inertia_kgm2``; ``cg_to_front_m``, ``cg_to_rear_m`` the CG to axle
    distances; ``track_front_m``, ``track_rear_m``; ``cg_height_m``; ``rolling_radius_m``
    (:meth:`ObserverParams.radius`); ``wheel_inertia_kgm2``; ``brake_gain_front_nm_per_pa``,
    ``brake_gain_rear_nm_per_pa`` the brake torque per pressure of a wheel of each axle;
    ``roll_share_front`` [-] the front axle's share of the roll stiffness;
    ``roll_gradient``, ``pitch_gradient`` [rad per m/s^2]; ``g_mps2`` gravity;
    ``static_axle_load_front_n``, ``static_axle_load_rear_n``; ``v_guard_mps`` the speed
    floor of the slip definitions; ``steering_ratio`` [-] (steering-wheel per road-wheel
    angle); ``tooth_angle_rad`` the angle between two teeth of the wheel-speed encoder
    ring (``2*pi / wheel_teeth``); ``drag_coef_kg_per_m`` ``0.5 * air density * drag
    area`` (drag force ``drag_coef_kg_per_m * v^2``); ``rolling_resistance`` [-] the
    rolling-resistance coefficient.
    """

    mass_kg: float
    yaw_inertia_kgm2: float
    cg_to_front_m: float
    cg_to_rear_m: float
    track_front_m: float
    track_rear_m: float
    cg_height_m: float
    rolling_radius_m: float
    wheel_inertia_kgm2: float
    brake_gain_front_nm_per_pa: float
    brake_gain_rear_nm_per_pa: float
    roll_share_front: float
    roll_gradient: float
    pitch_gradient: float
    g_mps2: float
    static_axle_load_front_n: float
    static_axle_load_rear_n: float
    v_guard_mps: float
    steering_ratio: float
    tooth_angle_rad: float
    drag_coef_kg_per_m: float
    rolling_resistance: float


@dataclass(frozen=True)
class ObserverParams:
    """Design data of the car, as the control unit knows it.

    ``roll_gradient`` / ``pitch_gradient`` [rad per m/s^2] are the quasi-static body roll
    per lateral and pitch per longitudinal acceleration (defaults those of
    :class:`tirenet.vehicle.sensors.BodyAttitudeModel`). ``rolling_radius_m`` None: the
    tire's, as :class:`~tirenet.vehicle.two_track.TwoTrackVehicle` computes it.
    ``wheel_teeth``: teeth of the wheel-speed encoder rings (48, the default
    :class:`tirenet.vehicle.sensors.WheelSpeedSpec`): sets the age of a wheel-speed
    reading at low speed (:func:`wheel_reading_lag`).
    """

    planar: PlanarParams = field(default_factory=PlanarParams)
    tir_path: str = str(SAMPLE_TIR_61)
    rolling_radius_m: float | None = None
    roll_gradient: float = 4.0 * DEG / G_MPS2
    pitch_gradient: float = 1.5 * DEG / G_MPS2
    wheel_teeth: int = 48

    def __post_init__(self) -> None:
        if not (isinstance(self.wheel_teeth, (int, np.integer)) and self.wheel_teeth >= 4):
            raise InputError(f"ObserverParams.wheel_teeth must be an integer >= 4, got {self.wheel_teeth}")

    def radius(self) -> float:
        if self.rolling_radius_m is not None:
            return float(self.rolling_radius_m)
        return float(self.planar.vehicle.rolling_radius_m(MagicFormula.from_tir(self.tir_path)))

    def design(self) -> CarDesign:
        """The numba kernels' view of the design data (:class:`CarDesign`)."""
        p, v = self.planar, self.planar.vehicle
        fzf0, fzr0 = v.static_axle_loads_n
        return CarDesign(
            mass_kg=float(v.mass_kg), yaw_inertia_kgm2=float(p.yaw_inertia_kgm2),
            cg_to_front_m=float(v.cg_to_front_m), cg_to_rear_m=float(v.cg_to_rear_m),
            track_front_m=float(p.track_front_m), track_rear_m=float(p.track_rear_m),
            cg_height_m=float(v.cg_height_m), rolling_radius_m=self.radius(),
            wheel_inertia_kgm2=float(v.wheel_inertia_kgm2),
            brake_gain_front_nm_per_pa=float(v.brakes.gain_front_nm_per_pa),
            brake_gain_rear_nm_per_pa=float(v.brakes.gain_rear_nm_per_pa),
            roll_share_front=float(p.roll_share_front), roll_gradient=float(self.roll_gradient),
            pitch_gradient=float(self.pitch_gradient), g_mps2=float(G_MPS2),
            static_axle_load_front_n=float(fzf0), static_axle_load_rear_n=float(fzr0),
            v_guard_mps=float(p.v_guard_mps), steering_ratio=float(p.steering_ratio),
            tooth_angle_rad=float(2.0 * math.pi / self.wheel_teeth),
            drag_coef_kg_per_m=float(0.5 * v.air_density_kgm3 * v.drag_area_m2),
            rolling_resistance=float(v.rolling_resistance))

    def array(self) -> CarDesign:
        """Deprecated alias of :meth:`design` (a :class:`DeprecationWarning`); it returns the
        :class:`CarDesign` named tuple, no longer an array read by index."""
        warnings.warn("ObserverParams.array() is deprecated: use ObserverParams.design() (a CarDesign "
                      "named tuple, read by field name)", DeprecationWarning, stacklevel=2)
        return self.design()


def observer_params(preset: CarPreset | str) -> ObserverParams:
    """The state estimator's :class:`ObserverParams` of a car preset (:mod:`tirenet.vehicle.presets`)."""
    p = get_preset(preset) if isinstance(preset, str) else preset
    return ObserverParams(planar=p.planar, rolling_radius_m=p.rolling_radius_m)


def tire_stack(tir_path: str = str(SAMPLE_TIR_61), mu_grid: tuple = MU_GRID) -> TireModelStack:
    """The EKF's tire tables of a file over ``mu_grid`` (:func:`tirenet.tire.tables.tire_stack`)."""
    return _tables.tire_stack(str(tir_path), tuple(mu_grid))


