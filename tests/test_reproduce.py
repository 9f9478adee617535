"""mpcgen reproduce: every row agrees or asserts the value its explanation predicts; a regression exits 1."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import ROOT
from shipped import reproduce_run
from textcompare import differences
from mpcgen.app.reproduce import Check, markdown_table, quantities, summary
from mpcgen.app.reproduce.table import KINDS, VERDICTS, half_unit


@pytest.fixture(scope="module")
def report():
    """``mpcgen reproduce --out OUT --json`` in a real process, run once per session (tests/shipped.py;
    test_json_output.py reads the same run)."""
    return reproduce_run()


def _checks_of(rows):
    """The Check objects of the JSON rows (their verdicts recomputed)."""
    drop = {"status", "reason", "label"}
    return [Check(**{k: v for k, v in d.items() if k not in drop}) for d in rows]


def test_exit_code_and_verdicts(report):
    r, _ = report
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    for c in rows:
        assert c["status"] in VERDICTS, f"{c['source']}: {c['quantity']}: {c['reason']}"
        assert c["status"] == c["expect"]
        assert c["kind"] in KINDS
        if c["status"] != "agrees":
            assert c["note"] and c["prediction"] and c["prediction_holds"] is True, c["quantity"]
        if c["prediction"]:
            assert c["prediction_holds"] is True, c["quantity"]
    checks = _checks_of(rows)
    assert [d["status"] for d in rows] == [c.status for c in checks]
    groups = quantities(checks)
    assert [lab for lab, _ in groups if lab.startswith("R")] == [f"R{i + 1}" for i in range(
        sum(lab.startswith("R") for lab, _ in groups))]
    assert len(groups) < len(rows)                     # the readings of one quantity are counted once
    by_kind = {k: sum(rows_[0].kind == k for _, rows_ in groups) for k in KINDS}
    assert by_kind["reproduction"] >= 45 and by_kind["consistency"] >= 5


def test_the_readme_counts_come_from_the_run(report):
    """The README quotes the run's summary sentence, so its counts cannot go stale."""
    rows = json.loads(report[0].stdout)
    text = " ".join((ROOT / "README.md").read_text().split())
    assert " ".join(summary(_checks_of(rows)).split()) in text


def test_every_document_is_covered(report):
    rows = json.loads(report[0].stdout)
    sources = " ".join(c["source"] for c in rows)
    for doc in ("Kobayashi et al. 1999", "Yanou et al.", "Kosaka 2015", "Hasegawa et al. 2004"):
        assert doc in sources
    for fragment in ("eq 52", "eqs 46-47", "ex. 1.2", "ex. 1.4 (1)", "Figs 11-12", "Fig. 16",
                     "sec 5.1, Fig. 9", "Fig. 3", "Fig. 4", "eqs 10, 43", "sec 2, sec 5.2"):
        assert fragment in sources, fragment


def test_the_readings_of_a_quantity_are_consecutive_and_named(report):
    rows = json.loads(report[0].stdout)
    for _, group in quantities(_checks_of(rows)):
        if len(group) > 1:
            assert all(c.reading for c in group), group[0].quantity
            assert len({c.reading for c in group}) == len(group), group[0].quantity


def test_yanou_figs_6_7_default_to_the_texts_noise_reading(report):
    """Section 5 says the noise is mixed into the output: that reading comes first, and it is not reproduced."""
    rows = [c for c in json.loads(report[0].stdout) if c["source"] in ("Yanou et al. Fig. 6", "Yanou et al. Fig. 7")
            and c["quantity"].startswith("alpha = 1:")]
    for fig in ("Fig. 6", "Fig. 7"):
        first, *rest = [c for c in rows if c["source"].endswith(fig)]
        assert first["reading"].startswith("noise mixed into the output")
        assert first["status"] == "not reproduced"
        assert [c["status"] for c in rest] == ["agrees"]


def test_quantities_refuses_scattered_groups():
    a, b, c = _row(group="g"), _row(), _row(group="g")
    with pytest.raises(ValueError, match="not consecutive"):
        quantities([a, b, c])
    labels = [lab for lab, _ in quantities([_row(group="g"), _row(group="g"), _row(kind="consistency"), _row()])]
    assert labels == ["R1", "C1", "R2"]


def test_summary_counts_each_quantity_once_with_its_default_reading():
    rows = [_row(group="g"), _row(group="g", agrees=False, expect="not reproduced", prediction="p",
                                  prediction_holds=True), _row(kind="consistency")]
    s = summary(rows)
    assert s.startswith("Reproductions: 1 printed quantities (2 rows with their readings): 1 agree")
    assert "the verdict of 1 depends on the reading" in s and "Consistency checks of the papers: 1 (1 consistent" in s


def test_bad_kind_is_refused():
    with pytest.raises(ValueError, match="kind"):
        _row(kind="tautology")


# ---- checks of mpcgen's own construction: tests, not rows of the table ----

def test_construction_kosaka_example_1_1_is_the_models_own_solution_step():
    import sympy as sp

    from mpcgen.app.reproduce.common import model

    msd = model("mass_spring_damper.py", m=0)
    sym = msd.symbolic(msd.equilibrium())
    k, c = sym.symbols["k"], sym.symbols["c"]
    ref = (sp.Matrix([[-k / c]]), sp.Matrix([[1 / c]]), sp.Matrix([[1]]), sp.Matrix([[0]]))
    for name, r in zip("ABCD", ref):
        assert sp.simplify(sym[name] - r) == sp.zeros(1, 1), name


def test_construction_maglev_force_is_quadratic_in_the_current():
    """Hasegawa Fig. 8 (force about linear in I^2 up to 0.7 A) holds for the model by construction."""
    from mpcgen.app.reproduce.hasegawa import F0, I0, fig8_force_line

    slope, dev = fig8_force_line()
    assert slope == pytest.approx(F0 / I0 ** 2, rel=1e-3) and dev <= 1e-12


def test_construction_currents_stay_in_the_linear_force_range():
    from mpcgen.app.reproduce.hasegawa import largest_coil_current

    assert largest_coil_current() < 0.7


def test_construction_problem_files_use_the_papers_values():
    """The frame step of Hasegawa Fig. 10 and the tank matrices of Kobayashi eq 42 are typed into the shipped files."""
    from mpcgen.app.reproduce.common import built, model

    assert built("maglev_pd_step.toml").problem.simulation.disturbance["w_f"].value == pytest.approx(-1e-3)
    lin = model("two_tank.py").linearize()
    assert np.allclose(lin.A, [[-0.0156, 0.0128], [0.0, -0.0213]], atol=0, rtol=0)
    assert np.allclose(lin.B, [[0.0], [0.0531]], atol=0, rtol=0)


def test_the_resonance_readings_miss_what_they_are_documented_to_miss():
    """The findings each reading of Hasegawa Figs 15-17 misses (README 'Maglev resonance')."""
    from mpcgen.app.reproduce.hasegawa import READINGS, _reading_kwargs, reading

    expected = {
        "the printed model, continuous loop": ("15 Hz", "No.1 only", "13 ms"),
        "eq 14 as printed: the amplifier on one coil (coils = 1)": ("15 Hz", "No.1 only", "Table 1 offsets", "13 ms"),
        "sampled at 0.2 ms, as simulated": ("15 Hz", "No.1 only", "13 ms"),
        "sampled at 1 ms with a one-sample computation delay": ("15 Hz", "No.1 only", "13 ms"),
        "the measured 13 ms through R": ("15 Hz", "No.1 only", "Table 1 offsets"),
        "the measured 13 ms through L_z0": ("15 Hz", "No.1 only"),
        "a current-source amplifier (the coil current follows the command, no coil lag)": ("15 Hz", "No.1 only",
                                                                                          "13 ms"),
        "an amplifier gain solved for 15 Hz (No.1)": ("No.1 only", "Table 1 offsets", "13 ms"),
        "L_z0 solved for 15 Hz (No.1)": ("No.1 only", "13 ms"),
    }
    assert [r[0] for r in READINGS] == list(expected)
    for label, _, spec in READINGS:
        assert tuple(reading(**_reading_kwargs(spec)[0])["misses"]) == expected[label], label


def test_resonance_peak_tracks_the_pair_not_the_band_edge():
    from mpcgen.app.reproduce.hasegawa import resonance_peak

    f = np.linspace(0.5, 50, 2000)
    mag = 3 / f + np.exp(-((f - 22) / 2) ** 2)          # rising at low frequency above the resonance
    assert resonance_peak(f, mag, 21.0) == pytest.approx(22, abs=0.1)
    assert f[np.argmax(mag)] == pytest.approx(0.5)
    assert np.isnan(resonance_peak(f, 3 / f, 21.0))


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


def test_sensitivity_lists_the_rows_that_notice_a_parameter():
    """Yanou's rows under a 5 % change of the plant of eq 41: the printed coefficients notice it, the identities
    (s(1) = 1, N(1)K(1) = 1) cannot."""
    from mpcgen.app.reproduce.sensitivity import markdown, sensitivity

    rows = sensitivity(documents=("yanou",))
    def row(source, start):
        return next(r for r in rows if r["source"] == source and r["quantity"].startswith(start))

    assert set(row("Yanou et al. eq 42", "u = Kw w")["noticed_by"]) == {"a", "b"}
    assert row("Yanou et al. eq 16", "s(1)")["noticed_by"] == []
    assert row("Yanou et al. eqs 10, 43", "steady gain")["noticed_by"] == []
    text = markdown(rows)
    assert "**nothing**" in text and "rows notice at least one parameter" in text


def test_committed_sensitivity_covers_every_row(report):
    rows = json.loads(report[0].stdout)
    committed = json.loads((ROOT / "generated" / "reproduce" / "sensitivity.json").read_text())
    key = {(r["source"], r["quantity"], r["reading"]) for r in committed}
    assert key == {(c["source"], c["quantity"], c["reading"]) for c in rows
                   if not c["source"].startswith("Kosaka")}


def test_sensitivity_needs_out():
    from mpcgen.cli import cli

    res = CliRunner().invoke(cli, ["reproduce", "--sensitivity"])
    assert res.exit_code == 2 and "--out" in res.output


def test_the_readme_quotes_the_committed_sensitivity():
    line = next(l for l in (ROOT / "generated" / "reproduce" / "sensitivity.md").read_text().splitlines()
                if "rows notice at least one parameter" in l)
    assert " ".join(line.split()) in " ".join((ROOT / "README.md").read_text().split())
