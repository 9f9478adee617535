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
