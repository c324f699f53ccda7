"""Rig files (YAML): the rough extrinsics pt_M_m, e_M_o and the pan/tilt head's model."""

from pathlib import Path

import yaml

from vservo_cli.core.errors import VservoError
from vservo_cli.core.files import read_text
from vservo_cli.core.geometry import to_pose
from vservo_cli.io.atomic import write_text
from vservo_cli.io.schema import RigModel, load_yaml, rig_of, validate_model
from vservo_cli.robot.head import Rig


def parse_rig(doc: object, where: str) -> Rig:
    """A rig from its YAML mapping, validated as a scenario's ``rig``; ``where`` names it in errors."""
    return rig_of(validate_model(RigModel, doc, where))


def read_rig(path: Path) -> Rig:
    path = Path(path)
    try:
        doc = load_yaml(read_text(path, "rig file"))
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
