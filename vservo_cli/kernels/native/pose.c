/* The pose (python.py's fourth section, the paper's section 3.1): DeMenthon's POSIT, Lowe's
 * refinement by Levenberg-Marquardt, its σ, the test of points that fix no pose, and a tracked
 * frame's pose warm-started from the last one, alone or over a run of frames. */
#include "kernels.h"

#include <math.h>
#include <string.h>

/* python.scaled_error then python._sum_of_squares: points in the camera frame, their normalised
 * projections p (N,2) and scaled errors e (N,2); the cost, infinite when a point is not in front. */
static double scaled_error(const double *o_P, const double *xy, int n, const double R[9], const double t[3],
                           const double s[2], double *c_P, double *p, double *e)
{
    double cost = 0.0;
    int in_front = 1;
    for (int i = 0; i < n; i++) {
        const double *P = o_P + 3 * i;
        for (int r = 0; r < 3; r++)
            c_P[3 * i + r] = P[0] * R[3 * r] + P[1] * R[3 * r + 1] + P[2] * R[3 * r + 2] + t[r];
        double z = c_P[3 * i + 2];
        if (!(z > 0))
            in_front = 0;
        for (int k = 0; k < 2; k++) {
            p[2 * i + k] = c_P[3 * i + k] / z;
            e[2 * i + k] = (p[2 * i + k] - xy[2 * i + k]) * s[k];
            cost += e[2 * i + k] * e[2 * i + k];
        }
    }
    return in_front ? cost : INFINITY;
}

/* python.pose_jacobian: rows 0..n-1 are the points' x rows, rows n..2n-1 their y rows (2n x 6). */
static void jacobian(const double *c_P, const double *p, int n, const double s[2], double *J)
{
    for (int i = 0; i < n; i++) {
        double iz = 1.0 / c_P[3 * i + 2], x = p[2 * i], y = p[2 * i + 1], xy = x * y;
        double *a = J + 6 * i, *b = J + 6 * (n + i);
        a[0] = iz * s[0], a[1] = 0.0, a[2] = -x * iz * s[0];
        a[3] = -xy * s[0], a[4] = (1 + x * x) * s[0], a[5] = -y * s[0];
        b[0] = 0.0, b[1] = iz * s[1], b[2] = -y * iz * s[1];
        b[3] = (-1 - y * y) * s[1], b[4] = xy * s[1], b[5] = x * s[1];
    }
}

/* JᵀJ (6x6) and, with e given, the gradient Jᵀe in the order (x rows, then y rows). */
static void normal_equations(const double *J, const double *e, int n, double JtJ[36], double g[6])
{
    memset(JtJ, 0, 36 * sizeof(double));
    if (g)
        memset(g, 0, 6 * sizeof(double));
    for (int r = 0; r < 2 * n; r++) {
        const double *row = J + 6 * r;
        for (int i = 0; i < 6; i++) {
            for (int j = 0; j < 6; j++)
                JtJ[6 * i + j] += row[i] * row[j];
            if (g)
                g[i] += row[i] * (r < n ? e[2 * r] : e[2 * (r - n) + 1]);
        }
    }
}

/* Lowe's refinement on plain arrays (python._lm_iterations): o_P (n,3), xy (n,2), M the start
 * (4x4); work holds 28 n doubles; out takes the refined c_M_o (4x4) then JᵀJ at it (6x6). */
static void refine_core(const double *o_P, const double *xy, int n, const double *M, double px, double py,
                        long max_iterations, double gain_tol, double *work, double *out, double *cost_out,
                        long *it_out, int *converged_out)
{
    double *c_P = work, *p = c_P + 3 * n, *e = p + 2 * n, *e_new = e + 2 * n, *J = e_new + 2 * n;
    double *c_P_new = J + 12 * n, *p_new = c_P_new + 3 * n;
    double s[2] = {px, py};
    double R[9] = {M[0], M[1], M[2], M[4], M[5], M[6], M[8], M[9], M[10]}, t[3] = {M[3], M[7], M[11]};
    double cost = scaled_error(o_P, xy, n, R, t, s, c_P, p, e);
    jacobian(c_P, p, n, s, J);
    double mu = 1e-9, JtJ[36], g[6];
    int converged = 0;
    long it = 0;
    while (it < max_iterations && isfinite(cost)) {
        it++;
        normal_equations(J, e, n, JtJ, g);
        double new_cost = INFINITY, step[6], R_new[9], t_new[3];
        while (mu <= 1e12) {
            double A[36];
            memcpy(A, JtJ, sizeof A);
            for (int i = 0; i < 6; i++) {
                A[7 * i] = JtJ[7 * i] + mu * (JtJ[7 * i] + 1e-12);
                step[i] = -g[i];
            }
            if (solve(A, step, 6) < 0) {
                mu *= 10.0;
                continue;
            }
            double dR[9];
            rotation(step + 3, dR);
            for (int i = 0; i < 3; i++) {
                for (int j = 0; j < 3; j++)
                    R_new[3 * i + j] = dR[3 * i] * R[j] + dR[3 * i + 1] * R[3 + j] + dR[3 * i + 2] * R[6 + j];
                t_new[i] = dR[3 * i] * t[0] + dR[3 * i + 1] * t[1] + dR[3 * i + 2] * t[2] + step[i];
            }
            new_cost = scaled_error(o_P, xy, n, R_new, t_new, s, c_P_new, p_new, e_new);
            if (new_cost <= cost)
                break;
            mu *= 10.0;
        }
        if (!(new_cost <= cost)) { /* no step lowers the cost: at the minimum to working precision */
            converged = 1;
            break;
        }
        double step2 = 0.0, t2 = t[0] * t[0] + t[1] * t[1] + t[2] * t[2];
        for (int i = 0; i < 6; i++)
            step2 += step[i] * step[i];
        int done = cost - new_cost <= gain_tol * cost || new_cost <= 1e-24 * n || step2 <= 1e-30 * (1.0 + t2);
        memcpy(R, R_new, sizeof R);
        memcpy(t, t_new, sizeof t);
        memcpy(e, e_new, sizeof(double) * 2 * n);
        memcpy(c_P, c_P_new, sizeof(double) * 3 * n);
        memcpy(p, p_new, sizeof(double) * 2 * n);
        cost = new_cost;
        jacobian(c_P, p, n, s, J);
        mu = mu / 10.0 > 1e-12 ? mu / 10.0 : 1e-12;
        if (done) {
            converged = 1;
            break;
        }
    }
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            out[4 * i + j] = R[3 * i + j];
        out[4 * i + 3] = t[i];
    }
    out[12] = out[13] = out[14] = 0.0;
    out[15] = 1.0;
    normal_equations(J, NULL, n, out + 16, NULL);
    *cost_out = cost, *it_out = it, *converged_out = converged;
}


/* ------------------------------------------------------------------------------------------ */
/* DeMenthon's POSIT (python.posit) */

/* python.reprojection_cost on plain arrays: the sum of squared errors (px = py = 1), inf when a
 * point is behind */
static double posit_cost(const double *o_P, const double *xy, int n, const double M[16], double *work)
{
    double R[9] = {M[0], M[1], M[2], M[4], M[5], M[6], M[8], M[9], M[10]}, t[3] = {M[3], M[7], M[11]};
    double s[2] = {1.0, 1.0};
    return scaled_error(o_P, xy, n, R, t, s, work, work + 3 * n, work + 5 * n);
}

/* python._posit_pose: c_M_o (row-major 4x4) from the scaled vectors I, J and the image (x0, y0) of
 * the reference point o_P0 */
static void posit_pose(const double I[3], const double J[3], double x0, double y0, const double o_P0[3],
                       double M[16])
{
    double nI = sqrt(I[0] * I[0] + I[1] * I[1] + I[2] * I[2]), nJ = sqrt(J[0] * J[0] + J[1] * J[1] + J[2] * J[2]);
    double i[3] = {I[0] / nI, I[1] / nI, I[2] / nI};
    double Ji = J[0] * i[0] + J[1] * i[1] + J[2] * i[2];
    double j[3] = {J[0] - Ji * i[0], J[1] - Ji * i[1], J[2] - Ji * i[2]};
    double nj = sqrt(j[0] * j[0] + j[1] * j[1] + j[2] * j[2]);
    for (int k = 0; k < 3; k++)
        j[k] /= nj;
    double k3[3] = {i[1] * j[2] - i[2] * j[1], i[2] * j[0] - i[0] * j[2], i[0] * j[1] - i[1] * j[0]};
    const double *rows[3] = {i, j, k3};
    double Z0 = 2.0 / (nI + nJ), c[3] = {x0, y0, 1.0};
    for (int r = 0; r < 3; r++) {
        for (int k = 0; k < 3; k++)
            M[4 * r + k] = rows[r][k];
        M[4 * r + 3] = Z0 * c[r] - (rows[r][0] * o_P0[0] + rows[r][1] * o_P0[1] + rows[r][2] * o_P0[2]);
    }
    M[12] = M[13] = M[14] = 0.0;
    M[15] = 1.0;
}

/* the principal square root of a + ib (np.sqrt of a complex) */
static void complex_sqrt(double a, double b, double *re, double *im)
{
    double r = hypot(a, b);
    if (r == 0.0) {
        *re = 0.0, *im = b;
    } else if (a >= 0.0) {
        *re = sqrt(0.5 * (r + a));
        *im = b / (2.0 * *re);
    } else {
        *im = copysign(sqrt(0.5 * (r - a)), b);
        *re = b / (2.0 * *im);
    }
}

/* python.posit's poses(eps): the poses of the (one or two) solutions (I, J) at eps, those finite
 * and with I × J ≠ 0; returns how many (≤ 2) went into M (2 x 16) */
static int posit_poses(const double *o_P, const double *xy, int n, const double *B, const double *normal, int rank,
                       const double *eps, double *M)
{
    int m = n - 1, count = 0;
    double x0 = xy[0], y0 = xy[1], I0[3] = {0}, J0[3] = {0};
    for (int r = 0; r < 3; r++)
        for (int k = 0; k < m; k++) {
            I0[r] += B[m * r + k] * (xy[2 * (k + 1)] * (1 + eps[k]) - x0);
            J0[r] += B[m * r + k] * (xy[2 * (k + 1) + 1] * (1 + eps[k]) - y0);
        }
    double I[2][3], J[2][3];
    int solutions = 1;
    memcpy(I[0], I0, sizeof I0);
    memcpy(J[0], J0, sizeof J0);
    if (rank == 2) { /* I = I0 + λn, J = J0 + μn with I·J = 0, |I| = |J|: (λ + iμ)² = |J0|² − |I0|² − 2i I0·J0 */
        double II = I0[0] * I0[0] + I0[1] * I0[1] + I0[2] * I0[2], JJ = J0[0] * J0[0] + J0[1] * J0[1] + J0[2] * J0[2];
        double IJ = I0[0] * J0[0] + I0[1] * J0[1] + I0[2] * J0[2], re, im;
        complex_sqrt(JJ - II, -2.0 * IJ, &re, &im);
        for (int k = 0; k < 3; k++) {
            I[0][k] = I0[k] + re * normal[k], J[0][k] = J0[k] + im * normal[k];
            I[1][k] = I0[k] - re * normal[k], J[1][k] = J0[k] - im * normal[k];
        }
        solutions = 2;
    }
    for (int s = 0; s < solutions; s++) {
        int finite = 1;
        for (int k = 0; k < 3; k++)
            finite &= isfinite(I[s][k]) && isfinite(J[s][k]);
        if (!finite)
            continue;
        double *a = I[s], *b = J[s];
        double x[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
        if (x[0] == 0.0 && x[1] == 0.0 && x[2] == 0.0)
            continue;
        posit_pose(a, b, x0, y0, o_P, M + 16 * count++);
    }
    return count;
}

/* python.posit on plain arrays: from the scaled orthographic pose of each first solution, that pose
 * and the best iterate of POSIT from it, into out (4 x 16 doubles); returns how many went in.
 * A = o_P[1:] − o_P[0] (n−1, 3), B its pseudo-inverse of the rank (3, n−1), normal the plane's (the
 * third right singular vector); work holds 10 n doubles. */
static int posit_core(const double *o_P, const double *xy, int n, const double *A, const double *B,
                      const double *normal, int rank, long iterations, double *work, double *out)
{
    double *cost_work = work, *eps = work + 7 * n, *new_eps = eps + n;
    int m = n - 1, count = 0;
    double first[32];
    for (int k = 0; k < m; k++)
        eps[k] = 0.0;
    int starts = posit_poses(o_P, xy, n, B, normal, rank, eps, first);
    for (int s = 0; s < starts; s++) {
        double M[16], best[16], scored[32];
        memcpy(M, first + 16 * s, sizeof M);
        memcpy(out + 16 * count++, M, sizeof M); /* the scaled orthographic pose itself */
        memcpy(best, M, sizeof M);
        double best_cost = posit_cost(o_P, xy, n, M, cost_work);
        for (int k = 0; k < m; k++)
            eps[k] = 0.0;
        for (long it = 0; it < iterations; it++) {
            double kz[3] = {M[8], M[9], M[10]};
            double Z0 = M[11] + (kz[0] * o_P[0] + kz[1] * o_P[1] + kz[2] * o_P[2]);
            if (!(Z0 > 0))
                break;
            for (int k = 0; k < m; k++)
                new_eps[k] = (A[3 * k] * kz[0] + A[3 * k + 1] * kz[1] + A[3 * k + 2] * kz[2]) / Z0;
            int found = posit_poses(o_P, xy, n, B, normal, rank, new_eps, scored);
            if (!found)
                break;
            int pick = 0; /* min((cost, index, pose)): the first of the least cost */
            double cost = posit_cost(o_P, xy, n, scored, cost_work);
            for (int c = 1; c < found; c++) {
                double other = posit_cost(o_P, xy, n, scored + 16 * c, cost_work);
                if (other < cost)
                    cost = other, pick = c;
            }
            memcpy(M, scored + 16 * pick, sizeof M);
            if (cost < best_cost) {
                memcpy(best, M, sizeof M);
                best_cost = cost;
            }
            double change = 0.0;
            int nan = 0;
            for (int k = 0; k < m; k++) {
                double a = fabs(new_eps[k] - eps[k]);
                if (isnan(a))
                    nan = 1;
                else if (a > change)
                    change = a;
                eps[k] = new_eps[k];
            }
            if (!nan && change < 1e-9) /* LM finishes the job */
                break;
        }
        memcpy(out + 16 * count++, best, sizeof best);
    }
    return count;
}

/* python.pose_std on plain arrays: out (6,) the σ of (t, θu); 0 when there are too few
 * points or JᵀJ is singular. */
static int pose_std_core(const double *M, const double *JtJ, double cost, long n, double *out)
{
    long dof = 2 * n - 6;
    double cov[36];
    if (dof <= 0 || inverse6(JtJ, cov) < 0)
        return 0;
    double R[9] = {M[0], M[1], M[2], M[4], M[5], M[6], M[8], M[9], M[10]}, w[3], L[9];
    thetau(R, w);
    L_omega(w, L);
    /* G = [[I, -[t]x], [0, L_ω]] (python.pose_parameters_map) */
    double G[36] = {0};
    double tx = M[3], ty = M[7], tz = M[11];
    double S[9] = {0.0, tz, -ty, -tz, 0.0, tx, ty, -tx, 0.0}; /* -[t]x */
    for (int i = 0; i < 3; i++) {
        G[7 * i] = 1.0;
        for (int j = 0; j < 3; j++) {
            G[6 * i + 3 + j] = S[3 * i + j];
            G[6 * (3 + i) + 3 + j] = L[3 * i + j];
        }
    }
    double scale = cost / (double)dof;
    for (int i = 0; i < 36; i++)
        cov[i] *= scale;
    for (int i = 0; i < 6; i++) {
        double v = 0.0;
        for (int a = 0; a < 6; a++) {
            double Gc = 0.0;
            for (int b = 0; b < 6; b++)
                Gc += cov[6 * a + b] * G[6 * i + b];
            v += G[6 * i + a] * Gc;
        }
        out[i] = isnan(v) ? v : sqrt(v > 0.0 ? v : 0.0); /* np.clip keeps a NaN */
    }
    return 1;
}

/* python.degenerate on plain arrays: P (n, dim) fixes no pose (a coordinate not finite, or
 * the points on a line: the centred Gram matrix's minors negligible). */
static int degenerate_core(const double *P, Py_ssize_t n, int dim, double tol)
{
    for (Py_ssize_t i = 0; i < n * dim; i++)
        if (!isfinite(P[i]))
            return 1;
    double mean[3] = {0}, G[9] = {0};
    for (Py_ssize_t i = 0; i < n; i++)
        for (int k = 0; k < dim; k++)
            mean[k] += P[dim * i + k];
    for (int k = 0; k < dim; k++)
        mean[k] /= (double)n;
    for (Py_ssize_t i = 0; i < n; i++)
        for (int a = 0; a < dim; a++)
            for (int b = 0; b < dim; b++)
                G[3 * a + b] += (P[dim * i + a] - mean[a]) * (P[dim * i + b] - mean[b]);
    double tr = 0.0, GG = 0.0;
    for (int a = 0; a < dim; a++) {
        tr += G[4 * a];
        for (int b = 0; b < dim; b++)
            GG += G[3 * a + b] * G[3 * a + b];
    }
    double minors = 0.5 * (tr * tr - GG);
    return !(minors > tol * tol * tr * tr);
}

/* ------------------------------------------------------------------------------------------ */
/* A tracked frame's pose, warm-started (python.pose_warm, python.warm_run) */

enum { WARM_OK, WARM_TOO_FEW, WARM_DEGENERATE, WARM_RESTART };
enum { WARM_RUN_SIZE = 25 }; /* a frame of warm_run's out: c_M_o (16), σ (6), cost, iterations, code */

/* python.pose_warm on one frame: the input checks, the pixels undistorted into out + 58, Lowe's
 * refinement from `previous` into out (c_M_o 16, JᵀJ 36) and, when it ends under restart_rms, the
 * σ into out + 52; work holds 28 n doubles (unused for fewer than four points) */
static int warm_core(const double *o_P, const double *uv, int n, const double *cam, const double *previous,
                     double rank_tol, double restart_rms, int with_std, double *out, double *work, double *cost,
                     long *it, int *converged, int *std_ok)
{
    if (n < 4)
        return WARM_TOO_FEW;
    if (degenerate_core(o_P, n, 3, rank_tol) || degenerate_core(uv, n, 2, rank_tol))
        return WARM_DEGENERATE;
    normalize_core(uv, n, cam, 20, out + 58, work);
    refine_core(o_P, out + 58, n, previous, cam[5], cam[6], 100, 1e-6, work, out, cost, it, converged);
    int code = isfinite(*cost) && sqrt(*cost / n) <= restart_rms ? WARM_OK : WARM_RESTART;
    if (code == WARM_OK && with_std)
        *std_ok = pose_std_core(out, out + 16, *cost, n, out + 52);
    return code;
}

/* python.warm_run on plain arrays: python.pose_warm frame after frame (frame k's points are rows
 * ends[k-1] to ends[k] of o_P and uv), each from the last pose that held (the first from
 * `previous`), stopping before a frame whose warm start ends above restart_rms (code 3: from
 * scratch, in Python). out: WARM_RUN_SIZE a frame, c_M_o (16), σ (6, NaN where none), cost,
 * iterations, code; work holds 30 widest + 58 doubles, widest the most points a frame has. Returns
 * how many frames were done. */
static Py_ssize_t warm_run_core(const double *o_P, const double *uv, const double *ends, Py_ssize_t frames,
                                const double *cam, const double *first, double rank_tol, double restart_rms,
                                int with_std, long widest, double *work, double *out)
{
    double *warm = work + (size_t)widest * 28, previous[16];
    memcpy(previous, first, sizeof previous);
    Py_ssize_t done = 0, start = 0;
    for (; done < frames; done++) {
        Py_ssize_t end = (Py_ssize_t)ends[done];
        double *o = out + WARM_RUN_SIZE * done, cost = INFINITY;
        long it = 0;
        int converged = 0, std_ok = 0;
        int code = warm_core(o_P + 3 * start, uv + 2 * start, (int)(end - start), cam, previous, rank_tol,
                             restart_rms, with_std, warm, work, &cost, &it, &converged, &std_ok);
        if (code == WARM_RESTART)
            break;
        start = end;
        for (int i = 0; i < 22; i++)
            o[i] = NAN;
        if (code == WARM_OK) {
            memcpy(o, warm, 16 * sizeof(double));
            memcpy(previous, warm, 16 * sizeof(double));
            if (std_ok)
                memcpy(o + 16, warm + 52, 6 * sizeof(double));
        }
        o[22] = cost, o[23] = (double)it, o[24] = code;
    }
    return done;
}

/* Whether the frames' ends rise, whole numbers, from 0 to at most m; *widest the most points a
 * frame has */
static int ends_rise(const double *ends, Py_ssize_t frames, Py_ssize_t m, long *widest)
{
    int bad = 0;
    *widest = 0;
    for (Py_ssize_t k = 0, start = 0; !bad && k < frames; k++) {
        double end = ends[k];
        bad = !(end >= start && end <= m && end == floor(end));
        *widest = end - start > *widest ? (long)(end - start) : *widest;
        start = (Py_ssize_t)end;
    }
    return !bad;
}

/* ------------------------------------------------------------------------------------------ */
/* The wrappers */

static PyObject *k_posit(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* posit(o_P, xy, A, B, normal, rank, iterations, out) -> count: the starts and POSIT's best
     * iterate from each into out (4, 4, 4) */
    Call c;
    Doubles o_P, xy, A, B, normal, out;
    long rank, iterations;
    if (!(call_begin(&c, "posit", args, nargs, 8) && arg_doubles(&c, 0, "o_P", &o_P) && arg_doubles(&c, 1, "xy", &xy)
          && arg_doubles(&c, 2, "A", &A) && arg_doubles(&c, 3, "B", &B) && arg_doubles(&c, 4, "normal", &normal)
          && arg_doubles_out(&c, 7, "out", &out) && arg_long(&c, 5, &rank) && arg_long(&c, 6, &iterations)))
        return call_end(&c, NULL);
    int n = (int)(o_P.n / 3);
    if (!arg_sizes(&c,
                   n >= 2 && n <= 100000 && o_P.n == 3 * n && xy.n == 2 * n && A.n == 3 * (n - 1) && B.n == 3 * (n - 1)
                       && normal.n == 3 && out.n == 64 && (rank == 2 || rank == 3),
                   "o_P (N,3), xy (N,2), A (N-1,3), B (3,N-1), normal (3,), rank 2 or 3, out (4,4,4)"))
        return call_end(&c, NULL);
    double *work = call_work(&c, sizeof(double) * (size_t)n * 10);
    if (!work)
        return call_end(&c, NULL);
    int count = posit_core(o_P.data, xy.data, n, A.data, B.data, normal.data, (int)rank, iterations, work, out.data);
    return call_end(&c, PyLong_FromLong(count));
}

static PyObject *k_refine_lm(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* refine_lm(o_P, xy, c_M_o, px, py, max_iterations, gain_tol, out) -> (cost, iterations, converged)
     * out: 16 + 36 doubles, the refined c_M_o (4x4) and JᵀJ at it */
    Call c;
    Doubles o_P, xy, M, out;
    double px, py, gain_tol;
    long max_iterations;
    if (!(call_begin(&c, "refine_lm", args, nargs, 8) && arg_doubles(&c, 0, "o_P", &o_P)
          && arg_doubles(&c, 1, "xy", &xy) && arg_doubles(&c, 2, "c_M_o", &M) && arg_doubles_out(&c, 7, "out", &out)
          && arg_double(&c, 3, &px) && arg_double(&c, 4, &py) && arg_long(&c, 5, &max_iterations)
          && arg_double(&c, 6, &gain_tol)))
        return call_end(&c, NULL);
    int n = (int)(o_P.n / 3);
    if (!arg_sizes(&c, xy.n == 2 * n && M.n == 16 && out.n == 52 && n >= 1 && n <= 100000,
                   "o_P (N,3), xy (N,2), c_M_o (4,4), out (52,)"))
        return call_end(&c, NULL);
    double *work = call_work(&c, sizeof(double) * (size_t)n * 28);
    if (!work)
        return call_end(&c, NULL);
    double cost;
    long it;
    int converged;
    refine_core(o_P.data, xy.data, n, M.data, px, py, max_iterations, gain_tol, work, out.data, &cost, &it, &converged);
    return call_end(&c, Py_BuildValue("dlO", cost, it, converged ? Py_True : Py_False));
}

static PyObject *k_pose_std(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* pose_std(c_M_o, JtJ, cost, n, out) -> bool: out (6,) the σ of (t, θu); False when there are
     * too few points or JᵀJ is singular */
    Call c;
    Doubles M, JtJ, out;
    double cost;
    long n;
    if (!(call_begin(&c, "pose_std", args, nargs, 5) && arg_doubles(&c, 0, "c_M_o", &M)
          && arg_doubles(&c, 1, "JtJ", &JtJ) && arg_doubles_out(&c, 4, "out", &out) && arg_double(&c, 2, &cost)
          && arg_long(&c, 3, &n)
          && arg_sizes(&c, M.n == 16 && JtJ.n == 36 && out.n == 6, "c_M_o (4,4), JtJ (6,6), out (6,)")))
        return call_end(&c, NULL);
    int ok = pose_std_core(M.data, JtJ.data, cost, n, out.data);
    return call_end(&c, PyBool_FromLong(ok));
}

static PyObject *k_degenerate(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* degenerate(P, dim, tol) -> bool, P (N, dim) */
    Call c;
    Doubles P;
    long dim;
    double tol;
    if (!(call_begin(&c, "degenerate", args, nargs, 3) && arg_doubles(&c, 0, "P", &P) && arg_long(&c, 1, &dim)
          && arg_double(&c, 2, &tol) && arg_sizes(&c, dim >= 1 && dim <= 3 && P.n % dim == 0, "P (N, dim), dim 1..3")))
        return call_end(&c, NULL);
    int bad = degenerate_core(P.data, P.n / dim, (int)dim, tol);
    return call_end(&c, PyBool_FromLong(bad));
}

static PyObject *k_pose_warm(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* pose_warm(o_P, uv, camera, previous, rank_tol, restart_rms, with_std, out)
     *   -> (code, cost, iterations, converged, std_ok)
     * out: c_M_o (16), JᵀJ (36), σ (6), xy (2N). code: 0 the warm start holds, 1 too few points,
     * 2 degenerate points, 3 it ended above restart_rms (out has it and xy). */
    Call c;
    Doubles o_P, uv, cam, previous, out;
    double rank_tol, restart_rms;
    int with_std;
    if (!(call_begin(&c, "pose_warm", args, nargs, 8) && arg_doubles(&c, 0, "o_P", &o_P)
          && arg_doubles(&c, 1, "uv", &uv) && arg_doubles(&c, 2, "camera", &cam)
          && arg_doubles(&c, 3, "previous", &previous) && arg_doubles_out(&c, 7, "out", &out)
          && arg_double(&c, 4, &rank_tol) && arg_double(&c, 5, &restart_rms) && arg_bool(&c, 6, &with_std)))
        return call_end(&c, NULL);
    int n = (int)(o_P.n / 3);
    if (!arg_sizes(&c,
                   o_P.n == 3 * n && uv.n == 2 * n && cam.n == CAMERA_SIZE && previous.n == 16
                       && out.n == 58 + 2 * n && n <= 100000,
                   "o_P (N,3), uv (N,2), camera (19,), previous (4,4), out (58 + 2N,)"))
        return call_end(&c, NULL);
    double *work = n >= 4 ? call_work(&c, sizeof(double) * (size_t)n * 28) : NULL;
    if (n >= 4 && !work)
        return call_end(&c, NULL);
    double cost = INFINITY;
    long it = 0;
    int converged = 0, std_ok = 0;
    int code = warm_core(o_P.data, uv.data, n, cam.data, previous.data, rank_tol, restart_rms, with_std, out.data, work,
                         &cost, &it, &converged, &std_ok);
    return call_end(&c, Py_BuildValue("idlOO", code, cost, it, converged ? Py_True : Py_False,
                                      std_ok ? Py_True : Py_False));
}

static PyObject *k_warm_run(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* warm_run(o_P, uv, ends, camera, previous, rank_tol, restart_rms, with_std, out) -> done;
     * out (F, WARM_RUN_SIZE) */
    Call c;
    Doubles o_P, uv, ends, cam, previous, out;
    double rank_tol, restart_rms;
    int with_std;
    if (!(call_begin(&c, "warm_run", args, nargs, 9) && arg_doubles(&c, 0, "o_P", &o_P)
          && arg_doubles(&c, 1, "uv", &uv) && arg_doubles(&c, 2, "ends", &ends) && arg_doubles(&c, 3, "camera", &cam)
          && arg_doubles(&c, 4, "previous", &previous) && arg_doubles_out(&c, 8, "out", &out)
          && arg_double(&c, 5, &rank_tol) && arg_double(&c, 6, &restart_rms) && arg_bool(&c, 7, &with_std)))
        return call_end(&c, NULL);
    Py_ssize_t m = o_P.n / 3, frames = ends.n;
    long widest = 0;
    if (!arg_sizes(&c,
                   o_P.n == 3 * m && uv.n == 2 * m && cam.n == CAMERA_SIZE && previous.n == 16
                       && out.n == WARM_RUN_SIZE * frames && ends_rise(ends.data, frames, m, &widest)
                       && widest <= 100000,
                   "o_P (M,3), uv (M,2), ends (F,) rising to M, camera (19,), previous (4,4), out (F, WARM_RUN_SIZE)"))
        return call_end(&c, NULL);
    double *work = call_work(&c, sizeof(double) * ((size_t)widest * 30 + 58));
    if (!work)
        return call_end(&c, NULL);
    Py_ssize_t done = warm_run_core(o_P.data, uv.data, ends.data, frames, cam.data, previous.data, rank_tol,
                                    restart_rms, with_std, widest, work, out.data);
    return call_end(&c, PyLong_FromSsize_t(done));
}
