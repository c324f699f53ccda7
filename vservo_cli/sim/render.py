"""Synthetic images of a target seen by a camera: each dot the projection of a disc, each tag its print.

The disc's boundary is projected through the full camera model (distortion included) and filled on a
supersampled canvas, which anti-aliases the ellipse. Each dot sits on a black backing disc, as on the
paper's target; the scene around may carry a smooth texture. Blur, illumination change and noise
come after, and under water the medium's attenuation, veil, forward blur, lamp and marine snow
before them (`sim/water.py`). The truth comes with the image: the projected disc centres and the centroid of each
rendered ellipse (the two differ under perspective, which is what a blob tracker measures). A tag's
print is traced pixel by pixel onto its plane; its truth is its four corners' projections.
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from vservo_cli.core.camera import Camera, pixel_to_normalized, project
from vservo_cli.core.housing import Housing, rays
from vservo_cli.core.target import APRILTAG3_FAMILIES, Tag, Target, visible
from vservo_cli.sim.water import Water, through_water
from vservo_cli.vision import apriltag3
from vservo_cli.vision.calibration import Board

_SHIFT = 4  # fractional bits of cv2.fillPoly's vertices


@dataclass(frozen=True)
class RenderOptions:
    """How an image looks; grey levels in 0..255, distances in pixels."""

    supersample: int = 4
    scene: float = 110.0  # grey level of the world behind the target
    texture: float = 0.0  # amplitude of a smooth random texture on the scene
    texture_seed: int = 0  # the scene's texture: one scene, whatever the frame's noise
    dot: float = 235.0
    backing: float = 20.0  # grey level of the black disc around each dot
    backing_radius: float = 2.6  # in dot radii
    blur: float = 0.0  # Gaussian σ
    noise: float = 0.0  # Gaussian σ of the grey levels
    gain: float = 1.0  # illumination change: I ← gain·I + offset
    offset: float = 0.0
    vertices: int = 96
    seed: int = 0
    water: Water | None = None  # under water: the medium between the scene and the port
    frame: int = 0  # the frame's number in its sequence (the marine snow drifts with it)


@dataclass(frozen=True)
class Rendered:
    """An image and its truth per dot; rows of hidden or out-of-image dots hold NaN."""

    image: np.ndarray
    centres: np.ndarray  # (N,2) projections of the disc centres
    centroids: np.ndarray  # (N,2) centroids of the rendered ellipses
    areas: np.ndarray  # (N,) areas of the ellipses, px²
    visible: np.ndarray  # (N,) facing the camera and wholly inside the image


@lru_cache(maxsize=4)
def _unit_circle(n: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.cos(a)[:, None], np.sin(a)[:, None]


def _disc_outlines(centres: np.ndarray, normals: np.ndarray, radii: np.ndarray, n: int) -> np.ndarray:
    """n points on each circle of the given centres, normals and radii: (m, n, 3)."""
    away = np.where(np.abs(normals[:, :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    e1 = np.cross(normals, away)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(normals, e1)
    cos, sin = _unit_circle(n)
    return centres[:, None] + radii[:, None, None] * (cos * e1[:, None] + sin * e2[:, None])


def _polygon_centroids(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Area centroids (m, 2) and areas (m,) of m closed polygons (m, n, 2) (shoelace formula)."""
    x, y = p[..., 0], p[..., 1]
    xn, yn = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    cross = x * yn - xn * y
    area = cross.sum(axis=1) / 2.0
    sums = np.stack([((x + xn) * cross).sum(axis=1), ((y + yn) * cross).sum(axis=1)], axis=1)
    return sums / (6.0 * area)[:, None], np.abs(area)


@lru_cache(maxsize=4)
def _texture(shape: tuple[int, int], seed: int) -> np.ndarray:
    """The scene's smooth texture in -1..1 (read-only: shared by every frame of the scene)."""
    import cv2

    rng = np.random.default_rng(seed)
    coarse = rng.uniform(-1.0, 1.0, (max(shape[0] // 24, 2), max(shape[1] // 24, 2))).astype(np.float32)
    texture = cv2.resize(coarse, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)
    texture.flags.writeable = False
    return texture


@lru_cache(maxsize=4)
def _backdrop(shape: tuple[int, int], scene: float, supersample: int, texture: float,
              seed: int) -> tuple[np.ndarray, np.ndarray | None]:  # fmt: skip
    """The scene without the target (the grey level ``scene`` as the area resampling of a plain
    block of it gives it, and ``texture`` times the texture of ``seed``), and that texture alone (None
    when there is none): read-only, shared by every frame."""
    import cv2

    block = np.full((supersample, supersample), scene, np.float32)
    level = float(cv2.resize(block, (1, 1), interpolation=cv2.INTER_AREA)[0, 0])
    scaled = texture * _texture(shape, seed) if texture else None
    image = scaled + np.float32(level) if scaled is not None else np.full(shape, level, np.float32)
    for a in (image, scaled):
        if a is not None:
            a.flags.writeable = False
    return image, scaled


def _patch(polygons: list[np.ndarray], W: int, H: int, margin: int = 2) -> tuple[int, int, int, int]:
    """The pixels (x0, y0, x1, y1), x1 and y1 excluded, that the polygons may touch, in the image."""
    if not polygons:
        return 0, 0, 0, 0
    p = np.concatenate(polygons)
    lo, hi = np.floor(p.min(axis=0)) - margin, np.ceil(p.max(axis=0)) + margin + 1
    x0, y0 = (int(min(max(v, 0), n)) for v, n in zip(lo, (W, H), strict=True))
    x1, y1 = (int(min(max(v, 0), n)) for v, n in zip(hi, (W, H), strict=True))
    return x0, y0, max(x1, x0), max(y1, y0)


def render(
    target: Target, cam: Camera, c_M_o: np.ndarray, options: RenderOptions = RenderOptions()
) -> Rendered:
    """The camera's image of the target at pose c_M_o, and where each dot truly is."""
    if not (cam.width > 0 and cam.height > 0):
        raise ValueError("rendering needs the camera's image size")
    outlines, centres, centroids, areas, inside = _outlines(target, cam, c_M_o, options)
    image = _scene(outlines, cam.width, cam.height, options)
    near = [back for back, _ in outlines]  # the target's own pixels: its backings, its tags' prints
    for k, tag in enumerate(target.tags):
        rows = target.tag_rows(k)
        drawn = _draw_tag(image, tag, cam, c_M_o, options)
        if drawn is not None:
            centres[rows] = centroids[rows] = drawn[0]
            areas[rows] = 0.0
            inside[rows] = True
            near.append(drawn[1])
    if options.water is not None:
        image = through_water(image, options.water, float(np.linalg.norm(c_M_o[:3, 3])), _coverage(near, image.shape),
                              options.frame)  # fmt: skip
    centres[~inside] = np.nan
    centroids[~inside] = np.nan
    return Rendered(_as_shot(image, options), centres, centroids, areas, inside)


def _as_shot(image: np.ndarray, options: RenderOptions) -> np.ndarray:
    """The camera's 8-bit image of a rendered scene: ``options``' blur, illumination change and noise."""
    import cv2

    if options.blur > 0:
        image = cv2.GaussianBlur(image, (0, 0), options.blur)
    if (options.gain, options.offset) != (1.0, 0.0):  # two passes over the image, for nothing when 1 and 0
        image = options.gain * image + options.offset
    if options.noise > 0:
        return _with_noise(image, options.noise, options.seed)
    image = np.rint(image)  # not in place: without the illumination change, image is the caller's
    np.clip(image, 0, 255, out=image)
    return image.astype(np.uint8)


def _with_noise(image: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    """The 8-bit image of ``image`` plus Gaussian noise of σ ``sigma`` grey levels, independent per
    pixel: OpenCV's normal generator (seeded from ``seed`` through NumPy's SeedSequence, as its seed
    is a C int) draws float32 normals, and one pass adds them, rounds half to even and saturates to
    0..255 — a third of the cost of NumPy's float64 draw and passes, which were most of a frame's."""
    import cv2

    noise = np.empty(image.shape, np.float32)
    cv2.setRNGSeed(int(np.random.SeedSequence(seed).generate_state(1)[0] >> 1))  # this thread's generator
    cv2.randn(noise, 0.0, float(sigma))
    return cv2.add(image, noise, dtype=cv2.CV_8U)


@lru_cache(maxsize=64)
def _print(family: str, tag_id: int) -> tuple[np.ndarray, int]:
    """A tag as printed, one element a cell, in a white margin of one cell (row 0 at the top, as
    printed), and how many cells its ``size`` spans: OpenCV's bit pattern and its black square, or
    AprilTag 3's layout (`vision.apriltag3`) and its white square inside the black ring."""
    if family in APRILTAG3_FAMILIES:
        square, span = apriltag3.cells(family, tag_id), apriltag3.layout(family).width_at_border
    else:
        import cv2

        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, f"DICT_{family}"))
        span = dictionary.markerSize + 2
        square = cv2.aruco.generateImageMarker(dictionary, tag_id, span, borderBits=1)
    printed = np.pad(square, 1, constant_values=255)
    printed.flags.writeable = False
    return printed, span


def _draw_tag(image: np.ndarray, tag: Tag, cam: Camera, c_M_o: np.ndarray, options: RenderOptions):
    """Draw ``tag`` into ``image`` (float, in place) when it faces the camera and lies wholly in the
    image with its margin: on a canvas of ``supersample``² sub-pixels, each sub-pixel takes the
    level of the print where its ray meets the tag's plane — a homography under a pinhole, the rays
    undistorted first otherwise — or the scene's where it misses; the canvas is then averaged down
    (anti-aliasing). Its four corners' pixels and its print's outline, or None when it is not drawn."""
    import cv2

    printed, span = _print(tag.family, tag.id)
    cell = tag.size / span
    half = cell * printed.shape[0] / 2  # the printed square's half side, margin included
    c_M_t = c_M_o @ tag.o_M_t
    R, t = c_M_t[:3, :3], c_M_t[:3, 3]
    margin = np.array([[-1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, -1.0, 0.0]]) * half
    c_margin = margin @ R.T + t
    if R[:, 2] @ -t <= 0 or np.any(c_margin[:, 2] <= 0):  # facing away, or behind the camera
        return None
    outline = project(cam, c_margin)
    if np.any(outline < 0) or np.any(outline > [cam.width - 1, cam.height - 1]):
        return None
    f = options.supersample
    x0, y0 = np.floor(outline.min(axis=0)).astype(int)
    x1, y1 = np.ceil(outline.max(axis=0)).astype(int) + 1
    size = ((x1 - x0) * f, (y1 - y0) * f)
    # sub-pixel (j, i) of the canvas is at pixel (x0 + (j − (f−1)/2)/f, y0 + …); normalised, then on
    # the tag's plane (the inverse of [r1 r2 t]), then in the print's cells (OpenCV's pixel centres)
    to_pixel = np.array([[1 / f, 0, x0 - (f - 1) / (2 * f)], [0, 1 / f, y0 - (f - 1) / (2 * f)], [0, 0, 1]])
    to_normalised = np.array([[1 / cam.px, 0, -cam.u0 / cam.px], [0, 1 / cam.py, -cam.v0 / cam.py], [0, 0, 1]])
    to_plane = np.linalg.inv(np.column_stack([R[:, 0], R[:, 1], t]))
    to_cell = np.array([[1 / cell, 0, half / cell - 0.5], [0, -1 / cell, half / cell - 0.5], [0, 0, 1]])
    MISS = 128  # neither 0 nor 255: a sub-pixel whose ray misses the print
    if cam.model == "pinhole" and cam.housing is None:
        lookup = to_cell @ to_plane @ to_normalised @ to_pixel
        sampled = cv2.warpPerspective(printed, lookup, size, flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                                      borderMode=cv2.BORDER_CONSTANT, borderValue=MISS)  # fmt: skip
    else:  # each ray from where it leaves the port (the camera centre in air) to the tag's plane
        js, is_ = np.meshgrid(np.arange(size[0], dtype=float), np.arange(size[1], dtype=float))
        uv = np.stack([js.ravel(), is_.ravel(), np.ones(js.size)]).T @ to_pixel[:2].T
        on_tag, _ = _on_plane(cam, uv, c_M_t)
        cells_at = (np.c_[on_tag, np.ones(len(on_tag))] @ to_cell[:2].T).astype(np.float32)
        maps = cells_at.reshape(size[1], size[0], 2)
        sampled = cv2.remap(printed, maps[..., 0], maps[..., 1], cv2.INTER_NEAREST,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=MISS)  # fmt: skip
    patch = image[y0:y1, x0:x1]
    canvas = cv2.resize(patch, size, interpolation=cv2.INTER_NEAREST)  # the scene under each sub-pixel
    canvas[sampled == 0] = options.backing
    canvas[sampled == 255] = options.dot
    image[y0:y1, x0:x1] = cv2.resize(canvas, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    return project(cam, tag.corners() @ c_M_o[:3, :3].T + c_M_o[:3, 3]), outline


def _coverage(polygons: list[np.ndarray], shape: tuple[int, int]) -> np.ndarray:
    """How much of each pixel the polygons cover, 0 to 1 (anti-aliased edges)."""
    import cv2

    mask = np.zeros(shape, np.uint8)
    for p in polygons:
        cv2.fillPoly(mask, [np.round(p * (1 << _SHIFT)).astype(np.int32)], 255, lineType=cv2.LINE_AA, shift=_SHIFT)
    return mask.astype(np.float32) / 255


def _outlines(target: Target, cam: Camera, c_M_o: np.ndarray, options: RenderOptions):
    """Each dot facing the camera and in front of it: the pixel outlines of its backing and its disc,
    and its projected centre, the true centroid and area of its image, whether it is all inside."""
    W, H = cam.width, cam.height
    R, t = c_M_o[:3, :3], c_M_o[:3, 3]
    n = len(target.ids)
    centres, centroids = np.full((n, 2), np.nan), np.full((n, 2), np.nan)
    areas, inside = np.full(n, np.nan), np.zeros(n, dtype=bool)
    dots = np.flatnonzero(visible(target, c_M_o)[: target.n_dots])  # the dots; tags after
    c_centre, c_normal = target.xyz[dots] @ R.T + t, target.normal[dots] @ R.T
    radius = target.radius[dots]
    both = _disc_outlines(np.tile(c_centre, (2, 1)), np.tile(c_normal, (2, 1)),
                          np.concatenate([radius, options.backing_radius * radius]), options.vertices)  # fmt: skip
    disc, back = both[: len(dots)], both[len(dots) :]  # one call for the discs and their backings
    front = (back[..., 2] > 0).all(axis=1)
    dots, disc, back, c_centre = dots[front], disc[front], back[front], c_centre[front]
    m, v = len(dots), options.vertices
    uv = project(cam, np.concatenate([disc.reshape(-1, 3), back.reshape(-1, 3), c_centre]))  # one call: behind a
    disc_uv, back_uv = uv[: m * v].reshape(m, v, 2), uv[m * v : 2 * m * v].reshape(m, v, 2)  # port, one solve
    centres[dots] = uv[2 * m * v :]
    outlines = list(zip(back_uv, disc_uv, strict=True))
    centroids[dots], areas[dots] = _polygon_centroids(disc_uv)
    inside[dots] = np.all((disc_uv >= 0) & (disc_uv <= [W - 1, H - 1]), axis=(1, 2))
    return outlines, centres, centroids, areas, inside


def _scene(outlines: list, W: int, H: int, options: RenderOptions) -> np.ndarray:
    """The noise-free float image: the backings and discs filled, supersampled, and resampled.

    Supersampled only where the discs are: the rest of the image is the scene, which for a plain
    scene is the level the area resampling of a block of it gives (it works block by block, so the
    pixels are the ones a whole supersampled canvas gives). A texture is smooth over ~24 px: it is
    drawn at the image's resolution, and upsampled under the discs only.
    """
    import cv2

    f = options.supersample
    x0, y0, x1, y1 = _patch([back for back, _ in outlines], W, H)
    canvas = np.full(((y1 - y0) * f, (x1 - x0) * f), options.scene, np.float32)
    backdrop, texture = _backdrop((H, W), options.scene, f, options.texture, options.texture_seed)
    if texture is not None and x1 > x0 and y1 > y0:
        canvas += cv2.resize(texture[y0:y1, x0:x1], ((x1 - x0) * f, (y1 - y0) * f))
    shift = np.array([x0 * f, y0 * f], dtype=np.int64) << _SHIFT
    for level, k in ((options.backing, 0), (options.dot, 1)):
        if not outlines:
            continue
        every = np.stack([outline[k] for outline in outlines])  # the vertices of them all at once
        for pts in (np.round((f * every + (f - 1) / 2) * (1 << _SHIFT)).astype(np.int64) - shift).astype(np.int32):
            cv2.fillPoly(canvas, [pts], float(level), lineType=cv2.LINE_8, shift=_SHIFT)
    if (x0, y0, x1, y1) == (0, 0, W, H):
        return cv2.resize(canvas, (W, H), interpolation=cv2.INTER_AREA)
    image = backdrop.copy()
    if x1 > x0 and y1 > y0:
        image[y0:y1, x0:x1] = cv2.resize(canvas, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    return image


def render_board(
    board: Board, cam: Camera, c_M_b: np.ndarray, options: RenderOptions = RenderOptions()
) -> np.ndarray:
    """The camera's 8-bit image of a chessboard at pose c_M_b, traced pixel by pixel: each of a
    pixel's ``supersample``² sub-pixels takes black or white by the parity of the square its ray
    (through the housing, if any) meets on the board's plane — the inner corners are
    `Board.object_points`, a white margin of one square around the squares — or the scene's grey
    level where it misses; the mean of the sub-pixels anti-aliases the edges, then ``options``'
    blur, illumination change and noise."""
    import cv2

    if board.pattern != "chessboard":
        raise ValueError(f"only a chessboard is rendered, not {board.pattern}")
    f, W, H = options.supersample, cam.width, cam.height
    image = np.empty((H, W), np.float32)
    for top in range(0, H, _BAND):  # a band of rows at a time: a whole image's sub-pixel rays are 0.1 GB a coordinate
        rows = min(_BAND, H - top)
        js, is_ = np.meshgrid((np.arange(W * f) - (f - 1) / 2) / f, top + (np.arange(rows * f) - (f - 1) / 2) / f)
        canvas = _board_levels(board, cam, c_M_b, np.c_[js.ravel(), is_.ravel()], options).reshape(rows * f, W * f)
        image[top : top + rows] = cv2.resize(canvas.astype(np.float32), (W, rows), interpolation=cv2.INTER_AREA)
    return _as_shot(image, options)


_BAND = 60


def _board_levels(board: Board, cam: Camera, c_M_b: np.ndarray, uv: np.ndarray, options: RenderOptions) -> np.ndarray:
    """The grey level the ray of each pixel position uv (N,2) meets: a square's, the margin's or the scene's."""
    on_board, depth = _on_plane(cam, uv, c_M_b)
    x, y = np.floor(on_board / board.spacing).T  # the square
    printed = (depth > 0) & (x >= -2) & (x <= board.cols) & (y >= -2) & (y <= board.rows)
    dark = (x >= -1) & (x < board.cols) & (y >= -1) & (y < board.rows) & ((x + y) % 2 == 0)
    return np.where(printed, np.where(dark, options.backing, options.dot), options.scene)


def _on_plane(cam: Camera, uv: np.ndarray, c_M_p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the rays of pixel positions uv (N,2) — from where each leaves the port (the camera centre
    in air), distortion undone — meet the plane z = 0 of the frame c_M_p: (x, y) in that frame (N,2),
    and how far along the ray (N; negative behind the camera)."""
    origin, direction = rays(cam.housing or Housing(), pixel_to_normalized(cam, uv))
    R, t = c_M_p[:3, :3], c_M_p[:3, 3]
    depth = ((t - origin) @ R[:, 2]) / (direction @ R[:, 2])
    return (origin + depth[:, None] * direction - t) @ R[:, :2], depth
