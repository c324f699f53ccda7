/* vservo's compiled kernels: the inner loops on tiny arrays where NumPy's per-call overhead is
 * the cost (issue 14). Each function is the C twin of a Python function that stays the tested
 * fallback (vservo_cli/kernels.py chooses; VSERVO_PURE_PYTHON=1 asks for Python). The arithmetic
 * follows the Python line by line, so results agree to rounding:
 *
 *   refine_lm    pose.refine_lm       Lowe's Levenberg-Marquardt pose refinement (section 3.1)
 *   posit        pose._posit          DeMenthon's POSIT iterations (the pose from scratch)
 *   pose_std     pose.pose_std        σ of (t, θu) from the Gauss-Newton normal matrix
 *   degenerate   pose._degenerate     whether points fix no pose: not finite, or on a line
 *   measure      tracking.measure     one dot: threshold, regions, grey levels, centroid
 *   normalize    camera.pixel_to_normalized  pixels to normalised coordinates, distortion removed
 *   pose_warm    pose.estimate_pose   a frame warm-started: checks, undistortion, refine_lm, pose_std
 *   ik_gantry6   kinematics.ik_gantry6   closed-form inverse geometric models, eq. (30)
 *   ik_rov_arm6  kinematics.ik_rov_arm6
 *   ik_select    kinematics._select_python  the branches within the joint limits, nearest first
 *   rotation, thetau, inverse   geometry's Rodrigues, θu and rigid inverse
 *   pantilt      kinematics.PanTilt.pt_M_c   the head's camera at its joint angles
 *   project      camera.project       camera-frame points to pixels, the model's distortion applied
 *   seen         world.seen           the dots the camera sees and their pixels (the simulator's)
 *   arm_step     plant.ArmPlant.step  the arm's actuators and integration (the simulator's)
 *   damped_least_squares  geometry.damped_least_squares: eq. (9)'s q̇, ik_numeric's step
 *   head_rates   servo.Servo.head_rates  the head's rates from the centring law's, eqs. (32)-(34)
 *   refine_quads tags.refine_corners  tags' corners fitted to their edges to sub-pixel
 *
 * Arrays come in through the buffer protocol as C-contiguous float64 (the Python side makes sure);
 * results go into float64 buffers the caller allocates, so no NumPy headers are needed to build.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

/* ------------------------------------------------------------------------------------------ */
/* Buffers */

typedef struct {
    Py_buffer view;
    double *data;
    Py_ssize_t n; /* number of doubles */
} Doubles;

static int get_doubles(PyObject *obj, Doubles *d, int writable, const char *what)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, &d->view, flags) < 0)
        return -1;
    if (d->view.itemsize != 8 || d->view.format == NULL || strcmp(d->view.format, "d") != 0) {
        PyBuffer_Release(&d->view);
        PyErr_Format(PyExc_TypeError, "%s: expected a C-contiguous float64 array", what);
        return -1;
    }
    d->data = (double *)d->view.buf;
    d->n = d->view.len / 8;
    return 0;
}

static void release(Doubles *d, int count)
{
    for (int i = 0; i < count; i++)
        PyBuffer_Release(&d[i].view);
}

/* Each of count objects as doubles, writable where bit i of `writable` is set; on failure those
 * already taken are released and -1 returned, the error set. */
static int get_all(PyObject *const *objs, Doubles *d, int count, const char *const *names, unsigned writable)
{
    for (int i = 0; i < count; i++)
        if (get_doubles(objs[i], &d[i], (writable >> i) & 1u, names[i]) < 0) {
            release(d, i);
            return -1;
        }
    return 0;
}

/* a C-contiguous 2-D uint8 image: 0, or -1 with TypeError naming ``what`` */
static int get_image(PyObject *obj, Py_buffer *view, const char *what)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    if (view->itemsize != 1 || view->ndim != 2 || !view->format || strcmp(view->format, "B") != 0) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous uint8 image", what);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------ */
/* Geometry (geometry.py) */

static double sinc(double x) { return fabs(x) > 1e-8 ? sin(x) / x : 1.0 - x * x / 6.0; }

/* geometry.rotation: Rodrigues, row-major 3x3 */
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

/* geometry.thetau */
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

/* geometry.L_omega, eq. (4) */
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

/* ------------------------------------------------------------------------------------------ */
/* Small dense linear algebra */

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

/* ------------------------------------------------------------------------------------------ */
/* Pose (pose.py) */

/* pose._scaled_error then pose._sum_of_squares: points in the camera frame, their normalised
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

/* pose._jacobian: rows 0..n-1 are the points' x rows, rows n..2n-1 their y rows (2n x 6). */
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

/* Lowe's refinement on plain arrays (pose._lm_iterations): o_P (n,3), xy (n,2), M the start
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
/* DeMenthon's POSIT (pose._posit) */

/* pose._cost on plain arrays: the sum of squared errors (px = py = 1), inf when a point is behind */
static double posit_cost(const double *o_P, const double *xy, int n, const double M[16], double *work)
{
    double R[9] = {M[0], M[1], M[2], M[4], M[5], M[6], M[8], M[9], M[10]}, t[3] = {M[3], M[7], M[11]};
    double s[2] = {1.0, 1.0};
    return scaled_error(o_P, xy, n, R, t, s, work, work + 3 * n, work + 5 * n);
}

/* pose._posit_pose: c_M_o (row-major 4x4) from the scaled vectors I, J and the image (x0, y0) of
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

/* pose._posit's poses(eps): the poses of the (one or two) solutions (I, J) at eps, those finite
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

static PyObject *k_posit(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* posit(o_P, xy, A, B, normal, rank, iterations, out) -> count: pose._posit, the POSIT iteration
     * from the scaled orthographic pose of each first solution: that pose and the best iterate of
     * each, into out (4, 4, 4). A = o_P[1:] − o_P[0] (N−1, 3), B its pseudo-inverse of the rank (3, N−1),
     * normal the plane's (the third right singular vector). */
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "posit takes 8 arguments");
        return NULL;
    }
    Doubles d[6];
    static const char *names[6] = {"o_P", "xy", "A", "B", "normal", "out"};
    PyObject *objs[6] = {args[0], args[1], args[2], args[3], args[4], args[7]};
    if (get_all(objs, d, 6, names, 0x20u) < 0)
        return NULL;
    long rank = PyLong_AsLong(args[5]), iterations = PyLong_AsLong(args[6]);
    int n = (int)(d[0].n / 3);
    if (PyErr_Occurred() || n < 2 || n > 100000 || d[0].n != 3 * n || d[1].n != 2 * n || d[2].n != 3 * (n - 1)
        || d[3].n != 3 * (n - 1) || d[4].n != 3 || d[5].n != 64 || (rank != 2 && rank != 3)) {
        release(d, 6);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError,
                            "posit: o_P (N,3), xy (N,2), A (N-1,3), B (3,N-1), normal (3,), rank 2 or 3, out (4,4,4)");
        return NULL;
    }
    const double *o_P = d[0].data, *xy = d[1].data, *A = d[2].data, *B = d[3].data, *normal = d[4].data;
    double *out = d[5].data;
    double *work = PyMem_Malloc(sizeof(double) * (size_t)n * 10);
    if (!work) {
        release(d, 6);
        return PyErr_NoMemory();
    }
    double *cost_work = work, *eps = work + 7 * n, *new_eps = eps + n;
    int m = n - 1, count = 0;
    double first[32];
    for (int k = 0; k < m; k++)
        eps[k] = 0.0;
    int starts = posit_poses(o_P, xy, n, B, normal, (int)rank, eps, first);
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
            int found = posit_poses(o_P, xy, n, B, normal, (int)rank, new_eps, scored);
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
    PyMem_Free(work);
    release(d, 6);
    return PyLong_FromLong(count);
}

static PyObject *k_refine_lm(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* refine_lm(o_P, xy, c_M_o, px, py, max_iterations, gain_tol, out) -> (cost, iterations, converged)
     * out: 16 + 36 doubles, the refined c_M_o (4x4) and JᵀJ at it. */
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "refine_lm takes 8 arguments");
        return NULL;
    }
    Doubles d[4];
    if (get_doubles(args[0], &d[0], 0, "o_P") < 0)
        return NULL;
    if (get_doubles(args[1], &d[1], 0, "xy") < 0) {
        release(d, 1);
        return NULL;
    }
    if (get_doubles(args[2], &d[2], 0, "c_M_o") < 0) {
        release(d, 2);
        return NULL;
    }
    if (get_doubles(args[7], &d[3], 1, "out") < 0) {
        release(d, 3);
        return NULL;
    }
    double px = PyFloat_AsDouble(args[3]), py = PyFloat_AsDouble(args[4]);
    long max_iterations = PyLong_AsLong(args[5]);
    double gain_tol = PyFloat_AsDouble(args[6]);
    int n = (int)(d[0].n / 3);
    if (PyErr_Occurred() || d[1].n != 2 * n || d[2].n != 16 || d[3].n != 52 || n < 1 || n > 100000) {
        release(d, 4);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "refine_lm: o_P (N,3), xy (N,2), c_M_o (4,4), out (52,)");
        return NULL;
    }
    double *work = PyMem_Malloc(sizeof(double) * (size_t)n * 28);
    if (!work) {
        release(d, 4);
        return PyErr_NoMemory();
    }
    double cost;
    long it;
    int converged;
    refine_core(d[0].data, d[1].data, n, d[2].data, px, py, max_iterations, gain_tol, work, d[3].data, &cost,
                &it, &converged);
    PyMem_Free(work);
    release(d, 4);
    return Py_BuildValue("dlO", cost, it, converged ? Py_True : Py_False);
}

/* pose._pose_std_python on plain arrays: out (6,) the σ of (t, θu); 0 when there are too few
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
    /* G = [[I, -[t]x], [0, L_ω]] (pose._to_pose_parameters) */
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

static PyObject *k_pose_std(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* pose_std(c_M_o, JtJ, cost, n, out) -> bool: out (6,) the σ of (t, θu); False when there are
     * too few points or JᵀJ is singular. */
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "pose_std takes 5 arguments");
        return NULL;
    }
    Doubles d[3];
    if (get_doubles(args[0], &d[0], 0, "c_M_o") < 0)
        return NULL;
    if (get_doubles(args[1], &d[1], 0, "JtJ") < 0) {
        release(d, 1);
        return NULL;
    }
    if (get_doubles(args[4], &d[2], 1, "out") < 0) {
        release(d, 2);
        return NULL;
    }
    double cost = PyFloat_AsDouble(args[2]);
    long n = PyLong_AsLong(args[3]);
    if (PyErr_Occurred() || d[0].n != 16 || d[1].n != 36 || d[2].n != 6) {
        release(d, 3);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "pose_std: c_M_o (4,4), JtJ (6,6), out (6,)");
        return NULL;
    }
    int ok = pose_std_core(d[0].data, d[1].data, cost, n, d[2].data);
    release(d, 3);
    return PyBool_FromLong(ok);
}

/* pose._degenerate_python on plain arrays: P (n, dim) fixes no pose (a coordinate not finite, or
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

static PyObject *k_degenerate(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* degenerate(P, dim, tol) -> bool, P (N, dim) */
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "degenerate takes 3 arguments");
        return NULL;
    }
    Doubles d;
    if (get_doubles(args[0], &d, 0, "P") < 0)
        return NULL;
    long dim = PyLong_AsLong(args[1]);
    double tol = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred() || dim < 1 || dim > 3 || d.n % dim) {
        PyBuffer_Release(&d.view);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "degenerate: P (N, dim), dim 1..3");
        return NULL;
    }
    int bad = degenerate_core(d.data, d.n / dim, (int)dim, tol);
    PyBuffer_Release(&d.view);
    return PyBool_FromLong(bad);
}

/* ------------------------------------------------------------------------------------------ */
/* Dot measurement (tracking.py) */

static int find_root(int *parent, int i)
{
    while (parent[i] != i) {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    return i;
}

static void unite(int *parent, int a, int b)
{
    a = find_root(parent, a);
    b = find_root(parent, b);
    if (a < b)
        parent[b] = a;
    else if (b < a)
        parent[a] = b;
}

/* the 8-connected regions of the binary window, labelled 1.. in the raster order of their first
 * pixel; returns how many. `parent` holds w h + 1 ints. Of the four neighbours already seen
 * (up-left a, up b, up-right c, left d), b touches all the others and a touches d, so at most one
 * union is needed per pixel (the decision tree of Wu, Otoo and Suzuki). */
static int label_regions(const unsigned char *bin, int w, int h, int *labels, int *parent)
{
    int next = 1;
    parent[0] = 0;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            int i = y * w + x;
            labels[i] = 0;
            if (!bin[i])
                continue;
            int a = y > 0 && x > 0 ? labels[i - w - 1] : 0, b = y > 0 ? labels[i - w] : 0;
            int c = y > 0 && x + 1 < w ? labels[i - w + 1] : 0, d = x > 0 ? labels[i - 1] : 0;
            if (b) {
                labels[i] = b;
            } else if (c) {
                labels[i] = c;
                if (a)
                    unite(parent, c, a);
                else if (d)
                    unite(parent, c, d);
            } else if (a) {
                labels[i] = a;
            } else if (d) {
                labels[i] = d;
            } else {
                parent[next] = next;
                labels[i] = next++;
            }
        }
    /* a union keeps the smaller root, so parent[l] <= l: in one pass up, each root gets the next
     * final label (stored negated in its slot) and every other label its parent's, already final;
     * roots in order of creation = regions in the raster order of their first pixel */
    int count = 0;
    for (int l = 1; l < next; l++)
        parent[l] = parent[l] == l ? -(++count) : parent[parent[l]];
    for (int i = 0; i < w * h; i++)
        labels[i] = labels[i] ? -parent[labels[i]] : 0;
    return count;
}

/* One scratch buffer for every call, grown when a window needs more: a fresh allocation of a
 * large window's buffers each time costs more than the measurement (the GIL is held throughout). */
static void *scratch = NULL;
static size_t scratch_size = 0;

static void *scratch_for(size_t size)
{
    if (size > scratch_size) {
        void *grown = PyMem_Realloc(scratch, size);
        if (!grown)
            return NULL;
        scratch = grown, scratch_size = size;
    }
    return scratch;
}

/* the mask of the pixels within `reach` (a square of side 2 reach + 1) of the set pixels of `in`,
 * as cv2.dilate with a square kernel (the border adding nothing), computed in the box
 * [bx0, bx1] x [by0, by1] only (the rest of `out` is left as it is): running counts along the rows,
 * then along the columns, as a square is separable */
static void dilate_square(const unsigned char *in, int w, int bx0, int by0, int bx1, int by1, int reach,
                          unsigned char *out, unsigned char *tmp)
{
    for (int y = by0; y <= by1; y++) {
        const unsigned char *row = in + y * w;
        int count = 0;
        for (int x = bx0; x <= bx1 && x <= bx0 + reach - 1; x++)
            count += row[x] != 0;
        for (int x = bx0; x <= bx1; x++) {
            if (x + reach <= bx1)
                count += row[x + reach] != 0;
            if (x - reach - 1 >= bx0)
                count -= row[x - reach - 1] != 0;
            tmp[y * w + x] = count > 0;
        }
    }
    for (int x = bx0; x <= bx1; x++) {
        int count = 0;
        for (int y = by0; y <= by1 && y <= by0 + reach - 1; y++)
            count += tmp[y * w + x];
        for (int y = by0; y <= by1; y++) {
            if (y + reach <= by1)
                count += tmp[(y + reach) * w + x];
            if (y - reach - 1 >= by0)
                count -= tmp[(y - reach - 1) * w + x];
            out[y * w + x] = count > 0;
        }
    }
}

typedef struct {
    long area, sx, sy, sxx, syy, sxy;
    int left, top, right, bottom;
} Region;

/* python._ellipse_fill: the region's area over that of the ellipse of its second moments */
static double ellipse_fill(const Region *g)
{
    double a = (double)g->area, mx = g->sx / a, my = g->sy / a;
    double cxy = g->sxy / a - mx * my;
    double det = (g->sxx / a - mx * mx) * (g->syy / a - my * my) - cxy * cxy;
    return det > 0 ? a / (4 * M_PI * sqrt(det)) : INFINITY;
}

/* the tests of tracking.measure on a candidate region: large enough, of the expected area, not cut
 * by the window (unless the window is cut by the image), an ellipse (`ellipse_fill`) */
static int acceptable(const Region *g, int w, int h, int has_area, double area, double area_ratio,
                      double min_fill, int at_border)
{
    long a = g->area, rw = g->right - g->left + 1, rh = g->bottom - g->top + 1;
    int ok = a >= 3;
    if (has_area)
        ok &= a >= area / area_ratio && a <= area * area_ratio;
    int cut = g->left == 0 || g->top == 0 || g->left + rw == w || g->top + rh == h;
    if (!at_border)
        ok &= !cut; /* cut by the window, not by the image: not the whole dot */
    return ok && ellipse_fill(g) >= min_fill;
}

static const int STEP_X[8] = {1, 1, 0, -1, -1, -1, 0, 1}, STEP_Y[8] = {0, 1, 1, 1, 0, -1, -1, -1};

/* The region under the pixel (sx, sy), found by following its outer border (Moore's neighbour
 * tracing, 8-connected, clockwise on the image, stopped by Jacob's criterion): the pixels above
 * `above` from the first one right of the seed's run. Each row's leftmost and rightmost border
 * pixels go to rowmin, rowmax; the region's area and first moments come from them by the discrete
 * Green's theorem (a row's sum of x from xl to xr is F(xr) - F(xl - 1) with F(x) = x (x + 1) / 2),
 * the interior never visited. Returns 0 when the seed is not in a region, or is not inside the
 * border found (it lay on a hole's). */
static int trace_region(const unsigned char *img, int w, int h, int above, int sx, int sy, int *rowmin,
                        int *rowmax, Region *g)
{
#define ON(x, y) ((x) >= 0 && (y) >= 0 && (x) < w && (y) < h && img[(y) * w + (x)] > above)
    if (!ON(sx, sy))
        return 0;
    int x = sx, y = sy;
    while (ON(x + 1, y))
        x++;
    int start_x = x, start_y = y, back = 0; /* the pixel east of the start is outside */
    for (int r = 0; r < h; r++)
        rowmin[r] = w, rowmax[r] = -1;
    g->top = g->bottom = y;
    int first = -1;
    long limit = 4L * w * h + 8;
    for (long steps = 0; steps < limit; steps++) {
        if (x < rowmin[y]) rowmin[y] = x;
        if (x > rowmax[y]) rowmax[y] = x;
        if (y < g->top) g->top = y;
        if (y > g->bottom) g->bottom = y;
        int d = -1;
        for (int k = 1; k <= 8; k++) { /* clockwise from the outside neighbour */
            int c = (back + k) % 8;
            if (ON(x + STEP_X[c], y + STEP_Y[c])) {
                d = c;
                break;
            }
        }
        if (d < 0) /* a single pixel */
            break;
        if (x == start_x && y == start_y) {
            if (first == d)
                break; /* back at the start, leaving as the first time: the border is closed */
            if (first < 0)
                first = d;
        }
        x += STEP_X[d], y += STEP_Y[d];
        back = (d + 5) % 8; /* the neighbour scanned before the one taken, seen from the new pixel */
    }
#undef ON
    if (sx < rowmin[sy] || sx > rowmax[sy])
        return 0;
    g->area = g->sx = g->sy = g->sxx = g->syy = g->sxy = 0, g->left = w, g->right = -1;
    for (int r = g->top; r <= g->bottom; r++) {
        long xl = rowmin[r], xr = rowmax[r], len = xr - xl + 1;
        long sum_x = xr * (xr + 1) / 2 - (xl - 1) * xl / 2;
        g->area += len;
        g->sx += sum_x;
        g->sy += (long)r * len;
        g->sxx += xr * (xr + 1) * (2 * xr + 1) / 6 - (xl - 1) * xl * (2 * xl - 1) / 6;
        g->syy += (long)r * r * len;
        g->sxy += (long)r * sum_x;
        if (xl < g->left) g->left = (int)xl;
        if (xr > g->right) g->right = (int)xr;
    }
    return 1;
}

/* Of the window's 8-connected regions, the acceptable one whose centroid is nearest (cx, cy) (in
 * window pixels), every pixel labelled as by OpenCV's connected components; its pixels set in
 * `region` (zero elsewhere in its box). Returns 0 for none, -1 out of memory. */
static int nearest_region(const unsigned char *img, int w, int h, int above, double cx, double cy, int has_area,
                          double area, double area_ratio, double min_fill, int at_border, int *labels, int *parent,
                          unsigned char *region, Region *out)
{
    int n = w * h;
    for (int i = 0; i < n; i++)
        region[i] = img[i] > above;
    int count = label_regions(region, w, h, labels, parent);
    Region *r = count > 0 ? PyMem_Calloc((size_t)count + 1, sizeof(Region)) : NULL;
    if (count > 0 && !r)
        return -1;
    for (int l = 1; l <= count; l++)
        r[l].left = w, r[l].top = h, r[l].right = -1, r[l].bottom = -1;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            int l = labels[y * w + x];
            if (!l)
                continue;
            Region *g = &r[l];
            g->area++, g->sx += x, g->sy += y;
            g->sxx += (long)x * x, g->syy += (long)y * y, g->sxy += (long)x * y;
            if (x < g->left) g->left = x;
            if (x > g->right) g->right = x;
            if (y < g->top) g->top = y;
            if (y > g->bottom) g->bottom = y;
        }
    int best = 0;
    double best_d = INFINITY;
    for (int l = 1; l <= count; l++) {
        Region *g = &r[l];
        if (!acceptable(g, w, h, has_area, area, area_ratio, min_fill, at_border))
            continue;
        double d = hypot((double)g->sx / g->area - cx, (double)g->sy / g->area - cy);
        if (!best || (!isnan(best_d) && (isnan(d) || d < best_d))) /* np.argmin: the first NaN */
            best_d = d, best = l;
    }
    if (best) {
        *out = r[best];
        memset(region, 0, (size_t)n);
        for (int y = out->top; y <= out->bottom; y++)
            for (int x = out->left; x <= out->right; x++)
                region[y * w + x] = labels[y * w + x] == best;
    }
    PyMem_Free(r);
    return best != 0;
}

/* np.median of grey levels from their histogram: the middle one, or the mean of the two */
static double median_of(const long hist[256], long count)
{
    long lo = (count - 1) / 2, hi = count / 2, seen = 0;
    int a = -1, b = -1;
    for (int v = 0; v < 256; v++) {
        seen += hist[v];
        if (a < 0 && seen > lo)
            a = v;
        if (b < 0 && seen > hi) {
            b = v;
            break;
        }
    }
    return ((double)a + (double)b) / 2;
}

/* cv2.moments of the float32 image max(win - bg, 0) (times `grown` where given) on the pixels from
 * lo[y] to hi[y] of rows by0..by1, the others weighing nothing: tiles of 32 x 32 from the window's
 * corner, rows summed in double, tiles composed, as OpenCV does (adding a zero changes no sum) */
static void grey_moments(const unsigned char *win, const unsigned char *grown, int w, int by0, int by1,
                         const int *lo, const int *hi, float bgf, double m[3])
{
    int bx0 = w, bx1 = -1;
    for (int y = by0; y <= by1; y++) {
        if (lo[y] < bx0) bx0 = lo[y];
        if (hi[y] > bx1) bx1 = hi[y];
    }
    m[0] = m[1] = m[2] = 0.0;
    if (bx1 < bx0)
        return;
    for (int ty = by0 - by0 % 32; ty <= by1; ty += 32)
        for (int tx = bx0 - bx0 % 32; tx <= bx1; tx += 32) {
            double t0 = 0.0, t1 = 0.0, t2 = 0.0;
            int ya = ty > by0 ? ty : by0, yb = ty + 31 < by1 ? ty + 31 : by1;
            for (int y = ya; y <= yb; y++) {
                double s0 = 0.0, s1 = 0.0;
                int xa = tx > lo[y] ? tx : lo[y], xb = tx + 31 < hi[y] ? tx + 31 : hi[y];
                for (int x = xa; x <= xb; x++) {
                    float v = (float)win[y * w + x] - bgf;
                    double p = (v > 0.0f ? v : 0.0f) * (grown ? (float)grown[y * w + x] : 1.0f);
                    s0 += p;
                    s1 += (x - tx) * p;
                }
                t2 += (y - ty) * s0;
                t1 += s1;
                t0 += s0;
            }
            m[0] += t0;
            m[1] += t1 + tx * t0;
            m[2] += t2 + ty * t0;
        }
}

/* Whether every pixel between a traced region's leftmost and rightmost in each row is above the
 * level: no hole, no notch, and the region is its rows' spans exactly */
static int spans_whole(const unsigned char *win, int w, const Region *g, const int *rowmin, const int *rowmax,
                       int above)
{
    for (int y = g->top; y <= g->bottom; y++)
        for (int x = rowmin[y]; x <= rowmax[y]; x++)
            if (win[y * w + x] <= above)
                return 0;
    return 1;
}

/* A traced region with a hole or a notch as a mask: its pixels within its spans, its area and
 * moments theirs (`region` zero elsewhere); returns 1 */
static int mask_of_spans(const unsigned char *win, int w, int n, Region *g, const int *rowmin, const int *rowmax,
                         int above, unsigned char *region)
{
    memset(region, 0, (size_t)n);
    g->area = g->sx = g->sy = g->sxx = g->syy = g->sxy = 0;
    for (int y = g->top; y <= g->bottom; y++)
        for (int x = rowmin[y]; x <= rowmax[y]; x++)
            if ((region[y * w + x] = win[y * w + x] > above)) {
                g->area++, g->sx += x, g->sy += y;
                g->sxx += (long)x * x, g->syy += (long)y * y, g->sxy += (long)x * y;
            }
    return 1;
}

/* the extent of a square dilation (side 2 reach + 1) of a region that is one span a row, in row y:
 * the union of its neighbouring rows' spans widened by reach, one span (they touch, the region
 * being connected), clipped to the window; lo > hi where the row has none */
static void dilated_span(const Region *g, const int *rowmin, const int *rowmax, int w, int y, int reach,
                         int *lo, int *hi)
{
    *lo = w, *hi = -1;
    for (int r = y - reach; r <= y + reach; r++)
        if (r >= g->top && r <= g->bottom) {
            if (rowmin[r] - reach < *lo) *lo = rowmin[r] - reach;
            if (rowmax[r] + reach > *hi) *hi = rowmax[r] + reach;
        }
    if (*lo < 0) *lo = 0;
    if (*hi > w - 1) *hi = w - 1;
}

/* The dot's grey levels and moments where the region is its spans (`spans_whole`): the region
 * grown by one pixel and the ring out to three as spans, never a mask; the result is
 * `measure_mask`'s bit for bit */
static void measure_spans(const unsigned char *win, int w, int h, const Region *g, const int *rowmin,
                          const int *rowmax, int by0, int by1, int *lo, int *hi, double *fg, double *bg, double m[3])
{
    long fg_sum = 0, hist[256] = {0}, ring_n = 0;
    for (int y = g->top; y <= g->bottom; y++)
        for (int x = rowmin[y]; x <= rowmax[y]; x++)
            fg_sum += win[y * w + x];
    for (int y = by0; y <= by1; y++) {
        int rl, rr, gl, gr;
        dilated_span(g, rowmin, rowmax, w, y, 3, &rl, &rr);
        dilated_span(g, rowmin, rowmax, w, y, 1, &gl, &gr);
        for (int x = rl; x <= rr; x++)
            if (x < gl || x > gr)
                hist[win[y * w + x]]++, ring_n++;
        lo[y] = gl, hi[y] = gr;
    }
    *fg = fg_sum * (1.0 / g->area);
    if (ring_n)
        *bg = median_of(hist, ring_n);
    grey_moments(win, NULL, w, by0, by1, lo, hi, (float)*bg, m);
    (void)h;
}

/* The dot's grey levels and moments from its mask `region` (zero outside its box): the mean of the
 * region, the median of the ring between its dilations by one and by three pixels (cv2.dilate with
 * square kernels), the moments of the region grown by one */
static void measure_mask(const unsigned char *win, int w, int h, const Region *g, const unsigned char *region,
                         unsigned char *grown, unsigned char *ring, unsigned char *tmp, int by0, int by1, int *lo,
                         int *hi, double *fg, double *bg, double m[3])
{
    int bx0 = g->left > 3 ? g->left - 3 : 0, bx1 = g->right + 3 < w ? g->right + 3 : w - 1;
    memset(grown, 0, (size_t)w * h * 2);
    dilate_square(region, w, bx0, by0, bx1, by1, 1, grown, tmp);
    dilate_square(region, w, bx0, by0, bx1, by1, 3, ring, tmp);
    long fg_sum = 0, fg_n = 0, hist[256] = {0}, ring_n = 0;
    for (int y = by0; y <= by1; y++) {
        for (int x = bx0; x <= bx1; x++) {
            int i = y * w + x;
            if (region[i])
                fg_sum += win[i], fg_n++;
            if (ring[i] && !grown[i])
                hist[win[i]]++, ring_n++;
        }
        lo[y] = bx0, hi[y] = bx1;
    }
    *fg = fg_sum * (1.0 / fg_n);
    if (ring_n)
        *bg = median_of(hist, ring_n);
    if (*fg - *bg >= 10)
        grey_moments(win, grown, w, by0, by1, lo, hi, (float)*bg, m);
    else
        m[0] = m[1] = m[2] = 0.0;
}

static PyObject *k_measure(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* measure(win, x0, y0, cx, cy, fg, bg, area or None, area_ratio, min_fill, at_border, trace)
     * -> None or (u, v, area, fg, bg, fill): tracking.measure on the window win (a C-contiguous
     * uint8 copy of the image's pixels from column x0, row y0). With `trace`, the region is the
     * one under the centre, found by following its border (`trace_region`), when it is acceptable;
     * otherwise, and without `trace`, every pixel of the window is labelled (`nearest_region`),
     * with the arithmetic of OpenCV's connected components, masked mean and moments, and NumPy's
     * median: python.measure's bit for bit. */
    if (nargs != 12) {
        PyErr_SetString(PyExc_TypeError, "measure takes 12 arguments");
        return NULL;
    }
    Py_buffer view;
    if (get_image(args[0], &view, "measure: the window") < 0)
        return NULL;
    long x0 = PyLong_AsLong(args[1]), y0 = PyLong_AsLong(args[2]);
    double cx = PyFloat_AsDouble(args[3]), cy = PyFloat_AsDouble(args[4]);
    double fg = PyFloat_AsDouble(args[5]), bg = PyFloat_AsDouble(args[6]);
    int has_area = args[7] != Py_None;
    double area = has_area ? PyFloat_AsDouble(args[7]) : 0.0;
    double area_ratio = PyFloat_AsDouble(args[8]), min_fill = PyFloat_AsDouble(args[9]);
    int at_border = PyObject_IsTrue(args[10]), trace = PyObject_IsTrue(args[11]);
    if (PyErr_Occurred() || view.shape[0] < 1 || view.shape[1] < 1 || view.shape[0] * view.shape[1] > (1 << 26)) {
        PyBuffer_Release(&view);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "measure: an empty or huge window");
        return NULL;
    }
    int w = (int)view.shape[1], h = (int)view.shape[0], n = w * h;
    const unsigned char *win = view.buf;
    /* labels, parent (4 bytes each a pixel), four ints a row, then region, grown, ring, tmp */
    char *buffer = scratch_for((size_t)n * 12 + (size_t)h * 16 + 4);
    if (!buffer) {
        PyBuffer_Release(&view);
        return PyErr_NoMemory();
    }
    int *labels = (int *)buffer, *parent = labels + n;
    int *rowmin = parent + n + 1, *rowmax = rowmin + h, *rowlo = rowmax + h, *rowhi = rowlo + h;
    unsigned char *region = (unsigned char *)(rowhi + h), *grown = region + n, *ring = grown + n, *tmp = ring + n;
    /* a grey level v (a whole number) is above the level exactly when it is above its floor */
    double level = 0.5 * (fg + bg);
    int above = isnan(level) || level >= 255 ? 255 : (level < 0 ? -1 : (int)floor(level));
    PyObject *result = NULL;
    Region g;
    double sx = floor(cx - x0 + 0.5), sy = floor(cy - y0 + 0.5);
    int spans = 0, found = 0; /* the region as its spans; a region found */
    if (trace && sx >= 0 && sy >= 0 && sx < w && sy < h
        && trace_region(win, w, h, above, (int)sx, (int)sy, rowmin, rowmax, &g)
        && acceptable(&g, w, h, has_area, area, area_ratio, min_fill, at_border)) {
        spans = spans_whole(win, w, &g, rowmin, rowmax, above);
        found = spans || (mask_of_spans(win, w, n, &g, rowmin, rowmax, above, region)
                          && acceptable(&g, w, h, has_area, area, area_ratio, min_fill, at_border));
    }
    if (!found) {
        found = nearest_region(win, w, h, above, cx - x0, cy - y0, has_area, area, area_ratio, min_fill, at_border,
                               labels, parent, region, &g);
        if (found <= 0) {
            if (found < 0)
                PyErr_NoMemory();
            else
                result = Py_NewRef(Py_None);
            goto done;
        }
    }
    double new_fg, new_bg = bg, m[3];
    int by0 = g.top > 3 ? g.top - 3 : 0, by1 = g.bottom + 3 < h ? g.bottom + 3 : h - 1;
    if (spans)
        measure_spans(win, w, h, &g, rowmin, rowmax, by0, by1, rowlo, rowhi, &new_fg, &new_bg, m);
    else
        measure_mask(win, w, h, &g, region, grown, ring, tmp, by0, by1, rowlo, rowhi, &new_fg, &new_bg, m);
    if (new_fg - new_bg < 10 || !(m[0] > 0)) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    double m00 = m[0], m10 = m[1], m01 = m[2];
    result = Py_BuildValue("dddddd", x0 + m10 / m00, y0 + m01 / m00, (double)g.area, new_fg, new_bg, ellipse_fill(&g));
done:
    PyBuffer_Release(&view);
    return result;
}

/* ------------------------------------------------------------------------------------------ */
/* Undistortion (camera.py) */

/* camera.pixel_to_normalized for OpenCV's model on plain arrays: uv (n,2) → x (n,2); k the 12
 * coefficients k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4, c = u0 v0 px py; work 4 n doubles. All points
 * iterate together and stop together, as the NumPy version does. */
static void undistort_core(const double *uv, Py_ssize_t n, const double *k, const double *c, long iterations,
                           double *x, double *work)
{
    double k1 = k[0], k2 = k[1], p1 = k[2], p2 = k[3], k3 = k[4], k4 = k[5], k5 = k[6], k6 = k[7];
    double s1 = k[8], s2 = k[9], s3 = k[10], s4 = k[11];
    int rational = k4 != 0 || k5 != 0 || k6 != 0;
    int tangential = p1 != 0 || p2 != 0 || s1 != 0 || s2 != 0 || s3 != 0 || s4 != 0;
    double *xd = work, *next = xd + 2 * n;
    for (Py_ssize_t i = 0; i < n; i++) {
        xd[2 * i] = (uv[2 * i] - c[0]) / c[2];
        xd[2 * i + 1] = (uv[2 * i + 1] - c[1]) / c[3];
    }
    memcpy(x, xd, sizeof(double) * 2 * n);
    for (long it = 0; it < iterations; it++) {
        double change = 0.0;
        int nan = 0;
        for (Py_ssize_t i = 0; i < n; i++) {
            double X = x[2 * i], Y = x[2 * i + 1];
            double r2 = X * X + Y * Y;
            double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
            if (rational)
                radial = radial / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)));
            double dx = 0.0, dy = 0.0;
            if (tangential) {
                double r4 = r2 * r2;
                dx = 2 * p1 * X * Y + p2 * (r2 + 2 * X * X) + s1 * r2 + s2 * r4;
                dy = p1 * (r2 + 2 * Y * Y) + 2 * p2 * X * Y + s3 * r2 + s4 * r4;
                next[2 * i] = (xd[2 * i] - dx) / radial;
                next[2 * i + 1] = (xd[2 * i + 1] - dy) / radial;
            } else {
                next[2 * i] = xd[2 * i] / radial;
                next[2 * i + 1] = xd[2 * i + 1] / radial;
            }
            for (int j = 0; j < 2; j++) {
                double a = fabs(next[2 * i + j] - x[2 * i + j]);
                if (isnan(a))
                    nan = 1;
                else if (a > change)
                    change = a;
            }
        }
        memcpy(x, next, sizeof(double) * 2 * n);
        if (!nan && change < 1e-14) /* np.max propagates a NaN, which compares false */
            break;
    }
}

/* camera.pixel_to_normalized on plain arrays, for the three models: camera as
 * Camera.kernel_parameters (model, kud, kdu, u0, v0, px, py, 12 OpenCV coefficients); work 4 n
 * doubles; OpenCV's model by `iterations` of undistort_core, ViSP's by its inverse term. */
static void normalize_core(const double *uv, Py_ssize_t n, const double *cam, long iterations, double *x,
                           double *work)
{
    int model = (int)cam[0];
    undistort_core(uv, n, cam + 7, cam + 3, model == 1 ? iterations : 0, x, work);
    if (model == 2)
        for (Py_ssize_t i = 0; i < n; i++) {
            double X = x[2 * i], Y = x[2 * i + 1], f = 1.0 + cam[2] * (X * X + Y * Y);
            x[2 * i] = X * f, x[2 * i + 1] = Y * f;
        }
}

static PyObject *k_normalize(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* normalize(uv, camera, iterations, out): camera.pixel_to_normalized, out (N,2) */
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "normalize takes 4 arguments (uv, camera, iterations, out)");
        return NULL;
    }
    Doubles d[3];
    static const char *names[3] = {"uv", "camera", "out"};
    PyObject *objs[3] = {args[0], args[1], args[3]};
    if (get_all(objs, d, 3, names, 0x4u) < 0)
        return NULL;
    long iterations = PyLong_AsLong(args[2]);
    Py_ssize_t n = d[0].n / 2;
    if (PyErr_Occurred() || d[0].n % 2 || d[1].n != 19 || d[2].n != d[0].n) {
        release(d, 3);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "normalize: uv (N,2), camera (19,), out (N,2)");
        return NULL;
    }
    double *work = PyMem_Malloc(sizeof(double) * 4 * (size_t)(n ? n : 1));
    if (!work) {
        release(d, 3);
        return PyErr_NoMemory();
    }
    normalize_core(d[0].data, n, d[1].data, iterations, d[2].data, work);
    PyMem_Free(work);
    release(d, 3);
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------------------------------ */
/* A tracked frame's pose, warm-started (pose.estimate_pose) */

enum { WARM_OK, WARM_TOO_FEW, WARM_DEGENERATE, WARM_RESTART };
enum { WARM_RUN_SIZE = 25 }; /* a frame of warm_run's out: c_M_o (16), σ (6), cost, iterations, code */

/* pose_warm's work on one frame: the input checks, the pixels undistorted into out + 58, Lowe's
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

static PyObject *k_pose_warm(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* pose_warm(o_P, uv, camera, previous, rank_tol, restart_rms, with_std, out)
     *   -> (code, cost, iterations, converged, std_ok)
     * pose.estimate_pose's path for a frame with a previous pose, in one call: the input checks
     * (_check_input), the pixels undistorted (camera.pixel_to_normalized), Lowe's refinement from
     * the previous pose (refine_lm) and, when it ends under restart_rms, the σ (pose_std).
     * camera: model (0 pinhole, 1 OpenCV, 2 ViSP), kud, kdu, u0, v0, px, py, then the 12 OpenCV
     * coefficients (camera.Camera.kernel_parameters); out: c_M_o (16), JᵀJ (36), σ (6), xy (2N). code: 0 the warm start holds,
     * 1 too few points, 2 degenerate points, 3 it ended above restart_rms (out has it and xy). */
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "pose_warm takes 8 arguments");
        return NULL;
    }
    Doubles d[5];
    static const char *names[5] = {"o_P", "uv", "camera", "previous", "out"};
    PyObject *objs[5] = {args[0], args[1], args[2], args[3], args[7]};
    if (get_all(objs, d, 5, names, 0x10u) < 0)
        return NULL;
    double rank_tol = PyFloat_AsDouble(args[4]), restart_rms = PyFloat_AsDouble(args[5]);
    int with_std = PyObject_IsTrue(args[6]);
    int n = (int)(d[0].n / 3);
    if (PyErr_Occurred() || with_std < 0 || d[0].n != 3 * n || d[1].n != 2 * n || d[2].n != 19 || d[3].n != 16
        || d[4].n != 58 + 2 * n || n > 100000) {
        release(d, 5);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError,
                            "pose_warm: o_P (N,3), uv (N,2), camera (19,), previous (4,4), out (58 + 2N,)");
        return NULL;
    }
    const double *o_P = d[0].data, *uv = d[1].data, *cam = d[2].data;
    double *out = d[4].data;
    double cost = INFINITY;
    long it = 0;
    int converged = 0, std_ok = 0;
    double *work = n >= 4 ? PyMem_Malloc(sizeof(double) * (size_t)n * 28) : NULL;
    if (n >= 4 && !work) {
        release(d, 5);
        return PyErr_NoMemory();
    }
    int code = warm_core(o_P, uv, n, cam, d[3].data, rank_tol, restart_rms, with_std, out, work, &cost, &it,
                         &converged, &std_ok);
    PyMem_Free(work);
    release(d, 5);
    return Py_BuildValue("idlOO", code, cost, it, converged ? Py_True : Py_False, std_ok ? Py_True : Py_False);
}

static PyObject *k_warm_run(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* warm_run(o_P, uv, ends, camera, previous, rank_tol, restart_rms, with_std, out) -> done
     * pose_warm over consecutive frames (frame k's points are rows ends[k-1] to ends[k] of o_P and
     * uv), each from the last pose that held, stopping before a frame whose warm start ends above
     * restart_rms (code 3: from scratch, in Python). out: WARM_RUN_SIZE a frame: c_M_o (16), σ (6,
     * NaN where none), cost, iterations, code. */
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "warm_run takes 9 arguments");
        return NULL;
    }
    Doubles d[6];
    static const char *names[6] = {"o_P", "uv", "ends", "camera", "previous", "out"};
    PyObject *objs[6] = {args[0], args[1], args[2], args[3], args[4], args[8]};
    if (get_all(objs, d, 6, names, 0x20u) < 0)
        return NULL;
    double rank_tol = PyFloat_AsDouble(args[5]), restart_rms = PyFloat_AsDouble(args[6]);
    int with_std = PyObject_IsTrue(args[7]);
    Py_ssize_t m = d[0].n / 3, frames = d[2].n;
    int bad = PyErr_Occurred() || with_std < 0 || d[0].n != 3 * m || d[1].n != 2 * m || d[3].n != 19
              || d[4].n != 16 || d[5].n != WARM_RUN_SIZE * frames;
    long widest = 0;
    for (Py_ssize_t k = 0, start = 0; !bad && k < frames; k++) {
        double end = d[2].data[k];
        bad = !(end >= start && end <= m && end == floor(end));
        widest = end - start > widest ? (long)(end - start) : widest;
        start = (Py_ssize_t)end;
    }
    if (bad || widest > 100000) {
        release(d, 6);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "warm_run: o_P (M,3), uv (M,2), ends (F,) rising to M, camera (19,), "
                                              "previous (4,4), out (F, WARM_RUN_SIZE)");
        return NULL;
    }
    double *work = PyMem_Malloc(sizeof(double) * ((size_t)widest * 30 + 58));
    if (!work) {
        release(d, 6);
        return PyErr_NoMemory();
    }
    double *warm = work + (size_t)widest * 28, previous[16];
    memcpy(previous, d[4].data, sizeof previous);
    Py_ssize_t done = 0, start = 0;
    for (; done < frames; done++) {
        Py_ssize_t end = (Py_ssize_t)d[2].data[done];
        double *o = d[5].data + WARM_RUN_SIZE * done, cost = INFINITY;
        long it = 0;
        int converged = 0, std_ok = 0;
        int code = warm_core(d[0].data + 3 * start, d[1].data + 2 * start, (int)(end - start), d[3].data, previous,
                             rank_tol, restart_rms, with_std, warm, work, &cost, &it, &converged, &std_ok);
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
    PyMem_Free(work);
    release(d, 6);
    return PyLong_FromSsize_t(done);
}

/* ------------------------------------------------------------------------------------------ */
/* A camera behind a port (housing.py): rays refracted at its two surfaces */

/* housing parameters: kind (1 flat, 2 dome), medium index, glass index, thickness, distance,
 * normal (3), radius, offset (3): Housing.kernel_parameters */
enum { HOUSING_SIZE = 12 };

static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* python.refract for one ray */
static void refract3(const double d[3], const double n[3], double n1, double n2, double out[3])
{
    double cos_i = dot3(d, n), ratio = n1 / n2;
    double cos_t = sqrt(1.0 - ratio * ratio * (1.0 - cos_i * cos_i));
    for (int k = 0; k < 3; k++)
        out[k] = ratio * d[k] + (cos_t - ratio * cos_i) * n[k];
}

/* python._leave_sphere for one ray */
static void leave_sphere(const double p[3], const double d[3], const double c[3], double radius, double out[3])
{
    double q[3] = {p[0] - c[0], p[1] - c[1], p[2] - c[2]};
    double b = dot3(q, d), s = -b + sqrt(b * b - (dot3(q, q) - radius * radius));
    for (int k = 0; k < 3; k++)
        out[k] = p[k] + s * d[k];
}

/* python.housing_rays for one normalised point: where the ray leaves the port, its direction */
static void housing_ray(const double *h, double x, double y, double origin[3], double dir[3])
{
    double norm = sqrt(x * x + y * y + 1.0), d[3] = {x / norm, y / norm, 1.0 / norm}, g[3];
    double n_m = h[1], n_g = h[2], thickness = h[3];
    if (h[0] == 1.0) {
        const double *a = h + 5;
        double distance = h[4], scale = distance / dot3(d, a), inner[3];
        for (int k = 0; k < 3; k++)
            inner[k] = scale * d[k];
        refract3(d, a, 1.0, n_g, g);
        double s = (distance + thickness - dot3(inner, a)) / dot3(g, a);
        for (int k = 0; k < 3; k++)
            origin[k] = inner[k] + s * g[k];
        refract3(g, a, n_g, n_m, dir);
        return;
    }
    double radius = h[8], c[3] = {-h[9], -h[10], -h[11]}, zero[3] = {0.0, 0.0, 0.0}, inner[3], n1[3], n2[3];
    leave_sphere(zero, d, c, radius, inner);
    for (int k = 0; k < 3; k++)
        n1[k] = (inner[k] - c[k]) / radius;
    refract3(d, n1, 1.0, n_g, g);
    leave_sphere(inner, g, c, radius + thickness, origin);
    for (int k = 0; k < 3; k++)
        n2[k] = (origin[k] - c[k]) / (radius + thickness);
    refract3(g, n2, n_g, n_m, dir);
}

/* python._flat_directions for one point: the air ray's sine s to the axis by safeguarded Newton */
static void flat_direction(const double *h, const double P[3], double d[3])
{
    const double *a = h + 5;
    double z = dot3(P, a), radial[3], r = 0.0;
    for (int k = 0; k < 3; k++)
        radial[k] = P[k] - z * a[k], r += radial[k] * radial[k];
    r = sqrt(r);
    double d0 = h[4], t = h[3];
    double lengths[3] = {d0, t, z - d0 - t}, indices[3] = {1.0, h[2], h[1]};
    double lo = 0.0, hi = 1.0, s = r / hypot(r, z);
    for (int it = 0; it < 100; it++) {
        double f = -r, df = 0.0;
        for (int k = 0; k < 3; k++) {
            double sin = s / indices[k], cos = sqrt(1.0 - sin * sin);
            f += lengths[k] * sin / cos;
            df += lengths[k] / (indices[k] * cos * cos * cos);
        }
        if (f < 0)
            lo = s;
        else
            hi = s;
        double step = s - f / df, next = step >= lo && step <= hi ? step : 0.5 * (lo + hi);
        int done = fabs(next - s) <= 4e-16;
        s = next;
        if (done)
            break;
    }
    double c = sqrt(1.0 - s * s);
    for (int k = 0; k < 3; k++)
        d[k] = z <= d0 + t ? NAN : c * a[k] + (r > 0 ? s * radial[k] / r : 0.0);
}

/* the signed offset of P from the medium's ray of the air direction at angle phi from a towards b */
static double dome_miss(const double *h, const double a[3], const double b[3], const double P[3], double phi)
{
    double d[3], origin[3], dir[3], perp[3], to_point[3];
    for (int k = 0; k < 3; k++)
        d[k] = cos(phi) * a[k] + sin(phi) * b[k];
    housing_ray(h, d[0] / d[2], d[1] / d[2], origin, dir);
    double bd = dot3(b, dir);
    for (int k = 0; k < 3; k++)
        perp[k] = b[k] - bd * dir[k], to_point[k] = P[k] - origin[k];
    return dot3(to_point, perp);
}

/* python._dome_directions for one point: the secant method on the in-plane angle from phi = 0 */
static void dome_direction(const double *h, const double P[3], double d[3])
{
    double norm = sqrt(dot3(P, P)), a[3] = {P[0] / norm, P[1] / norm, P[2] / norm};
    double c[3] = {-h[9], -h[10], -h[11]}, ac = dot3(a, c), b[3];
    for (int k = 0; k < 3; k++)
        b[k] = c[k] - ac * a[k];
    double nb = sqrt(dot3(b, b));
    if (nb > 1e-15) {
        for (int k = 0; k < 3; k++)
            b[k] /= nb;
    } else { /* a centred dome: any direction square to a */
        double e[3] = {fabs(a[0]) < 0.9 ? 1.0 : 0.0, fabs(a[0]) < 0.9 ? 0.0 : 1.0, 0.0};
        b[0] = a[1] * e[2] - a[2] * e[1], b[1] = a[2] * e[0] - a[0] * e[2], b[2] = a[0] * e[1] - a[1] * e[0];
    }
    nb = sqrt(dot3(b, b));
    for (int k = 0; k < 3; k++)
        b[k] /= nb;
    double phi0 = 0.0, phi1 = 1e-6, g0 = dome_miss(h, a, b, P, phi0), g1 = dome_miss(h, a, b, P, phi1);
    for (int it = 0; it < 60 && fabs(g1) > 0; it++) {
        double slope = g1 != g0 ? (g1 - g0) / (phi1 - phi0) : 1.0, phi2 = phi1 - g1 / slope;
        if (fabs(phi2 - phi1) <= 1e-16) {
            phi1 = phi2;
            break;
        }
        phi0 = phi1, g0 = g1, phi1 = phi2;
        g1 = dome_miss(h, a, b, P, phi1);
    }
    for (int k = 0; k < 3; k++)
        d[k] = cos(phi1) * a[k] + sin(phi1) * b[k];
}

static PyObject *k_housing_normalized(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* housing_normalized(housing, c_P, out): out (N,2) the normalised coordinates of the in-air rays
     * reaching the points c_P (N,3) through the port (housing.normalized); NaN for a point not
     * beyond a flat port */
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "housing_normalized takes 3 arguments");
        return NULL;
    }
    Doubles d[3];
    static const char *names[3] = {"housing", "c_P", "out"};
    if (get_all(args, d, 3, names, 0x4u) < 0)
        return NULL;
    Py_ssize_t n = d[1].n / 3;
    if (d[0].n != HOUSING_SIZE || d[1].n != 3 * n || d[2].n != 2 * n || (d[0].data[0] != 1.0 && d[0].data[0] != 2.0)) {
        release(d, 3);
        PyErr_SetString(PyExc_ValueError, "housing_normalized: housing (12,) of a flat or dome port, c_P (N,3), out (N,2)");
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        double dir[3];
        if (d[0].data[0] == 1.0)
            flat_direction(d[0].data, d[1].data + 3 * i, dir);
        else
            dome_direction(d[0].data, d[1].data + 3 * i, dir);
        d[2].data[2 * i] = dir[0] / dir[2], d[2].data[2 * i + 1] = dir[1] / dir[2];
    }
    release(d, 3);
    Py_RETURN_NONE;
}

static PyObject *k_housing_rays(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* housing_rays(housing, xy, origin, direction): for each normalised point xy (N,2), where its
     * ray leaves the port (origin, N,3) and its unit direction in the medium (direction, N,3),
     * housing.rays */
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "housing_rays takes 4 arguments");
        return NULL;
    }
    Doubles d[4];
    static const char *names[4] = {"housing", "xy", "origin", "direction"};
    if (get_all(args, d, 4, names, 0xCu) < 0)
        return NULL;
    Py_ssize_t n = d[1].n / 2;
    if (d[0].n != HOUSING_SIZE || d[1].n != 2 * n || d[2].n != 3 * n || d[3].n != 3 * n ||
        (d[0].data[0] != 1.0 && d[0].data[0] != 2.0)) {
        release(d, 4);
        PyErr_SetString(PyExc_ValueError, "housing_rays: housing (12,) of a flat or dome port, xy (N,2), origin and direction (N,3)");
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++)
        housing_ray(d[0].data, d[1].data[2 * i], d[1].data[2 * i + 1], d[2].data + 3 * i, d[3].data + 3 * i);
    release(d, 4);
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------------------------------ */
/* The closed loop's small transforms (geometry.py, kinematics.PanTilt, world.seen) */

static PyObject *k_rotation(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* rotation(x, y, z, out): out (3,3) the rotation of θu = (x, y, z), geometry.rotation */
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "rotation takes 4 arguments (x, y, z, out)");
        return NULL;
    }
    double w[3] = {PyFloat_AsDouble(args[0]), PyFloat_AsDouble(args[1]), PyFloat_AsDouble(args[2])};
    Doubles d;
    if (PyErr_Occurred() || get_doubles(args[3], &d, 1, "out") < 0)
        return NULL;
    if (d.n != 9) {
        PyBuffer_Release(&d.view);
        PyErr_SetString(PyExc_ValueError, "rotation: out (3,3)");
        return NULL;
    }
    rotation(w, d.data);
    PyBuffer_Release(&d.view);
    Py_RETURN_NONE;
}

static PyObject *k_thetau(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* thetau(R, out): out (k,3) the θu vectors of the rotations R (k,3,3), geometry.thetau */
    Doubles d[2];
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "thetau takes 2 arguments (R, out)");
        return NULL;
    }
    static const char *names[2] = {"R", "out"};
    if (get_all(args, d, 2, names, 0x2u) < 0)
        return NULL;
    if (d[0].n % 9 || d[1].n != d[0].n / 3) {
        release(d, 2);
        PyErr_SetString(PyExc_ValueError, "thetau: R (k,3,3), out (k,3)");
        return NULL;
    }
    for (Py_ssize_t k = 0; k < d[0].n / 9; k++)
        thetau(d[0].data + 9 * k, d[1].data + 3 * k);
    release(d, 2);
    Py_RETURN_NONE;
}

/* b_M_a of a_M_b (4x4, row-major), using Rᵀ: geometry.inverse */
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

static PyObject *k_inverse(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* inverse(a_M_b, out): out (4,4) = b_M_a */
    Doubles d[2];
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "inverse takes 2 arguments (a_M_b, out)");
        return NULL;
    }
    static const char *names[2] = {"a_M_b", "out"};
    if (get_all(args, d, 2, names, 0x2u) < 0)
        return NULL;
    if (d[0].n != 16 || d[1].n != 16) {
        release(d, 2);
        PyErr_SetString(PyExc_ValueError, "inverse: a_M_b (4,4), out (4,4)");
        return NULL;
    }
    rigid_inverse(d[0].data, d[1].data);
    release(d, 2);
    Py_RETURN_NONE;
}

/* C = A B for 4x4 row-major matrices */
static void matmul4(const double *A, const double *B, double *C)
{
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            C[4 * i + j] = A[4 * i] * B[j] + A[4 * i + 1] * B[4 + j] + A[4 * i + 2] * B[8 + j] + A[4 * i + 3] * B[12 + j];
}

/* out = R(a · axis) M, R as a 4x4 rotation about the origin */
static void rotate_then(const double *axis, double a, const double *M, double *out)
{
    double w[3] = {a * axis[0], a * axis[1], a * axis[2]}, R[9], H[16] = {0};
    rotation(w, R);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            H[4 * i + j] = R[3 * i + j];
    H[15] = 1.0;
    matmul4(H, M, out);
}

static PyObject *k_pantilt(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* pantilt(pan_axis, a, pan_M_tilt, tilt_axis, b, tilt_M_c, out): kinematics.PanTilt.pt_M_c,
     * out (4,4) = R(pan_axis, a) · pan_M_tilt · R(tilt_axis, b) · tilt_M_c */
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "pantilt takes 7 arguments");
        return NULL;
    }
    Doubles d[5];
    static const char *names[5] = {"pan_axis", "pan_M_tilt", "tilt_axis", "tilt_M_c", "out"};
    PyObject *objs[5] = {args[0], args[2], args[3], args[5], args[6]};
    if (get_all(objs, d, 5, names, 0x10u) < 0)
        return NULL;
    double a = PyFloat_AsDouble(args[1]), b = PyFloat_AsDouble(args[4]);
    if (PyErr_Occurred() || d[0].n != 3 || d[1].n != 16 || d[2].n != 3 || d[3].n != 16 || d[4].n != 16) {
        release(d, 5);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "pantilt: axes (3,), transforms and out (4,4)");
        return NULL;
    }
    double tilt_c[16], mid[16];
    rotate_then(d[2].data, b, d[3].data, tilt_c); /* R(tilt) · tilt_M_c */
    matmul4(d[1].data, tilt_c, mid);              /* pan_M_tilt · … */
    rotate_then(d[0].data, a, mid, d[4].data);    /* R(pan) · … */
    release(d, 5);
    Py_RETURN_NONE;
}

/* camera.project of one point c (camera frame) to pixels (u, v): the model's distortion applied
 * (camera.distort, OpenCV's terms as camera._opencv_terms), camera as Camera.kernel_parameters. */
static void project_core(const double c[3], const double *cam, double *u, double *v)
{
    const double *k = cam + 7;
    int model = (int)cam[0];
    double x = c[0] / c[2], y = c[1] / c[2], xd = x, yd = y;
    double r2 = x * x + y * y;
    if (model == 2) { /* ViSP: x (1 + kud r²) */
        xd = x * (1.0 + cam[1] * r2), yd = y * (1.0 + cam[1] * r2);
    } else if (model == 1) {
        double k1 = k[0], k2 = k[1], p1 = k[2], p2 = k[3], k3 = k[4], k4 = k[5], k5 = k[6], k6 = k[7];
        double s1 = k[8], s2 = k[9], s3 = k[10], s4 = k[11];
        double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
        if (k4 != 0 || k5 != 0 || k6 != 0)
            radial = radial / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)));
        xd = radial * x, yd = radial * y;
        if (p1 != 0 || p2 != 0 || s1 != 0 || s2 != 0 || s3 != 0 || s4 != 0) {
            double r4 = r2 * r2;
            xd += 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r4;
            yd += p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r4;
        }
    }
    *u = cam[3] + cam[5] * xd, *v = cam[4] + cam[6] * yd;
}

static PyObject *k_project(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* project(c_P, camera, out): camera.project, points (N,3) in the camera frame to pixels (N,2) */
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "project takes 3 arguments (c_P, camera, out)");
        return NULL;
    }
    Doubles d[3];
    static const char *names[3] = {"c_P", "camera", "out"};
    if (get_all(args, d, 3, names, 0x4u) < 0)
        return NULL;
    Py_ssize_t n = d[0].n / 3;
    if (d[0].n != 3 * n || d[1].n != 19 || d[2].n != 2 * n) {
        release(d, 3);
        PyErr_SetString(PyExc_ValueError, "project: c_P (N,3), camera (19,), out (N,2)");
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++)
        project_core(d[0].data + 3 * i, d[1].data, d[2].data + 2 * i, d[2].data + 2 * i + 1);
    release(d, 3);
    Py_RETURN_NONE;
}

static PyObject *k_head_rates(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* head_rates(omega, pt_M_cc, a, pan_axis, pan_M_tilt, tilt_axis, pan_scale, tilt_scale, out) -> bool:
     * servo.Servo.head_rates after the law, eqs. (32)-(34): the pan and tilt rates whose rotation of
     * the camera has the wanted (ω_x, ω_y), the 2x2 system of control.head_rates by Cramer's rule,
     * as the encoders count them; False when the two axes are nearly parallel in the image (the
     * caller's least squares then). a: the pan joint's angle. */
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "head_rates takes 9 arguments");
        return NULL;
    }
    Doubles d[6];
    static const char *names[6] = {"omega", "pt_M_cc", "pan_axis", "pan_M_tilt", "tilt_axis", "out"};
    PyObject *objs[6] = {args[0], args[1], args[3], args[4], args[5], args[8]};
    if (get_all(objs, d, 6, names, 0x20u) < 0)
        return NULL;
    double a = PyFloat_AsDouble(args[2]), s_pan = PyFloat_AsDouble(args[6]), s_tilt = PyFloat_AsDouble(args[7]);
    if (PyErr_Occurred() || d[0].n != 2 || d[1].n != 16 || d[2].n != 3 || d[3].n != 16 || d[4].n != 3 || d[5].n != 2) {
        release(d, 6);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "head_rates: omega (2,), transforms (4,4), axes (3,), out (2,)");
        return NULL;
    }
    const double *M = d[1].data, *pan = d[2].data, *T = d[3].data, *tilt = d[4].data;
    /* the tilt axis in the pan frame, turned by the pan angle: R(a · pan_axis) · pan_R_tilt · tilt_axis */
    double v[3], w[3], R[9], rot[3] = {a * pan[0], a * pan[1], a * pan[2]};
    for (int i = 0; i < 3; i++)
        v[i] = T[4 * i] * tilt[0] + T[4 * i + 1] * tilt[1] + T[4 * i + 2] * tilt[2];
    rotation(rot, R);
    for (int i = 0; i < 3; i++)
        w[i] = R[3 * i] * v[0] + R[3 * i + 1] * v[1] + R[3 * i + 2] * v[2];
    /* both axes in the camera frame (c_R_pt = pt_R_ccᵀ), their (x, y) rotation rates: the columns */
    double ca = M[0] * pan[0] + M[4] * pan[1] + M[8] * pan[2], cc = M[1] * pan[0] + M[5] * pan[1] + M[9] * pan[2];
    double cb = M[0] * w[0] + M[4] * w[1] + M[8] * w[2], cd = M[1] * w[0] + M[5] * w[1] + M[9] * w[2];
    double det = ca * cd - cb * cc;
    int ok = fabs(det) > 1e-9 * (ca * ca + cb * cb + cc * cc + cd * cd);
    if (ok) {
        double w0 = d[0].data[0], w1 = d[0].data[1];
        d[5].data[0] = (cd * w0 - cb * w1) / det / s_pan;
        d[5].data[1] = (ca * w1 - cc * w0) / det / s_tilt;
    }
    release(d, 6);
    return PyBool_FromLong(ok);
}

static PyObject *k_arm_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* arm_step(cmd, gains, dead_band, saturation, alpha, noise, dt, q, lower, upper, applied, limit):
     * plant.ArmPlant.step after its delay line: the dead band, the gains, the saturation, the lag
     * (alpha = 1 − exp(−dt/lag), or 0 for none), the noise (a velocity per joint, or None), then q
     * integrated within the limits; q, applied and limit (1 at a joint that ran into its stop) are
     * updated in place. */
    if (nargs != 12) {
        PyErr_SetString(PyExc_TypeError, "arm_step takes 12 arguments");
        return NULL;
    }
    int with_noise = args[5] != Py_None;
    Doubles d[8];
    static const char *names[8] = {"cmd", "gains", "q", "lower", "upper", "applied", "limit", "noise"};
    PyObject *objs[8] = {args[0], args[1], args[7], args[8], args[9], args[10], args[11], args[5]};
    int count = with_noise ? 8 : 7;
    if (get_all(objs, d, count, names, 0x64u) < 0)
        return NULL;
    double dead_band = PyFloat_AsDouble(args[2]), saturation = PyFloat_AsDouble(args[3]);
    double alpha = PyFloat_AsDouble(args[4]), dt = PyFloat_AsDouble(args[6]);
    Py_ssize_t n = d[0].n;
    int sizes_ok = 1;
    for (int i = 1; i < count; i++)
        sizes_ok &= d[i].n == n;
    if (PyErr_Occurred() || !sizes_ok) {
        release(d, count);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "arm_step: every array (nq,)");
        return NULL;
    }
    double *q = d[2].data, *applied = d[5].data, *limit = d[6].data;
    const double *lo = d[3].data, *up = d[4].data;
    for (Py_ssize_t j = 0; j < n; j++) {
        double c = d[0].data[j];
        if (dead_band != 0.0 && fabs(c) < dead_band)
            c = 0.0;
        c = c * d[1].data[j];
        if (isfinite(saturation)) /* np.maximum, np.minimum: a NaN stays */
            c = isnan(c) ? c : (c < -saturation ? -saturation : (c > saturation ? saturation : c));
        applied[j] = alpha > 0.0 ? applied[j] + alpha * (c - applied[j]) : c;
        double v = with_noise ? applied[j] + d[7].data[j] : applied[j];
        double next = q[j] + v * dt;
        int at = next < lo[j] || next > up[j];
        limit[j] = at;
        q[j] = isnan(next) ? next : (next < lo[j] ? lo[j] : (next > up[j] ? up[j] : next));
        if (at)
            applied[j] = 0.0;
    }
    release(d, count);
    Py_RETURN_NONE;
}

static PyObject *k_seen(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* seen(xyz, normal, c_M_o, camera, size, margin, min_cos, out) -> rows: world.seen, the rows of
     * the dots facing the camera (n · (−c_P)/|c_P| > min_cos, in front) whose projection is within
     * margin of the image's border; out (N,2) takes their pixels, in order; camera as pose_warm's,
     * size: width, height. */
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "seen takes 8 arguments");
        return NULL;
    }
    Doubles d[6];
    static const char *names[6] = {"xyz", "normal", "c_M_o", "camera", "size", "out"};
    PyObject *objs[6] = {args[0], args[1], args[2], args[3], args[4], args[7]};
    if (get_all(objs, d, 6, names, 0x20u) < 0)
        return NULL;
    double margin = PyFloat_AsDouble(args[5]), min_cos = PyFloat_AsDouble(args[6]);
    Py_ssize_t n = d[0].n / 3;
    if (PyErr_Occurred() || d[0].n != 3 * n || d[1].n != 3 * n || d[2].n != 16 || d[3].n != 19 || d[4].n != 2
        || d[5].n != 2 * n) {
        release(d, 6);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError,
                            "seen: xyz and normal (N,3), c_M_o (4,4), camera (19,), size (2,), out (N,2)");
        return NULL;
    }
    const double *M = d[2].data, *cam = d[3].data;
    double umax = d[4].data[0] - 1 - margin, vmax = d[4].data[1] - 1 - margin;
    PyObject *rows = PyList_New(0);
    if (!rows) {
        release(d, 6);
        return NULL;
    }
    double *out = d[5].data;
    Py_ssize_t kept = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        const double *P = d[0].data + 3 * i, *N = d[1].data + 3 * i;
        double c[3], cn[3];
        for (int r = 0; r < 3; r++) {
            c[r] = P[0] * M[4 * r] + P[1] * M[4 * r + 1] + P[2] * M[4 * r + 2] + M[4 * r + 3];
            cn[r] = N[0] * M[4 * r] + N[1] * M[4 * r + 1] + N[2] * M[4 * r + 2];
        }
        double cosine = (cn[0] * -c[0] + cn[1] * -c[1] + cn[2] * -c[2]) / sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        double u, v;
        project_core(c, cam, &u, &v);
        if (!(cosine > min_cos && c[2] > 0 && u >= margin && v >= margin && u <= umax && v <= vmax))
            continue;
        PyObject *row = PyLong_FromSsize_t(i);
        if (!row || PyList_Append(rows, row) < 0) {
            Py_XDECREF(row);
            Py_DECREF(rows);
            release(d, 6);
            return NULL;
        }
        Py_DECREF(row);
        out[2 * kept] = u, out[2 * kept + 1] = v;
        kept++;
    }
    release(d, 6);
    return rows;
}

static PyObject *k_damped_least_squares(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* damped_least_squares(J, V, damping, relative, out) -> bool: Jᵀ (J Jᵀ + λ I)⁻¹ V for J (6, nq),
     * nq <= 64, with λ = damping, or damping · tr(J Jᵀ)/6 when relative: geometry.damped_least_squares
     * (eq. (9)'s q̇, kinematics.ik_numeric's step); False when J Jᵀ + λ I is singular. */
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "damped_least_squares takes 5 arguments (J, V, damping, relative, out)");
        return NULL;
    }
    Doubles d[3];
    static const char *names[3] = {"J", "V", "out"};
    PyObject *objs[3] = {args[0], args[1], args[4]};
    if (get_all(objs, d, 3, names, 0x4u) < 0)
        return NULL;
    double damping = PyFloat_AsDouble(args[2]);
    int relative = PyObject_IsTrue(args[3]);
    Py_ssize_t nq = d[2].n;
    if (PyErr_Occurred() || relative < 0 || d[1].n != 6 || nq < 1 || nq > 64 || d[0].n != 6 * nq) {
        release(d, 3);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "damped_least_squares: J (6, nq), V (6,), out (nq,)");
        return NULL;
    }
    const double *J = d[0].data;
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
        x[i] = d[1].data[i];
    }
    int ok = solve(A, x, 6) == 0;
    for (Py_ssize_t k = 0; k < nq; k++) {
        double v = 0.0;
        for (int i = 0; i < 6; i++)
            v += J[nq * i + k] * x[i];
        d[2].data[k] = v;
    }
    release(d, 3);
    return PyBool_FromLong(ok);
}

/* ------------------------------------------------------------------------------------------ */
/* Closed-form inverse geometric models (kinematics.py) */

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

static int k_args_ik(PyObject *const *args, Py_ssize_t nargs, Doubles d[2], int *has_near, double *q4_near,
                     const char *name)
{
    if (nargs != 3) {
        PyErr_Format(PyExc_TypeError, "%s takes 3 arguments (m_M_e, q4_near or None, out)", name);
        return -1;
    }
    if (get_doubles(args[0], &d[0], 0, "m_M_e") < 0)
        return -1;
    if (get_doubles(args[2], &d[1], 1, "out") < 0) {
        release(d, 1);
        return -1;
    }
    *has_near = args[1] != Py_None;
    *q4_near = *has_near ? PyFloat_AsDouble(args[1]) : 0.0;
    if (PyErr_Occurred() || d[0].n != 16 || d[1].n < 48) {
        release(d, 2);
        if (!PyErr_Occurred())
            PyErr_Format(PyExc_ValueError, "%s: m_M_e (4,4), out (8,6)", name);
        return -1;
    }
    return 0;
}

static PyObject *k_ik_gantry6(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* ik_gantry6(m_M_e, q4_near, out) -> (branches, singular); out (8,6) takes the branches */
    Doubles d[2];
    int has_near;
    double q4_near;
    if (k_args_ik(args, nargs, d, &has_near, &q4_near, "ik_gantry6") < 0)
        return NULL;
    const double *M = d[0].data;
    double *out = d[1].data;
    double xyz[3];
    for (int i = 0; i < 3; i++)
        xyz[i] = M[4 * i + 3] + 0.07 * M[4 * i + 2];
    double c5 = M[10] < -1.0 ? -1.0 : (M[10] > 1.0 ? 1.0 : M[10]);
    double r = 1.0 - c5 * c5;
    double s5 = sqrt(r > 0.0 ? r : 0.0);
    int count = 0, singular;
    if (s5 < 1e-9) {
        double total = atan2(M[4], M[0]);
        double q4 = has_near ? q4_near : 0.0;
        double splits[3][2] = {{q4, wrap(total - q4)}, {wrap(total), 0.0}, {0.0, wrap(total)}};
        for (int k = 0; k < 3; k++) {
            double *q = out + 6 * count++;
            q[0] = xyz[0], q[1] = xyz[1], q[2] = xyz[2];
            q[3] = splits[k][0], q[4] = acos(c5), q[5] = splits[k][1];
        }
        singular = 1;
    } else {
        double signs[2] = {s5, -s5};
        for (int k = 0; k < 2; k++) {
            double s = signs[k], *q = out + 6 * count++;
            q[0] = xyz[0], q[1] = xyz[1], q[2] = xyz[2];
            q[3] = atan2(M[2] / s, -M[6] / s);
            q[4] = atan2(s, c5);
            q[5] = atan2(M[8] / s, M[9] / s);
        }
        singular = s5 < 1e-3;
    }
    release(d, 2);
    return Py_BuildValue("iO", count, singular ? Py_True : Py_False);
}

static double clip1(double x) { return x < -1.0 ? -1.0 : (x > 1.0 ? 1.0 : x); }

static PyObject *k_ik_rov_arm6(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* ik_rov_arm6(m_M_e, q4_near, out) -> (branches, singular); out (8,6) takes the branches */
    Doubles d[2];
    int has_near;
    double q4_near;
    if (k_args_ik(args, nargs, d, &has_near, &q4_near, "ik_rov_arm6") < 0)
        return NULL;
    const double d1 = 0.2, a2 = 0.5, a3 = 0.45, d6 = 0.1, SING = 1e-3;
    const double *M = d[0].data;
    double *out = d[1].data;
    double R[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            R[i][j] = M[4 * i + j];
    double wx = M[3] - d6 * R[0][0], wy = M[7] - d6 * R[1][0], wz = M[11] - d6 * R[2][0];
    int count = 0, singular = 0;
    double rho = sqrt(wx * wx + wy * wy);
    singular |= rho < 1e-4;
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
        singular |= s3_abs < SING;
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
            singular |= s5_abs < SING;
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
    release(d, 2);
    return Py_BuildValue("iO", count, singular ? Py_True : Py_False);
}

static PyObject *k_ik_select(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* ik_select(Q, lower, upper, turn, ref) -> [rows kept, nearest ref first]: kinematics._select.
     * Q (k, nq) is moved into the limits in place (a revolute joint by a turn where that helps). */
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "ik_select takes 5 arguments (Q, lower, upper, turn, ref)");
        return NULL;
    }
    Doubles d[5];
    static const char *names[5] = {"Q", "lower", "upper", "turn", "ref"};
    if (get_all(args, d, 5, names, 0x1u) < 0)
        return NULL;
    Py_ssize_t nq = d[1].n;
    if (nq < 1 || d[2].n != nq || d[3].n != nq || d[4].n != nq || d[0].n % nq || d[0].n / nq > 64) {
        release(d, 5);
        PyErr_SetString(PyExc_ValueError, "ik_select: Q (k<=64, nq), lower, upper, turn, ref (nq,)");
        return NULL;
    }
    int k = (int)(d[0].n / nq), kept = 0, order[64];
    double dist[64];
    const double *lo = d[1].data, *up = d[2].data, *turn = d[3].data, *ref = d[4].data;
    for (int r = 0; r < k; r++) {
        double *q = d[0].data + r * nq, ss = 0.0;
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
    release(d, 5);
    PyObject *list = PyList_New(kept);
    if (!list)
        return NULL;
    for (int i = 0; i < kept; i++)
        PyList_SET_ITEM(list, i, PyLong_FromLong(order[i]));
    return list;
}

/* ------------------------------------------------------------------------------------------ */

/* ------------------------------------------------------------------------------------------ */
/* Tag corners (python.refine_quads) */

#define EDGE_STEPS 41
#define EDGE_SAMPLES 16
#define EDGE_PASSES 2

/* the grey level at (x, y), bilinear, the border replicated */
static double bilinear(const unsigned char *im, Py_ssize_t h, Py_ssize_t w, double x, double y)
{
    double fx = floor(x), fy = floor(y), ax = x - fx, ay = y - fy;
    Py_ssize_t ix = (Py_ssize_t)fx, iy = (Py_ssize_t)fy;
    Py_ssize_t x0 = ix < 0 ? 0 : ix > w - 1 ? w - 1 : ix, x1 = ix + 1 < 0 ? 0 : ix + 1 > w - 1 ? w - 1 : ix + 1;
    Py_ssize_t y0 = iy < 0 ? 0 : iy > h - 1 ? h - 1 : iy, y1 = iy + 1 < 0 ? 0 : iy + 1 > h - 1 ? h - 1 : iy + 1;
    double top = im[y0 * w + x0] * (1 - ax) + im[y0 * w + x1] * ax;
    double bottom = im[y1 * w + x0] * (1 - ax) + im[y1 * w + x1] * ax;
    return top * (1 - ay) + bottom * ay;
}

static double median16(const double *v)
{
    double s[EDGE_SAMPLES];
    memcpy(s, v, sizeof s);
    for (int i = 1; i < EDGE_SAMPLES; i++) /* insertion sort: sixteen values */
        for (int j = i; j > 0 && s[j - 1] > s[j]; j--) {
            double t = s[j];
            s[j] = s[j - 1];
            s[j - 1] = t;
        }
    return 0.5 * (s[EDGE_SAMPLES / 2 - 1] + s[EDGE_SAMPLES / 2]);
}

/* one tag's four corners q[8] refined in place, its search reaching `reach` px */
static void refine_quad(const unsigned char *im, Py_ssize_t h, Py_ssize_t w, double q[8], double reach)
{
    double unit[EDGE_STEPS], at[EDGE_SAMPLES], profile[EDGE_STEPS];
    for (int s = 0; s < EDGE_STEPS; s++)
        unit[s] = -1.0 + 2.0 * s / (EDGE_STEPS - 1);
    for (int m = 0; m < EDGE_SAMPLES; m++)
        at[m] = 0.12 + (0.88 - 0.12) * m / (EDGE_SAMPLES - 1);
    double step = reach * (unit[1] - unit[0]);
    for (int pass = 0; pass < EDGE_PASSES; pass++) {
        double cx = 0.25 * (q[0] + q[2] + q[4] + q[6]), cy = 0.25 * (q[1] + q[3] + q[5] + q[7]);
        double n[4][2], c[4];
        for (int k = 0; k < 4; k++) {
            const double *a = q + 2 * k, *b = q + 2 * ((k + 1) % 4);
            double dx = b[0] - a[0], dy = b[1] - a[1], len = sqrt(dx * dx + dy * dy);
            double nx = -dy / len, ny = dx / len;
            if (nx * ((a[0] + b[0]) / 2 - cx) + ny * ((a[1] + b[1]) / 2 - cy) <= 0)
                nx = -nx, ny = -ny; /* outwards: from the black square to the white margin */
            double ex[EDGE_SAMPLES], ey[EDGE_SAMPLES], contrast[EDGE_SAMPLES];
            for (int m = 0; m < EDGE_SAMPLES; m++) {
                double bx = a[0] + at[m] * dx, by = a[1] + at[m] * dy;
                for (int s = 0; s < EDGE_STEPS; s++)
                    profile[s] = bilinear(im, h, w, bx + unit[s] * reach * nx, by + unit[s] * reach * ny);
                double dark = (profile[0] + profile[1] + profile[2] + profile[3]) / 4;
                double light = (profile[EDGE_STEPS - 4] + profile[EDGE_STEPS - 3] + profile[EDGE_STEPS - 2] +
                                profile[EDGE_STEPS - 1]) / 4;
                double half = (dark + light) / 2;
                int first = 0;
                while (first < EDGE_STEPS && !(profile[first] >= half))
                    first++;
                if (first == EDGE_STEPS)
                    first = 0; /* none past half-way: as NumPy's argmax of all-False */
                first = first < 1 ? 1 : first;
                double lo = profile[first - 1], hi = profile[first];
                double offset = unit[first - 1] * reach + step * (half - lo) / (hi > lo ? hi - lo : 1.0);
                ex[m] = bx + offset * nx, ey[m] = by + offset * ny, contrast[m] = light - dark;
            }
            double cut = 0.3 * median16(contrast), wsum = 0, wt[EDGE_SAMPLES];
            for (int m = 0; m < EDGE_SAMPLES; m++)
                wt[m] = contrast[m] > cut ? contrast[m] : 0.0, wsum += wt[m];
            wsum = wsum > 1e-12 ? wsum : 1e-12;
            double mx = 0, my = 0;
            for (int m = 0; m < EDGE_SAMPLES; m++)
                wt[m] /= wsum, mx += wt[m] * ex[m], my += wt[m] * ey[m];
            double sxx = 0, syy = 0, sxy = 0;
            for (int m = 0; m < EDGE_SAMPLES; m++) {
                double u = ex[m] - mx, v = ey[m] - my;
                sxx += wt[m] * u * u, syy += wt[m] * v * v, sxy += wt[m] * u * v;
            }
            double angle = 0.5 * atan2(2 * sxy, sxx - syy); /* the direction of largest spread */
            n[k][0] = -sin(angle), n[k][1] = cos(angle);
            c[k] = n[k][0] * mx + n[k][1] * my;
        }
        for (int k = 0; k < 4; k++) { /* corner k: where side k-1 meets side k */
            const double *n0 = n[(k + 3) % 4], *n1 = n[k];
            double c0 = c[(k + 3) % 4], c1 = c[k];
            double det = n0[0] * n1[1] - n0[1] * n1[0];
            q[2 * k] = (c0 * n1[1] - c1 * n0[1]) / det;
            q[2 * k + 1] = (n0[0] * c1 - n1[0] * c0) / det;
        }
    }
}

static PyObject *k_refine_quads(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* refine_quads(image, reach, out): python.refine_quads, the quads (T,4,2) refined in out */
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "refine_quads takes 3 arguments (image, reach, out)");
        return NULL;
    }
    Py_buffer view;
    if (get_image(args[0], &view, "refine_quads: the image") < 0)
        return NULL;
    Doubles d[2];
    static const char *names[2] = {"reach", "out"};
    PyObject *objs[2] = {args[1], args[2]};
    if (get_all(objs, d, 2, names, 0x2u) < 0) {
        PyBuffer_Release(&view);
        return NULL;
    }
    Py_ssize_t tags = d[0].n, h = view.shape[0], w = view.shape[1];
    if (d[1].n != 8 * tags || h < 1 || w < 1) {
        release(d, 2);
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_ValueError, "refine_quads: reach (T,), out (T,4,2), a non-empty image");
        return NULL;
    }
    for (Py_ssize_t t = 0; t < tags; t++)
        refine_quad((const unsigned char *)view.buf, h, w, d[1].data + 8 * t, d[0].data[t]);
    release(d, 2);
    PyBuffer_Release(&view);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"refine_lm", (PyCFunction)(void (*)(void))k_refine_lm, METH_FASTCALL,
     "refine_lm(o_P, xy, c_M_o, px, py, max_iterations, gain_tol, out) -> (cost, iterations, converged)"},
    {"posit", (PyCFunction)(void (*)(void))k_posit, METH_FASTCALL,
     "posit(o_P, xy, A, B, normal, rank, iterations, out) -> count"},
    {"pose_std", (PyCFunction)(void (*)(void))k_pose_std, METH_FASTCALL,
     "pose_std(c_M_o, JtJ, cost, n, out) -> bool"},
    {"degenerate", (PyCFunction)(void (*)(void))k_degenerate, METH_FASTCALL, "degenerate(P, dim, tol) -> bool"},
    {"measure", (PyCFunction)(void (*)(void))k_measure, METH_FASTCALL,
     "measure(win, x0, y0, cx, cy, fg, bg, area, area_ratio, min_fill, at_border, trace)"},
    {"normalize", (PyCFunction)(void (*)(void))k_normalize, METH_FASTCALL, "normalize(uv, camera, iterations, out)"},
    {"housing_normalized", (PyCFunction)(void (*)(void))k_housing_normalized, METH_FASTCALL,
     "housing_normalized(housing, c_P, out)"},
    {"housing_rays", (PyCFunction)(void (*)(void))k_housing_rays, METH_FASTCALL, "housing_rays(housing, xy, origin, direction)"},
    {"warm_run", (PyCFunction)(void (*)(void))k_warm_run, METH_FASTCALL,
     "warm_run(o_P, uv, ends, camera, previous, rank_tol, restart_rms, with_std, out) -> done"},
    {"pose_warm", (PyCFunction)(void (*)(void))k_pose_warm, METH_FASTCALL,
     "pose_warm(o_P, uv, camera, previous, rank_tol, restart_rms, with_std, out) -> (code, cost, iterations, "
     "converged, std_ok)"},
    {"rotation", (PyCFunction)(void (*)(void))k_rotation, METH_FASTCALL, "rotation(x, y, z, out)"},
    {"thetau", (PyCFunction)(void (*)(void))k_thetau, METH_FASTCALL, "thetau(R, out)"},
    {"inverse", (PyCFunction)(void (*)(void))k_inverse, METH_FASTCALL, "inverse(a_M_b, out)"},
    {"pantilt", (PyCFunction)(void (*)(void))k_pantilt, METH_FASTCALL,
     "pantilt(pan_axis, a, pan_M_tilt, tilt_axis, b, tilt_M_c, out)"},
    {"project", (PyCFunction)(void (*)(void))k_project, METH_FASTCALL, "project(c_P, camera, out)"},
    {"head_rates", (PyCFunction)(void (*)(void))k_head_rates, METH_FASTCALL,
     "head_rates(omega, pt_M_cc, a, pan_axis, pan_M_tilt, tilt_axis, pan_scale, tilt_scale, out) -> bool"},
    {"arm_step", (PyCFunction)(void (*)(void))k_arm_step, METH_FASTCALL,
     "arm_step(cmd, gains, dead_band, saturation, alpha, noise, dt, q, lower, upper, applied, limit)"},
    {"seen", (PyCFunction)(void (*)(void))k_seen, METH_FASTCALL,
     "seen(xyz, normal, c_M_o, camera, size, margin, min_cos, out) -> rows"},
    {"damped_least_squares", (PyCFunction)(void (*)(void))k_damped_least_squares, METH_FASTCALL,
     "damped_least_squares(J, V, damping, relative, out) -> bool"},
    {"ik_gantry6", (PyCFunction)(void (*)(void))k_ik_gantry6, METH_FASTCALL,
     "ik_gantry6(m_M_e, q4_near, out) -> (branches, singular)"},
    {"ik_rov_arm6", (PyCFunction)(void (*)(void))k_ik_rov_arm6, METH_FASTCALL,
     "ik_rov_arm6(m_M_e, q4_near, out) -> (branches, singular)"},
    {"ik_select", (PyCFunction)(void (*)(void))k_ik_select, METH_FASTCALL,
     "ik_select(Q, lower, upper, turn, ref) -> rows kept, nearest first"},
    {"refine_quads", (PyCFunction)(void (*)(void))k_refine_quads, METH_FASTCALL, "refine_quads(image, reach, out)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "_native",
    .m_doc = "vservo's compiled kernels (see vservo_cli/kernels.py).",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&module); }
