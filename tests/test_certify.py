"""Certified iteration bounds (mpcgen.certify): the partition against the solver it certifies.

Every test samples parameters of the box, solves each QP cold with mpcgen.qp.solver (whose C port takes
the same decisions) and checks that the sample lies in a region, that its count is that region's and
that no count exceeds the certified bound, on plants the method was not tuned on: random QPs with box,
rate and dense rows, an unstable 2x2 MPC with rate bounds, the maglev at its non-zero operating point.
"""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mpcgen
from mpcgen.app.problem import build, load_problem
from mpcgen.certify import AffineQP, CertifyError, certify_dual
from mpcgen.certify.certificate import certify_controller
from mpcgen.certify.parameters import affine_qp, parameter_box
from mpcgen.control.mpc import MPC
from mpcgen.errors import ProblemError
from mpcgen.qp.rows import Constraints
from mpcgen.qp.solver import QPStatus, QPWorkspace, solve

ROOT = Path(__file__).resolve().parent.parent
CERTIFIED = ROOT / "problems" / "maglev_mpc_certified.toml"


def _check_samples(aqp, part, count, seed=0):
    """Solve ``count`` random scaled parameters cold; every one in a region with its count; returns the counts."""
    ws = QPWorkspace(aqp.H, aqp.A)
    rng = np.random.default_rng(seed)
    its = []
    for s in rng.uniform(-1, 1, (count, aqp.d)):
        f, lo, hi = aqp.at(s)
        res = solve(ws, f, lo, hi)
        hits = part.locate(s, 1e-7)
        assert hits, f"sample {s} lies in no region"
        status = "solved" if res.status == QPStatus.SOLVED else res.status.name.lower()
        assert any(h.iterations == res.iterations and h.status == status for h in hits), \
            (s, res.iterations, status, [(h.iterations, h.status) for h in hits])
        assert res.iterations <= part.max_iterations
        its.append(res.iterations)
    return np.array(its)


def _random_qp(seed, n, d):
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    H = M @ M.T + 0.3 * np.eye(n)
    rows, lo, hi = [], [], []
    for j in range(n):                                   # box rows, some with a parameter-dependent bound
        e = np.zeros(n)
        e[j] = rng.choice([1.0, -2.0])
        rows.append(e)
        w = np.append(0.3 * rng.standard_normal(d) * (j == 0), -1.0)
        lo.append(w)
        hi.append(np.append(w[:-1], 1.0))
    e = np.zeros(n)
    e[0], e[1] = 1.0, -1.0                               # a rate row
    rows.append(e)
    lo.append(np.append(np.zeros(d), -0.5))
    hi.append(np.append(np.zeros(d), 0.5))
    rows.append(rng.standard_normal(n))                  # a dense row, one-sided
    lo.append(np.append(np.zeros(d), -np.inf))
    hi.append(np.append(0.5 * rng.standard_normal(d), 1.5))
    f = np.column_stack([3.0 * rng.standard_normal((n, d)), rng.standard_normal(n)])
    return AffineQP(H, np.array(rows), f, np.array(lo), np.array(hi))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(3, 5))
def test_random_qps_every_sample_in_a_region_with_its_count(seed, n):
    aqp = _random_qp(seed, n, 2)
    part = certify_dual(aqp)
    assert part.leaves and part.max_iterations >= 0
    its = _check_samples(aqp, part, 300, seed)
    assert its.max() <= part.max_iterations


def infeasible_qp():
    """1 <= x0 + x1 <= 2 and x0 <= s, x1 <= s: infeasible for s < 0.5 (also tests/test_certify_box.py)."""
    H = np.eye(2)
    A = np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    f = np.array([[0.0, 0.0], [0.0, 0.0]])
    lo = np.array([[0.0, 1.0], [0.0, -np.inf], [0.0, -np.inf]])
    hi = np.array([[0.0, 2.0], [1.0, 0.0], [1.0, 0.0]])
    return AffineQP(H, A, f, lo, hi)


def test_infeasible_regions_are_certified_as_infeasible():
    aqp = infeasible_qp()
    part = certify_dual(aqp)
    assert part.count("infeasible") >= 1 and part.count("solved") >= 1
    _check_samples(aqp, part, 400)


def _unstable_mimo():
    rng = np.random.default_rng(7)
    A = rng.standard_normal((3, 3))
    A *= 1.15 / max(abs(np.linalg.eigvals(A)))          # unstable
    sysd = mpcgen.DiscreteLTI(A, rng.standard_normal((3, 2)), rng.standard_normal((2, 3)), Ts=1.0)
    cons = Constraints(u_min=[-1.0, -0.5], u_max=[1.0, 0.8], du_min=-0.4, du_max=0.4)
    return MPC(sysd, 4, Q=np.eye(3), R=[0.1, 0.2], constraints=cons)


def test_unstable_mimo_mpc_with_rate_bounds():
    ctrl = _unstable_mimo()
    ranges = {"x": [-0.2, 0.2], "r0": [0.0, 0.0], "u_prev": [[-0.9, 0.9], [-0.4, 0.7]]}
    cert = certify_controller(ctrl, ranges, max_regions=50000)
    aqp = affine_qp(ctrl.qp, cert.box)
    its = _check_samples(aqp, cert.partition, 1500, 3)
    # the bound is the largest count of a region; the samples find it within a factor 2
    assert cert.max_iterations <= 2 * its.max()
    # the parameters themselves: the C-side record is p = T theta
    assert np.allclose(cert.box.p(np.zeros(cert.box.dimension))[:3], 0.0)


def test_previous_input_outside_the_amplitude_bounds_is_refused():
    ctrl = _unstable_mimo()
    with pytest.raises(CertifyError, match="u_prev within the amplitude bounds"):
        certify_controller(ctrl, {"x": [-0.1, 0.1], "r0": [0, 0], "u_prev": [-3.0, 3.0]})


def test_box_errors_name_the_segment():
    qp = _unstable_mimo().qp
    with pytest.raises(CertifyError, match=r"no range for 'u_prev'"):
        parameter_box(qp.layout, {"x": [-1, 1], "r0": [0, 0]})
    with pytest.raises(CertifyError, match=r"certify\.sigma: the QP's parameter has no segment"):
        parameter_box(qp.layout, {"x": [-1, 1], "r0": [0, 0], "u_prev": [0, 0], "sigma": [0, 1]})
    with pytest.raises(CertifyError, match=r"certify\.x: range 1 has low 2 > high 1"):
        parameter_box(qp.layout, {"x": [[0, 1], [2, 1], [0, 1]], "r0": [0, 0], "u_prev": [0, 0]})
    with pytest.raises(CertifyError, match=r"certify\.x: 2 ranges, expected 3"):
        parameter_box(qp.layout, {"x": [[0, 1], [0, 1]], "r0": [0, 0], "u_prev": [0, 0]})
    with pytest.raises(CertifyError, match="max_regions"):
        certify_controller(_unstable_mimo(), {"x": [-0.6, 0.6], "r0": [0, 0], "u_prev": [-0.4, 0.4]},
                           max_regions=3)


def test_maglev_problem_file_certified_and_cold(tmp_path):
    built = build(load_problem(CERTIFIED))
    ctrl = built.controller
    assert ctrl.qp_start == "cold" and ctrl.solver.hot is False and ctrl.reference_copy().solver.hot is False
    assert ctrl.to_ir().qp.hot_start is False
    c = built.problem.certify
    cert = certify_controller(ctrl, c.ranges)
    assert cert.box.names[0] == "x[z_a]" and cert.box.dimension == 4     # the set point is fixed
    its = _check_samples(affine_qp(ctrl.qp, cert.box), cert.partition, 300)
    assert its.max() == cert.max_iterations == 20


def test_problem_file_errors(tmp_path):
    text = CERTIFIED.read_text().replace('path = "../models/', f'path = "{ROOT}/models/')
    p = tmp_path / "hot.toml"
    p.write_text(text.replace("\n[certify]\n", '\n[solver]\nstart = "hot"\n\n[certify]\n'))
    with pytest.raises(ProblemError, match=r"solver\.start: the certified bound is for a cold start"):
        build(load_problem(p))
    p = tmp_path / "entry.toml"
    p.write_text(text.replace("I_z = [-0.2, 0.2]", "I_q = [-0.2, 0.2]"))
    with pytest.raises(CertifyError, match=r"certify\.x\.I_q: not an entry of x; expected z_a, v_a, I_z"):
        certify_controller(build(load_problem(p)).controller, load_problem(p).certify.ranges)
    pd = (ROOT / "problems" / "maglev_pd_step.toml").read_text().replace('path = "../models/', f'path = "{ROOT}/models/')
    p = tmp_path / "pd.toml"
    p.write_text(pd + "\n[certify]\nx = [0, 1]\n")
    with pytest.raises(ProblemError, match=r"certify: the 'pd' controller solves no QP"):
        build(load_problem(p))


def test_cli_certify_json_and_missing_section(tmp_path, capsys):
    import json

    from mpcgen.cli import main

    assert main(["certify", str(CERTIFIED), "--samples", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["max_iterations"] == 20 and out["samples"]["above_bound"] == 0 and out["regions"] >= 1
    assert main(["certify", str(ROOT / "problems" / "maglev_mpc.toml")]) == 2
    assert "no [certify] section" in capsys.readouterr().err
