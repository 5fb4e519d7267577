"""Rig data: one HDF5 format for simulated and measured intelligent-tire runs.

Schema (version ``SCHEMA_VERSION`` = 1); never pickled, only numeric datasets and
string/number attributes:

=====================================  =========  =============================================
path                                   kind       content
=====================================  =========  =============================================
``/`` attr ``format``                  str        ``"tirenet-rig"``
``/`` attr ``schema_version``          int        ``1``
``/runs/<run_id>/``                    group      one constant-condition run
``.../radial``                         dataset    float32, shape (n,), radial accel. [m/s^2]
``.../circumferential``                dataset    float32, shape (n,), same length [m/s^2]
``.../`` attr ``fs_hz``                float      sample rate [Hz], > 0 (>= 8 kHz)
``.../`` attr ``surface``              str        catalogue surface name
                                                  (:mod:`tirenet.tire.surfaces`)
``.../`` attr ``speed_mps``            float      travel speed [m/s]
``.../`` attr ``fz_n``                 float      wheel load [N]
``.../`` attr ``pressure_pa``          float      inflation pressure [Pa]
``.../`` attr ``slip_ratio``           float      (Omega Re - Vx)/Vx, negative braking [-]
``.../`` attr ``slip_angle_rad``       float      slip angle [rad]
``.../`` attr ``tire_id``              str        tire designation / rig id
``.../`` attr ``tire_radius_m``        float      unloaded radius [m] (NaN if unknown)
``.../`` attr ``source``               str        free text (simulator, rig name, file)
``/truth/<run_id>`` attr ``json``      str        optional simulator truth (JSON); never
                                                  read by :func:`read_rig`
=====================================  =========  =============================================

:func:`read_rig` validates everything and raises :class:`RigFormatError` naming the file,
the run and the field (missing channel, wrong/missing sample rate, NaN, unknown label,
wrong dtype/shape, a group where a dataset belongs or the reverse, text that is not
UTF-8, a schema version that is not the integer 1). A file h5py cannot open or read
(empty, not HDF5, truncated, a damaged superblock or object header) raises
:class:`RigFileUnreadable`, both a :class:`RigFormatError` and an ``OSError``, naming the
file. :func:`write_rig` checks every run and id (a non-empty HDF5 name without ``/``,
unique, not already in the file) before it writes anything. There is no checksum of the
samples: a bit flipped inside a channel reads back as a (finite) different value (a
checksum attribute would change the bytes, and so the data hash, of every rig file).

Import from your own rigs with :func:`import_csv` / :func:`import_mdf` and a channel
mapping (a dict or a JSON file; :data:`MAPPING_EXAMPLE` is a valid one, and
:data:`MAPPING_HELP` says what each key means). Keys other than those are refused (a
misspelt ``"scales"`` would otherwise be ignored silently). Metadata (surface, speed, ...)
are passed as keyword arguments of the import functions.

A time column (or an MDF file's time stamps) gives the sample rate. A uniform one (every
interval within 1 % of the median) is used as it is. A logger's jittery one (intervals
within 0.5-1.5 times the median) is accepted and the import says what it did
(:func:`time_base`): time stamps rounded to the logger's resolution (a 25.6 kHz rate
stamped in whole microseconds: intervals of 39 and 40 us, 2.6 % jitter) keep the samples
at the rate of a least-squares line through the time column; any other jitter is
resampled onto a uniform grid at the mean rate by linear interpolation. Missing or doubled
samples (an interval outside 0.5-1.5 times the median) and a time column that does not
increase are refused. ``"time": null`` with ``fs_hz`` uses the samples as they are at the
nominal rate instead.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from tirenet.errors import FileFormatError, RigFileUnreadable, RigFormatError
from tirenet.sensing.mapping import MAPPING_EXAMPLE, MAPPING_HELP, TIME_UNITS  # re-exported
from tirenet.tire.surfaces import SURFACES

__all__ = ["SCHEMA_VERSION", "RigFormatError", "RigFileUnreadable", "RigMeta", "RigRun", "write_rig", "read_rig",
           "read_csv_table", "TimeBase", "time_base", "MAPPING_EXAMPLE", "MAPPING_HELP", "TIME_UNITS",
           "read_truth", "rig_info", "import_csv", "import_mdf", "load_mapping"]

SCHEMA_VERSION = 1
FORMAT = "tirenet-rig"
CHANNELS = ("radial", "circumferential")
MIN_FS_HZ = 8000.0
_NUM_META = ("speed_mps", "fz_n", "pressure_pa", "slip_ratio", "slip_angle_rad", "tire_radius_m")
_STR_META = ("surface", "tire_id", "source")


@dataclass(frozen=True)
class RigMeta:
    """Metadata of one run (SI)."""

    surface: str
    speed_mps: float
    fz_n: float
    pressure_pa: float
    slip_ratio: float = 0.0
    slip_angle_rad: float = 0.0
    tire_id: str = "unknown"
    tire_radius_m: float = float("nan")
    source: str = ""


@dataclass
class RigRun:
    """One run: two float32 channels, the sample rate and its metadata."""

    run_id: str
    radial: np.ndarray
    circumferential: np.ndarray
    fs_hz: float
    meta: RigMeta = field(repr=False)

    @property
    def duration_s(self) -> float:
        return len(self.radial) / self.fs_hz


def _err(path, run, fld, msg) -> RigFormatError:
    where = f"{path}"
    if run is not None:
        where += f", run {run!r}"
    if fld is not None:
        where += f", field {fld!r}"
    return RigFormatError(f"{where}: {msg}")


def validate_run(run: RigRun, path: str = "<memory>") -> None:
    """Check a run against the schema (same checks as on read)."""
    rid = run.run_id
    if not isinstance(run.fs_hz, (int, float, np.floating, np.integer)) or not math.isfinite(run.fs_hz):
        raise _err(path, rid, "fs_hz", f"sample rate must be a finite number, got {run.fs_hz!r}")
    if run.fs_hz < MIN_FS_HZ:
        raise _err(path, rid, "fs_hz", f"sample rate {run.fs_hz} Hz below {MIN_FS_HZ:.0f} Hz")
    n = None
    for ch in CHANNELS:
        x = getattr(run, ch)
        if not isinstance(x, np.ndarray) or x.ndim != 1:
            raise _err(path, rid, ch, f"expected a 1-D array, got shape {getattr(x, 'shape', None)}")
        if x.dtype != np.float32:
            raise _err(path, rid, ch, f"expected dtype float32, got {x.dtype}")
        if n is not None and len(x) != n:
            raise _err(path, rid, ch, f"length {len(x)} differs from radial length {n}")
        n = len(x)
        if n < 16:
            raise _err(path, rid, ch, f"only {n} samples")
        bad = ~np.isfinite(x)
        if bad.any():
            raise _err(path, rid, ch, f"{int(bad.sum())} NaN/inf samples (first at index "
                       f"{int(np.argmax(bad))})")
    m = run.meta
    if m.surface not in SURFACES:
        raise _err(path, rid, "surface", f"unknown label {m.surface!r}; labels must be "
                   f"catalogue surface names: {', '.join(SURFACES)}")
    for k in _NUM_META:
        val = getattr(m, k)
        if not isinstance(val, (int, float, np.floating, np.integer)):
            raise _err(path, rid, k, f"expected a number, got {val!r}")
        if k != "tire_radius_m" and not math.isfinite(val):
            raise _err(path, rid, k, f"must be finite, got {val}")
    for k in ("speed_mps", "fz_n", "pressure_pa"):
        if getattr(m, k) <= 0:
            raise _err(path, rid, k, f"must be > 0, got {getattr(m, k)}")
    if not (math.isnan(m.tire_radius_m) or (math.isfinite(m.tire_radius_m) and m.tire_radius_m > 0)):
        raise _err(path, rid, "tire_radius_m", f"must be > 0 (or NaN: unknown), got {m.tire_radius_m}")


def _check_run_id(rid, path) -> None:
    """A run id must be a usable HDF5 group name that reads back as itself."""
    if not isinstance(rid, str) or not rid or "/" in rid or "\x00" in rid or rid in (".", "..") \
            or rid != rid.strip():
        raise _err(path, rid, None, "run id must be a non-empty string without '/', NUL or "
                   "surrounding spaces, and not '.' or '..'")


_H5_CORRUPT = (OSError, RuntimeError, KeyError)
"""What h5py raises on a damaged file once it is open (object headers, links, heaps)."""


def _need_file(path: Path, what: str) -> None:
    """``path`` must be an existing file: else ``FileNotFoundError`` ("<what> not found") or,
    for a folder, ``IsADirectoryError`` (both user errors of the command line)."""
    if path.is_dir():
        raise IsADirectoryError(f"{what} is a folder, not a file: {path}")
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found: {path}")


def _open_h5(path: Path, mode: str):
    """``h5py.File(path, mode)``; an unreadable file raises :class:`RigFileUnreadable`."""
    import h5py

    try:
        return h5py.File(path, mode)
    except OSError as exc:  # h5py: signature not found, truncated, superblock, ...
        raise RigFileUnreadable(f"{path}: not a readable HDF5 rig file ({exc})") from None


def _h5(path, fn, *args):
    """``fn(*args)``, an h5py access of an open file: what h5py raises on a damaged object
    header, link or heap (:data:`_H5_CORRUPT`) becomes :class:`RigFileUnreadable`. Only
    h5py calls go through here, so an error of tirenet's own code keeps its type."""
    try:
        return fn(*args)
    except _H5_CORRUPT as exc:
        raise RigFileUnreadable(f"{path}: corrupt HDF5 file ({type(exc).__name__}: {exc})") \
            from None


def _check_header(f, path) -> None:
    fmt = _h5(path, f.attrs.get, "format")
    if isinstance(fmt, bytes):
        try:
            fmt = fmt.decode()
        except UnicodeDecodeError:
            raise _err(path, None, "format", f"not UTF-8 text: {fmt[:40]!r}") from None
    if not isinstance(fmt, str) or fmt != FORMAT:
        raise _err(path, None, "format", f"not a tirenet rig file (format={fmt!r})")
    ver = _h5(path, f.attrs.get, "schema_version")
    if isinstance(ver, np.ndarray) and ver.shape == ():
        ver = ver[()]
    if isinstance(ver, np.generic):
        ver = ver.item()
    if isinstance(ver, bool) or not isinstance(ver, int) or ver != SCHEMA_VERSION:
        raise _err(path, None, "schema_version",
                   f"schema version {ver!r}, this reader supports {SCHEMA_VERSION} (an integer)")


def write_rig(path: str | Path, runs: Iterable[RigRun], *, truths: Mapping[str, Any] | None = None,
              mode: str = "w") -> Path:
    """Write runs (validated first) to an HDF5 rig file; ``mode="a"`` appends.

    Everything is checked before the file is touched: each run (:func:`validate_run`),
    its id (a non-empty group name without ``/``), duplicate ids in ``runs`` and, when
    appending, the existing file (a rig file of this schema, without these ids).

    Raises
    ------
    RigFormatError
        A bad run or id, a duplicate id, or an existing file that is not a rig file.
    """
    import h5py

    path = Path(path)
    if mode not in ("w", "a"):
        raise RigFormatError(f"{path}: mode must be 'w' or 'a', got {mode!r}")
    runs = list(runs)
    seen = set()
    for r in runs:
        if not isinstance(r, RigRun):
            raise RigFormatError(f"{path}: runs must be RigRun objects, got {type(r).__name__}")
        _check_run_id(r.run_id, path)
        if r.run_id in seen:
            raise _err(path, r.run_id, None, "run id given twice")
        seen.add(r.run_id)
        validate_run(r, str(path))
    truth_json = {}
    if truths is not None and not isinstance(truths, Mapping):
        raise RigFormatError(f"{path}: truths must be a mapping of run id to record, got "
                             f"{type(truths).__name__}")
    for rid, tr in (truths or {}).items():
        _check_run_id(rid, path)
        truth_json[rid] = _truth_text(tr, path, rid)
    if mode == "a" and path.exists():
        read_rig(path)   # the file must be a valid rig file (or it would be appended to)
        with _open_h5(path, "r") as f:
            _check_header(f, path)
            g = f.get("runs")
            if g is not None and not isinstance(g, h5py.Group):
                raise _err(path, None, "runs", "/runs is not a group")
            if g is not None:
                dup = sorted(seen & set(g))
                if dup:
                    raise _err(path, dup[0], None, "run id already in file")
            tg = f.get("truth")
            if truths and tg is not None:
                dup = sorted(set(truths) & set(tg))
                if dup:
                    raise _err(path, dup[0], None, "truth record already in file")
    with h5py.File(path, mode) as f:
        f.attrs["format"] = FORMAT
        f.attrs["schema_version"] = SCHEMA_VERSION
        g = f.require_group("runs")
        for r in runs:
            rg = g.create_group(r.run_id)
            rg.create_dataset("radial", data=r.radial, dtype="float32")
            rg.create_dataset("circumferential", data=r.circumferential, dtype="float32")
            rg.attrs["fs_hz"] = float(r.fs_hz)
            for k, val in asdict(r.meta).items():
                rg.attrs[k] = val
        if truths:
            tg = f.require_group("truth")
            for rid, text in truth_json.items():
                tg.create_group(rid).attrs["json"] = text
    return path


def _json_scalar(obj):
    """``json.dumps`` ``default``: a numpy scalar as its Python value; anything else refused."""
    if isinstance(obj, np.generic) and obj.shape == () and obj.dtype.kind in "biuf":
        return obj.item()
    raise TypeError(f"{type(obj).__name__} {obj!r:.60} is not JSON serialisable")


def _truth_text(tr, path, rid) -> str:
    """The JSON text of one truth record (a mapping, or an object with ``to_dict``)."""
    try:
        d = tr.to_dict() if hasattr(tr, "to_dict") else dict(tr)
    except (TypeError, ValueError):
        raise _err(path, rid, "truth", f"a truth record must be a mapping (or have to_dict), "
                   f"got {type(tr).__name__}") from None
    if not isinstance(d, Mapping):
        raise _err(path, rid, "truth", f"to_dict() must return a mapping, got {type(d).__name__}")
    try:
        return json.dumps(d, default=_json_scalar)
    except (TypeError, ValueError, RecursionError) as exc:
        raise _err(path, rid, "truth", f"not JSON serialisable ({exc})") from None


def _attr(rg, name, path, rid):
    if not _h5(path, rg.attrs.__contains__, name):
        raise _err(path, rid, name, "missing attribute")
    try:
        val = rg.attrs[name]
    except UnicodeDecodeError as exc:  # h5py decodes UTF-8 string attributes on access
        raise _err(path, rid, name, f"not UTF-8 text ({exc})") from None
    except OSError as exc:
        raise RigFileUnreadable(f"{path}, run {rid!r}, field {name!r}: cannot be read ({exc})") \
            from None
    except (RuntimeError, KeyError, ValueError, TypeError) as exc:
        # h5py on a damaged attribute heap or type message (e.g. a flipped bit in a float
        # type's precision: "Insufficient precision in available types")
        raise RigFileUnreadable(f"{path}, run {rid!r}, field {name!r}: cannot be read "
                                f"({type(exc).__name__}: {exc})") from None
    if isinstance(val, bytes):
        try:
            val = val.decode()
        except UnicodeDecodeError:
            raise _err(path, rid, name, f"not UTF-8 text: {val[:40]!r}") from None
    if isinstance(val, np.generic):
        val = val.item()
    return val


def read_rig(path: str | Path, runs: Iterable[str] | None = None) -> list[RigRun]:
    """Read and validate a rig file; returns its runs (all, or those named).

    Raises
    ------
    FileNotFoundError
        No such file.
    RigFileUnreadable
        Not an HDF5 file, or a corrupt / truncated one (h5py's ``OSError``, with the file
        name); a ``RigFormatError`` and an ``OSError``.
    RigFormatError
        Anything that does not follow the schema (the message names run and field).
    """
    path = Path(path)
    _need_file(path, "rig file")
    with _open_h5(path, "r") as f:
        return _read_runs(f, path, runs)  # its h5py calls go through _h5


def _read_runs(f, path: Path, runs) -> list[RigRun]:
    import h5py

    out = []
    _check_header(f, path)
    if not _h5(path, f.__contains__, "runs"):
        raise _err(path, None, "runs", "no /runs group")
    runs_g = _h5(path, f.__getitem__, "runs")
    if not isinstance(runs_g, h5py.Group):
        raise _err(path, None, "runs", f"/runs must be a group, got a {type(runs_g).__name__}")
    if runs is None:
        names = _h5(path, list, runs_g)
    elif isinstance(runs, str):
        raise RigFormatError(f"{path}: runs must be a list of run ids, got the string {runs!r}")
    else:
        names = list(runs)
    for rid in names:
        if not isinstance(rid, str) or not _h5(path, runs_g.__contains__, rid):
            raise _err(path, rid, None, "no such run")
        rg = _h5(path, runs_g.__getitem__, rid)
        if not isinstance(rg, h5py.Group):
            raise _err(path, rid, None, f"a run must be a group, got a {type(rg).__name__}")
        arrs = {}
        for ch in CHANNELS:
            if not _h5(path, rg.__contains__, ch):
                raise _err(path, rid, ch, "missing channel")
            ds = _h5(path, rg.__getitem__, ch)
            if not isinstance(ds, h5py.Dataset):
                raise _err(path, rid, ch, f"a channel must be a dataset, got a "
                           f"{type(ds).__name__}")
            dtype, ndim, shape = _h5(path, lambda d: (d.dtype, d.ndim, d.shape), ds)
            if dtype != np.float32:
                raise _err(path, rid, ch, f"expected dtype float32, got {dtype}")
            if ndim != 1:
                raise _err(path, rid, ch, f"expected shape (n,), got {shape}")
            try:
                arrs[ch] = ds[()]
            except OSError as exc:  # truncated / corrupt data blocks
                raise RigFileUnreadable(f"{path}, run {rid!r}, field {ch!r}: samples cannot "
                                        f"be read ({exc})") from None
            except (RuntimeError, KeyError) as exc:  # h5py on a damaged object
                raise RigFileUnreadable(f"{path}: corrupt HDF5 file ({type(exc).__name__}: "
                                        f"{exc})") from None
        if not _h5(path, rg.attrs.__contains__, "fs_hz"):
            raise _err(path, rid, "fs_hz", "missing sample rate")
        fs = _attr(rg, "fs_hz", path, rid)
        if isinstance(fs, bool) or not isinstance(fs, (int, float)):
            raise _err(path, rid, "fs_hz", f"sample rate must be a number, got {fs!r}")
        kw: dict[str, Any] = {}
        for k in _STR_META:
            if k == "surface" or _h5(path, rg.attrs.__contains__, k):
                val = _attr(rg, k, path, rid)
                if not isinstance(val, (str, int, float)) or isinstance(val, bool):
                    raise _err(path, rid, k, f"expected a string, got {val!r}")
                kw[k] = str(val)
            else:
                kw[k] = ""
        for k in _NUM_META:
            if _h5(path, rg.attrs.__contains__, k):
                kw[k] = _attr(rg, k, path, rid)
            elif k in ("speed_mps", "fz_n", "pressure_pa"):
                raise _err(path, rid, k, "missing attribute")
        if not kw["tire_id"]:
            kw["tire_id"] = "unknown"
        run = RigRun(rid, arrs["radial"], arrs["circumferential"], fs, RigMeta(**kw))
        validate_run(run, str(path))
        out.append(run)
    return out


def read_truth(path: str | Path) -> dict[str, dict]:
    """The optional simulator truth records (scoring/tests only).

    Raises
    ------
    FileNotFoundError, RigFileUnreadable, RigFormatError
        No such file; not a readable HDF5 file; a ``/truth`` entry that is not a group
        with a ``json`` attribute holding a JSON object.
    """
    path = Path(path)
    _need_file(path, "rig file")
    with _open_h5(path, "r") as f:
        return _read_truths(f, path)  # its h5py calls go through _h5


def _read_truths(f, path: Path) -> dict[str, dict]:
    import h5py

    if not _h5(path, f.__contains__, "truth"):
        return {}
    tg = _h5(path, f.__getitem__, "truth")
    if not isinstance(tg, h5py.Group):
        raise _err(path, None, "truth", "/truth must be a group")
    out = {}
    for k, g in _h5(path, lambda t: list(t.items()), tg):
        if not isinstance(g, h5py.Group):
            raise _err(path, k, "truth", "a truth record must be a group")
        text = _attr(g, "json", path, k)
        if not isinstance(text, str):
            raise _err(path, k, "truth", f"'json' must be a string, got {type(text).__name__}")
        try:
            d = json.loads(text)
        except (json.JSONDecodeError, RecursionError) as exc:
            raise _err(path, k, "truth", f"invalid JSON ({exc})") from None
        if not isinstance(d, dict):
            raise _err(path, k, "truth", f"expected a JSON object, got {type(d).__name__}")
        out[k] = d
    return out


def rig_info(path: str | Path) -> str:
    """Validate a file and return a one-line-per-run summary."""
    runs = read_rig(path)
    lines = [f"{path}: {len(runs)} run(s), schema {SCHEMA_VERSION}"]
    for r in runs:
        m = r.meta
        lines.append(f"  {r.run_id}: {m.surface}, {m.speed_mps * 3.6:.1f} km/h, Fz {m.fz_n:.0f} N, "
                     f"p {m.pressure_pa / 1e5:.2f} bar, slip {m.slip_ratio:+.3f}, "
                     f"alpha {np.rad2deg(m.slip_angle_rad):+.2f} deg, tire {m.tire_id}, "
                     f"fs {r.fs_hz:.0f} Hz, {r.duration_s:.3f} s")
    return "\n".join(lines)


# ---- import -----------------------------------------------------------------------------
_MAPPING_KEYS = ("radial", "circumferential", "scale", "time", "time_unit", "fs_hz")


def _positive_number(val, what: str, src) -> float:
    if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
        raise RigFormatError(f"{src}: {what} must be a number, got {val!r}")
    x = float(val)
    if not (math.isfinite(x) and x > 0):
        raise RigFormatError(f"{src}: {what} must be finite and > 0, got {val!r}")
    return x


def load_mapping(mapping: Mapping | str | Path) -> dict:
    """A channel mapping from a dict or a JSON file (see module docstring), validated.

    Raises
    ------
    FileNotFoundError
        No such mapping file.
    RigFormatError
        Not UTF-8 JSON, not an object, a missing or non-string channel name, a ``scale``
        that is not a finite non-zero number (or a dict of them per channel), an
        ``fs_hz`` that is not a finite positive number, a ``time`` that is not a column
        name (or null/false), a ``time_unit`` not in :data:`TIME_UNITS`, or an unknown key.
    """
    src = "channel mapping"
    if isinstance(mapping, (str, Path)):
        p = Path(mapping)
        src = f"mapping file {p}"
        _need_file(p, "mapping file")
        try:
            mapping = json.loads(p.read_bytes().decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise RigFormatError(f"{src}: not UTF-8 text ({exc})") from None
        except (json.JSONDecodeError, RecursionError) as exc:
            raise RigFormatError(f"{src}: invalid JSON ({exc})") from None
    if not isinstance(mapping, Mapping):
        raise RigFormatError(f"{src}: must be a JSON object (a dict) with 'radial' and "
                             f"'circumferential', got {type(mapping).__name__}")
    m = dict(mapping)
    for ch in CHANNELS:
        if ch not in m or not isinstance(m[ch], str) or not m[ch]:
            raise RigFormatError(f"{src}: needs a channel name (a string) for {ch!r} "
                                 f"(got keys {sorted(map(str, m))})")
    unknown = sorted(str(k) for k in m if k not in _MAPPING_KEYS)
    if unknown:
        raise RigFormatError(f"{src}: unknown key(s) {unknown}; known: {list(_MAPPING_KEYS)}")
    if "scale" in m:
        s = m["scale"]
        per = s.items() if isinstance(s, Mapping) else [(None, s)]
        for scale_ch, val in per:
            if scale_ch is not None and scale_ch not in CHANNELS:
                raise RigFormatError(f"{src}: 'scale' names unknown channel {scale_ch!r}; "
                                     f"known: {list(CHANNELS)}")
            what = "'scale'" if scale_ch is None else f"'scale' of {scale_ch!r}"
            if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
                raise RigFormatError(f"{src}: {what} must be a number, got {val!r}")
            if not (math.isfinite(float(val)) and float(val) != 0):
                raise RigFormatError(f"{src}: {what} must be finite and non-zero, got {val!r}")
    if "fs_hz" in m:
        _positive_number(m["fs_hz"], "'fs_hz'", src)
    t = m.get("time")
    if t not in (None, False, "") and not isinstance(t, str):
        raise RigFormatError(f"{src}: 'time' must be a column name or null, got {t!r}")
    unit = m.get("time_unit", "s")
    if not isinstance(unit, str) or unit not in TIME_UNITS:
        raise RigFormatError(f"{src}: 'time_unit' must be one of {list(TIME_UNITS)}, got {unit!r}")
    return m


def _scale(m, ch):
    s = m.get("scale", 1.0)
    if isinstance(s, Mapping):
        s = s.get(ch, 1.0)
    return float(s)


UNIFORM_JITTER = 0.01
"""Largest relative deviation of a sample interval from the median for a uniform time base."""
GAP_FACTOR = 1.5
"""An interval beyond this multiple of the median (or below half of it) is a gap or a doubled sample."""


@dataclass(frozen=True)
class TimeBase:
    """What :func:`time_base` made of a time column.

    Attributes
    ----------
    fs_hz : float
        Sample rate of the run [Hz].
    jitter : float
        Largest ``|dt - median(dt)| / median(dt)`` of the time column [-].
    grid_s : numpy.ndarray or None
        Uniform sample times [s] the channels are to be interpolated to (:meth:`apply`),
        or None when the samples are kept as they are.
    note : str or None
        What was done, for the user (None for a uniform time base).
    """

    fs_hz: float
    jitter: float
    grid_s: np.ndarray | None = None
    note: str | None = None

    def apply(self, t_s: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The channel ``x`` sampled at times ``t_s`` [s] on this time base."""
        if self.grid_s is None:
            return np.asarray(x, dtype=float)
        return np.interp(self.grid_s, t_s, np.asarray(x, dtype=float))


def time_base(t_s: np.ndarray, src: str) -> TimeBase:
    """The sample rate of a time column, accepting a logger's jitter (see the module docstring).

    Parameters
    ----------
    t_s : numpy.ndarray
        Time of each sample [s], shape (n,).
    src : str
        The file, for the messages.

    Returns
    -------
    TimeBase
        Uniform (jitter <= 1 %): ``fs_hz = 1 / median(dt)``, samples kept. Rounded time stamps
        (a few distinct intervals, every time within one rounding step of a straight line):
        ``fs_hz`` from the least-squares line, samples kept, with a note. Other jitter: the
        mean rate, ``grid_s`` set (linear interpolation), with a note.

    Raises
    ------
    RigFormatError
        Fewer than two samples, a time column that is not finite and strictly increasing,
        or an interval outside 0.5-1.5 times the median (missing or doubled samples); the
        message says that ``"time": null`` with ``fs_hz`` replaces the column.
    """
    instead = ("; or set \"time\": null and give the nominal \"fs_hz\" in the mapping to use "
               "the samples as they are")
    t = np.asarray(t_s, dtype=float)
    dt = np.diff(t)
    if len(dt) < 1 or not np.all(np.isfinite(dt)):
        raise RigFormatError(f"{src}: time base not finite (or fewer than two samples){instead}")
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise RigFormatError(f"{src}: time base not strictly increasing (sample {i + 1}: "
                             f"{float(t[i + 1])!r} s after {float(t[i])!r} s){instead}")
    med = float(np.median(dt))
    jitter = float(np.max(np.abs(dt - med)) / med)
    if jitter <= UNIFORM_JITTER:
        return TimeBase(1.0 / med, jitter)
    if dt.max() > GAP_FACTOR * med or dt.min() < med / 2.0:
        i = int(np.argmax((dt > GAP_FACTOR * med) | (dt < med / 2.0)))
        raise RigFormatError(
            f"{src}: time base has a gap or a doubled sample: interval {dt[i] * 1e6:.3f} us at "
            f"sample {i + 1}, median {med * 1e6:.3f} us (tirenet accepts 0.5-1.5 times the "
            f"median and resamples jitter within it; it does not bridge missing samples): "
            f"split the recording there{instead}")
    k = np.arange(len(t), dtype=float)
    slope, t0 = np.polyfit(k, t, 1)
    resid = t - (t0 + slope * k)
    fs = 1.0 / float(slope)
    steps = np.unique(np.round(dt / med, 6)) * med          # distinct intervals
    quantum = float(np.min(np.diff(steps))) if 1 < len(steps) <= 16 else 0.0
    us = 1e6
    if quantum > 0 and float(np.max(np.abs(resid))) <= quantum:
        return TimeBase(fs, jitter, None, (
            f"time column jitter {jitter:.1%} (largest |interval - median| / median, median "
            f"{med * us:.3f} us) in steps of {quantum * us:.3g} us: time stamps rounded to the "
            f"logger's resolution; samples kept, at {fs:.2f} Hz from a least-squares line through "
            f"the time column (largest residual {np.max(np.abs(resid)) * us:.3g} us)"))
    n_grid = int(np.floor((t[-1] - t[0]) * fs + 1e-6)) + 1
    grid = t[0] + np.arange(n_grid) / fs
    return TimeBase(fs, jitter, grid, (
        f"time column jitter {jitter:.1%} (largest |interval - median| / median, median "
        f"{med * us:.3f} us; largest deviation from uniform sampling {np.max(np.abs(resid)) * us:.3g} us): "
        f"resampled onto a uniform {fs:.2f} Hz grid (the mean rate) by linear interpolation, "
        f"{len(t)} -> {n_grid} samples{instead.replace('; or', '. Or')}"))


def _make_run(run_id, r, c, fs, meta_kw, src) -> RigRun:
    unknown = sorted(set(meta_kw) - {f for f in RigMeta.__dataclass_fields__})
    if unknown:
        raise RigFormatError(f"{src}: unknown metadata {unknown}; known: "
                             f"{list(RigMeta.__dataclass_fields__)}")
    missing = [k for k in ("surface", "speed_mps", "fz_n", "pressure_pa") if k not in meta_kw]
    if missing:
        raise RigFormatError(f"{src}: metadata {missing} missing (keyword arguments)")
    _check_run_id(run_id, src)
    meta = RigMeta(source=meta_kw.pop("source", src), **meta_kw)
    run = RigRun(run_id, np.asarray(r, dtype=np.float32), np.asarray(c, dtype=np.float32),
                 float(fs), meta)
    validate_run(run, src)
    return run


def read_csv_table(path: str | Path, what: str = "CSV file",
                   error: type[FileFormatError] = RigFormatError) -> tuple[list[str], np.ndarray]:
    """A CSV table: a header row of column names over comma-separated numbers, read once.

    Parameters
    ----------
    path : str or pathlib.Path
    what : str
        What the file is, for the messages (``"CSV file"``).
    error : type
        The :class:`~tirenet.errors.FileFormatError` subclass raised for a malformed file.

    Returns
    -------
    header : list of str
        Column names (surrounding spaces and quotes removed).
    data : numpy.ndarray
        Shape (n_rows, n_columns), n_rows >= 1.

    Raises
    ------
    FileNotFoundError, IsADirectoryError
        No such file / a folder.
    FileFormatError
        (of type ``error``) not UTF-8, no data rows, non-numeric cells, or rows of another
        length than the header; the message names the file.
    """
    path = Path(path)
    _need_file(path, what)
    try:
        with open(path, encoding="utf-8") as fh:
            header = [h.strip().strip('"') for h in fh.readline().strip().split(",")]
            data = np.loadtxt(fh, delimiter=",", ndmin=2)
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text ({exc})") from None
    except ValueError as exc:  # numpy: a non-numeric cell or a ragged row (names the line)
        raise error(f"{path}: not a comma-separated table of numbers under the header "
                    f"({exc})") from None
    if data.shape[0] == 0 or data.size == 0:
        raise error(f"{path}: no data rows under the header")
    if data.shape[1] != len(header):
        raise error(f"{path}: rows have {data.shape[1]} column(s), the header "
                    f"{len(header)} ({', '.join(header)}); the separator must be ','")
    return header, data


def _with_note(meta: dict, note: str | None, notes: list[str] | None, src: str) -> dict:
    """Record a time-base note in the run's ``source`` and in ``notes``."""
    if note is None:
        return meta
    if notes is not None:
        notes.append(note)
    return {**meta, "source": f"{meta.get('source') or src} (import: {note})"}


def import_csv(path: str | Path, mapping: Mapping | str | Path, *, run_id: str | None = None,
               notes: list[str] | None = None, **meta) -> RigRun:
    """Import a CSV file (header row of column names, comma-separated numbers) as a run.

    ``meta``: ``surface``, ``speed_mps``, ``fz_n``, ``pressure_pa`` and optionally the
    other :class:`RigMeta` fields. ``notes``, if given, receives what the import did to a
    jittery time column (:func:`time_base`); the run's ``meta.source`` records it too.

    Raises
    ------
    FileNotFoundError
        No such file.
    RigFormatError
        Not UTF-8, no data rows, non-numeric cells, rows of another length than the
        header, a missing column, a bad mapping or bad metadata (the message names the file).
    """
    path = Path(path)
    m = load_mapping(mapping)
    header, data = read_csv_table(path, "CSV file", RigFormatError)
    cols = {h: i for i, h in enumerate(header)}

    def col(name):
        if name not in cols:
            raise RigFormatError(f"{path}: column {name!r} not found (columns: {', '.join(header)})")
        return data[:, cols[name]]

    r = col(m["radial"]) * _scale(m, "radial")
    c = col(m["circumferential"]) * _scale(m, "circumferential")
    note = None
    if m.get("time"):
        t = col(m["time"]) * TIME_UNITS[m.get("time_unit", "s")]
        tb = time_base(t, str(path))
        _check_fs(m, tb.fs_hz, path)
        r, c, fs, note = tb.apply(t, r), tb.apply(t, c), tb.fs_hz, tb.note
    elif "fs_hz" in m:
        fs = float(m["fs_hz"])
    else:
        raise RigFormatError(f"{path}: no sample rate: give 'fs_hz' or a 'time' column in the mapping")
    return _make_run(run_id or path.stem, r, c, fs, _with_note(dict(meta), note, notes, str(path)),
                     str(path))


def _check_fs(m: Mapping, fs: float, path) -> None:
    if "fs_hz" in m and abs(float(m["fs_hz"]) - fs) > 0.01 * fs:
        raise RigFormatError(f"{path}: mapping fs_hz {m['fs_hz']} disagrees with time column ({fs:.1f} Hz)")


def import_mdf(path: str | Path, mapping: Mapping | str | Path, *, run_id: str | None = None,
               notes: list[str] | None = None, **meta) -> RigRun:
    """Import an ASAM MDF (v3/v4) file via asammdf; the sample rate comes from the channel
    time stamps (or ``fs_hz`` in the mapping if they are absent); jittery time stamps are
    handled as a CSV time column (:func:`time_base`; ``notes`` as in :func:`import_csv`).

    Raises
    ------
    FileNotFoundError
        No such file.
    RigFileUnreadable
        asammdf cannot open or read it (empty, garbage, truncated: its ``MdfException``
        or ``OSError``/``ValueError``, with the file name).
    RigFormatError
        A missing channel, channels of different lengths, a bad mapping or metadata.
    """
    from tirenet.extras import require

    require("asammdf", "MDF import")   # MissingExtraError (an ImportError) naming tirenet[mdf]
    from asammdf import MDF
    from asammdf.blocks.utils import MdfException

    path = Path(path)
    m = load_mapping(mapping)
    _need_file(path, "MDF file")
    # asammdf reports unreadable files with its MdfException, or with the OSError /
    # ValueError / struct.error of the block it failed to parse
    import struct

    unreadable = (MdfException, OSError, ValueError, struct.error, EOFError)
    try:
        mdf = MDF(str(path))
    except unreadable as exc:
        raise RigFileUnreadable(f"{path}: not a readable MDF file ({type(exc).__name__}: {exc})") \
            from None
    try:
        sigs = {}
        names = set(mdf.channels_db)
        for ch in CHANNELS:
            name = m[ch]
            if name not in names:
                raise RigFormatError(f"{path}: channel {name!r} (for {ch}) not found; channels: "
                                     f"{', '.join(sorted(n for n in names if not n.startswith('t')))}")
            try:
                sigs[ch] = mdf.get(name)
            except unreadable as exc:
                raise RigFileUnreadable(f"{path}: channel {name!r} cannot be read "
                                        f"({type(exc).__name__}: {exc})") from None
    finally:
        mdf.close()
    r, c = sigs["radial"], sigs["circumferential"]
    if len(r.samples) != len(c.samples):
        raise RigFormatError(f"{path}: radial and circumferential channels differ in length")
    if r.samples.dtype.kind not in "iuf" or c.samples.dtype.kind not in "iuf":
        raise RigFormatError(f"{path}: channels must hold numbers, got {r.samples.dtype} and "
                             f"{c.samples.dtype}")
    rx = r.samples.astype(float) * _scale(m, "radial")
    cx = c.samples.astype(float) * _scale(m, "circumferential")
    note = None
    if len(r.timestamps) > 1:
        t = np.asarray(r.timestamps, dtype=float)
        tb = time_base(t, str(path))
        rx, cx, fs, note = tb.apply(t, rx), tb.apply(t, cx), tb.fs_hz, tb.note
    elif "fs_hz" in m:
        fs = float(m["fs_hz"])
    else:
        raise RigFormatError(f"{path}: no time stamps and no 'fs_hz' in the mapping")
    return _make_run(run_id or path.stem, rx, cx, fs, _with_note(dict(meta), note, notes, str(path)),
                     str(path))
