"""The IR of the QP controllers: the constrained optimal GPC, linear MPC, Clarke's GPC with input bounds.

Each is a :class:`~mpcgen.codegen.ir.ControllerIR` with a
:class:`~mpcgen.codegen.ir.QPData` (:func:`mpcgen.codegen.qp_data.qp_solver_data`),
the QP's constant arrays and the workspace of the shared glue (the
unconstrained minimiser, the solver's work arrays, the bounds, p, z, the input
clamp) around the kind's own fields.  The builders read the controllers' public
attributes only.
"""

from __future__ import annotations

from ..errors import CodegenError
from .ir import (QP_STATUSES, ClarkeQPSettings, ConstArray, ControllerIR, Dimensions, OGPCSettings, SizeMacro,
                 common_statuses, has_prev_field, int_field, model_context, ogpc_arrays, ogpc_comment_parts,
                 ogpc_fields, real_field, sized_fields, status_field)
from .qp_data import qp_ir_data, solver_work_sizes

__all__ = ["QP_KINDS", "ogpc_qp_ir", "mpc_ir", "clarke_qp_ir", "qp_arrays"]

#: The IR kinds built here.
QP_KINDS = ("ogpc_qp", "mpc", "clarke_qp")


def qp_arrays(q):
    """The constant arrays of a QP controller: the parametric solution, the bounds, the solver's data."""
    out = [ConstArray(name="HiFt", values=q.K.T, doc="(H^-1 F)' (column j of H^-1 F is row j): the unconstrained "
                                                      "minimiser is -(H^-1 F p + H^-1 f0)"),
           ConstArray(name="Hif0", values=q.k0, doc="H^-1 f0"),
           ConstArray(name="u_min0", values=q.u_min, doc="input amplitude bounds of the problem file (the clamp "
                                                           "of the applied input)", may_hold_inf=True),
           ConstArray(name="u_max0", values=q.u_max, doc="input amplitude bounds of the problem file",
                      may_hold_inf=True)]
    if not q.nc:
        return out
    out += [ConstArray(name="qp_J0", values=q.J0, doc="L^-1 with H = L L' (packed lower rows), the solver's initial J'"),
            ConstArray(name="qp_H", values=q.H, doc="the QP Hessian H (packed lower rows), for the KKT refinement")]
    if q.ng:
        out.append(ConstArray(name="qp_As", values=q.As, doc="general constraint rows divided by their norms"))
    out += [ConstArray(name="qp_kind", values=q.kind, doc="row kind: 0 general, 1 box (one nonzero), 2 zero",
                       ctype="unsigned char"),
            ConstArray(name="qp_ref", values=q.ref, doc="box row: its column; general row: its row in qp_As",
                       ctype="int"),
            ConstArray(name="qp_sign", values=q.sign, doc="box row: the sign of its nonzero"),
            ConstArray(name="qp_norm", values=q.norm, doc="Euclidean norm of each constraint row"),
            ConstArray(name="l0", values=q.l0, doc="constant part of the lower bounds (the problem file's bounds)",
                       may_hold_inf=True),
            ConstArray(name="u0", values=q.u0, doc="constant part of the upper bounds", may_hold_inf=True)]
    if q.shifts.nnz:
        out += [ConstArray(name="shift_ptr", values=q.shifts.ptr, ctype="int",
                           doc="the distinct nonzero rows S of L and U as compressed rows: row k holds "
                               "shift_val[shift_ptr[k] .. shift_ptr[k+1]) in the columns shift_col[...]"),
                ConstArray(name="shift_col", values=q.shifts.col, ctype="int", doc="the column of each value of S"),
                ConstArray(name="shift_val", values=q.shifts.val, doc="the values of S"),
                ConstArray(name="lo_shift", values=q.lo_shift, ctype="int",
                           doc="the row of S in each row's lower bound L p (-1: a constant bound)"),
                ConstArray(name="hi_shift", values=q.hi_shift, ctype="int",
                           doc="the row of S in each row's upper bound U p (-1: a constant bound)")]
    out += [
            ConstArray(name="row_group", values=q.group, ctype="unsigned char",
                       doc="row group: 0 amplitude, 1 rate, 2 soft output max, 3 soft output min, 4 slack"),
            ConstArray(name="row_channel", values=q.channel, ctype="int",
                       doc="input channel (groups 0, 1) or output channel (groups 2-4) of each row")]
    if q.has_du:
        out.append(ConstArray(name="du0_row", values=q.du0_row, ctype="int", doc="the first move's rate row of each "
                              "input (its bounds clamp the input when the QP fails)"))
    if len(q.rate_row):
        out += [ConstArray(name="rate_row", values=q.rate_row, ctype="int",
                           doc="first-move rate rows whose amplitude row wins on a conflict"),
                ConstArray(name="amp_row", values=q.amp_row, ctype="int", doc="the amplitude row of each rate_row")]
    return out


def _y_bound_arrays(q, ny):
    """Which outputs have soft upper and lower bound rows (the y setter accepts bounds for those only)."""
    if not q.has_y:
        return []
    has_max = [1 if j in q.y_max_channels else 0 for j in range(ny)]
    has_min = [1 if j in q.y_min_channels else 0 for j in range(ny)]
    return [ConstArray(name="has_y_max", values=has_max, ctype="unsigned char",
                       doc="1 for the outputs with soft upper bound rows"),
            ConstArray(name="has_y_min", values=has_min, ctype="unsigned char",
                       doc="1 for the outputs with soft lower bound rows")]


def _qp_fields_head(q):
    """The QP's fields of the workspace before the kind's own (reals)."""
    out = []
    if q.nc:
        rwork, _ = solver_work_sizes(q.n, q.m)
        out += [real_field("qp_x0", q.nz, "the unconstrained minimiser -(H^-1 F p + H^-1 f0)", "NZ"),
                real_field("qp_real_work", rwork, "the QP solver's work arrays and kept factors (src/mpcgen_qp.h)"),
                real_field("lo0", q.nc, "constant part of the row bounds (set by the setters)", "NC"),
                real_field("hi0", q.nc, "", "NC"),
                real_field("lo", q.nc, "bounds of the last QP", "NC"),
                real_field("hi", q.nc, "", "NC")]
        if q.shifts.nnz:
            out.append(real_field("shift", q.shifts.ptr.size - 1, "S p: the distinct parametric parts of the bounds "
                                                                   "of the last QP"))
    return out + [real_field("p", q.np, "parameter of the last QP", "NP"),
                  real_field("z", q.nz, "solution of the last QP", "NZ"),
                  real_field("u_min", None, "amplitude bounds of the applied input", "NU"),
                  real_field("u_max", None, "", "NU"),
                  real_field("u_prev", None, "u(t-1)", "NU")]


def _qp_fields_tail(q, ints=()):
    """The QP's fields of the workspace after the kind's own (the last input, ints, the status)."""
    out = [real_field("u_last", None, "last valid input", "NU")]
    if q.nc:
        out.append(int_field("qp_int_work", "the QP solver's active set and state (src/mpcgen_qp.h)",
                        solver_work_sizes(q.n, q.m)[1]))
    return out + list(ints) + [
                  int_field("qp_iter", "iterations of the last QP (0 without constraints)"),
                  int_field("qp_status", "MPCGEN_QP_* status of the last QP (0 without constraints)"),
                  status_field()]


#: What each segment of p holds (:class:`mpcgen.qp.dense.Segment`).
_SEGMENT_DOCS = {"x": "the state or its estimate x(t)", "R": "the future set points", "r0": "the set point r(t)",
                 "u_prev": "the previous input u(t-1)", "sigma": "the integrator state sigma(t)",
                 "yhist": "the past outputs y(t), y(t-1), ...", "vhist": "the past moves du(t-1), du(t-2), ..."}


def _qp_sizes(q):
    """NZ, NP, NC and the offset and length of each segment of p (``NAME_P_X``, ``NAME_P_X_LEN``, ...)."""
    params = ", ".join(f"{s.name} ({s.size})" for s in q.layout)
    rows = f" ({q.m - q.ng} box rows, {q.ng} general)" if q.nc else ""
    out = [SizeMacro(name="NZ", value=q.nz, doc="QP decision variables", json="nz"),
           SizeMacro(name="NP", value=q.np, doc=f"QP parameter p: {params}", json="np"),
           SizeMacro(name="NC", value=q.nc, doc=f"QP constraint rows{rows}", json="nc")]
    for seg in q.layout:
        what = _SEGMENT_DOCS.get(seg.name, seg.name)
        out += [SizeMacro(name=f"P_{seg.name.upper()}", value=seg.offset, doc=f"offset in p of {seg.name}: {what}"),
                SizeMacro(name=f"P_{seg.name.upper()}_LEN", value=seg.size, doc=f"length of {seg.name} in p")]
    return tuple(out)


def _qp_ir(kind, comment, dims, measures, sysd, q, arrays=(), fields=(), settings=None, ints=()):
    all_fields = _qp_fields_head(q) + list(fields) + _qp_fields_tail(q, ints)
    return ControllerIR(kind=kind, comment=comment, dims=dims, measures=measures, model=model_context(sysd),
                        arrays=tuple(arrays) + tuple(qp_arrays(q)) + tuple(_y_bound_arrays(q, dims.ny)),
                        workspace=sized_fields(all_fields, dims),
                        statuses=common_statuses() + QP_STATUSES, sizes=_qp_sizes(q), qp=q, settings=settings)


def ogpc_qp_ir(c):
    """IR of the input-constrained optimal GPC (:class:`~mpcgen.control.constrained.ConstrainedOGPC`)."""
    g, sysd = c.g, c.g.sys
    Nu = c.qp.n_moves // sysd.nu
    comment = ", ".join([f"input-constrained optimal GPC (Kobayashi et al. 1999 as a dense QP), N = {g.N}, "
                         f"d = {g.d}, Nu = {Nu}"] + ogpc_comment_parts(g))
    dims = Dimensions(nx=sysd.nx, nu=sysd.nu, ny=sysd.ny, N=g.N, d=g.d, nmeas=sysd.nx if g.measures == "state"
                      else sysd.ny)
    settings = OGPCSettings(observer=g.observer is not None, integrator=g.Jtilde is not None)
    return _qp_ir("ogpc_qp", comment, dims, g.measures, sysd, qp_ir_data(c.qp, sysd.nu, sysd.ny),
                  ogpc_arrays(g, qp=True), ogpc_fields(settings, qp=True), settings, has_prev_field(settings))


def mpc_ir(c):
    """IR of linear MPC (:class:`~mpcgen.control.mpc.MPC`)."""
    sysd = c.sys
    dims = Dimensions(nx=sysd.nx, nu=sysd.nu, ny=sysd.ny, N=c.N, nmeas=sysd.nx)
    return _qp_ir("mpc", f"linear MPC (dense QP, DARE terminal weight), N = {c.N}, Nu = {c.Nu}", dims, "state",
                  sysd, qp_ir_data(c.qp, sysd.nu, sysd.ny))


def clarke_qp_ir(c):
    """IR of Clarke's GPC with input bounds (:class:`~mpcgen.control.constrained_clarke.ConstrainedClarkeGPC`)."""
    cl = c.c
    if c.sys is None:
        raise CodegenError("the constrained Clarke GPC needs its design model (build it with ClarkeGPC.from_lti)")
    lay = c.qp.layout
    nF, nG = lay.segment("yhist").size, lay.segment("vhist").size
    dims = Dimensions(nx=c.sys.nx, nu=1, ny=1, N=cl.N2, nmeas=1)
    fields = [real_field("yhist", max(nF, 1), "y(t), y(t-1), ..."), real_field("vhist", max(nG, 1), "du(t-1), du(t-2), ...")]
    return _qp_ir("clarke_qp", f"Clarke's GPC with input bounds (dense QP on the moves), "
                  f"N1 = {cl.N1}, N2 = {cl.N2}, Nu = {cl.Nu}, lambda = {cl.lam:g}", dims, "output", c.sys,
                  qp_ir_data(c.qp, 1, 1), fields=fields, settings=ClarkeQPSettings(N1=cl.N1, n_yhist=nF, n_vhist=nG))
