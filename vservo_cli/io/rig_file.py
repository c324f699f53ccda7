"""Rig files (YAML): the rough extrinsics pt_M_m, e_M_o and the pan/tilt head's model."""

from pathlib import Path

import numpy as np
import yaml

from vservo_cli.errors import VservoError
from vservo_cli.geometry import from_pose, to_pose
from vservo_cli.io.atomic import write_text
from vservo_cli.kinematics import PanTilt, Rig

_KEYS = {"pt_M_m", "e_M_o", "pantilt"}
_HEAD_KEYS = {"pan_axis", "tilt_axis", "pan_M_tilt", "tilt_M_c"}


def _pose(value, where: str) -> np.ndarray:
    if not isinstance(value, dict) or set(value) != {"t", "thetau"}:
        raise VservoError(f"{where}: a pose is {{t: [x, y, z], thetau: [ux, uy, uz]}}")
    t, tu = (np.asarray(value[k], dtype=float) for k in ("t", "thetau"))
    if t.shape != (3,) or tu.shape != (3,) or not (np.isfinite(t).all() and np.isfinite(tu).all()):
        raise VservoError(f"{where}: t and thetau need three finite numbers each")
    return from_pose(t, tu)


def _axis(value, where: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.shape != (3,) or not np.linalg.norm(a) > 0:
        raise VservoError(f"{where}: an axis is three numbers, not all zero")
    return a / np.linalg.norm(a)


def _check_keys(value: object, keys: set[str], where: str, prefix: str = "") -> dict:
    """``value`` as a mapping with exactly ``keys``; the first missing or unknown key is the error."""
    if not isinstance(value, dict):
        raise VservoError(f"{where}: {prefix or 'a rig'} is a mapping with {', '.join(sorted(keys))}")
    for key in sorted(keys - set(value)):
        raise VservoError(f"{where}: missing key {prefix + key!r}")
    for key in sorted(set(value) - keys):
        raise VservoError(f"{where}: unknown key {prefix + key!r}")
    return value


def parse_rig(doc: object, where: str) -> Rig:
    """A rig from its YAML mapping; ``where`` names it in errors (a file, or a scenario's key)."""
    doc = _check_keys(doc, _KEYS, where)
    head = _check_keys(doc["pantilt"], _HEAD_KEYS, where, "pantilt.")
    return Rig(
        _pose(doc["pt_M_m"], f"{where}: pt_M_m"),
        _pose(doc["e_M_o"], f"{where}: e_M_o"),
        PanTilt(
            _axis(head["pan_axis"], f"{where}: pantilt.pan_axis"),
            _axis(head["tilt_axis"], f"{where}: pantilt.tilt_axis"),
            _pose(head["pan_M_tilt"], f"{where}: pantilt.pan_M_tilt"),
            _pose(head["tilt_M_c"], f"{where}: pantilt.tilt_M_c"),
        ),
    )


def read_rig(path: Path) -> Rig:
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise VservoError(f"{path}: rig file not found") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise VservoError(f"{path}: cannot read rig file ({str(e).splitlines()[0]})") from None
    return parse_rig(doc, str(path))


def rig_to_dict(rig: Rig) -> dict:
    def pose(M):
        t, tu = to_pose(M)
        return {"t": [float(x) for x in t], "thetau": [float(x) for x in tu]}

    return {
        "pt_M_m": pose(rig.pt_M_m),
        "e_M_o": pose(rig.e_M_o),
        "pantilt": {
            "pan_axis": [float(x) for x in rig.pantilt.pan_axis],
            "tilt_axis": [float(x) for x in rig.pantilt.tilt_axis],
            "pan_M_tilt": pose(rig.pantilt.pan_M_tilt),
            "tilt_M_c": pose(rig.pantilt.tilt_M_c),
        },
    }


def write_rig(rig: Rig, path: Path, comment: str = "") -> None:
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    write_text(path, head + yaml.safe_dump(rig_to_dict(rig), sort_keys=False, default_flow_style=None))
