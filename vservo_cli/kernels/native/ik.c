/* The inverse geometric model (python.py's sixth and seventh sections), eq. (30): in closed form
 * for the built-in arms, every branch of gantry6's and rov-arm6's, and the branches moved into the
 * joint limits, nearest a reference first; for any serial chain, one start of the damped least
 * squares on SE(3). */
#include "kernels.h"

#include <math.h>
#include <string.h>

static double py_mod(double a, double m) /* Python's a % m for m > 0 */
{
    double r = fmod(a, m);
    if (r != 0.0) {
        if (r < 0)
            r += m;
    } else {
        r = 0.0;
    }
    return r;
}

static double wrap(double a) { return py_mod(a + M_PI, 2 * M_PI) - M_PI; }

/* python.ik_gantry6 of m_M_e (M, 4x4): every branch into out (rows of 6), q4 kept at q4_near where
 * given (has_near), or at 0, at the wrist's singularity; returns how many, *singular whether the
 * pose is near a singularity */
static int ik_gantry6_core(const double *M, int has_near, double q4_near, double *out, int *singular)
{
    double xyz[3];
    for (int i = 0; i < 3; i++)
        xyz[i] = M[4 * i + 3] + 0.07 * M[4 * i + 2];
    double c5 = M[10] < -1.0 ? -1.0 : (M[10] > 1.0 ? 1.0 : M[10]);
    double r = 1.0 - c5 * c5;
    double s5 = sqrt(r > 0.0 ? r : 0.0);
    int count = 0;
    if (s5 < 1e-9) {
        double total = atan2(M[4], M[0]);
        double q4 = has_near ? q4_near : 0.0;
        double splits[3][2] = {{q4, wrap(total - q4)}, {wrap(total), 0.0}, {0.0, wrap(total)}};
        for (int k = 0; k < 3; k++) {
            double *q = out + 6 * count++;
            q[0] = xyz[0], q[1] = xyz[1], q[2] = xyz[2];
            q[3] = splits[k][0], q[4] = acos(c5), q[5] = splits[k][1];
        }
        *singular = 1;
    } else {
        double signs[2] = {s5, -s5};
        for (int k = 0; k < 2; k++) {
            double s = signs[k], *q = out + 6 * count++;
            q[0] = xyz[0], q[1] = xyz[1], q[2] = xyz[2];
            q[3] = atan2(M[2] / s, -M[6] / s);
            q[4] = atan2(s, c5);
            q[5] = atan2(M[8] / s, M[9] / s);
        }
        *singular = s5 < 1e-3;
    }
    return count;
}

static double clip1(double x) { return x < -1.0 ? -1.0 : (x > 1.0 ? 1.0 : x); }

/* python.ik_rov_arm6 of m_M_e (M, 4x4): every branch into out (rows of 6), q4 kept at q4_near
 * where given (has_near), or at 0, at the wrist's singularity; returns how many, *singular whether
 * the pose is near a singularity */
static int ik_rov_arm6_core(const double *M, int has_near, double q4_near, double *out, int *singular)
{
    const double d1 = 0.2, a2 = 0.5, a3 = 0.45, d6 = 0.1, SING = 1e-3;
    double R[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            R[i][j] = M[4 * i + j];
    double wx = M[3] - d6 * R[0][0], wy = M[7] - d6 * R[1][0], wz = M[11] - d6 * R[2][0];
    int count = 0;
    *singular = 0;
    double rho = sqrt(wx * wx + wy * wy);
    *singular |= rho < 1e-4;
    for (int sh = 0; sh < 2; sh++) {
        double shoulder = sh == 0 ? 1.0 : -1.0;
        double q1 = rho > 1e-12 ? atan2(shoulder * wy, shoulder * wx) : 0.0;
        double X = shoulder * rho, Z = d1 - wz;
        double c3 = (X * X + Z * Z - a2 * a2 - a3 * a3) / (2 * a2 * a3);
        if (fabs(c3) > 1.0 + 1e-12)
            continue;
        c3 = clip1(c3);
        double r3 = 1 - c3 * c3;
        double s3_abs = sqrt(r3 > 0.0 ? r3 : 0.0);
        *singular |= s3_abs < SING;
        double c1 = cos(q1), s1 = sin(q1);
        double s3s[2] = {s3_abs, -s3_abs};
        int n3 = s3_abs > 0 ? 2 : 1;
        if (n3 == 1)
            s3s[0] = 0.0;
        for (int e3 = 0; e3 < n3; e3++) {
            double s3 = s3s[e3];
            double q3 = atan2(s3, c3);
            double q2 = atan2(Z, X) - atan2(a3 * s3, a2 + a3 * c3);
            double ca = cos(q2 + q3), sa = sin(q2 + q3);
            double r0[3] = {c1 * ca, s1 * ca, -sa}, r1[3] = {-s1, c1, 0.0}, r2[3] = {c1 * sa, s1 * sa, ca};
#define MM(row, j) ((row)[0] * R[0][j] + (row)[1] * R[1][j] + (row)[2] * R[2][j])
            double c5 = clip1(MM(r0, 0));
            double r5 = 1 - c5 * c5;
            double s5_abs = sqrt(r5 > 0.0 ? r5 : 0.0);
            *singular |= s5_abs < SING;
            if (s5_abs < 1e-9) {
                double q4 = has_near ? q4_near : 0.0;
                double *q = out + 6 * count++;
                q[0] = q1, q[1] = q2, q[2] = q3, q[3] = q4, q[4] = acos(c5);
                q[5] = atan2(MM(r2, 1), MM(r1, 1)) - q4;
                continue;
            }
            double m10 = MM(r1, 0), m20 = MM(r2, 0), m01 = MM(r0, 1), m02 = MM(r0, 2);
#undef MM
            double s5s[2] = {s5_abs, -s5_abs};
            for (int e5 = 0; e5 < 2; e5++) {
                double s5 = s5s[e5], *q = out + 6 * count++;
                q[0] = q1, q[1] = q2, q[2] = q3;
                q[3] = atan2(m10 / s5, -m20 / s5);
                q[4] = atan2(s5, c5);
                q[5] = atan2(m01 / s5, m02 / s5);
            }
        }
    }
    for (int i = 0; i < 6 * count; i++)
        out[i] = py_mod(out[i] + M_PI, 2 * M_PI) - M_PI;
    return count;
}

/* python.ik_select on plain arrays: the k rows of Q (k x nq, k <= 64) moved into the limits in
 * place (a revolute joint by a turn where that helps), those within them into order, nearest ref
 * first; returns how many */
static int ik_select_core(double *Q, int k, Py_ssize_t nq, const double *lo, const double *up, const double *turn,
                          const double *ref, Py_ssize_t order[64])
{
    int kept = 0;
    double dist[64];
    for (int r = 0; r < k; r++) {
        double *q = Q + r * nq, ss = 0.0;
        int inside = 1;
        for (Py_ssize_t j = 0; j < nq; j++) {
            int raise = q[j] < lo[j] - 1e-9 && q[j] + turn[j] <= up[j] + 1e-9;
            int lower = q[j] > up[j] + 1e-9 && q[j] - turn[j] >= lo[j] - 1e-9;
            q[j] = q[j] + turn[j] * raise - turn[j] * lower;
            inside &= q[j] >= lo[j] - 1e-9 && q[j] <= up[j] + 1e-9;
            ss += (q[j] - ref[j]) * (q[j] - ref[j]);
        }
        if (!inside)
            continue;
        /* insertion keeps equal distances in their order: a stable sort */
        double dr = sqrt(ss);
        int at = kept++;
        while (at > 0 && dist[at - 1] > dr) {
            dist[at] = dist[at - 1];
            order[at] = order[at - 1];
            at--;
        }
        dist[at] = dr;
        order[at] = r;
    }
    return kept;
}

/* ------------------------------------------------------------------------------------------ */
/* Any serial chain by damped least squares (python.dls_chain): the chain packed as python.chain does,
 * the tip's 4x4 then per joint its placement's 16 numbers, its axis, prismatic (1) or not, its index in q */

enum { CHAIN_JOINT = 21, CHAIN_MAX = 64, DLS_CONVERGED = 0, DLS_STALLED = 1, DLS_EXHAUSTED = 2 };

/* out = a b of 4x4 rigid motions (row-major; the last rows 0 0 0 1) */
static void compose(const double *a, const double *b, double *out)
{
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 4; j++)
            out[4 * i + j] = a[4 * i] * b[j] + a[4 * i + 1] * b[4 + j] + a[4 * i + 2] * b[8 + j]
                             + (j == 3 ? a[4 * i + 3] : 0.0);
    }
    out[12] = out[13] = out[14] = 0.0;
    out[15] = 1.0;
}

/* python.chain_frames: each joint's frame after its motion (n x 16) and the tip's, M */
static void chain_frames_core(const double *chain, Py_ssize_t n, const double *q, double *frames, double *M)
{
    double cur[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}, placed[16];
    for (Py_ssize_t k = 0; k < n; k++) {
        const double *joint = chain + 16 + CHAIN_JOINT * k, *a = joint + 16;
        double x = q[(Py_ssize_t)joint[20]], motion[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
        double w[3] = {x * a[0], x * a[1], x * a[2]};
        if (joint[19] != 0.0) {
            motion[3] = w[0], motion[7] = w[1], motion[11] = w[2];
        } else {
            double R[9];
            rotation(w, R);
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++)
                    motion[4 * i + j] = R[3 * i + j];
        }
        compose(cur, joint, placed);
        compose(placed, motion, cur);
        memcpy(frames + 16 * k, cur, sizeof cur);
    }
    compose(cur, chain, M);
}

/* python.log6: (v, ω) of the rigid motion M */
static void log6(const double *M, double out[6])
{
    double R[9] = {M[0], M[1], M[2], M[4], M[5], M[6], M[8], M[9], M[10]}, w[3], t[3] = {M[3], M[7], M[11]};
    thetau(R, w);
    double theta = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]), alpha, beta;
    if (theta < 1e-4) {
        alpha = 1.0 - theta * theta / 12.0 - theta * theta * theta * theta / 720.0;
        beta = 1.0 / 12.0 + theta * theta / 720.0;
    } else {
        double s = sin(theta), c = cos(theta);
        alpha = theta * s / (2.0 * (1.0 - c));
        beta = 1.0 / (theta * theta) - s / (2.0 * theta * (1.0 - c));
    }
    double wt = w[0] * t[0] + w[1] * t[1] + w[2] * t[2];
    double wxt[3] = {w[1] * t[2] - w[2] * t[1], w[2] * t[0] - w[0] * t[2], w[0] * t[1] - w[1] * t[0]};
    for (int i = 0; i < 3; i++) {
        out[i] = alpha * t[i] - 0.5 * wxt[i] + (beta * wt) * w[i];
        out[3 + i] = w[i];
    }
}

/* python.chain_jacobian into J (6 x nq, zeroed here) */
static void chain_jacobian_core(const double *chain, Py_ssize_t n, const double *frames, const double *M,
                                Py_ssize_t nq, double *J)
{
    memset(J, 0, 6 * nq * sizeof *J);
    for (Py_ssize_t k = 0; k < n; k++) {
        const double *joint = chain + 16 + CHAIN_JOINT * k, *a = joint + 16, *F = frames + 16 * k;
        Py_ssize_t col = (Py_ssize_t)joint[20];
        double axis[3], v[3];
        for (int i = 0; i < 3; i++)
            axis[i] = F[4 * i] * a[0] + F[4 * i + 1] * a[1] + F[4 * i + 2] * a[2];
        if (joint[19] != 0.0) {
            memcpy(v, axis, sizeof v);
        } else {
            double d[3] = {M[3] - F[3], M[7] - F[7], M[11] - F[11]};
            v[0] = axis[1] * d[2] - axis[2] * d[1], v[1] = axis[2] * d[0] - axis[0] * d[2];
            v[2] = axis[0] * d[1] - axis[1] * d[0];
        }
        for (int r = 0; r < 3; r++) {
            J[nq * r + col] += M[r] * v[0] + M[4 + r] * v[1] + M[8 + r] * v[2];
            if (joint[19] == 0.0)
                J[nq * (3 + r) + col] += M[r] * axis[0] + M[4 + r] * axis[1] + M[8 + r] * axis[2];
        }
    }
}

/* The eigenvalues of the symmetric n x n matrix A (row-major, destroyed) into w, by cyclic Jacobi
 * rotations until the off-diagonal part is negligible */
static void symmetric_eigenvalues(double *A, Py_ssize_t n, double *w)
{
    for (int sweep = 0; sweep < 50; sweep++) {
        double off = 0.0, diag = 0.0;
        for (Py_ssize_t i = 0; i < n; i++) {
            diag += A[n * i + i] * A[n * i + i];
            for (Py_ssize_t j = i + 1; j < n; j++)
                off += A[n * i + j] * A[n * i + j];
        }
        if (off <= 1e-32 * diag)
            break;
        for (Py_ssize_t p = 0; p < n; p++)
            for (Py_ssize_t r = p + 1; r < n; r++) {
                double apr = A[n * p + r];
                if (apr == 0.0)
                    continue;
                double theta = (A[n * r + r] - A[n * p + p]) / (2.0 * apr);
                double t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                double c = 1.0 / sqrt(t * t + 1.0), s = t * c;
                for (Py_ssize_t k = 0; k < n; k++) { /* A <- Gᵀ A G on rows and columns p, r */
                    double akp = A[n * k + p], akr = A[n * k + r];
                    A[n * k + p] = c * akp - s * akr;
                    A[n * k + r] = s * akp + c * akr;
                }
                for (Py_ssize_t k = 0; k < n; k++) {
                    double apk = A[n * p + k], ark = A[n * r + k];
                    A[n * p + k] = c * apk - s * ark;
                    A[n * r + k] = s * apk + c * ark;
                }
            }
    }
    for (Py_ssize_t i = 0; i < n; i++)
        w[i] = A[n * i + i];
}

/* σ_min / σ_max of J (6 x nq), from the eigenvalues of Jᵀ J; work: nq (nq + 1) doubles */
static double conditioning(const double *J, Py_ssize_t nq, double *work)
{
    double *A = work, *w = work + nq * nq, lo = INFINITY, hi = 0.0;
    for (Py_ssize_t i = 0; i < nq; i++)
        for (Py_ssize_t j = 0; j < nq; j++) {
            double v = 0.0;
            for (int r = 0; r < 6; r++)
                v += J[nq * r + i] * J[nq * r + j];
            A[nq * i + j] = v;
        }
    symmetric_eigenvalues(A, nq, w);
    for (Py_ssize_t i = 0; i < nq; i++) {
        double sigma = sqrt(w[i] > 0.0 ? w[i] : 0.0);
        lo = sigma < lo ? sigma : lo;
        hi = sigma > hi ? sigma : hi;
    }
    return hi > 0.0 ? lo / hi : 0.0;
}

/* python.dls_chain, q (nq) moved in place, *ratio its σ_min / σ_max once converged; work: 16 n + nq² + 9 nq doubles */
static int dls_chain_core(const double *chain, Py_ssize_t n, const double *target, double *q, Py_ssize_t nq,
                          const double *lower, const double *upper, double tol, long max_iterations, double *work,
                          double *ratio)
{
    double *frames = work, *J = frames + 16 * n, *dq = J + 6 * nq, *next = dq + nq, *eigen = next + nq;
    double M[16], Minv[16], D[16], e[6], lambda = 1e-6, err = 0.0;
    for (long it = 0; it < max_iterations; it++) {
        chain_frames_core(chain, n, q, frames, M);
        rigid_inverse(M, Minv);
        compose(Minv, target, D);
        log6(D, e);
        double en = 0.0;
        for (int i = 0; i < 6; i++)
            en += e[i] * e[i];
        chain_jacobian_core(chain, n, frames, M, nq, J);
        if (en < tol * tol) {
            *ratio = conditioning(J, nq, eigen);
            return DLS_CONVERGED;
        }
        lambda = it > 0 && en > err ? lambda * 10 : fmax(lambda / 10, 1e-9);
        err = en;
        damped_least_squares_core(J, e, nq, lambda, 0, dq);
        double step = 0.0;
        for (Py_ssize_t i = 0; i < nq; i++) {
            double x = q[i] + dq[i];
            x = x < lower[i] ? lower[i] : x; /* NaN passes, as through NumPy's maximum and minimum */
            x = x > upper[i] ? upper[i] : x;
            next[i] = x;
            step += (x - q[i]) * (x - q[i]);
        }
        if (sqrt(step) < 1e-12)
            return DLS_STALLED;
        memcpy(q, next, nq * sizeof *q);
    }
    return DLS_EXHAUSTED;
}

/* ------------------------------------------------------------------------------------------ */
/* The wrappers */

/* a closed form's call (m_M_e, q4_near or None, out) -> (branches, singular); out (8,6) takes the branches */
static PyObject *closed_form(int (*core)(const double *, int, double, double *, int *), const char *kernel,
                             PyObject *const *args, Py_ssize_t nargs)
{
    Call c;
    Doubles M, out;
    double q4_near;
    int has_near, singular;
    if (!(call_begin(&c, kernel, args, nargs, 3) && arg_doubles(&c, 0, "m_M_e", &M)
          && arg_doubles_out(&c, 2, "out", &out) && arg_optional_double(&c, 1, &q4_near, &has_near)
          && arg_sizes(&c, M.n == 16 && out.n >= 48, "m_M_e (4,4), out (8,6)")))
        return call_end(&c, NULL);
    int count = core(M.data, has_near, q4_near, out.data, &singular);
    return call_end(&c, Py_BuildValue("iO", count, singular ? Py_True : Py_False));
}

static PyObject *k_ik_gantry6(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    return closed_form(ik_gantry6_core, "ik_gantry6", args, nargs);
}

static PyObject *k_ik_rov_arm6(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    return closed_form(ik_rov_arm6_core, "ik_rov_arm6", args, nargs);
}

static PyObject *k_ik_select(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* ik_select(Q, lower, upper, turn, ref) -> [rows kept, nearest ref first]; Q (k, nq) moved into
     * the limits in place */
    Call c;
    Doubles Q, lower, upper, turn, ref;
    if (!(call_begin(&c, "ik_select", args, nargs, 5) && arg_doubles_out(&c, 0, "Q", &Q)
          && arg_doubles(&c, 1, "lower", &lower) && arg_doubles(&c, 2, "upper", &upper)
          && arg_doubles(&c, 3, "turn", &turn) && arg_doubles(&c, 4, "ref", &ref)))
        return call_end(&c, NULL);
    Py_ssize_t nq = lower.n;
    if (!arg_sizes(&c,
                   nq >= 1 && upper.n == nq && turn.n == nq && ref.n == nq && Q.n % nq == 0 && Q.n / nq <= 64,
                   "Q (k<=64, nq), lower, upper, turn, ref (nq,)"))
        return call_end(&c, NULL);
    Py_ssize_t order[64];
    int kept = ik_select_core(Q.data, (int)(Q.n / nq), nq, lower.data, upper.data, turn.data, ref.data, order);
    return call_end(&c, index_list(order, kept));
}

static PyObject *k_dls_chain(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* dls_chain(chain, m_M_e, q, lower, upper, tol, max_iterations) -> (code, σ_min / σ_max): q (nq,)
     * moved in place, the ratio NaN unless converged */
    Call c;
    Doubles chain, M, q, lower, upper;
    double tol;
    long max_iterations;
    if (!(call_begin(&c, "dls_chain", args, nargs, 7) && arg_doubles(&c, 0, "chain", &chain)
          && arg_doubles(&c, 1, "m_M_e", &M) && arg_doubles_out(&c, 2, "q", &q) && arg_doubles(&c, 3, "lower", &lower)
          && arg_doubles(&c, 4, "upper", &upper) && arg_double(&c, 5, &tol) && arg_long(&c, 6, &max_iterations)))
        return call_end(&c, NULL);
    Py_ssize_t n = (chain.n - 16) / CHAIN_JOINT, nq = q.n;
    int ok = chain.n >= 16 && (chain.n - 16) % CHAIN_JOINT == 0 && n <= CHAIN_MAX && M.n == 16 && nq >= 1
             && nq <= 64 && lower.n == nq && upper.n == nq;
    for (Py_ssize_t k = 0; ok && k < n; k++) {
        double index = chain.data[16 + CHAIN_JOINT * k + 20];
        ok = index >= 0 && index < (double)nq && index == floor(index);
    }
    if (!arg_sizes(&c, ok, "chain (16 + 21 n, n <= 64, each index within q), m_M_e (4,4), q, lower, upper (nq <= 64)"))
        return call_end(&c, NULL);
    double *work = call_work(&c, (16 * n + nq * nq + 9 * nq) * sizeof(double)), ratio = NAN;
    if (work == NULL)
        return call_end(&c, NULL);
    int code = dls_chain_core(chain.data, n, M.data, q.data, nq, lower.data, upper.data, tol, max_iterations, work,
                              &ratio);
    return call_end(&c, Py_BuildValue("id", code, ratio));
}
