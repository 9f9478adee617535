"""The timing driver for a folder of mpcgen-generated C, and the floor it is measured against.

The driver uses only the QP entry points of a generated controller
``NAME`` (header ``include/NAME.h``, sources ``src/*.c``):

* ``NAME_workspace``, ``void NAME_init(NAME_workspace *ws)``;
* ``NAME_status NAME_solve_qp(NAME_workspace *ws, const NAME_real *p, NAME_real *z)``
  (0 when solved; ``p`` has ``NAME_NP`` entries, ``z`` ``NAME_NZ``);
* ``ws->qp_iter``, the iterations of the last solve;
* ``void NAME_qp_forget(NAME_workspace *ws)``: the next solve starts cold.

``NAME_real`` is double or float; p is converted before the clock starts.
Warm = the sequence in order after one forget; cold = a forget before every
solve.  :func:`write_floor_folder` writes a folder with the same API whose
"solver" is the unconstrained law z = K p + k, a plain matrix-vector
product: the floor of every row, and the stand-in that tests the driver
before the generated QP solver exists.
"""

from __future__ import annotations

import json
import re
import tempfile
from pathlib import Path

import numpy as np

from .native import BUILDS, DRIVER_IO_C, BenchError, CompiledDriver, compile_c, write_sequence

__all__ = ["CDriver", "write_floor_folder", "folder_prefix", "folder_precision", "DRIVER_TEMPLATE"]

DRIVER_TEMPLATE = r"""/* driver.c: times @P@_solve_qp on a parameter sequence (written by mpcgen bench). */
#define _POSIX_C_SOURCE 199309L
#include "@P@.h"
@IO@
static @P@_workspace ws;
static @P@_real bench_p[@U@_NP > 0 ? @U@_NP : 1];
static @P@_real bench_z[@U@_NZ];

__attribute__((noinline)) int bench_solve(const @P@_real *p, @P@_real *z)
{
    return (int)@P@_solve_qp(&ws, p, z);
}

__attribute__((noinline)) void bench_forget(void)
{
    @P@_qp_forget(&ws);
}

int main(int argc, char **argv)
{
    int rep, reps, k, i;
    const char *m;
    if (argc < 4) {
        fprintf(stderr, "usage: %s IN OUT MODES [REPEAT]\n", argv[0]);
        return 2;
    }
    bench_read(argv[1]);
    if (bench_W != @U@_NP) { bench_fail("record width is not @U@_NP in", argv[1]); }
    bench_outw = 5 + @U@_NZ;
    reps = argc > 4 ? atoi(argv[4]) : 1;
    @P@_init(&ws);
    for (rep = 0; rep < reps; ++rep) {
        for (m = argv[3]; *m; ++m) {
            int mode = (*m == 'c');
            bench_forget();
            for (k = 0; k < bench_K; ++k) {
                const double *rec = bench_in + (size_t)k * (size_t)bench_W;
                struct timespec t0, t1;
                int st;
                double *out;
                for (i = 0; i < @U@_NP; ++i) { bench_p[i] = (@P@_real)rec[i]; }
                if (mode) { bench_forget(); }
                clock_gettime(CLOCK_MONOTONIC, &t0);
                st = bench_solve(bench_p, bench_z);
                clock_gettime(CLOCK_MONOTONIC, &t1);
                out = bench_record(mode, k, bench_ns(&t0, &t1), (double)ws.qp_iter, (double)st);
                for (i = 0; i < @U@_NZ; ++i) { out[i] = (double)bench_z[i]; }
            }
        }
    }
    bench_write(argv[2]);
    return 0;
}
"""

_FLOOR_H = """/* @P@.h: the unconstrained law z = K p + k of a QP, behind the QP API of mpcgen's generated code.
 * Written by mpcgen bench (the floor row, and the stand-in for the driver's tests). */
#ifndef @U@_H
#define @U@_H

typedef @REAL@ @P@_real;

#define @U@_NZ @NZ@
#define @U@_NP @NP@

typedef enum { @U@_QP_SOLVED = 0 } @P@_status;

typedef struct {
    int qp_iter;     /* iterations of the last solve (always 0: no iterations) */
    int warm;        /* whether the next solve may start from the last one */
} @P@_workspace;

void @P@_init(@P@_workspace *ws);
@P@_status @P@_solve_qp(@P@_workspace *ws, const @P@_real *p, @P@_real *z);
void @P@_qp_forget(@P@_workspace *ws);

#endif
"""

_FLOOR_C = """/* @P@.c: z = K p + k (written by mpcgen bench). */
#include "@P@.h"

static const @P@_real K[@NZ@ * @NPA@] = {
@K@
};

static const @P@_real k0[@NZ@] = {
@K0@
};

void @P@_init(@P@_workspace *ws)
{
    ws->qp_iter = 0;
    ws->warm = 0;
}

void @P@_qp_forget(@P@_workspace *ws)
{
    ws->warm = 0;
}

@P@_status @P@_solve_qp(@P@_workspace *ws, const @P@_real *p, @P@_real *z)
{
    int i, j;
    for (i = 0; i < @U@_NZ; ++i) {
        @P@_real s = k0[i];
        for (j = 0; j < @U@_NP; ++j) {
            s += K[i * @NPA@ + j] * p[j];
        }
        z[i] = s;
    }
    ws->qp_iter = 0;
    ws->warm = 1;
    return @U@_QP_SOLVED;
}
"""


def _c_numbers(values, real):
    suffix = "f" if real == "float" else ""
    vals = [repr(float(np.float32(v))) if real == "float" else repr(float(v)) for v in np.ravel(values)]
    vals = [v + suffix if ("e" in v or "." in v) else v + ".0" + suffix for v in vals]
    lines = [", ".join(vals[i:i + 6]) for i in range(0, len(vals), 6)] or ["0"]
    return "    " + ",\n    ".join(lines)


def write_floor_folder(gain, offset, folder, prefix="floor", precision="double"):
    """Write a folder implementing the QP API with z = gain @ p + offset.

    Parameters
    ----------
    gain : ndarray (nz, np)
    offset : ndarray (nz,)
    folder : str or Path
    prefix : str
        The C prefix NAME.
    precision : {"double", "float"}

    Returns
    -------
    Path
    """
    if precision not in ("double", "float"):
        raise BenchError(f"precision must be 'double' or 'float', got {precision!r}")
    if not re.fullmatch(r"[a-z_][a-z0-9_]*", prefix):
        raise BenchError(f"prefix {prefix!r} is not a lowercase C identifier")
    gain = np.atleast_2d(np.asarray(gain, dtype=float))
    offset = np.asarray(offset, dtype=float).reshape(-1)
    nz, npar = gain.shape
    if offset.size != nz:
        raise BenchError(f"offset has {offset.size} entries, expected {nz}")
    folder = Path(folder)
    (folder / "include").mkdir(parents=True, exist_ok=True)
    (folder / "src").mkdir(parents=True, exist_ok=True)
    subs = {"@P@": prefix, "@U@": prefix.upper(), "@REAL@": precision, "@NZ@": str(nz), "@NP@": str(npar),
            "@NPA@": str(max(npar, 1)), "@K@": _c_numbers(gain if npar else np.zeros((nz, 1)), precision),
            "@K0@": _c_numbers(offset, precision)}

    def fill(text):
        for k, v in subs.items():
            text = text.replace(k, v)
        return text

    (folder / "include" / f"{prefix}.h").write_text(fill(_FLOOR_H))
    (folder / "src" / f"{prefix}.c").write_text(fill(_FLOOR_C))
    (folder / f"{prefix}.json").write_text(json.dumps({"generator": "mpcgen bench (floor)", "prefix": prefix,
                                                       "precision": precision}, indent=1) + "\n")
    return folder


def folder_prefix(folder):
    """The C prefix of a generated folder (its NAME.json, else the one public header)."""
    folder = Path(folder)
    for meta in sorted(folder.glob("*.json")):
        try:
            prefix = json.loads(meta.read_text()).get("prefix")
        except (OSError, ValueError):
            continue
        if prefix:
            return prefix
    heads = [h for h in sorted((folder / "include").glob("*.h")) if not h.stem.endswith("_config")]
    if len(heads) != 1:
        raise BenchError(f"{folder}: cannot tell the C prefix (no NAME.json, {len(heads)} public headers)")
    return heads[0].stem


def folder_precision(folder, prefix):
    """``"double"`` or ``"float"``: the type of NAME_real in the folder's headers."""
    folder = Path(folder)
    for h in list((folder / "include").glob("*.h")) + list((folder / "src").glob("*.h")):
        m = re.search(rf"typedef\s+(double|float)\s+{re.escape(prefix)}_real\s*;", h.read_text())
        if m:
            return m.group(1)
    raise BenchError(f"{folder}: no 'typedef double|float {prefix}_real;' in its headers")


class CDriver(CompiledDriver):
    """A generated folder (or the floor) timed on a sequence, in every build.

    Parameters
    ----------
    folder : str or Path
        Folder with ``include/NAME.h`` and ``src/*.c``.
    seq : QPSequence
    solver : str
        Row label (``mpcgen``, ``floor``).
    builds : sequence of str
        Keys of :data:`mpcgen.bench.native.BUILDS`.
    workdir : str or Path, optional

    Attributes
    ----------
    prefix, precision : str
    exes : dict
        Build name to driver executable.
    """

    def __init__(self, folder, seq, solver="mpcgen", builds=tuple(BUILDS), workdir=None, note=""):
        self.folder = Path(folder)
        self.seq = seq
        self.solver = solver
        self.prefix = folder_prefix(self.folder)
        self.precision = folder_precision(self.folder, self.prefix)
        self.setting = self.precision
        self.note = note
        work = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="mpcgen_bench_c_"))
        self.work = work / f"{solver}_{self.precision}"
        self.work.mkdir(parents=True, exist_ok=True)
        self.input = self.work / "sequence.bin"
        write_sequence(self.input, seq.P)
        driver = self.work / "driver.c"
        driver.write_text(DRIVER_TEMPLATE.replace("@IO@", DRIVER_IO_C).replace("@P@", self.prefix)
                          .replace("@U@", self.prefix.upper()))
        srcs = sorted((self.folder / "src").glob("*.c")) + [driver]
        incs = [self.folder / "include", self.folder / "src"]
        self.exes = {}
        for b in builds:
            exe = self.work / f"driver_{b.replace(' ', '_').replace('-', '')}"
            self.exes[b] = compile_c(srcs, exe, BUILDS[b], incs)

