"""What the controller is built from, as frozen values of its own: the belief (camera, rig, head,
arm model, target), the task, the gains and the convergence rule. A scenario file becomes these in
`vservo_cli.experiment.scenario.build`; a live arm's driver may write them by hand."""

from dataclasses import dataclass
from typing import Literal

from vservo_cli.core.camera import Camera
from vservo_cli.core.target import Target
from vservo_cli.robot.head import Rig
from vservo_cli.robot.model import Robot

Frame = Literal["object", "camera", "reference"]


@dataclass(frozen=True)
class Belief:
    """What the controller knows: the camera, rig, head and arm model and target it believes."""

    camera: Camera
    rig: Rig
    robot: Robot
    target: Target


@dataclass(frozen=True)
class Gains:
    """The adaptive gain of the laws (its value at zero error, at infinity, its slope at zero) and the
    head's centring gain with its integrator μ, eq. (34)."""

    at_zero: float = 1.2
    at_infinity: float = 0.4
    slope_at_zero: float = 8.0
    pantilt: float = 1.5
    pantilt_mu: float = 0.02


@dataclass(frozen=True)
class Convergence:
    """Converged when the error, averaged over the last ``iterations``, is below both thresholds."""

    translation_mm: float = 1.0
    rotation_deg: float = 0.2
    iterations: int = 10


@dataclass(frozen=True)
class Step:
    """A displacement (mm, deg as θu) in ``frame`` to make once the previous goal is reached, eqs. (11)-(15)."""

    frame: Frame = "object"
    translation_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Segment:
    """A piece of a velocity task: this velocity for this long (in the task's frame unless given)."""

    duration_s: float
    frame: Frame | None = None
    velocity_mm_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_deg_s: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class DisplacementTask(Step):
    """A displacement from the first view, then each of ``then`` in turn (section 2.3.3)."""

    then: tuple[Step, ...] = ()


@dataclass(frozen=True)
class ImageTask:
    """An image to reach (the view at the learnt position), then each of ``then``, then the velocity
    segments of ``then_velocity`` from the last goal."""

    learn_q: tuple[float, ...]
    frame: Frame = "object"
    then: tuple[Step, ...] = ()
    then_velocity: tuple[Segment, ...] = ()


@dataclass(frozen=True)
class VelocityTask:
    """Velocity control, section 2.4: ``segments`` followed ``repeat`` times."""

    segments: tuple[Segment, ...]
    frame: Frame = "object"
    repeat: int = 1


Task = DisplacementTask | ImageTask | VelocityTask
