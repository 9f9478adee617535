"""The Python QP packages, timed on the same sequence and interleaved QP by QP.

Each backend is used the way a user would in a control loop:

* ``daqp``: one persistent ``daqp.Model``, ``update(f, bupper, blower)``
  then ``solve()``; warm = its working set carried over, cold = the
  working set cleared (``sense`` reset) before each solve.  Its own timer is
  ``info["solve_time"]``.  DAQP's default tolerances.
* ``osqp``: one persistent ``osqp.OSQP`` at eps_abs = eps_rel = 1e-3 and at
  1e-5, ``update(q, l, u)`` then ``solve()``; warm = OSQP's own warm start
  from the previous primal/dual pair, cold = ``warm_start(x=0, y=0)``.  Own
  timer: ``update_time + solve_time``.  No polishing (as its generated code).
* ``quadprog``: ``quadprog.solve_qp`` (Goldfarb-Idnani), cold only; no own
  timer.
* ``proxsuite``: one persistent ``proxsuite.proxqp.dense.QP`` at
  eps_abs = 1e-5 with its duality-gap stopping test on (without it ProxQP
  reports solved points far off the solution), ``update(g, l, u)`` then
  ``solve()``; cold = its default ``EQUALITY_CONSTRAINED_INITIAL_GUESS``,
  warm = ``WARM_START_WITH_PREVIOUS_RESULT`` from the second QP of the pass
  on (the first is solved cold: ProxQP crashes when warm-started before it
  has factorized).  Own timer ``info.solve_time``; a row "not installed"
  without the package.
* ``qpsolvers/NAME``: :func:`qpsolvers.solve_qp`, which rebuilds the solver
  on each call, cold only.

Wall time is :func:`time.perf_counter_ns` around the whole call (update and
solve), so it includes the Python binding's overhead; the own timer does not.
"""

from __future__ import annotations

import time

import numpy as np

from .rows import Row, RunData, unavailable_row

__all__ = ["PythonBackends", "PYTHON_SOLVERS"]

#: --against names served by this module.
PYTHON_SOLVERS = ("daqp", "osqp", "quadprog", "proxsuite")

_BIG = 1e30


def _clamp(v, big=_BIG):
    return np.ascontiguousarray(np.clip(v, -big, big))


class _Backend:
    """One timed solver: ``begin(mode)`` before a pass, ``forget()`` before a cold solve, ``solve(k)``."""

    solver = ""
    setting = ""
    build = "Python"
    warm = True
    note = ""

    def __init__(self, seq):
        self.seq = seq

    @property
    def key(self):
        return f"{self.solver}|{self.setting}|{self.build}"

    def begin(self, mode):
        self.forget()

    def forget(self):
        pass

    def solve(self, k):
        """(z, iterations, own_time_s or nan, ok)."""
        raise NotImplementedError


class _Daqp(_Backend):
    solver = "daqp"
    setting = "defaults"
    note = "persistent daqp.Model; own timer info['solve_time']"

    def __init__(self, seq):
        import daqp

        super().__init__(seq)
        s = seq
        self.sense0 = np.zeros(s.nc, dtype=np.int32)
        self.m = daqp.Model()
        self.m.setup(np.ascontiguousarray(s.qp.H), np.ascontiguousarray(s.f[0]), np.ascontiguousarray(s.qp.Ac),
                     _clamp(s.hi[0]), _clamp(s.lo[0]), self.sense0.copy())
        self.hi = _clamp(s.hi)
        self.lo = _clamp(s.lo)

    def forget(self):
        self.m.update(sense=self.sense0.copy())

    def solve(self, k):
        self.m.update(f=self.seq.f[k], bupper=self.hi[k], blower=self.lo[k])
        x, _, flag, info = self.m.solve()
        return x, info.get("iterations", np.nan), info.get("solve_time", np.nan), flag >= 1


class _Osqp(_Backend):
    solver = "osqp"
    note = "persistent osqp.OSQP with update(); adaptive rho on; own timer update_time + solve_time"

    def __init__(self, seq, eps):
        import osqp
        import scipy.sparse as sp

        super().__init__(seq)
        self.setting = f"eps {eps:g}"
        s = seq
        A = s.qp.Ac if s.nc else np.zeros((1, s.nz))
        self.empty = s.nc == 0
        self.m = osqp.OSQP()
        self.m.setup(P=sp.csc_matrix(np.triu(s.qp.H)), q=s.f[0], A=sp.csc_matrix(A),
                     l=self._l(0), u=self._u(0), verbose=False, eps_abs=eps, eps_rel=eps, polishing=False,
                     warm_starting=True)
        self.x0 = np.zeros(s.nz)
        self.y0 = np.zeros(A.shape[0])

    def _l(self, k):
        return np.array([-np.inf]) if self.empty else self.seq.lo[k]

    def _u(self, k):
        return np.array([np.inf]) if self.empty else self.seq.hi[k]

    def forget(self):
        self.m.warm_start(x=self.x0, y=self.y0)

    def solve(self, k):
        self.m.update(q=self.seq.f[k], l=self._l(k), u=self._u(k))
        res = self.m.solve(raise_error=False)
        info = res.info
        own = float(getattr(info, "solve_time", np.nan)) + float(getattr(info, "update_time", 0.0) or 0.0)
        return res.x, info.iter, own, int(info.status_val) == 1


class _Quadprog(_Backend):
    solver = "quadprog"
    setting = "exact"
    warm = False
    note = "quadprog.solve_qp per call (no warm start, no own timer)"

    def __init__(self, seq):
        import quadprog

        super().__init__(seq)
        self._solve = quadprog.solve_qp
        self.H = np.ascontiguousarray(seq.qp.H)
        self.A = seq.qp.Ac

    def solve(self, k):
        lo, hi = self.seq.lo[k], self.seq.hi[k]
        fl, fh = np.isfinite(lo), np.isfinite(hi)
        G = np.vstack([self.A[fl], -self.A[fh]])
        b = np.concatenate([lo[fl], -hi[fh]])
        try:
            if G.shape[0]:
                out = self._solve(self.H, -self.seq.f[k], np.ascontiguousarray(G.T), b, 0)
            else:
                out = self._solve(self.H, -self.seq.f[k])
        except ValueError:
            return np.full(self.seq.nz, np.nan), np.nan, np.nan, False
        return out[0], float(out[3][0]), np.nan, True


class _Proxsuite(_Backend):
    """A persistent dense ProxQP object, warm-started with its previous result.

    ProxQP factorizes the KKT matrix on the first ``solve()`` after
    ``init``/``update`` in ``WARM_START_WITH_PREVIOUS_RESULT`` mode only if
    its internal ``refactorize`` flag is set; ``init()`` sets it only when that
    mode was already chosen, and every ``update()`` of vectors only clears it
    (proxsuite 0.8.0).  A solve in that mode with no earlier solve behind it
    therefore runs on a factorization that was never computed and kills the
    interpreter (segmentation fault): switching the setting after ``init`` and
    ``init`` -> ``update`` -> ``solve`` both do it.  So every pass starts with
    a cold solve, which factorizes, and a warm pass switches to the previous
    result only after it, when the workspace holds a factorization.

    Cold is ProxQP's default ``EQUALITY_CONSTRAINED_INITIAL_GUESS`` (built
    from the current QP alone).  ``check_duality_gap`` is on: ProxQP's default
    stopping test (primal and dual residuals only) accepts points that still
    carry multipliers on inactive rows, and reports ``PROXQP_SOLVED`` 8e-3
    off the solution after one warm-started iteration on the tank sequence
    (2e-2 cold from ``NO_INITIAL_GUESS``); with the gap test the answers are
    within a few ``eps_abs`` of the reference.
    """

    solver = "proxsuite"
    setting = SETTING = "eps 1e-05, gap check"
    note = ("persistent proxsuite.proxqp.dense.QP; cold = its default equality-constrained initial guess, "
            "warm = WARM_START_WITH_PREVIOUS_RESULT after the first (cold) solve of the pass; "
            "duality-gap stopping test on; own timer info.solve_time")

    def __init__(self, seq):
        import proxsuite

        super().__init__(seq)
        self.px = proxsuite.proxqp
        s = seq
        # proxsuite copies what it is given; contiguous float64 rows spare the binding a conversion per call
        self._g = np.ascontiguousarray(s.f, dtype=float)
        self._l = np.ascontiguousarray(_clamp(s.lo, 1e20), dtype=float)
        self._u = np.ascontiguousarray(_clamp(s.hi, 1e20), dtype=float)
        self._rows = s.nc > 0        # no constraint rows: proxsuite wants None, not empty arrays
        self._warm = False
        self._cold = self.px.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        self.qp = self.px.dense.QP(s.nz, 0, s.nc)
        st = self.qp.settings     # every setting before init(), which reads initial_guess
        st.eps_abs = 1e-5
        st.check_duality_gap = True
        st.compute_timings = True
        st.verbose = False
        st.initial_guess = self._cold
        H = np.ascontiguousarray(s.qp.H, dtype=float)
        if self._rows:
            self.qp.init(H, self._g[0], None, None, np.ascontiguousarray(s.qp.Ac, dtype=float),
                         self._l[0], self._u[0])
        else:
            self.qp.init(H, self._g[0], None, None, None, None, None)

    def begin(self, mode):
        # the first solve of a pass is cold, and it factorizes (see the class doc)
        self._warm = mode == "warm"
        self.qp.settings.initial_guess = self._cold

    def solve(self, k):
        if self._rows:
            self.qp.update(g=self._g[k], l=self._l[k], u=self._u[k])
        else:
            self.qp.update(g=self._g[k])
        self.qp.solve()
        if self._warm:      # a factorization exists now: the next solves may start from this result
            self.qp.settings.initial_guess = self.px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        r = self.qp.results
        ok = r.info.status == self.px.QPSolverOutput.PROXQP_SOLVED
        return np.array(r.x), r.info.iter, float(r.info.solve_time) * 1e-6, ok


class _Qpsolvers(_Backend):
    build = "qpsolvers"
    warm = False
    note = "qpsolvers.solve_qp: the solver is rebuilt on each call"

    def __init__(self, seq, name):
        import qpsolvers

        super().__init__(seq)
        self.qpsolvers = qpsolvers
        self.name = name
        self.solver = f"qpsolvers/{name}"
        self.setting = "defaults"
        self.G = np.vstack([seq.qp.Ac, -seq.qp.Ac])
        self.H = seq.qp.H
        self.sparse = name in ("osqp", "scs", "clarabel", "piqp")
        if self.sparse:
            import scipy.sparse as sp

            self._csc = sp.csc_matrix
            self.H = sp.csc_matrix(self.H)

    def solve(self, k):
        import warnings

        h = np.concatenate([self.seq.hi[k], -self.seq.lo[k]])
        keep = np.isfinite(h)
        G = self._csc(self.G[keep]) if self.sparse else self.G[keep]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            z = self.qpsolvers.solve_qp(self.H, self.seq.f[k], G, h[keep], solver=self.name)
        if z is None:
            return np.full(self.seq.nz, np.nan), np.nan, np.nan, False
        return z, np.nan, np.nan, True


_QPSOLVERS_NAME = {"daqp": "daqp", "osqp": "osqp", "quadprog": "quadprog", "proxsuite": "proxqp"}


class PythonBackends:
    """The selected Python backends on one sequence.

    Parameters
    ----------
    seq : QPSequence
    against : sequence of str
        Names from :data:`PYTHON_SOLVERS` (others are ignored).
    osqp_eps : sequence of float
        OSQP tolerances.
    qpsolvers : bool
        Also time :func:`qpsolvers.solve_qp` for each selected solver it knows.

    Attributes
    ----------
    backends : list
        The timed backends.
    missing : list of Row
        Rows of selected backends that are not installed or failed to set up.
    """

    def __init__(self, seq, against=PYTHON_SOLVERS, osqp_eps=(1e-3, 1e-5), qpsolvers=True):
        self.seq = seq
        self.backends = []
        self.missing = []
        makers = {"daqp": [("defaults", lambda: _Daqp(seq))],
                  "osqp": [(f"eps {e:g}", (lambda e=e: _Osqp(seq, e))) for e in osqp_eps],
                  "quadprog": [("exact", lambda: _Quadprog(seq))],
                  "proxsuite": [(_Proxsuite.SETTING, lambda: _Proxsuite(seq))]}
        for name in against:
            for setting, make in makers.get(name, []):
                self._add(name, setting, "Python", make)
        if qpsolvers:
            try:
                import qpsolvers as qps

                avail = set(qps.available_solvers)
            except ImportError:
                avail = None
            for name in against:
                qname = _QPSOLVERS_NAME.get(name)
                if qname is None:
                    continue
                if avail is None or qname not in avail:
                    self.missing.append(unavailable_row(f"qpsolvers/{qname}", "defaults", "qpsolvers"))
                else:
                    self._add(f"qpsolvers/{qname}", "defaults", "qpsolvers", lambda q=qname: _Qpsolvers(seq, q))

    def _add(self, solver, setting, build, make):
        try:
            self.backends.append(make())
        except ImportError:
            self.missing.append(unavailable_row(solver, setting, build, "not installed"))
        except Exception as exc:  # a backend that cannot set up this QP is a row, not a crash
            self.missing.append(unavailable_row(solver, setting, build, f"not available: {exc}"))

    def templates(self):
        """Empty rows (solver, setting, build, note) of every timed backend, in order."""
        return [Row(b.solver, b.setting, b.build, note=b.note) for b in self.backends]

    def run_once(self):
        """One warm pass (in order) and one cold pass over the sequence, interleaved QP by QP.

        Returns
        -------
        dict
            ``{row key: {"warm": RunData, "cold": RunData}}`` (no ``warm``
            for backends without a warm start).
        """
        seq = self.seq
        K, nz = len(seq), seq.nz
        out = {}
        clock = time.perf_counter_ns
        for mode in ("warm", "cold"):
            active = [b for b in self.backends if mode == "cold" or b.warm]
            if not active:
                continue
            data = {b.key: (np.full(K, np.nan), np.full(K, np.nan), np.full(K, np.nan), np.full((K, nz), np.nan),
                            np.zeros(K, dtype=bool)) for b in active}
            for b in active:
                b.begin(mode)
            n = len(active)
            for k in range(K):
                for j in range(n):
                    b = active[(j + k) % n]   # rotate the order: no backend always runs first
                    if mode == "cold":
                        b.forget()
                    t0 = clock()
                    z, it, own, ok = b.solve(k)
                    t1 = clock()
                    times, iters, owns, Z, oks = data[b.key]
                    times[k] = (t1 - t0) * 1e-9
                    iters[k] = it
                    owns[k] = own
                    Z[k] = z
                    oks[k] = ok
            for b in active:
                times, iters, owns, Z, oks = data[b.key]
                own = owns if np.any(np.isfinite(owns)) else None
                out.setdefault(b.key, {})[mode] = RunData(times, iters, Z, oks, own)
        return out
