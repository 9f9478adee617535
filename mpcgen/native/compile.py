"""One home for compiling C: every object file of mpcgen goes through :func:`compile_object`.

Objects are cached by content: the key is the compiler (its resolved path and
``--version``), the flags, the source text and the text of every header it
includes with quotes (found recursively in the source's folder and the include
folders; ``<...>`` headers belong to the compiler and are covered by its
version).  The fixed solver source is therefore compiled once per precision
and flag set, not once per generated folder, and a folder generated twice is
compiled once.  ``-fstack-usage`` output (``.su``) is cached with its object.

The cache lives in ``$MPCGEN_OBJECTS``, else ``$MPCGEN_CACHE/objects`` (default
``~/.cache/mpcgen/objects``); with ``MPCGEN_OBJECTS=off`` or ``MPCGEN_CACHE=off`` nothing outlives the
process (its objects go to a private folder removed at exit).  Entries are written to a temporary
name and renamed into place, so concurrent processes never read half an object.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path

__all__ = ["CompileFailure", "cache_root", "compile_object", "link", "compiler_identity"]

_INCLUDE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*"([^"]+)"', re.MULTILINE)


class CompileFailure(Exception):
    """The compiler exited non-zero; ``command`` and ``stderr`` say how.

    Callers turn it into their own error (:class:`~mpcgen.errors.BuildError`,
    :class:`~mpcgen.errors.CodegenError`, :class:`~mpcgen.errors.BenchError`).
    """

    def __init__(self, command, stderr):
        super().__init__(stderr)
        self.command = [str(c) for c in command]
        self.stderr = stderr


_PRIVATE = []


def cache_root():
    """The object cache folder; with ``MPCGEN_CACHE=off`` a folder of this process's, removed at exit."""
    given = os.environ.get("MPCGEN_OBJECTS")
    if given and given.strip().lower() not in ("off", "0", "no", "false"):
        return Path(given)
    base = os.environ.get("MPCGEN_CACHE")
    if (given or base or "").strip().lower() in ("off", "0", "no", "false"):
        if not _PRIVATE:
            _PRIVATE.append(Path(tempfile.mkdtemp(prefix="mpcgen_objects_")))
            atexit.register(shutil.rmtree, str(_PRIVATE[0]), True)
        return _PRIVATE[0]
    base = base or os.path.join(os.path.expanduser("~"), ".cache", "mpcgen")
    return Path(base) / "objects"


@lru_cache(maxsize=None)
def compiler_identity(cc):
    """``(resolved path, first line of --version)`` of a compiler command; raises FileNotFoundError."""
    path = shutil.which(cc)
    if path is None:
        raise FileNotFoundError(cc)
    res = subprocess.run([path, "--version"], capture_output=True, text=True)
    first = (res.stdout or res.stderr).splitlines()
    return os.path.realpath(path), first[0] if first else ""


def _header_texts(source, include_dirs):
    """(name, bytes) of every quoted include reached from ``source``, in a stable order."""
    seen, out, todo = set(), [], [Path(source)]
    while todo:
        current = todo.pop()
        try:
            text = current.read_text(errors="replace")
        except OSError:
            continue
        for name in _INCLUDE.findall(text):
            for folder in (current.parent, *include_dirs):
                cand = Path(folder) / name
                if cand.is_file():
                    key = os.path.realpath(cand)
                    if key not in seen:
                        seen.add(key)
                        out.append((name, cand.read_bytes()))
                        todo.append(cand)
                    break
            else:
                out.append((name, b"<not found>"))
    return sorted(out)


def _key(cc, flags, source, include_dirs):
    h = hashlib.sha256()
    for part in (*compiler_identity(cc), *flags):
        h.update(part.encode() + b"\0")
    h.update(Path(source).read_bytes() + b"\0")
    for name, data in _header_texts(source, include_dirs):
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return h.hexdigest()


def compile_object(source, flags=(), include_dirs=(), cc="cc", out=None):
    """Compile one C source into an object file, through the content cache.

    Parameters
    ----------
    source : str or Path
        The ``.c`` file.
    flags : sequence of str
        Compiler flags (``-c`` and ``-o`` are added; ``-I`` of ``include_dirs`` too).
    include_dirs : sequence of str or Path
        Folders for ``-I`` (searched, after the source's own folder, for the key's headers).
    cc : str
        The compiler command.
    out : str or Path, optional
        Copy the object here (with its ``.su`` beside it when ``-fstack-usage`` is given);
        by default the cached path is returned (do not modify it).

    Returns
    -------
    (Path, Path or None)
        The object file and its stack-usage file (None without ``-fstack-usage``).

    Raises
    ------
    FileNotFoundError
        The compiler is not installed.
    CompileFailure
        The compiler exited non-zero (nothing is cached).
    """
    source = Path(source).resolve()               # the compiler runs in a private folder
    flags = [str(f) for f in flags]
    include_dirs = [Path(d).resolve() for d in include_dirs]
    stack = "-fstack-usage" in flags
    root = cache_root()
    key = _key(cc, flags, source, include_dirs)
    obj = root / key[:2] / f"{key}.o"
    su = obj.with_suffix(".su")
    if not (obj.is_file() and (not stack or su.is_file())):
        _compile_into(cc, flags, source, include_dirs, obj, su if stack else None)
    if out is None:
        return obj, su if stack else None
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(obj, out)
    if not stack:
        return out, None
    shutil.copyfile(su, out.with_suffix(".su"))
    return out, out.with_suffix(".su")


def _compile_into(cc, flags, source, include_dirs, obj, su):
    """Compile in a private folder, then rename the results into the cache (the .su first)."""
    tmp = Path(tempfile.mkdtemp(prefix="mpcgen_cc_"))
    try:
        built = tmp / (Path(source).stem + ".o")
        cmd = [compiler_identity(cc)[0], *flags, *[f"-I{d}" for d in include_dirs], "-c", str(source),
               "-o", str(built)]
        res = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        if res.returncode != 0:
            raise CompileFailure(cmd, res.stderr.strip())
        obj.parent.mkdir(parents=True, exist_ok=True)
        staged = obj.parent / f".{obj.stem}.{os.getpid()}"
        if su is not None:
            built_su = built.with_suffix(".su")
            if not built_su.is_file():
                built_su.write_text("")
            shutil.move(str(built_su), f"{staged}.su")
            os.replace(f"{staged}.su", su)
        shutil.move(str(built), f"{staged}.o")
        os.replace(f"{staged}.o", obj)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def link(objects, out, flags=(), libs=("-lm",), cc="cc"):
    """Link object files into ``out`` (an executable, or a shared library with ``-shared`` in ``flags``).

    Raises
    ------
    FileNotFoundError
        The compiler is not installed.
    CompileFailure
        The linker exited non-zero.
    """
    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [compiler_identity(cc)[0], *map(str, flags), *(str(Path(o).resolve()) for o in objects), "-o", str(out),
           *libs]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise CompileFailure(cmd, res.stderr.strip())
    return out
