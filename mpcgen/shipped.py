"""The shipped examples: the models, problem files and studies, found from a wheel as from the repository.

The repository's ``models/``, ``problems/`` (with ``problems/README.md`` and ``problems/studies/``) and
the bench's own problems (``mpcgen/bench/problems/``) are the one copy in git; ``mpcgen/examples/``
holds symbolic links to them, laid out as in the repository, and the package data of
``pyproject.toml`` puts the files behind the links into a wheel, so that every relative path between
them (a problem's ``path = "../models/two_tank.py"``, a study's ``base``) holds in both places.
:func:`examples_root` is that folder: ``mpcgen/examples/`` in an installed wheel, the repository in a
source checkout or an editable install.  ``mpcgen reproduce``, a bare ``mpcgen bench`` and the bench's
footprint table read the shipped files from there; ``mpcgen examples DIR`` (:func:`copy_examples`)
copies the models and problems out for the user to run and edit.

This module imports nothing of mpcgen at import time.
"""

from __future__ import annotations

import glob
import os
import shutil
from pathlib import Path

__all__ = ["EXAMPLE_PATTERNS", "USER_PATTERNS", "examples_root", "example_files", "copy_examples"]

#: What a wheel ships under ``mpcgen/examples/`` (glob patterns relative to the repository).
EXAMPLE_PATTERNS = ("models/*.py", "models/TUTORIAL.md", "problems/*.toml", "problems/README.md",
                    "problems/studies/*.toml", "mpcgen/bench/problems/*.toml", "mpcgen/bench/problems/*.py")
#: What ``mpcgen examples DIR`` copies out: the models with the tutorial, the problem files with their studies.
USER_PATTERNS = EXAMPLE_PATTERNS[:5]


def examples_root():
    """The folder that holds the shipped ``models/`` and ``problems/``.

    Returns
    -------
    pathlib.Path
        ``mpcgen/examples/`` of an installed wheel when it is there, else the repository around
        the package (a source checkout or an editable install; it may lack them, then the files
        read from it are reported missing by their readers).
    """
    package = Path(__file__).resolve().parent
    packaged = package / "examples"
    if (packaged / "problems").is_dir() and not (packaged / "problems").is_symlink():
        return packaged                      # a wheel: the files themselves
    return package.parent                    # a checkout: the links' targets, the repository


def example_files(patterns=USER_PATTERNS, root=None):
    """The shipped example files, as paths relative to ``root``.

    Parameters
    ----------
    patterns : sequence of str
        Glob patterns relative to ``root`` (default :data:`USER_PATTERNS`).
    root : path, optional
        Default :func:`examples_root`.

    Returns
    -------
    list of str
        Sorted POSIX paths, files only (no ``__pycache__``).
    """
    root = Path(root) if root is not None else examples_root()
    found = set()
    for pattern in patterns:
        for path in glob.glob(os.path.join(glob.escape(str(root)), pattern)):
            if os.path.isfile(path):
                found.add(Path(path).relative_to(root).as_posix())
    return sorted(found)


def copy_examples(dest):
    """Copy the shipped models and problem files into the folder ``dest`` (``mpcgen examples DIR``).

    Parameters
    ----------
    dest : path
        Created when missing; ``models/`` and ``problems/`` are written inside it.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    MpcgenError
        The examples are not installed, ``dest`` is a file, one of the files to write exists (nothing
        is written then), or a file cannot be written: one line naming it.
    """
    from .errors import MpcgenError

    root = examples_root()
    files = example_files(USER_PATTERNS, root)
    if not any(f.startswith("problems/") for f in files):
        raise MpcgenError(f"{root}: the shipped examples are not there (no problems/); reinstall mpcgen")
    dest = Path(dest)
    if dest.exists() and not dest.is_dir():
        raise MpcgenError(f"{dest}: exists and is not a folder")
    for rel in files:
        target = dest / rel
        for part in [*reversed(Path(rel).parents[:-1]), Path(rel)]:
            p = dest / part
            if p == target and (p.exists() or p.is_symlink()):
                raise MpcgenError(f"{target}: exists; refusing to overwrite it; copy the examples into a new "
                                  "or empty folder")
            if p != target and (p.exists() or p.is_symlink()) and not p.is_dir():
                raise MpcgenError(f"{p}: exists and is not a folder; copy the examples into a new or empty folder")
    written = []
    for rel in files:
        target = dest / rel
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(root / rel, target)
        except OSError as exc:
            raise MpcgenError(f"{target}: cannot write: {exc.strerror}") from None
        written.append(target)
    return written
