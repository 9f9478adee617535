"""The one condensed, dense QP form of every predictive controller.

At each sample t a predictive controller with constraints solves

    minimise  ½ zᵀ H z + (F p + f0)ᵀ z
    subject to  L p + l0  <=  Ac z  <=  U p + u0

where p is the controller's parameter vector at t (state or estimate, future
set points, previous input, integrator state: :attr:`DenseQP.layout` says
which entries are which) and H, F, f0, Ac, L, l0, U, u0 are constant.  Rows may
be one-sided (-inf / +inf in l0 / u0).  Only F p, L p and U p are computed
on line, which is what the generated C does.

Every row has a :class:`RowKind`.  When u(t-1) lies so far outside the
amplitude bounds that the first move cannot satisfy both its rate and its
amplitude bounds, the amplitude bound wins: :meth:`DenseQP.bounds_at` moves the
first rate bound to the nearest amplitude bound (and says so), in Python and in
the generated C alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import scipy.linalg as sla

from ..errors import DimensionError, QPDefinitionError

__all__ = ["RowKind", "Segment", "ParameterLayout", "DenseQP", "check_positive_definite"]


class RowKind(str, Enum):
    """What a constraint row bounds (its value is the short name used in names and JSON)."""

    AMPLITUDE = "u"          #: the input of one move
    CUMULATIVE = "u_cum"     #: the input u(t-1) + Σ Δu of a later move (QPs in the moves Δu)
    RATE_FIRST = "du0"       #: the first move against u(t-1) from p
    RATE = "du"              #: a later move against the one before
    Y_MAX = "y_max"          #: an upper output bound (soft: with its slack)
    Y_MIN = "y_min"          #: a lower output bound
    SLACK = "slack"          #: slack >= 0
    X_MAX = "x_max"          #: an upper state bound (linear MPC)
    X_MIN = "x_min"          #: a lower state bound

    @property
    def group(self):
        """The bound setter that changes the row: 0 amplitude, 1 rate, 2 output max, 3 output min, 4 slack,
        5 state max, 6 state min."""
        return _GROUPS[self]

    def __str__(self):
        return self.value


_GROUPS = {RowKind.AMPLITUDE: 0, RowKind.CUMULATIVE: 0, RowKind.RATE_FIRST: 1, RowKind.RATE: 1,
           RowKind.Y_MAX: 2, RowKind.Y_MIN: 3, RowKind.SLACK: 4, RowKind.X_MAX: 5, RowKind.X_MIN: 6}


@dataclass(frozen=True)
class Segment:
    """A named run of entries of the parameter vector p.

    Attributes
    ----------
    name : str
        ``x`` (state or estimate), ``R`` (future set points), ``r0`` (the set
        point now), ``u_prev`` (u(t-1)), ``sigma`` (integrator state),
        ``yhist`` / ``vhist`` (past outputs / moves of a polynomial law).
    names : tuple of str
        The name of each entry (``x[z_a]``, ``r(t+3)[y]``, ...).
    repeat : int
        For set-point segments: how many copies of one vector of set points it
        holds (a constant set point packs as that vector repeated).
    """

    name: str
    names: tuple
    repeat: int = 1

    @property
    def size(self):
        """Number of entries."""
        return len(self.names)


@dataclass(frozen=True)
class ParameterLayout:
    """The segments of p in order (see :class:`Segment`)."""

    segments: tuple = ()

    @property
    def size(self):
        """Length of p."""
        return sum(s.size for s in self.segments)

    @property
    def names(self):
        """The name of every entry of p."""
        return [n for s in self.segments for n in s.names]

    def __contains__(self, name):
        return any(s.name == name for s in self.segments)

    def __iter__(self):
        return iter(self.segments)

    def slice(self, name):
        """Where segment ``name`` sits in p (a :class:`slice`); KeyError if absent."""
        start = 0
        for s in self.segments:
            if s.name == name:
                return slice(start, start + s.size)
            start += s.size
        raise KeyError(f"p has no segment {name!r}; it has {', '.join(s.name for s in self.segments)}")

    def segment(self, name):
        """The :class:`Segment` called ``name``."""
        for s in self.segments:
            if s.name == name:
                return s
        raise KeyError(f"p has no segment {name!r}")

    def pack(self, **values):
        """p from values by segment name; omitted segments are zero.

        A set-point segment (``repeat > 1``) also takes one vector of set
        points, which it repeats (a set point held over the horizon).

        Raises
        ------
        DimensionError
            A value of the wrong size, or a name that is not a segment.
        """
        p = np.zeros(self.size)
        for name, value in values.items():
            if value is None:
                continue
            seg = self.segment(name) if name in self else None
            if seg is None:
                raise DimensionError(f"p has no segment {name!r}; it has {', '.join(s.name for s in self.segments)}")
            v = np.asarray(value, dtype=float).reshape(-1)
            if seg.repeat > 1 and v.size * seg.repeat == seg.size:
                v = np.tile(v, seg.repeat)
            if v.size != seg.size:
                raise DimensionError(f"{name} has {v.size} values, expected {seg.size}"
                                     + (f" (or {seg.size // seg.repeat}, held)" if seg.repeat > 1 else ""))
            p[self.slice(name)] = v
        return p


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
    layout : ParameterLayout
        What each entry of p is.
    z_names : list of str
        Name of each decision variable.
    row_kinds : list of RowKind
        What each constraint row is.
    row_channels : list of int
        The input, output or state channel of each row (a slack row: its signal's channel).
    n_moves : int
        The first ``n_moves`` decision variables are the moves (the rest are slacks).
    constraints : Constraints or None
        The normalised bounds the rows came from (the clamp of the applied input).
    """

    H: np.ndarray
    F: np.ndarray
    f0: np.ndarray
    Ac: np.ndarray
    L: np.ndarray
    l0: np.ndarray
    U: np.ndarray
    u0: np.ndarray
    layout: ParameterLayout = field(default_factory=ParameterLayout)
    z_names: list = field(default_factory=list)
    row_kinds: list = field(default_factory=list)
    row_channels: list = None
    n_moves: int = None
    constraints: object = None

    def __post_init__(self):
        nz, npar = self.F.shape
        if self.H.shape != (nz, nz):
            raise DimensionError(f"H must be {nz}x{nz}, got {self.H.shape}")
        for name in ("H", "F", "f0", "Ac", "L", "U"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise QPDefinitionError(f"QP data {name} contains NaN or Inf")
        if np.any(np.isnan(self.l0)) or np.any(np.isnan(self.u0)):
            raise QPDefinitionError("QP bounds contain NaN")
        if self.layout.size not in (0, npar):
            raise DimensionError(f"the parameter layout has {self.layout.size} entries, F has {npar} columns")
        self.row_kinds = [RowKind(k) for k in self.row_kinds]
        if len(self.row_kinds) != self.nc:
            raise DimensionError(f"{len(self.row_kinds)} row kinds for {self.nc} rows")
        if self.row_channels is None:
            self.row_channels = [0] * self.nc
        if len(self.row_channels) != self.nc:
            raise DimensionError(f"{len(self.row_channels)} row channels for {self.nc} rows")
        self.row_channels = [int(j) for j in self.row_channels]
        if self.n_moves is None:
            self.n_moves = nz
        self.chol = check_positive_definite(self.H)
        self._K = None
        self.rate_amplitude_pairs = self._pairs()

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

    @property
    def p_names(self):
        """Name of each entry of p."""
        return self.layout.names

    def _pairs(self):
        """(first-move rate row, amplitude row of the same input) of each input bounded both ways."""
        amp = {}
        for i, k in enumerate(self.row_kinds):
            if k is RowKind.AMPLITUDE:
                amp.setdefault(int(np.flatnonzero(self.Ac[i])[0]), i)
        pairs = []
        for i, k in enumerate(self.row_kinds):
            if k is RowKind.RATE_FIRST:
                j = amp.get(int(np.flatnonzero(self.Ac[i])[0]))
                if j is not None:
                    pairs.append((i, j))
        return pairs

    def _check_p(self, p):
        p = np.asarray(p, dtype=float).reshape(-1)
        if p.size != self.np:
            raise DimensionError(f"p has {p.size} entries, expected {self.np} ({', '.join(self.p_names)})")
        return p

    def at(self, p):
        """The QP data at a parameter: (H, f, Ac, lo, hi), the bounds as written (no relaxation)."""
        p = self._check_p(p)
        return self.H, self.F @ p + self.f0, self.Ac, self.L @ p + self.l0, self.U @ p + self.u0

    def bounds_at(self, p):
        """The row bounds at p with the rate/amplitude conflicts relaxed (the module docstring).

        Returns
        -------
        lo, hi : ndarray
        relaxed : bool
            Whether a first-move rate bound was moved to an amplitude bound.
        """
        _, _, _, lo, hi = self.at(p)
        relaxed = False
        for i, j in self.rate_amplitude_pairs:
            if lo[i] > hi[j]:
                lo[i] = hi[j]
                relaxed = True
            if hi[i] < lo[j]:
                hi[i] = lo[j]
                relaxed = True
        return lo, hi, relaxed

    def parametric_solution(self):
        """``(K, k0)`` with ``-(K p + k0) = -H⁻¹(F p + f0)``, the unconstrained minimiser (computed once)."""
        if self._K is None:
            factor = (self.chol, True)
            self._K = (sla.cho_solve(factor, self.F), sla.cho_solve(factor, self.f0))
        return self._K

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
                "row_kinds": [str(k) for k in self.row_kinds]}
