"""Instructions per solve, counted by ``valgrind --tool=callgrind``.

Instruction counts do not depend on the machine's load, so they are the
benchmark's most stable figure.  The drivers of :mod:`mpcgen.bench.c_driver`
and :mod:`mpcgen.bench.osqp_codegen` put each solve in a non-inlined
function ``bench_solve``; callgrind runs the driver once with

    --collect-atstart=no --toggle-collect=bench_solve --dump-after=bench_solve

so each solve is one profile dump holding only that solve's cost, and
:func:`count_instructions` reads the ``totals:`` line of each dump, in order
(warm pass, then cold pass).
"""

from __future__ import annotations

import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .native import BenchError, run_driver
from .rows import Stats

__all__ = ["valgrind_available", "count_instructions", "parse_dumps", "instruction_stats"]

FUNCTION = "bench_solve"


def valgrind_available():
    """Whether valgrind is on the PATH."""
    return shutil.which("valgrind") is not None


def parse_dumps(folder, stem="cg.out"):
    """The ``totals:`` of every numbered dump ``STEM.N`` in a folder, in order of N."""
    folder = Path(folder)
    found = []
    for path in folder.glob(f"{stem}.*"):
        suffix = path.name[len(stem) + 1:]
        if not suffix.isdigit():
            continue
        total = None
        for line in path.read_text(errors="replace").splitlines():
            if line.startswith("totals:") or (total is None and line.startswith("summary:")):
                m = re.match(r"\w+:\s*(\d+)", line)
                if m:
                    total = int(m.group(1))
        if total is None:
            raise BenchError(f"{path}: no totals line in the callgrind dump")
        found.append((int(suffix), total))
    return np.array([t for _, t in sorted(found)], dtype=float)


def count_instructions(cmd, K, modes="wc", workdir=None, timeout=900):
    """Run a driver command under callgrind and return instructions per solve.

    Parameters
    ----------
    cmd : list of str
        The driver command line (input, output, modes).
    K : int
        Length of the sequence.
    modes : str
        The driver's modes, in the order it runs them.
    workdir : str or Path, optional

    Returns
    -------
    dict
        ``{"warm": ndarray (K,), "cold": ndarray (K,)}`` (the modes run).
    """
    if not valgrind_available():
        raise BenchError("valgrind is not installed")
    work = Path(tempfile.mkdtemp(prefix="mpcgen_cg_", dir=workdir))
    run_driver(["valgrind", "--tool=callgrind", "--collect-atstart=no", f"--toggle-collect={FUNCTION}",
                f"--dump-after={FUNCTION}", f"--callgrind-out-file={work / 'cg.out'}", *cmd], timeout=timeout)
    counts = parse_dumps(work)
    shutil.rmtree(work, ignore_errors=True)
    if counts.size != K * len(modes):
        raise BenchError(f"callgrind wrote {counts.size} solve profiles, expected {K * len(modes)}")
    names = {"w": "warm", "c": "cold"}
    return {names[m]: counts[i * K:(i + 1) * K] for i, m in enumerate(modes)}


def instruction_stats(counts):
    """``{mode: Stats}`` of :func:`count_instructions` output."""
    return {mode: Stats.of(v) for mode, v in counts.items()}
