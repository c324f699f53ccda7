"""Auto initialisation: which blob of the first image is which dot of the target, without a click,
from hypotheses over co-visible dots verified by reprojection; a symmetric target is an error."""

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from vservo_cli.core.camera import Camera, pixel_to_normalized, project
from vservo_cli.core.errors import FAILED, VservoError
from vservo_cli.core.names import OK
from vservo_cli.core.target import Target, symmetries
from vservo_cli.vision.dots import TrackerOptions, detect_blobs
from vservo_cli.vision.pose import dementhon, estimate_pose, refine_lm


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
    blobs = detect_blobs(gray, options)
    _refuse_unanswerable(target, len(blobs))
    uv_all = np.array([b.uv for b in blobs])
    area_all = np.array([b.area for b in blobs])
    scored, tried = _scored(target, cam, uv_all, area_all, options, max_hypotheses)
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


def _refuse_unanswerable(target: Target, blobs: int) -> None:
    """A symmetric target, too few blobs or too few dots to check an answer: no guess, an error."""
    turns = symmetries(target)
    if turns:  # the image of pose M and of M composed with a symmetry are the same image
        raise VservoError(
            f"auto init is ambiguous: target {target.name!r} is symmetric ({turns} rigid motions besides the "
            "identity map its dots onto each other), no image can tell its dots apart; give --init FILE",
            FAILED,
        )
    if blobs < 5:
        raise VservoError(f"auto init found {blobs} dot-like blob(s) in the first frame; it needs 5 or more", FAILED)
    if len(target.ids) < 5:
        raise VservoError(
            "auto init needs a target of 5 dots or more to check its answer; give --init FILE", FAILED
        )


def _scored(target: Target, cam: Camera, uv_all, area_all, options: TrackerOptions, max_hypotheses: int):
    """Every hypothesis that survives the affine and size checks, posed and scored: (dots explained
    less misses, RMS, the pairs, the correspondence) each, and how many were tried."""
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
            correspondence = Correspondence(rows, uv_all[cols], final.c_M_o, final.rms_px, tried)
            scored.append((len(rows) - misses, final.rms_px, tuple(sorted(found)), correspondence))
    return scored, tried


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
