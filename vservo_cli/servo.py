"""The controller as DESIGN.md's Python API names it: `Servo.from_scenario`, `Measurement`, `Command`.
The controller itself lives in `vservo_cli.control`, which knows nothing of scenarios (the layer
below them); this module, above both, joins them."""

from vservo_cli.control.messages import Command, Measurement
from vservo_cli.control.servo import Servo as _Servo


class Servo(_Servo):
    """`vservo_cli.control.servo.Servo`, with the constructor from a scenario's believed half."""

    @classmethod
    def from_scenario(cls, sc) -> _Servo:
        """The servo a scenario's controller is: its believed camera, rig, head, arm and target only."""
        from vservo_cli.experiment.scenario import servo_of

        return servo_of(sc)


__all__ = ["Command", "Measurement", "Servo"]
