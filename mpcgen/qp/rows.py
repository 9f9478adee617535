"""The constraint rows of the condensed predictive QPs.

:class:`Constraints` holds the optional per-channel bounds of a predictive
controller (input amplitude, input rate, soft output bounds with an
exact-penalty slack).  The builders turn them into rows
``L p + l0 <= Ac z <= U p + u0`` of a :class:`~mpcgen.qp.dense.DenseQP`:

* :func:`hold_matrix`: U = M V, the moves after the control horizon held;
* :func:`constraint_rows`: amplitude and rate rows of the moves (the first
  move's rate row against u(t-1) from p), and the soft output rows with one
  scaled slack per output channel (:func:`soft_slack_terms`);
* :func:`cumulative_rows`: the rows of a QP in the moves Δu (Clarke's GPC),
  where the amplitude of u(t+k) is u(t-1) plus a running sum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..choices import soft_weight_problem
from ..errors import QPDefinitionError
from ..normalize import as_channels
from .dense import RowKind

__all__ = ["Constraints", "hold_matrix", "blocking_matrix", "constraint_rows", "cumulative_rows",
           "soft_slack_terms"]


@dataclass
class Constraints:
    """Optional per-channel bounds of a predictive controller.

    Attributes
    ----------
    u_min, u_max : array_like or None
        Input amplitude bounds (in the controller's deviation units); -inf /
        +inf for one-sided.
    du_min, du_max : array_like or None
        Input rate bounds on u(t+k) - u(t+k-1), k = 0 .. (u(t-1) enters p).
    y_min, y_max : array_like or None
        Output bounds over the prediction steps of ``window``.
    x_min, x_max : array_like or None
        State bounds over the same steps (linear MPC only).
    softening : {"soft", "hard"}
        ``soft`` (default): output and state bounds may be violated at the
        cost ``soft_weight`` per unit (an exact penalty: an l1 slack per
        channel) plus a quadratic term that keeps H positive definite;
        ``hard``: they are rows of the QP like the input bounds, and a
        parameter at which they cannot be met makes the QP infeasible.
    soft_weight : float or "auto"
        Exact-penalty weight of the slacks.  ``"auto"`` (linear MPC): ten
        times the largest multiplier of the hard bounds over sampled
        parameters, so that the soft solution is the hard one whenever the
        hard problem is feasible.
    window : (int, int) or None
        First and last prediction step (1-based, inclusive) of the output and
        state bounds; every step by default.
    """

    u_min: object = None
    u_max: object = None
    du_min: object = None
    du_max: object = None
    y_min: object = None
    y_max: object = None
    soft_weight: object = 1e4
    x_min: object = None
    x_max: object = None
    softening: str = "soft"
    window: object = None

    def normalised(self, nu, ny, nx=None):
        """A copy with every bound as an array (or None), validated (``nx``: the states, for state bounds)."""
        if (self.x_min is not None or self.x_max is not None) and nx is None:
            raise QPDefinitionError("state bounds (x_min, x_max) are supported by linear MPC only")
        c = Constraints(
            as_channels(self.u_min, nu, "u_min", QPDefinitionError), as_channels(self.u_max, nu, "u_max", QPDefinitionError),
            as_channels(self.du_min, nu, "du_min", QPDefinitionError), as_channels(self.du_max, nu, "du_max", QPDefinitionError),
            as_channels(self.y_min, ny, "y_min", QPDefinitionError), as_channels(self.y_max, ny, "y_max", QPDefinitionError),
            self.soft_weight if self.soft_weight == "auto" else float(self.soft_weight),
            as_channels(self.x_min, nx or 0, "x_min", QPDefinitionError) if nx else None,
            as_channels(self.x_max, nx or 0, "x_max", QPDefinitionError) if nx else None,
            self.softening, None if self.window is None else tuple(int(k) for k in self.window),
        )
        for lo, hi, name in ((c.u_min, c.u_max, "u"), (c.du_min, c.du_max, "du"), (c.y_min, c.y_max, "y"),
                             (c.x_min, c.x_max, "x")):
            if lo is not None and hi is not None and np.any(lo > hi):
                i = int(np.argmax(lo > hi))
                raise QPDefinitionError(f"{name}_min > {name}_max for channel {i}: {lo[i]:g} > {hi[i]:g}")
        if c.du_min is not None and np.any(c.du_min > 0):
            raise QPDefinitionError(f"du_min must be <= 0 (holding the input must be allowed), got {c.du_min}")
        if c.du_max is not None and np.any(c.du_max < 0):
            raise QPDefinitionError(f"du_max must be >= 0 (holding the input must be allowed), got {c.du_max}")
        if c.soft_weight != "auto" and not (np.isfinite(c.soft_weight) and c.soft_weight > 0):
            raise QPDefinitionError(f"soft_weight must be a positive number or 'auto', got {self.soft_weight!r}")
        if c.soft_weight != "auto" and soft_weight_problem(c.soft_weight):
            raise QPDefinitionError(soft_weight_problem(c.soft_weight))
        if c.softening not in ("soft", "hard"):
            raise QPDefinitionError(f"softening must be 'soft' or 'hard', got {c.softening!r}")
        if c.window is not None and (len(c.window) != 2 or not 1 <= c.window[0] <= c.window[1]):
            raise QPDefinitionError(f"window must be [first, last] prediction steps with 1 <= first <= last, "
                                    f"got {self.window!r}")
        return c

    def clip_input(self, u):
        """u clamped to the amplitude bounds (of a normalised Constraints)."""
        u = np.asarray(u, dtype=float)
        if self.u_min is not None:
            u = np.maximum(u, self.u_min)
        if self.u_max is not None:
            u = np.minimum(u, self.u_max)
        return u

    def clip_fallback(self, u, u_prev):
        """The input applied when the QP was not solved: within the first move's rate bounds around
        ``u_prev`` (if any), then within the amplitude bounds, which win (as in the QP's relaxation)."""
        u = np.asarray(u, dtype=float)
        if self.du_min is not None:
            u = np.maximum(u, np.asarray(u_prev, dtype=float) + self.du_min)
        if self.du_max is not None:
            u = np.minimum(u, np.asarray(u_prev, dtype=float) + self.du_max)
        return self.clip_input(u)

    @property
    def any(self):
        """Whether any bound is given."""
        return any(v is not None for v in (self.u_min, self.u_max, self.du_min, self.du_max, self.y_min, self.y_max,
                                           self.x_min, self.x_max))

    @property
    def has_rate(self):
        """Whether input rate bounds are given."""
        return self.du_min is not None or self.du_max is not None

    @property
    def has_output(self):
        """Whether output bounds are given."""
        return self.y_min is not None or self.y_max is not None

    @property
    def has_state(self):
        """Whether state bounds are given."""
        return self.x_min is not None or self.x_max is not None

    @property
    def soft(self):
        """Whether output and state bounds are softened (slack variables)."""
        return self.softening == "soft"

    def steps(self, N):
        """The prediction steps (1-based) of the output and state bounds for a horizon N."""
        first, last = self.window if self.window is not None else (1, N)
        if last > N:
            raise QPDefinitionError(f"window = [{first}, {last}] reaches beyond the prediction horizon N = {N}")
        return list(range(first, last + 1))


def soft_slack_terms(h_max, soft_weight, GV, ny):
    """Cost and scaling of the output slacks of the exact-penalty soft bounds.

    The slack s_j >= 0 of output channel j (in output units) costs
    ``soft_weight * s_j + (eps_j / 2) s_j^2``.  The linear term makes the
    penalty exact: when the hard bounds can be met and ``soft_weight`` exceeds
    their multipliers, the optimum has s = 0 whatever ``eps_j`` is (the
    quadratic term has zero slope there), so ``eps_j`` is free to keep the QP
    well conditioned.  The decision variable is the scaled slack
    ``s~_j = s_j / c_j`` with ``c_j`` the largest norm of channel j's rows of
    ``GV`` (the predicted output per unit of the moves): in the output rows
    ``GV V -/+ c_j s~_j`` its two parts are of the same size, so the solver's
    row normalisation does not shrink the moves' part, and ``eps_j = h / c_j^2``
    gives ``s~`` the Hessian entry ``h = max(1, h_max)``, the scale of the
    moves' block.  The multipliers are then of the order of ``soft_weight``
    times the output sensitivity, not of ``soft_weight * 1e4`` as with a fixed
    scale (which left the maglev MPC's soft QPs, in metres, at multipliers of
    1e8 and its objective differences at 1e-8 relative).

    Parameters
    ----------
    h_max : float
        The largest diagonal entry of the moves' Hessian.
    soft_weight : float
        Penalty per unit of output violation.
    GV : ndarray (rows, nV)
        Predicted outputs per unit of the moves, ``ny`` rows per step (channel = row mod ny).
    ny : int

    Returns
    -------
    h_ss : float
        Diagonal Hessian entry of each scaled slack (``eps_j c_j^2 = h``).
    f_s : ndarray (ny,)
        Their linear costs (``soft_weight * c_j``).
    c : ndarray (ny,)
        The scales: the slack of channel j in output units is ``c_j s~_j``.
    """
    h = max(1.0, float(h_max))
    norms = np.linalg.norm(np.asarray(GV, dtype=float), axis=1).reshape(-1, ny) if np.size(GV) else np.zeros((1, ny))
    c = np.max(norms, axis=0)
    c = np.where(c > 0, c, 1.0)
    return h, float(soft_weight) * c, c


def blocking_matrix(L, blocks, nu):
    """M with U = M V for move blocking: free move j is held for ``blocks[j]`` samples; the last is held to L.

    Raises
    ------
    QPDefinitionError
        A block length below 1, or blocks longer than the horizon L in total.
    """
    blocks = [int(b) for b in blocks]
    if not blocks or any(b < 1 for b in blocks):
        raise QPDefinitionError(f"move blocks must be positive integers, got {blocks}")
    if sum(blocks[:-1]) >= L:
        raise QPDefinitionError(f"the move blocks {blocks} cover {sum(blocks)} samples, more than the horizon {L}")
    M = np.zeros((L * nu, len(blocks) * nu))
    start = 0
    for j, b in enumerate(blocks):
        stop = L if j == len(blocks) - 1 else start + b
        for i in range(start, stop):
            M[i * nu:(i + 1) * nu, j * nu:(j + 1) * nu] = np.eye(nu)
        start = stop
    return M


def hold_matrix(L, Nu, nu):
    """M with U = M V: L block rows, the first Nu free, the rest copies of block Nu-1."""
    M = np.zeros((L * nu, Nu * nu))
    for i in range(L):
        j = min(i, Nu - 1)
        M[i * nu:(i + 1) * nu, j * nu:(j + 1) * nu] = np.eye(nu)
    return M


def constraint_rows(c, Nu, nu, ny, nz, npar, i_up, shift, GV=None, Ybase=None, slack_scale=1.0,
                    GX=None, Xbase=None, x_slack_scale=1.0):
    """Constraint rows shared by every condensed predictive QP.

    Parameters
    ----------
    c : Constraints
        Normalised constraints.
    Nu, nu, ny, nz, npar : int
        Free moves, inputs, outputs, decision variables, parameters; the
        first ``Nu * nu`` decision variables are the moves V.
    i_up : slice or None
        Where u(t-1) sits in p (rate bounds).
    shift : ndarray (nu, npar) or (Nu nu, npar)
        Applied input u(t+k) = V_k + shift_k p: one block for every move (the
        integrator term of the GPC), or one block per move (the constrained
        optimal GPC's disturbance-consistent prediction).
    GV, Ybase : ndarray, optional
        Predicted outputs = GV V + Ybase p over the bounded prediction steps
        (``ny`` rows per step).  With ``c.soft`` the decision variables after
        V start with one slack per output channel.
    slack_scale : float or ndarray (ny,), optional
        The slack in output units per unit of its decision variable, per
        output channel (:func:`soft_slack_terms`).
    GX, Xbase : ndarray, optional
        Predicted states = GX V + Xbase p over the bounded steps (``nx`` rows
        per step), for state bounds; their slacks (with ``c.soft``) follow the
        output slacks.
    x_slack_scale : float or ndarray (nx,), optional

    Returns
    -------
    Ac, L, l0, U, u0, kinds, channels
        Rows l0 + L p <= Ac z <= u0 + U p, what each row is and its channel
        (input, output or state; for a slack row, the channel of its signal).
    """
    nV = Nu * nu
    shift = np.asarray(shift, dtype=float)
    if shift.shape not in ((nu, npar), (nV, npar)):
        raise QPDefinitionError(f"shift must be {nu} x {npar} or {nV} x {npar}, got shape {shift.shape}")
    shifts = np.tile(shift, (Nu, 1)) if shift.shape[0] == nu else shift
    shift_k = [shifts[k * nu:(k + 1) * nu] for k in range(Nu)]
    rows = []  # (a, Lrow, Urow, lo, hi, kind, channel)
    if c.u_min is not None or c.u_max is not None:
        umin = c.u_min if c.u_min is not None else np.full(nu, -np.inf)
        umax = c.u_max if c.u_max is not None else np.full(nu, np.inf)
        for k in range(Nu):
            for j in range(nu):
                a = np.zeros(nz); a[k * nu + j] = 1.0
                rows.append((a, -shift_k[k][j], -shift_k[k][j], umin[j], umax[j], RowKind.AMPLITUDE, j))
    if c.has_rate:
        dmin = c.du_min if c.du_min is not None else np.full(nu, -np.inf)
        dmax = c.du_max if c.du_max is not None else np.full(nu, np.inf)
        for k in range(Nu):
            for j in range(nu):
                a = np.zeros(nz); a[k * nu + j] = 1.0
                Lrow = np.zeros(npar)
                if k == 0:
                    Lrow[i_up.start + j] = 1.0
                    Lrow -= shift_k[0][j]
                else:
                    a[(k - 1) * nu + j] = -1.0
                    Lrow -= shift_k[k][j] - shift_k[k - 1][j]
                rows.append((a, Lrow, Lrow.copy(), dmin[j], dmax[j], RowKind.RATE_FIRST if k == 0 else RowKind.RATE,
                             j))
    offset = nV
    for G, base, lo_b, hi_b, n, scale, kmax, kmin in (
            (GV, Ybase, c.y_min, c.y_max, ny, slack_scale, RowKind.Y_MAX, RowKind.Y_MIN),
            (GX, Xbase, c.x_min, c.x_max, None, x_slack_scale, RowKind.X_MAX, RowKind.X_MIN)):
        if G is None:
            continue
        if n is None:                     # the states: as many as the state bounds have entries
            n = (c.x_min if c.x_min is not None else c.x_max).size
        lo = lo_b if lo_b is not None else np.full(n, -np.inf)
        hi = hi_b if hi_b is not None else np.full(n, np.inf)
        sc = np.broadcast_to(np.asarray(scale, dtype=float), (n,))
        zero = np.zeros(npar)
        for row in range(G.shape[0]):
            j = row % n
            if np.isfinite(hi[j]):
                a = np.zeros(nz); a[:nV] = G[row]
                if c.soft:
                    a[offset + j] = -sc[j]
                rows.append((a, zero, -base[row], -np.inf, hi[j], kmax, j))
            if np.isfinite(lo[j]):
                a = np.zeros(nz); a[:nV] = G[row]
                if c.soft:
                    a[offset + j] = sc[j]
                rows.append((a, -base[row], zero, lo[j], np.inf, kmin, j))
        if c.soft:
            for j in range(n):
                a = np.zeros(nz); a[offset + j] = 1.0
                rows.append((a, zero, zero, 0.0, np.inf, RowKind.SLACK, j))
            offset += n
    nc = len(rows)
    Ac = np.array([r[0] for r in rows]).reshape(nc, nz)
    L = np.array([r[1] for r in rows]).reshape(nc, npar)
    U = np.array([r[2] for r in rows]).reshape(nc, npar)
    l0 = np.array([r[3] for r in rows], dtype=float)
    u0 = np.array([r[4] for r in rows], dtype=float)
    return Ac, L, l0, U, u0, [r[5] for r in rows], [r[6] for r in rows]


def cumulative_rows(c, Nu, npar, i_up, nu=1):
    """Rows of a QP in the moves ΔU = [Δu(t); ...; Δu(t+Nu-1)] (nu each, time-major) of Clarke's GPC.

    Rate rows bound each move; amplitude rows bound u_l(t+k) = u_l(t-1) + Σ_{i<=k} Δu_l(t+i),
    so their bounds carry ``-u_l(t-1)`` from p (index ``i_up + l``); the first is kind
    :attr:`RowKind.AMPLITUDE` (it bounds the first move alone), the others
    :attr:`RowKind.CUMULATIVE`.

    Returns
    -------
    Ac, L, l0, U, u0, kinds, channels
        As :func:`constraint_rows` (the channel of a row is its input).
    """
    nz = Nu * nu
    rows = []
    if c.has_rate:
        for k in range(Nu):
            for l in range(nu):
                lo = c.du_min[l] if c.du_min is not None else -np.inf
                hi = c.du_max[l] if c.du_max is not None else np.inf
                a = np.zeros(nz); a[k * nu + l] = 1.0
                rows.append((a, np.zeros(npar), lo, hi, RowKind.RATE_FIRST if k == 0 else RowKind.RATE, l))
    if c.u_min is not None or c.u_max is not None:
        for k in range(Nu):
            for l in range(nu):
                lo = c.u_min[l] if c.u_min is not None else -np.inf
                hi = c.u_max[l] if c.u_max is not None else np.inf
                a = np.zeros(nz); a[l:(k + 1) * nu:nu] = 1.0
                Lr = np.zeros(npar); Lr[i_up + l] = -1.0
                rows.append((a, Lr, lo, hi, RowKind.AMPLITUDE if k == 0 else RowKind.CUMULATIVE, l))
    nc = len(rows)
    Ac = np.array([r[0] for r in rows]).reshape(nc, nz)
    L = np.array([r[1] for r in rows]).reshape(nc, npar)
    l0 = np.array([r[2] for r in rows], dtype=float)
    u0 = np.array([r[3] for r in rows], dtype=float)
    return Ac, L, l0, L.copy(), u0, [r[4] for r in rows], [r[5] for r in rows]
