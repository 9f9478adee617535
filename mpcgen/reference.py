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
Open loop, both get the same random measurements and set points.  A
self-tuning controller's identifier needs outputs that its inputs drive, and a
float build of Clarke's GPC integrates each move's rounding with nothing to
correct it on unrelated outputs (2e-4 after 1,000 samples, bounded in a closed
loop), so for those each implementation measures its own copy of the design
plant, driven by its input and the same random equation noise (std 0.1).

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
exceeds 1e-3 is flagged by the generator: float cannot resolve that QP.)
The statuses must be equal too (the C's status and
:func:`mpcgen.control.base.c_status` of the reference).

Fault paths
-----------
:func:`fault_paths` runs the paths random inputs never reach, each against the
reference with the same tolerance and equal statuses, and checks that every C
input is finite and inside the reference's amplitude bounds: ``overflow``
(normal samples, two overflowing measurements of alternating signs, 1e307 in
double and 1e38 in float, then normal samples: ``NAME_ERR_NUMERIC``, the reset
and the operating input, then the recovery; an input the C still computes at
those two samples is checked for safety only, the two round such absurd scales
differently); ``iteration_cap`` (QP
controllers: the library rebuilt with ``-DNAME_QP_MAX_ITER=1`` and the
reference's solver capped at 1; for the bound-row method a cap on PDAS solves plus dual
iterations, the same in both: the fallback clamp); ``flipped_bounds`` (QP
controllers with amplitude bounds: ``NAME_set_u_bounds`` with the bounds
swapped must return ``NAME_ERR_BOUNDS`` and change nothing).  A float C can
overflow inside a sum where the double reference stays within the float range;
where the C reports ``NAME_ERR_NUMERIC`` and the reference does not, the
reference is reset there (the C must then be a reset reference: the operating
input, then a fresh start); where the reference's double state leaves the float
range and the C's rounded one does not, the C is reset; the detail says so.
Double builds get no such allowance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["reference_controller", "tolerance", "closed_loop_inputs", "compare", "Comparison", "fault_paths",
           "PathCheck"]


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


def closed_loop_inputs(kind, precision):
    """Whether verification drives each implementation's own copy of the design plant (module docstring)."""
    return kind == "stc" or (kind == "clarke" and precision == "float")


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

    def as_dict(self):
        """Plain values for JSON."""
        return dict(self.__dict__)


def _prepared_reference(controller, precision):
    from .control.base import FLOAT_LIMIT

    ref = reference_controller(controller)
    if precision == "float":
        ref.numeric_limit = FLOAT_LIMIT
    return ref


def compare(c_controller, controller, samples=1000, seed=0, tol=None, sysd=None):
    """Run a compiled controller and its Python reference on the same random inputs.

    Parameters
    ----------
    c_controller : mpcgen.compiled.CController
    controller : Controller
        The Python controller the folder was generated from (it is copied, not changed).
    samples : int
    seed : int
    tol : float, optional
        Relative tolerance; :func:`tolerance` of the folder by default.
    sysd : DiscreteLTI, optional
        The design plant for the closed-loop inputs (``controller.sys`` by default).

    Returns
    -------
    Comparison
    """
    from .control.base import c_status

    ref = _prepared_reference(controller, c_controller.precision)
    c_controller.reset()
    kind = c_controller.meta.get("controller")
    precision = c_controller.precision
    if tol is None:
        tol = tolerance((c_controller.meta.get("qp") or {}).get("cond_H"), precision)
    sysd = sysd if sysd is not None else controller.sys
    closed = closed_loop_inputs(kind, precision)
    plants = [np.zeros(sysd.nx), np.zeros(sysd.nx)] if closed else None
    rng = np.random.default_rng(seed)
    n, N, ny = c_controller.nmeas, c_controller.N, c_controller.ny
    u_py_all, u_c_all, its = [], [], []
    mismatches = status_mismatches = 0
    for _ in range(samples):
        meas = rng.standard_normal(n)
        r = rng.standard_normal(c_controller.nr)
        m_py, m_c = (meas, meas) if plants is None else (sysd.C @ plants[0], sysd.C @ plants[1])
        if precision == "float":
            m_py, m_c = (m.astype(np.float32).astype(float) for m in (m_py, m_c))
            r = r.astype(np.float32).astype(float)
        u_py = np.asarray(ref.step(m_py, r.reshape(N + 1, ny)), dtype=float)
        u_c = c_controller.step(m_c, r)
        if plants is not None:
            e = 0.1 * rng.standard_normal(sysd.nx)
            plants = [sysd.A @ x + sysd.B @ np.atleast_1d(u) + e for x, u in zip(plants, (u_py, u_c))]
        u_py_all.append(u_py)
        u_c_all.append(u_c)
        it_c = c_controller.qp_iterations if c_controller.nz is not None else None
        it_py = ref.last_info.get("iterations") if c_controller.nz is not None else None
        its.append((it_c, it_py))
        if it_c is not None and precision == "double" and it_c != it_py:
            mismatches += 1
        status_mismatches += c_controller.status != c_status(ref)
    U_py, U_c = np.array(u_py_all), np.array(u_c_all)
    scale = max(1.0, float(np.max(np.abs(U_py))) if U_py.size else 1.0)
    rel = np.abs(U_c - U_py) / scale
    k, j = np.unravel_index(int(np.argmax(rel)), rel.shape) if rel.size else (0, 0)
    worst = float(rel[k, j]) if rel.size else 0.0
    ok = bool(worst <= tol and mismatches == 0 and status_mismatches == 0)
    return Comparison(samples, worst, int(k), int(j), its[k] if its[k][0] is not None else None, mismatches,
                      float(tol), ok, status_mismatches)


@dataclass
class PathCheck:
    """One fault path of :func:`fault_paths`.

    Attributes
    ----------
    name : str
        ``overflow``, ``iteration_cap`` or ``flipped_bounds``.
    samples : int
    hits : int
        Samples that took the path (the C's status 5, 2, or the setter's 4).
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
    N, ny = c.N, c.ny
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
    finite = np.isfinite(U_py)
    scale = max(1.0, float(np.max(np.abs(U_py[finite]))) if finite.any() else 1.0)
    with np.errstate(invalid="ignore"):
        rel = np.abs(U_c - U_py) / scale
    rel = np.where(np.isnan(rel), np.inf, rel)
    k = int(np.unravel_index(int(np.argmax(rel)), rel.shape)[0]) if rel.size else 0
    worst = float(np.max(rel)) if rel.size else 0.0
    ok = bool(worst <= tol and st_mis == 0 and unsafe == 0)
    if synced:
        detail += (f"; in {synced} samples the float C and the double reference disagreed on an overflow "
                   "(a float sum beyond the float range, or the other way round): the one that did not "
                   "overflow was reset there")
    return PathCheck(name, len(inputs), int(hits), worst, k, int(st_mis), int(unsafe), ok, detail)


def fault_paths(folder, controller, samples=60, seed=0, tol=None, cc="cc"):
    """Run the generated folder's fault paths against the Python reference (see the module).

    Parameters
    ----------
    folder : str or Path
        The generated folder (the iteration cap path builds its library once more, capped).
    controller : Controller
        The Python controller it was generated from (copied, not changed).
    samples : int
        Normal samples of each path.

    Returns
    -------
    list of PathCheck
    """
    from pathlib import Path

    from .compiled import CController

    folder = Path(folder)
    with CController(folder) as c:          # its build folder is removed at the end
        return _fault_paths(folder, c, controller, samples, seed, tol, cc)


def _fault_paths(folder, c, controller, samples, seed, tol, cc):
    import tempfile

    from .compiled import CController, build_library

    precision = c.precision
    if tol is None:
        tol = tolerance((c.meta.get("qp") or {}).get("cond_H"), precision)
    rng = np.random.default_rng(seed)
    n, nr = c.nmeas, c.nr
    out = []

    def normal(k):
        return [(0.3 * rng.standard_normal(n), 0.3 * rng.standard_normal(nr)) for _ in range(k)]

    # overflow: normal samples, two overflowing measurements, normal samples (the recovery)
    big = 1e307 if precision == "double" else 1e38
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    inputs = normal(samples // 2) + [(big * sign, np.zeros(nr))] * 2 + normal(samples // 2)
    c.reset()
    out.append(_run_path("overflow", c, _prepared_reference(controller, precision), inputs, tol, 5,
                         f"measurement {big:g} x (+1, -1, ...) at samples {samples // 2} and {samples // 2 + 1}",
                         loose={samples // 2, samples // 2 + 1}))
    if c.nz is not None:
        with tempfile.TemporaryDirectory(prefix="mpcgen-verify-") as tmp:
            lib = build_library(folder, out_dir=tmp, cc=cc, extra_flags=[f"-D{c.prefix.upper()}_QP_MAX_ITER=1"])
            capped = CController(folder, lib=lib)
            ref = _prepared_reference(controller, precision)
            ref.solver.ws.max_iter_default = 1
            inputs = [(rng.standard_normal(n), rng.standard_normal(nr)) for _ in range(samples)]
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
