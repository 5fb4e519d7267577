"""A causal surface decision per 3 wheel revolutions, as a car acts on the classifier.

A car does not act on one revolution's class probabilities: it collects a few
revolutions and decides. Here a decision is made at the end of every block of
``k`` (default 3) consecutive accepted revolutions of one wheel, from those
revolutions only (causal: nothing after the block's last revolution is used).
The rule is the mean of the revolutions' log-probabilities, which for the
argmax is the mean of the CNN's logits (the softmax's log-normaliser is the
same for every class of one revolution), i.e. the product of the revolutions'
probabilities renormalised: the naive-Bayes combination of independent
looks at the same surface.

:func:`block_decisions` does this for a batch of recorded runs (the bench);
:class:`BlockDecider` for a stream (a car). Both give the same decisions on the
same revolutions (``tests/test_classifier_decision.py``).
"""

from __future__ import annotations

import numpy as np

from tirenet.errors import InputError

__all__ = ["DECISION_REVOLUTIONS", "combine_block", "block_decisions", "BlockDecider"]

DECISION_REVOLUTIONS = 3
"""Revolutions per decision (the project's specification: a decision per 3 revolutions; about 0.2 s at
40 km/h and 0.05 s at 150 km/h on a 205/55R16)."""

_P_MIN = 1e-12  # floor of a probability before its log (an ONNX softmax can give 0.0)


def combine_block(proba: np.ndarray) -> np.ndarray:
    """One decision's class probabilities from ``k`` revolutions' probabilities.

    Parameters
    ----------
    proba : ndarray, shape (k, n_classes)
        Per-revolution class probabilities (rows sum to 1).

    Returns
    -------
    ndarray, shape (n_classes,)
        ``softmax(mean(log p))``: the renormalised geometric mean.
    """
    p = np.asarray(proba, dtype=float)
    if p.ndim != 2 or p.shape[0] < 1:
        raise InputError(f"proba must be (k >= 1, n_classes), got {p.shape}")
    z = np.log(np.maximum(p, _P_MIN)).mean(axis=0)
    z -= z.max()
    e = np.exp(z)
    return e / e.sum()


def block_decisions(proba: np.ndarray, run_ids, k: int = DECISION_REVOLUTIONS
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Decisions over non-overlapping blocks of ``k`` consecutive revolutions of each run.

    Parameters
    ----------
    proba : ndarray, shape (n, n_classes)
        Per-revolution probabilities, revolutions of a run in time order (rows of one run
        need not be contiguous, their order is kept).
    run_ids : array_like, shape (n,)
        The run (wheel, constant surface) of each revolution.
    k : int
        Revolutions per decision; a run's last ``n_run mod k`` revolutions make no
        decision (the car is still collecting).

    Returns
    -------
    decisions : ndarray, shape (m, n_classes)
        Class probabilities of each decision (:func:`combine_block`).
    last_row : ndarray of int, shape (m,)
        Row of ``proba`` of each decision's last revolution (its label, run and time).
    """
    p = np.asarray(proba, dtype=float)
    rid = np.asarray(run_ids, dtype=object)
    if p.ndim != 2 or rid.shape != (p.shape[0],):
        raise InputError(f"proba (n, n_classes) and run_ids (n,) expected, got {p.shape}, {rid.shape}")
    if k < 1:
        raise InputError(f"k must be >= 1, got {k}")
    out, last = [], []
    _, first = np.unique(rid, return_index=True)
    for r in rid[np.sort(first)]:
        idx = np.flatnonzero(rid == r)
        for b in range(idx.size // k):
            rows = idx[b * k:(b + 1) * k]
            out.append(combine_block(p[rows]))
            last.append(rows[-1])
    if not out:
        return np.zeros((0, p.shape[1])), np.zeros(0, dtype=int)
    return np.vstack(out), np.asarray(last, dtype=int)


class BlockDecider:
    """Streaming form of :func:`block_decisions` for one wheel.

    Parameters
    ----------
    k : int
        Revolutions per decision (default :data:`DECISION_REVOLUTIONS`).

    Examples
    --------
    >>> d = BlockDecider()
    >>> for p in per_revolution_probabilities:   # doctest: +SKIP
    ...     dec = d.update(p)                      # None until the 3rd revolution of a block
    """

    def __init__(self, k: int = DECISION_REVOLUTIONS) -> None:
        if k < 1:
            raise InputError(f"k must be >= 1, got {k}")
        self.k = int(k)
        self._buf: list[np.ndarray] = []

    def reset(self) -> None:
        """Drop the revolutions of the block being collected (e.g. after a rejected stretch)."""
        self._buf = []

    def update(self, proba) -> np.ndarray | None:
        """Add one revolution's probabilities (n_classes,); the decision at a block's end, else None."""
        self._buf.append(np.asarray(proba, dtype=float).ravel())
        if len(self._buf) < self.k:
            return None
        dec = combine_block(np.vstack(self._buf))
        self._buf = []
        return dec
