"""Rows of the benchmark tables and the statistics they hold.

A :class:`Row` is one solver in one configuration (build, precision,
tolerance) on one problem; it holds a :class:`ModeResult` for the warm-started
closed-loop sequence and one for the same parameters solved cold.  Timed runs
are repeated: :func:`mode_result` takes, for every QP of the sequence, the
fastest of the repeats (the least disturbed), then the median, 95th
percentile, min-max and the maximum after the first QP over the sequence, so
the headline is robust to a noisy machine and the worst case is reported too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Stats", "ModeResult", "Row", "RunData", "mode_result", "unavailable_row"]


@dataclass
class Stats:
    """Median, 95th percentile, minimum and maximum of a sample in sequence order, and its maximum
    after the first entry (the worst warm solve once the start has been made).

    Attributes
    ----------
    median, min, max : float
    n : int
        Number of values.
    p95 : float
        95th percentile (linear interpolation, numpy's default).
    max_after_first : float
        Maximum over the entries after the first (the maximum when there is one).
    """

    median: float
    min: float
    max: float
    n: int
    p95: float = None
    max_after_first: float = None

    @classmethod
    def of(cls, values):
        """The statistics of the finite values, in sequence order (None when there are none)."""
        v = np.asarray(values, dtype=float).reshape(-1)
        rest = v[1:][np.isfinite(v[1:])]
        v = v[np.isfinite(v)]
        if v.size == 0:
            return None
        return cls(float(np.median(v)), float(np.min(v)), float(np.max(v)), int(v.size),
                   float(np.percentile(v, 95)), float(np.max(rest)) if rest.size else float(np.max(v)))

    def as_dict(self):
        """Plain numbers for JSON."""
        return {"median": self.median, "p95": self.p95, "min": self.min, "max": self.max,
                "max_after_first": self.max_after_first, "n": self.n}


@dataclass
class RunData:
    """What one pass of a solver over a sequence returns.

    Attributes
    ----------
    times : ndarray (K,)
        Wall time of each solve in seconds (NaN when not measured).
    iterations : ndarray (K,)
    z : ndarray (K, nz)
        The solutions.
    ok : ndarray (K,) of bool
        Whether the solver reported success.
    own_times : ndarray (K,), optional
        The solver's own timer, in seconds.
    """

    times: np.ndarray
    iterations: np.ndarray
    z: np.ndarray
    ok: np.ndarray
    own_times: np.ndarray = None


@dataclass
class ModeResult:
    """One mode (warm or cold) of one row.

    Attributes
    ----------
    time : Stats or None
        Wall time per solve (s).
    own_time : Stats or None
        The solver's own timer per solve (s).
    iterations : Stats or None
    instructions : Stats or None
        Instructions per solve (callgrind).
    ticks : Stats or None
        Emulated SysTick ticks per solve (QEMU rows).
    max_dev : float or None
        max over the sequence of max |z - z_ref|.
    failed : int
        Solves that did not report success.
    """

    time: Stats = None
    own_time: Stats = None
    iterations: Stats = None
    instructions: Stats = None
    ticks: Stats = None
    max_dev: float = None
    failed: int = 0

    def as_dict(self):
        """Nested dicts for JSON."""
        out = {}
        for key in ("time", "own_time", "iterations", "instructions", "ticks"):
            val = getattr(self, key)
            out[key] = None if val is None else val.as_dict()
        out["max_dev"] = self.max_dev
        out["failed"] = self.failed
        return out


@dataclass
class Row:
    """One solver configuration on one problem.

    Attributes
    ----------
    solver : str
        ``mpcgen``, ``floor``, ``osqp-codegen``, ``osqp``, ``daqp``,
        ``quadprog``, ``proxsuite`` or ``qpsolvers/NAME``.
    setting : str
        Precision or tolerance (``double``, ``eps 1e-5``).
    build : str
        ``gcc -O2``, ``gcc -O3 -march=native``, ``Python`` (persistent
        object), ``qpsolvers`` (rebuilt per call).
    available : bool
    reason : str
        Why the row is not available (``not installed``, ``not available:
        ...``).
    warm, cold : ModeResult or None
        None when the mode does not apply (no warm start).
    note : str
    """

    solver: str
    setting: str = ""
    build: str = ""
    available: bool = True
    reason: str = ""
    warm: ModeResult = None
    cold: ModeResult = None
    note: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def key(self):
        """``solver|setting|build``: unique within a problem."""
        return f"{self.solver}|{self.setting}|{self.build}"

    def mode(self, name):
        """The :class:`ModeResult` of ``"warm"`` or ``"cold"`` (or None)."""
        return getattr(self, name)

    def as_dict(self):
        """Nested dicts for JSON."""
        return {"solver": self.solver, "setting": self.setting, "build": self.build,
                "available": self.available, "reason": self.reason,
                "warm": None if self.warm is None else self.warm.as_dict(),
                "cold": None if self.cold is None else self.cold.as_dict(),
                "note": self.note, "extra": self.extra}


def unavailable_row(solver, setting="", build="", reason="not installed"):
    """A row that says why it has no numbers."""
    return Row(solver, setting, build, available=False, reason=reason)


def mode_result(runs, z_ref):
    """Combine the repeats of one mode into a :class:`ModeResult`.

    Parameters
    ----------
    runs : list of RunData
        The repeats (the same sequence each time).
    z_ref : ndarray (K, nz)
        Reference solutions.

    Returns
    -------
    ModeResult
        Time: per QP the fastest repeat, then median and min-max over the
        sequence.  Iterations and success from the last repeat; deviation the
        worst over all repeats.
    """
    if not runs:
        return None
    times = np.array([r.times for r in runs], dtype=float)
    best = np.min(times, axis=0) if np.any(np.isfinite(times)) else times[0]
    own = None
    if runs[0].own_times is not None:
        own = Stats.of(np.min(np.array([r.own_times for r in runs], dtype=float), axis=0))
    last = runs[-1]
    dev = None
    for r in runs:
        z = np.asarray(r.z, dtype=float)
        if z.shape != np.shape(z_ref):
            continue
        d = np.abs(z - z_ref)
        d = d[np.isfinite(d)]
        if d.size:
            dev = float(d.max()) if dev is None else max(dev, float(d.max()))
        elif z.size == 0:
            dev = 0.0 if dev is None else dev
    return ModeResult(time=Stats.of(best), own_time=own, iterations=Stats.of(last.iterations),
                      max_dev=dev, failed=int(np.sum(~np.asarray(last.ok, dtype=bool))))
