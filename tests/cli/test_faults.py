"""Faults and bad input, each case of the adversarial review (issue 15) with its outcome.

| case | outcome |
|---|---|
| Ctrl-C, once or twice, to report / sweep / tolerance / synth | exit 130 in < 5 s, one line, resumable (tests/cli/test_interrupts.py, tests/experiment/test_sweep.py) |
| replay, target out of view at the start (`pantilt0`, `camera_error=1e6`) | `target-lost`, summary.json, exit 1 |
| replay, `pan_axis: [0, 0, 0]` | exit 2 naming the key |
| synth of a run that records nothing | exit 1, nothing left (not even the folder) |
| sweep `0:1000000:0.0001` | exit 2: more than --max-runs, before building it |
| sweep `0:0.4`, `nan:1:0.1`, `0,-2`, `0,abc` | exit 2 naming the value |
| sweep `--workers 0`, `--samples 0` | exit 2 |
| sweep resumed with 1e-05 written 0.00001 | matched, not rerun |
| results.csv cut short / garbage | the cut row rerun / exit 2 naming the file |
| calibrate rig, 1000 poses | fitted (the axis check is linear in the poses) |
| camera file of another size than the images | exit 2 |
| camera file: negative width, infinite distortion | exit 2 naming the camera file |
| tracks.csv: NaN u, a frame twice, frames out of order, an unknown status | the dot dropped with a warning naming the line / exit 2 naming the line |
| `--q0 nan,…` | exit 2 |
| pantilt.csv in degrees (pan = 90) | exit 2: beyond ±2π, degrees? |
| the same calibration image four times | exit 2 naming the repeat |
| `--out` equal to an input | exit 2, the input untouched |
| a folder here named like a built-in | the built-in, with a warning naming both |
| a usage error | one line, exit 2 |
| a corrupt frame (OpenCV's own log) | vservo's one warning, no `[ WARN` / `[ERROR` line |
| `--out` under a regular file | exit 2: "... is a file" |
| a write that fails | no `.tmp` left |
| `--debug` on a bad input | the traceback, and still exit 2 |
| `--init auto` on a symmetric target | exit 1: "symmetric" |
"""

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import run_vservo

ROOT = Path(__file__).resolve().parents[2]
MIRE = Path("/usr/share/visp-images-data/ViSP-images/mire-2/image.%04d.pgm")
CAM = ROOT / "calib" / "mire2.ros.yaml"
RIG = ROOT / "calib" / "rig.yaml"
TRACK_HEAD = "frame,t,dot,u,v,area,status\n"


def tracks(*frames: str) -> str:
    """A tracks.csv of mire2's five dots per frame, from ``"frame:status"`` items (u, v of the
    init clicks)."""
    uv = [(215.4, 166.8), (242.4, 248.1), (93.0, 266.0), (85.3, 178.8), (159.6, 212.8)]
    rows = []
    for item in frames:
        f, _, status = item.partition(":")
        rows += [f"{f},{f}.0,{d},{u},{v},30,{status or 'tracked'}\n" for d, (u, v) in enumerate(uv)]
    return TRACK_HEAD + "".join(rows)


def pose_cmd(tmp: Path, table: str) -> list:
    (tmp / "tracks.csv").write_text(table)
    return ["pose", tmp / "tracks.csv", "--target", "mire2", "--camera", CAM, "--out", tmp / "poses.csv"]


def camera_with(tmp: Path, old: str, new: str) -> Path:
    (tmp / "cam.yaml").write_text(CAM.read_text().replace(old, new))
    return tmp / "cam.yaml"


SWEEP = ["sweep", "paper-table2-rot"]
CASES = {
    # name: (arguments made in tmp, exit code, a piece of the one error line)
    "replay pantilt0 away": (lambda t: ["replay", "paper-table1", "--set", "pantilt0=[1.5,0]", "--out", t / "r"], 1, "target-lost"),
    "replay camera_error=1e6": (lambda t: ["replay", "paper-table1", "--set", "camera_error=1e6", "--out", t / "r"], 1, "target-lost"),
    "replay zero pan axis": (lambda t: ["replay", "paper-table1", "--set", "rig.pantilt.pan_axis=[0,0,0]", "--out", t / "r"], 2, "pan_axis"),
    "synth records nothing": (lambda t: ["synth", "paper-table1", "--set", "pantilt0=[1.5,0]", "--out", t / "s"], 1, "recorded nothing"),
    "sweep 10^10 runs": (lambda t: [*SWEEP, "--vary", "camera_error=0:1000000:0.0001", "--out", t / "w"], 2, "more than --max-runs"),
    "sweep range without step": (lambda t: [*SWEEP, "--vary", "camera_error=0:0.4", "--out", t / "w"], 2, "start:stop:step"),
    "sweep nan bound": (lambda t: [*SWEEP, "--vary", "camera_error=nan:1:0.1", "--out", t / "w"], 2, "finite"),
    "sweep value out of range": (lambda t: [*SWEEP, "--vary", "camera_error=0,-2", "--out", t / "w"], 2, "camera_error=-2"),
    "sweep value not a number": (lambda t: [*SWEEP, "--vary", "camera_error=0,abc", "--out", t / "w"], 2, '"abc"'),
    "sweep no workers": (lambda t: [*SWEEP, "--vary", "camera_error=0", "--workers", "0", "--out", t / "w"], 2, "--workers"),
    "sweep no samples": (lambda t: [*SWEEP, "--vary", "camera_error=0,1", "--samples", "0", "--out", t / "w"], 2, "--samples"),
    "camera size not the images'": (lambda t: ["track", MIRE, "--target", "mire2", "--camera", camera_with(t, "image_width: 384", "image_width: 640"), "--init", ROOT / "calib" / "mire2-init.csv", "--last", "2", "--out", t / "t.csv"], 2, "640 x 288"),
    "camera negative width": (lambda t: [*pose_cmd(t, tracks("0"))[:5], "--camera", camera_with(t, "image_width: 384", "image_width: -384"), "--out", t / "p.csv"], 2, "cam.yaml"),
    "camera infinite distortion": (lambda t: [*pose_cmd(t, tracks("0"))[:5], "--camera", camera_with(t, "data: [0.0,", "data: [.inf,"), "--out", t / "p.csv"], 2, "finite"),
    "tracks frame twice": (lambda t: pose_cmd(t, tracks("0", "1", "0")), 2, "tracks.csv:12: frame 0 a second time"),
    "tracks out of order": (lambda t: pose_cmd(t, tracks("1", "0")), 2, "tracks.csv:7: frame 0 after frame 1"),
    "tracks unknown status": (lambda t: pose_cmd(t, tracks("0:found")), 2, "tracks.csv:2: column 'status' holds 'found'"),
    "q0 not a number": (lambda t: ["joints", t / "p.csv", "--robot", "gantry6", "--rig", RIG, "--q0", "nan,0,0,0,0,0", "--out", t / "j.csv"], 2, "--q0"),
    "usage error": (lambda t: ["sweep", "paper-table1", "--bogus"], 2, "No such option: --bogus"),
    "out under a file": (lambda t: [*pose_cmd(t, tracks("0"))[:-1], t / "tracks.csv" / "poses.csv"], 2, "is a file and not a folder"),
    "init auto symmetric": (lambda t: ["track", MIRE, "--target", "mire2", "--init", "auto", "--out", t / "t.csv"], 1, "symmetric"),
}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_case(name, tmp_path, visp_images):
    make, code, needle = CASES[name]
    (tmp_path / "p.csv").write_text("frame,t,tx,ty,tz,tux,tuy,tuz,n_points,rms_px,status\n")
    r = run_vservo(*make(tmp_path))
    errors = [line for line in r.stderr.splitlines() if line.startswith("vservo: error:")]
    assert r.returncode == code, r.stderr
    assert len(errors) == 1 and needle in errors[0] and "Traceback" not in r.stderr, r.stderr


@pytest.mark.slow
def test_a_run_that_starts_blind_has_its_summary(tmp_path):
    """The target out of view at the start: a summary.json saying target-lost, no iteration."""
    run_vservo("replay", "paper-table1", "--set", "pantilt0=[1.5,0]", "--out", tmp_path / "r")
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["status"] == "target-lost" and summary["iterations"] == 0


@pytest.mark.slow
def test_a_failed_synth_leaves_nothing(tmp_path):
    assert (
        run_vservo("synth", "paper-table1", "--set", "pantilt0=[1.5,0]", "--out", tmp_path / "s").returncode
        == 1
    )
    assert list(tmp_path.iterdir()) == []


def test_a_dot_without_coordinates_is_dropped_and_named(tmp_path):
    """NaN u of one dot: that dot is left out of the frame's pose (four dots, not five), a warning
    names its line; the other frame keeps its five."""
    table = tracks("0", "1").replace("1,1.0,2,93.0,266.0", "1,1.0,2,nan,266.0")
    r = run_vservo(*pose_cmd(tmp_path, table))
    assert r.returncode == 0, r.stderr
    assert "tracks.csv:9: dot 2 of frame 1 has no finite u, v; dropped" in r.stderr
    rows = csv.DictReader((tmp_path / "poses.csv").read_text().splitlines())
    assert [int(row["n_points"]) for row in rows] == [5, 4]


def test_head_angles_in_degrees_are_refused(tmp_path):
    (tmp_path / "pantilt.csv").write_text("frame,pan,tilt\n0,90,0\n")
    (tmp_path / "poses.csv").write_text(
        "frame,t,tx,ty,tz,tux,tuy,tuz,n_points,rms_px,status\n0,0,0.01,0.02,0.8,0.1,0.2,0.3,5,0.1,ok\n"
    )
    r = run_vservo("joints", tmp_path / "poses.csv", "--robot", "gantry6", "--rig", RIG, "--pantilt",
                   tmp_path / "pantilt.csv", "--out", tmp_path / "j.csv")  # fmt: skip
    assert r.returncode == 2 and "pantilt.csv:2: pan = 90 is beyond ±2π" in r.stderr, r.stderr


def test_the_same_calibration_image_twice_is_refused(visp_images, tmp_path):
    image = visp_images / "calibration" / "grid36-01.pgm"
    copies = [shutil.copy(image, tmp_path / f"view{k}.pgm") for k in range(4)]
    r = run_vservo("calibrate", "intrinsics", *copies, "--pattern", "circles", "--rows", "6", "--cols", "6",
                   "--spacing", "0.034", "--out", tmp_path / "cam.yaml")  # fmt: skip
    assert r.returncode == 2 and "view1.pgm: the same image as" in r.stderr, r.stderr
    assert not (tmp_path / "cam.yaml").exists()


def test_out_naming_an_input_leaves_it_untouched(tmp_path):
    table = tracks("0")
    args = pose_cmd(tmp_path, table)
    r = run_vservo(*args[:-1], tmp_path / "tracks.csv")
    assert r.returncode == 2 and "that is the input" in r.stderr
    assert (tmp_path / "tracks.csv").read_text() == table


@pytest.mark.slow
def test_a_folder_named_like_a_builtin_does_not_shadow_it(tmp_path):
    (tmp_path / "paper-table2-trans").mkdir()
    r = run_vservo("replay", "paper-table2-trans", "--out", tmp_path / "r", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "a built-in scenario and a folder here; took the built-in" in r.stderr


@pytest.mark.slow
def test_debug_keeps_the_exit_code(tmp_path):
    r = run_vservo("--debug", "replay", "no-such-scenario", "--out", tmp_path / "r")
    assert r.returncode == 2 and "Traceback" in r.stderr and "vservo: error: no-such-scenario" in r.stderr


@pytest.mark.slow
def test_a_corrupt_frame_is_one_warning_of_ours(visp_images, tmp_path):
    """OpenCV logs its own complaint about an undecodable image: only vservo's warning is shown."""
    for k in range(1, 4):
        shutil.copy(MIRE.parent / f"image.{k:04d}.pgm", tmp_path / f"image.{k:04d}.pgm")
    (tmp_path / "image.0002.pgm").write_bytes(b"P5\n384 288\n255\n" + b"\0" * 100)
    r = run_vservo("track", tmp_path / "image.%04d.pgm", "--target", "mire2", "--camera", CAM, "--init",
                   ROOT / "calib" / "mire2-init.csv", "--out", tmp_path / "t.csv")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "[ WARN" not in r.stderr and "[ERROR" not in r.stderr
    assert (
        sum("vservo: warning: " in line and "image.0002.pgm" in line for line in r.stderr.splitlines()) == 1
    )


def test_a_failed_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    """A folder where the file goes is refused before anything is written; a rename that fails (the
    disk, the file system) leaves no temporary file."""
    import os

    from vservo_cli.core.errors import VservoError
    from vservo_cli.io.atomic import write_text

    (tmp_path / "table.csv").mkdir()
    with pytest.raises(VservoError, match="cannot write, it is a folder"):
        write_text(tmp_path / "table.csv", "x\n")
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]

    def no_rename(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", no_rename)
    with pytest.raises(VservoError, match=r"cannot write \(No space left on device"):
        write_text(tmp_path / "other.csv", "x\n")
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]


@pytest.mark.slow
def test_sweep_resume_matches_values_by_number(tmp_path):
    """Resumed with the same values written otherwise (1e-05 for 0.00001, 0.1 for 1e-1): nothing rerun."""
    first = run_vservo(
        *SWEEP, "--vary", "camera_error=0.00001,0.1", "--workers", "1", "--out", tmp_path, "--json"
    )
    again = run_vservo(
        *SWEEP, "--vary", "camera_error=1e-05,1e-1", "--workers", "1", "--out", tmp_path, "--json"
    )
    assert first.returncode == again.returncode == 0, again.stderr
    assert json.loads(first.stdout)["made"] == 2 and json.loads(again.stdout)["made"] == 0


@pytest.mark.slow
def test_sweep_reruns_a_row_cut_short_and_refuses_garbage(tmp_path):
    args = [*SWEEP, "--vary", "camera_error=0,0.1", "--workers", "1", "--out", tmp_path, "--json"]
    assert run_vservo(*args).returncode == 0
    results = tmp_path / "results.csv"
    whole = results.read_text()
    results.write_text(whole[: whole.rindex(",")])  # the last row loses its last cell and newline
    again = run_vservo(*args)
    assert json.loads(again.stdout)["made"] == 1 and results.read_text() == whole
    results.write_bytes(b"\xff\xfe\x00garbage")
    bad = run_vservo(*args)
    assert bad.returncode == 2 and "results.csv: not a results table" in bad.stderr, bad.stderr


@pytest.mark.slow
def test_rig_calibration_of_a_thousand_poses():
    """1000 poses (the axis-spread check is linear in the poses; before, every pair of pairs):
    fitted exactly, noise-free."""
    from tests.arms import rig_for_tests
    from vservo_cli.robot.calibration import calibrate_rig
    from vservo_cli.robot.model import fk, load_robot

    rng = np.random.default_rng(4)
    robot, rig = load_robot("gantry6"), rig_for_tests()
    qs = [rng.uniform(robot.lower * 0.6, robot.upper * 0.6) for _ in range(1000)]
    fit = calibrate_rig([rig.pt_M_m @ fk(robot, q) @ rig.e_M_o for q in qs], [fk(robot, q) for q in qs])
    np.testing.assert_allclose(fit.pt_M_m, rig.pt_M_m, atol=1e-6)
    assert math.isclose(float(np.median(fit.residual_mm)), 0.0, abs_tol=1e-3)
