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

REACH = 2.5  # px each side of a side's first guess where its edge is looked for, at most
CELL_REACH = 0.8  # of a cell: the search stays within the black border and the white margin
MIN_REACH = 1.0  # px: a tag smaller than that is not refined any better by looking closer
STEPS = 41  # samples across an edge
SAMPLES = 16  # points along each side where its edge is located
PASSES = 2  # fits of the four lines, each from the last one's corners
MOVE_MAX = REACH  # px a corner may move from the detector's: no further than its edges were looked for
MARGIN = 0.5  # the previous frame's tags' box widened by this fraction of its size each side


@functools.lru_cache(maxsize=16)
def _detector(family: str, near: bool = False):
    """OpenCV's detector of ``family``; ``near``: for the region where the tags were, thresholded
    at two window sizes (3 and 13 px) instead of three (3, 13, 23: the largest is for tags far
    bigger than a region's), which halves its time; the whole image keeps OpenCV's defaults."""
    import cv2

    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, f"DICT_{family}"))
    parameters = cv2.aruco.DetectorParameters()
    if near:
        parameters.adaptiveThreshWinSizeMax = 13
    return cv2.aruco.ArucoDetector(dictionary, parameters)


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
    cells = {}
    for family in dict.fromkeys(t.family for t in target.tags):
        detector = _detector(family, near=roi is not None)
        corners, ids, _ = detector.detectMarkers(window)
        for quad, tag_id in zip(corners, [] if ids is None else ids.ravel(), strict=True):
            if int(tag_id) not in wanted:
                unknown += 1
                continue
            found.setdefault(int(tag_id), []).append(np.asarray(quad, dtype=float).reshape(4, 2) + np.array([x0, y0]))
            cells[int(tag_id)] = detector.getDictionary().markerSize + 2
    repeated = tuple(sorted(i for i, quads in found.items() if len(quads) > 1))
    single = [i for i, quads in found.items() if len(quads) == 1]
    if not single:
        return Detection({}, unknown, repeated)
    first = np.array([found[i][0] for i in single])
    refined = refine_corners(image, first, np.array([cells[i] for i in single]))
    moved = np.abs(refined - first).max(axis=(1, 2))
    # a fit that went further than the detector's own error is off on another edge (a tag seen
    # nearly edge-on, its cells a pixel wide): the tag is left out of that frame
    return Detection({i: q for i, q, m in zip(single, refined, moved, strict=True) if m <= MOVE_MAX}, unknown, repeated)


def refine_corners(image: np.ndarray, quads: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The corners of tags' black squares (T,4,2) to sub-pixel: each side's edge located along its
    normal at the half-way grey level at `SAMPLES` points, a line fitted through them (weighted by
    the edge's contrast), each corner the intersection of its two sides' lines; `PASSES` times, all
    tags' sides sampled at once. The levels either side are read within the black border and the
    white margin, each one cell wide: a tag's search reaches `CELL_REACH` of its cell (``cells``
    across its black square), at most `REACH` px."""
    import cv2

    unit = np.linspace(-1.0, 1.0, STEPS)
    at = np.linspace(0.12, 0.88, SAMPLES)  # along each side, clear of the corners
    quads = np.asarray(quads, dtype=float)
    side = np.linalg.norm(quads - np.roll(quads, -1, axis=1), axis=2).mean(axis=1)
    reach = np.clip(CELL_REACH * side / np.asarray(cells, dtype=float), MIN_REACH, REACH)  # (T,)
    # the part of the image the samples can reach, in float: sampled with the crop's origin
    origin = np.maximum(np.floor(quads.reshape(-1, 2).min(axis=0) - 2 * REACH), 0).astype(int)
    end = np.minimum(np.ceil(quads.reshape(-1, 2).max(axis=0) + 2 * REACH) + 1, image.shape[1::-1]).astype(int)
    grey = image[origin[1] : end[1], origin[0] : end[0]].astype(np.float32)
    quads = quads - origin
    for _ in range(PASSES):
        a, b = quads, np.roll(quads, -1, axis=1)  # (T,4,2): side k from corner k to k+1
        along = (b - a) / np.linalg.norm(b - a, axis=2, keepdims=True)
        normal = np.stack([-along[..., 1], along[..., 0]], axis=2)
        outwards = np.einsum("tkj,tkj->tk", normal, (a + b) / 2 - quads.mean(axis=1, keepdims=True)) > 0
        normal = np.where(outwards[..., None], normal, -normal)  # from the black square to the white border
        base = a[:, :, None, :] + at[:, None] * (b - a)[:, :, None, :]  # (T,4,M,2)
        steps = unit * reach[:, None]  # (T,S): across each tag's edges
        points = base[:, :, :, None, :] + steps[:, None, None, :, None] * normal[:, :, None, None, :]  # (T,4,M,S,2)
        flat = points.reshape(-1, STEPS, 2).astype(np.float32)
        profile = cv2.remap(grey, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        dark, light = profile[:, :4].mean(axis=1), profile[:, -4:].mean(axis=1)
        half = (dark + light) / 2
        above = profile >= half[:, None]
        first = np.clip(np.argmax(above, axis=1), 1, STEPS - 1)  # the first sample past half-way
        rows = np.arange(len(first))
        lo, hi = profile[rows, first - 1], profile[rows, first]
        step = np.repeat(steps, 4 * SAMPLES, axis=0)  # each profile's own samples
        offset = step[rows, first - 1] + (step[:, 1] - step[:, 0]) * (half - lo) / np.where(hi > lo, hi - lo, 1)
        contrast = (light - dark).reshape(base.shape[:3])
        weight = np.where(contrast > 0.3 * np.median(contrast, axis=2, keepdims=True), contrast, 0.0)
        edge = base + offset.reshape(base.shape[:3])[..., None] * normal[:, :, None, :]
        n, c = _lines(edge, weight)
        # corner k is where side k-1 (from corner k-1) meets side k
        n0, c0 = np.roll(n, 1, axis=1), np.roll(c, 1, axis=1)
        det = n0[..., 0] * n[..., 1] - n0[..., 1] * n[..., 0]
        quads = np.stack([(c0 * n[..., 1] - c * n0[..., 1]) / det, (n0[..., 0] * c - n[..., 0] * c0) / det], axis=2)
    return quads + origin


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


class TagTracker:
    """Follows a target's tags frame to frame: `step` gives each feature's pixel, area and status,
    `tracked` where its tag was found, `lost` otherwise; it counts the detections of ids not in the
    target and keeps the ids seen twice in a frame (left out there)."""

    def __init__(self, target: Target):
        self.target = target
        self.order = {tag.id: k for k, tag in enumerate(target.tags)}
        self.first = len(target.ids) - 4 * len(target.tags)  # the dots' rows come first
        self.unknown, self.repeated, self.roi = 0, set(), None

    def step(self, image: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, list[str]]:
        n = len(self.target.ids)
        uv, area, status = np.full((n, 2), np.nan), np.zeros(n), [LOST] * n
        if image is None:
            return uv, area, status
        found = detect_tags(image, self.target, self.roi)
        if self.roi is not None and len(found.corners) < len(self.order):
            found = detect_tags(image, self.target)  # a tag missing: the whole image
        self.unknown += found.unknown
        self.repeated |= set(found.repeated)
        for tag_id, quad in found.corners.items():
            rows = slice(self.first + 4 * self.order[tag_id], self.first + 4 * self.order[tag_id] + 4)
            uv[rows] = quad
            (ax, ay), (bx, by) = quad[2] - quad[0], quad[3] - quad[1]
            area[rows] = 0.5 * abs(ax * by - ay * bx)  # half the diagonals' cross product
            status[rows] = [TRACKED] * 4
        self.roi = _around(found.corners.values(), image.shape) if found.corners else None
        return uv, area, status

    def warn(self) -> None:
        """What was left out, in one warning each."""
        name = self.target.name
        if self.unknown:
            warnings.warn(f"{self.unknown} detections of tags not in target {name!r} ignored", VservoWarning,
                          stacklevel=3)  # fmt: skip
        if self.repeated:
            warnings.warn(f"tag {', '.join(map(str, sorted(self.repeated)))} of target {name!r} seen twice in a "
                          "frame: left out there (two prints of one id cannot be told apart)", VservoWarning,
                          stacklevel=3)  # fmt: skip


def track_tags(frames: Iterable, target: Target) -> Iterator[FrameTracks]:
    """Each frame's tag corners, in the target's feature order (`TagTracker`); an undecodable frame
    loses them all. What was left out is said at the end."""
    tracker = TagTracker(target)
    for f in frames:
        uv, area, status = tracker.step(f.image)
        yield FrameTracks(f.index, f.stamp_ns, uv, area, tuple(status), None, f.image, f.frame_id)
    tracker.warn()


def _around(quads: Iterable[np.ndarray], shape: tuple[int, ...]) -> tuple[int, int, int, int]:
    """The box holding ``quads``, widened by `MARGIN` of its size each side, within the image."""
    points = np.vstack(list(quads))
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = MARGIN * (hi - lo) + 8
    x0, y0 = np.maximum(np.floor(lo - pad), 0).astype(int)
    x1, y1 = np.minimum(np.ceil(hi + pad), [shape[1], shape[0]]).astype(int)
    return int(x0), int(y0), int(x1), int(y1)
