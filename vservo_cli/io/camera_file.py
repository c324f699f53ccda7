"""Camera files: ROS camera_info YAML, OpenCV FileStorage YAML/XML and ViSP XML.

The format is detected from the content on reading; on writing it is chosen by the caller.
"""

import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from vservo_cli.core.camera import Camera, fit_visp_distortion
from vservo_cli.core.errors import VservoError, VservoWarning
from vservo_cli.core.files import read_text
from vservo_cli.core.housing import Housing
from vservo_cli.io.atomic import write_text
from vservo_cli.io.images import MAX_SIDE
from vservo_cli.io.schema import HousingModel, housing_of, load_yaml, validate_model

FORMATS = ("ros", "opencv", "visp")
_ROS_MODELS = {5: "plumb_bob", 8: "rational_polynomial"}
FISHEYE_MODELS = ("equidistant", "fisheye")  # ROS's name for the Kannala-Brandt model, and some drivers'
KANNALA_BRANDT = "ProjWithKannalaBrandtDistortion"  # ViSP's


def read_camera(path: str | Path, name: str | None = None) -> Camera:
    """A camera from any of the supported files; exit 2 naming the file if it cannot be read.

    ``name`` picks one camera of a ViSP XML holding several (several and no name is exit 2 listing
    them); the other formats hold one camera, whose name is not checked.
    """
    path = Path(path)
    try:
        text = read_text(path, "camera file")
    except FileNotFoundError:
        raise VservoError(f"{path}: camera file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise VservoError(f"{path}: cannot read camera file ({e})") from None
    head = text.lstrip()
    try:
        if head.startswith("<"):
            root = ET.fromstring(text)
            if root.tag == "opencv_storage":
                return _read_opencv(text, ".xml")
            if root.find("camera") is not None:
                return _read_visp(root, name)
            raise ValueError(f"XML root <{root.tag}> is neither <opencv_storage> nor ViSP's <root><camera>")
        if head.startswith("%YAML") or "!!opencv-matrix" in text:
            return _read_opencv(text, ".yaml")
        return _read_ros(load_yaml(text))
    except VservoError as e:
        raise VservoError(f"{path}: {e}") from None
    except (
        ValueError,
        TypeError,
        KeyError,
        IndexError,
        AttributeError,
        OverflowError,
        yaml.YAMLError,
        ET.ParseError,
    ) as e:
        # a malformed document: a node of the wrong kind (a text where a mapping goes), a bad number
        raise VservoError(f"{path}: not a camera file ({_one_line(e)})") from None


def _one_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return text[0] if text else type(e).__name__


MAX_DISTORTION = 1e3  # a lens's coefficient beyond this is no lens: the undistortion would not converge


def _from_K(K: np.ndarray, dist: np.ndarray, width, height, fisheye: bool = False) -> Camera:
    K = np.asarray(K, dtype=float).reshape(3, 3)
    if not np.isfinite(K).all():
        raise ValueError("the camera matrix holds a NaN or an infinity")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise ValueError(f"focal lengths px = {K[0, 0]:g}, py = {K[1, 1]:g}: both must be positive")
    if abs(K[0, 1]) > 1e-9 * K[0, 0]:
        raise ValueError("camera matrix has a skew term, which vservo's pinhole model does not carry")
    if K[1, 0] or K[2, 0] or K[2, 1] or K[2, 2] != 1:
        raise ValueError(f"the camera matrix's last two rows must be [0 py v0] and [0 0 1], not {K[1:].tolist()}")
    d = tuple(float(x) for x in np.asarray(dist, dtype=float).ravel())
    if not all(abs(x) <= MAX_DISTORTION for x in d):  # NaN fails too
        raise ValueError(f"distortion coefficients {list(d)}: each a finite number within ±{MAX_DISTORTION:g}")
    if not any(d) and not fisheye:
        d = ()
    return Camera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], _side(width, "image_width"), _side(height, "image_height"),
                  dist=d, fisheye=fisheye)  # fmt: skip


def _side(value, key: str) -> int:
    """An image size as a file gives it: a whole number of pixels within what an image may claim
    (0 where the file leaves it out: unknown)."""
    if value is None:
        return 0
    try:
        number = float(value)  # a text of digits too, as XML holds it
    except (TypeError, ValueError):
        number = math.nan
    if not (number.is_integer() and 1 <= number <= MAX_SIDE):
        raise ValueError(f"{key} {value!r}: a whole number of pixels from 1 to {MAX_SIDE}")
    return int(number)


def ros_distortion_trouble(model: object, d) -> str | None:
    """Why a ROS camera_info's distortion cannot be read as it says, or None: a model vservo does not
    carry, or rational_polynomial short of its eight coefficients (read as plumb_bob, the lens would
    be another), or a fisheye without its four."""
    if model not in ("plumb_bob", "rational_polynomial", *FISHEYE_MODELS):
        return f"distortion_model {model!r} is not supported (plumb_bob, rational_polynomial, equidistant)"
    if model == "rational_polynomial" and 0 < len(d) < 8:
        return f"distortion_model rational_polynomial has 8 coefficients (k1 k2 p1 p2 k3 k4 k5 k6), not {len(d)}"
    if model in FISHEYE_MODELS and len(d) != 4:
        return f"distortion_model {model} has 4 coefficients (k1 k2 k3 k4), not {len(d)}"
    return None


def _read_ros(doc: object) -> Camera:
    if not isinstance(doc, dict) or not isinstance(doc.get("camera_matrix"), dict):
        raise ValueError("no camera_matrix with data (ROS camera_info layout)")
    dist = (doc.get("distortion_coefficients") or {}).get("data") or []
    trouble = ros_distortion_trouble(doc.get("distortion_model", "plumb_bob"), dist)
    if trouble:
        raise ValueError(trouble)
    cam = _from_K(
        np.array(doc["camera_matrix"]["data"]),
        np.array(dist),
        doc.get("image_width"),
        doc.get("image_height"),
        doc.get("distortion_model") in FISHEYE_MODELS,
    )
    return _with_housing(cam, doc.get("housing"))


def _with_housing(cam: Camera, block: object) -> Camera:
    """The camera behind the housing a file's ``housing:`` block describes (DESIGN's, a scenario's)."""
    if block is None:
        return cam
    return replace(cam, housing=housing_of(validate_model(HousingModel, block, "housing")))


def housing_block(h: Housing) -> dict:
    """A housing as its ``housing:`` block's keys and values (the flat port's or the dome's, and the
    medium's); a port of several layers has them as ``layers``."""
    glass = ({"layers": [{"thickness": t, "index": n} for t, n in h.layers]} if h.outer_layers
             else {"glass_index": h.glass_index, "thickness": h.thickness})  # fmt: skip
    port = ({"distance": h.distance, "normal": [float(x) for x in h.normal]} if h.kind == "flat"
            else {"radius": h.radius, "offset": [float(x) for x in h.offset]})  # fmt: skip
    return {"kind": h.kind, "medium_index": h.medium_index, **glass, **port}


def _read_opencv(text: str, suffix: str) -> Camera:
    import cv2

    try:
        fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY | _fmt_flag(cv2, suffix))
    except Exception as e:  # cv2 raises SystemError wrapping cv2.error on a parse failure
        cause = e.__cause__ or e
        raise ValueError(_one_line(cause).split("error: ")[-1]) from None
    try:
        K = fs.getNode("camera_matrix")
        if K.empty():
            raise ValueError("no camera_matrix node (OpenCV FileStorage layout)")
        D = fs.getNode("distortion_coefficients")
        dist = np.zeros(0) if D.empty() else D.mat()
        size = [fs.getNode(k) for k in ("image_width", "image_height")]
        w, h = (None if n.empty() else n.real() for n in size)
        fisheye = fs.getNode("fisheye_model")  # as OpenCV's calibration sample writes a cv2.fisheye lens
        fisheye = not fisheye.empty() and bool(fisheye.real())
        K = K.mat()
    except cv2.error as e:  # a matrix node whose data does not fill its rows × cols
        raise ValueError(_one_line(e).split("error: ")[-1]) from None
    if K is None or dist is None:
        raise ValueError("camera_matrix or distortion_coefficients is not a matrix")
    if fisheye and dist.size != 4:
        raise ValueError(f"fisheye_model 1 has 4 distortion coefficients (k1 k2 k3 k4), not {dist.size}")
    return _with_housing(_from_K(K, dist, w, h, fisheye), _opencv_housing(fs.getNode("housing")))


def _opencv_housing(node) -> dict | None:
    """A FileStorage ``housing`` map as the block's keys and values (None where there is none)."""
    if node.empty():
        return None
    if not node.isMap():
        raise ValueError("housing is not a map")
    out = {}
    for key in node.keys():  # noqa: SIM118 (a cv2.FileNode: its keys are a method, not a mapping)
        child = node.getNode(key)
        if child.isString():
            out[key] = child.string()
        elif child.isSeq():
            out[key] = [child.at(i).real() for i in range(child.size())]
        elif child.isReal() or child.isInt():
            out[key] = child.real()
        else:
            out[key] = child.mat().ravel().tolist() if child.mat() is not None else None
    if isinstance(out.get("layers"), list):  # written as thickness, index, thickness, index, …
        v = out["layers"]
        out["layers"] = [{"thickness": t, "index": n} for t, n in zip(v[::2], v[1::2], strict=False)] \
            if len(v) % 2 == 0 else v
    return out


def _fmt_flag(cv2, suffix: str) -> int:
    return cv2.FILE_STORAGE_FORMAT_XML if suffix == ".xml" else cv2.FILE_STORAGE_FORMAT_YAML


def _read_visp(root: ET.Element, name: str | None) -> Camera:
    cameras = root.findall("camera")
    names = [(c.findtext("name") or "").strip() for c in cameras]
    if name is not None:
        if name not in names:
            raise VservoError(f"no camera named {name!r} (cameras: {', '.join(names)})")
        cam = cameras[names.index(name)]
    elif len(cameras) > 1:
        raise VservoError(f"{len(cameras)} cameras ({', '.join(names)}): pick one with --camera-name")
    else:
        cam = cameras[0]
    models = {m.findtext("type", "").strip(): m for m in cam.findall("model")}
    # A ViSP file may hold both calibrations; the one with distortion is the finer model.
    m = models.get(KANNALA_BRANDT) or models.get("perspectiveProjWithDistortion") \
        or models.get("perspectiveProjWithoutDistortion")
    if m is None:
        raise ValueError(f"no perspective projection model in <camera> (found {sorted(models) or 'none'})")

    def num(tag: str, default: float | None = None) -> float:
        text = m.findtext(tag)
        if text is None:
            if default is None:
                raise ValueError(f"model has no <{tag}>")
            return default
        return float(text)

    px, py, u0, v0, kud, kdu = num("px"), num("py"), num("u0"), num("v0"), num("kud", 0.0), num("kdu", 0.0)
    if not (px > 0 and py > 0 and np.isfinite([px, py, u0, v0]).all()):
        raise ValueError(f"px = {px:g}, py = {py:g}, u0 = {u0:g}, v0 = {v0:g}: positive focal lengths, finite centre")
    if not (abs(kud) <= MAX_DISTORTION and abs(kdu) <= MAX_DISTORTION):
        raise ValueError(f"kud = {kud:g}, kdu = {kdu:g}: each a finite number within ±{MAX_DISTORTION:g}")
    width, height = (_side(cam.findtext(k), k) for k in ("image_width", "image_height"))
    if m is models.get(KANNALA_BRANDT):
        k = [num(f"k{i}", 0.0) for i in range(1, 6)]
        if k[4]:
            raise ValueError(f"k5 = {k[4]:g}: vservo's fisheye is the four-coefficient Kannala-Brandt model (k1-k4)")
        if not all(abs(x) <= MAX_DISTORTION for x in k):
            raise ValueError(f"k1-k4 = {k[:4]}: each a finite number within ±{MAX_DISTORTION:g}")
        return Camera(px, py, u0, v0, width, height, dist=tuple(k[:4]), fisheye=True)
    return Camera(px, py, u0, v0, width, height, kud=kud, kdu=kdu)


def write_camera(
    cam: Camera, path: Path, fmt: str = "ros", name: str = "camera", without: Camera | None = None
) -> None:
    """Write ``cam`` atomically in ``fmt`` (ros, opencv, visp; OpenCV picks XML for a .xml path).

    A format that cannot hold the camera's distortion model gets the closest one it can, with a
    warning that says by how much it differs. A ViSP file also holds ``without``, the camera
    calibrated without distortion, as ViSP's calibration writes both models.
    """
    path = Path(path)
    if fmt == "ros":
        text = _ros_text(cam, name)
    elif fmt == "opencv":
        text = _opencv_text(cam, ".xml" if path.suffix.lower() == ".xml" else ".yaml")
    elif fmt == "visp":
        text = _visp_text(cam, name, without)
    else:
        raise VservoError(f"unknown camera file format {fmt!r} (use one of {', '.join(FORMATS)})")
    write_text(path, text)


def _dist_for_ros_opencv(cam: Camera) -> list[float]:
    d = [float(x) for x in cam.opencv_dist()]
    if cam.model == "visp" and cam.kdu:
        warnings.warn(
            "ViSP's kdu has no place in OpenCV's model: kud is kept as k1, and unprojection "
            "will invert it exactly instead",
            VservoWarning,
            stacklevel=3,
        )
    if len(d) == 4 and not cam.fisheye:
        d.append(0.0)
    if len(d) == 12:
        raise VservoError("ROS and OpenCV camera files here hold 5 or 8 distortion coefficients, not 12")
    return d


def _ros_text(cam: Camera, name: str) -> str:
    d = _dist_for_ros_opencv(cam)

    def mat(rows: int, cols: int, data: list[float]) -> str:
        return f"  rows: {rows}\n  cols: {cols}\n  data: [{', '.join(repr(float(x)) for x in data)}]\n"

    K = cam.K.ravel().tolist()
    P = np.hstack([cam.K, np.zeros((3, 1))]).ravel().tolist()
    housing = "" if cam.housing is None else yaml.safe_dump({"housing": housing_block(cam.housing)}, sort_keys=False)
    return (
        f"image_width: {cam.width}\nimage_height: {cam.height}\ncamera_name: {name}\n"
        f"camera_matrix:\n{mat(3, 3, K)}distortion_model: {FISHEYE_MODELS[0] if cam.fisheye else _ROS_MODELS[len(d)]}\n"
        f"distortion_coefficients:\n{mat(1, len(d), d)}"
        f"rectification_matrix:\n{mat(3, 3, np.eye(3).ravel().tolist())}"
        f"projection_matrix:\n{mat(3, 4, P)}{housing}"
    )


def _opencv_text(cam: Camera, suffix: str) -> str:
    import cv2

    fs = cv2.FileStorage(
        "camera" + suffix, cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | _fmt_flag(cv2, suffix)
    )
    fs.write("image_width", int(cam.width))
    fs.write("image_height", int(cam.height))
    fs.write("camera_matrix", cam.K)
    fs.write("distortion_coefficients", np.array(_dist_for_ros_opencv(cam)).reshape(-1, 1))
    if cam.fisheye:
        fs.write("fisheye_model", 1)
    if cam.housing is not None:
        fs.startWriteStruct("housing", cv2.FILE_NODE_MAP)
        for key, value in housing_block(cam.housing).items():
            if key == "layers":  # FileStorage has no list of maps here: the pairs in a row
                value = [x for layer in value for x in (layer["thickness"], layer["index"])]
            fs.write(key, np.array(value).reshape(1, -1) if isinstance(value, list) else value)
        fs.endWriteStruct()
    return fs.releaseAndGetString()


def refuse_housing_in(fmt: str) -> None:
    """A camera with a housing cannot be written in ``fmt`` when it is ViSP's: exit 2 saying which can."""
    if fmt == "visp":
        raise VservoError("ViSP's camera XML has no place for a housing: write --format ros or opencv")


def _visp_text(cam: Camera, name: str, without: Camera | None = None) -> str:
    if cam.housing is not None:
        refuse_housing_in(fmt="visp")
    if cam.model == "opencv":
        cam, err = fit_visp_distortion(cam)
        warnings.warn(
            f"ViSP's model keeps one radial term: kud={cam.kud:.6g}, kdu={cam.kdu:.6g} fitted to the "
            f"OpenCV coefficients, {err:.2f} px apart at worst over the image",
            VservoWarning,
            stacklevel=3,
        )
    root = ET.Element("root")
    c = ET.SubElement(root, "camera")
    ET.SubElement(c, "name").text = name
    ET.SubElement(c, "image_width").text = str(cam.width)
    ET.SubElement(c, "image_height").text = str(cam.height)
    distorted = cam.model in ("visp", "fisheye")
    models = [(without, False)] if without is not None and distorted else []
    for model, with_dist in [*models, (cam, distorted)]:
        m = ET.SubElement(c, "model")
        ET.SubElement(m, "type").text = (
            (KANNALA_BRANDT if cam.fisheye else "perspectiveProjWithDistortion") if with_dist
            else "perspectiveProjWithoutDistortion"
        )  # fmt: skip
        for tag in ("px", "py", "u0", "v0"):
            ET.SubElement(m, tag).text = repr(float(getattr(model, tag)))
        terms = {} if not with_dist else dict(zip(("k1", "k2", "k3", "k4", "k5"), (*cam.dist, 0.0), strict=True)) \
            if cam.fisheye else {"kud": cam.kud, "kdu": cam.kdu}
        for tag, value in terms.items():
            ET.SubElement(m, tag).text = repr(float(value))
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
