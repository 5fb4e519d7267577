"""Checkpoint cards: the one JSON format every shipped artefact of tirenet carries.

A checkpoint is a folder with ``card.json`` and the files it lists. The card says
what the artefact is (``format``, ``version``, ``kind``), how it was made
(``command``, ``seed``, data, config) and the SHA-256 of every file, so that a
file is checked before anything reads it. Nothing is ever unpickled from a card;
weights live in safetensors or ONNX files.

:func:`read_card` does the checks common to all kinds; the readers of each kind
(:func:`tirenet.classify.onnx_cnn.read_card`, :func:`tirenet.control.learned.read_policy_card`)
add their own.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Sequence

__all__ = ["CARD_FORMAT", "CheckpointError", "sha256_file", "read_card", "CHECKPOINTS_DIR",
           "DEFAULT_SURFACE_CNN", "PAPER5_SURFACE_CNN"]

CHECKPOINTS_DIR = Path(__file__).resolve().parent.parent / "checkpoints"
"""The repository's shipped checkpoints (each folder has a card.json with its command)."""

DEFAULT_SURFACE_CNN = CHECKPOINTS_DIR / "cnn_surface_v5"
"""The shipped road-surface CNN: the default of ``tirenet bench classifier|fusion`` and CMBS-v0."""

PAPER5_SURFACE_CNN = CHECKPOINTS_DIR / "cnn_surface_paper5_v3"
"""The shipped CNN on the paper's five surfaces only (its own problem; in the report)."""

CARD_FORMAT = "tirenet-checkpoint"


class CheckpointError(ValueError):
    """A checkpoint folder or card is malformed; the message says what and where."""


def sha256_file(path: str | Path) -> str:
    """SHA-256 (hex) of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_card(folder: str | Path, *, kind: str, version: int, required: Sequence[str],
              verify: bool = True) -> dict:
    """Read ``<folder>/card.json`` and run the checks every kind shares.

    Checks: the folder has a card; it is a JSON object with the ``required`` keys;
    ``format``, ``version`` and ``kind`` are the expected ones; every listed file is a
    plain name inside the folder, exists, and (with ``verify``) matches its SHA-256.

    Raises
    ------
    CheckpointError
    """
    folder = Path(folder)
    card_path = folder / "card.json"
    if not card_path.is_file():
        raise CheckpointError(f"{folder}: no card.json (is this a tirenet checkpoint folder?)")
    try:
        card = json.loads(card_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{card_path}: not valid JSON ({exc})") from None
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
        if not isinstance(name, str) or Path(name).name != name:
            raise CheckpointError(f"{card_path}: file {name!r} ({role}) must be a plain name in the folder")
        p = folder / name
        if not p.is_file():
            raise CheckpointError(f"{folder}: file {name!r} ({role}) listed on the card is missing")
        if verify:
            want = card.get("sha256", {}).get(name)
            if want is None:
                raise CheckpointError(f"{card_path}: no sha256 recorded for {name!r}")
            got = sha256_file(p)
            if got != want:
                raise CheckpointError(f"{p}: SHA-256 {got[:12]}... does not match the card "
                                      f"({want[:12]}...): the file was changed or corrupted")
    return card
