"""A family of passenger-tire sizes for the intelligent-tire rig, from the size designation.

:func:`tire_from_size` turns an ISO metric designation such as ``"205/55R16"`` (section
width [mm] / aspect ratio [%] R rim diameter [in]) into a
:class:`tirenet.sensing.rig.TireSpec`. The shipped rig tire 205/55R16
(``TIRES["205/55R16"]``) is the reference: every other size is that tire scaled with
the relations below, so ``tire_from_size("205/55R16")`` has the reference's geometry,
stiffnesses and modes, and differs from it only in ``mode_pressure_share`` (its belt
modes also follow the run's inflation pressure, see below).

Relations (``_ref``: the 205/55R16 at 2.3 bar)
------------------------------------------------
* Geometry (the designation, ETRTO/ISO 4000-1 convention): section width ``W``,
  section height ``H = W * aspect / 100``, unloaded radius ``R0 = D_rim / 2 + H``.
* Vertical stiffness ``Cz0 ~ p sqrt(W D)`` with ``D = 2 R0`` the overall diameter
  (the form of Rhyne 2005, *Development of a vertical stiffness relationship for belted
  radial tires*, Tire Sci. Technol. 33(3); used here as a ratio to the reference's
  220 kN/m, its additive constant left out: ours).  The pressure dependence within a
  run stays the rig's ``1 + PFZ1 dp`` (MF 6.1).
* Contact half-length: the rig's MF 6.1 relation (``TireSpec.contact_half_length``,
  Q_RA1, Q_RA2) with this size's ``R0`` and ``Cz``: it follows load and pressure.
* Slip stiffnesses (used by the rig's stick-slip zone): brush model
  ``C = 2 c_p a^2`` (Pacejka 2005, sec. 3.2), tread stiffness per unit length ``c_p ~ W``
  (tread rubber across the width, ours), ``a`` the contact half-length at 4 kN and the
  nominal pressure: ``C = C_ref (W / W_ref) (a / a_ref)^2``.
* Belt modes: the in-plane modes of a pressurised ring on an elastic foundation (Kung,
  Soedel & Yang 1986, J. Sound Vib. 107(2), 181-194; Gong 1993, TU Delft thesis, the
  flexible ring model).  Per unit width the squared modal frequency of ring mode ``n`` is
  a sum of the belt's pretension ``T = p R`` (``~ p / R`` after dividing by the ring's
  mass), the sidewalls' radial foundation stiffness (a pressurised membrane, ``~ p / H``)
  and the belt's bending stiffness (``~ 1 / R^4``).  Each reference mode keeps its
  frequency and is scaled by
  ``f^2 = f_ref^2 [s_T (p/p_ref)(R_ref/R) + s_F (p/p_ref)(H_ref/H) + s_B (R_ref/R)^4]``
  with shares ``s_T, s_F, s_B`` = :data:`RING_MODE_SHARES` (ours: 0.4 / 0.3 / 0.3, the
  pressure terms together the larger part, as the ring model's inflation terms are for
  the low modes of a passenger tire).  ``p`` is the run's pressure (the simulator reads
  it, :meth:`TireSpec.belt_modes_at`).
* Cavity mode ``c / (2 pi r_mid)`` (Sakata et al. 1990): from the geometry already.
* Tread pitch 30 mm, nominal pressure 2.3 bar: the reference's for every size (ours).

Sizes: :data:`TRAIN_SIZES` (six, for training) and :data:`HELD_OUT_SIZES` (two, never
in training: ``tirenet bench classifier --spread`` only).
"""

from __future__ import annotations

import re
from dataclasses import replace
from typing import Final

from tirenet.errors import InputError
from tirenet.sensing.rig import TIRES, TireSpec

__all__ = ["parse_size", "tire_from_size", "TRAIN_SIZES", "HELD_OUT_SIZES", "TIRE_FAMILY",
           "RING_MODE_SHARES", "REFERENCE_SIZE", "family_tire"]

REFERENCE_SIZE: Final = "205/55R16"
"""The rig's shipped tire, the family's reference (``TIRES["205/55R16"]``)."""

RING_MODE_SHARES: Final = (0.4, 0.3, 0.3)
"""Shares of the reference belt modes' squared frequency from pretension, sidewall
foundation and belt bending (ours; module docstring)."""

TRAIN_SIZES: Final[tuple[str, ...]] = ("175/65R14", "195/65R15", "205/55R16", "215/60R17",
                                       "235/45R18", "245/40R19")
"""Six passenger sizes for training (14-19 in rims, 175-245 mm wide, aspect 40-65)."""

HELD_OUT_SIZES: Final[tuple[str, ...]] = ("225/45R17", "185/60R14")
"""Sizes never trained on (the held-out sets of ``tirenet bench classifier --spread``)."""

_SIZE_RE = re.compile(r"^\s*(\d{3})\s*/\s*(\d{2})\s*Z?R\s*(\d{2})\s*$", re.IGNORECASE)


def parse_size(designation: str) -> tuple[float, float, float]:
    """``"205/55R16"`` -> (section width [m], aspect ratio [-], rim diameter [m]).

    Raises
    ------
    InputError
        Not a metric radial designation ``WWW/AARDD``.
    """
    m = _SIZE_RE.match(str(designation))
    if not m:
        raise InputError(f"tire size {designation!r} is not a metric radial designation like 205/55R16")
    w_mm, aspect, rim_in = (int(g) for g in m.groups())
    if not (125 <= w_mm <= 355 and 25 <= aspect <= 85 and 12 <= rim_in <= 24):
        raise InputError(f"tire size {designation!r} outside passenger sizes (width 125-355 mm, "
                         f"aspect 25-85, rim 12-24 in)")
    return w_mm * 1e-3, aspect / 100.0, rim_in * 0.0254


def tire_from_size(designation: str) -> TireSpec:
    """The rig's :class:`TireSpec` for a size designation, scaled from the reference.

    Parameters
    ----------
    designation : str
        Metric radial size, e.g. ``"225/45R17"``.

    Returns
    -------
    TireSpec
        ``tire_id`` the designation (normalised ``WWW/AARDD``); radius, width and section
        height [m] from it; ``cz0_npm`` [N/m], ``cx_n`` [N], ``cy_npr`` [N/rad] and
        ``belt_modes_hz`` [Hz] (at the nominal pressure) scaled as the module docstring
        says; ``mode_pressure_share`` (the pressure terms' share of the squared mode
        frequencies at the nominal pressure) set, so the belt modes follow the run's
        pressure (:meth:`TireSpec.belt_modes_at`).
    """
    import numpy as np

    ref = TIRES[REFERENCE_SIZE]
    w, aspect, rim = parse_size(designation)
    h = w * aspect
    r0 = rim / 2.0 + h
    tire_id = f"{round(w * 1e3)}/{round(aspect * 100)}R{round(rim / 0.0254)}"
    cz0 = ref.cz0_npm * np.sqrt((w * 2 * r0) / (ref.width_m * 2 * ref.radius_m))  # Rhyne 2005 form
    geo = replace(ref, tire_id=tire_id, radius_m=r0, width_m=w, section_height_m=h, cz0_npm=float(cz0))
    a = float(geo.contact_half_length(4000.0, geo.nominal_pressure_pa))
    a_ref = float(ref.contact_half_length(4000.0, ref.nominal_pressure_pa))
    k_slip = (w / ref.width_m) * (a / a_ref) ** 2
    s_t, s_f, s_b = RING_MODE_SHARES
    g = s_t * (ref.radius_m / r0) + s_f * (ref.section_height_m / h) + s_b * (ref.radius_m / r0) ** 4
    modes = tuple(float(f * np.sqrt(g)) for f in ref.belt_modes_hz)
    share_p = (s_t * (ref.radius_m / r0) + s_f * (ref.section_height_m / h)) / g
    return replace(geo, cx_n=float(ref.cx_n * k_slip), cy_npr=float(ref.cy_npr * k_slip),
                   belt_modes_hz=modes, mode_pressure_share=float(share_p))


TIRE_FAMILY: Final[dict[str, TireSpec]] = {s: tire_from_size(s) for s in TRAIN_SIZES + HELD_OUT_SIZES}
"""The family's sizes (training and held out) as rig tires."""


def family_tire(designation: str) -> TireSpec:
    """A size of :data:`TIRE_FAMILY` (InputError naming the known sizes otherwise)."""
    if designation not in TIRE_FAMILY:
        raise InputError(f"unknown family tire {designation!r}; known: {', '.join(TIRE_FAMILY)}")
    return TIRE_FAMILY[designation]
