"""Native timing drivers: the binary files they exchange with Python, compiling and running them.

Both C drivers (:mod:`mpcgen.bench.osqp_codegen`, :mod:`mpcgen.bench.c_driver`)
read one input file and write one output file, little-endian:

* input ``MPCB``, int32 K, int32 W, then K records of W doubles (the
  sequence: p, or f / lo / hi);
* output ``MPCR``, int32 R, int32 W, then R records of W doubles:
  ``mode`` (0 warm, 1 cold), ``k`` (index in the sequence), ``time_ns``,
  ``iterations``, ``status`` (0 solved), then the solution.

The driver runs its passes in the order of its ``MODES`` argument (``wc``:
the sequence in order after a forget, then every entry after a forget), and
times each solve with ``clock_gettime(CLOCK_MONOTONIC)``.  :data:`BUILDS`
are the two optimisation levels of the tables.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np

from ..errors import BenchError
from .rows import Row, RunData

__all__ = ["BenchError", "BUILDS", "DRIVER_IO_C", "write_sequence", "read_results", "compile_c",
           "run_driver", "results_by_mode", "CompiledDriver"]


BUILDS = {"gcc -O2": ["-O2"], "gcc -O3 -march=native": ["-O3", "-march=native"]}

#: C helpers shared by the drivers: read the sequence, record one solve, write the results.
DRIVER_IO_C = r"""
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double *bench_in;     /* K x W */
static int bench_K, bench_W;
static double *bench_out;    /* records of bench_outw doubles */
static int bench_outw, bench_nout, bench_cap;

static void bench_fail(const char *what, const char *path)
{
    fprintf(stderr, "bench driver: %s %s\n", what, path);
    exit(2);
}

static void bench_read(const char *path)
{
    char magic[4];
    int32_t hdr[2];
    FILE *fh = fopen(path, "rb");
    if (fh == NULL) { bench_fail("cannot open", path); }
    if (fread(magic, 1, 4, fh) != 4 || memcmp(magic, "MPCB", 4) != 0 || fread(hdr, 4, 2, fh) != 2) {
        bench_fail("not a sequence file:", path);
    }
    bench_K = hdr[0];
    bench_W = hdr[1];
    bench_in = (double *)malloc(sizeof(double) * (size_t)bench_K * (size_t)(bench_W > 0 ? bench_W : 1));
    if (bench_in == NULL || fread(bench_in, sizeof(double), (size_t)bench_K * (size_t)bench_W, fh)
                             != (size_t)bench_K * (size_t)bench_W) {
        bench_fail("short sequence file", path);
    }
    fclose(fh);
}

static double bench_ns(const struct timespec *a, const struct timespec *b)
{
    return (double)(b->tv_sec - a->tv_sec) * 1e9 + (double)(b->tv_nsec - a->tv_nsec);
}

static double *bench_record(int mode, int k, double ns, double iter, double status)
{
    double *r;
    if (bench_nout == bench_cap) {
        bench_cap = bench_cap ? 2 * bench_cap : 1024;
        bench_out = (double *)realloc(bench_out, sizeof(double) * (size_t)bench_cap * (size_t)bench_outw);
        if (bench_out == NULL) { bench_fail("out of memory", ""); }
    }
    r = bench_out + (size_t)bench_nout * (size_t)bench_outw;
    r[0] = (double)mode; r[1] = (double)k; r[2] = ns; r[3] = iter; r[4] = status;
    ++bench_nout;
    return r + 5;
}

static void bench_write(const char *path)
{
    int32_t hdr[2];
    FILE *fh = fopen(path, "wb");
    if (fh == NULL) { bench_fail("cannot write", path); }
    hdr[0] = bench_nout; hdr[1] = bench_outw;
    fwrite("MPCR", 1, 4, fh);
    fwrite(hdr, 4, 2, fh);
    fwrite(bench_out, sizeof(double), (size_t)bench_nout * (size_t)bench_outw, fh);
    fclose(fh);
}
"""


def write_sequence(path, records):
    """Write K records of W doubles as a driver input file."""
    rec = np.ascontiguousarray(np.asarray(records, dtype="<f8"))
    if rec.ndim != 2:
        raise BenchError(f"{path}: a sequence must be K x W, got shape {rec.shape}")
    with open(path, "wb") as fh:
        fh.write(b"MPCB" + struct.pack("<ii", rec.shape[0], rec.shape[1]))
        fh.write(rec.tobytes())


def read_results(path):
    """Read a driver output file: an (R, W) array of records."""
    data = Path(path).read_bytes()
    if len(data) < 12 or data[:4] != b"MPCR":
        raise BenchError(f"{path}: not a driver result file")
    R, W = struct.unpack("<ii", data[4:12])
    arr = np.frombuffer(data[12:], dtype="<f8")
    if arr.size != R * W:
        raise BenchError(f"{path}: expected {R} x {W} values, found {arr.size}")
    return arr.reshape(R, W)


def results_by_mode(rec, K):
    """Split driver records into ``{"warm": RunData, "cold": RunData}`` (one pass each)."""
    out = {}
    for code, name in ((0, "warm"), (1, "cold")):
        sel = rec[rec[:, 0] == code]
        if sel.shape[0] == 0:
            continue
        if sel.shape[0] != K:
            raise BenchError(f"driver wrote {sel.shape[0]} {name} records, expected {K}")
        sel = sel[np.argsort(sel[:, 1], kind="stable")]
        out[name] = RunData(times=sel[:, 2] * 1e-9, iterations=sel[:, 3], z=sel[:, 5:].copy(), ok=sel[:, 4] == 0)
    return out


def compile_c(sources, exe, flags, includes=(), libs=("-lm",), cc="gcc"):
    """Compile C sources (objects ``.o`` are linked as they are) into an executable, each source
    through the object cache (:func:`mpcgen.native.compile.compile_object`); the compiler's errors in a
    :class:`BenchError`."""
    from ..native.compile import CompileFailure, compile_object, link

    if shutil.which(cc) is None:
        raise BenchError(f"C compiler {cc!r} not found")
    flags = ["-std=c99", *flags]
    try:
        objs = [Path(s) if str(s).endswith(".o") else compile_object(s, flags, includes, cc=cc)[0] for s in sources]
        return link(objs, exe, flags=flags, libs=libs, cc=cc)
    except CompileFailure as exc:
        raise BenchError(f"compiling {exe} failed ({' '.join(exc.command)}):\n{exc.stderr[-3000:]}") from None


def run_driver(cmd, timeout=600, cwd=None):
    """Run a driver command; its stderr in a :class:`BenchError` on a non-zero exit."""
    try:
        res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout, cwd=cwd)
    except subprocess.TimeoutExpired:
        raise BenchError(f"{cmd[0]} timed out after {timeout} s") from None
    if res.returncode != 0:
        raise BenchError(f"{' '.join(map(str, cmd))} exited with {res.returncode}:\n"
                         f"{(res.stderr or res.stdout).strip()[-2000:]}")
    return res


class CompiledDriver:
    """What the compiled timing drivers share (mpcgen's generated C, OSQP's generated C).

    Subclasses set ``solver``, ``setting``, ``note``, ``seq``, ``work`` (a
    folder), ``input`` (the sequence file) and ``exes`` (build name ->
    driver executable).
    """

    def key(self, build):
        """Row key of a build."""
        return f"{self.solver}|{self.setting}|{build}"

    def templates(self):
        """Empty rows, one per build."""
        return [Row(self.solver, self.setting, b, note=self.note) for b in self.exes]

    def run_once(self, modes="wc"):
        """One pass per mode in every build: ``{row key: {mode: RunData}}``."""
        out = {}
        for b, exe in self.exes.items():
            res = self.work / "out.bin"
            run_driver([exe, self.input, res, modes])
            out[self.key(b)] = results_by_mode(read_results(res), len(self.seq))
        return out

    def command(self, build, out, modes="wc"):
        """The driver command line of one build (for callgrind)."""
        return [str(self.exes[build]), str(self.input), str(out), modes]

