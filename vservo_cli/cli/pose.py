"""`vservo pose`: the target's pose in every frame of a tracks table."""

from pathlib import Path
from typing import Literal

import typer

from vservo_cli.cli.common import emit_json, info, progress, refuse_overwriting_inputs
from vservo_cli.core.errors import FAILED, VservoError
from vservo_cli.core.names import MEASURED, OK

STD_COLUMNS = ("std_tx", "std_ty", "std_tz", "std_tux", "std_tuy", "std_tuz")


def pose(
    tracks: Path = typer.Argument(
        ..., metavar="TRACKS.csv", help="tracks.csv (frame, t, dot, u, v, area, status)."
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
        help="Also an MCAP for Foxglove / rviz: /vservo/target_pose (PoseStamped) and /tf camera → target.",
    ),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Compute cc_M_oc in every frame from the dots tracked or reacquired.

    Writes poses.csv (frame, t, tx, ty, tz, tux, tuy, tuz, n_points, rms_px, status, the standard
    deviations, iterations, dropped_dot) and its .meta.json. A frame without a pose has a status
    (too-few-points, degenerate, diverged); no pose in any frame is exit 1.

    \b
    Example:
      vservo pose tracks.csv --target mire2 --camera calib/camera.ros.yaml --out poses.csv
    """
    from vservo_cli.io.camera_file import read_camera
    from vservo_cli.io.tables import read_tracks
    from vservo_cli.io.target_file import load_target

    refuse_overwriting_inputs(out, tracks, camera, target)
    if mcap is not None:
        refuse_overwriting_inputs(mcap, tracks, camera, target)
    tgt = load_target(target)
    cam = read_camera(camera, camera_name)
    frames = read_tracks(tracks)
    if not frames:
        raise VservoError(f"{tracks}: no frame in the table")
    results = write_poses(
        out, frames, tgt, cam, method, robust, [Path(tracks), Path(camera)],
        {"target": target, "method": method, "robust": robust},
    )  # fmt: skip
    if mcap is not None:
        from vservo_cli.io.recording import write_mcap

        def fill(w):
            for f, r in zip(frames, results, strict=True):
                if r.c_M_o is not None:
                    w.add_pose("/vservo/target_pose", f.t, r.c_M_o, "camera")
                    w.add_transforms("/tf", f.t, [("camera", "target", r.c_M_o)])

        write_mcap(mcap, fill)
    summary = pose_summary(results)
    if json_out:
        emit_json(summary)
    else:
        info(f"wrote {out}: " + ", ".join(f"{n} {s}" for s, n in summary["statuses"].items()))
    if summary["median_rms_px"] is None:
        raise VservoError(f"{tracks}: no frame gave a pose ({', '.join(summary['statuses'])})", FAILED)


def write_poses(out: Path, frames, tgt, cam, method: str, robust: bool, inputs, params: dict) -> list:
    """poses.csv of tracked frames (io.tables.TrackFrame) from the dots tracked or reacquired in
    each, and each frame's PoseResult: `vservo pose`'s table, and `vservo track --poses`'."""
    import numpy as np

    from vservo_cli.core.geometry import to_pose
    from vservo_cli.io.tables import POSE_COLUMNS, write_csv
    from vservo_cli.vision.pose import estimate_poses

    used = [np.array([s in MEASURED for s in f.status], dtype=bool) for f in frames]
    points = ((tgt.xyz[tgt.index(f.dots[m])], f.uv[m]) for f, m in zip(frames, used, strict=True))
    results = list(progress(estimate_poses(points, cam, method, robust), len(frames), "pose"))
    rows = []
    for f, m, r in zip(frames, used, results, strict=True):
        t, tu = to_pose(r.c_M_o) if r.c_M_o is not None else ([None] * 3, [None] * 3)
        std = r.std if r.std is not None else [None] * 6
        dropped = int(f.dots[m][r.dropped]) if r.dropped is not None else None
        rows.append([f.frame, f.t, *t, *tu, r.n_points, r.rms_px, r.status, *std, r.iterations, dropped])
    write_csv(out, [*POSE_COLUMNS, *STD_COLUMNS, "iterations", "dropped_dot"], rows, inputs, params)
    return results


def pose_summary(results) -> dict:
    """The statuses' counts, the median RMS of the frames with a pose (None: no pose) and the dots dropped."""
    import numpy as np

    counts = {s: sum(r.status == s for r in results) for s in sorted({r.status for r in results})}
    ok = [r for r in results if r.status == OK]
    return {
        "frames": len(results),
        "statuses": counts,
        "median_rms_px": float(np.median([r.rms_px for r in ok])) if ok else None,
        "dropped": sum(r.dropped is not None for r in results),
    }
