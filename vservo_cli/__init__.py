"""vservo: eye-to-hand visual servoing of manipulators without joint sensors.

After E. Marchand, F. Chaumette, F. Spindler, M. Perrier, *Controlling an uninstrumented
manipulator by visual servoing*, IJRR 21(7), 2002.
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # what type checkers see: the real names, which run time imports on first use
    __version__: str
    from vservo_cli.control.messages import Command as Command
    from vservo_cli.control.messages import Measurement as Measurement
    from vservo_cli.control.servo import Servo as Servo
    from vservo_cli.core.errors import VservoError as VservoError
    from vservo_cli.experiment.loop import run as run
    from vservo_cli.experiment.scenario import load_scenario as load_scenario
    from vservo_cli.experiment.scenario import servo_of as servo_of
    from vservo_cli.io.camera_file import read_camera as read_camera
    from vservo_cli.io.recording import open_source as open_source
    from vservo_cli.io.target_file import load_target as load_target
    from vservo_cli.robot.ik import ik as ik
    from vservo_cli.robot.joints import joints_from_pose as joints_from_pose
    from vservo_cli.robot.model import load_robot as load_robot
    from vservo_cli.sim.world import World as World
    from vservo_cli.vision.pose import estimate_pose as estimate_pose
    from vservo_cli.vision.pose import estimate_poses as estimate_poses
    from vservo_cli.vision.tracking import track_sequence as track_sequence

# The public API, imported on first use (PEP 562) so that `vservo --help` does not load numpy,
# OpenCV and Pinocchio.
_EXPORTS = {
    "open_source": "vservo_cli.io.recording",
    "read_camera": "vservo_cli.io.camera_file",
    "load_target": "vservo_cli.io.target_file",
    "track_sequence": "vservo_cli.vision.tracking",
    "estimate_pose": "vservo_cli.vision.pose",
    "estimate_poses": "vservo_cli.vision.pose",
    "load_robot": "vservo_cli.robot.model",
    "ik": "vservo_cli.robot.ik",
    "joints_from_pose": "vservo_cli.robot.joints",
    "Servo": "vservo_cli.control.servo",
    "Measurement": "vservo_cli.control.messages",
    "Command": "vservo_cli.control.messages",
    "load_scenario": "vservo_cli.experiment.scenario",
    "servo_of": "vservo_cli.experiment.scenario",
    "VservoError": "vservo_cli.core.errors",
    "World": "vservo_cli.sim.world",
    "run": "vservo_cli.experiment.loop",
}
__all__ = ["__version__", *_EXPORTS]


if not TYPE_CHECKING:  # a type checker sees the names above, and none else

    def __getattr__(name: str):
        if name == "__version__":
            from vservo_cli.core.version import installed_version

            return installed_version()
        if name not in _EXPORTS:
            raise AttributeError(f"module 'vservo_cli' has no attribute {name!r}")
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)


def __dir__() -> list[str]:
    return sorted(__all__)
