"""Linearisation of a model at an operating point, numeric and symbolic.

:func:`linearize` evaluates the CasADi Jacobians of the dynamics ``f`` and the
output map ``h`` at an :class:`~mpcgen.plant.equilibrium.OperatingPoint` and returns
a :class:`~mpcgen.plant.lti.ContinuousLTI` (or :class:`~mpcgen.plant.lti.DiscreteLTI` for a
discrete model): the first-order Taylor expansion in the deviations from the
point.  :func:`symbolic_linearization` gives the same Jacobians as sympy
expressions in the parameters (the fixed operating-point values substituted,
the solved ones kept as symbols), simplified, printable as text or LaTeX.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import sympy as sp

from ..errors import ModelError
from .lti import ContinuousLTI, DiscreteLTI, delayed_discrete, undelayed_part
from .symbolic import matrix_to_sympy

__all__ = ["linearize", "symbolic_linearization", "SymbolicLinearization"]


def _jacobians(model):
    """SX Jacobians A, B, E, C, D, Dw and those of the signals with respect to x, u, w."""
    J = {}
    for name, expr in (("A", model.f), ("C", model.h), ("S", model.s)):
        J[name] = ca.jacobian(expr, model.x)
    for name, expr in (("B", model.f), ("D", model.h), ("Su", model.s)):
        J[name] = ca.jacobian(expr, model.u)
    for name, expr in (("E", model.f), ("Dw", model.h), ("Sw", model.s)):
        J[name] = ca.jacobian(expr, model.w) if model.nw else ca.SX(expr.shape[0], 0)
    return J


def linearize(model, op=None):
    """Linearise a model at an operating point.

    Parameters
    ----------
    model : Model
    op : OperatingPoint, optional
        Where to linearise; the model's default equilibrium when omitted.

    Returns
    -------
    ContinuousLTI or DiscreteLTI
        ``A = df/dx, B = df/du, E = df/dw, C = dh/dx, D = dh/du, Dw = dh/dw`` at
        the point, in deviation variables, with the model's names, units,
        time unit and ``op``.  A model with input dead times
        (:mod:`mpcgen.plant.delay`) gives a continuous system that carries them
        (``input_delays``, the late parts of B and D in ``B_delayed``,
        ``D_delayed``; its ``discretize`` adds the shift registers), and a
        discrete model the system with its registers as the last states.
    """
    if op is None:
        op = model.equilibrium()
    if op.model_name != model.name:
        raise ModelError(f"operating point belongs to model {op.model_name!r}, not {model.name!r}")
    J = _jacobians(model)
    keys = ["A", "B", "C", "D", "E", "Dw"]
    fun = ca.Function("lin", [model.x, model.u, model.w, model.p], [ca.densify(J[k]) for k in keys])
    vals = [np.array(v, dtype=float) for v in fun(op.x, op.u, op.w, model.p_value)]
    kw = dict(state_names=model.state_names, input_names=model.input_names,
              output_names=model.output_names, disturbance_names=model.disturbance_names, op=op,
              state_units=model.state_units, input_units=model.input_units, output_units=model.output_units,
              disturbance_units=model.disturbance_units, time_unit=model.time_unit)
    A, B, C, D, E, Dw = (v.reshape(J[k].shape) for v, k in zip(vals, keys))
    if model.delays:
        Bdel, Ddel = _delayed_columns(model, op)
        if model.time == "discrete":
            Bnow, Dnow = undelayed_part(B, D, Bdel, Ddel, model.delays, model.input_names)
            return delayed_discrete(A, Bnow, C, Dnow, E, Dw, Bdel, Ddel, model.delays, model.Ts, None, kw)
        return ContinuousLTI(A, B, C, D, E, Dw, input_delays=model.delays, B_delayed=Bdel, D_delayed=Ddel, **kw)
    if model.time == "discrete":
        return DiscreteLTI(A, B, C, D, E, Dw, Ts=model.Ts, **kw)
    return ContinuousLTI(A, B, C, D, E, Dw, **kw)


def _delayed_columns(model, op):
    """df/dud and dh/dud at the point (every delayed input at its input's value: u(t - tau) = u in steady state)."""
    fun = ca.Function("lin_delayed", [model.x, model.u, model.ud, model.w, model.p],
                      [ca.densify(ca.jacobian(model.f_delayed, model.ud)),
                       ca.densify(ca.jacobian(model.h_delayed, model.ud))])
    ud = [op.u[model.input_names.index(d.input)] for d in model.delays]
    Bd, Dd = fun(op.x, op.u, ud, op.w, model.p_value)
    k = len(model.delays)
    return np.array(Bd, dtype=float).reshape(model.nx, k), np.array(Dd, dtype=float).reshape(model.ny, k)


class SymbolicLinearization:
    """Jacobians of a model as simplified sympy matrices.

    Attributes
    ----------
    model_name : str
    matrices : dict of str to sympy.Matrix
        ``A, B, C, D, E, Dw`` and, when the model declares signals, ``S``,
        ``Su``, ``Sw`` (their Jacobians with respect to x, u, w).
    symbols : dict of str to sympy.Symbol
        The sympy symbol of every parameter and variable.
    point : dict of str to sympy.Expr
        The substituted values of the fixed operating-point variables.
    names : dict
        Row and column names of each matrix.
    delays : tuple of str
        One line per declared input dead time: the delayed symbol, its input and
        time, and the equations it enters (``B`` and ``D`` are the delay-free
        totals; the delays change where the input arrives, not the point).
    """

    def __init__(self, model_name, matrices, symbols, point, names, time, delays=()):
        self.delays = tuple(delays)
        self.model_name = model_name
        self.matrices = matrices
        self.symbols = symbols
        self.point = point
        self.names = names
        self.time = time

    def __getitem__(self, key):
        return self.matrices[key]

    def entry(self, matrix, row, col):
        """One entry by row and column name, e.g. ``entry("A", "v_a", "z_a")``."""
        rows, cols = self.names[matrix]
        return self.matrices[matrix][list(rows).index(row), list(cols).index(col)]

    def subs(self, values):
        """A copy with symbols replaced, ``values`` mapping names (or Symbols) to expressions."""
        rep = {self.symbols.get(k, k) if isinstance(k, str) else k: v for k, v in values.items()}
        mats = {k: sp.simplify(M.subs(rep)) for k, M in self.matrices.items()}
        return SymbolicLinearization(self.model_name, mats, self.symbols, self.point, self.names, self.time,
                                     self.delays)

    def numeric(self, parameter_values, extra=None):
        """Evaluate every matrix at parameter values (and values of remaining symbols)."""
        rep = {self.symbols[k]: v for k, v in dict(parameter_values, **(extra or {})).items() if k in self.symbols}
        return {k: np.array(M.subs(rep).evalf(), dtype=float) for k, M in self.matrices.items()}

    def _derivative_label(self, matrix, row):
        if matrix in ("A", "B", "E"):
            return f"d(d{row}/dt)" if self.time == "continuous" else f"d({row}+)"
        return f"d{row}"

    def text(self):
        """The nonzero entries, one per line, then the matrices (sympy pretty print)."""
        lines = [f"Symbolic linearisation of {self.model_name}"]
        if self.point:
            lines.append("at " + ", ".join(f"{k} = {v}" for k, v in self.point.items()))
        labels = {"A": "A = df/dx", "B": "B = df/du", "E": "E = df/dw", "C": "C = dh/dx", "D": "D = dh/du",
                  "Dw": "Dw = dh/dw", "S": "signals: ds/dx", "Su": "signals: ds/du", "Sw": "signals: ds/dw"}
        for key, M in self.matrices.items():
            rows, cols = self.names[key]
            if M.shape[0] == 0 or M.shape[1] == 0:
                continue
            lines.append("")
            lines.append(labels.get(key, key))
            nz = False
            for i, r in enumerate(rows):
                for j, c in enumerate(cols):
                    if M[i, j] != 0:
                        nz = True
                        lines.append(f"  {self._derivative_label(key, r)}/d{c} = {sp.sstr(M[i, j])}")
            if not nz:
                lines.append("  (all zero)")
            else:
                lines.append(sp.pretty(M, use_unicode=True, wrap_line=False))
        if self.delays:
            lines += ["", "input dead times (B and D above are the delay-free totals)"]
            lines += [f"  {d}" for d in self.delays]
        return "\n".join(lines)

    def latex(self):
        """Each matrix as a LaTeX equation."""
        out = []
        for key, M in self.matrices.items():
            if M.shape[0] and M.shape[1]:
                out.append(f"{key} = {sp.latex(M)}")
        return "\n".join(out)

    def as_dict(self):
        """Matrices as nested lists of strings (for JSON)."""
        return {k: [[sp.sstr(M[i, j]) for j in range(M.shape[1])] for i in range(M.shape[0])]
                for k, M in self.matrices.items()}


def symbolic_linearization(model, op=None, simplify=True):
    """The Jacobians of a model as sympy expressions in its parameters.

    Parameters
    ----------
    model : Model
    op : OperatingPoint, optional
        The fixed variables of the point are substituted by their values
        (symbolically, when they were given as parameter names or parameter
        expressions); the solved ones stay as symbols named like the variable.
        The model's default equilibrium when omitted.
    simplify : bool, optional
        Simplify every entry (default True).

    Returns
    -------
    SymbolicLinearization
    """
    if op is None:
        op = model.equilibrium()
    J = _jacobians(model)
    symbols = {}
    for par in model.parameters:
        symbols[par.name] = sp.Symbol(par.name, positive=True) if par.value > 0 else sp.Symbol(par.name, real=True)
    for n in model.state_names + model.input_names + model.disturbance_names:
        symbols[n] = sp.Symbol(n, real=True)
    allv = {n: model.symbol(n) for n in model.state_names + model.input_names + model.disturbance_names}
    fixed = list(op.symbolic)
    point = {}
    subs_from = [allv[n] for n in fixed]
    subs_to = [op.symbolic[n] for n in fixed]
    from .symbolic import to_sympy

    for n in fixed:
        point[n] = sp.simplify(to_sympy(op.symbolic[n], symbols))
    mats = {}
    names = {}
    xs, us, ws = model.state_names, model.input_names, model.disturbance_names
    layout = {"A": (xs, xs), "B": (xs, us), "E": (xs, ws), "C": (model.output_names, xs),
              "D": (model.output_names, us), "Dw": (model.output_names, ws),
              "S": (model.signal_names, xs), "Su": (model.signal_names, us), "Sw": (model.signal_names, ws)}
    for key, (rows, cols) in layout.items():
        if key.startswith("S") and not model.signals:
            continue
        expr = J[key]
        if subs_from:
            expr = ca.substitute(expr, ca.vertcat(*subs_from), ca.vertcat(*subs_to))
        mats[key] = matrix_to_sympy(expr, symbols, simplify=simplify)
        names[key] = (tuple(rows), tuple(cols))
    return SymbolicLinearization(model.name, mats, symbols, point, names, model.time, _delay_lines(model))


def _delay_lines(model):
    """One line per delayed input: ``R_late11 = R(t - 1 min), enters dx11/dt``."""
    lines = []
    dot = "d{}/dt" if model.time == "continuous" else "{}+"
    for k, d in enumerate(model.delays):
        sym = model.ud[k]
        into = [dot.format(n) for n, e in zip(model.state_names, ca.vertsplit(model.f_delayed)) if ca.depends_on(e, sym)]
        into += [n for n, e in zip(model.output_names, ca.vertsplit(model.h_delayed)) if ca.depends_on(e, sym)]
        lines.append(f"{d.name} = {d.input}(t - {d.time:g} {model.time_unit}), enters {', '.join(into) or 'nothing'}")
    return lines
