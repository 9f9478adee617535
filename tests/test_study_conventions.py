"""Studies in the absolute frame: bounds shifted by the operating point, activity per input, MIMO columns, units.

The plants here run at non-zero operating inputs (the quadruple tank's pumps
at 3 V, the CSTR's coolant at 300 K): with absolute values compared against
deviation bounds every run was "at its upper bound" (the defect of the issue).
"""

import csv
import textwrap

import numpy as np
import pytest

from conftest import ROOT
from mpcgen.app.study import expand_runs, load_study, run_study, setting_names, write_study_outputs
from mpcgen.app.study.report import _ranking_sentence

PROBLEMS = ROOT / "problems"


def study(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


@pytest.fixture(scope="module")
def quad(tmp_path_factory):
    """The quadruple tank's lambda sweep on the LINEAR plant (operating input 3 V), through the pump disturbance."""
    tmp = tmp_path_factory.mktemp("quad")
    p = study(tmp, f"""
        name = "quad"
        base = "{PROBLEMS / 'quadruple_tank_ogpc.toml'}"
        steps = 140
        [sweep]
        fields = {{ "controller.lam" = [0.01, 1.0], "simulation.plant" = ["linear"] }}
        labels = {{ "controller.lam" = ["lambda 0.01", "lambda 1"] }}
        [report]
        metrics = ["iae", "settling_time", "u_range"]
    """)
    st, runs = run_study(p, workers=1)
    out = write_study_outputs(st, runs, tmp / "out")
    return st, runs, out


def test_bounds_and_activity_of_a_plant_at_3_volts(quad):
    _, runs, out = quad
    for r in runs:
        assert r["op"]["u"] == pytest.approx([3.0, 3.0])
        assert r["bounds"]["u"] == [[1.5, 4.0], [1.5, 4.0]]          # 3 V - 1.5 V, 3 V + 1 V
        assert r["bounds"]["y"][1] == [None, pytest.approx(r["op"]["y"][1] + 0.5)]
        for j, name in enumerate(r["names"]["u"]):
            u = np.array(r["u"][j])
            assert 1.5 - 1e-9 <= u.min() and u.max() <= 4.0 + 1e-9
            act = r["inputs"][name]
            assert act["u_at_max_pct"] == pytest.approx(100 * np.mean(u >= 4.0 - 2.5e-3))
            assert act["u_at_min_pct"] == pytest.approx(100 * np.mean(u <= 1.5 + 2.5e-3))
            assert act["u_at_max_pct"] < 5                            # not "at the upper bound 100 %"
            assert act["sum_abs_du"] == pytest.approx(np.abs(np.diff(u)).sum())
        assert r["activity"]["u_at_bound_pct"] == max(a["u_at_bound_pct"] for a in r["inputs"].values())
    low = next(r for r in runs if r["labels"]["controller.lam"] == "lambda 0.01")
    assert low["inputs"]["v1"]["u_at_max_pct"] > 0 and low["inputs"]["v2"]["u_at_max_pct"] == 0
    report = (out / "report.md").read_text()
    activity = report.split("## Input and constraint activity")[1]
    row = next(line for line in activity.splitlines() if line.startswith(f"| {low['setting'].replace('|', chr(92) + '|')} |"))
    assert row.split(" | ")[1] == f"{low['inputs']['v1']['u_at_max_pct']:.4g}"       # v1 at its upper bound
    assert "v1 at upper bound (%)" in report and "v2 at upper bound (%)" in report


def test_mimo_report_has_a_column_per_channel_and_the_aggregate(quad):
    _, runs, out = quad
    report = (out / "report.md").read_text()
    assert "| iae y1 [V s] | iae y2 [V s] | iae (sum) [V s] |" in report
    assert "iae: the sum over the outputs" in report
    assert "per channel, y1: `lambda 0.01 | plant=linear`" in report   # the winner of each output
    for r in runs:
        assert r["metrics"]["iae"] == pytest.approx(r["outputs"]["y1"]["iae"] + r["outputs"]["y2"]["iae"])
        assert r["outputs"]["y2"]["abs_offset"] > 0.09                # held at its soft limit below 0.6 V
    rows = list(csv.reader((out / "runs.csv").read_text().splitlines()))
    head = rows[0]
    for col in ("controller.lam", "controller.lam label", "iae [V s]", "iae_y1 [V s]", "iae_y2 [V s]",
                "offset_y2 [V]", "u_at_max_pct_v1 [%]", "u_at_max_pct_v2 [%]", "settling_time_y1 [s]"):
        assert col in head, col
    first = dict(zip(head, rows[1]))
    assert first["controller.lam"] == "0.01" and first["controller.lam label"] == "lambda 0.01"
    assert float(first["offset_y2 [V]"]) == pytest.approx(runs[0]["outputs"]["y2"]["offset"])


def test_mimo_responses_draw_every_channel_with_its_absolute_bounds(quad, tmp_path, monkeypatch):
    import mpcgen.app.plots as plots

    st, runs, _ = quad
    figs = []
    real = plots.plot_responses

    def keep(*args, **kwargs):
        kwargs["path"] = None
        fig = real(*args, **kwargs)
        figs.append(fig)

    monkeypatch.setattr(plots, "plot_responses", lambda traces, title="", path=None, **kw: keep(traces, title, **kw))
    write_study_outputs(st, runs, tmp_path / "o")
    (fig,) = figs
    axes = fig.axes
    assert [a.get_ylabel() for a in axes] == ["y1 [V]", "y2 [V]", "v1 [V]", "v2 [V]"]
    assert axes[-1].get_xlabel() == "time [s]"
    for ax in axes[2:]:
        levels = sorted({float(line.get_ydata()[0]) for line in ax.get_lines()
                         if line.get_linestyle() == ":" and len(line.get_ydata()) == 2})
        assert levels == pytest.approx([1.5, 4.0])                   # on the 3 V axis, not at -1.5 / +1 V
    y2max = {float(line.get_ydata()[0]) for line in axes[1].get_lines() if line.get_linestyle() == ":"
             and len(line.get_ydata()) == 2}
    assert sorted(y2max) == pytest.approx([runs[0]["op"]["y"][1] + 0.5])


def test_cstr_coolant_study_in_minutes_and_kelvin(tmp_path):
    """The CSTR at Tc = 300 K: a +-8 K box is [292, 308] K; the coolant touches it only briefly."""
    p = study(tmp_path, f"""
        name = "cstr"
        base = "{PROBLEMS / 'cstr_ogpc.toml'}"
        steps = 80
        [sweep]
        fields = {{ "constraints.u_max" = [8.0, 12.0], "constraints.u_min" = [-8.0, -12.0] }}
        mode = "list"
        [report]
        metrics = ["iae", "settling_time"]
    """)
    st, runs = run_study(p, workers=1)
    out = write_study_outputs(st, runs, tmp_path / "out")
    r8 = runs[0]
    tc = r8["op"]["u"][0]
    assert tc == pytest.approx(300.0017, abs=1e-4)
    assert r8["bounds"]["u"] == [[pytest.approx(tc - 8), pytest.approx(tc + 8)]]
    u = np.array(r8["u"][0])
    assert r8["inputs"]["Tc"]["u_at_min_pct"] == pytest.approx(100 * np.mean(u <= tc - 8 + 16e-3))
    assert r8["inputs"]["Tc"]["u_at_max_pct"] == 0.0
    assert runs[1]["activity"]["u_at_bound_pct"] == 0.0
    report = (out / "report.md").read_text()
    assert "Times are in min" in report and "| iae [K min] | settling_time [min] |" in report
    # with the disturbance-consistent QP rows the coolant stays inside +-8 K too (README, cstr_ogpc)
    assert "The input sits at a bound for 0 % of the samples with every setting." in report
    head = (out / "runs.csv").read_text().splitlines()[0]
    assert "settling_time [min]" in head and "u_min_Tc [K]" in head


def test_activity_sentence_never_names_one_setting_as_most_and_least():
    same = _ranking_sentence({"a": 100.0, "b": 100.0}, ("sits longest with", "least with", "sits at a bound for"),
                             lambda v: f"{v:g} %")
    assert same == "sits at a bound for 100 % with every setting."
    one = _ranking_sentence({"a": 3.0}, ("longest with", "least with", "sits for"), lambda v: f"{v:g} %")
    assert one == "sits for 3 %."
    tied = _ranking_sentence({"a": 5.0, "b": 5.0, "c": 1.0}, ("longest with", "least with", "for"), str)
    assert tied == "longest with `a`, `b` (5.0) and least with `c` (1.0)."


def test_settings_keep_the_order_of_the_study_file():
    st, *_ = load_study(PROBLEMS / "studies" / "cstr_coolant_range.toml")
    assert setting_names(expand_runs(st)) == ["Tc +-4 K", "Tc +-6 K", "Tc +-8 K", "Tc +-12 K"]   # not sorted
