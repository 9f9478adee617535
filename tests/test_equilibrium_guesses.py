"""Equilibrium searches start where the model says: free variables from their declared values,
``--guess``/``[operating_point] guess`` where a user knows better, no CasADi chatter on failure."""

import subprocess
import sys

import pytest

from conftest import MODELS, ROOT
import mpcgen
from mpcgen.errors import EquilibriumError, ModelError



def test_fixing_a_state_releases_the_input_and_starts_it_from_its_declared_value():
    """The default CSTR point fixes T and solves CA, Tc; at T = 355 K Newton starts Tc from 300 K."""
    model = mpcgen.load_model(MODELS / "cstr.py")
    op = model.equilibrium(at={"T": 355.0})
    assert op.value("T") == pytest.approx(355.0)
    assert 290.0 < op.value("Tc") < 310.0 and op.is_equilibrium


def _input_fixed_cstr(tmp_path):
    """A CSTR whose default point fixes the coolant at 300 K and solves for CA and T."""
    text = (MODELS / "cstr.py").read_text().replace(
        'b.operating_point(fixed={"T": T_op}, solve={"CA": CA_op, "Tc": Tc_op})',
        'b.operating_point(fixed={"Tc": Tc_op}, solve={"CA": CA_op, "T": T_op})')
    p = tmp_path / "cstr_coolant_fixed.py"
    p.write_text(text)
    return mpcgen.load_model(p)


def test_released_input_starts_from_its_declared_value(tmp_path):
    """Fixing T releases the coolant the default point fixes; Newton starts it at its declared 300 K,
    not at 0 (from 0 it did not converge: "no equilibrium found ... from the guess {'CA': 0.5, 'Tc': 0.0}")."""
    model = _input_fixed_cstr(tmp_path)
    op = model.equilibrium(at={"T": 355.0})
    assert op.is_equilibrium and 290.0 < op.value("Tc") < 310.0


def test_fixing_an_input_releases_the_states_it_fixes():
    """The default point fixes T; fixing the coolant instead solves for T (it was left fixed, so the point
    was over-determined and only a warning said so)."""
    model = mpcgen.load_model(MODELS / "cstr.py")
    op = model.equilibrium(at={"Tc": 295.0}, guess={"T": 320.0, "CA": 0.9})
    assert op.is_equilibrium and op.value("Tc") == pytest.approx(295.0)
    assert op.value("T") == pytest.approx(317.742, abs=1e-3)          # the low-conversion steady state
    hot = model.equilibrium(at={"Tc": 300.0}, guess={"T": 370.0, "CA": 0.2})
    assert hot.value("T") == pytest.approx(369.705, abs=1e-3)          # the high-conversion one


@pytest.mark.parametrize("guess, message", [
    ({"Z": 1.0}, "cannot guess 'Z': not a state, input or disturbance"),
    ({"T": 340.0}, "a guess for 'T', which is fixed at the operating point"),
    ({"CA": float("nan")}, "the guess for CA must be a finite number"),
])
def test_bad_guesses(guess, message):
    model = mpcgen.load_model(MODELS / "cstr.py")
    with pytest.raises(ModelError, match=message):
        model.equilibrium(guess=guess)


def test_a_diverging_search_is_an_equilibrium_error_not_a_linalg_error():
    """Released T started from 0 K: the solve returns NaN; the NaN check comes before the rank check."""
    model = mpcgen.load_model(MODELS / "cstr.py")
    with pytest.raises(EquilibriumError, match="guess"):
        model.equilibrium(at={"Tc": 300.0}, release=["T"], guess={"T": 0.0})


def test_a_failed_search_is_one_line_without_casadi_output():
    r = subprocess.run([sys.executable, "-m", "mpcgen", "linearize", "models/cstr.py", "--at", "Tc=295"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no equilibrium found" in lines[0] and "--guess" in lines[0], r.stderr
    assert "casadi" not in r.stderr.lower()
    ok = subprocess.run([sys.executable, "-m", "mpcgen", "linearize", "models/cstr.py", "--at", "Tc=295",
                         "--guess", "T=320", "--guess", "CA=0.9", "--json"], capture_output=True, text=True, cwd=ROOT)
    assert ok.returncode == 0, ok.stderr
    assert '"T"' in ok.stdout


def test_problem_file_guess_and_release(tmp_path):
    text = (ROOT / "problems" / "cstr_ogpc.toml").read_text().replace('path = "../models/', f'path = "{ROOT}/models/')
    text = text.replace("[model]", '[operating_point]\nat = { Tc = 295.0 }\nguess = { T = 320.0, CA = 0.9 }\n\n[model]', 1)
    p = tmp_path / "cstr_cold.toml"
    p.write_text(text)
    from mpcgen.app.problem import build, load_problem

    built = build(load_problem(p))
    assert built.op.value("T") == pytest.approx(317.742, abs=1e-3)
    bad = p.read_text().replace("guess = { T = 320.0, CA = 0.9 }", "guess = { T = 340.0 }")
    p.write_text(bad.replace("at = { Tc = 295.0 }", "at = { }"))
    with pytest.raises(ModelError, match=r"cstr_cold.toml: operating_point: .*a guess for 'T'"):
        build(load_problem(p))
