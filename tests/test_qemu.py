"""The generated controllers on a Cortex-M4F under QEMU (mps2-an386), against the host/Python results."""

import json
import subprocess

import numpy as np
import pytest

from conftest import ROOT, require_tool
from mpcgen.codegen import generate

CASES = [("tank_ogpc", "float"), ("tank_ogpc", "double"), ("maglev_pd_step", "float"),
         ("tank_ogpc_constrained", "float"), ("tank_ogpc_constrained", "double"), ("maglev_mpc", "float"),
         ("tank_clarke_constrained", "double"), ("tank_clarke", "double"), ("first_order_stc", "float"),
         ("quadruple_tank_ogpc", "double"), ("quadruple_tank_ogpc", "float"), ("cstr_ogpc", "double")]


@pytest.fixture(scope="module", autouse=True)
def _tools():
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm", "make"):
        require_tool(tool)


def _edit_first_vector(folder, array, value):
    """Replace the first entry of the array ``array`` of the folder's ``qemu/vectors.h`` by ``value``."""
    vectors = folder / "qemu" / "vectors.h"
    head, tail = vectors.read_text().split(f"{array}[", 1)
    body, rest = tail.split("= {\n", 1)
    _, after = rest.split(",", 1)
    vectors.write_text(head + f"{array}[" + body + f"= {{\n    {value}," + after)


@pytest.mark.parametrize("name, precision", CASES)
def test_runs_on_cortex_m4_and_matches_python(name, precision, tmp_path):
    folder = generate(ROOT / "problems" / f"{name}.toml", out=tmp_path / name, precision=precision,
                      target="cortex-m4-qemu")
    build = subprocess.run(["make", "-s", "-C", str(folder / "qemu")], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    run = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting", "-kernel",
                          str(folder / "qemu" / "runner.elf")], capture_output=True, text=True, timeout=120)
    lines = run.stdout.strip().splitlines()
    assert run.returncode == 0 and lines[-1] == "done", run.stdout[-500:] + run.stderr
    assert lines[-2].startswith("# max relative error ") and lines[-2].endswith(": ok"), lines[-2]
    got = np.array([[float(v) for v in line.split()[1:]] for line in lines if line[0].isdigit()])
    expected = np.array(json.loads((folder / "qemu" / "expected.json").read_text())["u"])
    assert got.shape == expected.shape
    rel = np.max(np.abs(got - expected)) / max(1.0, np.max(np.abs(expected)))
    # 1e-12 in double where that is the tolerance; the CSTR's QP (cond(H) 2.7e5, tolerance 6e-10) is held to a
    # tenth of its own: in closed loop its QPs are solved (5e-12 apart), the old random vectors saturated them
    tol = float((folder / "qemu" / "vectors.h").read_text().split("#define VEC_TOL ")[1].split()[0])
    assert rel < (1e-4 if precision == "float" else max(1e-12, tol / 10))
    assert json.loads((folder / "qemu" / "expected.json").read_text())["status"] == [0] * len(expected)


def test_readme_reports_flash_and_ram(tmp_path):
    folder = generate(ROOT / "problems" / "tank_ogpc.toml", out=tmp_path / "t", precision="float",
                      target="cortex-m4-qemu")
    text = (folder / "README.md").read_text()
    assert "| flash (code + constant data: text + data) |" in text
    flash = int(text.split("| flash (code + constant data: text + data) | ")[1].split(" ")[0])
    ram = int(text.split("| RAM (workspace ")[1].split("| ")[1].split(" ")[0])
    assert 0 < flash <= 8 * 1024 and 0 < ram <= 2 * 1024     # the targets of the benchmark issue


def test_the_runner_compares_with_python_and_fails_on_a_mismatch(tmp_path):
    """make -C qemu run checks the board's inputs against the Python reference itself: exit status 1 and
    MISMATCH when they differ (here: one expected value edited in vectors.h)."""
    for tool in ("arm-none-eabi-gcc", "qemu-system-arm", "make"):
        require_tool(tool)
    folder = generate(ROOT / "problems" / "tank_ogpc.toml", out=tmp_path / "t", target="cortex-m4-qemu")
    run = subprocess.run(["make", "-s", "-C", str(folder / "qemu"), "run"], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0 and ": ok" in run.stdout, run.stdout[-300:] + run.stderr
    _edit_first_vector(folder, "vec_expected", "1e3")
    run = subprocess.run(["make", "-s", "-C", str(folder / "qemu"), "run"], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode != 0 and "MISMATCH" in run.stdout, run.stdout[-300:]


def test_the_runner_fails_on_a_status_mismatch_and_runs_a_closed_loop(tmp_path):
    """The board closes its loop on the design plant with the reference's set points and disturbances: every
    QP of the constrained tank is feasible (statuses 0) and some input bounds are active; one expected status
    edited in vectors.h makes the runner say MISMATCH and exit 1 although its inputs agree."""
    for tool in ("arm-none-eabi-gcc", "qemu-system-arm", "make"):
        require_tool(tool)
    folder = generate(ROOT / "problems" / "tank_ogpc_constrained.toml", out=tmp_path / "t", target="cortex-m4-qemu")
    expected = json.loads((folder / "qemu" / "expected.json").read_text())
    assert expected["status"] == [0] * expected["steps"]
    import mpcgen

    from mpcgen.reference import controller_constraints

    cons = controller_constraints(mpcgen.build(mpcgen.load_problem(ROOT / "problems" / "tank_ogpc_constrained.toml")).controller)
    u = np.array(expected["u"])
    assert np.sum(np.isclose(u, cons.u_min) | np.isclose(u, cons.u_max)) >= 5       # some bounds are active
    run = subprocess.run(["make", "-s", "-C", str(folder / "qemu"), "run"], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0 and "statuses differ in 0 samples" in run.stdout and ": ok" in run.stdout, \
        run.stdout[-300:] + run.stderr
    _edit_first_vector(folder, "vec_status", "3")
    run = subprocess.run(["make", "-s", "-C", str(folder / "qemu"), "run"], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode != 0 and "statuses differ in 1 samples (first at 0): MISMATCH" in run.stdout, \
        run.stdout[-300:]
