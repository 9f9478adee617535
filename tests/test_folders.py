"""Output folders (issue 16 item 13): whole or not at all, the user's files kept, unique temporaries."""

import json
import os
import subprocess
import sys

import pytest

from mpcgen.errors import FolderError
from mpcgen.folders import MANIFEST, install_folder, manifest_files, remove_stale_temporaries


def writer(files):
    def write(tmp):
        for rel, text in files.items():
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp / rel).write_text(text)
    return write


def test_a_new_folder_gets_a_manifest_of_what_mpcgen_wrote(tmp_path):
    out = install_folder(tmp_path / "out", writer({"a.c": "1", "src/b.h": "2"}), "controller")
    assert sorted(manifest_files(out)) == ["a.c", "src/b.h"]
    assert json.loads((out / MANIFEST).read_text())["kind"] == "controller"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_regenerating_keeps_the_users_files_and_drops_mpcgens_old_ones(tmp_path):
    out = install_folder(tmp_path / "out", writer({"a.c": "1", "old.c": "x"}), "controller")
    (out / "notes.txt").write_text("mine")
    (out / "sub").mkdir()
    (out / "sub" / "mine.c").write_text("mine too")
    install_folder(out, writer({"a.c": "2"}), "controller")
    assert (out / "a.c").read_text() == "2"
    assert not (out / "old.c").exists()
    assert (out / "notes.txt").read_text() == "mine" and (out / "sub" / "mine.c").read_text() == "mine too"
    assert manifest_files(out) == ["a.c"]


def test_a_folder_mpcgen_did_not_write_is_refused(tmp_path):
    out = tmp_path / "theirs"
    out.mkdir()
    (out / "x.json").write_text('{"generator": "mpcgen"}')      # a JSON that says mpcgen is not a manifest
    with pytest.raises(FolderError, match="was not made by mpcgen"):
        install_folder(out, writer({"a.c": "1"}), "controller")
    assert sorted(p.name for p in out.iterdir()) == ["x.json"]


def test_a_failing_write_leaves_the_old_folder_and_no_temporary(tmp_path):
    out = install_folder(tmp_path / "out", writer({"a.c": "1"}), "controller")

    def broken(tmp):
        (tmp / "a.c").write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        install_folder(out, broken, "controller")
    assert (out / "a.c").read_text() == "1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_killed_writers_temporary_is_removed_by_the_next_run(tmp_path):
    # a process that creates its temporary folder and is killed -9 before renaming it
    code = ("import os, tempfile, time; "
            f"tempfile.mkdtemp(prefix='.out.tmp-' + str(os.getpid()) + '-', dir={str(tmp_path)!r}); "
            "os.kill(os.getpid(), 9)")
    subprocess.run([sys.executable, "-c", code], check=False)
    stale = [p for p in tmp_path.iterdir() if p.name.startswith(".out.tmp-")]
    assert len(stale) == 1
    install_folder(tmp_path / "out", writer({"a.c": "1"}), "controller")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_live_writers_temporary_is_left_alone(tmp_path):
    live = tmp_path / f".out.tmp-{os.getppid()}-abc"
    live.mkdir()
    assert remove_stale_temporaries(tmp_path) == []
    assert live.exists()


def test_sigterm_while_writing_removes_the_temporary(tmp_path):
    code = f"""
import os, signal, time
from pathlib import Path
from mpcgen.folders import install_folder

def write(tmp):
    (tmp / "a.c").write_text("x")
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(5)

install_folder(Path({str(tmp_path / 'out')!r}), write, "controller")
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 128 + 15, res.stderr
    assert list(tmp_path.iterdir()) == []


def test_concurrent_writers_use_their_own_temporaries(tmp_path):
    code = f"""
import sys
from pathlib import Path
from mpcgen.folders import install_folder

def write(tmp):
    for i in range(200):
        (tmp / f"f{{i}}.c").write_text(sys.argv[1])

for _ in range(5):
    install_folder(Path({str(tmp_path / 'out')!r}), write, "controller")
"""
    procs = [subprocess.Popen([sys.executable, "-c", code, str(k)], stderr=subprocess.PIPE, text=True)
             for k in range(3)]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    out = tmp_path / "out"
    assert len(manifest_files(out)) == 200
    assert len({(out / f"f{i}.c").read_text() for i in range(200)}) == 1     # one writer's folder, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_writer_killed_between_the_renames_gets_its_old_folder_back(tmp_path):
    old = install_folder(tmp_path / "out", writer({"a.c": "old"}), "controller")
    backup = tmp_path / ".out.old-999999999-xyz"          # no such process
    backup.mkdir()
    os.replace(old, backup / "folder")
    install_folder(tmp_path / "other", writer({"b.c": "1"}), "controller")   # a run into the same parent
    remove_stale_temporaries(tmp_path)
    assert (tmp_path / "out" / "a.c").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other", "out"]
