"""What every command shares: the global flags and how it talks to the user."""

import json
import sys
from typing import Any

state = {"quiet": False, "debug": False}


def info(message: str) -> None:
    """A human-facing line on stderr, silenced by --quiet."""
    if not state["quiet"]:
        print(message, file=sys.stderr)


def emit_json(summary: dict[str, Any]) -> None:
    """The machine-readable summary of --json, on stdout."""
    print(json.dumps(summary, indent=2, default=float))
