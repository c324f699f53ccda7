"""The `vservo` command: global options, the error policy, and the subcommands."""

import sys
import warnings

import typer

from vservo_cli import __version__
from vservo_cli.cli import calibrate, joints, pose, replay, report, sweep, synth, tolerance, track
from vservo_cli.cli.common import state
from vservo_cli.errors import FAILED, VservoError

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
app.add_typer(calibrate.app, name="calibrate")
app.command("track")(track.track)
app.command("pose")(pose.pose)
app.command("joints")(joints.joints)
app.command("replay")(replay.replay)
app.command("sweep")(sweep.sweep)
app.command("synth")(synth.synth)
app.command("report")(report.report)
app.command("tolerance")(tolerance.tolerance)


def _version(value: bool) -> None:
    if value:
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


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    if not state["quiet"]:
        print(f"vservo: warning: {message}", file=sys.stderr)


def main() -> None:
    """Console entry point: one stderr line and the documented exit code for every error.

    Typer reports bad usage itself (exit 2); errors raised by the work are turned into one line here.
    """
    warnings.showwarning = _show_warning
    try:
        app()
    except VservoError as e:
        if state["debug"]:
            raise
        print(f"vservo: error: {e}", file=sys.stderr)
        sys.exit(e.exit_code)
    except Exception as e:
        if state["debug"]:
            raise
        print(
            f"vservo: internal error: {type(e).__name__}: {e} (run with --debug for the traceback)",
            file=sys.stderr,
        )
        sys.exit(FAILED)
