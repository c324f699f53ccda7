"""From a recording to tracks and poses, files in and files out: what `vservo track` and `vservo pose`
do between reading their options and printing, with the frames drawn as the paper's Fig. 3."""

import contextlib
import warnings
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vservo_cli.core.camera import Camera
from vservo_cli.core.errors import VservoError, VservoWarning
from vservo_cli.core.geometry import to_pose
from vservo_cli.core.names import (
    CAMERA_FRAME,
    HIDDEN,
    LOST,
    MEASURED,
    OK,
    PREDICTED,
    REACQUIRED,
    TARGET_FRAME,
    TRACKED,
    UNTRACKED,
)
from vservo_cli.core.target import Target
from vservo_cli.io.atomic import write_bytes
from vservo_cli.io.camera_file import read_camera
from vservo_cli.io.recording import (
    CAMERA_INFO,
    Recording,
    TfFrames,
    camera_info,
    mcap_output,
    open_recording,
    open_source,
    recorded_frame,
    write_mcap,
)
from vservo_cli.io.tables import (
    POSE_COLUMNS,
    STD_COLUMNS,
    TRACK_COLUMNS,
    TrackFrame,
    Tracks,
    read_track_table,
    write_columns,
    write_csv,
)
from vservo_cli.io.target_file import load_target
from vservo_cli.vision.pose import PoseResult, estimate_pose_run
from vservo_cli.vision.tags import ambiguous, track_tags
from vservo_cli.vision.tracking import FrameTracks, lost_for_good, track_sequence

Progress = Callable[[Iterable, int, str], Iterator]  # wraps a loop (a progress bar), or not


def _plain(iterable: Iterable, total: int, label: str) -> Iterator:
    return iter(iterable)


# ---------------------------------------------------------------------------------------------
# Poses


def write_poses(
    out: Path, tracks: Tracks, tgt: Target, cam: Camera, method: str, robust: bool, inputs, params: dict,
    progress: Progress = _plain,
) -> list[PoseResult]:  # fmt: skip
    """poses.csv of tracked frames from the dots tracked or reacquired in each, and each frame's
    PoseResult: `vservo pose`'s table, and `vservo track --poses`'."""
    dots, o_P, uv, ends = _measured_points(tracks, tgt)
    results = list(progress(estimate_pose_run(o_P, uv, ends, cam, method, robust), len(tracks), "pose"))
    starts = np.r_[0, ends[:-1]].astype(np.int64)
    if tgt.tags:
        _flag_ambiguous(tracks.frame, o_P, uv, starts, ends, results, cam)
    n = len(tracks)
    pose, std = np.full((n, 6), np.nan), np.full((n, 6), np.nan)
    posed = [k for k, r in enumerate(results) if r.c_M_o is not None]
    if posed:
        pose[posed, :3], pose[posed, 3:] = to_pose(np.stack([results[k].c_M_o for k in posed]))
    for k, r in enumerate(results):
        if r.std is not None:
            std[k] = r.std
    counts = np.array([(r.n_points, r.iterations) for r in results], dtype=np.int64).reshape(-1, 2)
    dropped = [None if r.dropped is None else int(dots[a + r.dropped]) for a, r in zip(starts, results, strict=True)]
    columns = [
        tracks.frame, tracks.stamp_ns / 1e9, tracks.stamp_ns, *pose.T, counts[:, 0],
        np.array([r.rms_px for r in results], dtype=float), [r.status for r in results], *std.T, counts[:, 1], dropped,
    ]  # fmt: skip
    write_columns(out, [*POSE_COLUMNS, *STD_COLUMNS, "iterations", "dropped_dot"], columns, inputs, params)
    return results


def _measured_points(tracks: Tracks, tgt: Target) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The dots tracked or reacquired in each frame, for all the frames at once: their ids, model
    points and pixels, frame k's in rows ends[k-1]:ends[k]."""
    measured = np.fromiter((s in MEASURED for s in tracks.status), dtype=bool, count=len(tracks.status))
    counts = np.diff(tracks.starts)
    frame_of_row = np.repeat(np.arange(len(tracks)), counts)
    ends = np.cumsum(np.bincount(frame_of_row, weights=measured, minlength=len(tracks))).astype(np.int64)
    dots = tracks.dot[measured]
    return dots, tgt.xyz[tgt.index(dots)].reshape(-1, 3), tracks.uv[measured], ends


def _flag_ambiguous(frames: np.ndarray, o_P, uv, starts, ends, results: list[PoseResult], cam: Camera) -> None:
    """A warning naming the frames posed from one tag alone with no previous pose to choose between
    its two (`tags.ambiguous`): the better fit was taken, which the image alone does not support."""
    doubtful, previous = [], False
    for f, a, b, r in zip(frames.tolist(), starts, ends, results, strict=True):
        if r.status == OK and not previous and ambiguous(o_P[a:b], uv[a:b], cam):
            doubtful.append(f)
        previous = previous or r.status == OK
    if doubtful:
        shown = ", ".join(map(str, doubtful[:10])) + (" …" if len(doubtful) > 10 else "")
        warnings.warn(f"frame {shown}: one tag's two poses fit alike and no earlier frame chose between them "
                      "(the better fit was taken; a tag seen less squarely, or a second tag, settles it)",
                      VservoWarning, stacklevel=2)  # fmt: skip


def pose_summary(results: list[PoseResult]) -> dict:
    """The statuses' counts, the median RMS of the frames with a pose (None: no pose) and the dots dropped."""
    counts = {s: sum(r.status == s for r in results) for s in sorted({r.status for r in results})}
    ok = [r for r in results if r.status == OK]
    return {
        "frames": len(results),
        "statuses": counts,
        "median_rms_px": float(np.median([r.rms_px for r in ok])) if ok else None,
        "dropped": sum(r.dropped is not None for r in results),
    }


def write_pose_mcap(path: Path, stamps_ns: np.ndarray, results: list[PoseResult], tf: TfFrames) -> None:
    """The poses as ROS 2 messages at their images' stamps: /vservo/target_pose and /tf camera → target."""

    def fill(w):
        for ns, r in zip(stamps_ns.tolist(), results, strict=True):
            if r.c_M_o is not None:
                w.add_pose("/vservo/target_pose", ns, r.c_M_o, tf.camera)
                w.add_transforms("/tf", ns, [(tf.camera, tf.target, r.c_M_o)])

    write_mcap(path, fill)


def poses_of_tracks(
    tracks: Path, target: str, camera: Path, camera_name: str | None, method: str, robust: bool, out: Path,
    mcap: Path | None, progress: Progress = _plain, camera_frame: str | None = None,
    target_frame: str = TARGET_FRAME,
) -> dict:  # fmt: skip
    """`vservo pose`: poses.csv (and the MCAP) from tracks.csv; returns `pose_summary`'s. The camera's
    frame is ``camera_frame`` when given, else the source's as tracks.csv's sidecar keeps it."""
    tgt, cam, table = load_target(target), read_camera(camera, camera_name), read_track_table(tracks)
    if not len(table):
        raise VservoError(f"{tracks}: no frame in the table")
    tf = TfFrames(camera=recorded_frame(tracks, camera_frame), target=target_frame)
    params = {"target": target, "method": method, "robust": robust, "frame_id": tf.camera}
    results = write_poses(out, table, tgt, cam, method, robust, [Path(tracks), Path(camera)], params, progress)
    if mcap is not None:
        write_pose_mcap(mcap, table.stamp_ns, results, tf)
    return pose_summary(results)


# ---------------------------------------------------------------------------------------------
# Tracks


@contextlib.contextmanager
def opened(source: str) -> Iterator[Recording | None]:
    """The source opened once when it is a recording (a bag or an MCAP: its images, CameraInfo and
    topics all read from the one reader), None for the other kinds; closed after the block."""
    rec = open_recording(Path(source)) if "%" not in source and not any(c in source for c in "*?[") else None
    try:
        yield rec
    finally:
        if rec is not None:
            rec.close()


@dataclass(frozen=True)
class CameraChoice:
    """The camera a command uses: the model, the CameraInfo topic it came from (None: a file, or
    none), and a line saying so when it was not asked for by name."""

    camera: Camera | None
    topic: str | None = None
    note: str | None = None


def recording_camera(rec: Recording | None, source: str, camera: Path | None, name: str | None) -> CameraChoice:
    """--camera FILE, --camera topic:/…/camera_info of the recording, or, without --camera, the
    recording's only CameraInfo topic (with a line that says so); no camera when there is none."""
    if camera is not None and str(camera).startswith("topic:"):
        if rec is None:
            raise VservoError(f"{source}: not a recording (a .bag, a ROS 2 bag or an .mcap) to take camera_info from")
        topic = str(camera).removeprefix("topic:")
        return CameraChoice(camera_info(rec, topic), topic)
    if camera is not None:
        return CameraChoice(read_camera(camera, name))
    infos = sorted(t for t, ty in (rec.topics if rec else {}).items() if ty == CAMERA_INFO)
    if len(infos) != 1:
        return CameraChoice(None)
    try:
        cam = camera_info(rec, infos[0])
    except VservoError as e:  # asked for nothing: an unusable CameraInfo leaves the tracker model-free
        warnings.warn(f"not using the recording's camera: {e}", VservoWarning, stacklevel=2)
        return CameraChoice(None)
    return CameraChoice(cam, infos[0], f"camera: the recording's {infos[0]} (give --camera to use another)")


def as_track_frames(results: list[FrameTracks], ids) -> list[TrackFrame]:
    """The frames as tracks.csv gives them back to `vservo pose`: the dots followed, a measured dot
    without a finite pixel counted lost (read_tracks does the same)."""
    out = []
    for r in results:
        keep = [k for k, s in enumerate(r.status) if s != UNTRACKED]
        if not keep:
            continue
        uv = r.uv[keep]
        finite = np.isfinite(uv).all(axis=1).tolist()
        status = tuple(LOST if r.status[k] in MEASURED and not ok else r.status[k] for k, ok in zip(keep, finite, strict=True))
        out.append(TrackFrame(r.frame, r.stamp_ns, np.array(ids, dtype=int)[keep], uv, status))
    return out


_COLOURS = {
    TRACKED: (0, 200, 0),
    REACQUIRED: (0, 200, 255),
    PREDICTED: (255, 128, 0),
    LOST: (0, 0, 255),
    HIDDEN: (128, 128, 128),
}


def drawn(r: FrameTracks, tgt: Target) -> np.ndarray:
    """A frame in the paper's Fig. 3 look: each dot's id and status, predictions as crosses."""
    import cv2

    image = np.zeros((8, 8), np.uint8) if r.image is None else r.image
    canvas = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    for k, dot_id in enumerate(tgt.ids):
        s = r.status[k]
        if s == UNTRACKED or not np.all(np.isfinite(r.uv[k])):
            continue
        p = tuple(round(float(c)) for c in r.uv[k])
        if s in MEASURED:
            cv2.circle(canvas, p, max(3, int(np.sqrt(r.area[k] / np.pi))), _COLOURS[s], 1, cv2.LINE_AA)
        else:
            cv2.drawMarker(canvas, p, _COLOURS[s], cv2.MARKER_CROSS, 8, 1)
        cv2.putText(canvas, f"{dot_id}", (p[0] + 5, p[1] - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.35, _COLOURS[s], 1, cv2.LINE_AA)
    return canvas


def _tracked(src, tgt, cam, clicks, overlay: Path | None, mcap: Path | None, progress: Progress,
             camera_frame: str | None) -> list[FrameTracks]:  # fmt: skip
    """Every frame tracked, drawn into the overlay folder and the MCAP (at its stamp, in its camera's
    frame) as it comes; the images dropped."""
    import cv2

    results = []
    with contextlib.ExitStack() as stack:
        video = stack.enter_context(mcap_output(mcap)) if mcap is not None else None
        followed = track_tags(src.frames, tgt) if tgt.tags else track_sequence(src.frames, tgt, cam, clicks)
        for r in progress(followed, src.count or 0, "track"):
            if overlay is not None or video is not None:
                canvas = drawn(r, tgt)
                if overlay is not None:
                    write_bytes(overlay / f"frame_{r.frame:06d}.png", cv2.imencode(".png", canvas)[1].tobytes())
                if video is not None:
                    video.add_image("/vservo/overlay", r.stamp_ns, canvas, camera_frame or r.frame_id or CAMERA_FRAME)
            results.append(replace(r, image=None))
    return results


@dataclass(frozen=True)
class TrackRun:
    """What `track_recording` made: each status's count, the frames, the last frame with a measured
    dot, the frame from which tracking was lost for good (None), and the poses' summary (with --poses)."""

    statuses: dict[str, int]
    frames: int
    last_frame_with_a_dot: int | None
    lost_from: int | None
    poses: dict | None


def track_recording(
    source: str, rec: Recording | None, tgt: Target, cam: Camera | None, clicks, topic: str | None, first: int, last: int | None,
    out: Path, poses: Path | None, overlay: Path | None, mcap: Path | None, inputs: list[Path], params: dict,
    progress: Progress = _plain, camera_frame: str | None = None,
) -> TrackRun:  # fmt: skip
    """`vservo track`: tracks.csv of a recording (and its overlays, their MCAP and, with ``poses``,
    poses.csv as `vservo pose` would make it from that tracks.csv); ``inputs`` and ``params`` go to
    the tables' .meta.json, with the camera's frame (``camera_frame``, else the source's frame_id)."""
    src = rec.images(topic, first, last) if rec is not None else open_source(source, topic, first, last)
    results = _tracked(src, tgt, cam, clicks, overlay, mcap, progress, camera_frame)
    rows = [row for r in results for row in r.rows(tgt.ids)]
    if not rows:
        raise VservoError(f"{source}: no frame in the selected range")
    frame_id = camera_frame or next((r.frame_id for r in results if r.frame_id), TfFrames.camera)
    params = {**params, "frame_id": frame_id}
    write_csv(out, TRACK_COLUMNS, rows, inputs, params)
    summary = None
    if poses is not None:
        table = Tracks.of(as_track_frames(results, tgt.ids))
        pose_params = {"target": params["target"], "method": "dementhon-lm", "robust": False, "tracks": str(out),
                       "frame_id": frame_id}  # fmt: skip
        written = write_poses(poses, table, tgt, cam, "dementhon-lm", False, inputs, pose_params, progress)
        summary = pose_summary(written)
    seen = [r.frame for r in results if any(s in MEASURED for s in r.status)]
    counts = dict(sorted(Counter(row[-1] for row in rows).items()))
    return TrackRun(counts, len(results), max(seen, default=None), lost_for_good(results), summary)
