"""The intermediate representation between a designed controller and its C templates.

Every controller's ``to_ir()`` returns a :class:`ControllerIR`, keyword-only
dataclasses with no reference to the Python objects:

* :class:`Dimensions` (nx, nu, ny, N, d and the measurement length);
* :class:`ConstArray`, the named constant arrays (name, values, doc, C type,
  whether they may hold inf) that ``src/NAME_data.c`` defines;
* :class:`QPData` for the QP controllers (the solver's data, the parametric
  solution, the bounds as compressed rows, the parameter layout);
* :class:`WorkspaceField`, the one list of fields of ``NAME_workspace``: the
  header's struct and its byte size (:func:`workspace_bytes`) both come from it;
* :class:`Status` (the status enum) and :class:`SizeMacro` (the kind's public
  dimension macros beyond the common ones);
* a small settings dataclass per kind (:class:`OGPCSettings`,
  :class:`ClarkeQPSettings`; the polynomial kinds' in
  :mod:`mpcgen.codegen.ir_polynomial`);
* :class:`ModelContext`, the design model's names, matrices (for the demo),
  operating point and sampling time.

The builders here serve the closed-form state-space laws (the optimal GPC
with or without its 2-DOF integrator and Kalman predictor, static state
feedback); :mod:`mpcgen.codegen.ir_qp` serves the QP controllers (the
input-constrained optimal GPC, linear MPC, Clarke's GPC with input bounds) and
:mod:`mpcgen.codegen.ir_polynomial` the polynomial laws (Clarke's GPC in closed
form, the strongly stable and self-tuning GPC).  They read the controllers'
public attributes only and import nothing from :mod:`mpcgen.control`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CodegenError

__all__ = ["ControllerIR", "Dimensions", "ConstArray", "WorkspaceField", "Status", "SizeMacro", "ModelContext",
           "ParamSegment", "SparseRows", "QPData", "OGPCSettings", "ClarkeQPSettings", "C_TYPES", "model_context",
           "workspace_bytes", "ogpc_ir", "state_feedback_ir", "common_statuses", "QP_STATUSES", "NUMERIC_STATUS", "ogpc_arrays",
           "ogpc_comment_parts", "ogpc_fields", "has_prev_field", "real_field", "int_field", "status_field",
           "sized_fields"]

#: The C types of constant arrays and workspace fields (``real`` is ``NAME_real``, ``status`` is ``NAME_status``).
C_TYPES = ("real", "int", "unsigned char", "status")


# ---------------------------------------------------------------------------- the pieces

@dataclass(frozen=True, kw_only=True)
class Dimensions:
    """The sizes every controller has.

    Attributes
    ----------
    nx, nu, ny : int
        States of the design model, inputs, outputs.
    N : int
        ``step`` reads r(t) ... r(t+N).
    d : int
        The law reads R(t+d) = [r(t+d) ... r(t+N)] (the delay of the optimal GPC; 0 otherwise).
    nmeas : int
        Length of the measurement (nx for a state, ny for an output).
    nt : int or None
        Tracked outputs: set points per step (:mod:`mpcgen.control.tracking`); ny when None.
    """

    nx: int
    nu: int
    ny: int
    N: int
    d: int = 0
    nmeas: int
    nt: int | None = None

    @property
    def ntracked(self):
        """Set points per step: the tracked outputs (every output unless told)."""
        return self.ny if self.nt is None else self.nt

    @property
    def nr(self):
        """Set points per call: r(t) ... r(t+N)."""
        return (self.N + 1) * self.ntracked

    @property
    def nrr(self):
        """Length of R(t+d)."""
        return (self.N - self.d + 1) * self.ntracked

    @property
    def roff(self):
        """Offset of R(t+d) in r."""
        return self.d * self.ntracked


@dataclass(frozen=True, kw_only=True, eq=False)
class ConstArray:
    """A named ``static const`` array of ``src/NAME_data.c`` (``NAME_<name>``).

    Attributes
    ----------
    name : str
    values : ndarray
        Kept 2-D (rows x cols, row major in C; a vector is one row).
    doc : str
        Its comment in the C.
    ctype : {"real", "int", "unsigned char"}
    may_hold_inf : bool
        Written with ``INFINITY`` for +-inf (bounds).
    """

    name: str
    values: np.ndarray
    doc: str
    ctype: str = "real"
    may_hold_inf: bool = False

    def __post_init__(self):
        if self.ctype not in C_TYPES[:3]:
            raise CodegenError(f"internal: array {self.name} has C type {self.ctype!r}")
        object.__setattr__(self, "values", np.atleast_2d(np.asarray(self.values, dtype=float)))

    @property
    def size(self):
        """Number of entries in C (an empty array keeps one, a C array cannot be empty)."""
        return max(1, self.values.size)


@dataclass(frozen=True, kw_only=True)
class WorkspaceField:
    """One field of ``NAME_workspace``.

    Attributes
    ----------
    name : str
    ctype : {"real", "int", "status"}
    count : int or None
        Array length; None for a scalar.
    doc : str
    count_macro : str or None
        The dimension macro (without ``NAME_``) that equals ``count``, written in the header instead of the number.
    """

    name: str
    ctype: str
    count: int | None = None
    doc: str
    count_macro: str | None = None

    def __post_init__(self):
        if self.ctype not in ("real", "int", "status"):
            raise CodegenError(f"internal: workspace field {self.name} has C type {self.ctype!r}")
        if self.count is not None and self.count < 1:
            raise CodegenError(f"internal: workspace field {self.name} has {self.count} entries")


@dataclass(frozen=True, kw_only=True)
class Status:
    """One value of ``NAME_status`` (``NAME_<name> = value``)."""

    name: str
    value: int
    doc: str


@dataclass(frozen=True, kw_only=True)
class SizeMacro:
    """A public dimension macro ``NAME_<name>`` beyond the common ones (and its key in ``NAME.json``)."""

    name: str
    value: int
    doc: str
    json: str | None = None


@dataclass(frozen=True, kw_only=True, eq=False)
class ModelContext:
    """What the generated folder says about the design model.

    Attributes
    ----------
    state_names, input_names, output_names : tuple of str
    A, B, C : ndarray
        The discrete design model (the demo's plant).
    x_op, u_op, y_op : tuple of float
        The operating point the controller works around (it takes and returns deviations from it).
    Ts : float or None
        Sampling time, in ``time_unit``.
    state_units, input_units, output_units : tuple of str
        The channels' units ("" when not given).
    time_unit : str
        The unit of time of the model (``Ts`` is in it).
    """

    state_names: tuple
    input_names: tuple
    output_names: tuple
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    x_op: tuple
    u_op: tuple
    y_op: tuple
    Ts: float | None
    state_units: tuple = ()
    input_units: tuple = ()
    output_units: tuple = ()
    time_unit: str = "s"


@dataclass(frozen=True, kw_only=True)
class ParamSegment:
    """A segment of the QP parameter p (:class:`mpcgen.qp.dense.Segment`) and where it sits."""

    name: str
    offset: int
    size: int


@dataclass(frozen=True, kw_only=True, eq=False)
class SparseRows:
    """A matrix as compressed rows: row i holds ``val[ptr[i]:ptr[i+1]]`` in the columns ``col[...]``."""

    ptr: np.ndarray
    col: np.ndarray
    val: np.ndarray

    @classmethod
    def from_dense(cls, M):
        """The nonzeros of ``M`` row by row, in column order."""
        ptr, col, val = [0], [], []
        for row in np.atleast_2d(M):
            nz = np.flatnonzero(row)
            col.extend(int(j) for j in nz)
            val.extend(float(row[j]) for j in nz)
            ptr.append(len(col))
        return cls(ptr=np.array(ptr, dtype=int), col=np.array(col, dtype=int), val=np.array(val, dtype=float))

    @property
    def nnz(self):
        """Number of nonzeros."""
        return int(self.ptr[-1]) if self.ptr.size else 0


@dataclass(frozen=True, kw_only=True, eq=False)
class QPData:
    """The data of a QP controller (:func:`mpcgen.codegen.qp_data.qp_solver_data`).

    ``min ½zᵀHz + (F p + f0)ᵀz  s.t.  L p + l0 <= Ac z <= U p + u0`` with the
    solver's own numbers (those of the Python reference's
    :class:`~mpcgen.qp.QPWorkspace`).

    Attributes
    ----------
    n, m, ng, max_iter : int
        Variables, rows, general rows (more than one nonzero), the iteration cap ``10 (n + m) + 50``.
    nz, np, nc : int
        Decision variables, parameters, constraint rows of the QP (``nz = n``, ``nc = m``).
    J0, H : ndarray
        ``L^-1`` (``H = L Lᵀ``) and ``H``, packed lower rows.
    As : ndarray
        The general rows divided by their norms (ng x n).
    norm, sign : ndarray
        Each row's norm; a box row's sign.
    kind, ref : ndarray of int
        Row kind (0 general, 1 box, 2 zero); a box row's column or a general row's row of ``As``.
    K, k0 : ndarray
        ``H⁻¹F`` and ``H⁻¹f0``: the unconstrained minimiser is ``-(K p + k0)``.
    L, U : SparseRows
        The parametric parts of the bounds.
    shifts : SparseRows
        The distinct nonzero rows of L and U (each computed once per sample).
    lo_shift, hi_shift : ndarray of int
        Each row's row of ``shifts`` in its lower and upper bound, -1 for none (a constant bound).
    l0, u0 : ndarray
        The constant parts (+-inf for one-sided rows).
    group, channel : ndarray of int
        Each row's setter group (:attr:`mpcgen.qp.dense.RowKind.group`) and channel.
    du0_row : ndarray of int
        The first move's rate row of each input (-1 without rate bounds).
    rate_row, amp_row : ndarray of int
        The (rate, amplitude) row pairs of the first move (the amplitude wins on a conflict).
    u_min, u_max : ndarray
        The amplitude bounds of the applied input (+-inf without).
    has_u, has_du, has_y : bool
        Which bounds the problem has (which setters exist).
    cond_H : float
    layout : tuple of ParamSegment
    hot_start : bool
        Whether every QP starts from the previous sample's active set and factors (``[solver] start =
        "hot"``, the default) or cold (``"cold"``: what a certified iteration bound is for).
    method : {"dual", "box"}
        The QP method of the C (``[solver] method``): the dual active-set method (mpcgen_qp.c, the data
        above) or the bound-row method (mpcgen_box.c, the data of ``box``; ``max_iter`` is then its cap
        ``10 (n + m) + 50 + pdas_max``).
    box : mpcgen.qp.box.BoxQPWorkspace or None
        The bound-row method's workspace (its constants are emitted), with ``method = "box"``.
    soft : bool
        Whether output or state bounds are softened (slack variables, exact penalty).
    """

    n: int
    m: int
    ng: int
    max_iter: int
    nz: int
    np: int
    nc: int
    J0: np.ndarray
    H: np.ndarray
    As: np.ndarray
    norm: np.ndarray
    sign: np.ndarray
    kind: np.ndarray
    ref: np.ndarray
    K: np.ndarray
    k0: np.ndarray
    L: SparseRows
    U: SparseRows
    shifts: SparseRows
    lo_shift: np.ndarray
    hi_shift: np.ndarray
    l0: np.ndarray
    u0: np.ndarray
    group: np.ndarray
    channel: np.ndarray
    du0_row: np.ndarray
    rate_row: np.ndarray
    amp_row: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray
    has_u: bool
    has_du: bool
    has_y: bool
    cond_H: float
    layout: tuple
    hot_start: bool = True
    method: str = "dual"
    soft: bool = False
    box: object = None

    @property
    def zero_rows(self):
        """Number of zero rows of Ac (kind 2)."""
        return int(np.sum(np.asarray(self.kind) == 2))

    @property
    def segments(self):
        """The parameter segments by name."""
        return {s.name: s for s in self.layout}

    @property
    def y_max_channels(self):
        """The outputs with soft upper bound rows."""
        return sorted({int(c) for g, c in zip(self.group, self.channel) if g == 2})

    @property
    def y_min_channels(self):
        """The outputs with soft lower bound rows."""
        return sorted({int(c) for g, c in zip(self.group, self.channel) if g == 3})


@dataclass(frozen=True, kw_only=True)
class OGPCSettings:
    """The optimal GPC's parts (kinds ``ogpc`` and ``ogpc_qp``): Kalman predictor, 2-DOF integrator."""

    observer: bool
    integrator: bool


@dataclass(frozen=True, kw_only=True)
class ClarkeQPSettings:
    """Clarke's GPC with input bounds (kind ``clarke_qp``): r(t+N1) starts the set points of p; the histories."""

    N1: int
    n_yhist: int
    n_vhist: int


@dataclass(frozen=True, kw_only=True, eq=False)
class ControllerIR:
    """Everything the templates need, with no reference to the Python objects.

    Attributes
    ----------
    kind : str
        The template ``templates/<kind>.c.j2``: ``ogpc``, ``state_feedback``, the QP kinds
        ``ogpc_qp``, ``mpc``, ``clarke_qp``, or the polynomial kinds ``clarke``, ``strong``,
        ``stc`` (:mod:`mpcgen.codegen.ir_polynomial`).
    comment : str
        One line for comments and the README.
    dims : Dimensions
    measures : str
        ``"state"`` or ``"output"``.
    model : ModelContext
    arrays : tuple of ConstArray
        Every constant array (the QP's included).
    workspace : tuple of WorkspaceField
        The fields of ``NAME_workspace`` in order.
    statuses : tuple of Status
    sizes : tuple of SizeMacro
        The kind's public dimension macros beyond NX, NU, NY, N, NR, NMEAS.
    qp : QPData or None
    settings : dataclass or None
        The kind's settings (:class:`OGPCSettings`, :class:`ClarkeQPSettings`, ...).
    uses_sqrt : bool
        Whether the controller's own code calls sqrt (the QP solver does, in its own source).
    tracked : tuple of int or None
        The tracked outputs (the set points' channels) when fewer than every output; None: every output.
    """

    kind: str
    comment: str
    dims: Dimensions
    measures: str
    model: ModelContext
    arrays: tuple
    workspace: tuple
    statuses: tuple
    sizes: tuple = ()
    qp: QPData | None = None
    settings: object = None
    uses_sqrt: bool = False
    tracked: tuple | None = None

    def __post_init__(self):
        names = [a.name for a in self.arrays]
        if len(set(names)) != len(names):
            raise CodegenError(f"internal: duplicate constant arrays in {names}")
        fields = [f.name for f in self.workspace]
        if len(set(fields)) != len(fields):
            raise CodegenError(f"internal: duplicate workspace fields in {fields}")

    @property
    def json_sizes(self):
        """The sizes recorded in ``NAME.json`` (what :class:`mpcgen.compiled.CController` reads)."""
        d = self.dims
        out = {"nx": d.nx, "nu": d.nu, "ny": d.ny, "N": d.N, "nr": d.nr, "nmeas": d.nmeas}
        if d.ntracked != d.ny:
            out["nt"] = d.ntracked
        out.update({s.json: s.value for s in self.sizes if s.json})
        return out


# ---------------------------------------------------------------------------- shared builders

def common_statuses(glitch=True):
    """OK and ERR_INPUT, the statuses of every controller (``glitch``: it applies the glitch rule, a value
    beyond ``NAME_INPUT_LIMIT`` is rejected too; every kind but the self-tuning GPC)."""
    beyond = " or beyond NAME_INPUT_LIMIT (a glitch)" if glitch else ""
    return (Status(name="OK", value=0, doc="the input was computed"),
            Status(name="ERR_INPUT", value=1, doc=f"NaN or Inf in the measurement or set points{beyond}: the last "
                                                  "valid input is returned, the state is not updated"))


#: The statuses a QP controller adds (the values are those of the README's table).
QP_STATUSES = (
    Status(name="ERR_QP_MAX_ITER", value=2, doc="iteration cap reached: the unconstrained minimiser, clamped"),
    Status(name="ERR_QP_INFEASIBLE", value=3, doc="the bounds admit no solution: the unconstrained minimiser, clamped"),
    Status(name="ERR_BOUNDS", value=4, doc="a bound setter got NaN, lo > hi or a bound the problem has no rows "
                                           "for; nothing was changed"),
    Status(name="ERR_NUMERIC", value=5, doc="the QP's answer is unusable (its fallback), or the numbers overflowed: "
                                            "everything reset, u = 0 clamped"),
)

#: The status of an overflow in a closed-form law (the value and name of the QP controllers' one).
NUMERIC_STATUS = Status(name="ERR_NUMERIC", value=5, doc="the numbers overflowed (a non-finite input or state): "
                                                         "everything is reset, u = 0 (the operating input)")


def workspace_bytes(ir, real):
    """sizeof(NAME_workspace) on the usual 32- and 64-bit ABIs: the fields of :attr:`ControllerIR.workspace`
    in order, each aligned to its size (the real type, or 4 for ``int`` and the status enum), with the tail padding."""
    real_size = 8 if real == "double" else 4
    off, align = 0, 1
    for f in ir.workspace:
        size = real_size if f.ctype == "real" else 4
        off = -(-off // size) * size + size * (1 if f.count is None else f.count)
        align = max(align, size)
    return -(-off // align) * align


def model_context(sys, nu=1, ny=1):
    """The :class:`ModelContext` of a design model (``sys.op`` is its operating point, when it has one).

    Without a design model (a polynomial law) the names are ``y`` and ``u``, the
    operating point is zero and the plant empty.
    """
    if sys is None:
        return ModelContext(state_names=(), input_names=("u",) * nu, output_names=("y",) * ny, A=np.zeros((0, 0)),
                            B=np.zeros((0, nu)), C=np.zeros((ny, 0)), x_op=(), u_op=(0.0,) * nu, y_op=(0.0,) * ny,
                            Ts=None)
    op = getattr(sys, "op", None)

    def point(attr, n):
        v = [] if op is None else np.asarray(getattr(op, attr), dtype=float).reshape(-1)
        return tuple(float(x) for x in v) if len(v) == n else (0.0,) * n

    def units(attr, n):
        v = tuple(str(s) for s in (getattr(sys, attr, None) or ()))
        return v if len(v) == n else ("",) * n

    return ModelContext(state_names=tuple(sys.state_names), input_names=tuple(sys.input_names),
                        output_names=tuple(sys.output_names), A=np.atleast_2d(sys.A), B=np.atleast_2d(sys.B),
                        C=np.atleast_2d(sys.C), x_op=point("x", sys.nx), u_op=point("u", sys.nu),
                        y_op=point("y", sys.ny), Ts=float(sys.Ts) if getattr(sys, "Ts", None) else None,
                        state_units=units("state_units", sys.nx), input_units=units("input_units", sys.nu),
                        output_units=units("output_units", sys.ny), time_unit=str(getattr(sys, "time_unit", "s")))


def real_field(name, count, doc, macro=None):
    """A real field of the workspace (``macro``: the dimension macro of ``count``, filled by :func:`sized_fields`)."""
    return WorkspaceField(name=name, ctype="real", count=count, doc=doc, count_macro=macro)


def int_field(name, doc, count=None):
    """An int field of the workspace."""
    return WorkspaceField(name=name, ctype="int", count=count, doc=doc)


def status_field():
    """The status of the last step (every controller's last field)."""
    return WorkspaceField(name="status", ctype="status", doc="status of the last step")


#: The documentation of the optimal GPC's arrays.
_OGPC_DOCS = {
    "Phi": "feed-forward gain on the set points (Kobayashi et al. 1999 eqs 20-23 for the GPC)",
    "F": "state feedback gain, Kobayashi et al. 1999 eq 24",
    "C": "output matrix of the design model",
    "A": "state matrix of the design model (Kalman predictor)",
    "B": "input matrix of the design model (Kalman predictor)",
    "K": "Kalman predictor gain, Kobayashi et al. 1999 eq 37",
    "Et": "E~ = C (I - A + B F)^-1, Kobayashi et al. 1999 eq 31",
    "Jt": "integral gain J~ = (1 - xi)(E~ B)^-1, Kobayashi et al. 1999 eq 44",
    "EBPhi": "E~ B Phi, for h(t) of Kobayashi et al. 1999 eq 35",
    "EtB": "E~ B, the feedback of what the constraints changed into the integrator",
}


def ogpc_arrays(g, qp=False):
    """The constant arrays of the optimal GPC (the law, the Kalman predictor, the integrator)."""
    sysd = g.sys
    values = {"Phi": g.Phi, "F": g.F, "C": sysd.C}
    if g.observer is not None:
        values.update({"A": sysd.A, "B": sysd.B, "K": g.observer.K})
    if g.Jtilde is not None:
        values.update({"Et": g.Etilde, "Jt": g.Jtilde, "EBPhi": g.Etilde @ sysd.B @ g.Phi})
        if qp:
            values["EtB"] = g.Etilde @ sysd.B
            if g.observer is None:      # the state prediction error w(t) = x(t) - A x(t-1) - B u(t-1) of the QP
                values.update({"A": sysd.A, "B": sysd.B})
    return [ConstArray(name=k, values=v, doc=_OGPC_DOCS[k]) for k, v in values.items()]


def ogpc_comment_parts(g):
    """The integrator and observer parts of the optimal GPC's one-line comment."""
    parts = []
    if g.Jtilde is not None:
        parts.append(f"2-DOF integrator xi = {g.xi:g}")
    parts.append("Kalman predictor" if g.observer is not None else "state feedback")
    return parts


def ogpc_fields(settings, qp=False):
    """The state of the optimal GPC's Kalman predictor and 2-DOF integrator (reals)."""
    out = []
    if settings.observer:
        out.append(real_field("xhat", None, "state estimate x^(t+1) of the Kalman predictor", "NX"))
    if settings.integrator:
        if qp:
            out.append(real_field("corr", None, "E~ B (u - u_lin): what the constraints changed, into sigma", "NY"))
        out += [real_field("sigma", None, "integrator state of the 2-DOF integrator", "NY"),
                real_field("x_prev", None, "x(t-1) used by the integrator", "NX"),
                real_field("y_prev", None, "y(t-1)", "NY"),
                real_field("r_prev", None, "r(t-1)", "NY"),
                real_field("h_prev", None, "h(t-1) (Kobayashi et al. 1999, eq 35)", "NY")]
    return out


def has_prev_field(settings):
    """The integrator's flag of a stored sample (none without the integrator)."""
    return [int_field("has_prev", "whether x_prev ... h_prev hold a sample")] if settings.integrator else []


def sized_fields(fields, dims):
    """Fill the counts of the fields sized by a dimension macro."""
    values = {"NX": dims.nx, "NU": dims.nu, "NY": dims.ny, "NT": dims.ntracked, "NR": dims.nr, "NMEAS": dims.nmeas}
    return tuple(f if f.count is not None or f.count_macro is None else WorkspaceField(name=f.name, ctype=f.ctype, count=values[f.count_macro],
                                                              doc=f.doc, count_macro=f.count_macro)
                 for f in fields)


# ---------------------------------------------------------------------------- closed-form laws

def ogpc_ir(g):
    """IR of the closed-form optimal GPC (:class:`~mpcgen.control.ogpc.OptimalGPC`)."""
    sysd = g.sys
    dims = Dimensions(nx=sysd.nx, nu=sysd.nu, ny=sysd.ny, N=g.N, d=g.d, nmeas=sysd.nx if g.measures == "state"
                      else sysd.ny)
    comment = ", ".join([f"optimal GPC (Kobayashi et al. 1999), N = {g.N}, d = {g.d}"] + ogpc_comment_parts(g))
    settings = OGPCSettings(observer=g.observer is not None, integrator=g.Jtilde is not None)
    fields = (ogpc_fields(settings) + [real_field("u_last", None, "last valid input", "NU")] + has_prev_field(settings)
              + [status_field()])
    return ControllerIR(kind="ogpc", comment=comment, dims=dims, measures=g.measures, model=model_context(sysd),
                        arrays=tuple(ogpc_arrays(g)), workspace=sized_fields(fields, dims), statuses=common_statuses() + (NUMERIC_STATUS,),
                        settings=settings)


def state_feedback_ir(c):
    """IR of static state feedback u = Kr r(t) - K x (:class:`~mpcgen.control.static.StaticFeedback`)."""
    if c.measures != "state":
        raise CodegenError("code generation supports static state feedback only")
    if c.sys is None:
        raise CodegenError("static feedback needs its design model for code generation (StaticFeedback(..., sys=))")
    sysd = c.sys
    if c.nt == 0:
        raise CodegenError("code generation needs at least one tracked output (track = [] has no set point, and C "
                           "has no empty r array)")
    dims = Dimensions(nx=sysd.nx, nu=sysd.nu, ny=sysd.ny, N=0, nmeas=sysd.nx, nt=c.nt)
    Kr = np.zeros((sysd.nu, c.nt)) if c.Kr is None else c.Kr
    what = " (none: zero)" if c.Kr is None else ("" if c.tracked is None else
                                                   f" (the tracked outputs {', '.join(c.tracked_names)})")
    arrays = (ConstArray(name="Kr", values=Kr, doc="set-point gain Kr on r(t)" + what),
              ConstArray(name="K", values=c.K, doc="state feedback gain K"))
    fields = [real_field("u_last", None, "last valid input", "NU"), status_field()]
    return ControllerIR(kind="state_feedback", comment="static state feedback u = Kr r(t) - K x", dims=dims,
                        measures="state", model=model_context(sysd), arrays=arrays, workspace=sized_fields(fields, dims),
                        statuses=common_statuses() + (NUMERIC_STATUS,), tracked=c.tracked)
