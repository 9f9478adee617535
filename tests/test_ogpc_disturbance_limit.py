"""A limit the constrained optimal GPC had, and that its disturbance-consistent prediction removed (issue 22).

Under a constant unmeasured input disturbance, the optimal GPC's QP used to predict without a
disturbance model (the 2-DOF integrator sigma carries the compensation), so it expected future
inputs beyond an input bound that the true steady state does not need (the quadruple tank with
u_max = +1 V and -0.5 V on pump 1: the prediction asked for v1 = +1.25 V, the steady state needs
+0.87 V); the QP held the input at the bound and the loop settled 0.222 V off on y1.  The rows now
predict with the Kalman innovation held constant (mpcgen/control/constrained.py), and the loop
reaches the set point with or without the bound, as the linear MPC with a disturbance model does
(see problems/README.md, "[constraints] with the optimal GPC").
"""

import numpy as np
import pytest

from conftest import MODELS

from mpcgen.app.problem import build, load_problem
from mpcgen.app.scenario import run_problem

HEAD = f'''
name = "qt_box"
[model]
path = "{MODELS / 'quadruple_tank.py'}"
[discretization]
Ts = 5.0
'''
OGPC = '''
[controller]
type = "ogpc"
N = 30
Nu = 10
lam = 0.01
xi = 0.5
observer = "kalman"
meas_var = 1e-3
'''
MPC = '''
[controller]
type = "mpc"
N = 30
Nu = 10
Qy = [1.0, 1.0]
R = 0.01
observer = "kalman"
disturbance = "input"
'''
TAIL = '''
[constraints]
u_min = -1.5
u_max = {u_max}
[simulation]
steps = 400
plant = "linear"
setpoint = {{ type = "step", value = [1.0, 0.6], at = 4 }}
input_disturbance = {{ type = "step", value = [-0.5, 0.0], at = 120 }}
'''


def _final_error(tmp_path, controller, u_max):
    path = tmp_path / "p.toml"
    path.write_text(HEAD + controller + TAIL.format(u_max=u_max))
    res = run_problem(build(load_problem(path)))
    return np.max(np.abs(res.y[-1] - res.r[-1])), res.u[-1]


@pytest.mark.parametrize("u_max", [1.0, 10.0])
def test_offset_free_mpc_reaches_the_set_point_with_or_without_the_bound(tmp_path, u_max):
    err, u = _final_error(tmp_path, MPC, u_max)
    assert err < 1e-9
    assert u[0] == pytest.approx(3.8697, abs=1e-3)      # inside the bound: the steady state does not need it


def test_the_constrained_optimal_gpc_reaches_the_set_point_with_or_without_the_bound(tmp_path):
    far, _ = _final_error(tmp_path, OGPC, 10.0)
    near, u = _final_error(tmp_path, OGPC, 1.0)
    assert far < 1e-5                                  # the bound never binds: offset-free
    assert near < 1e-5                                 # was 0.222 (the prediction needed the bound)
    assert u[0] == pytest.approx(3.8697, abs=1e-3)      # inside the bound: the steady state does not need it
