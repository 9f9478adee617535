/* mpcgen_qp.c: mpcgen's dense Goldfarb-Idnani dual active-set QP solver (see mpcgen_qp.h).
 * A line-by-line port of mpcgen.qp.solver: each static function below is the Python helper of the
 * same name (see its docstring).  No allocation, no recursion; every loop is bounded by the
 * dimensions of the data or by the iteration cap.  This file is part of mpcgen and is copied
 * unchanged into every generated folder; mpcgen_qp_config.h chooses the precision. */
#include <math.h>
#include "mpcgen_qp.h"

typedef mpcgen_qp_real real;

static const real TOL = MPCGEN_QP_TOL;            /* primal feasibility, relative */
static const real DUAL_TOL = MPCGEN_QP_DUAL_TOL;  /* dual feasibility of the final active set, relative */
static const real DEP_TOL2 = MPCGEN_QP_DEP_TOL2;  /* linear dependence, squared */
static const real R_TOL = MPCGEN_QP_R_TOL;        /* ratio test threshold on r, relative */
static const real TIE = MPCGEN_QP_TIE;            /* relative tie tolerance of the choices */
static const real ACCEPT_TOL = MPCGEN_QP_ACCEPT_TOL;  /* acceptance of a solved answer, relative */
static const real ZERO = MPCGEN_QP_ZERO;
static const real ONE = MPCGEN_QP_ONE;

/* The solver's state in iwork[0 .. MPCGEN_QP_STATE). */
#define STATE_Q 0          /* number of active rows */
#define STATE_KEPT 1       /* 1 once Jt, R and the active set hold a solve's factors */
#define STATE_JT_READY 2   /* 0 after a cold start until Jt = J0 is needed (lazy copy) */
#define STATE_ITER 3       /* iterations of the last solve (additions + removals) */

/* Packed lower-triangular index of (i, j), j <= i. */
#define PK(i, j) ((i) * ((i) + 1) / 2 + (j))

/* The work arrays of one solve, as the fields of mpcgen.qp.QPWorkspace. */
typedef struct {
    int n, m;
    const unsigned char *kind;
    const int *ref;
    const real *sign;
    const real *As;
    const real *J0;
    const real *H;
    const real *x0;      /* unconstrained minimiser -H^-1 f (the caller's) */
    real *Jt;            /* J' with J' N_act = [R; 0], reset from J0 cold */
    real *R;             /* upper-triangular factor of the active normals */
    real *x;             /* iterate (the caller's x: the solution after SOLVED) */
    real *d;
    real *z;
    real *r;
    real *u;             /* multipliers of the active rows (normalised) */
    real *w;
    real *tmp;
    real *lo_s;          /* bounds of the call divided by the row norms */
    real *hi_s;
    int *act_row;        /* active rows in the order they were added */
    int *act_sigma;      /* +1 lower side, -1 upper side */
    int *act_eq;         /* 1 for a row with lo == hi */
    int *eq;
    int *act_pos;        /* position in the active set or -1 */
    int *ign;            /* iteration at which the row was found implied, or -1 */
    int q;
    int kept;
    int jt_ready;
    int iter;
} workspace;

static inline real absr(real v)
{
    return v < ZERO ? -v : v;
}

/* v - v is +0 for a finite v and NaN for NaN and +-Inf, and NaN fails every comparison */
static inline int is_finite(real v)
{
    return v - v <= ZERO;
}

/* v == 0 (IEEE: true for +-0, false for NaN) without == on reals, which -Wfloat-equal flags: each call
 * skips an exact zero on purpose (a structural zero, an entry a rotation has zeroed), as the Python
 * reference's `== 0.0` / `!= 0.0` does, so no tolerance belongs there */
static inline int is_zero(real v)
{
    return v <= ZERO && v >= ZERO;
}

static inline real row_value(const workspace *ws, int i, const real *x)
{
    int k;
    real s = ZERO;
    const real *a;
    if (ws->kind[i] == MPCGEN_QP_ROW_BOX) {
        return ws->sign[i] * x[ws->ref[i]];
    }
    if (ws->kind[i] == MPCGEN_QP_ROW_ZERO) {
        return ZERO;
    }
    a = &ws->As[ws->ref[i] * ws->n];
    for (k = 0; k < ws->n; ++k) {
        s += a[k] * x[k];
    }
    return s;
}

static inline real side_bound(const workspace *ws, int i, int sigma)
{
    return sigma > 0 ? ws->lo_s[i] : ws->hi_s[i];
}

static real xscale(const workspace *ws)
{
    int k;
    const int n = ws->n;
    real xs = ONE;
    for (k = 0; k < n; ++k) {
        if (absr(ws->x[k]) > xs) {
            xs = absr(ws->x[k]);
        }
    }
    return xs;
}

/* d = Jt n_p, n_p = sigma As[i]; returns ||d||^2 */
static real compute_d(workspace *ws, int i, int sigma)
{
    int k;
    const int n = ws->n;
    real dn2 = ZERO;
    if (ws->kind[i] == MPCGEN_QP_ROW_BOX) {
        const int col = ws->ref[i];
        const real sgn = (real)sigma * ws->sign[i];
        for (k = 0; k < n; ++k) {
            ws->d[k] = ws->Jt[k * n + col] * sgn;
        }
    } else {
        const real *a = &ws->As[ws->ref[i] * n];
        int j;
        for (k = 0; k < n; ++k) {
            real s = ZERO;
            for (j = 0; j < n; ++j) {
                s += ws->Jt[k * n + j] * a[j];
            }
            ws->d[k] = sigma < 0 ? -s : s;
        }
    }
    for (k = 0; k < n; ++k) {
        dn2 += ws->d[k] * ws->d[k];
    }
    return dn2;
}

/* y += a x over n entries (two per pass: each entry is computed on its own, so the pairs only let
 * the compiler use vector registers), the numpy axpy ``y += a * x`` of the reference */
static inline void axpy(real *restrict y, real a, const real *restrict x, int n)
{
    int j;
    for (j = 0; j + 1 < n; j += 2) {
        const real y0 = y[j] + a * x[j];
        const real y1 = y[j + 1] + a * x[j + 1];
        y[j] = y0;
        y[j + 1] = y1;
    }
    for (; j < n; ++j) {
        y[j] += a * x[j];
    }
}

/* z = sum_{k >= q} d[k] Jt[k] */
static void compute_z(workspace *ws)
{
    int k, j;
    const int n = ws->n;
    for (j = 0; j < n; ++j) {
        ws->z[j] = ZERO;
    }
    for (k = ws->q; k < n; ++k) {
        const real dk = ws->d[k];
        if (!is_zero(dk)) {
            axpy(ws->z, dk, &ws->Jt[k * n], n);
        }
    }
}

/* R[:q,:q] r = d[:q] by back substitution */
static void compute_r(workspace *ws)
{
    int i, j;
    const int q = ws->q, n = ws->n;
    for (i = q - 1; i >= 0; --i) {
        real s = ws->d[i];
        for (j = i + 1; j < q; ++j) {
            s -= ws->R[i * n + j] * ws->r[j];
        }
        ws->r[i] = s / ws->R[i * n + i];
    }
}

/* ratio test of the partial step: returns k (or -1) and t1 */
static int blocking(const workspace *ws, real *t1)
{
    int j, k = -1;
    real rmax = ONE, thresh;
    for (j = 0; j < ws->q; ++j) {
        if (absr(ws->r[j]) > rmax) {
            rmax = absr(ws->r[j]);
        }
    }
    thresh = R_TOL * rmax;
    *t1 = ZERO;
    for (j = 0; j < ws->q; ++j) {
        real ratio;
        if (ws->act_eq[j] || !(ws->r[j] > thresh)) {
            continue;
        }
        ratio = ws->u[j] / ws->r[j];
        if (k < 0 || ratio < *t1 - TIE * absr(*t1)
            || (ratio <= *t1 + TIE * absr(*t1) && ws->act_row[j] < ws->act_row[k])) {
            *t1 = ratio;
            k = j;
        }
    }
    return k;
}

/* c, s, h of the rotation [c s; -s c] [a; b] = [h; 0], h = sqrt(a^2 + b^2) >= 0.
 * Below MPCGEN_QP_GIVENS_TINY (2^-60 in float) a^2 + b^2 would fall into or near the subnormal
 * range, where it keeps only a few bits: c and s computed from it are not normalised and the
 * rotation of Jt is not orthogonal.  The entries of J0 = L^-1 of an MPC Hessian decay
 * exponentially away from the diagonal, so in float they reach 1e-20 and below: on the 200-variable
 * bench problem random_m2_n100_tight the first addition alone left Jt H Jt' - I at 0.4 (instead of
 * 1e-7), and the answers were 2.5e-2 off.  Those entries are divided by the larger magnitude first
 * (the hypot scaling).  In double the macro is 0: the squares underflow only below 1.5e-154, and the
 * rotations stay those of mpcgen.qp.solver._givens bit for bit. */
static void givens(real a, real b, real *c, real *s, real *h)
{
    const real aa = absr(a), ab = absr(b);
    const real big = aa > ab ? aa : ab;
    if (big < MPCGEN_QP_GIVENS_TINY && big > ZERO) {
        const real as = a / big, bs = b / big;
        const real hs = MPCGEN_QP_SQRT(as * as + bs * bs);
        *c = as / hs;
        *s = bs / hs;
        *h = big * hs;
        return;
    }
    *h = MPCGEN_QP_SQRT(a * a + b * b);
    if (is_zero(*h)) {
        *c = ONE;
        *s = ZERO;
        return;
    }
    *c = a / *h;
    *s = b / *h;
}

/* rows i and k of an n-column matrix, columns start..stop-1 (two columns per pass: each is
 * computed on its own, so the pairs only let the compiler use vector registers) */
static inline void rotate_rows(real *M, int n, int i, int k, real c, real s, int start, int stop)
{
    int col;
    real *restrict mi = &M[i * n];
    real *restrict mk = &M[k * n];
    for (col = start; col + 1 < stop; col += 2) {
        const real a0 = mi[col], a1 = mi[col + 1];
        const real b0 = mk[col], b1 = mk[col + 1];
        mi[col] = c * a0 + s * b0;
        mi[col + 1] = c * a1 + s * b1;
        mk[col] = c * b0 - s * a0;
        mk[col + 1] = c * b1 - s * a1;
    }
    for (; col < stop; ++col) {
        const real a = mi[col];
        const real b = mk[col];
        mi[col] = c * a + s * b;
        mk[col] = c * b - s * a;
    }
}

static void clip_multipliers(workspace *ws)
{
    int j;
    for (j = 0; j < ws->q; ++j) {
        if (!ws->act_eq[j] && ws->u[j] < ZERO) {
            ws->u[j] = ZERO;
        }
    }
}

static void add_constraint(workspace *ws, int row, int sigma, real uval)
{
    int j, i;
    const int q = ws->q, n = ws->n;
    real c, s, h;
    for (j = n - 1; j > q; --j) {
        if (is_zero(ws->d[j])) {
            continue;
        }
        givens(ws->d[j - 1], ws->d[j], &c, &s, &h);
        ws->d[j - 1] = h;
        ws->d[j] = ZERO;
        rotate_rows(ws->Jt, n, j - 1, j, c, s, 0, n);
    }
    if (ws->d[q] < ZERO) {
        ws->d[q] = -ws->d[q];
        for (i = 0; i < n; ++i) {
            ws->Jt[q * n + i] = -ws->Jt[q * n + i];
        }
    }
    for (i = 0; i <= q; ++i) {
        ws->R[i * n + q] = ws->d[i];
    }
    ws->act_row[q] = row;
    ws->act_sigma[q] = sigma;
    ws->act_eq[q] = ws->eq[row];
    ws->u[q] = uval;
    ws->act_pos[row] = q;
    ws->q = q + 1;
}

static void drop_constraint(workspace *ws, int k)
{
    int i, j;
    const int q = ws->q, n = ws->n;
    ws->act_pos[ws->act_row[k]] = -1;
    for (j = k; j < q - 1; ++j) {
        for (i = 0; i < j + 2; ++i) {
            ws->R[i * n + j] = ws->R[i * n + j + 1];
        }
    }
    for (i = 0; i < q; ++i) {
        ws->R[i * n + q - 1] = ZERO;
    }
    for (j = k; j < q - 1; ++j) {
        const real a = ws->R[j * n + j];
        const real b = ws->R[(j + 1) * n + j];
        if (!is_zero(b)) {
            real c, s, h;
            givens(a, b, &c, &s, &h);
            ws->R[j * n + j] = h;
            ws->R[(j + 1) * n + j] = ZERO;
            rotate_rows(ws->R, n, j, j + 1, c, s, j + 1, q - 1);
            rotate_rows(ws->Jt, n, j, j + 1, c, s, 0, n);
        } else if (a < ZERO) {
            for (i = j; i < q - 1; ++i) {
                ws->R[j * n + i] = -ws->R[j * n + i];
            }
            for (i = 0; i < n; ++i) {
                ws->Jt[j * n + i] = -ws->Jt[j * n + i];
            }
        }
    }
    for (j = k; j < q - 1; ++j) {
        ws->act_row[j] = ws->act_row[j + 1];
        ws->act_sigma[j] = ws->act_sigma[j + 1];
        ws->act_eq[j] = ws->act_eq[j + 1];
        ws->u[j] = ws->u[j + 1];
        ws->act_pos[ws->act_row[j]] = j;
    }
    ws->act_row[q - 1] = -1;
    ws->act_sigma[q - 1] = 0;
    ws->act_eq[q - 1] = 0;
    ws->u[q - 1] = ZERO;
    ws->q = q - 1;
}

/* R' w = b_act - N_act' x0, R u = w */
static void eqp_multipliers(workspace *ws)
{
    int i, j;
    const int q = ws->q, n = ws->n;
    for (i = 0; i < q; ++i) {
        const int row = ws->act_row[i];
        const int sg = ws->act_sigma[i];
        real v = (real)sg * (side_bound(ws, row, sg) - row_value(ws, row, ws->x0));
        for (j = 0; j < i; ++j) {
            v -= ws->R[j * n + i] * ws->w[j];
        }
        ws->w[i] = v / ws->R[i * n + i];
    }
    for (i = q - 1; i >= 0; --i) {
        real v = ws->w[i];
        for (j = i + 1; j < q; ++j) {
            v -= ws->R[i * n + j] * ws->u[j];
        }
        ws->u[i] = v / ws->R[i * n + i];
    }
}

/* x = x0 + sum_{j<q} w[j] Jt[j] */
static void eqp_primal(workspace *ws)
{
    int i, j;
    const int n = ws->n;
    for (i = 0; i < n; ++i) {
        ws->x[i] = ws->x0[i];
    }
    for (j = 0; j < ws->q; ++j) {
        axpy(ws->x, ws->w[j], &ws->Jt[j * n], n);
    }
}

/* one step of iterative refinement of the KKT system of the active set (f = -H x0) */
static void kkt_correction(workspace *ws)
{
    int i, j, k;
    const int q = ws->q, n = ws->n;
    real *g = ws->z;
    real *sv = ws->d;
    real *v1 = ws->r;
    for (i = 0; i < n; ++i) {
        ws->tmp[i] = ws->x[i] - ws->x0[i];
    }
    for (i = 0; i < n; ++i) {
        real s = ZERO;
        for (j = 0; j <= i; ++j) {
            s += ws->H[PK(i, j)] * ws->tmp[j];
        }
        for (j = i + 1; j < n; ++j) {
            s += ws->H[PK(j, i)] * ws->tmp[j];
        }
        g[i] = -s;
    }
    for (j = 0; j < q; ++j) {
        const int row = ws->act_row[j];
        const real coef = ws->u[j] * (real)ws->act_sigma[j];
        if (ws->kind[row] == MPCGEN_QP_ROW_BOX) {
            g[ws->ref[row]] += coef * ws->sign[row];
        } else {
            const real *a = &ws->As[ws->ref[row] * n];
            for (i = 0; i < n; ++i) {
                g[i] += coef * a[i];
            }
        }
    }
    for (k = 0; k < n; ++k) {
        real s = ZERO;
        for (i = 0; i < n; ++i) {
            s += ws->Jt[k * n + i] * g[i];
        }
        sv[k] = s;
    }
    for (i = 0; i < q; ++i) {
        const int row = ws->act_row[i];
        const int sg = ws->act_sigma[i];
        real e = (real)sg * (side_bound(ws, row, sg) - row_value(ws, row, ws->x));
        for (j = 0; j < i; ++j) {
            e -= ws->R[j * n + i] * v1[j];
        }
        v1[i] = e / ws->R[i * n + i];
    }
    for (i = q - 1; i >= 0; --i) {
        real s = v1[i] - sv[i];
        for (j = i + 1; j < q; ++j) {
            s -= ws->R[i * n + j] * ws->w[j];
        }
        ws->w[i] = s / ws->R[i * n + i];
    }
    for (i = 0; i < q; ++i) {
        ws->u[i] += ws->w[i];
    }
    for (k = 0; k < n; ++k) {
        axpy(ws->x, k < q ? v1[k] : sv[k], &ws->Jt[k * n], n);
    }
}

/* most negative inequality multiplier below threshold (lowest position on ties), or -1 */
static int most_negative_multiplier(const workspace *ws, real threshold)
{
    int j, k = -1;
    real umin = threshold;
    for (j = 0; j < ws->q; ++j) {
        if (!ws->act_eq[j] && ws->u[j] < umin) {
            umin = ws->u[j];
            k = j;
        }
    }
    return k;
}

/* u and x from the active set, then one KKT refinement step; returns whether the multipliers are
   dual feasible (none of an inequality below -DUAL_TOL max(1, max|u|), before and after the
   refinement step), mpcgen.qp.solver._refine */
static int refine(workspace *ws)
{
    int j, dual_ok;
    real scale = ONE;
    eqp_multipliers(ws);
    for (j = 0; j < ws->q; ++j) {
        const real a = ws->u[j] < ZERO ? -ws->u[j] : ws->u[j];
        if (a > scale) {
            scale = a;
        }
    }
    dual_ok = most_negative_multiplier(ws, -DUAL_TOL * scale) < 0;
    eqp_primal(ws);
    kkt_correction(ws);
    /* the corrected multipliers are the reported ones: checked too, before the clipping */
    dual_ok = dual_ok && most_negative_multiplier(ws, -DUAL_TOL * scale) < 0;
    clip_multipliers(ws);
    return dual_ok;
}

/* most violated side of a non-active row: returns the row (or -1), its side in *sigma */
static int most_violated(const workspace *ws, int it, int *sigma)
{
    int i, p = -1, side = 0;
    const int m = ws->m;
    /* TOL max(xs, |b|) < v  <=>  TOL xs < v and TOL |b| < v (rounding is monotonic) */
    const real txs = TOL * xscale(ws);
    real best = ZERO;
    for (i = 0; i < m; ++i) {
        real v, lo, hi, viol;
        if (ws->act_pos[i] >= 0 || ws->kind[i] == MPCGEN_QP_ROW_ZERO || ws->ign[i] == it) {
            continue;
        }
        v = row_value(ws, i, ws->x);
        lo = ws->lo_s[i];
        hi = ws->hi_s[i];
        if (lo > -(real)INFINITY) {
            viol = lo - v;
            if (viol > txs && viol > TOL * absr(lo) && viol > best * (ONE + TIE)) {
                best = viol;
                p = i;
                side = 1;
            }
        }
        if (hi < (real)INFINITY) {
            viol = v - hi;
            if (viol > txs && viol > TOL * absr(hi) && viol > best * (ONE + TIE)) {
                best = viol;
                p = i;
                side = -1;
            }
        }
    }
    *sigma = side;
    return p;
}

/* Jt = J0 (full, zeros above the diagonal).  Done lazily, at the first addition after a cold
 * start: a solve that adds nothing never reads Jt.  (R needs no reset: only its leading q x q
 * block is ever read, and every entry of it is written by add_constraint first.) */
static void reset_jt(workspace *ws)
{
    int i, j;
    const int n = ws->n;
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            ws->Jt[i * n + j] = j <= i ? ws->J0[PK(i, j)] : ZERO;
        }
    }
    ws->jt_ready = 1;
}

static void empty_active_set(workspace *ws)
{
    int i;
    const int n = ws->n, m = ws->m;
    for (i = 0; i < n; ++i) {
        ws->u[i] = ZERO;
        ws->act_row[i] = -1;
        ws->act_sigma[i] = 0;
        ws->act_eq[i] = 0;
        ws->x[i] = ws->x0[i];
    }
    for (i = 0; i < m; ++i) {
        ws->act_pos[i] = -1;
        ws->ign[i] = -1;
    }
    ws->q = 0;
    ws->jt_ready = 0;
}

/* the active set and factors of the previous solve, made an S-pair for the new data */
static int hot_start(workspace *ws, int max_iter)
{
    int it = 0, j, k, guard;
    const int n = ws->n, m = ws->m;
    for (j = 0; j < m; ++j) {
        ws->ign[j] = -1;
    }
    j = 0;
    for (guard = 0; guard < n && j < ws->q; ++guard) {
        const int row = ws->act_row[j];
        ws->act_eq[j] = ws->eq[row];
        if (!ws->eq[row] && !is_finite(side_bound(ws, row, ws->act_sigma[j]))) {
            if (it >= max_iter) {
                empty_active_set(ws);
                return it;
            }
            drop_constraint(ws, j);
            ++it;
            continue;
        }
        ++j;
    }
    for (guard = 0; guard < n && ws->q > 0; ++guard) {
        eqp_multipliers(ws);
        k = most_negative_multiplier(ws, ZERO);
        if (k < 0) {
            break;
        }
        if (it >= max_iter) {
            empty_active_set(ws);
            return it;
        }
        drop_constraint(ws, k);
        ++it;
    }
    if (ws->q > 0) {
        eqp_primal(ws);
    } else {
        real *restrict u = ws->u, *restrict x = ws->x;
        const real *restrict x0 = ws->x0;
        for (j = 0; j < n; ++j) {
            u[j] = ZERO;
        }
        for (j = 0; j < n; ++j) {
            x[j] = x0[j];
        }
    }
    return it;
}

/* mpcgen.qp.solver._unacceptable: 1 when a solved x is not finite or violates a row by more than
   ACCEPT_TOL of its bound's scale max(1, |bound|) (an infinite bound has scale 1) */
static int unacceptable(const workspace *ws, const mpcgen_qp_data *qp, const real *lo, const real *hi)
{
    int i;
    for (i = 0; i < ws->n; ++i) {
        if (!is_finite(ws->x[i])) {
            return 1;
        }
    }
    for (i = 0; i < ws->m; ++i) {
        const real ax = row_value(ws, i, ws->x) * qp->norm[i];
        const real l = lo[i], h = hi[i];
        const real sl = is_finite(l) && absr(l) > ONE ? absr(l) : ONE;
        const real sh = is_finite(h) && absr(h) > ONE ? absr(h) : ONE;
        const real vl = (l - ax) / sl, vh = (ax - h) / sh;
        if (!(vl <= ACCEPT_TOL) || !(vh <= ACCEPT_TOL)) {   /* NaN counts as violated */
            return 1;
        }
    }
    return 0;
}

/* mpcgen.qp.solver.solve on the workspace (the caller stores the state and the solution) */
static int solve(workspace *ws, const mpcgen_qp_data *qp, const real *lo, const real *hi, int max_iter, int keep)
{
    int i, j, it = 0, dirty, pass, hot, restarted;  /* hot: started from the kept factors */
    const int n = ws->n, m = ws->m;
    const int pass_cap = (max_iter + 2) * (m + 2);   /* each pass adds, drops, or marks one row as implied */

    for (i = 0; i < n; ++i) {
        if (!is_finite(ws->x0[i])) {
            ws->iter = 0;
            return MPCGEN_QP_INVALID;
        }
    }
    {   /* check and scale the bounds in one pass (lo_s, hi_s are per call) */
        const real *restrict norm = qp->norm;
        real *restrict lo_s = ws->lo_s, *restrict hi_s = ws->hi_s;
        int *restrict eq = ws->eq;
        for (i = 0; i < m; ++i) {
            const real l = lo[i], h = hi[i];
            if (!(l <= h) || l >= (real)INFINITY || h <= -(real)INFINITY) {   /* NaN fails l <= h too */
                ws->iter = 0;
                return MPCGEN_QP_INVALID;
            }
            lo_s[i] = l / norm[i];
            hi_s[i] = h / norm[i];
            eq[i] = !(l < h);   /* l == h, as l <= h here */
        }
    }
    for (i = 0; i < m && qp->zero_rows > 0; ++i) {   /* a zero row's bounds must admit 0 */
        const real l = lo[i], h = hi[i];
        if (ws->kind[i] == MPCGEN_QP_ROW_ZERO
            && (l > TOL * (absr(l) > ONE ? absr(l) : ONE) || h < -TOL * (absr(h) > ONE ? absr(h) : ONE))) {
            empty_active_set(ws);
            ws->kept = 1;
            ws->iter = 0;
            return MPCGEN_QP_INFEASIBLE;
        }
    }
    hot = keep && ws->kept;
    if (hot) {
        it = hot_start(ws, max_iter);
    } else {
        empty_active_set(ws);
    }
    ws->kept = 1;
    dirty = ws->q > 0;   /* a hot-started set gets the final refinement too */
    restarted = !hot;

    for (pass = 0; pass < pass_cap; ++pass) {
        int sigma, inner;
        real up = ZERO;
        const int p = most_violated(ws, it, &sigma);
        if (p < 0) {
            if (dirty) {
                const int dual_ok = refine(ws);
                dirty = 0;
                if (!dual_ok && !restarted) {   /* a hot start gone wrong: once more, cold */
                    restarted = 1;
                    empty_active_set(ws);
                }
                continue;
            }
            ws->iter = it;
            return MPCGEN_QP_SOLVED;
        }
        for (inner = 0; inner <= max_iter; ++inner) {
            real dn2, ztn = ZERO, t1, t;
            int q, k, dependent, full;
            if (!ws->jt_ready) {
                reset_jt(ws);
            }
            dn2 = compute_d(ws, p, sigma);
            q = ws->q;
            for (j = q; j < n; ++j) {
                ztn += ws->d[j] * ws->d[j];
            }
            dependent = ztn <= DEP_TOL2 * dn2;
            compute_r(ws);
            k = blocking(ws, &t1);
            if (k < 0) {
                t1 = (real)INFINITY;
            }
            if (dependent) {
                real bp = (real)sigma * side_bound(ws, p, sigma);
                real gap = bp;
                real gscale = absr(bp) > ONE ? absr(bp) : ONE;
                for (j = 0; j < q; ++j) {
                    const int sj = ws->act_sigma[j];
                    const real rj_bj = ws->r[j] * (real)sj * side_bound(ws, ws->act_row[j], sj);
                    gap -= rj_bj;
                    gscale += absr(rj_bj);
                }
                if (gap <= TOL * gscale) {
                    if (!is_zero(up)) {
                        for (j = 0; j < q; ++j) {
                            ws->u[j] += up * ws->r[j];
                        }
                        clip_multipliers(ws);
                    }
                    ws->ign[p] = it;
                    break;
                }
                if (k < 0) {
                    ws->iter = it;
                    return MPCGEN_QP_INFEASIBLE;
                }
            }
            if (it >= max_iter) {
                ws->iter = it;
                return MPCGEN_QP_MAX_ITER_REACHED;
            }
            if (dependent) {
                t = t1;
                full = 0;
            } else {
                real slack;
                compute_z(ws);
                slack = (real)sigma * (side_bound(ws, p, sigma) - row_value(ws, p, ws->x));
                t = (slack > ZERO ? slack : ZERO) / ztn;
                full = k < 0 || t <= t1 + TIE * absr(t1);
                if (!full) {
                    t = t1;
                }
                for (j = 0; j < n; ++j) {
                    ws->x[j] += t * ws->z[j];
                }
            }
            for (j = 0; j < q; ++j) {
                ws->u[j] -= t * ws->r[j];
            }
            clip_multipliers(ws);
            up += t;
            ++it;
            dirty = 1;
            if (full) {
                add_constraint(ws, p, sigma, up);
                break;
            }
            ws->u[k] = ZERO;
            drop_constraint(ws, k);
        }
    }
    ws->iter = it;
    return MPCGEN_QP_MAX_ITER_REACHED;
}

int mpcgen_qp_solve(const mpcgen_qp_data *qp, mpcgen_qp_real *rwork, int *iwork, const mpcgen_qp_real *x0,
                    const mpcgen_qp_real *lo, const mpcgen_qp_real *hi, int max_iter, int keep, mpcgen_qp_real *x)
{
    workspace ws;
    int status;
    const int n = qp->n, m = qp->m;
    ws.n = n;
    ws.m = m;
    ws.kind = qp->kind;
    ws.ref = qp->ref;
    ws.sign = qp->sign;
    ws.As = qp->As;
    ws.J0 = qp->J0;
    ws.H = qp->H;
    ws.x0 = x0;
    ws.x = x;
    ws.Jt = rwork;
    ws.R = ws.Jt + n * n;
    ws.d = ws.R + n * n;
    ws.z = ws.d + n;
    ws.r = ws.z + n;
    ws.u = ws.r + n;
    ws.w = ws.u + n;
    ws.tmp = ws.w + n;
    ws.lo_s = ws.tmp + n;
    ws.hi_s = ws.lo_s + m;
    ws.act_row = iwork + MPCGEN_QP_STATE;
    ws.act_sigma = ws.act_row + n;
    ws.act_eq = ws.act_sigma + n;
    ws.eq = ws.act_eq + n;
    ws.act_pos = ws.eq + m;
    ws.ign = ws.act_pos + m;
    ws.q = iwork[STATE_Q];
    ws.kept = iwork[STATE_KEPT];
    ws.jt_ready = iwork[STATE_JT_READY];
    ws.iter = iwork[STATE_ITER];
    status = solve(&ws, qp, lo, hi, max_iter, keep);
    if (status == MPCGEN_QP_SOLVED && unacceptable(&ws, qp, lo, hi)) {
        status = MPCGEN_QP_NUMERIC;
    }
    iwork[STATE_Q] = ws.q;
    iwork[STATE_KEPT] = ws.kept;
    iwork[STATE_JT_READY] = ws.jt_ready;
    iwork[STATE_ITER] = ws.iter;
    return status;
}

void mpcgen_qp_forget(int *iwork)
{
    iwork[STATE_KEPT] = 0;
}

int mpcgen_qp_iterations(const int *iwork)
{
    return iwork[STATE_ITER];
}
