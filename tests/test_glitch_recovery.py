"""Issue 22, invariant (f): after a sensor glitch C and Python agree and both return to the fresh loop.

The glitch rule (:mod:`mpcgen.control.base`, every kind but the self-tuning GPC): a measurement or set point
that is NaN, Inf or beyond the input limit (2^502 in double, 2^54 in float) is rejected with ERR_INPUT, the
last valid input is held and nothing the controller carries changes; the next valid sample continues from
the last good state.  Here each controller kind runs in closed loop on its linear design plant (a set-point
step at sample 0), once without a glitch and once with two glitch samples (+-1e307 or +-1e38, NaN, Inf) at
sample T0: the C and its Python reference agree at every sample (statuses, inputs to the tolerance rule),
hold the last input at the glitch, and the glitched loop comes back within RECOVERY samples of the end of
the glitch to the glitch-free loop of the same implementation (to 1e-6 of the input scale in double,
1e-4, the tolerance rule's base, in float, where the two loops' rounding differs by 1e-7 relative).  Plants:
stable, integrating and open-loop unstable second-order SISO plants and a 2x2 column with dead times 0-6
samples (Wood-Berry-like gains and time constants, Ts = 1 min).  Before the rule, the offset-free MPC of
the 2x2 column held ERR_NUMERIC with its inputs at the bounds for the rest of the run after two samples of
+-1e307 in C (Python: reset, then normal).
"""

import numpy as np
import pytest

from conftest import require_tool
from mpcgen.app.problem import build, load_problem
from mpcgen.codegen import generate
from mpcgen.compiled import CController
from mpcgen.control.base import FLOAT_LIMIT, c_status
from mpcgen.reference import tolerance

SISO = '''"""y = (z - 0.5) / ((z - p1) (z - p)) u in controllable canonical form."""
from mpcgen import ModelBuilder


def make_model():
    m = ModelBuilder("plant", time="discrete", Ts=1.0)
    x1 = m.state("x1", doc="first state")
    x2 = m.state("x2", doc="delayed first state")
    u = m.input("u", doc="input")
    m.dynamics(x1=({p1} + {p}) * x1 - {p1} * {p} * x2 + u, x2=x1)
    m.output("y", 0.1 * (x1 - 0.5 * x2))
    m.operating_point(fixed={{"u": 0.0, "x2": 0.0}}, solve={{"x1": 0.0}})
    return m.build()
'''

COLUMN = '''"""A 2x2 column with Wood-Berry gains and time constants, dead times 0-6 samples, Ts = 1 min."""
import math
from mpcgen import ModelBuilder

K = ((12.8, -18.9), (6.6, -19.4))
TAU = ((16.7, 21.0), (10.9, 14.4))
D = ((0, 2), (6, 2))


def make_model():
    m = ModelBuilder("column", time="discrete", Ts=1.0)
    u = [m.input("u1", doc="reflux"), m.input("u2", doc="steam")]
    dmax = [max(D[0][j], D[1][j]) for j in range(2)]
    z = [[m.state(f"z{j}_{k}", doc="delayed input") for k in range(1, dmax[j] + 1)] for j in range(2)]
    x = [[m.state(f"x{i}{j}", doc="channel") for j in range(2)] for i in range(2)]
    dyn = {}
    for j in range(2):
        for k in range(dmax[j]):
            dyn[f"z{j}_{k + 1}"] = u[j] if k == 0 else z[j][k - 1]
    for i in range(2):
        for j in range(2):
            a = math.exp(-1.0 / TAU[i][j])
            src = u[j] if D[i][j] == 0 else z[j][D[i][j] - 1]
            dyn[f"x{i}{j}"] = a * x[i][j] + K[i][j] * (1 - a) * src
    m.dynamics(**dyn)
    m.output("y1", x[0][0] + x[0][1])
    m.output("y2", x[1][0] + x[1][1])
    names = [f"z{j}_{k}" for j in range(2) for k in range(1, dmax[j] + 1)] + [f"x{i}{j}" for i in range(2) for j in range(2)]
    m.operating_point(fixed={"u1": 0.0, "u2": 0.0}, solve={n: 0.0 for n in names})
    return m.build()
'''

PLANTS = {"stable": (0.8, 0.5), "integrating": (1.0, 0.5), "unstable": (1.2, 0.5)}

CONTROLLERS = {
    "ogpc": 'type = "ogpc"\nN = 15\nlam = 0.1\nxi = 0.5\n',
    "ogpc_qp": 'type = "ogpc"\nN = 15\nlam = 0.1\nxi = 0.5\nlimit_handling = "qp"\n[constraints]\nu_min = -1.0\nu_max = 1.0\n',
    "clarke": 'type = "clarke"\nN1 = 1\nN2 = 15\nNu = 15\nlam = 1.0\n',
    "clarke_qp": 'type = "clarke"\nN1 = 1\nN2 = 15\nNu = 5\nlam = 1.0\n[constraints]\nu_min = -1.0\nu_max = 1.0\ndu_min = -0.5\ndu_max = 0.5\n',
    "strong": 'type = "strong"\nN1 = 1\nN2 = 1\nNu = 1\nlam = 10.0\nalpha = 0.3\n',
    "lqr": 'type = "lqr"\nQ = 1.0\nR = 0.1\n',
    "mpc": 'type = "mpc"\nN = 15\nQ = 1.0\nR = 0.1\n[constraints]\nu_min = -1.0\nu_max = 1.0\n',
    "mpc_offset_free": 'type = "mpc"\nN = 15\nQy = 1.0\nR = 0.1\nobserver = "kalman"\ndisturbance = "input"\n'
                       '[constraints]\nu_min = -1.0\nu_max = 1.0\n',
    "mpc_offset_free_column": 'type = "mpc"\nN = 20\nQy = 1.0\nR = 0.1\nobserver = "kalman"\ndisturbance = "output"\n'
                              '[constraints]\nu_min = -0.25\nu_max = 0.25\n',
}

#: (plant, controller) of the matrix
CASES = [("stable", k) for k in ("ogpc", "ogpc_qp", "clarke", "clarke_qp", "strong", "lqr", "mpc", "mpc_offset_free")] \
    + [("integrating", k) for k in ("ogpc", "clarke", "lqr", "mpc", "mpc_offset_free")] \
    + [("unstable", k) for k in ("ogpc", "lqr", "mpc", "mpc_offset_free")] \
    + [("column", "mpc_offset_free_column"), ("column", "lqr")]

T, T0 = 200, 120          # samples; the first glitch sample
#: The glitched loop is back on the glitch-free one (to REL of the input scale) this many samples after
#: the glitch ends, in every case of the matrix (measured: 0, but 12 for the column's offset-free MPC in double).
RECOVERY = 15
#: What "back on the glitch-free loop" means, relative to the input scale.
REL = {"double": 1e-6, "float": 1e-4}


def _problem(tmp, plant, kind):
    if plant == "column":
        (tmp / "column.py").write_text(COLUMN)
        model = "column.py"
    else:
        p1, p = PLANTS[plant]
        (tmp / f"{plant}.py").write_text(SISO.format(p1=p1, p=p))
        model = f"{plant}.py"
    name = f"{plant}_{kind}"
    path = tmp / f"{name}.toml"
    path.write_text(f'name = "{name}"\n[model]\npath = "{model}"\n[controller]\n{CONTROLLERS[kind]}')
    return path


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    require_tool("cc")
    tmp = tmp_path_factory.mktemp("glitch")
    out = {}
    for plant, kind in CASES:
        path = _problem(tmp, plant, kind)
        for prec in ("double", "float"):
            out[plant, kind, prec] = (path, generate(path, out=tmp / f"{plant}_{kind}_{prec}", precision=prec))
    return out


def _loop(step, sysd, r, measures_state, glitch):
    """The closed loop on the design plant; ``glitch`` {sample: measurement} replaces the plant's measurement."""
    x = np.zeros(sysd.nx)
    U, S = [], []
    for t in range(T):
        m = x.copy() if measures_state else sysd.C @ x
        if t in glitch:
            m = np.broadcast_to(glitch[t], m.shape).copy()
        u, st = step(m, r)
        U.append(np.array(u, dtype=float))
        S.append(st)
        x = sysd.A @ x + sysd.B @ U[-1]
    return np.array(U), S


def _runs(path, folder, prec, glitch):
    ctrl = build(load_problem(path)).controller
    sysd, N, ny = ctrl.sys, ctrl.horizon, ctrl.ny
    r = np.tile(np.linspace(0.3, -0.2, ny), (N + 1, 1))
    if prec == "float":
        r = r.astype(np.float32).astype(float)
    out = {}
    for which in ("py", "c"):
        for g in ("fresh", "glitch"):
            if which == "py":
                ref = ctrl.reference_copy()
                if prec == "float":
                    ref.numeric_limit = FLOAT_LIMIT

                def step(m, rr, ref=ref):
                    if prec == "float":
                        m = m.astype(np.float32).astype(float)
                    return ref.step(m, rr), c_status(ref)
            else:
                c = CController(folder)

                def step(m, rr, c=c):
                    return c.step(m, rr.reshape(-1)), c.status
            out[which, g] = _loop(step, sysd, r, ctrl.measures == "state", glitch if g == "glitch" else {})
    qp = getattr(ctrl, "qp", None)
    cond = float(np.linalg.cond(qp.H)) if qp is not None else None
    return out, tolerance(cond, prec)


def recovery(U_glitch, U_fresh, end, rel=1e-6):
    """Samples after ``end`` (the last glitch sample) until the glitched inputs stay within ``rel`` of the input
    scale of the fresh ones (0: from the first valid sample on)."""
    scale = max(1.0, float(np.max(np.abs(U_fresh))))
    off = np.where(np.max(np.abs(U_glitch - U_fresh), axis=1) > rel * scale)[0]
    off = off[off > end]
    return int(off[-1] - end) if off.size else 0


@pytest.mark.parametrize("what", ["huge", "nan", "inf"])
@pytest.mark.parametrize("prec", ["double", "float"])
@pytest.mark.parametrize("plant, kind", CASES)
def test_a_glitch_is_rejected_and_both_return_to_the_fresh_loop(cases, plant, kind, prec, what):
    path, folder = cases[plant, kind, prec]
    big = 1e307 if prec == "double" else 1e38
    value = {"huge": big, "nan": np.nan, "inf": np.inf}[what]
    n = CController(folder).nmeas
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    glitch = {T0: value * sign, T0 + 1: -value * sign}
    runs, tol = _runs(path, folder, prec, glitch)
    (U_py, S_py), (U_c, S_c) = runs["py", "glitch"], runs["c", "glitch"]
    # C equals Python throughout, statuses included
    assert S_c == S_py, [(k, a, b) for k, (a, b) in enumerate(zip(S_c, S_py)) if a != b][:5]
    scale = max(1.0, float(np.max(np.abs(U_py))))
    assert np.max(np.abs(U_c - U_py)) <= tol * scale
    # the glitch is rejected: ERR_INPUT, the last valid input held
    assert S_c[T0] == S_c[T0 + 1] == 1 and all(s != 1 for k, s in enumerate(S_c) if k not in glitch)
    for U in (U_py, U_c):
        assert np.array_equal(U[T0], U[T0 - 1]) and np.array_equal(U[T0 + 1], U[T0 - 1])
    # and both return to their own glitch-free loop
    for which, U in (("py", U_py), ("c", U_c)):
        n_back = recovery(U, runs[which, "fresh"][0], T0 + 1, REL[prec])
        assert n_back <= RECOVERY, f"{which}: {n_back} samples"


#: Builds whose loop does not come back within the run after a glitch in the transient (README).
NOT_BACK = {("unstable", "mpc", "double"), ("unstable", "mpc", "float"), ("column", "mpc_offset_free_column", "double")}


@pytest.mark.parametrize("prec", ["double", "float"])
@pytest.mark.parametrize("plant, kind", CASES)
def test_a_glitch_in_the_transient_comes_back_at_the_loops_pace(cases, plant, kind, prec):
    """The README's figures: glitch at sample 3, back within 122 samples but in the three NOT_BACK builds."""
    path, folder = cases[plant, kind, prec]
    big = 1e307 if prec == "double" else 1e38
    sign = np.where(np.arange(CController(folder).nmeas) % 2 == 0, 1.0, -1.0)
    runs, tol = _runs(path, folder, prec, {3: big * sign, 4: -big * sign})
    # the statuses agree, but where the unstable plant has run away from the bounded MPC (from sample 126 the
    # float QP at its huge state reports NUMERIC where the double reference solves)
    upto = 100 if (plant, kind, prec) in NOT_BACK else T
    assert runs["c", "glitch"][1][:upto] == runs["py", "glitch"][1][:upto]
    backs = [recovery(runs[w, "glitch"][0], runs[w, "fresh"][0], 4, REL[prec]) for w in ("py", "c")]
    if (plant, kind, prec) in NOT_BACK:
        assert min(backs) >= T - 10, backs
    else:
        assert max(backs) <= 122, backs
