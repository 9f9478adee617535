/* mpcgen_box.c: mpcgen's bound-row exact QP solver (see mpcgen_box.h).
 * A line-by-line port of mpcgen.qp.box: each static function below is the Python helper of the same
 * name without its leading underscore (see its docstring); the few without one (dot, axpy, two_add,
 * add_hinv_col, row_into, row_residual, sig_store, is_kept, swap_states, gi_reset_set) are loops the
 * Python writes with numpy or inline.  No allocation, no recursion, no static state; every loop is
 * bounded by the dimensions of the data or by the iteration caps (the two the Python does not have,
 * in pdas and gi_run, are never reached).  The row states of the PDAS update go to the second of two
 * arrays that then swap roles (the Python swaps ws.st and ws.st2; iwork records which is which).  The
 * residuals that the Python computes in numpy's longdouble are compensated dot products here
 * (Ogita, Rump and Oishi's Dot2 with fma).  This file is part of mpcgen and is copied unchanged;
 * mpcgen_qp_config.h chooses the precision. */
#include <math.h>
#include <stdint.h>
#include "mpcgen_box.h"

typedef mpcgen_qp_real real;

static const real TOL = MPCGEN_QP_TOL;            /* primal feasibility, relative */
static const real DUAL_TOL = MPCGEN_QP_DUAL_TOL;  /* dual feasibility of the final active set, relative */
static const real R_TOL = MPCGEN_QP_R_TOL;        /* ratio test threshold on r, relative */
static const real TIE = MPCGEN_QP_TIE;            /* relative tie tolerance of the choices */
static const real ACCEPT_TOL = MPCGEN_QP_ACCEPT_TOL;  /* acceptance of a solved answer, relative */
static const real REFINE_TOL = MPCGEN_BOX_REFINE_TOL; /* refinement when the error estimate exceeds it */
static const real EPS = MPCGEN_BOX_EPS;           /* the unit roundoff of the error estimate */
static const real ZERO = MPCGEN_QP_ZERO;
static const real ONE = MPCGEN_QP_ONE;

/* Row states (mpcgen.qp.box.FREE, AT_LOWER, AT_UPPER, AT_EQUAL) and factor types. */
#define FREE 0
#define AT_LOWER 1
#define AT_UPPER 2
#define AT_EQUAL 3
#define F_NONE 0
#define F_RANGE 1
#define F_FREE 2

/* The solver's state in iwork[0 .. MPCGEN_BOX_STATE). */
#define S_FTYPE 0
#define S_Q 1
#define S_NF 2
#define S_KEPT 3
#define S_SWAP 4      /* 1: the row states are in the second of the two state arrays */
#define S_ITER 5
#define S_STAGE 6
#define S_PDAS 7
#define S_DUAL 8
#define S_END 9
#define S_RESTART 10
#define S_REFINED 11
#define S_OVERFLOW 12

#define PK(i, j) ((i) * ((i) + 1) / 2 + (j))

typedef struct {
    const mpcgen_box_data *d;
    int n, m, q_max;
    const real *xu;      /* the unconstrained minimiser (the caller's x0) */
    real *x;             /* iterate (the caller's x) */
    real *dx, *t, *zd, *w;
    real *lo_s, *hi_s;
    real *wb, *wy, *u, *sv, *rv, *Lp;
    int *colrow, *cpos, *st, *st2, *eq, *act_pos, *ign;
    int *wrow, *wsig, *act_row, *act_sigma, *act_eq, *fcol, *sig;
    int ftype, q, nf, kept, ymiss, swap;
    int stage, pdas, dual, pdas_end, restart, refined, overflow;
} workspace;

static inline real absr(real v)
{
    return v < ZERO ? -v : v;
}

static inline real maxr(real a, real b)
{
    return a > b ? a : b;
}

/* v - v is +0 for a finite v and NaN for NaN and +-Inf, and NaN fails every comparison */
static inline int is_finite(real v)
{
    return v - v <= ZERO;
}

/* v == 0 (IEEE: true for +-0, false for NaN) without == on reals, which -Wfloat-equal flags: each call
 * skips an exact zero on purpose (a multiplier or dual direction entry that is 0), as the Python
 * reference's `!= 0.0` does, so no tolerance belongs there */
static inline int is_zero(real v)
{
    return v <= ZERO && v >= ZERO;
}

static inline int pidx(int i, int j)
{
    return i >= j ? PK(i, j) : PK(j, i);
}

static inline real hinv(const workspace *ws, int i, int j)
{
    return ws->d->Hip[pidx(i, j)];
}

static inline real hmat(const workspace *ws, int i, int j)
{
    return ws->d->Hp[pidx(i, j)];
}

/* a'b with four accumulators (the reference's numpy dot sums in its own order too) */
static inline real dot(const real *restrict a, const real *restrict b, int n)
{
    int k = 0;
    real s0 = ZERO, s1 = ZERO, s2 = ZERO, s3 = ZERO;
    for (; k + 4 <= n; k += 4) {
        s0 += a[k] * b[k];
        s1 += a[k + 1] * b[k + 1];
        s2 += a[k + 2] * b[k + 2];
        s3 += a[k + 3] * b[k + 3];
    }
    for (; k < n; ++k) {
        s0 += a[k] * b[k];
    }
    return (s0 + s1) + (s2 + s3);
}

/* y += a x over n entries (each entry on its own: the pairs only let the compiler use vector registers) */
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

/* Dot2 (Ogita, Rump, Oishi 2005): a sum of products in twice the working precision.  The state is
 * (s, c); add a * b with two_add, read s + c. */
static inline void two_add(real *s, real *c, real a, real b)
{
    const real p = a * b;
    const real e = MPCGEN_BOX_FMA(a, b, -p);
    const real t = *s + p;
    const real z = t - *s;
    *c += ((*s - (t - z)) + (p - z)) + e;
    *s = t;
}

/* ---------------------------------------------------------------- row helpers */

static inline real row_value(const workspace *ws, int i, const real *x)
{
    const mpcgen_box_data *d = ws->d;
    switch (d->kind[i]) {
    case MPCGEN_BOX_ROW_BOX:
        return d->val0[i] * x[d->col0[i]];
    case MPCGEN_BOX_ROW_PAIR:
        return d->val0[i] * x[d->col0[i]] + d->val1[i] * x[d->col1[i]];
    case MPCGEN_BOX_ROW_DENSE:
        return dot(&d->Ad[d->dslot[i] * ws->n], x, ws->n);
    default:
        return ZERO;
    }
}

static real s_entry(const workspace *ws, int i, int j)
{
    const mpcgen_box_data *d = ws->d;
    int ki = d->kind[i], kj = d->kind[j];
    real s, a0, b0;
    int c0, d0;
    if (ki == MPCGEN_BOX_ROW_DENSE || kj == MPCGEN_BOX_ROW_DENSE) {
        const real *P;
        if (ki != MPCGEN_BOX_ROW_DENSE) {
            int tmp = i;
            i = j;
            j = tmp;
            tmp = ki;
            ki = kj;
            kj = tmp;
        }
        P = &d->Pd[d->dslot[i] * ws->n];
        if (kj == MPCGEN_BOX_ROW_BOX) {
            return d->val0[j] * P[d->col0[j]];
        }
        if (kj == MPCGEN_BOX_ROW_PAIR) {
            return d->val0[j] * P[d->col0[j]] + d->val1[j] * P[d->col1[j]];
        }
        return dot(P, &d->Ad[d->dslot[j] * ws->n], ws->n);
    }
    a0 = d->val0[i];
    c0 = d->col0[i];
    b0 = d->val0[j];
    d0 = d->col0[j];
    s = a0 * b0 * hinv(ws, c0, d0);
    if (kj == MPCGEN_BOX_ROW_PAIR) {
        s += a0 * d->val1[j] * hinv(ws, c0, d->col1[j]);
    }
    if (ki == MPCGEN_BOX_ROW_PAIR) {
        const real a1 = d->val1[i];
        const int c1 = d->col1[i];
        s += a1 * b0 * hinv(ws, c1, d0);
        if (kj == MPCGEN_BOX_ROW_PAIR) {
            s += a1 * d->val1[j] * hinv(ws, c1, d->col1[j]);
        }
    }
    return s;
}

/* out += a * column c of H^-1 */
static void add_hinv_col(const workspace *ws, int c, real a, real *out)
{
    int r;
    const int n = ws->n;
    const real *Hip = ws->d->Hip;
    axpy(out, a, &Hip[PK(c, 0)], c);
    {
        int idx = PK(c, c);
        for (r = c; r < n; ++r) {
            out[r] += a * Hip[idx];
            idx += r + 1;
        }
    }
}

static void add_hinv_row(const workspace *ws, int i, real coef, real *out)
{
    const mpcgen_box_data *d = ws->d;
    const int k = d->kind[i];
    if (k == MPCGEN_BOX_ROW_DENSE) {
        axpy(out, coef, &d->Pd[d->dslot[i] * ws->n], ws->n);
        return;
    }
    add_hinv_col(ws, d->col0[i], coef * d->val0[i], out);
    if (k == MPCGEN_BOX_ROW_PAIR) {
        add_hinv_col(ws, d->col1[i], coef * d->val1[i], out);
    }
}

static inline real side_bound(const workspace *ws, int i, int sigma)
{
    return sigma > 0 ? ws->lo_s[i] : ws->hi_s[i];
}

static real xscale(const workspace *ws, const real *x)
{
    int k;
    real xs = ONE;
    for (k = 0; k < ws->n; ++k) {
        if (absr(x[k]) > xs) {
            xs = absr(x[k]);
        }
    }
    return xs;
}

static uint64_t signature(const workspace *ws, const int *st)
{
    int i;
    uint64_t h = UINT64_C(0xcbf29ce484222325);
    for (i = 0; i < ws->m; ++i) {
        if (st[i] > 0) {
            h ^= (uint64_t)(4 * i + st[i]);
            h *= UINT64_C(0x100000001b3);
        }
    }
    return h;
}

/* a signature as two ints (each 32-bit half shifted into the range of a 32-bit int) */
static void sig_store(int *p, uint64_t h)
{
    p[0] = (int)((long long)(h & UINT64_C(0xffffffff)) - 2147483648LL);
    p[1] = (int)((long long)(h >> 32) - 2147483648LL);
}

static int sig_equal(const int *p, uint64_t h)
{
    int tmp[2];
    sig_store(tmp, h);
    return p[0] == tmp[0] && p[1] == tmp[1];
}

/* ---------------------------------------------------------------- the packed Cholesky factor */

static real chol_row(workspace *ws, int k, const real *s)
{
    int t;
    real *Lp = ws->Lp;
    const int base = PK(k, 0);
    for (t = 0; t < k; ++t) {
        const int bt = PK(t, 0);
        Lp[base + t] = (s[t] - dot(&Lp[bt], &Lp[base], t)) / Lp[bt + t];
    }
    return dot(&Lp[base], &Lp[base], k);
}

static void chol_delete(workspace *ws, int k, int q)
{
    int r, a, b, c;
    real *Lp = ws->Lp;
    real *l = ws->rv;
    const int nt = q - 1 - k;
    for (r = k + 1; r < q; ++r) {
        l[r - k - 1] = Lp[PK(r, k)];
    }
    for (r = k + 1; r < q; ++r) {
        const int old = PK(r, 0);
        const int nw = PK(r - 1, 0);
        for (c = 0; c < k; ++c) {
            Lp[nw + c] = Lp[old + c];
        }
        for (c = k; c < r; ++c) {
            Lp[nw + c] = Lp[old + c + 1];
        }
    }
    for (a = 0; a < nt; ++a) {
        const int ra = k + a;
        const int da = PK(ra, ra);
        const real Ljj = Lp[da];
        const real rr = MPCGEN_QP_SQRT(Ljj * Ljj + l[a] * l[a]);
        const real cc = rr / Ljj;
        const real ss = l[a] / Ljj;
        Lp[da] = rr;
        {
            int idx = PK(k + a + 1, ra);
            for (b = a + 1; b < nt; ++b) {
                const real col = (Lp[idx] + ss * l[b]) / cc;
                Lp[idx] = col;
                l[b] = cc * l[b] - ss * col;
                idx += k + b + 1;
            }
        }
    }
}

static void chol_flip(workspace *ws, int k, int q)
{
    int t, r;
    real *Lp = ws->Lp;
    const int base = PK(k, 0);
    for (t = 0; t < k; ++t) {
        Lp[base + t] = -Lp[base + t];
    }
    for (r = k + 1; r < q; ++r) {
        Lp[PK(r, k)] = -Lp[PK(r, k)];
    }
}

static void chol_forward(const workspace *ws, const real *v, real *out, int q)
{
    int t;
    const real *Lp = ws->Lp;
    for (t = 0; t < q; ++t) {
        const int bt = PK(t, 0);
        out[t] = (v[t] - dot(&Lp[bt], out, t)) / Lp[bt + t];
    }
}

static void chol_backward(const workspace *ws, const real *v, real *out, int q)
{
    int t, r;
    const real *Lp = ws->Lp;
    for (t = q - 1; t >= 0; --t) {
        real s = ZERO;
        int idx = PK(t + 1, t);
        for (r = t + 1; r < q; ++r) {
            s += Lp[idx] * out[r];
            idx += r + 1;
        }
        out[t] = (v[t] - s) / Lp[PK(t, t)];
    }
}

/* ---------------------------------------------------------------- the RANGE and FREE factors */

static void rf_clear(workspace *ws)
{
    int j;
    for (j = 0; j < ws->q; ++j) {
        ws->act_pos[ws->act_row[j]] = -1;
    }
    ws->q = 0;
    ws->ftype = F_RANGE;
}

static int rf_append(workspace *ws, int row, int sigma)
{
    int t;
    real ll, piv;
    const int q = ws->q;
    const real sd = ws->d->sdiag[row];
    if (q >= ws->q_max || q >= ws->n) {
        return 0;
    }
    for (t = 0; t < q; ++t) {
        ws->w[t] = (real)(ws->act_sigma[t] * sigma) * s_entry(ws, ws->act_row[t], row);
    }
    ll = chol_row(ws, q, ws->w);
    piv = sd - ll;
    if (!(piv > ws->d->pivot_tol * sd)) {
        return 0;
    }
    ws->Lp[PK(q, q)] = MPCGEN_QP_SQRT(piv);
    ws->act_row[q] = row;
    ws->act_sigma[q] = sigma;
    ws->act_eq[q] = ws->eq[row];
    ws->u[q] = ZERO;
    ws->act_pos[row] = q;
    ws->q = q + 1;
    return 1;
}

static void rf_remove(workspace *ws, int k)
{
    int j;
    const int q = ws->q;
    chol_delete(ws, k, q);
    ws->act_pos[ws->act_row[k]] = -1;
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

static void ff_append(workspace *ws, int c)
{
    int a;
    real ll, piv;
    const int nf = ws->nf;
    for (a = 0; a < nf; ++a) {
        ws->w[a] = hmat(ws, ws->fcol[a], c);
    }
    ll = chol_row(ws, nf, ws->w);
    piv = hmat(ws, c, c) - ll;   /* H is positive definite: piv > 0 (a NaN answer, NUMERIC, otherwise) */
    ws->Lp[PK(nf, nf)] = MPCGEN_QP_SQRT(piv);
    ws->fcol[nf] = c;
    ws->cpos[c] = nf;
    ws->nf = nf + 1;
}

static void ff_remove(workspace *ws, int k)
{
    int a;
    const int nf = ws->nf;
    chol_delete(ws, k, nf);
    ws->cpos[ws->fcol[k]] = -1;
    for (a = k; a < nf - 1; ++a) {
        ws->fcol[a] = ws->fcol[a + 1];
        ws->cpos[ws->fcol[a]] = a;
    }
    ws->fcol[nf - 1] = -1;
    ws->nf = nf - 1;
}

/* ---------------------------------------------------------------- stage 1: PDAS */

/* dedup_columns over the gathered rows glist[0..ng) (the tightest box row per column stays) */
static void dedup_columns(workspace *ws, const int *glist, int ng)
{
    int j, c;
    const mpcgen_box_data *d = ws->d;
    int *colrow = ws->colrow;
    for (c = 0; c < ws->n; ++c) {
        colrow[c] = -1;
    }
    for (j = 0; j < ng; ++j) {
        const int i = glist[j];
        int k, sk, si;
        if (d->kind[i] != MPCGEN_BOX_ROW_BOX) {
            continue;
        }
        c = d->col0[i];
        k = colrow[c];
        if (k < 0) {
            colrow[c] = i;
            continue;
        }
        sk = ws->st[k];
        si = ws->st[i];
        if (sk != AT_EQUAL && si != AT_EQUAL) {
            const real dk = d->val0[k] * (sk == AT_LOWER ? ONE : -ONE);
            const real di = d->val0[i] * (si == AT_LOWER ? ONE : -ONE);
            const real vk = d->val0[k] * (sk == AT_LOWER ? ws->lo_s[k] : ws->hi_s[k]);
            const real vi = d->val0[i] * (si == AT_LOWER ? ws->lo_s[i] : ws->hi_s[i]);
            /* dk, di are +-1 (val0 of a box row is its sign): equal when their signs are */
            if ((dk > ZERO) == (di > ZERO) && ((dk > ZERO && vi > vk) || (dk < ZERO && vi < vk))) {
                ws->st2[k] = -1;
                colrow[c] = i;
                continue;
            }
        }
        ws->st2[i] = -1;
    }
}

/* the working rows in solve order into wrow / wb; returns nw, *all_box.  ign serves as the list of
 * the gathered rows (it is reset before the dual method reads it). */
static int gather(workspace *ws, int *all_box)
{
    int i, j, cls, nw = 0, ng;
    int start[4] = {0, 0, 0, 0};
    const mpcgen_box_data *d = ws->d;
    const int m = ws->m;
    int *glist = ws->ign;
    const int *st = ws->st;
    /* one pass counts the classes (equality, box, pair, dense), one fills them in */
    for (i = 0; i < m; ++i) {
        if (st[i] == AT_EQUAL) {
            ++start[0];
        } else if (st[i] == AT_LOWER || st[i] == AT_UPPER) {
            const int k = d->kind[i];
            if (k >= MPCGEN_BOX_ROW_BOX && k <= MPCGEN_BOX_ROW_DENSE) {
                ++start[k];
            }
        }
    }
    ng = start[0] + start[1] + start[2] + start[3];
    {
        int off = 0;
        for (cls = 0; cls < 4; ++cls) {
            const int cnt = start[cls];
            start[cls] = off;
            off += cnt;
        }
    }
    for (i = 0; i < m; ++i) {
        cls = -1;
        if (st[i] == AT_EQUAL) {
            cls = 0;
        } else if (st[i] == AT_LOWER || st[i] == AT_UPPER) {
            const int k = d->kind[i];
            if (k >= MPCGEN_BOX_ROW_BOX && k <= MPCGEN_BOX_ROW_DENSE) {
                cls = k;
            }
        }
        if (cls >= 0) {
            glist[start[cls]++] = i;
            ws->st2[i] = st[i];
        }
    }
    dedup_columns(ws, glist, ng);
    *all_box = 1;
    for (j = 0; j < ng; ++j) {
        i = glist[j];
        if (ws->st2[i] == -1) {
            continue;
        }
        if (nw >= ws->q_max) {
            if (nw == ws->q_max) {
                ws->overflow += 1;
                ++nw;   /* counted once */
            }
            ws->st2[i] = -1;
            continue;
        }
        ws->wrow[nw] = i;
        ws->wb[nw] = st[i] == AT_UPPER ? ws->hi_s[i] : ws->lo_s[i];
        if (d->kind[i] != MPCGEN_BOX_ROW_BOX) {
            *all_box = 0;
        }
        ++nw;
    }
    return nw > ws->q_max ? ws->q_max : nw;
}

static int fix_columns(workspace *ws, int nw)
{
    int j, c, k = 0;
    const mpcgen_box_data *d = ws->d;
    for (c = 0; c < ws->n; ++c) {
        ws->colrow[c] = -1;
        ws->dx[c] = ZERO;
    }
    for (j = 0; j < nw; ++j) {
        const int i = ws->wrow[j];
        c = d->col0[i];
        if (ws->colrow[c] >= 0) {
            ws->st2[i] = -1;
            continue;
        }
        ws->colrow[c] = i;
        ws->dx[c] = d->val0[i] * ws->wb[j] - ws->xu[c];
        ws->wrow[k] = i;
        ws->wb[k] = ws->wb[j];
        ++k;
    }
    return k;
}

static int desired_sigma(const workspace *ws, int i)
{
    const int s = ws->st[i];
    if (s == AT_UPPER) {
        return -1;
    }
    if (s == AT_EQUAL && ws->act_pos[i] >= 0) {
        return ws->act_sigma[ws->act_pos[i]];
    }
    return 1;
}

/* returns the factor type, *refactor */
static int plan(const workspace *ws, int nw, int all_box, int *refactor)
{
    int j, a, c, nf, nfix = 0;
    long ncol = 0, refac = 0, upd = -1, c_range, frefac = 0, fupd = -1, c_free, t, keep;
    const long n = ws->n;
    const mpcgen_box_data *d = ws->d;
    int r_refac;
    for (j = 0; j < nw; ++j) {
        ncol += d->kind[ws->wrow[j]] == MPCGEN_BOX_ROW_PAIR ? 2 : 1;
    }
    for (t = 0; t < nw; ++t) {
        refac += t * (t + 1) / 2 + t;
    }
    if (ws->ftype == F_RANGE) {
        upd = 0;
        keep = ws->q;
        for (j = ws->q - 1; j >= 0; --j) {
            const int r = ws->act_row[j];
            if (ws->st[r] == FREE || ws->st2[r] == -1) {
                upd += (keep - 1 - j) * (keep - 1 - j);
                keep -= 1;
            }
        }
        t = keep;
        for (j = 0; j < nw; ++j) {
            if (ws->act_pos[ws->wrow[j]] < 0) {
                upd += t * (t + 1) / 2 + t;
                t += 1;
            }
        }
    }
    c_range = ((0 <= upd && upd <= refac) ? upd : refac) + (long)nw * nw + n * ncol + nw;
    r_refac = !(0 <= upd && upd <= refac);
    *refactor = r_refac;
    if (!all_box) {
        return F_RANGE;
    }
    for (c = 0; c < ws->n; ++c) {
        if (ws->colrow[c] >= 0) {
            ++nfix;
        }
    }
    nf = ws->n - nfix;
    if (nf > ws->q_max) {
        return F_RANGE;
    }
    for (t = 0; t < nf; ++t) {
        frefac += t * (t + 1) / 2 + t;
    }
    if (ws->ftype == F_FREE) {
        fupd = 0;
        keep = ws->nf;
        for (a = ws->nf - 1; a >= 0; --a) {
            if (ws->colrow[ws->fcol[a]] >= 0) {
                fupd += (keep - 1 - a) * (keep - 1 - a);
                keep -= 1;
            }
        }
        t = keep;
        for (c = 0; c < ws->n; ++c) {
            if (ws->colrow[c] < 0 && ws->cpos[c] < 0) {
                fupd += t * (t + 1) / 2 + t;
                t += 1;
            }
        }
    }
    c_free = ((0 <= fupd && fupd <= frefac) ? fupd : frefac) + (long)nf * nfix + (long)nf * nf
             + (long)nfix * (n + 1) + n;
    if (c_free < c_range) {
        *refactor = !(0 <= fupd && fupd <= frefac);
        return F_FREE;
    }
    return F_RANGE;
}

static void sync_range(workspace *ws, int nw, int refactor)
{
    int j, i;
    if (refactor || ws->ftype != F_RANGE) {
        if (ws->ftype == F_FREE) {
            ws->nf = 0;
            for (i = 0; i < ws->n; ++i) {
                ws->cpos[i] = -1;
            }
        }
        if (ws->ftype != F_RANGE) {
            ws->q = 0;
            for (i = 0; i < ws->m; ++i) {
                ws->act_pos[i] = -1;
            }
        }
        rf_clear(ws);
    } else {
        for (j = ws->q - 1; j >= 0; --j) {
            const int r = ws->act_row[j];
            if (ws->st[r] == FREE || ws->st2[r] == -1) {
                rf_remove(ws, j);
            }
        }
        for (j = 0; j < ws->q; ++j) {
            const int r = ws->act_row[j];
            const int want = desired_sigma(ws, r);
            if (want != ws->act_sigma[j]) {
                chol_flip(ws, j, ws->q);
                ws->act_sigma[j] = want;
            }
            ws->act_eq[j] = ws->eq[r];
        }
    }
    for (j = 0; j < nw; ++j) {
        i = ws->wrow[j];
        if (ws->act_pos[i] >= 0 || ws->st2[i] == -1) {
            continue;
        }
        if (!rf_append(ws, i, desired_sigma(ws, i))) {
            ws->st2[i] = -1;
        }
    }
}

static int needs_refinement(const workspace *ws, real kappa, int with_hinv)
{
    int k;
    real dxn = ZERO;
    const real xs = xscale(ws, ws->x);
    for (k = 0; k < ws->n; ++k) {
        const real v = absr(ws->x[k] - ws->xu[k]);
        if (v > dxn) {
            dxn = v;
        }
    }
    return EPS * ((with_hinv ? ws->d->cond_H : ZERO) + kappa) * dxn > REFINE_TOL * xs;
}

static real cond_estimate(const workspace *ws, int q)
{
    int t;
    real dmax, dmin, r;
    if (q == 0) {
        return ONE;
    }
    dmax = dmin = ws->Lp[0];
    for (t = 1; t < q; ++t) {
        const real v = ws->Lp[PK(t, t)];
        if (v > dmax) {
            dmax = v;
        }
        if (v < dmin) {
            dmin = v;
        }
    }
    r = dmax / dmin;
    return r * r;
}

/* add c * (normalised row i) into the compensated accumulators (s, e) of the columns */
static void row_into(const workspace *ws, int i, real c, real *s, real *e)
{
    const mpcgen_box_data *d = ws->d;
    const int k = d->kind[i];
    if (k == MPCGEN_BOX_ROW_BOX || k == MPCGEN_BOX_ROW_PAIR) {
        two_add(&s[d->col0[i]], &e[d->col0[i]], c, d->val0[i]);
        if (k == MPCGEN_BOX_ROW_PAIR) {
            two_add(&s[d->col1[i]], &e[d->col1[i]], c, d->val1[i]);
        }
    } else if (k == MPCGEN_BOX_ROW_DENSE) {
        int r;
        const real *a = &d->Ad[d->dslot[i] * ws->n];
        for (r = 0; r < ws->n; ++r) {
            two_add(&s[r], &e[r], c, a[r]);
        }
    }
}

/* b - As_i' x in twice the precision */
static real row_residual(const workspace *ws, int i, real b, const real *x)
{
    const mpcgen_box_data *d = ws->d;
    const int k = d->kind[i];
    real s = b, e = ZERO;
    if (k == MPCGEN_BOX_ROW_BOX || k == MPCGEN_BOX_ROW_PAIR) {
        two_add(&s, &e, -d->val0[i], x[d->col0[i]]);
        if (k == MPCGEN_BOX_ROW_PAIR) {
            two_add(&s, &e, -d->val1[i], x[d->col1[i]]);
        }
    } else if (k == MPCGEN_BOX_ROW_DENSE) {
        int r;
        const real *a = &d->Ad[d->dslot[i] * ws->n];
        for (r = 0; r < ws->n; ++r) {
            two_add(&s, &e, -a[r], x[r]);
        }
    }
    return s + e;
}

static void refine_range(workspace *ws)
{
    int i, j, k;
    const int n = ws->n, q = ws->q;
    real *s = ws->dx, *e = ws->t, *w = ws->zd, *dh = ws->zd, *dl = ws->w;
    const real *Hp = ws->d->Hp;
    /* g = N' u - H (x - x_u), compensated, into t: x - x_u = dh + dl exactly (TwoSum), H dh by Dot2,
       H dl (a rounding error's size) in plain arithmetic into the correction */
    for (k = 0; k < n; ++k) {
        const real a = ws->x[k], b = -ws->xu[k];
        const real sum = a + b;
        const real bb = sum - a;
        dh[k] = sum;
        dl[k] = (a - (sum - bb)) + (b - bb);
    }
    for (i = 0; i < n; ++i) {
        real si = ZERO, ei = ZERO, cl = ZERO;
        const real *row = &Hp[PK(i, 0)];
        int idx = PK(i, i);
        for (k = 0; k < i; ++k) {
            two_add(&si, &ei, -row[k], dh[k]);
            cl -= row[k] * dl[k];
        }
        for (k = i; k < n; ++k) {
            const real h = Hp[idx];
            two_add(&si, &ei, -h, dh[k]);
            cl -= h * dl[k];
            idx += k + 1;
        }
        s[i] = si;
        e[i] = ei + cl;
    }
    for (j = 0; j < q; ++j) {
        row_into(ws, ws->act_row[j], ws->u[j] * (real)ws->act_sigma[j], s, e);
    }
    for (i = 0; i < n; ++i) {
        e[i] = s[i] + e[i];
    }
    /* w = H^-1 g (packed) */
    for (i = 0; i < n; ++i) {
        real acc = ZERO;
        const real *Hip = ws->d->Hip;
        const real *row = &Hip[PK(i, 0)];
        int idx = PK(i, i);
        for (k = 0; k < i; ++k) {
            acc += row[k] * e[k];
        }
        for (k = i; k < n; ++k) {
            acc += Hip[idx] * e[k];
            idx += k + 1;
        }
        w[i] = acc;
    }
    for (j = 0; j < q; ++j) {
        const int r = ws->act_row[j], sg = ws->act_sigma[j];
        const real ej = (real)sg * row_residual(ws, r, side_bound(ws, r, sg), ws->x);
        ws->sv[j] = ej - (real)sg * row_value(ws, r, w);
    }
    chol_forward(ws, ws->sv, ws->rv, q);
    chol_backward(ws, ws->rv, ws->sv, q);
    for (i = 0; i < n; ++i) {
        ws->x[i] += w[i];
    }
    for (j = 0; j < q; ++j) {
        ws->u[j] += ws->sv[j];
        add_hinv_row(ws, ws->act_row[j], ws->sv[j] * (real)ws->act_sigma[j], ws->x);
    }
    ws->refined += 1;
}

static int range_solve(workspace *ws)
{
    int j, i;
    const int q = ws->q;
    ws->ymiss = 0;
    for (j = 0; j < q; ++j) {
        const int row = ws->act_row[j], sg = ws->act_sigma[j];
        ws->sv[j] = (real)sg * (side_bound(ws, row, sg) - row_value(ws, row, ws->xu));
    }
    chol_forward(ws, ws->sv, ws->rv, q);
    chol_backward(ws, ws->rv, ws->u, q);
    for (i = 0; i < ws->n; ++i) {
        ws->x[i] = ws->xu[i];
    }
    for (j = 0; j < q; ++j) {
        add_hinv_row(ws, ws->act_row[j], ws->u[j] * (real)ws->act_sigma[j], ws->x);
    }
    for (j = 0; j < q; ++j) {
        ws->wrow[j] = ws->act_row[j];
        ws->wsig[j] = ws->act_sigma[j];
        ws->wy[j] = (real)(-ws->act_sigma[j]) * ws->u[j];
    }
    return q;
}

static void sync_free(workspace *ws, int refactor)
{
    int a, c;
    if (refactor || ws->ftype != F_FREE) {
        if (ws->ftype == F_RANGE) {
            rf_clear(ws);
        }
        ws->nf = 0;
        for (c = 0; c < ws->n; ++c) {
            ws->cpos[c] = -1;
        }
        ws->ftype = F_FREE;
    } else {
        for (a = ws->nf - 1; a >= 0; --a) {
            if (ws->colrow[ws->fcol[a]] >= 0) {
                ff_remove(ws, a);
            }
        }
    }
    for (c = 0; c < ws->n; ++c) {
        if (ws->colrow[c] < 0 && ws->cpos[c] < 0) {
            ff_append(ws, c);
        }
    }
}

static int free_solve(workspace *ws, int nk)
{
    int a, j, i;
    const mpcgen_box_data *d = ws->d;
    const int nf = ws->nf;
    real *g = ws->t;
    for (a = 0; a < nf; ++a) {
        real s = ZERO;
        const int fa = ws->fcol[a];
        for (j = 0; j < nk; ++j) {
            const int c = d->col0[ws->wrow[j]];
            s += hmat(ws, fa, c) * ws->dx[c];
        }
        g[a] = -s;
    }
    chol_forward(ws, g, ws->w, nf);
    chol_backward(ws, ws->w, g, nf);
    for (a = 0; a < nf; ++a) {
        ws->dx[ws->fcol[a]] = g[a];
    }
    for (i = 0; i < ws->n; ++i) {
        ws->x[i] = ws->xu[i] + ws->dx[i];
    }
    for (j = 0; j < nk; ++j) {
        ws->wsig[j] = ws->st[ws->wrow[j]] == AT_UPPER ? -1 : 1;
    }
    ws->ymiss = 1;
    return nk;
}

static void refine_free(workspace *ws)
{
    int a, k, i;
    const int n = ws->n, nf = ws->nf;
    real *g = ws->t;
    for (a = 0; a < nf; ++a) {
        real s = ZERO, e = ZERO;
        const int fa = ws->fcol[a];
        const real *Hp = ws->d->Hp;
        const real *row = &Hp[PK(fa, 0)];
        int idx = PK(fa, fa);
        for (k = 0; k < fa; ++k) {
            two_add(&s, &e, row[k], ws->dx[k]);
        }
        for (k = fa; k < n; ++k) {
            two_add(&s, &e, Hp[idx], ws->dx[k]);
            idx += k + 1;
        }
        g[a] = -(s + e);
    }
    chol_forward(ws, g, ws->w, nf);
    chol_backward(ws, ws->w, g, nf);
    for (a = 0; a < nf; ++a) {
        ws->dx[ws->fcol[a]] += g[a];
    }
    for (i = 0; i < n; ++i) {
        ws->x[i] = ws->xu[i] + ws->dx[i];
    }
    ws->ymiss = 1;
    ws->refined += 1;
}

static int refine_last(workspace *ws)
{
    int j;
    if (ws->ftype == F_RANGE) {
        if (!needs_refinement(ws, cond_estimate(ws, ws->q), 1)) {
            return 0;
        }
        refine_range(ws);
        for (j = 0; j < ws->q; ++j) {
            ws->wy[j] = (real)(-ws->act_sigma[j]) * ws->u[j];
        }
        return 1;
    }
    if (!needs_refinement(ws, cond_estimate(ws, ws->nf), 0)) {
        return 0;
    }
    refine_free(ws);
    return 1;
}

static void free_multipliers(workspace *ws, int nk)
{
    int j, k;
    const mpcgen_box_data *d = ws->d;
    for (j = 0; j < nk; ++j) {
        const int i = ws->wrow[j];
        const int c = d->col0[i];
        real s = ZERO;
        const real *Hp = d->Hp;
        int idx = PK(c, 0);
        for (k = 0; k <= c; ++k) {
            s += Hp[idx + k] * ws->dx[k];
        }
        idx = PK(c + 1, c);
        for (k = c + 1; k < ws->n; ++k) {
            s += Hp[idx] * ws->dx[k];
            idx += k + 1;
        }
        ws->wy[j] = -d->val0[i] * s;
    }
    ws->ymiss = 0;
}

/* whether row i is one of the kept rows wrow[0..nk) of the last solve (a RANGE solve keeps the rows
 * of the factor, a FREE solve the row fixing each fixed column) */
static int is_kept(const workspace *ws, int i, int nk)
{
    if (nk == 0) {
        return 0;
    }
    if (ws->ftype == F_RANGE) {
        return ws->act_pos[i] >= 0;
    }
    return ws->d->kind[i] == MPCGEN_BOX_ROW_BOX && ws->colrow[ws->d->col0[i]] == i;
}

static int pdas_update(workspace *ws, int nk)
{
    int i, j, changed = 0;
    const mpcgen_box_data *d = ws->d;
    const real xs = xscale(ws, ws->x);
    int *st = ws->st, *st2 = ws->st2;
    for (i = 0; i < ws->m; ++i) {
        int nw_state, old;
        real v, lo, hi;
        if (is_kept(ws, i, nk)) {
            continue;
        }
        if (!d->enter[i]) {
            st2[i] = FREE;
            continue;
        }
        old = st2[i] == -1 ? FREE : st[i];
        v = row_value(ws, i, ws->x);
        lo = ws->lo_s[i];
        hi = ws->hi_s[i];
        nw_state = FREE;
        if (lo > -(real)INFINITY && lo - v > TOL * maxr(xs, absr(lo))) {
            nw_state = ws->eq[i] ? AT_EQUAL : AT_LOWER;
        } else if (hi < (real)INFINITY && v - hi > TOL * maxr(xs, absr(hi))) {
            nw_state = ws->eq[i] ? AT_EQUAL : AT_UPPER;
        }
        st2[i] = nw_state;
        if (nw_state != old) {
            changed = 1;
        }
    }
    if (ws->ymiss) {
        free_multipliers(ws, nk);
    }
    for (j = 0; j < nk; ++j) {
        const int r = ws->wrow[j];
        const int sk = st[r];
        const real y = ws->wy[j];
        const int wrong = (sk == AT_LOWER && y > ZERO) || (sk == AT_UPPER && y < ZERO);
        st2[r] = wrong ? FREE : sk;
        if (wrong) {
            changed = 1;
        }
    }
    return changed;
}

static void start_states(workspace *ws, int hot)
{
    int i;
    const mpcgen_box_data *d = ws->d;
    for (i = 0; i < ws->m; ++i) {
        int s = hot ? ws->st[i] : FREE;
        if (d->kind[i] == MPCGEN_BOX_ROW_ZERO) {
            s = FREE;
        } else if (ws->eq[i]) {
            s = AT_EQUAL;
        } else if (s == AT_EQUAL) {
            s = FREE;
        } else if (s == AT_LOWER && ws->lo_s[i] <= -(real)INFINITY) {
            s = FREE;
        } else if (s == AT_UPPER && ws->hi_s[i] >= (real)INFINITY) {
            s = FREE;
        }
        ws->st[i] = s;
    }
    if (!hot) {
        ws->ftype = F_NONE;
        ws->q = 0;
        ws->nf = 0;
        for (i = 0; i < ws->m; ++i) {
            ws->act_pos[i] = -1;
        }
        for (i = 0; i < ws->n; ++i) {
            ws->cpos[i] = -1;
        }
    }
}

static void swap_states(workspace *ws)
{
    int *tmp = ws->st;
    ws->st = ws->st2;
    ws->st2 = tmp;
    ws->swap = !ws->swap;
}

/* returns converged; *solves, *nk */
static int pdas(workspace *ws, int kmax, int *solves_out, int *nk_out)
{
    int solves = 0, nsig = 0, nk = 0, guard, i;
    const int sig_cap = ws->d->pdas_max + 1;
    for (guard = 0; guard <= sig_cap; ++guard) {
        int nw, all_box, changed;
        uint64_t h;
        int any = 0;
        for (i = 0; i < ws->m; ++i) {
            if (ws->st[i] > 0) {
                any = 1;
                break;
            }
        }
        if ((solves >= kmax && any) || nsig >= sig_cap) {
            if (solves == 0) {
                for (i = 0; i < ws->n; ++i) {
                    ws->x[i] = ws->xu[i];
                }
                ws->ymiss = 0;
            }
            ws->pdas_end = MPCGEN_BOX_END_CAP;
            break;
        }
        nw = gather(ws, &all_box);
        sig_store(&ws->sig[MPCGEN_BOX_SIG_INTS * nsig], signature(ws, ws->st));
        ++nsig;
        if (nw == 0) {
            for (i = 0; i < ws->n; ++i) {
                ws->x[i] = ws->xu[i];
            }
            nk = 0;
            ws->ymiss = 0;
        } else {
            int refactor;
            const int nkb = all_box ? fix_columns(ws, nw) : nw;
            const int ftype = plan(ws, nkb, all_box, &refactor);
            if (ftype == F_FREE) {
                sync_free(ws, refactor);
                nk = free_solve(ws, nkb);
            } else {
                sync_range(ws, nkb, refactor);
                nk = range_solve(ws);
            }
            ++solves;
        }
        changed = pdas_update(ws, nk);
        if (!changed && nw > 0 && refine_last(ws)) {
            changed = pdas_update(ws, nk);
        }
        if (!changed) {
            swap_states(ws);
            ws->pdas_end = MPCGEN_BOX_END_SOLVED;
            *solves_out = solves;
            *nk_out = nk;
            return 1;
        }
        h = signature(ws, ws->st2);
        for (i = 0; i < nsig; ++i) {
            if (sig_equal(&ws->sig[MPCGEN_BOX_SIG_INTS * i], h)) {
                break;
            }
        }
        if (i < nsig) {
            ws->pdas_end = MPCGEN_BOX_END_CYCLE;
            break;
        }
        swap_states(ws);
    }
    if (ws->pdas_end == MPCGEN_BOX_END_NONE) {
        ws->pdas_end = MPCGEN_BOX_END_CAP;
    }
    *solves_out = solves;
    *nk_out = nk;
    return 0;
}

/* ---------------------------------------------------------------- the dual method */

/* gi_reset without x = x_u */
static void gi_reset_set(workspace *ws)
{
    int i;
    if (ws->ftype == F_FREE) {
        ws->nf = 0;
        for (i = 0; i < ws->n; ++i) {
            ws->cpos[i] = -1;
        }
    }
    if (ws->ftype != F_RANGE) {
        ws->q = 0;
        for (i = 0; i < ws->m; ++i) {
            ws->act_pos[i] = -1;
        }
    }
    rf_clear(ws);
    for (i = 0; i < ws->m; ++i) {
        ws->ign[i] = -1;
    }
}

static void gi_reset(workspace *ws)
{
    int i;
    gi_reset_set(ws);
    for (i = 0; i < ws->n; ++i) {
        ws->x[i] = ws->xu[i];
    }
}

static void gi_from_last(workspace *ws, int nk)
{
    int i, j;
    for (i = 0; i < ws->m; ++i) {
        ws->ign[i] = -1;
    }
    if (ws->ftype == F_RANGE && ws->q == nk) {
        return;
    }
    if (ws->ymiss) {
        free_multipliers(ws, nk);
    }
    gi_reset_set(ws);
    for (j = 0; j < nk; ++j) {
        const int r = ws->wrow[j], sg = ws->wsig[j];
        if (rf_append(ws, r, sg)) {
            ws->u[ws->q - 1] = (real)(-sg) * ws->wy[j];
        }
    }
}

static void gi_eqp(workspace *ws)
{
    int j;
    const int q = ws->q;
    for (j = 0; j < q; ++j) {
        const int row = ws->act_row[j], sg = ws->act_sigma[j];
        ws->sv[j] = (real)sg * (side_bound(ws, row, sg) - row_value(ws, row, ws->xu));
    }
    chol_forward(ws, ws->sv, ws->rv, q);
    chol_backward(ws, ws->rv, ws->u, q);
}

static void gi_primal(workspace *ws)
{
    int i, j;
    for (i = 0; i < ws->n; ++i) {
        ws->x[i] = ws->xu[i];
    }
    for (j = 0; j < ws->q; ++j) {
        if (!is_zero(ws->u[j])) {
            add_hinv_row(ws, ws->act_row[j], ws->u[j] * (real)ws->act_sigma[j], ws->x);
        }
    }
}

static void gi_clip(workspace *ws)
{
    int j;
    for (j = 0; j < ws->q; ++j) {
        if (!ws->act_eq[j] && ws->u[j] < ZERO) {
            ws->u[j] = ZERO;
        }
    }
}

static int gi_most_negative(const workspace *ws, real threshold)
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

/* returns the iterations, *moved */
static int gi_hot(workspace *ws, int budget, int *moved)
{
    int it = 0, guard;
    const int q0 = ws->q;
    for (guard = 0; guard <= q0 && ws->q > 0; ++guard) {
        const int k = gi_most_negative(ws, ZERO);
        if (k < 0) {
            break;
        }
        if (it >= budget) {
            gi_reset(ws);
            *moved = 1;
            return it;
        }
        rf_remove(ws, k);
        ++it;
        gi_eqp(ws);
    }
    if (it) {
        gi_primal(ws);
    }
    *moved = it > 0;
    return it;
}

static int gi_most_violated(const workspace *ws, int it, int late_only, int *sigma)
{
    int i, p = -1, sg = 0;
    const mpcgen_box_data *d = ws->d;
    const real xs = xscale(ws, ws->x);
    real best = ZERO;
    for (i = 0; i < ws->m; ++i) {
        real v, lo, hi, vl, vh;
        if (ws->act_pos[i] >= 0 || d->kind[i] == MPCGEN_BOX_ROW_ZERO || ws->ign[i] == it) {
            continue;
        }
        if (late_only && d->enter[i]) {
            continue;
        }
        v = row_value(ws, i, ws->x);
        lo = ws->lo_s[i];
        hi = ws->hi_s[i];
        if (lo > -(real)INFINITY) {
            vl = lo - v;
            if (vl > TOL * maxr(xs, absr(lo)) && vl > best * (ONE + TIE)) {
                best = vl;
                p = i;
                sg = 1;
            }
        }
        if (hi < (real)INFINITY) {
            vh = v - hi;
            if (vh > TOL * maxr(xs, absr(hi)) && vh > best * (ONE + TIE)) {
                best = vh;
                p = i;
                sg = -1;
            }
        }
    }
    *sigma = sg;
    return p;
}

static int gi_blocking(const workspace *ws, real *t1)
{
    int j, k = -1;
    const int q = ws->q;
    real rmax = ONE, thresh;
    for (j = 0; j < q; ++j) {
        if (absr(ws->rv[j]) > rmax) {
            rmax = absr(ws->rv[j]);
        }
    }
    thresh = R_TOL * rmax;
    *t1 = (real)INFINITY;
    for (j = 0; j < q; ++j) {
        real ratio;
        if (ws->act_eq[j] || !(ws->rv[j] > thresh)) {
            continue;
        }
        ratio = ws->u[j] / ws->rv[j];
        if (k < 0 || ratio < *t1 - TIE * absr(*t1)
            || (ratio <= *t1 + TIE * absr(*t1) && ws->act_row[j] < ws->act_row[k])) {
            *t1 = ratio;
            k = j;
        }
    }
    return k;
}

static real gi_direction(workspace *ws, int p, int sigma)
{
    int t;
    const int q = ws->q;
    for (t = 0; t < q; ++t) {
        ws->w[t] = (real)(ws->act_sigma[t] * sigma) * s_entry(ws, ws->act_row[t], p);
    }
    chol_forward(ws, ws->w, ws->sv, q);
    chol_backward(ws, ws->sv, ws->rv, q);
    return ws->d->sdiag[p] - dot(ws->sv, ws->sv, q);
}

static void gi_primal_direction(workspace *ws, int p, int sigma)
{
    int i, j;
    for (i = 0; i < ws->n; ++i) {
        ws->zd[i] = ZERO;
    }
    add_hinv_row(ws, p, (real)sigma, ws->zd);
    for (j = 0; j < ws->q; ++j) {
        if (!is_zero(ws->rv[j])) {
            add_hinv_row(ws, ws->act_row[j], -ws->rv[j] * (real)ws->act_sigma[j], ws->zd);
        }
    }
}

static void gi_append(workspace *ws, int row, int sigma, real piv, real uval)
{
    int t;
    const int q = ws->q;
    const int base = PK(q, 0);
    for (t = 0; t < q; ++t) {
        ws->Lp[base + t] = ws->sv[t];
    }
    ws->Lp[base + q] = MPCGEN_QP_SQRT(piv);
    ws->act_row[q] = row;
    ws->act_sigma[q] = sigma;
    ws->act_eq[q] = ws->eq[row];
    ws->u[q] = uval;
    ws->act_pos[row] = q;
    ws->q = q + 1;
}

/* the dual iteration from the current S-pair; returns the status, *it_io the iterations */
static int gi_run(workspace *ws, int *it_io, int max_iter, int restarted, int dirty)
{
    int it = *it_io, pass, j;
    const int n = ws->n;
    const long pass_cap = ((long)max_iter + 3) * ((long)ws->m + 2);
    int status = MPCGEN_QP_MAX_ITER_REACHED;
    for (pass = 0; pass < pass_cap; ++pass) {
        int sigma, inner;
        real up = ZERO;
        const int p = gi_most_violated(ws, it, 0, &sigma);
        if (p < 0) {
            if (dirty) {
                int dual_ok;
                real scale = ONE;
                gi_eqp(ws);
                for (j = 0; j < ws->q; ++j) {
                    scale = maxr(scale, absr(ws->u[j]));
                }
                dual_ok = gi_most_negative(ws, -DUAL_TOL * scale) < 0;
                gi_primal(ws);
                if (needs_refinement(ws, cond_estimate(ws, ws->q), 1)) {
                    refine_range(ws);
                }
                gi_clip(ws);
                dirty = 0;
                if (!dual_ok && !restarted) {
                    restarted = 1;
                    ws->restart = 1;
                    gi_reset(ws);
                }
                continue;
            }
            status = MPCGEN_QP_SOLVED;
            break;
        }
        for (inner = 0; inner <= max_iter + n + 1; ++inner) {
            const int q = ws->q;
            const real ztn = gi_direction(ws, p, sigma);
            const int dependent = q >= n || !(ztn > ws->d->pivot_tol * ws->d->sdiag[p]);
            real t1, t;
            int full;
            const int k = gi_blocking(ws, &t1);
            if (dependent) {
                const real bp = (real)sigma * side_bound(ws, p, sigma);
                real gap = bp;
                real gscale = maxr(ONE, absr(bp));
                for (j = 0; j < q; ++j) {
                    const int sj = ws->act_sigma[j];
                    const real rj_bj = ws->rv[j] * (real)sj * side_bound(ws, ws->act_row[j], sj);
                    gap -= rj_bj;
                    gscale += absr(rj_bj);
                }
                if (gap <= TOL * gscale) {
                    if (!is_zero(up)) {
                        for (j = 0; j < q; ++j) {
                            ws->u[j] += up * ws->rv[j];
                        }
                        gi_clip(ws);
                    }
                    ws->ign[p] = it;
                    break;
                }
                if (k < 0) {
                    *it_io = it;
                    return MPCGEN_QP_INFEASIBLE;
                }
            }
            if (it >= max_iter) {
                *it_io = it;
                return MPCGEN_QP_MAX_ITER_REACHED;
            }
            if (dependent) {
                t = t1;
                full = 0;
            } else {
                real slack, t2;
                if (q >= ws->q_max) {
                    *it_io = it;
                    return MPCGEN_QP_MAX_ITER_REACHED;
                }
                gi_primal_direction(ws, p, sigma);
                slack = (real)sigma * (side_bound(ws, p, sigma) - row_value(ws, p, ws->x));
                t2 = maxr(slack, ZERO) / ztn;
                full = k < 0 || t2 <= t1 + TIE * absr(t1);
                t = full ? t2 : t1;
                for (j = 0; j < n; ++j) {
                    ws->x[j] += t * ws->zd[j];
                }
            }
            for (j = 0; j < q; ++j) {
                ws->u[j] -= t * ws->rv[j];
            }
            gi_clip(ws);
            up += t;
            ++it;
            dirty = 1;
            if (full) {
                gi_append(ws, p, sigma, ztn, up);
                break;
            }
            ws->u[k] = ZERO;
            rf_remove(ws, k);
        }
    }
    *it_io = it;
    return status;
}

/* ---------------------------------------------------------------- the solve */

static int unacceptable(const workspace *ws, const real *lo, const real *hi)
{
    int i;
    for (i = 0; i < ws->n; ++i) {
        if (!is_finite(ws->x[i])) {
            return 1;
        }
    }
    for (i = 0; i < ws->m; ++i) {
        const real ax = row_value(ws, i, ws->x) * ws->d->row_norm[i];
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

static int solve(workspace *ws, const real *lo, const real *hi, int max_iter, int keep, int *iter)
{
    int i, j, ok, solves = 0, nk = 0, it, status, moved;
    const int n = ws->n, m = ws->m;
    const mpcgen_box_data *d = ws->d;
    *iter = 0;
    if (max_iter < 0) {
        return MPCGEN_QP_INVALID;
    }
    for (i = 0; i < m; ++i) {
        const real l = lo[i], h = hi[i];
        if (!(l <= h) || l >= (real)INFINITY || h <= -(real)INFINITY) {   /* NaN fails l <= h too */
            return MPCGEN_QP_INVALID;
        }
    }
    for (i = 0; i < n; ++i) {
        if (!is_finite(ws->xu[i])) {
            return MPCGEN_QP_INVALID;
        }
    }
    ws->stage = 1;
    for (i = 0; i < m; ++i) {
        ws->lo_s[i] = lo[i] / d->row_norm[i];
        ws->hi_s[i] = hi[i] / d->row_norm[i];
        ws->eq[i] = !(lo[i] < hi[i]);   /* lo == hi, as lo <= hi here */
    }
    for (i = 0; i < m; ++i) {
        const real l = lo[i], h = hi[i];
        if (d->kind[i] == MPCGEN_BOX_ROW_ZERO
            && (l > TOL * maxr(ONE, absr(l)) || h < -TOL * maxr(ONE, absr(h)))) {
            start_states(ws, 0);
            for (j = 0; j < n; ++j) {
                ws->x[j] = ws->xu[j];
            }
            ws->kept = 1;
            return MPCGEN_QP_INFEASIBLE;
        }
    }
    start_states(ws, keep && ws->kept);
    ws->kept = 1;
    ok = pdas(ws, d->pdas_max < max_iter ? d->pdas_max : max_iter, &solves, &nk);
    ws->pdas = solves;
    it = solves;
    if (ok) {
        int late = 0;
        if (d->nlate) {
            int sg;
            gi_from_last(ws, nk);
            late = gi_most_violated(ws, it, 1, &sg) >= 0;
        }
        if (!late) {
            *iter = solves;
            return MPCGEN_QP_SOLVED;
        }
        ws->stage = 2;
        status = gi_run(ws, &it, max_iter, 0, 0);
    } else {
        ws->stage = 3;
        if (!d->fallback_cold) {
            gi_from_last(ws, nk);
            it += gi_hot(ws, max_iter - it, &moved);
        } else {
            gi_reset(ws);
            moved = 1;
        }
        status = gi_run(ws, &it, max_iter, 0, moved);
    }
    ws->dual = it - solves;
    for (i = 0; i < m; ++i) {
        ws->st[i] = FREE;
    }
    for (j = 0; j < ws->q; ++j) {
        const int row = ws->act_row[j], sg = ws->act_sigma[j];
        ws->st[row] = ws->act_eq[j] ? AT_EQUAL : (sg > 0 ? AT_LOWER : AT_UPPER);
    }
    *iter = it;
    return status;
}

int mpcgen_box_solve(const mpcgen_box_data *qp, mpcgen_qp_real *rwork, int *iwork, const mpcgen_qp_real *x0,
                     const mpcgen_qp_real *lo, const mpcgen_qp_real *hi, int max_iter, int keep, mpcgen_qp_real *x)
{
    workspace ws;
    int status, iter;
    const int n = qp->n, m = qp->m;
    const int qq = MPCGEN_BOX_QQ(qp->q_max);
    int *ip;
    ws.d = qp;
    ws.n = n;
    ws.m = m;
    ws.q_max = qp->q_max;
    ws.xu = x0;
    ws.x = x;
    ws.dx = rwork;
    ws.t = ws.dx + n;
    ws.zd = ws.t + n;
    ws.w = ws.zd + n;
    ws.lo_s = ws.w + n;
    ws.hi_s = ws.lo_s + m;
    ws.wb = ws.hi_s + m;
    ws.wy = ws.wb + qq;
    ws.u = ws.wy + qq;
    ws.sv = ws.u + qq;
    ws.rv = ws.sv + qq;
    ws.Lp = ws.rv + qq;
    ip = iwork + MPCGEN_BOX_STATE;
    ws.colrow = ip;
    ws.cpos = ws.colrow + n;
    ws.swap = iwork[S_SWAP] != 0;
    ws.st = ws.cpos + n + (ws.swap ? m : 0);
    ws.st2 = ws.cpos + n + (ws.swap ? 0 : m);
    ws.eq = ws.cpos + n + 2 * m;
    ws.act_pos = ws.eq + m;
    ws.ign = ws.act_pos + m;
    ws.wrow = ws.ign + m;
    ws.wsig = ws.wrow + qq;
    ws.act_row = ws.wsig + qq;
    ws.act_sigma = ws.act_row + qq;
    ws.act_eq = ws.act_sigma + qq;
    ws.fcol = ws.act_eq + qq;
    ws.sig = ws.fcol + qq;
    ws.ftype = iwork[S_FTYPE];
    ws.q = iwork[S_Q];
    ws.nf = iwork[S_NF];
    ws.kept = iwork[S_KEPT];
    ws.ymiss = 0;
    ws.stage = 1;
    ws.pdas = 0;
    ws.dual = 0;
    ws.pdas_end = MPCGEN_BOX_END_NONE;
    ws.restart = 0;
    ws.refined = 0;
    ws.overflow = 0;
    status = solve(&ws, lo, hi, max_iter, keep, &iter);
    if (status == MPCGEN_QP_SOLVED && unacceptable(&ws, lo, hi)) {
        status = MPCGEN_QP_NUMERIC;
    }
    if (status != MPCGEN_QP_INVALID) {
        iwork[S_FTYPE] = ws.ftype;
        iwork[S_Q] = ws.q;
        iwork[S_NF] = ws.nf;
        iwork[S_KEPT] = ws.kept;
        iwork[S_SWAP] = ws.swap;
    }
    iwork[S_ITER] = iter;
    iwork[S_STAGE] = ws.stage;
    iwork[S_PDAS] = ws.pdas;
    iwork[S_DUAL] = ws.dual;
    iwork[S_END] = ws.pdas_end;
    iwork[S_RESTART] = ws.restart;
    iwork[S_REFINED] = ws.refined;
    iwork[S_OVERFLOW] = ws.overflow;
    return status;
}

void mpcgen_box_forget(int *iwork)
{
    iwork[S_KEPT] = 0;
}

int mpcgen_box_iterations(const int *iwork)
{
    return iwork[S_ITER];
}

void mpcgen_box_get_info(const int *iwork, mpcgen_box_info *info)
{
    info->stage = iwork[S_STAGE];
    info->pdas = iwork[S_PDAS];
    info->dual = iwork[S_DUAL];
    info->pdas_end = iwork[S_END];
    info->restart = iwork[S_RESTART];
    info->refined = iwork[S_REFINED];
    info->overflow = iwork[S_OVERFLOW];
}
