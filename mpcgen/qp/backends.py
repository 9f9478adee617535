"""Solving a :class:`~mpcgen.qp.dense.DenseQP` with an installed QP solver.

``make_solver(qp, backend)`` returns a :class:`QPBackend`: ``solve(f, lo, hi,
p)`` is called once per sample, ``forget()`` makes the next solve cold and
``unconstrained(p)`` is the point a failed solve falls back to.  Backends that can keep their set-up between calls
do so (OSQP: one ``osqp.OSQP`` object, updated with ``update(q=, l=, u=)``;
qpsolvers rebuilds its solver on each call, which costs milliseconds):

* ``"quadprog"``: Goldfarb-Idnani, exact (two-sided rows split in two);
* ``"daqp"``: DAQP's own Python entry (exact dual active set);
* ``"osqp"``: persistent OSQP object (ADMM; tolerances 1e-9 here);
* ``"mpcgen"`` (the default): mpcgen's own dense dual active-set solver
  (:mod:`mpcgen.qp`), the reference of the generated C, hot-started from the
  previous active set and factors;
* ``"mpcgen-box"``: mpcgen's bound-row method (:mod:`mpcgen.qp.box`:
  primal-dual active sets on the box rows, an exact range-space dual stage),
  hot-started likewise (the reference of the generated C with ``[solver]
  method = "box"``);
* any other name: :func:`qpsolvers.solve_qp` with that solver.

A backend that is not installed raises :class:`QPBackendError`, whose message
names the pip extra that installs it (the CLI prints it as one line, exit 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..choices import BACKEND_EXTRAS, DEFAULT_QP_BACKEND, QP_BACKENDS
from ..errors import QPBackendError

__all__ = ["QPSolution", "QPBackend", "make_solver", "backend_available", "solve_at", "BACKENDS"]

BACKENDS = QP_BACKENDS


def _missing(name, module=None):
    extra = BACKEND_EXTRAS.get(name)
    how = f"pip install 'mpcgen[{extra}]'" if extra else f"pip install {module or name}"
    return QPBackendError(f"QP backend {name!r} is not installed; install it with {how}, or use the "
                          f"default backend {DEFAULT_QP_BACKEND!r} (mpcgen's own exact solver)")


def _import(name, module):
    try:
        return __import__(module)
    except ImportError:
        raise _missing(name, module) from None


def backend_available(name):
    """Whether the backend ``name`` can be made here (its package is installed)."""
    import importlib.util

    if name in ("mpcgen", "mpcgen-box"):
        return True
    try:
        if name in ("osqp", "quadprog", "daqp"):
            return importlib.util.find_spec(name) is not None
        import qpsolvers
    except ImportError:
        return False
    return name in qpsolvers.available_solvers


@dataclass
class QPSolution:
    """What a backend returns: the minimiser, whether it is solved, and the backend's own details."""

    z: np.ndarray
    solved: bool
    status: str
    iterations: int = 0
    active: object = None


class QPBackend:
    """The protocol of a persistent QP backend for one :class:`~mpcgen.qp.dense.DenseQP`.

    Subclasses implement :meth:`_solve`; ``solve`` is called once per sample
    with the linear term and bounds at the sample's parameter ``p``.
    """

    name = "backend"

    def __init__(self, qp):
        self.qp = qp

    def solve(self, f, lo, hi, p=None):
        """The minimiser at (f, lo, hi); ``p`` lets a parametric backend start from its own x0."""
        return self._solve(np.asarray(f, dtype=float), np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))

    def forget(self):
        """Make the next solve a cold start (backends that keep nothing ignore it)."""

    def unconstrained(self, p):
        """The unconstrained minimiser at p: where a failed solve falls back to."""
        return self.qp.unconstrained(p)

    def _failed(self, status, iterations=0):
        return QPSolution(np.full(self.qp.nz, np.nan), False, status, iterations)


class _Quadprog(QPBackend):
    name = "quadprog"

    def __init__(self, qp):
        super().__init__(qp)
        self._qp_solve = _import("quadprog", "quadprog").solve_qp

    def _solve(self, f, lo, hi):
        Ac, H = self.qp.Ac, self.qp.H
        rows, b = [], []
        for i in range(Ac.shape[0]):
            if lo[i] == hi[i]:
                continue
            if np.isfinite(lo[i]):
                rows.append(Ac[i]); b.append(lo[i])
            if np.isfinite(hi[i]):
                rows.append(-Ac[i]); b.append(-hi[i])
        eq = [i for i in range(Ac.shape[0]) if lo[i] == hi[i]]
        C = np.array([Ac[i] for i in eq] + rows).reshape(-1, H.shape[0])
        bb = np.array([lo[i] for i in eq] + b, dtype=float)
        try:
            z = self._qp_solve(H, -f, C.T, bb, len(eq))[0] if C.shape[0] else self._qp_solve(H, -f)[0]
        except ValueError as exc:
            return self._failed(f"quadprog: {exc}")
        return QPSolution(np.asarray(z), True, "solved")


class _Daqp(QPBackend):
    name = "daqp"

    def __init__(self, qp):
        super().__init__(qp)
        self._daqp = _import("daqp", "daqp")
        self.H = np.ascontiguousarray(qp.H)
        self.Ac = np.ascontiguousarray(qp.Ac)

    def _solve(self, f, lo, hi):
        big = 1e30
        lo = np.where(np.isfinite(lo), lo, -big)
        hi = np.where(np.isfinite(hi), hi, big)
        sense = np.zeros(self.Ac.shape[0], dtype=np.int32)
        x, _, exitflag, info = self._daqp.solve(self.H, f, self.Ac, np.ascontiguousarray(hi),
                                                np.ascontiguousarray(lo), sense, primal_tol=1e-12)
        ok = exitflag >= 1
        return QPSolution(np.asarray(x), bool(ok), "solved" if ok else f"daqp exit flag {exitflag}",
                          int(info.get("iterations", 0)) if isinstance(info, dict) else 0)


class _Osqp(QPBackend):
    """One ``osqp.OSQP`` object, updated with ``update(q=, l=, u=)`` (ADMM; tolerances 1e-9)."""

    name = "osqp"

    def __init__(self, qp):
        import scipy.sparse as sp

        super().__init__(qp)
        osqp = _import("osqp", "osqp")
        A = qp.Ac if qp.nc else np.zeros((1, qp.nz))
        self._empty = qp.nc == 0
        self.m = osqp.OSQP()
        major = int(str(getattr(osqp, "__version__", "1")).split(".")[0])
        polish = {"polishing": True} if major >= 1 else {"polish": True}
        self.m.setup(P=sp.csc_matrix(np.triu(qp.H)), q=np.zeros(qp.nz), A=sp.csc_matrix(A),
                     l=np.full(A.shape[0], -np.inf), u=np.full(A.shape[0], np.inf), verbose=False,
                     eps_abs=1e-9, eps_rel=1e-9, max_iter=200000, **polish)
        self._kw = {"raise_error": False} if major >= 1 else {}

    def _solve(self, f, lo, hi):
        if self._empty:
            lo, hi = np.array([-np.inf]), np.array([np.inf])
        self.m.update(q=f, l=lo, u=hi)
        res = self.m.solve(**self._kw)
        status = str(res.info.status)
        ok = "solved" in status.lower() and "inaccurate" not in status.lower()
        return QPSolution(np.asarray(res.x, dtype=float), ok, status, int(res.info.iter))


class _Mpcgen(QPBackend):
    """mpcgen.qp, parametric and hot-started: what the generated C does, step for step.

    ``x0 = -(K p + k0)`` with ``K = H⁻¹F``, ``k0 = H⁻¹f0`` computed once
    (:meth:`~mpcgen.qp.dense.DenseQP.parametric_solution`), and every solve
    starts from the active set and factors of the previous one
    (``keep=True``); :meth:`forget` makes the next solve cold.
    """

    name = "mpcgen"

    def __init__(self, qp, hot=True):
        super().__init__(qp)
        self.ws, self._run = self._method(qp)
        self.K, self.k0 = qp.parametric_solution()
        self.hot = bool(hot)

    @staticmethod
    def _method(qp):
        """The workspace and the solve function (called as ``run(ws, f=, lo=, hi=, x0=, keep=True)``)."""
        from .solver import QPWorkspace, solve

        return QPWorkspace(qp.H, qp.Ac), solve

    def forget(self):
        """Make the next solve a cold start."""
        self.ws.forget()

    def unconstrained(self, p):
        """The unconstrained minimiser ``-(K p + k0)``, as the generated C computes its x0."""
        return -(self.K @ np.asarray(p, dtype=float) + self.k0)

    def solve(self, f, lo, hi, p=None):
        x0 = None if p is None else self.unconstrained(p)
        res = self._run(self.ws, f=f, lo=lo, hi=hi, x0=x0, keep=self.hot)
        ok = int(res.status) == 0
        return QPSolution(np.asarray(res.x) if res.x is not None else np.full(self.ws.n, np.nan), ok,
                          res.status.name.lower(), res.iterations, res.active)


class _MpcgenBox(_Mpcgen):
    """mpcgen.qp.box, parametric and hot-started like :class:`_Mpcgen`: ``x0 = -(K p + k0)`` and the final
    working set and factor of the previous solve (:meth:`forget` makes the next solve cold).

    The reference of the generated C with ``[solver] method = "box"``, so with ``p`` given it forms x0 and
    the bounds in the C's order of operations, bit for bit (the PDAS stage's working-set choices can
    turn on the last bit of a bound or of x0): ``x0 = -k0 - K[:, 0] p[0] - K[:, 1] p[1] - ...``, and each
    bound ``s + l0`` with ``s`` the sum of a row of L (U) over its nonzeros in column order (a row
    without nonzeros: ``l0``), then the rate/amplitude relaxation of :meth:`DenseQP.bounds_at`.
    """

    name = "mpcgen-box"

    def __init__(self, qp, hot=True):
        super().__init__(qp, hot)
        L, U = (np.asarray(M, dtype=float).reshape(qp.nc, -1) for M in (qp.L, qp.U))
        self._rows = [[(np.flatnonzero(row), row[np.flatnonzero(row)]) for row in M] for M in (L, U)]
        self._K_cols = np.asarray(self.K, dtype=float).reshape(qp.nz, -1)
        self._k0 = np.asarray(self.k0, dtype=float).reshape(-1)

    @staticmethod
    def _method(qp):
        from .box import BoxQPWorkspace, solve_box

        return BoxQPWorkspace(qp.H, qp.Ac), solve_box

    def unconstrained(self, p):
        """``-(K p + k0)`` summed as the generated C sums it (column by column)."""
        p = np.asarray(p, dtype=float).reshape(-1)
        x = -self._k0
        for j in range(p.size):
            x = x - self._K_cols[:, j] * p[j]
        return x

    def _bounds(self, p):
        """The row bounds at p as the generated C forms them (see the class)."""
        p = np.asarray(p, dtype=float).reshape(-1)
        out = []
        for rows, const in zip(self._rows, (self.qp.l0, self.qp.u0)):
            b = np.array(const, dtype=float, copy=True)
            for i, (cols, vals) in enumerate(rows):
                if cols.size:
                    s = 0.0
                    for c, v in zip(cols, vals):
                        s += float(v) * float(p[c])
                    b[i] = s + b[i]
            out.append(b)
        lo, hi = out
        for i, j in self.qp.rate_amplitude_pairs:
            if lo[i] > hi[j]:
                lo[i] = hi[j]
            if hi[i] < lo[j]:
                hi[i] = lo[j]
        return lo, hi

    def solve(self, f, lo, hi, p=None):
        if p is not None and self.qp.nc:
            lo, hi = self._bounds(p)
        return super().solve(f, lo, hi, p=p)


class _Qpsolvers(QPBackend):
    """:func:`qpsolvers.solve_qp` with a named solver (rebuilt on each call)."""

    def __init__(self, qp, name):
        super().__init__(qp)
        qpsolvers = _import(name, "qpsolvers")
        if name not in qpsolvers.available_solvers:
            if name in BACKEND_EXTRAS:
                raise _missing(name)
            raise QPBackendError(f"QP backend {name!r} is unknown or not installed; installed: "
                                 f"{', '.join(sorted(set(BACKENDS) | set(qpsolvers.available_solvers)))}")
        self.qpsolvers = qpsolvers
        self.name = name

    def _solve(self, f, lo, hi):
        G = np.vstack([self.qp.Ac, -self.qp.Ac])
        h = np.concatenate([hi, -lo])
        keep = np.isfinite(h)
        z = self.qpsolvers.solve_qp(self.qp.H, f, G[keep], h[keep], solver=self.name)
        return self._failed("failed") if z is None else QPSolution(np.asarray(z), True, "solved")


_BACKENDS = {"quadprog": _Quadprog, "daqp": _Daqp, "osqp": _Osqp, "mpcgen": _Mpcgen, "mpcgen-box": _MpcgenBox}


def make_solver(qp, backend=DEFAULT_QP_BACKEND, hot=True):
    """A persistent :class:`QPBackend` for a DenseQP.

    Parameters
    ----------
    qp : DenseQP
    backend : str
        ``"mpcgen"`` (default), ``"mpcgen-box"``, ``"quadprog"``, ``"daqp"``, ``"osqp"`` or any qpsolvers
        solver name.
    hot : bool
        mpcgen's backends: start every solve from the previous one's active set (``False``: cold, every
        solve from the unconstrained minimiser, as a certified generated solver does); the other
        backends ignore it.

    Raises
    ------
    QPBackendError
        The backend is not installed (the message names the pip extra).
    """
    cls = _BACKENDS.get(backend)
    if cls is not None and issubclass(cls, _Mpcgen):
        return cls(qp, hot)
    return cls(qp) if cls is not None else _Qpsolvers(qp, backend)


def solve_at(qp, solver, p):
    """Solve a DenseQP at p with a persistent backend: the controllers' one solve path.

    Rate/amplitude conflicts are relaxed first (:meth:`DenseQP.bounds_at`,
    amplitude bounds win); if the backend fails, the backend's unconstrained
    minimiser is returned (the callers clamp the applied input to the first
    move's rate bounds and then to the amplitude bounds,
    :meth:`~mpcgen.qp.rows.Constraints.clip_fallback`).

    Returns
    -------
    z : ndarray
    info : dict
        ``status``, ``iterations``, ``solved``, ``rate_relaxed``, ``active``
        (rows within 1e-8 of a bound).
    """
    _, f, _, _, _ = qp.at(p)
    lo, hi, relaxed = qp.bounds_at(p)
    sol = solver.solve(f, lo, hi, p=p)
    z = sol.z if sol.solved and np.all(np.isfinite(sol.z)) else solver.unconstrained(p)
    Az = qp.Ac @ z
    active = int(np.sum((np.abs(Az - lo) < 1e-8) | (np.abs(Az - hi) < 1e-8)))
    return z, {"status": sol.status, "iterations": sol.iterations, "solved": sol.solved,
               "rate_relaxed": relaxed, "active": active}
