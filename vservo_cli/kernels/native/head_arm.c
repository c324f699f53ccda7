/* The head (python.py's fifth section, the paper's section 2.6) and the arm's plant: the camera of
 * the pan-tilt head at its joint angles, the head's rates from the centring law's, and one period
 * of the arm's actuators. */
#include "kernels.h"

#include <math.h>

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

/* python.pantilt: out (4,4) = R(pan_axis, a) · pan_M_tilt · R(tilt_axis, b) · tilt_M_c */
static void pantilt_core(const double *pan_axis, double a, const double *pan_M_tilt, const double *tilt_axis, double b,
                         const double *tilt_M_c, double *out)
{
    double tilt_c[16], mid[16];
    rotate_then(tilt_axis, b, tilt_M_c, tilt_c); /* R(tilt) · tilt_M_c */
    matmul4(pan_M_tilt, tilt_c, mid);            /* pan_M_tilt · … */
    rotate_then(pan_axis, a, mid, out);          /* R(pan) · … */
}

/* python.head_rates, eqs. (32)-(34): the pan and tilt rates (out, as the encoders count them, the
 * scales s_pan and s_tilt) whose rotation of the camera has the wanted (ω_x, ω_y), the 2x2 system
 * by Cramer's rule; 0 when the two axes are nearly parallel in the image (the caller's least squares
 * then). a: the pan joint's angle, M: pt_M_cc, T: pan_M_tilt. */
static int head_rates_core(const double omega[2], const double *M, double a, const double *pan, const double *T,
                           const double *tilt, double s_pan, double s_tilt, double out[2])
{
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
        double w0 = omega[0], w1 = omega[1];
        out[0] = (cd * w0 - cb * w1) / det / s_pan;
        out[1] = (ca * w1 - cc * w0) / det / s_tilt;
    }
    return ok;
}

/* python.arm_step after the plant's delay line, for n joints: the dead band, the gains, the
 * saturation, the lag (alpha = 1 − exp(−dt/lag), or 0 for none), the noise (a velocity per joint, or
 * NULL), then q integrated within the limits; q, applied and limit (1 at a joint that ran into its
 * stop) updated in place. */
static void arm_step_core(const double *cmd, const double *gains, Py_ssize_t n, double dead_band, double saturation,
                          double alpha, const double *noise, double dt, double *q, const double *lo, const double *up,
                          double *applied, double *limit)
{
    for (Py_ssize_t j = 0; j < n; j++) {
        double c = cmd[j];
        if (dead_band != 0.0 && fabs(c) < dead_band)
            c = 0.0;
        c = c * gains[j];
        if (isfinite(saturation)) /* np.maximum, np.minimum: a NaN stays */
            c = isnan(c) ? c : (c < -saturation ? -saturation : (c > saturation ? saturation : c));
        applied[j] = alpha > 0.0 ? applied[j] + alpha * (c - applied[j]) : c;
        double v = noise ? applied[j] + noise[j] : applied[j];
        double next = q[j] + v * dt;
        int at = next < lo[j] || next > up[j];
        limit[j] = at;
        q[j] = isnan(next) ? next : (next < lo[j] ? lo[j] : (next > up[j] ? up[j] : next));
        if (at)
            applied[j] = 0.0;
    }
}

/* ------------------------------------------------------------------------------------------ */
/* The wrappers */

static PyObject *k_pantilt(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* pantilt(pan_axis, a, pan_M_tilt, tilt_axis, b, tilt_M_c, out): out (4,4) = pt_M_c */
    Call c;
    Doubles pan_axis, pan_M_tilt, tilt_axis, tilt_M_c, out;
    double a, b;
    if (!(call_begin(&c, "pantilt", args, nargs, 7) && arg_doubles(&c, 0, "pan_axis", &pan_axis)
          && arg_doubles(&c, 2, "pan_M_tilt", &pan_M_tilt) && arg_doubles(&c, 3, "tilt_axis", &tilt_axis)
          && arg_doubles(&c, 5, "tilt_M_c", &tilt_M_c) && arg_doubles_out(&c, 6, "out", &out)
          && arg_double(&c, 1, &a) && arg_double(&c, 4, &b)
          && arg_sizes(&c, pan_axis.n == 3 && pan_M_tilt.n == 16 && tilt_axis.n == 3 && tilt_M_c.n == 16 && out.n == 16,
                       "axes (3,), transforms and out (4,4)")))
        return call_end(&c, NULL);
    pantilt_core(pan_axis.data, a, pan_M_tilt.data, tilt_axis.data, b, tilt_M_c.data, out.data);
    return call_end(&c, Py_NewRef(Py_None));
}

static PyObject *k_head_rates(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* head_rates(omega, pt_M_cc, a, pan_axis, pan_M_tilt, tilt_axis, pan_scale, tilt_scale, out) -> bool:
     * out (2,) the rates; False when the two axes are nearly parallel in the image */
    Call c;
    Doubles omega, M, pan, T, tilt, out;
    double a, s_pan, s_tilt;
    if (!(call_begin(&c, "head_rates", args, nargs, 9) && arg_doubles(&c, 0, "omega", &omega)
          && arg_doubles(&c, 1, "pt_M_cc", &M) && arg_doubles(&c, 3, "pan_axis", &pan)
          && arg_doubles(&c, 4, "pan_M_tilt", &T) && arg_doubles(&c, 5, "tilt_axis", &tilt)
          && arg_doubles_out(&c, 8, "out", &out) && arg_double(&c, 2, &a) && arg_double(&c, 6, &s_pan)
          && arg_double(&c, 7, &s_tilt)
          && arg_sizes(&c, omega.n == 2 && M.n == 16 && pan.n == 3 && T.n == 16 && tilt.n == 3 && out.n == 2,
                       "omega (2,), transforms (4,4), axes (3,), out (2,)")))
        return call_end(&c, NULL);
    int ok = head_rates_core(omega.data, M.data, a, pan.data, T.data, tilt.data, s_pan, s_tilt, out.data);
    return call_end(&c, PyBool_FromLong(ok));
}

static PyObject *k_arm_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    /* arm_step(cmd, gains, dead_band, saturation, alpha, noise or None, dt, q, lower, upper, applied,
     * limit): q, applied and limit (nq,) updated in place */
    Call c;
    Doubles cmd, gains, noise, q, lower, upper, applied, limit;
    double dead_band, saturation, alpha, dt;
    int with_noise;
    if (!(call_begin(&c, "arm_step", args, nargs, 12) && arg_doubles(&c, 0, "cmd", &cmd)
          && arg_doubles(&c, 1, "gains", &gains) && arg_doubles_out(&c, 7, "q", &q)
          && arg_doubles(&c, 8, "lower", &lower)
          && arg_doubles(&c, 9, "upper", &upper) && arg_doubles_out(&c, 10, "applied", &applied)
          && arg_doubles_out(&c, 11, "limit", &limit) && arg_optional_doubles(&c, 5, "noise", &noise, &with_noise)
          && arg_double(&c, 2, &dead_band) && arg_double(&c, 3, &saturation) && arg_double(&c, 4, &alpha)
          && arg_double(&c, 6, &dt)))
        return call_end(&c, NULL);
    Py_ssize_t n = cmd.n;
    if (!arg_sizes(&c,
                   gains.n == n && q.n == n && lower.n == n && upper.n == n && applied.n == n && limit.n == n
                       && (!with_noise || noise.n == n),
                   "every array (nq,)"))
        return call_end(&c, NULL);
    arm_step_core(cmd.data, gains.data, n, dead_band, saturation, alpha, with_noise ? noise.data : NULL, dt, q.data,
                  lower.data, upper.data, applied.data, limit.data);
    return call_end(&c, Py_NewRef(Py_None));
}
