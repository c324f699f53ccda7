"""Printed tags (AprilTag, ArUco) found and followed: OpenCV's ArucoDetector finds each tag and its
id, each side of the black square is then fitted as a line through its edge to sub-pixel (the edge
where the grey level crosses half-way between the square and its white border, as a blurred step's
edge lies), and the corners are the lines' intersections. The search is restricted to where the tags
were in the previous frame, and widened to the whole image when one is missing.
"""

import functools
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from vservo_cli.core.errors import VservoWarning
from vservo_cli.core.names import LOST, TRACKED
from vservo_cli.core.target import Target
from vservo_cli.vision.tracking import FrameTracks

REACH = 2.5  # px each side of a side's first guess where its edge is looked for
STEP = 0.125  # px between the samples across an edge
SAMPLES = 16  # points along each side where its edge is located
PASSES = 2  # fits of the four lines, each from the last one's corners
MARGIN = 0.5  # the previous frame's tags' box widened by this fraction of its size each side


@functools.lru_cache(maxsize=16)
def _detector(family: str):
    import cv2

    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, f"DICT_{family}"))
    return cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters())


@dataclass(frozen=True)
class Detection:
    """The tags of one image: {id: corners (4,2) in OpenCV's order} for the target's tags, how many
    detections had an id not in the target, and the ids detected more than once (left out)."""

    corners: dict[int, np.ndarray]
    unknown: int
    repeated: tuple[int, ...]


def detect_tags(image: np.ndarray, target: Target, roi: tuple[int, int, int, int] | None = None) -> Detection:
    """The target's tags in ``image`` (8-bit grey), searched in ``roi`` (x0, y0, x1, y1) or everywhere."""
    x0, y0 = (0, 0) if roi is None else roi[:2]
    window = image if roi is None else image[roi[1] : roi[3], roi[0] : roi[2]]
    wanted = {t.id for t in target.tags}
    found: dict[int, list[np.ndarray]] = {}
    unknown = 0
    for family in dict.fromkeys(t.family for t in target.tags):
        corners, ids, _ = _detector(family).detectMarkers(window)
        for quad, tag_id in zip(corners, [] if ids is None else ids.ravel(), strict=True):
            if int(tag_id) not in wanted:
                unknown += 1
                continue
            found.setdefault(int(tag_id), []).append(np.asarray(quad, dtype=float).reshape(4, 2) + np.array([x0, y0]))
    repeated = tuple(sorted(i for i, quads in found.items() if len(quads) > 1))
    single = [i for i, quads in found.items() if len(quads) == 1]
    refined = refine_corners(image, np.array([found[i][0] for i in single])) if single else []
    return Detection(dict(zip(single, refined, strict=True)), unknown, repeated)


def refine_corners(image: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """The corners of tags' black squares (T,4,2) to sub-pixel: each side's edge located along its
    normal at the half-way grey level at `SAMPLES` points, a line fitted through them (weighted by
    the edge's contrast), each corner the intersection of its two sides' lines; `PASSES` times, all
    tags' sides sampled at once."""
    import cv2

    grey = image if image.dtype == np.float32 else image.astype(np.float32)
    steps = np.arange(-REACH, REACH + 1e-9, STEP)
    at = np.linspace(0.12, 0.88, SAMPLES)  # along each side, clear of the corners
    quads = np.asarray(quads, dtype=float)
    for _ in range(PASSES):
        a, b = quads, np.roll(quads, -1, axis=1)  # (T,4,2): side k from corner k to k+1
        along = (b - a) / np.linalg.norm(b - a, axis=2, keepdims=True)
        normal = np.stack([-along[..., 1], along[..., 0]], axis=2)
        outwards = np.einsum("tkj,tkj->tk", normal, (a + b) / 2 - quads.mean(axis=1, keepdims=True)) > 0
        normal = np.where(outwards[..., None], normal, -normal)  # from the black square to the white border
        base = a[:, :, None, :] + at[:, None] * (b - a)[:, :, None, :]  # (T,4,M,2)
        points = base[:, :, :, None, :] + steps[:, None] * normal[:, :, None, None, :]  # (T,4,M,S,2)
        flat = points.reshape(-1, len(steps), 2).astype(np.float32)
        profile = cv2.remap(grey, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        dark, light = profile[:, :4].mean(axis=1), profile[:, -4:].mean(axis=1)
        half = (dark + light) / 2
        above = profile >= half[:, None]
        first = np.clip(np.argmax(above, axis=1), 1, len(steps) - 1)  # the first sample past half-way
        rows = np.arange(len(first))
        lo, hi = profile[rows, first - 1], profile[rows, first]
        offset = steps[first - 1] + STEP * (half - lo) / np.where(hi > lo, hi - lo, 1)
        contrast = (light - dark).reshape(base.shape[:3])
        weight = np.where(contrast > 0.3 * np.median(contrast, axis=2, keepdims=True), contrast, 0.0)
        edge = base + offset.reshape(base.shape[:3])[..., None] * normal[:, :, None, :]
        n, c = _lines(edge, weight)
        # corner k is where side k-1 (from corner k-1) meets side k
        n0, c0 = np.roll(n, 1, axis=1), np.roll(c, 1, axis=1)
        det = n0[..., 0] * n[..., 1] - n0[..., 1] * n[..., 0]
        quads = np.stack([(c0 * n[..., 1] - c * n0[..., 1]) / det, (n0[..., 0] * c - n[..., 0] * c0) / det], axis=2)
    return quads


def _lines(points: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each side's weighted total-least-squares line n · p = c through its points (T,4,M,2)."""
    w = weight / np.maximum(weight.sum(axis=2, keepdims=True), 1e-12)
    centre = np.einsum("tkm,tkmj->tkj", w, points)
    d = points - centre[:, :, None, :]
    sxx, syy = np.einsum("tkm,tkm->tk", w, d[..., 0] ** 2), np.einsum("tkm,tkm->tk", w, d[..., 1] ** 2)
    sxy = np.einsum("tkm,tkm->tk", w, d[..., 0] * d[..., 1])
    angle = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # the direction of largest spread
    n = np.stack([-np.sin(angle), np.cos(angle)], axis=2)
    return n, np.einsum("tkj,tkj->tk", n, centre)


def track_tags(frames: Iterable, target: Target) -> Iterator[FrameTracks]:
    """Each frame's tag corners, in the target's feature order: `tracked` where its tag was found,
    `lost` otherwise (an undecodable frame loses them all). Detections of ids not in the target
    are ignored and counted, an id seen twice in a frame is left out; each is said in one warning
    at the end."""
    order = {tag.id: k for k, tag in enumerate(target.tags)}
    unknown, repeated, roi = 0, set(), None
    for f in frames:
        uv = np.full((len(target.ids), 2), np.nan)
        area = np.zeros(len(target.ids))
        status = [LOST] * len(target.ids)
        if f.image is not None:
            found = detect_tags(f.image, target, roi)
            if roi is not None and len(found.corners) < len(order):
                found = detect_tags(f.image, target)  # a tag missing: the whole image
            unknown, repeated = unknown + found.unknown, repeated | set(found.repeated)
            first = len(target.ids) - 4 * len(order)  # the dots come first
            for tag_id, quad in found.corners.items():
                rows = slice(first + 4 * order[tag_id], first + 4 * order[tag_id] + 4)
                uv[rows] = quad
                (ax, ay), (bx, by) = quad[2] - quad[0], quad[3] - quad[1]
                area[rows] = 0.5 * abs(ax * by - ay * bx)  # half the diagonals' cross product
                status[rows] = [TRACKED] * 4
            roi = _around(found.corners.values(), f.image.shape) if found.corners else None
        yield FrameTracks(f.index, f.stamp_ns, uv, area, tuple(status), None, f.image, f.frame_id)
    if unknown:
        warnings.warn(f"{unknown} detections of tags not in target {target.name!r} ignored", VservoWarning,
                      stacklevel=2)  # fmt: skip
    if repeated:
        warnings.warn(f"tag {', '.join(map(str, sorted(repeated)))} of target {target.name!r} seen twice in a "
                      "frame: left out there (two prints of one id cannot be told apart)", VservoWarning,
                      stacklevel=2)  # fmt: skip


def _around(quads: Iterable[np.ndarray], shape: tuple[int, ...]) -> tuple[int, int, int, int]:
    """The box holding ``quads``, widened by `MARGIN` of its size each side, within the image."""
    points = np.vstack(list(quads))
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = MARGIN * (hi - lo) + 8
    x0, y0 = np.maximum(np.floor(lo - pad), 0).astype(int)
    x1, y1 = np.minimum(np.ceil(hi + pad), [shape[1], shape[0]]).astype(int)
    return int(x0), int(y0), int(x1), int(y1)
