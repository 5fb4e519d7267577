"""The channel-mapping format of the rig import, as text (no heavy imports: the CLI's
``rig import --help`` shows it without loading numpy). Used by
:mod:`tirenet.sensing.rigdata`, which reads and checks mappings (:func:`~tirenet.sensing.rigdata.load_mapping`).
"""

from __future__ import annotations

from tirenet.constants import G_UNIT_MPS2

__all__ = ["TIME_UNITS", "MAPPING_EXAMPLE", "MAPPING_HELP"]

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
"""Units of a time column (mapping key ``time_unit``) and their value in seconds."""

MAPPING_EXAMPLE = f"""{{
  "radial": "AccZ",
  "circumferential": "AccX",
  "scale": {G_UNIT_MPS2!r},
  "time": "t",
  "time_unit": "s"
}}"""
"""A valid channel-mapping JSON file (README and ``tirenet rig import --help``; a test imports
a CSV with it): accelerations logged in g in the columns ``AccZ`` and ``AccX``, time in
seconds in ``t`` (the scale: the unit g, :data:`tirenet.constants.G_UNIT_MPS2`)."""

MAPPING_HELP = f"""\
  radial, circumferential  column (CSV) or channel (MDF) names of the two accelerations
                           (required)
  scale                    optional factor to m/s^2, a number ({G_UNIT_MPS2!r} for g) or one per
                           channel: {{"radial": {G_UNIT_MPS2!r}, "circumferential": {-G_UNIT_MPS2!r}}}
  time                     optional time column (CSV); null: none. An MDF file's channel
                           time stamps are used instead
  time_unit                unit of the time column: s (default), ms, us or ns
  fs_hz                    sample rate [Hz]: needed without a time column; with one it
                           must agree within 1 %"""
"""What each key of a channel mapping means (README and ``tirenet rig import --help``)."""
