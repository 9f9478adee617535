"""The certificate in the generated folder: 10^5 parameters of the box run by the C, the execution bound.

``mpcgen generate`` on a problem with ``[certify]`` partitions the box, compiles the generated C in a
scratch folder, runs it cold at 10^5 uniform parameters of the box (none may exceed the bound), measures
it at every region's centre (callgrind; QEMU -icount on the Cortex-M4F) and writes all of it into the
README and NAME.json.  Also on an unstable 2x2 plant with rate bounds made in Python.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from conftest import require_tool
from textcompare import generated_file_differences

import mpcgen
from mpcgen.certify.certificate import certify_controller
from mpcgen.codegen import MEASURED_BEGIN, MEASURED_END, generate
from mpcgen.control.mpc import MPC
from mpcgen.qp.rows import Constraints

ROOT = Path(__file__).resolve().parent.parent


def test_maglev_certified_folder(tmp_path):
    require_tool("gcc")
    require_tool("valgrind")
    # into the default folder generated/NAME (of a scratch folder), so that the README's regenerate line is the
    # committed one (an -o elsewhere is written into it)
    out = tmp_path / "generated" / "maglev_mpc_certified"
    res = subprocess.run([sys.executable, "-m", "mpcgen", "generate", str(ROOT / "problems" / "maglev_mpc_certified.toml"),
                          "-o", "generated/maglev_mpc_certified"], capture_output=True, text=True, timeout=900,
                         cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    meta = json.loads((out / "maglev_mpc_certified.json").read_text())
    cert = meta["certificate"]
    s = cert["samples"]
    assert s["count"] == 100000 and s["above_bound"] == 0 and s["solved"] == 100000
    assert s["max_observed"] <= cert["max_iterations"] <= 2 * s["max_observed"]
    assert meta["qp"]["start"] == "cold"
    w = cert["wcet"]["instructions"]
    assert isinstance(w, dict), w
    assert w["bound"] >= w["max_measured"] > w["fixed"] > 0 and w["model"] >= w["bound"]
    assert w["centres"] == cert["regions"]
    readme = (out / "README.md").read_text()
    assert "## Certified worst case" in readme and f"At most {cert['max_iterations']} iterations" in readme
    src = (out / "src" / "maglev_mpc_certified.c").read_text()
    assert "_QP_MAX_ITER, 0, z);" in src                 # cold start every sample
    # the committed folder is this generation (text exactly, numbers to their last digits, the measured
    # costs aside: they are the machine's)
    committed = ROOT / "generated" / "maglev_mpc_certified"
    files = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(committed) for p in committed.rglob("*") if p.is_file())
    for rel in files:
        diff = generated_file_differences(rel, (out / rel).read_text(), (committed / rel).read_text(),
                                          MEASURED_BEGIN, MEASURED_END)
        assert diff is None, f"generated/maglev_mpc_certified/{rel} is stale: {diff}"
    # the Python reference of verify starts cold too: equal iteration counts
    res = subprocess.run([sys.executable, "-m", "mpcgen", "verify", str(out)], capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "QP iteration counts differ in 0 samples: passed" in res.stdout
    assert res.stdout.splitlines()[-1] == f"verify {out}: ok"


def test_m4f_ticks_in_the_certificate(tmp_path):
    require_tool("gcc")
    for tool in ("arm-none-eabi-gcc", "qemu-system-arm"):
        require_tool(tool)
    rng = np.random.default_rng(7)
    A = rng.standard_normal((3, 3))
    A *= 1.15 / max(abs(np.linalg.eigvals(A)))
    sysd = mpcgen.DiscreteLTI(A, rng.standard_normal((3, 2)), rng.standard_normal((2, 3)), Ts=1.0)
    ctrl = MPC(sysd, 4, Q=np.eye(3), R=[0.1, 0.2],
               constraints=Constraints(u_min=[-1.0, -0.5], u_max=[1.0, 0.8], du_min=-0.4, du_max=0.4))
    ctrl.qp_start = "cold"
    cert = certify_controller(ctrl, {"x": [-0.2, 0.2], "r0": [0.0, 0.0], "u_prev": [[-0.9, 0.9], [-0.4, 0.7]]})
    out = generate(ctrl, tmp_path / "mimo", precision="float", name="mimo", certificate=cert,
                   certify_samples=20000)
    meta = json.loads((out / "mimo.json").read_text())
    c = meta["certificate"]
    assert c["samples"]["count"] == 20000
    # float C: the exact method's bound, reported against what the float C did (above_bound counted)
    assert c["samples"]["above_bound"] <= 10, c["samples"]
    ticks = c["wcet"]["m4f_ticks"]
    assert isinstance(ticks, dict), ticks
    assert ticks["bound"] >= ticks["max_measured"] > 0
    assert "Cortex-M4F ticks" in (out / "README.md").read_text()


def test_double_mimo_never_above_the_bound(tmp_path):
    require_tool("gcc")
    rng = np.random.default_rng(11)
    A = rng.standard_normal((4, 4))
    A *= 1.1 / max(abs(np.linalg.eigvals(A)))
    sysd = mpcgen.DiscreteLTI(A, rng.standard_normal((4, 2)), rng.standard_normal((2, 4)), Ts=1.0)
    ctrl = MPC(sysd, 5, Q=np.eye(4), R=[0.05, 0.1],
               constraints=Constraints(u_min=[-1.0, -1.0], u_max=[1.0, 0.6], du_min=[-0.5, -0.3], du_max=[0.5, 0.3]))
    ctrl.qp_start = "cold"
    cert = certify_controller(ctrl, {"x": [-0.1, 0.1], "r0": [0.0, 0.0], "u_prev": [[-1.0, 1.0], [-1.0, 0.6]]})
    from mpcgen.certify.certificate import certify_folder_files
    from mpcgen.codegen.emit import render

    files = render(ctrl.to_ir(), "mimo2", "double", "mimo2", "mimo2", "(made in Python)", "")
    certify_folder_files(cert, files, "mimo2", samples=100000, seed=5, measure=False)
    s = cert.samples
    assert s["above_bound"] == 0 and s["max_observed"] <= cert.max_iterations <= 2 * s["max_observed"], s


def test_box_method_certified_folder(tmp_path):
    # [solver] method = "box" with [certify]: the bound-row method's certificate, its C run cold at 3000
    # parameters of the box (none above the bound) and measured at every region's centre
    require_tool("gcc")
    text = (ROOT / "problems" / "maglev_mpc_certified.toml").read_text()
    text = text.replace('path = "../models/', f'path = "{ROOT}/models/')
    text = text.replace('name = "maglev_mpc_certified"', 'name = "maglev_box_certified"')
    text = text.replace("\n[certify]\n", '\n[solver]\nmethod = "box"\n\n[certify]\n') + "samples = 3000\n"
    problem = tmp_path / "maglev_box_certified.toml"
    problem.write_text(text)
    out = tmp_path / "mbc"
    res = subprocess.run([sys.executable, "-m", "mpcgen", "generate", str(problem), "-o", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    meta = json.loads((out / "maglev_box_certified.json").read_text())
    cert = meta["certificate"]
    assert "bound-row" in cert["method"] and cert["max_iterations"] == 5 and cert["regions"] == 139
    s = cert["samples"]
    assert s["count"] == 3000 and s["above_bound"] == 0 and s["solved"] == 3000
    assert s["max_observed"] <= cert["max_iterations"] <= 2 * s["max_observed"]
    assert meta["qp"]["start"] == "cold"
    w = cert["wcet"]["instructions"]
    if isinstance(w, dict):                                # valgrind installed
        assert w["bound"] >= w["max_measured"] > w["fixed"] > 0 and w["centres"] == cert["regions"]
    src = (out / "src" / "maglev_box_certified.c").read_text()
    assert "mpcgen_box_solve(" in src and "_QP_MAX_ITER, 0, z);  /* cold */" in src
    readme = (out / "README.md").read_text()
    assert "At most 5 iterations** (PDAS reduced solves plus" in readme
