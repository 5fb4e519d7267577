"""The observers' loop-written Kalman corrections equal the array expressions bit for bit."""

import numpy as np
import pytest

from tirenet.estimation.observers._linalg import assign, correct, symmetrize


@pytest.mark.parametrize("n", [2, 3, 4])
def test_correct_and_symmetrize_match_the_array_expressions(n):
    rng = np.random.default_rng(n)
    for _ in range(50):
        a = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-6, 6)
        P = a @ a.T + rng.normal(size=(n, n)) * 1e-9   # not exactly symmetric
        x = rng.normal(size=n)
        s = P[1, 1] + rng.uniform(0.1, 2.0)
        K = P[:, 1] / s
        y = float(rng.normal())
        x_ref = x.copy()
        x_ref += K * y
        P_ref = P - np.outer(K, P[1, :])
        x_new, P_new = x.copy(), P.copy()
        correct(x_new, P_new, K, P_new[1, :].copy(), y)
        assert P_new.tobytes() == P_ref.tobytes()       # before symmetrising: the outer product's order
        P_ref = 0.5 * (P_ref + P_ref.T)
        symmetrize(P_new, P_new)
        assert x_new.tobytes() == x_ref.tobytes()
        assert P_new.tobytes() == P_ref.tobytes()
        out = np.empty((n, n))
        symmetrize(out, P)
        assert out.tobytes() == (0.5 * (P + P.T)).tobytes()
        assign(out, P)
        assert out.tobytes() == P.tobytes()
