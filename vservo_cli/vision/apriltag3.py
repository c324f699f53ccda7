"""AprilTag 3's families (tagStandard41h12, tagStandard52h13, tagCircle21h7, tagCircle49h12,
tagCustom48h12), which OpenCV's ArUco module does not have: their prints, laid out from the AprilTag 3
library's own code tables, and the library's detector, both through `pupil-apriltags`.

These families put the border inside the data: from the outside in, a ring of data cells, a black
ring, a white ring, then the inner data. The square the detector finds — and a tag's ``size`` — is
the white ring's outer edge, ``width_at_border`` cells across (the library's ``tagsize``), where the
black square's outer edge is for the older families. The circle families and tagCustom48h12 leave
some cells unused (the corners of the circles, the hole in tagCustom48h12's middle): printed as
paper, which the decoder does not read.
"""

import ctypes
import functools
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vservo_cli.core.errors import VservoError
from vservo_cli.core.target import APRILTAG3_FAMILIES

# vservo's names (`core.target.APRILTAG3_FAMILIES`) → the AprilTag library's
NAMES = dict(zip(APRILTAG3_FAMILIES, ("tagStandard41h12", "tagStandard52h13", "tagCircle21h7", "tagCircle49h12", "tagCustom48h12"), strict=True))
PAPER, BLACK, WHITE = 255, 0, 255  # an unused cell is the paper's
CORRECTED_BITS = 1


class _Family(ctypes.Structure):
    """apriltag_family_t (apriltag.h), as far as its name."""

    _fields_ = [
        ("ncodes", ctypes.c_uint32),
        ("codes", ctypes.POINTER(ctypes.c_uint64)),
        ("width_at_border", ctypes.c_int),
        ("total_width", ctypes.c_int),
        ("reversed_border", ctypes.c_bool),
        ("nbits", ctypes.c_uint32),
        ("bit_x", ctypes.POINTER(ctypes.c_int32)),
        ("bit_y", ctypes.POINTER(ctypes.c_int32)),
        ("h", ctypes.c_int32),
        ("name", ctypes.c_char_p),
    ]


class _Settings(ctypes.Structure):
    """The first fields of apriltag_detector_t: what a caller sets."""

    _fields_ = [
        ("nthreads", ctypes.c_int),
        ("quad_decimate", ctypes.c_float),
        ("quad_sigma", ctypes.c_float),
        ("refine_edges", ctypes.c_int),
        ("decode_sharpening", ctypes.c_double),
        ("debug", ctypes.c_int),
    ]


class _Image(ctypes.Structure):
    _fields_ = [("width", ctypes.c_int32), ("height", ctypes.c_int32), ("stride", ctypes.c_int32),
                ("buf", ctypes.POINTER(ctypes.c_uint8))]  # fmt: skip


class _Array(ctypes.Structure):
    _fields_ = [("el_sz", ctypes.c_size_t), ("size", ctypes.c_int), ("alloc", ctypes.c_int), ("data", ctypes.c_void_p)]


class _Detection(ctypes.Structure):
    _fields_ = [
        ("family", ctypes.POINTER(_Family)),
        ("id", ctypes.c_int),
        ("hamming", ctypes.c_int),
        ("decision_margin", ctypes.c_float),
        ("H", ctypes.c_void_p),
        ("c", ctypes.c_double * 2),
        ("p", (ctypes.c_double * 2) * 4),
    ]


@functools.lru_cache(maxsize=1)
def _library() -> ctypes.CDLL:
    """The AprilTag 3 library `pupil-apriltags` ships, its functions typed."""
    import pupil_apriltags

    pattern = {"darwin": "libapriltag*.dylib", "win32": "*apriltag*.dll"}.get(sys.platform, "libapriltag*.so*")
    here = Path(pupil_apriltags.__file__).parent
    found = sorted(p for p in here.rglob(pattern) if p.is_file())
    if not found:
        raise VservoError(f"pupil-apriltags has no AprilTag library in {here} (pip install pupil-apriltags)")
    lib = ctypes.CDLL(str(found[0]))
    lib.apriltag_detector_create.restype = ctypes.POINTER(_Settings)
    lib.apriltag_detector_add_family_bits.argtypes = [ctypes.POINTER(_Settings), ctypes.POINTER(_Family), ctypes.c_int]
    lib.apriltag_detector_detect.restype = ctypes.POINTER(_Array)
    lib.apriltag_detector_detect.argtypes = [ctypes.POINTER(_Settings), ctypes.POINTER(_Image)]
    lib.apriltag_detections_destroy.argtypes = [ctypes.POINTER(_Array)]
    lib.image_u8_create.restype = ctypes.POINTER(_Image)
    lib.image_u8_destroy.argtypes = [ctypes.POINTER(_Image)]
    for name in NAMES.values():
        getattr(lib, f"{name}_create").restype = ctypes.POINTER(_Family)
    return lib


@functools.lru_cache(maxsize=8)
def _family(family: str):
    """The library's tables of ``family``, made once for the process (they are never changed)."""
    return getattr(_library(), f"{NAMES[family]}_create")()


@dataclass(frozen=True)
class Layout:
    """A family's geometry and codes: ``codes`` (ncodes,), each data bit's cell ``bit_xy`` (nbits, 2:
    column, row, from the white ring's corner), the tag ``total_width`` cells across, its detected
    square ``width_at_border``."""

    name: str
    codes: np.ndarray
    bit_xy: np.ndarray
    total_width: int
    width_at_border: int


@functools.lru_cache(maxsize=8)
def detector(family: str):
    """The library's detector of ``family``: one thread, full resolution, its edges refined (the
    corners are refined again by `vision.tags`), one bit corrected — two, the library's usual, would
    build decoding tables of 4 to 7 GB for the 48- to 52-bit families."""
    lib = _library()
    td = lib.apriltag_detector_create()
    lib.apriltag_detector_add_family_bits(td, _family(family), CORRECTED_BITS)
    td.contents.nthreads, td.contents.quad_decimate, td.contents.refine_edges = 1, 1.0, 1
    return td


@functools.lru_cache(maxsize=8)
def layout(family: str) -> Layout:
    """The family's tables, read from the library (the detector's own, so prints and decoding agree)."""
    fam = _family(family).contents
    n = fam.nbits
    codes = np.ctypeslib.as_array(fam.codes, shape=(fam.ncodes,)).copy()
    bit_xy = np.column_stack([np.ctypeslib.as_array(fam.bit_x, shape=(n,)), np.ctypeslib.as_array(fam.bit_y, shape=(n,))])
    if not fam.reversed_border:
        raise ValueError(f"{family}: the border is not inside the data")  # the older families are OpenCV's
    return Layout(NAMES[family], codes, bit_xy.astype(int), fam.total_width, fam.width_at_border)


def cells(family: str, tag_id: int) -> np.ndarray:
    """Tag ``tag_id`` as printed, one element a cell (total_width²; row 0 at the top, as the
    library's images): each data bit white where the code has it (the first bit the code's highest),
    the black ring, the white ring, the unused cells paper."""
    lay = layout(family)
    if not 0 <= tag_id < len(lay.codes):
        raise ValueError(f"{family}: no tag {tag_id} (ids 0..{len(lay.codes) - 1})")
    tw, start = lay.total_width, (lay.total_width - lay.width_at_border) // 2
    out = np.full((tw, tw), PAPER, np.uint8)
    for offset, level in ((start - 1, BLACK), (start, WHITE)):  # the rings: black outside the white
        n = tw - 2 * offset
        ring = out[offset : offset + n, offset : offset + n]
        ring[[0, -1], :] = level
        ring[:, [0, -1]] = level
    code = int(lay.codes[tag_id])
    n = len(lay.bit_xy)
    bits = np.array([(code >> (n - 1 - i)) & 1 for i in range(n)], dtype=bool)
    x, y = (lay.bit_xy + start).T
    out[y, x] = np.where(bits, WHITE, BLACK)
    return out


def detect(image: np.ndarray, family: str) -> list[tuple[int, np.ndarray]]:
    """Each tag of ``family`` the library finds in ``image`` (8-bit grey): its id and its four
    corners (4, 2) in OpenCV's order (top-left, top-right, bottom-right, bottom-left as printed) and
    pixel convention (the library puts a pixel's centre at +0.5)."""
    lib = _library()
    height, width = image.shape
    frame = lib.image_u8_create(width, height)
    try:
        stride = frame.contents.stride
        buffer = np.ctypeslib.as_array(frame.contents.buf, shape=(height, stride))
        buffer[:, :width] = image
        found = lib.apriltag_detector_detect(detector(family), frame)
    finally:
        lib.image_u8_destroy(frame)
    try:
        array = found.contents
        pointers = (ctypes.POINTER(_Detection) * array.size).from_address(array.data) if array.size else []
        out = []
        for pointer in pointers:
            d = pointer.contents
            corners = np.array(d.p, dtype=float)
            # the library's corners go round the other way from OpenCV's, from the print's bottom-left
            out.append((int(d.id), corners[[3, 2, 1, 0]] - 0.5))
    finally:
        lib.apriltag_detections_destroy(found)
    return out
