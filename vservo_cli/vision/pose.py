"""Pose of the target from its dots: DeMenthon's POSIT, then Lowe's Levenberg-Marquardt (section 3.1).

Everything works on normalised, undistorted image coordinates (x, y) = (X/Z, Y/Z); residuals are
scaled by (px, py) so that errors, thresholds and covariances are in pixels. A pose is ``c_M_o``:
the target (object) frame in the camera frame.
"""

import math
from typing import NamedTuple

import numpy as np

from vservo_cli.core.camera import Camera, pixel_to_normalized
from vservo_cli.core.geometry import L_omega, cross, homogeneous, rotation, skew, thetau
from vservo_cli.core.names import DEGENERATE, DIVERGED, OK, TOO_FEW_POINTS
from vservo_cli.kernels import native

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


def _posit_pose(I: np.ndarray, J: np.ndarray, x0: float, y0: float, o_P0: np.ndarray) -> np.ndarray:
    """c_M_o from DeMenthon's scaled vectors I = s·i, J = s·j and the reference point's image (x0, y0)."""
    nI, nJ = math.sqrt(I @ I), math.sqrt(J @ J)
    # rows i, j, k of c_R_o: j is made orthogonal to i (Gram-Schmidt), k = i × j
    i = I / nI
    j = J - (J @ i) * i
    j /= math.sqrt(j @ j)
    R = np.stack([i, j, cross(i, j)])
    Z0 = 2.0 / (nI + nJ)  # the scale of the scaled orthographic projection is 1 / Z0
    return homogeneous(R, Z0 * np.array([x0, y0, 1.0]) - R @ o_P0)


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
    return sorted(candidates, key=lambda M: _cost(o_P, xy, M, 1.0, 1.0))


def _posit(o_P, xy, A, U, S, Vt, rank: int, iterations: int) -> list[np.ndarray]:
    """POSIT with the pseudo-inverse of A of the given rank (3: general, 2: coplanar, both branches)."""
    B = (Vt[:rank].T / S[:rank]) @ U[:, :rank].T
    normal = Vt[2]
    if native is not None:  # the same iterations, compiled: a frame from scratch costs ~100 of them
        out = np.empty((4, 4, 4))
        contiguous = (np.ascontiguousarray(a, dtype=float) for a in (o_P, xy, A, B, normal))
        return list(out[: native.posit(*contiguous, rank, iterations, out)])
    x0, y0 = xy[0]
    dx, dy = xy[1:, 0], xy[1:, 1]

    def solutions(eps: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        I0 = B @ (dx * (1 + eps) - x0)
        J0 = B @ (dy * (1 + eps) - y0)
        if rank == 3:
            return [(I0, J0)]
        # I = I0 + λn, J = J0 + μn with I·J = 0 and |I| = |J|: (λ + iμ)² = |J0|² − |I0|² − 2i I0·J0.
        c = np.sqrt(complex(J0 @ J0 - I0 @ I0, -2.0 * (I0 @ J0)))
        return [(I0 + c.real * normal, J0 + c.imag * normal), (I0 - c.real * normal, J0 - c.imag * normal)]

    def poses(eps: np.ndarray) -> list[np.ndarray]:
        IJ = [(I, J) for I, J in solutions(eps) if np.all(np.isfinite(I)) and np.all(np.isfinite(J))]
        return [_posit_pose(I, J, x0, y0, o_P[0]) for I, J in IJ if np.any(cross(I, J))]

    candidates = []
    for M in poses(np.zeros(len(A))):
        candidates.append(M)  # the scaled orthographic pose itself: a start that POSIT may leave
        # POSIT may wander near the perspective solution instead of settling: keep its best iterate
        best, best_cost = M, _cost(o_P, xy, M, 1.0, 1.0)
        eps = np.zeros(len(A))
        for _ in range(iterations):
            k, Z0 = M[2, :3], M[2, 3] + M[2, :3] @ o_P[0]  # the optical axis in o, the depth of point 0
            if not Z0 > 0:
                break
            new_eps = A @ k / Z0
            scored = [(_cost(o_P, xy, C, 1.0, 1.0), i, C) for i, C in enumerate(poses(new_eps))]
            if not scored:
                break
            cost, _, M = min(scored)
            if cost < best_cost:
                best, best_cost = M, cost
            converged = np.max(np.abs(new_eps - eps)) < 1e-9  # LM finishes the job
            eps = new_eps
            if converged:
                break
        candidates.append(best)
    return candidates


def _scaled_error(o_P: np.ndarray, xy: np.ndarray, R: np.ndarray, t: np.ndarray, s: np.ndarray):
    """Points in the camera frame (N,3), their normalised projections (N,2) and the scaled errors (N,2)."""
    c_P = o_P @ R.T + t
    p = c_P[:, :2] / c_P[:, 2:]
    return c_P, p, (p - xy) * s


def _sum_of_squares(c_P: np.ndarray, e: np.ndarray) -> float:
    """The cost of scaled errors e; infinite when a point is not in front of the camera."""
    return float(np.vdot(e, e)) if c_P[:, 2].min() > 0 else math.inf


def _cost(o_P: np.ndarray, xy: np.ndarray, c_M_o: np.ndarray, px: float, py: float) -> float:
    """Sum of squared scaled reprojection errors of a pose (infinite when a point is behind the camera)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        c_P, _, e = _scaled_error(o_P, xy, c_M_o[:3, :3], c_M_o[:3, 3], np.array([px, py]))
    return _sum_of_squares(c_P, e)


def _jacobian(c_P: np.ndarray, p: np.ndarray, s: np.ndarray) -> np.ndarray:
    """∂(scaled error)/∂(δv, δω) (2N x 6) for the update c_M_o ← exp(δv, δω) c_M_o.

    Each row is the point's interaction matrix with its sign changed (the target moves, not the
    camera): x-rows (1/Z, 0, −x/Z, −xy, 1 + x², −y), y-rows (0, 1/Z, −y/Z, −(1 + y²), xy, x).
    """
    iz = 1.0 / c_P[:, 2]
    x, y = p[:, 0], p[:, 1]
    xy_ = x * y
    z = np.zeros_like(x)
    J = np.array([[iz, z, -x * iz, -xy_, 1 + x * x, -y], [z, iz, -y * iz, -1 - y * y, xy_, x]])
    return (J * s[:, None, None]).transpose(0, 2, 1).reshape(-1, 6)


class Refined(NamedTuple):
    """A pose after refinement, with what its covariance needs."""

    c_M_o: np.ndarray
    cost: float
    iterations: int
    JtJ: np.ndarray
    converged: bool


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
    planar target moves a lot for a tiny change of the error. The compiled kernel runs it, or its
    Python twin `_refine_lm_python`.
    """
    if native is None:
        return _refine_lm_python(o_P, xy, c_M_o, px, py, max_iterations, gain_tol)
    return _refine_lm_native(o_P, xy, c_M_o, px, py, max_iterations, gain_tol)


def _refine_lm_native(o_P, xy, c_M_o, px, py, max_iterations, gain_tol) -> Refined:
    out = np.empty(52)
    cost, iterations, converged = native.refine_lm(
        np.ascontiguousarray(o_P, dtype=float),
        np.ascontiguousarray(xy, dtype=float),
        np.ascontiguousarray(c_M_o, dtype=float),
        float(px),
        float(py),
        int(max_iterations),
        float(gain_tol),
        out,
    )
    return Refined(out[:16].reshape(4, 4), cost, iterations, out[16:].reshape(6, 6), converged)


def _refine_lm_python(o_P, xy, c_M_o, px, py, max_iterations, gain_tol) -> Refined:
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # a point at z = 0 costs inf
        return _lm_iterations(o_P, xy, c_M_o, px, py, max_iterations, gain_tol)


def _lm_iterations(o_P, xy, c_M_o, px, py, max_iterations, gain_tol) -> Refined:
    s = np.array([px, py])
    R, t = c_M_o[:3, :3], c_M_o[:3, 3]
    c_P, p, e = _scaled_error(o_P, xy, R, t, s)
    cost = _sum_of_squares(c_P, e)
    J = _jacobian(c_P, p, s)
    mu = 1e-9  # Gauss-Newton unless a step fails: damping only slows this well-modelled problem
    converged = False
    it = 0
    while it < max_iterations and math.isfinite(cost):
        it += 1
        JtJ = J.T @ J
        g = J.T @ e.T.ravel()
        new_cost = math.inf
        while mu <= 1e12:
            try:
                step = np.linalg.solve(JtJ + mu * np.diag(np.diag(JtJ) + 1e-12), -g)
            except np.linalg.LinAlgError:
                mu *= 10.0
                continue
            dR = rotation(step[3:])
            R_new, t_new = dR @ R, dR @ t + step[:3]
            c_P, p, e_new = _scaled_error(o_P, xy, R_new, t_new, s)
            new_cost = _sum_of_squares(c_P, e_new)
            if new_cost <= cost:
                break
            mu *= 10.0
        if not new_cost <= cost:  # no step lowers the cost: at the minimum to working precision
            converged = True
            break
        done = (
            cost - new_cost <= gain_tol * cost
            or new_cost <= 1e-24 * len(o_P)
            or step @ step <= 1e-30 * (1.0 + t @ t)
        )
        R, t, e, cost = R_new, t_new, e_new, new_cost
        J = _jacobian(c_P, p, s)
        mu = max(mu / 10.0, 1e-12)
        if done:
            converged = True
            break
    return Refined(homogeneous(R, t), cost, it, J.T @ J, converged)


def _to_pose_parameters(c_M_o: np.ndarray, rotation_as_thetau: bool = True) -> np.ndarray:
    """The linear map from (δv, δω) to (δt, δθu): δt = δv − [t]× δω and δθu = L_ω δω (eq. (4))."""
    G = np.eye(6)
    G[:3, 3:] = -skew(c_M_o[:3, 3])
    if rotation_as_thetau:
        G[3:, 3:] = L_omega(thetau(c_M_o[:3, :3]))
    return G


def pose_std(c_M_o: np.ndarray, JtJ: np.ndarray, cost: float, n: int) -> np.ndarray | None:
    """σ of (t, θu) from the Gauss-Newton normal matrix and the residual-estimated pixel noise."""
    if native is None:
        return _pose_std_python(c_M_o, JtJ, cost, n)
    out = np.empty(6)
    ok = native.pose_std(
        np.ascontiguousarray(c_M_o, float), np.ascontiguousarray(JtJ, float), float(cost), n, out
    )
    return out if ok else None


def _pose_std_python(c_M_o: np.ndarray, JtJ: np.ndarray, cost: float, n: int) -> np.ndarray | None:
    dof = 2 * n - 6
    if dof <= 0:
        return None
    try:
        cov = (cost / dof) * np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:
        return None
    G = _to_pose_parameters(c_M_o)
    return np.sqrt(np.clip(np.diag(G @ cov @ G.T), 0.0, None))


def cramer_rao(o_P: np.ndarray, c_M_o: np.ndarray, cam: Camera, sigma_px: float) -> np.ndarray:
    """The Cramér–Rao bound for Gaussian pixel noise σ at the true pose, on (δt, δω).

    δt is the translation error and |δω| the rotation error angle (R_est = exp([δω]×) R_true).
    """
    s = np.array([cam.px, cam.py])
    c_P = o_P @ c_M_o[:3, :3].T + c_M_o[:3, 3]
    J = _jacobian(c_P, c_P[:, :2] / c_P[:, 2:], s)
    G = _to_pose_parameters(c_M_o, rotation_as_thetau=False)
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
    if native is not None:
        return native.degenerate(np.ascontiguousarray(P, dtype=float), P.shape[1], _RANK_TOL)
    return _degenerate_python(P)


def _degenerate_python(P: np.ndarray) -> bool:
    if not np.isfinite(P).all():
        return True
    C = P - P.mean(axis=0)
    G = C.T @ C
    tr = float(np.trace(G))
    minors = 0.5 * (tr * tr - float(np.vdot(G, G)))
    return not minors > _RANK_TOL**2 * tr * tr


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


def _solve(o_P, xy, uv, cam, method, previous) -> Refined | None:
    if method == "dementhon-lm" and previous is not None:  # warm start from the previous frame
        warm = refine_lm(o_P, xy, previous, cam.px, cam.py)
        if math.isfinite(warm.cost) and math.sqrt(warm.cost / len(o_P)) <= _RESTART_RMS_PX:
            return warm
    else:
        warm = None
    return _from_scratch(o_P, xy, uv, cam, method, previous, warm)


def _from_scratch(o_P, xy, uv, cam, method, previous, warm: Refined | None) -> Refined | None:
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # bad candidates cost inf
        return _solve_from_scratch(o_P, xy, uv, cam, method, previous, warm)


_WARM_STATUS = {1: TOO_FEW_POINTS, 2: DEGENERATE}


def _warm_native(o_P, uv, cam, previous, covariance):
    """`_check_input`, `pixel_to_normalized`, the warm start of `_solve` and `_finish` in one call of
    the compiled kernel: (the result, or None when the warm start is to be tried again from scratch;
    that warm start; the kernel's output, xy from its element 58 on, or None after bad input)."""
    n = len(o_P)
    out = np.empty(58 + 2 * n)
    code, cost, iterations, converged, std_ok = native.pose_warm(
        np.ascontiguousarray(o_P),
        np.ascontiguousarray(uv),
        cam.kernel_parameters,
        np.ascontiguousarray(previous, dtype=float),
        _RANK_TOL,
        _RESTART_RMS_PX,
        covariance,
        out,
    )
    if code in _WARM_STATUS:
        return _no_pose(_WARM_STATUS[code], n), None, None
    c_M_o = out[:16].reshape(4, 4)
    if code:  # ended above the restart threshold: from scratch, the warm start one candidate
        return None, Refined(c_M_o, cost, iterations, out[16:52].reshape(6, 6), converged), out
    return (
        PoseResult(c_M_o, OK, n, math.sqrt(cost / n), iterations, out[52:58] if std_ok else None),
        None,
        out,
    )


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
    try:
        ok, rvec, tvec = cv2.solvePnP(
            o_P, uv, cam.K, cam.opencv_dist(), rvec, tvec, useExtrinsicGuess=guess, flags=flag
        )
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
    if native is not None and method == "dementhon-lm" and previous is not None:
        result, warm, out = _warm_native(o_P, uv, cam, previous, covariance)
        if out is None:  # too few or degenerate points
            return result
        xy = out[58:].reshape(-1, 2) if result is None or robust else None  # only where it is needed
        refined = _from_scratch(o_P, xy, uv, cam, method, previous, warm) if result is None else None
    else:
        bad = _check_input(o_P, uv)
        if bad:
            return _no_pose(bad, len(o_P))
        xy = pixel_to_normalized(cam, uv)
        result, refined = None, _solve(o_P, xy, uv, cam, method, previous)
    if result is None:
        if refined is None:
            return _no_pose(DIVERGED, len(o_P))
        result = _finish(o_P, refined, covariance=covariance)
    if robust and len(o_P) >= 5 and not result.rms_px <= robust_threshold_px:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            result = _drop_one(o_P, uv, xy, cam, result, robust_threshold_px)
    return result


def _drop_one(o_P, uv, xy, cam, result, threshold) -> PoseResult:
    """Leave-one-out: the fit without the point whose removal lowers the error most, if under threshold."""
    start = result.c_M_o  # None when the fit of all the points diverged
    best, best_k = None, None
    for k in range(len(o_P)):
        keep = np.arange(len(o_P)) != k
        if _check_input(o_P[keep], uv[keep]):
            continue
        inits = [start] if start is not None else dementhon(o_P[keep], xy[keep])
        for M in inits:
            r = refine_lm(o_P[keep], xy[keep], M, cam.px, cam.py)
            if best is None or r.cost < best.cost:
                best, best_k = r, k
    if best is None:
        return result
    candidate = _finish(o_P[np.arange(len(o_P)) != best_k], best, dropped=best_k)
    if candidate.status == OK and candidate.rms_px <= threshold:
        return candidate
    return result


def estimate_poses(frames, cam: Camera, method: str = "dementhon-lm", robust: bool = False):
    """Poses of a sequence of (o_P, uv) frames, each warm-started from the last frame that had one."""
    previous = None
    for o_P, uv in frames:
        result = estimate_pose(o_P, uv, cam, method, previous, robust)
        if result.status == OK:
            previous = result.c_M_o
        yield result
