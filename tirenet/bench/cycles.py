"""Randomised drive cycles for the fusion bench.

:func:`random_cycle` draws a route the estimators were not tuned on; :func:`cycle_for_seed`
is the cycle of one seed (its own random stream, independent of the seed's plant draw and
of its sensor noise). A cycle is part of the simulated world: it holds the truth (each
segment's friction factor), so it is handed to the simulator and the scoring, never to an
estimator.

The draw (every quantity uniform in its range unless said otherwise; the ranges are the
project's specification, "spec" and "ours", with the reason in the note):

=============================  ===========================  ================================
quantity                       range                        note
=============================  ===========================  ================================
segments                       5-8                          spec: several surface changes
                                                            per cycle
surface of a segment           the given surfaces           equal chances; never the same as
                               (default: the shipped        the segment before (a boundary
                               classifier's seven classes,  between two stretches of one
                               wet asphalt, packed snow     surface is no surface change);
                               and ice among them)          ours
segment length                 8-30 s                       spec: long enough for one event
                                                            with its margins (below)
set speed of a segment         40-120 km/h                  spec: town to motorway
true friction of a segment     catalogue value x [0.85,     spec: the plant tire on the
                               1.15]                        catalogue's scale, times the
                                                            factor (so the class-to-friction
                                                            map is a prior, not the answer)
events per segment             1 or more                    as many as fit (below)
event kind                     braking or cornering         equal chances (ours)
event peak utilisation         30-95 % of the segment's     spec: gentle to near the limit;
                               true friction                the driver's target, the
                                                            front-left tire's achieved
                                                            utilisation is measured
rig (accelerometer) tire       the rig's tires              :data:`tirenet.sensing.rig.TIRES`
                                                            (205/55R16, 255/55R19)
=============================  ===========================  ================================

Event timing (ours, chosen so that the cycle's driver neither spins the car nor stops it):
the first event starts 1.5-3 s into the segment (free rolling first, so that the classifier
hears the surface), each later one 1.5-6 s after the previous one ends, and every event ends
at least 1 s before the segment does; an event that does not fit is not drawn, and the
first always fits (the shortest segment, 8 s, holds the longest event, 4.6 s, with its
margins). A **cornering** event ramps the lateral-acceleration target up in 1.6 s, holds it
0.4-1.4 s and ramps down in 1.6 s (the 1.6 s ramp of the earlier fixed cycle, whose driver
spun the car with shorter ramps, BENCHMARKS.md, "Integrated friction estimate over a drive
cycle"). A **braking** event ramps the deceleration target up in 0.3 s, holds it
and releases it in 0.3 s; the hold is 0.3-1.2 s, cut so that the event takes at most 35 %
of the set speed (``u*mu*g*(hold + 0.3) <= 0.35*v``): the car keeps rolling.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np

from tirenet.classify.dataset import DEFAULT_CLASSES
from tirenet.errors import InputError
from tirenet.sensing.rig import TIRES
from tirenet.tire.surfaces import get_surface
from tirenet.vehicle.longitudinal import G_MPS2 as _G

__all__ = ["CycleEvent", "CycleSegment", "DriveCycle", "random_cycle", "cycle_for_seed",
           "CYCLE_STREAM", "RANGES", "CORNER_RAMP_S", "BRAKE_RAMP_S"]

CYCLE_STREAM = 0xC1C1
"""Second entry of ``numpy.random.default_rng([seed, CYCLE_STREAM])``: the cycle draw of a
seed, independent of its plant (``PLANT_STREAM``) and sensor-noise (``default_rng(seed)``)
streams."""

RANGES: dict[str, tuple[float, float]] = {
    "n_segments": (5, 8),
    "segment_s": (8.0, 30.0),
    "speed_kmh": (40.0, 120.0),
    "mu_factor": (0.85, 1.15),
    "peak_utilization": (0.30, 0.95),
}
"""The draw's ranges (the project's specification, see the module docstring)."""

CORNER_RAMP_S = 1.6
"""Ramp of a cornering event's lateral-acceleration target [s] (ours, module docstring)."""
BRAKE_RAMP_S = 0.3
"""Ramp of a braking event's deceleration target [s] (ours)."""
_CORNER_HOLD_S = (0.4, 1.4)
_BRAKE_HOLD_S = (0.3, 1.2)
_FIRST_START_S = (1.5, 3.0)
_GAP_S = (1.5, 6.0)
_END_MARGIN_S = 1.0
_BRAKE_MAX_SPEED_LOSS = 0.35


@dataclass(frozen=True)
class CycleEvent:
    """One braking or cornering event of a segment.

    Attributes
    ----------
    kind : {"brake", "corner"}
    start_s : float
        Start, from the segment's start [s].
    ramp_s, hold_s : float
        Ramp (up and down alike) and hold of the target [s].
    peak_utilization : float
        The driver's target, a fraction of the segment's true friction [-]: deceleration
        ``u*mu*g`` (braking, all four wheels) or lateral acceleration ``u*mu*g``
        (cornering, a right-hand bend: the front-left wheel is the outer one).
    """

    kind: str
    start_s: float
    ramp_s: float
    hold_s: float
    peak_utilization: float

    @property
    def end_s(self) -> float:
        """End, from the segment's start [s]."""
        return self.start_s + 2.0 * self.ramp_s + self.hold_s

    def level(self, tau_s: float) -> float:
        """Target shape at ``tau_s`` from the segment's start: trapezoid 0 -> 1 -> 0 [-]."""
        up = (tau_s - self.start_s) / self.ramp_s
        down = (self.end_s - tau_s) / self.ramp_s
        return float(min(max(min(up, down), 0.0), 1.0))


@dataclass(frozen=True)
class CycleSegment:
    """One segment of a route.

    Attributes
    ----------
    surface : str
        Catalogue surface (what the classifier should hear; the rig's texture).
    duration_s : float
        [s].
    speed_kmh : float
        Set speed [km/h].
    mu_factor : float
        True friction over the catalogue's: the plant tire is scaled by
        ``mu_factor * mf_mu_scale`` on this segment [-]. Truth.
    events : tuple of CycleEvent
    """

    surface: str
    duration_s: float
    speed_kmh: float
    mu_factor: float
    events: tuple[CycleEvent, ...]


@dataclass(frozen=True)
class DriveCycle:
    """A route (the simulated world's; holds the truth).

    Attributes
    ----------
    segments : tuple of CycleSegment
    rig_tire : str
        Key of :data:`tirenet.sensing.rig.TIRES`: the tire the accelerometer is simulated in.
    label : str
    """

    segments: tuple[CycleSegment, ...]
    rig_tire: str = "205/55R16"
    label: str = "random cycle"

    @property
    def duration_s(self) -> float:
        """Total length [s]."""
        return float(sum(s.duration_s for s in self.segments))

    @property
    def starts_s(self) -> np.ndarray:
        """Start of each segment and the end of the last [s], shape (n + 1,)."""
        return np.concatenate([[0.0], np.cumsum([s.duration_s for s in self.segments])])

    @property
    def route(self) -> tuple[str, ...]:
        """Surfaces of the segments."""
        return tuple(s.surface for s in self.segments)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"label": self.label, "rig_tire": self.rig_tire, "duration_s": self.duration_s,
                "segments": [asdict(s) for s in self.segments]}


def _events(rng: np.random.Generator, duration_s: float, speed_mps: float, mu: float,
            util_range: tuple[float, float]) -> tuple[CycleEvent, ...]:
    out: list[CycleEvent] = []
    t = float(rng.uniform(*_FIRST_START_S))
    while True:
        kind = "brake" if rng.uniform() < 0.5 else "corner"
        u = float(rng.uniform(*util_range))
        if kind == "corner":
            ramp, hold = CORNER_RAMP_S, float(rng.uniform(*_CORNER_HOLD_S))
        else:
            ramp = BRAKE_RAMP_S
            hold_max = _BRAKE_MAX_SPEED_LOSS * speed_mps / (u * mu * _G) - ramp
            hold = float(min(rng.uniform(*_BRAKE_HOLD_S), max(hold_max, 0.1)))
        ev = CycleEvent(kind, t, ramp, hold, u)
        if ev.end_s > duration_s - _END_MARGIN_S:
            if not out:     # cannot happen with the default ranges (module docstring)
                raise InputError(f"a {duration_s:g} s segment cannot hold an event")
            break
        out.append(ev)
        t = ev.end_s + float(rng.uniform(*_GAP_S))
    return tuple(out)


def random_cycle(rng: np.random.Generator, *, surfaces: Sequence[str] = DEFAULT_CLASSES,
                 rig_tires: Sequence[str] = tuple(TIRES),
                 n_segments: tuple[int, int] = (5, 8), segment_s: tuple[float, float] = (8.0, 30.0),
                 speed_kmh: tuple[float, float] = (40.0, 120.0),
                 mu_factor: tuple[float, float] = (0.85, 1.15),
                 peak_utilization: tuple[float, float] = (0.30, 0.95),
                 label: str = "random cycle") -> DriveCycle:
    """Draw a drive cycle (see the module docstring for the draw).

    Parameters
    ----------
    rng : numpy.random.Generator
    surfaces : sequence of str
        Catalogue surfaces a segment may have (at least two; default the shipped
        classifier's classes).
    rig_tires : sequence of str
        Keys of :data:`tirenet.sensing.rig.TIRES` the accelerometer tire is drawn from.
    n_segments : (int, int)
        Inclusive range of the number of segments.
    segment_s, speed_kmh, mu_factor, peak_utilization : (float, float)
        Ranges of the segment length [s], set speed [km/h], true friction over the
        catalogue's [-] and event peak utilisation [-] (defaults: :data:`RANGES`).
    label : str

    Returns
    -------
    DriveCycle
    """
    surfaces = tuple(surfaces)
    if len(surfaces) < 2:
        raise InputError(f"a random route needs at least two surfaces, got {surfaces}")
    for s in surfaces:
        try:
            get_surface(s)
        except KeyError as exc:
            raise InputError(str(exc.args[0])) from None
    for tk in rig_tires:
        if tk not in TIRES:
            raise InputError(f"unknown rig tire {tk!r}; known: {', '.join(TIRES)}")
    lo_n, hi_n = int(n_segments[0]), int(n_segments[1])
    if not 1 <= lo_n <= hi_n:
        raise InputError(f"n_segments must be (lo, hi) with 1 <= lo <= hi, got {n_segments}")
    for name, (lo, hi), bounds in (("segment_s", segment_s, (8.0, 3600.0)),
                                   ("speed_kmh", speed_kmh, (20.0, 200.0)),
                                   ("mu_factor", mu_factor, (0.1, 3.0)),
                                   ("peak_utilization", peak_utilization, (0.01, 1.0))):
        if not (math.isfinite(lo) and math.isfinite(hi) and bounds[0] <= lo <= hi <= bounds[1]):
            raise InputError(f"{name} must be (lo, hi) inside {bounds}, got {(lo, hi)}")
    rig_tire = rig_tires[int(rng.integers(len(rig_tires)))]
    n = int(rng.integers(lo_n, hi_n + 1))
    segs: list[CycleSegment] = []
    prev = None
    for _ in range(n):
        pool = [s for s in surfaces if s != prev]
        surf = pool[int(rng.integers(len(pool)))]
        dur = float(rng.uniform(*segment_s))
        v = float(rng.uniform(*speed_kmh))
        f = float(rng.uniform(*mu_factor))
        mu = get_surface(surf).mu_peak * f
        segs.append(CycleSegment(surf, dur, v, f, _events(rng, dur, v / 3.6, mu, peak_utilization)))
        prev = surf
    return DriveCycle(tuple(segs), rig_tire, label)


def cycle_for_seed(seed: int, **kwargs: Any) -> DriveCycle:
    """The cycle of a seed: :func:`random_cycle` on ``default_rng([seed, CYCLE_STREAM])``.

    Keyword arguments go to :func:`random_cycle`; the label names the seed.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    kwargs.setdefault("label", f"random cycle, seed {int(seed)}")
    return random_cycle(np.random.default_rng([int(seed), CYCLE_STREAM]), **kwargs)
