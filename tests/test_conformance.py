"""The conformance matrix (issue 22): plant classes x controller kinds x features.

Every combination is built through the problem-file route a user takes (a model file and a problem
file in a scratch folder, ``load_problem``, ``build``, ``run_problem``).  It is either refused in one
line (an ``MpcgenError`` whose message has no line break: nothing else may escape), or these
invariants hold on the linear plant:

(b) a bound the unbounded closed loop never reaches leaves it unchanged (to 1e-9 of the signal's
    range), for input bounds and soft and hard output bounds;
(c) a kind that promises offset-free tracking reaches the set point after a constant input
    disturbance when its steady state lies inside the bounds (|e| < 1e-6 of the step at the end);
(d) a nominal loop whose simulated output diverges has a nominal pole outside the unit circle
    (``Controller.nominal_poles``), which is what ``gains``, ``simulate`` and ``generate`` warn about.

(a) no set point is silently ignored: every accepted kind moves each output at least half way to its
    set point;

C against Python in closed loop (e) and the glitch recovery (f) are held per kind and plant class by
``test_verify_closed_loop.py``, ``test_glitch_recovery.py`` and ``test_delay.py``.  The outcome of
every combination is the README's table (``test_the_readme_table_is_the_matrix``).
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from conftest import ROOT
from mpcgen.errors import MpcgenError

#: Plant classes: (model file text, Ts, the set-point step of each output, the input disturbance).
PLANTS = {
    "stable": ("""
        b = ModelBuilder("stable", time="continuous")
        x1, x2, u = b.state("x1"), b.state("x2"), b.input("u")
        b.dynamics(x1=-x1 + u, x2=x1 - 0.5 * x2)
        b.output("y", x2)
        b.operating_point(fixed={"u": 0.0}, solve={"x1": 0.0, "x2": 0.0})
        """, 0.5, [1.0], [0.1]),
    "integrating": ("""
        b = ModelBuilder("integrating", time="continuous")
        x1, x2, u = b.state("x1"), b.state("x2"), b.input("u")
        b.dynamics(x1=x2, x2=-x2 + u)
        b.output("y", x1)
        b.operating_point(fixed={"u": 0.0, "x1": 0.0}, solve={"x2": 0.0})
        """, 0.5, [1.0], [0.05]),
    "unstable": ("""
        b = ModelBuilder("unstable", time="continuous")
        x1, x2, u = b.state("x1"), b.state("x2"), b.input("u")
        b.dynamics(x1=x2, x2=0.5 * x1 - 0.2 * x2 + u)
        b.output("y", x1)
        b.operating_point(fixed={"u": 0.0}, solve={"x1": 0.0, "x2": 0.0})
        """, 0.2, [0.5], [0.05]),
    "non-minimum phase": ("""
        b = ModelBuilder("nmp", time="continuous")
        x1, x2, u = b.state("x1"), b.state("x2"), b.input("u")
        b.dynamics(x1=-x1 + u, x2=-2 * x2 + u)
        b.output("y", 2 * x1 - 3 * x2)
        b.operating_point(fixed={"u": 0.0}, solve={"x1": 0.0, "x2": 0.0})
        """, 0.5, [1.0], [0.1]),
    "dead time": ("""
        b = ModelBuilder("deadtime", time="continuous")
        x, u = b.state("x"), b.input("u")
        b.dynamics(x=(-x + 2 * b.delay(u, 2.0)) / 3.0)
        b.output("y", x)
        b.operating_point(fixed={"u": 0.0}, solve={"x": 0.0})
        """, 1.0, [1.0], [0.1]),
    "MIMO 2x2": ("""
        b = ModelBuilder("mimo", time="continuous")
        x1, x2, u1, u2 = b.state("x1"), b.state("x2"), b.input("u1"), b.input("u2")
        b.dynamics(x1=-x1 + u1 + 0.4 * u2, x2=-0.5 * x2 + 0.3 * u1 + u2)
        b.output("y1", x1)
        b.output("y2", x2)
        b.operating_point(fixed={"u1": 0.0, "u2": 0.0}, solve={"x1": 0.0, "x2": 0.0})
        """, 0.5, [1.0, -0.5], [0.1, 0.0]),
    "nu > ny": ("""
        b = ModelBuilder("fat", time="continuous")
        x, u1, u2 = b.state("x"), b.input("u1"), b.input("u2")
        b.dynamics(x=-x + u1 + 0.5 * u2)
        b.output("y", x)
        b.operating_point(fixed={"u1": 0.0, "u2": 0.0}, solve={"x": 0.0})
        """, 0.5, [1.0], [0.1, 0.0]),
    "badly scaled": ("""
        b = ModelBuilder("tank_far", time="continuous")
        h, T = b.state("h", unit="m"), b.state("T", unit="K")
        q, P = b.input("q", unit="m^3/s"), b.input("P", unit="kW")
        A, Tin, rho_c = 2.0, 343.0, 4.18e3
        qout = 2e-3 * h ** 0.5
        b.dynamics(h=(q - qout) / A, T=(q * (Tin - T) + P / rho_c) / (A * h))
        b.output("h", h, unit="m")
        b.output("T", T, unit="K")
        b.operating_point(fixed={"h": 1.0, "T": 353.0}, solve={"q": 2e-3, "P": 80.0})
        """, 100.0, [0.1, 1.0], [2e-4, 0.0]),
}

#: Controller kinds: (the [controller] table, offset-free by promise).
KINDS = {
    "ogpc": ("type = 'ogpc'\nN = 20\nlam = 0.1\nxi = 0.5", True),
    "ogpc kalman": ("type = 'ogpc'\nN = 20\nlam = 0.1\nxi = 0.5\nobserver = 'kalman'", True),
    "clarke": ("type = 'clarke'\nN2 = 20\nNu = 5\nlam = 1.0", True),
    "strong": ("type = 'strong'\nlam = 10.0\nalpha = 1.0", False),
    "mpc": ("type = 'mpc'\nN = 20\nQy = 1.0\nR = 0.1", False),
    "mpc offset-free": ("type = 'mpc'\nN = 20\nQy = 1.0\nR = 0.1\nobserver = 'kalman'", True),
    "lqr": ("type = 'lqr'\nQ = 1.0\nR = 0.1", False),
}

STEPS = 400          # set-point step at 5, input disturbance at 80


def _model_text(body):
    return "from mpcgen import ModelBuilder\n\n\ndef make_model():\n" + textwrap.indent(
        textwrap.dedent(body).strip() + "\nreturn b.build()\n", "    ")


def _signal(names, values, at):
    return "{ " + ", ".join(f"{n} = {{ type = 'step', value = {v!r}, at = {at} }}"
                            for n, v in zip(names, values) if v != 0.0) + " }"


def _problem(tmp, plant, kind, constraints=""):
    body, Ts, steps, dist = PLANTS[plant]
    model = tmp / f"{plant.replace(' ', '_').replace('>', 'gt')}.py"
    model.write_text(_model_text(body))
    from mpcgen.plant.loader import load_model

    m = load_model(model)
    text = (f"name = 'conf'\n[model]\npath = '{model.name}'\n[discretization]\nTs = {Ts}\n"
            f"[controller]\n{KINDS[kind][0]}\n" + (f"[constraints]\n{constraints}\n" if constraints else "")
            + f"[simulation]\nsteps = {STEPS}\nsetpoint = {_signal(m.output_names, steps, 5)}\n")
    if any(dist):
        text += f"input_disturbance = {_signal(m.input_names, dist, 80)}\n"
    path = tmp / "conf.toml"
    path.write_text(text)
    return path


def _run(tmp, plant, kind, constraints=""):
    """(built, SimResult) or the refusal's message."""
    from mpcgen.app.problem import build, load_problem
    from mpcgen.app.scenario import run_problem

    try:
        path = _problem(tmp, plant, kind, constraints)
        b = build(load_problem(path), path)
        return b, run_problem(b)
    except MpcgenError as exc:
        return None, str(exc)


def _outcome(tmp, plant, kind):
    b, res = _run(tmp, plant, kind)
    if b is None:
        assert "\n" not in res.strip(), f"{plant} x {kind}: a refusal of more than one line: {res!r}"
        return "refused", res
    return "accepted", (b, res)


@pytest.fixture(scope="module")
def matrix(tmp_path_factory):
    out = {}
    for plant in PLANTS:
        for kind in KINDS:
            out[plant, kind] = _outcome(tmp_path_factory.mktemp("c"), plant, kind)
    return out


def _rho(b):
    poles = b.controller.nominal_poles()
    return None if poles is None else float(np.max(np.abs(poles)))


def _slow(b):
    """The slowest nominal pole keeps more than half of a transient over the 74 samples from the set-point step
    to the disturbance: the run cannot show the set point reached (reported in the table, not checked)."""
    rho = _rho(b)
    return rho is not None and rho < 1 and rho ** 74 > 0.5


def _diverges(res):
    y = np.abs(res.y)
    return not np.all(np.isfinite(y)) or y[-1].max() > 1e3 * max(1.0, y[: STEPS // 4].max())


def test_every_combination_is_refused_in_one_line_or_runs(matrix):
    for (plant, kind), (verdict, detail) in matrix.items():
        if verdict == "accepted":
            _, res = detail
            assert res.y.shape[0] == STEPS, (plant, kind)


def test_a_diverging_nominal_loop_has_a_pole_outside_the_unit_circle(matrix):
    """(d): what the loop does agrees with what gains/simulate/generate report."""
    for (plant, kind), (verdict, detail) in matrix.items():
        if verdict != "accepted":
            continue
        b, res = detail
        poles = b.controller.nominal_poles()
        if poles is None:
            continue
        if _diverges(res):
            assert np.max(np.abs(poles)) >= 1 - 1e-9, (plant, kind, "diverges with all nominal poles inside")


def test_no_set_point_is_silently_ignored(matrix):
    """(a): every accepted kind moves each output at least half way to its set point (offset-free or not)."""
    for (plant, kind), (verdict, detail) in matrix.items():
        if verdict != "accepted":
            continue
        b, res = detail
        poles = b.controller.nominal_poles()
        if poles is not None and np.max(np.abs(poles)) >= 1 or _slow(b):
            continue
        k = 79                                         # before the disturbance, after the set-point step
        step = np.asarray(PLANTS[plant][2])
        err = np.abs(res.y[k] - res.r[k]) / np.maximum(np.abs(step), 1e-12)
        assert np.all(err < 0.5), (plant, kind, err)


def test_offset_free_kinds_reach_the_set_point(matrix):
    """(c): after the set-point step and a constant input disturbance, the error at the end is < 1e-6."""
    for (plant, kind), (verdict, detail) in matrix.items():
        if verdict != "accepted" or not KINDS[kind][1]:
            continue
        b, res = detail
        if np.max(np.abs(b.controller.nominal_poles())) >= 1:
            continue                                    # reported as unstable by (d); nothing to promise
        step = np.asarray(PLANTS[plant][2])
        err = np.abs(res.y[-1] - res.r[-1]) / np.maximum(np.abs(step), 1e-12)
        # what the slowest nominal pole leaves of the disturbance's transient by the end of the run
        rho = float(np.max(np.abs(b.controller.nominal_poles())))
        left = 10 * rho ** (STEPS - 1 - 80)
        assert np.all(err < 1e-6 + left), (plant, kind, err, left)


@pytest.mark.parametrize("bound", ["u", "y soft", "y hard"])
def test_a_bound_the_loop_never_reaches_leaves_it_unchanged(matrix, tmp_path, bound):
    """(b): bounds 20 % beyond the unbounded loop's own range, on every accepted stable combination."""
    for (plant, kind), (verdict, detail) in matrix.items():
        if verdict != "accepted" or kind in ("strong", "lqr"):
            continue
        b, res = detail
        if _diverges(res) or np.max(np.abs(b.controller.nominal_poles())) >= 1:
            continue
        key = "u" if bound == "u" else "y"
        sig = getattr(res, key) - res.op[key]            # bounds are deviations from the operating point
        lo, hi = sig.min(axis=0), sig.max(axis=0)
        span = np.maximum(hi - lo, 1e-9)
        lo, hi = lo - 0.2 * span, hi + 0.2 * span
        text = f"{key}_min = {lo.tolist()}\n{key}_max = {hi.tolist()}\n"
        if bound == "y hard":
            text += "softening = 'hard'\n"
        b2, res2 = _run(tmp_path, plant, kind, text)
        if b2 is None:
            assert "\n" not in res2.strip(), (plant, kind, bound, res2)
            continue
        for name in ("y", "u"):
            a, c = getattr(res, name), getattr(res2, name)
            scale = np.maximum(np.ptp(a, axis=0), 1e-12)
            assert np.all(np.abs(a - c) <= 1e-9 * scale), (plant, kind, bound, name,
                                                           float(np.max(np.abs(a - c) / scale)))


def _reason(message):
    """A refusal without the scratch file's path: what follows 'FILE: '."""
    return message.split(".toml: ", 1)[-1].strip()


def _table(matrix):
    kinds = list(KINDS)
    lines = ["| plant class | " + " | ".join(kinds) + " |", "| --- |" + " --- |" * len(kinds)]
    reasons = []
    for plant in PLANTS:
        cells = []
        for kind in kinds:
            verdict, detail = matrix[plant, kind]
            if verdict == "refused":
                r = _reason(detail)
                if r not in reasons:
                    reasons.append(r)
                cells.append(f"refused ({reasons.index(r) + 1})")
            else:
                b, res = detail
                poles = b.controller.nominal_poles()
                unstable = poles is not None and np.max(np.abs(poles)) >= 1 - 1e-9
                if unstable:
                    cells.append("pole on or outside the unit circle (warned)")
                elif _slow(b):
                    cells.append(f"slow (pole {_rho(b):.4f})")
                else:
                    cells.append("yes")
        lines.append(f"| {plant} | " + " | ".join(cells) + " |")
    lines.append("")
    lines += [f"({i + 1}) {r}" for i, r in enumerate(reasons)]
    return "\n".join(lines) + "\n"


def test_the_readme_table_is_the_matrix(matrix):
    text = (ROOT / "README.md").read_text()
    start = text.index("<!-- conformance matrix: tests/test_conformance.py -->\n")
    end = text.index("<!-- end of the conformance matrix -->", start)
    table = text[start:end].split("\n", 1)[1]
    assert table == _table(matrix), "README's conformance table is stale:\n" + _table(matrix)
