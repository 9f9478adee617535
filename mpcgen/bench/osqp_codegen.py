"""OSQP's own code generation for a sequence's QP, compiled and timed by a small C driver.

``osqp.OSQP.codegen(folder, parameters="vectors")`` (osqp 1.x) writes OSQP's
C sources with the problem's data as static structs (embedded mode 1: q, l
and u may change, the matrices may not).  The driver written here updates
the three vectors of each QP of the sequence with ``osqp_update_data_vec``,
calls ``osqp_solve`` and times both with ``clock_gettime(CLOCK_MONOTONIC)``;
warm = OSQP's warm start from the previous solution, cold =
``osqp_cold_start`` before each solve.

Embedded mode 1 never adapts rho (it would need a new factorisation): the
generated code runs at the rho it was set up with (0.1 by default) unless
told otherwise, and it does not polish.  That is OSQP's embedded default and
is stated in every row's note.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .native import BUILDS, DRIVER_IO_C, BenchError, CompiledDriver, compile_c, write_sequence

__all__ = ["OsqpCodegen", "osqp_codegen_folder", "DRIVER_TEMPLATE", "RHO_NOTE"]

RHO_NOTE = ("OSQP generated code (embedded mode 1): rho fixed at {rho:g}, no adaptive rho and no polishing "
            "unless told; time includes osqp_update_data_vec")

_INF = 1e30
_PREFIX = "oq_"

DRIVER_TEMPLATE = r"""/* driver.c: times OSQP's generated solver on a QP sequence (written by mpcgen bench). */
#define _POSIX_C_SOURCE 199309L
#include "osqp.h"
#include "@P@workspace.h"
@IO@
#define NV @NV@
#define NC @NC@

static OSQPFloat bq[NV], bl[NC], bu[NC];

__attribute__((noinline)) int bench_solve(void)
{
    if (osqp_update_data_vec(&@P@solver, bq, bl, bu) != 0) { return -1; }
    return (int)osqp_solve(&@P@solver);
}

__attribute__((noinline)) void bench_forget(void)
{
    osqp_cold_start(&@P@solver);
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
    if (bench_W != NV + 2 * NC) { bench_fail("record width does not match the QP in", argv[1]); }
    bench_outw = 5 + NV;
    reps = argc > 4 ? atoi(argv[4]) : 1;
    for (rep = 0; rep < reps; ++rep) {
        for (m = argv[3]; *m; ++m) {
            int mode = (*m == 'c');
            bench_forget();
            for (k = 0; k < bench_K; ++k) {
                const double *rec = bench_in + (size_t)k * (size_t)bench_W;
                struct timespec t0, t1;
                int st, sv;
                double *z;
                for (i = 0; i < NV; ++i) { bq[i] = (OSQPFloat)rec[i]; }
                for (i = 0; i < NC; ++i) { bl[i] = (OSQPFloat)rec[NV + i]; bu[i] = (OSQPFloat)rec[NV + NC + i]; }
                if (mode) { bench_forget(); }
                clock_gettime(CLOCK_MONOTONIC, &t0);
                st = bench_solve();
                clock_gettime(CLOCK_MONOTONIC, &t1);
                sv = (int)@P@solver.info->status_val;
                z = bench_record(mode, k, bench_ns(&t0, &t1), (double)@P@solver.info->iter,
                                 (st == 0 && sv == OSQP_SOLVED) ? 0.0 : (double)(sv == 0 ? -99 : sv));
                for (i = 0; i < NV; ++i) { z[i] = (double)@P@solver.solution->x[i]; }
            }
        }
    }
    bench_write(argv[2]);
    return 0;
}
"""


def _data(seq):
    """P (upper triangle), A and the (K, nz + 2 nc) records f | lo | hi with +-inf as +-1e30."""
    A = seq.qp.Ac
    lo, hi = seq.lo, seq.hi
    if seq.nc == 0:  # OSQP needs a row
        A = np.zeros((1, seq.nz))
        lo = np.full((len(seq), 1), -_INF)
        hi = np.full((len(seq), 1), _INF)
    records = np.hstack([seq.f, np.clip(lo, -_INF, _INF), np.clip(hi, -_INF, _INF)])
    return np.triu(seq.qp.H), A, records


def osqp_codegen_folder(seq, eps, folder):
    """Run OSQP's code generation for the sequence's QP at eps_abs = eps_rel = eps.

    Returns
    -------
    folder : Path
    rho : float
        The rho the generated code will use.
    """
    import osqp
    import scipy.sparse as sp

    P, A, records = _data(seq)
    nz, nc = seq.nz, A.shape[0]
    m = osqp.OSQP()
    m.setup(P=sp.csc_matrix(P), q=records[0, :nz], A=sp.csc_matrix(A), l=records[0, nz:nz + nc],
            u=records[0, nz + nc:], verbose=False, eps_abs=eps, eps_rel=eps, polishing=False, warm_starting=True)
    if not m.has_capability("OSQP_CAPABILITY_CODEGEN"):
        raise BenchError("the installed osqp has no code generation")
    folder = Path(folder)
    m.codegen(str(folder), parameters="vectors", extension_name=None, force_rewrite=True, prefix=_PREFIX)
    rho = float(getattr(m.settings, "rho", 0.1)) if hasattr(m, "settings") else 0.1
    return folder, rho


class OsqpCodegen(CompiledDriver):
    """OSQP's generated code for one sequence at one tolerance, in every build.

    Parameters
    ----------
    seq : QPSequence
    eps : float
        eps_abs = eps_rel.
    builds : sequence of str
        Keys of :data:`mpcgen.bench.native.BUILDS`.
    workdir : str or Path, optional
        Where the generated code and drivers go (a temporary folder by default).

    Attributes
    ----------
    exes : dict
        Build name to driver executable.
    """

    solver = "osqp-codegen"

    def __init__(self, seq, eps, builds=tuple(BUILDS), workdir=None):
        self.seq = seq
        self.eps = eps
        self.setting = f"eps {eps:g}"
        work = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="mpcgen_bench_osqp_"))
        self.work = work / f"osqp_eps{eps:g}"
        self.folder, self.rho = osqp_codegen_folder(seq, eps, self.work / "code")
        P, A, records = _data(seq)
        self.input = self.work / "sequence.bin"
        write_sequence(self.input, records)
        driver = self.work / "driver.c"
        driver.write_text(DRIVER_TEMPLATE.replace("@IO@", DRIVER_IO_C).replace("@P@", _PREFIX)
                          .replace("@NV@", str(seq.nz)).replace("@NC@", str(A.shape[0])))
        srcs = sorted((self.folder / "src").glob("*.c")) + sorted(self.folder.glob("*workspace.c")) + [driver]
        incs = [self.folder / "inc" / "public", self.folder / "inc" / "private", self.folder]
        self.exes = {}
        for b in builds:
            exe = self.work / f"driver_{b.replace(' ', '_').replace('-', '')}"
            self.exes[b] = compile_c(srcs, exe, BUILDS[b], incs)
        self.note = RHO_NOTE.format(rho=self.rho)

