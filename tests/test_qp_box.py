"""Tests of the bound-row QP method (mpcgen.qp.box): PDAS on the box rows, the exact dual stage, the fallback.

Exactness against today's reference (mpcgen.qp.solver) on every QP of the
shipped problems' closed loops, hot-started and cold, and against quadprog
and DAQP on those and on random QPs (hypothesis: MPC-like, dense, degenerate;
infeasible ones must be reported infeasible); the iteration cap's point;
invalid data; the reduced solves and the factor kept between calls; the
backend.  The generators and reference helpers are those of
``test_qp_solver``.
"""

import math

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_qp_solver import (
    degenerate_qp,
    dense_qp,
    mpc_qp,
    ref_daqp,
    ref_quadprog,
    reference_form,
    row_violation,
)

from mpcgen.errors import DimensionError
from mpcgen.qp import EQUAL, LOWER, UPPER, QPError, QPStatus, QPWorkspace, solve
from mpcgen.qp.box import (
    AT_LOWER,
    F_FREE,
    F_RANGE,
    BoxQPWorkspace,
    floor_ops,
    solve_box,
)

X_TOL = 1e-9
SHIPPED = ["tank_ogpc_constrained", "tank_clarke_constrained", "maglev_mpc", "quadruple_tank_ogpc", "cstr_ogpc"]

_SEQ = {}


def shipped(name):
    """The recorded closed-loop QP sequence of a shipped problem (cached for the module)."""
    if name not in _SEQ:
        from mpcgen.bench.sequences import problem_sequence

        _SEQ[name] = problem_sequence(ROOT / "problems" / f"{name}.toml")[1]
    return _SEQ[name]


def rel(a, b):
    return float(np.max(np.abs(a - b))) / max(1.0, float(np.max(np.abs(b))))


def exact_optimum(H, f, A, lo, hi, active, x0=None):
    """The optimum on an active set in 30-digit arithmetic (mpmath LU of the KKT system); with ``x0`` the
    linear term is ``-H x0`` exactly (the problem the solvers see when they get ``x0``)."""
    import mpmath as mp

    with mp.workdps(30):
        n, q = H.shape[0], len(active)
        Hm = mp.matrix(H.tolist())
        fm = -(Hm * mp.matrix(list(map(float, x0)))) if x0 is not None else mp.matrix(list(map(float, f)))
        K = mp.zeros(n + q, n + q)
        rhs = mp.zeros(n + q, 1)
        for i in range(n):
            for j in range(n):
                K[i, j] = Hm[i, j]
            rhs[i] = -fm[i]
        for a, (r, side) in enumerate(active):
            for j in range(n):
                K[n + a, j] = K[j, n + a] = float(A[r, j])
            rhs[n + a] = float(hi[r] if side == UPPER else lo[r])
        sol = mp.lu_solve(K, rhs)
        return np.array([float(sol[i]) for i in range(n)])


# ----------------------------------------------------------------------------
# the shipped closed loops
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("name", SHIPPED)
def test_every_qp_of_the_shipped_closed_loops_equals_the_reference(name):
    """Hot-started (as a controller runs it) and cold, every QP of the closed loop: within 1e-12 of mpcgen's
    reference, unless both are compared with the optimum of the active set in extended precision and
    this method is the closer one, to eps cond(H) at most (the soft output rows of cstr_ogpc give
    multipliers of 1e6 and reference errors of 1e-11); within 1e-9 of DAQP (primal_tol 1e-12) and quadprog."""
    seq = shipped(name)
    qp = seq.qp
    K, k0 = qp.parametric_solution()
    gw, bw = QPWorkspace(qp.H, qp.Ac), BoxQPWorkspace(qp.H, qp.Ac)
    worst = {"gi": 0.0, "daqp": 0.0, "quadprog": 0.0}
    exact_tol = max(1e-12, np.finfo(float).eps * np.linalg.cond(qp.H))   # the rounding of a solve with H
    for keep in (True, False):
        gw.forget()
        bw.forget()
        for k in range(len(seq)):
            f, lo, hi = seq.f[k], seq.lo[k], seq.hi[k]
            xu = -(K @ seq.P[k] + k0)
            ref = solve(gw, f, lo, hi, keep=keep, x0=xu)
            res = solve_box(bw, lo, hi, x0=xu, f=f, keep=keep)
            assert ref.status == QPStatus.SOLVED and res.status == QPStatus.SOLVED, (k, res.message)
            d = rel(res.x, ref.x)
            if d > 1e-12:
                xe = exact_optimum(qp.H, None, qp.Ac, lo, hi, ref.active, x0=xu)
                assert rel(res.x, xe) < rel(ref.x, xe) and rel(res.x, xe) <= exact_tol, (k, d)
            worst["gi"] = max(worst["gi"], min(d, 1e-12))
            worst["daqp"] = max(worst["daqp"], rel(res.x, seq.z_ref[k]))
            if k % 3 == 0:
                Ar, lor, hir = reference_form(qp.Ac, lo, hi)
                xq = ref_quadprog(qp.H, f, Ar, lor, hir)
                worst["quadprog"] = max(worst["quadprog"], rel(res.x, xq))
            assert row_violation(qp.Ac, lo, hi, res.x) <= 2e-12
    assert worst["daqp"] <= X_TOL and worst["quadprog"] <= X_TOL, worst


@pytest.mark.parametrize("name", ["tank_ogpc_constrained", "maglev_mpc", "quadruple_tank_ogpc"])
def test_hot_starts_from_unrelated_qps_reach_the_optimum(name):
    """The closed loop's QPs in a shuffled order through one hot-started workspace (every start set and
    kept factor unrelated to the QP): the same optimum as the reference."""
    seq = shipped(name)
    qp = seq.qp
    K, k0 = qp.parametric_solution()
    gw, bw = QPWorkspace(qp.H, qp.Ac), BoxQPWorkspace(qp.H, qp.Ac)
    for k in np.random.default_rng(3).permutation(len(seq))[:120]:
        xu = -(K @ seq.P[k] + k0)
        ref = solve(gw, seq.f[k], seq.lo[k], seq.hi[k], x0=xu)
        res = solve_box(bw, seq.lo[k], seq.hi[k], x0=xu, keep=True)
        assert res.status == QPStatus.SOLVED
        assert rel(res.x, ref.x) <= 1e-11


def test_the_backend_runs_the_closed_loop_as_quadprog_does():
    """Problem files with ``backend = "mpcgen-box"``: the whole closed loop equals quadprog's."""
    from mpcgen.app.problem import build, load_problem
    from mpcgen.app.scenario import run_problem

    for name in ("tank_ogpc_constrained", "cstr_ogpc"):
        prob = load_problem(ROOT / "problems" / f"{name}.toml")
        path = prob.path
        runs = []
        for backend in ("mpcgen-box", "quadprog"):
            p = prob.model_copy(update={"solver": prob.solver.model_copy(update={"backend": backend})})
            runs.append(run_problem(build(p, path)))
        scale = max(1.0, np.abs(runs[1].u).max())
        assert np.max(np.abs(runs[0].u - runs[1].u)) < 1e-9 * scale


# ----------------------------------------------------------------------------
# random QPs against quadprog, DAQP and the reference
# ----------------------------------------------------------------------------

def check_box(H, f, A, lo, hi, ws=None, keep=False):
    """Solve with the bound-row method, cold (or hot on ``ws``), and compare with the reference, quadprog
    and DAQP (a difference above 1e-9 must be settled in the method's favour by the extended-precision
    optimum of the reference's active set).  Returns the result."""
    if ws is None:
        ws = BoxQPWorkspace(H, A)
    res = solve_box(ws, lo, hi, f=f, keep=keep)
    ref = solve(QPWorkspace(H, A), f, lo, hi)
    assert res.status == ref.status, (res.message, ref.message)
    if ref.status != QPStatus.SOLVED:
        return res
    Ar, lor, hir = reference_form(A, lo, hi)
    x_dq, flag = ref_daqp(H, f, Ar, lor, hir)
    x_qp = ref_quadprog(H, f, Ar, lor, hir)
    for name, x_ref in (("gi", ref.x), ("daqp", x_dq if flag >= 1 else None), ("quadprog", x_qp)):
        if x_ref is None:
            continue
        if rel(res.x, x_ref) > X_TOL:
            tight = solve(QPWorkspace(H, A), f, lo, hi, tol=1e-15)
            xe = exact_optimum(H, f, A, lo, hi, tight.active)
            assert rel(res.x, xe) <= X_TOL and rel(x_ref, xe) > rel(res.x, xe), name
    assert row_violation(A, lo, hi, res.x) <= 2e-12
    # KKT: stationarity with the returned multipliers, their signs on the active rows
    y = res.multipliers
    scale = 1.0 + np.max(np.abs(f)) + np.max(np.abs(H @ res.x))
    assert np.max(np.abs(H @ res.x + f + A.T @ y), initial=0.0) / scale <= 1e-9
    for row, side in res.active:
        if side == LOWER:
            assert y[row] <= 1e-12 * (1 + np.abs(y).max())
        elif side == UPPER:
            assert y[row] >= -1e-12 * (1 + np.abs(y).max())
    return res


seeds = st.integers(0, 2**32 - 1)
log_lam = st.floats(-3.0, 1.0)


@settings(max_examples=400, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=seeds, N=st.integers(1, 50), nu_frac=st.floats(0.0, 1.0), log_lambda=log_lam,
       families=st.integers(0, 7), tight=st.booleans())
def test_mpc_qps_agree_with_the_reference_quadprog_and_daqp(seed, N, nu_frac, log_lambda, families, tight):
    Nu = max(1, int(round(nu_frac * N)))
    H, f, A, lo, hi = mpc_qp(seed, N, Nu, 10.0 ** log_lambda, families, tight)
    check_box(H, f, A, lo, hi)


@settings(max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=seeds, n=st.integers(1, 30), m_ratio=st.floats(0.0, 3.0), box_frac=st.floats(0.0, 1.0),
       log_lambda=log_lam)
def test_dense_qps_agree_with_the_reference_quadprog_and_daqp(seed, n, m_ratio, box_frac, log_lambda):
    m = int(round(m_ratio * n))
    H, f, A, lo, hi = dense_qp(seed, n, m, box_frac, 10.0 ** log_lambda)
    check_box(H, f, A, lo, hi)


@settings(max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=seeds, n=st.integers(2, 20), m_ratio=st.floats(0.2, 2.0), log_lambda=log_lam,
       kinds=st.integers(1, 63))
def test_degenerate_qps_agree_with_the_reference_quadprog_and_daqp(seed, n, m_ratio, log_lambda, kinds):
    """Duplicated, zero-width, one-sided-box, tight, redundant and zero rows (test_qp_solver's generator)."""
    m = max(1, int(round(m_ratio * n)))
    H, f, A, lo, hi = degenerate_qp(seed, n, m, 10.0 ** log_lambda, kinds)
    check_box(H, f, A, lo, hi)


def rate_amplitude_qp(seed, N, lam, soft):
    """A QP in the moves u_0..u_{N-1} of a random plant with amplitude rows, rate rows (the first against
    u(t-1)) and optionally soft output rows with one slack; the bounds are chosen so that a rate bound and
    an amplitude bound often meet at a corner."""
    from test_qp_solver import step_response, toeplitz_lower

    rng = np.random.default_rng(seed)
    g = step_response(rng, N)
    G = toeplitz_lower(g, N, N)
    n = N + (1 if soft else 0)
    H = np.zeros((n, n))
    H[:N, :N] = G.T @ G + lam * np.eye(N)
    w = rng.uniform(-3, 3)
    f = np.zeros(n)
    f[:N] = -G.T @ (w * np.ones(N))
    umax = rng.uniform(0.2, 1.0)
    du = umax * rng.choice([0.25, 0.5, 1.0])           # corners: u_k = umax reached by steps of du
    uprev = rng.choice([-1, 0, 1]) * umax
    D = np.eye(N) - np.eye(N, k=-1)
    rows = [np.hstack([np.eye(N), np.zeros((N, n - N))]), np.hstack([D, np.zeros((N, n - N))])]
    lo = [np.full(N, -umax), np.full(N, -du)]
    hi = [np.full(N, umax), np.full(N, du)]
    lo[1][0] += uprev
    hi[1][0] += uprev
    if soft:
        H[N, N] = 1.0
        f[N] = 1e3
        ymax = 0.5 * abs(w)
        rows.append(np.hstack([G, -np.ones((N, 1))]))
        lo.append(np.full(N, -np.inf))
        hi.append(np.full(N, ymax))
        rows.append(np.eye(n)[N:])
        lo.append(np.zeros(1))
        hi.append(np.full(1, np.inf))
    return H, f, np.vstack(rows), np.concatenate(lo), np.concatenate(hi)


@settings(max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=seeds, N=st.integers(2, 30), log_lambda=log_lam, soft=st.booleans())
def test_rate_and_amplitude_rows_meeting_at_corners_and_soft_rows(seed, N, log_lambda, soft):
    H, f, A, lo, hi = rate_amplitude_qp(seed, N, 10.0 ** log_lambda, soft)
    check_box(H, f, A, lo, hi)


@settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=seeds, N=st.integers(2, 40), nu_frac=st.floats(0.2, 1.0), log_lambda=log_lam,
       families=st.integers(1, 7))
def test_hot_start_on_a_parametric_sequence_equals_cold(seed, N, nu_frac, log_lambda, families):
    """One workspace through a sequence of QPs with the same H and A (f and the bounds moving, the set point
    reversing): every hot start equals the cold solve and the reference."""
    Nu = max(1, int(round(nu_frac * N)))
    H, f, A, lo, hi = mpc_qp(seed, N, Nu, 10.0 ** log_lambda, families, True)
    hot, cold = BoxQPWorkspace(H, A), BoxQPWorkspace(H, A)
    gw = QPWorkspace(H, A)
    rng = np.random.default_rng(seed)
    for k in range(12):
        fk = f * (1 if k % 4 < 2 else -1) + 0.3 * rng.standard_normal(f.size) * np.abs(f).max()
        r_hot = solve_box(hot, lo, hi, f=fk, keep=True)
        r_cold = solve_box(cold, lo, hi, f=fk)
        ref = solve(gw, fk, lo, hi)
        assert r_hot.status == r_cold.status == ref.status == QPStatus.SOLVED
        assert rel(r_hot.x, ref.x) <= X_TOL and rel(r_cold.x, ref.x) <= X_TOL


# ----------------------------------------------------------------------------
# infeasible, capped, invalid
# ----------------------------------------------------------------------------

@settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=seeds, n=st.integers(1, 20), log_lambda=log_lam, gap=st.floats(1e-6, 10.0))
def test_random_infeasible_problems_are_reported_infeasible(seed, n, log_lambda, gap):
    """Boxes plus sum_i c_i x_i >= sum_i c_i hi_i + gap (c > 0): infeasible by construction."""
    rng = np.random.default_rng(seed)
    H, f, A, lo, hi = dense_qp(seed, n, 2 * n, 0.3, 10.0 ** log_lambda)
    bl, bh, c = -rng.uniform(0.1, 2.0, n), rng.uniform(0.1, 2.0, n), rng.uniform(0.1, 1.0, n)
    A2 = np.vstack([A, np.eye(n), c])
    lo2 = np.r_[np.full(A.shape[0], -np.inf), bl, c @ bh + gap]
    hi2 = np.r_[np.full(A.shape[0], np.inf), bh, np.inf]
    ws = BoxQPWorkspace(H, A2)
    for keep in (False, True, True):
        res = solve_box(ws, lo2, hi2, f=f, keep=keep)
        assert res.status == QPStatus.INFEASIBLE, res.message
        assert res.x is not None and res.max_violation > 0.0 and "infeasible" in res.message


def test_contradicting_rows_and_zero_rows():
    ws = BoxQPWorkspace(np.eye(2), np.array([[1.0, 1.0], [1.0, 1.0]]))
    res = solve_box(ws, np.array([3.0, -np.inf]), np.array([np.inf, 1.0]), f=np.zeros(2))
    assert res.status == QPStatus.INFEASIBLE and "row 1" in res.message
    ws = BoxQPWorkspace(np.eye(3), np.vstack([np.eye(3), np.zeros((1, 3))]))
    lo = np.array([-1.0, -1.0, -1.0, 0.5])
    res = solve_box(ws, lo, np.full(4, 2.0), f=np.ones(3))
    assert res.status == QPStatus.INFEASIBLE and res.iterations == 0 and "row 3" in res.message
    lo[3] = -0.5
    res = solve_box(ws, lo, np.full(4, 2.0), f=np.ones(3))
    assert res.status == QPStatus.SOLVED
    np.testing.assert_allclose(res.x, -np.ones(3), atol=1e-15)


def test_equality_rows_and_equal_bounds():
    """lo == hi on a general row and on box rows: the rows are equalities of either multiplier sign."""
    H = np.diag([1.0, 2.0, 3.0])
    A = np.array([[1.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
    for f in (np.array([1.0, -1.0, 3.0]), np.array([-5.0, 4.0, -3.0])):
        lo = np.array([1.0, 0.25, 0.5, 1.0])
        hi = np.array([1.0, np.inf, 0.5, 1.0])          # rows 2 and 3 both fix x3 = 0.5
        res = check_box(H, f, A, lo, hi)
        np.testing.assert_allclose(A[0] @ res.x, 1.0, atol=1e-14)
        assert res.x[2] == pytest.approx(0.5, abs=1e-15)
        assert any(side == EQUAL for _, side in res.active)


def test_max_iter_returns_a_dual_feasible_iterate():
    """Below the iterations the QP needs, the result is MAX_ITER with a dual feasible point holding its active
    rows (the dual method's last iterate; x_u itself when the cap leaves it no iteration)."""
    H, f, A, lo, hi = mpc_qp(13, 30, 20, 0.01, 7, True)
    ws = BoxQPWorkspace(H, A)
    full = solve_box(ws, lo, hi, f=f)
    assert full.status == QPStatus.SOLVED and full.iterations >= 3
    for k in range(full.iterations):
        res = solve_box(ws, lo, hi, f=f, max_iter=k)
        assert res.status == QPStatus.MAX_ITER and res.iterations == k, (k, res.message)
        np.testing.assert_allclose(H @ res.x + f + A.T @ res.multipliers, 0.0, atol=1e-9)
        for row, side in res.active:
            assert res.multipliers[row] * side >= -1e-12
            bound = lo[row] if side != UPPER else hi[row]
            assert abs(A[row] @ res.x - bound) <= 1e-9
        assert res.objective <= full.objective + 1e-9
    res0 = solve_box(ws, lo, hi, f=f, max_iter=0)
    np.testing.assert_allclose(res0.x, np.linalg.solve(H, -f), atol=1e-12)
    again = solve_box(ws, lo, hi, f=f, max_iter=full.iterations)
    assert again.status == QPStatus.SOLVED and rel(again.x, full.x) <= 1e-14


def test_hot_start_without_a_solve_starts_the_fallback_from_x_u():
    """A hot start that the cap leaves no PDAS solve (max_iter = 0, or pdas_max = 0 with a kept working set)
    starts the fallback from x_u, not from the previous call's answer (which it returned as SOLVED)."""
    ws = BoxQPWorkspace(np.eye(2), np.eye(2))
    first = solve_box(ws, [-1.0, -1.0], [1.0, 1.0], x0=[5.0, 0.5], keep=True)
    assert first.status == QPStatus.SOLVED and list(first.x) == [1.0, 0.5]
    res = solve_box(ws, [-1.0, -1.0], [1.0, 1.0], x0=[0.2, 3.0], keep=True, max_iter=0)
    assert res.status == QPStatus.MAX_ITER and list(res.x) == [0.2, 3.0]
    ws = BoxQPWorkspace(np.eye(2), np.eye(2), pdas_max=0)
    solve_box(ws, [-1.0, -1.0], [1.0, 1.0], x0=[5.0, 0.5], keep=True)
    res = solve_box(ws, [-1.0, -1.0], [1.0, 1.0], x0=[0.2, 3.0], keep=True)
    assert res.status == QPStatus.SOLVED and list(res.x) == [0.2, 1.0]


def test_pdas_cap_falls_back_to_the_dual_method():
    """With pdas_max = 0 and 1 the method is the range-space dual method (from the start set) and PDAS then
    the dual method: the same optimum, the dual method reported in ws.info."""
    H, f, A, lo, hi = mpc_qp(5, 30, 20, 0.01, 7, True)
    ref = solve(QPWorkspace(H, A), f, lo, hi)
    for cap in (0, 1):
        ws = BoxQPWorkspace(H, A, pdas_max=cap)
        res = solve_box(ws, lo, hi, f=f)
        assert res.status == QPStatus.SOLVED and rel(res.x, ref.x) <= X_TOL
        assert ws.info["stage"] == 3 and ws.info["pdas_end"] == "cap" and ws.info["dual"] > 0


@pytest.mark.parametrize("case", ["lo>hi", "nan f", "inf x0", "nan lo", "nan hi", "lo=+inf", "hi=-inf"])
def test_invalid_data_returns_invalid_without_raising(case):
    ws = BoxQPWorkspace(np.eye(3), np.eye(3))
    f, lo, hi, x0 = np.ones(3), -np.ones(3), np.ones(3), None
    if case == "lo>hi":
        lo[1] = 2.0
    elif case == "nan f":
        f[2] = np.nan
    elif case == "inf x0":
        x0 = np.array([0.0, np.inf, 0.0])
    elif case == "nan lo":
        lo[0] = np.nan
    elif case == "nan hi":
        hi[1] = np.nan
    elif case == "lo=+inf":
        lo[2] = np.inf
    else:
        hi[0] = -np.inf
    res = solve_box(ws, lo, hi, x0=x0, f=f)
    assert res.status == QPStatus.INVALID and res.x is None and res.iterations == 0
    assert math.isnan(res.objective)


def test_invalid_setup_and_arguments_raise():
    with pytest.raises(QPError):
        BoxQPWorkspace(np.array([[1.0, 0.0], [0.0, -1.0]]))
    with pytest.raises(QPError):
        BoxQPWorkspace(np.array([[1.0, 2.0], [0.0, 1.0]]))
    with pytest.raises(DimensionError):
        BoxQPWorkspace(np.eye(2), np.ones((2, 3)))
    with pytest.raises(QPError):
        BoxQPWorkspace(np.eye(2), pdas_max=-1)
    with pytest.raises(QPError):
        BoxQPWorkspace(np.eye(2), np.eye(2), q_max=3)
    ws = BoxQPWorkspace(np.eye(2), np.eye(2))
    with pytest.raises(QPError):
        solve_box(ws, -np.ones(2), np.ones(2))              # neither x0 nor f
    with pytest.raises(QPError):
        solve_box(ws, -np.ones(2), np.ones(2), f=np.ones(2), max_iter=-1)
    with pytest.raises(QPError):
        solve_box(QPWorkspace(np.eye(2)), -np.ones(2), np.ones(2), f=np.ones(2))


# ----------------------------------------------------------------------------
# the reduced solves and the factor
# ----------------------------------------------------------------------------

def test_free_set_and_schur_solves_and_the_kept_factor():
    """Box rows: a working set leaving few free variables is solved on H_FF, one leaving many on the Schur
    complement of H^-1; a hot start on the same QP reuses the kept factor (one solve, no refactoring)."""
    rng = np.random.default_rng(1)
    n = 30
    M = rng.standard_normal((n, n))
    H = M @ M.T / n + np.eye(n)
    A = np.eye(n)
    ws = BoxQPWorkspace(H, A)
    f = 20 * rng.standard_normal(n)
    res = check_box(H, f, A, -np.ones(n), np.ones(n), ws=ws)
    assert len(res.active) > n // 2 and ws.ftype == F_FREE
    res2 = solve_box(ws, -np.ones(n), np.ones(n), f=f, keep=True)
    assert res2.iterations == 1 and ws.info["modes"] == [2]          # FREE update, nothing to change
    np.testing.assert_allclose(res2.x, res.x, atol=1e-14)
    f = 0.5 * rng.standard_normal(n)
    res = check_box(H, f, A, -0.3 * np.ones(n), 0.3 * np.ones(n), ws=ws)
    assert 0 < len(res.active) < n // 3 and ws.ftype == F_RANGE


def test_operation_counts_floor_and_memory():
    """The counters move with the work; the floor of a QP is at most the method's cost on it; the work
    memory is one packed q_max triangle plus vectors (no n x n array)."""
    seq = shipped("tank_ogpc_constrained")
    qp = seq.qp
    K, k0 = qp.parametric_solution()
    ws, fw = BoxQPWorkspace(qp.H, qp.Ac), BoxQPWorkspace(qp.H, qp.Ac)
    gw = QPWorkspace(qp.H, qp.Ac)
    from mpcgen.qp.opcount import weighted

    for k in (0, 5, 100):
        xu = -(K @ seq.P[k] + k0)
        solve_box(ws, seq.lo[k], seq.hi[k], x0=xu)
        ref = solve(gw, seq.f[k], seq.lo[k], seq.hi[k], x0=xu)
        cost = weighted(ws.ops)
        fl = weighted(floor_ops(fw, seq.lo[k], seq.hi[k], xu, ref.active))
        assert 0 < fl <= cost
    n, m = qp.nz, qp.nc
    assert ws.work_doubles == n * (n + 1) // 2 + 7 * n + 7 * m + 11 * n + ws.pdas_max + 1
    small = BoxQPWorkspace(qp.H, qp.Ac, q_max=8)
    assert small.work_doubles < n * n and small.Lp.size == 36        # GI: 4 n^2 (H, J0, Jt, R)


def test_q_max_below_the_active_rows_ends_in_max_iter_not_a_wrong_answer():
    H, f, A, lo, hi = mpc_qp(13, 30, 20, 0.01, 7, True)
    full = solve_box(BoxQPWorkspace(H, A), lo, hi, f=f)
    q = len(full.active)
    small = BoxQPWorkspace(H, A, q_max=q - 2)
    res = solve_box(small, lo, hi, f=f)
    assert res.status == QPStatus.MAX_ITER and "q_max" in res.message
    ok = solve_box(BoxQPWorkspace(H, A, q_max=q), lo, hi, f=f)
    assert ok.status == QPStatus.SOLVED and rel(ok.x, full.x) <= 1e-12


def test_public_names_have_numpydoc_docstrings():
    import mpcgen.qp.box as box

    for name in box.__all__:
        obj = getattr(box, name)
        if callable(obj):
            assert obj.__doc__ and len(obj.__doc__.strip()) > 20, name
    assert "Parameters" in solve_box.__doc__ and "Returns" in solve_box.__doc__
    assert AT_LOWER == 1


def test_an_unusable_solved_answer_is_numeric_as_in_the_reference():
    """|x| = 1e300 in one column hides a violation of 0.1 in another from a tolerance relative to |x|:
    both solvers report NUMERIC (mpcgen.qp.solver.ACCEPT_TOL), and agree where the scale is fine."""
    from mpcgen.qp.solver import QPStatus

    H, A = np.eye(2), np.array([[1.0, 0.0]])
    lo, hi = np.array([-0.8]), np.array([0.8])
    for f, status in (([-0.9, -1e300], QPStatus.NUMERIC), ([-0.9, -1e3], QPStatus.SOLVED)):
        f = np.array(f)
        ref = solve(QPWorkspace(H, A), f, lo, hi)
        res = solve_box(BoxQPWorkspace(H, A), lo, hi, f=f)
        assert ref.status == res.status == status
        assert np.array_equal(ref.x, res.x)
        assert res.message.startswith("numeric: row 0") == (status == QPStatus.NUMERIC)
