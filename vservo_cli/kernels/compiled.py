"""The compiled kernels (`native/*.c`, built as `_native`) behind the signatures of their NumPy
references (`python.py`): the buffers made here, the results returned as the references return them.
Where a kernel covers only part of the inputs (six-row Jacobians, 8-bit windows) or declines a case
(nearly parallel head axes), the reference answers."""

import numpy as np

from vservo_cli.kernels import _native, python
from vservo_cli.kernels.python import (
    ArmStep,
    Blob,
    Branches,
    ChainRun,
    Refined,
    Seen,
    Selected,
    WarmPose,
    WarmRun,
)


def _c(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def rotation(thetau: np.ndarray) -> np.ndarray:
    x, y, z = thetau
    R = np.empty((3, 3))
    _native.rotation(x, y, z, R)
    return R


def thetau(R: np.ndarray) -> np.ndarray:
    out = np.empty(R.shape[:-1])
    _native.thetau(_c(R), out)
    return out


def inverse(a_M_b: np.ndarray) -> np.ndarray:
    out = np.empty((4, 4))
    _native.inverse(_c(a_M_b), out)
    return out


def damped_least_squares(J: np.ndarray, v: np.ndarray, damping: float, relative: bool = False) -> np.ndarray:
    if len(J) == 6:
        x = np.empty(J.shape[1])
        if _native.damped_least_squares(_c(J), _c(v), damping, relative, x):
            return x
    return python.damped_least_squares(J, v, damping, relative)


def normalize(cam, uv: np.ndarray, iterations: int) -> np.ndarray:
    x = np.empty(uv.shape)
    _native.normalize(np.ascontiguousarray(uv), cam.kernel_parameters, iterations, x)
    return x


def project(cam, c_P: np.ndarray) -> np.ndarray:
    uv = np.empty((len(c_P), 2))
    _native.project(np.ascontiguousarray(c_P), cam.kernel_parameters, uv)
    return uv


def seen(cam, xyz: np.ndarray, normal: np.ndarray, c_M_o: np.ndarray, margin: float, min_cos: float) -> Seen:
    uv = np.empty((len(xyz), 2))
    size = np.array([cam.width, cam.height], dtype=float)
    rows = _native.seen(_c(xyz), _c(normal), _c(c_M_o), cam.kernel_parameters, size, margin, min_cos, uv)
    return Seen(np.array(rows, dtype=np.intp), uv[: len(rows)])


def measure(
    win: np.ndarray, x0: int, y0: int, centre: np.ndarray, fg: float, bg: float, area: float | None,
    area_ratio: float, min_fill: float, at_border: bool, trace: bool = True,
) -> Blob | None:  # fmt: skip
    """python.measure; with ``trace``, the dot under the centre is found by following its border,
    the window's other pixels never visited (python.measure's labelling where that dot does not
    pass its tests, or there is none); without, python.measure's arithmetic bit for bit."""
    if win.dtype != np.uint8:
        return python.measure(win, x0, y0, centre, fg, bg, area, area_ratio, min_fill, at_border)
    found = _native.measure(
        np.ascontiguousarray(win), x0, y0, float(centre[0]), float(centre[1]), float(fg), float(bg),
        None if area is None else float(area), area_ratio, min_fill, at_border, trace,
    )  # fmt: skip
    return None if found is None else Blob(np.array(found[:2]), *found[2:])


def posit(
    o_P: np.ndarray, xy: np.ndarray, A: np.ndarray, B: np.ndarray, normal: np.ndarray, rank: int, iterations: int
) -> list[np.ndarray]:
    out = np.empty((4, 4, 4))
    return list(out[: _native.posit(_c(o_P), _c(xy), _c(A), _c(B), _c(normal), rank, iterations, out)])


def refine_lm(
    o_P: np.ndarray, xy: np.ndarray, c_M_o: np.ndarray, px: float, py: float, max_iterations: int, gain_tol: float
) -> Refined:
    out = np.empty(52)
    cost, iterations, converged = _native.refine_lm(
        _c(o_P), _c(xy), _c(c_M_o), float(px), float(py), int(max_iterations), float(gain_tol), out
    )
    return Refined(out[:16].reshape(4, 4), cost, iterations, out[16:].reshape(6, 6), converged)


def pose_std(c_M_o: np.ndarray, JtJ: np.ndarray, cost: float, n: int) -> np.ndarray | None:
    out = np.empty(6)
    return out if _native.pose_std(_c(c_M_o), _c(JtJ), float(cost), n, out) else None


def degenerate(P: np.ndarray, tol: float = python.RANK_TOL) -> bool:
    return _native.degenerate(_c(P), P.shape[1], tol)


def pose_warm(
    o_P: np.ndarray, uv: np.ndarray, cam, previous: np.ndarray, rank_tol: float, restart_rms: float, with_std: bool
) -> WarmPose:
    n = len(o_P)
    out = np.empty(58 + 2 * n)
    code, cost, iterations, converged, std_ok = _native.pose_warm(
        np.ascontiguousarray(o_P), np.ascontiguousarray(uv), cam.kernel_parameters, _c(previous),
        rank_tol, restart_rms, with_std, out,
    )  # fmt: skip
    if code in (1, 2):
        return WarmPose(code, None, None, None)
    refined = Refined(out[:16].reshape(4, 4), cost, iterations, out[16:52].reshape(6, 6), converged)
    return WarmPose(code, refined, out[52:58] if std_ok else None, out[58:].reshape(-1, 2))


WARM_RUN_SIZE = 25  # a frame of _native.warm_run's output: c_M_o (16), σ (6), cost, iterations, code


def warm_run(
    o_P: np.ndarray, uv: np.ndarray, ends: np.ndarray, cam, previous: np.ndarray, rank_tol: float,
    restart_rms: float, with_std: bool,
) -> WarmRun:  # fmt: skip
    out = np.empty((len(ends), WARM_RUN_SIZE))
    done = _native.warm_run(
        _c(o_P), _c(uv), _c(ends), cam.kernel_parameters, _c(previous), rank_tol, restart_rms, with_std, out,
    )  # fmt: skip
    out = out[:done]
    return WarmRun(
        done, out[:, 24].astype(int), out[:, :16].reshape(-1, 4, 4), out[:, 16:22], out[:, 22], out[:, 23].astype(int)
    )


def housing_normalized(housing, c_P: np.ndarray) -> np.ndarray:
    if housing.kind == "none":
        return python.housing_normalized(housing, c_P)
    c_P = _c(c_P).reshape(-1, 3)
    out = np.empty((len(c_P), 2))
    _native.housing_normalized(housing.kernel_parameters, c_P, out)
    return out


def housing_rays(housing, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if housing.kind == "none":
        return python.housing_rays(housing, xy)
    xy = _c(xy).reshape(-1, 2)
    origin, direction = np.empty((len(xy), 3)), np.empty((len(xy), 3))
    _native.housing_rays(housing.kernel_parameters, xy, origin, direction)
    return origin, direction


def pantilt(
    pan_axis: np.ndarray, a: float, pan_M_tilt: np.ndarray, tilt_axis: np.ndarray, b: float, tilt_M_c: np.ndarray
) -> np.ndarray:
    M = np.empty((4, 4))
    _native.pantilt(pan_axis, a, pan_M_tilt, tilt_axis, b, tilt_M_c, M)
    return M


def head_rates(
    omega: np.ndarray, pt_M_cc: np.ndarray, a: float, pan_axis: np.ndarray, pan_M_tilt: np.ndarray,
    tilt_axis: np.ndarray, pan_scale: float, tilt_scale: float,
) -> np.ndarray:  # fmt: skip
    rates = np.empty(2)
    if _native.head_rates(omega, pt_M_cc, a, pan_axis, pan_M_tilt, tilt_axis, pan_scale, tilt_scale, rates):
        return rates
    return python.head_rates(omega, pt_M_cc, a, pan_axis, pan_M_tilt, tilt_axis, pan_scale, tilt_scale)


def arm_step(
    cmd: np.ndarray, gains: np.ndarray, dead_band: float, saturation: float, alpha: float,
    noise: np.ndarray | None, dt: float, q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    applied: np.ndarray,
) -> ArmStep:  # fmt: skip
    q, applied, limit = q.copy(), applied.copy(), np.empty(len(q))
    _native.arm_step(
        np.ascontiguousarray(cmd), gains, dead_band, saturation, alpha, noise, dt, q, lower, upper, applied, limit
    )
    return ArmStep(q, applied, limit > 0.0)


def _closed_form(kernel, m_M_e: np.ndarray, q_near: np.ndarray | None) -> Branches:
    out = np.empty((8, 6))
    near = None if q_near is None else float(q_near[3])
    count, singular = kernel(_c(m_M_e), near, out)
    return Branches(out[:count], singular)


def ik_gantry6(m_M_e: np.ndarray, q_near: np.ndarray | None = None) -> Branches:
    return _closed_form(_native.ik_gantry6, m_M_e, q_near)


def ik_rov_arm6(m_M_e: np.ndarray, q_near: np.ndarray | None = None) -> Branches:
    return _closed_form(_native.ik_rov_arm6, m_M_e, q_near)


def ik_select(Q: np.ndarray, lower: np.ndarray, upper: np.ndarray, turn: np.ndarray, ref: np.ndarray) -> Selected:
    Q = np.array(Q, dtype=float)  # moved into the limits in place: a copy of the caller's
    if not len(Q):
        return Selected(np.zeros((0, len(lower))), [])
    return Selected(Q, _native.ik_select(Q, lower, upper, turn, _c(ref)))


def dls_chain(c, m_M_e: np.ndarray, q: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float,
              max_iterations: int) -> ChainRun:  # fmt: skip
    q = np.array(q, dtype=float)
    code, ratio = _native.dls_chain(c.packed, _c(m_M_e), q, _c(lower), _c(upper), tol, max_iterations)
    return ChainRun(q, code, ratio)


def dot_noise(noise, px, py, level_px, discs, c_M_o, rows, uv, draws, state, shape, shape_px, shape_rad) -> np.ndarray:
    out = np.empty((len(rows), 2))
    _native.dot_noise(noise, px, py, level_px, discs, _c(c_M_o), _c(rows), _c(uv), _c(draws), state, shape, shape_px,
                      shape_rad, out)  # fmt: skip
    return out


__all__ = [
    "arm_step",
    "damped_least_squares",
    "degenerate",
    "dls_chain",
    "dot_noise",
    "head_rates",
    "housing_normalized",
    "housing_rays",
    "ik_gantry6",
    "ik_rov_arm6",
    "ik_select",
    "inverse",
    "measure",
    "normalize",
    "pantilt",
    "pose_std",
    "pose_warm",
    "posit",
    "project",
    "refine_lm",
    "rotation",
    "seen",
    "thetau",
    "warm_run",
]  # fmt: skip


def feature_loop(p: np.ndarray, state: np.ndarray, first: np.ndarray, draws: np.ndarray, arm_draws: np.ndarray,
                 log: np.ndarray) -> tuple[int, int]:  # fmt: skip
    return _native.feature_loop(p, state, first, draws, arm_draws, log)


def feature_centre(p: np.ndarray, q: np.ndarray, head: np.ndarray, iterations: int) -> bool:
    return _native.feature_centre(p, _c(q), head, iterations)


def refine_quads(image: np.ndarray, quads: np.ndarray, reach: np.ndarray) -> np.ndarray:
    if image.dtype != np.uint8:
        return python.refine_quads(image, quads, reach)
    out = np.array(quads, dtype=float)  # refined in place, C-contiguous
    _native.refine_quads(np.ascontiguousarray(image), np.ascontiguousarray(reach, dtype=float), out)
    return out
