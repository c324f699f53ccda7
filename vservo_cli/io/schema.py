"""What every vservo YAML file shares: strict models whose errors name the key, the fast loader,
and the file formats that the scenario and the files of `io` both use (poses, the rig, the target)."""

import math
from typing import Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictInt,
    ValidationError,
    field_validator,
    model_validator,
)

from vservo_cli.core import seawater
from vservo_cli.core.errors import VservoError
from vservo_cli.core.geometry import from_pose
from vservo_cli.core.housing import MAX_LAYERS, Housing
from vservo_cli.core.target import corner_id, family_name
from vservo_cli.robot.head import PanTilt, Rig


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)  # every number of a file finite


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


def facing(v: list[float]) -> list[float]:
    """A flat port's normal within 60° of the optical axis: one turned further sends rays past the
    port (or back into the housing)."""
    if v[2] < 0.5 * math.sqrt(sum(x * x for x in v)):
        raise ValueError(f"the port's normal {v} is more than 60° from the optical axis (0, 0, 1)")
    return v


class SeawaterModel(Strict):
    """The sea water as a team measures it (a CTD's salinity and temperature, the light's wavelength), for
    its index by Quan and Fry's equation (`core.seawater`), within that equation's range."""

    salinity: float = Field(ge=seawater.SALINITY[0], le=seawater.SALINITY[1])  # ‰ (PSU)
    temperature: float = Field(ge=seawater.TEMPERATURE[0], le=seawater.TEMPERATURE[1])  # °C
    wavelength: float = Field(default=550.0, ge=seawater.WAVELENGTH[0], le=seawater.WAVELENGTH[1])  # nm

    @property
    def index(self) -> float:
        return seawater.index(self.salinity, self.temperature, self.wavelength)


class LayerModel(Strict):
    """One of a flat port's parallel layers: its thickness (m) and index."""

    thickness: float = Field(gt=0.0, le=0.2)
    index: float = Field(ge=1.0, le=3.0)


class HousingModel(Strict):
    """DESIGN's ``housing:`` block (under water): the port, the glass and the medium; m, indices. The
    medium's index is given, or made from ``seawater`` (not both); a flat port's glass is
    ``thickness`` of ``glass_index``, or ``layers`` from the camera out (not both)."""

    kind: Literal["none", "flat", "dome"] = "none"
    medium_index: float = Field(default=1.333, ge=1.0, le=2.0)
    seawater: SeawaterModel | None = None
    glass_index: float = Field(default=1.49, ge=1.0, le=3.0)
    thickness: float = Field(default=0.01, ge=0.0, le=0.2)
    layers: list[LayerModel] | None = Field(default=None, min_length=1, max_length=MAX_LAYERS)
    distance: float = Field(default=0.02, ge=0.0, le=1.0)
    normal: list[float] = [0.0, 0.0, 1.0]
    radius: float = Field(default=0.05, gt=0.0, le=1.0)
    offset: list[float] = [0.0, 0.0, 0.0]
    _check = field_validator("normal")(lambda v: facing(nonzero_axis(v)))
    _check_offset = field_validator("offset")(three)

    @model_validator(mode="after")
    def _index_of_the_water(self) -> "HousingModel":
        if self.seawater is not None:
            if "medium_index" in self.model_fields_set:
                raise ValueError("medium_index and seawater both given: the index is one or made from the other")
            self.medium_index = self.seawater.index
        if self.layers is not None:
            if self.kind != "flat":
                raise ValueError(f"layers: a {self.kind} port has none (a flat port's parallel layers)")
            if {"thickness", "glass_index"} & self.model_fields_set:
                raise ValueError("layers and thickness or glass_index both given: the glass is the first layer")
            self.thickness, self.glass_index = self.layers[0].thickness, self.layers[0].index
        return self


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
    id: StrictInt = Field(ge=0, le=2**31 - 1)  # ids index int32 arrays and tables' columns
    xyz: list[float]
    radius: float = Field(default=0.005, gt=0)
    normal: list[float] = [0.0, 0.0, 1.0]
    _check = field_validator("xyz")(three)
    _check_normal = field_validator("normal")(nonzero_axis)


MAX_DOTS = 10_000  # a target's dots; the auto initialisation's hypotheses grow as their fourth power


class TagModel(Strict):
    """A printed tag: ``id`` in ``family``, its ``size`` (m, `core.target.Tag`'s), its ``pose`` in the target."""

    id: StrictInt = Field(ge=0, le=2**29 - 1)  # its corners' feature ids, 4·id + k, stay int32
    family: str
    size: float = Field(gt=0)
    pose: PoseModel = PoseModel()

    _family = field_validator("family")(family_name)


def _once(ids: list[int], message: str) -> None:
    """A ValueError of ``message`` (its {} the id) for the first id that comes twice."""
    seen: set[int] = set()
    for i in ids:
        if i in seen:
            raise ValueError(message.format(i))
        seen.add(i)


class TargetModel(Strict):
    """A target file: ``name``, its ``dots`` (section 3.1's white dots on black) and its ``tags``."""

    name: str | None = None
    dots: list[DotModel] = []
    tags: list[TagModel] = []

    @field_validator("dots")
    @classmethod
    def _distinct(cls, dots: list[DotModel]) -> list[DotModel]:
        _once([d.id for d in dots], "dot id {} appears twice")
        if len(dots) > MAX_DOTS:
            raise ValueError(f"{len(dots)} dots; a target has at most {MAX_DOTS}")
        return dots

    @field_validator("tags")
    @classmethod
    def _distinct_tags(cls, tags: list[TagModel]) -> list[TagModel]:
        _once([t.id for t in tags], "tag id {} appears twice (a detection could not tell them apart)")
        return tags

    @model_validator(mode="after")
    def _points(self) -> "TargetModel":
        corners = {corner_id(t.id, k): t.id for t in self.tags for k in range(4)}
        clash = next((d.id for d in self.dots if d.id in corners), None)
        if clash is not None:
            raise ValueError(f"dot id {clash} is a corner of tag {corners[clash]} (tag t's corners are 4t … 4t+3)")
        if len(self.dots) + 4 * len(self.tags) < 4:
            raise ValueError(f"{len(self.dots)} dots and no tag; a pose needs a target of at least 4 points")
        return self


MAX_YAML_NODES = 100_000  # values in a document once its aliases are expanded (a file is at most 1 MB)
MAX_YAML_DEPTH = 100  # nesting: a camera, rig, target or scenario needs five or so


if yaml.__with_libyaml__:
    from yaml.cyaml import CParser

    class _SafeLoader(yaml.composer.Composer, yaml.constructor.SafeConstructor, yaml.resolver.Resolver, CParser):
        """PyYAML's safe loader over libyaml's parser (a 10 000-dot target: 0.8 s instead of 3.5),
        composing in Python, where `_BoundedLoader` keeps its bounds."""

        def __init__(self, text: str):
            CParser.__init__(self, text)
            yaml.composer.Composer.__init__(self)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)

else:
    _SafeLoader = yaml.SafeLoader


class _BoundedLoader(_SafeLoader):
    """PyYAML's safe loader, refusing what no vservo file holds and a hostile one may: a document
    that its aliases expand beyond MAX_YAML_NODES values (the "billion laughs"), nesting deeper
    than MAX_YAML_DEPTH (which would exhaust Python's stack), and a key given twice in a mapping."""

    def __init__(self, text: str):
        super().__init__(text)
        self._sizes: dict[int, int] = {}
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        if self._depth > MAX_YAML_DEPTH:
            raise yaml.YAMLError(f"nested more than {MAX_YAML_DEPTH} levels deep")
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if id(node) not in self._sizes:
            children = node.value if isinstance(node, yaml.SequenceNode) else (
                [n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode) else []
            )  # fmt: skip
            self._sizes[id(node)] = 1 + sum(self._sizes.get(id(c), 1) for c in children)
            if self._sizes[id(node)] > MAX_YAML_NODES:
                raise yaml.YAMLError(f"more than {MAX_YAML_NODES} values once its aliases are expanded")
        return node

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, str | int | float | bool) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} given twice", key_node.start_mark
                )
            seen.add(key) if isinstance(key, str | int | float | bool) else None
        return super().construct_mapping(node, deep)


def load_yaml(text: str):
    """A vservo YAML file (scenario, target, rig, ROS camera file), bounded: see `_BoundedLoader`."""
    loader = _BoundedLoader(text)
    try:
        return loader.get_single_data()
    except yaml.MarkedYAMLError as e:
        if e.problem == "exceeded maximum nesting depth":  # libyaml's own bound (1000), met scanning ahead of ours
            raise yaml.YAMLError(f"nested more than {MAX_YAML_DEPTH} levels deep") from None
        raise
    finally:
        loader.dispose()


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


def housing_of(model: HousingModel) -> Housing | None:
    """The housing a ``housing:`` block describes, None for ``kind: none``."""
    if model.kind == "none":
        return None
    outer = tuple((layer.thickness, layer.index) for layer in (model.layers or [])[1:])
    return Housing(**{**model.model_dump(exclude={"seawater", "layers"}), "normal": tuple(model.normal),
                      "offset": tuple(model.offset), "outer_layers": outer})  # fmt: skip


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


