"""The reference kernels in NumPy: every routine of the compiled extension (`native/*.c`, built as
`_native`) with the same name and signature, and the small algebra they share with it.

These are the definitions the compiled twins are tested against, and what runs on a machine without
a C compiler. They take arrays, scalars and a camera (anything with px, py, u0, v0, dist, kud, kdu,
width, height and model, as `vservo_cli.core.camera.Camera` has); they import nothing of vservo.
"""

import math
from typing import NamedTuple

import numpy as np

RANK_TOL = 1e-6  # relative singular value below which point sets count as flat or collinear
SINGULAR_SIN = 1e-3  # |sin| of a wrist or elbow angle under which a closed form is called singular

# Below this angle the closed forms lose digits and their Taylor series take over.
_SMALL = 1e-4
_IDENTITY4 = np.eye(4)


# ---------------------------------------------------------------------------------------------
# SE(3) and θu


def sinc(x: float) -> float:
    """sin(x) / x, exact at 0 (NumPy's sinc is sin(πx) / (πx))."""
    return math.sin(x) / x if abs(x) > 1e-8 else 1.0 - x * x / 6.0


def skew(v: np.ndarray) -> np.ndarray:
    """The matrix [v]× with [v]× w = v × w."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors (np.cross costs ten times more on vectors this small)."""
    (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def homogeneous(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The 4x4 matrix [[R, t], [0, 1]]."""
    M = _IDENTITY4.copy()  # half the cost of np.eye(4), called several times an iteration
    M[:3, :3] = R
    M[:3, 3] = t
    return M


def L_omega(thetau_: np.ndarray) -> np.ndarray:
    """The L_ω of eq. (4) (Malis 99): d(θu)/dt = L_ω ω, with L_ω θu = θu.

    L_ω = I − θ/2 [u]× + (1 − sinc θ / sinc²(θ/2)) [u]×², for R(t) moving as dR/dt = [ω]× R.
    """
    w = np.asarray(thetau_, dtype=float)
    theta = float(np.linalg.norm(w))
    W = skew(w)
    if theta < _SMALL:
        k = 1.0 / 12.0 + theta**2 / 720.0  # series of (1 − sinc θ / sinc²(θ/2)) / θ²
    else:
        k = (1.0 - sinc(theta) / sinc(theta / 2) ** 2) / theta**2
    return np.eye(3) - 0.5 * W + k * (W @ W)


def rotation(thetau: np.ndarray) -> np.ndarray:
    """Rotation matrix of the vector θu (Rodrigues), exact for every angle including 0."""
    x, y, z = (float(c) for c in thetau)
    theta = math.sqrt(x * x + y * y + z * z)
    a = sinc(theta)
    h = sinc(theta / 2)
    b = 0.5 * (h * h)  # (1 − cos θ) / θ², keeping its digits as θ → 0 (h * h: rounded once, as in C)
    return np.array(
        [
            [1 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
            [b * x * y + a * z, 1 - b * (x * x + z * z), b * y * z - a * x],
            [b * x * z - a * y, b * y * z + a * x, 1 - b * (x * x + y * y)],
        ]
    )


def thetau(R: np.ndarray) -> np.ndarray:
    """The θu vector of a rotation matrix, θ in [0, π], exact near 0 and near π; of each of a stack
    of them (k,3,3) → (k,3).

    sin θ·u comes from the skew part of R and cos θ from its trace; near π, where sin θ vanishes,
    the axis comes from the symmetric part (1 − cos θ) u uᵀ instead.
    """
    if R.ndim == 3:
        return np.array([thetau(r) for r in R]).reshape(-1, 3)
    s = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    sin_theta = math.sqrt(s @ s)
    theta = math.atan2(sin_theta, c)
    if c > 0.0:  # θ < π/2: the skew part is well conditioned
        return s / sinc(theta)
    B = 0.5 * (R + R.T) - c * np.eye(3)  # (1 − cos θ) u uᵀ
    j = int(np.argmax(np.diag(B)))
    u = B[:, j] / np.sqrt(B[j, j] * (1.0 - c))
    if u @ s < 0.0:
        u = -u
    return theta * u


def inverse(a_M_b: np.ndarray) -> np.ndarray:
    """b_M_a, using Rᵀ rather than a general inverse."""
    R, t = a_M_b[:3, :3], a_M_b[:3, 3]
    return homogeneous(R.T, -R.T @ t)


def damped_least_squares(J: np.ndarray, v: np.ndarray, damping: float, relative: bool = False) -> np.ndarray:
    """Jᵀ (J Jᵀ + λ I)⁻¹ v with λ = ``damping``, or damping · tr(J Jᵀ)/rows when ``relative``
    (LinAlgError when J Jᵀ + λ I is singular all the same)."""
    JJt = J @ J.T
    lam = damping * np.trace(JJt) / len(JJt) if relative else damping
    return J.T @ np.linalg.solve(JJt + lam * np.eye(len(JJt)), v)


# ---------------------------------------------------------------------------------------------
# The camera: u = u0 + px·x_d, v = v0 + py·y_d, (x_d, y_d) the distorted normalised point


def _opencv_terms(cam, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray | float]:
    """OpenCV's model split as x_d = radial(x)·x + Δ(x): the (N,1) radial factor and the (N,2)
    tangential and thin-prism terms Δ (0 when the model has none: the terms that are zero are not
    computed, a loop's small arrays pay for every numpy call)."""
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = (*cam.dist, *(0.0,) * (12 - len(cam.dist)))
    x, y = xy[:, :1], xy[:, 1:]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    if k4 or k5 or k6:
        radial = radial / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    if not (p1 or p2 or s1 or s2 or s3 or s4):
        return radial, 0.0
    r4 = r2 * r2
    dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r4
    dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r4
    return radial, np.concatenate([dx, dy], axis=1)


def _theta_d(k: tuple[float, ...], theta: np.ndarray) -> np.ndarray:
    """The fisheye's distorted angle θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)."""
    t2 = theta * theta
    return theta * (1 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))


FISHEYE_SMALL = 1e-8  # a radius (or θ_d) below which the fisheye's scale is 1, as cv2.fisheye takes it


def _fisheye(cam, xy: np.ndarray) -> np.ndarray:
    """The equidistant model: x_d = x θ_d / r with θ = atan r."""
    r = np.sqrt(xy[:, :1] * xy[:, :1] + xy[:, 1:] * xy[:, 1:])
    small = r <= FISHEYE_SMALL
    scale = np.where(small, 1.0, _theta_d(cam.dist, np.arctan(r)) / np.where(small, 1.0, r))
    return xy * scale


def _fisheye_inverse(cam, xd: np.ndarray, iterations: int) -> np.ndarray:
    """The equidistant model inverted: θ from θ_d = |x_d| by Newton's method (every point together,
    until no step exceeds 1e-14 rad), then x = x_d tan θ / θ_d; NaN where no θ in [0, π/2) gives θ_d."""
    k1, k2, k3, k4 = cam.dist
    theta_d = np.sqrt(xd[:, :1] * xd[:, :1] + xd[:, 1:] * xd[:, 1:])
    theta = theta_d.copy()
    for _ in range(iterations):
        t2 = theta * theta
        slope = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
        step = (_theta_d(cam.dist, theta) - theta_d) / slope
        theta = theta - step
        if not np.max(np.abs(step), initial=0.0) >= 1e-14:  # converged (a NaN stops it too)
            break
    small = theta_d <= FISHEYE_SMALL
    scale = np.where(small, 1.0, np.tan(theta) / np.where(small, 1.0, theta_d))
    scale[~small & ~((theta >= 0) & (theta < np.pi / 2))] = np.nan
    return xd * scale


def distort(cam, xy: np.ndarray) -> np.ndarray:
    """Normalised undistorted (N,2) → normalised distorted (N,2)."""
    if cam.model == "pinhole":
        return xy
    if cam.model == "visp":
        return xy * (1.0 + cam.kud * np.sum(xy**2, axis=1, keepdims=True))
    if cam.model == "fisheye":
        return _fisheye(cam, xy)
    radial, delta = _opencv_terms(cam, xy)
    return radial * xy + delta


def undistort(cam, xd: np.ndarray, iterations: int) -> np.ndarray:
    """OpenCV's model inverted by the fixed-point iteration x ← (x_d − Δ(x)) / radial(x), as
    ``cv2.undistortPoints`` does."""
    x = xd
    for _ in range(iterations):
        radial, delta = _opencv_terms(cam, x)
        x, previous = (xd - delta) / radial, x
        if np.max(np.abs(x - previous)) < 1e-14:  # converged to rounding: more turns change nothing
            break
    return x


def normalize(cam, uv: np.ndarray, iterations: int) -> np.ndarray:
    """(N,2) pixels → (N,2) normalised coordinates, distortion removed (ViSP's model by its own
    inverse term: x = x_d (1 + kdu r_d²); a fisheye's by `_fisheye_inverse`)."""
    xd = (uv - (cam.u0, cam.v0)) / (cam.px, cam.py)
    if cam.model == "pinhole":
        return xd
    if cam.model == "visp":
        return xd * (1.0 + cam.kdu * np.sum(xd**2, axis=1, keepdims=True))
    if cam.model == "fisheye":
        return _fisheye_inverse(cam, xd, iterations)
    return undistort(cam, xd, iterations)


def project(cam, c_P: np.ndarray) -> np.ndarray:
    """Pixels (N,2) of points (N,3) given in the camera frame."""
    xd = distort(cam, c_P[:, :2] / c_P[:, 2:3])
    return np.stack([cam.u0 + cam.px * xd[:, 0], cam.v0 + cam.py * xd[:, 1]], axis=1)


class Seen(NamedTuple):
    """The rows of the dots the camera sees and their pixels."""

    rows: np.ndarray
    uv: np.ndarray


def seen(cam, xyz: np.ndarray, normal: np.ndarray, c_M_o: np.ndarray, margin: float, min_cos: float) -> Seen:
    """The dots (centres ``xyz``, normals ``normal`` in the target frame) that face the camera by more
    than ``min_cos``, lie in front of it and project at least ``margin`` pixels inside the image."""
    c_P = xyz @ c_M_o[:3, :3].T + c_M_o[:3, 3]
    return seen_of(cam, c_P, normal @ c_M_o[:3, :3].T, project(cam, c_P), margin, min_cos)


def seen_of(cam, c_P: np.ndarray, c_normal: np.ndarray, uv: np.ndarray, margin: float, min_cos: float) -> Seen:
    """`seen`'s rule on points already in the camera frame and their pixels, however projected (a
    housing's refraction): facing the camera by more than ``min_cos``, in front of it, ``margin``
    pixels inside the image (a NaN pixel, which no ray reaches, is not)."""
    cos = np.einsum("ij,ij->i", c_normal, -c_P) / np.linalg.norm(c_P, axis=1)
    inside = (uv >= margin) & (uv <= [cam.width - 1 - margin, cam.height - 1 - margin])
    rows = np.flatnonzero((cos > min_cos) & (c_P[:, 2] > 0) & np.all(inside, axis=1))
    return Seen(rows, uv[rows])


# ---------------------------------------------------------------------------------------------
# What the dot tracker adds to a projected dot (sim.centroid_noise, the feature-level observer)
#
# The model's numbers packed (CentroidNoise.kernel_parameters, NOISE_SIZE): log s, q and p of the
# four spreads (minor render, minor noise, major render, major noise), the radii and cosines measured
# over, the correlation length, the mean (u, v) error, the level fitted at, and R0_PX.
# An observer's state, a row per target row (STATE_COLUMNS): where the dot was last seen (NaN:
# never), its rendering error's state, where it was when its ellipse was computed, the ellipse's
# centroid shift and its L (2x4, row by row), and whether it was among the rows computed then;
# beside it the shapes' header: computed (1) or not, and c_R_o then.

NOISE_SIZE, STATE_COLUMNS, SHAPE_SIZE = 21, 17, 10


def disc_ellipses(px: float, py: float, P: np.ndarray, n: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, ...]:
    """`sim.centroid_noise.ellipses` on rows (NumPy is slow on a small array's strided columns): P, n
    (3, N) → shift, minor (2, N), semi-major axis, cos (N)."""
    d, PP = (n * P).sum(0), (P * P).sum(0)
    nI, nJ = n[_I], n[_J]  # Q's six distinct elements at once: a, b, c (of A), b1, b2 (of b), f
    a, b, c, b1, b2, f = (d * d) * _DIAGONAL - d * (nI * P[_J] + P[_I] * nJ) + (PP - radius**2) * (nI * nJ)
    det = a * c - b * b
    x0, y0 = (b * b2 - c * b1) / det, (b * b1 - a * b2) / det
    at_centre = f + b1 * x0 + b2 * y0  # the form's value there (< 0), in any coordinates
    a, b, c = a / px**2, b / (px * py), c / py**2  # A in pixels
    smallest = (a + c) / 2 - np.hypot((a - c) / 2, b)  # A's eigenvalues are −at_centre / semi-axis²
    angle = 0.5 * np.arctan2(2 * b, a - c)  # the largest eigenvalue's eigenvector: the minor axis
    shift = np.array([x0, y0]) - P[:2] / P[2]
    shift[0] *= px
    shift[1] *= py
    return shift, np.array([np.cos(angle), np.sin(angle)]), np.sqrt(-at_centre / smallest), -d / np.sqrt(PP)


_I, _J = np.array([0, 0, 1, 0, 1, 2]), np.array([0, 1, 1, 2, 2, 2])  # Q's upper triangle, row by row
_DIAGONAL = np.array([[1.0], [0.0], [1.0], [0.0], [0.0], [1.0]])


def centroid_mixing(
    noise: np.ndarray, minor: np.ndarray, radius_px: np.ndarray, cos: np.ndarray, level_px: float
) -> np.ndarray:
    """L (2, 4, N) of ellipses (minor axes (2, N), semi-major axes, cosines) at image noise
    ``level_px``: each part's L = σ_minor m mᵀ + σ_major M Mᵀ (m the minor axis, M ⊥ m), the
    symmetric square root of its covariance (continuous as a dot turns face-on and its axes lose
    their meaning), side by side: the error is L (z_u, z_v, w_u, w_v)."""
    log_r = np.log(np.minimum(np.maximum(radius_px, noise[12]), noise[13]) / noise[20])
    log_c = np.log(np.minimum(np.maximum(cos, noise[14]), noise[15]))
    log_s, q, p = noise[0:4, None], noise[4:8, None], noise[8:12, None]  # minor (render, noise), major (…)
    sigma = np.exp(log_s + q * log_r - p * log_c) * np.array([[1.0], [level_px / noise[19]]] * 2)
    s_minor, s_major = sigma[:2], sigma[2:]  # part (render, noise); dot
    cc, ss, cs = minor[0] * minor[0], minor[1] * minor[1], minor[0] * minor[1]
    uu, uv, vv = s_minor * cc + s_major * ss, (s_minor - s_major) * cs, s_minor * ss + s_major * cc
    return np.array([[uu[0], uv[0], uu[1], uv[1]], [uv[0], vv[0], uv[1], vv[1]]])


def centroid_step(
    noise: np.ndarray, L: np.ndarray, moved_px: np.ndarray, z: np.ndarray, draws: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One frame's error (2, N) about the ellipses' centroids from L (2, 4, N), the rendering part's
    state z (2, N) at the dot's last frame ``moved_px`` pixels ago (NaN: never seen, state 0) and four
    standard normal draws a dot (4, N): z' = ρ z + √(1 − ρ²) ε with ρ = exp(−d / length_px); and z'."""
    rho = np.exp(np.fmin(moved_px, 1e9) / -noise[16])  # NaN, never seen: 0
    zw = np.concatenate([rho * z + np.sqrt(1.0 - rho * rho) * draws[:2], draws[2:]])
    return (L * zw).sum(1) + noise[17:19, None], zw[:2]


def dot_noise(
    noise: np.ndarray, px: float, py: float, level_px: float, discs: np.ndarray, c_M_o: np.ndarray, rows: np.ndarray,
    uv: np.ndarray, draws: np.ndarray, state: np.ndarray, shape: np.ndarray, shape_px: float, shape_rad: float,
) -> np.ndarray:  # fmt: skip
    """What the tracker adds (k, 2) to the projections ``uv`` (k, 2) of the target's dot ``rows`` (k,
    as floats) at c_M_o, at image noise ``level_px``, from four standard normal draws a dot (4, k);
    ``discs`` (N, 7) each dot's centre, normal and radius in the target frame. The ellipses (their
    shifts and L) are computed again unless the rows are those of the last time, none has moved
    ``shape_px`` since and no element of c_R_o ``shape_rad``; ``state`` (N, STATE_COLUMNS) and
    ``shape`` (SHAPE_SIZE) are updated in place."""
    d, R = rows.astype(np.intp), c_M_o[:3, :3]
    held = (
        shape[0] == 1.0
        and int(state[:, 16].sum()) == len(d)
        and bool(state[d, 16].all())
        and np.max(np.abs(uv - state[d, 4:6])) <= shape_px
        and np.max(np.abs(R.ravel() - shape[1:])) <= shape_rad
    )
    if not held:
        P, n = R @ discs[d, :3].T + c_M_o[:3, 3:], R @ discs[d, 3:6].T
        shift, minor, radius_px, cos = disc_ellipses(px, py, P, n, discs[d, 6])
        state[:, 16] = 0.0
        state[d, 16] = 1.0
        state[d, 4:6], state[d, 6:8] = uv, shift.T
        state[d, 8:16] = centroid_mixing(noise, minor, radius_px, cos, level_px).transpose(2, 0, 1).reshape(-1, 8)
        shape[0], shape[1:] = 1.0, R.ravel()
    moved = np.hypot(*(uv - state[d, 0:2]).T)
    L = state[d, 8:16].reshape(-1, 2, 4).transpose(1, 2, 0)
    error, z = centroid_step(noise, L, moved, state[d, 2:4].T, draws)
    state[d, 2:4], state[d, 0:2] = z.T, uv
    return state[d, 6:8] + error.T


# ---------------------------------------------------------------------------------------------
# The dot measure (section 3.1)

_KERNEL3 = np.ones((3, 3), np.uint8)
_KERNEL7 = np.ones((7, 7), np.uint8)


class Blob(NamedTuple):
    """A dot measured in its window: centroid (pixels), area, grey levels inside and around, fill."""

    uv: np.ndarray
    area: float
    fg: float
    bg: float
    fill: float


def measure(
    win: np.ndarray, x0: int, y0: int, centre: np.ndarray, fg: float, bg: float, area: float | None,
    area_ratio: float, min_fill: float, at_border: bool,
) -> Blob | None:  # fmt: skip
    """The blob nearest ``centre`` in the window ``win`` (whose corner is (x0, y0)), or None.

    The threshold lies half-way between the dot's level ``fg`` and its surround's ``bg``; the
    centroid weighs each pixel of the region (grown by one pixel) by how far it rises above the
    surround, which keeps the anti-aliased rim in the measure.
    """
    import cv2

    level = 0.5 * (fg + bg)
    _, labels, stats, cents = cv2.connectedComponentsWithStats((win > level).astype(np.uint8), connectivity=8)
    x, y, w, h, a = stats[1:].T  # every region but the background, at once
    ok = a >= 3
    if area is not None:
        ok &= (a >= area / area_ratio) & (a <= area * area_ratio)
    window_cut = (x == 0) | (y == 0) | (x + w == win.shape[1]) | (y + h == win.shape[0])
    if not at_border:
        ok &= ~window_cut  # cut by the window, not by the image: not the whole dot
    fills = np.full(len(ok), np.nan)
    for k in np.flatnonzero(ok):  # the shape test last, on the few regions left
        fills[k] = _ellipse_fill(labels == k + 1)
    ok &= fills >= min_fill
    if not ok.any():
        return None
    d = np.hypot(cents[1:, 0] + x0 - centre[0], cents[1:, 1] + y0 - centre[1])
    best = 1 + int(np.argmin(np.where(ok, d, np.inf)))
    region = (labels == best).astype(np.uint8)
    grown = cv2.dilate(region, _KERNEL3)
    ring = cv2.dilate(region, _KERNEL7) - grown
    new_fg = float(cv2.mean(win, mask=region)[0])
    new_bg = float(np.median(win[ring > 0])) if ring.any() else bg
    if new_fg - new_bg < 10:
        return None
    weights = np.maximum(win.astype(np.float32) - np.float32(new_bg), 0) * grown
    mo = cv2.moments(weights)
    if not mo["m00"] > 0:
        return None
    uv = np.array([x0 + mo["m10"] / mo["m00"], y0 + mo["m01"] / mo["m00"]])
    return Blob(uv, float(a[best - 1]), new_fg, new_bg, float(fills[best - 1]))


def _ellipse_fill(region: np.ndarray) -> float:
    """A region's area over that of the ellipse of its second moments (4π √det Σ): 1 for a filled
    ellipse at any orientation, less for a region that is not one (a ring, two blobs, an L); a
    region of no spread (a row of pixels) counts as filled. Its mask's moments by OpenCV (integer
    sums, exact in double under 2⁵³)."""
    import cv2

    m = cv2.moments(region.astype(np.uint8), binaryImage=True)
    a, mx, my = m["m00"], m["m10"] / m["m00"], m["m01"] / m["m00"]
    cxy = m["m11"] / a - mx * my
    det = (m["m20"] / a - mx * mx) * (m["m02"] / a - my * my) - cxy * cxy
    return a / (4 * math.pi * math.sqrt(det)) if det > 0 else math.inf


# ---------------------------------------------------------------------------------------------
# The pose (section 3.1): DeMenthon's POSIT, Lowe's refinement, its σ


def scaled_error(o_P: np.ndarray, xy: np.ndarray, R: np.ndarray, t: np.ndarray, s: np.ndarray):
    """Points in the camera frame (N,3), their normalised projections (N,2) and the scaled errors (N,2)."""
    c_P = o_P @ R.T + t
    p = c_P[:, :2] / c_P[:, 2:]
    return c_P, p, (p - xy) * s


def _sum_of_squares(c_P: np.ndarray, e: np.ndarray) -> float:
    """The cost of scaled errors e; infinite when a point is not in front of the camera."""
    return float(np.vdot(e, e)) if c_P[:, 2].min() > 0 else math.inf


def reprojection_cost(o_P: np.ndarray, xy: np.ndarray, c_M_o: np.ndarray, px: float, py: float) -> float:
    """Sum of squared scaled reprojection errors of a pose (infinite when a point is behind the camera)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        c_P, _, e = scaled_error(o_P, xy, c_M_o[:3, :3], c_M_o[:3, 3], np.array([px, py]))
    return _sum_of_squares(c_P, e)


def pose_jacobian(c_P: np.ndarray, p: np.ndarray, s: np.ndarray) -> np.ndarray:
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


def posit(
    o_P: np.ndarray, xy: np.ndarray, A: np.ndarray, B: np.ndarray, normal: np.ndarray, rank: int, iterations: int
) -> list[np.ndarray]:
    """DeMenthon's POSIT iterations with B, the pseudo-inverse of A = o_P[1:] − o_P[0] of the given
    rank (3: general; 2: coplanar, where I and J are free along the plane's ``normal`` and both
    branches are followed): for each start, the scaled orthographic pose and POSIT's best iterate."""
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
        best, best_cost = M, reprojection_cost(o_P, xy, M, 1.0, 1.0)
        eps = np.zeros(len(A))
        for _ in range(iterations):
            k, Z0 = M[2, :3], M[2, 3] + M[2, :3] @ o_P[0]  # the optical axis in o, the depth of point 0
            if not Z0 > 0:
                break
            new_eps = A @ k / Z0
            scored = [(reprojection_cost(o_P, xy, C, 1.0, 1.0), i, C) for i, C in enumerate(poses(new_eps))]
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


class Refined(NamedTuple):
    """A pose after refinement, with what its covariance needs."""

    c_M_o: np.ndarray
    cost: float
    iterations: int
    JtJ: np.ndarray
    converged: bool


def refine_lm(
    o_P: np.ndarray, xy: np.ndarray, c_M_o: np.ndarray, px: float, py: float, max_iterations: int, gain_tol: float
) -> Refined:
    """Lowe's non-linear refinement by Levenberg-Marquardt on the reprojection error (section 3.1).

    Analytic Jacobian; the pose is updated on SE(3) from the left, R ← exp([δω]×) R and
    t ← exp([δω]×) t + δv. Stops when the cost stops decreasing (a relative gain under ``gain_tol``),
    reaches the rounding floor, or the step vanishes.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # a point at z = 0 costs inf
        return _lm_iterations(o_P, xy, c_M_o, px, py, max_iterations, gain_tol)


def _lm_iterations(o_P, xy, c_M_o, px, py, max_iterations, gain_tol) -> Refined:
    s = np.array([px, py])

    def residual(R, t):
        c_P, p, e = scaled_error(o_P, xy, R, t, s)
        return _sum_of_squares(c_P, e), e.T.ravel(), (c_P, p)

    return lm_on_pose(residual, lambda R, t, e, at: pose_jacobian(*at, s), c_M_o, len(o_P), max_iterations, gain_tol)


def lm_on_pose(residual, jacobian, c_M_o: np.ndarray, n: int, max_iterations: int, gain_tol: float) -> Refined:
    """Levenberg-Marquardt on a pose, updated on SE(3) from the left (R ← exp([δω]×) R,
    t ← exp([δω]×) t + δv): ``residual(R, t)`` gives (the cost, the errors, what the Jacobian needs of
    that pose) and ``jacobian(R, t, errors, that)`` their derivatives by (δv, δω) (2n x 6). Stops when
    the cost stops decreasing (a relative gain under ``gain_tol``), reaches the rounding floor, or the
    step vanishes."""
    R, t = c_M_o[:3, :3], c_M_o[:3, 3]
    cost, e, at = residual(R, t)
    J = jacobian(R, t, e, at)
    mu = 1e-9  # Gauss-Newton unless a step fails: damping only slows this well-modelled problem
    converged = False
    it = 0
    while it < max_iterations and math.isfinite(cost):
        it += 1
        JtJ = J.T @ J
        g = J.T @ e
        new_cost = math.inf
        while mu <= 1e12:
            try:
                step = np.linalg.solve(JtJ + mu * np.diag(np.diag(JtJ) + 1e-12), -g)
            except np.linalg.LinAlgError:
                mu *= 10.0
                continue
            dR = rotation(step[3:])
            R_new, t_new = dR @ R, dR @ t + step[:3]
            new_cost, e_new, at_new = residual(R_new, t_new)
            if new_cost <= cost:
                break
            mu *= 10.0
        if not new_cost <= cost:  # no step lowers the cost: at the minimum to working precision
            converged = True
            break
        done = (
            cost - new_cost <= gain_tol * cost
            or new_cost <= 1e-24 * n
            or step @ step <= 1e-30 * (1.0 + t @ t)
        )
        R, t, e, cost, at = R_new, t_new, e_new, new_cost, at_new
        J = jacobian(R, t, e, at)
        mu = max(mu / 10.0, 1e-12)
        if done:
            converged = True
            break
    return Refined(homogeneous(R, t), cost, it, J.T @ J, converged)


def pose_parameters_map(c_M_o: np.ndarray, rotation_as_thetau: bool = True) -> np.ndarray:
    """The linear map from (δv, δω) to (δt, δθu): δt = δv − [t]× δω and δθu = L_ω δω (eq. (4))."""
    G = np.eye(6)
    G[:3, 3:] = -skew(c_M_o[:3, 3])
    if rotation_as_thetau:
        G[3:, 3:] = L_omega(thetau(c_M_o[:3, :3]))
    return G


def pose_std(c_M_o: np.ndarray, JtJ: np.ndarray, cost: float, n: int) -> np.ndarray | None:
    """σ of (t, θu) from the Gauss-Newton normal matrix and the residual-estimated pixel noise."""
    dof = 2 * n - 6
    if dof <= 0:
        return None
    try:
        cov = (cost / dof) * np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:
        return None
    G = pose_parameters_map(c_M_o)
    return np.sqrt(np.clip(np.diag(G @ cov @ G.T), 0.0, None))


def degenerate(P: np.ndarray, tol: float = RANK_TOL) -> bool:
    """Whether points (N,2) or (N,3) fix no pose: a coordinate not finite, or all on a line (the
    second singular value of the centred set negligible, tested on the Gram matrix:
    e1·e2 + e1·e3 + e2·e3 ≈ e1·e2 against e1²)."""
    if not np.isfinite(P).all():
        return True
    C = P - P.mean(axis=0)
    G = C.T @ C
    tr = float(np.trace(G))
    minors = 0.5 * (tr * tr - float(np.vdot(G, G)))
    return not minors > tol**2 * tr * tr


class WarmPose(NamedTuple):
    """A warm-started pose: ``code`` 0 it holds (``std`` when asked), 1 too few points, 2 degenerate
    points, 3 it ended above the restart threshold (to be tried again from scratch, this one a
    candidate); ``xy`` the undistorted points (None after bad input)."""

    code: int
    refined: Refined | None
    std: np.ndarray | None
    xy: np.ndarray | None


def pose_warm(
    o_P: np.ndarray, uv: np.ndarray, cam, previous: np.ndarray, rank_tol: float, restart_rms: float, with_std: bool
) -> WarmPose:
    """A frame with a previous pose, in one call: the input checks, the pixels undistorted, Lowe's
    refinement from the previous pose and, when it ends under ``restart_rms`` pixels RMS, its σ."""
    n = len(o_P)
    if n < 4:
        return WarmPose(1, None, None, None)
    if degenerate(o_P, rank_tol) or degenerate(uv, rank_tol):
        return WarmPose(2, None, None, None)
    xy = normalize(cam, uv, 20)
    r = refine_lm(o_P, xy, previous, cam.px, cam.py, 100, 1e-6)
    if not (math.isfinite(r.cost) and math.sqrt(r.cost / n) <= restart_rms):
        return WarmPose(3, r, None, xy)
    return WarmPose(0, r, pose_std(r.c_M_o, r.JtJ, r.cost, n) if with_std else None, xy)


class WarmRun(NamedTuple):
    """`pose_warm` over consecutive frames: how many were ``done`` (a run stops before a frame whose
    warm start ends above the restart threshold) and, for each of them, its ``code`` (0, 1 or 2),
    pose (NaN without one), σ (NaN without one), cost and iterations."""

    done: int
    code: np.ndarray
    c_M_o: np.ndarray
    std: np.ndarray
    cost: np.ndarray
    iterations: np.ndarray


def warm_run(
    o_P: np.ndarray, uv: np.ndarray, ends: np.ndarray, cam, previous: np.ndarray, rank_tol: float,
    restart_rms: float, with_std: bool,
) -> WarmRun:  # fmt: skip
    """`pose_warm` on frame after frame (frame k's points are rows ``ends[k-1]:ends[k]``), each from
    the last pose that held, until a frame's warm start ends above ``restart_rms``."""
    frames = len(ends)
    code, iterations = np.zeros(frames, dtype=int), np.zeros(frames, dtype=int)
    c_M_o, std, cost = np.full((frames, 4, 4), np.nan), np.full((frames, 6), np.nan), np.full(frames, np.inf)
    start = 0
    for k, end in enumerate(ends):
        w = pose_warm(o_P[start:end], uv[start:end], cam, previous, rank_tol, restart_rms, with_std)
        if w.code == 3:
            return WarmRun(k, code[:k], c_M_o[:k], std[:k], cost[:k], iterations[:k])
        start, code[k] = end, w.code
        if w.code == 0:
            c_M_o[k], cost[k], iterations[k] = w.refined.c_M_o, w.refined.cost, w.refined.iterations
            std[k] = w.std if w.std is not None else np.nan
            previous = w.refined.c_M_o
    return WarmRun(frames, code, c_M_o, std, cost, iterations)


# ---------------------------------------------------------------------------------------------
# The head (section 2.6) and the arm's plant


def pantilt(
    pan_axis: np.ndarray, a: float, pan_M_tilt: np.ndarray, tilt_axis: np.ndarray, b: float, tilt_M_c: np.ndarray
) -> np.ndarray:
    """pt_M_c = R(pan_axis, a) · pan_M_tilt · R(tilt_axis, b) · tilt_M_c."""
    return (
        homogeneous(rotation(a * pan_axis), np.zeros(3))
        @ pan_M_tilt
        @ homogeneous(rotation(b * tilt_axis), np.zeros(3))
        @ tilt_M_c
    )


def head_rates(
    omega: np.ndarray, pt_M_cc: np.ndarray, a: float, pan_axis: np.ndarray, pan_M_tilt: np.ndarray,
    tilt_axis: np.ndarray, pan_scale: float, tilt_scale: float,
) -> np.ndarray:  # fmt: skip
    """The encoders' (pan, tilt) rates whose rotation of the camera (at pan angle ``a``, pt_M_cc) has
    the wanted (ω_x, ω_y), eqs. (32)-(34): the 2x2 system of the axes seen from the camera, by
    Cramer's rule, by least squares when the two axes are nearly parallel in the image."""
    c_R_pt = pt_M_cc[:3, :3].T
    c_R_tilt = c_R_pt @ rotation(a * pan_axis) @ pan_M_tilt[:3, :3]
    (p, r), (q, s) = (c_R_pt @ pan_axis)[:2].tolist(), (c_R_tilt @ tilt_axis)[:2].tolist()
    det = p * s - q * r
    if abs(det) > 1e-9 * (p * p + q * q + r * r + s * s):
        w0, w1 = omega[0], omega[1]
        rates = np.array([(s * w0 - q * w1) / det, (p * w1 - r * w0) / det])
    else:
        rates = np.linalg.lstsq(np.array([[p, q], [r, s]]), omega, rcond=None)[0]
    return rates / np.array([pan_scale, tilt_scale])


class ArmStep(NamedTuple):
    """The arm after one period: q, the velocity the actuators apply, and the joints at a stop."""

    q: np.ndarray
    applied: np.ndarray
    at_limit: np.ndarray


def arm_step(
    cmd: np.ndarray, gains: np.ndarray, dead_band: float, saturation: float, alpha: float,
    noise: np.ndarray | None, dt: float, q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    applied: np.ndarray,
) -> ArmStep:  # fmt: skip
    """A command through the actuators for one period: the dead band, the gains, the saturation, the
    first-order lag (``alpha`` = 1 − exp(−dt/lag), 0 for none), the noise, then q integrated within
    the limits (a joint that ran into its stop applies nothing more)."""
    if dead_band:
        cmd = np.where(np.abs(cmd) < dead_band, 0.0, cmd)
    cmd = cmd * gains
    if saturation < math.inf:  # np.clip's wrapper costs more than its two ufuncs here
        cmd = np.minimum(np.maximum(cmd, -saturation), saturation)
    applied = applied + alpha * (cmd - applied) if alpha > 0.0 else cmd
    velocity = applied + (0.0 if noise is None else noise)
    q = q + velocity * dt
    at_limit = (q < lower) | (q > upper)
    applied[at_limit] = 0.0
    return ArmStep(np.minimum(np.maximum(q, lower), upper), applied, at_limit)


# ---------------------------------------------------------------------------------------------
# The inverse geometric model in closed form for the built-in arms, eq. (30): every branch


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class Branches(NamedTuple):
    """Every solution of a closed form (rows), and whether the pose is near a singularity."""

    Q: np.ndarray
    singular: bool


def ik_gantry6(m_M_e: np.ndarray, q_near: np.ndarray | None = None) -> Branches:
    """Closed form for gantry6: R = Rz(q4) Rx(q5) Rz(q6) (Z-X-Z, two branches ±q5), then the prismatic
    joints from the flange position less the 7 cm wrist offset; singular when q5 ≈ 0 (q4 and q6
    turn about one axis: q4 kept at ``q_near``'s, or at 0)."""
    R, p = m_M_e[:3, :3], m_M_e[:3, 3]
    xyz = p + 0.07 * R[:, 2]  # the flange hangs 7 cm below the q5 axis, along the flange's z
    c5 = float(np.clip(R[2, 2], -1.0, 1.0))
    s5 = math.sqrt(max(0.0, 1.0 - c5 * c5))
    if s5 < 1e-9:  # only q4 + q6 is defined: keep q4 where it was (or at 0) and turn q6
        total = math.atan2(R[1, 0], R[0, 0])
        q4 = 0.0 if q_near is None else float(q_near[3])
        splits = [(q4, _wrap(total - q4)), (_wrap(total), 0.0), (0.0, _wrap(total))]
        return Branches(np.array([[*xyz, a, math.acos(c5), b] for a, b in splits]), True)
    out = []
    for s in (s5, -s5):
        q4 = math.atan2(R[0, 2] / s, -R[1, 2] / s)
        q6 = math.atan2(R[2, 0] / s, R[2, 1] / s)
        out.append([*xyz, q4, math.atan2(s, c5), q6])
    return Branches(np.array(out), s5 < SINGULAR_SIN)


def ik_rov_arm6(m_M_e: np.ndarray, q_near: np.ndarray | None = None) -> Branches:
    """Closed form for rov-arm6: the wrist centre fixes q1 (two shoulder branches) and q2, q3 (elbow up
    and down); the wrist's X-Y-X angles follow from R_03ᵀ R (two branches): eight solutions."""
    d1, a2, a3, d6 = 0.2, 0.5, 0.45, 0.1
    R = m_M_e[:3, :3].tolist()
    wx, wy, wz = (m_M_e[i, 3] - d6 * R[i][0] for i in range(3))  # the wrist centre
    out, singular = [], False
    rho = math.sqrt(wx * wx + wy * wy)  # not math.hypot: its own rounding, which C's libm does not share
    singular |= rho < 1e-4
    for shoulder in (1.0, -1.0):
        q1 = math.atan2(shoulder * wy, shoulder * wx) if rho > 1e-12 else 0.0
        X, Z = shoulder * rho, d1 - wz
        c3 = (X * X + Z * Z - a2 * a2 - a3 * a3) / (2 * a2 * a3)
        if abs(c3) > 1.0 + 1e-12:
            continue
        c3 = max(-1.0, min(1.0, c3))
        s3_abs = math.sqrt(max(0.0, 1 - c3 * c3))
        singular |= s3_abs < SINGULAR_SIN
        c1, s1 = math.cos(q1), math.sin(q1)
        for s3 in (s3_abs, -s3_abs) if s3_abs > 0 else (0.0,):
            q3 = math.atan2(s3, c3)
            q2 = math.atan2(Z, X) - math.atan2(a3 * s3, a2 + a3 * c3)
            ca, sa = math.cos(q2 + q3), math.sin(q2 + q3)
            # the rows of R_03ᵀ, R_03 = Rz(q1) Ry(q2 + q3), against the columns of R: M = R_03ᵀ R
            r0, r1, r2 = (c1 * ca, s1 * ca, -sa), (-s1, c1, 0.0), (c1 * sa, s1 * sa, ca)

            def m(row, j, R=R):
                return row[0] * R[0][j] + row[1] * R[1][j] + row[2] * R[2][j]

            c5 = max(-1.0, min(1.0, m(r0, 0)))
            s5_abs = math.sqrt(max(0.0, 1 - c5 * c5))
            singular |= s5_abs < SINGULAR_SIN
            if s5_abs < 1e-9:  # only q4 + q6 is defined: keep q4 where it was (or at 0)
                q4 = 0.0 if q_near is None else float(q_near[3])
                out.append([q1, q2, q3, q4, math.acos(c5), math.atan2(m(r2, 1), m(r1, 1)) - q4])
                continue
            m10, m20, m01, m02 = m(r1, 0), m(r2, 0), m(r0, 1), m(r0, 2)
            for s5 in (s5_abs, -s5_abs):
                out.append(
                    [q1, q2, q3, math.atan2(m10 / s5, -m20 / s5), math.atan2(s5, c5), math.atan2(m01 / s5, m02 / s5)]
                )
    return Branches((np.array(out).reshape(-1, 6) + math.pi) % (2 * math.pi) - math.pi, singular)


def into_limits(Q: np.ndarray, lower: np.ndarray, upper: np.ndarray, turn: np.ndarray) -> np.ndarray:
    """Each row of Q with its revolute joints (``turn`` 2π, 0 for a prismatic one) moved by a turn
    where that brings them within the limits."""
    up = (Q < lower - 1e-9) & (Q + turn <= upper + 1e-9)
    down = (Q > upper + 1e-9) & (Q - turn >= lower - 1e-9)
    return Q + turn * up - turn * down


class Selected(NamedTuple):
    """The branches moved into the joint limits, and the rows within them, nearest first."""

    Q: np.ndarray
    keep: list[int]


def ik_select(Q: np.ndarray, lower: np.ndarray, upper: np.ndarray, turn: np.ndarray, ref: np.ndarray) -> Selected:
    """The branches (rows of Q) moved into the joint limits, and those within them nearest ``ref`` first."""
    if not len(Q):
        return Selected(np.zeros((0, len(lower))), [])
    Q = into_limits(np.array(Q, dtype=float), lower, upper, turn)
    keep = np.flatnonzero(np.all((Q >= lower - 1e-9) & (Q <= upper + 1e-9), axis=1))
    keep = keep[np.argsort(np.linalg.norm(Q[keep] - ref, axis=1), kind="stable")]
    return Selected(Q, keep.tolist())


# ---------------------------------------------------------------------------------------------
# The inverse geometric model of any serial chain, by damped least squares: one start of ik_numeric

CONVERGED, STALLED, EXHAUSTED = 0, 1, 2  # how a start ended: within tol; stuck; out of iterations


class Chain(NamedTuple):
    """A serial chain of one-degree-of-freedom joints from the base to the end effector: each joint's
    placement in its parent's frame at q = 0 (n, 4, 4), its unit axis in its own frame (n, 3), whether
    it slides (1.0) or turns (0.0), and the coordinate of q it reads (n, as floats); the end
    effector's placement in the last joint's frame (4, 4); and all of it in one array (`chain`), as
    the compiled twin reads it."""

    placements: np.ndarray
    axes: np.ndarray
    prismatic: np.ndarray
    index: np.ndarray
    tip: np.ndarray
    packed: np.ndarray


def chain(placements: np.ndarray, axes: np.ndarray, prismatic: np.ndarray, index: np.ndarray, tip: np.ndarray) -> Chain:
    """A Chain, packed: the tip's 16 numbers, then per joint its placement's 16, its axis, prismatic, index."""
    n = len(placements)
    rows = np.column_stack([np.reshape(placements, (n, 16)), axes, prismatic, index]) if n else np.zeros((0, 21))
    packed = np.ascontiguousarray(np.concatenate([np.ravel(tip), rows.ravel()]), dtype=float)
    return Chain(np.asarray(placements, float), np.asarray(axes, float), np.asarray(prismatic, float),
                 np.asarray(index, float), np.asarray(tip, float), packed)  # fmt: skip


def chain_frames(c: Chain, q: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Each joint's frame in the base frame at q, after its own motion, and the end effector's."""
    M, frames = _IDENTITY4, []
    for P, a, slides, i in zip(c.placements, c.axes, c.prismatic, c.index, strict=True):
        x = q[int(i)]
        motion = homogeneous(np.eye(3), x * a) if slides else homogeneous(rotation(x * a), np.zeros(3))
        M = M @ P @ motion
        frames.append(M)
    return frames, M @ c.tip


def log6(M: np.ndarray) -> np.ndarray:
    """The twist (v, ω) whose exponential is the rigid motion M: ω = θu, v = V(ω)⁻¹ t (Pinocchio's log6)."""
    w, t = thetau(M[:3, :3]), M[:3, 3]
    theta = math.sqrt(w @ w)
    if theta < _SMALL:
        alpha, beta = 1.0 - theta**2 / 12.0 - theta**4 / 720.0, 1.0 / 12.0 + theta**2 / 720.0
    else:
        s, c = math.sin(theta), math.cos(theta)
        alpha, beta = theta * s / (2.0 * (1.0 - c)), 1.0 / theta**2 - s / (2.0 * theta * (1.0 - c))
    return np.concatenate([alpha * t - 0.5 * cross(w, t) + (beta * (w @ t)) * w, w])


def chain_jacobian(c: Chain, frames: list[np.ndarray], M: np.ndarray, nq: int) -> np.ndarray:
    """6 x nq: q̇ → the end effector's (v, ω) in its own frame (Pinocchio's LOCAL), at the frames of
    `chain_frames`."""
    J, R, p = np.zeros((6, nq)), M[:3, :3], M[:3, 3]
    for F, a, slides, i in zip(frames, c.axes, c.prismatic, c.index, strict=True):
        axis = F[:3, :3] @ a
        if slides:
            J[:3, int(i)] += R.T @ axis
        else:
            J[:3, int(i)] += R.T @ cross(axis, p - F[:3, 3])
            J[3:, int(i)] += R.T @ axis
    return J


class ChainRun(NamedTuple):
    """Where one start of the damped least squares ended, how (CONVERGED, STALLED, EXHAUSTED), and
    once converged the Jacobian's σ_min / σ_max there (NaN otherwise)."""

    q: np.ndarray
    code: int
    conditioning: float = math.nan


def dls_chain(
    c: Chain, m_M_e: np.ndarray, q: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float, max_iterations: int
) -> ChainRun:
    """One start of the inverse model by damped least squares on SE(3): the error log6(M(q)⁻¹ m_M_e),
    λ divided by 10 while it falls and multiplied by 10 when it grew, each step kept within
    [lower, upper]; stalled when a step is under 1e-12."""
    lam, err, q = 1e-6, None, np.array(q, dtype=float)
    for _ in range(max_iterations):
        frames, M = chain_frames(c, q)
        e = log6(inverse(M) @ m_M_e)
        en = float(e @ e)
        J = chain_jacobian(c, frames, M, len(q))
        if en < tol * tol:
            s = np.linalg.svd(J, compute_uv=False)
            return ChainRun(q, CONVERGED, float(s[-1] / s[0]) if s[0] > 0 else 0.0)
        lam = lam * 10 if err is not None and en > err else max(lam / 10, 1e-9)
        err = en
        q_new = np.minimum(np.maximum(q + damped_least_squares(J, e, lam), lower), upper)
        step = q_new - q
        if math.sqrt(step @ step) < 1e-12:
            return ChainRun(q, STALLED)
        q = q_new
    return ChainRun(q, EXHAUSTED)


# ---------------------------------------------------------------------------------------------
# Tag corners (vision.tags)

EDGE_STEPS = 41  # samples across an edge, over [-reach, reach]
EDGE_SAMPLES = 16  # points along each side where its edge is located
EDGE_PASSES = 2  # fits of the four lines, each from the last one's corners


def _bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Grey levels at (x, y), bilinear, the border replicated (the C twin's arithmetic)."""
    h, w = image.shape
    fx, fy = np.floor(x), np.floor(y)
    ax, ay = x - fx, y - fy
    x0, y0 = np.clip(fx.astype(np.intp), 0, w - 1), np.clip(fy.astype(np.intp), 0, h - 1)
    x1, y1 = np.clip(fx.astype(np.intp) + 1, 0, w - 1), np.clip(fy.astype(np.intp) + 1, 0, h - 1)
    top = image[y0, x0] * (1 - ax) + image[y0, x1] * ax
    bottom = image[y1, x0] * (1 - ax) + image[y1, x1] * ax
    return top * (1 - ay) + bottom * ay


def refine_quads(image: np.ndarray, quads: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Tags' corners (T,4,2) to sub-pixel: each side's edge located along its normal at the
    half-way grey level between its ends' (the black border, the white margin) at `EDGE_SAMPLES`
    points, the search ``reach`` px each way (T,); a line fitted through them, weighted by the
    edge's contrast (a sample under 0.3 of its side's median contrast left out); each corner the
    intersection of its two sides' lines; `EDGE_PASSES` times."""
    grey = np.asarray(image, dtype=float)
    unit = np.linspace(-1.0, 1.0, EDGE_STEPS)
    at = np.linspace(0.12, 0.88, EDGE_SAMPLES)  # along each side, clear of the corners
    quads = np.array(quads, dtype=float)
    nxt, prv = [1, 2, 3, 0], [3, 0, 1, 2]
    for _ in range(EDGE_PASSES):
        a, b = quads, quads[:, nxt]  # side k from corner k to k+1
        along = (b - a) / np.linalg.norm(b - a, axis=2, keepdims=True)
        normal = np.stack([-along[..., 1], along[..., 0]], axis=2)
        outwards = np.sum(normal * ((a + b) / 2 - quads.mean(axis=1, keepdims=True)), axis=2) > 0
        normal = np.where(outwards[..., None], normal, -normal)  # from the black square to the white margin
        base = a[:, :, None, :] + at[:, None] * (b - a)[:, :, None, :]  # (T,4,M,2)
        steps = unit * reach[:, None]  # (T,S)
        points = base[:, :, :, None, :] + steps[:, None, None, :, None] * normal[:, :, None, None, :]
        profile = _bilinear(grey, points[..., 0], points[..., 1])  # (T,4,M,S)
        dark, light = profile[..., :4].mean(axis=3), profile[..., -4:].mean(axis=3)
        half = (dark + light) / 2
        first = np.clip(np.argmax(profile >= half[..., None], axis=3), 1, EDGE_STEPS - 1)  # first past half-way
        lo = np.take_along_axis(profile, first[..., None] - 1, axis=3)[..., 0]
        hi = np.take_along_axis(profile, first[..., None], axis=3)[..., 0]
        step = (reach * (unit[1] - unit[0]))[:, None, None]
        offset = (unit[first - 1] * reach[:, None, None]) + step * (half - lo) / np.where(hi > lo, hi - lo, 1)
        contrast = light - dark
        weight = np.where(contrast > 0.3 * np.median(contrast, axis=2, keepdims=True), contrast, 0.0)
        edge = base + offset[..., None] * normal[:, :, None, :]
        w = weight / np.maximum(weight.sum(axis=2, keepdims=True), 1e-12)
        centre = np.sum(w[..., None] * edge, axis=2)
        d = edge - centre[:, :, None, :]
        sxx, syy = np.sum(w * d[..., 0] ** 2, axis=2), np.sum(w * d[..., 1] ** 2, axis=2)
        sxy = np.sum(w * d[..., 0] * d[..., 1], axis=2)
        angle = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # the direction of largest spread
        n = np.stack([-np.sin(angle), np.cos(angle)], axis=2)
        c = np.sum(n * centre, axis=2)
        n0, c0 = n[:, prv], c[:, prv]  # corner k is where side k-1 meets side k
        det = n0[..., 0] * n[..., 1] - n0[..., 1] * n[..., 0]
        quads = np.stack([(c0 * n[..., 1] - c * n0[..., 1]) / det, (n0[..., 0] * c - n[..., 0] * c0) / det], axis=2)
    return quads


# ---------------------------------------------------------------------------------------------
# A camera behind a port (core/housing.py): its rays refracted at both surfaces. ``housing`` is
# anything with kind, medium_index, glass_index, thickness, distance, normal, radius and offset.


def refract(d: np.ndarray, n: np.ndarray, n1: float, n2: float) -> np.ndarray:
    """Unit directions d (N,3) refracted from index n1 into n2 at surfaces of unit normals n (N,3)
    pointing along the ray's way (d·n > 0): the vector form of Snell's law."""
    cos_i = np.sum(d * n, axis=1, keepdims=True)
    ratio = n1 / n2
    cos_t = np.sqrt(1.0 - ratio**2 * (1.0 - cos_i**2))  # NaN past the critical angle: no ray
    return ratio * d + (cos_t - ratio * cos_i) * n


def housing_rays(housing, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rays in the medium of normalised coordinates xy (N,2): where each leaves the port's outer
    surface (N,3) and its unit direction (N,3). A pinhole's rays from the centre with no housing."""
    d = np.c_[np.asarray(xy, dtype=float).reshape(-1, 2), np.ones(len(xy))]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    if housing.kind == "none":
        return np.zeros_like(d), d
    n_g, n_m = housing.glass_index, housing.medium_index
    if housing.kind == "flat":  # from plane to parallel plane, the layers' in turn
        axis = np.broadcast_to(np.asarray(housing.normal), d.shape)
        depth = housing.distance
        p, before = (depth / (d @ axis[0]))[:, None] * d, 1.0
        for thickness, index in housing.layers:
            d = refract(d, axis, before, index)
            depth, before = depth + thickness, index
            p = p + ((depth - p @ axis[0]) / (d @ axis[0]))[:, None] * d
        return p, refract(d, axis, before, n_m)
    centre = -np.asarray(housing.offset)  # the dome's centre in the camera frame
    inner = _leave_sphere(np.zeros_like(d), d, centre, housing.radius)
    in_glass = refract(d, (inner - centre) / housing.radius, 1.0, n_g)
    outer = _leave_sphere(inner, in_glass, centre, housing.radius + housing.thickness)
    return outer, refract(in_glass, (outer - centre) / (housing.radius + housing.thickness), n_g, n_m)


def _leave_sphere(p: np.ndarray, d: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """Where rays from p (N,3) inside a sphere, along unit d (N,3), leave it."""
    q = p - centre
    b = np.sum(q * d, axis=1)
    return p + (-b + np.sqrt(b * b - (np.sum(q * q, axis=1) - radius**2)))[:, None] * d


FORWARD_TOL = 1e-9  # m per metre of range (and 1e-9 m): how near its solved ray must pass a point


def housing_normalized(housing, c_P: np.ndarray) -> np.ndarray:
    """The normalised coordinates (N,2) of the in-air rays that reach points c_P (N,3) in the medium
    through the port; NaN for a point that no ray from the camera's front reaches going forward:
    behind the camera, between it and the port's outer surface, or where the solved air ray would
    leave the camera's front half, pass through the point backwards, or miss it."""
    c_P = np.asarray(c_P, dtype=float).reshape(-1, 3)
    with np.errstate(divide="ignore", invalid="ignore"):  # a point at or inside the port: NaN
        if housing.kind == "none":
            return np.where(c_P[:, 2:] > 0, c_P[:, :2] / c_P[:, 2:], np.nan)
        d = _flat_directions(housing, c_P) if housing.kind == "flat" else _dome_directions(housing, c_P)
        xy = d[:, :2] / d[:, 2:]
        origin, direction = housing_rays(housing, xy)
        to_point = c_P - origin
        along = np.sum(to_point * direction, axis=1)
        off = np.linalg.norm(to_point - along[:, None] * direction, axis=1)
        forward = (d[:, 2] > 0) & (along > 0) & (off <= FORWARD_TOL * (1.0 + np.linalg.norm(c_P, axis=1)))
        return np.where(forward[:, None], xy, np.nan)


def _flat_directions(housing, c_P: np.ndarray) -> np.ndarray:
    """In-air directions to c_P through a flat port: in the plane of the axis and the point, the
    sine s of the air ray's angle to the axis solves r(s) = d0 tan θ + Σ tᵢ tan θᵢ + (z − d0 − Σ tᵢ) tan θ_m
    = the point's distance from the axis (the layers' thicknesses tᵢ, their angles θᵢ), r increasing
    in s from 0 to ∞ on [0, 1): safeguarded Newton."""
    axis = np.asarray(housing.normal)
    z = c_P @ axis
    radial = c_P - z[:, None] * axis
    r = np.linalg.norm(radial, axis=1)
    d0, t = housing.distance, sum(thickness for thickness, _ in housing.layers)
    spans = ((d0, 1.0), *housing.layers, (z - d0 - t, housing.medium_index))
    lo, hi = np.zeros_like(r), np.ones_like(r)
    s = r / np.hypot(r, z)  # the pinhole's, a start
    for _ in range(100):
        f, df = -r.copy(), np.zeros_like(r)
        for length, index in spans:
            sin = s / index
            cos = np.sqrt(1.0 - sin * sin)
            f += length * sin / cos
            df += length / (index * cos**3)
        lo, hi = np.where(f < 0, s, lo), np.where(f >= 0, s, hi)
        step = s - f / df
        s_new = np.where((step >= lo) & (step <= hi), step, 0.5 * (lo + hi))  # Newton within the bracket
        if np.all(np.abs(s_new - s) <= 4e-16):
            s = s_new
            break
        s = s_new
    unit = np.divide(radial, r[:, None], out=np.zeros_like(radial), where=r[:, None] > 0)
    d = np.sqrt(1.0 - s * s)[:, None] * axis + s[:, None] * unit
    d[z <= d0 + t] = np.nan
    return d


def _dome_directions(housing, c_P: np.ndarray) -> np.ndarray:
    """In-air directions to c_P through a dome port: in the plane of the camera centre, the dome's
    centre and the point, the air ray's angle φ from the point's direction where the traced ray in
    the medium passes through the point (its signed distance from it zero): the secant method
    from φ = 0, which a centred dome's rays meet at once."""
    a = c_P / np.linalg.norm(c_P, axis=1, keepdims=True)
    centre = -np.asarray(housing.offset)
    b = centre - (a @ centre)[:, None] * a  # towards the dome's centre, square to a
    norm_b = np.linalg.norm(b, axis=1)
    fallback = np.cross(a, np.where(np.abs(a[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
    b = np.where(norm_b[:, None] > 1e-15, b / np.maximum(norm_b, 1e-300)[:, None], fallback)
    b /= np.linalg.norm(b, axis=1, keepdims=True)

    def miss(phi: np.ndarray) -> np.ndarray:
        d = np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b
        origin, direction = housing_rays(housing, d[:, :2] / d[:, 2:])
        to_point = c_P - origin
        # the point's offset from the ray, along the in-plane square to the ray (its sign by b)
        perpendicular = b - np.sum(b * direction, axis=1, keepdims=True) * direction
        return np.sum(to_point * perpendicular, axis=1)

    phi0, phi1 = np.zeros(len(c_P)), np.full(len(c_P), 1e-6)
    g0, g1 = miss(phi0), miss(phi1)
    for _ in range(60):
        moving = np.abs(g1) > 0
        if not moving.any():
            break
        slope = np.where(g1 != g0, (g1 - g0) / np.where(g1 != g0, phi1 - phi0, 1.0), 1.0)
        phi2 = np.where(moving, phi1 - g1 / slope, phi1)
        if np.all(np.abs(phi2 - phi1) <= 1e-16):
            phi1 = phi2
            break
        phi0, g0, phi1 = phi1, g1, phi2
        g1 = miss(phi1)
    return np.cos(phi1)[:, None] * a + np.sin(phi1)[:, None] * b
