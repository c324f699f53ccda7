"""What the dot tracker makes of a rendered dot, as a model that a feature-level observer draws from.

A dot's image is an ellipse, and the tracker (`vision.tracking`, on frames of `sim.render`) measures
its centroid, not the projection of the disc's centre: under perspective the two differ along the
ellipse's minor axis (`ellipses`, in closed form). About that centroid the tracker errs in two ways,
each with its own spread along the ellipse's minor and major axes (`Spread`, of the dot's apparent
radius and the cosine of its obliquity):

- the image noise's part, drawn anew every frame (no correlation from frame to frame), in proportion
  to the image noise;
- the rendering's part (the supersampled, 8-bit edges and the tracker's threshold on them: a function
  of where the dot falls between the pixels, present without any image noise), which stays while the
  dot stays where it was and is new once the dot has moved: between two frames its correlation is
  exp(−d / length_px) after a move of d pixels; and a small mean (u, v) error, every dot alike.

The numbers are data, fitted on rendered frames by benchmarks/fit_centroid_noise.py and kept in
datasets/noise/centroid.yaml (`load`).
"""

import functools
from dataclasses import dataclass

import numpy as np
import yaml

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

    def errors(
        self, shape: "Ellipses", moved_px: np.ndarray, z: np.ndarray, draws: np.ndarray, level_px: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each dot's error about its centroid (N,2) at image noise ``level_px`` and the rendering
        part's standardised state after this frame (N,2), from its state ``z`` at the dot's last frame
        (NaN for a dot not seen before) ``moved_px`` pixels ago, and four standard normal draws a dot
        ``draws`` (N,4): AR(1) along the path, z' = ρ z + √(1 − ρ²) ε with ρ = exp(−d / length_px)."""
        seen_before = np.isfinite(z[:, 0]) & np.isfinite(moved_px)
        rho = np.where(seen_before, np.exp(-np.where(seen_before, moved_px, 0.0) / self.length_px), 0.0)
        z = rho[:, None] * np.where(seen_before[:, None], z, 0.0) + np.sqrt(1.0 - rho**2)[:, None] * draws[:, :2]
        r, c = np.clip(shape.radius_px, *self.radius_px), np.clip(shape.cos, *self.cos)
        render = _along_axes(shape.minor, self.minor_render(r, c), self.major_render(r, c), z)
        scale = level_px / self.level_px
        noise = _along_axes(shape.minor, scale * self.minor_noise(r, c), scale * self.major_noise(r, c), draws[:, 2:])
        return np.asarray(self.offset_px) + render + noise, z


def _along_axes(minor: np.ndarray, s_minor: np.ndarray, s_major: np.ndarray, z: np.ndarray) -> np.ndarray:
    """L z with L = s_minor m mᵀ + s_major M Mᵀ (m the minor axis, M ⊥ m): the symmetric square root
    of the error's covariance, continuous as a dot turns face-on and its axes lose their meaning."""
    major = np.c_[-minor[:, 1], minor[:, 0]]
    zm, zM = np.einsum("ij,ij->i", minor, z), np.einsum("ij,ij->i", major, z)
    return (s_minor * zm)[:, None] * minor + (s_major * zM)[:, None] * major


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
    through the camera's pinhole K, in closed form.

    A ray m = (x, y, 1) meets the disc's plane n·X = n·C = d at X = d m / (n·m), on the circle when
    |d m − (n·m) C|² = R² (n·m)²: the cone mᵀ Q m = 0, Q = d² I − d (n Cᵀ + C nᵀ) + (|C|² − R²) n nᵀ
    (negative inside), in pixels K⁻ᵀ Q K⁻¹ = [[A, b], [bᵀ, c]]; its centre is −A⁻¹ b. Distortion and a
    housing bend the ellipse by their local scale, which these sub-pixel shifts ignore.
    """
    C, n, R = np.asarray(c_P, float), np.asarray(c_n, float), np.asarray(radius, float)
    d = np.einsum("ij,ij->i", n, C)
    Q = (d**2)[:, None, None] * np.eye(3) - d[:, None, None] * (n[:, :, None] * C[:, None, :] + C[:, :, None] * n[:, None, :])
    Q += (np.einsum("ij,ij->i", C, C) - R**2)[:, None, None] * (n[:, :, None] * n[:, None, :])
    K_inv = np.array([[1 / cam.px, 0.0, -cam.u0 / cam.px], [0.0, 1 / cam.py, -cam.v0 / cam.py], [0.0, 0.0, 1.0]])
    Q = K_inv.T @ Q @ K_inv
    a, b, c = Q[:, 0, 0], Q[:, 0, 1], Q[:, 1, 1]
    det = a * c - b**2
    centre = np.c_[(-c * Q[:, 0, 2] + b * Q[:, 1, 2]) / det, (b * Q[:, 0, 2] - a * Q[:, 1, 2]) / det]
    at_centre = Q[:, 2, 2] + np.einsum("ij,ij->i", Q[:, :2, 2], centre)  # the form's value there (< 0)
    half_gap = np.hypot((a - c) / 2, b)
    smallest = (a + c) / 2 - half_gap  # A's eigenvalues are −at_centre / semi-axis²
    angle = 0.5 * np.arctan2(2 * b, a - c)  # the largest eigenvalue's eigenvector: the minor axis
    projected = np.c_[cam.px * C[:, 0] / C[:, 2] + cam.u0, cam.py * C[:, 1] / C[:, 2] + cam.v0]
    return Ellipses(
        centre - projected,
        np.c_[np.cos(angle), np.sin(angle)],
        np.sqrt(-at_centre / smallest),
        np.einsum("ij,ij->i", n, -C) / np.linalg.norm(C, axis=1),
    )


@functools.cache
def load() -> CentroidNoise:
    """The model as fitted (datasets/noise/centroid.yaml)."""
    data = yaml.safe_load((builtin_dir("noise") / "centroid.yaml").read_text(encoding="utf-8"))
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
