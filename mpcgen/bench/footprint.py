"""Flash, RAM and stack of every shipped problem's controller on a Cortex-M4F.

:func:`footprints` generates the C of each problem file (float and double),
cross-compiles it with ``arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb
-mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2`` and reads ``arm-none-eabi-size``
(:func:`mpcgen.codegen.m4_footprint`, the figures the generated README
reports for ``--target cortex-m4-qemu``).  Closed-form laws and QP
controllers alike: this is the table an engineer picks a part number from.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from ..folders import controller_metadata
from .native import BenchError

__all__ = ["shipped_problems", "footprints"]


def shipped_problems(root=None):
    """The problem files under ``problems/`` of the shipped examples (:func:`mpcgen.shipped.examples_root`), or of ``root``."""
    from ..shipped import examples_root

    root = Path(root) if root is not None else examples_root()
    return sorted((root / "problems").glob("*.toml"))


def footprints(paths, precisions=("float", "double")):
    """Footprint rows of problem files.

    Parameters
    ----------
    paths : sequence of path
        Problem files.
    precisions : sequence of str
        ``"float"`` and/or ``"double"``.

    Returns
    -------
    list of dict
        One per (problem, precision): ``problem``, ``precision``,
        ``controller`` (the IR kind), ``qp`` (constraint rows, 0 for a
        closed-form law) and the keys of :func:`mpcgen.codegen.m4_footprint`;
        or ``error`` with the reason when a problem cannot be measured.

    Raises
    ------
    BenchError
        When the ARM toolchain is not installed.
    """
    from ..app.problem import build, load_problem
    from ..codegen import generate, m4_footprint

    if shutil.which("arm-none-eabi-gcc") is None or shutil.which("arm-none-eabi-size") is None:
        raise BenchError("not installed: arm-none-eabi-gcc / arm-none-eabi-size")
    rows = []
    with tempfile.TemporaryDirectory(prefix="mpcgen_footprint_") as tmp:
        for path in paths:
            path = Path(path)
            built = build(load_problem(path))
            ir = built.controller.to_ir()
            for precision in precisions:
                row = {"problem": built.name, "precision": precision, "controller": ir.kind,
                       "qp": ir.qp.nc if ir.qp is not None else 0}
                folder = generate(built.controller, out=Path(tmp) / f"{built.name}_{precision}", precision=precision,
                                  name=built.name)
                files = {str(p.relative_to(folder)): p.read_text() for p in folder.rglob("*")
                         if p.is_file() and p.suffix in (".c", ".h")}
                prefix = controller_metadata(folder)[1]["prefix"]
                row.update(m4_footprint(prefix, files, ir, "double" if precision == "double" else "float"))
                rows.append(row)
    return rows
