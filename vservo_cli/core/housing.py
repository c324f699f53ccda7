"""A camera behind a port, under water: the refraction of its rays at a flat or a dome port.

The camera (a pinhole in air, its own lens distortion apart) looks through glass into a medium of
index ``medium_index``. A flat port is two parallel planes, the inner one ``distance`` from the
camera centre along ``normal``, ``thickness`` apart, and may have more parallel layers beyond
(``outer_layers``: a protective window, a second acrylic sheet; Agrawal et al. 2012 model any
number); a dome port is two concentric spheres, the
inner of ``radius``, whose centre the camera centre is ``offset`` from. Each ray bends at each surface
by Snell's law (n₁ sin θ₁ = n₂ sin θ₂) and stays in its plane of incidence, so a point's ray is a
one-dimensional search in the plane through the camera centre, the point and the port's axis (flat)
or centre (dome): the forward model solves it to machine precision, the backward one traces it.

Coordinates are the camera frame's (metres); normalised coordinates (x, y) are the in-air ray's
X/Z, Y/Z, which the camera's intrinsics and distortion turn into pixels.
"""

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from vservo_cli import kernels

KINDS = ("none", "flat", "dome")
MAX_LAYERS = 8  # of a flat port, the glass included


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
    outer_layers: tuple[tuple[float, float], ...] = ()  # a flat port's layers beyond the first: (m, index), outwards

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"housing kind {self.kind!r}: one of {', '.join(KINDS)}")
        if self.outer_layers and self.kind != "flat":
            raise ValueError("only a flat port has layers")
        if len(self.outer_layers) > MAX_LAYERS - 1:
            raise ValueError(f"a flat port of {len(self.outer_layers) + 1} layers: at most {MAX_LAYERS}")
        n = np.asarray(self.normal, dtype=float)
        object.__setattr__(self, "normal", tuple(n / np.linalg.norm(n)))
        object.__setattr__(self, "offset", tuple(float(x) for x in self.offset))
        object.__setattr__(self, "outer_layers", tuple((float(t), float(i)) for t, i in self.outer_layers))

    @property
    def layers(self) -> tuple[tuple[float, float], ...]:
        """The port's layers from the camera out, each (thickness m, index): the glass, then the outer ones."""
        return ((self.thickness, self.glass_index), *self.outer_layers)

    @cached_property
    def kernel_parameters(self) -> np.ndarray:
        """The housing as the compiled kernels read it: kind (1 flat, 2 dome), medium index, glass
        index, thickness, distance, normal, radius, offset, the number of outer layers and each one's
        thickness and index."""
        kind = {"none": 0.0, "flat": 1.0, "dome": 2.0}[self.kind]
        return np.array([kind, self.medium_index, self.glass_index, self.thickness, self.distance, *self.normal,
                         self.radius, *self.offset, len(self.outer_layers), *np.ravel(self.outer_layers)])  # fmt: skip


def rays(housing: Housing, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rays in the medium of normalised coordinates xy (N,2): where each leaves the port's outer
    surface (N,3) and its unit direction (N,3). A pinhole's rays from the centre with no housing."""
    return kernels.housing_rays(housing, xy)


def normalized(housing: Housing, c_P: np.ndarray) -> np.ndarray:
    """The normalised coordinates (N,2) of the in-air rays that reach points c_P (N,3) in the medium
    through the port; NaN for a point not beyond the port: in the plane of the port's axis (flat) or
    centre (dome) and the point, a one-dimensional solve (`kernels`)."""
    return kernels.housing_normalized(housing, c_P)
