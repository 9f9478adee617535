"""mpcgen bench: every piece run once with tiny repeat counts (nothing is asserted about time)."""

import json
import os

import numpy as np
import pytest

from conftest import ROOT, require_tool
from shipped import tank_bench_run
from mpcgen.bench import BenchOptions
from mpcgen.bench.rows import Row, RunData, Stats, mode_result

TANK = ROOT / "problems" / "tank_ogpc_constrained.toml"
CI = os.environ.get("CI") == "true"


@pytest.fixture(scope="module")
def tank():
    from mpcgen.bench.sequences import problem_sequence

    return problem_sequence(TANK, steps=20)


@pytest.fixture(scope="module")
def seq(tank):
    return tank[1]


# ------------------------------------------------------------------------------------------ sequences

def test_sequence_records_every_qp_of_the_closed_loop(tank, seq):
    built, s = tank
    qp = built.controller.qp
    assert s.P.shape == (20, qp.np) and s.f.shape == (20, qp.nz) and s.lo.shape == s.hi.shape == (20, qp.nc)
    assert "solve_qp" not in vars(built.controller)            # the instance wrapper is gone afterwards
    for k in (0, 7, 19):
        _, f, _, lo, hi = qp.at(s.P[k])
        assert np.allclose(s.f[k], f)
        assert np.allclose(s.z_unc[k], qp.unconstrained(s.P[k]), atol=1e-10)
        Az = qp.Ac @ s.z_ref[k]
        assert np.all(Az >= s.lo[k] - 1e-9) and np.all(Az <= s.hi[k] + 1e-9)
    assert s.active.max() > 0                                    # the set-point step saturates the pump
    summ = s.summary()
    assert summ["K"] == 20 and summ["reference"].startswith("daqp")


@pytest.mark.parametrize("name", ["tank_clarke_constrained", "maglev_mpc"])
def test_sequence_of_the_other_qp_controllers(name):
    from mpcgen.bench.sequences import problem_sequence

    built, s = problem_sequence(ROOT / "problems" / f"{name}.toml", steps=8)
    assert len(s) == 8 and s.z_ref.shape == (8, built.controller.qp.nz)
    assert "solve_qp" not in vars(built.controller)


def test_problem_without_a_qp_is_refused():
    from mpcgen.bench.sequences import NoQPError, problem_sequence

    with pytest.raises(NoQPError, match="solves no QP"):
        problem_sequence(ROOT / "problems" / "tank_ogpc.toml", steps=3)


# ------------------------------------------------------------------------------------------ Python backends

def test_python_backends_give_one_row_per_backend_and_mode(seq):
    from mpcgen.bench.python_backends import PythonBackends

    pb = PythonBackends(seq, ("daqp", "osqp", "quadprog", "proxsuite"), (1e-3, 1e-5))
    keys = [r.key for r in pb.templates()]
    assert "daqp|defaults|Python" in keys and "osqp|eps 1e-05|Python" in keys and "quadprog|exact|Python" in keys
    assert any(k.startswith("qpsolvers/daqp") for k in keys)
    for r in pb.missing:
        assert r.reason == "not installed" or r.reason.startswith("not available")
    out = pb.run_once()
    assert set(out) == set(keys)
    for key, modes in out.items():
        assert "cold" in modes and (("warm" in modes) == (key.split("|")[0] in ("daqp", "osqp", "proxsuite")))
        for mode, data in modes.items():
            res = mode_result([data], seq.z_ref)
            assert res.time.n == len(seq) and res.failed == 0
            exact = key.split("|")[0] in ("daqp", "quadprog", "qpsolvers/daqp", "qpsolvers/quadprog")
            assert res.max_dev < (1e-9 if exact else 1e-2)
    assert out["daqp|defaults|Python"]["warm"].own_times is not None


def test_proxsuite_warm_pass_right_after_setup_and_repeated(seq):
    # ProxQP segfaulted when warm-started (WARM_START_WITH_PREVIOUS_RESULT) before its first factorization:
    # the warm pass ran first, straight after init and an update.  .[test] installs it, so CI must have it.
    if not CI:
        pytest.importorskip("proxsuite")
    from mpcgen.bench.python_backends import PythonBackends

    pb = PythonBackends(seq, ("proxsuite",), qpsolvers=False)
    assert not pb.missing and [b.solver for b in pb.backends] == ["proxsuite"]
    (key,) = [r.key for r in pb.templates()]
    scale = max(1.0, np.abs(seq.z_ref).max())
    for _ in range(2):             # the second warm pass follows a cold pass on the same QP object
        modes = pb.run_once()[key]
        assert set(modes) == {"warm", "cold"}
        for data in modes.values():
            assert data.ok.all() and np.all(data.iterations >= 1) and np.all(data.own_times > 0)
            assert np.max(np.abs(data.z - seq.z_ref)) < 1e-4 * scale     # eps_abs 1e-5 with the gap test
        assert np.median(modes["warm"].iterations[1:]) < np.median(modes["cold"].iterations)   # really warm


# ------------------------------------------------------------------------------------------ C drivers

@pytest.fixture(scope="module")
def osqp_gen(seq, tmp_path_factory):
    require_tool("gcc")
    from mpcgen.bench.osqp_codegen import OsqpCodegen

    return OsqpCodegen(seq, 1e-5, ("gcc -O2",), tmp_path_factory.mktemp("osqp"))


def test_osqp_codegen_builds_and_matches_the_reference(seq, osqp_gen):
    out = osqp_gen.run_once()
    assert list(out) == ["osqp-codegen|eps 1e-05|gcc -O2"]
    for mode, data in out["osqp-codegen|eps 1e-05|gcc -O2"].items():
        assert data.ok.all() and np.all(data.times > 0) and np.all(data.iterations >= 1)
        scale = max(1.0, np.abs(seq.z_ref).max())
        assert np.max(np.abs(data.z - seq.z_ref)) < 1e-3 * scale     # OSQP's eps 1e-5, not exact
    assert "rho fixed" in osqp_gen.note


_STUB_H = """#ifndef STUB_H
#define STUB_H
typedef @REAL@ stub_real;
#define STUB_NZ @NZ@
#define STUB_NP @NP@
typedef enum { STUB_SOLVED = 0 } stub_status;
typedef struct { int qp_iter; int warm; } stub_workspace;
void stub_init(stub_workspace *ws);
stub_status stub_solve_qp(stub_workspace *ws, const stub_real *p, stub_real *z);
void stub_qp_forget(stub_workspace *ws);
#endif
"""

_STUB_C = """#include "stub.h"
static const stub_real K[STUB_NZ * STUB_NP] = { @K@ };
void stub_init(stub_workspace *ws) { ws->qp_iter = -1; ws->warm = 0; }
void stub_qp_forget(stub_workspace *ws) { ws->warm = 0; }
stub_status stub_solve_qp(stub_workspace *ws, const stub_real *p, stub_real *z)
{
    int i, j;
    for (i = 0; i < STUB_NZ; ++i) {
        stub_real s = 0;
        for (j = 0; j < STUB_NP; ++j) { s -= K[i * STUB_NP + j] * p[j]; }
        z[i] = s;
    }
    ws->qp_iter = ws->warm ? 1 : 7;   /* 7 after a forget, 1 when warm: the driver's protocol shows */
    ws->warm = 1;
    return STUB_SOLVED;
}
"""


def _write_stub(folder, K, real):
    (folder / "include").mkdir(parents=True)
    (folder / "src").mkdir()
    nz, npar = K.shape
    (folder / "include" / "stub.h").write_text(_STUB_H.replace("@REAL@", real).replace("@NZ@", str(nz))
                                               .replace("@NP@", str(npar)))
    (folder / "src" / "stub.c").write_text(_STUB_C.replace("@K@", ", ".join(repr(float(v)) for v in K.ravel())))
    return folder


@pytest.mark.parametrize("real", ["double", "float"])
def test_c_driver_on_a_stub_matches_numpy(seq, real, tmp_path):
    require_tool("gcc")
    from mpcgen.bench.c_driver import CDriver

    K = -seq.gain          # z = -K p: the unconstrained law without its (zero) offset
    folder = _write_stub(tmp_path / "stub", K, real)
    drv = CDriver(folder, seq, "mpcgen", ("gcc -O2", "gcc -O3 -march=native"), tmp_path)
    assert drv.prefix == "stub" and drv.precision == real
    out = drv.run_once()
    assert set(out) == {"mpcgen|double|gcc -O2", "mpcgen|double|gcc -O3 -march=native"} if real == "double" \
        else {"mpcgen|float|gcc -O2", "mpcgen|float|gcc -O3 -march=native"}
    P = seq.P.astype(np.float32).astype(float) if real == "float" else seq.P
    expected = -(P @ K.T)
    tol = 1e-12 if real == "double" else 1e-5 * max(1.0, np.abs(expected).max())
    for modes in out.values():
        warm, cold = modes["warm"], modes["cold"]
        for data in (warm, cold):
            assert data.ok.all() and np.all(data.times > 0)
            assert np.max(np.abs(data.z - expected)) < tol
        assert warm.iterations[0] == 7 and np.all(warm.iterations[1:] == 1)   # in order, after one forget
        assert np.all(cold.iterations == 7)                                     # forget before each solve


def test_floor_folder_is_the_unconstrained_minimiser(seq, tmp_path):
    require_tool("gcc")
    from mpcgen.bench.c_driver import CDriver, write_floor_folder

    folder = write_floor_folder(seq.gain, seq.offset, tmp_path / "floor")
    data = CDriver(folder, seq, "floor", ("gcc -O2",), tmp_path).run_once()["floor|double|gcc -O2"]
    assert np.max(np.abs(data["cold"].z - seq.z_unc)) < 1e-12 * max(1.0, np.abs(seq.z_unc).max())


def test_callgrind_counts_instructions_per_solve(seq, osqp_gen, tmp_path):
    require_tool("valgrind")
    require_tool("gcc")
    from mpcgen.bench.c_driver import CDriver, write_floor_folder
    from mpcgen.bench.callgrind import count_instructions

    folder = write_floor_folder(seq.gain, seq.offset, tmp_path / "floor")
    drv = CDriver(folder, seq, "floor", ("gcc -O2",), tmp_path)
    counts = count_instructions(drv.command("gcc -O2", tmp_path / "o.bin"), len(seq))
    assert set(counts) == {"warm", "cold"}
    assert all(v.shape == (len(seq),) and np.all(v > 0) for v in counts.values())
    assert np.ptp(counts["cold"]) == 0        # a fixed matrix-vector product: the same count every solve
    osqp = count_instructions(osqp_gen.command("gcc -O2", tmp_path / "o2.bin"), len(seq))
    assert np.all(osqp["warm"] > 0) and np.all(osqp["cold"] > 0)


def test_qemu_cost_on_the_cortex_m4(seq, tmp_path):
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm"):
        require_tool(tool)
    from mpcgen.bench.c_driver import write_floor_folder
    from mpcgen.bench.qemu_cost import QemuCost

    folder = write_floor_folder(seq.gain, seq.offset, tmp_path / "floor", precision="float")
    q = QemuCost(folder, seq, tmp_path)
    first, second = q.run(), q.run()
    assert q.sizes["flash"] > 0 and q.sizes["workspace"] > 0 and q.sizes["ram"] >= q.sizes["workspace"]
    for mode in ("warm", "cold"):
        assert np.all(first[mode].times > 0)
        assert np.array_equal(first[mode].times, second[mode].times)      # -icount: deterministic
        assert np.max(np.abs(first[mode].z - seq.z_unc)) < 1e-4 * max(1.0, np.abs(seq.z_unc).max())
    assert "not cycles" in q.note


# ------------------------------------------------------------------------------------------ scaling

def test_scaling_instance_and_its_problem_file(tmp_path):
    from mpcgen.bench.scaling import active_fraction, make_instance, write_problem_files
    from mpcgen.bench.sequences import record_parameters
    from mpcgen.app.problem import build, load_problem

    inst = make_instance(2, 10, 0, steps=6)
    assert inst.sysd.is_stable() and inst.seq.P.shape == (6, 4 + 2 + 2) and inst.seq.nz == 20
    assert 0.4 <= inst.factor <= 1.3 and np.all(inst.bound > 0)
    built = build(load_problem(write_problem_files(inst, tmp_path)))
    assert np.allclose(built.controller.qp.H, inst.mpc.qp.H, rtol=1e-12, atol=1e-12)
    assert np.allclose(record_parameters(built), inst.seq.P, atol=1e-10)
    assert active_fraction([inst]) in (0.0, 1.0)


def test_bench_scaling_pools_instances():
    from mpcgen.bench.suite import bench_scaling

    opts = BenchOptions(against=("daqp",), repeat=1, qemu=False, callgrind=False)
    res = bench_scaling(opts, instances=2, steps=5, grid=((1, 10),))
    c = res.config(1, 10)
    assert c["instances"] == 2 and c["qps"] == 10 and 0.0 <= res.active_fraction <= 1.0
    daqp = next(r for r in c["rows"] if r.solver == "daqp")
    assert daqp.warm.time.n == 10 and daqp.warm.max_dev < 1e-9
    assert "instances" in res.notes[0]


# ------------------------------------------------------------------------------------------ targets, report

def _mode(t, own=None, ir=None):
    from mpcgen.bench.rows import ModeResult

    return ModeResult(time=Stats(t, t, t, 1), own_time=None if own is None else Stats(own, own, own, 1),
                      instructions=None if ir is None else Stats(ir, ir, ir, 1), max_dev=1e-14)


def _row(solver, setting, build, warm, cold):
    return Row(solver, setting, build, warm=_mode(*warm), cold=_mode(*cold))


def test_targets_say_met_missed_or_not_measured():
    from mpcgen.bench.suite import BenchResult, ProblemResult
    from mpcgen.bench.targets import evaluate_targets

    rows = [_row("mpcgen", "double", "gcc -O2", warm=(0.5e-6, None, 2000), cold=(4e-6, None, 9000)),
            _row("daqp", "defaults", "Python", warm=(5e-6, 0.5e-6), cold=(9e-6, 6e-6)),
            Row("osqp-codegen", "eps 1e-05", "gcc -O2", available=False, reason="not installed")]
    seq = {"K": 1, "nz": 1, "nc": 1, "np": 1, "samples_with_active": 0, "active_max": 0, "reference": "x"}
    res = BenchResult({}, "mpcgen bench", {}, [ProblemResult("maglev_mpc", "x.toml", seq, rows)])
    verdicts = [t.verdict for t in evaluate_targets(res)]
    assert verdicts[0].startswith("met (2x") and verdicts[1].startswith("met (1.5x")
    assert verdicts[2].startswith("met (2.5x")
    assert verdicts[3] == "missed by 1.33x"                       # 6 us / 4 us = 1.5x < 2x
    assert verdicts[4].startswith("not measured: osqp-codegen eps 1e-05 gcc -O2: not installed")
    assert verdicts[5].startswith("met")


def test_cli_bench_smoke_json_and_markdown():
    res, tmp_path = tank_bench_run()      # bench TANK --steps 12 --json --out, once per session (tests/shipped.py)
    out = json.loads(res.stdout)
    assert res.returncode == 0, res.stderr
    assert set(out) >= {"machine", "command", "options", "problems", "scaling", "targets", "seconds"}
    assert out["machine"]["cpu"] and out["scaling"] is None
    (p,) = out["problems"]
    assert p["name"] == "tank_ogpc_constrained" and p["sequence"]["K"] == 12
    solvers = {r["solver"] for r in p["rows"]}
    assert {"mpcgen", "floor", "osqp-codegen", "daqp", "osqp", "quadprog", "proxsuite"} <= solvers
    for r in p["rows"]:
        assert set(r) >= {"solver", "setting", "build", "available", "reason", "warm", "cold", "note"}
        if r["available"]:
            assert r["cold"]["time"]["median"] > 0
        else:
            assert r["reason"].startswith(("not installed", "not available"))
    assert {t["problem"] for t in out["targets"]} == {"tank_ogpc_constrained", "start-up"}
    assert set(out["startup"]) == {"mpcgen --help", "import mpcgen"}
    assert all(set(t) >= {"what", "limit", "value", "met", "verdict"} for t in out["targets"])
    md = (tmp_path / "bench.md").read_text()
    assert "| solver | setting | build | warm us |" in md and "## Closing note" in md and "machine:" in md
    saved = json.loads((tmp_path / "bench.json").read_text())
    assert saved["problems"][0]["name"] == "tank_ogpc_constrained"
    if CI:     # .ci/run installs valgrind, the ARM toolchain and QEMU: their figures must be there
        floor = next(r for r in p["rows"] if r["solver"] == "floor" and r["build"] == "gcc -O2")
        assert floor["warm"]["instructions"]["median"] > 0
        assert any(r["available"] for r in p["m4"])


def test_report_tables_are_rectangular(seq):
    from mpcgen.bench.report import host_table, markdown, targets_table
    from mpcgen.bench.suite import BenchResult, ProblemResult
    from mpcgen.bench.targets import evaluate_targets

    data = RunData(np.full(len(seq), 1e-6), np.ones(len(seq)), seq.z_ref, np.ones(len(seq), dtype=bool))
    rows = [Row("mpcgen", "double", "gcc -O2", warm=mode_result([data], seq.z_ref),
                cold=mode_result([data], seq.z_ref), note="n"),
            Row("proxsuite", "defaults", "Python", available=False, reason="not installed")]
    res = BenchResult({"cpu": "test"}, "mpcgen bench", {}, [ProblemResult(seq.name, "x", seq.summary(), rows)])
    res.targets = evaluate_targets(res)
    for title, headers, cells, notes in (host_table(res.problems[0]), targets_table(res.targets)):
        assert title and all(len(c) == len(headers) for c in cells)
    assert "not installed" in markdown(res)


@pytest.mark.parametrize("args, message", [
    (["--against", "cvxgen"], "--against 'cvxgen': unknown solver"),
    (["no/such/problem.toml"], "no/such/problem.toml"),
    ([str(ROOT / "problems" / "tank_ogpc.toml"), "--no-scaling", "--json", "--repeat", "1"], "solves no QP"),
])
def test_cli_bench_bad_input_exits_2(args, message, capsys):
    from mpcgen.cli import main

    assert main(["bench", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_footprint_of_shipped_problems_and_its_table():
    """Flash/RAM/stack on the Cortex-M4F for a closed-form law and a QP controller, float and double;
    the float tank GPC fits the 8 KiB / 2 KiB of the benchmark issue, the QP one reports what it takes."""
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-size"):
        require_tool(tool)
    from mpcgen.bench.footprint import footprints, shipped_problems
    from mpcgen.bench.report import footprint_table

    names = {p.stem for p in shipped_problems()}
    assert {"tank_ogpc", "tank_ogpc_constrained", "first_order_stc", "maglev_mpc"} <= names
    rows = footprints([ROOT / "problems" / "tank_ogpc.toml", ROOT / "problems" / "tank_ogpc_constrained.toml"])
    by = {(r["problem"], r["precision"]): r for r in rows}
    assert len(rows) == 4
    small = by["tank_ogpc", "float"]
    assert small["qp"] == 0 and 0 < small["flash"] <= 8 * 1024 and 0 < small["ram"] <= 2 * 1024
    big = by["tank_ogpc_constrained", "float"]
    assert big["qp"] == 30 and big["flash"] > small["flash"] and big["ram"] > big["workspace"] - 1
    assert by["tank_ogpc_constrained", "double"]["workspace"] > big["workspace"]
    assert big["stack"] > 0
    title, headers, cells, notes = footprint_table(rows)
    assert len(cells) == 4 and all(len(c) == len(headers) for c in cells)
