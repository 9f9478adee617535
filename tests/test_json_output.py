"""Every ``--json`` command prints exactly one strict JSON document on stdout (no stray lines, no NaN)."""

import json
import subprocess
import sys

import pytest

from conftest import ROOT, require_tool
from shipped import reproduce_run, tank_bench_run


def _no_constants(name):
    raise ValueError(f"non-standard JSON constant {name}")


def strict_json(text):
    """Parse ``text`` as one strict JSON document (NaN, Infinity and stray lines are errors)."""
    return json.loads(text, parse_constant=_no_constants)


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "mpcgen", *args], capture_output=True, text=True, cwd=cwd)


def _osqp_problem(tmp_path):
    """The maglev MPC with the OSQP backend, whose C code prints "Polishing not needed" on stdout."""
    text = (ROOT / "problems" / "maglev_mpc.toml").read_text().replace(
        'path = "../models/', f'path = "{ROOT}/models/') + '\n[solver]\nbackend = "osqp"\n'
    p = tmp_path / "maglev_osqp.toml"
    p.write_text(text)
    return p


def test_strict_parser_rejects_nan():
    with pytest.raises(ValueError):
        strict_json('{"a": NaN}')


def test_simulate_with_osqp_is_strict_json(tmp_path):
    r = run("simulate", str(_osqp_problem(tmp_path)), "--steps", "400", "--json")
    assert r.returncode == 0, r.stderr
    out = strict_json(r.stdout)
    assert set(out) >= {"t", "y", "u", "r", "metrics"}
    # settling_time is undefined on this run: null, not NaN
    assert any(v is None for v in out["metrics"].values()) or all(isinstance(v, float) for v in out["metrics"].values())


@pytest.mark.parametrize("args", [
    ("linearize", "models/maglev.py", "--json"),
    ("linearize", "models/maglev.py", "--at", "I_z=I0", "--symbolic", "--json"),
    ("gains", "problems/tank_ogpc.toml", "--json"),
    ("gains", "problems/first_order_stc.toml", "--json"),
    ("qp", "problems/tank_ogpc_constrained.toml", "--r", "1", "--json"),
    ("qp", "problems/maglev_mpc.toml", "--x", "1e-3,0,0", "--json"),
    ("simulate", "problems/maglev_mpc.toml", "--steps", "200", "--json"),
    ("simulate", "problems/tank_clarke_constrained.toml", "--json"),
    ("check", "models/two_tank.py", "--json"),
    ("check", "problems/maglev_mpc.toml", "--json"),
    ("check", "problems/studies/tank_constrained.toml", "--json"),
    ("convert", "--num", "4 4 8", "--den", "2 4 6 1", "--json"),
    ("convert", "--A", "0 2; 1 -3", "--B", "5; 0", "--C", "0 1", "--json"),
    ("qp", "problems/maglev_mpc_offset_free.toml", "--json"),
    ("certify", "problems/maglev_mpc_certified.toml", "--samples", "50", "--json"),
    ("qp", "problems/maglev_mpc_certified.toml", "--x", "1e-3,0,0", "--json"),
])
def test_command_prints_strict_json(args):
    r = run(*args)
    assert r.returncode == 0, r.stderr
    strict_json(r.stdout)


def test_generate_verify_json(tmp_path):
    require_tool("cc")
    r = run("generate", "problems/maglev_mpc.toml", "-o", str(tmp_path / "m"))
    assert r.returncode == 0, r.stderr
    r = run("verify", str(tmp_path / "m"), "--problem", "problems/maglev_mpc.toml", "--samples", "30", "--json")
    assert r.returncode == 0, r.stderr
    assert strict_json(r.stdout)["ok"] is True


def test_study_json(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(f'name = "s"\nbase = "{ROOT}/problems/maglev_mpc.toml"\nsteps = 150\n[sweep]\nmode = "list"\n'
                     '[sweep.fields]\n"constraints.u_max" = [8.0, 9.0]\n"solver.backend" = ["osqp", "mpcgen"]\n'
                     '[report]\nmetrics = ["iae", "settling_time"]\n')
    r = run("study", str(study), "--out", str(tmp_path / "o"), "--workers", "1", "--json")
    assert r.returncode == 0, r.stderr
    runs = strict_json(r.stdout)
    assert len(runs) == 2


def test_reproduce_json():
    r, _ = reproduce_run()            # the session's one run of mpcgen reproduce --json (tests/shipped.py)
    assert r.returncode in (0, 1), r.stderr
    assert len(strict_json(r.stdout)) >= 25


def test_bench_json(tmp_path):
    """The session's one bench run (tests/shipped.py), in a real process: OSQP's C prints on fd 1 while
    it solves, and stdout must still hold only the JSON document."""
    require_tool("cc")
    r, _ = tank_bench_run()
    assert r.returncode == 0, r.stderr
    assert strict_json(r.stdout)["problems"]
