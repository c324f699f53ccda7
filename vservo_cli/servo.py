"""Kept for scripts written against the flat layout: the controller lives in `vservo_cli.control`."""

from vservo_cli.control.servo import Command, Measurement, Servo

__all__ = ["Command", "Measurement", "Servo"]
