"""The random drive-cycle generator: its distributions and limits."""

import numpy as np
import pytest

from tirenet.bench.cycles import (BRAKE_RAMP_S, CORNER_RAMP_S, RANGES, CycleEvent, cycle_for_seed,
                                  random_cycle)
from tirenet.classify.dataset import DEFAULT_CLASSES
from tirenet.errors import InputError
from tirenet.sensing.rig import TIRES
from tirenet.tire.surfaces import get_surface

N = 400


@pytest.fixture(scope="module")
def cycles():
    rng = np.random.default_rng(12)
    return [random_cycle(rng) for _ in range(N)]


def test_ranges_of_every_draw(cycles):
    for c in cycles:
        assert RANGES["n_segments"][0] <= len(c.segments) <= RANGES["n_segments"][1]
        assert c.rig_tire in TIRES
        for k, s in enumerate(c.segments):
            assert s.surface in DEFAULT_CLASSES
            if k:
                assert s.surface != c.segments[k - 1].surface     # a boundary is a change
            assert 8.0 <= s.duration_s <= 30.0
            assert 40.0 <= s.speed_kmh <= 120.0
            assert 0.85 <= s.mu_factor <= 1.15
            assert len(s.events) >= 1
            prev_end = 0.0
            for ev in s.events:
                assert ev.kind in ("brake", "corner")
                assert 0.30 <= ev.peak_utilization <= 0.95
                assert ev.start_s >= prev_end + 1.0                # events never overlap
                assert ev.end_s <= s.duration_s - 1.0 + 1e-9       # inside the segment
                prev_end = ev.end_s
                if ev.kind == "brake":   # the car keeps rolling: <= 35 % of its speed
                    assert ev.ramp_s == BRAKE_RAMP_S
                    mu = get_surface(s.surface).mu_peak * s.mu_factor
                    loss = ev.peak_utilization * mu * 9.81 * (ev.hold_s + ev.ramp_s)
                    assert loss <= 0.35 * s.speed_kmh / 3.6 + 1e-9 or ev.hold_s == pytest.approx(0.1)
                else:
                    assert ev.ramp_s == CORNER_RAMP_S


def _uniform_ok(x, lo, hi):
    """Mean and quartiles of a uniform draw on [lo, hi], within 4 standard errors."""
    x = np.asarray(x)
    n = x.size
    w = hi - lo
    assert abs(x.mean() - (lo + hi) / 2) < 4 * w / np.sqrt(12 * n)
    for q in (0.25, 0.5, 0.75):
        assert abs(np.quantile(x, q) - (lo + q * w)) < 4 * w * np.sqrt(q * (1 - q) / n)


def test_distributions_are_the_issue_ranges(cycles):
    segs = [s for c in cycles for s in c.segments]
    _uniform_ok([s.duration_s for s in segs], 8.0, 30.0)
    _uniform_ok([s.speed_kmh for s in segs], 40.0, 120.0)
    _uniform_ok([s.mu_factor for s in segs], 0.85, 1.15)
    evs = [e for s in segs for e in s.events]
    _uniform_ok([e.peak_utilization for e in evs], 0.30, 0.95)
    n = np.array([len(c.segments) for c in cycles])
    assert set(n) == {5, 6, 7, 8}
    assert all(abs(np.mean(n == k) - 0.25) < 0.08 for k in (5, 6, 7, 8))
    # every surface (packed snow, ice and wet among them) is drawn, each about equally often
    share = {name: np.mean([s.surface == name for s in segs]) for name in DEFAULT_CLASSES}
    assert all(abs(v - 1 / 7) < 0.035 for v in share.values()), share
    for name in ("packed_snow", "ice", "wet_asphalt"):
        assert share[name] > 0.1
    kinds = np.array([e.kind == "brake" for e in evs])
    assert 0.45 < kinds.mean() < 0.55
    tires = np.array([c.rig_tire for c in cycles])
    assert all(0.4 < np.mean(tires == k) < 0.6 for k in TIRES)     # both rig tires


def test_seeded_cycles_are_reproducible_and_independent_of_the_plant_stream():
    a, b = cycle_for_seed(1000), cycle_for_seed(1000)
    assert a == b and a != cycle_for_seed(1001)
    assert a.label == "random cycle, seed 1000"
    assert a.starts_s[-1] == pytest.approx(a.duration_s)


def test_event_shape():
    ev = CycleEvent("corner", 2.0, 1.6, 1.0, 0.8)
    assert ev.end_s == pytest.approx(6.2)
    assert ev.level(1.0) == 0.0 and ev.level(2.8) == pytest.approx(0.5)
    assert ev.level(4.0) == 1.0 and ev.level(5.4) == pytest.approx(0.5) and ev.level(7.0) == 0.0


@pytest.mark.parametrize("kwargs, match", [
    (dict(surfaces=("ice",)), "two surfaces"),
    (dict(surfaces=("ice", "lava")), "unknown surface"),
    (dict(rig_tires=("175/65R14",)), "unknown rig tire"),
    (dict(segment_s=(5.0, 10.0)), "segment_s"),
    (dict(n_segments=(3, 2)), "n_segments"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(InputError, match=match):
        random_cycle(np.random.default_rng(0), **kwargs)
