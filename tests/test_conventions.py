"""The conventions of results: absolute values for linear and nonlinear plants, units, MIMO metrics, segments.

Problem files give bounds, set points, disturbances and x0 as deviations from
the operating point; every result (SimResult, simulate's text, JSON and CSV,
plots, study reports) is in absolute values, with the bounds shifted into the
same frame, each channel's unit and the model's time unit.
"""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import ROOT
from clirun import run_mpcgen
from mpcgen.app.metrics import step_segments
from mpcgen.app.problem import ProblemError, build, load_problem
from mpcgen.app.scenario import problem_bounds, run_metrics, run_problem, scenario_metrics
from mpcgen.app.sim import LinearPlant, signal_onsets, simulate

PROBLEMS = ROOT / "problems"


def problem_text(name, **replace):
    text = (PROBLEMS / f"{name}.toml").read_text().replace('path = "../models/', f'path = "{ROOT}/models/')
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def write(tmp_path, text, name="p.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


QT_SETPOINT = 'setpoint = { type = "step", value = [1.0, 0.6], at = 4 }'


@pytest.fixture(scope="module")
def quad_linear(tmp_path_factory):
    """The quadruple tank of problems/quadruple_tank_ogpc.toml on its linear plant (operating input 3 V)."""
    p = write(tmp_path_factory.mktemp("q"), problem_text("quadruple_tank_ogpc",
                                                          **{'plant = "nonlinear"': 'plant = "linear"'}))
    built = build(load_problem(p))
    return built, run_problem(built, steps=160)


# ------------------------------------------------------------------------------------ the frame

def test_linear_plant_results_are_absolute_like_the_nonlinear_ones(quad_linear):
    built, res = quad_linear
    op = built.op
    assert np.allclose(res.op["u"], [3.0, 3.0]) and np.allclose(res.op["y"], op.y)
    assert np.allclose(res.y[0], op.y, atol=1e-12) and np.allclose(res.x[0], op.x, atol=1e-12)
    assert res.u.min() > 1.5 - 1e-9 and res.u.max() < 4.0 + 1e-9          # 1.5 V <= v <= 4 V, absolute
    # the same loop in deviation variables (a LinearPlant without operating point), shifted
    sim = built.problem.simulation
    rebuilt = build(built.problem, built.path)
    r = np.zeros((160 + rebuilt.controller.horizon + 1, 2))
    r[4:] = [1.0, 0.6]
    du = np.zeros((160, 2))
    du[120:, 0] = 0.4
    dev = simulate(LinearPlant(rebuilt.sysd), rebuilt.controller, 160, r=r, input_disturbance=du, seed=sim.seed)
    assert np.allclose(res.y - op.y, dev.y, atol=1e-9) and np.allclose(res.u - op.u, dev.u, atol=1e-9)
    assert np.all(dev.op["u"] == 0) and dev.units["y"] == ["V", "V"]


def test_linear_and_nonlinear_plants_agree_near_the_operating_point(tmp_path, quad_linear):
    _, lin = quad_linear
    p = write(tmp_path, problem_text("quadruple_tank_ogpc"))
    non = run_problem(build(load_problem(p)), steps=160)
    assert np.max(np.abs(lin.y - non.y)) < 0.05 and np.max(np.abs(lin.u - non.u)) < 0.1
    assert lin.units == non.units and lin.time_unit == non.time_unit == "s"


def test_bounds_are_shifted_into_the_frame_of_the_run(quad_linear):
    built, res = quad_linear
    b = problem_bounds(built.problem, res)
    assert b["u"] == [[1.5, 4.0], [1.5, 4.0]] and b["du"] == [[-0.3, 0.3], [-0.3, 0.3]]
    assert b["y"][0] == [None, pytest.approx(built.op.y[0] + 1.2)]
    assert b["y"][1] == [None, pytest.approx(built.op.y[1] + 0.5)]
    m = run_metrics(res, b)
    for i, name in enumerate(res.names["u"]):                 # the activity in that same frame
        u = res.u[:, i]
        assert m["inputs"][name]["u_at_max_pct"] == pytest.approx(100 * np.mean(u >= 4.0 - 2.5e-3))
        assert m["inputs"][name]["u_at_min_pct"] == pytest.approx(100 * np.mean(u <= 1.5 + 2.5e-3))
    assert 0 < m["inputs"]["v1"]["u_at_max_pct"] < 5                 # pump 1 on its 4 V bound for a few samples


# ------------------------------------------------------------------------------------ per-channel signals

def test_setpoint_per_output_each_at_its_own_time(tmp_path):
    sp = 'setpoint = { y1 = { type = "step", value = 1.0, at = 4 }, y2 = { type = "step", value = 0.3, at_time = 100 } }'
    p = write(tmp_path, problem_text("quadruple_tank_ogpc", **{QT_SETPOINT: sp,
              'input_disturbance = { type = "step", value = [0.4, 0.0], at = 120 }':
              'input_disturbance = { v2 = { type = "step", value = -0.2, at = 60 } }',
              'plant = "nonlinear"': 'plant = "linear"'}))
    built = build(load_problem(p))
    res = run_problem(built, steps=100)
    dr = res.r - built.op.y
    assert np.all(dr[:4, 0] == 0) and np.all(dr[4:, 0] == 1.0)
    assert np.all(dr[:20, 1] == 0) and np.allclose(dr[20:, 1], 0.3)           # 100 s = sample 20
    assert [(e["k"], e["kind"], e["channel"]) for e in res.events] == [
        (4, "setpoint", "y1"), (20, "setpoint", "y2"), (60, "input_disturbance", "v2")]
    m = run_metrics(res)["outputs"]
    assert (m["y1"]["segment"]["start"], m["y1"]["segment"]["end"]) == (4, 20)   # to the next event
    assert (m["y2"]["segment"]["start"], m["y2"]["segment"]["end"]) == (20, 60)
    assert "set-point change of y2" in m["y1"]["segment"]["until"]


@pytest.mark.parametrize("key, text, fragment", [
    ("setpoint", 'setpoint = { y1 = { type = "step", value = 1.0 }, y3 = { type = "step", value = 1.0 } }',
     "simulation.setpoint.y3: not an output of the plant; expected one of y1, y2"),
    ("input_disturbance", 'input_disturbance = { pump1 = { type = "step", value = 0.1 } }',
     "simulation.input_disturbance.pump1: not an input of the plant; expected one of v1, v2"),
    ("output_disturbance", 'output_disturbance = { v1 = { type = "step", value = 0.1 } }',
     "simulation.output_disturbance.v1: not an output of the plant; expected one of y1, y2"),
])
def test_unknown_channel_is_one_error_naming_file_and_key(tmp_path, key, text, fragment):
    lines = [line for line in problem_text("quadruple_tank_ogpc").splitlines() if not line.startswith(key + " =")]
    p = write(tmp_path, "\n".join(lines) + "\n" + text + "\n")
    with pytest.raises(ProblemError) as info:
        run_problem(build(load_problem(p)), steps=5)
    msg = str(info.value)
    assert msg.startswith(str(p)) and fragment in msg and "\n" not in msg
    r = run_mpcgen("simulate", p, "--steps", "5")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and fragment in r.stderr


@pytest.mark.parametrize("text, fragment", [
    ('setpoint = { y1 = { type = "square" } }', "simulation.setpoint.y1: a square signal needs 'period'"),
    ('setpoint = { y1 = { type = "step", valu = 1.0 } }', "simulation.setpoint.y1.valu: unknown key"),
    ('setpoint = { type = "step", valu = 1.0 }', "simulation.setpoint.valu: unknown key"),
    ("setpoint = 3.0", "simulation.setpoint: expected a signal table"),
])
def test_schema_errors_of_per_channel_signals(tmp_path, text, fragment):
    p = write(tmp_path, problem_text("quadruple_tank_ogpc", **{QT_SETPOINT: text}))
    with pytest.raises(ProblemError) as info:
        load_problem(p)
    assert str(info.value).startswith(str(p)) and fragment in str(info.value)


# ------------------------------------------------------------------------------------ events and segments

def test_signal_onsets():
    v = np.zeros((10, 3))
    v[3:, 0] = 1.0                                   # a step
    v[:, 1] = [1, 1, -1, -1, 1, 1, -1, -1, 1, 1]     # a square wave: one onset per edge
    v[:, 2] = np.sin(np.arange(10))                  # random-like motion: only its start (sin 0 = 0: at 1)
    assert signal_onsets(v) == [(0, 1), (1, 2), (2, 1), (3, 0), (4, 1), (6, 1), (8, 1)]
    assert signal_onsets(np.full((4, 1), 5.0), rest=[5.0]) == []


def test_tank_ogpc_overshoot_is_that_of_the_set_point_segment():
    """problems/tank_ogpc.toml: set-point step at 10 s, 1.5 V input disturbance at 300 s.  The whole-run
    overshoot (17.5 %) was the disturbance's peak; the step's own is 2.8 %, on 10 s .. 300 s."""
    built = build(load_problem(PROBLEMS / "tank_ogpc.toml"))
    res = run_problem(built)
    m = scenario_metrics(res)
    y = res.y[:, 0]
    assert 100 * (y.max() - 1.0) == pytest.approx(17.52, abs=0.01)       # the peak after the disturbance
    assert m["overshoot_pct"] == pytest.approx(100 * (y[5:150].max() - 1.0))
    assert m["overshoot_pct"] == pytest.approx(2.83, abs=0.01)
    seg = run_metrics(res)["outputs"]["y"]["segment"]
    assert (seg["t_start"], seg["t_end"], seg["y0"], seg["target"]) == (10.0, 300.0, 0.0, 1.0)
    assert seg["cause"] == "set-point change of y" and seg["until"] == "input disturbance on u"
    inside = np.abs(y[5:150] - 1.0) > 0.02
    last = np.nonzero(inside)[0][-1]
    assert m["settling_time"] == pytest.approx(res.t[5 + last + 1] - 10.0)  # from the change, not from t = 0
    assert m["iae"] == pytest.approx(35.908, abs=1e-3)                    # whole-run metrics unchanged


def test_segments_of_a_square_wave_and_of_an_initial_displacement():
    t = np.arange(40.0)
    r = np.where((np.arange(40) // 10) % 2 == 0, 1.0, -1.0)
    y = np.concatenate([[0.0], r[:-1]])                                  # follows one sample late
    events = [{"k": int(k), "kind": "setpoint", "channel": "y"} for k, _ in signal_onsets(r, [0.0])]
    segs = step_segments(t, y, r, events, "y", y_rest=0.0)
    assert [(s["start"], s["end"], s["y0"], s["target"]) for s in segs] == [
        (0, 10, 0.0, 1.0), (10, 20, 1.0, -1.0), (20, 30, -1.0, 1.0), (30, 40, 1.0, -1.0)]
    assert all(s["settling_time"] == 1.0 and s["overshoot_pct"] == 0.0 for s in segs)
    segs = step_segments(t, np.exp(-t / 3), np.zeros(40), [{"k": 0, "kind": "initial_state", "channel": None}], "y")
    assert segs[0]["cause"] == "initial state" and segs[0]["y0"] == 1.0 and segs[0]["until"] == "end of the run"


# ------------------------------------------------------------------------------------ MIMO metrics

def test_metrics_per_output_and_input_and_their_aggregates(tmp_path):
    p = write(tmp_path, problem_text("quadruple_tank_ogpc"))
    built = build(load_problem(p))
    res = run_problem(built)
    m = run_metrics(res, problem_bounds(built.problem, res))
    y1, y2 = m["outputs"]["y1"], m["outputs"]["y2"]
    assert y2["offset"] == pytest.approx(0.0998, abs=1e-3)       # y2 held at its soft limit, 0.1 V short
    assert abs(y1["offset"]) < 1e-3
    assert m["metrics"]["iae"] == pytest.approx(y1["iae"] + y2["iae"])
    assert m["metrics"]["abs_offset"] == y2["abs_offset"] and m["metrics"]["offset"] == y2["offset"]
    assert m["metrics"]["overshoot_pct"] == max(y1["overshoot_pct"], y2["overshoot_pct"])
    assert y1["settling_time"] == pytest.approx(15.0)          # within 2 % 15 s after the step
    assert np.isnan(y2["settling_time"]) and np.isnan(m["metrics"]["settling_time"])
    v1, v2 = m["inputs"]["v1"], m["inputs"]["v2"]
    assert v1["u_max"] == pytest.approx(4.0) and v2["u_max"] < 4.0
    assert m["metrics"]["u_range"] == max(v1["u_range"], v2["u_range"])
    assert m["activity"]["sum_abs_du"] == pytest.approx(v1["sum_abs_du"] + v2["sum_abs_du"])
    assert y2["y_outside_pct"] > 0 and y1["y_outside_pct"] == 0


def cli(*args):
    return run_mpcgen(*args)


def test_simulate_text_json_and_csv_of_a_mimo_run_in_minutes(tmp_path):
    r = cli("simulate", "problems/quadruple_tank_ogpc.toml", "--steps", "150")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "output y1 [V]: step metrics on 20 .. 600 s, from the set-point change of y1" in out
    assert "to the input disturbance on v1" in out and "output y2 [V]" in out
    assert "input v1 [V]:" in out and "input v2 [V]:" in out and "aggregate (for ranking):" in out
    assert "offset           0.100001" in out.split("output y2")[1]       # y2 held on its 0.5 V soft limit
    r = cli("simulate", "problems/cstr_ogpc.toml", "--steps", "60", "--json", "--csv", str(tmp_path / "c.csv"))
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
    assert j["time_unit"] == "min" and j["units"]["y"] == ["K"] and j["metric_units"]["settling_time"] == "min"
    assert j["outputs"]["T"]["segment"]["t_start"] == 0.5 and j["inputs"]["Tc"]["u_min"] > 290
    assert j["bounds"]["u"][0] == [pytest.approx(j["operating_point"]["u"][0] - 8), pytest.approx(
        j["operating_point"]["u"][0] + 8)]
    head = (tmp_path / "c.csv").read_text().splitlines()[0]
    assert head == "t [min],y_T [K],r_T [K],u_Tc [K],x_CA [mol/L],x_T [K]"
    r = cli("simulate", "problems/cstr_ogpc.toml", "--steps", "60")
    assert "60 samples of 0.05 min" in r.stdout and "settling_time" in r.stdout and " min\n" in r.stdout


def test_simulate_plot_draws_the_bounds_in_the_frame_of_the_signals(tmp_path, monkeypatch):
    """C.1: ``mpcgen simulate FILE --plot`` passes the problem's bounds, absolute like the signals."""
    import mpcgen.app.plots as plots
    from mpcgen.cli import cli as group

    seen = {}
    real = plots.plot_run

    def spy(res, title="", path=None, bounds=None):
        seen["bounds"], seen["res"] = bounds, res
        return real(res, title=title, path=path, bounds=bounds)

    monkeypatch.setattr(plots, "plot_run", spy)
    png = tmp_path / "run.png"
    r = CliRunner().invoke(group, ["simulate", str(PROBLEMS / "cstr_ogpc.toml"), "--steps", "40", "--plot", str(png)])
    assert r.exit_code == 0, r.output
    u_op = seen["res"].op["u"][0]
    assert seen["bounds"]["u"] == [[pytest.approx(u_op - 8), pytest.approx(u_op + 8)]]
    assert seen["bounds"]["y"] == [[None, pytest.approx(355.5)]]
    assert png.read_bytes()[:4] == b"\x89PNG"
    fig = real(seen["res"], bounds=seen["bounds"])
    ax_y, ax_u = fig.axes
    levels = {round(line.get_ydata()[0], 6) for line in ax_u.get_lines() if line.get_linestyle() == ":"
              and len(set(line.get_ydata())) == 1}
    assert levels == {round(u_op - 8, 6), round(u_op + 8, 6)}
    assert ax_u.get_ylabel() == "Tc [K]" and ax_y.get_ylabel() == "T [K]" and ax_u.get_xlabel() == "time [min]"
    lo, hi = ax_u.get_ylim()
    assert lo < u_op - 8 and hi > u_op + 8 and lo > 250                     # bounds on the signal's own axis


def test_simulate_warns_when_the_qp_fails(tmp_path):
    """A QP that is not solved is said on stderr (OSQP stops at its iteration limit on the quadruple tank)."""
    pytest.importorskip("osqp")
    p = write(tmp_path, problem_text("quadruple_tank_ogpc", **{'backend = "mpcgen"': 'backend = "osqp"'}))
    res = run_problem(build(load_problem(p)), steps=6)
    r = cli("simulate", str(p), "--steps", "6")
    assert r.returncode == 0
    if res.qp_failures:
        assert "the QP was not solved at" in r.stderr and res.qp_failures[0]["status"] in r.stderr
    else:
        assert "not solved" not in r.stderr
