"""`vservo synth`: a recorded dataset with its ground truth, made by running a scenario with images; or a calibration set."""

from pathlib import Path
from typing import Literal

import typer

from vservo_cli.cli.common import all_or_nothing, emit_json, finite, info, refuse_folder_outputs, ticker


@all_or_nothing
def synth(
    scenario: str = typer.Argument(..., metavar="SCENARIO", help="Scenario file, or a built-in name; calibration for a calibration set."),
    set_: list[str] = typer.Option([], "--set", help="Override a field: key.path=value (repeatable)."),
    out: Path = typer.Option(..., help="Folder for the recording, the files to process it, and the truth."),
    fmt: Literal["mcap", "ros1", "ros2", "images"] = typer.Option(
        "mcap", "--format", help="mcap, ros1, ros2 or images."
    ),
    start_time: float = typer.Option(
        1704067200.0, min=0, max=2**31 - 1, callback=finite, help="Epoch time (s) of the first frame's stamp (default "
        "2024-01-01T00:00:00Z; the run must end by 2038-01-19, 2^31 - 1 s, as ROS stamps' signed 32-bit seconds hold)."
    ),
    ros2_version: int = typer.Option(
        5, help="ROS 2 bag metadata version: 5 (as Humble's rosbag2 writes) or 9 (as Jazzy's)."
    ),
    camera: Path | None = typer.Option(
        None, metavar="CAMERA", help="synth calibration: the true camera (a camera file, its housing block "
        "included); default the paper scenarios' camera.",
    ),
    housing: Literal["file", "none", "flat", "dome"] = typer.Option(
        "file", help="synth calibration: the camera file's own housing (file), none (in air), or the "
        "underwater scenarios' flat or dome port.",
    ),
    views: int = typer.Option(20, min=3, max=200, help="synth calibration: how many views of the board."),
    noise: float = typer.Option(2.0, min=0.0, max=50.0, callback=finite, help="synth calibration: image noise σ, grey levels."),
    seed: int = typer.Option(0, min=0, help="synth calibration: the views' and the noise's seed."),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Run SCENARIO with rendered images and write a recorded dataset with its truth; or, with
    SCENARIO `calibration`, a set of views of a chessboard for `vservo calibrate intrinsics`.

    Writes the recording (recording.mcap, recording.bag, the ROS 2 bag folder recording/, or images/)
    with /camera/image_raw, /camera/camera_info, /pantilt/joint_states, /truth/target_pose (cc_M_oc)
    and /truth/joint_states; beside it camera.yaml (true intrinsics), target.yaml, rig.yaml (the true
    rig), pantilt.csv, truth_poses.csv and truth_joints.csv, so that track → pose → joints can be
    checked against the truth.

    A calibration set is images/view-NN.png (24 x 32 inner corners 2.5 mm apart, filling the image,
    tilted up to 60°), camera.yaml (the true camera, housing included), camera_in_air.yaml (its
    intrinsics alone, for --in-air), board.yaml and truth_poses.csv (each view's board pose).

    \b
    Example:
      vservo synth paper-table2-trans --out data/trans --format mcap
      vservo synth calibration --housing flat --out tank
    """
    refuse_folder_outputs(out)
    if scenario == "calibration":
        _calibration(out, camera, housing, views, noise, seed, json_out)
        return
    from vservo_cli.experiment.scenario import load_scenario
    from vservo_cli.experiment.synth import synthesize

    sc = load_scenario(scenario, set_)
    ticks = ticker(sc.max_iterations, "synth")
    try:
        path, frames, status = synthesize(
            sc,
            out,
            fmt,
            {
                "scenario": scenario,
                "set": set_,
                "format": fmt,
                "start_time": start_time,
                "ros2_version": ros2_version,
            },
            lambda: next(ticks),
            start_time,
            ros2_version,
        )
    finally:
        ticks.close()
    if json_out:
        emit_json({"recording": str(path), "frames": frames, "status": status})
    else:
        info(f"wrote {path} and its truth: {frames} frames ({status})")


def _calibration(out: Path, camera: Path | None, housing: str, views: int, noise: float, seed: int, json_out: bool) -> None:
    from dataclasses import replace

    from vservo_cli.experiment.scenario import camera_of, load_scenario
    from vservo_cli.experiment.synth import synthesize_calibration
    from vservo_cli.io.camera_file import read_camera

    cam = read_camera(camera) if camera is not None else camera_of(load_scenario("paper-table1").camera)
    if housing != "file":
        port = None if housing == "none" else camera_of(load_scenario(f"underwater-table1-{housing}").camera).housing
        cam = replace(cam, housing=port)
    parameters = {"camera": str(camera) if camera else "paper-table1", "housing": housing, "views": views,
                  "noise": noise, "seed": seed}  # fmt: skip
    ticks = ticker(views, "synth calibration")
    try:
        board = synthesize_calibration(cam, out, views, noise, seed, parameters, lambda: next(ticks))
    finally:
        ticks.close()
    where = "in air" if cam.housing is None else f"behind a {cam.housing.kind} port"
    if json_out:
        emit_json({"images": str(out / "images"), "views": views, "housing": cam.housing.kind if cam.housing else "none"})
    else:
        info(f"wrote {views} views {where} into {out / 'images'}; calibrate them with\n"
             f"  vservo calibrate intrinsics {out / 'images'} --pattern {board.pattern} --rows {board.rows} "
             f"--cols {board.cols} --spacing {board.spacing}"
             + ("" if cam.housing is None else _housing_options(cam.housing, out / "camera_in_air.yaml"))
             + " --out camera.yaml")  # fmt: skip


def _housing_options(h, in_air: Path) -> str:
    """`calibrate intrinsics`' options for housing ``h``: what it estimates free, the rest as known."""
    known = f" --medium-index {h.medium_index:g}" + (
        " --layers " + ",".join(f"{t:g}:{n:g}" for t, n in h.layers) if h.outer_layers
        else f" --glass-index {h.glass_index:g} --thickness {h.thickness:g}")  # fmt: skip
    return f" --housing {h.kind} --in-air {in_air}{known}" + (f" --radius {h.radius:g}" if h.kind == "dome" else "")
