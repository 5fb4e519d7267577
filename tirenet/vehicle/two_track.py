"""Planar two-track (four-wheel) vehicle model with combined-slip Magic Formula tires.

Model
-----
A rigid body moves in the road plane (states ``vx``, ``vy`` in the body frame, yaw rate
``r``, global ``X``, ``Y``, heading ``psi``) on four wheels, each with its own spin
``omega_i`` and brake pressure ``p_i``. Wheel order everywhere: front-left, front-right,
rear-left, rear-right (``FL, FR, RL, RR``); the body y axis points to the left, a
positive steering angle and a positive yaw rate turn the car to the left.

Per physics step ``dt`` (default 1 ms, sub-stepped under the caller's control step):

- loads, quasi-static, from the accelerations ``ax``, ``ay`` of the previous step
  (Rajamani 2012, sec. 4.2 and 8.2 style; no roll or pitch dynamics)::

      Fz_FL/FR = Fzf0/2 - m*ax*h/(2L) -/+ q_f*m*ay*h/t_f
      Fz_RL/RR = Fzr0/2 + m*ax*h/(2L) -/+ (1 - q_f)*m*ay*h/t_r

  ``q_f`` is the front share of the lateral load transfer (roll-stiffness
  distribution); a lifted wheel (``Fz < 0``) carries zero load and no force;
- wheel-centre velocity in the body frame ``(vx - r*y_i, vy + r*x_i)``, rotated into
  the wheel frame by the road-wheel angle ``delta`` (front wheels; both steer by the same
  angle, no Ackermann, no toe, no camber, no compliance);
- slip angle ``alpha_i = atan2(v_wy, max(v_wx, v_guard))`` (tirenet's convention: ``Fy``
  opposes it), slip ratio ``kappa_i = (omega_i*Re - v_wx)/max(|v_wx|, v_guard)`` clipped
  to [-1, 1] (the low-speed guard ``v_guard`` = 1 m/s);
- tire forces ``Fx_i, Fy_i`` (wheel frame) from the **combined-slip** Magic Formula of
  the ``.tir`` file (:meth:`tirenet.tire.MagicFormula.forces`, ``combined=True``) with the
  surface's ``mf_mu_scale``, pre-tabulated by :class:`CombinedTireTable` and interpolated
  trilinearly (checked against ``MagicFormula.forces`` in ``tests/test_two_track.py``);
  the file's tyre (TYRESIDE of the file) is used on its side and mirrored on the other,
  so the ply-steer / conicity offsets of a left and a right tire cancel in straight
  running; aligning moments are not used (the steering is angle-controlled);
- body, explicit Euler::

      m*(dvx/dt - vy*r) = sum Fx_body - 0.5*rho*CdA*vx*|vx| - f_r*m*g - m*g*sin(grade)
      m*(dvy/dt + vx*r) = sum Fy_body - m*g*cos(grade)*sin(bank)
      Iz*dr/dt          = sum (x_i*Fy_body_i - y_i*Fx_body_i)

  with the road grade (nose up positive) and bank set by :meth:`TwoTrackVehicle.set_road`
  (default 0: a flat road); the quasi-static loads carry the weight normal to the road,
  ``m*g*cos(grade)*cos(bank)``, and their transfer follows the accelerations plus the
  road's gravity components ``g*sin(grade)``, ``g*cos(grade)*sin(bank)`` (the specific
  forces an accelerometer on the body reads, :func:`tirenet.vehicle.sensors.specific_force`
  without body roll and pitch);

- wheel spin, linearly implicit as in :mod:`tirenet.vehicle.longitudinal`::

      Iw*domega/dt = -Fx*Re - T_brake + T_drive,   omega >= 0 (a locked wheel stays at 0)

- brake pressure per wheel: the hydraulics of :mod:`tirenet.vehicle.brakes` (transport
  delay, exact first-order lag, rate limits, [0, p_max]) with the per-axle torque gains
  of :class:`~tirenet.vehicle.brakes.BrakeParams`, but one circuit per wheel (ESC valves).

The integration is one numba-compiled loop (:func:`_integrate`); 10 s of simulated
driving (10,000 steps) cost a few milliseconds after compilation.

Parameters and sources
----------------------
Mass, CG height, wheelbase, CG position, wheel inertia, rolling radius, drag, rolling
resistance and brakes come from :class:`~tirenet.vehicle.longitudinal.VehicleParams`
(their sources are given there). The planar extras are in :class:`PlanarParams`.

[Rajamani2012] R. Rajamani, *Vehicle Dynamics and Control*, 2nd ed., Springer 2012:
    example sedan m = 1573 kg, Iz = 2873 kg m^2, lf = 1.1 m, lr = 1.58 m (ch. 2 / 8);
    understeer gradient and steady-state yaw-rate gain of the bicycle model (ch. 3, 8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from tirenet.tire.surfaces import Surface, get_surface
from tirenet.tire.tables import CombinedTireTable, combined_table, left_mirrored, load_tire
from tirenet.tire.tables import tire_lookup as _tire_lookup
from tirenet.tire.tir import SAMPLE_TIR_61
from tirenet.vehicle.longitudinal import G_MPS2, VehicleParams
from tirenet.vehicle.plants import NOMINAL_PLANT, Plant, TirePlant, resolve_tire_path
from tirenet.errors import InputError

__all__ = [
    "PlanarParams",
    "CombinedTireTable",
    "TwoTrackVehicle",
    "WHEELS",
    "linear_yaw_gain",
]

WHEELS = ("FL", "FR", "RL", "RR")
"""Wheel order of every per-wheel array."""


@dataclass(frozen=True)
class PlanarParams:
    """A :class:`VehicleParams` plus what a planar (yaw-plane) model needs.

    Attributes
    ----------
    vehicle : VehicleParams
        Mass, CG height, wheelbase, CG position, wheels, resistances, brakes (reused).
    yaw_inertia_kgm2 : float
        ``Iz`` [kg m^2]: 2873, Rajamani 2012's example sedan (1573 kg, lf 1.1 m,
        lr 1.58 m), used unchanged with the 1500 kg, lf 1.1 m, lr 1.6 m body of
        ``VehicleParams`` (ours: the two cars are of the same size).
    track_front_m, track_rear_m : float
        Track widths [m]: 1.5 (typical mid-size sedan; ours).
    steering_ratio : float
        Steering-wheel angle / road-wheel angle [-]: 16 (typical; ours).
    roll_share_front : float
        Front share ``q_f`` of the lateral load transfer [-]: 0.55 (ours: slightly
        front-biased roll stiffness, usual for an understeering production sedan).
    v_guard_mps : float
        Low-speed guard of the slip denominators [m/s]: 1.0 (ours, as the 1 m/s stop
        speed of the ABS env).
    """

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    yaw_inertia_kgm2: float = 2873.0
    track_front_m: float = 1.5
    track_rear_m: float = 1.5
    steering_ratio: float = 16.0
    roll_share_front: float = 0.55
    v_guard_mps: float = 1.0

    def __post_init__(self) -> None:
        for name in ("yaw_inertia_kgm2", "track_front_m", "track_rear_m", "steering_ratio",
                     "v_guard_mps"):
            if not getattr(self, name) > 0:
                raise InputError(f"PlanarParams.{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.roll_share_front <= 1.0:
            raise InputError(f"PlanarParams.roll_share_front must be in [0, 1], "
                             f"got {self.roll_share_front}")

    @property
    def wheel_x_m(self) -> np.ndarray:
        """Longitudinal wheel positions from the CG [m] (FL, FR, RL, RR)."""
        lf, lr = self.vehicle.cg_to_front_m, self.vehicle.cg_to_rear_m
        return np.array([lf, lf, -lr, -lr])

    @property
    def wheel_y_m(self) -> np.ndarray:
        """Lateral wheel positions from the CG [m], left positive (FL, FR, RL, RR)."""
        tf, tr = self.track_front_m / 2.0, self.track_rear_m / 2.0
        return np.array([tf, -tf, tr, -tr])

    @property
    def static_wheel_loads_n(self) -> np.ndarray:
        """Static loads (FL, FR, RL, RR) [N]; they sum to ``m*g``."""
        f, r = self.vehicle.static_axle_loads_n / 2.0
        return np.array([f, f, r, r])

    @property
    def brake_gains_nm_per_pa(self) -> np.ndarray:
        """Brake torque per pressure of each wheel (FL, FR, RL, RR) [N m/Pa]."""
        g = self.vehicle.brakes.gains_nm_per_pa
        return np.array([g[0], g[0], g[1], g[1]])


# state layout
_X, _Y, _PSI, _VX, _VY, _R = 0, 1, 2, 3, 4, 5
_W0 = 6      # 4 wheel speeds
_P0 = 10     # 4 brake pressures
_AX, _AY, _T = 14, 15, 16
_N_STATE = 17


class _PlantConsts(NamedTuple):
    """What :func:`_integrate` reads of the car, its brakes and the road (floats, SI units;
    built by keyword in :class:`TwoTrackVehicle`, read by field name).

    Brakes per physics step ``dt``: ``brake_lag_step`` the first-order lag's step fraction
    ``1 - exp(-dt/lag_s)`` [-], ``brake_step_up_pa`` / ``brake_step_down_pa`` the rate limits
    times ``dt``; ``drag_coef_kg_per_m`` ``0.5 * air density * drag area`` (drag force
    ``drag_coef_kg_per_m * v^2``); ``static_axle_load_front_n`` / ``_rear_n`` the static axle
    loads; ``grade_rad``, ``bank_rad`` the road under the car (:meth:`TwoTrackVehicle.set_road`).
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
    brake_lag_step: float
    brake_step_up_pa: float
    brake_step_down_pa: float
    p_max_pa: float
    drag_coef_kg_per_m: float
    rolling_resistance: float
    g_mps2: float
    roll_share_front: float
    v_guard_mps: float
    static_axle_load_front_n: float
    static_axle_load_rear_n: float
    grade_rad: float
    bank_rad: float



@njit(cache=True)
def _integrate(state, buf, head, n_steps, dt, delta, p_cmd, t_drive, prm, tfx, tfy, g,
               left_mirrored, fz_out, kappa_out, alpha_out):
    """Advance ``state`` by ``n_steps`` physics steps; returns the new ring-buffer head."""
    m, iz, lf, lr = prm.mass_kg, prm.yaw_inertia_kgm2, prm.cg_to_front_m, prm.cg_to_rear_m
    tf2, tr2 = prm.track_front_m / 2.0, prm.track_rear_m / 2.0
    h, re, iw = prm.cg_height_m, prm.rolling_radius_m, prm.wheel_inertia_kgm2
    L = lf + lr
    nbuf = buf.shape[0]
    xs = (lf, lf, -lr, -lr)
    ys = (tf2, -tf2, tr2, -tr2)
    cd, cs = math.cos(delta), math.sin(delta)
    # road gravity: components along the body axes [m/s^2] and the normal-load factor
    gx = prm.g_mps2 * math.sin(prm.grade_rad)
    gy = prm.g_mps2 * math.cos(prm.grade_rad) * math.sin(prm.bank_rad)
    cw = math.cos(prm.grade_rad) * math.cos(prm.bank_rad)
    fxb = np.zeros(4)
    fyb = np.zeros(4)
    for _ in range(n_steps):
        vx, vy, r = state[_VX], state[_VY], state[_R]
        ax, ay = state[_AX], state[_AY]
        # brake hydraulics (delay line, lag, rate limits)
        for k in range(4):
            buf[head, k] = p_cmd[k]
        rd = (head + 1) % nbuf
        head = rd
        # quasi-static loads (weight normal to the road, transfer by the specific forces)
        dlon = m * (ax + gx) * h / (2.0 * L)
        dlf = prm.roll_share_front * m * (ay + gy) * h / prm.track_front_m
        dlr = (1.0 - prm.roll_share_front) * m * (ay + gy) * h / prm.track_rear_m
        fz_out[0] = max(cw * prm.static_axle_load_front_n / 2.0 - dlon - dlf, 0.0)
        fz_out[1] = max(cw * prm.static_axle_load_front_n / 2.0 - dlon + dlf, 0.0)
        fz_out[2] = max(cw * prm.static_axle_load_rear_n / 2.0 + dlon - dlr, 0.0)
        fz_out[3] = max(cw * prm.static_axle_load_rear_n / 2.0 + dlon + dlr, 0.0)
        sfx = 0.0
        sfy = 0.0
        smz = 0.0
        for k in range(4):
            p = state[_P0 + k]
            dp = prm.brake_lag_step * (buf[rd, k] - p)
            dp = min(max(dp, -prm.brake_step_down_pa), prm.brake_step_up_pa)
            p = min(max(p + dp, 0.0), prm.p_max_pa)
            state[_P0 + k] = p
            ux = vx - r * ys[k]
            uy = vy + r * xs[k]
            if k < 2:
                vwx = ux * cd + uy * cs
                vwy = -ux * cs + uy * cd
            else:
                vwx = ux
                vwy = uy
            om = state[_W0 + k]
            den = max(abs(vwx), prm.v_guard_mps)
            kap = (om * re - vwx) / den
            kap = min(max(kap, -1.0), 1.0)
            alp = math.atan2(vwy, max(vwx, prm.v_guard_mps))
            kappa_out[k] = kap
            alpha_out[k] = alp
            fx, fy, slope = _tire_lookup(tfx, tfy, g, kap, alp, fz_out[k],
                                         left_mirrored and (k % 2 == 0))
            # wheel spin, linearly implicit in the slip stiffness
            gain = prm.brake_gain_front_nm_per_pa if k < 2 else prm.brake_gain_rear_nm_per_pa
            tb = gain * p
            jac = iw + dt * re * re * max(slope, 0.0) / den
            om_new = om + dt * (-fx * re - tb + t_drive[k]) / jac
            state[_W0 + k] = max(om_new, 0.0)
            if k < 2:
                bx = fx * cd - fy * cs
                by = fx * cs + fy * cd
            else:
                bx = fx
                by = fy
            fxb[k] = bx
            fyb[k] = by
            sfx += bx
            sfy += by
            smz += xs[k] * by - ys[k] * bx
        res = prm.drag_coef_kg_per_m * vx * abs(vx)
        if vx > 0.1:
            res += prm.rolling_resistance * m * prm.g_mps2
        ax_new = (sfx - res) / m - gx
        ay_new = sfy / m - gy
        psi = state[_PSI]
        state[_X] += dt * (vx * math.cos(psi) - vy * math.sin(psi))
        state[_Y] += dt * (vx * math.sin(psi) + vy * math.cos(psi))
        state[_PSI] = psi + dt * r
        state[_VX] = vx + dt * (ax_new + vy * r)
        state[_VY] = vy + dt * (ay_new - vx * r)
        state[_R] = r + dt * smz / iz
        state[_AX] = ax_new
        state[_AY] = ay_new
        state[_T] += dt
    return head


@lru_cache(maxsize=32)
def _plant_table(tire: TirePlant, mu_scale: float) -> tuple[CombinedTireTable, bool]:
    """The :class:`CombinedTireTable` of a plant's perturbed tire (once per tire and scale)."""
    return (CombinedTireTable(tire.model(), mu_scale),
            left_mirrored(resolve_tire_path(tire.tir_path)))


class TwoTrackVehicle:
    """One planar two-track car on one catalogue surface (see the module docstring).

    Parameters
    ----------
    params : PlanarParams, optional
    surface : str or Surface
        Catalogue surface; its ``mf_mu_scale`` scales the tire friction.
    tir_path : str or Path, optional
        ``.tir`` file (default the MF 6.1 sample, ``tirenet.tire.tir.SAMPLE_TIR_61``).
    dt : float
        Physics step [s] (<= 1 ms).
    plant : Plant, optional
        Drive a plant of the population (:mod:`tirenet.vehicle.plants`) instead of the
        exact model: its tire (not with ``tir_path``) and its perturbations of ``params``
        (the nominal car). ``self.params`` is then the plant's car: truth, never give it
        to an estimator.

    Attributes (read-only views of the state)
    -----------------------------------------
    ``vx_mps``, ``vy_mps``, ``yaw_rate_radps``, ``x_m``, ``y_m``, ``psi_rad``,
    ``omega_radps`` (4,), ``pressure_pa`` (4,), ``ax_mps2``, ``ay_mps2`` (body-frame
    accelerations of the last step, what an accelerometer at the CG reads), ``t_s``,
    ``fz_n``, ``slip_ratio``, ``slip_angle_rad`` (4,) of the last step, ``beta_rad``.
    """

    def __init__(self, params: PlanarParams | None = None, surface: str | Surface = "dry_asphalt",
                 tir_path: str | Path | None = None, dt: float = 1.0e-3, *,
                 plant: Plant | None = None) -> None:
        self.params = params if params is not None else PlanarParams()
        if not isinstance(self.params, PlanarParams):
            raise InputError(f"params must be a PlanarParams, got {type(self.params).__name__}")
        if plant is not None and not isinstance(plant, Plant):
            raise InputError(f"plant must be a tirenet.vehicle.plants.Plant, got {type(plant).__name__}")
        if plant is not None and tir_path is not None:
            raise InputError("give the tire either as tir_path or in the plant, not both")
        self.plant = plant if plant is not None else NOMINAL_PLANT
        if plant is not None:
            # the plant's car is the given (nominal) car with the plant's perturbations
            self.params = plant.planar_params(self.params)
            tir_path = resolve_tire_path(plant.tire.tir_path)
        if not 0.0 < dt <= 1.0e-3:
            raise InputError(f"dt must be in (0, 1e-3] s (>= 1 kHz physics), got {dt}")
        try:
            self.surface = get_surface(surface)
        except KeyError as exc:
            raise InputError(str(exc.args[0]) if exc.args else str(exc)) from None
        self.tir_path = str(tir_path if tir_path is not None else SAMPLE_TIR_61)
        self.dt = float(dt)
        self.set_surface(self.surface)      # the tire table of the surface's friction scale
        self.tire = (load_tire(self.tir_path) if self.plant.tire.is_nominal or plant is None
                     else self.plant.tire_model())
        v = self.params.vehicle
        self.rolling_radius_m = v.rolling_radius_m(self.tire)
        b = v.brakes
        self.p_max_pa = b.p_max_pa
        fzf0, fzr0 = v.static_axle_loads_n
        self._prm = _PlantConsts(
            mass_kg=float(v.mass_kg), yaw_inertia_kgm2=float(self.params.yaw_inertia_kgm2),
            cg_to_front_m=float(v.cg_to_front_m), cg_to_rear_m=float(v.cg_to_rear_m),
            track_front_m=float(self.params.track_front_m), track_rear_m=float(self.params.track_rear_m),
            cg_height_m=float(v.cg_height_m), rolling_radius_m=float(self.rolling_radius_m),
            wheel_inertia_kgm2=float(v.wheel_inertia_kgm2),
            brake_gain_front_nm_per_pa=float(b.gain_front_nm_per_pa),
            brake_gain_rear_nm_per_pa=float(b.gain_rear_nm_per_pa),
            brake_lag_step=float(1.0 - math.exp(-self.dt / b.lag_s)),
            brake_step_up_pa=float(self.dt * b.rate_up_pa_s),
            brake_step_down_pa=float(self.dt * b.rate_down_pa_s), p_max_pa=float(b.p_max_pa),
            drag_coef_kg_per_m=float(0.5 * v.air_density_kgm3 * v.drag_area_m2),
            rolling_resistance=float(v.rolling_resistance), g_mps2=float(G_MPS2),
            roll_share_front=float(self.params.roll_share_front),
            v_guard_mps=float(self.params.v_guard_mps), static_axle_load_front_n=float(fzf0),
            static_axle_load_rear_n=float(fzr0), grade_rad=0.0, bank_rad=0.0)
        self._delay_steps = int(round(b.delay_s / self.dt))
        self.state = np.zeros(_N_STATE)
        self._buf = np.zeros((self._delay_steps + 1, 4))
        self._head = 0
        self.fz_n = self.params.static_wheel_loads_n.copy()
        self.slip_ratio = np.zeros(4)
        self.slip_angle_rad = np.zeros(4)
        self._zero4 = np.zeros(4)
        self.reset(80.0 / 3.6)

    def reset(self, vx_mps: float) -> None:
        """Straight running at ``vx_mps`` (> 0): wheels rolling at ``vx/Re``, no brakes."""
        if not vx_mps > 0:
            raise InputError(f"initial speed must be > 0 m/s, got {vx_mps}")
        self.state[:] = 0.0
        self.state[_VX] = vx_mps
        self.state[_W0:_W0 + 4] = vx_mps / self.rolling_radius_m
        self._buf[:] = 0.0
        self._head = 0
        self.fz_n[:] = self.params.static_wheel_loads_n

    def set_surface(self, surface: str | Surface) -> None:
        """Drive on another surface from the next step on (the state is kept).

        Swaps the tire table for the surface's friction scale (cached per file and scale
        in :func:`tirenet.tire.tables.combined_table`).
        """
        self.surface = get_surface(surface) if isinstance(surface, str) else surface
        plant = getattr(self, "plant", NOMINAL_PLANT)
        if plant.tire.is_nominal or plant.tire == TirePlant(plant.tire.tir_path):
            # an unperturbed file: the table of the file (the exact-model path, unchanged)
            self.table, self.left_mirrored = combined_table(self.tir_path, float(self.surface.mf_mu_scale))
        else:
            self.table, self.left_mirrored = _plant_table(plant.tire, float(self.surface.mf_mu_scale))
        self._g = self.table.grid_params

    def set_road(self, grade_rad: float = 0.0, bank_rad: float = 0.0) -> None:
        """Road grade (nose up positive) and bank [rad] under the car from now on.

        Kept by :meth:`reset`; ``|grade|, |bank| < 0.35`` rad (35 % grade, 20 deg bank).
        """
        g, b = float(grade_rad), float(bank_rad)
        if not (math.isfinite(g) and math.isfinite(b) and abs(g) < 0.35 and abs(b) < 0.35):
            raise InputError(f"grade and bank must be finite and |.| < 0.35 rad, got {g}, {b}")
        self._prm = self._prm._replace(grade_rad=g, bank_rad=b)

    grade_rad = property(lambda self: self._prm.grade_rad)
    bank_rad = property(lambda self: self._prm.bank_rad)

    def step(self, road_wheel_angle_rad: float, pressure_cmd_pa: np.ndarray | None = None,
             n_steps: int = 10, drive_torque_nm: np.ndarray | None = None) -> None:
        """Advance ``n_steps`` physics steps with constant inputs.

        Parameters
        ----------
        road_wheel_angle_rad : float
            Front road-wheel angle [rad] (left positive), |delta| < 0.6 rad.
        pressure_cmd_pa : array_like, shape (4,), optional
            Brake pressure commands (FL, FR, RL, RR) [Pa], each in [0, p_max].
        n_steps : int
            Physics steps (10 at 1 ms: one 100 Hz control step).
        drive_torque_nm : array_like, shape (4,), optional
            Drive torque per wheel [N m] (used by the constant-speed ramp test).
        """
        d = float(road_wheel_angle_rad)
        if not (math.isfinite(d) and abs(d) < 0.6):
            raise InputError(f"road-wheel angle must be finite and |delta| < 0.6 rad, got {d}")
        p = self._zero4 if pressure_cmd_pa is None else np.asarray(pressure_cmd_pa, dtype=float)
        if p.shape != (4,) or not np.all(np.isfinite(p)) or np.any(p < 0) or np.any(p > self.p_max_pa):
            raise InputError(f"brake pressure commands must be 4 finite values in [0, {self.p_max_pa}] "
                             f"Pa, got {p}")
        td = self._zero4 if drive_torque_nm is None else np.asarray(drive_torque_nm, dtype=float)
        if td.shape != (4,) or not np.all(np.isfinite(td)):
            raise InputError(f"drive torques must be 4 finite values, got {td}")
        self._step_checked(d, p, int(n_steps), td)

    def _step_checked(self, d: float, p: np.ndarray, n_steps: int, td: np.ndarray | None = None
                      ) -> None:
        """:meth:`step` after its checks (inputs already validated by the caller: a float
        angle with |d| < 0.6 rad, pressures (4,) in [0, p_max], drive torques (4,) finite)."""
        self._head = _integrate(self.state, self._buf, self._head, n_steps, self.dt, d,
                                p, self._zero4 if td is None else td, self._prm, self.table.fx,
                                self.table.fy, self._g, self.left_mirrored, self.fz_n,
                                self.slip_ratio, self.slip_angle_rad)

    # ---- state views -----------------------------------------------------------------
    vx_mps = property(lambda self: float(self.state[_VX]))
    vy_mps = property(lambda self: float(self.state[_VY]))
    yaw_rate_radps = property(lambda self: float(self.state[_R]))
    x_m = property(lambda self: float(self.state[_X]))
    y_m = property(lambda self: float(self.state[_Y]))
    psi_rad = property(lambda self: float(self.state[_PSI]))
    ax_mps2 = property(lambda self: float(self.state[_AX]))
    ay_mps2 = property(lambda self: float(self.state[_AY]))
    t_s = property(lambda self: float(self.state[_T]))
    omega_radps = property(lambda self: self.state[_W0:_W0 + 4])
    pressure_pa = property(lambda self: self.state[_P0:_P0 + 4])

    @property
    def beta_rad(self) -> float:
        """Body sideslip angle ``atan2(vy, vx)`` at the CG [rad]."""
        return math.atan2(self.state[_VY], max(self.state[_VX], 1e-6))

    def kinetic_energy_j(self) -> float:
        """Translational + yaw + wheel-spin kinetic energy [J]."""
        v = self.params.vehicle
        s = self.state
        return float(0.5 * v.mass_kg * (s[_VX] ** 2 + s[_VY] ** 2)
                     + 0.5 * self.params.yaw_inertia_kgm2 * s[_R] ** 2
                     + 0.5 * v.wheel_inertia_kgm2 * np.sum(s[_W0:_W0 + 4] ** 2))

    def axle_cornering_stiffness_npr(self) -> tuple[float, float]:
        """Front and rear axle cornering stiffness (2 tires) at static load [N/rad]."""
        f, r = self.params.vehicle.static_axle_loads_n / 2.0
        c = self.tire.cornering_stiffness(np.array([f, r]))
        return float(2.0 * c[0]), float(2.0 * c[1])


def linear_yaw_gain(params: PlanarParams, c_front_npr: float, c_rear_npr: float,
                    vx_mps: float) -> float:
    """Steady-state yaw rate per road-wheel angle of the linear bicycle model [1/s].

    ``r/delta = vx/(L + K*vx^2)``, ``K = m*(lr/C_f - lf/C_r)/L`` [rad s^2/m] with axle
    cornering stiffnesses ``C_f``, ``C_r`` [N/rad] [Rajamani2012, ch. 3].
    """
    v = params.vehicle
    L = v.wheelbase_m
    k = v.mass_kg * (v.cg_to_rear_m / c_front_npr - v.cg_to_front_m / c_rear_npr) / L
    return vx_mps / (L + k * vx_mps ** 2)
