"""vservo: eye-to-hand visual servoing of manipulators without joint sensors.

After E. Marchand, F. Chaumette, F. Spindler, M. Perrier, *Controlling an uninstrumented
manipulator by visual servoing*, IJRR 21(7), 2002.
"""

# The public API, imported on first use (PEP 562) so that `vservo --help` does not load numpy,
# OpenCV and Pinocchio.
_EXPORTS = {
    "open_source": "vservo_cli.io.sources",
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
