"""Input dead times: declared in a model, exact shift registers after discretisation.

A model declares a delayed copy of an input with :meth:`mpcgen.ModelBuilder.delay`:
``u1_late = b.delay(u1, 7.0)`` is the symbol u1(t - 7) (in the model's time unit), and
the dynamics or outputs use it wherever the input arrives late.  A per input-output pair
dead time (the Wood-Berry column, every element of its 2 x 2 transfer matrix with its own
delay) is one delayed symbol per pair, each used in the states of its element.

The delay does not change the equilibrium (in steady state u(t - tau) = u(t)): the model's
``f`` and ``h`` are the delay-free expressions (every delayed symbol replaced by its input),
so the operating point, the linearisation and its symbolic printing are those of the
delay-free model, and ``f_delayed``, ``h_delayed`` keep the symbols.

Sampled with period Ts under a zero-order hold, a dead time tau = n Ts is exact: the input
the plant sees during sample k is u(k - n).  Input i gets a chain of m_i registers
z_i,1 ... z_i,m_i, m_i the largest delay (in samples) of input i, with z_i,j(k) = u_i(k - j):

    z_i,1(k+1) = u_i(k),   z_i,j(k+1) = z_i,j-1(k),

and a delayed symbol of n >= 1 samples reads z_i,n (n = 0 is the input itself).  The
registers of one input are shared by all its delays, so the augmented discrete model has
nx + sum_i m_i states (Wood-Berry, delays 1 and 7 min on the reflux, 3 and 3 on the steam,
Ts = 1 min: 4 + 7 + 3 = 14).  A dead time that is not a whole number of samples is refused
(no Pade or fractional-delay approximation is made).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ModelError

__all__ = ["InputDelay", "delay_samples", "check_delay_time", "ShiftRegisters", "REGISTER_SUFFIX"]

#: Register j of input ``u`` is the state ``f"{u}{REGISTER_SUFFIX}{j}"`` (u1_past3 holds u1(k - 3)).
REGISTER_SUFFIX = "_past"

#: A delay is a whole number of samples when tau / Ts is within this of an integer (relative).
_WHOLE_TOL = 1e-9


@dataclass(frozen=True)
class InputDelay:
    """A delayed copy of an input: the symbol ``name`` is ``input`` (t - ``time``).

    Attributes
    ----------
    name : str
        The name of the delayed symbol.
    input : str
        The input it delays.
    time : float
        The dead time, >= 0, in the model's time unit.
    """

    name: str
    input: str
    time: float


def delay_samples(time, Ts, what, time_unit="s"):
    """The dead time in whole samples, refused in one line when it is not a multiple of Ts.

    Parameters
    ----------
    time : float
        Dead time (>= 0) in the model's time unit.
    Ts : float
        Sampling time, same unit.
    what : str
        What the delay belongs to, for the message.
    time_unit : str, optional
        The unit, for the message.

    Returns
    -------
    int
        n = tau / Ts.

    Raises
    ------
    ModelError
        tau / Ts is not a whole number.
    """
    ratio = float(time) / float(Ts)
    n = int(round(ratio))
    if abs(ratio - n) > _WHOLE_TOL * max(1.0, abs(ratio)):
        raise ModelError(f"{what}: the dead time {time:g} {time_unit} is not a multiple of the sampling time "
                         f"Ts = {Ts:g} {time_unit} ({ratio:.6g} samples); mpcgen makes exact whole-sample delays "
                         f"only: choose Ts dividing {time:g} {time_unit}")
    return n


class ShiftRegisters:
    """The shift registers of a model's input delays at a sampling time.

    Parameters
    ----------
    delays : sequence of InputDelay
    input_names : sequence of str
        The model's inputs, in order.
    Ts : float
        Sampling time.
    taken_names : iterable of str
        Names the register states must not take (the model's states, inputs, ...).
    where : str
        The model, for messages.
    time_unit : str, optional
        The model's time unit, for messages.
    input_units : sequence of str, optional
        The inputs' units (a register has its input's unit).

    Attributes
    ----------
    samples : tuple of int
        The delay of each entry of ``delays`` in samples.
    lengths : tuple of int
        m_i, the registers of each input (0 for an input without delay).
    state_names, state_units : tuple of str
        The register states in order (input by input, z_i,1 ... z_i,m_i).
    """

    def __init__(self, delays, input_names, Ts, taken_names, where, time_unit="s", input_units=None):
        self.delays = tuple(delays)
        self.input_names = tuple(input_names)
        self.samples = tuple(delay_samples(d.time, Ts, f"{where}: delay {d.name} of input {d.input}", time_unit)
                             for d in self.delays)
        lengths = [0] * len(self.input_names)
        for d, n in zip(self.delays, self.samples):
            i = self.input_names.index(d.input)
            lengths[i] = max(lengths[i], n)
        self.lengths = tuple(lengths)
        units = list(input_units) if input_units is not None else [""] * len(self.input_names)
        names, unit_list = [], []
        for i, m in enumerate(self.lengths):
            for j in range(1, m + 1):
                names.append(f"{self.input_names[i]}{REGISTER_SUFFIX}{j}")
                unit_list.append(units[i])
        clash = sorted(set(names) & set(taken_names))
        if clash:
            raise ModelError(f"{where}: the register state {clash[0]!r} of a delayed input clashes with a name of "
                             f"the model; rename it (registers are named INPUT{REGISTER_SUFFIX}J)")
        self.state_names = tuple(names)
        self.state_units = tuple(unit_list)
        self._offsets = np.concatenate([[0], np.cumsum(self.lengths)]).astype(int)

    @property
    def count(self):
        """Number of register states, sum of m_i."""
        return int(self._offsets[-1])

    def register(self, input_index, n):
        """The index (among the registers) of z_i,n, n >= 1."""
        return int(self._offsets[input_index] + n - 1)

    def taps(self, u, z):
        """The value of every delayed symbol: u_i for n = 0, z_i,n for n >= 1.

        Parameters
        ----------
        u : ndarray
            The input now.
        z : ndarray
            The registers now.

        Returns
        -------
        ndarray
            One value per entry of ``delays``.
        """
        out = np.empty(len(self.delays))
        for k, (d, n) in enumerate(zip(self.delays, self.samples)):
            i = self.input_names.index(d.input)
            out[k] = u[i] if n == 0 else z[self.register(i, n)]
        return out

    def shift(self, u, z):
        """The registers one sample later: z_i,1 <- u_i, z_i,j <- z_i,j-1."""
        new = np.empty(self.count)
        for i, m in enumerate(self.lengths):
            o = self._offsets[i]
            if m:
                new[o] = u[i]
                new[o + 1:o + m] = z[o:o + m - 1]
        return new

    def augment(self, A, B, C, D, Bdel, Ddel, E, Dw):
        """The discrete system with the registers as states.

        Parameters
        ----------
        A, B, C, D : ndarray
            The discretised system of the inputs now (B, D the columns of u(k)).
        Bdel, Ddel : ndarray
            One column per entry of ``delays``: the discretised input and
            feed-through columns of the delayed symbol.
        E, Dw : ndarray
            Disturbance matrices (the disturbances are not delayed).

        Returns
        -------
        A, B, C, D, E, Dw : ndarray
            x_aug = [x; z]: A_aug = [[A, Bz], [0, S]], B_aug = [[B], [I_1]],
            C_aug = [C, Dz], with S the shift and I_1 loading u_i into z_i,1; a
            delay of 0 samples adds its column to B and D.
        """
        nx, nu = A.shape[0], B.shape[1]
        ny, nz = C.shape[0], self.count
        B, D = B.copy(), D.copy()
        Bz, Dz = np.zeros((nx, nz)), np.zeros((ny, nz))
        for k, (d, n) in enumerate(zip(self.delays, self.samples)):
            i = self.input_names.index(d.input)
            if n == 0:
                B[:, i] += Bdel[:, k]
                D[:, i] += Ddel[:, k]
            else:
                Bz[:, self.register(i, n)] += Bdel[:, k]
                Dz[:, self.register(i, n)] += Ddel[:, k]
        S = np.zeros((nz, nz))
        L = np.zeros((nz, nu))
        for i, m in enumerate(self.lengths):
            o = self._offsets[i]
            if m:
                L[o, i] = 1.0
                for j in range(1, m):
                    S[o + j, o + j - 1] = 1.0
        A_aug = np.block([[A, Bz], [np.zeros((nz, nx)), S]])
        B_aug = np.vstack([B, L])
        C_aug = np.hstack([C, Dz])
        E_aug = np.vstack([E, np.zeros((nz, E.shape[1]))])
        return A_aug, B_aug, C_aug, D, E_aug, Dw

    def augment_point(self, op):
        """The operating point with the registers at the operating input (the delay keeps the equilibrium)."""
        if op is None:
            return None
        z = np.concatenate([np.full(m, op.u[i]) for i, m in enumerate(self.lengths)]) if self.count else np.zeros(0)
        return replace(op, state_names=tuple(op.state_names) + self.state_names,
                       x=np.concatenate([op.x, z]), residual=np.concatenate([op.residual, np.zeros(self.count)]))


def check_delay_time(time, what):
    """A dead time is a finite number >= 0 (not a bool); returns it as a float."""
    if isinstance(time, (bool, np.bool_)) or not isinstance(time, (int, float, np.integer, np.floating)) \
            or not math.isfinite(float(time)) or float(time) < 0:
        raise ModelError(f"{what}: the dead time must be a finite number >= 0, got {time!r}")
    return float(time)
