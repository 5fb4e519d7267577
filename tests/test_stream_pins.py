"""Pinned hashes of the observer bench's simulated streams and estimates.

A refactor that claims bit-identical behaviour re-checks these; a deliberate change
of the simulator or the estimator re-records them in its own commit, saying why. The hash covers
every array the bench returns (measurements, estimates, the truth used for scoring) exactly.
Raw float bytes: a different numpy, numba or CPU build may change them for reasons unrelated
to tirenet; re-record then, after checking the bench figures are unchanged.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from tirenet.bench import observers as obb
from tirenet.vehicle.plants import bench_plant


def _digest(obj) -> str:
    m = hashlib.sha256()

    def add(x):
        if isinstance(x, dict):
            for k in sorted(x):
                m.update(str(k).encode())
                add(x[k])
        elif isinstance(x, (list, tuple)):
            for v in x:
                add(v)
        elif isinstance(x, np.ndarray):
            m.update(np.ascontiguousarray(x).tobytes())
            m.update(str(x.dtype).encode())
        else:
            m.update(repr(x).encode())
    add(obj)
    return m.hexdigest()[:16]


def _run(man, surface, seed, population, **kw):
    plant = bench_plant("population", seed) if population else None
    r = obb.simulate(man, surface, seed=seed, plant=plant, **kw)
    d = {k: v for k, v in r.items() if k not in ("cost_s", "truth")}
    d["truth"] = {k: v for k, v in obb.truth_of(r).items() if isinstance(v, np.ndarray)}
    return _digest(d)


# recorded on main at e8ce9cf (after session 9's yaw-offset change, branch s9-esc)
PINS = {
    ("lane_change", "dry_asphalt", 3, True, ()): "62f265a2844e7e0e",
    ("sine_with_dwell", "packed_snow", 7, True, ()): "1d23b9701353aa85",
    ("abs_stop", "dry_asphalt", 2, False, (("faults", (("kind", "stuck"), ("channel", "wheel_FL"),
                                                     ("t0", 2.0), ("t1", 4.0))),)): "bac9259e0316c55d",
}


@pytest.mark.parametrize("key", list(PINS), ids=lambda k: f"{k[0]}-{k[1]}-{k[2]}")
def test_observer_stream_is_pinned(key):
    man, surface, seed, population, extra = key
    kw = {name: dict(val) for name, val in extra}
    assert _run(man, surface, seed, population, **kw) == PINS[key]
