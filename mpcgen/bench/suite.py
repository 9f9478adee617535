"""The benchmark run: every row of every table from one invocation.

:func:`bench_problem` records a problem's closed-loop QP sequence
(:mod:`~mpcgen.bench.sequences`), generates its C (double and float) with
:func:`mpcgen.codegen.generate`, and times on that one sequence: the
generated solver through :mod:`~mpcgen.bench.c_driver`, the C bound-row
solver (:mod:`~mpcgen.bench.box_c`), the floor (the
unconstrained law), OSQP's generated code (:mod:`~mpcgen.bench.osqp_codegen`)
and the Python backends (:mod:`~mpcgen.bench.python_backends`).  The repeats
are interleaved: each repeat runs every timed bench once, in a rotated
order, so a slow phase of the machine hits all rows alike.  Then callgrind
counts instructions of the ``-O2`` C builds (:mod:`~mpcgen.bench.callgrind`)
and QEMU runs the C on the Cortex-M4F (:mod:`~mpcgen.bench.qemu_cost`).
:func:`bench_scaling` does the same on the random plants of
:mod:`~mpcgen.bench.scaling`, pooled per (m, N).  :func:`run_bench` runs it
all and evaluates the targets (:mod:`~mpcgen.bench.targets`).

A row that cannot be measured says why ("not installed", "not available:
<reason>"); nothing is silently left out.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import MpcgenError
from .native import BUILDS, BenchError
from .rows import Row, RunData, Stats, mode_result, unavailable_row

__all__ = ["BenchOptions", "ProblemResult", "opcount_summary", "ScalingResult", "BenchResult", "ALL_AGAINST", "DEFAULT_PROBLEMS",
           "generate_folders", "bench_sequence", "bench_problem", "bench_scaling", "run_bench"]

ALL_AGAINST = ("osqp", "osqp-codegen", "daqp", "quadprog", "proxsuite")
#: The shipped problems of the median targets, then the hard sequences of issue 13 (worst case).
DEFAULT_PROBLEMS = ("problems/tank_ogpc_constrained.toml", "problems/maglev_mpc.toml",
                    "mpcgen/bench/problems/tank_square.toml", "mpcgen/bench/problems/maglev_6v5.toml",
                    "mpcgen/bench/problems/random_m2_n100_tight.toml")


@dataclass
class BenchOptions:
    """What to run.

    Attributes
    ----------
    against : tuple of str
        Solvers to compare with (subset of :data:`ALL_AGAINST`).
    repeat : int
        Timed repeats of every sequence (per QP the fastest counts).
    builds : tuple of str
        C builds (keys of :data:`mpcgen.bench.native.BUILDS`).
    precisions : tuple of str
        Precisions of the generated mpcgen C.
    osqp_eps : tuple of float
        OSQP tolerances (Python object and generated code).
    qpsolvers : bool
        Also time qpsolvers.solve_qp per selected solver.
    callgrind, qemu : bool
        Count instructions / run on the emulated Cortex-M4F when the tools exist.
    daqp_c : bool
        With ``daqp`` in ``against``: also DAQP's own C (:mod:`~mpcgen.bench.daqp_c`, built from its sdist).
    opcounts : bool
        Also the operation counts of the Python QP methods (:func:`mpcgen.bench.worst_case.measure`: the
        dual method of the generated C, the bound-row method :mod:`mpcgen.qp.box`, the floor).
    steps : int or None
        Override the scenarios' number of samples.
    workdir : str or None
        Keep the generated code and drivers there (a temporary folder, removed
        afterwards, by default).
    progress : callable or None
        Called with a short description of each stage.
    """

    against: tuple = ALL_AGAINST
    repeat: int = 5
    builds: tuple = tuple(BUILDS)
    precisions: tuple = ("double", "float")
    osqp_eps: tuple = (1e-3, 1e-5)
    qpsolvers: bool = True
    callgrind: bool = True
    qemu: bool = True
    daqp_c: bool = True
    opcounts: bool = True
    steps: int = None
    workdir: str = None
    progress: object = None

    def say(self, text):
        """Report progress."""
        if self.progress is not None:
            self.progress(text)

    def as_dict(self):
        """The options for the JSON report."""
        return {"against": list(self.against), "repeat": self.repeat, "builds": list(self.builds),
                "precisions": list(self.precisions), "osqp_eps": list(self.osqp_eps), "qpsolvers": self.qpsolvers,
                "callgrind": self.callgrind, "qemu": self.qemu, "daqp_c": self.daqp_c, "opcounts": self.opcounts, "steps": self.steps}


@dataclass
class ProblemResult:
    """The tables of one problem.

    Attributes
    ----------
    name, source : str
    sequence : dict
        :meth:`QPSequence.summary`.
    rows : list of Row
        Host rows (times, iterations, instructions, deviation).
    m4 : list of Row
        Cortex-M4F rows (ticks, flash, RAM in ``extra``).
    python_side : dict
        Seconds from problem file to generated folder and to a loaded library, per precision.
    notes : list of str
    opcounts : dict or None
        :func:`opcount_summary` of the sequence (None when not asked for), or ``{"error": reason}``.
    """

    name: str
    source: str
    sequence: dict
    rows: list
    m4: list = field(default_factory=list)
    python_side: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    opcounts: dict = None

    def row(self, solver, setting=None, build=None):
        """The first row matching solver (and setting, build), or None."""
        for r in self.rows + self.m4:
            if r.solver == solver and (setting is None or r.setting == setting) and (build is None or r.build == build):
                return r
        return None

    def as_dict(self):
        """Nested dicts for JSON."""
        return {"name": self.name, "source": self.source, "sequence": self.sequence,
                "rows": [r.as_dict() for r in self.rows], "m4": [r.as_dict() for r in self.m4],
                "python_side": self.python_side, "notes": self.notes, "opcounts": self.opcounts}


def opcount_summary(seq):
    """Weighted operations per solve of the Python QP methods on ``seq`` (:func:`mpcgen.bench.worst_case.measure`):
    ``{"methods": {"gi|box|floor": {"warm|cold": {median, p95, max, max_after_first, argmax}}},
    "iterations": {...: {mode: max}}, "error": {...: max relative deviation}, "detail": {...}}``."""
    from .worst_case import measure

    try:
        c = measure(seq)
    except (RuntimeError, ValueError, MpcgenError, np.linalg.LinAlgError) as exc:
        return {"error": _short(exc)}
    methods = {m: {mode: c.stats(m, mode) for mode in ("warm", "cold")} for m in ("gi", "box", "floor")}
    iters = {m: {mode: float(np.max(c.iterations[(m, mode)])) for mode in ("warm", "cold")} for m in ("gi", "box")}
    return {"methods": methods, "iterations": iters,
            "error": {f"{k[0]}/{k[1]}": float(v) for k, v in c.error.items()},
            "detail": {k: (int(v) if isinstance(v, (int, np.integer)) else v) for k, v in c.detail.items()}}


@dataclass
class ScalingResult:
    """The scaling table.

    Attributes
    ----------
    configs : list of dict
        Per (m, N): ``m, N, nz, nc, instances, with_active, rows``.
    active_fraction : float
        Instances with an active bound / all instances.
    notes : list of str
    """

    configs: list
    active_fraction: float
    notes: list = field(default_factory=list)

    def config(self, m, N):
        """The entry of one (m, N), or None."""
        for c in self.configs:
            if c["m"] == m and c["N"] == N:
                return c
        return None

    def as_dict(self):
        """Nested dicts for JSON."""
        return {"active_fraction": self.active_fraction, "notes": self.notes,
                "configs": [{**{k: v for k, v in c.items() if k != "rows"}, "rows": [r.as_dict() for r in c["rows"]]}
                            for c in self.configs]}


@dataclass
class BenchResult:
    """Everything one invocation measured.

    Attributes
    ----------
    machine : dict
    command : str
    options : dict
    problems : list of ProblemResult
    scaling : ScalingResult or None
    targets : list of Target
    seconds : float
        Wall time of the whole run.
    footprint : list of dict or str or None
        Cortex-M4F flash, RAM and stack of every shipped problem
        (:func:`mpcgen.bench.footprint.footprints`), the reason it is missing,
        or None when not asked for.
    startup : dict or None
        Wall times of ``mpcgen --help`` and ``import mpcgen``
        (:func:`mpcgen.bench.startup.startup_times`).
    """

    machine: dict
    command: str
    options: dict
    problems: list
    scaling: object = None
    targets: list = field(default_factory=list)
    seconds: float = 0.0
    footprint: object = None
    startup: object = None

    def as_dict(self):
        """Nested dicts for JSON."""
        return {"machine": self.machine, "command": self.command, "options": self.options,
                "seconds": self.seconds, "problems": [p.as_dict() for p in self.problems],
                "scaling": None if self.scaling is None else self.scaling.as_dict(),
                "footprint": self.footprint, "startup": self.startup,
                "targets": [t.as_dict() for t in self.targets]}


def _short(exc, limit=160):
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def generate_folders(problem_path, precisions, work):
    """Generate the problem's C in each precision and time it.

    Returns
    -------
    folders : dict
        precision -> folder (Path) or the reason it is not available (str).
    python_side : dict
        precision -> ``generate_s`` and ``library_s`` (problem file to a
        compiled, ctypes-loaded library) or the reason.
    """
    from ..codegen import CodegenError, generate

    folders, side = {}, {}
    for prec in precisions:
        t0 = time.perf_counter()
        try:
            folder = generate(problem_path, out=Path(work) / f"mpcgen_{prec}", precision=prec)
        except CodegenError as exc:
            folders[prec] = f"not available: {_short(exc)}"
            side[prec] = {"generate": folders[prec]}
            continue
        except MpcgenError as exc:
            folders[prec] = f"not available: generation failed: {_short(exc)}"
            side[prec] = {"generate": folders[prec]}
            continue
        t1 = time.perf_counter()
        folders[prec] = Path(folder)
        side[prec] = {"generate_s": t1 - t0}
        try:
            from ..compiled import CController, build_library

            lib_dir = Path(work) / f"lib_{prec}"      # one per precision: never overwrite a loaded library
            lib_dir.mkdir(parents=True, exist_ok=True)
            lib = build_library(folder, out_dir=lib_dir)
            CController(folder, lib)
            side[prec]["library_s"] = time.perf_counter() - t0
        except (MpcgenError, OSError, KeyError, ValueError) as exc:
            side[prec]["library"] = f"not available: {_short(exc)}"
    return folders, side


def _timed_benches(seq, folders, options, work):
    """The timed benches (C drivers, OSQP codegen, Python) and the rows that cannot be timed."""
    from .c_driver import CDriver, write_floor_folder
    from .osqp_codegen import OsqpCodegen
    from .python_backends import PythonBackends

    benches, missing = [], []
    for prec in options.precisions:
        folder = folders.get(prec, "not available: not generated")
        if isinstance(folder, str):
            missing += [unavailable_row("mpcgen", prec, b, folder) for b in options.builds]
            continue
        try:
            benches.append(CDriver(folder, seq, "mpcgen", options.builds, work,
                                   note="generated C: NAME_solve_qp; time includes forming F p, L p, U p"))
        except (BenchError, MpcgenError) as exc:
            missing += [unavailable_row("mpcgen", prec, b, f"not available: {_short(exc)}") for b in options.builds]
    floor = write_floor_folder(seq.gain, seq.offset, Path(work) / "floor_double", prefix="floor")
    benches.append(CDriver(floor, seq, "floor", options.builds, work,
                           note="the unconstrained law z = K p + k as a matrix-vector product (all of z); "
                                "deviation against the unconstrained minimiser"))
    try:
        from .floor_active import FloorActive

        benches.append(FloorActive(seq, options.builds, work))
    except (BenchError, MpcgenError, np.linalg.LinAlgError) as exc:
        missing += [unavailable_row("floor-active", "double", b, f"not available: {_short(exc)}")
                    for b in options.builds]
    try:
        from .box_c import BoxC

        benches.append(BoxC(seq, options.builds, work))
    except (BenchError, MpcgenError, np.linalg.LinAlgError) as exc:
        missing += [unavailable_row("mpcgen-box", "double", b, f"not available: {_short(exc)}")
                    for b in options.builds]
    if "daqp" in options.against and options.daqp_c:
        from .daqp_c import DaqpC

        try:
            benches.append(DaqpC(seq, options.builds, work))
        except (BenchError, MpcgenError, OSError) as exc:
            missing += [unavailable_row("daqp-c", "defaults", b, f"not available: {_short(exc)}")
                        for b in options.builds]
    if "osqp-codegen" in options.against:
        for eps in options.osqp_eps:
            try:
                benches.append(OsqpCodegen(seq, eps, options.builds, work))
            except ImportError:
                missing += [unavailable_row("osqp-codegen", f"eps {eps:g}", b) for b in options.builds]
            except (BenchError, MpcgenError, AssertionError, OSError) as exc:
                missing += [unavailable_row("osqp-codegen", f"eps {eps:g}", b, f"not available: {_short(exc)}")
                            for b in options.builds]
    py = PythonBackends(seq, options.against, options.osqp_eps, options.qpsolvers)
    benches.append(py)
    missing += py.missing
    return benches, missing


def _run_repeats(benches, repeat, say=None):
    """Interleaved repeats: ``{row key: {mode: [RunData per repeat]}}``."""
    runs = {}
    n = len(benches)
    for rep in range(repeat):
        if say:
            say(f"repeat {rep + 1} of {repeat}")
        for j in range(n):
            bench = benches[(j + rep) % n]
            for key, modes in bench.run_once().items():
                for mode, data in modes.items():
                    runs.setdefault(key, {}).setdefault(mode, []).append(data)
    return runs


def _finish_rows(benches, runs, z_ref, z_unc):
    rows = []
    for bench in benches:
        for row in bench.templates():
            ref = z_unc if row.solver == "floor" else z_ref
            modes = runs.get(row.key, {})
            row.warm = mode_result(modes.get("warm", []), ref)
            row.cold = mode_result(modes.get("cold", []), ref)
            rows.append(row)
    return rows


_ORDER = ["mpcgen", "mpcgen-box", "floor", "floor-active", "daqp-c", "osqp-codegen", "daqp", "osqp", "quadprog", "proxsuite"]


def _sort_rows(rows):
    def key(r):
        base = r.solver.split("/")[0]
        group = _ORDER.index(r.solver) if r.solver in _ORDER else len(_ORDER) + (base == "qpsolvers")
        prec = 0 if r.setting == "double" else 1 if r.setting == "float" else 2
        build = list(BUILDS).index(r.build) if r.build in BUILDS else len(BUILDS)
        return (group, prec, r.setting, build, r.solver)
    return sorted(rows, key=key)


def _callgrind(benches, rows, seq, notes):
    from .callgrind import count_instructions, valgrind_available
    from .native import CompiledDriver

    if not valgrind_available():
        notes.append("instructions per solve: not installed (valgrind)")
        return
    by_key = {r.key: r for r in rows}
    for bench in benches:
        if not isinstance(bench, CompiledDriver) or "gcc -O2" not in bench.exes:
            continue
        row = by_key.get(bench.key("gcc -O2"))
        if row is None:
            continue
        try:
            counts = count_instructions(bench.command("gcc -O2", bench.work / "cg_out.bin"), len(seq))
        except BenchError as exc:
            notes.append(f"callgrind on {row.solver} {row.setting}: {_short(exc)}")
            continue
        for mode, vals in counts.items():
            if row.mode(mode) is not None:
                row.mode(mode).instructions = Stats.of(vals)


def _m4_rows(folders, seq, options, work, notes):
    from .c_driver import write_floor_folder
    from .qemu_cost import QemuCost, qemu_missing

    missing = qemu_missing()
    targets = [("mpcgen", p, folders.get(p)) for p in ("float", "double") if p in options.precisions]
    targets.append(("floor", "float", write_floor_folder(seq.gain, seq.offset, Path(work) / "floor_float",
                                                         prefix="floor", precision="float")))
    rows = []
    for solver, prec, folder in targets:
        build = "Cortex-M4F QEMU"
        if missing:
            rows.append(unavailable_row(solver, prec, build, f"not installed ({', '.join(missing)})"))
            continue
        if folder is None or isinstance(folder, str):
            rows.append(unavailable_row(solver, prec, build, folder or "not available: not generated"))
            continue
        try:
            q = QemuCost(folder, seq, work)
            data = q.run()
        except (BenchError, MpcgenError) as exc:
            rows.append(unavailable_row(solver, prec, build, f"not available: {_short(exc)}"))
            continue
        ref = seq.z_unc if solver == "floor" else seq.z_ref
        row = Row(solver, q.precision, build, note=q.note, extra={**q.sizes, "instructions_per_tick":
                                                                    q.instructions_per_tick})
        for mode, d in data.items():
            res = mode_result([RunData(np.full(len(seq), np.nan), d.iterations, d.z, d.ok)], ref)
            res.ticks = Stats.of(d.times)
            setattr(row, mode, res)
        rows.append(row)
    return rows


def bench_sequence(seq, folders, options, work, timed_only=False):
    """Time every selected solver on one sequence.

    Parameters
    ----------
    seq : QPSequence
    folders : dict
        precision -> generated folder or the reason it is missing.
    options : BenchOptions
    work : Path
    timed_only : bool
        Return the raw repeats instead of rows (scaling pools them).

    Returns
    -------
    rows, m4, notes
        Or ``(benches, runs, missing)`` with ``timed_only``.
    """
    benches, missing = _timed_benches(seq, folders, options, work)
    runs = _run_repeats(benches, options.repeat, options.say)
    if timed_only:
        return benches, runs, missing
    notes = []
    rows = _finish_rows(benches, runs, seq.z_ref, seq.z_unc)
    if options.callgrind:
        options.say("callgrind")
        _callgrind(benches, rows, seq, notes)
    m4 = []
    if options.qemu:
        options.say("Cortex-M4F under QEMU")
        m4 = _m4_rows(folders, seq, options, work, notes)
    return _sort_rows(rows + missing), m4, notes


def _workdir(options):
    if options.workdir:
        Path(options.workdir).mkdir(parents=True, exist_ok=True)
        return Path(options.workdir), False
    return Path(tempfile.mkdtemp(prefix="mpcgen_bench_")), True


def bench_problem(path, options=None):
    """All tables of one problem file.

    Returns
    -------
    ProblemResult
    """
    from .sequences import problem_sequence

    options = options or BenchOptions()
    root, temp = _workdir(options)
    try:
        options.say(f"{path}: closed loop")
        built, seq = problem_sequence(path, options.steps)
        work = root / built.name
        work.mkdir(parents=True, exist_ok=True)
        options.say(f"{built.name}: generating C")
        folders, side = generate_folders(path, options.precisions, work)
        options.say(f"{built.name}: building drivers")
        rows, m4, notes = bench_sequence(seq, folders, options, work)
        ops = None
        if options.opcounts:
            options.say(f"{built.name}: operation counts of the Python QP methods")
            ops = opcount_summary(seq)
        return ProblemResult(built.name, str(path), seq.summary(), rows, m4, side, notes, ops)
    finally:
        if temp:
            shutil.rmtree(root, ignore_errors=True)


def _concat(runs_list):
    """Pool RunData of several sequences (same repeat) into one."""
    own = None
    if all(r.own_times is not None for r in runs_list):
        own = np.concatenate([r.own_times for r in runs_list])
    return RunData(np.concatenate([r.times for r in runs_list]), np.concatenate([r.iterations for r in runs_list]),
                   np.vstack([r.z for r in runs_list]), np.concatenate([r.ok for r in runs_list]), own)


def bench_scaling(options=None, instances=3, steps=30, grid=None):
    """The scaling table: random plants per (m, N), pooled over instances.

    The generated solver (double), the floor, OSQP's generated code at the
    tightest tolerance and the persistent Python backends, ``-O2`` only.

    Returns
    -------
    ScalingResult
    """
    from .scaling import GRID, active_fraction, make_instance, write_problem_files

    options = options or BenchOptions()
    grid = GRID if grid is None else grid
    sub = BenchOptions(against=tuple(options.against),
                       repeat=options.repeat, builds=("gcc -O2",), precisions=("double",),
                       osqp_eps=(min(options.osqp_eps),) if options.osqp_eps else (), qpsolvers=False,
                       callgrind=False, qemu=False, progress=options.progress)
    root, temp = _workdir(options)
    configs, all_inst = [], []
    try:
        for m, N in grid:
            options.say(f"scaling m = {m}, N = {N}")
            pooled, templates, missing_rows, zs, zus = {}, None, {}, [], []
            insts = []
            for i in range(instances):
                inst = make_instance(m, N, i, steps)
                insts.append(inst)
                work = root / "scaling" / inst.name
                work.mkdir(parents=True, exist_ok=True)
                try:
                    folders, _ = generate_folders(write_problem_files(inst, work / "problem"), ("double",), work)
                except MpcgenError as exc:
                    folders = {"double": f"not available: {_short(exc)}"}
                benches, runs, missing = bench_sequence(inst.seq, folders, sub, work, timed_only=True)
                if templates is None:
                    templates = [r for b in benches for r in b.templates()]
                for r in missing:
                    missing_rows.setdefault(r.key, r)
                for key, modes in runs.items():
                    for mode, reps in modes.items():
                        pooled.setdefault(key, {}).setdefault(mode, []).append(reps)
                zs.append(inst.seq.z_ref)
                zus.append(inst.seq.z_unc)
            all_inst += insts
            rows = []
            for row in templates or []:
                ref = np.vstack(zus if row.solver == "floor" else zs)
                for mode in ("warm", "cold"):
                    per_inst = pooled.get(row.key, {}).get(mode)
                    if not per_inst or len(per_inst) != instances:
                        continue
                    reps = [_concat([per_inst[i][r] for i in range(instances)]) for r in range(len(per_inst[0]))]
                    setattr(row, mode, mode_result(reps, ref))
                rows.append(row)
            rows = _sort_rows(rows + [r for k, r in missing_rows.items() if k not in {t.key for t in rows}])
            s = insts[0].seq
            configs.append({"m": m, "N": N, "nz": s.nz, "nc": s.nc, "np": s.np, "instances": instances,
                            "qps": sum(len(i.seq) for i in insts),
                            "with_active": int(sum(i.has_active_bound for i in insts)), "rows": rows})
        frac = active_fraction(all_inst)
        notes = [f"{sum(i.has_active_bound for i in all_inst)} of {len(all_inst)} instances "
                 f"({100 * frac:.0f} %) have an active bound at some sample (aim: about two thirds)",
                 f"each instance: a random stable 4-state plant, MPC Q = I, R = 0.1 I, {steps} samples from a "
                 "random initial state; -O2 only, OSQP at its tightest selected tolerance"]
        return ScalingResult(configs, frac, notes)
    finally:
        if temp:
            shutil.rmtree(root, ignore_errors=True)


def run_bench(paths=DEFAULT_PROBLEMS, options=None, scaling=True, instances=3, command="mpcgen bench",
              footprint=False):
    """Run the benchmark on problem files (and the scaling table) and evaluate the targets.

    ``footprint`` adds the Cortex-M4F footprint table: True for every shipped
    problem, or a list of problem files.

    Returns
    -------
    BenchResult
    """
    from .machine import machine_info
    from .targets import evaluate_targets

    options = options or BenchOptions()
    t0 = time.perf_counter()
    machine = machine_info()
    problems = [bench_problem(p, options) for p in paths]
    scal = bench_scaling(options, instances) if scaling else None
    res = BenchResult(machine, command, options.as_dict(), problems, scal)
    if footprint:
        from .footprint import footprints, shipped_problems

        try:
            res.footprint = footprints(shipped_problems() if footprint is True else footprint)
        except BenchError as exc:
            res.footprint = str(exc)
    from .startup import startup_times

    res.startup = startup_times()
    res.targets = evaluate_targets(res)
    res.seconds = time.perf_counter() - t0
    return res
