"""models/TUTORIAL.md runs as printed: every python block in order in one namespace, in an empty folder.

A fenced block whose info string names a file (```python models/heated_tank.py, ```toml
problems/heated_tank.toml) is saved under that name first (a python one is then run as well); a
```text block right after a python block is what that block prints, compared exactly; the
``mpcgen ...`` lines of the ```sh blocks then run in the same folder and must exit 0.  Run this file
as a script (``python tests/test_tutorial.py``) to rewrite the page's text blocks from a fresh run.
"""

import contextlib
import io
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "models" / "TUTORIAL.md"
FENCE = re.compile(r"^```(\w+)(?: (\S+))?\n(.*?)^```$", re.M | re.S)


def blocks(text):
    """The fenced blocks in order: (language, file name or None, body, match span)."""
    return [(m.group(1), m.group(2), m.group(3), m.span()) for m in FENCE.finditer(text)]


def run_page(text, folder):
    """Run the page in ``folder``; returns [(index of a python block, what it printed)] in order."""
    namespace = {"__name__": "__tutorial__"}
    printed = []
    here = os.getcwd()
    os.chdir(folder)
    try:
        for i, (lang, name, body, _) in enumerate(blocks(text)):
            if name is not None:
                path = Path(folder) / name
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(body)
            if lang == "python":
                out = io.StringIO()
                with contextlib.redirect_stdout(out):
                    exec(compile(body, f"{PAGE.name} block {i}", "exec"), namespace)
                printed.append((i, out.getvalue()))
    finally:
        os.chdir(here)
    return printed


def shown(text):
    """{index of a python block: the text block right after it}."""
    bs = blocks(text)
    return {i: bs[i + 1][2] for i in range(len(bs) - 1)
            if bs[i][0] == "python" and bs[i + 1][0] == "text" and text[bs[i][3][1]:bs[i + 1][3][0]].strip() == ""}


def commands(text):
    """The ``mpcgen ...`` lines of the page's ``sh`` blocks, as argument lists."""
    import shlex

    return [shlex.split(line)[1:] for lang, _, body, _ in blocks(text) if lang == "sh"
            for line in body.splitlines() if line.startswith("mpcgen ")]


def test_the_tutorial_runs_as_printed(tmp_path):
    text = PAGE.read_text()
    assert len(blocks(text)) >= 12
    expected = shown(text)
    printed = run_page(text, tmp_path)
    assert expected, "the page shows no output"
    for i, out in printed:
        assert out == expected.get(i, ""), (f"block {i} printed\n{out}\nthe page shows\n{expected.get(i, '')}")
    assert set(expected) <= {i for i, _ in printed}
    assert (tmp_path / "build" / "heated_tank" / "include").is_dir()
    assert (tmp_path / "studies" / "heated_tank_heater_weight" / "report.md").is_file()
    from clirun import run_mpcgen

    cmds = commands(text)
    assert [c[0] for c in cmds] == ["check", "simulate", "generate", "verify", "study"]
    for args in cmds:
        res = run_mpcgen("-q", *args, cwd=tmp_path)
        assert res.returncode == 0, (args, res.stdout, res.stderr)
        if args[0] == "verify":
            assert res.stdout.splitlines()[-1] == "verify generated/heated_tank: ok", res.stdout
    assert (tmp_path / "heated_tank.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "studies" / "cli" / "runs.csv").is_file()


def test_the_readme_links_the_tutorial():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("\n## The Python route\n", 1)[1].split("\n## ", 1)[0]
    assert "(models/TUTORIAL.md)" in section


if __name__ == "__main__":                          # rewrite the page's text blocks from a fresh run
    import tempfile

    sys.path.insert(0, str(ROOT))
    text = PAGE.read_text()
    with tempfile.TemporaryDirectory() as tmp:
        printed = dict(run_page(text, tmp))
    bs = blocks(text)
    pieces, last = [], 0
    for i in sorted(shown(text)):
        start, end = bs[i + 1][3]
        pieces += [text[last:start], f"```text\n{printed[i]}```"]
        last = end
    PAGE.write_text("".join(pieces) + text[last:])
    print(f"rewrote {len(shown(text))} text blocks of {PAGE}")
