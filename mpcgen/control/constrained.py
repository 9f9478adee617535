"""Input-constrained optimal GPC as a dense QP, and the saturation alternatives.

The cost of the optimal GPC (Kobayashi et al. 1999, eq 3) over the free moves V
(U = M V: the moves after the control horizon Nu are held) is

    J = ||G1 M V + G2 x - R||^2 + ||U - Ubar||^2_lambda

so H = Mᵀ(G1ᵀG1 + Λ)M and f = Mᵀ(G1ᵀ(G2 x - R) - Λ 1 Tu r(t+N)); with no
active constraint -H⁻¹f is the closed-form U* and the first move the law
u = Φ R - F x of eqs 19-24.

The applied input is u(t) = V_0 + J~ σ(t) (the 2-DOF integrator of section
2.3), so the bounds on the applied input become bounds on V_0 shifted by J~ σ.
To keep the integrator acting on model error only, mpcgen feeds back what the
constraints changed: σ(t+1) = σ(t) + (r - y - h) - E~ (x(t+1) - x(t)) +
E~ B (u(t) - u_lin(t)), u_lin = Φ R - F x + J~ σ.  Without active constraints
the correction is zero (the paper's integrator); with active constraints and
no model error σ stays 0 (derivation: the increment of the paper's σ is
E~ B (u_lin - u)).

A prediction consistent with the disturbance (issue 22).  The cost above is
the paper's and stays as it is: without an active row the QP is the
closed-form law, so a bound that is never reached changes nothing.  Its plan
V* = -H⁻¹(F p + f0) is not what the loop does under an unmeasured constant
disturbance, though: the model has no disturbance (σ carries the
compensation), so at a disturbed steady state (y = r, u = u_s) the plan's
inputs V*_k + J~ σ and outputs G1 M V* + G2 x drift away from u_s and r, and a
bound between the two held the loop off its set point.  The rows therefore
use the same model with a constant disturbance estimate, x(t+1) = A x + B u +
ŵ, y = C x + v̂: the Kalman innovation e = y - C x^ (ŵ = K e, v̂ = e, eq 37
with e held) or, with the state measured, w = x(t) - A x(t-1) - B u(t-1)
(ŵ = w, v̂ = 0); both are zero at the first sample after a reset.  With it the same cost has the plan V_d* = V* + Z d̂,

    Z = -H_v⁻¹ Mᵀ (G1ᵀ Y_d - Λ 1 U_d),

where Y_d = [C (I + ... + A^(d+i-1)) W + V]_i is the estimate's effect on
y(t+d+i) and U_d its effect on the steady input of eq 18,
[[A - I, B]; [C, 0]] [x_s; u_s] = [-ŵ; r - v̂] (:func:`disturbance_prediction`).
The rows bound the inputs u(t) = V_0 + J~ σ (the applied one) and
u(t+k) = V_k + (M Z d̂)_k, k >= 1 (the disturbed plan's, shifted by V - V*),
and the outputs Y = G1 u + G2 x + Y_d d̂ those inputs give.  At a disturbed
steady state the estimate is exact, V_d* = 1 u_s and Y = 1 r (the cost of
V_d* is zero), so a bound the steady state keeps is inactive there and the
integrator reaches the set point; without a disturbance d̂ = 0 and σ = 0 and
the rows are the paper's (the same solution sample by sample).  Without the
integrator the law is not offset-free and the rows keep the model alone.

Parameter vector p = [x (nx); R (ny (N-d+1)); u(t-1) (nu, with rate bounds);
σ (ny, with the integrator); e (ny, with the integrator and the Kalman
predictor) or w (nx, with the integrator and the state measured)].

Alternatives engineers use instead (textbook of Kosaka 2015, section 3.1
"anti-windup"): the unconstrained law followed by saturation, with the paper's
integrator winding up, with conditional integration (σ frozen while the input
saturates) or with back-calculation (σ corrected by K_b (u_sat - u_lin),
K_b = E~ B by default, which makes it the same model-consistent correction).

Runtime conflicts: when u(t-1) lies so far outside the amplitude bounds that
the first move cannot satisfy both, the amplitude bounds win and the first
rate bound is relaxed to the nearest amplitude bound; :attr:`last_info`
reports ``rate_relaxed``.
"""

from __future__ import annotations

import numpy as np

from ..choices import DEFAULT_QP_BACKEND
from ..errors import QPDefinitionError
from ..qp.dense import DenseQP, ParameterLayout, Segment
from ..qp.rows import Constraints, constraint_rows, hold_matrix, soft_slack_terms
from .base import FLOAT_LIMIT, Controller, QPControllerMixin
from .ogpc import OptimalGPC

__all__ = ["ogpc_qp", "disturbance_prediction", "estimate_limit", "ConstrainedOGPC", "SaturatedOGPC"]


def estimate_limit(precision):
    """The largest disturbance estimate the QP takes: 1e154 in double, 1e19 in float (about the root of the range).

    Beyond it the products in the rows' bounds could overflow, differently in the C and in Python,
    so an estimate beyond it is an overflow: the controller resets (:meth:`Controller.checked`).
    """
    return 1e19 if precision == "float" else 1e154


def disturbance_prediction(g, dist):
    """What a constant disturbance estimate does to the predicted outputs and to the steady input.

    The estimate of the module docstring: the Kalman innovation e(t) = y(t) - C x^(t)
    (``dist = "e"``: state disturbance w^ = K e, output disturbance v^ = e) or the one-step
    state prediction error w(t) = x(t) - A x(t-1) - B u(t-1) (``dist = "w"``: w^ = w, v^ = 0),
    held constant over the horizon in x(t+1) = A x + B u + w^, y = C x + v^.

    Parameters
    ----------
    g : OptimalGPC
    dist : {"e", "w"}

    Returns
    -------
    Yd : ndarray, shape (ny (N-d+1), ny or nx)
        Predicted outputs y(t+d) ... y(t+N) per unit of the estimate: block i is
        C (I + A + ... + A^(d+i-1)) W + V (W, V: the maps to w^ and v^).
    Ud : ndarray, shape (nu, ny or nx)
        Change of the steady input that holds y = r: [x_s; u_s] = [[A - I, B]; [C, 0]]^-1
        [-w^; r - v^] (Kobayashi et al. 1999, eq 18, with the disturbance).
    """
    sysd = g.sys
    A, B, C = sysd.A, sysd.B, sysd.C
    nx, nu, ny = sysd.nx, sysd.nu, sysd.ny
    if dist == "e":
        W, V = g.observer.K, np.eye(ny)
    elif dist == "w":
        W, V = np.eye(nx), np.zeros((ny, nx))
    else:
        raise QPDefinitionError(f"the disturbance estimate must be 'e' (innovation) or 'w' (state error), got {dist!r}")
    blocks, acc, Ak = [], np.zeros((nx, nx)), np.eye(nx)
    for j in range(1, g.N + 1):                 # acc = I + A + ... + A^(j-1), the sum for y(t+j)
        acc = acc + Ak
        Ak = Ak @ A
        if j >= g.d:
            blocks.append(C @ acc @ W + V)
    Msys = np.block([[A - np.eye(nx), B], [C, np.zeros((ny, nu))]])
    T = np.linalg.solve(Msys, np.vstack([-W, -V]))
    return np.vstack(blocks), T[nx:]


def ogpc_qp(g, constraints=None, Nu=None):
    """The dense QP of an :class:`OptimalGPC` with optional constraints.

    Parameters
    ----------
    g : OptimalGPC
    constraints : Constraints, optional
    Nu : int, optional
        Control horizon (free moves), N - d + 1 by default.

    Returns
    -------
    DenseQP
        Decision z = [V; s~] (s~: one scaled output slack per output channel
        when output bounds are given, see :func:`mpcgen.qp.rows.soft_slack_terms`).
    """
    sysd = g.sys
    nu, ny = sysd.nu, sysd.ny
    L = g.L
    Nu = L if Nu is None else int(Nu)
    if not 1 <= Nu <= L:
        raise QPDefinitionError(f"control horizon Nu must be in 1..{L}, got {Nu}")
    c = (constraints or Constraints()).normalised(nu, ny)
    if c.window is not None:
        raise QPDefinitionError("a window of output bounds is supported by linear MPC only; the optimal GPC bounds "
                                "every predicted output")
    if c.soft_weight == "auto":
        raise QPDefinitionError("soft_weight = 'auto' is supported by linear MPC only; give the optimal GPC a number")
    M = hold_matrix(L, Nu, nu)
    G1, G2 = g.G1, g.G2
    Lam = np.kron(np.eye(L), g.lam)
    ones = np.kron(np.ones((L, 1)), np.eye(nu))
    nV = Nu * nu
    ns = ny if (c.has_output and c.soft) else 0
    nz = nV + ns
    # parameter layout
    segments = [Segment("x", tuple(f"x[{n}]" for n in sysd.state_names)),
                Segment("R", tuple(f"r(t+{g.d + i})[{n}]" for i in range(L) for n in sysd.output_names), repeat=L)]
    if c.has_rate:
        segments.append(Segment("u_prev", tuple(f"u(t-1)[{n}]" for n in sysd.input_names)))
    dist = None
    if g.Jtilde is not None:
        segments.append(Segment("sigma", tuple(f"sigma[{n}]" for n in sysd.output_names)))
        dist = "e" if g.observer is not None else "w"
        segments.append(Segment(dist, tuple(f"e[{n}]" for n in sysd.output_names) if dist == "e"
                                else tuple(f"w[{n}]" for n in sysd.state_names)))
    layout = ParameterLayout(tuple(segments))
    npar = layout.size
    i_x, i_R = layout.slice("x"), layout.slice("R")
    i_up = layout.slice("u_prev") if c.has_rate else None
    i_sig = layout.slice("sigma") if g.Jtilde is not None else None
    # cost
    Hv = M.T @ (G1.T @ G1 + Lam) @ M
    H = np.zeros((nz, nz))
    H[:nV, :nV] = Hv
    F = np.zeros((nz, npar))
    F[:nV, i_x] = M.T @ G1.T @ G2
    F[:nV, i_R] = -M.T @ G1.T
    F[:nV, i_R.start + (L - 1) * ny: i_R.stop] += -M.T @ Lam @ ones @ g.Tu
    f0 = np.zeros(nz)
    slack_scale = 1.0
    if ns:
        h_ss, f_s, slack_scale = soft_slack_terms(np.max(np.diag(Hv)), c.soft_weight, G1 @ M, ny)
        H[nV:, nV:] = h_ss * np.eye(ns)
        f0[nV:] = f_s
    # the predicted applied inputs u(t+k) = V_k + S_k p and outputs Y = G1 M V + Ybase p of the rows (module
    # docstring, "A prediction consistent with the disturbance"): S_0 = J~ sigma, S_k = Z_k dist for k >= 1
    S = np.zeros((nu * L, npar))
    Ybase = np.zeros((ny * L, npar))
    Ybase[:, i_x] = G2
    if i_sig is not None:
        i_dist = layout.slice(dist)
        Yd, Ud = disturbance_prediction(g, dist)
        Hv_inv = np.linalg.inv(Hv)
        Z = -Hv_inv @ M.T @ (G1.T @ Yd - Lam @ ones @ Ud)     # the plan's shift V_d* - V* per unit of dist
        S[:, i_dist] = M @ Z
        S[:nu, i_dist] = 0.0
        S[:nu, i_sig] = g.Jtilde
        Ybase[:, i_dist] = Yd
        Ybase += G1 @ S
    Ac, Lm, l0, Um, u0, kinds, chans = constraint_rows(c, Nu, nu, ny, nz, npar, i_up, S[:nV],
                                                       G1 @ M if c.has_output else None,
                                                       Ybase if c.has_output else None, slack_scale)
    # with the 2-DOF integrator the moves are V, the input less the integrator's part: u = V + J~ sigma
    vname = "V" if g.Jtilde is not None else "u"
    z_names = [f"{vname}(t+{k})[{n}]" for k in range(Nu) for n in sysd.input_names] + \
        [f"slack[{n}]" for n in sysd.output_names][:ns]
    try:
        return DenseQP(H, F, f0, Ac, Lm, l0, Um, u0, layout=layout, z_names=z_names, row_kinds=kinds,
                       row_channels=chans, n_moves=nV, constraints=c)
    except QPDefinitionError as exc:
        raise QPDefinitionError(f"{exc}: the input weight lambda = {np.diag(g.lam).tolist()} does not make "
                                "the QP strictly convex; use lambda > 0") from None


class _IntegratingLaw(Controller):
    """The sample-by-sample bookkeeping shared by the constrained and saturated laws.

    Each sample: measurement (observer), integrator update from the stored past
    (with a correction for the constraints), applied input from the subclass,
    then the stored past and the observer prediction with the applied input.
    """

    def __init__(self, g):
        if not isinstance(g, OptimalGPC):
            raise QPDefinitionError(f"{type(self).__name__} needs an OptimalGPC, got {type(g).__name__}")
        self.g = g
        self.sys = g.sys
        self.N = g.N
        self.horizon = g.N

    @property
    def measures(self):
        """As the optimal GPC it wraps: the state, or the output with the Kalman predictor."""
        return self.g.measures

    def reset(self, x0=None):
        """Reset the integrator, the estimate and the previous input."""
        super().reset()
        self.g.reset(x0)
        self.sigma = np.zeros(self.g.sys.ny)
        self.u_prev = np.zeros(self.g.sys.nu)
        self._prev = None
        self._correction = np.zeros(self.g.sys.ny)

    def _step(self, meas, r):
        """One sample: observer, integrator, input (QP or saturated law)."""
        g = self.g
        x, y = g.state_and_output(meas)
        R = r[g.d:].reshape(-1)
        if g.Jtilde is not None and self._prev is not None:
            self.sigma = self.sigma + self._sigma_increment(x)
        u_lin = g.Phi @ R - g.F @ x + (g.Jtilde @ self.sigma if g.Jtilde is not None else 0.0)
        u, info = self._input(x, y, R, u_lin)
        if g.Jtilde is not None:
            self._prev = (x.copy(), y.copy(), r[0].copy(), g.h(r[0], R))
            self._after(u, u_lin)
        if g.observer is not None:
            g.xhat = g.observer.predict(x, u, y)
        info["u_lin"] = u_lin
        self.last_info = info
        self.u_prev = u.copy()
        return u

    def numeric_state(self):
        """sigma, the estimate, the stored past, the constraint correction and the last input."""
        return [self.sigma, self.g.xhat, self._correction, self.u_prev] + list(self._prev or ())

    def _sigma_increment(self, x):
        g = self.g
        x_prev, y_prev, r_prev, h_prev = self._prev
        return (r_prev - y_prev - h_prev) - g.Etilde @ (x - x_prev) + self._correction

    def _after(self, u, u_lin):
        self._correction = np.zeros(self.g.sys.ny)


class ConstrainedOGPC(QPControllerMixin, _IntegratingLaw):
    """The optimal GPC with input (and soft output) constraints, solved as a QP each sample.

    Parameters
    ----------
    g : OptimalGPC
        The unconstrained design (gains, observer, integrator).
    constraints : Constraints
    Nu : int, optional
        Control horizon.
    solver : str, optional
        QP backend (see :mod:`mpcgen.qp.backends`); ``"mpcgen"`` (mpcgen's own exact solver) by default.

    Attributes
    ----------
    qp : DenseQP
    last_info : dict
        Of the last :meth:`step`: ``status``, ``iterations``, ``active`` (number
        of active rows), ``rate_relaxed``, ``solved``, ``u_lin`` (the
        unconstrained law).
    """

    kind = "ogpc_qp"

    def __init__(self, g, constraints, Nu=None, solver=DEFAULT_QP_BACKEND):
        super().__init__(g)
        self.qp = ogpc_qp(g, constraints, Nu)
        self.solver_name = solver
        self.reset()

    def reset(self, x0=None):
        """Reset the integrator, the estimate and the previous input; the next QP starts cold."""
        super().reset(x0)
        self.forget_warm_start()

    def parameter(self, x, R, sigma, dist=None):
        """The QP parameter vector p at a state, future set points, integrator state and disturbance estimate.

        ``dist`` is the innovation e(t) (Kalman predictor) or the state prediction error w(t)
        (state measured) of :func:`disturbance_prediction`; zero when omitted.
        """
        layout = self.qp.layout
        est = next((n for n in ("e", "w") if n in layout), None)
        values = {} if est is None or dist is None else {est: dist}
        return self.qp_parameter(x=x, R=R, u_prev=self.u_prev if "u_prev" in layout else None,
                                 sigma=sigma if "sigma" in layout else None, **values)

    def disturbance_estimate(self, x, y):
        """The QP's disturbance estimate at this sample (:func:`disturbance_prediction`), None without it.

        e(t) = y(t) - C x^(t) with the Kalman predictor; w(t) = x(t) - A x(t-1) - B u(t-1) with the
        state measured.  Both are zero at the first sample after a reset, so that a measurement
        that overflowed the previous sample does not enter the QP of the fresh controller.
        """
        layout, sysd = self.qp.layout, self.g.sys
        if "e" not in layout and "w" not in layout:
            return None
        if self._prev is None:
            return np.zeros(sysd.ny if "e" in layout else sysd.nx)
        if "e" in layout:
            return y - sysd.C @ x
        return x - sysd.A @ self._prev[0] - sysd.B @ self.u_prev

    def qp_input(self, z, p):
        """The input this controller applies for the QP answer z at p, before its clamp: V(t) + J~ sigma."""
        u = np.asarray(z, dtype=float)[:self.g.sys.nu]
        if "sigma" in self.qp.layout:
            u = u + self.g.Jtilde @ np.asarray(p, dtype=float)[self.qp.layout.slice("sigma")]
        return u

    def _input(self, x, y, R, u_lin):
        g = self.g
        dist = self.disturbance_estimate(x, y)
        z, info = self.solve_qp(self.parameter(x, R, self.sigma, dist))
        limit = estimate_limit("float" if self.numeric_limit <= FLOAT_LIMIT else "double")
        if dist is not None and self.qp.nc and not np.all(np.abs(dist) <= limit):
            info["status"] = "invalid"     # an overflow of the estimate: Controller.checked resets
        u = z[:g.sys.nu] + (g.Jtilde @ self.sigma if g.Jtilde is not None else 0.0)
        if not info["solved"]:     # the best input at hand: rate, then amplitude bounds
            return self.qp.constraints.clip_fallback(u, self.u_prev), info
        return self.qp.constraints.clip_input(u), info

    def _after(self, u, u_lin):
        # what the constraints changed, fed back so that σ only integrates model error
        self._correction = self.g.Etilde @ self.g.sys.B @ (u - u_lin)

    def gains(self):
        """The unconstrained law's gains and the size of the QP."""
        return {**self.g.gains(), "limit_handling": "qp", **self.qp_gains()}

    def to_ir(self):
        """The IR of the QP controller (:func:`mpcgen.codegen.ir_qp.ogpc_qp_ir`)."""
        from ..codegen.ir_qp import ogpc_qp_ir

        return ogpc_qp_ir(self)


class SaturatedOGPC(_IntegratingLaw):
    """The unconstrained optimal GPC followed by saturation, with optional anti-windup.

    Parameters
    ----------
    g : OptimalGPC
    u_min, u_max : array_like or None
    anti_windup : {"none", "conditional", "back_calculation"}
        ``none``: the paper's integrator as is (it winds up while saturated);
        ``conditional``: σ is frozen after samples where the input saturated;
        ``back_calculation``: σ gets K_b (u_sat - u_lin) added (K_b = E~ B by
        default).
    Kb : array_like, optional
        Back-calculation gain (ny x nu).
    """

    _MODES = {"none": "clip", "conditional": "clip_conditional", "back_calculation": "clip_back_calculation"}

    def __init__(self, g, u_min=None, u_max=None, anti_windup="none", Kb=None):
        super().__init__(g)
        if anti_windup not in self._MODES:
            raise QPDefinitionError(f"anti_windup must be none, conditional or back_calculation, got {anti_windup!r}")
        self.constraints = Constraints(u_min=u_min, u_max=u_max).normalised(g.sys.nu, g.sys.ny)
        self.u_min, self.u_max, self.mode = self.constraints.u_min, self.constraints.u_max, anti_windup
        self.Kb = g.Etilde @ g.sys.B if Kb is None else np.atleast_2d(np.asarray(Kb, dtype=float))
        self.reset()

    def reset(self, x0=None):
        """Reset the integrator, the estimate and the anti-windup memory."""
        super().reset(x0)
        self._frozen = False

    def _sigma_increment(self, x):
        inc = super()._sigma_increment(x)
        return np.zeros_like(inc) if self._frozen else inc

    def qp_input(self, z, p):
        """The input this controller applies for the QP answer z at p, before its clamp: V(t) + J~ sigma."""
        u = np.asarray(z, dtype=float)[:self.g.sys.nu]
        if "sigma" in self.qp.layout:
            u = u + self.g.Jtilde @ np.asarray(p, dtype=float)[self.qp.layout.slice("sigma")]
        return u

    def _input(self, x, y, R, u_lin):
        u = self.constraints.clip_input(u_lin)
        return u, {"saturated": bool(np.any(u != u_lin))}

    def _after(self, u, u_lin):
        saturated = bool(np.any(u != u_lin))
        self._frozen = self.mode == "conditional" and saturated
        self._correction = self.Kb @ (u - u_lin) if self.mode == "back_calculation" \
            else np.zeros(self.g.sys.ny)

    def gains(self):
        """The unconstrained law's gains and the saturation mode."""
        return {**self.g.gains(), "limit_handling": self._MODES[self.mode]}
