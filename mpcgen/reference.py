"""The Python reference of a generated folder: what its C must compute, sample for sample.

:func:`reference_controller` is a fresh copy of a controller that runs what the
generated C runs (a QP controller with mpcgen's own solver, hot-started from the
previous sample's active set and factors, cold after a reset); the caller's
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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["reference_controller", "tolerance", "closed_loop_inputs", "compare", "Comparison"]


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

    def as_dict(self):
        """Plain values for JSON."""
        return dict(self.__dict__)


def compare(c_controller, controller, samples=1000, seed=0, tol=None, sysd=None):
    """Run a compiled controller and its Python reference on the same random inputs.

    Parameters
    ----------
    c_controller : mpcgen.build.CController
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
    ref = reference_controller(controller)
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
    mismatches = 0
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
    U_py, U_c = np.array(u_py_all), np.array(u_c_all)
    scale = max(1.0, float(np.max(np.abs(U_py))) if U_py.size else 1.0)
    rel = np.abs(U_c - U_py) / scale
    k, j = np.unravel_index(int(np.argmax(rel)), rel.shape) if rel.size else (0, 0)
    worst = float(rel[k, j]) if rel.size else 0.0
    ok = bool(worst <= tol and mismatches == 0)
    return Comparison(samples, worst, int(k), int(j), its[k] if its[k][0] is not None else None, mismatches,
                      float(tol), ok)
