"""Re-export a CNN checkpoint to ONNX and check it against PyTorch.

Usage::

    python -m train.export --checkpoint checkpoints/cnn_surface_v5 [--out model.onnx]

Loads ``model.safetensors`` (safe format, no pickle) into the architecture the
card names, exports it (opset 20, dynamic batch), and compares ONNX Runtime with
PyTorch on random inputs drawn around the training statistics: the largest
absolute difference of the class probabilities must be <= 1e-5. Without
``--out`` the checkpoint's ``model.onnx`` is replaced and its hash on the card
updated.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tirenet.checkpoint import seal_card
from tirenet.classify.onnx_cnn import read_card, sha256_file

PARITY_TOL = 1e-5


def get_args_parser(prog: str | None = None) -> argparse.ArgumentParser:
    from tirenet.clikit import ArgumentParser, int_at_least, int_in_range

    p = ArgumentParser(prog=prog or "python -m train.export", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True, help="checkpoint folder (with card.json)")
    p.add_argument("--out", help="write the ONNX file here instead of replacing the checkpoint's")
    p.add_argument("--n-check", type=int_in_range(1, 100000), default=256,
                   help="random inputs for the parity check (default 256)")
    p.add_argument("--seed", type=int_at_least(0), default=0,
                   help="seed of the parity check's random inputs (default 0)")
    return p


def load_wrapper(folder: Path, card: dict):
    """The :class:`~tirenet.classify.cnn.ExportWrapper` of a checkpoint (weights via safetensors)."""
    from safetensors.torch import load_file

    from tirenet.classify.cnn import ExportWrapper, SpectrogramCNN

    nf, nt = card["features"]["spectrogram_shape"]
    n_cond = len(card["features"]["conditions"])
    m = card["model"]
    state = load_file(str(folder / card["files"]["weights"]))
    model = SpectrogramCNN(len(card["classes"]), nf, nt, n_cond, m["width"], m["hidden"])
    wrapper = ExportWrapper(model, 0.0, 1.0, np.zeros(n_cond), np.ones(n_cond))
    wrapper.load_state_dict(state)  # strict: every tensor must match the architecture
    return wrapper.eval()


def parity(wrapper, onnx_path: Path, n: int, seed: int) -> float:
    """Largest |p_onnx - p_torch| on ``n`` random inputs around the training statistics."""
    import onnxruntime as ort
    import torch

    rng = np.random.default_rng(seed)
    nf, nt = wrapper.model.shape
    sm, ss = float(wrapper.spec_mean), float(wrapper.spec_std)
    cm, cs = wrapper.cond_mean.numpy(), wrapper.cond_std.numpy()
    spec = (sm + ss * rng.standard_normal((n, nf, nt))).astype(np.float32)
    cond = (cm + cs * rng.standard_normal((n, cm.size))).astype(np.float32)
    with torch.no_grad():
        p_t = wrapper(torch.from_numpy(spec), torch.from_numpy(cond)).numpy()
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    p_o = sess.run(None, {"spectrogram": spec, "conditions": cond})[0]
    return float(np.max(np.abs(p_t - p_o)))


def main(args: argparse.Namespace) -> float:
    from tirenet.extras import require

    folder = Path(args.checkpoint)
    card = read_card(folder)
    require(("torch", "safetensors", "onnx", "onnxscript"), "export (ONNX from the PyTorch weights)")
    from tirenet.classify.cnn import export_onnx

    wrapper = load_wrapper(folder, card)
    nf, nt = card["features"]["spectrogram_shape"]
    out = Path(args.out) if args.out else folder / card["files"]["onnx"]
    export_onnx(wrapper, out, nf, nt, len(card["features"]["conditions"]))
    diff = parity(wrapper, out, args.n_check, args.seed)
    print(f"ONNX vs PyTorch: max |difference| = {diff:.2e} (tolerance {PARITY_TOL:g})")
    if diff > PARITY_TOL:
        raise SystemExit(f"error: parity check failed ({diff:.2e} > {PARITY_TOL:g})")
    if not args.out:
        card["sha256"][card["files"]["onnx"]] = sha256_file(out)
        card["metrics"]["onnx_max_abs_diff_random"] = diff
        card = seal_card(card)   # re-hash the edited card
        (folder / "card.json").write_text(json.dumps(card, indent=1))
    return diff


if __name__ == "__main__":
    from tirenet.clikit import run_guarded

    raise SystemExit(run_guarded(lambda: main(get_args_parser().parse_args(sys.argv[1:]))))
