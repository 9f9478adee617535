"""Closed-loop simulation on linear and nonlinear plants.

A plant advances one sample with the input held (zero-order hold):
:class:`LinearPlant` wraps a :class:`~mpcgen.plant.lti.DiscreteLTI`;
:class:`NonlinearPlant` integrates a continuous CasADi model between samples
with CVODES (relative tolerance 1e-10, absolute 1e-12 by default), or steps a
discrete model.  Plants work in the model's own (absolute, physical)
variables; the controllers, designed on a linearisation, see deviations from
the plant's operating point, and :func:`simulate` does the shifting.  A
linear plant made with its operating point (``LinearPlant(sysd, op=sysd.op)``,
as problem files do) works in the same absolute variables as the nonlinear
plant, x = x_op + (deviation); without one its operating point is zero and its
variables are the deviations themselves.

Every argument of :func:`simulate` is a deviation from the plant's operating
point, as in problem files (set points ``r``, the initial state ``x0``, the
exogenous inputs ``w`` and the disturbances); every result is in the plant's
own variables.  ``r = 1`` is a unit step up on every plant, whether it works in
deviations or in absolute units: a Torricelli tank at y_op = 5 V is then driven
to 6 V.

A :class:`SimResult` holds absolute values in the frame of its plant, the
units of every channel and of time, the operating point, and the events of
the scenario (set-point changes, disturbance onsets, the feedback cut) that
the step metrics of :mod:`mpcgen.app.metrics` cut their segments at.

A controller is any :class:`~mpcgen.control.base.Controller`: it says what it
``measures`` (``"state"`` or ``"output"``) and how many set points after r(t) it
reads (``horizon``), and ``step(meas, r_future, feedback=True)`` gives the input.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import DimensionError, MpcgenError
from ..normalize import as_rows
from ..plant.delay import ShiftRegisters
from ..plant.lti import as_discrete_lti

__all__ = ["LinearPlant", "NonlinearPlant", "SimResult", "simulate", "signal_onsets"]


def _op_vector(values, n, what):
    v = np.zeros(n) if values is None else np.asarray(values, dtype=float).reshape(-1)
    if v.size != n:
        raise DimensionError(f"LinearPlant: the operating point's {what} has {v.size} entries, expected {n}")
    return v


class LinearPlant:
    """A discrete linear plant in deviations from an operating point.

    x+ = x_op + A (x - x_op) + B (u - u_op) + E (w - w_op),
    y  = y_op + C (x - x_op) + D (u - u_op) + Dw (w - w_op).

    Parameters
    ----------
    sysd : DiscreteLTI
    op : OperatingPoint, optional
        The point the deviations are taken from (``sysd.op`` for a
        linearisation, as :func:`mpcgen.app.scenario.run_problem` passes): the
        plant then works in the absolute variables of the model, like
        :class:`NonlinearPlant`.  Without it the operating point is zero and
        x, u, w, y are the deviations themselves.
    """

    def __init__(self, sysd, op=None):
        sysd = as_discrete_lti(sysd, "LinearPlant", error=MpcgenError)
        self.sys = sysd
        self.op = op
        self.Ts = sysd.Ts
        self.nx, self.nu, self.ny, self.nw = sysd.nx, sysd.nu, sysd.ny, sysd.nw
        self.x_op = _op_vector(getattr(op, "x", None), self.nx, "x")
        self.u_op = _op_vector(getattr(op, "u", None), self.nu, "u")
        self.w_op = _op_vector(getattr(op, "w", None), self.nw, "w")
        self.y_op = _op_vector(getattr(op, "y", None), self.ny, "y")
        self.state_names, self.input_names = sysd.state_names, sysd.input_names
        self.output_names, self.disturbance_names = sysd.output_names, sysd.disturbance_names
        self.units = {"x": list(sysd.state_units), "u": list(sysd.input_units), "y": list(sysd.output_units),
                      "w": list(sysd.disturbance_units)}
        self.time_unit = sysd.time_unit

    def output(self, x, u, w):
        """y at the current sample."""
        s = self.sys
        if self.op is None:
            return s.C @ x + s.D @ u + s.Dw @ w
        return self.y_op + s.C @ (x - self.x_op) + s.D @ (u - self.u_op) + s.Dw @ (w - self.w_op)

    def advance(self, x, u, w):
        """The state one sample later."""
        s = self.sys
        if self.op is None:
            return s.A @ x + s.B @ u + s.E @ w
        return self.x_op + s.A @ (x - self.x_op) + s.B @ (u - self.u_op) + s.E @ (w - self.w_op)


class NonlinearPlant:
    """A CasADi model advanced one sample at a time with the input and disturbance held.

    Parameters
    ----------
    model : Model
    Ts : float, optional
        Sampling time (continuous models); a discrete model uses its own.
    op : OperatingPoint, optional
        The point the controllers' deviations refer to; the model's default
        equilibrium when omitted.
    rtol, atol : float, optional
        CVODES tolerances.

    Notes
    -----
    A model with input dead times (:mod:`mpcgen.plant.delay`) has its shift
    registers as the last states of the plant (the past inputs, as in its
    discretisation): during sample k a delay of n samples feeds u(k - n) to the
    dynamics, which is exact for a dead time of n Ts under the zero-order hold.
    """

    def __init__(self, model, Ts=None, op=None, rtol=1e-10, atol=1e-12):
        self.model = model
        op = model.equilibrium() if op is None else op
        if model.time == "discrete":
            Ts = model.Ts
        elif Ts is None or not Ts > 0:
            raise MpcgenError(f"NonlinearPlant of the continuous model {model.name} needs Ts > 0, got {Ts!r}")
        self.Ts = float(Ts)
        regs = None
        if model.delays:
            regs = ShiftRegisters(model.delays, model.input_names, self.Ts,
                                  model.state_names + model.input_names + model.output_names + model.disturbance_names,
                                  f"model {model.name}",
                                  model.time_unit, model.input_units)
            op = regs.augment_point(op)
        self._regs = regs
        self._nxm = model.nx
        self.nx = model.nx + (regs.count if regs else 0)
        self.nu, self.ny, self.nw = model.nu, model.ny, model.nw
        self.op = op
        self.x_op, self.u_op, self.w_op, self.y_op = op.x, op.u, op.w, op.y
        self.state_names = list(model.state_names) + (list(regs.state_names) if regs else [])
        self.input_names = model.input_names
        self.output_names, self.disturbance_names = model.output_names, model.disturbance_names
        self.units = {"x": list(model.state_units) + (list(regs.state_units) if regs else []),
                      "u": model.input_units, "y": model.output_units, "w": model.disturbance_units}
        self.time_unit = model.time_unit
        self._p = model.p_value
        ud = model.ud                               # empty without delays
        self._h = ca.Function("h", [model.x, model.u, ud, model.w, model.p], [model.h_delayed])
        if model.time == "discrete":
            self._F = ca.Function("F", [model.x, model.u, ud, model.w, model.p], [model.f_delayed])
            self._integrator = None
        else:
            pv = ca.vertcat(model.u, ud, model.w, model.p)
            self._integrator = ca.integrator("plant", "cvodes", {"x": model.x, "p": pv, "ode": model.f_delayed},
                                             0.0, self.Ts, {"abstol": atol, "reltol": rtol})
        self.rtol, self.atol = rtol, atol

    def _late(self, x, u):
        """The delayed inputs now (from the registers) and the model's own states."""
        if self._regs is None:
            return x, np.zeros(0)
        x = np.asarray(x, dtype=float)
        return x[:self._nxm], self._regs.taps(u, x[self._nxm:])

    def output(self, x, u, w):
        """y at the current sample."""
        xm, ud = self._late(x, u)
        return np.array(self._h(xm, u, ud, w, self._p), dtype=float).reshape(-1)

    def advance(self, x, u, w):
        """The state one sample later (CVODES with the input held; the registers shifted)."""
        xm, ud = self._late(x, u)
        if self._integrator is None:
            nxt = np.array(self._F(xm, u, ud, w, self._p), dtype=float).reshape(-1)
        else:
            try:
                res = self._integrator(x0=xm, p=np.concatenate([u, ud, w, self._p]))
            except RuntimeError as exc:
                raise MpcgenError(f"integrating {self.model.name} failed at x = {x}: "
                                  f"{str(exc).splitlines()[-1]}") from None
            nxt = np.array(res["xf"], dtype=float).reshape(-1)
        if self._regs is None:
            return nxt
        return np.concatenate([nxt, self._regs.shift(u, np.asarray(x, dtype=float)[self._nxm:])])


@dataclass
class SimResult:
    """Trajectories of a closed-loop run, one row per sample, in the plant's (absolute) variables.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Time, in ``time_unit``.
    y, u, x, r, w : ndarray
        Outputs, inputs, states, set points and disturbances (``r`` per output: an output the
        controller does not track holds its operating value there).
    names : dict
        Names of the columns of y, u, x, w.
    units : dict
        Units of the columns of y, u, x, w ("" where the model declares none).
    time_unit : str
        The unit of ``t`` (the model's, "s" by default).
    op : dict
        The operating point the controller's deviations refer to: ``x``,
        ``u``, ``w``, ``y`` (zeros for a plant in deviation variables).
    events : list of dict
        What happens when in the scenario, in order of sample: ``k``, ``t``,
        ``kind`` (``setpoint``, ``initial_state``, ``input_disturbance``,
        ``output_disturbance``, ``disturbance``, ``feedback_cut``) and
        ``channel`` (the output, input or disturbance name; None for the
        initial state and the cut).  A signal's event is its onset: a sample
        where it changes after being at rest (a step, each edge of a square
        wave, the start of a random motion).
    qp_failures : list of dict
        Samples where the controller's QP was not solved (``k``, ``status``);
        the controller then applied its fallback input.
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    x: np.ndarray
    r: np.ndarray
    w: np.ndarray
    names: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    time_unit: str = "s"
    op: dict = field(default_factory=dict)
    events: list = field(default_factory=list)
    qp_failures: list = field(default_factory=list)

    def unit(self, kind, j):
        """The unit of column ``j`` of ``kind`` (``"y"``, ``"u"``, ``"x"``, ``"w"``), "" if none."""
        units = self.units.get(kind) or []
        return units[j] if j < len(units) else ""

    def as_dict(self):
        """Lists for JSON."""
        return {"t": self.t.tolist(), "y": self.y.tolist(), "u": self.u.tolist(), "x": self.x.tolist(),
                "r": self.r.tolist(), "w": self.w.tolist(), "names": self.names, "units": self.units,
                "time_unit": self.time_unit, "op": {k: np.asarray(v).tolist() for k, v in self.op.items()},
                "events": self.events, "qp_failures": self.qp_failures}


def signal_onsets(values, rest=None):
    """Samples where a signal starts to move after being at rest, per column.

    Parameters
    ----------
    values : array_like, shape (T, n)
    rest : array_like, shape (n,), optional
        The value before the first sample (zeros by default).

    Returns
    -------
    list of (int, int)
        (sample, column) pairs in order of sample: k is an onset of column j
        when ``values[k, j] != values[k - 1, j]`` and the column was constant
        before (``values[k - 1, j] == values[k - 2, j]``), the samples before
        the first taking the value ``rest``.  A step has one onset, a square
        wave one per edge, a random motion only its start.
    """
    v = np.asarray(values, dtype=float)
    if v.ndim == 1:
        v = v.reshape(-1, 1)
    n = v.shape[1]
    rest = np.zeros(n) if rest is None else np.asarray(rest, dtype=float).reshape(n)
    padded = np.vstack([rest, rest, v])
    change = padded[2:] != padded[1:-1]
    at_rest = padded[1:-1] == padded[:-2]
    ks, js = np.nonzero(change & at_rest)
    return sorted(zip(ks.tolist(), js.tolist()))


def simulate(plant, controller, steps, r=None, x0=None, w=None, input_disturbance=None,
             output_disturbance=None, noise_std=0.0, seed=0, feedback_cut=None, process_noise_std=0.0):
    """Run a controller in closed loop with a plant.

    Parameters
    ----------
    plant : LinearPlant or NonlinearPlant
    controller : Controller
        With ``step(meas, r_future, feedback)``, ``measures`` and ``horizon`` (see the module).
    steps : int
        Number of samples.
    r : scalar, array_like or callable, optional
        Set point r(k) of the tracked outputs (``controller.nt`` columns: every output unless the
        controller was given ``track``), a deviation from the operating output (as in problem
        files; 0, the operating output, when omitted); sequences are extended
        with their last value so the controller can look ``horizon`` samples
        ahead.  ``SimResult.r`` holds it in the plant's variables, one column per output (a
        measured-only output has no set point: its column holds the operating output).
    x0 : array_like, optional
        Initial state, a deviation from the operating point's state (as a
        problem file's ``x0``; the operating point when omitted).
    w : array_like or callable, optional
        Exogenous plant inputs w(k) (e.g. the maglev frame motion), deviations
        from the operating point's w.
    input_disturbance, output_disturbance : array_like or callable, optional
        Added to the input the plant receives / to the measured output.
    noise_std : float, optional
        Standard deviation of white measurement noise (seeded by ``seed``).
    feedback_cut : int, optional
        From this sample on the feedback path is cut (Yanou et al., Figs 5-7):
        the controller gets ``feedback=False`` (its law sees the operating-point
        value; a self-tuning controller's identifier still sees the plant).
    process_noise_std : float, optional
        White noise added to every state after each sample (seeded with
        ``seed``); for the first-order plant of Yanou et al. this is the
        equation noise of A y = z^-1 B u + e.

    Returns
    -------
    SimResult
        In the plant's variables (absolute for a nonlinear plant and for a
        linear plant made with its operating point), with the scenario's
        events (:func:`signal_onsets` of the set points, relative to the
        operating output, and of the disturbances; the initial state when it
        is not the operating point; the feedback cut).
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise DimensionError(f"steps must be a positive integer, got {steps!r}")
    T = int(steps)
    H = int(controller.horizon)
    ny, nu, nx, nw = plant.ny, plant.nu, plant.nx, plant.nw
    tracked = getattr(controller, "tracked", None)
    cols = list(range(ny)) if tracked is None else list(tracked)
    nt = len(cols)                                                  # set points: the tracked outputs
    rr = np.tile(plant.y_op, (T + H + 1, 1))                        # measured-only outputs: their operating value
    if r is not None:                                               # r is a deviation: rr the absolute set point
        if callable(r):
            r = [r(k) for k in range(T + H + 1)]
        arr = np.asarray(r, dtype=float)
        if nt == 0:
            if arr.size and not np.all(arr == 0):
                raise DimensionError("r: the controller tracks no output (track = []), so a set point would be "
                                     "ignored")
            arr = np.zeros((1, 0))
        elif arr.ndim == 0 or (arr.ndim == 1 and nt > 1 and arr.size == nt):
            arr = np.tile(arr.reshape(1, nt), (T + H + 1, 1))       # constant set point
        elif arr.ndim == 1:
            arr = arr.reshape(-1, 1)
        if arr.ndim != 2 or arr.shape[1] != nt:
            what = "" if nt == ny else f" (the tracked outputs {', '.join(plant.output_names[i] for i in cols)})"
            raise DimensionError(f"r must be a constant or rows of {nt} set points{what}, got shape {np.shape(r)}")
        if not np.all(np.isfinite(arr)):
            raise DimensionError("r contains NaN or Inf")
        pad = max(0, T + H + 1 - arr.shape[0])
        rr[:, cols] = np.vstack([arr, np.tile(arr[-1:], (pad, 1))])[:T + H + 1] + plant.y_op[cols]
    W = as_rows(w, T, nw, "w")
    Du = as_rows(input_disturbance, T, nu, "input_disturbance")
    Dy = as_rows(output_disturbance, T, ny, "output_disturbance")
    rng = np.random.default_rng(seed)
    if x0 is not None:
        x0 = np.asarray(x0, dtype=float)
        if x0.size != nx or not np.all(np.isfinite(x0)):
            raise DimensionError(f"x0 must be {nx} finite deviations from the operating state, got {x0.tolist()}")
    x = plant.x_op.copy() if x0 is None else plant.x_op + x0.reshape(nx)
    controller.reset()
    X, Y, U, Wl = np.zeros((T, nx)), np.zeros((T, ny)), np.zeros((T, nu)), np.zeros((T, nw))
    failures = []
    u_prev = plant.u_op.copy()
    for k in range(T):
        wk = plant.w_op + W[k]
        y = plant.output(x, u_prev, wk) + Dy[k]
        if noise_std:
            y = y + noise_std * rng.standard_normal(ny)
        cut = feedback_cut is not None and k >= feedback_cut
        meas = x - plant.x_op if controller.measures == "state" else y - plant.y_op
        rk = (rr[k:k + H + 1] - plant.y_op)[:, cols]
        du = controller.step(meas, rk, feedback=not cut)
        info = getattr(controller, "last_info", None)
        if isinstance(info, dict) and info.get("solved") is False:
            failures.append({"k": k, "status": str(info.get("status", "not solved"))})
        du = np.asarray(du, dtype=float).reshape(nu)
        u = plant.u_op + du
        X[k], Y[k], U[k], Wl[k] = x, y, u, wk
        x = plant.advance(x, u + Du[k], wk)
        if process_noise_std:
            x = x + process_noise_std * rng.standard_normal(nx)
        u_prev = u
        if not np.all(np.isfinite(x)):
            raise MpcgenError(f"the closed loop diverged at sample {k} (state {x})")
    Ts = plant.Ts
    t = np.arange(T) * Ts
    names = {"y": list(plant.output_names), "u": list(plant.input_names), "x": list(plant.state_names),
             "w": list(plant.disturbance_names)}
    units = getattr(plant, "units", None) or {}
    units = {key: list(units.get(key) or [""] * len(names[key])) for key in names}
    events = []

    def add(kind, pairs, chans):
        for k, j in pairs:
            if k < T:
                events.append({"k": int(k), "t": float(t[k]), "kind": kind, "channel": chans[j]})

    add("setpoint", signal_onsets(rr[:T], plant.y_op), names["y"])
    if x0 is not None and not np.array_equal(X[0], plant.x_op):
        events.append({"k": 0, "t": 0.0, "kind": "initial_state", "channel": None})
    add("input_disturbance", signal_onsets(Du), names["u"])
    add("output_disturbance", signal_onsets(Dy), names["y"])
    add("disturbance", signal_onsets(W), names["w"])
    if feedback_cut is not None and 0 <= feedback_cut < T:
        events.append({"k": int(feedback_cut), "t": float(t[feedback_cut]), "kind": "feedback_cut", "channel": None})
    order = {"initial_state": 0, "setpoint": 1, "input_disturbance": 2, "output_disturbance": 3, "disturbance": 4,
             "feedback_cut": 5}
    events.sort(key=lambda e: (e["k"], order[e["kind"]]))
    op = {"x": plant.x_op.copy(), "u": plant.u_op.copy(), "w": plant.w_op.copy(), "y": plant.y_op.copy()}
    return SimResult(t, Y, U, X, rr[:T], Wl, names, units, getattr(plant, "time_unit", "s"), op, events, failures)
