"""The Python reference of a generated folder: what its C must compute, sample for sample.

:func:`reference_controller` is a fresh copy of a controller that runs what the
generated C runs (a QP controller with mpcgen's own solver of the C's method, the dual
active-set method or, with ``[solver] method = "box"``, the bound-row method of
:mod:`mpcgen.qp.box`, hot-started from the previous sample's active set and factors,
cold after a reset); the caller's
controller is never changed.  :func:`compare` runs the C library and the
reference on the same inputs and reports the worst disagreement, where it
happened, and the QP iterations there; ``mpcgen verify``, the QEMU vectors and
the tests all use these two.

The offset-free linear MPC's reference runs its steady-state Kalman filter and
target as the C does: the filter's correction with y(t), the closed-form target
(or, when the input bounds forbid it, the target QP, solved cold by mpcgen's
own solver from ``x0 = -J0ᵀ(J0 f)`` in both), the regulating QP hot-started,
then the prediction with the applied input; ``iterations`` are the regulating
QP's.

Verification inputs
-------------------
Closed loop, for every controller: each implementation measures its own copy of the
design plant (the state, or ``C x``), driven by its own input and the same input
disturbance, with the same set points (:func:`loop_inputs`: piecewise-constant levels
inside the output bounds, or within :data:`REACH` of what the input bounds hold at
steady state, else +-1; loads of up to 10 % of the input range plus 2 % white noise).
Fed random measurements open loop, a controller whose own dynamics are unstable or
integrating (an offset-free MPC on an unstable or non-minimum-phase plant, Clarke's
GPC in float) diverges in both implementations and no two agree, while in closed loop
the same C equals Python to rounding.  Where the reference's plant leaves :data:`LOST`
times the set points' range (a loop its bounded inputs cannot hold), both loops are
reset (plants, reference and C) and counted in ``resets``.

Tolerance
---------
The C agrees with its reference when, at every sample and channel,
``|u_C - u_py| <= tol * max(1, max_k |u_py(k)|)`` with
``tol = max(base, 10 eps cond(H))``: ``base`` is 1e-12 in double and 1e-4 in
float, ``eps`` the machine epsilon of the precision and ``cond(H)`` the
condition number of the QP's Hessian (1 for a closed-form law).  Two exact
implementations of the same algorithm that sum in different orders differ by
about ``eps cond(H)`` relative: for the shipped tank and maglev QPs
(cond(H) <= 30) the rule is 1e-12; for the CSTR problem (cond(H) = 2.7e5) it
is 6e-10, where the C and the reference differ by 3e-11.  In double the QP
iteration counts must also be equal.  (A float build whose ``eps cond(H)``
exceeds 1e-3 is flagged by the generator: float cannot resolve that QP; a tolerance above
:data:`MAX_TOLERANCE`, 1e-2, would pass any C, and :func:`compare` fails without running.)
The statuses must be equal too (the C's status and
:func:`mpcgen.control.base.c_status` of the reference).

Fault paths
-----------
:func:`fault_paths` runs the paths random inputs never reach, each against the
reference with the same tolerance and equal statuses, and checks that every C
input is finite and inside the reference's amplitude bounds: ``glitch`` (in
closed loop on the design plant, as :func:`compare`, so that integrating and
unstable plants stay bounded: two measurements of +-1e307 in double, +-1e38 in
float, of alternating signs, then NaN and Inf two samples each, the plants
untouched: the glitch rule of :mod:`mpcgen.control.base`, ``NAME_ERR_INPUT`` with
the last valid input and nothing carried changed, then the continuation from the
last good state; a C that resets, applies another input or corrupts its state
there differs from the reference; the self-tuning GPC, which keeps its overflow
rule and takes huge measurements as outliers, gets ``overflow`` instead: set points
of plus and minus the precision's largest value between normal samples, open loop,
``NAME_ERR_NUMERIC``, the reset and the operating input); ``iteration_cap`` (QP
controllers: the library rebuilt with ``-DNAME_QP_MAX_ITER=1`` and the
reference's solver capped at 1; for the bound-row method a cap on PDAS solves plus dual
iterations, the same in both: the fallback clamp); ``flipped_bounds`` (QP
controllers with amplitude bounds: ``NAME_set_u_bounds`` with the bounds
swapped must return ``NAME_ERR_BOUNDS`` and change nothing).  The self-tuning GPC, which keeps its
overflow rule, has ``overflow`` instead of ``glitch``: open loop (its compensator is stable), two
overflowing measurements between random ones, ``NAME_ERR_NUMERIC``, the reset and the operating input,
then the recovery; an input the C still computes at those two samples is checked for safety only.  A float C can
overflow inside a sum where the double reference stays within the float range;
where the C reports ``NAME_ERR_NUMERIC`` and the reference does not, the
reference is reset there (the C must then be a reset reference: the operating
input, then a fresh start); where the reference's double state leaves the float
range and the C's rounded one does not, the C is reset; the detail says so.
Double builds get no such allowance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["reference_controller", "controller_constraints", "tolerance", "MAX_TOLERANCE", "loop_inputs", "LoopInputs",
           "closed_loop_run", "compare", "Comparison", "fault_paths", "PathCheck"]

#: The largest tolerance a comparison may use: beyond it, float cannot resolve the QP (verify fails).
MAX_TOLERANCE = 1e-2
#: Set points reach this fraction of the outputs the input bounds hold at steady state.
REACH = 0.3
#: A closed loop whose output leaves LOST times the set points' range is reset (plant, reference and C).
LOST = 10.0
#: How many failing samples a comparison names.
SHOWN = 5


def reference_controller(controller):
    """A reset copy of ``controller`` that computes what its generated C computes."""
    return controller.reference_copy()


def tolerance(cond_H, precision):
    """The per-sample relative tolerance of :func:`compare` (see the module docstring).

    Parameters
    ----------
    cond_H : float or None
        The condition number of the QP's Hessian (None or 1 for a closed-form law).
    precision : {"double", "float"}
    """
    base = 1e-12 if precision == "double" else 1e-4
    eps = float(np.finfo(np.float64 if precision == "double" else np.float32).eps)
    return max(base, 10.0 * eps * float(cond_H or 1.0))


def controller_constraints(controller):
    """The :class:`~mpcgen.qp.rows.Constraints` of a controller (a QP controller's or its own), or None."""
    return getattr(controller, "constraints", None) or getattr(getattr(controller, "qp", None), "constraints", None)


def _span(lo, hi, n):
    """Mid-points and half-widths of bounds (None where a channel has no finite pair)."""
    lo = np.broadcast_to(np.asarray(lo if lo is not None else -np.inf, dtype=float), (n,))
    hi = np.broadcast_to(np.asarray(hi if hi is not None else np.inf, dtype=float), (n,))
    both = np.isfinite(lo) & np.isfinite(hi)
    with np.errstate(invalid="ignore"):
        mid, width = np.where(both, 0.5 * (lo + hi), 0.0), np.where(both, 0.5 * (hi - lo), 0.0)
    half = np.where(both, width, np.where(np.isfinite(lo), np.abs(lo), np.where(np.isfinite(hi),
                                                                                            np.abs(hi), np.nan)))
    return mid, half, lo, hi


@dataclass
class LoopInputs:
    """The random set points and disturbances of a closed-loop verification (:func:`loop_inputs`).

    Attributes
    ----------
    r : ndarray, shape (samples, (N + 1) nt)
        The set-point windows r(t) ... r(t + N) of the tracked outputs (every output unless the
        controller tracks fewer): piecewise-constant levels held 10 to 40 samples.
    w : ndarray, shape (samples, nu)
        The input disturbance of the design plant: piecewise-constant loads and white noise.
    y_limit : ndarray, shape (ny,)
        Outputs beyond it (or non-finite) reset both loops: plant, controller and the C together (a
        measured-only output: ten times its bounds' range, unlimited without both bounds).
    measures_state : bool
        Whether the controller measures the plant's state (else its outputs ``C x``).
    """

    r: np.ndarray
    w: np.ndarray
    y_limit: np.ndarray
    measures_state: bool


def loop_inputs(controller, sysd, samples, N, rng, measures_state=None):
    """Set points and disturbances scaled to the problem for a closed loop on the design plant.

    The set points lie in the output bounds where both are given, else in the outputs that the input
    bounds reach at steady state (``|C (I - A)^-1 B|`` times the half-width, 1.2 times as far so that
    some bounds are active), else within +-1; the input disturbance is a load of up to 10 % of the
    input range plus 2 % white noise (1 and 0.1 without input bounds).

    Parameters
    ----------
    controller : Controller
    sysd : DiscreteLTI
        The design plant.
    samples, N : int
        The number of samples and the set-point preview (``nr = (N + 1) ny``).
    rng : numpy.random.Generator
    measures_state : bool, optional
        ``controller.measures == "state"`` by default.

    Returns
    -------
    LoopInputs
    """
    nx, nu = sysd.nx, sysd.nu
    tracked = getattr(controller, "tracked", None)
    rows = list(range(sysd.ny)) if tracked is None else list(tracked)
    ny = len(rows)                                    # the set points: the tracked outputs
    cons = controller_constraints(controller)
    u_mid, u_half, _, _ = _span(getattr(cons, "u_min", None), getattr(cons, "u_max", None), nu)
    y_mid, y_half, y_lo, y_hi = (v[rows] for v in _span(getattr(cons, "y_min", None), getattr(cons, "y_max", None),
                                                        sysd.ny))
    M = np.eye(nx) - np.asarray(sysd.A, dtype=float)
    G = None
    if np.linalg.cond(M) < 1e8:
        G = np.asarray(sysd.C, dtype=float)[rows] @ np.linalg.solve(M, np.asarray(sysd.B, dtype=float))
    r_mid, r_half = np.zeros(ny), np.ones(ny)
    if G is not None and np.all(np.isfinite(u_half)):
        r_mid, r_half = G @ u_mid, REACH * np.abs(G) @ u_half
    both = np.isfinite(y_lo) & np.isfinite(y_hi)
    r_mid, r_half = np.where(both, y_mid, r_mid), np.where(both, y_half, r_half)
    one = ~both & np.isfinite(y_half)              # one output bound: no set point beyond it
    r_half = np.where(one, np.minimum(r_half, np.where(np.isfinite(y_half), y_half, np.inf)), r_half)
    r_half = np.where(r_half > 0, r_half, 1.0)
    w_scale = np.where(np.isfinite(u_half), u_half, 10.0)
    levels = np.empty((samples + N + 1, ny))
    loads = np.empty((samples, nu))
    k = 0
    while k < samples + N + 1:
        hold = int(rng.integers(10, 41))
        levels[k:k + hold] = r_mid + r_half * rng.uniform(-1.0, 1.0, ny)
        loads[k:k + hold] = 0.1 * w_scale * rng.uniform(-1.0, 1.0, nu)
        k += hold
    w = loads + 0.02 * w_scale * rng.standard_normal((samples, nu))
    r = np.array([levels[t:t + N + 1].reshape(-1) for t in range(samples)])
    if not getattr(controller, "accepts_setpoints", True):   # a law without a set-point gain: zero set points
        r = np.zeros_like(r)
    if measures_state is None:
        measures_state = getattr(controller, "measures", "output") == "state"
    y_limit = np.full(sysd.ny, np.inf)               # a measured-only output: its bounds' range, if any
    _, all_half, all_lo, all_hi = _span(getattr(cons, "y_min", None), getattr(cons, "y_max", None), sysd.ny)
    both_all = np.isfinite(all_lo) & np.isfinite(all_hi)
    y_limit[both_all] = LOST * (np.maximum(np.abs(all_lo), np.abs(all_hi)))[both_all]
    y_limit[rows] = LOST * (np.abs(r_mid) + r_half)
    return LoopInputs(r, w, y_limit, bool(measures_state))


class _Plant:
    """One implementation's copy of the design plant (double), measured as its controller expects."""

    def __init__(self, sysd, measures_state):
        self.sysd, self.state = sysd, measures_state
        self.x = np.zeros(sysd.nx)

    def measure(self):
        return self.x.copy() if self.state else np.asarray(self.sysd.C, dtype=float) @ self.x

    def advance(self, u, w):
        s = self.sysd
        self.x = s.A @ self.x + s.B @ (np.atleast_1d(np.asarray(u, dtype=float)) + w)

    def lost(self, y_limit):
        y = np.asarray(self.sysd.C, dtype=float) @ self.x
        return not (np.all(np.isfinite(self.x)) and np.all(np.abs(y) <= y_limit))


def closed_loop_run(controller, sysd, samples, N, seed, precision="double", step=None, reset=None, glitch=None):
    """The Python reference in closed loop on the design plant (what :func:`compare` runs and the QEMU
    runner replays); with ``step`` and ``reset``, a second implementation on its own copy of the plant.

    Parameters
    ----------
    controller : Controller
        A reference copy (stepped and reset here).
    sysd : DiscreteLTI
    samples, N : int
    seed : int
    precision : {"double", "float"}
        In float the measurements and set points are rounded to float before either sees them.
    step : callable, optional
        ``step(meas, r) -> (u, status, iterations)`` of the other implementation.
    reset : callable, optional
        Resets the other implementation (with the reference and both plants, when the reference's
        plant leaves ``LoopInputs.y_limit``).
    glitch : dict, optional
        ``{sample: measurement}``: what both implementations measure at those samples instead of
        their plants (a sensor glitch; the plants are not changed).

    Returns
    -------
    dict
        ``inputs`` (LoopInputs), ``meas`` (the reference's measurements), ``u_py``, ``u_other``,
        ``status_py``, ``status_other``, ``its_py``, ``its_other`` (lists per sample) and ``resets``
        (the samples after which both loops were reset).
    """
    from .control.base import c_status

    rng = np.random.default_rng(seed)
    inp = loop_inputs(controller, sysd, samples, N, rng)
    ny = inp.r.shape[1] // (N + 1)
    plants = [_Plant(sysd, inp.measures_state), _Plant(sysd, inp.measures_state)]
    out = {k: [] for k in ("meas", "u_py", "u_other", "status_py", "status_other", "its_py", "its_other")}
    out["inputs"], out["resets"] = inp, []
    for k in range(samples):
        r = inp.r[k]
        m_py = plants[0].measure()
        m_o = plants[1].measure()
        if precision == "float":
            m_py, m_o, r = (v.astype(np.float32).astype(float) for v in (m_py, m_o, r))
        if glitch is not None and k in glitch:
            m_py = np.broadcast_to(np.asarray(glitch[k], dtype=float), m_py.shape).copy()
            m_o = m_py.copy()
        u_py = np.atleast_1d(np.asarray(controller.step(m_py, r.reshape(N + 1, ny)), dtype=float))
        out["meas"].append(m_py)
        out["u_py"].append(u_py)
        out["status_py"].append(c_status(controller))
        out["its_py"].append((getattr(controller, "last_info", None) or {}).get("iterations"))
        plants[0].advance(u_py, inp.w[k])
        if step is not None:
            u_o, st, it = step(m_o, r)
            u_o = np.atleast_1d(np.asarray(u_o, dtype=float))
            out["u_other"].append(u_o)
            out["status_other"].append(st)
            out["its_other"].append(it)
            plants[1].advance(np.where(np.isfinite(u_o), u_o, 0.0), inp.w[k])
        if plants[0].lost(inp.y_limit) or (step is not None and plants[1].lost(inp.y_limit)):
            out["resets"].append(k)
            controller.reset()
            if reset is not None:
                reset()
            plants = [_Plant(sysd, inp.measures_state), _Plant(sysd, inp.measures_state)]
    return out


@dataclass
class Comparison:
    """What :func:`compare` found.

    Attributes
    ----------
    samples : int
    max_rel_error : float
        The largest ``|u_C - u_py| / max(1, max |u_py|)`` over samples and channels.
    worst_sample, worst_channel : int
        Where it happened.
    worst_iterations : (int, int) or None
        The QP iterations of the C and of the reference at that sample.
    iteration_mismatches : int
        Samples whose QP iteration counts differ (double only).
    tolerance : float
    status_mismatches : int
        Samples whose C status differs from the reference's (:func:`mpcgen.control.base.c_status`).
    ok : bool
    iteration_mismatch_samples, status_mismatch_samples : list of int
        The first :data:`SHOWN` of those samples (0-based).
    status_mismatch_values : list of (int, int)
        The statuses (C, reference) there.
    resets : int
        How often both closed loops were reset (the reference's plant left :data:`LOST` times the set
        points' range: a loop its bounded inputs cannot hold).
    reason : str
        Why the comparison failed without running (empty otherwise).
    """

    samples: int
    max_rel_error: float
    worst_sample: int
    worst_channel: int
    worst_iterations: object
    iteration_mismatches: int
    tolerance: float
    ok: bool
    status_mismatches: int = 0
    iteration_mismatch_samples: list = field(default_factory=list)
    status_mismatch_samples: list = field(default_factory=list)
    status_mismatch_values: list = field(default_factory=list)
    resets: int = 0
    reason: str = ""

    def as_dict(self):
        """Plain values for JSON (a non-finite error as None)."""
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in self.__dict__.items()}


def _cond_H(controller, c_controller):
    """cond(H) of the controller's QP, from the Python controller (``NAME.json`` only says what it was)."""
    qp = getattr(controller, "qp", None)
    H = getattr(qp, "H", None)
    if H is not None:
        return float(np.linalg.cond(np.asarray(H, dtype=float)))
    return (c_controller.meta.get("qp") or {}).get("cond_H") if c_controller.nz is not None else None


def _prepared_reference(controller, precision):
    from .control.base import FLOAT_LIMIT

    ref = reference_controller(controller)
    if precision == "float":
        ref.numeric_limit = FLOAT_LIMIT
    return ref


def compare(c_controller, controller, samples=1000, seed=0, tol=None, sysd=None):
    """Run a compiled controller and its Python reference in closed loop on the same random inputs.

    Each implementation drives its own copy of the design plant ``sysd`` with the same set points and
    disturbances (:func:`loop_inputs`, :func:`closed_loop_run`).

    Parameters
    ----------
    c_controller : mpcgen.compiled.CController
    controller : Controller
        The Python controller the folder was generated from (it is copied, not changed).
    samples : int
    seed : int
    tol : float, optional
        Relative tolerance; :func:`tolerance` of the folder by default.  Above :data:`MAX_TOLERANCE`
        the comparison fails without running (``reason`` says so).
    sysd : DiscreteLTI, optional
        The design plant of the closed loop (``controller.sys`` by default).

    Returns
    -------
    Comparison
    """
    precision = c_controller.precision
    if tol is None:
        tol = tolerance(_cond_H(controller, c_controller), precision)
    if tol > MAX_TOLERANCE:
        cond = _cond_H(controller, c_controller)
        return Comparison(0, float("nan"), 0, 0, None, 0, float(tol), False, 0,
                          reason=f"too ill-conditioned for {precision}: cond(H) = {cond:.3g} gives the tolerance "
                                 f"10 eps cond(H) = {tol:.3g} > {MAX_TOLERANCE:g} (relative), which would pass "
                                 f"any C; generate with --precision double")
    ref = _prepared_reference(controller, precision)
    c_controller.reset()
    sysd = sysd if sysd is not None else controller.sys
    qp = c_controller.nz is not None

    def c_step(meas, r):
        u = c_controller.step(meas, r)
        return u, c_controller.status, (c_controller.qp_iterations if qp else None)

    run = closed_loop_run(ref, sysd, samples, c_controller.N, seed, precision, step=c_step, reset=c_controller.reset)
    U_py, U_c = np.array(run["u_py"]), np.array(run["u_other"])
    its = list(zip(run["its_other"], run["its_py"])) if qp else [(None, None)] * samples
    it_bad = [k for k, (a, b) in enumerate(its) if qp and precision == "double" and a != b]
    st_bad = [k for k, (a, b) in enumerate(zip(run["status_other"], run["status_py"])) if a != b]
    finite = np.isfinite(U_py)
    scale = max(1.0, float(np.max(np.abs(U_py[finite]))) if finite.any() else 1.0)
    with np.errstate(invalid="ignore"):
        rel = np.abs(U_c - U_py) / scale
    rel = np.where(np.isnan(rel), np.inf, rel)
    k, j = np.unravel_index(int(np.argmax(rel)), rel.shape) if rel.size else (0, 0)
    worst = float(rel[k, j]) if rel.size else 0.0
    ok = bool(worst <= tol and not it_bad and not st_bad)
    return Comparison(samples, worst, int(k), int(j), its[k] if its[k][0] is not None else None, len(it_bad),
                      float(tol), ok, len(st_bad), iteration_mismatch_samples=it_bad[:SHOWN],
                      status_mismatch_samples=st_bad[:SHOWN],
                      status_mismatch_values=[(run["status_other"][i], run["status_py"][i]) for i in st_bad[:SHOWN]],
                      resets=len(run["resets"]))


@dataclass
class PathCheck:
    """One fault path of :func:`fault_paths`.

    Attributes
    ----------
    name : str
        ``glitch`` (``overflow`` for the self-tuning GPC), ``iteration_cap`` or ``flipped_bounds``.
    samples : int
    hits : int
        Samples that took the path (the C's status 1 at a glitch sample, 2, or the setter's 4).
    max_rel_error : float
    worst_sample : int
    status_mismatches : int
    unsafe : int
        Samples whose C input is not finite or outside the reference's amplitude bounds.
    ok : bool
    detail : str
    """

    name: str
    samples: int
    hits: int
    max_rel_error: float
    worst_sample: int
    status_mismatches: int
    unsafe: int
    ok: bool
    detail: str = ""

    def as_dict(self):
        """Plain values for JSON (a non-finite error as None)."""
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in self.__dict__.items()}


def _run_path(name, c, ref, inputs, tol, hit_status, detail="", loose=()):
    from .control.base import c_status

    precision = c.precision
    N, ny = c.N, c.nt
    U_py, U_c, st_mis, unsafe, hits, synced = [], [], 0, 0, 0, 0
    for k, (meas, r) in enumerate(inputs):
        if precision == "float":
            meas = np.asarray(meas, dtype=np.float32).astype(float)
            r = np.asarray(r, dtype=np.float32).astype(float)
        u_py = np.asarray(ref.step(meas, r.reshape(N + 1, ny)), dtype=float)
        u_c = c.step(meas, r)
        hits += c.status == hit_status
        if (precision == "float" and c.status == 5 and not ref.last_info.get("overflow")
                and (c_status(ref) != 5 or not np.allclose(u_c, u_py, rtol=tol, atol=tol))):
            # the float C overflowed where the double reference did not: from here on the C must be
            # a reset reference (its operating input now, a fresh start after)
            ref.reset()
            u_py = np.asarray(ref.safe_output(), dtype=float)
            synced += 1
        elif precision == "float" and c.status != 5 and ref.last_info.get("overflow"):
            # the other way round (the double reference's state left the float range, the float C's
            # rounded values did not): the C is reset too, and this sample is compared for safety only
            c.reset()
            u_py = u_c
            synced += 1
        else:
            st_mis += c.status != c_status(ref)
        cons = getattr(ref, "constraints", None) or getattr(getattr(ref, "qp", None), "constraints", None)
        if not np.all(np.isfinite(u_c)) or (cons is not None and not np.allclose(cons.clip_input(u_c), u_c,
                                                                                   rtol=0, atol=1e-6)):
            unsafe += 1
        if k in loose and c.status != 5:
            u_py = u_c      # an input computed at an absurd scale: the two round differently (safety only)
        U_py.append(u_py)
        U_c.append(u_c)
    U_py, U_c = np.array(U_py), np.array(U_c)
    worst, k = _worst_relative(U_py, U_c)
    ok = bool(worst <= tol and st_mis == 0 and unsafe == 0)
    if synced:
        detail += (f"; in {synced} samples the float C and the double reference disagreed on an overflow "
                   "(a float sum beyond the float range, or the other way round): the one that did not "
                   "overflow was reset there")
    return PathCheck(name, len(inputs), int(hits), worst, k, int(st_mis), int(unsafe), ok, detail)


def _worst_relative(U_py, U_c):
    """(largest |U_c - U_py| relative to max(1, max |U_py|), its sample); a NaN difference counts as infinite."""
    finite = np.isfinite(U_py)
    scale = max(1.0, float(np.max(np.abs(U_py[finite]))) if finite.any() else 1.0)
    with np.errstate(invalid="ignore"):
        rel = np.abs(U_c - U_py) / scale
    rel = np.where(np.isnan(rel), np.inf, rel)
    k = int(np.unravel_index(int(np.argmax(rel)), rel.shape)[0]) if rel.size else 0
    return (float(np.max(rel)) if rel.size else 0.0), k


def _glitch_path(c, controller, samples, seed, tol, sysd):
    """The ``glitch`` path: the closed loop of :func:`compare` with a two-sample +-huge, NaN and Inf glitch."""
    precision = c.precision
    samples = max(int(samples), 12)
    big = 1e307 if precision == "double" else 1e38
    sign = np.where(np.arange(c.nmeas) % 2 == 0, 1.0, -1.0)
    k0, k1 = samples // 3, (2 * samples) // 3
    glitch = {k0: big * sign, k0 + 1: -big * sign, k1: np.full(c.nmeas, np.nan), k1 + 1: np.full(c.nmeas, np.inf)}
    ref = _prepared_reference(controller, precision)
    c.reset()
    qp = c.nz is not None

    def c_step(meas, r):
        return c.step(meas, r), c.status, (c.qp_iterations if qp else None)

    run = closed_loop_run(ref, sysd if sysd is not None else controller.sys, samples, c.N, seed, precision, step=c_step, reset=c.reset,
                          glitch=glitch)
    U_py, U_c = np.array(run["u_py"]), np.array(run["u_other"])
    st_bad = [k for k, (a, b) in enumerate(zip(run["status_other"], run["status_py"])) if a != b]
    cons = controller_constraints(ref)
    unsafe = sum(1 for u in U_c if not np.all(np.isfinite(u)) or (
        cons is not None and not np.allclose(cons.clip_input(u), u, rtol=0, atol=1e-6)))
    worst, k = _worst_relative(U_py, U_c)
    hits = sum(1 for j in glitch if run["status_other"][j] == 1)
    it_bad = [k for k, (a, b) in enumerate(zip(run["its_other"], run["its_py"]))
              if qp and precision == "double" and a != b]
    ok = bool(worst <= tol and not st_bad and not it_bad and unsafe == 0 and hits == len(glitch))
    detail = (f"closed loop on the design plant, measurement {big:g} x (+1, -1, ...) at samples {k0} and {k0 + 1} "
              f"(the sign flipped at the second), NaN at {k1}, Inf at {k1 + 1}")
    if st_bad:
        detail += f"; statuses differ at samples {st_bad[:SHOWN]}"
    if it_bad:
        detail += f"; QP iterations differ at samples {it_bad[:SHOWN]}"
    if hits != len(glitch):
        detail += f"; the C took ERR_INPUT at {hits} of the {len(glitch)} glitch samples"
    return PathCheck("glitch", samples, int(hits), worst, k, len(st_bad), int(unsafe), ok, detail)


def fault_paths(folder, controller, samples=60, seed=0, tol=None, cc="cc", sysd=None):
    """Run the generated folder's fault paths against the Python reference (see the module).

    Parameters
    ----------
    folder : str or Path
        The generated folder (the iteration cap path builds its library once more, capped).
    controller : Controller
        The Python controller it was generated from (copied, not changed).
    samples : int
        Normal samples of each path.
    seed : int
    tol : float, optional
        Relative tolerance; :func:`tolerance` of the folder by default.
    cc : str
        The C compiler (the iteration cap path builds the library again).
    sysd : DiscreteLTI, optional
        The design plant of the glitch path's closed loop (``controller.sys`` by default).

    Returns
    -------
    list of PathCheck
    """
    from pathlib import Path

    from .compiled import CController

    folder = Path(folder)
    with CController(folder) as c:          # its build folder is removed at the end
        return _fault_paths(folder, c, controller, samples, seed, tol, cc, sysd)


def _fault_paths(folder, c, controller, samples, seed, tol, cc, sysd):
    import tempfile

    from .compiled import CController, build_library

    precision = c.precision
    if tol is None:
        tol = tolerance(_cond_H(controller, c), precision)
    rng = np.random.default_rng(seed)
    n, nr = c.nmeas, c.nr
    out = []

    r_scale = 0.3 if getattr(controller, "accepts_setpoints", True) else 0.0   # a law without set points: r = 0

    def normal(k):
        return [(0.3 * rng.standard_normal(n), r_scale * rng.standard_normal(nr)) for _ in range(k)]

    if getattr(controller, "kind", None) == "stc":
        # the self-tuning GPC keeps its overflow rule (ERR_NUMERIC, the reset, the operating input) and takes a
        # huge measurement as an outlier (mpcgen.control.rls): open loop, its overflow comes from the set point,
        # the largest finite value of the precision, between normal samples (its compensator is stable)
        big = float(np.finfo(np.float64 if precision == "double" else np.float32).max)
        wild = [(0.3 * rng.standard_normal(n), big * np.where(np.arange(nr) % 2 == 0, 1.0, -1.0) * s)
                for s in (1.0, -1.0)]
        what = f"set point {big:g} at sample {samples // 2}, -{big:g} at {samples // 2 + 1}"
        inputs = normal(samples // 2) + wild + normal(samples // 2)
        c.reset()
        out.append(_run_path("overflow", c, _prepared_reference(controller, precision), inputs, tol, 5, what,
                             loose={samples // 2, samples // 2 + 1}))
    else:
        out.append(_glitch_path(c, controller, samples, seed, tol, sysd))
    if c.nz is not None:
        with tempfile.TemporaryDirectory(prefix="mpcgen-verify-") as tmp:
            lib = build_library(folder, out_dir=tmp, cc=cc, extra_flags=[f"-D{c.prefix.upper()}_QP_MAX_ITER=1"])
            capped = CController(folder, lib=lib)
            ref = _prepared_reference(controller, precision)
            ref.solver.ws.max_iter_default = 1
            inputs = [(rng.standard_normal(n), (r_scale / 0.3) * rng.standard_normal(nr)) for _ in range(samples)]
            out.append(_run_path("iteration_cap", capped, ref, inputs, tol, 2,
                                 "library built with -D" + c.prefix.upper() + "_QP_MAX_ITER=1, the reference capped at 1"))
        if "u" in c._setters:
            c.reset()
            ref = _prepared_reference(controller, precision)
            cons = ref.qp.constraints if getattr(ref, "qp", None) is not None else ref.constraints
            lo = np.broadcast_to(np.asarray(cons.u_min if cons.u_min is not None else -np.inf, dtype=float), (c.nu,))
            flipped = np.where(np.isfinite(lo), lo, -1.0) + 1.0, np.where(np.isfinite(lo), lo, -1.0)
            st = c.set_bounds("u", *flipped)
            res = _run_path("flipped_bounds", c, ref, normal(samples), tol, -1,
                            f"NAME_set_u_bounds(u_min = {flipped[0].tolist()}, u_max = {flipped[1].tolist()}) "
                            f"returned {st} (ERR_BOUNDS is 4)")
            res.hits = int(st == 4)
            res.ok = bool(res.ok and st == 4)
            out.append(res)
    return out
