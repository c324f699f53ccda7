/* Tag corners (python.py's seventh section, for vision.tags): each side's edge located along its
 * normal at sixteen points, a line fitted to them, each corner where its two sides' lines meet. */
#include "kernels.h"

#include <math.h>
#include <string.h>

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

/* ------------------------------------------------------------------------------------------ */
/* The wrapper */

static PyObject *k_refine_quads(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* refine_quads(image, reach, out): the quads (T,4,2) refined in out */
    Call c;
    Image image;
    Doubles reach, out;
    if (!(call_begin(&c, "refine_quads", args, nargs, 3) && arg_image(&c, 0, "the image", &image)
          && arg_doubles(&c, 1, "reach", &reach) && arg_doubles_out(&c, 2, "out", &out)
          && arg_sizes(&c, out.n == 8 * reach.n && image.h >= 1 && image.w >= 1,
                       "reach (T,), out (T,4,2), a non-empty image")))
        return call_end(&c, NULL);
    for (Py_ssize_t t = 0; t < reach.n; t++)
        refine_quad(image.data, image.h, image.w, out.data + 8 * t, reach.data[t]);
    return call_end(&c, Py_NewRef(Py_None));
}
