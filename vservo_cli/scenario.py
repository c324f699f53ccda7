"""Kept for scripts written against the flat layout: the scenario loader lives in `vservo_cli.experiment.scenario`."""

from vservo_cli.experiment.scenario import load_scenario

__all__ = ["load_scenario"]
