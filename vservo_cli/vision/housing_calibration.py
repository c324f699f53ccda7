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

The fit keeps to what is physical (`bounds`: a flat port in front of the camera and beyond the lens,
tilted less than 60°; a dome's centre within half its radius of the camera's), and says which
parameter it ended on a bound of: a fit that fits there is of a wrong in-air camera or port. The
in-air intrinsics are taken as exact unless ``refine_intrinsics`` frees the focal lengths and the
principal point beside the housing (their shift from the in-air file and its σ reported); their
own uncertainty is not propagated.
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
INTRINSICS = ("px", "py", "u0", "v0")  # freed beside the housing by refine_intrinsics
LENS = 0.001  # m: the nearest a flat port's inner surface can be to the camera centre
TILT = np.sin(np.radians(60.0))  # a flat port's normal's x and y: within 60° of the optical axis
DOME_OFFSET = 0.5  # of the radius: the farthest the camera centre may be from the dome's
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
    camera: Camera | None = None  # the refined in-air intrinsics, with refine_intrinsics
    on_bound: tuple[str, ...] = ()  # the free parameters the fit ended on a bound of (`bounds`)

    @property
    def parameters(self) -> tuple[str, ...]:
        """The covariance's parameters: the housing's (`FREE`), then the intrinsics refined."""
        return FREE[self.housing.kind] + (INTRINSICS if self.camera is not None else ())

    @property
    def std(self) -> dict[str, float]:
        """Each free parameter's standard deviation (m for lengths, unit-vector components for the
        normal, px for the intrinsics)."""
        return dict(zip(self.parameters, np.sqrt(np.diag(self.covariance)).tolist(), strict=True))

    @property
    def tilt_deg(self) -> float:
        """A flat port's normal: its angle from the optical axis (°)."""
        return float(np.degrees(np.arccos(np.clip(self.housing.normal[2], -1.0, 1.0))))

    @property
    def tilt_std_deg(self) -> float:
        """A flat port's normal: the RMS angle between the true and the estimated normal, 1σ (°)."""
        return float(np.degrees(np.sqrt(np.trace(self.covariance[1:3, 1:3]))))


def housing_parameters(h: Housing) -> np.ndarray:
    """The free parameters of ``h`` (`FREE`'s order)."""
    return np.array([h.distance, *h.normal[:2]]) if h.kind == "flat" else np.array(h.offset)


def with_parameters(h: Housing, p: np.ndarray) -> Housing:
    """``h`` with its free parameters ``p``; a flat port's normal (p1, p2, √(1 − p1² − p2²))."""
    if h.kind == "flat":
        nz = np.sqrt(max(1.0 - p[1] ** 2 - p[2] ** 2, 1e-12))
        return replace(h, distance=float(p[0]), normal=(float(p[1]), float(p[2]), float(nz)))
    return replace(h, offset=tuple(map(float, p)))


def bounds(h: Housing) -> tuple[np.ndarray, np.ndarray]:
    """The physical range of a housing's free parameters (`FREE`'s order)."""
    if h.kind == "flat":
        return np.array([LENS, -TILT, -TILT]), np.array([1.0, TILT, TILT])
    return np.full(3, -DOME_OFFSET * h.radius), np.full(3, DOME_OFFSET * h.radius)


def fit_housing(
    b_P: np.ndarray, views: list[np.ndarray], in_air: Camera, start: Housing, refine_intrinsics: bool = False,
) -> HousingFit:  # fmt: skip
    """The housing of kind ``start.kind`` that the pixels ``views`` (each (N,2), the board's points
    ``b_P`` (N,3) in its own frame) were seen through, the camera's in-air intrinsics ``in_air`` (or,
    with ``refine_intrinsics``, its px, py, u0 and v0 found with it), from the nominal housing
    ``start`` (whose fixed parts are kept), within the housing's physical `bounds`."""
    from scipy.optimize import least_squares

    if start.kind not in FREE:
        raise VservoError(f"a housing of kind {start.kind!r} has nothing to calibrate (flat or dome)")
    k = len(FREE[start.kind]) + (len(INTRINSICS) if refine_intrinsics else 0)
    V, N = len(views), len(b_P)
    uv = np.concatenate(views)

    def camera(x: np.ndarray) -> Camera:
        cam = replace(in_air, housing=with_parameters(start, x[:3]))
        return replace(cam, **dict(zip(INTRINSICS, map(float, x[3:k]), strict=True))) if refine_intrinsics else cam

    def pixels(x: np.ndarray) -> np.ndarray:
        c_P = np.concatenate([b_P @ M[:3, :3].T + M[:3, 3] for M in _poses(x[k:])])
        e = (project(camera(x), c_P) - uv).ravel()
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

    low, high = bounds(start)
    intrinsics = [getattr(in_air, n) for n in INTRINSICS] if refine_intrinsics else []
    x0 = np.concatenate([np.clip(housing_parameters(start), low, high), intrinsics,
                         *(_start_pose(b_P, u, in_air, start) for u in views)])  # fmt: skip
    free = np.full(len(x0) - len(low), np.inf)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        solution = least_squares(pixels, x0, jac=jacobian, method="lm", xtol=1e-12, ftol=1e-12)
        if np.any(solution.x[:3] < low) or np.any(solution.x[:3] > high):  # fitted again within them
            solution = least_squares(pixels, x0, jac=jacobian, bounds=(np.r_[low, -free], np.r_[high, free]),
                                     method="trf", x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12)  # fmt: skip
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
    margin = 1e-6 * (high - low)
    held = (solution.x[:3] <= low + margin) | (solution.x[:3] >= high - margin)
    return HousingFit(
        with_parameters(start, solution.x[:3]),
        covariance,
        float(np.sqrt(np.mean(np.sum(e**2, axis=2)))),
        np.sqrt(np.mean(np.sum(e**2, axis=2), axis=1)),
        _poses(solution.x[k:]),
        replace(camera(solution.x), housing=None) if refine_intrinsics else None,
        tuple(n for n, h in zip(FREE[start.kind], held, strict=True) if h),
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


MOVED = 4.0  # σ: an intrinsic the views put this far from the in-air file's is not that camera's


@dataclass
class HousingCalibration:
    """The camera (in-air intrinsics, or refined ones) behind the calibrated housing, the fit, each
    image's fate, and how far the views put each intrinsic from the in-air file's (its shift in px and
    that shift over its σ: the refined fit's, and the in-air file's where it gives one)."""

    camera: Camera
    fit: HousingFit
    images: list[ImageResult]
    intrinsics_shift: dict[str, dict[str, float]]

    @property
    def rms_px(self) -> float:
        return self.fit.rms_px

    @property
    def std(self) -> dict[str, float]:
        """The σ of each free parameter, named as the camera file names it (housing.distance, …, px)."""
        return {(k if k in INTRINSICS else f"housing.{k}"): v for k, v in self.fit.std.items()}

    @property
    def covariance(self) -> dict:
        """The free parameters' covariance as the .meta.json holds it."""
        return {"parameters": list(self.std), "matrix": self.fit.covariance.tolist()}

    @property
    def moved(self) -> dict[str, dict[str, float]]:
        """The intrinsics the views put beyond `MOVED` σ from the in-air file's."""
        return {k: v for k, v in self.intrinsics_shift.items() if abs(v["sigmas"]) > MOVED}


def calibrate_housing(
    images: list[tuple[str, np.ndarray | None]], board: Board, in_air: Camera, start: Housing,
    outlier_factor: float = 3.0, refine_intrinsics: bool = False, in_air_std: dict[str, float] | None = None,
) -> HousingCalibration:  # fmt: skip
    """The housing from (name, grey image or None if unreadable) pairs of underwater views of
    ``board``, the in-air intrinsics ``in_air`` (their σ ``in_air_std`` where the in-air calibration
    gave them) and the nominal housing ``start``; images are rejected as
    `vision.calibration.calibrate_intrinsics` rejects them. The intrinsics are refined with the
    housing where ``refine_intrinsics`` asks; otherwise a second fit frees them to check the in-air
    file against the views. A fit on a bound, or intrinsics that moved beyond `MOVED` σ, is warned of."""
    results, size = detect_views(images, board)
    if in_air.width and size is not None and size != (in_air.width, in_air.height):
        raise VservoError(f"the images are {size[0]}x{size[1]}, the in-air camera's {in_air.width}x{in_air.height}")
    if not in_air.width and size is not None:  # a camera file without its image size: the images'
        in_air = replace(in_air, width=size[0], height=size[1])
    b_P = board.object_points()

    def corners(used) -> list[np.ndarray]:
        return [r.points.astype(float) for r in used]

    def fit(used: list[ImageResult]) -> HousingFit:
        result = fit_housing(b_P, corners(used), in_air, start, refine_intrinsics)
        for r, rms in zip(used, result.view_rms_px, strict=True):
            r.rms_px = float(rms)
        return result

    result = reject_outliers(results, fit, outlier_factor)
    if not result.rms_px <= MAX_RMS_PX:
        raise VservoError(
            f"the housing's fit leaves {result.rms_px:.2f} px RMS, over {MAX_RMS_PX:g}: no port of this kind explains "
            "these views; check the pattern's --rows, --cols and --spacing, the in-air camera and --housing", FAILED,
        )  # fmt: skip
    # the intrinsics freed on the views the fit kept, its per-view RMS left as the fit's
    check = result if refine_intrinsics else fit_housing(
        b_P, corners(r for r in results if r.status == "used"), in_air, start, True)  # fmt: skip
    shift = _shift(check, in_air, in_air_std or {})
    calibration = HousingCalibration(replace(result.camera or in_air, housing=result.housing), result, results, shift)
    _warn(calibration, refine_intrinsics)
    return calibration


def _shift(refined: HousingFit, in_air: Camera, in_air_std: dict[str, float]) -> dict[str, dict[str, float]]:
    """Each intrinsic of the fit ``refined`` less the in-air file's, and that over the σ of the two."""
    out = {}
    for name in INTRINSICS:
        delta = getattr(refined.camera, name) - getattr(in_air, name)
        sigma = float(np.hypot(refined.std[name], in_air_std.get(name, 0.0)))
        out[name] = {"shift": float(delta), "sigmas": float(delta / sigma) if sigma > 0 else float("inf")}
    return out


BOUND_MEANS = {"distance": "the port at the nearest it may be to the lens", "normal.x": "the port tilted 60°",
               "normal.y": "the port tilted 60°"}  # fmt: skip


def _warn(c: HousingCalibration, refined: bool) -> None:
    """One line each: a parameter on its bound, intrinsics that moved, a dome fit that looks flat."""
    h, hint = c.fit.housing, "" if refined else " (--refine-intrinsics fits them with the port)"
    for name in c.fit.on_bound:
        what = BOUND_MEANS.get(name, f"the camera centre {DOME_OFFSET:g} radius from the dome's")
        warnings.warn(f"the housing's fit ends on a bound of housing.{name}, {what}: the in-air camera or the port "
                      f"is not what was given{hint}", VservoWarning, stacklevel=3)  # fmt: skip
    if c.moved:
        moved = ", ".join(f"{k} {v['shift']:+.2f} px ({v['sigmas']:+.0f}σ)" for k, v in c.moved.items())
        said = "refined with the port, the intrinsics moved" if refined else "the underwater views put"
        warnings.warn(f"{said} {moved} from the in-air file's: that calibration does not fit this camera as it "
                      f"is{hint}", VservoWarning, stacklevel=3)  # fmt: skip
    if h.kind == "dome" and np.linalg.norm(h.offset) > 0.25 * h.radius:  # a fit that fits, of the wrong port
        warnings.warn(f"the camera centre comes out {1e3 * np.linalg.norm(h.offset):.0f} mm from the centre of a "
                      f"{1e3 * h.radius:.0f} mm dome: is the port flat?", VservoWarning, stacklevel=3)  # fmt: skip
