"""Unstable designs are said, not passed silently (issue 22): gains, simulate and generate warn in one line
naming the largest pole of the nominal closed loop and its modulus, and --strict refuses it."""

import subprocess
import sys

import numpy as np
import pytest

from conftest import MODELS

import mpcgen
from mpcgen.control.base import instability


def _problem(tmp_path, a, controller):
    path = tmp_path / "p.toml"
    path.write_text(f'name = "p"\n\n[model]\npath = "{MODELS / "first_order.py"}"\nparams = {{ a = {a} }}\n\n'
                    + ("[operating_point]\nat = { x = 0.0 }\n\n" if a == 1.0 else "")   # an integrator
                    + f"[controller]\n{controller}\n\n[simulation]\nsteps = 60\n"
                    # a PD law has no set-point gain (a set point is refused): it starts off the operating point
                    + ("x0 = { x = 0.1 }\n" if '"pd"' in controller else
                       'setpoint = { type = "step", value = 1.0, at = 5 }\n'))
    return path


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mpcgen", *map(str, args)], capture_output=True, text=True, cwd=cwd)


# (plant pole a, controller, unstable?): an unstable plant with a weak law, and stabilising laws on unstable,
# integrating and stable plants
CASES = [
    (1.2, 'type = "ogpc"\nN = 5\nlam = 1e6\nobserver = "none"', True),
    (1.2, 'type = "ogpc"\nN = 5\nlam = 0.1\nobserver = "none"', False),
    (1.0, 'type = "ogpc"\nN = 5\nlam = 0.1\nobserver = "none"', False),
    (1.2, 'type = "pd"\ngains = { x = 0.1 }', True),
    (1.0, 'type = "pd"\ngains = { x = 3.0 }', True),
    (1.0, 'type = "lqr"\nQ = 1.0\nR = 1.0', False),
    (1.2, 'type = "clarke"\nN1 = 1\nN2 = 5\nNu = 1\nlam = 1e6', True),
    (0.9, 'type = "clarke"\nN1 = 1\nN2 = 5\nNu = 1\nlam = 1.0', False),
]


@pytest.mark.parametrize("a,controller,unstable", CASES)
def test_instability_names_the_largest_nominal_pole(tmp_path, a, controller, unstable):
    built = mpcgen.build(mpcgen.load_problem(_problem(tmp_path, a, controller)))
    poles = built.controller.nominal_poles()
    message = instability(built.controller)
    assert (message is not None) == unstable == bool(np.max(np.abs(poles)) > 1 + 1e-9)
    if unstable:
        p = poles[np.argmax(np.abs(poles))]
        assert f"modulus {abs(p):.6g}" in message and f"{p.real:.6g}" in message


@pytest.mark.parametrize("a,controller,unstable", [c for c in CASES if c[1].startswith('type = "ogpc"')]
                         + [CASES[3]])
@pytest.mark.parametrize("command", ["gains", "simulate", "generate"])
def test_commands_warn_and_strict_refuses(tmp_path, a, controller, unstable, command):
    path = _problem(tmp_path, a, controller)
    extra = ["-o", tmp_path / "out"] if command == "generate" else []
    res = _cli(command, path, *extra, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if "closed loop" in ln]
    assert len(lines) == (1 if unstable else 0), res.stderr
    if unstable:
        assert lines[0].startswith("mpcgen: warning: ") and "largest pole" in lines[0] and "modulus" in lines[0]
    res = _cli(command, path, "--strict", *(["-o", tmp_path / "strict"] if command == "generate" else []),
               cwd=tmp_path)
    if unstable:
        assert res.returncode == 2
        err = res.stderr.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("mpcgen: error: ") and "unstable" in err[0], res.stderr
        assert not (tmp_path / "strict").exists()
    else:
        assert res.returncode == 0, res.stderr


def test_quiet_silences_the_warning(tmp_path):
    res = _cli("-q", "gains", _problem(tmp_path, *CASES[0][:2]), cwd=tmp_path)
    assert res.returncode == 0 and "closed loop" not in res.stderr
