"""Yanou et al. (the strong stability rate): the printed numbers, and the self-tuning experiment of Figs 5-7.

The GPC of section 4.1 is :class:`~mpcgen.control.clarke.ClarkeGPC` without Δ
on the first-order plant of eq 41 (``models/first_order.py``, the plant of
``problems/first_order_gpc.toml``), N1 = N2 = Nu = 1, λ = 10; its coprime
factors, Youla parameter and extended law are
:class:`~mpcgen.control.strong_stability.StronglyStableGPC`.  Every printed
coefficient is held to half a unit of its last printed digit.

:func:`strong_stability_experiment` is the self-tuning simulation of Figs 6-7
(the readings of the text it makes are listed in the docstring of
:mod:`mpcgen.control.strong_stability`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ...control.strong_stability import SelfTuningGPC
from ...errors import DimensionError
from .table import ROUNDING, Z95, Check, half_unit, num, within

__all__ = ["checks", "strong_stability_experiment", "StrongStabilityRun", "square_wave", "first_order_design",
           "UNCHECKED"]

#: Printed numbers and claims of the paper that no row checks, and why.
UNCHECKED = ()

SRC = "Yanou et al."


def first_order_design():
    """(A, B, GPC, StronglyStableGPC factory) of section 4.1 from ``problems/first_order_gpc.toml``'s plant."""
    from ...control import ClarkeGPC, StronglyStableGPC
    from .common import built

    sysd = built("first_order_gpc.toml").sysd
    A, B = ClarkeGPC.polynomials_from_lti(sysd)
    gpc = ClarkeGPC(A, B, 1, 1, 1, 10.0, integrate=False)
    return A, B, gpc, (lambda alpha: StronglyStableGPC(A, B, 1, 1, 1, 10.0, alpha))


def _printed(source, quantity, pairs, note="", **kw):
    """A row of printed coefficients: each (printed text, mpcgen value) within half a unit of its last digit.

    A pair (printed, value, "exact") is a coefficient the paper defines exactly (the plant of eq 41, Y = 1):
    it is held to :data:`~mpcgen.app.reproduce.table.ROUNDING`.
    """
    def tol(pair):
        return ROUNDING * max(1.0, abs(float(pair[0]))) if len(pair) > 2 else half_unit(pair[0])

    ok = all(within(q[1], float(q[0]), tol(q)) for q in pairs)
    rule = "half a unit of the last printed digit"
    if any(len(q) > 2 for q in pairs):
        rule += "; " + ", ".join(q[0] for q in pairs if len(q) > 2) + " exact (1e-12)"
    return Check(f"{SRC} {source}", quantity, ", ".join(q[0] for q in pairs), "",
                 ", ".join(num(q[1], 6) for q in pairs), rule, ok, note=note, **kw)


def _rounding_prediction(kw, plant_gain, printed, label="B(1)/A(1)"):
    """The printed gain recomputed from the gain of eq 42 rounded to its 4 printed decimals."""
    g = round(kw, 4) * plant_gain
    digits = len(printed.split(".")[1])
    return (f"{label} x round(Kw, 4) = {num(plant_gain, 6)} x {round(kw, 4):.4f} = {g:.5f}, "
            f"printed to {digits} decimals: {g:.{digits}f}", f"{g:.{digits}f}" == printed)


def checks():
    """The rows of Yanou et al., in the order of the paper."""
    from ...control.polynomials import polyval

    A, B, gpc, ssgpc = first_order_design()
    R, S, T = gpc.controller_polynomials()
    kw, ky = T[0] / R[0], S[0] / R[0]
    out = [_printed("eq 42", "u = Kw w - Ky y: Kw, Ky", [("0.1927", kw), ("0.0677", ky)])]
    num_cl, den_cl = gpc.closed_loop()
    num_cl = np.trim_zeros(np.asarray(num_cl), "f")
    out.append(_printed("eq 43", "closed loop: numerator, pole", [("0.1541", num_cl[0]), ("0.8459", -den_cl[1])]))
    plant_gain = float(polyval(B) / polyval(A))           # b0 / (1 + a1) = 0.8 / 0.1
    num_ol, _ = gpc.open_loop()
    b_ol = np.trim_zeros(np.asarray(num_ol), "f")[0]
    g = gpc.open_loop_gain()
    for q, printed, v, pg, label in (("open loop with the feedback cut (eqs 44-45): numerator", "0.1542", b_ol,
                                      float(B[0]), "b0"),
                                     ("open-loop gain with the feedback cut", "1.542", g, plant_gain, "B(1)/A(1)")):
        text, holds = _rounding_prediction(kw, pg, printed, label)
        group = "1.542" if printed == "1.542" else ""
        out.append(Check(f"{SRC} eq 45", q, printed, "", num(v, 7), "half a unit of the last printed digit",
                         within(v, float(printed), half_unit(printed)), expect="explained",
                         note="the printed value is computed from the gain of eq 42 rounded to 0.1927 (eq 53 prints "
                              "the exact 0.1541)", prediction=text, prediction_holds=holds, group=group,
                         reading="eq 45: the open loop of eq 44" if group else ""))
    s0 = ssgpc(0.0).s
    text, holds = _rounding_prediction(kw, plant_gain, "1.542")
    out.append(Check(f"{SRC} eqs 16, 45", "s(0) = open-loop gain", "1.542", "", num(s0, 7),
                     "half a unit of the last printed digit", within(s0, 1.542, half_unit("1.542")), expect="explained",
                     note="as eq 45: the same printed number", prediction=text, prediction_holds=holds, group="1.542",
                     reading="eq 16: the strong stability rate s(0)"))
    out.append(_fig5(ssgpc))
    out += _closed_loop_gain(gpc, ssgpc, kw, ky)
    s1 = ssgpc(1.0)
    cf = s1.factorization
    out.append(_printed("eqs 46-47", "N = 0.8 z^-1/T, D = (1 - 0.9 z^-1)/T, T = 1 - 0.8459 z^-1: "
                        "numerator of N, z^-1 coefficient of D's numerator, pole of T",
                        [("0.8", np.trim_zeros(cf.N.num, "f")[0], "exact"), ("-0.9", cf.D.num[1], "exact"),
                         ("0.8459", -cf.T_cl[1])]))
    out.append(_printed("eqs 48-50", "X = F_p, Y = 1 + z^-1 S_p (S_p = 0), K(z^-1)",
                        [("0.0677", cf.X[0]), ("1", cf.Y[0], "exact"),
                         ("0", cf.Y[1] if cf.Y.size > 1 else 0.0, "exact"),
                         ("0.1927", s1.K_poly[0])]))
    out.append(_printed("eq 51", "Youla parameter U / alpha", [("-0.1043", s1.youla_parameter(1.0))]))
    # eq 52: coefficients are affine in alpha; their value at 0 and their slope
    R0, S0, T0 = ssgpc(0.0).controller_polynomials()
    R1, S1, _ = s1.controller_polynomials()
    out.append(_printed("eq 52", "extended law: 0.1927 (1 - 0.8459 z^-1) w; 1 - (0.8459 - 0.0834 alpha) z^-1; "
                        "(0.0677 - 0.1043 alpha) - (0.0572 - 0.0939 alpha) z^-1",
                        [("0.1927", T0[0]), ("0.8459", -T0[1] / T0[0]), ("0.8459", -R0[1]),
                         ("0.0834", R1[1] - R0[1]), ("0.0677", S0[0]), ("0.1043", S0[0] - S1[0]),
                         ("0.0572", -S0[1]), ("0.0939", S1[1] - S0[1])],
                        note="the alpha = 0 and alpha = 1 laws of StronglyStableGPC: constant parts and slopes"))
    num53, _ = ssgpc(0.0).open_loop()
    out.append(_printed("eq 53", "open loop of the extended law: numerator",
                        [("0.1541", np.trim_zeros(num53, "f")[0])]))
    out.append(Check(f"{SRC} eq 16", "s(1)", "1", "", num(s1.s, 12), "identity: 1e-12",
                     within(s1.s, 1.0, 1e-12)))
    out += _figures()
    return out


def _fig5(ssgpc):
    """Fig. 5: the level after the feedback cut with alpha = 0, the printed 1.542 once more."""
    from ..sim import LinearPlant, simulate
    from .common import built

    b = built("first_order_gpc.toml")
    res = simulate(LinearPlant(b.sysd), ssgpc(0.0), 1000, r=1.0, feedback_cut=500)
    y_end = float(res.y[-1, 0])
    _, _, gpc_kw, _ = first_order_design()
    R, _, T = gpc_kw.controller_polynomials()
    text, holds = _rounding_prediction(T[0] / R[0], float(b.sysd.dc_gain().ravel()[0]), "1.542")
    s0 = ssgpc(0.0).s
    text += f"; and the simulated level is s(0) of eq 16, {num(s0, 7)} (1e-12)"
    holds = holds and within(y_end, s0, 1e-12)
    return Check(f"{SRC} Fig. 5", "output after the feedback cut at step 500, set point 1 (alpha = 0)",
                 "settles at 1.542 (eq 45)", "", num(y_end, 7), "half a unit of the last printed digit",
                 within(y_end, 1.542, half_unit("1.542")), expect="explained",
                 note="simulate() with feedback_cut = 500 on the plant of first_order_gpc.toml",
                 prediction=text, prediction_holds=holds, group="1.542",
                 reading="Fig. 5: the simulated level after the cut")


def _closed_loop_gain(gpc, ssgpc, kw, ky):
    """Eqs 10/43: N(1)K(1) = 1; the extended law's pole inside the unit circle; alpha = 0 gives eq 42."""
    from ...control.polynomials import polyval

    out = []
    alphas = (0.0, 0.3, 0.7, 1.0)
    gains = []
    for a in alphas:
        n, d = ssgpc(a).closed_loop()
        gains.append(float(polyval(np.asarray(n)) / polyval(np.asarray(d))))
    n, d = gpc.closed_loop()
    g42 = float(polyval(np.asarray(n)) / polyval(np.asarray(d)))
    dev = max(abs(v - 1.0) for v in gains + [g42])
    out.append(Check(f"{SRC} eqs 10, 43", "steady gain N(1)K(1) of the closed loop, GPC of eq 42 and the extended law "
                     "for alpha = 0, 0.3, 0.7, 1", "1 (a compensator designed for constant set points)", "",
                     ", ".join(num(v, 12) for v in [g42] + gains), f"identity: {ROUNDING:g}", dev <= ROUNDING))
    poles = [float(-ssgpc(a).controller_polynomials()[0][1]) for a in alphas]
    printed = [0.8459 - 0.0834 * a for a in alphas]
    tol = half_unit("0.8459") + half_unit("0.0834")
    ok = all(abs(p) < 1 for p in poles) and all(within(p, q, tol) for p, q in zip(poles, printed))
    out.append(Check(f"{SRC} eq 52", "pole of the extended law 0.8459 - 0.0834 alpha, alpha = 0, 0.3, 0.7, 1: inside "
                     "the unit circle (a stable compensator: strong stability)",
                     "inside for every alpha shown (Fig. 6)",
                     ", ".join(f"{q:.4f}" for q in printed), ", ".join(num(p, 6) for p in poles),
                     "modulus < 1, and within the rounding of 0.8459 and 0.0834", ok))
    R0, S0, T0 = ssgpc(0.0).controller_polynomials()
    dev0 = float(max(np.max(np.abs(T0 - kw * R0)), np.max(np.abs(S0[:R0.size] - ky * R0))))
    out.append(Check(f"{SRC} eq 52 with alpha = 0", "the extended law at alpha = 0 against eq 42: T = Kw R, S = Ky R "
                     "(the common factor 1 - 0.8459 z^-1 cancels)", "alpha = 0 gives eq 42", "",
                     f"largest coefficient deviation {dev0:.1e}", f"identity: {ROUNDING:g}", dev0 <= ROUNDING))
    return out


#: The settled part of each half period after the cut of Fig. 6: its last 50 samples, 5 half periods.
SETTLED = tuple(slice(k + 50, k + 100) for k in range(500, 1000, 100))


def _fig6_level(r):
    levels = [float(np.mean(r.y[seg] * np.sign(r.w[seg]))) for seg in SETTLED]
    return float(np.mean(levels)), levels


def _batch_least_squares(r, a1, b0, Gamma0=10.0, nominal=0.8):
    """The regularised least-squares estimate over the run's own data: what RLS with forgetting 1 computes (eq 58)."""
    psi = np.column_stack([-r.y[:-1], r.u[:-1]])
    theta0 = nominal * np.array([a1, b0])
    info = np.eye(2) / Gamma0 + psi.T @ psi
    return np.linalg.solve(info, theta0 / Gamma0 + psi.T @ r.y[1:])


#: The readings of the noise of Figs 6-7: (key, text); the first is the one the text supports (section 5:
#: "the output has a white noise of mean 0 and variance 0.1^2 mixed into it").
NOISE_READINGS = (("measurement", "noise mixed into the output, as section 5 says (y = z^-1 B/A u + xi)"),
                  ("equation", "noise in the equation (A y = z^-1 B u + xi), the CARIMA-style reading"))


def _figures():
    """Fig. 6 (alpha = 1 after the cut) and Fig. 7 (the estimates), under each reading of the noise."""
    from .common import built

    from ...control import ClarkeGPC

    b = built("first_order_gpc.toml")
    g_true = float(b.sysd.dc_gain().ravel()[0])
    A, B = ClarkeGPC.polynomials_from_lti(b.sysd)
    plant = dict(a1=float(A[1]), b0=float(np.trim_zeros(np.asarray(B), "f")[0]))     # eq 41, from the model
    fig6, fig7 = [], []
    sig, n = 0.1, 250
    for key, text in NOISE_READINGS:
        r = strong_stability_experiment(1.0, noise=key, **plant)
        level, levels = _fig6_level(r)
        if key == "equation":
            # standard error of a mean of the AR(1) noise xi/A (pole 0.9), blocks of 50
            a = 0.9
            se = sig / math.sqrt(1 - a * a) * math.sqrt((1 + a) / (1 - a) / n)
            rule = f"95 % CI of the mean of {n} samples of the AR(1) noise (pole 0.9, std 0.1)"
        else:
            se = sig / math.sqrt(n)
            rule = f"95 % CI of the mean of {n} samples of the white output noise (std 0.1)"
        ci = Z95 * se
        kw = dict(note="strong_stability_experiment(1.0), seed 0; per half period "
                       + ", ".join(num(v, 3) for v in levels))
        if not within(level, 1.0, ci):
            # the level the inputs give on the true plant: the controller's bias, not the noise
            u_level = float(np.mean([np.mean(r.u[seg] * np.sign(r.w[seg])) for seg in SETTLED]))
            pred = g_true * u_level
            kw = dict(expect="not reproduced",
                      note="the identified model's gain is off (the estimates are biased by the output noise, "
                           "next row), so the open loop with alpha = 1 tracks the identified model, not the plant; "
                           "the other reading (sub-row) passes only with its wider CI",
                      prediction=f"the level the run's own inputs give on the true plant, B(1)/A(1) x mean u = "
                                 f"{num(pred, 4)}, within the CI", prediction_holds=within(level, pred, ci))
        fig6.append(Check(f"{SRC} Fig. 6", "alpha = 1: output level / set point after the cut (last 50 samples of each "
                          "half period, 5 half periods)", "tracks the set point (s(1) = 1)", "",
                          f"{num(level, 4)} [95 % CI ±{num(ci, 2)}]", f"{rule}: ±{num(ci, 2)}",
                          within(level, 1.0, ci), group="fig6", reading=text, **kw))
        psi = np.column_stack([-r.y[:-1], r.u[:-1]])
        se_th = sig * np.sqrt(np.diag(np.linalg.inv(psi.T @ psi)))
        est = r.estimates[-1]
        ok = all(within(e, t, Z95 * s) for e, t, s in zip(est, (-0.9, 0.8), se_th))
        kw = dict(note="strong_stability_experiment(1.0), seed 0 (Γ(0) = 10 I, nominal 0.8 x true)")
        if not ok:
            batch = _batch_least_squares(r, **plant)
            kw = dict(expect="not reproduced",
                      note="with the noise in the output, the regressor -y(t-1) carries the noise and least squares "
                           "is biased (errors in variables): b0 converges to about 1, not 0.8; the equation-noise "
                           "reading (sub-row) gives the printed convergence",
                      prediction=f"the batch regularised least-squares estimate over the run's own data "
                                 f"(Γ(0)^-1 + ΨᵀΨ)^-1 (Γ(0)^-1 θ(0) + Ψᵀy) = {num(batch[0], 5)}, {num(batch[1], 5)} "
                                 f"(1e-6)", prediction_holds=bool(np.max(np.abs(batch - est)) <= 1e-6))
        fig7.append(Check(f"{SRC} Fig. 7", "alpha = 1: identified a1, b0 at step 1000",
                          "converge to the true -0.9, 0.8", "",
                          f"{num(est[0], 5)} [±{num(Z95 * se_th[0], 2)}], {num(est[1], 4)} [±{num(Z95 * se_th[1], 2)}]",
                          "95 % CI: the least-squares standard errors from the printed noise std 0.1 and the run's "
                          "regressors", ok, group="fig7", reading=text, **kw))
    # Fig. 6's other curves: alpha = 0, 0.3, 0.7 after the cut, under the text's reading of the noise
    levels = []
    for a in (0.0, 0.3, 0.7):
        levels.append(_fig6_level(strong_stability_experiment(a, noise=NOISE_READINGS[0][0], **plant))[0])
    ci = Z95 * sig / math.sqrt(n)
    ok = all(abs(v - 1.0) > ci for v in levels) and levels[0] > levels[1] > levels[2] > 1.0
    others = Check(f"{SRC} Fig. 6", "alpha = 0 / 0.3 / 0.7: output level / set point after the cut",
                   "shown beside alpha = 1, which alone tracks the set point open loop", "",
                   " / ".join(num(v, 4) for v in levels), f"each outside 1 ± the 95 % CI (±{num(ci, 2)}), falling "
                   "towards 1 as alpha grows (s(alpha) of eq 16)", ok, reading=NOISE_READINGS[0][1],
                   note="strong_stability_experiment(alpha), seed 0")
    return fig6 + [others] + fig7


# ------------------------------------------------------------------ Figs 5-7

def square_wave(t, period=200, amplitude=1.0):
    """+amplitude for the first half of each period, -amplitude for the second (Yanou et al., Fig. 6).

    Parameters
    ----------
    t : int or array_like of int
        Sample index.
    period : int, optional
        Period in samples (200 in the paper).
    amplitude : float, optional

    Returns
    -------
    float or ndarray
    """
    if isinstance(period, (bool, np.bool_)) or not isinstance(period, (int, np.integer)) or period < 2:
        raise DimensionError(f"period must be an integer >= 2, got {period!r}")
    t = np.asarray(t)
    out = np.where((t % period) < period // 2, 1.0, -1.0) * float(amplitude)
    return float(out) if out.ndim == 0 else out


class StrongStabilityRun(NamedTuple):
    """Trajectories of :func:`strong_stability_experiment`, one entry per sample.

    Attributes
    ----------
    t : ndarray, shape (steps,)
        Sample index.
    y : ndarray
        Measured output.
    u : ndarray
        Input.
    w : ndarray
        Set point.
    estimates : ndarray, shape (steps, 2)
        θ̂(t) = [â_1(t), b̂_0(t)] after the update at t (Fig. 7; true values -0.9, 0.8).
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    w: np.ndarray
    estimates: np.ndarray


def strong_stability_experiment(alpha, steps=1000, seed=0, *, cut=500, noise_std=0.1, noise="equation",
                       period=200, amplitude=1.0, setpoint=None, a1=-0.9, b0=0.8, nominal=0.8,
                       lam=10.0, Gamma0=10.0, forgetting=1.0, identify=True, adapt_after_cut=True):
    """The self-tuning simulation of Yanou et al., Figs 6-7.

    Plant A y = z^-1 B u with A = 1 + a1 z^-1, B = b0 (eq 41), zero initial
    state; :class:`SelfTuningGPC` with N1 = N2 = Nu = 1, λ = 10,
    Γ(0) = 10 I and nominal parameters ``nominal`` × true; the set point a
    square wave (:func:`square_wave`); the feedback cut from sample ``cut``
    on.  The noise is ξ = ``noise_std`` × ``numpy.random.default_rng(seed)
    .standard_normal(steps)``, ξ(k) entering at sample k.  See the module
    docstring of :mod:`mpcgen.control.strong_stability` for the readings of the text made here.

    Fig. 5 (the GPC of section 4.1 with a known model, set point 1, no
    self-tuning) is ``strong_stability_experiment(0.0, nominal=1.0, identify=False,
    noise_std=0.0, setpoint=1.0)``.

    Parameters
    ----------
    alpha : float
        α of eq 51 (the paper shows 0, 0.3, 0.7, 1).
    steps : int, optional
        Number of samples (1000).
    seed : int, optional
        Seed of the noise (numpy ``default_rng``); the same seed gives the same
        noise sequence for every α.
    cut : int or None, optional
        First sample without feedback (500); None: never cut.
    noise_std : float, optional
        Standard deviation of the white noise ξ (0.1).
    noise : {"equation", "measurement"}, optional
        ``"equation"``: A y = z^-1 B u + ξ (default); ``"measurement"``: the
        measured output is A^-1 z^-1 B u + ξ.
    period, amplitude : optional
        Of the square wave (200, 1).
    setpoint : float or array_like, optional
        A constant set point or one value per sample instead of the square wave.
    a1, b0 : float, optional
        The true plant (-0.9, 0.8).
    nominal : float, optional
        θ̂(0) = nominal × [a1, b0] (0.8).
    lam, Gamma0, forgetting : optional
        λ, Γ(0) and the forgetting factor.
    identify : bool, optional
        Whether the parameters are identified at all (True); False keeps the
        law designed from the nominal model.
    adapt_after_cut : bool, optional
        Whether the identifier keeps adapting after the cut (True).

    Returns
    -------
    StrongStabilityRun
        (t, y, u, w, estimates).
    """
    if isinstance(steps, (bool, np.bool_)) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise DimensionError(f"steps must be a positive integer, got {steps!r}")
    if noise not in ("equation", "measurement"):
        raise DimensionError(f"noise must be 'equation' or 'measurement', got {noise!r}")
    noise_std = float(noise_std)
    if not math.isfinite(noise_std) or noise_std < 0:
        raise DimensionError(f"noise_std must be a finite number >= 0, got {noise_std!r}")
    if cut is not None and (isinstance(cut, (bool, np.bool_)) or not isinstance(cut, (int, np.integer))):
        raise DimensionError(f"cut must be an integer sample index or None, got {cut!r}")
    ctrl = SelfTuningGPC([1.0, nominal * a1], [nominal * b0], lam=lam, alpha=alpha, Gamma0=Gamma0,
                         forgetting=forgetting)
    rng = np.random.default_rng(seed)
    xi = noise_std * rng.standard_normal(steps)
    t = np.arange(steps)
    if setpoint is None:
        w = np.asarray(square_wave(t, period, amplitude), dtype=float)
    else:
        w = np.asarray(setpoint, dtype=float).reshape(-1)
        if w.size == 1:
            w = np.full(steps, float(w[0]))
        if w.size < steps or not np.all(np.isfinite(w[:steps])):
            raise DimensionError(f"setpoint must be a finite number or at least {steps} finite values, "
                                 f"got {w.size} values")
        w = w[:steps].copy()
    ctrl.adapt = bool(identify)
    y = np.zeros(steps)
    u = np.zeros(steps)
    est = np.zeros((steps, 2))
    x = 0.0        # noise-free output of the plant (measurement noise) or y itself (equation noise)
    u_prev = 0.0
    for k in range(steps):
        if k:
            x = -a1 * x + b0 * u_prev + (xi[k] if noise == "equation" else 0.0)
        elif noise == "equation":
            x = xi[0]
        y[k] = x + (xi[k] if noise == "measurement" else 0.0)
        cut_now = cut is not None and k >= cut
        if cut_now and not adapt_after_cut:
            ctrl.adapt = False       # frozen at the cut
        u[k] = ctrl.step(y[k], w[k], feedback=not cut_now)[0]
        est[k] = ctrl.theta
        u_prev = u[k]
    return StrongStabilityRun(t, y, u, w, est)
