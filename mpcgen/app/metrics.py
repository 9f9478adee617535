"""Step-response and disturbance metrics, computed in one place.

All functions take a time vector and a signal (one channel) and return floats;
:func:`step_metrics` bundles the usual set over a whole signal, and
:func:`step_segments` cuts a run at its events and computes the step metrics
(rise time, overshoot, settling time) of each set-point change on its own
segment: from the change to the next event of the scenario (another
set-point change, a disturbance onset, the feedback cut) or the end of the
run.  The activity functions (:func:`bound_mask`, :func:`input_activity`,
:func:`output_activity`) say how a run uses its bounds; values and bounds must
be in the same frame (both absolute, or both deviations).

The rise time, overshoot and settling time are those of python-control's
``control.step_info`` for a step that starts at zero and ends at the set
point (``yfinal``); tests/test_metrics.py checks them against it on first and
second order, oscillating, non-minimum phase and delayed responses, whole and
cut into segments.  Where the two differ: a step here goes from y0 (the set
point before the change, or y at the start) to the set point, while
``step_info`` measures from 0 to its final value (the last sample unless
``yfinal`` is given), so a segment matches it once shifted by y0; a sample
exactly on the 2 % band edge counts as settled here and as outside there; a
response that never reaches 10 % or 90 % of the step has a NaN rise time here
and makes ``step_info`` raise IndexError (python-control 0.10); and a zero
step has its band from the largest deviation here (``step_metrics``) or is
left out (``step_segments``), where ``step_info`` divides by zero.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rise_time", "overshoot", "settling_time", "iae", "offset", "step_metrics", "step_segments",
           "bound_mask", "input_activity", "output_activity", "AT_BOUND_TOL", "SETTLING_BAND"]

#: The settling band: a fraction of the step size.
SETTLING_BAND = 0.02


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


_EVENT_TEXT = {"setpoint": "set-point change of {c}", "initial_state": "initial state",
               "input_disturbance": "input disturbance on {c}", "output_disturbance": "output disturbance on {c}",
               "disturbance": "disturbance {c}", "feedback_cut": "feedback cut"}


def _event_text(e):
    return _EVENT_TEXT[e["kind"]].format(c=e.get("channel"))


def step_segments(t, y, r, events, channel, band=SETTLING_BAND, y_rest=None):
    """The step metrics of one output on each of its set-point segments.

    A segment starts at a set-point change of ``channel`` (an event of kind
    ``setpoint`` for it, see :class:`mpcgen.app.sim.SimResult`) or at an
    ``initial_state`` event (the response from a displaced initial state),
    and ends at the next event of any kind or channel (exclusive) or at the
    end of the run.  On it: the step goes from y at its first sample to the
    set point at its last; the rise time is 10-90 % of that way, the
    overshoot the peak beyond the set point in percent of the step, and the
    settling time the time from the start of the segment after which y stays
    within ``band`` (2 %) of the step around the set point (NaN if it is still
    outside at the end of the segment).  The step starts from the set point
    before the change (``y_rest`` for a change at the first sample), or
    from y at the first sample for the response to a displaced initial
    state; it ends at the set point at the last sample of the segment.  A
    segment whose step is zero is left out.

    Parameters
    ----------
    t, y, r : array_like, shape (T,)
        Time, the output and its set point (same frame).
    events : list of dict
        With ``k``, ``kind`` and ``channel`` (``SimResult.events``).
    channel : str
        The output's name.
    band : float, optional
    y_rest : float, optional
        The output's operating value (the set point before the run; y[0] when omitted).

    Returns
    -------
    list of dict
        Each with ``start``, ``end`` (samples, end exclusive), ``t_start``,
        ``t_end`` (the time of the ending event, or of the last sample),
        ``cause`` and ``until`` (text), ``y0``, ``target``, ``rise_time``,
        ``overshoot_pct`` and ``settling_time``.
    """
    t, y, r = (np.asarray(a, dtype=float).reshape(-1) for a in (t, y, r))
    T = t.size
    ks = sorted({int(e["k"]) for e in events})
    starts = {}
    for e in events:
        if (e["kind"] == "setpoint" and e.get("channel") == channel) or e["kind"] == "initial_state":
            if e["k"] not in starts or e["kind"] == "setpoint":
                starts[int(e["k"])] = e
    out = []
    for k0 in sorted(starts):
        if k0 >= T:
            continue
        k1 = next((k for k in ks if k > k0), T)
        k1 = min(k1, T)
        ending = [e for e in events if e["k"] == k1]
        if starts[k0]["kind"] == "initial_state" or (k0 == 0 and y_rest is None):
            y0 = float(y[k0])
        else:
            y0 = float(r[k0 - 1]) if k0 > 0 else float(y_rest)
        target = float(r[k1 - 1])
        if abs(target - y0) <= 1e-12 * max(1.0, abs(target), abs(y0)):
            continue
        tt, yy = t[k0:k1], y[k0:k1]
        settle = settling_time(tt, yy, target, band * abs(target - y0))
        out.append({"start": k0, "end": k1, "t_start": float(t[k0]), "t_end": float(t[k1] if k1 < T else t[-1]),
                    "cause": _event_text(starts[k0]),
                    "until": " and ".join(_event_text(e) for e in ending) if ending else "end of the run",
                    "y0": y0, "target": target, "rise_time": rise_time(tt, yy, y0, target),
                    "overshoot_pct": overshoot(yy, y0, target),
                    "settling_time": settle - float(t[k0]) if np.isfinite(settle) else float("nan")})
    return out


#: "At a bound": within this fraction of the bound range (or of the tolerance scale for one bound).
AT_BOUND_TOL = 1e-3


def bound_mask(u, lower=None, upper=None, tol=AT_BOUND_TOL, scale=None):
    """+1 where ``u`` is at ``upper``, -1 where at ``lower``, 0 elsewhere (int array).

    ``tol`` is relative to the bound range (both bounds) or, for one bound,
    to ``scale`` (default max(1, |bound|); pass max(1, |bound - operating
    value|) for absolute values, so that the tolerance does not depend on
    the frame).
    """
    u = np.asarray(u, dtype=float)
    if lower is not None and upper is not None:
        eps = tol * max(abs(upper - lower), 1e-12)
    elif scale is not None:
        eps = tol * scale
    else:
        eps = tol * max(1.0, abs(upper if upper is not None else (lower if lower is not None else 0.0)))
    out = np.zeros(u.shape, dtype=int)
    if upper is not None:
        out[u >= upper - eps] = 1
    if lower is not None:
        out[u <= lower + eps] = -1
    return out


def input_activity(u, bounds, y=None, tol=AT_BOUND_TOL, u_op=0.0):
    """How one input uses its range: shares of samples at the bounds and the input moves.

    Parameters
    ----------
    u : array_like
        One input channel.
    bounds : dict
        ``{"u": [lo, hi], "du": [lo, hi], "y": [lo, hi]}`` of that channel,
        None for a missing bound, in the frame of ``u`` (and ``y``).
    y : array_like, optional
        One output, for the share outside its soft bounds (see
        :func:`output_activity`).
    tol : float, optional
        Relative tolerance of "at a bound" (see :func:`bound_mask`).
    u_op : float, optional
        The operating value of the input in the frame of ``u`` (0 for
        deviations): the tolerance of a one-sided bound is relative to
        max(1, |bound - u_op|).

    Returns
    -------
    dict
        ``u_at_max_pct``, ``u_at_min_pct`` (None without that bound),
        ``u_at_bound_pct`` (their sum, None without amplitude bounds),
        ``du_at_bound_pct`` (rate bounds), ``y_outside_pct`` (output
        bounds), ``sum_abs_du`` and ``max_abs_du``.
    """
    u = np.asarray(u, dtype=float)
    lo, hi = (bounds.get("u") or [None, None])
    one = hi if hi is not None else lo
    m = bound_mask(u, lo, hi, tol, None if one is None else max(1.0, abs(one - u_op)))
    du = np.diff(u)
    dlo, dhi = (bounds.get("du") or [None, None])
    out = {"u_at_max_pct": None if hi is None else 100.0 * float(np.mean(m == 1)),
           "u_at_min_pct": None if lo is None else 100.0 * float(np.mean(m == -1)),
           "u_at_bound_pct": None if lo is None and hi is None else 100.0 * float(np.mean(m != 0)),
           "du_at_bound_pct": None, "y_outside_pct": None,
           "sum_abs_du": float(np.sum(np.abs(du))), "max_abs_du": float(np.max(np.abs(du))) if du.size else 0.0}
    if (dlo is not None or dhi is not None) and du.size:
        out["du_at_bound_pct"] = 100.0 * float(np.mean(bound_mask(du, dlo, dhi, tol) != 0))
    if y is not None:
        out["y_outside_pct"] = output_activity(y, *(bounds.get("y") or [None, None]), tol=tol)
    return out


def output_activity(y, lower=None, upper=None, tol=AT_BOUND_TOL):
    """The share (percent) of samples where one output is outside its (soft) bounds; None without bounds.

    Outside means beyond a bound by more than ``tol`` times the bound range
    (both bounds) or ``tol`` in the output's unit (one bound).
    """
    if lower is None and upper is None:
        return None
    y = np.asarray(y, dtype=float)
    span = abs(upper - lower) if lower is not None and upper is not None else 1.0
    outside = np.zeros(y.shape, dtype=bool)
    if upper is not None:
        outside |= y > upper + tol * span
    if lower is not None:
        outside |= y < lower - tol * span
    return 100.0 * float(np.mean(outside))
