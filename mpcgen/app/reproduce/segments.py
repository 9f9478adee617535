"""Step metrics per set-point segment, and the effect of a disturbance by superposition.

A scenario such as ``problems/tank_ogpc.toml`` has a set-point step and,
later, an input disturbance.  Metrics over the whole run mix the two (its
"overshoot" of 17.5 % is the disturbance's peak); here a run is split at every
set-point change and every disturbance onset, and each set-point segment gets
its own step metrics.  A controller that previews the set point (horizon H)
starts to move H samples before the change, so a set-point segment begins at
the change minus H (not before the previous boundary).

The disturbance's own effect is the difference of two runs, with and without
it (exact on a linear plant), so the tail of the set-point response does not
enter its peak.
"""

from __future__ import annotations

import numpy as np

from ..metrics import overshoot, settling_time

__all__ = ["Segment", "segments", "rise_time_interpolated", "setpoint_metrics", "disturbance_effect"]


class Segment(tuple):
    """(start, stop, kind): samples [start, stop) and ``"set point"`` or ``"disturbance"``."""

    __slots__ = ()

    def __new__(cls, start, stop, kind):
        return super().__new__(cls, (int(start), int(stop), str(kind)))

    @property
    def start(self):
        """First sample."""
        return self[0]

    @property
    def stop(self):
        """One past the last sample."""
        return self[1]

    @property
    def kind(self):
        """``"set point"`` or ``"disturbance"``."""
        return self[2]


def segments(r, events=(), horizon=0):
    """Split a run at its set-point changes and at other events (disturbance onsets).

    Parameters
    ----------
    r : array_like, shape (T,) or (T, ny)
        The set point of each sample.
    events : iterable of int
        Samples where a disturbance starts or changes.
    horizon : int, optional
        How far the controller previews the set point: a set-point segment
        starts ``horizon`` samples before its change (not before the previous
        event).

    Returns
    -------
    list of Segment
        Consecutive, covering [0, T).  Kinds: ``"set point"`` (it holds a
        set-point change), ``"disturbance"`` (it starts at an event) or
        ``"initial"`` (the start of a run without either).
    """
    r = np.asarray(r, dtype=float).reshape(len(r), -1)
    T = r.shape[0]
    events = sorted({int(e) for e in events if 0 < int(e) < T})
    kinds = {0: "initial"}
    kinds.update({e: "disturbance" for e in events})
    for c in (k for k in range(1, T) if np.any(r[k] != r[k - 1])):
        prev = max([0] + [e for e in events if e <= c])
        kinds[max(prev, c - int(horizon))] = "set point"
    starts = sorted(kinds)
    return [Segment(s, starts[i + 1] if i + 1 < len(starts) else T, kinds[s]) for i, s in enumerate(starts)]


def rise_time_interpolated(t, y, y0, y_final, lo=0.1, hi=0.9):
    """10-90 % rise time with the crossings interpolated linearly between samples; NaN if never reached.

    (:func:`mpcgen.app.metrics.rise_time` takes the first sample past each
    level, so two rise times on a 2 s grid are resolved to 2 s only.)
    """
    t = np.asarray(t, dtype=float)
    frac = (np.asarray(y, dtype=float) - y0) / (y_final - y0)

    def cross(level):
        above = np.flatnonzero(frac >= level)
        if above.size == 0:
            return float("nan")
        i = int(above[0])
        if i == 0:
            return float(t[0])
        return float(t[i - 1] + (level - frac[i - 1]) / (frac[i] - frac[i - 1]) * (t[i] - t[i - 1]))

    return cross(hi) - cross(lo)


def setpoint_metrics(t, y, r, segment):
    """Step metrics of one set-point segment (channel 0).

    Returns
    -------
    dict
        ``rise_time`` (interpolated, :func:`rise_time_interpolated`),
        ``overshoot_pct`` (of the step from the segment's first output to its
        final set point), ``settling_time`` (2 % band, from the segment's start)
        and ``y0``, ``y_final``.
    """
    s, e = segment.start, segment.stop
    t = np.asarray(t, dtype=float)[s:e]
    y = np.asarray(y, dtype=float).reshape(len(y), -1)[s:e, 0]
    r = np.asarray(r, dtype=float).reshape(len(r), -1)[s:e, 0]
    y0, yf = float(y[0]), float(r[-1])
    return {"rise_time": rise_time_interpolated(t, y, y0, yf), "overshoot_pct": overshoot(y, y0, yf),
            "settling_time": settling_time(t, y, yf, 0.02 * abs(yf - y0)) - float(t[0]),
            "y0": y0, "y_final": yf}


def disturbance_effect(y_with, y_without, start, Ts):
    """The disturbance's own effect on the output from ``start`` on, by superposition.

    Parameters
    ----------
    y_with, y_without : array_like
        Output (channel 0) of the same scenario with and without the disturbance.
    start : int
        Onset sample.
    Ts : float
        Sampling time.

    Returns
    -------
    dict
        ``peak`` (the extremum of the effect, signed), ``peak_time`` (after the
        onset), ``undershoot`` (the largest excursion to the other side after
        the peak, as a fraction of |peak|: an "inverse response"), ``iae``.
    """
    e = (np.asarray(y_with, dtype=float).reshape(len(y_with), -1)[:, 0]
         - np.asarray(y_without, dtype=float).reshape(len(y_without), -1)[:, 0])[start:]
    i = int(np.argmax(np.abs(e)))
    peak = float(e[i])
    after = e[i:] * np.sign(peak)
    return {"peak": peak, "peak_time": i * Ts, "undershoot": float(max(0.0, -after.min()) / abs(peak)),
            "iae": float(np.sum(np.abs(e)) * Ts)}
