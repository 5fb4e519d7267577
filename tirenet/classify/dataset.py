"""Per-revolution datasets for the road-surface classifiers (no torch here).

Two steps, so that users' own rig recordings follow the same path as simulated
ones:

1. :func:`simulate_rig_file` writes a rig file (:mod:`tirenet.sensing.rigdata`)
   from a :class:`DatasetSpec` (surfaces x operating conditions, seeded);
2. :func:`load_revolutions` reads a rig file, runs the signal processing on each
   run (:func:`tirenet.sensing.dsp.process_run`: edges, pre-trailing band
   levels, spectrogram) and returns a :class:`RevolutionDataset`: one row per
   accepted revolution, with the run it came from (for run-wise splits), its
   label, and the operating conditions the vehicle knows (speed, load,
   pressure, slip ratio, slip angle). The simulator's truth is never read.

How the spectrogram and side inputs are made is a :class:`FeatureSettings`
(recorded on a checkpoint's card): by default the spectrogram is on a road
wavenumber axis (cycles per metre, resampled by wheel angle with the measured
revolution period, so texture lines stay put as the speed changes) and the band
levels of the pre-leading window are side inputs; :data:`LEGACY_FEATURES` are the
time-axis features of older checkpoints.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence, cast

import numpy as np

from tirenet.classify.fuzzy import DEFAULT_INPUTS as FUZZY_DEFAULT_INPUTS
from tirenet.sensing.dsp import (LEVEL_FLOOR_BANDS, SPEC_FRAME_M, SPEC_MAX_CPM, SPECTROGRAM_DOMAINS,
                                  TEXTURE_SPEED_EXP, process_run)
from tirenet.constants import G_UNIT_MPS2
from tirenet.sensing.rig import TIRES, RunConditions, simulate_run
from tirenet.sensing.rigdata import RigRun, read_rig, write_rig
from tirenet.sensing.tire_family import TRAIN_SIZES, family_tire
from tirenet.tire.surfaces import PAPER_SURFACES, get_surface
from tirenet.errors import InputError

__all__ = [
    "DEFAULT_CLASSES",
    "PAPER_CLASSES",
    "FeatureSettings",
    "LEGACY_FEATURES",
    "CONDITION_NAMES",
    "DatasetSpec",
    "SPREAD_TRAINING",
    "RevolutionDataset",
    "simulate_rig_file",
    "simulate_runs",
    "load_revolutions",
    "revolutions_from_runs",
    "add_sensor_noise",
    "condition_vector",
    "cnn_inputs",
    "LEVEL_NAMES",
    "LEAD_LEVEL_NAMES",
    "SIDE_NAMES",
]

PAPER_CLASSES = PAPER_SURFACES
"""The paper's intelligent-tire surfaces (section 7; :data:`tirenet.tire.surfaces.PAPER_SURFACES`)."""

DEFAULT_CLASSES = PAPER_CLASSES + ("packed_snow", "ice")
"""Default training classes: the paper's five plus packed snow and ice (the winter
surfaces that friction-aware control needs to recognise, e.g. CMBS-v0's estimated mode)."""


def _floor_name(name: str, suffix: str) -> str:
    """``c_high_t`` -> ``c_high_tf`` for the bands the DSP compensates for the noise floor
    (:data:`tirenet.sensing.dsp.LEVEL_FLOOR_BANDS`); other names unchanged."""
    parts = name.split("_")
    if name.endswith(suffix) and len(parts) >= 3 and parts[1] in LEVEL_FLOOR_BANDS:
        return name + "f"
    return name


@dataclass(frozen=True)
class FeatureSettings:
    """How one run's signals become the CNN's inputs (recorded on a checkpoint's card).

    Attributes
    ----------
    spectrogram_domain : {"distance", "time"}
        Frequency axis of the pre-trailing spectrogram: road wavenumber [cycles/m]
        (:func:`tirenet.sensing.dsp.distance_spectrogram`, order tracking by wheel
        angle) or time frequency [Hz] (:func:`tirenet.sensing.dsp.pretrailing_spectrogram`).
    spectrogram_source : {"raw", "residual"}
        Raw circumferential signal or the synchronous-average residual.
    spec_frame_m : float
        Distance domain: frame length [m of road].
    spec_max_cpm : float
        Distance domain: top wavenumber [cycles/m].
    spec_norm_exponent : float
        The spectrogram (log10 power) minus ``spec_norm_exponent * log10(a_c)``, with
        ``a_c`` the centripetal level measured per revolution [m/s^2] (``a_c ~ v^2``).
        1.75 (default) is the tire/road texture excitation speed law, amplitude
        ``~ v^1.75`` (Sandberg & Ejsmont 2002,
        :data:`~tirenet.sensing.dsp.TEXTURE_SPEED_EXP`): power ``~ v^3.5 ~ a_c^1.75``.
        2 divides the acceleration by ``a_c``: pure kinematics (a profile fixed to the
        road or to the patch seen at speed ``v`` gives ``v^2 d2z/ds2``). Measured on
        ``tirenet bench classifier`` (BENCHMARKS.md), 1.75 extrapolated better in speed;
        the simulator's texture follows the 1.75 law by construction, so on real rig data
        the exponent is worth refitting (it is a setting on the card).
    lead_levels : bool
        Also give the CNN the band levels of the pre-leading window
        (:data:`LEAD_LEVEL_NAMES`).
    centripetal_input : bool
        Also give the CNN ``log10(a_c)`` (the measured centripetal level, i.e. the speed).
    spec_noise_floor : bool
        Distance domain: subtract the run's noise floor, measured in the quiet quarter
        revolution before the leading edge, from the spectrogram's power
        (``floor_deg`` of :func:`tirenet.sensing.dsp.distance_spectrogram`).
    level_noise_floor : bool
        Band levels with the run's noise floor taken out (``level_noise_floor`` of
        :func:`tirenet.sensing.dsp.process_run`): the CNN's level inputs become the
        ``*_tf`` levels and the fuzzy classifier's the ``*_nf`` ones
        (:attr:`fuzzy_inputs`), for the bands :data:`tirenet.sensing.dsp.LEVEL_FLOOR_BANDS`.
        At low speed the texture falls towards the sensor noise,
        which a plain band level cannot tell from texture. False (the default, and what
        cards without the key mean) keeps the plain levels.
    """

    spectrogram_domain: str = "distance"
    spectrogram_source: str = "raw"
    spec_frame_m: float = SPEC_FRAME_M
    spec_max_cpm: float = SPEC_MAX_CPM
    spec_norm_exponent: float = TEXTURE_SPEED_EXP
    lead_levels: bool = True
    centripetal_input: bool = False
    spec_noise_floor: bool = False
    level_noise_floor: bool = False

    @property
    def level_names(self) -> tuple[str, ...]:
        """Band levels given to the CNN (log10 side inputs after the slip inputs)."""
        names = LEVEL_NAMES + (LEAD_LEVEL_NAMES if self.lead_levels else ())
        return tuple(_floor_name(n, "_t") for n in names) if self.level_noise_floor else names

    @property
    def fuzzy_inputs(self) -> tuple[str, ...]:
        """Level inputs of the fuzzy classifier fitted beside the CNN."""
        if self.level_noise_floor:
            return tuple(_floor_name(n, "_n") for n in FUZZY_DEFAULT_INPUTS)
        return FUZZY_DEFAULT_INPUTS

    @property
    def side_names(self) -> tuple[str, ...]:
        """All side inputs of the CNN, in order."""
        return (("abs_slip_ratio", "abs_slip_angle_deg") + tuple(f"log10_{n}" for n in self.level_names)
                + (("log10_centripetal_mps2",) if self.centripetal_input else ()))

    def __post_init__(self) -> None:
        if self.spectrogram_domain not in SPECTROGRAM_DOMAINS:
            raise InputError(f"spectrogram_domain must be one of {SPECTROGRAM_DOMAINS}, "
                             f"got {self.spectrogram_domain!r}")
        if self.spectrogram_source not in ("raw", "residual"):
            raise InputError(f"spectrogram_source must be 'raw' or 'residual', "
                             f"got {self.spectrogram_source!r}")
        if not (self.spec_frame_m > 0 and self.spec_max_cpm > 0):
            raise InputError("spec_frame_m and spec_max_cpm must be > 0")
        if not math.isfinite(self.spec_norm_exponent):
            raise InputError("spec_norm_exponent must be finite")
        if self.spec_noise_floor is True and (self.spectrogram_domain != "distance"
                                              or self.spectrogram_source != "raw"):
            raise InputError("spec_noise_floor needs spectrogram_domain='distance' and "
                             "spectrogram_source='raw'")
        for k in ("lead_levels", "centripetal_input", "spec_noise_floor", "level_noise_floor"):
            if not isinstance(getattr(self, k), bool):
                raise InputError(f"{k} must be True or False, got {getattr(self, k)!r}")

    def process_kwargs(self) -> dict:
        """Keyword arguments of :func:`tirenet.sensing.dsp.process_run` for these features."""
        return dict(spectrogram=True, spectrogram_source=self.spectrogram_source,
                    spectrogram_domain=self.spectrogram_domain, spec_frame_m=self.spec_frame_m,
                    spec_max_cpm=self.spec_max_cpm, spec_noise_floor=self.spec_noise_floor,
                    level_noise_floor=self.level_noise_floor)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d) -> "FeatureSettings":
        """From :meth:`to_dict` output; raises ValueError naming unknown or bad keys."""
        if not isinstance(d, dict):
            raise InputError(f"feature settings must be a dict, got {type(d).__name__}")
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - known)
        if unknown:
            raise InputError(f"unknown feature settings {unknown}; known: {sorted(known)}")
        return cls(**d)


LEGACY_FEATURES = FeatureSettings(spectrogram_domain="time", spectrogram_source="raw",
                                  spec_norm_exponent=TEXTURE_SPEED_EXP, lead_levels=False)
"""The features of checkpoints whose card has no ``features.settings`` (time-domain
spectrogram of the raw signal, normalised by ``a_c**1.75``, no pre-leading levels): the
checkpoints made before the distance axis (the former ``cnn_surface_v1``)."""

CONDITION_NAMES = ("log_speed", "load_kn", "pressure_bar", "abs_slip_ratio", "abs_slip_angle_deg")
"""Operating conditions given to the CNN beside the spectrogram (all measurable on a car)."""

LEVEL_NAMES = ("c_low_t", "c_high_t", "c_top_t", "r_low_t", "r_high_t", "r_top_t",
               "c_R", "c_Rtop", "r_R", "r_Rtop")
"""Band levels of the pre-trailing window (:func:`~tirenet.sensing.dsp.process_run`, after
the synchronous average, speed-law normalised) given to the CNN as log10 side inputs."""

LEAD_LEVEL_NAMES = ("c_low_lead_t", "c_high_lead_t", "c_top_lead_t",
                    "r_low_lead_t", "r_high_lead_t", "r_top_lead_t")
"""Band levels of the pre-leading window (the water wedge in front of the patch, see
:data:`tirenet.sensing.dsp.LEAD_PRE_DEG`), side inputs when ``FeatureSettings.lead_levels``."""

SIDE_NAMES = ("abs_slip_ratio", "abs_slip_angle_deg") + tuple(f"log10_{n}" for n in LEVEL_NAMES)
"""Side inputs of the CNN without the pre-leading levels, in order: |slip ratio|, |slip
angle| [deg], log10 band levels (``FeatureSettings.side_names`` gives a checkpoint's own).

Speed, load and pressure are deliberately *not* inputs: a CNN given them extrapolated
badly outside the training ranges (the spectrogram is normalised for speed instead, see
:func:`cnn_inputs`; figures: BENCHMARKS.md, "Moved with the citation clean-up (session 10)")."""


def cnn_inputs(spectrogram: np.ndarray, centripetal_mps2: np.ndarray, slip_ratio, slip_angle_rad,
               levels: dict, *, settings: FeatureSettings | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """The CNN's two inputs from one run's processing results.

    Parameters
    ----------
    spectrogram : ndarray, shape (n, 32, 16)
        log10 power spectrogram of the pre-trailing region, made with
        ``settings.process_kwargs()`` (the default settings: the distance domain).
    centripetal_mps2 : ndarray, shape (n,)
        Centripetal level measured per revolution [m/s^2].
    slip_ratio, slip_angle_rad : float or ndarray, shape (n,)
        Measured slip of the wheel [-], [rad].
    levels : dict
        Band levels (``process_run(...).levels``).
    settings : FeatureSettings, optional
        The feature settings (default :class:`FeatureSettings`()); ``spec_norm_exponent``
        and ``side_names`` are used here.

    Returns
    -------
    spec : ndarray (n, 32, 16) float32
        The spectrogram minus ``spec_norm_exponent * log10(a_c)`` (see
        :class:`FeatureSettings`).
    side : ndarray (n, len(settings.side_names)) float32

    Raises
    ------
    ValueError
        A spectrogram that is not (n, F, T), a centripetal level that is not (n,) or not
        > 0.
    """
    settings = FeatureSettings() if settings is None else settings
    spec = np.asarray(spectrogram, dtype=float)
    a_c = np.asarray(centripetal_mps2, dtype=float)
    if spec.ndim != 3 or a_c.shape != (spec.shape[0],):
        raise InputError(f"spectrogram must be (n, F, T) and centripetal_mps2 (n,); got "
                         f"{spec.shape} and {a_c.shape}")
    if not np.all(a_c > 0):
        raise InputError("centripetal_mps2 must be > 0 (measured by process_run)")
    spec = spec - settings.spec_norm_exponent * np.log10(a_c)[:, None, None]
    n = spec.shape[0]
    missing = [k for k in settings.level_names if k not in levels]
    if missing:
        raise InputError(f"levels lack {missing} (made by an older process_run?)")
    lv = np.column_stack([np.asarray(levels[k], dtype=float) for k in settings.level_names])
    side = np.column_stack([
        np.broadcast_to(np.abs(np.asarray(slip_ratio, dtype=float)), (n,)),
        np.broadcast_to(np.degrees(np.abs(np.asarray(slip_angle_rad, dtype=float))), (n,)),
        np.log10(lv + 1e-9),
        *([np.log10(a_c)] if settings.centripetal_input else []),
    ])
    return spec.astype(np.float32), side.astype(np.float32)


def condition_vector(speed_mps, fz_n, pressure_pa, slip_ratio, slip_angle_rad) -> np.ndarray:
    """Condition features (..., 5) in the order of :data:`CONDITION_NAMES`."""
    return np.stack(
        np.broadcast_arrays(
            np.log(np.asarray(speed_mps, dtype=float)),
            np.asarray(fz_n, dtype=float) / 1e3,
            np.asarray(pressure_pa, dtype=float) / 1e5,
            np.abs(np.asarray(slip_ratio, dtype=float)),
            np.degrees(np.abs(np.asarray(slip_angle_rad, dtype=float))),
        ),
        axis=-1,
    )


@dataclass(frozen=True)
class DatasetSpec:
    """What to simulate: surfaces x operating-condition ranges.

    Attributes
    ----------
    classes : tuple of str
        Catalogue surfaces.
    runs_per_class : int
        Runs per surface (each run has its own conditions and nuisance draw).
    n_rev : int
        Revolutions simulated per run.
    speed_kmh, fz_n, pressure_bar : (float, float)
        Uniform ranges of speed [km/h], load [N] and pressure [bar].
    tire : str
        Key of :data:`tirenet.sensing.rig.TIRES` (used when ``tires`` is empty).
    tires : tuple of str
        Sizes of the tire family (:data:`tirenet.sensing.tire_family.TIRE_FAMILY`), one
        drawn uniformly per run; empty (default): every run on ``tire``.
    noise_mg : (float, float) or None
        Uniform range of the sensor's white-noise density [mg/sqrt(Hz)], drawn per run;
        None (default): the rig's own 5 mg/sqrt(Hz).
    high_slip_fraction : float
        Fraction of runs at high slip: |slip ratio| 5-15 % or |slip angle| 3-6 deg;
        the others at low slip: |slip ratio| < 3 %, |slip angle| < 1 deg.
    seed : int
    """

    classes: tuple[str, ...] = DEFAULT_CLASSES
    runs_per_class: int = 60
    n_rev: int = 12
    speed_kmh: tuple[float, float] = (40.0, 100.0)
    fz_n: tuple[float, float] = (3000.0, 5000.0)
    pressure_bar: tuple[float, float] = (2.0, 2.6)
    tire: str = "205/55R16"
    high_slip_fraction: float = 0.5
    seed: int = 0
    tires: tuple[str, ...] = ()
    noise_mg: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for c in self.classes:
            get_surface(c)
        if self.tire not in TIRES:
            raise InputError(f"unknown tire {self.tire!r}; known: {sorted(TIRES)}")
        object.__setattr__(self, "tires", tuple(self.tires))
        for t in self.tires:
            family_tire(t)
        if self.noise_mg is not None:
            lo, hi = self.noise_mg
            if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 <= lo <= hi <= 200.0):
                raise InputError(f"noise_mg must be a range 0 <= lo <= hi <= 200 mg/sqrt(Hz), got {self.noise_mg}")
            object.__setattr__(self, "noise_mg", (float(lo), float(hi)))
        if self.runs_per_class < 1 or self.n_rev < 3:
            raise InputError("runs_per_class must be >= 1 and n_rev >= 3")
        if not 0.0 <= self.high_slip_fraction <= 1.0:
            raise InputError("high_slip_fraction must lie in [0, 1]")
        for name in ("speed_kmh", "fz_n", "pressure_bar"):
            lo, hi = getattr(self, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo <= hi):
                raise InputError(f"{name} must be a range 0 < lo <= hi, got ({lo}, {hi})")


SPREAD_TRAINING: dict[str, Any] = dict(
    speed_kmh=(20.0, 140.0), fz_n=(2500.0, 7000.0), pressure_bar=(1.8, 3.0),
    tires=TRAIN_SIZES, noise_mg=(5.0, 10.0))
"""The real-world spread (``python -m train.classifier --spread``): six sizes of
:data:`tirenet.sensing.tire_family.TRAIN_SIZES`, 20-140 km/h, 2.5-7 kN, 1.8-3.0 bar, and the
sensor's noise density drawn per run from 5 mg/sqrt(Hz) (the rig's own) to twice that
(ours: a part of the same class with a poorer noise figure, or a noisier installation).
Held out of it (``tirenet bench classifier --spread``): sizes 225/45R17 and 185/60R14,
140-160 km/h, 1.6-1.8 and 3.0-3.2 bar."""


def _draw_slip(rng: np.random.Generator, high: bool) -> tuple[float, float]:
    if not high:
        return float(rng.uniform(-0.03, 0.03)), math.radians(rng.uniform(-1.0, 1.0))
    if rng.random() < 0.5:
        return float(rng.choice([-1, 1]) * rng.uniform(0.05, 0.15)), math.radians(rng.uniform(-1, 1))
    return float(rng.uniform(-0.03, 0.03)), math.radians(rng.choice([-1, 1]) * rng.uniform(3, 6))


def simulate_runs(spec: DatasetSpec, progress: Callable[[Iterable], Iterable] | None = None
                  ) -> tuple[list[RigRun], dict]:
    """Simulate the runs of ``spec``; returns ``(runs, truths)`` (truths for scoring only).

    With ``spec.tires`` and ``spec.noise_mg`` empty the random stream is the one of the
    specs before them (same runs); otherwise each run also draws its size and then its
    noise density after its other conditions.
    """
    rng = np.random.default_rng(spec.seed)
    jobs = [(c, k) for c in spec.classes for k in range(spec.runs_per_class)]
    runs, truths = [], {}
    for c, k in (progress(jobs) if progress else jobs):
        high = rng.random() < spec.high_slip_fraction
        sr, sa = _draw_slip(rng, high)
        speed, fz, p = (rng.uniform(*spec.speed_kmh) / 3.6, rng.uniform(*spec.fz_n),
                        rng.uniform(*spec.pressure_bar) * 1e5)
        tire = family_tire(spec.tires[int(rng.integers(len(spec.tires)))]) if spec.tires else TIRES[spec.tire]
        noise = None if spec.noise_mg is None else float(rng.uniform(*spec.noise_mg))
        cond = RunConditions(c, speed, fz_n=fz, pressure_pa=p, slip_ratio=sr, slip_angle_rad=sa,
                             tire=tire, noise_density_mg=noise)
        run, truth = simulate_run(cond, rng, n_rev=spec.n_rev)
        run.run_id = f"{c}_{k:04d}"
        runs.append(run)
        truths[run.run_id] = truth
    return runs, truths


def simulate_rig_file(spec: DatasetSpec, path: str | Path,
                      progress: Callable[[Iterable], Iterable] | None = None) -> Path:
    """Simulate ``spec`` and write it (with the truth group) to an HDF5 rig file."""
    runs, truths = simulate_runs(spec, progress)
    out = write_rig(path, runs, truths=truths)
    import h5py

    with h5py.File(out, "a") as f:
        f.attrs["dataset_spec"] = _spec_json(spec)
    return out


def _spec_json(spec: DatasetSpec) -> str:
    import json

    return json.dumps(asdict(spec))


@dataclass
class RevolutionDataset:
    """Accepted revolutions of a set of runs.

    Attributes
    ----------
    spectrogram : ndarray, shape (n, 32, 16), float32
        log10 power of the pre-trailing region of the circumferential signal, as set by
        ``features`` (default: raw signal, road-wavenumber axis,
        :func:`~tirenet.sensing.dsp.distance_spectrogram`; the raw signal keeps the
        contact-edge content: on the bench the residual extrapolated worse to low speed).
    levels : dict of ndarray, each (n,)
        Band levels and ratios (the fuzzy classifier's inputs).
    conditions : ndarray, shape (n, 5), float32
        :data:`CONDITION_NAMES`.
    meta : dict of ndarray, each (n,)
        ``speed_mps``, ``fz_n``, ``pressure_pa``, ``slip_ratio``, ``slip_angle_rad`` (run
        metadata) and ``centripetal_mps2`` (measured per revolution by the signal chain).
    labels : ndarray of str, shape (n,)
    run_ids : ndarray of str, shape (n,)
    tire_ids : ndarray of str, shape (n,)
    rejected : Counter
        Rejected revolutions by reason, over all runs.
    features : FeatureSettings
        How the spectrograms were made (a CNN checks it against its card).
    """

    spectrogram: np.ndarray
    levels: dict
    conditions: np.ndarray
    meta: dict
    labels: np.ndarray
    run_ids: np.ndarray
    tire_ids: np.ndarray
    rejected: Counter = field(default_factory=Counter)
    features: FeatureSettings = field(default_factory=FeatureSettings)

    def __len__(self) -> int:
        return int(self.labels.size)

    def subset(self, mask: np.ndarray) -> "RevolutionDataset":
        """Rows where ``mask`` is True."""
        return RevolutionDataset(
            self.spectrogram[mask], {k: v[mask] for k, v in self.levels.items()},
            self.conditions[mask], {k: v[mask] for k, v in self.meta.items()},
            self.labels[mask], self.run_ids[mask], self.tire_ids[mask], Counter(self.rejected),
            self.features,
        )

    def cnn_inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """The CNN's ``(spectrogram, side)`` inputs (see :func:`cnn_inputs`)."""
        return cnn_inputs(self.spectrogram, self.meta["centripetal_mps2"], self.meta["slip_ratio"],
                          self.meta["slip_angle_rad"], self.levels, settings=self.features)

    def fuzzy_table(self) -> dict:
        """The column table the fuzzy classifier takes (levels + conditions)."""
        return {**self.levels, **self.meta}

    def operating_ranges(self, mask: np.ndarray | None = None) -> dict:
        """The operating conditions these revolutions (or those where ``mask``) span.

        Returns ``{"speed_kmh": [lo, hi], "fz_n": [lo, hi], "pressure_bar": [lo, hi],
        "tires": [...]}`` (JSON-ready); the training entry point writes it on the
        checkpoint's card so that ``tirenet bench classifier`` can tell which of its sets
        are really held out.
        """
        sel = np.ones(len(self), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if not sel.any():
            raise InputError("no revolutions: no operating ranges")
        out: dict[str, Any] = {}
        for key, col, scale in (("speed_kmh", "speed_mps", 3.6), ("fz_n", "fz_n", 1.0),
                                ("pressure_bar", "pressure_pa", 1e-5)):
            v = self.meta[col][sel] * scale
            out[key] = [round(float(v.min()), 3), round(float(v.max()), 3)]
        out["tires"] = sorted({str(t) for t in self.tire_ids[sel]})
        return out

    def low_slip(self, slip_ratio_max: float = 0.03, slip_angle_max_deg: float = 1.0) -> np.ndarray:
        """Mask of low-slip revolutions (|slip ratio| < 3 %, |slip angle| < 1 deg by default)."""
        return (np.abs(self.meta["slip_ratio"]) < slip_ratio_max) & (
            np.abs(np.degrees(self.meta["slip_angle_rad"])) < slip_angle_max_deg)


def add_sensor_noise(runs: Sequence[RigRun], density_mg, rng: np.random.Generator, *,
                     suffix: str = "") -> list[RigRun]:
    """Copies of ``runs`` with extra white sensor noise on both channels.

    Parameters
    ----------
    runs : sequence of RigRun
    density_mg : float or array_like, shape (len(runs),)
        Noise density [mg/sqrt(Hz)] (1 mg = 1e-3 ``tirenet.constants.G_UNIT_MPS2``), one for all runs or one per run;
        white up to the Nyquist frequency, so its rms is ``density * sqrt(fs / 2)``. Added
        on top of what the recording holds (the simulator's own sensor noise is
        :data:`tirenet.sensing.rig.NOISE_DENSITY`).
    rng : numpy.random.Generator
    suffix : str
        Appended to each copy's ``run_id`` (keeps augmented copies apart from their source).

    Returns
    -------
    list of RigRun
        Runs with a density of 0 are returned unchanged (same object, or renamed copy).
    """
    dens = np.broadcast_to(np.asarray(density_mg, dtype=float), (len(runs),))
    if not np.all(np.isfinite(dens) & (dens >= 0)):
        raise InputError("noise densities must be finite and >= 0 mg/sqrt(Hz)")
    out = []
    for r, d in zip(runs, dens):
        new: dict[str, Any] = {"run_id": r.run_id + suffix} if suffix else {}
        if d > 0:
            rms = d * 1e-3 * G_UNIT_MPS2 * np.sqrt(r.fs_hz / 2)
            new["radial"] = (r.radial + rms * rng.standard_normal(r.radial.size)).astype(np.float32)
            new["circumferential"] = (r.circumferential + rms * rng.standard_normal(r.radial.size)
                                      ).astype(np.float32)
        out.append(replace(r, **new) if new else r)
    return out


def revolutions_from_runs(runs: Sequence[RigRun], classes: Sequence[str] | None = None,
                          progress: Callable[[Iterable], Iterable] | None = None, *,
                          features: FeatureSettings | None = None) -> RevolutionDataset:
    """Signal processing of each run -> one row per accepted revolution.

    ``features`` (default :class:`FeatureSettings`()) sets the spectrogram; the run's
    speed (``meta.speed_mps``, the car's measurement) converts wheel angle to road
    distance for the distance domain.  Raises ValueError for labels outside ``classes``
    or when no revolution is accepted.
    """
    features = FeatureSettings() if features is None else features
    if classes is not None:
        unknown = sorted({r.meta.surface for r in runs} - set(classes))
        if unknown:
            raise InputError(f"runs with labels outside the class list {list(classes)}: {unknown}")
    specs, conds, labels, rids, tids = [], [], [], [], []
    levels: dict[str, list] = {}
    meta: dict[str, list] = {k: [] for k in ("speed_mps", "fz_n", "pressure_pa", "slip_ratio",
                                                "slip_angle_rad", "centripetal_mps2")}
    rejected: Counter = Counter()
    for run in (progress(runs) if progress else runs):
        m = run.meta
        res = process_run(run.radial, run.circumferential, run.fs_hz, speed_mps=m.speed_mps,
                          **features.process_kwargs())
        rejected.update(res.rejected)
        n = res.n_accepted
        if n == 0:
            continue
        # features.process_kwargs() asks for the spectrogram: not None
        specs.append(cast(np.ndarray, res.spectrogram).astype(np.float32))
        for k, v in res.levels.items():
            levels.setdefault(k, []).append(np.asarray(v, dtype=float))
        for k in meta:
            if k == "centripetal_mps2":  # measured by the signal processing, per revolution
                meta[k].append(np.asarray(res.centripetal_mps2, dtype=float))
            else:
                meta[k].append(np.full(n, float(getattr(m, k))))
        conds.append(np.repeat(condition_vector(m.speed_mps, m.fz_n, m.pressure_pa, m.slip_ratio,
                                                m.slip_angle_rad)[None, :], n, axis=0))
        labels += [m.surface] * n
        rids += [run.run_id] * n
        tids += [m.tire_id] * n
    if not specs:
        raise InputError("no accepted revolution in these runs (see the rejection counts: "
                         f"{dict(rejected)})")
    return RevolutionDataset(
        np.concatenate(specs), {k: np.concatenate(v) for k, v in levels.items()},
        np.concatenate(conds).astype(np.float32), {k: np.concatenate(v) for k, v in meta.items()},
        np.asarray(labels, dtype=object), np.asarray(rids, dtype=object),
        np.asarray(tids, dtype=object), rejected, features,
    )


def load_revolutions(path: str | Path, classes: Sequence[str] | None = None,
                     progress: Callable[[Iterable], Iterable] | None = None, *,
                     features: FeatureSettings | None = None) -> RevolutionDataset:
    """Read a rig file (validated) and process every run (see :func:`revolutions_from_runs`)."""
    return revolutions_from_runs(read_rig(path), classes, progress, features=features)
