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
    """A target file (DESIGN's YAML) or the name of a built-in (``mire2``, ``cylinder``), validated
    with the scenario's models: a wrong key or value is an error naming it."""
    from vservo_cli.scenario import TargetModel, load_yaml, validate_model

    path = resolve(name_or_path, "targets", ".yaml")
    try:
        doc = load_yaml(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise VservoError(f"{path}: cannot read target file ({str(e).splitlines()[0]})") from None
    model = validate_model(TargetModel, doc, str(path))
    normal = np.array([d.normal for d in model.dots], dtype=float)
    return Target(
        model.name or path.stem,
        tuple(d.id for d in model.dots),
        np.array([d.xyz for d in model.dots], dtype=float),
        np.array([d.radius for d in model.dots], dtype=float),
        normal / np.linalg.norm(normal, axis=1, keepdims=True),
    )
