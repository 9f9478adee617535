"""Closed-loop simulation (linear and nonlinear CasADi plants) and metrics."""

import numpy as np
import pytest

import mpcgen
from conftest import MODELS
from mpcgen.control import OptimalGPC
from mpcgen.app.metrics import overshoot, rise_time, settling_time, step_metrics
from mpcgen.app.sim import LinearPlant, NonlinearPlant, simulate
from mpcgen.control.static import StaticFeedback


def test_linear_loop_matches_hand_loop(tank):
    g = OptimalGPC(tank, 30, 0.1)
    res = simulate(LinearPlant(tank), g, 100, r=1.0)
    x = np.zeros(2)
    g.reset()
    for k in range(100):
        u = g.step(x, np.ones(31))
        assert np.allclose(res.u[k], u, atol=0, rtol=0)
        x = tank.A @ x + tank.B @ u
    assert res.t[1] == 2.0 and res.names["y"] == ["y"]


def test_input_disturbance_and_noise_are_seeded(tank):
    g = OptimalGPC(tank, 30, 0.1, xi=0.5)
    a = simulate(LinearPlant(tank), g, 300, r=1.0, input_disturbance=lambda k: 1.5 * (k >= 100),
                 noise_std=0.01, seed=3)
    b = simulate(LinearPlant(tank), g, 300, r=1.0, input_disturbance=lambda k: 1.5 * (k >= 100),
                 noise_std=0.01, seed=3)
    assert np.array_equal(a.y, b.y)
    assert abs(np.mean(a.x[-50:, 0]) - 1.0) < 0.01


@pytest.mark.parametrize("gains, paper", [((6300, 260), 0.5e-3), ((10700, 400), 0.25e-3)])
def test_maglev_pd_frame_step_nonlinear(gains, paper):
    """Seed 003 section 5.3, Table 1: a -1 mm frame step moves the plate by about +0.5 / +0.25 mm.

    Run on the nonlinear model (CVODES between samples) at 0.2 ms: at 1 ms the sampled No.2
    loop has poles of modulus 0.997 and rings for seconds.
    """
    model = mpcgen.load_model(MODELS / "maglev.py")
    Ts = 2e-4
    plant = NonlinearPlant(model, Ts=Ts)
    res = simulate(plant, StaticFeedback([[gains[0], gains[1], 0.0]]), int(1.0 / Ts),
                   w=lambda k: [-1e-3 if k * Ts >= 0.1 else 0.0, 0.0])
    z_final = res.x[-1, 0]
    assert z_final == pytest.approx(paper, rel=0.15)
    assert abs(res.x[-1, 1]) < 1e-4          # settled: plate speed below 0.1 mm/s


def test_feedback_cut_freezes_the_measurement(tank):
    ctrl = StaticFeedback([[1.0, 0.5]])
    res = simulate(LinearPlant(tank), ctrl, 50, x0=[1.0, 0.0], feedback_cut=10)
    assert np.all(res.u[10:] == 0.0) and np.any(res.u[:10] != 0.0)


def test_metrics_of_a_first_order_step():
    t = np.arange(0, 50, 0.01)
    y = 1 - np.exp(-t)
    assert rise_time(t, y, 0.0, 1.0) == pytest.approx(np.log(9), abs=0.02)        # 10-90 % = ln 9 tau
    assert overshoot(y, 0.0, 1.0) == 0.0
    assert settling_time(t, y, 1.0, 0.02) == pytest.approx(-np.log(0.02), abs=0.02)
    m = step_metrics(t, y, np.ones_like(t))
    assert m["iae"] == pytest.approx(1.0, abs=0.02) and abs(m["offset"]) < 1e-9
    assert overshoot(np.array([0, 1.2, 1.0]), 0.0, 1.0) == pytest.approx(20.0)


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(steps=0), "steps must be a positive integer"),
    (dict(steps=5, r=[[1.0, 2.0]]), "r must be a constant or rows of 1"),
    (dict(steps=5, r=[np.nan]), "NaN"),
    (dict(steps=5, input_disturbance=np.ones((3, 1))), "at least 5 rows"),
])
def test_bad_arguments(tank, kwargs, fragment):
    with pytest.raises(mpcgen.MpcgenError) as info:
        simulate(LinearPlant(tank), StaticFeedback([[1.0, 0.5]]), **kwargs)
    assert fragment in str(info.value)


# ---- one frame for every argument (issue 23 item 2): r and x0 are deviations, as in problem files

@pytest.fixture(scope="module")
def torricelli():
    model = mpcgen.load_model(f"{MODELS / 'two_tank.py'}:make_torricelli_model")
    return model, model.linearize().discretize(2.0)


def test_a_unit_set_point_is_a_step_up_on_every_plant(torricelli):
    """r = 1 raises the level by 1 V on the plant in deviations, on the linear plant at its operating
    point and on the nonlinear tank alike (it was a step down to 1 V from y_op = 5 V on the last two)."""
    model, sysd = torricelli
    y_op = float(sysd.op.y[0])
    assert y_op == pytest.approx(5.0)
    g = OptimalGPC(sysd, 30, 0.1, xi=0.5)
    r = np.ones((200 + g.horizon + 1, 1))
    dev = simulate(LinearPlant(sysd), g, 200, r=r)
    lin = simulate(LinearPlant(sysd, op=sysd.op), g, 200, r=r)
    nl = simulate(NonlinearPlant(model, Ts=2.0), g, 200, r=r)
    assert dev.y[-1, 0] == pytest.approx(1.0, abs=1e-3)
    np.testing.assert_allclose(lin.y - y_op, dev.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lin.u - lin.op["u"], dev.u, rtol=0, atol=1e-12)
    assert nl.y[-1, 0] == pytest.approx(y_op + 1.0, abs=1e-2)
    assert np.all(lin.r == y_op + 1.0) and np.all(nl.r == y_op + 1.0) and np.all(dev.r == 1.0)
    assert [e["kind"] for e in nl.events] == ["setpoint"] and nl.events[0]["k"] == 0


def test_x0_is_a_deviation_on_every_plant(torricelli):
    model, sysd = torricelli
    g = OptimalGPC(sysd, 30, 0.1)
    for plant in (LinearPlant(sysd, op=sysd.op), NonlinearPlant(model, Ts=2.0)):
        res = simulate(plant, g, 20, x0=[0.5, -0.25])
        np.testing.assert_allclose(res.x[0], plant.x_op + [0.5, -0.25], rtol=0, atol=0)
        assert res.events[0]["kind"] == "initial_state"
    with pytest.raises(mpcgen.MpcgenError, match="x0 must be 2 finite deviations"):
        simulate(LinearPlant(sysd), g, 5, x0=[1.0])


@pytest.mark.parametrize("plant", ["linear", "nonlinear"])
def test_python_arguments_mean_what_the_problem_file_means(tmp_path, torricelli, plant):
    """The Torricelli tank (y_op = 5 V): a problem file's set point and x0, passed to simulate as written,
    give the file's run sample for sample, on its linear plant at the operating point and on the model."""
    from mpcgen.app.problem import build, load_problem
    from mpcgen.app.scenario import run_problem

    path = tmp_path / "tank.toml"
    path.write_text(f"""name = "torricelli"
[model]
path = "{(MODELS / 'two_tank.py').as_posix()}:make_torricelli_model"
[discretization]
Ts = 2.0
[controller]
type = "ogpc"
N = 30
lam = 0.1
xi = 0.5
[simulation]
steps = 120
plant = "{plant}"
setpoint = {{ type = "step", value = 1.0, at = 0 }}
x0 = {{ x1 = 0.3 }}
""")
    built = build(load_problem(path))
    file_run = run_problem(built)
    model, sysd = torricelli
    py_plant = LinearPlant(sysd, op=sysd.op) if plant == "linear" else NonlinearPlant(model, Ts=2.0)
    py = simulate(py_plant, built.controller, 120, r=1.0, x0=[0.3, 0.0])
    for key in ("y", "u", "x", "r"):
        np.testing.assert_array_equal(getattr(py, key), getattr(file_run, key))
    assert file_run.y[-1, 0] == pytest.approx(sysd.op.y[0] + 1.0, abs=1e-2)
