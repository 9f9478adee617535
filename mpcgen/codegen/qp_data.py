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
* ``L`` and ``U`` as compressed rows (they are mostly zero), and their
  distinct rows (:func:`bound_shifts`: each product with p is computed once),
  the constant bounds ``l0``, ``u0`` and, for the bound setters, each row's
  group (amplitude, rate, soft output max/min, slack) and channel;
* the (rate row, amplitude row) pairs of the first move, relaxed on line as
  :meth:`mpcgen.qp.dense.DenseQP.bounds_at` does.
"""

from __future__ import annotations

from collections import namedtuple
from pathlib import Path

import numpy as np

from ..qp import box as qp_box
from ..qp import solver as qp_solver
from ..qp.dense import RowKind
from ..qp.solver import (
    ACCEPT_TOL,
    DEFAULT_DEP_TOL,
    DEFAULT_TOL,
    DUAL_TOL,
    ROW_BOX,
    ROW_GENERAL,
)
from .ir import ParamSegment, QPData, SparseRows

__all__ = ["qp_solver_data", "qp_ir_data", "row_groups", "bound_shifts", "ROW_GROUPS", "SOLVER_SOURCES", "SOLVER_CONFIG", "solver_config", "solver_work_sizes",
           "FLOAT_TOLERANCES",
           "BOX_SOURCES", "BOX_FLOAT_TOLERANCES", "BOX_ARRAYS", "box_config", "box_scalars"]

#: The fixed C sources of the solver, shipped in the package and copied unchanged into ``src/``.
SOLVER_SOURCES = tuple(Path(__file__).parent / "c" / name for name in ("mpcgen_qp.h", "mpcgen_qp.c"))
#: The generated header that configures them (one text per precision).
SOLVER_CONFIG = "mpcgen_qp_config.h"

#: The solver's tolerances in float (eps 1.2e-7 leaves no room for those of double): primal
#: feasibility, linear dependence (squared), ratio test, ties, dual feasibility of a hot start, and the
#: acceptance of a solved answer (no row violated by more than accept_tol of its bound's scale,
#: mpcgen.qp.solver.ACCEPT_TOL in double; beyond it the status is MPCGEN_QP_NUMERIC).
FLOAT_TOLERANCES = {"tol": 1e-6, "dep_tol2": 1e-10, "r_tol": 1e-6, "tie": 1e-5, "dual_tol": 1e-3,
                    "accept_tol": 1e-2}

#: The setter groups of the constraint rows (:attr:`mpcgen.qp.dense.RowKind.group`): (C name, code).
ROW_GROUPS = tuple((name, code) for code, name in sorted({
    RowKind.AMPLITUDE.group: "AMPLITUDE", RowKind.RATE.group: "RATE", RowKind.Y_MAX.group: "Y_MAX",
    RowKind.Y_MIN.group: "Y_MIN", RowKind.SLACK.group: "SLACK"}.items()))

#: One macro of ``mpcgen_qp_config.h``.
ConfigMacro = namedtuple("ConfigMacro", "name value doc")


def solver_work_sizes(n, m):
    """Lengths of the solver's real and int work arrays (``MPCGEN_QP_REAL_WORK``, ``MPCGEN_QP_INT_WORK``).

    Jt and R (n x n), d, z, r, u, w, tmp (n), the scaled bounds (2 m); the
    active set (3 n), the row flags (3 m) and the solver's state (4 ints): the
    fields of :class:`mpcgen.qp.QPWorkspace` (x0 and the iterate x are the caller's).
    """
    return 2 * n * n + 6 * n + 2 * m, 3 * n + 3 * m + 4


def solver_config(real, number):
    """The macros of ``mpcgen_qp_config.h`` for a precision.

    The tolerances are those of :mod:`mpcgen.qp.solver` in double
    (``DEFAULT_TOL``, ``DEFAULT_DEP_TOL`` squared as the reference squares it,
    ``_R_TOL``, ``_TIE``, ``DUAL_TOL``) and :data:`FLOAT_TOLERANCES` in float;
    ``number(value, real)`` writes a C literal.
    """
    if real == "double":
        tol = {"tol": DEFAULT_TOL, "dep_tol2": DEFAULT_DEP_TOL * DEFAULT_DEP_TOL, "r_tol": qp_solver._R_TOL,
               "tie": qp_solver._TIE, "dual_tol": DUAL_TOL, "accept_tol": ACCEPT_TOL}
        where = "mpcgen.qp.solver"
    else:
        tol = FLOAT_TOLERANCES
        where = "mpcgen.codegen.qp_data.FLOAT_TOLERANCES"
    return [
        ConfigMacro("MPCGEN_QP_SYMBOL(name)", "name##" + ("_d" if real == "double" else "_f"),
                    "the external symbols carry the suffix of the precision (a float and a double "
                    "controller link together)"),
        ConfigMacro("MPCGEN_QP_SQRT", "sqrt" if real == "double" else "sqrtf", "the square root of <math.h>"),
        ConfigMacro("MPCGEN_QP_ZERO", number(0.0, real), "0 in the solver's type"),
        ConfigMacro("MPCGEN_QP_ONE", number(1.0, real), "1 in the solver's type"),
        ConfigMacro("MPCGEN_QP_GIVENS_TINY", number(0.0 if real == "double" else 2.0 ** -60, real),
                    "a Givens rotation of entries below this in magnitude divides them by the larger "
                    "first, so that their squares do not underflow (0 in double: never, as "
                    "mpcgen.qp.solver._givens; 2^-60 in float, whose squares lose bits below 2^-126)"),
        ConfigMacro("MPCGEN_QP_TOL", number(tol["tol"], real),
                    f"primal feasibility, relative ({where}: {'DEFAULT_TOL' if real == 'double' else 'tol'})"),
        ConfigMacro("MPCGEN_QP_DEP_TOL2", number(tol["dep_tol2"], real),
                    f"linear dependence, squared ({where}: "
                    f"{'DEFAULT_DEP_TOL * DEFAULT_DEP_TOL' if real == 'double' else 'dep_tol2'})"),
        ConfigMacro("MPCGEN_QP_R_TOL", number(tol["r_tol"], real),
                    f"ratio test threshold on r, relative ({where}: {'_R_TOL' if real == 'double' else 'r_tol'})"),
        ConfigMacro("MPCGEN_QP_TIE", number(tol["tie"], real),
                    f"relative tie tolerance of the choices ({where}: {'_TIE' if real == 'double' else 'tie'})"),
        ConfigMacro("MPCGEN_QP_DUAL_TOL", number(tol["dual_tol"], real),
                    f"dual feasibility of the final active set, relative ({where}: "
                    f"{'DUAL_TOL' if real == 'double' else 'dual_tol'})"),
        ConfigMacro("MPCGEN_QP_ACCEPT_TOL", number(tol["accept_tol"], real),
                    f"acceptance of a solved answer: no row violated by more than this times max(1, |bound|) "
                    f"({where}: {'ACCEPT_TOL' if real == 'double' else 'accept_tol'})"),
    ]


#: The fixed C sources of the bound-row solver (with those of :data:`mpcgen.codegen.qp_data.SOLVER_SOURCES`,
#: whose header it includes for the statuses and the real type).
BOX_SOURCES = tuple(Path(__file__).parent / "c" / name for name in ("mpcgen_box.h", "mpcgen_box.c"))

#: The bound-row solver's tolerances in float: the relative pivot of a dependent row (the rounding of a
#: Schur complement's pivot is of order eps sdiag, 1.2e-7 in float) and the refinement threshold.
BOX_FLOAT_TOLERANCES = {"pivot_tol": 1e-5, "refine_tol": 1e-5}

#: The arrays of an ``mpcgen_box_data`` in the order of its pointer fields: (field, C type, doc).
BOX_ARRAYS = (
    ("Hp", "real", "H, packed lower rows"),
    ("Hip", "real", "H^-1, packed lower rows"),
    ("kind", "unsigned char", "row kind: 0 zero, 1 box, 2 pair, 3 dense (MPCGEN_BOX_ROW_*)"),
    ("enter", "unsigned char", "1: the row may enter a PDAS working set"),
    ("col0", "int", "box and pair rows: their first column"),
    ("col1", "int", "pair rows: their second column"),
    ("val0", "real", "the normalised first nonzero of box and pair rows"),
    ("val1", "real", "the normalised second nonzero of pair rows"),
    ("row_norm", "real", "Euclidean norm of each row (1 for a zero row)"),
    ("sdiag", "real", "As_i' H^-1 As_i of each normalised row"),
    ("dslot", "int", "dense rows: their row in Ad and Pd, else -1"),
    ("Ad", "real", "the normalised dense rows (ndense x n, row major)"),
    ("Pd", "real", "H^-1 As_i of the dense rows (ndense x n)"),
)


def box_config(real, number):
    """The bound-row macros of ``mpcgen_qp_config.h`` for a precision (``number(value, real)`` writes a
    C literal): in double :data:`mpcgen.qp.box.DEFAULT_PIVOT_TOL`, :data:`~mpcgen.qp.box.REFINE_TOL` and
    ``_EPS``, in float :data:`BOX_FLOAT_TOLERANCES` and the float epsilon; the default cap
    :data:`~mpcgen.qp.box.DEFAULT_PDAS_MAX`."""
    if real == "double":
        pivot, refine, eps = qp_box.DEFAULT_PIVOT_TOL, qp_box.REFINE_TOL, qp_box._EPS
        where = "mpcgen.qp.box"
    else:
        pivot, refine = BOX_FLOAT_TOLERANCES["pivot_tol"], BOX_FLOAT_TOLERANCES["refine_tol"]
        eps = float(np.finfo(np.float32).eps)
        where = "mpcgen.codegen.box_data.BOX_FLOAT_TOLERANCES"
    return [
        ConfigMacro("MPCGEN_BOX_FMA", "fma" if real == "double" else "fmaf",
                    "the fused multiply-add of <math.h> (the compensated residuals of the refinement)"),
        ConfigMacro("MPCGEN_BOX_PIVOT_TOL", number(pivot, real),
                    f"default relative pivot of a dependent row of the RANGE factor ({where}: "
                    f"{'DEFAULT_PIVOT_TOL' if real == 'double' else 'pivot_tol'})"),
        ConfigMacro("MPCGEN_BOX_PDAS_MAX", str(int(qp_box.DEFAULT_PDAS_MAX)),
                    "default cap on the PDAS solves of one call (mpcgen.qp.box: DEFAULT_PDAS_MAX)"),
        ConfigMacro("MPCGEN_BOX_REFINE_TOL", number(refine, real),
                    f"a reduced solve is refined when its error estimate exceeds this times max(1, |x|) "
                    f"({where}: {'REFINE_TOL' if real == 'double' else 'refine_tol'})"),
        ConfigMacro("MPCGEN_BOX_EPS", number(eps, real),
                    "the unit roundoff of the error estimate (mpcgen.qp.box: _EPS in double)"),
    ]


def box_scalars(ws, real, number):
    """The scalar fields of an ``mpcgen_box_data`` initialiser (C text), in order: n, m, q_max, the PDAS
    cap, pdas_pair, fallback_cold, nlate, the pivot tolerance, cond(H); the pivot tolerance and the PDAS cap
    are the configuration's macros when they are the defaults (tolerances are not typed in C)."""
    pivot = "MPCGEN_BOX_PIVOT_TOL" if ws.pivot_tol == qp_box.DEFAULT_PIVOT_TOL else number(ws.pivot_tol, real)
    pdas_max = "MPCGEN_BOX_PDAS_MAX" if ws.pdas_max == qp_box.DEFAULT_PDAS_MAX else str(ws.pdas_max)
    return [str(ws.n), str(ws.m), str(ws.q_max), pdas_max, str(int(ws.pdas_pair)),
            str(int(ws.fallback_start == "cold")), str(int(ws.nlate)), pivot, number(ws.cond_H, real)]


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


def bound_shifts(L, U):
    """The distinct nonzero rows of L and U, and which of them each row's bounds add.

    ``L p`` and ``U p`` are mostly zero and repeat (the input bounds all move
    with the same integrator state), so the C computes each distinct row's
    product with p once; each is the same sum in column order as the row's own.

    Returns
    -------
    shifts : SparseRows
    lo_shift, hi_shift : ndarray of int
        The row of ``shifts`` of each row of L and of U, -1 for an empty row.
    """
    table, dense = {}, []
    index = []
    for M in (L, U):
        idx = np.full(M.ptr.size - 1, -1, dtype=int)
        for i in range(M.ptr.size - 1):
            a, b = int(M.ptr[i]), int(M.ptr[i + 1])
            if b == a:
                continue
            key = (tuple(int(c) for c in M.col[a:b]), tuple(float(v) for v in M.val[a:b]))
            if key not in table:
                table[key] = len(dense)
                dense.append(key)
            idx[i] = table[key]
        index.append(idx)
    ptr, col, val = [0], [], []
    for cols, vals in dense:
        col.extend(cols)
        val.extend(vals)
        ptr.append(len(col))
    shifts = SparseRows(ptr=np.array(ptr, dtype=int), col=np.array(col, dtype=int), val=np.array(val, dtype=float))
    return shifts, index[0], index[1]


def qp_solver_data(qp, solver_ws, nu, ny, hot_start=True):
    """Everything the C needs for a QP controller.

    Parameters
    ----------
    qp : DenseQP
    solver_ws : mpcgen.qp.QPWorkspace
        The Python reference's workspace of ``qp`` (its factors are emitted).
    nu, ny : int
        Inputs and outputs (channels of the setters).
    hot_start : bool
        Start every QP from the previous one's active set (else cold).

    Returns
    -------
    QPData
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
    group, channel = row_groups(qp, nu, ny) if qp.nc else (np.zeros(0, int), np.zeros(0, int))
    pairs = qp.rate_amplitude_pairs
    sign = np.where(ws.kind == ROW_BOX, ws.box_sign, 1.0)
    du0_row = np.full(nu, -1, dtype=int)       # the first move's rate row of each input channel
    for i, kind in enumerate(qp.row_kinds):
        if kind is RowKind.RATE_FIRST:
            du0_row[int(channel[i])] = i
    cons = qp.constraints
    L, U = SparseRows.from_dense(qp.L), SparseRows.from_dense(qp.U)
    shifts, lo_shift, hi_shift = bound_shifts(L, U)
    layout, off = [], 0
    for seg in qp.layout:
        layout.append(ParamSegment(name=seg.name, offset=off, size=seg.size))
        off += seg.size
    return QPData(
        n=ws.n, m=ws.m, ng=len(general), max_iter=ws.max_iter_default, nz=qp.nz, np=qp.np, nc=qp.nc,
        J0=_packed_lower(ws.J0), H=_packed_lower(ws.H), As=ws.As[general] if general else np.zeros((0, ws.n)),
        norm=ws.row_norm.copy(), sign=sign, kind=ws.kind.astype(int), ref=ref, K=K, k0=k0,
        L=L, U=U, shifts=shifts, lo_shift=lo_shift, hi_shift=hi_shift, l0=qp.l0.copy(), u0=qp.u0.copy(),
        group=group, channel=channel, du0_row=du0_row, rate_row=np.array([a for a, _ in pairs], dtype=int),
        amp_row=np.array([b for _, b in pairs], dtype=int),
        u_min=cons.u_min if cons.u_min is not None else np.full(nu, -np.inf),
        u_max=cons.u_max if cons.u_max is not None else np.full(nu, np.inf),
        has_u=cons.u_min is not None or cons.u_max is not None, has_du=bool(cons.has_rate),
        has_y=bool(cons.has_output), soft=bool(cons.soft and (cons.has_output or cons.has_state)),
        cond_H=float(np.linalg.cond(qp.H)), layout=tuple(layout),
        hot_start=bool(hot_start))


def qp_ir_data(qp, nu, ny, hot_start=True, method="dual"):
    """The :class:`~mpcgen.codegen.ir.QPData` of a controller's :class:`~mpcgen.qp.dense.DenseQP`
    (the numbers of the Python reference's own :class:`~mpcgen.qp.QPWorkspace`; with ``method = "box"``
    also those of its :class:`~mpcgen.qp.box.BoxQPWorkspace`, as the ``mpcgen-box`` backend makes it)."""
    from dataclasses import replace

    from ..qp import QPWorkspace

    data = qp_solver_data(qp, QPWorkspace(qp.H, qp.Ac), nu, ny, hot_start)
    if method == "dual" or not qp.nc:
        return data
    if method != "box":
        raise ValueError(f"internal: unknown QP method {method!r}")
    from ..qp.box import BoxQPWorkspace

    box = BoxQPWorkspace(qp.H, qp.Ac)
    return replace(data, method="box", box=box, max_iter=box.max_iter_default)
