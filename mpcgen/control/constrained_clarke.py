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

MIMO (the matrix-polynomial GPC of :class:`~mpcgen.control.clarke.ClarkeGPC`): ΔU stacks the
nu moves of each step (time-major), the weights are Δ = diag(δ) per output and Λ = diag(λ) per
input, the histories in p are per output (y) and per input (Δu), each newest first, and the
bounds are per input.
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
    """The dense QP of a :class:`ClarkeGPC` (with Δ, C = 1; SISO or MIMO) and optional Δu / u bounds.

    The decision variable is ΔU = [Δu(t); ...; Δu(t+Nu-1)] (nu each, time-major), the cost
    ½ ΔUᵀ(GᵀΔG + Λ)ΔU + (GᵀΔ(f - R))ᵀΔU with δ per output and λ per input.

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
    nu, ny = c.nu, c.ny
    cons = (constraints or Constraints()).normalised(nu, ny)
    if cons.has_output:
        raise QPDefinitionError("output bounds are not supported for Clarke's GPC; use the optimal GPC or MPC")
    G = c.G
    rows, nz = G.shape
    Nu, steps = c.Nu, c.N2 - c.N1 + 1
    nF = max(F.size for per in c.F_rows for F in per)
    nG = max(Gm.size for per in c.Gamma_rows for row in per for Gm in row)
    Fm = np.zeros((rows, ny * nF))
    Gm = np.zeros((rows, nu * nG))
    for s in range(steps):
        for i in range(ny):
            F = c.F_rows[i][s]
            Fm[s * ny + i, i * nF:i * nF + F.size] = F
            for l in range(nu):
                Gam = c.Gamma_rows[i][l][s]
                Gm[s * ny + i, l * nG:l * nG + Gam.size] = Gam
    if c.siso:
        ynames, unames = ["y"], ["u"]
        rnames = tuple(f"r(t+{j})" for j in range(c.N1, c.N2 + 1))
    else:
        ynames = list(c.sys.output_names) if c.sys is not None else [f"y{i}" for i in range(ny)]
        unames = list(c.sys.input_names) if c.sys is not None else [f"u{l}" for l in range(nu)]
        rnames = tuple(f"r(t+{j})[{n}]" for j in range(c.N1, c.N2 + 1) for n in ynames)
    layout = ParameterLayout((
        Segment("yhist", tuple(f"{n}(t-{k})" for n in ynames for k in range(nF))),
        Segment("vhist", tuple(f"d{n}(t-{k + 1})" for n in unames for k in range(nG))),
        Segment("R", rnames, repeat=steps),
        Segment("u_prev", tuple(f"{n}(t-1)" for n in unames)),
    ))
    npar = layout.size
    d = np.tile(c.deltas, steps)                     # Δ of the cost (δ per output)
    sd = np.sqrt(d)
    Gw = sd[:, None] * G
    H = Gw.T @ Gw + np.diag(np.tile(c.lams, Nu))
    Fq = np.zeros((nz, npar))
    Fq[:, layout.slice("yhist")] = G.T @ (d[:, None] * Fm)
    Fq[:, layout.slice("vhist")] = G.T @ (d[:, None] * Gm)
    Fq[:, layout.slice("R")] = -(G.T * d[None, :])
    Ac, Lm, l0, Um, u0, kinds, chans = cumulative_rows(cons, Nu, npar, layout.slice("u_prev").start, nu)
    znames = [f"du(t+{k})" for k in range(Nu)] if c.siso else [f"d{n}(t+{k})" for k in range(Nu) for n in unames]
    return DenseQP(H, Fq, np.zeros(nz), Ac, Lm, l0, Um, u0, layout=layout,
                   z_names=znames, row_kinds=kinds, row_channels=chans, n_moves=Nu,
                   constraints=cons)


class ConstrainedClarkeGPC(QPControllerMixin, Controller):
    """Clarke's GPC with Δu and amplitude bounds, solved as a QP each sample.

    Parameters
    ----------
    c : ClarkeGPC
        With Δ (``integrate=True``) and C = 1.
    constraints : Constraints
        ``u_min``/``u_max`` and ``du_min``/``du_max`` (one value for every input or one per input).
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
        return np.asarray(p, dtype=float)[self.qp.layout.slice("u_prev")] + np.asarray(z, dtype=float)[:self.c.nu]

    @property
    def nu(self):
        """Number of inputs (of the law's model)."""
        return self.c.nu

    @property
    def ny(self):
        """Number of outputs (of the law's model)."""
        return self.c.ny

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
        lay = self.qp.layout
        self._y = np.zeros((self.c.ny, lay.segment("yhist").size // self.c.ny))
        self._v = np.zeros((self.c.nu, lay.segment("vhist").size // self.c.nu))
        self.u_prev = np.zeros(self.c.nu)
        self.forget_warm_start()

    def numeric_state(self):
        """The histories of y and of the moves, and the last input."""
        return [self._y, self._v, self.u_prev]

    def _step(self, meas, window):
        """u(t) = u(t-1) + Δu(t) of the QP's first moves, clamped to the bounds."""
        y = np.asarray(meas, dtype=float).reshape(self.c.ny, 1)
        self._y = np.concatenate([y, self._y[:, :-1]], axis=1) if self._y.shape[1] else self._y
        p = self.qp_parameter(yhist=self._y.reshape(-1), vhist=self._v.reshape(-1),
                              R=window[self.c.N1:self.c.N2 + 1].reshape(-1), u_prev=self.u_prev)
        z, info = self.solve_qp(p)
        cons = self.qp.constraints
        nu = self.c.nu
        if info["solved"]:
            u = cons.clip_input(self.u_prev + z[:nu])
        else:                      # the best input at hand: rate, then amplitude bounds
            u = cons.clip_fallback(self.u_prev + z[:nu], self.u_prev)
        u = np.asarray(u, dtype=float).reshape(nu)
        du = u - self.u_prev
        self._v = np.concatenate([du[:, None], self._v[:, :-1]], axis=1) if self._v.shape[1] else self._v
        self.u_prev = u
        self.last_info = info
        return u.copy()

    def gains(self):
        """The unconstrained law's gains and the size of the QP."""
        return {**self.c.gains(), **self.qp_gains()}

    def to_ir(self):
        """The IR of the QP controller (:func:`mpcgen.codegen.ir_qp.clarke_qp_ir`)."""
        from ..codegen.ir_qp import clarke_qp_ir

        return clarke_qp_ir(self)
