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
wrong dtype/shape, wrong schema version).

Import from your own rigs with :func:`import_csv` / :func:`import_mdf` and a channel
mapping (a dict or a JSON file)::

    {"radial": "AccZ", "circumferential": "AccX",      # channel / column names
     "scale": 9.80665,                                   # optional: multiply (g -> m/s^2)
     "time": "t",                                        # optional: time column / none
     "fs_hz": 25600}                                     # optional if a time base exists

``scale`` may be a number or a dict per channel.  Metadata (surface, speed, ...) are
passed as keyword arguments of the import functions.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from tirenet.tire.surfaces import SURFACES

__all__ = ["SCHEMA_VERSION", "RigFormatError", "RigMeta", "RigRun", "write_rig", "read_rig",
           "read_truth", "rig_info", "import_csv", "import_mdf", "load_mapping"]

SCHEMA_VERSION = 1
FORMAT = "tirenet-rig"
CHANNELS = ("radial", "circumferential")
MIN_FS_HZ = 8000.0
_NUM_META = ("speed_mps", "fz_n", "pressure_pa", "slip_ratio", "slip_angle_rad", "tire_radius_m")
_STR_META = ("surface", "tire_id", "source")


class RigFormatError(ValueError):
    """A rig file or run is malformed; the message names file, run and field."""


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


def write_rig(path: str | Path, runs: Iterable[RigRun], *, truths: Mapping[str, object] | None = None,
              mode: str = "w") -> Path:
    """Write runs (validated first) to an HDF5 rig file; ``mode="a"`` appends."""
    import h5py

    path = Path(path)
    runs = list(runs)
    for r in runs:
        validate_run(r, str(path))
    with h5py.File(path, mode) as f:
        f.attrs["format"] = FORMAT
        f.attrs["schema_version"] = SCHEMA_VERSION
        g = f.require_group("runs")
        for r in runs:
            if r.run_id in g:
                raise _err(path, r.run_id, None, "run id already in file")
            rg = g.create_group(r.run_id)
            rg.create_dataset("radial", data=r.radial, dtype="float32")
            rg.create_dataset("circumferential", data=r.circumferential, dtype="float32")
            rg.attrs["fs_hz"] = float(r.fs_hz)
            for k, val in asdict(r.meta).items():
                rg.attrs[k] = val
        if truths:
            tg = f.require_group("truth")
            for rid, tr in truths.items():
                d = tr.to_dict() if hasattr(tr, "to_dict") else dict(tr)
                tg.create_group(rid).attrs["json"] = json.dumps(d)
    return path


def _attr(rg, name, path, rid):
    if name not in rg.attrs:
        raise _err(path, rid, name, "missing attribute")
    val = rg.attrs[name]
    if isinstance(val, bytes):
        val = val.decode()
    if isinstance(val, np.generic):
        val = val.item()
    return val


def read_rig(path: str | Path, runs: Iterable[str] | None = None) -> list[RigRun]:
    """Read and validate a rig file; returns its runs (all, or those named)."""
    import h5py

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"rig file not found: {path}")
    out = []
    with h5py.File(path, "r") as f:
        fmt = f.attrs.get("format")
        fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
        if fmt != FORMAT:
            raise _err(path, None, "format", f"not a tirenet rig file (format={fmt!r})")
        ver = f.attrs.get("schema_version")
        if ver is None or int(ver) != SCHEMA_VERSION:
            raise _err(path, None, "schema_version",
                       f"schema version {ver!r}, this reader supports {SCHEMA_VERSION}")
        if "runs" not in f:
            raise _err(path, None, "runs", "no /runs group")
        names = list(f["runs"]) if runs is None else list(runs)
        for rid in names:
            if rid not in f["runs"]:
                raise _err(path, rid, None, "no such run")
            rg = f["runs"][rid]
            arrs = {}
            for ch in CHANNELS:
                if ch not in rg:
                    raise _err(path, rid, ch, "missing channel")
                ds = rg[ch]
                if ds.dtype != np.float32:
                    raise _err(path, rid, ch, f"expected dtype float32, got {ds.dtype}")
                if ds.ndim != 1:
                    raise _err(path, rid, ch, f"expected shape (n,), got {ds.shape}")
                arrs[ch] = ds[()]
            if "fs_hz" not in rg.attrs:
                raise _err(path, rid, "fs_hz", "missing sample rate")
            fs = _attr(rg, "fs_hz", path, rid)
            if not isinstance(fs, (int, float)):
                raise _err(path, rid, "fs_hz", f"sample rate must be a number, got {fs!r}")
            kw = {}
            for k in _STR_META:
                kw[k] = str(_attr(rg, k, path, rid)) if (k == "surface" or k in rg.attrs) else ""
            for k in _NUM_META:
                if k in rg.attrs:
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
    """The optional simulator truth records (scoring/tests only)."""
    import h5py

    with h5py.File(path, "r") as f:
        if "truth" not in f:
            return {}
        return {k: json.loads(g.attrs["json"]) for k, g in f["truth"].items()}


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
def load_mapping(mapping: Mapping | str | Path) -> dict:
    """A channel mapping from a dict or a JSON file (see module docstring)."""
    if isinstance(mapping, (str, Path)):
        p = Path(mapping)
        try:
            mapping = json.loads(p.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"mapping file {p}: invalid JSON ({exc})") from None
    m = dict(mapping)
    for ch in CHANNELS:
        if ch not in m or not isinstance(m[ch], str):
            raise ValueError(f"channel mapping needs a channel name for {ch!r} "
                             f"(got keys {sorted(m)})")
    return m


def _scale(m, ch):
    s = m.get("scale", 1.0)
    if isinstance(s, Mapping):
        s = s.get(ch, 1.0)
    return float(s)


def _fs_from_time(t: np.ndarray, src: str) -> float:
    dt = np.diff(np.asarray(t, dtype=float))
    if len(dt) < 1 or np.any(dt <= 0):
        raise ValueError(f"{src}: time base not strictly increasing")
    med = float(np.median(dt))
    if np.max(np.abs(dt - med)) > 0.01 * med:
        raise ValueError(f"{src}: time base not uniform (sample interval varies by "
                         f"{np.max(np.abs(dt - med)) / med:.1%}); resample first")
    return 1.0 / med


def _make_run(run_id, r, c, fs, meta_kw, src) -> RigRun:
    meta = RigMeta(source=meta_kw.pop("source", src), **meta_kw)
    run = RigRun(run_id, np.asarray(r, dtype=np.float32), np.asarray(c, dtype=np.float32),
                 float(fs), meta)
    validate_run(run, src)
    return run


def import_csv(path: str | Path, mapping: Mapping | str | Path, *, run_id: str | None = None,
               **meta) -> RigRun:
    """Import a CSV file (header row of column names) as a run.

    ``meta``: ``surface``, ``speed_mps``, ``fz_n``, ``pressure_pa`` and optionally the
    other :class:`RigMeta` fields.
    """
    path = Path(path)
    m = load_mapping(mapping)
    with open(path, newline="") as fh:
        header = fh.readline().strip().split(",")
    header = [h.strip().strip('"') for h in header]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    cols = {h: i for i, h in enumerate(header)}

    def col(name):
        if name not in cols:
            raise ValueError(f"{path}: column {name!r} not found (columns: {', '.join(header)})")
        return data[:, cols[name]]

    r = col(m["radial"]) * _scale(m, "radial")
    c = col(m["circumferential"]) * _scale(m, "circumferential")
    if m.get("time"):
        fs = _fs_from_time(col(m["time"]), str(path))
        if "fs_hz" in m and abs(float(m["fs_hz"]) - fs) > 0.01 * fs:
            raise ValueError(f"{path}: mapping fs_hz {m['fs_hz']} disagrees with time column ({fs:.1f} Hz)")
    elif "fs_hz" in m:
        fs = float(m["fs_hz"])
    else:
        raise ValueError(f"{path}: no sample rate: give 'fs_hz' or a 'time' column in the mapping")
    return _make_run(run_id or path.stem, r, c, fs, dict(meta), str(path))


def import_mdf(path: str | Path, mapping: Mapping | str | Path, *, run_id: str | None = None,
               **meta) -> RigRun:
    """Import an ASAM MDF (v3/v4) file via asammdf; the sample rate comes from the channel
    time stamps (or ``fs_hz`` in the mapping if they are absent)."""
    try:
        from asammdf import MDF
    except ImportError as exc:  # pragma: no cover
        raise ImportError("MDF import needs asammdf: pip install 'tirenet[mdf]'") from exc
    path = Path(path)
    m = load_mapping(mapping)
    mdf = MDF(str(path))
    try:
        sigs = {}
        names = set(mdf.channels_db)
        for ch in CHANNELS:
            name = m[ch]
            if name not in names:
                raise ValueError(f"{path}: channel {name!r} (for {ch}) not found; channels: "
                                 f"{', '.join(sorted(n for n in names if not n.startswith('t')))}")
            sigs[ch] = mdf.get(name)
    finally:
        mdf.close()
    r, c = sigs["radial"], sigs["circumferential"]
    if len(r.samples) != len(c.samples):
        raise ValueError(f"{path}: radial and circumferential channels differ in length")
    if len(r.timestamps) > 1:
        fs = _fs_from_time(r.timestamps, str(path))
    elif "fs_hz" in m:
        fs = float(m["fs_hz"])
    else:
        raise ValueError(f"{path}: no time stamps and no 'fs_hz' in the mapping")
    return _make_run(run_id or path.stem, r.samples.astype(float) * _scale(m, "radial"),
                     c.samples.astype(float) * _scale(m, "circumferential"), fs,
                     dict(meta), str(path))
