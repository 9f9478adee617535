"""Files mpcgen writes never replace one it did not write (issue 23 item 3): a user's file where a
regeneration writes, an ``-o`` that is a symbolic link, ``-o .``, ``bench --out`` and ``reproduce --out``
over a user's report; and ``verify`` leaves no build folder behind in the temporary folder."""

import gc
import os
import shutil
import tempfile

import pytest

from clirun import run_mpcgen
from conftest import ROOT
from mpcgen.errors import FolderError
from mpcgen.folders import install_folder, manifest_files
from test_folders import writer


def one_line(r):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, (r.returncode, r.stderr)
    return lines[0]


def test_a_users_file_where_the_new_generation_writes_is_refused(tmp_path):
    out = install_folder(tmp_path / "out", writer({"a.c": "1"}), "controller")
    (out / "qemu").mkdir()
    (out / "qemu" / "Makefile").write_text("mine")
    with pytest.raises(FolderError) as err:
        install_folder(out, writer({"a.c": "2", "qemu/Makefile": "mpcgen's"}), "controller")
    assert str(out / "qemu" / "Makefile") in str(err.value) and "\n" not in str(err.value)
    assert (out / "qemu" / "Makefile").read_text() == "mine" and (out / "a.c").read_text() == "1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]            # no temporary left
    # a user's file where the new generation puts a folder, and a user's folder's file under a new file
    (out / "qemu" / "Makefile").unlink()
    (out / "qemu").rmdir()
    (out / "src").write_text("mine")
    with pytest.raises(FolderError, match="src: a file mpcgen did not write"):
        install_folder(out, writer({"a.c": "2", "src/x.c": "1"}), "controller")
    # mpcgen's own files are replaced as before
    (out / "src").unlink()
    install_folder(out, writer({"a.c": "2", "qemu/Makefile": "mpcgen's"}), "controller")
    install_folder(out, writer({"a.c": "3", "qemu/Makefile": "mpcgen's again"}), "controller")
    assert (out / "qemu" / "Makefile").read_text() == "mpcgen's again"


def test_regenerating_for_qemu_refuses_the_users_qemu_makefile(tmp_path):
    out = tmp_path / "tank"
    assert run_mpcgen("generate", ROOT / "problems/tank_ogpc.toml", "-o", out, cwd=tmp_path).returncode == 0
    (out / "qemu").mkdir()
    (out / "qemu" / "Makefile").write_text("my own firmware build\n")
    r = run_mpcgen("generate", ROOT / "problems/tank_ogpc.toml", "-o", out, "--target", "cortex-m4-qemu",
                   cwd=tmp_path)
    line = one_line(r)
    assert f"{out / 'qemu' / 'Makefile'}: a file mpcgen did not write" in line, line
    assert (out / "qemu" / "Makefile").read_text() == "my own firmware build\n"
    assert "qemu/Makefile" not in manifest_files(out)


def test_an_output_folder_given_as_a_symbolic_link_is_written_into_its_target(tmp_path):
    target = install_folder(tmp_path / "real", writer({"a.c": "1"}), "controller")
    link = tmp_path / "link"
    link.symlink_to(target)
    install_folder(link, writer({"a.c": "2"}), "controller")
    assert link.is_symlink() and os.path.realpath(link) == str(target)
    assert (target / "a.c").read_text() == "2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]
    # from the command line too
    r = run_mpcgen("generate", ROOT / "problems/tank_ogpc.toml", "-o", link, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert link.is_symlink() and (target / "tank_ogpc.json").is_file()


@pytest.mark.parametrize("where", [".", "..", "sub/.."])
def test_out_at_the_current_folder_or_above_is_one_clear_line(tmp_path, where):
    here = tmp_path / "here"
    here.mkdir()
    r = run_mpcgen("generate", ROOT / "problems/tank_ogpc.toml", "-o", where, cwd=here)
    line = one_line(r)
    assert line.startswith(f"mpcgen: error: {where}: is the current folder or one of its "
                           "parents"), line
    assert "-o generated/NAME" in line and "not made by mpcgen" not in line
    assert list(here.iterdir()) == []


def test_bench_out_refuses_a_users_report_before_timing_anything(tmp_path):
    (tmp_path / "bench.md").write_text("# my benchmark notes\n")
    r = run_mpcgen("bench", ROOT / "problems/tank_ogpc_constrained.toml", "--out", tmp_path, "--no-scaling",
                   "--no-footprint", "--repeat", "1", cwd=tmp_path)
    line = one_line(r)
    assert f"{tmp_path / 'bench.md'}: exists and was not written by mpcgen bench" in line, line
    assert (tmp_path / "bench.md").read_text() == "# my benchmark notes\n"
    (tmp_path / "bench.md").unlink()
    (tmp_path / "bench.json").write_text('{"mine": 1}\n')
    assert "bench.json: exists and was not written" in one_line(
        run_mpcgen("bench", "--out", tmp_path, cwd=tmp_path))


def test_the_reports_mpcgen_wrote_are_recognised_as_its_own(tmp_path):
    from mpcgen.app.reproduce import check_out as reproduce_check
    from mpcgen.bench.report import check_out as bench_check

    bench_check(ROOT / "generated" / "bench")
    reproduce_check(ROOT / "generated" / "reproduce")
    bench_check(tmp_path / "new")                    # nothing there yet
    (tmp_path / "reproduce.md").write_text("my notes\n")
    assert "reproduce.md: exists and was not written by mpcgen reproduce" in one_line(
        run_mpcgen("reproduce", "--out", tmp_path, cwd=tmp_path))


def test_verify_leaves_no_build_folder_in_the_temporary_folder(tmp_path, monkeypatch):
    out = tmp_path / "tank"
    assert run_mpcgen("generate", ROOT / "problems/tank_ogpc_constrained.toml", "-o", out,
                      cwd=tmp_path).returncode == 0
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", None)          # gettempdir() reads TMPDIR again
    try:
        r = run_mpcgen("verify", out, "--samples", "20", cwd=ROOT)
        assert r.returncode == 0, r.stdout + r.stderr
        gc.collect()
        assert sorted(p.name for p in tmp.iterdir()) == []
        from mpcgen.compiled import CController

        c = CController(out)
        built = c.lib_path.parent
        assert built.parent == tmp and built.is_dir()
        del c
        gc.collect()
        assert not built.exists()
        with CController(out) as c:
            built = c.lib_path.parent
        assert not built.exists()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
