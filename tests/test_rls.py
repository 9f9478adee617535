"""Tests of mpcgen.control.rls: recursive least squares, Yanou et al. eqs 55-59.

Yanou et al. (Yanou, Minami, Matsuno, /work/shared/seeds/001_*.txt), section 4.2:
θ̂(t) = θ̂(t-1) + Γ(t-1)ψ(t)ε(t)/(1 + ψᵀΓ(t-1)ψ) (eq 55),
Γ(t) = Γ(t-1) - Γ(t-1)ψψᵀΓ(t-1)/(1 + ψᵀΓ(t-1)ψ) (eq 56),
ε(t) = y(t) - θ̂ᵀ(t-1)ψ(t) (eq 57), θ = [a_1..a_n, b_0..b_m] (eq 58),
ψ(t) = [-y(t-1)..-y(t-n), u(t-km)..u(t-km-m)] (eq 59), Γ(0) = 10 I.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpcgen.control.rls import RecursiveLeastSquares, arx_regressor, ordered_dot, recursive_least_squares
from mpcgen.errors import DimensionError, GPCDesignError, MpcgenError


def batch(theta0, Gamma0, psis, ys, rho=1.0):
    """The exponentially weighted, Γ(0)-regularised LS estimate that RLS computes recursively."""
    t = len(ys)
    P0 = np.linalg.inv(Gamma0)
    M = rho ** t * P0
    v = rho ** t * P0 @ theta0
    for k, (psi, y) in enumerate(zip(psis, ys)):
        wk = rho ** (t - 1 - k)
        M = M + wk * np.outer(psi, psi)
        v = v + wk * psi * y
    return np.linalg.solve(M, v), np.linalg.inv(M)


def test_one_step_by_hand_eqs_55_to_57():
    est = RecursiveLeastSquares([-0.72, 0.64], Gamma0=10.0)
    np.testing.assert_array_equal(est.Gamma, 10.0 * np.eye(2))  # Γ(0) = 10 I
    psi, y = np.array([-1.0, 0.5]), 0.7
    eps = y - np.array([-0.72, 0.64]) @ psi                      # eq 57
    d = 1 + psi @ (10 * psi)
    theta = np.array([-0.72, 0.64]) + 10 * psi * eps / d          # eq 55
    Gamma = 10 * np.eye(2) - 100 * np.outer(psi, psi) / d         # eq 56
    out = est.update(psi, y)
    np.testing.assert_allclose(out, theta, rtol=1e-15)
    np.testing.assert_allclose(est.Gamma, Gamma, rtol=1e-15)
    assert est.epsilon == pytest.approx(eps) and est.n_updates == 1
    assert est.predict(psi) == pytest.approx(theta @ psi)


def test_arx_regressor_eq59():
    y_past = [1.0, 2.0, 3.0]          # y(t-1), y(t-2), y(t-3)
    u_past = [10.0, 20.0, 30.0, 40.0]  # u(t-1), ...
    np.testing.assert_array_equal(arx_regressor(y_past, u_past, 1, 0), [-1.0, 10.0])  # Yanou et al.: n = 1, m = 0
    np.testing.assert_array_equal(arx_regressor(y_past, u_past, 2, 1, delay=2), [-1.0, -2.0, 20.0, 30.0])
    np.testing.assert_array_equal(arx_regressor([], u_past, 0, 2), [10.0, 20.0, 30.0])


@pytest.mark.parametrize("rho", [1.0, 0.97])
def test_equals_weighted_regularised_batch_ls(rho):
    rng = np.random.default_rng(3)
    theta0 = np.array([0.1, -0.2, 0.3])
    G0 = np.diag([5.0, 10.0, 2.0])
    est = RecursiveLeastSquares(theta0, Gamma0=G0, forgetting=rho)
    psis, ys = [], []
    for _ in range(60):
        psi = rng.standard_normal(3)
        y = psi @ [0.5, 1.0, -2.0] + 0.1 * rng.standard_normal()
        psis.append(psi)
        ys.append(y)
        est.update(psi, y)
    theta, Gamma = batch(theta0, G0, psis, ys, rho)
    np.testing.assert_allclose(est.theta, theta, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(est.Gamma, Gamma, rtol=1e-8, atol=1e-12)


def test_seed001_plant_is_identified_with_the_papers_sign_convention():
    """y = 0.8 z^-1/(1 - 0.9 z^-1) u: θ = [a_1, b_0] = [-0.9, 0.8] (A = 1 + a_1 z^-1, eq 18)."""
    rng = np.random.default_rng(0)
    est = RecursiveLeastSquares([0.8 * -0.9, 0.8 * 0.8], Gamma0=10.0)
    y_prev = u_prev = 0.0
    for _ in range(2000):
        y = 0.9 * y_prev + 0.8 * u_prev
        est.update(arx_regressor([y_prev], [u_prev], 1, 0), y)
        y_prev, u_prev = y, rng.standard_normal()
    np.testing.assert_allclose(est.theta, [-0.9, 0.8], atol=1e-4)


def test_forgetting_tracks_a_parameter_change():
    rng = np.random.default_rng(1)
    slow = RecursiveLeastSquares([0.0], Gamma0=10.0)
    fast = RecursiveLeastSquares([0.0], Gamma0=10.0, forgetting=0.95)
    for k in range(600):
        psi = rng.standard_normal(1)
        y = (1.0 if k < 300 else 2.0) * psi[0]
        slow.update(psi, y)
        fast.update(psi, y)
    assert fast.theta[0] == pytest.approx(2.0, abs=1e-6)
    assert abs(slow.theta[0] - 2.0) > 0.3  # without forgetting the old data weigh as much as the new


def test_reset_factory_repr():
    est = recursive_least_squares([1.0, 2.0], Gamma0=np.diag([1.0, 3.0]), forgetting=0.9)
    est.update([1.0, 1.0], 5.0)
    est.reset()
    np.testing.assert_array_equal(est.theta, [1.0, 2.0])
    np.testing.assert_array_equal(est.Gamma, np.diag([1.0, 3.0]))
    assert est.n_updates == 0 and np.isnan(est.epsilon) and est.n_params == 2
    assert "forgetting=0.9" in repr(est)


@settings(max_examples=80, deadline=None)
@given(seq=st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10)),
                    min_size=1, max_size=40),
       g=st.floats(0.1, 100.0), rho=st.floats(0.8, 1.0))
def test_property_gamma_stays_positive_definite(seq, g, rho):
    est = RecursiveLeastSquares([0.0, 0.0], Gamma0=g, forgetting=rho)
    psis, ys = [], []
    for a, b, y in seq:
        est.update([a, b], y)
        psis.append(np.array([a, b]))
        ys.append(y)
    np.testing.assert_allclose(est.Gamma, est.Gamma.T, atol=0)
    assert np.linalg.eigvalsh(est.Gamma).min() > 0
    theta, _ = batch(np.zeros(2), g * np.eye(2), psis, ys, rho)
    np.testing.assert_allclose(est.theta, theta, rtol=1e-6, atol=1e-6 * (1 + np.abs(theta).max()))


@pytest.mark.parametrize("kwargs,exc,msg", [
    (dict(forgetting=0.0), GPCDesignError, r"forgetting must be a number in \(0, 1\], got 0.0"),
    (dict(forgetting=-0.1), GPCDesignError, r"forgetting must be a number in \(0, 1\], got -0.1"),
    (dict(forgetting=1.5), GPCDesignError, r"forgetting must be a number in \(0, 1\], got 1.5"),
    (dict(forgetting=float("nan")), GPCDesignError, r"forgetting must be a number in \(0, 1\], got nan"),
    (dict(forgetting=True), GPCDesignError, r"forgetting must be a number in \(0, 1\], got True"),
    (dict(forgetting="1"), GPCDesignError, r"forgetting must be a number in \(0, 1\], got '1'"),
    (dict(Gamma0=0.0), GPCDesignError, r"Gamma0 must be positive definite: .* got 0.0"),
    (dict(Gamma0=-10.0), GPCDesignError, r"Gamma0 must be positive definite: .* got -10.0"),
    (dict(Gamma0=float("nan")), GPCDesignError, r"Gamma0 must be positive definite: .* got nan"),
    (dict(Gamma0=[[1.0, 2.0], [2.0, 1.0]]), GPCDesignError,
     r"Gamma0 must be positive definite, got eigenvalues \[-1.0, 3.0\]"),
    (dict(Gamma0=[[1.0, 0.0], [0.0, 0.0]]), GPCDesignError, r"Gamma0 must be positive definite, got eigenvalues"),
    (dict(Gamma0=[[1.0, 0.5], [0.0, 1.0]]), GPCDesignError, r"Gamma0 must be symmetric positive definite"),
    (dict(Gamma0=np.eye(3)), DimensionError,
     r"Gamma0 must be a positive number or a 2 x 2 matrix, got shape \(3, 3\)"),
    (dict(Gamma0=[[1.0, np.inf], [np.inf, 1.0]]), DimensionError, r"Gamma0 contains NaN or Inf"),
    (dict(Gamma0="big"), DimensionError, r"Gamma0 must be a positive number or a 2 x 2 matrix, got 'big'"),
    (dict(theta0=[]), DimensionError, r"theta0 must have at least one entry"),
    (dict(theta0=[0.0, np.nan]), DimensionError, r"theta0 contains NaN or Inf"),
    (dict(theta0=[[0.0, 1.0]]), DimensionError, r"theta0 must be a 1-D array, got shape \(1, 2\)"),
])
def test_bad_input(kwargs, exc, msg):
    kw = {"theta0": [0.0, 0.0], **kwargs}
    with pytest.raises(exc, match=msg) as info:
        RecursiveLeastSquares(**kw)
    assert isinstance(info.value, MpcgenError) and isinstance(info.value, ValueError)


def test_bad_calls():
    est = RecursiveLeastSquares([0.0, 0.0])
    with pytest.raises(DimensionError, match=r"psi must have 2 entries, got 3"):
        est.update([1.0, 2.0, 3.0], 1.0)
    with pytest.raises(DimensionError, match=r"y must be a finite number, got nan"):
        est.update([1.0, 2.0], float("nan"))
    with pytest.raises(DimensionError, match=r"psi contains NaN or Inf"):
        est.predict([1.0, np.inf])
    with pytest.raises(DimensionError, match=r"y_past needs at least n = 2 values"):
        arx_regressor([1.0], [1.0, 2.0], 2, 0)
    with pytest.raises(DimensionError, match=r"u_past needs at least delay \+ m = 3 values"):
        arx_regressor([1.0], [1.0, 2.0], 1, 1, delay=2)
    with pytest.raises(GPCDesignError, match=r"delay must be >= 1, got 0"):
        arx_regressor([1.0], [1.0], 1, 0, delay=0)
    with pytest.raises(GPCDesignError, match=r"m must be an integer >= 0, got 1.0"):
        arx_regressor([1.0], [1.0], 1, 1.0)


def _c_update(theta, Gamma, psi, y, rho):
    """stc.c.j2's RLS step (no outlier, no reset) in scalar floats: each dot from 0.0 in index order."""
    n = len(theta)

    def dot(a, b):
        acc = 0.0
        for i in range(n):
            acc = acc + a[i] * b[i]
        return acc

    eps = y - dot(theta, psi)
    Gpsi = [dot(Gamma[i], psi) for i in range(n)]
    denom = rho + dot(psi, Gpsi)
    gain = eps / denom
    theta = [theta[i] + Gpsi[i] * gain for i in range(n)]
    Gn = [[(Gamma[i][j] - Gpsi[i] * Gpsi[j] / denom) / rho for j in range(n)] for i in range(n)]
    return theta, [[0.5 * (Gn[i][j] + Gn[j][i]) for j in range(n)] for i in range(n)]


@pytest.mark.parametrize("n_params", [2, 3, 5])
def test_update_is_the_generated_c_operation_for_operation(n_params):
    # numpy's Gamma @ psi (BLAS dgemv, fused multiply-adds) differed from the C in the last bit for 42 % of
    # the 2 x 2 products; verify's closed loop on first_order_stc amplified it to 9e-10 (tests/test_stc_closed_loop.py)
    rng = np.random.default_rng(n_params)
    for _ in range(50):
        M = rng.standard_normal((n_params, n_params))
        rho = float(rng.uniform(0.9, 1.0))
        est = RecursiveLeastSquares(rng.standard_normal(n_params), Gamma0=M @ M.T + np.eye(n_params),
                                    forgetting=rho)
        theta, Gamma = est.theta.tolist(), est.Gamma.tolist()
        for _ in range(5):
            psi, y = rng.standard_normal(n_params), float(rng.standard_normal())
            est.update(psi, y)
            theta, Gamma = _c_update(theta, Gamma, psi.tolist(), y, rho)
            assert est.theta.tolist() == theta and est.Gamma.tolist() == Gamma


def test_ordered_dot_sums_in_index_order_and_refuses_other_shapes():
    a, b = [1e16, 1.0, -1e16], [1.0, 1.0, 1.0]
    assert ordered_dot(a, b) == 0.0            # (1e16 + 1) rounds to 1e16 before -1e16 is added
    assert ordered_dot(b, [1.0, 2.0, 3.0]) == 6.0
    with pytest.raises(DimensionError, match=r"same length, got shapes \(3,\) and \(2,\)"):
        ordered_dot(a, [1.0, 2.0])
    with pytest.raises(DimensionError, match="1-D"):
        ordered_dot(np.eye(2), np.eye(2))
