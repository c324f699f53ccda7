/* vservo's compiled kernels, the module vservo_cli.kernels._native: the inner loops on tiny arrays
 * where NumPy's per-call overhead is the cost (issue 14). Each routine is the C twin of the function
 * of the same name in vservo_cli/kernels/python.py, which stays the reference and the fallback
 * (vservo_cli/kernels/__init__.py chooses; VSERVO_PURE_PYTHON=1 asks for Python; compiled.py makes
 * the buffers). The arithmetic follows the Python line by line, so results agree to rounding. One
 * file a section of python.py:
 *
 *   se3.c       rotation              python.rotation      Rodrigues' formula
 *               thetau                python.thetau        θu of rotations
 *               inverse               python.inverse       the rigid inverse, by Rᵀ
 *               damped_least_squares  python.damped_least_squares  eq. (9)'s q̇, ik_numeric's step
 *   camera.c    normalize             python.normalize     pixels to normalised coordinates, distortion removed
 *               project               python.project       camera-frame points to pixels, distortion applied
 *               seen                  python.seen          the dots the camera sees and their pixels
 *   dots.c      measure               python.measure       one dot: threshold, region, grey levels, centroid
 *   pose.c      posit                 python.posit         DeMenthon's POSIT iterations (the pose from scratch)
 *               refine_lm             python.refine_lm     Lowe's Levenberg-Marquardt refinement (section 3.1)
 *               pose_std              python.pose_std      σ of (t, θu) from the Gauss-Newton normal matrix
 *               degenerate            python.degenerate    whether points fix no pose: not finite, or on a line
 *               pose_warm             python.pose_warm     a frame warm-started: checks, undistortion, refine_lm, σ
 *               warm_run              python.warm_run      pose_warm over consecutive frames
 *   head_arm.c  pantilt               python.pantilt       the head's camera at its joint angles
 *               head_rates            python.head_rates    the head's rates from the centring law's, eqs. (32)-(34)
 *               arm_step              python.arm_step      the arm's actuators and integration (the simulator's)
 *   ik.c        ik_gantry6            python.ik_gantry6    closed-form inverse geometric models, eq. (30)
 *               ik_rov_arm6           python.ik_rov_arm6
 *               ik_select             python.ik_select     the branches within the joint limits, nearest first
 *               dls_chain             python.dls_chain     one start of any serial chain's damped least squares
 *   noise.c     dot_noise             python.dot_noise     what the dot tracker adds to a projected dot
 *   loop.c      feature_loop          experiment.loop      the feature-level closed loop, its iterations in one call
 *               feature_centre        experiment.loop      the head centred on the dots before a run
 *   tags.c      refine_quads          python.refine_quads  tags' corners fitted to their edges to sub-pixel
 *   housing.c   housing_normalized    python.housing_normalized  in-air rays to points behind a port
 *               housing_rays          python.housing_rays  rays out through a port
 *
 * args.c takes every wrapper's arguments (args.h); kernels.h is what the files share. The files are
 * one translation unit, this one (kernels.h says why), built against Python's limited API (3.11,
 * abi3): one binary for every later CPython.
 */
#include "kernels.h"

#include "args.c"
#include "se3.c"
#include "camera.c"
#include "dots.c"
#include "pose.c"
#include "head_arm.c"
#include "ik.c"
#include "noise.c"
#include "loop.c"
#include "tags.c"
#include "housing.c"

#define FASTCALL(name, doc) {#name, (PyCFunction)(void (*)(void))k_##name, METH_FASTCALL, doc}

static PyMethodDef methods[] = {
    FASTCALL(rotation, "rotation(x, y, z, out)"),
    FASTCALL(thetau, "thetau(R, out)"),
    FASTCALL(inverse, "inverse(a_M_b, out)"),
    FASTCALL(damped_least_squares, "damped_least_squares(J, V, damping, relative, out) -> bool"),
    FASTCALL(normalize, "normalize(uv, camera, iterations, out)"),
    FASTCALL(project, "project(c_P, camera, out)"),
    FASTCALL(seen, "seen(xyz, normal, c_M_o, camera, size, margin, min_cos, out) -> rows"),
    FASTCALL(measure, "measure(win, x0, y0, cx, cy, fg, bg, area, area_ratio, min_fill, at_border, trace)"),
    FASTCALL(posit, "posit(o_P, xy, A, B, normal, rank, iterations, out) -> count"),
    FASTCALL(refine_lm,
             "refine_lm(o_P, xy, c_M_o, px, py, max_iterations, gain_tol, out) -> (cost, iterations, converged)"),
    FASTCALL(pose_std, "pose_std(c_M_o, JtJ, cost, n, out) -> bool"),
    FASTCALL(degenerate, "degenerate(P, dim, tol) -> bool"),
    FASTCALL(pose_warm, "pose_warm(o_P, uv, camera, previous, rank_tol, restart_rms, with_std, out) -> (code, cost, "
                        "iterations, converged, std_ok)"),
    FASTCALL(warm_run, "warm_run(o_P, uv, ends, camera, previous, rank_tol, restart_rms, with_std, out) -> done"),
    FASTCALL(pantilt, "pantilt(pan_axis, a, pan_M_tilt, tilt_axis, b, tilt_M_c, out)"),
    FASTCALL(head_rates,
             "head_rates(omega, pt_M_cc, a, pan_axis, pan_M_tilt, tilt_axis, pan_scale, tilt_scale, out) -> bool"),
    FASTCALL(arm_step,
             "arm_step(cmd, gains, dead_band, saturation, alpha, noise, dt, q, lower, upper, applied, limit)"),
    FASTCALL(ik_gantry6, "ik_gantry6(m_M_e, q4_near, out) -> (branches, singular)"),
    FASTCALL(ik_rov_arm6, "ik_rov_arm6(m_M_e, q4_near, out) -> (branches, singular)"),
    FASTCALL(ik_select, "ik_select(Q, lower, upper, turn, ref) -> rows kept, nearest first"),
    FASTCALL(dls_chain, "dls_chain(chain, m_M_e, q, lower, upper, tol, max_iterations) -> (code, ratio)"),
    FASTCALL(dot_noise, "dot_noise(noise, px, py, level_px, discs, c_M_o, rows, uv, draws, state, shape, shape_px, "
                        "shape_rad, out)"),
    FASTCALL(refine_quads, "refine_quads(image, reach, out)"),
    FASTCALL(feature_loop, "feature_loop(p, state, first, draws, arm_draws, log) -> (code, status)"),
    FASTCALL(feature_centre, "feature_centre(p, q, head, iterations) -> bool"),
    FASTCALL(housing_normalized, "housing_normalized(housing, c_P, out)"),
    FASTCALL(housing_rays, "housing_rays(housing, xy, origin, direction)"),
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "_native",
    .m_doc = "vservo's compiled kernels: the twins of vservo_cli/kernels/python.py (vservo_cli/kernels/__init__.py).",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&module); }
