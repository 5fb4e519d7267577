"""Argument checks of the friction estimators (one error type, messages that name the value).

:class:`EstimationInputError` subclasses :class:`tirenet.errors.InputError` (a
:class:`ValueError`), so existing ``except ValueError`` clauses keep working. Every message
names the argument and the value given.

The physical ranges below are deliberately wide: they reject values that cannot come from
a road tire (and would overflow the kernels' arithmetic), not unusual ones.
"""

from __future__ import annotations

import math

from tirenet.errors import InputError

__all__ = [
    "FZ_MAX_N",
    "HALF_CONTACT_MAX_M",
    "MU_MAX",
    "STIFFNESS_MAX",
    "EstimationInputError",
    "check_int",
    "check_real",
]

MU_MAX = 10.0
"""Largest friction coefficient accepted anywhere [-] (ours: road tires reach ~1.2, racing
slicks ~1.8; 10 is far outside and keeps ``mu*Fz`` finite)."""
STIFFNESS_MAX = 1.0e9
"""Largest slip stiffness accepted [N or N/rad] (ours: passenger tires 0.5e5-3e5, truck
tires ~1e6)."""
FZ_MAX_N = 1.0e6
"""Largest wheel load accepted [N] (ours: a heavy-truck wheel carries ~5e4 N)."""
HALF_CONTACT_MAX_M = 1.0
"""Largest half contact length accepted [m] (ours: passenger tires 0.05-0.1 m)."""


class EstimationInputError(InputError):
    """A friction-estimation argument is missing, malformed, non-finite or out of range."""


def check_real(name: str, value, *, lo: float = -math.inf, hi: float = math.inf,
               lo_open: bool = False, hi_open: bool = False, unit: str = "") -> float:
    """``value`` as a finite float in the interval, else :class:`EstimationInputError`.

    Parameters
    ----------
    name : str
        Argument name used in the message.
    value : object
        The value to check (bools are rejected: they are not numbers here).
    lo, hi : float
        Interval bounds (inclusive unless ``lo_open`` / ``hi_open``).
    unit : str
        Unit for the message.
    """
    if isinstance(value, bool):
        raise EstimationInputError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise EstimationInputError(f"{name} must be a number, got {value!r}") from None
    except OverflowError:  # an int beyond float range
        raise EstimationInputError(f"{name} must be finite, got {str(value)[:20]}... "
                                   "(beyond float range)") from None
    if not math.isfinite(v):
        raise EstimationInputError(f"{name} must be finite, got {value!r}")
    bad_lo = v <= lo if lo_open else v < lo
    bad_hi = v >= hi if hi_open else v > hi
    if bad_lo or bad_hi:
        lb = "(" if lo_open else "["
        hb = ")" if hi_open else "]"
        u = f" {unit}" if unit else ""
        raise EstimationInputError(f"{name} must be in {lb}{lo:g}, {hi:g}{hb}{u}, got {value!r}")
    return v


def check_int(name: str, value, *, lo: int, hi: int) -> int:
    """``value`` as an int in ``[lo, hi]`` (integral floats accepted), else the error."""
    if isinstance(value, bool):
        raise EstimationInputError(f"{name} must be an integer, got {value!r}")
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise EstimationInputError(f"{name} must be an integer, got {value!r}") from None
    if not math.isfinite(f) or f != int(f):
        raise EstimationInputError(f"{name} must be an integer, got {value!r}")
    i = int(f)
    if not lo <= i <= hi:
        raise EstimationInputError(f"{name} must be in [{lo}, {hi}], got {value!r}")
    return i


def check_point(slip, measured, fz, fx_mode: bool) -> tuple[float, float, float]:
    """One streamed data point as floats, or a clear error naming the bad value.

    Parameters
    ----------
    slip : float
        Slip ratio [-] (``fx_mode``: > -1) or slip angle [rad] (``|alpha| < pi/2``).
    measured : float
        The measured force [N] or moment [N m]; finite.
    fz : float
        Vertical load [N], in ``(0, FZ_MAX_N]``.
    fx_mode : bool
        True for a longitudinal point (the slip is a ratio).

    Returns
    -------
    tuple of float
        ``(slip, measured, fz)``.

    Raises
    ------
    EstimationInputError
        For a bool, a non-number, a non-finite value or one out of range.
    """
    try:  # fast path (this runs at every sample); the checks below name a bad value
        if bool in (type(slip), type(measured), type(fz)):
            raise TypeError("a bool is not a number here")
        s, m, f = float(slip), float(measured), float(fz)
        ok = (math.isfinite(m) and 0.0 < f <= FZ_MAX_N
              and ((-1.0 < s < math.inf) if fx_mode else (abs(s) < math.pi / 2)))
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        check_real("slip", slip, lo=-1.0 if fx_mode else -math.pi / 2, lo_open=True,
                   hi=math.inf if fx_mode else math.pi / 2, hi_open=not fx_mode,
                   unit="" if fx_mode else "rad")
        check_real("measured", measured)
        check_real("fz", fz, lo=0.0, hi=FZ_MAX_N, lo_open=True, unit="N")
        raise EstimationInputError(f"bad data point slip={slip!r}, measured={measured!r}, fz={fz!r}")
    return s, m, f
