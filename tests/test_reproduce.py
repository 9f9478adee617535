"""mpcgen reproduce: every row agrees or asserts the value its explanation predicts; a regression exits 1."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import ROOT
from shipped import reproduce_run
from textcompare import differences
from mpcgen.app.reproduce import Check, markdown_table, summary
from mpcgen.app.reproduce.table import VERDICTS, half_unit


@pytest.fixture(scope="module")
def report():
    """``mpcgen reproduce --out OUT --json`` in a real process, run once per session (tests/shipped.py;
    test_json_output.py reads the same run)."""
    return reproduce_run()


def test_exit_code_and_verdicts(report):
    r, _ = report
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert len(rows) >= 70
    for c in rows:
        assert c["status"] in VERDICTS, f"{c['source']}: {c['quantity']}: {c['reason']}"
        assert c["status"] == c["expect"]
        if c["status"] != "agrees":
            assert c["note"] and c["prediction"] and c["prediction_holds"] is True, c["quantity"]
        if c["prediction"]:
            assert c["prediction_holds"] is True, c["quantity"]
    by_status = {v: sum(c["status"] == v for c in rows) for v in VERDICTS}
    assert by_status["agrees"] >= 45 and by_status["explained"] >= 10


def test_every_document_is_covered(report):
    rows = json.loads(report[0].stdout)
    sources = " ".join(c["source"] for c in rows)
    for doc in ("Kobayashi et al. 1999", "Yanou et al.", "Kosaka 2015", "Hasegawa et al. 2004"):
        assert doc in sources
    for fragment in ("eq 52", "eqs 46-47", "ex. 1.1", "ex. 1.2", "ex. 1.4 (1)", "Fig. 8", "Figs 11-12", "Fig. 16",
                     "sec 5.1, Fig. 9", "Fig. 3", "Fig. 4"):
        assert fragment in sources, fragment


def test_committed_report_is_current(report):
    _, out = report
    committed = ROOT / "generated" / "reproduce"
    for name in ("reproduce.md", "reproduce.json"):
        # numbers printed to 3-7 digits; near-zero ones (the origin pole of eq 27, rounding residues) to 1e-6
        diff = differences((out / name).read_text(), (committed / name).read_text(), rtol=1e-9, atol=1e-6)
        assert diff is None, f"generated/reproduce/{name} is stale: {diff}"


def _row(**kw):
    base = dict(source="s", quantity="q", paper="1", derived="", mpcgen="1", tolerance="t", agrees=True)
    base.update(kw)
    return Check(**base)


@pytest.mark.parametrize("kw, status", [
    ({}, "agrees"),
    ({"agrees": False}, "FAILS"),                                                   # regressed
    ({"agrees": True, "prediction": "p", "prediction_holds": False}, "FAILS"),
    ({"agrees": False, "expect": "explained", "note": "n", "prediction": "p", "prediction_holds": True}, "explained"),
    ({"agrees": False, "expect": "explained", "note": "n", "prediction": "p", "prediction_holds": False}, "FAILS"),
    ({"agrees": False, "expect": "explained", "note": "n"}, "FAILS"),               # no asserted prediction
    ({"agrees": True, "expect": "explained", "prediction": "p", "prediction_holds": True}, "FAILS"),   # now agrees
    ({"agrees": False, "expect": "not reproduced", "prediction": "p", "prediction_holds": True}, "not reproduced"),
])
def test_verdicts(kw, status):
    assert _row(**kw).status == status


def test_bad_verdict_is_refused():
    with pytest.raises(ValueError, match="expect"):
        _row(expect="unexplained")


@pytest.mark.parametrize("rows, code", [
    ([{"agrees": True}], 0),
    ([{"agrees": True}, {"agrees": False, "expect": "explained", "note": "n", "prediction": "p",
                         "prediction_holds": False}], 1),
    ([{"agrees": False, "note": "a note does not excuse a documented agreement"}], 1),
])
def test_exit_code_follows_the_rows(monkeypatch, rows, code):
    import mpcgen.app.reproduce as rep
    from mpcgen.cli import cli

    monkeypatch.setattr(rep, "run_checks", lambda: [_row(**r) for r in rows])
    res = CliRunner().invoke(cli, ["reproduce"])
    assert res.exit_code == code, res.output
    assert summary([_row(**r) for r in rows]) in res.output


def test_markdown_marks_failures_and_predictions():
    text = markdown_table([_row(agrees=False, expect="explained", note="why", prediction="0.195 mm",
                                prediction_holds=False)])
    assert "**FAILS**" in text and "asserted: 0.195 mm (DOES NOT HOLD)" in text


@pytest.mark.parametrize("printed, half", [("0.1927", 5e-5), ("64", 0.5), ("1.06e-4", 5e-7), ("0.5", 0.05),
                                           ("2.78e-5", 5e-8)])
def test_half_unit_of_the_last_printed_digit(printed, half):
    assert half_unit(printed) == pytest.approx(half, rel=1e-12)


def test_setpoint_segment_excludes_the_disturbance():
    """tank_ogpc.toml: 17.5 % over the whole run is the disturbance's peak; the set-point step overshoots 2.8 %."""
    from mpcgen.app.reproduce import tank_step_metrics

    m = tank_step_metrics()
    assert m["ogpc"]["whole_run_overshoot_pct"] == pytest.approx(17.52, abs=0.01)
    assert m["ogpc"]["setpoint"]["overshoot_pct"] == pytest.approx(2.83, abs=0.01)
    assert m["ogpc"]["disturbance"]["peak"] == pytest.approx(0.1752, abs=1e-4)
    assert m["clarke"]["setpoint"]["overshoot_pct"] > 5 * m["ogpc"]["setpoint"]["overshoot_pct"]


def test_segments():
    from mpcgen.app.reproduce.segments import rise_time_interpolated, segments

    r = np.r_[np.zeros(5), np.ones(295)]
    assert segments(r, [150], horizon=30) == [(0, 150, "set point"), (150, 300, "disturbance")]
    assert segments(r, [150]) == [(0, 5, "initial"), (5, 150, "set point"), (150, 300, "disturbance")]
    t = np.arange(11.0)
    assert rise_time_interpolated(t, t / 10, 0.0, 1.0) == pytest.approx(8.0)


def test_multisine_confidence_interval_matches_seeds():
    """The analytic spread of std(y)/std(w) over the random phases against 60 seeds of the linearised loop."""
    import scipy.signal as ssig

    from mpcgen.app.problem import signal_from_spec
    from mpcgen.app.reproduce.common import built
    from mpcgen.app.reproduce.hasegawa import frequency_response
    from mpcgen.app.reproduce.multisine import harmonics, window_std_stats

    b = built("maglev_pd_random.toml", {"use": "No1"})
    sd, K = b.sysd, b.controller.K
    Acl = sd.A - sd.B @ K
    T, skip = 5000, 625
    spec = b.problem.simulation.disturbance["w_f"]
    logs = []
    for seed in range(60):
        w, wd = signal_from_spec(spec.model_copy(update={"seed": seed}), T, sd.Ts)
        _, y, _ = ssig.dlsim((Acl, sd.E, sd.C, np.zeros((1, 2)), sd.Ts), np.hstack([w, wd]))
        logs.append(math.log(np.std(y[skip:, 0]) / np.std(w[skip:, 0])))
        if seed == 0:
            om, W = harmonics(w[:, 0], sd.Ts)
            st = window_std_stats(frequency_response((Acl, sd.E, sd.C, sd.Ts), om / (2 * math.pi)) * W, W, om,
                                  T - skip, sd.Ts)
    sd_emp = float(np.std(logs, ddof=1))
    assert 0.7 < sd_emp / st["sd_log_ratio"] < 1.4
    assert abs(np.mean(logs) - math.log(st["ratio"])) < 3 * sd_emp / math.sqrt(60) + 2 * st["sd_log_ratio"] ** 2
