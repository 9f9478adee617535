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
import keyword
import os
import shutil
import tempfile
from pathlib import Path

import jinja2
import numpy as np

from .. import __version__
from ..names import C_KEYWORDS
from .ir import CodegenError
from .ir_polynomial import POLY_KINDS
from .qp_data import SOLVER_CONFIG, SOLVER_SOURCES, solver_config, solver_work_sizes

__all__ = ["c_number", "c_bound", "c_array_body", "render", "render_qemu", "write_folder", "check_prefix"]

_TEMPLATES = Path(__file__).parent / "templates"


def check_prefix(prefix):
    """A prefix must be a lowercase C identifier that is not a keyword."""
    import re

    if not isinstance(prefix, str) or not re.match(r"^[a-z][a-z0-9_]{0,30}$", prefix):
        raise CodegenError(f"prefix {prefix!r} is not valid: expected lowercase letters, digits and underscores, "
                           "starting with a letter, at most 31 characters")
    if prefix in C_KEYWORDS or keyword.iskeyword(prefix):
        raise CodegenError(f"prefix {prefix!r} is a C or Python keyword")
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


_DOCS = {
    "Phi": "feed-forward gain on the set points (Kobayashi et al. 1999 eqs 20-23 for the GPC)",
    "F": "state feedback gain, Kobayashi et al. 1999 eq 24",
    "C": "output matrix of the design model",
    "A": "state matrix of the design model (Kalman predictor)",
    "B": "input matrix of the design model (Kalman predictor)",
    "K": "Kalman predictor gain, Kobayashi et al. 1999 eq 37",
    "Et": "E~ = C (I - A + B F)^-1, Kobayashi et al. 1999 eq 31",
    "Jt": "integral gain J~ = (1 - xi)(E~ B)^-1, Kobayashi et al. 1999 eq 44",
    "EBPhi": "E~ B Phi, for h(t) of Kobayashi et al. 1999 eq 35",
    "EtB": "E~ B, the feedback of what the constraints changed into the integrator",
    "qp_J0": "L^-1 with H = L L' (packed lower rows), the solver's initial J'",
    "qp_H": "the QP Hessian H (packed lower rows), for the KKT refinement",
    "qp_As": "general constraint rows divided by their norms",
    "qp_kind": "row kind: 0 general, 1 box (one nonzero), 2 zero",
    "qp_ref": "box row: its column; general row: its row in qp_As",
    "qp_sign": "box row: the sign of its nonzero",
    "qp_norm": "Euclidean norm of each constraint row",
    "HiFt": "(H^-1 F)' (column j of H^-1 F is row j): the unconstrained minimiser is -(H^-1 F p + H^-1 f0)",
    "Hif0": "H^-1 f0",
    "l0": "constant part of the lower bounds (the problem file's bounds)",
    "u0": "constant part of the upper bounds",
    "row_group": "row group: 0 amplitude, 1 rate, 2 soft output max, 3 soft output min, 4 slack",
    "row_channel": "input channel (groups 0, 1) or output channel (groups 2-4) of each row",
    "rate_row": "first-move rate rows whose amplitude row wins on a conflict",
    "du0_row": "the first move's rate row of each input (its bounds clamp the input when the QP fails)",
    "amp_row": "the amplitude row of each rate_row",
    "u_min0": "input amplitude bounds of the problem file (the clamp of the applied input)",
    "u_max0": "input amplitude bounds of the problem file",
}


def _struct_size(fields, real_size):
    """sizeof of a C struct of ``(kind, count)`` fields in order ('real', 'int' or ('struct', bytes, align))."""
    off, align = 0, 4
    for kind, count in fields:
        size, al = (real_size, real_size) if kind == "real" else (4, 4) if kind == "int" else kind[1:]
        if count == 0:
            continue
        off = -(-off // al) * al + size * count
        align = max(align, al)
    return -(-off // align) * align


def workspace_bytes(ir, real):
    """sizeof(NAME_workspace) on the usual 32- and 64-bit ABIs: the header's fields in order, with padding."""
    size = 8 if real == "double" else 4
    q = ir.qp
    if ir.kind in POLY_KINDS:                   # histories of y, v (u or du) and w, (u_prev,) u_last
        e = ir.extra
        reals = e["nS"] + max(e["nR"] - 1, 1) + e["nT"] + (ir.nu if ir.kind == "clarke" else 0)
        if ir.kind == "stc":                    # longer u history, yid, theta, Gamma, the law
            reals = (e["NYH"] + e["NVH"] + e["NWH"] + e["NYID"] + e["NTH"] * (1 + e["NTH"])
                     + e["nR"] + e["nS"] + e["nT"])
        return _struct_size([("real", reals + ir.nu), ("int", 4 if ir.kind == "stc" else 2)], size)
    if q is None:
        return _struct_size([("real", 2 * ir.nx + 4 * ir.ny + ir.nu), ("int", 2)], size)
    fields = []
    ints = 4
    if q["nc"]:
        rwork, iwork = solver_work_sizes(q["n"], q["m"])
        fields += [("real", q["n"] + rwork + 4 * q["m"])]
        ints += iwork
    reals = q["np"] + q["nz"] + 3 * ir.nu
    if ir.kind == "clarke_qp":
        reals += max(ir.extra["nF"], 1) + max(ir.extra["nG"], 1)
    if ir.kind == "ogpc_qp":
        reals += ir.ny + 2 * ir.nx + 4 * ir.ny
    fields += [("real", reals + ir.nu), ("int", ints)]
    return _struct_size(fields, size)


def render(ir, prefix, real, problem_comment, description, problem_file, options, demo_steps=60):
    """Render every file of the folder: a dict relative path -> text."""
    env = _env()
    arrays = []
    data_bytes = 0
    size_of = 8 if real == "double" else 4
    docs = {**_DOCS, **ir.extra.get("docs", {})}
    for name, M, ctype, bounds in _all_arrays(ir):
        M = np.atleast_2d(np.asarray(M, dtype=float))
        c_type = f"{prefix}_real" if ctype == "real" else ctype
        arrays.append({"name": name, "rows": M.shape[0], "cols": M.shape[1], "size": max(1, M.size),
                       "doc": docs.get(name, name), "body": c_array_body(M, real if ctype == "real" else ctype,
                                                                         bounds=bounds),
                       "ctype": c_type})
        data_bytes += max(1, M.size) * (size_of if ctype == "real" else 4 if ctype == "int" else 1)
    ws_bytes = workspace_bytes(ir, real)
    qp_ctx = _qp_context(ir, real)
    poly_ctx = _poly_context(ir, real)
    sources = [f"src/{prefix}.c", f"src/{prefix}_data.c"] + (["src/mpcgen_qp.c"] if qp_ctx.get("nc") else [])
    ctx = {
        **qp_ctx, **poly_ctx, "kind": ir.kind, "sources": sources,
        "uses_math": ir.qp is not None or poly_ctx["poly_sqrt"],
        "p": prefix, "P": prefix.upper(), "version": __version__, "real": real,
        "zero": c_number(0.0, real), "one": c_number(1.0, real),
        "nx": ir.nx, "nu": ir.nu, "ny": ir.ny, "N": ir.N, "nr": ir.nr, "nrr": ir.nrr, "roff": ir.roff,
        "nmeas": ir.nmeas, "measures": ir.measures, "observer": ir.observer, "integrator": ir.integrator,
        "kind_comment": ir.kind_comment, "problem_comment": problem_comment, "arrays": arrays,
        "plant_A": c_array_body(ir.plant["A"], real), "plant_B": c_array_body(ir.plant["B"], real),
        "plant_C": c_array_body(ir.plant["C"], real), "demo_steps": demo_steps,
        "description": description, "problem_file": problem_file, "options": options,
        "data_bytes": data_bytes, "ws_bytes": ws_bytes,
        "meas_names": ", ".join(ir.names["states"] if ir.measures == "state" else ir.names["outputs"]),
        "out_names": ", ".join(ir.names["outputs"]), "in_names": ", ".join(ir.names["inputs"]),
        "u_op": ", ".join(format(v, ".10g") for v in ir.u_op),
    }
    files = {
        f"include/{prefix}_config.h": env.get_template("config.h.j2").render(ctx),
        f"include/{prefix}.h": env.get_template("header.h.j2").render(ctx),
        f"src/{prefix}_data.h": env.get_template("data.h.j2").render(ctx),
        f"src/{prefix}_data.c": env.get_template("data.c.j2").render(ctx),
        f"src/{prefix}.c": env.get_template("controller_poly.c.j2" if ir.kind in POLY_KINDS else
                                            "controller_qp.c.j2" if ir.qp is not None else "controller.c.j2").render(ctx),
        "example/main.c": env.get_template("main.c.j2").render(ctx),
        "Makefile": env.get_template("Makefile.j2").render(ctx),
        "CMakeLists.txt": env.get_template("CMakeLists.txt.j2").render(ctx),
        "README.md": env.get_template("README.md.j2").render(ctx),
    }
    if qp_ctx.get("nc"):
        files.update(solver_files(real))
    return files


def solver_files(real):
    """The QP solver's files of ``src/``: the fixed sources and the configuration of the precision."""
    files = {f"src/{path.name}": path.read_text() for path in SOLVER_SOURCES}
    files[f"src/{SOLVER_CONFIG}"] = _env().get_template(SOLVER_CONFIG + ".j2").render(
        real=real, qp_config=solver_config(real, c_number))
    return files


def _all_arrays(ir):
    """(name, values, C type, may hold inf) of every constant array of the controller."""
    out = [(name, M, "real", False) for name, M in ir.arrays.items()]
    q = ir.qp
    if q is None:
        return out
    out += [("HiFt", q["K"].T, "real", False), ("Hif0", q["k0"], "real", False),
            ("u_min0", q["u_min"], "real", True), ("u_max0", q["u_max"], "real", True)]
    if q["nc"]:
        out += [("qp_J0", q["J0"], "real", False), ("qp_H", q["H"], "real", False)]
        if q["ng"]:
            out.append(("qp_As", q["As"], "real", False))
        out += [("qp_kind", q["kind"], "unsigned char", False), ("qp_ref", q["ref"], "int", False),
                ("qp_sign", q["sign"], "real", False), ("qp_norm", q["norm"], "real", False),
                ("l0", q["l0"], "real", True), ("u0", q["u0"], "real", True),
                ("row_group", q["group"], "unsigned char", False), ("row_channel", q["channel"], "int", False)]
        if q["has_du"]:
            out.append(("du0_row", q["du0_row"], "int", False))
        if len(q["rate_row"]):
            out += [("rate_row", q["rate_row"], "int", False), ("amp_row", q["amp_row"], "int", False)]
    return out


def _bound_rows(q, real):
    """Per constraint row, the C expressions of ``L p`` and ``U p`` (the sparsity is known offline).

    Each is a sum of ``value * p[col]`` terms in column order (what the
    compressed-row loop would compute), or ``None`` for an empty row.
    """
    rows = []
    for i in range(q["nc"]):
        exprs = []
        for ptr, col, val in ((q["L_ptr"], q["L_col"], q["L_val"]), (q["U_ptr"], q["U_col"], q["U_val"])):
            terms = [f"{c_number(val[k], real)} * p[{int(col[k])}]" for k in range(ptr[i], ptr[i + 1])]
            exprs.append(" + ".join(terms) if terms else None)
        rows.append({"i": i, "lo": exprs[0], "hi": exprs[1]})
    return rows


def _qp_context(ir, real):
    """Template variables of the QP controllers."""
    q = ir.qp
    if q is None:
        return {"qp": None, "nc": 0}
    offsets, off = {}, 0
    for name, size in ir.params:
        offsets[name] = (off, size)
        off += size
    return {"qp": q, "qp_n": q["n"], "qp_m": q["m"], "qp_ng": q["ng"], "qp_max_iter": q["max_iter"],
            "qp_real_work": solver_work_sizes(q["n"], q["m"])[0], "qp_int_work": solver_work_sizes(q["n"], q["m"])[1],
            "nz": q["nz"], "np_": q["np"],
            "nc": q["nc"], "npairs": len(q["rate_row"]), "has_u": q["has_u"], "has_du": q["has_du"],
            "has_y": q["has_y"], "params": ir.params, "poff": offsets, "extra": ir.extra,
            "sqrt": "sqrtf" if real == "float" else "sqrt",
            "qp_has_zero": bool(np.any(np.asarray(q["kind"]) == 2)),
            "bound_rows": _bound_rows(q, real),
            "y_max_channels": sorted(set(int(c) for g, c in zip(q["group"], q["channel"]) if g == 2)),
            "y_min_channels": sorted(set(int(c) for g, c in zip(q["group"], q["channel"]) if g == 3))}


def _poly_context(ir, real):
    """Template variables of the polynomial controllers (Clarke's GPC, the strongly stable and self-tuning GPC)."""
    if ir.kind not in POLY_KINDS:
        return {"poly": None, "poly_sqrt": False}
    e = ir.extra
    num = {"half": 0.5, "tol": 1e-12, "cond_max": 1e12, "jacobi_tiny": 1e-18 if real == "double" else 1e-9}
    if ir.kind == "stc":
        num.update({"lam": e["lam"], "alpha": e["alpha"], "rho": e["forgetting"]})
    sqrt = ir.kind == "stc" and e["Nu"] > 1
    return {"poly": {**{k: v for k, v in e.items() if k != "docs"}, **{k: c_number(v, real) for k, v in num.items()}},
            "poly_sqrt": sqrt, **({"sqrt": "sqrtf" if real == "float" else "sqrt"} if sqrt else {})}


def _env():
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(_TEMPLATES)), keep_trailing_newline=True,
                              undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)


def render_qemu(prefix, real, steps, meas_body, r_body, nc=0):
    """The files of ``qemu/`` (start-up, linker script, runner, vectors, Makefile)."""
    env = _env()
    sources = [f"src/{prefix}.c", f"src/{prefix}_data.c"] + (["src/mpcgen_qp.c"] if nc else [])
    ctx = {"p": prefix, "P": prefix.upper(), "real": real, "steps": steps, "meas": meas_body, "r": r_body,
           "fmt": "%.17g" if real == "double" else "%.9g", "nc": nc, "sources": sources}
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

    Raises
    ------
    CodegenError
        If ``out`` exists and was not made by mpcgen, or a write fails.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CodegenError(f"{out}: exists and is not a folder")
    if out.exists() and any(out.iterdir()) and not _is_mpcgen_folder(out):
        raise CodegenError(f"{out}: the folder exists and was not made by mpcgen; refusing to overwrite it")
    parent = out.parent if str(out.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    except OSError as exc:
        raise CodegenError(f"{out}: cannot create a folder there: {exc.strerror}") from None
    try:
        for rel, text in sorted(files.items()):
            target = tmp / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text)
        (tmp / f"{meta['prefix']}.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        os.chmod(tmp, 0o755)
        backup = None
        if out.exists():
            backup = parent / f".{out.name}.old"
            if backup.exists():
                shutil.rmtree(backup)
            os.replace(out, backup)
        os.replace(tmp, out)
        if backup is not None:
            shutil.rmtree(backup)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise CodegenError(f"{out}: writing the generated folder failed: {exc}") from None
    return out


def inputs_hash(*texts):
    """SHA-256 over the inputs of a generation (problem file, model file, options)."""
    h = hashlib.sha256()
    for t in texts:
        h.update(t.encode("utf-8"))
        h.update(b"\0")
    return h.hexdigest()
