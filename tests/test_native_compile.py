"""mpcgen.native.compile: one compile function with an object cache keyed by content."""

import os

import pytest
from conftest import require_tool

from mpcgen.native.compile import CompileFailure, cache_root, compile_object, link


@pytest.fixture
def cache(tmp_path, monkeypatch):
    require_tool("cc")
    folder = tmp_path / "objects"
    monkeypatch.setenv("MPCGEN_OBJECTS", str(folder))
    return folder


def _sources(folder, value):
    (folder / "inc").mkdir(parents=True, exist_ok=True)
    (folder / "inc" / "v.h").write_text(f"#define VALUE {value}\n")
    (folder / "lib.h").write_text('#include "v.h"\nint value(void);\n')
    (folder / "lib.c").write_text('#include "lib.h"\nint value(void) { int a[VALUE]; a[0] = VALUE; return a[0]; }\n')
    (folder / "main.c").write_text('#include <stdio.h>\n#include "lib.h"\nint main(void) { printf("%d", value()); '
                                   'return 0; }\n')
    return folder / "lib.c", folder / "main.c"


def test_an_unchanged_source_is_compiled_once_and_a_changed_header_recompiles(cache, tmp_path):
    lib, _ = _sources(tmp_path / "a", 3)
    obj, su = compile_object(lib, ["-O2", "-fstack-usage"], [tmp_path / "a" / "inc"])
    assert obj.is_file() and su.is_file() and "value" in su.read_text()
    assert obj.parent.parent == cache
    mtime = obj.stat().st_mtime_ns
    again, _ = compile_object(lib, ["-O2", "-fstack-usage"], [tmp_path / "a" / "inc"])
    assert again == obj and again.stat().st_mtime_ns == mtime                     # a hit, not a rebuild
    # the same text in another folder (another generated folder) shares the object
    other, _ = _sources(tmp_path / "b", 3)
    assert compile_object(other, ["-O2", "-fstack-usage"], [tmp_path / "b" / "inc"])[0] == obj
    # a header two levels down changes the key; so do the flags
    _sources(tmp_path / "a", 4)
    assert compile_object(lib, ["-O2", "-fstack-usage"], [tmp_path / "a" / "inc"])[0] != obj
    assert compile_object(lib, ["-O1", "-fstack-usage"], [tmp_path / "a" / "inc"])[0] != obj


def test_objects_link_into_a_program_that_runs(cache, tmp_path):
    import subprocess

    lib, main = _sources(tmp_path, 7)
    objs = [compile_object(s, ["-O2"], [tmp_path / "inc"])[0] for s in (lib, main)]
    exe = link(objs, tmp_path / "prog")
    assert subprocess.run([str(exe)], capture_output=True, text=True).stdout == "7"


def test_a_compile_error_is_reported_and_not_cached(cache, tmp_path):
    src = tmp_path / "bad.c"
    src.write_text("int f(void) { return undeclared; }\n")
    with pytest.raises(CompileFailure) as exc:
        compile_object(src, ["-O2"])
    assert "undeclared" in exc.value.stderr and str(src) in exc.value.command
    assert not list(cache.rglob("*.o"))


def test_the_cache_can_be_turned_off(tmp_path, monkeypatch):
    require_tool("cc")
    monkeypatch.setenv("MPCGEN_OBJECTS", "off")
    root = cache_root()
    assert root != tmp_path and os.path.isdir(root)                  # private to the process, removed at exit
    lib, _ = _sources(tmp_path, 2)
    obj, _ = compile_object(lib, ["-O2"], [tmp_path / "inc"], out=tmp_path / "out" / "lib.o")
    assert obj == tmp_path / "out" / "lib.o" and obj.is_file()


def test_relative_paths_are_those_of_the_callers_folder(cache, tmp_path, monkeypatch):
    lib, _ = _sources(tmp_path / "rel", 5)
    monkeypatch.chdir(tmp_path)
    obj, _ = compile_object("rel/lib.c", ["-O2"], ["rel/inc"])
    assert obj.is_file()
