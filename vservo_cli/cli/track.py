"""`vservo track`: follow the target's dots through a recorded sequence."""

import contextlib
import warnings
from collections import Counter
from dataclasses import replace
from pathlib import Path

import typer

from vservo_cli.cli.common import emit_json, info, progress, refuse_overwriting_inputs
from vservo_cli.core.errors import FAILED, VservoError, VservoWarning
from vservo_cli.core.names import HIDDEN, LOST, MEASURED, PREDICTED, REACQUIRED, TRACKED, UNTRACKED


def track(
    source: str = typer.Argument(
        ...,
        metavar="SOURCE",
        help="Folder, image.%04d.pgm pattern, glob, video, .bag, ROS 2 bag (folder or .db3) or .mcap.",
    ),
    target: str = typer.Option(..., help="Target file, or a built-in name (mire2, cylinder)."),
    camera: Path | None = typer.Option(
        None,
        help="Camera file, or topic:/camera/camera_info of the recording: makes the tracker model-based "
        "(hidden, predicted and reacquired dots). Default: the recording's CameraInfo, if it has one.",
    ),
    camera_name: str | None = typer.Option(None, help="Which camera of a ViSP XML holding several."),
    init: str = typer.Option(
        "auto", help="CSV 'dot, u, v' of four dots or more in the first frame, or 'auto'."
    ),
    topic: str | None = typer.Option(None, help="Image topic of a recording (needed when it has several)."),
    first: int = typer.Option(0, help="First frame (0-based position in the source)."),
    last: int | None = typer.Option(None, help="Last frame, included."),
    out: Path = typer.Option(..., help="tracks.csv to write."),
    poses: Path | None = typer.Option(
        None,
        help="Also poses.csv, as `vservo pose` makes from tracks.csv (same columns and statuses), in this "
        "run (needs the camera).",
    ),
    overlay: Path | None = typer.Option(None, help="Folder for each frame with the dots drawn."),
    mcap: Path | None = typer.Option(
        None, help="Also an MCAP of those overlays (/vservo/overlay, bgr8 images) for Foxglove / rviz."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Track the target's dots and write tracks.csv (frame, t, dot, u, v, area, status).

    Statuses: tracked, predicted, reacquired, lost, hidden (the last three kinds need --camera).
    A frame that cannot be decoded is a warning and a frame of lost dots. Without --camera, --init
    auto assumes a focal length of one image width to find the correspondence.

    With --poses, the poses of `vservo pose` (dementhon-lm, warm-started) are computed in the same
    process and written beside the tracks: one pass from images to poses.

    \b
    Example:
      vservo track /usr/share/visp-images-data/ViSP-images/mire-2/image.%04d.pgm --target mire2
      --camera calib/mire2.ros.yaml --init calib/mire2-init.csv --out tracks.csv --poses poses.csv
    """
    import cv2

    from vservo_cli.io.atomic import write_bytes
    from vservo_cli.io.recording import mcap_output
    from vservo_cli.io.sources import open_source
    from vservo_cli.io.tables import TRACK_COLUMNS, read_init, write_csv
    from vservo_cli.io.target_file import load_target
    from vservo_cli.vision.tracking import lost_for_good, track_sequence

    from_topic = camera is not None and str(camera).startswith("topic:")
    for written in (out, poses, mcap):
        if written is not None:
            refuse_overwriting_inputs(
                written, source, None if from_topic else camera, None if init == "auto" else init, target
            )
    if poses is not None and Path(poses).resolve() == Path(out).resolve():
        raise VservoError(f"{poses}: --poses and --out name the same file")
    tgt = load_target(target)
    cam = _camera(source, camera, camera_name)
    if poses is not None and cam is None:
        raise VservoError("--poses needs the camera: give --camera (a file, or topic:/…/camera_info)")
    clicks = None if init == "auto" else read_init(Path(init))
    if clicks is not None:
        tgt.index(clicks[0])  # an unknown dot is bad input, found before any image is read
    src = open_source(source, topic, first, last)
    results = []
    with contextlib.ExitStack() as stack:
        video = stack.enter_context(mcap_output(mcap)) if mcap is not None else None
        for r in progress(track_sequence(src.frames, tgt, cam, clicks), src.count or 0, "track"):
            if overlay is not None or video is not None:
                canvas = _drawn(r, tgt)
                if overlay is not None:
                    write_bytes(
                        overlay / f"frame_{r.frame:06d}.png", cv2.imencode(".png", canvas)[1].tobytes()
                    )
                if video is not None:
                    video.add_image("/vservo/overlay", r.t, canvas)
            results.append(replace(r, image=None))
    rows = [row for r in results for row in r.rows(tgt.ids)]
    if not rows:
        raise VservoError(f"{source}: no frame in the selected range")
    inputs = [p for p in (camera, Path(init)) if p and not str(p).startswith("topic:") and p.is_file()]
    params = {"source": source, "target": target, "init": init, "topic": topic, "first": first, "last": last}
    write_csv(out, TRACK_COLUMNS, rows, inputs, params)
    counts = dict(sorted(Counter(row[-1] for row in rows).items()))
    lost = lost_for_good(results)
    summary = None
    if poses is not None:
        from vservo_cli.cli.pose import pose_summary, write_poses

        posed = write_poses(
            poses, _as_table(results, tgt.ids), tgt, cam, "dementhon-lm", False, inputs,
            {"target": target, "method": "dementhon-lm", "robust": False, "tracks": str(out)},
        )  # fmt: skip
        summary = pose_summary(posed)
    if json_out:
        seen = [r.frame for r in results if any(s in MEASURED for s in r.status)]
        doc = {"frames": len(results), "statuses": counts, "last_frame_with_a_dot": max(seen, default=None)}
        emit_json(doc if summary is None else {**doc, "poses": summary})
    else:
        info(f"wrote {out}: " + ", ".join(f"{n} {s}" for s, n in counts.items()))
        if summary is not None:
            info(f"wrote {poses}: " + ", ".join(f"{n} {s}" for s, n in summary["statuses"].items()))
    if lost is not None:
        raise VservoError(f"{source}: tracking lost for good from frame {lost}", FAILED)
    if summary is not None and summary["median_rms_px"] is None:
        raise VservoError(f"{source}: no frame gave a pose ({', '.join(summary['statuses'])})", FAILED)


def _as_table(results, ids):
    """The frames as tracks.csv gives them back to `vservo pose`: the dots followed, a measured dot
    without a finite pixel counted lost (read_tracks does the same)."""
    import numpy as np

    from vservo_cli.io.tables import TrackFrame

    out = []
    for r in results:
        keep = [k for k, s in enumerate(r.status) if s != UNTRACKED]
        if not keep:
            continue
        uv = r.uv[keep]
        status = tuple(
            LOST if r.status[k] in MEASURED and not np.all(np.isfinite(uv[i])) else r.status[k]
            for i, k in enumerate(keep)
        )
        out.append(TrackFrame(r.frame, r.t, np.array(ids, dtype=int)[keep], uv, status))
    return out


def _drawn(r, tgt):
    """A frame in the paper's Fig. 3 look: each dot's id and status, predictions as crosses."""
    import cv2
    import numpy as np

    colours = {
        TRACKED: (0, 200, 0),
        REACQUIRED: (0, 200, 255),
        PREDICTED: (255, 128, 0),
        LOST: (0, 0, 255),
        HIDDEN: (128, 128, 128),
    }
    image = np.zeros((8, 8), np.uint8) if r.image is None else r.image
    canvas = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    for k, dot_id in enumerate(tgt.ids):
        s = r.status[k]
        if s == UNTRACKED or not np.all(np.isfinite(r.uv[k])):
            continue
        p = tuple(round(float(c)) for c in r.uv[k])
        if s in MEASURED:
            cv2.circle(canvas, p, max(3, int(np.sqrt(r.area[k] / np.pi))), colours[s], 1, cv2.LINE_AA)
        else:
            cv2.drawMarker(canvas, p, colours[s], cv2.MARKER_CROSS, 8, 1)
        cv2.putText(
            canvas,
            f"{dot_id}",
            (p[0] + 5, p[1] - 5),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.35,
            colours[s],
            1,
            cv2.LINE_AA,
        )
    return canvas


def _camera(source: str, camera: Path | None, name: str | None):
    """--camera FILE, --camera topic:/…/camera_info of the recording, or, without --camera, the
    recording's only CameraInfo topic (saying so); None when there is none."""
    from vservo_cli.io.camera_file import read_camera
    from vservo_cli.io.sources import CAMERA_INFO, read_camera_info, recording_topics

    if camera is not None and str(camera).startswith("topic:"):
        return read_camera_info(Path(source), str(camera).removeprefix("topic:"))
    if camera is not None:
        return read_camera(camera, name)
    topics = recording_topics(Path(source)) if "%" not in source and Path(source).exists() else None
    infos = sorted(t for t, ty in (topics or {}).items() if ty == CAMERA_INFO)
    if len(infos) != 1:
        return None
    try:
        cam = read_camera_info(Path(source), infos[0])
    except VservoError as e:  # asked for nothing: an unusable CameraInfo leaves the tracker model-free
        warnings.warn(f"not using the recording's camera: {e}", VservoWarning, stacklevel=2)
        return None
    info(f"camera: the recording's {infos[0]} (give --camera to use another)")
    return cam
