/* The camera (python.py's second section): pixels to normalised coordinates with the distortion
 * removed, camera-frame points to pixels with it applied, and the dots the camera sees. */
#include "kernels.h"

#include <math.h>
#include <string.h>

/* python.normalize for OpenCV's model on plain arrays (python.undistort after the pixels' scaling):
 * uv (n,2) → x (n,2); k the 12 coefficients k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4, c = u0 v0 px py;
 * work 4 n doubles. All points iterate together and stop together, as the NumPy version does. */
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

#define FISHEYE_SMALL 1e-8 /* python.FISHEYE_SMALL */

/* python._theta_d: the fisheye's θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸) */
static double theta_d_of(const double *k, double theta)
{
    double t2 = theta * theta;
    return theta * (1 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))));
}

/* python._fisheye_inverse on x (n,2), the distorted normalised points, in place: θ by Newton's method,
 * every point together until no step exceeds 1e-14 rad; work n doubles. */
static void fisheye_inverse(double *x, Py_ssize_t n, const double *k, long iterations, double *work)
{
    double *theta = work;
    for (Py_ssize_t i = 0; i < n; i++)
        theta[i] = sqrt(x[2 * i] * x[2 * i] + x[2 * i + 1] * x[2 * i + 1]);
    for (long it = 0; it < iterations; it++) {
        double largest = 0.0;
        int nan = 0;
        for (Py_ssize_t i = 0; i < n; i++) {
            double td = sqrt(x[2 * i] * x[2 * i] + x[2 * i + 1] * x[2 * i + 1]);
            double t = theta[i], t2 = t * t;
            double slope = 1 + t2 * (3 * k[0] + t2 * (5 * k[1] + t2 * (7 * k[2] + t2 * 9 * k[3])));
            double step = (theta_d_of(k, t) - td) / slope;
            theta[i] = t - step;
            if (isnan(step))
                nan = 1;
            else if (fabs(step) > largest)
                largest = fabs(step);
        }
        if (nan || !(largest >= 1e-14))
            break;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        double td = sqrt(x[2 * i] * x[2 * i] + x[2 * i + 1] * x[2 * i + 1]), scale = 1.0;
        if (td > FISHEYE_SMALL)
            scale = theta[i] >= 0 && theta[i] < M_PI / 2 ? tan(theta[i]) / td : NAN;
        x[2 * i] *= scale, x[2 * i + 1] *= scale;
    }
}

/* python.normalize on plain arrays, for the four models: camera as
 * Camera.kernel_parameters (model, kud, kdu, u0, v0, px, py, 12 coefficients); work 4 n
 * doubles; OpenCV's model by `iterations` of undistort_core, ViSP's by its inverse term, a
 * fisheye's by `iterations` of Newton's method. */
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
    if (model == 3)
        fisheye_inverse(x, n, cam + 7, iterations, work);
}

/* python.project of one point c (camera frame) to pixels (u, v): the model's distortion applied
 * (python.distort, OpenCV's terms as python._opencv_terms), camera as Camera.kernel_parameters. */
static void project_core(const double c[3], const double *cam, double *u, double *v)
{
    const double *k = cam + 7;
    int model = (int)cam[0];
    double x = c[0] / c[2], y = c[1] / c[2], xd = x, yd = y;
    double r2 = x * x + y * y;
    if (model == 2) { /* ViSP: x (1 + kud r²) */
        xd = x * (1.0 + cam[1] * r2), yd = y * (1.0 + cam[1] * r2);
    } else if (model == 3) { /* fisheye: x θ_d / r, θ = atan r */
        double r = sqrt(r2), scale = r <= FISHEYE_SMALL ? 1.0 : theta_d_of(k, atan(r)) / r;
        xd = x * scale, yd = y * scale;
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

/* python.seen on plain arrays: the rows of the n dots (centres xyz, normals normal in the target
 * frame) facing the camera (n · (−c_P)/|c_P| > min_cos), in front of it, whose projection is within
 * margin of the image's border (size: width, height) into rows, their pixels into uv (n,2), in
 * order; returns how many */
static Py_ssize_t seen_core(const double *xyz, const double *normal, Py_ssize_t n, const double *M, const double *cam,
                            const double size[2], double margin, double min_cos, double *uv, Py_ssize_t *rows)
{
    double umax = size[0] - 1 - margin, vmax = size[1] - 1 - margin;
    Py_ssize_t kept = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        const double *P = xyz + 3 * i, *N = normal + 3 * i;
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
        rows[kept] = i;
        uv[2 * kept] = u, uv[2 * kept + 1] = v;
        kept++;
    }
    return kept;
}

/* ------------------------------------------------------------------------------------------ */
/* The wrappers */

static PyObject *k_normalize(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* normalize(uv, camera, iterations, out): out (N,2) the normalised coordinates of the pixels uv */
    Call c;
    Doubles uv, cam, out;
    long iterations;
    if (!(call_begin(&c, "normalize", args, nargs, 4) && arg_doubles(&c, 0, "uv", &uv)
          && arg_doubles(&c, 1, "camera", &cam) && arg_doubles_out(&c, 3, "out", &out) && arg_long(&c, 2, &iterations)
          && arg_sizes(&c, uv.n % 2 == 0 && cam.n == CAMERA_SIZE && out.n == uv.n,
                       "uv (N,2), camera (19,), out (N,2)")))
        return call_end(&c, NULL);
    Py_ssize_t n = uv.n / 2;
    double *work = call_work(&c, sizeof(double) * 4 * (size_t)(n ? n : 1));
    if (!work)
        return call_end(&c, NULL);
    normalize_core(uv.data, n, cam.data, iterations, out.data, work);
    return call_end(&c, Py_NewRef(Py_None));
}

static PyObject *k_project(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* project(c_P, camera, out): points (N,3) in the camera frame to pixels (N,2) */
    Call c;
    Doubles c_P, cam, out;
    if (!(call_begin(&c, "project", args, nargs, 3) && arg_doubles(&c, 0, "c_P", &c_P)
          && arg_doubles(&c, 1, "camera", &cam) && arg_doubles_out(&c, 2, "out", &out)
          && arg_sizes(&c, c_P.n % 3 == 0 && cam.n == CAMERA_SIZE && out.n == 2 * (c_P.n / 3),
                       "c_P (N,3), camera (19,), out (N,2)")))
        return call_end(&c, NULL);
    for (Py_ssize_t i = 0; i < c_P.n / 3; i++)
        project_core(c_P.data + 3 * i, cam.data, out.data + 2 * i, out.data + 2 * i + 1);
    return call_end(&c, Py_NewRef(Py_None));
}

static PyObject *k_seen(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* seen(xyz, normal, c_M_o, camera, size, margin, min_cos, out) -> rows: the rows of the dots the
     * camera sees, their pixels into out (N,2), in order */
    Call c;
    Doubles xyz, normal, M, cam, size, out;
    double margin, min_cos;
    if (!(call_begin(&c, "seen", args, nargs, 8) && arg_doubles(&c, 0, "xyz", &xyz)
          && arg_doubles(&c, 1, "normal", &normal) && arg_doubles(&c, 2, "c_M_o", &M)
          && arg_doubles(&c, 3, "camera", &cam) && arg_doubles(&c, 4, "size", &size)
          && arg_doubles_out(&c, 7, "out", &out) && arg_double(&c, 5, &margin) && arg_double(&c, 6, &min_cos)
          && arg_sizes(&c, xyz.n % 3 == 0 && normal.n == xyz.n && M.n == 16 && cam.n == CAMERA_SIZE && size.n == 2
                               && out.n == 2 * (xyz.n / 3),
                       "xyz and normal (N,3), c_M_o (4,4), camera (19,), size (2,), out (N,2)")))
        return call_end(&c, NULL);
    Py_ssize_t n = xyz.n / 3, *rows = call_work(&c, sizeof(Py_ssize_t) * (size_t)(n ? n : 1));
    if (!rows)
        return call_end(&c, NULL);
    Py_ssize_t kept = seen_core(xyz.data, normal.data, n, M.data, cam.data, size.data, margin, min_cos, out.data, rows);
    return call_end(&c, index_list(rows, kept));
}
