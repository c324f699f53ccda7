"""Kept for scripts written against the flat layout: scenarios live in `vservo_cli.experiment.scenario`."""

from vservo_cli.experiment.scenario import load_scenario, servo_of

__all__ = ["load_scenario", "servo_of"]
