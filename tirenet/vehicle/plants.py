"""The plant population: the car and tire a simulator drives, which the estimators never see.

design.md ("Truth, plants and seeds"): estimators and controllers keep a *nominal* car
(:class:`~tirenet.vehicle.VehicleParams` defaults) and a *nominal* tire (the MF 6.1
sample, or a user's ``.tir``); benchmarks drive a *plant* drawn from the population
documented here, so that no figure depends on the estimator's model being the truth.

A :class:`Plant` is a frozen, hashable description; the simulators build their models from
it (:meth:`Plant.tire_model`, :meth:`Plant.vehicle_params`, :meth:`Plant.planar_params`).
:data:`NOMINAL_PLANT` is the exact model (what the envs drive by default, and the
labelled "exact model" comparison of the benches).

The population (:func:`draw_plant`, every factor uniform in its range). The ranges are the
project's specification (**ours**, ``docs/references.md``): each one is the spread the reason
beside it gives, chosen wide enough that a tuned estimator meets tires and cars it was not
tuned on.

========================  =====================  =============================================
quantity                  range                  why
========================  =====================  =============================================
tire file                 :data:`POPULATION_     public passenger-car ``.tir`` files other than
                          TIRES`                 the nominal (shipped MF 5.2 sample, Chrono's
                                                 PAC2002 sedan / SUV / 185/80R14 / UAZ files,
                                                 PacTire's 235/60R16)
LKX, LKY (slip and        x [0.8, 1.2]           +/-20 %: stiffness spread between tires of
cornering stiffness)                             one size and with wear
LCX, LEX, LTR             x [0.85, 1.15]         +/-15 %: shape, curvature, trail
wear                      x [0.85, 1.0] on       worn tread loses friction
                          LMUX and LMUY
inflation pressure        INFLPRES +/-0.3 bar    MF 6.x files only (others have no pressure
                                                 terms; the draw is then 0)
mass                      x [0.8, 1.2]           load from driver alone to fully laden; yaw
                                                 inertia scales with it
CoG height                x [0.85, 1.15]         load and roof load
brake gain (per axle)     x [0.85, 1.15]         pad friction spread and fade
rolling radius            x [0.98, 1.02]         wear and pressure
========================  =====================  =============================================

Tires of other sizes keep the nominal car's rolling radius (times its factor): a car is
configured for the size it wears, so the wheel-speed scaling is known to within the
rolling-radius spread, not off by a whole size.

:data:`HELD_OUT_TIRES` are never used for training (learned controllers, classifiers);
``draw_plant(..., tires="train")`` excludes them, ``tires="held_out"`` uses only them.

The ``tir-wild`` files are read where they are (:mod:`tirenet.shared_data`), never
copied into the project.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any, Final, Literal, TypeVar

import numpy as np

from tirenet.errors import InputError
from tirenet.seeds import PLANT_STREAM
from tirenet.shared_data import require_shared_data
from tirenet.tire.magic_formula import MagicFormula, TirDefaultWarning, TirPlausibilityWarning
from tirenet.tire.tables import load_tire
from tirenet.tire.tir import SAMPLE_TIR_52, SAMPLE_TIR_61
from tirenet.vehicle.longitudinal import VehicleParams

_P = TypeVar("_P")

__all__ = ["Plant", "TirePlant", "NOMINAL_PLANT", "NOMINAL_TIRE", "POPULATION_TIRES",
           "HELD_OUT_TIRES", "RANGES", "draw_plant", "plant_for_seed", "bench_plant",
           "resolve_tire_path"]

NOMINAL_TIRE: Final[str] = str(SAMPLE_TIR_61)
"""The estimators' and controllers' nominal tire: the shipped MF 6.1 sample."""

# "shared:" paths live in the shared data folder; others are package files
POPULATION_TIRES: Final[tuple[str, ...]] = (
    str(SAMPLE_TIR_52),
    "shared:tir-wild/jcmadsen__PacTire_Matlab__pac2002_235_60R16.tir",
    "shared:tir-wild/projectchrono__chrono__Sedan_Pac02Tire.tir",
    "shared:tir-wild/projectchrono__chrono__suv_Pac02Tire.tir",
    "shared:tir-wild/projectchrono__chrono__mf_185_80R14.tir",
    "shared:tir-wild/projectchrono__chrono__UAZBUS_Pac02Tire.tir",
)
"""Tire files of the population. Left out of ``tir-wild``: truck and bus tires (FNOMIN
>= 16 kN: the 335/65R22.5, CityBus, Generic, HMMWV_Pac02), the Polaris ATV tire (accepted
loads end at 8.5 kN), ``pactest`` and ``HMMWV_pacejka`` (the 235/60R16 coefficients again),
MFeval's MF 6.2 sample (the nominal MF 6.1 tire in 6.2 format: it would be the model), and
the files tirenet cannot read (a MATLAB comment header, missing coefficients)."""

HELD_OUT_TIRES: Final[tuple[str, ...]] = (
    "shared:tir-wild/projectchrono__chrono__mf_185_80R14.tir",
    "shared:tir-wild/projectchrono__chrono__UAZBUS_Pac02Tire.tir",
)
"""Population tires never used for training; held-out comparisons drive them."""

RANGES: Final[dict[str, tuple[float, float]]] = {
    "LKX": (0.8, 1.2), "LKY": (0.8, 1.2),
    "LCX": (0.85, 1.15), "LEX": (0.85, 1.15), "LTR": (0.85, 1.15),
    "wear": (0.85, 1.0),
    "pressure_offset_pa": (-0.3e5, 0.3e5),
    "mass": (0.8, 1.2), "cg_height": (0.85, 1.15),
    "brake_gain_front": (0.85, 1.15), "brake_gain_rear": (0.85, 1.15),
    "rolling_radius": (0.98, 1.02),
}
"""Uniform ranges of the population (factors unless the name carries a unit)."""

_SCALINGS: Final = ("LKX", "LKY", "LCX", "LEX", "LTR")


def resolve_tire_path(path: str) -> Path:
    """The file of a population entry (``shared:...`` in the shared data folder)."""
    if path.startswith("shared:"):
        return require_shared_data(path[len("shared:"):])
    return Path(path)


@dataclass(frozen=True)
class TirePlant:
    """A tire as the plant has it: a ``.tir`` file with perturbed scalings.

    Attributes
    ----------
    tir_path : str
        The file (a path, or ``shared:<relative path>`` in the shared data folder).
    scaling : tuple of (str, float)
        Scale-factor multipliers (``LKX``, ``LKY``, ``LCX``, ``LEX``, ``LTR``) applied with
        :meth:`MagicFormula.with_scaling`.
    wear : float
        Friction factor [-] multiplying ``LMUX`` and ``LMUY`` (1: new tread).
    pressure_offset_pa : float
        Inflation pressure [Pa] added to the file's ``INFLPRES`` (MF 6.x only; 0 otherwise).
    """

    tir_path: str = NOMINAL_TIRE
    scaling: tuple[tuple[str, float], ...] = ()
    wear: float = 1.0
    pressure_offset_pa: float = 0.0

    def model(self) -> MagicFormula:
        """The plant's :class:`MagicFormula` (built once per description and process)."""
        return _tire_model(self)

    @property
    def is_nominal(self) -> bool:
        """True for the nominal file with nothing perturbed (the exact model)."""
        return (Path(self.tir_path) == Path(NOMINAL_TIRE) and not self.scaling
                and self.wear == 1.0 and self.pressure_offset_pa == 0.0)


@lru_cache(maxsize=32)
def _tire_model(tp: TirePlant) -> MagicFormula:
    with warnings.catch_warnings():
        # the population files are vetted (module doc); `tirenet tire check FILE` lists
        # their defaulted keys and plausibility findings
        warnings.simplefilter("ignore", (TirDefaultWarning, TirPlausibilityWarning))
        mf = load_tire(resolve_tire_path(tp.tir_path))
    factors = dict(tp.scaling)
    if tp.wear != 1.0:
        factors["LMUX"] = factors.get("LMUX", 1.0) * tp.wear
        factors["LMUY"] = factors.get("LMUY", 1.0) * tp.wear
    if factors:
        mf = mf.with_scaling(**factors)
    if tp.pressure_offset_pa != 0.0:
        p0 = mf.coefficients.get("INFLPRES", mf.nompres_pa)
        mf = mf.with_inflation_pressure(p0 + tp.pressure_offset_pa)
    return mf


@dataclass(frozen=True)
class Plant:
    """The car and tire a simulator drives (the estimators keep the nominal ones).

    Attributes
    ----------
    tire : TirePlant
        The tire on all four wheels.
    mass_factor, cg_height_factor : float
        Multipliers of the nominal mass and CoG height [-]; the yaw inertia scales with
        the mass (same radius of gyration).
    brake_gain_factors : tuple of float
        Multipliers of the nominal (front, rear) brake gains [-].
    rolling_radius_factor : float
        Multiplier of the nominal car's rolling radius [-].
    label : str
        A name for tables (``"nominal"``, ``"population seed 1003"``).
    """

    tire: TirePlant = field(default_factory=TirePlant)
    mass_factor: float = 1.0
    cg_height_factor: float = 1.0
    brake_gain_factors: tuple[float, float] = (1.0, 1.0)
    rolling_radius_factor: float = 1.0
    label: str = "nominal"

    @property
    def is_nominal(self) -> bool:
        """True when the plant is the nominal car and tire (the exact model)."""
        return (self.tire.is_nominal and self.mass_factor == 1.0 and self.cg_height_factor == 1.0
                and self.brake_gain_factors == (1.0, 1.0) and self.rolling_radius_factor == 1.0)

    def tire_model(self) -> MagicFormula:
        """The plant's tire (:meth:`TirePlant.model`)."""
        return self.tire.model()

    def vehicle_params(self, nominal: VehicleParams | None = None) -> VehicleParams:
        """The plant's :class:`VehicleParams` from the nominal car's.

        The rolling radius is fixed (``effective_radius_m``) at the nominal car's on its
        nominal tire times :attr:`rolling_radius_factor`; a nominal car that gives one keeps
        it (times the factor).
        """
        nom = nominal or VehicleParams()
        re_nominal = nom.rolling_radius_m(load_tire(NOMINAL_TIRE))
        b = nom.brakes
        brakes = replace(b, gain_front_nm_per_pa=b.gain_front_nm_per_pa * self.brake_gain_factors[0],
                         gain_rear_nm_per_pa=b.gain_rear_nm_per_pa * self.brake_gain_factors[1])
        return replace(nom, mass_kg=nom.mass_kg * self.mass_factor,
                       cg_height_m=nom.cg_height_m * self.cg_height_factor,
                       effective_radius_m=re_nominal * self.rolling_radius_factor,
                       brakes=brakes)

    def planar_params(self, nominal: _P) -> _P:
        """The plant's :class:`~tirenet.vehicle.two_track.PlanarParams` from the nominal
        car's (the yaw inertia scaled with the mass: same radius of gyration)."""
        nom: Any = nominal     # a PlanarParams (not imported: two_track imports this module)
        return replace(nom, vehicle=self.vehicle_params(nom.vehicle),
                       yaw_inertia_kgm2=nom.yaw_inertia_kgm2 * self.mass_factor)

    def describe(self) -> dict[str, Any]:
        """A JSON-able description (for result tables and cards)."""
        d = asdict(self)
        d["tire"]["scaling"] = dict(self.tire.scaling)
        d["tire"]["tir_path"] = Path(self.tire.tir_path.removeprefix("shared:")).name
        d["brake_gain_factors"] = list(self.brake_gain_factors)
        return d


NOMINAL_PLANT: Final[Plant] = Plant()
"""The exact model: the nominal car on the nominal tire."""


def draw_plant(rng: np.random.Generator, *, tires: Literal["all", "train", "held_out"] = "all",
               label: str = "population") -> Plant:
    """One plant of the population (see the module doc for the ranges).

    Parameters
    ----------
    rng : numpy.random.Generator
        The draw's generator (envs: ``self.np_random``; benches: :func:`plant_for_seed`).
    tires : {"all", "train", "held_out"}
        Which population tires may be drawn: all, all but :data:`HELD_OUT_TIRES`, or only
        those.
    label : str
        The plant's label.
    """
    if tires == "all":
        pool = POPULATION_TIRES
    elif tires == "train":
        pool = tuple(t for t in POPULATION_TIRES if t not in HELD_OUT_TIRES)
    elif tires == "held_out":
        pool = HELD_OUT_TIRES
    else:
        raise InputError(f"tires must be 'all', 'train' or 'held_out', got {tires!r}")

    def u(name: str) -> float:
        lo, hi = RANGES[name]
        return float(rng.uniform(lo, hi))

    path = pool[int(rng.integers(len(pool)))]
    scaling = tuple((k, u(k)) for k in _SCALINGS)
    wear = u("wear")
    dp = u("pressure_offset_pa")
    if not TirePlant(path).model().has_pressure_terms:
        dp = 0.0
    tire = TirePlant(path, scaling, wear, dp)
    return Plant(tire, mass_factor=u("mass"), cg_height_factor=u("cg_height"),
                 brake_gain_factors=(u("brake_gain_front"), u("brake_gain_rear")),
                 rolling_radius_factor=u("rolling_radius"), label=label)


def plant_for_seed(seed: int, *, tires: Literal["all", "train", "held_out"] = "all") -> Plant:
    """The plant of a seed: ``draw_plant(default_rng([seed, PLANT_STREAM]))``.

    Independent of the sensor-noise stream ``default_rng(seed)`` of the same seed; the
    same seed always gives the same plant.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    rng = np.random.default_rng([int(seed), PLANT_STREAM])
    return draw_plant(rng, tires=tires, label=f"population seed {int(seed)}")


def bench_plant(plant: str | Plant, seed: int) -> Plant:
    """The plant a bench drives on one seed.

    Parameters
    ----------
    plant : {"population", "nominal"} or Plant
        ``"population"``: :func:`plant_for_seed` of the seed; ``"nominal"``:
        :data:`NOMINAL_PLANT` (the labelled exact-model comparison); a :class:`Plant`: that
        one on every seed.
    seed : int
        The case's seed.

    Raises
    ------
    InputError
        For any other value.
    """
    if isinstance(plant, Plant):
        return plant
    if plant == "population":
        return plant_for_seed(seed)
    if plant == "nominal":
        return NOMINAL_PLANT
    raise InputError(f"plant must be 'population', 'nominal' or a Plant, got {plant!r}")
