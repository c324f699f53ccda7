"""Dot tracking (section 3.1): each white dot on black followed by its centre of gravity.

Per dot, the tracker searches a window around the predicted position, thresholds it half-way between
the dot's grey level and its surround's (both adapted frame to frame), takes the connected region
nearest the prediction, checks it against the previous one (area, shape) and measures its centroid
from the grey-level moments. A failed check grows the window. With a camera the tracker is
model-based: the pose from the tracked dots predicts every model dot; dots facing away or leaving the
image are ``hidden``, lost dots get ``predicted`` positions, and a blob found near a prediction is
verified and ``reacquired``.
"""

import itertools
import math
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np

from vservo_cli import kernels
from vservo_cli.core.camera import Camera, pixel_to_normalized, project
from vservo_cli.core.errors import FAILED, VservoError, VservoWarning
from vservo_cli.core.names import HIDDEN, LOST, MEASURED, OK, PREDICTED, REACQUIRED, TRACKED, UNTRACKED
from vservo_cli.core.target import Target, symmetries, visible
from vservo_cli.vision.pose import dementhon, estimate_pose, refine_lm


@dataclass(frozen=True)
class TrackerOptions:
    """Search and check parameters; distances in pixels."""

    min_window: float = 10.0  # smallest half-width of the search window
    window_sizes: float = 0.75  # half-width beyond the motion, in dot diameters
    growth: float = 2.0  # the window grows by this factor when the check fails
    growth_steps: int = 2
    area_ratio: float = 2.5  # accepted change of area from one frame to the next (× or ÷)
    min_fill: float = 0.55  # region area over its bounding box: a dot is an ellipse (π/4)
    gate: float = 4.0  # a measured dot farther than this from the model's prediction is refused
    min_facing: float = 0.25  # cosine under which a dot seen edge-on counts as hidden
    margin: float = 3.0  # a dot this close to the border counts as leaving the image
    min_reacquire_area: float = 10.0  # smaller blobs are too uncertain to be taken for a dot coming back


@dataclass
class Dot:
    """What the tracker knows of one dot."""

    uv: np.ndarray
    area: float
    fg: float  # the dot's grey level
    bg: float  # its surround's
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    status: str = TRACKED


@dataclass(frozen=True)
class DotMeasure:
    uv: np.ndarray
    area: float
    fg: float
    bg: float
    fill: float


@dataclass(frozen=True)
class FrameTracks:
    """One frame's result: per target dot (target order), its pixel (NaN when unknown), area, status."""

    frame: int
    t: float
    uv: np.ndarray
    area: np.ndarray
    status: tuple[str, ...]
    c_M_o: np.ndarray | None = None
    image: np.ndarray | None = field(default=None, repr=False)  # the frame tracked (None: undecodable)

    def rows(self, ids) -> list[list]:
        """tracks.csv's rows of this frame (dots followed only)."""
        return [
            [self.frame, self.t, dot, self.uv[k, 0], self.uv[k, 1], self.area[k], s]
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


def measure(
    gray: np.ndarray,
    centre: np.ndarray,
    half: float,
    fg: float,
    bg: float,
    area: float | None,
    options: TrackerOptions,
) -> DotMeasure | None:
    """The blob nearest ``centre`` in a window of half-width ``half``, or None.

    The threshold lies half-way between the dot's level ``fg`` and its surround's ``bg``; the
    centroid weighs each pixel of the region (grown by one pixel) by how far it rises above ``bg``,
    which keeps the anti-aliased rim in the measure.
    """
    H, W = gray.shape
    x0, y0 = max(int(centre[0] - half), 0), max(int(centre[1] - half), 0)
    x1, y1 = min(int(centre[0] + half) + 2, W), min(int(centre[1] + half) + 2, H)
    if x1 - x0 < 3 or y1 - y0 < 3:
        return None
    win = gray[y0:y1, x0:x1]
    at_border = x0 == 0 or y0 == 0 or x1 == W or y1 == H
    found = kernels.measure(
        win, x0, y0, centre, fg, bg, area, options.area_ratio, options.min_fill, at_border
    )
    return None if found is None else DotMeasure(*found)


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
        if m is not None and _distance(m.uv, uv) < half:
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


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    """|a − b| of two pixels (np.linalg.norm costs ten times more on two numbers, many times a frame)."""
    dx, dy = float(a[0] - b[0]), float(a[1] - b[1])
    return math.sqrt(dx * dx + dy * dy)


def _one_dot_per_blob(found: dict, expected: dict[int, np.ndarray]) -> None:
    """Two dots found on one blob (within 1 px of each other; ``found`` maps rows to anything with
    a ``uv``): the blob stays with the dot expected nearer to it, the other row is removed."""
    for a, b in itertools.combinations(sorted(found), 2):
        if a in found and b in found and _distance(found[a].uv, found[b].uv) < 1.0:
            da = _distance(found[a].uv, expected[a])
            db = _distance(found[b].uv, expected[b])
            del found[a if da > db else b]


class DotTracker:
    """Tracks the dots of a target through a sequence; with a camera, model-based."""

    def __init__(self, target: Target, cam: Camera | None = None, options: TrackerOptions = TrackerOptions()):
        self.target, self.cam, self.options = target, cam, options
        self.dots: dict[int, Dot] = {}  # target row → state, for the dots being followed
        self.c_M_o: np.ndarray | None = None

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
        predicted = project(cam, target.xyz @ pose[:3, :3].T + pose[:3, 3])
        facing = visible(target, pose, opts.min_facing)
        inside = np.all(
            (predicted >= opts.margin)
            & (predicted <= [cam.width - 1 - opts.margin, cam.height - 1 - opts.margin]),
            axis=1,
        )
        size = self._expected_areas(pose)
        for row in range(len(target.ids)):
            m = found.get(row)
            consistent = m is not None and _distance(m.uv, predicted[row]) <= opts.gate + 0.5 * math.sqrt(
                m.area
            )
            if consistent and inside[row]:  # seen where the model puts it, however obliquely
                self._update(row, m, TRACKED if self.dots[row].status in MEASURED else REACQUIRED)
                uv[row], area[row], status[row] = m.uv, m.area, self.dots[row].status
                continue
            if not (facing[row] and inside[row]):
                status[row] = HIDDEN
                uv[row] = predicted[row] if facing[row] else np.nan
                self.dots.pop(row, None)
                continue
            # not measured, or not where the model puts it: look for the dot at its prediction
            m = self._reacquire(gray, predicted[row], size[row], found)
            if m is not None:
                self._update(row, m, REACQUIRED)
                uv[row], area[row], status[row] = m.uv, m.area, REACQUIRED
            else:
                dot = self.dots.get(row)
                fg, bg = (dot.fg, dot.bg) if dot else self._levels()
                self.dots[row] = Dot(predicted[row], size[row], fg, bg, np.zeros(2), PREDICTED)
                uv[row], status[row] = predicted[row], PREDICTED
        return uv, area, status

    def _levels(self) -> tuple[float, float]:
        measured = [d for d in self.dots.values() if d.status in MEASURED]
        if not measured:
            return 230.0, 30.0
        return float(np.median([d.fg for d in measured])), float(np.median([d.bg for d in measured]))

    def _expected_areas(self, c_M_o: np.ndarray) -> np.ndarray:
        """Image areas of the dots at this pose: π r² f² / Z² times the cosine they are seen at."""
        c_P = self.target.xyz @ c_M_o[:3, :3].T + c_M_o[:3, 3]
        c_n = self.target.normal @ c_M_o[:3, :3].T
        cos = np.abs(np.einsum("ij,ij->i", c_n, c_P)) / np.linalg.norm(c_P, axis=1)
        return np.pi * (self.target.radius * self.cam.px / c_P[:, 2]) ** 2 * cos

    def _reacquire(self, gray, prediction, expected_area, found) -> DotMeasure | None:
        fg, bg = self._levels()
        half = self.options.gate + 2 * math.sqrt(expected_area / math.pi)
        m = measure(gray, prediction, half, fg, bg, expected_area, replace(self.options, area_ratio=3.0))
        if m is None or m.area < self.options.min_reacquire_area:
            return None
        if _distance(m.uv, prediction) > self.options.gate + 0.5 * math.sqrt(m.area):
            return None
        if any(_distance(m.uv, other.uv) < 1.0 for other in found.values()):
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
        yield FrameTracks(f.index, f.t, uv_f, area, tuple(status), tracker.c_M_o, f.image)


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
            if a < 6 or a > 0.05 * gray.size or a / (w * h) < options.min_fill:
                continue
            half = 0.5 * max(w, h) + 3
            patch = gray[max(y - 3, 0) : y + h + 3, max(x - 3, 0) : x + w + 3]
            m = measure(
                gray, cents[k], half, float(patch.max()), float(np.percentile(patch, 10)), None, options
            )
            if m is None or m.fg - m.bg < 40 or m.bg > 0.6 * m.fg:
                continue
            if all(_distance(m.uv, o.uv) > 1.5 for o in found):
                found.append(m)
    found.sort(key=lambda m: -(m.fg - m.bg) * math.sqrt(m.area))
    return found[:max_blobs]


@dataclass(frozen=True)
class Correspondence:
    """Auto initialisation's answer: target rows and their pixels, the pose, and how it was checked."""

    rows: np.ndarray
    uv: np.ndarray
    c_M_o: np.ndarray
    rms_px: float
    hypotheses: int


def _covisible_sets(target: Target, min_cos: float = 0.3) -> list[tuple[int, int, int, int]]:
    """4-sets of dots that one camera can see together: all within 70° of their mean normal."""
    out = []
    for combo in itertools.combinations(range(len(target.ids)), 4):
        n = target.normal[list(combo)]
        d = n.sum(axis=0)
        if np.linalg.norm(d) > 0 and np.all(n @ (d / np.linalg.norm(d)) > min_cos):
            out.append(combo)
    return out


def find_correspondence(
    gray: np.ndarray,
    target: Target,
    cam: Camera,
    options: TrackerOptions = TrackerOptions(),
    max_hypotheses: int = 20000,
) -> Correspondence:
    """Which blob is which dot, without help: hypotheses over dot subsets, verified by reprojection.

    Four detected blobs near each other form a base. Every ordered set of four dots that can be seen
    together is a hypothesis; an affine check on the target's tangent plane (orientation included)
    and the dots' relative sizes reject most at once, the rest get a pose (DeMenthon + LM) and are
    scored by how many other dots reproject onto blobs. Two different correspondences explaining the
    image equally well mean the target is symmetric: that is an error, not a guess.
    """
    turns = symmetries(target)
    if turns:  # the image of pose M and of M composed with a symmetry are the same image
        raise VservoError(
            f"auto init is ambiguous: target {target.name!r} is symmetric ({turns} rigid motions besides the "
            "identity map its dots onto each other), no image can tell its dots apart; give --init FILE",
            FAILED,
        )
    blobs = detect_blobs(gray, options)
    if len(blobs) < 5:
        raise VservoError(
            f"auto init found {len(blobs)} dot-like blob(s) in the first frame; it needs 5 or more", FAILED
        )
    if len(target.ids) < 5:
        raise VservoError(
            "auto init needs a target of 5 dots or more to check its answer; give --init FILE", FAILED
        )
    uv_all = np.array([b.uv for b in blobs])
    area_all = np.array([b.area for b in blobs])
    sets = np.array(_covisible_sets(target))
    orders = np.array(list(itertools.permutations(range(4))))
    hyps = sets[:, orders].reshape(-1, 4)  # every ordering of every co-visible set
    tangent = _tangent_coordinates(target, hyps)
    scored: list[tuple[int, float, tuple, Correspondence]] = []
    explained: list[set] = []  # (row, blob) pairs of the correspondences found so far
    tried = 0
    for base in _bases(uv_all, area_all):
        keep = _affine_consistent(tangent, uv_all[base]) & _sizes_consistent(target, hyps, area_all[base])
        for h in hyps[keep]:
            pairs = set(zip(h.tolist(), base.tolist(), strict=True))
            if any(pairs <= e for e in explained):
                continue  # a correspondence already scored contains this hypothesis
            tried += 1
            if tried > max_hypotheses:
                break
            c_M_o = _quick_pose(target.xyz[h], uv_all[base], cam)
            if c_M_o is None:
                continue
            rows, cols, misses = _reprojection_matches(target, cam, c_M_o, uv_all, area_all, options)
            if len(rows) < 5:
                continue
            final = estimate_pose(target.xyz[rows], uv_all[cols], cam, previous=c_M_o)
            if final.status != OK:
                continue
            found = set(zip(rows.tolist(), cols.tolist(), strict=True))
            explained.append(found)
            scored.append(
                (
                    len(rows) - misses,
                    final.rms_px,
                    tuple(sorted(found)),
                    Correspondence(rows, uv_all[cols], final.c_M_o, final.rms_px, tried),
                )
            )
    if not scored:
        raise VservoError(
            f"auto init found no correspondence with target {target.name!r} among {len(blobs)} blobs "
            f"({tried} hypotheses); give --init FILE",
            FAILED,
        )
    scored.sort(key=lambda s: (-s[0], s[1]))
    best = scored[0]
    rivals = [s for s in scored if s[2] != best[2] and s[0] == best[0] and s[1] <= 1.5 * best[1] + 0.2]
    if rivals:
        raise VservoError(
            f"auto init is ambiguous: target {target.name!r} is symmetric in this view ({len(rivals) + 1} "
            f"correspondences fit {best[0]} dots equally well); give --init FILE",
            FAILED,
        )
    return replace(best[3], hypotheses=tried)


def _quick_pose(o_P: np.ndarray, uv: np.ndarray, cam: Camera, max_rms_px: float = 3.0) -> np.ndarray | None:
    """A hypothesis' pose from its four dots: the best POSIT candidate refined by LM, if it fits."""
    xy = pixel_to_normalized(cam, uv)
    with np.errstate(all="ignore"):
        candidates = dementhon(o_P, xy, iterations=4)  # a start for LM is all it must give
        if not candidates:
            return None
        r = refine_lm(o_P, xy, candidates[0], cam.px, cam.py, max_iterations=10)
    return r.c_M_o if math.isfinite(r.cost) and math.sqrt(r.cost / 4) <= max_rms_px else None


def _bases(uv: np.ndarray, area: np.ndarray, count: int = 6) -> Iterator[np.ndarray]:
    """Four blobs close together: each of the largest blobs with its three nearest neighbours."""
    seen = set()
    for anchor in np.argsort(-area)[:count]:
        base = np.argsort(np.linalg.norm(uv - uv[anchor], axis=1))[:4]
        key = tuple(sorted(base.tolist()))
        if key not in seen:
            seen.add(key)
            yield base


def _tangent_coordinates(target: Target, hyps: np.ndarray) -> np.ndarray:
    """(H,4,2) coordinates of each hypothesis' dots on the plane normal to their mean normal, in a
    basis (e1, e2) with e1 × e2 pointing out of the target, towards a camera that sees them."""
    d = target.normal[hyps].sum(axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    helper = np.where(np.abs(d[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    e1 = np.cross(helper, d)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(d, e1)
    P = target.xyz[hyps]
    return np.stack([np.einsum("hkj,hj->hk", P, e1), np.einsum("hkj,hj->hk", P, e2)], axis=2)


def _affine_consistent(tangent: np.ndarray, base_uv: np.ndarray, tolerance: float = 0.2) -> np.ndarray:
    """Hypotheses whose four dots map onto the base's four blobs by one affine map (least squares:
    two checks beyond its six parameters), with the orientation of a surface seen from its front."""
    A = np.concatenate([tangent, np.ones((len(tangent), 4, 1))], axis=2)  # (H,4,3)
    AtA = np.einsum("hki,hkj->hij", A, A)
    ok = np.abs(np.linalg.det(AtA)) > 1e-18
    AtA[~ok] = np.eye(3)  # four collinear dots fix no affine map: rejected below
    coef = np.linalg.solve(AtA, np.einsum("hki,kj->hij", A, base_uv))  # (H,3,2)
    size = np.linalg.norm(base_uv - base_uv.mean(axis=0), axis=1).max()
    err = np.linalg.norm(np.einsum("hki,hij->hkj", A, coef) - base_uv, axis=2).max(axis=1)
    # (u, v) is a left-handed view of (e1, e2) seen from the front: the linear part has det < 0
    det = coef[:, 0, 0] * coef[:, 1, 1] - coef[:, 0, 1] * coef[:, 1, 0]
    return ok & (err < tolerance * size) & (det < 0)


def _sizes_consistent(
    target: Target, hyps: np.ndarray, base_area: np.ndarray, factor: float = 3.5
) -> np.ndarray:
    """Blob areas in the ratios of the dots' areas, within ``factor`` (dots seen obliquely shrink)."""
    r2 = target.radius[hyps] ** 2
    a = np.log(base_area)[None, :] - np.log(r2)
    return (a.max(axis=1) - a.min(axis=1)) < math.log(factor)


def _reprojection_matches(target, cam, c_M_o, uv, area, options) -> tuple[np.ndarray, np.ndarray, int]:
    """Dots the pose puts on a blob of the expected size, within the gate: their rows, the blobs'
    indices, and how many dots it puts in the image where there is no such blob."""
    predicted = project(cam, target.xyz @ c_M_o[:3, :3].T + c_M_o[:3, 3])
    c_P = target.xyz @ c_M_o[:3, :3].T + c_M_o[:3, 3]
    cos = np.einsum("ij,ij->i", target.normal @ c_M_o[:3, :3].T, -c_P) / np.linalg.norm(c_P, axis=1)
    expected = np.pi * (target.radius * cam.px / c_P[:, 2]) ** 2 * np.clip(cos, 0, 1)
    inside = np.all((predicted >= 0) & (predicted <= [cam.width - 1, cam.height - 1]), axis=1)
    rows, cols, misses = [], [], 0
    for row in np.flatnonzero((cos > 0.3) & inside):
        d = np.linalg.norm(uv - predicted[row], axis=1)
        k = int(np.argmin(d))
        if (
            d[k] <= options.gate + 0.3 * math.sqrt(area[k])
            and 0.6 < area[k] / expected[row] < 1.6
            and k not in cols
        ):
            rows.append(int(row))
            cols.append(k)
        else:
            misses += 1
    return np.array(rows, dtype=int), np.array(cols, dtype=int), misses
