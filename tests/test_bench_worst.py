"""mpcgen bench, worst case (issue 13): spread statistics, the hard bench problems, DAQP's own C, the floor,
the reference and active-bound fixes, the worst-case table and targets.  Small sequences; nothing about time."""

import json
import os
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import ROOT, require_tool
from shipped import tank_bench_run

from mpcgen.bench.rows import ModeResult, Row, RunData, Stats, mode_result

TANK = ROOT / "problems" / "tank_ogpc_constrained.toml"


@pytest.fixture(scope="module")
def seq():
    from mpcgen.bench.sequences import problem_sequence

    return problem_sequence(TANK, steps=14)[1]


# ------------------------------------------------------------------------------------------ statistics

def test_stats_median_p95_max_and_max_after_the_first():
    s = Stats.of([100.0, 1.0, 2.0, 3.0, np.nan, 4.0])
    assert (s.median, s.min, s.max, s.n) == (3.0, 1.0, 100.0, 5)
    assert s.p95 == pytest.approx(np.percentile([100.0, 1, 2, 3, 4], 95))
    assert s.max_after_first == 4.0
    assert Stats.of([7.0]).max_after_first == 7.0
    assert Stats.of([np.nan, np.nan]) is None
    d = s.as_dict()
    assert set(d) == {"median", "p95", "min", "max", "max_after_first", "n"}
    json.dumps(d, allow_nan=False)


def test_mode_result_takes_the_spread_of_the_fastest_repeat_per_qp():
    z = np.zeros((4, 1))
    a = RunData(np.array([9.0, 1.0, 5.0, 2.0]), np.ones(4), z, np.ones(4, dtype=bool))
    b = RunData(np.array([8.0, 3.0, 1.0, 2.0]), np.ones(4), z, np.ones(4, dtype=bool))
    r = mode_result([a, b], z)
    assert r.time.max == 8.0 and r.time.max_after_first == 2.0 and r.time.median == 1.5


# ------------------------------------------------------------------------------------------ sequence fixes

def test_slack_rows_at_zero_are_not_active_bounds():
    from mpcgen.bench.sequences import _active
    from mpcgen.qp.dense import RowKind

    qp = SimpleNamespace(Ac=np.eye(2), nc=2, row_kinds=[RowKind.SLACK, RowKind.AMPLITUDE])
    lo, hi = np.array([0.0, -1.0]), np.array([np.inf, 1.0])
    assert _active(qp, np.array([0.0, 0.5]), lo, hi) == 0          # only the slack row is at its bound
    assert _active(qp, np.array([0.0, 1.0]), lo, hi) == 1
    assert _active(qp, np.array([0.3, 1.0]), lo, hi) == 1


def test_reference_needs_daqp_exit_flag_1(seq, monkeypatch):
    """DAQP's flag 4 ("solved with constraint violation") is no reference: quadprog gives it instead."""
    import daqp

    from mpcgen.bench.sequences import reference_solutions

    real = daqp.solve
    calls = []

    def flag4(*args, **kwargs):
        x, fval, flag, info = real(*args, **kwargs)
        calls.append(flag)
        return x, fval, 4 if len(calls) % 2 else flag, info

    monkeypatch.setattr(daqp, "solve", flag4)
    K = 6
    z, which = reference_solutions(seq.qp, seq.f[:K], seq.lo[:K], seq.hi[:K])
    assert "quadprog for 3 of 6" in which and "daqp (primal_tol 1e-12) for 3 of 6" in which
    assert np.max(np.abs(z - seq.z_ref[:K])) < 1e-9


# ------------------------------------------------------------------------------------------ hard problems

def test_hard_sequences_are_bench_problems():
    from mpcgen.app.problem import load_problem
    from mpcgen.bench import DEFAULT_PROBLEMS
    from mpcgen.bench.worst_case import HARD, HARD_DIR

    for name in HARD:
        path = HARD_DIR / f"{name}.toml"
        assert load_problem(path).name == name
        assert any(p.endswith(f"{name}.toml") and (ROOT / p).is_file() for p in DEFAULT_PROBLEMS)


@pytest.mark.parametrize("name, nz", [("tank_square", 30), ("maglev_6v5", 20), ("random_m2_n100_tight", 200)])
def test_hard_sequences_bind_their_bounds(name, nz):
    from mpcgen.bench.sequences import problem_sequence
    from mpcgen.bench.worst_case import HARD_DIR

    steps = {"tank_square": 60, "maglev_6v5": 30, "random_m2_n100_tight": 6}[name]
    _, s = problem_sequence(HARD_DIR / f"{name}.toml", steps=steps)
    assert s.nz == nz and len(s) == steps and s.reference.startswith("daqp")
    assert s.active.max() > 0
    if name == "random_m2_n100_tight":
        assert np.median(s.active) >= 50                  # most of the horizon at a bound


# ------------------------------------------------------------------------------------------ DAQP C, floor

def test_split_bounds_puts_the_box_rows_first_as_simple_bounds():
    from mpcgen.bench.daqp_c import split_bounds

    A = np.array([[0.0, 2.0, 0.0], [1.0, -1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 0.0]])
    lo = np.array([[-2.0, -1.0, -0.5, -np.inf]])
    hi = np.array([[4.0, 1.0, 0.8, 1.0]])
    perm, ms, general, blo, bhi = split_bounds(A, lo, hi)
    assert list(perm) == [1, 0, 2] and ms == 1 and list(general) == [1, 3]
    assert blo[0, 0] == -0.8 and bhi[0, 0] == 0.5                 # [-1, 2] ∩ [-0.8, 0.5]
    assert list(blo[0, 1:]) == [-1.0, -1e30] and list(bhi[0, 1:]) == [1.0, 1.0]


def test_daqp_c_without_its_sources_is_one_line(tmp_path, monkeypatch):
    from mpcgen.bench.daqp_c import daqp_sources
    from mpcgen.errors import BenchError

    monkeypatch.setenv("MPCGEN_DAQP_SDIST", str(tmp_path / "missing.tar.gz"))
    with pytest.raises(BenchError) as exc:
        daqp_sources(tmp_path / "cache")
    assert "DAQP C" in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(BenchError, match="downloads are off"):
        monkeypatch.delenv("MPCGEN_DAQP_SDIST")
        daqp_sources(tmp_path / "cache2", download=False)


def test_daqp_c_row_is_unavailable_with_the_reason(seq, tmp_path, monkeypatch):
    from mpcgen.bench import BenchOptions
    from mpcgen.bench.suite import _timed_benches

    monkeypatch.setenv("MPCGEN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("MPCGEN_DAQP_SDIST", str(tmp_path / "missing.tar.gz"))
    opts = BenchOptions(against=("daqp",), builds=("gcc -O2",), precisions=(), qpsolvers=False)
    benches, missing = _timed_benches(seq, {}, opts, tmp_path)
    (row,) = [r for r in missing if r.solver == "daqp-c"]
    assert row.reason.startswith("not available: DAQP C: MPCGEN_DAQP_SDIST=")


def _daqp_or_skip():
    from mpcgen.bench.daqp_c import daqp_sources
    from mpcgen.errors import BenchError

    require_tool("gcc")
    try:
        return daqp_sources()
    except BenchError as exc:              # .ci/run downloads the sdist (MPCGEN_DAQP_SDIST): CI has it
        if os.environ.get("CI") == "true":
            pytest.fail(f"{exc} (required in CI)")
        pytest.skip(str(exc))


def test_daqp_c_solves_the_sequence_warm_and_cold(seq, tmp_path):
    _daqp_or_skip()
    from mpcgen.bench.daqp_c import DaqpC

    d = DaqpC(seq, ("gcc -O2",), tmp_path)
    out = d.run_once()[d.key("gcc -O2")]
    for mode in ("warm", "cold"):
        res = mode_result([out[mode]], seq.z_ref)
        assert res.failed == 0 and res.max_dev < 1e-8
    assert out["cold"].iterations.sum() >= out["warm"].iterations.sum()
    assert "simple bounds" in d.note


def test_floor_active_is_exact_on_the_final_active_set(seq, tmp_path):
    require_tool("gcc")
    from mpcgen.bench.floor_active import FloorActive

    fl = FloorActive(seq, ("gcc -O2",), tmp_path)
    assert fl.active.any()
    out = fl.run_once()[fl.key("gcc -O2")]
    res = mode_result([out["warm"]], seq.z_ref)
    assert res.failed == 0 and res.max_dev < 1e-10                 # the check passes at every QP


def test_box_c_row_solves_the_sequence_as_python_warm_and_cold(seq, tmp_path):
    """The mpcgen-box row (the C bound-row solver): every QP solved, equal to the reference and to
    mpcgen.qp.box's solve_box (keep in order warm, cold), iterations included."""
    require_tool("gcc")
    from mpcgen.bench.box_c import BoxC
    from mpcgen.qp.box import solve_box

    b = BoxC(seq, ("gcc -O2",), tmp_path)
    out = b.run_once()[b.key("gcc -O2")]
    K, k0 = seq.qp.parametric_solution()
    for mode, keep in (("warm", True), ("cold", False)):
        res = mode_result([out[mode]], seq.z_ref)
        assert res.failed == 0 and res.max_dev < 1e-9
        b.ws.forget()
        for k in range(len(seq)):
            r = solve_box(b.ws, seq.lo[k], seq.hi[k], x0=-(K @ seq.P[k] + k0), keep=keep)
            assert r.iterations == out[mode].iterations[k]
            assert np.max(np.abs(r.x - out[mode].z[k])) <= 1e-12 * max(1.0, np.max(np.abs(r.x)))


def test_worst_case_instructions_of_daqp_c_and_the_floor(seq, tmp_path):
    require_tool("valgrind")
    _daqp_or_skip()
    from mpcgen.bench.box_c import BoxC
    from mpcgen.bench.callgrind import count_instructions
    from mpcgen.bench.daqp_c import DaqpC
    from mpcgen.bench.floor_active import FloorActive

    for drv in (DaqpC(seq, ("gcc -O2",), tmp_path), FloorActive(seq, ("gcc -O2",), tmp_path),
                BoxC(seq, ("gcc -O2",), tmp_path)):
        counts = count_instructions(drv.command("gcc -O2", tmp_path / "cg.bin"), len(seq))
        assert counts["warm"].shape == (len(seq),) and np.all(counts["cold"] > 0)


# ------------------------------------------------------------------------------------------ table, targets

def _mode(ir_median, ir_max):
    st = Stats(ir_median, ir_median, ir_max, 10, ir_max, ir_max)
    return ModeResult(time=Stats(1e-6, 1e-6, 2e-6, 10, 2e-6, 2e-6), instructions=st, max_dev=1e-14)


def _result(name, mpcgen_max, daqp_max, floor_max):
    from mpcgen.bench.suite import BenchResult, ProblemResult

    rows = [Row("mpcgen", "double", "gcc -O2", warm=_mode(1000, mpcgen_max), cold=_mode(2000, mpcgen_max)),
            Row("floor-active", "double", "gcc -O2", warm=_mode(500, floor_max), cold=_mode(500, floor_max)),
            Row("daqp-c", "defaults", "gcc -O2", warm=_mode(900, daqp_max), cold=_mode(3000, daqp_max)),
            Row("osqp", "eps 1e-05", "Python", available=False, reason="not installed")]
    seq = {"K": 10, "nz": 2, "nc": 2, "np": 1, "samples_with_active": 3, "active_max": 2, "reference": "x"}
    return BenchResult({"cpu": "test"}, "mpcgen bench", {}, [ProblemResult(name, "x.toml", seq, rows)])


def test_worst_case_targets_are_on_the_maximum():
    from mpcgen.bench.targets import evaluate_targets

    res = _result("tank_square", mpcgen_max=30_000, daqp_max=200_000, floor_max=12_000)
    t = {x.what: x for x in evaluate_targets(res)}
    assert t["warm: max instructions per solve <= 3x the floor's max"].value == 2.5
    assert t["warm: max instructions per solve <= 3x the floor's max"].met
    d = t["cold: max instructions per solve <= 1/5 of DAQP C's max"]
    assert d.value == pytest.approx(0.15) and d.met and "DAQP C 200,000" in d.note
    res = _result("random_m2_n100_tight", mpcgen_max=30_000, daqp_max=200_000, floor_max=12_000)
    t = {x.what: x for x in evaluate_targets(res)}
    assert t["warm: max instructions per solve <= 1/10 of DAQP C's max"].met is False


def test_worst_table_has_median_p95_max_and_the_warm_max_after_the_first():
    from mpcgen.bench.report import markdown, worst_table
    from mpcgen.bench.targets import evaluate_targets

    res = _result("tank_square", 30_000, 200_000, 12_000)
    res.targets = evaluate_targets(res)
    title, headers, cells, notes = worst_table(res.problems[0])
    assert "worst case" in title and all(len(c) == len(headers) for c in cells)
    assert [c[0] for c in cells] == ["mpcgen", "floor-active", "daqp-c"]
    assert cells[0][3] == "1,000 / 30,000 / 30,000" and cells[0][4] == "30,000"
    md = markdown(res)
    assert "worst case per solve" in md and "max instructions per solve <= 3x" in md
    json.dumps(res.as_dict(), allow_nan=False)


def test_opcounts_of_the_python_methods_and_their_table(seq):
    from mpcgen.bench.report import opcount_table
    from mpcgen.bench.suite import ProblemResult, opcount_summary

    ops = opcount_summary(seq)
    for m in ("gi", "box", "floor"):
        for mode in ("warm", "cold"):
            st = ops["methods"][m][mode]
            assert 0 < st["median"] <= st["p95"] <= st["max"] and st["max_after_first"] <= st["max"]
    assert ops["error"]["box/warm"] < 1e-12 and ops["error"]["box/cold"] < 1e-12
    assert ops["methods"]["box"]["warm"]["max"] < ops["methods"]["gi"]["warm"]["max"]
    json.dumps(ops, allow_nan=False)
    title, headers, cells, notes = opcount_table(ProblemResult(seq.name, "x", seq.summary(), [], opcounts=ops))
    assert len(cells) == 6 and all(len(c) == len(headers) for c in cells) and "a model" in title


def _no_constant(name):
    raise ValueError(f"not strict JSON: {name}")


def test_cli_bench_json_is_strict_and_has_the_worst_case():
    res, _ = tank_bench_run()             # the session's one bench run of the tank against every solver
    out = json.loads(res.stdout, parse_constant=_no_constant)
    assert res.returncode == 0, res.stderr
    (p,) = out["problems"]
    rows = {r["solver"]: r for r in p["rows"] if r["build"] == "gcc -O2"}
    assert {"mpcgen", "mpcgen-box", "floor", "floor-active", "daqp-c"} <= set(rows)
    assert rows["floor-active"]["available"] and rows["mpcgen-box"]["available"]
    w = rows["mpcgen"]["warm"]["time"]
    assert w["median"] <= w["p95"] <= w["max"] and w["max_after_first"] <= w["max"]
    if not rows["daqp-c"]["available"]:
        assert rows["daqp-c"]["reason"].startswith("not available: DAQP C") and "\n" not in rows["daqp-c"]["reason"]
    assert p["opcounts"]["methods"]["box"]["warm"]["max"] > 0
    assert any("max instructions per solve" in t["what"] for t in out["targets"])


def test_daqp_sources_from_a_given_sdist_extract_only_csrc(tmp_path, monkeypatch):
    from mpcgen.bench.daqp_c import cache_dir, daqp_sources

    have = sorted(cache_dir().glob("daqp-*.tar.gz"))
    if not have:
        pytest.skip("no DAQP sdist in the cache")
    monkeypatch.setenv("MPCGEN_DAQP_SDIST", str(have[-1]))
    csrc = daqp_sources(tmp_path / "cache")
    assert (csrc / "src" / "daqp.c").is_file() and (csrc / "include" / "api.h").is_file()
    assert {p.name for p in csrc.iterdir()} <= {"src", "include", "CMakeLists.txt"}
    assert daqp_sources(tmp_path / "cache") == csrc                      # cached
