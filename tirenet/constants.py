"""Physical constants and unit definitions used across the package (each defined once here).

- :data:`G_MPS2`: the physics gravity of every simulation and model (vehicle, sensors, rig,
  estimators, controllers).
- :data:`G_UNIT_MPS2`: the unit "g" (standard acceleration of gravity, 3rd CGPM 1901,
  [CGPM1901] in ``docs/references.md``), a unit definition, not a model of
  the Earth: it converts data given in g or mg (accelerometer logs, noise densities in
  mg/sqrt(Hz)) to m/s^2.
"""

from __future__ import annotations

__all__ = ["G_MPS2", "G_UNIT_MPS2"]

G_MPS2 = 9.81
"""Gravitational acceleration of the simulated world and of the models [m/s^2]."""

G_UNIT_MPS2 = 9.80665
"""The unit g [m/s^2] (standard gravity, CGPM 1901): 1 g = 9.80665 m/s^2, 1 mg = 1e-3 g."""
