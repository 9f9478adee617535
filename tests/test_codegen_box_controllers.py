"""The generated QP controllers with ``[solver] method = "box"``: the bound-row solver (mpcgen_box.c) in
the folder, against its Python reference (the ``mpcgen-box`` backend, :mod:`mpcgen.qp.box`).

Box-method variants of tank_ogpc_constrained (ogpc_qp), tank_clarke_constrained (clarke_qp), maglev_mpc
(mpc, state feedback) and maglev_mpc_offset_free (mpc with hard output bounds: dense rows the PDAS stage
cannot take, the dual stage 2; its target QP stays on the dual solver), hot and cold, are generated into
a temporary folder and compiled with the strict flags; :func:`mpcgen.reference.compare` runs them against
the reference: 1e-12 in double with equal QP iteration counts, the float tolerance rule in float.  One
folder passes ``mpcgen verify`` with its fault paths, and the C runs a closed loop under ASan/UBSan.
"""

import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, require_tool
from cbuild import build_program

from mpcgen.app.problem import build, load_problem
from mpcgen.codegen import generate
from mpcgen.codegen.ir import workspace_bytes
from mpcgen.compiled import STRICT_FLAGS, CController
from mpcgen.errors import ProblemError
from mpcgen.qp.box import BoxQPWorkspace, solve_box
from mpcgen.reference import _prepared_reference, compare

BASES = {"ogpc": "tank_ogpc_constrained", "clarke": "tank_clarke_constrained", "mpc": "maglev_mpc",
         "mpc_of": "maglev_mpc_offset_free"}
STARTS = ("hot", "cold")
SANITIZE = ["-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]


@pytest.fixture(scope="module", autouse=True)
def _cc():
    require_tool("cc")


def box_problem(tmp, key, start, solver='method = "box"'):
    """The shipped problem ``BASES[key]`` with ``[solver] <solver>`` and ``start``, named ``bx_<key>_<start>``."""
    text = (ROOT / "problems" / f"{BASES[key]}.toml").read_text()
    name = f"bx_{key}_{start}"
    text = re.sub(r'^name = ".*"$', f'name = "{name}"', text, flags=re.M)
    text = re.sub(r'^\[solver\]\n(backend = .*\n)?', "", text, flags=re.M)
    text += f'\n[solver]\n{solver}\nstart = "{start}"\n'
    path = tmp / f"{name}.toml"
    path.write_text(text.replace('path = "../models/', f'path = "{ROOT}/models/'))
    return path


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("box_controllers")
    out = {}
    for key in BASES:
        for start in STARTS:
            path = box_problem(tmp, key, start)
            for prec in ("double", "float"):
                out[key, start, prec] = path, generate(path, out=tmp / f"{path.stem}_{prec}", precision=prec)
    return out


def _controller(path):
    return build(load_problem(path)).controller


@pytest.mark.parametrize("key", list(BASES))
def test_only_the_chosen_solver_is_in_the_folder(folders, key):
    _, folder = folders[key, "hot", "double"]
    src = {p.name for p in (folder / "src").iterdir()}
    assert {"mpcgen_box.c", "mpcgen_box.h", "mpcgen_qp.h", "mpcgen_qp_config.h"} <= src
    # the offset-free MPC's target QP (input bounds) stays on the dual method
    assert ("mpcgen_qp.c" in src) == (key == "mpc_of")
    assert (folder / "src" / "mpcgen_box.c").read_text() == (ROOT / "mpcgen/codegen/c/mpcgen_box.c").read_text()
    prefix = folder.name.rsplit("_", 1)[0]
    text = (folder / "src" / f"{prefix}.c").read_text()
    assert f"mpcgen_box_solve(&{prefix}_qp," in text and f"mpcgen_qp_solve(&{prefix}_qp," not in text
    assert (f"mpcgen_qp_solve(&{prefix}_tq," in text) == (key == "mpc_of")
    assert "MPCGEN_BOX_PIVOT_TOL" in (folder / "src" / "mpcgen_qp_config.h").read_text()
    meta = json.loads(next(folder.glob("bx_*.json")).read_text())
    assert meta["problem"]["solver"]["method"] == "box"


@pytest.mark.parametrize("key", list(BASES))
@pytest.mark.parametrize("prec", ["double", "float"])
def test_workspace_size_is_sizeof(folders, key, prec):
    path, folder = folders[key, "hot", prec]
    c = CController(folder)
    ir = _controller(path).to_ir()
    assert ir.qp.method == "box"
    assert len(c._ws) == workspace_bytes(ir, prec)


@pytest.mark.parametrize("key, start", [(k, s) for k in BASES for s in STARTS if (k, s) != ("clarke", "hot")])
def test_double_equals_the_box_reference_with_equal_iterations(folders, key, start):
    path, folder = folders[key, start, "double"]
    ctrl = _controller(path)
    assert ctrl.reference_copy().solver.name == "mpcgen-box"
    res = compare(CController(folder), ctrl, samples=1000)
    assert res.tolerance == pytest.approx(1e-12)
    assert res.ok, res
    assert res.iteration_mismatches == 0 and res.status_mismatches == 0 and res.max_rel_error <= 1e-12


def test_clarke_hot_double_differs_only_where_the_loop_state_differs_in_its_last_bit(folders):
    """Clarke's GPC hot-started: the inputs agree to 1e-12 and the statuses everywhere; the iteration
    counts in all but a few samples (14 of 1000).  There the C's loop state (u(t-1) in p, from answers that agree to
    1e-16, not bit for bit) has drifted in its last bit: at a sample where the first move's rate row and its
    amplitude row are the same constraint, the row that enters (and takes the multiplier) goes the other way,
    and the next hot start begins from another working set.  The Python solver on the C's own x0, bounds
    and working sets (read from its workspace) takes the C's iterations, so the port is exact."""
    path, folder = folders["clarke", "hot", "double"]
    ctrl = _controller(path)
    res = compare(CController(folder), ctrl, samples=1000)
    assert res.max_rel_error <= 1e-12 and res.status_mismatches == 0
    assert res.iteration_mismatches <= 30, res      # 0 of 1000 in closed loop, 14 of 1000 open loop (below)
    c = CController(folder)
    ref = _prepared_reference(ctrl, "double")
    ir = ctrl.to_ir()
    offs, off = {}, 0
    for f in ir.workspace:
        size = 8 if f.ctype == "real" else 4
        off = -(-off // size) * size
        offs[f.name] = (off, 1 if f.count is None else f.count)
        off += size * offs[f.name][1]

    def grab(name):
        o, n = offs[name]
        return np.frombuffer(c._ws.raw[o:o + 8 * n], dtype=np.float64).copy()

    shadow = BoxQPWorkspace(ctrl.qp.H, ctrl.qp.Ac)
    rng = np.random.default_rng(0)
    c.reset()
    checked = 0
    for _ in range(1000):
        meas, r = rng.standard_normal(c.nmeas), rng.standard_normal(c.nr)
        ref.step(meas, r.reshape(c.N + 1, c.ny))
        c.step(meas, r)
        it = solve_box(shadow, grab("lo"), grab("hi"), x0=grab("qp_x0"), keep=True).iterations
        assert it == c.qp_iterations
        checked += c.qp_iterations != ref.last_info["iterations"]
    # compare now runs a closed loop (no iteration count differs there); this replay is the open-loop drive
    # it used to run, where 14 of 1000 differ, each explained above by the C's own working set
    assert checked <= 30 and checked > 0, checked


@pytest.mark.parametrize("key, start", [(k, s) for k in BASES for s in STARTS])
def test_float_is_within_the_float_tolerance(folders, key, start):
    path, folder = folders[key, start, "float"]
    res = compare(CController(folder), _controller(path), samples=500)
    assert res.tolerance >= 1e-4
    assert res.ok, res


def test_verify_with_the_fault_paths_passes(folders):
    _, folder = folders["mpc_of", "hot", "double"]
    res = subprocess.run([sys.executable, "-m", "mpcgen", "verify", str(folder)], capture_output=True, text=True,
                         cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    for path in ("glitch", "iteration_cap", "flipped_bounds"):
        line = next(ln for ln in res.stdout.splitlines() if f"fault path {path}:" in ln)
        assert line.endswith(": passed"), line
    assert res.stdout.splitlines()[-1] == f"verify {folder}: ok"
    cap = next(ln for ln in res.stdout.splitlines() if "fault path iteration_cap:" in ln)
    assert int(re.search(r"(\d+) took it", cap).group(1)) > 0


@pytest.mark.parametrize("key", ["ogpc", "clarke", "mpc", "mpc_of"])
def test_closed_loop_under_asan_ubsan(folders, key, tmp_path):
    """The folder's demo (example/main.c: the closed loop on the design plant) and 1e5 steps of random,
    NaN, Inf and huge inputs with flipped bounds (the fuzz driver of test_codegen_qp), under
    -fsanitize=address,undefined with the strict flags: no report."""
    from test_codegen_qp import FUZZ

    _, folder = folders[key, "hot", "double"]
    prefix = next(folder.glob("bx_*.json")).stem
    demo = tmp_path / "demo"
    build_program(folder, [folder / "example" / "main.c"], demo, [*STRICT_FLAGS, *SANITIZE])
    res = subprocess.run([str(demo)], capture_output=True, text=True, timeout=600)
    assert "runtime error" not in res.stderr and "Sanitizer" not in res.stderr, res.stderr
    # the offset-free demo drives the hard output bound infeasible at k = 21 and stops there, as the dual
    # method's demo of maglev_mpc_offset_free does: a status, not a fault
    assert res.returncode == 0 or (key == "mpc_of" and res.stderr.strip() == f"{prefix}_step failed at k = 21"), \
        res.stderr
    fuzz = tmp_path / "fuzz.c"
    fuzz.write_text(FUZZ.replace("SET_U", f"{prefix}_set_u_bounds").replace("PFX_", prefix.upper() + "_")
                    .replace("pfx", prefix))
    exe = tmp_path / "fuzz"
    build_program(folder, [fuzz], exe, ["-Wall", "-Wextra", *SANITIZE])
    res = subprocess.run([str(exe)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0 and res.stderr == "", res.stdout + res.stderr


def test_dual_is_the_default_and_byte_for_byte_what_it_was(tmp_path):
    """method = "dual" written out or left out: the same folder, without mpcgen_box.* and without the key in
    NAME.json (the folders from before the option)."""
    a = generate(box_problem(tmp_path, "ogpc", "hot", solver='method = "dual"'), out=tmp_path / "a")
    path = box_problem(tmp_path, "ogpc", "hot", solver="")
    b = generate(path, out=tmp_path / "b")
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    # the problem files differ in the line method = "dual": only the hash of the inputs in NAME.json
    # (and the manifest's record of NAME.json) may differ
    differ = [str(f) for f in files if (a / f).read_bytes() != (b / f).read_bytes()]
    assert set(differ) <= {"bx_ogpc_hot.json", ".mpcgen-manifest.json"}, differ
    meta_a, meta_b = (json.loads((d / "bx_ogpc_hot.json").read_text()) for d in (a, b))
    meta_a.pop("inputs_sha256"), meta_b.pop("inputs_sha256")
    assert meta_a == meta_b
    assert not list(a.glob("src/mpcgen_box*"))
    assert "method" not in meta_a["problem"]["solver"]


def test_impossible_combinations_are_refused_in_one_line(tmp_path):
    path = box_problem(tmp_path, "mpc", "cold", solver='method = "box"\nbackend = "osqp"\n')
    with pytest.raises(ProblemError, match=r"solver\.method") as exc:
        build(load_problem(path))
    assert "\n" not in str(exc.value) and "backend" in str(exc.value)


def test_certify_keeps_the_box_method_cold(tmp_path):
    # [certify] with method = "box" certifies the bound-row method (tests/test_certify_box.py): the
    # controller keeps it and starts cold
    path = box_problem(tmp_path, "mpc", "cold")
    path.write_text(path.read_text() + "\n[certify]\nsamples = 10\n")
    ctrl = build(load_problem(path)).controller
    assert ctrl.qp_method == "box" and ctrl.qp_start == "cold" and ctrl.to_ir().qp.hot_start is False


def test_a_law_without_qp_refuses_the_box_method(tmp_path):
    text = (ROOT / "problems" / "tank_ogpc.toml").read_text().replace('path = "../models/', f'path = "{ROOT}/models/')
    path = tmp_path / "p.toml"
    path.write_text(re.sub(r'^\[solver\]\n(backend = .*\n)?', "", text, flags=re.M) + '\n[solver]\nmethod = "box"\n')
    with pytest.raises(ProblemError, match=r"solver\.method"):
        build(load_problem(path))


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="no arm-none-eabi-gcc")
def test_box_float_tank_is_smaller_than_the_dual_one_on_the_m4(folders, tmp_path):
    from mpcgen.codegen.emit import render
    from mpcgen.codegen.measure import m4_footprint

    path, _ = folders["ogpc", "hot", "float"]
    ctrl = _controller(path)
    dual = _controller(box_problem(tmp_path, "ogpc", "hot", solver=""))
    sizes = {}
    for name, c in (("box", ctrl), ("dual", dual)):
        ir = c.to_ir()
        files = render(ir, "t", "float", "t", "t", "t", "")
        sizes[name] = m4_footprint("t", files, ir, "float")
    assert sizes["box"]["ram"] < sizes["dual"]["ram"]
