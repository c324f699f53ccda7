"""`vservo track`: follow the target's dots through a recorded sequence."""

from pathlib import Path

import typer

from vservo_cli.cli.common import (
    CAMERA_FRAME_HELP,
    all_or_nothing,
    emit_json,
    finite,
    info,
    loaded,
    progress,
    refuse_folder_outputs,
    refuse_overwriting_inputs,
    refuse_same_outputs,
)
from vservo_cli.core.errors import FAILED, InterruptError, VservoError


@all_or_nothing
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
    image_scale: float | None = typer.Option(
        None, min=0, callback=finite, help="A recording's 16-bit images: times this to 8 bits (default: ÷256, as cv_bridge does; "
        "1 for a camera whose 16-bit values hold 8 bits)."
    ),
    overlay: Path | None = typer.Option(None, help="Folder for each frame with the dots drawn."),
    mcap: Path | None = typer.Option(
        None, help="Also an MCAP of those overlays (/vservo/overlay, bgr8 images, at the images' stamps) for "
        "Foxglove / rviz."
    ),
    camera_frame: str | None = typer.Option(
        None, help=CAMERA_FRAME_HELP + " Kept in the sidecar for `vservo pose` and `vservo joints`."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Track the target's dots and write tracks.csv (frame, t, stamp_ns, dot, u, v, area, status).

    t is the image's stamp in seconds (a recording's header stamp, else frame / fps); stamp_ns the
    same stamp in integer nanoseconds, exactly as the source has it, which the exports carry.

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
    from vservo_cli.experiment.pipeline import opened, recording_camera, track_recording
    from vservo_cli.io.recording.sources import reads_as_frame
    from vservo_cli.io.tables import read_init
    from vservo_cli.io.target_file import load_target

    loaded()

    refuse_folder_outputs(overlay)
    if overlay is not None and Path(overlay).resolve() == _frames_folder(source):
        raise VservoError(f"--overlay {overlay}: that folder holds the source's frames; draw them elsewhere")
    from_topic = camera is not None and str(camera).startswith("topic:")
    for written in (out, poses, mcap):
        if written is not None:
            refuse_overwriting_inputs(
                written, source, None if from_topic else camera, None if init == "auto" else init, target
            )
    refuse_same_outputs(out=out, poses=poses, mcap=mcap)
    for option, written in (("out", out), ("poses", poses), ("mcap", mcap)):
        if written is not None and reads_as_frame(source, written):
            raise VservoError(f"--{option} {written}: that is, or would be read as, a frame of {source}; write elsewhere")
    tgt = load_target(target)
    if tgt.tags and tgt.n_dots:
        raise VservoError(f"{target}: dots and tags; vservo track follows one kind at a time (give a target of either)")
    if tgt.tags and init != "auto":
        raise VservoError(f"--init {init}: a target of tags needs none, each tag carries its id")
    with opened(source) as rec:
        if rec is None and topic is not None:
            raise VservoError(f"--topic {topic}: {source} is no recording (a bag or an MCAP); its frames have no topic")
        if rec is not None:
            rec.image_scale = image_scale
        chosen = recording_camera(rec, source, camera, camera_name)
        cam = chosen.camera
        if chosen.note:
            info(chosen.note)
        if poses is not None and cam is None:
            raise VservoError("--poses needs the camera: give --camera (a file, or topic:/…/camera_info)")
        clicks = None if init == "auto" else read_init(Path(init))
        if clicks is not None:
            tgt.index(clicks[0])  # an unknown dot is bad input, found before any image is read
        inputs = [p for p in (camera, Path(init)) if p and not str(p).startswith("topic:") and p.is_file()]
        inputs += _recording_files(rec.path) if rec is not None else []  # its sha256 in the sidecar
        params = {"source": source, "target": target, "init": init, "topic": topic, "first": first, "last": last,
                  "camera_info_topic": chosen.topic, "image_scale": image_scale}  # fmt: skip
        try:
            run = track_recording(
                source, rec, tgt, cam, clicks, topic, first, last, out, poses, overlay, mcap, inputs, params, progress,
                camera_frame,
            )
        except KeyboardInterrupt:
            raise InterruptError(_kept(overlay)) from None
    _report(run, out, poses, json_out)
    if run.lost_from is not None:
        raise VservoError(f"{source}: tracking lost for good from frame {run.lost_from}", FAILED)
    if run.poses is not None and run.poses["median_rms_px"] is None:
        raise VservoError(f"{source}: no frame gave a pose ({', '.join(run.poses['statuses'])})", FAILED)


def _recording_files(path: Path) -> list[Path]:
    """The files of a recording: the file itself, or a ROS 2 bag folder's files in name order."""
    return sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]


def _kept(overlay: Path | None) -> str:
    """What an interrupted `track` leaves: the overlay frames drawn so far, and no table."""
    from vservo_cli.io.atomic import made_in

    drawn = f"{made_in(overlay)} overlay frames kept in {overlay}; " if overlay is not None else ""
    return f"{drawn}no tracks written (a table is written whole, at the end): run again to track"


def _frames_folder(source: str) -> Path | None:
    """The folder the source's image files are in: a folder of images itself, a pattern's or a glob's
    folder (None for a video or a recording, whose frames are not files)."""
    path = Path(source)
    if "%" in source or any(c in source for c in "*?["):
        return path.parent.resolve()
    return path.resolve() if path.is_dir() and not (path / "metadata.yaml").exists() else None


def _report(run, out: Path, poses: Path | None, json_out: bool) -> None:
    if json_out:
        doc = {"frames": run.frames, "statuses": run.statuses, "last_frame_with_a_dot": run.last_frame_with_a_dot}
        emit_json(doc if run.poses is None else {**doc, "poses": run.poses})
        return
    info(f"wrote {out}: " + ", ".join(f"{n} {s}" for s, n in run.statuses.items()))
    if run.poses is not None:
        info(f"wrote {poses}: " + ", ".join(f"{n} {s}" for s, n in run.poses["statuses"].items()))
