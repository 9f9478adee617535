"""The constant data of a parametric QP for the generated C solver.

A predictive controller's :class:`~mpcgen.qp.dense.DenseQP`
(``min ½zᵀHz + (F p + f0)ᵀz  s.t.  L p + l0 <= Ac z <= U p + u0``) becomes,
computed once here:

* the solver's data, taken from the Python reference's
  :class:`~mpcgen.qp.QPWorkspace` so that the C runs on the same numbers:
  ``J0 = L⁻¹`` and ``H`` packed lower-triangular, the general rows of ``Ac``
  normalised, and per row its kind (general / box / zero), column or index,
  sign and norm;
* ``K = H⁻¹F`` and ``k0 = H⁻¹f0``, so that the unconstrained minimiser is
  ``x0 = -(K p + k0)`` on line (no triangular solves, ``f`` is never formed);
* ``L`` and ``U`` as compressed rows (they are mostly zero), the constant
  bounds ``l0``, ``u0`` and, for the bound setters, each row's group
  (amplitude, rate, soft output max/min, slack) and channel;
* the (rate row, amplitude row) pairs of the first move, relaxed on line as
  :meth:`mpcgen.qp.dense.DenseQP.bounds_at` does.
"""

from __future__ import annotations

import numpy as np

from ..qp.dense import RowKind
from ..qp.solver import ROW_BOX, ROW_GENERAL

__all__ = ["qp_solver_data", "row_groups"]


def _packed_lower(M):
    n = M.shape[0]
    return np.concatenate([M[i, :i + 1] for i in range(n)]) if n else np.zeros(0)


def row_groups(qp, nu, ny):
    """Group code (:attr:`RowKind.group <mpcgen.qp.dense.RowKind.group>`) and channel of every constraint row.

    The channel (:attr:`DenseQP.row_channels`) is the input channel for
    amplitude and rate rows, the output (or state) channel for output (state)
    rows and their slacks.
    """
    return (np.array([k.group for k in qp.row_kinds], dtype=int), np.array(qp.row_channels, dtype=int))


def _csr(M):
    ptr, col, val = [0], [], []
    for row in M:
        nz = np.flatnonzero(row)
        col.extend(int(j) for j in nz)
        val.extend(float(row[j]) for j in nz)
        ptr.append(len(col))
    return np.array(ptr, dtype=int), np.array(col, dtype=int), np.array(val, dtype=float)


def qp_solver_data(qp, solver_ws, nu, ny):
    """Everything the C templates need for a QP controller.

    Parameters
    ----------
    qp : DenseQP
    solver_ws : mpcgen.qp.QPWorkspace
        The Python reference's workspace of ``qp`` (its factors are emitted).
    nu, ny : int
        Inputs and outputs (channels of the setters).

    Returns
    -------
    dict
        ``n, m, ng, max_iter``; real arrays ``J0, H, As, norm, sign, K, k0,
        L_val, U_val, l0, u0``; integer arrays ``kind, ref, L_ptr, L_col,
        U_ptr, U_col, group, channel, du0_row, rate_row, amp_row``.
    """
    ws = solver_ws
    K, k0 = qp.parametric_solution()
    general = [i for i in range(ws.m) if ws.kind[i] == ROW_GENERAL]
    ref = np.zeros(ws.m, dtype=int)
    for i in range(ws.m):
        if ws.kind[i] == ROW_BOX:
            ref[i] = ws.box_col[i]
        elif ws.kind[i] == ROW_GENERAL:
            ref[i] = general.index(i)
    L_ptr, L_col, L_val = _csr(qp.L)
    U_ptr, U_col, U_val = _csr(qp.U)
    group, channel = row_groups(qp, nu, ny) if qp.nc else (np.zeros(0, int), np.zeros(0, int))
    pairs = qp.rate_amplitude_pairs
    sign = np.where(ws.kind == ROW_BOX, ws.box_sign, 1.0)
    du0_row = np.full(nu, -1, dtype=int)       # the first move's rate row of each input channel
    for i, kind in enumerate(qp.row_kinds):
        if kind is RowKind.RATE_FIRST:
            du0_row[int(channel[i])] = i
    return {
        "n": ws.n, "m": ws.m, "ng": len(general), "max_iter": ws.max_iter_default,
        "J0": _packed_lower(ws.J0), "H": _packed_lower(ws.H),
        "As": ws.As[general] if general else np.zeros((0, ws.n)),
        "norm": ws.row_norm.copy(), "sign": sign, "kind": ws.kind.astype(int), "ref": ref,
        "K": K, "k0": k0, "L_ptr": L_ptr, "L_col": L_col, "L_val": L_val,
        "U_ptr": U_ptr, "U_col": U_col, "U_val": U_val, "l0": qp.l0.copy(), "u0": qp.u0.copy(),
        "group": group, "channel": channel,
        "du0_row": du0_row, "rate_row": np.array([a for a, _ in pairs], dtype=int), "amp_row": np.array([b for _, b in pairs], dtype=int),
    }
