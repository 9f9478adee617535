"""The steady-state target (x_s, u_s) of offset-free MPC, computed every sample from r and d̂.

The target holds the outputs on the set point at steady state with the
estimated disturbance:

    x_s = A x_s + B u_s + Bd d̂,     r = C x_s + Cd d̂.

In closed form, ``[x_s; u_s] = M⁺ [-Bd d̂; r - Cd d̂]`` with
``M = [[A - I, B], [C, 0]]`` (the inverse for square plants without a zero
at z = 1, Kobayashi et al. 1999 eq 18; the minimum-norm least-squares
solution otherwise), i.e. ``[x_s; u_s] = Tr r + Td d̂`` with constant ``Tr``,
``Td``.  When input bounds make that ``u_s`` infeasible, the target is the
solution of a small QP over the steady states of the model: every solution of
``(A - I) x_s + B u_s = -Bd d̂`` is

    x_s = Sx θ + Sxd d̂,     u_s = Su θ + Sud d̂,

with ``[Sx; Su]`` a basis of the null space of ``[A - I, B]`` and ``[Sxd; Sud]``
a particular solution, and the target is the steady output closest to r in the
output weight with u_s within the bounds,

    min ½ ‖G θ + y_d - r‖²_Qs + ½ ε ‖θ‖²   s.t.  u_min - Sud d̂ <= Su θ <= u_max - Sud d̂,

with ``G = C Sx``, ``y_d = (C Sxd + Cd) d̂`` and ``ε = 1e-10 max(1, ‖GᵀQsG‖)``
(a tie-breaker that keeps the QP strictly convex).  Without an integrator
(``I - A`` invertible) the basis is ``θ = u_s``: ``Su = I``, ``Sud = 0``,
``Sx = (I - A)⁻¹ B``, ``Sxd = (I - A)⁻¹ Bd``, ``G`` the DC gain, and the rows are
the input bounds themselves.  With an integrator some steady inputs are fixed
by d̂ (a tank's inflow must cancel its disturbance: a zero row of ``Su``) and
some states are free (its level: a column of ``Sx`` without ``Su``), which the
inverse of ``I - A`` could not express.  It is solved with mpcgen's own QP
solver, as the generated C does.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..errors import LTIError

__all__ = ["SteadyStateTarget"]


class SteadyStateTarget:
    """The map (r, d̂) -> (x_s, u_s) (see the module).

    Parameters
    ----------
    sysd : DiscreteLTI
    disturbance : DisturbanceModel
    u_min, u_max : ndarray or None
        Input amplitude bounds of the target (the controller's).
    Qs : ndarray (nt, nt), optional
        Output weight of the bounded target on the tracked outputs (identity by default).
    tracked : tuple of int, optional
        The tracked outputs (:mod:`mpcgen.control.tracking`): only their rows C_t, Cd_t enter the
        target and r has one entry per tracked output; every output by default.

    Attributes
    ----------
    Tr : ndarray (nx + nu, nt)
    Td : ndarray (nx + nu, nd)
    bounded : bool
        Whether a bound can make the closed form infeasible (then :meth:`__call__` may solve the QP).
    box : bool
        Whether the bounded target's variables are the steady inputs themselves (``I - A``
        invertible; the rows are then box rows); set when ``bounded``.
    Sx_u, Sx_d, Su, Su_d : ndarray
        The steady states ``x_s = Sx_u θ + Sx_d d̂``, ``u_s = Su θ + Su_d d̂`` (see the module); set when
        ``bounded``.
    last_clipped : bool
        Whether the last call used the bounded target.
    last_status : QPStatus or None
        The status of the last target QP (``None`` while the closed form held).
    """

    def __init__(self, sysd, disturbance, u_min=None, u_max=None, Qs=None, tracked=None):
        A, B = sysd.A, sysd.B
        nx, nu = sysd.nx, sysd.nu
        rows = list(range(sysd.ny)) if tracked is None else list(tracked)
        C, Cd = sysd.C[rows], disturbance.Cd[rows]
        ny = len(rows)
        self.nx, self.nu = nx, nu
        if ny > nu:
            names = ", ".join(sysd.output_names[i] for i in rows)
            raise LTIError(f"MPC: {ny} tracked outputs ({names}) but {nu} input{'s' if nu != 1 else ''}: no "
                           f"steady state holds them all on their set points; name at most {nu} with "
                           "track = [...] (the others stay measured)")
        M = np.block([[A - np.eye(nx), B], [C, np.zeros((ny, nu))]])
        rhs_r = np.vstack([np.zeros((nx, ny)), np.eye(ny)])
        rhs_d = np.vstack([-disturbance.Bd, -Cd])
        if M.shape[0] == M.shape[1] and np.linalg.cond(M) < 1e12:
            self.Tr, self.Td = np.linalg.solve(M, rhs_r), np.linalg.solve(M, rhs_d)
        else:
            Mp = np.linalg.pinv(M, rcond=1e-10)
            self.Tr, self.Td = Mp @ rhs_r, Mp @ rhs_d
            if np.linalg.norm(M @ self.Tr - rhs_r) > 1e-8 * max(1.0, np.linalg.norm(rhs_r)):
                raise LTIError("no steady state holds every output on its set point (fewer inputs than outputs, "
                               "or a zero at z = 1): [[A - I, B], [C, 0]] has no right inverse")
        self.u_min = None if u_min is None else np.asarray(u_min, dtype=float)
        self.u_max = None if u_max is None else np.asarray(u_max, dtype=float)
        self.bounded = self.u_min is not None or self.u_max is not None
        self.last_clipped = False
        self.last_status = None
        self._qp = None
        if self.bounded:
            Bd = disturbance.Bd
            nd = Bd.shape[1]
            self.box = bool(np.linalg.cond(np.eye(nx) - A) < 1e12)
            if self.box:                # θ = u_s
                S = np.linalg.solve(np.eye(nx) - A, np.hstack([B, Bd]))
                self.Sx_u, self.Sx_d = S[:, :nu], S[:, nu:]
                self.Su, self.Su_d = np.eye(nu), np.zeros((nu, nd))
            else:                       # an integrator: the null space of [A - I, B]
                K = np.hstack([A - np.eye(nx), B])
                Z = sla.null_space(K, rcond=1e-10)
                Pd = -np.linalg.pinv(K, rcond=1e-10) @ Bd
                for V in (Z, Pd):       # exact zeros: a row of Su that is zero is a zero row of the QP
                    V[np.abs(V) <= 1e-13 * max(1.0, np.abs(V).max(initial=0.0))] = 0.0
                if np.linalg.norm(K @ Pd + Bd) > 1e-8 * max(1.0, np.linalg.norm(Bd)):
                    raise LTIError("the bounded steady-state target has no steady state for some disturbance "
                                   "estimates: Bd is not in the range of [A - I, B]")
                self.Sx_u, self.Sx_d = Z[:nx], Pd[:nx]
                self.Su, self.Su_d = Z[nx:], Pd[nx:]
            self.ntheta = self.Sx_u.shape[1]
            self.G = C @ self.Sx_u
            self.Gd = C @ self.Sx_d + Cd
            Qs = np.eye(ny) if Qs is None else np.asarray(Qs, dtype=float)
            self.Qs = Qs
            Hs = self.G.T @ Qs @ self.G
            self.Hs = Hs + 1e-10 * max(1.0, np.abs(Hs).max()) * np.eye(self.ntheta)

    def unconstrained(self, r, d):
        """(x_s, u_s) in closed form."""
        z = self.Tr @ np.asarray(r, dtype=float) + (self.Td @ np.asarray(d, dtype=float) if self.Td.size else 0.0)
        return z[:self.nx], z[self.nx:]

    def __call__(self, r, d):
        """(x_s, u_s): the closed form, or the bounded target when the closed form's u_s is out of bounds."""
        xs, us = self.unconstrained(r, d)
        self.last_clipped = False
        self.last_status = None
        if not self.bounded:
            return xs, us
        lo = self.u_min if self.u_min is not None else np.full(self.nu, -np.inf)
        hi = self.u_max if self.u_max is not None else np.full(self.nu, np.inf)
        if np.all(us >= lo) and np.all(us <= hi):
            return xs, us
        from ..qp.solver import QPWorkspace, solve

        if self._qp is None:
            self._qp = QPWorkspace(self.Hs, self.Su)
        d = np.asarray(d, dtype=float)
        yd = self.Gd @ d if d.size else 0.0
        f = -self.G.T @ self.Qs @ (np.asarray(r, dtype=float) - yd)
        if self.box:
            res = solve(self._qp, f, lo, hi)
            us = np.clip(res.x if res.x is not None else us, lo, hi)
            xs = self.Sx_u @ us + (self.Sx_d @ d if d.size else 0.0)
        else:
            ud = self.Su_d @ d if d.size else np.zeros(self.nu)
            res = solve(self._qp, f, lo - ud, hi - ud)
            if res.x is not None:
                us = np.clip(self.Su @ res.x + ud, lo, hi)
                xs = self.Sx_u @ res.x + (self.Sx_d @ d if d.size else 0.0)
            else:
                us = np.clip(us, lo, hi)
        self.last_status = res.status
        self.last_clipped = True
        return xs, us
