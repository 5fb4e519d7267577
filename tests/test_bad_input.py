"""Bad input gets a clear error (tirenet's own exception types), never a traceback or a NaN.

Hypothesis draws bad values per entry point: rig files and their import (CSV, MDF,
channel mappings), checkpoints (card, ONNX model, normalisation, fuzzy rule base),
the fuzzy classifier, the DSP entry, the environments' configurations; and every CLI
subcommand is run in-process with bad arguments (exit 2, one ``tirenet: error:`` line,
no traceback). Each test fails if a third-party or implicit Python error escapes, or if
a NaN comes out without an error.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from _extras import require_train
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from tirenet.checkpoint import (CARD_HASH_KEY, CHECKPOINTS_DIR, DEFAULT_SURFACE_CNN, card_digest,
                                read_card as read_any_card, seal_card, sha256_file)
from tirenet.errors import (CheckpointError, ConfigError, FileFormatError, InputError,
                            RigFileUnreadable, RigFormatError, TirenetError, UnreadableFileError)
from tirenet.sensing.rigdata import (RigMeta, RigRun, import_csv, import_mdf, load_mapping,
                                     read_rig, read_truth, write_rig)

FAST = settings(max_examples=25, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
META = dict(surface="wet_asphalt", speed_mps=16.7, fz_n=4000.0, pressure_pa=2.3e5)
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])
H5_CHARS = st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00")
"""Characters an HDF5 (h5py) string attribute can hold: no surrogates (not UTF-8), no NUL."""
JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
                    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=4), c, max_size=3),
                    max_leaves=8)


def _run(rid="r0", n=512):
    rng = np.random.default_rng(0)
    return RigRun(rid, rng.normal(size=n).astype(np.float32) + 100, rng.normal(size=n).astype(np.float32),
                  25600.0, RigMeta(**META))


class _Bytes(bytes):
    def __repr__(self):   # keep hypothesis' failure reports short
        return f"<{len(self)} bytes of a valid rig file>"


@pytest.fixture(scope="module")
def rig_bytes(tmp_path_factory):
    p = tmp_path_factory.mktemp("rig") / "ok.h5"
    write_rig(p, [_run("r0"), _run("r1")], truths={"r0": {"a": 1.0}})
    return _Bytes(p.read_bytes())


# ---- the exception types ---------------------------------------------------------------
def test_exception_types_keep_the_builtin_bases():
    assert issubclass(RigFormatError, ValueError) and issubclass(CheckpointError, ValueError)
    assert issubclass(ConfigError, ValueError) and issubclass(InputError, ValueError)
    assert issubclass(RigFileUnreadable, OSError) and issubclass(RigFileUnreadable, RigFormatError)
    assert issubclass(UnreadableFileError, OSError) and issubclass(FileFormatError, TirenetError)
    import tirenet.checkpoint
    import tirenet.sensing.rigdata
    assert tirenet.sensing.rigdata.RigFormatError is RigFormatError   # one class, re-exported
    assert tirenet.checkpoint.CheckpointError is CheckpointError
    assert str(RigFileUnreadable("x.h5: broken")) == "x.h5: broken"


# ---- rig files ---------------------------------------------------------------------------
@FAST
@given(data=st.binary(max_size=600))
def test_garbage_bytes_are_rig_format_errors(tmp_path, data):
    p = tmp_path / "g.h5"
    p.write_bytes(data)
    with pytest.raises(RigFileUnreadable, match="g.h5"):
        read_rig(p)
    with pytest.raises(RigFileUnreadable, match="g.h5"):
        read_truth(p)


@FAST
@given(frac=st.floats(0.0, 0.999), flip=st.integers(0, 10**9))
@example(frac=0.0, flip=27834298)   # a flipped bit in a float attribute's type: h5py's ValueError
def test_truncated_or_bit_flipped_rig_files(tmp_path, rig_bytes, frac, flip):
    """A truncated file is refused naming the file; a flipped bit is refused or reads back
    (there is no checksum of the samples), never a raw h5py error."""
    p = tmp_path / "t.h5"
    p.write_bytes(rig_bytes[: int(frac * len(rig_bytes))])
    with pytest.raises(RigFormatError, match="t.h5"):
        read_rig(p)
    b = bytearray(rig_bytes)
    i = flip % len(b)
    b[i] ^= 1 << (flip % 8)
    p.write_bytes(bytes(b))
    try:
        runs = read_rig(p)
    except RigFormatError as exc:
        assert "t.h5" in str(exc)
    else:
        assert all(np.isfinite(r.radial).all() for r in runs)


def _edit(path, fn):
    with h5py.File(path, "a") as f:
        fn(f)


def _swap_for_group(f, name):
    del f[name]
    f.create_group(name)


STRUCTURE_EDITS = {
    "radial a group": lambda f: _swap_for_group(f, "runs/r0/radial"),
    "runs a dataset": lambda f: (f.__delitem__("runs"), f.create_dataset("runs", data=[1, 2])),
    "run a dataset": lambda f: (f["runs"].__delitem__("r0"), f["runs"].create_dataset("r0", data=[1.0])),
    "surface not UTF-8": lambda f: f["runs/r0"].attrs.__setitem__("surface", np.bytes_(b"\xff\xfe")),
    "tire_id not UTF-8": lambda f: f["runs/r0"].attrs.__setitem__("tire_id", np.bytes_(b"\xc3\x28")),
    "format not UTF-8": lambda f: f.attrs.__setitem__("format", np.bytes_(b"\xff")),
    "surface an array": lambda f: f["runs/r0"].attrs.__setitem__("surface", np.arange(3)),
    "fs_hz a string": lambda f: f["runs/r0"].attrs.__setitem__("fs_hz", "fast"),
    "truth a dataset": lambda f: (f.__delitem__("truth"), f.create_dataset("truth", data=[1])),
}


@pytest.mark.parametrize("what", sorted(STRUCTURE_EDITS))
def test_malformed_structure_is_refused(tmp_path, rig_bytes, what):
    p = tmp_path / "s.h5"
    p.write_bytes(rig_bytes)
    _edit(p, STRUCTURE_EDITS[what])
    if what.startswith("truth"):
        with pytest.raises(RigFormatError, match="s.h5"):
            read_truth(p)
    else:
        with pytest.raises(RigFormatError, match="s.h5"):
            read_rig(p)


@FAST
@given(ver=st.one_of(st.text(H5_CHARS, max_size=4), st.floats(allow_nan=True),
                     st.integers(-5, 5).filter(lambda v: v != 1),
                     st.lists(st.integers(0, 3), min_size=1, max_size=3), st.just(1.5), st.just(True)))
def test_bad_schema_version(tmp_path, rig_bytes, ver):
    p = tmp_path / "v.h5"
    p.write_bytes(rig_bytes)
    _edit(p, lambda f: f.attrs.__setitem__("schema_version", np.asarray(ver) if isinstance(ver, list) else ver))
    with pytest.raises(RigFormatError, match="schema_version"):
        read_rig(p)


@FAST
@given(text=st.text(H5_CHARS, max_size=30))
def test_truth_json_is_checked(tmp_path, rig_bytes, text):
    p = tmp_path / "j.h5"
    p.write_bytes(rig_bytes)
    _edit(p, lambda f: f["truth/r0"].attrs.__setitem__("json", text))
    try:
        ok = isinstance(json.loads(text), dict)
    except (ValueError, RecursionError):
        ok = False
    if ok:
        assert isinstance(read_truth(p)["r0"], dict)
    else:
        with pytest.raises(RigFormatError, match="truth"):
            read_truth(p)


@FAST
@given(rid=st.one_of(st.just(""), st.just("."), st.just(".."), st.text(max_size=5).map(lambda s: s + "/x"),
                     st.text(min_size=1, max_size=5).map(lambda s: " " + s), st.integers()))
def test_write_rig_refuses_bad_ids_before_writing(tmp_path, rid):
    p = tmp_path / "w.h5"
    with pytest.raises(RigFormatError):
        write_rig(p, [_run(rid)])
    assert not p.exists()


def test_write_rig_refuses_duplicates_before_writing(tmp_path):
    p = tmp_path / "d.h5"
    with pytest.raises(RigFormatError, match="twice"):
        write_rig(p, [_run("a"), _run("a")])
    assert not p.exists()
    write_rig(p, [_run("a")])
    before = p.read_bytes()
    with pytest.raises(RigFormatError, match="already in file"):
        write_rig(p, [_run("b"), _run("a")], mode="a")
    assert p.read_bytes() == before                      # nothing half-written
    assert [r.run_id for r in read_rig(p)] == ["a"]
    write_rig(p, [_run("a_b")], mode="a")   # a valid new id appends
    assert [r.run_id for r in read_rig(p)] == ["a", "a_b"]
    not_rig = tmp_path / "other.h5"
    with h5py.File(not_rig, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(RigFormatError, match="format"):
        write_rig(not_rig, [_run("c")], mode="a")   # never appended to a file of another kind


@pytest.mark.parametrize("truths", [{"r0": 5}, {"r0": "text"}, {"r0": {"x": np.arange(3)}},
                                    {"r0": {"x": object()}}, [("r0", {"a": 1.0})]],
                         ids=["int", "str", "array", "object", "not-a-mapping"])
def test_write_rig_refuses_bad_truths_before_writing(tmp_path, truths):
    p = tmp_path / "t.h5"
    with pytest.raises(RigFormatError, match="truth"):
        write_rig(p, [_run("r0")], truths=truths)
    assert not p.exists()
    write_rig(p, [_run("r0")])
    before = p.read_bytes()
    with pytest.raises(RigFormatError, match="truth"):
        write_rig(p, [_run("r1")], truths=truths, mode="a")
    assert p.read_bytes() == before


def test_write_rig_stores_numpy_scalar_truths_as_numbers(tmp_path):
    p = tmp_path / "n.h5"
    write_rig(p, [_run("r0")], truths={"r0": {"x": np.float32(1.5), "n": np.int64(3),
                                              "b": np.bool_(True), "f": 2.0}})
    assert read_truth(p) == {"r0": {"x": 1.5, "n": 3, "b": True, "f": 2.0}}


def test_internal_key_error_of_the_reader_is_not_file_damage(tmp_path, rig_bytes, monkeypatch):
    """Only h5py's errors mean a damaged file; a KeyError of tirenet's own code propagates."""
    import tirenet.sensing.rigdata as rd

    p = tmp_path / "k.h5"
    p.write_bytes(rig_bytes)

    def boom(*a, **k):
        raise KeyError("internal")

    monkeypatch.setattr(rd, "validate_run", boom)
    with pytest.raises(KeyError, match="internal") as exc:
        read_rig(p)
    assert not isinstance(exc.value, RigFormatError)
    monkeypatch.undo()
    monkeypatch.setattr(rd.json, "loads", boom)
    with pytest.raises(KeyError, match="internal") as exc:
        read_truth(p)
    assert not isinstance(exc.value, RigFormatError)


# ---- CSV / MDF import and mappings ----------------------------------------------------------
CELL = st.one_of(st.floats(allow_nan=False, allow_infinity=False, width=32).map(repr),
                 st.sampled_from(["", "abc", "1;2", "nan", " ", "1e999"]))


@FAST
@given(rows=st.lists(st.lists(CELL, min_size=0, max_size=4), min_size=0, max_size=6),
       sep=st.sampled_from([",", ";", "\t"]))
def test_csv_import_garbage_is_a_rig_format_error(tmp_path, rows, sep):
    p = tmp_path / "x.csv"
    p.write_text(sep.join(["t", "AccZ", "AccX"]) + "\n" + "\n".join(sep.join(r) for r in rows))
    try:
        run = import_csv(p, {"radial": "AccZ", "circumferential": "AccX", "fs_hz": 25600}, **META)
    except RigFormatError as exc:
        assert "x.csv" in str(exc)
    else:
        assert np.isfinite(run.radial).all() and len(run.radial) >= 16


def test_csv_header_only_and_not_utf8(tmp_path):
    p = tmp_path / "h.csv"
    p.write_text("t,AccZ,AccX\n")
    with pytest.raises(RigFormatError, match="no data rows"):
        import_csv(p, {"radial": "AccZ", "circumferential": "AccX", "fs_hz": 25600}, **META)
    p.write_bytes(b"t,AccZ,AccX\n\xff\xfe,1,2\n")
    with pytest.raises(RigFormatError, match="UTF-8"):
        import_csv(p, {"radial": "AccZ", "circumferential": "AccX", "fs_hz": 25600}, **META)


@FAST
@given(key=st.sampled_from(["scale", "fs_hz", "time", "radial"]), value=JSON)
def test_mapping_values_are_checked(tmp_path, key, value):
    m = {"radial": "AccZ", "circumferential": "AccX", "fs_hz": 25600, key: value}
    try:
        out = load_mapping(m)
    except RigFormatError as exc:
        assert "mapping" in str(exc)
    else:   # accepted: then it is one the importers can use
        s = out.get("scale", 1.0)
        for v in (s.values() if isinstance(s, dict) else [s]):
            assert isinstance(v, (int, float)) and math.isfinite(v) and v != 0
        assert isinstance(out["fs_hz"], (int, float)) and out["fs_hz"] > 0


@FAST
@given(doc=JSON.filter(lambda d: not isinstance(d, dict)))
def test_mapping_file_that_is_not_an_object(tmp_path, doc):
    p = tmp_path / "m.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(RigFormatError, match="m.json"):
        load_mapping(p)
    p.write_bytes(b'{"radial": "\xff"}')
    with pytest.raises(RigFormatError, match="UTF-8"):
        load_mapping(p)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=300))
def test_mdf_garbage_is_unreadable(tmp_path, data):
    pytest.importorskip("asammdf")
    p = tmp_path / "g.mf4"
    p.write_bytes(data)
    with pytest.raises(RigFileUnreadable, match="g.mf4"):
        import_mdf(p, {"radial": "a", "circumferential": "b"}, **META)


# ---- checkpoints ---------------------------------------------------------------------------
def _copy(src, tmp_path, name="ck"):
    dst = tmp_path / name
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst)
    return dst


def _write_card(folder, card):
    (folder / "card.json").write_text(json.dumps(card, indent=1))


def test_shipped_cards_are_sealed_and_verify():
    for cp in sorted(CHECKPOINTS_DIR.glob("*/card.json")):
        card = json.loads(cp.read_text())
        assert card[CARD_HASH_KEY] == card_digest(card), cp
        kind, version = card["kind"], card["version"]
        read_any_card(cp.parent, kind=kind, version=version, required=())


@FAST
@given(key=st.sampled_from(["classes", "metrics", "seed", "command", "features", "data", "name", "sha256"]),
       value=JSON)
def test_an_edited_card_is_refused(tmp_path, key, value):
    from tirenet.classify.onnx_cnn import read_card

    dst = _copy(DEFAULT_SURFACE_CNN, tmp_path)
    card = json.loads((dst / "card.json").read_text())
    assume(card[key] != value)
    card[key] = value
    _write_card(dst, card)
    with pytest.raises(CheckpointError):
        read_card(dst)


def test_card_edits_from_the_issue(tmp_path):
    from tirenet.classify.onnx_cnn import OnnxSurfaceClassifier, read_card

    src = json.loads((DEFAULT_SURFACE_CNN / "card.json").read_text())
    dst = _copy(DEFAULT_SURFACE_CNN, tmp_path)
    cases = [({**src, "classes": src["classes"][::-1]}, "edited or corrupted"),           # relabels
             ({**src, "classes": src["classes"] + ["gravel"]}, "twice"),
             ({**src, "sha256": {k: 12345 for k in src["sha256"]}}, "hex"),
             ({**src, "features": {**src["features"], "spectrogram_shape": ["a", "b"]}}, "spectrogram_shape"),
             ({**src, "features": {**src["features"], "spectrogram_shape": [32]}}, "spectrogram_shape"),
             ({k: v for k, v in src.items() if k != CARD_HASH_KEY}, CARD_HASH_KEY),
             ({**src, CARD_HASH_KEY: 7}, CARD_HASH_KEY)]
    for card, match in cases:
        _write_card(dst, card)
        with pytest.raises(CheckpointError, match=match):
            read_card(dst)
    (dst / "card.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(CheckpointError, match="card.json"):
        read_card(dst)
    (dst / "card.json").write_bytes(b"\xff\xfe{}")
    with pytest.raises(CheckpointError, match="JSON"):
        read_card(dst)
    # re-indenting keeps the hash (canonical JSON); the shipped card still loads
    (dst / "card.json").write_text(json.dumps(src, indent=4, sort_keys=True))
    assert read_card(dst)["classes"] == src["classes"]
    # garbage model with a matching hash (and a re-sealed card): ONNX Runtime's error, named
    (dst / "model.onnx").write_bytes(b"garbage, not a protobuf" * 10)
    card = dict(src)
    card["sha256"] = {**src["sha256"], "model.onnx": sha256_file(dst / "model.onnx")}
    _write_card(dst, seal_card(card))
    with pytest.raises(CheckpointError, match="model.onnx"):
        OnnxSurfaceClassifier(dst)


POLICY = CHECKPOINTS_DIR / "abs_ppo_aware_s0"


def _reseal(folder, name):
    card = json.loads((folder / "card.json").read_text())
    card["sha256"][name] = sha256_file(folder / name)
    _write_card(folder, seal_card(card))


@FAST
@given(key=st.sampled_from(["mean", "var", "epsilon", "clip_obs", "norm_obs"]),
       value=st.one_of(JSON, st.just("neg")))
def test_bad_normalization_is_refused(tmp_path, key, value):
    from tirenet.control.learned import read_normalization

    dst = _copy(POLICY, tmp_path)
    d = json.loads((dst / "normalization.json").read_text())
    if value == "neg":
        assume(key == "var")   # a negative mean is fine, a negative variance is not
        value = [-1.0] * len(d["var"])
    assume(d[key] != value)
    good = (key == "clip_obs" and isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0) \
        or (key == "epsilon" and isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0) \
        or (key == "norm_obs" and isinstance(value, bool))
    assume(not good)
    d[key] = value
    (dst / "normalization.json").write_text(json.dumps(d))
    with pytest.raises(CheckpointError, match="normalization.json"):
        read_normalization(dst / "normalization.json")


def test_negative_variance_policy_refused_and_nan_observations(tmp_path):
    from tirenet.control.learned import OnnxPolicy

    pol = OnnxPolicy(POLICY)
    obs = np.zeros((3, 10), np.float32)
    obs[:, 2] = 1.0
    assert np.isfinite(pol.act(obs)).all()
    for bad in (math.nan, math.inf, -math.inf):
        o = obs.copy()
        o[1, 4] = bad
        with pytest.raises(InputError, match="finite"):
            pol.act(o)
        with pytest.raises(InputError):
            pol.act(o[1])
    dst = _copy(POLICY, tmp_path)
    d = json.loads((dst / "normalization.json").read_text())
    d["var"][0] = -1.0
    (dst / "normalization.json").write_text(json.dumps(d))
    _reseal(dst, "normalization.json")
    with pytest.raises(CheckpointError, match="negative"):
        OnnxPolicy(dst)
    (dst / "actor.onnx").write_bytes(b"\x08\x01garbage")
    _reseal(dst, "actor.onnx")
    d["var"][0] = 1.0
    (dst / "normalization.json").write_text(json.dumps(d))
    _reseal(dst, "normalization.json")
    with pytest.raises(CheckpointError, match="actor.onnx"):
        OnnxPolicy(dst)


_POL = []


def _policy():
    from tirenet.control.learned import OnnxPolicy

    if not _POL:
        _POL.append(OnnxPolicy(POLICY))
    return _POL[0]


@FAST
@given(obs=st.lists(st.one_of(st.floats(-3, 3), NON_FINITE), min_size=10, max_size=10))
def test_policy_act_never_returns_nan(obs):
    o = np.asarray(obs, np.float32)
    if np.isfinite(o).all():
        assert np.isfinite(_policy().act(o)).all()
    else:
        with pytest.raises(InputError):
            _policy().act(o)


@pytest.mark.parametrize("obs", [np.full(10, 1e300), np.full(10, -1e39), [None] * 10,
                                 ["x"] * 10, np.full(10, 1 + 1j), np.full((2, 10), 1e300)],
                         ids=["1e300", "-1e39", "None", "str", "complex", "batch-1e300"])
def test_policy_act_refuses_what_float32_cannot_hold(obs):
    """A finite float64 beyond float32 range, an object array: refused, never a NaN action."""
    with pytest.raises(InputError, match="observations"):
        _policy().act(obs)


def test_policy_act_float64_and_list_inputs_unchanged():
    o = np.zeros(10)
    o[2] = 1.0
    a = _policy().act(o.astype(np.float32))
    assert np.array_equal(_policy().act(o), a) and np.array_equal(_policy().act(list(o)), a)


# ---- fuzzy classifier ----------------------------------------------------------------------
def _fuzzy_table(n=40, seed=0):
    rng = np.random.default_rng(seed)
    labels = np.array(["wet_asphalt", "gravel"] * (n // 2), dtype=object)
    x = np.where(labels == "gravel", 2.0, 1.0)[:, None] * rng.uniform(0.5, 1.5, (n, 2))
    feats = {"a": x[:, 0], "b": x[:, 1], "speed_mps": rng.uniform(10, 30, n)}
    return feats, labels


@pytest.fixture(scope="module")
def fuzzy():
    from tirenet.classify.fuzzy import FuzzyClassifier

    feats, labels = _fuzzy_table()
    return FuzzyClassifier.fit(feats, labels, inputs=("a", "b"))


@FAST
@given(vals=st.lists(st.one_of(st.floats(allow_nan=False, allow_infinity=False), NON_FINITE),
                     min_size=3, max_size=3))
def test_fuzzy_predict_is_finite_or_refused(fuzzy, vals):
    feats = {"a": [vals[0]], "b": [vals[1]], "speed_mps": [vals[2]]}
    if all(map(math.isfinite, vals)):
        p = fuzzy.predict_proba(feats)
        assert np.isfinite(p).all() and np.allclose(p.sum(axis=1), 1.0)
    else:
        with pytest.raises(InputError, match="finite"):
            fuzzy.predict_proba(feats)


@FAST
@given(i=st.integers(0, 39), bad=NON_FINITE, n_labels=st.integers(0, 60))
def test_fuzzy_fit_refuses_bad_tables(i, bad, n_labels):
    from tirenet.classify.fuzzy import FuzzyClassifier

    feats, labels = _fuzzy_table()
    nan_feats = {**feats, "a": feats["a"].copy()}
    nan_feats["a"][i] = bad
    with pytest.raises(InputError, match="finite"):
        FuzzyClassifier.fit(nan_feats, labels, inputs=("a", "b"))
    assume(n_labels != len(labels))
    with pytest.raises(InputError):
        FuzzyClassifier.fit(feats, np.resize(labels, n_labels), inputs=("a", "b"))
    with pytest.raises(InputError):
        FuzzyClassifier.fit({k: v[:0] for k, v in feats.items()}, labels[:0], inputs=("a", "b"))


@FAST
@given(key=st.sampled_from(["width", "center_coef", "classes", "eps", "kind", "inputs"]),
       value=st.one_of(JSON, st.just("zeros"), st.just("nan")))
def test_fuzzy_json_is_validated(tmp_path, fuzzy, key, value):
    from tirenet.classify.fuzzy import FuzzyClassifier

    d = fuzzy.rules.to_dict()
    if value in ("zeros", "nan"):
        value = (np.zeros_like(fuzzy.rules.width) if value == "zeros"
                 else np.full_like(fuzzy.rules.width, np.nan)).tolist()
    assume(key != "eps" or not (isinstance(value, (int, float)) and not isinstance(value, bool)
                                and 0 <= value < 1))
    d[key] = value
    p = tmp_path / "fuzzy.json"
    p.write_text(json.dumps(d))
    with pytest.raises(FileFormatError, match="fuzzy.json"):
        FuzzyClassifier.load_json(p)
    p.write_text("{not json")
    with pytest.raises(FileFormatError, match="fuzzy.json"):
        FuzzyClassifier.load_json(p)


# ---- DSP entry -------------------------------------------------------------------------------
@FAST
@given(fs=st.one_of(NON_FINITE, st.floats(max_value=0.0), st.floats(min_value=1.01e7, allow_infinity=False),
                    st.none(),
                    st.text(max_size=3).filter(lambda t: not t.strip().lstrip("+-").replace(".", "", 1).isdigit())),
       n=st.integers(0, 15))
def test_process_run_entry_checks(fs, n):
    from tirenet.sensing.dsp import process_run

    x = np.ones(4000)
    with pytest.raises(InputError, match="fs_hz"):
        process_run(x, x, fs)
    with pytest.raises(InputError, match="samples"):
        process_run(np.ones(n), np.ones(n), 25600.0)
    with pytest.raises(InputError):
        process_run(np.ones(100), np.ones(99), 25600.0)
    with pytest.raises(InputError, match="speed_mps"):
        process_run(x, x, 25600.0, speed_mps=math.nan)


# ---- environments -------------------------------------------------------------------------
BAD_NUMBER = st.one_of(NON_FINITE, st.floats(max_value=-1e-9, allow_infinity=False, allow_nan=False),
                       st.text(max_size=3), st.none())


@FAST
@given(key=st.sampled_from(["lock_penalty", "speed_noise_mps", "accel_noise_mps2", "max_time_s", "assumed_mu",
                            "physics_dt", "substeps", "v_stop_mps", "vehicle", "v0_kmh"]),
       value=BAD_NUMBER)
def test_abs_env_config(key, value):
    from envs.abs import ABSEnv

    assume(not (key == "vehicle" and value is None))
    with pytest.raises(ValueError):
        ABSEnv(**{key: value})


@FAST
@given(key=st.sampled_from(["lock_penalty", "speed_noise_mps", "max_time_s", "assumed_mu", "physics_dt",
                            "v0_kmh", "jump_at_m"]), value=BAD_NUMBER)
def test_abs_vec_env_config(key, value):
    require_train(("stable_baselines3",))      # ABSVecEnv is an SB3 VecEnv
    from envs.abs_vec import ABSVecEnv

    with pytest.raises(ValueError):
        ABSVecEnv(2, **{key: value})


@FAST
@given(key=st.sampled_from(["sideslip_weight", "cone_penalty", "assumed_mu", "yaw_rate_noise_radps",
                            "speed_noise_mps", "effort_weight", "physics_dt", "speed_kmh", "afs_max_deg",
                            "steering_amplitude_deg", "amplitude_factor"]), value=BAD_NUMBER)
def test_esc_env_config(key, value):
    from envs.esc import ESCEnv

    assume(not (key == "steering_amplitude_deg" and value is None))
    with pytest.raises(ValueError):
        ESCEnv(**{key: value})


@FAST
@given(key=st.sampled_from(["mu_road", "assumed_mu", "lead_brake_time_s", "speed_mps", "gap_m", "duration_s",
                            "policy_frequency", "simulation_frequency"]),
       value=st.one_of(BAD_NUMBER, st.just(0)))
def test_cmbs_env_config(key, value):
    from envs.cmbs import CMBSEnv

    assume(not (key == "mu_road" and value is None))
    assume(not (key == "lead_brake_time_s" and value == 0))
    with pytest.raises(ValueError):
        CMBSEnv(config={key: value})


def test_env_config_errors_are_config_errors():
    from envs.abs import ABSEnv
    from envs.cmbs import CMBSEnv
    from envs.esc import ESCEnv

    for make, match in ((lambda: ABSEnv(vehicle="sedan"), "vehicle"),
                        (lambda: ABSEnv(max_time_s=math.inf), "max_time_s"),
                        (lambda: ESCEnv(cone_penalty=math.inf), "cone_penalty"),
                        (lambda: CMBSEnv(config={"policy_frequency": 0}), "policy_frequency"),
                        (lambda: CMBSEnv(config={"lead_brake_time_s": math.nan}), "lead_brake_time_s")):
        with pytest.raises(ConfigError, match=match):
            make()


# Every numeric configuration key of each environment, with one out-of-range value; each is
# tried with inf, -inf and NaN too (test_env_numeric_config_keys_are_checked).
ENV_OUT_OF_RANGE = {
    "ABSEnv": {"v0_kmh": -10.0, "assumed_mu": 0.0, "speed_noise_mps": -1.0, "accel_noise_mps2": -1.0,
               "accel_bias_mps2": 1e3, "substeps": 0, "physics_dt": 1.0, "max_time_s": 0.0,
               "lock_penalty": -1.0, "v_stop_mps": 0.0, "jump_at_m": -1.0},
    "ESCEnv": {"amplitude_factor": 7.0, "speed_kmh": 300.0, "assumed_mu": 0.0, "afs_max_deg": -1.0,
               "yaw_rate_noise_radps": -1.0, "accel_noise_mps2": -1.0, "speed_noise_mps": -1.0,
               "sideslip_weight": -1.0, "effort_weight": -1.0, "substeps": 0, "physics_dt": 0.0,
               "cone_penalty": -1.0, "steering_amplitude_deg": -1.0},
    "CMBSEnv": {"simulation_frequency": 50, "policy_frequency": 0, "assumed_mu": 0.0, "speed_mps": -1.0,
                "gap_m": -1.0, "lead_brake_time_s": -1.0, "duration_s": 0.0, "estimation_revolutions": 2,
                "mu_road": 0.0, "scaling": 0.0, "screen_width": 0, "screen_height": 0, "road_grade": 0.5},
    "ABSVecEnv": {"num_envs": 0, "jump_prob": 2.0, "assumed_mu": 0.0, "speed_noise_mps": -1.0,
                  "accel_noise_mps2": -1.0, "accel_bias_mps2": 1e3, "substeps": 0, "physics_dt": 0.0,
                  "max_time_s": 0.0, "lock_penalty": -1.0, "v_stop_mps": 0.0, "max_mass_kg": -1.0},
}
ENV_CASES = [(e, k, v) for e, keys in ENV_OUT_OF_RANGE.items() for k, out in keys.items()
             for v in (math.inf, -math.inf, math.nan, out)]


def _make_env(name, key, value):
    from envs.abs import ABSEnv
    from envs.cmbs import CMBSEnv
    from envs.esc import ESCEnv

    if name == "ABSEnv":
        return ABSEnv(**{key: value})
    if name == "ESCEnv":
        return ESCEnv(**{key: value})
    if name == "CMBSEnv":
        return CMBSEnv(config={key: value})
    require_train(("stable_baselines3",))      # ABSVecEnv is an SB3 VecEnv
    from envs.abs_vec import ABSVecEnv

    return ABSVecEnv(**({"num_envs": 2} | {key: value}))


def test_env_config_table_covers_every_numeric_key():
    from envs.abs import ABSEnv
    from envs.cmbs import CMBSEnv
    from envs.esc import ESCEnv

    def numeric(cfg):
        return {k for k, v in cfg.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}

    assert numeric(ABSEnv.default_config()) <= set(ENV_OUT_OF_RANGE["ABSEnv"])
    assert numeric(ESCEnv.default_config()) <= set(ENV_OUT_OF_RANGE["ESCEnv"])
    assert numeric(CMBSEnv.default_config()) <= set(ENV_OUT_OF_RANGE["CMBSEnv"])


@pytest.mark.parametrize("env, key, value", ENV_CASES,
                         ids=[f"{e}-{k}-{v!r}" for e, k, v in ENV_CASES])
def test_env_numeric_config_keys_are_checked(env, key, value):
    with pytest.raises(ConfigError, match=key):
        _make_env(env, key, value)


@pytest.mark.parametrize("make, match", [
    (lambda: _make_env("ABSEnv", "v0_kmh", 1e300), "v0_kmh"),
    (lambda: _make_env("ABSEnv", "physics_dt", 1e-300), "physics_dt"),
    (lambda: _make_env("ABSVecEnv", "num_envs", 2.5), "num_envs"),
])
def test_env_extreme_finite_values_are_config_errors(make, match):
    with pytest.raises(ConfigError, match=match):
        make()


# ---- the command line: every subcommand, bad arguments -> exit 2, one line, no traceback ----
def _cli(argv, capsys):
    from tirenet.cli import main

    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err
    return rc, err


def _assert_user_error(argv, capsys, match=None):
    rc, err = _cli(argv, capsys)
    assert rc == 2, (argv, rc, err)
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("tirenet: error: ")]
    assert len(lines) == 1, err
    if match:
        assert match in lines[0], lines[0]


@pytest.fixture
def bad_rigs(tmp_path, rig_bytes):
    runs_ds = tmp_path / "runs_ds.h5"
    runs_ds.write_bytes(rig_bytes)
    _edit(runs_ds, STRUCTURE_EDITS["runs a dataset"])
    ch_group = tmp_path / "ch_group.h5"
    ch_group.write_bytes(rig_bytes)
    _edit(ch_group, STRUCTURE_EDITS["radial a group"])
    return runs_ds, ch_group


def test_cli_rig_subcommands(tmp_path, capsys, bad_rigs):
    runs_ds, ch_group = bad_rigs
    _assert_user_error(["rig", "info", str(runs_ds)], capsys, "runs")
    _assert_user_error(["rig", "info", str(ch_group)], capsys, "radial")
    _assert_user_error(["rig", "info", str(tmp_path / "missing.h5")], capsys, "not found")
    csv = tmp_path / "x.csv"
    csv.write_text("t,AccZ,AccX\n")
    mapping = tmp_path / "m.json"
    mapping.write_text(json.dumps({"radial": "AccZ", "circumferential": "AccX", "fs_hz": 25600, "scale": None}))
    base = ["rig", "import", "--mapping", str(mapping), "--surface", "wet_asphalt", "--speed-kmh", "60",
            "--fz", "4000", "--pressure-bar", "2.3", "--out", str(tmp_path / "o.h5")]
    _assert_user_error(base + ["--csv", str(csv)], capsys, "scale")
    mapping.write_text(json.dumps({"radial": "AccZ", "circumferential": "AccX", "fs_hz": 25600}))
    _assert_user_error(base + ["--csv", str(csv)], capsys, "no data rows")
    mf4 = tmp_path / "g.mf4"
    mf4.write_bytes(b"MDF     garbage" * 4)
    _assert_user_error(base + ["--mdf", str(mf4)], capsys, "g.mf4")
    _assert_user_error(base[:-2] + ["--csv", str(csv), "--fz", "nan", "--out", "o.h5"], capsys, "--fz")
    _assert_user_error(["rig", "simulate", "--surfaces", "lava", "--out", str(tmp_path / "s.h5")], capsys, "lava")
    _assert_user_error(["rig", "simulate", "--fs", "inf", "--out", str(tmp_path / "s.h5")], capsys, "--fs")
    _assert_user_error(["rig", "simulate", "--speeds", "60,-1", "--out", str(tmp_path / "s.h5")], capsys)
    _assert_user_error(["rig", "simulate", "--fs", "1000", "--quiet", "--out", str(tmp_path / "s.h5")], capsys)
    assert not (tmp_path / "s.h5").exists()


CLI_BAD = [
    (["reproduce", "--only", "no_such_section"], "no_such_section"),
    (["bench", "table3", "--n-points", "0"], "--n-points"),
    (["bench", "table3", "--high", "lava"], "lava"),
    (["bench", "table3", "--fz", "-1"], "--fz"),
    (["bench", "table3", "--tir", "/no/such.tir", "--no-plots"], "not found"),
    (["bench", "speed", "--repeat", "0"], "--repeat"),
    (["bench", "classifier", "--runs-per-class", "0"], "--runs-per-class"),
    (["bench", "classifier", "--checkpoint", "/no/such/ckpt"], "card.json"),
    (["bench", "fusion", "--route", "lava"], "lava"),
    (["bench", "fusion", "--force-noise-frac", "0.1"], "--force-noise-frac"),
    (["bench", "observers", "--seed", "-3"], "--seed"),
    (["eval", "abs", "--seeds", "-1"], "--seeds"),
    (["eval", "abs", "--accel-bias", "nan"], "--accel-bias"),
    (["eval", "esc", "--speeds", "60"], "--speeds"),
    (["eval", "esc", "--surfaces", "lava"], "lava"),
    (["eval", "cmbs", "--seed", "x"], "--seed"),
    (["tire", "info", "/no/such.tir"], "such.tir"),
    (["surfaces", "--bogus"], "--bogus"),
    (["no-such-command"], "no-such-command"),
]


@pytest.mark.parametrize("argv, match", CLI_BAD, ids=[" ".join(a) for a, _ in CLI_BAD])
def test_cli_bad_arguments(argv, match, capsys):
    _assert_user_error(argv, capsys, match)


def test_cli_tire_info_fz_zero_is_refused(capsys):
    from tirenet.tire import SAMPLE_TIR_61

    _assert_user_error(["tire", "info", str(SAMPLE_TIR_61), "--fz", "0"], capsys, "--fz")
    rc, _ = _cli(["tire", "info", str(SAMPLE_TIR_61), "--fz", "3000"], capsys)
    assert rc == 0


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(opt=st.sampled_from([("bench", "table3", "--n-points"), ("bench", "table3", "--window"),
                            ("bench", "table3", "--seeds"), ("bench", "table3", "--noise-force-frac"),
                            ("bench", "speed", "--repeat"), ("bench", "speed", "--baseline-repeat"),
                            ("bench", "classifier", "--n-rev"), ("bench", "fusion", "--speed-kmh"),
                            ("bench", "fusion", "--segment-s"), ("eval", "abs", "--seeds"),
                            ("eval", "esc", "--seed"), ("eval", "cmbs", "--seed"), ("tire", "info", "--fz"),
                            ("rig", "simulate", "--runs"), ("rig", "simulate", "--revolutions"),
                            ("rig", "simulate", "--loads")]),
       value=st.sampled_from(["-1", "nan", "inf", "-inf", "abc", "", "1e999", "-0.5"]))
def test_cli_bad_numbers_never_traceback(opt, value, capsys):
    argv = [*opt[:2], *(["x.tir"] if opt[0] == "tire" else []), *(["--out", "x.h5"] if opt[0] == "rig" else []),
            opt[2], value]
    _assert_user_error(argv, capsys, opt[2])


def test_cli_has_no_broad_keyerror_catch(monkeypatch, capsys):
    """A KeyError inside a command is a bug: it keeps its traceback (not exit 2)."""
    import tirenet.cli as cli

    def boom(args):
        raise KeyError("internal")

    parser = cli.build_parser()
    args = parser.parse_args(["surfaces"])
    args.func = boom
    with pytest.raises(KeyError):
        cli.run_parsed(args)


def test_cli_has_no_broad_valueerror_catch(capsys):
    """A ValueError that is not a tirenet input error (numpy's broadcast error, say) is a
    bug: it keeps its traceback; a tirenet InputError (a ValueError too) is one line."""
    import tirenet.cli as cli
    from tirenet.clikit import USER_ERRORS

    assert ValueError not in USER_ERRORS

    def numpy_bug(args):
        return np.zeros(3) + np.zeros(4)  # ValueError: operands could not be broadcast

    parser = cli.build_parser()
    args = parser.parse_args(["surfaces"])
    args.func = numpy_bug
    with pytest.raises(ValueError, match="broadcast"):
        cli.run_parsed(args)

    def user_error(args):
        raise InputError("--x must be > 0, got -1")

    args.func = user_error
    assert cli.run_parsed(args) == 2
    assert capsys.readouterr().err == "tirenet: error: --x must be > 0, got -1\n"


@pytest.mark.parametrize("argv, match", [
    (["bench", "fusion", "--speed-kmh", "400"], "--speed-kmh"),
    (["bench", "fusion", "--speed-kmh", "5"], "--speed-kmh"),
    (["bench", "fusion", "--segment-s", "1e-6"], "--segment-s"),
    (["bench", "fusion", "--segment-s", "1e7"], "--segment-s"),
    (["rig", "simulate", "--out", "x.h5", "--revolutions", "100000000"], "--revolutions"),
], ids=["speed-400", "speed-5", "segment-1e-6", "segment-1e7", "revolutions-1e8"])
def test_cli_physical_ranges_at_parse_time(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _assert_user_error(argv, capsys, match)
    assert not (tmp_path / "x.h5").exists() and not (tmp_path / "bench_out").exists()


def test_cli_ranges_admit_the_project_defaults():
    """The bounds admit every value the project's benches and report use."""
    from tirenet.bench.fusion import CycleConfig
    from tirenet.clikit import float_in_range, int_in_range

    cfg = CycleConfig()
    assert float_in_range(20.0, 250.0)(str(cfg.speed_kmh)) == cfg.speed_kmh
    assert float_in_range(2.0, 600.0)(str(cfg.segment_s)) == cfg.segment_s
    for n in ("1", "6", "8", "10", "1000"):
        assert int_in_range(1, 1000)(n) == int(n)
    import argparse
    for bad in ("1001", "0", "abc", "1.5"):
        with pytest.raises(argparse.ArgumentTypeError):
            int_in_range(1, 1000)(bad)
    for bad in ("nan", "inf", "250.1", "19.9", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            float_in_range(20.0, 250.0)(bad)


def test_fusion_cycle_spin_is_a_user_error_naming_the_speed(monkeypatch, capsys):
    """If the cycle's driver spins the car (too fast / too short segments), the CLI says so
    in one line naming the speed, not with a RuntimeError traceback."""
    import tirenet.bench.fusion as fusion

    def spin(checkpoint, cfg, progress=None, **kw):
        t = np.arange(1300) * 0.01
        seg = np.minimum((t // cfg.segment_s).astype(int), 1)
        fusion._observer_streams(cfg, np.random.default_rng(0), t, seg, np.array([1.14, 0.8]))

    monkeypatch.setattr(fusion, "run_fusion_bench", spin)
    _assert_user_error(["bench", "fusion", "--cycle", "fixed", "--segment-s", "10", "--route",
                        "regular_asphalt", "wet_asphalt"], capsys, "speed_kmh = 80")
    # the fixed cycle's options on the random cycles: a user error naming them
    _assert_user_error(["bench", "fusion", "--segment-s", "10"], capsys, "--segment-s applies only with --cycle fixed")


@pytest.mark.parametrize("argv, match", [
    (["train", "classifier", "--runs-per-class", "-1", "--simulate"], "--runs-per-class"),
    (["train", "classifier", "--simulate", "--dry-run", "--augment-noise", "-1"], "--augment-noise"),
    (["train", "classifier", "--data", "/no/such/rig.h5", "--dry-run"], "rig.h5"),
])
def test_cli_train_classifier_user_errors(argv, match, capsys, tmp_path):
    _assert_user_error([*argv, "--out-dir", str(tmp_path)], capsys, match)


def test_cli_train_policy_config_error(capsys, tmp_path):
    from train.policy import load_config

    cfg = load_config(Path(__file__).resolve().parents[1] / "train/configs/abs_ppo_unaware.yaml")
    cfg["algo"].pop("sac", None)
    path = tmp_path / "bad.yaml"
    path.write_text(json.dumps(cfg))          # JSON is YAML
    _assert_user_error(["train", "policy", "--env", "tirenet/ABS-v0", "--config", str(path),
                        "--algo", "sac", "--dry-run", "--out-dir", str(tmp_path)],
                       capsys, "no algo.sac section")


def test_python_m_train_classifier_one_line_exit_2(tmp_path):
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    r = subprocess.run([sys.executable, "-m", "train.classifier", "--simulate",
                        "--runs-per-class", "-1", "--out-dir", str(tmp_path)],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("tirenet: error: ")]
    assert len(lines) == 1 and "--runs-per-class" in lines[0] and "Traceback" not in r.stderr


@pytest.mark.parametrize("args", [(True, 1.0, 4000.0), (0.01, True, 4000.0), (0.01, 1.0, True),
                                  (10**400, 1.0, 4000.0), (0.01, 10**400, 4000.0),
                                  (0.01, 1.0, 10**400)],
                         ids=["bool-slip", "bool-measured", "bool-fz", "huge-slip", "huge-measured",
                              "huge-fz"])
def test_realtime_update_refuses_bools_and_huge_ints(args):
    from tirenet.estimation import EstimationInputError, RealtimeEstimator

    est = RealtimeEstimator(mode="fx")
    with pytest.raises(EstimationInputError):
        est.update(*args)
    assert est.update(0.01, 100.0, 4000.0).n_points == 1   # nothing was added by the bad calls


def test_fusion_bad_classes_estimates_and_load():
    from tirenet.estimation import EstimationInputError, FrictionFusion
    from tirenet.estimation.fusion import fusion_init

    with pytest.raises(EstimationInputError, match="lava"):
        fusion_init(["lava"])
    with pytest.raises(EstimationInputError, match="lava"):
        FrictionFusion(["gravel", "lava"])
    with pytest.raises(EstimationInputError, match="estimates"):
        FrictionFusion(["gravel"]).update(0.0, estimates="abc")
    for fz in (0, -1.0, math.nan):
        with pytest.raises(EstimationInputError, match="fz_n"):
            FrictionFusion(["gravel"], fz_n=fz)


def test_a_folder_is_not_reported_as_missing(tmp_path, capsys):
    for read in (read_rig, read_truth, lambda p: import_csv(p, {"radial": "a", "circumferential": "b",
                                                                "fs_hz": 25600}, **META),
                 load_mapping):
        with pytest.raises(IsADirectoryError, match="folder"):
            read(tmp_path)
    _assert_user_error(["rig", "info", str(tmp_path)], capsys, "folder")


def test_rig_run_radius_and_fuzzy_overflow(tmp_path, fuzzy):
    from dataclasses import replace

    from tirenet.classify.fuzzy import FuzzyClassifier, FuzzyRules

    for bad in (-0.3, 0.0, math.inf):
        run = _run()
        run.meta = replace(run.meta, tire_radius_m=bad)
        with pytest.raises(RigFormatError, match="tire_radius_m"):
            write_rig(tmp_path / "r.h5", [run])
    r = fuzzy.rules
    huge = FuzzyClassifier(FuzzyRules(r.classes, r.inputs, r.conditions, r.center_coef * 1e306, r.width, r.eps))
    feats, _ = _fuzzy_table(4)
    with pytest.raises(InputError, match="non-finite"):
        huge.predict_proba(feats)
