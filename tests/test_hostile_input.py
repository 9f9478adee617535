"""Hostile and careless input (issue 16): one line naming the file and key, exit 2, nothing written.

Each test reproduces one finding of the audit: booleans taken as numbers,
pydantic's internals in key paths, non-UTF-8 files, names that are paths or
inject C, model files that exit, discretisation overflow.
"""

import subprocess
import sys

import pytest

from conftest import MODELS, ROOT

import mpcgen
from mpcgen.app.problem import build, load_problem
from mpcgen.errors import ModelError, MpcgenError, ProblemError, StudyError

TANK = (ROOT / "problems" / "tank_ogpc.toml").read_text().replace("../models", str(MODELS))


def problem_file(tmp_path, old=None, new=None, name="p.toml"):
    text = TANK
    if old is not None:      # a key at the start of a line before any mention of it in a comment
        if f"\n{old}" in text:
            old, new = f"\n{old}", f"\n{new}"
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / name
    path.write_text(text)
    return path


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mpcgen", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd)


def one_line_error(res):
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mpcgen: error: "), res.stderr
    assert "Traceback" not in res.stderr
    return lines[0]


@pytest.mark.parametrize("old,new,key", [
    ("N = 30", "N = true", "controller.N"),
    ("lam = 0.1", "lam = false", "controller.lam"),
    ("xi = 0.5", "xi = [true]", "controller.xi"),
    ("steps = 300", "steps = true", "simulation.steps"),
    ("value = 1.0, at = 5", "value = true, at = 5", "simulation.setpoint.value"),
    ("Ts = 2.0", "Ts = true", "discretization.Ts"),
])
def test_a_boolean_is_not_a_number(tmp_path, old, new, key):
    path = problem_file(tmp_path, old, new)
    with pytest.raises(ProblemError) as err:
        load_problem(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: {key}: expected a number, got "), msg
    assert "(a boolean)" in msg


def test_booleans_where_the_schema_asks_for_one_still_load(tmp_path):
    path = problem_file(tmp_path, "[discretization]", "[operating_point]\nexact = true\n\n[discretization]")
    assert load_problem(path).operating_point.exact is True


@pytest.mark.parametrize("old,new,expected", [
    ("lam = 0.1", "lam = 'x'", "controller.lam: Input should be a valid number"),
    ("lam = 0.1", "lam = [0.1, 'a']", "controller.lam"),
    ("lam = 0.1", "lamb = 0.1", "controller.lamb: unknown key"),
    ("lam = 0.1", "", "controller.lam: required key is missing"),
    ("value = 1.0, at = 5", "value = 1.0, att = 5", "simulation.setpoint.att: unknown key"),
])
def test_key_paths_are_the_files_own(tmp_path, old, new, expected):
    path = problem_file(tmp_path, old, new)
    with pytest.raises(ProblemError) as err:
        load_problem(path)
    msg = str(err.value)
    assert f"{path}: {expected}" in msg
    for internal in ("constrained-float", "list[", "function-after", "ogpc."):
        assert internal not in msg, msg


def test_a_file_that_is_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(TANK.replace("optimal GPC", "optimal GPC \xe9").encode("latin-1"))
    line = one_line_error(cli("check", path))
    assert f"{path}: not a UTF-8 text file" in line


def test_a_study_file_that_is_not_utf8(tmp_path):
    path = tmp_path / "study.toml"
    path.write_bytes(b'name = "s\xff"\nbase = "x.toml"\n[sweep]\nfields = {}\n')
    line = one_line_error(cli("study", path))
    assert "not a UTF-8 text file" in line


def test_an_overflowing_sampling_time_names_the_section(tmp_path):
    path = problem_file(tmp_path, "Ts = 2.0", "Ts = 1e300")
    line = one_line_error(cli("check", path))
    assert f"{path}: discretization: Ts = 1e+300" in line


@pytest.mark.parametrize("name", ["t */ extern int injected; /* x", "../../escaped", "/tmp/escaped", "a\nb",
                                  "int", "x" * 65])
def test_a_problem_name_is_a_name_never_a_path_or_code(tmp_path, name):
    path = problem_file(tmp_path, 'name = "tank_ogpc"', f"name = {name!r}".replace("'", '"').replace("\n", "\\n"))
    res = cli("generate", path, "--prefix", "okp", cwd=tmp_path)
    line = one_line_error(res)
    assert f"{path}: name: not a name" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml"]


@pytest.mark.parametrize("text", ["*/ int x; /*", "line one\n#define A 1", "tab\there"])
def test_a_description_is_one_line_without_comment_markers(tmp_path, text):
    toml_text = text.replace("\n", "\\n").replace("\t", "\\t")
    path = problem_file(tmp_path, 'description = "', f'description = "{toml_text} ')
    with pytest.raises(ProblemError, match=r"p\.toml: description: "):
        load_problem(path)


def test_a_study_name_is_a_name(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(f'name = "/tmp/x"\nbase = "{ROOT / "problems" / "tank_ogpc.toml"}"\n'
                    '[sweep]\nfields = {"controller.lam" = [0.1, 1.0]}\n')
    from mpcgen.app.study import load_study

    with pytest.raises(StudyError, match=r"s\.toml: name: not a name"):
        load_study(path)


def test_a_unit_that_would_close_a_c_comment_is_refused():
    b = mpcgen.ModelBuilder("m")
    with pytest.raises(ModelError, match=r"model m: x: unit '\*/ bad': contains '\*/'"):
        b.state("x", unit="*/ bad")


@pytest.mark.parametrize("command", ["check", "linearize", "generate"])
@pytest.mark.parametrize("body", ["import sys\nsys.exit(0)\n",
                                  "import sys\n\ndef make_model():\n    sys.exit(0)\n"])
def test_a_model_file_that_exits(tmp_path, command, body):
    model = tmp_path / "exits.py"
    model.write_text(body)
    target = model
    if command == "generate":
        target = problem_file(tmp_path, f'path = "{MODELS / "two_tank.py"}"', f'path = "{model}"')
    res = cli(command, target, cwd=tmp_path)
    line = one_line_error(res)
    assert "sys.exit(0)" in line and str(model) in line
    assert not (tmp_path / "generated").exists()


def test_every_error_is_an_mpcgen_error():
    assert issubclass(ProblemError, MpcgenError) and issubclass(StudyError, MpcgenError)


@pytest.mark.parametrize("N,limits,fragment", [
    (5000, "", "the prediction horizon of 5,000 samples is beyond the limit of 1,000 samples"),
    (1_000_000_000, "", "raise [limits] horizon"),
    (5000, "[limits]\nhorizon = 6000\n", "5,000 decision variables is beyond the limit of 1,000"),
    (5000, "[limits]\nhorizon = 6000\nvariables = 6000\n", "[limits] memory_mb"),
])
def test_a_huge_horizon_is_refused_before_the_design(tmp_path, N, limits, fragment):
    path = problem_file(tmp_path, "N = 30", f"N = {N}")
    path.write_text(path.read_text() + "\n" + limits)
    from mpcgen.app.problem import build

    with pytest.raises(ProblemError) as err:
        build(load_problem(path))
    assert str(err.value).startswith(f"{path}: controller.N = {N}: ")
    assert fragment in str(err.value)


def test_the_size_estimate_counts_the_dense_matrices():
    from mpcgen.app.limits import estimate_size
    from mpcgen.app.problem import MPCController

    c = MPCController(type="mpc", N=50, R=1.0, Nu=10)
    est = estimate_size(c, nx=4, nu=2, ny=2)
    assert (est.horizon, est.variables, est.rows) == (50, 20, 0)
    reals = 50 * 2 * (20 + 4) + 20 * 20 + (20 + 0) * est.parameters
    assert est.memory_mb == pytest.approx(24 * reals / 1e6)


def test_a_limit_raised_in_the_file_lets_a_long_run_through(tmp_path):
    path = problem_file(tmp_path, "steps = 300", "steps = 2000000")
    from mpcgen.app.problem import build

    with pytest.raises(ProblemError, match=r"simulation.steps = 2000000: beyond the limit of 1000000"):
        build(load_problem(path))
    path.write_text(path.read_text() + "\n[limits]\nsteps = 2000000\n")
    assert build(load_problem(path)).problem.limits.steps == 2_000_000


def test_a_soft_weight_beyond_the_exact_range_is_refused(tmp_path):
    qt = (ROOT / "problems" / "quadruple_tank_ogpc.toml").read_text().replace("../models", str(MODELS))
    path = tmp_path / "qt.toml"
    path.write_text(qt.replace("y_max = [1.2, 0.5]", "y_max = [1.2, 0.5]\nsoft_weight = 1e8"))
    with pytest.raises(ProblemError, match=r"qt\.toml: constraints\.soft_weight: soft_weight = 1e\+08 is beyond 1e\+06"):
        load_problem(path)
    from mpcgen.errors import QPDefinitionError
    from mpcgen.qp.rows import Constraints

    with pytest.raises(QPDefinitionError, match="beyond 1e"):
        Constraints(y_max=1.0, soft_weight=1e7).normalised(1, 1)


def test_the_largest_soft_weight_keeps_the_c_equal_to_the_reference(tmp_path):
    from conftest import require_tool

    require_tool("gcc")
    qt = (ROOT / "problems" / "quadruple_tank_ogpc.toml").read_text().replace("../models", str(MODELS))
    path = tmp_path / "qt.toml"
    path.write_text(qt.replace("y_max = [1.2, 0.5]", "y_max = [1.2, 0.5]\nsoft_weight = 1e6"))
    res = cli("generate", path, "-o", tmp_path / "out")
    assert res.returncode == 0, res.stderr
    res = cli("verify", tmp_path / "out", "--problem", path, "--samples", "300")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "QP iteration counts differ in 0 samples: passed" in res.stdout
    assert res.stdout.splitlines()[-1].endswith(": ok")


STUDY = ROOT / "problems" / "studies" / "tank_constrained.toml"


def test_absurd_worker_counts_are_refused_and_others_capped():
    from mpcgen.app.study.runner import local_workers

    assert local_workers(None, n_runs=3, cpus=8) == 3
    assert local_workers(None, n_runs=50, cpus=8) == 8
    assert local_workers(30, n_runs=50, cpus=8) == 8
    with pytest.raises(StudyError, match=r"--workers 100000: more than four processes per CPU \(8 CPUs"):
        local_workers(100000, n_runs=50, cpus=8)
    line = one_line_error(cli("study", STUDY, "--workers", "100000", "--out", "unused"))
    assert "--workers 100000" in line


def test_an_unreachable_scheduler_is_one_line_within_the_timeout(tmp_path):
    import time

    pytest.importorskip("distributed")
    t0 = time.monotonic()
    line = one_line_error(cli("study", STUDY, "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1",
                              "--out", tmp_path / "s"))
    assert "--scheduler tcp://127.0.0.1:1: no scheduler answered within 1 s" in line
    assert time.monotonic() - t0 < 25
    line = one_line_error(cli("study", STUDY, "--scheduler", "garbage", "--out", tmp_path / "s"))
    assert "--scheduler garbage: not a scheduler address" in line
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("fields,fragment", [
    ('{"controller.lam" = []}', "sweep.fields: controller.lam: an empty list"),
    ("{}", "sweep.fields: no field to sweep"),
])
def test_an_empty_sweep_is_refused_and_writes_nothing(tmp_path, fields, fragment):
    path = tmp_path / "s.toml"
    path.write_text(f'name = "s"\nbase = "{ROOT / "problems" / "tank_ogpc.toml"}"\n[sweep]\nfields = {fields}\n')
    for command in (("check", path), ("study", path, "--out", tmp_path / "out")):
        line = one_line_error(cli(*command))
        assert fragment in line
    assert not (tmp_path / "out").exists()


def test_a_study_folder_keeps_the_users_files_and_refuses_a_foreign_one(tmp_path):
    from mpcgen.app.study import load_study, write_study_outputs
    from mpcgen.errors import FolderError

    study, *_ = load_study(STUDY)
    runs = [{"index": 0}]               # never written: the foreign folder is refused first
    foreign = tmp_path / "theirs"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("years of work")
    with pytest.raises(FolderError, match="was not made by mpcgen"):
        write_study_outputs(study, runs, foreign)
    assert (foreign / "thesis.tex").read_text() == "years of work"


def test_a_negative_seed_is_one_line(tmp_path):
    path = problem_file(tmp_path, "steps = 300", "steps = 300\nseed = -1")
    for cmd in ("check", "simulate"):
        line = one_line_error(cli(cmd, path))
        assert "simulation.seed: Input should be greater than or equal to 0; got -1" in line


@pytest.mark.parametrize("extra,expected", [
    ("x0 = { nosuch = 1.0 }", "simulation.x0.nosuch: not a state; expected one of x1, x2"),
    ("disturbance = { w = { type = 'step', value = 1.0 } }",
     "simulation.disturbance.w: not a disturbance of the plant"),
    ("setpoint = { y9 = { type = 'step', value = 1.0 } }", "simulation.setpoint.y9: not an output of the plant"),
])
def test_check_validates_the_scenario_as_simulate_does(tmp_path, extra, expected):
    text = TANK.replace('setpoint = { type = "step", value = 1.0, at = 5 }\n', "")
    path = tmp_path / "p.toml"
    path.write_text(text.replace("steps = 300", f"steps = 300\n{extra}"))
    for cmd in ("check", "simulate"):
        line = one_line_error(cli(cmd, path))
        assert expected in line, line


def _copied_folder(tmp_path):
    import shutil

    dst = tmp_path / "vf"
    shutil.copytree(ROOT / "generated" / "tank_ogpc", dst)
    return dst


@pytest.mark.parametrize("damage,expected", [
    ("corrupt", "tank_ogpc.json: not valid JSON"),
    ("extra", "more than one controller description: extra.json, tank_ogpc.json"),
    ("missing_source", "the compiled library has no function tank_ogpc_"),
    ("moved", "problem_file 'problems/tank_ogpc.toml' is found neither here nor beside the folder"),
])
def test_verify_on_a_damaged_folder_is_one_line(tmp_path, damage, expected):
    folder = _copied_folder(tmp_path)
    args = ["verify", folder, "--samples", "5"]
    if damage == "corrupt":
        (folder / "tank_ogpc.json").write_text("{bad")
    elif damage == "extra":
        (folder / "extra.json").write_text('{"generator": "mpcgen", "prefix": "x"}')
    elif damage == "missing_source":
        (folder / "src" / "tank_ogpc.c").unlink()
        args += ["--problem", ROOT / "problems" / "tank_ogpc.toml"]
    line = one_line_error(cli(*args, cwd=tmp_path))
    assert expected in line, line


def test_verify_finds_the_recorded_problem_from_another_folder(tmp_path):
    res = cli("verify", ROOT / "generated" / "tank_ogpc", "--samples", "5", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().endswith(": ok")


@pytest.mark.parametrize("controller", ['type = "pd"\ngains = { x1 = 1.0, x2 = 0.5 }',
                                        'type = "lqr"\nQ = [1.0, 1.0]\nR = 1.0'])
def test_constraints_a_controller_would_ignore_are_refused(tmp_path, controller):
    text = TANK.split("[controller]")[0] + f"[controller]\n{controller}\n\n[constraints]\nu_max = 0.8\n"
    path = tmp_path / "p.toml"
    path.write_text(text)
    with pytest.raises(ProblemError) as err:
        build(load_problem(path))
    assert "constraints: the " in str(err.value) and "would ignore them" in str(err.value)


@pytest.mark.parametrize("folder", ["elsewhere", "problems"])
def test_verify_finds_a_problem_outside_the_repository(tmp_path, folder):
    """generate then verify, for a problem file outside the repository's problems/ (in a folder of any name,
    also one named problems), generated anywhere and verified from an unrelated folder, then with the
    problem and the generated folder moved together."""
    import json
    import shutil

    src = tmp_path / "a" / folder
    src.mkdir(parents=True)
    path = src / "p.toml"
    path.write_text((ROOT / "problems" / "first_order_gpc.toml").read_text().replace("../models", str(MODELS)))
    out = tmp_path / "b" / "c" / "out"
    res = cli("generate", path, "-o", out, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    meta = json.loads((out / "first_order_gpc.json").read_text())
    assert meta["problem_file"] == ("problems/p.toml" if folder == "problems" else "p.toml")
    assert meta["problem_location"] == {"relative": "../../../a/" + folder + "/p.toml", "absolute": path.as_posix()}
    elsewhere = tmp_path / "d"
    elsewhere.mkdir()
    res = cli("verify", out, "--samples", "5", cwd=elsewhere)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[-1].endswith(": ok")
    moved = tmp_path / "moved"
    shutil.move(tmp_path / "a", moved / "a")
    shutil.move(tmp_path / "b", moved / "b")
    res = cli("verify", moved / "b" / "c" / "out", "--samples", "5", cwd=elsewhere)
    assert res.returncode == 0, res.stderr


def test_a_shipped_problem_records_no_location(tmp_path):
    """The repository's own problems keep NAME.json independent of the output folder (the committed folders)."""
    import json

    out = mpcgen.generate_problem(ROOT / "problems" / "first_order_gpc.toml", out=tmp_path / "x")
    meta = json.loads((out / "first_order_gpc.json").read_text())
    assert meta["problem_file"] == "problems/first_order_gpc.toml" and "problem_location" not in meta
