"""The README's reliability table names tests that exist (issue 16): each row stays backed by a test."""

import ast
import re

from conftest import ROOT


def _rows():
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Reliability\n", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ") and not ln.startswith("| ---")][1:]
    assert len(rows) >= 15
    return rows


def _functions(path):
    tree = ast.parse(path.read_text())
    return {node.name for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))}


def test_every_row_of_the_reliability_table_names_existing_tests():
    for row in _rows():
        refs = re.findall(r"`(test_[a-z0-9_]+\.py)::(test_[a-z0-9_]+)`", row.split(" | ")[-1])
        assert refs, f"a row names no test: {row}"
        for module, name in refs:
            path = ROOT / "tests" / module
            assert path.is_file(), f"{module} does not exist ({row[:60]})"
            assert name in _functions(path), f"{module}::{name} does not exist"
