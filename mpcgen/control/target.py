"""The steady-state target (x_s, u_s) of offset-free MPC, computed every sample from r and d̂.

The target holds the outputs on the set point at steady state with the
estimated disturbance:

    x_s = A x_s + B u_s + Bd d̂,     r = C x_s + Cd d̂.

In closed form, ``[x_s; u_s] = M⁺ [-Bd d̂; r - Cd d̂]`` with
``M = [[A - I, B], [C, 0]]`` (the inverse for square plants without a zero
at z = 1, Kobayashi et al. 1999 eq 18; the minimum-norm least-squares
solution otherwise), i.e. ``[x_s; u_s] = Tr r + Td d̂`` with constant ``Tr``,
``Td``.  When input bounds make that ``u_s`` infeasible, the target is the
solution of a small QP in u_s alone (x_s eliminated by ``x_s = (I - A)⁻¹ (B u_s
+ Bd d̂)``): the steady output closest to r in the output weight, with
u_s within the bounds,

    min ½ ‖G u_s + y_d - r‖²_Qs + ½ ε ‖u_s‖²   s.t.  u_min <= u_s <= u_max,

with ``G = C (I - A)⁻¹ B`` the DC gain, ``y_d = (C (I - A)⁻¹ Bd + Cd) d̂`` and
``ε = 1e-10 max(1, ‖GᵀQsG‖)`` (a tie-breaker that keeps the QP strictly
convex).  It is solved with mpcgen's own QP solver, as the generated C does.
"""

from __future__ import annotations

import numpy as np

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
    Qs : ndarray (ny, ny), optional
        Output weight of the bounded target (identity by default).

    Attributes
    ----------
    Tr : ndarray (nx + nu, ny)
    Td : ndarray (nx + nu, nd)
    bounded : bool
        Whether a bound can make the closed form infeasible (then :meth:`__call__` may solve the QP).
    last_clipped : bool
        Whether the last call used the bounded target.
    """

    def __init__(self, sysd, disturbance, u_min=None, u_max=None, Qs=None):
        A, B, C = sysd.A, sysd.B, sysd.C
        nx, nu, ny = sysd.nx, sysd.nu, sysd.ny
        self.nx, self.nu = nx, nu
        M = np.block([[A - np.eye(nx), B], [C, np.zeros((ny, nu))]])
        rhs_r = np.vstack([np.zeros((nx, ny)), np.eye(ny)])
        rhs_d = np.vstack([-disturbance.Bd, -disturbance.Cd])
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
        self._qp = None
        if self.bounded:
            if np.linalg.cond(np.eye(nx) - A) > 1e12:
                raise LTIError("the bounded steady-state target needs I - A invertible (no integrator in the plant)")
            S = np.linalg.solve(np.eye(nx) - A, np.hstack([B, disturbance.Bd]))
            self.Sx_u, self.Sx_d = S[:, :nu], S[:, nu:]
            self.G = C @ self.Sx_u
            self.Gd = C @ self.Sx_d + disturbance.Cd
            Qs = np.eye(ny) if Qs is None else np.asarray(Qs, dtype=float)
            self.Qs = Qs
            Hs = self.G.T @ Qs @ self.G
            self.Hs = Hs + 1e-10 * max(1.0, np.abs(Hs).max()) * np.eye(nu)

    def unconstrained(self, r, d):
        """(x_s, u_s) in closed form."""
        z = self.Tr @ np.asarray(r, dtype=float) + (self.Td @ np.asarray(d, dtype=float) if self.Td.size else 0.0)
        return z[:self.nx], z[self.nx:]

    def __call__(self, r, d):
        """(x_s, u_s): the closed form, or the bounded target when the closed form's u_s is out of bounds."""
        xs, us = self.unconstrained(r, d)
        self.last_clipped = False
        if not self.bounded:
            return xs, us
        lo = self.u_min if self.u_min is not None else np.full(self.nu, -np.inf)
        hi = self.u_max if self.u_max is not None else np.full(self.nu, np.inf)
        if np.all(us >= lo) and np.all(us <= hi):
            return xs, us
        from ..qp.solver import QPWorkspace, solve

        if self._qp is None:
            self._qp = QPWorkspace(self.Hs, np.eye(self.nu))
        d = np.asarray(d, dtype=float)
        yd = self.Gd @ d if d.size else 0.0
        f = -self.G.T @ self.Qs @ (np.asarray(r, dtype=float) - yd)
        res = solve(self._qp, f, lo, hi)
        us = np.clip(res.x if res.x is not None else us, lo, hi)
        xs = self.Sx_u @ us + (self.Sx_d @ d if d.size else 0.0)
        self.last_clipped = True
        return xs, us
