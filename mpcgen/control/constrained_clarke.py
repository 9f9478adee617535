"""Clarke's GPC with input-rate and amplitude bounds, as the same dense QP.

The decision variable is ΔU = [Δu(t) ... Δu(t+Nu-1)] (Kobayashi et al. 1999, eq 41 with
Δu bounded); the prediction Ŷ = G ΔU + f has the free response
f_j = F_j y(t) + Γ_j Δu(t-1) (C = 1), so the QP is

    min ½ ΔUᵀ(GᵀG + λI)ΔU + (Gᵀ(f - R))ᵀΔU
    s.t. Δu_min <= Δu(t+k) <= Δu_max,
         u_min <= u(t-1) + Σ_{i<=k} Δu(t+i) <= u_max   (k = 0 .. Nu-1; held after Nu)

with p = [y(t), y(t-1), ...; Δu(t-1), Δu(t-2), ...; r(t+N1) ... r(t+N2); u(t-1)].
With no active constraint the first move is Clarke's law.  Only C = 1 (both
papers' choice) is supported here.
"""

from __future__ import annotations

import numpy as np

from ..choices import DEFAULT_QP_BACKEND
from ..errors import QPDefinitionError
from ..qp.dense import DenseQP, ParameterLayout, Segment
from ..qp.rows import Constraints, cumulative_rows
from .base import Controller, QPControllerMixin
from .clarke import ClarkeGPC

__all__ = ["clarke_qp", "ConstrainedClarkeGPC"]


def clarke_qp(c, constraints=None):
    """The dense QP of a :class:`ClarkeGPC` (with Δ, C = 1) and optional Δu / u bounds.

    Returns
    -------
    DenseQP
        Parameter segments ``yhist`` (y(t), y(t-1), ...), ``vhist`` (Δu(t-1), ...),
        ``R`` (r(t+N1) ... r(t+N2)) and ``u_prev``.
    """
    if not isinstance(c, ClarkeGPC):
        raise QPDefinitionError(f"clarke_qp needs a ClarkeGPC, got {type(c).__name__}")
    if not c.integrate:
        raise QPDefinitionError("the constrained Clarke GPC is built on the Δu form (integrate=True)")
    if c.C_poly.size != 1 or c.C_poly[0] != 1:
        raise QPDefinitionError("the constrained Clarke GPC supports C(z^-1) = 1 only")
    cons = (constraints or Constraints()).normalised(1, 1)
    if cons.has_output:
        raise QPDefinitionError("output bounds are not supported for Clarke's GPC; use the optimal GPC or MPC")
    G = c.G
    rows, Nu = G.shape
    nF = max(F.size for F in c.F)
    nG = max(Gm.size for Gm in c.Gamma)
    Fm = np.zeros((rows, nF))
    Gm = np.zeros((rows, nG))
    for i, (F, Gam) in enumerate(zip(c.F, c.Gamma)):
        Fm[i, :F.size] = F
        Gm[i, :Gam.size] = Gam
    layout = ParameterLayout((
        Segment("yhist", tuple(f"y(t-{i})" for i in range(nF))),
        Segment("vhist", tuple(f"du(t-{i + 1})" for i in range(nG))),
        Segment("R", tuple(f"r(t+{j})" for j in range(c.N1, c.N2 + 1)), repeat=rows),
        Segment("u_prev", ("u(t-1)",)),
    ))
    npar = layout.size
    H = G.T @ G + c.lam * np.eye(Nu)
    Fq = np.zeros((Nu, npar))
    Fq[:, layout.slice("yhist")] = G.T @ Fm
    Fq[:, layout.slice("vhist")] = G.T @ Gm
    Fq[:, layout.slice("R")] = -G.T
    Ac, Lm, l0, Um, u0, kinds, chans = cumulative_rows(cons, Nu, npar, layout.slice("u_prev").start)
    return DenseQP(H, Fq, np.zeros(Nu), Ac, Lm, l0, Um, u0, layout=layout,
                   z_names=[f"du(t+{k})" for k in range(Nu)], row_kinds=kinds, row_channels=chans, n_moves=Nu,
                   constraints=cons)


class ConstrainedClarkeGPC(QPControllerMixin, Controller):
    """Clarke's GPC with Δu and amplitude bounds, solved as a QP each sample.

    Parameters
    ----------
    c : ClarkeGPC
        With Δ (``integrate=True``) and C = 1.
    constraints : Constraints
        ``u_min``/``u_max`` and ``du_min``/``du_max`` (scalars: SISO).
    solver : str, optional
        QP backend, ``"mpcgen"`` (mpcgen's own exact solver) by default.

    Attributes
    ----------
    qp : DenseQP
    measures, horizon
        ``"output"`` and N2: :meth:`step` reads r(t) ... r(t+N2).
    """

    kind = "clarke_qp"
    measures = "output"

    def qp_input(self, z, p):
        """The input this controller applies for the QP answer z at p, before its clamp: u(t-1) + du(t)."""
        return np.asarray(p, dtype=float)[self.qp.layout.slice("u_prev")] + np.asarray(z, dtype=float)[:1]

    def __init__(self, c, constraints, solver=DEFAULT_QP_BACKEND):
        self.c = c
        self.sys = c.sys
        self.qp = clarke_qp(c, constraints)
        self.solver_name = solver
        self.horizon = c.N2
        self.reset()

    def reset(self):
        """Zero past outputs and moves; the next QP starts cold."""
        super().reset()
        self._y = np.zeros(self.qp.layout.segment("yhist").size)
        self._v = np.zeros(self.qp.layout.segment("vhist").size)
        self.u_prev = 0.0
        self.forget_warm_start()

    def numeric_state(self):
        """The histories of y and of the moves, and the last input."""
        return [self._y, self._v, self.u_prev]

    def _step(self, meas, window):
        """u(t) = u(t-1) + Δu(t) of the QP's first move, clamped to the bounds."""
        y = float(meas[0])
        self._y = np.concatenate([[y], self._y[:-1]]) if self._y.size else self._y
        p = self.qp_parameter(yhist=self._y, vhist=self._v, R=window[self.c.N1:self.c.N2 + 1, 0],
                              u_prev=[self.u_prev])
        z, info = self.solve_qp(p)
        cons = self.qp.constraints
        if info["solved"]:
            u = float(cons.clip_input([self.u_prev + z[0]])[0])
        else:                      # the best input at hand: rate, then amplitude bounds
            u = float(cons.clip_fallback([self.u_prev + z[0]], [self.u_prev])[0])
        du = u - self.u_prev
        self._v = np.concatenate([[du], self._v[:-1]]) if self._v.size else self._v
        self.u_prev = u
        self.last_info = info
        return np.array([u])

    def gains(self):
        """The unconstrained law's gains and the size of the QP."""
        return {**self.c.gains(), **self.qp_gains()}

    def to_ir(self):
        """The IR of the QP controller (:func:`mpcgen.codegen.ir_qp.clarke_qp_ir`)."""
        from ..codegen.ir_qp import clarke_qp_ir

        return clarke_qp_ir(self)
