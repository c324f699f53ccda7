"""Recorded datasets with their truth (`vservo synth`): a scenario run with rendered images, written
as an MCAP file, a ROS 1 or ROS 2 bag or an image folder, beside the files needed to process it and
the ground truth; and calibration sets, views of a chessboard in air or through a housing. Everything
is written into a hidden sibling folder and moved into place when the run is over, so that an
interrupted or failed synth leaves nothing behind.
"""

import contextlib
import os
import shutil
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

from vservo_cli.core.builtin import resolve
from vservo_cli.core.camera import Camera
from vservo_cli.core.errors import FAILED, VservoError
from vservo_cli.core.geometry import to_pose
from vservo_cli.core.interrupts import deferred
from vservo_cli.core.names import OK
from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import truth
from vservo_cli.io.atomic import write_bytes, write_text
from vservo_cli.io.camera_file import write_camera
from vservo_cli.io.recording import RecordingWriter
from vservo_cli.io.rig_file import write_rig
from vservo_cli.io.tables import POSE_COLUMNS, STAMP, write_csv
from vservo_cli.sim.render import RenderOptions, render_board
from vservo_cli.vision.calibration import CALIBRATION_BOARD, Board, board_views

RECORDINGS = {"mcap": "recording.mcap", "ros1": "recording.bag", "ros2": "recording", "images": "images"}
START_TIME = 1704067200.0  # 2024-01-01T00:00:00Z: recordings start at a real epoch, as a robot's do
MAX_STAMP = 2**31 - 1  # s: builtin_interfaces/Time's and ROS 1's seconds are signed 32-bit


def epoch_ns(start_time: float = START_TIME, t: float = 0.0) -> int:
    """The stamp in nanoseconds of a run's time ``t`` (s from 0) started at ``start_time`` (epoch s)."""
    return round(start_time * 1e9) + round(t * 1e9)


TRUTH_FILES = ("camera.yaml", "target.yaml", "rig.yaml", "pantilt.csv", "truth_poses.csv", "truth_joints.csv")


class _Recorder:
    """Each frame of the run: the image and the head's angles into the recording, the truth into rows."""

    def __init__(
        self,
        folder: Path,
        fmt: str,
        world_truth,
        on_frame=None,
        start_time: float = START_TIME,
        ros2_version: int = 5,
    ):
        self.path, self.fmt, self.truth, self.on_frame = folder / RECORDINGS[fmt], fmt, world_truth, on_frame
        self.start_ns = epoch_ns(start_time)
        self.writer = None if fmt == "images" else RecordingWriter(self.path, fmt, ros2_version)
        self.poses, self.joints, self.heads = [], [], []

    def __call__(self, k: int, t: float, world) -> None:
        import cv2


        cc_M_oc, q, pan, tilt = world.c_M_o(), world.arm.q, world.head.pan, world.head.tilt
        ns = self.start_ns + round(t * 1e9)  # the loop's time from 0; a recording's stamps are epoch times
        if self.writer is None:
            write_bytes(self.path / f"image.{k:04d}.png", cv2.imencode(".png", world.image)[1].tobytes())
        else:
            w = self.writer
            w.add_image("/camera/image_raw", ns, world.image)
            w.add_camera_info("/camera/camera_info", ns, self.truth.camera)
            w.add_joint_state("/pantilt/joint_states", ns, ["pan", "tilt"], [pan, tilt])
            w.add_pose("/truth/target_pose", ns, cc_M_oc, "camera")
            w.add_joint_state("/truth/joint_states", ns, self.truth.robot.joint_names, q)
        tr, tu = to_pose(cc_M_oc)
        self.poses.append([k, ns / 1e9, ns, *tr, *tu, len(world.seen_rows()), 0.0, OK])
        self.joints.append([k, ns / 1e9, ns, *q, 0, OK])
        self.heads.append([k, pan, tilt])
        if self.on_frame:
            self.on_frame()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


@contextlib.contextmanager
def _staged(out: Path, names: tuple[str, ...]) -> Iterator[Path]:
    """A hidden folder in ``out`` to write a dataset's files into (``names``: refused if any is there
    already), moved into place when the block completes — all of them, never half — and removed
    whatever happens, with ``out`` itself when synth made it and it is left empty."""
    taken = [n for n in names if (out / n).exists()]
    if taken:
        raise VservoError(f"{out / taken[0]}: already exists; synth never overwrites a dataset")
    staging = out / f".synth-{os.getpid()}.partial"
    fresh = not out.exists()
    try:
        yield staging
        with deferred():
            for path in staging.iterdir():
                os.replace(path, out / path.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if fresh and out.is_dir() and not any(out.iterdir()):
            out.rmdir()


def synthesize(
    sc,
    out: Path,
    fmt: str,
    parameters: dict,
    on_frame=None,
    start_time: float = START_TIME,
    ros2_version: int = 5,
) -> tuple[Path, int, str]:
    """Run ``sc`` with images and write its dataset into ``out``; returns the recording's path, the
    number of frames and the run's status. Files already there are never overwritten."""
    out = Path(out)
    end = start_time + sc.max_iterations * sc.dt
    if end > MAX_STAMP:
        raise VservoError(f"--start-time {start_time:.0f}: the run would end at {end:.0f} s, past the "
                          f"{MAX_STAMP} s a ROS stamp's signed 32-bit seconds hold (2038-01-19)")  # fmt: skip
    record = None
    with _staged(out, (RECORDINGS[fmt], *TRUTH_FILES)) as staging:
        world_truth = truth(sc)
        try:
            record = _Recorder(staging, fmt, world_truth, on_frame, start_time, ros2_version)
            result = run(sc, images=True, recorder=record)
            record.close()
            if not record.poses:
                raise VservoError(f"{sc.name}: the run recorded nothing ({result.status})", FAILED)
            _write_truth(staging, sc, world_truth, record, parameters)
        finally:
            if record is not None:
                record.close()
    return out / RECORDINGS[fmt], len(record.poses), result.status


def _write_truth(folder: Path, sc, world_truth, record: _Recorder, parameters: dict) -> None:
    write_camera(world_truth.camera, folder / "camera.yaml", "ros", name=sc.name)
    shutil.copyfile(resolve(sc.target, "targets", ".yaml"), folder / "target.yaml")
    write_rig(world_truth.rig, folder / "rig.yaml", f"the true rig of scenario {sc.name}")
    n = world_truth.robot.nq
    write_csv(folder / "pantilt.csv", ["frame", "pan", "tilt"], record.heads, [], parameters)
    write_csv(folder / "truth_poses.csv", POSE_COLUMNS, record.poses, [], parameters)
    columns = ["frame", "t", STAMP, *(f"q{i}" for i in range(n)), "branch", "status"]
    write_csv(folder / "truth_joints.csv", columns, record.joints, [], parameters)


CALIBRATION_FILES = ("images", "camera.yaml", "camera_in_air.yaml", "board.yaml", "truth_poses.csv")


def synthesize_calibration(
    cam: Camera, out: Path, views: int, noise: float, seed: int, parameters: dict, on_view=None
) -> Board:
    """A calibration set through ``cam`` (behind its housing, if any) into ``out``: ``views`` rendered
    views of `CALIBRATION_BOARD` (`board_views`) with Gaussian noise of σ ``noise`` grey levels,
    images/view-NN.png; camera.yaml (the truth, housing included), camera_in_air.yaml (its intrinsics
    alone, what `vservo calibrate intrinsics --in-air` takes), board.yaml (the pattern) and
    truth_poses.csv (each view's c_M_b, poses.csv's columns, views 1 s apart). All or nothing, as
    `synthesize`; returns the board."""
    import cv2

    board, rows = CALIBRATION_BOARD, []
    with _staged(Path(out), CALIBRATION_FILES) as staging:
        for k, c_M_b in enumerate(board_views(cam, board, views, seed)):
            image = render_board(board, cam, c_M_b, RenderOptions(noise=noise, seed=seed * 1000 + k))
            write_bytes(staging / "images" / f"view-{k:02d}.png", cv2.imencode(".png", image)[1].tobytes())
            t, tu = to_pose(c_M_b)
            rows.append([k, float(k), k * 10**9, *t, *tu, board.rows * board.cols, 0.0, OK])
            if on_view:
                on_view()
        write_camera(cam, staging / "camera.yaml", "ros", name="camera")
        write_camera(replace(cam, housing=None), staging / "camera_in_air.yaml", "ros", name="camera")
        write_text(staging / "board.yaml", f"# vservo calibrate intrinsics' --pattern, --rows, --cols and --spacing (m)\n"
                   f"pattern: {board.pattern}\nrows: {board.rows}\ncols: {board.cols}\nspacing: {board.spacing}\n")  # fmt: skip
        write_csv(staging / "truth_poses.csv", POSE_COLUMNS, rows, [], parameters)
    return board
