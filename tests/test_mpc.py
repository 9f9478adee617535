"""General linear MPC condensed to the dense QP: LQR equivalence, constraints, the maglev at 1 ms."""

import numpy as np
import pytest
import control

import mpcgen
from conftest import MODELS
from mpcgen.control.mpc import MPC as _MPC
from mpcgen.qp.rows import Constraints
from mpcgen.app.sim import LinearPlant, NonlinearPlant, simulate


def MPC(*args, solver="quadprog", **kw):
    """The exact backend for these tests."""
    return _MPC(*args, solver=solver, **kw)


@pytest.fixture(scope="module")
def maglev():
    model = mpcgen.load_model(MODELS / "maglev.py")
    op = model.equilibrium()
    return model, op, model.linearize(op).discretize(1e-3)


def test_unconstrained_first_move_is_lqr(maglev):
    """With P = DARE and S = 0 the finite-horizon optimum is the LQR law (python-control's dlqr)."""
    _, _, sysd = maglev
    Q = np.diag([1e6, 1.0, 1.0])
    m = MPC(sysd, 20, Q, 1e-2)
    K, _, _ = control.dlqr(sysd.A, sysd.B, Q, 1e-2)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.standard_normal(3) * [1e-3, 1e-2, 1e-1]
        m.reset()
        u = m.step(x, 0.0)
        assert u[0] == pytest.approx(-(K @ x)[0], rel=1e-9, abs=1e-12)


def test_tracking_target(maglev):
    """A set point on z_a: the unconstrained MPC drives the linear plant to x_s = Tx r."""
    _, _, sysd = maglev
    m = MPC(sysd, 20, np.diag([1e6, 1.0, 1.0]), 1e-2)
    res = simulate(LinearPlant(sysd), m, 400, r=2e-4)
    assert res.y[-1, 0] == pytest.approx(2e-4, rel=1e-6)


def test_amplifier_limit_on_nonlinear_maglev(maglev):
    """Regulating a 1 mm initial displacement with |V - V_eq| <= 8 V on the nonlinear plant (1 ms).

    With 5 V the linear model still recovers, but the nonlinear plate reaches the magnet: the
    force grows as 1/Z^2 as the gap closes, faster than the limited voltage can cut the current.
    """
    model, op, sysd = maglev
    m = MPC(sysd, 20, np.diag([1e6, 1.0, 1.0]), 1e-2, constraints=Constraints(u_min=-8.0, u_max=8.0))
    plant = NonlinearPlant(model, Ts=1e-3, op=op)
    res = simulate(plant, m, 600, x0=np.array([1e-3, 0, 0]))
    du = res.u[:, 0] - op.u[0]
    assert du.min() >= -8.0 - 1e-9 and du.max() <= 8.0 + 1e-9
    assert np.isclose(du.min(), -8.0)                                 # the limit is active
    assert abs(res.x[-1, 0]) < 1e-5


def test_rate_and_soft_output_bounds(maglev):
    _, _, sysd = maglev
    c = Constraints(u_min=-5, u_max=5, du_min=-1.0, du_max=1.0, y_max=0.2e-3)
    m = MPC(sysd, 20, np.diag([1e6, 1.0, 1.0]), 1e-2, constraints=c)
    res = simulate(LinearPlant(sysd), m, 300, x0=[1e-4, 0, 0], r=1e-4)
    du = np.diff(np.concatenate([[0.0], res.u[:, 0]]))
    assert np.all(np.abs(du) <= 1.0 + 1e-9)
    assert res.y.max() <= 0.2e-3 + 1e-6


@pytest.mark.parametrize("kw, fragment", [
    (dict(Q=-1.0, R=1.0), "Q must be positive semidefinite"),
    (dict(Q=1.0, R=[[1.0, 0], [0, 1.0]]), "R must be a scalar, 1 diagonal entries or 1x1"),
    (dict(Q=0.0, R=0.0, P=np.eye(3)), "R = [0.0], S = [0.0] and P do not make the QP strictly convex"),
    (dict(Q=1.0, R=1.0, P="lqr"), "P must be a matrix or 'dare'"),
])
def test_bad_weights(maglev, kw, fragment):
    _, _, sysd = maglev
    with pytest.raises(mpcgen.MpcgenError) as info:
        MPC(sysd, 10, **kw)
    assert fragment in str(info.value)
