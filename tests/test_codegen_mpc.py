"""The generated linear MPC: offset-free output feedback (the steady-state Kalman filter of the augmented
disturbance model, the steady-state target in closed form and as a QP under the input bounds), hard and
soft output and state bounds over a window, move blocking, the infeasible hard problem's status and
safe input; C against the Python reference (mpcgen.reference.compare), in closed loop on the linear and
the nonlinear plant, under ASan/UBSan and on a Cortex-M4 under QEMU."""

import json
import subprocess

import numpy as np
import pytest

from conftest import MODELS, require_tool
from cbuild import build_program
import mpcgen
from mpcgen.app.sim import LinearPlant, NonlinearPlant, simulate
from mpcgen.compiled import CController, build_library
from mpcgen.codegen import generate
from mpcgen.codegen.ir import workspace_bytes
from mpcgen.control.mpc import MPC, MPCEstimator
from mpcgen.qp.rows import Constraints
from mpcgen.reference import compare


@pytest.fixture(scope="module", autouse=True)
def _cc():
    require_tool("cc")


def _maglev():
    model = mpcgen.load_model(MODELS / "maglev.py")
    op = model.equilibrium()
    return model, op, model.linearize(op).discretize(1e-3)


def _quadruple():
    model = mpcgen.load_model(MODELS / "quadruple_tank.py")
    op = model.equilibrium()
    return model, op, model.linearize(op).discretize(5.0)


def _random_plant(seed, nx=3, m=1):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((nx, nx))
    A *= rng.uniform(0.5, 0.95) / max(abs(np.linalg.eigvals(A)))
    return mpcgen.DiscreteLTI(A, rng.standard_normal((nx, m)), rng.standard_normal((m, nx)), Ts=1.0)


def _controllers():
    _, _, mag = _maglev()
    _, _, qt = _quadruple()
    box = dict(u_min=[-1.0, -1.0], u_max=[0.5, 0.5], du_min=-0.3, du_max=0.3)
    return {
        # the maglev from the plate gap alone, input and output disturbance models, the amplifier limit
        "mag_in": MPC(mag, 20, Qy=1e8, R=1e-2, estimator=MPCEstimator("input", meas_cov=1e-12),
                      constraints=Constraints(u_min=-8.0, u_max=8.0)),
        "mag_out": MPC(mag, 20, Qy=1e8, R=1e-2, estimator=MPCEstimator("output", meas_cov=1e-10),
                       constraints=Constraints(u_min=-8.0, u_max=8.0)),
        "mag_free": MPC(mag, 20, Qy=1e8, R=1e-2, estimator=MPCEstimator("input", meas_cov=1e-10)),
        # the 2x2 tanks: input box + rate + hard output bound + hard state bound over a window
        "qt_hard": MPC(qt, 20, Qy=[1.0, 2.0], R=[0.1, 0.2], Nu=8, estimator=MPCEstimator("input", meas_cov=1e-6),
                       constraints=Constraints(**box, y_max=[0.8, np.inf], x_min=[-2.0, -np.inf, -np.inf, -np.inf],
                                               softening="hard", window=(2, 12))),
        # the same softened with the exact penalty, the output disturbance model, per-channel scales
        "qt_soft": MPC(qt, 20, Qy=1.0, R=0.1, Nu=8, y_scale=[1.0, 2.0], estimator=MPCEstimator("output", meas_cov=1e-6),
                       constraints=Constraints(**box, y_max=0.8, y_min=-2.0, x_max=[np.inf, np.inf, 3.0, 3.0],
                                               window=(1, 10))),
        # move blocking, the target QP without a disturbance model
        "qt_blocks": MPC(qt, 20, Qy=1.0, R=0.1, blocks=[1, 2, 4, 13], estimator=MPCEstimator("none", meas_cov=1e-4),
                         constraints=Constraints(u_min=[-1.0, -1.0], u_max=[0.5, 0.5])),
        "qt_none": MPC(qt, 15, Qy=1.0, R=0.1, Nu=4, estimator=MPCEstimator("none", meas_cov=1e-4)),
        "qt_free": MPC(qt, 20, Qy=1.0, R=0.1, blocks=[1, 2, 4, 13], estimator=MPCEstimator("input", meas_cov=1e-4)),
        # state feedback with hard output bounds (infeasible from far above the bound) and state bounds
        "hard_sf": MPC(_random_plant(3), 12, Q=1.0, R=0.1, constraints=Constraints(u_min=-2.0, u_max=2.0, y_max=0.8,
                                                                                    softening="hard")),
        "state_sf": MPC(_random_plant(5), 12, Q=1.0, R=0.1, constraints=Constraints(
            x_min=[-0.3, -np.inf, -np.inf], x_max=[0.3, np.inf, np.inf], softening="hard", window=(2, 8))),
    }


FLOAT = ("mag_in", "mag_free", "qt_free")


@pytest.fixture(scope="module")
def gen(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mpc")
    ctrls = _controllers()
    out = {}
    for name, ctrl in ctrls.items():
        for prec in ("double",) + (("float",) if name in FLOAT else ()):
            out[name, prec] = ctrl, generate(ctrl, out=tmp / f"{name}_{prec}", precision=prec, name=name)
    return out


_LIBS = {}


def _c(gen, name, prec="double"):
    """The controller and a fresh CController of its folder (each folder compiled once)."""
    ctrl, folder = gen[name, prec]
    if folder not in _LIBS:
        _LIBS[folder] = build_library(folder)
    return ctrl, CController(folder, lib=_LIBS[folder])


@pytest.mark.parametrize("name", ["mag_in", "mag_out", "mag_free", "qt_hard", "qt_soft", "qt_blocks", "qt_none",
                                  "qt_free", "hard_sf", "state_sf"])
def test_c_equals_python_reference_in_double(gen, name):
    """mpcgen.reference.compare: 200 random measurements and set points, the verify tolerance, and the
    same QP iteration counts on every sample."""
    ctrl, c = _c(gen, name)
    cmp = compare(c, ctrl, samples=200)
    assert cmp.ok, cmp
    assert cmp.max_rel_error < 1e-12


@pytest.mark.parametrize("name", FLOAT)
def test_c_equals_python_reference_in_float(gen, name):
    ctrl, c = _c(gen, name, "float")
    cmp = compare(c, ctrl, samples=200)
    assert cmp.ok, cmp


@pytest.mark.parametrize("name, prec", [("mag_in", "double"), ("mag_out", "double"), ("mag_in", "float")])
def test_maglev_in_its_operating_range_equals_python(gen, name, prec):
    """compare's standard-normal inputs are metres for the plate gap (the input sits at its bounds); with
    gap noise of 1 um and set-point steps of 0.2 mm the bounds, the target QP (input disturbance model)
    and the estimator all take turns: every sample within the verify tolerance, the same QP iterations
    in double, both input bounds reached and left."""
    from mpcgen.reference import tolerance

    ctrl, c = _c(gen, name, prec)
    ref = ctrl.reference_copy()
    c.reset()
    rng = np.random.default_rng(1)
    U_py, U_c, clipped = [], [], 0
    for k in range(400):
        y = rng.standard_normal(1) * 1e-6
        r = np.full(c.nr, 2e-4 * rng.standard_normal()) if k % 40 == 0 else (r if k else np.zeros(c.nr))
        if prec == "float":
            y, r = (v.astype(np.float32).astype(float) for v in (y, r))
        U_py.append(ref.step(y, r.reshape(-1, 1)))
        U_c.append(c.step(y, r))
        clipped += bool(ref.last_info["target_clipped"])
        if prec == "double":
            assert c.qp_iterations == ref.last_info["iterations"], k
    U_py, U_c = np.array(U_py), np.array(U_c)
    err = np.max(np.abs(U_c - U_py)) / max(1.0, np.abs(U_py).max())
    assert err <= tolerance(np.linalg.cond(ctrl.qp.H), prec), err
    assert np.isclose(U_py, 8.0).any() and np.isclose(U_py, -8.0).any()
    assert (np.abs(U_py) < 8.0 - 1e-6).sum() > 100 and (clipped > 0 or name == "mag_out")


def _sim(plant, ctrl, steps, r, **kw):
    return simulate(plant, ctrl, steps, r=r, **kw)


@pytest.mark.parametrize("name, kind", [("mag_in", "input"), ("mag_out", "output"), ("qt_hard", "input"),
                                        ("qt_soft", "output"), ("qt_free", "input"), ("qt_blocks", None)])
def test_closed_loop_on_the_linear_plant_is_offset_free_and_equals_python(gen, name, kind):
    """Linear plant, a constant input or output disturbance: the C loop equals the Python loop to 1e-9 and
    the outputs reach the set points (the tanks' within the bounds and the reachable targets; without a
    disturbance model, qt_blocks, without a disturbance)."""
    ctrl, c = _c(gen, name)
    sysd = ctrl.sys
    mag = sysd.ny == 1
    r = np.full(sysd.ny, 2e-4 if mag else 0.3)
    steps = 3000 if mag else 1000 if name == "qt_soft" else 400
    d = (lambda k: np.full(sysd.nu, 0.3) * (k >= 30)) if kind == "input" else None
    dy = (lambda k: np.full(sysd.ny, 1e-4 if mag else 0.2) * (k >= 30)) if kind == "output" else None
    a = _sim(LinearPlant(sysd), ctrl.reference_copy(), steps, r, input_disturbance=d, output_disturbance=dy)
    b = _sim(LinearPlant(sysd), c, steps, r, input_disturbance=d, output_disturbance=dy)
    assert np.max(np.abs(a.u - b.u)) < 1e-9 * max(1.0, np.abs(a.u).max())
    assert np.max(np.abs(a.y - b.y)) < 1e-9 * max(1.0, np.abs(a.y).max())
    assert np.max(np.abs(b.y[-1] - r)) < 1e-9 * max(1.0, np.abs(r).max() * 1e3)


class _Recorder:
    """A controller that records the measurements and set points it is given."""

    def __init__(self, ctrl):
        self.ctrl, self.calls = ctrl, []
        self.measures, self.horizon = ctrl.measures, ctrl.horizon

    def reset(self):
        self.ctrl.reset()

    def step(self, meas, r_future, feedback=True):
        self.calls.append((np.array(meas, dtype=float), np.array(r_future, dtype=float)))
        return self.ctrl.step(meas, r_future, feedback)


def test_nonlinear_maglev_from_the_gap_alone_c_equals_python(tmp_path):
    """The nonlinear plate under the frame step and an amplifier offset, the gap the only measurement:
    the C replaying the Python loop's measurements gives its inputs to 1e-12, the C loop's gap equals the
    Python loop's to 1e-9 (its inputs to 1e-6: the controller's gain of about 1e5 V/m amplifies the
    integrator's 1e-13 m differences), and the gap settles on the set point."""
    model, op, sysd = _maglev()
    ctrl = MPC(sysd, 20, Qy=1e8, R=1e-2, estimator=MPCEstimator("input", meas_cov=1e-12),
               constraints=Constraints(u_min=-8.0, u_max=8.0))
    steps = 1200
    w = np.zeros((steps, 2))
    w[200:, 0] = -1e-3
    kw = dict(r=2e-4, w=w, input_disturbance=lambda k: np.array([0.3]) * (k >= 400))
    c = CController(generate(ctrl, out=tmp_path / "nl", name="nl"))
    rec = _Recorder(ctrl.reference_copy())
    a = simulate(NonlinearPlant(model, Ts=1e-3, op=op), rec, steps, **kw)
    c.reset()
    u_replay = np.array([c.step(m, rr) for m, rr in rec.calls])
    u_py = a.u - op.u
    assert np.max(np.abs(u_replay - u_py)) < 1e-12 * max(1.0, np.abs(u_py).max())
    b = simulate(NonlinearPlant(model, Ts=1e-3, op=op), c, steps, **kw)
    assert np.max(np.abs(a.y - b.y)) < 1e-9 * max(1.0, np.abs(a.y).max())
    assert np.max(np.abs(a.u - b.u)) < 1e-6 * max(1.0, np.abs(a.u).max())
    assert np.abs(u_py[:, 0]).max() >= 8.0 - 1e-9, "the amplifier limit should be reached"
    assert abs(b.y[-1, 0] - (op.y[0] + 2e-4)) < 1e-9


def test_target_qp_runs_and_equals_python_when_the_set_point_is_unreachable(gen):
    """A set point beyond what the bounded inputs hold: the C takes the target QP (target_clipped) and
    settles where the Python controller does, the inputs at the target's bound."""
    ctrl, c = _c(gen, "qt_blocks")
    sysd = ctrl.sys
    r = np.array([2.0, 2.0])
    ref = ctrl.reference_copy()
    a = simulate(LinearPlant(sysd), ref, 300, r=r)
    b = simulate(LinearPlant(sysd), c, 300, r=r)
    assert ref.last_info["target_clipped"]
    np.testing.assert_allclose(b.u, a.u, atol=1e-9)
    assert np.any(np.isclose(b.u[-1], 0.5, atol=1e-7))


def test_infeasible_hard_output_bound_gives_the_status_and_the_safe_input(gen):
    """From far above the hard output bound the QP is infeasible: NAME_ERR_QP_INFEASIBLE (3) and the
    unconstrained minimiser's first move clamped to the input bounds, as the Python controller."""
    ctrl, c = _c(gen, "hard_sf")
    x0 = np.linalg.pinv(ctrl.sys.C) @ np.array([50.0])
    ref = ctrl.reference_copy()
    u_py = ref.step(x0, np.array([0.0]))
    c.reset()
    u_c = c.step(x0, np.zeros(c.nr))
    assert ref.last_info["status"] == "infeasible" and c.status == 3
    np.testing.assert_allclose(u_c, u_py, rtol=1e-12, atol=1e-14)
    z = ref.solver.unconstrained(ref.parameter(x0, np.array([0.0])))
    np.testing.assert_allclose(u_c, np.clip(z[:1], -2.0, 2.0), rtol=1e-12)
    u_c2 = c.step(0.01 * x0, np.zeros(c.nr))          # back in the feasible region: solved again
    assert c.status == 0 and np.all(np.isfinite(u_c2))


def test_state_bound_setter_equals_a_python_controller_built_with_those_bounds(gen):
    """NAME_set_x_bounds moves the hard state bounds: the C then equals an MPC designed with the new
    bounds; NaN, lower > upper, or a bound on a state without rows is refused and changes nothing."""
    import ctypes

    ctrl, c = _c(gen, "state_sf")
    fn = c._lib["state_sf_set_x_bounds"]
    ptr = ctypes.POINTER(ctypes.c_double)
    fn.argtypes, fn.restype = [ctypes.c_void_p, ptr, ptr], ctypes.c_int

    def set_x(lo, hi):
        lo, hi = (np.ascontiguousarray(v, dtype=float) for v in (lo, hi))
        return fn(c._ws, lo.ctypes.data_as(ptr), hi.ctypes.data_as(ptr))

    inf = np.inf
    assert set_x([np.nan, -inf, -inf], [0.5, inf, inf]) == 4
    assert set_x([-0.5, -inf, -inf], [0.5, 1.0, inf]) == 4          # state 1 has no rows
    assert set_x([0.6, -inf, -inf], [0.5, inf, inf]) == 4
    assert set_x([-0.5, -inf, -inf], [0.5, inf, inf]) == 0
    other = MPC(ctrl.sys, 12, Q=1.0, R=0.1, constraints=Constraints(
        x_min=[-0.5, -inf, -inf], x_max=[0.5, inf, inf], softening="hard", window=(2, 8)))
    ref = other.reference_copy()
    c.reset()
    rng = np.random.default_rng(3)
    for _ in range(100):
        x = 0.4 * rng.standard_normal(3)
        u_py, u_c = ref.step(x, 0.0), c.step(x, np.zeros(c.nr))
        assert np.max(np.abs(u_c - u_py)) <= 1e-12 * max(1.0, np.abs(u_py).max())
        assert c.qp_iterations == ref.last_info["iterations"]
    assert "state_sf_set_x_bounds" in (gen["state_sf", "double"][1] / "include" / "state_sf.h").read_text()


def test_workspace_is_the_ir_field_list(gen):
    for (name, prec), (ctrl, folder) in gen.items():
        _, c = _c(gen, name, prec)
        size = c._lib[f"{name}_workspace_size"]
        size.restype = __import__("ctypes").c_size_t
        assert size() == workspace_bytes(ctrl.to_ir(), prec), name
        assert "malloc" not in (folder / "src" / f"{name}.c").read_text()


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
    pfx_workspace ws; pfx_real m[PFX_NMEAS], r[PFX_NR], u[PFX_NU], x0[PFX_NX], lo[8], hi[8];
    long n, counts[8] = {0}; int i, st;
    pfx_init(&ws);
    for (n = 0; n < 20000; ++n) {
        double scale = n % 7 == 0 ? 100.0 : 2.0;
        for (i = 0; i < PFX_NMEAS; ++i) m[i] = pick(scale);
        for (i = 0; i < PFX_NR; ++i) r[i] = pick(scale);
        if (n % 97 == 0) {
            for (i = 0; i < PFX_NU; ++i) {
                lo[i] = pick(2.0); hi[i] = rnd() < 0.5 ? lo[i] - (pfx_real)rnd() : lo[i] + (pfx_real)rnd();
            }
            st = (int)pfx_set_u_bounds(&ws, lo, hi);
            ++counts[st & 7];
        }
        if (n % 1000 == 0) {
            for (i = 0; i < PFX_NX; ++i) x0[i] = pick(1.0);
            pfx_reset(&ws, n % 2000 ? x0 : 0);
        }
        if (n % 13 == 0) pfx_qp_forget(&ws);
        st = (int)pfx_step(&ws, m, r, u);
        ++counts[st & 7];
        for (i = 0; i < PFX_NU; ++i) if (u[i] != u[i]) { printf("nan output\n"); return 1; }
        for (i = 0; i < PFX_NXA; ++i) if (ws.xa[i] - ws.xa[i] != 0) { printf("estimate not finite\n"); return 1; }
    }
    for (i = 0; i < 6; ++i) printf("%ld ", counts[i]);
    printf("\n");
    return 0;
}
"""


@pytest.mark.parametrize("name", ["qt_hard", "mag_out"])
def test_fuzz_with_the_observer_under_asan_ubsan(gen, name, tmp_path):
    """2e4 steps with NaN, Inf, 1e30 and 1e300 measurements and set points, resets to random estimates,
    bounds flipped or NaN through the setter, under -fsanitize=address,undefined: no report, no NaN
    output, the estimate always finite."""
    _, folder = gen[name, "double"]
    src = tmp_path / "fuzz.c"
    src.write_text(FUZZ.replace("PFX_", name.upper() + "_").replace("pfx", name))
    exe = tmp_path / "fuzz"
    san = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "-O1"]
    build_program(folder, [src], exe, ["-Wall", "-Wextra", *san])
    res = subprocess.run([str(exe)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0 and res.stderr == "", res.stdout + res.stderr
    counts = [int(v) for v in res.stdout.split()]
    # ok, bad input, infeasible (the tanks' hard bounds from random states), rejected bounds, numeric: a
    # 1e30 measurement leaves a huge but finite estimate, and the QP's NUMERIC fallback (clamped, safe) holds
    # until the filter has brought it back (README, Reliability)
    assert counts[0] > 100 and counts[0] + counts[3] + counts[5] > 2_500 and counts[1] > 500 and counts[4] > 25, \
        counts


@pytest.mark.slow
@pytest.mark.parametrize("name, precision", [("mag_in", "float"), ("mag_in", "double"), ("qt_hard", "double")])
def test_runs_on_cortex_m4_and_matches_python(name, precision, tmp_path):
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm", "make"):
        require_tool(tool)
    ctrl = _controllers()[name]
    folder = generate(ctrl, out=tmp_path / name, precision=precision, name=name, target="cortex-m4-qemu")
    build = subprocess.run(["make", "-s", "-C", str(folder / "qemu")], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    run = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting", "-kernel",
                          str(folder / "qemu" / "runner.elf")], capture_output=True, text=True, timeout=300)
    lines = run.stdout.strip().splitlines()
    assert run.returncode == 0 and lines[-1] == "done", run.stdout[-500:] + run.stderr
    # "error k s" would mark a sample whose status s is not OK (its input is still printed, and must be the
    # reference's fallback; the runner compares the statuses too)
    assert lines[-2].startswith("# max relative error ") and lines[-2].endswith(": ok"), lines[-2]
    got = np.array([[float(v) for v in line.split()[1:]] for line in lines if line[0].isdigit()])
    expected = np.array(json.loads((folder / "qemu" / "expected.json").read_text())["u"])
    assert got.shape == expected.shape
    rel = np.max(np.abs(got - expected)) / max(1.0, np.max(np.abs(expected)))
    # the vectors are a closed loop whose QPs are solved (no longer saturated or infeasible from random
    # measurements): a float QP with cond(H) 354 (tolerance 10 eps cond(H) = 4.2e-4) is 1.3e-4 from Python,
    # held to half its tolerance; 1e-4 and 1e-12 remain the bounds where the tolerance is the base
    tol = float((folder / "qemu" / "vectors.h").read_text().split("#define VEC_TOL ")[1].split()[0])
    assert rel < (max(1e-4, tol / 2) if precision == "float" else max(1e-12, tol / 10))
    assert json.loads((folder / "qemu" / "expected.json").read_text())["status"] == [0] * len(expected)


PROBLEM = """
name = "maglev_mpc_of"
description = "offset-free maglev MPC from the plate gap, with a hard gap bound over steps 2..20"

[model]
path = "{models}/maglev.py"

[discretization]
Ts = 1e-3

[controller]
type = "mpc"
N = 20
Qy = 1e8
R = 1e-2
observer = "kalman"
disturbance = "{disturbance}"
meas_var = 1e-12

[constraints]
u_min = -8.0
u_max = 8.0
y_min = -1.5e-3
softening = "hard"
window = [2, 20]

[simulation]
steps = 200
plant = "nonlinear"
"""


@pytest.mark.parametrize("disturbance, precision", [("input", "float"), ("output", "double")])
def test_mpcgen_verify_passes_on_a_problem_file(disturbance, precision, tmp_path):
    """``mpcgen generate`` and ``mpcgen verify`` of an offset-free MPC problem file (observer = "kalman",
    a hard output bound over a window), in float and in double."""
    from click.testing import CliRunner

    from mpcgen.cli import cli

    path = tmp_path / "maglev_mpc_of.toml"
    path.write_text(PROBLEM.format(models=MODELS, disturbance=disturbance))
    runner = CliRunner()
    res = runner.invoke(cli, ["generate", str(path), "--out", str(tmp_path / "gen"), "--precision", precision])
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli, ["verify", str(tmp_path / "gen"), "--problem", str(path), "--samples", "100", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["ok"] and out["iteration_mismatches"] == 0
    assert out["max_rel_error"] < (1e-12 if precision == "double" else 1e-4)
    meta = json.loads((tmp_path / "gen" / "maglev_mpc_of.json").read_text())
    assert meta["measures"] == "output" and meta["sizes"]["nmeas"] == 1 and meta["sizes"]["nxa"] == 4
