"""The step metrics of mpcgen.app.metrics against python-control's ``step_info`` over a family of responses.

Both use the same definitions where a step starts at rest at zero: the 10-90 % rise time
between the first samples at or past 10 % and 90 % of the final value, the overshoot as the
peak beyond the final value in percent of the step, and the 2 % settling time as the first
sample after which the response stays in the band.  Where they differ (see the module
docstring of mpcgen.app.metrics) the tests shift the segment to start at zero and give
``step_info`` the set point as its final value.
"""

import control
import numpy as np
import pytest

from mpcgen.app.metrics import step_metrics, step_segments

T = np.linspace(0.0, 30.0, 3001)

#: First order (one unsettled at 30 s), second order (zeta 0.05 to 2), non-minimum phase, negative gain, a delay.
FAMILY = {
    "first order": control.tf([1.0], [1.0, 1.0]),
    "first order, slow": control.tf([1.0], [10.0, 1.0]),     # 95 % at 30 s: rises, never settles
    "first order, gain -2": control.tf([-2.0], [3.0, 1.0]),
    **{f"second order, zeta {z}": control.tf([1.0], [1.0, 2 * z, 1.0]) for z in (0.05, 0.2, 0.5, 0.7, 1.0, 2.0)},
    "non-minimum phase": control.tf([-1.0, 1.0], [1.0, 2.0, 1.0]),
    "non-minimum phase, third order": control.tf([-2.0, 1.0], [0.5, 2.0, 2.5, 1.0]),
    "with a delay (Pade)": control.tf([1.0], [2.0, 1.0]) * control.tf(*control.pade(1.5, 3)),
}


def _same(a, b):
    return (np.isnan(a) and np.isnan(b)) or a == pytest.approx(b, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name", sorted(FAMILY))
def test_step_metrics_equal_step_info(name):
    sys = FAMILY[name]
    _, y = control.step_response(sys, T)
    yf = float(control.dcgain(sys))
    ours = step_metrics(T, y, np.full(T.size, yf), y0=0.0)
    ref = control.step_info(y, T, yfinal=yf)
    assert _same(ours["rise_time"], ref["RiseTime"])
    assert _same(ours["overshoot_pct"], ref["Overshoot"])
    assert _same(ours["settling_time"], ref["SettlingTime"])


def test_the_family_covers_overshoot_undershoot_and_no_settling():
    """The family is not degenerate: some responses overshoot, some start the wrong way, one never settles."""
    infos = {n: control.step_info(control.step_response(s, T)[1], T, yfinal=float(control.dcgain(s)))
             for n, s in FAMILY.items()}
    assert infos["second order, zeta 0.2"]["Overshoot"] > 50
    assert infos["non-minimum phase"]["Undershoot"] > 10
    assert np.isnan(infos["first order, slow"]["SettlingTime"])
    assert sum(np.isfinite(i["SettlingTime"]) for i in infos.values()) >= 8


@pytest.mark.parametrize("name", ["second order, zeta 0.2", "non-minimum phase", "first order, gain -2"])
def test_step_segments_equal_step_info_on_each_segment(name):
    """Two set-point changes from an operating value of 5: each segment, shifted to start at zero, is step_info's step."""
    sys = FAMILY[name]
    g = float(control.dcgain(sys))
    k1 = 1500
    steps = [(0, 1.0), (k1, -2.0)]                              # set point 5 -> 5 + g -> 5 - g
    y = np.full(T.size, 5.0)
    r = np.full(T.size, 5.0)
    for k, a in steps:
        y[k:] += a * control.step_response(sys, T[: T.size - k])[1]
        r[k:] += a * g
    events = [{"k": k, "kind": "setpoint", "channel": "y"} for k, _ in steps]
    segs = step_segments(T, y, r, events, "y", y_rest=5.0)
    assert [(s["start"], s["end"]) for s in segs] == [(0, k1), (k1, T.size)]
    for s in segs:
        tt, yy = T[s["start"]:s["end"]] - T[s["start"]], y[s["start"]:s["end"]] - s["y0"]
        ref = control.step_info(yy, tt, yfinal=s["target"] - s["y0"])
        assert _same(s["rise_time"], ref["RiseTime"])
        assert _same(s["overshoot_pct"], ref["Overshoot"])
        assert _same(s["settling_time"], ref["SettlingTime"])


def test_where_the_definitions_differ():
    """A response that never reaches 90 %: NaN here, an IndexError in step_info (python-control 0.10)."""
    y = 0.5 * (1 - np.exp(-T))
    assert np.isnan(step_metrics(T, y, np.ones(T.size), y0=0.0)["rise_time"])
    with pytest.raises(IndexError):
        control.step_info(y, T, yfinal=1.0)
