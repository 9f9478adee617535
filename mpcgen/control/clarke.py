"""Clarke's generalised predictive control (GPC) on a CARIMA model.

The conventional method of Kobayashi et al. 1999 (Kobayashi et al. 1999, section 3.1) and the
GPC part of Yanou et al. (Yanou, Minami, Matsuno, section 4.1); the algorithm is
Clarke, Mohtadi and Tuffs (1987), *Generalized Predictive Control, Part I*.

Polynomials in z^-1 are 1-D arrays of coefficients ``[c0, c1, ...]``, ``c0``
multiplying z^0, so ``[1, -0.9]`` is 1 - 0.9 z^-1.

Model and law
-------------
The plant is the CARIMA model (Kobayashi et al. 1999, eqs 38-39)::

    A(z^-1) y(t) = B(z^-1) u(t-1) + C(z^-1) e(t) / Δ,   Δ = 1 - z^-1,

with A and C monic.  The Diophantine equation (eq 40)
``C = E_j A Δ + z^-j F_j`` (deg E_j = j - 1) is solved by the recursion of
Clarke et al. and gives the j-step predictor
``ŷ(t+j) = G_j Δu(t+j-1) + Γ_j Δu(t-1)/C + F_j y(t)/C`` with
``E_j B = G_j C + z^-j Γ_j`` (deg G_j < j).  Stacking j = N1..N2 gives
``Ŷ = G ΔU + f``; minimising eq 41::

    J = Σ_{j=N1..N2} (ŷ(t+j) - r(t+j))² + λ Σ_{j=1..Nu} Δu(t+j-1)²

gives ``ΔU = (GᵀG + λI)⁻¹ Gᵀ (R - f)``, of which only the first row
``k`` is applied (receding horizon): ``Δu(t) = k (R - f)``.  Beyond the control
horizon Δu = 0, i.e. the input is held constant.

``integrate=False`` is the variant of Yanou et al. (eqs 17-40): the same
construction without Δ, on the deviation system ``A ỹ(t) = z^-1 B ũ(t)``
with ``ỹ = y - w``, ``ũ = u - K w`` and ``K = A(1)/B(1)`` (eq 35), the cost
taken on ũ instead of Δu (eq 30) and, beyond Nu, ũ held constant.

Both laws are returned in the polynomial form (Åström-Wittenmark notation, for
a set point w that is constant over the prediction horizon)::

    R(z^-1) u(t) = T(z^-1) w(t) - S(z^-1) y(t)

* ``integrate=True``: R = Δ (C + z^-1 Σ k_j Γ_j), S = Σ k_j F_j,
  T = C Σ k_j (with a set-point preview, T w(t) is C Σ_j k_j r(t+j));
* ``integrate=False``: R = C + z^-1 Σ k_j Γ_j = 1 + z^-1 S_p,
  S = Σ k_j F_j = F_p, T = S + R K (Yanou et al., eqs 31-37).

The closed loop is ``y = z^-1 B T / (A R + z^-1 B S) w`` (eq 40 of Yanou et al.,
whose T[z^-1], eq 39, is our closed-loop denominator A R + z^-1 B S; the
letters R and S of Yanou et al., eqs 25-27, are our G_1 and Γ_1 -- the names
here follow the RST convention, not the paper's).

The numbers of Yanou et al.
-----------------------
Plant y = 0.8 z^-1 / (1 - 0.9 z^-1) u (eq 41), N1 = N2 = Nu = 1, λ = 10:
F_1 = 0.9, r_0 = 0.8, S_1 = 0, F_p = 0.72/10.64 = 0.0676692, K = 0.125,
so u = 0.192669 w - 0.0676692 y (printed 0.1927, 0.0677, eq 42) and
y = 0.154135 z^-1 / (1 - 0.845865 z^-1) w (printed 0.1541, 0.8459, eq 43),
whose DC gain is exactly 1.

"Open-loop gain" in Yanou et al. is the steady-state gain from w to y when the
feedback signal y is cut (section 3, eqs 11-16; section 4.1, eqs 44-45): the
controller then gives u = C_1 w = 0.1927 w (eq 44) and the plant
y = z^-1 B T / (A R) w (eq 45).  Its DC gain B(1)T(1)/(A(1)R(1)) is the
strong stability rate s(0) = 1/(Y(1) D(1)) of eq 16, the ratio of the
open-loop to the closed-loop (= 1) steady-state gain.

Printed numbers that do not reproduce
-------------------------------------
Eq 45 prints ``0.1542 z^-1 / (1 - 0.9 z^-1)`` and the text an open-loop gain
of 1.542.  The exact values are 0.8 × 0.192669 = 0.154135 (the same numerator
as eq 43, printed 0.1541 there) and 0.154135 / 0.1 = 1.541353, which rounds to
1.541.  The printed 0.1542 and 1.542 come from multiplying the *rounded* gain
0.1927 of eq 42: 0.8 × 0.1927 = 0.15416 and 0.15416 / 0.1 = 1.5416.  The test
suite checks both: the exact value and that the rounded gain gives 1.542.
(The text around eqs 44-45 also says "closed loop" where it means the open
loop with the feedback cut.)

Kobayashi et al. 1999 prints the Diophantine equation and the cost (eqs 40-41) in terms of
the delay d and N (predictions j = d..N, N - d + 1 input moves); that is
N1 = d, N2 = N, Nu = N - d + 1 here.  Its polynomials are written Â(z) but are
polynomials in z^-1, as eq 40 (with z^-j) shows.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal as ssig

from ..errors import DimensionError, GPCDesignError, LTIError
from ..normalize import as_int, as_vector
from .base import Controller, complex_list
from .polynomials import (DELTA, ControllerPolynomials, as_poly, cancel_common, long_division, polyadd, polymul,
                          polyval, shift, trim)

__all__ = [
    "GPCDesignError",
    "ControllerPolynomials",
    "ClarkeGPC",
    "clarke_gpc",
    "matrix_polynomials",
    "row_realisation",
    "polymul",
    "polyadd",
    "polyval",
    "diophantine",
    "diophantine_all",
    "DELTA",
]



# ---------------------------------------------------------------- polynomials

def diophantine(A, j, C=1, integrate=True):
    """Solve C = E_j A Δ + z^-j F_j (Kobayashi et al. 1999, eq 40; Yanou et al., eq 22 with Δ = 1).

    Parameters
    ----------
    A : array_like
        Monic polynomial A(z^-1).
    j : int
        Prediction step, j >= 1.
    C : array_like, optional
        Noise polynomial C(z^-1) (1 by default, as in both papers).
    integrate : bool, optional
        With Δ = 1 - z^-1 (CARIMA, default); ``False`` solves C = E_j A + z^-j F_j.

    Returns
    -------
    E, F : ndarray
        E_j of degree j - 1 (``len(E) == j``) and F_j, of length
        ``max(len(C) - j, len(A Δ) - 1)``.

    Raises
    ------
    LTIError
        If A is not monic.
    DimensionError
        If A or C is not a finite 1-D coefficient array.
    GPCDesignError
        If j is not an integer >= 1.
    """
    A = as_poly(A, "A", monic=True)
    C = as_poly(C, "C")
    j = as_int(j, "j", 1, GPCDesignError)
    At = np.convolve(A, DELTA) if integrate else A
    return long_division(C, At, j)


def diophantine_all(A, N2, C=1, integrate=True):
    """E_j, F_j of :func:`diophantine` for every j = 1..N2, by one run of the recursion.

    Parameters
    ----------
    A : array_like
        Monic polynomial A(z^-1).
    N2 : int
        Last prediction step, N2 >= 1.
    C : array_like, optional
        Noise polynomial C(z^-1), 1 by default.
    integrate : bool, optional
        With Δ (default) or without.

    Returns
    -------
    list of (ndarray, ndarray)
        Entry j - 1 is (E_j, F_j).
    """
    A = as_poly(A, "A", monic=True)
    C = as_poly(C, "C")
    N2 = as_int(N2, "N2", 1, GPCDesignError)
    At = np.convolve(A, DELTA) if integrate else A
    out = []
    E = np.zeros(0)
    F = C.copy()
    for _ in range(N2):
        q, F = long_division(F, At, 1)  # one more step of the same recursion
        E = np.concatenate([E, q])
        out.append((E.copy(), F.copy()))
    return out


# ---------------------------------------------------------------- the matrix-polynomial model

def _depth(v):
    d = 0
    while (isinstance(v, (list, tuple)) or (isinstance(v, np.ndarray) and v.ndim > 0)) and len(v):
        v = v[0]
        d += 1
    return d


def _is_siso_pair(A_poly, B_poly):
    """Whether (A_poly, B_poly) are two polynomials (SISO) rather than a diagonal and a matrix of them."""
    dA, dB = _depth(A_poly), _depth(B_poly)
    if dA <= 1 and dB <= 1:
        return True
    if dA <= 1:
        raise DimensionError(f"B_poly must be a 1-D coefficient array as A_poly is one polynomial (SISO; for MIMO "
                             f"give A_poly as a list of ny polynomials), got {B_poly!r}")
    if dA > 2 or dB < 2 or dB > 3:
        raise DimensionError(f"A_poly must be a list of ny polynomials and B_poly ny rows of nu polynomials "
                             f"(MIMO), got A_poly {A_poly!r} and B_poly {B_poly!r}")
    return False


def _matrix_model(A_poly, B_poly):
    """The diagonal A = diag(A_1 ... A_ny) and the ny x nu matrix B of polynomials, checked."""
    if not isinstance(A_poly, (list, tuple, np.ndarray)) or not len(A_poly):
        raise DimensionError(f"A_poly must be one polynomial (SISO) or a list of ny polynomials (the diagonal of "
                             f"A(z^-1)), got {A_poly!r}")
    ny = len(A_poly)
    A = [as_poly(a, f"A_poly[{i}]", monic=True) for i, a in enumerate(A_poly)]
    if not isinstance(B_poly, (list, tuple, np.ndarray)) or len(B_poly) != ny:
        raise DimensionError(f"B_poly must be {ny} rows (one per output, as A_poly) of nu polynomials, got "
                             f"{len(B_poly) if isinstance(B_poly, (list, tuple, np.ndarray)) else B_poly!r} rows")
    rows = [list(r) if isinstance(r, (list, tuple, np.ndarray)) else None for r in B_poly]
    nu = len(rows[0]) if rows[0] is not None else 0
    for i, r in enumerate(rows):
        if r is None or len(r) != nu or nu == 0:
            raise DimensionError(f"B_poly[{i}] must be a row of {max(nu, 1)} polynomials (one per input, as "
                                 f"B_poly[0]), got {B_poly[i]!r}")
    B = [[as_poly(b, f"B_poly[{i}][{l}]") for l, b in enumerate(r)] for i, r in enumerate(rows)]
    for i, r in enumerate(B):
        if not any(np.any(b) for b in r):
            raise LTIError(f"B_poly[{i}] is zero: no input reaches output {i}")
    return A, B


def _per_channel(value, n, name, what):
    """A weight >= 0 for each of n channels (one number for all, or n of them)."""
    vals = np.atleast_1d(np.asarray(value, dtype=object)).reshape(-1)
    if vals.size == 1:
        vals = np.repeat(vals, n)
    if vals.size != n:
        raise GPCDesignError(f"{name} must be one number or {n} (one per {what}), got {vals.size}: {value!r}")
    out = np.zeros(n)
    for i, v in enumerate(vals):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(v) or v < 0:
            raise GPCDesignError(f"{name} must be finite numbers >= 0 (one per {what}), got {value!r}")
        out[i] = float(v)
    return out


def _reachable_basis(A, B):
    """An orthonormal basis of the reachable subspace of (A, B): block Krylov with re-orthogonalisation."""
    n = A.shape[0]
    basis = np.zeros((n, 0))
    nA = max(np.linalg.norm(A, 2), 1e-300)
    block = B / max(np.linalg.norm(B, 2), 1e-300)
    while basis.shape[1] < n and block.size:
        for _ in range(2):
            block = block - basis @ (basis.T @ block)
        U, s, _ = np.linalg.svd(block, full_matrices=False)
        new = U[:, s > 1e-10]
        if not new.shape[1]:
            break
        basis = np.hstack([basis, new])
        block = A @ new / nA
    return basis


def row_realisation(sys, i):
    """A minimal realisation of output i's row of a DiscreteLTI (its reachable and observable part).

    Parameters
    ----------
    sys : DiscreteLTI
    i : int
        The output.

    Returns
    -------
    A, B, C : ndarray
        (n_i x n_i, n_i x nu, 1 x n_i): y_i = C (zI - A)^-1 B u, with n_i the McMillan degree of the row.
    """
    T = _reachable_basis(sys.A, sys.B)
    Ar, Br, Cr = T.T @ sys.A @ T, T.T @ sys.B, sys.C[i:i + 1] @ T
    O = _reachable_basis(Ar.T, Cr.T)
    return O.T @ Ar @ O, O.T @ Br, Cr @ O


def matrix_polynomials(sys):
    """The matrix-polynomial CARIMA model of a MIMO DiscreteLTI (Camacho and Bordons 2007, section 6.1).

    A(z^-1) = diag(A_1 ... A_ny) with A_i the least common denominator of output i's row (the
    characteristic polynomial of its minimal realisation, :func:`row_realisation`) and B_il(z^-1)
    with y_i = z^-1 B_il / A_i u_l; a delay of d samples is d - 1 leading zeros of B_il.

    Parameters
    ----------
    sys : DiscreteLTI

    Returns
    -------
    A : list of ndarray
        The ny polynomials of the diagonal.
    B : list of list of ndarray
        ny rows of nu polynomials.

    Raises
    ------
    LTIError
        Direct feed-through, or an output that no input reaches.
    """
    if np.any(np.abs(sys.D) > 0):
        raise LTIError(f"sys has direct feed-through D = {np.asarray(sys.D).tolist()}; GPC needs u(t) to act on "
                       "y(t+1) at the earliest")
    A_rows, B_rows = [], []
    for i in range(sys.ny):
        Ai, Bi, Ci = row_realisation(sys, i)
        n = Ai.shape[0]
        if n == 0:
            raise LTIError(f"output {i} ({sys.output_names[i]}) is reached by no input")
        den = np.real(np.poly(Ai))
        den = np.where(np.abs(den) <= 1e-14 * np.abs(den).max(), 0.0, den)
        row = []
        for l in range(sys.nu):
            num, _ = ssig.ss2tf(Ai, Bi[:, l:l + 1], Ci, np.zeros((1, 1)))
            num = np.atleast_1d(np.squeeze(num))
            scale = max(np.abs(num).max(), 1e-300)
            b = np.where(np.abs(num[1:]) <= 1e-12 * scale, 0.0, num[1:])
            row.append(trim(b))
        A_rows.append(trim(den))
        B_rows.append(row)
    return A_rows, B_rows


# ---------------------------------------------------------------- the controller

class ClarkeGPC(Controller):
    """Clarke's GPC, SISO or MIMO, with Δ (CARIMA, Kobayashi et al. 1999 eqs 38-41) or on the deviation system (Yanou et al.).

    MIMO (Camacho and Bordons 2007, section 6.1): ``A_poly`` is the diagonal A_1 ... A_ny of
    A(z^-1) (A_i the common denominator of output i's row) and ``B_poly`` the ny x nu matrix of
    B_il, so each output is A_i y_i(t) = Σ_l B_il u_l(t-1) + e_i(t)/Δ.  The Diophantine equation
    1 = E_ij A_i Δ + z^-j F_ij is solved per output, the prediction is stacked time-major,
    Ŷ = [ŷ(t+N1); ...; ŷ(t+N2)] = G ΔU + f with ΔU = [Δu(t); ...; Δu(t+Nu-1)] (nu each), and the
    cost Σ_j ‖ŷ(t+j) - r(t+j)‖²_δ + Σ_k ‖Δu(t+k)‖²_λ (δ per output, λ per input) gives
    ΔU = (GᵀΔG + Λ)⁻¹ GᵀΔ (R - f), of which the first nu rows K are applied.

    Parameters
    ----------
    A_poly : array_like or list of array_like
        Monic A(z^-1) of the model A y(t) = B u(t-1) + C e(t)/Δ (Kobayashi et al. 1999, eq 38); MIMO:
        the ny monic polynomials of the diagonal.
    B_poly : array_like or list of list of array_like
        B(z^-1), the polynomial of u(t-1) (leading zeros for a longer delay); MIMO: ny rows of nu.
    N1, N2 : int
        Prediction horizon, 1 <= N1 <= N2 (Kobayashi et al. 1999 eq 41 uses N1 = d, N2 = N), every output.
    Nu : int
        Control horizon, 1 <= Nu <= N2; the inputs are held constant after it.
    lam : float or sequence of float
        Weight λ >= 0 of the input moves (λc of Kobayashi et al. 1999, λ of Yanou et al.); one per input
        or one for all.
    C_poly : array_like, optional
        Monic, stable noise polynomial C(z^-1) (1 by default, as in both papers; MIMO: 1 only).
    integrate : bool, optional
        ``True`` (default): Clarke's law on Δu.  ``False``: Yanou et al.'s variant
        without Δ on ỹ = y - w, ũ = u - K w, K = A(1)/B(1) (eqs 21, 35), SISO only.
    delta : float or sequence of float, optional
        Weight δ >= 0 of each output's tracking error (1 by default); one per output or one for all.

    Attributes
    ----------
    G : ndarray
        The (N2 - N1 + 1) ny x Nu nu matrix of step-response (``integrate=True``) or
        impulse-response (``integrate=False``) coefficients, from E_j B.
    gain_K : ndarray
        The first nu rows of (GᵀΔG + Λ)⁻¹GᵀΔ (nu x (N2 - N1 + 1) ny), the weights of
        r(t+N1) ... r(t+N2) (SISO: its one row is ``k``).
    k : ndarray
        SISO: first row of (GᵀG + λI)⁻¹Gᵀ, the weights of r(t+N1) ... r(t+N2).
    E, F : list of ndarray
        SISO: E_j and F_j of the Diophantine equation for j = N1..N2 (MIMO: ``E_rows[i]``, ``F_rows[i]``).
    Gj, Gamma : list of ndarray
        SISO: E_j B = G_j C + z^-j Γ_j, for j = N1..N2 (Yanou et al. eq 25: R_1, S_1); MIMO:
        ``Gamma_rows[i][l]`` per output and input.
    K : float or None
        SISO: the steady input per unit set point A(1)/B(1) (``integrate=False`` only).
    R_law, S_law : list of list of ndarray
        The law R(z^-1) u(t) = ρ(t) - S(z^-1) y(t) as nu x nu and nu x ny polynomial matrices, with
        R = R0 Δ, R0 = I + z^-1 Σ K Γ and ρ(t) = K R (with Δ, C = 1).
    sys : DiscreteLTI or None
        The model it was designed on (:meth:`from_lti`).
    measures, horizon
        ``"output"`` and N2: :meth:`step` reads r(t) ... r(t+N2).

    Raises
    ------
    GPCDesignError
        N1 < 1, N2 < N1, Nu < 1 or Nu > N2, λ or δ < 0 or not finite or of the wrong count; MIMO with
        ``integrate=False``, with C != 1 or with more outputs than inputs.
    LTIError
        A or C not monic, C unstable, B zero, B(1) = 0 without Δ, or a singular
        GᵀG with λ = 0.
    DimensionError
        A coefficient array that is not 1-D or contains NaN/Inf.
    """

    kind = "clarke"
    measures = "output"

    def __init__(self, A_poly, B_poly, N1, N2, Nu, lam, C_poly=1, integrate=True, delta=1.0):
        self.siso = _is_siso_pair(A_poly, B_poly)
        if self.siso:
            A = as_poly(A_poly, "A_poly", monic=True)
            B = as_poly(B_poly, "B_poly", allow_zero=False)
            self.A_rows, self.B_rows = [A], [[B]]
        else:
            self.A_rows, self.B_rows = _matrix_model(A_poly, B_poly)
            A, B = self.A_rows, self.B_rows
        self._ny, self._nu = len(self.A_rows), len(self.B_rows[0])
        C = as_poly(C_poly, "C_poly", monic=True)
        N1 = as_int(N1, "N1", 1, GPCDesignError)
        N2 = as_int(N2, "N2", 1, GPCDesignError)
        Nu = as_int(Nu, "Nu", 1, GPCDesignError)
        if N2 < N1:
            raise GPCDesignError(f"N2 must be >= N1 = {N1}, got N2 = {N2}")
        if Nu > N2:
            raise GPCDesignError(f"Nu must be <= N2 = {N2} (later moves do not reach the predicted outputs), "
                                 f"got Nu = {Nu}")
        if self.siso:
            if isinstance(lam, (bool, np.bool_)) or not isinstance(lam, (int, float, np.integer, np.floating)):
                raise GPCDesignError(f"lam must be a number >= 0, got {lam!r}")
            if not math.isfinite(lam) or lam < 0:
                raise GPCDesignError(f"lam must be a finite number >= 0, got {lam!r}")
        self.lams = _per_channel(lam, self._nu, "lam", "input")
        self.deltas = _per_channel(delta, self._ny, "delta", "output")
        if C.size > 1 and np.any(np.abs(np.roots(C)) >= 1.0):
            raise LTIError(f"C_poly must be stable (all roots of z^nc C(z^-1) inside the unit circle), "
                           f"got roots {np.roots(C).tolist()}")
        if not self.siso:
            shape = f"{self._ny} outputs and {self._nu} inputs"
            if not integrate:
                raise GPCDesignError(f"integrate=False (Yanou et al.'s deviation system) is SISO; the plant has "
                                     f"{shape}: use integrate=True (Clarke's GPC on Δu)")
            if C.size != 1 or C[0] != 1.0:
                raise GPCDesignError(f"the MIMO Clarke GPC supports C(z^-1) = 1 only (the plant has {shape}), "
                                     f"got C = {C.tolist()}")
            if self._ny > self._nu:
                raise GPCDesignError(f"Clarke's GPC needs at least as many inputs as outputs to track every set "
                                     f"point offset-free; the plant has {shape}")
        self.A_poly, self.B_poly, self.C_poly = A, B, C
        self.N1, self.N2, self.Nu = N1, N2, Nu
        self.lam = float(self.lams[0]) if np.all(self.lams == self.lams[0]) else self.lams.tolist()
        self.delta = float(self.deltas[0]) if np.all(self.deltas == self.deltas[0]) else self.deltas.tolist()
        self.integrate = bool(integrate)
        if self.integrate:
            self.K = None
        else:
            B1 = polyval(B)
            if abs(B1) <= 1e-12 * np.abs(B).max():
                raise LTIError("B_poly(1) = 0: the plant has no steady-state gain, so K = A(1)/B(1) "
                               "(Yanou et al., eq 35) does not exist; use integrate=True")
            self.K = float(polyval(A) / B1)
        self.horizon = self.N2
        self._design()

    @property
    def nu(self):
        """Number of inputs (of the polynomial model)."""
        return self._nu

    @property
    def ny(self):
        """Number of outputs (of the polynomial model)."""
        return self._ny

    # ------------------------------------------------------------ construction
    @classmethod
    def from_lti(cls, sys, N1, N2, Nu, lam, C_poly=1, integrate=True, delta=1.0):
        """Build from a :class:`~mpcgen.plant.lti.DiscreteLTI` (SISO or MIMO, :meth:`polynomials_from_lti`).

        SISO: the transfer function ``sys.tf()`` (num/den in descending powers of z,
        den monic of degree n) is rewritten in z^-1 by multiplying by z^-n:
        A = den, and the numerator, padded to n + 1 coefficients, is z^-1 B.
        Its z^0 coefficient must be zero (no feed-through); one z^-1 is
        stripped, so B is the polynomial of u(t-1) and a longer delay d stays as
        d - 1 leading zeros of B.  MIMO: :func:`matrix_polynomials`.  Other parameters as
        for :class:`ClarkeGPC`.

        Raises
        ------
        LTIError
            If ``sys`` is not a DiscreteLTI, or has direct feed-through.
        """
        from ..plant.lti import as_discrete_lti

        sys = as_discrete_lti(sys, "ClarkeGPC.from_lti")
        A, B = cls.polynomials_from_lti(sys)
        obj = cls(A, B, N1, N2, Nu, lam, C_poly=C_poly, integrate=integrate, delta=delta)
        obj.sys = sys
        return obj

    @staticmethod
    def polynomials_from_lti(sys):
        """(A, B) in z^-1 with y = z^-1 B / A u: two polynomials (SISO) or :func:`matrix_polynomials` (MIMO)."""
        if sys.nu != 1 or sys.ny != 1:
            return matrix_polynomials(sys)
        num, den = sys.tf()
        den = np.asarray(den, dtype=float)
        num = np.atleast_1d(np.asarray(num, dtype=float))
        n = den.size - 1
        if num.size > n + 1:
            raise LTIError(f"improper transfer function: numerator degree {num.size - 1} > {n}")
        padded = np.concatenate([np.zeros(n + 1 - num.size), num])
        scale = max(np.abs(padded).max(), 1e-300)
        if abs(padded[0]) > 1e-12 * scale:
            raise LTIError(f"sys has direct feed-through D = {padded[0]!r}; GPC needs u(t) to act on "
                           "y(t+1) at the earliest")
        if n == 0:
            raise LTIError("sys is a static gain; GPC needs a model with at least one state")
        A = den / den[0]
        B = padded[1:] / den[0]
        B = np.where(np.abs(B) <= 1e-14 * scale, 0.0, B)
        if not np.any(B):
            raise LTIError("the input of sys does not reach its output (zero transfer function)")
        return A, trim(B)

    def _design(self):
        C = self.C_poly
        N1, N2, Nu, ny, nu = self.N1, self.N2, self.Nu, self._ny, self._nu
        self.E_rows, self.F_rows, self.Gj_rows, self.Gamma_rows = [], [], [], []
        g = []
        for i in range(ny):
            ed = diophantine_all(self.A_rows[i], N2, C, self.integrate)
            Es, Fs, Gjs, Gams = [], [], [[] for _ in range(nu)], [[] for _ in range(nu)]
            # G_j: the first j terms of E_j B / C (step response with Δ, impulse response without)
            for j in range(N1, N2 + 1):
                E, F = ed[j - 1]
                Es.append(E)
                Fs.append(F)
                for l in range(nu):
                    Gj, Gam = long_division(np.convolve(E, self.B_rows[i][l]), C, j)
                    Gjs[l].append(Gj)
                    Gams[l].append(Gam)
            self.E_rows.append(Es)
            self.F_rows.append(Fs)
            self.Gj_rows.append(Gjs)
            self.Gamma_rows.append(Gams)
            g.append([Gjs[l][-1] for l in range(nu)])  # G_N2 holds g_0 ... g_(N2-1); every G_j is a prefix
        steps = N2 - N1 + 1
        G = np.zeros((steps * ny, Nu * nu))  # rows (j, i) and columns (k, l), time-major
        for s, j in enumerate(range(N1, N2 + 1)):
            for i in range(ny):
                r = s * ny + i
                for c in range(Nu):
                    if j - 1 - c >= 0:
                        for l in range(nu):
                            G[r, c * nu + l] = g[i][l][j - 1 - c]
                if not self.integrate and Nu < j:
                    # ũ held at ũ(t+Nu-1) beyond the control horizon: sum the remaining columns
                    G[r, Nu - 1] = g[i][0][:j - Nu + 1].sum()
        self.G = G
        sd = np.sqrt(np.tile(self.deltas, steps))
        Gw = sd[:, None] * G
        H = Gw.T @ Gw + np.diag(np.tile(self.lams, Nu))
        if np.linalg.cond(H) > 1e12:
            raise LTIError(f"G^T G + lam I is singular (lam = {self.lam}, rank of G = "
                           f"{np.linalg.matrix_rank(G)} < Nu = {Nu * nu}); use lam > 0")
        self.gain_matrix = np.linalg.solve(H, Gw.T * sd)
        Kg = self.gain_matrix[:nu].copy()
        # the polynomial form: R0 = C I + z^-1 Σ K Γ, S = Σ K F (per input m)
        nG = max(Gm.size for rows in self.Gamma_rows for per in rows for Gm in per)
        nF = max(Fm.size for rows in self.F_rows for Fm in rows)
        self.R0_law, self.R_law, self.S_law = [], [], []
        for m in range(nu):
            Gam_k = [np.zeros(nG) for _ in range(nu)]
            F_k = [np.zeros(nF) for _ in range(ny)]
            for s in range(steps):
                for i in range(ny):
                    kj = Kg[m, s * ny + i]
                    for l in range(nu):
                        Gm = self.Gamma_rows[i][l][s]
                        Gam_k[l][:Gm.size] += kj * Gm
                    Fm = self.F_rows[i][s]
                    F_k[i][:Fm.size] += kj * Fm
            R0 = [trim(polyadd(C if l == m else np.zeros(1), shift(Gam_k[l], 1))) for l in range(nu)]
            self.R0_law.append(R0)
            self.R_law.append([trim(np.convolve(p, DELTA)) if self.integrate else trim(p) for p in R0])
            self.S_law.append(F_k)
        self.gain_K = Kg
        if self.siso:
            self.E, self.F, self.Gj, self.Gamma = (self.E_rows[0], self.F_rows[0], self.Gj_rows[0][0],
                                                   self.Gamma_rows[0][0])
            self.k = Kg[0].copy()
            R0, S = self.R0_law[0][0], self.S_law[0][0]
            if self.integrate:
                R = np.convolve(R0, DELTA)
                Tv = C.copy()  # acts on ρ(t) = Σ k_j r(t+j)
                T = self.k.sum() * C
            else:
                R = R0
                T = polyadd(S, self.K * R0)  # F_p + (1 + z^-1 S_p) K   (Yanou et al., eq 36)
                Tv = T
            self._poly = ControllerPolynomials(trim(R), trim(S), trim(T))
            self.R_law, self.S_law = [[self._poly.R]], [[self._poly.S]]
            self._Tv = trim(Tv)
        else:
            self.S_law = [[trim(p) for p in row] for row in self.S_law]
            self._poly = None
            self._Tv = np.ones(1)
        self.reset()

    def _siso_only(self, what):
        if not self.siso:
            raise GPCDesignError(f"{what} is a SISO transfer-function view of Clarke's GPC; this one has "
                                 f"{self._ny} outputs and {self._nu} inputs (use R_law, S_law, gain_K and "
                                 "closed_loop_poles)")

    # ------------------------------------------------------------ the law
    @property
    def setpoint_polynomial(self):
        """The polynomial the law applies to its set-point signal: C on ρ(t) = Σ k_j r(t+j) with Δ, T on w otherwise."""
        return self._Tv

    def controller_polynomials(self):
        """R, S, T of R(z^-1) u(t) = T(z^-1) w(t) - S(z^-1) y(t) for a set point w (SISO).

        For ``integrate=True`` R contains the factor Δ and T = C Σ k_j (r(t+j)
        = w(t) over the horizon); for ``integrate=False`` these are eqs 36-37
        of Yanou et al. (R = 1 + z^-1 S_p, S = F_p, T = F_p + (1 + z^-1 S_p) K).

        Returns
        -------
        ControllerPolynomials
            Copies of (R, S, T).
        """
        self._siso_only("controller_polynomials()")
        R, S, T = self._poly
        return ControllerPolynomials(R.copy(), S.copy(), T.copy())

    def closed_loop(self):
        """Transfer function from the set point w to y, as (num, den) in z^-1 (SISO).

        y = z^-1 B T / (A R + z^-1 B S) w (Yanou et al., eq 40), for a set point
        constant over the horizon; the factor C common to both is cancelled.
        den is normalised to den[0] = 1.

        Returns
        -------
        num, den : ndarray
        """
        self._siso_only("closed_loop()")
        R, S, T = self._poly
        A, B = self.A_poly, self.B_poly
        num = shift(np.convolve(B, T), 1)
        den = polyadd(np.convolve(A, R), shift(np.convolve(B, S), 1))
        num, den = cancel_common(num, den, self.C_poly)
        num, den = num / den[0], den / den[0]
        return trim(num, 1e-14 * max(np.abs(num).max(), 1e-300)), trim(den, 1e-14)

    def closed_loop_matrix_polynomial(self):
        """The nominal closed loop y, u of the polynomial model as ξ(t+1) = M ξ(t) (any size).

        ξ(t) = [y(t-1) ... y(t-p); u(t-1) ... u(t-p)] (each ny or nu entries, newest first), from
        A_i y_i(t) = Σ_l B_il u_l(t-1) and R u(t) = -S y(t) (C = 1).  Its eigenvalues are the
        closed-loop poles with p - deg zeros at the origin.

        Returns
        -------
        ndarray
        """
        ny, nu = self._ny, self._nu
        p = max([a.size - 1 for a in self.A_rows] + [b.size for r in self.B_rows for b in r]
                + [s.size for r in self.S_law for s in r] + [x.size - 1 for r in self.R_law for x in r] + [1])
        n = p * (ny + nu)
        yi = lambda k, i: k * ny + i                 # y(t-1-k)_i in ξ(t)
        ui = lambda k, l: p * ny + k * nu + l        # u(t-1-k)_l in ξ(t)
        Y = np.zeros((ny, n))                        # y(t) = Y ξ(t)
        for i in range(ny):
            a = self.A_rows[i]
            for k in range(1, a.size):
                Y[i, yi(k - 1, i)] -= a[k] / a[0]
            for l in range(nu):
                for k, b in enumerate(self.B_rows[i][l]):
                    Y[i, ui(k, l)] += b / a[0]
        Uc = np.zeros((nu, n))                       # u(t) = Uc ξ(t)
        for m in range(nu):
            for i in range(ny):
                S = self.S_law[m][i]
                Uc[m] -= S[0] * Y[i]
                for k in range(1, S.size):
                    Uc[m, yi(k - 1, i)] -= S[k]
            for l in range(nu):
                R = self.R_law[m][l]
                for k in range(1, R.size):
                    Uc[m, ui(k - 1, l)] -= R[k]
            Uc[m] /= self.R_law[m][m][0]
        M = np.zeros((n, n))
        M[:ny] = Y
        M[ny:p * ny] = np.eye(n)[:(p - 1) * ny]
        M[p * ny:p * ny + nu] = Uc
        M[p * ny + nu:] = np.eye(n)[p * ny:p * ny + (p - 1) * nu]
        return M

    def closed_loop_poles(self):
        """Roots in z of the closed-loop denominator (stable when all |p| < 1); MIMO: of
        :meth:`closed_loop_matrix_polynomial` (with zeros at the origin from its history states)."""
        if not self.siso:
            return np.linalg.eigvals(self.closed_loop_matrix_polynomial())
        _, den = self.closed_loop()
        return np.roots(den) if den.size > 1 else np.zeros(0)

    def open_loop(self):
        """Transfer function from w to y with the feedback signal y cut, as (num, den) in z^-1 (SISO).

        The controller then gives R u = T w (Yanou et al., eq 44: u = 0.1927 w),
        and y = z^-1 B T / (A R) w (eq 45).
        """
        self._siso_only("open_loop()")
        R, _, T = self._poly
        num = shift(np.convolve(self.B_poly, T), 1)
        den = np.convolve(self.A_poly, R)
        num, den = cancel_common(num, den, self.C_poly)
        return trim(num / den[0]), trim(den / den[0])

    def open_loop_gain(self):
        """Steady-state gain of :meth:`open_loop`: B(1) T(1) / (A(1) R(1)).

        In Yanou et al. this is the strong stability rate s(0) = 1/(Y(1) D(1)) of
        eq 16 (the closed-loop gain being 1); 1.541353 for its example (printed
        1.542, see the module docstring).  ``inf`` for ``integrate=True``: with
        the feedback cut, the Δu law keeps integrating and u ramps.
        """
        num, den = self.open_loop()
        d = polyval(den)
        n = polyval(num)
        if abs(d) <= 1e-12 * np.abs(den).max():
            return math.copysign(math.inf, n) if n != 0 else math.nan
        return float(n / d)

    def free_response(self, y_past, v_past):
        """Free response f of Ŷ = G V + f, for j = N1..N2 (SISO).

        Parameters
        ----------
        y_past : array_like
            [y(t), y(t-1), ...] (ỹ = y - w for ``integrate=False``), at least
            ``len(F_j)`` values; divided by C when C != 1.
        v_past : array_like
            [v(t-1), v(t-2), ...] with v = Δu (or ũ), at least ``len(Γ_j)``
            values; divided by C when C != 1.

        Returns
        -------
        ndarray
            f_j = F_j y(t) + Γ_j v(t-1).
        """
        self._siso_only("free_response()")
        y_past = as_vector(y_past, "y_past")
        v_past = as_vector(v_past, "v_past")
        nF = max(F.size for F in self.F)
        nG = max(G.size for G in self.Gamma)
        if y_past.size < nF:
            raise DimensionError(f"y_past needs at least {nF} values, got {y_past.size}")
        if v_past.size < nG:
            raise DimensionError(f"v_past needs at least {nG} values, got {v_past.size}")
        return np.array([F @ y_past[:F.size] + Gm @ v_past[:Gm.size] for F, Gm in zip(self.F, self.Gamma)])

    @property
    def n_y_past(self):
        """How many past outputs [y(t), y(t-1), ...] :meth:`control` needs (the longest S)."""
        return max(S.size for row in self.S_law for S in row)

    @property
    def n_u_past(self):
        """How many past inputs [u(t-1), u(t-2), ...] :meth:`control` needs (the longest R, less 1)."""
        return max(R.size for row in self.R_law for R in row) - 1

    def _setpoint_term(self, window):
        """ρ(t) = K [r(t+N1) ... r(t+N2)] per input (with Δ), or w(t) = r(t+1) (the deviation system)."""
        if not self.integrate:
            return np.array([float(window[1, 0])])
        Rv = window[self.N1:self.N2 + 1].reshape(-1)
        return np.array([float(self.gain_K[m] @ Rv) for m in range(self._nu)])

    def _law(self, y_hist, v_hist, w_hist, R_rows):
        """v(t) of R_v v = T_v w - S y on histories (ny or nu rows, newest first), one entry per input."""
        Tv = self._Tv
        out = np.zeros(self._nu)
        for m in range(self._nu):
            acc = Tv @ w_hist[m, :Tv.size]
            for i, S in enumerate(self.S_law[m]):
                acc = acc - S @ y_hist[i, :S.size]
            for l, R in enumerate(R_rows[m]):
                acc = acc - R[1:] @ v_hist[l, :R.size - 1]
            out[m] = acc / R_rows[m][m][0]
        return out

    @property
    def _move_rows(self):
        """The polynomials :meth:`step` applies to the past moves: R0 on Δu with Δ, R on u without."""
        return self.R0_law if self.integrate else self.R_law

    def control(self, y_past, u_past, r_future):
        """u(t) from past signals (stateless, SISO).

        Parameters
        ----------
        y_past : array_like
            [y(t), y(t-1), ...], at least :attr:`n_y_past` values.
        u_past : array_like
            [u(t-1), u(t-2), ...], at least :attr:`n_u_past` values.
        r_future : float or array_like
            A constant set point, or r(t) ... r(t+N2) (the controller's window:
            eq 41 weighs r(t+N1) ... r(t+N2); without Δ, Yanou et al.'s law acts
            on w(t) = r(t+1)).

        Returns
        -------
        float
            u(t).  The set-point term is assumed constant over the past (exact
            for C = 1 with Δ; for Yanou et al.'s variant it is the constant w of
            eq 20); :meth:`step` keeps the true history instead.
        """
        self._siso_only("control()")
        y_past = as_vector(y_past, "y_past")
        u_past = as_vector(u_past, "u_past")
        if y_past.size < self.n_y_past:
            raise DimensionError(f"y_past needs at least {self.n_y_past} values [y(t), y(t-1), ...], "
                                 f"got {y_past.size}")
        if u_past.size < self.n_u_past:
            raise DimensionError(f"u_past needs at least {self.n_u_past} values [u(t-1), u(t-2), ...], "
                                 f"got {u_past.size}")
        v = self._setpoint_term(self.window(r_future))
        return float(self._law(y_past[None, :], u_past[None, :], np.full((1, self._Tv.size), v[0]), self.R_law)[0])

    def reset(self, y0=0.0, u0=0.0, r0=0.0):
        """Fill the histories of :meth:`step` with a constant past (y0, u0, set point r0; scalars or per channel)."""
        super().reset()
        y0 = np.broadcast_to(np.asarray(y0, dtype=float).reshape(-1), (self._ny,))
        u0 = np.broadcast_to(np.asarray(u0, dtype=float).reshape(-1), (self._nu,))
        nv = max(max(R.size for row in self._move_rows for R in row) - 1, 1)
        self._y = np.repeat(y0[:, None], self.n_y_past, axis=1)
        # the past moves: Δu = 0 for a constant past with Δ, the inputs themselves without
        self._v = np.zeros((self._nu, nv)) if self.integrate else np.repeat(u0[:, None], nv, axis=1)
        self._u_prev = u0.copy()
        r0 = np.asarray(r0, dtype=float)
        r0 = np.broadcast_to(r0.reshape(-1), (self._ny,)) if r0.size == 1 else r0
        self._w = np.repeat(self._setpoint_term(self.window(r0))[:, None], self._Tv.size, axis=1)

    def numeric_state(self):
        """The histories of y, of the moves and of the set point term, and u(t-1)."""
        return [self._y, self._v, self._w, self._u_prev]

    def _step(self, meas, window):
        """The moves v(t) of R_v v(t) = T_v w(t) - S y(t) with the stored past (Kobayashi et al. 1999 eq 41:
        with Δ, R0 Δu(t) = C ρ(t) - S y(t) and u(t) = u(t-1) + Δu(t), as the generated C computes it);
        updates the histories."""
        y = np.asarray(meas, dtype=float).reshape(self._ny, 1)
        self._y = np.concatenate([y, self._y[:, :-1]], axis=1) if self._y.shape[1] else self._y
        self._w = np.concatenate([self._setpoint_term(window)[:, None], self._w[:, :-1]], axis=1)
        v = self._law(self._y, self._v, self._w, self._move_rows)
        u = self._u_prev + v if self.integrate else v
        self._v = np.concatenate([v[:, None], self._v[:, :-1]], axis=1)
        self._u_prev = u
        return u.copy()

    def feedback_controller(self):
        """u = -S/R y as an LTI controller (needs the design model's sampling time), or None without one (SISO)."""
        from .frequency import rst_feedback_controller

        if self.sys is None:
            return None
        self._siso_only("feedback_controller()")
        pol = self.controller_polynomials()
        return rst_feedback_controller(pol.R, pol.S, self.sys.Ts)

    def gains(self):
        """R, S, T of the law, the weights k, the closed-loop poles (and the open-loop gain without Δ);
        MIMO: the first nu rows K and the polynomial matrices R0 (on Δu) and S (on y)."""
        if not self.siso:
            return {"N1": self.N1, "N2": self.N2, "Nu": self.Nu, "lam": self.lams.tolist(),
                    "delta": self.deltas.tolist(), "K": self.gain_K.tolist(),
                    "R0": [[p.tolist() for p in row] for row in self.R0_law],
                    "S": [[p.tolist() for p in row] for row in self.S_law],
                    "poles": complex_list(self.closed_loop_poles())}
        pol = self.controller_polynomials()
        out = {"N1": self.N1, "N2": self.N2, "Nu": self.Nu, "R": pol.R.tolist(), "S": pol.S.tolist(),
               "T": pol.T.tolist(), "k": np.asarray(self.k).tolist(), "poles": complex_list(self.closed_loop_poles())}
        if not self.integrate:
            out["open_loop_gain"] = self.open_loop_gain()
        return out

    def to_ir(self):
        """The IR of the RST law (:func:`mpcgen.codegen.ir_polynomial.clarke_ir`)."""
        from ..codegen.ir_polynomial import clarke_ir

        return clarke_ir(self)

    def __repr__(self):
        kind = "Δu" if self.integrate else "deviation"
        if not self.siso:
            return (f"ClarkeGPC(ny={self._ny}, nu={self._nu}, N1={self.N1}, N2={self.N2}, Nu={self.Nu}, "
                    f"lam={self.lams.tolist()}, delta={self.deltas.tolist()}, {kind})")
        return (f"ClarkeGPC(na={self.A_poly.size - 1}, nb={self.B_poly.size - 1}, N1={self.N1}, "
                f"N2={self.N2}, Nu={self.Nu}, lam={self.lam:g}, {kind})")


def clarke_gpc(A_poly, B_poly, N1, N2, Nu, lam, C_poly=1, integrate=True, delta=1.0):
    """Make a :class:`ClarkeGPC` (the lowercase factory)."""
    return ClarkeGPC(A_poly, B_poly, N1, N2, Nu, lam, C_poly=C_poly, integrate=integrate, delta=delta)
