/* The inverse geometric model in closed form for the built-in arms (python.py's sixth section),
 * eq. (30): every branch of gantry6's and rov-arm6's, and the branches moved into the joint limits,
 * nearest a reference first. */
#include "kernels.h"

#include <math.h>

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
