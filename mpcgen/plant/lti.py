"""Linear time-invariant systems: continuous and discrete state space.

:class:`ContinuousLTI` and :class:`DiscreteLTI` hold ``A, B, C, D`` and the
disturbance input matrix ``E`` (and ``Dw``, its direct feed-through to the
outputs) with the names of states, inputs, disturbances and outputs carried
along.  They convert to ``control.StateSpace`` and ``scipy.signal`` objects;
analyses that python-control or scipy already do well (transfer functions,
controllability matrices, discretisation) are delegated to them.

Formulas from the textbook of Kosaka 2015 (Kosaka 2015) are cited by equation
number: G(s) = C(sI - A)^-1 B + D (eq 1.12), the controllable canonical form
(eqs 1.18-1.32, including the case n = k of eqs 1.31-1.32).  Note that the
similarity transform as printed there, C̄ = C A T⁻¹ (eq 1.16), is a misprint:
the output matrix of x̄ = T x is C T⁻¹ (y = C x = C T⁻¹ x̄); mpcgen uses the
latter (see :func:`similarity_transform`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
import scipy.signal as ssig

from ..choices import DISCRETIZATION_METHODS, METHOD_ALIASES
from ..errors import DimensionError, LTIError
from ..normalize import as_matrix
from .delay import ShiftRegisters

__all__ = [
    "ContinuousLTI", "DiscreteLTI", "ss", "as_lti", "as_discrete_lti", "discretize", "DISCRETIZATION_METHODS",
    "METHOD_ALIASES", "controllable_canonical", "similarity_transform", "tf_to_ss", "ss_to_tf",
    "undelayed_part", "delayed_discrete",
]



def _names(names, n, prefix, what):
    if names is None:
        return tuple(f"{prefix}{i + 1}" if n > 1 else prefix for i in range(n))
    names = tuple(str(s) for s in names)
    if len(names) != n:
        raise DimensionError(f"{what} has {len(names)} names, expected {n}")
    return names


def _units(units, n, what):
    if units is None:
        return ("",) * n
    units = tuple(str(s) for s in units)
    if len(units) != n:
        raise DimensionError(f"{what} has {len(units)} entries, expected {n}")
    return units


class _LTI:
    """Shared state-space container; see ContinuousLTI and DiscreteLTI."""

    continuous = True

    def __init__(self, A, B, C, D=None, E=None, Dw=None, *, state_names=None, input_names=None,
                 output_names=None, disturbance_names=None, op=None, state_units=None, input_units=None,
                 output_units=None, disturbance_units=None, time_unit="s"):
        A = as_matrix(A, "A")
        n = A.shape[0]
        if A.shape != (n, n):
            raise DimensionError(f"A must be square, got shape {A.shape}")
        B = as_matrix(B, "B", rows=n)
        m = B.shape[1]
        C = as_matrix(C, "C", cols=n, rows=None if np.ndim(C) != 1 else 1)
        p = C.shape[0]
        D = np.zeros((p, m)) if D is None else as_matrix(D, "D", rows=p, cols=m)
        E = np.zeros((n, 0)) if E is None else as_matrix(E, "E", rows=n)
        nw = E.shape[1]
        Dw = np.zeros((p, nw)) if Dw is None else as_matrix(Dw, "Dw", rows=p, cols=nw)
        self.A, self.B, self.C, self.D, self.E, self.Dw = A, B, C, D, E, Dw
        self.state_names = _names(state_names, n, "x", "state_names")
        self.input_names = _names(input_names, m, "u", "input_names")
        self.output_names = _names(output_names, p, "y", "output_names")
        self.disturbance_names = _names(disturbance_names, nw, "w", "disturbance_names")
        self.state_units = _units(state_units, n, "state_units")
        self.input_units = _units(input_units, m, "input_units")
        self.output_units = _units(output_units, p, "output_units")
        self.disturbance_units = _units(disturbance_units, nw, "disturbance_units")
        if not isinstance(time_unit, str) or not time_unit.strip():
            raise LTIError(f"time_unit must be a non-empty string, got {time_unit!r}")
        self.time_unit = time_unit
        self.op = op

    # sizes
    @property
    def nx(self):
        """Number of states."""
        return self.A.shape[0]

    @property
    def nu(self):
        """Number of inputs."""
        return self.B.shape[1]

    @property
    def ny(self):
        """Number of outputs."""
        return self.C.shape[0]

    @property
    def nw(self):
        """Number of disturbance inputs."""
        return self.E.shape[1]

    def _kw(self):
        return dict(state_names=self.state_names, input_names=self.input_names,
                    output_names=self.output_names, disturbance_names=self.disturbance_names, op=self.op,
                    state_units=self.state_units, input_units=self.input_units, output_units=self.output_units,
                    disturbance_units=self.disturbance_units, time_unit=self.time_unit)

    # analyses
    def poles(self):
        """Eigenvalues of A."""
        return np.linalg.eigvals(self.A)

    def zeros(self):
        """Finite transmission zeros (square systems: generalised eigenvalues of the Rosenbrock pencil).

        Returns
        -------
        ndarray
            The finite zeros, sorted by real part.
        """
        n, m, p = self.nx, self.nu, self.ny
        if m != p:
            import control

            try:
                return np.sort_complex(np.asarray(control.ss(self.A, self.B, self.C, self.D).zeros()))
            except NotImplementedError:  # python-control needs slycot for non-square systems
                raise LTIError(f"zeros of a non-square system ({m} inputs, {p} outputs) need slycot, "
                               "which is not installed") from None
        M = np.block([[self.A, self.B], [self.C, self.D]])
        N = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((p, n)), np.zeros((p, m))]])
        vals = sla.eigvals(M, N)
        vals = vals[np.isfinite(vals)]
        vals = vals[np.abs(vals) < 1e12]
        return np.sort_complex(vals)

    def controllability_matrix(self):
        """[B, AB, ..., A^(n-1) B] (python-control's ``ctrb``)."""
        import control

        return np.asarray(control.ctrb(self.A, self.B))

    def observability_matrix(self):
        """[C; CA; ...; C A^(n-1)] (python-control's ``obsv``)."""
        import control

        return np.asarray(control.obsv(self.A, self.C))

    @staticmethod
    def _rank(M, rtol):
        s = np.linalg.svd(M, compute_uv=False)
        return int(np.sum(s > rtol * max(s[0], 1e-300))) if s.size else 0

    def controllability_rank(self, rtol=1e-9):
        """Rank of the controllability matrix, singular values below ``rtol * s_max`` discarded."""
        return self._rank(self.controllability_matrix(), rtol)

    def observability_rank(self, rtol=1e-9):
        """Rank of the observability matrix, singular values below ``rtol * s_max`` discarded."""
        return self._rank(self.observability_matrix(), rtol)

    def is_controllable(self, rtol=1e-9):
        """Whether the controllability matrix has full rank."""
        return self.controllability_rank(rtol) == self.nx

    def is_observable(self, rtol=1e-9):
        """Whether the observability matrix has full rank."""
        return self.observability_rank(rtol) == self.nx

    def markov(self, j):
        """C A^(j-1) B for j >= 1 (D for j = 0)."""
        if j == 0:
            return self.D.copy()
        return self.C @ np.linalg.matrix_power(self.A, j - 1) @ self.B

    def relative_degree(self, jmax=None, rtol=1e-12):
        """The smallest j >= 0 with a nonzero Markov parameter (D for j = 0, C A^(j-1) B for j >= 1).

        For a discrete system this is the delay d of the predictive controllers
        (Kobayashi et al. 1999, section 2.1).  Entries below ``rtol`` times the scale of the
        system count as zero.

        Raises
        ------
        LTIError
            If every Markov parameter up to ``jmax`` (default ``nx``) is zero.
        """
        jmax = self.nx if jmax is None else jmax
        if np.abs(self.D).max(initial=0.0) > rtol * max(1.0, np.abs(self.D).max(initial=0.0)):
            return 0
        nA, nB, nC = (np.linalg.norm(M, 2) if M.size else 0.0 for M in (self.A, self.B, self.C))
        for j in range(1, jmax + 1):
            scale = nC * nB * max(nA, 1e-300) ** (j - 1)
            if np.abs(self.markov(j)).max(initial=0.0) > rtol * max(scale, 1e-300):
                return j
        raise LTIError(f"every Markov parameter C A^(j-1) B up to j = {jmax} is zero: the input does not reach the output")

    def structure_report(self, rtol=1e-9):
        """A dict of the properties later stages check (controllability, observability, ...)."""
        return {
            "controllable": self.is_controllable(rtol), "observable": self.is_observable(rtol),
            "controllability_rank": self.controllability_rank(rtol),
            "observability_rank": self.observability_rank(rtol), "nx": self.nx,
        }

    # conversions
    def to_control(self):
        """This system as a ``control.StateSpace`` (inputs u only; E is dropped)."""
        import control

        dt = 0 if self.continuous else self.Ts
        return control.ss(self.A, self.B, self.C, self.D, dt, inputs=list(self.input_names),
                          outputs=list(self.output_names), states=list(self.state_names))

    def to_scipy(self):
        """This system as a ``scipy.signal.StateSpace`` (continuous or discrete)."""
        if self.continuous:
            return ssig.StateSpace(self.A, self.B, self.C, self.D)
        return ssig.StateSpace(self.A, self.B, self.C, self.D, dt=self.Ts)

    def tf(self, output=0, input=0):
        """Transfer function from one input to one output as (num, den) coefficient arrays.

        Coefficients are in descending powers of s (or z), den monic; uses
        ``scipy.signal.ss2tf`` (G(s) = C(sI - A)^-1 B + D, Kosaka 2015 eq 1.12).
        """
        return ss_to_tf(self.A, self.B[:, [input]], self.C[[output], :], self.D[[output]][:, [input]])

    def as_dict(self):
        """Matrices and names as plain lists (for JSON)."""
        d = {
            "states": list(self.state_names), "inputs": list(self.input_names),
            "disturbances": list(self.disturbance_names), "outputs": list(self.output_names),
            # + 0.0 turns -0.0 into 0.0
            "A": (self.A + 0.0).tolist(), "B": (self.B + 0.0).tolist(), "C": (self.C + 0.0).tolist(),
            "D": (self.D + 0.0).tolist(), "E": (self.E + 0.0).tolist(),
        }
        return d


class ContinuousLTI(_LTI):
    """Continuous-time state space dx/dt = A x + B u + E w, y = C x + D u + Dw w.

    Parameters
    ----------
    A, B, C : array_like
        State, input and output matrices (n x n, n x m, p x n).
    D : array_like, optional
        Feed-through (p x m), zeros by default.
    E : array_like, optional
        Disturbance input matrix (n x nw), none by default.
    Dw : array_like, optional
        Disturbance feed-through (p x nw), zeros by default.
    state_names, input_names, output_names, disturbance_names : sequence of str, optional
        Names carried along to derived systems.
    op : OperatingPoint, optional
        The point the system was linearised at (the values the deviations of
        x, u, w and y are taken from).
    state_units, input_units, output_units, disturbance_units : sequence of str, optional
        Units of the channels ("" by default), carried along to derived systems.
    time_unit : str, optional
        The unit of time ("s" by default): of Ts, and the rates of A, B, E are per it.
    input_delays : sequence of InputDelay, optional
        Dead times of the inputs (a linearised model that declares them,
        :mod:`mpcgen.plant.delay`); ``B_delayed`` and ``D_delayed`` then hold,
        one column per delay, the parts of ``B`` and ``D`` that arrive late.
        ``B`` and ``D`` stay the delay-free totals (poles, DC gain and the
        rational part of the transfer functions are the delay-free model's);
        :meth:`discretize` turns the delays into exact shift-register states.
    B_delayed, D_delayed : array_like, optional
        The delayed columns (n x k and p x k for k delays).
    """

    continuous = True
    Ts = None

    def __init__(self, A, B, C, D=None, E=None, Dw=None, *, input_delays=(), B_delayed=None, D_delayed=None,
                 **kw):
        super().__init__(A, B, C, D, E, Dw, **kw)
        self.input_delays = tuple(input_delays)
        k = len(self.input_delays)
        self.B_delayed = np.zeros((self.nx, k)) if B_delayed is None else as_matrix(B_delayed, "B_delayed",
                                                                                     rows=self.nx, cols=k)
        self.D_delayed = np.zeros((self.ny, k)) if D_delayed is None else as_matrix(D_delayed, "D_delayed",
                                                                                     rows=self.ny, cols=k)
        for d in self.input_delays:
            if d.input not in self.input_names:
                raise LTIError(f"input_delays: {d.name} delays {d.input!r}, which is not an input "
                               f"({', '.join(self.input_names)})")

    def as_dict(self):
        """Matrices and names as plain lists (for JSON), with the input dead times when there are any."""
        d = super().as_dict()
        if self.input_delays:
            d["input_delays"] = [{"name": e.name, "input": e.input, "time": e.time} for e in self.input_delays]
            d["B_delayed"] = (self.B_delayed + 0.0).tolist()
            d["D_delayed"] = (self.D_delayed + 0.0).tolist()
        return d

    def discretize(self, Ts, method="zoh", prewarp=None):
        """Discretise; see :func:`discretize`."""
        return discretize(self, Ts, method, prewarp)

    def dc_gain(self):
        """Steady-state gain -C A^-1 B + D."""
        return -self.C @ np.linalg.solve(self.A, self.B) + self.D

    def is_stable(self):
        """Whether every eigenvalue of A has a negative real part."""
        return bool(np.all(self.poles().real < 0))

    def __repr__(self):
        return f"ContinuousLTI(nx={self.nx}, nu={self.nu}, ny={self.ny}, nw={self.nw})"


class DiscreteLTI(_LTI):
    """Discrete-time state space x+ = A x + B u + E w, y = C x + D u + Dw w.

    Parameters
    ----------
    A, B, C, D, E, Dw : array_like
        As for :class:`ContinuousLTI`.
    Ts : float
        Sampling time (> 0).
    method : str, optional
        How it was obtained from a continuous system (``None`` if given as discrete).
    """

    continuous = False
    #: The :class:`~mpcgen.plant.delay.ShiftRegisters` of a system made from delayed inputs (the last
    #: ``registers.count`` states), None otherwise.
    registers = None

    def __init__(self, A, B, C, D=None, E=None, Dw=None, *, Ts, method=None, **kw):
        super().__init__(A, B, C, D, E, Dw, **kw)
        if not (isinstance(Ts, (int, float, np.integer, np.floating)) and math.isfinite(Ts) and Ts > 0):
            raise LTIError(f"Ts must be a positive number, got {Ts!r}")
        self.Ts = float(Ts)
        self.method = method

    def delay(self, jmax=None):
        """The delay d >= 1: the smallest j with C A^(j-1) B != 0 (Kobayashi et al. 1999, section 2.1).

        A nonzero D (direct feed-through) is ignored: the predictive laws of
        Kobayashi et al. 1999 and Yanou et al. assume strictly proper plants.  ``jmax`` (default
        ``nx``) bounds the search; :class:`LTIError` when nothing is found.
        """
        return DiscreteLTI(self.A, self.B, self.C, Ts=self.Ts).relative_degree(jmax)

    def dc_gain(self):
        """Steady-state gain C (I - A)^-1 B + D."""
        return self.C @ np.linalg.solve(np.eye(self.nx) - self.A, self.B) + self.D

    def is_stable(self):
        """Whether every eigenvalue of A lies strictly inside the unit circle."""
        return bool(np.all(np.abs(self.poles()) < 1))

    def as_dict(self):
        """Matrices, names, Ts and method as plain lists (for JSON)."""
        d = super().as_dict()
        d["Ts"] = self.Ts
        d["method"] = self.method
        return d

    def __repr__(self):
        return f"DiscreteLTI(nx={self.nx}, nu={self.nu}, ny={self.ny}, nw={self.nw}, Ts={self.Ts:g})"


def ss(A, B=None, C=None, D=None, Ts=None, **kw):
    """Make a :class:`ContinuousLTI` (``Ts=None``) or :class:`DiscreteLTI`.

    Parameters
    ----------
    A : array_like or system
        The state matrix; or a whole system, converted by :func:`as_lti` (then B, C, D are not given):
        a python-control ``StateSpace`` or ``TransferFunction``, a ``scipy.signal`` ``lti`` or ``dlti``.
    B, C : array_like
        Input and output matrices (with a matrix ``A``).
    D : array_like, optional
        Feed-through, zeros by default.
    Ts : float, optional
        Sampling time: a discrete system.
    **kw
        Names, units, ``op``, ``time_unit`` (see :class:`ContinuousLTI`).

    Returns
    -------
    ContinuousLTI or DiscreteLTI
    """
    if B is None and C is None and D is None and _is_system(A):
        return as_lti(A, Ts, **kw)
    if B is None or C is None:
        raise LTIError(f"ss needs A, B and C (or one system object), got a {type(A).__name__} and "
                       f"B = {'missing' if B is None else 'given'}, C = {'missing' if C is None else 'given'}")
    if Ts is None:
        return ContinuousLTI(A, B, C, D, **kw)
    return DiscreteLTI(A, B, C, D, Ts=Ts, **kw)


def _is_system(obj):
    """Whether ``obj`` is a system :func:`as_lti` converts (mpcgen's own, python-control's or scipy's)."""
    if isinstance(obj, (_LTI, ssig.lti, ssig.dlti)):
        return True
    module = type(obj).__module__ or ""
    return module.split(".")[0] == "control" and hasattr(obj, "dt")


def _labels(labels):
    """python-control's signal names when they are the user's (identifiers), else None (mpcgen's defaults)."""
    labels = list(labels or [])
    return tuple(labels) if labels and all(isinstance(n, str) and n.isidentifier() for n in labels) else None


def _siso_tf_matrices(num, den, what):
    num = np.atleast_1d(np.squeeze(np.asarray(num, dtype=float)))
    den = np.atleast_1d(np.squeeze(np.asarray(den, dtype=float)))
    if num.ndim != 1 or den.ndim != 1:
        raise LTIError(f"{what}: expected a SISO transfer function")
    A, B, C, D = controllable_canonical(num, den)
    return A, B, C, D


def as_lti(sys, Ts=None, *, what="system", **kw):
    """A system of mpcgen, python-control or scipy as a :class:`ContinuousLTI` or :class:`DiscreteLTI`.

    Parameters
    ----------
    sys : ContinuousLTI, DiscreteLTI, control.StateSpace, control.TransferFunction, scipy.signal.lti or dlti
        mpcgen's own systems are returned as they are.  A python-control system is continuous for
        ``dt = 0`` (or ``None``, unspecified, without ``Ts``) and discrete for ``dt > 0`` (``dt = True``,
        discrete with an unspecified sampling time, needs ``Ts``); its signal names are kept when they
        are identifiers.  scipy's ``lti`` is continuous, ``dlti`` discrete.  A SISO transfer function
        (or zeros-poles-gain) becomes its controllable canonical form
        (:func:`controllable_canonical`); a MIMO one is realised by python-control (which needs slycot).
    Ts : float, optional
        The sampling time of a discrete system whose own is unspecified; if the system has one, they must
        agree.  A continuous system is not discretised here (:func:`discretize` does that).
    what : str, optional
        What the system is for, in error messages.
    **kw
        Names, units, ``op``, ``time_unit`` for a converted system (see :class:`ContinuousLTI`); they
        override the names it carries.

    Returns
    -------
    ContinuousLTI or DiscreteLTI

    Raises
    ------
    LTIError
        Anything else, a sampling time that is missing or disagrees, a transfer function that cannot be
        realised.
    """
    if isinstance(sys, _LTI):
        if Ts is not None and (sys.continuous or not math.isclose(float(Ts), sys.Ts, rel_tol=1e-12)):
            raise LTIError(f"{what}: Ts = {Ts!r} given with a {'continuous' if sys.continuous else 'discrete'} "
                           f"{type(sys).__name__}" + ("" if sys.continuous else f" of Ts = {sys.Ts:g}")
                           + "; discretise a continuous system with discretize(sys, Ts)")
        return sys
    if not _is_system(sys):
        raise LTIError(f"{what}: expected a ContinuousLTI or DiscreteLTI, a python-control StateSpace or "
                       f"TransferFunction, or a scipy.signal lti or dlti system, got {type(sys).__name__}")
    names = {}
    if isinstance(sys, (ssig.lti, ssig.dlti)):
        dt = sys.dt if isinstance(sys, ssig.dlti) else 0
        if isinstance(sys, ssig.StateSpace):
            A, B, C, D = sys.A, sys.B, sys.C, sys.D
        else:
            tf = sys if isinstance(sys, ssig.TransferFunction) else sys.to_tf()
            if np.ndim(tf.num) > 1 and np.shape(tf.num)[0] > 1:
                r = tf.to_ss()
                A, B, C, D = r.A, r.B, r.C, r.D
            else:
                A, B, C, D = _siso_tf_matrices(tf.num, tf.den, what)
    else:
        dt = sys.dt
        if hasattr(sys, "A"):                       # control.StateSpace
            A, B, C, D = sys.A, sys.B, sys.C, sys.D
            names = {"state_names": _labels(getattr(sys, "state_labels", None))}
        elif hasattr(sys, "num") and hasattr(sys, "den"):   # control.TransferFunction
            if sys.ninputs == 1 and sys.noutputs == 1:
                A, B, C, D = _siso_tf_matrices(sys.num[0][0], sys.den[0][0], what)
            else:
                import control

                try:
                    r = control.ss(sys)
                except Exception as exc:            # python-control: ControlMIMONotImplemented without slycot
                    raise LTIError(f"{what}: a {sys.noutputs}x{sys.ninputs} transfer function could not be "
                                   f"realised ({type(exc).__name__}: {exc}); convert it to a StateSpace "
                                   "first") from None
                A, B, C, D = r.A, r.B, r.C, r.D
        else:
            raise LTIError(f"{what}: a python-control {type(sys).__name__} is not a linear system mpcgen "
                           "takes; expected a StateSpace or a TransferFunction")
        names["input_names"] = _labels(getattr(sys, "input_labels", None))
        names["output_names"] = _labels(getattr(sys, "output_labels", None))
    names = {k: v for k, v in names.items() if v is not None}
    names.update(kw)
    if dt is None:                                  # python-control: unspecified timebase
        dt = Ts if Ts is not None else 0
    if dt is True:
        if Ts is None:
            raise LTIError(f"{what}: the {type(sys).__name__} is discrete with an unspecified sampling time "
                           "(dt=True); pass Ts")
        dt = Ts
    if not dt:
        if Ts is not None:
            raise LTIError(f"{what}: Ts = {Ts!r} given with a continuous {type(sys).__name__}; discretise it "
                           "with discretize(as_lti(sys), Ts)")
        return ContinuousLTI(A, B, C, D, **names)
    if Ts is not None and not math.isclose(float(Ts), float(dt), rel_tol=1e-12):
        raise LTIError(f"{what}: Ts = {Ts!r} disagrees with the {type(sys).__name__}'s sampling time {dt!r}")
    return DiscreteLTI(A, B, C, D, Ts=float(dt), **names)


def as_discrete_lti(sys, what, error=LTIError):
    """The discrete-time system a plant or controller takes: :func:`as_lti`, a continuous one refused.

    Parameters
    ----------
    sys : DiscreteLTI or a discrete python-control or scipy system
    what : str
        Who needs it, in error messages (``"OptimalGPC"``).
    error : type, optional
        The exception raised (an :class:`~mpcgen.errors.MpcgenError`).

    Returns
    -------
    DiscreteLTI
    """
    if not _is_system(sys):
        raise error(f"{what} needs a DiscreteLTI (or a discrete python-control or scipy.signal system), "
                    f"got {type(sys).__name__}")
    try:
        sys = as_lti(sys, what=what)
    except LTIError as exc:
        raise error(str(exc)) from None
    if sys.continuous:
        raise error(f"{what} needs a DiscreteLTI (a discrete-time system), got a continuous {type(sys).__name__}; "
                    "discretise it first (discretize(sys, Ts))")
    return sys


def discretize(sys, Ts, method="zoh", prewarp=None):
    """Discretise a continuous system, disturbance input included.

    Parameters
    ----------
    sys : ContinuousLTI
        Or a continuous python-control or scipy.signal system (:func:`as_lti`).
    Ts : float
        Sampling time.
    method : {"zoh", "euler", "backward", "tustin", "prewarp"}
        Zero-order hold (exact, matrix exponential), forward Euler
        s = (z - 1)/Ts, backward Euler s = (z - 1)/(z Ts), Tustin
        s = 2/Ts (z - 1)/(z + 1), and Tustin prewarped at ``prewarp`` rad/s,
        s = w/tan(w Ts/2) (z - 1)/(z + 1) (Kosaka 2015, chapter 2).  The
        disturbance w is treated as one more input held over the sample.
        python-control's and scipy's names are aliases (:data:`METHOD_ALIASES`):
        ``bilinear`` is ``tustin``, ``backward_diff`` is ``backward``, ``forward_diff`` is ``euler``;
        the result records the canonical name.
    prewarp : float, optional
        Prewarping frequency in rad/s (method "prewarp" only), below the
        Nyquist frequency pi/Ts.

    Returns
    -------
    DiscreteLTI
        Computed with ``scipy.signal.cont2discrete``.
    """
    if _is_system(sys) and not isinstance(sys, _LTI):
        sys = as_lti(sys, what="discretize")
    if not isinstance(sys, ContinuousLTI):
        raise LTIError(f"discretize needs a ContinuousLTI, got {type(sys).__name__}")
    method = METHOD_ALIASES.get(method, method) if isinstance(method, str) else method
    if isinstance(Ts, bool) or not isinstance(Ts, (int, float, np.integer, np.floating)) or not math.isfinite(Ts) or Ts <= 0:
        raise LTIError(f"sampling time Ts must be a positive number, got {Ts!r}")
    if method not in DISCRETIZATION_METHODS:
        raise LTIError(f"unknown discretisation method {method!r}; expected one of {', '.join(DISCRETIZATION_METHODS)} "
                       f"(or {', '.join(f'{k} = {v}' for k, v in METHOD_ALIASES.items())})")
    Bfull = np.hstack([sys.B, sys.E])
    Dfull = np.hstack([sys.D, sys.Dw])
    dt = float(Ts)
    if method == "prewarp":
        if prewarp is None or not (0 < prewarp < math.pi / Ts):
            raise LTIError(f"prewarp frequency must be in (0, pi/Ts) = (0, {math.pi / Ts:.6g}) rad/s, got {prewarp!r}")
        dt = 2.0 * math.tan(prewarp * Ts / 2.0) / prewarp
    elif prewarp is not None:
        raise LTIError("a prewarp frequency is only used with method='prewarp'")
    scipy_method = {"zoh": "zoh", "euler": "euler", "backward": "backward_diff",
                    "tustin": "bilinear", "prewarp": "bilinear"}[method]
    k = len(sys.input_delays)
    if k:
        Bnow, Dnow = undelayed_part(sys.B, sys.D, sys.B_delayed, sys.D_delayed, sys.input_delays, sys.input_names)
        Bfull = np.hstack([Bnow, sys.B_delayed, sys.E])
        Dfull = np.hstack([Dnow, sys.D_delayed, sys.Dw])
    Ad, Bd, Cd, Dd, _ = ssig.cont2discrete((sys.A, Bfull, sys.C, Dfull), dt, method=scipy_method)
    m = sys.nu
    if k:
        return delayed_discrete(Ad, Bd[:, :m], Cd, Dd[:, :m], Bd[:, m + k:], Dd[:, m + k:], Bd[:, m:m + k],
                                Dd[:, m:m + k], sys.input_delays, float(Ts), method, sys._kw())
    return DiscreteLTI(Ad, Bd[:, :m], Cd, Dd[:, :m], Bd[:, m:], Dd[:, m:], Ts=float(Ts), method=method,
                       **sys._kw())


def undelayed_part(B, D, B_delayed, D_delayed, delays, input_names):
    """The columns of B and D of the inputs now: the totals less the delayed parts.

    Parameters
    ----------
    B, D : ndarray
        Delay-free totals (n x m, p x m).
    B_delayed, D_delayed : ndarray
        One column per delay.
    delays : sequence of InputDelay
    input_names : sequence of str

    Returns
    -------
    Bnow, Dnow : ndarray
    """
    Bnow, Dnow = np.array(B, dtype=float), np.array(D, dtype=float)
    names = list(input_names)
    for j, d in enumerate(delays):
        i = names.index(d.input)
        Bnow[:, i] -= B_delayed[:, j]
        Dnow[:, i] -= D_delayed[:, j]
    return Bnow, Dnow


def delayed_discrete(A, B, C, D, E, Dw, B_delayed, D_delayed, delays, Ts, method, kw):
    """The discrete system of delayed inputs with their shift registers as states (:mod:`mpcgen.plant.delay`).

    Parameters
    ----------
    A, B, C, D, E, Dw : ndarray
        The discrete system of the inputs now.
    B_delayed, D_delayed : ndarray
        The discrete columns of the delayed symbols.
    delays : sequence of InputDelay
    Ts : float
    method : str or None
    kw : dict
        Names, units, ``op`` and ``time_unit`` of the delay-free system; the
        register states are appended to the states and to the point.

    Returns
    -------
    DiscreteLTI
        nx + sum_i m_i states, the registers last.
    """
    kw = dict(kw)
    names = list(kw.get("input_names") or [f"u{i + 1}" for i in range(B.shape[1])])
    taken = list(kw.get("state_names") or []) + names + list(kw.get("output_names") or []) \
        + list(kw.get("disturbance_names") or [])
    regs = ShiftRegisters(delays, names, Ts, taken, "input dead times", kw.get("time_unit", "s"), kw.get("input_units"))
    A, B, C, D, E, Dw = regs.augment(A, B, C, D, B_delayed, D_delayed, E, Dw)
    nx = A.shape[0] - regs.count
    kw["state_names"] = tuple(kw.get("state_names") or [f"x{i + 1}" for i in range(nx)]) + regs.state_names
    kw["state_units"] = tuple(kw.get("state_units") or [""] * nx) + regs.state_units
    kw["op"] = regs.augment_point(kw.get("op"))
    sysd = DiscreteLTI(A, B, C, D, E, Dw, Ts=Ts, method=method, **kw)
    sysd.registers = regs
    return sysd


def ss_to_tf(A, B, C, D=None):
    """SISO state space to a transfer function (num, den), descending powers, den monic.

    G(s) = C (sI - A)^-1 B + D (Kosaka 2015 eq 1.12), computed with
    ``scipy.signal.ss2tf``; leading zeros of the numerator are trimmed.
    """
    A = as_matrix(A, "A")
    B = as_matrix(B, "B", rows=A.shape[0])
    C = as_matrix(C, "C", cols=A.shape[0], rows=1)
    D = np.zeros((1, 1)) if D is None else as_matrix(D, "D", rows=1, cols=1)
    if B.shape[1] != 1:
        raise DimensionError(f"ss_to_tf is for SISO systems, B has {B.shape[1]} columns")
    num, den = ssig.ss2tf(A, B, C, D)
    num = np.atleast_1d(np.squeeze(num))
    num = np.trim_zeros(np.where(np.abs(num) < 1e-14 * max(1.0, np.abs(num).max()), 0.0, num), "f")
    if num.size == 0:
        num = np.zeros(1)
    return num / den[0], den / den[0]


def controllable_canonical(num, den):
    """Controllable canonical form of a SISO transfer function (Kosaka 2015, eqs 1.18-1.32).

    Parameters
    ----------
    num, den : array_like
        Numerator (degree k) and denominator (degree n >= k) coefficients in
        descending powers of s.  They are normalised so that the denominator is
        monic, as the textbook does in example 1.4.

    Returns
    -------
    A, B, C, D : ndarray
        A is the companion matrix with the last row [-a0 ... -a_{n-1}] (eq 1.20),
        B = [0 ... 0 1]^T, C = [b0 ... b_k 0 ... 0] (eq 1.21) or, for n = k,
        C = [b0 ... b_{n-1}] - b_n [a0 ... a_{n-1}] and D = b_n (eqs 1.31-1.32).
        Computed from ``scipy.signal.tf2ss`` (the same form with the states in
        reverse order).
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if den.size == 0:
        raise LTIError("denominator is zero")
    if num.size == 0:
        num = np.zeros(1)
    if num.size > den.size:
        raise LTIError(f"improper transfer function: numerator degree {num.size - 1} > denominator degree {den.size - 1}")
    if den.size == 1:
        raise LTIError("a static gain has no state-space form with states")
    A, B, C, D = ssig.tf2ss(num, den)
    P = np.eye(A.shape[0])[::-1]
    return P @ A @ P, P @ B, C @ P, D


def tf_to_ss(num, den, Ts=None, **kw):
    """A transfer function as a :class:`ContinuousLTI` or :class:`DiscreteLTI` in controllable canonical form."""
    A, B, C, D = controllable_canonical(num, den)
    return ss(A, B, C, D, Ts=Ts, **kw)


def similarity_transform(sys, T):
    """The same system in the coordinates x̄ = T x (Kosaka 2015, eqs 1.15-1.17).

    Ā = T A T⁻¹, B̄ = T B, C̄ = C T⁻¹ (the book prints C A T⁻¹, a misprint: the
    output y = C x = C T⁻¹ x̄ must not change), Ē = T E.
    """
    sys = as_lti(sys, what="similarity_transform")
    if getattr(sys, "input_delays", ()):
        raise LTIError("similarity_transform: the system has input dead times; transform its discretisation "
                       "(the shift registers are states there)")
    T = as_matrix(T, "T", rows=sys.nx, cols=sys.nx)
    if np.linalg.cond(T) > 1e12:
        raise LTIError("the transformation T is singular or nearly so")
    Ti = np.linalg.inv(T)
    kw = sys._kw()
    kw["state_names"] = tuple(f"{n}_bar" for n in sys.state_names)
    kw["state_units"] = None            # x̄ = T x mixes the states: no unit of its own
    if sys.continuous:
        return ContinuousLTI(T @ sys.A @ Ti, T @ sys.B, sys.C @ Ti, sys.D, T @ sys.E, sys.Dw, **kw)
    return DiscreteLTI(T @ sys.A @ Ti, T @ sys.B, sys.C @ Ti, sys.D, T @ sys.E, sys.Dw, Ts=sys.Ts,
                       method=sys.method, **kw)
