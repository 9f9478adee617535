"""Test programs built from a generated folder through mpcgen's object cache (each source compiled once
per flag set for the whole session: the fixed solver of every folder is one object)."""

from mpcgen.native.compile import compile_object, link


def build_program(folder, extra_sources, exe, flags):
    """Compile ``folder/src/*.c`` and ``extra_sources`` with ``flags`` (plus ``-std=c99`` when absent) and
    link them, with the same flags (sanitizers) and ``-lm``, into ``exe``."""
    flags = list(flags) if "-std=c99" in flags else ["-std=c99", *flags]
    includes = [folder / "include", folder / "src"]
    sources = [*extra_sources, *sorted((folder / "src").glob("*.c"))]
    objs = [compile_object(s, flags, includes)[0] for s in sources]
    return link(objs, exe, flags=flags)
