"""The hostile review of issue 23: false certificates, trusted JSON, reserved names, studies, limits.

Each test reproduces one finding: what was a wrong answer, an overrun or a traceback is now one
line naming the file and the field, exit code 2.
"""

import subprocess
import sys

import numpy as np
import pytest

from conftest import MODELS, ROOT

from mpcgen.app.problem import build, load_problem
from mpcgen.errors import MpcgenError, ProblemError

CERTIFIED = ROOT / "problems" / "maglev_mpc_certified.toml"


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mpcgen", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd)


def one_line_error(res):
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mpcgen: error: "), res.stderr
    return lines[0]


def certified_file(tmp_path, old=None, new=None, name="c.toml"):
    text = CERTIFIED.read_text().replace('path = "../models/', f'path = "{MODELS}/')
    if old is not None:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / name
    path.write_text(text)
    return path


# -------------------------------------------------------------------- 1. certificates of boxes beyond the range

@pytest.mark.parametrize("old,new,widest,method", [
    ("I_z = [-0.2, 0.2]", "I_z = [-1e153, 1e153]", "x[I_z] = [-1e+153, 1e+153]", "dual"),
    ("I_z = [-0.2, 0.2]", "I_z = [-1e153, 1e153]", "x[I_z] = [-1e+153, 1e+153]", "box"),
    ("I_z = [-0.2, 0.2]", "I_z = [-1e148, 1e148]", "x[I_z] = [-1e+148, 1e+148]", "dual"),   # a cut overflows
    ("v_a = [-0.02, 0.02]", "v_a = [-1e300, 1e300]", "x[v_a] = [-1e+300, 1e+300]", "dual"),
    ("v_a = [-0.02, 0.02]", "v_a = [-1e300, 1e300]", "x[v_a] = [-1e+300, 1e+300]", "box"),
])
def test_a_box_beyond_the_arithmetic_is_refused_not_certified(tmp_path, old, new, widest, method):
    from mpcgen.certify import CertifyError
    from mpcgen.certify.certificate import certify_controller

    path = certified_file(tmp_path, old, new)
    if method == "box":
        path.write_text(path.read_text().replace("\n[certify]\n", '\n[solver]\nmethod = "box"\nstart = "cold"\n'
                                                 '\n[certify]\n'))
    built = build(load_problem(path))
    with pytest.raises(CertifyError) as err:
        certify_controller(built.controller, built.problem.certify.ranges, where=f"{path}: certify")
    msg = str(err.value)
    assert msg.startswith(f"{path}: certify: the box is too wide to certify (its widest range {widest}): "), msg
    assert "\n" not in msg and msg.endswith("narrow the box")


def test_generate_refuses_a_box_it_cannot_bound(tmp_path):
    path = certified_file(tmp_path, "I_z = [-0.2, 0.2]", "I_z = [-1e153, 1e153]")
    path.write_text(path.read_text() + "samples = 0\n")
    line = one_line_error(cli("generate", path, "-o", tmp_path / "out"))
    assert "certify: the box is too wide to certify" in line
    assert not (tmp_path / "out").exists()


# -------------------------------------------------------------------- 2. verify takes the C's sizes, not the JSON's

def _tampered(tmp_path, name, edit):
    import json
    import shutil

    folder = tmp_path / name
    shutil.copytree(ROOT / "generated" / name, folder)
    path = folder / f"{name}.json"
    meta = json.loads(path.read_text())
    edit(meta)
    path.write_text(json.dumps(meta))
    return folder


@pytest.mark.parametrize("name,field,value,expected", [
    ("tank_ogpc", "nu", 0, "sizes.nu = 0 but the C has 1 (include/tank_ogpc.h: TANK_OGPC_NU)"),
    ("tank_ogpc", "nr", 1, "sizes.nr = 1 but the C has 31 (include/tank_ogpc.h: TANK_OGPC_NR)"),
    ("tank_ogpc", "nmeas", 40, "sizes.nmeas = 40 but the C has 1"),
    ("tank_ogpc", "precision", "float", "precision = 'float' but the C has 'double' (include/tank_ogpc_config.h)"),
    ("tank_ogpc_constrained", "nz", 3, "sizes.nz = 3 but the C has 30"),
    ("tank_ogpc_constrained", "np", None, "sizes.np = None but the C has 35"),
    ("tank_ogpc", "nz", 30, "sizes.nz = 30 but the C has None (include/tank_ogpc.h defines no TANK_OGPC_NZ)"),
])
def test_verify_takes_the_sizes_from_the_c_not_the_json(tmp_path, name, field, value, expected):
    def edit(meta):
        target = meta if field == "precision" else meta["sizes"]
        if value is None:
            del target[field]
        else:
            target[field] = value

    folder = _tampered(tmp_path, name, edit)
    line = one_line_error(cli("verify", folder, "--samples", "5", "--problem", ROOT / "problems" / f"{name}.toml"))
    assert f"{folder}: {name}.json: {expected}" in line, line


def test_a_cond_h_edited_in_the_json_does_not_loosen_verify(tmp_path):
    from mpcgen.compiled import CController
    from mpcgen.reference import compare, tolerance

    def edit(meta):
        meta["qp"]["cond_H"] = 1e30

    folder = _tampered(tmp_path, "tank_ogpc_constrained", edit)
    built = build(load_problem(ROOT / "problems" / "tank_ogpc_constrained.toml"))
    res = compare(CController(folder), built.controller, samples=3)
    assert res.tolerance == tolerance(float(np.linalg.cond(built.controller.qp.H)), "double") < 1e-6


# -------------------------------------------------------------------- 3. one name rule for check and generate

TANK_QP = (ROOT / "problems" / "tank_ogpc_constrained.toml").read_text().replace("../models", str(MODELS))


def named_problem(tmp_path, name, file="p.toml"):
    text = TANK_QP.replace('name = "tank_ogpc_constrained"', f'name = "{name}"' if name else "")
    path = tmp_path / file
    path.write_text(text)
    return path


def test_the_solver_files_carry_the_reserved_prefix():
    from mpcgen.names import RESERVED_PREFIX, prefix_problem

    fixed = sorted(p.name for p in (ROOT / "mpcgen" / "codegen" / "c").iterdir())
    assert fixed and all(f.startswith(RESERVED_PREFIX + "_") for f in fixed), fixed
    for stem in {f.rsplit(".", 1)[0] for f in fixed} | {"mpcgen", "mpcgen_qp_config"}:
        assert prefix_problem(stem).startswith("is reserved"), stem
    assert prefix_problem("mpcgenx") is None and prefix_problem("my_mpcgen_qp") is None


@pytest.mark.parametrize("prefix,fragment", [
    ("mpcgen_qp", "--prefix 'mpcgen_qp' is reserved"),
    ("mpcgen_box", "--prefix 'mpcgen_box' is reserved"),
    ("mpcgen", "--prefix 'mpcgen' is reserved"),
    ("Tank", "--prefix 'Tank' is not valid"),
])
def test_a_reserved_or_invalid_prefix_is_one_line_naming_the_option(tmp_path, prefix, fragment):
    path = named_problem(tmp_path, "tank")
    line = one_line_error(cli("generate", path, "--prefix", prefix, "-o", tmp_path / "out"))
    assert f"mpcgen: error: {fragment}" in line, line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name,fragment", [
    ("mpcgen_qp", "name: 'mpcgen_qp' is also the C prefix 'mpcgen_qp', which is reserved"),
    ("MPCGEN_box", "name: 'MPCGEN_box' is also the C prefix 'mpcgen_box', which is reserved"),
    ("Int", "name: 'Int' is also the C prefix 'int', which is a C or Python keyword"),
    ("a" * 40, "which is not valid: 40 characters, more than the 31 of a C prefix"),
])
def test_check_and_generate_apply_one_name_rule(tmp_path, name, fragment):
    path = named_problem(tmp_path, name)
    for args in (("check", path), ("generate", path, "-o", tmp_path / "out")):
        line = one_line_error(cli(*args))
        assert f"{path}: name: " in line and fragment in line, line
        assert "rename the problem or generate with --prefix" in line
    assert not (tmp_path / "out").exists()


def test_a_name_the_rule_refuses_generates_with_a_prefix(tmp_path):
    path = named_problem(tmp_path, "mpcgen_qp")
    res = cli("generate", path, "--prefix", "tankqp", "-o", tmp_path / "out")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "out" / "src" / "tankqp.c").is_file() and (tmp_path / "out" / "src" / "mpcgen_qp.c").is_file()


def test_a_file_name_that_is_not_a_name_is_named_as_the_name(tmp_path):
    path = named_problem(tmp_path, None, file="my-tank.toml")
    line = one_line_error(cli("generate", path, "--prefix", "okp", "-o", tmp_path / "out"))
    assert f"{path}: name (not given: the file name 'my-tank'): 'my-tank' is not a name" in line, line


# -------------------------------------------------------------------- 4. studies: labels and the number of runs

TANK_PROBLEM = ROOT / "problems" / "tank_ogpc.toml"


def study_file(tmp_path, sweep, extra="", base=TANK_PROBLEM):
    path = tmp_path / "s.toml"
    path.write_text(f'name = "s"\nbase = "{base}"\n{extra}\n[sweep]\n{sweep}\n')
    return path


@pytest.mark.parametrize("sweep,fragment", [
    ('fields = {"controller.lam" = [0.1, 1.0]}\nlabels = {"controller.lam" = ["a", "a"]}',
     "sweep: settings 1 and 2 have the same label 'a' (their runs would be merged and averaged as seeds)"),
    ('fields = {"controller.lam" = [0.1, 0.1]}',
     "sweep: settings 1 and 2 have the same label 'lam=0.1'"),
    ('mode = "list"\nfields = {"controller.lam" = [0.1, 1.0], "controller.xi" = [0.5, 0.5]}\n'
     'labels = {"controller.lam" = ["x", "x"], "controller.xi" = ["y", "y"]}',
     "sweep: settings 1 and 2 have the same label 'x | y'"),
])
def test_duplicate_settings_are_refused(tmp_path, sweep, fragment):
    path = study_file(tmp_path, sweep)
    for args in (("check", path), ("study", path, "--out", tmp_path / "out")):
        line = one_line_error(cli(*args))
        assert f"{path}: {fragment}" in line, line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("label,fragment", [
    ("=HYPERLINK(1)", "starts with '=', which a spreadsheet reads as a formula"),
    ("+1", "starts with '+'"), ("-1", "starts with '-'"), ("@SUM(1)", "character 1 is '@'"),
    ("a | b", "character 3 is '|'"), ("a\\nb", "character 2 is '\\n'"), ("`code`", "character 1 is '`'"),
    ("<b>x</b>", "character 1 is '<'"), (" a", "starts or ends with a space"), ("x" * 101, "longer than 100"),
])
def test_a_label_is_safe_text(tmp_path, label, fragment):
    path = study_file(tmp_path, f'fields = {{"controller.lam" = [0.1, 1.0]}}\n'
                                f'labels = {{"controller.lam" = ["{label}", "ok"]}}')
    line = one_line_error(cli("check", path))
    assert f"{path}: sweep.labels.controller.lam[0]: " in line and fragment in line, line


def test_a_generated_label_is_checked_too(tmp_path):
    path = study_file(tmp_path, 'fields = {"description" = ["ok", "a | b"]}')
    line = one_line_error(cli("check", path))
    assert "sweep.fields.description[1] (its label): 'description=a | b': character 15 is '|'" in line, line


@pytest.mark.parametrize("sweep,extra,fragment", [
    ("fields = {" + ", ".join(f'"controller.lam" = [{", ".join(["0.1"] * 2)}]'.replace("lam", k)
                              for k in ("lam", "xi", "N")) + "}", "[monte_carlo]\nseeds = 1e9\n",
     "sweep: 8,000,000,000 runs (2 x 2 x 2 settings x 1,000,000,000 seeds) is beyond the limit of 10,000 runs"),
    ("fields = {" + ", ".join(f'"simulation.steps" = [{", ".join(str(i + 1) for i in range(1000))}]'.replace(
        "steps", k) for k in ("steps", "seed", "noise_std")) + "}", "",
     "sweep: 1,000,000,000 runs (1000 x 1000 x 1000 settings x 1 seeds) is beyond the limit of 10,000 runs"),
], ids=["seeds", "grid"])
def test_a_study_beyond_the_run_limit_is_refused_before_listing(tmp_path, sweep, extra, fragment):
    path = study_file(tmp_path, sweep, extra)
    line = one_line_error(cli("check", path))
    assert f"{path}: {fragment}; sweep fewer values or seeds, or raise [limits] runs in the base problem" in line, line


def test_the_run_limit_is_the_base_problems(tmp_path):
    from mpcgen.app.study import expand_runs, load_study

    base = tmp_path / "base.toml"
    base.write_text(TANK_PROBLEM.read_text().replace("../models", str(MODELS)) + "\n[limits]\nruns = 3\n")
    path = study_file(tmp_path, 'fields = {"controller.lam" = [0.1, 1.0]}', "[monte_carlo]\nseeds = 2\n", base)
    with pytest.raises(MpcgenError, match=r"4 runs \(2 settings x 2 seeds\) is beyond the limit of 3 runs"):
        load_study(path)
    base.write_text(base.read_text().replace("runs = 3", "runs = 4"))
    assert len(expand_runs(load_study(path)[0])) == 4


def test_the_shipped_studies_have_safe_distinct_labels():
    from mpcgen.app.study import load_study

    for path in sorted((ROOT / "problems" / "studies").glob("*.toml")):
        load_study(path)


# -------------------------------------------------------------------- 5. simulate --steps, convert, deep TOML

@pytest.mark.parametrize("steps,fragment", [
    ("1e12", "--steps 1000000000000: beyond the limit of 1,000,000 samples of [limits] steps"),
    ("2000000", "--steps 2000000: beyond the limit of 1,000,000 samples"),
    ("1.5", "--steps '1.5': expected a whole number of samples"),
    ("0", "--steps 0: expected at least 1 sample"),
])
def test_simulate_steps_obeys_the_limit(steps, fragment):
    line = one_line_error(cli("simulate", TANK_PROBLEM, "--steps", steps))
    assert fragment in line, line


@pytest.mark.parametrize("args,fragment", [
    (("--num", "1", "--den", " ".join(["1"] * 30001)), "--den: 30,001 coefficients, order 30,000, beyond the limit "
                                                        "of order 100"),
    (("--num", " ".join(["1"] * 3001), "--den", " ".join(["1"] * 3001)), "order 3,000, beyond the limit"),
    (("--num", "1e300 1", "--den", "1e-300 1 1"), "--num and --den: the conversion overflows"),
    (("--A", "1e200 1e200; 1e200 1e200", "--B", "1e200; 1", "--C", "1e200 1"), "--A, --B, --C: the conversion "
                                                                                "overflows"),
    (("--A", "; ".join([" ".join(["0"] * 101)] * 101), "--B", "; ".join(["1"] * 101), "--C", " ".join(["1"] * 101)),
     "--A: 101 x 101, beyond the limit of order 100"),
])
def test_convert_has_an_order_limit_and_refuses_overflow(args, fragment):
    res = cli("convert", *args)
    line = one_line_error(res)
    assert fragment in line and not res.stdout, line


@pytest.mark.parametrize("kind", ["problem", "study"])
def test_a_deeply_nested_toml_is_one_line(tmp_path, kind):
    path = tmp_path / "deep.toml"
    deep = "x = " + "[" * 5000 + "]" * 5000 + "\n"
    path.write_text(deep if kind == "problem" else f'name = "s"\nbase = "{TANK_PROBLEM}"\n{deep}\n[sweep]\n'
                                                   'fields = {"controller.lam" = [0.1]}\n')
    line = one_line_error(cli("check", path))
    assert f"{path}: nested too deeply to be read" in line, line
    if kind == "study":
        base = tmp_path / "base.toml"
        base.write_text(deep)
        study = tmp_path / "s.toml"
        study.write_text(f'name = "s"\nbase = "{base}"\n[sweep]\nfields = {{"controller.lam" = [0.1]}}\n')
        line = one_line_error(cli("check", study))
        assert f"{base}: nested too deeply to be read" in line, line


# -------------------------------------------------------------------- 6. settings that would be ignored

OFFSET_FREE = (ROOT / "problems" / "maglev_mpc_offset_free.toml").read_text().replace("../models", str(MODELS))


@pytest.mark.parametrize("value", ["0", "0.0", "[0.0]"])
def test_a_zero_disturbance_covariance_is_refused(tmp_path, value):
    path = tmp_path / "of.toml"
    path.write_text(OFFSET_FREE.replace("meas_var = 1e-10", f"meas_var = 1e-10\ndisturbance_cov = {value}"))
    with pytest.raises(ProblemError) as err:
        load_problem(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: controller: disturbance_cov = 0 makes the Kalman gain of the disturbance "
                          "states zero, so the disturbance is never estimated"), msg
    assert "\n" not in msg and "type=" not in msg and "pydantic" not in msg


def test_solver_on_a_closed_form_law_is_refused(tmp_path):
    text = (ROOT / "problems" / "maglev_pd_step.toml").read_text().replace("../models", str(MODELS))
    path = tmp_path / "pd.toml"
    path.write_text(text + '\n[solver]\nbackend = "mpcgen"\n')
    line = one_line_error(cli("check", path))
    assert f"{path}: solver: the 'pd' controller here is a closed-form law that solves no QP and would ignore " \
           "[solver]" in line, line
    path.write_text(TANK_QP.replace("[constraints]\n", "[nothing]\n").split("[nothing]")[0] + '[solver]\n'
                    'backend = "mpcgen"\n')
    with pytest.raises(ProblemError, match="the 'ogpc' controller here is a closed-form law .* would ignore "
                                           "\\[solver\\]"):
        build(load_problem(path))


def test_a_saturation_mode_keeps_the_solver_of_its_qp_mode_with_a_warning(tmp_path):
    path = tmp_path / "clip.toml"
    path.write_text(TANK_QP.replace('limit_handling = "qp"', 'limit_handling = "clip"'))
    res = cli("check", path)
    assert res.returncode == 0, res.stderr
    assert "solver: limit_handling = 'clip' saturates instead of solving a QP, so [solver] is not used" in res.stderr


def test_a_study_may_sweep_closed_form_laws_under_its_bases_solver():
    res = cli("check", ROOT / "problems" / "studies" / "tank_constrained.toml")
    assert res.returncode == 0, res.stderr


# -------------------------------------------------------------------- 7. errors are one line

def test_a_certify_error_is_one_line_without_a_blank_line_before(tmp_path):
    path = certified_file(tmp_path, "I_z = [-0.2, 0.2]", "I_z = [-1e153, 1e153]")
    res = cli("certify", path)
    assert res.returncode == 2 and res.stderr.startswith("mpcgen: error: "), repr(res.stderr)
    assert res.stderr.count("\n") == 1 and "RuntimeWarning" not in res.stderr


@pytest.mark.parametrize("quiet", [(), ("-q",)])
def test_numpy_warnings_are_not_printed(tmp_path, quiet):
    text = (ROOT / "problems" / "tank_ogpc.toml").read_text().replace("../models", str(MODELS))
    path = tmp_path / "huge.toml"
    path.write_text(text.replace("steps = 300", "steps = 30\nx0 = { x1 = 1e300, x2 = -1e300 }"))
    res = cli(*quiet, "simulate", path)
    assert "RuntimeWarning" not in res.stderr and "overflow encountered" not in res.stderr, res.stderr


@pytest.mark.parametrize("old,new,expected", [
    ("u_prev = [-8.0, 8.0]", "u_prev = 5", "certify.u_prev: Input should be a valid list; got 5"),
    ("u_prev = [-8.0, 8.0]", 'u_prev = {a = "b"}', "certify.u_prev: Input should be a valid list"),
])
def test_key_paths_carry_no_schema_internals(tmp_path, old, new, expected):
    path = certified_file(tmp_path, old, new)
    line = one_line_error(cli("check", path))
    assert f"{path}: {expected}" in line, line
    for internal in ("ranges", "list[", "type=", "errors.pydantic.dev", "[type", "instance of", "validation error"):
        assert internal not in line, line


def test_a_signal_of_the_wrong_kind_names_no_schema_class(tmp_path):
    text = (ROOT / "problems" / "tank_ogpc.toml").read_text().replace("../models", str(MODELS))
    path = tmp_path / "p.toml"
    path.write_text(text.replace('setpoint = { type = "step", value = 1.0, at = 5 }', "setpoint = { y = 3 }"))
    line = one_line_error(cli("check", path))
    assert line.endswith(f"{path}: simulation.setpoint.y: Input should be a valid dictionary; got 3"), line


def test_nested_validation_text_is_flattened():
    from mpcgen.app.toml_schema import _plain

    nested = ("1 validation error for SignalSpec\nvalue\n  Input should be a valid number [type=float_parsing, "
              "input_value='x', input_type=str]\n    For further information visit "
              "https://errors.pydantic.dev/2.5/v/float_parsing")
    assert _plain(nested) == "value Input should be a valid number"
