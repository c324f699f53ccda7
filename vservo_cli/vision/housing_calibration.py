"""A camera's housing under water from views of a planar pattern, its in-air intrinsics known.

Behind a flat port the unknowns are the port's distance d0 from the camera centre and its normal
(two angles); behind a dome, the camera centre's offset from the dome's centre. The glass's
thickness and index, the dome's radius and the medium's index are the maker's and the water's
figures, held fixed. The housing and every view's pose of the board are found together by
Levenberg-Marquardt on the refracted reprojection error — each board point projected through both
surfaces of the port (`core.housing`), as Jordt-Sedlazeck & Koch (2012) and She et al. (2022) do for
flat and dome ports — started from the in-air intrinsics and the nominal housing, each view's pose
from the rays the nominal housing gives (the plane's homography, OpenCV's IPPE). The covariance of
the housing's parameters is σ² (JᵀJ)⁻¹ over all residuals, the views' poses estimated alongside.
The in-air intrinsics are taken as exact: their own uncertainty is not propagated.
"""

import warnings
from dataclasses import dataclass, replace

import numpy as np

from vservo_cli.core.camera import Camera, pixel_to_normalized, project
from vservo_cli.core.errors import FAILED, VservoError, VservoWarning
from vservo_cli.core.geometry import from_pose
from vservo_cli.core.housing import Housing, rays
from vservo_cli.vision.calibration import Board, ImageResult, detect_views, reject_outliers

# what a calibration estimates of each kind of port
FREE = {"flat": ("distance", "normal.x", "normal.y"), "dome": ("offset.x", "offset.y", "offset.z")}
_STEP = 1e-6  # of the central differences: m and rad
_NO_RAY = 1e3  # px: the residual of a point the port cannot image (past the critical angle)
MAX_RMS_PX = 2.0  # a fit that leaves more is of the wrong pattern, camera or port, not a calibration


@dataclass(frozen=True)
class HousingFit:
    """The housing that best explains the views, its parameters' covariance (`FREE`'s order), the
    reprojection RMS overall and per view, and each view's pose of the board c_M_b."""

    housing: Housing
    covariance: np.ndarray
    rms_px: float
    view_rms_px: np.ndarray
    c_M_b: list[np.ndarray]

    @property
    def std(self) -> dict[str, float]:
        """Each free parameter's standard deviation (m for lengths, unit-vector components for the normal)."""
        return dict(zip(FREE[self.housing.kind], np.sqrt(np.diag(self.covariance)).tolist(), strict=True))

    @property
    def tilt_deg(self) -> float:
        """A flat port's normal: its angle from the optical axis (°)."""
        return float(np.degrees(np.arccos(np.clip(self.housing.normal[2], -1.0, 1.0))))

    @property
    def tilt_std_deg(self) -> float:
        """A flat port's normal: the RMS angle between the true and the estimated normal, 1σ (°)."""
        return float(np.degrees(np.sqrt(np.trace(self.covariance[1:, 1:]))))


def housing_parameters(h: Housing) -> np.ndarray:
    """The free parameters of ``h`` (`FREE`'s order)."""
    return np.array([h.distance, *h.normal[:2]]) if h.kind == "flat" else np.array(h.offset)


def with_parameters(h: Housing, p: np.ndarray) -> Housing:
    """``h`` with its free parameters ``p``; a flat port's normal (p1, p2, √(1 − p1² − p2²))."""
    if h.kind == "flat":
        nz = np.sqrt(max(1.0 - p[1] ** 2 - p[2] ** 2, 1e-12))
        return replace(h, distance=float(p[0]), normal=(float(p[1]), float(p[2]), float(nz)))
    return replace(h, offset=tuple(map(float, p)))


def fit_housing(b_P: np.ndarray, views: list[np.ndarray], in_air: Camera, start: Housing) -> HousingFit:
    """The housing of kind ``start.kind`` that the pixels ``views`` (each (N,2), the board's points
    ``b_P`` (N,3) in its own frame) were seen through, the camera's in-air intrinsics ``in_air``,
    from the nominal housing ``start`` (whose fixed parts are kept)."""
    from scipy.optimize import least_squares

    if start.kind not in FREE:
        raise VservoError(f"a housing of kind {start.kind!r} has nothing to calibrate (flat or dome)")
    k, V, N = len(FREE[start.kind]), len(views), len(b_P)
    uv = np.concatenate(views)

    def pixels(x: np.ndarray) -> np.ndarray:
        cam = replace(in_air, housing=with_parameters(start, x[:k]))
        c_P = np.concatenate([b_P @ M[:3, :3].T + M[:3, 3] for M in _poses(x[k:])])
        e = (project(cam, c_P) - uv).ravel()
        return np.where(np.isfinite(e), e, _NO_RAY)

    def jacobian(x: np.ndarray) -> np.ndarray:
        J = np.zeros((2 * N * V, len(x)))
        for i in range(k):  # the housing moves every view's points
            J[:, i] = _difference(pixels, x, np.eye(len(x))[i])
        for j in range(6):  # a view's pose moves its own points only: all views' j-th at once
            d = np.zeros(len(x))
            d[k + j :: 6] = 1.0
            column = _difference(pixels, x, d).reshape(V, 2 * N)
            for v in range(V):
                J[2 * N * v : 2 * N * (v + 1), k + 6 * v + j] = column[v]
        return J

    x0 = np.concatenate([housing_parameters(start), *(_start_pose(b_P, u, in_air, start) for u in views)])
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        solution = least_squares(pixels, x0, jac=jacobian, method="lm", xtol=1e-12, ftol=1e-12)
        J = jacobian(solution.x)
    e = solution.fun.reshape(V, N, 2)
    dof = J.shape[0] - J.shape[1]  # residuals less parameters
    sigma2 = float(solution.fun @ solution.fun) / dof
    try:
        covariance = sigma2 * np.linalg.inv(J.T @ J)[:k, :k]
    except np.linalg.LinAlgError:
        covariance = np.full((k, k), np.inf)
    if not (np.all(np.isfinite(covariance)) and np.all(np.abs(e) < _NO_RAY)):
        raise VservoError("the housing could not be calibrated from these views (the fit did not converge)", FAILED)
    return HousingFit(
        with_parameters(start, solution.x[:k]),
        covariance,
        float(np.sqrt(np.mean(np.sum(e**2, axis=2)))),
        np.sqrt(np.mean(np.sum(e**2, axis=2), axis=1)),
        _poses(solution.x[k:]),
    )


def _difference(f, x: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """f's derivative at x along ``direction``, by central differences."""
    return (f(x + _STEP * direction) - f(x - _STEP * direction)) / (2 * _STEP)


def _poses(x: np.ndarray) -> list[np.ndarray]:
    """Each view's c_M_b from its (t, θu) in ``x``."""
    return [from_pose(p[:3], p[3:]) for p in x.reshape(-1, 6)]


def _start_pose(b_P: np.ndarray, uv: np.ndarray, in_air: Camera, start: Housing) -> np.ndarray:
    """A view's (t, θu) from the directions in water of its pixels' rays through the nominal housing,
    as a pinhole at the camera centre would see them (IPPE on the board's plane)."""
    import cv2

    _, direction = rays(start, pixel_to_normalized(in_air, uv))
    xy = direction[:, :2] / direction[:, 2:]
    ok, rvec, tvec = cv2.solvePnP(b_P, xy, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise VservoError("a view of the pattern gives no pose to start the housing's calibration from", FAILED)
    return np.concatenate([tvec.ravel(), rvec.ravel()])


@dataclass
class HousingCalibration:
    """The camera (in-air intrinsics) behind the calibrated housing, the fit and each image's fate."""

    camera: Camera
    fit: HousingFit
    images: list[ImageResult]

    @property
    def rms_px(self) -> float:
        return self.fit.rms_px

    @property
    def std(self) -> dict[str, float]:
        """The σ of each free parameter, named as the camera file's block names it (housing.distance, …)."""
        return {f"housing.{k}": v for k, v in self.fit.std.items()}

    @property
    def covariance(self) -> dict:
        """The free parameters' covariance as the .meta.json holds it."""
        return {"parameters": list(self.std), "matrix": self.fit.covariance.tolist()}


def calibrate_housing(
    images: list[tuple[str, np.ndarray | None]], board: Board, in_air: Camera, start: Housing,
    outlier_factor: float = 3.0,
) -> HousingCalibration:  # fmt: skip
    """The housing from (name, grey image or None if unreadable) pairs of underwater views of
    ``board``, the in-air intrinsics ``in_air`` and the nominal housing ``start``; images are
    rejected as `vision.calibration.calibrate_intrinsics` rejects them."""
    results, size = detect_views(images, board)
    if in_air.width and size is not None and size != (in_air.width, in_air.height):
        raise VservoError(f"the images are {size[0]}x{size[1]}, the in-air camera's {in_air.width}x{in_air.height}")
    if not in_air.width and size is not None:  # a camera file without its image size: the images'
        in_air = replace(in_air, width=size[0], height=size[1])
    b_P = board.object_points()

    def fit(used: list[ImageResult]) -> HousingFit:
        result = fit_housing(b_P, [r.points.astype(float) for r in used], in_air, start)
        for r, rms in zip(used, result.view_rms_px, strict=True):
            r.rms_px = float(rms)
        return result

    result = reject_outliers(results, fit, outlier_factor)
    if not result.rms_px <= MAX_RMS_PX:
        raise VservoError(
            f"the housing's fit leaves {result.rms_px:.2f} px RMS, over {MAX_RMS_PX:g}: no port of this kind explains "
            "these views; check the pattern's --rows, --cols and --spacing, the in-air camera and --housing", FAILED,
        )  # fmt: skip
    h = result.housing
    if h.kind == "dome" and np.linalg.norm(h.offset) > 0.25 * h.radius:  # a fit that fits, of the wrong port
        warnings.warn(f"the camera centre comes out {1e3 * np.linalg.norm(h.offset):.0f} mm from the centre of a "
                      f"{1e3 * h.radius:.0f} mm dome: is the port flat?", VservoWarning, stacklevel=2)  # fmt: skip
    return HousingCalibration(replace(in_air, housing=h), result, results)
