"""Printed tags (AprilTag, ArUco) found and followed: OpenCV's ArucoDetector (for AprilTag 3's own
families, the AprilTag library: `vision.apriltag3`) finds each tag and its id, each side of its
square (the black square; AprilTag 3's white square inside its black ring) is then fitted as a line
through its edge to sub-pixel (the edge where the grey level crosses half-way between the square and
the ring around it, as a blurred step's edge lies), and the corners are the lines' intersections. The search is restricted to where the tags
were in the previous frame, and widened to the whole image when one is missing.
"""

import functools
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from vservo_cli import kernels
from vservo_cli.core.camera import pixel_to_normalized
from vservo_cli.core.errors import VservoWarning
from vservo_cli.core.names import LOST, TRACKED
from vservo_cli.core.target import APRILTAG3_FAMILIES, Target
from vservo_cli.vision import apriltag3
from vservo_cli.vision.tracking import FrameTracks

REACH = 2.5  # px each side of a side's first guess where its edge is looked for, at most
CELL_REACH = 0.8  # of a cell: the search stays within the black border and the white margin
MIN_REACH = 1.0  # px: a tag smaller than that is not refined any better by looking closer
AMBIGUOUS = 2.0  # a tag's second pose fitting within this factor of the first's error: not told apart
SETTLED_PX = 0.1  # px: a second pose fitting better than this is not told apart either
MOVE_MAX = REACH  # px a corner may move from the detector's: no further than its edges were looked for
MARGIN = 0.25  # the previous frame's tags' box widened by this fraction of its size each side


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


def _detect(image: np.ndarray, family: str, near: bool) -> list[tuple[int, np.ndarray]]:
    """Each tag of ``family`` in ``image``: its id and its corners (4, 2), OpenCV's order, by
    OpenCV's detector or, for AprilTag 3's own families, the AprilTag library's."""
    if family in APRILTAG3_FAMILIES:
        return apriltag3.detect(image, family)
    corners, ids, _ = _detector(family, near).detectMarkers(image)
    return [(int(i), np.asarray(q, dtype=float).reshape(4, 2)) for q, i in zip(corners, [] if ids is None else ids.ravel(), strict=True)]


@functools.lru_cache(maxsize=32)
def _span(family: str) -> int:
    """How many cells the detected square spans: its edges are refined within one cell each side."""
    if family in APRILTAG3_FAMILIES:
        return apriltag3.layout(family).width_at_border
    return _detector(family).getDictionary().markerSize + 2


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
    found: dict[int, list[np.ndarray]] = {}
    unknown = 0
    cells, light = {}, {}
    for family in dict.fromkeys(t.family for t in target.tags):
        wanted = {t.id for t in target.tags if t.family == family}  # an id of another family is not the tag
        for tag_id, quad in _detect(window, family, near=roi is not None):
            if tag_id not in wanted:
                unknown += 1
                continue
            found.setdefault(tag_id, []).append(quad + np.array([x0, y0]))
            cells[tag_id] = _span(family)
            light[tag_id] = family in APRILTAG3_FAMILIES
    repeated = tuple(sorted(i for i, quads in found.items() if len(quads) > 1))
    single = [i for i, quads in found.items() if len(quads) == 1]
    if not single:
        return Detection({}, unknown, repeated)
    first = np.array([found[i][0] for i in single])
    refined = refine_corners(image, first, np.array([cells[i] for i in single]), np.array([light[i] for i in single]))
    moved = np.abs(refined - first).max(axis=(1, 2))
    # a fit that went further than the detector's own error is off on another edge (a tag seen
    # nearly edge-on, its cells a pixel wide): the tag is left out of that frame
    return Detection({i: q for i, q, m in zip(single, refined, moved, strict=True) if m <= MOVE_MAX}, unknown, repeated)


def refine_corners(image: np.ndarray, quads: np.ndarray, cells: np.ndarray, light: np.ndarray | None = None) -> np.ndarray:
    """The corners of tags' squares (T,4,2) to sub-pixel (`kernels.refine_quads`: each side fitted
    as a line through its edge, the corners the lines' intersections). The levels either side are
    read within the ring inside the edge and the one outside it, each one cell wide: a tag's search
    reaches `CELL_REACH` of its cell (``cells`` across its square), at most `REACH` px; the part of
    the image it can reach is handed over, not the whole image. The kernel reads a dark square in a
    light ring: a tag whose square is light inside a dark ring (``light``, AprilTag 3's) is read in
    the image's negative, where the half-way edge is the same."""
    quads = np.asarray(quads, dtype=float)
    side = np.linalg.norm(quads - quads[:, [1, 2, 3, 0]], axis=2).mean(axis=1)
    reach = np.clip(CELL_REACH * side / np.asarray(cells, dtype=float), MIN_REACH, REACH)
    light = np.zeros(len(quads), dtype=bool) if light is None else np.asarray(light, dtype=bool)
    out = np.empty_like(quads)
    for negative in (False, True):
        rows = light == negative
        if rows.any():
            out[rows] = _refine(image, quads[rows], reach[rows], negative)
    return out


def _refine(image: np.ndarray, quads: np.ndarray, reach: np.ndarray, negative: bool) -> np.ndarray:
    origin = np.maximum(np.floor(quads.reshape(-1, 2).min(axis=0) - 2 * REACH), 0).astype(int)
    end = np.minimum(np.ceil(quads.reshape(-1, 2).max(axis=0) + 2 * REACH) + 1, image.shape[1::-1]).astype(int)
    crop = image[origin[1] : end[1], origin[0] : end[0]]
    crop = np.ascontiguousarray(255 - crop if negative else crop)
    return kernels.refine_quads(crop, quads - origin, reach) + origin


class TagTracker:
    """Follows a target's tags frame to frame: `step` gives each feature's pixel, area and status,
    `tracked` where its tag was found, `lost` otherwise; it counts the detections of ids not in the
    target and keeps the ids seen twice in a frame (left out there)."""

    def __init__(self, target: Target):
        self.target = target
        self.order = {tag.id: k for k, tag in enumerate(target.tags)}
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
            rows = self.target.tag_rows(self.order[tag_id])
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


def ambiguous(o_P: np.ndarray, uv: np.ndarray, cam) -> bool:
    """Whether one tag's four corners fit its two poses alike: a flat square has two, mirror images
    about the line of sight (IPPE gives both), and when the second's reprojection error is within
    `AMBIGUOUS` times the first's, or under `SETTLED_PX` (what the corners' own error hides), the
    image alone does not say which holds — a previous frame's pose must."""
    import cv2

    if len(o_P) != 4:
        return False
    xy = pixel_to_normalized(cam, uv)
    n, _, _, errors = cv2.solvePnPGeneric(o_P, xy, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE)
    first, second = np.ravel(errors) * (cam.px + cam.py) / 2  # normalised → pixels
    return n == 2 and second < max(AMBIGUOUS * first, SETTLED_PX)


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
