"""Static feedback: u = Kr r(t) - K x (the PD laws of Hasegawa et al. 2004, Tables 1-2, and the LQR).

:class:`StaticFeedback` is the law; :func:`lqr` designs it with python-control's
``dlqr`` and the set-point feed-forward u = Tu r + K (Tx r - x) of Kobayashi et
al. 1999 eq 18 on the tracked outputs (:mod:`mpcgen.control.tracking`).
"""

from __future__ import annotations

import numpy as np

from ..errors import DimensionError, MpcgenError
from ..normalize import as_weight
from .base import Controller, complex_list

__all__ = ["StaticFeedback", "lqr"]


class StaticFeedback(Controller):
    """u = -K (x or y) + Kr r(t): a static state or output feedback law.

    Parameters
    ----------
    K : array_like, shape (nu, nx) or (nu, ny)
    Kr : array_like, optional
        Set-point gain (nu, nt), one column per tracked output.  Without it the law has no set
        point: :meth:`step` refuses a nonzero one (it would be ignored).
    measures : {"state", "output"}
    sys : DiscreteLTI, optional
        The design model (names, the closed-loop poles of :meth:`gains`, the demo of the generated C).

    Attributes
    ----------
    continuous_model : ContinuousLTI or None
        The model before discretisation, when there was one: :meth:`gains` then
        also gives the continuous closed-loop poles (Hasegawa et al. 2004 designs in continuous time).  Set
        only for a law whose gains are continuous-time (PD); a discrete design (the LQR of :func:`lqr`)
        leaves it None, since its K does not close a loop with the continuous A and B.
    """

    continuous_model = None

    kind = "state_feedback"
    horizon = 0

    def __init__(self, K, Kr=None, measures="state", sys=None, tracked=None):
        self.K = np.atleast_2d(np.asarray(K, dtype=float))
        self.Kr = None if Kr is None else np.atleast_2d(np.asarray(Kr, dtype=float))
        self.tracked = None if tracked is None else tuple(int(i) for i in tracked)
        if self.Kr is not None and self.tracked is not None and self.Kr.shape[1] != len(self.tracked):
            raise DimensionError(f"Kr has {self.Kr.shape[1]} columns for {len(self.tracked)} tracked outputs")
        if measures not in ("state", "output"):
            raise MpcgenError(f"measures must be 'state' or 'output', got {measures!r}")
        if not np.all(np.isfinite(self.K)) or (self.Kr is not None and not np.all(np.isfinite(self.Kr))):
            raise DimensionError("the feedback gains contain NaN or Inf")
        self.measures = measures
        self.sys = sys
        self.reset()

    @property
    def nu(self):
        """Number of inputs (rows of K)."""
        return self.K.shape[0]

    @property
    def accepts_setpoints(self):
        """Whether the law has a set-point gain Kr (without it a nonzero set point is refused)."""
        return self.Kr is not None

    @property
    def nt(self):
        """Number of set points (columns of Kr; without Kr the tracked outputs, every output by default)."""
        if self.Kr is not None:
            return self.Kr.shape[1]
        return super().nt

    @property
    def nmeas(self):
        """Length of the measurement (columns of K)."""
        return self.K.shape[1]

    def reset(self, x0=None):
        """Nothing to reset: the law has no memory."""
        super().reset()

    def _step(self, meas, window):
        u = -self.K @ meas
        if self.Kr is not None:
            u = u + self.Kr @ window[0]
        elif np.any(window[0] != 0):
            raise DimensionError(f"this static law has no set-point gain (Kr), so the set point "
                                 f"{window[0].tolist()} would be ignored; give Kr or a zero set point")
        return u

    def closed_loop_matrix(self):
        """A - B K on the design model (state feedback); None for output feedback or without a model."""
        if self.sys is None or self.measures != "state":
            return None
        return self.sys.A - self.sys.B @ self.K

    def gains(self):
        """K, Kr (its columns: the tracked outputs, named when fewer than every output) and the closed-loop
        poles of A - B K on the design model."""
        out = {"K": self.K.tolist(), "Kr": None if self.Kr is None else self.Kr.tolist()}
        if self.tracked is not None:
            out["tracked"] = list(self.tracked_names)
        if self.sys is not None and self.measures == "state":
            out["poles"] = complex_list(np.linalg.eigvals(self.sys.A - self.sys.B @ self.K))
        if self.continuous_model is not None and self.measures == "state":
            lin = self.continuous_model
            out["continuous_poles"] = complex_list(np.linalg.eigvals(lin.A - lin.B @ self.K))
        return out

    def to_ir(self):
        """The IR of the law (:func:`mpcgen.codegen.ir.state_feedback_ir`)."""
        from ..codegen.ir import state_feedback_ir

        return state_feedback_ir(self)


def lqr(sysd, Q, R, Qy=None, track=None):
    """Discrete LQR state feedback (python-control's ``dlqr``) with set-point feed-forward.

    Parameters
    ----------
    sysd : DiscreteLTI
    Q, R : array_like
        State and input weights (scalar, diagonal or matrix).
    Qy : array_like, optional
        Output weight, added as CᵀQyC (every output: about the target's steady state).
    track : sequence of str, optional
        The tracked outputs (names), at most nu of them; every output by default.

    Returns
    -------
    StaticFeedback
        With ``Kr = Tu + K Tx`` (u = Tu r + K (Tx r - x), Kobayashi et al. 1999 eq 18 on the tracked
        outputs, :func:`mpcgen.control.tracking.tracked_gains`), one column per tracked output.

    Raises
    ------
    LTIError
        More tracked outputs than inputs, no steady state holding them, or a set point that cannot
        move the input (a zero column of Kr).
    """
    import control as ct

    from ..plant.lti import as_discrete_lti
    from .tracking import check_setpoint_influence, tracked_gains, tracked_indices

    sysd = as_discrete_lti(sysd, "lqr")
    tracked = tracked_indices(sysd, track, "lqr")

    Qm = as_weight(Q, sysd.nx, "Q")
    if Qy is not None:
        Qm = Qm + sysd.C.T @ as_weight(Qy, sysd.ny, "Qy") @ sysd.C
    Rm = as_weight(R, sysd.nu, "R")
    K, _, _ = ct.dlqr(sysd.A, sysd.B, Qm, Rm)
    K = np.asarray(K)
    Tx, Tu = tracked_gains(sysd, tracked, "lqr")
    Kr = Tu + K @ Tx
    check_setpoint_influence(Kr, sysd, tracked, "lqr")
    return StaticFeedback(K, Kr=Kr, sys=sysd, tracked=None if len(tracked) == sysd.ny else tracked)
