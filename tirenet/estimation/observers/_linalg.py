"""In-place Kalman corrections for the observers' steps, as plain loops.

Written as array expressions (``x += K * y``, ``P[:, :] = P - np.outer(K, ph)``,
``0.5 * (P + P.T)``, ``P[:, :] = Pn``), every such line made numba compile its broadcasting
checks with their formatted error messages (string building, ``repr`` of shapes): much
of the observer chain's compile time
(:func:`tirenet.estimation.vehicle_state._chain_step`; measured in BENCHMARKS.md, "Compile
time shrunk: element loops instead of array expressions"). These loops do the same
floating-point operations element for element, so the results are bit-identical. The 3x3
and 4x4 matrix products (``F @ P @ F.T``, ``P @ h``) stay on numba's BLAS wrappers: loops
would compile a little faster still but change the last bits of every estimator stream
(OpenBLAS's kernels use fused multiply-adds).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def correct(x, P, k, ph, y):
    """Kalman correction in place: ``x += k*y``, ``P -= outer(k, ph)``.

    ``x`` (n,), ``P`` (n, n); gain ``k`` (n,) and ``ph`` (n,) (``P h'``, or the row of ``P``
    of a state measured directly) must not be views of ``P``; ``y`` the innovation (state
    units). Element for element the operations of ``x += k * y`` and
    ``P[:, :] = P - np.outer(k, ph)``.
    """
    n = x.shape[0]
    for i in range(n):
        x[i] += k[i] * y
    for i in range(n):
        ki = k[i]
        for j in range(n):
            P[i, j] -= ki * ph[j]


@njit(cache=True)
def symmetrize(dst, src):
    """``dst[:, :] = 0.5 * (src + src.T)`` for (n, n) arrays; ``dst`` may be ``src``."""
    n = src.shape[0]
    for i in range(n):
        dst[i, i] = src[i, i]
        for j in range(i + 1, n):
            v = 0.5 * (src[i, j] + src[j, i])
            dst[i, j] = v
            dst[j, i] = v


@njit(cache=True)
def assign(dst, src):
    """``dst[:, :] = src`` for two (n, m) arrays."""
    n, m = src.shape
    for i in range(n):
        for j in range(m):
            dst[i, j] = src[i, j]
