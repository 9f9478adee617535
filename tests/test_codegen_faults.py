"""Numeric faults in the generated C (issue 16, items 5, 6, 8 and 12), each against its Python reference.

Every controller kind but the self-tuning GPC rejects a measurement or set point that is NaN, Inf or
beyond NAME_INPUT_LIMIT (a glitch): NAME_ERR_INPUT (1), the last valid input, nothing carried changed
(issue 22).  It checks the input and the state it carries forward: an overflow all the same returns
NAME_ERR_NUMERIC (5), resets everything (NAME_reset(ws, NULL)) and applies the operating input
(u = 0, clamped into the amplitude bounds); the next valid sample starts from there.  The QP solver
reports MPCGEN_QP_NUMERIC when a "solved" answer is not usable.  ``mpcgen verify`` runs these
fault paths against Python, so a build whose fallback clamp was edited fails it.
"""

import subprocess
import sys

import numpy as np
import pytest

from shipped import shipped_folder
from conftest import ROOT, require_tool
from mpcgen.app.problem import build, load_problem
from mpcgen.compiled import CController
from mpcgen.control.base import FLOAT_LIMIT, c_status
from mpcgen.reference import fault_paths

PROBLEMS = ("tank_ogpc", "maglev_pd_step", "msd_lqr", "tank_ogpc_constrained", "first_order_stc", "tank_clarke",
            "tank_clarke_constrained", "maglev_mpc")
PRECISIONS = ("double", "float")


@pytest.fixture(scope="module", autouse=True)
def _cc():
    require_tool("cc")


@pytest.fixture(scope="module")
def folders():
    return {(name, prec): shipped_folder(name, prec) for name in PROBLEMS for prec in PRECISIONS}


def _controller(name):
    return build(load_problem(ROOT / "problems" / f"{name}.toml")).controller


def _pair(folders, name, prec):
    c = CController(folders[name, prec])
    ref = _controller(name).reference_copy()
    if prec == "float":
        ref.numeric_limit = FLOAT_LIMIT
    return c, ref


def _run(c, ref, seq, compare=True):
    """Step both on the measurements seq (zero set point); the C's (status, u) and the reference's."""
    out_c, out_py = [], []
    for m in seq:
        meas = np.broadcast_to(np.asarray(m, dtype=float), (c.nmeas,)).copy()
        r = np.zeros(c.nr)
        u_c = c.step(meas, r)
        out_c.append((c.status, u_c))
        if compare:
            u_py = ref.step(meas, r.reshape(c.N + 1, c.ny))
            out_py.append((c_status(ref), u_py))
    return out_c, out_py


def _assert_equal(out_c, out_py, prec):
    tol = 1e-12 if prec == "double" else 1e-4
    for k, ((st_c, u_c), (st_py, u_py)) in enumerate(zip(out_c, out_py)):
        assert st_c == st_py, f"sample {k}: C status {st_c}, Python {st_py}"
        assert np.allclose(u_c, u_py, rtol=tol, atol=tol), f"sample {k}: C {u_c}, Python {u_py}"


GLITCH_PROBLEMS = [n for n in PROBLEMS if n != "first_order_stc"]


@pytest.mark.parametrize("what", ["huge", "nan", "inf"])
@pytest.mark.parametrize("prec", PRECISIONS)
@pytest.mark.parametrize("name", GLITCH_PROBLEMS)
def test_a_glitch_is_rejected_and_the_controller_continues_from_its_last_good_state(folders, name, prec, what):
    """Before: two samples of 1e307 reset the controller (ERR_NUMERIC, u = 0, a fresh start), or, on the
    offset-free MPC of a 2x2 column, latched ERR_NUMERIC with the inputs at the bounds.  Now (the glitch
    rule): ERR_INPUT with the last valid input, nothing carried changed: after the glitch C and Python
    return exactly what they return when the glitch samples are left out."""
    big = 1e307 if prec == "double" else 1e38
    value = {"huge": big, "nan": np.nan, "inf": np.inf}[what]
    rng = np.random.default_rng(3)
    c0, _ = _pair(folders, name, prec)
    n = c0.nmeas
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    normal = [0.1 * rng.standard_normal(n) for _ in range(8)]
    seq = normal[:4] + [value * sign, -value * sign] + normal[4:]
    out_c, out_py = _run(*_pair(folders, name, prec), seq)
    _assert_equal(out_c, out_py, prec)
    plain_c, _ = _run(c0, None, normal, compare=False)
    assert [s for s, _ in out_c[4:6]] == [1, 1]
    assert all(np.array_equal(u, out_c[3][1]) for _, u in out_c[4:6])          # the last valid input, held
    kept = out_c[:4] + out_c[6:]
    assert [s for s, _ in kept] == [s for s, _ in plain_c]
    assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(kept, plain_c))  # bit for bit: the state was kept


@pytest.mark.parametrize("prec", PRECISIONS)
def test_a_set_point_beyond_the_limit_is_rejected_too(folders, prec):
    """r(t) = 2^503 (double) / 2^55 (float) on the optimal GPC: ERR_INPUT, the last input, the state kept."""
    c, ref = _pair(folders, "tank_ogpc", prec)
    huge = 2.0 ** (503 if prec == "double" else 55)
    r = np.zeros(c.nr)
    c.step(np.array([0.1]), r)
    ref.step(np.array([0.1]), r.reshape(c.N + 1, c.ny))
    u_c = c.step(np.array([0.1]), np.full(c.nr, huge))
    u_py = ref.step(np.array([0.1]), np.full((c.N + 1, c.ny), huge))
    assert c.status == c_status(ref) == 1 and np.allclose(u_c, u_py, rtol=1e-6, atol=0)


@pytest.mark.parametrize("prec", PRECISIONS)
def test_an_overflow_inside_the_law_still_resets_as_python_does(tmp_path, prec):
    """The second line of defence: the LQR of msd_lqr with its gain times 1e30 (float) or 1e290 (double):
    x = 1e10 (1e20) is within the input limit, u = -K x is not finite: ERR_NUMERIC, u = 0, then the law."""
    from mpcgen.codegen import generate

    ctrl = _controller("msd_lqr")
    ctrl.K = ctrl.K * (1e30 if prec == "float" else 1e290)
    folder = generate(ctrl, out=tmp_path / "sf", precision=prec, name="sf")
    c = CController(folder)
    ref = ctrl.reference_copy()
    if prec == "float":
        ref.numeric_limit = FLOAT_LIMIT
    x = np.array([1e10, 1e10]) if prec == "float" else np.array([1e20, 1e20])
    out_c, out_py = _run(c, ref, [x, np.array([1e-40, 0.0])])
    assert [s for s, _ in out_c] == [s for s, _ in out_py] == [5, 0]
    assert np.all(out_c[0][1] == 0.0) and np.all(out_py[0][1] == 0.0)
    assert np.allclose(out_c[1][1], out_py[1][1], rtol=1e-6)


def _sign_patterns(n, seed=0):
    """All +, all -, alternating from + and from -, and six seeded random sign vectors of length n."""
    alt = np.array([(-1.0) ** k for k in range(n)])
    rng = np.random.default_rng(seed)
    return [np.ones(n), -np.ones(n), alt, -alt, *(rng.choice([-1.0, 1.0], n) for _ in range(6))]


@pytest.mark.parametrize("name", ["tank_ogpc_constrained", "tank_clarke_constrained", "maglev_mpc",
                                  "maglev_mpc_offset_free"])
def test_solver_status_at_absurd_scales_matches_python(folders, name):
    """p = s v for s = 1 ... 1e308 and sign patterns v (all +, all -, alternating, random), and x alone at
    s: the C's and Python's statuses agree, and an OK answer is the QP's solution: the same QP with f, lo
    and hi divided by s (exactly equivalent, z = s w) solved at unit scale, times s, to 1e-9 relative.
    "Never OK at 1e300" was false: tank_ogpc_constrained's bounds move with its parameter sigma (the
    previous input), so at p = 1e300 (+1, -1, ...) its QP is well scaled and OK is the right answer
    (up to 1e305); where the bounds are fixed (or with x alone) the answer is ERR_NUMERIC, INFEASIBLE with
    hard output bounds, and at 1e308 F p overflows (ERR_NUMERIC)."""
    from mpcgen.qp.solver import QPWorkspace, solve

    c = CController(folders[name, "double"] if (name, "double") in folders else shipped_folder(name))
    py = _controller(name).reference_copy()
    ws = QPWorkspace(py.qp.H, py.qp.Ac)
    statuses = set()
    for scale in (1.0, 1e6, 1e12, 1e100, 1e150, 1e200, 1e250, 1e300, 1e305, 1e308):
        x_only = py.qp.layout.pack(**({"x": np.full(py.nx, scale)} if "x" in py.qp.layout else {}))
        for k, p in enumerate((*(scale * v for v in _sign_patterns(c.np)), x_only)):
            z_c, st_c, _ = c.solve_qp(p)
            z_py, info = py.solve_qp(p)
            st_py = {"solved": 0, "max_iter": 2, "infeasible": 3}.get(info["status"], 5)
            assert st_c == st_py, (scale, st_c, info["status"])
            if k < 10:                                   # the sign patterns (x alone is 0 without an x)
                statuses.add((scale >= 1e150, st_c))
            if st_c == 0:
                lo, hi, _ = py.qp.bounds_at(p)
                _, f, _, _, _ = py.qp.at(p)
                unit = solve(ws, f / scale, lo / scale, hi / scale)
                assert unit.status == 0
                ref = scale * unit.x
                tol = 1e-9 * scale * max(1.0, float(np.max(np.abs(unit.x))))
                assert np.max(np.abs(z_c - ref)) <= tol and np.max(np.abs(z_py - ref)) <= tol, (scale, p[:3])
    huge = {st for big, st in statuses if big}
    assert huge <= {0, 3, 5}, huge
    assert (0 in huge) == (name == "tank_ogpc_constrained"), huge


def test_a_solved_answer_beyond_the_acceptance_test_is_err_numeric_in_c(folders):
    """mpcgen qp tank_ogpc_constrained --x 1e300,1e300 --r 1e300 printed "solved" with u = 1.8e268 against
    0.8; Python says "numeric" (item 8) and the C's solver now says MPCGEN_QP_NUMERIC: ERR_NUMERIC, and
    the z it returns is the unconstrained minimiser (the callers clamp it)."""
    c = CController(folders["tank_ogpc_constrained", "double"])
    py = _controller("tank_ogpc_constrained").reference_copy()
    R = py.qp.layout.segment("R").size
    p = py.qp.layout.pack(x=[1e300, 1e300], R=np.full(R, 1e300))
    z_c, st_c, _ = c.solve_qp(p)
    z_py, info = py.solve_qp(p)
    assert info["status"] == "numeric" and st_c == 5
    assert np.allclose(z_c, z_py, rtol=1e-12)


def test_solver_config_takes_the_acceptance_tolerance_from_python(folders):
    from mpcgen.codegen.qp_data import FLOAT_TOLERANCES
    from mpcgen.qp.solver import ACCEPT_TOL

    for prec, value in (("double", ACCEPT_TOL), ("float", FLOAT_TOLERANCES["accept_tol"])):
        cfg = (folders["maglev_mpc", prec] / "src" / "mpcgen_qp_config.h").read_text()
        line = next(ln for ln in cfg.splitlines() if ln.startswith("#define MPCGEN_QP_ACCEPT_TOL"))
        assert float(line.split()[-1].rstrip("f")) == pytest.approx(value, rel=1e-7)
    src = (ROOT / "mpcgen" / "codegen" / "c" / "mpcgen_qp.c").read_text()
    assert "MPCGEN_QP_ACCEPT_TOL" in src and "1e-6" not in src and "1e-06" not in src


@pytest.mark.parametrize("prec", PRECISIONS)
@pytest.mark.parametrize("name", PROBLEMS)
def test_fault_paths_equal_python(folders, name, prec):
    """What verify runs: overflow (and, for a QP, the iteration cap and flipped setters) against Python."""
    paths = fault_paths(folders[name, prec], _controller(name), samples=40)
    assert {p.name for p in paths} >= ({"overflow"} if name == "first_order_stc" else {"glitch"})
    for p in paths:
        assert p.ok, p
        assert p.hits > 0, p
    if name in ("tank_ogpc_constrained", "tank_clarke_constrained", "maglev_mpc"):
        assert {p.name for p in paths} == {"glitch", "iteration_cap", "flipped_bounds"}


def test_a_build_with_an_edited_fallback_clamp_fails_verify(folders, tmp_path):
    """u_max0 0.8 -> 100 in the data file: the random samples pass (the QP rows keep 0.8), the fault paths
    (the iteration cap's fallback clamp, the operating input after an overflow) do not."""
    import shutil

    folder = tmp_path / "edited"
    shutil.copytree(folders["tank_ogpc_constrained", "double"], folder)
    data = next((folder / "src").glob("*_data.c"))
    text = data.read_text()
    head, tail = text.split("_u_max0[1] = {", 1)
    assert tail.lstrip().startswith("0.8")
    data.write_text(head + "_u_max0[1] = {\n    100.0" + tail.lstrip()[len("0.80000000000000004"):])
    res = subprocess.run([sys.executable, "-m", "mpcgen", "verify", str(folder), "--problem",
                          str(ROOT / "problems" / "tank_ogpc_constrained.toml"), "--samples", "200"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 1, res.stdout + res.stderr
    lines = res.stdout.splitlines()
    assert lines[0].startswith("random samples: ") and lines[0].endswith(": passed")   # they alone pass
    assert any("fault path iteration_cap" in ln and ln.endswith("MISMATCH") for ln in lines), res.stdout
    assert not any(ln.endswith(": ok") or " ok" in ln for ln in lines)       # no "ok" on a failing folder
    assert lines[-1].startswith(f"verify {folder}: FAILED (") and "fault paths: " in lines[-1]
    assert "iteration_cap" in lines[-1] and "random samples" not in lines[-1]


@pytest.mark.parametrize("name", ["tank_ogpc_constrained", "maglev_mpc_offset_free"])
def test_hot_started_qp_at_set_points_near_1e20_equals_python(name):
    """Issue 23: with a set point near 1e20 the hot-started dual solver was reported to hit its
    650-iteration cap once in 1e5 samples, C and Python then differing (90 vs 92 iterations).  The two
    controllers with that cap, closed loop on their design plant (state reset where the loop is lost),
    set points +-10^U(18, 22) drawn every sample (seeded): at every sample the C's status and QP
    iteration count equal Python's (no cap was reached here, nor in 1e5-sample C runs of either),
    and u agrees to the solver's acceptance tolerance ACCEPT_TOL max(1, |u|) (the rule by which
    both accept an answer at this scale).  The 1e-12 rule of mpcgen.reference.tolerance does not hold
    here: the unconstrained minimiser is ~|r| and the answer cancels it, and C and Python (different
    summation orders) differ by up to 9.4e-10 on u in [0, 0.8] (measured, seed 7)."""
    from mpcgen.app.sim import LinearPlant
    from mpcgen.qp.solver import ACCEPT_TOL

    built = build(load_problem(ROOT / "problems" / f"{name}.toml"))
    c = CController(shipped_folder(name))
    py = built.controller.reference_copy()
    plant = LinearPlant(built.sysd)
    rng = np.random.default_rng(7)
    x, zero_u, w = np.zeros(plant.nx), np.zeros(plant.nu), np.zeros(plant.nw)
    u_c, u_py, st, its = [], [], [], []
    for _ in range(1500):
        y = plant.output(x, zero_u, w)
        meas = (y if c.nmeas == plant.ny else x) + 1e-3 * rng.standard_normal(c.nmeas)
        r = rng.choice([-1.0, 1.0], c.ny) * 10 ** rng.uniform(18, 22, c.ny)
        u_c.append(c.step(meas, r))
        u_py.append(py.step(meas, np.tile(r, c.N + 1).reshape(c.N + 1, c.ny)))
        st.append((c.status, c_status(py)))
        its.append((c.qp_iterations, py.last_info.get("iterations")))
        x = plant.advance(x, u_c[-1], w)
        if not np.all(np.abs(x) < 1e6):
            x = 1e-3 * rng.standard_normal(plant.nx)
    bad_st = [k for k, (a, b) in enumerate(st) if a != b]
    bad_it = [k for k, (a, b) in enumerate(its) if a != b]
    assert not bad_st and not bad_it, (bad_st[:5], bad_it[:5])
    U_c, U_py = np.array(u_c), np.array(u_py)
    err = np.max(np.abs(U_c - U_py), axis=1)
    assert np.all(err <= ACCEPT_TOL * np.maximum(1.0, np.max(np.abs(U_py), axis=1))), float(np.max(err))
    assert max(a for a, _ in its) >= 30          # the QP works: whole active sets are dropped and re-added
