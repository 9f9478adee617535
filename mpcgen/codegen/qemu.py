"""The ``qemu/`` folder of ``--target cortex-m4-qemu``: a bare-metal runner for QEMU's mps2-an386 board.

Start-up code, linker script, semihosting output, seeded test vectors, and the
answers of the Python reference (:func:`mpcgen.reference.reference_controller`)
in ``qemu/expected.json``.
"""

from __future__ import annotations

import json

import numpy as np

from .measure import m4_report

__all__ = ["QEMU_STEPS", "qemu_files"]

QEMU_STEPS = 200


def qemu_files(controller, ir, prefix, precision, files):
    """The qemu/ folder: runner, start-up, linker script, vectors, expected answers; README section.

    The vectors are a closed loop of the Python reference on the design plant
    (:func:`mpcgen.reference.closed_loop_run`: set points and input disturbances scaled to the problem);
    the board runs its own copy of that plant (in double) with the same set points, disturbances and
    resets, and compares its inputs and statuses with the reference's.
    """
    from ..reference import MAX_TOLERANCE, closed_loop_run, reference_controller, tolerance
    from .emit import c_array_body, render_qemu, solver_sources

    dims = ir.dims
    real = "double" if precision == "double" else "float"
    ctrl = reference_controller(controller)
    if real == "float":
        from ..control.base import FLOAT_LIMIT

        ctrl.numeric_limit = FLOAT_LIMIT
    sysd = controller.sys
    run = closed_loop_run(ctrl, sysd, QEMU_STEPS, dims.N, 0, real)
    inp = run["inputs"]
    meas = np.array(run["meas"])
    r = inp.r.astype(np.float32).astype(float) if real == "float" else inp.r
    expected = [u.tolist() for u in run["u_py"]]
    Cm = np.eye(sysd.nx) if inp.measures_state else np.asarray(sysd.C, dtype=float)
    reset = np.zeros(QEMU_STEPS)
    reset[run["resets"]] = 1
    plant = {"nx": sysd.nx, "A": c_array_body(sysd.A, "double"), "B": c_array_body(sysd.B, "double"),
             "Cm": c_array_body(Cm, "double"), "w": c_array_body(inp.w, "double"),
             "reset": c_array_body(reset, "unsigned char"), "status": c_array_body(run["status_py"], "int")}
    tol = min(tolerance(ir.qp.cond_H if ir.qp is not None else None, real), MAX_TOLERANCE)
    out = render_qemu(prefix, real, QEMU_STEPS, c_array_body(meas, real), c_array_body(r, real),
                      solver_sources(ir) if ir.qp is not None and ir.qp.nc > 0 else [],
                      expected_body=c_array_body(expected, "double"), tol=tol, plant=plant)
    out["qemu/expected.json"] = json.dumps({"steps": QEMU_STEPS, "u": expected, "status": run["status_py"],
                                            "resets": run["resets"]}, indent=1) + "\n"
    files_now = dict(files)
    files_now.update(out)
    out["README.md"] = files["README.md"] + m4_report(prefix, files_now, ir, real)
    return out
