"""Construction-time checks of the environments' configuration values (one helper).

Each env validates every numeric option when it is built, so that a bad value (NaN, inf,
out of range, a float where a count is expected) is a :class:`tirenet.errors.ConfigError`
(a ``ValueError``) naming the option and the value, never a NaN reward, an infinite info
or an error deep in a step.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tirenet.errors import ConfigError
from tirenet.vehicle.plants import Plant

__all__ = ["check_real", "check_number", "check_count", "check_instance", "check_plant", "ConfigError"]


def check_real(env: str, cfg: dict, keys, *, none_ok: tuple[str, ...] = ()) -> None:
    """Each ``cfg[key]`` must be a real number (not a bool, string or None unless in
    ``none_ok``): run first, so that the range checks after it can compare."""
    for key in keys:
        v = cfg[key]
        if v is None and key in none_ok:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ConfigError(f"{env}: {key} must be a number{' (or None)' if key in none_ok else ''}, "
                              f"got {v!r:.80}")


def check_number(env: str, key: str, value: Any, *, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, none_ok: bool = False) -> None:
    """``value`` must be a finite real number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``).

    Raises
    ------
    ConfigError
        Naming ``env``, ``key`` and the value.
    """
    if value is None and none_ok:
        return
    ok = (isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
          and math.isfinite(value)
          and (lo is None or (value > lo if lo_open else value >= lo))
          and (hi is None or value <= hi))
    if not ok:
        rng = ("" if lo is None else f" {'>' if lo_open else '>='} {lo:g}") + \
              ("" if hi is None else f"{' and' if lo is not None else ''} <= {hi:g}")
        raise ConfigError(f"{env}: {key} must be a finite number{rng}"
                          f"{' (or None)' if none_ok else ''}, got {value!r}")


def check_count(env: str, key: str, value: Any, *, lo: int = 1) -> None:
    """``value`` must be an integer >= ``lo`` (an integral float such as ``10.0`` is accepted,
    as ``int()`` took it before; ``10.5``, a bool, NaN or inf are not)."""
    integral = isinstance(value, (int, np.integer)) or (
        isinstance(value, (float, np.floating)) and math.isfinite(value) and float(value).is_integer())
    if isinstance(value, bool) or not integral or value < lo:
        raise ConfigError(f"{env}: {key} must be an integer >= {lo}, got {value!r}")


def check_instance(env: str, key: str, value: Any, cls: type, what: str) -> None:
    """``value`` must be None or an instance of ``cls`` (``what`` names it in the message)."""
    if value is not None and not isinstance(value, cls):
        raise ConfigError(f"{env}: {key} must be {what} or None, got {value!r:.80}")


def check_plant(plant: Any) -> None:
    """An env's ``plant`` option: None (the nominal plant), ``"population"`` (drawn at each
    reset) or a :class:`~tirenet.vehicle.plants.Plant`."""
    if not (plant is None or plant == "population" or isinstance(plant, Plant)):
        raise ConfigError(f"plant must be None, 'population' or a tirenet.vehicle.plants.Plant, "
                          f"got {plant!r}")
