"""What every command shares: the global flags and how it talks to the user."""

import functools
import gc
import itertools
import json
import os
import sys
from pathlib import Path
from typing import Any

from vservo_cli.core.errors import VservoError
from vservo_cli.core.files import check_output, resolved
from vservo_cli.io.atomic import sidecar

state = {"quiet": False, "debug": False}

# The TF frame names of the MCAP exports (typer reads these as option defaults)
CAMERA_FRAME_HELP = "The camera's TF frame in the MCAP (default: the source images' frame_id, else camera)."
BASE_FRAME_HELP = "The pan/tilt head's base TF frame in the MCAP: the root of its tree."
TARGET_FRAME_HELP = "The target's TF frame in the MCAP."


def all_or_nothing(command):
    """A command whose outputs are written whole or not at all (see `io.atomic.all_or_nothing`)."""

    @functools.wraps(command)
    def run(*args, **kwargs):
        from vservo_cli.io.atomic import all_or_nothing

        with all_or_nothing():
            return command(*args, **kwargs)

    return run


def loaded() -> None:
    """A command's modules are imported: their objects (a hundred thousand, the libraries') leave
    the garbage collector's scans, which the many small objects of a long table would otherwise
    repeat at each of its full collections (a tenth of `vservo pose`'s time on 40 000 frames)."""
    gc.freeze()


def finite(value: float | None) -> float | None:
    """A number option's check: NaN and infinities are refused (click's ranges let NaN through)."""
    import math

    import typer

    if value is not None and not math.isfinite(value):
        raise typer.BadParameter(f"{value} is not a finite number")
    return value


def parse_locks(items: list[str]) -> dict[str, float]:
    """--lock JOINT=VALUE options as {joint: value (rad or m)}; exit 2 naming a malformed one."""
    import math

    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not sep or not name or not math.isfinite(number):
            raise VservoError(f"--lock {item}: give JOINT=VALUE, the value a finite number (rad or m)")
        out[name] = number
    return out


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


MAX_WORKERS = 1024  # --workers beyond this is a typo, not a machine: refused before a process is forked


def note_workers(workers: int, executor: str, scheduler: str | None) -> None:
    """Say when --workers asks for more parallel runs than this machine has cores (local processes,
    or a local Dask cluster): no more than the cores run at a time."""
    cores = os.cpu_count() or 1
    if workers > cores and not (executor == "dask" and scheduler):
        info(f"--workers {workers}: this machine has {cores} cores, so at most {cores} runs at a time")


def refuse_folder_outputs(*folders: Path | None) -> None:
    """Output folders that exist must be folders (not a device, a FIFO or a file): exit 2 before any work."""
    for folder in folders:
        if folder is not None:
            check_output(Path(folder), folder=True)


def refuse_same_outputs(**outputs: Path | None) -> None:
    """No two outputs of one command may name the same file (the last written would replace the
    other): exit 2 naming both options, before any work."""
    seen: dict[Path, str] = {}
    for option, path in outputs.items():
        if path is None:
            continue
        p = resolved(Path(path))
        if p in seen:
            raise VservoError(f"--{option} {path}: --{seen[p]} names the same file; give each output its own")
        seen[p] = option


def refuse_overwriting_inputs(out: Path, *inputs) -> None:
    """``--out`` (or its .meta.json) must be a regular file or not yet exist, and must not be one of
    the inputs, or the input would be replaced by the output: exit 2 naming it, before any work."""
    check_output(Path(out))
    target = resolved(Path(out))
    beside = sidecar(target)
    for given in inputs:
        if given is None:
            continue
        p = resolved(Path(str(given)))
        if p in (target, beside):
            raise VservoError(f"--out {out}: that is the input {given}; write somewhere else")
