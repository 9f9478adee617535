"""Tracked outputs: which of the measured outputs have set points.

Every output of the design model is measured (an observer, a Kalman filter or
the feedback uses them all); the tracked ones, a subset named by the caller,
are those with set points.  They alone appear in the steady-state target

    [[A - I, B], [C_t, 0]] [x_s; u_s] = [0; r]      (Kobayashi et al. 1999 eq 18 with C_t = C[tracked])

and in the set-point vector r(t) (sized by the tracked outputs).  With as many
tracked outputs as inputs the target is the inverse of eq 18; with fewer it is
the minimum-norm solution (any steady state that holds the tracked outputs on r);
with more there is none in general, which is refused.
"""

from __future__ import annotations

import difflib

import numpy as np

from ..errors import LTIError

__all__ = ["tracked_indices", "tracked_gains", "check_setpoint_influence"]


def tracked_indices(sysd, track, who="controller"):
    """The indices of the tracked outputs from names (or indices); every output when ``track`` is None.

    Parameters
    ----------
    sysd : DiscreteLTI
        The design model (its ``output_names``).
    track : sequence of str or int, or None
        Output names (or 0-based indices); an empty sequence tracks nothing (a regulator).
    who : str
        The caller, for messages.

    Returns
    -------
    tuple of int
        In the model's output order.

    Raises
    ------
    LTIError
        An unknown name or index, or a repeated one (one line naming the valid names).
    """
    names = list(sysd.output_names)
    if track is None:
        return tuple(range(len(names)))
    if isinstance(track, (str, bytes)):
        track = [track]
    try:
        items = list(track)
    except TypeError:
        raise LTIError(f"{who}: track must be a list of output names ({', '.join(names)}), got {track!r}") from None
    out = []
    for item in items:
        if isinstance(item, str):
            if item not in names:
                hint = difflib.get_close_matches(item, names, n=1)
                raise LTIError(f"{who}: track: {item!r} is not an output of the model; expected some of "
                               f"{', '.join(names)}" + (f" (did you mean {hint[0]!r}?)" if hint else ""))
            idx = names.index(item)
        elif isinstance(item, (int, np.integer)) and not isinstance(item, bool) and 0 <= item < len(names):
            idx = int(item)
        else:
            raise LTIError(f"{who}: track: {item!r} is not an output; expected names among {', '.join(names)}")
        if idx in out:
            raise LTIError(f"{who}: track: {names[idx]!r} is named twice")
        out.append(idx)
    return tuple(sorted(out))


def tracked_gains(sysd, tracked, who="controller"):
    """Tx and Tu with x_s = Tx r, u_s = Tu r holding the tracked outputs on r at steady state (module).

    Parameters
    ----------
    sysd : DiscreteLTI
    tracked : tuple of int
        From :func:`tracked_indices`.
    who : str
        The caller, for messages.

    Returns
    -------
    Tx, Tu : ndarray
        (nx, nt) and (nu, nt).

    Raises
    ------
    LTIError
        More tracked outputs than inputs, or no steady state holds them (a zero at z = 1).
    """
    A, B, C = sysd.A, sysd.B, sysd.C
    nx, nu = sysd.nx, sysd.nu
    nt = len(tracked)
    names = [sysd.output_names[i] for i in tracked]
    if nt > nu:
        raise LTIError(f"{who}: {nt} tracked outputs ({', '.join(names)}) but {nu} input"
                       f"{'s' if nu != 1 else ''}: no steady state holds them all on their set points; "
                       f"name at most {nu} with track = [...] (the others stay measured)")
    if nt == 0:
        return np.zeros((nx, 0)), np.zeros((nu, 0))
    Ct = C[list(tracked)]
    M = np.block([[A - np.eye(nx), B], [Ct, np.zeros((nt, nu))]])
    rhs = np.vstack([np.zeros((nx, nt)), np.eye(nt)])
    if nt == nu and np.linalg.cond(M) < 1e12:
        T = np.linalg.solve(M, rhs)
    else:
        T = np.linalg.pinv(M, rcond=1e-10) @ rhs
    if not np.all(np.isfinite(T)) or np.linalg.norm(M @ T - rhs) > 1e-8 * max(1.0, np.linalg.norm(T)):
        raise LTIError(f"{who}: no steady state holds the tracked outputs ({', '.join(names)}) on their set points: "
                       "[[A - I, B], [C_t, 0]] has no right inverse (a zero at z = 1; Kobayashi et al. 1999 eq 18)")
    return T[:nx], T[nx:]


def check_setpoint_influence(gain, sysd, tracked, who="controller"):
    """Refuse a set point that cannot move the input: a zero column of the map from r to u.

    Parameters
    ----------
    gain : ndarray, shape (rows, nt)
        A linear map from the set points (columns in the order of ``tracked``) to the input.
    sysd : DiscreteLTI
    tracked : tuple of int
    who : str

    Raises
    ------
    LTIError
        A column is zero: that set point would be silently ignored.
    """
    gain = np.atleast_2d(np.asarray(gain, dtype=float))
    scale = max(1.0, float(np.max(np.abs(gain), initial=0.0)))
    for j, i in enumerate(tracked):
        if not np.max(np.abs(gain[:, j]), initial=0.0) > 1e-12 * scale:
            raise LTIError(f"{who}: the set point of {sysd.output_names[i]!r} cannot move the input (its column "
                           "of the set-point gain is zero), so it would be ignored; leave it out of track")
