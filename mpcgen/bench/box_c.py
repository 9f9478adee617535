"""The C bound-row solver (``mpcgen_box.c``, the port of :mod:`mpcgen.qp.box`) behind the bench drivers.

:class:`BoxC` times it on a QP sequence like the other compiled rows (the
``mpcgen-box`` row): ``bench_solve`` forms ``x_u = -(K p + k0)`` and calls
``mpcgen_box_solve`` with the recorded bounds (forming the bounds from p is
not counted, as for the floor-active row); warm = the sequence in order with
``keep = 1`` after one forget, cold = ``keep = 0``.  :func:`build_box_check`
compiles the check driver of the tests: one record per solve (``x0``, the
bounds, ``keep``, ``max_iter``), out the status, the iterations, ``x`` and the
solve's info.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .native import (
    BUILDS,
    DRIVER_IO_C,
    BenchError,
    CompiledDriver,
    compile_c,
    read_results,
    run_driver,
    write_sequence,
)

__all__ = ["BoxC", "write_box_sources", "build_box_object", "build_box_check", "run_box_check", "NOTE", "INFO_FIELDS"]

NOTE = ("the bound-row solver's C (mpcgen_box.c, the port of mpcgen.qp.box); time includes x_u = -(K p + k0); "
        "the bounds given; warm keep = 1 in order, cold keep = 0")

#: The fields of mpcgen_box_info, in the order the check driver writes them after x.
INFO_FIELDS = ("stage", "pdas", "dual", "pdas_end", "restart", "refined", "overflow")


def write_box_sources(folder, ws, real="double", name="box_qp"):
    """Write the solver's sources of a precision and the data of ``ws`` (``box_qp_data.c``) into ``folder``;
    returns the list of C sources."""
    from ..codegen.box_data import box_data_c, box_solver_files

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for fname, text in box_solver_files(real).items():
        (folder / fname).write_text(text)
    (folder / f"{name}_data.c").write_text('#include "mpcgen_box.h"\n\n' + box_data_c(ws, name, real))
    return [folder / "mpcgen_box.c", folder / f"{name}_data.c"]


_HEAD = r"""
#include "mpcgen_box.h"
extern const mpcgen_box_data box_qp;
#define NV @NV@
#define NM @NM@
#define NMA (NM > 0 ? NM : 1)
#define NRW (MPCGEN_BOX_REAL_WORK(@NV@, @NM@, @QM@))
#define NIW (MPCGEN_BOX_INT_WORK(@NV@, @NM@, @QM@, @PM@))
static mpcgen_qp_real rwork[NRW];
static int iwork[NIW];
static mpcgen_qp_real bx0[NV], blo[NMA], bhi[NMA], bx[NV];
"""

CHECK_DRIVER = r"""/* check.c: mpcgen_box_solve on a list of QPs (written by mpcgen.bench.box_c). */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
@IO@
@HEAD@
int main(int argc, char **argv)
{
    int k, i;
    if (argc < 3) {
        fprintf(stderr, "usage: %s IN OUT\n", argv[0]);
        return 2;
    }
    bench_read(argv[1]);
    if (bench_W != NV + 2 * NM + 2) { bench_fail("record width does not match the QP in", argv[1]); }
    bench_outw = 5 + NV + 7;
    for (k = 0; k < bench_K; ++k) {
        const double *rec = bench_in + (size_t)k * (size_t)bench_W;
        int st, keep, max_iter;
        mpcgen_box_info info;
        double *out;
        for (i = 0; i < NV; ++i) { bx0[i] = (mpcgen_qp_real)rec[i]; }
        for (i = 0; i < NM; ++i) { blo[i] = (mpcgen_qp_real)rec[NV + i]; bhi[i] = (mpcgen_qp_real)rec[NV + NM + i]; }
        keep = (int)rec[NV + 2 * NM];
        max_iter = (int)rec[NV + 2 * NM + 1];
        for (i = 0; i < NV; ++i) { bx[i] = (mpcgen_qp_real)NAN; }
        st = mpcgen_box_solve(&box_qp, rwork, iwork, bx0, blo, bhi, max_iter, keep, bx);
        mpcgen_box_get_info(iwork, &info);
        out = bench_record(0, k, 0.0, (double)mpcgen_box_iterations(iwork), (double)st);
        for (i = 0; i < NV; ++i) { out[i] = (double)bx[i]; }
        out[NV] = info.stage; out[NV + 1] = info.pdas; out[NV + 2] = info.dual; out[NV + 3] = info.pdas_end;
        out[NV + 4] = info.restart; out[NV + 5] = info.refined; out[NV + 6] = info.overflow;
    }
    bench_write(argv[2]);
    return 0;
}
"""

BENCH_DRIVER = r"""/* driver.c: times mpcgen_box_solve on a QP sequence (written by mpcgen bench). */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
@IO@
@HEAD@
#define NP @NP@
#define NPA (NP > 0 ? NP : 1)
@DATA@
static double bench_p[NPA];

__attribute__((noinline)) int bench_solve(const double *p, int keep, mpcgen_qp_real *z)
{
    int i, j;
    for (i = 0; i < NV; ++i) {
        double s = k0[i];
        for (j = 0; j < NP; ++j) { s += K[i * NPA + j] * p[j]; }
        bx0[i] = (mpcgen_qp_real)(-s);
    }
    return mpcgen_box_solve(&box_qp, rwork, iwork, bx0, blo, bhi, MAXIT, keep, z);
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
    if (bench_W != NP + 2 * NM) { bench_fail("record width does not match the QP in", argv[1]); }
    bench_outw = 5 + NV;
    reps = argc > 4 ? atoi(argv[4]) : 1;
    for (rep = 0; rep < reps; ++rep) {
        for (m = argv[3]; *m; ++m) {
            int mode = (*m == 'c');
            mpcgen_box_forget(iwork);
            for (k = 0; k < bench_K; ++k) {
                const double *rec = bench_in + (size_t)k * (size_t)bench_W;
                struct timespec t0, t1;
                int st;
                double *out;
                for (i = 0; i < NP; ++i) { bench_p[i] = rec[i]; }
                for (i = 0; i < NM; ++i) {
                    blo[i] = (mpcgen_qp_real)rec[NP + i]; bhi[i] = (mpcgen_qp_real)rec[NP + NM + i];
                }
                clock_gettime(CLOCK_MONOTONIC, &t0);
                st = bench_solve(bench_p, !mode, bx);
                clock_gettime(CLOCK_MONOTONIC, &t1);
                out = bench_record(mode, k, bench_ns(&t0, &t1), (double)mpcgen_box_iterations(iwork), (double)st);
                for (i = 0; i < NV; ++i) { out[i] = (double)bx[i]; }
            }
        }
    }
    bench_write(argv[2]);
    return 0;
}
"""


def _head(ws):
    return (_HEAD.replace("@NV@", str(ws.n)).replace("@NM@", str(ws.m)).replace("@QM@", str(ws.q_max))
            .replace("@PM@", str(ws.pdas_max)))


def build_box_object(folder, real="double", flags=("-O2",), solver_flags=(), cc="gcc"):
    """Compile ``mpcgen_box.c`` of a precision once in ``folder`` (for :func:`build_box_check`'s
    ``solver_obj``); returns the object."""
    from ..codegen.box_data import box_solver_files

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for fname, text in box_solver_files(real).items():
        (folder / fname).write_text(text)
    return _object(folder / "mpcgen_box.c", [*solver_flags, *flags], folder, cc)


def _object(src, flags, folder, cc):
    """``src`` compiled through the object cache into ``src.o`` beside it."""
    from ..native.compile import CompileFailure, compile_object

    try:
        return compile_object(src, ["-std=c99", *flags], [folder], cc=cc, out=Path(src).with_suffix(".o"))[0]
    except CompileFailure as exc:
        raise BenchError(f"compiling {Path(src).name} failed ({' '.join(exc.command)}):\n{exc.stderr[-3000:]}") from None


def build_box_check(ws, folder, real="double", flags=("-O2",), solver_flags=(), cc="gcc", solver_obj=None):
    """Compile the check driver of ``ws`` in ``folder`` (the solver's sources written there); returns the
    executable.  ``flags`` go to every file (optimisation, sanitizers), ``solver_flags`` only to the
    solver's sources and data (e.g. :data:`mpcgen.compiled.STRICT_FLAGS`: the driver's I/O is not
    written for them); ``solver_obj``: an object of ``mpcgen_box.c`` of the same precision and flags to
    link instead of compiling it again (its data are those of the struct, not compiled in)."""
    folder = Path(folder)
    srcs = write_box_sources(folder, ws, real)
    objs = [] if solver_obj is None else [Path(solver_obj)]
    for src in srcs[1:] if solver_obj is not None else srcs:
        objs.append(_object(src, [*solver_flags, *flags], folder, cc))
    drv = folder / "check.c"
    drv.write_text(CHECK_DRIVER.replace("@IO@", DRIVER_IO_C).replace("@HEAD@", _head(ws)))
    return compile_c(objs + [drv], folder / "check", list(flags), [folder], cc=cc)


def run_box_check(exe, ws, x0s, los, his, keeps, max_iters):
    """Run the check driver on K solves; returns ``(status, iterations, x, info)`` arrays (info: K x 7 in
    the order of :data:`INFO_FIELDS`)."""
    exe = Path(exe)
    x0s = np.asarray(x0s, dtype=float).reshape(-1, ws.n)
    K = x0s.shape[0]
    rec = np.hstack([x0s, np.asarray(los, dtype=float).reshape(K, ws.m), np.asarray(his, dtype=float).reshape(K, ws.m),
                     np.asarray(keeps, dtype=float).reshape(K, 1), np.asarray(max_iters, dtype=float).reshape(K, 1)])
    inp = exe.parent / "in.bin"
    out = exe.parent / "out.bin"
    write_sequence(inp, rec)
    run_driver([exe, inp, out], cwd=exe.parent)
    res = read_results(out)
    res = res[np.argsort(res[:, 1], kind="stable")]
    return res[:, 4].astype(int), res[:, 3].astype(int), res[:, 5:5 + ws.n].copy(), res[:, 5 + ws.n:].astype(int)


def _c_array(name, values):
    vals = [repr(float(v)) for v in np.ravel(values)] or ["0.0"]
    lines = [", ".join(vals[i:i + 6]) for i in range(0, len(vals), 6)]
    return f"static const double {name}[{max(len(vals), 1)}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"


class BoxC(CompiledDriver):
    """The C bound-row solver on every QP of a sequence (:data:`NOTE`), in every build (double)."""

    solver = "mpcgen-box"
    setting = "double"

    def __init__(self, seq, builds=tuple(BUILDS), workdir=None, **box_options):
        from ..qp.box import BoxQPWorkspace

        self.seq = seq
        self.note = NOTE
        qp = seq.qp
        n = qp.nz
        work = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="mpcgen_bench_box_"))
        self.work = work / "mpcgen_box"
        self.work.mkdir(parents=True, exist_ok=True)
        ws = BoxQPWorkspace(qp.H, qp.Ac, **box_options)
        self.ws = ws
        K, k0 = qp.parametric_solution()
        K = np.asarray(K, dtype=float).reshape(n, -1) if qp.np else np.zeros((n, 1))
        srcs = write_box_sources(self.work, ws, "double")
        data = _c_array("K", K) + _c_array("k0", np.asarray(k0, dtype=float)) + f"#define MAXIT {ws.max_iter_default}\n"
        driver = self.work / "driver.c"
        driver.write_text(BENCH_DRIVER.replace("@IO@", DRIVER_IO_C).replace("@HEAD@", _head(ws))
                          .replace("@DATA@", data).replace("@NP@", str(qp.np)))
        self.input = self.work / "sequence.bin"
        write_sequence(self.input, np.hstack([seq.P, seq.lo, seq.hi]))
        self.exes = {}
        for b in builds:
            exe = self.work / f"driver_{b.replace(' ', '_').replace('-', '')}"
            self.exes[b] = compile_c(srcs + [driver], exe, BUILDS[b], [self.work])
