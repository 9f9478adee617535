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


def shared_run(key, *args):
    """``python -m mpcgen ARGS`` run once per session in a real process (stdout purity included) and shared
    by every test that reads it; ``{out}`` in ARGS is replaced by the run's own output folder.

    Returns ``(completed, out)``: the :class:`subprocess.CompletedProcess`-like record (``returncode``,
    ``stdout``, ``stderr``) and the output folder.
    """
    import json
    import subprocess
    import sys
    from types import SimpleNamespace

    base = _shared() / "runs"
    base.mkdir(parents=True, exist_ok=True)
    out = base / key
    record = base / f"{key}.json"
    with open(base / f".{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not record.is_file():
            argv = [str(a).replace("{out}", str(out)) for a in args]
            res = subprocess.run([sys.executable, "-m", "mpcgen", *argv], capture_output=True, text=True, cwd=ROOT)
            record.write_text(json.dumps({"returncode": res.returncode, "stdout": res.stdout, "stderr": res.stderr}))
    return SimpleNamespace(**json.loads(record.read_text())), out


def reproduce_run():
    """``mpcgen reproduce --out OUT --json``, once per session."""
    return shared_run("reproduce", "reproduce", "--out", "{out}", "--json")


def tank_bench_run():
    """``mpcgen bench problems/tank_ogpc_constrained.toml`` against every solver, 12 steps, once per session."""
    return shared_run("bench_tank", "bench", ROOT / "problems" / "tank_ogpc_constrained.toml", "--repeat", "1",
                      "--steps", "12", "--no-scaling", "--no-footprint", "--json", "--out", "{out}")
