/* What the families of kernels share: the plain C functions one family's file lends another, and
 * every family's wrappers, which module.c lists. Matrices are row-major; a camera is
 * Camera.kernel_parameters (19 doubles: model 0 pinhole, 1 OpenCV, 2 ViSP; kud, kdu, u0, v0, px, py,
 * then OpenCV's 12 coefficients k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4). */
#ifndef VSERVO_KERNELS_H
#define VSERVO_KERNELS_H

#include "args.h"

enum { CAMERA_SIZE = 19 };

/* se3.c: SE(3) and θu, and the small dense linear algebra */
void rotation(const double w[3], double R[9]);
void thetau(const double R[9], double out[3]);
void L_omega(const double w[3], double L[9]);
int solve(double *A, double *b, int n);
int inverse6(const double *A, double *out);

/* camera.c */
void normalize_core(const double *uv, Py_ssize_t n, const double *cam, long iterations, double *x, double *work);
void project_core(const double c[3], const double *cam, double *u, double *v);

/* The wrappers, METH_FASTCALL, one a routine of python.py */
#define KERNEL(name) PyObject *k_##name(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
KERNEL(rotation);
KERNEL(thetau);
KERNEL(inverse);
KERNEL(damped_least_squares);
KERNEL(normalize);
KERNEL(project);
KERNEL(seen);
KERNEL(measure);
KERNEL(posit);
KERNEL(refine_lm);
KERNEL(pose_std);
KERNEL(degenerate);
KERNEL(pose_warm);
KERNEL(warm_run);
KERNEL(pantilt);
KERNEL(head_rates);
KERNEL(arm_step);
KERNEL(ik_gantry6);
KERNEL(ik_rov_arm6);
KERNEL(ik_select);
KERNEL(refine_quads);
KERNEL(housing_normalized);
KERNEL(housing_rays);

#endif
