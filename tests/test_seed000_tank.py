"""Kobayashi et al. 1999, section 3.2: the tank with N = 30, optimal GPC lambda = 0.1 against Clarke lambda_c = 25."""

import pytest

from mpcgen.app.reproduce import tank_step_metrics


def test_same_rise_time_more_overshoot_for_clarke():
    """The weights were chosen for equal rise times (section 3.2); Clarke's overshoot is larger (Fig. 3).

    The shipped problems tank_ogpc.toml and tank_clarke.toml, metrics of their set-point segments.
    """
    m = tank_step_metrics()
    assert m["clarke"]["setpoint"]["rise_time"] == pytest.approx(m["ogpc"]["setpoint"]["rise_time"], rel=0.05)
    assert m["clarke"]["setpoint"]["overshoot_pct"] > 2 * m["ogpc"]["setpoint"]["overshoot_pct"]
    assert m["ogpc"]["setpoint"]["overshoot_pct"] < 5.0


def test_clarke_rejects_the_disturbance_as_xi_09_with_an_inverse_response():
    """Fig. 4: with the Kalman predictor, Clarke's peak is about that of xi = 0.9, and only Clarke overshoots back."""
    from mpcgen.app.reproduce.kobayashi import tank_runs
    from mpcgen.app.reproduce.segments import disturbance_effect

    m = tank_step_metrics()
    b, res = tank_runs(0.9)
    d09 = disturbance_effect(res.y, tank_runs(0.9, disturbance=False)[1].y, 150, b.sysd.Ts)
    assert m["clarke"]["disturbance"]["peak"] == pytest.approx(d09["peak"], rel=0.05)
    assert m["clarke"]["disturbance"]["undershoot"] > 0.1 > 0.05 > d09["undershoot"]
