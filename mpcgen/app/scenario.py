"""Running the simulation scenario of a problem file, and the metrics of a run.

:func:`run_problem` takes a :class:`~mpcgen.app.problem.BuiltProblem`, makes the
plant (the discretised linear model at its operating point, or the nonlinear
CasADi model integrated between samples), samples the scenario's signals and
runs :func:`mpcgen.app.sim.simulate` with the problem's controller.  Problem
files give bounds, set points, disturbances and x0 as deviations from the
operating point; the run is in absolute values for both plants, and
:func:`problem_bounds` gives the bounds in that same absolute frame.

:func:`run_metrics` computes the metrics of every output (IAE, offset, std
over the whole run; rise time, overshoot and settling time on the first
set-point segment, see :func:`mpcgen.app.metrics.step_segments`), of every
input (its extremes and, given the bounds, its activity) and one aggregate of
each metric for ranking (:data:`AGGREGATES`).
"""

from __future__ import annotations

import math

import numpy as np

from .metrics import iae, input_activity, offset, output_activity, step_segments
from .problem import ProblemError, SignalSpec, signal_from_spec
from .sim import LinearPlant, NonlinearPlant, simulate

__all__ = ["run_problem", "scenario_metrics", "run_metrics", "problem_bounds", "metric_unit", "METRIC_NAMES",
           "OUTPUT_METRICS", "INPUT_METRICS", "ACTIVITY_METRICS", "AGGREGATES"]

#: Metrics of one output channel.
OUTPUT_METRICS = ("rise_time", "overshoot_pct", "settling_time", "iae", "offset", "abs_offset", "std")
#: Metrics of one input channel.
INPUT_METRICS = ("u_min", "u_max", "u_range")
#: Every metric a study may rank by (the aggregates of :data:`AGGREGATES`).
METRIC_NAMES = OUTPUT_METRICS + INPUT_METRICS
#: The activity of one input (and ``y_outside_pct`` of one output), see :func:`mpcgen.app.metrics.input_activity`.
ACTIVITY_METRICS = ("u_at_max_pct", "u_at_min_pct", "u_at_bound_pct", "du_at_bound_pct", "sum_abs_du",
                    "max_abs_du")

#: How the metric of a run is made from those of its channels (the same number for one channel).
AGGREGATES = {
    "rise_time": "the largest over the outputs with a set-point step",
    "overshoot_pct": "the largest over the outputs with a set-point step",
    "settling_time": "the largest over the outputs with a set-point step (NaN if one of them does not settle)",
    "iae": "the sum over the outputs (each in its own unit)",
    "offset": "the offset of the output with the largest |offset|",
    "abs_offset": "the largest over the outputs",
    "std": "the largest over the outputs",
    "u_min": "the smallest over the inputs",
    "u_max": "the largest over the inputs",
    "u_range": "the largest over the inputs",
    "u_at_max_pct": "the largest over the inputs with an upper bound",
    "u_at_min_pct": "the largest over the inputs with a lower bound",
    "u_at_bound_pct": "the largest over the inputs with amplitude bounds",
    "du_at_bound_pct": "the largest over the inputs with rate bounds",
    "y_outside_pct": "the largest over the outputs with bounds",
    "sum_abs_du": "the sum over the inputs (each in its own unit)",
    "max_abs_du": "the largest over the inputs",
}


def _channel_signal(spec, T, Ts, names, where, kind, untracked=()):
    """A set point or disturbance of ``[simulation]`` as (T, n): one signal for all channels or one per name
    (``untracked``: the outputs without set points, named in the error)."""
    n = len(names)
    if spec is None:
        return None
    if isinstance(spec, SignalSpec):
        return signal_from_spec(spec, T, Ts, n, where)[0]
    out = np.zeros((T, n))
    for name, sub in spec.items():
        if name not in names:
            if kind == "an output" and name in untracked:
                raise ProblemError(f"{where}.{name}: {name!r} is measured only (not in controller.track), so it "
                                   f"has no set point; the tracked outputs are {', '.join(names)}")
            raise ProblemError(f"{where}.{name}: not {kind} of the plant; expected one of {', '.join(names)}")
        out[:, names.index(name)] = signal_from_spec(sub, T, Ts, 1, f"{where}.{name}")[0][:, 0]
    return out


def scenario_signals(built, steps=None):
    """The plant and the signals of a problem's ``[simulation]``, every name checked.

    ``mpcgen check`` calls this so that a scenario that would fail in
    ``simulate`` (an unknown channel, state or disturbance, a rate of a
    disturbance that is not given) fails at check time with the same message.

    Parameters
    ----------
    built : BuiltProblem
    steps : int, optional
        Override the scenario's number of samples.

    Returns
    -------
    dict
        ``plant``, ``T`` and the keyword arguments of :func:`mpcgen.sim.simulate`
        (``r``, ``x0``, ``w``, ``input_disturbance``, ``output_disturbance``, ...), deviations from
        the operating point as in the file.
    """
    sim = built.problem.simulation
    where = str(built.path)
    if sim is None:
        raise ProblemError(f"{where}: simulation: the problem has no [simulation] section")
    limit = built.problem.limits.steps
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps < 1 or steps > limit):
        raise ProblemError(f"{where}: --steps {steps}: beyond the limit of {limit:,} samples of [limits] steps; "
                           "shorten the run or raise [limits] steps in the problem file" if isinstance(steps, int)
                           and steps > limit else f"{where}: --steps {steps!r}: expected a whole number of samples "
                           "of at least 1")
    T = int(steps or sim.steps)
    Ts = built.sysd.Ts
    if sim.plant == "linear":
        plant = LinearPlant(built.sysd, op=built.sysd.op if built.sysd.op is not None else built.op)
    else:
        plant = NonlinearPlant(built.model, Ts=None if built.model.time == "discrete" else Ts, op=built.op)
    ctrl = built.controller
    H = ctrl.horizon
    nw = plant.nw
    outputs, inputs = list(plant.output_names), list(plant.input_names)
    if sim.setpoint is not None and not getattr(ctrl, "accepts_setpoints", True):
        raise ProblemError(f"{where}: simulation.setpoint: the {built.problem.controller.type!r} controller has no "
                           "set-point gain and would ignore the set point; remove it (or use lqr or mpc)")
    track = built.problem.controller.track          # [controller] track, validated by build
    tracked = outputs if track is None else [n for n in outputs if n in track]
    r = _channel_signal(sim.setpoint, T + H + 1, Ts, tracked, f"{where}: simulation.setpoint", "an output",
                        [n for n in outputs if n not in tracked])
    du = _channel_signal(sim.input_disturbance, T, Ts, inputs, f"{where}: simulation.input_disturbance", "an input")
    dy = _channel_signal(sim.output_disturbance, T, Ts, outputs, f"{where}: simulation.output_disturbance",
                         "an output")
    w = np.zeros((T, nw))
    names = list(plant.disturbance_names)
    rates = {}
    for name, spec in sim.disturbance.items():
        if name not in names:
            raise ProblemError(f"{where}: simulation.disturbance.{name}: not a disturbance of the plant; "
                               f"expected one of {', '.join(names) or '(none)'}")
        if spec.type == "rate":
            continue
        vals, rate = signal_from_spec(spec, T, Ts, 1, f"{where}: simulation.disturbance.{name}")
        w[:, names.index(name)] = vals[:, 0]
        rates[name] = np.zeros(T) if rate is None else rate[:, 0]
    for name, spec in sim.disturbance.items():
        if spec.type == "rate":
            if spec.of not in rates:
                raise ProblemError(f"{where}: simulation.disturbance.{name}.of: {spec.of!r} is not a "
                                   f"disturbance given in this scenario")
            w[:, names.index(name)] = rates[spec.of]
    x0 = None
    if sim.x0:
        x0 = np.zeros(plant.nx)
        for k, v in sim.x0.items():
            if k not in plant.state_names:
                raise ProblemError(f"{where}: simulation.x0.{k}: not a state; expected one of "
                                   f"{', '.join(plant.state_names)}")
            x0[list(plant.state_names).index(k)] += v
    return {"plant": plant, "T": T, "r": r, "x0": x0, "w": w, "input_disturbance": du,
            "output_disturbance": dy, "noise_std": sim.noise_std, "seed": sim.seed,
            "feedback_cut": sim.feedback_cut, "process_noise_std": sim.process_noise_std}


def run_problem(built, steps=None):
    """Simulate a problem's scenario (:func:`scenario_signals`, then :func:`mpcgen.sim.simulate`).

    Parameters
    ----------
    built : BuiltProblem
    steps : int, optional
        Override the scenario's number of samples.

    Returns
    -------
    SimResult
        Absolute values for the linear plant (made with its operating point)
        and the nonlinear one alike.
    """
    sig = scenario_signals(built, steps)
    plant, T = sig.pop("plant"), sig.pop("T")
    return simulate(plant, built.controller, T, **sig)


# ------------------------------------------------------------------------------------------ bounds

def _pairs(lo, hi, n, where, names=()):
    from ..normalize import as_channels

    names = list(names)
    if isinstance(lo, dict):                 # a table by channel name (checked by build): the others unbounded
        lo = [lo.get(name, -math.inf) for name in names]
    if isinstance(hi, dict):
        hi = [hi.get(name, math.inf) for name in names]
    lo = as_channels(lo, n, where + "_min", ProblemError)
    hi = as_channels(hi, n, where + "_max", ProblemError)

    def fin(v, j):
        return None if v is None or not math.isfinite(v[j]) else float(v[j])

    return [[fin(lo, j), fin(hi, j)] for j in range(n)]


def problem_bounds(problem, res):
    """The bounds of ``[constraints]`` per channel, in the frame of a run (absolute for problem files).

    Parameters
    ----------
    problem : Problem
    res : SimResult
        Its ``op`` gives the frame: ``u_op + u_min`` ... (zero for a plant in
        deviations).

    Returns
    -------
    dict
        ``{"u": [[lo, hi] per input], "du": [[lo, hi] per input], "y": [[lo, hi] per output]}``,
        None for a missing (or infinite) bound; ``du`` is frame-free.
    """
    nu, ny = res.u.shape[1], res.y.shape[1]
    c = problem.constraints
    if c is None:
        return {"u": [[None, None]] * nu, "du": [[None, None]] * nu, "y": [[None, None]] * ny}
    u_op = np.asarray(res.op.get("u", np.zeros(nu)), dtype=float).reshape(-1) if res.op else np.zeros(nu)
    y_op = np.asarray(res.op.get("y", np.zeros(ny)), dtype=float).reshape(-1) if res.op else np.zeros(ny)
    where = str(problem.path) + ": constraints." if problem.path else "constraints."

    def shift(pairs, op):
        return [[None if b is None else float(b + op[j]) for b in pair] for j, pair in enumerate(pairs)]

    return {"u": shift(_pairs(c.u_min, c.u_max, nu, where + "u"), u_op),
            "du": _pairs(c.du_min, c.du_max, nu, where + "du"),
            "y": shift(_pairs(c.y_min, c.y_max, ny, where + "y", (res.names or {}).get("y", ())), y_op)}


# ------------------------------------------------------------------------------------------ metrics

def metric_unit(name, y_unit="", u_unit="", time_unit="s"):
    """The unit of a metric for a channel of unit ``y_unit`` (outputs) or ``u_unit`` (inputs)."""
    if name in ("rise_time", "settling_time"):
        return time_unit
    if name.endswith("_pct"):
        return "%"
    if name == "iae":
        return f"{y_unit} {time_unit}".strip() if y_unit else time_unit
    if name in ("offset", "abs_offset", "std"):
        return y_unit
    return u_unit


def _nan_max(values):
    vals = [v for v in values if v is not None]
    if not vals:
        return float("nan")
    return float("nan") if any(not math.isfinite(v) for v in vals) else float(max(vals))


def _aggregate(outputs, inputs):
    stepped = [m for m in outputs.values() if m["segment"] is not None]
    agg = {k: _nan_max([m[k] for m in stepped]) for k in ("rise_time", "overshoot_pct", "settling_time")}
    agg["iae"] = float(sum(m["iae"] for m in outputs.values()))
    worst = max(outputs.values(), key=lambda m: abs(m["offset"]) if math.isfinite(m["offset"]) else math.inf)
    agg["offset"] = worst["offset"]
    agg["std"] = _nan_max([m["std"] for m in outputs.values()])
    agg["abs_offset"] = _nan_max([m["abs_offset"] for m in outputs.values()])
    agg["u_min"] = float(min(m["u_min"] for m in inputs.values()))
    agg["u_max"] = float(max(m["u_max"] for m in inputs.values()))
    agg["u_range"] = float(max(m["u_range"] for m in inputs.values()))
    return {k: agg[k] for k in METRIC_NAMES}


def aggregate_activity(inputs, outputs=None):
    """The activity of a run from that of its channels (:data:`AGGREGATES`); None where no channel has the bound."""
    out = {}
    for k in ACTIVITY_METRICS:
        vals = [a[k] for a in inputs.values() if a.get(k) is not None]
        if k == "sum_abs_du":
            out[k] = float(sum(vals))
        else:
            out[k] = float(max(vals)) if vals else None
    vals = [a["y_outside_pct"] for a in (outputs or {}).values() if a.get("y_outside_pct") is not None]
    out["y_outside_pct"] = float(max(vals)) if vals else None
    return out


def run_metrics(res, bounds=None):
    """The metrics of a run: per output, per input, and their aggregates.

    Parameters
    ----------
    res : SimResult
    bounds : dict, optional
        From :func:`problem_bounds` (the frame of ``res``); adds the activity
        of every input and the share of samples outside its bounds of every output.

    Returns
    -------
    dict
        ``metrics``: the aggregate of each of :data:`METRIC_NAMES` (for one
        output and one input, that channel's numbers); ``outputs``: name ->
        the :data:`OUTPUT_METRICS`, ``segment`` (the first set-point segment,
        whose step metrics these are, or None) and ``segments`` (all of them,
        see :func:`mpcgen.app.metrics.step_segments`), and ``y_outside_pct``
        with bounds; ``inputs``: name -> the :data:`INPUT_METRICS` and, with
        bounds, the :data:`ACTIVITY_METRICS`; ``activity``: their aggregates
        (with bounds); ``units``: metric -> unit of the aggregate ("" when
        the channels' units differ) and ``per_channel_units``.
    """
    t = np.asarray(res.t, dtype=float)
    outputs, inputs = {}, {}
    ynames, unames = res.names.get("y") or [], res.names.get("u") or []
    for j, name in enumerate(ynames):
        y, r = res.y[:, j], res.r[:, j]
        y_rest = float(res.op["y"][j]) if res.op and len(res.op.get("y", ())) > j else None
        segs = step_segments(t, y, r, res.events, name, y_rest=y_rest)
        first = segs[0] if segs else None
        m = {k: (first[k] if first else float("nan")) for k in ("rise_time", "overshoot_pct", "settling_time")}
        m["iae"] = iae(t, r - y)
        m["offset"] = offset(y, r)
        m["abs_offset"] = abs(m["offset"])
        m["std"] = float(np.std(y - np.mean(y)))
        m["segment"] = first
        m["segments"] = segs
        if bounds is not None:
            m["y_outside_pct"] = output_activity(y, *bounds["y"][j])
        outputs[name] = m
    u_op = np.asarray(res.op.get("u", np.zeros(len(unames))), dtype=float).reshape(-1) if res.op else \
        np.zeros(len(unames))
    for i, name in enumerate(unames):
        u = res.u[:, i]
        m = {"u_min": float(np.min(u)), "u_max": float(np.max(u))}
        m["u_range"] = m["u_max"] - m["u_min"]
        if bounds is not None:
            act = input_activity(u, {"u": bounds["u"][i], "du": bounds["du"][i]}, tol=1e-3, u_op=float(u_op[i]))
            act.pop("y_outside_pct")
            m.update(act)
        inputs[name] = m
    out = {"metrics": _aggregate(outputs, inputs), "outputs": outputs, "inputs": inputs}
    if bounds is not None:
        out["activity"] = aggregate_activity(inputs, outputs)
    yu = [res.unit("y", j) for j in range(len(ynames))]
    uu = [res.unit("u", i) for i in range(len(unames))]
    one_y = yu[0] if len(set(yu)) == 1 else ""
    one_u = uu[0] if len(set(uu)) == 1 else ""
    out["units"] = {k: metric_unit(k, one_y, one_u, res.time_unit) for k in METRIC_NAMES}
    if len(set(yu)) > 1:
        for k in ("iae", "offset", "abs_offset", "std"):
            out["units"][k] = ""
    if len(set(uu)) > 1:
        for k in INPUT_METRICS:
            out["units"][k] = ""
    out["per_channel_units"] = {
        "outputs": {n: {k: metric_unit(k, yu[j], "", res.time_unit) for k in OUTPUT_METRICS}
                    for j, n in enumerate(ynames)},
        "inputs": {n: {k: metric_unit(k, "", uu[i], res.time_unit) for k in INPUT_METRICS + ("sum_abs_du",
                                                                                              "max_abs_du")}
                   for i, n in enumerate(unames)}}
    for n in out["per_channel_units"]["inputs"]:
        for k in ("u_at_max_pct", "u_at_min_pct", "u_at_bound_pct", "du_at_bound_pct"):
            out["per_channel_units"]["inputs"][n][k] = "%"
    return out


def scenario_metrics(res):
    """The aggregate metrics of a run (``run_metrics(res)["metrics"]``): for one output and one input,
    that channel's rise time, overshoot and settling time (on its first set-point segment), IAE, offset
    and std, and the input's extremes."""
    return run_metrics(res)["metrics"]
