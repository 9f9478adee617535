"""Generated C: strict compilation, sanitizers, no heap, determinism, and equality with Python."""

import json
import shutil
import subprocess
import textwrap

import numpy as np
import pytest

from shipped import shipped_folder
from conftest import ROOT, require_tool
from cbuild import build_program
from mpcgen.folders import controller_metadata
from textcompare import generated_file_differences
from mpcgen.compiled import STRICT_FLAGS, CController, build_library
from mpcgen.reference import tolerance
from mpcgen.codegen import MEASURED_BEGIN, MEASURED_END, CodegenError, generate
from mpcgen.app.problem import build, load_problem
from mpcgen.qp.backends import make_solver
from mpcgen.app.scenario import run_problem
from mpcgen.app.sim import NonlinearPlant, simulate

SUPPORTED = ["tank_ogpc", "maglev_pd_step", "maglev_pd_random", "msd_lqr", "tank_ogpc_constrained", "maglev_mpc",
             "quadruple_tank_ogpc", "cstr_ogpc", "cartpole_mpc", "cartpole_lqr",
             "tank_clarke_constrained", "tank_clarke", "first_order_gpc", "first_order_stc"]
QP = ["tank_ogpc_constrained", "maglev_mpc", "tank_clarke_constrained", "quadruple_tank_ogpc", "cstr_ogpc", "cartpole_mpc"]
# maglev_mpc_certified (its generation runs the C 10^5 times) is checked in tests/test_codegen_certify.py
POLY = ["tank_clarke", "first_order_gpc", "first_order_stc"]
SELF_TUNING = ["first_order_stc"]


@pytest.fixture(scope="module", autouse=True)
def _cc():
    require_tool("cc")


@pytest.fixture(scope="module")
def generated():
    """Every shipped problem in both precisions, generated once per session (tests/shipped.py)."""
    return {(name, precision): shipped_folder(name, precision) for name in SUPPORTED
            for precision in ("double", "float")}


def _python_controller(name):
    """The Python reference of a shipped problem's C: QP controllers use mpcgen's own solver, started as the
    problem says (hot unless ``[solver] start = "cold"``, as with ``[certify]``)."""
    ctrl = build(load_problem(ROOT / "problems" / f"{name}.toml")).controller
    if hasattr(ctrl, "qp"):
        ctrl.solver = make_solver(ctrl.qp, "mpcgen", hot=ctrl.qp_start == "hot")
    return ctrl


def _random_inputs(ctrl_c, rng, scale):
    meas = rng.standard_normal(ctrl_c.nmeas) * scale
    r = rng.standard_normal(ctrl_c.nr) * scale
    return meas, r


class _Measurements:
    """Random measurements, or for a self-tuning controller the outputs of its own closed loop.

    An identifier fed outputs that its inputs do not drive estimates b_0 -> 0, so its law's
    K = A(1)/B(1) and the input grow without bound (|u| ~ 1e162 after 1,000 random samples) and the
    loop amplifies every rounding difference: Python against Python with theta(0) moved by one ulp
    differs as much as C against Python.  So each self-tuning controller drives its own copy of the
    design plant with the same random set points and equation noise (std 0.1).
    """

    def __init__(self, name, count, rng):
        self.rng = rng
        self.sysd = build(load_problem(ROOT / "problems" / f"{name}.toml")).sysd if name in SELF_TUNING else None
        self.x = [np.zeros(self.sysd.nx) for _ in range(count)] if self.sysd is not None else None

    def next(self, meas):
        """The measurement of each controller: ``meas`` (random) or its plant's output."""
        return [meas] * 2 if self.x is None else [self.sysd.C @ x for x in self.x]

    def advance(self, inputs):
        """Step every plant with its controller's input."""
        if self.x is not None:
            e = 0.1 * self.rng.standard_normal(self.sysd.nx)
            self.x = [self.sysd.A @ x + self.sysd.B @ np.atleast_1d(u) + e for x, u in zip(self.x, inputs)]


@pytest.mark.parametrize("name", SUPPORTED)
def test_repository_generated_folder_is_up_to_date(name, tmp_path):
    """generated/NAME in the repository equals a fresh generation: the same text, numbers to 1e-9
    relative (their last bits depend on the CPU kernel of the BLAS; see tests/textcompare.py)."""
    fresh = shipped_folder(name)
    committed = ROOT / "generated" / name
    files = sorted(p.relative_to(fresh) for p in fresh.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(committed) for p in committed.rglob("*")
                           if p.is_file() and p.suffix not in (".o", ".a", ".so") and not p.name.endswith("_demo"))
    for rel in files:
        a, b = (fresh / rel).read_text(), (committed / rel).read_text()
        if rel.name == "README.md":   # the stack section depends on the local compiler's version
            assert MEASURED_BEGIN in a and MEASURED_BEGIN in b
        diff = generated_file_differences(rel, a, b, MEASURED_BEGIN, MEASURED_END)
        assert diff is None, f"{name}/{rel} is stale: {diff}"


def test_generation_is_deterministic(tmp_path):
    a = generate(ROOT / "problems" / "tank_ogpc.toml", out=tmp_path / "a")
    b = generate(ROOT / "problems" / "tank_ogpc.toml", out=tmp_path / "b")
    for p in a.rglob("*"):
        if p.is_file():
            assert p.read_bytes() == (b / p.relative_to(a)).read_bytes()


@pytest.mark.parametrize("name", SUPPORTED)
def test_double_equals_python_on_random_inputs(generated, name):
    """1,000 random measurement/set-point sequences: the C step equals the Python step to 1e-12
    (max(1e-12, 10 eps cond(H)) for a QP controller: the verify rule of mpcgen.reference)."""
    c = CController(generated[name, "double"])
    py = (_python_controller(name))
    rng = np.random.default_rng(7)
    c.reset()
    if hasattr(py, "reset"):
        py.reset()
    worst = 0.0
    plants = _Measurements(name, 2, rng)
    for _ in range(1000):
        meas, r = _random_inputs(c, rng, 1.0)
        if not py.accepts_setpoints:
            r = np.zeros_like(r)                 # a law without a set-point gain refuses a set point (PD)
        m_py, m_c = plants.next(meas)
        u_py = py.step(m_py, r.reshape(c.N + 1, c.nt))
        u_c = c.step(m_c, r)
        plants.advance([u_py, u_c])
        assert c.status == 0
        if name in QP:
            assert c.qp_iterations == py.last_info["iterations"]
        worst = max(worst, np.max(np.abs(u_c - u_py)) / max(1.0, np.max(np.abs(u_py))))
    assert worst < tolerance((c.meta.get("qp") or {}).get("cond_H"), "double")


@pytest.mark.parametrize("name", SUPPORTED)
def test_float_within_1e4_of_double(generated, name):
    """Float within max(1e-4, 10 eps cond(H)) of double (the verify rule), except where the generator warns
    that float cannot resolve the QP (soft output bounds, or eps cond(H) > 1e-3): then the warning must be there."""
    d = CController(generated[name, "double"])
    f = CController(generated[name, "float"])
    if f.meta["warnings"]:
        assert any("float" in w for w in f.meta["warnings"])
        return
    rng = np.random.default_rng(3)
    worst = 0.0
    plants = _Measurements(name, 2, rng)
    for _ in range(1000):
        meas, r = _random_inputs(d, rng, 1.0)
        md, mf = plants.next(meas)
        ud, uf = d.step(md, r), f.step(mf, r)
        plants.advance([ud, uf])
        worst = max(worst, np.max(np.abs(uf - ud)) / max(1.0, np.max(np.abs(ud))))
    # the one rule of mpcgen.reference.tolerance: 1e-4, or 10 eps cond(H) where that is larger (the
    # cart-pole MPC's cond(H) = 4.5e3 allows 5.4e-3; it measures 1.2e-4)
    assert worst < tolerance((d.meta.get("qp") or {}).get("cond_H"), "float")


def test_closed_loop_nonlinear_maglev_c_equals_python(generated):
    """2,500 samples at 0.2 ms on the nonlinear maglev (frame step): C and Python loops agree to 1e-9."""
    built = build(load_problem(ROOT / "problems" / "maglev_pd_step.toml"))
    c = CController(generated["maglev_pd_step", "double"])
    a = run_problem(built, steps=2500)
    plant = NonlinearPlant(built.model, Ts=built.sysd.Ts, op=built.op)
    w = a.w - built.op.w
    b = simulate(plant, c, 2500, w=w)
    assert np.max(np.abs(a.u - b.u)) < 1e-9 * max(1.0, np.abs(a.u).max())
    assert np.max(np.abs(a.x - b.x)) < 1e-9


def test_closed_loop_tank_c_equals_python(generated):
    built = build(load_problem(ROOT / "problems" / "tank_ogpc.toml"))
    a = run_problem(built, steps=2000)
    built2 = build(load_problem(ROOT / "problems" / "tank_ogpc.toml"))
    c = CController(generated["tank_ogpc", "double"])
    from mpcgen.app.problem import signal_from_spec
    from mpcgen.app.sim import LinearPlant

    sim = built2.problem.simulation
    r, _ = signal_from_spec(sim.setpoint, 2000 + 31, 2.0, 1)
    du, _ = signal_from_spec(sim.input_disturbance, 2000, 2.0, 1)
    b = simulate(LinearPlant(built2.sysd), c, 2000, r=r, input_disturbance=du)
    assert np.max(np.abs(a.u - b.u)) < 1e-9


def test_closed_loop_tank_clarke_c_equals_python(generated):
    """Clarke's GPC on the tanks (set-point step, input disturbance): the C loop equals the Python loop to 1e-9."""
    from mpcgen.app.problem import signal_from_spec
    from mpcgen.app.sim import LinearPlant

    built = build(load_problem(ROOT / "problems" / "tank_clarke.toml"))
    a = run_problem(built, steps=2000)
    c = CController(generated["tank_clarke", "double"])
    sim = built.problem.simulation
    r, _ = signal_from_spec(sim.setpoint, 2000 + 31, 2.0, 1)
    du, _ = signal_from_spec(sim.input_disturbance, 2000, 2.0, 1)
    b = simulate(LinearPlant(built.sysd), c, 2000, r=r, input_disturbance=du)
    assert np.max(np.abs(a.u - b.u)) < 1e-9 * max(1.0, np.abs(a.u).max())
    assert np.max(np.abs(a.y - b.y)) < 1e-9
    assert abs(b.y[-1, 0] - 1.0) < 1e-6            # the integrator removed the disturbance's offset


def test_closed_loop_self_tuning_c_estimates_converge_as_python(generated):
    """Seed 001's self-tuning scenario over 2,000 samples (equation noise, feedback cut at 500: the law
    sees 0, the identifier y): the C loop equals the Python loop to 1e-9, estimates included, and they
    converge to the true a_1 = -0.9, b_0 = 0.8."""
    from mpcgen.app.problem import signal_from_spec
    from mpcgen.app.sim import LinearPlant
    from mpcgen.app.recorder import EstimateRecorder

    built = build(load_problem(ROOT / "problems" / "first_order_stc.toml"))
    py = EstimateRecorder.wrap(built)
    a = run_problem(built, steps=2000)
    c = EstimateRecorder(CController(generated["first_order_stc", "double"]))
    sim = built.problem.simulation
    r, _ = signal_from_spec(sim.setpoint, 2001, 1.0, 1)
    b = simulate(LinearPlant(built.sysd), c, 2000, r=r, feedback_cut=sim.feedback_cut,
                 process_noise_std=sim.process_noise_std, seed=sim.seed)
    assert np.max(np.abs(a.u - b.u)) < 1e-9 * max(1.0, np.abs(a.u).max())
    est_py, est_c = np.array(py.estimates), np.array(c.estimates)
    assert est_c.shape == (2000, 2) and np.max(np.abs(est_c - est_py)) < 1e-9
    assert np.allclose(est_c[0], [-0.72, 0.64])                       # from the nominal 0.8 x true ...
    for k in (499, 1999):                                            # ... to the true values
        assert abs(est_c[k, 0] + 0.9) < 0.03 and abs(est_c[k, 1] - 0.8) < 0.08


def test_self_tuning_general_horizons_c_equals_python(tmp_path):
    """N1 = 2, N2 = 15 > Nu = 2, alpha = 0.7, forgetting 0.98: the on-line design's Jacobi condition check,
    the elimination with pivoting, numpy's pairwise column sum and the Schur-Cohn test of a degree-2 T_cl
    equal the Python design in closed loop (each controller on its own plant, same noise) to 1e-12."""
    (tmp_path / "stc.toml").write_text(textwrap.dedent(f"""
        name = "stc_general"
        [model]
        path = "{ROOT / "models" / "first_order.py"}"
        [controller]
        type = "stc"
        N1 = 2
        N2 = 15
        Nu = 2
        lam = 1.0
        alpha = 0.7
        forgetting = 0.98
    """))
    built = build(load_problem(tmp_path / "stc.toml"))
    c = CController(generate(tmp_path / "stc.toml", out=tmp_path / "gen"))
    py, sysd = built.controller, built.sysd
    rng = np.random.default_rng(11)
    x = [np.zeros(sysd.nx), np.zeros(sysd.nx)]
    worst = 0.0
    for _ in range(1000):
        r = rng.standard_normal(1)
        u_py, u_c = py.step(sysd.C @ x[0], r), c.step(sysd.C @ x[1], r)[0]
        assert c.status == 0
        worst = max(worst, abs(u_c - u_py) / max(1.0, abs(u_py)))
        e = 0.1 * rng.standard_normal(sysd.nx)
        x = [sysd.A @ xi + sysd.B @ np.atleast_1d(u) + e for xi, u in zip(x, (u_py, u_c))]
    assert worst < 1e-12
    assert np.max(np.abs(c.theta - py.theta)) < 1e-12 and abs(py.theta[0] + 0.9) < 0.05


@pytest.mark.parametrize("name", POLY)
def test_polynomial_nan_input_keeps_the_state(generated, name):
    """NaN/Inf in y or r: NAME_ERR_INPUT, the last valid input, and the past (and estimate) untouched."""
    c = CController(generated[name, "double"])
    ref = CController(generated[name, "double"])
    rng = np.random.default_rng(1)
    for _ in range(5):
        meas, r = _random_inputs(c, rng, 0.5)
        u1 = c.step(meas, r)
        assert np.array_equal(u1, ref.step(meas, r))
    theta = c.theta if name in SELF_TUNING else None
    for bad in (np.nan, np.inf, -np.inf):
        assert np.array_equal(c.step([bad], r), u1) and c.status == 1
        assert np.array_equal(c.step(meas, np.full(c.nr, bad)), u1) and c.status == 1
    if theta is not None:
        assert np.array_equal(c.theta, theta)
    meas, r = _random_inputs(c, rng, 0.5)
    assert np.array_equal(c.step(meas, r), ref.step(meas, r)) and c.status == 0


@pytest.mark.parametrize("name", POLY)
@pytest.mark.parametrize("precision", ["double", "float"])
def test_polynomial_workspace_size_is_sizeof(generated, name, precision):
    """The README's workspace size (workspace_bytes) is the compiler's sizeof."""
    import ctypes

    from mpcgen.codegen.emit import workspace_bytes

    c = CController(generated[name, precision])
    size = getattr(c._lib, f"{c.prefix}_workspace_size")
    size.restype = ctypes.c_size_t
    expected = workspace_bytes(build(load_problem(ROOT / "problems" / f"{name}.toml")).controller.to_ir(), precision)
    assert size() == expected
    assert f"`{c.prefix}_workspace` {expected} bytes" in (generated[name, precision] / "README.md").read_text()


def test_nan_input_returns_error_and_last_input(generated):
    c = CController(generated["tank_ogpc", "double"])
    u1 = c.step([0.3], np.ones(31))
    assert c.status == 0
    for bad in (np.nan, np.inf, -np.inf):
        u = c.step([bad], np.ones(31))
        assert c.status == 1 and np.array_equal(u, u1)
        u = c.step([0.3], np.full(31, bad))
        assert c.status == 1 and np.array_equal(u, u1)
    # the state was not touched: the next valid step equals a controller that never saw the NaN
    ref = CController(generated["tank_ogpc", "double"])
    ref.step([0.3], np.ones(31))
    assert np.array_equal(c.step([0.2], np.ones(31)), ref.step([0.2], np.ones(31)))


def _objects(folder, tmp_path, flags=()):
    prefix = json.loads(controller_metadata(folder)[0].read_text())["prefix"]
    objs = []
    for src in sorted(p.name for p in (folder / "src").glob("*.c")):
        obj = tmp_path / (src[:-2] + ".o")
        subprocess.run(["cc", *STRICT_FLAGS, "-O2", *flags, "-c", "-I", str(folder / "include"), "-I",
                        str(folder / "src"), str(folder / "src" / src), "-o", str(obj)], check=True)
        objs.append(obj)
    return prefix, objs


@pytest.mark.parametrize("name", SUPPORTED)
def test_no_heap_no_stdio_in_the_controller(generated, name, tmp_path):
    require_tool("nm")
    _, objs = _objects(generated[name, "double"], tmp_path)
    undefined = subprocess.run(["nm", "-u", *map(str, objs)], capture_output=True, text=True).stdout
    for sym in ("malloc", "calloc", "realloc", "free", "printf", "fprintf", "puts"):
        assert f" {sym}\n" not in undefined and not undefined.strip().endswith(f" {sym}")
    for path in (generated[name, "double"] / "src").glob("*.c"):
        text = path.read_text()
        assert "#include <stdio.h>" not in text and "malloc" not in text


def test_two_controllers_link_into_one_binary(generated, tmp_path):
    main = tmp_path / "two.c"
    main.write_text(textwrap.dedent("""
        #include "tank_ogpc.h"
        #include "maglev_pd_step.h"
        int main(void) {
            tank_ogpc_workspace a; maglev_pd_step_workspace b;
            tank_ogpc_real ma[TANK_OGPC_NMEAS] = {0}, ra[TANK_OGPC_NR] = {0}, ua[TANK_OGPC_NU];
            maglev_pd_step_real mb[MAGLEV_PD_STEP_NMEAS] = {0}, rb[MAGLEV_PD_STEP_NR] = {0}, ub[MAGLEV_PD_STEP_NU];
            tank_ogpc_init(&a); maglev_pd_step_init(&b);
            return (int)tank_ogpc_step(&a, ma, ra, ua) + (int)maglev_pd_step_step(&b, mb, rb, ub);
        }
    """))
    objs = []
    incs = []
    for name in ("tank_ogpc", "maglev_pd_step"):
        folder = generated[name, "double"]
        _, o = _objects(folder, tmp_path)
        objs += o
        incs += ["-I", str(folder / "include")]
    exe = tmp_path / "two"
    subprocess.run(["cc", *STRICT_FLAGS, *incs, str(main), *map(str, objs), "-o", str(exe)], check=True)
    assert subprocess.run([str(exe)]).returncode == 0


FUZZ = r"""
#include <stdio.h>
#include "pfx.h"
static unsigned long long s = 88172645463325252ULL;
static double rnd(void) { s ^= s << 13; s ^= s >> 7; s ^= s << 17; return (double)(s >> 11) / 9007199254740992.0; }
static pfx_real pick(void) {
    volatile double zero = 0.0;
    double k = rnd();
    if (k < 0.02) return (pfx_real)(zero / zero);      /* NaN */
    if (k < 0.04) return (pfx_real)(1.0 / zero);       /* +Inf */
    if (k < 0.06) return (pfx_real)(-1.0 / zero);      /* -Inf */
    if (k < 0.10) return (pfx_real)((rnd() - 0.5) * 1e30);
    return (pfx_real)((rnd() - 0.5) * 10.0);
}
int main(void) {
    pfx_workspace ws; pfx_real m[PFX_NMEAS], r[PFX_NR], u[PFX_NU];
    long n, bad = 0; int i;
    pfx_init(&ws);
    for (n = 0; n < 100000; ++n) {
        for (i = 0; i < PFX_NMEAS; ++i) m[i] = pick();
        for (i = 0; i < PFX_NR; ++i) r[i] = pick();
        if (n % 1000 == 0) pfx_reset(&ws, 0);
        if (pfx_step(&ws, m, r, u) != PFX_OK) ++bad;
    }
    printf("%ld\n", bad);
    return 0;
}
"""


@pytest.mark.parametrize("name", SUPPORTED)
def test_fuzz_under_asan_ubsan(generated, name, tmp_path):
    """1e5 random and adversarial inputs (NaN, Inf, 1e30) under -fsanitize=address,undefined: no report."""
    folder = generated[name, "double"]
    prefix = name
    src = tmp_path / "fuzz.c"
    src.write_text(FUZZ.replace("PFX_", prefix.upper() + "_").replace("pfx", prefix))
    exe = tmp_path / "fuzz"
    san = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "-O1"]
    build_program(folder, [src], exe, ["-Wall", "-Wextra", *san])
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == ""
    assert int(res.stdout) > 10_000          # the bad inputs were rejected with the error status


@pytest.mark.parametrize("name", SUPPORTED)
def test_demo_builds_with_make_and_runs_under_sanitizers(generated, name, tmp_path):
    require_tool("make")
    work = tmp_path / name
    shutil.copytree(generated[name, "double"], work)
    flags = "-std=c99 -O1 -g -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal -fsanitize=address,undefined"
    res = subprocess.run(["make", "-s", "run", f"CFLAGS={flags}", "LDFLAGS=-fsanitize=address,undefined"],
                         cwd=work, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 60 and lines[0].startswith("0 ")


def test_refuses_foreign_folder_and_bad_prefix(tmp_path):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(CodegenError, match="was not made by mpcgen"):
        generate(ROOT / "problems" / "tank_ogpc.toml", out=foreign)
    assert (foreign / "notes.txt").read_text() == "keep me"
    with pytest.raises(CodegenError, match="prefix 'int' is a C or Python keyword"):
        generate(ROOT / "problems" / "tank_ogpc.toml", out=tmp_path / "x", prefix="int")
    clip = (ROOT / "problems" / "tank_ogpc_constrained.toml").read_text().replace(
        'limit_handling = "qp"', 'limit_handling = "clip"').replace(
        'path = "../models/two_tank.py"', f'path = "{ROOT / "models" / "two_tank.py"}"')
    (tmp_path / "clip.toml").write_text(clip)
    with pytest.raises(CodegenError, match="does not support the SaturatedOGPC controller"):
        generate(tmp_path / "clip.toml", out=tmp_path / "y")
    assert not (tmp_path / "y").exists()


def test_regeneration_replaces_an_mpcgen_folder(tmp_path):
    out = generate(ROOT / "problems" / "tank_ogpc.toml", out=tmp_path / "t")
    (out / "src" / "tank_ogpc.c").write_text("garbage")
    generate(ROOT / "problems" / "tank_ogpc.toml", out=out)
    assert "garbage" not in (out / "src" / "tank_ogpc.c").read_text()
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())   # no temporary folders left


def test_cli_generate(tmp_path):
    import sys
    res = subprocess.run([sys.executable, "-m", "mpcgen", "generate", "problems/tank_ogpc.toml", "-o",
                          str(tmp_path / "g"), "--precision", "float", "--prefix", "tank"], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    text = (tmp_path / "g" / "include" / "tank_config.h").read_text()
    assert "typedef float tank_real;" in text
    data = (tmp_path / "g" / "src" / "tank_data.c").read_text()
    assert "f," in data or "f\n" in data
    build_library(tmp_path / "g")
