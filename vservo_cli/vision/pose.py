"""Pose of the target from its dots: DeMenthon's POSIT, then Lowe's Levenberg-Marquardt (section 3.1).

Everything works on normalised, undistorted image coordinates (x, y) = (X/Z, Y/Z); residuals are
scaled by (px, py) so that errors, thresholds and covariances are in pixels. A pose is ``c_M_o``:
the target (object) frame in the camera frame.
"""

import math
from collections.abc import Iterable, Iterator
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from vservo_cli import kernels
from vservo_cli.core.camera import Camera, normalized_to_pixel, pixel_to_normalized, project
from vservo_cli.core.geometry import homogeneous
from vservo_cli.core.names import DEGENERATE, DIVERGED, OK, TOO_FEW_POINTS
from vservo_cli.kernels import Refined, lm_on_pose, pose_jacobian, pose_parameters_map, reprojection_cost

METHODS = ("dementhon-lm", "dementhon", "lm", "opencv-iterative", "opencv-sqpnp")

_RANK_TOL = 1e-6  # relative singular value below which point sets count as flat or collinear
_RESTART_RMS_PX = 2.0  # a warm start that ends above this is tried again from scratch
_DIVERGED_RMS_PX = 10.0  # a fit this bad is not of this target


class PoseResult(NamedTuple):
    """One frame's pose, or why there is none; ``std`` is σ of (tx, ty, tz, tux, tuy, tuz).
    (A named tuple: immutable, and a quarter of a frozen dataclass's cost to make, every frame.)"""

    c_M_o: np.ndarray | None
    status: str
    n_points: int
    rms_px: float = math.nan
    iterations: int = 0
    std: np.ndarray | None = None
    dropped: int | None = None  # index, among the points given, of the point robust mode left out


def _no_pose(status: str, n: int) -> PoseResult:
    return PoseResult(None, status, n)


def _singular_values(P: np.ndarray) -> np.ndarray:
    return np.linalg.svd(P - P.mean(axis=0), compute_uv=False)


def dementhon(o_P: np.ndarray, xy: np.ndarray, iterations: int = 100) -> list[np.ndarray]:
    """Pose candidates by DeMenthon's POSIT (DeMenthon & Davis 1995), best residual first.

    Coplanar points leave I and J free along the plane's normal, which gives two poses at every
    step (Oberkampf, DeMenthon & Davis 1996): both branches of the first step are followed, each
    keeping the child of smaller residual, and both are returned. Points that are nearly coplanar
    make the non-coplanar solution ill-conditioned, so they get the coplanar candidates as well.
    """
    A = o_P[1:] - o_P[0]
    U, S, Vt = np.linalg.svd(A, full_matrices=False)
    candidates = []
    if S[2] > _RANK_TOL * S[0]:
        candidates += _posit(o_P, xy, A, U, S, Vt, 3, iterations)
    if S[2] < 0.1 * S[0]:
        candidates += _posit(o_P, xy, A, U, S, Vt, 2, iterations)
    return sorted(candidates, key=lambda M: reprojection_cost(o_P, xy, M, 1.0, 1.0))


def _posit(o_P, xy, A, U, S, Vt, rank: int, iterations: int) -> list[np.ndarray]:
    """POSIT with the pseudo-inverse of A of the given rank (3: general, 2: coplanar, both branches)."""
    B = (Vt[:rank].T / S[:rank]) @ U[:, :rank].T
    return kernels.posit(o_P, xy, A, B, Vt[2], rank, iterations)


def refine_lm(
    o_P: np.ndarray,
    xy: np.ndarray,
    c_M_o: np.ndarray,
    px: float = 1.0,
    py: float = 1.0,
    max_iterations: int = 100,
    gain_tol: float = 1e-6,
) -> Refined:
    """Lowe's non-linear refinement by Levenberg-Marquardt on the reprojection error (section 3.1).

    Analytic Jacobian; the pose is updated on SE(3) from the left, R ← exp([δω]×) R and
    t ← exp([δω]×) t + δv. Stops when the cost stops decreasing (a relative gain under ``gain_tol``), reaches the rounding
    floor, or the step vanishes; a small step alone is no reason to stop, as the depth of a small
    planar target moves a lot for a tiny change of the error.
    """
    return kernels.refine_lm(o_P, xy, c_M_o, px, py, max_iterations, gain_tol)


def pose_std(c_M_o: np.ndarray, JtJ: np.ndarray, cost: float, n: int) -> np.ndarray | None:
    """σ of (t, θu) from the Gauss-Newton normal matrix and the residual-estimated pixel noise."""
    return kernels.pose_std(c_M_o, JtJ, cost, n)


def cramer_rao(o_P: np.ndarray, c_M_o: np.ndarray, cam: Camera, sigma_px: float) -> np.ndarray:
    """The Cramér–Rao bound for Gaussian pixel noise σ at the true pose, on (δt, δω).

    δt is the translation error and |δω| the rotation error angle (R_est = exp([δω]×) R_true).
    """
    s = np.array([cam.px, cam.py])
    c_P = o_P @ c_M_o[:3, :3].T + c_M_o[:3, 3]
    J = pose_jacobian(c_P, c_P[:, :2] / c_P[:, 2:], s)
    G = pose_parameters_map(c_M_o, rotation_as_thetau=False)
    return sigma_px**2 * G @ np.linalg.inv(J.T @ J) @ G.T


def _fronto_parallel_guess(o_P: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """A start with no prior: the target facing the camera at the depth its image spread implies."""
    spread_obj = np.sqrt(np.sum(_singular_values(o_P)[:2] ** 2))
    spread_img = np.sqrt(np.sum(_singular_values(xy) ** 2))
    Z = spread_obj / max(spread_img, 1e-12)
    c = xy.mean(axis=0)
    return homogeneous(np.eye(3), np.array([c[0] * Z, c[1] * Z, Z]) - o_P.mean(axis=0))


def _degenerate(P: np.ndarray) -> bool:
    """Whether points (N,2) or (N,3) fix no pose: a coordinate not finite, or all on a line (the
    second singular value of the centred set negligible, tested on the Gram matrix:
    e1·e2 + e1·e3 + e2·e3 ≈ e1·e2 against e1²)."""
    return kernels.degenerate(P, _RANK_TOL)


def _check_input(o_P: np.ndarray, uv: np.ndarray) -> str | None:
    if len(o_P) < 4:
        return TOO_FEW_POINTS
    # non-finite or collinear model points, or such image points (a plane seen edge-on), fix no pose
    if _degenerate(o_P) or _degenerate(uv):
        return DEGENERATE
    return None


def _finish(
    o_P: np.ndarray, refined: Refined, dropped: int | None = None, covariance: bool = True
) -> PoseResult:
    n = len(o_P)
    rms = math.sqrt(refined.cost / n) if math.isfinite(refined.cost) else math.inf
    if not math.isfinite(rms) or rms > _DIVERGED_RMS_PX:
        return PoseResult(None, DIVERGED, n, rms, refined.iterations, dropped=dropped)
    std = pose_std(refined.c_M_o, refined.JtJ, refined.cost, n) if covariance else None
    return PoseResult(refined.c_M_o, OK, n, rms, refined.iterations, std, dropped)


def _from_scratch(o_P, xy, uv, cam, method, previous, warm: Refined | None) -> Refined | None:
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # bad candidates cost inf
        return _solve_from_scratch(o_P, xy, uv, cam, method, previous, warm)


_WARM_STATUS = {1: TOO_FEW_POINTS, 2: DEGENERATE}


def _warm(o_P, uv, cam, previous, covariance):
    """`_check_input`, `pixel_to_normalized`, the warm start of `_solve` and `_finish` in one kernel:
    (the result, or None when the warm start is to be tried again from scratch; that warm start;
    the undistorted points, or None after bad input)."""
    w = kernels.pose_warm(o_P, uv, cam, previous, _RANK_TOL, _RESTART_RMS_PX, covariance)
    if w.code in _WARM_STATUS:
        return _no_pose(_WARM_STATUS[w.code], len(o_P)), None, None
    if w.code:  # ended above the restart threshold: from scratch, the warm start one candidate
        return None, w.refined, w.xy
    r = w.refined
    return PoseResult(r.c_M_o, OK, len(o_P), math.sqrt(r.cost / len(o_P)), r.iterations, w.std), None, w.xy


def _solve_from_scratch(o_P, xy, uv, cam, method, previous, warm: Refined | None) -> Refined | None:
    px, py = cam.px, cam.py
    if method == "dementhon":
        M = dementhon(o_P, xy)[0]
        return refine_lm(o_P, xy, M, px, py, max_iterations=0)
    if method == "lm":
        return refine_lm(o_P, xy, _fronto_parallel_guess(o_P, xy), px, py)
    if method.startswith("opencv-"):
        M = _opencv_pose(o_P, uv, cam, method, previous)
        return None if M is None else refine_lm(o_P, xy, M, px, py, max_iterations=0)
    # dementhon-lm from scratch: the first time, or when the warm start failed
    best = None
    for M in dementhon(o_P, xy):
        refined = refine_lm(o_P, xy, M, px, py)
        if best is None or refined.cost < best.cost:
            best = refined
    if warm is not None and warm.cost < best.cost:
        best = warm
    return best


def _opencv_pose(o_P, uv, cam, method, previous) -> np.ndarray | None:
    import cv2

    flag = cv2.SOLVEPNP_ITERATIVE if method == "opencv-iterative" else cv2.SOLVEPNP_SQPNP
    guess = previous is not None and flag == cv2.SOLVEPNP_ITERATIVE
    rvec = cv2.Rodrigues(previous[:3, :3])[0] if guess else None
    tvec = previous[:3, 3].reshape(3, 1).copy() if guess else None
    K, dist = cam.K, cam.opencv_dist()
    if cam.fisheye:  # solvePnP knows no fisheye: the points undistorted, posed on a distortion-free camera
        uv, dist = normalized_to_pixel(replace(cam, dist=(), fisheye=False), pixel_to_normalized(cam, uv)), None
    try:
        ok, rvec, tvec = cv2.solvePnP(o_P, uv, K, dist, rvec, tvec, useExtrinsicGuess=guess, flags=flag)
    except cv2.error:
        return None
    if not ok:
        return None
    return homogeneous(cv2.Rodrigues(rvec)[0], tvec.ravel())


def estimate_pose(
    o_P: np.ndarray,
    uv: np.ndarray,
    cam: Camera,
    method: str = "dementhon-lm",
    previous: np.ndarray | None = None,
    robust: bool = False,
    robust_threshold_px: float = 2.0,
    covariance: bool = True,
) -> PoseResult:
    """The pose c_M_o of a target from its model points o_P (N,3) and their pixels uv (N,2).

    ``previous`` is the last frame's pose (a warm start); ``covariance=False`` skips the standard
    deviations (a closed loop does not use them). With ``robust``, a fit above
    ``robust_threshold_px`` RMS is tried again without each point in turn, and the point whose
    removal brings it under the threshold best is dropped (at least five points are needed).
    """
    o_P, uv = np.asarray(o_P, dtype=float), np.asarray(uv, dtype=float)
    if o_P.ndim != 2 or o_P.shape[1] != 3 or uv.ndim != 2 or uv.shape[1] != 2:  # reshaped only if not
        o_P, uv = o_P.reshape(-1, 3), uv.reshape(-1, 2)  # already (N, 3) and (N, 2): every frame
    if method not in METHODS:
        raise ValueError(f"unknown pose method {method!r}")
    if cam.housing is not None:
        result = refracted_pose(o_P, uv, cam, previous, covariance)
        if robust and len(o_P) >= 5 and not result.rms_px <= robust_threshold_px:
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                result = _drop_one(o_P, uv, None, cam, result, robust_threshold_px)
        return result
    if method == "dementhon-lm" and previous is not None:
        result, warm, xy = _warm(o_P, uv, cam, previous, covariance)
        if xy is None:  # too few or degenerate points
            return result
        refined = _from_scratch(o_P, xy, uv, cam, method, previous, warm) if result is None else None
    else:
        bad = _check_input(o_P, uv)
        if bad:
            return _no_pose(bad, len(o_P))
        xy = pixel_to_normalized(cam, uv)
        result, refined = None, _from_scratch(o_P, xy, uv, cam, method, previous, None)
    if result is None:
        if refined is None:
            return _no_pose(DIVERGED, len(o_P))
        result = _finish(o_P, refined, covariance=covariance)
    if robust and len(o_P) >= 5 and not result.rms_px <= robust_threshold_px:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            result = _drop_one(o_P, uv, xy, cam, result, robust_threshold_px)
    return result


def refracted_pose(
    o_P: np.ndarray, uv: np.ndarray, cam: Camera, previous: np.ndarray | None = None, covariance: bool = True,
    max_iterations: int = 50,
) -> PoseResult:  # fmt: skip
    """The pose through the camera's housing (`core.housing`): Lowe's Levenberg-Marquardt on the
    refracted reprojection error, each point projected through both surfaces of the port, its
    Jacobian by forward differences on `refine_lm`'s update from the left; σ as `pose_std` gives
    it. Started from ``previous``, else from `_paraxial_pose`."""
    bad = _check_input(o_P, uv)
    if bad:
        return _no_pose(bad, len(o_P))
    if previous is None:
        start = _paraxial_pose(o_P, uv, cam)
        if start.c_M_o is None:
            return start
        previous = start.c_M_o
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _finish(o_P, _refracted_lm(o_P, uv, cam, previous, max_iterations), covariance=covariance)


def _paraxial_pose(o_P: np.ndarray, uv: np.ndarray, cam: Camera) -> PoseResult:
    """The pose a pinhole finds with the port's paraxial focal length: a flat port's lens times the
    medium's index, a dome's the lens's (its centre's rays cross it unbent)."""
    h = cam.housing
    n = h.medium_index if h.kind == "flat" else 1.0
    return estimate_pose(o_P, uv, replace(cam, housing=None, px=cam.px * n, py=cam.py * n), covariance=False)


_STEP = 1e-8  # of the forward differences: m and rad (the derivatives to about 1e-7 of themselves)


def _refracted_lm(o_P: np.ndarray, uv: np.ndarray, cam: Camera, c_M_o: np.ndarray, max_iterations: int) -> Refined:
    n = len(o_P)

    def errors(poses: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """The errors (2N) at each pose, the points of all projected in one call."""
        c_P = np.concatenate([o_P @ R.T + t for R, t in poses])
        e = (project(cam, c_P) - np.tile(uv, (len(poses), 1))).reshape(len(poses), 2 * n)
        return np.where(np.isfinite(e), e, 1e6)  # a point with no ray (past the critical angle): far

    def residual(R: np.ndarray, t: np.ndarray):
        e = errors([(R, t)])[0]
        return float(e @ e), e, None

    def jacobian(R: np.ndarray, t: np.ndarray, e: np.ndarray, _) -> np.ndarray:
        poses = []
        for k in range(6):
            d = np.zeros(6)
            d[k] = _STEP
            dR = kernels.rotation(d[3:])
            poses.append((dR @ R, dR @ t + d[:3]))
        return ((errors(poses) - e) / _STEP).T

    return lm_on_pose(residual, jacobian, c_M_o, n, max_iterations, 1e-10)


def _drop_one(o_P, uv, xy, cam, result, threshold) -> PoseResult:
    """Leave-one-out: the fit without the point whose removal lowers the error most, if under
    threshold; through the housing (``xy`` None there) each fit is the refracted one."""
    start = result.c_M_o  # None when the fit of all the points diverged
    best, best_k = None, None
    for k in range(len(o_P)):
        keep = np.arange(len(o_P)) != k
        if _check_input(o_P[keep], uv[keep]):
            continue
        if cam.housing is not None:
            inits = [start, _paraxial_pose(o_P[keep], uv[keep], cam).c_M_o]  # the first may sit on the outlier's side
            fits = [_refracted_lm(o_P[keep], uv[keep], cam, M, 50) for M in inits if M is not None]
        else:
            inits = [start] if start is not None else dementhon(o_P[keep], xy[keep])
            fits = [refine_lm(o_P[keep], xy[keep], M, cam.px, cam.py) for M in inits]
        for r in fits:
            if best is None or r.cost < best.cost:
                best, best_k = r, k
    if best is None:
        return result
    candidate = _finish(o_P[np.arange(len(o_P)) != best_k], best, dropped=best_k)
    if candidate.status == OK and candidate.rms_px <= threshold:
        return candidate
    return result


def estimate_poses(
    frames: Iterable[tuple[np.ndarray, np.ndarray]], cam: Camera, method: str = "dementhon-lm", robust: bool = False
) -> Iterator[PoseResult]:
    """Poses of a sequence of (o_P, uv) frames, each warm-started from the last frame that had one."""
    previous = None
    for o_P, uv in frames:
        result = estimate_pose(o_P, uv, cam, method, previous, robust)
        if result.status == OK:
            previous = result.c_M_o
        yield result


def estimate_pose_run(
    o_P: np.ndarray, uv: np.ndarray, ends: np.ndarray, cam: Camera, method: str = "dementhon-lm", robust: bool = False
) -> Iterator[PoseResult]:
    """`estimate_poses` of frames given as rows of two arrays (frame k's are ``ends[k-1]:ends[k]``),
    the same results: the warm-started frames of dementhon-lm in runs of one kernel call (the
    sequence's loop compiled), a frame that needs more (the first, one whose warm start fails, the
    robust mode's) through `estimate_pose`."""
    o_P, uv = np.asarray(o_P, dtype=float).reshape(-1, 3), np.asarray(uv, dtype=float).reshape(-1, 2)
    ends = np.asarray(ends, dtype=np.int64)
    starts = np.r_[0, ends[:-1]] if len(ends) else ends
    previous, k = None, 0
    while k < len(ends):
        if previous is not None and method == "dementhon-lm" and not robust and cam.housing is None:
            a = starts[k]
            run = kernels.warm_run(o_P[a:], uv[a:], ends[k:] - a, cam, previous, _RANK_TOL, _RESTART_RMS_PX, True)
            counts = (ends[k : k + run.done] - starts[k : k + run.done]).tolist()
            with np.errstate(divide="ignore", invalid="ignore"):  # the frames without a pose: no RMS
                rms = np.sqrt(run.cost / np.maximum(counts, 1)).tolist()
            has_std = np.isfinite(run.std[:, 0]).tolist()
            poses, stds = list(run.c_M_o), list(run.std)  # a view a frame, made at once
            for n, code, M, e, it, s, has in zip(
                counts, run.code.tolist(), poses, rms, run.iterations.tolist(), stds, has_std, strict=True
            ):  # fmt: skip
                if code:
                    yield _no_pose(_WARM_STATUS[code], n)
                else:
                    yield PoseResult(M, OK, n, e, it, s if has else None)
                    previous = M
            k += run.done
        if k == len(ends):
            break
        result = estimate_pose(o_P[starts[k] : ends[k]], uv[starts[k] : ends[k]], cam, method, previous, robust)
        if result.status == OK:
            previous = result.c_M_o
        yield result
        k += 1
