"""One white dot on black (section 3.1): measured in a window by its grey-level centre of gravity,
started from a click, followed from frame to frame, and every dot-like blob of an image found."""

import math
from dataclasses import dataclass, field

import numpy as np

from vservo_cli import kernels
from vservo_cli.core.names import TRACKED


@dataclass(frozen=True)
class TrackerOptions:
    """Search and check parameters; distances in pixels."""

    min_window: float = 10.0  # smallest half-width of the search window
    window_sizes: float = 0.75  # half-width beyond the motion, in dot diameters
    growth: float = 2.0  # the window grows by this factor when the check fails
    growth_steps: int = 2
    area_ratio: float = 2.5  # accepted change of area from one frame to the next (× or ÷)
    min_fill: float = 0.7  # region area over its moments' ellipse's: a dot, at any angle, is an ellipse (1)
    gate: float = 4.0  # a measured dot farther than this from the model's prediction is refused
    min_facing: float = 0.25  # cosine under which a dot seen edge-on counts as hidden
    min_measured_facing: float = 0.15  # nor is a dot measured there used (its centroid drifts off its centre)
    margin: float = 3.0  # a dot this close to the border counts as leaving the image
    min_reacquire_area: float = 10.0  # smaller blobs are too uncertain to be taken for a dot coming back
    max_swelling: float = 1.3  # a dot's area over the model's, beyond its own usual ratio, that is not the dot alone
    swelling_frames: int = 8  # frames running a dot's blob may be refused as swollen before it is the dot's own


@dataclass
class Dot:
    """What the tracker knows of one dot."""

    uv: np.ndarray
    area: float
    fg: float  # the dot's grey level
    bg: float  # its surround's
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    status: str = TRACKED


DotMeasure = kernels.Blob  # a dot measured in its window: centroid, area, grey levels, fill


def measure(
    gray: np.ndarray,
    centre: np.ndarray,
    half: float,
    fg: float,
    bg: float,
    area: float | None,
    options: TrackerOptions,
) -> DotMeasure | None:
    """The blob under ``centre`` in a window of half-width ``half``, or the nearest one where that
    one fails the tests (area, fill, cut by the window) or there is none; None without any.

    The threshold lies half-way between the dot's level ``fg`` and its surround's ``bg``; the
    centroid weighs each pixel of the region (grown by one pixel) by how far it rises above ``bg``,
    which keeps the anti-aliased rim in the measure. The compiled kernel finds the blob under the
    centre by following its border, the window's other pixels unvisited; the NumPy one labels the
    window and takes the nearest (the same blob but where a window centred off every dot holds
    several).
    """
    H, W = gray.shape
    x0, y0 = max(int(centre[0] - half), 0), max(int(centre[1] - half), 0)
    x1, y1 = min(int(centre[0] + half) + 2, W), min(int(centre[1] + half) + 2, H)
    if x1 - x0 < 3 or y1 - y0 < 3:
        return None
    win = gray[y0:y1, x0:x1]
    at_border = x0 == 0 or y0 == 0 or x1 == W or y1 == H
    return kernels.measure(win, x0, y0, centre, fg, bg, area, options.area_ratio, options.min_fill, at_border)


def start_dot(gray: np.ndarray, uv: np.ndarray, options: TrackerOptions) -> Dot | None:
    """A dot from a click: grey levels guessed from the neighbourhood, the window grown until the
    whole blob fits in it."""
    H, W = gray.shape
    half = options.min_window
    for _ in range(5):
        x0, y0 = max(int(uv[0] - 2 * half), 0), max(int(uv[1] - 2 * half), 0)
        patch = gray[y0 : min(int(uv[1] + 2 * half) + 1, H), x0 : min(int(uv[0] + 2 * half) + 1, W)]
        if patch.size == 0:
            return None
        fg, bg = float(np.percentile(patch, 99)), float(np.percentile(patch, 10))
        m = measure(gray, np.asarray(uv, float), half, fg, bg, None, options)
        if m is not None and distance(m.uv, uv) < half:
            return Dot(m.uv, m.area, m.fg, m.bg)
        half *= 2
    return None


def track_dot(gray: np.ndarray, dot: Dot, options: TrackerOptions) -> DotMeasure | None:
    """The dot in a new image: around the constant-velocity prediction, growing the window on failure."""
    prediction = dot.uv + dot.velocity
    speed = math.hypot(*dot.velocity)
    half = options.window_sizes * 2 * math.sqrt(dot.area / math.pi) + max(options.min_window, speed)
    for _ in range(options.growth_steps + 1):
        m = measure(gray, prediction, half, dot.fg, dot.bg, dot.area, options)
        if m is not None:
            return m
        half *= options.growth
    return None


def distance(a: np.ndarray, b: np.ndarray) -> float:
    """|a − b| of two pixels (np.linalg.norm costs ten times more on two numbers, many times a frame)."""
    dx, dy = float(a[0] - b[0]), float(a[1] - b[1])
    return math.sqrt(dx * dx + dy * dy)


def detect_blobs(
    gray: np.ndarray, options: TrackerOptions = TrackerOptions(), max_blobs: int = 40
) -> list[DotMeasure]:
    """Bright, compact blobs on a darker surround anywhere in the image, most contrasted first.

    Several thresholds are tried (the dots may be the brightest things in the image or not); each
    region is then measured as the tracker measures a dot, and duplicates are merged.
    """
    import cv2

    found: list[DotMeasure] = []
    for level in np.unique(np.percentile(gray, [80, 90, 95, 98, 99.5])):
        n, _, stats, cents = cv2.connectedComponentsWithStats((gray > level).astype(np.uint8), connectivity=8)
        for k in range(1, n):
            x, y, w, h, a = stats[k]
            if a < 6 or a > 0.05 * gray.size:  # the measure tests the shape
                continue
            half = 0.5 * max(w, h) + 3
            patch = gray[max(y - 3, 0) : y + h + 3, max(x - 3, 0) : x + w + 3]
            m = measure(
                gray, cents[k], half, float(patch.max()), float(np.percentile(patch, 10)), None, options
            )
            if m is None or m.fg - m.bg < 40 or m.bg > 0.6 * m.fg:
                continue
            if all(distance(m.uv, o.uv) > 1.5 for o in found):
                found.append(m)
    found.sort(key=lambda m: -(m.fg - m.bg) * math.sqrt(m.area))
    return found[:max_blobs]
