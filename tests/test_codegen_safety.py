"""The generated folder against hostile strings, big workspaces and the user's own files: user strings are escaped in
C comments, the demo keeps the workspace in static storage, regenerating keeps the files the user added and refuses
a folder mpcgen did not write."""

import json
import re
import resource
import subprocess

import numpy as np
import pytest

from conftest import ROOT, require_tool
import mpcgen
from mpcgen.codegen import generate
from mpcgen.codegen.emit import c_comment
from mpcgen.errors import CodegenError
from mpcgen.folders import MANIFEST

HOSTILE = "*/ int x; /*\nint y; // ??/"


def _plant(**names):
    A = np.array([[0.9, 0.1, 0.0], [0.0, 0.8, 0.05], [0.02, 0.0, 0.7]])
    B = np.array([[0.5, 0.0], [0.1, 0.4], [0.0, 0.3]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return mpcgen.DiscreteLTI(A, B, C, Ts=0.1, **names)


def _code_without_comments(text):
    """The C text with its comments (block and line) removed, string literals kept."""
    out, i, n = [], 0, len(text)
    while i < n:
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            assert j >= 0, "unterminated comment"
            i = j + 2
            out.append(" ")
        elif text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text[i] == '"':
            j = i + 1
            while text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append(text[i:j + 1])
            i = j + 1
        else:
            out.append(text[i])
            i += 1
    return "".join(out)


def test_c_comment_breaks_comment_markers_and_newlines():
    s = c_comment(HOSTILE + "\r\x01\t/*/")
    assert "*/" not in s and "/*" not in s and "??" not in s
    assert not any(not ch.isprintable() for ch in s)
    assert "int x;" in s          # the text stays readable


@pytest.mark.parametrize("make", [lambda s: mpcgen.OptimalGPC(s, N=8, lam=0.1),
                                  lambda s: mpcgen.MPC(s, 6, Q=1.0, R=0.1,
                                                       constraints=mpcgen.Constraints(u_min=-0.5, u_max=0.5))],
                         ids=["ogpc", "mpc"])
def test_hostile_strings_stay_in_comments(tmp_path, make):
    require_tool("cc")
    sysd = _plant(state_names=["a" + HOSTILE, "b", "c"], input_names=["u1", HOSTILE],
                  output_names=[HOSTILE, "y2"], state_units=[HOSTILE, "m", "m"], input_units=["V", HOSTILE],
                  output_units=["m", HOSTILE], time_unit="s")
    folder = generate(make(sysd), tmp_path / "h", name="h", description=HOSTILE)
    header = (folder / "include" / "h.h").read_text()
    assert "int x; / *" in header or "* / int x;" in header      # the description is there, escaped
    for path in sorted(folder.rglob("*.[ch]")):
        code = _code_without_comments(path.read_text())
        assert "int x" not in code and "int y" not in code, path
    res = subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion", "-Wshadow", "-Wfloat-equal",
                          "-I", str(folder / "include"), "-I", str(folder / "src"), "-fsyntax-only",
                          *sorted(str(p) for p in (folder / "src").glob("*.c")), str(folder / "example" / "main.c")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_demo_keeps_a_big_workspace_in_static_storage(tmp_path):
    """N = 100 on two inputs: a workspace of about 0.7 MB, run with a 256 kB stack."""
    require_tool("make")
    ctrl = mpcgen.MPC(_plant(), 100, Q=1.0, R=0.1, constraints=mpcgen.Constraints(u_min=-0.5, u_max=0.5))
    folder = generate(ctrl, tmp_path / "big", name="big")
    assert "static big_workspace ws;" in (folder / "example" / "main.c").read_text()
    size = int(re.search(r"`big_workspace` (\d+) bytes", (folder / "README.md").read_text()).group(1))
    assert size > 512 * 1024
    build = subprocess.run(["make", "-s"], cwd=folder, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr

    def small_stack():
        resource.setrlimit(resource.RLIMIT_STACK, (256 * 1024, resource.getrlimit(resource.RLIMIT_STACK)[1]))

    run = subprocess.run([str(folder / "example" / "big_demo")], capture_output=True, text=True, timeout=120,
                         preexec_fn=small_stack)
    assert run.returncode == 0, run.stderr
    assert len(run.stdout.strip().splitlines()) == 60


def test_regeneration_keeps_user_files_and_writes_a_manifest(tmp_path):
    out = generate(ROOT / "problems" / "tank_ogpc.toml", out=tmp_path / "t")
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["generator"] == "mpcgen" and manifest["kind"] == "controller"
    assert "src/tank_ogpc.c" in manifest["files"] and "tank_ogpc.json" in manifest["files"]
    (out / "notes.md").write_text("mine")
    (out / "app").mkdir()
    (out / "app" / "board.c").write_text("int board;\n")
    (out / "src" / "tank_ogpc.c").write_text("garbage")          # mpcgen's own file: replaced
    generate(ROOT / "problems" / "tank_ogpc.toml", out=out)
    assert (out / "notes.md").read_text() == "mine"
    assert (out / "app" / "board.c").read_text() == "int board;\n"
    assert "garbage" not in (out / "src" / "tank_ogpc.c").read_text()
    assert "notes.md" not in json.loads((out / MANIFEST).read_text())["files"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]     # no temporary or backup left


def test_a_file_mpcgen_wrote_and_no_longer_writes_is_dropped(tmp_path):
    out = generate(ROOT / "problems" / "tank_ogpc.toml", out=tmp_path / "t", target="cortex-m4-qemu")
    assert (out / "qemu" / "runner.c").is_file()
    generate(ROOT / "problems" / "tank_ogpc.toml", out=out)
    assert not (out / "qemu").exists()


def test_refuses_a_folder_mpcgen_did_not_write(tmp_path):
    foreign = tmp_path / "firmware"
    foreign.mkdir()
    (foreign / "main.c").write_text("int main(void) { return 0; }\n")
    with pytest.raises(CodegenError, match="was not made by mpcgen"):
        generate(ROOT / "problems" / "tank_ogpc.toml", out=foreign)
    assert sorted(p.name for p in foreign.iterdir()) == ["main.c"]


def test_a_folder_from_before_manifests_is_regenerated(tmp_path):
    out = generate(ROOT / "problems" / "tank_ogpc.toml", out=tmp_path / "t")
    (out / MANIFEST).unlink()                      # as written by an older mpcgen: NAME.json only
    generate(ROOT / "problems" / "tank_ogpc.toml", out=out)
    assert (out / MANIFEST).is_file()


def test_cli_reports_a_foreign_folder_in_one_line(tmp_path):
    foreign = tmp_path / "firmware"
    foreign.mkdir()
    (foreign / "main.c").write_text("x")
    res = subprocess.run(["python", "-m", "mpcgen", "generate", str(ROOT / "problems" / "tank_ogpc.toml"), "-o",
                          str(foreign)], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode != 0
    assert "was not made by mpcgen" in res.stderr and "Traceback" not in res.stderr
    assert re.search(r"refusing", res.stderr)
