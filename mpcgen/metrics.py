"""Step-response and disturbance metrics, computed in one place.

All functions take a time vector and a signal (one output channel) and
return floats; :func:`step_metrics` bundles the usual set.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rise_time", "overshoot", "settling_time", "iae", "offset", "step_metrics"]


def rise_time(t, y, y0, y_final, lo=0.1, hi=0.9):
    """Time from ``lo`` to ``hi`` of the way from y0 to y_final (10-90 % by default); NaN if never reached."""
    span = y_final - y0
    if span == 0:
        return float("nan")
    frac = (np.asarray(y) - y0) / span
    i_lo = np.argmax(frac >= lo) if np.any(frac >= lo) else None
    i_hi = np.argmax(frac >= hi) if np.any(frac >= hi) else None
    if i_lo is None or i_hi is None:
        return float("nan")
    return float(t[i_hi] - t[i_lo])


def overshoot(y, y0, y_final):
    """Peak excursion beyond the final value, in percent of the step size."""
    span = y_final - y0
    if span == 0:
        return 0.0
    return float(max(0.0, np.max((np.asarray(y) - y_final) / span)) * 100.0)


def settling_time(t, y, y_final, band, t_start=None):
    """First time after which |y - y_final| stays within ``band`` (absolute); NaN if never."""
    t = np.asarray(t)
    y = np.asarray(y)
    mask = np.ones_like(t, dtype=bool) if t_start is None else t >= t_start
    tt, yy = t[mask], y[mask]
    outside = np.abs(yy - y_final) > band
    if not np.any(outside):
        return float(tt[0])
    last = np.nonzero(outside)[0][-1]
    return float(tt[last + 1]) if last + 1 < tt.size else float("nan")


def iae(t, e):
    """Integral of |e| dt (rectangle rule, one value per sample)."""
    t = np.asarray(t)
    dt = t[1] - t[0] if t.size > 1 else 1.0
    return float(np.sum(np.abs(e)) * dt)


def offset(y, r, tail=10):
    """Mean of r - y over the last ``tail`` samples."""
    return float(np.mean(np.asarray(r)[-tail:] - np.asarray(y)[-tail:]))


def step_metrics(t, y, r, y0=None):
    """Rise time, overshoot, 2 % settling time, IAE, final offset and std of one channel.

    Parameters
    ----------
    t, y, r : array_like
        Time, output and set point (same length).
    y0 : float, optional
        Value before the step (y[0] by default).
    """
    t, y, r = (np.asarray(a, dtype=float).reshape(-1) for a in (t, y, r))
    y0 = float(y[0]) if y0 is None else float(y0)
    yf = float(r[-1])
    band = 0.02 * abs(yf - y0) if yf != y0 else 0.02 * max(1e-12, np.max(np.abs(y - yf)))
    return {
        "rise_time": rise_time(t, y, y0, yf), "overshoot_pct": overshoot(y, y0, yf),
        "settling_time": settling_time(t, y, yf, band), "iae": iae(t, r - y), "offset": offset(y, r),
        "std": float(np.std(y - np.mean(y))),
    }
