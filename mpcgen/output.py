"""Writing result files safely: to a temporary file beside the target, then moved into place."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import MpcgenError

__all__ = ["atomic_write_bytes", "atomic_write_text", "refuse_foreign_files"]


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` so that a reader never sees a half-written file.

    Raises
    ------
    MpcgenError
        If the folder does not exist or cannot be written.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise MpcgenError(f"{path}: folder {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except OSError as exc:
        raise MpcgenError(f"{path}: cannot write: {exc.strerror}") from None


def atomic_write_text(path, text):
    """:func:`atomic_write_bytes` for text (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def refuse_foreign_files(folder, recognisers, command):
    """Refuse an output folder holding a file at a name ``command`` writes that ``command`` did not write.

    Parameters
    ----------
    folder : path
        The ``--out`` folder (it need not exist yet).
    recognisers : dict
        ``{file name: is_ours(text) -> bool}``: whether a file's text is one ``command`` wrote.
    command : str
        Named in the error, e.g. ``"mpcgen bench"``.

    Raises
    ------
    MpcgenError
        ``folder`` is a file, or one of the files exists and is a folder, is not UTF-8 text, or is not
        recognised: one line naming it.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise MpcgenError(f"{folder}: exists and is not a folder")
    for name, is_ours in recognisers.items():
        path = folder / name
        if not (path.exists() or path.is_symlink()):
            continue
        if path.is_dir():
            raise MpcgenError(f"{path}: is a folder, where {command} writes a file; choose another output folder")
        try:
            ours = bool(is_ours(path.read_text(encoding="utf-8")))
        except (OSError, UnicodeDecodeError, ValueError):
            ours = False
        if not ours:
            raise MpcgenError(f"{path}: exists and was not written by {command}; refusing to overwrite it; "
                              "choose another output folder")
