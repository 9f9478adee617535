"""Strict JSON on standard output for every ``--json`` command.

Two things break a JSON consumer that reads ``mpcgen ... --json``: lines that
third-party code prints on stdout while the command works (OSQP 1.x prints
"Polishing not needed" from C during solves), and non-finite numbers, which
Python's :mod:`json` writes as the non-standard ``NaN`` / ``Infinity``.

:func:`json_stdout` sends file descriptor 1 to standard error while the
command runs (so anything printed there, by Python or C, lands on stderr) and
keeps a handle on the real standard output; :func:`echo_json` writes one JSON
document there, with every non-finite number as ``null`` and numpy scalars and
arrays as plain numbers and lists (``allow_nan=False`` guarantees the result
parses with a strict parser).
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import math
import os
import sys

__all__ = ["strict", "dumps", "json_stdout", "echo_json", "quiet_native_output"]

_REAL_STDOUT = None     # a text stream on the original fd 1 while json_stdout() is active


def strict(obj):
    """``obj`` with NaN/Inf as None, numpy scalars and arrays as Python numbers and lists, tuples as lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    if isinstance(obj, dict):
        return {str(k): strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    tolist = getattr(obj, "tolist", None)       # numpy arrays and scalars
    if callable(tolist):
        return strict(tolist())
    if isinstance(obj, complex):
        return [strict(obj.real), strict(obj.imag)]
    return str(obj)


def dumps(obj, indent=None):
    """Strict JSON text of ``obj`` (see :func:`strict`)."""
    return json.dumps(strict(obj), indent=indent, allow_nan=False)


def _flush_c_stdio():
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):     # no C library to flush (not a POSIX process)
        pass


@contextlib.contextmanager
def json_stdout():
    """While active, fd 1 (and ``sys.stdout``) write to stderr; :func:`echo_json` writes to the real stdout."""
    global _REAL_STDOUT
    if _REAL_STDOUT is not None:           # nested: already redirected
        yield
        return
    try:
        fd = sys.stdout.fileno()
        err = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):   # not a real file (captured by a test runner)
        yield
        return
    sys.stdout.flush()
    _flush_c_stdio()
    saved = os.dup(fd)
    os.dup2(err, fd)
    _REAL_STDOUT = os.fdopen(os.dup(saved), "w", encoding="utf-8")
    try:
        yield
    finally:
        sys.stdout.flush()
        _flush_c_stdio()
        _REAL_STDOUT.flush()
        _REAL_STDOUT.close()
        _REAL_STDOUT = None
        os.dup2(saved, fd)
        os.close(saved)


def echo_json(obj, indent=None):
    """Write ``obj`` as one strict JSON document (and a newline) to the real standard output."""
    text = dumps(obj, indent=indent) + "\n"
    out = _REAL_STDOUT if _REAL_STDOUT is not None else sys.stdout
    out.write(text)
    out.flush()


@contextlib.contextmanager
def quiet_native_output():
    """While active, whatever C or C++ code prints on fd 1 and fd 2 is discarded (CasADi's solver
    warnings on a failed search; the caller reports the failure in its own words)."""
    try:
        fds = [sys.stdout.fileno(), sys.stderr.fileno()]
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    _flush_c_stdio()
    saved = [os.dup(fd) for fd in fds]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        _flush_c_stdio()
        for fd, keep in zip(fds, saved):
            os.dup2(keep, fd)
            os.close(keep)
        os.close(devnull)
