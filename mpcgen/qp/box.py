"""A bound-row exploiting exact QP solver: primal-dual active sets with an exact dual stage.

Problem
-------
::

    minimise    1/2 x^T H x + f^T x
    subject to  lo <= A x <= hi          (row-wise, two-sided)

as in :mod:`mpcgen.qp.solver` (the same rows, bounds, statuses and results),
with a method built for the rows of a predictive controller: *box rows* (one
nonzero: an input amplitude, a slack), *pair rows* (two nonzeros: a rate row
``z_k - z_{k-1}``) and *dense rows* (output bounds, cumulative inputs).  This
module is the numpy reference of a C port: fixed sizes, no allocation in a
solve, bounded loops, deterministic tie rules, one helper per C function.
(Where a C loop is a plain dot product or scan, the Python uses numpy on the
same numbers; the docstrings give the loop.)

Constants (computed once, offline in the generated C)
-----------------------------------------------------
``Hp``, ``Hip``
    ``H`` and ``H^-1``, packed lower triangles by rows (``n (n+1) / 2`` each;
    entry ``(i, j)``, ``i >= j``, at ``i (i+1) / 2 + j``).  (``H`` and
    ``Hinv`` are their dense Python mirrors.)
rows, normalised to unit Euclidean norm (``As_i = A_i / |A_i|``)
    ``kind[m]`` (0 zero, 1 box, 2 pair, 3 dense), ``col0[m]``, ``col1[m]``,
    ``val0[m]``, ``val1[m]`` (the nonzeros of box and pair rows),
    ``row_norm[m]``, ``sdiag[m] = As_i^T H^-1 As_i``; for each dense row
    ``d = dslot[i]``: ``Ad[d][n]`` (the row) and ``Pd[d][n] = H^-1 As_i``.
the parametric part (in the backend / the generated ``solve_qp``)
    ``K = H^-1 F`` and ``k0 = H^-1 f0``: the unconstrained minimiser is
    ``x_u = -(K p + k0)``; the solver needs neither ``f`` nor ``H^-1 f``.

Work memory: one packed triangular factor of ``q_max (q_max + 1) / 2``
entries, ``O(n + m + q_max)`` vectors and ``pdas_max + 1`` 64-bit
signatures, where ``q_max <= min(n, m)`` bounds the rows of a working set;
no ``n x n`` array.

The factor
----------
One packed lower Cholesky factor ``L`` lives in ``Lp`` across iterations and
across calls (``ftype``):

* ``RANGE``: of ``S = N H^-1 N^T`` on an ordered list of rows with sides
  (``act_row[0..q)``, ``act_sigma``: ``+1`` lower side or equality, ``-1``
  upper side; ``N`` the signed normals ``sigma As_i``), the rows of a PDAS
  working set or the active set of the dual stage;
* ``FREE``: of ``H_FF`` on an ordered list of free columns
  (``fcol[0..nf)``), the columns not fixed by the box rows of a working set.

A row (column) is appended by one forward substitution ``l = L^-1 s`` and the
pivot ``sqrt(d - l^T l)`` (:func:`_chol_row`), removed by deleting its row and
column and a rank-one update of the trailing block (:func:`_chol_delete`); a
row whose side changes flips the signs of its row and column of ``L``
(:func:`_chol_flip`).  A RANGE pivot ``d - l^T l <= pivot_tol sdiag_i`` means
the row depends on the rows before it: it is not appended.  (``pivot_tol =
1e-11``, DAQP's ``zero_tol``: the pivot of a Schur complement carries a
rounding error of order ``eps sdiag``, so the squared test of the null-space
method, ``dep_tol^2 = 1e-20``, would accept exactly dependent rows.)

Method
------
**Stage 1, primal-dual active set (PDAS, semismooth Newton) on the bound
rows**, started from the previous call's final working set (hot start, the
factor kept with it) or from the equality rows (cold start).  A working set
``W`` gives each row a state: free, at its lower bound, at its upper bound,
or an equality.  One PDAS iteration:

1. *gather* ``W``: equality rows, then box rows, then pair rows, then dense
   rows, each class by row index (:func:`_gather`);
2. *plan* (:func:`_plan`): the cheapest of updating the factor in place,
   refactoring it as RANGE, or (box rows only, ``nf <= q_max``) as FREE, by
   integer cost estimates;
3. *reduced solve* of ``min 1/2 x^T H x + f^T x  s.t.  As_W x = b_W`` from
   ``x_u``: RANGE: ``u = S^-1 (b - N x_u)``, ``x = x_u + sum_j u_j H^-1 n_j``
   (:func:`_range_solve`); FREE: ``x_B`` fixed, ``H_FF dx_F = -H_FB dx_B``
   and the multipliers ``y_B = -val0 (H dx)_B`` (:func:`_free_solve`);
4. *update* (:func:`_pdas_update`): a row of ``W`` whose multiplier has the
   wrong sign becomes free (equality rows never); a free box row (and pair
   row with ``pdas_pair``) violated by more than ``tol`` (normalised rows,
   relative to ``max(1, |x|_inf, |bound|)``) enters ``W`` at the violated
   side; dense rows never enter in stage 1; nothing changes -> stage 1 ends;
5. *cycle test*: the working sets of a call are remembered by 64-bit
   signatures (:func:`_signature`); a repeated set (PDAS is deterministic and
   memoryless: a cycle) or the cap ``pdas_max`` on the solves ends PDAS
   (``cycle``, ``cap``).

**Stage 2, the dual method from the PDAS optimum**: stage 1 ended at an
S-pair (``x`` optimal on its rows, every multiplier of the right sign), so if
a row that cannot enter in stage 1 is violated, Goldfarb and Idnani's dual
method in range-space form continues from it on the RANGE factor
(:func:`_gi_run`: the most violated row, full or partial steps, implied and
infeasible rows, the final recomputation of ``x`` and ``u`` from the active
set and at most one restart from the empty set when that shows a negative
multiplier, as :mod:`mpcgen.qp.solver` does).

**Fallback** when PDAS ends by ``cycle`` or ``cap``: the dual method from the
last solved working set: while an inequality multiplier of the
equality-constrained QP on it is negative, the most negative is removed
(lowest position on ties), then :func:`_gi_run`.  It detects infeasibility
(``INFEASIBLE``) and stops at ``max_iter`` (``MAX_ITER``, its last, dual
feasible iterate).

Iterations: one per PDAS reduced solve (a working set without rows costs no
solve and counts nothing), one per addition or removal of the dual method.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import DimensionError, QPError
from ..normalize import as_float_array, as_shaped_vector
from .solver import (
    ACCEPT_TOL,
    DEFAULT_TOL,
    DUAL_TOL,
    EQUAL,
    LOWER,
    UPPER,
    QPResult,
    QPStatus,
)

__all__ = ["BoxQPWorkspace", "solve_box", "floor_ops", "OP_WEIGHTS", "DEFAULT_PDAS_MAX", "FREE", "AT_LOWER", "AT_UPPER", "AT_EQUAL",
           "ROW_ZERO", "ROW_BOX", "ROW_PAIR", "ROW_DENSE", "OPS", "F_NONE", "F_RANGE", "F_FREE"]

#: Row state: not in the working set.
FREE = 0
#: Row state: in the working set at its lower bound.
AT_LOWER = 1
#: Row state: in the working set at its upper bound.
AT_UPPER = 2
#: Row state: an equality row (``lo == hi``) in the working set.
AT_EQUAL = 3

#: Row kinds of :attr:`BoxQPWorkspace.kind`.
ROW_ZERO, ROW_BOX, ROW_PAIR, ROW_DENSE = 0, 1, 2, 3

#: Factor types (:attr:`BoxQPWorkspace.ftype`): none, Schur complement on rows, ``H_FF`` on free columns.
F_NONE, F_RANGE, F_FREE = 0, 1, 2

#: A reduced solve is refined (one step of iterative refinement with the residual of ``H``) when its
#: error estimate ``eps (cond_H + kappa) |x - x_u|_inf`` (RANGE; ``eps kappa |x - x_u|_inf`` FREE, which
#: does not use ``H^-1``) exceeds ``REFINE_TOL max(1, |x|_inf)``; ``kappa = (max L_ii / min L_ii)^2`` of
#: the factor, ``cond_H`` the condition number of ``H`` (a constant: the accuracy of ``H^-1``).
REFINE_TOL = 1e-13
_EPS = 2.220446049250313e-16

#: Default relative pivot below which a row is dependent on the rows of the RANGE factor.
DEFAULT_PIVOT_TOL = 1e-11

#: Default cap on the PDAS reduced solves of one call before the fallback takes over.
DEFAULT_PDAS_MAX = 8

#: Names of the operation counters of :attr:`BoxQPWorkspace.ops` (see :func:`_count`).
OPS = ("mac", "div", "sqrt", "cmp", "mov")
#: Weights of the counters in one number (:func:`mpcgen.qp.opcount.weighted`): a division 4, a square root
#: 8 (about their latency on a Cortex-M4F's FPU relative to a fused multiply-add), the rest 1.
OP_WEIGHTS = (1, 4, 8, 1, 1)


def _weighted(ops):
    return int(sum(int(o) * w for o, w in zip(ops, OP_WEIGHTS)))

# the same tie and ratio-test rules as mpcgen.qp.solver
_R_TOL = 1e-14
_TIE = 1e-9

_MASK64 = (1 << 64) - 1
_FNV_OFFSET = 0xcbf29ce484222325
_FNV_PRIME = 0x100000001b3


def _count(ws, mac=0, div=0, sqrt=0, cmp=0, mov=0):
    """Add to the operation counters (Python only; the C has none).

    ``mac`` multiply-adds (and multiplications), ``div`` divisions, ``sqrt``
    square roots, ``cmp`` comparisons of scans and tests, ``mov`` loads and
    stores that are not part of a multiply-add (gathers, copies, shifts).
    """
    o = ws.ops
    o[0] += mac
    o[1] += div
    o[2] += sqrt
    o[3] += cmp
    o[4] += mov


# ----------------------------------------------------------------------------
# workspace
# ----------------------------------------------------------------------------

class BoxQPWorkspace:
    """Constant data and preallocated work arrays of :func:`solve_box`.

    Parameters
    ----------
    H : array_like, shape (n, n)
        Symmetric positive definite Hessian (as :class:`mpcgen.qp.QPWorkspace`).
    A : array_like, shape (m, n), optional
        Constraint rows; zero, duplicated and dependent rows are allowed.
    pivot_tol : float, optional
        Linear dependence: a RANGE pivot ``<= pivot_tol * sdiag`` (keyword only).
    pdas_max : int, optional
        Cap on the PDAS reduced solves of one call (keyword only).
    q_max : int, optional
        Rows the factor may hold; default ``min(n, m)``, which never binds.
        A smaller (e.g. certified) bound shrinks the work memory: working rows
        beyond it are treated as dependent, and a dual step that would exceed
        it ends the call with ``MAX_ITER``.
    pdas_pair : bool, optional
        Whether pair rows (rates) may enter a PDAS working set; by default
        they are left to the dual stage like dense rows.
    fallback_start : {"hot", "cold"}, optional
        Where the fallback starts: from the last PDAS working set (default) or
        from the empty set.

    Notes
    -----
    The attributes are the C arrays of the module docstring: constants
    ``Hp, Hip, kind, col0, col1, val0, val1, row_norm, sdiag, dslot, Ad,
    Pd, enter``; work arrays ``x, xu, dx, t, zd`` (n), ``colrow, cpos`` (n),
    ``st, st2, lo_s, hi_s, eq, act_pos, ign`` (m), ``wrow, wb, wy, wsig,
    act_row, act_sigma, act_eq, u, sv, rv, fcol`` (q_max), ``ws_``
    (max(n, q_max)), ``Lp`` (q_max (q_max+1)/2), ``sig`` (pdas_max + 1) and
    the scalars ``ftype, q, nf, kept``.  ``ops`` counts the operations of the
    last call and ``info`` describes it (Python only).
    """

    def __init__(self, H, A=None, *, pivot_tol=DEFAULT_PIVOT_TOL, pdas_max=DEFAULT_PDAS_MAX, q_max=None,
                 pdas_pair=False, fallback_start="hot"):
        H = as_float_array(H, "H", "a square matrix", QPError)
        if H.ndim != 2 or H.shape[0] != H.shape[1] or H.shape[0] == 0:
            raise DimensionError(f"H must be a non-empty square matrix, expected shape (n, n), got shape {H.shape}")
        n = H.shape[0]
        if not np.all(np.isfinite(H)):
            raise QPError("H must be finite")
        scale = float(np.max(np.abs(H)))
        if float(np.max(np.abs(H - H.T))) > 1e-12 * scale:
            raise QPError("H must be symmetric (max|H - H^T| <= 1e-12 max|H|)")
        H = 0.5 * (H + H.T)
        eig = np.linalg.eigvalsh(H)
        if not eig[0] > n * np.finfo(float).eps * max(eig[-1], 0.0):
            raise QPError(f"H must be positive definite: smallest eigenvalue {eig[0]:.6e} (largest {eig[-1]:.6e})")
        if A is None:
            A = np.zeros((0, n))
        A = as_float_array(A, "A", "a matrix", QPError)
        if A.ndim == 1 and A.size == n:
            A = A.reshape(1, n)
        if A.ndim == 1 and A.size == 0:
            A = A.reshape(0, n)
        if A.ndim != 2 or A.shape[1] != n:
            raise DimensionError(f"A must have shape (m, {n}) ({n} = size of H), got shape {A.shape}")
        if not np.all(np.isfinite(A)):
            raise QPError("A must be finite")
        m = A.shape[0]
        try:
            pivot_tol = float(pivot_tol)
        except (TypeError, ValueError):
            raise QPError(f"pivot_tol must be a number in (0, 1), got {pivot_tol!r}") from None
        if not 0.0 < pivot_tol < 1.0:
            raise QPError(f"pivot_tol must be a number in (0, 1), got {pivot_tol!r}")
        if isinstance(pdas_max, bool) or not isinstance(pdas_max, (int, np.integer)) or pdas_max < 0:
            raise QPError(f"pdas_max must be an integer >= 0, got {pdas_max!r}")
        qm = min(n, m) if q_max is None else q_max
        if isinstance(qm, bool) or not isinstance(qm, (int, np.integer)) or not 0 <= qm <= n:
            raise QPError(f"q_max must be an integer in 0 .. n = {n}, got {q_max!r}")
        if fallback_start not in ("hot", "cold"):
            raise QPError(f"fallback_start must be 'hot' or 'cold', got {fallback_start!r}")

        self.n, self.m = n, m
        self.pivot_tol = pivot_tol
        self.pdas_max = int(pdas_max)
        self.q_max = int(qm)
        self.pdas_pair = bool(pdas_pair)
        self.fallback_start = fallback_start
        self.ymiss = False
        self.max_iter_default = 10 * (n + m) + 50 + self.pdas_max
        self.H = H
        self.A = A.copy()
        #: condition number of H (eigenvalue ratio): the refinement test's accuracy of the H^-1 constants
        self.cond_H = float(eig[-1] / eig[0])

        # packed H and H^-1 (offline: the generator emits them)
        Hinv = np.linalg.inv(H)
        Hinv = 0.5 * (Hinv + Hinv.T)
        #: dense Python mirror of ``Hip`` (vectorised reads; the C reads the packed triangle)
        self.Hinv = Hinv
        self.Hp = np.zeros(n * (n + 1) // 2)
        self.Hip = np.zeros(n * (n + 1) // 2)
        for i in range(n):
            self.Hp[i * (i + 1) // 2:i * (i + 1) // 2 + i + 1] = H[i, :i + 1]
            self.Hip[i * (i + 1) // 2:i * (i + 1) // 2 + i + 1] = Hinv[i, :i + 1]

        # rows
        self.kind = np.zeros(m, dtype=np.int64)
        self.col0 = np.full(m, -1, dtype=np.int64)
        self.col1 = np.full(m, -1, dtype=np.int64)
        self.val0 = np.zeros(m)
        self.val1 = np.zeros(m)
        self.row_norm = np.ones(m)
        self.sdiag = np.zeros(m)
        self.dslot = np.full(m, -1, dtype=np.int64)
        dense = []
        for i in range(m):
            nz = np.nonzero(A[i])[0]
            if nz.size == 0:
                continue
            if nz.size == 1:
                j = int(nz[0])
                self.kind[i] = ROW_BOX
                self.row_norm[i] = abs(float(A[i, j]))
                self.col0[i] = j
                self.val0[i] = 1.0 if A[i, j] > 0 else -1.0
                self.sdiag[i] = Hinv[j, j]
                continue
            nrm = math.sqrt(float(np.dot(A[i], A[i])))
            self.row_norm[i] = nrm
            a = A[i] / nrm
            if nz.size == 2:
                j0, j1 = int(nz[0]), int(nz[1])
                self.kind[i] = ROW_PAIR
                self.col0[i], self.col1[i] = j0, j1
                self.val0[i], self.val1[i] = a[j0], a[j1]
                self.sdiag[i] = (a[j0] * a[j0] * Hinv[j0, j0] + 2 * a[j0] * a[j1] * Hinv[j0, j1]
                                 + a[j1] * a[j1] * Hinv[j1, j1])
            else:
                self.kind[i] = ROW_DENSE
                self.dslot[i] = len(dense)
                dense.append(a)
        self.ndense = len(dense)
        self.Ad = np.array(dense).reshape(len(dense), n)
        self.Pd = (self.Ad @ Hinv).reshape(len(dense), n)         # row d: H^-1 As_i (H^-1 symmetric)
        for i in range(m):
            if self.kind[i] == ROW_DENSE:
                d = self.dslot[i]
                self.sdiag[i] = float(self.Ad[d] @ self.Pd[d])
        #: rows that may enter a PDAS working set: box rows (and pair rows with ``pdas_pair``)
        self.enter = (self.kind == ROW_BOX) | ((self.kind == ROW_PAIR) & self.pdas_pair)
        #: nonzero rows left to the dual stage
        self.nlate = int(np.sum(~self.enter & (self.kind != ROW_ZERO)))
        # Python only: the normalised rows as one matrix (vectorised row values: the same numbers as the
        # row helper) and the multiply-adds of one row value per row
        self.As = np.zeros((m, n))
        for i in range(m):
            if self.kind[i] != ROW_ZERO:
                self.As[i] = A[i] / self.row_norm[i]
        self._row_cost = np.where(self.kind == ROW_DENSE, n, self.kind).astype(np.int64)

        # work arrays
        qq = max(self.q_max, 1)
        self.x = np.zeros(n)
        self.xu = np.zeros(n)
        self.dx = np.zeros(n)
        self.t = np.zeros(n)
        self.zd = np.zeros(n)
        self.colrow = np.full(n, -1, dtype=np.int64)
        self.cpos = np.full(n, -1, dtype=np.int64)
        self.st = np.zeros(m, dtype=np.int64)
        self.st2 = np.zeros(m, dtype=np.int64)
        self.lo_s = np.zeros(m)
        self.hi_s = np.zeros(m)
        self.eq = np.zeros(m, dtype=bool)
        self.act_pos = np.full(m, -1, dtype=np.int64)
        self.ign = np.full(m, -1, dtype=np.int64)
        self.wrow = np.full(qq, -1, dtype=np.int64)
        self.wb = np.zeros(qq)
        self.wy = np.zeros(qq)
        self.wsig = np.zeros(qq, dtype=np.int64)
        self.act_row = np.full(qq, -1, dtype=np.int64)
        self.act_sigma = np.zeros(qq, dtype=np.int64)
        self.act_eq = np.zeros(qq, dtype=bool)
        self.u = np.zeros(qq)
        self.sv = np.zeros(qq)
        self.rv = np.zeros(qq)
        self.fcol = np.full(qq, -1, dtype=np.int64)
        self.ws_ = np.zeros(max(qq, n))
        self.Lp = np.zeros(qq * (qq + 1) // 2)
        self.sig = np.zeros(self.pdas_max + 1, dtype=np.uint64)
        self.ftype = F_NONE
        self.q = 0
        self.nf = 0
        #: whether ``st`` and the factor hold the final working set of a previous solve (hot start)
        self.kept = False
        # Python only: packed indices of column t of a factor, rows t+1.. (back substitution)
        big = max(qq, n)
        self._lcol = [np.array([r * (r + 1) // 2 + t for r in range(t + 1, big)], dtype=np.int64)
                      for t in range(big)]
        #: operation counters of the last call, in the order of :data:`OPS`
        self.ops = np.zeros(len(OPS), dtype=np.int64)
        #: details of the last call (see :func:`solve_box`)
        self.info = {}

    def forget(self):
        """Make the next ``keep=True`` solve a cold start."""
        self.kept = False

    @property
    def work_doubles(self):
        """Work memory of the C port in doubles (the factor and the vectors; integers counted as doubles)."""
        qq = max(self.q_max, 1)
        return qq * (qq + 1) // 2 + 7 * self.n + 7 * self.m + 11 * qq + self.pdas_max + 1

    @property
    def const_doubles(self):
        """Constant data in doubles: packed ``H`` and ``H^-1``, the row data (``K``, ``k0`` not included)."""
        n = self.n
        return n * (n + 1) + 7 * self.m + 2 * n * self.ndense

    def __repr__(self):
        counts = [int(np.sum(self.kind == k)) for k in (ROW_BOX, ROW_PAIR, ROW_DENSE)]
        return f"BoxQPWorkspace(n={self.n}, m={self.m}, box={counts[0]}, pair={counts[1]}, dense={counts[2]})"

    def solve(self, lo, hi, x0=None, f=None, **kw):
        """Same as :func:`solve_box` ``(self, lo, hi, x0, f, ...)``."""
        return solve_box(self, lo, hi, x0=x0, f=f, **kw)


# ----------------------------------------------------------------------------
# row helpers (each maps to one C function)
# ----------------------------------------------------------------------------

def _row_value(ws, i, x):
    """``As_i^T x``: one, two or ``n`` multiply-adds."""
    k = ws.kind[i]
    if k == ROW_BOX:
        _count(ws, mac=1)
        return ws.val0[i] * x[ws.col0[i]]
    if k == ROW_PAIR:
        _count(ws, mac=2)
        return ws.val0[i] * x[ws.col0[i]] + ws.val1[i] * x[ws.col1[i]]
    if k == ROW_DENSE:
        _count(ws, mac=ws.n)
        return float(np.dot(ws.Ad[ws.dslot[i]], x))
    return 0.0


def _s_entry(ws, i, j):
    """``As_i^T H^-1 As_j``: 1, 2 or 4 reads of ``Hip`` for box and pair rows, a dot with ``Pd`` otherwise."""
    ki, kj = ws.kind[i], ws.kind[j]
    if ki == ROW_DENSE or kj == ROW_DENSE:
        if ki != ROW_DENSE:
            i, j, ki, kj = j, i, kj, ki
        P = ws.Pd[ws.dslot[i]]
        if kj == ROW_BOX:
            _count(ws, mac=1)
            return ws.val0[j] * P[ws.col0[j]]
        if kj == ROW_PAIR:
            _count(ws, mac=2)
            return ws.val0[j] * P[ws.col0[j]] + ws.val1[j] * P[ws.col1[j]]
        _count(ws, mac=ws.n)
        return float(np.dot(P, ws.Ad[ws.dslot[j]]))
    Hi = ws.Hinv                                  # C: Hip[pidx(., .)]
    a0, c0 = ws.val0[i], ws.col0[i]
    b0, d0 = ws.val0[j], ws.col0[j]
    s = a0 * b0 * Hi[c0, d0]
    nm = 2
    if kj == ROW_PAIR:
        s += a0 * ws.val1[j] * Hi[c0, ws.col1[j]]
        nm += 2
    if ki == ROW_PAIR:
        a1, c1 = ws.val1[i], ws.col1[i]
        s += a1 * b0 * Hi[c1, d0]
        nm += 2
        if kj == ROW_PAIR:
            s += a1 * ws.val1[j] * Hi[c1, ws.col1[j]]
            nm += 2
    _count(ws, mac=nm)
    return s


def _add_hinv_row(ws, i, coef, out):
    """``out += coef * H^-1 As_i``: one or two columns of ``H^-1`` (C: ``Hip[c(c+1)/2 + 0..c]``, then
    ``Hip[r(r+1)/2 + c]`` for ``r > c``), or the row ``Pd[d]``."""
    n = ws.n
    k = ws.kind[i]
    if k == ROW_DENSE:
        out += coef * ws.Pd[ws.dslot[i]]
        _count(ws, mac=n)
        return
    out += (coef * ws.val0[i]) * ws.Hinv[:, ws.col0[i]]
    _count(ws, mac=n + 1)
    if k == ROW_PAIR:
        out += (coef * ws.val1[i]) * ws.Hinv[:, ws.col1[i]]
        _count(ws, mac=n + 1)


def _side_bound(ws, i, sigma):
    """Scaled bound of row ``i`` on side ``sigma`` (+1 lower, -1 upper)."""
    return ws.lo_s[i] if sigma > 0 else ws.hi_s[i]


def _xscale(ws, x):
    """``max(1, max_k |x_k|)``, the scale of the violation test."""
    _count(ws, cmp=ws.n)
    return max(1.0, float(np.max(np.abs(x))))


def _signature(ws, st):
    """64-bit FNV-1a signature of a working set: the pairs (row, state) of its rows by row index.

    In C: ``uint64_t h = 0xcbf29ce484222325; for i: if (st[i]) { h ^= 4 i + st[i];
    h *= 0x100000001b3; }`` (folded into the pass that gathers or updates the set).
    """
    h = _FNV_OFFSET
    nz = np.flatnonzero(st > 0)
    for i in nz:
        h ^= 4 * int(i) + int(st[i])
        h = (h * _FNV_PRIME) & _MASK64
    _count(ws, mac=2 * nz.size)
    return h


# ----------------------------------------------------------------------------
# the packed Cholesky factor
# ----------------------------------------------------------------------------

def _chol_row(ws, k, s):
    """Row ``k`` of the factor from ``s[0..k)`` (the new column of the matrix against the rows before):
    ``l = L^-1 s`` by forward substitution into ``Lp[k(k+1)/2 + 0..k)``; returns ``l^T l``.  The caller
    writes the pivot ``Lp[k(k+1)/2 + k] = sqrt(d - l^T l)`` when it accepts the row."""
    Lp = ws.Lp
    base = k * (k + 1) // 2
    for t in range(k):
        bt = t * (t + 1) // 2
        Lp[base + t] = (s[t] - np.dot(Lp[bt:bt + t], Lp[base:base + t])) / Lp[bt + t]
    _count(ws, mac=k * (k - 1) // 2 + k, div=k)
    return float(np.dot(Lp[base:base + k], Lp[base:base + k]))


def _chol_delete(ws, k, q):
    """Delete row and column ``k`` of the ``q x q`` factor.

    Rows ``k+1..q-1`` lose entry ``k`` and move up one row; the trailing
    block ``L33`` becomes the factor of ``L33 L33^T + l l^T`` (``l`` the
    removed column below the diagonal, in ``rv``) by the rank-one update
    ``r = sqrt(L_jj^2 + l_j^2)``, ``c = r / L_jj``, ``s = l_j / L_jj``,
    ``L_jj = r``, ``L_ij = (L_ij + s l_i) / c``, ``l_i = c l_i - s L_ij``
    (rows ``i > j``).
    """
    Lp = ws.Lp
    l = ws.rv
    for r in range(k + 1, q):
        l[r - k - 1] = Lp[r * (r + 1) // 2 + k]
    for r in range(k + 1, q):
        old = r * (r + 1) // 2
        new = (r - 1) * r // 2
        Lp[new:new + k] = Lp[old:old + k]
        Lp[new + k:new + r] = Lp[old + k + 1:old + r + 1]
    _count(ws, mov=(q - k - 1) * (q + k) // 2 + (q - k - 1))
    nt = q - 1 - k
    for a in range(nt):
        ra = k + a
        da = ra * (ra + 1) // 2 + ra
        Ljj = Lp[da]
        r = math.sqrt(Ljj * Ljj + l[a] * l[a])
        c = r / Ljj
        s = l[a] / Ljj
        Lp[da] = r
        if a + 1 < nt:
            idx = ws._lcol[ra][:nt - a - 1]       # C: Lp[rb(rb+1)/2 + ra], rb = ra+1..q-2
            col = (Lp[idx] + s * l[a + 1:nt]) / c
            Lp[idx] = col
            l[a + 1:nt] = c * l[a + 1:nt] - s * col
    _count(ws, mac=nt * (nt - 1) + 2 * nt, div=nt * (nt - 1) // 2 + 2 * nt, sqrt=nt)


def _chol_flip(ws, k, q):
    """Negate row ``k`` (entries ``0..k-1``) and column ``k`` (rows ``k+1..q-1``) of the factor: the factor
    of ``D S D`` with ``D = diag(1, .., -1, .., 1)`` (a row's side changed)."""
    Lp = ws.Lp
    base = k * (k + 1) // 2
    Lp[base:base + k] = -Lp[base:base + k]
    idx = ws._lcol[k][:q - k - 1]
    Lp[idx] = -Lp[idx]
    _count(ws, mov=q - 1)


def _chol_forward(ws, v, out, q):
    """``out = L^-1 v`` (forward substitution, first ``q`` rows)."""
    Lp = ws.Lp
    for t in range(q):
        bt = t * (t + 1) // 2
        out[t] = (v[t] - np.dot(Lp[bt:bt + t], out[:t])) / Lp[bt + t]
    _count(ws, mac=q * (q - 1) // 2, div=q)


def _chol_backward(ws, v, out, q):
    """``out = L^-T v`` (back substitution; column ``t`` of the packed rows is ``Lp[r(r+1)/2 + t]``)."""
    Lp = ws.Lp
    for t in range(q - 1, -1, -1):
        idx = ws._lcol[t][:q - t - 1]
        out[t] = (v[t] - np.dot(Lp[idx], out[t + 1:q])) / Lp[t * (t + 1) // 2 + t]
    _count(ws, mac=q * (q - 1) // 2, div=q)


# ----------------------------------------------------------------------------
# the RANGE factor: rows with sides (shared with the dual method)
# ----------------------------------------------------------------------------

def _rf_clear(ws):
    """Empty RANGE factor (``q = 0``; ``act_pos`` of its rows reset)."""
    for j in range(ws.q):
        ws.act_pos[ws.act_row[j]] = -1
    _count(ws, mov=ws.q)
    ws.q = 0
    ws.ftype = F_RANGE


def _rf_append(ws, row, sigma):
    """Append ``(row, sigma)`` to the RANGE factor unless it is dependent on its rows (pivot ``<=
    pivot_tol sdiag``) or the factor is full; returns whether it was appended (``u`` entry 0)."""
    q = ws.q
    if q >= ws.q_max or q >= ws.n:
        return False
    for t in range(q):
        ws.ws_[t] = ws.act_sigma[t] * sigma * _s_entry(ws, int(ws.act_row[t]), row)
    ll = _chol_row(ws, q, ws.ws_)
    piv = ws.sdiag[row] - ll
    _count(ws, cmp=1)
    if not piv > ws.pivot_tol * ws.sdiag[row]:
        return False
    ws.Lp[q * (q + 1) // 2 + q] = math.sqrt(piv)
    ws.act_row[q] = row
    ws.act_sigma[q] = sigma
    ws.act_eq[q] = ws.eq[row]
    ws.u[q] = 0.0
    ws.act_pos[row] = q
    ws.q = q + 1
    _count(ws, sqrt=1, mov=5)
    return True


def _rf_remove(ws, k):
    """Remove position ``k`` of the RANGE factor (rows, sides, multipliers shift left)."""
    q = ws.q
    _chol_delete(ws, k, q)
    ws.act_pos[ws.act_row[k]] = -1
    for j in range(k, q - 1):
        ws.act_row[j] = ws.act_row[j + 1]
        ws.act_sigma[j] = ws.act_sigma[j + 1]
        ws.act_eq[j] = ws.act_eq[j + 1]
        ws.u[j] = ws.u[j + 1]
        ws.act_pos[ws.act_row[j]] = j
    ws.act_row[q - 1] = -1
    ws.act_sigma[q - 1] = 0
    ws.act_eq[q - 1] = False
    ws.u[q - 1] = 0.0
    ws.q = q - 1
    _count(ws, mov=5 * (q - k))


def _ff_append(ws, c):
    """Append free column ``c`` to the FREE factor (``H`` is positive definite: always accepted)."""
    nf = ws.nf
    for a in range(nf):
        ws.ws_[a] = ws.H[ws.fcol[a], c]           # C: Hp[pidx(fcol[a], c)]
    ll = _chol_row(ws, nf, ws.ws_)
    piv = ws.H[c, c] - ll
    if not piv > 0.0:     # pragma: no cover - H is positive definite
        raise QPError("H_FF lost positive definiteness in rounding")
    ws.Lp[nf * (nf + 1) // 2 + nf] = math.sqrt(piv)
    ws.fcol[nf] = c
    ws.cpos[c] = nf
    ws.nf = nf + 1
    _count(ws, sqrt=1, mov=nf + 3)


def _ff_remove(ws, k):
    """Remove position ``k`` of the FREE factor."""
    nf = ws.nf
    _chol_delete(ws, k, nf)
    ws.cpos[ws.fcol[k]] = -1
    for a in range(k, nf - 1):
        ws.fcol[a] = ws.fcol[a + 1]
        ws.cpos[ws.fcol[a]] = a
    ws.fcol[nf - 1] = -1
    ws.nf = nf - 1
    _count(ws, mov=2 * (nf - k))


# ----------------------------------------------------------------------------
# stage 1: PDAS
# ----------------------------------------------------------------------------

def _gather(ws):
    """The working rows in solve order into ``wrow`` / ``wb``; returns ``(nw, all_box)``.

    Order: equality rows, box rows, pair rows, dense rows, each by row index;
    ``wb`` holds the scaled bound of the row's state and ``st2`` each
    working row's state.  Rows beyond the first ``q_max`` are left out like
    dependent rows (``st2 = -1``).  In C one pass counts the classes, one
    fills them in.
    """
    st, kind = ws.st, ws.kind
    ineq = (st == AT_LOWER) | (st == AT_UPPER)
    rows = np.concatenate([np.flatnonzero(st == AT_EQUAL)] + [np.flatnonzero(ineq & (kind == k))
                                                             for k in (ROW_BOX, ROW_PAIR, ROW_DENSE)])
    _count(ws, cmp=2 * ws.m)
    ws.st2[rows] = st[rows]
    _count(ws, mov=rows.size)
    rows = _dedup_columns(ws, rows)
    if rows.size > ws.q_max:
        ws.st2[rows[ws.q_max:]] = -1
        rows = rows[:ws.q_max]
        ws.info["overflow"] += 1
    nw = rows.size
    ws.wrow[:nw] = rows
    ws.wb[:nw] = np.where(st[rows] == AT_UPPER, ws.hi_s[rows], ws.lo_s[rows])
    _count(ws, mov=2 * nw)
    return nw, bool(np.all(kind[rows] == ROW_BOX))


def _dedup_columns(ws, rows):
    """One box working row per column: the tightest.

    A box row at side ``sigma`` bounds ``x_c`` from below when ``d = val0
    sigma = +1`` (by ``v = val0 b``) and from above when ``d = -1``; an
    equality row fixes it.  Of the working box rows on one column (in gather
    order) the first is kept unless a later one bounds ``x_c`` in the same
    direction strictly tighter (a larger lower bound, a smaller upper
    bound), which then replaces it; the others are flagged dependent
    (``st2 = -1``) and leave the list.  In C: ``colrow[c]`` holds the row kept
    on column ``c`` during one pass over the gathered rows, a second pass
    compacts the list.
    """
    colrow = ws.colrow
    colrow[:] = -1
    out = np.empty(rows.size, dtype=bool)
    for j, i in enumerate(rows):
        i = int(i)
        out[j] = True
        if ws.kind[i] != ROW_BOX:
            continue
        c = int(ws.col0[i])
        k = int(colrow[c])
        if k < 0:
            colrow[c] = i
            continue
        sk, si = ws.st[k], ws.st[i]
        if sk != AT_EQUAL and si != AT_EQUAL:
            dk = ws.val0[k] * (1 if sk == AT_LOWER else -1)
            di = ws.val0[i] * (1 if si == AT_LOWER else -1)
            vk = ws.val0[k] * (ws.lo_s[k] if sk == AT_LOWER else ws.hi_s[k])
            vi = ws.val0[i] * (ws.lo_s[i] if si == AT_LOWER else ws.hi_s[i])
            if (dk > 0) == (di > 0) and ((dk > 0 and vi > vk) or (dk < 0 and vi < vk)):   # dk, di are +-1
                ws.st2[k] = -1
                colrow[c] = i
                continue
        ws.st2[i] = -1
    _count(ws, mov=ws.n + rows.size, cmp=3 * rows.size)
    keep = ws.st2[rows] != -1
    return rows[keep]


def _fix_columns(ws, nw):
    """Box working rows (one per column after :func:`_dedup_columns`) fix their columns: ``colrow[c]``,
    ``dx_c = val0 b - x_u,c`` (``dx = 0`` elsewhere); returns their number."""
    colrow, dx = ws.colrow, ws.dx
    colrow[:] = -1
    dx[:] = 0.0
    k = 0
    for j in range(nw):
        i = int(ws.wrow[j])
        c = int(ws.col0[i])
        if colrow[c] >= 0:
            ws.st2[i] = -1
            continue
        colrow[c] = i
        dx[c] = ws.val0[i] * ws.wb[j] - ws.xu[c]
        ws.wrow[k] = i
        ws.wb[k] = ws.wb[j]
        k += 1
    _count(ws, mov=2 * ws.n + 3 * nw, cmp=nw, mac=nw)
    return k


def _desired_sigma(ws, i):
    """Side of a working row in the RANGE factor: -1 at an upper bound, +1 at a lower bound; an equality
    row keeps the side it has in the factor (+1 when it is not in it)."""
    s = ws.st[i]
    if s == AT_UPPER:
        return -1
    if s == AT_EQUAL and ws.act_pos[i] >= 0:
        return int(ws.act_sigma[ws.act_pos[i]])
    return 1


def _plan(ws, nw, all_box):
    """``(ftype, refactor)`` of the cheapest way to a factor for the working rows ``wrow[0..nw)``.

    Integer estimates of multiply-adds: RANGE refactor ``sum_{t<nw} (t(t+1)/2
    + t)``; RANGE update (the factor is RANGE): every factor row that left
    costs the square of the rows after it, every new row ``t(t+1)/2 + t`` at
    size ``t``; the RANGE solve ``nw^2 + n ncol + nw`` (``ncol`` columns of
    ``H^-1``: 2 per pair row).  FREE (box rows only, ``nf = n - fixed
    columns <= q_max``): refactor ``sum_{a<nf} (a(a+1)/2 + a)``, update (the
    factor is FREE) likewise over the columns, solve ``nf nfix + nf^2 +
    nfix (n + 1) + n``.  The smallest total wins, RANGE on ties, update
    before refactor on ties.  Box working rows have their columns fixed
    (:func:`_fix_columns`) before, so ``colrow`` and the compacted ``wrow``
    are those of a FREE solve.
    """
    n = ws.n
    ncol = 0
    for j in range(nw):
        ncol += 2 if ws.kind[ws.wrow[j]] == ROW_PAIR else 1
    refac = 0
    for t in range(nw):
        refac += t * (t + 1) // 2 + t
    upd = -1
    if ws.ftype == F_RANGE:
        upd = 0
        keep = ws.q
        for j in range(ws.q - 1, -1, -1):
            r = ws.act_row[j]
            if ws.st[r] == FREE or ws.st2[r] == -1:
                upd += (keep - 1 - j) * (keep - 1 - j)
                keep -= 1
        t = keep
        for j in range(nw):
            if ws.act_pos[ws.wrow[j]] < 0:
                upd += t * (t + 1) // 2 + t
                t += 1
    c_range = (upd if 0 <= upd <= refac else refac) + nw * nw + n * ncol + nw
    r_refac = not (0 <= upd <= refac)
    _count(ws, cmp=ws.q + 2 * nw, mac=nw)
    if not all_box:
        return F_RANGE, r_refac
    nfix = 0
    for c in range(n):
        if ws.colrow[c] >= 0:
            nfix += 1
    nf = n - nfix
    _count(ws, cmp=n)
    if nf > ws.q_max:
        return F_RANGE, r_refac
    frefac = 0
    for a in range(nf):
        frefac += a * (a + 1) // 2 + a
    fupd = -1
    if ws.ftype == F_FREE:
        fupd = 0
        keep = ws.nf
        for a in range(ws.nf - 1, -1, -1):
            if ws.colrow[ws.fcol[a]] >= 0:
                fupd += (keep - 1 - a) * (keep - 1 - a)
                keep -= 1
        t = keep
        for c in range(n):
            if ws.colrow[c] < 0 and ws.cpos[c] < 0:
                fupd += t * (t + 1) // 2 + t
                t += 1
        _count(ws, cmp=ws.nf + n)
    c_free = (fupd if 0 <= fupd <= frefac else frefac) + nf * nfix + nf * nf + nfix * (n + 1) + n
    if c_free < c_range:
        return F_FREE, not (0 <= fupd <= frefac)
    return F_RANGE, r_refac


def _sync_range(ws, nw, refactor):
    """Make the RANGE factor that of the working rows: (refactor) empty it, or (update) remove the rows
    that left or are flagged dependent (last position first) and flip the side of rows whose side
    changed; then append the working rows not in it, in gather order; a dependent row (or one that does
    not fit) is flagged ``st2 = -1``.  ``act_eq`` follows this call's equality rows."""
    if refactor or ws.ftype != F_RANGE:
        if ws.ftype == F_FREE:
            ws.nf = 0
            ws.cpos[:] = -1
            _count(ws, mov=ws.n)
        if ws.ftype != F_RANGE:
            ws.q = 0
            ws.act_pos[:] = -1
            _count(ws, mov=ws.m)
        _rf_clear(ws)
    else:
        for j in range(ws.q - 1, -1, -1):
            r = int(ws.act_row[j])
            if ws.st[r] == FREE or ws.st2[r] == -1:
                _rf_remove(ws, j)
        for j in range(ws.q):
            r = int(ws.act_row[j])
            want = _desired_sigma(ws, r)
            if want != ws.act_sigma[j]:
                _chol_flip(ws, j, ws.q)
                ws.act_sigma[j] = want
            ws.act_eq[j] = ws.eq[r]
        _count(ws, cmp=3 * ws.q)
    for j in range(nw):
        i = int(ws.wrow[j])
        if ws.act_pos[i] >= 0 or ws.st2[i] == -1:
            continue
        if not _rf_append(ws, i, _desired_sigma(ws, i)):
            ws.st2[i] = -1
    _count(ws, cmp=nw)


def _needs_refinement(ws, kappa, with_hinv):
    """Whether the error estimate of the last solve exceeds ``REFINE_TOL max(1, |x|_inf)`` (see
    :data:`REFINE_TOL`); ``2 n`` compares."""
    dxn = float(np.max(np.abs(ws.x - ws.xu))) if ws.n else 0.0
    xs = max(1.0, float(np.max(np.abs(ws.x))))
    _count(ws, cmp=2 * ws.n, mac=2)
    return _EPS * ((ws.cond_H if with_hinv else 0.0) + kappa) * dxn > REFINE_TOL * xs


def _cond_estimate(ws, q):
    """``(max_i L_ii / min_i L_ii)^2`` over the first ``q`` diagonal entries of the factor (1 if empty)."""
    if q == 0:
        return 1.0
    d = ws.Lp[[t * (t + 1) // 2 + t for t in range(q)]]
    _count(ws, cmp=2 * q, div=1, mac=1)
    r = float(d.max() / d.min())
    return r * r


def _refine_range(ws):
    """One step of iterative refinement of ``(x, u)`` on the RANGE factor's rows.

    Residuals ``g = N^T u - H (x - x_u)`` (stationarity; ``H x_u = -f``) and
    ``e_j = b_j - n_j^T x``, computed in extended precision (Python: numpy's
    ``longdouble``; C: compensated dot products, Ogita-Rump-Oishi ``Dot2``
    with ``fma``; counted as 4 multiply-adds per term) and rounded; the
    correction solves the KKT system with them: ``w = H^-1 g``, ``du = S^-1 (e
    - N w)``, ``dx = w + sum_j du_j H^-1 n_j``.  Costs about ``5 n^2``; done
    only when :func:`_needs_refinement` says so.  (With residuals in working
    precision the correction stalls at ``eps |N^T u|``, which the soft output
    rows' multipliers make large.)
    """
    n, q = ws.n, ws.q
    LD = np.longdouble
    d = ws.x.astype(LD) - ws.xu.astype(LD)
    g = -(ws.H.astype(LD) @ d)                       # C: Dot2 over the packed H
    for j in range(q):
        r = int(ws.act_row[j])
        g += (LD(ws.u[j]) * int(ws.act_sigma[j])) * ws.As[r].astype(LD)
    _count(ws, mac=4 * (n * n + n + int(np.sum(ws._row_cost[ws.act_row[:q]]))))
    w = ws.zd
    w[:] = ws.Hinv @ g.astype(float)                 # C: packed H^-1 times g
    _count(ws, mac=n * n)
    for j in range(q):
        r, sg = int(ws.act_row[j]), int(ws.act_sigma[j])
        e = LD(sg) * (LD(_side_bound(ws, r, sg)) - ws.As[r].astype(LD) @ ws.x.astype(LD))
        ws.sv[j] = float(e) - sg * _row_value(ws, r, w)
        _count(ws, mac=4 * int(ws._row_cost[r]))
    _chol_forward(ws, ws.sv, ws.rv, q)
    _chol_backward(ws, ws.rv, ws.sv, q)
    ws.x += w
    _count(ws, mac=n + q)
    for j in range(q):
        ws.u[j] += ws.sv[j]
        _add_hinv_row(ws, int(ws.act_row[j]), ws.sv[j] * ws.act_sigma[j], ws.x)
    ws.info["refined"] += 1


def _range_solve(ws):
    """Reduced solve on the RANGE factor: ``c = L^-1 (b - N x_u)`` with ``b_j - n_j^T x_u = sigma_j
    (bound_j - As_j^T x_u)``, ``u = L^-T c``, ``x = x_u + sum_j u_j sigma_j H^-1 As_j``.  The kept rows go
    to ``wrow``/``wsig`` and their multipliers ``y = -sigma u`` (``H x + f + As^T y = 0``) to ``wy``;
    returns their number."""
    q = ws.q
    ws.ymiss = False
    for j in range(q):
        row, sg = int(ws.act_row[j]), int(ws.act_sigma[j])
        ws.sv[j] = sg * (_side_bound(ws, row, sg) - _row_value(ws, row, ws.xu))
    _chol_forward(ws, ws.sv, ws.rv, q)
    _chol_backward(ws, ws.rv, ws.u, q)
    ws.x[:] = ws.xu
    _count(ws, mov=ws.n, mac=q)
    for j in range(q):
        _add_hinv_row(ws, int(ws.act_row[j]), ws.u[j] * ws.act_sigma[j], ws.x)
    for j in range(q):
        ws.wrow[j] = ws.act_row[j]
        ws.wsig[j] = ws.act_sigma[j]
        ws.wy[j] = -ws.act_sigma[j] * ws.u[j]
    _count(ws, mov=3 * q, mac=q)
    return q


def _sync_free(ws, refactor):
    """Make the FREE factor that of the free columns (``colrow[c] < 0``): (refactor) empty it, or (update)
    remove the columns now fixed (last position first); then append the free columns not in it, in
    increasing order."""
    if refactor or ws.ftype != F_FREE:
        if ws.ftype == F_RANGE:
            _rf_clear(ws)
        ws.nf = 0
        ws.cpos[:] = -1
        _count(ws, mov=ws.n)
        ws.ftype = F_FREE
    else:
        for a in range(ws.nf - 1, -1, -1):
            if ws.colrow[ws.fcol[a]] >= 0:
                _ff_remove(ws, a)
        _count(ws, cmp=ws.nf)
    for c in range(ws.n):
        if ws.colrow[c] < 0 and ws.cpos[c] < 0:
            _ff_append(ws, c)
    _count(ws, cmp=ws.n)


def _free_solve(ws, nk):
    """Reduced solve on the FREE factor (the fixing rows in ``wrow[0..nk)``, ``dx_B`` in ``dx``):
    ``g_a = -sum_j H[fcol_a][col_j] dx_{col_j}``, ``L L^T dx_F = g`` (forward and back substitution in
    factor order), ``x = x_u + dx``, ``y_i = -val0_i (H dx)_c`` (row ``c`` of ``H``: ``n`` multiply-adds)
    for the row fixing column ``c``; sides to ``wsig``.  Returns ``nk``."""
    n, nf = ws.n, ws.nf
    fcol = ws.fcol[:nf]
    fixed = ws.col0[ws.wrow[:nk]]
    g = ws.t
    g[:nf] = -(ws.H[np.ix_(fcol, fixed)] @ ws.dx[fixed])      # C: packed reads Hp[pidx(fcol_a, col_j)]
    _count(ws, mac=nf * nk, mov=nf)
    _chol_forward(ws, g, ws.ws_, nf)
    _chol_backward(ws, ws.ws_, g, nf)
    ws.dx[fcol] = g[:nf]
    np.add(ws.xu, ws.dx, out=ws.x)
    _count(ws, mov=nf, mac=n)
    ws.wsig[:nk] = np.where(ws.st[ws.wrow[:nk]] == AT_UPPER, -1, 1)
    _count(ws, mov=nk)
    ws.ymiss = True
    return nk


def _refine_free(ws):
    """One step of iterative refinement of a FREE solve: ``r_F = -(H dx)_F`` in extended precision (as
    :func:`_refine_range`), ``L L^T delta = r_F``, ``dx_F += delta``, ``x = x_u + dx``; the multipliers are
    recomputed after it."""
    n, nf = ws.n, ws.nf
    fcol = ws.fcol[:nf]
    g = ws.t
    g[:nf] = (-(ws.H[fcol].astype(np.longdouble) @ ws.dx.astype(np.longdouble))).astype(float)
    _count(ws, mac=4 * nf * n)
    _chol_forward(ws, g, ws.ws_, nf)
    _chol_backward(ws, ws.ws_, g, nf)
    ws.dx[fcol] += g[:nf]
    np.add(ws.xu, ws.dx, out=ws.x)
    _count(ws, mac=nf + n)
    ws.ymiss = True
    ws.info["refined"] += 1


def _refine_last(ws, nk):
    """Refine the last PDAS solve when :func:`_needs_refinement` says so; returns whether it did."""
    if ws.ftype == F_RANGE:
        if not _needs_refinement(ws, _cond_estimate(ws, ws.q), True):
            return False
        _refine_range(ws)
        for j in range(ws.q):
            ws.wy[j] = -ws.act_sigma[j] * ws.u[j]
        _count(ws, mov=ws.q, mac=ws.q)
        return True
    if not _needs_refinement(ws, _cond_estimate(ws, ws.nf), False):
        return False
    _refine_free(ws)
    return True


def _free_multipliers(ws, nk):
    """The multipliers of the fixing rows after a FREE solve: ``y_i = -val0_i (H dx)_c``."""
    fixed = ws.col0[ws.wrow[:nk]]
    ws.wy[:nk] = -ws.val0[ws.wrow[:nk]] * (ws.H[fixed] @ ws.dx)   # C: row c of the packed H times dx
    _count(ws, mac=nk * (ws.n + 1))
    ws.ymiss = False


def _pdas_update(ws, nk, tol):
    """The next working set into ``st2`` from ``(x, wy)``; returns whether it differs from the kept set.

    Kept rows (``wrow[0..nk)``): free when the multiplier has the wrong sign
    (``y > 0`` at a lower bound, ``y < 0`` at an upper bound; never for an
    equality row), else unchanged.  A row that cannot enter (``enter[i]``
    false: dense rows, pair rows unless ``pdas_pair``) is free when not kept.
    Every other row (free, or flagged dependent by the solve with ``st2 =
    -1``): with ``v = As_i^T x`` and ``s = max(1, |x|_inf)``, at its lower
    bound when ``lo_s - v > tol max(s, |lo_s|)``, else at its upper bound
    when ``v - hi_s > tol max(s, |hi_s|)`` (an equality row: ``AT_EQUAL``),
    else free.  In C one loop over the kept rows and one over all rows.
    """
    st, st2 = ws.st, ws.st2
    rows = ws.wrow[:nk]
    xs = _xscale(ws, ws.x)
    dropped = st2 == -1
    kept = np.zeros(ws.m, dtype=bool)
    kept[rows] = True
    test = ~kept & ws.enter
    v = ws.As @ ws.x                                  # C: the row helper, only for the rows tested
    _count(ws, mac=int(np.sum(ws._row_cost[test])), cmp=ws.m)
    lo, hi = ws.lo_s, ws.hi_s
    with np.errstate(invalid="ignore"):
        vlo = test & (lo > -math.inf) & (lo - v > tol * np.maximum(xs, np.abs(lo)))
        vhi = test & ~vlo & (hi < math.inf) & (v - hi > tol * np.maximum(xs, np.abs(hi)))
    _count(ws, cmp=4 * int(np.sum(test)))
    new = np.where(vlo, AT_LOWER, np.where(vhi, AT_UPPER, FREE))
    new = np.where((vlo | vhi) & ws.eq, AT_EQUAL, new)
    old = np.where(dropped, FREE, st)
    st2[test] = new[test]
    st2[~kept & ~ws.enter] = FREE
    entered = bool(np.any(new[test] != old[test]))
    sk = st[rows]
    if ws.ymiss:
        _free_multipliers(ws, nk)
    y = ws.wy[:nk]
    wrong = ((sk == AT_LOWER) & (y > 0.0)) | ((sk == AT_UPPER) & (y < 0.0))
    st2[rows] = np.where(wrong, FREE, sk)
    _count(ws, cmp=2 * nk, mov=nk)
    return entered or bool(np.any(wrong))


def _start_states(ws, hot):
    """Row states of the first working set: the kept ones (hot) or none; equality rows always, rows whose
    side's bound is now infinite free, a row kept as an equality that is not one now free."""
    for i in range(ws.m):
        s = ws.st[i] if hot else FREE
        if ws.kind[i] == ROW_ZERO:
            s = FREE
        elif ws.eq[i]:
            s = AT_EQUAL
        elif s == AT_EQUAL:
            s = FREE
        elif s == AT_LOWER and ws.lo_s[i] == -math.inf:
            s = FREE
        elif s == AT_UPPER and ws.hi_s[i] == math.inf:
            s = FREE
        ws.st[i] = s
    _count(ws, cmp=2 * ws.m if hot else 0, mov=ws.m)
    if not hot:
        ws.ftype = F_NONE
        ws.q = 0
        ws.nf = 0
        ws.act_pos[:] = -1
        ws.cpos[:] = -1
        _count(ws, mov=ws.m + ws.n)


def _pdas(ws, tol, kmax):
    """PDAS from the states in ``st``; returns ``(converged, solves, nk)``.

    ``wrow[0..nk)``, ``wsig``, ``wy`` and ``x`` hold the last solve (its
    kept rows, sides, multipliers); on convergence ``st`` is its working set.
    """
    info = ws.info
    solves = 0
    nsig = 0
    nk = 0
    while True:
        if solves >= kmax and bool(np.any(ws.st > 0)):   # C: folded into the pass of the update
            if solves == 0:                                # no solve: the fallback starts from x_u
                ws.x[:] = ws.xu
                ws.ymiss = False
                _count(ws, mov=ws.n)
            info["pdas_end"] = "cap"
            return False, solves, nk
        nw, all_box = _gather(ws)
        ws.sig[nsig] = np.uint64(_signature(ws, ws.st))
        nsig += 1
        if nw == 0:
            ws.x[:] = ws.xu
            nk = 0
            ws.ymiss = False
            _count(ws, mov=ws.n)
        else:
            nkb = _fix_columns(ws, nw) if all_box else nw
            ftype, refactor = _plan(ws, nkb, all_box)
            if ftype == F_FREE:
                _sync_free(ws, refactor)
                nk = _free_solve(ws, nkb)
            else:
                _sync_range(ws, nkb, refactor)
                nk = _range_solve(ws)
            solves += 1
            info["modes"].append((0 if ftype == F_RANGE else 2) + (1 if refactor else 0))
            info["sizes"].append(int(nw))
        changed = _pdas_update(ws, nk, tol)
        if not changed and nw > 0 and _refine_last(ws, nk):
            changed = _pdas_update(ws, nk, tol)      # the refined point decides
        if not changed:
            ws.st, ws.st2 = ws.st2, ws.st      # the kept set (dropped rows free) is the solution's
            info["pdas_end"] = "solved"
            return True, solves, nk
        h = np.uint64(_signature(ws, ws.st2))
        _count(ws, cmp=nsig)
        for t in range(nsig):
            if ws.sig[t] == h:
                info["pdas_end"] = "cycle"
                return False, solves, nk
        ws.st, ws.st2 = ws.st2, ws.st


# ----------------------------------------------------------------------------
# stage 2 and fallback: Goldfarb-Idnani in range-space form on the RANGE factor
# ----------------------------------------------------------------------------

def _gi_reset(ws):
    """Empty active set, ``x = x_u``."""
    if ws.ftype == F_FREE:
        ws.nf = 0
        ws.cpos[:] = -1
        _count(ws, mov=ws.n)
    if ws.ftype != F_RANGE:
        ws.q = 0
        ws.act_pos[:] = -1
        _count(ws, mov=ws.m)
    _rf_clear(ws)
    ws.ign[:] = -1
    ws.x[:] = ws.xu
    _count(ws, mov=ws.n + ws.m)


def _gi_from_last(ws, nk):
    """The dual method's state from the last PDAS solve: after a RANGE solve the factor and ``u`` are
    already those of its kept rows (unless that solve had no rows: then the factor still holds older
    rows and is emptied); after a FREE solve the rows ``wrow[0..nk)`` with sides ``wsig`` are
    appended to an empty RANGE factor (box rows on distinct columns: never dependent) and ``u = -sigma
    y``.  ``x`` is that of the solve."""
    ws.ign[:] = -1
    _count(ws, mov=ws.m)
    if ws.ftype == F_RANGE and ws.q == nk:
        return
    if ws.ymiss:
        _free_multipliers(ws, nk)
    x = ws.x.copy()
    _gi_reset(ws)
    ws.x[:] = x
    for j in range(nk):
        i, sg = int(ws.wrow[j]), int(ws.wsig[j])
        if _rf_append(ws, i, sg):
            ws.u[ws.q - 1] = -sg * ws.wy[j]
    _count(ws, mac=nk)


def _gi_eqp(ws):
    """Multipliers of the equality-constrained QP on the active rows: ``u = S^-1 (b - N x_u)``."""
    q = ws.q
    for j in range(q):
        row, sg = int(ws.act_row[j]), int(ws.act_sigma[j])
        ws.sv[j] = sg * (_side_bound(ws, row, sg) - _row_value(ws, row, ws.xu))
    _count(ws, mac=q)
    _chol_forward(ws, ws.sv, ws.rv, q)
    _chol_backward(ws, ws.rv, ws.u, q)


def _gi_primal(ws):
    """``x = x_u + sum_j u_j H^-1 n_j``."""
    ws.x[:] = ws.xu
    _count(ws, mov=ws.n)
    for j in range(ws.q):
        if ws.u[j] != 0.0:
            _add_hinv_row(ws, int(ws.act_row[j]), ws.u[j] * ws.act_sigma[j], ws.x)


def _gi_clip(ws):
    """Negative inequality multipliers to 0 (rounding safeguard)."""
    for j in range(ws.q):
        if not ws.act_eq[j] and ws.u[j] < 0.0:
            ws.u[j] = 0.0
    _count(ws, cmp=ws.q)


def _gi_most_negative(ws, threshold):
    """Position of the most negative inequality multiplier below ``threshold`` (lowest on ties), or -1."""
    k = -1
    umin = threshold
    for j in range(ws.q):
        if not ws.act_eq[j] and ws.u[j] < umin:
            umin = ws.u[j]
            k = j
    _count(ws, cmp=ws.q)
    return k


def _gi_hot(ws, budget):
    """Fallback start on the last solved working set (RANGE factor, ``u`` its multipliers): while an
    inequality multiplier is negative, remove the most negative (lowest position on ties) and recompute
    ``u`` (one iteration each); then ``x = x_u + sum_j u_j H^-1 n_j`` if anything was removed.  When the
    cap is reached the set is emptied (``x = x_u``).  Returns ``(iterations, removed)``."""
    it = 0
    while ws.q > 0:
        k = _gi_most_negative(ws, 0.0)
        if k < 0:
            break
        if it >= budget:
            _gi_reset(ws)
            return it, True
        _rf_remove(ws, k)
        it += 1
        _gi_eqp(ws)
    if it:
        _gi_primal(ws)
    return it, it > 0


def _gi_most_violated(ws, tol, it, late_only=False):
    """``(p, sigma)`` of the most violated side of a non-active row (the rule of mpcgen.qp.solver).

    With ``v = As_i^T x`` and ``s = max(1, |x|_inf)``: the lower side is
    violated when ``lo_s - v > tol max(s, |lo_s|)``, the upper side when
    ``v - hi_s > tol max(s, |hi_s|)``; rows in index order, the lower side
    first, a later side replaces the best so far only when its violation is
    larger by the relative tie tolerance (``viol > best (1 + 1e-9)``).
    Active rows, zero rows and rows found implied since the last change
    (``ign[i] == it``) are skipped; ``late_only``: only the rows that cannot
    enter a PDAS working set are scanned (after a converged PDAS, which has
    checked the others).
    """
    xs = _xscale(ws, ws.x)
    test = (ws.act_pos < 0) & (ws.kind != ROW_ZERO) & (ws.ign != it)
    if late_only:
        test &= ~ws.enter
    v = ws.As @ ws.x                                  # C: the row helper, only for the rows tested
    _count(ws, mac=int(np.sum(ws._row_cost[test])), cmp=ws.m + 6 * int(np.sum(test)))
    lo, hi = ws.lo_s, ws.hi_s
    with np.errstate(invalid="ignore"):
        vl = lo - v
        vh = v - hi
        cl = test & (lo > -math.inf) & (vl > tol * np.maximum(xs, np.abs(lo)))
        ch = test & (hi < math.inf) & (vh > tol * np.maximum(xs, np.abs(hi)))
    best = 0.0
    p, sg = -1, 0
    for i in np.flatnonzero(cl | ch):              # the sequential scan over the violated sides
        if cl[i] and vl[i] > best * (1.0 + _TIE):
            best, p, sg = float(vl[i]), int(i), 1
        if ch[i] and vh[i] > best * (1.0 + _TIE):
            best, p, sg = float(vh[i]), int(i), -1
    return p, sg


def _gi_blocking(ws):
    """Ratio test ``(k, t1)`` over active inequalities with ``r_j > 1e-14 max(1, max|r|)``, ties to the
    lowest row index (as mpcgen.qp.solver)."""
    q = ws.q
    rmax = 1.0
    for j in range(q):
        if abs(ws.rv[j]) > rmax:
            rmax = abs(ws.rv[j])
    thresh = _R_TOL * rmax
    k = -1
    t1 = math.inf
    for j in range(q):
        if ws.act_eq[j] or not ws.rv[j] > thresh:
            continue
        ratio = ws.u[j] / ws.rv[j]
        if k < 0 or ratio < t1 - _TIE * abs(t1) or (ratio <= t1 + _TIE * abs(t1) and ws.act_row[j] < ws.act_row[k]):
            t1 = ratio
            k = j
    _count(ws, cmp=4 * q, div=q)
    return k, t1


def _gi_direction(ws, p, sigma):
    """``sv = L^-1 N H^-1 n_p``, ``rv = S^-1 N H^-1 n_p``; returns ``ztn = n_p^T H^-1 n_p - |sv|^2``."""
    q = ws.q
    for t in range(q):
        ws.ws_[t] = ws.act_sigma[t] * sigma * _s_entry(ws, int(ws.act_row[t]), p)
    _chol_forward(ws, ws.ws_, ws.sv, q)
    _chol_backward(ws, ws.sv, ws.rv, q)
    _count(ws, mac=q)
    return ws.sdiag[p] - float(np.dot(ws.sv[:q], ws.sv[:q]))


def _gi_primal_direction(ws, p, sigma):
    """``zd = H^-1 n_p - sum_j r_j H^-1 n_j``."""
    ws.zd[:] = 0.0
    _count(ws, mov=ws.n)
    _add_hinv_row(ws, p, float(sigma), ws.zd)
    for j in range(ws.q):
        if ws.rv[j] != 0.0:
            _add_hinv_row(ws, int(ws.act_row[j]), -ws.rv[j] * ws.act_sigma[j], ws.zd)


def _gi_append(ws, row, sigma, piv, uval):
    """Append ``(row, sigma)`` after a full step: factor row ``[sv[0..q), sqrt(piv)]``."""
    q = ws.q
    base = q * (q + 1) // 2
    ws.Lp[base:base + q] = ws.sv[:q]
    ws.Lp[base + q] = math.sqrt(piv)
    ws.act_row[q] = row
    ws.act_sigma[q] = sigma
    ws.act_eq[q] = ws.eq[row]
    ws.u[q] = uval
    ws.act_pos[row] = q
    ws.q = q + 1
    _count(ws, sqrt=1, mov=q + 6)


def _gi_run(ws, it, max_iter, tol, restarted, dirty=True):
    """The dual iteration from the current S-pair; returns ``(status, it, pending, sigma, up, message)``.

    ``dirty`` false: ``x`` and ``u`` are already those of the active set (a
    PDAS solve), so a scan that finds no violation ends without the final
    recomputation.
    """
    while True:
        p, sigma = _gi_most_violated(ws, tol, it)
        if p < 0:
            if dirty:
                _gi_eqp(ws)
                scale = 1.0
                for j in range(ws.q):
                    scale = max(scale, abs(float(ws.u[j])))
                _count(ws, cmp=ws.q)
                dual_ok = _gi_most_negative(ws, -DUAL_TOL * scale) < 0
                _gi_primal(ws)
                if _needs_refinement(ws, _cond_estimate(ws, ws.q), True):
                    _refine_range(ws)
                _gi_clip(ws)
                dirty = False
                if not dual_ok and not restarted:
                    restarted = True
                    ws.info["restart"] = True
                    _gi_reset(ws)
                continue
            return QPStatus.SOLVED, it, -1, 0, 0.0, "solved"
        up = 0.0
        while True:
            q = ws.q
            ztn = _gi_direction(ws, p, sigma)
            dependent = q >= ws.n or not ztn > ws.pivot_tol * ws.sdiag[p]
            k, t1 = _gi_blocking(ws)
            if dependent:
                bp = sigma * _side_bound(ws, p, sigma)
                gap = bp
                gscale = max(1.0, abs(bp))
                for j in range(q):
                    rj_bj = ws.rv[j] * ws.act_sigma[j] * _side_bound(ws, ws.act_row[j], ws.act_sigma[j])
                    gap -= rj_bj
                    gscale += abs(rj_bj)
                _count(ws, mac=2 * q, cmp=2)
                if gap <= tol * gscale:
                    if up != 0.0:
                        for j in range(q):
                            ws.u[j] += up * ws.rv[j]
                        _count(ws, mac=q)
                        _gi_clip(ws)
                    ws.ign[p] = it
                    break
                if k < 0:
                    return (QPStatus.INFEASIBLE, it, p, sigma, up,
                            f"infeasible: row {p} ({'lower' if sigma > 0 else 'upper'} side) cannot be "
                            f"satisfied together with the active rows")
            if it >= max_iter:
                return QPStatus.MAX_ITER, it, p, sigma, up, f"iteration cap max_iter = {max_iter} reached"
            if dependent:
                t = t1
                full = False
            else:
                if q >= ws.q_max:
                    return (QPStatus.MAX_ITER, it, p, sigma, up,
                            f"the active set would exceed q_max = {ws.q_max} rows")
                _gi_primal_direction(ws, p, sigma)
                slack = sigma * (_side_bound(ws, p, sigma) - _row_value(ws, p, ws.x))
                t2 = max(slack, 0.0) / ztn
                full = k < 0 or t2 <= t1 + _TIE * abs(t1)
                t = t2 if full else t1
                ws.x += t * ws.zd                      # axpy
                _count(ws, mac=ws.n, div=1, cmp=2)
            for j in range(q):
                ws.u[j] -= t * ws.rv[j]
            _count(ws, mac=q)
            _gi_clip(ws)
            up += t
            it += 1
            dirty = True
            if full:
                _gi_append(ws, p, sigma, ztn, up)
                break
            ws.u[k] = 0.0
            _rf_remove(ws, k)


# ----------------------------------------------------------------------------
# the solve
# ----------------------------------------------------------------------------

def _check_data(lo, hi):
    for name, vec in (("lo", lo), ("hi", hi)):
        bad = np.nonzero(np.isnan(vec))[0]
        if bad.size:
            return f"{name} must not contain NaN, got {name}[{int(bad[0])}] = nan"
    bad = np.nonzero(lo == math.inf)[0]
    if bad.size:
        return f"lo must be < +inf, got lo[{int(bad[0])}] = inf"
    bad = np.nonzero(hi == -math.inf)[0]
    if bad.size:
        return f"hi must be > -inf, got hi[{int(bad[0])}] = -inf"
    bad = np.nonzero(lo > hi)[0]
    if bad.size:
        i = int(bad[0])
        return f"lo must be <= hi, got lo[{i}] = {lo[i]!r} > hi[{i}] = {hi[i]!r}"
    return None


def solve_box(ws, lo, hi, x0=None, f=None, max_iter=None, tol=DEFAULT_TOL, *, keep=False):
    """Solve ``min 1/2 x^T H x + f^T x  s.t.  lo <= A x <= hi`` (module docstring: PDAS, dual stage, fallback).

    Parameters
    ----------
    ws : BoxQPWorkspace
    lo, hi : array_like, shape (m,)
        Row bounds (``-inf`` / ``+inf`` allowed; ``lo == hi`` an equality).
    x0 : array_like, shape (n,), optional
        The unconstrained minimiser ``-H^-1 f`` (a parametric caller has it as
        ``-(K p + k0)``); computed from ``f`` when omitted.
    f : array_like, shape (n,), optional
        The linear term: for the objective value of the result (and ``x0``
        when that is omitted); ``-H x0`` when omitted.
    max_iter : int, optional
        Cap on all iterations (PDAS solves plus additions and removals of the
        dual method); default ``ws.max_iter_default``.
    tol : float, optional
        Primal feasibility tolerance (normalised rows, as :func:`mpcgen.qp.solve`).
    keep : bool, optional
        Hot start from the final working set and factor of the previous call
        (keyword only).

    Returns
    -------
    QPResult
        As :func:`mpcgen.qp.solve`: ``SOLVED`` (the optimum), ``INFEASIBLE``
        (found by the dual method), ``MAX_ITER`` (the dual method's last
        iterate: dual feasible, its active rows held with equality; ``x0``
        itself when the cap leaves the fallback no iteration) or ``INVALID``.
        ``ws.info``: ``pdas`` (reduced solves), ``dual`` (iterations of the
        dual method), ``stage`` (1 PDAS alone, 2 PDAS then the dual method,
        3 fallback), ``pdas_end`` (``solved``, ``cycle``, ``cap``),
        ``modes`` (per solve: 0 RANGE update, 1 RANGE refactor, 2 FREE update,
        3 FREE refactor), ``sizes``; ``ws.ops`` counts its operations.
    """
    if not isinstance(ws, BoxQPWorkspace):
        raise QPError(f"ws must be a BoxQPWorkspace, got {type(ws).__name__}")
    n, m = ws.n, ws.m
    lo = as_shaped_vector(lo, m, "lo", QPError)
    hi = as_shaped_vector(hi, m, "hi", QPError)
    if max_iter is None:
        max_iter = ws.max_iter_default
    elif isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise QPError(f"max_iter must be an integer >= 0 or None, got {max_iter!r}")
    max_iter = int(max_iter)
    try:
        tol = float(tol)
    except (TypeError, ValueError):
        raise QPError(f"tol must be a finite number >= 0, got {tol!r}") from None
    if not (math.isfinite(tol) and tol >= 0.0):
        raise QPError(f"tol must be a finite number >= 0, got {tol!r}")
    if x0 is None and f is None:
        raise QPError("give x0 (the unconstrained minimiser) or f")
    fv = None if f is None else as_shaped_vector(f, n, "f", QPError)
    xv = None if x0 is None else as_shaped_vector(x0, n, "x0", QPError)
    ws.ops[:] = 0
    ws.info = {"pdas": 0, "dual": 0, "modes": [], "sizes": [], "pdas_end": "", "restart": False,
               "overflow": 0, "stage": 1, "refined": 0}
    msg = _check_data(lo, hi)
    if msg is None and fv is not None and not np.all(np.isfinite(fv)):
        msg = f"f must be finite, got f[{int(np.argmax(~np.isfinite(fv)))}] = {fv[np.argmax(~np.isfinite(fv))]}"
    if msg is None and xv is not None and not np.all(np.isfinite(xv)):
        msg = f"x0 must be finite, got x0[{int(np.argmax(~np.isfinite(xv)))}] = {xv[np.argmax(~np.isfinite(xv))]}"
    if msg is not None:
        return QPResult(x=None, status=QPStatus.INVALID, iterations=0, multipliers=None, message=msg)
    if xv is None:
        ws.xu[:] = -np.linalg.solve(ws.H, fv)           # Python convenience; the C gets x_u = -(K p + k0)
    else:
        ws.xu[:] = xv
    for i in range(m):
        ws.lo_s[i] = lo[i] / ws.row_norm[i]
        ws.hi_s[i] = hi[i] / ws.row_norm[i]
        ws.eq[i] = lo[i] == hi[i]
    _count(ws, div=2 * m, cmp=m)
    for i in range(m):
        if ws.kind[i] == ROW_ZERO and (lo[i] > tol * max(1.0, abs(lo[i])) or hi[i] < -tol * max(1.0, abs(hi[i]))):
            _start_states(ws, False)
            ws.x[:] = ws.xu
            ws.kept = True
            return _result(ws, fv, lo, hi, QPStatus.INFEASIBLE, 0, [], np.zeros(m),
                           f"row {i} of A is zero but its bounds [{lo[i]}, {hi[i]}] exclude 0")

    _start_states(ws, keep and ws.kept)
    ws.kept = True
    ok, solves, nk = _pdas(ws, tol, min(ws.pdas_max, max_iter))
    ws.info["pdas"] = solves
    it = solves
    if ok:
        late = False
        if ws.nlate:
            _gi_from_last(ws, nk)
            late = _gi_most_violated(ws, tol, it, late_only=True)[0] >= 0
        if not late:
            y = np.zeros(m)
            active = []
            for j in range(nk):
                i = int(ws.wrow[j])
                y[i] = ws.wy[j] / ws.row_norm[i]
                s = ws.st[i]
                active.append((i, EQUAL if s == AT_EQUAL else (LOWER if s == AT_LOWER else UPPER)))
            return _result(ws, fv, lo, hi, QPStatus.SOLVED, solves, active, y, "solved")
        ws.info["stage"] = 2
        status, it, pend, psig, pup, message = _gi_run(ws, it, max_iter, tol, False, dirty=False)
    else:
        ws.info["stage"] = 3
        if ws.fallback_start == "hot":
            _gi_from_last(ws, nk)
            used, moved = _gi_hot(ws, max_iter - it)
            it += used
        else:
            _gi_reset(ws)
            moved = True
        status, it, pend, psig, pup, message = _gi_run(ws, it, max_iter, tol, False, dirty=moved)
    ws.info["dual"] = it - solves
    y = np.zeros(m)
    active = []
    ws.st[:] = FREE
    for j in range(ws.q):
        row, sg = int(ws.act_row[j]), int(ws.act_sigma[j])
        y[row] = -sg * ws.u[j] / ws.row_norm[row]
        eqr = bool(ws.act_eq[j])
        active.append((row, EQUAL if eqr else (LOWER if sg > 0 else UPPER)))
        ws.st[row] = AT_EQUAL if eqr else (AT_LOWER if sg > 0 else AT_UPPER)
    _count(ws, mov=ws.m + 2 * ws.q)
    if pend >= 0 and pup != 0.0:
        y[pend] = -psig * pup / ws.row_norm[pend]
    return _result(ws, fv, lo, hi, status, it, active, y, message)


def _unacceptable(x, ax, lo, hi):
    """Why a solved answer is not usable (:attr:`QPStatus.NUMERIC`, as :mod:`mpcgen.qp.solver`: ``x`` not
    finite, or a row violated by more than :data:`~mpcgen.qp.solver.ACCEPT_TOL` of ``max(1, |bound|)``),
    or ``None``."""
    if not np.all(np.isfinite(x)):
        return "numeric: the answer is not finite (the data overflowed)"
    if ax is None:
        return None
    with np.errstate(all="ignore"):
        scale_lo = np.maximum(1.0, np.abs(np.where(np.isfinite(lo), lo, 0.0)))
        scale_hi = np.maximum(1.0, np.abs(np.where(np.isfinite(hi), hi, 0.0)))
        rel = np.maximum((lo - ax) / scale_lo, (ax - hi) / scale_hi)
    rel = np.where(np.isnan(rel), np.inf, rel)
    i = int(np.argmax(rel))
    if rel[i] > ACCEPT_TOL:
        return (f"numeric: row {i} is violated by {rel[i]:.3g} of its bound's scale (more than {ACCEPT_TOL:g}): "
                "the data's scale is beyond what the arithmetic resolves")
    return None


def _result(ws, f, lo, hi, status, it, active, y, message):
    """The :class:`QPResult` (Python only: the objective and the violation are for the caller); a solved
    answer that is not usable becomes :attr:`QPStatus.NUMERIC` (:func:`_unacceptable`)."""
    x = ws.x.copy()
    ax = None
    with np.errstate(all="ignore"):      # an overflowed answer is reported by its status, not a warning
        if f is None:
            f = -(ws.H @ ws.xu)
        obj = float(0.5 * x @ (ws.H @ x) + f @ x)
        if ws.m:
            ax = ws.A @ x
            max_viol = float(np.max(np.maximum(np.maximum(lo - ax, ax - hi), 0.0)))
        else:
            max_viol = 0.0
    if status == QPStatus.SOLVED:
        bad = _unacceptable(x, ax, lo, hi)
        if bad is not None:
            status, message = QPStatus.NUMERIC, bad
    return QPResult(x=x, status=status, iterations=int(it), active=active, multipliers=y, objective=obj,
                    max_violation=max_viol, message=message)


def floor_ops(bws, lo, hi, x0, active):
    """Operations of the floor at one QP: one reduced solve on ``active`` (``(row, side)`` pairs of the
    optimum) from scratch by the cheaper of the two solves of :mod:`mpcgen.qp.box` (a Schur complement
    of ``H^-1`` on the rows, or, for box rows, the Cholesky factor of ``H_FF``) and the optimality check
    (every row's violation and every multiplier's sign); ``x_u`` not included.

    Uses (and overwrites) the work arrays of the :class:`BoxQPWorkspace` ``bws`` (its next solve is
    cold).  Returns the counts in the order of :data:`OPS` (the cheaper by :data:`OP_WEIGHTS`).
    """
    ws = bws
    m = ws.m
    ws.xu[:] = x0
    for i in range(m):
        ws.lo_s[i] = lo[i] / ws.row_norm[i]
        ws.hi_s[i] = hi[i] / ws.row_norm[i]
        ws.eq[i] = lo[i] == hi[i]
    enter = ws.enter
    best = None
    try:
        ws.enter = ws.kind != ROW_ZERO              # the check covers every row
        for ftype in (F_RANGE, F_FREE):
            ws.st[:] = FREE
            for row, side in active:
                ws.st[row] = AT_EQUAL if side == EQUAL else (AT_LOWER if side == LOWER
                                                                       else AT_UPPER)
            ws.ftype, ws.q, ws.nf = F_NONE, 0, 0
            ws.act_pos[:] = -1
            ws.cpos[:] = -1
            ws.ops[:] = 0
            ws.info = {"overflow": 0, "refined": 0}
            _count(ws, div=2 * m, cmp=m)
            nw, all_box = _gather(ws)
            if nw == 0:
                ws.x[:] = ws.xu
                nk = 0
            elif ftype == F_FREE:
                if not all_box:
                    continue
                nk = _fix_columns(ws, nw)
                if ws.n - nk > ws.q_max:
                    continue
                _sync_free(ws, True)
                nk = _free_solve(ws, nk)
            else:
                _sync_range(ws, nw, True)
                nk = _range_solve(ws)
            _pdas_update(ws, nk, DEFAULT_TOL)
            ops = ws.ops.copy()
            if best is None or _weighted(ops) < _weighted(best):
                best = ops
    finally:
        ws.enter = enter
        ws.kept = False
    return best
