"""Exact iteration certification of the bound-row QP method (:mod:`mpcgen.qp.box`) over a parameter box.

The cold-started :func:`mpcgen.qp.box.solve_box` (and its C port
``mpcgen_box.c``, which takes the same decisions and counts the same
iterations) is executed symbolically as :mod:`mpcgen.certify.partition`
executes the dual method: on a polyhedral region of scaled parameters ``s``
with one history of decisions every quantity the method compares is affine
in ``s``, and every decision splits the region by half-spaces.

Stage 1 (PDAS) starts from the equality rows.  On a region the sequence of
working sets is fixed; the reduced solve on a working set ``W`` is the
equality-constrained QP on its rows, so ``x(s)`` and the multipliers
``y(s)`` are affine.  The update's decisions are affine signs: a kept
inequality row whose multiplier has the wrong sign (``y > 0`` at a lower
bound, ``y < 0`` at an upper bound) becomes free; a free row that may enter
(box rows, pair rows with ``pdas_pair``) enters at its lower side when
``lo - As x > 0``, else at its upper side when ``As x - hi > 0``.  An
unchanged set ends stage 1; the cycle test (a set seen before in the call)
and the cap ``pdas_max`` on the reduced solves are decided by the region's
sequence of sets.  Iterations: one per reduced solve (an empty set none).

Stage 2 and the fallback are the dual method of
:class:`~mpcgen.certify.partition.DualExecution`, started from an active set
with its multipliers instead of the empty set: stage 2 from the PDAS optimum
(``u = sigma y`` of its rows; the scan finds the violated rows that cannot
enter stage 1), the fallback (``fallback_start = "hot"``) from the last
solved working set after removing, one iteration each, the most negative
inequality multiplier while there is one (recomputed on the smaller set),
emptying the set when the cap is reached; with ``fallback_start = "cold"``
from the empty set.  The dual steps are those of ``_gi_run``: the most
violated side (normalised rows, lowest row and the lower side on ties), full
or partial step (full on ties), the blocking row (lowest row index on ties),
a pending row dependent when ``ztn <= pivot_tol |n|^2`` (the range-space
pivot test) or with ``n`` active rows, ``INFEASIBLE`` when a dependent row
has no blocking row, ``MAX_ITER`` at ``max_iter`` iterations or when an
addition would exceed ``q_max`` rows.

Idealisation (as :mod:`mpcgen.certify.partition`): the arithmetic is exact
and the tolerances are those of an exact method.  The PDAS tests compare
with ``0`` where the solver compares with ``tol max(1, |x|, |b|)`` (the
solver's entering test then only differs within that tolerance of a region
boundary); the signatures of the cycle test are the sets themselves (a
64-bit hash collision is not modelled); the iterative refinement and the
factor's update or refactoring change no decision; the final recomputation
of stage 2 reproduces ``x`` and ``u`` exactly, so its restart (a negative
multiplier) never happens; a dependent violated row is never implied (its
violation is the gap of the test).

What is refused (:class:`~mpcgen.certify.partition.CertifyError`) because
the solver's choice there is not an affine sign of the exact method: a PDAS
working set with two box rows on one column (the tightest-row rule), with
linearly dependent rows (which row the factor flags depends on its update
history) or with more than ``q_max`` rows; a tie of two identical negative
multipliers in the fallback's removals (resolved by the factor's order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..qp.box import ROW_BOX, BoxQPWorkspace
from .partition import EMPTY_RADIUS, CertifyError, DualExecution, Region

__all__ = ["certify_box"]

_LOWER, _UPPER, _EQUAL = 1, 2, 3
_ZERO = 1e-12
#: A PDAS working set is refused as (nearly) dependent when ``sigma_min(N H^-1/2)^2 <= DEP_MARGIN pivot_tol
#: max_i |H^-1/2 As_i|^2``: then some order of the factor could flag a row dependent.
DEP_MARGIN = 100.0


@dataclass(frozen=True)
class _Pdas:
    """Stage 1's state on a region: the working set ``W`` (``(row, state)`` by row), the sets of the
    call so far, and the last solve ``(W, X, lam)`` (for the fallback)."""

    W: tuple
    seen: tuple
    last: tuple


@dataclass(frozen=True)
class _Hot:
    """The fallback's removals on a region: how many so far and the iteration count where they began."""

    removed: int
    start: int


class _Piece:
    __slots__ = ("G", "g", "centre", "radius", "choice")

    def __init__(self, G, g, centre, radius, choice):
        self.G, self.g, self.centre, self.radius, self.choice = G, g, centre, radius, choice


class BoxExecution(DualExecution):
    """The symbolic execution of cold :func:`~mpcgen.qp.box.solve_box` (module docstring)."""

    def __init__(self, qp, bws, max_iter, max_regions, time_limit, progress):
        super().__init__(qp, max_iter, max_regions, time_limit, progress)
        self.dep_ratio = bws.pivot_tol
        self.q_max = bws.q_max
        self.pivot_tol = bws.pivot_tol
        self.kind = bws.kind
        self.col0 = bws.col0
        self.enter = bws.enter
        self.kmax = min(bws.pdas_max, self.max_iter)
        self.hot = bws.fallback_start == "hot"
        self.X0 = -self.Hi @ np.asarray(qp.f, dtype=float)

    # -------------------------------------------------------------------- splitting

    def _bbox(self, R):
        if R.bbox is None:
            R.bbox = (-np.ones(self.d), np.ones(self.d), 2 * self.d)
        return R.bbox

    def _prefilter(self, cuts, bbox):
        """Drop the cuts ``a <= 0`` that hold on ``bbox`` up to a sliver; ``None`` when one fails on it."""
        kept = []
        for a, strict in cuts:
            w = float(np.linalg.norm(a[:-1]))
            if w > _ZERO * max(1.0, abs(a[-1])):
                if self._box_max(a, bbox) <= EMPTY_RADIUS * w:
                    continue
                if self._box_max(-a, bbox) <= EMPTY_RADIUS * w:
                    return None
            kept.append((a, strict))
        return kept

    def split(self, R, tests):
        """The nonempty pieces of ``R`` by the outcomes of ``tests``.

        Each test is a list of branches ``(label, cuts)``, a cut ``(a, strict)`` the half-space ``a <= 0``
        (``< 0`` when strict); the branches of one test are exclusive.  Returns pieces with ``choice`` the
        list of labels, one per test."""
        bbox = self._bbox(R)
        open_cuts = sum(len(c) for t in tests for _, c in t)
        if open_cuts > 4 * self.d and R.G.shape[0] > bbox[2]:
            R.bbox = bbox = self._bounding_box(R.G, R.g) + (R.G.shape[0],)
        pieces = [_Piece(R.G, R.g, R.centre, R.radius, [])]
        for test in tests:
            nxt = []
            for P in pieces:
                for label, cuts in test:
                    kept = self._prefilter(cuts, bbox)
                    if kept is None:
                        continue
                    h = self._region(P.G, P.g, P, [a for a, _ in kept],
                                     strict=tuple(k for k, (_, s) in enumerate(kept) if s))
                    if h is not None:
                        nxt.append(_Piece(h[0], h[1], h[3], h[2], P.choice + [label]))
            pieces = nxt
        return pieces

    # -------------------------------------------------------------------- equality-constrained solves

    def _rhs(self, row, state):
        return self.hi[row] if state == _UPPER else self.lo[row]

    def eqp(self, W, check=False):
        """``(X, lam)`` of ``min ½xᵀHx + fᵀx  s.t.  As_i x = b_i`` on the rows of ``W`` (``(row, state)``):
        ``x = x_u + H^-1 As_Wᵀ lam`` (the solver's multipliers are ``y = -lam``).  ``check``: refuse
        the working sets the module docstring names."""
        if not W:
            return self.X0, np.zeros((0, self.d + 1))
        rows = [i for i, _ in W]
        if check:
            self._check_set(W)
        M = self.Lt[:, rows]                                   # L^-1 As_W^T
        b = np.array([self._rhs(i, s) for i, s in W])
        Q, Rf = np.linalg.qr(M)
        res = b - self.As[rows] @ self.X0
        lam = np.linalg.solve(Rf, np.linalg.solve(Rf.T, res))
        X = self.X0 + self.Hi @ self.As[rows].T @ lam
        return X, lam

    def _check_set(self, W):
        rows = [i for i, _ in W]
        if len(rows) > self.q_max:
            raise CertifyError(f"a PDAS working set has {len(rows)} rows, more than q_max = {self.q_max}: not "
                               f"certified (rows beyond q_max are dropped by the solver)")
        cols = [int(self.col0[i]) for i in rows if self.kind[i] == ROW_BOX]
        if len(set(cols)) < len(cols):
            c = next(c for c in cols if cols.count(c) > 1)
            raise CertifyError(f"a PDAS working set holds two box rows on column {c} (the solver keeps the "
                               f"tightest): not certified")
        M = self.Lt[:, rows]
        sv = np.linalg.svd(M, compute_uv=False)
        smin = float(sv[-1]) if len(rows) <= M.shape[0] else 0.0
        if smin * smin <= DEP_MARGIN * self.pivot_tol * float(np.max(np.sum(M * M, axis=0))):
            raise CertifyError(f"a PDAS working set (rows {rows}) is linearly dependent or nearly so (which row "
                               f"the solver drops depends on its factor's history): not certified")

    @staticmethod
    def _sigma(state):
        return -1 if state == _UPPER else 1

    # -------------------------------------------------------------------- the execution

    def start(self):
        """The root region: the whole box, the equality rows as the first working set."""
        W = tuple((i, _EQUAL) for i in range(self.qp.m) if self.equal[i])
        return self.root(self.X0, stage=_Pdas(W, (), ((), self.X0, np.zeros((0, self.d + 1)))))

    def advance(self, R, stack, out):
        if isinstance(R.stage, _Pdas):
            self._pdas(R, stack, out)
        elif isinstance(R.stage, _Hot):
            self._hot(R, stack, out)
        else:
            super().advance(R, stack, out)

    def _child(self, P, R, **kw):
        """A region on piece ``P`` with ``R``'s state updated by ``kw``."""
        args = {"act": list(R.act), "X": R.X, "U": R.U, "it": R.it, "pend": None, "up": None, "path": R.path,
                "stage": None}
        args.update(kw)
        return Region(P.G, P.g, P.centre, P.radius, args["act"], args["X"], args["U"], args["it"], args["pend"],
                      args["up"], args["path"], R.bbox, args["stage"])

    def _dual_state(self, W, X, lam):
        """``act`` and ``U`` of the dual method on the rows of ``W`` (``u = sigma lam``)."""
        act = [(i, self._sigma(s)) for i, s in W]
        U = np.array([sg * lam[k] for k, (_, sg) in enumerate(act)]).reshape(len(act), self.d + 1)
        return act, U

    def _update_tests(self, W, X, lam):
        """The PDAS update's tests: the sign of each kept inequality multiplier, each free row's entering."""
        tests = []
        for k, (i, s) in enumerate(W):
            if s == _EQUAL:
                continue
            a = -lam[k] if s == _LOWER else lam[k]              # wrong sign: a > 0
            tests.append([(("free", i), [(-a, True)]), (("keep", i, s), [(a, False)])])
        inw = {i for i, _ in W}
        for i in range(self.qp.m):
            if i in inw or not self.enter[i]:
                continue
            v = self.As[i] @ X
            vl = self.lo[i] - v if self.has_lo[i] else None
            vh = v - self.hi[i] if self.has_hi[i] else None
            branches = []
            if vl is not None:
                branches.append((("enter", i, _LOWER), [(-vl, True)]))
            if vh is not None:
                branches.append((("enter", i, _UPPER), [(-vh, True)] + ([(vl, False)] if vl is not None else [])))
            if branches:
                branches.append((("stay", i), [(c, False) for c in (vl, vh) if c is not None]))
                tests.append(branches)
        return tests

    def _pdas(self, R, stack, out):
        """One PDAS iteration on ``R``: the cap, the reduced solve, the update, the end tests."""
        st = R.stage
        W = st.W
        if R.it >= self.kmax and W:
            self._fallback(R, R, st.last, stack)
            return
        seen = st.seen + (W,)
        X, lam = self.eqp(W, check=True)
        it, path = (R.it + 1, R.path + (len(W),)) if W else (R.it, R.path)
        for P in self.split(R, self._update_tests(W, X, lam)):
            new = {}
            for label in P.choice:
                if label[0] == "keep":
                    new[label[1]] = label[2]
                elif label[0] == "enter":
                    new[label[1]] = _EQUAL if self.equal[label[1]] else label[2]
            new.update((i, _EQUAL) for i, s in W if s == _EQUAL)
            W2 = tuple(sorted(new.items()))
            if W2 == W:                                       # converged: stage 2 scans the other rows
                act, U = self._dual_state(W, X, lam)
                stack.append(self._child(P, R, act=act, X=X, U=U, it=it, path=path))
            elif W2 in seen:                                  # a cycle: the fallback from this solve
                Q = self._child(P, R, it=it, path=path)
                self._fallback(P, Q, (W, X, lam), stack)
            else:
                stack.append(self._child(P, R, it=it, path=path, stage=_Pdas(W2, seen, (W, X, lam))))

    def _fallback(self, P, R, last, stack):
        """The dual method after a cycle or the cap: from the last solve (hot) or the empty set (cold)."""
        if not self.hot:
            stack.append(self._child(P, R, act=[], X=self.X0, U=np.zeros((0, self.d + 1))))
            return
        W, X, lam = last
        act, U = self._dual_state(W, X, lam)
        stack.append(self._child(P, R, act=act, X=X, U=U, stage=_Hot(0, R.it)))

    def _hot(self, R, stack, out):
        """One removal of the fallback's start: the most negative inequality multiplier (lowest position)."""
        st = R.stage
        cand = [j for j, (i, _) in enumerate(R.act) if not self.equal[i]]
        bbox = self._bbox(R)
        neg = [j for j in cand if self._box_max(-R.U[j], bbox) > 0.0]      # may be negative on R
        for a in range(len(neg)):
            for b in range(a + 1, len(neg)):
                diff = R.U[neg[a]] - R.U[neg[b]]
                if np.all(np.abs(diff) <= _ZERO * max(1.0, float(np.abs(R.U[neg[a]]).max()))):
                    raise CertifyError("two identical multipliers in the fallback's removals (the solver takes "
                                       "the lower position of its factor): not certified")
        tests = [[("none", [(-R.U[j], False) for j in cand])]]
        for a, j in enumerate(cand):
            cuts = [(R.U[j], True)]
            cuts += [(R.U[j] - R.U[k], b < a) for b, k in enumerate(cand) if k != j]
            tests[0].append((j, cuts))
        for P in self.split(R, tests):
            j = P.choice[0]
            if j == "none":
                X = R.X
                if st.removed:
                    X, _ = self.eqp([(i, _UPPER if sg < 0 else _LOWER) for i, sg in R.act])
                stack.append(self._child(P, R, X=X))
            elif R.it >= self.max_iter:                      # the cap: the dual method from the empty set
                stack.append(self._child(P, R, act=[], X=self.X0, U=np.zeros((0, self.d + 1))))
            else:
                act = list(R.act)
                del act[j]
                W = [(i, _UPPER if sg < 0 else _LOWER) for i, sg in act]
                _, lam = self.eqp(W)
                U = np.array([sg * lam[k] for k, (_, sg) in enumerate(act)]).reshape(len(act), self.d + 1)
                stack.append(self._child(P, R, act=act, U=U, it=R.it + 1, path=R.path + (len(R.act),),
                                         stage=_Hot(st.removed + 1, st.start)))


def certify_box(qp, bws=None, max_iter=None, max_regions=200000, time_limit=None, progress=None):
    """Partition the scaled parameter box by the path of the cold-started bound-row method.

    Parameters
    ----------
    qp : AffineQP
    bws : BoxQPWorkspace, optional
        The solver's workspace (its ``pdas_max``, ``pivot_tol``, ``q_max``, ``pdas_pair``,
        ``fallback_start``); default ``BoxQPWorkspace(qp.H, qp.A)``.
    max_iter : int, optional
        The solver's iteration cap; default ``bws.max_iter_default``.
    max_regions : int
        Refuse (:class:`CertifyError`) beyond this many regions.
    time_limit : float, optional
        Refuse beyond this many seconds.
    progress : callable, optional
        Called as ``progress(leaves, open_regions)`` after each region.

    Returns
    -------
    Partition
        Its leaves count PDAS reduced solves plus the dual method's additions and removals (the
        solver's ``iterations``); ``Leaf.path`` the rows before each iteration.
    """
    if bws is None:
        bws = BoxQPWorkspace(qp.H, qp.A)
    elif not isinstance(bws, BoxQPWorkspace) or bws.A.shape != np.shape(qp.A) or not np.array_equal(bws.A, qp.A):
        raise CertifyError("bws must be a BoxQPWorkspace of the QP's rows A")
    if max_iter is None:
        max_iter = bws.max_iter_default
    cert = BoxExecution(qp, bws, max_iter, max_regions, time_limit, progress)
    return cert.run_from(cert.start())
