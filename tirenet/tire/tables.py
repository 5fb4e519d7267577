"""Every tabulation of a tire model, in one place, with one cached loader.

The Magic Formula evaluator (:class:`~tirenet.tire.magic_formula.MagicFormula`) validates
and broadcasts every call (~0.2 ms); simulators and estimators that run at 1 kHz on many
wheels need a lookup of well under a microsecond. Each table here samples the model once
on a fixed grid and interpolates:

======================  ========================================  ================================
table                   what it holds                              used by
======================  ========================================  ================================
:class:`TireTable`      pure ``Fx0(s, Fz)`` per friction scale     longitudinal car (ABS-v0)
:class:`CombinedTire-   combined ``Fx, Fy (kappa, alpha, Fz)``     two-track car (ESC-v0)
Table`
:class:`TireModelStack` combined tables over a friction grid       sideslip EKF (nominal tire)
:class:`SlipTable`      pure braking ``Fx(kappa, Fz)`` to the peak  braking slip bound (observers)
:class:`PeakMap`        peak braking force and slip per friction   friction-aware ABS
:func:`braking_peak_    ``|s_pk| / F_pk`` per load                  speed observer's upper bound
ratio`
======================  ========================================  ================================

:func:`load_tire` reads a ``.tir`` file once per process (the same object for the same
path), :func:`left_mirrored` says whether a file's tire is used mirrored on the left
wheels, :func:`combined_table` and :func:`tire_stack` cache the two combined tables per
file. Grids are unchanged from where the tables used to live (their outputs are
bit-identical).

Mirroring: a file measured as a right tire (TYRESIDE ``RIGHT`` or unspecified) is used as
measured on the right wheels and mirrored on the left (``Fx(kappa, -alpha)``,
``-Fy(kappa, -alpha)``, what ``MagicFormula(side=...)`` does), so the ply-steer and
conicity offsets of a left and a right tire cancel in straight running.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from tirenet.tire.magic_formula import MagicFormula
from tirenet.tire.tir import SAMPLE_TIR_61, read_tir
from tirenet.errors import InputError

__all__ = [
    "load_tire",
    "braking_curve",
    "pure_slip_forces",
    "pure_slip_peak",
    "FINE_SLIP_GRIDS",
    "left_mirrored",
    "TireTable",
    "CombinedTireTable",
    "combined_table",
    "TireModelStack",
    "tire_stack",
    "SlipTable",
    "slip_table",
    "PeakMap",
    "braking_peak_ratio",
    "tire_lookup",
]


# ---------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------

@lru_cache(maxsize=8)
def _load_tire(path: str) -> MagicFormula:
    return MagicFormula.from_tir(path)


def load_tire(tire: MagicFormula | str | Path | None = None) -> MagicFormula:
    """A :class:`MagicFormula` from a model, a ``.tir`` path, or None (``SAMPLE_TIR_61``).

    Paths are read once and cached (the same object is returned for the same path).
    """
    if isinstance(tire, MagicFormula):
        return tire
    return _load_tire(str(SAMPLE_TIR_61 if tire is None else tire))


def left_mirrored(tir_path: str | Path) -> bool:
    """True when the left wheels use the mirror image of the file's tire.

    A file measured as a right tire (TYRESIDE ``RIGHT``) or with no side is mirrored on
    the left; a ``LEFT`` file is used as measured there (and mirrored on the right).
    """
    return read_tir(tir_path).tyreside != "LEFT"


# ---------------------------------------------------------------------------------------
# Pure longitudinal (longitudinal car)
# ---------------------------------------------------------------------------------------

class TireTable:
    """Pure longitudinal Magic Formula force ``Fx0(s, Fz)`` tabulated per surface.

    The MF evaluator validates and broadcasts every call (~0.2 ms); a 1 kHz batched
    simulation needs ~1 us. The table holds ``Fx0`` at zero slip angle and camber, the
    file's pressure, on a uniform grid (slip -1..1 step ``ds``, load 0..``fz_max`` step
    ``dfz``), for each friction scale; :meth:`lookup` interpolates bilinearly (exact
    at the nodes; `tests/test_vehicle.py` checks it against the MF between them).

    Parameters
    ----------
    tire : MagicFormula
    mu_scales : sequence of float
        Friction scalings (``mu_scale`` of :meth:`MagicFormula.pure_fx`), one table each.
    fz_max_n : float
        Largest tabulated load [N]; loads above it raise in :meth:`lookup`.
    ds, dfz_n : float
        Grid steps in slip [-] and load [N].
    """

    def __init__(self, tire: MagicFormula, mu_scales: Sequence[float], *, fz_max_n: float,
                 ds: float = 5.0e-4, dfz_n: float = 200.0) -> None:
        self.tire = tire
        self.mu_scales = np.asarray(mu_scales, dtype=float)
        self.ds = float(ds)
        self.dfz = float(dfz_n)
        self.n_s = int(round(2.0 / self.ds)) + 1
        self.n_fz = int(math.ceil(fz_max_n / self.dfz)) + 1
        self.fz_max_n = (self.n_fz - 1) * self.dfz
        self.slip_grid = np.linspace(-1.0, 1.0, self.n_s)
        self.fz_grid = np.arange(self.n_fz) * self.dfz
        self.table = np.stack([_fx_table(tire, float(m), self.n_s, self.n_fz, self.dfz)
                               for m in self.mu_scales])  # (k, n_fz, n_s)
        self._flat = self.table.reshape(-1)

    def lookup(self, surface_idx: np.ndarray, slip: np.ndarray,
               fz_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interpolated force [N] and slope ``dFx/ds`` [N] at the given points.

        Parameters
        ----------
        surface_idx : numpy.ndarray of int
            Table index (into ``mu_scales``), broadcast with the others.
        slip : numpy.ndarray
            Slip ratio [-], in [-1, 1].
        fz_n : numpy.ndarray
            Vertical load per tire [N], in [0, fz_max_n].

        Returns
        -------
        fx, dfx_ds : numpy.ndarray
            Broadcast shape of the inputs.
        """
        if np.any(fz_n > self.fz_max_n):
            raise InputError(f"tire load {np.max(fz_n):.0f} N above the table's {self.fz_max_n:.0f} N")
        u = (np.clip(slip, -1.0, 1.0) + 1.0) / self.ds
        i = np.minimum(u.astype(np.intp), self.n_s - 2)
        wu = u - i
        v = fz_n / self.dfz
        j = np.minimum(v.astype(np.intp), self.n_fz - 2)
        wv = v - j
        base = (surface_idx * self.n_fz + j) * self.n_s + i
        t = self._flat
        f00, f01 = t[base], t[base + 1]
        f10, f11 = t[base + self.n_s], t[base + self.n_s + 1]
        lo = f00 + wu * (f01 - f00)
        hi = f10 + wu * (f11 - f10)
        fx = lo + wv * (hi - lo)
        slope = ((1.0 - wv) * (f01 - f00) + wv * (f11 - f10)) / self.ds
        return fx, slope

    def peak_brake_force(self, surface_idx: int, fz_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Largest braking force magnitude [N] and its slip [-] at loads ``fz_n`` [N].

        Searched on the slip grid in [-1, 0] and interpolated linearly in load.
        """
        neg = self.table[surface_idx][:, : self.n_s // 2 + 1]        # slips -1..0
        k = np.argmin(neg, axis=1)
        fpk = -neg[np.arange(self.n_fz), k]
        spk = self.slip_grid[k]
        fz = np.asarray(fz_n, dtype=float)
        return np.interp(fz, self.fz_grid, fpk), np.interp(fz, self.fz_grid, spk)


# Tables per tire object, weakly keyed: a table lives as long as its tire, and a new tire
# (even one that reuses a collected tire's ``id``) never sees another tire's tables.
# (Before: an ``lru_cache`` keyed by ``id(tire)`` plus a dict that pinned every tire ever
# tabulated; the pinning kept ids from being reused, so it leaked instead of going stale.)
_FX_TABLES: weakref.WeakKeyDictionary[MagicFormula, dict[tuple, np.ndarray]] = weakref.WeakKeyDictionary()


def _fx_table(tire: MagicFormula, mu_scale: float, n_s: int, n_fz: int, dfz: float) -> np.ndarray:
    per_tire = _FX_TABLES.setdefault(tire, {})
    key = (float(mu_scale), int(n_s), int(n_fz), float(dfz))
    tab = per_tire.get(key)
    if tab is None:
        s = np.linspace(-1.0, 1.0, n_s)
        fz = np.maximum(np.arange(n_fz) * dfz, 1.0)
        tab = tire.pure_fx(s[None, :], fz[:, None], mu_scale=mu_scale)
        tab[0] = 0.0  # no load, no force
        tab.setflags(write=False)
        if len(per_tire) >= 64:
            per_tire.pop(next(iter(per_tire)))
        per_tire[key] = tab
    return tab


# ---------------------------------------------------------------------------------------
# Combined slip (two-track car, EKF)
# ---------------------------------------------------------------------------------------

class CombinedTireTable:
    """Combined-slip ``Fx(kappa, alpha, Fz)``, ``Fy(kappa, alpha, Fz)`` of one tire, tabulated.

    ``MagicFormula.forces`` validates and broadcasts every call (~0.2 ms); a 1 kHz
    four-wheel simulation needs well under a microsecond per wheel. The table holds the
    forces of the tire **as measured** (its file's TYRESIDE) at zero camber and the
    file's pressure, with friction scaling ``mu_scale``, on a grid that is dense near
    zero slip: ``kappa = k0*sinh(u)``, ``alpha = a0*sinh(w)`` with ``u``, ``w`` uniform,
    and uniform in load. The mirrored tire (other side) is
    ``Fx(kappa, -alpha)``, ``-Fy(kappa, -alpha)`` (what ``MagicFormula(side=...)`` does).

    Parameters
    ----------
    tire : MagicFormula
        Evaluated as measured (``side=None``).
    mu_scale : float
        ``mu_scale`` of :meth:`MagicFormula.forces` (> 0).
    fz_max_n : float
        Largest tabulated load [N]; larger loads are clamped in the kernel (a wheel
        would need > 2.5x its static load to get there).
    n_kappa, n_alpha, dfz_n, kappa0, alpha0, alpha_max_rad
        Grid: sizes, load step [N], the sinh scales and the largest slip angle [rad]
        (slip angles beyond it use the value at it: the force is flat there).
    """

    def __init__(self, tire: MagicFormula, mu_scale: float, *, fz_max_n: float = 12000.0,
                 n_kappa: int = 161, n_alpha: int = 161, dfz_n: float = 500.0,
                 kappa0: float = 0.01, alpha0: float = 0.02,
                 alpha_max_rad: float = 1.4) -> None:
        if not mu_scale > 0:
            raise InputError(f"mu_scale must be > 0, got {mu_scale}")
        self.mu_scale = float(mu_scale)
        self.kappa0, self.alpha0 = float(kappa0), float(alpha0)
        self.umax = math.asinh(1.0 / self.kappa0)
        self.wmax = math.asinh(alpha_max_rad / self.alpha0)
        self.du = 2.0 * self.umax / (n_kappa - 1)
        self.dw = 2.0 * self.wmax / (n_alpha - 1)
        self.dfz = float(dfz_n)
        n_fz = int(math.ceil(fz_max_n / dfz_n)) + 1
        self.fz_max_n = (n_fz - 1) * self.dfz
        self.kappa_grid = self.kappa0 * np.sinh(np.linspace(-self.umax, self.umax, n_kappa))
        self.kappa_grid[[0, -1]] = (-1.0, 1.0)
        self.alpha_grid = self.alpha0 * np.sinh(np.linspace(-self.wmax, self.wmax, n_alpha))
        self.fz_grid = np.arange(n_fz) * self.dfz
        k, a, f = np.meshgrid(self.kappa_grid, self.alpha_grid, np.maximum(self.fz_grid, 1.0),
                              indexing="ij")
        out = tire.forces(k, a, f, mu_scale=self.mu_scale, combined=True)
        self.fx = np.ascontiguousarray(out.fx)
        self.fy = np.ascontiguousarray(out.fy)
        self.fx[:, :, 0] = 0.0  # no load, no force
        self.fy[:, :, 0] = 0.0
        self.fx.setflags(write=False)
        self.fy.setflags(write=False)

    @property
    def grid_params(self) -> np.ndarray:
        """``(k0, umax, du, a0, wmax, dw, dfz)`` as the kernel reads them."""
        return np.array([self.kappa0, self.umax, self.du, self.alpha0, self.wmax, self.dw,
                         self.dfz])

    def lookup(self, kappa: np.ndarray, alpha: np.ndarray, fz_n: np.ndarray,
               mirrored: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Interpolated ``Fx``, ``Fy`` [N] (tirenet convention) at the given points."""
        k, a, f = np.broadcast_arrays(np.asarray(kappa, float), np.asarray(alpha, float),
                                      np.asarray(fz_n, float))
        fx = np.empty(k.shape)
        fy = np.empty(k.shape)
        g = self.grid_params
        for idx in np.ndindex(k.shape):
            fx[idx], fy[idx], _ = _tire_lookup(self.fx, self.fy, g, k[idx], a[idx], f[idx],
                                               mirrored)
        return fx, fy


@lru_cache(maxsize=16)
def combined_table(tir_path: str, mu_scale: float) -> tuple[CombinedTireTable, bool]:
    """The two-track car's :class:`CombinedTireTable` of a file at one friction scale.

    Built once per ``(tir_path, mu_scale)`` and process; returns the table and
    :func:`left_mirrored` of the file.
    """
    tire = MagicFormula.from_tir(tir_path)
    return CombinedTireTable(tire, mu_scale), left_mirrored(tir_path)


@njit(cache=True, inline="always")
def _cell(u, n):
    """Cell index and fraction of a grid coordinate ``u``, clamped to ``[0, n-1]``."""
    u = min(max(u, 0.0), n - 1.0)
    i = min(int(u), n - 2)
    return i, u - i


@njit(cache=True, inline="always")
def _tire_lookup(tfx, tfy, g, kappa, alpha, fz, mirrored):
    """Trilinear interpolation: returns (Fx, Fy, dFx/dkappa)."""
    if mirrored:
        alpha = -alpha
    k0, umax, du, a0, wmax, dw, dfz = g[0], g[1], g[2], g[3], g[4], g[5], g[6]
    nk, na, nf = tfx.shape
    i, wu = _cell((math.asinh(kappa / k0) + umax) / du, nk)
    j, ww = _cell((math.asinh(alpha / a0) + wmax) / dw, na)
    m, wv = _cell(fz / dfz, nf)
    fx = 0.0
    fy = 0.0
    fx_i0 = 0.0
    fx_i1 = 0.0
    for di in range(2):
        cu = wu if di == 1 else 1.0 - wu
        for dj in range(2):
            cw = ww if dj == 1 else 1.0 - ww
            for dm in range(2):
                cv = wv if dm == 1 else 1.0 - wv
                c = cu * cw * cv
                x = tfx[i + di, j + dj, m + dm]
                fx += c * x
                fy += c * tfy[i + di, j + dj, m + dm]
                if di == 0:
                    fx_i0 += cw * cv * x
                else:
                    fx_i1 += cw * cv * x
    # slope in kappa of the cell: d kappa = k0*(sinh(u1) - sinh(u0))
    dk = k0 * (math.sinh((i + 1) * du - umax) - math.sinh(i * du - umax))
    slope = (fx_i1 - fx_i0) / dk
    if mirrored:
        fy = -fy
    return fx, fy, slope


tire_lookup = _tire_lookup
"""Public name of the trilinear lookup kernel: ``(tfx, tfy, g, kappa, alpha, fz, mirrored)
-> (Fx, Fy, dFx/dkappa)`` [N, N, N] (numba, callable from other kernels)."""


class TireModelStack(NamedTuple):
    """Combined-slip MF tables of one tire at the friction scales ``mu_grid`` (stacked).

    A named tuple, so that the numba kernels take it whole (the sideslip EKF's
    :func:`~tirenet.estimation.observers.model_accels` and its users).
    """

    fx: np.ndarray        # (n_mu, nk, na, nf)
    fy: np.ndarray
    grid: np.ndarray      # CombinedTireTable.grid_params
    mu_grid: np.ndarray
    left_mirrored: bool


@lru_cache(maxsize=4)
def tire_stack(tir_path: str, mu_grid: tuple) -> TireModelStack:
    """Build (once per process) the EKF's tire tables (~0.2 s per friction scale).

    Parameters
    ----------
    tir_path : str
        The (nominal) tire's ``.tir`` file.
    mu_grid : tuple of float
        Friction scales (MF ``mu_scale`` relative to the file), ascending.
    """
    tire = MagicFormula.from_tir(tir_path)
    mirrored = left_mirrored(tir_path)
    tabs = [CombinedTireTable(tire, m, n_kappa=81, n_alpha=101, dfz_n=1000.0,
                              kappa0=0.02, alpha0=0.02) for m in mu_grid]
    fx = np.ascontiguousarray(np.stack([t.fx for t in tabs]))
    fy = np.ascontiguousarray(np.stack([t.fy for t in tabs]))
    return TireModelStack(fx, fy, tabs[0].grid_params, np.array(mu_grid, float), mirrored)


# ---------------------------------------------------------------------------------------
# Braking peaks (observers, friction-aware ABS)
# ---------------------------------------------------------------------------------------

class SlipTable(NamedTuple):
    """Pure braking ``Fx(kappa, Fz)`` of the car's tire at the file's friction (mu scale 1).

    ``fz`` (nz,) loads [N], ``kappa`` (nk,) slip ratios from 0 down to the dry peak,
    ``fx`` (nz, nk) forces [N] (package convention: negative when braking). Used by
    :func:`braking_slip_bound` (a named tuple: the kernels take it whole).
    """

    fz: np.ndarray
    kappa: np.ndarray
    fx: np.ndarray


@lru_cache(maxsize=4)
def slip_table(tir_path: str = str(SAMPLE_TIR_61)) -> SlipTable:
    """Build (once per process) the :class:`SlipTable` of a ``.tir`` file."""
    tire = MagicFormula.from_tir(tir_path)
    fz = np.linspace(500.0, 10000.0, 20)
    k = -np.linspace(0.0, 0.3, 241)
    fx = np.array([tire.pure_fx(k, z) for z in fz])
    n = int(np.max(np.argmin(fx, axis=1))) + 1          # up to the (latest) dry peak
    return SlipTable(fz, np.ascontiguousarray(k[:n]), np.ascontiguousarray(fx[:, :n]))


class PeakMap:
    """Peak of the braking force of a tire scaled to a friction, as a lookup.

    The friction ``mu`` is the tire's peak friction ``max|Fx|/Fz`` at the reference
    load ``fz_ref_n``; it maps to the MF scaling ``mu_scale = mu / mu_peak(scale 1)``
    (LMUX scales the peak factor D linearly). For each ``mu_scale`` on a grid and each
    load the table holds the peak force [N] and its slip [-] (interpolated bilinearly).

    Parameters
    ----------
    tire : MagicFormula
    fz_ref_n : float
        Load at which ``mu`` is defined [N].
    fz_max_n : float
        Largest load of the table [N] (loads above are held at it).
    """

    def __init__(self, tire: MagicFormula, fz_ref_n: float, fz_max_n: float) -> None:
        self.tire = tire
        self.fz_ref_n = float(fz_ref_n)
        self.scales = np.linspace(0.04, 1.6, 40)
        self.fz = np.linspace(500.0, fz_max_n, 16)
        s = np.linspace(-0.5, 0.0, 1001)
        f = tire.pure_fx(s[None, None, :], self.fz[None, :, None],
                         mu_scale=self.scales[:, None, None])      # (scales, fz, slip)
        k = np.argmin(f, axis=2)
        self.peak_force = -np.take_along_axis(f, k[..., None], axis=2)[..., 0]
        self.peak_slip = s[k]
        ref = tire.pure_fx(s, self.fz_ref_n)
        self.mu_unscaled = float(-ref.min() / self.fz_ref_n)

    def mu_scale(self, mu: float) -> float:
        """MF scaling for a tire peak friction ``mu`` [-]."""
        return float(np.clip(mu / self.mu_unscaled, self.scales[0], self.scales[-1]))

    def mu_of_scale(self, mu_scale: float) -> float:
        """Tire peak friction at ``fz_ref_n`` of an MF scaling (inverse of :meth:`mu_scale`)."""
        return float(-self.tire.pure_fx(np.linspace(-0.5, 0.0, 1001), self.fz_ref_n,
                                        mu_scale=mu_scale).min() / self.fz_ref_n)

    def __call__(self, mu: float, fz_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Peak force magnitude [N] and its slip [-] at friction ``mu`` and loads ``fz_n``."""
        sc = self.mu_scale(mu)
        u = np.interp(sc, self.scales, np.arange(self.scales.size))
        i = min(int(u), self.scales.size - 2)
        w = u - i
        fz = np.clip(np.asarray(fz_n, dtype=float), self.fz[0], self.fz[-1])
        out = []
        for tab in (self.peak_force, self.peak_slip):
            row = (1 - w) * tab[i] + w * tab[i + 1]
            out.append(np.interp(fz, self.fz, row))
        return out[0], out[1]


def braking_curve(tire: MagicFormula, fz_n: float, mu_scale: float,
                  n_slip: int = 2001) -> tuple[np.ndarray, np.ndarray]:
    """A tire's pure-slip braking curve: slip magnitudes and ``|Fx|/Fz`` at one load.

    Parameters
    ----------
    tire : MagicFormula
    fz_n : float
        Load [N].
    mu_scale : float
        Friction scale of the file [-].
    n_slip : int
        Slip samples, uniform on the slip magnitude [0, 0.5].

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Slip magnitude [-] and ``|Fx|/Fz`` [-] (braking, slip ``-k``), each shape (n_slip,).
        Used by :class:`tirenet.vehicle.point_mass.BrakingSlip` and the CMBS env's peak.
    """
    k, f = pure_slip_forces(tire, fz_n, mu_scale, "x", 0.5, n_slip)
    return k, f / fz_n


def pure_slip_forces(tire: MagicFormula, fz_n: float, mu_scale: float | None = None,
                     direction: str = "x", max_slip: float = 0.5,
                     n_slip: int = 2001) -> tuple[np.ndarray, np.ndarray]:
    """A tire's pure-slip force magnitude over a uniform slip grid at one load.

    Parameters
    ----------
    tire : MagicFormula
    fz_n : float
        Load [N].
    mu_scale : float, optional
        Friction scale of the file [-] (None: the file as measured).
    direction : {"x", "y"}
        ``"x"``: braking, ``|Fx|`` at slip ratio ``-s``; ``"y"``: ``|Fy|`` at slip angle ``s`` [rad].
    max_slip : float
        Largest slip magnitude [-] or [rad]; the grid is ``linspace(0, max_slip, n_slip)``.
    n_slip : int
        Slip samples.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The slip magnitudes and the force magnitudes [N], each shape (n_slip,). Peaks are
        taken on the forces (``argmax``) before any division by the load, so that a peak
        slip does not depend on rounding.
    """
    if direction not in ("x", "y"):
        raise ValueError(f"direction must be 'x' or 'y', got {direction!r}")
    s = np.linspace(0.0, max_slip, n_slip)
    kw = {} if mu_scale is None else {"mu_scale": mu_scale}
    f = tire.pure_fx(-s, fz_n, **kw) if direction == "x" else tire.pure_fy(s, fz_n, **kw)
    return s, np.abs(np.asarray(f, float))


FINE_SLIP_GRIDS = {"x": (0.5, 5001), "y": (0.4, 4001)}
"""``(max_slip, n_slip)`` of :func:`pure_slip_peak` per direction: slip ratio to 0.5 in steps of
1e-4, slip angle to 0.4 rad in steps of 1e-4 rad (the drive-cycle benches' grids)."""


def pure_slip_peak(tire: MagicFormula, fz_n: float, mu_scale: float | None = None,
                   direction: str = "x") -> tuple[float, float]:
    """The pure-slip peak on :data:`FINE_SLIP_GRIDS`: ``(slip at the peak, max |F| / Fz)``.

    Parameters
    ----------
    tire : MagicFormula
    fz_n : float
        Load [N].
    mu_scale : float, optional
        Friction scale of the file [-] (None: the file as measured).
    direction : {"x", "y"}
        As :func:`pure_slip_forces`.

    Returns
    -------
    (float, float)
        Slip magnitude at the peak ([-] or [rad]) and the peak friction ``max|F|/Fz`` [-].
    """
    s, f = pure_slip_forces(tire, fz_n, mu_scale, direction, *FINE_SLIP_GRIDS[direction])
    k = int(np.argmax(f))
    return float(s[k]), float(f[k]) / fz_n


def braking_peak_ratio(tire: MagicFormula, fz_grid_n: np.ndarray,
                       n_slip: int = 2001) -> np.ndarray:
    """``|s_pk| / F_pk`` [1/N] of the file's dry braking peak at each load of ``fz_grid_n``.

    The peak is searched on ``n_slip`` slip ratios uniform in [-0.5, 0] (the file as
    measured, no friction scaling). Used by :class:`~tirenet.estimation.observers.
    SpeedObserver` for its upper speed bound.

    Parameters
    ----------
    tire : MagicFormula
    fz_grid_n : numpy.ndarray
        Loads [N], shape (n,).
    n_slip : int
        Slip samples.

    Returns
    -------
    numpy.ndarray
        Shape (n,).
    """
    fz_grid = np.asarray(fz_grid_n, dtype=float)
    n = fz_grid.size
    sl = np.linspace(-0.5, 0.0, n_slip)
    fx = np.asarray(tire.pure_fx(sl[None, :], np.broadcast_to(fz_grid[:, None], (n, sl.size))))
    k = np.argmin(fx, axis=1)
    return np.abs(sl[k]) / (-fx[np.arange(n), k])
