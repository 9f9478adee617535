"""The generated QP controllers: the C solver against mpcgen.qp (values and iteration counts),
variants of the constraints, bound setters, fallbacks, closed loops on the nonlinear plants,
and fuzzing with bounds flipped by the setters under ASan/UBSan."""

import json
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from shipped import shipped_folder
from conftest import ROOT, require_tool
from cbuild import build_program
from mpcgen.folders import controller_metadata
from mpcgen.reference import tolerance
from mpcgen.compiled import STRICT_FLAGS, CController, build_library
from mpcgen.codegen import generate
from mpcgen.app.problem import build, load_problem
from mpcgen.qp.backends import make_solver
from mpcgen.app.scenario import run_problem

QP = ["tank_ogpc_constrained", "maglev_mpc", "tank_clarke_constrained", "quadruple_tank_ogpc", "cstr_ogpc"]

# Variants that the shipped problems do not cover: rate bounds, soft output bounds, Nu < N,
# state feedback with the integrator, MPC with rate and output bounds.
VARIANTS = {
    "ogpc_rate": ("tank_ogpc_constrained", {
        "[controller]": 'Nu = 10\n',
        "[constraints]": 'du_min = -0.05\ndu_max = 0.05\n'}),
    "ogpc_rate_soft": ("tank_ogpc_constrained", {
        "[controller]": 'Nu = 10\n',
        "[constraints]": 'du_min = -0.05\ndu_max = 0.05\ny_max = 1.02\n'}),
    "mpc_rate_soft": ("maglev_mpc", {
        "[constraints]": 'du_min = -2.0\ndu_max = 2.0\ny_max = 5e-4\ny_min = -5e-4\n'}),
}


@pytest.fixture(scope="module", autouse=True)
def _cc():
    require_tool("cc")


def _variant_file(tmp, name):
    base, edits = VARIANTS[name]
    text = (ROOT / "problems" / f"{base}.toml").read_text()
    text = re.sub(r'^name = ".*"$', f'name = "{name}"', text, flags=re.M)
    for section, lines in edits.items():
        text = text.replace(section + "\n", section + "\n" + lines, 1)
    path = tmp / "problems" / f"{name}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace('path = "../models/', f'path = "{ROOT}/models/'))
    return path


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("qp")
    out = {}
    for name in QP:
        out[name] = ROOT / "problems" / f"{name}.toml", {prec: shipped_folder(name, prec) for prec in ("double", "float")}
    for name in VARIANTS:
        path = _variant_file(tmp, name)
        out[name] = path, {prec: generate(path, out=tmp / f"{name}_{prec}", precision=prec)
                           for prec in ("double", "float")}
    return out


def _reference(path):
    ctrl = build(load_problem(path)).controller
    ctrl.solver = make_solver(ctrl.qp, "mpcgen")
    return ctrl


def _random_parameters(qp, rng, k):
    """Random p around the operating regimes: mostly moderate, some large (many active bounds)."""
    scale = 3.0 if k % 3 else 0.3
    return rng.standard_normal(qp.np) * scale


ALL = QP + list(VARIANTS)


@pytest.mark.parametrize("name", ALL)
def test_solve_qp_equals_reference_with_same_iterations(folders, name):
    """1,000 cold and 1,000 hot-started random parameters: z to 1e-12 (the verify rule
    max(1e-12, 10 eps cond(H)) of mpcgen.reference), identical iteration counts."""
    path, f = folders[name]
    c = CController(f["double"])
    ref = _reference(path)
    rng = np.random.default_rng(11)
    worst, active_seen, p = 0.0, 0, None
    for k in range(2000):
        cold = k < 1000
        p = _random_parameters(ref.qp, rng, k) if cold or k % 40 == 0 else p + 0.05 * rng.standard_normal(p.size)
        if cold:
            c.qp_forget()
            ref.solver.forget()
        z, status, its = c.solve_qp(p)
        z_py, info = ref.solve_qp(p)
        assert status == 0 and info["solved"]
        assert its == info["iterations"], (k, its, info)
        active_seen += info["active"] > 0
        worst = max(worst, np.max(np.abs(z - z_py)) / max(1.0, np.max(np.abs(z_py))))
    assert worst < tolerance((c.meta.get("qp") or {}).get("cond_H"), "double")
    assert active_seen > 500          # the constraints matter in most samples


SOFT = ["ogpc_rate_soft", "mpc_rate_soft"]


@pytest.mark.parametrize("name", [n for n in ALL if n not in SOFT])
def test_float_solve_qp_within_1e4_of_double(folders, name):
    """Float within 1e-4 of double, except where the generator warns that float cannot resolve the QP."""
    path, f = folders[name]
    d, s = CController(f["double"]), CController(f["float"])
    if s.meta["warnings"]:
        assert any("float" in w for w in s.meta["warnings"])
        return
    ref = _reference(path)
    rng = np.random.default_rng(5)
    worst = 0.0
    for k in range(1000):
        p = _random_parameters(ref.qp, rng, k).astype(np.float32).astype(float)
        zd, sd, _ = d.solve_qp(p)
        zf, sf, _ = s.solve_qp(p)
        assert sd == 0 and sf == 0
        worst = max(worst, np.max(np.abs(zf - zd)) / max(1.0, np.max(np.abs(zd))))
    assert worst < 1e-4


def test_float_with_an_ill_conditioned_hessian_is_flagged(tmp_path):
    """lambda = 1e-7 on the tank makes cond(H) too large for float: the generation says so (README, JSON,
    CLI).  The soft output bounds' slack is scaled so that they do not (mpcgen.qp.dense.soft_slack_terms)."""
    text = (ROOT / "problems" / "tank_ogpc_constrained.toml").read_text().replace("lam = 0.1", "lam = 1e-7")
    path = tmp_path / "tank_ill.toml"
    path.write_text(text.replace('path = "../models/', f'path = "{ROOT}/models/'))
    cond = np.linalg.cond(build(load_problem(path)).controller.qp.H)
    assert cond * np.finfo(np.float32).eps > 1e-3
    res = subprocess.run([sys.executable, "-m", "mpcgen", "generate", str(path), "-o", str(tmp_path / "f"),
                          "--precision", "float"], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0 and "warning: the QP Hessian has condition number" in res.stderr
    meta = json.loads(controller_metadata((tmp_path / "f"))[0].read_text())
    assert len(meta["warnings"]) == 1 and f"condition number {cond:.3g}" in meta["warnings"][0]
    assert "## Warnings" in (tmp_path / "f" / "README.md").read_text()
    double = generate(path, out=tmp_path / "d")
    assert json.loads(controller_metadata(double)[0].read_text())["warnings"] == []


@pytest.mark.parametrize("name", SOFT)
def test_float_with_soft_output_bounds_is_flagged(folders, name):
    """Soft output bounds in float get a warning (multipliers ~1e8); cond(H) itself is fine after the
    slack scaling, so that warning is not given."""
    path, f = folders[name]
    assert np.linalg.cond(build(load_problem(path)).controller.qp.H) < 1e4
    meta = json.loads(controller_metadata(f["float"])[0].read_text())
    assert len(meta["warnings"]) == 1 and meta["warnings"][0].startswith("soft output bounds in float")
    assert json.loads(controller_metadata(f["double"])[0].read_text())["warnings"] == []


@pytest.mark.parametrize("name", list(VARIANTS))
def test_variant_steps_equal_python(folders, name):
    """The whole step (observer, integrator, QP with rate/soft bounds, clamp) equals Python to 1e-12."""
    path, f = folders[name]
    c = CController(f["double"])
    py = (_reference(path))
    py.reset()
    rng = np.random.default_rng(2)
    worst, differ = 0.0, 0
    for _ in range(1000):
        meas = rng.standard_normal(c.nmeas) * (1e-3 if "mpc" in name else 1.0)
        r = rng.standard_normal(c.nr) * (1e-3 if "mpc" in name else 1.0)
        u_py = py.step(meas, r.reshape(c.N + 1, c.ny))
        u_c = c.step(meas, r)
        assert c.status == 0
        differ += c.qp_iterations != py.last_info["iterations"]
        worst = max(worst, np.max(np.abs(u_c - u_py)) / max(1.0, np.max(np.abs(u_py))))
    if name in SOFT:
        # soft output bounds: the slack row and its output row meet at the exact-penalty boundary,
        # where a violation of the size of the tolerance decides between "done" and one more
        # (tiny) step; the two summation orders may decide differently in a few samples
        assert differ <= 10 and worst < 1e-9, (differ, worst)
    else:
        assert differ == 0 and worst < 1e-12, (differ, worst)


def test_setters_equal_a_python_controller_built_with_those_bounds(folders, tmp_path):
    path, f = folders["ogpc_rate_soft"]
    c = CController(f["double"])
    assert c.set_bounds("u", [0.1], [0.6]) == 0
    assert c.set_bounds("du", [-0.02], [0.03]) == 0
    assert c.set_bounds("y", [-np.inf], [0.9]) == 0
    text = path.read_text()
    text = text.replace("u_min = 0.0", "u_min = 0.1").replace("u_max = 0.8", "u_max = 0.6")
    text = text.replace("du_min = -0.05", "du_min = -0.02").replace("du_max = 0.05", "du_max = 0.03")
    text = text.replace("y_max = 1.02", "y_max = 0.9")
    changed = path.parent / "changed.toml"
    changed.write_text(text)
    py = (_reference(changed))
    py.reset()
    rng = np.random.default_rng(4)
    for _ in range(300):
        meas, r = rng.standard_normal(c.nmeas), rng.standard_normal(c.nr)
        u_py = py.step(meas, r.reshape(c.N + 1, c.ny))
        u_c = c.step(meas, r)
        assert 0.1 - 1e-15 <= u_c[0] <= 0.6 + 1e-15
        assert np.max(np.abs(u_c - u_py)) < 1e-12 and c.qp_iterations == py.last_info["iterations"]


def test_setters_reject_bad_bounds_and_change_nothing(folders):
    _, f = folders["ogpc_rate_soft"]
    c, ref = CController(f["double"]), CController(f["double"])
    for bad in ([[0.7], [0.2]], [[np.nan], [1.0]], [[np.inf], [np.inf]], [[-np.inf], [-np.inf]]):
        assert c.set_bounds("u", *bad) == 4
    for bad in ([[0.01], [0.05]], [[-0.05], [-0.01]], [[np.nan], [0.1]]):
        assert c.set_bounds("du", *bad) == 4
    assert c.set_bounds("y", [0.0], [1.0]) == 4          # the problem has no y_min rows
    assert c.set_bounds("y", [-np.inf], [np.nan]) == 4
    rng = np.random.default_rng(0)
    for _ in range(50):
        meas, r = rng.standard_normal(c.nmeas), rng.standard_normal(c.nr)
        assert np.array_equal(c.step(meas, r), ref.step(meas, r))


@pytest.mark.parametrize("name", ["tank_ogpc_constrained", "ogpc_rate", "tank_clarke_constrained"])
def test_iteration_cap_gives_status_and_the_clamped_fallback(folders, name, tmp_path):
    """Built with -DNAME_QP_MAX_ITER=1: status MAX_ITER and the Python fallback (the unconstrained
    minimiser within the first move's rate bounds, then the amplitude bounds)."""
    path, f = folders[name]
    prefix = controller_metadata(f["double"])[0].stem
    lib = build_library(f["double"], out_dir=tmp_path, extra_flags=[f"-D{prefix.upper()}_QP_MAX_ITER=1"])
    c = CController(f["double"], lib=lib)
    py = (_reference(path))
    py.reset()
    py.solver.ws.max_iter_default = 1
    cons = _reference(path).qp.constraints
    capped, u_prev = 0, np.zeros(c.nu)
    for k in range(60):
        r = np.full(c.nr, 1.0 if k > 5 else 0.0)
        meas = np.full(c.nmeas, 0.3 * np.sin(0.2 * k))
        u_py = py.step(meas, r.reshape(c.N + 1, c.ny))
        u_c = c.step(meas, r)
        capped += c.status == 2
        assert c.status in (0, 2)
        assert (c.status == 2) == (py.last_info["status"] == "max_iter")
        assert np.max(np.abs(u_c - u_py)) < 1e-12 and 0.0 <= u_c[0] <= 0.8
        if c.status == 2 and cons.du_max is not None:   # the rate bounds hold unless amplitude overrides
            du = u_c - u_prev
            assert np.all(du <= cons.du_max + 1e-12) or np.isclose(u_c[0], 0.0) or np.isclose(u_c[0], 0.8)
        u_prev = u_c
    assert capped > 5


def _c_loop(path, folder, steps):
    built = build(load_problem(path))
    built.controller = CController(folder)
    return run_problem(built, steps=steps)


def _py_loop(path, steps):
    built = build(load_problem(path))
    built.controller.solver = make_solver(built.controller.qp, "mpcgen")
    return run_problem(built, steps=steps)


@pytest.mark.parametrize("name, steps, nonlinear", [("maglev_mpc", 2000, True), ("tank_ogpc_constrained", 2000, True),
                                                    ("tank_clarke_constrained", 2000, False)])
def test_closed_loop_c_equals_python(folders, name, steps, nonlinear, tmp_path):
    """Software in the loop: the nonlinear CasADi plant (maglev at 1 ms, the Torricelli tanks) with the
    C controller equals the loop with the Python controller to 1e-9, bounds active on the way."""
    path, f = folders[name]
    if name == "tank_ogpc_constrained":     # the scenario on the nonlinear tanks
        text = path.read_text().replace('path = "../models/two_tank.py"',
                                        f'path = "{ROOT}/models/two_tank.py:make_torricelli_model"')
        text = text.replace("[simulation]\n", '[simulation]\nplant = "nonlinear"\n')
        path = tmp_path / "tank_nl.toml"
        path.write_text(text)
        folder = generate(path, out=tmp_path / "tank_nl")
    else:
        folder = f["double"]
    a = _py_loop(path, steps)
    b = _c_loop(path, folder, steps)
    assert np.max(np.abs(a.u - b.u)) < 1e-9 * max(1.0, np.abs(a.u).max())
    assert np.max(np.abs(a.y - b.y)) < 1e-9 * max(1.0, np.abs(a.y).max())
    built = build(load_problem(path))
    cons = built.controller.qp.constraints
    u_dev = a.u[:, 0] - (built.op.u[0] if nonlinear else 0.0)      # the bounds are on the deviation
    at_bound = np.isclose(u_dev, cons.u_max[0]) | np.isclose(u_dev, cons.u_min[0])
    assert at_bound.sum() >= 3, "the scenario should drive the input into its bounds"
    if nonlinear:
        assert build(load_problem(path)).problem.simulation.plant == "nonlinear"


FUZZ = r"""
#include <stdio.h>
#include "pfx.h"
static unsigned long long s = 88172645463325252ULL;
static double rnd(void) { s ^= s << 13; s ^= s >> 7; s ^= s << 17; return (double)(s >> 11) / 9007199254740992.0; }
static pfx_real pick(double scale) {
    volatile double zero = 0.0;
    double k = rnd();
    if (k < 0.01) return (pfx_real)(zero / zero);
    if (k < 0.02) return (pfx_real)(1.0 / zero);
    if (k < 0.03) return (pfx_real)(-1.0 / zero);
    if (k < 0.05) return (pfx_real)((rnd() - 0.5) * 1e30);
    if (k < 0.06) return (pfx_real)((rnd() - 0.5) * 1e300);
    return (pfx_real)((rnd() - 0.5) * scale);
}
int main(void) {
    pfx_workspace ws; pfx_real m[PFX_NMEAS], r[PFX_NR], u[PFX_NU], p[PFX_NP], z[PFX_NZ], lo[8], hi[8];
    long n, counts[8] = {0}; int i, st;
    pfx_init(&ws);
    for (n = 0; n < 100000; ++n) {
        double scale = n % 7 == 0 ? 100.0 : 2.0;
        for (i = 0; i < PFX_NMEAS; ++i) m[i] = pick(scale);
        for (i = 0; i < PFX_NR; ++i) r[i] = pick(scale);
        if (n % 97 == 0) {                 /* bounds, flipped or NaN half of the time */
            for (i = 0; i < PFX_NU; ++i) {
                lo[i] = pick(2.0); hi[i] = rnd() < 0.5 ? lo[i] - (pfx_real)rnd() : lo[i] + (pfx_real)rnd();
            }
            st = (int)SET_U(&ws, lo, hi);
            ++counts[st & 7];
        }
        if (n % 1000 == 0) pfx_reset(&ws, 0);
        if (n % 13 == 0) pfx_qp_forget(&ws);
        st = (int)pfx_step(&ws, m, r, u);
        ++counts[st & 7];
        for (i = 0; i < PFX_NU; ++i) if (u[i] != u[i]) { printf("nan output\n"); return 1; }
        if (n % 11 == 0) {
            for (i = 0; i < PFX_NP; ++i) p[i] = pick(scale);
            st = (int)pfx_solve_qp(&ws, p, z);
            ++counts[st & 7];
        }
    }
    for (i = 0; i < 6; ++i) printf("%ld ", counts[i]);
    printf("\n");
    return 0;
}
"""


@pytest.mark.parametrize("name", ["tank_ogpc_constrained", "mpc_rate_soft", "tank_clarke_constrained"])
def test_fuzz_with_setters_under_asan_ubsan(folders, name, tmp_path):
    """1e5 steps with NaN, Inf, 1e30 and 1e300 inputs, random QP parameters, and bounds flipped or
    NaN through the setter, under -fsanitize=address,undefined: no report, no NaN output."""
    _, f = folders[name]
    folder = f["double"]
    prefix = controller_metadata(folder)[0].stem
    src = tmp_path / "fuzz.c"
    src.write_text(FUZZ.replace("SET_U", f"{prefix}_set_u_bounds").replace("PFX_", prefix.upper() + "_")
                   .replace("pfx", prefix))
    exe = tmp_path / "fuzz"
    san = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "-O1"]
    build_program(folder, [src], exe, ["-Wall", "-Wextra", *san])
    res = subprocess.run([str(exe)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0 and res.stderr == "", res.stdout + res.stderr
    counts = [int(v) for v in res.stdout.split()]
    # ok, bad input, rejected bounds.  The tank's optimal GPC: a 1e30 state winds its integrator up to
    # ~1e30 (finite, so no reset) until the reset every 1000 steps; its QP's first move then carries
    # J~ sigma ~ 1e30 while the later moves carry the disturbance estimate w (issue 22), and it reports
    # numeric (the fallback input) in about 35,000 of the steps where it used to report ok (38,156 ok then)
    ok_min = 4_000 if name == "tank_ogpc_constrained" else 10_000
    assert counts[0] > ok_min and counts[1] > 1_000 and counts[4] > 100


SOLVER_FILES = ("mpcgen_qp.c", "mpcgen_qp.h", "mpcgen_qp_config.h")


def test_solver_source_is_the_same_in_every_folder_of_a_precision(folders):
    """The QP solver is shipped, not generated: src/mpcgen_qp.c and mpcgen_qp.h are the package's files, and with
    the configuration header they are byte-identical in every QP folder of one precision."""
    from mpcgen.codegen.qp_data import SOLVER_SOURCES

    shipped = {p.name: p.read_bytes() for p in SOLVER_SOURCES}
    by_precision = {}
    for name in ALL:
        for prec, folder in folders[name][1].items():
            texts = {f: (folder / "src" / f).read_bytes() for f in SOLVER_FILES}
            assert {f: texts[f] for f in shipped} == shipped, name
            assert by_precision.setdefault(prec, texts) == texts, (name, prec)
            assert not list((folder / "include").glob("*qp*")), "the solver's header is not public"
    assert by_precision["double"]["mpcgen_qp.c"] == by_precision["float"]["mpcgen_qp.c"]
    assert by_precision["double"]["mpcgen_qp_config.h"] != by_precision["float"]["mpcgen_qp_config.h"]


TWO_QP_MAIN = r"""
#include <stdio.h>
#include "tank_ogpc_constrained.h"
#include "maglev_mpc.h"
int main(void) {
    static tank_ogpc_constrained_workspace a;
    static maglev_mpc_workspace b;
    tank_ogpc_constrained_real ma[TANK_OGPC_CONSTRAINED_NMEAS], ra[TANK_OGPC_CONSTRAINED_NR], ua[TANK_OGPC_CONSTRAINED_NU];
    maglev_mpc_real mb[MAGLEV_MPC_NMEAS], rb[MAGLEV_MPC_NR], ub[MAGLEV_MPC_NU];
    int k, i, bad = 0;
    tank_ogpc_constrained_init(&a);
    maglev_mpc_init(&b);
    for (k = 0; k < 20; ++k) {
        for (i = 0; i < TANK_OGPC_CONSTRAINED_NMEAS; ++i) ma[i] = (tank_ogpc_constrained_real)(0.1 * k - 0.5 * i);
        for (i = 0; i < TANK_OGPC_CONSTRAINED_NR; ++i) ra[i] = (tank_ogpc_constrained_real)1;
        for (i = 0; i < MAGLEV_MPC_NMEAS; ++i) mb[i] = (maglev_mpc_real)(1e-4 * (k % 7) - 2e-4 * i);
        for (i = 0; i < MAGLEV_MPC_NR; ++i) rb[i] = (maglev_mpc_real)(k > 5 ? 1e-4 : 0.0);
        bad += tank_ogpc_constrained_step(&a, ma, ra, ua) != TANK_OGPC_CONSTRAINED_OK;
        bad += maglev_mpc_step(&b, mb, rb, ub) != MAGLEV_MPC_OK;
        printf("%.17g %d %.17g %d\n", (double)ua[0], tank_ogpc_constrained_qp_iterations(&a), (double)ub[0],
               maglev_mpc_qp_iterations(&b));
    }
    return bad;
}
"""


def _two_qp_loops(steps=20):
    """The Python references of the program above: (u, iterations) of each controller per sample."""
    tank, mag = _reference(ROOT / "problems" / "tank_ogpc_constrained.toml"), _reference(ROOT / "problems" / "maglev_mpc.toml")
    rows = []
    for k in range(steps):
        ua = tank.step(np.array([0.1 * k - 0.5 * i for i in range(tank.nmeas)]), 1.0)[0]
        ia = tank.last_info["iterations"]
        mb = np.array([1e-4 * (k % 7) - 2e-4 * i for i in range(mag.nmeas)])
        ub = mag.step(mb, 1e-4 if k > 5 else 0.0)[0]
        rows.append((ua, ia, ub, mag.last_info["iterations"]))
    return rows


@pytest.mark.parametrize("precisions", [("double", "double"), ("double", "float")])
def test_two_qp_controllers_link_into_one_binary_with_one_solver(folders, precisions, tmp_path):
    """tank_ogpc_constrained and maglev_mpc (different prefixes) in one program that calls both: each
    controller's own sources, and the solver compiled once per precision (one copy of mpcgen_qp_solve_d
    serves both double controllers; a float one brings mpcgen_qp_solve_f).  Both equal their Python
    references, iterations included."""
    require_tool("nm")
    main = tmp_path / "two.c"
    main.write_text(TWO_QP_MAIN)
    objs, incs, solver_objs = [], [], {}
    for name, prec in zip(("tank_ogpc_constrained", "maglev_mpc"), precisions):
        folder = folders[name][1][prec]
        incs += ["-I", str(folder / "include")]
        for src in sorted((folder / "src").glob("*.c")):
            if src.name == "mpcgen_qp.c":
                if prec in solver_objs:
                    continue                      # the solver of this precision is compiled once
                solver_objs[prec] = obj = tmp_path / f"mpcgen_qp_{prec}.o"
            else:
                obj = tmp_path / (src.stem + ".o")
            subprocess.run(["cc", *STRICT_FLAGS, "-O2", "-c", "-I", str(folder / "include"), "-I", str(folder / "src"),
                            str(src), "-o", str(obj)], check=True)
            objs.append(obj)
    exe = tmp_path / "two"
    subprocess.run(["cc", *STRICT_FLAGS, *incs, str(main), *map(str, objs), "-o", str(exe), "-lm"], check=True)
    defined = subprocess.run(["nm", "--defined-only", str(exe)], capture_output=True, text=True).stdout
    assert len(re.findall(r" T mpcgen_qp_solve_d$", defined, flags=re.M)) == 1
    assert len(re.findall(r" T mpcgen_qp_solve_f$", defined, flags=re.M)) == (1 if "float" in precisions else 0)
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    got = [line.split() for line in res.stdout.strip().splitlines()]
    tol = [1e-12 if p == "double" else 1e-4 for p in precisions]
    for (ua, ia, ub, ib), row in zip(_two_qp_loops(), got):
        assert abs(float(row[0]) - ua) <= tol[0] * max(1.0, abs(ua)) and int(row[1]) == ia
        assert abs(float(row[2]) - ub) <= tol[1] * max(1.0, abs(ub))
        if precisions[1] == "double":
            assert int(row[3]) == ib


@pytest.mark.parametrize("name", QP + ["tank_ogpc", "maglev_pd_step"])
@pytest.mark.parametrize("precision", ["double", "float"])
def test_readme_workspace_size_is_sizeof(name, precision, tmp_path):
    """The workspace size the README states (computed with the header's padding) is the compiler's sizeof."""
    import ctypes

    from mpcgen.codegen.emit import workspace_bytes

    folder = generate(ROOT / "problems" / f"{name}.toml", out=tmp_path / name, precision=precision)
    c = CController(folder)
    size = getattr(c._lib, f"{c.prefix}_workspace_size")
    size.restype = ctypes.c_size_t
    expected = workspace_bytes(build(load_problem(ROOT / "problems" / f"{name}.toml")).controller.to_ir(), precision)
    assert size() == expected
    assert f"`{c.prefix}_workspace` {expected} bytes" in (folder / "README.md").read_text()


@pytest.mark.parametrize("m, N, seed", [(1, 8, 0), (2, 8, 1), (2, 15, 2), (1, 15, 3)])
def test_random_mimo_mpc_with_rate_bounds_c_equals_reference(m, N, seed, tmp_path):
    """Random stable 4-state plants (m inputs) under MPC with amplitude and rate bounds: the generated
    solver takes the Python reference's iterations and agrees to 1e-12 on 300 cold and 300 hot QPs."""
    from mpcgen.bench.scaling import make_instance, write_problem_files

    inst = make_instance(m, N, seed, steps=5)
    path = write_problem_files(inst, tmp_path)
    rate = ", ".join(repr(0.3 * float(b)) for b in inst.bound)
    text = path.read_text().replace("[constraints]\n", f"[constraints]\ndu_min = [{', '.join('-' + v for v in rate.split(', '))}]\n"
                                    f"du_max = [{rate}]\n")
    path.write_text(text)
    c = CController(generate(path, out=tmp_path / "gen"))
    ref = _reference(path)
    assert ref.qp.nc == 2 * N * m and ref.qp.nz == N * m
    rng = np.random.default_rng(seed)
    worst, active, p = 0.0, 0, None
    for k in range(600):
        cold = k < 300
        p = rng.standard_normal(ref.qp.np) * 2.0 if cold or k % 30 == 0 else p + 0.05 * rng.standard_normal(p.size)
        if cold:
            c.qp_forget()
            ref.solver.forget()
        z, status, its = c.solve_qp(p)
        z_py, info = ref.solve_qp(p)
        assert status == 0 and info["solved"] and its == info["iterations"], (k, status, its, info)
        active += info["active"] > 0
        worst = max(worst, np.max(np.abs(z - z_py)) / max(1.0, np.max(np.abs(z_py))))
    assert worst < 1e-12 and active > 100
