"""C code generation: a problem file in, a self-describing folder of C99 out.

The flow follows acados' without its weight: build the problem (model,
operating point, design), extract the constant data into an IR
(:mod:`mpcgen.codegen.ir`), render the templates (:mod:`mpcgen.codegen.emit`)
and write the folder atomically.  :func:`generate` does all of it.
"""

from __future__ import annotations

import json
from pathlib import Path

from .. import __version__
from .emit import check_prefix, inputs_hash, render, write_folder
from .ir import CodegenError, ControllerIR, controller_ir

__all__ = ["generate", "CodegenError", "ControllerIR", "controller_ir"]


def generate(problem_path, out=None, precision="double", prefix=None, target="host"):
    """Generate the C controller of a problem file.

    Parameters
    ----------
    problem_path : str or Path
    out : str or Path, optional
        Output folder; ``generated/NAME`` next to the problem's ``problems/``
        folder by default (the repository's ``generated/``).
    precision : {"double", "float"}
    prefix : str, optional
        Symbol prefix (a lowercase C identifier); the problem's name by default.
    target : {"host"}
        Only the host target is generated so far.

    Returns
    -------
    Path
        The written folder.
    """
    from ..problem import build, load_problem

    if precision not in ("double", "float"):
        raise CodegenError(f"precision must be 'double' or 'float', got {precision!r}")
    if target != "host":
        raise CodegenError(f"target {target!r} is not available yet; expected 'host'")
    problem, path = load_problem(problem_path)
    built = build(problem, path)
    prefix = check_prefix(prefix or built.name)
    ir = controller_ir(built)
    if out is None:
        out = path.parent.parent / "generated" / built.name
    options = "" if precision == "double" else " --precision float"
    if prefix != built.name:
        options += f" --prefix {prefix}"
    problem_file = f"problems/{path.name}" if path.parent.name == "problems" else path.name
    files = render(ir, prefix, "double" if precision == "double" else "float",
                   f"{built.name} ({problem_file})", problem.description or built.name, problem_file, options)
    model_text = Path(str(built.model.source).split(":")[0]).read_text() if built.model.source else ""
    meta = {
        "generator": "mpcgen", "mpcgen_version": __version__, "prefix": prefix, "precision": precision,
        "target": target, "problem": json.loads(problem.model_dump_json()), "problem_file": problem_file,
        "inputs_sha256": inputs_hash(path.read_text(), model_text, precision, prefix, target, __version__),
        "sizes": {"nx": ir.nx, "nu": ir.nu, "ny": ir.ny, "N": ir.N, "nr": ir.nr, "nmeas": ir.nmeas},
        "measures": ir.measures, "controller": ir.kind,
    }
    return write_folder(out, files, meta)
