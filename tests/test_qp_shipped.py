"""mpcgen's own QP solver on the shipped constrained problems: closed loops against quadprog and DAQP."""

import numpy as np
import pytest

from conftest import ROOT
from mpcgen.app.problem import build, load_problem
from mpcgen.qp.backends import make_solver
from mpcgen.app.scenario import run_problem

CONSTRAINED = ["tank_ogpc_constrained", "tank_clarke_constrained", "maglev_mpc", "quadruple_tank_ogpc", "cstr_ogpc"]


def _with_backend(name, backend):
    prob = load_problem(ROOT / "problems" / f"{name}.toml")
    path = prob.path
    prob = prob.model_copy(update={"solver": prob.solver.model_copy(update={"backend": backend})})
    return build(prob, path)


@pytest.mark.parametrize("name", CONSTRAINED)
def test_closed_loop_with_mpcgen_solver_equals_quadprog(name):
    """The whole closed loop (nonlinear plant for the maglev) with the reference solver, warm-started."""
    a = run_problem(_with_backend(name, "mpcgen"))
    b = run_problem(_with_backend(name, "quadprog"))
    scale = max(1.0, np.abs(b.u).max())
    assert np.max(np.abs(a.u - b.u)) < 1e-9 * scale


@pytest.mark.parametrize("name", CONSTRAINED)
def test_every_qp_along_the_loop_matches_daqp(name):
    """Each QP of a closed-loop run, solved cold by mpcgen and by DAQP, agrees to 1e-9."""
    built = _with_backend(name, "quadprog")
    ctrl = built.controller
    qp = ctrl.qp
    params = []
    original = ctrl.solver.solve

    def record(f, lo, hi, p=None):
        params.append((f.copy(), lo.copy(), hi.copy()))
        return original(f, lo, hi, p=p)

    ctrl.solver.solve = record
    run_problem(built, steps=150)
    ours, daqp = make_solver(qp, "mpcgen"), make_solver(qp, "daqp")
    active_seen = 0
    for f, lo, hi in params:
        ours.active = None
        s1, s2 = ours.solve(f, lo, hi), daqp.solve(f, lo, hi)
        assert s1.solved and s2.solved
        assert np.max(np.abs(s1.z - s2.z)) < 1e-9 * max(1.0, np.abs(s2.z).max())
        active_seen = max(active_seen, len(s1.active or []))
    assert active_seen > 0        # the bounds are active somewhere along the run


def _fixed_slack_scale(qp, c=1e4):
    """The QP with the soft output slacks scaled by a fixed c (mpcgen's formulation before the slacks were
    scaled by the output sensitivity): multipliers of 1e8, a hard case for a dual active-set method."""
    from mpcgen.qp.dense import DenseQP, RowKind

    Ac, f0 = qp.Ac.copy(), qp.f0.copy()
    for j in range(qp.n_moves, qp.nz):
        rows = [i for i, k in enumerate(qp.row_kinds) if k in (RowKind.Y_MAX, RowKind.Y_MIN) and Ac[i, j] != 0]
        scale = c / abs(Ac[rows[0], j])
        Ac[rows, j] *= scale
        f0[j] *= scale
    return DenseQP(qp.H, qp.F, f0, Ac, qp.L, qp.l0, qp.U, qp.u0, layout=qp.layout, z_names=qp.z_names,
                   row_kinds=qp.row_kinds, n_moves=qp.n_moves, constraints=qp.constraints)


def _shuffled_loop_qps(name, fixed):
    """The controller, its QP (slacks scaled by a fixed 1e4 when ``fixed``), the parameters of a
    120-sample closed loop and a seeded order visiting each of them four times."""
    built = _with_backend(name, "mpcgen")
    ctrl = built.controller
    params = []
    inner = ctrl.solve_qp
    ctrl.solve_qp = lambda p: (params.append(p.copy()), inner(p))[1]
    run_problem(built, steps=120)
    ctrl.solve_qp = inner
    qp = _fixed_slack_scale(ctrl.qp) if fixed else ctrl.qp
    order = np.random.default_rng(0).permutation(np.repeat(np.arange(len(params)), 4))
    return ctrl, qp, params, order


@pytest.mark.parametrize("name,fixed", [("quadruple_tank_ogpc", False), ("quadruple_tank_ogpc", True),
                                        ("cstr_ogpc", False), ("maglev_mpc", False)])
def test_hot_starts_from_unrelated_qps_reach_the_optimum(name, fixed):
    """A hot start from any earlier QP, not only the previous sample's, ends at the optimum.

    The closed loop's QPs are solved in a shuffled order by one persistent mpcgen backend and compared
    with quadprog.  (On the quadruple tank one such order once ended at a point 1.5e-3 away from the
    optimum, reported as solved: a degenerate step had left a soft output row in the active set with
    a multiplier of -0.46, which the final refinement clipped to 0.  The solver now starts that QP
    again cold; the generated C does the same.  Once the GPC rows predicted with a disturbance
    estimate, another order ended 1.4e-3 away: the equality-constrained multipliers of a nearly
    dependent set of y2 rows were all >= 0, but the KKT refinement step moved one to -4.6e3 and the
    clipping to 0 hid it; the check now also applies to the refined multipliers.)
    """
    _, qp, params, order = _shuffled_loop_qps(name, fixed)
    ours, ref = make_solver(qp, "mpcgen"), make_solver(qp, "quadprog")
    worst = 0.0
    for k in order:
        p = params[k]
        _, f, _, _, _ = qp.at(p)
        lo, hi, _ = qp.bounds_at(p)
        s1, s2 = ours.solve(f, lo, hi, p=p), ref.solve(f, lo, hi)
        assert s1.solved and s2.solved
        worst = max(worst, np.max(np.abs(s1.z - s2.z)) / max(1.0, np.abs(s2.z).max()))
    assert worst < 1e-9


def test_generated_c_hot_starts_from_unrelated_qps_reach_the_optimum(tmp_path):
    """The C twin of the test above on its hardest case (quadruple tank, slacks scaled by a fixed 1e4):
    the generated solver, hot-started in the shuffled order, ends at quadprog's optimum every time.
    Before its refined multipliers were checked it reported a QP of this order solved 1.4e-3 away (and
    no hot start cost more than the cold solve).  Now the cold restart fires (3 QPs cost more
    iterations than their cold solve), and C and Python take the same iterations except where a
    near-dependent y2 row is added by one and not the other (2 of 480 QPs; both then optimal)."""
    from conftest import require_tool
    from mpcgen.codegen.pipeline import generate
    from mpcgen.compiled import CController

    require_tool("cc")
    ctrl, qp, params, order = _shuffled_loop_qps("quadruple_tank_ogpc", True)
    ctrl.qp, ctrl.solver = qp, make_solver(qp, "mpcgen")
    c = CController(generate(ctrl, out=tmp_path / "gen"))
    ours, cold, ref = make_solver(qp, "mpcgen"), make_solver(qp, "mpcgen", hot=False), make_solver(qp, "quadprog")
    worst, restarted, same = 0.0, 0, 0
    for k in order:
        p = params[k]
        _, f, _, _, _ = qp.at(p)
        lo, hi, _ = qp.bounds_at(p)
        z, status, its = c.solve_qp(p)
        s_py, s_cold, s_ref = ours.solve(f, lo, hi, p=p), cold.solve(f, lo, hi, p=p), ref.solve(f, lo, hi)
        assert status == 0 and s_py.solved and s_ref.solved
        worst = max(worst, np.max(np.abs(z - s_ref.z)) / max(1.0, np.abs(s_ref.z).max()))
        restarted += its > s_cold.iterations
        same += its == s_py.iterations
    assert worst < 1e-9
    assert restarted > 0
    assert same >= len(order) - 4
