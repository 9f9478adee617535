"""Certified iteration bounds of the bound-row method (mpcgen.certify.partition_box) against solve_box.

Every test samples parameters of the box, solves each QP cold with mpcgen.qp.box.solve_box (whose C port
takes the same decisions) and checks that the sample lies in a region whose count and status are the
solve's, and that no count exceeds the certified bound: random QPs with box rows (with and without rate
and dense rows, parameters in f and in the bounds), PDAS caps and cycles that hand over to the fallback
(hot and cold), the dual stage, infeasible regions, small iteration caps, and the maglev MPC of
problems/maglev_mpc_certified.toml with [solver] method = "box".
"""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_certify import infeasible_qp

from mpcgen.app.problem import build, load_problem
from mpcgen.certify import AffineQP, CertifyError, certify_box
from mpcgen.certify.certificate import certify_controller
from mpcgen.certify.parameters import affine_qp
from mpcgen.qp.box import BoxQPWorkspace, solve_box
from mpcgen.qp.solver import QPStatus

ROOT = Path(__file__).resolve().parent.parent
CERTIFIED = ROOT / "problems" / "maglev_mpc_certified.toml"


def _check_samples(aqp, bws, part, count, seed=0, max_iter=None):
    """Solve ``count`` uniform scaled parameters cold; each in a region with its count and status.

    Returns the counts and the set of ``(stage, pdas_end, status)`` seen."""
    rng = np.random.default_rng(seed)
    its, seen = [], set()
    for s in rng.uniform(-1, 1, (count, aqp.d)):
        f, lo, hi = aqp.at(s)
        res = solve_box(bws, lo, hi, f=f, max_iter=max_iter, keep=False)
        status = "solved" if res.status == QPStatus.SOLVED else res.status.name.lower()
        hits = part.locate(s, 1e-7)
        assert hits, f"sample {s} lies in no region"
        assert any(h.iterations == res.iterations and h.status == status for h in hits), \
            (s, res.iterations, status, bws.info, [(h.iterations, h.status) for h in hits])
        assert res.iterations <= part.max_iterations
        its.append(res.iterations)
        seen.add((bws.info["stage"], bws.info["pdas_end"], status))
    return np.array(its), seen


def _random_qp(seed, n, d, pair=True, dense=True):
    """Box rows on every variable (bounds affine in s on some), a rate row, a one-sided dense row."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    H = M @ M.T + 0.3 * np.eye(n)
    rows, lo, hi = [], [], []
    for j in range(n):
        e = np.zeros(n)
        e[j] = rng.choice([1.0, -2.0])
        rows.append(e)
        w = np.append(0.3 * rng.standard_normal(d), -1.0)
        lo.append(w)
        hi.append(np.append(w[:-1] * rng.choice([0.0, 1.0]), 1.0))
    if pair:
        e = np.zeros(n)
        e[0], e[1] = 1.0, -1.0
        rows.append(e)
        lo.append(np.append(np.zeros(d), -0.5))
        hi.append(np.append(np.zeros(d), 0.5))
    if dense:
        rows.append(rng.standard_normal(n))
        lo.append(np.append(np.zeros(d), -np.inf))
        hi.append(np.append(0.5 * rng.standard_normal(d), 1.5))
    f = np.column_stack([3.0 * rng.standard_normal((n, d)), rng.standard_normal(n)])
    return AffineQP(H, np.array(rows), f, np.array(lo), np.array(hi))


def _coupled_box_qp(seed, n, d):
    """Box rows only on a nearly singular H: PDAS cycles on part of the box."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    H = M @ M.T + 0.01 * np.eye(n)
    lo = np.column_stack([0.3 * rng.standard_normal((n, d)), -np.ones(n)])
    hi = lo.copy()
    hi[:, -1] = 1.0
    f = np.column_stack([3.0 * rng.standard_normal((n, d)), rng.standard_normal(n)])
    return AffineQP(H, np.eye(n), f, lo, hi)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(3, 5), pair=st.booleans(), dense=st.booleans(),
       pdas_max=st.sampled_from([1, 2, 8]), cold=st.booleans())
def test_random_qps_every_sample_in_a_region_with_its_count(seed, n, pair, dense, pdas_max, cold):
    aqp = _random_qp(seed, n, 2, pair, dense)
    bws = BoxQPWorkspace(aqp.H, aqp.A, pdas_max=pdas_max, fallback_start="cold" if cold else "hot")
    part = certify_box(aqp, bws)
    assert part.leaves
    its, _ = _check_samples(aqp, bws, part, 1000, seed)
    assert its.max() <= part.max_iterations


def test_dual_stage_and_pdas_cap_are_reached():
    aqp = _random_qp(0, 3, 2)
    for pdas_max, stages in ((8, {1, 2}), (1, {1, 2, 3})):
        bws = BoxQPWorkspace(aqp.H, aqp.A, pdas_max=pdas_max)
        part = certify_box(aqp, bws)
        _, seen = _check_samples(aqp, bws, part, 1500, 1)
        assert {s for s, _, _ in seen} == stages
        if pdas_max == 1:
            assert any(e == "cap" for _, e, _ in seen)


@pytest.mark.parametrize("fallback", ["hot", "cold"])
def test_pdas_cycles_hand_over_to_the_fallback(fallback):
    aqp = _coupled_box_qp(10, 4, 2)
    bws = BoxQPWorkspace(aqp.H, aqp.A, fallback_start=fallback)
    part = certify_box(aqp, bws)
    its, seen = _check_samples(aqp, bws, part, 2000, 10)
    assert (3, "cycle", "solved") in seen
    assert its.max() >= part.max_iterations - 1           # the samples find the bound within one iteration


@pytest.mark.parametrize("max_iter", [2, 3, 5])
def test_iteration_caps_end_paths_as_max_iter(max_iter):
    aqp = _coupled_box_qp(118, 4, 2)
    bws = BoxQPWorkspace(aqp.H, aqp.A, pdas_max=2)
    part = certify_box(aqp, bws, max_iter=max_iter)
    assert part.count("max_iter") >= 1 and part.max_iterations == max_iter
    _, seen = _check_samples(aqp, bws, part, 1000, 2, max_iter=max_iter)
    assert any(s == "max_iter" for _, _, s in seen)


def test_infeasible_regions_are_certified_as_infeasible():
    aqp = infeasible_qp()               # infeasible for s < 0.5, found by the dual stage
    bws = BoxQPWorkspace(aqp.H, aqp.A)
    part = certify_box(aqp, bws)
    assert part.count("infeasible") >= 1 and part.count("solved") >= 1
    _, seen = _check_samples(aqp, bws, part, 1000)
    assert (2, "solved", "infeasible") in seen


def test_what_cannot_be_followed_exactly_is_refused():
    # pair rows in PDAS (pdas_pair): a working set with x0, x1 and x0 - x1 is dependent
    aqp = _random_qp(4, 4, 2)
    with pytest.raises(CertifyError, match="linearly dependent"):
        certify_box(aqp, BoxQPWorkspace(aqp.H, aqp.A, pdas_pair=True))
    # two box rows on one column that both enter
    H = np.eye(2)
    A = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    f = np.array([[0.0, -3.0], [0.0, 0.0]])
    lo = np.array([[0.0, -1.0], [0.0, -1.0], [0.0, -1.0]])
    hi = np.array([[0.5, 1.0], [0.5, 1.0], [0.0, 1.0]])
    with pytest.raises(CertifyError, match="two box rows on column 0"):
        certify_box(AffineQP(H, A, f, lo, hi))
    with pytest.raises(CertifyError, match="BoxQPWorkspace of the QP's rows"):
        certify_box(aqp, BoxQPWorkspace(np.eye(4), np.eye(4)))


def box_certified_problem(tmp_path, samples=None):
    """problems/maglev_mpc_certified.toml with ``[solver] method = "box"`` (and ``[certify] samples``)."""
    text = CERTIFIED.read_text().replace('path = "../models/', f'path = "{ROOT}/models/')
    text = text.replace('name = "maglev_mpc_certified"', 'name = "maglev_box_certified"')
    text = text.replace("\n[certify]\n", '\n[solver]\nmethod = "box"\n\n[certify]\n')
    if samples is not None:
        text += f"samples = {samples}\n"
    path = tmp_path / "maglev_box_certified.toml"
    path.write_text(text)
    return path


def test_maglev_with_the_box_method(tmp_path):
    built = build(load_problem(box_certified_problem(tmp_path)))
    ctrl = built.controller
    assert ctrl.qp_method == "box" and ctrl.qp_start == "cold" and ctrl.to_ir().qp.hot_start is False
    cert = certify_controller(ctrl, built.problem.certify.ranges)
    assert cert.qp_method == "box" and "bound-row" in cert.as_dict()["method"]
    assert cert.max_iterations == 5 and len(cert.partition.leaves) == 139
    aqp = affine_qp(ctrl.qp, cert.box)
    its, _ = _check_samples(aqp, BoxQPWorkspace(ctrl.qp.H, ctrl.qp.Ac), cert.partition, 10000, 4)
    assert its.max() == cert.max_iterations


def test_cli_certify_samples_the_box_method(tmp_path, capsys):
    import json

    from mpcgen.cli import main

    assert main(["certify", str(box_certified_problem(tmp_path)), "--samples", "200", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["max_iterations"] == 5 and out["regions"] == 139 and "bound-row" in out["method"]
    assert out["samples"]["above_bound"] == 0 and out["samples"]["solver"].startswith("mpcgen.qp.box")
