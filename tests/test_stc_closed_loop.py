"""The self-tuning GPC's generated C equals its Python reference bit for bit in verify's closed loop.

Before: ``mpcgen verify generated/first_order_stc`` (1000 samples) failed with a relative error of
9.01e-10 at sample 141 (3000 samples: 6.9e-9), although no outlier decision, covariance reset or status
differed.  The reference computed Γψ with ``numpy``'s ``@`` (BLAS ``dgemv``, fused multiply-adds), the C
with its ordered dot product: one last bit from sample 3 on, which the loop, driven out of the set points'
range at sample 141 (both loops reset there), amplified by 1e7.  The reference now uses the C's sum
(:func:`mpcgen.control.rls.ordered_dot`), and the two loops are equal to the bit.
"""

import numpy as np
import pytest

from conftest import ROOT, require_tool
from shipped import shipped_folder
from mpcgen.app.problem import build, load_problem
from mpcgen.compiled import CController
from mpcgen.reference import closed_loop_run, compare, reference_controller

PROBLEM = ROOT / "problems" / "first_order_stc.toml"


@pytest.fixture(scope="module", autouse=True)
def _cc():
    require_tool("cc")


@pytest.mark.parametrize("samples", [1000, 3000])
def test_closed_loop_c_equals_python_to_the_bit(samples):
    built = build(load_problem(PROBLEM))
    with CController(shipped_folder("first_order_stc")) as c:
        ref = reference_controller(built.controller)
        c.reset()
        run = closed_loop_run(ref, built.sysd, samples, c.N, 0, step=lambda m, r: (c.step(m, r), c.status, None),
                              reset=c.reset)
        u_py, u_c = np.array(run["u_py"]), np.array(run["u_other"])
        differ = np.flatnonzero(np.any(u_py != u_c, axis=1))
        assert differ.size == 0, (f"C and Python differ first at sample {differ[0]} "
                                  f"({u_c[differ[0]]} vs {u_py[differ[0]]}), in {differ.size} samples")
        assert run["status_other"] == run["status_py"]
        # the loop reaches the region that amplifies a last bit: the plant leaves the set points' range
        # (after sample 141 with 1000 samples; 986, 1297, 1334 and 2738 with 3000)
        assert run["resets"] == {1000: [141], 3000: [986, 1297, 1334, 2738]}[samples]
        res = compare(c, built.controller, samples=samples, seed=0, sysd=built.sysd)
    assert res.ok and res.max_rel_error == 0.0 and res.resets == len(run["resets"])
