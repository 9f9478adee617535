"""Issue 22, "verify that can fail and cannot fail wrongly": verify drives the C and the Python reference in
closed loop on the design plant, names the samples that disagree, and refuses a float tolerance that would
pass anything.

The two plants are y = (z - 1.5) / ((z - p1) (z - p)) u with p1 = 1, p = 0.9 (integrating) and p1 = 1.2,
p = 0.5 (open-loop unstable), each under an offset-free MPC (Kalman filter with an input disturbance): the
non-minimum-phase zero makes the controller's own dynamics unstable (a pole of 2.49 and 2.52), so random
measurements fed open loop, as verify used to, drive both implementations to overflow (relative errors 95
and 653, statuses differing) while the closed loop is stable.
"""

import json
import shutil

import numpy as np
import pytest

from clirun import run_mpcgen
from conftest import ROOT

MODEL = '''"""y = (z - z0) / ((z - p1) (z - p)) u in controllable canonical form."""
from mpcgen import ModelBuilder


def make_model():
    m = ModelBuilder("plant", time="discrete", Ts=1.0)
    x1 = m.state("x1", doc="first state")
    x2 = m.state("x2", doc="delayed first state")
    u = m.input("u", doc="input")
    m.dynamics(x1=({p1} + {p}) * x1 - {p1} * {p} * x2 + u, x2=x1)
    m.output("y", x1 - ({z0}) * x2)
    m.operating_point(fixed={{"u": 0.0, "x2": 0.0}}, solve={{"x1": 0.0}})
    return m.build()
'''

PROBLEM = '''name = "{name}"
[model]
path = "plant.py"
[controller]
type = "mpc"
N = 15
Qy = 1.0
R = {R}
observer = "kalman"
disturbance = "input"
{extra}'''

PLANTS = {"integrating": (1.0, 0.9), "unstable": (1.2, 0.5)}


def _problem(tmp_path, name, p1, R=0.1, extra="", z0=1.5, p=0.9):
    (tmp_path / "plant.py").write_text(MODEL.format(p1=p1, p=p, z0=z0))
    path = tmp_path / f"{name}.toml"
    path.write_text(PROBLEM.format(name=name, R=R, extra=extra))
    return path


def _generate(path, out, *options):
    r = run_mpcgen("-q", "generate", path, "-o", out, *options)
    assert r.returncode == 0, r.stdout + r.stderr
    return out


def _open_loop_error(folder, path, samples=1000):
    """What verify used to run: the same random measurements and set points into both, open loop."""
    import mpcgen
    from mpcgen.compiled import CController

    c = CController(folder)
    ref = mpcgen.build(mpcgen.load_problem(path)).controller.reference_copy()
    rng = np.random.default_rng(0)
    U_c, U_py = [], []
    with np.errstate(all="ignore"):
        for _ in range(samples):
            meas, r = rng.standard_normal(c.nmeas), rng.standard_normal(c.nr)
            U_py.append(np.asarray(ref.step(meas, r.reshape(c.N + 1, c.ny)), dtype=float))
            U_c.append(c.step(meas, r))
        U_py, U_c = np.array(U_py), np.array(U_c)
        finite = np.isfinite(U_py)
        scale = max(1.0, float(np.max(np.abs(U_py[finite]))) if finite.any() else 1.0)
        err = np.abs(U_c - U_py) / scale
    return float(np.max(np.where(np.isnan(err), np.inf, err)))


@pytest.fixture(scope="module")
def plants(tmp_path_factory):
    out = {}
    for kind, (p1, p) in PLANTS.items():
        tmp = tmp_path_factory.mktemp(kind)
        path = _problem(tmp, kind, p1, p=p)
        out[kind] = path, _generate(path, tmp / "gen")
    return out


@pytest.mark.parametrize("kind", sorted(PLANTS))
def test_a_correct_c_of_an_unstable_controller_passes_in_closed_loop(plants, kind):
    """Open loop the correct C and its reference part (the controller's own pole outside the unit circle);
    in closed loop on the design plant they agree to 1e-12 and verify exits 0."""
    path, folder = plants[kind]
    assert not _open_loop_error(folder, path) <= 1.0            # the old drive fails a correct C
    r = run_mpcgen("verify", folder, "--problem", path, "--json")
    out = json.loads(r.stdout)
    # the random samples and every fault path pass, the glitch path in closed loop too (it used to drive
    # these controllers open loop, where they diverge)
    assert out["failed_checks"] == [], r.stdout
    glitch = next(p for p in out["fault_paths"] if p["name"] == "glitch")
    assert glitch["ok"] and glitch["hits"] == 4 and glitch["max_rel_error"] < 1e-13, glitch
    # the zero's undershoot takes the plant beyond ten times the set points' range now and then: both reset
    assert out["ok"] and out["max_rel_error"] < 1e-13 and out["resets"] < 50
    assert out["iteration_mismatch_samples"] == [] and out["status_mismatch_samples"] == []
    r = run_mpcgen("verify", folder, "--problem", path, "--samples", "200")
    assert r.stdout.splitlines()[0].startswith("random samples: 200 in closed loop on the design plant")


@pytest.mark.parametrize("kind", sorted(PLANTS))
def test_a_wrong_gain_still_fails_in_closed_loop(plants, kind, tmp_path):
    """One Kalman gain edited in NAME_data.c of a copy: the closed loop differs and verify exits 1."""
    path, folder = plants[kind]
    bad = tmp_path / "gen"
    shutil.copytree(folder, bad)
    data = bad / "src" / f"{kind}_data.c"
    text = data.read_text()
    marker = f"const {kind}_real {kind}_kf_L[3] = {{\n    "
    i = text.index(marker) + len(marker)
    data.write_text(text[:i] + "0.01 + " + text[i:])
    r = run_mpcgen("verify", bad, "--problem", path, "--samples", "300")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "MISMATCH" in r.stdout.splitlines()[0]
    assert r.stdout.splitlines()[-1].startswith(f"verify {bad}: FAILED (") and "random samples" in r.stdout


@pytest.mark.parametrize("kind", sorted(PLANTS))
def test_a_c_that_resets_at_a_glitch_fails_the_glitch_path(plants, kind, tmp_path):
    """A copy whose NAME_step resets the controller on a rejected measurement (the old overflow handling)
    instead of keeping its state: the random samples pass, the closed-loop glitch path fails, exit 1."""
    path, folder = plants[kind]
    bad = tmp_path / "gen"
    shutil.copytree(folder, bad)
    src = bad / "src" / f"{kind}.c"
    text = src.read_text()
    marker = f"        {kind}_safe_output(ws, u);\n        ws->qp_iter = 0;"
    assert text.count(marker) == 1
    src.write_text(text.replace(marker, f"        {kind}_reset(ws, 0);\n" + marker))
    r = run_mpcgen("verify", bad, "--problem", path, "--samples", "300", "--json")
    assert r.returncode == 1, r.stdout + r.stderr
    out = json.loads(r.stdout)
    assert out["failed_checks"] == ["fault path glitch"], out["failed_checks"]


def test_the_differing_samples_are_named(monkeypatch):
    """Iteration counts or statuses that differ are named by sample (the first five), in text and JSON."""
    import mpcgen.reference as reference

    def differing(c, controller, samples=1000, seed=0, tol=None, sysd=None):
        return reference.Comparison(samples, 0.0, 0, 0, (3, 3), 7, 1e-12, False, 2,
                                    iteration_mismatch_samples=[3, 5, 8, 13, 21], status_mismatch_samples=[8, 13],
                                    status_mismatch_values=[(2, 0), (0, 3)])

    monkeypatch.setattr(reference, "compare", differing)
    r = run_mpcgen("verify", "generated/tank_ogpc_constrained", "--samples", "30")
    assert r.returncode == 1
    first = r.stdout.splitlines()[0]
    assert "QP iteration counts differ in 7 samples (samples 3, 5, 8, 13, 21, ...)" in first, first
    assert "statuses differ in 2 samples (8: C 2, Python 0, 13: C 0, Python 3)" in first, first
    r = run_mpcgen("verify", "generated/tank_ogpc_constrained", "--samples", "30", "--json")
    out = json.loads(r.stdout)
    assert out["iteration_mismatch_samples"] == [3, 5, 8, 13, 21] and out["status_mismatch_samples"] == [8, 13]


def test_a_float_tolerance_beyond_1e_2_fails_with_one_line(tmp_path):
    """A double integrator with a tiny input weight: cond(H) 3e6, 10 eps cond(H) = 3.8 in float, a tolerance
    that would pass any C.  verify refuses it in one line and exits 1; the double build passes."""
    (tmp_path / "di.py").write_text('''from mpcgen import ModelBuilder


def make_model():
    m = ModelBuilder("di", time="discrete", Ts=1.0)
    x = m.state("x", doc="position")
    v = m.state("v", doc="velocity")
    u = m.input("u", doc="force")
    m.dynamics(x=x + v + 0.5 * u, v=v + u)
    m.output("y", x)
    m.operating_point(fixed={"u": 0.0, "x": 0.0}, solve={"v": 0.0})
    return m.build()
''')
    path = tmp_path / "di.toml"
    path.write_text(PROBLEM.format(name="di", R=0.001, extra="").replace("plant.py", "di.py"))
    folder = _generate(path, tmp_path / "f", "--precision", "float")
    r = run_mpcgen("verify", folder, "--problem", path, "--samples", "50")
    assert r.returncode == 1, r.stdout + r.stderr
    line, = r.stdout.splitlines()
    assert line.startswith(f"verify {folder}: FAILED (too ill-conditioned for float: cond(H) = ") and \
        "> 0.01" in line and "--precision double" in line, line
    r = run_mpcgen("verify", folder, "--problem", path, "--samples", "50", "--json")
    assert r.returncode == 1 and json.loads(r.stdout)["failed_checks"] == ["tolerance"]
    double = _generate(path, tmp_path / "d")
    r = run_mpcgen("verify", double, "--problem", path, "--samples", "100", "--json")
    assert json.loads(r.stdout)["ok"], r.stdout      # the random samples (its overflow path is issue 22's own)


def test_the_soft_bound_warning_only_with_soft_output_bounds(tmp_path):
    """A float build with hard output bounds gets no "soft output bounds in float" warning; soft ones do."""
    hard = _generate(ROOT / "problems" / "maglev_mpc_offset_free.toml", tmp_path / "hard", "--precision", "float")
    assert not any("soft output bounds" in w for w in json.loads((hard / "maglev_mpc_offset_free.json")
                                                                  .read_text())["warnings"])
    assert "soft output bounds" not in (hard / "README.md").read_text()
    soft = _generate(ROOT / "problems" / "quadruple_tank_ogpc.toml", tmp_path / "soft", "--precision", "float")
    assert any("soft output bounds" in w for w in json.loads((soft / "quadruple_tank_ogpc.json")
                                                              .read_text())["warnings"])
