"""`vservo synth`: a recorded dataset with its ground truth, made by running a scenario with images."""

from pathlib import Path
from typing import Literal

import typer

from vservo_cli.cli.common import all_or_nothing, emit_json, info, refuse_folder_outputs, ticker


@all_or_nothing
def synth(
    scenario: str = typer.Argument(..., metavar="SCENARIO", help="Scenario file, or a built-in name."),
    set_: list[str] = typer.Option([], "--set", help="Override a field: key.path=value (repeatable)."),
    out: Path = typer.Option(..., help="Folder for the recording, the files to process it, and the truth."),
    fmt: Literal["mcap", "ros1", "ros2", "images"] = typer.Option(
        "mcap", "--format", help="mcap, ros1, ros2 or images."
    ),
    start_time: float = typer.Option(
        1704067200.0, min=0, max=2**31 - 1, help="Epoch time (s) of the first frame's stamp (default "
        "2024-01-01T00:00:00Z; the run must end by 2038-01-19, 2^31 - 1 s, as ROS stamps' signed 32-bit seconds hold)."
    ),
    ros2_version: int = typer.Option(
        5, help="ROS 2 bag metadata version: 5 (as Humble's rosbag2 writes) or 9 (as Jazzy's)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Run SCENARIO with rendered images and write a recorded dataset with its truth.

    Writes the recording (recording.mcap, recording.bag, the ROS 2 bag folder recording/, or images/)
    with /camera/image_raw, /camera/camera_info, /pantilt/joint_states, /truth/target_pose (cc_M_oc)
    and /truth/joint_states; beside it camera.yaml (true intrinsics), target.yaml, rig.yaml (the true
    rig), pantilt.csv, truth_poses.csv and truth_joints.csv, so that track → pose → joints can be
    checked against the truth.

    \b
    Example:
      vservo synth paper-table2-trans --out data/trans --format mcap
    """
    from vservo_cli.experiment.scenario import load_scenario
    from vservo_cli.experiment.synth import synthesize

    refuse_folder_outputs(out)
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
