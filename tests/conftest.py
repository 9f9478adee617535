"""Shared fixtures: paths of the repository and its models."""

import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"


def pytest_configure(config):
    """One object cache for the whole session (:mod:`mpcgen.native.compile`): set in the controlling
    process before the xdist workers start, so the workers and every ``python -m mpcgen`` they run
    share it; each distinct C source is compiled once per flag set.  Nothing is downloaded by a test
    (``MPCGEN_NO_DOWNLOAD``): the DAQP sources come from ``MPCGEN_DAQP_SDIST`` or the cache."""
    if hasattr(config, "workerinput") or os.environ.get("MPCGEN_OBJECTS"):
        return
    import tempfile

    folder = tempfile.mkdtemp(prefix="mpcgen_test_session_")
    os.environ["MPCGEN_OBJECTS"] = os.path.join(folder, "objects")
    os.environ["MPCGEN_TEST_SHARED"] = folder                   # tests/shipped.py: the shipped folders
    os.environ.setdefault("MPCGEN_NO_DOWNLOAD", "1")
    _SESSION_OBJECTS.append(folder)


_SESSION_OBJECTS = []


def pytest_unconfigure(config):
    for folder in _SESSION_OBJECTS:
        shutil.rmtree(folder, ignore_errors=True)
        os.environ.pop("MPCGEN_OBJECTS", None)


def require_tool(name):
    """Skip when a tool is absent locally; fail in CI (CI=true), where .ci/run installs it."""
    if shutil.which(name) is None:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{name} is required in CI but is not installed")
        pytest.skip(f"{name} is not installed")


@pytest.fixture
def models_dir():
    return MODELS


@pytest.fixture(scope="session")
def tank():
    """The two tanks of Kobayashi et al. 1999 (eqs 42-43, the printed matrices), ZOH at Ts = 2 s (section 3.2)."""
    import mpcgen

    return mpcgen.load_model(MODELS / "two_tank.py").linearize().discretize(2.0)


#: Modules whose every test compiles generated C or runs it under QEMU: slow as a whole.
SLOW_MODULES = ("test_codegen", "test_qemu", "test_firmware")


def _slow_tests():
    path = Path(__file__).with_name("slow_tests.txt")
    lines = (ln.strip() for ln in path.read_text().splitlines())
    return {ln for ln in lines if ln and not ln.startswith("#")}


def pytest_collection_modifyitems(config, items):
    """Mark the slow tests (``-m "not slow"`` runs the rest in under two minutes; CI runs everything)."""
    slow = _slow_tests()
    for item in items:
        module = Path(str(item.fspath)).name
        name = f"{module}::{item.originalname or item.name}"
        if module.startswith(SLOW_MODULES) or name in slow:
            item.add_marker(pytest.mark.slow)
