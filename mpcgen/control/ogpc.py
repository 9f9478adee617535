"""Optimal generalised predictive control (Kobayashi et al. 1999, section 2).

The plant x(t+1) = A x(t) + B u(t), y = C x (square: as many outputs as
inputs) with delay d.  The cost over the horizon N,

    J = ||Y - R||^2 + lambda ||U - Ubar||^2,   Ubar = 1 (x) ubar,  ubar = Tu r(t+N)   (eq 3)

with Y = G1 U + G2 x (eqs 8-10) and [Tx; Tu] = [[A - I, B]; [C, 0]]^-1 [0; I]
(eq 18), is minimised by U* = D^-1 (G1' (R - G2 x) + lambda Ubar),
D = G1'G1 + lambda I (eq 16); its first move is the law

    u(t) = Phi R(t+d) - F x(t)            (eqs 19-24)

with F = Cs D^-1 G1' G2 (eq 24) and Phi the feed-forward on
R(t+d) = [r(t+d); ...; r(t+N)] (eqs 20-23).  The closed loop Pi = A - B F has
unit DC gain from r to y.

The 2-DOF integrator of section 2.3 (its block diagram, Fig. 1, was lost in
extraction; this is the reconstruction of SPEC.md that satisfies eqs 29-36):
E~ = C (I - A + B F)^-1 (eq 31), h(t) = r(t) - E~ B Phi R(t+d) (eq 35),

    sigma(t+1) = sigma(t) + (r(t) - y(t) - h(t)) - E~ (x(t+1) - x(t)),   sigma(0) = 0,
    u(t) = Phi R(t+d) - F x(t) + J~ sigma(t),   J~ = (1 - xi) (E~ B)^-1   (eq 44).

Without model error or disturbance sigma stays 0, so the set-point response is
exactly that of the integrator-free law.  With unmeasured states the Kalman
predictor x^(t+1) = A x^ + B u + K (y - C x^) (eq 37) supplies x(t).
"""

from __future__ import annotations

import numpy as np

from ..errors import DimensionError, LTIError
from ..normalize import as_weight
from ..plant.lti import DiscreteLTI, as_discrete_lti
from ..plant.prediction import horizon_length, prediction_matrices
from .estimation import kalman_gain
from .base import Controller, complex_list

__all__ = ["OptimalGPC", "KalmanPredictor", "steady_state_gains", "pole_loci", "stabilizing_lambda_range"]


def steady_state_gains(sysd):
    """Tx and Tu of eq (18): x = Tx r, u = Tu r hold y = r at steady state.

    Raises
    ------
    LTIError
        If the plant is not square or has a zero at z = 1 (the matrix of
        eq 18 is singular).
    """
    sysd = as_discrete_lti(sysd, "steady_state_gains")
    A, B, C = sysd.A, sysd.B, sysd.C
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if m != p:
        hint = ("with more outputs than inputs use mpc or lqr with track = [...] naming the tracked ones" if p > m
                else "with more inputs than outputs use mpc or lqr (a minimum-norm steady state) or clarke")
        raise LTIError(f"steady-state gains need as many inputs as outputs, got {m} inputs, {p} outputs (the "
                       f"optimal GPC's steady state, eq 18, is square; {hint})")
    M = np.block([[A - np.eye(n), B], [C, np.zeros((p, m))]])
    if np.linalg.cond(M) > 1e12:
        raise LTIError("the plant has a zero at z = 1 (or a pole there that cancels): [[A-I, B], [C, 0]] "
                       "is singular, so no steady state tracks a constant set point (Kobayashi et al. 1999, eq 18)")
    T = np.linalg.solve(M, np.vstack([np.zeros((n, p)), np.eye(p)]))
    return T[:n], T[n:]


class KalmanPredictor:
    """Steady-state Kalman predictor x^(t+1) = A x^ + B u + K (y - C x^) (Kobayashi et al. 1999, eq 37).

    Parameters
    ----------
    sysd : DiscreteLTI
    process_cov : array_like, optional
        Covariance of the process noise entering the state; B B' by default
        (the tank example of Kobayashi et al. 1999, section 3.2).
    meas_var : float or array_like, optional
        Measurement noise (co)variance, 1e-3 by default (Kobayashi et al. 1999, section 3.2).

    Attributes
    ----------
    K : ndarray
        Predictor gain A P C' (C P C' + R)^-1 with P from the discrete Riccati equation.
    P : ndarray
        Stationary prediction-error covariance.
    """

    def __init__(self, sysd, process_cov=None, meas_var=1e-3):
        sysd = as_discrete_lti(sysd, "KalmanPredictor")
        A, B, C = sysd.A, sysd.B, sysd.C
        n, p = A.shape[0], C.shape[0]
        Q = B @ B.T if process_cov is None else np.asarray(process_cov, dtype=float)
        R = np.asarray(meas_var, dtype=float)
        R = R * np.eye(p) if R.ndim == 0 else (np.diag(R) if R.ndim == 1 else R)
        if Q.shape != (n, n):
            raise DimensionError(f"process_cov must be {n}x{n}, got shape {Q.shape}")
        if R.shape != (p, p):
            raise DimensionError(f"meas_var must be a scalar or {p}x{p}, got shape {R.shape}")
        if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(R))):
            raise DimensionError("Kalman covariances contain NaN or Inf")
        if np.min(np.linalg.eigvalsh(R)) <= 0:
            raise DimensionError("meas_var must be positive definite")
        self.K, self.P = kalman_gain(A, C, Q, R, "predictor", "Kalman predictor")
        self.A, self.B, self.C = A, B, C

    def predict(self, xhat, u, y):
        """x^(t+1) from x^(t), u(t) and y(t)."""
        return self.A @ xhat + self.B @ u + self.K @ (y - self.C @ xhat)


class OptimalGPC(Controller):
    """The optimal GPC of Kobayashi et al. 1999 with its 2-DOF integrator and Kalman predictor.

    Parameters
    ----------
    sysd : DiscreteLTI
        Square plant (as many outputs as inputs) without a zero at z = 1.
    N : int
        Prediction horizon.
    lam : float or array_like
        Input weight lambda (scalar, per-input diagonal, or matrix).
    d : int, optional
        The prediction's delay in samples: the predicted outputs are
        y(t+d) ... y(t+N) and the free inputs u(t) ... u(t+N-d).  It is the
        plant's, the smallest j with C A^(j-1) B != 0 (one sample of the hold
        plus the dead time in samples of a model that declares one; the smallest
        over every input-output pair of a MIMO plant), computed when omitted; a
        given d is a check and is refused when it differs (a d larger than the
        plant's drops inputs that reach the predicted outputs: a wrong model).
    xi : float, optional
        Integrator parameter 0 <= xi < 1 of eq (44); ``None`` for no integrator.
    observer : {None, "kalman"} or KalmanPredictor, optional
        ``None``: the state is measured and :meth:`step` takes x;
        ``"kalman"`` (default covariances) or a :class:`KalmanPredictor`:
        :meth:`step` takes y.

    Attributes
    ----------
    G1, G2 : ndarray
        Prediction matrices (eqs 9-10).
    Phi : ndarray, shape (nu, ny (N-d+1))
        Feed-forward gain on R(t+d) (eqs 20-23).
    F : ndarray, shape (nu, nx)
        State feedback gain (eq 24).
    Tx, Tu : ndarray
        Steady-state gains (eq 18).
    Etilde : ndarray
        C (I - A + B F)^-1 (eq 31).
    Jtilde : ndarray or None
        Integral gain (1 - xi)(E~ B)^-1 (eq 44).
    measures : str
        ``"state"`` without an observer, ``"output"`` with the Kalman predictor.
    horizon : int
        N: :meth:`step` reads r(t) ... r(t+N).
    """

    kind = "ogpc"

    def __init__(self, sysd, N, lam, d=None, xi=None, observer=None):
        sysd = as_discrete_lti(sysd, "OptimalGPC")
        self.sys = sysd
        self.G1, self.G2 = prediction_matrices(sysd, N, d)
        delay = sysd.delay(jmax=N)
        if d is not None and int(d) != delay:
            why = ("a larger d leaves inputs that reach the predicted outputs out of the prediction, a wrong model"
                   if d > delay else "a smaller d predicts outputs that no free input reaches")
            raise LTIError(f"d = {int(d)} disagrees with the plant's delay of {delay} sample{'s' if delay != 1 else ''} "
                           f"(the smallest j with C A^(j-1) B != 0): {why}; omit d, and declare a dead time in the "
                           "model (ModelBuilder.delay), where it becomes part of the plant")
        self.d = delay
        self.N = int(N)
        A, B, C = sysd.A, sysd.B, sysd.C
        nx, nu, ny = sysd.nx, sysd.nu, sysd.ny
        L = horizon_length(self.N, self.d)
        self.L = L
        self.Tx, self.Tu = steady_state_gains(sysd)
        W = as_weight(lam, nu, "lam")
        self.lam = W
        Wbar = np.kron(np.eye(L), W)
        D = self.G1.T @ self.G1 + Wbar                             # eq (16)
        ev = np.linalg.eigvalsh(0.5 * (D + D.T))
        if np.min(ev) <= 1e-14 * max(1.0, np.abs(D).max()):
            if np.min(np.linalg.eigvalsh(np.atleast_2d(W))) > 0:    # lambda > 0: rounding, not a singular weight
                cond = np.max(ev) / np.min(ev) if np.min(ev) > 0 else np.inf
                raise LTIError(f"G1'G1 + lambda I is ill-conditioned for lambda = {lam!r} and N = {self.N}: "
                               f"condition number {cond:.3g} (its smallest eigenvalue is lost in the rounding of "
                               "the largest); use a larger lambda or a shorter horizon N")
            raise LTIError(f"G1'G1 + lambda I is singular for lambda = {lam!r}: use lambda > 0")
        self.D = D
        Dinv = np.linalg.inv(D)
        first = Dinv[:nu]                                          # Cs^(N-d+1) D^-1
        self.F = first @ self.G1.T @ self.G2                       # eq (24)
        Phi = first @ self.G1.T                                    # [a_d ... a_N], eq (21)
        ones = np.kron(np.ones((L, 1)), np.eye(nu))
        Phi[:, (L - 1) * ny:] += first @ Wbar @ ones @ self.Tu     # lambda Cs D^-1 Ubar with ubar = Tu r(t+N)
        self.Phi = Phi
        self.Pi = A - B @ self.F
        M = np.eye(nx) - self.Pi
        self.Etilde = C @ np.linalg.inv(M)                         # eq (31)
        self.xi = xi
        if xi is not None:
            if not (isinstance(xi, (int, float, np.floating)) and 0 <= xi < 1):
                raise LTIError(f"xi must be in [0, 1) (eq 44), got {xi!r}")
            self.Jtilde = (1 - xi) * np.linalg.inv(self.Etilde @ B)   # eq (44)
        else:
            self.Jtilde = None
        if observer is None:
            self.observer = None
        elif isinstance(observer, KalmanPredictor):
            self.observer = observer
        elif observer == "kalman":
            self.observer = KalmanPredictor(sysd)
        else:
            raise LTIError(f"observer must be None, 'kalman' or a KalmanPredictor, got {observer!r}")
        self.horizon = self.N
        self.reset()

    @property
    def measures(self):
        """``"state"`` without an observer, ``"output"`` with the Kalman predictor."""
        return "state" if self.observer is None else "output"

    # ------------------------------------------------------------------ analysis
    def poles(self):
        """Closed-loop poles: eigenvalues of Pi = A - B F (section 2.2)."""
        return np.linalg.eigvals(self.Pi)

    def closed_loop_matrix(self):
        """Pi = A - B F with the state measured; None with the Kalman predictor (the loop has more states)."""
        return self.Pi if self.observer is None else None

    def feedback_controller(self):
        """The law with its Kalman predictor and integrator as an LTI controller y -> u (r = 0), or None.

        With h = 0 and R = 0 (constant set point, deviation variables), in the
        state (x^, sigma)::

            x^+    = (A - B F - K C) x^ + B J~ sigma + K y
            sigma+ = sigma - y - E~ (x^+ - x^)
            u      = -F x^ + J~ sigma

        None with the state measured (there is no controller from y alone).
        """
        if self.observer is None:
            return None
        A, B, C = self.sys.A, self.sys.B, self.sys.C
        K, F, E = self.observer.K, self.F, self.Etilde
        n, p = A.shape[0], C.shape[0]
        J = self.Jtilde if self.Jtilde is not None else np.zeros((B.shape[1], p))
        Ax = A - B @ F - K @ C
        Ac = np.block([[Ax, B @ J], [-E @ (Ax - np.eye(n)), np.eye(p) - E @ B @ J]])
        Bc = np.vstack([K, -(np.eye(p) + E @ K)])
        Cc = np.hstack([-F, J])
        if self.Jtilde is None:  # no integrator: drop sigma
            Ac, Bc, Cc = Ax, K, -F
        return DiscreteLTI(Ac, Bc, Cc, np.zeros((Cc.shape[0], p)), Ts=self.sys.Ts,
                           input_names=self.sys.output_names, output_names=self.sys.input_names)

    def is_stable(self):
        """Whether every closed-loop pole lies inside the unit circle."""
        return bool(np.max(np.abs(self.poles())) < 1)

    def dc_gain(self):
        """Steady-state gain from a constant set point to y: E~ B Phi (1 (x) I); the identity."""
        ones = np.kron(np.ones((self.L, 1)), np.eye(self.sys.ny))
        return self.Etilde @ self.sys.B @ self.Phi @ ones

    def h(self, r_now, R):
        """h(t) = r(t) - E~ B Phi R(t+d) (eq 35); zero for a constant set point (eq 36)."""
        return r_now - self.Etilde @ self.sys.B @ (self.Phi @ R)

    # ------------------------------------------------------------------ running
    def reset(self, x0=None):
        """Clear the integrator and the stored past; set the state estimate to ``x0`` (zeros)."""
        super().reset()
        nx = self.sys.nx
        self.sigma = np.zeros(self.sys.ny)
        self.xhat = np.zeros(nx) if x0 is None else np.asarray(x0, dtype=float).reshape(nx).copy()
        self._prev = None  # (x, y, r_now, h) of the previous sample

    def numeric_state(self):
        """sigma, the estimate and the stored past (x, y, r, h of the previous sample)."""
        return [self.sigma, self.xhat] + list(self._prev or ())

    def state_and_output(self, meas):
        """(x, y) used at this sample: the measured state, or the estimate and the measured output."""
        if self.observer is None:
            return meas, self.sys.C @ meas
        return self.xhat, meas

    def law(self, x, r_future, sigma=None):
        """u(t) = Phi R(t+d) - F x(t) (+ J~ sigma) without touching the controller state."""
        R = self.window(r_future)[self.d:].reshape(-1)
        u = self.Phi @ R - self.F @ np.asarray(x, dtype=float)
        if self.Jtilde is not None and sigma is not None:
            u = u + self.Jtilde @ sigma
        return u

    def _step(self, meas, r):
        """One sample: observer, integrator, law (see :meth:`Controller.step`)."""
        x, y = self.state_and_output(meas)
        R = r[self.d:].reshape(-1)
        r_now = r[0]
        if self.Jtilde is not None and self._prev is not None:
            x_prev, y_prev, r_prev, h_prev = self._prev
            self.sigma = self.sigma + (r_prev - y_prev - h_prev) - self.Etilde @ (x - x_prev)
        u = self.Phi @ R - self.F @ x
        if self.Jtilde is not None:
            u = u + self.Jtilde @ self.sigma
            self._prev = (x.copy(), y.copy(), r_now.copy(), self.h(r_now, R))
        if self.observer is not None:
            self.xhat = self.observer.predict(x, u, y)
        return u

    def gains(self):
        """Phi, F, J~, E~, Tx, Tu, the closed-loop poles, the DC gain and the Kalman gain."""
        return {"N": self.N, "d": self.d, "Phi": self.Phi.tolist(), "F": self.F.tolist(), "Tx": self.Tx.tolist(),
                "Tu": self.Tu.tolist(), "Jtilde": None if self.Jtilde is None else self.Jtilde.tolist(),
                "Etilde": self.Etilde.tolist(), "poles": complex_list(self.poles()),
                "dc_gain": self.dc_gain().tolist(),
                "kalman_gain": None if self.observer is None else self.observer.K.tolist()}

    def to_ir(self):
        """The IR of the closed-form law (:func:`mpcgen.codegen.ir.ogpc_ir`)."""
        from ..codegen.ir import ogpc_ir

        return ogpc_ir(self)


def pole_loci(sysd, N, lams, d=None):
    """Closed-loop poles of the optimal GPC for each lambda (Kobayashi et al. 1999, section 2.2).

    Parameters
    ----------
    sysd : DiscreteLTI
    N : int
    lams : array_like
        Input weights to sweep (positive).
    d : int, optional

    Returns
    -------
    ndarray, shape (len(lams), nx)
        Eigenvalues of A - B F for each lambda, each row sorted by modulus.
    """
    out = []
    for lam in np.asarray(lams, dtype=float):
        p = OptimalGPC(sysd, N, lam, d).poles()
        out.append(p[np.argsort(np.abs(p))])
    return np.array(out)


def stabilizing_lambda_range(sysd, N, lams, d=None):
    """The intervals of lambda (from a sweep) for which A - B F is stable.

    Returns
    -------
    list of (float, float)
        Each (lo, hi) is a run of consecutive swept values that stabilise;
        the true limits lie between the last stable and first unstable values.
    """
    lams = np.sort(np.asarray(lams, dtype=float))
    ok = [OptimalGPC(sysd, N, lam, d).is_stable() for lam in lams]
    runs, start = [], None
    for i, (lam, good) in enumerate(zip(lams, ok)):
        if good and start is None:
            start = lam
        if not good and start is not None:
            runs.append((start, lams[i - 1]))
            start = None
    if start is not None:
        runs.append((start, lams[-1]))
    return runs
