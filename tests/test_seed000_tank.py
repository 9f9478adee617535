"""Seed 000, section 3.2: the tank with N = 30, optimal GPC lambda = 0.1 against Clarke lambda_c = 25."""

import numpy as np
import pytest

import mpcgen
from conftest import MODELS
from mpcgen.control import ClarkeGPC, OptimalGPC
from mpcgen.metrics import step_metrics


def _step_responses(T=200):
    sd = mpcgen.load_model(MODELS / "two_tank.py").linearize().discretize(2.0)
    t = np.arange(T) * 2.0
    g = OptimalGPC(sd, 30, 0.1)
    c = ClarkeGPC.from_lti(sd, 1, 30, 30, 25.0)
    out = {}
    for name, ctrl, meas in (("ogpc", g, "x"), ("clarke", c, "y")):
        ctrl.reset()
        x = np.zeros(2)
        ys = []
        for _ in range(T):
            y = sd.C @ x
            u = np.atleast_1d(ctrl.step(x if meas == "x" else y[0], 1.0))
            x = sd.A @ x + sd.B @ u
            ys.append(y[0])
        out[name] = step_metrics(t, ys, np.ones(T))
    return out


def test_same_rise_time_more_overshoot_for_clarke():
    """The weights were chosen for equal rise times (section 3.2); Clarke's overshoot is larger (Fig. 3)."""
    m = _step_responses()
    assert m["clarke"]["rise_time"] == pytest.approx(m["ogpc"]["rise_time"], rel=0.1)
    assert m["clarke"]["overshoot_pct"] > 2 * m["ogpc"]["overshoot_pct"]
    assert m["ogpc"]["overshoot_pct"] < 5.0
