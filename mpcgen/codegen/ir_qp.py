"""The IR of the QP controllers: the constrained optimal GPC, linear MPC, Clarke's GPC with input bounds.

Each is a :class:`~mpcgen.codegen.ir.ControllerIR` with a
:class:`~mpcgen.codegen.ir.QPData` (:func:`mpcgen.codegen.qp_data.qp_solver_data`),
the QP's constant arrays and the workspace of the shared glue (the
unconstrained minimiser, the solver's work arrays, the bounds, p, z, the input
clamp) around the kind's own fields.  The builders read the controllers' public
attributes only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CodegenError
from ..qp.dense import RowKind
from .ir import (
    QP_STATUSES,
    ClarkeQPSettings,
    ConstArray,
    ControllerIR,
    Dimensions,
    OGPCSettings,
    SizeMacro,
    common_statuses,
    has_prev_field,
    int_field,
    model_context,
    ogpc_arrays,
    ogpc_comment_parts,
    ogpc_fields,
    real_field,
    sized_fields,
    status_field,
)
from .qp_data import qp_ir_data, solver_work_sizes

__all__ = ["QP_KINDS", "MPCSettings", "ogpc_qp_ir", "mpc_ir", "clarke_qp_ir", "qp_arrays"]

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
    if q.method == "box":
        out += _box_arrays(q)
    else:
        out += _dual_arrays(q)
    out += [ConstArray(name="l0", values=q.l0, doc="constant part of the lower bounds (the problem file's bounds)",
                       may_hold_inf=True),
            ConstArray(name="u0", values=q.u0, doc="constant part of the upper bounds", may_hold_inf=True)]
    return out + _row_arrays(q)


def _box_arrays(q):
    """The bound-row solver's data (:func:`mpcgen.codegen.box_data.box_arrays`): ``NAME_box_Hp``, ..."""
    from .box_data import box_arrays

    return [ConstArray(name=f"box_{field}", values=values, ctype=ctype, doc=f"bound-row QP: {doc}")
            for field, ctype, values, doc in box_arrays(q.box)]


def _dual_arrays(q):
    """The dual active-set solver's data (the fields of mpcgen_qp_data)."""
    out = [ConstArray(name="qp_J0", values=q.J0, doc="L^-1 with H = L L' (packed lower rows), the solver's initial J'"),
           ConstArray(name="qp_H", values=q.H, doc="the QP Hessian H (packed lower rows), for the KKT refinement")]
    if q.ng:
        out.append(ConstArray(name="qp_As", values=q.As, doc="general constraint rows divided by their norms"))
    out += [ConstArray(name="qp_kind", values=q.kind, doc="row kind: 0 general, 1 box (one nonzero), 2 zero",
                       ctype="unsigned char"),
            ConstArray(name="qp_ref", values=q.ref, doc="box row: its column; general row: its row in qp_As",
                       ctype="int"),
            ConstArray(name="qp_sign", values=q.sign, doc="box row: the sign of its nonzero"),
            ConstArray(name="qp_norm", values=q.norm, doc="Euclidean norm of each constraint row")]
    return out


def _row_arrays(q):
    """The bounds' parametric parts, the setters' groups and channels, the first move's rows."""
    out = []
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


def qp_work_sizes(q):
    """Lengths ``(real, int)`` of the QP solver's work arrays of a controller's QP (its method's)."""
    if q.method == "box":
        from .box_data import box_work_sizes

        return box_work_sizes(q.box)
    return solver_work_sizes(q.n, q.m)


def _header(q):
    return "mpcgen_box.h" if q.method == "box" else "mpcgen_qp.h"


def _kept(q):
    return "working set" if q.method == "box" else "active set"


def _qp_fields_head(q):
    """The QP's fields of the workspace before the kind's own (reals)."""
    out = []
    if q.nc:
        rwork, _ = qp_work_sizes(q)
        out += [real_field("qp_x0", q.nz, "the unconstrained minimiser -(H^-1 F p + H^-1 f0)", "NZ"),
                real_field("qp_real_work", rwork, f"the QP solver's work arrays and kept factors (src/{_header(q)})"),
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
        out.append(int_field("qp_int_work", f"the QP solver's {_kept(q)} and state (src/{_header(q)})",
                        qp_work_sizes(q)[1]))
    return out + list(ints) + [
                  int_field("qp_iter", "iterations of the last QP (0 without constraints)"),
                  int_field("qp_status", "MPCGEN_QP_* status of the last QP (0 without constraints)"),
                  status_field()]


#: What each segment of p holds (:class:`mpcgen.qp.dense.Segment`).
_SEGMENT_DOCS = {"x": "the state or its estimate x(t)", "R": "the future set points", "r0": "the set point r(t)",
                 "u_prev": "the previous input u(t-1)", "sigma": "the integrator state sigma(t)",
                 "yhist": "the past outputs y(t), y(t-1), ...", "vhist": "the past moves du(t-1), du(t-2), ...",
                 "d": "the disturbance estimate d^(t|t)", "xs": "the steady-state target x_s",
                 "us": "the steady-state target u_s",
                 "e": "the Kalman innovation y(t) - C x^(t), the optimal GPC's disturbance estimate",
                 "w": "the state prediction error x(t) - A x(t-1) - B u(t-1), the optimal GPC's disturbance estimate"}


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


def _qp_ir(kind, comment, dims, measures, sysd, q, arrays=(), fields=(), settings=None, ints=(), sizes=(),
           tracked=None):
    all_fields = _qp_fields_head(q) + list(fields) + _qp_fields_tail(q, ints)
    return ControllerIR(kind=kind, comment=comment, dims=dims, measures=measures, model=model_context(sysd),
                        arrays=tuple(arrays) + tuple(qp_arrays(q)) + tuple(_y_bound_arrays(q, dims.ny)),
                        workspace=sized_fields(all_fields, dims),
                        statuses=common_statuses() + QP_STATUSES, sizes=_qp_sizes(q) + tuple(sizes), qp=q,
                        settings=settings, tracked=tracked)


def _method(c):
    """The QP method of the controller's C (:attr:`~mpcgen.control.base.QPControllerMixin.qp_method`)."""
    return getattr(c, "qp_method", "dual")


def _hot(c):
    """Whether the controller's QPs start hot (:attr:`~mpcgen.control.base.QPControllerMixin.qp_start`)."""
    return getattr(c, "qp_start", "hot") == "hot"


def ogpc_qp_ir(c):
    """IR of the input-constrained optimal GPC (:class:`~mpcgen.control.constrained.ConstrainedOGPC`)."""
    g, sysd = c.g, c.g.sys
    Nu = c.qp.n_moves // sysd.nu
    comment = ", ".join([f"input-constrained optimal GPC (Kobayashi et al. 1999 as a dense QP), N = {g.N}, "
                         f"d = {g.d}, Nu = {Nu}"] + ogpc_comment_parts(g))
    dims = Dimensions(nx=sysd.nx, nu=sysd.nu, ny=sysd.ny, N=g.N, d=g.d, nmeas=sysd.nx if g.measures == "state"
                      else sysd.ny)
    settings = OGPCSettings(observer=g.observer is not None, integrator=g.Jtilde is not None)
    return _qp_ir("ogpc_qp", comment, dims, g.measures, sysd, qp_ir_data(c.qp, sysd.nu, sysd.ny, _hot(c), _method(c)),
                  ogpc_arrays(g, qp=True), ogpc_fields(settings, qp=True), settings, has_prev_field(settings))


@dataclass(frozen=True, kw_only=True)
class MPCSettings:
    """Linear MPC's parts (kind ``mpc``): the offset-free estimator and its steady-state target.

    Attributes
    ----------
    observer : bool
        Offset-free output feedback: the steady-state Kalman filter of the augmented state [x; d]
        and the target (x_s, u_s) every sample; state feedback without.
    disturbance : str or None
        The disturbance model (``input``, ``output``, ``none``).
    nd, nxa : int
        Disturbance states and augmented states nx + nd.
    target_qp : bool
        Whether input bounds can make the closed-form target infeasible (then the small target QP).
    tq_n, tq_max_iter : int
        Variables and iteration cap of the target QP (its rows are the input bounds).
    tq_box : bool
        Whether its variables are the steady inputs (no integrator; then its rows are box rows).
    tq_general, tq_zero_rows : bool, int
        Otherwise whether it has general rows (``tq_As``) and how many zero rows.
    has_x : bool
        Whether the QP has state bound rows (then ``NAME_set_x_bounds``).
    x_max_channels, x_min_channels : tuple of int
        The states with upper and lower bound rows.
    x_max_group, x_min_group : int
        Their row groups (:attr:`mpcgen.qp.dense.RowKind.group` of X_MAX and X_MIN).
    """

    observer: bool = False
    disturbance: str | None = None
    nd: int = 0
    nxa: int = 0
    target_qp: bool = False
    tq_n: int = 0
    tq_max_iter: int = 0
    tq_box: bool = True
    tq_general: bool = False
    tq_zero_rows: int = 0
    has_x: bool = False
    x_max_channels: tuple = ()
    x_min_channels: tuple = ()
    x_max_group: int = 5
    x_min_group: int = 6


def _packed_lower(M):
    return np.concatenate([M[i, :i + 1] for i in range(M.shape[0])])


def _mpc_estimator_parts(c, q, x_settings):
    """The arrays, workspace fields, int fields and size macros of the offset-free MPC's estimator and target."""
    from ..qp import QPWorkspace

    sysd, kf, tg, dm = c.sys, c.kalman, c.target, c.disturbance
    nx, nu, nd = sysd.nx, sysd.nu, dm.nd
    nxa = nx + nd
    arrays = [ConstArray(name="kf_Ca", values=kf.Ca, doc="Ca = [C Cd], the augmented output matrix (ny x nxa)"),
              ConstArray(name="kf_L", values=kf.L, doc="steady-state Kalman filter gain L = P Ca' (Ca P Ca' + Rv)^-1 "
                                                       "(nxa x ny), current-estimate form"),
              ConstArray(name="kf_Aa", values=kf.Aa, doc="Aa = [[A, Bd], [0, I]], the augmented state matrix"),
              ConstArray(name="kf_Ba", values=kf.Ba, doc="Ba = [B; 0], the augmented input matrix"),
              ConstArray(name="tg_Tr", values=tg.Tr, doc="closed-form target [x_s; u_s] = Tr r + Td d^ (Kobayashi et al. "
                                                         "1999 eq 18; the minimum-norm solution for non-square plants)")]
    if nd:
        arrays.append(ConstArray(name="tg_Td", values=tg.Td, doc="closed-form target: the gain on d^"))
    fields = [real_field("xa", nxa, f"the Kalman filter's prediction [x^; d^](t|t-1) ({nx} states, {nd} disturbances)",
                         "NXA")]
    ints = []
    settings = dict(observer=True, disturbance=dm.kind, nd=nd, nxa=nxa, **x_settings)
    if tg.bounded:
        tws = QPWorkspace(tg.Hs, tg.Su)
        k = tg.ntheta
        W = -tg.G.T @ tg.Qs                       # the product Python forms first in -G' Qs (r - y_d)
        if tg.box:
            arrays += [ConstArray(name="tg_W", values=W, doc="-G' Qs with G = C (I - A)^-1 B, the DC gain: the "
                                                             "bounded target's linear term is f = W (r - y_d)"),
                       ConstArray(name="tg_Sxu", values=tg.Sx_u, doc="x_s = Sxu u_s + Sxd d^ ((I - A)^-1 B)")]
            if nd:
                arrays += [ConstArray(name="tg_Gd", values=tg.Gd, doc="y_d = Gd d^ (C (I - A)^-1 Bd + Cd)"),
                           ConstArray(name="tg_Sxd", values=tg.Sx_d, doc="x_s = Sxu u_s + Sxd d^ ((I - A)^-1 Bd)")]
        else:
            arrays += [ConstArray(name="tg_W", values=W, doc="-G' Qs with G = C Sxu: the bounded target's linear "
                                                             "term is f = W (r - y_d)"),
                       ConstArray(name="tg_Sxu", values=tg.Sx_u, doc="x_s = Sxu theta + Sxd d^ ([Sxu; Su]: the "
                                                                     "null space of [A - I, B])"),
                       ConstArray(name="tg_Su", values=tg.Su, doc="u_s = Su theta + Sud d^, the rows of the target QP")]
            if nd:
                arrays += [ConstArray(name="tg_Gd", values=tg.Gd, doc="y_d = Gd d^ (C Sxd + Cd)"),
                           ConstArray(name="tg_Sxd", values=tg.Sx_d, doc="x_s = Sxu theta + Sxd d^ ([Sxd; Sud]: a "
                                                                         "steady state with the disturbance)"),
                           ConstArray(name="tg_Sud", values=tg.Su_d, doc="u_s = Su theta + Sud d^")]
            general = [i for i in range(tws.m) if tws.kind[i] == 0]
            ref = np.array([tws.box_col[i] if tws.kind[i] == 1 else (general.index(i) if tws.kind[i] == 0 else 0)
                            for i in range(tws.m)], dtype=int)
            if general:
                arrays.append(ConstArray(name="tq_As", values=tws.As[general],
                                         doc="target QP: its general rows (of Su) divided by their norms"))
        arrays += [ConstArray(name="tq_J0", values=_packed_lower(tws.J0),
                              doc="target QP: L^-1 with Hs = L L' (packed lower rows), Hs = G' Qs G + eps I"),
                   ConstArray(name="tq_H", values=_packed_lower(tws.H), doc="target QP: Hs (packed lower rows)"),
                   ConstArray(name="tq_kind", values=tws.kind, ctype="unsigned char",
                              doc="target QP: row kinds (box rows u_min <= u_s <= u_max)" if tg.box else
                              "target QP: row kinds of u_min - Sud d^ <= Su theta <= u_max - Sud d^")]
        if tg.box:
            arrays += [ConstArray(name="tq_ref", values=tws.box_col, ctype="int",
                                  doc="target QP: the column of each box row"),
                       ConstArray(name="tq_sign", values=tws.box_sign, doc="target QP: the sign of each box row")]
        else:
            arrays += [ConstArray(name="tq_ref", values=ref, ctype="int",
                                  doc="target QP: box row: its column; general row: its row in tq_As"),
                       ConstArray(name="tq_sign", values=np.where(tws.kind == 1, tws.box_sign, 1.0),
                                  doc="target QP: the sign of each box row")]
        arrays.append(ConstArray(name="tq_norm", values=tws.row_norm, doc="target QP: the norm of each row"))
        rwork, iwork = solver_work_sizes(k, nu)
        fields += [real_field("tq_real_work", rwork, "the target QP solver's work arrays (src/mpcgen_qp.h)"),
                   real_field("tq_x0", k, "the target QP's unconstrained minimiser", "NU" if tg.box else None),
                   real_field("tq_x", k, "the target QP's solution", "NU" if tg.box else None)]
        ints += [int_field("tq_int_work", "the target QP solver's active set and state", iwork),
                 int_field("tq_status", "MPCGEN_QP_* status of the last target QP (-1: the closed form held)")]
        settings.update(target_qp=True, tq_n=k, tq_max_iter=tws.max_iter_default, tq_box=tg.box,
                        tq_general=bool(not tg.box and general), tq_zero_rows=int(np.sum(tws.kind == 2)))
    ints.append(int_field("target_clipped", "1 if the last target came from the target QP (input bounds)"))
    sizes = (SizeMacro(name="ND", value=nd, doc=f"disturbance states ({dm.kind} disturbance model)", json="nd"),
             SizeMacro(name="NXA", value=nxa, doc="augmented states of the Kalman filter: NX + ND", json="nxa"))
    return arrays, fields, ints, sizes, MPCSettings(**settings)


def _x_bound_parts(q, nx):
    """The state bound rows (groups 5 and 6): the setter's arrays and which states they bound."""
    hi = sorted({int(ch) for g, ch in zip(q.group, q.channel) if g == RowKind.X_MAX.group})
    lo = sorted({int(ch) for g, ch in zip(q.group, q.channel) if g == RowKind.X_MIN.group})
    if not hi and not lo:
        return [], {}
    arrays = [ConstArray(name="has_x_max", values=[1 if j in hi else 0 for j in range(nx)], ctype="unsigned char",
                         doc="1 for the states with upper bound rows"),
              ConstArray(name="has_x_min", values=[1 if j in lo else 0 for j in range(nx)], ctype="unsigned char",
                         doc="1 for the states with lower bound rows")]
    return arrays, dict(has_x=True, x_max_channels=tuple(hi), x_min_channels=tuple(lo),
                        x_max_group=RowKind.X_MAX.group, x_min_group=RowKind.X_MIN.group)


def mpc_ir(c):
    """IR of linear MPC (:class:`~mpcgen.control.mpc.MPC`): state feedback, or offset-free output feedback with
    the steady-state Kalman filter of the augmented model and the steady-state target every sample."""
    sysd = c.sys
    if c.nt == 0:
        raise CodegenError("code generation needs at least one tracked output (track = [] has no set point, and C "
                           "has no empty r array)")
    q = qp_ir_data(c.qp, sysd.nu, sysd.ny, _hot(c), _method(c))
    cons = c.constraints
    parts = [f"linear MPC (dense QP, DARE terminal weight), N = {c.N}, "
             + (f"blocks = {c.blocks}" if c.blocks is not None else f"Nu = {c.Nu}")]
    if cons.has_output or cons.has_state:
        what = " and ".join(w for w, yes in (("output", cons.has_output), ("state", cons.has_state)) if yes)
        win = "" if cons.window is None else f" over steps {cons.window[0]}..{cons.window[1]}"
        parts.append(f"{'soft' if cons.soft else 'hard'} {what} bounds{win}")
    x_arrays, x_settings = _x_bound_parts(q, sysd.nx)
    if c.estimator is None:
        dims = Dimensions(nx=sysd.nx, nu=sysd.nu, ny=sysd.ny, N=c.N, nmeas=sysd.nx, nt=c.nt)
        return _qp_ir("mpc", ", ".join(parts + ["state feedback"]), dims, "state", sysd, q, x_arrays,
                      settings=MPCSettings(**x_settings), tracked=c.tracked)
    seg = q.segments
    if not (seg["d"].offset == seg["x"].size and seg["us"].offset == seg["xs"].offset + seg["xs"].size):
        raise CodegenError("internal: the MPC template writes [x^; d^] and [x_s; u_s] as contiguous parts of p")
    arrays, fields, ints, sizes, settings = _mpc_estimator_parts(c, q, x_settings)
    arrays = x_arrays + arrays
    parts.append(f"offset-free: steady-state Kalman filter, {c.disturbance.kind} disturbance model, steady-state "
                 f"target{' (a QP under the input bounds)' if settings.target_qp else ''}")
    dims = Dimensions(nx=sysd.nx, nu=sysd.nu, ny=sysd.ny, N=c.N, nmeas=sysd.ny, nt=c.nt)
    return _qp_ir("mpc", ", ".join(parts), dims, "output", sysd, q, arrays, fields, settings, ints, sizes=sizes,
                  tracked=c.tracked)


def clarke_qp_ir(c):
    """IR of Clarke's GPC with input bounds (:class:`~mpcgen.control.constrained_clarke.ConstrainedClarkeGPC`)."""
    cl = c.c
    if c.sys is None:
        raise CodegenError("the constrained Clarke GPC needs its design model (build it with ClarkeGPC.from_lti)")
    lay = c.qp.layout
    nu, ny = cl.nu, cl.ny
    nF, nG = lay.segment("yhist").size // ny, lay.segment("vhist").size // nu
    dims = Dimensions(nx=c.sys.nx, nu=nu, ny=ny, N=cl.N2, nmeas=ny)
    fields = [real_field("yhist", max(nF, 1) * ny, "y(t), y(t-1), ..." + (f" ({nF} per output)" if ny > 1 else "")),
              real_field("vhist", max(nG, 1) * nu, "du(t-1), du(t-2), ..." + (f" ({nG} per input)" if nu > 1 else ""))]
    lam = f"{cl.lam:g}" if cl.siso else ", ".join(f"{v:g}" for v in cl.lams)
    what = "" if cl.siso else (f"{ny} outputs and {nu} inputs (matrix-polynomial CARIMA), delta = "
                               f"{', '.join(f'{v:g}' for v in cl.deltas)}, ")
    return _qp_ir("clarke_qp", f"Clarke's GPC with input bounds (dense QP on the moves), {what}"
                  f"N1 = {cl.N1}, N2 = {cl.N2}, Nu = {cl.Nu}, lambda = {lam}", dims, "output", c.sys,
                  qp_ir_data(c.qp, nu, ny, _hot(c), _method(c)), fields=fields,
                  settings=ClarkeQPSettings(N1=cl.N1, n_yhist=nF, n_vhist=nG))
