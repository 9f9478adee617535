"""Problem files: the schema's errors, every shipped problem, and the gains/simulate commands."""

import json
import textwrap

import numpy as np
import pytest
from scipy.signal import welch

import mpcgen
from conftest import ROOT
from clirun import run_mpcgen
from mpcgen.app.problem import ProblemError, build, load_problem
from mpcgen.app.scenario import run_problem

PROBLEMS = sorted((ROOT / "problems").glob("*.toml"))

GOOD = """
[model]
path = "{model}"
[discretization]
Ts = 2.0
[controller]
type = "ogpc"
N = 30
lam = 0.1
[simulation]
steps = 20
setpoint = {{ type = "step", value = 1.0 }}
"""


def write(tmp_path, text, name="p.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text).replace("{model}", str(ROOT / "models" / "two_tank.py")))
    return path


def test_shipped_problems_exist():
    names = {p.stem for p in PROBLEMS}
    assert {"tank_ogpc", "tank_clarke", "maglev_pd_step", "maglev_pd_random"} <= names


@pytest.mark.parametrize("path", PROBLEMS, ids=lambda p: p.stem)
def test_every_shipped_problem_builds(path):
    problem = load_problem(path)
    p = problem.path
    built = build(problem, p)
    assert built.sysd.Ts > 0 and built.controller is not None
    assert problem.description


def test_good_file_runs(tmp_path):
    built = build(load_problem(write(tmp_path, GOOD.replace("{{", "{").replace("}}", "}"))))
    res = run_problem(built)
    assert res.y.shape == (20, 1) and res.r[-1, 0] == 1.0


BAD = [
    ("typo_key", GOOD.replace("lam = 0.1", "lamda = 0.1"), "controller.lamda: unknown key", "did you mean 'lam'?"),
    ("missing", GOOD.replace("N = 30\n", ""), "controller.N: required key is missing", None),
    ("wrong_type", GOOD.replace("N = 30", 'N = "thirty"'), "controller.N:", "got 'thirty'"),
    ("negative_Ts", GOOD.replace("Ts = 2.0", "Ts = -2.0"), "discretization.Ts:", "greater than 0"),
    ("bad_method", GOOD.replace("Ts = 2.0", 'Ts = 2.0\nmethod = "rk4"'), "discretization.method:", "'rk4'"),
    ("bad_controller", GOOD.replace('type = "ogpc"', 'type = "lqg"'), "controller:", "'lqg'"),
    ("xi_range", GOOD.replace("lam = 0.1", "lam = 0.1\nxi = 1.5"), "controller.xi:", "less than 1"),
    ("top_level", "colour = 1\n" + GOOD, "colour: unknown key", None),
    ("not_toml", "[model\npath=", "not valid TOML", None),
    ("nan", GOOD.replace("lam = 0.1", "lam = nan"), "controller.lam", "finite"),
    ("signal", GOOD.replace('type = "step", value = 1.0', 'type = "square"'), "simulation.setpoint",
     "needs 'period'"),
]


@pytest.mark.parametrize("case, text, fragment, extra", BAD, ids=[b[0] for b in BAD])
def test_schema_errors_name_file_and_key(tmp_path, case, text, fragment, extra):
    path = write(tmp_path, text.replace("{{", "{").replace("}}", "}"))
    with pytest.raises(ProblemError) as info:
        load_problem(path)
    msg = str(info.value)
    assert msg.startswith(str(path)) and fragment in msg
    if extra:
        assert extra in msg


def test_build_errors(tmp_path):
    text = GOOD.replace("{{", "{").replace("}}", "}")
    with pytest.raises(ProblemError, match="model file 'nope.py' not found"):
        build(load_problem(write(tmp_path, text.replace(str(ROOT / "models" / "two_tank.py"), "nope.py")
                                  .replace("{model}", "nope.py"))))
    pd = text.replace('type = "ogpc"\nN = 30\nlam = 0.1', 'type = "pd"\ngains = { x3 = 1.0 }')
    with pytest.raises(ProblemError, match="'x3' is not a state of two_tank"):
        build(load_problem(write(tmp_path, pd)))
    no_disc = text.replace("[discretization]\nTs = 2.0\n", "")
    with pytest.raises(ProblemError, match="discretization: required"):
        build(load_problem(write(tmp_path, no_disc)))
    with pytest.raises(mpcgen.ParameterError, match="unknown parameter 'zz'"):
        build(load_problem(write(tmp_path, text.replace('path = "{model}"', 'path = "{model}"\nparams = { zz = 1.0 }'))))


def _cli(*args):
    return run_mpcgen(*args)


def test_gains_json_ogpc():
    r = _cli("gains", "problems/tank_ogpc.toml", "--json")
    assert r.returncode == 0, r.stderr
    g = json.loads(r.stdout)
    assert g["controller"] == "ogpc" and len(g["Phi"][0]) == 30 and len(g["F"][0]) == 2
    assert g["dc_gain"] == [[pytest.approx(1.0, abs=1e-12)]] and g["Jtilde"] is not None
    assert all(np.hypot(*p) < 1 for p in g["poles"])


def test_gains_text_clarke_and_pd():
    r = _cli("gains", "problems/tank_clarke.toml")
    assert r.returncode == 0 and "R:" in r.stdout and "S:" in r.stdout
    r = _cli("gains", "problems/maglev_pd_step.toml", "--json")
    g = json.loads(r.stdout)
    assert g["K"] == [[6300.0, 260.0, 0.0]] and all(p[0] < 0 for p in g["continuous_poles"])


def test_simulate_json_and_files(tmp_path):
    png, csv = tmp_path / "run.png", tmp_path / "run.csv"
    r = _cli("simulate", "problems/tank_ogpc.toml", "--steps", "120", "--json", "--plot", str(png), "--csv", str(csv))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert set(out) >= {"t", "y", "u", "r", "x", "metrics", "outputs", "inputs", "units", "time_unit", "events"}
    assert len(out["t"]) == 120 and len(out["y"][0]) == 1 and "iae" in out["metrics"]
    assert out["outputs"]["y"]["iae"] == out["metrics"]["iae"] and out["time_unit"] == "s"
    assert png.read_bytes()[:4] == b"\x89PNG"
    lines = csv.read_text().splitlines()
    assert lines[0].startswith("t [s],y_y [V],r_y [V],u_u [V],x_x1 [V]") and len(lines) == 121


@pytest.mark.parametrize("args, fragment", [
    (["gains", "problems/none.toml"], "problem file not found"),
    (["simulate", "problems/tank_ogpc.toml", "--csv", "/nonexistent/dir/x.csv"], "does not exist"),
])
def test_cli_bad_input(args, fragment):
    r = _cli(*args)
    assert r.returncode == 2 and fragment in r.stderr and "Traceback" not in r.stderr


@pytest.fixture(scope="module")
def random_runs():
    prob = load_problem(ROOT / "problems" / "maglev_pd_random.toml")
    path = prob.path
    out = {}
    for use in ("No1", "No2"):
        p = prob.model_copy(update={"controller": prob.controller.model_copy(update={"use": use})})
        res = run_problem(build(p, path), steps=12500)
        out[use] = (res.x[2500:, 0], res.w[:, 0])
    return out


def test_maglev_random_excitation_table2(random_runs):
    """Seed 003 section 5.4: plate std below the frame's (6.01e-5 m), lower with Table 2 No.2.

    No.2 gives 1.50e-5 m against the paper's measured 1.54e-5 m (25 %); No.1 gives 39 %
    against the paper's 46 % (simulation) and 50 % (experiment).
    """
    s1 = random_runs["No1"][0].std() / 6.01e-5
    s2 = random_runs["No2"][0].std() / 6.01e-5
    assert s2 < s1 < 0.6
    assert random_runs["No2"][0].std() == pytest.approx(1.54e-5, rel=0.1)
    assert random_runs["No1"][1].std() == pytest.approx(6.01e-5, rel=1e-12)   # frame, Fig. 14


def test_maglev_random_resonance_frequencies(random_runs):
    """The plate spectrum peaks at the closed-loop resonance: 22 Hz (No.1), 31 Hz (No.2).

    The paper reports a peak near 15 Hz with No.1 and none with No.2; with its parameters No.2's
    pair is the less damped one (zeta 0.085 vs 0.129), so the model shows both peaks (README).
    """
    peaks = {}
    for use, (z, wf) in random_runs.items():
        f, Pz = welch(z, fs=5000, nperseg=4096)
        band = (f > 5) & (f < 50)
        peaks[use] = f[band][np.argmax(Pz[band])]
    assert peaks["No1"] == pytest.approx(22.1, abs=2.0)
    assert peaks["No2"] == pytest.approx(31.0, abs=2.0)


def test_qp_command_json():
    r = _cli("qp", "problems/tank_ogpc_constrained.toml", "--r", "1", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert len(out["H"]) == 30 and len(out["Ac"]) == 30 and len(out["p"]) == 35   # x, R, sigma, w
    assert out["status"] == "solved" and out["z"][0] == pytest.approx(0.8)
    assert out["unconstrained"][0] > 0.8           # the pump limit is active at the step


def test_qp_command_prints_h_f_and_the_constraint_rows():
    """The help promises H, F and the constraint rows: the text prints them, --json lists the rows at p."""
    r = _cli("qp", "problems/tank_ogpc_constrained.toml", "--r", "1")
    assert r.returncode == 0, r.stderr
    text = r.stdout
    assert "H (30 x 30) =" in text and "F (30 x 35) =" in text and "constraint rows at p (30)" in text
    rows = [ln for ln in text.splitlines() if ln.lstrip().split(" ", 1)[0].isdigit() and " <= " in ln]
    assert len(rows) == 30 and "active hi" in rows[0] and "0.8" in rows[0]
    out = json.loads(_cli("qp", "problems/tank_ogpc_constrained.toml", "--r", "1", "--json").stdout)
    assert len(out["rows"]) == 30 and out["rows"][0]["kind"] == "u" and out["rows"][0]["active"] == "hi"
    assert out["rows"][0]["hi"] == pytest.approx(0.8) and out["rows"][0]["value"] == pytest.approx(0.8)
    h = text[text.index("H (30 x 30) ="):text.index("F (30 x 35) =")]
    assert f"{out['H'][0][0]:.6g}" in h.splitlines()[2]


def test_qp_command_errors():
    r = _cli("qp", "problems/tank_ogpc.toml")
    assert r.returncode == 2 and "has no QP" in r.stderr
    r = _cli("qp", "problems/maglev_mpc.toml", "--x", "1,2")
    assert r.returncode == 2 and "--x has 2 values, expected 3" in r.stderr


@pytest.mark.parametrize("mode", ["qp", "clip", "clip_conditional", "clip_back_calculation"])
def test_limit_handling_modes_respect_the_pump_limit(mode):
    prob = load_problem(ROOT / "problems" / "tank_ogpc_constrained.toml")
    path = prob.path
    p = prob.model_copy(update={"controller": prob.controller.model_copy(update={"limit_handling": mode})})
    res = run_problem(build(p, path), steps=150)
    assert res.u.max() <= 0.8 + 1e-12 and res.u.min() >= -1e-12


def test_first_order_gpc_settles_at_s_alpha_after_the_cut():
    """Seed 001: with the feedback cut, y settles at s(alpha) w; s(0.3) = 1.326 (eq 16)."""
    built = build(load_problem(ROOT / "problems" / "first_order_gpc.toml"))
    res = run_problem(built)
    s = built.controller.s
    assert s == pytest.approx(1.326003, abs=1e-6)
    for start in (400, 600, 700, 800):          # before (s = 1 by feedback) and after the cut
        level = res.y[start + 95, 0] / res.r[start + 95, 0]
        assert level == pytest.approx(1.0 if start < 500 else s, abs=1e-4)


def test_first_order_stc_tracks_after_the_cut():
    """The self-tuning law with alpha = 1 tracks the square wave after the cut (s(1) = 1)."""
    built = build(load_problem(ROOT / "problems" / "first_order_stc.toml"))
    res = run_problem(built)
    # Settled level y / w over the second half of each post-cut half period.  Open loop, the
    # equation noise (std 0.1) gives y a std of 0.23 correlated over ~10 samples, so the mean over
    # these 250 samples has a std of about 0.065; alpha = 0.3 would sit at s = 1.326.
    idx = np.concatenate([np.arange(k + 50, k + 100) for k in range(500, 1000, 100)])
    level = np.mean(res.y[idx, 0] * np.sign(res.r[idx, 0]))
    assert level == pytest.approx(1.0, abs=0.2)
    theta = built.controller.theta
    assert theta[0] == pytest.approx(-0.9, abs=0.03) and theta[1] == pytest.approx(0.8, abs=0.08)


def test_gains_of_the_strongly_stable_gpc():
    r = _cli("gains", "problems/first_order_gpc.toml", "--json")
    g = json.loads(r.stdout)
    assert g["strong_stability_rate"] == pytest.approx(1.326003, abs=1e-6)
    assert g["youla_U"] == pytest.approx(-0.104302 * 0.3, abs=1e-6)


def test_lqr_problem_tracks_and_matches_dlqr():
    import control

    built = build(load_problem(ROOT / "problems" / "msd_lqr.toml"))
    K, _, _ = control.dlqr(built.sysd.A, built.sysd.B, np.diag([100.0, 1.0]), 0.1)
    assert np.allclose(built.controller.K, K)
    res = run_problem(built)
    assert res.y[-1, 0] == pytest.approx(1.0, abs=1e-6)       # the feed-forward gives no offset


def test_qp_command_prints_the_applied_input_not_the_moves():
    """With the 2-DOF integrator the decision variables are V; the applied input is V(t) + J~ sigma, clamped
    (the CSTR at sigma = 0.5: the printed first move is not the input the controller applies)."""
    from mpcgen.app.problem import build, load_problem

    args = ("qp", "problems/cstr_ogpc.toml", "--r", "5", "--x", "0,2", "--u-prev", "1", "--sigma", "0.5")
    out = json.loads(_cli(*args, "--json").stdout)
    c = build(load_problem(ROOT / "problems" / "cstr_ogpc.toml")).controller
    expected = c.qp.constraints.clip_input(out["z"][0] + c.g.Jtilde @ [0.5])
    assert out["u_applied"] == pytest.approx(expected, abs=1e-12)
    assert abs(out["u_applied"][0] - out["z"][0]) > 0.1
    text = _cli(*args).stdout
    assert f"Tc = {out['u_applied'][0]:.9g}" in text and "V(t+0)[Tc]" in text
    slack_lines = [ln for ln in text.splitlines() if ln.strip().startswith("slack[")]
    assert slack_lines and all("unconstrained" not in ln for ln in slack_lines)


def test_qp_at_an_absurd_scale_is_not_reported_solved():
    """|x| = 1e300 against a pump bound of 0.8: the method's tolerance is relative to |x|, the answer is not
    usable; the status says so and the applied input is the fallback inside the bounds."""
    out = json.loads(_cli("qp", "problems/tank_ogpc_constrained.toml", "--x", "1e300,1e300", "--r", "1e300",
                          "--json").stdout)
    assert out["status"] == "numeric"
    assert all(abs(u) <= 0.8 + 1e-12 for u in out["u_applied"])
