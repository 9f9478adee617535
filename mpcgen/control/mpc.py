"""Linear MPC condensed to the same dense QP as the constrained GPC, with offset-free output feedback.

For x+ = A x + B u (+ Bd d), y = C x (+ Cd d), a set point r and a target
(x_s, u_s) that holds y on r at steady state, the cost

    J = Σ_{k=1}^{N} |x_k - x_s|²_{Q (P for k = N)} + Σ_{k=0}^{N-1} [ |u_k - u_s|²_R + |Δu_k|²_S ],

Δu_0 = u_0 - u(t-1), with P the solution of the discrete algebraic Riccati
equation of (A, B, Q, R) by default (so that without constraints and with
S = 0 the first move is the infinite-horizon LQR law), is condensed with
X = Φ x_0 + Γ U (+ Γd d) and U = M V (M: the control horizon or move
blocking) into ½ VᵀHV + (F p)ᵀV.  Because the target is a steady state of the
model, X - 1 x_s = Φ (x_0 - x_s) + Γ (U - 1 u_s) whatever d is, so

    H = Mᵀ(ΓᵀQ̄Γ + R̄ + DᵀS̄D)M,
    F p = MᵀΓᵀQ̄Φ (x_0 - x_s) - Mᵀ(ΓᵀQ̄Γ + R̄) 1 u_s - MᵀDᵀS̄E u(t-1).

Two ways to run it:

* **state feedback** (default): the state is measured, the target is
  x_s = Tx r, u_s = Tu r (Kobayashi et al. 1999 eq 18 on the tracked outputs,
  :func:`mpcgen.control.tracking.tracked_gains`; ``track=[]`` regulates any
  plant to the operating point), folded into F, and p = [x; r; u(t-1)];
* **offset-free output feedback** (``estimator=``): a steady-state Kalman
  filter estimates the state and a constant input or output disturbance d̂
  from the measured outputs (:mod:`mpcgen.control.estimation`), the target
  (x_s, u_s) is computed every sample from r and d̂ (:mod:`mpcgen.control.target`:
  in closed form, or as a small QP when the input bounds make it infeasible),
  and p = [x̂; d̂; x_s; u_s; u(t-1)].  With a constant disturbance and the
  target reachable, the tracked outputs settle on the set points exactly.

Tracked and measured outputs (``track=``, :mod:`mpcgen.control.tracking`): every
output is measured (the Kalman filter uses them all), only the tracked ones
have set points: r(t) has one entry per tracked output and the target holds
those, C_t x_s + Cd_t d̂ = r (C_t, Cd_t: their rows), at most nu of them.  Q and
Qy weigh every state and output about the target's steady state (an untracked
output's target value is the one the steady state gives it, not a set point).

Per-channel tuning: Q per state, ``Qy`` per output (added as CᵀQyC), R and S
per input, each a scalar, per-channel values or a matrix; ``y_scale`` and
``u_scale`` divide the outputs and inputs before the weights apply (a weight
of 1 then means one scale unit).  Constraints (:class:`~mpcgen.qp.rows.Constraints`):
input amplitude and rate, output and state bounds over the prediction steps
of ``window`` (1..N by default), hard or softened with an exact penalty
(``soft_weight = "auto"`` chooses a weight above the largest multiplier of the
hard bounds seen over sampled parameters, so that the soft problem's solution
is the hard one whenever the hard problem is feasible).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..choices import DEFAULT_QP_BACKEND, MAX_SOFT_WEIGHT
from ..errors import LTIError, QPDefinitionError
from ..normalize import as_vector, as_weight
from ..plant.lti import as_discrete_lti
from ..qp.dense import DenseQP, ParameterLayout, Segment
from ..qp.rows import (
    Constraints,
    blocking_matrix,
    constraint_rows,
    hold_matrix,
    soft_slack_terms,
)
from .base import Controller, QPControllerMixin, complex_list
from .estimation import DisturbanceModel, KalmanFilter
from .target import SteadyStateTarget
from .tracking import check_setpoint_influence, tracked_gains, tracked_indices

__all__ = ["MPC", "MPCEstimator"]


class MPCEstimator:
    """The output-feedback part of an offset-free MPC: the disturbance model and its Kalman filter.

    Parameters
    ----------
    disturbance : {"input", "output", "none"}
        Where the estimated constant disturbance enters (:class:`~mpcgen.control.estimation.DisturbanceModel`).
    process_cov, disturbance_cov, meas_cov : float or array_like, optional
        The covariances of :class:`~mpcgen.control.estimation.KalmanFilter`.
    """

    def __init__(self, disturbance="input", process_cov=None, disturbance_cov=1e-2, meas_cov=1e-3):
        self.disturbance = disturbance
        self.process_cov, self.disturbance_cov, self.meas_cov = process_cov, disturbance_cov, meas_cov

    def build(self, sysd):
        """(DisturbanceModel, KalmanFilter) for a design model."""
        model = DisturbanceModel(sysd, self.disturbance)
        return model, KalmanFilter(sysd, model, self.process_cov, self.disturbance_cov, self.meas_cov)


def _scale(value, n, name):
    if value is None:
        return np.ones(n)
    v = as_vector(value, name, error=QPDefinitionError)
    v = np.repeat(v, n) if v.size == 1 else v
    if v.size != n or np.any(v <= 0):
        raise QPDefinitionError(f"{name} must be one positive number or {n} of them, got {np.asarray(value).tolist()}")
    return v


class MPC(QPControllerMixin, Controller):
    """Linear MPC with quadratic cost and optional constraints, solved as a dense QP (see the module).

    Parameters
    ----------
    sysd : DiscreteLTI
    N : int
        Prediction horizon.
    Q : array_like, optional
        State weight (scalar, per state or nx x nx), positive semidefinite; zero by default.
    R : array_like
        Input weight (scalar, per input or nu x nu), positive definite unless S makes H positive definite.
    S : array_like, optional
        Input-rate weight, zero by default.
    P : array_like or "dare", optional
        Terminal weight; the DARE solution by default.
    Qy : array_like, optional
        Output weight (scalar, per output or ny x ny), added as CᵀQyC.
    constraints : Constraints, optional
    Nu : int, optional
        Control horizon, N by default (the input held after Nu moves).
    blocks : sequence of int, optional
        Move blocking: free move j is held for ``blocks[j]`` samples, the last to N
        (instead of ``Nu``).
    solver : str, optional
        QP backend, ``"mpcgen"`` (mpcgen's own exact solver) by default.
    estimator : MPCEstimator, optional
        Offset-free output feedback (Kalman filter with a disturbance model); state feedback without.
    y_scale, u_scale : array_like, optional
        Per-output and per-input scales: the weights Qy, R, S apply to y / y_scale and u / u_scale.
    track : sequence of str, optional
        The tracked outputs (names): those with set points, at most nu; every output by default
        (refused with more outputs than inputs: name the tracked ones, or ``[]`` for a regulator).

    Attributes
    ----------
    qp : DenseQP
    Q, R, S, P : ndarray
        The weights in the model's units (scales applied).
    disturbance : DisturbanceModel or None
    kalman : KalmanFilter or None
    target : SteadyStateTarget or None
    xa : ndarray
        The Kalman filter's prediction x̂(t|t-1) (with the disturbance estimate last).
    last_info : dict
        Of the last :meth:`step`: the QP's ``status``, ``iterations``, ``solved``, ``rate_relaxed``,
        ``active``; with the estimator also ``x_hat``, ``d_hat``, ``x_s``, ``u_s`` and ``target_clipped``.
    """

    kind = "mpc"

    def __init__(self, sysd, N, Q=None, R=1.0, S=None, P="dare", Qy=None, constraints=None, Nu=None,
                 solver=DEFAULT_QP_BACKEND, *, blocks=None, estimator=None, y_scale=None, u_scale=None,
                 track=None):
        sysd = as_discrete_lti(sysd, "MPC", error=QPDefinitionError)
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
            raise QPDefinitionError(f"N must be a positive integer, got {N!r}")
        A, B, C = sysd.A, sysd.B, sysd.C
        nx, nu, ny = sysd.nx, sysd.nu, sysd.ny
        self.sys, self.N = sysd, int(N)
        self.horizon = self.N
        sy, su = _scale(y_scale, ny, "y_scale"), _scale(u_scale, nu, "u_scale")
        self.y_scale, self.u_scale = sy, su
        Q = np.zeros((nx, nx)) if Q is None else as_weight(Q, nx, "Q", QPDefinitionError)
        if Qy is not None:
            Q = Q + C.T @ np.diag(1 / sy) @ as_weight(Qy, ny, "Qy", QPDefinitionError) @ np.diag(1 / sy) @ C
        R = np.diag(1 / su) @ as_weight(R, nu, "R", QPDefinitionError) @ np.diag(1 / su)
        S = np.zeros((nu, nu)) if S is None else np.diag(1 / su) @ as_weight(S, nu, "S", QPDefinitionError) @ np.diag(1 / su)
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
        if blocks is not None and Nu is not None:
            raise QPDefinitionError("give either Nu (a control horizon) or blocks (move blocking), not both")
        if blocks is not None:
            self.M = blocking_matrix(self.N, blocks, nu)
            self.blocks = [int(b) for b in blocks]
            self.Nu = len(self.blocks)
        else:
            Nu = self.N if Nu is None else int(Nu)
            if not 1 <= Nu <= self.N:
                raise QPDefinitionError(f"control horizon Nu must be in 1..{self.N}, got {Nu}")
            self.Nu, self.blocks = Nu, None
            self.M = hold_matrix(self.N, Nu, nu)
        c = (constraints or Constraints()).normalised(nu, ny, nx)
        self.constraints = c
        self.estimator = estimator
        tracked = tracked_indices(sysd, track, "MPC")
        self.tracked = None if len(tracked) == ny else tracked
        if estimator is None:
            self.disturbance = self.kalman = self.target = None
            self.Tx, self.Tu = tracked_gains(sysd, tracked, "MPC")
        else:
            if not tracked:
                raise LTIError("MPC: an offset-free MPC (observer) needs at least one tracked output; "
                               "track = [] is a regulator: use state feedback")
            self.disturbance, self.kalman = estimator.build(sysd)
            self.target = SteadyStateTarget(sysd, self.disturbance, c.u_min, c.u_max,
                                            Qs=np.diag(1 / sy[list(tracked)] ** 2), tracked=tracked)
            check_setpoint_influence(self.target.Tr, sysd, tracked, "MPC")
        if c.soft_weight == "auto":
            c.soft_weight = self._exact_penalty_weight(c)
        self.qp = self._condense(c)
        self.solver_name = solver
        self.reset()

    @property
    def _tracked_all(self):
        return tuple(range(self.sys.ny)) if self.tracked is None else self.tracked

    @property
    def measures(self):
        """``"state"`` (state feedback) or ``"output"`` (with the estimator)."""
        return "state" if self.estimator is None else "output"

    # ------------------------------------------------------------------ the QP
    def _prediction(self):
        """Φ (x_1 .. x_N from x_0), Γ (from U) and Γd (from a constant d)."""
        A, B = self.sys.A, self.sys.B
        nx, nu, N = self.sys.nx, self.sys.nu, self.N
        powers = [np.eye(nx)]
        for _ in range(N):
            powers.append(A @ powers[-1])
        Phi = np.vstack(powers[1:])
        Gam = np.zeros((N * nx, N * nu))
        for i in range(N):
            for j in range(i + 1):
                Gam[i * nx:(i + 1) * nx, j * nu:(j + 1) * nu] = powers[i - j] @ B
        Bd = self.disturbance.Bd if self.disturbance is not None else np.zeros((nx, 0))
        Gd = np.zeros((N * nx, Bd.shape[1]))
        acc = np.zeros_like(Bd)
        for i in range(N):
            acc = A @ acc + Bd if i else Bd.copy()
            Gd[i * nx:(i + 1) * nx] = acc
        return Phi, Gam, Gd

    def _layout(self):
        sysd = self.sys
        x = Segment("x", tuple(f"x[{n}]" for n in sysd.state_names))
        up = Segment("u_prev", tuple(f"u(t-1)[{n}]" for n in sysd.input_names))
        if self.estimator is None:
            return ParameterLayout((x, Segment("r0", tuple(f"r[{n}]" for n in self.tracked_names)), up))
        return ParameterLayout((x, Segment("d", tuple(self.disturbance.names)),
                                Segment("xs", tuple(f"x_s[{n}]" for n in sysd.state_names)),
                                Segment("us", tuple(f"u_s[{n}]" for n in sysd.input_names)), up))

    def _condense(self, c):
        C = self.sys.C
        nx, nu, ny = self.sys.nx, self.sys.nu, self.sys.ny
        N, Nu, M = self.N, self.Nu, self.M
        Phi, Gam, Gd = self._prediction()
        Qbar = sla.block_diag(*([self.Q] * (N - 1) + [self.P]))
        Rbar = np.kron(np.eye(N), self.R)
        Sbar = np.kron(np.eye(N), self.S)
        D = np.eye(N * nu) - np.kron(np.eye(N, k=-1), np.eye(nu))
        E = np.zeros((N * nu, nu)); E[:nu] = np.eye(nu)
        ones = np.kron(np.ones((N, 1)), np.eye(nu))
        Hu = Gam.T @ Qbar @ Gam + Rbar + D.T @ Sbar @ D
        nV = Nu * nu
        soft = c.soft
        ns_y = ny if (c.has_output and soft) else 0
        ns_x = nx if (c.has_state and soft) else 0
        nz = nV + ns_y + ns_x
        layout = self._layout()
        npar = layout.size
        i_x, i_up = layout.slice("x"), layout.slice("u_prev")
        H = np.zeros((nz, nz))
        H[:nV, :nV] = M.T @ Hu @ M
        F = np.zeros((nz, npar))
        GQ = M.T @ Gam.T @ Qbar
        F[:nV, i_x] = GQ @ Phi
        F_xs = -GQ @ Phi                                             # x_s
        F_us = -M.T @ (Gam.T @ Qbar @ Gam + Rbar) @ ones            # u_s
        if self.estimator is None:
            F[:nV, layout.slice("r0")] = F_xs @ self.Tx + F_us @ self.Tu
            if self.nt:
                check_setpoint_influence(F[:nV, layout.slice("r0")], self.sys, self._tracked_all, "MPC")
        else:
            F[:nV, layout.slice("xs")] = F_xs
            F[:nV, layout.slice("us")] = F_us
        F[:nV, i_up] = -M.T @ D.T @ Sbar @ E
        f0 = np.zeros(nz)
        steps = c.steps(N)
        sel_y = np.concatenate([np.arange((k - 1) * ny, k * ny) for k in steps]) if steps else np.zeros(0, int)
        sel_x = np.concatenate([np.arange((k - 1) * nx, k * nx) for k in steps]) if steps else np.zeros(0, int)
        Cbar = np.kron(np.eye(N), C)
        GV = Ybase = GX = Xbase = None
        y_scale = x_scale = 1.0
        h_max = np.max(np.diag(H[:nV, :nV]))
        if c.has_output:
            GV = (Cbar @ Gam @ M)[sel_y]
            Ybase = np.zeros((N * ny, npar))
            Ybase[:, i_x] = Cbar @ Phi
            if self.disturbance is not None and self.disturbance.nd:
                Ybase[:, layout.slice("d")] = Cbar @ Gd + np.kron(np.ones((N, 1)), self.disturbance.Cd)
            Ybase = Ybase[sel_y]
            if ns_y:
                h_ss, f_s, y_scale = soft_slack_terms(h_max, c.soft_weight, Cbar @ Gam @ M, ny)
                H[nV:nV + ns_y, nV:nV + ns_y] = h_ss * np.eye(ns_y)
                f0[nV:nV + ns_y] = f_s
        if c.has_state:
            GX = (Gam @ M)[sel_x]
            Xbase = np.zeros((N * nx, npar))
            Xbase[:, i_x] = Phi
            if self.disturbance is not None and self.disturbance.nd:
                Xbase[:, layout.slice("d")] = Gd
            Xbase = Xbase[sel_x]
            if ns_x:
                h_ss, f_s, x_scale = soft_slack_terms(h_max, c.soft_weight, Gam @ M, nx)
                o = nV + ns_y
                H[o:o + ns_x, o:o + ns_x] = h_ss * np.eye(ns_x)
                f0[o:o + ns_x] = f_s
        Ac, Lm, l0, Um, u0, kinds, chans = constraint_rows(
            c, Nu, nu, ny, nz, npar, i_up if c.has_rate else None, np.zeros((nu, npar)), GV, Ybase, y_scale,
            GX, Xbase, x_scale)
        z_names = [f"u(t+{k})[{n}]" for k in range(Nu) for n in self.sys.input_names] + \
            [f"slack[{n}]" for n in self.sys.output_names][:ns_y] + [f"slack[{n}]" for n in self.sys.state_names][:ns_x]
        try:
            return DenseQP(H, F, f0, Ac, Lm, l0, Um, u0, layout=layout, z_names=z_names, row_kinds=kinds,
                           row_channels=chans, n_moves=nV, constraints=c)
        except QPDefinitionError as exc:
            raise QPDefinitionError(f"{exc}: the weights Q = {np.diag(self.Q).tolist()} (diagonal), "
                                    f"R = {np.diag(self.R).tolist()}, S = {np.diag(self.S).tolist()} "
                                    f"and P do not make the QP strictly convex; increase R or S") from None

    def _exact_penalty_weight(self, c, samples=400, seed=0):
        """Ten times the largest multiplier of the hard output and state bounds over sampled parameters.

        The samples put the state (and disturbance) at random points scaled by the bounds' widths
        and the set point within the output bounds; each hard QP is solved with mpcgen's solver and
        the multipliers of its feasible solutions are collected.  With that weight, the soft QP's
        solution is the hard one wherever the hard QP is feasible (a test checks it on fresh samples).
        """
        from ..qp.solver import QPStatus, QPWorkspace, solve

        hard = Constraints(**{**c.__dict__, "softening": "hard", "soft_weight": 1.0})
        qp = self._condense(hard)
        if not qp.nc:
            return 1.0
        rng = np.random.default_rng(seed)
        ws = QPWorkspace(qp.H, qp.Ac)
        spans = []
        for lo, hi in ((c.y_min, c.y_max), (c.x_min, c.x_max), (c.u_min, c.u_max)):
            if lo is not None or hi is not None:
                vals = np.concatenate([v[np.isfinite(v)] for v in (lo, hi) if v is not None] or [np.ones(1)])
                spans.append(np.max(np.abs(vals)) if vals.size else 1.0)
        scale = max(spans) if spans else 1.0
        worst = 0.0
        y_or_x = [i for i, k in enumerate(qp.row_kinds) if k.group in (2, 3, 5, 6)]
        if not y_or_x:
            return 1.0
        for _ in range(samples):
            p = rng.uniform(-1.0, 1.0, qp.np) * scale
            _, f, _, _, _ = qp.at(p)
            lo, hi, _ = qp.bounds_at(p)
            res = solve(ws, f, lo, hi)
            if res.status == QPStatus.SOLVED and res.multipliers is not None:
                worst = max(worst, float(np.max(np.abs(res.multipliers[y_or_x]))))
        if worst > MAX_SOFT_WEIGHT:
            raise QPDefinitionError(
                f"soft_weight = 'auto': the hard bounds' largest multiplier is {worst:.3g}, beyond the largest "
                f"accepted weight {MAX_SOFT_WEIGHT:g}; scale the outputs (y_scale) or loosen the bounds")
        return min(10.0 * max(worst, 1.0), MAX_SOFT_WEIGHT)

    # ------------------------------------------------------------------ running
    def reset(self, x0=None):
        """Forget the previous input and the estimate; the next QP starts cold."""
        super().reset()
        self.u_prev = np.zeros(self.sys.nu)
        if self.kalman is not None:
            self.xa = np.zeros(self.sys.nx + self.disturbance.nd)
            if x0 is not None:
                self.xa[:self.sys.nx] = np.asarray(x0, dtype=float).reshape(self.sys.nx)
        self.forget_warm_start()

    def numeric_state(self):
        """The last input (and the augmented estimate with the offset-free estimator)."""
        return [self.u_prev] + ([self.xa] if self.kalman is not None else [])

    def parameter(self, x, r, d=None, xs=None, us=None):
        """The QP parameter: [x; r; u(t-1)] (state feedback) or [x̂; d̂; x_s; u_s; u(t-1)] (offset-free)."""
        if self.estimator is None:
            return self.qp_parameter(x=x, r0=r, u_prev=self.u_prev)
        return self.qp_parameter(x=x, d=d, xs=xs, us=us, u_prev=self.u_prev)

    def _step(self, meas, window):
        """u(t) for the measurement and the set point r(t) (the first row of the window)."""
        r = window[0]
        info_extra = {}
        if self.estimator is None:
            p = self.parameter(meas, r)
        else:
            nx = self.sys.nx
            xa = self.kalman.correct(self.xa, meas)
            x, d = xa[:nx], xa[nx:]
            xs, us = self.target(r, d)
            p = self.parameter(x, r, d, xs, us)
            info_extra = {"x_hat": x, "d_hat": d, "x_s": xs, "u_s": us, "target_clipped": self.target.last_clipped}
        z, info = self.solve_qp(p)
        if info["solved"]:
            u = self.constraints.clip_input(z[:self.sys.nu])
        else:                      # the best input at hand: rate, then amplitude bounds
            u = self.constraints.clip_fallback(z[:self.sys.nu], self.u_prev)
        if self.estimator is not None:
            self.xa = self.kalman.predict(xa, u)
        info.update(info_extra)
        self.last_info = info
        self.u_prev = u.copy()
        return u

    # ------------------------------------------------------------------ describing
    def gains(self):
        """N, Nu, the LQR gain of (A, B, Q, R), the terminal weight P, the unconstrained poles, the tracked
        outputs (when fewer than every output) and, with the estimator, the Kalman gain, the estimator's
        poles and the target maps."""
        K = self.lqr_gain()
        out = {"N": self.N, "Nu": self.Nu, "blocks": self.blocks, "K_lqr": K.tolist(), "P": self.P.tolist(),
               "poles_unconstrained": complex_list(np.linalg.eigvals(self.sys.A - self.sys.B @ K))}
        if self.estimator is not None:
            out.update({"disturbance": self.disturbance.kind, "kalman_gain": self.kalman.L.tolist(),
                        "estimator_poles": complex_list(self.kalman.closed_loop_poles()),
                        "target_Tr": self.target.Tr.tolist(), "target_Td": self.target.Td.tolist()})
        if self.tracked is not None:
            out["tracked"] = list(self.tracked_names)
        if self.constraints.has_output or self.constraints.has_state:
            out["soft_weight"] = float(self.constraints.soft_weight) if self.constraints.soft else None
        return {**out, **self.qp_gains()}

    def to_ir(self):
        """The IR of the QP controller (:func:`mpcgen.codegen.ir_qp.mpc_ir`): state feedback, or the offset-free
        estimator and target; input, rate, output and state bounds, hard or soft, over the window."""
        from ..codegen.ir_qp import mpc_ir

        return mpc_ir(self)

    def lqr_gain(self):
        """The infinite-horizon LQR gain K of (A, B, Q, R) (u = u_s - K (x - x_s))."""
        A, B = self.sys.A, self.sys.B
        P = sla.solve_discrete_are(A, B, self.Q, self.R)
        return np.linalg.solve(self.R + B.T @ P @ B, B.T @ P @ A)
