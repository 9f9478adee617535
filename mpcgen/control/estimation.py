"""State and disturbance estimation for offset-free MPC: disturbance models and a steady-state Kalman filter.

An unmeasured constant disturbance d enters the design model

    x+ = A x + B u + Bd d,    y = C x + Cd d,    d+ = d

as an input disturbance (``Bd = B``, ``Cd = 0``: d adds to the input the plant
receives) or an output disturbance (``Bd = 0``, ``Cd = I``: d adds to the
measured outputs).  The augmented system (x, d) must be detectable from y,
which needs ``rank [[A - I, Bd], [C, Cd]] = nx + nd`` (Pannocchia and Rawlings
2003) besides (A, C) detectable; :class:`DisturbanceModel` checks both.

:class:`KalmanFilter` is the steady-state Kalman filter of the augmented
system in its "current estimate" form: at sample t the measurement y(t)
corrects the prediction x̂(t|t-1) into x̂(t|t), the controller uses x̂(t|t),
and the applied input gives the next prediction.  The offset-free property
follows from the disturbance estimate: at a steady state of the loop
y - C x̂ - Cd d̂ = 0, so the target computed from d̂ puts y on r.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..errors import DimensionError, LTIError

__all__ = ["DISTURBANCE_KINDS", "DisturbanceModel", "KalmanFilter", "kalman_gain"]

#: The disturbance models of offset-free MPC.
DISTURBANCE_KINDS = ("none", "input", "output")


def _cov(value, n, name):
    """A symmetric positive semidefinite n x n covariance from a scalar, n variances or a matrix."""
    M = np.asarray(value, dtype=float)
    if M.ndim == 0:
        M = float(M) * np.eye(n)
    elif M.ndim == 1 and M.size == n:
        M = np.diag(M)
    elif M.ndim == 1 and M.size == 1:
        M = float(M[0]) * np.eye(n)
    if M.shape != (n, n):
        raise DimensionError(f"{name} must be a variance, {n} variances or a {n}x{n} matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise DimensionError(f"{name} contains NaN or Inf")
    M = 0.5 * (M + M.T)
    if np.min(np.linalg.eigvalsh(M)) < -1e-12 * max(1.0, np.abs(M).max()):
        raise DimensionError(f"{name} must be positive semidefinite")
    return M


def kalman_gain(A, C, Q, R, form, what, hint=""):
    """The steady-state Kalman gain of x+ = A x + w, y = C x + v (cov w = Q, cov v = R) and its covariance.

    P is the stationary prediction-error covariance, the stabilising solution of the
    discrete algebraic Riccati equation P = A P Aᵀ - A P Cᵀ (C P Cᵀ + R)⁻¹ C P Aᵀ + Q
    (the DARE of (Aᵀ, Cᵀ, Q, R), solved by ``scipy.linalg.solve_discrete_are``).  The
    filter gain corrects the prediction with the current measurement,
    L = P Cᵀ (C P Cᵀ + R)⁻¹; the predictor gain, used in
    x̂(t+1) = A x̂ + B u + K (y - C x̂) (Kobayashi et al. 1999, eq 37), is K = A L.

    Parameters
    ----------
    A : ndarray (n, n)
    C : ndarray (p, n)
    Q : ndarray (n, n)
        Process noise covariance (symmetric positive semidefinite).
    R : ndarray (p, p)
        Measurement noise covariance (positive definite).
    form : {"filter", "predictor"}
        Which gain to return: L (current-estimate form) or K = A L (one-step predictor).
    what : str
        The estimator's name in the error message ("Kalman predictor", "Kalman filter").
    hint : str, optional
        Appended to the error message when the Riccati equation has no stabilising solution.

    Returns
    -------
    gain : ndarray (n, p)
    P : ndarray (n, n)

    Raises
    ------
    LTIError
        If the Riccati equation has no stabilising solution ((A, C) not detectable, or
        a mode on the unit circle that the noise does not excite).
    ValueError
        If ``form`` is neither "filter" nor "predictor".
    """
    if form not in ("filter", "predictor"):
        raise ValueError(f"form must be 'filter' or 'predictor', got {form!r}")
    try:
        P = sla.solve_discrete_are(A.T, C.T, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise LTIError(f"{what}: the Riccati equation has no stabilising solution ({exc}){hint}") from None
    G = A @ P if form == "predictor" else P
    return G @ C.T @ np.linalg.inv(C @ P @ C.T + R), P


class DisturbanceModel:
    """Where the estimated constant disturbance enters: none, the inputs or the outputs.

    Parameters
    ----------
    sysd : DiscreteLTI
    kind : {"none", "input", "output"}

    Attributes
    ----------
    kind : str
    nd : int
        Number of disturbance states (nu for input, ny for output, 0 for none).
    Bd, Cd : ndarray
        (nx, nd) and (ny, nd).
    names : list of str
        ``d[u1]`` ... or ``d[y1]`` ...

    Raises
    ------
    LTIError
        The augmented system is not detectable: ``rank [[A - I, Bd], [C, Cd]] < nx + nd``
        (more disturbances than outputs, or an integrating plant with an output disturbance,
        or a plant zero at z = 1), or (A, C) is not detectable.
    """

    def __init__(self, sysd, kind="input"):
        if kind not in DISTURBANCE_KINDS:
            raise LTIError(f"disturbance must be one of {', '.join(DISTURBANCE_KINDS)}, got {kind!r}")
        A, B, C = sysd.A, sysd.B, sysd.C
        nx, nu, ny = sysd.nx, sysd.nu, sysd.ny
        self.kind = kind
        if kind == "input":
            self.Bd, self.Cd = B.copy(), np.zeros((ny, nu))
            self.names = [f"d[{n}]" for n in sysd.input_names]
        elif kind == "output":
            self.Bd, self.Cd = np.zeros((nx, ny)), np.eye(ny)
            self.names = [f"d[{n}]" for n in sysd.output_names]
        else:
            self.Bd, self.Cd = np.zeros((nx, 0)), np.zeros((ny, 0))
            self.names = []
        self.nd = self.Bd.shape[1]
        self._check_detectable(A, C, nx, ny)

    def _check_detectable(self, A, C, nx, ny):
        ev, V = np.linalg.eig(A)
        for lam, v in zip(ev, V.T):       # PBH test on the unstable and marginal modes of A
            if abs(lam) >= 1.0 - 1e-9 and np.linalg.norm(C @ v) <= 1e-9 * max(1.0, np.linalg.norm(v)):
                raise LTIError(f"(A, C) is not detectable: the mode at {lam:.6g} does not reach the outputs")
        if self.nd == 0:
            return
        M = np.block([[A - np.eye(nx), self.Bd], [C, self.Cd]])
        rank = np.linalg.matrix_rank(M, tol=1e-9 * max(1.0, np.abs(M).max()))
        if rank < nx + self.nd:
            why = (f"{self.nd} disturbances but only {ny} outputs" if self.nd > ny else
                   "the plant has a pole or a zero at z = 1 that the disturbance cannot be told apart from")
            raise LTIError(f"the {self.kind} disturbance model is not detectable: rank [[A - I, Bd], [C, Cd]] = "
                           f"{rank} < nx + nd = {nx + self.nd} ({why}); choose the other disturbance model")

    def augmented(self, sysd):
        """(Aa, Ba, Ca) of the augmented system with the state [x; d]."""
        nx, nd = sysd.nx, self.nd
        Aa = np.block([[sysd.A, self.Bd], [np.zeros((nd, nx)), np.eye(nd)]])
        Ba = np.vstack([sysd.B, np.zeros((nd, sysd.nu))])
        Ca = np.hstack([sysd.C, self.Cd])
        return Aa, Ba, Ca


class KalmanFilter:
    """Steady-state Kalman filter of the augmented system (x, d), current-estimate form.

    ``correct(y)``: x̂(t|t) = x̂(t|t-1) + L (y(t) - Ca x̂(t|t-1)); ``predict(u)``:
    x̂(t+1|t) = Aa x̂(t|t) + Ba u(t).  ``L = P Caᵀ (Ca P Caᵀ + Rv)⁻¹`` with P the
    stationary prediction-error covariance (the DARE of (Aaᵀ, Caᵀ, Qw, Rv)).

    Parameters
    ----------
    sysd : DiscreteLTI
    disturbance : DisturbanceModel
    process_cov : float or array_like, optional
        Covariance of the process noise on the states (scalar, per state or
        nx x nx); ``B Bᵀ`` by default (as the Kalman predictor of Kobayashi et al. 1999).
    disturbance_cov : float or array_like, optional
        Covariance of the random walk driving the disturbance (scalar, per
        disturbance or nd x nd), 1e-2 by default: larger tracks a changing
        disturbance faster, smaller rejects measurement noise better.
    meas_cov : float or array_like, optional
        Measurement noise covariance (scalar, per output or ny x ny), 1e-3 by default.

    Attributes
    ----------
    L : ndarray (nx + nd, ny)
    P : ndarray
    Aa, Ba, Ca : ndarray
    """

    def __init__(self, sysd, disturbance, process_cov=None, disturbance_cov=1e-2, meas_cov=1e-3):
        nx, ny, nd = sysd.nx, sysd.ny, disturbance.nd
        self.Aa, self.Ba, self.Ca = disturbance.augmented(sysd)
        Qx = sysd.B @ sysd.B.T if process_cov is None else _cov(process_cov, nx, "process_cov")
        Qd = _cov(disturbance_cov, nd, "disturbance_cov") if nd else np.zeros((0, 0))
        Rv = _cov(meas_cov, ny, "meas_cov")
        if np.min(np.linalg.eigvalsh(Rv)) <= 0:
            raise DimensionError("meas_cov must be positive definite")
        Qw = sla.block_diag(Qx, Qd)
        self.L, self.P = kalman_gain(self.Aa, self.Ca, Qw, Rv, "filter", "Kalman filter",
                                     "; check the disturbance model and the covariances")
        self.nx, self.nd = nx, nd
        self.Qw, self.Rv = Qw, Rv

    def correct(self, xa_pred, y):
        """x̂(t|t) from the prediction x̂(t|t-1) and the measurement y(t)."""
        return xa_pred + self.L @ (y - self.Ca @ xa_pred)

    def predict(self, xa, u):
        """x̂(t+1|t) from x̂(t|t) and the applied input u(t)."""
        return self.Aa @ xa + self.Ba @ u

    def closed_loop_poles(self):
        """Eigenvalues of the estimation error dynamics (I - L Ca) Aa (inside the unit circle)."""
        n = self.Aa.shape[0]
        return np.linalg.eigvals((np.eye(n) - self.L @ self.Ca) @ self.Aa)
