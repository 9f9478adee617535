"""Studies: sweep expansion, errors, local and Dask runs giving identical results, the report."""

import csv
import json
import subprocess
import sys
import textwrap

import pytest

from conftest import ROOT
from mpcgen.app.study import StudyError, expand_runs, load_study, run_study, write_study_outputs

SMALL = f"""
name = "small"
description = "a small sweep for the tests"
base = "{ROOT / 'problems' / 'tank_ogpc_constrained.toml'}"
steps = 150

[sweep]
mode = "grid"
fields = {{ "constraints.u_max" = [0.6, 1.0], "controller.limit_handling" = ["qp", "clip"] }}

[monte_carlo]
seeds = 2

[report]
metrics = ["iae", "overshoot_pct"]
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_grid_expansion(tmp_path):
    study, *_ = load_study(write(tmp_path, SMALL))
    runs = expand_runs(study)
    assert len(runs) == 2 * 2 * 2
    assert runs[0]["overrides"] == {"constraints.u_max": 0.6, "controller.limit_handling": "qp"}
    assert [r["seed"] for r in runs[:2]] == [0, 1]


def test_local_and_dask_give_identical_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    path = write(tmp_path, SMALL)
    _, local = run_study(path, workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        _, remote = run_study(path, client=client)
    assert json.dumps([r["metrics"] for r in local]) == json.dumps([r["metrics"] for r in remote])  # NaN-safe
    assert [r["u"] for r in local] == [r["u"] for r in remote]


def test_report_and_csv(tmp_path):
    path = write(tmp_path, SMALL)
    study, runs = run_study(path, workers=1)
    out = write_study_outputs(study, runs, tmp_path / "out")
    report = (out / "report.md").read_text()
    assert "## Which setting won" in report and "**iae**" in report and "![" in report
    rows = list(csv.reader((out / "runs.csv").read_text().splitlines()))
    assert len(rows) == 1 + 8 and rows[0][:7] == ["index", "setting", "seed", "constraints.u_max",
                                                  "constraints.u_max label", "controller.limit_handling",
                                                  "controller.limit_handling label"]
    assert rows[1][3:7] == ["0.6", "u_max=0.6", "qp", "limit_handling=qp"]        # the value and its label
    assert "iae [V s]" in rows[0] and "iae_y [V s]" in rows[0] and "u_at_max_pct_u [%]" in rows[0]
    assert (out / "responses_0.png").read_bytes()[:4] == b"\x89PNG"
    # the QP beats plain saturation on IAE at the tight limit
    iae = {(r["labels"]["constraints.u_max"], r["labels"]["controller.limit_handling"]): r["metrics"]["iae"]
           for r in runs if r["seed"] == 0}
    assert iae[("u_max=0.6", "limit_handling=qp")] < iae[("u_max=0.6", "limit_handling=clip")]


BAD = [
    ("no_base", SMALL.replace("base = ", "bse = "), "bse: unknown key", "did you mean 'base'?"),
    ("missing_base_file", SMALL.replace("tank_ogpc_constrained.toml", "nope.toml"), "base: problem file", None),
    ("bad_mode", SMALL.replace('mode = "grid"', 'mode = "random"'), "sweep.mode", None),
    ("list_lengths", SMALL.replace('mode = "grid"', 'mode = "list"'), None, None),
    ("bad_metric", SMALL.replace('"overshoot_pct"]', '"overshoot"]'), "unknown metric 'overshoot'", None),
]


@pytest.mark.parametrize("case, text, fragment, extra", BAD, ids=[b[0] for b in BAD])
def test_bad_study_files(tmp_path, case, text, fragment, extra):
    path = write(tmp_path, text)
    if case == "list_lengths":
        study, *_ = load_study(path)      # equal lengths (2 and 2): accepted
        assert len(expand_runs(study)) == 2 * 2
        return
    with pytest.raises(StudyError) as info:
        load_study(path)
    assert str(path) in str(info.value) and fragment in str(info.value)
    if extra:
        assert extra in str(info.value)


def test_bad_override_names_the_run(tmp_path):
    path = write(tmp_path, SMALL.replace('"controller.limit_handling" = ["qp", "clip"]',
                                         '"controller.limit_handling" = ["qp", "magic"]'))
    with pytest.raises(StudyError, match="limit_handling=magic"):
        run_study(path, workers=1)


def test_cli_study_json(tmp_path):
    path = write(tmp_path, SMALL)
    r = subprocess.run([sys.executable, "-m", "mpcgen", "study", str(path), "--out", str(tmp_path / "o"),
                        "--workers", "2", "--json"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert len(out) == 8 and set(out[0]) == {"index", "setting", "seed", "overrides", "metrics", "outputs", "inputs"}
    assert out[0]["outputs"]["y"]["iae"] == out[0]["metrics"]["iae"] and "u_at_max_pct" in out[0]["inputs"]["u"]
    assert (tmp_path / "o" / "report.md").exists()


def test_shipped_studies_load():
    for p in (ROOT / "problems" / "studies").glob("*.toml"):
        study, *_ = load_study(p)
        assert expand_runs(study)


FAILING = f"""
name = "fails"
description = "a hard output band the tank cannot hold from its start"
base = "{ROOT / 'problems' / 'tank_ogpc_constrained.toml'}"
steps = 150

[sweep]
mode = "list"
fields = {{ "constraints" = [{{ u_min = -0.5, u_max = 0.8, y_min = 0.2, y_max = 0.3, softening = "hard" }},
                             {{ u_min = -0.5, u_max = 0.8 }}] }}

[report]
metrics = ["iae"]
"""


def test_qp_failures_are_counted_in_runs_csv_and_reported(tmp_path):
    """A run whose QPs are infeasible says so: per run in runs.csv (qp_failures, the statuses), per setting in
    report.md; a study without failures has no such section and zeros in the column."""
    study, runs = run_study(write(tmp_path, FAILING), workers=1)
    out = write_study_outputs(study, runs, tmp_path / "out")
    rows = list(csv.DictReader((out / "runs.csv").read_text().splitlines()))
    failures = [int(r["qp_failures"]) for r in rows]
    assert failures[0] > 0 and failures[1] == 0
    assert rows[0]["qp_failure_statuses"] == f"infeasible {failures[0]}" and rows[1]["qp_failure_statuses"] == ""
    report = (out / "report.md").read_text()
    assert "## QP failures" in report
    assert f"`{rows[0]['setting']}`: {failures[0]} of 150 samples over 1 run(s) (infeasible: {failures[0]})" in report
    assert f"`{rows[1]['setting']}`:" not in report.split("## QP failures")[1].split("##")[0]
    ok_study, ok_runs = run_study(write(tmp_path, SMALL.replace("seeds = 2", "seeds = 1"), "ok.toml"), workers=1)
    ok = write_study_outputs(ok_study, ok_runs, tmp_path / "ok")
    assert {r["qp_failures"] for r in csv.DictReader((ok / "runs.csv").read_text().splitlines())} == {"0"}
    assert "## QP failures" not in (ok / "report.md").read_text()
