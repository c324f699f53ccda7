"""Hostile inputs that were internal errors (issue 26, 5): each is exit 2 with one line naming the
file and the limit or the fault, a per-frame status, or a warning that says what was kept."""

import csv
import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from tests.helpers import run_vservo, tmpfs
from tests.sequences import CAM, plate_poses, rendered, write_images
from vservo_cli.io.camera_file import write_camera
from vservo_cli.io.images import claimed_size
from vservo_cli.io.recording import RecordingWriter
from vservo_cli.io.target_file import load_target
from vservo_cli.sim.render import RenderOptions

ROOT = Path(__file__).resolve().parents[2]
CAMERA = ROOT / "calib" / "camera.ros.yaml"


def one_line_exit_2(r, needle: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, r.stderr


def table(path: Path) -> list[dict]:
    return list(csv.DictReader(path.read_text().splitlines()))


def png_claiming(width: int, height: int) -> bytes:
    """A PNG whose header (with its CRC right) claims width x height; its data is a few bytes."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


@pytest.fixture(scope="module")
def plate():
    return rendered(load_target("mire2"), plate_poses(12), RenderOptions(noise=2, texture=20))


@pytest.fixture
def given(plate, tmp_path) -> list:
    """The camera and the first frame's dots, as `vservo track` takes them."""
    write_camera(CAM, tmp_path / "cam.yaml")
    init = tmp_path / "init.csv"
    init.write_text("dot,u,v\n" + "".join(f"{k},{u},{v}\n" for k, (u, v) in enumerate(plate[1][0].centroids)))
    return ["--target", "mire2", "--camera", tmp_path / "cam.yaml", "--init", init]


def test_the_header_reader_reads_what_pngs_and_pgms_claim():
    assert claimed_size(png_claiming(60000, 123)) == (60000, 123)
    assert claimed_size(b"P5\n# a comment\n640 480\n255\n") == (640, 480)
    assert claimed_size(b"\xff\xd8\xff\xe0") is None  # JPEG: OpenCV's own limit guards it


@pytest.mark.parametrize(
    "name,data",
    [("huge.png", png_claiming(60000, 60000)), ("huge.pgm", b"P5\n60000 60000\n255\n" + b"\0" * 64),
     ("wide.png", png_claiming(70000, 10))],
    ids=["png", "pgm", "wide"],
)  # fmt: skip
def test_an_image_header_claiming_too_many_pixels_is_refused_before_decoding(tmp_path, name, data):
    """60000 x 60000 px would be 3.6 GB (OpenCV asserted); a side over 2¹⁶ is refused too."""
    (tmp_path / name).write_bytes(data)
    r = run_vservo("track", tmp_path / name, "--target", "mire2", "--out", tmp_path / "t.csv")
    one_line_exit_2(r, "the first frame cannot be decoded (its header claims")
    assert not (tmp_path / "t.csv").exists()


def test_a_huge_frame_inside_a_sequence_is_a_lost_frame(plate, given, tmp_path):
    """Per-frame trouble is a status: the bad frame is `lost`, the others tracked as before."""
    folder = write_images(tmp_path / "imgs", plate[0])
    good = run_vservo("track", folder, *given, "--out", tmp_path / "good.csv")
    assert good.returncode == 0, good.stderr
    (folder / "image.0005.png").write_bytes(png_claiming(60000, 60000))
    r = run_vservo("track", folder, *given, "--out", tmp_path / "t.csv")
    assert r.returncode == 0, r.stderr
    rows = table(tmp_path / "t.csv")
    assert {row["status"] for row in rows if row["frame"] == "5"} == {"lost"}
    before = [row for row in table(tmp_path / "good.csv") if int(row["frame"]) < 5]
    assert [row for row in rows if int(row["frame"]) < 5] == before


def test_a_pattern_with_another_conversion_is_refused(tmp_path):
    """`a%s_%03d.png` was a TypeError when a file matched it."""
    (tmp_path / "a_001.png").write_bytes(b"")
    r = run_vservo("track", "a%s_%03d.png", "--target", "mire2", "--out", "t.csv", cwd=tmp_path)
    one_line_exit_2(r, "a%s_%03d.png: a pattern needs one %d field")


@pytest.mark.parametrize(
    "sidecar,needle",
    [
        ("[" * 100_000 + "]" * 100_000, "cannot read the calibration's sidecar (nested too deeply)"),
        ('{"covariance": {"parameters": ["px"], "matrix": [[1, 2]]}}', "the covariance is not a finite square matrix"),
        ('{"covariance": {"parameters": ["px"], "matrix": [[NaN]]}}', "the covariance is not a finite square matrix"),
        ('["covariance"]', "no covariance"),
    ],
    ids=["deep", "not-square", "nan", "a-list"],
)
def test_a_deep_or_malformed_calibration_sidecar_is_refused(tmp_path, sidecar, needle):
    camera = tmp_path / "cam.yaml"
    camera.write_text(CAMERA.read_text())
    (tmp_path / "cam.meta.json").write_text(sidecar)
    rig = tmp_path / "rig.yaml"
    rig.write_text((ROOT / "calib" / "rig.yaml").read_text())
    (tmp_path / "rig.meta.json").write_text(json.dumps({"covariance": {"parameters": ["a"], "matrix": [[1.0]]}}))
    r = run_vservo("tolerance", "paper-table1", "--tolerances-from", camera, rig, "--out", tmp_path / "tol")
    one_line_exit_2(r, f"cam.meta.json: {needle}" if "nested" not in needle else needle)
    assert not (tmp_path / "tol").exists()


def test_a_dot_id_beyond_int32_is_refused(tmp_path):
    """A dot id of 1e30 was an OverflowError inside the renderer."""
    target = tmp_path / "t.yaml"
    target.write_text((ROOT / "datasets" / "targets" / "mire2.yaml").read_text().replace("id: 0,", f"id: {10**30},"))
    r = run_vservo("replay", "paper-table2-trans", "--set", f"target={target}", "--set", "max_iterations=3",
                   "--out", tmp_path / "r")  # fmt: skip
    one_line_exit_2(r, "dots.0.id: Input should be less than or equal to 2147483647")
    assert not (tmp_path / "r").exists()


def test_a_one_joint_urdf_is_solved_not_crashed(tmp_path):
    """eigenpy gives a one-joint arm's 6 x 1 Jacobian as a vector (an IndexError in the solver): now
    the frame is solved, and a pose one joint cannot reach is `unreachable`, exit 1 as documented."""
    urdf = tmp_path / "one.urdf"
    urdf.write_text(
        '<?xml version="1.0"?><robot name="one"><link name="base"/><link name="tip"/>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="tip"/><origin xyz="0 0 0.1"/>'
        '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>'
    )
    poses = tmp_path / "poses.csv"
    poses.write_text("frame,t,tx,ty,tz,tux,tuy,tuz,n_points,rms_px,status\n0,0.0,0.01,0.02,0.8,0.1,0.2,0.3,5,0.1,ok\n")
    r = run_vservo("joints", poses, "--robot", urdf, "--rig", ROOT / "calib" / "rig.yaml", "--out", tmp_path / "j.csv")
    assert r.returncode == 1 and "no frame gave joint values (unreachable)" in r.stderr, r.stderr
    assert table(tmp_path / "j.csv")[0]["status"] == "unreachable"


def test_a_damaged_mcap_keeps_the_frames_before_the_damage(plate, given, tmp_path):
    """A broken compressed chunk in the middle of an MCAP (mcap's own writer): the frames before it
    tracked as from the intact file, one warning naming where, exit 0."""
    path = tmp_path / "rec.mcap"
    with RecordingWriter(path, "mcap") as w:
        for f in plate[0]:
            w.add_image("/camera/image_raw", 10**11 + f.stamp_ns, f.image)
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) >= 3
    chunk = chunks[len(chunks) // 2]  # its compressed records zeroed from a third of the way in
    data = bytearray(path.read_bytes())
    at = chunk.chunk_start_offset + chunk.chunk_length // 3
    data[at : at + 4096] = bytes(4096)
    (tmp_path / "bad.mcap").write_bytes(bytes(data))
    good = run_vservo("track", path, *given, "--out", tmp_path / "good.csv")
    r = run_vservo("track", tmp_path / "bad.mcap", *given, "--out", tmp_path / "t.csv")
    assert good.returncode == 0 and r.returncode == 0, r.stderr
    warning = [line for line in r.stderr.splitlines() if "warning" in line]
    assert len(warning) == 1 and "bad.mcap: damaged after" in warning[0] and "is kept" in warning[0], r.stderr
    kept = int(warning[0].split("damaged after ")[1].split()[0])
    rows = table(tmp_path / "t.csv")
    assert 0 < kept < len(plate[0]) and {int(row["frame"]) for row in rows} == set(range(kept))
    assert rows == [row for row in table(tmp_path / "good.csv") if int(row["frame"]) < kept]



def test_ffmpegs_own_stderr_is_folded_into_the_one_line(tmp_path):
    """A video with no index: ffmpeg writes "moov atom not found" to the process's stderr itself;
    it reaches the user inside vservo's line, not as a line of its own."""
    (tmp_path / "cut.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(range(256)) * 12)
    r = run_vservo("track", tmp_path / "cut.mp4", "--target", "mire2", "--out", tmp_path / "t.csv")
    one_line_exit_2(r, "cut.mp4: cannot open the video (moov atom not found)")


def test_a_multi_line_library_message_is_one_line(plate, tmp_path):
    """rosbags quotes the YAML parser's message over several lines; the user gets one."""
    bag = tmp_path / "rec"
    with RecordingWriter(bag, "ros2") as w:
        w.add_image("/camera/image_raw", 10**11, plate[0][0].image)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: [1, 2\n  storage: x\n")
    r = run_vservo("track", bag, "--target", "mire2", "--out", tmp_path / "t.csv")
    one_line_exit_2(r, "cannot read the ros2 bag (Could not load YAML")
    assert "line 2, column 12" in r.stderr


@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_a_start_time_past_2038_is_refused_before_the_run(tmp_path, fmt):
    """ROS stamps hold signed 32-bit seconds: a run ending past 2^31 - 1 s was a struct.error."""
    r = run_vservo("synth", "paper-table2-trans", "--format", fmt, "--start-time", "2147483600",
                   "--out", tmp_path / "data")  # fmt: skip
    one_line_exit_2(r, "past the 2147483647 s a ROS stamp's signed 32-bit seconds hold")
    assert not (tmp_path / "data").exists()


def test_an_empty_image_message_is_named(tmp_path):
    with RecordingWriter(tmp_path / "z.mcap", "mcap") as w:
        w.add_image("/camera/image_raw", 10**11, np.zeros((0, 0), np.uint8))
    r = run_vservo("track", tmp_path / "z.mcap", "--target", "mire2", "--out", tmp_path / "t.csv")
    one_line_exit_2(r, "the first frame cannot be decoded (cannot decode: an empty 0x0 image)")


@pytest.fixture
def read_only(tmp_path) -> Path:
    """A read-only filesystem of its own (needs the right to mount: root)."""
    with tmpfs(tmp_path / "ro", "ro,size=1m") as mount:
        yield mount


@pytest.mark.parametrize(
    "args,needle",
    [(["synth", "paper-table2-trans", "--set", "max_iterations=5"], "Read-only file system"),
     (["report"], "cannot write there (Read-only file system)"),
     (["sweep", "paper-table2-trans", "--vary", "camera_error=0,0.1"], "cannot write there (Read-only file system)")],
    ids=["synth", "report", "sweep"],
)  # fmt: skip
def test_a_read_only_output_is_one_line(read_only, args, needle):
    r = run_vservo(*args, "--out", read_only / "out")
    one_line_exit_2(r, f"{read_only / 'out'}: {needle}")
