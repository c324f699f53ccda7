"""The `vservo` command: global options, the error policy, and the subcommands."""

import importlib
import os
import sys
import warnings

import typer

from vservo_cli.cli.common import state
from vservo_cli.core import interrupts
from vservo_cli.core.errors import FAILED, INTERRUPTED, USAGE, InterruptError, VservoError, VservoWarning

app = typer.Typer(
    name="vservo",
    help="Eye-to-hand visual servoing of manipulators without joint sensors "
    "(Marchand, Chaumette, Spindler, Perrier, IJRR 2002).\n\n"
    "Examples: vservo report (the paper's Tables 1-2 into reports/paper/); "
    "vservo replay paper-table2-trans --set camera_error=0.2 --out run/",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)
COMMANDS = {  # each command's line in `vservo --help` (45 characters at most, or click cuts it)
    "calibrate": "Camera and rig from images of a pattern.",
    "track": "Follow the target through a recording.",
    "pose": "The target's pose in every tracked frame.",
    "joints": "The arm's joints from the poses (its IGM).",
    "replay": "A scenario in closed loop, with plots.",
    "sweep": "A scenario over a grid of errors.",
    "synth": "A scenario rendered into a recording.",
    "report": "The paper's suite: report.md and .html.",
    "tolerance": "How rough may the calibration be?",
}


def _listed() -> None:
    """A command as `vservo --help` lists it (a command run is registered with its module)."""


def _register(argv: list[str]) -> None:
    """The subcommand named in ``argv`` alone, from its module: a command imports what it uses, and
    typer builds its options alone; without one (`vservo --help`), every command's line."""
    named = next((a for a in argv if not a.startswith("-")), None)
    if named not in COMMANDS:
        for name, line in COMMANDS.items():
            app.command(name, help=line)(_listed)
        return
    module = importlib.import_module(f"vservo_cli.cli.{named}")
    if named == "calibrate":  # a group of its own
        app.add_typer(module.app, name=named)
    else:
        app.command(named)(getattr(module, named))


def _version(value: bool) -> None:
    if value:
        from vservo_cli import __version__

        print(f"vservo {__version__}")
        raise typer.Exit()


@app.callback()
def _global(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version."
    ),
    debug: bool = typer.Option(False, "--debug", help="Show the traceback of an error."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress or information on stderr."),
) -> None:
    state["debug"], state["quiet"] = debug, quiet


def _one_line(text: str) -> str:
    """A message folded into one line (a library's may span several)."""
    return " ".join(line.strip() for line in text.splitlines() if line.strip())


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    if not state["quiet"]:
        print(f"vservo: warning: {_one_line(str(message))}", file=sys.stderr)


def _quiet_libraries() -> None:
    """Only vservo's own warnings reach the user; numpy's, OpenCV's and the others' with --debug."""
    warnings.showwarning = _show_warning
    if "--debug" not in sys.argv[1:]:
        os.environ.setdefault("OPENCV_LOG_LEVEL", "SILENT")  # read when cv2 is first imported
        # multiprocessing's resource tracker outlives a parent killed with SIGKILL, and cleans up
        # the pool's semaphores as it should; its warning that it did is not the user's business
        os.environ.setdefault("PYTHONWARNINGS", "ignore:resource_tracker:UserWarning")
        warnings.simplefilter("ignore")
        warnings.simplefilter("default", VservoWarning)


def _fail(message: str, code: int) -> None:
    """One line on stderr and the exit code; with --debug the traceback first, same code."""
    interrupts.finished()  # what is said is what happened: no signal cuts the line or the exit now
    if state["debug"]:
        import traceback

        traceback.print_exc()
    print(f"vservo: {_one_line(message)}", file=sys.stderr)
    if code == INTERRUPTED:
        interrupts.kill_children()  # no worker left for the exit to wait for
        # Everything kept is on disk (written atomically). CPython would turn the exit into a death by
        # SIGINT (-2) had the KeyboardInterrupt crossed an exec of a string (an import's, cv2's):
        # leave with the documented code itself.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


def main() -> None:
    """Console entry point: one stderr line and the documented exit code for every error.

    Bad usage is one line naming the option (exit 2); errors raised by the work are one line naming
    the file, frame or key; Ctrl-C is one line saying what was kept (exit 130).
    """
    _quiet_libraries()
    interrupts.install()
    try:
        _register(sys.argv[1:])  # imports the command's modules: a Ctrl-C there is an interruption too
        code = app(standalone_mode=False)
    except typer.Abort:
        _fail("error: aborted (end of input)", FAILED)
    except typer.TyperException as e:  # typer's (vendored click's) usage errors
        if type(e).__name__ == "NoArgsIsHelpError":  # `vservo` alone, or a group alone: the help
            e.show()
            sys.exit(0)
        where = f" (see {e.ctx.command_path} --help)" if getattr(e, "ctx", None) else ""
        _fail(f"error: {e.format_message()}{where}", getattr(e, "exit_code", USAGE))
    except InterruptError as e:
        _fail(f"interrupted; {e}", e.exit_code)
    except VservoError as e:
        _fail(f"error: {e}", e.exit_code)
    except KeyboardInterrupt:  # outside a command's own handling
        _fail("interrupted", INTERRUPTED)
    except OSError as e:  # the system refused (a read-only disk, a permission): the user's to fix
        where = f"{e.filename}: " if e.filename else ""
        _fail(f"error: {where}{e.strerror or e}", USAGE)
    except Exception as e:
        first = str(e).splitlines()[0] if str(e) else ""
        _fail(f"internal error: {type(e).__name__}: {first} (run with --debug for the traceback)", FAILED)
    if code == INTERRUPTED and interrupts.interrupted():  # typer turned a Ctrl-C into exit 130
        _fail("interrupted", INTERRUPTED)
    # the work is done and written: a late Ctrl-C or SIGTERM changes nothing (and must not kill the teardown)
    interrupts.finished()
    sys.exit(code if isinstance(code, int) else 0)
