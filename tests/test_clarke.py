"""Tests of mpcgen.control.clarke: Clarke's GPC and Yanou et al.'s deviation-system variant.

Numbers quoted from papers name their source:

* Yanou et al. (Yanou, Minami, Matsuno, /work/shared/seeds/001_*.txt), section 4.1:
  plant y = 0.8 z^-1/(1 - 0.9 z^-1) u (eq 41), GPC with N1 = N2 = Nu = 1,
  λ = 10 on the deviation system (eqs 17-40): E_1 = 1, F_1 = -a_1 (eqs 23-24),
  R_1 = b_0, S_1 = 0 (eqs 26-27), F_p (eq 32), K = A(1)/B(1) (eq 35); the law
  u = 0.1927 w - 0.0677 y (eq 42), the closed loop
  y = 0.1541 z^-1/(1 - 0.8459 z^-1) w (eq 43), and with the feedback cut
  u = 0.1927 w (eq 44), y = 0.1542 z^-1/(1 - 0.9 z^-1) w (eq 45), open-loop
  gain 1.542 (text after eq 45; s(0) of eq 16).  Eq 45 and 1.542 are computed
  there from the rounded 0.1927; the exact values are 0.154135 and 1.541353.
* Kobayashi et al. 1999 (Kobayashi et al. 1999, /work/shared/seeds/000_*.txt), section 3:
  the CARIMA model (eqs 38-39), the Diophantine equation (eq 40), the cost
  (eq 41), and the two-tank plant (eqs 42-43) sampled at 2 s with N = 30,
  λc = 25 (section 3.2).
"""

import math

import numpy as np
import pytest
import scipy.signal as ssig
from hypothesis import given, settings
from hypothesis import strategies as st

import mpcgen
from mpcgen.errors import DimensionError, LTIError, MpcgenError
from mpcgen.control.clarke import (
    DELTA,
    ClarkeGPC,
    ControllerPolynomials,
    GPCDesignError,
    clarke_gpc,
    diophantine,
    diophantine_all,
    polyadd,
    polymul,
    polyval,
)

# Yanou et al., eq 41
A001 = [1.0, -0.9]
B001 = [0.8]
# Kobayashi et al. 1999, eqs 42-43
TANK_A = [[-0.0156, 0.0128], [0.0, -0.0213]]
TANK_B = [[0.0], [0.0531]]
TANK_C = [[1.0, 0.0]]


@pytest.fixture
def gpc001():
    """Yanou et al., section 4.1: N1 = N2 = Nu = 1, λ = 10, no Δ (deviation system)."""
    return ClarkeGPC(A001, B001, 1, 1, 1, 10.0, integrate=False)


def pad(p, n):
    out = np.zeros(n)
    out[:len(p)] = p
    return out


def simulate_poly_plant(A, B, u_of, n, out_dist=None, in_dist=None):
    """A y(t) = B (u(t-1) + d_in(t-1)); measured y_m = y + d_out; u(t) = u_of(t, y_m(t)).

    Zero initial conditions.  Returns (y_m, u) arrays of length n.
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    y = np.zeros(n)
    ym = np.zeros(n)
    u = np.zeros(n)
    for t in range(n):
        acc = 0.0
        for i in range(1, A.size):
            if t - i >= 0:
                acc -= A[i] * y[t - i]
        for i in range(B.size):
            if t - 1 - i >= 0:
                d = in_dist(t - 1 - i) if in_dist else 0.0
                acc += B[i] * (u[t - 1 - i] + d)
        y[t] = acc
        ym[t] = y[t] + (out_dist(t) if out_dist else 0.0)
        u[t] = u_of(t, ym[t])
    return ym, u


# ---------------------------------------------------------------- Yanou et al. numbers

def test_seed001_diophantine_eqs_22_to_27():
    """1 = A E_1 + z^-1 F_1 with E_1 = 1, F_1 = -a_1 = 0.9 (eqs 22-24); E_1 B = R_1 + z^-1 S_1 (eqs 25-27)."""
    E1, F1 = diophantine(A001, 1, integrate=False)
    np.testing.assert_allclose(E1, [1.0])
    np.testing.assert_allclose(F1, [0.9])
    g = ClarkeGPC(A001, B001, 1, 1, 1, 10.0, integrate=False)
    np.testing.assert_allclose(g.Gj[0], [0.8])  # R_1 = r_0 = b_0 (eq 26)
    np.testing.assert_allclose(g.Gamma[0], [0.0])  # S_1 = s_0 = 0 (eq 27)
    np.testing.assert_allclose(g.G, [[0.8]])
    assert g.K == pytest.approx(0.125)  # K = A(1)/B(1) = 0.1/0.8 (eq 35)


def test_seed001_law_eq42(gpc001):
    """u = 0.1927 w - 0.0677 y (eq 42); F_p = r_0 F_1/(r_0² + λ) (eq 32), S_p = 0 (eq 33)."""
    R, S, T = gpc001.controller_polynomials()
    Fp = 0.8 * 0.9 / (0.8 ** 2 + 10.0)
    assert R.tolist() == [1.0]  # 1 + z^-1 S_p with S_p = 0
    assert S.shape == (1,) and T.shape == (1,)
    assert S[0] == pytest.approx(Fp, rel=1e-12)
    assert T[0] == pytest.approx(Fp + 0.125, rel=1e-12)  # F_p + (1 + z^-1 S_p) K (eq 36)
    assert round(T[0], 4) == 0.1927  # eq 42
    assert round(S[0], 4) == 0.0677  # eq 42
    assert T[0] == pytest.approx(0.192669, abs=5e-7)
    assert S[0] == pytest.approx(0.0676692, abs=5e-8)


def test_seed001_control_and_step_apply_eq42(gpc001):
    for w, y in [(1.0, 0.0), (1.0, 0.7), (-2.0, 3.0)]:
        u = gpc001.control([y], [], w)
        assert u == pytest.approx(0.192669173 * w - 0.067669173 * y, abs=1e-8)  # eq 42
        assert gpc001.step(y, [w]) == pytest.approx(u)


def test_seed001_closed_loop_eq43(gpc001):
    """y = 0.1541 z^-1 / (1 - 0.8459 z^-1) w (eqs 40, 43), unit DC gain."""
    num, den = gpc001.closed_loop()
    assert num.shape == (2,) and den.shape == (2,)
    assert num[0] == 0.0 and den[0] == 1.0
    assert round(num[1], 4) == 0.1541  # eq 43
    assert round(-den[1], 4) == 0.8459  # eq 43
    assert num[1] == pytest.approx(0.154135, abs=5e-7)
    assert -den[1] == pytest.approx(0.845865, abs=5e-7)
    assert polyval(num) / polyval(den) == pytest.approx(1.0, abs=1e-12)
    # T[z^-1] = A + z^-1 D_p, D_p = A S_p + B F_p (eqs 38-39)
    Fp = 0.72 / 10.64
    np.testing.assert_allclose(den, polyadd(A001, [0.0, 0.8 * Fp]), atol=1e-15)
    np.testing.assert_allclose(gpc001.closed_loop_poles(), [0.845865], atol=5e-7)


def test_seed001_open_loop_eq44_45(gpc001):
    """Feedback cut: u = 0.1927 w (eq 44), y = 0.1542 z^-1/(1 - 0.9 z^-1) w (eq 45), gain 1.542.

    The exact numerator is 0.8 × 0.192669 = 0.154135 (the same as in eq 43) and
    the exact gain 1.541353; the printed 0.1542 and 1.542 are 0.8 × 0.1927 and
    0.8 × 0.1927 / 0.1 computed from the rounded gain of eq 42.
    """
    num, den = gpc001.open_loop()
    np.testing.assert_allclose(den, [1.0, -0.9], atol=1e-15)  # eq 45
    assert num[1] == pytest.approx(0.154135, abs=5e-7)
    gain = gpc001.open_loop_gain()
    assert gain == pytest.approx(1.541353, abs=5e-7)
    assert round(gain, 3) == 1.541  # exact value, rounded
    T_rounded = round(gpc001.controller_polynomials().T[0], 4)  # 0.1927 of eqs 42, 44
    assert round(0.8 * T_rounded, 4) == 0.1542  # eq 45 numerator as printed
    assert round(0.8 * T_rounded / 0.1, 3) == 1.542  # the open-loop gain as printed
    # eq 16: s(0) = 1/(Y(1) D(1)) with Y = 1 + z^-1 S_p, D = A/T_cl (eqs 46-49)
    R, S, T = gpc001.controller_polynomials()
    _, den_cl = gpc001.closed_loop()
    D1 = polyval(A001) / polyval(den_cl)
    assert 1.0 / (polyval(R) * D1) == pytest.approx(gain, rel=1e-12)
    # eq 51: U = -α D(1)^-1 X(1) = -0.1043 α with X = F_p (eq 48)
    assert round(S[0] / D1, 4) == 0.1043


def test_seed001_simulation_matches_closed_and_open_loop(gpc001):
    """The stateful law on the plant reproduces eq 43; with the feedback cut, eq 45 (gain 1.5414)."""
    n = 200
    ym, _ = simulate_poly_plant(A001, B001, lambda t, y: gpc001.step(y, 1.0)[0], n)
    num, den = gpc001.closed_loop()
    np.testing.assert_allclose(ym, ssig.lfilter(num, den, np.ones(n)), atol=1e-12)
    assert ym[-1] == pytest.approx(1.0, abs=1e-9)
    gpc001.reset()
    ym, u = simulate_poly_plant(A001, B001, lambda t, y: gpc001.step(0.0, 1.0)[0], n)  # y not fed back
    assert np.allclose(u, 0.192669173, atol=1e-8)  # eq 44
    num, den = gpc001.open_loop()
    np.testing.assert_allclose(ym, ssig.lfilter(num, den, np.ones(n)), atol=1e-12)
    assert ym[-1] == pytest.approx(1.541353, abs=1e-6)


def test_seed001_with_delta_has_integral_action():
    """The same horizons with Δ (Clarke's law): open-loop gain infinite, closed-loop gain 1."""
    g = ClarkeGPC(A001, B001, 1, 1, 1, 10.0)
    R, S, T = g.controller_polynomials()
    assert polyval(R) == pytest.approx(0.0, abs=1e-15)
    assert polyval(S) == pytest.approx(polyval(T))
    num, den = g.closed_loop()
    assert polyval(num) / polyval(den) == pytest.approx(1.0)
    assert g.open_loop_gain() == math.inf


# ---------------------------------------------------------------- Diophantine (eq 40)

coef = st.floats(min_value=-1.5, max_value=1.5, allow_nan=False, allow_infinity=False)


@settings(max_examples=100, deadline=None)
@given(a=st.lists(coef, min_size=1, max_size=4), c=st.lists(coef, min_size=1, max_size=5),
       j=st.integers(min_value=1, max_value=20), integrate=st.booleans())
def test_diophantine_identity(a, c, j, integrate):
    """C = E_j A Δ + z^-j F_j, checked by direct polynomial multiplication (Kobayashi et al. 1999, eq 40)."""
    A = np.array([1.0] + a)
    C = np.array(c)
    E, F = diophantine(A, j, C, integrate=integrate)
    At = np.convolve(A, DELTA) if integrate else A
    assert E.shape == (j,)  # deg E_j = j - 1
    assert F.size == max(C.size - j, At.size - 1)
    lhs = np.convolve(E, At)
    rhs = np.concatenate([np.zeros(j), F])
    n = max(lhs.size, rhs.size, C.size)
    scale = max(1.0, np.abs(E).max() * np.abs(At).max())
    np.testing.assert_allclose(pad(lhs, n) + pad(rhs, n), pad(C, n), rtol=0, atol=1e-10 * scale)
    # the all-j recursion gives the same E_j, F_j
    E2, F2 = diophantine_all(A, j, C, integrate=integrate)[-1]
    np.testing.assert_array_equal(E, E2)
    np.testing.assert_array_equal(F, F2)


def test_diophantine_all_prefix_property():
    """E_{j+1} = E_j + f_{j,0} z^-j (Clarke et al. 1987): each E_j is a prefix of the next."""
    sols = diophantine_all([1.0, -1.5, 0.7], 12)
    for (E, F), (E1, _) in zip(sols, sols[1:]):
        np.testing.assert_array_equal(E1[:-1], E)
        assert E1[-1] == F[0]


def test_polynomial_helpers():
    np.testing.assert_allclose(polymul([1, -0.9], DELTA), [1, -1.9, 0.9])
    np.testing.assert_allclose(polyadd([1, 2], [0, 0, 3]), [1, 2, 3])
    assert polyval([1, -0.9]) == pytest.approx(0.1)
    assert polyval([1, 2], 0.5) == pytest.approx(2.0)


# ---------------------------------------------------------------- the law (eq 41)

PLANTS = [
    ([1.0, -1.5, 0.7], [1.0, 0.5]),
    ([1.0, -0.9], [0.8]),
    ([1.0, -1.2, 0.35], [0.0, 0.4, 0.2]),  # delay 2: leading zero in B
]


@pytest.mark.parametrize("A,B", PLANTS)
@pytest.mark.parametrize("integrate", [True, False])
@pytest.mark.parametrize("N1,N2,Nu", [(1, 1, 1), (1, 6, 2), (2, 8, 8), (1, 10, 3)])
def test_prediction_G_and_free_response_are_exact(A, B, integrate, N1, N2, Nu):
    """Ŷ = G V + f equals the simulated future outputs (V = Δu or ũ, held after Nu)."""
    g = ClarkeGPC(A, B, N1, N2, Nu, 0.5, integrate=integrate)
    rng = np.random.default_rng(N1 * 100 + N2 * 10 + Nu)
    past, fut = 12, N2
    moves = rng.normal(size=past)
    V = rng.normal(size=Nu)
    vseq = np.concatenate([moves, V, np.full(fut - Nu, 0.0 if integrate else V[-1])])
    useq = np.cumsum(vseq) if integrate else vseq
    A, B = np.asarray(A), np.asarray(B)
    n = past + fut + 1
    y = np.zeros(n)
    for t in range(1, n):  # A y(t) = B u(t-1), y(0) = 0, u index = time
        y[t] = -sum(A[i] * y[t - i] for i in range(1, A.size) if t - i >= 0) + \
            sum(B[i] * useq[t - 1 - i] for i in range(B.size) if t - 1 - i >= 0)
    t0 = past  # "now": u(t0) = useq[past] is the first free move
    y_past = y[t0::-1]
    v_past = vseq[t0 - 1::-1]
    f = g.free_response(y_past, v_past)
    Yhat = g.G @ V + f
    np.testing.assert_allclose(Yhat, y[t0 + N1:t0 + N2 + 1], atol=1e-10)


@pytest.mark.parametrize("integrate", [True, False])
def test_first_move_minimises_eq41(integrate):
    """u(t) applies the first entry of argmin ‖G V + f - R‖² + λ‖V‖² (eq 41 of 000, eq 30 of 001)."""
    g = ClarkeGPC([1.0, -1.5, 0.7], [1.0, 0.5], 2, 9, 4, 0.7, integrate=integrate)
    rng = np.random.default_rng(3)
    y_past = rng.normal(size=g.n_y_past)  # y(t), y(t-1), ...
    u_past = rng.normal(size=g.n_u_past)  # u(t-1), u(t-2), ...
    r = 1.3
    M = np.vstack([g.G, math.sqrt(g.lam) * np.eye(g.Nu)])
    if integrate:
        du_past = u_past[:-1] - u_past[1:]  # Δu(t-1), Δu(t-2), ...
        f = g.free_response(y_past, du_past)
        V = np.linalg.lstsq(M, np.concatenate([r - f, np.zeros(g.Nu)]), rcond=None)[0]
        expected = u_past[0] + V[0]  # u(t) = u(t-1) + Δu(t)
    else:
        f = g.free_response(y_past - r, u_past - g.K * r)  # ỹ = y - w, ũ = u - K w
        V = np.linalg.lstsq(M, np.concatenate([-f, np.zeros(g.Nu)]), rcond=None)[0]
        expected = g.K * r + V[0]  # u(t) = ũ(t) + K w
    assert g.control(y_past, u_past, r) == pytest.approx(expected, abs=1e-10)


def test_preview_uses_future_set_points():
    """With Δ, Δu(t) = k (R - f): a set-point preview enters through k (eq 41)."""
    g = ClarkeGPC([1.0, -1.5, 0.7], [1.0, 0.5], 1, 6, 2, 0.3)
    r = np.array([0, 0, 0, 1, 1, 1, 1.0])            # the window r(t) ... r(t+N2)
    u = g.control(np.zeros(g.n_y_past), np.zeros(g.n_u_past), r)
    assert u == pytest.approx(g.k @ r[1:])
    assert g.control(np.zeros(g.n_y_past), np.zeros(g.n_u_past), 2.0) == pytest.approx(2.0 * g.k.sum())
    with pytest.raises(DimensionError, match="r_future"):
        g.control(np.zeros(g.n_y_past), np.zeros(g.n_u_past), [1.0, 2.0])


@pytest.mark.parametrize("C_poly", [1, [1.0, -0.8]])
def test_integral_action_step_and_output_disturbance(C_poly):
    """Δ in the law: zero steady-state error to a step and to a constant output disturbance."""
    A, B = [1.0, -1.5, 0.7], [1.0, 0.5]
    g = ClarkeGPC(A, B, 1, 10, 3, 0.1, C_poly=C_poly)
    assert np.all(np.abs(g.closed_loop_poles()) < 1)
    n = 400
    ym, u = simulate_poly_plant(A, B, lambda t, y: g.step(y, 1.0)[0], n,
                                out_dist=lambda t: 0.5 if t >= 150 else 0.0)
    assert abs(ym[140:150] - 1.0).max() < 1e-6  # step set point, before the disturbance
    assert abs(ym[-20:] - 1.0).max() < 1e-6  # output disturbance of 0.5 rejected
    assert abs(ym[150] - 1.5) < 1e-6  # it did act
    # the plant's steady input per unit output is A(1)/B(1)
    assert u[140] == pytest.approx(polyval(A) / polyval(B), abs=1e-6)


def test_integral_action_with_model_error_and_input_disturbance():
    """A plant 30 % off the model plus an input disturbance: still no offset."""
    g = ClarkeGPC([1.0, -1.5, 0.7], [1.0, 0.5], 1, 10, 3, 0.1)
    Ap, Bp = [1.0, -1.45, 0.68], [1.3, 0.6]
    n = 500
    ym, _ = simulate_poly_plant(Ap, Bp, lambda t, y: g.step(y, -2.0)[0], n,
                                in_dist=lambda t: 0.3 if t >= 200 else 0.0)
    assert abs(ym[-20:] + 2.0).max() < 1e-6


def test_deviation_law_has_offset_under_output_disturbance(gpc001):
    """Without Δ (Yanou et al.) a constant output disturbance d leaves an offset: y → 1 + 0.351 d."""
    n = 300
    ym, _ = simulate_poly_plant(A001, B001, lambda t, y: gpc001.step(y, 1.0)[0], n,
                                out_dist=lambda t: 1.0 if t >= 100 else 0.0)
    # y_m = d + G (T w - S y_m) at steady state: y_m = (d + G(1) T w) / (1 + G(1) S)
    G1 = 8.0
    R, S, T = gpc001.controller_polynomials()
    assert ym[-1] == pytest.approx((1.0 + G1 * T[0]) / (1 + G1 * S[0]), abs=1e-9)
    assert ym[-1] - 1.0 > 0.3


def test_set_point_response_does_not_depend_on_C():
    """The C polynomial changes the disturbance response only (Clarke & Mohtadi 1989)."""
    A, B = [1.0, -1.5, 0.7], [1.0, 0.5]
    g1 = ClarkeGPC(A, B, 1, 10, 3, 0.1)
    gc = ClarkeGPC(A, B, 1, 10, 3, 0.1, C_poly=[1.0, -0.8])
    for p, q in zip(g1.closed_loop(), gc.closed_loop()):
        np.testing.assert_allclose(p, q, atol=1e-10)
    assert not np.allclose(pad(g1.controller_polynomials().R, 4), pad(gc.controller_polynomials().R, 4))


# ---------------------------------------------------------------- the tank of Kobayashi et al. 1999

@pytest.fixture(scope="module")
def tank_gpc(tank):
    """Clarke's GPC of Kobayashi et al. 1999 section 3.2: N1 = 1, N2 = Nu = 30, λc = 25, C = 1."""
    return ClarkeGPC.from_lti(tank, 1, 30, 30, 25.0)


def test_tank_stable_unit_dc_gain(tank_gpc):
    poles = tank_gpc.closed_loop_poles()
    assert np.all(np.abs(poles) < 1)
    num, den = tank_gpc.closed_loop()
    assert polyval(num) / polyval(den) == pytest.approx(1.0, abs=1e-9)


def test_tank_simulated_on_state_space(tank, tank_gpc):
    """On the discretised state-space tank the law tracks a unit step without offset."""
    tank_gpc.reset()
    n = 600
    x = np.zeros(2)
    y = np.zeros(n)
    u = np.zeros(n)
    for t in range(n):
        y[t] = (tank.C @ x)[0]
        u[t] = tank_gpc.step(y[t], 1.0)[0]
        x = tank.A @ x + tank.B[:, 0] * u[t]
    assert abs(y[-50:] - 1.0).max() < 1e-6
    assert np.all(np.isfinite(u)) and abs(u[-1] - 1.0 / tank.dc_gain()[0, 0]) < 1e-6
    num, den = tank_gpc.closed_loop()
    np.testing.assert_allclose(y, ssig.lfilter(num, den, np.ones(n)), atol=1e-9)
    assert y.max() > 1.0  # Clarke's law overshoots on this plant (section 3.2, Fig. 3(d))


def test_from_lti_matches_polynomials(tank, tank_gpc):
    """from_lti gives the law built from A, B derived independently (Markov parameters)."""
    Ad, Bd, Cd = tank.A, tank.B[:, 0], tank.C[0]
    A = np.array([1.0, -np.trace(Ad), np.linalg.det(Ad)])  # z^2 det(I - z^-1 Ad)
    h1, h2 = Cd @ Bd, Cd @ Ad @ Bd  # z^-1 B / A = h1 z^-1 + h2 z^-2 + ...
    B = np.array([h1, h2 + A[1] * h1])
    g = ClarkeGPC(A, B, 1, 30, 30, 25.0)
    np.testing.assert_allclose(tank_gpc.A_poly, A, rtol=1e-12)
    np.testing.assert_allclose(tank_gpc.B_poly, B, rtol=1e-9)
    np.testing.assert_allclose(tank_gpc.G, g.G, rtol=1e-9)
    np.testing.assert_allclose(tank_gpc.k, g.k, rtol=1e-8)
    for p, q in zip(tank_gpc.controller_polynomials(), g.controller_polynomials()):
        np.testing.assert_allclose(p, q, rtol=1e-7, atol=1e-9 * np.abs(q).max())


def test_from_lti_delay_and_errors(tank):
    """A delay d = 2 stays as one leading zero of B; bad systems are rejected."""
    d2 = mpcgen.DiscreteLTI([[0.5, 1.0], [0.0, 0.3]], [[0.0], [1.0]], [[1.0, 0.0]], Ts=1.0)
    A, B = ClarkeGPC.polynomials_from_lti(d2)
    np.testing.assert_allclose(A, [1.0, -0.8, 0.15])
    np.testing.assert_allclose(B, [0.0, 1.0], atol=1e-14)
    with pytest.raises(LTIError, match="DiscreteLTI"):
        ClarkeGPC.from_lti(mpcgen.ContinuousLTI(TANK_A, TANK_B, TANK_C), 1, 5, 2, 1.0)
    with pytest.raises(LTIError, match="feed-through"):
        ClarkeGPC.from_lti(mpcgen.DiscreteLTI([[0.5]], [[1.0]], [[1.0]], [[2.0]], Ts=1.0), 1, 5, 2, 1.0)
    # MIMO is the matrix-polynomial GPC (tests/test_clarke_mimo.py); more outputs than inputs is refused
    assert ClarkeGPC.from_lti(mpcgen.DiscreteLTI(np.eye(2) * 0.5, np.eye(2), np.eye(2), Ts=1.0), 1, 5, 2, 1.0).nu == 2
    with pytest.raises(GPCDesignError, match="at least as many inputs as outputs.*2 outputs and 1 inputs"):
        ClarkeGPC.from_lti(mpcgen.DiscreteLTI(np.eye(2) * 0.5, np.ones((2, 1)), np.eye(2), Ts=1.0), 1, 5, 2, 1.0)


def test_factory_and_repr():
    g = clarke_gpc(A001, B001, 1, 1, 1, 10.0, integrate=False)
    assert isinstance(g.controller_polynomials(), ControllerPolynomials)
    assert "N2=1" in repr(g) and "deviation" in repr(g)


# ---------------------------------------------------------------- bad input

GOOD = dict(A_poly=[1.0, -0.9], B_poly=[0.8], N1=1, N2=5, Nu=2, lam=1.0)


@pytest.mark.parametrize("change,exc,msg", [
    (dict(N1=0), GPCDesignError, r"N1 must be >= 1, got 0"),
    (dict(N1=1.0), GPCDesignError, r"N1 must be an integer"),
    (dict(N2=0), GPCDesignError, r"N2 must be >= 1, got 0"),
    (dict(N1=3, N2=2), GPCDesignError, r"N2 must be >= N1 = 3, got N2 = 2"),
    (dict(Nu=0), GPCDesignError, r"Nu must be >= 1, got 0"),
    (dict(Nu=True), GPCDesignError, r"Nu must be an integer"),
    (dict(Nu=6), GPCDesignError, r"Nu must be <= N2 = 5"),
    (dict(lam=-0.1), GPCDesignError, r"lam must be a finite number >= 0, got -0.1"),
    (dict(lam=float("nan")), GPCDesignError, r"lam must be a finite number"),
    (dict(lam="1"), GPCDesignError, r"lam must be a number"),
    (dict(A_poly=[2.0, -0.9]), LTIError, r"A_poly must be monic .* got 2.0"),
    (dict(A_poly=[1.0, float("nan")]), DimensionError, r"A_poly contains NaN"),
    (dict(B_poly=[0.8, float("nan")]), DimensionError, r"B_poly contains NaN"),
    (dict(B_poly=[0.0, 0.0]), LTIError, r"B_poly must not be the zero polynomial"),
    (dict(B_poly=[[0.8]]), DimensionError, r"B_poly must be a 1-D coefficient array"),
    (dict(A_poly=[]), DimensionError, r"A_poly must have at least one coefficient"),
    (dict(C_poly=[1.0, float("inf")]), DimensionError, r"C_poly contains NaN or Inf"),
    (dict(C_poly=[0.5, 0.1]), LTIError, r"C_poly must be monic"),
    (dict(C_poly=[1.0, -1.2]), LTIError, r"C_poly must be stable"),
    (dict(B_poly=[1.0, -1.0], integrate=False), LTIError, r"B_poly\(1\) = 0"),
    (dict(lam=0.0, N1=1, N2=1, Nu=1, B_poly=[0.0, 1.0]), LTIError, r"singular .* use lam > 0"),
])
def test_bad_input(change, exc, msg):
    kw = {**GOOD, **change}
    with pytest.raises(exc, match=msg) as info:
        ClarkeGPC(**kw)
    assert isinstance(info.value, MpcgenError) and isinstance(info.value, ValueError)


def test_bad_histories(gpc001):
    g = ClarkeGPC([1.0, -1.5, 0.7], [1.0, 0.5], 1, 10, 3, 0.1)
    with pytest.raises(DimensionError, match=r"y_past needs at least 3 values"):
        g.control([0.0], np.zeros(g.n_u_past), 1.0)
    with pytest.raises(DimensionError, match=r"u_past needs at least"):
        g.control(np.zeros(3), [], 1.0)
    with pytest.raises(DimensionError, match=r"output y contains NaN"):
        gpc001.step(float("nan"), 1.0)
    with pytest.raises(GPCDesignError, match=r"j must be >= 1, got 0"):
        diophantine([1.0, -0.9], 0)
    with pytest.raises(LTIError, match=r"A must be monic"):
        diophantine([0.5, -0.9], 3)
