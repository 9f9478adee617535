"""The IR of the polynomial (RST) controllers: Clarke's GPC, the strongly stable GPC, the self-tuning GPC.

These controllers act on past outputs, past inputs (or moves) and set points
through polynomials in z^-1 rather than on a state, so their IR holds the
coefficients of the law ``R(z^-1) v(t) = T(z^-1) w(t) - S(z^-1) y(t)`` and the
lengths of the histories the C keeps:

* ``clarke`` (:class:`~mpcgen.control.clarke.ClarkeGPC`, Kobayashi et al. 1999 eqs 38-41; MIMO: one law
  per input on every output's and input's history, Camacho and Bordons section 6.1):
  with Δ, v = Δu and the law is written as Clarke's receding-horizon move
  ``Δu(t) = (C ρ(t) - S y(t) - (R_0 - 1) Δu(t-1)) / R_0(0)``, u(t) = u(t-1) + Δu(t),
  with ρ(t) = Σ_j k_j r(t+j) (j = N1..N2), R_0 = C + z^-1 Σ k_j Γ_j and
  S = Σ k_j F_j; this is the Python's ``R u = C ρ - S y`` with R = Δ R_0.
  Without Δ (Yanou et al., eqs 31-37) v = u and w = r(t+1).
* ``strong`` (:class:`~mpcgen.control.strong_stability.StronglyStableGPC`):
  the extended law of Yanou et al., eq 52, R_e u = T_e w - S_e y with w = r(t),
  all constant.
* ``stc`` (:class:`~mpcgen.control.strong_stability.SelfTuningGPC`): RLS
  (Yanou et al., eqs 55-59) and, every sample, the design of eq 52 from the
  estimate (Diophantine recursion without Δ, G, ``(GᵀG + λI)⁻¹Gᵀ``, eqs
  31-37, T_cl of eq 39, U of eq 51); the IR holds Γ(0), θ̂(0), the law of the
  nominal model and every fixed length of the on-line design.

The C keeps every polynomial at its largest length (the Python trims trailing
zeros; a zero coefficient adds nothing to a sum).  The kind's settings are a
:class:`PolyLaw` (the lengths of the law and of the histories) inside
:class:`ClarkeSettings`, :class:`StrongSettings` or :class:`STCSettings`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CodegenError
from .ir import (ConstArray, ControllerIR, Dimensions, SizeMacro, Status, WorkspaceField, common_statuses,
                 model_context)

__all__ = ["POLY_KINDS", "PolyLaw", "ClarkeSettings", "StrongSettings", "STCSizes", "STCSettings", "clarke_ir",
           "strong_ir", "stc_ir", "stc_sizes"]

#: The IR kinds built here.
POLY_KINDS = ("clarke", "strong", "stc")

#: numpy's pairwise summation is ported for at most this many terms (its unrolled block).
_PAIRWISE_MAX = 128


@dataclass(frozen=True, kw_only=True)
class PolyLaw:
    """The lengths of a law R v = T w - S y and of the histories the C keeps.

    Attributes
    ----------
    nR, nS, nT : int
        Coefficients of R (on v(t), v(t-1), ...), S (on y) and T (on w).
    n_yhist, n_vhist, n_whist : int
        y(t), y(t-1), ...; v(t-1), v(t-2), ...; w(t), w(t-1), ...
    """

    nR: int
    nS: int
    nT: int
    n_yhist: int
    n_vhist: int
    n_whist: int


@dataclass(frozen=True, kw_only=True)
class ClarkeSettings:
    """Clarke's GPC in closed form (kind ``clarke``): with Δ the law acts on the moves and rho(t) = k R."""

    law: PolyLaw
    N1: int
    N2: int
    integrate: bool


@dataclass(frozen=True, kw_only=True)
class StrongSettings:
    """The strongly stable GPC (kind ``strong``): the constant extended law of Yanou et al. eq 52."""

    law: PolyLaw


@dataclass(frozen=True, kw_only=True)
class STCSizes:
    """Every fixed length of the self-tuning design (:func:`stc_sizes`)."""

    NA: int
    NB: int
    NF: int
    NFW: int
    NG: int
    NR0: int
    NT: int
    NTCL: int
    NRE: int
    NSE: int
    NTE: int
    NROWS: int
    NTH: int
    NYID: int
    NVH: int
    NYH: int
    NWH: int


@dataclass(frozen=True, kw_only=True)
class STCSettings:
    """The self-tuning GPC (kind ``stc``): RLS and the redesign of eq 52 every sample.

    Attributes
    ----------
    law : PolyLaw
    sizes : STCSizes
    n, m, delay : int
        Degrees of Â and B̂, the delay k_m (eq 59).
    N1, N2, Nu : int
    lam, alpha, forgetting : float
    outlier_threshold, outlier_scale : float
        k and s_min of the robust RLS update (:mod:`mpcgen.control.rls`).
    scale_memory : float
        λ_s, the forgetting of the error scale (``estimator.scale_memory``, :data:`mpcgen.control.rls.SCALE_MEMORY`).
    trace_cap : float
        Γ is reset to Γ(0) beyond this trace (``estimator.covariance_cap`` × trace Γ(0)).
    pairwise : bool
        Whether the held input's column of G sums more than one coefficient (numpy's pairwise sum, N2 > Nu).
    """

    law: PolyLaw
    sizes: STCSizes
    n: int
    m: int
    delay: int
    N1: int
    N2: int
    Nu: int
    lam: float
    alpha: float
    forgetting: float
    outlier_threshold: float
    outlier_scale: float
    scale_memory: float
    trace_cap: float
    pairwise: bool


#: The status a polynomial law adds.
POLY_STATUS = Status(name="ERR_NUMERIC", value=5, doc="the numbers overflowed (a non-finite input or state): "
                                                      "everything is reset, u = 0 (the operating input)")


def _sys(c):
    """The design model of a polynomial controller."""
    if c.sys is not None:
        return c.sys
    raise CodegenError(f"{type(c).__name__} needs its design model for code generation (build it from a "
                       "DiscreteLTI with from_lti, or set its sys)")


def _pad(p, n, what):
    p = np.asarray(p, dtype=float).reshape(-1)
    if p.size > n:
        raise CodegenError(f"internal: {what} has {p.size} coefficients, more than the {n} the C keeps")
    return np.concatenate([p, np.zeros(n - p.size)])


def _real(name, count, doc, macro=None):
    """A real workspace field."""
    return WorkspaceField(name=name, ctype="real", count=count, doc=doc, count_macro=macro)


def _history_fields(law, v_doc, w_doc):
    return [WorkspaceField(name="yhist", ctype="real", count=law.n_yhist, doc="y(t), y(t-1), ... as the law sees it"),
            WorkspaceField(name="vhist", ctype="real", count=law.n_vhist, doc=v_doc),
            WorkspaceField(name="whist", ctype="real", count=law.n_whist, doc=w_doc)]


def _tail_fields(nu=1):
    return [WorkspaceField(name="u_last", ctype="real", count=nu, doc="last valid input", count_macro="NU"),
            WorkspaceField(name="status", ctype="status", doc="status of the last step")]


def _law_arrays(values, docs):
    return tuple(ConstArray(name=k, values=v, doc=docs[k]) for k, v in values.items())


def _poly_ir(kind, comment, c, N, arrays, fields, settings, sizes=(), uses_sqrt=False, nu=1, ny=1):
    sysd = _sys(c)
    return ControllerIR(kind=kind, comment=comment, dims=Dimensions(nx=sysd.nx, nu=nu, ny=ny, N=N, nmeas=ny),
                        measures="output", model=model_context(sysd), arrays=arrays, workspace=tuple(fields),
                        statuses=common_statuses(glitch=kind != "stc") + (POLY_STATUS,), sizes=tuple(sizes), settings=settings,
                        uses_sqrt=uses_sqrt)


def _poly_rows(polys, what):
    """Polynomials as the rows of one array, each padded with zeros to the longest (a zero adds nothing)."""
    n = max(np.asarray(q).size for q in polys)
    return np.array([_pad(q, n, what) for q in polys])


def clarke_ir(c):
    """IR of the unconstrained Clarke GPC (Kobayashi et al. 1999 section 3.1; Yanou et al. section 4.1 without Δ;
    MIMO: the matrix-polynomial law of Camacho and Bordons, section 6.1).

    With Δ (``integrate=True``, Kobayashi et al. 1999 eqs 38-41) the arrays are ``k``
    (the first nu rows K of (GᵀΔG + Λ)⁻¹GᵀΔ, weights of r(t+N1) ... r(t+N2)),
    ``law_R`` = R0 = C I + z^-1 Σ K Γ (on the moves Δu; nu x nu polynomials, one row each), ``law_S`` =
    Σ K F (on y; nu x ny) and ``law_T`` = C (on ρ(t) = K R).  Without Δ
    (Yanou et al., eqs 36-37, SISO) they are R, S, T of R u = T w - S y with w = r(t+1).

    Parameters
    ----------
    c : ClarkeGPC

    Returns
    -------
    ControllerIR
        Kind ``"clarke"``, N = N2 (``step`` reads r(t) ... r(t+N2)).
    """
    _sys(c)
    nu, ny = c.nu, c.ny
    R_rows = c.R0_law if c.integrate else c.R_law
    Rl = _poly_rows([q for row in R_rows for q in row], "R0")
    Sl = _poly_rows([q for row in c.S_law for q in row], "S")
    Tl = c.setpoint_polynomial
    values = {"law_R": Rl, "law_S": Sl, "law_T": Tl}
    docs = {"law_S": "S = sum_j k_j F_j on y(t), y(t-1), ... (Kobayashi et al. 1999 eq 40; Yanou et al. eq 37: F_p)"}
    if c.integrate:
        values["k"] = c.gain_K
        docs.update({"k": "first row of (G'G + lambda I)^-1 G', weights of r(t+N1) ... r(t+N2) (Kobayashi et al. 1999 eq 41)",
                     "law_R": "R0 = C + z^-1 sum_j k_j Gamma_j on du(t), du(t-1), ... (R = Delta R0)",
                     "law_T": "C(z^-1) on rho(t) = sum_j k_j r(t+j), rho(t-1), ..."})
        if not c.siso:
            docs.update({"k": "first nu rows K of (G' D G + L)^-1 G' D, weights of r(t+N1) ... r(t+N2), each step's "
                              "outputs in turn (Camacho and Bordons, section 6.1)",
                         "law_R": "R0_ml = I + z^-1 sum K Gamma on du_l(t-1), ..., row m * NU + l (R = Delta R0)",
                         "law_S": "S_mi = sum_j K F_ij on y_i(t), y_i(t-1), ..., row m * NY + i"})
        what = "with Delta (Kobayashi et al. 1999), du(t) = (C rho - S y - (R0 - 1) du) / R0(0), u = u(t-1) + du"
        v_doc, w_doc = "du(t-1), du(t-2), ...", "rho(t) = sum_j k_j r(t+j), rho(t-1), ..."
    else:
        docs.update({"law_R": "R = 1 + z^-1 S_p on u(t), u(t-1), ... (Yanou et al. eq 36)",
                     "law_T": "T = F_p + (1 + z^-1 S_p) K on w(t) = r(t+1), w(t-1), ... (Yanou et al. eq 36)"})
        what = "without Delta (Yanou et al.), R u = T w - S y with w = r(t+1)"
        v_doc, w_doc = "u(t-1), u(t-2), ...", "w(t) = r(t+1), w(t-1), ..."
    if c.siso:
        comment = (f"Clarke's GPC (closed form, RST law {what}), N1 = {c.N1}, N2 = {c.N2}, Nu = {c.Nu}, "
                   f"lambda = {c.lam:g}")
    else:
        comment = (f"Clarke's GPC, {ny} outputs and {nu} inputs (matrix-polynomial CARIMA, Camacho and Bordons "
                   f"section 6.1; closed form, RST law {what}), N1 = {c.N1}, N2 = {c.N2}, Nu = {c.Nu}, lambda = "
                   f"{', '.join(f'{v:g}' for v in c.lams)}, delta = {', '.join(f'{v:g}' for v in c.deltas)}")
    nR, nS = Rl.shape[1], Sl.shape[1]
    law = PolyLaw(nR=nR, nS=nS, nT=Tl.size, n_yhist=nS, n_vhist=max(nR - 1, 1), n_whist=Tl.size)
    if c.siso:
        fields = _history_fields(law, v_doc, w_doc)
    else:
        fields = [_real("yhist", ny * law.n_yhist, f"y_i(t), y_i(t-1), ... as the law sees them, {law.n_yhist} per output"),
                  _real("vhist", nu * law.n_vhist, f"du_l(t-1), du_l(t-2), ..., {law.n_vhist} per input"),
                  _real("whist", nu * law.n_whist, f"rho_m(t), rho_m(t-1), ..., {law.n_whist} per input")]
    fields.append(WorkspaceField(name="u_prev", ctype="real", count=nu, doc="u(t-1)", count_macro="NU"))
    return _poly_ir("clarke", comment, c, c.N2, _law_arrays(values, docs), fields + _tail_fields(nu),
                    ClarkeSettings(law=law, N1=c.N1, N2=c.N2, integrate=bool(c.integrate)), nu=nu, ny=ny)


def strong_ir(c):
    """IR of the strongly stable GPC of Yanou et al.: the extended law of eq 52, constant.

    ``law_R``, ``law_S``, ``law_T`` are R_e = R T_cl - U z^-1 B,
    S_e = S T_cl + U A and T_e = T T_cl with U = -α D(1)^-1 X(1) (eq 51).

    Parameters
    ----------
    c : StronglyStableGPC

    Returns
    -------
    ControllerIR
        Kind ``"strong"``, N = 0 (``step`` reads r(t) only).
    """
    _sys(c)
    R, S, T = c.controller_polynomials()
    docs = {"law_R": "R_e = R T_cl - U z^-1 B on u(t-1), u(t-2), ... (Yanou et al. eq 52)",
            "law_S": "S_e = S T_cl + U A on y(t), y(t-1), ... (Yanou et al. eq 52)",
            "law_T": "T_e = T T_cl on w(t) = r(t), w(t-1), ... (Yanou et al. eq 52)"}
    g = c.gpc
    comment = (f"strongly stable GPC (Yanou et al. eq 52), N1 = {g.N1}, N2 = {g.N2}, Nu = {g.Nu}, "
               f"lambda = {g.lam:g}, alpha = {c.alpha:g}, U = {c.U:.6g}, s(alpha) = {c.s:.6g}")
    law = PolyLaw(nR=R.size, nS=S.size, nT=T.size, n_yhist=S.size, n_vhist=max(R.size - 1, 1), n_whist=T.size)
    fields = _history_fields(law, "u(t-1), u(t-2), ...", "w(t) = r(t), w(t-1), ...") + _tail_fields()
    return _poly_ir("strong", comment, c, 0, _law_arrays({"law_R": R, "law_S": S, "law_T": T}, docs), fields,
                    StrongSettings(law=law))


def stc_sizes(n, m, delay, N1, N2, Nu):
    """Every fixed length of the self-tuning design (the C's array sizes).

    Parameters
    ----------
    n, m : int
        Degrees of Â (a_1 ... a_n) and B̂ (b_0 ... b_m).
    delay : int
        k_m of Yanou et al. eq 59 (B̂ enters as z^-(delay-1) B̂ in the GPC).
    N1, N2, Nu : int
        The GPC horizons.

    Returns
    -------
    STCSizes
        ``NA`` (Â), ``NB`` (z^-(delay-1) B̂), ``NF`` (F_j of the Diophantine
        equation without Δ), ``NFW`` (its working width), ``NG`` (Γ_j),
        ``NR0`` (R = 1 + z^-1 S_p), ``NT`` (T of Yanou et al. eq 36), ``NTCL``
        (T_cl = A R + z^-1 B S, eq 39), ``NRE``, ``NSE``, ``NTE`` (eq 52),
        ``NROWS`` (N2 - N1 + 1), ``NTH`` (θ, eq 58), and the histories ``NYID``
        (y(t-1) ... y(t-n) for ψ), ``NVH`` (u(t-1) ...), ``NYH``, ``NWH``.
    """
    NA = n + 1
    NB = delay + m
    NF = max(n, 1)
    NG = max(NB - 1, 1)
    NR0 = 1 + NG
    NT = max(NF, NR0)
    NTCL = max(NA + NR0 - 1, NB + NF)
    NRE = max(NR0 + NTCL - 1, NB + 1)
    NSE = max(NF + NTCL - 1, NA)
    NTE = NT + NTCL - 1
    return STCSizes(NA=NA, NB=NB, NF=NF, NFW=max(NF, NA), NG=NG, NR0=NR0, NT=NT, NTCL=NTCL, NRE=NRE, NSE=NSE, NTE=NTE,
                    NROWS=N2 - N1 + 1, NTH=n + m + 1, NYID=max(n, 1), NVH=max(NRE - 1, delay + m), NYH=NSE, NWH=NTE)


def stc_ir(c):
    """IR of the self-tuning GPC of Yanou et al., section 4.2 (RLS eqs 55-59, redesign of eq 52 each sample).

    The arrays are θ̂(0) (``theta0``), Γ(0) (``Gamma0``) and the law designed
    from the nominal model (``law_R``, ``law_S``, ``law_T``, R_e, S_e, T_e of
    eq 52 padded to their largest lengths), which the workspace starts from;
    the settings hold λ, α, the forgetting factor, the orders and every length
    of :func:`stc_sizes`.

    Parameters
    ----------
    c : SelfTuningGPC

    Returns
    -------
    ControllerIR
        Kind ``"stc"``, N = 0 (``step`` reads r(t) only).

    Raises
    ------
    CodegenError
        If N2 - Nu + 1 exceeds 128 (the column sum of G beyond the control
        horizon is numpy's pairwise sum, ported for one unrolled block).
    """
    _sys(c)
    N1, N2, Nu = int(c.N1), int(c.N2), int(c.Nu)
    if N2 - Nu + 1 > _PAIRWISE_MAX:
        raise CodegenError(f"the self-tuning GPC with N2 - Nu + 1 = {N2 - Nu + 1} > {_PAIRWISE_MAX} is not "
                           "supported by code generation (numpy's pairwise sum is ported for one block)")
    sz = stc_sizes(c.n, c.m, c.delay, N1, N2, Nu)
    R, S, T = c.nominal_law.controller_polynomials()
    est = c.estimator
    values = {"theta0": est.theta0, "Gamma0": est.Gamma0, "law_R": _pad(R, sz.NRE, "R_e"),
              "law_S": _pad(S, sz.NSE, "S_e"), "law_T": _pad(T, sz.NTE, "T_e")}
    docs = {"theta0": "initial estimate theta^(0) = [a_1 ... a_n, b_0 ... b_m] (Yanou et al. eq 58)",
            "Gamma0": "initial covariance Gamma(0) of the RLS (Yanou et al. eqs 55-56)",
            "law_R": "R_e of the nominal model, the law until the first redesign (Yanou et al. eq 52)",
            "law_S": "S_e of the nominal model (Yanou et al. eq 52)",
            "law_T": "T_e of the nominal model (Yanou et al. eq 52)"}
    comment = (f"self-tuning strongly stable GPC (Yanou et al.: RLS eqs 55-59, redesign of eq 52 every sample), "
               f"n = {c.n}, m = {c.m}, delay = {c.delay}, N1 = {N1}, N2 = {N2}, Nu = {Nu}, lambda = {float(c.lam):g}, "
               f"alpha = {c.alpha:g}, forgetting = {est.forgetting:g}")
    law = PolyLaw(nR=sz.NRE, nS=sz.NSE, nT=sz.NTE, n_yhist=sz.NYH, n_vhist=sz.NVH, n_whist=sz.NWH)
    fields = _history_fields(law, "u(t-1), u(t-2), ...", "w(t) = r(t), w(t-1), ...") + [
        _real("yid", sz.NYID, "y(t-1), ..., y(t-n) as the identifier sees it"),
        _real("theta", sz.NTH, "the estimate theta^(t) (Yanou et al., eq 58)", "NTHETA"),
        _real("Gamma", sz.NTH * sz.NTH, "its covariance Gamma(t) (eqs 55-56), row major"),
        _real("law_R", sz.NRE, "R_e, S_e, T_e of the law in force (eq 52)"),
        _real("law_S", sz.NSE, ""),
        _real("law_T", sz.NTE, ""),
        WorkspaceField(name="u_last", ctype="real", count=1, doc="last valid input", count_macro="NU"),
        WorkspaceField(name="scale", ctype="real", doc="s(t), the running scale of the normalised prediction errors (the outlier test)"),
        WorkspaceField(name="design_failures", ctype="int",
                       doc="samples whose estimate gave no valid design (the law was kept)"),
        WorkspaceField(name="outliers", ctype="int",
                       doc="samples taken as outliers (theta, Gamma kept; the law saw the prediction)"),
        WorkspaceField(name="outlier_run", ctype="int", doc="outliers in a row up to the last sample"),
        WorkspaceField(name="covariance_resets", ctype="int", doc="times Gamma was reset to Gamma(0)"),
        WorkspaceField(name="feedback", ctype="int", doc="0: the feedback path is cut (the law sees 0, the identifier y)"),
        WorkspaceField(name="status", ctype="status", doc="status of the last step")]
    settings = STCSettings(law=law, sizes=sz, n=int(c.n), m=int(c.m), delay=int(c.delay), N1=N1, N2=N2, Nu=Nu,
                           lam=float(c.lam), alpha=float(c.alpha), forgetting=float(est.forgetting),
                           outlier_threshold=float(est.outlier_threshold), outlier_scale=float(est.outlier_scale),
                           scale_memory=float(est.scale_memory),
                           trace_cap=float(est.covariance_cap * np.trace(est.Gamma0)),
                           pairwise=N2 > Nu)
    sizes = (SizeMacro(name="NTHETA", value=sz.NTH, json="ntheta",
                       doc="estimated parameters theta = [a_1 ... a_n, b_0 ... b_m] (Yanou et al., eq 58)"),)
    return _poly_ir("stc", comment, c, 0, _law_arrays(values, docs), fields, settings, sizes, uses_sqrt=True)
