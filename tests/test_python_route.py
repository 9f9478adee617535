"""Code generation from objects: controllers built in Python, without any file, generated, compiled and called."""

import numpy as np
import pytest

from conftest import require_tool
import mpcgen
from mpcgen.reference import compare


@pytest.fixture(scope="module", autouse=True)
def _cc():
    require_tool("cc")


def _plant_2x2():
    """A stable 2x2 plant with coupling, built from matrices."""
    A = np.array([[0.9, 0.1, 0.0], [0.0, 0.8, 0.05], [0.02, 0.0, 0.7]])
    B = np.array([[0.5, 0.0], [0.1, 0.4], [0.0, 0.3]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return mpcgen.DiscreteLTI(A, B, C, Ts=0.1, state_names=["a", "b", "c"], input_names=["u1", "u2"],
                              output_names=["y1", "y2"])


@pytest.mark.parametrize("make", [
    lambda s: mpcgen.OptimalGPC(s, N=12, lam=0.1, xi=0.5, observer="kalman"),
    lambda s: mpcgen.ConstrainedOGPC(mpcgen.OptimalGPC(s, N=12, lam=0.1, xi=0.5),
                                     mpcgen.Constraints(u_min=-0.3, u_max=0.3, du_min=-0.1, du_max=0.1)),
    lambda s: mpcgen.MPC(s, 10, Q=1.0, R=0.1, constraints=mpcgen.Constraints(u_min=-0.5, u_max=0.5)),
    lambda s: mpcgen.lqr(s, Q=1.0, R=0.1),
], ids=["ogpc_kalman", "ogpc_qp", "mpc", "lqr"])
def test_generate_from_an_object(tmp_path, make):
    sysd = _plant_2x2()
    ctrl = make(sysd)
    folder = mpcgen.generate(ctrl, tmp_path / "made_in_python", name="made_in_python")
    c = mpcgen.CController(folder)
    res = compare(c, ctrl, samples=300, seed=3)
    assert res.ok, res
    assert c.meta["problem_file"] is None and c.meta["name"] == "made_in_python"


def test_generate_does_not_change_the_callers_controller(tmp_path):
    sysd = _plant_2x2()
    ctrl = mpcgen.ConstrainedOGPC(mpcgen.OptimalGPC(sysd, N=12, lam=0.1), mpcgen.Constraints(u_max=0.2),
                                  solver="osqp")
    mpcgen.generate(ctrl, tmp_path / "g", name="g", target="cortex-m4-qemu")
    assert ctrl.solver_name == "osqp" and "_solver" not in ctrl.__dict__


def test_build_stays_the_function_after_the_compiled_module_is_imported():
    """mpcgen.build is the problem-file builder, whatever submodules were imported before (no module of that name)."""
    import mpcgen
    import mpcgen.compiled  # noqa: F401

    assert callable(mpcgen.build) and mpcgen.build.__module__ == "mpcgen.app.problem"
    assert mpcgen.CController.__module__ == "mpcgen.compiled"
