"""The bounded steady-state target of offset-free MPC over classes of plants (issue 22): integrating
(a tank, a double integrator, an integrator beside a stable mode), unstable and non-square (more inputs
than outputs), with input bounds active in the transient or on the closed-form target, and inactive."""

import numpy as np
import pytest

import mpcgen
from mpcgen.app.sim import LinearPlant, simulate
from mpcgen.control.estimation import DisturbanceModel
from mpcgen.control.mpc import MPC, MPCEstimator
from mpcgen.control.target import SteadyStateTarget
from mpcgen.qp.rows import Constraints


def _tank():
    """A tank: the level integrates the inflow."""
    return mpcgen.ss([[1.0]], [[0.5]], [[1.0]], Ts=1.0)


def _double_integrator():
    T = 0.1
    return mpcgen.ss([[1.0, T], [0.0, 1.0]], [[T * T / 2], [T]], [[1.0, 0.0]], Ts=T)


def _integrator_and_stable_2x2():
    """A level that integrates both pumps and a stable temperature driven by the second."""
    return mpcgen.ss([[1.0, 0.0], [0.0, 0.8]], [[0.5, 0.2], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]], Ts=1.0)


def _unstable():
    return mpcgen.ss([[1.1]], [[1.0]], [[1.0]], Ts=1.0)


def _two_pumps_one_level():
    """Non-square: two inputs, one output; an integrating level and a stable mode."""
    return mpcgen.ss([[1.0, 0.0], [0.0, 0.8]], [[0.5, 0.2], [0.0, 1.0]], [[1.0, 1.0]], Ts=1.0)


PLANTS = {"tank": _tank, "double_integrator": _double_integrator, "integrator_2x2": _integrator_and_stable_2x2,
          "unstable": _unstable}


def _loop(sysd, u_min, u_max, r, d, steps, disturbance="input", N=20, R=0.1):
    ctrl = MPC(sysd, N, Qy=1.0, R=R, constraints=Constraints(u_min=u_min, u_max=u_max),
               estimator=MPCEstimator(disturbance, meas_cov=1e-4))
    d_in = None if d is None else (lambda k: np.asarray(d, dtype=float) * (k >= 10))
    res = simulate(LinearPlant(sysd), ctrl, steps, r=np.asarray(r, dtype=float), input_disturbance=d_in)
    return ctrl, res


@pytest.mark.parametrize("plant", sorted(PLANTS))
@pytest.mark.parametrize("bounds", ["active", "inactive"])
def test_the_loop_reaches_a_set_point_whose_steady_state_is_inside_the_bounds(plant, bounds):
    """With a constant input disturbance and the steady input strictly inside the bounds the outputs settle on
    the set point, whether the bounds hold the input in the transient (active) or never touch it (inactive)."""
    sysd = PLANTS[plant]()
    nu, ny = sysd.nu, sysd.ny
    r = np.full(ny, 1.0 if plant != "unstable" else 0.3)
    d = np.full(nu, 0.1)
    limit = {"active": 0.3, "inactive": 50.0}[bounds]
    if plant == "unstable":
        limit = {"active": 0.15, "inactive": 50.0}[bounds]
    ctrl, res = _loop(sysd, -limit, limit, r, d, 400)
    assert np.max(np.abs(res.y[-1] - r)) < 1e-8
    assert np.all(res.u >= -limit - 1e-12) and np.all(res.u <= limit + 1e-12)
    touched = np.any(np.isclose(np.abs(res.u), limit, rtol=0, atol=1e-9))
    assert touched == (bounds == "active")
    x_s, u_s = ctrl.last_info["x_s"], ctrl.last_info["u_s"]
    A, B, C = sysd.A, sysd.B, sysd.C                           # the target is the loop's steady state
    assert np.allclose((A - np.eye(sysd.nx)) @ x_s + B @ (u_s + ctrl.last_info["d_hat"]), 0, atol=1e-8)
    assert np.allclose(C @ x_s, r, atol=1e-8) and np.allclose(ctrl.last_info["d_hat"], d, atol=1e-6)
    assert np.allclose(res.u[-1], u_s, atol=1e-8)


@pytest.mark.parametrize("plant", ["tank", "double_integrator", "integrator_2x2", "two_pumps", "unstable"])
def test_the_bounded_target_is_a_steady_state_within_the_bounds_closest_to_r(plant):
    """At random r and d̂ the bounded target is a steady state of the model with u_s in the bounds, equal to
    the closed form when that is inside them, and otherwise no farther from r than any other steady state
    within the bounds (sampled on the null space of [A - I, B], computed here independently)."""
    import scipy.linalg as sla

    sysd = {**PLANTS, "two_pumps": _two_pumps_one_level}[plant]()
    nx, nu, ny = sysd.nx, sysd.nu, sysd.ny
    kind = "none" if plant == "two_pumps" else "input"
    dm = DisturbanceModel(sysd, kind)
    lo, hi = np.full(nu, -0.4), np.full(nu, 0.6)
    if plant == "two_pumps":
        lo[1], hi[1] = -0.05, 0.05
    tg = SteadyStateTarget(sysd, dm, lo, hi)
    K = np.hstack([sysd.A - np.eye(nx), sysd.B])
    Z = sla.null_space(K)
    rng = np.random.default_rng(1)
    clipped = 0
    for _ in range(100):
        r = rng.uniform(-3, 3, ny)
        d = rng.uniform(-0.3, 0.3, dm.nd)         # inside the bounds: a steady state always exists
        xs, us = tg(r, d)
        assert np.allclose(K @ np.concatenate([xs, us]) + dm.Bd @ d, 0, atol=1e-9)
        assert np.all(us >= lo - 1e-12) and np.all(us <= hi + 1e-12)
        xc, uc = tg.unconstrained(r, d)
        err = np.linalg.norm(sysd.C @ xs + dm.Cd @ d - r)
        if not tg.last_clipped:
            assert np.allclose(xs, xc) and np.allclose(us, uc) and err < 1e-8
            continue
        clipped += 1
        assert tg.last_status.name == "SOLVED"
        z0 = np.concatenate([xs, us])
        for _ in range(200):                      # other steady states near the target, within the bounds
            z = z0 + Z @ rng.normal(0, 0.3, Z.shape[1])
            if np.all(z[nx:] >= lo) and np.all(z[nx:] <= hi):
                assert np.linalg.norm(sysd.C @ z[:nx] + dm.Cd @ d - r) >= err - 1e-7
    assert clipped > 5 or plant in ("tank", "double_integrator")   # there u_s = -d̂ is always inside


def test_non_square_plant_reaches_r_through_the_input_the_bound_leaves_free():
    """Two pumps, one level: the minimum-norm target puts the second pump beyond its bound; the bounded target
    moves the share to the first pump (the level integrates), and the loop settles on r inside the bounds."""
    sysd = _two_pumps_one_level()
    ctrl, res = _loop(sysd, [-2.0, -0.05], [2.0, 0.05], [1.0], None, 300, disturbance="none")
    assert ctrl.last_info["target_clipped"]
    assert abs(res.y[-1, 0] - 1.0) < 1e-8
    assert np.all(np.abs(res.u[:, 1]) <= 0.05 + 1e-12)


def test_tank_with_a_disturbance_beyond_the_bounds_stays_at_the_bound():
    """No steady state exists when the disturbance exceeds the pump's range: the input rides its bound and the
    controller keeps running (the target QP reports the infeasibility, the target input is clipped)."""
    sysd = _tank()
    ctrl, res = _loop(sysd, -0.3, 0.3, [1.0], [0.5], 200)
    assert np.all(np.isfinite(res.u)) and np.isclose(res.u[-1, 0], -0.3)
    assert ctrl.last_info["target_clipped"]


@pytest.mark.parametrize("plant", ["tank", "double_integrator", "integrator_2x2", "two_pumps", "unstable"])
def test_the_generated_c_computes_the_bounded_target_as_python(plant, tmp_path):
    """The C of the offset-free MPC with input bounds equals its Python reference on random inputs (the rule of
    mpcgen verify, same QP iterations and statuses), the target QP of the integrating plants included."""
    from mpcgen.compiled import CController
    from mpcgen.reference import compare

    sysd = {**PLANTS, "two_pumps": _two_pumps_one_level}[plant]()
    hi = [0.3, 0.05] if plant == "two_pumps" else 0.3
    ctrl = MPC(sysd, 10, Qy=1.0, R=0.1, constraints=Constraints(u_min=-np.asarray(hi), u_max=hi),
               estimator=MPCEstimator("none" if plant == "two_pumps" else "input", meas_cov=1e-4))
    assert ctrl.target.box == (plant == "unstable")
    folder = mpcgen.generate(ctrl, tmp_path / "c", name=f"p_{plant}")
    res = compare(CController(folder), ctrl, samples=300, seed=0, sysd=sysd)
    assert res.ok and res.iteration_mismatches == 0 and res.status_mismatches == 0, res
    ref = ctrl.reference_copy()                    # the same random inputs use the target QP
    rng = np.random.default_rng(0)
    used = 0
    for _ in range(100):
        ref.step(rng.standard_normal(sysd.ny), rng.standard_normal((ctrl.horizon + 1, sysd.ny)))
        used += bool(ref.last_info["target_clipped"])
    assert used >= 5
