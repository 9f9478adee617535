"""The README's reliability tables name tests that exist (issue 16): each row stays backed by a test."""

import ast
import re

from conftest import ROOT


def _tables():
    """(default module or None, rows) per table of the Reliability section."""
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Reliability\n", 1)[1].split("\n## ", 1)[0]
    tables, rows, header = [], None, None
    for line in section.splitlines() + [""]:
        if line.startswith("| ") and rows is None:
            header, rows = line, []
        elif line.startswith("| ---"):
            continue
        elif line.startswith("| "):
            rows.append(line)
        elif rows is not None:
            module = re.search(r"`tests/(test_[a-z0-9_]+\.py)`", header)
            tables.append((module.group(1) if module else None, rows))
            rows = None
    return tables


def _functions(path):
    tree = ast.parse(path.read_text())
    return {node.name for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))}


def test_every_row_of_the_reliability_tables_names_existing_tests():
    tables = _tables()
    assert len(tables) >= 2 and sum(len(rows) for _, rows in tables) >= 25
    for default, rows in tables:
        for row in rows:
            cell = row.rstrip(" |").split(" | ")[-1]
            refs = re.findall(r"`(?:(test_[a-z0-9_]+\.py)::)?(test_[a-z0-9_]+)`", cell)
            assert refs, f"a row names no test: {row}"
            for module, name in refs:
                module = module or default
                assert module, f"no module for {name}"
                path = ROOT / "tests" / module
                assert path.is_file(), f"{module} does not exist ({row[:60]})"
                assert name in _functions(path), f"{module}::{name} does not exist"
