"""Writing result files safely: to a temporary file beside the target, then moved into place."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import MpcgenError

__all__ = ["atomic_write_bytes", "atomic_write_text"]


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
