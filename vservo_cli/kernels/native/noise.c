/* What the dot tracker adds to a projected dot (python.py's section on sim.centroid_noise, the
 * feature-level observer): each dot's ellipse under the pinhole in closed form, the matrix L of its
 * error, and one frame's error with the rendering part's state carried on along the dot's path. */
#include "kernels.h"

#include <math.h>
#include <string.h>

enum { NOISE_SIZE = 21, STATE_COLUMNS = 17, SHAPE_SIZE = 10 };

static double clamped(double x, double lo, double hi) /* NumPy's minimum(maximum(x, lo), hi): NaN passes */
{
    x = x < lo ? lo : x;
    return x > hi ? hi : x;
}

/* python.disc_ellipses of one disc (centre P, unit normal n in the camera frame, radius): the
 * ellipse's centroid shift (px), its minor axis, its semi-major axis (px) and the obliquity's cosine */
static void disc_ellipse(double px, double py, const double P[3], const double n[3], double radius, double shift[2],
                         double minor[2], double *radius_px, double *cos_out)
{
    static const int I[6] = {0, 0, 1, 0, 1, 2}, J[6] = {0, 1, 1, 2, 2, 2};
    static const double diagonal[6] = {1.0, 0.0, 1.0, 0.0, 0.0, 1.0};
    double d = n[0] * P[0] + n[1] * P[1] + n[2] * P[2], PP = P[0] * P[0] + P[1] * P[1] + P[2] * P[2], q[6];
    for (int k = 0; k < 6; k++)
        q[k] = (d * d) * diagonal[k] - d * (n[I[k]] * P[J[k]] + P[I[k]] * n[J[k]])
               + (PP - radius * radius) * (n[I[k]] * n[J[k]]);
    double a = q[0], b = q[1], c = q[2], b1 = q[3], b2 = q[4], f = q[5];
    double det = a * c - b * b;
    double x0 = (b * b2 - c * b1) / det, y0 = (b * b1 - a * b2) / det;
    double at_centre = f + b1 * x0 + b2 * y0;
    a = a / (px * px), b = b / (px * py), c = c / (py * py);
    double smallest = (a + c) / 2 - hypot((a - c) / 2, b);
    double angle = 0.5 * atan2(2 * b, a - c);
    shift[0] = (x0 - P[0] / P[2]) * px;
    shift[1] = (y0 - P[1] / P[2]) * py;
    minor[0] = cos(angle), minor[1] = sin(angle);
    *radius_px = sqrt(-at_centre / smallest);
    *cos_out = -d / sqrt(PP);
}

/* python.centroid_mixing of one ellipse: L (2x4, row-major) at image noise level_px */
static void centroid_mixing_one(const double *noise, const double minor[2], double radius_px, double cos_, double level_px,
                                double L[8])
{
    double log_r = log(clamped(radius_px, noise[12], noise[13]) / noise[20]);
    double log_c = log(clamped(cos_, noise[14], noise[15]));
    double sigma[4];
    for (int k = 0; k < 4; k++)
        sigma[k] = exp(noise[k] + noise[4 + k] * log_r - noise[8 + k] * log_c) * (k % 2 ? level_px / noise[19] : 1.0);
    double cc = minor[0] * minor[0], ss = minor[1] * minor[1], cs = minor[0] * minor[1];
    for (int part = 0; part < 2; part++) { /* render, noise */
        double s_minor = sigma[part], s_major = sigma[2 + part];
        L[2 * part] = s_minor * cc + s_major * ss;
        L[2 * part + 1] = L[4 + 2 * part] = (s_minor - s_major) * cs;
        L[4 + 2 * part + 1] = s_minor * ss + s_major * cc;
    }
}

/* python.dot_noise: out (k, 2), state (N, STATE_COLUMNS) and shape (SHAPE_SIZE) updated */
static void dot_noise_core(const double *noise, double px, double py, double level_px, const double *discs,
                           const double *M, const double *rows, Py_ssize_t k, const double *uv, const double *draws,
                           double *state, Py_ssize_t N, double *shape, double shape_px, double shape_rad, double *out)
{
    int held = shape[0] == 1.0;
    if (held) {
        Py_ssize_t members = 0;
        for (Py_ssize_t r = 0; r < N; r++)
            members += state[STATE_COLUMNS * r + 16] != 0.0;
        held = members == k;
    }
    double largest = 0.0;
    for (Py_ssize_t i = 0; held && i < k; i++) {
        const double *row = state + STATE_COLUMNS * (Py_ssize_t)rows[i];
        held = row[16] != 0.0;
        for (int j = 0; held && j < 2; j++) {
            double e = fabs(uv[2 * i + j] - row[4 + j]);
            largest = e > largest || isnan(e) ? e : largest;
        }
    }
    held = held && largest <= shape_px;
    largest = 0.0;
    for (int i = 0; held && i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double e = fabs(M[4 * i + j] - shape[1 + 3 * i + j]);
            largest = e > largest || isnan(e) ? e : largest;
        }
    held = held && largest <= shape_rad;
    if (!held) {
        for (Py_ssize_t r = 0; r < N; r++)
            state[STATE_COLUMNS * r + 16] = 0.0;
        for (Py_ssize_t i = 0; i < k; i++) {
            const double *disc = discs + 7 * (Py_ssize_t)rows[i];
            double *row = state + STATE_COLUMNS * (Py_ssize_t)rows[i];
            double P[3], n[3], minor[2], radius_px, cos_;
            for (int a = 0; a < 3; a++) {
                P[a] = M[4 * a] * disc[0] + M[4 * a + 1] * disc[1] + M[4 * a + 2] * disc[2] + M[4 * a + 3];
                n[a] = M[4 * a] * disc[3] + M[4 * a + 1] * disc[4] + M[4 * a + 2] * disc[5];
            }
            disc_ellipse(px, py, P, n, disc[6], row + 6, minor, &radius_px, &cos_);
            centroid_mixing_one(noise, minor, radius_px, cos_, level_px, row + 8);
            row[4] = uv[2 * i], row[5] = uv[2 * i + 1], row[16] = 1.0;
        }
        shape[0] = 1.0;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                shape[1 + 3 * i + j] = M[4 * i + j];
    }
    for (Py_ssize_t i = 0; i < k; i++) {
        double *row = state + STATE_COLUMNS * (Py_ssize_t)rows[i];
        double moved = hypot(uv[2 * i] - row[0], uv[2 * i + 1] - row[1]);
        double rho = exp(fmin(moved, 1e9) / -noise[16]); /* NaN, never seen: 0 */
        double root = sqrt(1.0 - rho * rho);
        double zw[4] = {rho * row[2] + root * draws[i], rho * row[3] + root * draws[k + i], draws[2 * k + i],
                        draws[3 * k + i]};
        for (int a = 0; a < 2; a++) {
            const double *L = row + 8 + 4 * a;
            double error = L[0] * zw[0] + L[1] * zw[1] + L[2] * zw[2] + L[3] * zw[3] + noise[17 + a];
            out[2 * i + a] = row[6 + a] + error;
        }
        row[2] = zw[0], row[3] = zw[1];
        row[0] = uv[2 * i], row[1] = uv[2 * i + 1];
    }
}

/* ------------------------------------------------------------------------------------------ */
/* The wrapper */

static PyObject *k_dot_noise(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* dot_noise(noise, px, py, level_px, discs, c_M_o, rows, uv, draws, state, shape, shape_px, shape_rad,
     * out): out (k, 2) what the tracker adds to the dots' projections; state and shape updated */
    Call c;
    Doubles noise, discs, M, rows, uv, draws, state, shape, out;
    double px, py, level_px, shape_px, shape_rad;
    if (!(call_begin(&c, "dot_noise", args, nargs, 14) && arg_doubles(&c, 0, "noise", &noise)
          && arg_double(&c, 1, &px) && arg_double(&c, 2, &py) && arg_double(&c, 3, &level_px)
          && arg_doubles(&c, 4, "discs", &discs) && arg_doubles(&c, 5, "c_M_o", &M) && arg_doubles(&c, 6, "rows", &rows)
          && arg_doubles(&c, 7, "uv", &uv) && arg_doubles(&c, 8, "draws", &draws)
          && arg_doubles_out(&c, 9, "state", &state) && arg_doubles_out(&c, 10, "shape", &shape)
          && arg_double(&c, 11, &shape_px) && arg_double(&c, 12, &shape_rad) && arg_doubles_out(&c, 13, "out", &out)))
        return call_end(&c, NULL);
    Py_ssize_t N = discs.n / 7, k = rows.n;
    int ok = noise.n == NOISE_SIZE && discs.n == 7 * N && state.n == STATE_COLUMNS * N && shape.n == SHAPE_SIZE
             && M.n == 16 && uv.n == 2 * k && draws.n == 4 * k && out.n == 2 * k;
    for (Py_ssize_t i = 0; ok && i < k; i++)
        ok = rows.data[i] >= 0 && rows.data[i] < (double)N && rows.data[i] == floor(rows.data[i]);
    if (!arg_sizes(&c, ok, "noise (21,), discs (N,7), c_M_o (4,4), rows (k,) within N, uv (k,2), draws (4,k), "
                           "state (N,17), shape (10,), out (k,2)"))
        return call_end(&c, NULL);
    dot_noise_core(noise.data, px, py, level_px, discs.data, M.data, rows.data, k, uv.data, draws.data, state.data, N,
                   shape.data, shape_px, shape_rad, out.data);
    return call_end(&c, Py_NewRef(Py_None));
}
