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
    """The qemu/ folder: runner, start-up, linker script, vectors, expected answers; README section."""
    from ..reference import closed_loop_inputs, reference_controller, tolerance
    from .emit import c_array_body, render_qemu, solver_sources

    rng = np.random.default_rng(0)
    dims = ir.dims
    meas = rng.standard_normal((QEMU_STEPS, dims.nmeas))
    r = rng.standard_normal((QEMU_STEPS, dims.nr))
    real = "double" if precision == "double" else "float"
    if real == "float":  # the Python answers are for the inputs the board actually sees
        meas = meas.astype(np.float32).astype(float)
        r = r.astype(np.float32).astype(float)
    ctrl = reference_controller(controller)
    if closed_loop_inputs(ir.kind, real):
        meas, expected = _closed_loop_vectors(controller.sys, ctrl, r, rng, real, dims.N)
    else:
        expected = [np.asarray(ctrl.step(m, rr.reshape(dims.N + 1, dims.ny)), dtype=float).tolist()
                    for m, rr in zip(meas, r)]
    tol = tolerance(ir.qp.cond_H if ir.qp is not None else None, real)
    out = render_qemu(prefix, real, QEMU_STEPS, c_array_body(meas, real), c_array_body(r, real),
                      solver_sources(ir) if ir.qp is not None and ir.qp.nc > 0 else [], expected_body=c_array_body(expected, "double"), tol=tol)
    out["qemu/expected.json"] = json.dumps({"steps": QEMU_STEPS, "u": expected}, indent=1) + "\n"
    files_now = dict(files)
    files_now.update(out)
    out["README.md"] = files["README.md"] + m4_report(prefix, files_now, ir, real)
    return out


def _closed_loop_vectors(sysd, ctrl, r, rng, real, N, noise_std=0.1):
    """Measurements of the design plant in closed loop with the Python controller (equation noise), and its inputs.

    A self-tuning controller needs outputs that its inputs drive: fed outputs
    independent of its inputs, its identifier drives b_0 to 0 and its law
    K = A(1)/B(1) without bound, and no two implementations of that agree.
    The board replays these measurements (faithful while the controller itself
    is stable, as Yanou et al.'s strongly stable law is).
    """
    x = np.zeros(sysd.nx)
    meas, expected = [], []
    for rr in r:
        m = sysd.C @ x
        if real == "float":
            m = m.astype(np.float32).astype(float)
        u = np.atleast_1d(np.asarray(ctrl.step(m, rr.reshape(N + 1, sysd.ny)), dtype=float))
        meas.append(m)
        expected.append(u.tolist())
        x = sysd.A @ x + sysd.B @ u + noise_std * rng.standard_normal(sysd.nx)
    return np.array(meas), expected


