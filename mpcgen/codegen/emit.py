"""Rendering the C templates and writing a generated folder.

The folder is written to a temporary sibling and moved into place, so a
failed generation never leaves a half-written folder and never loses the one
that was there.  An existing folder is replaced only if mpcgen made it (its
``NAME.json`` says so).  Numbers are written so that they round-trip
(``%.17g`` for double, ``%.9g`` with an ``f`` suffix for float); there are no
timestamps, so the same inputs give byte-identical files.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import jinja2
import numpy as np

from .. import __version__
from ..errors import CodegenError
from ..names import prefix_problem
from .ir import SizeMacro, workspace_bytes
from .qp_data import (
    BOX_ARRAYS,
    BOX_SOURCES,
    ROW_GROUPS,
    SOLVER_CONFIG,
    SOLVER_SOURCES,
    box_config,
    box_scalars,
    solver_config,
)

__all__ = ["c_number", "c_bound", "c_array_body", "render", "render_qemu", "write_folder", "check_prefix",
           "size_macros", "workspace_decls", "workspace_bytes", "solver_files", "solver_sources",
           "uses_dual_solver", "tracked_macro", "tracked_names"]

_TEMPLATES = Path(__file__).parent / "templates"


def check_prefix(prefix, what="prefix"):
    """Check a C prefix by the one rule of :func:`mpcgen.names.prefix_problem`.

    Parameters
    ----------
    prefix : str
    what : str, optional
        The field that carries it, for the message (``--prefix``, ``FILE: name``).

    Returns
    -------
    str
        The prefix.

    Raises
    ------
    CodegenError
        ``WHAT 'prefix' is ...`` in one line.
    """
    problem = prefix_problem(prefix)
    if problem is not None:
        raise CodegenError(f"{what} {prefix!r} {problem}")
    return prefix


def c_number(value, real):
    """A float as a C literal of type ``real`` that round-trips."""
    v = float(value)
    if not np.isfinite(v):
        raise CodegenError(f"cannot write the non-finite number {v!r} into C")
    if real == "double":
        text = format(v, ".17g")
        if "e" not in text and "." not in text and "n" not in text:
            text += ".0"
        return text
    text = format(float(np.float32(v)), ".9g")
    if "e" not in text and "." not in text:
        text += ".0"
    return text + "f"


def c_bound(value, real):
    """Like :func:`c_number`, with +-inf written as ``INFINITY`` from ``<math.h>`` (bounds only)."""
    v = float(value)
    if v == np.inf:
        return f"({real})INFINITY"
    if v == -np.inf:
        return f"-({real})INFINITY"
    return c_number(v, real)


def c_array_body(M, real, per_line=4, bounds=False):
    """The initialiser body of a row-major array (``real`` may be ``"int"`` for integer arrays)."""
    flat = np.asarray(M, dtype=float).reshape(-1)
    if real in ("int", "unsigned char"):
        items = [str(int(v)) for v in flat] or ["0"]
        per_line = 16
    elif flat.size == 0:
        return "    " + c_number(0.0, real)
    else:
        items = [(c_bound if bounds else c_number)(v, real) for v in flat]
    lines = []
    for i in range(0, len(items), per_line):
        lines.append("    " + ", ".join(items[i:i + per_line]) + ("," if i + per_line < len(items) else ""))
    return "\n".join(lines)


#: The dimension macros of every controller: (name, attribute of Dimensions, doc).
_COMMON_SIZES = (("NX", "nx", "plant states"), ("NU", "nu", "inputs"), ("NY", "ny", "outputs"),
                 ("N", "N", "prediction horizon"), ("NR", "nr", "set points per step: r(t), ..., r(t+N), NY each"),
                 ("NMEAS", "nmeas", "length of the measurement passed to NAME_step"))


def size_macros(ir, prefix):
    """The public dimension macros of a controller (:class:`~mpcgen.codegen.ir.SizeMacro`), common ones first.

    ``NT`` (the tracked outputs, the set points per step) only when it differs from ``NY``; then ``NR``
    counts NT per step."""
    common = [SizeMacro(name=n, value=getattr(ir.dims, a), doc=d.replace("NAME", prefix)) for n, a, d in _COMMON_SIZES]
    if ir.dims.ntracked != ir.dims.ny:
        common.insert(3, SizeMacro(name="NT", value=ir.dims.ntracked,
                                   doc="tracked outputs: set points per step (every output is measured)"))
        common[5] = SizeMacro(name="NR", value=ir.dims.nr, doc="set points per step: r(t), ..., r(t+N), NT each")
    return common + list(ir.sizes)


def tracked_macro(ir, prefix):
    """The macro of the set points per step: ``NAME_NT`` when some outputs are measured only, else ``NAME_NY``."""
    return f"{prefix.upper()}_{'NT' if ir.dims.ntracked != ir.dims.ny else 'NY'}"


def workspace_decls(ir, prefix, macros):
    """The field declarations of ``NAME_workspace`` (:attr:`ControllerIR.workspace`), with their docs."""
    values = {m.name: m.value for m in macros}
    ctypes = {"real": f"{prefix}_real", "int": "int", "status": f"{prefix}_status"}
    out = []
    for f in ir.workspace:
        if f.count_macro is not None and values.get(f.count_macro) != f.count:
            raise CodegenError(f"internal: workspace field {f.name} has {f.count} entries, "
                               f"but {prefix.upper()}_{f.count_macro} is {values.get(f.count_macro)}")
        size = "" if f.count is None else f"[{prefix.upper()}_{f.count_macro}]" if f.count_macro else f"[{f.count}]"
        out.append(_commented(f"    {ctypes[f.ctype]} {f.name}{size};", f.doc, 48))
    return out


def render(ir, prefix, real, problem_comment, description, problem_file, options, demo_steps=60):
    """Render every file of the folder: a dict relative path -> text."""
    kind_template = f"{ir.kind}.c.j2"
    if not (_TEMPLATES / kind_template).is_file():
        raise CodegenError(f"internal: no template {kind_template} for the controller kind {ir.kind!r}")
    env = _env()
    arrays = []
    data_bytes = 0
    size_of = {"real": 8 if real == "double" else 4, "int": 4, "unsigned char": 1}
    for a in ir.arrays:
        arrays.append({"name": a.name, "rows": a.values.shape[0], "cols": a.values.shape[1], "size": a.size,
                       "doc": a.doc, "ctype": f"{prefix}_real" if a.ctype == "real" else a.ctype,
                       "body": c_array_body(a.values, real if a.ctype == "real" else a.ctype,
                                            bounds=a.may_hold_inf)})
        data_bytes += a.size * size_of[a.ctype]
    q = ir.qp
    has_solver = q is not None and q.nc > 0
    macros = size_macros(ir, prefix)
    model = ir.model
    method = q.method if has_solver else "dual"
    solver_srcs = solver_sources(ir) if has_solver else []
    sources = [f"src/{prefix}.c", f"src/{prefix}_data.c"] + solver_srcs
    box = {}
    if method == "box":
        names = [f"{prefix}_box_{f}" for f, _, _ in BOX_ARRAYS]
        lines = [", ".join(box_scalars(q.box, real, c_number))] + [", ".join(names[i:i + 3]) for i in range(0, len(names), 3)]
        box = {"box_init": ",\n    ".join(lines)}
    ctx = {
        "ir": ir, "dims": ir.dims, "q": q, "s": ir.settings, "kind_template": kind_template,
        "p": prefix, "P": prefix.upper(), "version": __version__, "real": real,
        "zero": c_number(0.0, real), "one": c_number(1.0, real), "num": lambda v: c_number(v, real),
        "sqrt": "sqrtf" if real == "float" else "sqrt",
        "real_max": c_number(np.finfo(np.float32 if real == "float" else np.float64).max, real),
        "arrays": arrays, "size_macros": macros, "workspace": workspace_decls(ir, prefix, macros),
        "data_bytes": data_bytes, "ws_bytes": workspace_bytes(ir, real), "sources": sources,
        "has_solver": has_solver, "uses_sqrt": has_solver or ir.uses_sqrt,
        "qs": "mpcgen_box" if method == "box" else "mpcgen_qp", **box,
        "solver_libs": [(Path(src).stem + "_" + real, src) for src in solver_srcs],
        "uses_math": has_solver or ir.uses_sqrt, "data_uses_math": any(a.may_hold_inf for a in ir.arrays),
        "row_groups": ROW_GROUPS,
        "problem_comment": problem_comment, "description": description, "problem_file": problem_file,
        "options": options, "demo_steps": demo_steps,
        "plant_A": c_array_body(model.A, real), "plant_B": c_array_body(model.B, real),
        "plant_C": c_array_body(model.C, real),
        "meas_names": ", ".join(model.state_names if ir.measures == "state" else model.output_names),
        "out_names": ", ".join(model.output_names), "in_names": ", ".join(model.input_names),
        "NT": tracked_macro(ir, prefix), "tracked_names": ", ".join(tracked_names(ir)),
        "measured_only": ", ".join(n for n in model.output_names if n not in tracked_names(ir)),
        "u_op": ", ".join(format(v, ".10g") for v in model.u_op),
    }
    ctx["op"] = _operating_point(model, real)
    files = {
        f"include/{prefix}_config.h": env.get_template("config.h.j2").render(ctx),
        f"include/{prefix}.h": env.get_template("header.h.j2").render(ctx),
        f"src/{prefix}_data.h": env.get_template("data.h.j2").render(ctx),
        f"src/{prefix}_data.c": env.get_template("data.c.j2").render(ctx),
        f"src/{prefix}.c": env.get_template(kind_template).render(ctx),
        "example/main.c": env.get_template("main.c.j2").render(ctx),
        "Makefile": env.get_template("Makefile.j2").render(ctx),
        "CMakeLists.txt": env.get_template("CMakeLists.txt.j2").render(ctx),
        "README.md": env.get_template("README.md.j2").render(ctx),
    }
    if has_solver:
        files.update(solver_files(real, method, dual=uses_dual_solver(ir)))
    return files


def tracked_names(ir):
    """The names of the outputs with set points (every output unless the controller tracks fewer)."""
    return tuple(ir.model.output_names) if ir.tracked is None else tuple(ir.model.output_names[i] for i in ir.tracked)


def uses_dual_solver(ir):
    """Whether the controller's C calls the dual active-set solver (mpcgen_qp.c): its QP with
    ``method = "dual"``, or the offset-free MPC's target QP (always the dual method)."""
    q = ir.qp
    return (q is not None and q.nc > 0 and q.method == "dual") or bool(getattr(ir.settings, "target_qp", False))


def solver_sources(ir):
    """The solver sources of a QP controller's ``src/`` that it compiles: ``src/mpcgen_qp.c`` for the dual
    method (and the MPC's target QP), ``src/mpcgen_box.c`` for the bound-row method."""
    out = ["src/mpcgen_qp.c"] if uses_dual_solver(ir) else []
    return out + (["src/mpcgen_box.c"] if ir.qp is not None and ir.qp.nc and ir.qp.method == "box" else [])


def solver_files(real, method="dual", dual=True):
    """The QP solver's files of ``src/``: the fixed sources and the configuration of the precision.

    ``method = "box"``: the bound-row solver's (``mpcgen_box.h``, ``mpcgen_box.c``, the header
    ``mpcgen_qp.h`` it includes, the configuration with its macros) and, with ``dual``, ``mpcgen_qp.c``
    (the offset-free MPC's target QP).
    """
    if method == "box":
        paths = [path for path in SOLVER_SOURCES if dual or path.suffix == ".h"] + list(BOX_SOURCES)
        files = {f"src/{path.name}": path.read_text() for path in paths}
        files[f"src/{SOLVER_CONFIG}"] = _env().get_template(SOLVER_CONFIG + ".j2").render(
            real=real, qp_config=solver_config(real, c_number), box_config=box_config(real, c_number))
        return files
    files = {f"src/{path.name}": path.read_text() for path in SOLVER_SOURCES}
    files[f"src/{SOLVER_CONFIG}"] = _env().get_template(SOLVER_CONFIG + ".j2").render(
        real=real, qp_config=solver_config(real, c_number))
    return files


def _operating_point(model, real):
    """The header's operating point: C initialisers of x_op, u_op, y_op, their commented channel lists, Ts."""
    def init(values):
        return "{ " + ", ".join(c_number(v, real) for v in values) + " }" if len(values) else None

    return {"x": init(model.x_op), "u": init(model.u_op), "y": init(model.y_op),
            "x_doc": _doc_lines("the states", model.state_names, model.state_units),
            "u_doc": _doc_lines("the inputs", model.input_names, model.input_units),
            "y_doc": _doc_lines("the outputs", model.output_names, model.output_units),
            "ts": c_number(model.Ts, real) if model.Ts else None, "time_unit": model.time_unit}


def c_comment(text):
    """A string made safe inside a C comment: ``*/`` and ``/*`` broken by a space, newlines and other
    control characters (and the trigraph start ``??``) turned into spaces.

    Every user-supplied string (names, descriptions, units, docs) goes through it before it reaches a
    comment of the generated C (the ``c_comment`` filter of the templates).
    """
    s = "".join(ch if ch.isprintable() else " " for ch in str(text))
    while "*/" in s or "/*" in s or "??" in s:
        s = s.replace("*/", "* /").replace("/*", "/ *").replace("??", "? ?")
    return s


def _doc_lines(what, names, units):
    """One C comment (wrapped at 110 columns) naming the channels and their units."""
    import textwrap

    units = tuple(units) or ("",) * len(names)
    channels = ", ".join(f"{n} [{u}]" if u else str(n) for n, u in zip(names, units))
    lines = textwrap.wrap(c_comment(f"{what}: {channels}"), 104)
    return ["/* " + "\n * ".join(lines) + " */"] if lines else []


def _pad(text, width):
    """``text`` and at least one space, up to ``width`` columns (aligned comments)."""
    return text + " " * max(1, width - len(text))


def _commented(code, doc, column, width=110):
    """A line of C with its comment from ``column`` on, or, when that is too long for ``width``, the
    comment (wrapped) on the lines above it."""
    import textwrap

    if not doc:
        return code
    doc = c_comment(doc)
    head = _pad(code, column)
    if len(head) + len(doc) + 6 <= width:
        return f"{head}/* {doc} */"
    indent = code[:len(code) - len(code.lstrip())]
    lines = textwrap.wrap(doc, width - len(indent) - 6)
    return indent + "/* " + ("\n" + indent + " * ").join(lines) + " */\n" + code


def _chomp(value):
    """An expression's output without its trailing newline: the template's own newline ends the line
    (so a macro that ends in a block tag can be called on a line of its own)."""
    return value[:-1] if isinstance(value, str) and value.endswith("\n") else value


def _env():
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(_TEMPLATES)), keep_trailing_newline=True,
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
                             finalize=_chomp)
    env.filters["pad"] = _pad
    env.filters["commented"] = _commented
    env.filters["c_comment"] = c_comment
    return env


def render_qemu(prefix, real, steps, meas_body, r_body, has_solver=False, expected_body="    0.0", tol=1e-12,
                plant=None):
    """The files of ``qemu/`` (start-up, linker script, runner, vectors with the expected inputs, Makefile);
    ``has_solver``: whether the folder has a QP solver (True: ``src/mpcgen_qp.c``), or the list of its
    solver sources (:func:`solver_sources`); ``plant``: the initialiser bodies of the design plant the
    runner closes its loop on (``nx``, ``A``, ``B``, ``Cm``, ``w``, ``reset``, ``status``)."""
    if plant is None:
        plant = {"nx": 1, "A": "    0.0", "B": "    0.0", "Cm": "    0.0", "w": "    0.0", "reset": "    0",
                 "status": "    0"}
    env = _env()
    solver_srcs = (["src/mpcgen_qp.c"] if has_solver is True else list(has_solver)) if has_solver else []
    sources = [f"src/{prefix}.c", f"src/{prefix}_data.c"] + solver_srcs
    ctx = {"p": prefix, "P": prefix.upper(), "real": real, "steps": steps, "meas": meas_body, "r": r_body,
           "fmt": "%.17g" if real == "double" else "%.9g", "sources": sources, "expected": expected_body,
           "tol": repr(float(tol)), "plant": plant}
    return {
        "qemu/startup.c": env.get_template("qemu_startup.c.j2").render(ctx),
        "qemu/link.ld": env.get_template("qemu_link.ld.j2").render(ctx),
        "qemu/runner.c": env.get_template("qemu_runner.c.j2").render(ctx),
        "qemu/vectors.h": env.get_template("qemu_vectors.h.j2").render(ctx),
        "qemu/Makefile": env.get_template("qemu_Makefile.j2").render(ctx),
    }


def _is_mpcgen_folder(path):
    for js in path.glob("*.json"):
        try:
            if json.loads(js.read_text()).get("generator") == "mpcgen":
                return True
        except (OSError, ValueError):
            continue
    return False


def write_folder(out, files, meta):
    """Write ``files`` (relative path -> text) and ``NAME.json`` into ``out`` atomically.

    Through :func:`mpcgen.folders.install_folder`: a temporary folder moved into place, a
    manifest (``.mpcgen-manifest.json``) of the files mpcgen wrote; regenerating replaces those
    and keeps every file the user added (build outputs, notes, ...); a non-empty folder without a
    manifest is refused unless it is a generated folder from before manifests (it has a
    ``NAME.json`` written by mpcgen).

    Raises
    ------
    CodegenError
        If ``out`` exists and was not made by mpcgen, or a write fails.
    """
    from ..folders import FolderError, install_folder

    def write(tmp):
        for rel, text in sorted(files.items()):
            target = tmp / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text)
        (tmp / f"{meta['prefix']}.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")

    try:
        return install_folder(out, write, "controller", legacy=_is_mpcgen_folder)
    except FolderError as exc:
        raise CodegenError(str(exc)) from None


def inputs_hash(*texts):
    """SHA-256 over the inputs of a generation (problem file, model file, options)."""
    h = hashlib.sha256()
    for t in texts:
        h.update(t.encode("utf-8"))
        h.update(b"\0")
    return h.hexdigest()
