"""What every vservo YAML file shares: strict models whose errors name the key, the fast loader,
and the file formats that the scenario and the files of `io` both use (poses, the rig, the target)."""

import math

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, StrictInt, ValidationError, field_validator

from vservo_cli.core.errors import VservoError
from vservo_cli.core.geometry import from_pose
from vservo_cli.robot.head import PanTilt, Rig


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def three(v: list[float]) -> list[float]:
    if len(v) != 3:
        raise ValueError(f"expected 3 numbers, got {len(v)}")
    if not all(math.isfinite(x) for x in v):
        raise ValueError("expected finite numbers")
    return v


def nonzero_axis(v: list[float]) -> list[float]:
    three(v)
    if not any(v):
        raise ValueError("an axis is three numbers, not all zero")
    return v


class PoseModel(Strict):
    """A pose {t: [x, y, z], thetau: [ux, uy, uz]} in metres and radians."""

    t: list[float] = [0.0, 0.0, 0.0]
    thetau: list[float] = [0.0, 0.0, 0.0]
    _check = field_validator("t", "thetau")(three)

    def matrix(self) -> np.ndarray:
        return from_pose(np.array(self.t, dtype=float), np.array(self.thetau, dtype=float))


class HeadModel(Strict):
    pan_axis: list[float]
    tilt_axis: list[float]
    pan_M_tilt: PoseModel
    tilt_M_c: PoseModel
    _check = field_validator("pan_axis", "tilt_axis")(nonzero_axis)


class RigModel(Strict):
    """A rig file's contents, and a scenario's ``rig``: the extrinsics of section 2.1."""

    pt_M_m: PoseModel
    e_M_o: PoseModel
    pantilt: HeadModel


class DotModel(Strict):
    id: StrictInt
    xyz: list[float]
    radius: float = Field(default=0.005, gt=0)
    normal: list[float] = [0.0, 0.0, 1.0]
    _check = field_validator("xyz")(three)
    _check_normal = field_validator("normal")(nonzero_axis)


class TargetModel(Strict):
    """A target file: ``name`` and its ``dots`` (section 3.1's white dots on black)."""

    name: str | None = None
    dots: list[DotModel]

    @field_validator("dots")
    @classmethod
    def _enough_distinct(cls, dots: list[DotModel]) -> list[DotModel]:
        ids = [d.id for d in dots]
        for i in ids:
            if ids.count(i) > 1:
                raise ValueError(f"dot id {i} appears twice")
        if len(ids) < 4:
            raise ValueError(f"{len(ids)} dots; a pose needs a target of at least 4")
        return dots


def load_yaml(text: str):
    """YAML with libyaml's C loader where PyYAML has it (several times faster than the Python one)."""
    return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def validate_model(model: type[BaseModel], doc: object, where: str, tags: tuple[str, ...] = ()):
    """``doc`` as ``model``; the first error is a VservoError naming the key, ``where: key: message``."""
    try:
        return model.model_validate(doc)
    except ValidationError as e:
        err = e.errors()[0]
        # a discriminated union puts the chosen kind (one of ``tags``) in the path (task.image.learn_q)
        loc = [p for p in err["loc"] if p not in tags]
        key = ".".join(str(p) for p in loc)
        words = {"extra_forbidden": "unknown key", "missing": "missing key"}
        msg = words.get(err["type"]) or err["msg"].removeprefix("Value error, ")
        raise VservoError(f"{where}: {key}: {msg}" if key else f"{where}: {msg}") from None


def rig_of(model: RigModel) -> Rig:
    """A rig's model as the kinematics' Rig (axes normalised)."""
    head = model.pantilt
    pan_axis, tilt_axis = (np.array(a, dtype=float) for a in (head.pan_axis, head.tilt_axis))
    return Rig(
        model.pt_M_m.matrix(),
        model.e_M_o.matrix(),
        PanTilt(
            pan_axis / np.linalg.norm(pan_axis),
            tilt_axis / np.linalg.norm(tilt_axis),
            head.pan_M_tilt.matrix(),
            head.tilt_M_c.matrix(),
        ),
    )


