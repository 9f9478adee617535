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
from ..model import _C_KEYWORDS
from .ir import CodegenError

__all__ = ["c_number", "c_array_body", "render", "render_qemu", "write_folder", "check_prefix"]

_TEMPLATES = Path(__file__).parent / "templates"


def check_prefix(prefix):
    """A prefix must be a lowercase C identifier that is not a keyword."""
    import re

    if not isinstance(prefix, str) or not re.match(r"^[a-z][a-z0-9_]{0,30}$", prefix):
        raise CodegenError(f"prefix {prefix!r} is not valid: expected lowercase letters, digits and underscores, "
                           "starting with a letter, at most 31 characters")
    if prefix in _C_KEYWORDS or keyword.iskeyword(prefix):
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


def c_array_body(M, real, per_line=4):
    """The initialiser body of a row-major array."""
    flat = np.asarray(M, dtype=float).reshape(-1)
    if flat.size == 0:
        return "    " + c_number(0.0, real)
    items = [c_number(v, real) for v in flat]
    lines = []
    for i in range(0, len(items), per_line):
        lines.append("    " + ", ".join(items[i:i + per_line]) + ("," if i + per_line < len(items) else ""))
    return "\n".join(lines)


_DOCS = {
    "Phi": "feed-forward gain on the set points (seed 000 eqs 20-23 for the GPC)",
    "F": "state feedback gain, seed 000 eq 24",
    "C": "output matrix of the design model",
    "A": "state matrix of the design model (Kalman predictor)",
    "B": "input matrix of the design model (Kalman predictor)",
    "K": "Kalman predictor gain, seed 000 eq 37",
    "Et": "E~ = C (I - A + B F)^-1, seed 000 eq 31",
    "Jt": "integral gain J~ = (1 - xi)(E~ B)^-1, seed 000 eq 44",
    "EBPhi": "E~ B Phi, for h(t) of seed 000 eq 35",
}


def workspace_bytes(ir, real):
    """sizeof(NAME_workspace) on the usual 32- and 64-bit ABIs: the real arrays, has_prev and status."""
    size = 8 if real == "double" else 4
    return size * (2 * ir.nx + 4 * ir.ny + ir.nu) + 2 * 4


def render(ir, prefix, real, problem_comment, description, problem_file, options, demo_steps=60):
    """Render every file of the folder: a dict relative path -> text."""
    env = _env()
    arrays = []
    data_bytes = 0
    size_of = 8 if real == "double" else 4
    for name, M in ir.arrays.items():
        M = np.atleast_2d(np.asarray(M, dtype=float))
        arrays.append({"name": name, "rows": M.shape[0], "cols": M.shape[1], "size": max(1, M.size),
                       "doc": _DOCS.get(name, name), "body": c_array_body(M, real)})
        data_bytes += max(1, M.size) * size_of
    ws_bytes = workspace_bytes(ir, real)
    ctx = {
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
        f"src/{prefix}.c": env.get_template("controller.c.j2").render(ctx),
        "example/main.c": env.get_template("main.c.j2").render(ctx),
        "Makefile": env.get_template("Makefile.j2").render(ctx),
        "CMakeLists.txt": env.get_template("CMakeLists.txt.j2").render(ctx),
        "README.md": env.get_template("README.md.j2").render(ctx),
    }
    return files


def _env():
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(_TEMPLATES)), keep_trailing_newline=True,
                              undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)


def render_qemu(prefix, real, steps, meas_body, r_body):
    """The files of ``qemu/`` (start-up, linker script, runner, vectors, Makefile)."""
    env = _env()
    ctx = {"p": prefix, "P": prefix.upper(), "real": real, "steps": steps, "meas": meas_body, "r": r_body,
           "fmt": "%.17g" if real == "double" else "%.9g"}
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
