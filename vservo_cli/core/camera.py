"""Pinhole camera with OpenCV's distortion model or ViSP's one-term radial model, or a fisheye lens.

Pixels (u, v) and normalised coordinates (x, y) = (X/Z, Y/Z) are related by
u = u0 + px·x_d, v = v0 + py·y_d, where (x_d, y_d) is the distorted point:
- OpenCV (``dist`` = k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4]]]): the rational radial,
  tangential and thin-prism terms of ``cv2.projectPoints``; unprojection inverts them iteratively;
- ViSP (``kud``, ``kdu``, vpCameraParameters): x_d = x (1 + kud r²) with r² = x² + y², and
  unprojection by its own approximate inverse x = x_d (1 + kdu r_d²);
- fisheye (``fisheye``, ``dist`` = k1 k2 k3 k4): the equidistant (Kannala-Brandt) model of
  ``cv2.fisheye``, ROS's ``equidistant`` and ViSP's ProjWithKannalaBrandtDistortion: with
  θ = atan r, x_d = x θ_d / r where θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸); unprojection
  solves θ_d's polynomial for θ by Newton's method.
"""

from dataclasses import dataclass, replace

import numpy as np

from vservo_cli import kernels
from vservo_cli.core import housing as port
from vservo_cli.core.errors import VservoError

_DIST_LENGTHS = (0, 4, 5, 8, 12)
_MODELS = ("pinhole", "opencv", "visp", "fisheye")


@dataclass(frozen=True)
class Camera:
    """Intrinsics in pixels; ``width``/``height`` are 0 when unknown; ``housing`` the port it looks
    through under water (None: in air), which `project` refracts through."""

    px: float
    py: float
    u0: float
    v0: float
    width: int = 0
    height: int = 0
    dist: tuple[float, ...] = ()
    kud: float = 0.0
    kdu: float = 0.0
    housing: port.Housing | None = None
    fisheye: bool = False

    def __post_init__(self) -> None:
        for name in ("px", "py", "u0", "v0", "kud", "kdu"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "dist", tuple(float(x) for x in self.dist))
        if self.fisheye:
            if len(self.dist) not in (0, 4) or self.kud or self.kdu:
                raise VservoError(f"a fisheye camera has 4 distortion coefficients (k1 k2 k3 k4), not {len(self.dist)}")
            object.__setattr__(self, "dist", self.dist or (0.0,) * 4)
        if len(self.dist) not in _DIST_LENGTHS:
            raise VservoError(
                f"{len(self.dist)} distortion coefficients: expected one of {', '.join(map(str, _DIST_LENGTHS))}"
            )
        if self.dist and (self.kud or self.kdu):
            raise VservoError(
                "a camera has either OpenCV distortion coefficients or ViSP's kud/kdu, not both"
            )
        if not (self.px > 0 and self.py > 0 and np.isfinite([self.px, self.py, self.u0, self.v0]).all()):
            raise VservoError(f"invalid intrinsics px={self.px}, py={self.py}, u0={self.u0}, v0={self.v0}")
        if not np.isfinite([*self.dist, self.kud, self.kdu]).all():
            raise VservoError(
                f"distortion coefficients must be finite numbers, not {[*self.dist, self.kud, self.kdu]}"
            )
        if (
            self.width < 0
            or self.height < 0
            or self.width != int(self.width)
            or self.height != int(self.height)
        ):
            raise VservoError(
                f"image size {self.width} x {self.height}: whole numbers of pixels, 0 if unknown"
            )
        # The parameters as the compiled kernels take them, built once: a loop asks every frame.
        # model (0 pinhole, 1 OpenCV, 2 ViSP, 3 fisheye), kud, kdu, u0, v0, px, py, the 12 coefficients (a
        # fisheye's k1 k2 k3 k4 first).
        params = np.array(
            [
                _MODELS.index(self.model),
                self.kud,
                self.kdu,
                self.u0,
                self.v0,
                self.px,
                self.py,
                *self.dist,
                *(0.0,) * (12 - len(self.dist)),
            ]
        )
        params.flags.writeable = False
        object.__setattr__(self, "kernel_parameters", params)

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix."""
        return np.array([[self.px, 0.0, self.u0], [0.0, self.py, self.v0], [0.0, 0.0, 1.0]])

    @property
    def model(self) -> str:
        """``pinhole``, ``opencv``, ``visp`` or ``fisheye``."""
        if self.fisheye:
            return "fisheye"
        if any(self.dist):
            return "opencv"
        return "visp" if (self.kud or self.kdu) else "pinhole"

    def opencv_dist(self) -> np.ndarray:
        """OpenCV's coefficient vector for this camera (ViSP's kud is OpenCV's k1 exactly; a fisheye's
        k1 k2 k3 k4, as `cv2.fisheye` takes them)."""
        if self.model == "visp":
            return np.array([self.kud, 0.0, 0.0, 0.0, 0.0])
        return np.array(self.dist or (0.0,) * 5, dtype=float)


def distort(cam: Camera, xy: np.ndarray) -> np.ndarray:
    """Normalised undistorted (N,2) → normalised distorted (N,2)."""
    return kernels.distort(cam, xy)


def normalized_to_pixel(cam: Camera, xy: np.ndarray) -> np.ndarray:
    """(N,2) normalised coordinates → (N,2) pixels, distortion applied."""
    xd = kernels.distort(cam, np.atleast_2d(np.asarray(xy, dtype=float)))
    return np.stack([cam.u0 + cam.px * xd[:, 0], cam.v0 + cam.py * xd[:, 1]], axis=1)


def pixel_to_normalized(cam: Camera, uv: np.ndarray, iterations: int = 20) -> np.ndarray:
    """(N,2) pixels → (N,2) normalised coordinates, distortion removed.

    OpenCV's model is inverted by the fixed-point iteration x ← (x_d − Δ(x)) / radial(x), as
    ``cv2.undistortPoints`` does; ViSP's by its own inverse term: x = x_d (1 + kdu r_d²).
    """
    return kernels.normalize(cam, np.atleast_2d(np.asarray(uv, dtype=float)), iterations)


def project(cam: Camera, c_P: np.ndarray) -> np.ndarray:
    """Pixels (N,2) of points (N,3) given in the camera frame (through its housing, if it has one)."""
    c_P = np.atleast_2d(np.asarray(c_P, dtype=float))
    if cam.housing is not None:
        return normalized_to_pixel(cam, port.normalized(cam.housing, c_P))
    return kernels.project(cam, c_P)


def with_error(
    cam: Camera, error: float = 0.0, relative: dict[str, float] | None = None, distortion=None
) -> Camera:
    """The camera as believed with calibration errors: px, py, u0, v0 scaled by 1 + E (the paper's
    "calibration +20 %", E = 0.2, of Tables 1 and 2) plus each one's own relative error in
    ``relative``; ``distortion`` (k1 k2 p1 p2 k3) added to the coefficients."""
    for name in ("px", "py", "u0", "v0"):
        s = 1.0 + error + (relative or {}).get(name, 0.0)
        if s <= 0:
            raise VservoError(f"a calibration error of {s - 1:+g} makes {name} non-positive")
        cam = replace(cam, **{name: getattr(cam, name) * s})
    if distortion is not None and any(distortion):
        if cam.fisheye:
            raise VservoError("distortion errors are OpenCV's k1 k2 p1 p2 k3, which a fisheye camera has not")
        cam = replace(cam, dist=tuple(cam.opencv_dist()[:5] + np.asarray(distortion, dtype=float)))
    return cam


def fit_visp_distortion(cam: Camera, samples: int = 41) -> tuple[Camera, float]:
    """ViSP's one-term model (kud, kdu) fitted by least squares to an OpenCV-model camera.

    Returns the ViSP camera and the largest pixel disagreement of its projection over the image
    (0 when the OpenCV model was k1 alone: then kud = k1 exactly and only kdu is fitted).
    """
    if cam.model != "opencv":
        return cam, 0.0
    w = cam.width or 2 * cam.u0
    h = cam.height or 2 * cam.v0
    uu, vv = np.meshgrid(np.linspace(0, w, samples), np.linspace(0, h, samples))
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    x = pixel_to_normalized(cam, uv)  # undistorted
    xd = distort(cam, x)
    r2 = np.sum(x**2, axis=1, keepdims=True)
    rd2 = np.sum(xd**2, axis=1, keepdims=True)
    # Both models are linear in their coefficient: x_d − x = kud·x·r², x − x_d = kdu·x_d·r_d².
    a, b = (x * r2).ravel(), (xd - x).ravel()
    kud = float(a @ b / (a @ a)) if a @ a > 0 else 0.0
    a, b = (xd * rd2).ravel(), (x - xd).ravel()
    kdu = float(a @ b / (a @ a)) if a @ a > 0 else 0.0
    visp = replace(cam, dist=(), kud=kud, kdu=kdu)
    err = float(np.max(np.linalg.norm(normalized_to_pixel(visp, x) - uv, axis=1)))
    return visp, err
