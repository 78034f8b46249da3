/* Batched kernels of the rig simulator: one control period of RK4, and the sensors, for
 * R independent runs at once (ensembles, campaigns). Compiled and loaded by
 * rig_sim/core/native.py; called from the compiled loop of rig_loop/ensemble.py.
 *
 * Every array is row-major with the run axis last (element (i, r) at i*R + r), so the
 * inner loops run across runs in SIMD lanes (8 runs per `lanes` vector). Every matrix is
 * sparse on the union pattern of the runs, with one value column per run (`sparse`), or
 * one value for all runs in a row where every run has the same values (a "shared" row:
 * most rows of A, whose entries do not depend on the speed, in a speed sweep).
 *
 * Per run, the floating-point operations and their order are those of the single-run
 * kernels in rig_sim/core/kernels.py (rk4_period, rhs, nonlinear_tail, sensor_values): sums
 * start at 0.0 and add the products of a row in ascending column order, an addend is
 * added after the sum, and nothing is contracted into FMAs (-ffp-contract=off). A term
 * that only other runs of the batch need adds an exact zero. So a run of a batch is
 * bit-identical to the same run alone (test/unit/test_fast_path.py, test/unit/test_ensemble.py).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

typedef double lanes __attribute__((vector_size(64)));
#define W 8 /* runs per lanes vector */

/* operator slots, in the order of RigSimulator.operator_matrices */
enum { OP_A, OP_WZ, OP_EQ, OP_UZ, OP_DTN, OP_BG, OP_SACC, OP_SG, OP_DQV, N_OPS };

/* A sparse operator of a batch on the union pattern of its runs, with its rows grouped by
 * their number of entries k and whether they are shared (a group's rows then run a loop of
 * fixed length, unrolled for the batch size of ensembles). Within a row the entries keep
 * ascending column order. */
typedef struct {
    int64_t rows, groups;
    const int64_t *group; /* (k, number of rows, shared) per group */
    const int64_t *row;   /* the rows, group after group */
    const int64_t *idx;   /* their columns, row after row */
    const double *val;    /* per row: (k, R) values, or k for a shared row; same order */
} sparse;

/* The packed operators of a batch (rig_sim.core.native.pack_operators): per slot, meta holds
 * (rows, groups, offsets of group, row and idx in ints, offset in vals). */
static sparse op(int k, const int64_t *meta, const int64_t *ints, const double *vals)
{
    const int64_t *m = meta + 6 * k;
    sparse c = {m[0], m[1], ints + m[2], ints + m[3], ints + m[4], vals + m[5]};
    return c;
}

static inline __attribute__((always_inline)) lanes ld(const double *p)
{
    lanes v;
    memcpy(&v, p, sizeof v);
    return v;
}

static inline __attribute__((always_inline)) void st(double *p, lanes v) { memcpy(p, &v, sizeof v); }

/* What becomes of a row's sum s (addend included) in an RK4 stage, so that the stage needs
 * no pass of its own over the state (see rig_rk4_period_runs): STORE out = s; STAGE
 * next = s*step + xa (the next stage's state) and acc = w s (first stage) or acc + w s;
 * LAST xa = xa + (acc + w s). These are the operations, in the order, of kernels.rk4_period
 * (k*step + xa; xa += w0 k1 + w1 k2 + w2 k3 + w3 k4, evaluated left to right). */
enum { STORE, STAGE, LAST };
typedef struct {
    int mode, first;
    double step, w;
    double *next, *acc, *xa;
} epilogue;

static const epilogue store = {STORE, 0, 0.0, 0.0, 0, 0, 0};

static inline __attribute__((always_inline)) void
finish(const epilogue *e, double *out, int64_t o, lanes s)
{
    if (e->mode == STORE) {
        st(out + o, s);
    } else if (e->mode == STAGE) {
        st(e->next + o, s * e->step + ld(e->xa + o));
        st(e->acc + o, e->first ? e->w * s : ld(e->acc + o) + e->w * s);
    } else {
        st(e->xa + o, ld(e->xa + o) + (ld(e->acc + o) + e->w * s));
    }
}

static inline __attribute__((always_inline)) void
finish1(const epilogue *e, double *out, int64_t o, double s)
{
    if (e->mode == STORE) {
        out[o] = s;
    } else if (e->mode == STAGE) {
        e->next[o] = s * e->step + e->xa[o];
        e->acc[o] = e->first ? e->w * s : e->acc[o] + e->w * s;
    } else {
        e->xa[o] = e->xa[o] + (e->acc[o] + e->w * s);
    }
}

/* s[row, r] = sum_j val[j, r] x[idx[j], r] (+ add[row, r]) for nr rows of k entries each,
 * every run r, then the epilogue e; the sum is completed before the addend is added.
 * shared: one value val[j] for every run (the same products as k*R copies of it).
 * Inlined with constant k, shared and R where it pays (matvec). */
static inline __attribute__((always_inline)) void
rows_of_k(int64_t k, int64_t nr, int shared, const int64_t *restrict row,
          const int64_t *restrict idx, const double *restrict val, const double *restrict x,
          double *restrict out, const double *restrict add, const epilogue *e, int64_t R)
{
    for (int64_t i = 0; i < nr; i++, idx += k, val += shared ? k : k * R) {
        const int64_t o = row[i] * R;
        const double *a = add ? add + o : 0;
        int64_t r = 0;
        for (; r + 2 * W <= R; r += 2 * W) { /* two independent chains hide add latency */
            lanes s0 = {0}, s1 = {0};
#pragma GCC unroll 16
            for (int64_t j = 0; j < k; j++) {
                const double *xc = x + idx[j] * R + r;
                if (shared) {
                    s0 += val[j] * ld(xc);
                    s1 += val[j] * ld(xc + W);
                } else {
                    s0 += ld(val + j * R + r) * ld(xc);
                    s1 += ld(val + j * R + r + W) * ld(xc + W);
                }
            }
            if (a) {
                s0 += ld(a + r);
                s1 += ld(a + r + W);
            }
            finish(e, out, o + r, s0);
            finish(e, out, o + r + W, s1);
        }
        for (; r + W <= R; r += W) {
            lanes s0 = {0};
            for (int64_t j = 0; j < k; j++) {
                const lanes xc = ld(x + idx[j] * R + r);
                if (shared)
                    s0 += val[j] * xc;
                else
                    s0 += ld(val + j * R + r) * xc;
            }
            if (a)
                s0 += ld(a + r);
            finish(e, out, o + r, s0);
        }
        for (; r < R; r++) {
            double s = 0.0;
            for (int64_t j = 0; j < k; j++)
                s += (shared ? val[j] : val[j * R + r]) * x[idx[j] * R + r];
            finish1(e, out, o + r, a ? s + a[r] : s);
        }
    }
}

#define ROWS16(K)                                                                              \
    case K:                                                                                    \
        if (shared)                                                                            \
            rows_of_k(K, nr, 1, row, idx, val, x, out, add, e, 16);                            \
        else                                                                                   \
            rows_of_k(K, nr, 0, row, idx, val, x, out, add, e, 16);                            \
        break;

#define ROWS1(K)                                                                               \
    case K:                                                                                    \
        rows_of_k(K, nr, 1, row, idx, val, x, out, add, e, 1);                                 \
        break;

/* M_r x[:, r] (+ add[:, r]) for every run r, into out or through an RK4 stage epilogue. */
static void matvec_then(sparse m, const double *restrict x, double *restrict out,
                        const double *restrict add, const epilogue *e, int64_t R)
{
    const int64_t *row = m.row, *idx = m.idx;
    const double *val = m.val;
    for (int64_t g = 0; g < m.groups; g++) {
        const int64_t k = m.group[3 * g], nr = m.group[3 * g + 1];
        const int shared = m.group[3 * g + 2] != 0;
        if (R == 16) { /* the ensembles' batch size: constant strides and row lengths */
            switch (k) {
                ROWS16(0) ROWS16(1) ROWS16(2) ROWS16(3) ROWS16(4) ROWS16(5) ROWS16(6)
                ROWS16(7) ROWS16(8) ROWS16(9) ROWS16(10) ROWS16(11) ROWS16(12)
            default:
                rows_of_k(k, nr, shared, row, idx, val, x, out, add, e, 16);
            }
        } else if (R == 1 && shared) { /* a run alone (run_direct): every row is shared */
            switch (k) {
                ROWS1(0) ROWS1(1) ROWS1(2) ROWS1(3) ROWS1(4) ROWS1(5) ROWS1(6) ROWS1(7)
                ROWS1(8) ROWS1(9) ROWS1(10) ROWS1(11) ROWS1(12)
            default:
                rows_of_k(k, nr, 1, row, idx, val, x, out, add, e, 1);
            }
        } else if (shared) {
            rows_of_k(k, nr, 1, row, idx, val, x, out, add, e, R);
        } else {
            rows_of_k(k, nr, 0, row, idx, val, x, out, add, e, R);
        }
        row += nr;
        idx += nr * k;
        val += nr * (shared ? k : k * R);
    }
}

/* out[:, r] = M_r x[:, r] (+ add[:, r]) for every run r. */
static void matvec(sparse m, const double *restrict x, double *restrict out,
                   const double *restrict add, int64_t R)
{
    matvec_then(m, x, out, add, &store, R);
}

/* Nonlinear contact correction g_nl(x) into rows N.. N+2nw of xa, every run: creep
 * saturation (Shen-Hedrick-Elkins) and the flange dead band, as kernels.nonlinear_tail. */
static void nonlinear_tail(double *restrict xa, const double *restrict zexc, sparse wz, int64_t nw,
                           int64_t N, double *restrict Z, int64_t R)
{
    matvec(wz, xa, Z, zexc, R);
    for (int64_t i = 0; i < nw; i++) {
        const double *za = Z + i * R, *zb = Z + (nw + i) * R;
        const double *zp = Z + (2 * nw + i) * R, *zm = Z + (3 * nw + i) * R;
        const double *zx = Z + (4 * nw + i) * R, *zy = Z + (5 * nw + i) * R;
        double *gx = xa + (N + i) * R, *gy = xa + (N + nw + i) * R;
        for (int64_t r = 0; r < R; r++) {
            const double u = sqrt(za[r] * za[r] + zb[r] * zb[r]);
            /* min(u, 3), max(u, 3), max(zp, 0), min(zm, 0) as numba evaluates them (the
             * same NaN and signed-zero results): min(a, b) = b < a ? b : a, and
             * max(a, b) = b > a ? b : a */
            const double uc = 3.0 < u ? 3.0 : u;
            const double um = 3.0 > u ? 3.0 : u;
            double t = (uc - 9.0) * uc;
            t += 27.0 / um;
            t -= 9.0;
            const double fa = (0.0 > zp[r] ? 0.0 : zp[r]) + (0.0 < zm[r] ? 0.0 : zm[r]);
            gx[r] = t * zx[r] - fa;
            gy[r] = t * zy[r];
        }
    }
}

/* One RK4 stage: k = x' = [A | B_g,nl] [x, g_nl(x)] + cst at the stage state xs, every run
 * (kernels.rhs), handed to the stage epilogue e. */
static void stage(double *restrict xs, const double *restrict cst, const double *restrict zexc,
                  sparse a, sparse wz, int64_t nw, int64_t N, int64_t nonlinear,
                  double *restrict Z, const epilogue *e, int64_t R)
{
    if (nonlinear)
        nonlinear_tail(xs, zexc, wz, nw, N, Z, R);
    matvec_then(a, xs, 0, cst, e, R);
}

/* One control period of classic RK4 with S sub-steps and the damper forces F (nd, R) held,
 * for R runs (kernels.rk4_period). U: excitation at the K stage times (K, 3nw, R); K = 1:
 * one row for all stages. g_hold (n, R) receives -D^T F. ss[r] = x.x of run r afterwards
 * (non-finite: run r blew up). scratch: at least rig_sim.core.native.rk4_scratch_size floats. */
void rig_rk4_period_runs_v2(int64_t R, int64_t nw, int64_t N, int64_t S, int64_t K, double h,
                         const double *w, int64_t nonlinear, const int64_t *meta,
                         const int64_t *ints, const double *vals, double *xa, const double *F,
                         const double *U, const double *bias, double *g_hold, double *scratch,
                         double *ss)
{
    const sparse a = op(OP_A, meta, ints, vals), wz = op(OP_WZ, meta, ints, vals);
    const sparse eq = op(OP_EQ, meta, ints, vals), uz = op(OP_UZ, meta, ints, vals);
    const sparse dtn = op(OP_DTN, meta, ints, vals), bg = op(OP_BG, meta, ints, vals);
    const int64_t n = eq.rows, nz = 6 * nw, nu = 3 * nw, NR = N * R, NA = (N + 2 * nw) * R;
    /* two stage states (a stage reads one while its epilogue writes the next) */
    double *xs1 = scratch, *xs2 = xs1 + NA, *g = xs2 + NA, *cst = g + n * R;
    double *zx = cst + K * NR, *acc = zx + K * nz * R, *Z = acc + NR;

    matvec(dtn, F, g_hold, 0, R);
    for (int64_t j = 0; j < K; j++) {
        matvec(eq, U + j * nu * R, g, g_hold, R);
        matvec(uz, U + j * nu * R, zx + j * nz * R, bias, R);
        matvec(bg, g, cst + j * NR, 0, R);
    }
    const double hh = 0.5 * h;
    const epilogue e1 = {STAGE, 1, hh, w[0], xs1, acc, xa};
    const epilogue e2 = {STAGE, 0, hh, w[1], xs2, acc, xa};
    const epilogue e3 = {STAGE, 0, h, w[2], xs1, acc, xa};
    const epilogue e4 = {LAST, 0, 0.0, w[3], 0, acc, xa};
    for (int64_t k = 0; k < S; k++) {
        const int64_t ja = K > 1 ? 2 * k : 0, jm = K > 1 ? 2 * k + 1 : 0;
        const int64_t je = K > 1 ? 2 * k + 2 : 0;
        /* rows N.. of a stage state (its g_nl) are written by the tail before they are read */
        stage(xa, cst + ja * NR, zx + ja * nz * R, a, wz, nw, N, nonlinear, Z, &e1, R);
        stage(xs1, cst + jm * NR, zx + jm * nz * R, a, wz, nw, N, nonlinear, Z, &e2, R);
        stage(xs2, cst + jm * NR, zx + jm * nz * R, a, wz, nw, N, nonlinear, Z, &e3, R);
        stage(xs1, cst + je * NR, zx + je * nz * R, a, wz, nw, N, nonlinear, Z, &e4, R);
    }
    for (int64_t r = 0; r < R; r++)
        ss[r] = 0.0;
    for (int64_t i = 0; i < N; i++)
        for (int64_t r = 0; r < R; r++)
            ss[r] += xa[i * R + r] * xa[i * R + r];
}

/* Sensors of R runs (kernels.sensor_values): accelerometers acc = Sacc [x, g_nl] + Sg g with
 * g = g_hold + Eq u, strokes and stroke rates sr = Dqv x. u: (3nw, R). scratch: at least
 * rig_sim.core.native.sensor_scratch_size floats. */
void rig_sensor_values_runs_v2(int64_t R, int64_t nw, int64_t N, int64_t nonlinear,
                            const int64_t *meta, const int64_t *ints, const double *vals,
                            double *xa, const double *g_hold, const double *u,
                            const double *bias, double *scratch, double *acc, double *sr)
{
    const sparse eq = op(OP_EQ, meta, ints, vals), uz = op(OP_UZ, meta, ints, vals);
    const sparse sacc = op(OP_SACC, meta, ints, vals), sg = op(OP_SG, meta, ints, vals);
    const sparse dqv = op(OP_DQV, meta, ints, vals), wz = op(OP_WZ, meta, ints, vals);
    double *g = scratch, *zexc = g + eq.rows * R, *Z = zexc + 6 * nw * R;
    double *acc_g = Z + 6 * nw * R;

    matvec(eq, u, g, g_hold, R);
    matvec(uz, u, zexc, bias, R);
    if (nonlinear)
        nonlinear_tail(xa, zexc, wz, nw, N, Z, R);
    matvec(sg, g, acc_g, 0, R);
    matvec(sacc, xa, acc, acc_g, R); /* Sacc [x, g_nl] + Sg g */
    matvec(dqv, xa, sr, 0, R);
}
