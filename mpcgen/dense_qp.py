"""The one condensed, dense QP form of every predictive controller.

At each sample t a predictive controller with constraints solves

    minimise  ½ zᵀ H z + (F p + f0)ᵀ z
    subject to  L p + l0  <=  Ac z  <=  U p + u0

where p is the controller's parameter vector at t (state or estimate, future
set points, previous input, integrator state: :attr:`DenseQP.p_names` says
which entries are which) and H, F, f0, Ac, L, l0, U, u0 are constant.  Rows may
be one-sided (-inf / +inf in l0 / u0).  Only F p, L p and U p are computed
on line, which is what the generated C does.

:class:`Constraints` collects the optional, per-channel bounds: input
amplitude, input rate (u(t-1) enters p), and soft output bounds with an
exact-penalty slack.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import DimensionError, MpcgenError

__all__ = ["Constraints", "DenseQP", "QPDefinitionError", "check_positive_definite", "soft_slack_terms", "SLACK_EPS"]


class QPDefinitionError(MpcgenError, ValueError):
    """Constraints or weights that do not define a strictly convex, consistent QP."""


def _channel_vector(value, n, name):
    """None, a scalar or n values -> float array of n (or None)."""
    if value is None:
        return None
    arr = np.atleast_1d(np.asarray(value, dtype=float)).reshape(-1)
    if arr.size == 1:
        arr = np.repeat(arr, n)
    if arr.size != n:
        raise QPDefinitionError(f"{name} has {arr.size} values, expected 1 or {n} (one per channel)")
    if np.any(np.isnan(arr)):
        raise QPDefinitionError(f"{name} contains NaN")
    return arr


@dataclass
class Constraints:
    """Optional per-channel bounds of a predictive controller.

    Attributes
    ----------
    u_min, u_max : array_like or None
        Input amplitude bounds (absolute input units of the controller's
        deviation model); -inf / +inf for one-sided.
    du_min, du_max : array_like or None
        Input rate bounds on u(t+k) - u(t+k-1), k = 0 .. (u(t-1) enters p).
    y_min, y_max : array_like or None
        Output bounds, always soft: violated at the cost ``soft_weight`` per
        unit (exact penalty, an l1 slack per output channel) plus a small
        quadratic term that keeps H positive definite.
    soft_weight : float
        Exact-penalty weight of the output slack (large enough that the soft
        bound holds whenever it can).
    """

    u_min: object = None
    u_max: object = None
    du_min: object = None
    du_max: object = None
    y_min: object = None
    y_max: object = None
    soft_weight: float = 1e4

    def normalised(self, nu, ny):
        """A copy with every bound as an array (or None), validated."""
        c = Constraints(
            _channel_vector(self.u_min, nu, "u_min"), _channel_vector(self.u_max, nu, "u_max"),
            _channel_vector(self.du_min, nu, "du_min"), _channel_vector(self.du_max, nu, "du_max"),
            _channel_vector(self.y_min, ny, "y_min"), _channel_vector(self.y_max, ny, "y_max"),
            float(self.soft_weight),
        )
        for lo, hi, name in ((c.u_min, c.u_max, "u"), (c.du_min, c.du_max, "du"), (c.y_min, c.y_max, "y")):
            if lo is not None and hi is not None and np.any(lo > hi):
                i = int(np.argmax(lo > hi))
                raise QPDefinitionError(f"{name}_min > {name}_max for channel {i}: {lo[i]:g} > {hi[i]:g}")
        if c.du_min is not None and np.any(c.du_min > 0):
            raise QPDefinitionError(f"du_min must be <= 0 (holding the input must be allowed), got {c.du_min}")
        if c.du_max is not None and np.any(c.du_max < 0):
            raise QPDefinitionError(f"du_max must be >= 0 (holding the input must be allowed), got {c.du_max}")
        if not (np.isfinite(c.soft_weight) and c.soft_weight > 0):
            raise QPDefinitionError(f"soft_weight must be a positive number, got {self.soft_weight!r}")
        return c

    def clip_input(self, u):
        """u clamped to the amplitude bounds (of a normalised Constraints)."""
        u = np.asarray(u, dtype=float)
        if self.u_min is not None:
            u = np.maximum(u, self.u_min)
        if self.u_max is not None:
            u = np.minimum(u, self.u_max)
        return u

    def clip_fallback(self, u, u_prev):
        """The input applied when the QP was not solved: within the first move's rate bounds around
        ``u_prev`` (if any), then within the amplitude bounds, which win (as in the QP's relaxation)."""
        u = np.asarray(u, dtype=float)
        if self.du_min is not None:
            u = np.maximum(u, np.asarray(u_prev, dtype=float) + self.du_min)
        if self.du_max is not None:
            u = np.minimum(u, np.asarray(u_prev, dtype=float) + self.du_max)
        return self.clip_input(u)

    @property
    def any(self):
        """Whether any bound is given."""
        return any(v is not None for v in (self.u_min, self.u_max, self.du_min, self.du_max, self.y_min, self.y_max))

    @property
    def has_rate(self):
        """Whether input rate bounds are given."""
        return self.du_min is not None or self.du_max is not None

    @property
    def has_output(self):
        """Whether (soft) output bounds are given."""
        return self.y_min is not None or self.y_max is not None


#: Relative quadratic weight of an output slack: eps = SLACK_EPS * max(1, max diag of the move block).
SLACK_EPS = 1e-8


def soft_slack_terms(h_max, soft_weight):
    """Cost and scaling of the output slacks of the exact-penalty soft bounds.

    The slack s >= 0 of a soft bound costs ``soft_weight * s + eps/2 * s^2``
    with ``eps = SLACK_EPS * h`` (``h = max(1, h_max)``, the largest diagonal
    entry of the moves' Hessian): the linear term makes the penalty exact, the
    tiny quadratic term keeps H positive definite.  Written in s directly, H
    would have a condition number of about ``1 / SLACK_EPS = 1e8``, beyond what
    float (or a dual active-set method in double near its tolerances) resolves.
    So the decision variable is the scaled slack ``s~ = s / c`` with
    ``c = sqrt(h / eps)``: the same QP, with quadratic weight ``h`` on ``s~``,
    linear weight ``soft_weight * c`` and ``-c s~`` (or ``+c s~``) in the
    output rows.

    Returns
    -------
    h_ss : float
        Diagonal Hessian entry of each scaled slack (``eps c^2 = h``).
    f_s : float
        Its linear cost (``soft_weight * c``).
    c : float
        The scale: the slack in output units is ``c * s~``.
    """
    h = max(1.0, float(h_max))
    eps = SLACK_EPS * h
    c = float(np.sqrt(h / eps))
    return h, float(soft_weight) * c, c


def check_positive_definite(H, what="H"):
    """Raise :class:`QPDefinitionError` unless H is symmetric positive definite; return its Cholesky factor."""
    if not np.allclose(H, H.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(H).max())):
        raise QPDefinitionError(f"{what} is not symmetric")
    try:
        return np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        ev = np.linalg.eigvalsh(0.5 * (H + H.T))
        raise QPDefinitionError(f"{what} is not positive definite (smallest eigenvalue {ev[0]:.3g})") from None


@dataclass
class DenseQP:
    """min ½ zᵀHz + (F p + f0)ᵀz  s.t.  L p + l0 <= Ac z <= U p + u0.

    Attributes
    ----------
    H : ndarray (nz, nz)
    F : ndarray (nz, np)
    f0 : ndarray (nz,)
    Ac : ndarray (nc, nz)
    L, U : ndarray (nc, np)
    l0, u0 : ndarray (nc,)
        Constant parts of the bounds (may hold -inf / +inf).
    p_names : list of str
        Name of each entry of p.
    z_names : list of str
        Name of each decision variable.
    row_kinds : list of str
        What each constraint row is ("u", "du", "y_soft", "slack").
    """

    H: np.ndarray
    F: np.ndarray
    f0: np.ndarray
    Ac: np.ndarray
    L: np.ndarray
    l0: np.ndarray
    U: np.ndarray
    u0: np.ndarray
    p_names: list = field(default_factory=list)
    z_names: list = field(default_factory=list)
    row_kinds: list = field(default_factory=list)

    def __post_init__(self):
        nz, npar = self.F.shape
        if self.H.shape != (nz, nz):
            raise DimensionError(f"H must be {nz}x{nz}, got {self.H.shape}")
        for name in ("H", "F", "f0", "Ac", "L", "U"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise QPDefinitionError(f"QP data {name} contains NaN or Inf")
        if np.any(np.isnan(self.l0)) or np.any(np.isnan(self.u0)):
            raise QPDefinitionError("QP bounds contain NaN")
        self.chol = check_positive_definite(self.H)

    @property
    def nz(self):
        """Number of decision variables."""
        return self.H.shape[0]

    @property
    def nc(self):
        """Number of constraint rows."""
        return self.Ac.shape[0]

    @property
    def np(self):
        """Length of the parameter vector p."""
        return self.F.shape[1]

    def at(self, p):
        """The QP data at a parameter: (H, f, Ac, lo, hi)."""
        p = np.asarray(p, dtype=float).reshape(-1)
        if p.size != self.np:
            raise DimensionError(f"p has {p.size} entries, expected {self.np} ({', '.join(self.p_names)})")
        return self.H, self.F @ p + self.f0, self.Ac, self.L @ p + self.l0, self.U @ p + self.u0

    def unconstrained(self, p):
        """argmin ½zᵀHz + fᵀz without constraints: -H⁻¹ f."""
        _, f, _, _, _ = self.at(p)
        y = np.linalg.solve(self.chol, -f)
        return np.linalg.solve(self.chol.T, y)

    def as_dict(self):
        """Lists for JSON (inf written as the strings 'inf' / '-inf')."""
        def lst(a):
            return [[("inf" if v == np.inf else "-inf" if v == -np.inf else float(v)) for v in row]
                    for row in np.atleast_2d(a)]
        return {"H": lst(self.H), "F": lst(self.F), "f0": lst(self.f0)[0], "Ac": lst(self.Ac),
                "L": lst(self.L), "l0": lst(self.l0)[0] if self.nc else [], "U": lst(self.U),
                "u0": lst(self.u0)[0] if self.nc else [], "p_names": self.p_names, "z_names": self.z_names,
                "row_kinds": self.row_kinds}
