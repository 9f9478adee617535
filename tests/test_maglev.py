"""The maglev model of Hasegawa et al. 2004 against the paper's linearisation, eqs (7), (9), (12)-(14)."""

import numpy as np
import pytest
import sympy as sp

import mpcgen
from conftest import MODELS

PAPER = dict(m=1.08, F0=1.06, R=10.3, L_eff=1.06e-4, L_lea=0.1891, Z0=5e-3, I0=0.5)  # section 5.2


def eq14(m, F0, R, L_eff, L_lea, Z0, I0):
    """A_z, B_z, D_z of eq (14), per coil, m_z = m/5 (eq 1)."""
    mz = m / 5
    L0 = L_eff / Z0 + L_lea  # eq (10)
    A = np.array([[0, 1, 0],
                  [4 * F0 / (mz * Z0), 0, 4 * F0 / (mz * I0)],
                  [0, -L_eff / L0 * I0 / Z0**2, -R / L0]])
    B = np.array([[0], [0], [1 / L0]])
    D = np.array([[0, 0], [-4 * F0 / (mz * Z0), 0], [0, L_eff / L0 * I0 / Z0**2]])
    return A, B, D


@pytest.fixture(scope="module")
def maglev():
    return mpcgen.load_model(MODELS / "maglev.py")


@pytest.fixture(scope="module")
def maglev_one_coil():
    return mpcgen.load_model(MODELS / "maglev.py", coils=1)


def rel_err(X, Y):
    return np.max(np.abs(X - Y)) / np.max(np.abs(Y))


def test_linearisation_at_Z0_I0_is_eq14(maglev, maglev_one_coil):
    A, B, D = eq14(**PAPER)
    op = maglev_one_coil.equilibrium(at={"I_z": "I0"}, exact=False)
    lin = maglev_one_coil.linearize(op)
    assert op.value("I_z") == 0.5 and op.value("z_a") == 0.0
    for M, ref in ((lin.A, A), (lin.B, B), (lin.E, D)):
        assert rel_err(M, ref) < 1e-9
    assert lin.C.tolist() == [[1.0, 0.0, 0.0]]


def test_amplifier_drives_two_series_coils(maglev):
    """Default input is the amplifier voltage across both coils (Fig. 5): B = B_z / 2."""
    A, B, D = eq14(**PAPER)
    lin = maglev.linearize(maglev.equilibrium(at={"I_z": "I0"}, exact=False))
    assert rel_err(lin.A, A) < 1e-9 and rel_err(lin.E, D) < 1e-9
    assert rel_err(lin.B, B / 2) < 1e-9


def test_equilibrium_carries_the_weight(maglev):
    """The solved equilibrium at the gap Z0: 2 F0 = m_z g within the rounding of the printed F0 (3 digits)."""
    op = maglev.equilibrium()
    assert op.is_equilibrium
    _, _, s = maglev.evaluate(op.x, op.u, op.w)
    F = s[maglev.signal_names.index("F_z")]
    mz_g = 1.08 / 5 * 9.81
    assert 2 * F == pytest.approx(mz_g, rel=1e-12)
    assert abs(2 * 1.06 - mz_g) / mz_g < 0.005       # paper's 2 F0 vs m_z g
    assert op.value("I_z") == pytest.approx(0.5, rel=0.005)
    assert s[maglev.signal_names.index("gap")] == pytest.approx(5e-3, rel=1e-12)
    assert op.value("V") == pytest.approx(2 * 10.3 * op.value("I_z"), rel=1e-12)


def test_paper_point_is_not_exactly_an_equilibrium(maglev):
    """(Z0, I0) with the printed F0 and m leaves 4.8e-3 m/s^2 of unbalanced acceleration."""
    op = maglev.equilibrium(at={"I_z": "I0"}, exact=False)
    assert not op.is_equilibrium
    assert op.residual[1] == pytest.approx((2 * 1.06 - 1.08 / 5 * 9.81) / (1.08 / 5), rel=1e-9)
    with pytest.raises(mpcgen.EquilibriumError, match="no exact equilibrium"):
        maglev.equilibrium(at={"I_z": "I0"})


def test_force_is_calibrated_to_measured_F0(maglev):
    """Eq (6) with the printed L_eff gives 0.53 N; the model's force at (Z0, I0) is the measured F0.

    The force the model's own inductance implies, F = -d/dZ (1/2 L I^2) = -1/2 I0 dpsi/dZ at (Z0, I0)
    (psi = L(Z) I, and dZ/dw_f = 1), is half the force the model applies.
    """
    op = maglev.equilibrium(at={"I_z": "I0"}, exact=False)
    sym = maglev.symbolic(op)
    dpsi_dZ = sym.numeric(maglev.parameter_values)["Sw"][maglev.signal_names.index("psi_z"),
                                                       maglev.disturbance_names.index("w_f")]
    F_inductance = -0.5 * op.value("I_z") * dpsi_dZ
    assert F_inductance == pytest.approx(0.53, rel=1e-12)
    _, _, s = maglev.evaluate([0, 0, 0.5], [10.3], [0, 0])
    assert s[maglev.signal_names.index("F_z")] == pytest.approx(1.06, rel=1e-12)
    assert s[maglev.signal_names.index("F_z")] / F_inductance == pytest.approx(2.0, rel=1e-12)


@pytest.fixture(scope="module")
def symbolic(maglev_one_coil):
    op = maglev_one_coil.equilibrium(at={"I_z": "I0"}, exact=False)
    return maglev_one_coil.symbolic(op)


def _zero(expr):
    return sp.simplify(expr) == 0


def test_symbolic_taylor_coefficients_eq7(symbolic):
    s = symbolic.symbols
    F0, Z0, I0 = s["F0"], s["Z0"], s["I0"]
    # z_gamma = w_f - z_a (eq 11), so df_z/dz_gamma = dF_z/dw_f
    assert _zero(symbolic.entry("Sw", "F_z", "w_f") - (-2 * F0 / Z0))
    assert _zero(symbolic.entry("S", "F_z", "z_a") - 2 * F0 / Z0)       # eq (12)
    assert _zero(symbolic.entry("S", "F_z", "I_z") - 2 * F0 / I0)


def test_symbolic_back_emf_eq9(symbolic):
    s = symbolic.symbols
    L_eff, Z0, I0, L_lea = s["L_eff"], s["Z0"], s["I0"], s["L_lea"]
    # v = R i + L_z0 di/dt - L_eff I0/Z0^2 dz_gamma/dt: the flux linkage psi = L(Z) I has
    # d psi/d z_gamma = -L_eff I0/Z0^2 and d psi/dI = L_z0 (eq 10)
    assert _zero(symbolic.entry("Sw", "psi_z", "w_f") + L_eff * I0 / Z0**2)
    assert _zero(symbolic.entry("S", "psi_z", "I_z") - (L_eff / Z0 + L_lea))


def test_symbolic_state_matrix_eq14(symbolic):
    s = symbolic.symbols
    m, F0, R, L_eff, L_lea, Z0, I0 = (s[k] for k in ("m", "F0", "R", "L_eff", "L_lea", "Z0", "I0"))
    mz = m / s["units"]
    L0 = L_eff / Z0 + L_lea
    Az = sp.Matrix([[0, 1, 0],
                    [4 * F0 / (mz * Z0), 0, 4 * F0 / (mz * I0)],
                    [0, -L_eff / L0 * I0 / Z0**2, -R / L0]])
    Bz = sp.Matrix([0, 0, 1 / (s["coils"] * L0)])
    Dz = sp.Matrix([[0, 0], [-4 * F0 / (mz * Z0), 0], [0, L_eff / L0 * I0 / Z0**2]])
    assert sp.simplify(symbolic["A"] - Az) == sp.zeros(3, 3)
    assert sp.simplify(symbolic["B"] - Bz) == sp.zeros(3, 1)
    assert sp.simplify(symbolic["E"] - Dz) == sp.zeros(3, 2)
    text = symbolic.text()
    assert "2*F0/Z0" in text and "2*F0/I0" in text
    assert "\\frac" in symbolic.latex()


def test_symbolic_numeric_agree(maglev):
    op = maglev.equilibrium()
    sym = maglev.symbolic(op)
    lin = maglev.linearize(op)
    num = sym.numeric(maglev.parameter_values, {"I_z": op.value("I_z"), "V": op.value("V")})
    for k in ("A", "B", "E", "C"):
        assert np.allclose(num[k], getattr(lin, k), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("gains, expected", [((6300, 260), 0.5e-3), ((10700, 400), 0.25e-3)])
def test_frame_step_offset_table1(maglev, gains, expected):
    """Section 5.3: a -1 mm frame step moves the plate by about +0.5 mm (No.1) / +0.25 mm (No.2).

    Steady state of the linearised loop V = -(f_bz z_a + f_bzv v_a) (eq 15): only with the
    amplifier across both coils (coils = 2) does it land within 15 % of the paper.
    """
    lin = maglev.linearize(maglev.equilibrium(at={"I_z": "I0"}, exact=False))
    F = np.array([[gains[0], gains[1], 0.0]])
    Acl = lin.A - lin.B @ F
    assert np.all(np.linalg.eigvals(Acl).real < 0)
    x = np.linalg.solve(Acl, -lin.E @ np.array([-1e-3, 0.0]))
    assert x[0] == pytest.approx(expected, rel=0.15)
    one = mpcgen.load_model(MODELS / "maglev.py", coils=1)
    lin1 = one.linearize(one.equilibrium(at={"I_z": "I0"}, exact=False))
    x1 = np.linalg.solve(lin1.A - lin1.B @ F, -lin1.E @ np.array([-1e-3, 0.0]))
    assert abs(x1[0] - expected) / expected > 0.15
