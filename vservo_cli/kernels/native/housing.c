/* A camera behind a port (python.py's last section, core/housing.py): its rays refracted at the
 * port's two surfaces, flat or a dome, from the camera out and, by search, back from a point. */
#include "kernels.h"

#include <math.h>

/* housing parameters: kind (1 flat, 2 dome), medium index, glass index, thickness, distance,
 * normal (3), radius, offset (3), the number K of a flat port's outer layers and each one's
 * thickness and index: Housing.kernel_parameters, 13 + 2K values */
enum { HOUSING_SIZE = 13, MAX_OUTER_LAYERS = 7 };

/* the flat port's layers from the camera out: thickness and index of each, the glass first */
static int flat_layers(const double *h, double thickness[], double index[])
{
    int n = 1 + (int)h[12];
    thickness[0] = h[3], index[0] = h[2];
    for (int i = 1; i < n; i++)
        thickness[i] = h[13 + 2 * (i - 1)], index[i] = h[14 + 2 * (i - 1)];
    return n;
}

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
    if (h[0] == 1.0) { /* from plane to parallel plane, the layers' in turn */
        const double *a = h + 5;
        double t[1 + MAX_OUTER_LAYERS], index[1 + MAX_OUTER_LAYERS];
        int layers = flat_layers(h, t, index);
        double depth = h[4], scale = depth / dot3(d, a), before = 1.0;
        for (int k = 0; k < 3; k++)
            origin[k] = scale * d[k];
        for (int i = 0; i < layers; i++) {
            refract3(d, a, before, index[i], g);
            depth += t[i], before = index[i];
            double s = (depth - dot3(origin, a)) / dot3(g, a);
            for (int k = 0; k < 3; k++)
                origin[k] += s * g[k], d[k] = g[k];
        }
        refract3(d, a, before, n_m, dir);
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
    double d0 = h[4], t = 0.0, lengths[3 + MAX_OUTER_LAYERS], indices[3 + MAX_OUTER_LAYERS];
    int layers = flat_layers(h, lengths + 1, indices + 1), spans = layers + 2;
    for (int i = 0; i < layers; i++)
        t += lengths[1 + i];
    lengths[0] = d0, indices[0] = 1.0, lengths[spans - 1] = z - d0 - t, indices[spans - 1] = h[1];
    double lo = 0.0, hi = 1.0, s = r / hypot(r, z);
    for (int it = 0; it < 100; it++) {
        double f = -r, df = 0.0;
        for (int k = 0; k < spans; k++) {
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

/* python.housing_normalized on plain arrays: out (n,2) the normalised coordinates of the in-air
 * rays reaching the points c_P (n,3) through the port h; NaN for a point no forward ray reaches */
static void housing_normalized_core(const double *h, const double *c_P, Py_ssize_t n, double *out)
{
    for (Py_ssize_t i = 0; i < n; i++) {
        const double *P = c_P + 3 * i;
        double dir[3], origin[3], medium[3], to_point[3], off = 0.0;
        if (h[0] == 1.0)
            flat_direction(h, P, dir);
        else
            dome_direction(h, P, dir);
        double x = dir[0] / dir[2], y = dir[1] / dir[2];
        housing_ray(h, x, y, origin, medium);
        for (int k = 0; k < 3; k++)
            to_point[k] = P[k] - origin[k];
        double along = dot3(to_point, medium);
        for (int k = 0; k < 3; k++)
            off += (to_point[k] - along * medium[k]) * (to_point[k] - along * medium[k]);
        int forward = dir[2] > 0 && along > 0 && sqrt(off) <= 1e-9 * (1.0 + sqrt(dot3(P, P)));
        out[2 * i] = forward ? x : NAN, out[2 * i + 1] = forward ? y : NAN;
    }
}

/* ------------------------------------------------------------------------------------------ */
/* The wrappers */

/* a flat or dome port's parameters of as many values as its outer layers take (none for a dome) */
static int housing_sized(const Doubles *h)
{
    if (h->n < HOUSING_SIZE || !(h->data[0] == 1.0 || h->data[0] == 2.0))
        return 0;
    double k = h->data[12];
    return k >= 0 && k <= MAX_OUTER_LAYERS && k == floor(k) && (h->data[0] == 1.0 || k == 0)
           && h->n == HOUSING_SIZE + 2 * (Py_ssize_t)k;
}

static PyObject *k_housing_normalized(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* housing_normalized(housing, c_P, out): out (N,2) the normalised coordinates of the in-air rays
     * reaching the points c_P (N,3) */
    Call c;
    Doubles h, c_P, out;
    if (!(call_begin(&c, "housing_normalized", args, nargs, 3) && arg_doubles(&c, 0, "housing", &h)
          && arg_doubles(&c, 1, "c_P", &c_P) && arg_doubles_out(&c, 2, "out", &out)
          && arg_sizes(&c,
                       housing_sized(&h) && c_P.n % 3 == 0 && out.n == 2 * (c_P.n / 3),
                       "housing (13 + 2K,) of a flat or dome port of K outer layers (K <= 7), c_P (N,3), out (N,2)")))
        return call_end(&c, NULL);
    housing_normalized_core(h.data, c_P.data, c_P.n / 3, out.data);
    return call_end(&c, Py_NewRef(Py_None));
}

static PyObject *k_housing_rays(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* housing_rays(housing, xy, origin, direction): for each normalised point xy (N,2), where its ray
     * leaves the port (origin, N,3) and its unit direction in the medium (direction, N,3) */
    Call c;
    Doubles h, xy, origin, direction;
    if (!(call_begin(&c, "housing_rays", args, nargs, 4) && arg_doubles(&c, 0, "housing", &h)
          && arg_doubles(&c, 1, "xy", &xy) && arg_doubles_out(&c, 2, "origin", &origin)
          && arg_doubles_out(&c, 3, "direction", &direction)
          && arg_sizes(&c,
                       housing_sized(&h) && xy.n % 2 == 0 && origin.n == 3 * (xy.n / 2) && direction.n == origin.n,
                       "housing (13 + 2K,) of a flat or dome port of K outer layers (K <= 7), xy (N,2), origin and "
                       "direction (N,3)")))
        return call_end(&c, NULL);
    for (Py_ssize_t i = 0; i < xy.n / 2; i++)
        housing_ray(h.data, xy.data[2 * i], xy.data[2 * i + 1], origin.data + 3 * i, direction.data + 3 * i);
    return call_end(&c, Py_NewRef(Py_None));
}
