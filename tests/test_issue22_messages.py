"""Smaller findings of issue 22: what gains reports for a discrete LQR, and the message for an ill-conditioned
G1'G1 + lambda I."""

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT

import mpcgen
from mpcgen.errors import LTIError


def test_a_discrete_lqr_reports_no_continuous_poles():
    """The LQR's K is discrete: eig(A_c - B_c K) would mix it with the continuous model (PD keeps its own)."""
    r = subprocess.run([sys.executable, "-m", "mpcgen", "gains", "problems/msd_lqr.toml", "--json"],
                       capture_output=True, text=True, cwd=ROOT)
    g = json.loads(r.stdout)
    assert "continuous_poles" not in g and all(np.hypot(*p) < 1 for p in g["poles"])
    built = mpcgen.build(mpcgen.load_problem(ROOT / "problems" / "msd_lqr.toml"))
    assert built.controller.continuous_model is None


def _double_integrator(T):
    return mpcgen.ss([[1.0, T], [0.0, 1.0]], [[T * T / 2], [T]], [[1.0, 0.0]], Ts=T)


def _unstable_second_order(T):
    return mpcgen.ss([[1.0 + T, T], [0.0, 1.0]], [[T * T / 2], [T]], [[1.0, 0.0]], Ts=T)


def _two_double_integrators(T):
    d = _double_integrator(T)
    Z = np.zeros((2, 2))
    return mpcgen.ss(np.block([[d.A, Z], [Z, d.A]]), np.block([[d.B, 0 * d.B], [0 * d.B, d.B]]),
                     np.block([[d.C, 0 * d.C], [0 * d.C, d.C]]), Ts=T)


@pytest.mark.parametrize("sysd", [_double_integrator(1e-3), _unstable_second_order(1e-3), _two_double_integrators(1e-3)],
                         ids=["double_integrator", "unstable", "two_double_integrators"])
def test_an_ill_conditioned_design_says_so(sysd):
    """lambda > 0 but lost in the rounding: the message says ill-conditioned, gives the condition number and
    suggests a larger lambda or a shorter horizon, instead of asking for lambda > 0."""
    with pytest.raises(LTIError) as err:
        mpcgen.OptimalGPC(sysd, N=200, lam=1e-22)
    msg = str(err.value)
    assert "ill-conditioned" in msg and "condition number" in msg and "larger lambda or a shorter horizon" in msg
    assert "use lambda > 0" not in msg
    mpcgen.OptimalGPC(sysd, N=200, lam=1e-4)            # a larger lambda designs
