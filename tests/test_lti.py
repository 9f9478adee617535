"""Tests of mpcgen.plant.lti: textbook examples, discretisation cross-checks, properties.

Numbers quoted from papers name their source:

* Kosaka 2015 (Kosaka 2015, /work/shared/seeds/002_*.txt): examples 1.1, 1.3,
  1.4, 1.5 and equations 1.12 (G = C(sI - A)^-1 B + D), 1.16 (similarity
  transform, misprinted there as C A T^-1), 1.20-1.21 and 1.31-1.32
  (controllable canonical form); the discretisation methods of its chapter 2
  (Euler section 2.1, Tustin section 2.3, prewarping section 2.9).
* Kobayashi et al. 1999 (/work/shared/seeds/000_*.txt): the two-tank plant of eqs 42-43,
  sampled at 2 s.

Discretisations are checked against python-control (``control.c2d`` /
``control.sample_system``), against ``scipy.signal.cont2discrete``, and against
the s <-> z substitution that defines each method, by comparing frequency
responses (realisations may differ) and, for ZOH, the matrices themselves.
"""

import math
import re

import control
import numpy as np
import pytest

from clirun import run_mpcgen
import scipy.linalg as sla
import scipy.signal as ssig
from hypothesis import given, settings
from hypothesis import strategies as st

import mpcgen
from mpcgen.errors import DimensionError, LTIError
from mpcgen.plant.lti import ContinuousLTI, DiscreteLTI, controllable_canonical, discretize, similarity_transform, ss, ss_to_tf, tf_to_ss


# ---------------------------------------------------------------- helpers

def fresp(A, B, C, D, s):
    """C (sI - A)^-1 B + D at the complex point s (Kosaka 2015 eq 1.12)."""
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


def sys_fresp(sys, s, disturbance=False):
    """Frequency response of u -> y (or w -> y) of an mpcgen system."""
    if disturbance:
        return fresp(sys.A, sys.E, sys.C, sys.Dw, s)
    return fresp(sys.A, sys.B, sys.C, sys.D, s)


def tf_eval(num, den, s):
    return np.polyval(num, s) / np.polyval(den, s)


def unit_circle(Ts, count=7):
    """Points z = exp(j w Ts) for w spread over (0, pi/Ts), plus z = 1 (DC)."""
    w = np.linspace(0.05, 0.95, count) * math.pi / Ts
    return [1.0 + 0j] + list(np.exp(1j * w * Ts))


def assert_close_complex(a, b, rtol=1e-9, atol=1e-12):
    a, b = np.asarray(a), np.asarray(b)
    err = np.abs(a - b).max()
    assert err <= atol + rtol * max(1.0, np.abs(b).max()), f"max |difference| = {err:.3e}"


# s as a function of z for each method (Kosaka 2015 chapter 2)
def s_of_z(method, z, Ts, w0=None):
    if method == "euler":
        return (z - 1) / Ts
    if method == "backward":
        return (z - 1) / (z * Ts)
    if method == "tustin":
        return 2.0 / Ts * (z - 1) / (z + 1)
    if method == "prewarp":
        return w0 / math.tan(w0 * Ts / 2.0) * (z - 1) / (z + 1)
    raise AssertionError(method)


# ---------------------------------------------------------------- fixtures

@pytest.fixture
def mimo_plant():
    """3 states (one complex pole pair), 2 inputs, 2 outputs, 1 disturbance, D and Dw nonzero."""
    A = np.array([[-0.5, 2.0, 0.0], [-2.0, -0.5, 0.3], [0.1, 0.0, -1.5]])
    B = np.array([[1.0, 0.0], [0.0, 0.5], [0.2, 1.0]])
    C = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -1.0]])
    D = np.array([[0.0, 0.1], [0.0, 0.0]])
    E = np.array([[0.3], [-0.4], [1.0]])
    Dw = np.array([[0.0], [0.2]])
    return ContinuousLTI(A, B, C, D, E, Dw)


def example_1_3():
    """Seed 002 example 1.3."""
    return ContinuousLTI([[0, 2], [1, -3]], [5, 0], [0, 1], 0)


# ---------------------------------------------------------------- textbook examples (Kosaka 2015)

def test_example_1_3_ss_to_tf():
    """Seed 002 example 1.3: G(s) = 5 / (s^2 + 3 s - 2)."""
    num, den = ss_to_tf([[0, 2], [1, -3]], [[5], [0]], [[0, 1]], [[0]])
    np.testing.assert_allclose(num, [5.0], atol=1e-12)
    np.testing.assert_allclose(den, [1.0, 3.0, -2.0], atol=1e-12)
    sys = example_1_3()
    num2, den2 = sys.tf()
    np.testing.assert_allclose(num2, [5.0], atol=1e-12)
    np.testing.assert_allclose(den2, [1.0, 3.0, -2.0], atol=1e-12)
    # and eq 1.12 directly at a few points
    for s in (1j, 0.5 + 2j, -1 + 0.3j, 3.0):
        assert_close_complex(fresp(sys.A, sys.B, sys.C, sys.D, s)[0, 0], 5 / (s**2 + 3 * s - 2))
    # s^2 + 3 s - 2 has the root (-3 + sqrt 17)/2 > 0: the example plant is unstable
    np.testing.assert_allclose(np.sort(sys.poles().real), [(-3 - 17**0.5) / 2, (-3 + 17**0.5) / 2])
    assert not sys.is_stable()


def test_example_1_4_1_strictly_proper():
    """Seed 002 example 1.4 (1), eqs 1.23-1.24: G = (4s^2+4s+8)/(2s^3+4s^2+6s+1)."""
    A, B, C, D = controllable_canonical([4, 4, 8], [2, 4, 6, 1])
    np.testing.assert_allclose(A, [[0, 1, 0], [0, 0, 1], [-0.5, -3, -2]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(B, [[0], [0], [1]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(C, [[4, 2, 2]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(D, [[0]], rtol=0, atol=1e-12)


def test_example_1_4_2_biproper():
    """Seed 002 example 1.4 (2), eqs 1.31-1.32: G = (2s^3+4s^2+4s+8)/(2s^3+4s^2+6s+1)."""
    A, B, C, D = controllable_canonical([2, 4, 4, 8], [2, 4, 6, 1])
    np.testing.assert_allclose(A, [[0, 1, 0], [0, 0, 1], [-0.5, -3, -2]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(B, [[0], [0], [1]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(C, [[3.5, -1, 0]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(D, [[1]], rtol=0, atol=1e-12)
    # the realisation reproduces G
    for s in (0.3j, 1 + 1j, -0.2 + 4j):
        assert_close_complex(fresp(A, B, C, D, s)[0, 0],
                             tf_eval([2, 4, 4, 8], [2, 4, 6, 1], s))


def test_example_1_1_spring_damper():
    """Seed 002 example 1.1, eqs 1.7-1.8: (A, B, C, D) = (-k/c, 1/c, 1, 0), G = 1/(c s + k)."""
    c, k = 2.0, 3.0
    sys = ContinuousLTI(-k / c, 1 / c, 1, 0)
    assert (sys.nx, sys.nu, sys.ny) == (1, 1, 1)
    np.testing.assert_allclose(sys.A, [[-1.5]])
    np.testing.assert_allclose(sys.B, [[0.5]])
    num, den = sys.tf()
    np.testing.assert_allclose(num, [1 / c], atol=1e-14)
    np.testing.assert_allclose(den, [1, k / c], atol=1e-14)
    # static deflection u = k y
    np.testing.assert_allclose(sys.dc_gain(), [[1 / k]])
    # tf_to_ss gives another realisation of the same G (eqs 1.28-1.30)
    other = tf_to_ss([1], [c, k])
    np.testing.assert_allclose(other.A, [[-k / c]])
    np.testing.assert_allclose(other.B, [[1.0]])
    np.testing.assert_allclose(other.C, [[1 / c]])
    for s in (1j, 2 + 1j):
        assert_close_complex(sys_fresp(other, s), sys_fresp(sys, s))


def test_example_1_5_spring_mass_damper():
    """Seed 002 example 1.5: m y'' + c y' + k y = u, G = (1/m)/(s^2 + (c/m) s + k/m), eqs 1.25-1.27."""
    m, c, k = 2.0, 0.6, 8.0
    A, B, C, D = controllable_canonical([1 / m], [1, c / m, k / m])
    np.testing.assert_allclose(A, [[0, 1], [-k / m, -c / m]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(B, [[0], [1]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(C, [[1 / m, 0]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(D, [[0]], rtol=0, atol=1e-12)
    # the same form from the unnormalised tf 1/(m s^2 + c s + k)
    sys = tf_to_ss([1], [m, c, k])
    np.testing.assert_allclose(sys.A, A, atol=1e-12)
    np.testing.assert_allclose(sys.C, C, atol=1e-12)
    np.testing.assert_allclose(sys.dc_gain(), [[1 / k]])
    assert sys.relative_degree() == 2


# ---------------------------------------------------------------- similarity transform (eqs 1.15-1.17)

T_EX = np.array([[1.0, 1.0], [0.0, 2.0]])


def test_similarity_transform_preserves_transfer_function(mimo_plant):
    T = np.array([[1.0, 0.5, 0.0], [-0.3, 2.0, 0.1], [0.2, 0.0, 0.7]])
    bar = similarity_transform(mimo_plant, T)
    Ti = np.linalg.inv(T)
    np.testing.assert_allclose(bar.A, T @ mimo_plant.A @ Ti)
    np.testing.assert_allclose(bar.B, T @ mimo_plant.B)
    np.testing.assert_allclose(bar.C, mimo_plant.C @ Ti)
    np.testing.assert_allclose(bar.E, T @ mimo_plant.E)
    assert not np.allclose(bar.A, mimo_plant.A)  # the realisation did change
    for s in (0.5j, 1 + 2j, -0.1 + 3j, 2.0):
        assert_close_complex(sys_fresp(bar, s), sys_fresp(mimo_plant, s))
        assert_close_complex(sys_fresp(bar, s, True), sys_fresp(mimo_plant, s, True))
    np.testing.assert_allclose(np.sort_complex(bar.poles()), np.sort_complex(mimo_plant.poles()))
    assert bar.state_names == ("x1_bar", "x2_bar", "x3_bar")


def test_similarity_transform_of_discrete_keeps_Ts():
    d = discretize(example_1_3(), 0.1)
    bar = similarity_transform(d, T_EX)
    assert isinstance(bar, DiscreteLTI)
    assert bar.Ts == 0.1 and bar.method == "zoh"
    for z in unit_circle(0.1, 3)[1:]:
        assert_close_complex(sys_fresp(bar, z), sys_fresp(d, z))


def test_eq_1_16_misprint_C_A_Tinv_changes_G():
    """Seed 002 eq 1.16 prints C̄ = C A T^-1; only C̄ = C T^-1 keeps example 1.3's G(s)."""
    sys = example_1_3()
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    Ti = np.linalg.inv(T_EX)
    Abar, Bbar = T_EX @ A @ Ti, T_EX @ B
    right = C @ Ti
    misprint = C @ A @ Ti
    np.testing.assert_allclose(similarity_transform(sys, T_EX).C, right)
    for s in (1j, 0.5 + 2j, 3.0):
        G = 5 / (s**2 + 3 * s - 2)  # example 1.3
        assert_close_complex(fresp(Abar, Bbar, right, D, s)[0, 0], G)
        wrong = fresp(Abar, Bbar, misprint, D, s)[0, 0]
        # C A (sI - A)^-1 B = s G(s) - C B, and C B = 0 here: the misprint gives s G(s)
        assert_close_complex(wrong, s * G - (C @ B)[0, 0])
        assert abs(wrong - G) > 0.1 * abs(G)


# ---------------------------------------------------------------- discretisation

TS = 0.2
W0 = 2.0  # prewarp frequency, rad/s, < pi/TS
CONTROL_METHOD = {"zoh": ("zoh", None), "tustin": ("tustin", None), "euler": ("euler", None),
                  "backward": ("backward_diff", None), "prewarp": ("tustin", W0)}
SCIPY_METHOD = {"zoh": "zoh", "tustin": "bilinear", "euler": "euler", "backward": "backward_diff",
                "prewarp": "bilinear"}


def _mpcgen_d(sys, method):
    return discretize(sys, TS, method, prewarp=W0 if method == "prewarp" else None)


def test_zoh_matrices_match_block_expm(mimo_plant):
    """ZOH: [[Ad, Bd, Ed], [0, I, 0], [0, 0, I]] = expm([[A, B, E], [0, 0, 0]] Ts)."""
    n, m, nw = mimo_plant.nx, mimo_plant.nu, mimo_plant.nw
    M = np.zeros((n + m + nw, n + m + nw))
    M[:n, :n], M[:n, n:n + m], M[:n, n + m:] = mimo_plant.A, mimo_plant.B, mimo_plant.E
    F = sla.expm(M * TS)
    d = discretize(mimo_plant, TS, "zoh")
    np.testing.assert_allclose(d.A, F[:n, :n], rtol=0, atol=1e-13)
    np.testing.assert_allclose(d.B, F[:n, n:n + m], rtol=0, atol=1e-13)
    np.testing.assert_allclose(d.E, F[:n, n + m:], rtol=0, atol=1e-13)
    np.testing.assert_allclose(d.C, mimo_plant.C)
    np.testing.assert_allclose(d.D, mimo_plant.D)
    np.testing.assert_allclose(d.Dw, mimo_plant.Dw)
    # without E in the block: the same Ad, Bd
    M2 = np.block([[mimo_plant.A, mimo_plant.B], [np.zeros((m, n + m))]])
    F2 = sla.expm(M2 * TS)
    np.testing.assert_allclose(d.A, F2[:n, :n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.B, F2[:n, n:], rtol=0, atol=1e-12)
    assert d.Ts == TS and d.method == "zoh"
    assert abs(d.E).max() > 0.01  # a nontrivial disturbance path


def test_zoh_disturbance_is_zoh_of_E_as_input(mimo_plant):
    """Ed must equal the Bd of the same plant with E as its input."""
    d = discretize(mimo_plant, TS, "zoh")
    as_input = discretize(ContinuousLTI(mimo_plant.A, mimo_plant.E, mimo_plant.C, mimo_plant.Dw), TS, "zoh")
    np.testing.assert_allclose(d.E, as_input.B, rtol=0, atol=1e-13)
    np.testing.assert_allclose(d.Dw, as_input.D, rtol=0, atol=1e-13)
    # and Ed = integral_0^Ts expm(A t) dt E, computed as A^-1 (Ad - I) E
    np.testing.assert_allclose(d.E, np.linalg.solve(mimo_plant.A, d.A - np.eye(3)) @ mimo_plant.E,
                               rtol=1e-10, atol=1e-13)


@pytest.mark.parametrize("method", ["zoh", "tustin", "euler", "backward", "prewarp"])
def test_discretize_matches_python_control_and_scipy(mimo_plant, method):
    d = _mpcgen_d(mimo_plant, method)
    P = mimo_plant
    cmethod, warp = CONTROL_METHOD[method]
    sysc = control.ss(P.A, np.hstack([P.B, P.E]), P.C, np.hstack([P.D, P.Dw]))
    cd = control.c2d(sysc, TS, cmethod, prewarp_frequency=warp)
    cs = control.sample_system(sysc, TS, cmethod, prewarp_frequency=warp)
    assert cd.dt == TS and cs.dt == TS
    dt = TS if warp is None else 2 * math.tan(W0 * TS / 2) / W0
    sd = ssig.cont2discrete((P.A, np.hstack([P.B, P.E]), P.C, np.hstack([P.D, P.Dw])), dt,
                            method=SCIPY_METHOD[method])
    for z in unit_circle(TS):
        mine = np.hstack([sys_fresp(d, z), sys_fresp(d, z, True)])
        for ref in (fresp(cd.A, cd.B, cd.C, cd.D, z), fresp(cs.A, cs.B, cs.C, cs.D, z),
                    fresp(*sd[:4], z)):
            assert_close_complex(mine, ref, rtol=1e-10)
    if method == "zoh":
        np.testing.assert_allclose(np.hstack([d.A, d.B, d.E]), np.hstack([cd.A, cd.B]), atol=1e-13)


@pytest.mark.parametrize("method", ["tustin", "euler", "backward", "prewarp"])
def test_discretize_is_the_s_to_z_substitution(mimo_plant, method):
    """Gd(z) = Gc(s(z)) with s = (z-1)/Ts, (z-1)/(z Ts), 2/Ts (z-1)/(z+1), w0/tan(w0 Ts/2) (z-1)/(z+1)."""
    d = _mpcgen_d(mimo_plant, method)
    for z in unit_circle(TS) + [0.3 + 0.4j, 2.0 - 1j]:
        s = s_of_z(method, z, TS, W0)
        assert_close_complex(sys_fresp(d, z), sys_fresp(mimo_plant, s), rtol=1e-10)
        assert_close_complex(sys_fresp(d, z, True), sys_fresp(mimo_plant, s, True), rtol=1e-10)


@pytest.mark.parametrize("method", ["zoh", "tustin", "euler", "backward", "prewarp"])
def test_every_method_keeps_the_dc_gain(mimo_plant, method):
    d = _mpcgen_d(mimo_plant, method)
    np.testing.assert_allclose(d.dc_gain(), mimo_plant.dc_gain(), rtol=1e-10, atol=1e-12)


def test_zoh_markov_parameters_are_sampled_step_differences():
    """ZOH: C Ad^(k-1) Bd = s(k Ts) - s((k-1) Ts), s the continuous step response (D = 0)."""
    P = ContinuousLTI([[0, 1], [-4, -0.4]], [0, 1], [1, 0])  # example 1.5 with m=1, c=0.4, k=4
    d = discretize(P, TS, "zoh")
    t = TS * np.arange(8)
    _, step = ssig.step((P.A, P.B, P.C, P.D), T=t)
    # exact step response: C A^-1 (expm(A t) - I) B
    exact = np.array([(P.C @ np.linalg.solve(P.A, sla.expm(P.A * tk) - np.eye(2)) @ P.B)[0, 0] for tk in t])
    np.testing.assert_allclose(step, exact, atol=1e-6)
    for k in range(1, 8):
        np.testing.assert_allclose(d.markov(k)[0, 0], exact[k] - exact[k - 1], rtol=1e-9, atol=1e-14)


def test_prewarped_tustin_is_exact_at_the_prewarp_frequency():
    """Seed 002 section 2.9: prewarping makes Gd(exp(j w0 Ts)) = Gc(j w0); plain Tustin does not."""
    m, c, k = 1.0, 0.4, 4.0  # example 1.5, resonance near 2 rad/s
    P = tf_to_ss([1 / m], [1, c / m, k / m])
    Ts, w0 = 0.5, 2.0
    z0 = np.exp(1j * w0 * Ts)
    Gc = sys_fresp(P, 1j * w0)[0, 0]
    warped = discretize(P, Ts, "prewarp", prewarp=w0)
    plain = discretize(P, Ts, "tustin")
    assert abs(sys_fresp(warped, z0)[0, 0] - Gc) < 1e-9
    assert abs(sys_fresp(plain, z0)[0, 0] - Gc) > 0.1 * abs(Gc)
    # plain Tustin maps w0 to the analogue frequency 2/Ts tan(w0 Ts/2)
    wa = 2 / Ts * math.tan(w0 * Ts / 2)
    assert abs(sys_fresp(plain, z0)[0, 0] - sys_fresp(P, 1j * wa)[0, 0]) < 1e-9
    # python-control agrees
    cw = control.sample_system(control.ss(P.A, P.B, P.C, P.D), Ts, "tustin", prewarp_frequency=w0)
    assert abs(fresp(cw.A, cw.B, cw.C, cw.D, z0)[0, 0] - Gc) < 1e-9
    # a prewarp frequency through the method-level keyword of ContinuousLTI
    again = P.discretize(Ts, "prewarp", prewarp=w0)
    np.testing.assert_allclose(again.A, warped.A)


# ---------------------------------------------------------------- hypothesis properties

@st.composite
def stable_plants(draw, siso=False):
    """A = T L T^-1, L real block diagonal with eigenvalues in Re in [-5, -0.1], |Im| <= 5; cond(T) <= 4."""
    n = draw(st.integers(1, 4))
    m = 1 if siso else draw(st.integers(1, 3))
    p = 1 if siso else draw(st.integers(1, 3))
    nw = 0 if siso else draw(st.integers(0, 2))
    blocks, k, max_imag = [], 0, 0.0
    while k < n:
        re = draw(st.floats(-5.0, -0.1))
        if n - k >= 2 and draw(st.booleans()):
            im = draw(st.floats(0.1, 5.0))
            blocks.append(np.array([[re, im], [-im, re]]))
            max_imag = max(max_imag, im)
            k += 2
        else:
            blocks.append(np.array([[re]]))
            k += 1
    L = sla.block_diag(*blocks)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = Q @ np.diag(rng.uniform(0.5, 2.0, n))
    A = T @ L @ np.linalg.inv(T)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    D = rng.standard_normal((p, m)) * draw(st.sampled_from([0.0, 1.0]))
    E = rng.standard_normal((n, nw))
    return ContinuousLTI(A, B, C, D, E), max_imag


@pytest.mark.filterwarnings("ignore:logm result may be inaccurate")  # its error estimate; checked below
@settings(max_examples=50, deadline=None)
@given(stable_plants(), st.floats(0.01, 1.0))
def test_property_zoh_logm_round_trip(plant, Ts):
    P, max_imag = plant
    if max_imag > 0:
        Ts = min(Ts, 0.9 * math.pi / max_imag)  # |Im eig| Ts < pi: logm is the principal branch
    d = discretize(P, Ts, "zoh")
    L = sla.logm(d.A)
    assert np.abs(np.imag(L)).max() < 1e-8
    np.testing.assert_allclose(np.real(L) / Ts, P.A, rtol=0, atol=1e-7 * max(1.0, np.abs(P.A).max()))
    # the disturbance input is sampled like an input
    if P.nw:
        as_input = discretize(ContinuousLTI(P.A, P.E, P.C), Ts, "zoh")
        np.testing.assert_allclose(d.E, as_input.B, rtol=0, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(stable_plants(), st.floats(0.01, 1.0))
def test_property_tustin_round_trip(plant, Ts):
    P, _ = plant
    d = discretize(P, Ts, "tustin")
    I = np.eye(P.nx)
    A_back = 2 / Ts * (d.A - I) @ np.linalg.inv(d.A + I)
    np.testing.assert_allclose(A_back, P.A, rtol=0, atol=1e-9 * max(1.0, np.abs(P.A).max()))
    assert d.is_stable()  # Tustin maps the open left half plane into the unit disc
    for z in unit_circle(Ts, 4):
        s = 2 / Ts * (z - 1) / (z + 1)
        assert_close_complex(sys_fresp(d, z), sys_fresp(P, s), rtol=1e-8)
        if P.nw:
            assert_close_complex(sys_fresp(d, z, True), sys_fresp(P, s, True), rtol=1e-8)


@settings(max_examples=50, deadline=None)
@given(stable_plants(siso=True), st.integers(0, 2**32 - 1))
def test_property_ss_tf_ss_round_trip(plant, seed):
    P, _ = plant
    num, den = ss_to_tf(P.A, P.B, P.C, P.D)
    assert len(den) == P.nx + 1 and den[0] == 1.0
    Q = tf_to_ss(num, den)
    assert Q.nx == P.nx
    rng = np.random.default_rng(seed)
    # points in the right half plane, away from the (stable) poles
    for s in rng.uniform(0.1, 3.0, 4) + 1j * rng.uniform(-3.0, 3.0, 4):
        ref = sys_fresp(P, s)[0, 0]
        assert_close_complex(tf_eval(num, den, s), ref, rtol=1e-8)
        assert_close_complex(sys_fresp(Q, s)[0, 0], ref, rtol=1e-8)


# ---------------------------------------------------------------- relative degree and delay

def test_delay_two_when_CB_is_zero():
    d = DiscreteLTI([[0.5, 1.0], [0.0, 0.5]], [0, 1], [1, 0], Ts=1.0)
    assert d.markov(1)[0, 0] == 0.0
    assert d.markov(2)[0, 0] == 1.0
    assert d.delay() == 2
    assert d.relative_degree() == 2


def test_delay_ignores_D_and_restores_it():
    D = np.array([[0.7]])
    d = DiscreteLTI([[0.5, 1.0], [0.0, 0.5]], [0, 1], [1, 0], D, Ts=1.0)
    assert d.relative_degree() == 0
    assert d.delay() == 2
    np.testing.assert_array_equal(d.D, D)


def test_kobayashi1999_tank_eq42_zoh_delay_one():
    """Kobayashi et al. 1999 eqs 42-43, sampled at 2 s: the continuous plant has relative degree 2, the ZOH plant delay 1."""
    A = [[-0.0156, 0.0128], [0.0, -0.0213]]
    P = ContinuousLTI(A, [0, 0.0531], [1, 0])
    assert P.relative_degree() == 2
    np.testing.assert_allclose(P.markov(2)[0, 0], 0.0128 * 0.0531, rtol=1e-12)
    d = discretize(P, 2, "zoh")
    assert d.Ts == 2.0
    assert d.delay() == 1
    # C Bd = C integral_0^2 expm(A t) dt B, about 0.0128 * 0.0531 * 2^2 / 2
    CBd = (P.C @ np.linalg.solve(P.A, d.A - np.eye(2)) @ P.B)[0, 0]
    np.testing.assert_allclose(d.markov(1)[0, 0], CBd, rtol=1e-9)
    assert 1.2e-3 < CBd < 1.4e-3


def test_all_markov_parameters_zero_raises():
    d = DiscreteLTI([[0.5, 0.0], [0.0, 0.3]], [1, 0], [0, 1], Ts=1.0)
    with pytest.raises(mpcgen.LTIError, match="Markov"):
        d.delay()
    with pytest.raises(LTIError, match="Markov"):
        d.relative_degree()
    assert issubclass(mpcgen.LTIError, ValueError)


# ---------------------------------------------------------------- zeros, controllability, observability

def test_zeros_of_canonical_form():
    # (s + 2)/((s + 1)(s + 3)) = (s + 2)/(s^2 + 4 s + 3)
    sys = tf_to_ss([1, 2], [1, 4, 3])
    np.testing.assert_allclose(sys.zeros(), [-2.0], atol=1e-10)
    np.testing.assert_allclose(np.sort(sys.poles().real), [-3.0, -1.0], atol=1e-12)
    # non-minimum phase (s - 1)/((s + 1)(s + 2)), zeros invariant under a similarity transform
    nmp = tf_to_ss([1, -1], [1, 3, 2])
    np.testing.assert_allclose(nmp.zeros(), [1.0], atol=1e-10)
    np.testing.assert_allclose(similarity_transform(nmp, T_EX).zeros(), [1.0], atol=1e-10)
    # biproper: (s^2 + 5 s + 6)/(s^2 + 2 s + 1) has zeros -3, -2
    bi = tf_to_ss([1, 5, 6], [1, 2, 1])
    np.testing.assert_allclose(bi.zeros().real, [-3.0, -2.0], atol=1e-9)


def test_zeros_square_mimo():
    # diag(1/(s+1), (s+2)/(s+3)): one transmission zero at -2
    sys = ContinuousLTI(np.diag([-1.0, -3.0]), np.eye(2), [[1.0, 0.0], [0.0, -1.0]], np.diag([0.0, 1.0]))
    np.testing.assert_allclose(sys.zeros(), [-2.0], atol=1e-10)


def test_zeros_non_square():
    # outputs 2 x1 + x2 and x1 of (s + 2)/((s+1)(s+3)) in canonical form: no common zero.
    # python-control computes non-square zeros only with slycot; without it mpcgen says so.
    A, B, C, D = controllable_canonical([1, 2], [1, 4, 3])
    sys = ContinuousLTI(A, B, np.vstack([C, [[1.0, 0.0]]]), np.zeros((2, 1)))
    try:
        import slycot  # noqa: F401
    except ImportError:
        with pytest.raises(LTIError, match="1 inputs, 2 outputs.*slycot"):
            sys.zeros()
    else:
        assert sys.zeros().size == 0


def test_uncontrollable_and_unobservable():
    A = np.diag([-1.0, -2.0])
    unc = ContinuousLTI(A, [[1.0], [0.0]], [[1.0, 1.0]])
    assert unc.controllability_rank() == 1
    assert not unc.is_controllable()
    assert unc.is_observable()
    np.testing.assert_allclose(unc.controllability_matrix(), [[1, -1], [0, 0]])
    uno = ContinuousLTI(A, [[1.0], [1.0]], [[1.0, 0.0]])
    assert uno.observability_rank() == 1
    assert not uno.is_observable()
    assert uno.is_controllable()
    np.testing.assert_allclose(uno.observability_matrix(), [[1, 0], [-1, 0]])
    rep = unc.structure_report()
    assert rep == {"controllable": False, "observable": True, "controllability_rank": 1,
                   "observability_rank": 2, "nx": 2}
    # the canonical form (eq 1.20) is always controllable; example 1.3 is both
    assert tf_to_ss([0, 0, 1], [1, 0, 0, 0]).is_controllable()
    ex = example_1_3()
    assert ex.is_controllable() and ex.is_observable()


# ---------------------------------------------------------------- bad input

_GOOD = ContinuousLTI([[-1.0, 0.0], [0.0, -2.0]], [1, 1], [1, 0])

BAD_CALLS = [
    (lambda: ContinuousLTI([[1, 2, 3], [4, 5, 6]], [1, 1], [1, 0, 0]), DimensionError, "A must be square"),
    (lambda: ContinuousLTI(np.eye(2), [[1], [2], [3]], [1, 0]), DimensionError, "B has 3 rows, expected 2"),
    (lambda: ContinuousLTI(np.eye(2), [1, 0], [1, 0, 0]), DimensionError, "C has 3 columns, expected 2"),
    (lambda: ContinuousLTI([[np.nan, 0], [0, 1]], [1, 0], [1, 0]), DimensionError, "A contains NaN"),
    (lambda: ContinuousLTI(np.eye(2), [1, 0], [1, 0], E=[[1], [np.inf]]), DimensionError, "E contains NaN or Inf"),
    (lambda: discretize(_GOOD, 0.0), LTIError, "sampling time Ts"),
    (lambda: discretize(_GOOD, -1.0), LTIError, "sampling time Ts"),
    (lambda: discretize(_GOOD, float("nan")), LTIError, "sampling time Ts"),
    (lambda: discretize(_GOOD, 0.1, "foh"), LTIError, "method 'foh'"),
    (lambda: discretize(_GOOD, 1.0, "prewarp", prewarp=4.0), LTIError, "prewarp frequency"),
    (lambda: discretize(_GOOD, 1.0, "prewarp", prewarp=math.pi), LTIError, "prewarp frequency"),
    (lambda: discretize(_GOOD, 1.0, "prewarp"), LTIError, "prewarp frequency"),
    (lambda: discretize(_GOOD, 1.0, "tustin", prewarp=1.0), LTIError, "prewarp frequency"),
    (lambda: DiscreteLTI(np.eye(2), [1, 0], [1, 0], Ts=0), LTIError, "Ts must be"),
    (lambda: controllable_canonical([1, 2, 3], [1, 2]), LTIError, "numerator degree 2 > denominator degree 1"),
    (lambda: controllable_canonical([1], [0, 0]), LTIError, "denominator"),
    (lambda: ss_to_tf(np.eye(2), np.eye(2), [[1, 0]]), DimensionError, "B has 2 columns"),
    (lambda: similarity_transform(_GOOD, [[1, 2], [2, 4]]), LTIError, "transformation T"),
    (lambda: similarity_transform(_GOOD, np.eye(3)), DimensionError, "T has 3 rows"),
]


@pytest.mark.parametrize("call, exc, fragment", BAD_CALLS,
                         ids=[f"{i}-{frag.split()[0]}" for i, (_, _, frag) in enumerate(BAD_CALLS)])
def test_bad_input(call, exc, fragment):
    with pytest.raises(exc, match=re.escape(fragment)):
        call()


def test_numpy_integer_sampling_time_is_accepted():
    P = ContinuousLTI([[-1.0]], [[1.0]], [[1.0]])
    d = discretize(P, np.int64(2), "zoh")
    assert d.Ts == 2.0 and isinstance(d.Ts, float)
    np.testing.assert_allclose(d.A, [[math.exp(-2.0)]], rtol=1e-14)
    assert DiscreteLTI([[0.5]], [[1.0]], [[1.0]], Ts=np.int32(3)).Ts == 3.0


def test_ss_factory_and_names():
    c = ss([[-1.0]], [[1.0]], [[1.0]], state_names=["h"], input_names=["q"], output_names=["level"])
    d = ss([[0.5]], [[1.0]], [[1.0]], Ts=0.1)
    assert isinstance(c, ContinuousLTI) and isinstance(d, DiscreteLTI) and d.Ts == 0.1
    dd = c.discretize(0.5, "euler")
    assert (dd.state_names, dd.input_names, dd.output_names) == (("h",), ("q",), ("level",))
    np.testing.assert_allclose(dd.A, [[0.5]])  # 1 + Ts a (Kosaka 2015 section 2.1, Euler)
    np.testing.assert_allclose(dd.B, [[0.5]])
    with pytest.raises(DimensionError, match="state_names has 2 names"):
        ss([[-1.0]], [[1.0]], [[1.0]], state_names=["a", "b"])


# ------------------------------------------------------------------ python-control and scipy systems
def test_ss_of_a_python_control_state_space_keeps_matrices_and_names():
    import control

    s = control.ss([[0, 1], [-2, -3]], [[0], [1]], [[1, 0]], 0, inputs=["F"], outputs=["pos"], states=["p", "v"])
    sys = mpcgen.ss(s)
    assert isinstance(sys, ContinuousLTI) and np.array_equal(sys.A, s.A) and np.array_equal(sys.B, s.B)
    assert sys.input_names == ("F",) and sys.output_names == ("pos",) and sys.state_names == ("p", "v")
    d = mpcgen.ss(control.c2d(s, 0.1))
    assert isinstance(d, DiscreteLTI) and d.Ts == 0.1
    plain = mpcgen.ss(control.ss([[0, 1], [-2, -3]], [[0], [1]], [[1, 0]], 0))
    assert plain.input_names == ("u",) and plain.state_names == ("x1", "x2")   # control's u[0] are not kept


def test_transfer_functions_of_control_and_scipy_become_the_canonical_form():
    import control
    import scipy.signal as sig

    A, B, C, D = mpcgen.controllable_canonical([1.0, 2.0], [1.0, 3.0, 2.0])
    for tf in (control.tf([1, 2], [1, 3, 2]), sig.lti([1, 2], [1, 3, 2]), sig.lti([-2.0], [-1.0, -2.0], 1.0)):
        sys = mpcgen.ss(tf)
        assert isinstance(sys, ContinuousLTI)
        assert np.allclose(sys.A, A) and np.allclose(sys.B, B) and np.allclose(sys.C, C), tf
    d = mpcgen.ss(sig.dlti([0.8], [1, -0.9], dt=0.5))
    assert isinstance(d, DiscreteLTI) and d.Ts == 0.5 and d.A[0, 0] == pytest.approx(0.9)
    sd = mpcgen.ss(sig.StateSpace(np.eye(2) * 0.5, np.ones((2, 1)), np.ones((1, 2)), 0, dt=0.2))
    assert isinstance(sd, DiscreteLTI) and sd.Ts == 0.2


def test_controllers_and_plants_take_python_control_and_scipy_systems():
    import control
    import scipy.signal as sig

    s = control.ss([[0.9, 0.1], [0.0, 0.8]], [[0.0], [1.0]], [[1.0, 0.0]], 0, dt=1.0)
    ours = DiscreteLTI(s.A, s.B, s.C, Ts=1.0)
    assert np.allclose(mpcgen.OptimalGPC(s, N=10, lam=0.1).F, mpcgen.OptimalGPC(ours, N=10, lam=0.1).F)
    assert mpcgen.LinearPlant(sig.dlti([0.8], [1, -0.9], dt=1.0)).nx == 1
    assert mpcgen.MPC(s, 5).qp.nz == 5
    assert np.allclose(mpcgen.lqr(s, 1.0, 1.0).K, mpcgen.lqr(ours, 1.0, 1.0).K)
    assert mpcgen.ClarkeGPC.from_lti(control.tf([0.8], [1, -0.9], 1.0), 1, 5, 2, 0.1).N2 == 5
    d = mpcgen.discretize(control.ss([[0, 1], [-2, -3]], [[0], [1]], [[1, 0]], 0), 0.1)
    assert isinstance(d, DiscreteLTI) and d.method == "zoh"


@pytest.mark.parametrize("make, fragment", [
    (lambda: mpcgen.ss(__import__("scipy.signal").signal.dlti([1], [1, -0.5])), "unspecified sampling time"),
    (lambda: mpcgen.ss(__import__("control").ss([[0]], [[1]], [[1]], 0), Ts=1.0), "continuous"),
    (lambda: mpcgen.ss(__import__("control").ss([[0.5]], [[1]], [[1]], 0, dt=0.1), Ts=0.2), "disagrees"),
    (lambda: mpcgen.OptimalGPC(__import__("control").ss([[0]], [[1]], [[1]], 0), N=3, lam=1.0), "discrete-time system"),
    (lambda: mpcgen.as_lti("plant"), "expected a ContinuousLTI"),
    (lambda: mpcgen.ss(3), "ss needs A, B and C"),
])
def test_foreign_systems_that_do_not_fit_are_one_clear_error(make, fragment):
    with pytest.raises(LTIError, match=fragment):
        make()


@pytest.mark.parametrize("alias, method", [("bilinear", "tustin"), ("backward_diff", "backward"),
                                           ("forward_diff", "euler")])
def test_discretize_takes_python_controls_method_names(mimo_plant, alias, method):
    import control

    a, b = mimo_plant.discretize(0.1, alias), mimo_plant.discretize(0.1, method)
    assert a.method == method and np.array_equal(a.A, b.A) and np.array_equal(a.E, b.E)
    siso = mpcgen.ss([[0, 1], [-2, -3]], [[0], [1]], [[1, 0]])
    ref = control.c2d(siso.to_control(), 0.1, method=alias if alias != "forward_diff" else "euler")
    assert np.allclose(siso.discretize(0.1, alias).A, ref.A, atol=1e-12)


def test_cli_method_takes_the_aliases():
    import json

    r = run_mpcgen("linearize", "models/two_tank.py", "--discretize", "2", "--method", "bilinear", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["method"] == "tustin"
