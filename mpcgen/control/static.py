"""Static feedback: u = Kr r(t) - K x (the PD laws of Hasegawa et al. 2004, Tables 1-2, and the LQR).

:class:`StaticFeedback` is the law; :func:`lqr` designs it with python-control's
``dlqr`` and, for square plants, the set-point feed-forward
u = Tu r + K (Tx r - x) of Kobayashi et al. 1999 eq 18.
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
        Set-point gain (nu, ny), zeros by default.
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

    def __init__(self, K, Kr=None, measures="state", sys=None):
        self.K = np.atleast_2d(np.asarray(K, dtype=float))
        self.Kr = None if Kr is None else np.atleast_2d(np.asarray(Kr, dtype=float))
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
    def ny(self):
        """Number of set points (columns of Kr, or the design model's outputs)."""
        if self.Kr is not None:
            return self.Kr.shape[1]
        return self.sys.ny if self.sys is not None else 1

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
        return u

    def closed_loop_matrix(self):
        """A - B K on the design model (state feedback); None for output feedback or without a model."""
        if self.sys is None or self.measures != "state":
            return None
        return self.sys.A - self.sys.B @ self.K

    def gains(self):
        """K, Kr and the closed-loop poles of A - B K on the design model."""
        out = {"K": self.K.tolist(), "Kr": None if self.Kr is None else self.Kr.tolist()}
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


def lqr(sysd, Q, R, Qy=None):
    """Discrete LQR state feedback (python-control's ``dlqr``) with set-point feed-forward.

    Parameters
    ----------
    sysd : DiscreteLTI
    Q, R : array_like
        State and input weights (scalar, diagonal or matrix).
    Qy : array_like, optional
        Output weight, added as CᵀQyC.

    Returns
    -------
    StaticFeedback
        With ``Kr = Tu + K Tx`` for square plants (u = Tu r + K (Tx r - x)), no
        feed-forward otherwise.
    """
    import control as ct

    from ..plant.lti import as_discrete_lti
    from .ogpc import steady_state_gains

    sysd = as_discrete_lti(sysd, "lqr")

    Qm = as_weight(Q, sysd.nx, "Q")
    if Qy is not None:
        Qm = Qm + sysd.C.T @ as_weight(Qy, sysd.ny, "Qy") @ sysd.C
    Rm = as_weight(R, sysd.nu, "R")
    K, _, _ = ct.dlqr(sysd.A, sysd.B, Qm, Rm)
    K = np.asarray(K)
    if sysd.nu == sysd.ny:
        Tx, Tu = steady_state_gains(sysd)
        return StaticFeedback(K, Kr=Tu + K @ Tx, sys=sysd)
    return StaticFeedback(K, sys=sysd)
