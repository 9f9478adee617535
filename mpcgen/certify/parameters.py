"""The parameter box of a certification, on a controller's QP parameter ``p``.

A problem file's ``[certify]`` section gives a range for every segment of the
QP's parameter (:class:`mpcgen.qp.dense.ParameterLayout`): the state or
estimate ``x``, the set point (``R``, held over the horizon, so one range per
output; ``r0``), the previous input ``u_prev``, the integrator ``sigma``, ...
Each range is ``[low, high]`` for every entry of the segment, or a list of
such pairs, one per entry (per output for a held set point).  The box
``theta`` is mapped onto ``p = T theta`` and scaled to ``s`` in ``[-1, 1]^d``
(``theta = c + h s``); entries with ``low == high`` are constants, not
dimensions of the box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .partition import AffineQP, CertifyError

__all__ = ["ParameterBox", "parameter_box", "affine_qp"]


@dataclass
class ParameterBox:
    """The box of a certification and its map onto ``p``.

    Attributes
    ----------
    names : list of str
        One name per box entry (``x[h1]``, ``r[y]``, ...).
    low, high : ndarray
        The ranges of the entries.
    T : ndarray (np, len(names))
        ``p = T theta``.
    free : ndarray of bool
        Entries that are dimensions of the scaled box (``low < high``).
    """

    names: list
    low: np.ndarray
    high: np.ndarray
    T: np.ndarray
    free: np.ndarray

    @property
    def dimension(self):
        """Dimensions of the scaled box."""
        return int(np.sum(self.free))

    @property
    def centre(self):
        return 0.5 * (self.low + self.high)

    @property
    def half(self):
        return 0.5 * (self.high - self.low)

    def theta(self, s):
        """Box entries of a scaled parameter (``s`` of length :attr:`dimension`, or rows of them)."""
        s = np.asarray(s, dtype=float)
        out = np.broadcast_to(self.centre, s.shape[:-1] + self.centre.shape).copy()
        out[..., self.free] += s * self.half[self.free]
        return out

    def p(self, s):
        """The QP parameter of a scaled parameter (or rows of them)."""
        return self.theta(s) @ self.T.T

    def sample(self, count, seed=0):
        """``count`` uniform scaled parameters of the box (seeded)."""
        rng = np.random.default_rng(seed)
        return rng.uniform(-1.0, 1.0, (int(count), self.dimension))

    def as_dict(self):
        """The box as JSON data: names, low and high."""
        return {"names": list(self.names), "low": [float(v) for v in self.low],
                "high": [float(v) for v in self.high]}


def _pairs(value, count, where):
    """``count`` (low, high) pairs from one pair or a list of pairs."""
    arr = np.asarray(value, dtype=float) if not isinstance(value, dict) else None
    if arr is None or arr.ndim not in (1, 2) or arr.shape[-1] != 2:
        raise CertifyError(f"{where}: expected [low, high] or a list of {count} [low, high] pairs, got {value!r}")
    if arr.ndim == 1:
        arr = np.tile(arr, (count, 1))
    if arr.shape[0] != count:
        raise CertifyError(f"{where}: {arr.shape[0]} ranges, expected {count} (or one for all)")
    if not np.all(np.isfinite(arr)):
        raise CertifyError(f"{where}: ranges must be finite, got {value!r}")
    bad = np.flatnonzero(arr[:, 0] > arr[:, 1])
    if bad.size:
        raise CertifyError(f"{where}: range {int(bad[0])} has low {arr[bad[0], 0]:g} > high {arr[bad[0], 1]:g}")
    return arr


def parameter_box(layout, ranges, where="certify"):
    """The :class:`ParameterBox` of ranges by segment name on a QP's parameter layout.

    Parameters
    ----------
    layout : ParameterLayout
    ranges : dict
        Segment name to ``[low, high]`` or a list of pairs (see the module docstring).
    where : str
        Prefix of error messages (the problem file's section).

    Raises
    ------
    CertifyError
        A segment of ``p`` without a range, a name that is not a segment, malformed ranges.
    """
    known = [s.name for s in layout]
    for name in ranges:
        if name not in known:
            raise CertifyError(f"{where}.{name}: the QP's parameter has no segment {name!r}; "
                               f"it has {', '.join(known)}")
    names, low, high, cols = [], [], [], []
    start = 0
    for seg in layout:
        if seg.name not in ranges:
            raise CertifyError(f"{where}: no range for {seg.name!r} ({', '.join(seg.names)}); give "
                               f"{seg.name} = [low, high] or one pair per entry")
        per = seg.size // seg.repeat
        arr = _pairs(ranges[seg.name], per, f"{where}.{seg.name}")
        for k in range(per):
            names.append(seg.names[k] if seg.repeat == 1 else seg.names[k].replace("(t+1)", ""))
            low.append(arr[k, 0])
            high.append(arr[k, 1])
            col = np.zeros(layout.size)
            col[start + k:start + seg.size:per] = 1.0
            cols.append(col)
        start += seg.size
    low, high = np.array(low), np.array(high)
    return ParameterBox(names, low, high, np.column_stack(cols) if cols else np.zeros((layout.size, 0)),
                        high > low)


def affine_qp(qp, box):
    """The :class:`AffineQP` of a :class:`~mpcgen.qp.dense.DenseQP` on a scaled parameter box.

    Raises
    ------
    CertifyError
        The box holds parameters where a first move's rate bound conflicts with its amplitude
        bound (the relaxation of :meth:`DenseQP.bounds_at` is not affine): narrow ``u_prev``.
    """
    free = box.free
    Tc = box.T @ box.centre                                # p at s = 0
    Ts = box.T[:, free] * box.half[free]                   # dp / ds
    f = np.column_stack([qp.F @ Ts, qp.F @ Tc + qp.f0])

    def side(M, c0):
        out = np.zeros((qp.nc, box.dimension + 1))
        fin = np.isfinite(c0)
        out[fin, :-1] = (M @ Ts)[fin]
        out[fin, -1] = (M @ Tc)[fin] + c0[fin]
        out[~fin, -1] = c0[~fin]
        return out

    lo, hi = side(qp.L, qp.l0), side(qp.U, qp.u0)
    for i, j in qp.rate_amplitude_pairs:
        # lo_rate(s) <= hi_amp(s) and hi_rate(s) >= lo_amp(s) over the whole box (affine: check the extreme)
        for a, b in ((lo[i], hi[j]), (lo[j], hi[i])):
            if not (np.isfinite(a[-1]) and np.isfinite(b[-1])):
                continue
            diff = a - b
            worst = diff[-1] + np.abs(diff[:-1]).sum()
            if worst > 1e-12 * max(1.0, abs(b[-1])):
                raise CertifyError(f"the box holds previous inputs from which the first move cannot meet both its "
                                   f"rate and amplitude bounds (row {i} and row {j}); keep u_prev within the "
                                   f"amplitude bounds")
    return AffineQP(np.asarray(qp.H, dtype=float), np.asarray(qp.Ac, dtype=float), f, lo, hi)
