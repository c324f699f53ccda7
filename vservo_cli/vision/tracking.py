"""Dot tracking (section 3.1): each white dot on black followed by its centre of gravity.

Per dot, the tracker searches a window around the predicted position, thresholds it half-way between
the dot's grey level and its surround's (both adapted frame to frame), takes the connected region
nearest the prediction, checks it against the previous one (area, shape) and measures its centroid
from the grey-level moments. A failed check grows the window. With a camera the tracker is
model-based: the pose from the tracked dots predicts every model dot; dots facing away or leaving the
image are ``hidden``, lost dots get ``predicted`` positions, and a blob found near a prediction is
verified and ``reacquired``; a blob grown beyond the dot's usual size for the model (a dot merged with
marine snow) is not taken for the dot: it is ``predicted`` until the blob is its own again.
"""

import itertools
import math
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np

from vservo_cli.core.camera import Camera, project
from vservo_cli.core.errors import FAILED, VservoError, VservoWarning
from vservo_cli.core.names import HIDDEN, LOST, MEASURED, OK, PREDICTED, REACQUIRED, TRACKED, UNTRACKED
from vservo_cli.core.stamps import Stamped
from vservo_cli.core.target import Target, seen_at
from vservo_cli.vision.autoinit import find_correspondence
from vservo_cli.vision.dots import Dot, DotMeasure, TrackerOptions, distance, measure, start_dot, track_dot
from vservo_cli.vision.pose import estimate_pose

# a driver's imports (docs/python-api.md): the statuses and the first frame's correspondence with the tracker
__all__ = ["HIDDEN", "LOST", "MEASURED", "PREDICTED", "REACQUIRED", "TRACKED", "UNTRACKED", "DotTracker",
           "FrameTracks", "default_camera", "find_correspondence", "lost_for_good", "track_sequence"]  # fmt: skip


@dataclass(frozen=True)
class FrameTracks(Stamped):
    """One frame's result: per target dot (target order), its pixel (NaN when unknown), area, status."""

    frame: int
    stamp_ns: int
    uv: np.ndarray
    area: np.ndarray
    status: tuple[str, ...]
    c_M_o: np.ndarray | None = None
    image: np.ndarray | None = field(default=None, repr=False)  # the frame tracked (None: undecodable)
    frame_id: str = ""  # the camera's, as the source's message names it

    def rows(self, ids) -> list[list]:
        """tracks.csv's rows of this frame (dots followed only)."""
        return [
            [self.frame, self.t, self.stamp_ns, dot, self.uv[k, 0], self.uv[k, 1], self.area[k], s]
            for k, (dot, s) in enumerate(zip(ids, self.status, strict=True))
            if s != UNTRACKED
        ]


def lost_for_good(results: Iterable[FrameTracks]) -> int | None:
    """The frame from which no dot was measured any more (None when the last frame has one)."""
    last_seen, final = None, None
    for r in results:
        final = r.frame
        if any(s in MEASURED for s in r.status):
            last_seen = r.frame
    if final is None or last_seen == final:
        return None
    return 0 if last_seen is None else last_seen + 1


def _one_dot_per_blob(found: dict, expected: dict[int, np.ndarray]) -> None:
    """Two dots found on one blob (within 1 px of each other; ``found`` maps rows to anything with
    a ``uv``): the blob stays with the dot expected nearer to it, the other row is removed."""
    for a, b in itertools.combinations(sorted(found), 2):
        if a in found and b in found and distance(found[a].uv, found[b].uv) < 1.0:
            da = distance(found[a].uv, expected[a])
            db = distance(found[b].uv, expected[b])
            del found[a if da > db else b]


_SWELLING_SMOOTHING = 0.2  # each measured frame's weight in a dot's smoothed area ratio


class DotTracker:
    """Tracks the dots of a target through a sequence; with a camera, model-based."""

    def __init__(self, target: Target, cam: Camera | None = None, options: TrackerOptions = TrackerOptions()):
        self.target, self.cam, self.options = target, cam, options
        self.dots: dict[int, Dot] = {}  # target row → state, for the dots being followed
        self.c_M_o: np.ndarray | None = None
        self.areas: np.ndarray | None = None  # the dots' expected image areas at c_M_o
        self.swelling: dict[int, float] = {}  # target row → its area over the model's, smoothed (`_swollen`)
        self.refused: dict[int, int] = {}  # target row → how many blobs in a row `_swollen` refused

    def start(self, gray: np.ndarray, rows: np.ndarray, uv: np.ndarray) -> None:
        """Initialise from the first frame's positions of some dots (rows of the target). Two clicks
        that found one blob (a dot seen nearly edge-on beside a neighbour) keep it for the click
        nearer to it; the other dot is not followed from this frame."""
        clicked = {}
        for row, p in zip(rows, uv, strict=True):
            dot = start_dot(gray, p, self.options)
            if dot is None:
                raise VservoError(
                    f"no dot found near ({p[0]:.1f}, {p[1]:.1f}) for dot {self.target.ids[row]}", FAILED
                )
            self.dots[int(row)], clicked[int(row)] = dot, np.asarray(p, float)
        _one_dot_per_blob(self.dots, clicked)

    def step(self, gray: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Track one frame; returns per target row the pixel, the area and the status."""
        n = len(self.target.ids)
        uv, area, status = np.full((n, 2), np.nan), np.full(n, np.nan), [LOST] * n
        if gray is None:  # an undecodable frame: every dot is lost for it, predictions carry on
            for row, dot in self.dots.items():
                dot.status = LOST
                uv[row] = dot.uv
            self.c_M_o = None
            return uv, area, status
        found: dict[int, DotMeasure] = {}
        for row, dot in self.dots.items():
            if dot.status in (TRACKED, REACQUIRED, LOST) or self.cam is None:
                m = track_dot(gray, dot, self.options)
                if m is not None:
                    found[row] = m
        self._drop_shared_blobs(found)
        if self.cam is None:
            return self._finish_image_only(found, uv, area, status)
        return self._finish_model_based(gray, found, uv, area, status)

    def _drop_shared_blobs(self, found: dict[int, DotMeasure]) -> None:
        """Two dots on one blob: the one that had to move farther from its prediction loses it."""
        _one_dot_per_blob(found, {r: self.dots[r].uv + self.dots[r].velocity for r in found})

    def _update(self, row: int, m: DotMeasure, status: str) -> None:
        dot = self.dots.get(row)
        if dot is None or dot.status not in MEASURED:
            self.dots[row] = Dot(m.uv, m.area, m.fg, m.bg, np.zeros(2), status)
        else:
            self.dots[row] = Dot(m.uv, m.area, m.fg, m.bg, m.uv - dot.uv, status)

    def _finish_image_only(self, found, uv, area, status):
        for row, dot in self.dots.items():
            if row in found:
                self._update(row, found[row], TRACKED if dot.status in MEASURED else REACQUIRED)
                uv[row], area[row], status[row] = found[row].uv, found[row].area, self.dots[row].status
            else:
                dot.status, dot.velocity = LOST, np.zeros(2)
                uv[row] = dot.uv
        return uv, area, status

    def _finish_model_based(self, gray, found, uv, area, status):
        opts, target, cam = self.options, self.target, self.cam
        swollen: set[int] = set()
        if self.c_M_o is not None:  # at the last pose's areas: a swollen blob is kept out of this pose too
            prior = self.areas
            swollen = {r for r, m in found.items() if self._swollen(r, m.area, prior[r])}
            for r in swollen:
                del found[r]
        rows = np.array(sorted(found), dtype=int)
        pose = None
        if len(rows) >= 4:
            pts = np.array([found[r].uv for r in rows])
            r = estimate_pose(
                target.xyz[rows],
                pts,
                cam,
                previous=self.c_M_o,
                robust=len(rows) >= 5,
                robust_threshold_px=opts.gate,
            )
            if r.status == OK:
                pose = r.c_M_o
                if r.dropped is not None:  # a blob that fits nowhere in the model is not the dot
                    del found[int(rows[r.dropped])]
        self.c_M_o = pose
        if pose is None:
            return self._finish_image_only(found, uv, area, status)
        c_P, c_n = target.xyz @ pose[:3, :3].T + pose[:3, 3], target.normal @ pose[:3, :3].T
        predicted = project(cam, c_P)
        cos = seen_at(c_P, c_n)
        facing = (cos > opts.min_facing) & (c_P[:, 2] > 0)
        measurable = (cos > opts.min_measured_facing) & (c_P[:, 2] > 0)
        inside = np.all(
            (predicted >= opts.margin)
            & (predicted <= [cam.width - 1 - opts.margin, cam.height - 1 - opts.margin]),
            axis=1,
        )
        size = self.areas = self._expected_areas(c_P, np.abs(cos))
        for row in range(len(target.ids)):
            m = found.get(row)
            consistent = m is not None and distance(m.uv, predicted[row]) <= opts.gate + 0.5 * math.sqrt(
                m.area
            )
            if consistent and inside[row] and measurable[row]:  # where the model puts it, if not edge-on
                self._update(row, m, TRACKED if self.dots[row].status in MEASURED else REACQUIRED)
                self._follow_swelling(row, m.area, size[row])
                uv[row], area[row], status[row] = m.uv, m.area, self.dots[row].status
                continue
            if not (facing[row] and inside[row]):
                status[row] = HIDDEN
                uv[row] = predicted[row] if facing[row] else np.nan
                self.dots.pop(row, None)
                self.swelling.pop(row, None)
                self.refused.pop(row, None)
                continue
            # not measured, or not where the model puts it: look for the dot at its prediction
            m = None if row in swollen else self._reacquire(gray, predicted[row], size[row], found)
            if m is not None and not self._swollen(row, m.area, size[row]):
                self._update(row, m, REACQUIRED)
                self._follow_swelling(row, m.area, size[row])
                uv[row], area[row], status[row] = m.uv, m.area, REACQUIRED
            else:
                dot = self.dots.get(row)
                fg, bg = (dot.fg, dot.bg) if dot else self._levels()
                self.dots[row] = Dot(predicted[row], size[row], fg, bg, np.zeros(2), PREDICTED)
                uv[row], status[row] = predicted[row], PREDICTED
        return uv, area, status

    def _swollen(self, row: int, area: float, expected: float) -> bool:
        """Whether a blob of ``area`` is more than the dot ``row`` alone (a refusal, counted): its area
        over the model's expected one grown past ``max_swelling`` times that dot's own smoothed ratio —
        a dot merged with a blob beside it (marine snow drifting by), its centroid pulled off. Each
        dot's own ratio holds what the model gets wrong of it (a believed camera's scale under water,
        the blur, its angle); refused more than ``swelling_frames`` times running, the dot itself has
        changed: its ratio starts again from the blob."""
        ratio = self.swelling.get(row)
        if ratio is None or expected <= 0 or area <= self.options.max_swelling * ratio * expected:
            return False
        self.refused[row] = self.refused.get(row, 0) + 1
        if self.refused[row] > self.options.swelling_frames:  # no particle stays that long: the dot has changed
            del self.swelling[row], self.refused[row]
            return False
        return True

    def _follow_swelling(self, row: int, area: float, expected: float) -> None:
        """The dot's ratio of measured to expected area, smoothed over the frames it was measured in."""
        self.refused.pop(row, None)
        if expected > 0:
            ratio = self.swelling.get(row)
            q = area / expected
            self.swelling[row] = q if ratio is None else ratio + _SWELLING_SMOOTHING * (q - ratio)

    def _levels(self) -> tuple[float, float]:
        measured = [d for d in self.dots.values() if d.status in MEASURED]
        if not measured:
            return 230.0, 30.0
        return float(np.median([d.fg for d in measured])), float(np.median([d.bg for d in measured]))

    def _expected_areas(self, c_P: np.ndarray, cos: np.ndarray) -> np.ndarray:
        """Image areas of the dots at c_P (the camera frame): π r² f² / Z² times the cosine they are
        seen at."""
        return np.pi * (self.target.radius * self.cam.px / c_P[:, 2]) ** 2 * cos

    def _reacquire(self, gray, prediction, expected_area, found) -> DotMeasure | None:
        fg, bg = self._levels()
        half = self.options.gate + 2 * math.sqrt(expected_area / math.pi)
        m = measure(gray, prediction, half, fg, bg, expected_area, replace(self.options, area_ratio=3.0))
        if m is None or m.area < self.options.min_reacquire_area:
            return None
        if distance(m.uv, prediction) > self.options.gate + 0.5 * math.sqrt(m.area):
            return None
        if any(distance(m.uv, other.uv) < 1.0 for other in found.values()):
            return None  # that blob is another dot's
        return m


def default_camera(gray: np.ndarray) -> Camera:
    """A guess when none is given: focal length of one image width, principal point at the centre."""
    h, w = gray.shape
    return Camera(float(w), float(w), (w - 1) / 2, (h - 1) / 2, w, h)


def track_sequence(
    frames: Iterable,
    target: Target,
    cam: Camera | None = None,
    init: tuple[np.ndarray, np.ndarray] | None = None,
    options: TrackerOptions = TrackerOptions(),
) -> Iterator[FrameTracks]:
    """Track a sequence of `Frame`s, starting from ``init`` (dot ids and their pixels in the first
    frame) or, without it, from `find_correspondence` on the first frame.

    Without a camera the tracker follows only the dots it started with; the others are ``untracked``.
    """
    tracker = None
    for f in frames:
        if tracker is None:
            if f.image is None:
                raise VservoError(f"{f.name}: the first frame cannot be decoded ({f.error})")
            h, w = f.image.shape[:2]
            if cam is not None and cam.width and (cam.width, cam.height) != (w, h):
                raise VservoError(
                    f"{f.name}: the image is {w} x {h} pixels, the camera file's {cam.width} x {cam.height}"
                    " (a calibration of another camera or resolution)"
                )
            if init is None:
                found = find_correspondence(f.image, target, cam or default_camera(f.image), options)
                rows, uv = found.rows, found.uv
            else:
                if len(init[0]) < 4:
                    raise VservoError(f"--init gives {len(init[0])} dots; at least 4 are needed")
                rows, uv = target.index(init[0]), np.asarray(init[1], dtype=float)
            tracker = DotTracker(target, cam, options)
            tracker.start(f.image, rows, uv)
        if f.image is None:
            warnings.warn(f"{f.name}: {f.error}; its dots are lost", VservoWarning, stacklevel=2)
        uv_f, area, status = tracker.step(f.image)
        if cam is None:
            status = [s if row in tracker.dots else UNTRACKED for row, s in enumerate(status)]
        yield FrameTracks(f.index, f.stamp_ns, uv_f, area, tuple(status), tracker.c_M_o, f.image, f.frame_id)
