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
    ("tank_ogpc_constrained", "np", None, "sizes.np = None but the C has 33"),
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
