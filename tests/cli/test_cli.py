"""The command line's global behaviour: version, help, and the error policy."""

import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import run_vservo
from vservo_cli import __version__


def test_version_prints_the_package_version():
    """`vservo --version` prints the installed distribution's version."""
    r = run_vservo("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"vservo {__version__}"


COMMANDS = ["calibrate", "track", "pose", "joints", "replay", "sweep", "synth", "report", "tolerance"]


def test_the_listing_is_of_the_commands_that_run():
    """`vservo --help` lists from a table without importing a command; each listed name, run,
    is its module's command with its own options."""
    from vservo_cli.cli import main

    assert list(main.COMMANDS) == COMMANDS
    assert all(len(line) <= 45 for line in main.COMMANDS.values())  # click cuts longer ones
    r = run_vservo("pose", "--help")
    assert r.returncode == 0 and "--method" in r.stdout and "vservo pose" in r.stdout.replace("vservo_cli", "vservo")


def modules_after(*argv: str) -> set[str]:
    """The modules a `vservo ARGV` process has imported when it ends."""
    code = (
        "import atexit, sys\n"
        "atexit.register(lambda: sys.__stderr__.write('MODULES ' + ' '.join(sorted(sys.modules)) + '\\n'))\n"
        f"sys.argv = ['vservo', *{list(argv)!r}]\n"
        "from vservo_cli.cli.main import main\n"
        "main()\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    line = next(x for x in r.stderr.splitlines() if x.startswith("MODULES "))
    return set(line.split()[1:])


def test_a_command_imports_what_it_uses(tmp_path, visp_images):
    """`vservo --help` imports no command and no NumPy; `vservo track … --poses` no other command,
    no scenario machinery or simulator (its files-in, files-out pipeline alone of experiment/), no
    Pinocchio, SciPy, matplotlib or pandas (measured: benchmarks/README.md)."""
    listing = modules_after("--help")
    assert not {m for m in listing if m.startswith("vservo_cli.cli.") and m != "vservo_cli.cli.main"} - {
        "vservo_cli.cli.common"
    }
    assert "numpy" not in listing
    calib = Path(__file__).resolve().parents[2] / "calib"
    used = modules_after(
        "-q", "track", str(visp_images / "mire-2/image.%04d.pgm"), "--target", "mire2", "--camera",
        str(calib / "mire2.ros.yaml"), "--init", str(calib / "mire2-init.csv"), "--last", "20",
        "--out", str(tmp_path / "t.csv"), "--poses", str(tmp_path / "p.csv"),
    )  # fmt: skip
    assert "vservo_cli.cli.track" in used and "pyarrow" in used
    heavy = {"pinocchio", "scipy", "matplotlib", "pandas", "SALib", "vservo_cli.cli.pose"}
    experiments = {m for m in used if m.startswith(("vservo_cli.experiment", "vservo_cli.sim"))}
    assert not heavy & used and experiments <= {"vservo_cli.experiment", "vservo_cli.experiment.pipeline"}


@pytest.mark.slow
def test_help_lists_the_commands_with_an_example():
    """`vservo --help` names every command of the design and shows examples; each command's own
    --help has an example too."""
    r = run_vservo("--help")
    assert r.returncode == 0
    assert all(c in r.stdout for c in COMMANDS) and "Examples:" in r.stdout
    for c in [*COMMANDS[1:], "calibrate intrinsics", "calibrate rig"]:
        r = run_vservo(*c.split(), "--help")
        assert r.returncode == 0 and "Example:" in r.stdout, c


@pytest.mark.slow
def test_an_error_is_one_line_without_traceback_and_debug_shows_it(tmp_path):
    """A missing input is exit 2 and one stderr line; with --debug the traceback comes too."""
    args = [
        "calibrate",
        "intrinsics",
        "nope.pgm",
        "--pattern",
        "circles",
        "--rows",
        "6",
        "--cols",
        "6",
        "--spacing",
        "0.03",
        "--out",
        "c.yaml",
    ]
    r = run_vservo(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == ["vservo: error: nope.pgm: no such file or folder"]
    r = run_vservo("--debug", *args, cwd=tmp_path)
    assert "Traceback" in r.stderr and "VservoError" in r.stderr


def test_unknown_option_value_is_a_usage_error():
    """A value outside an option's choices is exit 2 naming the option."""
    r = run_vservo(
        "calibrate",
        "intrinsics",
        "x.pgm",
        "--pattern",
        "hexagons",
        "--rows",
        "6",
        "--cols",
        "6",
        "--spacing",
        "0.03",
        "--out",
        "c.yaml",
    )
    assert r.returncode == 2 and "--pattern" in r.stderr and "Traceback" not in r.stderr
