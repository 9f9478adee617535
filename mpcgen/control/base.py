"""The contract every controller implements, and the helpers it shares.

A controller works in deviations from the operating point of its design model
(``sys``, a :class:`~mpcgen.plant.lti.DiscreteLTI`, when it has one) and offers:

``measures``
    ``"state"`` (``step`` takes x(t)) or ``"output"`` (it takes y(t)).
``horizon``
    ``step`` reads the set points r(t), r(t+1), ..., r(t+horizon): one
    convention for every controller, whatever part of the window its law uses.
``reset()``
    Back to the state after construction (observer, integrator, histories,
    the QP's warm start).
``step(meas, r_future, feedback=True)``
    u(t) as an array of ``nu``.  ``r_future`` is that window as an array of
    ``horizon + 1`` rows of ``nt`` (the tracked outputs, :attr:`Controller.nt`: every
    output unless the controller was given ``track``; a scalar or one vector is a
    constant set point; for ``nt = 1`` a 1-D array is the column).  ``feedback=False`` cuts
    the feedback path for this sample (Yanou et al., Figs 5-7): the law sees a
    zero measurement; a self-tuning controller's identifier still sees the
    plant.
``last_info``
    What the last ``step`` did (``status``, ``iterations`` and ``solved`` for
    a QP controller; ``saturated`` for a clamped law).
``gains()``
    The designed gains as plain lists (what ``mpcgen gains`` prints).
``to_ir()``
    The typed description of its generated C (:mod:`mpcgen.codegen.ir`).

Subclasses implement ``_step(meas, window)`` with the checked measurement and
window (and may override ``step`` to handle ``feedback`` themselves).

Rejected inputs (the glitch rule)
---------------------------------
Before anything is computed, :meth:`Controller.step` checks the measurement and
the set points: a value that is NaN, Inf or beyond :attr:`Controller.input_limit`
(2^502, about 1.3e151, in double; 2^54, about 1.8e16, for a float reference: below
the square root of the range, so that no product of two such values overflows) is
rejected.  Then nothing the controller carries changes (the estimate, the
integrator, the disturbance estimate, the past, u(t-1), the QP's warm start), the
input is the last valid one (:meth:`Controller.held_input`: the last input the
controller returned, clamped into the amplitude bounds where it has them; the
operating input after a reset) and ``last_info["status"]`` is ``"input"`` with
``rejected`` true: what the generated C does with ``NAME_ERR_INPUT`` (1).  The
next valid sample continues from the last good state.  By default the Python
controllers raise :class:`~mpcgen.errors.DimensionError` on NaN or Inf instead
(:attr:`Controller.nonfinite` ``"raise"``); a reference copy
(:meth:`Controller.reference_copy`) holds, as the C does.

Numeric faults
--------------
After each sample :meth:`Controller.step` checks the input and the state the
controller carries forward (:meth:`Controller.numeric_state`): a value that is
not finite, or beyond :attr:`Controller.numeric_limit` (the range of the
generated C's precision: unlimited for double, the float maximum for a float
reference), is an overflow.  Then everything is reset (:meth:`reset`: the
estimate, the integrator, the past, the RLS estimate, the QP's warm start), the
input is the operating input (u = 0 in deviations, clamped into the amplitude
bounds where the controller has them, :meth:`Controller.safe_output`) and
``last_info["status"]`` is ``"numeric"`` with ``overflow`` true: what the
generated C does with ``NAME_ERR_NUMERIC`` (5).  A QP whose unconstrained
minimiser is not finite (status ``"invalid"``) is an overflow too.  With the
inputs bounded by the glitch rule this takes gains beyond about 1e3 between the
measurement and the computed values.  The normal path is unchanged.
"""

from __future__ import annotations

import copy

import numpy as np

from ..choices import DEFAULT_QP_BACKEND
from ..errors import CodegenError, DimensionError

__all__ = ["Controller", "QPControllerMixin", "complex_list", "c_status", "instability", "FLOAT_LIMIT",
           "INPUT_LIMIT", "FLOAT_INPUT_LIMIT"]

#: The largest finite float (a float build's range): the :attr:`Controller.numeric_limit` of a float reference.
FLOAT_LIMIT = float(np.finfo(np.float32).max)
#: A measurement or set point beyond this magnitude is rejected (double: 2^502, 2^-10 of the square root
#: of the double range; the generated C's ``NAME_INPUT_LIMIT``).
INPUT_LIMIT = 2.0 ** 502
#: The same for a float build and reference (2^54, 2^-10 of the square root of the float range).
FLOAT_INPUT_LIMIT = 2.0 ** 54

#: The generated C's status for each Python QP status (``last_info["status"]``).
_C_STATUS = {"solved": 0, "input": 1, "max_iter": 2, "infeasible": 3, "invalid": 5, "numeric": 5}


def c_status(controller):
    """The status the generated C returns for the last :meth:`Controller.step` of ``controller``
    (``NAME_OK`` 0, ``NAME_ERR_QP_MAX_ITER`` 2, ``NAME_ERR_QP_INFEASIBLE`` 3, ``NAME_ERR_NUMERIC`` 5)."""
    info = getattr(controller, "last_info", None) or {}
    if info.get("overflow"):
        return 5
    return _C_STATUS.get(str(info.get("status", "solved")).lower(), 5)


def complex_list(values):
    """Complex numbers as ``[[re, im], ...]`` (for :meth:`Controller.gains`)."""
    return [[float(np.real(v)), float(np.imag(v))] for v in np.atleast_1d(values)]


def instability(controller, tol=1e-9):
    """The largest pole of a controller's nominal closed loop when that loop is unstable.

    Parameters
    ----------
    controller : Controller
    tol : float, optional
        A pole is unstable when its modulus exceeds ``1 + tol``.

    Returns
    -------
    str or None
        One line naming the largest pole and its modulus, or None when the nominal loop is stable
        (or the controller does not describe it, :meth:`Controller.nominal_poles`).
    """
    poles = controller.nominal_poles()
    if poles is None or not np.size(poles):
        return None
    poles = np.atleast_1d(poles)
    p = poles[int(np.argmax(np.abs(poles)))]
    if not abs(p) > 1.0 + tol:
        return None
    text = f"{p.real:.6g}" if abs(p.imag) <= 1e-12 * max(1.0, abs(p)) else f"{p.real:.6g}{p.imag:+.6g}j"
    return (f"the nominal closed loop (the controller on its design model) is unstable: its largest pole {text} "
            f"has modulus {abs(p):.6g}")


class Controller:
    """Base class of every controller (see the module for the contract).

    Attributes
    ----------
    kind : str
        The IR kind and C template of the controller (class attribute).
    sys : DiscreteLTI or None
        The design model.
    measures : str
    horizon : int
    last_info : dict
    """

    kind = None
    measures = "state"
    horizon = 0
    sys = None
    #: The indices of the tracked outputs (:mod:`mpcgen.control.tracking`); None: every output.
    tracked = None
    #: Whether the law acts on set points (a static law without a set-point gain refuses a nonzero one).
    accepts_setpoints = True
    #: Beyond this magnitude a value is an overflow (see the module): unlimited (double); a float
    #: reference has :data:`FLOAT_LIMIT`.
    numeric_limit = float("inf")
    #: ``"raise"``: NaN or Inf in the measurement or set points raises DimensionError; ``"hold"``: it is
    #: rejected as the generated C rejects it (the glitch rule of the module; a reference copy holds).
    nonfinite = "raise"

    @property
    def input_limit(self):
        """Measurements and set points beyond this magnitude are rejected (:data:`INPUT_LIMIT`, or
        :data:`FLOAT_INPUT_LIMIT` for a float reference, whose :attr:`numeric_limit` is the float range)."""
        return FLOAT_INPUT_LIMIT if self.numeric_limit <= FLOAT_LIMIT else INPUT_LIMIT

    # ---------------------------------------------------------------- sizes
    @property
    def nu(self):
        """Number of inputs."""
        return self.sys.nu if self.sys is not None else 1

    @property
    def ny(self):
        """Number of outputs of the design model (all measured)."""
        return self.sys.ny if self.sys is not None else 1

    @property
    def nt(self):
        """Number of tracked outputs: the set points per sample (:attr:`tracked`; every output by default)."""
        return self.ny if self.tracked is None else len(self.tracked)

    @property
    def tracked_names(self):
        """The names of the tracked outputs (those with set points), in the model's order."""
        if self.sys is None:
            return ("y",) * self.nt
        names = list(self.sys.output_names)
        return tuple(names if self.tracked is None else [names[i] for i in self.tracked])

    @property
    def nx(self):
        """Number of states of the design model (0 without one)."""
        return self.sys.nx if self.sys is not None else 0

    @property
    def nmeas(self):
        """Length of the measurement ``step`` takes."""
        return self.nx if self.measures == "state" else self.ny

    # ---------------------------------------------------------------- running
    def reset(self):
        """Back to the state after construction."""
        self.last_info = {}
        self._u_last = np.zeros(self.nu)

    def step(self, meas, r_future, feedback=True):
        """u(t) from the measurement and the set points r(t) ... r(t + horizon) (see the module)."""
        finite = self.nonfinite != "hold"
        m = self.measurement(meas, finite=finite)
        w = self.window(r_future, finite=finite)
        limit = self.input_limit
        if not (np.all(np.abs(m) <= limit) and np.all(np.abs(w) <= limit)):    # NaN fails too
            self.last_info = {"status": "input", "rejected": True, "solved": False, "iterations": 0}
            return self.held_input()
        if not feedback:
            m = np.zeros_like(m)
        with np.errstate(over="ignore", invalid="ignore"):   # an overflow is reported by the status
            u = self.checked(np.asarray(self._step(m, w), dtype=float).reshape(self.nu))
        if not self.last_info.get("overflow"):
            self._u_last = u.copy()
        return u

    def _step(self, meas, window):
        raise NotImplementedError

    # ---------------------------------------------------------------- numeric faults
    def numeric_state(self):
        """The arrays this controller carries to the next sample (checked with the input after each step)."""
        return []

    def safe_output(self):
        """The operating input: u = 0 in deviations, clamped into the amplitude bounds if there are any."""
        u = np.zeros(self.nu)
        cons = getattr(self, "constraints", None)
        if cons is None and getattr(self, "qp", None) is not None:
            cons = self.qp.constraints
        return cons.clip_input(u) if cons is not None else u

    def held_input(self):
        """The input of a rejected sample: the last input :meth:`step` returned (the operating input after a
        reset), clamped into the amplitude bounds if there are any."""
        u = np.array(getattr(self, "_u_last", np.zeros(self.nu)), dtype=float)
        cons = getattr(self, "constraints", None)
        if cons is None and getattr(self, "qp", None) is not None:
            cons = self.qp.constraints
        return cons.clip_input(u) if cons is not None else u

    def overflowed(self, u):
        """Whether u or the carried state is not finite or beyond :attr:`numeric_limit`."""
        limit = self.numeric_limit
        for v in [u] + list(self.numeric_state()):
            a = np.asarray(v, dtype=float)
            if a.size and not (np.all(np.isfinite(a)) and np.max(np.abs(a)) <= limit):
                return True
        return False

    def checked(self, u):
        """u, or after an overflow the reset and the operating input (see the module).

        An overflow is a non-finite or out-of-range input or state, or a QP whose unconstrained
        minimiser is not finite (status ``"invalid"``: the data overflowed).
        """
        info = getattr(self, "last_info", None) or {}
        if not (self.overflowed(u) or info.get("status") == "invalid"):
            if info.get("overflow") or info.get("rejected"):      # a closed-form law keeps no info of its own
                self.last_info = {}
            return u
        self.reset()
        self.last_info = {"status": "numeric", "overflow": True, "solved": False, "iterations": 0}
        return self.safe_output()

    def measurement(self, meas, finite=True):
        """The measurement as an array of :attr:`nmeas` values.

        Parameters
        ----------
        meas : array_like
        finite : bool, optional
            Refuse NaN and Inf (False: pass them on, for the glitch rule's rejection).

        Raises
        ------
        DimensionError
            Wrong length, or NaN/Inf with ``finite``.
        """
        m = np.asarray(meas, dtype=float).reshape(-1)
        what = "state x" if self.measures == "state" else "output y"
        if m.size != self.nmeas:
            raise DimensionError(f"step expects the {what} ({self.nmeas} values), got {m.size}")
        if finite and not np.all(np.isfinite(m)):
            raise DimensionError(f"the {what} contains NaN or Inf: {m.tolist()}")
        return m

    def window(self, r_future, finite=True):
        """r(t) ... r(t + horizon) as a ``(horizon + 1, nt)`` array (nt: the tracked outputs) (see the module).

        Parameters
        ----------
        r_future : array_like
        finite : bool, optional
            Refuse NaN and Inf (False: pass them on, for the glitch rule's rejection).

        Raises
        ------
        DimensionError
            Too few rows, the wrong number of columns, NaN/Inf with ``finite``, or a nonzero set point for a
            controller that tracks no output (it could not act on it).
        """
        ny, rows = self.nt, self.horizon + 1
        r = np.asarray(r_future, dtype=float)
        if ny == 0:
            if r.size and not np.all(r == 0):
                raise DimensionError(f"r_future: this controller tracks no output (track = []), so a set point "
                                     f"would be ignored; got {np.asarray(r_future).tolist()}")
            return np.zeros((rows, 0))
        if r.ndim == 0:
            r = np.full((rows, ny), float(r))
        elif r.ndim == 1 and r.size == ny and (ny > 1 or r.size < rows):
            r = np.tile(r.reshape(1, ny), (rows, 1))
        elif r.ndim == 1 and ny == 1:
            r = r.reshape(-1, 1)
        if r.ndim != 2 or r.shape[1] != ny or r.shape[0] < rows:
            raise DimensionError(f"r_future must hold r(t) .. r(t+{self.horizon}): {rows} rows of {ny} "
                                 f"(or one constant set point), got shape {np.shape(r_future)}")
        r = r[:rows]
        if finite and not np.all(np.isfinite(r)):
            raise DimensionError("r_future contains NaN or Inf")
        return r

    def reference_copy(self):
        """A reset copy of this controller that computes what its generated C computes
        (:func:`mpcgen.reference.reference_controller`); this one is not changed."""
        ref = copy.deepcopy(self)
        ref.nonfinite = "hold"
        ref.reset()
        return ref

    # ---------------------------------------------------------------- describing
    def closed_loop_matrix(self):
        """The state matrix of the closed loop on the design model, for a state-feedback law; None otherwise."""
        return None

    def nominal_poles(self):
        """The poles of the nominal closed loop: this controller on its own design model, no bound active.

        The eigenvalues of :meth:`closed_loop_matrix` for a state-feedback law, else the closed-loop
        poles :meth:`gains` reports (``poles``: the optimal GPC's Π = A - B F, Clarke's closed-loop
        denominator, A - B K of a static law; ``poles_unconstrained``: the MPC's LQR loop).

        Returns
        -------
        ndarray of complex or None
            None when the controller does not describe its loop (the strongly stable and self-tuning GPC).
        """
        A = self.closed_loop_matrix()
        if A is not None:
            return np.linalg.eigvals(A)
        g = self.gains()
        for key in ("poles", "poles_unconstrained"):
            if key in g:
                return np.array([complex(re, im) for re, im in g[key]])
        return None

    def feedback_controller(self):
        """The law as an LTI controller from y to u for a constant set point (r = 0), or None
        (for the gain characteristics of Kobayashi et al. 1999, Fig. 5)."""
        return None

    def gains(self):
        """The designed gains as plain lists (what ``mpcgen gains`` prints)."""
        return {}

    def to_ir(self):
        """The typed description of the generated C (:class:`mpcgen.codegen.ir.ControllerIR`).

        Raises
        ------
        CodegenError
            The controller has no C template.
        """
        raise CodegenError(f"code generation does not support the {type(self).__name__} controller "
                           "(supported: the optimal GPC with or without input constraints, Clarke's GPC with or "
                           "without input constraints, the strongly stable and the self-tuning GPC, linear MPC, "
                           "and static state feedback)")


class QPControllerMixin:
    """What the QP controllers share: the dense QP, its backend and the parameter of each sample.

    ``self.solver`` is made from ``self.qp`` and ``self.solver_name`` on first
    use, so that designing a controller (and generating its C) needs no Python
    backend; assign another :class:`~mpcgen.qp.backends.QPBackend` to replace it.
    """

    solver_name = DEFAULT_QP_BACKEND
    #: ``"hot"``: every QP starts from the previous sample's active set (mpcgen's backends and the generated
    #: C); ``"cold"``: from the unconstrained minimiser (what :mod:`mpcgen.certify` bounds).
    qp_start = "hot"
    #: The QP method of the generated C (``[solver] method``): ``"dual"`` (mpcgen's dual active-set
    #: method, mpcgen_qp.c, the reference :mod:`mpcgen.qp.solver`) or ``"box"`` (the bound-row method,
    #: mpcgen_box.c, the reference :mod:`mpcgen.qp.box`, the ``mpcgen-box`` backend).
    qp_method = "dual"

    @property
    def solver(self):
        """The persistent backend (see :func:`mpcgen.qp.backends.make_solver`)."""
        made = self.__dict__.get("_solver")
        if made is None:
            from ..qp.backends import make_solver

            made = self._solver = make_solver(self.qp, self.solver_name, hot=self.qp_start == "hot")
        return made

    @solver.setter
    def solver(self, value):
        self._solver = value

    def reference_copy(self):
        """A reset copy running mpcgen's own solver of the generated C's method (:attr:`qp_method`: ``mpcgen``
        or ``mpcgen-box``), started as the generated C does (:attr:`qp_start`)."""
        from ..qp.backends import make_solver

        solver = self.__dict__.pop("_solver", None)     # a backend's C objects need not copy
        try:
            ref = copy.deepcopy(self)
        finally:
            if solver is not None:
                self._solver = solver
        ref.solver = make_solver(ref.qp, "mpcgen-box" if self.qp_method == "box" else "mpcgen",
                                 hot=self.qp_start == "hot")
        ref.nonfinite = "hold"
        ref.reset()
        return ref

    def forget_warm_start(self):
        """Make the next QP a cold start (as the generated ``NAME_reset`` does)."""
        if self.__dict__.get("_solver") is not None:
            self._solver.forget()

    def solve_qp(self, p):
        """Solve the QP at p; returns (z, info) (see :func:`mpcgen.qp.backends.solve_at`)."""
        from ..qp.backends import solve_at

        z, info = solve_at(self.qp, self.solver, p)
        unconstrained = getattr(self.solver, "unconstrained", None)
        if self.numeric_limit < float("inf") and unconstrained is not None:
            # a float reference: the C's unconstrained minimiser beyond the float range is not finite
            # there, and the C's solver reports it invalid (an overflow, Controller.checked)
            with np.errstate(all="ignore"):
                if not np.all(np.abs(unconstrained(p)) <= self.numeric_limit):
                    info["status"] = "invalid"
        return z, info

    def qp_input(self, z, p):
        """The input the controller applies for the QP answer z at the parameter p, before its clamp.

        The first move ``z[:nu]``; controllers whose decision variables are not
        the input (the optimal GPC's V, Clarke's moves) override it.
        """
        return np.asarray(z, dtype=float)[:self.nu]

    def qp_parameter(self, **values):
        """p from named segments (``x``, ``R`` or ``r0``, ``u_prev``, ``sigma``, ...); omitted ones are zero."""
        return self.qp.layout.pack(**values)

    def qp_gains(self):
        """The size of the QP, for :meth:`Controller.gains`."""
        return {"qp": {"variables": self.qp.nz, "rows": self.qp.nc, "parameters": self.qp.np}}
