"""Scenario files: what a closed-loop run is — robot, rig, camera, target, task, gains, noise, plant.

A scenario is YAML validated by pydantic: unknown keys and wrong types are errors naming the key.
``extends: NAME`` starts from another scenario (built-in or a path) and overrides it key by key;
``--set key.path=value`` overrides any field afterwards (the value is read as YAML: 0.2, true, [1, 2]).
"""

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, StrictInt, ValidationError, field_validator

from vservo_cli.core.builtin import builtin_dir, resolve
from vservo_cli.core.camera import Camera, with_error
from vservo_cli.core.errors import VservoError
from vservo_cli.core.geometry import from_pose, rotation
from vservo_cli.core.target import Target, load_target
from vservo_cli.robot.model import PanTilt, Rig, Robot, load_robot


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _three(v: list[float]) -> list[float]:
    if len(v) != 3:
        raise ValueError(f"expected 3 numbers, got {len(v)}")
    if not all(math.isfinite(x) for x in v):
        raise ValueError("expected finite numbers")
    return v


def _axis(v: list[float]) -> list[float]:
    _three(v)
    if not any(v):
        raise ValueError("an axis is three numbers, not all zero")
    return v


Frame = Literal["object", "camera", "reference"]


class PoseModel(_Strict):
    """A pose {t: [x, y, z], thetau: [ux, uy, uz]} in metres and radians."""

    t: list[float] = [0.0, 0.0, 0.0]
    thetau: list[float] = [0.0, 0.0, 0.0]
    _check = field_validator("t", "thetau")(_three)

    def matrix(self) -> np.ndarray:
        return from_pose(np.array(self.t, dtype=float), np.array(self.thetau, dtype=float))


class CameraModel(_Strict):
    px: float = Field(gt=0)
    py: float = Field(gt=0)
    u0: float
    v0: float
    width: int = Field(gt=0)
    height: int = Field(gt=0)


class HeadModel(_Strict):
    pan_axis: list[float]
    tilt_axis: list[float]
    pan_M_tilt: PoseModel
    tilt_M_c: PoseModel
    _check = field_validator("pan_axis", "tilt_axis")(_axis)


class RigModel(_Strict):
    """A rig file's contents, and a scenario's ``rig``: the extrinsics of section 2.1."""

    pt_M_m: PoseModel
    e_M_o: PoseModel
    pantilt: HeadModel


class RigErrorModel(_Strict):
    """The believed rig is the true one composed with these errors: pt_M_m·Δ, e_M_o·Δ."""

    pt_M_m: PoseModel = PoseModel()
    e_M_o: PoseModel = PoseModel()


def _five(v: list[float]) -> list[float]:
    if len(v) != 5 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"expected 5 finite numbers (k1 k2 p1 p2 k3), got {v}")
    return v


class CameraErrors(_Strict):
    """The believed intrinsics: px, py, u0, v0 relative (0.2 = +20 %); distortion added (k1 k2 p1 p2 k3)."""

    px: float = 0.0
    py: float = 0.0
    u0: float = 0.0
    v0: float = 0.0
    distortion: list[float] = [0.0] * 5
    _check = field_validator("distortion")(_five)


class HeadErrors(_Strict):
    """The believed head model: its two placements (composed on the right), its axes tilted by these
    θu, the encoders' zeros (rad) and scales (relative)."""

    pan_M_tilt: PoseModel = PoseModel()
    tilt_M_c: PoseModel = PoseModel()
    pan_axis: list[float] = [0.0, 0.0, 0.0]
    tilt_axis: list[float] = [0.0, 0.0, 0.0]
    pan_offset: float = 0.0
    tilt_offset: float = 0.0
    pan_scale: float = 0.0
    tilt_scale: float = 0.0
    _check = field_validator("pan_axis", "tilt_axis")(_three)


class ArmErrors(_Strict):
    """The believed arm model (its URDF): each joint's placement in its parent composed with a pose
    (link lengths and twists) and its zero moved by an offset (in the joint's unit). Empty lists: none;
    otherwise one entry per joint."""

    origins: list[PoseModel] = []
    offsets: list[float] = []


class TargetErrors(_Strict):
    """The believed dots: scaled by 1 + scale, then each moved by ``offsets`` (one [x, y, z] per dot,
    m) or, without them, by a draw of σ = ``dots`` m from the scenario's seed."""

    dots: float = Field(default=0.0, ge=0)
    scale: float = 0.0
    offsets: list[list[float]] = []
    _check = field_validator("offsets")(lambda v: [_three(x) for x in v])


class ErrorsModel(_Strict):
    """What the controller believes is the truth composed with these (the world keeps the truth)."""

    camera: CameraErrors = CameraErrors()
    head: HeadErrors = HeadErrors()
    rig: RigErrorModel = RigErrorModel()
    arm: ArmErrors = ArmErrors()
    target: TargetErrors = TargetErrors()
    latency: float = Field(default=0.0, ge=0)  # s: the image the controller gets is that old


def _sigma(v: float) -> float:
    if not (math.isfinite(v) and v >= 0):
        raise ValueError("a tolerance is a σ: a finite number ≥ 0")
    return v


Sigma = Annotated[float, Field(ge=0, allow_inf_nan=False)]  # a tolerance: a standard deviation


def _sigmas(v: list[float]) -> list[float]:
    return [_sigma(x) for x in v]


class PoseTolerance(_Strict):
    t: list[float] = [0.0, 0.0, 0.0]  # σ of each coordinate, m
    thetau: list[float] = [0.0, 0.0, 0.0]  # σ of each θu component, rad
    _check = field_validator("t", "thetau")(lambda v: _sigmas(_three(v)))


# The defaults say where they come from: a rough calibration, as section 2.1 describes one.
class CameraTolerance(_Strict):
    px: Sigma = 0.10  # a focal length taken from the lens' data sheet: 10 %
    py: Sigma = 0.10
    u0: Sigma = 0.03  # the principal point assumed at the image centre: 3 % (about 10 px)
    v0: Sigma = 0.03
    distortion: list[float] = [0.05, 0.0, 0.0, 0.0, 0.0]  # an uncalibrated lens: k1 of a few percent
    _check = field_validator("distortion")(lambda v: _sigmas(_five(v)))


class HeadTolerance(_Strict):
    pan_M_tilt: PoseTolerance = PoseTolerance(t=[0.003] * 3, thetau=[0.01] * 3)  # from the head's drawing
    tilt_M_c: PoseTolerance = PoseTolerance(t=[0.005] * 3, thetau=[0.02] * 3)  # the camera hand-mounted
    pan_axis: list[float] = [0.005] * 3  # the axes within a third of a degree
    tilt_axis: list[float] = [0.005] * 3
    pan_offset: Sigma = 0.005  # the encoders' zeros within a third of a degree
    tilt_offset: Sigma = 0.005
    pan_scale: Sigma = 0.002
    tilt_scale: Sigma = 0.002
    _check = field_validator("pan_axis", "tilt_axis")(lambda v: _sigmas(_three(v)))


class RigTolerance(_Strict):
    pt_M_m: PoseTolerance = PoseTolerance(t=[0.03] * 3, thetau=[0.03] * 3)  # hand-measured: cm and degrees
    e_M_o: PoseTolerance = PoseTolerance(t=[0.01] * 3, thetau=[0.03] * 3)


class ArmTolerance(_Strict):
    origins: PoseTolerance = PoseTolerance(
        t=[0.002] * 3, thetau=[0.003] * 3
    )  # every joint: the datasheet's mm
    offsets: Sigma = 0.003  # every joint's zero


class TargetTolerance(_Strict):
    dots: Sigma = 0.0005  # each dot placed by hand within half a millimetre
    scale: Sigma = 0.002  # the print's scale


class PlantTolerance(_Strict):
    gain_error: Sigma = 0.05  # σ of each joint's velocity gain (a hydraulic arm's valves)


class TolerancesModel(_Strict):
    """The σ of each error for a rough calibration (`vservo tolerance` draws from them); a pose
    tolerance applies to every joint of the arm."""

    camera: CameraTolerance = CameraTolerance()
    head: HeadTolerance = HeadTolerance()
    rig: RigTolerance = RigTolerance()
    arm: ArmTolerance = ArmTolerance()
    target: TargetTolerance = TargetTolerance()
    latency: Sigma = 0.02  # s: a frame's age not accounted for
    plant: PlantTolerance = PlantTolerance()


class DotModel(_Strict):
    id: StrictInt
    xyz: list[float]
    radius: float = Field(default=0.005, gt=0)
    normal: list[float] = [0.0, 0.0, 1.0]
    _check = field_validator("xyz")(_three)
    _check_normal = field_validator("normal")(_axis)


class TargetModel(_Strict):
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


class SegmentModel(_Strict):
    """A piece of a velocity task: this velocity for this long (in the task's frame, unless given)."""

    duration_s: float = Field(gt=0)
    frame: Frame | None = None
    velocity_mm_s: list[float] = [0.0, 0.0, 0.0]
    rotation_deg_s: list[float] = [0.0, 0.0, 0.0]
    _check = field_validator("velocity_mm_s", "rotation_deg_s")(_three)


class StepModel(_Strict):
    """A displacement to make once the previous goal is reached (section 2.3.3)."""

    frame: Frame = "object"
    translation_mm: list[float] = [0.0, 0.0, 0.0]
    rotation_deg: list[float] = [0.0, 0.0, 0.0]
    _check = field_validator("translation_mm", "rotation_deg")(_three)


class DisplacementTask(StepModel):
    """(translation_mm, rotation_deg) in ``frame``, eqs. (11)-(15); then each of ``then`` in turn."""

    kind: Literal["displacement"]
    then: list[StepModel] = []


class ImageTask(_Strict):
    """An image to reach: the pose seen when the arm was at ``learn_q``; then each of ``then``; then,
    velocity-controlled from the last goal, each of ``then_velocity`` (the insertion of section 3.3)."""

    kind: Literal["image"]
    frame: Frame = "object"
    learn_q: list[float]
    then: list[StepModel] = []
    then_velocity: list[SegmentModel] = []


class PegModel(_Strict):
    """Section 3.3's second cylinder: the end effector's cylinder (the peg) slides over a post whose
    axis is the target's z axis at the learnt position, its top level with the target's origin
    there (the operator learnt the image with the peg aligned above the post)."""

    peg_radius_mm: float = Field(default=50.0, gt=0)
    post_radius_mm: float = Field(default=40.0, gt=0)
    depth_mm: float = Field(default=50.0, gt=0)  # how far the peg must go over the post


class VelocityTask(_Strict):
    """Velocity control, section 2.4: ``segments`` followed ``repeat`` times."""

    kind: Literal["velocity"]
    frame: Frame = "object"
    segments: list[SegmentModel] = Field(min_length=1)
    repeat: int = Field(default=1, ge=1)


TaskModel = Annotated[DisplacementTask | ImageTask | VelocityTask, Field(discriminator="kind")]
TASK_KINDS = ("displacement", "image", "velocity")


class GainModel(_Strict):
    at_zero: float = Field(default=1.2, gt=0)
    at_infinity: float = Field(default=0.4, gt=0)
    slope_at_zero: float = Field(default=8.0, ge=0)
    pantilt: float = Field(default=1.5, ge=0)
    pantilt_mu: float = Field(default=0.02, ge=0)


class PlantModel(_Strict):
    gain_error: float = Field(
        default=0.05, ge=0
    )  # σ of each joint's velocity gain error, drawn with the seed
    gains: list[float] | None = None  # or each joint's velocity gain itself (1 = exact)
    dead_band: float = Field(default=1e-4, ge=0)
    saturation: float = Field(default=0.5, gt=0)
    lag: float = Field(default=0.04, ge=0)
    delay_steps: int = Field(default=0, ge=0)
    noise: float = Field(default=1e-4, ge=0)


class ConvergenceModel(_Strict):
    """Converged when the error, averaged over the last ``iterations``, is below both thresholds."""

    translation_mm: float = Field(default=1.0, gt=0)
    rotation_deg: float = Field(default=0.2, gt=0)
    iterations: int = Field(default=10, ge=1)


class Scenario(_Strict):
    name: str
    description: str = ""
    suite: list[str] = []
    robot: str
    ee_frame: str | None = None
    target: str
    camera: CameraModel
    camera_error: float = Field(default=0.0, gt=-1.0)
    rig: RigModel
    rig_error: RigErrorModel = RigErrorModel()  # the alias of errors.rig (both compose)
    errors: ErrorsModel = ErrorsModel()
    tolerances: TolerancesModel = TolerancesModel()
    q0: list[float]
    pantilt0: list[float] = Field(default=[0.0, 0.0], min_length=2, max_length=2)
    task: TaskModel
    gains: GainModel = GainModel()
    plant: PlantModel = PlantModel()
    pixel_noise: float = Field(default=0.3, ge=0)
    seed: int = 0
    dt: float = Field(default=0.04, gt=0)
    max_iterations: int = Field(default=1000, ge=1)
    convergence: ConvergenceModel = ConvergenceModel()
    pantilt_control: bool = True
    measured_q: bool = False  # use the plant's true q instead of the estimate (the paper's "measured q" rows)
    feedforward: bool = True  # velocity tasks: the feed-forward term of eq. (27)
    # an estimate with no inverse-geometric solution: stop (the paper: servoing fails there), or
    # hold, steering on with the last estimate's Jacobian (the run is then marked in the report)
    on_unreachable: Literal["stop", "hold"] = "stop"
    peg: PegModel | None = None  # a peg-in-hole task's post (section 3.3), judged by `loop.insertion`


def load_yaml(text: str):
    """YAML with libyaml's C loader where PyYAML has it (several times faster than the Python one)."""
    return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _read(name_or_path: str | Path, seen: tuple = ()) -> dict:
    path = resolve(name_or_path, "scenarios", ".yaml")
    if path in seen:
        raise VservoError(f"{path}: 'extends' goes round in a circle")
    try:
        doc = load_yaml(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise VservoError(f"{path}: cannot read scenario ({str(e).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise VservoError(f"{path}: a scenario is a mapping of keys")
    base = doc.pop("extends", None)
    return _merge(_read(base, (*seen, path)), doc) if base else doc


def apply_set(doc: dict, assignment: str) -> dict:
    """``key.path=value`` set into the scenario's mapping (the value read as YAML); a number in the
    path indexes a list, so ``rig_error.pt_M_m.t.0=0.02`` moves one coordinate."""
    key, sep, text = assignment.partition("=")
    if not sep or not key:
        raise VservoError(f"--set {assignment!r}: expected key.path=value")
    try:
        value = load_yaml(text)
    except yaml.YAMLError:
        raise VservoError(f"--set {assignment!r}: the value is not valid YAML") from None
    parts = key.strip().split(".")
    node = doc
    for i, p in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                raise VservoError(f"--set {key}: {p} is not an index of a list of {len(node)}")
            if last:
                node[int(p)] = value
            else:
                node = node[int(p)]
        elif isinstance(node, dict):
            if last:
                node[p] = value
            else:
                node = node.setdefault(p, {})
        else:
            raise VservoError(f"--set {key}: {'.'.join(parts[:i])} holds a value, not keys")
    return doc


def load_scenario(name_or_path: str | Path, overrides: list[str] = ()) -> Scenario:
    """A built-in scenario or a file, with ``--set`` overrides, validated."""
    doc = _read(name_or_path)
    for assignment in overrides:
        doc = apply_set(doc, assignment)
    return validate(doc, str(name_or_path))


def validate(doc: dict, where: str) -> Scenario:
    return validate_model(Scenario, doc, where)


def validate_model(model: type[BaseModel], doc: object, where: str):
    """``doc`` as ``model``; the first error is a VservoError naming the key, ``where: key: message``."""
    try:
        return model.model_validate(doc)
    except ValidationError as e:
        err = e.errors()[0]
        # a discriminated union puts the chosen kind in the path (task.image.learn_q): leave it out
        loc = [p for i, p in enumerate(err["loc"]) if not (p in TASK_KINDS and err["loc"][i - 1] == "task")]
        key = ".".join(str(p) for p in loc)
        words = {"extra_forbidden": "unknown key", "missing": "missing key"}
        msg = words.get(err["type"]) or err["msg"].removeprefix("Value error, ")
        raise VservoError(f"{where}: {key}: {msg}" if key else f"{where}: {msg}") from None


def builtin_scenarios() -> list[tuple[str, str, list[str]]]:
    """(name, description, suites) of every built-in scenario (files starting with _ are bases)."""
    out = []
    for path in sorted(builtin_dir("scenarios").glob("*.yaml")):
        if path.name.startswith("_"):
            continue
        sc = load_scenario(path)
        out.append((path.stem, sc.description, sc.suite))
    return out


def suite(name: str) -> list[str]:
    names = [n for n, _, suites in builtin_scenarios() if name in suites]
    if not names:
        raise VservoError(f"no built-in suite {name!r}")
    return names


# ---------------------------------------------------------------------------------------------
# From the validated file to the domain objects: the one place where that happens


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


def camera_of(model: CameraModel) -> Camera:
    return Camera(model.px, model.py, model.u0, model.v0, model.width, model.height)


@dataclass(frozen=True)
class Belief:
    """What the controller knows: the camera, rig, head and arm model and target it believes."""

    camera: Camera
    rig: Rig
    robot: Robot
    target: Target


@dataclass(frozen=True)
class Truth:
    """What the world is: the true camera, rig, arm and target, and how the plant and the image err."""

    camera: Camera
    rig: Rig
    robot: Robot
    target: Target
    plant: PlantModel
    q0: np.ndarray
    pantilt0: tuple[float, float]
    pixel_noise: float
    seed: int
    latency: float = 0.0  # s: the age of the image the controller gets


@dataclass(frozen=True)
class Setup:
    true: Truth
    believed: Belief


def believed(sc: Scenario) -> Belief:
    """The believed half of a scenario: the truth composed with the scenario's errors."""
    e = sc.errors
    true_rig = rig_of(sc.rig)
    pantilt = true_rig.pantilt
    head = PanTilt(
        rotation(np.array(e.head.pan_axis)) @ pantilt.pan_axis,
        rotation(np.array(e.head.tilt_axis)) @ pantilt.tilt_axis,
        pantilt.pan_M_tilt @ e.head.pan_M_tilt.matrix(),
        pantilt.tilt_M_c @ e.head.tilt_M_c.matrix(),
        (e.head.pan_offset, e.head.tilt_offset),
        (1.0 + e.head.pan_scale, 1.0 + e.head.tilt_scale),
    )
    rig = Rig(
        true_rig.pt_M_m @ sc.rig_error.pt_M_m.matrix() @ e.rig.pt_M_m.matrix(),
        true_rig.e_M_o @ sc.rig_error.e_M_o.matrix() @ e.rig.e_M_o.matrix(),
        head,
    )
    return Belief(_believed_camera(sc), rig, _believed_robot(sc), _believed_target(sc))


def _believed_camera(sc: Scenario) -> Camera:
    e = sc.errors.camera
    try:
        return with_error(
            camera_of(sc.camera), sc.camera_error, e.model_dump(exclude={"distortion"}), e.distortion
        )
    except VservoError as err:
        raise VservoError(f"{sc.name}: errors.camera: {err}") from None


def _believed_robot(sc: Scenario) -> Robot:
    from vservo_cli.robot.model import perturbed

    robot = load_robot(sc.robot, sc.ee_frame)
    arm = sc.errors.arm
    for key, values in (("origins", arm.origins), ("offsets", arm.offsets)):
        if values and len(values) != robot.nq:
            raise VservoError(
                f"{sc.name}: errors.arm.{key}: {len(values)} entries; {sc.robot} has {robot.nq} joints"
            )
    if not (any(any(o.t) or any(o.thetau) for o in arm.origins) or any(arm.offsets)):
        return robot
    origins = [o.matrix() for o in arm.origins] or [np.eye(4)] * robot.nq
    return perturbed(robot, origins, arm.offsets or [0.0] * robot.nq)


def _believed_target(sc: Scenario) -> Target:
    e, target = sc.errors.target, load_target(sc.target)
    xyz = target.xyz * (1.0 + e.scale)
    if e.offsets:
        if len(e.offsets) != len(target.ids):
            raise VservoError(
                f"{sc.name}: errors.target.offsets: {len(e.offsets)} entries; the target has {len(target.ids)} dots"
            )
        xyz = xyz + np.array(e.offsets)
    elif e.dots:
        xyz = xyz + np.random.default_rng([sc.seed, 7]).normal(0.0, e.dots, xyz.shape)
    return replace(target, xyz=xyz)


def truth(sc: Scenario) -> Truth:
    """The true half of a scenario, for the world and the judge only."""
    robot = load_robot(sc.robot, sc.ee_frame)
    q0 = np.array(sc.q0, dtype=float)
    if len(q0) != robot.nq:
        raise VservoError(f"{sc.name}: q0 has {len(q0)} values; {sc.robot} has {robot.nq} joints")
    if sc.plant.gains is not None and len(sc.plant.gains) != robot.nq:
        raise VservoError(
            f"{sc.name}: plant.gains: {len(sc.plant.gains)} values; {sc.robot} has {robot.nq} joints"
        )
    return Truth(
        camera_of(sc.camera),
        rig_of(sc.rig),
        robot,
        load_target(sc.target),
        sc.plant,
        q0,
        (float(sc.pantilt0[0]), float(sc.pantilt0[1])),
        sc.pixel_noise,
        sc.seed,
        sc.errors.latency,
    )


def build(sc: Scenario) -> Setup:
    """The scenario as domain objects: the world's truth and the controller's belief, apart."""
    return Setup(truth(sc), believed(sc))
