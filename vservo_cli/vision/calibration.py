"""Intrinsic calibration of the camera from views of a planar pattern, with OpenCV's detectors and
``cv2.calibrateCameraExtended``.

Rows and columns count inner corners for a chessboard and circles for the grids. ``spacing`` is the
distance between neighbouring corners or circles (metres); for the asymmetric grid it follows
OpenCV's convention: circles in a row are 2·spacing apart and rows spacing apart, every other row
shifted by spacing.
"""

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from dataclasses import replace as with_camera
from typing import TypeVar

import numpy as np

from vservo_cli.core.camera import Camera, fit_visp_distortion, project
from vservo_cli.core.errors import FAILED, VservoError
from vservo_cli.core.geometry import from_pose

PATTERNS = ("chessboard", "circles", "acircles")


DISTORTION_MODELS = ("none", "radial", "plumb_bob", "rational", "visp", "fisheye")  # fisheye: cv2.fisheye's k1-k4


MIN_IMAGES = 3

T = TypeVar("T")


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
        if not (self.spacing > 0 and math.isfinite(self.spacing)):
            raise VservoError(f"--spacing must be a positive, finite length, got {self.spacing}")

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

    A chessboard is tried with OpenCV's classic detector (its corners refined by ``cornerSubPix``),
    then with the sector-based one; circle grids as dark on light, then as light on dark.
    """
    import cv2

    if board.pattern == "chessboard":
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        found, corners = cv2.findChessboardCorners(gray, board.size, flags=flags)
        if not found:  # the sector-based detector finds boards the classic one misses, steeply tilted ones
            # (its exhaustive and accuracy modes also lock on a part of a larger board: not asked for)
            found, corners = cv2.findChessboardCornersSB(gray, board.size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
            if not found:
                return None
        corners = corners.reshape(-1, 2).astype(np.float32)
        # A refinement window that stays inside one square, whatever the pattern's size in the image.
        grid = corners.reshape(board.rows, board.cols, 2)
        step = min(np.min(np.linalg.norm(np.diff(grid, axis=a), axis=2)) for a in (0, 1))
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
    """Calibrate from (name, grey image or None if unreadable) pairs, rejecting images as
    `detect_views` and `reject_outliers` do."""
    import cv2

    flags = 0 if distortion == "fisheye" else _flags(cv2, distortion)  # an unknown model before any image
    results, size = detect_views(images, board)
    if distortion == "fisheye":
        obj = board.object_points()
        return reject_outliers(results, lambda used: _fit_fisheye(cv2, results, used, obj, size), outlier_factor)
    obj = board.object_points().astype(np.float32)
    fit = reject_outliers(results, lambda used: _fit(cv2, results, used, obj, size, flags), outlier_factor)
    if distortion == "visp":  # kud = k1; kdu, ViSP's approximate inverse, fitted over the image
        fit = with_camera(fit, camera=fit_visp_distortion(fit.camera)[0])
    return fit


def detect_views(
    images: list[tuple[str, np.ndarray | None]], board: Board
) -> tuple[list[ImageResult], tuple[int, int] | None]:
    """Each image's pattern points, or why it has none: unreadable, the pattern not found, or a size
    other than the first usable image's (which is returned, width and height)."""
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
    return results, size


def reject_outliers(results: list[ImageResult], fit: Callable[[list[ImageResult]], T], outlier_factor: float) -> T:
    """``fit`` of the images in use (which sets each one's ``rms_px``); then an image whose RMS error
    exceeds both 1 px and ``outlier_factor`` times the median is rejected with the reason, and the fit
    made again without it. Fewer than three usable images is exit 1."""
    result = fit(_usable(results))
    errors = [r.rms_px for r in results if r.status == "used"]
    limit = max(1.0, outlier_factor * float(np.median(errors)))
    outliers = [r for r in results if r.status == "used" and r.rms_px > limit]
    if outliers and len(errors) - len(outliers) >= MIN_IMAGES:
        for r in outliers:
            r.status = f"outlier: {r.rms_px:.2f} px RMS, over {limit:.2f} px"
        result = fit(_usable(results))
    return result


def _usable(results: list[ImageResult]) -> list[ImageResult]:
    used = [r for r in results if r.status == "used"]
    if len(used) < MIN_IMAGES:
        reasons = "; ".join(f"{r.name}: {r.status}" for r in results if r.status != "used")
        raise VservoError(
            f"{len(used)} usable image(s), at least {MIN_IMAGES} are needed"
            + (f" ({reasons})" if reasons else ""),
            FAILED,
        )
    return used


def _fit(cv2, results: list[ImageResult], used: list[ImageResult], obj: np.ndarray, size, flags: int) -> IntrinsicCalibration:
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


FISHEYE_NAMES = ("px", "py", "u0", "v0", "k1", "k2", "k3", "k4")


def _fit_fisheye(cv2, results: list[ImageResult], used: list[ImageResult], obj: np.ndarray, size) -> IntrinsicCalibration:
    """cv2.fisheye.calibrate of the views in use (no skew), each view's RMS, and the covariance of the
    eight intrinsics (`_covariance`) from cv2.fisheye.projectPoints's Jacobian."""
    obj = obj.astype(np.float64).reshape(-1, 1, 3)
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    try:
        rms, K, D, rvecs, tvecs = cv2.fisheye.calibrate(
            [obj] * len(used), [r.points.astype(np.float64).reshape(-1, 1, 2) for r in used], size, None, None,
            flags=flags, criteria=criteria)  # fmt: skip
    except cv2.error as e:  # an ill-conditioned set: OpenCV's own check, in one line
        raise VservoError(f"the fisheye fit failed ({str(e).strip().splitlines()[-1]})", FAILED) from None
    views = []
    for r, rvec, tvec in zip(used, rvecs, tvecs, strict=True):
        proj, jac = cv2.fisheye.projectPoints(obj, rvec, tvec, K, D)
        error = proj.reshape(-1, 2) - r.points
        r.rms_px = float(np.sqrt(np.mean(np.sum(error**2, axis=1))))
        views.append((error, jac[:, :8], jac[:, 8:14]))  # f (2), c (2), k (4); the view's rvec, tvec; the skew
    cov = _covariance(views)
    d = tuple(float(x) for x in D.ravel())
    camera = Camera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], size[0], size[1], dist=d, fisheye=True)
    std = dict(zip(FISHEYE_NAMES, np.sqrt(np.diag(cov)).tolist(), strict=True)) if cov is not None else \
        dict.fromkeys(FISHEYE_NAMES, float("nan"))  # fmt: skip
    return IntrinsicCalibration(camera, float(rms), std, results, None if cov is None else
                                {"parameters": list(FISHEYE_NAMES), "matrix": cov.tolist()})  # fmt: skip


def _free_distortion(cv2, flags: int, n: int) -> list[int]:
    """The distortion coefficients the fit estimated (indices into k1 k2 p1 p2 k3 …)."""
    fixed = {0: cv2.CALIB_FIX_K1, 1: cv2.CALIB_FIX_K2, 4: cv2.CALIB_FIX_K3}
    tangential = bool(flags & cv2.CALIB_ZERO_TANGENT_DIST)
    return [i for i in range(n) if not (flags & fixed.get(i, 0)) and not (tangential and i in (2, 3))]


def _intrinsics_covariance(cv2, used, obj, K, dist, rvecs, tvecs, free: list[int]) -> np.ndarray | None:
    """Covariance of the free intrinsics (OpenCV gives only the σ; a draw needs the correlations)."""
    views = []
    for r, rvec, tvec in zip(used, rvecs, tvecs, strict=True):
        proj, jac = cv2.projectPoints(obj.astype(np.float64), rvec, tvec, K, dist)
        views.append((proj.reshape(-1, 2) - r.points, jac[:, 6:][:, free], jac[:, :6]))
    return _covariance(views)


def _covariance(views: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray | None:
    """σ² (JᵀJ)⁻¹ of the intrinsics over every view's reprojection residuals, the views' own poses
    estimated alongside: each view's residuals (N,2), their derivatives by the intrinsics (2N,k) and
    by its pose (2N,6); None where the views do not determine them."""
    k, rows = views[0][1].shape[1], 2 * len(views[0][0])
    J = np.zeros((rows * len(views), k + 6 * len(views)))
    for v, (_, by_intrinsics, by_pose) in enumerate(views):
        J[rows * v : rows * (v + 1), :k] = by_intrinsics
        J[rows * v : rows * (v + 1), k + 6 * v : k + 6 * v + 6] = by_pose
    dof = J.shape[0] - J.shape[1]
    if dof <= 0:
        return None
    sigma2 = float(np.sum(np.concatenate([e.ravel() for e, _, _ in views]) ** 2)) / dof
    try:
        return sigma2 * np.linalg.inv(J.T @ J)[:k, :k]
    except np.linalg.LinAlgError:
        return None


# The board of a synthetic calibration set: 24 x 32 inner corners 2.5 mm apart (78 x 58 mm), dense and
# small enough to fill the image close to the port, where a housing's refraction shows most: a flat
# port's distance d0 is seen only in how the rays' bending grows with their angle, and a larger board
# held farther off shows it less (σ of d0 0.35 mm here, 0.75 mm with 4 mm squares, 20 views, 0.3 px).
CALIBRATION_BOARD = Board("chessboard", 24, 32, 0.0025)


def board_views(
    cam: Camera, board: Board, views: int = 20, seed: int = 0, fill: tuple[float, float] = (0.85, 1.0),
    tilt: float = math.radians(60),
) -> list[np.ndarray]:  # fmt: skip
    """Poses c_M_b of ``board`` for a calibration set through ``cam`` (and its housing): each view
    tilted by up to ``tilt`` about an axis in the image plane and turned up to ±0.5 rad about the
    optical axis, at the distance where its diagonal (margin included) spans a ``fill`` fraction of the image's
    (paraxially: a flat port's focal length is the lens's times the medium's index), shifted within
    what is left; a view is kept when the whole board, a margin of one square around its outer
    squares, lands in the image (the pattern's detectors need to see its border)."""
    rng = np.random.default_rng(seed)
    b_P = board.object_points()
    s, w, h_ = board.spacing, board.cols + 1, board.rows + 1  # the margin's corners: (-2s, -2s) to (w s, h s)
    edge = np.linspace(0.0, 1.0, 16)[:, None]
    corners = np.array([[-2.0, -2.0], [w, -2.0], [w, h_], [-2.0, h_], [-2.0, -2.0]]) * s
    outline = np.concatenate([a + edge * (b - a) for a, b in itertools.pairwise(corners)])
    outline = np.c_[outline, np.zeros(len(outline))]
    centre = from_pose(-b_P.mean(axis=0), np.zeros(3))
    diagonal = float(np.linalg.norm(np.ptp(outline, axis=0)))
    h = cam.housing
    f = cam.px * (h.medium_index if h is not None and h.kind == "flat" else 1.0)
    size = np.array([cam.width, cam.height], dtype=float)
    out: list[np.ndarray] = []
    for _ in range(1000 * views):
        if len(out) == views:
            return out
        a, angle, k = rng.uniform(0, 2 * math.pi), tilt * math.sqrt(rng.uniform()), rng.uniform(*fill)
        z = f * diagonal / (k * float(np.hypot(*size)))
        xy = rng.uniform(-1, 1, 2) * (1 - k) * size / (2 * f) * z
        c_M_b = from_pose(np.array([*xy, z]), np.array([math.cos(a) * angle, math.sin(a) * angle,
                                                         rng.uniform(-0.5, 0.5)])) @ centre  # fmt: skip
        uv = project(cam, outline @ c_M_b[:3, :3].T + c_M_b[:3, 3])
        if np.all(np.isfinite(uv)) and np.all((uv >= 0) & (uv <= size - 1)):
            out.append(c_M_b)
    raise VservoError(f"no {views} views of a {board.rows}x{board.cols} board fit a {cam.width}x{cam.height} image")


# The board a pinhole is calibrated under water on: 8 x 11 inner corners 40 mm apart, which fills the
# image at the tasks' range (about 1 m), where a pinhole fitted to a port's rays is least wrong.
WORKING_RANGE_BOARD = Board("chessboard", 8, 11, 0.04)


@functools.lru_cache(maxsize=16)
def underwater_pinhole(cam: Camera, views: int = 20, seed: int = 0) -> Camera:
    """The pinhole (OpenCV's k1 k2 p1 p2 k3) that a calibration finds from views of a board under
    water through ``cam``'s housing, noise-free: Lavest et al. 2000's in-water calibration, whose
    focal length absorbs most of the index and distortion part of the rest — a pinhole all the same,
    wrong where a ray's bending is not radial about the image's centre, and at ranges other than the
    calibration's (a port's rays do not meet in one point). The views: `board_views` of
    `WORKING_RANGE_BOARD`."""
    import cv2

    b_P = WORKING_RANGE_BOARD.object_points()
    images = [project(cam, b_P @ M[:3, :3].T + M[:3, 3]).astype(np.float32)
              for M in board_views(cam, WORKING_RANGE_BOARD, views, seed)]  # fmt: skip
    pinhole = with_camera(cam, housing=None)
    _, K, dist, _, _ = cv2.calibrateCamera(
        [b_P.astype(np.float32)] * views, images, (cam.width, cam.height), pinhole.K.copy(), np.zeros(5),
        flags=cv2.CALIB_USE_INTRINSIC_GUESS,
    )  # fmt: skip
    d = dist.ravel()
    return with_camera(pinhole, px=float(K[0, 0]), py=float(K[1, 1]), u0=float(K[0, 2]), v0=float(K[1, 2]),
                       dist=(*map(float, d[:5]), 0.0, 0.0, 0.0))  # fmt: skip
