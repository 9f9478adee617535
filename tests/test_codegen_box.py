"""Tests of the C bound-row solver (mpcgen_box.c, the port of mpcgen.qp.box) against the Python reference.

The solver is compiled with the strict flags of the generated code
(:data:`mpcgen.compiled.STRICT_FLAGS`) and driven by the check driver of
:mod:`mpcgen.bench.box_c` (one record per solve: x0, the bounds, keep,
max_iter).  In double, every QP of the worst-case bench's sequences
(:func:`mpcgen.bench.worst_case.sequences`: the shipped closed loops and the
hard ones), warm (keep = 1 in order) and cold, and random QPs (hypothesis: box,
pair, dense, zero, duplicated and negated rows, equality rows, infeasible
bounds, invalid data, small iteration caps, the workspace options) give the
same status, iteration count and ws.info as :func:`mpcgen.qp.box.solve_box`
and ``x`` within 1e-12 relative (to max(1, |x|_inf)); the same under
AddressSanitizer and UndefinedBehaviorSanitizer; the float build is within
max(1e-4, 10 eps_float cond(H)) of the double reference on the sequences.
"""

import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpcgen.bench.box_c import (
    INFO_FIELDS,
    build_box_check,
    build_box_object,
    run_box_check,
)
from mpcgen.bench.worst_case import HARD, SHIPPED, sequences
from mpcgen.compiled import STRICT_FLAGS
from mpcgen.qp import QPStatus
from mpcgen.qp.box import BoxQPWorkspace, solve_box

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

X_TOL = 1e-12
SANITIZE = ["-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
BUILDS = {"O2": ["-O2"], "asan": SANITIZE}
PDAS_END = {"solved": 0, "cycle": 1, "cap": 2, "": -1}

_CACHE = {}


@pytest.fixture(scope="module")
def objects(tmp_path_factory):
    """The solver compiled once per (precision, build): strict flags, -O2 or the sanitizers."""
    out = {}
    for real in ("double", "float"):
        for build, flags in BUILDS.items():
            if real == "float" and build == "asan":
                continue
            folder = tmp_path_factory.mktemp(f"box_{real}_{build}")
            out[real, build] = (folder, build_box_object(folder, real, flags, STRICT_FLAGS))
    return out


@pytest.fixture(autouse=True)
def _no_leak_check(monkeypatch):
    """The drivers' buffers live until exit; LeakSanitizer would count them."""
    monkeypatch.setenv("ASAN_OPTIONS", "detect_leaks=0:abort_on_error=0")
    monkeypatch.setenv("UBSAN_OPTIONS", "print_stacktrace=1:halt_on_error=1")


def python_runs(ws, x0s, los, his, keeps, max_iters):
    """solve_box on each record in order: ``(status, iterations, x or None, info tuple)``."""
    out = []
    for x0, lo, hi, keep, mi in zip(x0s, los, his, keeps, max_iters):
        r = solve_box(ws, lo, hi, x0=x0, keep=bool(keep), max_iter=int(mi))
        info = ws.info
        out.append((int(r.status), int(r.iterations), None if r.x is None else r.x.copy(),
                    (info["stage"], info["pdas"], info["dual"], PDAS_END[info["pdas_end"]], int(info["restart"]),
                     info["refined"], info["overflow"])))
    return out


def sequence_case(name):
    """The sequence, its workspace, the solves' records and the Python results, warm and cold (cached)."""
    if name not in _CACHE:
        seq = sequences([name])[name]
        qp = seq.qp
        ws = BoxQPWorkspace(qp.H, qp.Ac)
        K, k0 = qp.parametric_solution()
        x0s = np.array([-(K @ seq.P[k] + k0) for k in range(len(seq))])
        runs = {}
        for keep in (1, 0):
            ws.forget()
            keeps = [keep] * len(seq)
            mis = [ws.max_iter_default] * len(seq)
            runs[keep] = (keeps, mis, python_runs(ws, x0s, seq.lo, seq.hi, keeps, mis))
        _CACHE[name] = (seq, ws, x0s, runs)
    return _CACHE[name]


def compare(ws, c, py, label, x_tol=X_TOL):
    """C results ``(status, it, x, info)`` equal to the Python ones; returns the largest x deviation."""
    st_c, it_c, x_c, info_c = c
    worst = 0.0
    for k, (st_p, it_p, x_p, info_p) in enumerate(py):
        where = f"{label} solve {k}"
        assert st_c[k] == st_p, f"{where}: status C {st_c[k]} Python {st_p}"
        assert it_c[k] == it_p, f"{where}: iterations C {it_c[k]} Python {it_p}"
        assert tuple(info_c[k]) == info_p, f"{where}: info C {dict(zip(INFO_FIELDS, info_c[k]))} Python " \
                                           f"{dict(zip(INFO_FIELDS, info_p))}"
        if x_p is not None:
            dev = float(np.max(np.abs(x_c[k] - x_p))) / max(1.0, float(np.max(np.abs(x_p))))
            assert dev <= x_tol, f"{where}: |x_C - x_Python| = {dev:.3e} relative"
            worst = max(worst, dev)
    return worst


def run_sequence(objects, name, real, build, tmp_path):
    seq, ws, x0s, runs = sequence_case(name)
    folder, obj = objects[real, build]
    exe = build_box_check(ws, tmp_path / name, real, BUILDS[build], STRICT_FLAGS, solver_obj=obj)
    out = {}
    for keep, (keeps, mis, py) in runs.items():
        out[keep] = (run_box_check(exe, ws, x0s, seq.lo, seq.hi, keeps, mis), py)
    return seq, ws, out


@pytest.mark.parametrize("build", ["O2", "asan"])
@pytest.mark.parametrize("name", SHIPPED + HARD)
def test_every_qp_of_the_bench_sequences_equals_python(objects, name, build, tmp_path):
    """Every QP of the sequence, warm and cold: the same status, iterations and info, x to 1e-12."""
    seq, ws, out = run_sequence(objects, name, "double", build, tmp_path)
    for keep, (c, py) in out.items():
        assert all(s == 0 for s in c[0]), f"{name}: not every QP solved"
        dev = compare(ws, c, py, f"{name} {'warm' if keep else 'cold'} {build}")
        print(f"{name} {build} {'warm' if keep else 'cold'}: {len(py)} QPs, max rel |x_C - x_Python| = {dev:.2e}")


@pytest.mark.parametrize("name", SHIPPED + HARD)
def test_float_build_is_within_the_float_tolerance(objects, name, tmp_path):
    """The float build solves every QP of the sequence within max(1e-4, 10 eps_float cond(H)) of Python's double."""
    seq, ws, out = run_sequence(objects, name, "float", "O2", tmp_path)
    tol = max(1e-4, 10 * float(np.finfo(np.float32).eps) * ws.cond_H)
    for keep, (c, py) in out.items():
        worst = 0.0
        for k, (st_p, _, x_p, _) in enumerate(py):
            assert c[0][k] == QPStatus.SOLVED, f"{name} {'warm' if keep else 'cold'} QP {k}: float status {c[0][k]}"
            dev = float(np.max(np.abs(c[2][k] - x_p))) / max(1.0, float(np.max(np.abs(x_p))))
            assert dev <= tol, f"{name} QP {k}: float deviation {dev:.3e} > {tol:.3e}"
            worst = max(worst, dev)
        print(f"{name} float {'warm' if keep else 'cold'}: max rel deviation {worst:.2e} (tolerance {tol:.2e})")


# ----------------------------------------------------------------------------- random QPs

@st.composite
def box_problems(draw):
    """A random QP with box, pair, dense and zero rows (duplicated, negated, scaled copies, equality rows),
    the workspace options and a list of solves (bounds moved along a feasible point, or infeasible, or
    invalid; keep; max_iter, sometimes below what the QP needs)."""
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(1, 12))
    M = rng.standard_normal((n, n))
    H = M @ M.T + 10.0 ** rng.uniform(-2, 1) * np.eye(n)
    rows = []
    for _ in range(draw(st.integers(0, 2 * n))):
        a = np.zeros(n)
        a[rng.integers(n)] = rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-1, 1)
        rows.append(a)
    for _ in range(draw(st.integers(0, n))):
        a = np.zeros(n)
        if n >= 2:
            j = int(rng.integers(1, n))
            if rng.random() < 0.6:
                a[j], a[j - 1] = 1.0, -1.0
            else:
                c = rng.choice(n, 2, replace=False)
                a[c] = rng.standard_normal(2)
        else:
            a[0] = 1.0
        rows.append(a)
    for _ in range(draw(st.integers(0, 3))):
        rows.append(rng.standard_normal(n))
    for _ in range(draw(st.integers(0, 1))):
        rows.append(np.zeros(n))
    for _ in range(draw(st.integers(0, 3))):
        if rows:
            rows.append(rows[int(rng.integers(len(rows)))] * rng.choice([1.0, -1.0, 2.5, -0.5]))
    A = np.array(rows).reshape(len(rows), n)
    m = A.shape[0]
    xf = rng.uniform(-1, 1, n)
    v = A @ xf
    lo = v - 10.0 ** rng.uniform(-3, 1, m)
    hi = v + 10.0 ** rng.uniform(-3, 1, m)
    lo[rng.random(m) < 0.15] = -np.inf
    hi[rng.random(m) < 0.15] = np.inf
    eq = rng.random(m) < 0.1
    lo[eq] = hi[eq] = v[eq]
    zero = ~np.any(A != 0.0, axis=1)
    lo[zero], hi[zero] = np.minimum(lo[zero], -0.5), np.maximum(hi[zero], 0.5)
    options = {"pdas_max": draw(st.sampled_from([0, 1, 2, 8])), "pdas_pair": draw(st.booleans()),
               "fallback_start": draw(st.sampled_from(["hot", "cold"]))}
    if draw(st.booleans()):
        options["q_max"] = int(rng.integers(0, min(n, m) + 1))
    ws = BoxQPWorkspace(H, A, **options)
    solves = []
    for _ in range(draw(st.integers(1, 6))):
        d = A @ (0.3 * rng.standard_normal(n))
        lk, hk = lo + d, hi + d
        lk[eq] = hk[eq]
        lk[zero], hk[zero] = lo[zero], hi[zero]
        case = draw(st.sampled_from(["ok"] * 6 + ["infeasible", "invalid", "zero"]))
        if case == "infeasible" and m:
            i = int(rng.integers(m))
            if np.isfinite(hk[i]):
                lk[i] = hk[i] + 10.0 ** rng.uniform(-3, 0) * (1 + abs(hk[i]))
                hk[i] = lk[i] + 1.0
            elif np.isfinite(lk[i]):
                hk[i] = lk[i] - 1.0
                lk[i] = -np.inf
        elif case == "invalid" and m:
            lk[int(rng.integers(m))] = np.nan
        elif case == "zero" and np.any(zero):
            lk[zero] = 0.5
        x0 = -np.linalg.solve(H, 10.0 ** rng.uniform(-1, 2) * rng.standard_normal(n))
        if case == "invalid" and not m:
            x0[0] = np.inf
        keep = draw(st.booleans())
        mi = draw(st.sampled_from([None, None, 0, 1, 2, 3, 5]))
        solves.append((x0, lk, hk, int(keep), ws.max_iter_default if mi is None else mi))
    return ws, solves


def check_random(objects, build, problem, tmp_path):
    ws, solves = problem
    x0s, los, his, keeps, mis = (np.array([s[i] for s in solves]) for i in range(5))
    los, his = los.reshape(len(solves), ws.m), his.reshape(len(solves), ws.m)
    folder, obj = objects["double", build]
    exe = build_box_check(ws, tmp_path / "qp", "double", BUILDS[build], STRICT_FLAGS, solver_obj=obj)
    c = run_box_check(exe, ws, x0s, los, his, keeps, mis)
    ws.forget()
    py = python_runs(ws, x0s, los, his, keeps, mis)
    compare(ws, c, py, f"{ws!r} {build}")


@settings(max_examples=60, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(problem=box_problems())
def test_random_qps_equal_python(objects, problem, tmp_path):
    """Random QPs and solve sequences: the C's status, iterations, info and x are Python's."""
    check_random(objects, "O2", problem, tmp_path)


@settings(max_examples=25, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(problem=box_problems())
def test_random_qps_under_the_sanitizers(objects, problem, tmp_path):
    """The same under AddressSanitizer and UndefinedBehaviorSanitizer (any report aborts the driver)."""
    check_random(objects, "asan", problem, tmp_path)


def test_the_config_takes_the_box_constants_from_python():
    """The bound-row macros of mpcgen_qp_config.h are mpcgen.qp.box's constants; the controllers' config
    (without them) is unchanged."""
    import re

    from mpcgen.codegen.box_data import BOX_FLOAT_TOLERANCES, box_solver_files
    from mpcgen.codegen.emit import solver_files
    from mpcgen.qp import box

    for real, pivot, refine in (("double", box.DEFAULT_PIVOT_TOL, box.REFINE_TOL),
                                ("float", BOX_FLOAT_TOLERANCES["pivot_tol"], BOX_FLOAT_TOLERANCES["refine_tol"])):
        cfg = box_solver_files(real)["mpcgen_qp_config.h"]
        macros = dict(re.findall(r"#define (MPCGEN_BOX_\w+) (\S+)", cfg))
        assert float(macros["MPCGEN_BOX_PIVOT_TOL"].rstrip("f")) == pytest.approx(pivot, rel=1e-7)
        assert float(macros["MPCGEN_BOX_REFINE_TOL"].rstrip("f")) == pytest.approx(refine, rel=1e-7)
        assert int(macros["MPCGEN_BOX_PDAS_MAX"]) == box.DEFAULT_PDAS_MAX
        plain = solver_files(real)["src/mpcgen_qp_config.h"]
        assert "MPCGEN_BOX" not in plain and cfg.startswith(plain.split("#endif")[0])


def test_work_size_macros_are_those_of_python(tmp_path):
    """MPCGEN_BOX_REAL_WORK and MPCGEN_BOX_INT_WORK of mpcgen_box.h are box_work_sizes of the workspace."""
    import subprocess

    from mpcgen.codegen.box_data import box_solver_files, box_work_sizes

    cases = [(1, 0, None, 8), (3, 5, None, 0), (12, 30, 4, 2), (30, 30, None, 8)]
    for name, text in box_solver_files("double").items():
        (tmp_path / name).write_text(text)
    lines = [f'    printf("%d %d\\n", MPCGEN_BOX_REAL_WORK({n}, {m}, {min(n, m) if q is None else q}), '
             f"MPCGEN_BOX_INT_WORK({n}, {m}, {min(n, m) if q is None else q}, {pm}));" for n, m, q, pm in cases]
    (tmp_path / "sizes.c").write_text('#include <stdio.h>\n#include "mpcgen_box.h"\nint main(void)\n{\n'
                                      + "\n".join(lines) + "\n    return 0;\n}\n")
    subprocess.run(["gcc", "-std=c99", f"-I{tmp_path}", str(tmp_path / "sizes.c"), "-o", str(tmp_path / "sizes")],
                   check=True)
    got = subprocess.run([str(tmp_path / "sizes")], capture_output=True, text=True, check=True).stdout.split("\n")
    rng = np.random.default_rng(0)
    for (n, m, q, pm), line in zip(cases, got):
        M = rng.standard_normal((n, n))
        ws = BoxQPWorkspace(M @ M.T + np.eye(n), np.eye(m, n) if m else None, pdas_max=pm,
                            q_max=min(n, m) if q is None else q)
        assert tuple(int(v) for v in line.split()) == box_work_sizes(ws)


def test_numeric_and_invalid_statuses_are_python_s(objects, tmp_path):
    """|x| = 1e300 in one column hides a violation of 0.1 in another: NUMERIC in C as in Python; NaN and
    infinite data INVALID without touching the kept set (the next warm solve is Python's too)."""
    H, A = np.eye(2), np.array([[1.0, 0.0]])
    ws = BoxQPWorkspace(H, A)
    x0s = [[0.9, 1e300], [0.9, 1e3], [0.5, 0.0], [np.inf, 0.0], [0.9, 1e3]]
    los = [[-0.8], [-0.8], [np.nan], [-0.8], [-0.8]]
    his = [[0.8], [0.8], [0.8], [0.8], [0.8]]
    keeps, mis = [1] * 5, [ws.max_iter_default] * 5
    folder, obj = objects["double", "O2"]
    exe = build_box_check(ws, tmp_path / "numeric", "double", BUILDS["O2"], STRICT_FLAGS, solver_obj=obj)
    c = run_box_check(exe, ws, x0s, los, his, keeps, mis)
    py = python_runs(ws, np.array(x0s), np.array(los), np.array(his), keeps, mis)
    assert [p[0] for p in py] == [QPStatus.NUMERIC, QPStatus.SOLVED, QPStatus.INVALID, QPStatus.INVALID,
                                  QPStatus.SOLVED]
    compare(ws, c, py, "numeric/invalid")
