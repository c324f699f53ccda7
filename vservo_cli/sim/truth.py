"""What the world is: the true camera, rig, arm and target, and how the plant and the image err."""

from dataclasses import dataclass

import numpy as np

from vservo_cli.core.camera import Camera
from vservo_cli.core.target import Target
from vservo_cli.robot.head import Rig
from vservo_cli.robot.model import Robot
from vservo_cli.sim.plant import ActuatorModel
from vservo_cli.sim.water import Water


@dataclass(frozen=True)
class Truth:
    """The world's half of a scenario, for the world and the judge only."""

    camera: Camera
    rig: Rig
    robot: Robot
    target: Target
    plant: ActuatorModel
    plant_gains: tuple[float, ...] | None  # each joint's velocity gain itself (1 = exact), or drawn
    q0: np.ndarray
    pantilt0: tuple[float, float]
    pixel_noise: float
    seed: int
    latency: float = 0.0  # s: the age of the image the controller gets
    water: Water | None = None  # under water: the medium's effect on the rendered image
    # the projected dots' noise: the model of what the tracker makes of frames rendered at
    # pixel_noise (`sim.centroid_noise`), or i.i.d. Gaussian of σ pixel_noise
    feature_noise: str = "model"
