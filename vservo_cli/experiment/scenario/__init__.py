"""Scenario files: what a closed-loop run is, read and validated (`load`), its schema (`schema`), and
the one place where a file becomes the world's truth and the controller's belief (`build`)."""

from vservo_cli.experiment.scenario.build import Setup, believed, build, camera_of, servo_of, truth
from vservo_cli.experiment.scenario.load import (
    apply_set,
    builtin_scenarios,
    load_scenario,
    suite,
    validate,
)
from vservo_cli.experiment.scenario.schema import (
    TASK_KINDS,
    DisplacementTask,
    ImageTask,
    Scenario,
    VelocityTask,
)

__all__ = [
    "TASK_KINDS", "DisplacementTask", "ImageTask", "Scenario", "Setup", "VelocityTask", "apply_set", "believed",
    "build", "builtin_scenarios", "camera_of", "load_scenario", "servo_of", "suite", "truth", "validate",
]  # fmt: skip
