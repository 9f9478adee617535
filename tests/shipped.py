"""The shipped problems' generated folders, built once per test session and shared by every module and
xdist worker (under a file lock in the session's folder, ``MPCGEN_TEST_SHARED``, set by conftest).

The folders are read-only for the tests: a test that edits a folder copies it first."""

import fcntl
import os
import tempfile
from pathlib import Path

from conftest import ROOT


def _shared():
    folder = os.environ.get("MPCGEN_TEST_SHARED")
    if not folder:                                   # run outside pytest's configure hook
        folder = tempfile.mkdtemp(prefix="mpcgen_test_shared_")
        os.environ["MPCGEN_TEST_SHARED"] = folder
    return Path(folder)


def shipped_folder(name, precision="double", target="host"):
    """``problems/NAME.toml`` generated with this precision and target (generated once per session)."""
    from mpcgen.codegen import generate

    base = _shared() / "shipped"
    base.mkdir(parents=True, exist_ok=True)
    out = base / f"{name}_{precision}_{target}"
    with open(base / f".{out.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / f"{name}.json").is_file():
            generate(ROOT / "problems" / f"{name}.toml", out=out, precision=precision, target=target)
    return out
