"""Plant models over CasADi SX symbols.

A model file under ``models/`` is plain Python that defines
``make_model(**params) -> mpcgen.Model``.  It declares its parameters, states,
inputs, disturbances and outputs through a :class:`ModelBuilder`, writes the
dynamics as CasADi ``SX`` expressions, and names its default operating point::

    import casadi as ca
    from mpcgen import ModelBuilder

    def make_model(k=2.0, c=0.5):
        b = ModelBuilder("spring_damper", time="continuous")
        k = b.parameter("k", k, unit="N/m", doc="spring constant")
        c = b.parameter("c", c, unit="N s/m", doc="damping")
        y = b.state("y", unit="m")
        u = b.input("u", unit="N")
        b.dynamics(y=(u - k * y) / c)
        b.output("y", y, unit="m")
        b.operating_point(fixed={"u": 0.0}, solve={"y": 0.0})
        return b.build()

An input that reaches the plant late is declared with ``late = b.delay(u, tau)`` and used in
the dynamics where it arrives (see :mod:`mpcgen.plant.delay`).

Every dimension is derived from the declared symbols; nothing is typed twice.
:func:`load_model` imports such a file and turns every mistake in it into one
:class:`~mpcgen.errors.ModelError` that names the file and what is wrong.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
import casadi as ca
import numpy as np

from ..errors import ModelError, ParameterError
from ..normalize import as_vector
from ..names import check_identifier, check_text
from .delay import InputDelay, check_delay_time

__all__ = ["Variable", "Parameter", "Model", "ModelBuilder"]

@dataclass(frozen=True)
class Variable:
    """A named scalar signal of a model (state, input, disturbance or output).

    Attributes
    ----------
    name : str
        Identifier, unique within the model.
    kind : str
        ``"state"``, ``"input"``, ``"disturbance"``, ``"output"`` or ``"signal"``.
    unit : str
        Physical unit, free text.
    doc : str
        One-line description.
    """

    name: str
    kind: str
    unit: str = ""
    doc: str = ""


@dataclass(frozen=True)
class Parameter:
    """A named model parameter with its value.

    Attributes
    ----------
    name : str
        Identifier, unique within the model.
    value : float
        The value used for numeric work.
    unit : str
        Physical unit, free text.
    doc : str
        One-line description.
    """

    name: str
    value: float
    unit: str = ""
    doc: str = ""


@dataclass
class _OperatingPointSpec:
    fixed: dict = field(default_factory=dict)  # name -> SX expression in the parameters
    guess: dict = field(default_factory=dict)  # name -> SX expression in the parameters


def _check_time_unit(unit, name):
    """A time unit is a non-empty string without surrounding blanks (free text: "s", "min", "h", "ms")."""
    if not isinstance(unit, str) or not unit.strip() or unit != unit.strip():
        raise ModelError(f"model {name}: time_unit must be a non-empty string such as 's' or 'min', got {unit!r}")
    return unit


def _as_sx_scalar(value, what):
    """Convert a number or a scalar SX expression into a 1x1 SX; reject MX."""
    if isinstance(value, ca.MX):
        raise ModelError(f"{what} is a CasADi MX expression; mpcgen models use SX (casadi.SX.sym)")
    if isinstance(value, ca.DM):
        value = ca.SX(value)
    if isinstance(value, (bool, np.bool_)):
        raise ModelError(f"{what} is a bool, expected a number or an SX expression")
    if isinstance(value, (int, float, np.integer, np.floating)):
        value = ca.SX(float(value))
    if not isinstance(value, ca.SX):
        raise ModelError(
            f"{what} is a {type(value).__name__}, expected a number or a CasADi SX expression"
        )
    if value.shape != (1, 1):
        raise ModelError(f"{what} has shape {value.shape}, expected a scalar (1, 1)")
    return value


class Model:
    """A plant model: CasADi SX dynamics with named, documented variables.

    Build models with :class:`ModelBuilder`; a ``Model`` is validated when it is
    created and not changed afterwards.

    Attributes
    ----------
    name : str
        Model name (a C identifier).
    time : str
        ``"continuous"`` (``f`` is the state derivative) or ``"discrete"``
        (``f`` is the next state).
    Ts : float or None
        Sampling time of a discrete model.
    states, inputs, disturbances, outputs, signals : tuple of Variable
        Declared variables.  ``signals`` are named intermediate expressions
        (a force, a flux linkage) that are linearised and printed with the rest.
    parameters : tuple of Parameter
        Declared parameters and their values.
    x, u, w, p : casadi.SX
        Column vectors of the state, input, disturbance and parameter symbols.
    f : casadi.SX
        Dynamics, same length as ``x``.
    h : casadi.SX
        Output map, one entry per output.
    s : casadi.SX
        Signal expressions, one entry per signal.
    doc : str
        Where the model comes from.
    delays : tuple of InputDelay
        The delayed inputs declared with :meth:`ModelBuilder.delay` (see
        :mod:`mpcgen.plant.delay`); empty for a model without dead time.
    ud : casadi.SX
        Column vector of the delayed-input symbols, in the order of ``delays``.
    f_delayed, h_delayed : casadi.SX
        Dynamics and outputs with the delayed symbols; ``f`` and ``h`` are the
        same with every delayed symbol replaced by its input (the delay-free
        model, which has the same equilibrium and the same linearisation
        apart from where the input arrives late).
    time_unit : str
        The unit of time of the dynamics (``"s"`` unless the model says
        otherwise, e.g. ``"min"``): the derivatives are per this unit, and so
        are the sampling time, the ``at_time`` of problem files and every time
        in the results.
    """

    def __init__(self, name, time, states, inputs, disturbances, parameters, symbols,
                 f, outputs, h, signals=(), s=None, op_spec=None, Ts=None, doc="", source=None, time_unit="s",
                 delays=(), delay_symbols=None):
        self.name = check_identifier(name, "model")
        if time not in ("continuous", "discrete"):
            raise ModelError(f"model {name}: time must be 'continuous' or 'discrete', got {time!r}")
        self.time = time
        self.time_unit = _check_time_unit(time_unit, name)
        self.source = source
        self.doc = doc
        self.states = tuple(states)
        self.inputs = tuple(inputs)
        self.disturbances = tuple(disturbances)
        self.outputs = tuple(outputs)
        self.signals = tuple(signals)
        self.parameters = tuple(parameters)
        self._symbols = dict(symbols)  # name -> SX symbol (all variables and parameters)
        if not self.states:
            raise ModelError(f"model {name}: no states declared")
        if not self.inputs:
            raise ModelError(f"model {name}: no inputs declared")
        if not self.outputs:
            raise ModelError(f"model {name}: no outputs declared")
        self.x = ca.vertcat(*[self._symbols[v.name] for v in self.states])
        self.u = ca.vertcat(*[self._symbols[v.name] for v in self.inputs])
        self.w = ca.vertcat(*[self._symbols[v.name] for v in self.disturbances]) \
            if self.disturbances else ca.SX(0, 1)
        self.p = ca.vertcat(*[self._symbols[v.name] for v in self.parameters]) \
            if self.parameters else ca.SX(0, 1)
        self.delays = tuple(delays)
        self._delay_symbols = dict(delay_symbols or {})      # name -> SX symbol of each delayed input
        self.ud = ca.vertcat(*[self._delay_symbols[d.name] for d in self.delays]) if self.delays else ca.SX(0, 1)
        s = s if s is not None else ca.SX(0, 1)
        self.f_delayed, self.h_delayed, self.s_delayed = f, h, s
        if self.delays:
            late = [self._symbols[d.input] for d in self.delays]
            f, h, s = (ca.substitute(e, self.ud, ca.vertcat(*late)) if isinstance(e, ca.SX) else e
                       for e in (f, h, s))
        self.f = f
        self.h = h
        self.s = s
        if time == "discrete":
            if Ts is None or not (isinstance(Ts, (int, float)) and math.isfinite(Ts) and Ts > 0):
                raise ModelError(f"model {name}: a discrete model needs a positive sampling time Ts, got {Ts!r}")
            Ts = float(Ts)
        elif Ts is not None:
            raise ModelError(f"model {name}: Ts is only for discrete models")
        self.Ts = Ts
        self._op_spec = op_spec or _OperatingPointSpec()
        self._validate()
        self._validate_delays()
        self._fun = ca.Function(
            f"{self.name}_fhs", [self.x, self.u, self.w, self.p], [self.f, self.h, self.s],
            ["x", "u", "w", "p"], ["f", "h", "s"],
        )
        self._validate_values()

    # ------------------------------------------------------------------ sizes and names
    @property
    def nx(self):
        """Number of states."""
        return len(self.states)

    @property
    def nu(self):
        """Number of inputs."""
        return len(self.inputs)

    @property
    def nw(self):
        """Number of disturbances."""
        return len(self.disturbances)

    @property
    def ny(self):
        """Number of outputs."""
        return len(self.outputs)

    @property
    def state_names(self):
        """Names of the states, in order."""
        return [v.name for v in self.states]

    @property
    def input_names(self):
        """Names of the inputs, in order."""
        return [v.name for v in self.inputs]

    @property
    def disturbance_names(self):
        """Names of the disturbances, in order."""
        return [v.name for v in self.disturbances]

    @property
    def output_names(self):
        """Names of the outputs, in order."""
        return [v.name for v in self.outputs]

    @property
    def signal_names(self):
        """Names of the auxiliary signals, in order."""
        return [v.name for v in self.signals]

    @property
    def state_units(self):
        """Units of the states, in order ("" where none was declared)."""
        return [v.unit for v in self.states]

    @property
    def input_units(self):
        """Units of the inputs, in order."""
        return [v.unit for v in self.inputs]

    @property
    def disturbance_units(self):
        """Units of the disturbances, in order."""
        return [v.unit for v in self.disturbances]

    @property
    def output_units(self):
        """Units of the outputs, in order."""
        return [v.unit for v in self.outputs]

    def unit(self, name):
        """The unit of a state, input, disturbance, output, signal or parameter by name ("" if none).

        An output that shares the name of a state has its own unit; this gives
        the state's.
        """
        for group in (self.states, self.inputs, self.disturbances, self.outputs, self.signals):
            for v in group:
                if v.name == name:
                    return v.unit
        for par in self.parameters:
            if par.name == name:
                return par.unit
        raise ModelError(f"model {self.name} has no variable or parameter {name!r}")

    @property
    def parameter_names(self):
        """Names of the parameters, in order."""
        return [p.name for p in self.parameters]

    @property
    def parameter_values(self):
        """Parameter values as a dict name -> float."""
        return {p.name: p.value for p in self.parameters}

    @property
    def p_value(self):
        """Parameter values as a float array in the order of :attr:`p`."""
        return np.array([p.value for p in self.parameters], dtype=float)

    def symbol(self, name):
        """Return the SX symbol of a variable or parameter by name."""
        try:
            return self._symbols[name]
        except KeyError:
            raise ModelError(
                f"model {self.name} has no variable or parameter {name!r}; known: "
                + ", ".join(sorted(self._symbols))
            ) from None

    def kind_of(self, name):
        """Return ``"state"``, ``"input"``, ``"disturbance"`` or ``"parameter"`` for a name."""
        for group in (self.states, self.inputs, self.disturbances, self.outputs, self.signals):
            for v in group:
                if v.name == name:
                    return v.kind
        if name in self.parameter_names:
            return "parameter"
        raise ModelError(f"model {self.name} has no variable {name!r}")

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, x, u, w=None):
        """Evaluate the dynamics, outputs and signals at a point.

        Parameters
        ----------
        x, u : array_like
            State and input, of lengths :attr:`nx` and :attr:`nu`.
        w : array_like, optional
            Disturbance (zeros when omitted).

        Returns
        -------
        f, h, s : ndarray
            Dynamics (derivative or next state), outputs and signals.
        """
        x = as_vector(x, "x", size=self.nx, finite=False, error=ModelError)
        u = as_vector(u, "u", size=self.nu, finite=False, error=ModelError)
        w = np.zeros(self.nw) if w is None else as_vector(w, "w", size=self.nw, finite=False, error=ModelError)
        res = self._fun(x, u, w, self.p_value)
        return tuple(np.array(r, dtype=float).reshape(-1) for r in res)

    def casadi_function(self):
        """The CasADi function ``(x, u, w, p) -> (f, h, s)`` of this model."""
        return self._fun

    def __repr__(self):
        return (f"Model({self.name!r}, {self.time}, states={self.state_names}, "
                f"inputs={self.input_names}, disturbances={self.disturbance_names}, "
                f"outputs={self.output_names})")

    # ------------------------------------------------------------------ data flow
    def equilibrium(self, at=None, exact=True, tol=1e-9, release=None, guess=None):
        """Solve for the operating point; see :func:`mpcgen.plant.equilibrium.find_equilibrium`."""
        from .equilibrium import find_equilibrium

        return find_equilibrium(self, at=at, exact=exact, tol=tol, release=release, guess=guess)

    def operating_point(self, x, u, w=None):
        """An operating point at given values, without solving; see
        :func:`mpcgen.plant.equilibrium.operating_point`."""
        from .equilibrium import operating_point

        return operating_point(self, x, u, w)

    def linearize(self, op=None):
        """Linearise at an operating point; see :func:`mpcgen.plant.linearize.linearize`."""
        from .linearize import linearize

        return linearize(self, op)

    def symbolic(self, op=None):
        """Symbolic Jacobians at an operating point; see
        :func:`mpcgen.plant.linearize.symbolic_linearization`."""
        from .linearize import symbolic_linearization

        return symbolic_linearization(self, op)

    # ------------------------------------------------------------------ validation
    def _validate(self):
        where = f"model {self.name}"
        names = [v.name for v in self.states + self.inputs + self.disturbances] + self.parameter_names
        for group in (names, self.output_names, self.signal_names + names):
            seen = set()
            for n in group:
                if n in seen:
                    raise ModelError(f"{where}: name {n!r} is declared twice")
                seen.add(n)
        clash = set(self.output_names) & (set(names) - set(self.state_names))
        if clash:
            raise ModelError(f"{where}: output names {sorted(clash)} clash with inputs, disturbances "
                             "or parameters (an output may only share the name of a state)")
        for par in self.parameters:
            if not math.isfinite(par.value):
                raise ParameterError(f"{where}: parameter {par.name} = {par.value!r} is not finite")
        for label, expr, n in (("dynamics", self.f, self.nx), ("outputs", self.h, self.ny),
                               ("signals", self.s, len(self.signals))):
            if isinstance(expr, ca.MX):
                raise ModelError(f"{where}: {label} are CasADi MX; mpcgen models use SX")
            if not isinstance(expr, ca.SX):
                raise ModelError(f"{where}: {label} must be a CasADi SX expression, got {type(expr).__name__}")
            if expr.numel() != n or (n and expr.shape[1] != 1):
                raise ModelError(f"{where}: {label} have shape {expr.shape}, expected ({n}, 1)")
        declared_names = set(names)
        for label, expr in (("dynamics", self.f), ("outputs", self.h), ("signals", self.s)):
            for sym in ca.symvar(expr):
                nm = sym.name()
                if nm not in declared_names or not ca.is_equal(sym, self._symbols[nm]):
                    raise ModelError(
                        f"{where}: the {label} depend on the symbol {nm!r}, which is not a declared "
                        "state, input, disturbance or parameter of this model"
                    )
        spec = self._op_spec
        for n in list(spec.fixed) + list(spec.guess):
            if n not in self.state_names + self.input_names + self.disturbance_names:
                raise ModelError(
                    f"{where}: operating point names {n!r}, which is not a state, input or disturbance"
                )
            allowed = self.parameter_names if n in spec.fixed else names
            for d in ca.symvar(spec.fixed.get(n, spec.guess.get(n))):
                if d.name() not in allowed:
                    raise ModelError(
                        f"{where}: operating point value of {n!r} depends on {d.name()!r}; only parameters "
                        "(and, in a guess, other variables) may appear there"
                    )
        both = set(spec.fixed) & set(spec.guess)
        if both:
            raise ModelError(f"{where}: operating point both fixes and solves for {sorted(both)}")
        missing = [n for n in self.state_names + self.input_names
                   if n not in spec.fixed and n not in spec.guess]
        if missing:
            raise ModelError(
                f"{where}: operating point does not say whether {missing} are fixed or solved for"
            )

    def _validate_delays(self):
        """Every delayed symbol delays a declared input, and the delayed expressions use only known symbols."""
        where = f"model {self.name}"
        for d in self.delays:
            if d.input not in self.input_names:
                raise ModelError(f"{where}: delay {d.name} delays {d.input!r}, which is not an input of the model")
            if self.time == "discrete":
                n = d.time / self.Ts
                if abs(n - round(n)) > 1e-9 * max(1.0, n):
                    raise ModelError(f"{where}: delay {d.name} of input {d.input}: {d.time:g} {self.time_unit} is "
                                     f"not a multiple of the model's Ts = {self.Ts:g} {self.time_unit}")
        used = ca.vertcat(self.f_delayed, self.h_delayed, self.s_delayed)
        for d in self.delays:
            if not ca.depends_on(used, self._delay_symbols[d.name]):
                raise ModelError(f"{where}: delay {d.name} ({d.input} delayed by {d.time:g} {self.time_unit}) is "
                                 "used in no dynamics, output or signal; use the symbol delay() returned or remove it")
        known = set(self._symbols) | set(self._delay_symbols)
        for label, expr in (("dynamics", self.f_delayed), ("outputs", self.h_delayed), ("signals", self.s_delayed)):
            for sym in ca.symvar(expr):
                if sym.name() not in known:
                    raise ModelError(f"{where}: the {label} depend on the symbol {sym.name()!r}, which is not a "
                                     "declared state, input, disturbance, parameter or delayed input of this model")

    @property
    def dead_time(self):
        """The largest declared input dead time, in the model's time unit (0.0 without delays)."""
        return max((d.time for d in self.delays), default=0.0)

    def delayed_function(self):
        """The CasADi function ``(x, u, ud, w, p) -> (f, h)`` with the delayed inputs ``ud`` separate."""
        return ca.Function(f"{self.name}_delayed", [self.x, self.u, self.ud, self.w, self.p],
                           [self.f_delayed, self.h_delayed], ["x", "u", "ud", "w", "p"], ["f", "h"])

    def _validate_values(self):
        """The model must evaluate to finite numbers at its operating-point guess."""
        where = f"model {self.name}"
        vals = self._spec_values()
        f, h, s = self.evaluate(vals["x"], vals["u"], vals["w"])
        for label, arr, nm in (("dynamics", f, self.state_names), ("outputs", h, self.output_names),
                               ("signals", s, self.signal_names)):
            bad = [nm[i] for i in range(arr.size) if not np.isfinite(arr[i])]
            if bad:
                raise ModelError(
                    f"{where}: {label} evaluate to NaN/Inf at the operating-point guess for {bad}"
                )

    def _spec_values(self):
        """Numeric values of the operating-point spec (fixed values and guesses)."""
        from .equilibrium import resolve_point_expressions

        exprs = resolve_point_expressions(self, self._op_spec.fixed)
        fun = ca.Function("pv", [self.p], [ca.vertcat(*exprs.values())])
        v = np.array(fun(self.p_value), dtype=float).reshape(-1)
        return {"x": v[: self.nx], "u": v[self.nx: self.nx + self.nu], "w": v[self.nx + self.nu:]}


class ModelBuilder:
    """Declare a model's symbols and expressions, then :meth:`build` it.

    Parameters
    ----------
    name : str
        Model name (a C identifier).
    time : {"continuous", "discrete"}
        Whether :meth:`dynamics` gives the state derivative or the next state.
    Ts : float, optional
        Sampling time, required for discrete models.
    doc : str, optional
        Where the model comes from; defaults to the calling module's docstring.
    time_unit : str, optional
        The unit of time of the dynamics, ``"s"`` by default: a model whose
        derivatives are per minute says ``time_unit="min"``, and its sampling
        time, the ``at_time`` of its problem files and the times of its
        results (text, CSV, plots, study reports) are then in minutes.
    """

    def __init__(self, name, time="continuous", Ts=None, doc=None, time_unit="s"):
        self.name = check_identifier(name, "model")
        self.time = time
        self.Ts = Ts
        self.time_unit = _check_time_unit(time_unit, self.name)
        if doc is None:
            frame = inspect.currentframe().f_back
            doc = (frame.f_globals.get("__doc__") or "") if frame else ""
        self.doc = doc
        self._symbols = {}
        self._vars = {"state": [], "input": [], "disturbance": [], "output": [], "signal": []}
        self._params = []
        self._dyn = None
        self._h = []
        self._s = []
        self._op = _OperatingPointSpec()
        self._delays = []           # InputDelay, in order of declaration
        self._delay_symbols = {}    # name -> SX

    def _check_texts(self, name, unit, doc):
        check_text(unit, f"model {self.name}: {name}: unit", limit=40)
        check_text(doc, f"model {self.name}: {name}: doc")

    def _declare(self, name, kind, unit, doc):
        check_identifier(name, kind)
        self._check_texts(name, unit, doc)
        if name in self._symbols or name in [v.name for vs in self._vars.values() for v in vs]:
            raise ModelError(f"model {self.name}: name {name!r} is declared twice")
        var = Variable(name, kind, unit, doc)
        self._vars[kind].append(var)
        sym = ca.SX.sym(name)
        self._symbols[name] = sym
        return sym

    def parameter(self, name, value, unit="", doc=""):
        """Declare a parameter and return its SX symbol.

        Parameters
        ----------
        name : str
            Parameter name.
        value : float
            Its value (the default of ``make_model``, or the user's override).
        unit, doc : str, optional
            Unit and description.
        """
        check_identifier(name, "parameter")
        self._check_texts(name, unit, doc)
        if name in self._symbols:
            raise ModelError(f"model {self.name}: name {name!r} is declared twice")
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ParameterError(
                f"model {self.name}: parameter {name} must be a number, got {value!r}"
            )
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f"model {self.name}: parameter {name} = {value!r} is not finite")
        self._params.append(Parameter(name, value, unit, doc))
        sym = ca.SX.sym(name)
        self._symbols[name] = sym
        return sym

    def state(self, name, unit="", doc=""):
        """Declare a state and return its SX symbol."""
        return self._declare(name, "state", unit, doc)

    def input(self, name, unit="", doc=""):
        """Declare a manipulated input and return its SX symbol."""
        return self._declare(name, "input", unit, doc)

    def disturbance(self, name, unit="", doc=""):
        """Declare an exogenous (disturbance) input and return its SX symbol."""
        return self._declare(name, "disturbance", unit, doc)

    def output(self, name, expr, unit="", doc=""):
        """Declare a measured output ``name = expr``."""
        check_identifier(name, "output")
        self._check_texts(name, unit, doc)
        if name in [v.name for vs in self._vars.values() for v in vs] or name in [p.name for p in self._params]:
            # An output may share the name of the state it measures.
            if name not in [v.name for v in self._vars["state"]]:
                raise ModelError(f"model {self.name}: output name {name!r} is declared twice")
        self._vars["output"].append(Variable(name, "output", unit, doc))
        self._h.append(_as_sx_scalar(expr, f"model {self.name}: output {name}"))

    def signal(self, name, expr, unit="", doc=""):
        """Declare a named intermediate expression (linearised and printed with the model)."""
        check_identifier(name, "signal")
        self._check_texts(name, unit, doc)
        if name in self._symbols or name in [v.name for v in self._vars["signal"]]:
            raise ModelError(f"model {self.name}: signal name {name!r} is declared twice")
        self._vars["signal"].append(Variable(name, "signal", unit, doc))
        self._s.append(_as_sx_scalar(expr, f"model {self.name}: signal {name}"))

    def delay(self, input, time, name=None):
        """Declare a dead time on an input and return the symbol of the delayed input.

        Parameters
        ----------
        input : casadi.SX or str
            A declared input (its symbol or its name).
        time : float
            The dead time tau >= 0 in the model's time unit: the returned symbol
            is input(t - tau).  After sampling it must be a whole number of
            samples (see :mod:`mpcgen.plant.delay`).
        name : str, optional
            The name of the delayed symbol; ``f"{input}_delay{k}"`` (k counting
            the delays of the model) when omitted.

        Returns
        -------
        casadi.SX
            The delayed input; the same symbol for the same input and time.

        Notes
        -----
        Use it in :meth:`dynamics` (or :meth:`output`) where the input arrives
        late, e.g. one delayed symbol per element of a transfer matrix whose
        input-output pairs have different dead times.
        """
        if isinstance(input, ca.SX):
            names = [v.name for v in self._vars["input"] if ca.is_equal(self._symbols[v.name], input)]
            if not names:
                raise ModelError(f"model {self.name}: delay: the symbol {input} is not a declared input")
            input = names[0]
        if not isinstance(input, str) or input not in [v.name for v in self._vars["input"]]:
            raise ModelError(f"model {self.name}: delay: {input!r} is not a declared input; declare it with input() "
                             f"first (inputs: {', '.join(v.name for v in self._vars['input']) or 'none'})")
        time = check_delay_time(time, f"model {self.name}: delay of input {input}")
        for d in self._delays:
            if d.input == input and d.time == time and (name is None or name == d.name):
                return self._delay_symbols[d.name]
        name = f"{input}_delay{len(self._delays) + 1}" if name is None else name
        check_identifier(name, "delayed input")
        if name in self._symbols or name in self._delay_symbols or \
                name in [v.name for vs in self._vars.values() for v in vs]:
            raise ModelError(f"model {self.name}: name {name!r} is declared twice")
        sym = ca.SX.sym(name)
        self._delays.append(InputDelay(name, input, time))
        self._delay_symbols[name] = sym
        return sym

    def dynamics(self, **exprs):
        """Give the dynamics, one keyword per state (derivative or next state)."""
        states = [v.name for v in self._vars["state"]]
        unknown = [n for n in exprs if n not in states]
        if unknown:
            raise ModelError(f"model {self.name}: dynamics given for {unknown}, which are not states {states}")
        missing = [n for n in states if n not in exprs]
        if missing:
            raise ModelError(f"model {self.name}: dynamics missing for states {missing}")
        self._dyn = {n: _as_sx_scalar(e, f"model {self.name}: dynamics of {n}") for n, e in exprs.items()}

    def operating_point(self, fixed=None, solve=None):
        """Name the default operating point.

        Parameters
        ----------
        fixed : dict, optional
            Variables held at given values (numbers or SX expressions of the
            parameters).  Disturbances not named are fixed at 0.
        solve : dict, optional
            Variables solved for, with their initial guesses.
        """
        fixed = dict(fixed or {})
        solve = dict(solve or {})
        self._op = _OperatingPointSpec(
            {n: _as_sx_scalar(v, f"model {self.name}: operating point value of {n}") for n, v in fixed.items()},
            {n: _as_sx_scalar(v, f"model {self.name}: operating point guess of {n}") for n, v in solve.items()},
        )

    def build(self):
        """Validate and return the :class:`Model`."""
        if self._dyn is None:
            raise ModelError(f"model {self.name}: dynamics() was never called")
        states = self._vars["state"]
        f = ca.vertcat(*[self._dyn[v.name] for v in states]) if states else ca.SX(0, 1)
        h = ca.vertcat(*self._h) if self._h else ca.SX(0, 1)
        s = ca.vertcat(*self._s) if self._s else ca.SX(0, 1)
        spec = self._op
        for v in self._vars["disturbance"]:
            if v.name not in spec.fixed and v.name not in spec.guess:
                spec.fixed[v.name] = ca.SX(0.0)
        return Model(
            self.name, self.time, states, self._vars["input"], self._vars["disturbance"],
            self._params, self._symbols, f, self._vars["output"], h, self._vars["signal"], s,
            spec, self.Ts, self.doc, time_unit=self.time_unit, delays=self._delays,
            delay_symbols=self._delay_symbols,
        )
