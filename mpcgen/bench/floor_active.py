"""The floor of a QP in C: the unconstrained minimiser, one reduced solve on the final active set, the check.

What no active-set method can do without at one QP, given the answer's active
set for free: the unconstrained minimiser ``x_u = K p + k0`` (``n * np``), one reduced solve on the
final active set ``W`` from scratch, and the optimality check (every row's
value against its bounds, every multiplier's sign).  The reduced solve is
the cheaper of

* the range-space solve: ``S = A_W H^-1 A_W^T`` from the precomputed
  ``M = A H^-1`` (a box row's entries are gathers), its Cholesky factor,
  ``S lambda = A_W x_u - b_W`` and ``x = x_u - M_W^T lambda``; and
* when every row of ``W`` is a box row, the free-set solve: the fixed
  columns at their bounds, ``H_FF x_F = H_FF x_uF + H_FW (x_uW - x_W)`` by a
  Cholesky factor of ``H_FF`` and the multipliers ``(H (x - x_u))_W``,

chosen by a flop estimate in C (``q^3/6 + q^2 n_g`` against
``(n-q)^3/6 + (n-q) n``).  ``W`` is the final active set of
:func:`mpcgen.qp.solver.solve` on that QP (linearly independent), passed in
the input record with p and the bounds (forming the bounds from p is not
counted: the generated solver's time includes it, so this floor is lower).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .native import BUILDS, DRIVER_IO_C, CompiledDriver, compile_c, write_sequence

__all__ = ["FloorActive", "final_active_sets", "NOTE"]

NOTE = ("floor: z_u = K p + k0, one reduced solve on the final active set (the cheaper of a Schur complement "
        "on a precomputed A H^-1 and a free-set Cholesky of H_FF) and the optimality check; the set given, "
        "the bounds given")

_INF = 1e30


def final_active_sets(seq):
    """The final active set of every QP of ``seq`` by :func:`mpcgen.qp.solver.solve` (cold):
    an (K, m) array of 0 (free), 1 (lower), 2 (upper), 3 (equal)."""
    from ..qp.solver import EQUAL, LOWER, QPWorkspace, solve

    qp = seq.qp
    ws = QPWorkspace(qp.H, qp.Ac)
    out = np.zeros((len(seq), qp.nc))
    for k in range(len(seq)):
        res = solve(ws, seq.f[k], seq.lo[k], seq.hi[k])
        for row, side in res.active:
            out[k, row] = 3 if side == EQUAL else (1 if side == LOWER else 2)
    return out


def _c_array(name, values, ctype="double"):
    conv = (lambda v: str(int(v))) if ctype == "int" else (lambda v: repr(float(v)))  # noqa: E731
    vals = [conv(v) for v in np.ravel(values)] or ["0"]
    lines = [", ".join(vals[i:i + 6]) for i in range(0, len(vals), 6)]
    return f"static const {ctype} {name}[{max(len(vals), 1)}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"


DRIVER_TEMPLATE = r"""/* driver.c: the floor of each QP of a sequence (written by mpcgen bench). */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
@IO@
#define NV @NV@
#define NM @NM@
#define NP @NP@
#define NPA (NP > 0 ? NP : 1)
#define NMA (NM > 0 ? NM : 1)
@DATA@
static double xu[NV], x[NV], dx[NV], lam[NMA], bw[NMA], S[NMA > NV ? NMA * NMA : NV * NV], y[NV > NMA ? NV : NMA];
static int W[NMA], F[NV], fixedc[NV];
static double bench_p[NPA], bench_lo[NMA], bench_hi[NMA];
static int bench_st[NMA];
static double bench_check;

static double dot(const double *a, const double *b, int n)   /* four accumulators: the floor is not loop-bound */
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int k = 0;
    for (; k + 4 <= n; k += 4) { s0 += a[k] * b[k]; s1 += a[k + 1] * b[k + 1]; s2 += a[k + 2] * b[k + 2]; s3 += a[k + 3] * b[k + 3]; }
    for (; k < n; ++k) { s0 += a[k] * b[k]; }
    return (s0 + s1) + (s2 + s3);
}

static int chol(double *a, int q)          /* in place, lower triangle, row-major q x q */
{
    int i, j;
    for (j = 0; j < q; ++j) {
        double d = a[j * q + j] - dot(a + j * q, a + j * q, j);
        if (!(d > 0.0)) { return -1; }
        d = sqrt(d);
        a[j * q + j] = d;
        for (i = j + 1; i < q; ++i) { a[i * q + j] = (a[i * q + j] - dot(a + i * q, a + j * q, j)) / d; }
    }
    return 0;
}

static void chol_solve(const double *a, int q, double *b)
{
    int i, k;
    for (i = 0; i < q; ++i) { b[i] = (b[i] - dot(a + i * q, b, i)) / a[i * q + i]; }
    for (i = q - 1; i >= 0; --i) { double s = b[i]; for (k = i + 1; k < q; ++k) { s -= a[k * q + i] * b[k]; } b[i] = s / a[i * q + i]; }
}

static double row_dot(int i, const double *v)
{
    if (bcol[i] >= 0) { return bcoef[i] * v[bcol[i]]; }
    return dot(A + (size_t)i * NV, v, NV);
}

__attribute__((noinline)) int bench_solve(const double *p, const double *lo, const double *hi, const int *st, double *z)
{
    int i, j, k, q = 0, ng = 0, allbox = 1, nf = 0, bad = 0;
    for (i = 0; i < NV; ++i) { xu[i] = k0[i] + dot(K + (size_t)i * NPA, p, NP); }
    for (i = 0; i < NM; ++i) {
        if (st[i]) { W[q] = i; bw[q] = (st[i] == 2) ? hi[i] : lo[i]; ++q; if (bcol[i] < 0) { allbox = 0; ++ng; } }
    }
    if (q == 0) {
        for (i = 0; i < NV; ++i) { x[i] = xu[i]; }
    } else if (allbox && (long)(NV - q) * (NV - q) * (NV - q) / 6 + (long)(NV - q) * NV < (long)q * q * q / 6 + (long)q * NV) {
        for (i = 0; i < NV; ++i) { fixedc[i] = -1; x[i] = xu[i]; }
        for (k = 0; k < q; ++k) { fixedc[bcol[W[k]]] = k; x[bcol[W[k]]] = bw[k] / bcoef[W[k]]; }
        for (i = 0; i < NV; ++i) { if (fixedc[i] < 0) { F[nf++] = i; } dx[i] = fixedc[i] < 0 ? xu[i] : xu[i] - x[i]; }
        for (i = 0; i < nf; ++i) {
            y[i] = dot(H + (size_t)F[i] * NV, dx, NV);
            for (j = 0; j <= i; ++j) { S[i * nf + j] = H[F[i] * NV + F[j]]; }
        }
        if (chol(S, nf) != 0) { bad = 1; }
        chol_solve(S, nf, y);
        for (i = 0; i < nf; ++i) { x[F[i]] = y[i]; }
        for (i = 0; i < NV; ++i) { dx[i] = xu[i] - x[i]; }
        for (k = 0; k < q; ++k) {          /* multipliers (H (x_u - x))_c / coef */
            lam[k] = dot(H + (size_t)bcol[W[k]] * NV, dx, NV) / bcoef[W[k]];
        }
    } else {
        for (k = 0; k < q; ++k) {
            int r = W[k];
            lam[k] = row_dot(r, xu) - bw[k];
            for (j = 0; j <= k; ++j) { S[k * q + j] = row_dot(r, M + (size_t)W[j] * NV); }
        }
        if (chol(S, q) != 0) { bad = 1; }
        chol_solve(S, q, lam);
        for (i = 0; i < NV; ++i) { x[i] = xu[i]; }
        for (k = 0; k < q; ++k) { const double *mr = M + (size_t)W[k] * NV; for (i = 0; i < NV; ++i) { x[i] -= lam[k] * mr[i]; } }
    }
    for (i = 0; i < NM; ++i) {             /* the check: every row, every multiplier's sign */
        double v = row_dot(i, x);
        if (v < lo[i] - 1e-9 * (1.0 + fabs(lo[i])) || v > hi[i] + 1e-9 * (1.0 + fabs(hi[i]))) { ++bad; }
    }
    for (k = 0; k < q; ++k) {
        int s = st[W[k]];
        if ((s == 1 && lam[k] > 1e-9) || (s == 2 && lam[k] < -1e-9)) { ++bad; }   /* y <= 0 at a lower bound */
    }
    for (i = 0; i < NV; ++i) { z[i] = x[i]; }
    bench_check = (double)bad;
    return bad;
}

int main(int argc, char **argv)
{
    int rep, reps, k, i;
    const char *m;
    static double z[NV];
    if (argc < 4) {
        fprintf(stderr, "usage: %s IN OUT MODES [REPEAT]\n", argv[0]);
        return 2;
    }
    bench_read(argv[1]);
    if (bench_W != NP + 3 * NM) { bench_fail("record width does not match the QP in", argv[1]); }
    bench_outw = 5 + NV;
    reps = argc > 4 ? atoi(argv[4]) : 1;
    for (rep = 0; rep < reps; ++rep) {
        for (m = argv[3]; *m; ++m) {
            int mode = (*m == 'c');
            for (k = 0; k < bench_K; ++k) {
                const double *rec = bench_in + (size_t)k * (size_t)bench_W;
                struct timespec t0, t1;
                int st;
                double *out;
                for (i = 0; i < NP; ++i) { bench_p[i] = rec[i]; }
                for (i = 0; i < NM; ++i) {
                    bench_lo[i] = rec[NP + i]; bench_hi[i] = rec[NP + NM + i]; bench_st[i] = (int)rec[NP + 2 * NM + i];
                }
                clock_gettime(CLOCK_MONOTONIC, &t0);
                st = bench_solve(bench_p, bench_lo, bench_hi, bench_st, z);
                clock_gettime(CLOCK_MONOTONIC, &t1);
                out = bench_record(mode, k, bench_ns(&t0, &t1), 0.0, (double)st);
                for (i = 0; i < NV; ++i) { out[i] = z[i]; }
            }
        }
    }
    bench_write(argv[2]);
    return 0;
}
"""


class FloorActive(CompiledDriver):
    """The floor of every QP of a sequence (:data:`NOTE`), in every build; warm and cold are the same."""

    solver = "floor-active"
    setting = "double"

    def __init__(self, seq, builds=tuple(BUILDS), workdir=None, active=None):
        self.seq = seq
        self.note = NOTE
        qp = seq.qp
        n, m = qp.nz, qp.nc
        work = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="mpcgen_bench_floor_"))
        self.work = work / "floor_active"
        self.work.mkdir(parents=True, exist_ok=True)
        st = final_active_sets(seq) if active is None else np.asarray(active, dtype=float)
        self.active = st
        A = np.asarray(qp.Ac, dtype=float).reshape(m, n)
        H = np.asarray(qp.H, dtype=float)
        Hinv = np.linalg.inv(H)
        Hinv = 0.5 * (Hinv + Hinv.T)
        bcol = np.full(max(m, 1), -1)
        bcoef = np.ones(max(m, 1))
        for i in range(m):
            nzc = np.flatnonzero(A[i])
            if nzc.size == 1:
                bcol[i], bcoef[i] = int(nzc[0]), A[i, nzc[0]]
        gain = np.asarray(seq.gain, dtype=float).reshape(n, -1) if qp.np else np.zeros((n, 1))
        data = (_c_array("K", gain) + _c_array("k0", np.asarray(seq.offset, dtype=float)) + _c_array("H", H)
                + _c_array("A", A if m else np.zeros(1)) + _c_array("M", A @ Hinv if m else np.zeros(1))
                + _c_array("bcol", bcol, "int") + _c_array("bcoef", bcoef))
        lo = np.clip(seq.lo, -_INF, _INF)
        hi = np.clip(seq.hi, -_INF, _INF)
        self.input = self.work / "sequence.bin"
        write_sequence(self.input, np.hstack([seq.P, lo, hi, st]))
        driver = self.work / "driver.c"
        driver.write_text(DRIVER_TEMPLATE.replace("@IO@", DRIVER_IO_C).replace("@DATA@", data)
                          .replace("@NV@", str(n)).replace("@NM@", str(m)).replace("@NP@", str(qp.np)))
        self.exes = {}
        for b in builds:
            exe = self.work / f"driver_{b.replace(' ', '_').replace('-', '')}"
            self.exes[b] = compile_c([driver], exe, BUILDS[b])
