"""Checkpoint cards: the one JSON format every shipped artefact of tirenet carries.

A checkpoint is a folder with ``card.json`` and the files it lists. The card says
what the artefact is (``format``, ``version``, ``kind``), how it was made
(``command``, ``seed``, data, config) and the SHA-256 of every file, so that a
file is checked before anything reads it. Nothing is ever unpickled from a card;
weights live in safetensors or ONNX files.

The card is hashed too: ``card_sha256`` is the SHA-256 of the card's canonical JSON
without that key (:func:`card_digest`: sorted keys, no whitespace, ASCII), and it covers
the files' hashes on the card, so a card whose classes, feature settings, metrics or
file hashes were edited (or corrupted) is refused like a changed file. Writers seal a
card with :func:`seal_card` as the last step. **Threat model**: the hashes catch
corruption and accidental edits (a flipped bit, a hand-edited class list, a file copied
from another checkpoint); they are not a signature: anyone who edits a card on purpose
can re-seal it, so load only checkpoints whose origin you trust.

:func:`read_card` does the checks common to all kinds; the readers of each kind
(:func:`tirenet.classify.onnx_cnn.read_card`, :func:`tirenet.control.learned.read_policy_card`)
add their own (run before the hashes are compared, so a malformed card is told what is
wrong with it, not only that it changed). :func:`onnx_session` and :func:`read_json` open
a checkpoint's files and turn the readers' errors into :class:`CheckpointError` naming
the file.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path
from typing import Any, Callable, Sequence

from tirenet.errors import CheckpointError, parse_json_bytes

__all__ = ["CARD_FORMAT", "CARD_HASH_KEY", "CheckpointError", "sha256_file", "read_card",
           "card_digest", "seal_card", "onnx_session", "read_json", "CHECKPOINTS_DIR",
           "CHECKPOINTS_ENV", "new_checkpoint_folder", "DEFAULT_SURFACE_CNN", "PAPER5_SURFACE_CNN",
           "SPREAD_SURFACE_CNN", "SPREAD5_SURFACE_CNN"]

CHECKPOINTS_ENV = "TIRENET_CHECKPOINTS"
"""Environment variable naming another folder of checkpoints (overrides the lookup below)."""


def _find_checkpoints_dir() -> Path:
    """Where the shipped checkpoints are: ``$TIRENET_CHECKPOINTS`` if set; else the copy an
    installed wheel carries (``tirenet/_checkpoints``, package data of ``pip install .``);
    else the repository's top-level ``checkpoints/`` (a source checkout, ``pip install -e``)."""
    env = os.environ.get(CHECKPOINTS_ENV)
    if env:
        return Path(env).expanduser().resolve()
    here = Path(__file__).resolve().parent
    installed = here / "_checkpoints"
    if installed.is_dir():
        return installed
    return here.parent / "checkpoints"


CHECKPOINTS_DIR = _find_checkpoints_dir()
"""The shipped checkpoints (each folder has a card.json with its command); see
:func:`_find_checkpoints_dir` for the lookup (wheel package data or the repository)."""

DEFAULT_SURFACE_CNN = CHECKPOINTS_DIR / "cnn_surface_v5"
"""The shipped road-surface CNN: the default of ``tirenet bench classifier|fusion`` and CMBS-v0."""

PAPER5_SURFACE_CNN = CHECKPOINTS_DIR / "cnn_surface_paper5_v3"
"""The shipped CNN on the paper's five surfaces only (its own problem; in the report)."""

SPREAD_SURFACE_CNN = CHECKPOINTS_DIR / "cnn_surface_spread7_v1"
"""Seven classes trained over the real-world spread (``tirenet bench classifier --spread``)."""

SPREAD5_SURFACE_CNN = CHECKPOINTS_DIR / "cnn_surface_spread5_v1"
"""The paper's five surfaces trained over the same spread."""

def new_checkpoint_folder(out_dir: str | Path, name: str, *, overwrite: bool = False) -> Path:
    """The folder ``out_dir/name`` a training job will write a checkpoint to, checked first.

    Called before training starts, so that a long job is not lost at the end. The folder
    is not created here.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Parent folder (the jobs' ``--out-dir``; ``runs`` by default, never the shipped
        :data:`CHECKPOINTS_DIR` unless named).
    name : str
        Checkpoint name: one folder name (no path separator, not ``.``/``..``).
    overwrite : bool
        Allow replacing an existing checkpoint (a folder holding ``card.json``).

    Raises
    ------
    InputError
        A bad name, or an existing checkpoint without ``overwrite``.
    """
    from tirenet.errors import InputError

    if not name or name in (".", "..") or "/" in name or "\\" in name or name != name.strip():
        raise InputError(f"--name must be one folder name (no '/', not '.' or '..'), got {name!r}")
    folder = Path(out_dir) / name
    if (folder / "card.json").exists() and not overwrite:
        raise InputError(f"{folder} already holds a checkpoint (card.json): give another --name or "
                         "--out-dir, or --overwrite to replace it")
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder} exists and is not a folder")
    return folder


CARD_FORMAT = "tirenet-checkpoint"
CARD_HASH_KEY = "card_sha256"
"""The card key holding the SHA-256 of the rest of the card (:func:`card_digest`)."""
MAX_JSON_BYTES = 64 << 20
"""Largest card / JSON file a checkpoint reader accepts (64 MiB; the shipped ones are < 1 MiB)."""
_HEX64 = re.compile(r"[0-9a-f]{64}")


def sha256_file(path: str | Path) -> str:
    """SHA-256 (hex) of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def card_digest(card: dict) -> str:
    """SHA-256 (hex) of a card's canonical JSON without :data:`CARD_HASH_KEY`.

    Canonical: ``json.dumps(sort_keys=True, separators=(",", ":"), ensure_ascii=True)`` of
    the parsed card, so re-indenting a card keeps its hash; any change of a value does not.
    """
    body = {k: v for k, v in card.items() if k != CARD_HASH_KEY}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def seal_card(card: dict) -> dict:
    """The card with its :data:`CARD_HASH_KEY` (re)computed: the last step of every writer."""
    # hash what a reader will parse (tuples become lists, keys strings, NaN stays NaN)
    out = json.loads(json.dumps({k: v for k, v in card.items() if k != CARD_HASH_KEY}))
    out[CARD_HASH_KEY] = card_digest(out)
    return out


def read_json(path: str | Path, what: str = "JSON file") -> Any:
    """Parse a checkpoint's JSON file; any decoding problem is a :class:`CheckpointError`.

    Raises
    ------
    CheckpointError
        Missing, too large (:data:`MAX_JSON_BYTES`), not UTF-8, not JSON, or nested too
        deeply to parse; the message names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: {what} missing")
    if path.stat().st_size > MAX_JSON_BYTES:
        raise CheckpointError(f"{path}: {what} of {path.stat().st_size} bytes is larger than "
                              f"{MAX_JSON_BYTES} bytes")
    return parse_json_bytes(path, path.read_bytes(), CheckpointError)


def onnx_session(path: str | Path, options=None, *, inputs: Sequence[str] | None = None,
                 n_inputs: int | None = None):
    """An ONNX Runtime CPU session of a checkpoint's model; a model ONNX Runtime cannot load
    (garbage, truncated, another graph) is a :class:`CheckpointError` naming the file.

    Parameters
    ----------
    path : path
        The ``.onnx`` file (its hash already verified by :func:`read_card`).
    options : onnxruntime.SessionOptions, optional
    inputs : sequence of str, optional
        Input names the graph must have.
    n_inputs : int, optional
        Number of inputs the graph must have.
    """
    import onnxruntime as ort
    from onnxruntime.capi import onnxruntime_pybind11_state as _ort_err

    ort_errors = tuple(getattr(_ort_err, n) for n in (
        "Fail", "InvalidArgument", "InvalidProtobuf", "InvalidGraph", "NoSuchFile", "NoModel",
        "NotImplemented", "RuntimeException", "ModelLoadCanceled", "EngineError")
        if isinstance(getattr(_ort_err, n, None), type))
    try:
        sess = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except ort_errors as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f"{path}: ONNX Runtime cannot load the model "
                              f"({type(exc).__name__}: {first})") from None
    names = [i.name for i in sess.get_inputs()]
    if inputs is not None and sorted(names) != sorted(inputs):
        raise CheckpointError(f"{path}: model inputs {names}, expected {list(inputs)}")
    if n_inputs is not None and len(names) != n_inputs:
        raise CheckpointError(f"{path}: model has {len(names)} inputs, expected {n_inputs}")
    if not sess.get_outputs():
        raise CheckpointError(f"{path}: model has no outputs")
    return sess


def read_card(folder: str | Path, *, kind: str, version: int, required: Sequence[str],
              verify: bool = True, check: Callable[[dict, Path], None] | None = None) -> dict:
    """Read ``<folder>/card.json`` and run the checks every kind shares.

    Checks: the folder has a card; it is a JSON object with the ``required`` keys;
    ``format``, ``version`` and ``kind`` are the expected ones; every listed file is a
    plain name inside the folder and exists; ``check(card, card_path)`` (the kind's own
    checks, raising :class:`CheckpointError`) passes; and with ``verify`` every file
    matches its SHA-256 and the card its ``card_sha256`` (:func:`card_digest`).

    Raises
    ------
    CheckpointError
    """
    folder = Path(folder)
    card_path = folder / "card.json"
    if not card_path.is_file():
        raise CheckpointError(f"{folder}: no card.json (is this a tirenet checkpoint folder?)")
    card = read_json(card_path, "card")
    if not isinstance(card, dict):
        raise CheckpointError(f"{card_path}: the card must be a JSON object")
    missing = [k for k in required if k not in card]
    if missing:
        raise CheckpointError(f"{card_path}: missing key(s) {missing}")
    if card.get("format") != CARD_FORMAT or card.get("version") != version:
        raise CheckpointError(f"{card_path}: format {card.get('format')!r} v{card.get('version')}, "
                              f"expected {CARD_FORMAT!r} v{version}")
    if card.get("kind") != kind:
        raise CheckpointError(f"{card_path}: kind {card.get('kind')!r}, expected {kind!r}")
    files = card.get("files")
    if not isinstance(files, dict):
        raise CheckpointError(f"{card_path}: 'files' must map roles to file names")
    if not isinstance(card.get("sha256", {}), dict):
        raise CheckpointError(f"{card_path}: 'sha256' must map file names to hashes")
    for role, name in files.items():
        if not isinstance(name, str) or not name or Path(name).name != name or name in (".", ".."):
            raise CheckpointError(f"{card_path}: file {name!r} ({role}) must be a plain name in the folder")
        p = folder / name
        if not p.is_file():
            raise CheckpointError(f"{folder}: file {name!r} ({role}) listed on the card is missing")
    if check is not None:
        check(card, card_path)
    if verify:
        for _role, name in files.items():
            want = card.get("sha256", {}).get(name)
            if want is None:
                raise CheckpointError(f"{card_path}: no sha256 recorded for {name!r}")
            if not isinstance(want, str) or not _HEX64.fullmatch(want):
                raise CheckpointError(f"{card_path}: sha256 of {name!r} must be 64 lower-case hex "
                                      f"digits, got {want!r:.80}")
            got = sha256_file(folder / name)
            if got != want:
                raise CheckpointError(f"{folder / name}: SHA-256 {got[:12]}... does not match the card "
                                      f"({want[:12]}...): the file was changed or corrupted")
        want = card.get(CARD_HASH_KEY)
        if want is None:
            raise CheckpointError(f"{card_path}: no {CARD_HASH_KEY!r} (the card's own hash); a card "
                                  f"written before cards were hashed can be sealed with "
                                  f"tirenet.checkpoint.seal_card after checking it by hand")
        if not isinstance(want, str) or not _HEX64.fullmatch(want):
            raise CheckpointError(f"{card_path}: {CARD_HASH_KEY!r} must be 64 lower-case hex digits, "
                                  f"got {want!r:.80}")
        try:
            got = card_digest(card)
        except RecursionError:
            raise CheckpointError(f"{card_path}: nested too deeply") from None
        if got != want:
            raise CheckpointError(f"{card_path}: the card's SHA-256 {got[:12]}... does not match its "
                                  f"{CARD_HASH_KEY} ({want[:12]}...): the card was edited or corrupted")
    return card
