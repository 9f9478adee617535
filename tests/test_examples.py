"""The shipped examples (issue 23 item 1): ``mpcgen examples DIR`` copies them out, and an installed wheel
carries them, so that ``mpcgen reproduce``, a bare ``mpcgen bench`` and the examples run from it."""

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from clirun import run_mpcgen
from conftest import ROOT, require_tool
from mpcgen.shipped import EXAMPLE_PATTERNS, USER_PATTERNS, example_files, examples_root


def one_line(r):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, (r.returncode, r.stderr)
    return lines[0]


def test_the_examples_are_the_repositorys_models_and_problems():
    assert examples_root() == ROOT                      # a source checkout reads them in place
    files = example_files()
    assert {"models/two_tank.py", "problems/tank_ogpc.toml", "problems/README.md",
            "problems/studies/tank_constrained.toml"} <= set(files)
    tracked = sorted(str(p.relative_to(ROOT)) for d in ("models", "problems") for p in (ROOT / d).rglob("*")
                     if p.is_file() and "__pycache__" not in p.parts)
    assert files == tracked
    bench = set(example_files(EXAMPLE_PATTERNS)) - set(files)
    assert bench == {f"mpcgen/bench/problems/{p.name}" for p in (ROOT / "mpcgen/bench/problems").iterdir()
                     if p.is_file()}


def test_examples_copies_them_out_and_they_run_from_there(tmp_path):
    r = run_mpcgen("examples", "ex", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"wrote {len(example_files())} files into ex")
    for rel in example_files():
        assert (tmp_path / "ex" / rel).read_bytes() == (ROOT / rel).read_bytes(), rel
    r = run_mpcgen("check", "ex/problems/tank_ogpc.toml", "ex/problems/studies/tank_constrained.toml",
                   cwd=tmp_path)
    assert r.returncode == 0, r.stderr


def test_examples_never_overwrites_a_file(tmp_path):
    (tmp_path / "ex" / "problems").mkdir(parents=True)
    (tmp_path / "ex" / "problems" / "tank_ogpc.toml").write_text("# mine\n")
    line = one_line(run_mpcgen("examples", "ex", cwd=tmp_path))
    assert line == (f"mpcgen: error: {Path('ex/problems/tank_ogpc.toml')}: exists; refusing to overwrite it; "
                    "copy the examples into a new or empty folder")
    assert (tmp_path / "ex" / "problems" / "tank_ogpc.toml").read_text() == "# mine\n"
    assert sorted(p.name for p in (tmp_path / "ex").rglob("*")) == ["problems", "tank_ogpc.toml"]  # nothing written
    (tmp_path / "file").write_text("")
    assert one_line(run_mpcgen("examples", "file", cwd=tmp_path)).endswith("file: exists and is not a folder")
    (tmp_path / "odd").mkdir()
    (tmp_path / "odd" / "models").write_text("")
    assert "odd/models: exists and is not a folder" in one_line(run_mpcgen("examples", "odd", cwd=tmp_path))


def _can_build_wheels():
    import setuptools

    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    return importlib.util.find_spec("wheel") is not None or (major, minor) >= (70, 1)


def test_an_installed_wheel_carries_the_examples_and_runs_them(tmp_path):
    """Build the wheel offline, install it into a venv outside the repository (the editable install
    shadowed by nothing: PYTHONPATH empty, mpcgen imported from the venv), copy the examples out,
    generate and verify one of them; the defaults of reproduce and bench are found in the wheel."""
    if not _can_build_wheels():
        if os.environ.get("CI") == "true":
            pytest.fail("the wheel package is required in CI (pip install -e '.[test]' installs it)")
        pytest.skip("neither the wheel package nor setuptools >= 70.1: no bdist_wheel")
    require_tool("cc")
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("mpcgen", "models", "problems"):       # mpcgen/examples/: links into models/ and problems/
        shutil.copytree(ROOT / name, src / name, ignore=ignore, symlinks=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PIP_", "PYTHON"))}
    env.update(PYTHONPATH="", PIP_NO_INDEX="1", PIP_DISABLE_PIP_VERSION_CHECK="1", PYTHONNOUSERSITE="1")

    def run(*cmd, cwd=tmp_path, check=True):
        res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
        if check:
            assert res.returncode == 0, (cmd, res.stdout[-3000:], res.stderr[-3000:])
        return res

    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", tmp_path / "dist",
        src)
    wheel, = (tmp_path / "dist").glob("mpcgen-*.whl")
    venv = tmp_path / "venv"
    run(sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", venv)
    py = venv / "bin" / "python"
    run(py, "-m", "pip", "install", "--no-deps", "--no-index", "-q", wheel)
    work = tmp_path / "work"
    work.mkdir()
    where = run(py, "-c", "import mpcgen, mpcgen.shipped as s; print(mpcgen.__file__); print(s.examples_root())",
                cwd=work).stdout.split()
    assert Path(where[0]).is_relative_to(venv) and Path(where[1]) == Path(where[0]).parent / "examples", where
    mpcgen = venv / "bin" / "mpcgen"
    r = run(mpcgen, "examples", "ex", cwd=work)
    assert r.stdout.startswith(f"wrote {len(example_files(USER_PATTERNS))} files into ex"), r.stdout
    run(mpcgen, "generate", "ex/problems/tank_ogpc.toml", "-o", "ex/out", cwd=work)
    r = run(mpcgen, "verify", "ex/out", "--samples", "50", cwd=work)
    assert r.stdout.splitlines()[-1] == "verify ex/out: ok", r.stdout
    # what reproduce and a bare bench read is in the wheel (running them in full takes minutes)
    probe = ("from mpcgen.cli import _bench_problem_paths\n"
             "from mpcgen.app.problem import load_problem\n"
             "from mpcgen.app.reproduce.common import ROOT, built\n"
             "from mpcgen.bench.footprint import shipped_problems\n"
             "from mpcgen.bench.worst_case import HARD, HARD_DIR\n"
             "paths = _bench_problem_paths(()) + shipped_problems() + [HARD_DIR / f'{h}.toml' for h in HARD]\n"
             "for p in paths: load_problem(p)\n"
             "built('tank_ogpc.toml'); built('maglev_pd_step.toml')\n"
             "print(len(paths), ROOT)\n")
    n, root = run(py, "-c", probe, cwd=work).stdout.split()
    shipped = len(list((ROOT / "problems").glob("*.toml")))      # bench 5, every shipped problem, 3 hard ones
    assert int(n) == 5 + shipped + 3 and Path(root) == Path(where[1])
