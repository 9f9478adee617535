"""The figures of study reports: ``[report] extra``, the overlaid responses and the input activity.

Each extra figure is written and referenced in report.md, and the numbers its
sentence quotes are checked against an independent computation: the
stabilising lambda range against eigenvalues of A - BF built here from the
prediction matrices, the noise gain at Nyquist against a closed loop driven by
(-1)^k noise, s(alpha) against eq 16 by hand, the RLS estimates against batch
least squares, the PSD peak against the resonance of the continuous closed loop.
"""

import json
import textwrap
import tomllib

import numpy as np
import pytest

from conftest import ROOT
from mpcgen.app.study import StudyError, load_study, run_study, write_study_outputs

PROBLEMS = ROOT / "problems"


def study_file(tmp_path, base, fields, extra, steps=None, mode="grid", name="t"):
    """A study file swept over ``fields`` (TOML inline values as text) with ``report.extra``."""
    lines = [f'name = "{name}"', f'base = "{PROBLEMS / base}"']
    if steps:
        lines.append(f"steps = {steps}")
    lines += ["", "[sweep]", f'mode = "{mode}"', "", "[sweep.fields]"]
    lines += [f'"{k}" = {v}' for k, v in fields.items()]
    lines += ["", "[report]", 'metrics = ["iae"]', f"extra = {json.dumps(extra)}"]
    p = tmp_path / f"{name}.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def run_and_write(path, out):
    study, runs = run_study(path, workers=1)
    write_study_outputs(study, runs, out)
    return study, runs, (out / "report.md").read_text(), json.loads((out / "figures.json").read_text())


def assert_figure(out, report, name):
    png = out / f"{name}.png"
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 5_000
    assert f"]({name}.png)" in report


# --------------------------------------------------------------------------------------------- errors

def test_unknown_extra_names_the_file_key_and_choices(tmp_path):
    path = study_file(tmp_path, "tank_ogpc.toml", {"controller.lam": "[0.1]"}, ["pole_locus"])
    with pytest.raises(StudyError) as info:
        load_study(path)
    msg = str(info.value)
    assert str(path) in msg and "report.extra" in msg and "unknown figure 'pole_locus'" in msg
    assert "pole_loci, gain_characteristics, strong_stability, parameter_estimates, spectra" in msg
    assert "did you mean 'pole_loci'?" in msg


def test_repeated_extra_is_an_error(tmp_path):
    path = study_file(tmp_path, "tank_ogpc.toml", {"controller.lam": "[0.1]"}, ["spectra", "spectra"])
    with pytest.raises(StudyError, match="report.extra: each figure may be named once"):
        load_study(path)


def test_extra_that_no_setting_can_give(tmp_path):
    path = study_file(tmp_path, "tank_ogpc.toml", {"controller.lam": "[0.1]"}, ["strong_stability"], steps=20)
    study, runs = run_study(path, workers=1)
    with pytest.raises(StudyError) as info:
        write_study_outputs(study, runs, tmp_path / "out")
    msg = str(info.value)
    assert str(path) in msg and "report.extra: 'strong_stability' needs a setting with a strong or stc" in msg
    assert "the settings have ogpc" in msg
    assert not (tmp_path / "out" / "report.md").exists()


# --------------------------------------------------------------------------------------------- Kobayashi et al. 1999

def own_feedback_gain(A, B, C, N, lam):
    """F of Kobayashi et al. 1999 eq 24 from G1, G2 built here (SISO): the first row of (G1'G1 + lam I)^-1 G1'G2."""
    d = next(j for j in range(1, N + 1) if abs((C @ np.linalg.matrix_power(A, j - 1) @ B).item()) > 1e-14)
    L = N - d + 1
    markov = [(C @ np.linalg.matrix_power(A, k) @ B).item() for k in range(N)]
    G1 = np.array([[markov[d - 1 + i - j] if i >= j else 0.0 for j in range(L)] for i in range(L)])
    G2 = np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(d, N + 1)])
    return (np.linalg.solve(G1.T @ G1 + lam * np.eye(L), G1.T @ G2))[0]


def test_pole_loci_stabilising_range_of_an_unstable_tank(tmp_path):
    """With an unstable lower tank (a11 > 0) lambda has an upper limit (Kobayashi et al. 1999, section 2.2)."""
    path = study_file(tmp_path, "tank_ogpc.toml", {"model.params.a11": "[0.01]"}, ["pole_loci"], steps=40)
    _, runs, report, figs = run_and_write(path, tmp_path / "out")
    assert_figure(tmp_path / "out", report, "pole_loci")
    import mpcgen

    sd = mpcgen.load_model(ROOT / "models" / "two_tank.py", a11=0.01).linearize().discretize(2.0)
    pl = figs["pole_loci"]
    (rng,) = pl["stable_ranges"]
    assert rng["low"] is None and rng["high"] is not None           # stable down to the smallest swept lambda
    lim = rng["high"]

    def radius(lam):
        F = own_feedback_gain(sd.A, sd.B, sd.C, 30, lam)
        return np.max(np.abs(np.linalg.eigvals(sd.A - np.outer(sd.B, F))))

    assert radius(lim * (1 - 1e-3)) < 1 < radius(lim * (1 + 1e-3))
    assert radius(1e-12) < 1
    assert f"≤ λ ≤ {lim:.4g}" in report
    design = np.array([complex(*z) for z in pl["design_poles"]])
    F = own_feedback_gain(sd.A, sd.B, sd.C, 30, 0.1)
    np.testing.assert_allclose(np.sort_complex(design), np.sort_complex(np.linalg.eigvals(sd.A - np.outer(sd.B, F))),
                               atol=1e-10)


def test_gain_characteristics_nyquist_gain_against_a_closed_loop(tmp_path):
    """The noise-to-input gain at pi/Ts equals |u| / |n| of the loop driven by n(k) = eps (-1)^k."""
    from mpcgen.control import ClarkeGPC, OptimalGPC
    import mpcgen

    ctrls = ('[{ type = "ogpc", N = 30, lam = 0.1, xi = 0.5, observer = "kalman" }, '
             '{ type = "clarke", N1 = 1, N2 = 30, Nu = 30, lam = 25.0 }]')
    path = study_file(tmp_path, "tank_ogpc.toml", {"controller": ctrls}, ["gain_characteristics"], steps=40,
                      mode="list")
    _, runs, report, figs = run_and_write(path, tmp_path / "out")
    assert_figure(tmp_path / "out", report, "gain_characteristics")
    got = {s: v["noise_nyquist_db"] for s, v in figs["gain_characteristics"]["settings"].items()}
    sd = mpcgen.load_model(ROOT / "models" / "two_tank.py").linearize().discretize(2.0)
    eps, T = 1e-3, 4000

    def nyquist_gain(step):
        x, us = np.zeros(2), []
        for k in range(T):
            u = float(np.atleast_1d(step((sd.C @ x)[0] + eps * (-1) ** k))[0])
            x = sd.A @ x + sd.B[:, 0] * u
            us.append(u)
        sign = (-1.0) ** np.arange(T)
        a1, a2 = np.mean(np.array(us[-400:-200]) * sign[-400:-200]), np.mean(np.array(us[-200:]) * sign[-200:])
        assert abs(a1 - a2) < 1e-9 * abs(a2)                           # settled
        return 20 * np.log10(abs(a2) / eps)

    g = OptimalGPC(sd, 30, 0.1, xi=0.5, observer="kalman")
    g.reset()
    c = ClarkeGPC.from_lti(sd, 1, 30, 30, 25.0)
    c.reset()
    ogpc_db = nyquist_gain(lambda y: g.step(np.array([y]), 0.0))
    clarke_db = nyquist_gain(lambda y: c.step(y, np.zeros(31)))   # the window r(t) .. r(t+N2)
    labels = list(got)
    assert got[labels[0]] == pytest.approx(ogpc_db, abs=1e-3)
    assert got[labels[1]] == pytest.approx(clarke_db, abs=1e-3)
    assert f"{ogpc_db:.1f} dB (`{labels[0]}`)" in report
    assert f"`{labels[1]}` passes the most measurement noise" in report    # Clarke's is the noisier input


# --------------------------------------------------------------------------------------------- Yanou et al.

def test_strong_stability_levels_and_estimates(tmp_path):
    fields = {"controller.type": '["strong", "strong", "stc"]', "controller.alpha": "[0.3, 1.0, 1.0]",
              "simulation.setpoint": '[{ type = "constant", value = 1.0 }, { type = "constant", value = 1.0 }, '
                                     '{ type = "square", amplitude = 1.0, period = 200 }]',
              "simulation.feedback_cut": "[100, 100, 100]", "simulation.process_noise_std": "[0.0, 0.0, 0.1]"}
    path = study_file(tmp_path, "first_order_gpc.toml", fields, ["strong_stability", "parameter_estimates"],
                      steps=400, mode="list")
    _, runs, report, figs = run_and_write(path, tmp_path / "out")
    assert_figure(tmp_path / "out", report, "strong_stability")
    assert_figure(tmp_path / "out", report, "parameter_estimates")
    # eq 16 by hand: GPC N1 = N2 = Nu = 1 on y(t+1) = 0.9 y + 0.8 u: Ky = a b / (b^2 + lam), T(1) = 1 - (a - b Ky)
    a, b, lam = 0.9, 0.8, 10.0
    ky = a * b / (b * b + lam)
    T1 = 1 - (a - b * ky)

    def s(alpha):
        return T1 / (alpha * ky * b + (1 - a))

    per = figs["strong_stability"]["settings"]
    strong = [v for v in per.values() if v["type"] == "strong"]
    assert [v["alpha"] for v in strong] == [0.3, 1.0]
    for v in strong:
        assert v["s"] == pytest.approx(s(v["alpha"]), abs=1e-12)
        assert v["level"] == pytest.approx(s(v["alpha"]), abs=1e-5)          # no noise: the settled output
    assert f"s(0.3) = {s(0.3):.4g}" in report and "Only α = 1" in report
    # the recorded estimates are the regularised batch least-squares solution of the run's own data (eqs 55-59)
    (stc,) = [r for r in runs if "estimates" in r]
    y, u = np.array(stc["y"][0]), np.array(stc["u"][0])
    theta0, P0inv = 0.8 * np.array([-0.9, 0.8]), np.eye(2) / 10.0
    psi = np.column_stack([-y[:-1], u[:-1]])
    theta = np.linalg.solve(P0inv + psi.T @ psi, P0inv @ theta0 + psi.T @ y[1:])
    final = figs["parameter_estimates"]["settings"][stc["setting"]]["final"]
    np.testing.assert_allclose(final, theta, atol=1e-9)
    np.testing.assert_allclose(stc["estimates"][-1], theta, atol=1e-9)
    assert figs["parameter_estimates"]["truth"] == pytest.approx([-0.9, 0.8])


# --------------------------------------------------------------------------------------------- Hasegawa et al. 2004

def test_spectra_peak_at_the_closed_loop_resonance(tmp_path):
    """Random frame motion on the linear plate: the plate PSD peaks where the closed loop resonates."""
    from mpcgen.app.problem import build, load_problem

    path = study_file(tmp_path, "maglev_pd_random.toml",
                      {"controller.use": '["No1", "No2"]', "simulation.plant": '["linear"]'}, ["spectra"])
    _, runs, report, figs = run_and_write(path, tmp_path / "out")
    assert_figure(tmp_path / "out", report, "spectra")
    per = figs["spectra"]["settings"]
    problem = load_problem(PROBLEMS / "maglev_pd_random.toml")
    ppath = problem.path
    for use in ("No1", "No2"):
        (v,) = [v for s, v in per.items() if use in s]
        c = problem.controller.model_copy(update={"use": use})
        built = build(problem.model_copy(update={"controller": c}), ppath)
        L, K = built.linear, built.controller.K
        Acl = L.A - L.B @ K
        # the frame-to-plate response (w_f and its rate) of the continuous closed loop, and its poles
        f = np.linspace(5.0, 50.0, 9001)
        mag = [abs((L.C @ np.linalg.solve(2j * np.pi * fk * np.eye(3) - Acl, L.E @ [1.0, 2j * np.pi * fk]))[0])
               for fk in f]
        f_peak = f[int(np.argmax(mag))]
        pole = max(np.linalg.eigvals(Acl), key=lambda p: p.imag)
        assert v["peak_hz"] == pytest.approx(f_peak, abs=v["resolution_hz"])
        assert v["resonance"]["f_n"] == pytest.approx(abs(pole) / (2 * np.pi), rel=0.01)
        assert f"peaks at {v['peak_hz']:.3g} Hz" in report
    ratio = {use: v["std_ratio"] for use in ("No1", "No2") for s, v in per.items() if use in s}
    assert ratio["No2"] == pytest.approx(0.25, rel=0.1)                 # Hasegawa et al. 2004, Table 2: 25 %
    assert ratio["No2"] < ratio["No1"] and "`use=No2` isolates the excitation best" in report


# --------------------------------------------------------------------------------------------- every study

def test_single_field_sweeps_overlay_all_settings_and_activity(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(textwrap.dedent(f"""
        name = "s"
        base = "{PROBLEMS / 'tank_ogpc_constrained.toml'}"
        steps = 120
        [sweep]
        fields = {{ "controller.limit_handling" = ["qp", "clip"] }}
        [report]
        metrics = ["iae"]
    """))
    study, runs = run_study(p, workers=1)
    out = write_study_outputs(study, runs, tmp_path / "out")
    report = (out / "report.md").read_text()
    assert "![all settings](responses_0.png)" in report and not (out / "responses_1.png").exists()
    assert "## Input and constraint activity" in report and "](activity.png)" in report
    assert (out / "activity.png").read_bytes()[:4] == b"\x89PNG" and not (out / "figures.json").exists()
    for r in runs:                                   # 0 <= u <= 0.8: the shares quoted in the table
        u = np.array(r["u"][0])
        assert r["bounds"]["u"] == [[0.0, 0.8]]
        assert r["activity"]["u_at_max_pct"] == pytest.approx(100 * np.mean(u >= 0.8 - 1e-3 * 0.8))
        assert r["inputs"]["u"]["u_at_max_pct"] == r["activity"]["u_at_max_pct"]
        assert r["activity"]["sum_abs_du"] == pytest.approx(np.abs(np.diff(u)).sum())
    clip = next(r for r in runs if r["labels"]["controller.limit_handling"] == "limit_handling=clip")
    assert f"| limit_handling=clip | {clip['activity']['u_at_max_pct']:.4g} |" in report


@pytest.mark.parametrize("toml", sorted((PROBLEMS / "studies").glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_reports_show_their_figures(toml):
    """The committed outputs hold every figure the study file asks for, referenced from report.md."""
    study = tomllib.loads(toml.read_text())
    out = ROOT / "generated" / "studies" / study["name"]
    report = (out / "report.md").read_text()
    for name in study.get("report", {}).get("extra", []) + ["activity", "responses_0"]:
        assert (out / f"{name}.png").is_file() and f"]({name}.png)" in report, name
    if study.get("report", {}).get("extra"):
        assert set(json.loads((out / "figures.json").read_text())) == set(study["report"]["extra"])


# ------------------------------------------------------------------------------ metric bar charts

def test_metric_bars_mark_missing_values_and_keep_the_legend_outside(tmp_path, monkeypatch):
    """A run too short to settle has no settling time: its bar is a hatched stub tagged n/s at the baseline
    (the axis label says what n/s means), and the legend of a chart with several series sits beside the axes."""
    import mpcgen.app.plots as plots

    figures = {}

    def keep(fig, path, dpi=110):
        fig.canvas.draw()
        figures[path.name] = fig

    monkeypatch.setattr(plots, "save_figure", keep)
    path = tmp_path / "short.toml"
    path.write_text(f'name = "short_run"\nbase = "{PROBLEMS / "quadruple_tank_ogpc.toml"}"\nsteps = 12\n'
                    '[sweep]\nmode = "grid"\n[sweep.fields]\n"controller.lam" = [0.01, 1.0]\n'
                    '[report]\nmetrics = ["settling_time", "iae"]\n')
    study, runs = run_study(path, workers=1)
    write_study_outputs(study, runs, tmp_path / "out")
    fig = figures["metric_settling_time.png"]
    ax = fig.axes[0]
    missing = sum(1 for r in runs for v in r["outputs"].values() if v["settling_time"] is None
                  or not np.isfinite(v["settling_time"]))
    assert missing > 0
    tags = [t for t in ax.texts if t.get_text() == "n/s"]
    assert len(tags) >= missing and "n/s: did not settle" in ax.get_xlabel()
    for t in tags:                                        # at the baseline, inside the axes
        assert 0 <= t.get_position()[0] < 0.1 * max(ax.get_xlim())
    for name in ("metric_settling_time.png", "metric_iae.png"):
        fig = figures[name]
        ax = fig.axes[0]
        legend = ax.get_legend()
        assert legend is not None and len(legend.get_texts()) == 3        # y1, y2 and the aggregate
        assert legend.get_window_extent().x0 >= ax.get_window_extent().x1, name
