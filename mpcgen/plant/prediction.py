"""Prediction matrices of the predictive controllers (Kobayashi et al. 1999, eqs 8-10).

For x(t+1) = A x(t) + B u(t), y = C x with delay d (the smallest j with
C A^(j-1) B != 0), the outputs from t+d to t+N are

    Y = [y(t+d); ...; y(t+N)] = G1 U + G2 x(t),   U = [u(t); ...; u(t+N-d)],

with G1 the block lower-triangular Toeplitz matrix of the Markov parameters,
block (i, j) = C A^(d-1+i-j) B for i >= j (eq 9), and
G2 = [C A^d; C A^(d+1); ...; C A^N] (eq 10).  A control horizon Nu < N-d+1
holds the input after u(t+Nu-1) constant: the block columns from Nu on are
summed into the last kept one, as in Clarke's GPC.
"""

from __future__ import annotations

import numpy as np

from ..errors import LTIError
from .lti import as_discrete_lti

__all__ = ["prediction_matrices", "horizon_length"]


def _positive_int(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise LTIError(f"{name} must be an integer, got {value!r}")
    return int(value)


def horizon_length(N, d):
    """Number of predicted samples N - d + 1 (length of Y and U)."""
    return N - d + 1


def prediction_matrices(sysd, N, d=None, Nu=None):
    """G1 and G2 of Kobayashi et al. 1999, eqs (8)-(10), for a (MIMO) discrete plant.

    Parameters
    ----------
    sysd : DiscreteLTI
        The plant x+ = A x + B u, y = C x (D is ignored: the laws assume a
        strictly proper plant).
    N : int
        Prediction horizon: outputs up to y(t+N) are predicted.
    d : int, optional
        Delay; computed as the smallest j with C A^(j-1) B != 0 when omitted.
    Nu : int, optional
        Control horizon (number of free input moves), 1 <= Nu <= N-d+1;
        the full N-d+1 when omitted.

    Returns
    -------
    G1 : ndarray, shape (ny (N-d+1), nu Nu)
        Block lower-triangular Toeplitz matrix, block (i, j) = C A^(d-1+i-j) B (eq 9),
        with the block columns from Nu on summed into column Nu-1.
    G2 : ndarray, shape (ny (N-d+1), nx)
        [C A^d; ...; C A^N] (eq 10).

    Raises
    ------
    LTIError
        N < d, Nu out of range, or C A^(j-1) B = 0 for all j <= N.
    """
    sysd = as_discrete_lti(sysd, "prediction_matrices")
    N = _positive_int(N, "N")
    if N < 1:
        raise LTIError(f"N must be >= 1, got {N}")
    if d is None:
        try:
            d = sysd.delay(jmax=N)
        except LTIError:
            raise LTIError(f"C A^(j-1) B = 0 for every j <= N = {N}: the input never reaches the "
                           "predicted outputs") from None
    d = _positive_int(d, "d")
    if d < 1:
        raise LTIError(f"the delay d must be >= 1, got {d}")
    if N < d:
        raise LTIError(f"the horizon N = {N} is shorter than the delay d = {d}")
    L = horizon_length(N, d)
    Nu = L if Nu is None else _positive_int(Nu, "Nu")
    if not 1 <= Nu <= L:
        raise LTIError(f"the control horizon Nu must be in 1..N-d+1 = 1..{L}, got {Nu}")
    A, B, C = sysd.A, sysd.B, sysd.C
    ny, nu = C.shape[0], B.shape[1]
    markov = [C @ np.linalg.matrix_power(A, k) @ B for k in range(N)]   # markov[k] = C A^k B
    if not any(np.any(M != 0) for M in markov[d - 1:]):
        raise LTIError(f"C A^(j-1) B = 0 for every j in {d}..{N}: the input never reaches the predicted outputs")
    G1 = np.zeros((ny * L, nu * L))
    for i in range(L):
        for j in range(i + 1):
            G1[i * ny:(i + 1) * ny, j * nu:(j + 1) * nu] = markov[d - 1 + i - j]
    if Nu < L:
        held = G1[:, (Nu - 1) * nu:].reshape(ny * L, L - Nu + 1, nu).sum(axis=1)
        G1 = np.hstack([G1[:, :(Nu - 1) * nu], held])
    G2 = np.vstack([C @ np.linalg.matrix_power(A, d + i) for i in range(L)])
    return G1, G2
