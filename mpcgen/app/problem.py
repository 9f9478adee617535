"""Problem files: the TOML schema under ``problems/``, validated with pydantic.

A problem names a model, its operating point and discretisation, a controller
and a simulation scenario::

    [model]
    path = "../models/two_tank.py"      # relative to the problem file
    params = {}

    [discretization]
    Ts = 2.0
    method = "zoh"

    [controller]
    type = "ogpc"                       # ogpc | clarke | mpc | strong | stc | lqr | pd
    N = 30
    lam = 0.1
    xi = 0.5
    observer = "kalman"

    [constraints]                       # optional: u_min, u_max, du_min, du_max, y_min, y_max
    u_min = 0.0
    u_max = 1.0

    [simulation]
    steps = 200
    plant = "linear"                    # or "nonlinear": the CasADi model between samples
    setpoint = { type = "step", value = 1.0 }   # or one per output: { y1 = {...}, y2 = {...} }

Bounds, set points, disturbances and ``x0`` are deviations from the operating
point; simulation results are absolute values (see the README's Conventions).

Every error names the file, the key path, what was expected and what was
found; unknown keys are errors with a "did you mean".  :func:`load_problem`
validates; :func:`build` turns a problem into the objects of the data flow.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Dict, List, Literal, Optional, Union

import numpy as np
from pydantic import AfterValidator, Field, PrivateAttr, TypeAdapter, field_validator, model_validator

from ..choices import DEFAULT_QP_BACKEND, soft_weight_problem
from ..errors import MpcgenError, ProblemError
from ..normalize import as_channels
from .limits import SizeLimits, check_size
from .toml_schema import Name, StrictModel, Text, read_toml_file

__all__ = ["ProblemError", "Problem", "load_problem", "build", "BuiltProblem", "signal_from_spec", "generated_name",
           "solver_ignored"]


_Strict = StrictModel


Finite = Annotated[float, Field(allow_inf_nan=False)]
PositiveFinite = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFinite = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class ModelSection(_Strict):
    """``[model]``: which model file (relative to the problem file) and its parameter overrides."""

    path: str
    params: Dict[str, Finite] = Field(default_factory=dict)


class OperatingPointSection(_Strict):
    """``[operating_point]``: variables to fix (numbers or parameter names), variables to solve for
    instead of the model's choice (``release``), and where to start the search (``guess``)."""

    at: Dict[str, Union[Finite, str]] = Field(default_factory=dict)
    release: Optional[List[str]] = None
    guess: Dict[str, Finite] = Field(default_factory=dict)
    exact: bool = False


class DiscretizationSection(_Strict):
    """``[discretization]``: sampling time and method (ignored for discrete models)."""

    Ts: PositiveFinite
    method: Literal["zoh", "euler", "backward", "tustin", "prewarp"] = "zoh"
    prewarp: Optional[PositiveFinite] = None


class _TrackedController(_Strict):
    """The field every ``[controller]`` has: ``track``, the outputs with set points (every output by default;
    the others are measured only).  Supported by ``mpc`` and ``lqr``; the other types refuse a subset."""

    track: Optional[List[str]] = None


#: The controller types that accept tracked outputs fewer than every output (``[controller] track``).
TRACKING_TYPES = ("mpc", "lqr")


class OGPCController(_TrackedController):
    """``type = "ogpc"``: the optimal GPC of Kobayashi et al. 1999."""

    type: Literal["ogpc"]
    N: Annotated[int, Field(ge=1)]
    lam: Union[NonNegFinite, List[NonNegFinite]]
    d: Optional[Annotated[int, Field(ge=1)]] = None
    xi: Optional[Annotated[float, Field(ge=0, lt=1)]] = None
    observer: Literal["none", "kalman"] = "none"
    meas_var: PositiveFinite = 1e-3
    Nu: Optional[Annotated[int, Field(ge=1)]] = None
    limit_handling: Literal["qp", "clip", "clip_conditional", "clip_back_calculation"] = "qp"


Weight = Union[NonNegFinite, List[NonNegFinite], List[List[Finite]]]


class MPCController(_TrackedController):
    """``type = "mpc"``: linear MPC with quadratic state/input/rate weights and a terminal weight.

    ``observer = "kalman"`` makes it offset-free output feedback: a steady-state Kalman filter on the
    measured outputs with a constant ``disturbance`` model ("input" or "output"), covariances
    ``process_cov`` (per state; B Bᵀ by default), ``disturbance_cov`` and ``meas_var`` (per output),
    and the steady-state target computed every sample.  ``blocks`` is move blocking (instead of Nu);
    ``y_scale`` and ``u_scale`` divide the outputs and inputs before Qy, R and S apply.
    """

    type: Literal["mpc"]
    N: Annotated[int, Field(ge=1)]
    Q: Optional[Weight] = None
    R: Weight
    S: Optional[Weight] = None
    P: Union[Literal["dare"], List[List[Finite]]] = "dare"
    Qy: Optional[Weight] = None
    Nu: Optional[Annotated[int, Field(ge=1)]] = None
    blocks: Optional[List[Annotated[int, Field(ge=1)]]] = None
    y_scale: Optional[Union[PositiveFinite, List[PositiveFinite]]] = None
    u_scale: Optional[Union[PositiveFinite, List[PositiveFinite]]] = None
    observer: Literal["none", "kalman"] = "none"
    disturbance: Literal["input", "output", "none"] = "input"
    process_cov: Optional[Union[NonNegFinite, List[NonNegFinite]]] = None
    disturbance_cov: Union[NonNegFinite, List[NonNegFinite]] = 1e-2
    meas_var: Union[PositiveFinite, List[PositiveFinite]] = 1e-3

    @model_validator(mode="after")
    def _one_horizon(self):
        if self.blocks is not None and self.Nu is not None:
            raise ValueError("give either Nu (a control horizon) or blocks (move blocking), not both")
        if self.observer == "none" and (self.process_cov is not None or self.disturbance != "input"):
            raise ValueError("disturbance and process_cov need observer = 'kalman'")
        if self.observer == "kalman" and self.disturbance != "none" and np.any(np.asarray(self.disturbance_cov) == 0):
            raise ValueError(f"disturbance_cov = 0 makes the Kalman gain of the disturbance states zero, so the "
                             f"disturbance is never estimated and its offset stays (what disturbance = "
                             f"{self.disturbance!r} is for); give a positive variance, or disturbance = 'none'")
        return self


class ClarkeController(_TrackedController):
    """``type = "clarke"``: Clarke's GPC (Kobayashi et al. 1999 section 3.1, Yanou et al. section 4.1), SISO or
    MIMO (the matrix-polynomial GPC, Camacho and Bordons 2007 section 6.1): ``lam`` one number or one per
    input, ``delta`` (the weight of each output's error, 1 by default) one number or one per output."""

    type: Literal["clarke"]
    N1: Annotated[int, Field(ge=1)] = 1
    N2: Annotated[int, Field(ge=1)]
    Nu: Optional[Annotated[int, Field(ge=1)]] = None
    lam: Union[NonNegFinite, List[NonNegFinite]]
    delta: Union[NonNegFinite, List[NonNegFinite]] = 1.0
    C: List[Finite] = Field(default_factory=lambda: [1.0])
    integrate: bool = True

    @model_validator(mode="after")
    def _horizons(self):
        if self.N2 < self.N1:
            raise ValueError(f"N2 = {self.N2} must be >= N1 = {self.N1}")
        if self.Nu is not None and self.Nu > self.N2:
            raise ValueError(f"Nu = {self.Nu} must be <= N2 = {self.N2}")
        return self


class StrongController(_TrackedController):
    """``type = "strong"``: the strongly stable GPC of Yanou et al. (eq 52) with parameter alpha."""

    type: Literal["strong"]
    N1: Annotated[int, Field(ge=1)] = 1
    N2: Annotated[int, Field(ge=1)] = 1
    Nu: Annotated[int, Field(ge=1)] = 1
    lam: NonNegFinite
    alpha: Finite = 1.0


class STCController(StrongController):
    """``type = "stc"``: the self-tuning strongly stable GPC of Yanou et al. (RLS, eqs 55-59).

    The horizons, lam and alpha as for ``strong``; ``nominal`` scales the true
    (model) parameters to give the initial estimate (0.8 in the paper).
    ``outlier_threshold`` (k > 1, 8) and ``outlier_scale`` (s_min > 0, 0.1, units of y) set the
    estimator's outlier test (:mod:`mpcgen.control.rls`).
    """

    type: Literal["stc"]
    nominal: PositiveFinite = 0.8
    Gamma0: PositiveFinite = 10.0
    forgetting: Annotated[float, Field(gt=0, le=1)] = 1.0
    outlier_threshold: Annotated[float, Field(gt=1, allow_inf_nan=False)] = 8.0
    outlier_scale: PositiveFinite = 0.1


class LQRController(_TrackedController):
    """``type = "lqr"``: discrete LQR state feedback (python-control's ``dlqr``) with set-point
    feed-forward u = Tu r + K (Tx r - x) for square plants (Tx, Tu of Kobayashi et al. 1999 eq 18)."""

    type: Literal["lqr"]
    Q: Weight
    R: Weight
    Qy: Optional[Weight] = None


class PDController(_TrackedController):
    """``type = "pd"``: static state feedback u = -K x (the PD laws of Hasegawa et al. 2004, Tables 1-2).

    ``gains`` maps state names to gains; ``gain_sets`` names alternatives and
    ``use`` picks one.
    """

    type: Literal["pd"]
    gains: Optional[Dict[str, Finite]] = None
    gain_sets: Optional[Dict[str, Dict[str, Finite]]] = None
    use: Optional[str] = None

    @model_validator(mode="after")
    def _one_source(self):
        if (self.gains is None) == (self.gain_sets is None):
            raise ValueError("give either 'gains' or 'gain_sets' (with 'use')")
        if self.gain_sets is not None:
            if self.use is None:
                raise ValueError(f"'use' must name one of the gain sets {sorted(self.gain_sets)}")
            if self.use not in self.gain_sets:
                hint = difflib.get_close_matches(self.use, list(self.gain_sets), n=1)
                raise ValueError(f"use = {self.use!r} is not a gain set; expected one of "
                                 f"{sorted(self.gain_sets)}" + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        return self

    def selected(self):
        """The gains in force, name -> value."""
        return dict(self.gains if self.gains is not None else self.gain_sets[self.use])


#: The schema of each controller type of ``[controller]``.
CONTROLLER_SCHEMAS = {"ogpc": OGPCController, "clarke": ClarkeController, "mpc": MPCController,
                      "strong": StrongController, "stc": STCController, "lqr": LQRController, "pd": PDController}

Controller = Annotated[Union[tuple(CONTROLLER_SCHEMAS.values())], Field(discriminator="type")]


Bound = Optional[Union[Finite, List[Finite]]]


def _not_nan(value):
    if value != value:
        raise ValueError("a bound must be a number or +-inf (TOML inf), not nan")
    return value


#: An output or state bound: a number or +-inf (no bound on that channel), never NaN.
BoundNumber = Annotated[float, Field(allow_inf_nan=True), AfterValidator(_not_nan)]

#: Output and state bounds: one value, one per channel, or a table by output (state) name.
ChannelBound = Optional[Union[BoundNumber, List[BoundNumber], Dict[str, BoundNumber]]]


class ConstraintsSection(_Strict):
    """``[constraints]``: input amplitude and rate bounds, output bounds, state bounds (MPC), per channel
    or one value (state bounds also by state name).  Output and state bounds are soft with an exact
    penalty (``softening = "soft"``, the default; ``soft_weight`` a number or ``"auto"``) or hard, over
    the prediction steps of ``window`` = [first, last] (all by default)."""

    u_min: Bound = None
    u_max: Bound = None
    du_min: Bound = None
    du_max: Bound = None
    y_min: ChannelBound = None
    y_max: ChannelBound = None
    x_min: ChannelBound = None
    x_max: ChannelBound = None
    softening: Literal["soft", "hard"] = "soft"
    soft_weight: Union[PositiveFinite, Literal["auto"]] = 1e4
    window: Optional[List[Annotated[int, Field(ge=1)]]] = None

    @field_validator("soft_weight")
    @classmethod
    def _exact_range(cls, value):
        if value != "auto" and soft_weight_problem(value):
            raise ValueError(soft_weight_problem(value))
        return value


class SolverSection(_Strict):
    """``[solver]``: the Python QP backend for simulation: ``mpcgen`` (default, mpcgen's own exact solver,
    the reference of the generated C), ``osqp``, ``quadprog``, ``daqp`` or any qpsolvers name; ``start``:
    ``"hot"`` (every QP from the previous sample's active set; the default) or ``"cold"`` (every QP from
    the unconstrained minimiser: the default with ``[certify]``, whose bound is for cold starts);
    ``method``: the QP method of the generated C, ``"dual"`` (the dual active-set method, mpcgen_qp.c; the
    default) or ``"box"`` (the bound-row method, mpcgen_box.c, whose Python reference and simulation
    backend is ``mpcgen-box``)."""

    backend: str = DEFAULT_QP_BACKEND
    start: Optional[Literal["hot", "cold"]] = None
    method: Literal["dual", "box"] = "dual"


Range = List[Finite]
RangeSpec = Union[Range, List[Range], Dict[str, Range]]


class CertifySection(_Strict):
    """``[certify]``: the parameter box over which the QP solver's iterations are certified
    (:mod:`mpcgen.certify`), one range per segment of the QP's parameter: ``x`` (state or estimate, by
    state name or one [low, high] per state), ``r`` (the set point of each output), ``u_prev``,
    ``sigma`` (integrator), ``d``, ``xs``, ``us``, ``yhist``, ``vhist`` as the controller has them;
    ``[low, high]`` for every entry or a list of pairs.  ``samples`` parameters of the box are
    checked against the bound after the partition (``check = true``)."""

    ranges: Dict[str, RangeSpec] = Field(default_factory=dict)
    max_regions: Annotated[int, Field(ge=1)] = 100000
    time_limit: PositiveFinite = 600.0
    samples: Annotated[int, Field(ge=0, le=10_000_000)] = 100000
    seed: Annotated[int, Field(ge=0)] = 0

    @model_validator(mode="before")
    @classmethod
    def _ranges_inline(cls, data):
        # the segments' ranges are written next to the options: collect every other key into ``ranges``
        if isinstance(data, dict):
            options = {"max_regions", "time_limit", "samples", "seed", "ranges"}
            ranges = dict(data.get("ranges", {}))
            ranges.update({k: v for k, v in data.items() if k not in options})
            data = {k: v for k, v in data.items() if k in options}
            data["ranges"] = ranges
        return data


class LimitsSection(_Strict):
    """``[limits]``: raise the size limits of :class:`mpcgen.app.limits.SizeLimits` for a large problem."""

    horizon: Annotated[int, Field(ge=1)] = SizeLimits.horizon
    variables: Annotated[int, Field(ge=1)] = SizeLimits.variables
    memory_mb: PositiveFinite = SizeLimits.memory_mb
    steps: Annotated[int, Field(ge=1)] = SizeLimits.steps
    runs: Annotated[int, Field(ge=1)] = SizeLimits.runs


class SignalSpec(_Strict):
    """A scalar or per-channel signal over time (set point, disturbance, frame motion).

    ``type``: ``constant`` (value), ``step`` (value from sample ``at``, or from
    time ``at_time`` in the model's time unit: seconds unless the model
    declares ``time_unit``, e.g. minutes for ``models/cstr.py``), ``square``
    (amplitude, period in samples, starting positive), ``random``
    (band-limited periodic random motion with standard deviation ``std`` and
    band ``band`` in cycles per time unit (Hz for a model in seconds), seeded;
    its derivative is exact), ``sequence`` (values, last one held), ``rate``
    (the time derivative of the disturbance named by ``of``: exact for
    ``random``, zero between the jumps of a step).  Values are deviations
    from the operating point; ``value`` and ``before`` may be one number for
    every channel or a list with one per channel.
    """

    type: Literal["constant", "step", "square", "random", "sequence", "rate"]
    value: Union[Finite, List[Finite]] = 0.0
    before: Union[Finite, List[Finite]] = 0.0
    at: Annotated[int, Field(ge=0)] = 0
    at_time: Optional[NonNegFinite] = None
    amplitude: Finite = 1.0
    period: Optional[Annotated[int, Field(ge=2)]] = None
    std: Optional[PositiveFinite] = None
    band: Optional[List[NonNegFinite]] = None
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    values: Optional[List[Finite]] = None
    of: Optional[str] = None

    @model_validator(mode="after")
    def _fields_of_type(self):
        if self.type == "square" and self.period is None:
            raise ValueError("a square signal needs 'period' (in samples)")
        if self.type == "random" and (self.std is None or self.band is None or len(self.band) != 2
                                      or not self.band[0] < self.band[1]):
            raise ValueError("a random signal needs 'std' and 'band' = [f_low, f_high] with f_low < f_high (Hz)")
        if self.type == "rate" and not self.of:
            raise ValueError("a rate signal needs 'of', the name of the disturbance it differentiates")
        if self.type == "sequence" and not self.values:
            raise ValueError("a sequence signal needs a non-empty 'values' list")
        return self


_PER_CHANNEL = TypeAdapter(Dict[str, SignalSpec])

#: A set point or disturbance of ``[simulation]``: one signal for every channel, or one per channel by name.
ChannelSignal = Optional[Union[SignalSpec, Dict[str, SignalSpec]]]


class SimulationSection(_Strict):
    """``[simulation]``: the closed-loop scenario.

    ``setpoint``, ``input_disturbance`` and ``output_disturbance`` are one
    signal table for every channel (``{type = "step", value = [1.0, 0.6]}``)
    or a table of signals keyed by output (input) name, each with its own
    type and time (``{y1 = {type = "step", value = 1.0, at = 4}, y2 = {...}}``;
    channels not named stay at the operating point).  Every value, like the
    bounds of ``[constraints]`` and ``x0``, is a deviation from the operating
    point; the results are absolute.
    """

    steps: Annotated[int, Field(ge=1)]
    plant: Literal["linear", "nonlinear"] = "linear"
    setpoint: ChannelSignal = None
    input_disturbance: ChannelSignal = None
    output_disturbance: ChannelSignal = None
    disturbance: Dict[str, SignalSpec] = Field(default_factory=dict)
    noise_std: NonNegFinite = 0.0
    process_noise_std: NonNegFinite = 0.0
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    feedback_cut: Optional[Annotated[int, Field(ge=0)]] = None
    x0: Dict[str, Finite] = Field(default_factory=dict)

    @field_validator("setpoint", "input_disturbance", "output_disturbance", mode="wrap")
    @classmethod
    def _one_or_per_channel(cls, value, handler):
        # Validated by hand so that an error's key path is the file's (setpoint.y1.value), without
        # the union branches pydantic would name.
        if value is None or isinstance(value, SignalSpec):
            return value
        if not isinstance(value, dict):
            raise ValueError("expected a signal table {type = ...} or a table of them keyed by channel name")
        if "type" in value:
            return SignalSpec.model_validate(value)
        if not value:
            raise ValueError("an empty table; give a signal {type = ...} or one per channel by name")
        return _PER_CHANNEL.validate_python(value)


class Problem(_Strict):
    """A whole problem file (:attr:`path`: the file it was read from, when it was read from one)."""

    _path: Optional[Path] = PrivateAttr(default=None)
    #: A run of a study (:func:`mpcgen.app.study.run_problem_of`): its [solver] is the base problem's, shared by
    #: the swept controllers, so a closed-form one among them may leave it unused.
    _study_run: bool = PrivateAttr(default=False)

    name: Optional[Name] = None
    description: Text = ""
    model: ModelSection
    operating_point: OperatingPointSection = Field(default_factory=OperatingPointSection)
    discretization: Optional[DiscretizationSection] = None
    controller: Controller
    constraints: Optional[ConstraintsSection] = None
    solver: SolverSection = Field(default_factory=SolverSection)
    simulation: Optional[SimulationSection] = None
    limits: LimitsSection = Field(default_factory=LimitsSection)
    certify: Optional[CertifySection] = None

    @property
    def path(self):
        """The resolved path of the problem file (None for a problem made in Python)."""
        return self._path


# ---------------------------------------------------------------------------------------- loading

def load_problem(path):
    """Read and validate a problem file.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    Problem
        The validated problem; :attr:`Problem.path` is the resolved file path
        (model paths inside are relative to it).

    Raises
    ------
    ProblemError
        Missing file, invalid TOML, or a schema violation (file, key path,
        expected and found in the message; the first violation only).
    """
    problem, _ = read_toml_file(path, Problem, ProblemError, "problem", CONTROLLER_SCHEMAS)
    problem._path = Path(path).resolve()
    return problem


# ---------------------------------------------------------------------------------------- signals

def signal_from_spec(spec, steps, Ts, n=1, where="signal"):
    """Sample a :class:`SignalSpec` into an array (steps, n) and, for random motion, its derivative.

    Returns
    -------
    values : ndarray, shape (steps, n)
    rates : ndarray or None
        The exact time derivative for ``random`` signals, else None.
    """
    k = np.arange(steps)
    t = k * Ts

    def vec(v):
        return as_channels(v, n, where, ProblemError)

    if spec.type == "constant":
        return np.tile(vec(spec.value), (steps, 1)), None
    if spec.type == "step":
        start = spec.at if spec.at_time is None else int(round(spec.at_time / Ts))
        out = np.tile(vec(spec.before), (steps, 1))
        out[start:] = vec(spec.value)
        return out, None
    if spec.type == "square":
        phase = (k // (spec.period // 2)) % 2
        col = np.where(phase == 0, spec.amplitude, -spec.amplitude)
        return np.tile(col.reshape(-1, 1), (1, n)), None
    if spec.type == "sequence":
        vals = np.asarray(spec.values, dtype=float)
        idx = np.minimum(k, vals.size - 1)
        return np.tile(vals[idx].reshape(-1, 1), (1, n)), None
    # random: periodic random motion, equal amplitudes in the band, random phases (seeded)
    rng = np.random.default_rng(spec.seed)
    period = steps * Ts
    f0 = 1.0 / period
    freqs = np.arange(1, int(spec.band[1] / f0) + 1) * f0
    freqs = freqs[freqs >= max(spec.band[0], f0)]
    if freqs.size == 0:
        raise ProblemError(f"{where}: the band {spec.band} Hz holds no harmonic of the run length {period:g} s")
    phases = rng.uniform(0, 2 * np.pi, freqs.size)
    arg = 2 * np.pi * np.outer(t, freqs) + phases
    x = np.sin(arg).sum(axis=1)
    xd = (2 * np.pi * freqs * np.cos(arg)).sum(axis=1)
    scale = spec.std / np.std(x)
    return np.tile((x * scale).reshape(-1, 1), (1, n)), np.tile((xd * scale).reshape(-1, 1), (1, n))


# ---------------------------------------------------------------------------------------- building

@dataclass
class BuiltProblem:
    """The objects of the data flow for one problem."""

    problem: Problem
    path: Path
    model: Any
    op: Any
    linear: Any          # ContinuousLTI or DiscreteLTI at the operating point
    sysd: Any            # DiscreteLTI used for design
    controller: Any      # a mpcgen.control.base.Controller

    @property
    def name(self):
        """The problem's name (the file stem unless given)."""
        return self.problem.name or self.path.stem


def generated_name(problem, prefix=None, prefix_field="prefix"):
    """The name and C prefix of a problem's generated controller, by the one rule of :mod:`mpcgen.names`.

    ``mpcgen check`` and ``mpcgen generate`` both call it, so a problem that checks generates.

    Parameters
    ----------
    problem : Problem
        A loaded problem (its name, or its file's stem when it gives none).
    prefix : str, optional
        The prefix asked for; the name in lowercase by default.
    prefix_field : str, optional
        What carries ``prefix``, for the message (``--prefix`` on the command line).

    Returns
    -------
    name, prefix : str

    Raises
    ------
    ProblemError
        The name is not a name, or the prefix (given, or the name's) breaks the rule; the message
        names the field that carries it.
    """
    from ..names import NAME_RE, prefix_problem

    path = problem.path
    where = f"{path}: " if path is not None else ""
    name = problem.name or (path.stem if path is not None else "controller")
    field = "name" if problem.name else f"name (not given: the file name {name!r})"
    if not NAME_RE.match(name):
        raise ProblemError(f"{where}{field}: {name!r} is not a name: expected letters, digits and underscores "
                           "starting with a letter; give name = \"...\"")
    if prefix is not None:
        reason = prefix_problem(prefix)
        if reason is not None:
            raise ProblemError(f"{prefix_field} {prefix!r} {reason}")
        return name, prefix
    reason = prefix_problem(name.lower())
    if reason is not None:
        raise ProblemError(f"{where}{field}: {name!r} is also the C prefix {name.lower()!r}, which {reason}; "
                           f"rename the problem or generate with --prefix")
    return name, name.lower()


def _model_path(problem, path):
    text = problem.model.path
    factory = ""
    if ":" in text and not (path.parent / text).is_file():
        text, factory = text.rsplit(":", 1)
        factory = ":" + factory
    full = (path.parent / text).resolve()
    if not full.is_file():
        raise ProblemError(f"{path}: model.path: model file {text!r} not found (relative to {path.parent})")
    return f"{full}{factory}"


@dataclass
class DesignContext:
    """What a controller builder gets besides its ``[controller]`` section.

    Attributes
    ----------
    sysd : DiscreteLTI
        The design model.
    constraints : Constraints or None
        ``[constraints]`` (None without the section or with no bound).
    backend : str
        ``[solver] backend``.
    where : str
        The problem file, for messages.
    model_name : str
    linear : ContinuousLTI or DiscreteLTI
        The linearisation before discretisation.
    """

    sysd: Any
    constraints: Any
    backend: str
    where: str
    model_name: str
    linear: Any = None


def _ogpc(c, ctx):
    from ..control.constrained import ConstrainedOGPC, SaturatedOGPC
    from ..control.ogpc import KalmanPredictor, OptimalGPC

    obs = None if c.observer == "none" else KalmanPredictor(ctx.sysd, meas_var=c.meas_var)
    g = OptimalGPC(ctx.sysd, c.N, np.asarray(c.lam, dtype=float), d=c.d, xi=c.xi, observer=obs)
    cons = ctx.constraints
    if cons is None:
        if c.Nu is not None:
            raise ProblemError(f"{ctx.where}: controller.Nu: a control horizon needs the QP form: add [constraints]")
        return g
    if c.limit_handling == "qp":
        return ConstrainedOGPC(g, cons, Nu=c.Nu, solver=ctx.backend)
    if cons.has_rate or cons.has_output:
        raise ProblemError(f"{ctx.where}: controller.limit_handling = {c.limit_handling!r} handles "
                           "amplitude bounds only; use 'qp' for rate or output bounds")
    mode = {"clip": "none", "clip_conditional": "conditional", "clip_back_calculation": "back_calculation"}
    return SaturatedOGPC(g, cons.u_min, cons.u_max, mode[c.limit_handling])


def _clarke(c, ctx):
    from ..control.clarke import ClarkeGPC
    from ..control.constrained_clarke import ConstrainedClarkeGPC

    law = ClarkeGPC.from_lti(ctx.sysd, c.N1, c.N2, c.Nu if c.Nu is not None else c.N2, c.lam,
                             C_poly=np.asarray(c.C), integrate=c.integrate, delta=c.delta)
    return law if ctx.constraints is None else ConstrainedClarkeGPC(law, ctx.constraints, solver=ctx.backend)


def _strong(c, ctx):
    from ..control.strong_stability import StronglyStableGPC, require_siso

    require_siso(ctx.sysd.ny, ctx.sysd.nu)
    return StronglyStableGPC.from_lti(ctx.sysd, c.N1, c.N2, c.Nu, c.lam, c.alpha)


def _stc(c, ctx):
    from ..control.clarke import ClarkeGPC
    from ..control.strong_stability import SelfTuningGPC, require_siso

    require_siso(ctx.sysd.ny, ctx.sysd.nu)
    A, B = ClarkeGPC.polynomials_from_lti(ctx.sysd)
    delay = int(np.argmax(np.abs(B) > 0)) + 1
    B = B[delay - 1:]
    A0 = np.concatenate([[1.0], c.nominal * A[1:]])
    ctrl = SelfTuningGPC(A0, c.nominal * B, c.N1, c.N2, c.Nu, c.lam, c.alpha, Gamma0=c.Gamma0,
                         forgetting=c.forgetting, delay=delay, outlier_threshold=c.outlier_threshold,
                         outlier_scale=c.outlier_scale)
    ctrl.sys = ctx.sysd
    return ctrl


def _lqr(c, ctx):
    from ..control.static import lqr

    # no continuous_model: the discrete LQR gain K does not close a loop with the continuous A, B
    return lqr(ctx.sysd, np.asarray(c.Q, dtype=float), np.asarray(c.R, dtype=float),
               None if c.Qy is None else np.asarray(c.Qy, dtype=float), track=c.track)


def _mpc(c, ctx):
    from ..control.mpc import MPC, MPCEstimator

    est = None
    if c.observer == "kalman":
        est = MPCEstimator(c.disturbance, None if c.process_cov is None else np.asarray(c.process_cov, dtype=float),
                           np.asarray(c.disturbance_cov, dtype=float), np.asarray(c.meas_var, dtype=float))
    return MPC(ctx.sysd, c.N, None if c.Q is None else np.asarray(c.Q, dtype=float), np.asarray(c.R, dtype=float),
               S=None if c.S is None else np.asarray(c.S, dtype=float),
               P=c.P if isinstance(c.P, str) else np.asarray(c.P, dtype=float),
               Qy=None if c.Qy is None else np.asarray(c.Qy, dtype=float),
               constraints=ctx.constraints, Nu=c.Nu, solver=ctx.backend, blocks=c.blocks, estimator=est,
               y_scale=c.y_scale, u_scale=c.u_scale, track=c.track)


def _pd(c, ctx):
    from ..control.static import StaticFeedback

    sysd = ctx.sysd
    gains = c.selected()
    unknown = [k for k in gains if k not in sysd.state_names]
    if unknown:
        hint = difflib.get_close_matches(unknown[0], list(sysd.state_names), n=1)
        raise ProblemError(f"{ctx.where}: controller.gains: {unknown[0]!r} is not a state of {ctx.model_name}; "
                           f"expected {', '.join(sysd.state_names)}" + (f" (did you mean {hint[0]!r}?)" if hint else ""))
    ctrl = StaticFeedback(np.array([[gains.get(n, 0.0) for n in sysd.state_names]]), sys=sysd)
    # the continuous loop of a PD: not with dead times (its gains on the shift registers have no continuous loop)
    ctrl.continuous_model = ctx.linear if ctx.linear is not None and ctx.linear.continuous \
        and not ctx.linear.input_delays else None
    return ctrl


#: The controller types that take ``[constraints]`` (the others would ignore them, so they refuse them).
CONSTRAINED_TYPES = ("ogpc", "clarke", "mpc")

#: The controller factory of problem files: ``[controller] type`` -> builder(section, DesignContext).
#: Adding a controller type is one schema in :data:`CONTROLLER_SCHEMAS` and one builder here.
CONTROLLER_BUILDERS = {"ogpc": _ogpc, "clarke": _clarke, "strong": _strong, "stc": _stc, "lqr": _lqr,
                       "mpc": _mpc, "pd": _pd}


def build(problem, path=None):
    """Turn a validated problem into model, operating point, linear models and controller.

    Parameters
    ----------
    problem : Problem
        From :func:`load_problem` (or made in Python with ``Problem.model_validate``).
    path : pathlib.Path, optional
        The problem file (paths inside are relative to it); :attr:`Problem.path` by default.

    Returns
    -------
    BuiltProblem
    """
    from ..plant.loader import load_model
    from ..qp.rows import Constraints

    path = Path(path) if path is not None else problem.path
    if path is None:
        raise ProblemError("build: the problem has no file path; pass path= (model paths are relative to it)")
    where = str(path)
    model_path = _model_path(problem, path)
    try:
        model = load_model(model_path, **problem.model.params)
    except MpcgenError as exc:
        raise type(exc)(f"{where}: model: {exc}") from None
    opp = problem.operating_point
    try:
        op = model.equilibrium(at=dict(opp.at), exact=opp.exact, release=opp.release, guess=dict(opp.guess))
    except MpcgenError as exc:
        raise type(exc)(f"{where}: operating_point: {exc}") from None
    linear = model.linearize(op)
    if model.time == "discrete":
        if problem.discretization is not None and problem.discretization.Ts != model.Ts:
            raise ProblemError(f"{where}: discretization.Ts: the model is discrete with Ts = {model.Ts:g}; "
                               f"remove [discretization] or set Ts = {model.Ts:g}")
        sysd = linear
    else:
        if problem.discretization is None:
            raise ProblemError(f"{where}: discretization: required for the continuous model {model.name}")
        d = problem.discretization
        try:
            sysd = linear.discretize(d.Ts, d.method, d.prewarp)
        except MpcgenError as exc:
            raise ProblemError(f"{where}: discretization: Ts = {d.Ts:g} with method {d.method!r}: {exc}") from None
    cons = None
    if problem.constraints is not None:
        values = problem.constraints.model_dump()
        for key, names, what in (("x_min", sysd.state_names, "a state"), ("x_max", sysd.state_names, "a state"),
                                 ("y_min", sysd.output_names, "an output"), ("y_max", sysd.output_names, "an output")):
            if isinstance(values[key], dict):       # bounds by state or output name; the others unbounded
                unknown = [n for n in values[key] if n not in names]
                if unknown:
                    raise ProblemError(f"{where}: constraints.{key}.{unknown[0]}: not {what} of {model.name}; "
                                       f"expected one of {', '.join(names)}")
                default = -np.inf if key.endswith("_min") else np.inf
                values[key] = [values[key].get(n, default) for n in names]
        if problem.controller.type != "mpc" and (values["x_min"] is not None or values["x_max"] is not None):
            raise ProblemError(f"{where}: constraints.x_min/x_max: state bounds are supported by the mpc "
                               f"controller only, not {problem.controller.type!r}")
        cons = Constraints(**values)
        cons = cons if cons.any else None
    c = problem.controller
    if cons is not None and c.type not in CONSTRAINED_TYPES:
        raise ProblemError(f"{where}: constraints: the {c.type!r} controller has no constraint handling and would "
                           f"ignore them; bounds are supported by {', '.join(CONSTRAINED_TYPES)} (remove [constraints] "
                           "or choose one of those)")
    check_size(c, sysd.nx, sysd.nu, sysd.ny, problem.constraints, SizeLimits(**problem.limits.model_dump()),
               None if problem.simulation is None else problem.simulation.steps, where)
    _check_track(c, sysd, where, model.name)
    ctx = DesignContext(sysd, cons, problem.solver.backend, where, model.name, linear)
    try:
        ctrl = CONTROLLER_BUILDERS[c.type](c, ctx)
    except ProblemError:
        raise
    except MpcgenError as exc:
        raise type(exc)(f"{where}: controller: {exc}") from None
    _set_qp_start(problem, ctrl, where)
    _set_qp_method(problem, ctrl, where)
    if solver_ignored(problem, ctrl) and not problem._study_run and not _saturating(problem):
        raise ProblemError(f"{where}: solver: the {c.type!r} controller here is a closed-form law that solves no "
                           "QP and would ignore [solver]; remove [solver] (or add [constraints] to a controller "
                           f"with a QP form: {', '.join(CONSTRAINED_TYPES)})")
    return BuiltProblem(problem, path, model, op, linear, sysd, ctrl)


def _check_track(c, sysd, where, model_name):
    """``[controller] track``: known output names, each once, and a subset only where supported."""
    if c.track is None:
        return
    names = list(sysd.output_names)
    for i, name in enumerate(c.track):
        if name not in names:
            hint = difflib.get_close_matches(name, names, n=1)
            raise ProblemError(f"{where}: controller.track[{i}]: {name!r} is not an output of {model_name}; expected "
                               f"some of {', '.join(names)}" + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        if name in c.track[:i]:
            raise ProblemError(f"{where}: controller.track[{i}]: {name!r} is named twice")
    if c.type not in TRACKING_TYPES and sorted(c.track) != sorted(names):
        raise ProblemError(f"{where}: controller.track: the {c.type!r} controller tracks every output "
                           f"({', '.join(names)}); tracked outputs fewer than the measured ones are supported by "
                           f"{', '.join(TRACKING_TYPES)}")


def solver_ignored(problem, ctrl):
    """Whether the problem file gives ``[solver]`` to a controller that solves no QP (which ignores it).

    Parameters
    ----------
    problem : Problem
    ctrl : Controller
        Its built controller.

    Returns
    -------
    bool
    """
    return "solver" in problem.model_fields_set and getattr(ctrl, "qp", None) is None


def _saturating(problem):
    """The constrained optimal GPC with ``limit_handling`` a saturation mode: the documented switch of one
    constrained problem between the QP and saturation (tests, studies) keeps its [solver] for the QP mode."""
    c = problem.controller
    return problem.constraints is not None and getattr(c, "limit_handling", "qp") != "qp"


def _set_qp_start(problem, ctrl, where):
    """``[solver] start`` (cold with ``[certify]`` unless given) onto the controller's QP."""
    start = problem.solver.start
    has_qp = getattr(ctrl, "qp", None) is not None
    if problem.certify is not None:
        if not has_qp:
            raise ProblemError(f"{where}: certify: the {problem.controller.type!r} controller solves no QP "
                               f"(certification bounds a QP solver's iterations; add [constraints] or remove "
                               f"[certify])")
        if start == "hot":
            raise ProblemError(f"{where}: solver.start: the certified bound is for a cold start every sample; "
                               f"set start = \"cold\" or remove it (or remove [certify])")
        start = "cold"
    if start is not None and not has_qp:
        raise ProblemError(f"{where}: solver.start: the {problem.controller.type!r} controller solves no QP")
    if start is not None:
        ctrl.qp_start = start


def _set_qp_method(problem, ctrl, where):
    """``[solver] method``: the bound-row method puts the ``mpcgen-box`` backend (its Python reference)
    behind the controller (with [certify] the certificate is the bound-row method's); refused with other
    backends."""
    s = problem.solver
    if s.method == "dual":
        return
    if getattr(ctrl, "qp", None) is None:
        raise ProblemError(f"{where}: solver.method: the {problem.controller.type!r} controller solves no QP "
                           f"(method = \"box\" needs [constraints]; remove it)")
    if s.backend not in ("mpcgen", "mpcgen-box"):
        raise ProblemError(f"{where}: solver.method: method = \"box\" simulates with its own reference "
                           f"(backend \"mpcgen-box\"), not backend {s.backend!r}; remove backend or set it to "
                           f"\"mpcgen-box\"")
    ctrl.qp_method = "box"
    ctrl.solver_name = "mpcgen-box"
    ctrl.__dict__.pop("_solver", None)
