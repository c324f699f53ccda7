"""The scenario file's schema: what a closed-loop run is — robot, rig, camera, target, task, gains,
noise, plant, the errors the believed half carries and the tolerances of a study.

Pydantic models, strict: unknown keys and wrong types are errors naming the key.
"""

import math
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from vservo_cli.io.schema import HousingModel, PoseModel, RigModel, Strict, three

Frame = Literal["object", "camera", "reference"]


MAX_RENDER_SIDE = 8192  # px: a frame of 8192² is 64 MiB of grey levels, the renderer's supersampling more


class WaterModel(Strict):
    """DESIGN's ``water:`` block (the truth's): a preset of `sim.water`, any of its values changed;
    attenuation 1/m, backscatter a grey level, blur px of σ a metre of range, snow particles a frame,
    lighting the lamp's fall-off at the image's corners."""

    preset: Literal["none", "clear", "coastal", "turbid"] = "none"
    attenuation: float | None = Field(default=None, ge=0, le=20, allow_inf_nan=False)
    backscatter: float | None = Field(default=None, ge=0, le=255, allow_inf_nan=False)
    blur: float | None = Field(default=None, ge=0, le=20, allow_inf_nan=False)
    snow: int | None = Field(default=None, ge=0, le=5000)
    lighting: float | None = Field(default=None, ge=0, le=1, allow_inf_nan=False)


class CameraModel(Strict):
    px: float = Field(gt=0)
    py: float = Field(gt=0)
    u0: float
    v0: float
    width: int = Field(ge=16, le=MAX_RENDER_SIDE)  # what the renderer can draw, and hold in memory
    height: int = Field(ge=16, le=MAX_RENDER_SIDE)
    housing: HousingModel = HousingModel()  # the truth's; the controller believes the in-air pinhole
    fisheye: list[float] | None = None  # k1 k2 k3 k4: a fisheye lens (cv2.fisheye's equidistant model)

    @field_validator("fisheye")
    @classmethod
    def _four(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and (len(v) != 4 or not all(math.isfinite(x) for x in v)):
            raise ValueError(f"expected 4 finite numbers (k1 k2 k3 k4), got {v}")
        return v


class RigErrorModel(Strict):
    """The believed rig is the true one composed with these errors: pt_M_m·Δ, e_M_o·Δ."""

    pt_M_m: PoseModel = PoseModel()
    e_M_o: PoseModel = PoseModel()


def _five(v: list[float]) -> list[float]:
    if len(v) != 5 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"expected 5 finite numbers (k1 k2 p1 p2 k3), got {v}")
    return v


class CameraErrors(Strict):
    """The believed intrinsics: px, py, u0, v0 relative (0.2 = +20 %); distortion added (k1 k2 p1 p2 k3)."""

    px: float = 0.0
    py: float = 0.0
    u0: float = 0.0
    v0: float = 0.0
    distortion: list[float] = [0.0] * 5
    _check = field_validator("distortion")(_five)


class HeadErrors(Strict):
    """The believed head model: its two placements (composed on the right), its axes tilted by these
    θu, the encoders' zeros (rad) and scales (relative)."""

    pan_M_tilt: PoseModel = PoseModel()
    tilt_M_c: PoseModel = PoseModel()
    pan_axis: list[float] = [0.0, 0.0, 0.0]
    tilt_axis: list[float] = [0.0, 0.0, 0.0]
    pan_offset: float = Field(default=0.0, ge=-2 * math.pi, le=2 * math.pi)  # an encoder's zero: within a turn
    tilt_offset: float = Field(default=0.0, ge=-2 * math.pi, le=2 * math.pi)
    pan_scale: float = Field(default=0.0, gt=-1.0, le=1.0)  # relative: the encoder counts (1 + scale) per rad
    tilt_scale: float = Field(default=0.0, gt=-1.0, le=1.0)
    _check = field_validator("pan_axis", "tilt_axis")(three)


class ArmErrors(Strict):
    """The believed arm model (its URDF): each joint's placement in its parent composed with a pose
    (link lengths and twists) and its zero moved by an offset (in the joint's unit). Empty lists: none;
    otherwise one entry per joint."""

    origins: list[PoseModel] = []
    offsets: list[float] = []


class TargetErrors(Strict):
    """The believed dots: scaled by 1 + scale, then each moved by ``offsets`` (one [x, y, z] per dot,
    m) or, without them, by a draw of σ = ``dots`` m from the scenario's seed."""

    dots: float = Field(default=0.0, ge=0, le=1.0)  # m
    scale: float = Field(default=0.0, gt=-1.0, le=1.0)  # relative: -1 would shrink the target to a point
    offsets: list[list[float]] = []
    _check = field_validator("offsets")(lambda v: [three(x) for x in v])


class HousingErrors(Strict):
    """The believed housing (a refractive belief's): the flat port's distance (m) and its normal
    turned by this θu (rad), the dome's centre moved (m), the medium's index off by this much
    (temperature and salinity move it in the fourth decimal), and where the true housing's index is
    made from its ``water``, the believed water's salinity (‰) and temperature (°C) off by these."""

    distance: float = Field(default=0.0, ge=-1.0, le=1.0)  # m
    normal: list[float] = [0.0, 0.0, 0.0]
    offset: list[float] = [0.0, 0.0, 0.0]
    medium_index: float = Field(default=0.0, ge=-0.3, le=0.3)
    salinity: float = Field(default=0.0, ge=-35.0, le=35.0)  # ‰
    temperature: float = Field(default=0.0, ge=-30.0, le=30.0)  # °C
    _check = field_validator("normal", "offset")(three)


class ErrorsModel(Strict):
    """What the controller believes is the truth composed with these (the world keeps the truth)."""

    camera: CameraErrors = CameraErrors()
    head: HeadErrors = HeadErrors()
    rig: RigErrorModel = RigErrorModel()
    arm: ArmErrors = ArmErrors()
    target: TargetErrors = TargetErrors()
    latency: float = Field(default=0.0, ge=0, le=10.0)  # s: the image the controller gets is that old
    housing: HousingErrors = HousingErrors()


def _sigma(v: float) -> float:
    if not (math.isfinite(v) and v >= 0):
        raise ValueError("a tolerance is a σ: a finite number ≥ 0")
    return v


Sigma = Annotated[float, Field(ge=0, allow_inf_nan=False)]  # a tolerance: a standard deviation


def _sigmas(v: list[float]) -> list[float]:
    return [_sigma(x) for x in v]


class PoseTolerance(Strict):
    t: list[float] = [0.0, 0.0, 0.0]  # σ of each coordinate, m
    thetau: list[float] = [0.0, 0.0, 0.0]  # σ of each θu component, rad
    _check = field_validator("t", "thetau")(lambda v: _sigmas(three(v)))


# The defaults say where they come from: a rough calibration, as section 2.1 describes one.
class CameraTolerance(Strict):
    """The focal length and the aspect ratio are drawn apart, as a calibration's errors are:
    px = f(1 + ε_f) with ε_f of σ ``px``, py = px(1 + ε_a) with ε_a of σ ``aspect``. ``py`` draws
    py's error on its own instead (an aspect error of its size, which no calibration makes)."""

    px: Sigma = 0.10  # the focal length from the lens' data sheet: 10 % (ViSP/OpenCV calibrate it to ~0.1 %)
    aspect: Sigma = 0.001  # the sensor's pixels are square to 0.1 % (a calibration finds px/py to ~0.05 %)
    py: Sigma | None = None  # σ of py's own error, drawn apart from px's (none by default)
    u0: Sigma = 0.03  # the principal point assumed at the image centre: 3 % (about 10 px)
    v0: Sigma = 0.03
    distortion: list[float] = [0.05, 0.0, 0.0, 0.0, 0.0]  # an uncalibrated lens: k1 of a few percent
    _check = field_validator("distortion")(lambda v: _sigmas(_five(v)))


class HeadTolerance(Strict):
    pan_M_tilt: PoseTolerance = PoseTolerance(t=[0.003] * 3, thetau=[0.01] * 3)  # from the head's drawing
    tilt_M_c: PoseTolerance = PoseTolerance(t=[0.005] * 3, thetau=[0.02] * 3)  # the camera hand-mounted
    pan_axis: list[float] = [0.005] * 3  # the axes within a third of a degree
    tilt_axis: list[float] = [0.005] * 3
    pan_offset: Sigma = 0.005  # the encoders' zeros within a third of a degree
    tilt_offset: Sigma = 0.005
    pan_scale: Sigma = 0.002
    tilt_scale: Sigma = 0.002
    _check = field_validator("pan_axis", "tilt_axis")(lambda v: _sigmas(three(v)))


class RigTolerance(Strict):
    pt_M_m: PoseTolerance = PoseTolerance(t=[0.03] * 3, thetau=[0.03] * 3)  # hand-measured: cm and degrees
    e_M_o: PoseTolerance = PoseTolerance(t=[0.01] * 3, thetau=[0.03] * 3)


class ArmTolerance(Strict):
    origins: PoseTolerance = PoseTolerance(
        t=[0.002] * 3, thetau=[0.003] * 3
    )  # every joint: the datasheet's mm
    offsets: Sigma = 0.003  # every joint's zero


class TargetTolerance(Strict):
    dots: Sigma = 0.0005  # each dot placed by hand within half a millimetre
    scale: Sigma = 0.002  # the print's scale


class HousingTolerance(Strict):
    """A housing measured by hand: the port's distance to a few millimetres, its tilt to half a
    degree, the dome's centre to a millimetre; the water's index from a table, to its third decimal,
    or where the housing gives its ``water``, the salinity and temperature as a diver's CTD reads them."""

    distance: Sigma = 0.003
    normal: Sigma = 0.01  # rad, about each of the camera's x and y
    offset: Sigma = 0.001
    medium_index: Sigma = 0.003
    salinity: Sigma = 0.5  # ‰
    temperature: Sigma = 0.5  # °C


class PlantTolerance(Strict):
    gain_error: Sigma = 0.05  # σ of each joint's velocity gain (a hydraulic arm's valves)


class TolerancesModel(Strict):
    """The σ of each error for a rough calibration (`vservo tolerance` draws from them); a pose
    tolerance applies to every joint of the arm."""

    camera: CameraTolerance = CameraTolerance()
    head: HeadTolerance = HeadTolerance()
    rig: RigTolerance = RigTolerance()
    arm: ArmTolerance = ArmTolerance()
    target: TargetTolerance = TargetTolerance()
    latency: Sigma = 0.02  # s: a frame's age not accounted for
    plant: PlantTolerance = PlantTolerance()
    housing: HousingTolerance = HousingTolerance()  # drawn where the controller believes the housing


class SegmentModel(Strict):
    """A piece of a velocity task: this velocity for this long (in the task's frame, unless given)."""

    duration_s: float = Field(gt=0)
    frame: Frame | None = None
    velocity_mm_s: list[float] = [0.0, 0.0, 0.0]
    rotation_deg_s: list[float] = [0.0, 0.0, 0.0]
    _check = field_validator("velocity_mm_s", "rotation_deg_s")(three)


class StepModel(Strict):
    """A displacement to make once the previous goal is reached (section 2.3.3)."""

    frame: Frame = "object"
    translation_mm: list[float] = [0.0, 0.0, 0.0]
    rotation_deg: list[float] = [0.0, 0.0, 0.0]
    _check = field_validator("translation_mm", "rotation_deg")(three)


class DisplacementTask(StepModel):
    """(translation_mm, rotation_deg) in ``frame``, eqs. (11)-(15); then each of ``then`` in turn."""

    kind: Literal["displacement"]
    then: list[StepModel] = []


class ImageTask(Strict):
    """An image to reach: the pose seen when the arm was at ``learn_q``; then each of ``then``; then,
    velocity-controlled from the last goal, each of ``then_velocity`` (the insertion of section 3.3)."""

    kind: Literal["image"]
    frame: Frame = "object"
    learn_q: list[float]
    then: list[StepModel] = []
    then_velocity: list[SegmentModel] = []


class PegModel(Strict):
    """Section 3.3's second cylinder: the end effector's cylinder (the peg) slides over a post whose
    axis is the target's z axis at the learnt position, its top ``above_mm`` below the target's
    origin there (the operator learnt the image with the peg aligned and held above the post, so
    that the approach stays clear of it)."""

    peg_radius_mm: float = Field(default=50.0, gt=0, le=1e4)
    post_radius_mm: float = Field(default=40.0, gt=0, le=1e4)
    depth_mm: float = Field(default=50.0, gt=0, le=1e4)  # how far the peg must go over the post
    above_mm: float = Field(default=0.0, ge=0, le=1e4)  # the learnt rim's height over the post's top


class VelocityTask(Strict):
    """Velocity control, section 2.4: ``segments`` followed ``repeat`` times."""

    kind: Literal["velocity"]
    frame: Frame = "object"
    segments: list[SegmentModel] = Field(min_length=1)
    repeat: int = Field(default=1, ge=1)


TaskModel = Annotated[DisplacementTask | ImageTask | VelocityTask, Field(discriminator="kind")]
TASK_KINDS = ("displacement", "image", "velocity")


class GainModel(Strict):
    """The laws' gains (1/s): beyond 1000 a 25 Hz loop is no longer a sampled version of the law."""

    at_zero: float = Field(default=1.2, gt=0, le=1e3)
    at_infinity: float = Field(default=0.4, gt=0, le=1e3)
    slope_at_zero: float = Field(default=8.0, ge=0, le=1e6)
    pantilt: float = Field(default=1.5, ge=0, le=1e3)
    pantilt_mu: float = Field(default=0.02, ge=0, le=1e3)


class PlantModel(Strict):
    gain_error: float = Field(default=0.05, ge=0, le=1.0)  # σ of each joint's velocity gain error, drawn with the seed
    gains: list[Annotated[float, Field(ge=0, le=10.0)]] | None = None  # or each joint's velocity gain itself (1 = exact)
    dead_band: float = Field(default=1e-4, ge=0, le=1.0)  # rad/s or m/s
    saturation: float = Field(default=0.5, gt=0, le=100.0)
    lag: float = Field(default=0.04, ge=0, le=10.0)  # s
    delay_steps: int = Field(default=0, ge=0, le=10_000)  # a buffer of that many commands
    noise: float = Field(default=1e-4, ge=0, le=1.0)


class ConvergenceModel(Strict):
    """Converged when the error, averaged over the last ``iterations``, is below both thresholds."""

    translation_mm: float = Field(default=1.0, gt=0)
    rotation_deg: float = Field(default=0.2, gt=0)
    iterations: int = Field(default=10, ge=1)


class ServoModel(Strict):
    """The controller's own settings beyond the paper's: the final-pose filter's window (1: off),
    and the depths the IBVS law's interaction matrix is evaluated with."""

    filter_frames: int = Field(default=1, ge=1)
    ibvs_depth: Literal["current", "desired", "mean"] = "current"


class Fit(Strict):
    """A value chosen so that some of the paper's numbers come out, declared where it lives: the
    report names it, the rows it was fitted on, and every row it moves (judged as not predictions)."""

    key: str  # the value's path, as --set writes it: rig_error.e_M_o.thetau.2
    value: Any  # what the scenario holds there
    before: Any  # what it held before the fit
    fitted_on: list[str] = Field(min_length=1)  # the paper's numbers it was chosen for: "table2 paper-table2-trans actual ty_mm"
    why: str
    commit: str | None = None  # the commit that made the change, where its history is told


class Scenario(Strict):
    name: str
    description: str = ""
    suite: list[str] = []
    robot: str
    ee_frame: str | None = None
    lock: dict[str, Annotated[float, Field(allow_inf_nan=False)]] = {}  # joints held at a value (rad or m)
    target: str
    camera: CameraModel
    camera_error: float = Field(default=0.0, gt=-1.0)
    rig: RigModel
    rig_error: RigErrorModel = RigErrorModel()  # the alias of errors.rig (both compose)
    errors: ErrorsModel = ErrorsModel()
    tolerances: TolerancesModel = TolerancesModel()
    q0: list[Annotated[float, Field(allow_inf_nan=False)]]
    pantilt0: list[float] = Field(default=[0.0, 0.0], min_length=2, max_length=2)
    task: TaskModel
    gains: GainModel = GainModel()
    plant: PlantModel = PlantModel()
    pixel_noise: float = Field(default=0.3, ge=0, allow_inf_nan=False)
    # the projected dots' noise (runs without --images): `model`, what the real tracker makes of
    # frames rendered at pixel_noise (sim/centroid_noise.py, fitted at 0.3 on the paper's tasks: the
    # ellipse's centroid, the rendering's error whatever the noise, the image noise's in proportion to
    # pixel_noise), or `gaussian`, i.i.d. Gaussian noise of σ pixel_noise on every dot; pixel_noise 0
    # is noise-free either way
    feature_noise: Literal["model", "gaussian"] = "model"
    water: WaterModel = WaterModel()  # under water, what the medium does to the image (the truth's)
    # what the controller believes of a housing: none (its calibration in air), the housing itself,
    # or the pinhole a calibration under water finds (`vision.calibration.underwater_pinhole`)
    believed_camera: Literal["in-air", "refractive", "in-water"] = "in-air"
    seed: int = Field(default=0, ge=0)  # numpy's generators take no negative seed
    dt: float = Field(default=0.04, gt=0, allow_inf_nan=False)
    max_iterations: int = Field(default=1000, ge=1)
    convergence: ConvergenceModel = ConvergenceModel()
    pantilt_control: bool = True
    measured_q: bool = False  # use the plant's true q instead of the estimate (the paper's "measured q" rows)
    feedforward: bool = True  # velocity tasks: the feed-forward term of eq. (27)
    # an estimate with no inverse-geometric solution: stop (the paper: servoing fails there), or
    # hold, steering on with the last estimate's Jacobian (the run is then marked in the report)
    on_unreachable: Literal["stop", "hold"] = "stop"
    peg: PegModel | None = None  # a peg-in-hole task's post (section 3.3), judged by `loop.insertion`
    fitted: list[Fit] = []  # what was fitted to the paper's numbers (the report's "Fitted")
    law: Literal["pbvs", "ibvs", "2.5d"] = "pbvs"  # the paper's position-based law, image-based, or 2½-D
    servo: ServoModel = ServoModel()
    # what a team may adjust besides its calibration, for `vservo tolerance` to search: KEY: [lo, hi]
    # with keys as --set writes them (convergence.translation_mm, servo.filter_frames, gains.at_zero)
    compensators: dict[str, Annotated[list[Annotated[float, Field(allow_inf_nan=False)]], Field(min_length=2, max_length=2)]] = {}

    @model_validator(mode="after")
    def _compensators_name_numbers(self):
        for key, (lo, hi) in self.compensators.items():
            value = compensated(self, key)
            if lo > hi:
                raise ValueError(f"compensators.{key}: [{lo:g}, {hi:g}] is not a range (lo above hi)")
            if isinstance(value, int) and not (float(lo).is_integer() and float(hi).is_integer()):
                raise ValueError(f"compensators.{key}: an integer setting takes integer bounds")
        return self


def compensated(sc, key: str) -> float:
    """The scenario's value of the compensator ``key`` (a dotted path to a number); a ValueError
    naming the key when it names no number."""
    node = sc
    for part in key.split("."):
        node = getattr(node, part, None) if not isinstance(node, dict) else node.get(part)
        if node is None:
            raise ValueError(f"compensators.{key}: no such setting")
    if isinstance(node, bool) or not isinstance(node, int | float):
        raise ValueError(f"compensators.{key}: not a number")
    return node


