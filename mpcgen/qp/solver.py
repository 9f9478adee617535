"""Goldfarb-Idnani dual active-set QP solver: the numpy reference of the C99 port.

Problem
-------
::

    minimise    1/2 x^T H x + f^T x
    subject to  lo <= A x <= hi          (row-wise, two-sided)

``H`` (n x n, symmetric positive definite) and ``A`` (m x n) are fixed when a
:class:`QPWorkspace` is built; ``f``, ``lo`` and ``hi`` change at every call of
:func:`solve` (model predictive control: a new sample, the same matrices).
``lo[i]`` may be ``-inf`` and ``hi[i]`` ``+inf``; ``lo[i] == hi[i]`` makes row
``i`` an equality for that call.

Algorithm (Goldfarb & Idnani 1983, as in quadprog's ``qpgen2``)
---------------------------------------------------------------
Setup (once): ``H = L L^T`` (Cholesky, ``L`` lower triangular) and
``Jt = L^-1``, i.e. ``J = L^-T`` stored transposed; every row of ``A`` is
divided by its Euclidean norm (the bounds are divided by the same norm at each
solve), rows with a single nonzero are flagged as *box rows* and zero rows as
*zero rows*.

Solve: start from the unconstrained minimiser ``x0 = -H^-1 f`` with an empty
active set, then repeat

1. scan the rows that are not active, pick the most violated side (largest
   violation of the normalised row, lowest row index on ties, lower side
   before upper side); none -> optimal;
2. with ``n_p = sigma a_p`` (``sigma = +1`` lower side, ``-1`` upper side, the
   constraint being ``n_p^T x >= b_p = sigma * bound``) compute
   ``d = Jt n_p``, the primal direction ``z = J_2 d_2`` (rows ``q..n-1`` of
   ``Jt``) and the dual direction ``r = R^-1 d_1`` (``q`` = number of active
   constraints, ``R`` their ``q x q`` upper-triangular factor);
3. partial step ``t1 = min u_j / r_j`` over active inequalities with
   ``r_j > 0`` (equalities are never dropped); full step ``t2 = (b_p - n_p^T x) / ||d_2||^2``; infinite when
   ``n_p`` is linearly dependent on the active normals;
4. dependent ``n_p`` whose bound is implied by the active rows: skip the row
   (it only looks violated through rounding); both steps infinite: primal
   infeasible.  Otherwise step ``t = min(t1, t2)``
   (full step preferred on ties): ``x += t z`` (not when dependent),
   ``u -= t r``, ``u_p += t``; a full step adds ``p`` (Givens rotations of
   ``d`` and ``Jt``), a partial step drops the blocking constraint (shift of
   ``R``'s columns and Givens rotations restoring the triangle) and goes back
   to 2 with the same ``p``.

A warm start first adds the given rows that the method can take as full
steps (details in :func:`solve`).  When no violation
is left, ``x`` and the multipliers are recomputed once from the final active
set (equality-constrained QP through ``R`` and ``Jt``, see :func:`solve`),
followed by one step of iterative refinement of the KKT system, to remove the
rounding accumulated by the incremental updates; the scan is then repeated (a
violation found resumes the iteration).

Everything the C port needs is described in the docstrings of
:class:`QPWorkspace` and :func:`solve`; the helper functions of this module
(``_givens``, ``_rotate_rows``, ``_compute_d``, ``_add_constraint``, ...) map
one to one onto C functions.  No helper allocates memory during a solve: all
work arrays live in the workspace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from ..errors import DimensionError, QPError
from ..normalize import as_float_array, as_shaped_vector

__all__ = ["QPError", "QPStatus", "QPResult", "QPWorkspace", "solve", "ROW_GENERAL", "ROW_BOX", "ROW_ZERO",
           "LOWER", "UPPER", "EQUAL", "DEFAULT_TOL", "DEFAULT_DEP_TOL", "ACCEPT_TOL", "RATIO_TOL"]

#: Side code of a row active at its lower bound (its multiplier is <= 0).
LOWER = -1
#: Side code of a row active at its upper bound (its multiplier is >= 0).
UPPER = 1
#: Side code of an equality row (``lo == hi``; multiplier of either sign).
EQUAL = 0

#: Default primal feasibility tolerance of :func:`solve` (normalised rows, relative to max(1, |x|_inf, |bound|)).
DEFAULT_TOL = 1e-12
#: Default linear-dependence tolerance: ``||d_2|| <= DEFAULT_DEP_TOL * ||d||`` means dependent.
DEFAULT_DEP_TOL = 1e-10

# Relative threshold below which an entry of the dual direction r counts as zero
# in the ratio test (r_j > _R_TOL * max(1, max_j |r_j|)).
_R_TOL = 1e-14
#: The ratio test's relative zero of the dual direction (what :mod:`mpcgen.certify` mirrors).
RATIO_TOL = _R_TOL

# Relative tie tolerance of the choices (most violated row, blocking row, full or partial step):
# values within _TIE of each other are ties, broken by the lowest row index (the lower side
# first) or by the full step, so that exact-arithmetic ties (a rate bound and an amplitude bound
# meeting, symmetric problems) are broken the same way by this reference and the generated C,
# whatever the rounding of their different summation orders.
_TIE = 1e-9

#: Dual feasibility of the final active set of a hot start, relative to the largest multiplier
#: (:func:`_refine`); the generated C uses it in double and 1e-3 in float.
DUAL_TOL = 1e-10

#: Acceptance of a solved answer: no row violated by more than ACCEPT_TOL * max(1, |bound|) (in the
#: bound's own scale, not the iterate's), else :attr:`QPStatus.NUMERIC`; the generated C uses it in
#: double and 1e-2 in float.
ACCEPT_TOL = 1e-6

#: Row type of :attr:`QPWorkspace.kind`: a general row.
ROW_GENERAL = 0
#: A box row (one nonzero).
ROW_BOX = 1
#: A zero row.
ROW_ZERO = 2
_GENERAL, _BOX, _ZERO = ROW_GENERAL, ROW_BOX, ROW_ZERO


class QPStatus(IntEnum):
    """Exit status of :func:`solve` (the integer values are those of the C port).

    Attributes
    ----------
    SOLVED : 0
        ``x`` is the optimum: no row violated by more than the tolerance, all
        inequality multipliers have the right sign.
    MAX_ITER : 1
        Iteration cap reached; ``x`` is the best iterate, i.e. the *last*
        iterate of the dual method.  It is dual feasible (``H x + f + A^T y = 0``
        holds with the returned multipliers ``y``, all of the right sign) and
        satisfies the constraints in ``active`` with equality, but it is in
        general **primal infeasible**: ``max_violation`` reports by how much.
        Its objective is a lower bound of the optimal objective.
    INFEASIBLE : 2
        The constraints admit no solution: the most violated row is linearly
        dependent on the active rows and no multiplier can be decreased.
        ``x`` is the last iterate (as for ``MAX_ITER``).
    INVALID : 3
        The data of the call are unusable (NaN in ``f``, ``lo`` or ``hi``; Inf
        in ``f``; ``lo > hi``; ``lo = +inf`` or ``hi = -inf``).  Nothing is
        computed: ``x`` and ``multipliers`` are ``None``, ``objective`` and
        ``max_violation`` are NaN, ``message`` says which entry is at fault.
    NUMERIC : 4
        The method ended as solved, but its answer is not usable: ``x`` is not
        finite, or a row is violated by more than :data:`ACCEPT_TOL` relative
        to its own bound (``max(1, |bound|)``).  This happens when the data's
        scale is beyond what the arithmetic represents (``|x| ~ 1e300`` against a
        bound of 1, or ``|p| ~ 1e12`` against rate bounds of 0.1): the method's
        own tolerance is relative to ``|x|`` and passes such an answer.
        ``x`` is the last iterate; the controllers apply their fallback.
    """

    SOLVED = 0
    MAX_ITER = 1
    INFEASIBLE = 2
    INVALID = 3
    NUMERIC = 4


@dataclass
class QPResult:
    """Outcome of :func:`solve`.

    Attributes
    ----------
    x : numpy.ndarray or None
        Primal iterate, shape ``(n,)`` (see :class:`QPStatus` for its meaning
        per status); ``None`` when ``status`` is ``INVALID``.
    status : QPStatus
        Exit status.
    iterations : int
        Number of iterations: every addition of a constraint to the active set
        and every removal from it counts one (warm-start candidates included,
        see :func:`solve`).  Never larger than ``max_iter``.
    active : list of tuple of (int, int)
        Active set at exit as ``(row, side)`` pairs in the order the rows were
        added (removals keep the order of the rest).  ``side`` is
        :data:`LOWER` (-1), :data:`UPPER` (+1) or :data:`EQUAL` (0, a row with
        ``lo == hi``).  Can be passed back as ``active=`` of the next call.
    multipliers : numpy.ndarray or None
        Lagrange multipliers ``y``, shape ``(m,)``, in the sign convention
        ``H x + f + A^T y = 0``: ``y[i] <= 0`` when row ``i`` is active at its
        lower bound, ``y[i] >= 0`` at its upper bound, any sign for an
        equality row, 0 for inactive rows (the sign of ``y[i]`` is the side
        code).  With ``MAX_ITER`` or ``INFEASIBLE`` the row being added when
        the iteration stopped also carries its (partial) multiplier.
    objective : float
        ``1/2 x^T H x + f^T x`` at ``x`` (NaN when ``INVALID``).
    max_violation : float
        ``max_i max(lo_i - a_i^T x, a_i^T x - hi_i, 0)`` in the units of ``A``
        (not normalised); 0 when ``m == 0``, NaN when ``INVALID``.
    message : str
        Human-readable summary; for ``INVALID`` it names the argument and entry.
    """

    x: np.ndarray | None
    status: QPStatus
    iterations: int
    active: list = field(default_factory=list)
    multipliers: np.ndarray | None = None
    objective: float = math.nan
    max_violation: float = math.nan
    message: str = ""


# ----------------------------------------------------------------------------
# input normalisation (Python only)
# ----------------------------------------------------------------------------

# ----------------------------------------------------------------------------
# setup helpers (ported as plain loops)
# ----------------------------------------------------------------------------

def _cholesky_lower(H, L):
    """Write the lower Cholesky factor of ``H`` into ``L``; False if a pivot is <= 0.

    Column-by-column (left-looking) Cholesky::

        for j: L[j][j] = sqrt(H[j][j] - sum_{k<j} L[j][k]^2)
               for i > j: L[i][j] = (H[i][j] - sum_{k<j} L[i][k] L[j][k]) / L[j][j]
    """
    n = H.shape[0]
    L[:, :] = 0.0
    for j in range(n):
        s = H[j, j] - np.dot(L[j, :j], L[j, :j])
        if not s > 0.0:
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            L[i, j] = (H[i, j] - np.dot(L[i, :j], L[j, :j])) / L[j, j]
    return True


def _invert_lower(L, X):
    """Write ``L^-1`` (lower triangular) into ``X`` by forward substitution, row by row.

    ``X[i][j] = (delta_ij - sum_{i>k>=j} L[i][k] X[k][j]) / L[i][i]`` for ``j <= i``.
    """
    n = L.shape[0]
    X[:, :] = 0.0
    for i in range(n):
        for j in range(i + 1):
            s = 1.0 if i == j else 0.0
            s -= np.dot(L[i, j:i], X[j:i, j])
            X[i, j] = s / L[i, i]


# ----------------------------------------------------------------------------
# workspace
# ----------------------------------------------------------------------------

class QPWorkspace:
    """Constant data and preallocated work arrays of the QP solver.

    Parameters
    ----------
    H : array_like, shape (n, n)
        Hessian; symmetric within ``1e-12 * max|H|`` (it is symmetrised) and
        positive definite (smallest eigenvalue above ``n * eps *`` largest).
    A : array_like, shape (m, n), optional
        Constraint rows (``None`` or ``m = 0``: unconstrained).  Rows need not
        be independent; duplicated and zero rows are allowed.
    lo_default, hi_default : array_like, shape (m,), optional
        Bounds used by :func:`solve` when its ``lo`` / ``hi`` is ``None``;
        default ``-inf`` / ``+inf``.  Must not contain NaN, and
        ``lo_default <= hi_default``.
    dep_tol : float, optional
        Linear-dependence tolerance (keyword only), default
        :data:`DEFAULT_DEP_TOL`: a row is dependent on the active rows when
        ``||d_2|| <= dep_tol * ||d||`` with ``d = Jt n_p``.

    Raises
    ------
    DimensionError
        ``H`` not square, ``A`` without ``n`` columns, bounds not of length ``m``.
    QPError
        NaN/Inf in ``H`` or ``A``, ``H`` not symmetric or not positive
        definite (the message gives the smallest eigenvalue), NaN in the
        default bounds or ``lo_default > hi_default``.

    Notes
    -----
    Data layout (row-major ``double`` arrays of fixed size in the C port):

    ``H[n][n]``
        the (symmetrised) Hessian, used for the objective value and the
        final KKT refinement step.
    ``J0[n][n]``
        ``L^-1`` (lower triangular), i.e. the transpose of ``J = L^-T``.
    ``Jt[n][n]``
        working copy of ``J^T``, reset from ``J0`` at every solve.  Row ``k``
        of ``Jt`` is column ``k`` of quadprog's ``J``, so Givens rotations and
        the products ``d = Jt n`` and ``z = sum_k d_k Jt[k]`` run over
        contiguous memory.  Invariant: ``Jt^T Jt = H^-1`` and
        ``Jt N_act = [R; 0]``.
    ``R[n][n]``
        upper-triangular factor of the active normals, dense; only the
        leading ``q x q`` block is meaningful, column ``j`` belongs to the
        ``j``-th active constraint, the diagonal is kept positive.
    ``As[m][n]``, ``row_norm[m]``
        rows of ``A`` divided by their norm (a zero row stays zero), and the
        norms.  ``kind[m]`` is 0 (general), 1 (box: single nonzero in column
        ``box_col[i]`` with sign ``box_sign[i]``; then ``As[i] = box_sign *
        e_col`` and ``a_i^T x = box_sign * x[box_col]``, ``d = box_sign *
        sigma * Jt[:, box_col]``) or 2 (zero row).
    vectors of length ``n``
        ``x, x0, d, z, r, u, w, tmp`` and the active-set arrays ``act_row``,
        ``act_sigma`` (+1 lower side, -1 upper side), ``act_eq``; ``q`` is the
        number of active constraints (``q <= n`` always).
    vectors of length ``m``
        ``lo_s, hi_s`` (scaled bounds of the call), ``eq`` (``lo == hi``),
        ``act_pos`` (position in the active set or -1), ``ign`` (iteration
        count at which the row was found implied by the active rows, else -1).

    Memory of the C port: ``4 n^2`` doubles for ``H, J0, Jt, R`` plus
    ``m n`` for ``As`` (1.9 MB for n = 200, m = 400), and ``O(n + m)``
    vectors.  The setup helpers ``_cholesky_lower`` and ``_invert_lower`` are
    plain loops as well; the symmetry and eigenvalue checks are Python-only
    validation (a code generator runs the setup offline and emits ``J0``).

    A workspace is mutated by :func:`solve`: do not share one between threads.
    """

    def __init__(self, H, A=None, lo_default=None, hi_default=None, *, dep_tol=DEFAULT_DEP_TOL):
        H = as_float_array(H, "H", "a square matrix", QPError)
        if H.ndim != 2 or H.shape[0] != H.shape[1] or H.shape[0] == 0:
            raise DimensionError(f"H must be a non-empty square matrix, expected shape (n, n), got shape {H.shape}")
        n = H.shape[0]
        if not np.all(np.isfinite(H)):
            i, j = np.argwhere(~np.isfinite(H))[0]
            raise QPError(f"H must be finite, got H[{i}, {j}] = {H[i, j]}")
        scale = float(np.max(np.abs(H)))
        asym = float(np.max(np.abs(H - H.T)))
        if asym > 1e-12 * scale:
            raise QPError(f"H must be symmetric: expected max|H - H^T| <= 1e-12 * max|H| = {1e-12 * scale:.3e}, "
                          f"got {asym:.3e}")
        H = 0.5 * (H + H.T)
        eig = np.linalg.eigvalsh(H)
        lam_min, lam_max = float(eig[0]), float(eig[-1])
        floor = n * np.finfo(float).eps * max(lam_max, 0.0)
        if not lam_min > floor:
            raise QPError(f"H must be positive definite: expected smallest eigenvalue > {floor:.3e} "
                          f"(n * eps * largest), got smallest eigenvalue {lam_min:.6e} (largest {lam_max:.6e})")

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
            i, j = np.argwhere(~np.isfinite(A))[0]
            raise QPError(f"A must be finite, got A[{i}, {j}] = {A[i, j]}")
        m = A.shape[0]
        try:
            dep_tol = float(dep_tol)
        except (TypeError, ValueError):
            raise QPError(f"dep_tol must be a number in (0, 1), got {dep_tol!r}") from None
        if not 0.0 < dep_tol < 1.0:
            raise QPError(f"dep_tol must be a number in (0, 1), got {dep_tol!r}")

        lo_d = np.full(m, -np.inf) if lo_default is None else as_shaped_vector(lo_default, m, "lo_default", QPError)
        hi_d = np.full(m, np.inf) if hi_default is None else as_shaped_vector(hi_default, m, "hi_default", QPError)
        for name, vec in (("lo_default", lo_d), ("hi_default", hi_d)):
            if np.any(np.isnan(vec)):
                raise QPError(f"{name} must not contain NaN, got NaN at index {int(np.argmax(np.isnan(vec)))}")
        bad = np.nonzero(lo_d > hi_d)[0]
        if bad.size:
            i = int(bad[0])
            raise QPError(f"lo_default must be <= hi_default, got lo_default[{i}] = {lo_d[i]} > "
                          f"hi_default[{i}] = {hi_d[i]}")

        self.n = n
        self.m = m
        self.dep_tol = dep_tol
        self.H = H
        self.A = A.copy()
        self.lo_default = lo_d
        self.hi_default = hi_d
        #: default iteration cap of :func:`solve`
        self.max_iter_default = 10 * (n + m) + 50

        # factorisation
        self.L = np.zeros((n, n))
        if not _cholesky_lower(H, self.L):  # pragma: no cover - excluded by the eigenvalue test
            raise QPError(f"H must be positive definite: Cholesky failed (smallest eigenvalue {lam_min:.6e})")
        self.J0 = np.zeros((n, n))
        _invert_lower(self.L, self.J0)

        # rows: normalisation and box detection
        self.As = np.zeros((m, n))
        self.row_norm = np.ones(m)
        self.kind = np.zeros(m, dtype=np.int64)
        self.box_col = np.full(m, -1, dtype=np.int64)
        self.box_sign = np.zeros(m)
        for i in range(m):
            nz = np.nonzero(A[i])[0]
            if nz.size == 0:
                self.kind[i] = _ZERO
                continue
            nrm = math.sqrt(float(np.dot(A[i], A[i])))
            if nz.size == 1:
                j = int(nz[0])
                nrm = abs(float(A[i, j]))
                self.kind[i] = _BOX
                self.box_col[i] = j
                self.box_sign[i] = 1.0 if A[i, j] > 0 else -1.0
                self.As[i, j] = self.box_sign[i]
            else:
                self.As[i] = A[i] / nrm
            self.row_norm[i] = nrm

        # work arrays of a solve
        self.Jt = np.zeros((n, n))
        self.R = np.zeros((n, n))
        self.x = np.zeros(n)
        self.x0 = np.zeros(n)
        self.d = np.zeros(n)
        self.z = np.zeros(n)
        self.r = np.zeros(n)
        self.u = np.zeros(n)
        self.w = np.zeros(n)
        self.tmp = np.zeros(n)
        self.act_row = np.full(n, -1, dtype=np.int64)
        self.act_sigma = np.zeros(n, dtype=np.int64)
        self.act_eq = np.zeros(n, dtype=bool)
        self.q = 0
        self.lo_s = np.zeros(m)
        self.hi_s = np.zeros(m)
        self.eq = np.zeros(m, dtype=bool)
        self.act_pos = np.full(m, -1, dtype=np.int64)
        self.ign = np.full(m, -1, dtype=np.int64)
        #: whether Jt, R and the active set hold the factors of a previous solve (hot start)
        self.kept = False

    def forget(self):
        """Make the next ``keep=True`` solve a cold start (``NAME_qp_forget`` in C)."""
        self.kept = False

    def __repr__(self):
        nbox = int(np.sum(self.kind == _BOX))
        return f"QPWorkspace(n={self.n}, m={self.m}, box_rows={nbox})"

    def solve(self, f, lo=None, hi=None, active=None, max_iter=None, tol=DEFAULT_TOL, *, keep=False, x0=None):
        """Solve with this workspace; same as :func:`solve` ``(self, f, lo, hi, ...)``."""
        return solve(self, f, lo, hi, active=active, max_iter=max_iter, tol=tol, keep=keep, x0=x0)


# ----------------------------------------------------------------------------
# iteration helpers (each maps to one C function)
# ----------------------------------------------------------------------------

def _givens(a, b):
    """Rotation ``(c, s, h)`` with ``[c s; -s c] [a; b] = [h; 0]``, ``h = sqrt(a^2 + b^2) >= 0``.

    ``sqrt(a*a + b*b)`` rather than ``hypot``, as in the C port (which may use
    ``<math.h>``'s sqrt only); ``a`` and ``b`` are entries of ``d = Jt n_p``
    or of ``R``, which depend on the constant data only, so they cannot overflow.
    """
    h = math.sqrt(a * a + b * b)
    if h == 0.0:
        return 1.0, 0.0, 0.0
    return a / h, b / h, h


def _rotate_rows(M, i, k, c, s, start, stop, tmp):
    """Rows ``i`` and ``k`` of ``M`` over columns ``start..stop-1``: ``(Mi, Mk) <- (c Mi + s Mk, -s Mi + c Mk)``.

    ``tmp`` is a scratch vector of length >= ``stop - start`` (in C the loop
    over the columns needs two scalars instead).
    """
    if stop <= start:
        return
    t = tmp[:stop - start]
    t[:] = M[i, start:stop]
    M[i, start:stop] *= c
    M[i, start:stop] += s * M[k, start:stop]
    M[k, start:stop] *= c
    M[k, start:stop] -= s * t


def _row_value(ws, i, x):
    """``As[i]^T x`` (normalised row), one read for a box row."""
    if ws.kind[i] == _BOX:
        return ws.box_sign[i] * x[ws.box_col[i]]
    if ws.kind[i] == _ZERO:
        return 0.0
    return float(np.dot(ws.As[i], x))


def _side_bound(ws, i, sigma):
    """Scaled bound of row ``i`` on side ``sigma`` (+1 lower, -1 upper)."""
    return ws.lo_s[i] if sigma > 0 else ws.hi_s[i]


def _compute_d(ws, i, sigma):
    """``d = Jt n_p`` with ``n_p = sigma * As[i]``; returns ``||d||^2``."""
    d = ws.d
    if ws.kind[i] == _BOX:
        # C: for k: d[k] = sgn * Jt[k][col]
        np.multiply(ws.Jt[:, ws.box_col[i]], sigma * ws.box_sign[i], out=d)
    else:
        # C: for k: d[k] = sigma * dot(Jt[k], As[i])
        np.dot(ws.Jt, ws.As[i], out=d)
        if sigma < 0:
            np.negative(d, out=d)
    return float(np.dot(d, d))


def _compute_z(ws):
    """Primal direction ``z = sum_{k=q}^{n-1} d[k] Jt[k]`` (``J_2 d_2``)."""
    q = ws.q
    z = ws.z
    z[:] = 0.0
    for k in range(q, ws.n):
        if ws.d[k] != 0.0:
            z += ws.d[k] * ws.Jt[k]     # axpy


def _compute_r(ws):
    """Dual direction: solve ``R[:q,:q] r = d[:q]`` by back substitution."""
    q = ws.q
    R, r, d = ws.R, ws.r, ws.d
    for i in range(q - 1, -1, -1):
        s = d[i] - np.dot(R[i, i + 1:q], r[i + 1:q])
        r[i] = s / R[i, i]


def _blocking(ws):
    """Partial-step ratio test: ``(k, t1)`` with ``t1 = u_k / r_k`` minimal, ``k = -1`` and ``t1 = inf`` if none.

    Only active inequalities with ``r_j > _R_TOL * max(1, max|r|)`` take part;
    ratios within ``_TIE`` (relative) of the smallest so far are ties and go
    to the lowest row index.
    """
    q = ws.q
    rmax = 1.0
    for j in range(q):
        if abs(ws.r[j]) > rmax:
            rmax = abs(ws.r[j])
    thresh = _R_TOL * rmax
    k = -1
    t1 = math.inf
    for j in range(q):
        if ws.act_eq[j] or not ws.r[j] > thresh:
            continue
        ratio = ws.u[j] / ws.r[j]
        if k < 0 or ratio < t1 - _TIE * abs(t1) or (ratio <= t1 + _TIE * abs(t1) and ws.act_row[j] < ws.act_row[k]):
            t1 = ratio
            k = j
    return k, t1


def _add_constraint(ws, row, sigma, uval):
    """Append row ``row`` (side ``sigma``, multiplier ``uval``) using ``d = Jt n_p``.

    Givens rotations for ``j = n-1, n-2, ..., q+1`` (skipped when ``d[j] == 0``)
    zero ``d[j]`` into ``d[j-1]`` and rotate rows ``j-1, j`` of ``Jt``; then
    ``R[0..q][q] = d[0..q]`` (sign of row ``q`` of ``Jt`` flipped if needed so
    that ``R[q][q] > 0``).
    """
    q, n = ws.q, ws.n
    d, Jt, R = ws.d, ws.Jt, ws.R
    for j in range(n - 1, q, -1):
        if d[j] == 0.0:
            continue
        c, s, h = _givens(d[j - 1], d[j])
        d[j - 1] = h
        d[j] = 0.0
        _rotate_rows(Jt, j - 1, j, c, s, 0, n, ws.tmp)
    if d[q] < 0.0:
        d[q] = -d[q]
        np.negative(Jt[q], out=Jt[q])
    for i in range(q + 1):
        R[i, q] = d[i]
    ws.act_row[q] = row
    ws.act_sigma[q] = sigma
    ws.act_eq[q] = ws.eq[row]
    ws.u[q] = uval
    ws.act_pos[row] = q
    ws.q = q + 1


def _drop_constraint(ws, k):
    """Remove the ``k``-th active constraint.

    Columns ``k+1..q-1`` of ``R`` move one place left (rows ``0..j+1``), which
    leaves subdiagonal entries ``R[j+1][j]``; for ``j = k, k+1, ..., q-2`` a
    Givens rotation of rows ``j, j+1`` (columns ``j..q-2`` of ``R``, all
    columns of ``Jt``) zeroes ``R[j+1][j]`` into ``R[j][j]``.  The active-set
    arrays shift left likewise.
    """
    q, n = ws.q, ws.n
    R, Jt = ws.R, ws.Jt
    ws.act_pos[ws.act_row[k]] = -1
    for j in range(k, q - 1):
        R[:j + 2, j] = R[:j + 2, j + 1]
    R[:q, q - 1] = 0.0
    for j in range(k, q - 1):
        a, b = R[j, j], R[j + 1, j]
        if b != 0.0:
            c, s, h = _givens(a, b)
            R[j, j] = h
            R[j + 1, j] = 0.0
            _rotate_rows(R, j, j + 1, c, s, j + 1, q - 1, ws.tmp)
            _rotate_rows(Jt, j, j + 1, c, s, 0, n, ws.tmp)
        elif a < 0.0:
            R[j, j:q - 1] = -R[j, j:q - 1]
            np.negative(Jt[j], out=Jt[j])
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


def _eqp_multipliers(ws):
    """Multipliers of the equality-constrained QP on the active set (into ``u``; ``w`` kept).

    ``R^T w = b_act - N_act^T x0`` (forward substitution), ``R u = w`` (back
    substitution).  Entry ``j`` of the right-hand side is
    ``sigma_j * (bound_j - As[row_j]^T x0)``.
    """
    q = ws.q
    R, w, u = ws.R, ws.w, ws.u
    for i in range(q):
        row, sg = ws.act_row[i], ws.act_sigma[i]
        v = sg * (_side_bound(ws, row, sg) - _row_value(ws, row, ws.x0))
        w[i] = (v - np.dot(R[:i, i], w[:i])) / R[i, i]
    for i in range(q - 1, -1, -1):
        u[i] = (w[i] - np.dot(R[i, i + 1:q], u[i + 1:q])) / R[i, i]


def _eqp_primal(ws):
    """``x = x0 + sum_{j<q} w[j] Jt[j]`` (after :func:`_eqp_multipliers`)."""
    ws.x[:] = ws.x0
    for j in range(ws.q):
        ws.x += ws.w[j] * ws.Jt[j]      # axpy


def _clip_multipliers(ws):
    """Set negative multipliers of active inequalities to 0 (rounding safeguard)."""
    for j in range(ws.q):
        if not ws.act_eq[j] and ws.u[j] < 0.0:
            ws.u[j] = 0.0


def _kkt_correction(ws, f):
    """One step of iterative refinement of the KKT system of the active set.

    Residuals ``g = -(H x + f - N u)`` (stationarity; ``N`` = active normals
    ``sigma_j As_j``; ``f = None`` means ``f = -H x0``: the caller gave
    ``x0``, and ``g = -H (x - x0) + N u``) and ``e_j = b_j - N_j^T x``; with ``s = Jt g`` the
    correction solves ``[H -N; N^T 0] [dx; du] = [g; e]``:
    ``v_1 = R^-T e``, ``v_2 = s_2``, ``du = R^-1 (v_1 - s_1)``,
    ``dx = sum_k v_k Jt[k]``.  Uses ``z`` (for ``g`` and then ``dx``), ``d``
    (``s``), ``r`` (``v_1``) and ``w`` as scratch.
    """
    n, q = ws.n, ws.q
    g, sv, v1 = ws.z, ws.d, ws.r
    # g = -(H x + f) + sum_j u_j sigma_j As_j; with a caller's x0 (f = -H x0): g = -H (x - x0) + ...
    if f is None:
        np.subtract(ws.x, ws.x0, out=ws.tmp)
        for i in range(n):
            g[i] = -np.dot(ws.H[i], ws.tmp)
    else:
        for i in range(n):
            g[i] = -(np.dot(ws.H[i], ws.x) + f[i])
    for j in range(q):
        row, sg = ws.act_row[j], ws.act_sigma[j]
        coef = ws.u[j] * sg
        if ws.kind[row] == _BOX:
            g[ws.box_col[row]] += coef * ws.box_sign[row]
        else:
            g += coef * ws.As[row]              # axpy
    np.dot(ws.Jt, g, out=sv)                    # s = Jt g
    # v_1 = R^-T e (forward substitution), e_j = sigma_j (bound_j - As_j^T x)
    for i in range(q):
        row, sg = ws.act_row[i], ws.act_sigma[i]
        e = sg * (_side_bound(ws, row, sg) - _row_value(ws, row, ws.x))
        v1[i] = (e - np.dot(ws.R[:i, i], v1[:i])) / ws.R[i, i]
    # du = R^-1 (v_1 - s_1) (back substitution, into w)
    for i in range(q - 1, -1, -1):
        ws.w[i] = (v1[i] - sv[i] - np.dot(ws.R[i, i + 1:q], ws.w[i + 1:q])) / ws.R[i, i]
    for i in range(q):
        ws.u[i] += ws.w[i]
    # dx = sum_{k<q} v1_k Jt[k] + sum_{k>=q} s_k Jt[k]
    for k in range(q):
        ws.x += v1[k] * ws.Jt[k]                # axpy
    for k in range(q, n):
        ws.x += sv[k] * ws.Jt[k]                # axpy


def _most_negative_multiplier(ws, threshold):
    """Position of the most negative inequality multiplier below ``threshold`` (lowest on ties), or -1."""
    k = -1
    umin = threshold
    for j in range(ws.q):
        if not ws.act_eq[j] and ws.u[j] < umin:
            umin = ws.u[j]
            k = j
    return k


def _refine(ws, f):
    """Recompute ``u`` and ``x`` from the active set, then one KKT refinement step.

    Returns
    -------
    bool
        Whether the recomputed multipliers are dual feasible: none of an
        inequality is below ``-DUAL_TOL * max(1, max_j |u_j|)``, neither
        after the equality-constrained solve nor after the refinement step
        (before the clipping; same scale).  The
        incremental updates keep every multiplier >= 0 in exact arithmetic,
        but after degenerate steps on a hot-started set the final
        equality-constrained solve can show a row with a genuinely negative
        multiplier (a soft output row at -0.46 beside slack multipliers of
        1e8 was seen), or the refinement step on a nearly dependent set can
        move one far below 0 (-4.6e3 from +7.1e3 was seen); :func:`solve`
        then starts again cold instead of reporting a point that is not the
        optimum.
    """
    _eqp_multipliers(ws)
    scale = max([1.0] + [abs(float(ws.u[j])) for j in range(ws.q)])
    dual_ok = _most_negative_multiplier(ws, -DUAL_TOL * scale) < 0
    _eqp_primal(ws)
    _kkt_correction(ws, f)
    # the multipliers reported are the corrected ones: on a nearly dependent active set the
    # correction can move one far below 0, and clipping it would leave x off the optimum
    dual_ok = dual_ok and _most_negative_multiplier(ws, -DUAL_TOL * scale) < 0
    _clip_multipliers(ws)
    return dual_ok


def _most_violated(ws, tol, it):
    """``(p, sigma)`` of the most violated side of a non-active row, ``(-1, 0)`` if none.

    With ``v = As[i]^T x`` and ``s = max(1, max_k |x_k|)`` (computed once per
    scan), the lower side is violated when ``lo_s - v > tol * max(s, |lo_s|)``
    and the upper side when ``v - hi_s > tol * max(s, |hi_s|)``.  The largest
    violation ``lo_s - v`` (resp. ``v - hi_s``) wins; a later row replaces the
    best so far only when its violation is larger by the relative tie
    tolerance ``_TIE``, so near-ties keep the lowest row index and the lower side.  Active rows,
    zero rows and rows marked implied since the last change of the active set
    (``ign[i] == it``) are skipped.
    """
    xs = _xscale(ws)
    best = 0.0
    p, sg = -1, 0
    for i in range(ws.m):
        if ws.act_pos[i] >= 0 or ws.kind[i] == _ZERO or ws.ign[i] == it:
            continue
        v = _row_value(ws, i, ws.x)
        lo, hi = ws.lo_s[i], ws.hi_s[i]
        if lo > -math.inf:
            viol = lo - v
            if viol > tol * max(xs, abs(lo)) and viol > best * (1.0 + _TIE):
                best, p, sg = viol, i, 1
        if hi < math.inf:
            viol = v - hi
            if viol > tol * max(xs, abs(hi)) and viol > best * (1.0 + _TIE):
                best, p, sg = viol, i, -1
    return p, sg


def _reset(ws, f, x0=None):
    """Empty active set, ``Jt = J0``, ``x = x0 = -H^-1 f = -J0^T (J0 f)`` (or the caller's ``x0``)."""
    _empty_active_set(ws)
    _set_x0(ws, f, x0)
    ws.x[:] = ws.x0


def _set_x0(ws, f, x0=None):
    """The unconstrained minimiser into ``ws.x0``: ``-J0^T (J0 f)``, or a copy of the caller's ``x0``.

    A parametric caller (``f = F p + f0``) precomputes ``K = H^-1 F`` and
    ``k0 = H^-1 f0`` offline and passes ``x0 = -(K p + k0)``, which is what the
    generated C does.
    """
    if x0 is not None:
        ws.x0[:] = x0
        return
    n = ws.n
    # w = L^-1 f (J0 lower triangular), x0 = -L^-T w
    for i in range(n):
        ws.w[i] = np.dot(ws.J0[i, :i + 1], f[:i + 1])
    ws.x0[:] = 0.0
    for i in range(n):
        ws.x0[:i + 1] -= ws.w[i] * ws.J0[i, :i + 1]   # axpy with row i of J0


def _hot_start(ws, max_iter):
    """Start from the active set and factorisation the workspace kept from its last solve; returns the iterations.

    The factors ``Jt`` and ``R`` depend on the active rows only, not on
    ``f`` or the bounds, so they stay valid from one call to the next.  With
    the new ``x0`` and bounds:

    1. rows whose kept side now has an infinite bound are dropped (in
       active-set order), and ``act_eq`` follows this call's ``lo == hi``;
    2. the equality-constrained QP on the kept rows is solved
       (:func:`_eqp_multipliers`); while an inequality multiplier is
       negative, the most negative one (lowest position on ties) is dropped
       and the multipliers are recomputed;
    3. ``x = x0 + sum_j w_j Jt[j]`` (:func:`_eqp_primal`).

    The result is an S-pair (``x`` optimal on the active rows held as
    equalities, multipliers of the right sign), so the main iteration
    continues from it and the optimum is that of a cold start.  Every drop is
    one iteration; when the cap is reached during the hot start the active
    set is emptied (``x = x0``) and the main loop reports ``MAX_ITER`` at its
    first addition.
    """
    it = 0
    ws.ign[:] = -1
    j = 0
    while j < ws.q:
        row, sg = int(ws.act_row[j]), int(ws.act_sigma[j])
        ws.act_eq[j] = ws.eq[row]
        if not ws.eq[row] and not math.isfinite(_side_bound(ws, row, sg)):
            if it >= max_iter:
                _empty_active_set(ws)
                return it
            _drop_constraint(ws, j)
            it += 1
            continue
        j += 1
    while ws.q > 0:
        _eqp_multipliers(ws)
        k = _most_negative_multiplier(ws, 0.0)
        if k < 0:
            break
        if it >= max_iter:
            _empty_active_set(ws)
            return it
        _drop_constraint(ws, k)
        it += 1
    if ws.q > 0:
        _eqp_primal(ws)
    else:
        ws.u[:] = 0.0
        ws.x[:] = ws.x0
    return it


def _xscale(ws):
    """``max(1, max_k |x_k|)``, the scale of the violation test."""
    xs = 1.0
    for k in range(ws.n):
        if abs(ws.x[k]) > xs:
            xs = abs(ws.x[k])
    return xs


def _warm_start(ws, active, max_iter, tol):
    """Add the warm-start candidates that the dual method can take as full steps; returns the iterations.

    The candidates are visited once, in order, from the current S-pair
    (``x = x0``, empty set).  A candidate ``(row, side)`` is skipped at no
    cost when it is malformed (not a pair of integers, row out of range, zero
    row, row already active, side not LOWER/UPPER for an inequality row, or
    the bound of that side infinite), when it is not violated at ``x`` (scan
    test), when it is linearly dependent on the active rows, or when the full
    step ``t2`` exceeds the ratio-test step ``t1`` (the step would make an
    active multiplier negative).  Otherwise the full Goldfarb-Idnani step is
    taken and the row added: one iteration.  The result is again an S-pair
    (``x`` optimal for the active rows held as equalities, multipliers of the
    right sign), so the main iteration continues from it; stops when the cap
    is reached.
    """
    it = 0
    for item in active:
        if it >= max_iter:
            break
        try:
            row, side = item
            row = int(row)
            side = int(side)
        except (TypeError, ValueError):
            continue
        if row < 0 or row >= ws.m or ws.kind[row] == _ZERO or ws.act_pos[row] >= 0:
            continue
        if ws.eq[row]:
            sigma = 0
        elif side == LOWER and ws.lo_s[row] > -math.inf:
            sigma = 1
        elif side == UPPER and ws.hi_s[row] < math.inf:
            sigma = -1
        else:
            continue
        v = _row_value(ws, row, ws.x)
        if sigma == 0:                   # equality row: the side is the violated one
            sigma = 1 if v < ws.lo_s[row] else -1
        bnd = _side_bound(ws, row, sigma)
        slack = sigma * (bnd - v)
        if not slack > tol * max(_xscale(ws), abs(bnd)):
            continue
        dn2 = _compute_d(ws, row, sigma)
        q = ws.q
        ztn = float(np.dot(ws.d[q:], ws.d[q:]))
        if ztn <= ws.dep_tol * ws.dep_tol * dn2:
            continue
        _compute_r(ws)
        k, t1 = _blocking(ws)
        t2 = slack / ztn
        if k >= 0 and t1 + _TIE * abs(t1) < t2:
            continue
        _compute_z(ws)
        ws.x += t2 * ws.z                 # axpy
        for j in range(q):
            ws.u[j] -= t2 * ws.r[j]
        _clip_multipliers(ws)
        _add_constraint(ws, row, sigma, t2)
        it += 1
    return it


def _empty_active_set(ws):
    """Forget the active set: ``Jt = J0``, ``q = 0``, ``u = 0``, ``x = x0``."""
    ws.Jt[:, :] = ws.J0
    ws.R[:, :] = 0.0
    ws.q = 0
    ws.u[:] = 0.0
    ws.act_row[:] = -1
    ws.act_sigma[:] = 0
    ws.act_eq[:] = False
    ws.act_pos[:] = -1
    ws.ign[:] = -1
    ws.x[:] = ws.x0


def _invalid(message):
    return QPResult(x=None, status=QPStatus.INVALID, iterations=0, active=[], multipliers=None,
                    objective=math.nan, max_violation=math.nan, message=message)


def _check_data(f, lo, hi):
    """Message naming the first bad entry of the call's data, or ``None``."""
    bad = np.nonzero(~np.isfinite(f))[0]
    if bad.size:
        i = int(bad[0])
        return f"f must be finite, got f[{i}] = {f[i]}"
    for name, vec in (("lo", lo), ("hi", hi)):
        bad = np.nonzero(np.isnan(vec))[0]
        if bad.size:
            i = int(bad[0])
            return f"{name} must not contain NaN, got {name}[{i}] = nan"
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


def _unacceptable(x, ax, lo, hi):
    """Why a solved answer is not usable (:attr:`QPStatus.NUMERIC`), or ``None`` when it is."""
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


def _result(ws, f, lo, hi, status, it, pending, pending_sigma, pending_u, message):
    m = ws.m
    x = ws.x.copy()
    y = np.zeros(m)
    active = []
    for j in range(ws.q):
        row, sg = int(ws.act_row[j]), int(ws.act_sigma[j])
        y[row] = -sg * ws.u[j] / ws.row_norm[row]
        active.append((row, EQUAL if ws.act_eq[j] else (LOWER if sg > 0 else UPPER)))
    if pending >= 0 and pending_u != 0.0:
        y[pending] = -pending_sigma * pending_u / ws.row_norm[pending]
    with np.errstate(all="ignore"):      # an overflowed answer is reported by its status, not a warning
        obj = float(0.5 * x @ (ws.H @ x) + f @ x)
        if m:
            ax = ws.A @ x
            viol = np.maximum(np.maximum(lo - ax, ax - hi), 0.0)
            max_viol = float(np.max(viol))
        else:
            max_viol = 0.0
    if status == QPStatus.SOLVED:
        bad = _unacceptable(x, ax if m else None, lo, hi)
        if bad is not None:
            status, message = QPStatus.NUMERIC, bad
    return QPResult(x=x, status=status, iterations=it, active=active, multipliers=y,
                    objective=obj, max_violation=max_viol, message=message)


def solve(ws, f, lo=None, hi=None, active=None, max_iter=None, tol=DEFAULT_TOL, *, keep=False, x0=None):
    """Solve ``min 1/2 x^T H x + f^T x  s.t.  lo <= A x <= hi`` by the Goldfarb-Idnani dual method.

    Parameters
    ----------
    ws : QPWorkspace
        Workspace holding ``H``, ``A`` and their factors; its work arrays are
        overwritten.
    f : array_like, shape (n,)
        Linear term.
    lo, hi : array_like, shape (m,), optional
        Row bounds (``-inf`` / ``+inf`` allowed, ``lo[i] == hi[i]`` makes row
        ``i`` an equality for this call).  ``None`` uses the workspace
        defaults.
    active : sequence of (int, int), optional
        Warm start: ``(row, side)`` pairs, e.g. ``QPResult.active`` of the
        previous sample (possibly shifted by the caller).  ``side`` is
        :data:`LOWER`, :data:`UPPER` or :data:`EQUAL`; it is ignored for rows
        with ``lo == hi`` in this call.  The optimum is the same as with a
        cold start (see Notes for the procedure and its cost).
    max_iter : int, optional
        Iteration cap (>= 0); default ``ws.max_iter_default = 10 (n + m) +
        50``.  (A 200-variable, 400-row MPC problem with tight rate bounds
        takes about 1850 iterations, as many as quadprog.)
    tol : float, optional
        Primal feasibility tolerance, default ``1e-12``, on the *normalised*
        rows (``As = A / |a_i|``, ``lo_s = lo / |a_i|``, ``hi_s = hi / |a_i|``):
        the lower side of row ``i`` is violated when
        ``lo_s - As_i^T x > tol * max(1, |x|_inf, |lo_s|)``, the upper side
        when ``As_i^T x - hi_s > tol * max(1, |x|_inf, |hi_s|)``.
    keep : bool, optional
        Hot start (keyword only): start from the active set and the factors
        ``Jt``, ``R`` that the workspace kept from its previous solve (any
        status but ``INVALID``), see :func:`_hot_start`.  Without a previous
        solve it is a cold start.  This is the closed-loop mode of the
        generated C (``NAME_qp_forget`` makes the next solve cold).
    x0 : array_like, shape (n,), optional
        The unconstrained minimiser ``-H^-1 f`` when the caller has it
        (keyword only; a parametric QP computes it as ``-(K p + k0)`` with
        ``K = H^-1 F`` precomputed); it must be consistent with ``f``, which
        is then used for the objective value only.

    Returns
    -------
    QPResult
        See :class:`QPResult` and :class:`QPStatus`.  ``INVALID`` returns
        ``x = None`` and ``multipliers = None`` (nothing is computed).

    Raises
    ------
    DimensionError
        ``f``, ``lo`` or ``hi`` of the wrong shape (a programming error).
    QPError
        ``ws`` not a workspace, ``max_iter`` not an integer >= 0, ``tol`` not a
        finite number >= 0, ``keep`` together with ``active``.  Bad *values*
        (NaN, ``lo > hi``) never raise: they give ``INVALID``.

    Notes
    -----
    **Iterations** (the C port must reproduce the counts exactly): every
    addition of a row to the active set and every removal is one iteration,
    nothing else is counted.  In the main loop a full step adds the violated
    row (1 iteration); a partial step removes the blocking row (1 iteration)
    and the same violated row is tried again.  The cap is tested before each
    addition or removal, so ``iterations <= max_iter``; with ``max_iter = 0``
    the result is the unconstrained minimiser (``SOLVED`` if it is feasible,
    else ``MAX_ITER``).

    **Warm start** (before the main loop).  The candidates are visited once,
    in order, starting from ``x0`` and the empty set.  Each one that is
    violated at the current ``x`` (scan test), linearly independent of the
    active rows (test below) and whose full step does not exceed the ratio
    test (``t2 <= t1``: no active multiplier would become negative) is added
    by a full Goldfarb-Idnani step, 1 iteration.  Skipped at no cost are
    those that fail these tests and malformed entries (not a pair of
    integers, row out of range, zero row, row given twice, side not
    LOWER/UPPER for an inequality row or with an infinite bound).  Every
    intermediate point is a regular iterate of the dual method, so the main
    loop continues from it and the optimum is the same as from a cold start;
    the cap applies to the warm-start additions as to any others.

    **Tolerance tests** (``q`` active rows, ``d = Jt n_p``):

    * violation: see ``tol``; active rows, zero rows and rows marked
      *implied* (below) are not scanned; largest violation first, lowest row
      index and lower side first on ties;
    * linear dependence of ``n_p`` on the active normals:
      ``sum_{k>=q} d_k^2 <= dep_tol^2 * sum_k d_k^2`` (``dep_tol =
      ws.dep_tol``, default ``1e-10``); then ``z`` is not formed and
      ``t2 = inf``;
    * implied row: when dependent, ``n_p = N_act r`` and the active rows force
      ``n_p^T x = sum_j r_j b_j``; if ``gap = b_p - sum_j r_j b_j <= tol *
      (max(1, |b_p|) + sum_j |r_j b_j|)`` the row is satisfied in exact
      arithmetic and only looks violated through rounding (a duplicate, a
      redundant row): it is marked and skipped until the active set changes
      (any multiplier it received is folded into the active ones,
      ``u += u_p r``), no iteration is counted;
    * otherwise dependent with no blocking row: ``INFEASIBLE``;
    * ratio test: active inequality rows with
      ``r_j > 1e-14 * max(1, max_j |r_j|)``; ``t1 = min u_j / r_j``, ratios
      within ``1e-9`` relative are ties, to the lowest row index; equality
      rows are never dropped;
    * full step when ``t2 <= t1 (1 + 1e-9)``, ``t2 = max(b_p - n_p^T x, 0) / sum_{k>=q} d_k^2``;
    * after each dual update ``u -= t r`` inequality multipliers below 0 are
      set to 0;
    * a zero row of ``A`` is infeasible when ``lo > tol * max(1, |lo|)`` or
      ``hi < -tol * max(1, |hi|)`` (``INFEASIBLE`` with 0 iterations), and is
      otherwise ignored.

    **Refinement**: when the scan finds no violation after an addition or
    removal (or after a warm or hot start), ``w`` solves ``R^T w = b_act - N_act^T
    x0`` (entry ``j`` is ``sigma_j (bound_j - As_j^T x0)``), ``x = x0 +
    sum_j w_j Jt[j]`` and ``R u = w``; then one step of iterative refinement
    of the KKT system of the active set corrects ``x`` and ``u`` from the
    residuals ``-(H x + f - N u)`` and ``b_act - N_act^T x`` (see
    ``_kkt_correction``), and inequality multipliers below 0 are set to 0.
    The scan is repeated and a violation found then resumes the iteration.
    Refinement is not counted as an iteration.
    """
    if not isinstance(ws, QPWorkspace):
        raise QPError(f"ws must be a QPWorkspace, got {type(ws).__name__}")
    n, m = ws.n, ws.m
    f = as_shaped_vector(f, n, "f", QPError)
    lo = ws.lo_default.copy() if lo is None else as_shaped_vector(lo, m, "lo", QPError)
    hi = ws.hi_default.copy() if hi is None else as_shaped_vector(hi, m, "hi", QPError)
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
    if keep and active is not None:
        raise QPError("keep=True (hot start from the kept factorisation) and active= (warm-start list) "
                      "exclude each other")

    message = _check_data(f, lo, hi)
    if message is not None:
        return _invalid(message)

    # scaled bounds of this call
    for i in range(m):
        ws.lo_s[i] = lo[i] / ws.row_norm[i]
        ws.hi_s[i] = hi[i] / ws.row_norm[i]
        ws.eq[i] = lo[i] == hi[i]

    if x0 is not None:
        x0 = as_shaped_vector(x0, n, "x0", QPError)
        if not np.all(np.isfinite(x0)):
            return _invalid(f"x0 must be finite, got x0[{int(np.argmax(~np.isfinite(x0)))}] = "
                            f"{x0[int(np.argmax(~np.isfinite(x0)))]}")

    for i in range(m):
        if ws.kind[i] == _ZERO:
            if lo[i] > tol * max(1.0, abs(lo[i])) or hi[i] < -tol * max(1.0, abs(hi[i])):
                _reset(ws, f, x0)
                ws.kept = True
                return _result(ws, f, lo, hi, QPStatus.INFEASIBLE, 0, -1, 0, 0.0,
                               f"row {i} of A is zero but its bounds [{lo[i]}, {hi[i]}] exclude 0")

    it = 0
    hot = keep and ws.kept
    if hot:
        _set_x0(ws, f, x0)
        it = _hot_start(ws, max_iter)
    else:
        _reset(ws, f, x0)
        if active is not None:
            it = _warm_start(ws, active, max_iter, tol)
    ws.kept = True

    # a warm- or hot-started set gets the final refinement too (the kept factors carry the rounding
    # of earlier samples' updates; without it C and this reference drift apart by ~1e-11)
    dirty = ws.q > 0
    restarted = not hot
    while True:
        p, sigma = _most_violated(ws, tol, it)
        if p < 0:
            if dirty:
                dual_ok = _refine(ws, None if x0 is not None else f)
                dirty = False
                if not dual_ok and not restarted:    # a hot start gone wrong: once more, cold
                    restarted = True
                    _empty_active_set(ws)
                continue
            return _result(ws, f, lo, hi, QPStatus.SOLVED, it, -1, 0, 0.0, "solved")
        up = 0.0
        while True:
            dn2 = _compute_d(ws, p, sigma)
            q = ws.q
            ztn = float(np.dot(ws.d[q:], ws.d[q:]))
            dependent = ztn <= ws.dep_tol * ws.dep_tol * dn2
            _compute_r(ws)
            k, t1 = _blocking(ws)
            if dependent:
                # n_p = N_act r: the active rows imply n_p^T x = sum_j r_j b_j, so p is
                # violated only if gap = b_p - sum_j r_j b_j > 0 (beyond rounding)
                bp = sigma * _side_bound(ws, p, sigma)
                gap = bp
                gscale = max(1.0, abs(bp))
                for j in range(q):
                    rj_bj = ws.r[j] * ws.act_sigma[j] * _side_bound(ws, ws.act_row[j], ws.act_sigma[j])
                    gap -= rj_bj
                    gscale += abs(rj_bj)
                if gap <= tol * gscale:
                    # implied by the active rows (a duplicate, or a redundant row looking
                    # violated through rounding): fold any multiplier it got into theirs and
                    # ignore it until the active set changes
                    if up != 0.0:
                        for j in range(q):
                            ws.u[j] += up * ws.r[j]
                        _clip_multipliers(ws)
                    ws.ign[p] = it
                    break
                if k < 0:
                    return _result(ws, f, lo, hi, QPStatus.INFEASIBLE, it, p, sigma, up,
                                   f"infeasible: row {p} ({'lower' if sigma > 0 else 'upper'} side) cannot be "
                                   f"satisfied together with the active rows")
            if it >= max_iter:
                return _result(ws, f, lo, hi, QPStatus.MAX_ITER, it, p, sigma, up,
                               f"iteration cap max_iter = {max_iter} reached")
            if dependent:
                t = t1
                full = False
            else:
                _compute_z(ws)
                slack = sigma * (_side_bound(ws, p, sigma) - _row_value(ws, p, ws.x))
                t2 = max(slack, 0.0) / ztn
                full = k < 0 or t2 <= t1 + _TIE * abs(t1)
                t = t2 if full else t1
                ws.x += t * ws.z                      # axpy
            for j in range(q):
                ws.u[j] -= t * ws.r[j]
            _clip_multipliers(ws)
            up += t
            it += 1
            dirty = True
            if full:
                _add_constraint(ws, p, sigma, up)
                break
            ws.u[k] = 0.0
            _drop_constraint(ws, k)
