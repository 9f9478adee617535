"""The MIMO Clarke GPC (matrix-polynomial CARIMA, Camacho and Bordons 2007, chapter 6) on the Wood-Berry column.

The plant is built here, not from a model file: the Wood-Berry distillation column (Wood and Berry 1973),
time in minutes, Ts = 1 min,

    G11 = 12.8 e^-s / (16.7 s + 1)    G12 = -18.9 e^-3s / (21 s + 1)
    G21 = 6.6 e^-7s / (10.9 s + 1)    G22 = -19.4 e^-3s / (14.4 s + 1)

each element a zero-order-hold first-order lag behind an integer shift register of its dead time.
The checks are independent of the controller's own algebra: the step-response matrix G against the
plant's simulated step response, the unconstrained law against the least-squares solution of the GPC
cost built from that step response and the plant's simulated free response, offset-free tracking under
a constant disturbance, and the generated C against the Python in closed loop (double and float).
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import require_tool
from mpcgen.control.clarke import ClarkeGPC, matrix_polynomials
from mpcgen.control.constrained_clarke import ConstrainedClarkeGPC
from mpcgen.control.strong_stability import StronglyStableGPC
from mpcgen.errors import DimensionError, GPCDesignError, MpcgenError
from mpcgen.plant.lti import ss
from mpcgen.qp.rows import Constraints

#: (gain, time constant [min], dead time [samples]) of each element, row = output, column = input.
WOOD_BERRY = [[(12.8, 16.7, 1), (-18.9, 21.0, 3)], [(6.6, 10.9, 7), (-19.4, 14.4, 3)]]


def first_order_plant(elements, Ts=1.0):
    """x+ = A x + B u, y = C x of K e^(-d Ts s) / (tau s + 1) elements: ZOH lags behind d-sample shift registers."""
    ny, nu = len(elements), len(elements[0])
    n = sum(1 + d for row in elements for (_, _, d) in row)
    A, B, C = np.zeros((n, n)), np.zeros((n, nu)), np.zeros((ny, n))
    k = 0
    for i, row in enumerate(elements):
        for l, (K, tau, d) in enumerate(row):
            a = np.exp(-Ts / tau)
            b = K * (1.0 - a)
            x = k + d                       # the lag's state; registers k .. k+d-1 hold u(t-1) .. u(t-d)
            if d:
                B[k, l] = 1.0
                for q in range(1, d):
                    A[k + q, k + q - 1] = 1.0
                A[x, x - 1] = b
            else:
                B[x, l] = b
            A[x, x] = a
            C[i, x] = 1.0
            k += 1 + d
    return ss(A, B, C, Ts=Ts)


def element_step(K, tau, d, n, Ts=1.0):
    """The sampled unit-step response y(0) ... y(n-1) of K e^(-d Ts s) / (tau s + 1) under a ZOH (closed form)."""
    t = np.arange(n) - d                                  # samples since the step reached the lag
    return np.where(t >= 1, K * (1.0 - np.exp(-np.maximum(t, 0) * Ts / tau)), 0.0)


def plant_step_responses(sysd, n):
    """s[i][l][k]: output i, k samples after a unit step of input l at t = 0 (simulated)."""
    out = np.zeros((sysd.ny, sysd.nu, n + 1))
    for l in range(sysd.nu):
        x = np.zeros(sysd.nx)
        for k in range(n + 1):
            out[:, l, k] = sysd.C @ x
            x = sysd.A @ x + sysd.B[:, l]
    return out


def free_response(sysd, x, u_prev, N2):
    """y(t+1) ... y(t+N2) of the plant from state x with the input held at u_prev (simulated)."""
    ys = []
    for _ in range(N2):
        x = sysd.A @ x + sysd.B @ u_prev
        ys.append(sysd.C @ x)
    return np.array(ys)


def lstsq_moves(sysd, N1, N2, Nu, lam, delta, x, u_prev, R):
    """The GPC's optimal moves from its cost built directly from the plant's step and free responses:
    min Σ_j ‖ŷ(t+j) - r(t+j)‖²_δ + Σ_k ‖Δu(t+k)‖²_λ by least squares (Camacho and Bordons, eq 6.8)."""
    ny, nu = sysd.ny, sysd.nu
    s = plant_step_responses(sysd, N2)
    G = np.zeros(((N2 - N1 + 1) * ny, Nu * nu))
    for r_, j in enumerate(range(N1, N2 + 1)):
        for c in range(Nu):
            if j - c >= 1:
                G[r_ * ny:(r_ + 1) * ny, c * nu:(c + 1) * nu] = s[:, :, j - c]
    f = free_response(sysd, x, u_prev, N2)[N1 - 1:].reshape(-1)
    w = np.sqrt(np.tile(np.broadcast_to(delta, (ny,)), N2 - N1 + 1))
    lw = np.sqrt(np.tile(np.broadcast_to(lam, (nu,)), Nu))
    M = np.vstack([w[:, None] * G, np.diag(lw)])
    rhs = np.concatenate([w * (R.reshape(-1) - f), np.zeros(Nu * nu)])
    return np.linalg.lstsq(M, rhs, rcond=None)[0], G


def closed_loop(sysd, ctrl, steps, r, input_disturbance=None, output_disturbance=None):
    """Run ctrl on sysd: returns (y, u) arrays; r(t) a function giving the (horizon + 1) x ny window."""
    x = np.zeros(sysd.nx)
    Y, U = [], []
    for t in range(steps):
        y = sysd.C @ x + (output_disturbance(t) if output_disturbance else 0.0)
        u = ctrl.step(y, r(t))
        x = sysd.A @ x + sysd.B @ (u + (input_disturbance(t) if input_disturbance else 0.0))
        Y.append(y)
        U.append(u)
    return np.array(Y), np.array(U)


def constant_window(ctrl, value):
    """A set point held over the controller's window."""
    return np.tile(np.asarray(value, dtype=float), (ctrl.horizon + 1, 1))


@pytest.fixture(scope="module")
def wood_berry():
    return first_order_plant(WOOD_BERRY)


# ---------------------------------------------------------------- the plant and its CARIMA model

def test_the_test_plant_is_wood_berry(wood_berry):
    """The shift-register realisation has the transfer functions' sampled step responses (to 1e-12)."""
    s = plant_step_responses(wood_berry, 60)
    for i in range(2):
        for l in range(2):
            np.testing.assert_allclose(s[i, l], element_step(*WOOD_BERRY[i][l], 61), rtol=0, atol=1e-12)


def test_the_matrix_polynomial_model_is_the_rows_least_common_denominator(wood_berry):
    """A_i is the product of row i's two lags (degree 2, not the 18 states), each B_il carries its dead time
    as leading zeros, and z^-1 B_il / A_i has the plant's step response (to 1e-12)."""
    A, B = matrix_polynomials(wood_berry)
    for i in range(2):
        poles = [np.exp(-1.0 / tau) for (_, tau, _) in WOOD_BERRY[i]]
        np.testing.assert_allclose(A[i], np.poly(poles), atol=1e-12)
        for l in range(2):
            K, tau, d = WOOD_BERRY[i][l]
            assert not np.any(B[i][l][:d]) and B[i][l][d] != 0.0   # y_i answers d + 1 samples after u_l
            # simulate A_i y = z^-1 B_il u for a unit step
            n = 60
            y = np.zeros(n)
            for t in range(n):
                acc = -sum(A[i][k] * y[t - k] for k in range(1, A[i].size) if t - k >= 0)
                acc += sum(B[i][l][k] for k in range(B[i][l].size) if t - 1 - k >= 0)
                y[t] = acc
            np.testing.assert_allclose(y, element_step(K, tau, d, n), rtol=0, atol=1e-11)


# ---------------------------------------------------------------- the law against an independent computation

def test_G_is_the_plants_step_response_and_the_law_its_least_squares_solution(wood_berry):
    """G equals the block Toeplitz matrix of the plant's simulated step response (1e-12 relative), and every move of
    a closed loop with a varying set-point preview equals the first nu entries of the least-squares solution
    of the cost built from the step response and the simulated free response (1e-9)."""
    N1, N2, Nu, lam, delta = 1, 30, 5, [0.3, 0.9], [1.0, 2.5]
    g = ClarkeGPC.from_lti(wood_berry, N1, N2, Nu, lam, delta=delta)
    rng = np.random.default_rng(1)
    x = np.zeros(wood_berry.nx)
    u_prev = np.zeros(2)
    worst = 0.0
    for t in range(80):
        R = rng.uniform(-1.0, 1.0, (g.horizon + 1, 2))
        u = g.step(wood_berry.C @ x, R)
        dU, G = lstsq_moves(wood_berry, N1, N2, Nu, lam, delta, x, u_prev, R[N1:N2 + 1])
        if t == 0:
            np.testing.assert_allclose(g.G, G, rtol=0, atol=1e-12 * np.abs(G).max())
        worst = max(worst, np.max(np.abs((u - u_prev) - dU[:2])))
        x = wood_berry.A @ x + wood_berry.B @ u
        u_prev = u
    assert worst < 1e-9, worst


def test_tracks_both_set_points_offset_free_under_constant_disturbances(wood_berry):
    """Set points xD = 1, xB = -0.5; an input disturbance of 0.1 on the steam flow at t = 300 and an output
    disturbance of 0.2 on xD at t = 600: both outputs return to their set points (1e-6); the nominal closed
    loop is stable."""
    g = ClarkeGPC.from_lti(wood_berry, 1, 30, 5, [0.5, 0.5])
    assert np.max(np.abs(g.closed_loop_poles())) < 1.0
    r = constant_window(g, [1.0, -0.5])
    y, u = closed_loop(wood_berry, g, 900, lambda t: r,
                       input_disturbance=lambda t: np.array([0.0, 0.1]) * (t >= 300),
                       output_disturbance=lambda t: np.array([0.2, 0.0]) * (t >= 600))
    for k in (299, 599, 899):
        np.testing.assert_allclose(y[k], [1.0, -0.5], atol=1e-6)
    assert np.max(np.abs(y[300:600] - [1.0, -0.5])) > 1e-2     # the disturbance did act
    assert not np.allclose(u[599], u[299])                      # and the inputs moved to reject it


def test_closed_loop_poles_of_the_matrix_form_are_the_siso_ones():
    """A SISO plant written as a 1 x 1 matrix-polynomial model gives the same law (1e-12) and the
    companion matrix of the polynomial closed loop has the SISO closed-loop poles (plus zeros)."""
    A, B = [1.0, -1.5, 0.7], [1.0, 0.5]
    siso = ClarkeGPC(A, B, 1, 10, 3, 0.1)
    mimo = ClarkeGPC([A], [[B]], 1, 10, 3, 0.1)
    assert siso.siso and not mimo.siso
    np.testing.assert_allclose(mimo.gain_K[0], siso.k, rtol=0, atol=1e-12)
    ps = np.sort_complex(siso.closed_loop_poles())
    pm = mimo.closed_loop_poles()
    pm = np.sort_complex(pm[np.abs(pm) > 1e-6])
    np.testing.assert_allclose(pm, ps, atol=1e-9)
    u_s = [siso.step(np.sin(0.3 * t), 1.0)[0] for t in range(50)]
    u_m = [mimo.step([np.sin(0.3 * t)], 1.0)[0] for t in range(50)]
    np.testing.assert_allclose(u_m, u_s, rtol=0, atol=1e-12)


# ---------------------------------------------------------------- shapes and refusals

def test_more_inputs_than_outputs_is_handled_more_outputs_than_inputs_refused():
    """nu > ny (one output, two inputs) tracks offset-free; ny > nu is refused in one line."""
    wide = first_order_plant([[(2.0, 5.0, 0), (-1.0, 3.0, 1)]])
    g = ClarkeGPC.from_lti(wide, 1, 20, 4, 0.5)
    r = constant_window(g, [0.7])
    y, _ = closed_loop(wide, g, 300, lambda t: r, input_disturbance=lambda t: np.array([0.1, 0.0]) * (t >= 100))
    assert abs(y[-1, 0] - 0.7) < 1e-6
    tall = first_order_plant([[(2.0, 5.0, 0)], [(1.0, 3.0, 1)]])
    with pytest.raises(GPCDesignError) as info:
        ClarkeGPC.from_lti(tall, 1, 20, 4, 0.5)
    msg = str(info.value)
    assert "\n" not in msg and "at least as many inputs as outputs" in msg and "2 outputs and 1 inputs" in msg


@pytest.mark.parametrize("kwargs,exc,msg", [
    (dict(lam=[0.5, 0.5, 0.5]), GPCDesignError, r"lam must be one number or 2 \(one per input\), got 3"),
    (dict(lam=[0.5, -1.0]), GPCDesignError, r"lam must be finite numbers >= 0 \(one per input\)"),
    (dict(delta=[1.0]*3), GPCDesignError, r"delta must be one number or 2 \(one per output\), got 3"),
    (dict(delta=float("nan")), GPCDesignError, r"delta must be finite numbers >= 0"),
    (dict(integrate=False), GPCDesignError, r"integrate=False \(Yanou et al.'s deviation system\) is SISO"),
    (dict(C_poly=[1.0, -0.5]), GPCDesignError, r"the MIMO Clarke GPC supports C\(z\^-1\) = 1 only"),
])
def test_bad_mimo_settings_are_refused_in_one_line(wood_berry, kwargs, exc, msg):
    args = dict(N1=1, N2=20, Nu=3, lam=0.5)
    args.update(kwargs)
    with pytest.raises(exc, match=msg) as info:
        ClarkeGPC.from_lti(wood_berry, **args)
    assert "\n" not in str(info.value)


def test_bad_matrix_polynomials_are_refused_in_one_line():
    A = [[1.0, -0.9], [1.0, -0.8]]
    with pytest.raises(DimensionError, match=r"B_poly must be 2 rows"):
        ClarkeGPC(A, [[[0.5], [0.1]]], 1, 5, 2, 1.0)
    with pytest.raises(DimensionError, match=r"B_poly\[1\] must be a row of 2 polynomials"):
        ClarkeGPC(A, [[[0.5], [0.1]], [[0.3]]], 1, 5, 2, 1.0)
    with pytest.raises(MpcgenError, match=r"A_poly\[1\] must be monic"):
        ClarkeGPC([[1.0, -0.9], [2.0, -0.8]], [[[0.5], [0.1]], [[0.3], [0.2]]], 1, 5, 2, 1.0)
    with pytest.raises(MpcgenError, match=r"B_poly\[0\] is zero: no input reaches output 0"):
        ClarkeGPC(A, [[[0.0], [0.0]], [[0.3], [0.2]]], 1, 5, 2, 1.0)
    with pytest.raises(DimensionError, match=r"B_poly must be a 1-D coefficient array as A_poly is one polynomial"):
        ClarkeGPC([1.0, -0.9], [[0.5], [0.1]], 1, 5, 2, 1.0)
    g = ClarkeGPC(A, [[[0.5], [0.1]], [[0.3], [0.2]]], 1, 5, 2, 1.0)
    with pytest.raises(GPCDesignError, match=r"closed_loop\(\) is a SISO transfer-function view"):
        g.closed_loop()


def test_the_strongly_stable_gpc_refuses_mimo_in_one_line(wood_berry):
    """Yanou et al.'s design (coprime factors, Youla parameter, s(alpha)) is SISO: a MIMO plant is refused."""
    for make in (lambda: StronglyStableGPC.from_lti(wood_berry, 1, 1, 1, 10.0, 1.0),
                 lambda: StronglyStableGPC([[1.0, -0.9], [1.0, -0.8]], [[[0.5], [0.1]], [[0.3], [0.2]]],
                                           1, 1, 1, 10.0, 1.0)):
        with pytest.raises(GPCDesignError) as info:
            make()
        msg = str(info.value)
        assert "\n" not in msg and "the strong-stability design of Yanou et al. is SISO" in msg
        assert "2 outputs and 2 inputs" in msg


# ---------------------------------------------------------------- bounds

def test_the_constrained_mimo_gpc_keeps_its_bounds_and_equals_the_law_when_they_are_inactive(wood_berry):
    """Far bounds: the QP's inputs equal the closed-form law (1e-9); tight per-input bounds and a rate bound
    hold in every sample, and the loop still reaches set points its steady state allows."""
    g = ClarkeGPC.from_lti(wood_berry, 1, 30, 5, [0.5, 0.8], delta=[1.0, 2.0])
    far = ConstrainedClarkeGPC(g, Constraints(u_min=-50.0, u_max=50.0, du_min=-20.0, du_max=20.0))
    r = constant_window(g, [1.0, 0.5])
    _, u_law = closed_loop(wood_berry, g, 200, lambda t: r)
    _, u_qp = closed_loop(wood_berry, far, 200, lambda t: r)
    np.testing.assert_allclose(u_qp, u_law, rtol=0, atol=1e-9)
    tight = ConstrainedClarkeGPC(g, Constraints(u_min=[-0.2, -0.3], u_max=[0.3, 0.2], du_min=-0.05, du_max=0.05))
    y, u = closed_loop(wood_berry, tight, 400, lambda t: r)
    assert np.all(u >= np.array([-0.2, -0.3]) - 1e-12) and np.all(u <= np.array([0.3, 0.2]) + 1e-12)
    du = np.diff(np.vstack([np.zeros(2), u]), axis=0)
    assert np.max(np.abs(du)) <= 0.05 + 1e-12
    assert np.sum(np.isclose(np.abs(du), 0.05)) >= 4            # the rate bound was active
    np.testing.assert_allclose(y[-1], [1.0, 0.5], atol=1e-6)


# ---------------------------------------------------------------- the generated C

@pytest.fixture(scope="module")
def c_folders(wood_berry, tmp_path_factory):
    """The unconstrained and the constrained Wood-Berry GPC generated in double and float."""
    require_tool("cc")
    from mpcgen.codegen import generate

    # lambda ~ 20-40 keeps cond(H) near 2e3, so that float resolves the QP (10 eps cond(H) < 1e-2)
    g = ClarkeGPC.from_lti(wood_berry, 1, 30, 5, [20.0, 40.0], delta=[1.0, 2.0])
    ctrls = {"law": g, "qp": ConstrainedClarkeGPC(g, Constraints(u_min=[-0.2, -0.3], u_max=[0.3, 0.2],
                                                                 du_min=-0.05, du_max=0.05))}
    out = {}
    for kind, ctrl in ctrls.items():
        for precision in ("double", "float"):
            folder = tmp_path_factory.mktemp(f"wb_{kind}_{precision}")
            generate(ctrl, folder, precision=precision, name="wood_berry")
            out[kind, precision] = ctrl, folder
    return out


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("kind", ["law", "qp"])
def test_c_equals_python_in_closed_loop_on_wood_berry(c_folders, wood_berry, kind, precision):
    """verify's closed-loop comparison on the column (random set points and loads, the tolerance rule) passes,
    and a set-point step with a load: the C loop equals the Python loop within the same tolerance (double 1e-12,
    float max(1e-4, 10 eps cond(H)) relative) and reaches the set points."""
    from mpcgen.compiled import CController
    from mpcgen.reference import compare

    ctrl, folder = c_folders[kind, precision]
    c = CController(folder)
    assert (c.nu, c.ny, c.nmeas) == (2, 2, 2)
    cmp = compare(c, ctrl, samples=400, seed=0, sysd=wood_berry)
    assert cmp.ok and cmp.status_mismatches == 0, cmp
    ref = ctrl.reference_copy()
    c.reset()
    r = np.tile([1.0, 0.5], (ctrl.horizon + 1, 1))
    x_py, x_c = np.zeros(wood_berry.nx), np.zeros(wood_berry.nx)
    worst = 0.0
    for t in range(300):
        d = np.array([0.0, 0.05]) * (t >= 150)
        u_py = ref.step(wood_berry.C @ x_py, r)
        u_c = c.step(wood_berry.C @ x_c, r.reshape(-1))
        assert c.status == 0
        worst = max(worst, np.max(np.abs(u_c - u_py)) / max(1.0, np.max(np.abs(u_py))))
        x_py = wood_berry.A @ x_py + wood_berry.B @ (u_py + d)
        x_c = wood_berry.A @ x_c + wood_berry.B @ (u_c + d)
    assert worst < cmp.tolerance and cmp.tolerance < (1e-11 if precision == "double" else 1e-2), (worst, cmp)
    np.testing.assert_allclose(wood_berry.C @ x_c, [1.0, 0.5], atol=1e-3 if precision == "float" else 1e-6)


# ---------------------------------------------------------------- random 2 x 2 plants

element = st.tuples(st.sampled_from([-1.0, 1.0]), st.floats(0.3, 3.0), st.floats(1.5, 20.0), st.integers(0, 3))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(elems=st.lists(element, min_size=4, max_size=4), lam=st.floats(0.05, 5.0), Nu=st.integers(1, 4))
def test_random_stable_first_order_2x2_plants(elems, lam, Nu):
    """Random 2 x 2 plants of stable first-order elements with dead times 0-3: G is the plant's step response,
    the first moves are the least-squares solution of the cost (1e-8 relative), and a stable design tracks
    both set points offset-free under an input load."""
    rows = [[(s * K, tau, d) for (s, K, tau, d) in elems[2 * i:2 * i + 2]] for i in range(2)]
    gain = np.array([[K for (K, _, _) in row] for row in rows])
    if abs(np.linalg.det(gain)) < 0.1 * np.abs(gain).max() ** 2:
        return                                   # nearly singular steady-state gain: no offset-free target
    sysd = first_order_plant(rows)
    g = ClarkeGPC.from_lti(sysd, 1, 15, Nu, lam)
    x, u_prev = np.zeros(sysd.nx), np.zeros(2)
    rng = np.random.default_rng(0)
    for t in range(5):
        R = rng.uniform(-1.0, 1.0, (g.horizon + 1, 2))
        u = g.step(sysd.C @ x, R)
        dU, G = lstsq_moves(sysd, 1, 15, Nu, lam, 1.0, x, u_prev, R[1:16])
        if t == 0:
            np.testing.assert_allclose(g.G, G, rtol=0, atol=1e-12 * max(1.0, np.abs(G).max()))
        np.testing.assert_allclose(u - u_prev, dU[:2], rtol=0, atol=1e-8 * max(1.0, np.abs(dU).max()))
        x = sysd.A @ x + sysd.B @ u
        u_prev = u
    if np.max(np.abs(g.closed_loop_poles())) < 0.99:
        g.reset()
        r = constant_window(g, [0.5, -0.3])
        y, _ = closed_loop(sysd, g, 1500, lambda t: r, input_disturbance=lambda t: np.array([0.05, -0.05]) * (t >= 500))
        np.testing.assert_allclose(y[-1], [0.5, -0.3], atol=1e-5)


# ---------------------------------------------------------------- the problem-file route

def wood_berry_model_text():
    """A discrete model file of the test plant (ModelBuilder): each lag behind its dead time's shift register."""
    lines = ['"""The Wood-Berry column as a discrete model with dead-time shift registers (tests only)."""',
             "from mpcgen import ModelBuilder", "", "", "def make_model():",
             '    m = ModelBuilder("wood_berry_test", time="discrete", Ts=1.0)',
             '    u = [m.input("reflux", doc="reflux flow"), m.input("steam", doc="steam flow")]']
    dyn, states, outs = [], [], {0: [], 1: []}
    for i, row in enumerate(WOOD_BERRY):
        for l, (K, tau, d) in enumerate(row):
            a = float(np.exp(-1.0 / tau))
            regs = [f"r{i}{l}_{q}" for q in range(d)]
            x = f"x{i}{l}"
            for name in regs + [x]:
                lines.append(f'    {name} = m.state("{name}", doc="element {i}{l}")')
                states.append(name)
            src = [f"u[{l}]"] + regs                            # what each register takes in
            for q, name in enumerate(regs):
                dyn.append(f"{name}={src[q]}")
            drive = regs[-1] if regs else f"u[{l}]"
            dyn.append(f"{x}={a!r} * {x} + {K * (1.0 - a)!r} * {drive}")
            outs[i].append(x)
    lines.append(f"    m.dynamics({', '.join(dyn)})")
    lines.append(f'    m.output("xD", {" + ".join(outs[0])})')
    lines.append(f'    m.output("xB", {" + ".join(outs[1])})')
    guess = ", ".join(f'"{s}": 0.0' for s in states)
    lines.append(f'    m.operating_point(fixed={{"reflux": 0.0, "steam": 0.0}}, solve={{{guess}}})')
    lines.append("    return m.build()")
    return "\n".join(lines) + "\n"


PROBLEM = '''name = "wb_clarke"
[model]
path = "wood_berry_test.py"
[controller]
type = "{type}"
N1 = 1
N2 = 30
Nu = 5
lam = {lam}
{extra}
'''


def _problem(tmp_path, type="clarke", lam="[20.0, 40.0]", extra="delta = [1.0, 2.0]"):
    (tmp_path / "wood_berry_test.py").write_text(wood_berry_model_text())
    path = tmp_path / "wb_clarke.toml"
    path.write_text(PROBLEM.format(type=type, lam=lam, extra=extra))
    return path


def test_a_problem_file_gives_the_mimo_gpc_with_its_weights(tmp_path, wood_berry):
    """lam per input and delta per output from [controller]; the model file's plant has the test plant's
    polynomials, so the law equals the one built from the plant (1e-10); bad counts are one-line errors
    naming the file and the key."""
    from mpcgen.app.problem import build, load_problem

    built = build(load_problem(_problem(tmp_path)))
    g = built.controller
    assert isinstance(g, ClarkeGPC) and (g.ny, g.nu) == (2, 2)
    assert g.lams.tolist() == [20.0, 40.0] and g.deltas.tolist() == [1.0, 2.0]
    direct = ClarkeGPC.from_lti(wood_berry, 1, 30, 5, [20.0, 40.0], delta=[1.0, 2.0])
    np.testing.assert_allclose(g.gain_K, direct.gain_K, rtol=0, atol=1e-10 * np.abs(direct.gain_K).max())
    for lam, extra, what in (("[1.0, 2.0, 3.0]", "", "lam must be one number or 2"),
                             ("1.0", "delta = [1.0, 2.0, 3.0]", "delta must be one number or 2")):
        with pytest.raises(MpcgenError) as info:
            build(load_problem(_problem(tmp_path, lam=lam, extra=extra)))
        msg = str(info.value)
        assert "\n" not in msg and str(tmp_path / "wb_clarke.toml") in msg and what in msg, msg
    for kind in ("strong", "stc"):
        with pytest.raises(MpcgenError) as info:
            build(load_problem(_problem(tmp_path, type=kind, lam="10.0", extra="")))
        msg = str(info.value)
        assert "\n" not in msg and "the strong-stability design of Yanou et al. is SISO" in msg, msg


def _verify(tmp_path, extra):
    import json

    from clirun import run_mpcgen

    require_tool("cc")
    path = _problem(tmp_path, extra=extra)
    out = tmp_path / "gen"
    r = run_mpcgen("-q", "generate", path, "-o", out)
    assert r.returncode == 0, r.stdout + r.stderr
    r = run_mpcgen("verify", out, "--problem", path, "--samples", "300", "--json")
    return r.returncode, json.loads(r.stdout)


BOUNDS = ("delta = [1.0, 2.0]\n[constraints]\nu_min = [-0.2, -0.3]\nu_max = [0.3, 0.2]\ndu_max = 0.05\n"
          "du_min = -0.05")


def test_generate_and_verify_a_mimo_clarke_problem(tmp_path):
    """mpcgen generate then verify on the Wood-Berry problem: every check passes (closed loop to 1e-12, the
    overflow fault path); with bounds the closed loop, the iteration cap and the flipped bounds pass."""
    code, out = _verify(tmp_path, "delta = [1.0, 2.0]")
    assert code == 0 and out["ok"] and out["failed_checks"] == [], out
    assert out["max_rel_error"] < 1e-12
    code, out = _verify(tmp_path, BOUNDS)
    assert out["ok"] and out["max_rel_error"] < out["tolerance"], out
    paths = {p["name"]: p["ok"] for p in out["fault_paths"]}
    assert paths["iteration_cap"] and paths["flipped_bounds"], out


def test_the_glitch_fault_path_of_the_bounded_mimo_clarke_gpc(tmp_path):
    """The glitch fault path of the bounded Wood-Berry GPC (the sensor-glitch rule of issue 22): C and Python
    reject the glitch alike and continue from their last good state."""
    code, out = _verify(tmp_path, BOUNDS)
    assert code == 0 and out["failed_checks"] == [], out
