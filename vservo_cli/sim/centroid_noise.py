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
error (`CentroidNoise.mixing`) when the dot's image has changed, and draws each frame's error from
them (`CentroidNoise.step`).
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

    def mixing(
        self, cam: Camera, c_P: np.ndarray, c_n: np.ndarray, radius: np.ndarray, level_px: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """What the tracker makes of discs (centres c_P and normals c_n, rows (3, N), in the camera
        frame; radii (N)) at image noise ``level_px``, but for the draws: each ellipse's centroid
        shift (2, N) and the matrix L (2, 4, N) that makes the error about it from the rendering
        part's state and the image noise's draws (`step`)."""
        shift, minor, radius_px, cos = _ellipses(cam, c_P, c_n, radius)
        return shift, self._mixing(minor, radius_px, cos, level_px)

    def step(self, L: np.ndarray, moved_px: np.ndarray, z: np.ndarray, draws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One frame of `errors` on rows, for an observer's every frame: the error (2, N) from L (2, 4, N)
        of `mixing`, the rendering part's state z (2, N; 0 with moved_px NaN for a dot not seen before)
        and four standard normal draws a dot (4, N); and the state after it."""
        rho = np.exp(np.fmin(moved_px, 1e9) / -self.length_px)  # NaN, never seen: 0
        zw = np.concatenate([rho * z + np.sqrt(1.0 - rho * rho) * draws[:2], draws[2:]])
        return (L * zw).sum(1) + self._offset, zw[:2]

    def errors(
        self, shape: "Ellipses", moved_px: np.ndarray, z: np.ndarray, draws: np.ndarray, level_px: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each dot's error about its centroid (N,2) at image noise ``level_px`` and the rendering
        part's standardised state after this frame (N,2), from its state ``z`` at the dot's last frame
        (NaN for a dot not seen before) ``moved_px`` pixels ago, and four standard normal draws a dot
        ``draws`` (N,4): AR(1) along the path, z' = ρ z + √(1 − ρ²) ε with ρ = exp(−d / length_px)."""
        L = self._mixing(np.ascontiguousarray(shape.minor.T), shape.radius_px, shape.cos, level_px)
        moved = np.where(np.isnan(z[:, 0]), np.nan, moved_px)
        error, z = self.step(L, moved, np.nan_to_num(z).T, np.ascontiguousarray(draws.T))
        return error.T, z.T

    def _mixing(self, minor, radius_px, cos, level_px) -> np.ndarray:
        """L (2, 4, N): each part's L = σ_minor m mᵀ + σ_major M Mᵀ (m the minor axis, M ⊥ m), the
        symmetric square root of its covariance (continuous as a dot turns face-on and its axes lose
        their meaning), side by side: the error is L (z_u, z_v, w_u, w_v)."""
        lo, hi = self.radius_px
        log_r = np.log(np.minimum(np.maximum(radius_px, lo), hi) / R0_PX)
        lo, hi = self.cos
        log_c = np.log(np.minimum(np.maximum(cos, lo), hi))
        log_s, q, p = self._laws
        s_minor, s_major = np.exp(log_s + q * log_r - p * log_c)  # axis; part (render, noise); dot
        scale = np.array([[1.0], [level_px / self.level_px]])
        s_minor, s_major = s_minor * scale, s_major * scale
        cc, ss, cs = minor[0] * minor[0], minor[1] * minor[1], minor[0] * minor[1]
        uu, uv, vv = s_minor * cc + s_major * ss, (s_minor - s_major) * cs, s_minor * ss + s_major * cc
        return np.array([[uu[0], uv[0], uu[1], uv[1]], [uv[0], vv[0], uv[1], vv[1]]])

    @functools.cached_property
    def _laws(self) -> np.ndarray:
        """(3, 2, 2, 1): log s, q and p of each spread, by axis (minor, major) and part (render, noise)."""
        spreads = ((self.minor_render, self.minor_noise), (self.major_render, self.major_noise))
        return np.array([[[[np.log(x.s), x.q, x.p]] for x in axis] for axis in spreads]).transpose(3, 0, 1, 2)

    @functools.cached_property
    def _offset(self) -> np.ndarray:
        return np.array(self.offset_px)[:, None]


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
    shift, minor, radius_px, cos = _ellipses(cam, *rows, np.asarray(radius, float))
    return Ellipses(shift.T, minor.T, radius_px, cos)


def _ellipses(cam: Camera, P: np.ndarray, n: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, ...]:
    """`ellipses` on rows (NumPy is slow on a small array's strided columns): P, n (3, N) → shift,
    minor (2, N), semi-major axis, cos (N)."""
    d, PP = (n * P).sum(0), (P * P).sum(0)
    nI, nJ = n[_I], n[_J]  # Q's six distinct elements at once: a, b, c (of A), b1, b2 (of b), f
    a, b, c, b1, b2, f = (d * d) * _DIAGONAL - d * (nI * P[_J] + P[_I] * nJ) + (PP - radius**2) * (nI * nJ)
    det = a * c - b * b
    x0, y0 = (b * b2 - c * b1) / det, (b * b1 - a * b2) / det
    at_centre = f + b1 * x0 + b2 * y0  # the form's value there (< 0), in any coordinates
    a, b, c = a / cam.px**2, b / (cam.px * cam.py), c / cam.py**2  # A in pixels
    smallest = (a + c) / 2 - np.hypot((a - c) / 2, b)  # A's eigenvalues are −at_centre / semi-axis²
    angle = 0.5 * np.arctan2(2 * b, a - c)  # the largest eigenvalue's eigenvector: the minor axis
    shift = np.array([x0, y0]) - P[:2] / P[2]
    shift[0] *= cam.px
    shift[1] *= cam.py
    return shift, np.array([np.cos(angle), np.sin(angle)]), np.sqrt(-at_centre / smallest), -d / np.sqrt(PP)


_I, _J = np.array([0, 0, 1, 0, 1, 2]), np.array([0, 1, 1, 2, 2, 2])  # Q's upper triangle, row by row
_DIAGONAL = np.array([[1.0], [0.0], [1.0], [0.0], [0.0], [1.0]])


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
