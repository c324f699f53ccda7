"""The command line's global behaviour: version, help, and the error policy."""

import pytest

from tests.conftest import run_vservo
from vservo_cli import __version__


def test_version_prints_the_package_version():
    """`vservo --version` prints the installed distribution's version."""
    r = run_vservo("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"vservo {__version__}"


COMMANDS = ["calibrate", "track", "pose", "joints", "replay", "sweep", "synth", "report"]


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
