"""Feedback properties of the predictive controllers in the frequency domain (Kobayashi et al. 1999, Fig. 5).

For a constant set point the optimal GPC with its integrator and Kalman
predictor is a linear controller from the measured y to u; so is Clarke's GPC
(u = -S/R y).  With the plant P (u -> y) and the controller K (y -> u, sign
included), Kobayashi et al. 1999 section 3.2 compares

* the input sensitivity S_i = (I - K P)^-1, from a disturbance at the plant
  input to the plant input (Fig. 5(a)): small at low frequency means good
  rejection of input disturbances;
* the transfer function from observation noise n to the input,
  T_nu = (I - K P)^-1 K (Fig. 5(b)): large at high frequency means a noisy,
  oscillatory input.

Decreasing xi lowers |S_i| at low frequency and raises |T_nu| at high
frequency: the trade-off that the integral gain J~ = (1 - xi)(E~ B)^-1 sets.
"""

from __future__ import annotations

import numpy as np

from ..errors import LTIError

from .ogpc import OptimalGPC

__all__ = ["ogpc_feedback_controller", "rst_feedback_controller", "frequency_response",
           "input_sensitivity", "noise_to_input", "gain_characteristics"]


def ogpc_feedback_controller(g):
    """The optimal GPC with integrator and Kalman predictor as an LTI controller y -> u (r = 0).

    With h = 0 and R = 0 (constant set point, deviation variables) the
    controller of :meth:`OptimalGPC.step` is, in the state (x^, sigma)::

        x^+    = (A - B F - K C) x^ + B J~ sigma + K y
        sigma+ = sigma - y - E~ (x^+ - x^)
        u      = -F x^ + J~ sigma

    Parameters
    ----------
    g : OptimalGPC
        With ``observer`` set (output feedback) and optionally ``xi``.

    Returns
    -------
    DiscreteLTI
        Input y, output u.
    """
    if not isinstance(g, OptimalGPC):
        raise LTIError(f"expected an OptimalGPC, got {type(g).__name__}")
    if g.observer is None:
        raise LTIError("the feedback controller from y needs the Kalman predictor: build OptimalGPC(..., observer='kalman')")
    return g.feedback_controller()


def rst_feedback_controller(R, S, Ts):
    """u = -S(z^-1)/R(z^-1) y as a SISO DiscreteLTI (Clarke's GPC for a constant set point).

    Parameters
    ----------
    R, S : array_like
        Polynomials in z^-1 (coefficient of z^0 first); R monic.
    Ts : float
    """
    R = np.atleast_1d(np.asarray(R, dtype=float))
    S = np.atleast_1d(np.asarray(S, dtype=float))
    if R[0] == 0:
        raise LTIError("R(z^-1) must have a nonzero constant term")
    n = max(R.size, S.size)
    den = np.concatenate([R, np.zeros(n - R.size)])     # z^(n-1) R(z^-1): descending powers of z
    num = -np.concatenate([S, np.zeros(n - S.size)])
    from ..plant.lti import tf_to_ss

    return tf_to_ss(num / den[0], den / den[0], Ts=Ts)


def frequency_response(sys, omegas):
    """The frequency response G(e^{j w Ts}) = C (zI - A)^-1 B + D of a discrete system.

    Evaluated by python-control (``control.StateSpace.__call__`` at z = e^{j w Ts},
    in the order of ``omegas``).

    Parameters
    ----------
    sys : DiscreteLTI
        Sampled with period ``Ts``.
    omegas : array_like
        Frequencies in rad/s.

    Returns
    -------
    ndarray (len(omegas), ny, nu)
        Complex gains.

    Raises
    ------
    LTIError
        For a continuous system.
    """
    if sys.continuous:
        raise LTIError("frequency_response takes a sampled system (DiscreteLTI), got a continuous one; "
                       "discretize it first")
    z = np.exp(1j * np.atleast_1d(np.asarray(omegas, dtype=float)) * sys.Ts)
    return np.moveaxis(sys.to_control()(z, squeeze=False), -1, 0)


def input_sensitivity(plant, controller, omegas):
    """S_i = (I - K P)^-1 at each frequency (Kobayashi et al. 1999, Fig. 5(a)); array (len(w), nu, nu)."""
    P = frequency_response(plant, omegas)
    K = frequency_response(controller, omegas)
    nu = P.shape[2]
    return np.array([np.linalg.inv(np.eye(nu) - k @ p) for p, k in zip(P, K)])


def noise_to_input(plant, controller, omegas):
    """T_nu = (I - K P)^-1 K at each frequency (Kobayashi et al. 1999, Fig. 5(b)); array (len(w), nu, ny)."""
    P = frequency_response(plant, omegas)
    K = frequency_response(controller, omegas)
    nu = P.shape[2]
    return np.array([np.linalg.solve(np.eye(nu) - k @ p, k) for p, k in zip(P, K)])


def gain_characteristics(plant, controller, omegas):
    """|S_i| and |T_nu| of a SISO loop in dB, as a dict with ``omega``, ``input_sensitivity_db``,
    ``noise_to_input_db`` (the two gain plots of Kobayashi et al. 1999, Fig. 5)."""
    Si = input_sensitivity(plant, controller, omegas)[:, 0, 0]
    Tn = noise_to_input(plant, controller, omegas)[:, 0, 0]
    return {"omega": np.asarray(omegas, dtype=float), "input_sensitivity_db": 20 * np.log10(np.abs(Si)),
            "noise_to_input_db": 20 * np.log10(np.abs(Tn))}
