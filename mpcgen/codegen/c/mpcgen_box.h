/* mpcgen_box.h: mpcgen's bound-row exact QP solver (primal-dual active sets on the box rows, an exact
 * Goldfarb-Idnani dual stage in range-space form for the other rows and as the fallback).
 *
 *   minimise 1/2 x' H x + f' x   subject to   lo <= A x <= hi   (row-wise, two-sided)
 *
 * The C port of mpcgen.qp.box (its module docstring is the design): the same data layout, orders,
 * tie rules, tolerances and iteration count.  The dimensions are those of the data at run time, so
 * one compiled copy serves every QP of a firmware: the constant mpcgen_box_data (H and H^-1 packed
 * lower-triangular, the rows normalised and classified) belongs to the QP, the work arrays to its
 * caller, and the caller passes the unconstrained minimiser x0 = -H^-1 f and the bounds.
 *
 * This file is part of mpcgen and is copied unchanged; the generated mpcgen_qp_config.h next to it
 * chooses the precision (the real type, the symbol suffix, the tolerances). */
#ifndef MPCGEN_BOX_H
#define MPCGEN_BOX_H

#include "mpcgen_qp.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Row kinds of mpcgen_box_data.kind: the values of mpcgen.qp.box.ROW_ZERO, ROW_BOX, ROW_PAIR, ROW_DENSE. */
#define MPCGEN_BOX_ROW_ZERO 0
#define MPCGEN_BOX_ROW_BOX 1
#define MPCGEN_BOX_ROW_PAIR 2
#define MPCGEN_BOX_ROW_DENSE 3

/* Lengths of the work arrays of a QP with n variables, m rows, a factor of at most q_max rows and at
 * most pdas_max PDAS solves per call (mpcgen.codegen.box_data.box_work_sizes):
 *   real: dx, t, zd, ws (n), the scaled bounds (2 m), wb, wy, u, sv, rv (qq), the packed factor
 *         (qq (qq + 1) / 2), qq = max(q_max, 1);
 *   int:  the state (MPCGEN_BOX_STATE), colrow, cpos (n), two row-state arrays, eq, act_pos, ign (5 m),
 *         wrow, wsig, act_row, act_sigma, act_eq, fcol (6 qq), the pdas_max + 1 64-bit signatures of
 *         the working sets of one call (MPCGEN_BOX_SIG_INTS ints each). */
#define MPCGEN_BOX_STATE 16
#define MPCGEN_BOX_SIG_INTS 2
#define MPCGEN_BOX_QQ(q_max) ((q_max) > 1 ? (q_max) : 1)
#define MPCGEN_BOX_REAL_WORK(n, m, q_max) \
    (4 * (n) + 2 * (m) + 5 * MPCGEN_BOX_QQ(q_max) + MPCGEN_BOX_QQ(q_max) * (MPCGEN_BOX_QQ(q_max) + 1) / 2)
#define MPCGEN_BOX_INT_WORK(n, m, q_max, pdas_max) \
    (MPCGEN_BOX_STATE + 2 * (n) + 5 * (m) + 6 * MPCGEN_BOX_QQ(q_max) + MPCGEN_BOX_SIG_INTS * ((pdas_max) + 1))

/* How the last solve ended (mpcgen.qp.box.solve_box's ws.info). */
#define MPCGEN_BOX_END_NONE (-1)   /* PDAS did not run (invalid data, a zero row that excludes 0) */
#define MPCGEN_BOX_END_SOLVED 0    /* PDAS converged */
#define MPCGEN_BOX_END_CYCLE 1     /* PDAS repeated a working set */
#define MPCGEN_BOX_END_CAP 2       /* PDAS reached pdas_max solves */

typedef struct {
    int stage;      /* 1 PDAS alone, 2 PDAS then the dual method, 3 the fallback */
    int pdas;       /* PDAS reduced solves */
    int dual;       /* iterations of the dual method */
    int pdas_end;   /* MPCGEN_BOX_END_* */
    int restart;    /* 1 when the dual method restarted from the empty set */
    int refined;    /* refinement steps */
    int overflow;   /* working sets cut to q_max rows */
} mpcgen_box_info;

/* The constant data of one QP (mpcgen.qp.box.BoxQPWorkspace's constants; static const arrays written by
 * mpcgen.codegen.box_data). */
typedef struct {
    int n;                          /* variables */
    int m;                          /* constraint rows */
    int q_max;                      /* rows the factor may hold (<= min(n, m)) */
    int pdas_max;                   /* cap on the PDAS solves of one call */
    int pdas_pair;                  /* 1: pair rows may enter a PDAS working set */
    int fallback_cold;              /* 1: the fallback starts from the empty set, 0: from the last working set */
    int nlate;                      /* nonzero rows that cannot enter a PDAS working set */
    mpcgen_qp_real pivot_tol;       /* relative pivot of a dependent row of the RANGE factor */
    mpcgen_qp_real cond_H;          /* condition number of H (the refinement test) */
    const mpcgen_qp_real *Hp;       /* H, packed lower rows (n (n + 1) / 2) */
    const mpcgen_qp_real *Hip;      /* H^-1, packed lower rows (n (n + 1) / 2) */
    const unsigned char *kind;      /* MPCGEN_BOX_ROW_* of each row (m) */
    const unsigned char *enter;     /* 1: the row may enter a PDAS working set (m) */
    const int *col0;                /* box and pair rows: their first column (m) */
    const int *col1;                /* pair rows: their second column (m) */
    const mpcgen_qp_real *val0;     /* the normalised nonzeros of box and pair rows (m) */
    const mpcgen_qp_real *val1;
    const mpcgen_qp_real *row_norm; /* Euclidean norm of each row of A (1 for a zero row) (m) */
    const mpcgen_qp_real *sdiag;    /* As_i' H^-1 As_i (m) */
    const int *dslot;               /* dense rows: their row in Ad and Pd, else -1 (m) */
    const mpcgen_qp_real *Ad;       /* the normalised dense rows (ndense x n, row major) */
    const mpcgen_qp_real *Pd;       /* H^-1 As_i of the dense rows (ndense x n) */
} mpcgen_box_data;

#define mpcgen_box_solve MPCGEN_QP_SYMBOL(mpcgen_box_solve)
#define mpcgen_box_forget MPCGEN_QP_SYMBOL(mpcgen_box_forget)
#define mpcgen_box_iterations MPCGEN_QP_SYMBOL(mpcgen_box_iterations)
#define mpcgen_box_get_info MPCGEN_QP_SYMBOL(mpcgen_box_get_info)

/* Solve with the bounds lo, hi (m values each, -INFINITY/INFINITY allowed) and the unconstrained
 * minimiser x0 (n values).  rwork and iwork hold MPCGEN_BOX_REAL_WORK(n, m, q_max) and
 * MPCGEN_BOX_INT_WORK(n, m, q_max, pdas_max) values and keep the working set and the factor between
 * calls (an all-zero iwork is a workspace without a kept set); keep = 1: hot start from those of the
 * previous solve, keep = 0: cold start.  max_iter caps the PDAS solves plus the iterations of the
 * dual method (mpcgen.qp.box: 10 (n + m) + 50 + pdas_max by default).  x (n values, not overlapping
 * the other arguments) receives the answer; the status is an MPCGEN_QP_* value (mpcgen_qp.h) with
 * the same meaning and the same NUMERIC acceptance rule as mpcgen_qp_solve. */
int mpcgen_box_solve(const mpcgen_box_data *qp, mpcgen_qp_real *rwork, int *iwork, const mpcgen_qp_real *x0,
                     const mpcgen_qp_real *lo, const mpcgen_qp_real *hi, int max_iter, int keep, mpcgen_qp_real *x);

/* Forget the kept working set (the next solve starts cold). */
void mpcgen_box_forget(int *iwork);

/* Iterations of the last solve (PDAS solves plus additions and removals of the dual method). */
int mpcgen_box_iterations(const int *iwork);

/* How the last solve went (stage, PDAS solves, dual iterations, how PDAS ended, ...). */
void mpcgen_box_get_info(const int *iwork, mpcgen_box_info *info);

#ifdef __cplusplus
}
#endif

#endif /* MPCGEN_BOX_H */
