/* What the families of kernels share: the plain C functions one family's file lends another.
 * Matrices are row-major; a camera is Camera.kernel_parameters (19 doubles: model 0 pinhole,
 * 1 OpenCV, 2 ViSP, 3 fisheye; kud, kdu, u0, v0, px, py, then OpenCV's 12 coefficients k1 k2 p1 p2 k3 k4 k5
 * k6 s1 s2 s3 s4, or a fisheye's k1 k2 k3 k4).
 *
 * The module is one translation unit: module.c includes every file, so that the compiler sees all
 * the functions at once, as it saw the single file they were split from, and everything is static.
 * Compiled apart, the pose's kernels ran 7 to 16 % more instructions: the LU solve no longer
 * specialised for six unknowns, θu, L_ω and the 6x6 inverse no longer inlined into their callers.
 */
#ifndef VSERVO_KERNELS_H
#define VSERVO_KERNELS_H

#include "args.h"

enum { CAMERA_SIZE = 19 };

/* se3.c: SE(3) and θu, and the small dense linear algebra */
static void rotation(const double w[3], double R[9]);
static void thetau(const double R[9], double out[3]);
static void L_omega(const double w[3], double L[9]);
static int solve(double *A, double *b, int n);
static int inverse6(const double *A, double *out);
static void rigid_inverse(const double *M, double *out);
static int damped_least_squares_core(const double *J, const double *V, Py_ssize_t nq, double damping, int relative,
                                     double *out);

/* camera.c */
static void normalize_core(const double *uv, Py_ssize_t n, const double *cam, long iterations, double *x,
                           double *work);
static void project_core(const double c[3], const double *cam, double *u, double *v);

#endif
