"""What every command shares: the global flags and how it talks to the user."""

import itertools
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


def progress(iterable, total: int | None, label: str):
    """Iterate with a progress bar on an interactive terminal; silently otherwise or with --quiet."""
    if state["quiet"] or not sys.stderr.isatty():
        yield from iterable
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    columns = (
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task(label, total=total)
        for item in iterable:
            yield item
            bar.advance(task)


def ticker(total: int | None, label: str):
    """A progress bar advanced by hand: ``next()`` it once a step, ``close()`` it at the end."""
    return progress(itertools.repeat(None), total, label)
