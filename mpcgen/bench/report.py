"""The benchmark's tables: rich on the terminal, Markdown and JSON into a folder.

One table per problem (host rows), one for the Cortex-M4F, one for scaling
and one for the targets.  The headline of every row is its median time per
solve with the min-max over the sequence, and its ratio to the mpcgen row
(double, gcc -O2) of the same mode; when that row is not available the
ratios are to the floor row and the header says so.  Absolute times are
labelled with the machine they came from (CPU model, gcc version).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["host_table", "worst_table", "opcount_table", "m4_table", "scaling_table", "targets_table", "machine_line", "markdown",
           "print_report", "REPORT_FILES", "check_out", "write_report", "summary_lines"]

_DASH = "—"


def _us(v):
    return _DASH if v is None else f"{v * 1e6:.3g}"


def _stat(st, scale=1e6, fmt=".3g"):
    if st is None:
        return _DASH
    f = lambda v: format(v * scale, fmt)  # noqa: E731
    if st.min == st.max:
        return f(st.median)
    return f"{f(st.median)} ({f(st.min)}-{f(st.max)})"


def _int(v):
    return _DASH if v is None else f"{v:,.0f}"


def _find(rows, solver, setting, build):
    for r in rows:
        if r.solver == solver and r.setting == setting and r.build == build and r.available:
            return r
    return None


def _reference(rows):
    """The row ratios are taken to: mpcgen double gcc -O2, else the floor."""
    me = _find(rows, "mpcgen", "double", "gcc -O2")
    if me is not None and me.warm is not None and me.warm.time is not None:
        return me, "mpcgen"
    return _find(rows, "floor", "double", "gcc -O2"), "floor"


def _ratio(row, ref, mode):
    a, b = row.mode(mode), None if ref is None else ref.mode(mode)
    if a is None or b is None or a.time is None or b.time is None or b.time.median <= 0:
        return _DASH
    return f"{a.time.median / b.time.median:.3g}"


def _pair(a, b, f):
    if a is None and b is None:
        return _DASH
    return f"{_DASH if a is None else f(a)} / {_DASH if b is None else f(b)}"


def _notes(rows):
    notes, index = [], {}
    for r in rows:
        if r.note and r.note not in index:
            notes.append(r.note)
            index[r.note] = len(notes)
    return notes, index


def host_table(problem):
    """(title, headers, cell rows, footnotes) of a problem's host table."""
    rows = problem.rows
    ref, ref_name = _reference(rows)
    notes, index = _notes(rows)
    headers = ["solver", "setting", "build", "warm us", f"x {ref_name}", "cold us", f"x {ref_name}",
               "own timer us w / c", "iterations w / c (max)", "instr/solve w / c", "max |dz|"]
    cells = []
    for r in rows:
        label = r.solver + (f" [{index[r.note]}]" if r.note in index else "")
        if not r.available:
            cells.append([label, r.setting, r.build, r.reason] + [_DASH] * (len(headers) - 4))
            continue
        w, c = r.warm, r.cold
        own = _pair(None if w is None or w.own_time is None else w.own_time.median,
                    None if c is None or c.own_time is None else c.own_time.median, _us)
        it_med = _pair(None if w is None or w.iterations is None else w.iterations.median,
                       None if c is None or c.iterations is None else c.iterations.median, lambda v: f"{v:.0f}")
        it_max = _pair(None if w is None or w.iterations is None else w.iterations.max,
                       None if c is None or c.iterations is None else c.iterations.max, lambda v: f"{v:.0f}")
        iters = it_med if it_med == _DASH else f"{it_med} ({it_max})"
        instr = _pair(None if w is None or w.instructions is None else w.instructions.median,
                      None if c is None or c.instructions is None else c.instructions.median, _int)
        devs = [m.max_dev for m in (w, c) if m is not None and m.max_dev is not None]
        fails = sum(m.failed for m in (w, c) if m is not None)
        dev = (f"{max(devs):.2g}" if devs else _DASH) + (f" ({fails} failed)" if fails else "")
        cells.append([label, r.setting, r.build, "no warm start" if w is None else _stat(w.time),
                      _ratio(r, ref, "warm"), _DASH if c is None else _stat(c.time), _ratio(r, ref, "cold"),
                      own, iters, instr, dev])
    s = problem.sequence
    title = (f"{problem.name}: {s['K']} QPs of the closed loop ({s['nz']} variables, {s['nc']} rows, "
             f"{s['np']} parameters; {s['samples_with_active']} with active bounds, at most {s['active_max']}); "
             f"reference {s['reference']}")
    notes = [f"[{i + 1}] {n}" for i, n in enumerate(notes)]
    notes.append(f"x {ref_name}: median time / median time of the {ref_name} row (double, gcc -O2) in the same "
                 "mode; per QP the fastest of the repeats, then median (min-max) over the sequence")
    notes.append("instructions per solve: valgrind --tool=callgrind on the gcc -O2 builds (machine independent "
                 "for a given compiler); times: clock_gettime(CLOCK_MONOTONIC) in C, perf_counter_ns in Python")
    return title, headers, cells, notes + list(problem.notes)


def _spread(st, scale=1.0, fmt=",.0f"):
    """``median / p95 / max`` of a Stats."""
    if st is None:
        return _DASH
    f = lambda v: _DASH if v is None else format(v * scale, fmt)  # noqa: E731
    return f"{f(st.median)} / {f(st.p95)} / {f(st.max)}"


def worst_table(problem):
    """(title, headers, cells, notes) of a problem's worst case: median / p95 / max of the instructions and
    times per solve, warm and cold, and the warm maximum after the first QP (None without such rows)."""
    headers = ["solver", "setting", "build", "instr warm med / p95 / max", "warm max after QP 0",
               "instr cold med / p95 / max", "us warm med / p95 / max", "us warm max after QP 0",
               "us cold med / p95 / max"]
    cells = []
    for r in problem.rows:
        if not r.available or r.build != "gcc -O2":
            continue
        w, c = r.warm, r.cold
        wi = None if w is None else w.instructions
        ci = None if c is None else c.instructions
        wt = None if w is None else w.time
        ct = None if c is None else c.time
        if wi is None and ci is None and r.solver not in _WORST_ALWAYS:
            continue
        cells.append([r.solver, r.setting, r.build, _spread(wi), _int(None if wi is None else wi.max_after_first),
                      _spread(ci), _spread(wt, 1e6, ".3g"),
                      _DASH if wt is None else f"{wt.max_after_first * 1e6:.3g}", _spread(ct, 1e6, ".3g")])
    if not cells:
        return None
    s = problem.sequence
    title = f"{problem.name}: worst case per solve over the {s['K']} QPs (gcc -O2)"
    notes = ["instructions: callgrind, one dump per solve; times: per QP the fastest repeat; warm = the closed-loop "
             "order after one forget, cold = a forget before every solve; 'max after QP 0' leaves out the first "
             "warm solve (a cold start); the targets are stated on the maximum"]
    return title, headers, cells, notes


_WORST_ALWAYS = ("mpcgen", "mpcgen-box", "daqp-c", "floor-active")

_METHODS = {"gi": "dual method (the generated C's, mpcgen.qp.solver)", "box": "bound-row method (mpcgen.qp.box)",
            "floor": "floor (one reduced solve on the final set, the check)"}


def opcount_table(problem):
    """(title, headers, cells, notes) of the Python QP methods' weighted operation counts (None without them)."""
    ops = getattr(problem, "opcounts", None)
    if not ops:
        return None
    if "error" in ops and "methods" not in ops:
        return (None, None, None, [f"{problem.name}, operation counts of the Python QP methods: {ops['error']}"])
    headers = ["method", "mode", "median", "p95", "max", "max after QP 0", "max iterations", "max rel. dev."]
    cells = []
    for m, label in _METHODS.items():
        for mode in ("warm", "cold"):
            st = ops["methods"][m][mode]
            it = ops.get("iterations", {}).get(m, {}).get(mode)
            dev = ops.get("error", {}).get(f"{m}/{mode}")
            cells.append([label, mode, _int(st["median"]), _int(st["p95"]), _int(st["max"]),
                          _int(st["max_after_first"]), _DASH if it is None else f"{it:.0f}",
                          _DASH if dev is None else f"{dev:.2g}"])
    title = f"{problem.name}: weighted operations per solve of the Python QP methods (a model, not instructions)"
    d = ops.get("detail", {})
    notes = ["mpcgen.qp.opcount: multiply-adds, divisions, square roots, comparisons and moves, weighted "
             "(mpcgen.qp.box.OP_WEIGHTS), plus forming x_u = -(K p + k0); the dual method counted through its "
             "helpers as its C runs them; deviation relative to max(1, |z_ref|)"]
    if d:
        notes.append(f"bound-row method: fallbacks to the dual stage warm {d.get('fallbacks_warm', 0)}, cold "
                     f"{d.get('fallbacks_cold', 0)}; {d.get('work_doubles_box', '?')} work and "
                     f"{d.get('const_doubles_box', '?')} constant doubles")
    return title, headers, cells, notes


def m4_table(problem):
    """(title, headers, cell rows, footnotes) of a problem's Cortex-M4F table (None without rows)."""
    if not problem.m4:
        return None
    notes, index = _notes(problem.m4)
    headers = ["solver", "setting", "flash B", "RAM B (workspace)", "stack B", "warm ticks", "cold ticks",
               "~instr w / c", "iterations w / c", "max |dz|"]
    cells = []
    for r in problem.m4:
        label = r.solver + (f" [{index[r.note]}]" if r.note in index else "")
        if not r.available:
            cells.append([label, r.setting, r.reason] + [_DASH] * (len(headers) - 3))
            continue
        e = r.extra
        ipt = e.get("instructions_per_tick", 40.0)
        w, c = r.warm, r.cold
        approx = _pair(None if w is None or w.ticks is None else w.ticks.median * ipt,
                       None if c is None or c.ticks is None else c.ticks.median * ipt, _int)
        iters = _pair(None if w is None or w.iterations is None else w.iterations.median,
                      None if c is None or c.iterations is None else c.iterations.median, lambda v: f"{v:.0f}")
        devs = [m.max_dev for m in (w, c) if m is not None and m.max_dev is not None]
        cells.append([label, r.setting, _int(e.get("flash")), f"{_int(e.get('ram'))} ({_int(e.get('workspace'))})",
                      _int(e.get("stack")), _stat(None if w is None else w.ticks, 1, ".4g"),
                      _stat(None if c is None else c.ticks, 1, ".4g"), approx, iters,
                      f"{max(devs):.2g}" if devs else _DASH])
    title = f"{problem.name} on the Cortex-M4F (QEMU mps2-an386, arm-none-eabi-gcc -O2)"
    notes = [f"[{i + 1}] {n}" for i, n in enumerate(notes)]
    notes.append("flash = text + data of the controller's objects, RAM = workspace + data + bss "
                 "(arm-none-eabi-size); the runner and the sequence are not counted")
    return title, headers, cells, notes


def scaling_table(scaling):
    """(title, headers, cell rows, footnotes) of the scaling table."""
    headers = ["m", "N", "variables", "instances (active)", "solver", "setting", "build", "warm us", "x ref",
               "cold us", "x ref", "iterations w / c (max)", "max |dz|"]
    cells = []
    for c in scaling.configs:
        ref, ref_name = _reference(c["rows"])
        first = True
        for r in c["rows"]:
            lead = [str(c["m"]), str(c["N"]), str(c["nz"]), f"{c['instances']} ({c['with_active']})"] if first \
                else ["", "", "", ""]
            first = False
            if not r.available:
                cells.append(lead + [r.solver, r.setting, r.build, r.reason] + [_DASH] * 5)
                continue
            w, cm = r.warm, r.cold
            it = _pair(None if w is None or w.iterations is None else w.iterations.median,
                       None if cm is None or cm.iterations is None else cm.iterations.median, lambda v: f"{v:.0f}")
            itx = _pair(None if w is None or w.iterations is None else w.iterations.max,
                        None if cm is None or cm.iterations is None else cm.iterations.max, lambda v: f"{v:.0f}")
            devs = [m.max_dev for m in (w, cm) if m is not None and m.max_dev is not None]
            cells.append(lead + [r.solver, r.setting, r.build, "no warm start" if w is None else _stat(w.time),
                                 _ratio(r, ref, "warm") + ("" if ref_name == "mpcgen" else " (floor)"),
                                 _DASH if cm is None else _stat(cm.time),
                                 _ratio(r, ref, "cold") + ("" if ref_name == "mpcgen" else " (floor)"),
                                 it if it == _DASH else f"{it} ({itx})", f"{max(devs):.2g}" if devs else _DASH])
    title = "scaling: random stable plants, 4 states, MPC with input bounds"
    return title, headers, cells, list(scaling.notes)


def _target_value(t):
    if t.value is None:
        return _DASH
    if t.unit == "s":
        return f"{t.value * 1e6:.3g} us"
    if t.unit == "x":
        return f"{t.value:.3g}x"
    if t.unit in ("B", "instr"):
        return f"{t.value:,.0f} {t.unit}"
    if t.unit == "wall s":
        return f"{t.value:.3g} s"
    return f"{t.value:.2g}"


def targets_table(targets):
    """(title, headers, cell rows, footnotes) of the targets."""
    cells = [[t.problem, t.what, _target_value(t), t.verdict] for t in targets]
    return ("speed and size targets (gcc -O2, double; medians, and maxima for the worst case)",
            ["problem", "target", "value", "verdict"], cells,
            [f"{t.problem}: {t.what}: {t.note}" for t in targets if t.note and "max instructions" in t.what])


def summary_lines(result):
    """The closing note: how many targets were met, which were missed and by how much, which were not measured."""
    ts = result.targets
    met = [t for t in ts if t.met]
    missed = [t for t in ts if t.met is False]
    unknown = [t for t in ts if t.met is None]
    lines = [f"{len(met)} of {len(ts)} targets met, {len(missed)} missed, {len(unknown)} not measured."]
    for t in missed:
        lines.append(f"missed: {t.problem}: {t.what}: {_target_value(t)}, {t.verdict}"
                     + (f" ({t.note})" if t.note else ""))
    reasons = sorted({t.reason for t in unknown})
    for r in reasons:
        lines.append(f"not measured ({sum(t.reason == r for t in unknown)}): {r}")
    return lines


def machine_line(machine):
    """Where the absolute numbers came from."""
    pk = machine.get("packages", {})
    pkgs = ", ".join(f"{k} {v}" for k, v in pk.items() if v)
    return (f"machine: {machine.get('cpu')} ({machine.get('cores')} logical cores, {machine.get('system')}); "
            f"{machine.get('gcc') or 'gcc not found'}; Python {machine.get('python')}; {pkgs}")


def _tables(result):
    out = []
    for p in result.problems:
        out.append(host_table(p))
        t = worst_table(p)
        if t is not None:
            out.append(t)
        t = opcount_table(p)
        if t is not None:
            out.append(t)
        t = m4_table(p)
        if t is not None:
            out.append(t)
        side = p.python_side
        if side:
            parts = []
            for prec, d in side.items():
                g = f"{d['generate_s']:.2f} s" if "generate_s" in d else d.get("generate", _DASH)
                lib = f"{d['library_s']:.2f} s" if "library_s" in d else d.get("library", _DASH)
                parts.append(f"{prec}: problem file to generated folder {g}, to a compiled, loaded library {lib}")
            out.append((None, None, None, [f"{p.name}, Python side: " + "; ".join(parts)]))
    if result.scaling is not None:
        out.append(scaling_table(result.scaling))
    if result.footprint is not None:
        out.append(footprint_table(result.footprint))
    if getattr(result, "startup", None):
        out.append(startup_table(result.startup))
    if result.targets:
        out.append(targets_table(result.targets))
    return out


def startup_table(startup):
    """(title, headers, cells, notes) of the start-up times."""
    cells = [[label, f"{d['min']:.3f}", f"{d['median']:.3f}", f"{d['max']:.3f}", str(d["runs"])]
             for label, d in startup.items()]
    return ("start-up in a fresh interpreter (wall seconds)", ["command", "min", "median", "max", "runs"], cells,
            ["each run is a new process; the first, which warms the file cache, is not counted"])


def footprint_table(rows):
    """(title, headers, cells, notes) of the Cortex-M4F footprint of every shipped problem."""
    title = "Cortex-M4F footprint of every shipped problem (arm-none-eabi-gcc -O2, arm-none-eabi-size)"
    if isinstance(rows, str):
        return (None, None, None, [f"{title}: {rows}"])
    headers = ["problem", "controller", "QP rows", "precision", "flash B", "RAM B (workspace)", "stack B"]
    cells = [[r["problem"], r["controller"], str(r["qp"]), r["precision"], f"{r['flash']:,}",
              f"{r['ram']:,} ({r['workspace']:,})", str(r["stack"])] for r in rows]
    notes = ["flash = text + data of the controller's objects (code and static const data); RAM = workspace + "
             "data + bss; stack = NAME_step's frame plus, with a QP, NAME_solve_qp's, the solver's and its "
             "largest helper's (-fstack-usage); double on the M4F is software floating point"]
    return (title, headers, cells, notes)


def _md_escape(text):
    return str(text).replace("|", "\\|")


def markdown(result):
    """The whole report as Markdown."""
    lines = ["# mpcgen bench", "", f"`{result.command}` ({result.seconds:.0f} s)", "",
             _md_escape(machine_line(result.machine)) + ".  Absolute times hold for this machine only; ratios and "
             "instruction counts travel better.", ""]
    for title, headers, cells, notes in _tables(result):
        if title is not None:
            lines += [f"## {_md_escape(title)}", "", "| " + " | ".join(headers) + " |",
                      "|" + "---|" * len(headers)]
            lines += ["| " + " | ".join(_md_escape(c) for c in row) + " |" for row in cells]
            lines.append("")
        lines += [f"- {_md_escape(n)}" for n in notes]
        lines.append("")
    if result.targets:
        lines += ["## Closing note", ""] + [f"- {_md_escape(s)}" for s in summary_lines(result)] + [""]
    return "\n".join(lines)


def print_report(result, console=None):
    """Print the tables with rich."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    console.print(machine_line(result.machine), highlight=False)
    for title, headers, cells, notes in _tables(result):
        if title is not None:
            table = Table(title=title, box=box.SIMPLE_HEAD, title_justify="left", show_lines=False)
            for i, h in enumerate(headers):
                table.add_column(h, justify="left" if i < 3 else "right", overflow="fold", no_wrap=i < 3)
            for row in cells:
                table.add_row(*[str(c) for c in row])
            console.print(table)
        for n in notes:
            console.print(f"  {n}", highlight=False, markup=False)
        console.print()
    if result.targets:
        for s in summary_lines(result):
            console.print(s, highlight=False, markup=False)


def _is_bench_json(text):
    import json

    data = json.loads(text)
    return isinstance(data, dict) and {"machine", "command", "problems"} <= set(data)


#: The files ``mpcgen bench --out`` writes and how a file it wrote is recognised.
REPORT_FILES = {"bench.json": _is_bench_json, "bench.md": lambda text: text.startswith("# mpcgen bench\n")}


def check_out(out):
    """Refuse ``out`` when it holds a ``bench.json`` or ``bench.md`` that ``mpcgen bench`` did not write.

    Raises
    ------
    MpcgenError
        One line naming the file (:func:`mpcgen.output.refuse_foreign_files`).
    """
    from ..output import refuse_foreign_files

    refuse_foreign_files(out, REPORT_FILES, "mpcgen bench")


def write_report(result, out):
    """Write ``bench.json`` and ``bench.md`` into the folder ``out``; returns their paths.

    Files of those names that ``mpcgen bench`` did not write are refused (:func:`check_out`).
    """
    from ..jsonout import dumps
    from ..output import atomic_write_text

    check_out(out)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "bench.json", dumps(result.as_dict(), indent=1) + "\n")
    atomic_write_text(out / "bench.md", markdown(result))
    return out / "bench.json", out / "bench.md"
