"""``tirenet rig ...``: simulate, import and inspect intelligent-tire rig files.

The lead wires it into :mod:`tirenet.cli` with :func:`add_rig_parser`; :func:`main`
(``main(argv)``) runs it stand-alone (tests, ``python -m tirenet.sensing.cli``).
Exit codes: 0 ok, 2 bad input (missing/invalid file, bad option values).
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

__all__ = ["add_rig_parser", "build_parser", "main"]


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _names(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def _err(msg: str) -> int:
    from tirenet.clikit import report_error

    return report_error(msg)


def _positives(text: str) -> list[float]:
    vals = _floats(text)
    if not vals or not all(_finite_pos(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected comma-separated finite numbers > 0, got {text!r}")
    return vals


def _finites(text: str) -> list[float]:
    import math

    vals = _floats(text)
    if not vals or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected comma-separated finite numbers, got {text!r}")
    return vals


def _finite_pos(v: float) -> bool:
    import math

    return math.isfinite(v) and v > 0




def _cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np
    from tqdm.auto import tqdm

    from tirenet.sensing.rig import TIRES, RunConditions, simulate_run
    from tirenet.sensing.rigdata import write_rig
    from tirenet.tire.surfaces import SURFACES

    bad = [s for s in args.surfaces if s not in SURFACES]
    if bad:
        return _err(f"unknown surface(s) {bad}; known: {', '.join(SURFACES)}")
    if args.tire not in TIRES:
        return _err(f"unknown tire {args.tire!r}; known: {', '.join(TIRES)}")
    if args.runs < 1 or args.revolutions < 1:
        return _err("--runs and --revolutions must be >= 1")
    out = Path(args.out)
    if out.exists() and not args.overwrite:
        return _err(f"{out} exists (use --overwrite)")
    grid = list(itertools.product(args.surfaces, args.speeds, args.loads, args.pressures,
                                  args.slips, range(args.runs)))
    rng = np.random.default_rng(args.seed)
    runs, truths = [], {}
    for i, (s, kmh, fz, bar, sr, _k) in enumerate(tqdm(grid, desc="rig simulate",
                                                       disable=args.quiet)):
        cond = RunConditions(s, kmh / 3.6, fz_n=fz, pressure_pa=bar * 1e5, slip_ratio=sr,
                             slip_angle_rad=float(np.deg2rad(args.slip_angle)),
                             tire=TIRES[args.tire])
        rid = f"r{i:05d}_{s}_{kmh:g}kmh"
        run, tr = simulate_run(cond, rng, n_rev=args.revolutions, fs_hz=args.fs,
                               nuisance=not args.no_nuisance, run_id=rid)
        runs.append(run)
        truths[rid] = tr
    write_rig(out, runs, truths=None if args.no_truth else truths)
    print(f"wrote {len(runs)} run(s) to {out}")
    return 0


MDF_SUFFIXES = (".mf4", ".mdf", ".mf3", ".dat")
"""File name endings read as ASAM MDF (every other file given is read as CSV)."""

META_COLUMNS = {"surface": str, "speed_kmh": float, "fz_n": float, "pressure_bar": float,
                "slip_ratio": float, "slip_angle_deg": float, "tire_id": str,
                "tire_radius_m": float, "source": str, "run_id": str}
"""Columns of a ``--meta`` table (besides ``file``), as the options of the same meaning."""

_REQUIRED_META = {"surface": "--surface", "speed_kmh": "--speed-kmh", "fz_n": "--fz",
                  "pressure_bar": "--pressure-bar"}


def _recordings(args: argparse.Namespace) -> list[tuple[Path, str]]:
    """The recordings to import, each with its kind ("csv" or "mdf"), in the order given
    (a folder: its CSV and MDF files, sorted by name)."""
    items: list[tuple[Path, str | None]] = [(Path(f), "csv") for f in args.csv or []]
    items += [(Path(f), "mdf") for f in args.mdf or []]
    items += [(Path(f), None) for f in args.inputs]
    if not items:
        raise FileNotFoundError("no recordings given: name CSV/MDF files or folders (or --csv / --mdf)")
    out: list[tuple[Path, str]] = []
    for path, kind in items:
        if path.is_dir() and kind is None:
            found = sorted(f for f in path.iterdir() if f.is_file()
                           and (f.suffix.lower() == ".csv" or f.suffix.lower() in MDF_SUFFIXES))
            if not found:
                raise FileNotFoundError(f"no .csv or MDF ({', '.join(MDF_SUFFIXES)}) files in folder {path}")
            out += [(f, "mdf" if f.suffix.lower() in MDF_SUFFIXES else "csv") for f in found]
        elif path.is_dir():
            raise IsADirectoryError(f"input file is a folder, not a file: {path} (give folders without "
                                    f"--csv/--mdf)")
        elif not path.is_file():
            raise FileNotFoundError(f"input file not found: {path}")
        else:
            out.append((path, kind or ("mdf" if path.suffix.lower() in MDF_SUFFIXES else "csv")))
    return out


def _meta_table(path: str) -> dict[str, dict]:
    """A ``--meta`` CSV table: one row per recording (column ``file``) -> its metadata."""
    import csv

    from tirenet.sensing.rigdata import RigFormatError, _need_file

    src = Path(path)
    _need_file(src, "metadata table")
    try:
        with open(src, encoding="utf-8", newline="") as fh:
            rows = list(csv.DictReader(fh))
    except UnicodeDecodeError as exc:
        raise RigFormatError(f"metadata table {src}: not UTF-8 text ({exc})") from None
    if not rows:
        raise RigFormatError(f"metadata table {src}: no rows under the header")
    header = list(rows[0])
    unknown = [h for h in header if h != "file" and h not in META_COLUMNS]
    if "file" not in header or unknown:
        raise RigFormatError(f"metadata table {src}: needs a 'file' column and only the columns "
                             f"{list(META_COLUMNS)} (got {header})")
    table: dict[str, dict] = {}
    for i, row in enumerate(rows, start=2):
        entry: dict = {}
        for k, kind in META_COLUMNS.items():
            text = (row.get(k) or "").strip()
            if not text:
                continue
            if kind is float:
                try:
                    entry[k] = float(text)
                except ValueError:
                    raise RigFormatError(f"metadata table {src}, line {i}: {k} must be a number, "
                                         f"got {text!r}") from None
            else:
                entry[k] = text
        name = (row.get("file") or "").strip()
        if not name or name in table:
            raise RigFormatError(f"metadata table {src}, line {i}: file name "
                                 f"{'missing' if not name else repr(name) + ' given twice'}")
        table[name] = entry
    return table


def _meta_for(rec: Path, args: argparse.Namespace, table: dict[str, dict] | None) -> tuple[dict, str | None]:
    """The import keyword arguments (SI) of one recording: its ``--meta`` row over the options."""
    import math

    from tirenet.sensing.rigdata import RigFormatError

    given = {"surface": args.surface, "speed_kmh": args.speed_kmh, "fz_n": args.fz,
             "pressure_bar": args.pressure_bar, "slip_ratio": args.slip_ratio,
             "slip_angle_deg": args.slip_angle_deg, "tire_id": args.tire_id,
             "tire_radius_m": args.tire_radius, "source": args.source or None, "run_id": args.run_id}
    if table is not None:
        row = table.get(rec.name, table.get(str(rec), table.get(rec.stem)))
        if row is None:
            raise RigFormatError(f"{rec}: no row in the metadata table --meta {args.meta} "
                                 f"(its 'file' column names the file, e.g. {rec.name!r})")
        given.update(row)
    missing = [opt for k, opt in _REQUIRED_META.items() if given[k] is None]
    if missing:
        raise RigFormatError(f"{rec}: metadata {', '.join(missing)} not given (an option, or a "
                             f"column of a --meta table)")
    for k in ("speed_kmh", "fz_n", "pressure_bar"):
        v = float(given[k])
        if not (math.isfinite(v) and v > 0):
            raise RigFormatError(f"{rec}: {k} must be a finite number > 0, got {given[k]!r}")
    meta = dict(surface=given["surface"], speed_mps=float(given["speed_kmh"]) / 3.6,
                fz_n=float(given["fz_n"]), pressure_pa=float(given["pressure_bar"]) * 1e5,
                slip_ratio=float(given["slip_ratio"]),
                slip_angle_rad=float(given["slip_angle_deg"]) * math.pi / 180.0,
                tire_id=given["tire_id"], tire_radius_m=float(given["tire_radius_m"]))
    if given["source"]:
        meta["source"] = given["source"]
    return meta, given["run_id"]


def _cmd_import(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from tirenet.sensing.rigdata import import_csv, import_mdf, load_mapping, write_rig

    recs = _recordings(args)
    if args.run_id and len(recs) > 1:
        return _err(f"--run-id names one run, but {len(recs)} recordings are given (the run ids "
                    "default to the file names, or come from a --meta table's run_id column)")
    out = Path(args.out)
    if out.is_dir():
        return _err(f"--out {out} is a directory; give a rig file name (.h5)")
    mapping = load_mapping(args.mapping)
    table = _meta_table(args.meta) if args.meta else None
    runs, lines = [], []
    for rec, kind in tqdm(recs, desc="rig import", unit="file", disable=len(recs) < 2 or args.quiet):
        meta, run_id = _meta_for(rec, args, table)
        notes: list[str] = []
        fn = import_mdf if kind == "mdf" else import_csv
        run = fn(rec, mapping, run_id=run_id, notes=notes, **meta)
        runs.append(run)
        lines.append(f"imported {rec} as run {run.run_id!r} ({len(run.radial)} samples, "
                     f"{run.fs_hz:.0f} Hz)")
        lines += [f"  note: {n}" for n in notes]
    # every run was read and checked: now the file is written (all runs, or none)
    write_rig(out, runs, mode="a" if (out.exists() and args.append) else "w")
    print("\n".join(lines))
    print(f"wrote {len(runs)} run(s) to {out}")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from tirenet.sensing.rigdata import read_rig, rig_info

    # errors (a missing or malformed file) go to the CLI's one error path (tirenet.cli)
    print(rig_info(args.file))
    if args.process:
        from tirenet.sensing.dsp import process_run

        for r in read_rig(args.file):
            res = process_run(r.radial, r.circumferential, r.fs_hz,
                              speed_mps=r.meta.speed_mps)
            print(f"  {r.run_id}: {res.n_accepted} revolution(s) accepted, "
                  f"rejected {dict(res.rejected) or 'none'}")
    print("valid")
    return 0


def add_rig_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``rig`` with ``simulate``, ``import`` and ``info`` to an argparse subparsers."""
    from tirenet.clikit import finite_float, float_in_range, int_at_least, int_in_range, surface_name

    _positive, _finite = finite_float(0.0, strict=True), finite_float()
    _count, _seed = int_at_least(1), int_at_least(0)

    rig = subparsers.add_parser(
        "rig", help="intelligent-tire rig files: simulate, import, inspect",
        description="Intelligent-tire rig data (HDF5, tirenet.sensing.rigdata schema).")
    sub = rig.add_subparsers(dest="rig_command", required=True, metavar="{simulate,import,info}")

    p = sub.add_parser("simulate", help="simulate runs into a rig file",
                       description="Simulate constant-condition runs (every combination of "
                                   "the lists below, --runs each) into an HDF5 rig file.")
    p.add_argument("--surfaces", type=_names,
                   default=["smooth_asphalt", "regular_asphalt", "rough_asphalt", "wet_asphalt",
                            "gravel"], help="comma-separated catalogue surfaces")
    p.add_argument("--speeds", type=_positives, default=[40.0, 60.0, 80.0],
                   help="speeds [km/h], comma-separated (default 40,60,80)")
    p.add_argument("--loads", type=_positives, default=[4000.0], help="wheel loads [N]")
    p.add_argument("--pressures", type=_positives, default=[2.3], help="inflation pressures [bar]")
    p.add_argument("--slips", type=_finites, default=[0.0], help="slip ratios [-]")
    p.add_argument("--slip-angle", type=_finite, default=0.0, help="slip angle [deg]")
    p.add_argument("--tire", default="205/55R16", help="tire (tirenet.sensing.rig.TIRES)")
    p.add_argument("--runs", type=_count, default=1, help="runs per combination")
    p.add_argument("--revolutions", type=int_in_range(1, 1000), default=10,
                   help="revolutions per run, 1 to 1000 (default 10)")
    p.add_argument("--fs", type=float_in_range(8000.0, 200000.0), default=25600.0,
                   help="sample rate [Hz], 8 to 200 kHz (default 25600)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed")
    p.add_argument("--no-nuisance", action="store_true", help="nominal tire, no run variation")
    p.add_argument("--no-truth", action="store_true", help="do not store the simulator truth")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, help="output rig file (.h5)")
    p.set_defaults(func=_cmd_simulate)

    from tirenet.sensing.mapping import MAPPING_EXAMPLE, MAPPING_HELP

    p = sub.add_parser(
        "import", help="import CSV or MDF4 recordings (files or folders) into one rig file",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Import recordings, one run each, into one rig file (all of them, or nothing "
                    "when one fails). A folder stands for its .csv and MDF files. The channel "
                    "mapping (--mapping, a JSON file) names the columns or channels; the metadata "
                    "come from the options, or per file from a --meta CSV table whose 'file' column "
                    "names the recording and whose other columns (" + ", ".join(META_COLUMNS)
                    + ") override the options.",
        epilog="channel mapping keys:\n" + MAPPING_HELP + "\n\nexample mapping (map.json):\n"
               + MAPPING_EXAMPLE + "\n\nexample --meta table (runs.csv):\n"
               "  file,surface,speed_kmh,fz_n,pressure_bar\n"
               "  rec_001.csv,wet_asphalt,60,4000,2.3\n"
               "  rec_002.csv,gravel,40,4000,2.3\n\n"
               "A jittery time column is accepted: rounded time stamps keep the samples, other "
               "jitter is\nresampled onto a uniform grid; a note says which and the measured jitter. "
               "Missing samples are\nrefused; \"time\": null with \"fs_hz\" uses the samples at "
               "the nominal rate instead.")
    p.add_argument("inputs", nargs="*", metavar="RECORDING",
                   help="CSV or MDF (.mf4, .mdf, .mf3, .dat) files, or folders of them")
    p.add_argument("--csv", nargs="+", metavar="FILE", help="CSV file(s) with a header row")
    p.add_argument("--mdf", nargs="+", metavar="FILE", help="ASAM MDF (v3/v4) file(s) (needs tirenet[mdf])")
    p.add_argument("--mapping", required=True, help="channel mapping JSON file (format below)")
    p.add_argument("--meta", metavar="TABLE", help="CSV table of metadata per recording (format below)")
    p.add_argument("--surface", type=surface_name, help="catalogue surface label")
    p.add_argument("--speed-kmh", type=_positive, help="travel speed [km/h]")
    p.add_argument("--fz", type=_positive, help="wheel load [N]")
    p.add_argument("--pressure-bar", type=_positive, help="inflation pressure [bar]")
    p.add_argument("--slip-ratio", type=_finite, default=0.0, help="slip ratio [-] (default 0)")
    p.add_argument("--slip-angle-deg", type=_finite, default=0.0, help="slip angle [deg] (default 0)")
    p.add_argument("--tire-id", default="unknown", help="tire designation / rig id")
    p.add_argument("--tire-radius", type=float, default=float("nan"), help="unloaded radius [m] (default unknown)")
    p.add_argument("--source", default="", help="free text (rig, campaign; default: the file name)")
    p.add_argument("--run-id", default=None, help="run id of a single recording (default: the file stem)")
    p.add_argument("--append", action="store_true", help="append to an existing rig file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, help="output rig file (.h5)")
    p.set_defaults(func=_cmd_import)

    p = sub.add_parser("info", help="summarise and validate a rig file",
                       description="Validate a rig file and print one line per run.")
    p.add_argument("file", help="rig file (.h5)")
    p.add_argument("--process", action="store_true",
                   help="also run the signal processing and report accepted revolutions")
    p.set_defaults(func=_cmd_info)
    return rig


def build_parser() -> argparse.ArgumentParser:
    from tirenet.clikit import ArgumentParser

    parser = ArgumentParser(prog="tirenet", description="tirenet rig tools")
    add_rig_parser(parser.add_subparsers(dest="command", required=True))
    return parser


def main(argv=None) -> int:
    """Run ``rig ...`` (``argv`` without the program name, e.g. ``["rig", "info", f]``)."""
    from tirenet.clikit import run_parsed

    return run_parsed(build_parser().parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
