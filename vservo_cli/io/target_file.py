"""Target files (YAML): a name, its dots (section 3.1's white dots on black) and its printed tags, or
a built-in name."""

import functools
from pathlib import Path

import numpy as np
import yaml

from vservo_cli.core.builtin import resolve
from vservo_cli.core.errors import VservoError
from vservo_cli.core.files import check_input, read_text
from vservo_cli.core.target import Tag, Target, corner_id
from vservo_cli.io.schema import TargetModel, load_yaml, validate_model


def load_target(name_or_path: str | Path) -> Target:
    """A target file (DESIGN's YAML) or the name of a built-in (``mire2``, ``cylinder``), validated
    with the scenario's models: a wrong key or value is an error naming it."""
    path = resolve(name_or_path, "targets", ".yaml")
    try:
        stat = check_input(path, "target file")
    except OSError as e:
        raise VservoError(f"{path}: cannot read target file ({str(e).splitlines()[0]})") from None
    return _parsed_target(str(path), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=32)
def _parsed_target(path: str, mtime_ns: int, size: int) -> Target:
    """One target file parsed once per version of it (a scenario's truth and belief, and every run
    of a sweep, read the same one); its arrays are read-only, as they are shared."""
    try:
        doc = load_yaml(read_text(Path(path), "target file"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise VservoError(f"{path}: cannot read target file ({str(e).splitlines()[0]})") from None
    model = validate_model(TargetModel, doc, path)
    tags = tuple(Tag(t.id, t.family, t.size, t.pose.matrix()) for t in model.tags)
    dots = np.array([d.xyz for d in model.dots], dtype=float).reshape(-1, 3)
    normal = np.array([d.normal for d in model.dots], dtype=float).reshape(-1, 3)
    faces = [np.tile(t.o_M_t[:3, 2], (4, 1)) for t in tags]  # a corner's normal: its tag's face
    arrays = (
        np.vstack([dots, *(t.corners() for t in tags)]),
        np.concatenate([[d.radius for d in model.dots], np.zeros(4 * len(tags))]),
        np.vstack([normal / np.linalg.norm(normal, axis=1, keepdims=True), *faces]),
    )
    for a in arrays:
        a.flags.writeable = False
    ids = tuple(d.id for d in model.dots) + tuple(corner_id(t.id, k) for t in tags for k in range(4))
    return Target(model.name or Path(path).stem, ids, *arrays, tags=tags)
