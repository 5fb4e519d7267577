"""Straight-line braking of a two-axle car: wheel spin per axle, load transfer, MF tires.

Model
-----
A rigid car of mass ``m`` moves along a straight road; each axle carries two identical
wheels that share one spin state. Per physics step ``dt`` (default 1 ms):

- loads (quasi-static, ax of the previous step, ax < 0 when braking)::

      Fz_front_axle = m*g*l_r/L - m*ax*h/L,   Fz_rear_axle = m*g*l_f/L + m*ax*h/L

  (Rajamani 2012, sec. 4.2), clipped at 0 (a lifted axle; not reached below ~2 g);
  each tire carries half of its axle load;
- slip ratio ``s = (omega*Re - vx)/vx`` (tirenet's convention, negative when braking);
  the simulation of a vehicle stops when ``vx < v_stop`` ("stopped"), so ``vx`` in
  the denominator is always >= ``v_stop`` (the low-speed guard);
- tire force per wheel ``Fx = MF_pure_Fx(s, Fz; mu_scale(surface(x)))`` from a table of
  the Magic Formula (:class:`TireTable`), sign of the slip;
- wheel spin, linearly implicit Euler (stable for the stiff slip dynamics at low speed)::

      I*domega/dt = -Fx*Re - T_brake        (omega >= 0, forward rolling)
      omega+ = max(0, omega + dt*(-Fx*Re - T_b) / (I + dt*Re^2*max(dFx/ds, 0)/vx))

  The brake is a friction torque of capacity ``T_b``: when the step would reverse the
  wheel it stops at exactly 0 (locked, ``s = -1``) and stays there while the tire
  torque is below ``T_b``: no chattering, never a negative omega;
- body (semi-implicit Euler)::

      m*dvx/dt = 2*Fx_f + 2*Fx_r - 0.5*rho*CdA*vx^2 - f_r*m*g,   x+ = x + dt*vx+

State (batched, ``n`` vehicles; see :class:`LongitudinalVehicle`)
-------------------------------------------------------------------
``x_m`` (n,) travelled distance [m]; ``vx_mps`` (n,) speed [m/s]; ``omega_radps``
(n, 2) wheel spin (front, rear) [rad/s]; ``pressure_pa`` (n, 2) brake pressure [Pa]
(and the hydraulics' delay line); ``ax_mps2`` (n,) acceleration of the last step
[m/s^2]; ``t_s`` (n,) time [s]; ``stopped`` (n,) bool.

Sources
-------
[Rajamani2012] R. Rajamani, *Vehicle Dynamics and Control*, 2nd ed., Springer 2012:
    load transfer (ch. 4), effective radius ``r_eff ~ r - d/3`` (ch. 13).
[CommonRoad]  M. Althoff, M. Koschi, S. Manzinger, "CommonRoad: Composable benchmarks
    for motion planning on roads", IEEE IV 2017, vehicle models documentation:
    wheel spin inertia 1.7 kg m^2, BMW 320i (vehicle 2) wheelbase 2.578 m.
[Gillespie1992] T. Gillespie, *Fundamentals of Vehicle Dynamics*, SAE 1992: rolling
    resistance coefficient 0.01-0.015 on hard roads, drag coefficients 0.3-0.4.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast
from pathlib import Path

import numpy as np
from numba import njit

from tirenet.tire.magic_formula import MagicFormula
from tirenet.tire.surfaces import Surface, get_surface
from tirenet.tire.tables import TireTable, load_tire
from tirenet.vehicle.brakes import BrakeHydraulics, BrakeParams
from tirenet.constants import G_MPS2  # re-exported: the physics gravity
from tirenet.errors import InputError

__all__ = [
    "G_MPS2",
    "VehicleParams",
    "RoadProfile",
    "TireTable",
    "LongitudinalVehicle",
    "StoppingBound",
    "stopping_bound",
    "vehicle_peak_decel",
    "load_tire",
]



@dataclass(frozen=True)
class VehicleParams:
    """A mid-size passenger car for straight-line braking.

    Attributes
    ----------
    mass_kg : float
        Total mass [kg]: 1500 (ours: a mid-size sedan with driver; CommonRoad's BMW 320i
        is 1093 kg empty-ish, a D-segment car with driver 1400-1600 kg).
    cg_height_m : float
        Centre of gravity height [m]: 0.55 (ours, sedan; Rajamani 2012 examples 0.5-0.6).
    wheelbase_m : float
        [m]: 2.7 (ours; CommonRoad BMW 320i 2.578 m).
    cg_to_front_m : float
        Distance CG-front axle [m]: 1.1, i.e. 59% of the weight on the front axle
        (ours, front-engined car).
    wheel_inertia_kgm2 : float
        Spin inertia of one wheel incl. brake disc [kg m^2]: 1.7 (CommonRoad; ours:
        passenger-car wheels span about 1.1-2.3).
    effective_radius_m : float or None
        Rolling radius ``Re`` [m]. None: from the tire, ``R0 - d/3`` at the static
        front load, ``d = Fz/VERTICAL_STIFFNESS`` [Rajamani2012] (0.39 m for the sample
        tire, which is larger than the 0.30-0.37 m typical of passenger cars, ours; CommonRoad 0.344 m).
    drag_area_m2 : float
        ``Cd*A`` [m^2]: 0.30 * 2.2 = 0.66 [Gillespie1992 Cd; frontal area ours]; 0 disables.
    air_density_kgm3 : float
        [kg/m^3]: 1.2 (ISA sea level, 20 degC).
    rolling_resistance : float
        Coefficient ``f_r`` [-]: 0.013 [Gillespie1992]; 0 disables.
    brakes : BrakeParams
        Brake hydraulics and torque gains.
    """

    mass_kg: float = 1500.0
    cg_height_m: float = 0.55
    wheelbase_m: float = 2.7
    cg_to_front_m: float = 1.1
    wheel_inertia_kgm2: float = 1.7
    effective_radius_m: float | None = None
    drag_area_m2: float = 0.66
    air_density_kgm3: float = 1.2
    rolling_resistance: float = 0.013
    brakes: BrakeParams = field(default_factory=BrakeParams)

    def __post_init__(self) -> None:
        for name in ("mass_kg", "cg_height_m", "wheelbase_m", "cg_to_front_m", "wheel_inertia_kgm2"):
            if not getattr(self, name) > 0:
                raise InputError(f"VehicleParams.{name} must be > 0, got {getattr(self, name)}")
        if not self.cg_to_front_m < self.wheelbase_m:
            raise InputError("VehicleParams.cg_to_front_m must be < wheelbase_m")
        if self.effective_radius_m is not None and not self.effective_radius_m > 0:
            raise InputError("VehicleParams.effective_radius_m must be > 0 or None")
        for name in ("drag_area_m2", "air_density_kgm3", "rolling_resistance"):
            if getattr(self, name) < 0:
                raise InputError(f"VehicleParams.{name} must be >= 0, got {getattr(self, name)}")

    @property
    def cg_to_rear_m(self) -> float:
        """Distance CG-rear axle [m]."""
        return self.wheelbase_m - self.cg_to_front_m

    @property
    def static_axle_loads_n(self) -> np.ndarray:
        """Static (front, rear) axle loads [N], shape (2,); they sum to ``m*g``."""
        w = self.mass_kg * G_MPS2
        return np.array([w * self.cg_to_rear_m, w * self.cg_to_front_m]) / self.wheelbase_m

    def axle_loads_n(self, ax_mps2: np.ndarray | float) -> np.ndarray:
        """Quasi-static (front, rear) axle loads at acceleration ``ax`` [N].

        Parameters
        ----------
        ax_mps2 : array_like
            Longitudinal acceleration [m/s^2], negative when braking, shape ``(n,)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(n, 2)`` (``(2,)`` for a scalar): ``static -/+ m*ax*h/L``, each >= 0.
        """
        ax = np.asarray(ax_mps2, dtype=float)
        dfz = self.mass_kg * ax * self.cg_height_m / self.wheelbase_m
        st = self.static_axle_loads_n
        return np.maximum(np.stack([st[0] - dfz, st[1] + dfz], axis=-1), 0.0)

    def rolling_radius_m(self, tire: MagicFormula) -> float:
        """The rolling radius ``Re`` [m] used with ``tire`` (see ``effective_radius_m``)."""
        if self.effective_radius_m is not None:
            return float(self.effective_radius_m)
        cz = tire.coefficients.get("VERTICAL_STIFFNESS", 0.0)
        if not cz > 0:
            return float(tire.r0_m)
        return float(tire.r0_m - self.static_axle_loads_n[0] / 2.0 / cz / 3.0)


# ---------------------------------------------------------------------------------------
# Road and tire
# ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RoadProfile:
    """Road surface as a function of travelled distance.

    Surface ``k`` holds for ``starts_m[k] <= x < starts_m[k+1]``.

    Attributes
    ----------
    surfaces : tuple of Surface
        Catalogue surfaces in driving order.
    starts_m : tuple of float
        Start distance of each surface [m]; the first is 0, strictly increasing.
    """

    surfaces: tuple[Surface, ...]
    starts_m: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.surfaces) == 0 or len(self.surfaces) != len(self.starts_m):
            raise InputError("RoadProfile needs one start distance per surface (at least one)")
        if self.starts_m[0] != 0.0 or any(b <= a for a, b in zip(self.starts_m, self.starts_m[1:])):
            raise InputError(f"RoadProfile starts must begin at 0 and increase, got {self.starts_m}")

    @classmethod
    def uniform(cls, surface: str | Surface) -> RoadProfile:
        """One surface everywhere."""
        return cls((get_surface(surface),), (0.0,))

    @classmethod
    def jump(cls, before: str | Surface, after: str | Surface, at_m: float) -> RoadProfile:
        """``before`` up to ``at_m`` [m] (> 0), then ``after`` (a jump-mu road)."""
        if not at_m > 0:
            raise InputError(f"jump distance must be > 0 m, got {at_m}")
        return cls((get_surface(before), get_surface(after)), (0.0, float(at_m)))

    @property
    def mu_scales(self) -> np.ndarray:
        """MF friction scaling of each surface [-], shape (k,) (from the catalogue)."""
        return np.array([s.mf_mu_scale for s in self.surfaces])

    def index(self, x_m: np.ndarray) -> np.ndarray:
        """Surface index at distance ``x_m`` [m] (array of int, same shape)."""
        return np.searchsorted(np.asarray(self.starts_m), x_m, side="right") - 1

    def surface_at(self, x_m: float) -> Surface:
        """The surface at one distance [m]."""
        return self.surfaces[int(self.index(np.asarray(x_m)))]


# ---------------------------------------------------------------------------------------
# Vehicle
# ---------------------------------------------------------------------------------------

class LongitudinalVehicle:
    """Batched straight-line braking simulation (see the module docstring).

    Parameters
    ----------
    params : VehicleParams
    road : RoadProfile
    n : int
        Number of vehicles simulated together.
    tire : MagicFormula, path or None
        Tire model (default: the MF 6.1 sample file ``SAMPLE_TIR_61``).
    dt : float
        Physics step [s], <= 1e-3 (1 kHz or faster).
    v_stop_mps : float
        A vehicle counts as stopped below this speed [m/s] (low-speed guard of the slip).
    surfaces : sequence of str or Surface, optional
        More surfaces to tabulate after the road's (for per-vehicle roads, see
        :meth:`set_vehicle`); the table index of a surface is :meth:`table_index`.
    max_segments : int, optional
        Most surfaces on one vehicle's road (default: the road's).
    fz_max_n : float, optional
        Largest tabulated tire load [N] (default: 1.05 x half the weight of ``params``;
        raise it for heavier per-vehicle parameters).

    Attributes
    ----------
    x_m, vx_mps, ax_mps2, t_s : numpy.ndarray
        Shape (n,): distance [m], speed [m/s], acceleration of the last step [m/s^2],
        time [s].
    omega_radps : numpy.ndarray
        Shape (n, 2): wheel spin of the (front, rear) wheels [rad/s], >= 0.
    stopped : numpy.ndarray of bool
        Shape (n,).
    stop_distance_m, stop_time_s : numpy.ndarray
        Shape (n,): distance and time at standstill (NaN while moving), extrapolated from
        ``v_stop`` at the last deceleration: ``x + v^2/(2|ax|)``, ``t + v/|ax|``.
    fx_n, fz_n : numpy.ndarray
        Shape (n, 2): per-tire force and load [N] of the last step.
    re_m : float
        Rolling radius [m] of ``params`` (per vehicle: ``vehicle_rows[:, 0]``).

    Notes
    -----
    All vehicles share the tire table, the wheel inertia, the brakes and ``dt``; each has
    its own road (``set_vehicle(i, road=...)``) and mass/geometry
    (``set_vehicle(i, params=...)``). The compiled loop (:func:`_integrate`) is shared by
    :class:`~envs.abs.ABSEnv` and :class:`~envs.abs_vec.ABSVecEnv`; :attr:`kernel_args`
    is its argument tuple after ``(n_steps, consts, cmd)``.
    """

    def __init__(self, params: VehicleParams | None = None, road: RoadProfile | None = None,
                 n: int = 1, *, tire: MagicFormula | str | Path | None = None,
                 dt: float = 1.0e-3, v_stop_mps: float = 1.0,
                 surfaces: Sequence[str | Surface] | None = None,
                 max_segments: int | None = None, fz_max_n: float | None = None) -> None:
        if not (0.0 < dt <= 1.0e-3):
            raise InputError(f"physics step must be in (0, 1e-3] s (>= 1 kHz), got {dt}")
        if int(n) < 1:
            raise InputError(f"n must be >= 1, got {n}")
        if not v_stop_mps > 0:
            raise InputError(f"v_stop_mps must be > 0, got {v_stop_mps}")
        self.params = params or VehicleParams()
        self.road = road or RoadProfile.uniform("dry_asphalt")
        self.tire = load_tire(tire)
        self.n = int(n)
        self.dt = float(dt)
        self.v_stop_mps = float(v_stop_mps)
        self.re_m = self.params.rolling_radius_m(self.tire)
        # tabulated surfaces: the road's, then the extra ones (by name, no repeats)
        tab_surfaces = list(self.road.surfaces)
        for s in surfaces or ():
            s = get_surface(s)
            if s.name not in [t.name for t in tab_surfaces]:
                tab_surfaces.append(s)
        self.table_surfaces: tuple[Surface, ...] = tuple(tab_surfaces)
        # every tire load fits: at most the whole weight on one axle
        fz_max = 0.5 * self.params.mass_kg * G_MPS2 * 1.05 if fz_max_n is None else float(fz_max_n)
        self.tire_table = TireTable(self.tire, [s.mf_mu_scale for s in tab_surfaces], fz_max_n=fz_max)
        self.brakes = BrakeHydraulics(self.params.brakes, self.n, self.dt)
        self._gains = self.params.brakes.gains_nm_per_pa
        self.x_m = np.zeros(self.n)
        self.vx_mps = np.zeros(self.n)
        self.ax_mps2 = np.zeros(self.n)
        self.t_s = np.zeros(self.n)
        self.omega_radps = np.zeros((self.n, 2))
        self.stopped = np.ones(self.n, dtype=bool)
        self.stop_distance_m = np.full(self.n, np.nan)
        self.stop_time_s = np.full(self.n, np.nan)
        self.fx_n = np.zeros((self.n, 2))
        self.fz_n = np.zeros((self.n, 2))
        # per-vehicle road (start distances padded with +inf, table indices) and rows
        n_seg = len(self.road.surfaces) if max_segments is None else int(max_segments)
        if n_seg < len(self.road.surfaces):
            raise InputError(f"max_segments={n_seg} is below the road's {len(self.road.surfaces)} surfaces")
        self.road_starts_m = np.full((self.n, n_seg), np.inf)
        self.road_table_idx = np.zeros((self.n, n_seg), dtype=np.int64)
        self.vehicle_rows = np.zeros((self.n, 7))
        self.vehicle_rows[:] = self._row(self.params)
        for i in range(self.n):
            self._set_road(i, self.road)
        self._head = np.zeros(1, dtype=np.int64)    # delay-line head of the compiled loop
        p, b, br, tt = self.params, self.params.brakes, self.brakes, self.tire_table
        self.consts = np.array([
            self.dt, p.wheel_inertia_kgm2, self.v_stop_mps,
            br._alpha, br._dp_up, br._dp_down, b.p_max_pa,
            b.gain_front_nm_per_pa, b.gain_rear_nm_per_pa, tt.ds, tt.dfz, tt.fz_max_n,
        ])
        self.kernel_args = (
            self.road_starts_m, self.road_table_idx, self.vehicle_rows, tt._flat, tt.n_s, tt.n_fz,
            br._buf, self._head, br.pressure_pa, self.x_m, self.vx_mps, self.ax_mps2, self.t_s,
            self.omega_radps, self.stopped, self.stop_distance_m, self.stop_time_s,
            self.fx_n, self.fz_n)

    # -- per-vehicle configuration -----------------------------------------------------
    def _row(self, p: VehicleParams) -> np.ndarray:
        """Per-vehicle constants of the compiled loop: re, m, Fz_f, Fz_r static (axle),
        m*h/L, rho*CdA/2, f_r*m*g."""
        st = p.static_axle_loads_n
        return np.array([p.rolling_radius_m(self.tire), p.mass_kg, st[0], st[1],
                         p.mass_kg * p.cg_height_m / p.wheelbase_m,
                         0.5 * p.air_density_kgm3 * p.drag_area_m2,
                         p.rolling_resistance * p.mass_kg * G_MPS2])

    def table_index(self, surface: str | Surface) -> int:
        """Index of a surface in the tire table (ValueError if not tabulated)."""
        name = get_surface(surface).name
        for k, s in enumerate(self.table_surfaces):
            if s.name == name:
                return k
        raise InputError(f"surface {name!r} is not tabulated; pass it in surfaces=")

    def _set_road(self, i: int, road: RoadProfile) -> None:
        k = len(road.surfaces)
        if k > self.road_starts_m.shape[1]:
            raise InputError(f"road has {k} surfaces, more than max_segments={self.road_starts_m.shape[1]}")
        self.road_starts_m[i] = np.inf
        self.road_starts_m[i, :k] = road.starts_m
        self.road_table_idx[i] = 0
        self.road_table_idx[i, :k] = [self.table_index(s) for s in road.surfaces]

    def set_vehicle(self, i: int, *, road: RoadProfile | None = None,
                    params: VehicleParams | None = None) -> None:
        """Give vehicle ``i`` its own road and/or mass and geometry (takes effect now).

        ``params`` may differ from the shared ones in mass, CG, wheelbase, radius, drag and
        rolling resistance only: wheel inertia and brakes are shared (ValueError).
        """
        if road is not None:
            self._set_road(i, road)
        if params is not None:
            if (params.wheel_inertia_kgm2 != self.params.wheel_inertia_kgm2
                    or params.brakes != self.params.brakes):
                raise InputError("per-vehicle params must share wheel inertia and brakes")
            if 0.5 * params.mass_kg * G_MPS2 > self.tire_table.fz_max_n:
                raise InputError(f"mass {params.mass_kg} kg too large for the tire table "
                                 f"(fz_max_n={self.tire_table.fz_max_n:.0f} N)")
            self.vehicle_rows[i] = self._row(params)

    # -- state -------------------------------------------------------------------------
    def reset(self, v0_mps: float | np.ndarray, idx: np.ndarray | Sequence[int] | None = None) -> None:
        """Start vehicles at ``x = 0``, speed ``v0_mps`` [m/s], wheels free rolling.

        Free rolling here means ``omega = v0/Re`` (slip 0), no brake pressure.
        ``idx``: the vehicles to reset (default all; ``v0_mps`` broadcast to them).
        """
        sel = slice(None) if idx is None else np.asarray(idx, dtype=np.intp)
        m = self.n if idx is None else cast(np.ndarray, sel).size
        v0 = np.broadcast_to(np.asarray(v0_mps, dtype=float), (m,))
        if np.any(~np.isfinite(v0)) or np.any(v0 <= self.v_stop_mps):
            raise InputError(f"initial speed must be > v_stop = {self.v_stop_mps} m/s, got {v0}")
        rows = self.vehicle_rows[sel]
        self.x_m[sel] = 0.0
        self.vx_mps[sel] = v0
        self.ax_mps2[sel] = 0.0
        self.t_s[sel] = 0.0
        self.omega_radps[sel] = (v0 / rows[:, 0])[:, None]
        self.stopped[sel] = False
        self.stop_distance_m[sel] = np.nan
        self.stop_time_s[sel] = np.nan
        if idx is None:
            self.brakes.reset(0.0)
            self._head[0] = 0
        else:
            self.brakes.pressure_pa[sel] = 0.0
            self.brakes._buf[:, sel] = 0.0
        self.fz_n[sel] = np.maximum(rows[:, 2:4], 0.0) / 2.0     # static loads, ax = 0
        self.fx_n[sel] = 0.0

    @property
    def pressure_pa(self) -> np.ndarray:
        """Brake pressure (front, rear) [Pa], shape (n, 2)."""
        return self.brakes.pressure_pa

    def slip(self) -> np.ndarray:
        """True slip ratio of the (front, rear) wheels [-], shape (n, 2).

        ``(omega*Re - vx)/max(vx, v_stop)`` (the low-speed guard).
        """
        v = np.maximum(self.vx_mps, self.v_stop_mps)[:, None]
        return (self.omega_radps * self.vehicle_rows[:, 0:1] - self.vx_mps[:, None]) / v

    def kinetic_energy_j(self) -> np.ndarray:
        """Translational plus wheel-spin kinetic energy [J], shape (n,)."""
        p = self.params
        return (0.5 * self.vehicle_rows[:, 1] * self.vx_mps ** 2
                + p.wheel_inertia_kgm2 * np.sum(self.omega_radps ** 2, axis=1))

    # -- dynamics ----------------------------------------------------------------------
    def step(self, command_pa: np.ndarray, n_steps: int = 1) -> None:
        """Advance ``n_steps`` physics steps holding the pressure commands.

        Parameters
        ----------
        command_pa : numpy.ndarray
            Commanded brake pressure (front, rear) [Pa], shape ``(n, 2)`` or ``(2,)``,
            each finite and in ``[0, p_max]`` (else ValueError). Stopped vehicles are
            frozen.
        n_steps : int
        """
        cmd = np.ascontiguousarray(np.broadcast_to(np.asarray(command_pa, dtype=float), (self.n, 2)))
        p_max = self.params.brakes.p_max_pa
        if not (np.all(np.isfinite(cmd)) and cmd.min() >= 0.0 and cmd.max() <= p_max):
            raise InputError(f"brake pressure commands must be finite and in [0, {p_max}] Pa, "
                             f"got {cmd.tolist()}")
        ok = _integrate(int(n_steps), self.consts, cmd, *self.kernel_args)
        self.brakes._head = int(self._head[0])
        if not ok:
            raise InputError(f"a tire load exceeded the tire table's {self.tire_table.fz_max_n:.0f} N")


@njit(cache=True)
def _integrate(n_steps, c, cmd, starts, road_k, rows, table, n_s, n_fz, buf, head, pres,
               x, v, ax, t, omega, stopped, stop_x, stop_t, fx_out, fz_out):  # pragma: no cover
    """Compiled physics loop (the equations of the module docstring), in place.

    ``starts``/``road_k`` (n, k): each vehicle's surface start distances (+inf padded)
    and table indices; ``rows`` (n, 7): see :meth:`LongitudinalVehicle._row`;
    ``head`` (1,): the delay line's head, advanced in place. Returns False when a load
    left the tire table.
    """
    dt, inertia, v_stop = c[0], c[1], c[2]
    alpha, dp_up, dp_down, p_max = c[3], c[4], c[5], c[6]
    ds, dfz, fz_max = c[9], c[10], c[11]
    gains = (c[7], c[8])
    n = x.shape[0]
    n_seg = starts.shape[1]
    n_buf = buf.shape[0]
    h = head[0]
    for _ in range(n_steps):
        read = (h + 1) % n_buf
        for i in range(n):
            for a in range(2):
                buf[h, i, a] = cmd[i, a]
        for i in range(n):
            if stopped[i]:
                continue
            re, m, st_f, st_r = rows[i, 0], rows[i, 1], rows[i, 2], rows[i, 3]
            k_transfer, k_drag, f_roll = rows[i, 4], rows[i, 5], rows[i, 6]
            # surface under the car
            kk = 0
            while kk + 1 < n_seg and x[i] >= starts[i, kk + 1]:
                kk += 1
            k = road_k[i, kk]
            vi = v[i]
            vg = max(vi, v_stop)
            dfz_i = k_transfer * ax[i]
            fsum = 0.0
            for a in range(2):
                # hydraulics: delayed command, exact first-order lag, rate limits
                delayed = buf[read, i, a] if n_buf > 1 else cmd[i, a]
                dp = alpha * (delayed - pres[i, a])
                dp = min(max(dp, -dp_down), dp_up)
                pres[i, a] = min(max(pres[i, a] + dp, 0.0), p_max)
                fz = (st_f - dfz_i if a == 0 else st_r + dfz_i) * 0.5
                fz = max(fz, 0.0)
                if fz > fz_max:
                    head[0] = h
                    return False
                s = (omega[i, a] * re - vi) / vg
                u = (min(max(s, -1.0), 1.0) + 1.0) / ds
                iu = min(int(u), n_s - 2)
                wu = u - iu
                vv = fz / dfz
                jv = min(int(vv), n_fz - 2)
                wv = vv - jv
                base = (k * n_fz + jv) * n_s + iu
                f00 = table[base]
                f01 = table[base + 1]
                f10 = table[base + n_s]
                f11 = table[base + n_s + 1]
                lo = f00 + wu * (f01 - f00)
                hi = f10 + wu * (f11 - f10)
                f = lo + wv * (hi - lo)
                slope = ((1.0 - wv) * (f01 - f00) + wv * (f11 - f10)) / ds
                tb = gains[a] * pres[i, a]
                eff = inertia + dt * re * re * max(slope, 0.0) / vg
                omega[i, a] = max(omega[i, a] + dt * (-f * re - tb) / eff, 0.0)
                fx_out[i, a] = f
                fz_out[i, a] = fz
                fsum += f
            acc = (2.0 * fsum - k_drag * vi * vi - f_roll) / m
            v[i] = vi + dt * acc
            x[i] += dt * v[i]
            ax[i] = acc
            t[i] += dt
            if v[i] < v_stop:
                decel = max(-acc, 1e-6)
                vn = max(v[i], 0.0)
                stop_x[i] = x[i] + vn * vn / (2.0 * decel)
                stop_t[i] = t[i] + vn / decel
                stopped[i] = True
        h = read
    head[0] = h
    return True


# ---------------------------------------------------------------------------------------
# Physical bound
# ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class StoppingBound:
    """Shortest physically possible stop (see :func:`stopping_bound`).

    Attributes
    ----------
    distance_m : float
        Bound on the stopping distance [m].
    mu_peak : tuple of float
        Vehicle-level peak friction ``a_max/g`` of each road surface [-].
    t_delay_s : float
        Actuator dead time charged at the initial speed [s].
    """

    distance_m: float
    mu_peak: tuple[float, ...]
    t_delay_s: float


def vehicle_peak_decel(params: VehicleParams, table: TireTable, surface_idx: int) -> float:
    """Largest braking deceleration on one surface [m/s^2], ideal per-axle control.

    Fixed point of ``a = (2*Fpk(Fz_f(a)) + 2*Fpk(Fz_r(a)))/m`` with ``Fpk(Fz)`` the peak
    of the tabulated MF braking force and the quasi-static load transfer; drag and
    rolling resistance are left out.
    """
    a = 0.8 * G_MPS2
    for _ in range(100):
        fz = params.axle_loads_n(-a) / 2.0
        fpk, _ = table.peak_brake_force(surface_idx, fz)
        a_new = 2.0 * float(np.sum(fpk)) / params.mass_kg
        if abs(a_new - a) < 1e-10:
            break
        a = a_new
    return a


def stopping_bound(vehicle: LongitudinalVehicle, v0_mps: float) -> StoppingBound:
    """Lower bound on the stopping distance from ``v0_mps`` [m/s].

    ``mu_peak`` of a surface is the vehicle-level peak deceleration over ``g``
    (:func:`vehicle_peak_decel`: both axles at the peak of the scaled MF curve under
    load transfer; on the sample tire this is above the catalogue's ``mu_peak`` because
    the file's own friction, PDX1, exceeds 1). ``t_delay`` is the dead time of the brake
    actuator: transport delay + lag time constant + half the time the rate limit needs
    to build the front peak pressure (a ramp loses half its duration). The bound is
    ``v0*t_delay`` travelled at ``v0`` and then the deceleration ``mu_peak*g`` on each
    surface, i.e. ``v0^2/(2*g*mu_peak) + v0*t_delay`` on a uniform road, plus the
    vehicle's rolling resistance and aerodynamic drag (``d(v^2)/dx = -2*(A + K*v^2)``,
    ``A = mu_peak*g + f_r*g``, ``K = rho*CdA/(2m)``; with both zero it is exactly the
    formula above). Load transfer by drag is neglected, and the dead time is an
    approximation of the lag and ramp, so a very good controller can come within ~1%
    below the bound.
    """
    p, b = vehicle.params, vehicle.params.brakes
    decels = [vehicle_peak_decel(p, vehicle.tire_table, k) for k in range(len(vehicle.road.surfaces))]
    a0 = decels[0]
    fz0 = p.axle_loads_n(-a0) / 2.0
    fpk0, _ = vehicle.tire_table.peak_brake_force(0, fz0)
    p_peak_front = fpk0[0] * vehicle.re_m / b.gain_front_nm_per_pa
    t_delay = b.delay_s + b.lag_s + 0.5 * p_peak_front / b.rate_up_pa_s
    # d(v^2)/dx = -2*(A + K*v^2): constant deceleration A plus drag K*v^2
    kq = 0.5 * p.air_density_kgm3 * p.drag_area_m2 / p.mass_kg
    x = v0_mps * t_delay
    v2 = v0_mps ** 2
    starts = list(vehicle.road.starts_m) + [math.inf]
    for k, a_peak in enumerate(decels):
        if x >= starts[k + 1]:
            continue
        big_a = a_peak + p.rolling_resistance * G_MPS2
        if kq > 0:
            need = math.log1p(kq * v2 / big_a) / (2.0 * kq)
        else:
            need = v2 / (2.0 * big_a)
        if x + need <= starts[k + 1]:
            x += need
            break
        seg = starts[k + 1] - x
        v2 = ((v2 + big_a / kq) * math.exp(-2.0 * kq * seg) - big_a / kq) if kq > 0 \
            else v2 - 2.0 * big_a * seg
        x = starts[k + 1]
    return StoppingBound(float(x), tuple(d / G_MPS2 for d in decels), float(t_delay))
