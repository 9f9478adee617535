/* mpcgen_qp.h: mpcgen's dense dual active-set QP solver, shared by the generated QP controllers.
 *
 *   minimise 1/2 x' H x + f' x   subject to   lo <= A x <= hi   (row-wise, two-sided)
 *
 * Goldfarb-Idnani dual method, the C port of mpcgen.qp.solver (same data layout, Givens order,
 * tolerances and iteration count).  The dimensions are those of the data at run time, so one
 * compiled copy serves every controller of a firmware: H and A are a controller's constant
 * mpcgen_qp_data (J0 = L^-1 and H packed lower-triangular, the rows of A normalised, box rows
 * flagged), the work arrays belong to its workspace, and the caller passes the unconstrained
 * minimiser x0 = -H^-1 f and the bounds.
 *
 * This file is part of mpcgen and is copied unchanged into every generated folder; the generated
 * mpcgen_qp_config.h next to it chooses the precision (the real type, the symbol suffix, the
 * tolerances), so the sources of one precision are identical in every folder. */
#ifndef MPCGEN_QP_H
#define MPCGEN_QP_H

#include "mpcgen_qp_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Lengths of the two work arrays of a problem with n variables and m rows: Jt and R (n x n),
 * d, z, r, u, w, tmp (n), the scaled bounds (2 m); the active set (3 n), the row flags (3 m)
 * and the solver's state (MPCGEN_QP_STATE ints). */
#define MPCGEN_QP_STATE 4
#define MPCGEN_QP_REAL_WORK(n, m) (2 * (n) * (n) + 6 * (n) + 2 * (m))
#define MPCGEN_QP_INT_WORK(n, m) (3 * (n) + 3 * (m) + MPCGEN_QP_STATE)

/* Exit status of mpcgen_qp_solve: the values of mpcgen.qp.QPStatus. */
#define MPCGEN_QP_SOLVED 0
#define MPCGEN_QP_MAX_ITER_REACHED 1
#define MPCGEN_QP_INFEASIBLE 2
#define MPCGEN_QP_INVALID 3
#define MPCGEN_QP_NUMERIC 4   /* "solved", but not usable: not finite, or a row violated by more than
                                 MPCGEN_QP_ACCEPT_TOL max(1, |bound|) (mpcgen.qp.solver._unacceptable) */

/* Row kinds of mpcgen_qp_data.kind: the values of mpcgen.qp.solver.ROW_GENERAL, ROW_BOX, ROW_ZERO. */
#define MPCGEN_QP_ROW_GENERAL 0
#define MPCGEN_QP_ROW_BOX 1
#define MPCGEN_QP_ROW_ZERO 2

/* The constant data of one QP (a controller's static const arrays). */
typedef struct {
    int n;                          /* variables */
    int m;                          /* constraint rows */
    int zero_rows;                  /* rows of A that are zero (their bounds are checked to admit 0) */
    const mpcgen_qp_real *J0;       /* L^-1 with H = L L', packed lower rows (n (n + 1) / 2) */
    const mpcgen_qp_real *H;        /* H, packed lower rows (n (n + 1) / 2) */
    const mpcgen_qp_real *As;       /* general rows of A divided by their norms (row major, n columns) */
    const unsigned char *kind;      /* MPCGEN_QP_ROW_* of each row (m) */
    const int *ref;                 /* box row: its column; general row: its row in As (m) */
    const mpcgen_qp_real *sign;     /* box row: the sign of its nonzero (m) */
    const mpcgen_qp_real *norm;     /* Euclidean norm of each row of A (m) */
} mpcgen_qp_data;

/* The symbols carry the precision's suffix, so a float and a double controller link together. */
#define mpcgen_qp_solve MPCGEN_QP_SYMBOL(mpcgen_qp_solve)
#define mpcgen_qp_forget MPCGEN_QP_SYMBOL(mpcgen_qp_forget)
#define mpcgen_qp_iterations MPCGEN_QP_SYMBOL(mpcgen_qp_iterations)

/* Solve with the bounds lo, hi (m values each, -INFINITY/INFINITY allowed) and the unconstrained
 * minimiser x0 (n values).  rwork and iwork hold MPCGEN_QP_REAL_WORK(n, m) and
 * MPCGEN_QP_INT_WORK(n, m) values and keep the active set and factors between calls;
 * keep = 1: hot start from those of the previous solve (closed loop), keep = 0: cold start.
 * x (n values, not overlapping the other arguments) holds the iterate: the solution when the
 * returned MPCGEN_QP_* status is MPCGEN_QP_SOLVED (MPCGEN_QP_NUMERIC: the iterate the solver
 * ended with, which the caller must not apply). */
int mpcgen_qp_solve(const mpcgen_qp_data *qp, mpcgen_qp_real *rwork, int *iwork, const mpcgen_qp_real *x0,
                    const mpcgen_qp_real *lo, const mpcgen_qp_real *hi, int max_iter, int keep, mpcgen_qp_real *x);

/* Forget the kept active set (the next solve starts cold); also what an all-zero iwork means. */
void mpcgen_qp_forget(int *iwork);

/* Iterations (additions and removals of active rows) of the last solve. */
int mpcgen_qp_iterations(const int *iwork);

#ifdef __cplusplus
}
#endif

#endif /* MPCGEN_QP_H */
