"""mpcgen convert: SISO transfer function <-> state space (Kosaka 2015, section 1.1), the textbook's examples."""

import json

import numpy as np
import pytest

from clirun import run_mpcgen


def test_convert_command():
    def run(*args):
        return run_mpcgen("convert", *args)

    r = run("--num", "4 4 8", "--den", "2 4 6 1", "--json")        # Kosaka 2015 example 1.4 (1)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["A"] == [[0, 1, 0], [0, 0, 1], [-0.5, -3, -2]] and out["B"] == [[0], [0], [1]]
    assert out["C"] == [[4, 2, 2]] and out["D"] == [[0]]
    out = json.loads(run("--num", "2,4,4,8", "--den", "2,4,6,1", "--json").stdout)   # example 1.4 (2)
    assert out["C"] == [[3.5, -1, 0]] and out["D"] == [[1]]
    r = run("--A", "0 2; 1 -3", "--B", "5; 0", "--C", "0 1")            # example 1.3
    assert r.returncode == 0, r.stderr
    assert "G(s) = (5) / (s^2 + 3s - 2)" in r.stdout
    out = json.loads(run("--A", "-2", "--B", "3", "--C", "1", "--D", "0", "--json").stdout)   # example 1.2
    assert np.allclose(out["num"], [3]) and np.allclose(out["den"], [1, 2])
    assert "controllable canonical form" in run("--num", "3", "--den", "1 2").stdout


@pytest.mark.parametrize("args, fragment", [
    ([], "give either --num and --den"),
    (["--num", "1"], "needs both --num and --den"),
    (["--num", "1", "--den", "1 2", "--A", "1"], "give either"),
    (["--num", "1 2 3", "--den", "1 2"], "improper"),
    (["--A", "0 2; 1", "--B", "1", "--C", "1"], "different lengths"),
    (["--A", "1", "--C", "1"], "--B is missing"),
    (["--num", "x", "--den", "1 2"], "expected numbers"),
])
def test_convert_bad_input_exit_2(args, fragment):
    r = run_mpcgen("convert", *args)
    assert r.returncode == 2 and fragment in r.stderr, r.stderr


WOOD_BERRY_TF = "12.8/(16.7 1)@1, -18.9/(21 1)@3; 6.6/(10.9 1)@7, -19.4/(14.4 1)@3"


def _element_steps(sysd, K):
    out = []
    for j in range(sysd.nu):
        x, rows = np.zeros(sysd.nx), []
        for _ in range(K):
            rows.append(sysd.C @ x + sysd.D[:, j])
            x = sysd.A @ x + sysd.B[:, j]
        out.append(np.array(rows))
    return out


@pytest.mark.parametrize("text, Ts, elements", [
    (WOOD_BERRY_TF, 1.0, {(0, 0): ([12.8], [16.7, 1], 1), (0, 1): ([-18.9], [21, 1], 3),
                          (1, 0): ([6.6], [10.9, 1], 7), (1, 1): ([-19.4], [14.4, 1], 3)}),
    ("(1 0.5)/(1 3 2)@1.5, 0; 0.5/(2 1), 2 1/(1 1 4)@0.25", 0.25,
     {(0, 0): ([1, 0.5], [1, 3, 2], 6), (1, 0): ([0.5], [2, 1], 0), (1, 1): ([2, 1], [1, 1, 4], 1)}),
    ("3/(1 2 1)@0.7, (1 2)/(1 3)@0.3, 2.5@0.2", 0.1,
     {(0, 0): ([3], [1, 2, 1], 7), (0, 1): ([1, 2], [1, 3], 3), (0, 2): ([2.5], [1], 2)}),
])
def test_convert_tf_matrix_round_trip(tmp_path, text, Ts, elements):
    """The model file of a transfer matrix with dead times: its discretisation step-responds, element by element,
    as scipy's sampled step response of the element shifted by its delay (to 1e-12); --Ts prints the same
    discrete state space."""
    import scipy.signal as ssig

    from mpcgen.plant.loader import load_model

    out = tmp_path / "g.py"
    r = run_mpcgen("convert", "--tf", text, "--out", str(out), "--name", "g", "--time-unit", "min")
    assert r.returncode == 0, r.stderr
    m = load_model(out)
    assert m.time_unit == "min" and m.output_names == [f"y{i + 1}" for i in range(m.ny)]
    sysd = m.linearize().discretize(Ts)
    K = 60
    steps = _element_steps(sysd, K)
    for i in range(m.ny):
        for j in range(m.nu):
            if (i, j) not in elements:
                assert np.all(steps[j][:, i] == 0), (i, j)
                continue
            num, den, n = elements[(i, j)]
            _, s = ssig.step(ssig.lti(num, den), T=np.arange(K) * Ts)
            ref = np.concatenate([np.zeros(n), s[:K - n]])
            assert np.max(np.abs(steps[j][:, i] - ref)) < 1e-12, (i, j)
    r = run_mpcgen("convert", "--tf", text, "--Ts", str(Ts), "--json")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    np.testing.assert_allclose(js["A"], sysd.A, atol=1e-15)
    np.testing.assert_allclose(js["B"], sysd.B, atol=1e-15)
    assert js["state_names"] == list(sysd.state_names)
    printed = run_mpcgen("convert", "--tf", text, "--name", "g", "--time-unit", "min")
    assert printed.returncode == 0 and printed.stdout == out.read_text()


def test_convert_tf_wood_berry_has_the_minimal_registers():
    r = run_mpcgen("convert", "--tf", WOOD_BERRY_TF, "--Ts", "1", "--time-unit", "min")
    assert r.returncode == 0, r.stderr
    assert "14 states (4 of the elements, 10 shift registers of the dead times)" in r.stdout


@pytest.mark.parametrize("args, fragment", [
    (["--tf", ""], "--tf: empty"),
    (["--tf", "1/(1 1), 2/(1 1); 3/(1 1)"], "different numbers of elements"),
    (["--tf", "1/(1 x)"], "G[1,1]: denominator: 'x' is not a number"),
    (["--tf", "1/(1 1)@-2"], "G[1,1]: the dead time -2 must be a finite number >= 0"),
    (["--tf", "1/(1 1)@s"], "G[1,1]: the dead time 's' after '@' is not a number"),
    (["--tf", "1/(1 1)@1@2"], "more than one '@'"),
    (["--tf", "1/(1 1), (1 2 3)/(1 1)"], "G[1,2]: improper"),
    (["--tf", "1/(1 1),"], "G[1,2]: empty element"),
    (["--tf", "1/0"], "G[1,1]: the denominator is zero"),
    (["--tf", "2, 0"], "every element is a static gain or zero"),
    (["--tf", "1/(1 1)@0.5", "--Ts", "1"], "the dead time 0.5 s is not a multiple of the sampling time Ts = 1 s"),
    (["--tf", "1/(1 1)", "--Ts", "-1"], "--Ts -1.0: expected a positive sampling time"),
    (["--tf", "1/(1 1)", "--num", "1"], "--tf is a transfer matrix of its own"),
    (["--num", "1", "--den", "1 1", "--Ts", "1"], "--Ts is for --tf"),
    (["--tf", "1/(1 1)", "--name", "1x"], "model"),
    (["--tf", "1/(1 1)", "--out", "g.txt"], "a model file is a Python file"),
])
def test_convert_tf_bad_input_exit_2(args, fragment):
    r = run_mpcgen("convert", *args)
    assert r.returncode == 2 and fragment in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_convert_tf_does_not_overwrite_a_foreign_file(tmp_path):
    out = tmp_path / "mine.py"
    out.write_text("# my model\n")
    r = run_mpcgen("convert", "--tf", "1/(1 1)", "--out", str(out))
    assert r.returncode == 2 and "was not written by mpcgen convert --tf" in r.stderr
    assert out.read_text() == "# my model\n"
    out.unlink()
    assert run_mpcgen("convert", "--tf", "1/(1 1)", "--out", str(out)).returncode == 0
    assert run_mpcgen("convert", "--tf", "2/(1 1)", "--out", str(out)).returncode == 0
    assert "2.0 * x1_1_1" in out.read_text()


def _random_matrix_text(rng, p, m, Ts):
    """A p x m matrix of stable first- and second-order elements (some zero) with dead times of 0..7 samples."""
    rows, elements = [], {}
    for i in range(p):
        cells = []
        for j in range(m):
            kind = rng.integers(0, 4)
            n = int(rng.integers(0, 8))
            if kind == 0:
                cells.append("0")
                continue
            gain = float(np.round(rng.uniform(-5, 5), 3)) or 1.0
            if kind == 1:
                num, den = [gain], [float(np.round(rng.uniform(0.5, 20), 3)), 1.0]
            else:
                a, b = np.round(rng.uniform(0.2, 3, size=2), 3)
                num, den = [float(np.round(rng.uniform(-2, 2), 3)), gain], [1.0, float(a + b), float(a * b)]
            elements[(i, j)] = (num, den, n)
            cells.append(f"({' '.join(map(repr, num))})/({' '.join(map(repr, den))})@{n * Ts!r}")
        rows.append(", ".join(cells))
    return "; ".join(rows), elements


@pytest.mark.parametrize("seed", range(6))
def test_random_tf_matrices_round_trip(tmp_path, seed):
    """Random 1..3 x 1..3 matrices with dead times 0..7 samples: every element's step response of the model
    file's discretisation is scipy's, shifted by its delay, to 1e-12 (relative to the element's gain)."""
    import scipy.signal as ssig

    from mpcgen.plant.loader import load_model
    from mpcgen.plant.transfer import model_source, parse_tf_matrix

    rng = np.random.default_rng(seed)
    p, m, Ts = int(rng.integers(1, 4)), int(rng.integers(1, 4)), float(rng.choice([0.1, 0.5, 1.0]))
    text, elements = _random_matrix_text(rng, p, m, Ts)
    if not elements:
        text, elements = "1/(1 1)", {(0, 0): ([1.0], [1.0, 1.0], 0)}
        p = m = 1
    path = tmp_path / "g.py"
    path.write_text(model_source(parse_tf_matrix(text), "g"))
    sysd = load_model(path).linearize().discretize(Ts)
    K = 50
    steps = _element_steps(sysd, K)
    for i in range(p):
        for j in range(m):
            if (i, j) not in elements:
                assert np.all(steps[j][:, i] == 0)
                continue
            num, den, n = elements[(i, j)]
            _, s = ssig.step(ssig.lti(num, den), T=np.arange(K) * Ts)
            ref = np.concatenate([np.zeros(n), s[:K - n]])
            scale = max(1.0, np.max(np.abs(ref)))
            assert np.max(np.abs(steps[j][:, i] - ref)) < 1e-12 * scale, (text, i, j)
