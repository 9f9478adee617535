"""The constant data of a bound-row QP (:mod:`mpcgen.qp.box`) for the C solver ``mpcgen_box.c``.

:func:`box_data_c` writes the constants of a
:class:`~mpcgen.qp.box.BoxQPWorkspace` as C: ``static const`` arrays (``H``
and ``H^-1`` packed lower-triangular, the row kinds, columns, normalised
nonzeros, norms, ``sdiag``, the dense rows ``Ad`` and ``Pd = H^-1 As``) and the
initialiser of an ``mpcgen_box_data``, taken from the workspace so that the C
runs on the Python reference's numbers.  :func:`box_config` (defined in :mod:`mpcgen.codegen.qp_data`, which the
emitter imports, with :data:`BOX_SOURCES`, :data:`BOX_ARRAYS` and :func:`box_scalars`) gives the
bound-row macros of ``mpcgen_qp_config.h`` (from the constants of
:mod:`mpcgen.qp.box`), :func:`box_solver_files` the solver's files of one
precision and :func:`box_work_sizes` the lengths of its work arrays.
"""

from __future__ import annotations

import numpy as np

from ..qp import box as qp_box
from ..qp import solver as qp_solver
from .emit import c_array_body, c_number, solver_files
from .qp_data import (
    BOX_ARRAYS,
    BOX_FLOAT_TOLERANCES,
    BOX_SOURCES,
    box_config,
    box_scalars,
)

__all__ = ["BOX_SOURCES", "BOX_FLOAT_TOLERANCES", "BOX_ARRAYS", "box_config", "box_solver_files", "box_work_sizes",
           "box_arrays", "box_scalars", "box_data_c"]

# the box method's tie and ratio rules are those of mpcgen.qp.solver (MPCGEN_QP_TIE, MPCGEN_QP_R_TOL)
assert qp_box._TIE == qp_solver._TIE and qp_box._R_TOL == qp_solver._R_TOL


def box_solver_files(real):
    """``{name: text}`` of the solver's files of one precision: ``mpcgen_qp.h`` and ``.c``,
    ``mpcgen_box.h`` and ``.c`` and the configuration ``mpcgen_qp_config.h`` with the bound-row macros
    (those :func:`mpcgen.codegen.emit.solver_files` puts into a folder's ``src/``)."""
    return {rel[len("src/"):]: text for rel, text in solver_files(real, "box", dual=True).items()}


def box_work_sizes(ws):
    """Lengths ``(real, int)`` of the work arrays of ``ws`` (``MPCGEN_BOX_REAL_WORK``, ``MPCGEN_BOX_INT_WORK``)."""
    n, m, qq = ws.n, ws.m, max(ws.q_max, 1)
    return 4 * n + 2 * m + 5 * qq + qq * (qq + 1) // 2, 16 + 2 * n + 5 * m + 6 * qq + 2 * (ws.pdas_max + 1)


def _array(ctype, name, values, real):
    vals = np.asarray(values, dtype=float).reshape(-1)
    body = c_array_body(vals if vals.size else np.zeros(1), ctype if ctype in ("int", "unsigned char") else real)
    return f"static const {ctype} {name}[{max(vals.size, 1)}] = {{\n{body}\n}};\n"


def box_arrays(ws):
    """``[(field, C type, values, doc)]``: the constant arrays of the workspace ``ws`` in the order of
    :data:`BOX_ARRAYS` (``real`` for the solver's real type; the dense rows a row of n zeros without any)."""
    n = ws.n
    values = {"Hp": ws.Hp, "Hip": ws.Hip, "kind": ws.kind, "enter": ws.enter.astype(int), "col0": ws.col0,
              "col1": ws.col1, "val0": ws.val0, "val1": ws.val1, "row_norm": ws.row_norm, "sdiag": ws.sdiag,
              "dslot": ws.dslot, "Ad": ws.Ad.reshape(-1) if ws.ndense else np.zeros(n),
              "Pd": ws.Pd.reshape(-1) if ws.ndense else np.zeros(n)}
    return [(f, ctype, np.asarray(values[f], dtype=float).reshape(-1), doc) for f, ctype, doc in BOX_ARRAYS]


def box_data_c(ws, name="box_qp", real="double"):
    """C text defining ``const mpcgen_box_data NAME`` with the constants of the workspace ``ws``.

    The arrays are ``static const`` (``NAME_Hp``, ...; :func:`box_arrays`), the scalars
    :func:`box_scalars`.
    """
    rt = "mpcgen_qp_real"
    parts = [f"/* the bound-row QP {name}: n = {ws.n}, m = {ws.m}, q_max = {ws.q_max} (mpcgen.codegen.box_data) */\n"]
    for field, ctype, values, _ in box_arrays(ws):
        parts.append(_array(rt if ctype == "real" else ctype, f"{name}_{field}", values, real))
    fields = box_scalars(ws, real, c_number) + [f"{name}_{a}" for a, _, _ in BOX_ARRAYS]
    parts.append(f"const mpcgen_box_data {name} = {{\n    " + ",\n    ".join(fields) + "\n};\n")
    return "\n".join(parts)
