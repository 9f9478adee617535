"""Operating points: equilibria of a model, solved with CasADi.

An :class:`OperatingPoint` holds the state, input, disturbance and output at
which a model is linearised.  :func:`find_equilibrium` solves ``f = 0``
(continuous) or ``f = x`` (discrete) for the variables the model's default
operating point leaves free, given the fixed ones; ``at`` fixes more.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import EquilibriumError, ModelError
from ..jsonout import quiet_native_output

__all__ = ["OperatingPoint", "find_equilibrium", "operating_point"]


@dataclass(frozen=True)
class OperatingPoint:
    """A point (x, u, w) of a model, with its outputs and equilibrium residual.

    Attributes
    ----------
    model_name : str
        Name of the model the point belongs to.
    state_names, input_names, disturbance_names, output_names : tuple of str
        Names, in the order of the arrays.
    x, u, w, y : ndarray
        State, input, disturbance and output values.
    residual : ndarray
        ``f(x, u, w)`` for a continuous model, ``f(x, u, w) - x`` for a discrete
        one; zero at an equilibrium.
    fixed : tuple of str
        Variables that were given.
    solved : tuple of str
        Variables that were solved for.
    symbolic : dict
        For fixed variables, their value as an expression of the parameters
        (``casadi.SX``), used by the symbolic linearisation.
    tol : float
        Tolerance on ``max |residual|`` for :attr:`is_equilibrium`.
    """

    model_name: str
    state_names: tuple
    input_names: tuple
    disturbance_names: tuple
    output_names: tuple
    x: np.ndarray
    u: np.ndarray
    w: np.ndarray
    y: np.ndarray
    residual: np.ndarray
    fixed: tuple = ()
    solved: tuple = ()
    symbolic: dict = field(default_factory=dict, compare=False)
    tol: float = 1e-9

    @property
    def max_residual(self):
        """Largest absolute entry of :attr:`residual`."""
        return float(np.max(np.abs(self.residual))) if self.residual.size else 0.0

    @property
    def is_equilibrium(self):
        """Whether the residual is below :attr:`tol`."""
        return self.max_residual <= self.tol

    def value(self, name):
        """The value of a state, input, disturbance or output by name."""
        for names, arr in ((self.state_names, self.x), (self.input_names, self.u),
                           (self.disturbance_names, self.w), (self.output_names, self.y)):
            if name in names:
                return float(arr[list(names).index(name)])
        raise ModelError(f"operating point of {self.model_name} has no variable {name!r}")

    def as_dict(self):
        """The point as plain Python lists (for JSON)."""
        return {
            "x_eq": self.x.tolist(), "u_eq": self.u.tolist(), "w_eq": self.w.tolist(),
            "y_eq": self.y.tolist(), "residual": self.residual.tolist(),
            "is_equilibrium": self.is_equilibrium, "fixed": list(self.fixed), "solved": list(self.solved),
        }

    def describe(self):
        """A few lines of text naming every value."""
        lines = []
        for label, names, arr in (("x", self.state_names, self.x), ("u", self.input_names, self.u),
                                  ("w", self.disturbance_names, self.w), ("y", self.output_names, self.y)):
            for n, v in zip(names, arr):
                tag = "solved" if n in self.solved else ("fixed" if n in self.fixed else "")
                lines.append(f"  {label} {n:<12s} = {v: .10g}  {tag}".rstrip())
        return "\n".join(lines)


def _variable_names(model):
    return model.state_names + model.input_names + model.disturbance_names


def _residual_expr(model):
    return model.f if model.time == "continuous" else model.f - model.x


def _resolve_at(model, at):
    """Turn ``at`` values (numbers or parameter names) into SX expressions of the parameters."""
    out = {}
    names = _variable_names(model)
    for name, value in (at or {}).items():
        if name not in names:
            raise ModelError(
                f"model {model.name}: cannot fix {name!r}: not a state, input or disturbance "
                f"(known: {', '.join(names)})"
            )
        if isinstance(value, str):
            if value not in model.parameter_names:
                raise ModelError(
                    f"model {model.name}: value {value!r} for {name} is neither a number nor a parameter "
                    f"(parameters: {', '.join(model.parameter_names)})"
                )
            out[name] = model.symbol(value)
        elif isinstance(value, ca.SX):
            out[name] = value
        else:
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ModelError(f"model {model.name}: value for {name} must be a number, got {value!r}") from None
            if not math.isfinite(v):
                raise ModelError(f"model {model.name}: value for {name} is not finite: {value!r}")
            out[name] = ca.SX(v)
    return out


def _make_point(model, x, u, w, fixed, solved, symbolic, tol):
    f, h, _ = model.evaluate(x, u, w)
    residual = f if model.time == "continuous" else f - np.asarray(x, dtype=float)
    return OperatingPoint(
        model.name, tuple(model.state_names), tuple(model.input_names),
        tuple(model.disturbance_names), tuple(model.output_names),
        np.asarray(x, dtype=float), np.asarray(u, dtype=float), np.asarray(w, dtype=float),
        h, residual, tuple(fixed), tuple(solved), dict(symbolic), tol,
    )


def operating_point(model, x, u, w=None, tol=1e-9):
    """An operating point at given values, without solving anything.

    Use it to linearise at a point that is not an exact equilibrium; the
    residual is recorded, and :attr:`OperatingPoint.is_equilibrium` says
    whether it is one.

    Parameters
    ----------
    model : Model
    x, u : array_like
        State and input.
    w : array_like, optional
        Disturbance, zeros when omitted.
    tol : float, optional
        Tolerance for :attr:`OperatingPoint.is_equilibrium`.
    """
    w = np.zeros(model.nw) if w is None else w
    f, _, _ = model.evaluate(x, u, w)  # validates the lengths
    names = _variable_names(model)
    values = np.concatenate([np.asarray(x, float).reshape(-1), np.asarray(u, float).reshape(-1),
                             np.asarray(w, float).reshape(-1)])
    symbolic = {n: ca.SX(float(v)) for n, v in zip(names, values)}
    return _make_point(model, x, u, w, names, (), symbolic, tol)


def resolve_point_expressions(model, fixed):
    """Every variable's value at the point as an SX expression of the parameters.

    Fixed variables take their given expressions; the others their guesses,
    which may refer to other variables (``V = 2 R I``) and are substituted
    until only parameters remain.  A variable the default point fixes but this
    solve frees (it was released) starts from its declared value.

    Returns
    -------
    dict
        name -> SX expression, in the order states, inputs, disturbances.
    """
    names = _variable_names(model)
    spec = model._op_spec
    syms = [model.symbol(n) for n in names]
    exprs = {n: fixed[n] if n in fixed else spec.guess.get(n, spec.fixed.get(n, ca.SX(0.0))) for n in names}
    vec = ca.vertcat(*exprs.values())
    for _ in range(len(names) + 1):
        if not any(ca.depends_on(vec, s) for s in syms):
            break
        vec = ca.substitute(vec, ca.vertcat(*syms), vec)
    else:
        raise ModelError(f"model {model.name}: the operating-point guesses refer to each other in a cycle")
    return {n: vec[i] for i, n in enumerate(names)}


def find_equilibrium(model, at=None, exact=True, tol=1e-9, release=None, guess=None):
    """Solve for an equilibrium of a model.

    The model's default operating point says which variables are fixed (and
    at what values) and which are solved for; ``at`` fixes more variables or
    moves fixed ones.  A square system is solved with CasADi's Newton
    ``rootfinder``; an over-determined one (more fixed values than the
    equilibrium leaves free) in the least-squares sense with ``nlpsol``
    (IPOPT), and its residual is reported.

    Parameters
    ----------
    model : Model
    at : dict, optional
        ``{name: value}`` for states, inputs or disturbances to fix; a value is
        a number or the name of a parameter (which keeps the symbolic form in
        terms of that parameter).  When ``at`` fixes a state that the default
        point solves for, inputs that the default point fixes are solved for
        instead (as long as that leaves no more unknowns than equations), so
        that the equilibrium at a given level finds the input that holds it;
        likewise, fixing an input that the default point solves for releases
        the states the default point fixes (the reactor temperature at a given
        coolant temperature).
    release : sequence of str, optional
        Variables the default point fixes that are to be solved for instead;
        when given, the automatic release described above is off.
    exact : bool, optional
        If True (default), raise when the residual at the solution exceeds
        ``tol``.  If False, return the least-squares point and let the caller
        inspect :attr:`OperatingPoint.is_equilibrium`.
    tol : float, optional
        Tolerance on ``max |residual|``.
    guess : dict, optional
        ``{name: number}``: where Newton starts a variable that is solved for
        (default: the model's declared guess, or for a released variable its
        declared fixed value).

    Returns
    -------
    OperatingPoint

    Raises
    ------
    EquilibriumError
        No solution, a singular Jacobian at the solution (the free variables
        are not determined), or more unknowns than equations.
    """
    names = _variable_names(model)
    spec = model._op_spec
    fixed = dict(spec.fixed)
    at_exprs = _resolve_at(model, at)
    fixed.update(at_exprs)
    neq = model.nx
    for n in release or ():
        if n not in names:
            raise ModelError(f"model {model.name}: cannot release {n!r}: not a state, input or disturbance")
        if n in at_exprs:
            raise ModelError(f"model {model.name}: {n!r} is both fixed by at= and released")
        fixed.pop(n, None)
    # Fixing a state that the default point solves for releases the inputs the default point fixes,
    # so that "the equilibrium at level x1 = 3" solves for the input that holds it there; fixing an
    # input that it solves for releases the states it fixes ("the reactor at a coolant temperature").
    if release is None:
        for n in at_exprs:
            if n not in spec.guess:
                continue
            others = model.input_names if n in model.state_names else \
                model.state_names if n in model.input_names else ()
            for m in others:
                if m in spec.fixed and m in fixed and m not in at_exprs and sum(k not in fixed for k in names) < neq:
                    fixed.pop(m)
    free = [n for n in names if n not in fixed]
    for n, v in (guess or {}).items():
        if n not in names:
            raise ModelError(f"model {model.name}: cannot guess {n!r}: not a state, input or disturbance "
                             f"(known: {', '.join(names)})")
        if n not in free:
            raise ModelError(f"model {model.name}: a guess for {n!r}, which is fixed at the operating point "
                             f"(the solved variables are {', '.join(free) or 'none'})")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ModelError(f"model {model.name}: the guess for {n} must be a finite number, got {v!r}")
    where = f"model {model.name}"
    if len(free) > neq:
        raise EquilibriumError(
            f"{where}: {len(free)} unknowns ({', '.join(free)}) but only {neq} equilibrium equations; "
            f"fix {len(free) - neq} more of them"
        )
    allv = ca.vertcat(model.x, model.u, model.w)
    sym = {n: allv[i] for i, n in enumerate(names)}
    z = ca.vertcat(*[sym[n] for n in free]) if free else ca.SX(0, 1)
    subs_from = [sym[n] for n in fixed]
    subs_to = [fixed[n] for n in fixed]
    g = _residual_expr(model)
    if subs_from:
        g = ca.substitute(g, ca.vertcat(*subs_from), ca.vertcat(*subs_to))
    point_exprs = resolve_point_expressions(model, fixed)
    p = model.p_value
    guess_fun = ca.Function("guess", [model.p], [ca.vertcat(*[point_exprs[n] for n in free])]
                            if free else [ca.SX(0, 1)])
    z0 = np.array(guess_fun(p), dtype=float).reshape(-1)
    for i, n in enumerate(free):
        if n in (guess or {}):
            z0[i] = float(guess[n])

    if not free:
        zsol = np.zeros(0)
    elif len(free) == neq:
        G = ca.Function("g", [z, model.p], [g])
        try:
            with quiet_native_output():       # CasADi's own warnings must not reach the terminal
                rf = ca.rootfinder("eq", "newton", G, {"error_on_fail": True, "abstol": 1e-14, "max_iter": 200})
                zsol = np.array(rf(z0, p), dtype=float).reshape(-1)
        except RuntimeError:
            J0 = np.array(ca.Function("J", [z, model.p], [ca.jacobian(g, z)])(z0, p), dtype=float)
            if np.all(np.isfinite(J0)) and np.linalg.matrix_rank(J0, tol=1e-10 * max(1.0, np.abs(J0).max())) < len(free):
                raise EquilibriumError(
                    f"{where}: the Jacobian of the equilibrium equations with respect to {', '.join(free)} is "
                    "singular (Newton could not start): these variables are not determined; fix one of them, "
                    "or start elsewhere with a guess (--guess NAME=VALUE)") from None
            raise EquilibriumError(
                f"{where}: no equilibrium found for {', '.join(free)} from the guess "
                f"{ {n: float(f'{v:.6g}') for n, v in zip(free, z0.tolist())} } (Newton did not converge in 200 "
                "steps); start elsewhere with a guess (CLI --guess NAME=VALUE, problem file "
                "[operating_point] guess)"
            ) from None
    else:
        nlp = {"x": z, "p": model.p, "f": 0.5 * ca.sumsqr(g)}
        solver = ca.nlpsol("eqls", "ipopt", nlp, {
            "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-16,
            "ipopt.max_iter": 500,
        })
        with quiet_native_output():
            zsol = np.array(solver(x0=z0, p=p)["x"], dtype=float).reshape(-1)
    if free:
        if not np.all(np.isfinite(zsol)):
            raise EquilibriumError(f"{where}: the equilibrium solve returned NaN/Inf for {', '.join(free)} from the "
                                   f"guess {dict(zip(free, z0.tolist()))}; give a better one (--guess NAME=VALUE)")
        J = np.array(ca.Function("J", [z, model.p], [ca.jacobian(g, z)])(zsol, p), dtype=float)
        if not np.all(np.isfinite(J)):
            raise EquilibriumError(f"{where}: the Jacobian of the equilibrium equations is NaN/Inf at "
                                   f"{dict(zip(free, zsol.tolist()))}; start elsewhere with a guess "
                                   "(--guess NAME=VALUE)")
        rank = np.linalg.matrix_rank(J, tol=1e-10 * max(1.0, np.abs(J).max()))
        if rank < len(free):
            raise EquilibriumError(
                f"{where}: the Jacobian of the equilibrium equations with respect to "
                f"{', '.join(free)} is singular at the solution (rank {rank} < {len(free)}): "
                "these variables are not determined; fix one of them"
            )
    values = {}
    fixed_fun = ca.Function("fx", [model.p], [ca.vertcat(*subs_to)] if subs_to else [ca.SX(0, 1)])
    fixed_vals = np.array(fixed_fun(p), dtype=float).reshape(-1)
    for n, v in zip(fixed, fixed_vals):
        values[n] = v
    for n, v in zip(free, zsol):
        values[n] = v
    vec = np.array([values[n] for n in names])
    x, u, w = vec[: model.nx], vec[model.nx: model.nx + model.nu], vec[model.nx + model.nu:]
    # A solved variable whose closed-form guess is the solution keeps that form symbolically.
    symbolic = dict(fixed)
    for n, zval, gval in zip(free, zsol, z0):
        if abs(zval - gval) <= 1e-10 * max(1.0, abs(zval)):
            symbolic[n] = point_exprs[n]
    op = _make_point(model, x, u, w, list(fixed), free, symbolic, tol)
    if exact and not op.is_equilibrium:
        worst = int(np.argmax(np.abs(op.residual)))
        raise EquilibriumError(
            f"{where}: no exact equilibrium with {', '.join(f'{k}={values[k]:.6g}' for k in fixed)}: "
            f"residual of d{model.state_names[worst]} is {op.residual[worst]:.3g} (tolerance {tol:g}); "
            "pass exact=False (CLI: this is a warning) to linearise there anyway"
        )
    return op
