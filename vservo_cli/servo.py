"""Kept for scripts written against the flat layout: the controller lives in `vservo_cli.control`."""

from vservo_cli.control.messages import Command, Measurement
from vservo_cli.control.servo import Servo

__all__ = ["Command", "Measurement", "Servo"]
