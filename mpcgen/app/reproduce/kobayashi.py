"""Kobayashi et al. 1999 (the optimal GPC on the two tanks): the printed numbers and claims.

Everything is computed from ``models/two_tank.py`` and the shipped problems
``problems/tank_ogpc.toml`` (optimal GPC, N = 30, λ = 0.1, ξ = 0.5, Kalman
predictor: the output-feedback configuration of Fig. 1(b) that the paper's
experiments use) and ``problems/tank_clarke.toml`` (Clarke's GPC, λc = 25):
a unit set-point step at sample 5 and a 1.5 V step added to the command at
sample 150.  Other ξ, the measured-state variant (``observer = "none"``) and
the weights at the ends of their printed rounding are the same problems with
one field replaced.
"""

from __future__ import annotations

import math

import numpy as np

from .common import built, model, run
from .segments import disturbance_effect, segments, setpoint_metrics
from .table import ROUNDING, Check, half_unit, num, within

__all__ = ["checks", "tank_step_metrics", "tank_runs", "h2_noise_to_input", "UNCHECKED"]

#: Printed numbers and claims of the paper that no row checks, and why.
UNCHECKED = (
    ("sec 3.1", "the level sensors' scale, 1 V = 3 cm", "the model, like eq 42, is in volts: the scale only converts "
     "the figures' axes, and no printed result depends on it"),
    ("sec 3.2", "N = 30, 'determined by simulation'", "the paper does not say by which criterion; the rows use N = 30 "
     "as printed"),
)

SRC = "Kobayashi et al. 1999"
OGPC, CLARKE = "tank_ogpc.toml", "tank_clarke.toml"
XIS = (0.0, 0.5, 0.9)
NO_DIST = {"input_disturbance": None}


def _ogpc(xi=0.5, observer="kalman", **extra):
    return dict({"xi": xi, "observer": observer}, **extra)


def tank_runs(xi=0.5, observer="kalman", disturbance=True, **controller):
    """(built, SimResult) of ``tank_ogpc.toml`` with ξ, the observer and other controller fields replaced."""
    c = _ogpc(xi, observer, **controller)
    sim = None if disturbance else NO_DIST
    return built(OGPC, c, sim), run(OGPC, c, sim)


def _clarke(disturbance=True, **controller):
    sim = None if disturbance else NO_DIST
    return built(CLARKE, controller or None, sim), run(CLARKE, controller or None, sim)


def _segments(b, res):
    sim = b.problem.simulation
    events = [] if sim.input_disturbance is None else [sim.input_disturbance.at]
    return segments(res.r[:, 0], events, horizon=b.controller.horizon)


def tank_step_metrics():
    """Per-segment metrics of the shipped tank problems (Kobayashi et al. 1999 section 3.2, Figs 3-4).

    Returns
    -------
    dict
        ``{"ogpc": ..., "clarke": ...}``, each with ``setpoint`` (the metrics of
        :func:`~mpcgen.app.reproduce.segments.setpoint_metrics` of the set-point
        segment), ``whole_run_overshoot_pct`` (the overshoot over the whole run,
        which spans the disturbance) and ``disturbance`` (its effect,
        :func:`~mpcgen.app.reproduce.segments.disturbance_effect`).
    """
    from ..metrics import step_metrics

    out = {}
    for name, (b, res), (_, res0) in (("ogpc", tank_runs(), tank_runs(disturbance=False)),
                                      ("clarke", _clarke(), _clarke(False))):
        segs = _segments(b, res)
        sp = next(s for s in segs if s.kind == "set point")
        dist = next(s for s in segs if s.kind == "disturbance")
        out[name] = {"setpoint": setpoint_metrics(res.t, res.y, res.r, sp),
                     "whole_run_overshoot_pct": step_metrics(res.t, res.y[:, 0], res.r[:, 0])["overshoot_pct"],
                     "disturbance": disturbance_effect(res.y, res0.y, dist.start, b.sysd.Ts)}
    return out


def _closed_loop(sysd, K):
    """The loop of the plant (u -> y) and an output-feedback controller K (y -> u) with noise n on y."""
    A, B, C = sysd.A, sysd.B, sysd.C
    Ac, Bc, Cc, Dc = K.A, K.B, K.C, K.D
    Acl = np.block([[A + B @ Dc @ C, B @ Cc], [Bc @ C, Ac]])
    Bn = np.vstack([B @ Dc, Bc])
    Cu = np.hstack([Dc @ C, Cc])
    return Acl, Bn, Cu, Dc


def h2_noise_to_input(sysd, K):
    """σ_u/σ_n: the H2 norm of white measurement noise n -> input u (the std of u per unit noise std).

    Parameters
    ----------
    sysd : DiscreteLTI
        The plant.
    K : DiscreteLTI
        The controller y -> u (``feedback_controller()`` of the optimal GPC or of Clarke's GPC).
    """
    import scipy.linalg as sla

    Acl, Bn, Cu, Du = _closed_loop(sysd, K)
    if np.max(np.abs(np.linalg.eigvals(Acl))) >= 1:
        return math.inf
    P = sla.solve_discrete_lyapunov(Acl, Bn @ Bn.T)
    return float(np.sqrt((Cu @ P @ Cu.T + Du @ Du.T)[0, 0]))


def _time_constants():
    lin = model("two_tank.py").linearize()
    taus = sorted((-1.0 / lin.poles().real).tolist(), reverse=True)     # lower tank (64 s) first
    a11, a22 = lin.A[0, 0], lin.A[1, 1]
    d11 = 1 / abs(a11) * half_unit("0.0156") / abs(a11)                 # rounding of the printed entries
    d22 = 1 / abs(a22) * half_unit("0.0213") / abs(a22)
    tol = (half_unit("64") + d11, half_unit("47") + d22)
    ok = within(taus[0], 64, tol[0]) and within(taus[1], 47, tol[1])
    return Check(f"{SRC} sec 3.2, eq 42", "tank time constants: -1/a11, -1/a22 of the printed matrix [s]",
                 "64, 47 (measured)", f"1/0.0156 = {1 / 0.0156:.2f}, 1/0.0213 = {1 / 0.0213:.2f}",
                 f"{num(taus[0])}, {num(taus[1])}",
                 f"±{tol[0]:.2f} s, ±{tol[1]:.2f} s: half a unit of 64 and 47 plus the rounding of a11, a22 "
                 "(±0.00005)", ok,
                 note="eigenvalues of the linearisation of models/two_tank.py, which types the printed eq 42: the "
                      "printed matrix against the printed measured time constants", kind="consistency")


def _coupling():
    tor = model("two_tank.py:make_torricelli_model").linearize()
    a12 = tor.A[0, 1]
    # a12 = (A2/A1)/tau2: the relative rounding of 85, 144 and 47, worst case and root-sum-square, plus 0.0128's
    parts = [half_unit("85") / 85, half_unit("144") / 144, half_unit("47") / 47]
    wc, rss = sum(parts), math.sqrt(sum(v * v for v in parts))
    tol_wc, tol_rss = a12 * wc + half_unit("0.0128"), a12 * rss + half_unit("0.0128")
    ok_wc, ok_rss = within(a12, 0.0128, tol_wc), within(a12, 0.0128, tol_rss)
    both = "both agree" if ok_wc and ok_rss else (
        "the worst case agrees, root-sum-square does not" if ok_wc else "neither agrees")
    return Check(f"{SRC} eq 42", "coupling a12 [1/s] from the printed cross-sections and time constants "
                 "(Torricelli outflow)", "0.0128", f"(85/144)/47 = {85 / 144 / 47:.4g}",
                 num(a12), f"worst case ±{tol_wc:.2g} ({100 * wc:.1f} % of 85 cm², 144 cm², 47 s, plus 0.0128's "
                 f"rounding); root-sum-square ±{tol_rss:.2g} ({100 * rss:.1f} %): {both}", ok_wc,
                 note=f"models/two_tank.py:make_torricelli_model, linearised at its operating level; "
                      f"{100 * (1 - a12 / 0.0128):.1f} % below the printed entry: the verdict depends on how the "
                      "printed digits are propagated (the verdict column is the worst case)",
                 kind="consistency")


def _xi_not_dominant():
    """Sec 3.2: 0 <= xi <= 0.9 "so that xi is not a dominant root": xi is a pole of the loop, inside the others."""
    rows, ok, worst = [], True, 0.0
    for xi in XIS:
        b, _ = tank_runs(xi)
        Acl = _closed_loop(b.sysd, b.controller.feedback_controller())[0]
        ev, V = np.linalg.eig(Acl)
        tol = np.finfo(float).eps * np.linalg.cond(V) * np.linalg.norm(Acl, 2) * 10
        i = int(np.argmin(np.abs(ev - xi)))
        others = np.delete(ev, i)
        dominant = float(np.max(np.abs(others)))
        worst = max(worst, tol)
        ok = ok and abs(ev[i] - xi) <= tol and xi < dominant
        rows.append(f"xi = {xi:g}: pole {num(ev[i].real, 6)}, others up to |{num(dominant, 4)}|")
    return Check(f"{SRC} sec 3.2", "xi is a closed-loop pole and, for 0 <= xi <= 0.9, not the dominant one",
                 "0 <= xi <= 0.9 so that xi is not a dominant root", "", "; ".join(rows),
                 f"xi an eigenvalue of the loop (Kalman configuration) to 10 ε cond(V) |A_cl| = {worst:.1e}; "
                 "the ordering of the moduli", ok,
                 note=f"the slowest other poles are the design's, of modulus {num(dominant, 4)}: a larger xi would "
                      "become the dominant root")


def _clarke_setpoint_like_xi09():
    """Sec 3.2: Clarke's set-point response is about that of the optimal GPC with xi = 0.9."""
    _, rc = _clarke(False)
    diffs = {}
    for obs in ("kalman", "none"):
        _, ro = tank_runs(0.9, obs, False)
        diffs[obs] = float(np.max(np.abs(rc.y[:150, 0] - ro.y[:150, 0])))
    d = diffs["kalman"]
    return Check(f"{SRC} sec 3.2", "set-point response, Clarke vs optimal GPC xi = 0.9: largest difference of y "
                 "before the disturbance / the unit step", "about the same (the same characteristics)", "",
                 num(d, 3), "about (10 %)", d <= 0.10, expect="not reproduced",
                 note="the rise times are the same by design (R7), but Clarke's overshoot is 5 times larger, which "
                      "the paper itself shows (Fig. 3(d), R8): the two statements of the paper disagree",
                 prediction=f"the same difference with the state measured, {num(diffs['none'], 3)}, since the "
                            "set-point response does not depend on the observer (eq 37) (1e-9)",
                 prediction_holds=within(diffs["none"], d, 1e-9))


def _rise_times():
    def rt(b, res):
        return setpoint_metrics(res.t, res.y, res.r, next(s for s in _segments(b, res) if s.kind == "set point"))[
            "rise_time"]

    ro = rt(*tank_runs())
    rc = rt(*_clarke())
    lam_lo, lam_hi = 0.1 - half_unit("0.1"), 0.1 + half_unit("0.1")
    lc_lo, lc_hi = 25 - half_unit("25"), 25 + half_unit("25")
    o_range = sorted((rt(*tank_runs(lam=lam_lo)), rt(*tank_runs(lam=lam_hi))))
    c_range = sorted((rt(*_clarke(lam=lc_lo)), rt(*_clarke(lam=lc_hi))))
    ok = o_range[0] <= c_range[1] and c_range[0] <= o_range[1]
    return Check(f"{SRC} sec 3.2", "rise time (10-90 %) of the set-point step, optimal GPC lambda = 0.1 vs "
                 "Clarke lambda_c = 25 [s]", "the same (the weights were chosen for it)", "",
                 f"{num(ro)} vs {num(rc)}",
                 f"the rise times over the printed rounding of the weights overlap: lambda in [{lam_lo:g}, {lam_hi:g}]"
                 f" gives [{num(o_range[0])}, {num(o_range[1])}], lambda_c in [{lc_lo:g}, {lc_hi:g}] gives "
                 f"[{num(c_range[0])}, {num(c_range[1])}]", ok,
                 note="set-point segment of tank_ogpc.toml (Kalman) and tank_clarke.toml; crossings interpolated "
                      "between samples")


def _overshoot(m):
    oo, oc = m["ogpc"]["setpoint"]["overshoot_pct"], m["clarke"]["setpoint"]["overshoot_pct"]
    wo, wc = m["ogpc"]["whole_run_overshoot_pct"], m["clarke"]["whole_run_overshoot_pct"]
    return Check(f"{SRC} Fig. 3", "overshoot of the set-point step [%], optimal GPC (xi = 0.5) vs Clarke",
                 "Clarke's larger", "", f"{num(oo, 3)} vs {num(oc, 3)}", "ordering", oc > oo,
                 note=f"per set-point segment of tank_ogpc.toml and tank_clarke.toml; over the whole run the "
                      f"metric spans the input disturbance and gives {num(wo, 3)} and {num(wc, 3)}")


def _setpoint_independent_of_xi():
    ys = [tank_runs(xi)[1].y[:150, 0] for xi in XIS]
    dev = max(float(np.max(np.abs(y - ys[0]))) for y in ys[1:])
    tol = ROUNDING * float(np.max(np.abs(ys[0])))
    return Check(f"{SRC} Fig. 3, sec 2.3", "set-point response for xi = 0, 0.5, 0.9 (before the disturbance)",
                 "hardly changes with xi (the integrator acts only on model error or disturbance)", "",
                 f"max |y(xi) - y(0)| = {dev:.1e}", f"identity: {ROUNDING:g} relative", dev <= tol,
                 note="tank_ogpc.toml with xi replaced, Kalman configuration, no noise")


def _kalman_keeps_response():
    y_k = tank_runs(0.5, "kalman", False)[1].y[:, 0]
    y_x = tank_runs(0.5, "none", False)[1].y[:, 0]
    dev = float(np.max(np.abs(y_k - y_x)))
    tol = ROUNDING * float(np.max(np.abs(y_x)))
    return Check(f"{SRC} eq 37", "set-point response with the Kalman predictor vs the measured state",
                 "kept (steady initial state, no model error)", "", f"max |Δy| = {dev:.1e}",
                 f"identity: {ROUNDING:g} relative", dev <= tol, note="tank_ogpc.toml without the disturbance")


def _noise_to_input():
    sysd = built(OGPC).sysd
    vals = [h2_noise_to_input(sysd, tank_runs(xi)[0].controller.feedback_controller()) for xi in XIS]
    sigma_n = math.sqrt(built(OGPC).problem.controller.meas_var)
    return Check(f"{SRC} Fig. 3 (a)-(c), Fig. 5(b)", "input std per unit measurement-noise std, xi = 0 / 0.5 / 0.9",
                 "the input oscillates more as xi is made smaller", "",
                 " / ".join(num(v, 3) for v in vals), "ordering", vals[0] > vals[1] > vals[2],
                 note=f"H2 norm of noise -> input of the loop with the Kalman predictor (exact: no run length); "
                      f"with the design's noise variance 1e-3 the input std is "
                      f"{' / '.join(num(sigma_n * v, 3) for v in vals)} V")


def _clarke_input_noise():
    sysd = built(OGPC).sysd
    g09 = tank_runs(0.9)[0].controller.feedback_controller()
    gc = built(CLARKE).controller.feedback_controller()
    h09, hc = h2_noise_to_input(sysd, g09), h2_noise_to_input(sysd, gc)
    from ...control.frequency import noise_to_input

    w = np.array([math.pi / sysd.Ts * (1 - 1e-9)])
    n09, nc = (20 * math.log10(abs(noise_to_input(sysd, k, w)[0, 0, 0])) for k in (g09, gc))
    return Check(f"{SRC} Fig. 3 (a) vs (d), Fig. 5(b)",
                 "input under measurement noise, Clarke vs optimal GPC xi = 0.9: std per unit noise std; "
                 "gain noise -> input at the Nyquist frequency [dB]",
                 "Clarke's input oscillates more, at high frequency", "",
                 f"{num(hc, 3)} vs {num(h09, 3)}; {num(nc, 3)} vs {num(n09, 3)} dB", "ordering",
                 hc > h09 and nc > n09, note="tank_clarke.toml against tank_ogpc.toml with xi = 0.9 (Kalman)")


def _noise_gain_high_frequency():
    """Fig. 5(b): the gain noise -> input at high frequency grows as xi is made smaller."""
    from ...control.frequency import noise_to_input

    sysd = built(OGPC).sysd
    w = np.array([math.pi / sysd.Ts * (1 - 1e-9)])
    db = [20 * math.log10(abs(noise_to_input(sysd, tank_runs(xi)[0].controller.feedback_controller(), w)[0, 0, 0]))
          for xi in XIS]
    return Check(f"{SRC} Fig. 5(b), sec 3.2", "gain noise -> input at the Nyquist frequency [dB], xi = 0 / 0.5 / 0.9",
                 "larger at high frequency for smaller xi", "", " / ".join(num(v, 3) for v in db), "ordering",
                 db[0] > db[1] > db[2], note="loops of tank_ogpc.toml with xi replaced (Kalman)")


def _input_sensitivity():
    from ...control.frequency import input_sensitivity

    sysd = built(OGPC).sysd
    w = np.array([1e-3])
    db = [20 * math.log10(abs(input_sensitivity(sysd, tank_runs(xi)[0].controller.feedback_controller(), w)[0, 0, 0]))
          for xi in XIS]
    return Check(f"{SRC} Fig. 5(a)", "input sensitivity at 1e-3 rad/s [dB], xi = 0 / 0.5 / 0.9",
                 "lower at low frequency for smaller xi", "", " / ".join(num(v, 3) for v in db), "ordering",
                 db[0] < db[1] < db[2], note="loops of tank_ogpc.toml with xi replaced (Kalman)")


def _disturbance_peaks():
    out = {}
    for obs in ("kalman", "none"):
        peaks = []
        for xi in XIS:
            b, res = tank_runs(xi, obs)
            _, res0 = tank_runs(xi, obs, False)
            onset = b.problem.simulation.input_disturbance.at
            peaks.append(disturbance_effect(res.y, res0.y, onset, b.sysd.Ts)["peak"])
        out[obs] = peaks
    ok = all(p[0] < p[1] < p[2] for p in out.values())
    return out, Check(f"{SRC} Fig. 4", "peak effect of the 1.5 V input disturbance on y, xi = 0 / 0.5 / 0.9: "
                      "Kalman (Fig. 1(b)); state measured",
                      "removed more effectively for smaller xi", "",
                      "; ".join(" / ".join(num(v, 3) for v in out[o]) for o in ("kalman", "none")), "ordering", ok,
                      note="tank_ogpc.toml with xi (and the observer) replaced; the effect is the difference of the "
                           "runs with and without the disturbance")


def _clarke_disturbance(peaks):
    m = tank_step_metrics()
    pc = m["clarke"]["disturbance"]["peak"]
    out = []
    for obs, label in (("kalman", "Kalman predictor (Fig. 1(b), as in the paper's experiment)"),
                       ("none", "state measured")):
        p05, p09 = peaks[obs][1], peaks[obs][2]
        tol = abs(p09 - p05) / 2
        ok = within(pc, p09, tol)
        kw = {}
        if obs == "none":
            kw = dict(expect="explained",
                      note="the paper's experiments estimate the state (Fig. 1(b)); measured, the upper tank's level "
                           "shows the disturbance at once, while the predictor sees it only through y, so the optimal "
                           "GPC rejects it better for every xi",
                      prediction="peak with the state measured < peak with the Kalman predictor, for every xi: "
                                 + "; ".join(f"{num(a, 3)} < {num(b, 3)}"
                                             for a, b in zip(peaks["none"], peaks["kalman"])),
                      prediction_holds=all(a < b for a, b in zip(peaks["none"], peaks["kalman"])))
        out.append(Check(f"{SRC} Fig. 4", "peak effect of the disturbance, Clarke vs optimal GPC xi = 0.9",
                         "about the same", "", f"{num(pc, 3)} vs {num(p09, 3)}",
                         f"±{num(tol, 2)}: nearer xi = 0.9 than the paper's next design (half the gap to xi = 0.5, "
                         f"{num(p05, 3)})", ok, group="fig4-clarke", reading=label, **kw))
    b09, r09 = tank_runs(0.9)
    d09 = disturbance_effect(r09.y, tank_runs(0.9, disturbance=False)[1].y,
                             b09.problem.simulation.input_disturbance.at, b09.sysd.Ts)
    uc, u9 = m["clarke"]["disturbance"]["undershoot"], d09["undershoot"]
    out.append(Check(f"{SRC} Fig. 4", "inverse response to the disturbance: excursion past the set point after the "
                     "peak, Clarke vs optimal GPC xi = 0.9 [% of the peak]", "Clarke's responds inversely", "",
                     f"{num(100 * uc, 3)} vs {num(100 * u9, 3)}", "ordering", uc > u9,
                     note="by superposition on tank_clarke.toml and tank_ogpc.toml (Kalman)"))
    return out


def _eq27():
    from ...control.ogpc import OptimalGPC

    sysd = built(OGPC).sysd
    g = OptimalGPC(sysd, 30, 0.0)
    poles = np.sort_complex(g.poles())
    zeros = np.sort_complex(np.concatenate([sysd.zeros(), [0.0]]))
    A, B, C = sysd.A, sysd.B, sysd.C
    Pi0 = A - B @ np.linalg.solve(C @ B, C @ A)                      # eq 27 with d = 1
    w0, V0 = np.linalg.eig(Pi0)
    eq27 = np.sort_complex(w0)
    # Bauer-Fike: every eigenvalue of A - BF lies within cond(V0) |A - BF - Pi0| of one of Pi0's
    tol = float(np.linalg.cond(V0) * np.linalg.norm(A - B @ g.F - Pi0, 2))
    tol_z = float(np.finfo(float).eps * np.linalg.cond(V0) * np.linalg.norm(Pi0, 2) * 10)
    dev = float(np.max(np.abs(poles - eq27)))
    dev_z = float(np.max(np.abs(eq27 - zeros)))
    return Check(f"{SRC} eq 27", "poles of A - BF at lambda = 0: the plant zero and the origin",
                 "eq 27: n - 1 zeros of P(z) and d zeros at the origin",
                 "zero " + ", ".join(num(z.real, 5) for z in zeros) + "; eig of eq 27: "
                 + ", ".join(num(p.real, 5) for p in eq27),
                 ", ".join(num(p.real, 5) for p in poles),
                 f"Bauer-Fike: cond(V) |A - BF - eq 27| = {tol:.1e} (to eq 27's eigenvalues); those to the zeros: "
                 f"10 ε cond(V) |eq 27| = {tol_z:.1e}", dev <= tol and dev_z <= tol_z,
                 note=f"OptimalGPC(N = 30, lambda = 0) on the discretised models/two_tank.py; deviations {dev:.1e} "
                      f"and {dev_z:.1e}")


def _eq28():
    from ...control.ogpc import OptimalGPC

    sysd = built(OGPC).sysd
    lam = 1e10
    g = OptimalGPC(sysd, 30, lam)
    w, V = np.linalg.eig(sysd.A)
    bound = float(np.linalg.cond(V) * np.linalg.norm(sysd.B @ g.F, 2))  # Bauer-Fike
    poles = np.sort_complex(g.poles())
    ol = np.sort_complex(w)
    dev = float(np.max(np.abs(poles - ol)))
    return Check(f"{SRC} eq 28", "poles of A - BF as lambda -> inf: eig(A)", "eq 28: (Π) -> A",
                 "eig A = " + ", ".join(num(p.real, 5) for p in ol),
                 ", ".join(num(p.real, 5) for p in poles) + f" at lambda = {lam:g}",
                 f"Bauer-Fike: cond(V) |BF| = {bound:.1e}", dev <= bound,
                 note=f"largest deviation {dev:.1e}; the bound falls as 1/lambda")


def _eq36():
    b = built(OGPC)
    g = b.controller
    R = np.ones((g.L, 1))
    h = float(np.max(np.abs(g.h(np.ones(1), R.reshape(-1)))))
    scale = 1 + float(np.abs(g.Etilde @ g.sys.B).max() * np.abs(g.Phi).sum())
    return Check(f"{SRC} eq 36", "h_t for a constant set point r = 1", "0 (the coefficients of Θ sum to zero)", "",
                 f"{h:.1e}", f"identity: {ROUNDING:g} relative", h <= ROUNDING * scale,
                 note="OptimalGPC of tank_ogpc.toml")


def checks():
    """The rows of Kobayashi et al. 1999, in the order of the paper."""
    m = tank_step_metrics()
    peaks, fig4 = _disturbance_peaks()
    return ([_time_constants(), _coupling(), _eq27(), _eq28(), _eq36(), _kalman_keeps_response(), _xi_not_dominant(),
             _rise_times(), _overshoot(m), _clarke_setpoint_like_xi09(), _setpoint_independent_of_xi(),
             _noise_to_input(), _noise_gain_high_frequency(), _clarke_input_noise(), fig4]
            + _clarke_disturbance(peaks) + [_input_sensitivity()])
