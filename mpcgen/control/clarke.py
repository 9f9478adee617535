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


# ---------------------------------------------------------------- the controller

class ClarkeGPC(Controller):
    """Clarke's GPC, with Δ (CARIMA, Kobayashi et al. 1999 eqs 38-41) or on the deviation system (Yanou et al.).

    Parameters
    ----------
    A_poly : array_like
        Monic A(z^-1) of the model A y(t) = B u(t-1) + C e(t)/Δ (Kobayashi et al. 1999, eq 38).
    B_poly : array_like
        B(z^-1), the polynomial of u(t-1) (leading zeros for a longer delay).
    N1, N2 : int
        Prediction horizon, 1 <= N1 <= N2 (Kobayashi et al. 1999 eq 41 uses N1 = d, N2 = N).
    Nu : int
        Control horizon, 1 <= Nu <= N2; the input is held constant after it.
    lam : float
        Weight λ >= 0 of the input moves (λc of Kobayashi et al. 1999, λ of Yanou et al.).
    C_poly : array_like, optional
        Monic, stable noise polynomial C(z^-1) (1 by default, as in both papers).
    integrate : bool, optional
        ``True`` (default): Clarke's law on Δu.  ``False``: Yanou et al.'s variant
        without Δ on ỹ = y - w, ũ = u - K w, K = A(1)/B(1) (eqs 21, 35).

    Attributes
    ----------
    G : ndarray
        The (N2 - N1 + 1) x Nu matrix of step-response (``integrate=True``) or
        impulse-response (``integrate=False``) coefficients, from E_j B.
    k : ndarray
        First row of (GᵀG + λI)⁻¹Gᵀ, the weights of r(t+N1) ... r(t+N2).
    E, F : list of ndarray
        E_j and F_j of the Diophantine equation for j = N1..N2.
    Gj, Gamma : list of ndarray
        E_j B = G_j C + z^-j Γ_j, for j = N1..N2 (Yanou et al. eq 25: R_1, S_1).
    K : float or None
        The steady input per unit set point A(1)/B(1) (``integrate=False`` only).
    sys : DiscreteLTI or None
        The model it was designed on (:meth:`from_lti`).
    measures, horizon
        ``"output"`` and N2: :meth:`step` reads r(t) ... r(t+N2).

    Raises
    ------
    GPCDesignError
        N1 < 1, N2 < N1, Nu < 1 or Nu > N2, λ < 0 or not finite.
    LTIError
        A or C not monic, C unstable, B zero, B(1) = 0 without Δ, or a singular
        GᵀG with λ = 0.
    DimensionError
        A coefficient array that is not 1-D or contains NaN/Inf.
    """

    kind = "clarke"
    measures = "output"

    def __init__(self, A_poly, B_poly, N1, N2, Nu, lam, C_poly=1, integrate=True):
        A = as_poly(A_poly, "A_poly", monic=True)
        B = as_poly(B_poly, "B_poly", allow_zero=False)
        C = as_poly(C_poly, "C_poly", monic=True)
        N1 = as_int(N1, "N1", 1, GPCDesignError)
        N2 = as_int(N2, "N2", 1, GPCDesignError)
        Nu = as_int(Nu, "Nu", 1, GPCDesignError)
        if N2 < N1:
            raise GPCDesignError(f"N2 must be >= N1 = {N1}, got N2 = {N2}")
        if Nu > N2:
            raise GPCDesignError(f"Nu must be <= N2 = {N2} (later moves do not reach the predicted outputs), "
                                 f"got Nu = {Nu}")
        if isinstance(lam, (bool, np.bool_)) or not isinstance(lam, (int, float, np.integer, np.floating)):
            raise GPCDesignError(f"lam must be a number >= 0, got {lam!r}")
        if not math.isfinite(lam) or lam < 0:
            raise GPCDesignError(f"lam must be a finite number >= 0, got {lam!r}")
        if C.size > 1 and np.any(np.abs(np.roots(C)) >= 1.0):
            raise LTIError(f"C_poly must be stable (all roots of z^nc C(z^-1) inside the unit circle), "
                           f"got roots {np.roots(C).tolist()}")
        self.A_poly, self.B_poly, self.C_poly = A, B, C
        self.N1, self.N2, self.Nu, self.lam = N1, N2, Nu, float(lam)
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

    # ------------------------------------------------------------ construction
    @classmethod
    def from_lti(cls, sys, N1, N2, Nu, lam, C_poly=1, integrate=True):
        """Build from a SISO :class:`~mpcgen.plant.lti.DiscreteLTI`.

        The transfer function ``sys.tf()`` (num/den in descending powers of z,
        den monic of degree n) is rewritten in z^-1 by multiplying by z^-n:
        A = den, and the numerator, padded to n + 1 coefficients, is z^-1 B.
        Its z^0 coefficient must be zero (no feed-through); one z^-1 is
        stripped, so B is the polynomial of u(t-1) and a longer delay d stays as
        d - 1 leading zeros of B.  Other parameters as for :class:`ClarkeGPC`.

        Raises
        ------
        LTIError
            If ``sys`` is not a SISO DiscreteLTI, or has direct feed-through.
        """
        from ..plant.lti import as_discrete_lti

        sys = as_discrete_lti(sys, "ClarkeGPC.from_lti")
        if sys.nu != 1 or sys.ny != 1:
            raise LTIError(f"sys must be SISO, got {sys.nu} inputs and {sys.ny} outputs")
        A, B = cls.polynomials_from_lti(sys)
        obj = cls(A, B, N1, N2, Nu, lam, C_poly=C_poly, integrate=integrate)
        obj.sys = sys
        return obj

    @staticmethod
    def polynomials_from_lti(sys):
        """(A, B) in z^-1 of a SISO DiscreteLTI with y = z^-1 B / A u (see :meth:`from_lti`)."""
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
        A, B, C = self.A_poly, self.B_poly, self.C_poly
        N1, N2, Nu = self.N1, self.N2, self.Nu
        ed = diophantine_all(A, N2, C, self.integrate)
        self.E, self.F, self.Gj, self.Gamma = [], [], [], []
        # G_j: the first j terms of E_j B / C (step response with Δ, impulse response without)
        for j in range(N1, N2 + 1):
            E, F = ed[j - 1]
            Gj, Gam = long_division(np.convolve(E, B), C, j)
            self.E.append(E)
            self.F.append(F)
            self.Gj.append(Gj)
            self.Gamma.append(Gam)
        g = self.Gj[-1]  # G_N2 holds g_0 ... g_(N2-1); every G_j is a prefix of it
        rows = N2 - N1 + 1
        G = np.zeros((rows, Nu))
        for r, j in enumerate(range(N1, N2 + 1)):
            for c in range(Nu):
                if j - 1 - c >= 0:
                    G[r, c] = g[j - 1 - c]
            if not self.integrate and Nu < j:
                # ũ held at ũ(t+Nu-1) beyond the control horizon: sum the remaining columns
                G[r, Nu - 1] = g[:j - Nu + 1].sum()
        self.G = G
        H = G.T @ G + self.lam * np.eye(Nu)
        if np.linalg.cond(H) > 1e12:
            raise LTIError(f"G^T G + lam I is singular (lam = {self.lam}, rank of G = "
                           f"{np.linalg.matrix_rank(G)} < Nu = {Nu}); use lam > 0")
        self.gain_matrix = np.linalg.solve(H, G.T)
        self.k = self.gain_matrix[0].copy()
        # polynomial form
        nG = max(Gm.size for Gm in self.Gamma)
        nF = max(Fm.size for Fm in self.F)
        Gam_k = np.zeros(nG)
        F_k = np.zeros(nF)
        for kj, Gm, Fm in zip(self.k, self.Gamma, self.F):
            Gam_k[:Gm.size] += kj * Gm
            F_k[:Fm.size] += kj * Fm
        R0 = trim(polyadd(C, shift(Gam_k, 1)))  # C + z^-1 Σ k_j Γ_j   (Yanou et al.: 1 + z^-1 S_p)
        S = F_k  # Σ k_j F_j   (Yanou et al.: F_p)
        if self.integrate:
            R = np.convolve(R0, DELTA)
            Tv = C.copy()  # acts on ρ(t) = Σ k_j r(t+j)
            T = self.k.sum() * C
        else:
            R = R0
            T = polyadd(S, self.K * R0)  # F_p + (1 + z^-1 S_p) K   (Yanou et al., eq 36)
            Tv = T
        self._poly = ControllerPolynomials(trim(R), trim(S), trim(T))
        self._Tv = trim(Tv)
        self.reset()

    # ------------------------------------------------------------ the law
    @property
    def setpoint_polynomial(self):
        """The polynomial the law applies to its set-point signal: C on ρ(t) = Σ k_j r(t+j) with Δ, T on w otherwise."""
        return self._Tv

    def controller_polynomials(self):
        """R, S, T of R(z^-1) u(t) = T(z^-1) w(t) - S(z^-1) y(t) for a set point w.

        For ``integrate=True`` R contains the factor Δ and T = C Σ k_j (r(t+j)
        = w(t) over the horizon); for ``integrate=False`` these are eqs 36-37
        of Yanou et al. (R = 1 + z^-1 S_p, S = F_p, T = F_p + (1 + z^-1 S_p) K).

        Returns
        -------
        ControllerPolynomials
            Copies of (R, S, T).
        """
        R, S, T = self._poly
        return ControllerPolynomials(R.copy(), S.copy(), T.copy())

    def closed_loop(self):
        """Transfer function from the set point w to y, as (num, den) in z^-1.

        y = z^-1 B T / (A R + z^-1 B S) w (Yanou et al., eq 40), for a set point
        constant over the horizon; the factor C common to both is cancelled.
        den is normalised to den[0] = 1.

        Returns
        -------
        num, den : ndarray
        """
        R, S, T = self._poly
        A, B = self.A_poly, self.B_poly
        num = shift(np.convolve(B, T), 1)
        den = polyadd(np.convolve(A, R), shift(np.convolve(B, S), 1))
        num, den = cancel_common(num, den, self.C_poly)
        num, den = num / den[0], den / den[0]
        return trim(num, 1e-14 * max(np.abs(num).max(), 1e-300)), trim(den, 1e-14)

    def closed_loop_poles(self):
        """Roots in z of the closed-loop denominator (stable when all |p| < 1)."""
        _, den = self.closed_loop()
        return np.roots(den) if den.size > 1 else np.zeros(0)

    def open_loop(self):
        """Transfer function from w to y with the feedback signal y cut, as (num, den) in z^-1.

        The controller then gives R u = T w (Yanou et al., eq 44: u = 0.1927 w),
        and y = z^-1 B T / (A R) w (eq 45).
        """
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
        """Free response f of Ŷ = G V + f, for j = N1..N2.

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
        """How many past outputs [y(t), y(t-1), ...] :meth:`control` needs (len S)."""
        return self._poly.S.size

    @property
    def n_u_past(self):
        """How many past inputs [u(t-1), u(t-2), ...] :meth:`control` needs (len R - 1)."""
        return self._poly.R.size - 1

    def _setpoint_term(self, window):
        """ρ(t) = Σ k_j r(t+j), j = N1..N2 (with Δ), or w(t) = r(t+1) (the deviation system)."""
        if not self.integrate:
            return float(window[1, 0])
        return float(self.k @ window[self.N1:self.N2 + 1, 0])

    def _law(self, y_hist, u_hist, v_hist):
        R, S, _ = self._poly
        Tv = self._Tv
        acc = Tv @ v_hist[:Tv.size] - S @ y_hist[:S.size] - R[1:] @ u_hist[:R.size - 1]
        return float(acc / R[0])

    def control(self, y_past, u_past, r_future):
        """u(t) from past signals (stateless).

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
        y_past = as_vector(y_past, "y_past")
        u_past = as_vector(u_past, "u_past")
        if y_past.size < self.n_y_past:
            raise DimensionError(f"y_past needs at least {self.n_y_past} values [y(t), y(t-1), ...], "
                                 f"got {y_past.size}")
        if u_past.size < self.n_u_past:
            raise DimensionError(f"u_past needs at least {self.n_u_past} values [u(t-1), u(t-2), ...], "
                                 f"got {u_past.size}")
        v = self._setpoint_term(self.window(r_future))
        return self._law(y_past, u_past, np.full(self._Tv.size, v))

    def reset(self, y0=0.0, u0=0.0, r0=0.0):
        """Fill the histories of :meth:`step` with a constant past (y0, u0, set point r0)."""
        super().reset()
        self._y = np.full(self.n_y_past, float(y0))
        self._u = np.full(max(self.n_u_past, 1), float(u0))
        self._v = np.full(self._Tv.size, self._setpoint_term(self.window(r0)))

    def numeric_state(self):
        """The histories of y, u and the set point term."""
        return [self._y, self._u, self._v]

    def _step(self, meas, window):
        """u(t) from R u(t) = T w(t) - S y(t) with the stored past; updates the histories."""
        y = float(meas[0])
        self._y = np.concatenate([[y], self._y[:-1]]) if self._y.size else self._y
        self._v = np.concatenate([[self._setpoint_term(window)], self._v[:-1]])
        u = self._law(self._y, self._u, self._v)
        self._u = np.concatenate([[u], self._u[:-1]])
        return np.array([u])

    def feedback_controller(self):
        """u = -S/R y as an LTI controller (needs the design model's sampling time), or None without one."""
        from .frequency import rst_feedback_controller

        if self.sys is None:
            return None
        pol = self.controller_polynomials()
        return rst_feedback_controller(pol.R, pol.S, self.sys.Ts)

    def gains(self):
        """R, S, T of the law, the weights k, the closed-loop poles (and the open-loop gain without Δ)."""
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
        return (f"ClarkeGPC(na={self.A_poly.size - 1}, nb={self.B_poly.size - 1}, N1={self.N1}, "
                f"N2={self.N2}, Nu={self.Nu}, lam={self.lam:g}, {kind})")


def clarke_gpc(A_poly, B_poly, N1, N2, Nu, lam, C_poly=1, integrate=True):
    """Make a :class:`ClarkeGPC` (the lowercase factory)."""
    return ClarkeGPC(A_poly, B_poly, N1, N2, Nu, lam, C_poly=C_poly, integrate=integrate)
