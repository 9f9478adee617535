"""Issue 22: the constrained optimal GPC's QP predicts with a disturbance estimate.

Its cost is the paper's (no disturbance model; the 2-DOF integrator sigma carries the compensation),
so under an unmeasured constant disturbance the QP's plan drifts away from the true steady state and
a bound between the two held the loop off its set point: on the 2x2 plant below (Kalman predictor, a
state disturbance of -3 from sample 100, output bounds 0.05 outside the range the unbounded loop
covers) it settled 0.148 off, soft or hard; with an input box 0.01 outside the unbounded inputs
0.333 off.  The rows now predict with the Kalman innovation (or, with the state measured, the
one-step state prediction error) held constant (mpcgen/control/constrained.py, "A prediction
consistent with the disturbance").  The invariants over plant classes:

(b) a bound the unbounded closed loop stays clear of leaves the loop equal to it (to 1e-9);
(c) with bounds active in the transient and a steady state strictly inside them, the output reaches
    the set point (offset < 1e-6);
and without a disturbance the estimate and sigma stay zero, so the rows are the paper's; the
generated C equals Python in closed loop.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpcgen.control.constrained import ConstrainedOGPC, disturbance_prediction
from mpcgen.control.ogpc import OptimalGPC
from mpcgen.plant.lti import DiscreteLTI
from mpcgen.qp.rows import Constraints


def _plant(A, B, C):
    A, B, C = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C))
    return DiscreteLTI(A, B, C, np.zeros((C.shape[0], B.shape[1])), Ts=1.0)


_MIMO_A = [[0.9, 0.1, 0.0], [0.0, 0.8, 0.05], [0.02, 0.0, 0.7]]
_MIMO_B = np.array([[0.5, 0.0], [0.1, 0.3], [0.0, 0.4]])
_MIMO_C = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 1.0]])
_SCALE_U = np.array([1e3, 1e-2])      # inputs in m^3/s and kW, outputs in m and K
_SCALE_Y = np.array([1.0, 50.0])

#: name: (plant, lam, set point, state disturbance direction E, size)
PLANTS = {
    "stable_siso": (_plant([[0.9, 0.1], [0.0, 0.8]], [[0.0], [0.2]], [[1.0, 0.0]]), 0.1, [1.0], [0.05, 0.1], 1.0),
    "mimo_2x2": (_plant(_MIMO_A, _MIMO_B, _MIMO_C), 0.1, [1.0, 0.5], [0.0, 0.2, 0.3], -3.0),
    "integrating": (_plant([[1.0, 0.1], [0.0, 0.7]], [[0.0], [0.1]], [[1.0, 0.0]]), 0.1, [1.0], [0.02, 0.05], 1.0),
    "badly_scaled": (_plant(_MIMO_A, _MIMO_B / _SCALE_U, _SCALE_Y[:, None] * _MIMO_C),
                     np.diag(0.1 * _SCALE_U ** 2), [1.1, 353.0 * 0.01], [0.0, 0.2, 0.3], 2.0),
}
OBSERVERS = [None, "kalman"]


def _design(name, observer, constraints=None, N=20):
    sysd, lam, *_ = PLANTS[name]
    g = OptimalGPC(sysd, N, lam, xi=0.5, observer=observer)
    assert g.is_stable()
    return g if constraints is None else ConstrainedOGPC(g, constraints)


def _loop(ctrl, name, steps=300, w=None, step_at=5, onset=100):
    """The closed loop on the linear plant: a set-point step and a constant state disturbance."""
    sysd, _, r, E, size = PLANTS[name]
    w = size if w is None else w
    A, B, C = sysd.A, sysd.B, sysd.C
    x = np.zeros(sysd.nx)
    Y, U, active = [], [], 0
    ctrl.reset()
    for t in range(steps):
        y = C @ x
        rr = np.tile(np.asarray(r, dtype=float) if t >= step_at else np.zeros(sysd.ny), (ctrl.horizon + 1, 1))
        u = np.asarray(ctrl.step(y if ctrl.measures == "output" else x, rr), dtype=float)
        active += int((getattr(ctrl, "last_info", None) or {}).get("active", 0) > 0)
        Y.append(y)
        U.append(u)
        x = A @ x + B @ u + np.asarray(E, dtype=float) * w * (t >= onset)
    return np.array(Y), np.array(U), np.asarray(r, dtype=float), active


def _bounds_around(Y, U, margin, kind):
    """Bounds the loop (Y, U) stays clear of by ``margin`` of its range, per channel."""
    def box(v):
        span = np.maximum(v.max(0) - v.min(0), 1e-12)
        return (v.min(0) - margin * span).tolist(), (v.max(0) + margin * span).tolist()

    if kind in ("soft", "hard"):
        lo, hi = box(Y)
        return Constraints(y_min=lo, y_max=hi, softening=kind)
    lo, hi = box(U)
    dlo, dhi = box(np.diff(np.vstack([np.zeros(U.shape[1]), U]), axis=0))
    return Constraints(u_min=lo, u_max=hi, du_min=dlo, du_max=dhi)


def test_the_reproduction_is_offset_free():
    """The 2x2 plant with the Kalman predictor (issue 22's defect: 0.148 and 0.333 off before)."""
    Y0, U0, r, _ = _loop(_design("mimo_2x2", "kalman"), "mimo_2x2", steps=400)
    assert np.abs(Y0[-1] - r).max() < 1e-9
    for cons in (Constraints(y_max=(Y0.max(0) + 0.05).tolist(), y_min=(Y0.min(0) - 0.05).tolist()),
                 Constraints(y_max=(Y0.max(0) + 0.05).tolist(), y_min=(Y0.min(0) - 0.05).tolist(),
                             softening="hard")):
        Y, _, _, _ = _loop(_design("mimo_2x2", "kalman", cons), "mimo_2x2", steps=400)
        assert np.abs(Y[-1] - r).max() < 1e-9
    w = 1.0
    Y0, U0, r, _ = _loop(_design("mimo_2x2", "kalman"), "mimo_2x2", w=w)
    cons = Constraints(u_max=(U0.max(0) + 0.01).tolist(), u_min=(U0.min(0) - 0.01).tolist())
    Y, U, _, _ = _loop(_design("mimo_2x2", "kalman", cons), "mimo_2x2", w=w)
    assert np.abs(Y[-1] - r).max() < 1e-9
    assert np.abs(Y - Y0).max() < 1e-9                 # the box is never reached: the unbounded loop


@pytest.mark.parametrize("kind", ["soft", "hard", "input"])
@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("name", sorted(PLANTS))
def test_a_bound_the_loop_stays_clear_of_changes_nothing(name, observer, kind):
    """(b): bounds a quarter of the loop's range outside it, with the set-point step and the disturbance."""
    Y0, U0, _, _ = _loop(_design(name, observer), name)
    ctrl = _design(name, observer, _bounds_around(Y0, U0, 0.25, kind))
    Y, U, _, _ = _loop(ctrl, name)
    scale = max(1.0, np.abs(U0).max())
    assert np.abs(U - U0).max() < 1e-9 * scale and np.abs(Y - Y0).max() < 1e-9 * max(1.0, np.abs(Y0).max())


@pytest.mark.parametrize("kind", ["input", "soft", "hard"])
@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("name", sorted(PLANTS))
def test_active_bounds_with_the_steady_state_inside_reach_the_set_point(name, observer, kind):
    """(c): bounds that cut the set-point transient but keep the disturbed steady state strictly inside."""
    Y0, U0, r, _ = _loop(_design(name, observer), name, steps=600)
    u_end, y_end = U0[-1], Y0[-1]
    if kind == "input":     # halfway between the steady input and the transient's extreme, per channel
        hi = u_end + 0.5 * (U0.max(0) - u_end) + 1e-3 * np.abs(u_end).max()
        lo = u_end + 0.5 * (U0.min(0) - u_end) - 1e-3 * np.abs(u_end).max()
        cons = Constraints(u_min=lo.tolist(), u_max=hi.tolist())
    else:                   # halfway into the overshoot and undershoot of the outputs
        hi = y_end + 0.5 * (Y0.max(0) - y_end) + 1e-3
        lo = y_end + 0.5 * (Y0.min(0) - y_end) - 1e-3
        cons = Constraints(y_min=lo.tolist(), y_max=hi.tolist(), softening=kind)
    Y, U, _, active = _loop(_design(name, observer, cons), name, steps=600)
    assert active > 0                                   # the bounds do act
    assert np.abs(Y[-1] - r).max() < 1e-6 * max(1.0, np.abs(r).max())


@pytest.mark.parametrize("observer", OBSERVERS)
def test_without_a_disturbance_the_rows_are_the_papers(observer):
    """Nominal loop: sigma and the estimate stay zero, so the rows bound V + J~ sigma and G1 M V + G2 x."""
    cons = Constraints(u_max=[1.2, 0.5], u_min=[-1.0, -1.0], y_max=[1.02, 0.6])
    ctrl = _design("mimo_2x2", observer, cons)
    seen = []
    orig = ctrl.parameter

    def spy(x, R, sigma, dist=None):
        seen.append((np.abs(sigma).max(), np.abs(dist).max()))
        return orig(x, R, sigma, dist)

    ctrl.parameter = spy
    _, _, _, active = _loop(ctrl, "mimo_2x2", w=0.0)
    assert active > 0 and np.max(seen) < 1e-12
    q = ctrl.qp
    seg = q.layout.slice("e" if observer else "w")
    p = np.zeros(q.np)
    p[q.layout.slice("x")] = np.arange(1.0, 4.0)
    p[q.layout.slice("R")] = 0.7
    lo, hi, _ = q.bounds_at(p)
    p2 = p.copy()
    p2[seg] = 1.0
    lo2, hi2, _ = q.bounds_at(p2)
    assert np.array_equal(lo[:2], lo2[:2]) and np.array_equal(hi[:2], hi2[:2])   # u(t): the applied input
    assert np.all(hi2[2:4] != hi[2:4])                  # u(t+1) and the outputs see the estimate


def test_the_estimates_effect_on_the_outputs_and_the_steady_input():
    """disturbance_prediction against a simulation of x+ = A x + B u + w, y = C x + v with the estimate."""
    g = _design("mimo_2x2", "kalman")
    A, B, C = g.sys.A, g.sys.B, g.sys.C
    e = np.array([0.3, -0.2])
    Yd, Ud = disturbance_prediction(g, "e")
    x, ys = np.zeros(3), []
    for _ in range(g.N):
        x = A @ x + g.observer.K @ e
        ys.append(C @ x + e)
    assert np.allclose(Yd @ e, np.concatenate(ys[g.d - 1:]), atol=1e-12)
    u = Ud @ e                                          # holds y = 0 against the estimate
    xs = np.linalg.solve(np.eye(3) - A, B @ u + g.observer.K @ e)
    assert np.allclose(C @ xs + e, 0.0, atol=1e-12)
    with pytest.raises(Exception, match="'e' .* or 'w'"):
        disturbance_prediction(g, "d")


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 31 - 1), observer=st.sampled_from(OBSERVERS))
def test_random_stable_plants_reach_the_set_point_with_an_active_input_box(seed, observer):
    """(c) on random stable 2x2 plants (3 states) under a random constant state disturbance."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    A = Q @ np.diag(rng.uniform(0.2, 0.9, 3)) @ Q.T
    B, C = rng.standard_normal((3, 2)), rng.standard_normal((2, 3))
    sysd = _plant(A, B, C)
    M = np.block([[A - np.eye(3), B], [C, np.zeros((2, 2))]])
    if np.linalg.cond(M) > 1e6:
        return
    g = OptimalGPC(sysd, 20, 0.1, xi=0.5, observer=observer)
    if not g.is_stable():
        return
    PLANTS["random"] = (sysd, 0.1, [1.0, -0.5], rng.standard_normal(3), 1.0)
    try:
        Y0, U0, r, _ = _loop(g, "random", steps=500)
        if np.abs(Y0[-1] - r).max() > 1e-9:          # a slow loop: not settled in 500 samples
            return
        u_end = U0[-1]
        span = U0.max(0) - U0.min(0)
        hi = np.maximum(u_end + 0.5 * (U0.max(0) - u_end), u_end + 0.05 * span)
        if np.all(U0 <= hi):          # the input peaks at its steady value: no box below the peak to make active
            return
        cons = Constraints(u_max=hi.tolist(), u_min=(U0.min(0) - 0.1 * span).tolist())
        c = ConstrainedOGPC(OptimalGPC(sysd, 20, 0.1, xi=0.5, observer=observer), cons)
        Y, _, _, active = _loop(c, "random", steps=500)
    finally:
        del PLANTS["random"]
    assert active > 0
    assert np.abs(Y[-1] - r).max() < 1e-6


@pytest.mark.parametrize("observer, softening", [(None, "hard"), ("kalman", "soft")])
def test_the_generated_c_equals_python_in_closed_loop(tmp_path, observer, softening):
    """(e): the C (strict warnings) and Python in the disturbed closed loop, box, rate and output bounds active."""
    from mpcgen.codegen import generate
    from mpcgen.compiled import CController

    cons = Constraints(u_min=[-1.0, -1.5], u_max=[1.4, 1.0], du_min=[-0.4, -0.4], du_max=[0.4, 0.4],
                       y_max=[1.03, 0.9], softening=softening)
    py = _design("mimo_2x2", observer, cons)
    assert ("e" if observer else "w") in py.qp.layout
    with CController(generate(py, out=tmp_path / "gen", name="dist_qp")) as c:
        Yc, Uc, _, _ = _loop(c, "mimo_2x2", w=-1.0)
    Yp, Up, r, active = _loop(py.reference_copy(), "mimo_2x2", w=-1.0)
    assert active >= 5                                  # the bounds act in the transients
    assert np.abs(Uc - Up).max() < 1e-11 * max(1.0, np.abs(Up).max())
    assert np.abs(Yp[-1] - r).max() < 1e-6              # and the loop is offset-free


def test_the_shipped_tank_with_the_kalman_predictor_reaches_the_set_point_under_its_pump_limit(tmp_path):
    """problems/tank_ogpc_constrained.toml with the Kalman predictor and -0.3 V on the pump: the steady input
    0.789 V lies inside the 0.8 V limit; the model-only rows held the pump at 0.8 V, 0.012 V off at the end."""
    from conftest import ROOT
    from mpcgen.app.problem import build, load_problem
    from mpcgen.app.scenario import run_problem

    text = (ROOT / "problems" / "tank_ogpc_constrained.toml").read_text()
    text = text.replace('limit_handling = "qp"', 'limit_handling = "qp"\nobserver = "kalman"')
    text = text.replace("steps = 300", "steps = 800").replace("value = 0.3, at = 200", "value = -0.3, at = 200")
    text = text.replace('path = "../models', f'path = "{ROOT / "models"}')
    path = tmp_path / "tank_kalman.toml"
    path.write_text(text)
    res = run_problem(build(load_problem(path)))
    assert abs(res.y[-1, 0] - res.r[-1, 0]) < 1e-9
    assert res.u[-1, 0] == pytest.approx(0.7889, abs=1e-4) and res.u[300:, 0].max() < 0.8 - 1e-3
