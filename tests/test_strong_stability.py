"""Tests of mpcgen.control.strong_stability: strong stability rate and the self-tuning GPC (Yanou et al.).

Numbers quoted from the paper (Yanou, Minami, Matsuno, /work/shared/seeds/001_*.txt):

* section 4.1: plant y = 0.8 z^-1/(1 - 0.9 z^-1) u (eq 41), GPC with
  N1 = N2 = Nu = 1, λ = 10; u = 0.1927 w - 0.0677 y (eq 42), closed loop
  y = 0.1541 z^-1/(1 - 0.8459 z^-1) w (eq 43), with the feedback cut
  y = 0.1542 z^-1/(1 - 0.9 z^-1) w and gain 1.542 (eq 45; exact 0.154135 and
  1.541353, the printed values come from the rounded 0.1927);
* section 4.2: N = 0.8 z^-1/(1 - 0.8459 z^-1) (eq 46),
  D = (1 - 0.9 z^-1)/(1 - 0.8459 z^-1) (eq 47), X = 0.0677 (eq 48), Y = 1
  (eq 49), K = 0.1927 (eq 50), U = -0.1043 α (eq 51), the extended law
  (eq 52) with 0.8459 - 0.0834 α, 0.0677 - 0.1043 α, 0.0572 - 0.0939 α,
  0.1927 (1 - 0.8459 z^-1), the open loop (eqs 53-54); RLS eqs 55-59 with
  Γ(0) = 10 I, nominal 0.8 × true; square wave of period 200 and amplitude 1,
  noise of variance 0.1², feedback cut at step 500, α ∈ {0, 0.3, 0.7, 1}
  (Figs 6-7);
* section 3: s(α) = 1/(α X(1) N(1) + Y(1) D(1)) (eq 16), s(1) = 1.
"""

import importlib
import inspect
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import mpcgen
from mpcgen.app.reproduce import StrongStabilityRun, square_wave, strong_stability_experiment
from mpcgen.control.clarke import ClarkeGPC
from mpcgen.control.polynomials import ControllerPolynomials
from mpcgen.control.strong_stability import (
    CoprimeFactorization,
    RationalFunction,
    SelfTuningGPC,
    StronglyStableGPC,
    coprime_factorization,
    extended_law,
    strongly_stable_gpc,
)
from mpcgen.errors import DimensionError, GPCDesignError, LTIError, MpcgenError
from mpcgen.app.sim import LinearPlant, simulate

A001 = [1.0, -0.9]          # eq 41
B001 = [0.8]
ALPHAS = [0.0, 0.3, 0.7, 1.0]  # Fig. 6
FP = 0.72 / 10.64           # F_p = r_0 F_1/(r_0² + λ), eq 32
TCL1 = 0.9 - 0.8 * FP       # 0.845865: T_cl = 1 - TCL1 z^-1 (eq 43)
XN = FP * 0.8 / (1 - TCL1)  # X(1) N(1)
S_EXACT = {0.0: 1.541353, 0.3: 1.326003, 0.7: 1.117775, 1.0: 1.0}


def assert_poly_close(p, q, atol):
    """Coefficient arrays equal up to trailing zeros."""
    n = max(len(p), len(q))
    np.testing.assert_allclose(np.pad(p, (0, n - len(p))), np.pad(q, (0, n - len(q))), atol=atol)


def ssgpc(alpha, A=A001, B=B001, lam=10.0, N1=1, N2=1, Nu=1):
    return StronglyStableGPC(A, B, N1, N2, Nu, lam, alpha)


def plant001():
    """x+ = 0.9 x + 0.8 u, y = x: y = 0.8 z^-1/(1 - 0.9 z^-1) u (eq 41)."""
    return LinearPlant(mpcgen.DiscreteLTI([[0.9]], [[0.8]], [[1.0]], Ts=1.0))


def half_period_means(y, w, start, period=200, last=50):
    """Sign-corrected means y/w over the last ``last`` samples of each half period from ``start`` on."""
    half = period // 2
    out = []
    k = start
    while k + half <= y.size:
        seg = slice(k + half - last, k + half)
        out.append(np.mean(y[seg] / w[seg]))
        k += half
    return np.array(out)


def noise_response(steps, seed, cut=500):
    """n = ξ/A after the cut, from n(cut - 1) = 0: what the seeded equation noise adds to y there.

    After the cut the law does not see y, so y - n is the response of the
    plant to u alone (u still depends on the noise through the estimates).
    """
    xi = 0.1 * np.random.default_rng(seed).standard_normal(steps)  # as strong_stability_experiment documents
    n = np.zeros(steps)
    for k in range(cut, steps):
        n[k] = 0.9 * n[k - 1] + xi[k]
    return n


def ar1_mean_std(phi, sigma, n):
    """Standard deviation of the mean of n consecutive samples of a stationary AR(1) process."""
    var = sigma ** 2 / (1 - phi ** 2)
    lags = np.arange(1, n)
    return math.sqrt(var / n * (1 + 2 * np.sum((1 - lags / n) * phi ** lags)))


# ---------------------------------------------------------------- eqs 46-51

def test_coprime_factors_eqs_46_to_49():
    g = ssgpc(1.0)
    assert isinstance(g.factorization, CoprimeFactorization)
    np.testing.assert_allclose(g.T_cl, [1.0, -TCL1], atol=1e-15)
    assert round(-g.T_cl[1], 4) == 0.8459  # eqs 43, 46, 47
    np.testing.assert_allclose(g.N.num, [0.0, 0.8])
    np.testing.assert_allclose(g.N.den, g.T_cl)
    np.testing.assert_allclose(g.D.num, [1.0, -0.9])
    np.testing.assert_allclose(g.D.den, g.T_cl)
    assert g.X == pytest.approx([0.0676692], abs=5e-8) and round(g.X[0], 4) == 0.0677  # eq 48
    np.testing.assert_allclose(g.Y, [1.0])                                             # eq 49
    assert g.N.value() == pytest.approx(5.190244, abs=5e-7)
    assert g.D.value() == pytest.approx(0.648780, abs=5e-7)
    assert g.bezout_residual() < 1e-15  # eq 2
    assert isinstance(g.N, RationalFunction)
    assert g.N.poles() == pytest.approx([TCL1])


def test_K_eq50_and_youla_eq51():
    g = ssgpc(1.0)
    np.testing.assert_allclose(g.K_poly, [0.192669], atol=5e-7)
    assert round(g.K_poly[0], 4) == 0.1927           # eq 50
    assert g.gpc.K == pytest.approx(0.125)           # eq 35: A(1)/B(1)
    for a in [-1.0, 0.0, 0.3, 0.7, 1.0, 2.5]:
        U = ssgpc(a).U
        assert U == pytest.approx(-0.104302 * a, abs=5e-7 * max(1, abs(a)))  # eq 51
        assert U == pytest.approx(-a * g.X[0] / g.D.value(), rel=1e-14, abs=1e-15)
    assert round(g.youla_parameter(1.0), 4) == -0.1043
    assert g.youla_parameter(0.5) == pytest.approx(0.5 * g.U)


@pytest.mark.parametrize("alpha", ALPHAS + [-1.0, 3.0])
def test_extended_law_eq52(alpha):
    """u = 0.1927 (1 - 0.8459 z^-1)/(1 - (0.8459 - 0.0834 α) z^-1) w
    - ((0.0677 - 0.1043 α) - (0.0572 - 0.0939 α) z^-1)/(1 - (0.8459 - 0.0834 α) z^-1) y."""
    R, S, T = ssgpc(alpha).controller_polynomials()
    c = 0.8 * FP / (0.1 / (1 - TCL1))
    np.testing.assert_allclose(R, [1.0, -(TCL1 - c * alpha)], atol=1e-15)
    np.testing.assert_allclose(S, [FP - c / 0.8 * alpha, -(FP * TCL1 - 0.9 / 0.8 * c * alpha)], atol=1e-15)
    np.testing.assert_allclose(T, [FP + 0.125, -(FP + 0.125) * TCL1], atol=1e-15)


def test_extended_law_eq52_printed_coefficients():
    """Each printed 4-digit coefficient of eq 52 is the rounded exact one."""
    R0, S0, T0 = ssgpc(0.0).controller_polynomials()
    R1, S1, T1 = ssgpc(1.0).controller_polynomials()
    assert round(-R0[1], 4) == 0.8459 and round(R1[1] - R0[1], 4) == 0.0834
    assert round(S0[0], 4) == 0.0677 and round(S0[0] - S1[0], 4) == 0.1043
    assert round(-S0[1], 4) == 0.0572 and round(S1[1] - S0[1], 4) == 0.0939
    assert round(T0[0], 4) == 0.1927 and round(-T0[1] / T0[0], 4) == 0.8459
    np.testing.assert_array_equal(T0, T1)  # the w term does not depend on α
    # exact values to 6 digits (module docstring)
    assert R1[1] - R0[1] == pytest.approx(0.0834417, abs=5e-8)
    assert -S0[1] == pytest.approx(0.0572390, abs=5e-8)
    assert S1[1] - S0[1] == pytest.approx(0.0938719, abs=5e-8)


def test_alpha_zero_is_the_gpc_eq42():
    """α = 0: the extended law is eq 42 times T_cl/T_cl."""
    g = ssgpc(0.0)
    R, S, T = g.gpc.controller_polynomials()
    Re, Se, Te = g.controller_polynomials()
    np.testing.assert_allclose(Re, np.convolve(R, g.T_cl), atol=1e-15)
    np.testing.assert_allclose(Se, np.convolve(S, g.T_cl), atol=1e-15)
    np.testing.assert_allclose(Te, np.convolve(T, g.T_cl), atol=1e-15)
    assert g.U == 0.0 and g.s == pytest.approx(g.gpc.open_loop_gain(), rel=1e-13)


def test_free_functions_agree_with_the_class():
    g = ssgpc(0.7)
    law = g.gpc.controller_polynomials()
    cf = coprime_factorization(A001, B001, law.R, law.S)
    np.testing.assert_allclose(cf.T_cl, g.T_cl)
    ext = extended_law(A001, B001, law, g.U)
    assert isinstance(ext, ControllerPolynomials)
    for p, q in zip(ext, g.controller_polynomials()):
        np.testing.assert_allclose(p, q, atol=1e-15)


# ---------------------------------------------------------------- closed loop, controller, s(α)

@pytest.mark.parametrize("alpha", ALPHAS + [-1.5, 5.0])
def test_closed_loop_independent_of_alpha_eq10_43(alpha):
    g = ssgpc(alpha)
    num_u, den_u = g.closed_loop_polynomials()
    np.testing.assert_allclose(den_u, np.convolve(g.T_cl, g.T_cl), atol=1e-15)  # A R_e + z^-1 B S_e = T_cl²
    num, den = g.closed_loop()
    gnum, gden = g.gpc.closed_loop()
    np.testing.assert_allclose(num, gnum, atol=1e-14)
    np.testing.assert_allclose(den, gden, atol=1e-14)
    np.testing.assert_allclose(num, [0.0, 0.8 * (FP + 0.125)], atol=1e-14)
    assert round(num[1], 4) == 0.1541 and round(-den[1], 4) == 0.8459  # eq 43
    assert g.closed_loop_gain() == pytest.approx(1.0, abs=1e-14)


def test_closed_loop_simulation_independent_of_alpha():
    """Before any cut the responses to the same set point coincide for every α (eq 10)."""
    r = square_wave(np.arange(400))
    ys = [simulate(plant001(), ssgpc(a), 400, r=r).y[:, 0] for a in ALPHAS]
    for y in ys[1:]:
        np.testing.assert_allclose(y, ys[0], atol=1e-12)
    assert ys[0][99] == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_controller_stable_for_the_papers_alphas(alpha):
    g = ssgpc(alpha)
    poles = g.controller_poles()
    assert poles == pytest.approx([TCL1 - 0.0834417 * alpha], abs=5e-8)
    assert g.is_controller_stable() and g.is_strongly_stable()


def test_controller_stability_interval():
    """Pole 0.845865 - 0.0834417 α: stable for -1.84722 < α < 22.1216."""
    c = 0.8 * FP / (0.1 / (1 - TCL1))
    lo, hi = (TCL1 - 1) / c, (TCL1 + 1) / c
    assert lo == pytest.approx(-1.847222, abs=5e-7) and hi == pytest.approx(22.121612, abs=5e-6)
    assert ssgpc(lo + 1e-3).is_controller_stable() and not ssgpc(lo - 1e-3).is_controller_stable()
    assert ssgpc(hi - 1e-3).is_controller_stable() and not ssgpc(hi + 1e-3).is_controller_stable()
    assert not ssgpc(hi + 1e-3).is_strongly_stable()


@pytest.mark.parametrize("alpha", ALPHAS)
def test_strong_stability_rate_eq16(alpha):
    g = ssgpc(alpha)
    assert g.s == pytest.approx(S_EXACT[alpha], abs=5e-7)
    assert g.s == pytest.approx(1.0 / (alpha * g.X[0] * g.N.value() + g.Y[0] * g.D.value()), rel=1e-14)
    assert g.s == pytest.approx(1.0 / (1.0 - (1.0 - alpha) * XN), rel=1e-13)
    assert g.open_loop_gain() == pytest.approx(g.s, rel=1e-12)  # the rate is the open-loop gain
    assert g.alpha_for_rate(g.s) == pytest.approx(alpha, abs=1e-12)
    assert ssgpc(0.0).strong_stability_rate(alpha) == pytest.approx(g.s, rel=1e-14)


def test_s_of_1_is_1_and_s_of_0_is_eq45():
    assert ssgpc(1.0).s == pytest.approx(1.0, abs=1e-14)
    s0 = ssgpc(0.0).s
    assert s0 == pytest.approx(1.541353, abs=5e-7) and round(s0, 3) == 1.541
    # the printed 1.542 is the plant's gain B(1)/A(1) times the gain of eq 42 rounded to its printed 0.1927
    gpc = ClarkeGPC(A001, B001, 1, 1, 1, 10.0, integrate=False)
    law = gpc.controller_polynomials()
    kw = law.T[0] / law.R[0]
    assert round(kw, 4) == 0.1927
    assert gpc.open_loop_gain() == pytest.approx(s0, rel=1e-12)
    assert round(gpc.open_loop_gain() / kw * round(kw, 4), 3) == 1.542


@pytest.mark.parametrize("alpha", ALPHAS)
def test_open_loop_eqs_53_54(alpha):
    """y = 0.1541 z^-1 (1 - 0.8459 z^-1)/((1 - 0.9 z^-1)(1 - (0.8459 - 0.0834 α) z^-1)) w."""
    num, den = ssgpc(alpha).open_loop()
    k = 0.8 * (FP + 0.125)
    np.testing.assert_allclose(num, [0.0, k, -k * TCL1], atol=1e-14)
    np.testing.assert_allclose(den, np.convolve([1, -0.9], [1, -(TCL1 - 0.0834416869 * alpha)]), atol=1e-9)
    assert round(k, 4) == 0.1541  # eq 53 prints the exact 0.1541 (eq 45's 0.1542 is the rounding slip)


def test_fig5_feedback_cut_in_simulate():
    """Set point 1, cut at 500 (Fig. 5): y → 1 before the cut, → s(α) after it (1.5414 for α = 0)."""
    for alpha in ALPHAS:
        res = simulate(plant001(), ssgpc(alpha), 1000, r=1.0, feedback_cut=500)
        y = res.y[:, 0]
        assert y[499] == pytest.approx(1.0, abs=1e-9)
        assert y[-1] == pytest.approx(S_EXACT[alpha], abs=1e-6)
    u = simulate(plant001(), ssgpc(0.0), 1000, r=1.0, feedback_cut=500).u[:, 0]
    assert u[0] == pytest.approx(0.192669, abs=5e-7) and u[600] == pytest.approx(0.192669, abs=5e-7)  # eq 44
    fig5 = strong_stability_experiment(0.0, nominal=1.0, identify=False, noise_std=0.0, setpoint=1.0)
    np.testing.assert_allclose(fig5.y, simulate(plant001(), ssgpc(0.0), 1000, r=1.0, feedback_cut=500).y[:, 0],
                               atol=1e-12)


def test_step_is_the_difference_equation_of_eq52():
    g = ssgpc(0.7)
    R, S, T = g.controller_polynomials()
    rng = np.random.default_rng(1)
    y, w = rng.standard_normal(30), rng.standard_normal(30)
    u = np.zeros(30)
    g.reset()
    for t in range(30):
        ref = T[0] * w[t] + T[1] * (w[t - 1] if t else 0) - S[0] * y[t] - S[1] * (y[t - 1] if t else 0) \
            - R[1] * (u[t - 1] if t else 0)
        u[t] = g.step(np.array([y[t]]), np.array([[w[t]]]))[0]
        assert u[t] == pytest.approx(ref, abs=1e-14)


def test_constructors_and_factory():
    g1 = ssgpc(0.3)
    g2 = StronglyStableGPC.from_gpc(ClarkeGPC(A001, B001, 1, 1, 1, 10.0, integrate=False), 0.3)
    g3 = StronglyStableGPC.from_lti(plant001().sys, 1, 1, 1, 10.0, 0.3)
    g4 = strongly_stable_gpc(A001, B001, 1, 1, 1, 10.0, 0.3)
    g5 = ssgpc(1.0).with_alpha(0.3)
    for g in (g2, g3, g4, g5):
        for p, q in zip(g.controller_polynomials(), g1.controller_polynomials()):
            np.testing.assert_allclose(p, q, atol=1e-14)
    assert g1.measures == "output" and g1.horizon == 0
    assert "alpha=0.3" in repr(g1) and "s=1.326" in repr(g1)


def test_higher_order_plant_and_horizons():
    """The construction is general: a second-order plant with N2 = 6, Nu = 2."""
    A, B = [1.0, -1.5, 0.7], [1.0, 0.5]
    for alpha in [0.0, 0.5, 1.0]:
        g = StronglyStableGPC(A, B, 1, 6, 2, 1.0, alpha)
        num_u, den_u = g.closed_loop_polynomials()
        np.testing.assert_allclose(den_u, np.convolve(g.T_cl, g.T_cl), atol=1e-12)
        num, den = g.closed_loop()
        gnum, gden = g.gpc.closed_loop()
        np.testing.assert_allclose(num, gnum, atol=1e-12)
        np.testing.assert_allclose(den, gden, atol=1e-12)
        assert g.open_loop_gain() == pytest.approx(g.s, rel=1e-10)
        plant = LinearPlant(mpcgen.tf_to_ss([1.0, 0.5], [1.0, -1.5, 0.7], Ts=1.0))  # (z + 0.5)/(z² - 1.5 z + 0.7)
        res = simulate(plant, g, 400, r=1.0, feedback_cut=200)
        assert res.y[199, 0] == pytest.approx(1.0, abs=1e-6)
        assert res.y[-1, 0] == pytest.approx(g.s, abs=1e-6)
    assert StronglyStableGPC(A, B, 1, 6, 2, 1.0, 1.0).s == pytest.approx(1.0)


# ---------------------------------------------------------------- hypothesis

@settings(max_examples=150, deadline=None)
@given(a=st.floats(-0.95, 0.95, exclude_min=True, exclude_max=True), b=st.floats(0.2, 2.0),
       lam=st.floats(0.1, 50.0), alpha=st.floats(-2.0, 3.0))
def test_property_first_order_closed_loop_independent_of_alpha(a, b, lam, alpha):
    """Random stable first-order plants: the closed loop does not depend on α and s(1) = 1."""
    A = [1.0, a]
    g = StronglyStableGPC(A, [b], 1, 1, 1, lam, alpha)
    g0 = StronglyStableGPC(A, [b], 1, 1, 1, lam, 0.0)
    num, den = g.closed_loop()
    num0, den0 = g0.closed_loop()
    assert_poly_close(num, num0, 1e-12)
    assert_poly_close(den, den0, 1e-12)
    _, den_u = g.closed_loop_polynomials()
    assert_poly_close(den_u, np.convolve(g.T_cl, g.T_cl), 1e-12)
    assert g.closed_loop_gain() == pytest.approx(1.0, rel=1e-10)
    assert g.strong_stability_rate(1.0) == pytest.approx(1.0, rel=1e-12)
    assert g.with_alpha(1.0).open_loop_gain() == pytest.approx(1.0, rel=1e-9)
    assert g.open_loop_gain() == pytest.approx(g.s, rel=1e-9)
    assert g0.s == pytest.approx(g0.gpc.open_loop_gain(), rel=1e-10)
    assert g.bezout_residual() < 1e-12


@settings(max_examples=60, deadline=None)
@given(a=st.floats(-0.95, 0.95), b=st.floats(0.2, 2.0), lam=st.floats(0.1, 50.0),
       N2=st.integers(1, 5), data=st.data(), alpha=st.floats(-1.0, 2.0))
def test_property_horizons(a, b, lam, N2, data, alpha):
    Nu = data.draw(st.integers(1, N2))
    try:
        g = StronglyStableGPC([1.0, a], [b], 1, N2, Nu, lam, alpha)
    except GPCDesignError:
        assume(False)
    num, den = g.closed_loop()
    gnum, gden = g.gpc.closed_loop()
    assert_poly_close(num, gnum, 1e-11)
    assert_poly_close(den, gden, 1e-11)
    assert g.strong_stability_rate(1.0) == pytest.approx(1.0, rel=1e-12)
    assert g.open_loop_gain() == pytest.approx(g.s, rel=1e-9)


# ---------------------------------------------------------------- self-tuning (Figs 6-7)

LONG = 5000  # the first 1000 samples are the paper's run (same noise prefix)


@pytest.fixture(scope="module")
def runs():
    return {a: strong_stability_experiment(a, steps=LONG, seed=0) for a in ALPHAS}


@pytest.fixture(scope="module")
def clean_runs():
    return {a: strong_stability_experiment(a, steps=1000, noise_std=0.0) for a in ALPHAS}


def test_experiment_result_shape(runs):
    res = strong_stability_experiment(1.0)
    assert isinstance(res, StrongStabilityRun)
    t, y, u, w, est = res
    assert t.shape == y.shape == u.shape == w.shape == (1000,) and est.shape == (1000, 2)
    np.testing.assert_array_equal(w[:100], 1.0)
    np.testing.assert_array_equal(w[100:200], -1.0)
    # the 1000-step run is the prefix of the long one
    np.testing.assert_allclose(runs[1.0].y[:1000], y, atol=1e-12)
    # nominal 0.8 × true as the starting point
    r0 = strong_stability_experiment(1.0, steps=1, noise_std=0.0)
    np.testing.assert_allclose(r0.estimates[0], [-0.72, 0.64])


@pytest.mark.parametrize("alpha", ALPHAS)
def test_fig7_estimates_converge(runs, alpha):
    """â_1 → -0.9 and b̂_0 → 0.8 (paper's sign convention A = 1 + a_1 z^-1, eq 18)."""
    est = runs[alpha].estimates
    err0 = np.abs(np.array([-0.72, 0.64]) - [-0.9, 0.8])
    for k, tol in [(999, (0.01, 0.06)), (LONG - 1, (0.006, 0.03))]:
        assert abs(est[k, 0] + 0.9) < tol[0]
        assert abs(est[k, 1] - 0.8) < tol[1]
    assert np.all(np.abs(est[-1] - [-0.9, 0.8]) < err0 / 5)


def test_fig7_noise_free_estimates_converge(clean_runs):
    est = clean_runs[1.0].estimates
    assert np.abs(est[499] - [-0.9, 0.8]).max() < 0.01
    long = strong_stability_experiment(1.0, steps=4000, noise_std=0.0).estimates
    assert np.abs(long[-1] - [-0.9, 0.8]).max() < 2e-3


@pytest.mark.parametrize("alpha", ALPHAS)
def test_fig6_noise_free_settles_at_s_alpha(clean_runs, alpha):
    r = clean_runs[alpha]
    before = half_period_means(r.y[:500], r.w[:500], 0)
    np.testing.assert_allclose(before[1:], 1.0, atol=0.01)          # closed loop tracks
    after = half_period_means(r.y, r.w, 500)
    np.testing.assert_allclose(after, S_EXACT[alpha], atol=0.01)     # open loop: s(α) w


@pytest.mark.parametrize("alpha", ALPHAS)
def test_fig6_settles_at_s_alpha_with_noise(runs, alpha):
    """Each half period after the cut: the mean of its last 50 samples is s(α) w.

    The equation noise ξ/A is AR(1) with pole 0.9, so the mean of 50 samples has
    a standard deviation of about 0.12; the tolerance is 4 of those plus 0.06 for
    the estimation error.  Removing the (known, seeded) noise response leaves
    only the estimation error; the mean over the 45 half periods of the long
    run separates neighbouring α.
    """
    r = runs[alpha]
    s = S_EXACT[alpha]
    sd = ar1_mean_std(0.9, 0.1, 50)
    assert 0.10 < sd < 0.14
    paper = half_period_means(r.y[:1000], r.w[:1000], 500)       # the paper's 5 half periods
    assert paper.size == 5
    np.testing.assert_allclose(paper, s, atol=4 * sd + 0.06)
    n = noise_response(LONG, 0)
    deterministic = half_period_means(r.y - n, r.w, 500)
    np.testing.assert_allclose(deterministic, s, atol=0.08)
    allmeans = half_period_means(r.y, r.w, 500)
    assert allmeans.size == 45
    assert np.mean(allmeans) == pytest.approx(s, abs=4 * sd / math.sqrt(45) + 0.03)


def test_fig6_alpha_1_tracks_and_alpha_0_keeps_the_offset(runs):
    """Paper's run (1000 samples): without the noise response, α = 1 settles at w, α = 0 at 1.5414 w."""
    n = noise_response(LONG, 0)
    det = {a: half_period_means(runs[a].y[:1000] - n[:1000], runs[a].w[:1000], 500) for a in ALPHAS}
    np.testing.assert_allclose(det[1.0], 1.0, atol=0.05)
    np.testing.assert_allclose(det[0.0], 1.5414, atol=0.06)
    for lo, hi in zip(ALPHAS[1:], ALPHAS[:-1]):     # s(0) > s(0.3) > s(0.7) > s(1), half period by half period
        assert np.all(det[lo] < det[hi])
        raw_lo = half_period_means(runs[lo].y[:1000], runs[lo].w[:1000], 500)
        raw_hi = half_period_means(runs[hi].y[:1000], runs[hi].w[:1000], 500)
        assert np.all(raw_lo < raw_hi)              # the same noise sequence for every α


def test_measurement_noise_reading_gives_biased_estimates():
    """With the noise on the measurement the estimates do not converge (module docstring)."""
    est = strong_stability_experiment(1.0, noise="measurement").estimates
    assert abs(est[-1, 1] - 0.8) > 0.1 and abs(est[-1, 0] + 0.9) > 0.02
    assert est[-1, 0] == pytest.approx(-0.87, abs=0.01) and est[-1, 1] == pytest.approx(1.0, abs=0.03)


def test_frozen_after_cut():
    r = strong_stability_experiment(0.3, adapt_after_cut=False)
    np.testing.assert_array_equal(r.estimates[500:], np.tile(r.estimates[499], (500, 1)))
    r2 = strong_stability_experiment(0.3, identify=False)
    np.testing.assert_allclose(r2.estimates, np.tile([-0.72, 0.64], (1000, 1)))


def test_self_tuning_recomputes_the_law_each_step():
    ctrl = SelfTuningGPC([1.0, -0.72], [0.64], alpha=0.7)
    assert ctrl.law.s == pytest.approx(StronglyStableGPC([1.0, -0.72], [0.64], 1, 1, 1, 10.0, 0.7).s)
    x, u = 0.0, 0.0
    for t in range(300):
        x = 0.9 * x + 0.8 * u
        u = ctrl.step(x, square_wave(t))[0]
    A, B = ctrl.estimated_polynomials()
    ref = StronglyStableGPC(A, B, 1, 1, 1, 10.0, 0.7)
    for p, q in zip(ctrl.law.controller_polynomials(), ref.controller_polynomials()):
        np.testing.assert_allclose(p, q, atol=1e-14)
    assert np.abs(ctrl.theta - [-0.9, 0.8]).max() < 0.02
    assert "alpha=0.7" in repr(ctrl)


def test_self_tuning_in_simulate():
    ctrl = SelfTuningGPC([1.0, -0.72], [0.64], alpha=1.0)
    res = simulate(plant001(), ctrl, 1000, r=square_wave(np.arange(1000)))
    assert np.abs(ctrl.theta - [-0.9, 0.8]).max() < 0.01
    assert half_period_means(res.y[:, 0], res.r[:, 0], 600) == pytest.approx(np.ones(4), abs=0.01)


def test_design_failure_keeps_the_previous_law():
    ctrl = SelfTuningGPC([1.0, -0.72], [0.64])
    law = ctrl.law
    ctrl.estimator.theta = np.array([-0.9, 0.0])  # B̂ = 0: no GPC exists
    ctrl._redesign()
    assert ctrl.law is law and ctrl.design_failures == 1
    ctrl.reset()
    assert ctrl.design_failures == 0 and ctrl.theta == pytest.approx([-0.72, 0.64])


def test_self_tuning_with_delay_and_second_order():
    """A y = B u(t - 2) with n = 2, m = 1 is identified and tracked."""
    A, B = [1.0, -1.2, 0.35], [0.5, 0.2]
    ctrl = SelfTuningGPC([1.0, -1.0, 0.3], [0.4, 0.1], N1=2, N2=4, Nu=1, lam=1.0, alpha=1.0, delay=2,
                         forgetting=0.99)
    pad = 3                                  # zero past before t = 0
    y = np.zeros(1200 + pad)
    u = np.zeros(1200 + pad)
    w = square_wave(np.arange(1200))
    for t in range(pad, 1200 + pad):
        y[t] = -A[1] * y[t - 1] - A[2] * y[t - 2] + B[0] * u[t - 2] + B[1] * u[t - 3]
        u[t] = ctrl.step(y[t], w[t - pad])[0]
    y = y[pad:]
    np.testing.assert_allclose(ctrl.theta, [-1.2, 0.35, 0.5, 0.2], atol=1e-5)
    assert half_period_means(y, w, 1000) == pytest.approx(np.ones(2), abs=0.01)


# ---------------------------------------------------------------- bad input

GOOD = dict(A_poly=A001, B_poly=B001, N1=1, N2=1, Nu=1, lam=10.0, alpha=1.0)


@pytest.mark.parametrize("change,exc,msg", [
    (dict(alpha=float("nan")), GPCDesignError, r"alpha must be a finite number, got nan"),
    (dict(alpha=float("inf")), GPCDesignError, r"alpha must be a finite number, got inf"),
    (dict(alpha="1"), GPCDesignError, r"alpha must be a finite number, got '1'"),
    (dict(alpha=None), GPCDesignError, r"alpha must be a finite number, got None"),
    (dict(lam=-1.0), GPCDesignError, r"lam must be a finite number >= 0, got -1.0"),
    (dict(lam=float("nan")), GPCDesignError, r"lam must be a finite number"),
    (dict(N2=0), GPCDesignError, r"N2 must be >= 1, got 0"),
    (dict(A_poly=[1.0, -1.0]), LTIError, r"A_poly\(1\) = 0, so D\(1\) = 0"),
    (dict(B_poly=[1.0, -1.0]), LTIError, r"B_poly\(1\) = 0"),
    (dict(A_poly=[1.0, -1.5], B_poly=[1.0], lam=1000.0), GPCDesignError,
     r"closed-loop polynomial T_cl = A R \+ z\^-1 B S \(eq 39\) must be stable"),
    (dict(A_poly=[1.0, float("nan")]), DimensionError, r"A_poly contains NaN"),
])
def test_bad_input(change, exc, msg):
    kw = {**GOOD, **change}
    with pytest.raises(exc, match=msg) as info:
        StronglyStableGPC(**kw)
    assert isinstance(info.value, MpcgenError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize("change,exc,msg", [
    (dict(alpha=float("nan")), GPCDesignError, r"alpha must be a finite number, got nan"),
    (dict(lam=-0.5), GPCDesignError, r"lam must be a finite number >= 0, got -0.5"),
    (dict(forgetting=0.0), GPCDesignError, r"forgetting must be a number in \(0, 1\], got 0.0"),
    (dict(forgetting=1.01), GPCDesignError, r"forgetting must be a number in \(0, 1\], got 1.01"),
    (dict(forgetting=float("nan")), GPCDesignError, r"forgetting must be a number in \(0, 1\], got nan"),
    (dict(Gamma0=-10.0), GPCDesignError, r"Gamma0 must be positive definite.* got -10.0"),
    (dict(Gamma0=0.0), GPCDesignError, r"Gamma0 must be positive definite"),
    (dict(Gamma0=[[1.0, 2.0], [2.0, 1.0]]), GPCDesignError, r"Gamma0 must be positive definite, got eigenvalues"),
    (dict(Gamma0=[[1.0, 0.5], [0.0, 1.0]]), GPCDesignError, r"Gamma0 must be symmetric"),
    (dict(Gamma0=np.eye(3)), DimensionError,
     r"Gamma0 must be a positive number or a 2 x 2 matrix, got shape \(3, 3\)"),
    (dict(delay=0), GPCDesignError, r"delay must be an integer >= 1, got 0"),
    (dict(A0=[0.5, -0.72]), LTIError, r"A0 must be monic"),
    (dict(B0=[np.nan]), DimensionError, r"B0 contains NaN or Inf"),
    (dict(B0=[0.0]), LTIError, r"B0 must not be the zero polynomial, got \[0.0\]"),
])
def test_bad_self_tuning_input(change, exc, msg):
    kw = {"A0": [1.0, -0.72], "B0": [0.64], **change}
    with pytest.raises(exc, match=msg) as info:
        SelfTuningGPC(**kw)
    assert isinstance(info.value, MpcgenError) and isinstance(info.value, ValueError)


def test_bad_calls():
    g = ssgpc(1.0)
    with pytest.raises(DimensionError, match=r"the output y contains NaN or Inf: \[nan\]"):
        g.step(float("nan"), 1.0)
    with pytest.raises(DimensionError, match=r"step expects the output y \(1 values\), got 2"):
        g.step([1.0, 2.0], 1.0)
    with pytest.raises(DimensionError, match=r"r_future contains NaN or Inf"):
        g.step(0.0, float("inf"))
    with pytest.raises(DimensionError, match=r"r_future must hold r\(t\) .. r\(t\+0\): 1 rows of 1"):
        g.step(0.0, [])
    with pytest.raises(GPCDesignError, match=r"alpha must be a finite number"):
        g.youla_parameter(float("nan"))
    with pytest.raises(GPCDesignError, match=r"s must be a finite nonzero number, got 0.0"):
        g.alpha_for_rate(0.0)
    with pytest.raises(GPCDesignError, match=r"integrate=False .* got integrate=True"):
        StronglyStableGPC.from_gpc(ClarkeGPC(A001, B001, 1, 1, 1, 10.0), 1.0)
    with pytest.raises(GPCDesignError, match=r"gpc must be a ClarkeGPC, got str"):
        StronglyStableGPC.from_gpc("gpc", 1.0)
    with pytest.raises(DimensionError, match=r"noise must be 'equation' or 'measurement', got 'colored'"):
        strong_stability_experiment(1.0, noise="colored")
    with pytest.raises(DimensionError, match=r"steps must be a positive integer, got 0"):
        strong_stability_experiment(1.0, steps=0)
    with pytest.raises(DimensionError, match=r"setpoint must be a finite number or at least 10"):
        strong_stability_experiment(1.0, steps=10, setpoint=[1.0, 2.0])
    with pytest.raises(DimensionError, match=r"period must be an integer >= 2, got 1"):
        square_wave(3, period=1)


# ---------------------------------------------------------------- docstrings

@pytest.mark.parametrize("name", ["mpcgen.control.strong_stability", "mpcgen.control.rls"])
def test_public_names_documented(name):
    mod = importlib.import_module(name)
    assert (mod.__doc__ or "").strip()
    for attr in mod.__all__:
        obj = getattr(mod, attr)
        assert (obj.__doc__ or "").strip(), f"{name}.{attr} has no docstring"
        if inspect.isclass(obj):
            for meth_name, meth in vars(obj).items():
                if inspect.isfunction(meth) and not meth_name.startswith("_"):
                    assert (meth.__doc__ or "").strip(), f"{name}.{attr}.{meth_name} has no docstring"
