"""Intrinsic calibration of the camera from views of a planar pattern, with OpenCV's detectors and
``cv2.calibrateCameraExtended``.

Rows and columns count inner corners for a chessboard and circles for the grids. ``spacing`` is the
distance between neighbouring corners or circles (metres); for the asymmetric grid it follows
OpenCV's convention: circles in a row are 2·spacing apart and rows spacing apart, every other row
shifted by spacing.
"""

import contextlib
from dataclasses import dataclass, field

import numpy as np

from vservo_cli.core.camera import Camera
from vservo_cli.core.errors import FAILED, VservoError

PATTERNS = ("chessboard", "circles", "acircles")
DISTORTION_MODELS = ("none", "radial", "plumb_bob", "rational", "visp")
MIN_IMAGES = 3


@dataclass(frozen=True)
class Board:
    """A planar calibration pattern."""

    pattern: str
    rows: int
    cols: int
    spacing: float

    def __post_init__(self) -> None:
        if self.pattern not in PATTERNS:
            raise VservoError(f"unknown pattern {self.pattern!r} (use one of {', '.join(PATTERNS)})")
        if self.rows < 2 or self.cols < 2:
            raise VservoError(f"a {self.rows}x{self.cols} pattern is too small: rows and cols must be ≥ 2")
        if not self.spacing > 0:
            raise VservoError(f"--spacing must be positive, got {self.spacing}")

    @property
    def size(self) -> tuple[int, int]:
        """OpenCV's patternSize: points per row, points per column."""
        return (self.cols, self.rows)

    def object_points(self) -> np.ndarray:
        """(N,3) points of the pattern in its own frame, in OpenCV's detection order."""
        i, j = np.divmod(np.arange(self.rows * self.cols), self.cols)
        x = (2 * j + i % 2) if self.pattern == "acircles" else j
        return np.stack([x * self.spacing, i * self.spacing, np.zeros_like(i, dtype=float)], axis=1)


def detect(gray: np.ndarray, board: Board) -> np.ndarray | None:
    """(N,2) sub-pixel image points of the pattern in ``gray``, or None when it is not found.

    Circle grids are tried as dark on light, then as light on dark.
    """
    import cv2

    if board.pattern == "chessboard":
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        found, corners = cv2.findChessboardCorners(gray, board.size, flags=flags)
        if not found:
            return None
        corners = corners.reshape(-1, 2).astype(np.float32)
        # A refinement window that stays inside one square, whatever the pattern's size in the image.
        step = np.min(np.linalg.norm(np.diff(corners.reshape(board.rows, board.cols, 2), axis=1), axis=2))
        half = int(np.clip(step / 2 - 1, 2, 11))
        criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
        return cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), criteria).reshape(-1, 2)
    grid = cv2.CALIB_CB_SYMMETRIC_GRID if board.pattern == "circles" else cv2.CALIB_CB_ASYMMETRIC_GRID
    for image in (gray, 255 - gray):
        found, centres = cv2.findCirclesGrid(image, board.size, flags=grid)
        if found:
            return centres.reshape(-1, 2)
    return None


@dataclass
class ImageResult:
    """One calibration image: ``status`` is ``used`` or why it was rejected."""

    name: str
    status: str
    rms_px: float | None = None
    points: np.ndarray | None = field(default=None, repr=False)


@dataclass
class IntrinsicCalibration:
    """The calibrated camera, its fit and the standard deviation of each intrinsic."""

    camera: Camera
    rms_px: float
    std: dict[str, float]
    images: list[ImageResult]
    covariance: dict | None = None  # {"parameters": names, "matrix": the free intrinsics' covariance}


def _flags(cv2, distortion: str) -> int:
    if distortion not in DISTORTION_MODELS:
        raise VservoError(
            f"unknown distortion model {distortion!r} (use one of {', '.join(DISTORTION_MODELS)})"
        )
    return {
        "none": cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
        "radial": cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
        # ViSP's x_d = x (1 + kud r²) is OpenCV's k1 term alone: fitted as such, kud = k1 exactly
        "visp": cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
        "plumb_bob": 0,
        "rational": cv2.CALIB_RATIONAL_MODEL,
    }[distortion]


def calibrate_intrinsics(
    images: list[tuple[str, np.ndarray | None]],
    board: Board,
    distortion: str = "plumb_bob",
    outlier_factor: float = 3.0,
) -> IntrinsicCalibration:
    """Calibrate from (name, grey image or None if unreadable) pairs.

    Images that cannot be read, lack the pattern or differ in size are rejected with the reason; so
    is, after a first fit, an image whose RMS error exceeds both 1 px and ``outlier_factor`` times
    the median, and the fit is made again without it. Fewer than three usable images is exit 1.
    """
    import cv2

    flags = _flags(cv2, distortion)
    results: list[ImageResult] = []
    size: tuple[int, int] | None = None
    for name, gray in images:
        if gray is None:
            results.append(ImageResult(name, "unreadable image"))
            continue
        h, w = gray.shape[:2]
        if size is not None and (w, h) != size:
            results.append(
                ImageResult(name, f"size {w}x{h} differs from the first image's {size[0]}x{size[1]}")
            )
            continue
        points = detect(gray, board)
        if points is None:
            results.append(ImageResult(name, f"{board.pattern} {board.rows}x{board.cols} not found"))
            continue
        size = size or (w, h)
        results.append(ImageResult(name, "used", points=points))

    obj = board.object_points().astype(np.float32)
    fit = _fit(cv2, results, obj, size, flags)
    errors = [r.rms_px for r in results if r.status == "used"]
    limit = max(1.0, outlier_factor * float(np.median(errors)))
    outliers = [r for r in results if r.status == "used" and r.rms_px > limit]
    if outliers and len(errors) - len(outliers) >= MIN_IMAGES:
        for r in outliers:
            r.status = f"outlier: {r.rms_px:.2f} px RMS, over {limit:.2f} px"
        fit = _fit(cv2, results, obj, size, flags)
    if distortion == "visp":  # kud = k1; kdu, ViSP's approximate inverse, fitted over the image
        from dataclasses import replace as with_camera

        from vservo_cli.core.camera import fit_visp_distortion

        fit = with_camera(fit, camera=fit_visp_distortion(fit.camera)[0])
    return fit


def _fit(cv2, results: list[ImageResult], obj: np.ndarray, size, flags: int) -> IntrinsicCalibration:
    used = [r for r in results if r.status == "used"]
    if len(used) < MIN_IMAGES:
        reasons = "; ".join(f"{r.name}: {r.status}" for r in results if r.status != "used")
        raise VservoError(
            f"{len(used)} usable image(s), at least {MIN_IMAGES} are needed"
            + (f" ({reasons})" if reasons else ""),
            FAILED,
        )
    rms, K, dist, rvecs, tvecs, std, _, _ = cv2.calibrateCameraExtended(
        [obj] * len(used), [r.points.astype(np.float32) for r in used], size, None, None, flags=flags
    )
    for r, rvec, tvec in zip(used, rvecs, tvecs, strict=True):
        proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
        r.rms_px = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - r.points) ** 2, axis=1))))
    n = 8 if flags & cv2.CALIB_RATIONAL_MODEL else 5
    d = dist.ravel()[:n]
    camera = Camera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], size[0], size[1], dist=tuple(d) if d.any() else ())
    names = ("px", "py", "u0", "v0", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")[: 4 + n]
    free = [0, 1, 2, 3] + [4 + i for i in _free_distortion(cv2, flags, n)]
    cov = _intrinsics_covariance(cv2, used, obj, K, dist.ravel()[:n], rvecs, tvecs, free)
    return IntrinsicCalibration(
        camera,
        float(rms),
        dict(zip(names, map(float, std.ravel()), strict=False)),
        results,
        None if cov is None else {"parameters": [names[i] for i in free], "matrix": cov.tolist()},
    )


def _free_distortion(cv2, flags: int, n: int) -> list[int]:
    """The distortion coefficients the fit estimated (indices into k1 k2 p1 p2 k3 …)."""
    fixed = {0: cv2.CALIB_FIX_K1, 1: cv2.CALIB_FIX_K2, 4: cv2.CALIB_FIX_K3}
    tangential = bool(flags & cv2.CALIB_ZERO_TANGENT_DIST)
    return [i for i in range(n) if not (flags & fixed.get(i, 0)) and not (tangential and i in (2, 3))]


def _intrinsics_covariance(cv2, used, obj, K, dist, rvecs, tvecs, free: list[int]) -> np.ndarray | None:
    """Covariance of the free intrinsics: σ² (JᵀJ)⁻¹ over every view's reprojection residuals, the
    views' own poses estimated alongside (OpenCV gives only the σ; a draw needs the correlations)."""
    m, k = 2 * len(obj) * len(used), len(free)
    J = np.zeros((m, k + 6 * len(used)))
    residuals = []
    for v, (r, rvec, tvec) in enumerate(zip(used, rvecs, tvecs, strict=True)):
        proj, jac = cv2.projectPoints(obj.astype(np.float64), rvec, tvec, K, dist)
        rows = slice(2 * len(obj) * v, 2 * len(obj) * (v + 1))
        J[rows, :k] = jac[:, 6:][:, free]
        J[rows, k + 6 * v : k + 6 * v + 6] = jac[:, :6]
        residuals.append((proj.reshape(-1, 2) - r.points).ravel())
    dof = m - J.shape[1]
    if dof <= 0:
        return None
    sigma2 = float(np.sum(np.concatenate(residuals) ** 2)) / dof
    try:
        return sigma2 * np.linalg.inv(J.T @ J)[:k, :k]
    except np.linalg.LinAlgError:
        return None


# ---------------------------------------------------------------------------------------------
# The rig: robot-world / hand-eye


@dataclass
class RigCalibration:
    """pt_M_m and e_M_o solving pt_M_c_i · c_M_o_i = pt_M_m · m_M_e_i · e_M_o, and each pose's residual."""

    pt_M_m: np.ndarray
    e_M_o: np.ndarray
    residual_mm: np.ndarray
    residual_deg: np.ndarray
    covariance: np.ndarray | None = None  # 12×12 of the errors Δ of pt_M_m and e_M_o (RIG_PARAMETERS)


# The rig's uncertainty is written as that of right-composed errors, believed = true · Δ, Δ = (t, θu),
# as a scenario's errors.rig are: its σ are directly tolerances.rig.
RIG_PARAMETERS = tuple(f"{x}.{k}.{i}" for x in ("pt_M_m", "e_M_o") for k in ("t", "thetau") for i in range(3))


def _rotation_axis_spread(B: list[np.ndarray]) -> tuple[float, float]:
    """The largest rotation (rad) of the B_i relative to the first, and the largest angle between
    the axes of those relative rotations that turn by more than 5° (rad, folded to [0, π/2]):
    linear in the poses, then one vectorised product of the axes (was every pair of pairs)."""
    from vservo_cli.core.geometry import thetau

    tus = np.array([thetau(B[0][:3, :3].T @ b[:3, :3]) for b in B[1:]]).reshape(-1, 3)
    angles = np.linalg.norm(tus, axis=1)
    axes = tus[angles > np.radians(5)] / angles[angles > np.radians(5), None]
    spread = float(np.arccos(np.clip(np.abs(axes @ axes.T), 0.0, 1.0)).max()) if len(axes) > 1 else 0.0
    return float(angles.max(initial=0.0)), spread


def rig_pairs(poses, joints: dict, head: dict | None, robot, pantilt, head_file=None):
    """The calibration run's pairs (pt_M_c · c_M_o, m_M_e(q)) of section 2.1's loop: every frame that
    has a pose and known joint values; returns them and their frames. ``head`` maps a frame to its
    (pan, tilt) (None: the head at (0, 0)); a frame missing from it is an error naming ``head_file``."""
    from vservo_cli.robot.model import fk

    A, B, frames = [], [], []
    for p in poses:
        q = joints.get(p.frame)
        if p.c_M_o is None or q is None or not np.all(np.isfinite(q)):
            continue
        if head is not None and p.frame not in head:
            raise VservoError(f"{head_file}: no head angles for frame {p.frame}")
        pan, tilt = (0.0, 0.0) if head is None else head[p.frame]
        A.append(pantilt.pt_M_c(pan, tilt) @ p.c_M_o)
        B.append(fk(robot, q))
        frames.append(p.frame)
    return A, B, frames


def calibrate_rig(A: list[np.ndarray], B: list[np.ndarray]) -> RigCalibration:
    """Solve A_i = X B_i Y for X = pt_M_m and Y = e_M_o, with A_i = pt_M_c_i · c_M_o_i (head odometry
    and measured pose) and B_i = m_M_e_i (forward kinematics of the known joints).

    OpenCV's robot-world/hand-eye solver (Shah's method) gives the start, written as
    A_i⁻¹ X = Y⁻¹ B_i⁻¹; a least-squares refinement over all the poses' full residuals follows.
    Fewer than 3 poses, or poses that do not turn about two different axes, are refused.
    """
    import cv2
    from scipy.optimize import least_squares

    from vservo_cli.core.geometry import from_pose, inverse, thetau, to_pose

    if len(A) < 3:
        raise VservoError(f"{len(A)} poses: the rig needs at least 3 (better 10 or more)")
    largest, spread = _rotation_axis_spread(B)
    if largest < np.radians(10) or spread < np.radians(10):
        raise VservoError(
            f"the poses are too similar (largest relative turn {np.degrees(largest):.1f}°, axes at most "
            f"{np.degrees(spread):.1f}° apart): turn the end effector about two different axes by 10° or more"
        )
    Ai = [inverse(a) for a in A]  # "world to camera" in OpenCV's words: here pt → o
    Bi = [inverse(b) for b in B]  # "base to gripper": here m → e
    R_b2w, t_b2w, R_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(
        [a[:3, :3].copy() for a in Ai],
        [a[:3, 3].reshape(3, 1).copy() for a in Ai],
        [b[:3, :3].copy() for b in Bi],
        [b[:3, 3].reshape(3, 1).copy() for b in Bi],
    )
    X0 = np.eye(4)
    X0[:3, :3], X0[:3, 3] = R_b2w, t_b2w.ravel()
    Y0_inv = np.eye(4)
    Y0_inv[:3, :3], Y0_inv[:3, 3] = R_g2c, t_g2c.ravel()

    scale = max(np.median([np.linalg.norm(a[:3, 3]) for a in A]), 1e-3)  # metres per radian in the cost

    def unpack(p):
        return from_pose(p[:3], p[3:6]), from_pose(p[6:9], p[9:12])

    def residuals(p):
        X, Y = unpack(p)
        out = []
        for a, b in zip(A, B, strict=True):
            E = inverse(X @ b @ Y) @ a
            out.append(np.concatenate([E[:3, 3], scale * thetau(E[:3, :3])]))
        return np.concatenate(out)

    p0 = np.concatenate([*to_pose(X0), *to_pose(inverse(Y0_inv))])
    fit = least_squares(residuals, p0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    X, Y = unpack(fit.x)
    res = fit.fun.reshape(-1, 6)
    return RigCalibration(
        X,
        Y,
        1e3 * np.linalg.norm(res[:, :3], axis=1),
        np.degrees(np.linalg.norm(res[:, 3:], axis=1) / scale),
        _rig_covariance(fit, unpack),
    )


def _rig_covariance(fit, unpack) -> np.ndarray | None:
    """Covariance of the rig's right-composed errors from the refinement, robust to what the
    residuals are: the sandwich (JᵀJ)⁻¹ S (JᵀJ)⁻¹ with S built from each pose's score g_i = J_iᵀ r_i,
    so that a pose's six residuals may have any covariance of their own (a pose is far less certain
    along the line of sight than across it) and consecutive frames may be correlated (Newey-West
    weights over ``_hac_lags`` neighbours); then carried from the parameters (t, θu) of pt_M_m and
    e_M_o to Δ = true⁻¹ · believed. (One noise variance per residual kind, the usual σ²(JᵀJ)⁻¹,
    gave σ between 0.4 and 1.7 times the scatter of repeated calibrations on rendered runs.)"""
    from vservo_cli.core.geometry import inverse, to_pose

    n, p = fit.fun.size // 6, fit.x.size
    if 6 * n <= p or n < 3:
        return None
    J = fit.jac.reshape(n, 6, p)
    g = np.einsum("nkp,nk->np", J, fit.fun.reshape(n, 6))
    S = g.T @ g
    lags = _hac_lags(n)
    for lag in range(1, lags + 1):
        G = g[lag:].T @ g[:-lag]
        S += (1 - lag / (lags + 1)) * (G + G.T)
    try:
        H_inv = np.linalg.inv(fit.jac.T @ fit.jac)
    except np.linalg.LinAlgError:
        return None
    m = 6 * n  # the small-sample factor of a covariance clustered by pose
    cov_p = n / (n - 1) * (m - 1) / (m - p) * H_inv @ S @ H_inv
    X, Y = unpack(fit.x)
    T, h = np.zeros((12, 12)), 1e-7
    for i in range(12):
        dX, dY = unpack(fit.x + h * np.eye(12)[i])
        T[:, i] = np.concatenate([*to_pose(inverse(X) @ dX), *to_pose(inverse(Y) @ dY)]) / h
    return T @ cov_p @ T.T


def _hac_lags(n: int) -> int:
    """How many neighbouring frames the covariance lets correlate: Newey and West's rule of thumb."""
    return int(4 * (n / 100) ** (2 / 9))


def rig_std(covariance: np.ndarray) -> dict[str, float]:
    """σ of each rig error (RIG_PARAMETERS: m and rad) from its covariance."""
    return dict(zip(RIG_PARAMETERS, np.sqrt(np.diag(covariance)).tolist(), strict=True))


def bootstrap_rig(
    A: list[np.ndarray], B: list[np.ndarray], fit: RigCalibration, n: int, seed: int = 0
) -> np.ndarray:
    """σ of the rig errors (RIG_PARAMETERS) over ``n`` refits on the frames drawn with replacement:
    an estimate that assumes nothing of the residuals' distribution, to check the covariance by."""
    from vservo_cli.core.geometry import inverse, to_pose

    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n):
        pick = rng.integers(len(A), size=len(A))
        with contextlib.suppress(VservoError):  # a draw of too similar poses is skipped
            c = calibrate_rig([A[i] for i in pick], [B[i] for i in pick])
            draws.append(
                np.concatenate(
                    [*to_pose(inverse(fit.pt_M_m) @ c.pt_M_m), *to_pose(inverse(fit.e_M_o) @ c.e_M_o)]
                )
            )
    return np.std(draws, axis=0, ddof=1) if len(draws) > 1 else np.full(12, np.nan)
