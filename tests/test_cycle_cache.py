"""The fusion bench's simulation cache (``--cache``): no pickle, validated, keyed on the code."""

import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from tirenet.bench.cycles import CycleEvent, CycleSegment, DriveCycle


def _cycle():
    return DriveCycle((
        CycleSegment("regular_asphalt", 2.0, 70.0, 1.0, (CycleEvent("corner", 0.5, 0.5, 0.8, 0.8),)),
        CycleSegment("packed_snow", 2.0, 60.0, 1.0, ()),
    ), "255/55R19", "cache test cycle")


def _fake_sim(calls):
    """A stand-in for simulate_cycle (the real one takes a minute): same fields, counted."""
    from tirenet.truth import Truth
    from tirenet.vehicle.plants import NOMINAL_PLANT

    def sim(checkpoint, cyc, p, seed):
        calls.append(seed)
        rng = np.random.default_rng(seed)
        n, m = 400, 30
        meas = {"t": np.arange(n) / 100.0, "classes": ("regular_asphalt", "packed_snow"),
                "rev_t": np.sort(rng.uniform(0, 4, m)), "rev_p": rng.dirichlet([1, 1], m),
                **{k: rng.normal(size=n) for k in ("sr", "sa", "fx", "fy", "fz", "v")}}
        seg = (np.arange(n) >= 200).astype(np.int64)
        truth = Truth("fusion cycle bench", mu_true=rng.uniform(0.2, 1, n),
                      mu_true_segments=np.array([1.0, 0.3]), utilization=rng.uniform(0, 1, n),
                      segment=seg, events=[[(0.5, 1.0, "corner")], []], cycle=cyc,
                      plant=p if p is not None else NOMINAL_PLANT,
                      **{k + "_true": rng.normal(size=n) for k in ("sr", "sa", "fx", "fy", "fz", "v")})
        return meas, truth
    return sim


@pytest.fixture
def setup(tmp_path, monkeypatch):
    import tirenet.bench.fusion_cycles as fc

    calls: list[int] = []
    monkeypatch.setattr(fc, "simulate_cycle", _fake_sim(calls))
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "card.json").write_text(json.dumps({"card_sha256": "a" * 64}))
    return fc, calls, ckpt, tmp_path / "cache"


def test_round_trip_serves_the_same_simulation(setup):
    from tirenet.truth import scoring

    fc, calls, ckpt, cache = setup
    cyc = _cycle()
    m1, t1 = fc._simulate_cached(ckpt, cyc, None, 7, cache)
    m2, t2 = fc._simulate_cached(ckpt, cyc, None, 7, cache)
    assert calls == [7]                          # the second came from the cache
    assert sorted(p.suffix for p in cache.iterdir()) == [".json", ".npz"]
    assert m2["classes"] == m1["classes"]
    for k in ("t", "rev_t", "rev_p", "sr", "sa", "fx", "fy", "fz", "v"):
        np.testing.assert_array_equal(m2[k], m1[k])
    with scoring():
        assert sorted(t2.fields()) == sorted(t1.fields())
        for k in t1.fields():
            a, b = getattr(t1, k), getattr(t2, k)
            if isinstance(a, np.ndarray):
                np.testing.assert_array_equal(a, b)
                assert a.dtype == b.dtype
            else:
                assert a == b, k


def test_changed_key_resimulates(setup, monkeypatch):
    from tirenet.bench import cycle_cache as cc

    fc, calls, ckpt, cache = setup
    cyc = _cycle()
    fc._simulate_cached(ckpt, cyc, None, 7, cache)
    fc._simulate_cached(ckpt, cyc, None, 8, cache)                      # another seed
    assert calls == [7, 8]
    (ckpt / "card.json").write_text(json.dumps({"card_sha256": "b" * 64}))   # another checkpoint
    fc._simulate_cached(ckpt, cyc, None, 7, cache)
    assert calls == [7, 8, 7]
    monkeypatch.setattr(cc, "_package_hash", lambda: "changed code")    # a code change
    fc._simulate_cached(ckpt, cyc, None, 7, cache)
    assert calls == [7, 8, 7, 7]
    fc._simulate_cached(ckpt, cyc, None, 7, cache)
    assert calls == [7, 8, 7, 7]


def test_code_hash_follows_the_package_files(tmp_path):
    from tirenet.bench import cycle_cache as cc

    f = tmp_path / "x.tir"
    f.write_text("a")
    h1 = cc.code_hash((f,))
    f.write_text("b")
    assert cc.code_hash((f,)) != h1 and len(h1) == 64


def _entry(cache):
    (j,) = cache.glob("*.json")
    (n,) = cache.glob("*.npz")
    return j, n


@pytest.mark.parametrize("tamper", ["json_garbage", "json_key", "json_field", "npz_garbage",
                                    "npz_object", "npz_shape", "npz_dtype", "npz_missing", "no_npz"])
def test_malformed_entry_is_a_clear_error(setup, tamper):
    from tirenet.bench.cycle_cache import CycleCacheError
    from tirenet.errors import FileFormatError

    fc, calls, ckpt, cache = setup
    cyc = _cycle()
    fc._simulate_cached(ckpt, cyc, None, 7, cache)
    j, n = _entry(cache)
    meta = json.loads(j.read_text())

    def rewrite_npz(**arrays):
        with np.load(n) as z:
            d = {k: z[k] for k in z.files}
        d.update(arrays)
        for k in [k for k, v in d.items() if v is None]:
            del d[k]
        with open(n, "wb") as fh:
            np.savez(fh, **d)
        meta["npz_sha256"] = __import__("hashlib").sha256(n.read_bytes()).hexdigest()
        j.write_text(json.dumps(meta))     # the hash re-recorded: the schema check must catch it

    if tamper == "json_garbage":
        j.write_text("{not json")
    elif tamper == "json_key":
        meta["key"]["seed"] = 8
        j.write_text(json.dumps(meta))
    elif tamper == "json_field":
        meta["extra"] = 1
        j.write_text(json.dumps(meta))
    elif tamper == "npz_garbage":
        n.write_bytes(b"PK\x03\x04 not a zip")
    elif tamper == "npz_object":
        rewrite_npz(meas__sa=np.array([{"a": 1}] * 400, dtype=object))
    elif tamper == "npz_shape":
        rewrite_npz(meas__sa=np.zeros(399))
    elif tamper == "npz_dtype":
        rewrite_npz(truth__segment=np.zeros(400))
    elif tamper == "npz_missing":
        rewrite_npz(meas__fy=None)
    elif tamper == "no_npz":
        n.unlink()
    with pytest.raises(CycleCacheError) as ei:
        fc._simulate_cached(ckpt, cyc, None, 7, cache)
    assert isinstance(ei.value, FileFormatError)
    assert str(j.with_suffix("")) in str(ei.value)      # names the entry
    assert calls == [7]


def test_tampered_npz_content_fails_its_recorded_hash(setup):
    from tirenet.bench.cycle_cache import CycleCacheError

    fc, calls, ckpt, cache = setup
    fc._simulate_cached(ckpt, _cycle(), None, 7, cache)
    _, n = _entry(cache)
    with np.load(n) as z:
        d = {k: z[k] for k in z.files}
    d["meas__sa"] = d["meas__sa"] + 1.0         # plausible values, same schema
    with open(n, "wb") as fh:
        np.savez(fh, **d)
    with pytest.raises(CycleCacheError, match="npz_sha256"):
        fc._simulate_cached(ckpt, _cycle(), None, 7, cache)


class _Boom:
    """Unpickling this writes a marker file and raises."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (_explode, (self.marker,))


def _explode(marker):
    Path(marker).write_text("unpickled")
    raise RuntimeError("a cache file was unpickled")


def test_old_pickle_files_are_never_loaded(setup, tmp_path):
    fc, calls, ckpt, cache = setup
    cache.mkdir()
    marker = tmp_path / "unpickled.txt"
    blob = pickle.dumps(_Boom(marker))
    with pytest.raises(RuntimeError):       # the bait works when loaded
        pickle.loads(blob)
    marker.unlink()
    for name in ("cycle_7_nominal.pkl", "cycle_7_plant.pkl"):
        (cache / name).write_bytes(blob)
    fc._simulate_cached(ckpt, _cycle(), None, 7, cache)
    fc._simulate_cached(ckpt, _cycle(), None, 7, cache)
    assert not marker.exists() and calls == [7]
    # a pickle renamed to the entry's .npz is refused, not unpickled
    _, n = _entry(cache)
    n.write_bytes(blob)
    j, _ = _entry(cache)
    meta = json.loads(j.read_text())
    meta["npz_sha256"] = __import__("hashlib").sha256(blob).hexdigest()
    j.write_text(json.dumps(meta))
    from tirenet.bench.cycle_cache import CycleCacheError
    with pytest.raises(CycleCacheError):
        fc._simulate_cached(ckpt, _cycle(), None, 7, cache)
    assert not marker.exists()


def test_no_pickle_in_the_cache_code():
    import tirenet.bench.cycle_cache as cc
    import tirenet.bench.fusion_cycles as fc

    for mod in (cc, fc):
        src = Path(mod.__file__).read_text()
        assert "import pickle" not in src and "allow_pickle=True" not in src
