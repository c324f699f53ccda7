"""Any bytes where a table, a scenario, a target or a camera file is read: exit 0, 1 or 2 with one
line on stderr, never a traceback or an internal error.

The command runs in this process (a subprocess per example would take a second each); its global
state — the SIGINT handler, the warning filters — is restored after each run.
"""

import contextlib
import io
import signal
import sys
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import TRACKS
from vservo_cli.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
POSES = b"frame,t,tx,ty,tz,tux,tuy,tuz,n_points,rms_px,status\n0,0.0,0.01,0.02,0.8,0.1,0.2,0.3,5,0.1,ok\n"
SCENARIO = (ROOT / "datasets" / "scenarios" / "paper-table2-trans.yaml").read_bytes()
TARGET = (ROOT / "datasets" / "targets" / "mire2.yaml").read_bytes()
CAMERAS = {s: (ROOT / "calib" / f"camera.{s}").read_bytes() for s in ("ros.yaml", "opencv.xml", "visp.xml")}


def run(*args) -> tuple[int, str]:
    """`vservo ARGS` in this process: its exit code and stderr."""
    err = io.StringIO()
    argv, handler = sys.argv, signal.getsignal(signal.SIGINT)
    sys.argv = ["vservo", *map(str, args)]
    try:
        with (
            warnings.catch_warnings(),
            contextlib.redirect_stderr(err),
            contextlib.redirect_stdout(io.StringIO()),
        ):
            main()
        code = 0
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    finally:
        sys.argv = argv
        signal.signal(signal.SIGINT, handler)
    return code, err.getvalue()


def assert_clean(code: int, stderr: str) -> None:
    """Exit 0/1/2; a failure is one `vservo: error:` line (beside progress lines and warnings)."""
    errors = [line for line in stderr.splitlines() if line.startswith("vservo: error:")]
    assert code in (0, 1, 2), stderr
    assert "Traceback" not in stderr and "internal error" not in stderr, stderr
    assert len(errors) == (code != 0), stderr


def mutated(valid: bytes):
    """Bytes near a valid file (cut, a byte changed, a line repeated) or anything at all."""
    cut = st.integers(0, len(valid)).map(lambda n: valid[:n])
    flip = st.tuples(st.integers(0, len(valid) - 1), st.integers(0, 255)).map(
        lambda p: valid[: p[0]] + bytes([p[1]]) + valid[p[0] + 1 :]
    )
    splice = st.tuples(st.integers(0, len(valid)), st.binary(max_size=20)).map(
        lambda p: valid[: p[0]] + p[1] + valid[p[0] :]
    )
    return st.one_of(cut, flip, splice, st.binary(max_size=200), st.text(max_size=200).map(str.encode))


FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(data=mutated(TRACKS))
def test_tracks_table(tmp_path, data):
    (tmp_path / "tracks.csv").write_bytes(data)
    assert_clean(
        *run(
            "pose",
            tmp_path / "tracks.csv",
            "--target",
            "mire2",
            "--camera",
            ROOT / "calib" / "mire2.ros.yaml",
            "--out",
            tmp_path / "poses.csv",
        )
    )


@FUZZ
@given(data=mutated(POSES))
def test_poses_table(tmp_path, data):
    (tmp_path / "poses.csv").write_bytes(data)
    assert_clean(
        *run(
            "joints",
            tmp_path / "poses.csv",
            "--robot",
            "gantry6",
            "--rig",
            ROOT / "calib" / "rig.yaml",
            "--out",
            tmp_path / "joints.csv",
        )
    )


@pytest.mark.slow
@FUZZ
@given(data=mutated(b"frame,pan,tilt\n0,0.1,-0.2\n"))
def test_pantilt_table(tmp_path, data):
    (tmp_path / "poses.csv").write_bytes(POSES)
    (tmp_path / "pantilt.csv").write_bytes(data)
    assert_clean(
        *run(
            "joints",
            tmp_path / "poses.csv",
            "--robot",
            "gantry6",
            "--rig",
            ROOT / "calib" / "rig.yaml",
            "--pantilt",
            tmp_path / "pantilt.csv",
            "--out",
            tmp_path / "joints.csv",
        )
    )


@pytest.mark.slow
@FUZZ
@given(data=mutated(SCENARIO))
def test_scenario_file(tmp_path, data):
    """A mutation that is still a valid scenario runs one iteration of its loop."""
    (tmp_path / "s.yaml").write_bytes(data)
    assert_clean(*run("replay", tmp_path / "s.yaml", "--set", "max_iterations=1", "--out", tmp_path / "r"))


@FUZZ
@given(data=mutated(TARGET))
def test_target_file(tmp_path, data):
    (tmp_path / "tracks.csv").write_bytes(TRACKS)
    (tmp_path / "target.yaml").write_bytes(data)
    assert_clean(
        *run(
            "pose",
            tmp_path / "tracks.csv",
            "--target",
            tmp_path / "target.yaml",
            "--camera",
            ROOT / "calib" / "mire2.ros.yaml",
            "--out",
            tmp_path / "poses.csv",
        )
    )


@pytest.mark.slow
@pytest.mark.parametrize("suffix", list(CAMERAS))
def test_camera_file(tmp_path_factory, suffix):
    @FUZZ
    @given(data=mutated(CAMERAS[suffix]))
    def check(data):
        folder = tmp_path_factory.mktemp("camera")
        (folder / "tracks.csv").write_bytes(TRACKS)
        (folder / f"camera.{suffix}").write_bytes(data)
        assert_clean(
            *run(
                "pose",
                folder / "tracks.csv",
                "--target",
                "mire2",
                "--camera",
                folder / f"camera.{suffix}",
                "--out",
                folder / "poses.csv",
            )
        )

    check()


MIRE2_FRAME = Path("/usr/share/visp-images-data/ViSP-images/mire-2/image.0001.pgm")


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".pgm", ".png"])
def test_image_file(tmp_path_factory, visp_images, suffix):
    """Bytes near one of ViSP's frames (its PGM, or the same as a PNG), headers included: a frame
    that decodes, a lost frame, or one line — never OpenCV's assertion."""
    import cv2

    frame = cv2.imread(str(MIRE2_FRAME), cv2.IMREAD_GRAYSCALE)
    valid = MIRE2_FRAME.read_bytes()[:4096] if suffix == ".pgm" else cv2.imencode(".png", frame[:64, :64])[1].tobytes()

    claims = st.tuples(st.integers(0, 10**6), st.integers(0, 10**6)).map(
        lambda wh: f"P5\n{wh[0]} {wh[1]}\n255\n".encode() + bytes(256)
    )  # a header claiming any size over a few bytes of pixels

    @FUZZ
    @given(data=st.one_of(mutated(valid), claims))
    def check(data):
        folder = tmp_path_factory.mktemp("image")
        (folder / f"frame{suffix}").write_bytes(data)
        assert_clean(*run("track", folder / f"frame{suffix}", "--target", "mire2", "--out", folder / "t.csv"))

    check()
