"""Recursive least squares (RLS) identification of an ARX model (Yanou et al., eqs 55-59).

Yanou et al. (Yanou, Minami, Matsuno, *A self-tuning controller using the strong
stability rate*, section 4.2) identifies the plant

    A(z^-1) y(t) = z^-km B(z^-1) u(t),   A = 1 + a_1 z^-1 + ... + a_n z^-n,
                                         B = b_0 + b_1 z^-1 + ... + b_m z^-m,

written as y(t) = θᵀψ(t) + (noise) with (eqs 58-59)::

    θ    = [a_1, ..., a_n, b_0, ..., b_m]ᵀ,
    ψ(t) = [-y(t-1), ..., -y(t-n), u(t-km), ..., u(t-km-m)]ᵀ,

by the recursion (eqs 55-57)::

    ε(t) = y(t) - θ̂ᵀ(t-1) ψ(t)
    θ̂(t) = θ̂(t-1) + Γ(t-1) ψ(t) ε(t) / (1 + ψᵀ(t) Γ(t-1) ψ(t))
    Γ(t) = Γ(t-1) - Γ(t-1) ψ(t) ψᵀ(t) Γ(t-1) / (1 + ψᵀ(t) Γ(t-1) ψ(t))

with Γ(0) = 10 I in the paper.  The sign convention is the paper's: the
coefficients of A are estimated, so for its plant y = 0.8 z^-1/(1 - 0.9 z^-1) u
(eq 41) the true values are a_1 = -0.9, b_0 = 0.8 (the regressor carries
-y(t-1)).

An optional forgetting factor ρ in (0, 1] (not in the paper; ρ = 1 gives
eqs 55-56 exactly) replaces the 1 in both denominators by ρ and divides the
updated Γ by ρ, so that old data are discounted by ρ per sample.

Robust update (not in the paper)
--------------------------------
Eqs 55-57 take every measurement at face value: one outlier y(t) = 1e10
moves θ̂ by Γψε/(1 + ψᵀΓψ) and, through the regressor of the following
samples, loses the estimate (and the self-tuning loop built on it) for good.
With an outlier threshold k (``outlier_threshold``) each update first tests
the a-priori error against a running scale of the normalised errors::

    ε(t) = y(t) - θ̂ᵀ(t-1) ψ(t)                (eq 57)
    d(t) = ρ + ψᵀ(t) Γ(t-1) ψ(t)               (the denominator of eqs 55-56)
    b(t) = k max(s(t-1), s_min)
    y(t) is an outlier when |ε(t)| > b(t) √d(t)

A sample that is not an outlier updates θ̂ and Γ by eqs 55-56 and the scale
s(t) = λ_s s(t-1) + (1 - λ_s) |ε(t)|/√d(t) (s(0) = s_min, λ_s = 0.95).  An
outlier is not used: θ̂ and Γ stay, and the measurement the controller keeps
is the prediction y_c(t) = θ̂ᵀ(t-1) ψ(t) (:attr:`RecursiveLeastSquares.cleaned`,
y(t) itself, bit for bit, otherwise): the self-tuning controller stores y_c
as y(t) in its past, so that an outlier enters neither the next regressors
nor its law.  ε/√d is the innovation normalised by its standard deviation
under the RLS model (the variance of ε is σ² d when Γ is the parameters'
covariance over σ²), so s is the mean absolute normalised error of the last
~20 samples (0.8 σ for Gaussian noise: k = 8 is about 6.4 σ) and s_min
(``outlier_scale``, in the units of y) is the smallest scale that counts as
noise.  A real change of the plant or a load is not locked out: from the
second outlier in a row on, s(t) = λ_s s(t-1) + (1 - λ_s) b(t), which
multiplies the bound by 1.35 (k = 8) per sample once s >= s_min, so a
lasting offset D is taken after a number of samples that grows as
ln D / ln 1.35 (21 for D = 100 with the defaults, from a noise-free
estimate whose s is below s_min), during which the law sees the model's
prediction; an isolated outlier leaves s as it was (hostile input that
alternates cannot raise the bound).

The covariance is bounded: Γ(t-1) is reset to Γ(0) when ψᵀΓψ is negative or
not finite (Γ lost positive definiteness, and d could vanish), and Γ(t) is
reset to Γ(0) when a diagonal entry is not positive, an entry is not finite,
or its trace exceeds :data:`COVARIANCE_CAP` times that of Γ(0) (the wind-up of
a forgetting factor without excitation); :attr:`RecursiveLeastSquares.covariance_resets`
counts them.  With ρ = 1 and a nominal loop neither happens.  d >= ρ > 0 at
every division.  A regressor whose ψᵀΓψ overflows (after set points near the
largest finite value) leaves θ̂ not finite, and the controller's overflow
check resets everything (:mod:`mpcgen.control.base`, status ``"numeric"``).

Every inner product of the update (θ̂ᵀψ, Γψ row by row, ψᵀΓψ) is :func:`ordered_dot`: the sum
from 0.0 in index order, one rounding per product and per addition, which is what the generated C
(``stc.c.j2``) does.  ``numpy``'s ``@`` would hand them to BLAS, whose matrix-vector kernels fuse
multiply-adds: one last bit in Γψ, amplified by a closed loop near its limits, separated the C from
this reference by 9e-10 in 1000 samples of ``mpcgen verify``.

Under the equation-error model A y = z^-km B u + ξ with white ξ the
estimates are consistent; if the noise is added to the measured output
instead (y_m = y + ξ) the regression error A ξ is coloured and correlated
with ψ, and the estimates are biased (see
:mod:`mpcgen.control.strong_stability` for the effect on Yanou et al.'s example).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import DimensionError, GPCDesignError
from ..normalize import as_vector

__all__ = ["RecursiveLeastSquares", "recursive_least_squares", "arx_regressor", "ordered_dot", "SCALE_MEMORY",
           "COVARIANCE_CAP", "DEFAULT_OUTLIER_THRESHOLD", "DEFAULT_OUTLIER_SCALE"]

#: λ_s, the forgetting factor of the running scale of the normalised errors (about 20 samples).
SCALE_MEMORY = 0.95
#: Γ is reset to Γ(0) when its trace exceeds this multiple of the trace of Γ(0).
COVARIANCE_CAP = 1e3
#: The outlier threshold k of the self-tuning GPC (in running scales of the normalised error).
DEFAULT_OUTLIER_THRESHOLD = 8.0
#: The smallest scale s_min of the normalised error that counts as noise (units of y).
DEFAULT_OUTLIER_SCALE = 0.1


def ordered_dot(a, b):
    """a[0] b[0] + a[1] b[1] + ... summed from 0.0 in index order, one rounding per operation.

    What the generated C's dot product (``NAME_dot``) does, operation for operation.  ``numpy``'s
    ``@`` goes to BLAS, whose kernels may fuse a multiply and an add (FMA) or sum in blocks: with
    OpenBLAS 0.3.31 (Haswell kernels) ``G @ psi`` differs from this sum in the last bit for 42 % of
    random 2 x 2 products, and a closed loop that amplifies such a bit then separates the C from
    the reference (see the module).

    Parameters
    ----------
    a, b : array_like
        Two 1-D arrays of the same length.

    Returns
    -------
    float

    Raises
    ------
    DimensionError
        a and b are not 1-D arrays of the same length.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim != 1 or a.shape != b.shape:
        raise DimensionError(f"ordered_dot needs two 1-D arrays of the same length, got shapes {a.shape} and "
                             f"{b.shape}")
    acc = 0.0
    for x, y in zip(a.tolist(), b.tolist()):
        acc += x * y
    return acc


def _forgetting(value):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise GPCDesignError(f"forgetting must be a number in (0, 1], got {value!r}")
    value = float(value)
    if not math.isfinite(value) or not 0.0 < value <= 1.0:
        raise GPCDesignError(f"forgetting must be a number in (0, 1], got {value!r}")
    return value


def _outlier_settings(threshold, scale):
    if threshold is None:
        return None, None
    for name, value, low in (("outlier_threshold", threshold, 1.0), ("outlier_scale", scale, 0.0)):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(value)) or not float(value) > low:
            raise GPCDesignError(f"{name} must be a finite number > {low:g}, got {value!r}")
    return float(threshold), float(scale)


def _gamma0(value, n):
    """Γ(0): a positive scalar (times I) or a symmetric positive definite n x n matrix."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise DimensionError(f"Gamma0 must be a positive number or a {n} x {n} matrix, got {value!r}") from None
    if arr.ndim == 0:
        if not math.isfinite(float(arr)) or float(arr) <= 0.0:
            raise GPCDesignError(f"Gamma0 must be positive definite: a scalar Gamma0 must be a finite "
                                 f"number > 0, got {float(arr)!r}")
        return float(arr) * np.eye(n)
    if arr.shape != (n, n):
        raise DimensionError(f"Gamma0 must be a positive number or a {n} x {n} matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DimensionError("Gamma0 contains NaN or Inf")
    scale = max(np.abs(arr).max(), 1e-300)
    if np.abs(arr - arr.T).max() > 1e-12 * scale:
        raise GPCDesignError(f"Gamma0 must be symmetric positive definite, got a non-symmetric matrix "
                             f"{arr.tolist()}")
    eig = np.linalg.eigvalsh(arr)
    if eig.min() <= 0.0:
        raise GPCDesignError(f"Gamma0 must be positive definite, got eigenvalues {eig.tolist()}")
    return 0.5 * (arr + arr.T)


def arx_regressor(y_past, u_past, n, m, delay=1):
    """ψ(t) of Yanou et al., eq 59, from the past signals.

    Parameters
    ----------
    y_past : array_like
        [y(t-1), y(t-2), ...], at least ``n`` values.
    u_past : array_like
        [u(t-1), u(t-2), ...], at least ``delay + m`` values.
    n : int
        Degree of A (number of a_i), n >= 0.
    m : int
        Degree of B (b_0 ... b_m), m >= 0.
    delay : int, optional
        The delay k_m >= 1 of eq 59 (1 in the paper's example, eq 17).

    Returns
    -------
    ndarray
        [-y(t-1), ..., -y(t-n), u(t-km), ..., u(t-km-m)], of length n + m + 1.

    Raises
    ------
    DimensionError
        Too few past values, or non-finite ones.
    GPCDesignError
        n or m negative, delay < 1.
    """
    n, m, delay = _order(n, "n", 0), _order(m, "m", 0), _order(delay, "delay", 1)
    y_past = as_vector(y_past, "y_past") if n else np.zeros(0)
    u_past = as_vector(u_past, "u_past")
    if y_past.size < n:
        raise DimensionError(f"y_past needs at least n = {n} values [y(t-1), ...], got {y_past.size}")
    if u_past.size < delay + m:
        raise DimensionError(f"u_past needs at least delay + m = {delay + m} values [u(t-1), ...], "
                             f"got {u_past.size}")
    return np.concatenate([-y_past[:n], u_past[delay - 1:delay + m]])


def _order(value, name, minimum):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise GPCDesignError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise GPCDesignError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


class RecursiveLeastSquares:
    """The RLS estimator of Yanou et al., eqs 55-57, with an optional forgetting factor and robust update.

    Parameters
    ----------
    theta0 : array_like
        Initial estimate θ̂(0) (the nominal parameters; 0.8 × the true ones in
        the paper's simulation).
    Gamma0 : float or array_like, optional
        Initial covariance Γ(0): a number g > 0 (Γ(0) = g I; the paper uses 10)
        or a symmetric positive definite matrix.
    forgetting : float, optional
        Forgetting factor ρ in (0, 1]; 1 (default) is eqs 55-56.
    outlier_threshold : float or None, optional
        k > 1 of the robust update (see the module); None (default): every
        sample is taken (eqs 55-57 as printed).
    outlier_scale : float, optional
        s_min > 0 of the robust update, in the units of y (0.1).

    Attributes
    ----------
    theta : ndarray
        The current estimate θ̂(t).
    Gamma : ndarray
        The current covariance Γ(t).
    epsilon : float
        The last prediction error ε(t) (eq 57); NaN before the first update.
    n_updates : int
        How many updates have been made.
    cleaned : float
        The measurement the last update kept: y(t), or the prediction θ̂ᵀψ for an outlier (NaN before the first).
    scale : float
        The running scale s(t) of the normalised errors (s_min after :meth:`reset`).
    outliers : int
        How many samples were taken as outliers.
    outlier_run : int
        How many samples in a row, up to the last one, were outliers.
    covariance_resets : int
        How many times Γ was reset to Γ(0) (see the module).

    Raises
    ------
    DimensionError
        theta0 not a finite 1-D array, Gamma0 of the wrong shape.
    GPCDesignError
        Gamma0 not positive definite, forgetting outside (0, 1], outlier_threshold not > 1,
        outlier_scale not > 0.
    """

    #: λ_s of the error scale (:data:`SCALE_MEMORY`).
    scale_memory = SCALE_MEMORY
    #: The trace multiple beyond which Γ is reset (:data:`COVARIANCE_CAP`).
    covariance_cap = COVARIANCE_CAP

    def __init__(self, theta0, Gamma0=10.0, forgetting=1.0, outlier_threshold=None,
                 outlier_scale=DEFAULT_OUTLIER_SCALE):
        self.theta0 = as_vector(theta0, "theta0")
        if self.theta0.size == 0:
            raise DimensionError("theta0 must have at least one entry, got an empty array")
        self.Gamma0 = _gamma0(Gamma0, self.theta0.size)
        self.forgetting = _forgetting(forgetting)
        self.outlier_threshold, self.outlier_scale = _outlier_settings(outlier_threshold, outlier_scale)
        self.reset()

    @property
    def n_params(self):
        """Number of parameters (len θ)."""
        return self.theta0.size

    def reset(self):
        """Return to θ̂(0) and Γ(0)."""
        self.theta = self.theta0.copy()
        self.Gamma = self.Gamma0.copy()
        self.epsilon = math.nan
        self.cleaned = math.nan
        self.n_updates = 0
        self.scale = self.outlier_scale if self.outlier_threshold is not None else math.nan
        self.outliers = 0
        self.outlier_run = 0
        self.covariance_resets = 0

    def predict(self, psi):
        """The one-step prediction θ̂ᵀ(t-1) ψ(t) of y(t)."""
        return ordered_dot(self.theta, as_vector(psi, "psi", self.n_params))

    def update(self, psi, y):
        """One step of eqs 55-57 with the regressor ψ(t) and the measurement y(t), robust if asked (see the module).

        Parameters
        ----------
        psi : array_like
            ψ(t), see :func:`arx_regressor` (eq 59).
        y : float
            y(t).

        Returns
        -------
        ndarray
            A copy of the new estimate θ̂(t).
        """
        psi = as_vector(psi, "psi", self.n_params)
        y = float(y)
        if not math.isfinite(y):
            raise DimensionError(f"y must be a finite number, got {y!r}")
        rho = self.forgetting
        yhat = ordered_dot(self.theta, psi)
        eps = y - yhat                                  # eq 57
        Gpsi = np.array([ordered_dot(row, psi) for row in self.Gamma])
        q = ordered_dot(psi, Gpsi)
        if not q >= 0.0 or not math.isfinite(q):        # Γ lost positive definiteness along ψ
            self.Gamma = self.Gamma0.copy()
            self.covariance_resets += 1
            Gpsi = np.array([ordered_dot(row, psi) for row in self.Gamma])
            q = ordered_dot(psi, Gpsi)
        denom = rho + q                                 # 1 + ψᵀΓψ for ρ = 1; >= ρ > 0
        self.epsilon = float(eps)
        self.n_updates += 1
        if self.outlier_threshold is not None:
            root = math.sqrt(denom)
            bound = self.outlier_threshold * max(self.scale, self.outlier_scale)
            if abs(eps) > bound * root:                 # an outlier: θ̂ and Γ are kept, y_c = θ̂ᵀψ
                if self.outlier_run:                    # the second in a row or later: the scale grows
                    lam_s = self.scale_memory
                    self.scale = lam_s * self.scale + (1.0 - lam_s) * bound
                self.outlier_run += 1
                self.cleaned = yhat
                self.outliers += 1
                return self.theta.copy()
            self.outlier_run = 0
            self.scale = self.scale_memory * self.scale + (1.0 - self.scale_memory) * (abs(eps) / root)
        self.theta = self.theta + Gpsi * (eps / denom)  # eq 55
        G = (self.Gamma - np.outer(Gpsi, Gpsi) / denom) / rho   # eq 56
        G = 0.5 * (G + G.T)                             # keep it symmetric against rounding
        if (not np.all(np.isfinite(G)) or np.min(np.diag(G)) <= 0.0
                or float(np.trace(G)) > float(self.covariance_cap * np.trace(self.Gamma0))):
            G = self.Gamma0.copy()
            self.covariance_resets += 1
        self.Gamma = G
        self.cleaned = y
        return self.theta.copy()

    def __repr__(self):
        return (f"RecursiveLeastSquares(n_params={self.n_params}, forgetting={self.forgetting:g}, "
                f"updates={self.n_updates})")


def recursive_least_squares(theta0, Gamma0=10.0, forgetting=1.0, outlier_threshold=None,
                            outlier_scale=DEFAULT_OUTLIER_SCALE):
    """Make a :class:`RecursiveLeastSquares` (the lowercase factory)."""
    return RecursiveLeastSquares(theta0, Gamma0=Gamma0, forgetting=forgetting, outlier_threshold=outlier_threshold,
                                 outlier_scale=outlier_scale)
