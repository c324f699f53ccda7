"""The target: white dots on the end-effector, their centres, radii and normals in the target frame o,
and printed fiducials (AprilTag, ArUco), each of whose four corners is a point of the target."""

import functools
import itertools
from dataclasses import dataclass

import numpy as np

from vservo_cli.core.errors import VservoError

# A tag's corners in its own frame, in the order OpenCV's ArucoDetector gives them (top-left,
# top-right, bottom-right, bottom-left as printed), per unit of side: OpenCV's ArUco frame, the origin
# at the black square's centre, x right and y up as printed, z out of the face. ViSP's
# (vpDetectorAprilTag's) tag frame is this one turned by π about z.
TAG_CORNERS = np.array([[-0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.5, -0.5, 0.0], [-0.5, -0.5, 0.0]])


# The families: those OpenCV's cv2.aruco detects, by its dictionaries' names less DICT_, and AprilTag 3's
# (`vision.apriltag3`), whose border is inside the data
APRILTAG3_FAMILIES = tuple(f"APRILTAG_{f}" for f in ("STANDARD41H12", "STANDARD52H13", "CIRCLE21H7", "CIRCLE49H12", "CUSTOM48H12"))
TAG_FAMILIES = (
    *(f"APRILTAG_{f}" for f in ("16H5", "25H9", "36H10", "36H11")),
    *APRILTAG3_FAMILIES,
    *(f"{n}X{n}_{m}" for n in (4, 5, 6, 7) for m in (50, 100, 250, 1000)),
    "ARUCO_ORIGINAL",
    "ARUCO_MIP_36H12",
)


def family_name(text: str) -> str:
    """A family as `TAG_FAMILIES` names it, from any usual spelling (36h11, tag36h11,
    DICT_APRILTAG_36h11, 4x4_50, aruco_original); an unknown one is a ValueError listing them."""
    name = text.strip().upper().removeprefix("DICT_").removeprefix("APRILTAG_").removeprefix("TAG")
    name = f"APRILTAG_{name}" if f"APRILTAG_{name}" in TAG_FAMILIES else name
    if name not in TAG_FAMILIES:
        raise ValueError(f"unknown tag family {text!r} (one of {', '.join(TAG_FAMILIES)})")
    return name


def corner_id(tag: int, k: int) -> int:
    """The feature id of corner ``k`` (0..3, `TAG_CORNERS`' order) of tag ``tag`` in the tables."""
    return 4 * tag + k


@dataclass(frozen=True, eq=False)
class Tag:
    """A printed tag: its id in ``family`` (`TAG_FAMILIES`' name), its ``size`` (m) and its pose in
    the target frame. The size is the side of the square the detectors find: the black square's for
    OpenCV's families; for AprilTag 3's, whose black ring lies inside a ring of data, the white
    square's within it (what the AprilTag library calls the tag size)."""

    id: int
    family: str
    size: float
    o_M_t: np.ndarray

    def corners(self) -> np.ndarray:
        """The four corners in the target frame (4,3), `TAG_CORNERS`' order."""
        return (self.size * TAG_CORNERS) @ self.o_M_t[:3, :3].T + self.o_M_t[:3, 3]


@dataclass(frozen=True, eq=False)
class Target:
    """Points ``ids`` with centres ``xyz`` (N,3, m), ``radius`` (N, m) and unit ``normal`` (N,3): the
    dots, then each tag's corners (radius 0, the tag's face normal; ids by `corner_id`)."""

    name: str
    ids: tuple[int, ...]
    xyz: np.ndarray
    radius: np.ndarray
    normal: np.ndarray
    tags: tuple[Tag, ...] = ()

    @functools.cached_property
    def discs(self) -> np.ndarray:
        """(N, 7): each point's centre, normal and radius side by side, as the kernels read them."""
        return np.ascontiguousarray(np.column_stack([self.xyz, self.normal, self.radius]), dtype=float)

    @property
    def n_dots(self) -> int:
        """How many of the points are dots: the rows before the first tag's corners."""
        return len(self.ids) - 4 * len(self.tags)

    def tag_rows(self, k: int) -> slice:
        """The rows of the ``k``-th tag's four corners."""
        return slice(self.n_dots + 4 * k, self.n_dots + 4 * k + 4)

    @functools.cached_property
    def _rows(self) -> dict[int, int]:
        return {d: k for k, d in enumerate(self.ids)}

    def index(self, dot_ids) -> np.ndarray:
        """Rows of the dots with these ids; an id not in the target is a VservoError naming it."""
        ids = dot_ids.tolist() if isinstance(dot_ids, np.ndarray) else dot_ids
        try:
            return np.array([self._rows[int(d)] for d in ids], dtype=int)
        except KeyError as e:
            raise VservoError(
                f"dot {e.args[0]} is not in target {self.name!r} (ids {min(self.ids)}..{max(self.ids)})"
            ) from None


def symmetries(target: Target, tol: float = 1e-6) -> int:
    """How many rigid motions other than the identity map the dots onto dots of the same radius,
    normals included: a target with any looks the same from several poses, and which dot is which
    cannot be told from an image of it alone.

    Each motion is found from three non-collinear dots sent onto three others with the same
    distances (Kabsch), then checked on every dot.
    """
    P, n, r = target.xyz, target.normal, target.radius
    a, b, c = _spanning_triple(P, tol)
    if c is None:
        return 0
    found = set()
    for i, j, k in itertools.permutations(range(len(P)), 3):
        if (i, j, k) == (a, b, c) or not np.allclose(r[[i, j, k]], r[[a, b, c]], atol=tol):
            continue
        src, dst = P[[a, b, c]], P[[i, j, k]]
        if not np.allclose(
            np.linalg.norm(src - src[[1, 2, 0]], axis=1),
            np.linalg.norm(dst - dst[[1, 2, 0]], axis=1),
            atol=tol,
        ):
            continue
        R, t = _kabsch(src, dst)
        image, turned = P @ R.T + t, n @ R.T
        perm = []
        for p_img, n_img, rad in zip(image, turned, r, strict=True):
            hit = np.flatnonzero(
                (np.linalg.norm(P - p_img, axis=1) < 1e3 * tol)
                & (np.abs(r - rad) < tol)
                & (np.einsum("ij,j->i", n, n_img) > 1 - 1e-6)
            )
            if len(hit) != 1:
                break
            perm.append(int(hit[0]))
        else:
            found.add(tuple(perm))
    found.discard(tuple(range(len(P))))
    return len(found)


def _spanning_triple(P: np.ndarray, tol: float):
    """Three dots that are not on one line (the first, the farthest from it, the farthest from both)."""
    if len(P) < 3:
        return 0, None, None
    b = int(np.argmax(np.linalg.norm(P - P[0], axis=1)))
    u = (P[b] - P[0]) / max(np.linalg.norm(P[b] - P[0]), tol)
    off = P - P[0]
    c = int(np.argmax(np.linalg.norm(off - np.outer(off @ u, u), axis=1)))
    return 0, b, (c if np.linalg.norm(off[c] - (off[c] @ u) * u) > tol else None)


def _kabsch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation and translation taking ``src`` onto ``dst`` (least squares, proper rotation)."""
    cs, cd = src.mean(0), dst.mean(0)
    U, _, Vt = np.linalg.svd((src - cs).T @ (dst - cd))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, cd - R @ cs


def visible(target: Target, c_M_o: np.ndarray, min_cos: float = 0.0) -> np.ndarray:
    """Dots whose face looks at the camera: the normal points towards the camera centre.

    A dot on a cylinder facing away hides itself (section 3.1); the test is n · (−c_P) / |c_P| > min_cos
    in the camera frame (``min_cos`` > 0 also hides dots seen nearly edge-on).
    """
    R, t = c_M_o[:3, :3], c_M_o[:3, 3]
    c_P = target.xyz @ R.T + t
    return (seen_at(c_P, target.normal @ R.T) > min_cos) & (c_P[:, 2] > 0)


def seen_at(c_P: np.ndarray, c_n: np.ndarray) -> np.ndarray:
    """The cosine each dot is seen at, n · (−c_P) / |c_P| of its centre and normal in the camera
    frame: positive when it faces the camera."""
    return np.einsum("ij,ij->i", c_n, -c_P) / np.linalg.norm(c_P, axis=1)
