"""The README's Python route runs exactly as printed (issue 11, item 14)."""

import re
import shutil
import subprocess
import sys

from conftest import ROOT


def _route_code():
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## The Python route\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "the Python route section holds one python block"
    return blocks[0]


def test_the_readme_python_route_runs_as_printed(tmp_path):
    # from a copy of the repository's root (models/ beside it), so that build/ lands in tmp_path
    shutil.copytree(ROOT / "models", tmp_path / "models")
    (tmp_path / "route.py").write_text(_route_code())
    res = subprocess.run([sys.executable, "route.py"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "C equals the Python step on 20 samples" in res.stdout
    assert re.search(r"y\(end\) = 1\.00\d\d, max u = 0\.800", res.stdout), res.stdout
    assert (tmp_path / "build" / "tank_route" / "include").is_dir()
