"""Issue 22: tracked outputs distinct from measured outputs (``track=``, ``[controller] track``).

Every output is measured; only the tracked ones have set points (r is sized by them), enter the
steady-state target and are driven to r.  The invariants run over three plant classes (square,
ny > nu with one output tracked, integrating) for each supported controller (LQR, state-feedback MPC,
offset-free MPC), on the linear design plant: the tracked outputs reach their set points (offset-free
under a constant input disturbance where promised), the measured-only outputs settle where the
steady state puts them (no set point of theirs), and the generated C equals Python in closed loop.
Refusals are one line.  The cart-pole problems are checked on the nonlinear plant.
"""

import numpy as np
import pytest

import mpcgen
from clirun import run_mpcgen
from conftest import ROOT
from mpcgen.app.sim import LinearPlant, simulate
from mpcgen.control.mpc import MPC, MPCEstimator
from mpcgen.control.static import StaticFeedback, lqr
from mpcgen.control.tracking import check_setpoint_influence
from mpcgen.errors import DimensionError, LTIError, MpcgenError
from mpcgen.plant.lti import DiscreteLTI
from mpcgen.qp.rows import Constraints


def _square():
    """2 x 2, stable, coupled."""
    A = np.array([[0.9, 0.1, 0.0], [0.0, 0.8, 0.05], [0.0, 0.0, 0.7]])
    B = np.array([[1.0, 0.0], [0.0, 0.5], [0.3, 1.0]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.5]])
    return DiscreteLTI(A, B, C, np.zeros((2, 2)), Ts=1.0, output_names=["y1", "y2"], input_names=["u1", "u2"])


def _tall():
    """One input, two outputs (ny > nu), stable: only y1 can be tracked."""
    A = np.array([[0.9, 0.2, 0.0], [0.0, 0.7, 0.1], [0.1, 0.0, 0.6]])
    B = np.array([[0.0], [1.0], [0.5]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return DiscreteLTI(A, B, C, np.zeros((2, 1)), Ts=1.0, output_names=["y1", "y2"], input_names=["u"])


def _cartpole():
    """The cart-pole linearised at the upright (integrating and unstable, ny = 2 > nu = 1)."""
    built = mpcgen.build(mpcgen.load_problem(ROOT / "problems" / "cartpole_lqr.toml"))
    return built.sysd


PLANTS = {"square": (_square, None), "tall": (_tall, ["y1"]), "integrating": (_cartpole, ["x_cart"])}


def _controller(sysd, track, kind):
    """One controller of each supported kind, built alone (a refusal is that kind's own)."""
    nx = sysd.nx
    if kind == "lqr":
        return lqr(sysd, Q=np.ones(nx), R=0.1, track=track)
    if kind == "mpc":
        return MPC(sysd, 30, Q=np.ones(nx), R=0.1, track=track)
    # with input bounds: the bounded steady-state target (a QP over the steady states; with the
    # cart-pole's integrator I - A is not invertible) on the tracked rows
    cons = Constraints(u_min=-1.5, u_max=1.5) if kind == "mpc_offset_free_bounded" else None
    return MPC(sysd, 30, Q=np.ones(nx), R=0.1, track=track, constraints=cons,
               estimator=MPCEstimator("input", disturbance_cov=1e-1))


def _setpoint(sysd, ctrl):
    return 0.3 * np.ones(ctrl.nt)


KINDS = ("lqr", "mpc", "mpc_offset_free", "mpc_offset_free_bounded")
CASES = [(p, k) for p in PLANTS for k in KINDS]


@pytest.mark.parametrize("plant,kind", CASES)
def test_tracked_outputs_reach_their_set_points_and_the_others_their_steady_state(plant, kind):
    make, track = PLANTS[plant]
    sysd = make()
    ctrl = _controller(sysd, track, kind)
    rows = list(range(sysd.ny)) if track is None else [sysd.output_names.index(n) for n in track]
    assert ctrl.nt == len(rows) and list(ctrl.tracked_names) == [sysd.output_names[i] for i in rows]
    r = _setpoint(sysd, ctrl)
    du = None
    if kind.startswith("mpc_offset_free"):              # a constant input disturbance: offset-free promised
        du = lambda k: 0.05 * np.ones(sysd.nu) * (k >= 100)
    steps = 1500 if plant == "integrating" else 400       # the cart-pole's slow cart mode (Q = 1, R = 0.1)
    res = simulate(LinearPlant(sysd), ctrl, steps, r=r, input_disturbance=du)
    y_end = res.y[-1]
    assert np.allclose(y_end[rows], r, atol=1e-6), (y_end, r)
    # the measured-only outputs: where the steady state holding the tracked ones puts them (no set point)
    others = [i for i in range(sysd.ny) if i not in rows]
    if others:
        xs = np.linalg.lstsq(np.vstack([np.hstack([sysd.A - np.eye(sysd.nx), sysd.B]),
                                        np.hstack([sysd.C[rows], np.zeros((len(rows), sysd.nu))])]),
                             np.concatenate([-(sysd.B @ (du(steps - 1) if du else np.zeros(sysd.nu))), r]),
                             rcond=None)[0][:sysd.nx]
        assert np.allclose(y_end[others], (sysd.C @ xs)[others], atol=1e-6)
        assert np.allclose(res.r[:, others], 0.0)     # they have no set point: the operating output
    assert np.allclose(res.r[-1, rows], r)


@pytest.mark.parametrize("plant,kind", CASES)
def test_c_equals_python_in_closed_loop(plant, kind, tmp_path):
    from mpcgen.codegen import generate
    from mpcgen.compiled import CController
    from mpcgen.reference import compare

    make, track = PLANTS[plant]
    sysd = make()
    ctrl = _controller(sysd, track, kind)
    name = f"t_{plant}_{KINDS.index(kind)}"
    folder = generate(ctrl, tmp_path / "c", name=name)
    c = CController(folder)
    assert c.nt == ctrl.nt and c.nr == (c.N + 1) * ctrl.nt
    header = (folder / "include" / f"{name}.h").read_text()
    if track is not None:
        assert f"{name.upper()}_NT 1" in header and "measured only" in header
    cmp = compare(c, ctrl, samples=300)
    assert cmp.ok, cmp
    assert cmp.max_rel_error < 1e-9


@pytest.mark.parametrize("make", [_tall, _cartpole])
@pytest.mark.parametrize("kind", KINDS)
def test_more_outputs_than_inputs_without_track_is_refused_in_one_line(make, kind):
    sysd = make()
    with pytest.raises(MpcgenError) as exc:
        _controller(sysd, None, kind)
    msg = str(exc.value)
    assert "\n" not in msg and "tracked outputs" in msg and "track = [...]" in msg


def test_unknown_or_repeated_track_names_are_refused_naming_the_outputs():
    sysd = _tall()
    with pytest.raises(LTIError, match=r"'y3' is not an output of the model; expected some of y1, y2"):
        lqr(sysd, 1.0, 1.0, track=["y3"])
    with pytest.raises(LTIError, match="named twice"):
        MPC(sysd, 5, Q=1.0, R=1.0, track=["y1", "y1"])


def test_a_set_point_that_cannot_move_the_input_is_an_error():
    sysd = _tall()
    with pytest.raises(LTIError, match=r"the set point of 'y2' cannot move the input"):
        check_setpoint_influence(np.array([[1.0, 0.0]]), sysd, (0, 1), "test")
    check_setpoint_influence(np.array([[1.0, 1e-3]]), sysd, (0, 1), "test")
    # a law without a set-point gain refuses a set point instead of ignoring it
    law = StaticFeedback([[1.0, 0.5, 0.1]], sys=sysd)
    assert np.allclose(law.step(np.zeros(3), 0.0), 0.0)
    with pytest.raises(DimensionError, match="no set-point gain"):
        law.step(np.zeros(3), 0.3)


def test_a_regulator_tracks_nothing_and_refuses_a_set_point():
    sysd = _tall()
    reg = MPC(sysd, 10, Q=1.0, R=1.0, track=[])
    assert reg.nt == 0 and reg.qp.layout.segment("r0").size == 0
    assert np.allclose(reg.step(np.zeros(3), 0.0), 0.0)
    with pytest.raises(DimensionError, match="tracks no output"):
        reg.step(np.zeros(3), 1.0)
    with pytest.raises(MpcgenError, match="at least one tracked output"):
        reg.to_ir()


def test_the_simulation_set_point_is_sized_by_the_tracked_outputs():
    sysd = _tall()
    ctrl = lqr(sysd, 1.0, 0.1, track=["y1"])
    with pytest.raises(DimensionError, match=r"rows of 1 set points \(the tracked outputs y1\)"):
        simulate(LinearPlant(sysd), ctrl, 10, r=[[0.1, 0.2]])


# ------------------------------------------------------------------------------------------ problem files

def _cartpole_file(tmp_path, text, name="p"):
    base = (ROOT / "problems" / "cartpole_mpc.toml").read_text().replace("../models", str(ROOT / "models"))
    path = tmp_path / f"{name}.toml"
    path.write_text(text(base))
    return path


@pytest.mark.parametrize("edit,message", [
    (lambda t: t.replace('track = ["x_cart"]', 'track = ["x_crt"]'),
     r"controller.track\[0\]: 'x_crt' is not an output of cartpole; expected some of x_cart, theta"),
    (lambda t: t.replace('track = ["x_cart"]\n', ''),
     r"controller: MPC: 2 tracked outputs \(x_cart, theta\) but 1 input"),
    (lambda t: t.replace('x_cart = { type', 'theta = { type'),
     r"simulation.setpoint.theta: 'theta' is measured only \(not in controller.track\)"),
    (lambda t: t.replace('u_max = 1.5', 'u_max = 1.5\ny_max = { x_crt = 0.4 }'),
     r"constraints.y_max.x_crt: not an output of cartpole; expected one of x_cart, theta"),
    (lambda t: t.replace('u_max = 1.5', 'u_max = 1.5\ny_max = nan'), r"constraints.y_max: a bound must be"),
])
def test_problem_file_errors_are_one_line(tmp_path, edit, message):
    import re

    path = _cartpole_file(tmp_path, edit)
    r = run_mpcgen("simulate", path, "--steps", "5")
    assert r.returncode != 0
    err = r.stderr.strip()
    assert err.count("\n") == 0 and re.search(message, err), err
    assert str(path) in err


def test_track_on_a_controller_that_tracks_every_output_is_refused(tmp_path):
    text = (ROOT / "problems" / "quadruple_tank_ogpc.toml").read_text().replace("../models", str(ROOT / "models"))
    text = text.replace("[controller]\n", '[controller]\ntrack = ["y1"]\n')
    path = tmp_path / "q.toml"
    path.write_text(text)
    r = run_mpcgen("check", path)
    assert r.returncode != 0 and r.stderr.count("\n") == 1
    assert "controller.track: the 'ogpc' controller tracks every output" in r.stderr
    assert "supported by mpc, lqr" in r.stderr


def test_output_bounds_by_name_and_inf(tmp_path):
    path = _cartpole_file(tmp_path, lambda t: t.replace(
        'u_max = 1.5', 'u_max = 1.5\ny_max = { x_cart = 0.32 }\ny_min = -inf\nx_max = { theta = inf }'))
    built = mpcgen.build(mpcgen.load_problem(path))
    c = built.controller.constraints
    assert c.y_max.tolist() == [0.32, np.inf] and np.all(c.y_min == -np.inf)
    ymax_rows = [ch for k, ch in zip(built.controller.qp.row_kinds, built.controller.qp.row_channels)
                 if k.name == "Y_MAX"]
    assert ymax_rows and set(ymax_rows) == {0}          # rows for x_cart only, none for the infinite bounds
    r = run_mpcgen("simulate", path, "--json")
    assert r.returncode == 0, r.stderr
    import json

    out = json.loads(r.stdout)
    assert out["bounds"]["y"] == [[None, 0.32], [None, None]]


# ------------------------------------------------------------------------------------------ mpcgen qp

def test_qp_of_the_offset_free_mpc_takes_d_xs_us():
    import json

    path = ROOT / "problems" / "maglev_mpc_offset_free.toml"
    r = run_mpcgen("qp", path, "--d", "0.5", "--xs", "1e-4,0,0.01", "--us", "-0.3", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    built = mpcgen.build(mpcgen.load_problem(path))
    lay = built.controller.qp.layout
    p = np.array(out["p"])
    assert p[lay.slice("d")].tolist() == [0.5] and p[lay.slice("xs")].tolist() == [1e-4, 0.0, 0.01]
    assert p[lay.slice("us")].tolist() == [-0.3]
    # --r goes through the controller's own target with --d
    r2 = run_mpcgen("qp", path, "--r", "-1e-4", "--d", "0.5", "--json")
    p2 = np.array(json.loads(r2.stdout)["p"])
    xs, us = built.controller.target(np.array([-1e-4]), np.array([0.5]))
    assert np.allclose(p2[lay.slice("xs")], xs) and np.allclose(p2[lay.slice("us")], us)
    for args, message in ((("--xs", "1,2"), "--xs has 2 values, expected 3"),
                          (("--r", "1", "--us", "1"), "--r with --xs/--us"),
                          (("--d", "1,2"), "--d has 2 values, expected 1 (d[V])")):
        bad = run_mpcgen("qp", path, *args)
        assert bad.returncode != 0 and bad.stderr.count("\n") == 1 and message in bad.stderr
    bad = run_mpcgen("qp", ROOT / "problems" / "maglev_mpc.toml", "--d", "1")
    assert bad.returncode != 0 and "--d: this QP has no such parameter" in bad.stderr


# ------------------------------------------------------------------------------------------ the cart-pole

@pytest.mark.parametrize("name", ["cartpole_mpc", "cartpole_lqr"])
def test_cartpole_reaches_the_cart_step_with_the_pole_upright_on_the_nonlinear_plant(name):
    from mpcgen.app.scenario import run_problem

    built = mpcgen.build(mpcgen.load_problem(ROOT / "problems" / f"{name}.toml"))
    assert built.problem.simulation.plant == "nonlinear"
    res = run_problem(built)
    i_x, i_th = res.names["y"].index("x_cart"), res.names["y"].index("theta")
    assert abs(res.y[-1, i_x] - 0.3) < 1e-4                 # reaches 0.3 m
    assert abs(res.y[-1, i_th]) < 1e-5                     # the pole back upright
    assert np.max(np.abs(res.y[:, i_th])) < 0.2             # and never far from it (rad)
    assert np.max(res.y[:, i_x]) < 0.31                     # little overshoot
    if name == "cartpole_mpc":
        assert np.min(res.u) >= -1.5 - 1e-9 and np.isclose(np.min(res.u), -1.5)   # the force limit is active


def test_the_optimal_gpc_on_more_outputs_than_inputs_points_to_track():
    from mpcgen.control.ogpc import OptimalGPC

    with pytest.raises(LTIError) as exc:
        OptimalGPC(_tall(), 10, 0.1)
    assert "\n" not in str(exc.value) and "mpc or lqr with track = [...]" in str(exc.value)


def test_a_set_point_for_a_law_without_set_point_gain_is_refused_at_check(tmp_path):
    text = (ROOT / "problems" / "maglev_pd_step.toml").read_text().replace("../models", str(ROOT / "models"))
    path = tmp_path / "pd.toml"
    path.write_text(text + '\nsetpoint = { type = "step", value = 1e-4 }\n' if "[simulation]" in text else text)
    r = run_mpcgen("check", path)
    assert r.returncode != 0 and r.stderr.count("\n") == 1
    assert "simulation.setpoint: the 'pd' controller has no set-point gain" in r.stderr
