"""The constant data of a bound-row QP (:mod:`mpcgen.qp.box`) for the C solver ``mpcgen_box.c``.

:func:`box_data_c` writes the constants of a
:class:`~mpcgen.qp.box.BoxQPWorkspace` as C: ``static const`` arrays (``H``
and ``H^-1`` packed lower-triangular, the row kinds, columns, normalised
nonzeros, norms, ``sdiag``, the dense rows ``Ad`` and ``Pd = H^-1 As``) and the
initialiser of an ``mpcgen_box_data``, taken from the workspace so that the C
runs on the Python reference's numbers.  :func:`box_config` gives the
bound-row macros of ``mpcgen_qp_config.h`` (from the constants of
:mod:`mpcgen.qp.box`), :func:`box_solver_files` the solver's files of one
precision and :func:`box_work_sizes` the lengths of its work arrays.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..qp import box as qp_box
from ..qp import solver as qp_solver
from .emit import _env, c_array_body, c_number
from .qp_data import SOLVER_CONFIG, SOLVER_SOURCES, ConfigMacro, solver_config

__all__ = ["BOX_SOURCES", "BOX_FLOAT_TOLERANCES", "BOX_ARRAYS", "box_config", "box_solver_files", "box_work_sizes",
           "box_arrays", "box_scalars", "box_data_c"]

#: The fixed C sources of the bound-row solver (with those of :data:`mpcgen.codegen.qp_data.SOLVER_SOURCES`,
#: whose header it includes for the statuses and the real type).
BOX_SOURCES = tuple(Path(__file__).parent / "c" / name for name in ("mpcgen_box.h", "mpcgen_box.c"))

#: The bound-row solver's tolerances in float: the relative pivot of a dependent row (the rounding of a
#: Schur complement's pivot is of order eps sdiag, 1.2e-7 in float) and the refinement threshold.
BOX_FLOAT_TOLERANCES = {"pivot_tol": 1e-5, "refine_tol": 1e-5}

# the box method's tie and ratio rules are those of mpcgen.qp.solver (MPCGEN_QP_TIE, MPCGEN_QP_R_TOL)
assert qp_box._TIE == qp_solver._TIE and qp_box._R_TOL == qp_solver._R_TOL


def box_config(real, number=c_number):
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


def box_solver_files(real):
    """``{name: text}`` of the solver's files of one precision: ``mpcgen_qp.h`` and ``.c``,
    ``mpcgen_box.h`` and ``.c`` and the configuration ``mpcgen_qp_config.h`` with the bound-row macros."""
    files = {path.name: path.read_text() for path in SOLVER_SOURCES + BOX_SOURCES}
    files[SOLVER_CONFIG] = _env().get_template(SOLVER_CONFIG + ".j2").render(
        real=real, qp_config=solver_config(real, c_number), box_config=box_config(real, c_number))
    return files


def box_work_sizes(ws):
    """Lengths ``(real, int)`` of the work arrays of ``ws`` (``MPCGEN_BOX_REAL_WORK``, ``MPCGEN_BOX_INT_WORK``)."""
    n, m, qq = ws.n, ws.m, max(ws.q_max, 1)
    return 4 * n + 2 * m + 5 * qq + qq * (qq + 1) // 2, 16 + 2 * n + 5 * m + 6 * qq + 2 * (ws.pdas_max + 1)


def _array(ctype, name, values, real):
    vals = np.asarray(values, dtype=float).reshape(-1)
    body = c_array_body(vals if vals.size else np.zeros(1), ctype if ctype in ("int", "unsigned char") else real)
    return f"static const {ctype} {name}[{max(vals.size, 1)}] = {{\n{body}\n}};\n"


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


def box_arrays(ws):
    """``[(field, C type, values, doc)]``: the constant arrays of the workspace ``ws`` in the order of
    :data:`BOX_ARRAYS` (``real`` for the solver's real type; the dense rows a row of n zeros without any)."""
    n = ws.n
    values = {"Hp": ws.Hp, "Hip": ws.Hip, "kind": ws.kind, "enter": ws.enter.astype(int), "col0": ws.col0,
              "col1": ws.col1, "val0": ws.val0, "val1": ws.val1, "row_norm": ws.row_norm, "sdiag": ws.sdiag,
              "dslot": ws.dslot, "Ad": ws.Ad.reshape(-1) if ws.ndense else np.zeros(n),
              "Pd": ws.Pd.reshape(-1) if ws.ndense else np.zeros(n)}
    return [(f, ctype, np.asarray(values[f], dtype=float).reshape(-1), doc) for f, ctype, doc in BOX_ARRAYS]


def box_scalars(ws, real="double"):
    """The scalar fields of an ``mpcgen_box_data`` initialiser (C text), in order: n, m, q_max, the PDAS
    cap, pdas_pair, fallback_cold, nlate, the pivot tolerance, cond(H); the pivot tolerance and the PDAS cap
    are the configuration's macros when they are the defaults (tolerances are not typed in C)."""
    pivot = "MPCGEN_BOX_PIVOT_TOL" if ws.pivot_tol == qp_box.DEFAULT_PIVOT_TOL else c_number(ws.pivot_tol, real)
    pdas_max = "MPCGEN_BOX_PDAS_MAX" if ws.pdas_max == qp_box.DEFAULT_PDAS_MAX else str(ws.pdas_max)
    return [str(ws.n), str(ws.m), str(ws.q_max), pdas_max, str(int(ws.pdas_pair)),
            str(int(ws.fallback_start == "cold")), str(int(ws.nlate)), pivot, c_number(ws.cond_H, real)]


def box_data_c(ws, name="box_qp", real="double"):
    """C text defining ``const mpcgen_box_data NAME`` with the constants of the workspace ``ws``.

    The arrays are ``static const`` (``NAME_Hp``, ...; :func:`box_arrays`), the scalars
    :func:`box_scalars`.
    """
    rt = "mpcgen_qp_real"
    parts = [f"/* the bound-row QP {name}: n = {ws.n}, m = {ws.m}, q_max = {ws.q_max} (mpcgen.codegen.box_data) */\n"]
    for field, ctype, values, _ in box_arrays(ws):
        parts.append(_array(rt if ctype == "real" else ctype, f"{name}_{field}", values, real))
    fields = box_scalars(ws, real) + [f"{name}_{a}" for a, _, _ in BOX_ARRAYS]
    parts.append(f"const mpcgen_box_data {name} = {{\n    " + ",\n    ".join(fields) + "\n};\n")
    return "\n".join(parts)
