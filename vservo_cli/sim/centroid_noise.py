"""What the dot tracker makes of a rendered dot, as a model that a feature-level observer draws from.

A dot's image is an ellipse, and the tracker (`vision.tracking`, on frames of `sim.render`) measures
its centroid, not the projection of the disc's centre: under perspective the two differ, mostly
along the ellipse's minor axis (`ellipses`, in closed form). About that centroid the tracker errs in
two ways, each with its own spread along the ellipse's minor and major axes (`Spread`, of the dot's
apparent radius and the cosine of its obliquity):

- the image noise's part, drawn anew every frame (no correlation from frame to frame), in proportion
  to the image noise;
- the rendering's part (the supersampled, 8-bit edges and the tracker's threshold on them: a function
  of where the dot falls between the pixels, present without any image noise), which stays while the
  dot stays where it was and is new once the dot has moved: between two frames its correlation is
  exp(−d / length_px) after a move of d pixels; and a small mean (u, v) error, every dot alike.

The numbers are data, fitted on rendered frames by benchmarks/fit_centroid_noise.py and kept in
datasets/noise/centroid.yaml (`load`). An observer computes a dot's ellipse and the matrix of its
error when the dot's image has changed, and draws each frame's error from them: `kernels.dot_noise`
(compiled, its NumPy twin `kernels.python.dot_noise`) with the numbers `CentroidNoise.kernel_parameters`.
"""

import functools
from dataclasses import dataclass

import numpy as np
import yaml

from vservo_cli import kernels
from vservo_cli.core.builtin import builtin_dir
from vservo_cli.core.camera import Camera

R0_PX = 5.0  # the apparent radius a spread's s is given at


@dataclass(frozen=True)
class Spread:
    """σ(r, c) = s · (r / R0_PX)^q · c^(−p) pixels: an error's standard deviation along one axis of a
    dot's ellipse, for its apparent radius r (px, the semi-major axis) and the cosine c of its
    obliquity."""

    s: float
    q: float
    p: float

    def __call__(self, radius_px: np.ndarray, cos: np.ndarray) -> np.ndarray:
        return self.s * (np.asarray(radius_px) / R0_PX) ** self.q * np.asarray(cos) ** -self.p


@dataclass(frozen=True)
class CentroidNoise:
    """The tracker's error about a dot's ellipse centroid (px), fitted at image noise ``level_px``
    (the scenarios' pixel_noise of the rendering: 0.3, two grey levels), over apparent radii
    ``radius_px`` and cosines ``cos`` (a dot beyond them is given the nearest measured size or angle)."""

    level_px: float
    minor_noise: Spread  # the image noise's part, along the ellipse's minor axis
    major_noise: Spread  # … and along its major axis
    minor_render: Spread  # the rendering's part, along the minor axis
    major_render: Spread  # … and along the major axis
    length_px: float  # the rendering part's correlation length along the dot's path in the image
    offset_px: tuple[float, float]  # the rendering part's mean (u, v), every dot alike
    radius_px: tuple[float, float]  # the apparent radii measured over
    cos: tuple[float, float]  # the cosines of obliquity measured over

    @functools.cached_property
    def kernel_parameters(self) -> np.ndarray:
        """The model packed as the kernels read it (`kernels.dot_noise`, NOISE_SIZE numbers)."""
        spreads = (self.minor_render, self.minor_noise, self.major_render, self.major_noise)
        return np.array([*(np.log(x.s) for x in spreads), *(x.q for x in spreads), *(x.p for x in spreads),
                         *self.radius_px, *self.cos, self.length_px, *self.offset_px, self.level_px, R0_PX])  # fmt: skip

    def errors(
        self, shape: "Ellipses", moved_px: np.ndarray, z: np.ndarray, draws: np.ndarray, level_px: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each dot's error about its centroid (N,2) at image noise ``level_px`` and the rendering
        part's standardised state after this frame (N,2), from its state ``z`` at the dot's last frame
        (NaN for a dot not seen before) ``moved_px`` pixels ago, and four standard normal draws a dot
        ``draws`` (N,4): AR(1) along the path, z' = ρ z + √(1 − ρ²) ε with ρ = exp(−d / length_px)
        (`kernels.centroid_step`), L of `kernels.centroid_mixing`: what an observer draws each frame."""
        noise = self.kernel_parameters
        L = kernels.centroid_mixing(noise, np.ascontiguousarray(shape.minor.T), shape.radius_px, shape.cos, level_px)
        moved = np.where(np.isnan(z[:, 0]), np.nan, moved_px)
        error, z = kernels.centroid_step(noise, L, moved, np.nan_to_num(z).T, np.ascontiguousarray(draws.T))
        return error.T, z.T


@dataclass(frozen=True)
class Ellipses:
    """The images of discs under a pinhole: per disc, how far its ellipse's centre (its area centroid)
    lies from the projection of the disc's centre (N,2), the unit direction of its minor axis (N,2),
    its semi-major axis (N, px) and the cosine of its obliquity (N)."""

    shift: np.ndarray
    minor: np.ndarray
    radius_px: np.ndarray
    cos: np.ndarray


def ellipses(cam: Camera, c_P: np.ndarray, c_n: np.ndarray, radius: np.ndarray) -> Ellipses:
    """The ellipses of discs (centres c_P (N,3), unit normals c_n (N,3) in the camera frame, radii (N))
    through the camera's pinhole, in closed form.

    A ray m = (x, y, 1) meets the disc's plane n·X = n·C = d at X = d m / (n·m), on the circle when
    |d m − (n·m) C|² = R² (n·m)²: the cone mᵀ Q m = 0, Q = d² I − d (n Cᵀ + C nᵀ) + (|C|² − R²) n nᵀ
    (negative inside). With Q = [[A, b], [bᵀ, f]] in normalised coordinates, the ellipse's centre is
    −A⁻¹ b, and its axes those of A in pixels, diag(1/px, 1/py) A diag(1/px, 1/py). Distortion and a
    housing bend the ellipse by their local scale, which these sub-pixel shifts ignore.
    """
    rows = (np.ascontiguousarray(np.asarray(x, float).T) for x in (c_P, c_n))
    shift, minor, radius_px, cos = kernels.disc_ellipses(cam.px, cam.py, *rows, np.asarray(radius, float))
    return Ellipses(shift.T, minor.T, radius_px, cos)


@functools.cache
def load() -> CentroidNoise:
    """The model as fitted (datasets/noise/centroid.yaml)."""
    text = (builtin_dir("noise") / "centroid.yaml").read_text(encoding="utf-8")
    data = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))  # libyaml's where built
    m, sample = data["model"], data["sample"]
    spreads = {k: Spread(**m[k]) for k in ("minor_noise", "major_noise", "minor_render", "major_render")}
    return CentroidNoise(
        float(m["level_px"]),
        **spreads,
        length_px=float(m["length_px"]),
        offset_px=tuple(map(float, m["offset_px"])),
        radius_px=tuple(map(float, sample["radius_px"])),
        cos=tuple(map(float, sample["cos"])),
    )
