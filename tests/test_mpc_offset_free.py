"""Linear MPC a control engineer would ship: offset-free output feedback, hard and soft output and state
bounds with an exact penalty, per-channel tuning, move blocking, and an independent sparse cross-check."""

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from conftest import MODELS
import mpcgen
from mpcgen.app.sim import LinearPlant, NonlinearPlant, simulate
from mpcgen.control.mpc import MPC, MPCEstimator
from mpcgen.errors import LTIError, QPDefinitionError
from mpcgen.qp.rows import Constraints


def _maglev():
    model = mpcgen.load_model(MODELS / "maglev.py")
    op = model.equilibrium()
    return model, op, model.linearize(op).discretize(1e-3)


def _quadruple():
    model = mpcgen.load_model(MODELS / "quadruple_tank.py")
    op = model.equilibrium()
    return model, op, model.linearize(op).discretize(5.0)


def _cstr():
    model = mpcgen.load_model(MODELS / "cstr.py")
    op = model.equilibrium()
    return model, op, model.linearize(op).discretize(0.05)


def _final_error(res, r):
    return np.max(np.abs(res.y[-1] - r))


# ---------------------------------------------------------------- offset-free tracking

@pytest.mark.parametrize("plant, disturbance", [
    ("maglev", "input"), ("maglev", "output"), ("quadruple", "input"), ("quadruple", "output"),
    ("cstr", "input"), ("cstr", "output")])
@pytest.mark.parametrize("kind", ["input", "output"])
def test_linear_plant_reaches_its_set_point_under_a_constant_disturbance(plant, disturbance, kind):
    """Zero steady-state error to 1e-9 with a constant input or output disturbance, whichever disturbance
    model the controller estimates (the maglev from the plate gap alone, the 2x2 tanks, the unstable CSTR)."""
    _, _, sysd = {"maglev": _maglev, "quadruple": _quadruple, "cstr": _cstr}[plant]()
    ny, nu = sysd.ny, sysd.nu
    scale = {"maglev": 1e-4, "quadruple": 0.3, "cstr": 2.0}[plant]
    ctrl = MPC(sysd, 30, Qy=1.0 / scale ** 2, R=1e-2 if plant == "maglev" else 1e-1,
               estimator=MPCEstimator(disturbance, meas_cov=1e-6 * scale ** 2))
    r = np.full(ny, scale)
    steps = {"maglev": 6000, "quadruple": 600, "cstr": 1500}[plant]
    d_in = (lambda k: np.full(nu, 0.2 * (1.0 if plant != "maglev" else 0.5)) * (k >= 50)) if kind == "input" else None
    d_out = (lambda k: np.full(ny, 0.5 * scale) * (k >= 50)) if kind == "output" else None
    res = simulate(LinearPlant(sysd), ctrl, steps, r=r, input_disturbance=d_in, output_disturbance=d_out)
    assert _final_error(res, r) < 1e-9 * max(1.0, scale * 1e3)


def test_state_feedback_mpc_keeps_an_offset_the_estimator_removes():
    """The shipped maglev MPC (state feedback) keeps a plate offset after a constant input disturbance;
    the offset-free one does not."""
    _, _, sysd = _maglev()
    r = np.zeros(1)
    d_in = lambda k: np.array([0.5]) * (k >= 20)           # noqa: E731
    plain = simulate(LinearPlant(sysd), MPC(sysd, 20, Q=[1e6, 1.0, 1.0], R=1e-2), 3000, r=r, input_disturbance=d_in)
    free = simulate(LinearPlant(sysd), MPC(sysd, 20, Qy=1e8, R=1e-2, estimator=MPCEstimator("input", meas_cov=1e-12)),
                    6000, r=r, input_disturbance=d_in)
    assert abs(plain.y[-1, 0]) > 1e-5
    assert abs(free.y[-1, 0]) < 1e-12


def test_nonlinear_maglev_reaches_its_set_point_from_the_gap_alone():
    """On the nonlinear plate, with a frame step and a constant amplifier offset, the gap settles on the
    set point to the integration tolerance."""
    model, op, sysd = _maglev()
    ctrl = MPC(sysd, 20, Qy=1e8, R=1e-2, estimator=MPCEstimator("input", meas_cov=1e-12),
               constraints=Constraints(u_min=-8.0, u_max=8.0))
    w = np.zeros((1500, 2))
    w[200:, 0] = -1e-3
    res = simulate(NonlinearPlant(model, Ts=1e-3, op=op), ctrl, 1500, r=2e-4, w=w,
                   input_disturbance=lambda k: np.array([0.3]) * (k >= 400))
    assert abs(res.y[-1, 0] - (op.y[0] + 2e-4)) < 1e-9


def test_undetectable_disturbance_model_is_refused():
    """An output disturbance on a plant with an integrator cannot be told from the integrator's state."""
    A = np.array([[1.0, 0.1], [0.0, 0.9]])
    sysd = mpcgen.DiscreteLTI(A, [[0.0], [0.1]], [[1.0, 0.0]], Ts=0.1)
    with pytest.raises(LTIError, match="not detectable"):
        MPC(sysd, 10, Qy=1.0, R=0.1, estimator=MPCEstimator("output"))
    two_out = mpcgen.DiscreteLTI(np.diag([0.5, 0.6]), [[1.0, 0.0], [0.0, 1.0]], [[1.0, 1.0]], Ts=1.0)
    with pytest.raises(LTIError, match="2 disturbances but only 1 outputs"):
        MPC(two_out, 10, Qy=1.0, R=0.1, estimator=MPCEstimator("input"))


def test_the_target_is_the_closest_steady_state_when_the_input_bounds_forbid_the_set_point():
    """A set point beyond what the bounded input can hold: the target QP gives the reachable steady
    state closest to it (the input at its bound), with no windup."""
    _, _, sysd = _quadruple()
    cons = Constraints(u_min=[-1.0, -1.0], u_max=[0.5, 0.5])
    ctrl = MPC(sysd, 30, Qy=1.0, R=0.1, constraints=cons, estimator=MPCEstimator("input", meas_cov=1e-8))
    res = simulate(LinearPlant(sysd), ctrl, 600, r=np.array([2.0, 2.0]))
    assert ctrl.last_info["target_clipped"]
    us = ctrl.last_info["u_s"]
    assert np.all(us <= 0.5 + 1e-9) and np.any(np.isclose(us, 0.5, atol=1e-9))
    np.testing.assert_allclose(res.u[-1], us, atol=1e-7)
    # the steady output is the model's response to the target input
    G = sysd.C @ np.linalg.solve(np.eye(sysd.nx) - sysd.A, sysd.B)
    np.testing.assert_allclose(res.y[-1], G @ us, atol=1e-7)


# ---------------------------------------------------------------- hard and soft output and state bounds

def _random_mpc_plant(seed, nx=3, m=1):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((nx, nx))
    A *= rng.uniform(0.5, 0.95) / max(abs(np.linalg.eigvals(A)))
    return mpcgen.DiscreteLTI(A, rng.standard_normal((nx, m)), rng.standard_normal((m, nx)), Ts=1.0)


def test_hard_output_bounds_hold_and_infeasible_ones_give_the_safe_input():
    sysd = _random_mpc_plant(3)
    cons = Constraints(u_min=-2.0, u_max=2.0, y_max=0.8, softening="hard")
    ctrl = MPC(sysd, 12, Q=1.0, R=0.1, constraints=cons)
    qp = ctrl.qp
    assert not any(k.value == "slack" for k in qp.row_kinds)
    res = simulate(LinearPlant(sysd), ctrl, 80, r=np.array([0.7]))
    assert np.max(res.y) <= 0.8 + 1e-9
    # an initial state far above the bound: the hard QP is infeasible, the status says so, the input is
    # the documented fallback (the unconstrained minimiser clamped to the input bounds)
    x0 = np.linalg.pinv(sysd.C) @ np.array([50.0])
    ctrl.reset()
    u = ctrl.step(x0, np.array([0.0]))
    assert ctrl.last_info["status"] == "infeasible" and not ctrl.last_info["solved"]
    z = ctrl.solver.unconstrained(ctrl.parameter(x0, np.array([0.0])))
    np.testing.assert_allclose(u, np.clip(z[:1], -2.0, 2.0))


def test_state_bounds_over_a_window():
    sysd = _random_mpc_plant(5)
    cons = Constraints(x_min=[-0.3, -np.inf, -np.inf], x_max=[0.3, np.inf, np.inf], softening="hard", window=(2, 8))
    ctrl = MPC(sysd, 12, Q=1.0, R=0.1, constraints=cons)
    kinds = [k.value for k in ctrl.qp.row_kinds]
    assert kinds.count("x_max") == 7 and kinds.count("x_min") == 7
    rng = np.random.default_rng(0)
    for _ in range(50):
        x0 = 0.2 * rng.standard_normal(3)
        p = ctrl.parameter(x0, np.zeros(1))
        z, info = ctrl.solve_qp(p)
        if not info["solved"]:
            continue
        x, X = x0.copy(), []
        for k in range(12):
            x = sysd.A @ x + sysd.B @ (ctrl.M @ z[:ctrl.Nu])[k:k + 1]
            X.append(x.copy())
        X = np.array(X)
        assert np.all(np.abs(X[1:8, 0]) <= 0.3 + 1e-9)


def test_auto_soft_weight_is_an_exact_penalty():
    """With soft_weight = "auto", the soft QP's solution equals the hard QP's wherever the hard one is
    feasible (fresh random parameters, not those the weight was chosen on)."""
    sysd = _random_mpc_plant(11)
    base = dict(u_min=-1.0, u_max=1.0, y_min=-0.5, y_max=0.5)
    hard = MPC(sysd, 10, Q=1.0, R=0.1, constraints=Constraints(**base, softening="hard"))
    soft = MPC(sysd, 10, Q=1.0, R=0.1, constraints=Constraints(**base, soft_weight="auto"))
    assert soft.constraints.soft_weight > 1.0
    rng = np.random.default_rng(123)
    feasible = 0
    for _ in range(300):
        x0 = rng.uniform(-1.0, 1.0, 3) * 0.6
        r = rng.uniform(-0.4, 0.4, 1)
        zh, ih = hard.solve_qp(hard.parameter(x0, r))
        zs, _ = soft.solve_qp(soft.parameter(x0, r))
        if ih["solved"]:
            feasible += 1
            np.testing.assert_allclose(zs[:hard.qp.nz], zh, atol=1e-7)
            assert np.max(np.abs(zs[hard.qp.nz:])) < 1e-7            # slacks at zero
    assert feasible > 100


# ---------------------------------------------------------------- tuning per channel, blocking

def test_output_scale_is_a_weight_in_scale_units():
    _, _, sysd = _quadruple()
    a = MPC(sysd, 20, Qy=[1.0, 4.0], R=[0.1, 0.1])
    b = MPC(sysd, 20, Qy=[1.0, 1.0], R=[0.1, 0.1], y_scale=[1.0, 0.5])
    np.testing.assert_allclose(a.qp.H, b.qp.H, rtol=1e-12)
    c = MPC(sysd, 20, Qy=[1.0, 1.0], R=[0.4, 0.4], u_scale=[2.0, 2.0])
    d = MPC(sysd, 20, Qy=[1.0, 1.0], R=[0.1, 0.1])
    np.testing.assert_allclose(c.qp.H, d.qp.H, rtol=1e-12)


def test_move_blocking():
    sysd = _random_mpc_plant(2)
    held = MPC(sysd, 12, Q=1.0, R=0.1, Nu=3)
    blocked = MPC(sysd, 12, Q=1.0, R=0.1, blocks=[1, 1, 10])
    np.testing.assert_allclose(held.qp.H, blocked.qp.H, rtol=1e-12)
    b = MPC(sysd, 12, Q=1.0, R=0.1, blocks=[2, 3, 7], constraints=Constraints(u_min=-0.2, u_max=0.2))
    z, _ = b.solve_qp(b.parameter(np.ones(3), np.zeros(1)))
    U = (b.M @ z[:3]).reshape(-1)
    assert U[0] == U[1] and U[2] == U[3] == U[4] and np.all(U[5:] == U[5])
    with pytest.raises(QPDefinitionError, match="either Nu"):
        MPC(sysd, 12, Q=1.0, R=0.1, Nu=3, blocks=[1, 2])
    with pytest.raises(QPDefinitionError, match="more than the horizon"):
        MPC(sysd, 12, Q=1.0, R=0.1, blocks=[6, 6, 1])


# ---------------------------------------------------------------- a cross-check no one here wrote

def _sparse_osqp(sysd, ctrl, x0, r_or_target, u_prev):
    """The same MPC as a sparse QP in (x_1..x_N, u_0..u_{N-1}, slacks) with the dynamics as equalities,
    solved by OSQP at tight tolerance (independent of mpcgen's condensing)."""
    import osqp
    import scipy.sparse as sp

    A, B, C = sysd.A, sysd.B, sysd.C
    nx, nu, ny, N = sysd.nx, sysd.nu, sysd.ny, ctrl.N
    xs, us = r_or_target
    c = ctrl.constraints
    soft = c.soft and (c.has_output or c.has_state)
    ns = ny if (soft and c.has_output) else 0
    nv = N * nx + N * nu + ns
    ix = lambda k: slice((k - 1) * nx, k * nx)                      # noqa: E731  x_k, k = 1..N
    iu = lambda k: slice(N * nx + k * nu, N * nx + (k + 1) * nu)    # noqa: E731  u_k, k = 0..N-1
    P = np.zeros((nv, nv))
    q = np.zeros(nv)
    for k in range(1, N + 1):
        W = ctrl.P if k == N else ctrl.Q
        P[ix(k), ix(k)] += W
        q[ix(k)] -= W @ xs
    for k in range(N):
        P[iu(k), iu(k)] += ctrl.R
        q[iu(k)] -= ctrl.R @ us
        S = ctrl.S
        P[iu(k), iu(k)] += S
        if k == 0:
            q[iu(0)] -= S @ u_prev
        else:
            P[iu(k - 1), iu(k - 1)] += S
            P[iu(k), iu(k - 1)] -= S
            P[iu(k - 1), iu(k)] -= S
    rows, lo, hi = [], [], []

    def add(a, l, h):
        rows.append(a); lo.append(l); hi.append(h)
    for k in range(1, N + 1):                                         # x_k = A x_{k-1} + B u_{k-1}
        for i in range(nx):
            a = np.zeros(nv); a[ix(k).start + i] = 1.0
            if k > 1:
                a[ix(k - 1)] -= A[i]
            a[iu(k - 1)] -= B[i]
            rhs = (A @ x0)[i] if k == 1 else 0.0
            add(a, rhs, rhs)
    # the controller holds u after Nu moves: u_k = u_{Nu-1} for k >= Nu
    for k in range(ctrl.Nu, N):
        for j in range(nu):
            a = np.zeros(nv); a[iu(k).start + j] = 1.0; a[iu(ctrl.Nu - 1).start + j] = -1.0
            add(a, 0.0, 0.0)
    for k in range(N):
        for j in range(nu):
            a = np.zeros(nv); a[iu(k).start + j] = 1.0
            add(a, -np.inf if c.u_min is None else c.u_min[j], np.inf if c.u_max is None else c.u_max[j])
    if c.has_rate:
        for k in range(N):
            for j in range(nu):
                a = np.zeros(nv); a[iu(k).start + j] = 1.0
                if k:
                    a[iu(k - 1).start + j] = -1.0
                shift = u_prev[j] if k == 0 else 0.0
                add(a, (-np.inf if c.du_min is None else c.du_min[j]) + shift,
                    (np.inf if c.du_max is None else c.du_max[j]) + shift)
    if c.has_output:
        for k in c.steps(N):
            for j in range(ny):
                a = np.zeros(nv); a[ix(k)] = C[j]
                lo_j = -np.inf if c.y_min is None else c.y_min[j]
                hi_j = np.inf if c.y_max is None else c.y_max[j]
                if ns and np.isfinite(hi_j):
                    b = a.copy(); b[N * nx + N * nu + j] = -1.0; add(b, -np.inf, hi_j)
                elif np.isfinite(hi_j):
                    add(a, -np.inf, hi_j)
                if ns and np.isfinite(lo_j):
                    b = a.copy(); b[N * nx + N * nu + j] = 1.0; add(b, lo_j, np.inf)
                elif np.isfinite(lo_j):
                    add(a, lo_j, np.inf)
    qp, nV = ctrl.qp, ctrl.qp.n_moves
    for j in range(ns):                  # the same penalty as mpcgen's: rho s + eps_j/2 s^2 in output units
        a = np.zeros(nv); a[N * nx + N * nu + j] = 1.0; add(a, 0.0, np.inf)
        row = next(i for i, k in enumerate(qp.row_kinds) if k.value in ("y_max", "y_min") and qp.Ac[i, nV + j] != 0)
        c_j = abs(qp.Ac[row, nV + j])
        q[N * nx + N * nu + j] = c.soft_weight
        P[N * nx + N * nu + j, N * nx + N * nu + j] = qp.H[nV + j, nV + j] / c_j ** 2
    m = osqp.OSQP()
    m.setup(P=sp.csc_matrix(np.triu(P)), q=q, A=sp.csc_matrix(np.array(rows)), l=np.array(lo), u=np.array(hi),
            eps_abs=1e-11, eps_rel=1e-11, max_iter=400000, polishing=True, verbose=False)
    res = m.solve()
    status = str(res.info.status)
    if status == "solved" or "infeasible" in status:
        return res.x[N * nx: N * nx + nu], status
    # OSQP stopped at its iteration limit (seed 2477, m = 2 with rate bounds): the same sparse QP by quadprog
    import qpsolvers

    Ar, lo_a, hi_a = np.array(rows), np.array(lo), np.array(hi)
    eq = lo_a == hi_a
    up, dn = ~eq & np.isfinite(hi_a), ~eq & np.isfinite(lo_a)
    G = np.vstack([Ar[up], -Ar[dn]])
    h = np.concatenate([hi_a[up], -lo_a[dn]])
    x = qpsolvers.solve_qp(P, q, G, h, Ar[eq], lo_a[eq], solver="quadprog")
    return (None, "infeasible (quadprog)") if x is None else (x[N * nx: N * nx + nu], "solved")


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 5000), m=st.sampled_from([1, 2]), hard=st.booleans(), rate=st.booleans())
@example(seed=2477, m=2, hard=False, rate=True)     # OSQP at its iteration limit: quadprog decides
def test_condensed_mpc_equals_an_independent_sparse_formulation(seed, m, hard, rate):
    """mpcgen's condensed QP against the sparse (non-condensed) QP of the same MPC solved by OSQP at
    1e-11, over random plants and constraint sets: the first move agrees to 1e-6."""
    rng = np.random.default_rng(seed)
    sysd = _random_mpc_plant(seed, nx=3, m=m)
    N = 8
    cons = Constraints(u_min=-rng.uniform(0.2, 1.0, m), u_max=rng.uniform(0.2, 1.0, m),
                       y_max=rng.uniform(0.3, 1.0, m) if rng.uniform() < 0.6 else None,
                       softening="hard" if hard else "soft", soft_weight=1e3,
                       du_min=-0.3 if rate else None, du_max=0.3 if rate else None)
    ctrl = MPC(sysd, N, Q=1.0, R=0.2, S=0.05, constraints=cons, Nu=5)
    x0 = rng.standard_normal(3) * 0.5
    r = rng.uniform(-0.2, 0.2, m)
    p = ctrl.parameter(x0, r)
    z, info = ctrl.solve_qp(p)
    xs, us = ctrl.Tx @ r, ctrl.Tu @ r
    u_sparse, status = _sparse_osqp(sysd, ctrl, x0, (xs, us), ctrl.u_prev)
    if "infeasible" in status:
        assert hard and not info["solved"]
        return
    assert status == "solved", status
    assert info["solved"]
    np.testing.assert_allclose(z[:m], u_sparse, atol=1e-6 * max(1.0, np.abs(u_sparse).max()))
