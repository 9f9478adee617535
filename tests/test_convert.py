"""mpcgen convert: SISO transfer function <-> state space (Kosaka 2015, section 1.1), the textbook's examples."""

import json

import numpy as np
import pytest

from clirun import run_mpcgen


def test_convert_command():
    def run(*args):
        return run_mpcgen("convert", *args)

    r = run("--num", "4 4 8", "--den", "2 4 6 1", "--json")        # Kosaka 2015 example 1.4 (1)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["A"] == [[0, 1, 0], [0, 0, 1], [-0.5, -3, -2]] and out["B"] == [[0], [0], [1]]
    assert out["C"] == [[4, 2, 2]] and out["D"] == [[0]]
    out = json.loads(run("--num", "2,4,4,8", "--den", "2,4,6,1", "--json").stdout)   # example 1.4 (2)
    assert out["C"] == [[3.5, -1, 0]] and out["D"] == [[1]]
    r = run("--A", "0 2; 1 -3", "--B", "5; 0", "--C", "0 1")            # example 1.3
    assert r.returncode == 0, r.stderr
    assert "G(s) = (5) / (s^2 + 3s - 2)" in r.stdout
    out = json.loads(run("--A", "-2", "--B", "3", "--C", "1", "--D", "0", "--json").stdout)   # example 1.2
    assert np.allclose(out["num"], [3]) and np.allclose(out["den"], [1, 2])
    assert "controllable canonical form" in run("--num", "3", "--den", "1 2").stdout


@pytest.mark.parametrize("args, fragment", [
    ([], "give either --num and --den"),
    (["--num", "1"], "needs both --num and --den"),
    (["--num", "1", "--den", "1 2", "--A", "1"], "give either"),
    (["--num", "1 2 3", "--den", "1 2"], "improper"),
    (["--A", "0 2; 1", "--B", "1", "--C", "1"], "different lengths"),
    (["--A", "1", "--C", "1"], "--B is missing"),
    (["--num", "x", "--den", "1 2"], "expected numbers"),
])
def test_convert_bad_input_exit_2(args, fragment):
    r = run_mpcgen("convert", *args)
    assert r.returncode == 2 and fragment in r.stderr, r.stderr
