"""The closed-loop sequence of QP parameters of a problem, with reference solutions.

:func:`record_parameters` runs a problem's scenario
(:func:`mpcgen.app.scenario.run_problem`) with the controller's ``solve_qp``
wrapped on the instance, so every parameter vector p the controller solves
at is recorded in order; that order is what a warm-started solver sees on
the target.  :func:`qp_sequence` turns the parameters into the QP data each
solver receives, (f, lo, hi) = ``qp.at(p)`` with the amplitude-over-rate
relaxation of the controllers applied, and adds the reference solution of
each QP (DAQP at primal_tol 1e-12 where it exits optimal, flag 1; quadprog
otherwise or where DAQP is absent)
and the unconstrained minimiser z = K p + k (the floor every solver is
measured against).
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass, field

import numpy as np

from ..errors import MpcgenError, NoQPError

__all__ = ["QPSequence", "record_run", "record_parameters", "qp_sequence", "problem_sequence", "reference_solutions", "active_rows",
           "unconstrained_gain", "NoQPError"]

_BIG = 1e30


@dataclass
class QPSequence:
    """The QPs of one closed loop, in the order the controller solved them.

    Attributes
    ----------
    name : str
        The problem's name.
    qp : DenseQP
    P : ndarray (K, np)
        Parameters.
    f : ndarray (K, nz)
    lo, hi : ndarray (K, nc)
        Bounds after the rate/amplitude relaxation (may hold +-inf).
    z_ref : ndarray (K, nz)
        Reference solutions.
    reference : str
        Which solver gave them.
    gain, offset : ndarray
        The unconstrained minimiser is ``gain @ p + offset``.
    z_unc : ndarray (K, nz)
    active : ndarray (K,) of int
        Rows of the reference solution within 1e-8 of a bound, not counting
        ``slack >= 0`` rows (a slack at zero bounds nothing).
    relaxed : ndarray (K,) of bool
        Whether the rate/amplitude relaxation changed a bound.
    source : str
        Where the sequence came from (the problem file).
    """

    name: str
    qp: object
    P: np.ndarray
    f: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    z_ref: np.ndarray
    reference: str
    gain: np.ndarray
    offset: np.ndarray
    z_unc: np.ndarray
    active: np.ndarray
    relaxed: np.ndarray
    source: str = ""
    info: dict = field(default_factory=dict)

    def __len__(self):
        return self.P.shape[0]

    @property
    def nz(self):
        """Decision variables."""
        return self.qp.nz

    @property
    def nc(self):
        """Constraint rows."""
        return self.qp.nc

    @property
    def np(self):
        """Parameters."""
        return self.qp.np

    def summary(self):
        """Sizes and active-set counts, for the report."""
        return {"name": self.name, "source": self.source, "K": len(self), "nz": self.nz, "nc": self.nc,
                "np": self.np, "reference": self.reference,
                "active_max": int(self.active.max()) if len(self) else 0,
                "active_median": float(np.median(self.active)) if len(self) else 0.0,
                "samples_with_active": int(np.sum(self.active > 0)),
                "relaxed": int(np.sum(self.relaxed)),
                "z_scale": float(np.max(np.abs(self.z_ref))) if self.z_ref.size else 0.0,
                "cond_H": float(np.linalg.cond(self.qp.H)), **self.info}


def _flush_c_stdio():
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _silence_stdout():
    """Discard C-level stdout (a backend's printf) during the run, so --json output stays clean."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, ValueError, OSError):
        yield
        return
    sys.stdout.flush()
    _flush_c_stdio()
    saved = os.dup(fd)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, fd)
    os.close(null)
    try:
        yield
    finally:
        _flush_c_stdio()
        os.dup2(saved, fd)
        os.close(saved)


def _qp_controller(ctrl):
    qp = getattr(ctrl, "qp", None)
    if qp is None or not hasattr(qp, "at"):
        raise NoQPError(f"{type(ctrl).__name__} solves no QP (give the problem [constraints] and an ogpc, "
                        "clarke or mpc controller)")
    return ctrl, qp


@contextlib.contextmanager
def _recording(ctrl, store):
    """Record every p the controller solves at: ``solve_qp`` wrapped on the instance for the run."""
    if not callable(getattr(ctrl, "solve_qp", None)):
        raise NoQPError(f"{type(ctrl).__name__} has no solve_qp(p) to record")
    inner = ctrl.solve_qp

    def solve_qp(p):
        store.append(np.array(p, dtype=float).reshape(-1))
        return inner(p)

    ctrl.solve_qp = solve_qp
    try:
        yield
    finally:
        del ctrl.solve_qp


def record_run(ctrl, run):
    """Call ``run()`` (a closed loop of ``ctrl``) and return the QP parameters it solved at, in order.

    Returns
    -------
    ndarray (K, np)
    """
    ctrl, qp = _qp_controller(ctrl)
    store = []
    with _recording(ctrl, store), _silence_stdout():
        run()
    if not store:
        raise NoQPError(f"the closed loop of {type(ctrl).__name__} solved no QP")
    return np.array(store).reshape(len(store), qp.np)


def record_parameters(built, steps=None):
    """Run the problem's scenario and return the QP parameters in the order they were solved.

    Parameters
    ----------
    built : BuiltProblem
    steps : int, optional
        Override the scenario's number of samples.

    Returns
    -------
    ndarray (K, np)
    """
    from ..app.scenario import run_problem

    try:
        return record_run(built.controller, lambda: run_problem(built, steps))
    except NoQPError as exc:
        raise NoQPError(f"{built.path}: {exc}") from None


def unconstrained_gain(qp):
    """(gain, offset) with argmin of the unconstrained QP = gain @ p + offset."""
    Hinv_F = np.linalg.solve(qp.H, np.column_stack([qp.F, qp.f0]))
    return -Hinv_F[:, :-1], -Hinv_F[:, -1]


def _slack_rows(qp):
    """Rows that only say ``slack >= 0`` (:attr:`mpcgen.qp.dense.RowKind.SLACK`)."""
    from ..qp.dense import RowKind

    kinds = getattr(qp, "row_kinds", None)
    if kinds is None or len(kinds) != qp.nc:
        return np.zeros(qp.nc, dtype=bool)
    return np.array([RowKind(k) == RowKind.SLACK for k in kinds], dtype=bool)


def active_rows(qp, z, lo, hi, tol=1e-8):
    """Mask of the rows of ``qp`` within ``tol`` (relative) of a bound at ``z``."""
    Az = qp.Ac @ z
    scale = np.maximum(1.0, np.abs(Az))
    return (np.abs(Az - lo) <= tol * scale) | (np.abs(Az - hi) <= tol * scale)


def _active(qp, z, lo, hi, tol=1e-8):
    """Active rows at ``z`` that bound something: a slack at zero (``slack >= 0`` active, the soft bound
    not violated) is not an active bound."""
    return int(np.sum(active_rows(qp, z, lo, hi, tol) & ~_slack_rows(qp)))


def reference_solutions(qp, f, lo, hi):
    """The exact solution of every QP: DAQP at primal_tol 1e-12 where it exits with flag 1 (optimal),
    quadprog otherwise (DAQP's flag 4, "solved with constraint violation", is not a reference).

    Returns
    -------
    z : ndarray (K, nz)
    which : str
    """
    K = f.shape[0]
    z = np.full((K, qp.nz), np.nan)
    used = {"daqp": 0, "quadprog": 0}
    try:
        import daqp
    except ImportError:
        daqp = None
    H = np.ascontiguousarray(qp.H)
    A = np.ascontiguousarray(qp.Ac)
    sense = np.zeros(qp.nc, dtype=np.int32)
    quad = None
    for k in range(K):
        if daqp is not None:
            x, _, flag, _ = daqp.solve(H, np.ascontiguousarray(f[k]), A,
                                       np.ascontiguousarray(np.minimum(hi[k], _BIG)),
                                       np.ascontiguousarray(np.maximum(lo[k], -_BIG)), sense, primal_tol=1e-12)
            if flag == 1 and np.all(np.isfinite(x)):     # 2 soft optimal, 4 solved with violation: no reference
                z[k] = x
                used["daqp"] += 1
                continue
        if quad is None:
            from ..qp.backends import make_solver

            quad = make_solver(qp, "quadprog")
        sol = quad.solve(f[k], lo[k], hi[k])
        if sol.solved:
            z[k] = sol.z
            used["quadprog"] += 1
    parts = []
    if used["daqp"]:
        parts.append("daqp (primal_tol 1e-12)" + (f" for {used['daqp']} of {K}" if used["daqp"] < K else ""))
    if used["quadprog"]:
        parts.append("quadprog" + (f" for {used['quadprog']} of {K}" if used["quadprog"] < K else ""))
    if not np.all(np.isfinite(z)):
        bad = int(np.argmax(~np.all(np.isfinite(z), axis=1)))
        raise MpcgenError(f"no reference solution for QP {bad} of the sequence (infeasible?)")
    return z, ", ".join(parts)


def qp_sequence(qp, P, name="", source=""):
    """The QP data, reference and unconstrained solutions of a parameter sequence.

    Parameters
    ----------
    qp : DenseQP
    P : array_like (K, np)
    name, source : str
        For the report.

    Returns
    -------
    QPSequence
    """
    P = np.atleast_2d(np.asarray(P, dtype=float))
    K = P.shape[0]
    f = np.zeros((K, qp.nz))
    lo = np.zeros((K, qp.nc))
    hi = np.zeros((K, qp.nc))
    relaxed = np.zeros(K, dtype=bool)
    for k in range(K):
        _, fk, _, _, _ = qp.at(P[k])
        lk, hk, relaxed[k] = qp.bounds_at(P[k])
        f[k], lo[k], hi[k] = fk, lk, hk
    z_ref, which = reference_solutions(qp, f, lo, hi)
    gain, offset = unconstrained_gain(qp)
    z_unc = P @ gain.T + offset
    active = np.array([_active(qp, z_ref[k], lo[k], hi[k]) for k in range(K)], dtype=int)
    return QPSequence(name, qp, P, f, lo, hi, z_ref, which, gain, offset, z_unc, active, relaxed, str(source))


def problem_sequence(path, steps=None):
    """Build a problem file and record its closed-loop QP sequence.

    Returns
    -------
    built : BuiltProblem
    seq : QPSequence
    """
    from ..app.problem import build, load_problem

    built = build(load_problem(path))
    P = record_parameters(built, steps)
    return built, qp_sequence(built.controller.qp, P, built.name, str(path))
