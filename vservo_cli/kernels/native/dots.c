/* The dot measure (python.py's third section, the paper's section 3.1): the 8-connected region
 * nearest a dot's expected centre in its window, its grey levels inside and around, its weighted
 * centroid; by following the border of the region under the centre where it passes the tests, by
 * labelling every pixel as OpenCV does otherwise. */
#include "kernels.h"

#include <math.h>
#include <string.h>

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

/* the tests of python.measure on a candidate region: large enough, of the expected area, not cut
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

typedef struct {
    double u, v, area, fg, bg, fill;
} Dot;

/* python.measure on the window win (w x h, its corner at (x0, y0) in the image): the dot nearest
 * (cx, cy) into *dot. With `trace`, the region is the one under the centre, found by following its
 * border (`trace_region`), when it is acceptable; otherwise, and without `trace`, every pixel of the
 * window is labelled (`nearest_region`), with the arithmetic of OpenCV's connected components,
 * masked mean and moments, and NumPy's median: python.measure's bit for bit. Returns 1 for a dot,
 * 0 for none, -1 out of memory. */
static int measure_core(const unsigned char *win, int w, int h, long x0, long y0, double cx, double cy, double fg,
                        double bg, int has_area, double area, double area_ratio, double min_fill, int at_border,
                        int trace, Dot *dot)
{
    int n = w * h;
    /* labels, parent (4 bytes each a pixel), four ints a row, then region, grown, ring, tmp */
    char *buffer = scratch_for((size_t)n * 12 + (size_t)h * 16 + 4);
    if (!buffer)
        return -1;
    int *labels = (int *)buffer, *parent = labels + n;
    int *rowmin = parent + n + 1, *rowmax = rowmin + h, *rowlo = rowmax + h, *rowhi = rowlo + h;
    unsigned char *region = (unsigned char *)(rowhi + h), *grown = region + n, *ring = grown + n, *tmp = ring + n;
    /* a grey level v (a whole number) is above the level exactly when it is above its floor */
    double level = 0.5 * (fg + bg);
    int above = isnan(level) || level >= 255 ? 255 : (level < 0 ? -1 : (int)floor(level));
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
        if (found <= 0)
            return found;
    }
    double new_fg, new_bg = bg, m[3];
    int by0 = g.top > 3 ? g.top - 3 : 0, by1 = g.bottom + 3 < h ? g.bottom + 3 : h - 1;
    if (spans)
        measure_spans(win, w, h, &g, rowmin, rowmax, by0, by1, rowlo, rowhi, &new_fg, &new_bg, m);
    else
        measure_mask(win, w, h, &g, region, grown, ring, tmp, by0, by1, rowlo, rowhi, &new_fg, &new_bg, m);
    if (new_fg - new_bg < 10 || !(m[0] > 0))
        return 0;
    double m00 = m[0], m10 = m[1], m01 = m[2];
    dot->u = x0 + m10 / m00, dot->v = y0 + m01 / m00, dot->area = (double)g.area;
    dot->fg = new_fg, dot->bg = new_bg, dot->fill = ellipse_fill(&g);
    return 1;
}

/* ------------------------------------------------------------------------------------------ */
/* The wrapper */

static PyObject *k_measure(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* measure(win, x0, y0, cx, cy, fg, bg, area or None, area_ratio, min_fill, at_border, trace)
     * -> None or (u, v, area, fg, bg, fill); win a C-contiguous uint8 copy of the image's pixels from
     * column x0, row y0 */
    Call c;
    Image win;
    long x0, y0;
    double cx, cy, fg, bg, area, area_ratio, min_fill;
    int has_area, at_border, trace;
    if (!(call_begin(&c, "measure", args, nargs, 12) && arg_image(&c, 0, "the window", &win) && arg_long(&c, 1, &x0)
          && arg_long(&c, 2, &y0) && arg_double(&c, 3, &cx) && arg_double(&c, 4, &cy) && arg_double(&c, 5, &fg)
          && arg_double(&c, 6, &bg) && arg_optional_double(&c, 7, &area, &has_area) && arg_double(&c, 8, &area_ratio)
          && arg_double(&c, 9, &min_fill) && arg_bool(&c, 10, &at_border) && arg_bool(&c, 11, &trace)
          && arg_sizes(&c, win.h >= 1 && win.w >= 1 && win.h * win.w <= (1 << 26), "an empty or huge window")))
        return call_end(&c, NULL);
    Dot dot;
    int found = measure_core(win.data, (int)win.w, (int)win.h, x0, y0, cx, cy, fg, bg, has_area, area, area_ratio,
                             min_fill, at_border, trace, &dot);
    if (found < 0)
        return call_end(&c, PyErr_NoMemory());
    if (!found)
        return call_end(&c, Py_NewRef(Py_None));
    return call_end(&c, Py_BuildValue("dddddd", dot.u, dot.v, dot.area, dot.fg, dot.bg, dot.fill));
}
