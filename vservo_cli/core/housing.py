"""A camera behind a port, under water: the refraction of its rays at a flat or a dome port.

The camera (a pinhole in air, its own lens distortion apart) looks through glass into a medium of
index ``medium_index``. A flat port is two parallel planes, the inner one ``distance`` from the
camera centre along ``normal``, ``thickness`` apart; a dome port is two concentric spheres, the
inner of ``radius``, whose centre the camera centre is ``offset`` from. Each ray bends at each surface
by Snell's law (n₁ sin θ₁ = n₂ sin θ₂) and stays in its plane of incidence, so a point's ray is a
one-dimensional search in the plane through the camera centre, the point and the port's axis (flat)
or centre (dome): the forward model solves it to machine precision, the backward one traces it.

Coordinates are the camera frame's (metres); normalised coordinates (x, y) are the in-air ray's
X/Z, Y/Z, which the camera's intrinsics and distortion turn into pixels.
"""

from dataclasses import dataclass, field

import numpy as np

KINDS = ("none", "flat", "dome")


@dataclass(frozen=True)
class Housing:
    """DESIGN's ``housing:`` block: the port's kind and geometry, the glass's and the medium's indices."""

    kind: str = "none"
    medium_index: float = 1.333
    glass_index: float = 1.49
    thickness: float = 0.01  # m
    distance: float = 0.02  # m, camera centre to the flat port's inner surface
    normal: tuple[float, ...] = (0.0, 0.0, 1.0)  # the flat port's, out of the housing
    radius: float = 0.05  # m, the dome's inner surface
    offset: tuple[float, ...] = field(default=(0.0, 0.0, 0.0))  # m, the camera centre from the dome's

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"housing kind {self.kind!r}: one of {', '.join(KINDS)}")
        n = np.asarray(self.normal, dtype=float)
        object.__setattr__(self, "normal", tuple(n / np.linalg.norm(n)))
        object.__setattr__(self, "offset", tuple(float(x) for x in self.offset))


def refract(d: np.ndarray, n: np.ndarray, n1: float, n2: float) -> np.ndarray:
    """Unit directions d (N,3) refracted from index n1 into n2 at surfaces of unit normals n (N,3)
    pointing along the ray's way (d·n > 0): the vector form of Snell's law."""
    cos_i = np.sum(d * n, axis=1, keepdims=True)
    ratio = n1 / n2
    cos_t = np.sqrt(1.0 - ratio**2 * (1.0 - cos_i**2))  # NaN past the critical angle: no ray
    return ratio * d + (cos_t - ratio * cos_i) * n


def rays(housing: Housing, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rays in the medium of normalised coordinates xy (N,2): where each leaves the port's outer
    surface (N,3) and its unit direction (N,3). A pinhole's rays from the centre with no housing."""
    d = np.c_[np.asarray(xy, dtype=float).reshape(-1, 2), np.ones(len(xy))]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    if housing.kind == "none":
        return np.zeros_like(d), d
    n_g, n_m = housing.glass_index, housing.medium_index
    if housing.kind == "flat":
        axis = np.broadcast_to(np.asarray(housing.normal), d.shape)
        inner = (housing.distance / (d @ axis[0]))[:, None] * d
        in_glass = refract(d, axis, 1.0, n_g)
        outer = inner + ((housing.distance + housing.thickness - inner @ axis[0]) / (in_glass @ axis[0]))[:, None] * in_glass
        return outer, refract(in_glass, axis, n_g, n_m)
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


def normalized(housing: Housing, c_P: np.ndarray) -> np.ndarray:
    """The normalised coordinates (N,2) of the in-air rays that reach points c_P (N,3) in the medium
    through the port; NaN for a point not beyond the port."""
    c_P = np.asarray(c_P, dtype=float).reshape(-1, 3)
    if housing.kind == "none":
        return c_P[:, :2] / c_P[:, 2:]
    d = _flat_directions(housing, c_P) if housing.kind == "flat" else _dome_directions(housing, c_P)
    return d[:, :2] / d[:, 2:]


def _flat_directions(housing: Housing, c_P: np.ndarray) -> np.ndarray:
    """In-air directions to c_P through a flat port: in the plane of the axis and the point, the
    sine s of the air ray's angle to the axis solves r(s) = d0 tan θ + t tan θ_g + (z − d0 − t) tan θ_m
    = the point's distance from the axis, r increasing in s from 0 to ∞ on [0, 1): safeguarded Newton."""
    axis = np.asarray(housing.normal)
    z = c_P @ axis
    radial = c_P - z[:, None] * axis
    r = np.linalg.norm(radial, axis=1)
    d0, t = housing.distance, housing.thickness
    spans = ((d0, 1.0), (t, housing.glass_index), (z - d0 - t, housing.medium_index))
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


def _dome_directions(housing: Housing, c_P: np.ndarray) -> np.ndarray:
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
        origin, direction = rays(housing, d[:, :2] / d[:, 2:])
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
