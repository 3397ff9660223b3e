/* The SQP's lean path (sbtv/solvers/sqp/lean.py): the converging iterations in C.
 *
 * Per iteration: one call of each compiled CasADi Function (gradient, Jacobian, Hessian of
 * the Lagrangian: their C entry points, from the libraries sbtv.solvers.jit compiled), the
 * Hessian convexified by eigenvalue modification (LAPACK dsyev, Greenstadt's absolute
 * value with the floor delta = max(EIG_FLOOR_ABS, floor_rel max|w|), as linalg.convexify),
 * the QP by DAQP (CasADi's libdaqp; simple bounds first, the constraint rows after, the
 * equality rows flagged; warm-started with the previous QP's active set), the QP's residuals
 * recomputed and held to the SQP's acceptance (qp_check, as QPResult.ok), the elastic QP
 * (Sl1QP, as direction.elastic_qp) when the QP is inconsistent, an Armijo backtracking on
 * the exact l1 merit phi = f + nu ||viol(g)||_1 (nu >= PENALTY_FACTOR ||lam_QP||_inf, after
 * an elastic step >= ELASTIC_PENALTY, never lowered) against the nonmonotone reference (the
 * largest merit of the last `nonmonotone` iterates at the current nu: Grippo, Lampariello &
 * Lucidi 1986, as linesearch.NonmonotoneReference), the minimum-norm second-order
 * correction when the full step is rejected (N&W eq. 15.36, as
 * linesearch.soc_least_squares), the Levenberg damping and its schedule (damping.py; a
 * failed line search retried with more damping STALL_RETRIES times), and the scaled KKT
 * test of KKTEvaluator. Anything unusual (an elastic QP DAQP does not solve, a line search
 * that fails after its retries, INFEASIBLE_STREAK elastic steps that cannot reduce the
 * violation, a non-finite value, the iteration limit) returns a code, and the Python SQP
 * takes over from the original start: the conclusions this path does not draw (infeasible,
 * stalled, unbounded, penalty raises) stay the Python SQP's, so robustness is its. */

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "daqp/types.h"
#include "daqp/api.h"

typedef long long int casadi_int;
typedef int (*cas_fn)(const double **arg, double **res, casadi_int *iw, double *w, int mem);
typedef void (*dsyev_fn)(char *jobz, char *uplo, int *n, double *a, int *lda, double *w,
                         double *work, int *lwork, int *info);

enum { LEAN_CONVERGED = 0, LEAN_QP_FAILED = 1, LEAN_LINE_SEARCH = 2, LEAN_ITER_LIMIT = 3,
       LEAN_NOT_FINITE = 4, LEAN_NO_MEMORY = 5, LEAN_EIGEN = 6, LEAN_ELASTIC_STALL = 7 };

#define DAQP_BIG 1e30
#define EXIT_OVERDETERMINED (-6) /* DAQP: the starting active set is not independent */
#define INF_BOUND 1e20 /* sbtv.solvers.INF: a bound at or beyond it is missing */
#define ACTIVE 1
#define LOWER 2
#define EQUALITY 5

typedef struct {
    cas_fn fn;
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    int n_out;
    const casadi_int *sp[2]; /* CasADi's compressed sparsity of each output */
} lean_fun;

typedef struct {
    int nx, ng, np;
    lean_fun grad_f, jac_g, hess_l, fg;
    dsyev_fn dsyev;
} lean_problem;

typedef struct {
    int max_iter;
    double tol_primal, tol_stationarity, tol_complementarity;
    double eig_floor_abs, eig_floor_rel;
    double armijo, alpha_min, penalty_factor, step_cap, step_cap_growth, qp_tol;
    int nonmonotone, soc;
    double active_tol, soc_damping;
    int damp_after_backtrack, stall_retries;
    double tau_min, tau_up, tau_down, tau_stall;
    int elastic, infeasible_streak;
    double elastic_penalty, elastic_curvature, infeasible_reduction;
    double qp_accept, qp_loose, qp_forcing;
} lean_settings;

#define MEMORY_MAX 64 /* the longest nonmonotone memory kept */

typedef struct {
    int status, iterations, qp_iterations, evaluations, soc_steps, elastic_steps;
    double f, primal, stationarity, complementarity;
} lean_result;

/* dense (column-major, nrow x ncol) from a CasADi sparse output */
static void densify(const casadi_int *sp, const double *nz, double *dense) {
    casadi_int nrow = sp[0], ncol = sp[1];
    const casadi_int *colind = sp + 2, *row = sp + 2 + ncol + 1;
    memset(dense, 0, sizeof(double) * (size_t)(nrow * ncol));
    for (casadi_int c = 0; c < ncol; ++c)
        for (casadi_int k = colind[c]; k < colind[c + 1]; ++k)
            dense[row[k] + c * nrow] = nz[k];
}

static casadi_int nnz(const casadi_int *sp) { return sp[2 + sp[1]]; }

typedef struct {
    const double **arg;
    double **res;
    casadi_int *iw;
    double *w;
    double *out[2];
} call_ws;

static int call_init(const lean_fun *F, call_ws *c) {
    c->arg = malloc(sizeof(double *) * (size_t)(F->sz_arg > 0 ? F->sz_arg : 1));
    c->res = malloc(sizeof(double *) * (size_t)(F->sz_res > 0 ? F->sz_res : 1));
    c->iw = malloc(sizeof(casadi_int) * (size_t)(F->sz_iw > 0 ? F->sz_iw : 1));
    c->w = malloc(sizeof(double) * (size_t)(F->sz_w > 0 ? F->sz_w : 1));
    for (int k = 0; k < 2; ++k)
        c->out[k] = k < F->n_out ? malloc(sizeof(double) * (size_t)(nnz(F->sp[k]) + 1)) : NULL;
    return c->arg && c->res && c->iw && c->w && c->out[0] && (F->n_out < 2 || c->out[1]);
}

static void call_free(call_ws *c) {
    free(c->arg); free(c->res); free(c->iw); free(c->w); free(c->out[0]); free(c->out[1]);
}

static int call(const lean_fun *F, call_ws *c, const double **args, int n_args) {
    for (casadi_int k = 0; k < F->sz_arg; ++k) c->arg[k] = k < n_args ? args[k] : NULL;
    for (casadi_int k = 0; k < F->sz_res; ++k) c->res[k] = k < F->n_out ? c->out[k] : NULL;
    return F->fn(c->arg, c->res, c->iw, c->w, 0);
}

static double violation(const double *g, const double *lbg, const double *ubg, int ng) {
    double v = 0.0;
    for (int i = 0; i < ng; ++i) {
        double d = fmax(lbg[i] - g[i], g[i] - ubg[i]);
        if (d > 0) v += d;
    }
    return v;
}

static int all_finite(const double *v, int n) {
    for (int i = 0; i < n; ++i) if (!isfinite(v[i])) return 0;
    return 1;
}

/* KKTEvaluator (sbtv/solvers/base.py): primal, stationarity over max(1, |grad f|_inf),
 * complementarity (1e3 |lam| on a missing bound) */
static void kkt(int nx, int ng, const double *x, const double *g, const double *gf,
                const double *J /* ng x nx col-major */, const double *lam_g,
                const double *lam_x, const double *lbx, const double *ubx, const double *lbg,
                const double *ubg, double *out) {
    double prim = 0.0, stat = 0.0, comp = 0.0, gmax = 0.0;
    for (int i = 0; i < nx + ng; ++i) {
        double v = i < nx ? x[i] : g[i - nx];
        double lo = i < nx ? lbx[i] : lbg[i - nx], hi = i < nx ? ubx[i] : ubg[i - nx];
        double lam = i < nx ? lam_x[i] : lam_g[i - nx];
        prim = fmax(prim, fmax(lo - v, v - hi));
        double val;
        if (lam > 0) val = hi >= INF_BOUND ? 1e3 * fabs(lam) : fabs(lam) * fabs(hi - v);
        else val = lo <= -INF_BOUND ? 1e3 * fabs(lam) : fabs(lam) * fabs(v - lo);
        if (!isfinite(val)) val = 1e3 * fabs(lam);
        comp = fmax(comp, val);
    }
    for (int j = 0; j < nx; ++j) {
        double s = gf[j] + lam_x[j];
        for (int i = 0; i < ng; ++i) s += J[i + j * ng] * lam_g[i];
        stat = fmax(stat, fabs(s));
        gmax = fmax(gmax, fabs(gf[j]));
    }
    out[0] = fmax(prim, 0.0);
    out[1] = stat / fmax(1.0, gmax);
    out[2] = comp;
}

/* B = V diag(max(|w|, delta)) V^T in place (h symmetric, n x n); 0 on success */
static int convexify(const lean_problem *P, const lean_settings *S, double *h, double *v,
                     double *w, double *work, int lwork) {
    int n = P->nx, info = 0;
    char jobz = 'V', uplo = 'L';
    memcpy(v, h, sizeof(double) * (size_t)(n * n));
    P->dsyev(&jobz, &uplo, &n, v, &n, w, work, &lwork, &info);
    if (info != 0) return LEAN_EIGEN;
    double wmax = 0.0;
    for (int i = 0; i < n; ++i) wmax = fmax(wmax, fabs(w[i]));
    double delta = fmax(S->eig_floor_abs, S->eig_floor_rel * wmax);
    for (int i = 0; i < n; ++i) w[i] = fmax(fabs(w[i]), delta);
    for (int c = 0; c < n; ++c)
        for (int r = 0; r < n; ++r) {
            double s = 0.0;
            for (int k = 0; k < n; ++k) s += v[r + k * n] * w[k] * v[c + k * n];
            h[r + c * n] = s;
        }
    return 0;
}

/* The QP's relative primal and dual residuals at (d, slacks s, multipliers), as
 * QPData.residuals (sbtv/solvers/qp/data.py) on the QP the SQP posed: the box of d
 * (max(lbx - x, -cap) .. min(ubx - x, cap)), the rows lbg - g <= J d (+ slacks) <= ubg - g,
 * objective (Hc + tau I) and gf on d, c and rho on the k slacks of the elastic QP (row[],
 * sign[]: which row a slack enters and how; k = 0: the plain QP). Primal: the largest
 * violation over max(1, largest finite |rhs|, box sides below the cap); dual: the larger of
 * the stationarity residual and the complementarity residual (|multiplier| times the
 * distance to the bound its sign picks; none on equality rows) over max(1, |q|_inf). The
 * values come from the C loop's own arrays, not those DAQP was handed. */
static void qp_check(int nx, int ng, const double *Hc, double tau, const double *gf,
                     const double *J, const double *x, const double *lbx, const double *ubx,
                     const double *g, const double *lbg, const double *ubg, double cap,
                     const double *d, const double *lam, int k, const int *row,
                     const int *sign, const double *sl, const double *lam_s, double rho,
                     double c, double *prim_out, double *dual_out) {
    double prim = 0.0, stat = 0.0, comp = 0.0, scale = 1.0, qs = 1.0;
    for (int j = 0; j < nx; ++j) { /* the box of d */
        double lo = fmax(lbx[j] <= -INF_BOUND ? -INFINITY : lbx[j] - x[j], -cap);
        double hi = fmin(ubx[j] >= INF_BOUND ? INFINITY : ubx[j] - x[j], cap);
        if (fabs(lo) < cap) scale = fmax(scale, fabs(lo));
        if (fabs(hi) < cap) scale = fmax(scale, fabs(hi));
        prim = fmax(prim, fmax(lo - d[j], d[j] - hi));
        double dist = fabs(lam[j] > 0 ? hi - d[j] : d[j] - lo);
        if (isfinite(dist)) comp = fmax(comp, fabs(lam[j]) * dist);
        double r = gf[j] + tau * d[j] + lam[j];
        for (int i = 0; i < nx; ++i) r += Hc[j + i * nx] * d[i];
        for (int i = 0; i < ng; ++i) r += J[i + j * ng] * lam[nx + i];
        stat = fmax(stat, fabs(r));
        qs = fmax(qs, fabs(gf[j]));
    }
    for (int i = 0; i < ng; ++i) { /* the rows */
        double v = 0.0;
        for (int j = 0; j < nx; ++j) v += J[i + j * ng] * d[j];
        for (int t = 0; t < k; ++t) if (row[t] == i) v += sign[t] * sl[t];
        double lo = lbg[i] <= -INF_BOUND ? -INFINITY : lbg[i] - g[i];
        double hi = ubg[i] >= INF_BOUND ? INFINITY : ubg[i] - g[i];
        if (isfinite(lo)) scale = fmax(scale, fabs(lo));
        if (isfinite(hi)) scale = fmax(scale, fabs(hi));
        prim = fmax(prim, fmax(lo - v, v - hi));
        if (lbg[i] != ubg[i]) {
            double dist = fabs(lam[nx + i] > 0 ? hi - v : v - lo);
            if (isfinite(dist)) comp = fmax(comp, fabs(lam[nx + i]) * dist);
        }
    }
    for (int t = 0; t < k; ++t) { /* the slacks: 0 <= s, rho + c s + lam_s + sign lam_row */
        prim = fmax(prim, -sl[t]);
        if (lam_s[t] < 0) comp = fmax(comp, fabs(lam_s[t]) * fabs(sl[t]));
        stat = fmax(stat, fabs(rho + c * sl[t] + lam_s[t] + sign[t] * lam[nx + row[t]]));
        qs = fmax(qs, rho);
    }
    if (!isfinite(prim + stat + comp)) { *prim_out = *dual_out = INFINITY; return; }
    *prim_out = fmax(prim, 0.0) / scale;
    *dual_out = fmax(stat, comp / scale) / qs;
}

/* The elastic QP's work arrays (sized for nx + 2 ng variables and ng rows). */
typedef struct {
    double *H, *f, *A, *bu, *bl, *x, *lam;
    int *sense, *row, *sign;
} elastic_ws;

/* Sl1QP (N&W 18.5), as direction.elastic_qp, written into E for DAQP: slacks >= 0 on every
 * row, v (entering as +v) where its lower side is finite and w (-w) where its upper side is,
 * the penalty rho on their sum and the curvature c on their squares (strictly convex);
 * always feasible. B is the convexified Hessian Hc plus the damping tau; the step's box, the
 * rows' bounds and the rows (row-major, Jr) are the plain QP's. With ``hint`` the slacks
 * start at their lower bound (as the Python SQP's lower_hint). Returns the slack count k. */
static int elastic_qp(int nx, int ng, const double *Hc, double tau, const double *gf,
                      const double *Jr, const double *bu, const double *bl,
                      const double *lbg, const double *ubg, double rho, double c, int hint,
                      elastic_ws *E, DAQPProblem *qp) {
    int k = 0;
    for (int i = 0; i < ng; ++i) if (lbg[i] > -INF_BOUND) { E->row[k] = i; E->sign[k++] = 1; }
    for (int i = 0; i < ng; ++i) if (ubg[i] < INF_BOUND) { E->row[k] = i; E->sign[k++] = -1; }
    int ne = nx + k;
    memset(E->H, 0, sizeof(double) * (size_t)ne * (size_t)ne);
    for (int cc = 0; cc < nx; ++cc)
        for (int r = 0; r < nx; ++r) E->H[r + cc * ne] = Hc[r + cc * nx];
    for (int j = 0; j < nx; ++j) E->H[j + j * ne] += tau;
    for (int s = 0; s < k; ++s) E->H[(nx + s) + (nx + s) * ne] = c;
    memcpy(E->f, gf, sizeof(double) * (size_t)nx);
    for (int s = 0; s < k; ++s) E->f[nx + s] = rho;
    memset(E->A, 0, sizeof(double) * (size_t)ng * (size_t)ne);
    for (int i = 0; i < ng; ++i)
        memcpy(E->A + (size_t)i * (size_t)ne, Jr + (size_t)i * (size_t)nx,
               sizeof(double) * (size_t)nx);
    for (int s = 0; s < k; ++s) E->A[(size_t)E->row[s] * (size_t)ne + (size_t)(nx + s)] = E->sign[s];
    for (int j = 0; j < nx; ++j) { E->bu[j] = bu[j]; E->bl[j] = bl[j]; E->sense[j] = 0; }
    for (int s = 0; s < k; ++s) {
        E->bu[nx + s] = DAQP_BIG; E->bl[nx + s] = 0.0;
        E->sense[nx + s] = hint ? ACTIVE | LOWER : 0;
    }
    for (int i = 0; i < ng; ++i) {
        E->bu[ne + i] = bu[nx + i]; E->bl[ne + i] = bl[nx + i];
        E->sense[ne + i] = lbg[i] == ubg[i] ? EQUALITY : 0;
    }
    memset(qp, 0, sizeof(*qp));
    qp->n = ne; qp->m = ne + ng; qp->ms = ne;
    qp->H = E->H; qp->f = E->f; qp->A = E->A; qp->bupper = E->bu; qp->blower = E->bl;
    qp->sense = E->sense;
    return k;
}

/* The elastic QP (elastic_qp) solved by DAQP: with the slack hint, and again without it
 * when the hint made the starting active set dependent (a zero Jacobian row of an equality,
 * whose two slacks and itself then fix the same value; CasADi's DAQP has no presolve).
 * Writes d and the plain QP's multipliers (box of d, rows) and the slack count; 0 on
 * success. */
static int elastic_step(int nx, int ng, const double *Hc, double tau, const double *gf,
                        const double *Jr, const double *bu, const double *bl,
                        const double *lbg, const double *ubg, double rho, double c,
                        DAQPSettings *qs, elastic_ws *E, double *d, double *lam,
                        int *qp_iterations, int *n_slacks) {
    DAQPProblem qp;
    DAQPResult qr = {0};
    int k = 0;
    for (int hint = 1; hint >= 0; --hint) {
        k = elastic_qp(nx, ng, Hc, tau, gf, Jr, bu, bl, lbg, ubg, rho, c, hint, E, &qp);
        memset(&qr, 0, sizeof(qr));
        qr.x = E->x; qr.lam = E->lam;
        daqp_quadprog(&qr, &qp, qs);
        *qp_iterations += qr.iter;
        if (qr.exitflag != EXIT_OVERDETERMINED) break;
    }
    int ne = nx + k;
    *n_slacks = k;
    if (qr.exitflag <= 0 || !all_finite(E->x, ne) || !all_finite(E->lam, ne + ng)) return 1;
    memcpy(d, E->x, sizeof(double) * (size_t)nx);
    memcpy(lam, E->lam, sizeof(double) * (size_t)nx);
    memcpy(lam + nx, E->lam + ne, sizeof(double) * (size_t)ng);
    return 0;
}

/* Cholesky of the n x n SPD matrix a (column-major, lower triangle used) in place, then the
 * solve a y = b in place of b; 0 on success, 1 on a pivot that is not positive. */
static int chol_solve(int n, double *a, double *b) {
    for (int j = 0; j < n; ++j) {
        double s = a[j + j * n];
        for (int k = 0; k < j; ++k) s -= a[j + k * n] * a[j + k * n];
        if (!(s > 0.0)) return 1;
        double l = sqrt(s);
        a[j + j * n] = l;
        for (int i = j + 1; i < n; ++i) {
            double t = a[i + j * n];
            for (int k = 0; k < j; ++k) t -= a[i + k * n] * a[j + k * n];
            a[i + j * n] = t / l;
        }
    }
    for (int i = 0; i < n; ++i) { /* L z = b */
        double t = b[i];
        for (int k = 0; k < i; ++k) t -= a[i + k * n] * b[k];
        b[i] = t / a[i + i * n];
    }
    for (int i = n - 1; i >= 0; --i) { /* L^T y = z */
        double t = b[i];
        for (int k = i + 1; k < n; ++k) t -= a[k + i * n] * b[k];
        b[i] = t / a[i + i * n];
    }
    return 0;
}

/* The minimum-norm second-order correction (linesearch.soc_least_squares): d_s solves
 * J_A d_s = -(g(x + d) - target)_A in the damped least-squares sense over the variables
 * strictly inside their bounds at x + d, A the equality rows and the rows whose
 * linearisation glin = g + J d lies within active_tol of a bound; the damping is soc_damping
 * (1 + largest diagonal of the smaller Gram matrix), as linalg.damped_min_norm. Writes the
 * corrected point, clipped to the bounds, into xs; 0 when there is one, 1 when not. The
 * work arrays: ia (ng), jf (nx), A (ng nx), G (min(ng, nx)^2 + nx), r (ng). */
static int soc_point(int nx, int ng, const double *x, const double *d, const double *glin,
                     const double *J, const double *gt, const double *lbx, const double *ubx,
                     const double *lbg, const double *ubg, double tol, double damping,
                     int *ia, int *jf, double *A, double *G, double *r, double *xs) {
    int na = 0, nf = 0;
    for (int i = 0; i < ng; ++i) {
        double gl = glin[i], target;
        if (lbg[i] == ubg[i]) target = lbg[i];
        else if (ubg[i] < INF_BOUND && gl >= ubg[i] - tol) target = ubg[i];
        else if (lbg[i] > -INF_BOUND && gl <= lbg[i] + tol) target = lbg[i];
        else continue;
        r[na] = -(gt[i] - target);
        ia[na++] = i;
    }
    for (int j = 0; j < nx; ++j) {
        double v = x[j] + d[j];
        if (v > lbx[j] + tol && v < ubx[j] - tol) jf[nf++] = j;
    }
    if (na == 0 || nf == 0) return 1;
    for (int c = 0; c < nf; ++c) /* A = J[act, free], na x nf column-major */
        for (int k = 0; k < na; ++k) A[k + c * na] = J[ia[k] + jf[c] * ng];
    int small = na <= nf ? na : nf;
    for (int a = 0; a < small; ++a) /* the smaller Gram matrix, lower triangle */
        for (int b = a; b < small; ++b) {
            double s = 0.0;
            if (na <= nf) for (int c = 0; c < nf; ++c) s += A[b + c * na] * A[a + c * na];
            else for (int k = 0; k < na; ++k) s += A[k + b * na] * A[k + a * na];
            G[b + a * small] = s;
        }
    double dmax = 0.0;
    for (int a = 0; a < small; ++a) dmax = fmax(dmax, G[a + a * small]);
    for (int a = 0; a < small; ++a) G[a + a * small] += damping * (1.0 + dmax);
    memcpy(xs, x, sizeof(double) * (size_t)nx);
    for (int j = 0; j < nx; ++j) xs[j] += d[j];
    if (na <= nf) { /* s = A^T (A A^T + eps I)^-1 r */
        if (chol_solve(na, G, r)) return 1;
        for (int c = 0; c < nf; ++c) {
            double s = 0.0;
            for (int k = 0; k < na; ++k) s += A[k + c * na] * r[k];
            xs[jf[c]] += s;
        }
    } else { /* s = (A^T A + eps I)^-1 A^T r */
        double *atr = G + (size_t)small * (size_t)small; /* G holds small^2 + nx */
        for (int c = 0; c < nf; ++c) {
            double s = 0.0;
            for (int k = 0; k < na; ++k) s += A[k + c * na] * r[k];
            atr[c] = s;
        }
        if (chol_solve(nf, G, atr)) return 1;
        for (int c = 0; c < nf; ++c) xs[jf[c]] += atr[c];
    }
    for (int j = 0; j < nx; ++j) {
        if (!isfinite(xs[j])) return 1;
        xs[j] = fmin(fmax(xs[j], lbx[j]), ubx[j]);
    }
    return 0;
}

#ifndef SBTV_LEAN_KEY
#define SBTV_LEAN_KEY ""
#endif
/* The key it was built with (leankey.py: a hash of this source and of DAQP's headers). */
const char *sbtv_lean_key(void) { return SBTV_LEAN_KEY; }

/* The loop. On convergence the last evaluation is written to out_g (ng), out_gf (nx), out_J
 * (ng x nx, column-major) and out_H (nx x nx, the Hessian of the Lagrangian at the returned
 * multipliers, before convexification), for the verification to reuse; each may be NULL. */
int sbtv_lean_sqp(const lean_problem *P, const lean_settings *S, const double *p,
                  const double *lbx, const double *ubx, const double *lbg, const double *ubg,
                  double *x, double *lam_g, double *lam_x, lean_result *R, double *out_g,
                  double *out_gf, double *out_J, double *out_H) {
    int nx = P->nx, ng = P->ng, status = LEAN_ITER_LIMIT;
    int m = nx + ng, lwork = 64 * (nx > 1 ? nx : 1);
    double lam_f = 1.0;
    call_ws cg, cj, ch, cf;
    memset(R, 0, sizeof(*R));
    int ok = call_init(&P->grad_f, &cg) & call_init(&P->jac_g, &cj)
             & call_init(&P->hess_l, &ch) & call_init(&P->fg, &cf);
    size_t nn = (size_t)nx * (size_t)nx, gn = (size_t)ng * (size_t)nx;
    double *gf = malloc(sizeof(double) * (size_t)nx), *g = malloc(sizeof(double) * (size_t)(ng + 1));
    double *J = malloc(sizeof(double) * (gn + 1)), *Jr = malloc(sizeof(double) * (gn + 1));
    double *H = malloc(sizeof(double) * nn), *V = malloc(sizeof(double) * nn);
    double *w = malloc(sizeof(double) * (size_t)nx), *work = malloc(sizeof(double) * (size_t)lwork);
    double *bu = malloc(sizeof(double) * (size_t)m), *bl = malloc(sizeof(double) * (size_t)m);
    double *d = malloc(sizeof(double) * (size_t)nx), *lam = malloc(sizeof(double) * (size_t)m);
    double *xt = malloc(sizeof(double) * (size_t)nx), *gt = malloc(sizeof(double) * (size_t)(ng + 1));
    double *lam_prev = calloc((size_t)m, sizeof(double));
    int *sense = malloc(sizeof(int) * (size_t)m);
    size_t small = (size_t)(ng < nx ? ng : nx);
    int *ia = malloc(sizeof(int) * (size_t)(ng + 1)), *jf = malloc(sizeof(int) * (size_t)nx);
    double *As = malloc(sizeof(double) * (gn + 1)), *G = malloc(sizeof(double) * (small * small + (size_t)nx));
    double *rs = malloc(sizeof(double) * (size_t)(ng + 1)), *xs = malloc(sizeof(double) * (size_t)nx);
    double *glin = malloc(sizeof(double) * (size_t)(ng + 1));
    double hist_f[MEMORY_MAX], hist_v[MEMORY_MAX];
    int memory = S->nonmonotone < 1 ? 1 : (S->nonmonotone > MEMORY_MAX ? MEMORY_MAX : S->nonmonotone);
    int n_hist = 0, head = 0, retries = 0, infeas_streak = 0;
    double tau = S->tau_min;
    double *Hc = malloc(sizeof(double) * nn);
    size_t ne = (size_t)nx + 2 * (size_t)ng, me = ne + (size_t)ng;
    elastic_ws E = {malloc(sizeof(double) * ne * ne), malloc(sizeof(double) * ne),
                    malloc(sizeof(double) * ((size_t)ng * ne + 1)), malloc(sizeof(double) * me),
                    malloc(sizeof(double) * me), malloc(sizeof(double) * ne),
                    malloc(sizeof(double) * me), malloc(sizeof(int) * me),
                    malloc(sizeof(int) * (2 * (size_t)ng + 1)),
                    malloc(sizeof(int) * (2 * (size_t)ng + 1))};
    double f = 0.0, nu = 1.0, res[3];
    if (!(ok && gf && g && J && Jr && H && V && w && work && bu && bl && d && lam && xt && gt
          && lam_prev && sense && ia && jf && As && G && rs && xs && glin && Hc && E.H && E.f && E.A
          && E.bu && E.bl && E.x && E.lam && E.sense && E.row && E.sign)) {
        status = LEAN_NO_MEMORY;
        goto done;
    }
    DAQPSettings qs;
    daqp_default_settings(&qs);
    qs.primal_tol = S->qp_tol;
    qs.dual_tol = S->qp_tol;
    int have_prev = 0;
    for (int it = 0;; ++it) {
        /* evaluate f, grad f, g, J, H at x (H at the current multipliers) */
        const double *a2[2] = {x, p};
        const double *a4[4] = {x, p, &lam_f, lam_g};
        if (call(&P->grad_f, &cg, a2, 2) || call(&P->jac_g, &cj, a2, 2)
            || call(&P->hess_l, &ch, a4, 4)) { status = LEAN_NOT_FINITE; goto done; }
        R->evaluations += 1;
        densify(P->grad_f.sp[0], cg.out[0], &f);
        densify(P->grad_f.sp[1], cg.out[1], gf);
        densify(P->jac_g.sp[0], cj.out[0], g);
        densify(P->jac_g.sp[1], cj.out[1], J);
        densify(P->hess_l.sp[0], ch.out[0], H); /* upper triangle: mirror */
        for (int c = 0; c < nx; ++c)
            for (int r = c + 1; r < nx; ++r) H[r + c * nx] = H[c + r * nx];
        if (!isfinite(f) || !all_finite(gf, nx) || !all_finite(g, ng) || !all_finite(J, (int)gn)
            || !all_finite(H, (int)nn)) { status = LEAN_NOT_FINITE; goto done; }
        kkt(nx, ng, x, g, gf, J, lam_g, lam_x, lbx, ubx, lbg, ubg, res);
        R->f = f; R->primal = res[0]; R->stationarity = res[1]; R->complementarity = res[2];
        R->iterations = it;
        if (res[0] <= S->tol_primal && res[1] <= S->tol_stationarity
            && res[2] <= S->tol_complementarity) {
            if (out_g) memcpy(out_g, g, sizeof(double) * (size_t)ng);
            if (out_gf) memcpy(out_gf, gf, sizeof(double) * (size_t)nx);
            if (out_J) memcpy(out_J, J, sizeof(double) * gn);
            if (out_H) memcpy(out_H, H, sizeof(double) * nn);
            status = LEAN_CONVERGED; goto done;
        }
        if (it >= S->max_iter) { status = LEAN_ITER_LIMIT; goto done; }
        int e = convexify(P, S, H, V, w, work, lwork);
        if (e) { status = e; goto done; }
        memcpy(Hc, H, sizeof(double) * nn); /* kept for a retry with more damping */
    retry:
        memcpy(H, Hc, sizeof(double) * nn);
        for (int j = 0; j < nx; ++j) H[j + j * nx] += tau; /* Levenberg damping: damping.py */
        /* the QP in DAQP's layout: box on d (the bounds and the step cap), then the rows */
        double xmax = 0.0;
        for (int j = 0; j < nx; ++j) xmax = fmax(xmax, fabs(x[j]));
        double cap = fmax(S->step_cap, S->step_cap_growth * xmax);
        for (int j = 0; j < nx; ++j) {
            bu[j] = fmin(ubx[j] >= INF_BOUND ? DAQP_BIG : ubx[j] - x[j], cap);
            bl[j] = fmax(lbx[j] <= -INF_BOUND ? -DAQP_BIG : lbx[j] - x[j], -cap);
        }
        for (int i = 0; i < ng; ++i) {
            bu[nx + i] = ubg[i] >= INF_BOUND ? DAQP_BIG : ubg[i] - g[i];
            bl[nx + i] = lbg[i] <= -INF_BOUND ? -DAQP_BIG : lbg[i] - g[i];
            for (int j = 0; j < nx; ++j) Jr[(size_t)i * (size_t)nx + (size_t)j] = J[i + j * ng];
        }
        for (int k = 0; k < m; ++k) {
            sense[k] = 0;
            if (k >= nx && lbg[k - nx] == ubg[k - nx]) sense[k] = EQUALITY;
            else if (have_prev && lam_prev[k] != 0.0)
                sense[k] = lam_prev[k] < 0 ? (ACTIVE | LOWER) : ACTIVE;
        }
        DAQPProblem qp = {0};
        qp.n = nx; qp.m = m; qp.ms = nx;
        qp.H = H; qp.f = gf; qp.A = Jr; qp.bupper = bu; qp.blower = bl; qp.sense = sense;
        DAQPResult qr = {0};
        qr.x = d; qr.lam = lam;
        daqp_quadprog(&qr, &qp, &qs);
        R->qp_iterations += qr.iter;
        /* the QP is used if its residuals, recomputed, pass the SQP's acceptance (as
         * QPResult.ok with the inexact SQP's forcing: DAQP has reported a solution of an
         * inconsistent QP, a zero Jacobian row against a nonzero right-hand side) */
        double kmax = fmax(res[0], fmax(res[1], res[2])), qprim, qdual;
        double accept = S->qp_forcing > 0
            ? fmin(S->qp_loose, fmax(S->qp_accept, S->qp_forcing * kmax)) : S->qp_accept;
        int usable = qr.exitflag > 0 && all_finite(d, nx) && all_finite(lam, m);
        if (usable) {
            qp_check(nx, ng, Hc, tau, gf, J, x, lbx, ubx, g, lbg, ubg, cap, d, lam, 0, NULL,
                     NULL, NULL, NULL, 0.0, 0.0, &qprim, &qdual);
            usable = qprim <= accept && qdual <= accept;
        }
        int elastic = 0;
        if (!usable) {
            /* an inconsistent linearisation (or a QP DAQP does not solve): the elastic QP */
            int k = 0;
            double rho = fmax(S->elastic_penalty, nu);
            if (!S->elastic
                || elastic_step(nx, ng, Hc, tau, gf, Jr, bu, bl, lbg, ubg, rho,
                                S->elastic_curvature, &qs, &E, d, lam, &R->qp_iterations,
                                &k)) {
                status = LEAN_QP_FAILED; goto done;
            }
            qp_check(nx, ng, Hc, tau, gf, J, x, lbx, ubx, g, lbg, ubg, cap, d, lam, k, E.row,
                     E.sign, E.x + nx, E.lam + nx, rho, S->elastic_curvature, &qprim, &qdual);
            if (!(qprim <= accept && qdual <= accept)) { status = LEAN_QP_FAILED; goto done; }
            elastic = 1;
            R->elastic_steps += 1;
        }
        memcpy(lam_prev, lam, sizeof(double) * (size_t)m);
        have_prev = !elastic; /* as the Python SQP: an elastic QP seeds no warm start */
        for (int j = 0; j < nx; ++j) /* a multiplier on the step cap is no bound's */
            if ((lam[j] > 0 && ubx[j] >= INF_BOUND) || (lam[j] < 0 && lbx[j] <= -INF_BOUND))
                lam[j] = 0.0;
        /* exact l1 merit: nu >= PENALTY_FACTOR |lam_QP|_inf (after an elastic step nu >=
         * ELASTIC_PENALTY, the elastic QP's own penalty), never lowered */
        if (elastic) nu = fmax(nu, S->elastic_penalty);
        else {
            double lmax = 0.0;
            for (int i = 0; i < ng; ++i) lmax = fmax(lmax, fabs(lam[nx + i]));
            nu = fmax(nu, S->penalty_factor * lmax);
        }
        /* D = grad f^T d - nu (viol(g) - viol(g + J d)): linesearch.directional_derivative;
         * the linearisation g + J d also gives the correction its active rows */
        for (int i = 0; i < ng; ++i) {
            double gl = g[i];
            for (int j = 0; j < nx; ++j) gl += J[i + j * ng] * d[j];
            glin[i] = gl;
        }
        double viol0 = violation(g, lbg, ubg, ng), phi0 = f + nu * viol0;
        double reduction = viol0 - violation(glin, lbg, ubg, ng), dd = -nu * reduction;
        for (int j = 0; j < nx; ++j) dd += gf[j] * d[j];
        /* the nonmonotone reference: this iterate joins the last `memory` ones */
        hist_f[head] = f; hist_v[head] = viol0;
        head = (head + 1) % memory;
        if (n_hist < memory) n_hist += 1;
        double phi_ref = -INFINITY;
        for (int k = 0; k < n_hist; ++k) phi_ref = fmax(phi_ref, hist_f[k] + nu * hist_v[k]);
        double alpha = 1.0, dmax = 0.0;
        for (int j = 0; j < nx; ++j) dmax = fmax(dmax, fabs(d[j]));
        int accepted = 0;
        if (dmax <= 1e-14 * fmax(1.0, xmax)) { /* a zero step: only the multipliers move */
            memcpy(xt, x, sizeof(double) * (size_t)nx);
            accepted = 1;
        }
        while (!accepted && alpha >= S->alpha_min) {
            for (int j = 0; j < nx; ++j)
                xt[j] = fmin(fmax(x[j] + alpha * d[j], lbx[j]), ubx[j]);
            double ft = 0.0;
            const double *at[2] = {xt, p};
            if (call(&P->fg, &cf, at, 2)) { status = LEAN_NOT_FINITE; goto done; }
            densify(P->fg.sp[0], cf.out[0], &ft);
            densify(P->fg.sp[1], cf.out[1], gt);
            if (isfinite(ft) && all_finite(gt, ng)) {
                double phit = ft + nu * violation(gt, lbg, ubg, ng);
                if (phit <= phi_ref + S->armijo * alpha * fmin(dd, 0.0)
                    || (dd > -1e-14 && phit <= phi0 + 1e-14 * fmax(1.0, fabs(phi0)))) {
                    accepted = 1;
                    break;
                }
                if (alpha == 1.0 && S->soc
                    && !soc_point(nx, ng, x, d, glin, J, gt, lbx, ubx, lbg, ubg, S->active_tol,
                                  S->soc_damping, ia, jf, As, G, rs, xs)) {
                    const double *as[2] = {xs, p};
                    if (call(&P->fg, &cf, as, 2)) { status = LEAN_NOT_FINITE; goto done; }
                    double fs = 0.0;
                    densify(P->fg.sp[0], cf.out[0], &fs);
                    densify(P->fg.sp[1], cf.out[1], gt);
                    if (isfinite(fs) && all_finite(gt, ng)
                        && fs + nu * violation(gt, lbg, ubg, ng)
                               <= phi_ref + S->armijo * fmin(dd, 0.0)) {
                        memcpy(xt, xs, sizeof(double) * (size_t)nx);
                        R->soc_steps += 1;
                        accepted = 1;
                        break;
                    }
                }
            }
            alpha *= 0.5;
        }
        if (!accepted) {
            /* as the Python SQP: more curvature (a shorter step) and the same iteration
             * again, STALL_RETRIES times, before handing over */
            if (++retries > S->stall_retries) { status = LEAN_LINE_SEARCH; goto done; }
            tau = fmax(S->tau_min, tau) * S->tau_stall;
            have_prev = 0;
            goto retry;
        }
        retries = 0;
        /* an elastic step that cannot reduce the violation: look further (more damping);
         * INFEASIBLE_STREAK of them in a row hand over (a stationary point of the violation
         * is the Python SQP's to conclude: penalty raises, the feasibility QP) */
        if (elastic && viol0 > S->tol_primal
            && reduction <= S->infeasible_reduction * fmax(1.0, viol0)) {
            infeas_streak += 1;
            tau = fmax(S->tau_min, tau) * S->tau_stall;
        } else infeas_streak = 0;
        if (alpha < 1.0 && S->damp_after_backtrack) tau = fmax(S->tau_min, tau * S->tau_up);
        else tau = tau > S->tau_min ? tau / S->tau_down : 0.0;
        if (infeas_streak >= S->infeasible_streak) { status = LEAN_ELASTIC_STALL; goto done; }
        memcpy(x, xt, sizeof(double) * (size_t)nx);
        for (int j = 0; j < nx; ++j) lam_x[j] += alpha * (lam[j] - lam_x[j]);
        for (int i = 0; i < ng; ++i) lam_g[i] += alpha * (lam[nx + i] - lam_g[i]);
    }
done:
    R->status = status;
    call_free(&cg); call_free(&cj); call_free(&ch); call_free(&cf);
    free(gf); free(g); free(J); free(Jr); free(H); free(V); free(w); free(work); free(bu);
    free(bl); free(d); free(lam); free(xt); free(gt); free(lam_prev); free(sense);
    free(ia); free(jf); free(As); free(G); free(rs); free(xs); free(glin); free(Hc);
    free(E.H); free(E.f); free(E.A); free(E.bu); free(E.bl); free(E.x); free(E.lam);
    free(E.sense); free(E.row); free(E.sign);
    return status;
}
