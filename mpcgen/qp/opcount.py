"""Operation counts of the QP solvers, for worst-case comparisons on the Python side.

Both solvers are counted in one model (:data:`mpcgen.qp.box.OPS`): ``mac``
multiply-adds (and multiplications), ``div``, ``sqrt``, ``cmp`` (the tests
of scans and choices) and ``mov`` (loads and stores outside multiply-adds:
copies, gathers, shifts).  :func:`weighted` turns them into one number.

* :mod:`mpcgen.qp.box` counts itself (``ws.ops`` after each call).
* :func:`counting_gi` counts :mod:`mpcgen.qp.solver` (which is not changed):
  its helper functions are wrapped for the duration of a ``with`` block and
  each wrapper adds the operations of the C function it maps to, read from
  the workspace state at the call (the rotations actually done by
  ``_add_constraint``, the active-set size of ``_compute_z``, ...).  The
  ``Jt`` reset of the generated C is lazy (done before the first addition
  after an empty active set) and counted so.
* :func:`~mpcgen.qp.box.floor_ops` is the floor of a QP: one reduced solve on
  the final working set (the cheaper of the two solves of :mod:`mpcgen.qp.box`)
  and the optimality check.

The forming of ``x_u = -(K p + k0)`` (``n * np`` multiply-adds) is the same
for every method: :func:`unconstrained_ops` gives it, and the callers add it.
"""

from __future__ import annotations

import contextlib

import numpy as np

from . import solver as _gi
from .box import OP_WEIGHTS, floor_ops

__all__ = ["WEIGHTS", "weighted", "counting_gi", "gi_ops", "floor_ops", "unconstrained_ops"]

#: Weights of :func:`weighted` (:data:`mpcgen.qp.box.OP_WEIGHTS`).
WEIGHTS = np.array(OP_WEIGHTS, dtype=np.int64)


def weighted(ops):
    """One number from a vector of counts in the order of :data:`mpcgen.qp.box.OPS`."""
    return int(np.dot(np.asarray(ops, dtype=np.int64), WEIGHTS))


def unconstrained_ops(n, npar):
    """``x_u = -(K p + k0)``: ``n * npar`` multiply-adds and ``n`` moves."""
    return np.array([n * npar, 0, 0, 0, n], dtype=np.int64)


class _Counter:
    def __init__(self):
        self.ops = np.zeros(5, dtype=np.int64)
        self.jt_ready = False

    def add(self, mac=0, div=0, sqrt=0, cmp=0, mov=0):
        self.ops += (mac, div, sqrt, cmp, mov)


def _row_cost(ws, i):
    k = ws.kind[i]
    return 1 if k == _gi.ROW_BOX else (0 if k == _gi.ROW_ZERO else ws.n)


@contextlib.contextmanager
def counting_gi():
    """Count the operations of :func:`mpcgen.qp.solver.solve` inside the block; yields the counter
    (``counter.ops``; reset it with ``counter.ops[:] = 0``)."""
    c = _Counter()
    orig = {name: getattr(_gi, name) for name in (
        "_row_value", "_xscale", "_compute_d", "_compute_z", "_compute_r", "_blocking", "_add_constraint",
        "_drop_constraint", "_eqp_multipliers", "_eqp_primal", "_clip_multipliers", "_kkt_correction",
        "_most_negative_multiplier", "_most_violated", "_empty_active_set", "_set_x0")}

    def row_value(ws, i, x):
        c.add(mac=_row_cost(ws, i))
        return orig["_row_value"](ws, i, x)

    def xscale(ws):
        c.add(cmp=ws.n)
        return orig["_xscale"](ws)

    def compute_d(ws, i, sigma):
        n, q = ws.n, ws.q
        if ws.kind[i] == _gi.ROW_BOX:
            c.add(mac=n)
        else:
            c.add(mac=n * n)
        c.add(mac=n + (n - q))                 # ||d||^2 and ||d_2||^2
        return orig["_compute_d"](ws, i, sigma)

    def compute_z(ws):
        n, q = ws.n, ws.q
        nnz = int(np.count_nonzero(ws.d[q:]))
        c.add(mac=n * nnz + n, mov=n, cmp=n - q)   # z, then the axpy x += t z
        return orig["_compute_z"](ws)

    def compute_r(ws):
        q = ws.q
        c.add(mac=q * (q - 1) // 2, div=q)
        return orig["_compute_r"](ws)

    def blocking(ws):
        c.add(cmp=4 * ws.q, div=ws.q)
        return orig["_blocking"](ws)

    def add_constraint(ws, row, sigma, uval):
        n, q = ws.n, ws.q
        if not c.jt_ready:
            c.add(mov=n * n)                       # lazy Jt = J0
            c.jt_ready = True
        nrot = int(np.count_nonzero(ws.d[q + 1:]))
        c.add(mac=nrot * 4 * n, div=2 * nrot, sqrt=nrot, cmp=n - q, mov=q + 1 + 6)
        return orig["_add_constraint"](ws, row, sigma, uval)

    def drop_constraint(ws, k):
        n, q = ws.n, ws.q
        shifts = sum(j + 2 for j in range(k, q - 1))
        rot = 0
        for j in range(k, q - 1):
            rot += 4 * (q - 2 - j) + 4 * n
        c.add(mac=rot, div=2 * (q - 1 - k), sqrt=q - 1 - k, mov=shifts + 5 * (q - k))
        return orig["_drop_constraint"](ws, k)

    def eqp_multipliers(ws):
        q = ws.q
        c.add(mac=q * (q - 1), div=2 * q)
        return orig["_eqp_multipliers"](ws)

    def eqp_primal(ws):
        c.add(mac=ws.n * ws.q, mov=ws.n)
        return orig["_eqp_primal"](ws)

    def clip(ws):
        c.add(cmp=ws.q, mac=ws.q)                   # with the dual update u -= t r before it
        return orig["_clip_multipliers"](ws)

    def kkt(ws, f):
        n, q = ws.n, ws.q
        ngen = sum(ws.kind[ws.act_row[j]] != _gi.ROW_BOX for j in range(q))
        c.add(mac=3 * n * n + n + q + ngen * n + q * (q - 1), div=2 * q, mov=n)
        return orig["_kkt_correction"](ws, f)

    def most_negative(ws, threshold):
        c.add(cmp=ws.q)
        return orig["_most_negative_multiplier"](ws, threshold)

    def most_violated(ws, tol, it):
        skip = int(np.sum((ws.act_pos >= 0) | (ws.kind == _gi.ROW_ZERO) | (ws.ign == it)))
        c.add(cmp=ws.m + 6 * (ws.m - skip))
        return orig["_most_violated"](ws, tol, it)

    def empty(ws):
        c.add(mov=4 * ws.n + 2 * ws.m)
        c.jt_ready = False
        return orig["_empty_active_set"](ws)

    def set_x0(ws, f, x0=None):
        c.add(mov=ws.n) if x0 is not None else c.add(mac=ws.n * (ws.n + 1))
        return orig["_set_x0"](ws, f, x0)

    wrappers = {"_row_value": row_value, "_xscale": xscale, "_compute_d": compute_d, "_compute_z": compute_z,
                "_compute_r": compute_r, "_blocking": blocking, "_add_constraint": add_constraint,
                "_drop_constraint": drop_constraint, "_eqp_multipliers": eqp_multipliers,
                "_eqp_primal": eqp_primal, "_clip_multipliers": clip, "_kkt_correction": kkt,
                "_most_negative_multiplier": most_negative, "_most_violated": most_violated,
                "_empty_active_set": empty, "_set_x0": set_x0}
    try:
        for name, fn in wrappers.items():
            setattr(_gi, name, fn)
        yield c
    finally:
        for name, fn in orig.items():
            setattr(_gi, name, fn)


def gi_ops(counter, ws, f, lo, hi, x0, keep):
    """Solve with :func:`mpcgen.qp.solver.solve` inside :func:`counting_gi`; returns ``(result, ops)``.

    A hot start (``keep``) keeps ``Jt``: the lazy reset is not counted then
    unless the solve empties the set.
    """
    counter.ops[:] = 0
    if keep and ws.kept:
        counter.jt_ready = True
    else:
        counter.jt_ready = False
    m = ws.m
    counter.add(div=2 * m, cmp=m)                    # scaled bounds
    res = _gi.solve(ws, f, lo, hi, keep=keep, x0=x0)
    return res, counter.ops.copy()
