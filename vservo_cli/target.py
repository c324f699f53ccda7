"""The target: white dots on the end-effector, their centres, radii and normals in the target frame o."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from vservo_cli.builtin import resolve
from vservo_cli.errors import VservoError


@dataclass(frozen=True, eq=False)
class Target:
    """Dots ``ids`` with centres ``xyz`` (N,3, m), ``radius`` (N, m) and unit ``normal`` (N,3)."""

    name: str
    ids: tuple[int, ...]
    xyz: np.ndarray
    radius: np.ndarray
    normal: np.ndarray

    def index(self, dot_ids) -> np.ndarray:
        """Rows of the dots with these ids; an id not in the target is a VservoError naming it."""
        lookup = {d: k for k, d in enumerate(self.ids)}
        try:
            return np.array([lookup[int(d)] for d in dot_ids], dtype=int)
        except KeyError as e:
            raise VservoError(
                f"dot {e.args[0]} is not in target {self.name!r} (ids {min(self.ids)}..{max(self.ids)})"
            ) from None


def visible(target: Target, c_M_o: np.ndarray, min_cos: float = 0.0) -> np.ndarray:
    """Dots whose face looks at the camera: the normal points towards the camera centre.

    A dot on a cylinder facing away hides itself (section 3.1); the test is n · (−c_P) / |c_P| > min_cos
    in the camera frame (``min_cos`` > 0 also hides dots seen nearly edge-on).
    """
    R, t = c_M_o[:3, :3], c_M_o[:3, 3]
    c_P = target.xyz @ R.T + t
    c_n = target.normal @ R.T
    cos = np.einsum("ij,ij->i", c_n, -c_P) / np.linalg.norm(c_P, axis=1)
    return (cos > min_cos) & (c_P[:, 2] > 0)


def load_target(name_or_path: str | Path) -> Target:
    """A target file (DESIGN's YAML) or the name of a built-in (``mire2``, ``cylinder``)."""
    path = resolve(name_or_path, "targets", ".yaml")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise VservoError(f"{path}: cannot read target file ({str(e).splitlines()[0]})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("dots"), list):
        raise VservoError(f"{path}: a target file needs 'dots: [{{id, xyz, radius, normal}}, ...]'")
    unknown = set(doc) - {"name", "dots"}
    if unknown:
        raise VservoError(f"{path}: unknown key {sorted(unknown)[0]!r} (a target has 'name' and 'dots')")
    ids, xyz, radius, normal = [], [], [], []
    for k, dot in enumerate(doc["dots"]):
        where = f"{path}: dots[{k}]"
        if not isinstance(dot, dict):
            raise VservoError(f"{where}: expected a mapping with id, xyz, radius, normal")
        extra = set(dot) - {"id", "xyz", "radius", "normal"}
        if extra:
            raise VservoError(f"{where}: unknown key {sorted(extra)[0]!r}")
        try:
            ids.append(_int(dot["id"]))
            xyz.append(_vector(dot["xyz"]))
            radius.append(float(dot.get("radius", 0.005)))
            n = _vector(dot.get("normal", [0, 0, 1]))
        except KeyError as e:
            raise VservoError(f"{where}: missing {e.args[0]!r}") from None
        except (TypeError, ValueError) as e:
            raise VservoError(f"{where}: {e}") from None
        if not np.linalg.norm(n) > 0 or not radius[-1] > 0:
            raise VservoError(f"{where}: the normal must be non-zero and the radius positive")
        normal.append(n / np.linalg.norm(n))
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise VservoError(f"{path}: dot id {dup} appears twice")
    if len(ids) < 4:
        raise VservoError(f"{path}: {len(ids)} dots; a pose needs a target of at least 4")
    return Target(
        str(doc.get("name", path.stem)), tuple(ids), np.array(xyz), np.array(radius), np.array(normal)
    )


def _int(value) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"id must be an integer, got {value!r}")
    return value


def _vector(value) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"expected three finite numbers, got {value!r}")
    return v
