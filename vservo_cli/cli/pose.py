"""`vservo pose`: the target's pose in every frame of a tracks table."""

from pathlib import Path
from typing import Literal

import typer

from vservo_cli.cli.common import (
    CAMERA_FRAME_HELP,
    TARGET_FRAME_HELP,
    all_or_nothing,
    emit_json,
    info,
    loaded,
    progress,
    refuse_overwriting_inputs,
    refuse_same_outputs,
)
from vservo_cli.core.errors import FAILED, VservoError
from vservo_cli.core.names import TARGET_FRAME


@all_or_nothing
def pose(
    tracks: Path = typer.Argument(
        ..., metavar="TRACKS.csv", help="tracks.csv (frame, t, stamp_ns, dot, u, v, area, status)."
    ),
    target: str = typer.Option(..., help="Target file, or a built-in name (mire2, cylinder)."),
    camera: Path = typer.Option(..., help="Camera file (ROS, OpenCV or ViSP)."),
    camera_name: str | None = typer.Option(None, help="Which camera of a ViSP XML holding several."),
    method: Literal["dementhon-lm", "dementhon", "lm", "opencv-iterative", "opencv-sqpnp"] = typer.Option(
        "dementhon-lm",
        help="dementhon-lm: the paper's DeMenthon then Lowe's LM, warm-started frame to frame.",
    ),
    robust: bool = typer.Option(False, help="Find and drop one mis-tracked dot per frame."),
    out: Path = typer.Option(..., help="poses.csv to write."),
    mcap: Path | None = typer.Option(
        None,
        help="Also an MCAP for Foxglove / rviz, at the images' stamps: /vservo/target_pose (PoseStamped) and "
        "/tf camera → target.",
    ),
    camera_frame: str | None = typer.Option(None, help=CAMERA_FRAME_HELP),
    target_frame: str = typer.Option(TARGET_FRAME, help=TARGET_FRAME_HELP),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Compute cc_M_oc in every frame from the dots tracked or reacquired.

    Writes poses.csv (frame, t, stamp_ns, tx, ty, tz, tux, tuy, tuz, n_points, rms_px, status, the standard
    deviations, iterations, dropped_dot) and its .meta.json. A frame without a pose has a status
    (too-few-points, degenerate, diverged); no pose in any frame is exit 1.

    \b
    Example:
      vservo pose tracks.csv --target mire2 --camera calib/camera.ros.yaml --out poses.csv
    """
    from vservo_cli.experiment.pipeline import poses_of_tracks

    loaded()

    refuse_same_outputs(out=out, mcap=mcap)
    refuse_overwriting_inputs(out, tracks, camera, target)
    if mcap is not None:
        refuse_overwriting_inputs(mcap, tracks, camera, target)
    summary = poses_of_tracks(tracks, target, camera, camera_name, method, robust, out, mcap, progress,
                              camera_frame, target_frame)  # fmt: skip
    if json_out:
        emit_json(summary)
    else:
        info(f"wrote {out}: " + ", ".join(f"{n} {s}" for s, n in summary["statuses"].items()))
    if summary["median_rms_px"] is None:
        raise VservoError(f"{tracks}: no frame gave a pose ({', '.join(summary['statuses'])})", FAILED)
