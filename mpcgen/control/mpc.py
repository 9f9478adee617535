"""General linear MPC condensed to the same dense QP as the constrained GPC.

For x+ = A x + B u, y = C x and a set point r (square plants: the target
x_s = Tx r, u_s = Tu r of Kobayashi et al. 1999 eq 18; r = 0 regulates any plant), the cost

    J = Σ_{k=0}^{N-1} [ |x_k - x_s|²_Q + |u_k - u_s|²_R + |Δu_k|²_S ] + |x_N - x_s|²_P,

Δu_0 = u_0 - u(t-1), with P the solution of the discrete algebraic Riccati
equation of (A, B, Q, R) by default (so that without constraints and with
S = 0 the first move is the infinite-horizon LQR law), is condensed with
X = Φ x_0 + Γ U into ½ UᵀHU + (F p)ᵀU, p = [x_0; r; u(t-1)]:

    H = ΓᵀQ̄Γ + R̄ + DᵀS̄D,
    F p = ΓᵀQ̄Φ (x_0 - Tx r) - (ΓᵀQ̄Γ + R̄) 1 Tu r - DᵀS̄E u(t-1).

Output weights ``Qy`` add CᵀQyC to Q.  Constraints are those of
:class:`~mpcgen.qp.dense.Constraints`, through the same rows as the GPC.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..choices import DEFAULT_QP_BACKEND
from ..errors import QPDefinitionError
from ..normalize import as_weight
from ..plant.lti import DiscreteLTI
from ..qp.dense import DenseQP, ParameterLayout, Segment
from ..qp.rows import Constraints, constraint_rows, hold_matrix, soft_slack_terms
from .base import Controller, QPControllerMixin, complex_list
from .ogpc import steady_state_gains

__all__ = ["MPC"]


class MPC(QPControllerMixin, Controller):
    """Linear MPC with quadratic cost and optional constraints, solved as a dense QP.

    Parameters
    ----------
    sysd : DiscreteLTI
    N : int
        Prediction horizon.
    Q : array_like
        State weight (scalar, diagonal or nx x nx), positive semidefinite.
    R : array_like
        Input weight (nu x nu), positive definite unless S makes H positive definite.
    S : array_like, optional
        Input-rate weight, zero by default.
    P : array_like or "dare", optional
        Terminal weight; the DARE solution by default.
    Qy : array_like, optional
        Output weight added as CᵀQyC.
    constraints : Constraints, optional
    Nu : int, optional
        Control horizon, N by default.
    solver : str, optional
        QP backend, ``"mpcgen"`` (mpcgen's own exact solver) by default.
    """

    kind = "mpc"
    measures = "state"

    def __init__(self, sysd, N, Q, R, S=None, P="dare", Qy=None, constraints=None, Nu=None, solver=DEFAULT_QP_BACKEND):
        if not isinstance(sysd, DiscreteLTI):
            raise QPDefinitionError(f"MPC needs a DiscreteLTI, got {type(sysd).__name__}")
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
            raise QPDefinitionError(f"N must be a positive integer, got {N!r}")
        A, B, C = sysd.A, sysd.B, sysd.C
        nx, nu, ny = sysd.nx, sysd.nu, sysd.ny
        self.sys, self.N = sysd, int(N)
        self.horizon = self.N
        Q = as_weight(Q, nx, "Q", QPDefinitionError)
        if Qy is not None:
            Q = Q + C.T @ as_weight(Qy, ny, "Qy", QPDefinitionError) @ C
        R = as_weight(R, nu, "R", QPDefinitionError)
        S = np.zeros((nu, nu)) if S is None else as_weight(S, nu, "S", QPDefinitionError)
        if isinstance(P, str):
            if P != "dare":
                raise QPDefinitionError(f"P must be a matrix or 'dare', got {P!r}")
            try:
                P = sla.solve_discrete_are(A, B, Q, R)
            except (np.linalg.LinAlgError, ValueError) as exc:
                raise QPDefinitionError(f"the Riccati equation for the terminal weight has no solution ({exc}); "
                                        "give P explicitly") from None
        else:
            P = as_weight(P, nx, "P", QPDefinitionError)
        self.Q, self.R, self.S, self.P = Q, R, S, P
        Nu = self.N if Nu is None else int(Nu)
        if not 1 <= Nu <= self.N:
            raise QPDefinitionError(f"control horizon Nu must be in 1..{self.N}, got {Nu}")
        self.Nu = Nu
        self.tracking = nu == ny
        if self.tracking:
            self.Tx, self.Tu = steady_state_gains(sysd)
        else:
            self.Tx, self.Tu = np.zeros((nx, ny)), np.zeros((nu, ny))
        c = (constraints or Constraints()).normalised(nu, ny)
        self.constraints = c
        self.qp = self._condense(c)
        self.solver_name = solver
        self.reset()

    def _condense(self, c):
        A, B, C = self.sys.A, self.sys.B, self.sys.C
        nx, nu, ny = self.sys.nx, self.sys.nu, self.sys.ny
        N, Nu = self.N, self.Nu
        Phi = np.vstack([np.linalg.matrix_power(A, k + 1) for k in range(N)])        # x_1 .. x_N
        Gam = np.zeros((N * nx, N * nu))
        for i in range(N):
            for j in range(i + 1):
                Gam[i * nx:(i + 1) * nx, j * nu:(j + 1) * nu] = np.linalg.matrix_power(A, i - j) @ B
        Qbar = sla.block_diag(*([self.Q] * (N - 1) + [self.P]))
        Rbar = np.kron(np.eye(N), self.R)
        Sbar = np.kron(np.eye(N), self.S)
        D = np.eye(N * nu) - np.kron(np.eye(N, k=-1), np.eye(nu))
        E = np.zeros((N * nu, nu)); E[:nu] = np.eye(nu)
        M = hold_matrix(N, Nu, nu)
        ones = np.kron(np.ones((N, 1)), np.eye(nu))
        Hu = Gam.T @ Qbar @ Gam + Rbar + D.T @ Sbar @ D
        nV = Nu * nu
        ns = ny if c.has_output else 0
        nz = nV + ns
        layout = ParameterLayout((Segment("x", tuple(f"x[{n}]" for n in self.sys.state_names)),
                                  Segment("r0", tuple(f"r[{n}]" for n in self.sys.output_names)),
                                  Segment("u_prev", tuple(f"u(t-1)[{n}]" for n in self.sys.input_names))))
        npar = layout.size
        i_x, i_r, i_up = layout.slice("x"), layout.slice("r0"), layout.slice("u_prev")
        H = np.zeros((nz, nz))
        H[:nV, :nV] = M.T @ Hu @ M
        F = np.zeros((nz, npar))
        GQ = M.T @ Gam.T @ Qbar
        F[:nV, i_x] = GQ @ Phi
        F[:nV, i_r] = -GQ @ Phi @ self.Tx - M.T @ (Gam.T @ Qbar @ Gam + Rbar) @ ones @ self.Tu
        F[:nV, i_up] = -M.T @ D.T @ Sbar @ E
        f0 = np.zeros(nz)
        slack_scale = 1.0
        if ns:
            h_ss, f_s, slack_scale = soft_slack_terms(np.max(np.diag(H[:nV, :nV])), c.soft_weight,
                                                      np.kron(np.eye(N), C) @ Gam @ M, ny)
            H[nV:, nV:] = h_ss * np.eye(ns)
            f0[nV:] = f_s
        Cbar = np.kron(np.eye(N), C)
        Ybase = None
        if ns:
            Ybase = np.zeros((N * ny, npar))
            Ybase[:, i_x] = Cbar @ Phi
        Ac, Lm, l0, Um, u0, kinds = constraint_rows(c, Nu, nu, ny, nz, npar, i_up if c.has_rate else None,
                                                    np.zeros((nu, npar)), Cbar @ Gam @ M if ns else None, Ybase,
                                                    slack_scale)
        z_names = [f"u(t+{k})[{n}]" for k in range(Nu) for n in self.sys.input_names] + \
            [f"slack[{n}]" for n in self.sys.output_names][:ns]
        try:
            return DenseQP(H, F, f0, Ac, Lm, l0, Um, u0, layout=layout, z_names=z_names, row_kinds=kinds,
                           n_moves=nV, constraints=c)
        except QPDefinitionError as exc:
            raise QPDefinitionError(f"{exc}: the weights Q = {np.diag(self.Q).tolist()} (diagonal), "
                                    f"R = {np.diag(self.R).tolist()}, S = {np.diag(self.S).tolist()} "
                                    f"and P do not make the QP strictly convex; increase R or S") from None

    def reset(self, x0=None):
        """Forget the previous input; the next QP starts cold."""
        super().reset()
        self.u_prev = np.zeros(self.sys.nu)
        self.forget_warm_start()

    def parameter(self, x, r):
        """p = [x; r; u(t-1)]."""
        return self.qp_parameter(x=x, r0=r, u_prev=self.u_prev)

    def _step(self, x, window):
        """u(t) for the measured state and the set point r(t) (the first row of the window)."""
        z, info = self.solve_qp(self.parameter(x, window[0]))
        if info["solved"]:
            u = self.constraints.clip_input(z[:self.sys.nu])
        else:                      # the best input at hand: rate, then amplitude bounds
            u = self.constraints.clip_fallback(z[:self.sys.nu], self.u_prev)
        self.last_info = info
        self.u_prev = u.copy()
        return u

    def gains(self):
        """N, Nu, the LQR gain of (A, B, Q, R), the terminal weight P and the unconstrained poles."""
        K = self.lqr_gain()
        return {"N": self.N, "Nu": self.Nu, "K_lqr": K.tolist(), "P": self.P.tolist(),
                "poles_unconstrained": complex_list(np.linalg.eigvals(self.sys.A - self.sys.B @ K)),
                **self.qp_gains()}

    def to_ir(self):
        """The IR of the QP controller (:func:`mpcgen.codegen.ir_qp.mpc_ir`)."""
        from ..codegen.ir_qp import mpc_ir

        return mpc_ir(self)

    def lqr_gain(self):
        """The infinite-horizon LQR gain K of (A, B, Q, R) (u = u_s - K (x - x_s))."""
        A, B = self.sys.A, self.sys.B
        P = sla.solve_discrete_are(A, B, self.Q, self.R)
        return np.linalg.solve(self.R + B.T @ P @ B, B.T @ P @ A)
