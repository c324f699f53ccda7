"""From the validated file to the domain objects, the one place where that happens: the world's
truth and the controller's belief, apart."""

from dataclasses import dataclass, replace

import numpy as np

from vservo_cli.control import params
from vservo_cli.control.params import Belief
from vservo_cli.control.servo import Servo
from vservo_cli.core import seawater
from vservo_cli.core.camera import Camera, with_error
from vservo_cli.core.errors import VservoError
from vservo_cli.core.geometry import rotation
from vservo_cli.core.housing import Housing
from vservo_cli.core.target import Target
from vservo_cli.experiment.scenario.schema import (
    CameraModel,
    DisplacementTask,
    ImageTask,
    Scenario,
    SegmentModel,
    StepModel,
    TaskModel,
    WaterModel,
)
from vservo_cli.io.schema import SeawaterModel, housing_of, rig_of
from vservo_cli.io.target_file import load_target
from vservo_cli.robot.head import PanTilt, Rig
from vservo_cli.robot.model import Robot, load_robot, perturbed
from vservo_cli.sim.plant import ActuatorModel
from vservo_cli.sim.truth import Truth
from vservo_cli.sim.water import PRESETS, Water
from vservo_cli.vision.calibration import underwater_pinhole


def camera_of(model: CameraModel) -> Camera:
    """The scenario's camera as it is: behind its housing when the scenario gives one, a fisheye lens
    where it gives one's coefficients."""
    return Camera(model.px, model.py, model.u0, model.v0, model.width, model.height, housing=housing_of(model.housing),
                  dist=tuple(model.fisheye or ()), fisheye=model.fisheye is not None)  # fmt: skip


def water_of(model: WaterModel, seed: int) -> Water | None:
    """The scenario's water: its preset with the values it gives, None in air."""
    given = model.model_dump(exclude={"preset"}, exclude_none=True)
    if model.preset == "none" and not given:
        return None
    return replace(PRESETS[model.preset] if model.preset != "none" else Water(), **given, seed=seed)


@dataclass(frozen=True)
class Setup:
    """A scenario as domain objects: the world's truth and the controller's belief, apart."""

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
    """The camera as the controller knows it, with the scenario's calibration errors: under water
    (`believed_camera`) its calibration in air (no housing, however deep it works), the housing
    itself (refractive), or the pinhole a calibration under water finds (in-water)."""
    e, true = sc.errors.camera, camera_of(sc.camera)
    if sc.believed_camera == "refractive" and true.housing is not None:
        base = replace(true, housing=_believed_housing(true.housing, sc.camera.housing.seawater, sc.errors.housing))
    elif sc.believed_camera == "in-water" and true.housing is not None:
        base = underwater_pinhole(true)
    else:
        base = replace(true, housing=None)
    try:
        return with_error(base, sc.camera_error, e.model_dump(exclude={"distortion"}), e.distortion)
    except VservoError as err:
        raise VservoError(f"{sc.name}: errors.camera: {err}") from None


def _believed_housing(h: Housing, sea: SeawaterModel | None, e) -> Housing:
    """The housing as the controller believes it: the true one with the scenario's errors, its index
    made from the believed sea water where the true one is made from its salinity and temperature."""
    normal = rotation(np.array(e.normal)) @ np.array(h.normal)
    n = h.medium_index
    if e.salinity or e.temperature:
        if sea is None:
            raise VservoError("errors.housing.salinity and .temperature need camera.housing.seawater (the true water's)")
        # A believed water a little past the equation's range (35 ‰ and a CTD's error) extrapolates
        # it; no CTD reads a salinity below zero.
        n = seawater.quan_fry(max(sea.salinity + e.salinity, 0.0), sea.temperature + e.temperature, sea.wavelength)
    return replace(
        h, distance=h.distance + e.distance, normal=tuple(normal), medium_index=n + e.medium_index,
        offset=tuple(np.array(h.offset) + e.offset),
    )  # fmt: skip


def _believed_robot(sc: Scenario) -> Robot:
    robot = load_robot(sc.robot, sc.ee_frame, sc.lock)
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
    robot = load_robot(sc.robot, sc.ee_frame, sc.lock)
    q0 = np.array(sc.q0, dtype=float)
    if len(q0) != robot.nq:
        raise VservoError(f"{sc.name}: q0 has {len(q0)} values; {sc.robot} has {robot.nq} joints")
    learn_q = getattr(sc.task, "learn_q", None)
    if learn_q is not None and len(learn_q) != robot.nq:
        raise VservoError(f"{sc.name}: task.learn_q has {len(learn_q)} values; {sc.robot} has {robot.nq} joints")
    if sc.plant.gains is not None and len(sc.plant.gains) != robot.nq:
        raise VservoError(
            f"{sc.name}: plant.gains: {len(sc.plant.gains)} values; {sc.robot} has {robot.nq} joints"
        )
    plant = ActuatorModel(**sc.plant.model_dump(exclude={"gains"}))
    gains = None if sc.plant.gains is None else tuple(sc.plant.gains)
    return Truth(
        camera_of(sc.camera),
        rig_of(sc.rig),
        robot,
        load_target(sc.target),
        plant,
        gains,
        q0,
        (float(sc.pantilt0[0]), float(sc.pantilt0[1])),
        sc.pixel_noise,
        sc.seed,
        sc.errors.latency,
        water_of(sc.water, sc.seed),
        sc.feature_noise,
    )


def build(sc: Scenario) -> Setup:
    """The scenario as domain objects: the world's truth and the controller's belief, apart."""
    return Setup(truth(sc), believed(sc))


def _step(s: StepModel) -> params.Step:
    return params.Step(s.frame, tuple(s.translation_mm), tuple(s.rotation_deg))


def _segment(s: SegmentModel) -> params.Segment:
    return params.Segment(s.duration_s, s.frame, tuple(s.velocity_mm_s), tuple(s.rotation_deg_s))


def task_of(task: TaskModel) -> params.Task:
    """The scenario's task as the controller's own frozen type."""
    if isinstance(task, DisplacementTask):
        then = tuple(map(_step, task.then))
        return params.DisplacementTask(task.frame, tuple(task.translation_mm), tuple(task.rotation_deg), then)
    if isinstance(task, ImageTask):
        return params.ImageTask(
            tuple(task.learn_q), task.frame, tuple(map(_step, task.then)), tuple(map(_segment, task.then_velocity))
        )
    return params.VelocityTask(tuple(map(_segment, task.segments)), task.frame, task.repeat)


def servo_of(sc: Scenario, belief: Belief | None = None) -> Servo:
    """The controller of a scenario, from its believed half only (``belief``: one already built)."""
    return Servo(
        belief or believed(sc),
        task_of(sc.task),
        params.Gains(**sc.gains.model_dump()),
        params.Convergence(**sc.convergence.model_dump()),
        period=sc.dt,
        q0=np.array(sc.q0, dtype=float),
        pantilt_control=sc.pantilt_control,
        feedforward=sc.feedforward,
        on_unreachable=sc.on_unreachable,
        filter_frames=sc.servo.filter_frames,
        law=sc.law,
        ibvs_depth=sc.servo.ibvs_depth,
    )
