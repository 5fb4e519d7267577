"""Steady-state Magic Formula tyre model (MF 5.0, 5.2, 6.1, 6.2, PAC2002) from ``.tir`` files.

Equations
---------
Pacejka, H. B. (2012). *Tire and Vehicle Dynamics*, 3rd ed., Butterworth-Heinemann,
ch. 4, eqs. 4.E1-4.E78; with the departures of the reference evaluator MFeval
(M. Furlan, BSD-3-Clause), which were chosen to match TNO's MF-Tyre solver.
Numeric reference: MFeval's ``+mfeval/Solver.m`` as vendored in the public repository
``LHRIC/Vogel_SIM`` (path ``+mfeval/Solver.m``, commit 183525f; MFeval version that
treats FITTYP 6 and 21 as MF 5.2) and cross-read against its Julia port
``matheusft/MFeval_julia`` (``src/solver/*.jl``). Every equation below is commented with
its number: ``4.Exx`` (book), ``Axx`` (Besselink, Schmeitz & Pacejka 2010, "An improved
Magic Formula/Swift tyre model that can handle inflation pressure changes", VSD 48:S1,
appendix), ``MF52`` (MF-Tyre 5.2 equation manual, as coded in MFeval).

Departures from the book, as in MFeval
--------------------------------------
- ``A_mu = 1`` in the degressive friction scaling 4.E8,
  ``LMUX' = A_mu*LMUX*/(1 + (A_mu - 1)*LMUX*)``, so ``LMUX' = LMUX*`` (the book suggests
  ``A_mu = 10``; MFeval found ``A_mu = 1`` to match TNO). ``A_mu`` is the ``a_mu``
  keyword of :class:`MagicFormula`.
- The slip angle is used directly, ``alpha* = alpha`` and ``gamma* = gamma`` (MFeval's
  default ``useAlphaStar = false``; the book's 4.E3/4.E4 use ``tan(alpha)`` and
  ``sin(gamma)``).
- Trail slope ``Bt`` from A58 (the book's 4.E40 uses a ``QBZ6`` that no file has) and peak
  trail ``Dt`` from A60 (``QDZ3*gamma``, not ``QDZ3*|gamma|`` as in 4.E43).
- Combined slip aligning moment: equivalent slip angles from A54/A55
  (``atan(sqrt(tan(a)^2 + (Kxk/Kya')^2*kappa^2))*sign(a)``) instead of 4.E77/4.E78; Fx
  moment arm ``s`` from A56 (``Fy/Fz0`` with the unscaled ``FNOMIN``, ``gamma``); the
  residual moment 4.E75 without the ``cos(alpha')`` factor; the combined trail ``t``
  multiplied by ``LFZO``; ``Fy'`` of 4.E74 is ``Gyk*Fy0`` with ``Fy0`` evaluated at
  ``gamma = 0`` while ``Gyk`` keeps the camber. MF 5.2 uses the MF-Tyre 5.2 form
  ``Mz = -t*(Fy - SVyk) + Mzr + s*Fx`` with ``SVyk`` computed, as in MFeval 4.0.0
  (``Solver.m`` in mathworks/Simscape-Vehicle-Templates, ``Libraries/Vehicle/Tire/MFEval/
  MFeval_4p0/MFeval/+mfeval/``, ``calculateMz``), from the zero-camber friction
  ``muy(gamma = 0)``; the older copy first transcribed here used the ``SVyk`` of ``Fy``
  (``mf52_mz="legacy"``). The two differ only where camber and slip ratio are both
  non-zero (up to ~0.3 % of peak Mz on the MF 5.2 sample).
- MF 5.2: no pressure terms (``dpi = 0``); MF 5.2 camber shift ``PHY3`` in ``SHy``; the
  MF 5.2 sine form of the cornering stiffness, i.e. 4.E25 with ``PKY4 = 2`` (``PKY4``
  defaults to 2 when a file does not give it). The MF 5.2 camber scale factors
  ``LGAX``, ``LGAY``, ``LGAZ`` are not applied (as in MFeval); a warning is issued when
  a file sets one to a value other than 1.
- All curvature factors are capped at 1 (``Ex, Ey, Et, Exa, Eyk <= 1``), as the book
  states for 4.E14, 4.E24, 4.E44, 4.E56, 4.E64 and an older MFeval release applied.
  The current MFeval ``Solver.m`` has the clips on ``Ex`` and ``Exa`` commented out; we
  keep them because without them the curve is not physical where they exceed 1: the
  MF 5.2 sample's Fx changes sign at a locked wheel under twice its nominal load
  (``Ex = 1.31``), and its combined Fx differs by up to ~200 N below Fz ~ 3250 N
  (``Exa > 1``); ``tests/test_mf_reference.py`` pins both behaviours.

PAC2002 and MF-Tyre 5.0 (FITTYP 5)
----------------------------------
Both are evaluated with the MF 5.2 equations above (``MF5_FAMILY``), including the
MFeval 4.0.0 combined Mz and the sign conversion at the edge. PAC2002 is the Adams/Chrono
name of the Pacejka 2002 formulation (Pacejka 2012, ch. 4, with ``PKY4 = 2``, no pressure
terms, camber through ``gamma``), which MF-Tyre 5.x implements; Project Chrono evaluates
both its PAC2002 files and its FEDA MF 5.0 files (the ``335_65R22_5_G275MSA_*psi.tir``
files) with one routine, ``ChPac02Tire::CalcFxyMz`` (projectchrono/chrono,
``src/chrono_vehicle/wheeled_vehicle/tire/ChPac02Tire.cpp``, read at commit 07ecad77;
not copied). Where that routine departs from MF 5.2 as MFeval evaluates it, tirenet keeps
the MF 5.2 form and says so here (among others; these are the ones found):

- Chrono multiplies camber by ``LGAX``/``LGAY``/``LGAZ``; tirenet, like MFeval for MF 5.2,
  does not apply them and warns when a file sets one to a value other than 1.
- Chrono writes ``1 + PDY3*gamma^2`` in ``muy`` and puts ``LMUY`` into ``Kya``; tirenet uses
  4.E23 (``1 - PDY3*gamma^2``) and 4.E25 (no ``LMUY``), as MFeval.
- Chrono divides by ``Cx*Dx + 0.1`` (not ``eps``) in ``Bx``/``By``, clamps ``Bx*kappa`` to
  (-pi/2, pi/2) and, by default, combines slips with a friction ellipse; tirenet uses
  4.E16/4.E26 with ``eps``, no clamp, and the Pacejka weighting functions (Chrono's
  ``m_use_friction_ellipsis = false`` branch, which has ``Mz = -t*(Fy - SVyk) + Mzr + s*Fx``
  like MF 5.2).
- Chrono's cornering stiffness ``Ky`` has ``LMUY`` but no ``LKY``; tirenet scales 4.E25
  by ``LKY`` (and not by ``LMUY``), as MFeval.
- Chrono uses ``cos(alpha)``, not ``cos(alpha')``, in the pneumatic trail ``t`` and the
  residual moment ``Mzr``; tirenet follows MFeval: ``cos(alpha')`` of 4.E6 in ``t`` and
  the pure ``Mzr0`` (it equals ``cos(alpha)`` unless a speed is given), none in the
  combined ``Mzr`` (see above).
- Chrono's equivalent slip angle ``alpha_teq`` (combined Mz) takes the sign of ``kappa``;
  tirenet's (A54) takes the sign of the slip angle, as MFeval.
- Chrono's trail ``t`` is not multiplied by ``LFZO``; tirenet's is, as MFeval.
- Chrono's Fx moment arm ``s`` uses ``Fy/Fz0'`` (scaled nominal load); tirenet's (A56)
  uses ``Fy/Fz0`` with the unscaled ``FNOMIN``, as MFeval.
- Published PAC2002 and MF 5.0 files omit some combined-slip coefficients (``_mf_keys.
  OPTIONAL_MF5``); those are 0 with a :class:`TirDefaultWarning` (the interaction they
  describe is then absent), any other missing coefficient refuses the file unless
  ``allow_defaults=True``.

No published force outputs of the tir-wild PAC2002/MF 5.0 files were found to compare
against; ``tests/test_tir_formats.py`` checks finiteness, signs and peak friction over
each file's declared slip, slip-angle, camber and load ranges (pure and combined slip;
the combined-slip signs only where the other slip is moderate, with the known flips of
combined Fx at large slip angles pinned), and that a PAC2002/FITTYP 5 file with the
MF 5.2 sample's coefficients reproduces the MF 5.2 forces bit for bit. Four Chrono
PAC2002 files have a slip stiffness ``Kxk`` that changes sign below ``1.5*FZMAX``
(their own ``PKX1..3``; Chrono's ``Kx`` changes sign at the same load): their accepted
load range is capped there (:attr:`MagicFormula.max_load_n`).

Plausibility on load
--------------------
:func:`check_plausibility` runs at construction (``check=True``): non-positive NOMPRES,
INFLPRES, VERTICAL_STIFFNESS (errors where the model divides by them), ``PKY2 = 0``
(error), a slip stiffness that changes sign below the largest accepted load (warning;
where Kxk is positive at low loads the accepted load range is capped at the sign change,
and larger loads are refused), peak friction
outside :data:`PEAK_FRICTION_RANGE` (warning), forces NaN or identically zero on a grid
over the declared ranges (errors). Loads above ``max_load_factor*FZMAX`` are refused by
every evaluation method (without the cap, the MF 6.1 sample's Fx had the wrong sign at
1e12 N and was NaN at 1e300 N).

Simplifications (stated, not hidden)
------------------------------------
- Turn slip is ignored: all zeta factors of 4.E77-4.E105 are 1 (``phi = 0``).
- No low-speed model, no input saturation: slip ratio, slip angle, camber, load and
  pressure are used exactly as given. The file's ranges (KPUMIN/KPUMAX, ALPMIN/ALPMAX,
  CAMMIN/CAMMAX, FZMIN/FZMAX, PRESMIN/PRESMAX) are reported in
  :attr:`MagicFormula.valid_ranges`; evaluating outside them is extrapolation (MFeval
  would clip the inputs there, and use ``max(Fz, FZMIN)`` in the moment equations).
- Forward rolling only (``Vx > 0``); ``cos(alpha')`` of 4.E6 is ``cos(alpha)`` unless a
  speed is given, then ``Vcx/(Vc + eps)`` exactly as MFeval computes it.
- Speed-dependent friction (4.E7, ``LMUV``): used when the file has a non-zero ``LMUV``;
  then ``speed_mps`` is required. Files without ``LMUV`` behave as ``LMUV = 0`` (MFeval
  always uses ``LMUV = 0``; standard MF 6.1 files have no ``LMUV``).
- A coefficient absent from the file is 0 (scale factors: 1; ``PKY4``: 2), i.e. its term
  has no effect; a few core coefficients (``_REQUIRED``) must be present. For the two
  sample files this equals MFeval's defaults; for other files MFeval would substitute
  its own sample values for a missing combined-slip coefficient (e.g. ``RBX1 = 20``).

Sign convention
---------------
The ``.tir`` coefficients and MFeval are in ISO-W. tirenet's convention (slip ratio
``(Omega*Re - Vx)/Vx``, negative when braking; ``Fx`` with the sign of the slip ratio;
``Fy`` opposing the slip angle; ``Mz`` with the sign of the slip angle at small angles)
coincides with ISO-W for a tyre evaluated as measured; the conversion is made explicit in
:func:`_package_to_iso_w` (inputs) and :func:`_iso_w_to_package` (outputs), which also
apply the TYRESIDE mirroring when the tyre is mounted on the other side than the one it
was measured on. ``camber`` is the ISO-W inclination angle ``gamma`` of the file.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final, Literal, TypeVar, cast, overload

import numpy as np

from tirenet.tire._mf_keys import (
    MF5_CAMBER_SCALES,
    MF6_ONLY,
    OPERATING,
    OPTIONAL_ALL,
    OPTIONAL_MF5,
    REQUIRED,
    SCALE_FACTORS,
    USED,
)
from tirenet.tire.tir import TirFile, TirFormatError, read_tir
from tirenet.errors import InputError

__all__ = [
    "MAX_LOAD_FACTOR",
    "PEAK_FRICTION_RANGE",
    "Finding",
    "MagicFormula",
    "TirDefaultWarning",
    "TirPlausibilityWarning",
    "TireForces",
    "check_plausibility",
]

#: Versions evaluated with the MF 5.2 equations: MF-Tyre 5.0 (FITTYP 5), MF 5.2 (FITTYP 6,
#: 21) and PAC2002 (Adams/Chrono, no FITTYP).
MF5_FAMILY: Final = frozenset({"5.0", "5.2", "PAC2002"})
#: Default of ``max_load_factor``: loads above this multiple of FZMAX are refused.
MAX_LOAD_FACTOR: Final = 1.5
#: Peak friction coefficients outside this range [-] are flagged as implausible.
PEAK_FRICTION_RANGE: Final = (0.1, 3.0)

_Mf52Mz = Literal["mfeval-4.0", "legacy"]
_R = TypeVar("_R")


class TirDefaultWarning(UserWarning):
    """Coefficients absent from a ``.tir`` file were taken as 0 (their terms are off)."""


class TirPlausibilityWarning(UserWarning):
    """A ``.tir`` file loads but is physically implausible somewhere in its ranges."""


@dataclass(frozen=True)
class Finding:
    """One result of :func:`check_plausibility`.

    Attributes
    ----------
    rule : str
        Short rule name (``"positive"``, ``"pky2"``, ``"slip_stiffness_sign"``,
        ``"peak_friction"``, ``"finite"``, ``"nonzero"``).
    key : str
        The key (or keys) concerned.
    severity : {"error", "warning"}
    message : str
        What is wrong, naming the key and the value.
    line : int or None
        Line of the key in the file, where known.
    """

    rule: str
    key: str
    severity: Literal["error", "warning"]
    message: str
    line: int | None = None


def _line(tir: TirFile, key: str) -> int | None:
    """Line where ``key`` is set in any section of ``tir`` (first found), else None."""
    for section, values in tir.sections.items():
        if key in values:
            return tir.line_of(section, key)
    return None

#: Small number of 4.E6a (protects divisions by Kxk, Kya, Dx, Dy, Vc).
_EPS: Final = 1e-6

_SCALE_FACTORS: Final = SCALE_FACTORS
_REQUIRED: Final = REQUIRED
_USED: Final = USED
_DEFAULTS: Final[Mapping[str, float]] = {"PKY4": 2.0, "LMUV": 0.0}


@dataclass(frozen=True)
class TireForces:
    """Tyre forces and aligning moment in tirenet's sign convention.

    Attributes
    ----------
    fx : numpy.ndarray
        Longitudinal force [N], sign of the slip ratio. Shape: the broadcast shape of
        the inputs.
    fy : numpy.ndarray
        Lateral force [N], opposing the slip angle. Same shape.
    mz : numpy.ndarray
        Aligning moment [N*m], sign of the slip angle at small angles. Same shape.
    """

    fx: np.ndarray
    fy: np.ndarray
    mz: np.ndarray


# ---------------------------------------------------------------------------------------
# Sign-convention edge
# ---------------------------------------------------------------------------------------

def _package_to_iso_w(
    slip_ratio: np.ndarray, slip_angle: np.ndarray, camber: np.ndarray, *, mirror: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Convert tirenet inputs to the ISO-W inputs ``(kappa, alpha, gamma)`` of the file.

    Slip ratio: ISO-W ``kappa = -Vsx/|Vcx| = (Omega*Re - Vx)/Vx`` (Pacejka 2012 eq. 2.5,
    MFeval ``Vsx = -kappa*|Vcx|``) is tirenet's slip ratio, unchanged (negative when
    braking). Slip angle: ISO-W ``tan(alpha) = Vsy/|Vcx|`` (MFeval ``Vsy = tan(alpha)*|Vcx|``,
    "due to the ISO sign convention, eq. 2.12 does not need a negative sign"); a positive
    alpha gives a negative ``Fy`` (``Kya ~ PKY1 < 0`` in every file) and a positive ``Mz``
    (``Mz0 = -t*Fy0`` with trail ``t > 0``). That is tirenet's convention ("Fy opposes the
    slip angle, Mz has the sign of the slip angle"), so the slip angle is unchanged too.
    Camber is passed in the file's ISO-W inclination-angle sense.

    Mirroring (``mirror=True``, tyre mounted on the other vehicle side than the file's
    TYRESIDE): the tyre is reflected in its wheel-centre x-z plane, which reverses the
    lateral quantities: ``alpha -> -alpha``, ``gamma -> -gamma`` (and ``Fy -> -Fy``,
    ``Mz -> -Mz`` at the output, see :func:`_iso_w_to_package`); ``kappa`` and ``Fx`` are
    unchanged. This is the MF-Tyre mirroring of TYRESIDE; MFeval reads TYRESIDE but never
    mirrors (it evaluates every file as measured, which is the default here).

    Parameters
    ----------
    slip_ratio, slip_angle, camber : numpy.ndarray
        tirenet slip ratio [-], slip angle [rad], inclination angle [rad]; same shape.
    mirror : bool
        Whether to mirror the tyre.

    Returns
    -------
    kappa, alpha, gamma : numpy.ndarray
        ISO-W inputs of the Magic Formula, same shape.
    """
    if mirror:
        return slip_ratio, -slip_angle, -camber
    return slip_ratio, slip_angle, camber


@overload
def _iso_w_to_package(
    fx: np.ndarray, fy: np.ndarray, mz: np.ndarray, *, mirror: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@overload
def _iso_w_to_package(
    fx: np.ndarray | None, fy: np.ndarray | None, mz: np.ndarray | None, *, mirror: bool
) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]: ...


def _iso_w_to_package(
    fx: np.ndarray | None, fy: np.ndarray | None, mz: np.ndarray | None, *, mirror: bool
) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """Convert ISO-W Magic Formula outputs to tirenet's convention.

    The derivation is in :func:`_package_to_iso_w`: for a tyre evaluated as measured the
    mapping is the identity (ISO-W ``Fx`` has the sign of ``kappa``, ISO-W ``Fy`` is
    negative for positive ``alpha``, ISO-W ``Mz`` is positive for small positive
    ``alpha``, which is tirenet's convention). With ``mirror=True`` the lateral outputs
    change sign: the mirrored tyre gives ``Fy_m(alpha, gamma) = -Fy(-alpha, -gamma)`` and
    ``Mz_m(alpha, gamma) = -Mz(-alpha, -gamma)``, ``Fx_m(alpha, gamma) = Fx(-alpha, -gamma)``,
    so the sign convention is kept while the file's asymmetries (ply-steer, conicity,
    camber) are reflected.

    Parameters
    ----------
    fx, fy, mz : numpy.ndarray or None
        ISO-W ``Fx`` [N], ``Fy`` [N], ``Mz`` [N*m] evaluated at the inputs returned by
        :func:`_package_to_iso_w`; ``None`` passes through.
    mirror : bool
        Whether the tyre is mirrored.

    Returns
    -------
    fx, fy, mz : numpy.ndarray or None
        The same quantities in tirenet's convention.
    """
    if mirror:
        return fx, (None if fy is None else -fy), (None if mz is None else -mz)
    return fx, fy, mz


# ---------------------------------------------------------------------------------------
# Shared Magic Formula kernels
# ---------------------------------------------------------------------------------------

def _sign_nonzero(x: np.ndarray) -> np.ndarray:
    """``sign(x)`` with ``sign(0) = 1`` (MFeval's guard against 0/0; -0.0 counts as 0)."""
    return np.copysign(1.0, x + 0.0)


def _cos_arctan(x: np.ndarray) -> np.ndarray:
    """``cos(arctan(x))`` computed as ``1/sqrt(1 + x^2)`` (exact identity, cheaper)."""
    return 1.0 / np.sqrt(1.0 + x * x)


def _mf_sine(b: np.ndarray, c: np.ndarray | float, d: np.ndarray, e: np.ndarray,
             x: np.ndarray) -> np.ndarray:
    """``D*sin[C*arctan{B*x - E*(B*x - arctan(B*x))}]``: the sine Magic Formula."""
    bx = b * x
    return d * np.sin(c * np.arctan(bx - e * (bx - np.arctan(bx))))


def _mf_cosine(b: np.ndarray, c: np.ndarray | float, e: np.ndarray,
               x: np.ndarray | float) -> np.ndarray:
    """``cos[C*arctan{B*x - E*(B*x - arctan(B*x))}]``: the cosine Magic Formula."""
    bx = b * x
    return np.cos(c * np.arctan(bx - e * (bx - np.arctan(bx))))


@dataclass(frozen=True, slots=True)
class _Conditions:
    """Operating point in ISO-W and the basic quantities 4.E1-4.E8 (all broadcast)."""

    kappa: np.ndarray
    alpha: np.ndarray       # alpha* = alpha (MFeval useAlphaStar = false)
    gamma: np.ndarray       # gamma* = gamma
    fz: np.ndarray
    cos_alpha: np.ndarray
    dfz: np.ndarray
    dpi: np.ndarray
    lmux_star: np.ndarray
    lmuy_star: np.ndarray
    lmux_prime: np.ndarray
    lmuy_prime: np.ndarray
    cos_alpha_prime: np.ndarray
    shape: tuple[int, ...]  # broadcast shape of all inputs (the arrays above keep theirs)


@dataclass(frozen=True, slots=True)
class _Longitudinal:
    fx0: np.ndarray
    kxk: np.ndarray
    mux: np.ndarray
    svx: np.ndarray


@dataclass(frozen=True, slots=True)
class _Lateral:
    fy0: np.ndarray
    kya: np.ndarray
    muy: np.ndarray
    by: np.ndarray
    cy: np.ndarray | float
    shy: np.ndarray
    svy: np.ndarray


@dataclass(frozen=True, slots=True)
class _Aligning:
    alpha_t: np.ndarray
    alpha_r: np.ndarray
    bt: np.ndarray
    ct: float
    dt: np.ndarray
    et: np.ndarray
    br: np.ndarray
    cr: float
    dr: np.ndarray
    kya_prime: np.ndarray


_Side = Literal["left", "right"]


def _finite_result(method: Callable[..., _R]) -> Callable[..., _R]:
    """Evaluate ``method`` without numpy floating-point warnings and refuse a non-finite result.

    Intermediate overflow to infinity is harmless in the Magic Formula (``arctan(inf) =
    pi/2``, ``1/sqrt(1 + inf) = 0``: e.g. a slip ratio of 1e300 gives finite forces), so
    numpy's overflow/invalid/divide warnings are silenced inside; a NaN or infinite
    *output* is never returned but raised as a ``ValueError`` naming the method
    (the package's contract: no NaN leaves a public function). Outputs are unchanged otherwise.
    """

    @functools.wraps(method)
    def guarded(self: MagicFormula, *args: object, **kwargs: object) -> _R:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            result = method(self, *args, **kwargs)
        values: tuple[Any, ...] = ((result.fx, result.fy, result.mz) if isinstance(result, TireForces)
                  else () if result is None else (result,))
        for v in values:
            if not np.all(np.isfinite(v)):
                raise InputError(
                    f"MagicFormula.{method.__name__}: the file {self._tir.path.name} gives a "
                    "non-finite result at these inputs (NaN or infinite); the inputs are "
                    "probably far outside its ranges " + _ranges_text(self)
                )
        return result

    return guarded


def _ranges_text(mf: MagicFormula) -> str:
    r = mf.valid_ranges
    parts = [f"{name} {v[0]:g}..{v[1]:g}" for name, v in r.items() if v is not None]
    return "(" + ", ".join(parts) + ")" if parts else "(the file declares none)"


class MagicFormula:
    """Steady-state Magic Formula evaluator for one ``.tir`` file.

    Create it with :meth:`from_tir` (a path) or :meth:`from_tirfile` (a parsed
    :class:`~tirenet.tire.tir.TirFile`). All evaluation methods are vectorised: array
    arguments broadcast against each other and the results are float arrays of the
    broadcast shape (0-d arrays for scalar inputs). Inputs and outputs are SI and in
    tirenet's sign convention (see the module docstring).

    Parameters
    ----------
    tir : TirFile
        The parsed property file.
    a_mu : float, default 1.0
        ``A_mu`` of the degressive friction scaling 4.E8. 1 (MFeval, TNO) makes
        ``LMUX' = LMUX*``; the book suggests 10.
    side : {"left", "right"} or None, default None
        Vehicle side the tyre is mounted on. ``None`` evaluates the file as measured
        (MFeval's behaviour). If given and different from the file's ``TYRESIDE``, the
        tyre is mirrored (see :func:`_package_to_iso_w`); the file must then state
        ``TYRESIDE``.
    allow_defaults : bool, default False
        Evaluate a file that lacks coefficients its format defines, taking them as 0
        (their terms then have no effect) with a :class:`TirDefaultWarning`. Without it
        such a file is refused (:class:`~tirenet.tire.tir.TirFormatError` listing every
        missing coefficient), except the few that published files of the format commonly
        omit (:data:`~tirenet.tire._mf_keys.OPTIONAL_ALL`, and for MF 5.x / PAC2002
        :data:`~tirenet.tire._mf_keys.OPTIONAL_MF5`), which are 0 with a warning.
    mf52_mz : {"mfeval-4.0", "legacy"}, default "mfeval-4.0"
        MF 5.x / PAC2002 combined aligning moment ``Mz = -t*(Fy - SVyk) + Mzr + s*Fx``:
        ``"mfeval-4.0"`` computes ``SVyk`` there with the zero-camber friction ``muy(gamma
        = 0)``, as MFeval 4.0.0 does; ``"legacy"`` uses the ``SVyk`` of ``Fy`` (the older
        MFeval copy tirenet first transcribed). They differ only where camber and slip
        ratio are both non-zero.
    max_load_factor : float, default :data:`MAX_LOAD_FACTOR`
        Loads above ``max_load_factor * FZMAX`` (``2*FNOMIN`` stands in for a missing
        FZMAX) are refused with a ``ValueError``: far outside its range a Magic Formula
        file extrapolates to sign-flipped forces (the MF 6.1 sample's Fx changes sign near
        4 FZMAX) and, at extreme loads, to NaN.
    check : bool, default True
        Run :func:`check_plausibility` at construction: its errors are raised in one
        :class:`~tirenet.tire.tir.TirFormatError`, its warnings issued as
        :class:`TirPlausibilityWarning`; all are kept in :attr:`findings`. What is
        reported together: :func:`~tirenet.tire.tir.read_tir` first raises every parse
        problem of the file at once (the model is not built then). Once the file parses,
        the constructor's problems (missing coefficients, FNOMIN/UNLOADED_RADIUS/LFZO
        <= 0, a missing NOMPRES or LONGVL) are raised in one error together with the
        plausibility errors that need only the coefficients (``positive``, ``pky2``;
        whatever ``check`` says); the grid rules (``finite``, ``nonzero``, and the
        warnings) need a complete model and run only when there is no such problem.

    Attributes
    ----------
    tir : TirFile
    version : str
        ``"5.0"``, ``"5.2"``, ``"6.1"``, ``"6.2"`` or ``"PAC2002"`` (see
        :attr:`~tirenet.tire.tir.TirFile.version`). MF 5.0 and PAC2002 are evaluated with
        the MF 5.2 equations (see the module docstring).
    fnomin_n : float
        Nominal load ``FNOMIN`` [N] (``Fz0``; the model uses ``Fz0' = LFZO*Fz0``).
    r0_m : float
        Unloaded radius ``UNLOADED_RADIUS`` [m].
    nompres_pa : float
        Nominal pressure ``NOMPRES`` [Pa]; ``nan`` for an MF 5.2 file without it.
    valid_ranges : Mapping[str, tuple[float, float] | None]
        The file's validity ranges: ``kappa`` (KPUMIN, KPUMAX), ``alpha`` [rad]
        (ALPMIN, ALPMAX), ``gamma`` [rad] (CAMMIN, CAMMAX), ``fz`` [N] (FZMIN, FZMAX),
        ``pressure`` [Pa] (PRESMIN, PRESMAX); ``None`` where the file gives none.
        Evaluation outside them is extrapolation; nothing is clipped.
    mirrored : bool
        Whether the tyre characteristics are mirrored (``side`` differs from TYRESIDE).
    a_mu : float
    coefficients : Mapping[str, float]
        The coefficients used, with defaults filled in (read-only).
    findings : tuple[Finding, ...]
        What :func:`check_plausibility` found at construction (warnings only; errors
        were raised). Empty when ``check=False``.
    max_load_n : float
        The largest load accepted [N]: ``max_load_factor * FZMAX``, or less where the
        slip stiffness ``Kxk`` changes sign below that (then the load where it does, see
        :attr:`kxk_sign_change_n`). Every evaluation method refuses larger loads with a
        ``ValueError`` naming the file, the load and the reason.
    max_load_reason : str
        Why :attr:`max_load_n` is what it is.
    kxk_sign_change_n : float or None
        The load [N] where ``Kxk`` (4.E15), positive at low loads, first changes sign below
        ``max_load_factor * FZMAX`` (to within 1e-9 relative; ``Kxk > 0`` there); ``None``
        where it does not. A ``slip_stiffness_sign`` finding then says so.
    """

    def __init__(self, tir: TirFile, *, a_mu: float = 1.0, side: _Side | None = None,
                 allow_defaults: bool = False, mf52_mz: _Mf52Mz = "mfeval-4.0",
                 max_load_factor: float = MAX_LOAD_FACTOR, check: bool = True) -> None:
        if not (isinstance(a_mu, int | float) and math.isfinite(a_mu) and a_mu > 0):
            raise InputError(f"a_mu must be a finite number > 0, got {a_mu!r}")
        if mf52_mz not in ("mfeval-4.0", "legacy"):
            raise InputError(f"mf52_mz must be 'mfeval-4.0' or 'legacy', got {mf52_mz!r}")
        if not (isinstance(max_load_factor, int | float) and math.isfinite(max_load_factor)
                and max_load_factor >= 1.0):
            raise InputError(f"max_load_factor must be a finite number >= 1, "
                             f"got {max_load_factor!r}")
        merged = tir.coefficients()
        version = tir.version
        mf5 = version in MF5_FAMILY
        errors: list[tuple[int | None, str]] = []
        missing = [name for name in _REQUIRED if name not in merged]
        if missing:
            errors.append((None, ("missing Magic Formula coefficient(s) " + ", ".join(missing)
                                  + " (needed to evaluate the model)")))
        defined = [n for n in _USED if not (mf5 and n in MF6_ONLY) and n not in _REQUIRED]
        absent = [n for n in defined if n not in merged]
        optional = OPTIONAL_ALL | (OPTIONAL_MF5 if mf5 else frozenset())
        absent_optional = [n for n in absent if n in optional]
        absent_strict = [n for n in absent if n not in optional]
        if absent_strict and not allow_defaults:
            errors.append((None, f"missing MF {version} coefficient(s) "
                           + ", ".join(absent_strict) + " (the file may be truncated; pass "
                           "allow_defaults=True to evaluate with them 0, i.e. their terms "
                           "switched off)"))
        defaulted = [n for n in absent_optional if n not in OPTIONAL_ALL]
        if allow_defaults:
            defaulted += absent_strict
        coeffs: dict[str, float] = {}
        for name in _USED:
            default = _DEFAULTS.get(name, 1.0 if name in _SCALE_FACTORS else 0.0)
            coeffs[name] = float(merged.get(name, default))
        for name in OPERATING:
            if name in merged:
                coeffs[name] = float(merged[name])
        for name in sorted(_SCALE_FACTORS):
            coeffs[name] = float(merged.get(name, 1.0))

        for name in ("FNOMIN", "UNLOADED_RADIUS"):
            if name in merged and coeffs[name] <= 0:
                errors.append((_line(tir, name), f"{name} must be > 0, got {coeffs[name]:g}"))
        if coeffs["LFZO"] <= 0:
            errors.append((_line(tir, "LFZO"), f"LFZO must be > 0, got {coeffs['LFZO']}"))
        if not mf5 and "NOMPRES" not in coeffs:
            errors.append((None, (f"MF {version} file lacks NOMPRES in "
                                  "[OPERATING_CONDITIONS] (needed for the pressure terms)")))
        if coeffs["LMUV"] != 0.0 and coeffs.get("LONGVL", 0.0) <= 0.0:
            errors.append((None, "LMUV is non-zero but LONGVL (> 0) is missing"))
        if errors:
            # the plausibility rules that need no model, reported with the problems above
            errors += [(f.line, f.message) for f in
                       _coefficient_findings(tir, coeffs, mf5, present=merged)
                       if f.severity == "error"]
            (line, first), *rest = errors
            raise TirFormatError(tir.path, first, line, rest)
        if defaulted:
            warnings.warn(
                f"{tir.path}: MF {version} coefficient(s) absent from the file, taken as 0 "
                f"(their terms have no effect): {', '.join(defaulted)}",
                TirDefaultWarning, stacklevel=3,
            )
        if mf5:
            ignored = {k: merged[k] for k in MF5_CAMBER_SCALES
                       if k in merged and merged[k] != 1.0}
            if ignored:
                warnings.warn(
                    f"{tir.path}: MF {version} camber scale factors {ignored} are not applied "
                    "(as in MFeval); camber terms are scaled by LKYC/LKZC (default 1) instead",
                    stacklevel=3,
                )

        mirrored = False
        if side is not None:
            if side not in ("left", "right"):
                raise InputError(f"side must be 'left', 'right' or None, got {side!r}")
            measured = tir.tyreside
            if measured not in ("LEFT", "RIGHT"):
                raise TirFormatError(
                    tir.path, f"TYRESIDE is {measured!r}; it must be 'LEFT' or 'RIGHT' to "
                    "decide whether to mirror the tyre for side=" + repr(side)
                )
            mirrored = measured != side.upper()

        def _range(section: str, lo: str, hi: str) -> tuple[float, float] | None:
            a, b = tir.get(section, lo, None), tir.get(section, hi, None)
            if isinstance(a, float) and isinstance(b, float):
                return (a, b)
            return None

        self._tir = tir
        self._version = version
        self._mf5 = mf5
        self._mf52_mz = mf52_mz
        self._c: Mapping[str, float] = MappingProxyType(coeffs)
        self._a_mu = float(a_mu)
        self._mirrored = mirrored
        self._valid_ranges = MappingProxyType({
            "kappa": _range("LONG_SLIP_RANGE", "KPUMIN", "KPUMAX"),
            "alpha": _range("SLIP_ANGLE_RANGE", "ALPMIN", "ALPMAX"),
            "gamma": _range("INCLINATION_ANGLE_RANGE", "CAMMIN", "CAMMAX"),
            "fz": _range("VERTICAL_FORCE_RANGE", "FZMIN", "FZMAX"),
            "pressure": _range("INFLATION_PRESSURE_RANGE", "PRESMIN", "PRESMAX"),
        })
        fz_range = self._valid_ranges["fz"]
        load_ref = fz_range[1] if fz_range is not None and fz_range[1] > 0 else (
            2.0 * coeffs["FNOMIN"])
        self._max_load_base_n = float(max_load_factor) * max(load_ref, coeffs["FNOMIN"])
        self._apply_load_cap()
        self._findings: tuple[Finding, ...] = ()
        if check:
            found = check_plausibility(self)
            bad = [f for f in found if f.severity == "error"]
            if bad:
                raise TirFormatError(tir.path, bad[0].message, bad[0].line,
                                     [(f.line, f.message) for f in bad[1:]])
            for f in found:
                where = f"{tir.path}:{f.line}" if f.line is not None else f"{tir.path}"
                warnings.warn(f"{where}: {f.message}", TirPlausibilityWarning, stacklevel=3)
            self._findings = tuple(found)

    # ---- construction ------------------------------------------------------------------

    @classmethod
    def from_tir(cls, path: str | Path, *, a_mu: float = 1.0,
                 side: _Side | None = None, **options: object) -> MagicFormula:
        """Read ``path`` with :func:`~tirenet.tire.tir.read_tir` and build the model.

        Parameters
        ----------
        path : str or Path
            ``.tir`` file.
        a_mu, side
            See :class:`MagicFormula`.
        **options
            ``allow_defaults``, ``mf52_mz``, ``max_load_factor``, ``check``: see
            :class:`MagicFormula`.

        Returns
        -------
        MagicFormula
        """
        return cls(read_tir(path), a_mu=a_mu, side=side, **options)  # type: ignore[arg-type]

    @classmethod
    def from_tirfile(cls, tir: TirFile, *, a_mu: float = 1.0,
                     side: _Side | None = None, **options: object) -> MagicFormula:
        """Build the model from an already parsed :class:`~tirenet.tire.tir.TirFile`."""
        return cls(tir, a_mu=a_mu, side=side, **options)  # type: ignore[arg-type]

    # ---- read-only attributes ----------------------------------------------------------

    @property
    def tir(self) -> TirFile:
        return self._tir

    @property
    def version(self) -> str:
        return self._version

    @property
    def fnomin_n(self) -> float:
        return self._c["FNOMIN"]

    @property
    def r0_m(self) -> float:
        return self._c["UNLOADED_RADIUS"]

    @property
    def nompres_pa(self) -> float:
        return self._c.get("NOMPRES", math.nan)

    @property
    def valid_ranges(self) -> Mapping[str, tuple[float, float] | None]:
        return self._valid_ranges

    @property
    def mirrored(self) -> bool:
        return self._mirrored

    @property
    def a_mu(self) -> float:
        return self._a_mu

    @property
    def coefficients(self) -> Mapping[str, float]:
        return self._c

    @property
    def findings(self) -> tuple[Finding, ...]:
        return self._findings

    @property
    def max_load_n(self) -> float:
        return self._max_load_n

    @property
    def max_load_reason(self) -> str:
        return self._max_load_reason

    @property
    def kxk_sign_change_n(self) -> float | None:
        return self._kxk_sign_change_n

    def with_scaling(self, **factors: float) -> MagicFormula:
        """A copy of the model with some of the file's scale factors multiplied.

        Parameters
        ----------
        **factors : float
            ``NAME=factor`` for scale factors of ``[SCALING_COEFFICIENTS]`` (``LKY``,
            ``LTR``, ``LMUX``, ...); each multiplies the file's value (like ``lmux`` /
            ``lmuy`` of :meth:`forces`). Finite and > 0.

        Returns
        -------
        MagicFormula
            A new model (same file, side and ``a_mu``); cheap, nothing is re-read.

        Raises
        ------
        ValueError
            For an unknown name or a non-positive / non-finite factor.
        """
        coeffs = dict(self._c)
        for name, factor in factors.items():
            if name not in _SCALE_FACTORS:
                raise InputError(f"{name} is not a scale factor; use one of "
                                 + ", ".join(sorted(_SCALE_FACTORS)))
            if not (isinstance(factor, int | float) and math.isfinite(factor) and factor > 0):
                raise InputError(f"scale factor {name} must be a finite number > 0, "
                                 f"got {factor!r}")
            coeffs[name] *= float(factor)
        scaled = object.__new__(MagicFormula)
        scaled.__dict__.update(self.__dict__)
        scaled._c = MappingProxyType(coeffs)
        if factors.keys() & _KXK_SIGN_FACTORS:
            # the load where Kxk changes sign moves with the nominal-load scaling
            scaled._apply_load_cap()
        return scaled

    @property
    def has_pressure_terms(self) -> bool:
        """True when the model's equations use the inflation pressure (MF 6.x)."""
        return not self._mf5

    def with_inflation_pressure(self, pressure_pa: float) -> MagicFormula:
        """A copy of the model operated at another inflation pressure (MF 6.x only).

        Parameters
        ----------
        pressure_pa : float
            Operating inflation pressure [Pa], finite and > 0; it replaces the file's
            ``INFLPRES``, the default pressure of every evaluation (and of the tables).

        Returns
        -------
        MagicFormula
            A new model; cheap, nothing is re-read.

        Raises
        ------
        InputError
            For a non-positive / non-finite pressure, or a model without pressure terms
            (MF 5.2, PAC2002: the pressure cannot change its forces).
        """
        if not (isinstance(pressure_pa, int | float) and math.isfinite(pressure_pa)
                and pressure_pa > 0):
            raise InputError(f"pressure_pa must be a finite number > 0, got {pressure_pa!r}")
        if self._mf5:
            raise InputError(f"MF {self._version} ({self._tir.path}) has no pressure terms")
        coeffs = dict(self._c)
        coeffs["INFLPRES"] = float(pressure_pa)
        scaled = object.__new__(MagicFormula)
        scaled.__dict__.update(self.__dict__)
        scaled._c = MappingProxyType(coeffs)
        scaled._apply_load_cap()   # Kxk has pressure terms (PPX1, PPX2): its sign change moves
        return scaled

    def _apply_load_cap(self) -> None:
        """Set the largest accepted load: ``max_load_factor`` x FZMAX, or lower where Kxk
        changes sign.

        A file whose slip stiffness Kxk changes sign below that limit gives a driving force
        at braking slip above the sign change (Chrono's Generic, HMMWV, Polaris and CityBus
        PAC2002 files); such loads are refused.
        """
        self._max_load_n = self._max_load_base_n
        self._max_load_reason = "max_load_factor times FZMAX"
        self._kxk_sign_change_n = _first_kxk_sign_change(self)
        if self._kxk_sign_change_n is not None:
            self._max_load_n = self._kxk_sign_change_n
            self._max_load_reason = (
                "the file's slip stiffness Kxk (PKX1/PKX2/PKX3) changes sign there, so above "
                "it a braking slip would give a driving force")

    def __repr__(self) -> str:
        return (f"MagicFormula(version={self._version!r}, file={self._tir.path.name!r}, "
                f"fnomin_n={self.fnomin_n}, r0_m={self.r0_m}, mirrored={self._mirrored})")

    # ---- input handling ----------------------------------------------------------------

    def _conditions(self, slip_ratio: object, slip_angle: object, fz: object, *,
                    camber: object = 0.0, pressure_pa: object = None,
                    mu_scale: object = None, lmux: object = None, lmuy: object = None,
                    speed_mps: object = None) -> _Conditions:
        """Validate the inputs, convert them to ISO-W and compute 4.E1-4.E8.

        The arrays keep their own shapes (scalars stay 0-d, so constant terms cost
        nothing); the public methods broadcast the results to ``shape`` (:func:`_full`).
        """
        if mu_scale is not None and (lmux is not None or lmuy is not None):
            raise InputError("pass either mu_scale (sets LMUX and LMUY) or lmux/lmuy, not both")
        arrays: dict[str, np.ndarray] = {
            "slip_ratio": _as_finite_array("slip_ratio", slip_ratio),
            "slip_angle": _as_finite_array("slip_angle", slip_angle),
            "fz": _as_finite_array("fz", fz),
            "camber": _as_finite_array("camber", camber),
        }
        optional = {"pressure_pa": pressure_pa, "mu_scale": mu_scale, "lmux": lmux,
                    "lmuy": lmuy, "speed_mps": speed_mps}
        for name, value in optional.items():
            if value is not None:
                arrays[name] = _as_finite_array(name, value)
        try:
            shape = np.broadcast_shapes(*(a.shape for a in arrays.values()))
        except ValueError:
            shapes = ", ".join(f"{n} {a.shape}" for n, a in arrays.items())
            raise InputError(f"input shapes do not broadcast together: {shapes}") from None

        if np.any(arrays["fz"] <= 0.0):
            raise InputError("fz must be > 0 N (vertical load, compression positive)")
        if np.any(np.abs(arrays["slip_angle"]) >= 0.5 * math.pi):
            raise InputError("slip_angle must lie in (-pi/2, pi/2) rad")
        for name, unit in (("pressure_pa", " Pa"), ("mu_scale", ""), ("lmux", ""),
                           ("lmuy", ""), ("speed_mps", " m/s")):
            if name in arrays and np.any(arrays[name] <= 0.0):
                raise InputError(f"{name} must be > 0{unit}")

        c = self._c
        kappa, alpha, gamma = _package_to_iso_w(
            arrays["slip_ratio"], arrays["slip_angle"], arrays["camber"], mirror=self._mirrored
        )
        fz_n = arrays["fz"]
        speed = arrays.get("speed_mps")

        # 4.E1   Fz0' = lFz0*Fz0
        fz0p = c["LFZO"] * c["FNOMIN"]
        # 4.E2a  dfz = (Fz - Fz0')/Fz0'
        dfz = (fz_n - fz0p) / fz0p
        if np.any(arrays["fz"] > self._max_load_n):
            why = (self._max_load_reason if self._kxk_sign_change_n is not None else
                   "max_load_factor times FZMAX: far outside its range a Magic Formula file "
                   "gives sign-flipped or NaN forces")
            raise InputError(
                f"fz = {float(np.max(arrays['fz'])):g} N is above the largest load accepted "
                f"for the file {self._tir.path}, {self._max_load_n:g} N ({why})"
            )
        if self._mf5:
            if "pressure_pa" in arrays:
                warnings.warn("MF 5.2 has no pressure terms: pressure_pa is ignored"
                              if self._version == "5.2" else
                              f"MF {self._version} is evaluated with the MF 5.2 equations, "
                              "which have no pressure terms: pressure_pa is ignored",
                              stacklevel=4)
            dpi = np.zeros(())
        else:
            p0 = c["NOMPRES"]
            pressure = arrays.get("pressure_pa", np.asarray(c.get("INFLPRES", p0)))
            # 4.E2b  dpi = (p - pi0)/pi0
            dpi = (pressure - p0) / p0

        # user friction scaling multiplies the file's lmux, lmuy
        scale_x: np.ndarray | float
        scale_y: np.ndarray | float
        if mu_scale is not None:
            scale_x = scale_y = arrays["mu_scale"]
        else:
            scale_x, scale_y = arrays.get("lmux", 1.0), arrays.get("lmuy", 1.0)
        if c["LMUV"] != 0.0:
            if speed is None:
                raise InputError(
                    f"this file has LMUV = {c['LMUV']} (speed-dependent friction, 4.E7): "
                    "pass speed_mps"
                )
            # 4.E5, 2.12, 3.39  Vs = sqrt(Vsx^2 + Vsy^2), Vsx = -kappa*|Vcx|,
            #                   Vsy = tan(alpha)*|Vcx|
            slip_speed = speed * np.sqrt(kappa**2 + np.tan(alpha) ** 2)
            decay = 1.0 + c["LMUV"] * slip_speed / c["LONGVL"]
        else:
            decay = 1.0
        # 4.E7   lmux* = lmux/(1 + lmuV*Vs/V0), lmuy* likewise
        lmux_star = np.asarray(c["LMUX"] * scale_x / decay)
        lmuy_star = np.asarray(c["LMUY"] * scale_y / decay)
        # 4.E8   lmux' = A_mu*lmux*/(1 + (A_mu - 1)*lmux*)  (A_mu = 1 -> lmux' = lmux*)
        a_mu = self._a_mu
        lmux_prime = a_mu * lmux_star / (1.0 + (a_mu - 1.0) * lmux_star)
        lmuy_prime = a_mu * lmuy_star / (1.0 + (a_mu - 1.0) * lmuy_star)

        cos_alpha = np.cos(alpha)
        if speed is None:
            # 4.E6   cos(alpha') = Vcx/Vc' -> cos(alpha) when eps/Vc -> 0
            cos_alpha_prime = cos_alpha
        else:
            # 4.E6, 4.E6a  cos(alpha') = Vcx/(Vc + eps), Vc = sqrt(Vcx^2 + Vcy^2), Vcy = Vsy
            vc = np.sqrt(speed**2 + (np.tan(alpha) * speed) ** 2)
            cos_alpha_prime = speed / (vc + _EPS)

        return _Conditions(
            kappa=kappa, alpha=alpha, gamma=gamma, fz=fz_n, cos_alpha=cos_alpha, dfz=dfz,
            dpi=dpi, lmux_star=lmux_star, lmuy_star=lmuy_star, lmux_prime=lmux_prime,
            lmuy_prime=lmuy_prime, cos_alpha_prime=cos_alpha_prime, shape=shape,
        )

    # ---- equation blocks (ISO-W) -------------------------------------------------------

    def _longitudinal(self, s: _Conditions) -> _Longitudinal:
        """Pure longitudinal force, 4.E9-4.E18."""
        c = self._c
        dfz, dpi, fz = s.dfz, s.dpi, s.fz
        # 4.E11  Cx = pCx1*lCx
        cx = c["PCX1"] * c["LCX"]
        # 4.E13  mux = (pDx1 + pDx2*dfz)*(1 + ppx3*dpi + ppx4*dpi^2)*(1 - pDx3*gamma^2)*lmux*
        mux = ((c["PDX1"] + c["PDX2"] * dfz)
               * (1.0 + c["PPX3"] * dpi + c["PPX4"] * dpi**2)
               * (1.0 - c["PDX3"] * s.gamma**2) * s.lmux_star)
        # 4.E12  Dx = mux*Fz*zeta1  (zeta1 = 1)
        dx = mux * fz
        # 4.E15  Kxk = Fz*(pKx1 + pKx2*dfz)*exp(pKx3*dfz)*(1 + ppx1*dpi + ppx2*dpi^2)*lKx
        kxk = (fz * (c["PKX1"] + c["PKX2"] * dfz) * np.exp(c["PKX3"] * dfz)
               * (1.0 + c["PPX1"] * dpi + c["PPX2"] * dpi**2) * c["LKX"])
        # 4.E16  Bx = Kxk/(Cx*Dx + eps*sgn(Dx))
        bx = kxk / (cx * dx + _EPS * _sign_nonzero(dx))
        # 4.E17  SHx = (pHx1 + pHx2*dfz)*lHx
        shx = (c["PHX1"] + c["PHX2"] * dfz) * c["LHX"]
        # 4.E18  SVx = Fz*(pVx1 + pVx2*dfz)*lVx*lmux'*zeta1
        svx = fz * (c["PVX1"] + c["PVX2"] * dfz) * c["LVX"] * s.lmux_prime
        # 4.E10  kappa_x = kappa + SHx
        kappa_x = s.kappa + shx
        # 4.E14  Ex = (pEx1 + pEx2*dfz + pEx3*dfz^2)*(1 - pEx4*sgn(kappa_x))*lEx  (<= 1)
        ex = np.minimum((c["PEX1"] + c["PEX2"] * dfz + c["PEX3"] * dfz**2)
                        * (1.0 - c["PEX4"] * np.sign(kappa_x)) * c["LEX"], 1.0)
        # 4.E9   Fx0 = Dx*sin[Cx*arctan{Bx*kappa_x - Ex*(Bx*kappa_x - arctan(Bx*kappa_x))}] + SVx
        fx0 = _mf_sine(bx, cx, dx, ex, kappa_x) + svx
        return _Longitudinal(fx0=fx0, kxk=kxk, mux=mux, svx=svx)

    def _lateral(self, s: _Conditions, gamma: np.ndarray) -> _Lateral:
        """Pure lateral force, 4.E19-4.E30, at inclination ``gamma`` (gamma* = gamma).

        ``gamma`` is ``s.gamma`` for the force and zeros for the ``gamma = 0``
        sub-evaluation the aligning moment needs (4.E32, 4.E74).
        """
        c = self._c
        dfz, dpi, fz = s.dfz, s.dpi, s.fz
        # 4.E1   Fz0' = lFz0*Fz0
        fz0p = c["LFZO"] * c["FNOMIN"]
        # 4.E25  Kya = pKy1*Fz0'*(1 + ppy1*dpi)*(1 - pKy3*|gamma|)
        #              *sin[pKy4*arctan{(Fz/Fz0')/((pKy2 + pKy5*gamma^2)*(1 + ppy2*dpi))}]*lKy
        #        (zeta3 = 1; MF 5.2: pKy4 = 2, no pressure terms)
        load = (fz / fz0p) / ((c["PKY2"] + c["PKY5"] * gamma**2) * (1.0 + c["PPY2"] * dpi))
        kya = (c["PKY1"] * fz0p * (1.0 + c["PPY1"] * dpi) * (1.0 - c["PKY3"] * np.abs(gamma))
               * np.sin(c["PKY4"] * np.arctan(load)) * c["LKY"])
        # 4.E28  SVyg = Fz*(pVy3 + pVy4*dfz)*gamma*lKyg*lmuy'*zeta2
        svyg = fz * (c["PVY3"] + c["PVY4"] * dfz) * gamma * c["LKYC"] * s.lmuy_prime
        if self._mf5:
            # MF52   SHy = (pHy1 + pHy2*dfz)*lHy + pHy3*gamma*lKyg
            shy = (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + c["PHY3"] * gamma * c["LKYC"]
        else:
            # 4.E30  Kyg0 = Fz*(pKy6 + pKy7*dfz)*(1 + ppy5*dpi)*lKyg
            kyg0 = fz * (c["PKY6"] + c["PKY7"] * dfz) * (1.0 + c["PPY5"] * dpi) * c["LKYC"]
            # 4.E27  SHy = (pHy1 + pHy2*dfz)*lHy + (Kyg0*gamma - SVyg)/(Kya + eps*sgn(Kya))
            #        (zeta0 = zeta4 = 1)
            shy = ((c["PHY1"] + c["PHY2"] * dfz) * c["LHY"]
                   + (kyg0 * gamma - svyg) / (kya + _EPS * _sign_nonzero(kya)))
        # 4.E29  SVy = Fz*(pVy1 + pVy2*dfz)*lVy*lmuy'*zeta2 + SVyg
        svy = fz * (c["PVY1"] + c["PVY2"] * dfz) * c["LVY"] * s.lmuy_prime + svyg
        # 4.E20  alpha_y = alpha* + SHy
        alpha_y = s.alpha + shy
        # 4.E21  Cy = pCy1*lCy
        cy = c["PCY1"] * c["LCY"]
        # 4.E23  muy = (pDy1 + pDy2*dfz)*(1 + ppy3*dpi + ppy4*dpi^2)*(1 - pDy3*gamma^2)*lmuy*
        muy = ((c["PDY1"] + c["PDY2"] * dfz)
               * (1.0 + c["PPY3"] * dpi + c["PPY4"] * dpi**2)
               * (1.0 - c["PDY3"] * gamma**2) * s.lmuy_star)
        # 4.E22  Dy = muy*Fz*zeta2
        dy = muy * fz
        # 4.E24  Ey = (pEy1 + pEy2*dfz)*{1 + pEy5*gamma^2 - (pEy3 + pEy4*gamma)*sgn(alpha_y)}*lEy
        #        (<= 1)
        ey = np.minimum((c["PEY1"] + c["PEY2"] * dfz)
                        * (1.0 + c["PEY5"] * gamma**2
                           - (c["PEY3"] + c["PEY4"] * gamma) * _sign_nonzero(alpha_y))
                        * c["LEY"], 1.0)
        # 4.E26  By = Kya/(Cy*Dy + eps*sgn(Dy))
        by = kya / (cy * dy + _EPS * _sign_nonzero(dy))
        # 4.E19  Fy0 = Dy*sin[Cy*arctan{By*alpha_y - Ey*(By*alpha_y - arctan(By*alpha_y))}] + SVy
        fy0 = _mf_sine(by, cy, dy, ey, alpha_y) + svy
        return _Lateral(fy0=fy0, kya=kya, muy=muy, by=by, cy=cy, shy=shy, svy=svy)

    def _aligning(self, s: _Conditions, lat: _Lateral) -> _Aligning:
        """Pneumatic trail and residual moment coefficients, 4.E34-4.E47 (A58, A60)."""
        c = self._c
        dfz, dpi, fz, gamma = s.dfz, s.dpi, s.fz, s.gamma
        r0 = c["UNLOADED_RADIUS"]
        # 4.E1   Fz0' = lFz0*Fz0
        fz0p = c["LFZO"] * c["FNOMIN"]
        # 4.E35  SHt = qHz1 + qHz2*dfz + (qHz3 + qHz4*dfz)*gamma*
        sht = c["QHZ1"] + c["QHZ2"] * dfz + (c["QHZ3"] + c["QHZ4"] * dfz) * gamma
        # 4.E39  Kya' = Kya + eps*sgn(Kya)
        kya_prime = lat.kya + _EPS * _sign_nonzero(lat.kya)
        # 4.E38  SHf = SHy + SVy/Kya';  4.E37  alpha_r = alpha* + SHf
        alpha_r = s.alpha + lat.shy + lat.svy / kya_prime
        # 4.E34  alpha_t = alpha* + SHt
        alpha_t = s.alpha + sht
        # A60    Dt = (qDz1 + qDz2*dfz)*(1 - ppz1*dpi)*(1 + qDz3*gamma + qDz4*gamma^2)
        #             *Fz*(R0/Fz0')*lt*zeta5  (zeta5 = 1)
        dt = ((c["QDZ1"] + c["QDZ2"] * dfz) * (1.0 - c["PPZ1"] * dpi)
              * (1.0 + c["QDZ3"] * gamma + c["QDZ4"] * gamma**2) * fz * (r0 / fz0p) * c["LTR"])
        # A58    Bt = (qBz1 + qBz2*dfz + qBz3*dfz^2)*(1 + qBz4*gamma + qBz5*|gamma|)*lKy/lmuy*
        bt = ((c["QBZ1"] + c["QBZ2"] * dfz + c["QBZ3"] * dfz**2)
              * (1.0 + c["QBZ4"] * gamma + c["QBZ5"] * np.abs(gamma)) * c["LKY"] / s.lmuy_star)
        # 4.E41  Ct = qCz1
        ct = c["QCZ1"]
        # 4.E44  Et = (qEz1 + qEz2*dfz + qEz3*dfz^2)
        #             *{1 + (qEz4 + qEz5*gamma*)*(2/pi)*arctan(Bt*Ct*alpha_t)}  (<= 1)
        bend = 1.0 + ((c["QEZ4"] + c["QEZ5"] * gamma) * (2.0 / math.pi)
                      * np.arctan(bt * ct * alpha_t))
        et = np.minimum((c["QEZ1"] + c["QEZ2"] * dfz + c["QEZ3"] * dfz**2) * bend, 1.0)
        # 4.E47  Dr = Fz*R0*[(qDz6 + qDz7*dfz)*lr*zeta2 + {(qDz8 + qDz9*dfz)*(1 + ppz2*dpi)
        #             + (qDz10 + qDz11*dfz)*|gamma*|}*gamma*lKzg*zeta0]*lmuy*sgn(Vcx)*cos(alpha*)
        #             + zeta8 - 1  (zeta = 1, Vcx > 0)
        camber_part = ((c["QDZ8"] + c["QDZ9"] * dfz) * (1.0 + c["PPZ2"] * dpi)
                       + (c["QDZ10"] + c["QDZ11"] * dfz) * np.abs(gamma)) * gamma * c["LKZC"]
        dr = (fz * r0 * ((c["QDZ6"] + c["QDZ7"] * dfz) * c["LRES"] + camber_part)
              * s.lmuy_star * s.cos_alpha)
        # 4.E45  Br = (qBz9*lKy/lmuy* + qBz10*By*Cy)*zeta6  (zeta6 = 1)
        br = c["QBZ9"] * c["LKY"] / s.lmuy_star + c["QBZ10"] * lat.by * lat.cy
        # 4.E46  Cr = zeta7 = 1
        cr = 1.0
        return _Aligning(alpha_t=alpha_t, alpha_r=alpha_r, bt=bt, ct=ct, dt=dt, et=et,
                         br=br, cr=cr, dr=dr, kya_prime=kya_prime)

    @staticmethod
    def _trail(s: _Conditions, al: _Aligning, alpha_t: np.ndarray) -> np.ndarray:
        """Pneumatic trail ``t(alpha_t)``, 4.E33 (pure) / 4.E73 (combined, alpha_t,eq)."""
        # 4.E33  t = Dt*cos[Ct*arctan{Bt*alpha_t - Et*(Bt*alpha_t - arctan(Bt*alpha_t))}]
        #            *cos(alpha')
        return al.dt * _mf_cosine(al.bt, al.ct, al.et, alpha_t) * s.cos_alpha_prime

    @staticmethod
    def _residual(al: _Aligning, alpha_r: np.ndarray) -> np.ndarray:
        """Residual moment ``Dr*cos[Cr*arctan(Br*alpha_r)]`` of 4.E36 / 4.E75."""
        return al.dr * np.cos(al.cr * np.arctan(al.br * alpha_r))

    def _gxa(self, s: _Conditions) -> np.ndarray:
        """Combined-slip weighting of Fx, 4.E51-4.E57."""
        c = self._c
        # 4.E55  Cxa = rCx1
        cxa = c["RCX1"]
        # 4.E56  Exa = rEx1 + rEx2*dfz  (<= 1)
        exa = np.minimum(c["REX1"] + c["REX2"] * s.dfz, 1.0)
        # 4.E57  SHxa = rHx1
        shxa = c["RHX1"]
        # 4.E54  Bxa = (rBx1 + rBx3*gamma*^2)*cos[arctan(rBx2*kappa)]*lxal
        bxa = (c["RBX1"] + c["RBX3"] * s.gamma**2) * _cos_arctan(c["RBX2"] * s.kappa) * c["LXAL"]
        # 4.E53  alpha_s = alpha* + SHxa
        alpha_s = s.alpha + shxa
        # 4.E51, 4.E52  Gxa = cos[Cxa*arctan{Bxa*alpha_s - Exa*(...)}]/Gxa0, Gxa0 = same at SHxa
        return _mf_cosine(bxa, cxa, exa, alpha_s) / _mf_cosine(bxa, cxa, exa, shxa)

    def _gyk(self, s: _Conditions, muy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Combined-slip weighting ``Gyk`` of Fy and the kappa-induced side force ``SVyk``.

        4.E59-4.E67. ``Gyk`` does not depend on ``muy``; ``SVyk`` does.
        """
        c = self._c
        dfz = s.dfz
        # 4.E67  DVyk = muy*Fz*(rVy1 + rVy2*dfz + rVy3*gamma*)*cos[arctan(rVy4*alpha*)]*zeta2
        dvyk = (muy * s.fz * (c["RVY1"] + c["RVY2"] * dfz + c["RVY3"] * s.gamma)
                * _cos_arctan(c["RVY4"] * s.alpha))
        # 4.E66  SVyk = DVyk*sin[rVy5*arctan(rVy6*kappa)]*lVyk
        svyk = dvyk * np.sin(c["RVY5"] * np.arctan(c["RVY6"] * s.kappa)) * c["LVYKA"]
        # 4.E65  SHyk = rHy1 + rHy2*dfz
        shyk = c["RHY1"] + c["RHY2"] * dfz
        # 4.E64  Eyk = rEy1 + rEy2*dfz  (<= 1)
        eyk = np.minimum(c["REY1"] + c["REY2"] * dfz, 1.0)
        # 4.E63  Cyk = rCy1
        cyk = c["RCY1"]
        # 4.E62  Byk = (rBy1 + rBy4*gamma*^2)*cos[arctan{rBy2*(alpha* - rBy3)}]*lyk
        byk = ((c["RBY1"] + c["RBY4"] * s.gamma**2)
               * _cos_arctan(c["RBY2"] * (s.alpha - c["RBY3"])) * c["LYKA"])
        # 4.E61  kappa_s = kappa + SHyk
        kappa_s = s.kappa + shyk
        # 4.E59, 4.E60  Gyk = cos[Cyk*arctan{Byk*kappa_s - Eyk*(...)}]/Gyk0, Gyk0 = same at SHyk
        gyk = _mf_cosine(byk, cyk, eyk, kappa_s) / _mf_cosine(byk, cyk, eyk, shyk)
        return gyk, svyk

    def _lateral_gamma0(self, s: _Conditions, lat: _Lateral) -> _Lateral:
        """Pure lateral force at ``gamma = 0`` (reuses ``lat`` when camber is zero)."""
        if not np.any(s.gamma):
            return lat
        return self._lateral(s, np.zeros_like(s.gamma))

    def _mz_pure(self, s: _Conditions, lat: _Lateral, al: _Aligning) -> np.ndarray:
        """Pure-slip aligning moment, 4.E31-4.E36 (as MFeval's calculateMz0)."""
        # 4.E33  t0 = t(alpha_t)
        t0 = self._trail(s, al, al.alpha_t)
        # 4.E32  Mz0' = -t0*Fy0(gamma = 0, phi = 0)
        mz0_prime = -t0 * self._lateral_gamma0(s, lat).fy0
        # 4.E36  Mzr0 = Dr*cos[Cr*arctan(Br*alpha_r)]*cos(alpha')
        mzr0 = self._residual(al, al.alpha_r) * s.cos_alpha_prime
        # 4.E31  Mz0 = Mz0' + Mzr0
        return mz0_prime + mzr0

    def _evaluate(self, s: _Conditions,
                  combined: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Fx, Fy, Mz)`` in ISO-W, pure (4.E9, 4.E19, 4.E31) or combined (4.E50-4.E78)."""
        c = self._c
        lon = self._longitudinal(s)
        lat = self._lateral(s, s.gamma)
        al = self._aligning(s, lat)
        if not combined:
            return lon.fx0, lat.fy0, self._mz_pure(s, lat, al)

        # 4.E50  Fx = Gxa*Fx0
        fx = self._gxa(s) * lon.fx0
        # 4.E58  Fy = Gyk*Fy0 + SVyk
        gyk, svyk = self._gyk(s, lat.muy)
        fy = gyk * lat.fy0 + svyk

        # A55, A54  alpha_{t,r},eq = arctan{sqrt(tan(alpha_{t,r})^2 + (Kxk/Kya')^2*kappa^2)}
        #           *sgn(alpha_{t,r})  (instead of 4.E77, 4.E78)
        ratio2 = (lon.kxk / al.kya_prime) ** 2 * s.kappa**2
        alpha_t_eq = np.arctan(np.sqrt(np.tan(al.alpha_t) ** 2 + ratio2)) * np.sign(al.alpha_t)
        alpha_r_eq = np.arctan(np.sqrt(np.tan(al.alpha_r) ** 2 + ratio2)) * np.sign(al.alpha_r)
        # A56    s = R0*{sSz1 + sSz2*(Fy/Fz0) + (sSz3 + sSz4*dfz)*gamma}*ls  (instead of 4.E76)
        arm = (c["UNLOADED_RADIUS"] * c["LS"]
               * (c["SSZ1"] + c["SSZ2"] * (fy / c["FNOMIN"])
                  + (c["SSZ3"] + c["SSZ4"] * s.dfz) * s.gamma))
        # 4.E75  Mzr = Dr*cos[Cr*arctan(Br*alpha_r,eq)]  (no cos(alpha'), as MFeval)
        mzr = self._residual(al, alpha_r_eq)
        # 4.E73  t = t(alpha_t,eq), times lFz0 (MFeval, after TNO's solver)
        t = self._trail(s, al, alpha_t_eq) * c["LFZO"]
        if self._mf5:
            if self._mf52_mz == "mfeval-4.0" and np.any(s.gamma):
                # MFeval 4.0.0 (mathworks/Simscape-Vehicle-Templates, Libraries/Vehicle/Tire/
                # MFEval/MFeval_4p0/MFeval/+mfeval/Solver.m, calculateMz): the SVyk of the
                # moment comes from calculateFy at gamma = 0, i.e. DVyk (4.E67) with the
                # zero-camber friction muy(gamma = 0) but gamma* kept in rVy3*gamma*
                # ("starVar is used instead of starVar_sub0"). Equal to svyk when gamma = 0.
                _, svyk_mz = self._gyk(s, self._lateral_gamma0(s, lat).muy)
            else:
                # legacy (older MFeval copy): the SVyk of Fy above
                svyk_mz = svyk
            # MF52   Mz = -t*(Fy - SVyk) + Mzr + s*Fx
            mz = -t * (fy - svyk_mz) + mzr + arm * fx
        else:
            # 4.E74  Fy' = Gyk*Fy0(gamma = 0): MFeval keeps gamma* in Gyk (closer to TNO),
            #        so it is the Gyk of Fy above
            fy_prime = gyk * self._lateral_gamma0(s, lat).fy0
            # 4.E72  Mz' = -t*Fy';  4.E71  Mz = Mz' + Mzr + s*Fx
            mz = -t * fy_prime + mzr + arm * fx
        return fx, fy, mz

    # ---- public evaluation -------------------------------------------------------------

    @_finite_result
    def forces(self, slip_ratio: object, slip_angle: object, fz: object, *,
               camber: object = 0.0, pressure_pa: object = None, mu_scale: object = None,
               lmux: object = None, lmuy: object = None, speed_mps: object = None,
               combined: bool = True) -> TireForces:
        """Forces and aligning moment at the given slips and load.

        Parameters
        ----------
        slip_ratio : array_like
            Slip ratio ``(Omega*Re - Vx)/Vx`` [-], negative when braking.
        slip_angle : array_like
            Slip angle [rad], in (-pi/2, pi/2).
        fz : array_like
            Vertical load [N], > 0.
        camber : array_like, default 0
            Inclination angle [rad] (the file's ISO-W sense).
        pressure_pa : array_like, optional
            Inflation pressure [Pa], > 0; default the file's INFLPRES (else NOMPRES).
            Ignored (with a warning) for MF 5.2.
        mu_scale : array_like, optional
            Multiplies both LMUX and LMUY of the file (> 0). Not with ``lmux``/``lmuy``.
        lmux, lmuy : array_like, optional
            Multiply the file's LMUX / LMUY individually (> 0).
        speed_mps : array_like, optional
            Forward speed ``Vx`` [m/s], > 0. Needed when the file has ``LMUV != 0``;
            otherwise only ``cos(alpha')`` of 4.E6 depends on it (to ~1e-7).
        combined : bool, default True
            Combined-slip forces (4.E50-4.E78). ``False`` gives the pure-slip
            ``Fx0(kappa)``, ``Fy0(alpha)`` and ``Mz0(alpha)`` at the same point.

        Returns
        -------
        TireForces
            ``fx`` [N], ``fy`` [N], ``mz`` [N*m], each of the broadcast input shape.

        Raises
        ------
        ValueError
            Non-finite or non-numeric inputs (naming the argument), ``fz <= 0``,
            ``pressure_pa <= 0``, non-positive friction scales or speed, shapes that do
            not broadcast, ``mu_scale`` together with ``lmux``/``lmuy``.
        """
        s = self._conditions(slip_ratio, slip_angle, fz, camber=camber,
                             pressure_pa=pressure_pa, mu_scale=mu_scale, lmux=lmux,
                             lmuy=lmuy, speed_mps=speed_mps)
        fx, fy, mz = _iso_w_to_package(*self._evaluate(s, combined), mirror=self._mirrored)
        return TireForces(fx=_full(fx, s.shape), fy=_full(fy, s.shape), mz=_full(mz, s.shape))

    @_finite_result
    def pure_fx(self, slip_ratio: object, fz: object, **kwargs: object) -> np.ndarray:
        """Pure longitudinal force ``Fx0`` [N] (4.E9) at zero slip angle.

        Parameters
        ----------
        slip_ratio, fz : array_like
            As in :meth:`forces`.
        **kwargs
            ``camber``, ``pressure_pa``, ``mu_scale``, ``lmux``, ``lmuy``, ``speed_mps``
            as in :meth:`forces`.

        Returns
        -------
        numpy.ndarray
            Broadcast shape of the inputs.
        """
        s = self._conditions(slip_ratio, 0.0, fz, **kwargs)
        fx, _, _ = _iso_w_to_package(self._longitudinal(s).fx0, None, None, mirror=self._mirrored)
        return _full(cast(np.ndarray, fx), s.shape)  # fx0 given: not None

    @_finite_result
    def pure_fy(self, slip_angle: object, fz: object, **kwargs: object) -> np.ndarray:
        """Pure lateral force ``Fy0`` [N] (4.E19) at zero slip ratio; kwargs as :meth:`pure_fx`."""
        s = self._conditions(0.0, slip_angle, fz, **kwargs)
        _, fy, _ = _iso_w_to_package(None, self._lateral(s, s.gamma).fy0, None,
                                     mirror=self._mirrored)
        return _full(cast(np.ndarray, fy), s.shape)  # fy0 given: not None

    @_finite_result
    def pure_mz(self, slip_angle: object, fz: object, **kwargs: object) -> np.ndarray:
        """Pure-slip aligning moment ``Mz0`` [N*m] (4.E31) at zero slip ratio.

        This is the pure-slip chain 4.E31-4.E47 (MFeval's ``calculateMz0``). It differs
        slightly from ``forces(0, alpha, fz).mz``: the combined chain adds ``s*Fx`` with
        the small ``Fx`` left at zero slip ratio (``SSZ*`` terms), drops ``cos(alpha')``
        from the residual moment and scales the trail with ``LFZO`` (MFeval's match to
        TNO). kwargs as :meth:`pure_fx`.
        """
        s = self._conditions(0.0, slip_angle, fz, **kwargs)
        lat = self._lateral(s, s.gamma)
        mz = self._mz_pure(s, lat, self._aligning(s, lat))
        _, _, mz_pkg = _iso_w_to_package(None, None, mz, mirror=self._mirrored)
        return _full(cast(np.ndarray, mz_pkg), s.shape)  # mz given: not None

    @_finite_result
    def pneumatic_trail(self, slip_angle: object, fz: object, **kwargs: object) -> np.ndarray:
        """Pure-slip pneumatic trail ``t0 = t(alpha_t)`` [m] (4.E33) at zero slip ratio.

        ``Mz0' = -t0*Fy0`` (4.E32), so the trail is positive behind the contact centre in
        both conventions. kwargs as :meth:`pure_fx`.
        """
        s = self._conditions(0.0, slip_angle, fz, **kwargs)
        al = self._aligning(s, self._lateral(s, s.gamma))
        return _full(self._trail(s, al, al.alpha_t), s.shape)

    @_finite_result
    def slip_stiffness(self, fz: object, *, pressure_pa: object = None) -> np.ndarray:
        """Longitudinal slip stiffness ``Kxk`` [N per unit slip ratio] (4.E15).

        ``Kxk = dFx0/dkappa`` at ``kappa = -SHx``; it does not depend on LMUX.

        Parameters
        ----------
        fz : array_like
            Vertical load [N], > 0.
        pressure_pa : array_like, optional
            Inflation pressure [Pa] (MF 6.x).

        Returns
        -------
        numpy.ndarray
            Positive for a physical file; broadcast shape of the inputs.
        """
        s = self._conditions(0.0, 0.0, fz, pressure_pa=pressure_pa)
        return _full(self._longitudinal(s).kxk, s.shape)

    @_finite_result
    def cornering_stiffness(self, fz: object, *, camber: object = 0.0,
                            pressure_pa: object = None) -> np.ndarray:
        """Cornering stiffness magnitude ``|Kya|`` [N/rad] (4.E25).

        ``Kya = dFy0/dalpha`` at ``alpha = -SHy`` (negative in ISO-W; the magnitude is
        returned). It does not depend on LMUY.

        Parameters
        ----------
        fz : array_like
            Vertical load [N], > 0.
        camber : array_like, default 0
            Inclination angle [rad].
        pressure_pa : array_like, optional
            Inflation pressure [Pa] (MF 6.x).

        Returns
        -------
        numpy.ndarray
            Broadcast shape of the inputs.
        """
        s = self._conditions(0.0, 0.0, fz, camber=camber, pressure_pa=pressure_pa)
        return _full(np.abs(self._lateral(s, s.gamma).kya), s.shape)

    @_finite_result
    def peak_friction(self, fz: object, *, direction: str = "x", camber: object = 0.0,
                      pressure_pa: object = None, mu_scale: object = None,
                      lmux: object = None, lmuy: object = None) -> np.ndarray:
        """Peak friction coefficient ``Dx/Fz = mux`` (4.E13) or ``Dy/Fz = muy`` (4.E23).

        Includes the friction scaling (file LMUX/LMUY times the arguments) at zero slip
        speed (LMUV has no effect here). The peak of the force curve is ``D + SV``: the
        vertical shifts ``SVx``/``SVy`` (4.E18, 4.E29) add to it on one side and subtract
        on the other.

        Parameters
        ----------
        fz : array_like
            Vertical load [N], > 0.
        direction : {"x", "y"}, default "x"
            Longitudinal or lateral.
        camber, pressure_pa, mu_scale, lmux, lmuy
            As in :meth:`forces`.

        Returns
        -------
        numpy.ndarray
            ``|mu|`` [-], broadcast shape of the inputs.
        """
        if direction not in ("x", "y"):
            raise InputError(f"direction must be 'x' or 'y', got {direction!r}")
        s = self._conditions(0.0, 0.0, fz, camber=camber, pressure_pa=pressure_pa,
                             mu_scale=mu_scale, lmux=lmux, lmuy=lmuy)
        if direction == "x":
            return _full(np.abs(self._longitudinal(s).mux), s.shape)
        return _full(np.abs(self._lateral(s, s.gamma).muy), s.shape)

    @_finite_result
    def contact_half_length(self, fz: object, *, pressure_pa: object = None) -> np.ndarray | None:
        """Contact-patch half-length ``a`` [m] of MF 6.1/6.2 (MFeval, Besselink 2010 eq. 9).

        ``a = R0*(Q_RA2*Fz/(Cz*R0) + Q_RA1*sqrt(Fz/(Cz*R0)))`` with the vertical stiffness
        ``Cz = VERTICAL_STIFFNESS*(1 + PFZ1*dpi)``. MFeval's bottoming cap is not applied.

        Parameters
        ----------
        fz : array_like
            Vertical load [N], > 0.
        pressure_pa : array_like, optional
            Inflation pressure [Pa].

        Returns
        -------
        numpy.ndarray or None
            Broadcast shape of the inputs; ``None`` for MF 5.2 or a file without
            Q_RA1/Q_RA2/VERTICAL_STIFFNESS.
        """
        c = self._c
        s = self._conditions(0.0, 0.0, fz, pressure_pa=pressure_pa)
        needed = ("Q_RA1", "Q_RA2", "VERTICAL_STIFFNESS")
        if self._mf5 or not all(k in c for k in needed):
            return None
        r0 = c["UNLOADED_RADIUS"]
        cz = c["VERTICAL_STIFFNESS"] * (1.0 + c["PFZ1"] * s.dpi)            # Besselink eq. 5 Cz(p)
        rel = s.fz / (cz * r0)
        # Besselink eq. 9 a
        return _full(r0 * (c["Q_RA2"] * rel + c["Q_RA1"] * np.sqrt(rel)), s.shape)


def _full(x: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``x`` as a float array of the broadcast input ``shape`` (a copy only when needed)."""
    x = np.asarray(x, dtype=float)
    if x.shape == shape:
        return x
    return np.array(np.broadcast_to(x, shape), dtype=float)


def _as_finite_array(name: str, value: object) -> np.ndarray:
    """``value`` as a float array; raise ``ValueError`` naming ``name`` if not finite."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{name} must be a real number or an array of real numbers, "
            f"got {type(value).__name__}"
        ) from None
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} contains NaN or infinite values; all inputs must be finite")
    return array


# ---------------------------------------------------------------------------------------
# Plausibility checks on load
# ---------------------------------------------------------------------------------------

#: Grid of the checks over the declared ranges: loads, slip ratios, slip angles, cambers.
_CHECK_GRID: Final = (5, 21, 21, 3)
#: Stand-ins where a file declares no range: slip ratio, slip angle [rad], load [FNOMIN].
_CHECK_DEFAULT_KAPPA: Final = (-1.0, 1.0)
_CHECK_DEFAULT_ALPHA: Final = (-0.3, 0.3)
_CHECK_DEFAULT_FZ: Final = (0.25, 2.0)
#: The lowest load checked, as a fraction of FNOMIN (FZMIN is often 0, which the model
#: does not accept).
_CHECK_MIN_LOAD: Final = 0.05


#: Loads of the search for a sign change of Kxk (between _CHECK_MIN_LOAD*FNOMIN and the
#: max_load_factor limit), before bisection.
_KXK_SEARCH_POINTS: Final = 400


_KXK_SIGN_FACTORS = frozenset({"LFZO"})
"""Scale factors that move the load where Kxk changes sign (through ``dfz``; LKX, a
positive factor, does not): :meth:`MagicFormula.with_scaling` recomputes the load cap."""


def _first_kxk_sign_change(mf: MagicFormula) -> float | None:
    """The load [N] where ``Kxk``, positive at ``_CHECK_MIN_LOAD*FNOMIN``, first becomes
    <= 0 below ``mf.max_load_n`` (bisected; the returned load has ``Kxk > 0``), or None.

    None too where ``Kxk`` is not positive and finite at the lowest load: capping the
    upper load would not help there; :func:`check_plausibility` reports such a file.
    """
    c = mf.coefficients
    speed = c["LONGVL"] if c["LMUV"] != 0.0 and c.get("LONGVL", 0.0) > 0.0 else None
    lo = _CHECK_MIN_LOAD * mf.fnomin_n
    hi = mf.max_load_n
    if not hi > lo:
        return None

    def kxk(loads: np.ndarray) -> np.ndarray:
        return mf._longitudinal(mf._conditions(0.0, 0.0, loads, speed_mps=speed)).kxk

    with np.errstate(all="ignore"):
        loads = np.linspace(lo, hi, _KXK_SEARCH_POINTS)
        k = kxk(loads)
        if not (np.isfinite(k[0]) and k[0] > 0):
            return None
        bad = np.nonzero(~(k > 0))[0]
        if bad.size == 0:
            return None
        a, b = float(loads[bad[0] - 1]), float(loads[bad[0]])
        for _ in range(200):
            if b - a <= 1e-9 * b:
                break
            m = 0.5 * (a + b)
            if float(kxk(np.asarray(m))) > 0:
                a = m
            else:
                b = m
    return a


def _check_ranges(mf: MagicFormula) -> tuple[tuple[float, float], ...]:
    """``(kappa, alpha, gamma, fz)`` ranges the checks cover: the file's, else stand-ins."""
    r = mf.valid_ranges
    fnomin = mf.fnomin_n
    kappa = r["kappa"] or _CHECK_DEFAULT_KAPPA
    lim = 0.5 * math.pi - 0.01
    alpha = r["alpha"] or _CHECK_DEFAULT_ALPHA
    alpha = (max(alpha[0], -lim), min(alpha[1], lim))
    gamma = r["gamma"] or (0.0, 0.0)
    fz = r["fz"] or (_CHECK_DEFAULT_FZ[0] * fnomin, _CHECK_DEFAULT_FZ[1] * fnomin)
    fz = (max(fz[0], _CHECK_MIN_LOAD * fnomin), min(max(fz[1], fz[0]), mf.max_load_n))
    if fz[1] <= fz[0]:
        fz = (fz[0], fz[0])
    return kappa, alpha, gamma, fz


def _coefficient_findings(tir: TirFile, c: Mapping[str, float], mf5: bool, *,
                          present: Mapping[str, object]) -> list[Finding]:
    """The rules ``positive`` and ``pky2``, which need only the coefficients (not the
    model): the constructor also runs them when it refuses a file for other reasons, so
    that they are reported together. ``present``: the keys the file gives (``PKY2`` is
    judged only where given, not when it is merely defaulted to 0)."""
    found: list[Finding] = []

    def add(rule: str, key: str, severity: Literal["error", "warning"], text: str) -> None:
        found.append(Finding(rule, key, severity, text, _line(tir, key)))

    mf6 = not mf5
    for key, needed in (("NOMPRES", mf6), ("INFLPRES", mf6),
                        ("VERTICAL_STIFFNESS", mf6 and "Q_RA1" in present and "Q_RA2" in present)):
        if key in c and c[key] <= 0:
            add("positive", key, "error" if needed else "warning",
                f"{key} = {c[key]:g} must be > 0"
                + (" (the model divides by it)" if needed else " (not used by this model)"))
    if "PKY2" in present and c["PKY2"] == 0.0:
        add("pky2", "PKY2", "error", "PKY2 = 0: the cornering stiffness 4.E25 divides by "
            "PKY2 (Fz/(PKY2*Fz0')); a template with its coefficients still 0?")
    return found


def check_plausibility(mf: MagicFormula) -> list[Finding]:
    """Physical plausibility of a Magic Formula file over its declared ranges.

    One rule each (the rule name is :attr:`Finding.rule`):

    - ``positive``: ``NOMPRES``, ``INFLPRES``, ``VERTICAL_STIFFNESS`` must be > 0 where
      the file gives them (an error where the model divides by them: the pressures in
      MF 6.x, the vertical stiffness in the MF 6.x contact length; a warning otherwise).
      ``FNOMIN`` and ``UNLOADED_RADIUS`` <= 0 are refused at construction already.
    - ``pky2``: ``PKY2 = 0`` divides by zero in the cornering stiffness 4.E25 (error).
    - ``slip_stiffness_sign``: the slip stiffness ``Kxk`` (4.E15) changes sign below the
      largest load accepted, ``max_load_factor*FZMAX`` (warning). Where ``Kxk`` is
      positive at low loads and then changes sign, :attr:`MagicFormula.max_load_n` is
      capped at that load (evaluation refuses larger loads) and the message names it;
      the coefficients are not "fixed". The other grid rules cover loads up to
      ``min(FZMAX, max_load_n)``.
    - ``peak_friction``: ``|mux|`` or ``|muy|`` (4.E13, 4.E23) outside
      :data:`PEAK_FRICTION_RANGE` somewhere in the load and camber ranges (warning).
    - ``finite``: a force or moment is NaN or infinite somewhere on a grid over the
      declared slip, slip-angle, camber and load ranges (error).
    - ``nonzero``: Fx or Fy is identically zero over that grid, e.g. an all-zero
      template (error).

    Parameters
    ----------
    mf : MagicFormula
        The model (any ``check`` setting).

    Returns
    -------
    list[Finding]
        Empty for a plausible file. Nothing is raised or warned here.
    """
    tir = mf.tir
    c = mf.coefficients
    found: list[Finding] = []

    def add(rule: str, key: str, severity: Literal["error", "warning"], text: str) -> None:
        line = _line(tir, key.split("/")[0])
        found.append(Finding(rule, key, severity, text, line))

    found.extend(_coefficient_findings(tir, c, mf._mf5, present=c))
    if any(f.severity == "error" for f in found):
        return found

    kappa_r, alpha_r, gamma_r, fz_r = _check_ranges(mf)
    n_fz, n_k, n_a, n_g = _CHECK_GRID
    fz = np.linspace(*fz_r, n_fz)
    speed = c["LONGVL"] if c["LMUV"] != 0.0 else None

    def kxk_at(loads: np.ndarray) -> np.ndarray:
        # at zero slip the slip speed is 0, so LMUV does not act (as in slip_stiffness)
        return mf._longitudinal(mf._conditions(0.0, 0.0, loads, speed_mps=speed)).kxk

    pkx = f"PKX1 = {c['PKX1']:g}, PKX2 = {c['PKX2']:g}, PKX3 = {c['PKX3']:g}"
    with np.errstate(all="ignore"):
        flip_n = mf.kxk_sign_change_n
        declared = mf.valid_ranges["fz"]
        if flip_n is not None:
            where = (f"inside the declared load range FZMIN..FZMAX = {declared[0]:.0f}.."
                     f"{declared[1]:.0f} N" if declared is not None and flip_n <= declared[1]
                     else "below max_load_factor times FZMAX")
            add("slip_stiffness_sign", "PKX1/PKX2/PKX3", "warning",
                f"the slip stiffness Kxk changes sign at Fz = {flip_n:.0f} N, {where} "
                f"({pkx}); above it a braking slip would give a driving force, so loads "
                f"above {flip_n:.0f} N are refused (max_load_n) and the checks below stop "
                "there")
        else:
            # Kxk not positive at the lowest load: look for a sign change up to max_load_n
            dense = np.linspace(fz_r[0], mf.max_load_n, 200)
            k_dense = kxk_at(dense)
            if np.all(np.isfinite(k_dense)) and np.any(k_dense > 0) and np.any(k_dense < 0):
                flip = dense[np.nonzero(np.sign(k_dense) != np.sign(k_dense[0]))[0][0]]
                add("slip_stiffness_sign", "PKX1/PKX2/PKX3", "warning",
                    f"the slip stiffness Kxk changes sign near Fz = {flip:.0f} N inside the "
                    f"accepted load range {fz_r[0]:.0f}..{mf.max_load_n:.0f} N ({pkx}); it "
                    "is not positive at low loads, so the load range is not capped")
        gam = np.linspace(*gamma_r, n_g)
        fz_g, gam_g = np.meshgrid(fz, gam, indexing="ij")
        lo, hi = PEAK_FRICTION_RANGE
        s0 = mf._conditions(0.0, 0.0, fz_g, camber=gam_g, speed_mps=speed)
        for direction, key in (("x", "PDX1"), ("y", "PDY1")):
            mu = np.abs(mf._longitudinal(s0).mux if direction == "x"
                        else mf._lateral(s0, s0.gamma).muy)
            if np.all(np.isfinite(mu)) and (np.min(mu) < lo or np.max(mu) > hi):
                add("peak_friction", key, "warning",
                    f"peak friction mu_{direction} ranges {np.min(mu):.3g}..{np.max(mu):.3g} "
                    f"over the load and camber ranges, outside the plausible {lo:g}..{hi:g} "
                    f"({key} = {c[key]:g})")
        kap = np.linspace(*kappa_r, n_k)
        alp = np.linspace(*alpha_r, n_a)
        grid = np.meshgrid(kap, alp, fz, gam, indexing="ij")
        # unguarded: a NaN is this rule's finding, not an exception
        f = MagicFormula.forces.__wrapped__(mf, grid[0], grid[1], grid[2],  # type: ignore[attr-defined]
                                            camber=grid[3], speed_mps=speed)
    bad = [name for name, v in (("Fx", f.fx), ("Fy", f.fy), ("Mz", f.mz))
           if not np.all(np.isfinite(v))]
    if bad:
        add("finite", "FNOMIN", "error",
            f"{'/'.join(bad)} not finite (NaN or infinite) somewhere in the declared ranges "
            f"(slip ratio {kappa_r[0]:g}..{kappa_r[1]:g}, slip angle {alpha_r[0]:g}.."
            f"{alpha_r[1]:g} rad, camber {gamma_r[0]:g}..{gamma_r[1]:g} rad, load "
            f"{fz_r[0]:.0f}..{fz_r[1]:.0f} N)")
    for name, v, key in (("Fx", f.fx, "PDX1"), ("Fy", f.fy, "PDY1")):
        if np.all(np.isfinite(v)) and not np.any(v):
            add("nonzero", key, "error",
                f"{name} is zero everywhere in the declared ranges ({key} = {c[key]:g}): "
                "the coefficients look like an empty template")
    return found
