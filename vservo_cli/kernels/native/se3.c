/* SE(3) and θu (python.py's first section): Rodrigues' rotation, θu, the rigid inverse, the damped
 * least squares of eq. (9), and the small dense linear algebra the pose borrows (an LU solve as
 * LAPACK's, a 6x6 inverse). */
#include "kernels.h"

#include <math.h>
#include <string.h>

static double sinc(double x) { return fabs(x) > 1e-8 ? sin(x) / x : 1.0 - x * x / 6.0; }

/* python.rotation: Rodrigues, row-major 3x3 */
static void rotation(const double w[3], double R[9])
{
    double x = w[0], y = w[1], z = w[2];
    double theta = sqrt(x * x + y * y + z * z);
    double a = sinc(theta);
    double h = sinc(theta / 2);
    double b = 0.5 * (h * h);
    R[0] = 1 - b * (y * y + z * z);
    R[1] = b * x * y - a * z;
    R[2] = b * x * z + a * y;
    R[3] = b * x * y + a * z;
    R[4] = 1 - b * (x * x + z * z);
    R[5] = b * y * z - a * x;
    R[6] = b * x * z - a * y;
    R[7] = b * y * z + a * x;
    R[8] = 1 - b * (x * x + y * y);
}

/* python.thetau */
static void thetau(const double R[9], double out[3])
{
    double s[3] = {0.5 * (R[7] - R[5]), 0.5 * (R[2] - R[6]), 0.5 * (R[3] - R[1])};
    double c = 0.5 * (R[0] + R[4] + R[8] - 1.0);
    double sin_theta = sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
    double theta = atan2(sin_theta, c);
    if (c > 0.0) {
        double k = sinc(theta);
        for (int i = 0; i < 3; i++)
            out[i] = s[i] / k;
        return;
    }
    double B[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            B[3 * i + j] = 0.5 * (R[3 * i + j] + R[3 * j + i]) - (i == j ? c : 0.0);
    int j = 0;
    for (int k = 1; k < 3; k++)
        if (B[4 * k] > B[4 * j])
            j = k;
    double norm = sqrt(B[4 * j] * (1.0 - c));
    double u[3] = {B[j] / norm, B[3 + j] / norm, B[6 + j] / norm};
    if (u[0] * s[0] + u[1] * s[1] + u[2] * s[2] < 0.0)
        for (int i = 0; i < 3; i++)
            u[i] = -u[i];
    for (int i = 0; i < 3; i++)
        out[i] = theta * u[i];
}

/* python.L_omega, eq. (4) */
static void L_omega(const double w[3], double L[9])
{
    double theta = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    double W[9] = {0.0, -w[2], w[1], w[2], 0.0, -w[0], -w[1], w[0], 0.0};
    double k;
    if (theta < 1e-4) {
        k = 1.0 / 12.0 + (theta * theta) / 720.0;
    } else {
        double h = sinc(theta / 2);
        k = (1.0 - sinc(theta) / (h * h)) / (theta * theta);
    }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double WW = W[3 * i] * W[j] + W[3 * i + 1] * W[3 + j] + W[3 * i + 2] * W[6 + j];
            L[3 * i + j] = (i == j ? 1.0 : 0.0) - 0.5 * W[3 * i + j] + k * WW;
        }
}

/* LU factorisation with partial pivoting in place, as LAPACK's getrf does (A row-major n x n,
 * piv the row swapped with each step); -1 when a pivot is exactly zero (NumPy's LinAlgError). */
static int lu_factor(double *A, int *piv, int n)
{
    for (int k = 0; k < n; k++) {
        int p = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(A[i * n + k]) > fabs(A[p * n + k]))
                p = i;
        piv[k] = p;
        if (A[p * n + k] == 0.0)
            return -1;
        if (p != k)
            for (int j = 0; j < n; j++) {
                double tmp = A[k * n + j];
                A[k * n + j] = A[p * n + j];
                A[p * n + j] = tmp;
            }
        for (int i = k + 1; i < n; i++) {
            double f = A[i * n + k] / A[k * n + k];
            A[i * n + k] = f;
            for (int j = k + 1; j < n; j++)
                A[i * n + j] -= f * A[k * n + j];
        }
    }
    return 0;
}

/* Solve LU x = b in place for one right-hand side, after lu_factor: the row swaps first (they
 * moved L's rows too), then the unit lower and the upper triangles, as LAPACK's getrs does. */
static void lu_solve(const double *LU, const int *piv, double *b, int n)
{
    for (int k = 0; k < n; k++)
        if (piv[k] != k) {
            double tmp = b[k];
            b[k] = b[piv[k]];
            b[piv[k]] = tmp;
        }
    for (int k = 0; k < n; k++)
        for (int i = k + 1; i < n; i++)
            b[i] -= LU[i * n + k] * b[k];
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < n; j++)
            s -= LU[i * n + j] * b[j];
        b[i] = s / LU[i * n + i];
    }
}

/* Solve A x = b (n <= 6; A and b overwritten); -1 when A is singular. */
static int solve(double *A, double *b, int n)
{
    int piv[6];
    if (lu_factor(A, piv, n) < 0)
        return -1;
    lu_solve(A, piv, b, n);
    return 0;
}

/* The inverse of a 6x6 matrix (row-major), one factorisation for its six columns; -1 when singular. */
static int inverse6(const double *A, double *out)
{
    double LU[36];
    int piv[6];
    memcpy(LU, A, sizeof LU);
    if (lu_factor(LU, piv, 6) < 0)
        return -1;
    for (int c = 0; c < 6; c++) {
        double e[6] = {0};
        e[c] = 1.0;
        lu_solve(LU, piv, e, 6);
        for (int r = 0; r < 6; r++)
            out[6 * r + c] = e[r];
    }
    return 0;
}

/* b_M_a of a_M_b (4x4, row-major), using Rᵀ: python.inverse */
static void rigid_inverse(const double *M, double *out)
{
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            out[4 * i + j] = M[4 * j + i];
        out[4 * i + 3] = -(M[i] * M[3] + M[4 + i] * M[7] + M[8 + i] * M[11]);
    }
    out[12] = out[13] = out[14] = 0.0;
    out[15] = 1.0;
}

/* python.damped_least_squares for J (6, nq): out (nq,) = Jᵀ (J Jᵀ + λ I)⁻¹ V with λ = damping, or
 * damping · tr(J Jᵀ)/6 when relative (eq. (9)'s q̇, ik_numeric's step); 0 when J Jᵀ + λ I is singular */
static int damped_least_squares_core(const double *J, const double *V, Py_ssize_t nq, double damping, int relative,
                                     double *out)
{
    double A[36], x[6], trace = 0.0;
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) {
            double v = 0.0;
            for (Py_ssize_t k = 0; k < nq; k++)
                v += J[nq * i + k] * J[nq * j + k];
            A[6 * i + j] = v;
        }
    for (int i = 0; i < 6; i++)
        trace += A[7 * i];
    double lambda = relative ? damping * trace / 6 : damping;
    for (int i = 0; i < 6; i++) {
        A[7 * i] += lambda;
        x[i] = V[i];
    }
    int ok = solve(A, x, 6) == 0;
    for (Py_ssize_t k = 0; k < nq; k++) {
        double v = 0.0;
        for (int i = 0; i < 6; i++)
            v += J[nq * i + k] * x[i];
        out[k] = v;
    }
    return ok;
}

/* ------------------------------------------------------------------------------------------ */
/* The wrappers */

static PyObject *k_rotation(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* rotation(x, y, z, out): out (3,3) the rotation of θu = (x, y, z) */
    Call c;
    double w[3];
    Doubles R;
    if (!(call_begin(&c, "rotation", args, nargs, 4) && arg_double(&c, 0, &w[0]) && arg_double(&c, 1, &w[1])
          && arg_double(&c, 2, &w[2]) && arg_doubles_out(&c, 3, "out", &R) && arg_sizes(&c, R.n == 9, "out (3,3)")))
        return call_end(&c, NULL);
    rotation(w, R.data);
    return call_end(&c, Py_NewRef(Py_None));
}

static PyObject *k_thetau(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* thetau(R, out): out (k,3) the θu vectors of the rotations R (k,3,3) */
    Call c;
    Doubles R, out;
    if (!(call_begin(&c, "thetau", args, nargs, 2) && arg_doubles(&c, 0, "R", &R) && arg_doubles_out(&c, 1, "out", &out)
          && arg_sizes(&c, R.n % 9 == 0 && out.n == R.n / 3, "R (k,3,3), out (k,3)")))
        return call_end(&c, NULL);
    for (Py_ssize_t k = 0; k < R.n / 9; k++)
        thetau(R.data + 9 * k, out.data + 3 * k);
    return call_end(&c, Py_NewRef(Py_None));
}

static PyObject *k_inverse(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* inverse(a_M_b, out): out (4,4) = b_M_a */
    Call c;
    Doubles M, out;
    if (!(call_begin(&c, "inverse", args, nargs, 2) && arg_doubles(&c, 0, "a_M_b", &M)
          && arg_doubles_out(&c, 1, "out", &out) && arg_sizes(&c, M.n == 16 && out.n == 16, "a_M_b (4,4), out (4,4)")))
        return call_end(&c, NULL);
    rigid_inverse(M.data, out.data);
    return call_end(&c, Py_NewRef(Py_None));
}

static PyObject *k_damped_least_squares(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* damped_least_squares(J, V, damping, relative, out) -> bool: J (6, nq), nq <= 64; False when
     * J Jᵀ + λ I is singular */
    Call c;
    Doubles J, V, out;
    double damping;
    int relative;
    if (!(call_begin(&c, "damped_least_squares", args, nargs, 5) && arg_doubles(&c, 0, "J", &J)
          && arg_doubles(&c, 1, "V", &V) && arg_doubles_out(&c, 4, "out", &out) && arg_double(&c, 2, &damping)
          && arg_bool(&c, 3, &relative)
          && arg_sizes(&c, V.n == 6 && out.n >= 1 && out.n <= 64 && J.n == 6 * out.n, "J (6, nq), V (6,), out (nq,)")))
        return call_end(&c, NULL);
    int ok = damped_least_squares_core(J.data, V.data, out.n, damping, relative, out.data);
    return call_end(&c, PyBool_FromLong(ok));
}
