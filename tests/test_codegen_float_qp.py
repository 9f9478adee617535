"""Accuracy of the float build of the dense QP solver (mpcgen_qp.c) on a long-horizon MPC QP.

The bench problem random_m2_n100_tight (200 variables, 200 input bounds, about 100 active at the
optimum, cond(H) = 152) has a J0 = L^-1 whose entries decay exponentially away from the diagonal,
below 1e-20.  A Givens rotation of two such entries squared them into float's subnormal range, where
a^2 + b^2 keeps a few bits only: c and s were not normalised, the first addition alone left
Jt H Jt' - I at 0.4, and every answer of the sequence was 2.5e-2 off (feasible, same iteration
counts as double, but suboptimal).  The float answers must be within the project's tolerance
max(1e-4, 10 eps_float cond(H)) max(1, |z_ref|) of the reference, warm and cold.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")

PROBLEM = Path(__file__).resolve().parents[1] / "mpcgen" / "bench" / "problems" / "random_m2_n100_tight.toml"
EPS_FLOAT = float(np.finfo(np.float32).eps)


def test_float_qp_accurate_on_long_horizon_with_tiny_factor_entries(tmp_path):
    from mpcgen.bench.c_driver import CDriver
    from mpcgen.bench.sequences import problem_sequence
    from mpcgen.codegen import generate_problem

    built, seq = problem_sequence(PROBLEM, steps=8)
    cond = float(np.linalg.cond(seq.qp.H))
    folder = generate_problem(PROBLEM, out=tmp_path / "float", precision="float")
    assert "#define MPCGEN_QP_GIVENS_TINY" in (Path(folder) / "src" / "mpcgen_qp_config.h").read_text()
    res = next(iter(CDriver(folder, seq, "mpcgen", ("gcc -O2",), tmp_path).run_once("wc").values()))
    tol = max(1e-4, 10 * EPS_FLOAT * cond) * np.maximum(1.0, np.abs(seq.z_ref).max(axis=1))
    for mode in ("warm", "cold"):
        z = np.asarray(res[mode].z)
        assert np.all(res[mode].ok), mode
        err = np.abs(z - seq.z_ref).max(axis=1)
        assert np.all(err <= tol), (mode, err.max(), tol.min())
        # not just within the tolerance: cond(H) = 152 leaves float about 1e-6
        assert err.max() < 1e-5, (mode, err.max())
        # the objective of the reference, not that of a feasible but suboptimal point
        H = seq.qp.H
        for k in range(len(seq)):
            obj = 0.5 * z[k] @ H @ z[k] + seq.f[k] @ z[k]
            ref = 0.5 * seq.z_ref[k] @ H @ seq.z_ref[k] + seq.f[k] @ seq.z_ref[k]
            assert abs(obj - ref) <= 1e-4 * max(1.0, abs(ref)), (mode, k, obj, ref)
