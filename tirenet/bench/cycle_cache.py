"""A safe on-disk cache of the fusion bench's simulated cycles (``tirenet bench fusion --cache``).

One entry is two files in the cache folder, named by the SHA-256 of its key
(:func:`cache_key`)::

    cycle_<seed>_<nominal|plant>_<keyhash16>.json   format, key, scalars (events, classes)
    cycle_<seed>_<nominal|plant>_<keyhash16>.npz    the numeric arrays (no object arrays)

The arrays are read with ``numpy.load(..., allow_pickle=False)`` and the JSON with
:func:`tirenet.errors.parse_json_bytes`; nothing is ever unpickled (files of the earlier
pickle cache, ``*.pkl``, are ignored, never opened). On read the schema is checked (format,
the stored key equal to the expected one, the array names, dtypes and shapes); a malformed
or tampered entry raises :class:`CycleCacheError` naming the file and what is wrong.

The key holds the seed, the cycle's and the plant's descriptions, the checkpoint's
``card_sha256`` (the card lists its model files with their SHA-256) and a content hash of the
code and data the simulation depends on (:func:`code_hash`: every file of the ``tirenet``
package, and the plant tire's ``.tir`` file), so a change of any of them re-simulates instead
of serving a stale entry.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from tirenet.errors import FileFormatError, parse_json_bytes

__all__ = ["CACHE_FORMAT", "CycleCacheError", "cache_key", "code_hash", "entry_paths",
           "write_entry", "read_entry", "MEAS_ARRAYS", "TRUTH_ARRAYS"]

CACHE_FORMAT = "tirenet-fusion-cycle-cache/1"
"""The ``format`` field of an entry's JSON file."""

MEAS_ARRAYS = ("t", "rev_t", "rev_p", "sr", "sa", "fx", "fy", "fz", "v")
"""The measurement arrays of an entry (``rev_p`` is 2-D, revolutions x classes)."""

TRUTH_ARRAYS = ("mu_true", "mu_true_segments", "utilization", "segment", "sr_true", "sa_true",
                "fx_true", "fy_true", "fz_true", "v_true")
"""The truth's arrays of an entry (``segment`` integer, the others float)."""

TRUTH_OBJECTS = ("events", "cycle", "plant")
"""The truth's other fields: ``events`` in the JSON; ``cycle`` and ``plant`` are the caller's
objects (their descriptions are in the key)."""


class CycleCacheError(FileFormatError):
    """A cache entry of the fusion bench is malformed; the message names the file and field."""


@lru_cache(maxsize=None)
def _package_hash() -> str:
    root = Path(__file__).resolve().parents[1]        # the tirenet package
    h = hashlib.sha256()
    for f in sorted(root.rglob("*")):
        if not f.is_file() or "__pycache__" in f.parts or f.suffix in (".pyc", ".pyo"):
            continue
        h.update(f"{f.relative_to(root.parent).as_posix()}\0".encode())
        h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()


def code_hash(extra_files: tuple[str | Path, ...] = ()) -> str:
    """SHA-256 (hex) over every file of the ``tirenet`` package (not ``__pycache__``) and
    the ``extra_files`` (e.g. the plant tire's ``.tir``; a missing one counts by its name)."""
    h = hashlib.sha256(_package_hash().encode())
    for f in extra_files:
        p = Path(f)
        h.update(f"{p.name}\0".encode())
        if p.is_file():
            h.update(hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()


def _card_sha256(checkpoint: str | Path) -> str:
    card = Path(checkpoint) / "card.json"
    try:
        d = parse_json_bytes(card, card.read_bytes(), CycleCacheError)
    except OSError as exc:
        raise CycleCacheError(f"{card}: cannot read the checkpoint's card ({exc})") from None
    h = d.get("card_sha256") if isinstance(d, dict) else None
    if not isinstance(h, str):
        # no card hash: the card's own bytes stand for it
        return "card-bytes:" + hashlib.sha256(card.read_bytes()).hexdigest()
    return h


def cache_key(*, seed: int, cycle: dict, plant: dict, checkpoint: str | Path,
              tire_file: str | Path | None = None) -> dict[str, Any]:
    """The key of one simulated cycle (a JSON-able dict).

    Parameters
    ----------
    seed : int
        The cycle's seed.
    cycle, plant : dict
        ``DriveCycle.describe()`` and ``Plant.describe()``.
    checkpoint : str or pathlib.Path
        The classifier's checkpoint folder (its ``card_sha256`` enters the key).
    tire_file : str or pathlib.Path, optional
        The plant tire's ``.tir`` file (its content enters the code hash).
    """
    key = {"seed": int(seed), "cycle": cycle, "plant": plant,
           "checkpoint_card_sha256": _card_sha256(checkpoint),
           "code_sha256": code_hash(() if tire_file is None else (tire_file,))}
    # normalise through JSON (tuples -> lists) so that a read key compares equal
    return json.loads(json.dumps(key, sort_keys=True))


def _key_digest(key: dict) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()


def entry_paths(folder: str | Path, key: dict, nominal: bool) -> tuple[Path, Path]:
    """The entry's ``(json, npz)`` paths in ``folder`` for ``key``."""
    stem = f"cycle_{int(key['seed'])}_{'nominal' if nominal else 'plant'}_{_key_digest(key)[:16]}"
    return Path(folder) / f"{stem}.json", Path(folder) / f"{stem}.npz"


def _atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_entry(folder: str | Path, key: dict, nominal: bool, meas: dict,
                truth_values: dict) -> tuple[Path, Path]:
    """Store one simulated cycle: ``meas`` (from ``simulate_cycle``) and the truth's fields
    (``truth_values``, read inside ``scoring()``). Returns the ``(json, npz)`` paths."""
    jpath, npath = entry_paths(folder, key, nominal)
    if set(meas) != set(MEAS_ARRAYS) | {"classes"} or set(truth_values) != set(TRUTH_ARRAYS) | set(TRUTH_OBJECTS):
        # a new field of simulate_cycle must be added to the schema, not dropped silently
        raise CycleCacheError(f"{jpath}: the simulation's fields {sorted(meas)} / {sorted(truth_values)} "
                              "are not the cache's schema (MEAS_ARRAYS, TRUTH_ARRAYS)")
    jpath.parent.mkdir(parents=True, exist_ok=True)
    arrays = {f"meas__{k}": np.asarray(meas[k]) for k in MEAS_ARRAYS}
    arrays.update({f"truth__{k}": np.asarray(truth_values[k]) for k in TRUTH_ARRAYS})
    bad = [k for k, a in arrays.items() if a.dtype.kind not in "fiub"]
    if bad:
        raise CycleCacheError(f"{npath}: arrays {bad} are not numeric")
    events = [[[float(a), float(b), str(kind)] for (a, b, kind) in seg] for seg in truth_values["events"]]
    meta = {"format": CACHE_FORMAT, "key": key, "classes": [str(c) for c in meas["classes"]],
            "events": events, "npz_sha256": None}

    def _npz(fh):
        np.savez(fh, **arrays)
    _atomic_write(npath, _npz)
    meta["npz_sha256"] = hashlib.sha256(npath.read_bytes()).hexdigest()
    _atomic_write(jpath, lambda fh: fh.write(json.dumps(meta, sort_keys=True).encode()))
    return jpath, npath


def _check_array(path: Path, name: str, a: np.ndarray, kind: str, shape: tuple) -> None:
    if a.dtype.kind not in kind:
        raise CycleCacheError(f"{path}: array {name!r} has dtype {a.dtype}, expected "
                              + ("integer" if kind == "iu" else "float"))
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
        raise CycleCacheError(f"{path}: array {name!r} has shape {a.shape}, expected "
                              f"{tuple('*' if s is None else s for s in shape)}")
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        raise CycleCacheError(f"{path}: array {name!r} has non-finite values")


def read_entry(folder: str | Path, key: dict, nominal: bool,
               n_segments: int) -> tuple[dict, dict] | None:
    """The stored ``(meas, truth_values)`` for ``key``, or None when there is no entry.

    ``truth_values`` lacks ``cycle`` and ``plant`` (the caller's objects; the key holds their
    descriptions). ``n_segments``: the cycle's number of segments (checked).

    Raises
    ------
    CycleCacheError
        The entry exists but is malformed: not JSON / not an npz of plain arrays, another
        format, a key other than ``key``, the npz's hash not the recorded one, missing or
        extra arrays, wrong dtypes or shapes, non-finite values, bad events or classes.
    """
    jpath, npath = entry_paths(folder, key, nominal)
    if not jpath.is_file() and not npath.is_file():
        return None
    if not jpath.is_file() or not npath.is_file():
        raise CycleCacheError(f"{jpath.with_suffix('')}: incomplete cache entry (one of .json/.npz "
                              "is missing); delete it")
    meta = parse_json_bytes(jpath, jpath.read_bytes(), CycleCacheError)
    if not isinstance(meta, dict):
        raise CycleCacheError(f"{jpath}: not a JSON object")
    want = {"format", "key", "classes", "events", "npz_sha256"}
    if set(meta) != want:
        raise CycleCacheError(f"{jpath}: fields {sorted(meta)}, expected {sorted(want)}")
    if meta["format"] != CACHE_FORMAT:
        raise CycleCacheError(f"{jpath}: format {meta['format']!r}, expected {CACHE_FORMAT!r}")
    if meta["key"] != key:
        raise CycleCacheError(f"{jpath}: the stored key is not the one its name stands for "
                              "(tampered or renamed)")
    raw = npath.read_bytes()
    if hashlib.sha256(raw).hexdigest() != meta["npz_sha256"]:
        raise CycleCacheError(f"{npath}: content does not match the npz_sha256 of {jpath.name}")
    classes = meta["classes"]
    if not (isinstance(classes, list) and classes and all(isinstance(c, str) for c in classes)):
        raise CycleCacheError(f"{jpath}: 'classes' must be a non-empty list of strings")
    events = meta["events"]
    if not (isinstance(events, list) and len(events) == n_segments and all(
            isinstance(seg, list) and all(
                isinstance(ev, list) and len(ev) == 3 and all(isinstance(x, (int, float))
                                                              and not isinstance(x, bool) for x in ev[:2])
                and isinstance(ev[2], str) for ev in seg) for seg in events)):
        raise CycleCacheError(f"{jpath}: 'events' must be {n_segments} lists of [start_s, end_s, kind]")
    try:
        with np.load(npath, allow_pickle=False) as z:
            names = set(z.files)
            want_names = {f"meas__{k}" for k in MEAS_ARRAYS} | {f"truth__{k}" for k in TRUTH_ARRAYS}
            if names != want_names:
                raise CycleCacheError(f"{npath}: arrays {sorted(names ^ want_names)} missing or unexpected")
            arr = {k: z[k] for k in sorted(names)}
    except CycleCacheError:
        raise
    except (ValueError, OSError, EOFError, KeyError) as exc:    # object arrays, not a zip, truncated
        raise CycleCacheError(f"{npath}: not a readable npz of plain arrays ({exc})") from None
    n = arr["meas__t"].shape[0] if arr["meas__t"].ndim == 1 else -1
    m = arr["meas__rev_t"].shape[0] if arr["meas__rev_t"].ndim == 1 else -1
    for k in MEAS_ARRAYS:
        shape: tuple = ((m, len(classes)) if k == "rev_p" else (m,) if k == "rev_t" else (n,))
        _check_array(npath, f"meas__{k}", arr[f"meas__{k}"], "f", shape)
    for k in TRUTH_ARRAYS:
        shape = (n_segments,) if k == "mu_true_segments" else (n,)
        _check_array(npath, f"truth__{k}", arr[f"truth__{k}"], "iu" if k == "segment" else "f", shape)
    seg = arr["truth__segment"]
    if seg.size and (seg.min() < 0 or seg.max() >= n_segments):
        raise CycleCacheError(f"{npath}: 'truth__segment' outside 0..{n_segments - 1}")
    meas: dict[str, Any] = {k: arr[f"meas__{k}"] for k in MEAS_ARRAYS}
    meas["classes"] = tuple(classes)
    values: dict[str, Any] = {k: arr[f"truth__{k}"] for k in TRUTH_ARRAYS}
    values["events"] = [[(float(a), float(b), str(kind)) for (a, b, kind) in s] for s in events]
    return meas, values
