"""Shared fixtures: paths of the repository and its models."""

import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"


def require_tool(name):
    """Skip when a tool is absent locally; fail in CI (CI=true), where .ci/run installs it."""
    if shutil.which(name) is None:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{name} is required in CI but is not installed")
        pytest.skip(f"{name} is not installed")


@pytest.fixture
def models_dir():
    return MODELS
