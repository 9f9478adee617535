"""The mpcgen command line: output shapes and bad input (one line on stderr, exit 2)."""

import json

import pytest

from clirun import run_mpcgen
from conftest import ROOT


def run(*args):
    """``mpcgen ARGS`` in the repository, in process (tests/clirun.py; test_startup.py and
    test_json_output.py keep real processes for exit codes, start-up and stdout purity)."""
    return run_mpcgen(*args, cwd=ROOT)


def test_linearize_text():
    r = run("linearize", "models/maglev.py")
    assert r.returncode == 0, r.stderr
    assert "operating point" in r.stdout and "A =" in r.stdout and "I_z" in r.stdout
    assert "3924" in r.stdout                       # 2 g / Z0 at the solved equilibrium


def test_linearize_json_keys():
    r = run("linearize", "models/maglev.py", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("states", "inputs", "disturbances", "outputs", "x_eq", "u_eq", "w_eq", "y_eq",
                "A", "B", "C", "D", "E"):
        assert key in out
    assert out["states"] == ["z_a", "v_a", "I_z"] and out["disturbances"] == ["w_f", "wdot_f"]
    assert len(out["A"]) == 3 and len(out["A"][0]) == 3 and len(out["E"][0]) == 2
    assert "Ts" not in out


def test_linearize_discretized_json():
    r = run("linearize", "models/two_tank.py", "--discretize", "2", "--method", "tustin", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["Ts"] == 2.0 and out["method"] == "tustin"


def test_linearize_symbolic_at_paper_point():
    r = run("linearize", "models/maglev.py", "--at", "I_z=I0", "--symbolic")
    assert r.returncode == 0, r.stderr
    assert "not an exact equilibrium" in r.stderr       # warned, not failed
    assert "dF_z/dw_f = -2*F0/Z0" in r.stdout and "dF_z/dI_z = 2*F0/I0" in r.stdout
    assert "4*F0*units/(Z0*m)" in r.stdout


def test_param_override():
    r = run("linearize", "models/maglev.py", "--param", "coils=1", "--at", "I_z=I0", "--json")
    out = json.loads(r.stdout)
    L0 = 1.06e-4 / 5e-3 + 0.1891
    assert out["B"][2][0] == pytest.approx(1 / L0, rel=1e-12)


@pytest.mark.parametrize("args, fragment", [
    (["linearize", "models/nothere.py"], "model file not found"),
    (["linearize", "models/maglev.py", "--param", "foo=1"], "unknown parameter 'foo'"),
    (["linearize", "models/maglev.py", "--param", "m=heavy"], "--param m=heavy: expected a number"),
    (["linearize", "models/maglev.py", "--param", "m"], "expected NAME=VALUE"),
    (["linearize", "models/maglev.py", "--at", "q=1"], "cannot fix 'q'"),
    (["linearize", "models/maglev.py", "--at", "I_z=1e999"], "not finite"),
    (["linearize", "models/maglev.py", "--discretize", "-1"], "positive"),
    (["linearize", "models/first_order.py", "--discretize", "1"], "already discrete"),
    (["linearize", "models/maglev.py", "--method", "magic"], "Invalid value"),
])
def test_bad_input_exit_2(args, fragment):
    r = run(*args)
    assert r.returncode == 2
    assert fragment in r.stderr
    assert "Traceback" not in r.stderr


def test_console_script_help():
    r = run("--help")
    assert r.returncode == 0 and "linearize" in r.stdout
    r = run("linearize", "--help")
    assert r.returncode == 0 and "--symbolic" in r.stdout


SHIPPED_FILES = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "models").glob("*.py")) + \
    sorted(str(p.relative_to(ROOT)) for p in (ROOT / "problems").glob("*.toml"))


@pytest.mark.parametrize("path", SHIPPED_FILES)
def test_every_shipped_model_and_problem_passes_check(path):
    r = run("check", path, "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["kind"] in ("model", "problem")


@pytest.mark.parametrize("path", sorted(str(p.relative_to(ROOT)) for p in (ROOT / "problems" / "studies").glob("*.toml")))
def test_every_shipped_study_passes_check(path):
    """check validates the study file and builds the problem of every setting."""
    r = run("check", path, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["kind"] == "study" and out["runs"] >= len(out["settings"]) >= 2


def test_check_study_with_a_bad_setting_names_it(tmp_path):
    """A setting whose problem is invalid (Clarke with lambda = -1) fails check with exit 2, naming it."""
    text = (ROOT / "problems" / "studies" / "tank_constrained.toml").read_text()
    assert "N2 = 30, Nu = 30, lam = 25.0" in text
    text = text.replace("N2 = 30, Nu = 30, lam = 25.0", "N2 = 30, Nu = 30, lam = -1.0")
    study = tmp_path / "bad.toml"
    study.write_text(text.replace('base = "../', f'base = "{ROOT}/problems/'))
    r = run("check", str(study))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "lam" in r.stderr and "bad.toml" in r.stderr


def test_check_takes_several_files_and_reports_each(tmp_path):
    """check models/*.py: every file is checked and reported; one bad file makes the exit code 2."""
    r = run("check", "models/two_tank.py", "models/first_order.py")
    assert r.returncode == 0, r.stderr
    assert "models/two_tank.py: ok (model" in r.stdout and "models/first_order.py: ok (model" in r.stdout
    assert "checked 2 files: 2 ok, 0 failed" in r.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \"x\"\n")
    r = run("check", "models/two_tank.py", str(bad), "problems/tank_ogpc.toml")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{bad}: FAILED" in r.stdout and "problems/tank_ogpc.toml: ok (problem" in r.stdout
    assert len(r.stderr.strip().splitlines()) == 1 and str(bad) in r.stderr
    r = run("check", "models/two_tank.py", str(bad), "--json")
    assert r.returncode == 2
    out = json.loads(r.stdout)
    assert [d["ok"] for d in out] == [True, False]
    assert out[0]["kind"] == "model" and out[0]["path"] == "models/two_tank.py" and str(bad) in out[1]["error"]
    r = run("check", "models/two_tank.py", "--json")           # one file: one object, as before
    assert r.returncode == 0 and json.loads(r.stdout)["kind"] == "model"


@pytest.mark.parametrize("suffix, magic", [(".svg", b"<?xml"), (".pdf", b"%PDF"), (".png", b"\x89PNG"),
                                           (".SVG", b"<?xml")])
def test_simulate_plot_writes_the_format_its_suffix_names(tmp_path, suffix, magic):
    plot = tmp_path / f"run{suffix}"
    r = run("simulate", "problems/tank_ogpc.toml", "--steps", "20", "--plot", str(plot))
    assert r.returncode == 0, r.stderr
    assert plot.read_bytes()[:len(magic)] == magic


@pytest.mark.parametrize("name", ["run.gif", "run"])
def test_simulate_plot_with_an_unsupported_suffix_is_one_line(tmp_path, name):
    r = run("simulate", "problems/tank_ogpc.toml", "--steps", "20", "--plot", str(tmp_path / name))
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stdout == ""
    line, = r.stderr.strip().splitlines()
    assert "--plot" in line and name in line and ".png, .svg, .pdf" in line
    assert not (tmp_path / name).exists()


def test_verify_generated_folder_and_detect_a_mismatch(tmp_path):
    import shutil

    r = run("verify", "generated/tank_ogpc", "--samples", "200", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["ok"] is True
    bad = tmp_path / "tank_ogpc"
    shutil.copytree(ROOT / "generated" / "tank_ogpc", bad)
    data = bad / "src" / "tank_ogpc_data.c"
    text = data.read_text()
    marker = "const tank_ogpc_real tank_ogpc_F[2] = {\n    "
    i = text.index(marker) + len(marker)
    data.write_text(text[:i] + "1.0 + " + text[i:])      # tamper with a gain
    r = run("verify", str(bad), "--problem", "problems/tank_ogpc.toml", "--samples", "50")
    assert r.returncode == 1 and "MISMATCH" in r.stdout
    last = r.stdout.splitlines()[-1]
    assert last.startswith(f"verify {bad}: FAILED (") and "random samples" in last, last


def test_verify_ends_with_one_verdict_and_says_ok_only_there(monkeypatch):
    """A folder whose random samples pass and whose fault paths fail: no line says ok, the last line is the
    verdict naming the failed fault paths, exit code 1; a passing folder ends with `verify FOLDER: ok`."""
    from click.testing import CliRunner

    import mpcgen.reference as reference
    from mpcgen.cli import cli

    def failing(folder, controller, seed=0, **kw):
        return [reference.PathCheck("overflow", 60, 2, 1.0, 30, 2, 1, False, "tampered"),
                reference.PathCheck("iteration_cap", 60, 60, 0.0, 0, 0, 0, True, ""),
                reference.PathCheck("flipped_bounds", 60, 1, 0.5, 3, 1, 0, False, "")]

    monkeypatch.chdir(ROOT)
    r = CliRunner().invoke(cli, ["verify", "generated/tank_ogpc", "--samples", "20"])
    assert r.exit_code == 0, r.output
    assert r.output.splitlines()[-1] == "verify generated/tank_ogpc: ok"
    assert sum(" ok" in ln for ln in r.output.splitlines()) == 1
    monkeypatch.setattr(reference, "fault_paths", failing)
    r = CliRunner().invoke(cli, ["verify", "generated/tank_ogpc", "--samples", "20"])
    assert r.exit_code == 1, r.output
    lines = r.output.splitlines()
    assert lines[0].startswith("random samples: 20") and lines[0].endswith(": passed")
    assert not any(" ok" in ln for ln in lines), r.output
    assert lines[-1] == ("verify generated/tank_ogpc: FAILED (2 of 4 checks mismatch: fault paths: overflow, "
                         "flipped_bounds)")


def _regenerate_line(folder):
    return next(ln for ln in (folder / "README.md").read_text().splitlines() if ln.startswith("Do not edit"))


def test_generated_readme_names_the_options_it_was_made_with(tmp_path):
    """The regenerate line keeps -o (unless it is the default generated/NAME) and --target."""
    out = tmp_path / "qemu folder"
    r = run("generate", "problems/tank_ogpc.toml", "-o", str(out), "--precision", "float",
            "--target", "cortex-m4-qemu")
    assert r.returncode == 0, r.stderr
    line = _regenerate_line(out)
    assert line == (f"Do not edit: regenerate with `mpcgen generate problems/tank_ogpc.toml -o '{out.as_posix()}' "
                    "--precision float --target cortex-m4-qemu`."), line
    r = run_mpcgen("generate", ROOT / "problems" / "tank_ogpc.toml", "-o", "generated/tank_ogpc", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert _regenerate_line(tmp_path / "generated" / "tank_ogpc") == \
        "Do not edit: regenerate with `mpcgen generate problems/tank_ogpc.toml`."


def test_a_folder_made_in_python_says_so(tmp_path):
    import mpcgen

    sysd = mpcgen.load_model(ROOT / "models" / "two_tank.py").linearize().discretize(2.0)
    folder = mpcgen.generate(mpcgen.OptimalGPC(sysd, N=10, lam=0.1), tmp_path / "py")
    text = (folder / "README.md").read_text()
    assert "made in Python" in text and "(made in Python)" not in text
    assert "mpcgen generate" not in text


def test_quiet_and_verbose():
    r = run("-q", "linearize", "models/maglev.py", "--at", "I_z=I0")
    assert r.returncode == 0 and r.stderr == ""
    r = run("-v", "gains", "problems/tank_ogpc.toml")
    assert r.returncode == 0 and "mpcgen: gains took" in r.stderr


GENERATED = sorted(p.parent.name for p in (ROOT / "generated").glob("*/*.json")
                   if p.stem == p.parent.name and "prefix" in json.loads(p.read_text()))


@pytest.mark.parametrize("name", GENERATED)
def test_every_committed_generated_folder_passes_verify(name):
    """mpcgen verify on each folder under generated/: the C equals the Python reference (double)."""
    r = run("verify", f"generated/{name}", "--samples", "300", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout)
    assert out["ok"] and out["max_rel_error"] < 1e-12 and out["iteration_mismatches"] == 0


def test_verify_float_clarke_runs_in_closed_loop(tmp_path):
    """A float build of Clarke's integrating law is checked in closed loop (open loop, the rounding of
    the moves integrates without feedback); there it is within 1e-4 of the Python reference."""
    r = run("generate", "problems/tank_clarke.toml", "-o", str(tmp_path / "f"), "--precision", "float")
    assert r.returncode == 0, r.stderr
    for seed in ("0", "1"):
        r = run("verify", str(tmp_path / "f"), "--problem", "problems/tank_clarke.toml", "--seed", seed, "--json")
        assert r.returncode == 0, r.stdout + r.stderr
        assert json.loads(r.stdout)["max_rel_error"] < 1e-4
