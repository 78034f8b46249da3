/* Batched kernels of the rig simulator: one control period of RK4, and the sensors, for
 * R independent runs at once (ensembles, campaigns). Compiled and loaded by
 * rig_sim/native.py; called from the compiled loop of rig_studies/ensemble.py.
 *
 * Every array is row-major with the run axis last (element (i, r) at i*R + r), so the
 * inner loops run across runs in SIMD lanes (8 runs per `lanes` vector). Every matrix is
 * in CSR form on the union sparsity pattern of the runs, with one value column per run.
 *
 * Per run, the floating-point operations and their order are those of the single-run
 * kernels in rig_sim/kernels.py (rk4_period, rhs, nonlinear_tail, sensor_values): sums
 * start at 0.0 and add the products of a row in ascending column order, an addend is
 * added after the sum, and nothing is contracted into FMAs (-ffp-contract=off). A term
 * that only other runs of the batch need adds an exact zero. So a run of a batch is
 * bit-identical to the same run alone (test/test_fast_path.py, test/test_ensemble.py).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

typedef double lanes __attribute__((vector_size(64)));
#define W 8 /* runs per lanes vector */

/* operator slots, in the order of rig_sim.kernels.OP_* */
enum { OP_A, OP_WZ, OP_EQ, OP_UZ, OP_DTN, OP_BG, OP_SACC, OP_SG, OP_DQV, N_OPS };

typedef struct {
    int64_t rows;
    const int64_t *ptr;
    const int64_t *idx;
    const double *val; /* (nnz, R) */
} csr;

/* The packed operators of a batch (rig_sim.native.pack_operators): per slot, meta holds
 * (rows, offset of indptr in ints, offset of indices in ints, offset of values in rows). */
static csr op(int k, const int64_t *meta, const int64_t *ints, const double *vals, int64_t R)
{
    const int64_t *m = meta + 4 * k;
    csr c = {m[0], ints + m[1], ints + m[2], vals + m[3] * R};
    return c;
}

static inline __attribute__((always_inline)) lanes ld(const double *p)
{
    lanes v;
    memcpy(&v, p, sizeof v);
    return v;
}

static inline __attribute__((always_inline)) void st(double *p, lanes v) { memcpy(p, &v, sizeof v); }

/* out[:, r] = M_r x[:, r] (+ add[:, r]) for every run r. */
static inline __attribute__((always_inline)) void
matvec_lanes(csr m, const double *restrict x, double *restrict out, const double *restrict add,
             int64_t R)
{
    for (int64_t row = 0; row < m.rows; row++) {
        const int64_t j0 = m.ptr[row], j1 = m.ptr[row + 1];
        double *o = out + row * R;
        const double *a = add ? add + row * R : 0;
        int64_t r = 0;
        for (; r + 2 * W <= R; r += 2 * W) { /* two independent chains hide add latency */
            lanes s0 = {0}, s1 = {0};
            for (int64_t j = j0; j < j1; j++) {
                const double *v = m.val + j * R + r, *xc = x + m.idx[j] * R + r;
                s0 += ld(v) * ld(xc);
                s1 += ld(v + W) * ld(xc + W);
            }
            if (a) {
                s0 += ld(a + r);
                s1 += ld(a + r + W);
            }
            st(o + r, s0);
            st(o + r + W, s1);
        }
        for (; r + W <= R; r += W) {
            lanes s0 = {0};
            for (int64_t j = j0; j < j1; j++)
                s0 += ld(m.val + j * R + r) * ld(x + m.idx[j] * R + r);
            if (a)
                s0 += ld(a + r);
            st(o + r, s0);
        }
        for (; r < R; r++) {
            double s = 0.0;
            for (int64_t j = j0; j < j1; j++)
                s += m.val[j * R + r] * x[m.idx[j] * R + r];
            o[r] = a ? s + a[r] : s;
        }
    }
}

/* the batch size of ensembles (rig_studies.ensemble.BATCH_RUNS) gets a copy compiled for
 * it: constant strides let the compiler unroll the lanes */
static void matvec(csr m, const double *restrict x, double *restrict out,
                   const double *restrict add, int64_t R)
{
    if (R == 16)
        matvec_lanes(m, x, out, add, 16);
    else
        matvec_lanes(m, x, out, add, R);
}

/* Nonlinear contact correction g_nl(x) into rows N.. N+2nw of xa, every run: creep
 * saturation (Shen-Hedrick-Elkins) and the flange dead band, as kernels.nonlinear_tail. */
static void nonlinear_tail(double *restrict xa, const double *restrict zexc, csr wz, int64_t nw,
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
            const double uc = u < 3.0 ? u : 3.0;
            const double um = u > 3.0 ? u : 3.0;
            double t = (uc - 9.0) * uc;
            t += 27.0 / um;
            t -= 9.0;
            const double fa = (zp[r] > 0.0 ? zp[r] : 0.0) + (zm[r] < 0.0 ? zm[r] : 0.0);
            gx[r] = t * zx[r] - fa;
            gy[r] = t * zy[r];
        }
    }
}

/* x' = [A | B_g,nl] [x, g_nl(x)] + cst, every run (kernels.rhs). */
static void rhs(double *restrict xa, const double *restrict cst, const double *restrict zexc,
                csr a, csr wz, int64_t nw, int64_t N, int64_t nonlinear, double *restrict Z,
                double *restrict out, int64_t R)
{
    if (nonlinear)
        nonlinear_tail(xa, zexc, wz, nw, N, Z, R);
    matvec(a, xa, out, cst, R);
}

/* out = k * step + xa on the first N rows (an RK4 stage's state). */
static void stage_state(const double *restrict k, double step, const double *restrict xa,
                        int64_t n, double *restrict out)
{
    for (int64_t i = 0; i < n; i++)
        out[i] = k[i] * step + xa[i];
}

/* One control period of classic RK4 with S sub-steps and the damper forces F (nd, R) held,
 * for R runs (kernels.rk4_period). U: excitation at the K stage times (K, 3nw, R); K = 1:
 * one row for all stages. g_hold (n, R) receives -D^T F. ss[r] = x.x of run r afterwards
 * (non-finite: run r blew up). scratch: at least rig_sim.native.rk4_scratch_size floats. */
void rig_rk4_period_runs(int64_t R, int64_t nw, int64_t N, int64_t S, int64_t K, double h,
                         const double *w, int64_t nonlinear, const int64_t *meta,
                         const int64_t *ints, const double *vals, double *xa, const double *F,
                         const double *U, const double *bias, double *g_hold, double *scratch,
                         double *ss)
{
    const csr a = op(OP_A, meta, ints, vals, R), wz = op(OP_WZ, meta, ints, vals, R);
    const csr eq = op(OP_EQ, meta, ints, vals, R), uz = op(OP_UZ, meta, ints, vals, R);
    const csr dtn = op(OP_DTN, meta, ints, vals, R), bg = op(OP_BG, meta, ints, vals, R);
    const int64_t n = eq.rows, nz = 6 * nw, nu = 3 * nw, NR = N * R;
    double *xta = scratch, *g = xta + (N + 2 * nw) * R, *cst = g + n * R;
    double *zx = cst + K * NR, *k1 = zx + K * nz * R, *k2 = k1 + NR, *k3 = k2 + NR;
    double *k4 = k3 + NR, *Z = k4 + NR;

    matvec(dtn, F, g_hold, 0, R);
    for (int64_t j = 0; j < K; j++) {
        matvec(eq, U + j * nu * R, g, g_hold, R);
        matvec(uz, U + j * nu * R, zx + j * nz * R, bias, R);
        matvec(bg, g, cst + j * NR, 0, R);
    }
    const double hh = 0.5 * h, w0 = w[0], w1 = w[1], w2 = w[2], w3 = w[3];
    for (int64_t k = 0; k < S; k++) {
        const int64_t ja = K > 1 ? 2 * k : 0, jm = K > 1 ? 2 * k + 1 : 0;
        const int64_t je = K > 1 ? 2 * k + 2 : 0;
        /* rows N.. of xta (its g_nl) are written by the tail before they are read */
        rhs(xa, cst + ja * NR, zx + ja * nz * R, a, wz, nw, N, nonlinear, Z, k1, R);
        stage_state(k1, hh, xa, NR, xta);
        rhs(xta, cst + jm * NR, zx + jm * nz * R, a, wz, nw, N, nonlinear, Z, k2, R);
        stage_state(k2, hh, xa, NR, xta);
        rhs(xta, cst + jm * NR, zx + jm * nz * R, a, wz, nw, N, nonlinear, Z, k3, R);
        stage_state(k3, h, xa, NR, xta);
        rhs(xta, cst + je * NR, zx + je * nz * R, a, wz, nw, N, nonlinear, Z, k4, R);
        for (int64_t i = 0; i < NR; i++)
            xa[i] += w0 * k1[i] + w1 * k2[i] + w2 * k3[i] + w3 * k4[i];
    }
    for (int64_t r = 0; r < R; r++)
        ss[r] = 0.0;
    for (int64_t i = 0; i < N; i++)
        for (int64_t r = 0; r < R; r++)
            ss[r] += xa[i * R + r] * xa[i * R + r];
}

/* Sensors of R runs (kernels.sensor_values): accelerometers acc = Sacc [x, g_nl] + Sg g with
 * g = g_hold + Eq u, strokes and stroke rates sr = Dqv x. u: (3nw, R). scratch: at least
 * rig_sim.native.sensor_scratch_size floats. */
void rig_sensor_values_runs(int64_t R, int64_t nw, int64_t N, int64_t nonlinear,
                            const int64_t *meta, const int64_t *ints, const double *vals,
                            double *xa, const double *g_hold, const double *u,
                            const double *bias, double *scratch, double *acc, double *sr)
{
    const csr eq = op(OP_EQ, meta, ints, vals, R), uz = op(OP_UZ, meta, ints, vals, R);
    const csr sacc = op(OP_SACC, meta, ints, vals, R), sg = op(OP_SG, meta, ints, vals, R);
    const csr dqv = op(OP_DQV, meta, ints, vals, R), wz = op(OP_WZ, meta, ints, vals, R);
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
