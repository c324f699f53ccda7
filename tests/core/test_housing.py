"""Refraction at a flat or a dome port against a vector Snell ray trace written here."""

import numpy as np
import pytest

from vservo_cli.core.camera import Camera, normalized_to_pixel, pixel_to_normalized
from vservo_cli.core.housing import Housing, normalized, rays

CAM = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)
FLAT = Housing("flat", distance=0.02, thickness=0.01, normal=(np.sin(0.08), 0.0, np.cos(0.08)))  # tilted 4.6°
DOME = Housing("dome", radius=0.05, thickness=0.008, offset=(0.002, -0.001, 0.003))


def dot(a, b):
    return np.sum(a * b, axis=-1, keepdims=True)


def snell(d, n, n1, n2):
    """Refraction written from the law itself, row by row: the tangential part scales by n1/n2, the
    normal part takes what is left of a unit vector (n along the way; NaN past the critical angle)."""
    t = (d - dot(d, n) * n) * n1 / n2
    with np.errstate(invalid="ignore"):
        return t + np.sqrt(1 - dot(t, t)) * n


def trace_directions(housing: Housing, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rays in the medium (N,3 points on the outer surface, N,3 directions) of unit air rays d
    (N,3) from the camera centre, surface by surface; NaN where a ray meets no port."""
    if housing.kind == "flat":  # the glass, then each outer layer: a plane and a refraction each
        n = np.asarray(housing.normal)
        with np.errstate(divide="ignore", invalid="ignore"):
            p = d * np.where(d @ n > 0, housing.distance / (d @ n), np.nan)[:, None]
        plane, n1 = housing.distance, 1.0
        for thickness, n2 in [(housing.thickness, housing.glass_index), *housing.outer_layers]:
            d = snell(d, n, n1, n2)
            plane, n1 = plane + thickness, n2
            p = p + d * (plane - p @ n)[:, None] / (d @ n)[:, None]
        return p, snell(d, n, n1, housing.medium_index)
    c = -np.asarray(housing.offset)
    p = np.zeros_like(d)
    for radius, n1, n2 in ((housing.radius, 1.0, housing.glass_index),
                           (housing.radius + housing.thickness, housing.glass_index, housing.medium_index)):  # fmt: skip
        q = p - c
        p = p + (-dot(q, d) + np.sqrt(dot(q, d) ** 2 - (dot(q, q) - radius**2))) * d
        d = snell(d, (p - c) / radius, n1, n2)
    return p, d


def trace(housing: Housing, pixel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One pixel's ray through the port."""
    x, y = pixel_to_normalized(CAM, pixel[None])[0]
    origin, direction = trace_directions(housing, np.array([[x, y, 1.0]]) / np.linalg.norm([x, y, 1.0]))
    return origin[0], direction[0]


LAYERED = Housing("flat", distance=0.02, thickness=0.01, normal=(np.sin(0.08), 0.0, np.cos(0.08)),
                  outer_layers=((0.003, 1.52), (0.005, 1.49)))  # a protective window, then acrylic


@pytest.mark.parametrize("housing", [FLAT, DOME, LAYERED], ids=["flat", "dome", "layered"])
def test_a_point_projects_to_the_pixel_whose_ray_reaches_it(housing, backend):
    """Over the whole image (a 9 × 7 grid to the corners), each pixel's ray traced here to points
    0.3 to 3 m along it: the library's projection of each point is that pixel within 1e-6 px, and
    its backward rays are the traced ones."""
    us, vs = np.meshgrid(np.linspace(0, 639, 9), np.linspace(0, 479, 7))
    worst = 0.0
    for pixel in np.c_[us.ravel(), vs.ravel()]:
        origin, direction = trace(housing, pixel)
        points = origin + np.outer([0.3, 1.0, 3.0], direction)
        got = normalized_to_pixel(CAM, normalized(housing, points))
        worst = max(worst, np.abs(got - pixel).max())
        o, d = rays(housing, pixel_to_normalized(CAM, pixel[None]))
        np.testing.assert_allclose(o[0], origin, atol=1e-12)
        np.testing.assert_allclose(d[0], direction, atol=1e-12)
    assert worst < 1e-6


def test_a_centred_dome_is_a_pinhole():
    """A dome whose centre is the camera's: every ray meets both spheres square on, and bends not."""
    rng = np.random.default_rng(0)
    c_P = np.c_[rng.uniform(-1, 1, (200, 2)), rng.uniform(0.5, 3, 200)]
    centred = Housing("dome", radius=0.05, thickness=0.008, offset=(0.0, 0.0, 0.0))
    got = normalized_to_pixel(CAM, normalized(centred, c_P))
    np.testing.assert_allclose(got, normalized_to_pixel(CAM, c_P[:, :2] / c_P[:, 2:]), atol=1e-9)


def test_a_thin_flat_port_multiplies_the_focal_length_by_the_index():
    """A flat port of no thickness at the camera centre: near the image centre a point's offset from
    the principal point is the pinhole's times the water's index (sin θ_air = n sin θ_water ≈ n θ)."""
    thin = Housing("flat", distance=1e-9, thickness=1e-9, medium_index=1.34)
    c_P = np.array([[1e-4, -2e-4, 1.0], [3e-4, 1e-4, 2.0]])
    pinhole = c_P[:, :2] / c_P[:, 2:]
    np.testing.assert_allclose(normalized(thin, c_P) / pinhole, 1.34, rtol=1e-4)


def test_no_housing_and_points_behind_the_port():
    """No housing is the pinhole, with no pixel behind the camera; a point between the camera and a
    flat port's outer surface has no ray."""
    c_P = np.array([[0.1, 0.2, 1.0], [0.0, 0.0, 0.025]])
    np.testing.assert_allclose(normalized(Housing(), c_P), c_P[:, :2] / c_P[:, 2:])
    assert np.isnan(normalized(Housing("flat"), c_P)[1]).all()
    assert np.isnan(normalized(Housing(), np.array([[0.1, 0.2, -1.0], [0.0, 0.0, 0.0]]))).all()


NO_RAY = {
    "dome": (DOME, [(0.0, 0.0, -1.0), (0.1, 0.05, -1.0), (0.0, 0.0, 0.01), (0.0, 0.0, 0.053)]),
    "flat": (FLAT, [(0.0, 0.0, -1.0), (0.0, 0.0, 0.025), (1.0, 0.0, 0.0), (0.2, 0.3, -0.5)]),
}


@pytest.mark.parametrize("case", NO_RAY, ids=list(NO_RAY))
def test_a_point_no_forward_ray_reaches_has_no_pixel(case, backend):
    """Points behind the camera, inside the dome or the glass, and beyond a tilted port where the air
    ray would leave the camera's front half: the tracer, over the camera's whole front half (every
    0.2° to 89.9° off axis), passes no ray going forward within 1 mm of them, and the library gives
    them NaN, not a pixel."""
    housing, points = NO_RAY[case]
    off_axis, azimuth = np.meshgrid(np.radians(np.linspace(0, 89.9, 450)), np.radians(np.arange(0, 360, 0.2)))
    off_axis, azimuth = off_axis.ravel(), azimuth.ravel()
    d = np.c_[np.sin(off_axis) * np.cos(azimuth), np.sin(off_axis) * np.sin(azimuth), np.cos(off_axis)]
    origin, direction = trace_directions(housing, d)
    for P in np.asarray(points):
        along = np.maximum(np.sum((P - origin) * direction, axis=1), 0.0)  # a ray goes forward only
        nearest = np.nanmin(np.linalg.norm(P - origin - along[:, None] * direction, axis=1))
        assert nearest > 1e-3, (P, nearest)
    assert np.isnan(normalized(housing, np.asarray(points))).all()


def test_layers_of_one_index_are_one_layer(backend):
    """A flat port of two layers of the glass's own index is one layer of their summed thickness
    (no refraction between them): the same pixels within 1e-9 px, the same rays within 1e-12."""
    two = Housing("flat", distance=0.02, thickness=0.006, outer_layers=((0.004, 1.49),))
    one = Housing("flat", distance=0.02, thickness=0.01)
    rng = np.random.default_rng(5)
    c_P = np.c_[rng.uniform(-0.8, 0.8, (100, 2)), rng.uniform(0.3, 3.0, 100)]
    np.testing.assert_allclose(normalized_to_pixel(CAM, normalized(two, c_P)), normalized_to_pixel(CAM, normalized(one, c_P)), atol=1e-9)
    xy = rng.uniform(-0.3, 0.3, (50, 2))
    for a, b in zip(rays(two, xy), rays(one, xy), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
