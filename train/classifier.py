"""Train the CNN road-surface classifier (and the fuzzy one beside it) on rig data.

Usage::

    python -m train.classifier --data rig.h5 --name my_cnn            # a rig file (yours or simulated)
    # the shipped 7-class checkpoint:
    python -m train.classifier --simulate --name cnn_surface_v5 --seed 0 --runs-per-class 200 --level-noise-floor
    python -m train.classifier --simulate --dry-run                    # tiny smoke run (CI)

Writes ``<out-dir>/<name>/`` (``--out-dir`` default ``runs``, in the current folder; the
repository's ``checkpoints/`` only when named with ``--out-dir``; an existing checkpoint is
replaced only with ``--overwrite``): ``model.safetensors``, ``model.onnx`` (checked
against PyTorch: max |difference| <= 1e-5), ``fuzzy.json`` and ``card.json``
(command, seed, data hash and spec, classes, feature settings, metrics). ``--dry-run``
without ``--out-dir`` checks the whole job in a temporary folder and removes it. The
classes default to the surfaces present in the ``--data`` rig file (catalogue order) and,
with ``--simulate``, to :data:`~tirenet.classify.dataset.DEFAULT_CLASSES` (the paper's
five surfaces plus packed snow and ice); ``--classes`` chooses others, and runs of other
classes are left out (a note says how many). A class with too few low-slip training
revolutions stops the job before training, naming it. Training needs the ``train`` extra
(torch; README, "Install"). The
spectrogram is on the road-wavenumber axis by default (``--spectrogram-domain
distance``; ``time`` gives the older time-frequency axis). The
validation split is held out **by run**, never by revolution (revolutions of
one run share their conditions and nuisance draw); it selects the epoch (early
stopping), so the card's ``cnn_selection_accuracy*`` is optimistic: the held-out
figures are those of ``tirenet bench classifier`` on freshly simulated runs.
The card records the operating ranges the training runs span (``data.ranges``), so
the bench can tell which of its sets are really held out for the checkpoint.
At low speed the texture falls towards the sensor's noise. Two options act on it
(figures in BENCHMARKS.md): ``--level-noise-floor`` (on by default) takes each run's
noise floor out of the high- and top-band levels both classifiers read, and ``--augment-noise
MG`` adds one copy of each training run with extra white sensor noise (density drawn
per run from U(0, MG) mg/sqrt(Hz)); on seven classes the augmentation cost packed snow,
so it is off by default.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import shlex
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from tirenet.classify.dataset import (DEFAULT_CLASSES, SPREAD_TRAINING, DatasetSpec, FeatureSettings,
                                      add_sensor_noise, revolutions_from_runs, simulate_rig_file)
from tirenet.classify.fuzzy import FuzzyClassifier
from tirenet.clikit import ArgumentParser, finite_float, float_in_range, int_at_least, int_in_range, surface_name
from tirenet.errors import InputError
from tirenet.checkpoint import new_checkpoint_folder, seal_card
from tirenet.classify.onnx_cnn import CARD_FORMAT, CARD_VERSION, OnnxSurfaceClassifier, sha256_file
from tirenet.sensing.rig import TIRES
from tirenet.sensing.tire_family import TIRE_FAMILY
from tirenet.sensing.rigdata import read_rig
from tirenet.tire.surfaces import SURFACES

PARITY_TOL = 1e-5


def get_args_parser(add_help: bool = True, prog: str | None = None) -> argparse.ArgumentParser:
    p = ArgumentParser(prog=prog or "python -m train.classifier", description=__doc__, add_help=add_help,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", help="rig file (HDF5, see tirenet.sensing.rigdata) to train on")
    src.add_argument("--simulate", action="store_true",
                     help="simulate the default training set (DatasetSpec) first")
    p.add_argument("--name", default="cnn_surface", help="checkpoint name (folder under --out-dir)")
    p.add_argument("--out-dir", default=None,
                   help="folder the checkpoint <name>/ is written under (default: runs, in the current "
                        "folder; with --dry-run a temporary folder that is removed at the end)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing checkpoint <out-dir>/<name> (refused otherwise)")
    p.add_argument("--classes", nargs="+", default=None, type=surface_name,
                   help="surface classes (catalogue names; runs of other classes are left out; "
                        "default: the surfaces in the --data file, or with --simulate the paper's "
                        "five, packed_snow and ice)")
    p.add_argument("--spectrogram-domain", choices=("distance", "time"),
                   default=FeatureSettings.spectrogram_domain,
                   help="spectrogram frequency axis: road wavenumber (distance, default) or Hz (time)")
    p.add_argument("--spectrogram-source", choices=("raw", "residual"), default=None,
                   help="spectrogram of the raw circumferential signal (default) or of the "
                        "synchronous-average residual")
    p.add_argument("--centripetal-input", action="store_true",
                   help="also give the CNN log10 of the measured centripetal level (speed)")
    p.add_argument("--noise-floor", action="store_true",
                   help="distance axis: subtract the run's noise floor (measured in the quiet "
                        "quarter revolution before the leading edge) from the spectrogram")
    p.add_argument("--level-noise-floor", action=argparse.BooleanOptionalAction, default=True,
                   help="band levels (high and top bands) with the run's noise floor, measured "
                        "in the quiet quarter revolution before the leading edge, taken out, for "
                        "the CNN's level inputs and the fuzzy classifier's "
                        "(FeatureSettings.level_noise_floor; default on, --no-level-noise-floor "
                        "for the plain levels of checkpoints before it)")
    p.add_argument("--spec-norm-exponent", type=finite_float(), default=None,
                   help="spectrogram minus this x log10(centripetal level) (default: 2 for the "
                        "distance axis, 1.75 for the time axis; see FeatureSettings)")
    p.add_argument("--runs-per-class", type=int_in_range(1, 100000), default=DatasetSpec.runs_per_class,
                   help="--simulate: runs per class")
    p.add_argument("--n-rev", type=int_in_range(3, 1000), default=DatasetSpec.n_rev,
                   help="--simulate: revolutions per run")
    p.add_argument("--data-seed", type=int_at_least(0), default=None, help="--simulate: seed (default: --seed)")
    p.add_argument("--speed-kmh", type=float_in_range(0.0, 250.0, strict_lo=True), nargs=2, metavar=("LO", "HI"),
                   default=DatasetSpec.speed_kmh,
                   help="--simulate: uniform speed range [km/h] (default %(default)s; the bench's "
                        "held-out sets lie outside it)")
    p.add_argument("--fz-n", type=float_in_range(0.0, 20000.0, strict_lo=True), nargs=2, metavar=("LO", "HI"),
                   default=DatasetSpec.fz_n,
                   help="--simulate: uniform wheel-load range [N] (default %(default)s)")
    p.add_argument("--pressure-bar", type=float_in_range(0.0, 5.0, strict_lo=True), nargs=2, metavar=("LO", "HI"),
                   default=DatasetSpec.pressure_bar,
                   help="--simulate: uniform inflation-pressure range [bar] (default %(default)s)")
    p.add_argument("--tire", default=DatasetSpec.tire, choices=sorted(TIRES),
                   help="--simulate: tire size (default %(default)s)")
    p.add_argument("--tires", nargs="+", default=None, choices=sorted(TIRE_FAMILY), metavar="SIZE",
                   help="--simulate: sizes of the tire family (tirenet.sensing.tire_family), one "
                        "drawn per run (instead of --tire)")
    p.add_argument("--noise-mg", type=float_in_range(0.0, 200.0), nargs=2, metavar=("LO", "HI"), default=None,
                   help="--simulate: sensor noise density range [mg/sqrt(Hz)] drawn per run (default: "
                        "the rig's 5)")
    p.add_argument("--spread", action="store_true",
                   help="--simulate: the real-world spread (SPREAD_TRAINING: six family "
                        "sizes, 20-140 km/h, 2.5-7 kN, 1.8-3.0 bar, noise 5-10 mg/sqrt(Hz)); replaces "
                        "--speed-kmh, --fz-n, --pressure-bar, --tire(s) and --noise-mg")
    p.add_argument("--augment-noise", type=finite_float(0.0), default=0.0, metavar="MG",
                   help="add one copy of every training run with extra white sensor noise of "
                        "density U(0, MG) mg/sqrt(Hz) (robustness to a noisier sensor and to the "
                        "lower texture-to-noise ratio at low speed; validation runs are never "
                        "augmented; default 0: off)")
    p.add_argument("--epochs", type=int_in_range(1, 100000), default=60, help="training epochs (default 60)")
    p.add_argument("--batch-size", type=int_in_range(1, 65536), default=128, help="minibatch size (default 128)")
    p.add_argument("--lr", type=float_in_range(0.0, 10.0, strict_lo=True), default=3e-3,
                   help="Adam learning rate (default 3e-3)")
    p.add_argument("--val-fraction", type=float_in_range(0.05, 0.9), default=0.2,
                   help="fraction of runs held out for validation, 0.05 to 0.9 (default 0.2)")
    p.add_argument("--threads", type=int_in_range(1, 256), default=2, help="torch threads (default 2)")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="random seed (default 0)")
    p.add_argument("--dry-run", action="store_true",
                   help="tiny data (with --simulate) and 2 epochs, into a temporary folder that is "
                        "removed at the end (unless --out-dir is given)")
    return p


def _split_by_run(run_ids: np.ndarray, labels: np.ndarray, frac: float, seed: int) -> np.ndarray:
    """Validation mask holding out whole runs, stratified by class."""
    rng = np.random.default_rng(seed)
    val = np.zeros(len(run_ids), dtype=bool)
    for c in np.unique(labels):
        runs = np.unique(run_ids[labels == c])
        k = max(1, int(round(frac * len(runs)))) if len(runs) > 1 else 0
        for r in rng.permutation(runs)[:k]:
            val |= run_ids == r
    return val


def _simulate_spec(args: argparse.Namespace) -> DatasetSpec:
    """The simulated training set of ``--simulate`` (ValueError on bad ranges)."""
    ranges: dict = dict(speed_kmh=tuple(args.speed_kmh), fz_n=tuple(args.fz_n),
                        pressure_bar=tuple(args.pressure_bar), tire=args.tire,
                        tires=tuple(args.tires or ()),
                        noise_mg=None if args.noise_mg is None else tuple(args.noise_mg))
    if getattr(args, "spread", False):
        ranges.update(SPREAD_TRAINING)
    return DatasetSpec(
        classes=tuple(args.classes or DEFAULT_CLASSES),
        runs_per_class=8 if args.dry_run else args.runs_per_class,
        n_rev=8 if args.dry_run else args.n_rev,
        high_slip_fraction=0.25 if args.dry_run else DatasetSpec.high_slip_fraction,
        seed=args.seed if args.data_seed is None else args.data_seed,
        **ranges,
    )


MIN_LOW_SLIP_REVOLUTIONS = 10
"""Fewest low-slip training revolutions per class (the fuzzy classifier's fit needs them)."""


def _class_list(args: argparse.Namespace, runs: list) -> tuple[list[str], list]:
    """The classes to train (``--classes``, else those present in the runs, catalogue order)
    and the runs of those classes; a printed note counts the runs left out."""
    present = {r.meta.surface for r in runs}
    if args.classes:
        classes = list(dict.fromkeys(args.classes))
        missing = [c for c in classes if c not in present]
        if missing:
            raise InputError(f"--classes {' '.join(missing)}: no runs of {missing} in the data "
                             f"(it holds {sorted(present)})")
    elif args.simulate:
        classes = list(DEFAULT_CLASSES)
    else:
        classes = [s for s in SURFACES if s in present]
    kept = [r for r in runs if r.meta.surface in classes]
    left_out = sorted(present - set(classes))
    if left_out:
        print(f"note: {len(runs) - len(kept)} run(s) of {left_out} left out (not in --classes)",
              file=sys.stderr)
    if len(classes) < 2:
        raise InputError(f"the data hold only {classes}: need at least two classes")
    return classes, kept


def main(args: argparse.Namespace) -> dict:
    """Train, export and write the checkpoint; returns the card.

    Everything that can refuse the job (options, the data, classes with too few revolutions,
    an existing checkpoint folder, a missing ``train`` extra) is checked before training.
    """
    from tirenet.extras import require

    if args.data is not None and not Path(args.data).is_file():
        raise InputError(f"rig file not found (or not a file): {args.data}")
    require(("torch", "safetensors", "onnx", "onnxscript"), "training the CNN classifier")
    import torch
    from safetensors.torch import save_file

    from tirenet.classify.cnn import TrainConfig, count_parameters, export_onnx, train_cnn

    t_start = time.perf_counter()
    if args.augment_noise < 0 or not np.isfinite(args.augment_noise):
        raise InputError(f"--augment-noise must be >= 0 mg/sqrt(Hz), got {args.augment_noise}")
    scratch = tempfile.TemporaryDirectory(prefix="tirenet_train_")  # removed at the end
    try:
        discard = args.dry_run and args.out_dir is None
        out_root = Path(scratch.name) / "dry_run" if discard else Path(args.out_dir or "runs")
        folder = new_checkpoint_folder(out_root, args.name, overwrite=args.overwrite)
        return _train(args, folder, Path(scratch.name), discard, t_start, torch, save_file,
                      (TrainConfig, count_parameters, export_onnx, train_cnn))
    finally:
        scratch.cleanup()


def _train(args, folder: Path, scratch: Path, discard: bool, t_start: float, torch, save_file,
           cnn) -> dict:
    TrainConfig, count_parameters, export_onnx, train_cnn = cnn
    data_spec = None
    if args.simulate:
        data_spec = _simulate_spec(args)  # an InputError names a bad option value
        data_path = scratch / "rig_train.h5"
        simulate_rig_file(data_spec, data_path, progress=lambda it: tqdm(it, desc="simulate runs"))
    else:
        data_path = Path(args.data)
        if not data_path.is_file():
            raise InputError(f"rig file not found (or not a file): {data_path}")
    data_hash = sha256_file(data_path)
    from tirenet.classify.dataset import LEGACY_FEATURES

    base = FeatureSettings() if args.spectrogram_domain == "distance" else LEGACY_FEATURES
    exponent = base.spec_norm_exponent if args.spec_norm_exponent is None else args.spec_norm_exponent
    source = base.spectrogram_source if args.spectrogram_source is None else args.spectrogram_source
    features = FeatureSettings(**{**base.to_dict(), "spec_norm_exponent": exponent,
                                  "spectrogram_source": source,
                                  "centripetal_input": args.centripetal_input,
                                  "spec_noise_floor": args.noise_floor,
                                  "level_noise_floor": args.level_noise_floor})
    runs = read_rig(data_path)  # validated; kept only for --augment-noise
    classes, runs = _class_list(args, runs)
    ds = revolutions_from_runs(runs, classes, progress=lambda it: tqdm(it, desc="process runs"),
                               features=features)
    if args.augment_noise <= 0:
        del runs
    present = sorted(set(ds.labels))
    if len(present) < 2:
        raise InputError(f"the data hold only {present}: need at least two classes")
    y = np.array([classes.index(c) for c in ds.labels])
    val = _split_by_run(ds.run_ids, ds.labels, args.val_fraction, args.seed)
    tr = ~val
    low = ds.low_slip()

    # the fuzzy classifier is fitted on low-slip training revolutions (the paper's use):
    # a class with too few of them stops the job here, before the CNN is trained
    counts = {c: int(np.sum(tr & low & (ds.labels == c))) for c in classes}
    short = [c for c in classes if counts[c] < MIN_LOW_SLIP_REVOLUTIONS]
    if short:
        keep = [c for c in classes if c not in short]
        hint = (f", or leave {'it' if len(short) == 1 else 'them'} out with --classes {' '.join(keep)}"
                if len(keep) >= 2 else "")
        raise InputError(
            f"too few low-slip training revolutions (< {MIN_LOW_SLIP_REVOLUTIONS}) for {short} "
            f"({', '.join(f'{c}: {counts[c]}' for c in short)}; low slip: |slip ratio| <= 0.03 and "
            f"|slip angle| <= 1 deg, validation runs excluded): record or simulate more runs{hint}")

    spec, side = ds.cnn_inputs()
    spec_tr, side_tr, y_tr = spec[tr], side[tr], y[tr]
    n_aug = 0
    if args.augment_noise > 0:
        train_ids = set(ds.run_ids[tr])
        src = [r for r in runs if r.run_id in train_ids]
        del runs
        rng_aug = np.random.default_rng([args.seed, 7])
        aug = add_sensor_noise(src, rng_aug.uniform(0.0, args.augment_noise, len(src)), rng_aug,
                               suffix="+noise")
        ds_aug = revolutions_from_runs(aug, classes, progress=lambda it: tqdm(it, desc="augment runs"),
                                       features=features)
        s_aug, c_aug = ds_aug.cnn_inputs()
        spec_tr, side_tr = np.concatenate([spec_tr, s_aug]), np.concatenate([side_tr, c_aug])
        y_tr = np.concatenate([y_tr, [classes.index(c) for c in ds_aug.labels]])
        n_aug = len(ds_aug)

    cfg = TrainConfig(epochs=2 if args.dry_run else args.epochs, batch_size=args.batch_size,
                      lr=args.lr, seed=args.seed, threads=args.threads)
    wrapper, hist = train_cnn(spec_tr, side_tr, y_tr, spec[val], side[val], y[val], len(classes), cfg,
                              progress=lambda it: tqdm(it, desc="train CNN"))

    fuzzy = FuzzyClassifier.fit({k: v[tr & low] for k, v in ds.fuzzy_table().items()},
                                ds.labels[tr & low], classes=classes, inputs=features.fuzzy_inputs)

    # files
    folder.mkdir(parents=True, exist_ok=True)
    save_file({k: v.contiguous() for k, v in wrapper.state_dict().items()}, str(folder / "model.safetensors"))
    n_freq, n_time = spec.shape[1:]
    export_onnx(wrapper, folder / "model.onnx", n_freq, n_time, side.shape[1])
    fuzzy.save_json(folder / "fuzzy.json")

    # ONNX parity against PyTorch on the validation revolutions
    import onnxruntime as ort

    sess = ort.InferenceSession(str(folder / "model.onnx"), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        p_torch = wrapper(torch.from_numpy(spec[val]), torch.from_numpy(side[val])).numpy()
    p_onnx = sess.run(None, {"spectrogram": spec[val], "conditions": side[val]})[0]
    parity = float(np.max(np.abs(p_torch - p_onnx)))
    if parity > PARITY_TOL:
        raise SystemExit(f"error: ONNX differs from PyTorch by {parity:.2e} > {PARITY_TOL:g}")

    pred_cnn = p_onnx.argmax(1)
    pred_fz = np.array([classes.index(c) for c in fuzzy.predict(
        {k: v[val] for k, v in ds.fuzzy_table().items()})])
    lv, hv = low[val], ~low[val]

    def acc(pred, mask):
        return float(np.mean(pred[mask] == y[val][mask])) if mask.any() else None

    metrics = {
        "val_revolutions": int(val.sum()),
        "train_revolutions": int(tr.sum()),
        "augmented_revolutions": n_aug,
        "val_runs": int(len(np.unique(ds.run_ids[val]))),
        # the epoch is chosen on these runs (early stopping): an optimistic figure; the
        # held-out figures are `tirenet bench classifier`'s, on freshly simulated runs
        "cnn_selection_accuracy": acc(pred_cnn, np.ones_like(lv)),
        "cnn_selection_accuracy_low_slip": acc(pred_cnn, lv),
        "cnn_selection_accuracy_high_slip": acc(pred_cnn, hv),
        "fuzzy_val_accuracy_low_slip": acc(pred_fz, lv),
        "fuzzy_val_accuracy_high_slip": acc(pred_fz, hv),
        "onnx_max_abs_diff": parity,
        "best_epoch": hist["best_epoch"],
        "epochs_run": hist["epochs_run"],
        "train_seconds": round(time.perf_counter() - t_start, 1),
        "rejected_revolutions": dict(ds.rejected),
    }
    files = {"weights": "model.safetensors", "onnx": "model.onnx", "fuzzy": "fuzzy.json"}
    card = {
        "format": CARD_FORMAT,
        "version": CARD_VERSION,
        "kind": "surface-cnn",
        "name": args.name,
        "created": _dt.date.today().isoformat(),
        "command": "python -m train.classifier " + " ".join(shlex.quote(a) for a in args._argv),
        "seed": args.seed,
        "data": {"path": str(data_path) if not args.simulate else "(simulated, see spec)",
                 "sha256": data_hash, "spec": asdict(data_spec) if data_spec else None,
                 # what the training runs span (read by `tirenet bench classifier`)
                 "ranges": ds.operating_ranges(tr)},
        "classes": classes,
        "features": {"spectrogram_shape": list(ds.spectrogram.shape[1:]),
                     "conditions": list(features.side_names),
                     "settings": features.to_dict(),
                     "process_run": "tirenet.sensing.dsp.process_run defaults with "
                                    "FeatureSettings(**settings).process_kwargs(); inputs by "
                                    "tirenet.classify.dataset.cnn_inputs(..., settings=...)"},
        "model": {"arch": "SpectrogramCNN", "width": cfg.width, "hidden": cfg.hidden,
                  "parameters": count_parameters(wrapper.model)},
        "train_config": asdict(cfg),
        "history": {k: [round(v, 5) for v in hist[k]] for k in ("train_loss", "val_loss", "val_acc")},
        "files": files,
        "sha256": {name: sha256_file(folder / name) for name in files.values()},
        "metrics": metrics,
    }
    card = seal_card(card)   # the card's own hash, last
    (folder / "card.json").write_text(json.dumps(card, indent=1))
    OnnxSurfaceClassifier(folder)  # the card and files validate
    print(json.dumps(metrics, indent=1))
    if discard:
        print("dry run: the checkpoint was written, validated and removed (give --out-dir to keep it)")
    else:
        print(f"checkpoint written to {folder}")
    return card


def cli(argv: list[str] | None = None, prog: str | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else argv
    args = get_args_parser(prog=prog).parse_args(argv)
    # the card's command states the level floor either way: its default changed once (now on)
    explicit = {"--level-noise-floor", "--no-level-noise-floor"} & set(argv)
    args._argv = list(argv) + ([] if explicit else
                               ["--level-noise-floor" if args.level_noise_floor else "--no-level-noise-floor"])
    return main(args)


if __name__ == "__main__":
    from tirenet.clikit import run_guarded

    raise SystemExit(run_guarded(cli))
