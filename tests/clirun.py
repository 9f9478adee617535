"""``mpcgen`` run in the test's own process, with what a subprocess would show.

A subprocess costs a Python start and the imports of CasADi, SciPy and matplotlib (about 1.5 s of CPU)
for every call; most CLI tests check only exit codes and text.  :func:`run_mpcgen` invokes the click
command in process and returns what :func:`subprocess.run` would: the exit code, stdout, and stderr
with what a real process would have printed there, so that assertions keep their strength:

- an uncaught exception becomes its traceback on stderr and exit code 1 (as Python's own handler does);
- Python warnings are printed on stderr as the default filters of a fresh interpreter would show
  them (once per place; DeprecationWarning only from ``__main__``).

Kept as real subprocesses elsewhere: exit codes and stdout purity of the console script, output that C
writes on file descriptor 1, start-up, and anything that starts processes of its own (studies).
"""

import os
import traceback
import warnings
from dataclasses import dataclass

from conftest import ROOT

_HIDDEN = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)


@dataclass
class Completed:
    """What :func:`subprocess.run` returns, for the assertions written against it."""

    returncode: int
    stdout: str
    stderr: str


def run_mpcgen(*args, cwd=ROOT):
    """``python -m mpcgen ARGS`` in process (see the module); ``cwd`` is the working folder."""
    from click.testing import CliRunner

    from mpcgen.cli import cli

    runner = CliRunner()
    here = os.getcwd()
    os.chdir(cwd)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = runner.invoke(cli, [str(a) for a in args], prog_name="mpcgen", catch_exceptions=True)
    finally:
        os.chdir(here)
    stderr = res.stderr
    seen = set()
    for w in caught:
        where = (str(w.message), w.category, w.filename, w.lineno)
        if where in seen or (issubclass(w.category, _HIDDEN) and "__main__" not in w.filename):
            continue
        seen.add(where)
        stderr += warnings.formatwarning(w.message, w.category, w.filename, w.lineno, w.line)
    code = res.exit_code
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        stderr += "Traceback (most recent call last):\n" + "".join(
            traceback.format_exception(type(res.exception), res.exception, res.exception.__traceback__)[1:])
        code = 1
    return Completed(int(code or 0), res.stdout, stderr)
