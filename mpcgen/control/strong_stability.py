"""Strong stability rate and a strongly stable, self-tuning GPC (Yanou et al.).

Yanou et al.: Yanou, Minami, Matsuno, *A self-tuning controller using the strong
stability rate* (/work/shared/seeds/001_*.txt).  Polynomials in z^-1 are 1-D
coefficient arrays ``[c0, c1, ...]`` as in :mod:`mpcgen.control.clarke`.

Coprime factorisation and Youla parameter (eqs 1-10)
----------------------------------------------------
A stable plant y = N D^-1 u (eq 1) with N, D in RH∞ and the Bezout pair
X N + Y D = 1 (eq 2) has the stabilising controllers
u = C_1 w - C_2 y (eq 3), C_1 = (Y - U N)^-1 K (eq 4),
C_2 = (Y - U N)^-1 (X + U D) (eq 5), U, K in RH∞; the closed loop is
y = N K w (eqs 9-10) whatever U is.

Here the starting point is the GPC of Yanou et al. on the deviation system
(:class:`~mpcgen.control.clarke.ClarkeGPC` with ``integrate=False``), whose
law is R u = T w - S y in RST notation (eqs 36-37: R = 1 + z^-1 S_p,
S = F_p, T = F_p + (1 + z^-1 S_p) K).  Its closed-loop polynomial, the
paper's T[z^-1] of eq 39 (called ``T_cl`` here, to keep T for the set-point
polynomial of the RST form), is::

    T_cl = A R + z^-1 B S            (= A + z^-1 D_p, eqs 38-39)

and, when it is stable, it factors the plant (eqs 46-49)::

    N = z^-1 B / T_cl,  D = A / T_cl,  X = S (= F_p),  Y = R (= 1 + z^-1 S_p),

so that X N + Y D = (z^-1 B S + A R)/T_cl = 1 holds identically; the GPC is
the U = 0 member of the family with K(z^-1) = T (eq 50).

Strong stability rate (eqs 11-16)
---------------------------------
With the feedback signal y cut (Fig. 3), u = C_1 w (eq 11) and
y = N D^-1 C_1 w = {1 - (X + U D) N}^-1 N K w (eqs 12-13).  The choice
U = -α D(1)^-1 X(1) (eq 14, a constant) gives the steady state (eq 15)
y = (α X(1) N(1) + Y(1) D(1))^-1 N(1) K(1) w, and the ratio of this open-loop
gain to the closed-loop gain N(1) K(1) is the strong stability rate (eq 16)::

    s(α) = 1 / (α X(1) N(1) + Y(1) D(1)) = 1 / (1 - (1 - α) X(1) N(1)).

The GPC closed-loop gain N(1) K(1) = B(1)(S(1) + R(1) A(1)/B(1))/T_cl(1) is
exactly 1 (K = A(1)/B(1), eq 35), so s(α) *is* the open-loop gain: after a
feedback cut a constant set point w is followed by y → s(α) w.  α = 1 gives
s = 1 (the output still settles at the set point), α = 0 is the plain GPC.
This holds for any N1, N2, Nu, λ, not only for the paper's N1 = N2 = Nu = 1.

The extended law (eq 52)
------------------------
Multiplying C_1 and C_2 by T_cl/T_cl, with U a constant::

    R_e u(t) = T_e w(t) - S_e y(t),
    R_e = R T_cl - U z^-1 B          ((Y - U N) T_cl)
    S_e = S T_cl + U A               ((X + U D) T_cl)
    T_e = T T_cl                     (K T_cl)

The closed-loop polynomial A R_e + z^-1 B S_e is T_cl² (the U terms cancel),
so the closed loop z^-1 B T_e/T_cl² = z^-1 B T/T_cl is that of the GPC for
every α (eq 10); the controller's poles, the roots of R_e, move with α.

The numbers of Yanou et al.
-----------------------
Plant eq 41, N1 = N2 = Nu = 1, λ = 10: F_p = 0.0676692, T = K(z^-1) =
0.192669 (eq 50, printed 0.1927), T_cl = 1 - 0.845865 z^-1 (eq 43), so
N(1) = 5.190244, D(1) = 0.648780, X(1) N(1) = 0.351220,
Y(1) D(1) = 0.648780 and U = -0.104302 α (eq 51, printed -0.1043 α).  Eq 52::

    u = 0.192669 (1 - 0.845865 z^-1) / (1 - (0.845865 - 0.0834417 α) z^-1) w
        - ((0.0676692 - 0.104302 α) - (0.0572390 - 0.0938719 α) z^-1)
          / (1 - (0.845865 - 0.0834417 α) z^-1) y

(printed 0.1927, 0.8459, 0.0834, 0.0677, 0.1043, 0.0572, 0.0939: all
reproduce).  The controller pole is z = 0.845865 - 0.0834417 α, inside the
unit circle for -1.84722 < α < 22.1216, so every α of the paper
(0, 0.3, 0.7, 1) gives a strongly stable system.  s(0) = 1.541353,
s(0.3) = 1.326003, s(0.7) = 1.117775, s(1) = 1.

Printed numbers that do not reproduce
-------------------------------------
* Eq 45 (and the text after it) prints 0.1542 z^-1/(1 - 0.9 z^-1) and an
  open-loop gain of 1.542; the exact values are 0.154135 and
  s(0) = 1.541353 (which rounds to 1.541).  The printed ones are computed
  from the *rounded* gain 0.1927 of eq 42 (0.8 × 0.1927 = 0.15416,
  /0.1 = 1.5416).  Eq 53 at α = 0 is the same transfer function and prints
  the exact 0.1541, which confirms it.
* Slips of the text that do not affect the equations: in section 3 "how
  close the closed-loop gain is to the closed-loop gain" and "the
  closed-loop gain agrees with the closed-loop gain" mean the *open*-loop
  gain (after the cut) and the closed-loop gain, as eqs 15-16 show; before
  eqs 44-45 "became a closed loop" means the open loop after the cut (and
  切替 "switched" there is the cut, 切断, of section 4.2).

Self-tuning (eqs 55-59, Figs 5-7) and what had to be interpreted
-----------------------------------------------------------------
:class:`SelfTuningGPC` estimates θ = [a_1, b_0] by RLS
(:mod:`mpcgen.control.rls`, Γ(0) = 10 I, θ̂(0) = 0.8 × true) and recomputes
the extended law from θ̂(t) every sample (certainty equivalence).  The sign
convention is the paper's (eq 18: A = 1 + a_1 z^-1), so the true values are
a_1 = -0.9 and b_0 = 0.8.  :func:`seed001_experiment` runs Figs 5-7; the
figures themselves were lost in extraction, so three points are readings of
the text, chosen so that the text's claims hold:

* The noise "mixed into the output" is taken as equation noise,
  A y = z^-1 B u + ξ, ξ ~ N(0, 0.1²) white (``noise="equation"``, the
  CAR model of self-tuning control).  Only then do the estimates converge to
  the true values as Fig. 7 states: with the noise added to the measurement
  instead (``noise="measurement"``) the LS regression error A ξ is coloured
  and, in closed loop, correlated with both regressors, and the estimates
  settle near a_1 ≈ -0.87, b_0 ≈ 1.0 (seed 0).
* The square wave "of period 200 and magnitude 1" is +1 for the first 100
  samples of each period and -1 for the next 100 (:func:`square_wave`).
* The feedback cut at step 500 removes y from the control law only (Fig. 3:
  the law sees 0); the identifier keeps the measured output, as the
  plant's sensor is intact.  ``adapt_after_cut=False`` freezes the estimates
  at the cut instead.  (:func:`mpcgen.app.sim.simulate`'s ``feedback_cut`` feeds
  0 to the whole controller, identifier included: a lost sensor.)

After the cut, each half period the output settles at s(α) w computed from
the current estimates, which are close to the true ones: 1.5414 w for α = 0
and w for α = 1 (Fig. 6).  In the paper's 1000 samples (seed 0) the
estimates reach â_1 = -0.8958, b̂_0 = 0.841 at the cut and -0.9003, 0.836 at
the end (b_0 is the slow one: λ = 10 keeps |u| near 0.125-0.19, little
excitation); without the seeded noise response ξ/A the post-cut half-period
levels are within 0.05 of s(α) w, and with it within the noise (the mean of
50 samples of that AR(1) noise has a standard deviation of about 0.12).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import DimensionError, GPCDesignError, LTIError, MpcgenError
from ..normalize import as_float, as_vector
from .base import Controller, complex_list
from .clarke import ClarkeGPC
from .polynomials import (ControllerPolynomials, apply_law, exact_quotient, is_stable, polyadd, polyval, push,
                          roots, shift, trim)
from .rls import DEFAULT_OUTLIER_SCALE, DEFAULT_OUTLIER_THRESHOLD, RecursiveLeastSquares, arx_regressor

__all__ = [
    "require_siso",
    "RationalFunction",
    "CoprimeFactorization",
    "coprime_factorization",
    "extended_law",
    "StronglyStableGPC",
    "strongly_stable_gpc",
    "SelfTuningGPC",
]

# ---------------------------------------------------------------- helpers

# ---------------------------------------------------------------- factorisation

def require_siso(ny, nu):
    """Refuse a plant that is not SISO: the strong-stability design of Yanou et al. is SISO.

    The coprime factorisation over the scalar closed-loop polynomial, the Youla parameter
    U = -α D(1)⁻¹ X(1) (eq 51) and the rate s(α) of eq 16 are defined for one input and one output;
    the paper proves nothing for a matrix plant, so none is invented here.

    Parameters
    ----------
    ny, nu : int
        Outputs and inputs of the plant.

    Raises
    ------
    GPCDesignError
        Unless ny = nu = 1.
    """
    if ny != 1 or nu != 1:
        raise GPCDesignError(f"the strong-stability design of Yanou et al. is SISO (its coprime factorisation, "
                             f"Youla parameter and strong stability rate, eqs 1-16 and 46-54, are scalar); the "
                             f"plant has {ny} outputs and {nu} inputs: use Clarke's GPC (type = \"clarke\") for MIMO")


class RationalFunction(NamedTuple):
    """num(z^-1)/den(z^-1), an element of RH∞ when den is stable."""

    num: np.ndarray
    den: np.ndarray

    def value(self, z_inv=1.0):
        """The value at z^-1 = ``z_inv`` (``z_inv = 1``: the steady-state gain, e.g. N(1))."""
        return float(polyval(self.num, z_inv) / polyval(self.den, z_inv))

    def poles(self):
        """Roots in z of the denominator."""
        return roots(self.den)


class CoprimeFactorization(NamedTuple):
    """N, D of the plant over the closed-loop polynomial T_cl and the Bezout pair X, Y (eqs 1-2, 46-49).

    N and D are :class:`RationalFunction` with the common denominator T_cl;
    X and Y are polynomials (their denominator is 1).
    """

    N: RationalFunction
    D: RationalFunction
    X: np.ndarray
    Y: np.ndarray
    T_cl: np.ndarray


def coprime_factorization(A_poly, B_poly, R, S):
    """Coprime factors of y = z^-1 B/A u over the closed loop of the law R u = T w - S y.

    With T_cl = A R + z^-1 B S (eq 39), N = z^-1 B/T_cl, D = A/T_cl
    (eqs 46-47), X = S, Y = R (eqs 48-49), and X N + Y D = 1 (eq 2).

    Parameters
    ----------
    A_poly, B_poly : array_like
        Plant A(z^-1) y(t) = B(z^-1) u(t-1) (eq 17).
    R, S : array_like
        Controller polynomials (R = 1 + z^-1 S_p, S = F_p for Yanou et al.'s GPC).

    Returns
    -------
    CoprimeFactorization

    Raises
    ------
    GPCDesignError
        If T_cl is not stable (N and D would not be in RH∞).
    """
    A, B = as_vector(A_poly, "A_poly"), as_vector(B_poly, "B_poly")
    R, S = as_vector(R, "R"), as_vector(S, "S")
    T_cl = trim(polyadd(np.convolve(A, R), shift(np.convolve(B, S))))
    if not is_stable(T_cl):
        raise GPCDesignError(f"the closed-loop polynomial T_cl = A R + z^-1 B S (eq 39) must be stable for "
                             f"N, D in RH∞, got roots {roots(T_cl).tolist()}; change N1, N2, Nu or lam")
    N = RationalFunction(trim(shift(B)), T_cl.copy())
    D = RationalFunction(trim(A), T_cl.copy())
    return CoprimeFactorization(N, D, trim(S), trim(R), T_cl)


def extended_law(A_poly, B_poly, law, U, T_cl=None):
    """The extended law of eq 52 for a constant Youla parameter U.

    R_e = R T_cl - U z^-1 B, S_e = S T_cl + U A, T_e = T T_cl, i.e. eqs 3-5
    with X = S, Y = R, K = T, N = z^-1 B/T_cl, D = A/T_cl, multiplied through
    by T_cl.

    Parameters
    ----------
    A_poly, B_poly : array_like
        Plant polynomials (eq 17).
    law : ControllerPolynomials
        R, S, T of the GPC (eqs 36-37).
    U : float
        Youla parameter (eq 51: -α D(1)^-1 X(1)).
    T_cl : array_like, optional
        A R + z^-1 B S (computed when omitted).

    Returns
    -------
    ControllerPolynomials
        R_e, S_e, T_e of R_e u(t) = T_e w(t) - S_e y(t).
    """
    A = np.asarray(A_poly, dtype=float)
    B = np.asarray(B_poly, dtype=float)
    R, S, T = (np.asarray(p, dtype=float) for p in law)
    if T_cl is None:
        T_cl = polyadd(np.convolve(A, R), shift(np.convolve(B, S)))
    T_cl = np.asarray(T_cl, dtype=float)
    U = float(U)
    Re = polyadd(np.convolve(R, T_cl), -U * shift(B))
    Se = polyadd(np.convolve(S, T_cl), U * A)
    Te = np.convolve(T, T_cl)
    return ControllerPolynomials(trim(Re), trim(Se), trim(Te))


# ---------------------------------------------------------------- the controller

class StronglyStableGPC(Controller):
    """Yanou et al.'s GPC extended by the Youla parameter U = -α D(1)^-1 X(1) (eqs 46-54).

    Parameters
    ----------
    A_poly : array_like
        Monic A(z^-1) of the plant A y(t) = B u(t-1) (eqs 17-19).
    B_poly : array_like
        B(z^-1).
    N1, N2, Nu : int
        Horizons of the GPC (1, 1, 1 in the paper).
    lam : float
        Input weight λ >= 0 (10 in the paper).
    alpha : float
        The parameter α of U = -α D(1)^-1 X(1) (eq 51); s(α) is the
        steady-state gain left after a feedback cut (eq 16).
    C_poly : array_like, optional
        Noise polynomial of :class:`~mpcgen.control.clarke.ClarkeGPC` (1 in the paper).

    Attributes
    ----------
    gpc : ClarkeGPC
        The underlying GPC on the deviation system (``integrate=False``).
    alpha : float
    A_poly, B_poly : ndarray
    T_cl : ndarray
        The closed-loop polynomial A R + z^-1 B S (the paper's T[z^-1], eq 39).
    N, D : RationalFunction
        Coprime factors z^-1 B/T_cl, A/T_cl (eqs 46-47).
    X, Y : ndarray
        Bezout pair S (= F_p) and R (= 1 + z^-1 S_p) (eqs 48-49).
    K_poly : ndarray
        The design parameter K(z^-1) = F_p + (1 + z^-1 S_p) K (eq 50); the
        steady input per unit set point A(1)/B(1) of eq 35 is ``gpc.K``.
    U : float
        The Youla parameter -α D(1)^-1 X(1) (eq 51).
    s : float
        The strong stability rate s(α) (eq 16).
    measures : str
        ``"output"`` (for :func:`mpcgen.app.sim.simulate`).
    horizon : int
        0: the law reads r(t) only.

    Raises
    ------
    GPCDesignError
        alpha not finite; a horizon or λ out of range (from ClarkeGPC); an
        unstable closed-loop polynomial T_cl.
    LTIError
        A(1) = 0 (D(1) = 0, so U of eq 51 does not exist) or B(1) = 0.
    DimensionError
        A coefficient array that is not 1-D or contains NaN/Inf.
    """

    kind = "strong"
    measures = "output"
    horizon = 0

    def __init__(self, A_poly, B_poly, N1, N2, Nu, lam, alpha, C_poly=1):
        alpha = as_float(alpha, "alpha", error=GPCDesignError)
        if isinstance(A_poly, (list, tuple, np.ndarray)) and len(A_poly) and \
                isinstance(A_poly[0], (list, tuple, np.ndarray)) and np.ndim(A_poly[0]) > 0:
            require_siso(len(A_poly), len(B_poly[0]) if len(B_poly) else 0)
        gpc = ClarkeGPC(A_poly, B_poly, N1, N2, Nu, lam, C_poly=C_poly, integrate=False)
        self._setup(gpc, alpha)

    @classmethod
    def from_gpc(cls, gpc, alpha):
        """Extend an existing :class:`~mpcgen.control.clarke.ClarkeGPC` (``integrate=False``).

        Raises
        ------
        GPCDesignError
            If ``gpc`` is not a ClarkeGPC on the deviation system.
        """
        if not isinstance(gpc, ClarkeGPC):
            raise GPCDesignError(f"gpc must be a ClarkeGPC, got {type(gpc).__name__}")
        if gpc.integrate:
            raise GPCDesignError("gpc must be a ClarkeGPC with integrate=False (Yanou et al.'s deviation system, "
                                 "eqs 17-40), got integrate=True")
        require_siso(gpc.ny, gpc.nu)
        obj = cls.__new__(cls)
        obj._setup(gpc, as_float(alpha, "alpha", error=GPCDesignError))
        return obj

    @classmethod
    def from_lti(cls, sys, N1, N2, Nu, lam, alpha):
        """Build from a SISO :class:`~mpcgen.plant.lti.DiscreteLTI` (e.g. x+ = 0.9 x + 0.8 u, y = x).

        The polynomials are those of
        :meth:`~mpcgen.control.clarke.ClarkeGPC.polynomials_from_lti`.
        """
        from ..plant.lti import as_discrete_lti

        sys = as_discrete_lti(sys, "StronglyStableGPC.from_lti")
        require_siso(sys.ny, sys.nu)
        gpc = ClarkeGPC.from_lti(sys, N1, N2, Nu, lam, integrate=False)
        return cls.from_gpc(gpc, alpha)

    def with_alpha(self, alpha):
        """The same GPC extended with another α."""
        return type(self).from_gpc(self.gpc, alpha)

    def _setup(self, gpc, alpha):
        self.gpc = gpc
        self.sys = gpc.sys
        self.alpha = alpha
        self.A_poly, self.B_poly = gpc.A_poly.copy(), gpc.B_poly.copy()
        law = gpc.controller_polynomials()
        cf = coprime_factorization(self.A_poly, self.B_poly, law.R, law.S)
        self.factorization = cf
        self.T_cl, self.N, self.D, self.X, self.Y = cf.T_cl, cf.N, cf.D, cf.X, cf.Y
        self.K_poly = law.T.copy()
        D1 = cf.D.value(1.0)
        if abs(D1) <= 1e-12 * max(np.abs(self.A_poly).max(), 1.0):
            raise LTIError("A_poly(1) = 0, so D(1) = 0 and U = -alpha D(1)^-1 X(1) (eq 51) does not exist "
                           "(the paper treats stable plants only)")
        self._D1 = D1
        self._X1 = float(polyval(cf.X))
        self._Y1 = float(polyval(cf.Y))
        self._N1 = cf.N.value(1.0)
        self.U = self.youla_parameter(alpha)
        self.s = self.strong_stability_rate(alpha)
        self._law = extended_law(self.A_poly, self.B_poly, law, self.U, cf.T_cl)
        self.reset()

    # ------------------------------------------------------------ analysis
    def youla_parameter(self, alpha=None):
        """U = -α D(1)^-1 X(1) (eq 51; -0.104302 α for the paper's example)."""
        a = self.alpha if alpha is None else as_float(alpha, "alpha", error=GPCDesignError)
        return -a * self._X1 / self._D1

    def strong_stability_rate(self, alpha=None):
        """s(α) = 1/(α X(1) N(1) + Y(1) D(1)) (eq 16), at this controller's α by default."""
        a = self.alpha if alpha is None else as_float(alpha, "alpha", error=GPCDesignError)
        den = a * self._X1 * self._N1 + self._Y1 * self._D1
        return math.inf if den == 0 else 1.0 / den

    def alpha_for_rate(self, s):
        """The α with s(α) = ``s`` (eq 16 solved for α; needs X(1) N(1) != 0)."""
        s = float(s)
        if not math.isfinite(s) or s == 0:
            raise GPCDesignError(f"s must be a finite nonzero number, got {s!r}")
        xn = self._X1 * self._N1
        if xn == 0:
            raise GPCDesignError("X(1) N(1) = 0: s(alpha) does not depend on alpha")
        return (1.0 / s - self._Y1 * self._D1) / xn

    def bezout_residual(self):
        """max |coefficient| of (X N + Y D) T_cl - T_cl, which eq 2 makes zero."""
        lhs = polyadd(np.convolve(self.X, self.N.num), np.convolve(self.Y, self.D.num))
        return float(np.abs(polyadd(lhs, -self.T_cl)).max())

    def controller_polynomials(self):
        """R_e, S_e, T_e of the extended law R_e u = T_e w - S_e y (eq 52).

        Returns
        -------
        ControllerPolynomials
            Copies.  For α = 0 they are the GPC's R, S, T times T_cl.
        """
        R, S, T = self._law
        return ControllerPolynomials(R.copy(), S.copy(), T.copy())

    def controller_poles(self):
        """Roots in z of R_e (the denominator of eq 52): 0.845865 - 0.0834417 α for the paper."""
        return roots(self._law.R)

    def is_controller_stable(self):
        """Whether every controller pole lies strictly inside the unit circle."""
        return is_stable(self._law.R)

    def is_strongly_stable(self):
        """Closed loop and controller both stable (the plant being stable too, as the paper assumes)."""
        return self.is_controller_stable() and is_stable(self.T_cl) and is_stable(self.A_poly)

    def closed_loop_polynomials(self):
        """(num, den) = (z^-1 B T_e, A R_e + z^-1 B S_e) before cancellation; den = T_cl².

        Returns
        -------
        num, den : ndarray
        """
        R, S, T = self._law
        num = shift(np.convolve(self.B_poly, T))
        den = polyadd(np.convolve(self.A_poly, R), shift(np.convolve(self.B_poly, S)))
        return trim(num), trim(den)

    def closed_loop(self):
        """Closed loop from w to y with T_cl cancelled: z^-1 B K/T_cl = N K (eq 10), independent of α.

        Returns
        -------
        num, den : ndarray
            den normalised to den[0] = 1 (1 - 0.845865 z^-1 for the paper, eq 43).
        """
        num, den = self.closed_loop_polynomials()
        num = exact_quotient(num, self.T_cl, "closed_loop numerator")
        den = exact_quotient(den, self.T_cl, "closed_loop denominator")
        return trim(num / den[0], 1e-14 * max(np.abs(num).max(), 1e-300)), trim(den / den[0], 1e-14)

    def closed_loop_gain(self):
        """N(1) K(1), the steady-state gain of the closed loop (1 by eq 35)."""
        return self._N1 * float(polyval(self.K_poly))

    def open_loop(self):
        """From w to y with the feedback cut: z^-1 B T_e/(A R_e) (eqs 53-54).

        Returns
        -------
        num, den : ndarray
            den normalised to den[0] = 1.
        """
        R, _, T = self._law
        num = shift(np.convolve(self.B_poly, T))
        den = np.convolve(self.A_poly, R)
        return trim(num / den[0]), trim(den / den[0])

    def open_loop_gain(self):
        """Steady-state gain of :meth:`open_loop`, B(1) T_e(1)/(A(1) R_e(1)); equals s(α)."""
        num, den = self.open_loop()
        d, n = polyval(den), polyval(num)
        if abs(d) <= 1e-12 * np.abs(den).max():
            return math.copysign(math.inf, n) if n != 0 else math.nan
        return float(n / d)

    # ------------------------------------------------------------ the law
    def reset(self, y0=0.0, u0=0.0, w0=0.0):
        """Fill the histories of :meth:`step` with a constant past (y0, u0, w0)."""
        super().reset()
        R, S, T = self._law
        self._y = np.full(max(S.size, 1), float(y0))
        self._u = np.full(max(R.size - 1, 1), float(u0))
        self._w = np.full(max(T.size, 1), float(w0))

    def numeric_state(self):
        """The histories of y, u and w."""
        return [self._y, self._u, self._w]

    def _step(self, meas, window):
        """u(t) from R_e u(t) = T_e w(t) - S_e y(t) (eq 52), w(t) = r(t); updates the histories."""
        push(self._y, float(meas[0]))
        push(self._w, float(window[0, 0]))
        R, S, T = self._law
        u = apply_law(R, S, T, self._u, self._y, self._w)
        push(self._u, u)
        return np.array([u])

    def gains(self):
        """R_e, S_e, T_e, α, U, s(α), the open- and closed-loop gains and the controller's poles."""
        R, S, T = self.controller_polynomials()
        return {"R": np.asarray(R).tolist(), "S": np.asarray(S).tolist(), "T": np.asarray(T).tolist(),
                "alpha": self.alpha, "youla_U": float(self.U), "strong_stability_rate": float(self.s),
                "open_loop_gain": float(self.open_loop_gain()),
                "controller_poles": complex_list(np.atleast_1d(self.controller_poles())),
                "closed_loop_gain": float(self.closed_loop_gain())}

    def to_ir(self):
        """The IR of the extended law (:func:`mpcgen.codegen.ir_polynomial.strong_ir`)."""
        from ..codegen.ir_polynomial import strong_ir

        return strong_ir(self)

    def __repr__(self):
        return (f"StronglyStableGPC(na={self.A_poly.size - 1}, nb={self.B_poly.size - 1}, N1={self.gpc.N1}, "
                f"N2={self.gpc.N2}, Nu={self.gpc.Nu}, lam={self.gpc.lam:g}, alpha={self.alpha:g}, "
                f"s={self.s:.6g})")


def strongly_stable_gpc(A_poly, B_poly, N1, N2, Nu, lam, alpha, C_poly=1):
    """Make a :class:`StronglyStableGPC` (the lowercase factory)."""
    return StronglyStableGPC(A_poly, B_poly, N1, N2, Nu, lam, alpha, C_poly=C_poly)


# ---------------------------------------------------------------- self-tuning

class SelfTuningGPC(Controller):
    """The self-tuning controller of Yanou et al., section 4.2: RLS (eqs 55-59) + the extended law (eq 52).

    Every sample the estimate θ̂(t) = [â_1 ... â_n, b̂_0 ... b̂_m] is updated
    from y(t) and ψ(t) (eq 59), and the law is redesigned from Â, B̂
    (certainty equivalence) and applied to the stored past of u, w and y.

    Parameters
    ----------
    A0 : array_like
        Nominal monic A(z^-1) = 1 + a_1 z^-1 + ... (its degree fixes n).
    B0 : array_like
        Nominal B(z^-1) = b_0 + ... + b_m z^-m (its degree fixes m).
    N1, N2, Nu : int, optional
        GPC horizons (1, 1, 1 in the paper).
    lam : float, optional
        λ (10 in the paper).
    alpha : float, optional
        α of eq 51 (1 by default: s = 1).
    Gamma0 : float or array_like, optional
        Γ(0) (10 I in the paper).
    forgetting : float, optional
        Forgetting factor in (0, 1] (1: eqs 55-56).
    delay : int, optional
        k_m of eq 59: the plant is A y(t) = B u(t - delay) (1 in the paper).
    outlier_threshold : float, optional
        k > 1 of the estimator's robust update (:mod:`mpcgen.control.rls`, 8 by default): a sample
        whose a-priori error exceeds k running scales is not used, and the controller stores the
        prediction θ̂ᵀψ as y(t) for the identifier and the law.
    outlier_scale : float, optional
        s_min > 0, the smallest scale of the normalised prediction error that counts as noise, in
        the units of y (0.1 by default).

    Attributes
    ----------
    estimator : RecursiveLeastSquares
    law : StronglyStableGPC
        The law designed from the latest estimate that gave a valid design.
    adapt : bool
        Whether :meth:`step` updates the estimate (set to False to freeze it; the measurement is then
        used as it is, without the outlier test).
    design_failures : int
        Samples at which the estimate gave no valid design (B̂(1) = 0,
        Â(1) = 0, unstable T_cl...); the previous law was kept.
    measures, horizon
        ``"output"`` and 0, for :func:`mpcgen.app.sim.simulate` (whose
        ``feedback_cut`` hands 0 to the whole controller, identifier
        included; :meth:`step` with ``feedback=False`` cuts the law's input only).

    Raises
    ------
    GPCDesignError, LTIError, DimensionError
        As for :class:`StronglyStableGPC` and
        :class:`~mpcgen.control.rls.RecursiveLeastSquares`, for the nominal
        model and the settings.
    """

    kind = "stc"
    measures = "output"
    horizon = 0

    def __init__(self, A0, B0, N1=1, N2=1, Nu=1, lam=10.0, alpha=1.0, Gamma0=10.0, forgetting=1.0, delay=1,
                 outlier_threshold=DEFAULT_OUTLIER_THRESHOLD, outlier_scale=DEFAULT_OUTLIER_SCALE):
        if isinstance(delay, (bool, np.bool_)) or not isinstance(delay, (int, np.integer)) or delay < 1:
            raise GPCDesignError(f"delay must be an integer >= 1, got {delay!r}")
        self.delay = int(delay)
        self.N1, self.N2, self.Nu, self.lam = N1, N2, Nu, lam
        self.alpha = as_float(alpha, "alpha", error=GPCDesignError)
        A0 = as_vector(A0, "A0")
        B0 = as_vector(B0, "B0")
        if A0.size == 0 or A0[0] != 1.0:
            raise LTIError(f"A0 must be monic (1 + a_1 z^-1 + ...), got {A0.tolist()}")
        if B0.size == 0:
            raise DimensionError("B0 must have at least one coefficient (b_0), got an empty array")
        if not np.any(B0):
            raise LTIError(f"B0 must not be the zero polynomial, got {B0.tolist()}")
        law = self._design(A0, B0)  # validates the rest (B0 = 0, unstable T_cl, A0(1) = 0, ...)
        self.n = A0.size - 1
        self.m = B0.size - 1
        theta0 = np.concatenate([A0[1:], B0])
        if outlier_threshold is None:
            raise GPCDesignError("outlier_threshold must be a finite number > 1, got None (the self-tuning GPC "
                                 "always tests its samples; a large threshold takes nearly every one)")
        self.estimator = RecursiveLeastSquares(theta0, Gamma0=Gamma0, forgetting=forgetting,
                                               outlier_threshold=outlier_threshold, outlier_scale=outlier_scale)
        self._law0 = law
        self.adapt = True
        self.reset()

    def _design(self, A, B):
        Bd = np.concatenate([np.zeros(self.delay - 1), np.asarray(B, dtype=float).reshape(-1)])
        return StronglyStableGPC(A, Bd, self.N1, self.N2, self.Nu, self.lam, self.alpha)

    @property
    def nominal_law(self):
        """The law designed from the nominal model (the law after :meth:`reset`)."""
        return self._law0

    @property
    def theta(self):
        """The current estimate θ̂(t) = [â_1, ..., â_n, b̂_0, ..., b̂_m] (eq 58), a copy."""
        return self.estimator.theta.copy()

    def estimated_polynomials(self):
        """(Â, B̂) of the current estimate (B̂ without the delay's leading zeros)."""
        th = self.estimator.theta
        return np.concatenate([[1.0], th[:self.n]]), th[self.n:].copy()

    def reset(self):
        """Back to the nominal model, Γ(0) and zero past signals."""
        super().reset()
        self.estimator.reset()
        self.law = self._law0
        self.design_failures = 0
        R, S, T = self.law.controller_polynomials()
        size = max(R.size, S.size, T.size, self.n + 1, self.delay + self.m + 1) + 2
        self._u = np.zeros(size)       # u(t-1), u(t-2), ...
        self._y = np.zeros(size)       # y(t), y(t-1), ... as the identifier sees it
        self._ylaw = np.zeros(size)    # the signal in the feedback path (0 after a cut)
        self._w = np.zeros(size)

    def _redesign(self):
        A, B = self.estimated_polynomials()
        try:
            self.law = self._design(A, B)
        except MpcgenError:
            self.design_failures += 1

    def _fit(self, size):
        if size > self._u.size:  # cannot happen for fixed orders; kept for safety
            grow = size - self._u.size
            for name in ("_u", "_y", "_ylaw", "_w"):
                setattr(self, name, np.concatenate([getattr(self, name), np.zeros(grow)]))

    def step(self, meas, r_future, feedback=True):
        """u(t) for the measured y(t): identify (eqs 55-59), redesign, apply eq 52.

        Parameters
        ----------
        meas : float or array_like
            The measured output y(t).
        r_future : float or array_like
            The set point w(t) = r(t) (the window r(t) ... r(t+horizon) of the contract, horizon 0).
        feedback : bool, optional
            ``False`` cuts the feedback path: the law sees 0 instead of y
            (Fig. 3), while the identifier still uses y (unless
            :attr:`adapt` is False).

        Returns
        -------
        ndarray
            u(t), one value.
        """
        y = float(self.measurement(meas)[0])
        w = float(self.window(r_future)[0, 0])
        with np.errstate(over="ignore", invalid="ignore"):   # an overflow is reported by the status
            return self._adapt_and_apply(y, w, feedback)

    def _adapt_and_apply(self, y, w, feedback):
        if self.adapt:
            # ψ(t) = [-y(t-1) ... -y(t-n), u(t-km) ... u(t-km-m)] from the stored past
            psi = arx_regressor(self._y, self._u, self.n, self.m, self.delay)
            self.estimator.update(psi, y)
            y = self.estimator.cleaned      # y(t), or the prediction θ̂ᵀψ for an outlier (rls module)
            self._redesign()
        push(self._y, y)
        push(self._ylaw, y if feedback else 0.0)
        push(self._w, w)
        R, S, T = self.law.controller_polynomials()
        self._fit(max(R.size, S.size, T.size))
        u = apply_law(R, S, T, self._u, self._ylaw, self._w)
        push(self._u, u)
        return self.checked(np.array([u]))

    def numeric_state(self):
        """The estimate θ̂, Γ and the error scale s, and the histories of u, y (both) and w."""
        est = self.estimator
        return [est.theta, est.Gamma, np.array([est.scale]), self._u, self._y, self._ylaw, self._w]


    def gains(self):
        """The nominal estimate (Â, B̂), α, and the gains of the law designed from it."""
        A0, B0 = self.estimated_polynomials()
        return {"A0": A0.tolist(), "B0": B0.tolist(), **self.law.gains(), "alpha": self.alpha}

    def to_ir(self):
        """The IR of the self-tuning controller (:func:`mpcgen.codegen.ir_polynomial.stc_ir`)."""
        from ..codegen.ir_polynomial import stc_ir

        return stc_ir(self)

    def __repr__(self):
        return (f"SelfTuningGPC(n={self.n}, m={self.m}, delay={self.delay}, alpha={self.alpha:g}, "
                f"theta={np.round(self.estimator.theta, 6).tolist()})")


# ---------------------------------------------------------------- Figs 5-7
