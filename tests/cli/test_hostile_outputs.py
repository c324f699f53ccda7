"""Outputs only to regular files and folders, and inputs only from regular files (issue 26): a
device, a FIFO or an input named as an output is exit 2 with one line, and nothing is touched."""

import os
import stat
from pathlib import Path

import pytest

from tests.helpers import run_vservo

ROOT = Path(__file__).resolve().parents[2]
MIRE2 = "/usr/share/visp-images-data/ViSP-images/mire-2/image.%04d.pgm"


def one_line_exit_2(r, needle: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, r.stderr


@pytest.fixture
def tracks(tmp_path) -> Path:
    path = tmp_path / "tracks.csv"
    path.write_text("frame,t,dot,u,v,area,status\n" + "".join(
        f"0,0.0,{k},{u},{v},20,tracked\n" for k, (u, v) in enumerate([(100, 100), (200, 100), (200, 200), (100, 200), (150, 150)])
    ))  # fmt: skip
    return path


@pytest.mark.parametrize("device", ["/dev/null", "/dev/full"])
@pytest.mark.parametrize("option", ["--out", "--mcap"])
def test_a_device_as_an_output_is_refused_and_left_a_device(tracks, tmp_path, device, option):
    """`vservo pose --out /dev/null` (or --mcap): exit 2 before any work; the device stays a device
    and no .meta.json appears beside it."""
    outs = {"--out": device, "--mcap": device}
    args = ["--out", outs["--out"] if option == "--out" else tmp_path / "poses.csv"]
    if option == "--mcap":
        args += ["--mcap", device]
    r = run_vservo("pose", tracks, "--target", "mire2", "--camera", ROOT / "calib" / "mire2.ros.yaml", *args)
    one_line_exit_2(r, "a character device; vservo writes only regular files")
    assert stat.S_ISCHR(os.stat(device).st_mode) and not Path(device + ".meta.json").exists()


def test_a_device_as_an_output_folder_is_refused(tmp_path):
    r = run_vservo("replay", "paper-table2-trans", "--set", "max_iterations=3", "--out", "/dev/null")
    one_line_exit_2(r, "/dev/null: a character device, not a folder")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_replay_refuses_its_scenario_as_the_mcap(tmp_path):
    """`replay s.yaml --mcap s.yaml` would write MCAP bytes over the scenario: exit 2, the file as it was."""
    scenario = tmp_path / "s.yaml"
    scenario.write_text("extends: paper-table2-trans\nmax_iterations: 3\n")
    before = scenario.read_bytes()
    r = run_vservo("replay", scenario, "--out", tmp_path / "r", "--mcap", scenario)
    one_line_exit_2(r, "that is the input")
    assert scenario.read_bytes() == before and not (tmp_path / "r").exists()


def test_overlays_into_the_source_folder_are_refused(tmp_path, visp_images):
    """--overlay naming the folder the frames are read from would add frames to the source."""
    frames = tmp_path / "imgs"
    frames.mkdir()
    for k in range(1, 4):
        (frames / f"image.{k:04d}.pgm").write_bytes((visp_images / f"mire-2/image.{k:04d}.pgm").read_bytes())
    r = run_vservo("track", frames, "--target", "mire2", "--out", tmp_path / "t.csv", "--overlay", frames)
    one_line_exit_2(r, "holds the source's frames")
    assert sorted(p.name for p in frames.iterdir()) == [f"image.{k:04d}.pgm" for k in range(1, 4)]


@pytest.mark.parametrize("what", ["camera", "target"])
def test_a_fifo_or_a_device_as_an_input_is_refused_at_once(tracks, tmp_path, what):
    """A FIFO or /dev/zero where a camera or target file is read would block or read for ever."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for bad, kind in ((fifo, "a FIFO"), ("/dev/zero", "a character device")):
        camera = bad if what == "camera" else ROOT / "calib" / "mire2.ros.yaml"
        target = bad if what == "target" else "mire2"
        r = run_vservo("pose", tracks, "--target", target, "--camera", camera, "--out", tmp_path / "p.csv")
        one_line_exit_2(r, f"{bad}: {kind}, not a file")


def test_an_input_over_its_size_limit_is_refused(tracks, tmp_path):
    camera = tmp_path / "big.yaml"
    camera.write_text("#" * (2 << 20))
    r = run_vservo("pose", tracks, "--target", "mire2", "--camera", camera, "--out", tmp_path / "p.csv")
    one_line_exit_2(r, "a camera file is at most 1 MB")


@pytest.mark.parametrize(
    "args,needle",
    [
        (["tolerance", "paper-table1", "--target-mm", "-1"], "--target-mm -1.0: a target is a positive, finite error"),
        (["tolerance", "paper-table1", "--target-mm", "0"], "--target-mm 0.0: a target is a positive"),
        (["tolerance", "paper-table1", "--target-mm", "nan"], "'--target-mm': nan is not a finite number"),
        (["tolerance", "paper-table1", "--target-deg", "inf"], "'--target-deg': inf is not a finite number"),
        (["tolerance", "paper-table1", "--seed", "-1"], "--seed': -1 is not in the range x>=0"),
        (["sweep", "paper-table2-trans", "--vary", "camera_error=0,0.1", "--seed", "-5"], "--seed': -5 is not in the range x>=0"),
        (["replay", "paper-table2-trans", "--set", "seed=-1"], "seed: Input should be greater than or equal to 0"),
        (["replay", "paper-table2-trans", "--set", "dt=.inf"], "dt: Input should be a finite number"),
        (["replay", "paper-table2-trans", "--set", "pixel_noise=.inf"], "pixel_noise: Input should be a finite number"),
        (["replay", "paper-table2-trans", "--set", "q0=[0,0,.nan,0,0,0]"], "q0.2: Input should be a finite number"),
    ],
)
def test_nonsense_values_are_refused_where_they_enter(tmp_path, args, needle):
    """Values validated where they enter (issue 26, 11): exit 2 naming the option or key, no run made."""
    r = run_vservo(*args, "--out", tmp_path / "out")
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "times,needle",
    [
        (["inf", "0.04"], "t = inf is not a finite time"),
        (["nan", "0.04"], "t = nan is not a finite time"),
        (["0.08", "0.04"], "frame 1 at t = 0.04 comes before the previous frame (0.08)"),
    ],
)
def test_tracks_with_times_not_finite_or_going_back_are_refused(tmp_path, times, needle):
    tracks = tmp_path / "tracks.csv"
    rows = [f"{f},{t},{k},{100 + 50 * k},{100 + 20 * (k % 2)},20,tracked\n" for f, t in enumerate(times) for k in range(5)]
    tracks.write_text("frame,t,dot,u,v,area,status\n" + "".join(rows))
    r = run_vservo("pose", tracks, "--target", "mire2", "--camera", ROOT / "calib" / "mire2.ros.yaml",
                   "--out", tmp_path / "poses.csv")  # fmt: skip
    one_line_exit_2(r, needle)


def test_a_negative_focal_length_is_called_one(tmp_path):
    camera = tmp_path / "cam.yaml"
    text = (ROOT / "calib" / "camera.ros.yaml").read_text()
    camera.write_text(text.replace("data: [", "data: [-", 1))
    tracks = tmp_path / "tracks.csv"
    tracks.write_text("frame,t,dot,u,v,area,status\n0,0,0,1,1,20,tracked\n")
    r = run_vservo("pose", tracks, "--target", "mire2", "--camera", camera, "--out", tmp_path / "poses.csv")
    one_line_exit_2(r, "both must be positive")


@pytest.mark.parametrize(
    "args,needle",
    [
        (["replay", "paper-table2-trans", "--set", "errors.head.pan_offset=1e308"], "errors.head.pan_offset: Input should be less than or equal to 6.28"),
        (["replay", "paper-table2-trans", "--set", "gains.at_zero=1e308"], "gains.at_zero: Input should be less than or equal to 1000"),
        (["sweep", "paper-table2-trans", "--vary", "camera_error=0:1e308:1e-308"], "inf values, more than --max-runs"),
        (["synth", "paper-table2-trans", "--start-time", "1e308"], "'--start-time': 1e+308 is not in the range 0<=x<=2147483647"),
        (["report", "--tolerance-samples", "-1"], "'--tolerance-samples': -1 is not in the range 0<=x<=1024"),
        (["sweep", "paper-table2-trans", "--vary", "camera_error=0,0.1", "--executor", "dask", "--scheduler", "garbage"],
         "--scheduler garbage: cannot reach the Dask scheduler"),
        (["calibrate", "intrinsics", ROOT / "calib" / "rig.yaml", "--pattern", "circles", "--rows", "6", "--cols", "6",
          "--spacing", "inf"], "'--spacing': inf is not a finite number"),
    ],
)
def test_values_that_were_internal_errors_are_refused_and_leave_nothing(tmp_path, args, needle):
    """Each was an internal error (exit 1) or left a file (issue 26, 5): now exit 2, one line, no output."""
    if "dask" in args:
        pytest.importorskip("distributed")
    out = tmp_path / "out"
    r = run_vservo(*args, "--out", out)
    one_line_exit_2(r, needle)
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == []


def _frames(tmp_path: Path, visp_images: Path) -> Path:
    frames = tmp_path / "imgs"
    frames.mkdir()
    for k in range(1, 4):
        (frames / f"image.{k:04d}.pgm").write_bytes((visp_images / f"mire-2/image.{k:04d}.pgm").read_bytes())
    return frames


@pytest.mark.parametrize(
    ("source", "out"),
    [("imgs", "imgs/image.0001.pgm"), ("imgs", "imgs/new.png"), ("imgs/image.%04d.pgm", "imgs/image.0002.pgm"),
     ("imgs/image.%04d.pgm", "imgs/image.0009.pgm"), ("imgs/*.pgm", "imgs/image.0003.pgm"), ("imgs/*.pgm", "imgs/x.pgm")],
)  # fmt: skip
def test_an_output_among_the_frames_of_the_source_is_refused(tmp_path, visp_images, source, out):
    """`track SOURCE --out F` where F is one of the frames of a folder, a pattern or a glob, or a name
    the source would read as a frame next time: exit 2 before any work, every frame as it was and
    nothing added; a table beside the frames (imgs/tracks.csv) is no frame and is written."""
    frames = _frames(tmp_path, visp_images)
    before = {p.name: p.read_bytes() for p in frames.iterdir()}
    init = ["--init", ROOT / "calib" / "mire2-init.csv", "--camera", ROOT / "calib" / "mire2.ros.yaml", "--last", "1"]
    r = run_vservo("track", tmp_path / source, "--target", "mire2", *init, "--out", tmp_path / out)
    one_line_exit_2(r, "that is, or would be read as, a frame of")
    assert {p.name: p.read_bytes() for p in frames.iterdir()} == before
    table = run_vservo("track", tmp_path / source, "--target", "mire2", *init, "--out", frames / "tracks.csv")
    assert table.returncode == 0, table.stderr
    assert (frames / "tracks.csv").read_text().count("\n") == 11  # the header and the 10 dots of frame 0


def test_calibrate_refuses_to_draw_over_its_images(tmp_path, visp_images):
    """`calibrate intrinsics g … --overlay g` would draw the overlays over the images calibrated from."""
    views = tmp_path / "g"
    views.mkdir()
    for k in range(1, 4):
        name = f"grid36-{k:02d}.pgm"
        (views / name).write_bytes((visp_images / "calibration" / name).read_bytes())
    before = {p.name: p.read_bytes() for p in views.iterdir()}
    r = run_vservo("calibrate", "intrinsics", views, "--pattern", "circles", "--rows", "6", "--cols", "6",
                   "--spacing", "0.034", "--out", tmp_path / "c.yaml", "--overlay", views)  # fmt: skip
    one_line_exit_2(r, "--overlay")
    assert {p.name: p.read_bytes() for p in views.iterdir()} == before and not (tmp_path / "c.yaml").exists()


@pytest.mark.parametrize("command", ["pose", "joints"])
def test_two_outputs_naming_one_file_are_refused(tracks, tmp_path, command):
    """`pose … --out p.csv --mcap p.csv` (and `joints`): one would replace the other; exit 2 naming
    both options, nothing written."""
    p = tmp_path / "p.csv"
    if command == "pose":
        args = ["pose", tracks, "--target", "mire2", "--camera", ROOT / "calib" / "mire2.ros.yaml"]
    else:
        args = ["joints", tracks, "--robot", "gantry6", "--rig", ROOT / "calib" / "rig.yaml"]
    r = run_vservo(*args, "--out", p, "--mcap", p)
    one_line_exit_2(r, "--out names the same file")
    assert not p.exists()


@pytest.mark.parametrize("where", ["input", "out"])
def test_a_symlink_loop_is_a_sentence(tracks, tmp_path, where):
    """A symlink loop as an input or as --out: exit 2 naming it, no traceback."""
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    source, out = (tmp_path / "a", tmp_path / "p.csv") if where == "input" else (tracks, tmp_path / "a")
    r = run_vservo("pose", source, "--target", "mire2", "--camera", ROOT / "calib" / "mire2.ros.yaml", "--out", out)
    one_line_exit_2(r, "a symlink loop")
