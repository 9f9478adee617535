"""Optimal GPC of Kobayashi et al. 1999: gains (eqs 18-24), asymptotics (27-28), integrator (29-36, 44), Kalman (37)."""

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings, strategies as st

import mpcgen
from mpcgen.control import KalmanPredictor, OptimalGPC, pole_loci, stabilizing_lambda_range, steady_state_gains
from mpcgen.plant.prediction import prediction_matrices


def run(sysd, ctrl, T, r=1.0, du=0.0, t_dist=10**9, output_feedback=False, x0=None):
    """Closed loop on the linear plant; du is an input disturbance from t_dist on."""
    x = np.zeros(sysd.nx) if x0 is None else np.array(x0, float)
    ctrl.reset(x0)
    ys, us, sig = [], [], []
    for t in range(T):
        y = sysd.C @ x
        u = ctrl.step(y if output_feedback else x, r)
        x = sysd.A @ x + sysd.B @ (u + (du if t >= t_dist else 0.0))
        ys.append(y.copy()); us.append(u.copy()); sig.append(np.copy(ctrl.sigma))
    return np.array(ys), np.array(us), np.array(sig)


def test_law_is_first_move_of_the_optimum(tank):
    """u(t) = Phi R - F x equals the first entry of argmin J (eq 3), checked by solving the QP directly."""
    N, lam = 30, 0.1
    g = OptimalGPC(tank, N, lam)
    rng = np.random.default_rng(1)
    G1, G2 = prediction_matrices(tank, N)
    for _ in range(5):
        x = rng.standard_normal(2)
        r = rng.standard_normal(N + 1)
        ubar = (g.Tu @ r[[N]]).item()
        R = r[1:]
        # minimise |G1 U + G2 x - R|^2 + lam |U - ubar|^2 by least squares
        M = np.vstack([G1, np.sqrt(lam) * np.eye(N)])
        rhs = np.concatenate([R - G2 @ x, np.sqrt(lam) * ubar * np.ones(N)])
        U = np.linalg.lstsq(M, rhs, rcond=None)[0]
        assert g.law(x, r)[0] == pytest.approx(U[0], abs=1e-10)


def test_steady_state_gains_eq18(tank):
    Tx, Tu = steady_state_gains(tank)
    assert np.allclose(tank.A @ Tx + tank.B @ Tu, Tx) and np.allclose(tank.C @ Tx, 1)
    # continuous tank: x1 = r, x2 = 0.0156/0.0128 r, u = 0.0213/0.0531 x2
    assert Tx[1, 0] == pytest.approx(0.0156 / 0.0128, rel=1e-9)
    assert Tu[0, 0] == pytest.approx(0.0156 / 0.0128 * 0.0213 / 0.0531, rel=1e-9)


def test_unit_dc_gain_and_stability(tank):
    g = OptimalGPC(tank, 30, 0.1)
    assert g.is_stable()
    assert g.dc_gain() == pytest.approx(np.eye(1), abs=1e-12)
    y, u, _ = run(tank, g, 600)
    assert y[-1, 0] == pytest.approx(1.0, abs=1e-9)
    assert u[-1, 0] == pytest.approx(g.Tu[0, 0], abs=1e-9)


def test_lambda_to_zero_gives_zeros_and_origin_eq27(tank):
    A, B, C = tank.A, tank.B, tank.C
    Pi27 = A - B @ np.linalg.inv(C @ B) @ C @ A
    ref = np.sort_complex(np.linalg.eigvals(Pi27))
    expected = np.sort_complex(np.concatenate([tank.zeros(), [0.0]]))
    assert np.allclose(ref, expected, atol=1e-9)
    poles = np.sort_complex(OptimalGPC(tank, 30, 1e-14).poles())
    assert np.allclose(poles, expected, atol=1e-6)


def test_lambda_to_infinity_gives_open_loop_eq28(tank):
    poles = np.sort_complex(OptimalGPC(tank, 30, 1e10).poles())
    assert np.allclose(poles, np.sort_complex(tank.poles()), atol=1e-7)
    loci = pole_loci(tank, 30, [1e-3, 1e-1, 1e1, 1e3])
    assert loci.shape == (4, 2)
    assert np.all(np.abs(loci) < 1)


def test_stabilizing_range_of_unstable_plant():
    """x+ = 1.2 x + u: stable for small lambda (deadbeat), unstable as lambda -> inf (eq 28)."""
    sysd = mpcgen.DiscreteLTI([[1.2]], [[1.0]], [[1.0]], Ts=1.0)
    lams = np.logspace(-3, 3, 61)
    runs = stabilizing_lambda_range(sysd, 5, lams)
    assert len(runs) == 1 and runs[0][0] == lams[0] and runs[0][1] < lams[-1]
    hi = runs[0][1]
    assert OptimalGPC(sysd, 5, hi).is_stable()
    assert not OptimalGPC(sysd, 5, lams[lams > hi][0]).is_stable()


@pytest.mark.parametrize("xi", [0.0, 0.5, 0.9])
def test_integrator_keeps_the_set_point_response(tank, xi):
    """Section 2.3: without model error sigma stays 0, the response equals the integrator-free one."""
    y0, u0, _ = run(tank, OptimalGPC(tank, 30, 0.1), 150)
    y1, u1, s1 = run(tank, OptimalGPC(tank, 30, 0.1, xi=xi), 150)
    assert np.max(np.abs(y1 - y0)) < 1e-12 and np.max(np.abs(u1 - u0)) < 1e-12
    assert np.max(np.abs(s1)) < 1e-12


def test_h_is_zero_for_constant_set_point_eq36(tank):
    g = OptimalGPC(tank, 30, 0.1, xi=0.5)
    R = np.ones(30)
    assert g.h(np.ones(1), R) == pytest.approx(np.zeros(1), abs=1e-12)
    r = np.concatenate([np.zeros(5), np.ones(26)])     # a step ahead: h != 0 in the transient
    assert abs(g.h(r[:1], r[1:])[0]) > 1e-3


def test_integrator_rejects_input_disturbance(tank):
    """A constant 1.5 V input disturbance (section 3.2): offset -> 0 with the integrator; the peak grows with xi."""
    peaks = []
    for xi in (0.0, 0.5, 0.9):
        y, _, _ = run(tank, OptimalGPC(tank, 30, 0.1, xi=xi), 600, du=1.5, t_dist=150)
        assert y[-1, 0] == pytest.approx(1.0, abs=1e-6)
        peaks.append(np.max(np.abs(y[150:, 0] - 1.0)))
    assert peaks[0] < peaks[1] < peaks[2]
    y, _, _ = run(tank, OptimalGPC(tank, 30, 0.1), 600, du=1.5, t_dist=150)
    assert abs(y[-1, 0] - 1.0) > 0.1                       # without the integrator an offset remains


def test_kalman_output_feedback_equals_state_feedback(tank):
    """Eq (37): from a steady initial state with no model error the estimate is exact."""
    ys, us, _ = run(tank, OptimalGPC(tank, 30, 0.1, xi=0.5), 200)
    yo, uo, _ = run(tank, OptimalGPC(tank, 30, 0.1, xi=0.5, observer="kalman"), 200, output_feedback=True)
    assert np.max(np.abs(yo - ys)) < 1e-12 and np.max(np.abs(uo - us)) < 1e-12


def test_kalman_gain_matches_riccati(tank):
    k = KalmanPredictor(tank)
    P = sla.solve_discrete_are(tank.A.T, tank.C.T, tank.B @ tank.B.T, 1e-3 * np.eye(1))
    assert np.allclose(k.K, tank.A @ P @ tank.C.T / (tank.C @ P @ tank.C.T + 1e-3))
    assert np.all(np.abs(np.linalg.eigvals(tank.A - k.K @ tank.C)) < 1)
    import control
    L, _, _ = control.dlqe(tank.A, np.eye(2), tank.C, tank.B @ tank.B.T, 1e-3)
    assert np.allclose(k.K, L, atol=1e-9)          # python-control's dlqe is the same predictor form


def test_one_kalman_gain_for_the_predictor_and_the_filter(tank):
    """KalmanPredictor (eq 37) and the offset-free KalmanFilter share kalman_gain: K = A L, one P."""
    from mpcgen.control.estimation import DisturbanceModel, KalmanFilter

    k = KalmanPredictor(tank, meas_var=2e-3)
    f = KalmanFilter(tank, DisturbanceModel(tank, "none"), meas_cov=2e-3)
    assert np.allclose(k.P, f.P, rtol=1e-12, atol=0)
    assert np.allclose(k.K, tank.A @ f.L, rtol=1e-12, atol=0)
    assert not np.allclose(k.K, f.L, rtol=1e-3)              # the two forms differ: the test can tell them apart


def test_kalman_gain_refusals():
    from mpcgen.control.estimation import kalman_gain
    from mpcgen.plant.lti import DiscreteLTI

    hidden = DiscreteLTI(np.diag([2.0, 0.5]), [[1.0], [1.0]], [[0.0, 1.0]], Ts=1.0)   # unstable mode not seen
    with pytest.raises(mpcgen.LTIError, match=r"^Kalman predictor: the Riccati equation has no stabilising "):
        KalmanPredictor(hidden)
    with pytest.raises(mpcgen.LTIError, match=r"^Kalman filter: .*\); check the disturbance model"):
        kalman_gain(hidden.A, hidden.C, np.eye(2), np.eye(1), "filter", "Kalman filter",
                    "; check the disturbance model")
    with pytest.raises(ValueError, match="form must be 'filter' or 'predictor', got 'smoother'"):
        kalman_gain(hidden.A, hidden.C, np.eye(2), np.eye(1), "smoother", "Kalman filter")


def test_kalman_recovers_from_a_wrong_initial_estimate(tank):
    g = OptimalGPC(tank, 30, 0.1, xi=0.5, observer="kalman")
    x = np.array([0.5, -0.3])
    g.reset()
    for _ in range(400):
        u = g.step(tank.C @ x, 1.0)
        x = tank.A @ x + tank.B @ u
    assert (tank.C @ x)[0] == pytest.approx(1.0, abs=1e-6)
    assert np.allclose(g.xhat, x, atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), nx=st.integers(2, 4), m=st.integers(1, 2), N=st.integers(4, 20),
       lam=st.floats(1e-3, 10.0))
def test_random_plants_unit_dc_gain(seed, nx, m, N, lam):
    """Any square plant without a zero at 1: stable closed loops have unit DC gain; MIMO by blocks."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((nx, nx))
    A *= 0.9 / max(1e-9, np.max(np.abs(np.linalg.eigvals(A))))
    sysd = mpcgen.DiscreteLTI(A, rng.standard_normal((nx, m)), rng.standard_normal((m, nx)), Ts=1.0)
    try:
        g = OptimalGPC(sysd, N, lam, d=1)
    except mpcgen.LTIError:
        return  # zero at z = 1 (or singular ẼB): rejected with a clear error
    if g.is_stable():
        assert np.allclose(g.dc_gain(), np.eye(m), atol=1e-8)


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(N=30, lam=-1.0), "positive semidefinite"),
    (dict(N=30, lam=float("nan")), "NaN"),
    (dict(N=30, lam=0.1, xi=1.0), "xi must be in [0, 1)"),
    (dict(N=30, lam=0.1, observer="luenberger"), "observer must be"),
    (dict(N=30, lam=[0.1, 0.2]), "must be a scalar, 1 diagonal entries"),
])
def test_bad_arguments(tank, kwargs, fragment):
    with pytest.raises(mpcgen.MpcgenError) as info:
        OptimalGPC(tank, **kwargs)
    assert fragment in str(info.value)


def test_step_checks_sizes(tank):
    g = OptimalGPC(tank, 30, 0.1)
    with pytest.raises(mpcgen.DimensionError, match="expects the state x"):
        g.step([1.0], 1.0)
    with pytest.raises(mpcgen.DimensionError, match="r_future must hold"):
        g.step([0.0, 0.0], np.ones(5))
