"""Exact iteration certification of mpcgen's dual active-set QP method over a parameter box.

The QP of a predictive controller at parameter ``s`` (scaled to the box
``[-1, 1]^d``, :mod:`mpcgen.certify.parameters`) is

    minimise ½ xᵀ H x + f(s)ᵀ x   subject to   lo(s) <= A x <= hi(s),

with ``f``, ``lo`` and ``hi`` affine in ``s``.  The cold-started
Goldfarb-Idnani method of :func:`mpcgen.qp.solver.solve` (and its C port,
which takes the same decisions and counts the same iterations) is executed
*symbolically*: inside a polyhedral region of parameters with one history of
decisions, its iterate ``x(s)``, the multipliers ``u(s)`` of the active rows
and every quantity it compares are affine in ``s``, because the primal and
dual directions ``z`` and ``r`` depend only on the active set.  Each decision

* which side of which row is the most violated (rows normalised by their
  Euclidean norm, as the solver; lowest row index and the lower side on exact
  ties),
* the full step ``t2`` against the ratio test ``t1 = min u_j / r_j``
  (full step on ties),
* which active row blocks the partial step (lowest row on exact ties),

is therefore the sign of an affine function, and splits the region by
half-spaces into the parameters that decide one way or the other.  A region
whose scan finds no violated row is a leaf (``solved``, with the iterations
counted on its path: one per addition or removal, the solver's count), as is
one where a dependent row cannot be added (``infeasible``) or where the count
reaches the cap (``max_iter``).  This is the method of Arnström and Axehill's
complexity certification of DAQP (ASCertain.jl, used by LinearMPC.jl's
``certify``), written here for mpcgen's own decision rules: DAQP scales rows
by their ``H^-1`` norm and counts one more iteration, so its certificate does
not bound mpcgen's solver.

What the certificate covers: every parameter of the box outside the
``eps``-neighbourhoods of the region boundaries (regions are kept when the
largest ball inside them has a radius above :data:`EMPTY_RADIUS` in the
scaled box; thinner slivers are dropped, as ASCertain's ``eps_gap``).  The
solver's tolerances only make it stop earlier than the exact method: it
stops when no violation exceeds ``1e-12 max(1, |x|, |b|)``, a prefix of the
exact path; its near-tie rule (``1e-9`` relative) can take the other branch
only within a ``1e-9`` neighbourhood of a boundary.  The test
``tests/test_certify.py`` samples ``10^5`` parameters of a box and checks
every count against the bound.

:class:`DualExecution` is the execution of the dual method from a region
with any starting active set; :mod:`mpcgen.certify.partition_box` runs it as
the dual stage and fallback of the bound-row method (with that method's
dependence test and row cap).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import MpcgenError
from ..qp.solver import DEFAULT_DEP_TOL, RATIO_TOL

__all__ = ["AffineQP", "Leaf", "Partition", "certify_dual", "CertifyError", "CertifyOverflowError", "EMPTY_RADIUS",
           "DualExecution", "Region", "check_finite"]

#: Radius (in the box scaled to [-1, 1]^d) of the largest inscribed ball below which a region is empty.
EMPTY_RADIUS = 1e-7

_ZERO = 1e-12        # an affine function whose coefficients are all below this (relative) is constant


class CertifyError(MpcgenError, ValueError):
    """A certification that cannot be done as asked (sizes, limits, an unsupported QP)."""


class CertifyOverflowError(CertifyError):
    """The certification's arithmetic left the floating-point range (a box too wide to bound).

    A norm, a cut or a region's data that is not finite would make every decision look constant
    and the bound meaningless, so the certification refuses instead;
    :func:`mpcgen.certify.certificate.certify_controller` names the box's widest range.
    """


#: The largest magnitude of the affine data (and of the quantities derived from it) that is certified: its
#: squares, summed over a row, stay within the double range (1.8e308) with room for the products of the
#: execution.  Scaling the data down would change the solver's absolute tolerances, so it is not exact.
MAX_MAGNITUDE = 1e150


def check_finite(what, *arrays):
    """Raise :class:`CertifyOverflowError` unless every entry of ``arrays`` is finite and within
    :data:`MAX_MAGNITUDE`.

    Parameters
    ----------
    what : str
        The quantity, for the message (``"a cut"``, ``"the iterate x(s)"``, ...).
    *arrays : array_like
        The values to check.

    Raises
    ------
    CertifyOverflowError
        An entry is infinite, NaN or beyond :data:`MAX_MAGNITUDE`.
    """
    for arr in arrays:
        a = np.asarray(arr, dtype=float)
        if a.size and not (np.all(np.isfinite(a)) and float(np.max(np.abs(a))) <= MAX_MAGNITUDE):
            worst = a[~np.isfinite(a)] if not np.all(np.isfinite(a)) else a.flat[int(np.argmax(np.abs(a)))]
            raise CertifyOverflowError(f"{what} is {np.ravel(worst)[0]:g}, beyond the {MAX_MAGNITUDE:g} the "
                                       f"certification's arithmetic holds")


@dataclass
class AffineQP:
    """``min ½xᵀHx + f(s)ᵀx  s.t.  lo(s) <= A x <= hi(s)`` with ``f``, ``lo``, ``hi`` affine in ``s``.

    Attributes
    ----------
    H : ndarray (n, n)
    A : ndarray (m, n)
    f : ndarray (n, d + 1)
        ``f(s) = f[:, :d] @ s + f[:, d]``.
    lo, hi : ndarray (m, d + 1)
        Affine bounds; a side that is absent has an infinite constant (and zero coefficients).
    """

    H: np.ndarray
    A: np.ndarray
    f: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @property
    def n(self):
        return self.H.shape[0]

    @property
    def m(self):
        return self.A.shape[0]

    @property
    def d(self):
        return self.f.shape[1] - 1

    def at(self, s):
        """``(f, lo, hi)`` at a scaled parameter ``s``."""
        e = np.append(np.asarray(s, dtype=float), 1.0)
        with np.errstate(invalid="ignore"):
            lo = np.where(np.isfinite(self.lo[:, -1]), np.nan_to_num(self.lo) @ e, self.lo[:, -1])
            hi = np.where(np.isfinite(self.hi[:, -1]), np.nan_to_num(self.hi) @ e, self.hi[:, -1])
        return self.f @ e, lo, hi


@dataclass
class Leaf:
    """One region of the partition: parameters on which the solver takes one path.

    Attributes
    ----------
    G, g : ndarray
        The region ``{s : G s <= g}`` (scaled parameters).
    centre : ndarray (d,)
        The centre of its largest inscribed ball; ``radius`` its radius.
    iterations : int
        Additions plus removals on the path (the solver's count).
    status : str
        ``solved``, ``infeasible`` or ``max_iter``.
    active : tuple of (row, side)
        The final active set (side ``+1`` lower bound, ``-1`` upper bound, ``0`` equality).
    path : tuple of int
        The number of active rows before each iteration (what an iteration costs depends on it).
    """

    G: np.ndarray
    g: np.ndarray
    centre: np.ndarray
    radius: float
    iterations: int
    status: str
    active: tuple
    path: tuple

    def contains(self, s, tol=1e-9):
        """Whether scaled parameter ``s`` lies in the region (within ``tol``)."""
        return bool(np.all(self.G @ s <= self.g + tol))


@dataclass
class Partition:
    """The leaves of a certification and what they bound.

    Attributes
    ----------
    leaves : list of Leaf
    lps : int
        Linear programs solved.
    seconds : float
    """

    leaves: list = field(default_factory=list)
    lps: int = 0
    seconds: float = 0.0

    @property
    def max_iterations(self):
        """The certified bound: the largest count of any leaf."""
        return max((lf.iterations for lf in self.leaves), default=0)

    def count(self, status):
        """The number of leaves with this status."""
        return sum(lf.status == status for lf in self.leaves)

    def locate(self, s, tol=1e-9):
        """The leaves containing scaled parameter ``s`` (every leaf's rows tested in one product)."""
        if not self.leaves:
            return []
        G, g, owner = self._stacked()
        bad = np.bincount(owner[G @ np.asarray(s, dtype=float) > g + tol], minlength=len(self.leaves))
        return [self.leaves[i] for i in np.flatnonzero(bad == 0)]

    def _stacked(self):
        """All leaves' rows stacked (rebuilt when the list of leaves changed)."""
        key = (len(self.leaves), id(self.leaves[-1]))
        cached = self.__dict__.get("_rows")
        if cached is None or cached[0] != key:
            G = np.vstack([lf.G for lf in self.leaves])
            g = np.concatenate([lf.g for lf in self.leaves])
            owner = np.repeat(np.arange(len(self.leaves)), [len(lf.g) for lf in self.leaves])
            cached = (key, G, g, owner)
            self.__dict__["_rows"] = cached
        return cached[1:]


class Region:
    """One open region of the symbolic execution: its polyhedron and the solver's state on it (affine in
    ``s``); ``stage`` is ``None`` for the dual method, else the state of a stage before it (for
    :mod:`mpcgen.certify.partition_box`)."""

    __slots__ = ("G", "g", "centre", "radius", "act", "X", "U", "it", "pend", "up", "path", "bbox", "stage")

    def __init__(self, G, g, centre, radius, act, X, U, it, pend=None, up=None, path=(), bbox=None, stage=None):
        self.stage = stage
        self.G, self.g = G, g
        self.bbox = bbox        # (low, high) of a box containing the region, or None
        self.centre, self.radius = centre, radius
        self.act = act          # list of (row, sigma): sigma +1 lower side, -1 upper side (the side it entered by)
        self.X = X              # n x (d+1): x(s)
        self.U = U              # q x (d+1): multipliers of the active rows (>= 0 for inequalities)
        self.it = it
        self.pend = pend        # (row, sigma) being added, or None (scan next)
        self.up = up            # its multiplier so far (affine)
        self.path = path


class _LP:
    """Small dense LPs ``min c x  s.t.  A x <= b, lb <= x <= ub`` on one reused HiGHS instance (highspy)."""

    def __init__(self):
        import highspy

        from ..jsonout import quiet_native_output

        self.hs = highspy
        with quiet_native_output():                # HiGHS prints its banner on construction
            self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        self.inf = highspy.kHighsInf

    def solve(self, c, A, b, lb, ub):
        """``(optimal, x, objective)``."""
        hs = self.hs
        m, n = A.shape
        lp = hs.HighsLp()
        lp.num_col_, lp.num_row_ = n, m
        lp.col_cost_ = np.asarray(c, dtype=float)
        lp.col_lower_ = np.where(np.isfinite(lb), lb, -self.inf).astype(float)
        lp.col_upper_ = np.where(np.isfinite(ub), ub, self.inf).astype(float)
        lp.row_lower_ = np.full(m, -self.inf)
        lp.row_upper_ = np.asarray(b, dtype=float)
        lp.a_matrix_.format_ = hs.MatrixFormat.kRowwise
        lp.a_matrix_.start_ = np.arange(0, n * m + 1, n, dtype=np.int32)
        lp.a_matrix_.index_ = np.tile(np.arange(n, dtype=np.int32), m)
        lp.a_matrix_.value_ = np.ascontiguousarray(A, dtype=float).ravel()
        self.h.clearModel()
        self.h.passModel(lp)
        self.h.run()
        if self.h.getModelStatus() != hs.HighsModelStatus.kOptimal:
            return False, None, None
        x = np.array(self.h.getSolution().col_value)
        return True, x, float(np.dot(c, x))


class DualExecution:
    """The symbolic execution of the dual method (:func:`certify_dual`); :mod:`mpcgen.certify.partition_box`
    runs it from other starting active sets (``dep_ratio``: a pending row is dependent when ``ztn <=
    dep_ratio |n|^2``; ``q_max``: an addition beyond this many rows ends the path as ``max_iter``)."""

    def __init__(self, qp, max_iter, max_regions, time_limit, progress):
        self.qp = qp
        self.max_iter = int(max_iter)
        self.max_regions = int(max_regions)
        self.time_limit = time_limit
        self.progress = progress
        H = np.asarray(qp.H, dtype=float)
        check_finite("an entry of the QP's cost f(s)", qp.f)
        for side in (qp.lo, qp.hi):
            fin = np.isfinite(side[:, -1])
            check_finite("an entry of the QP's bounds", side[fin])
            check_finite("an entry of the QP's bounds", side[~fin, :-1])
        self.Lc = np.linalg.cholesky(H)
        self.Hi = np.linalg.inv(H)
        A = np.asarray(qp.A, dtype=float)
        nrm = np.linalg.norm(A, axis=1)
        if np.any(nrm == 0):
            raise CertifyError(f"row {int(np.argmin(nrm))} of A is zero: certification needs every row to bound x")
        self.As = A / nrm[:, None]
        self.lo = np.where(np.isfinite(qp.lo), qp.lo, 0.0) / nrm[:, None]
        self.hi = np.where(np.isfinite(qp.hi), qp.hi, 0.0) / nrm[:, None]
        self.has_lo = np.isfinite(qp.lo[:, -1])
        self.has_hi = np.isfinite(qp.hi[:, -1])
        self.equal = self.has_lo & self.has_hi & np.all(np.abs(self.lo - self.hi) <= 0, axis=1)
        self.Lt = np.linalg.solve(self.Lc, self.As.T)          # L^-1 As^T: column i is L^-1 As_i
        check_finite("an entry of the scaled rows", self.lo, self.hi, self.Lt)
        self.dep_ratio = DEFAULT_DEP_TOL * DEFAULT_DEP_TOL
        self.q_max = qp.n
        self.lps = 0
        self.lp = _LP()
        self.t0 = time.monotonic()
        d = qp.d
        self.d = d

    # -------------------------------------------------------------------- polyhedra

    def _cheb(self, G, g):
        """Largest inscribed ball of {G s <= g}: (radius, centre); radius -inf when empty."""
        d = self.d
        self.lps += 1
        nrm = np.linalg.norm(G, axis=1)
        check_finite("a region's half-space", G, g, nrm)
        c = np.zeros(d + 1)
        c[-1] = -1.0
        ok, x, _ = self.lp.solve(c, np.hstack([G, nrm[:, None]]), g, np.full(d + 1, -np.inf),
                                 np.append(np.full(d, np.inf), 1.0))
        if not ok:
            return -np.inf, None
        check_finite("a region's inscribed ball", x)
        return float(x[-1]), x[:d]

    @staticmethod
    def _cut(G, g, a, strict=False):
        """Add the half-space ``a[:d] s + a[d] <= 0`` (``< 0`` when ``strict``); ``None`` when it is empty
        everywhere, the same arrays when it holds everywhere (a constant).  Strictness matters only for a
        constant: the solver's strict decisions (a violation ``> 0``, a partial step only when
        ``t1 < t2``) do not hold where their affine function is identically zero."""
        w, c = a[:-1], a[-1]
        check_finite("a cut of the parameter box", a)
        nw = float(np.linalg.norm(w))
        check_finite("the norm of a cut of the parameter box", nw)   # else every decision would look constant
        scale = max(1.0, abs(c), nw)
        if nw <= _ZERO * scale:
            ok = c < -_ZERO * scale if strict else c <= _ZERO * scale
            return (G, g) if ok else None
        return np.vstack([G, w / nw]), np.append(g, -c / nw)

    def _region(self, G, g, parent, a_list, strict=()):
        """``parent ∩ {a <= 0 for a in a_list}`` as (G, g, radius, centre), or None when empty (the cuts
        whose positions are in ``strict`` are strict, see :meth:`_cut`).

        Without new half-spaces the parent's ball is kept; when the parent's centre satisfies every new
        half-space by more than the parent's radius, the ball is still inside and no LP is needed."""
        inside = True
        for k, a in enumerate(a_list):
            h = self._cut(G, g, a, k in strict)
            if h is None:
                return None
            if h[0].shape[0] > G.shape[0]:
                w = h[0][-1]
                if w @ parent.centre + parent.radius > h[1][-1]:
                    inside = False
            G, g = h
        if inside:
            return G, g, parent.radius, parent.centre
        r, c = self._cheb(G, g)
        if not r > EMPTY_RADIUS:
            return None
        return G, g, r, c

    def _bounding_box(self, G, g):
        """The smallest box containing {G s <= g} (2 d LPs)."""
        d = self.d
        lo, hi = -np.ones(d), np.ones(d)
        for k in range(d):
            for sgn in (1.0, -1.0):
                c = np.zeros(d)
                c[k] = sgn
                self.lps += 1
                ok, _, fun = self.lp.solve(c, G, g, -np.ones(d), np.ones(d))
                if ok:
                    if sgn > 0:
                        lo[k] = max(-1.0, fun - 1e-9)
                    else:
                        hi[k] = min(1.0, -fun + 1e-9)
        return lo, hi

    @staticmethod
    def _box_max(a, bbox):
        """An upper bound of the affine ``a`` over the box ``bbox``."""
        w = a[:-1]
        return float(a[-1] + np.sum(np.maximum(w * bbox[0], w * bbox[1])))

    # -------------------------------------------------------------------- the solver's quantities

    def _directions(self, act, row, sigma):
        """Primal direction z, dual direction r and ``ztn = ||d_2||^2``, ``dn2 = ||d||^2`` for adding
        ``sigma As_row`` to the active rows ``act`` (exact arithmetic, computed stably in L^-1 space)."""
        nt = sigma * self.Lt[:, row]
        if not act:
            return np.linalg.solve(self.Lc.T, nt), np.zeros(0), float(nt @ nt), float(nt @ nt)
        Nt = np.column_stack([sg * self.Lt[:, j] for j, sg in act])
        Q, R = np.linalg.qr(Nt)
        d1 = Q.T @ nt
        d2 = nt - Q @ d1
        r = np.linalg.solve(R, d1)
        z = np.linalg.solve(self.Lc.T, d2)
        check_finite("a direction of the solver", z, r)
        return z, r, float(d2 @ d2), float(nt @ nt)

    def _bound(self, i, sigma):
        """The affine right-hand side ``b`` of ``sigma As_i x >= b``."""
        return self.lo[i] if sigma > 0 else -self.hi[i]

    def _violation(self, X, i, sigma):
        """Affine violation of side ``sigma`` of row ``i`` at x(s) (> 0: violated)."""
        v = self.As[i] @ X
        return self.lo[i] - v if sigma > 0 else v - self.hi[i]

    # -------------------------------------------------------------------- the symbolic execution

    def root(self, X0, stage=None):
        """The region of the whole box, the empty active set and ``x = X0``."""
        d = self.d
        G0 = np.vstack([np.eye(d), -np.eye(d)])
        g0 = np.ones(2 * d)
        return Region(G0, g0, np.zeros(d), 1.0, [], X0, np.zeros((0, d + 1)), 0, stage=stage)

    def advance(self, R, stack, out):
        """One decision on region ``R``: its children go to ``stack``, its leaves to ``out``."""
        if R.pend is None:
            self._scan(R, stack, out)
        else:
            self._step(R, stack, out)

    def run(self, X0):
        """Execute the solver symbolically over the box ``X0`` from its cold start (:meth:`run_from` of its root)."""
        return self.run_from(self.root(X0))

    def run_from(self, root):
        """Execute from the region ``root`` until every region is a leaf; returns the :class:`Partition`."""
        stack = [root]
        out = Partition()
        while stack:
            if len(out.leaves) + len(stack) > self.max_regions:
                raise CertifyError(f"more than {self.max_regions} regions: raise certify.max_regions or shrink "
                                   f"the parameter box")
            if self.time_limit is not None and time.monotonic() - self.t0 > self.time_limit:
                raise CertifyError(f"not finished within certify.time_limit = {self.time_limit:g} s "
                                   f"({len(out.leaves)} leaves, {len(stack)} open regions)")
            R = stack.pop()
            check_finite("the iterate x(s)", R.X)
            check_finite("a multiplier u(s)", R.U)
            with np.errstate(over="raise", invalid="raise"):
                try:
                    self.advance(R, stack, out)
                except FloatingPointError as exc:
                    raise CertifyOverflowError(f"the certification's arithmetic overflows ({exc})") from None
            if self.progress is not None:
                self.progress(len(out.leaves), len(stack))
        out.lps = self.lps
        out.seconds = time.monotonic() - self.t0
        return out

    def _leaf(self, out, G, g, radius, centre, R, status):
        act = tuple((j, 0 if self.equal[j] else sg) for j, sg in R.act)
        out.leaves.append(Leaf(G, g, np.asarray(centre, dtype=float), float(radius), R.it, status, act, R.path))

    def _candidates(self, R, sides):
        """The sides that may be violated somewhere in R: ``(row, sigma, violation)``.

        The bound of the violation over the region's bounding box rejects most; a side it keeps that is
        not violated anywhere in R gives an empty child (one LP) in :meth:`_scan`."""
        cands = []
        for i, sigma in sides:
            v = self._violation(R.X, i, sigma)
            w = float(np.linalg.norm(v[:-1]))
            check_finite("the norm of a row's violation", v, w)
            if self._box_max(v, R.bbox) <= EMPTY_RADIUS * w:
                continue
            scale = max(1.0, abs(v[-1]))
            if w <= _ZERO * scale and not v[-1] > _ZERO * scale:
                continue                                       # identically not violated
            cands.append((i, sigma, v))
        return cands

    def _scan(self, R, stack, out):
        """Most violated side of a non-active row, or the optimum (the solver's ``_most_violated``)."""
        active = {j for j, _ in R.act}
        sides = [(i, sigma) for i in range(self.qp.m) if i not in active
                 for sigma, has in ((1, self.has_lo[i]), (-1, self.has_hi[i])) if has]
        if R.bbox is None:
            R.bbox = (-np.ones(self.d), np.ones(self.d), 2 * self.d)
        cands = self._candidates(R, sides)
        if len(cands) > 2 * self.d and R.G.shape[0] > R.bbox[2]:
            # many sides survive the inherited box: tighten it to this region (2 d LPs) and filter again
            R.bbox = self._bounding_box(R.G, R.g) + (R.G.shape[0],)
            cands = self._candidates(R, [(i, sg) for i, sg, _ in cands])
        # the optimal part: nothing violated
        h = self._region(R.G, R.g, R, [v for _, _, v in cands])
        if h is not None:
            self._leaf(out, h[0], h[1], h[2], h[3], R, "solved")
        # one child per side: violated (> 0) and the most violated (an exact tie goes to the earlier side)
        for k, (i, sigma, v) in enumerate(cands):
            cuts = [-v]
            for kk, (_, _, w) in enumerate(cands):
                if kk == k:
                    continue
                diff = w - v
                if kk < k and np.all(np.abs(diff) <= _ZERO * max(1.0, float(np.abs(v).max()))):
                    cuts = None
                    break
                cuts.append(diff)
            if cuts is None:
                continue
            h = self._region(R.G, R.g, R, cuts, strict=(0,))
            if h is None:
                continue
            stack.append(Region(h[0], h[1], h[3], h[2], list(R.act), R.X, R.U, R.it,
                                 (i, sigma), np.zeros(self.d + 1), R.path, R.bbox))

    def _step(self, R, stack, out):
        """One addition attempt of the pending row: full step, partial step (a removal) or infeasible."""
        row, sigma = R.pend
        z, r, ztn, dn2 = self._directions(R.act, row, sigma)
        q = len(R.act)
        dependent = q >= self.qp.n or ztn <= self.dep_ratio * dn2
        rmax = max(1.0, float(np.max(np.abs(r)))) if q else 1.0
        block = [j for j in range(q) if not self.equal[R.act[j][0]] and r[j] > RATIO_TOL * rmax]
        t1 = {j: R.U[j] / r[j] for j in block}
        if dependent and not block:
            self._leaf(out, R.G, R.g, R.radius, R.centre, R, "infeasible")
            return
        if R.it >= self.max_iter or (not dependent and q >= self.q_max):
            self._leaf(out, R.G, R.g, R.radius, R.centre, R, "max_iter")
            return
        options = []
        if not dependent:
            # slack of the pending side: b - sigma As x > 0 on R (the scan chose it)
            slack = self._violation(R.X, row, sigma)
            t2 = slack / ztn
            options.append(("full", None, t2, [t2 - t1[j] for j in block], ()))
        for j in block:
            cuts = [] if dependent else [t1[j] - t2]
            tie = False
            for jj in block:
                if jj == j:
                    continue
                diff = t1[j] - t1[jj]                          # t1_j <= t1_jj
                if np.all(np.abs(diff) <= _ZERO * max(1.0, float(np.abs(t1[j]).max()))) and \
                        R.act[jj][0] < R.act[j][0]:
                    tie = True                                 # exact tie: the lower row index blocks
                    break
                cuts.append(diff)
            if not tie:
                options.append(("drop", j, t1[j], cuts, (0,) if not dependent else ()))
        for kind, j, t, cuts, strict in options:
            h = self._region(R.G, R.g, R, cuts, strict)
            if h is None:
                continue
            X = R.X if dependent else R.X + np.outer(z, t)
            U = R.U - np.outer(r, t) if q else R.U
            up = R.up + t
            path = R.path + (q,)
            if kind == "full":
                act = list(R.act) + [(row, sigma)]
                U = np.vstack([U, up[None, :]])
                stack.append(Region(h[0], h[1], h[3], h[2], act, X, U, R.it + 1, None, None, path, R.bbox))
            else:
                act = list(R.act)
                del act[j]
                U = np.delete(U, j, axis=0)
                stack.append(Region(h[0], h[1], h[3], h[2], act, X, U, R.it + 1, (row, sigma), up, path, R.bbox))


def certify_dual(qp, max_iter=1000, max_regions=200000, time_limit=None, progress=None):
    """Partition the scaled parameter box by the path of the cold-started dual method.

    Parameters
    ----------
    qp : AffineQP
    max_iter : int
        The solver's iteration cap (a path reaching it is a ``max_iter`` leaf).
    max_regions : int
        Refuse (:class:`CertifyError`) beyond this many regions.
    time_limit : float, optional
        Refuse beyond this many seconds.
    progress : callable, optional
        Called as ``progress(leaves, open_regions)`` after each region.

    Returns
    -------
    Partition
    """
    cert = DualExecution(qp, max_iter, max_regions, time_limit, progress)
    X0 = -cert.Hi @ np.asarray(qp.f, dtype=float)
    return cert.run(X0)
