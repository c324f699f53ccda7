"""`vservo synth`: a recorded dataset with its ground truth, made by running a scenario with images."""

from pathlib import Path
from typing import Literal

import typer

from vservo_cli.cli.common import emit_json, info, ticker
from vservo_cli.errors import VservoError

RECORDINGS = {"mcap": "recording.mcap", "ros1": "recording.bag", "ros2": "recording", "images": "images"}


def synth(
    scenario: str = typer.Argument(..., metavar="SCENARIO", help="Scenario file, or a built-in name."),
    set_: list[str] = typer.Option([], "--set", help="Override a field: key.path=value (repeatable)."),
    out: Path = typer.Option(..., help="Folder for the recording, the files to process it, and the truth."),
    fmt: Literal["mcap", "ros1", "ros2", "images"] = typer.Option(
        "mcap", "--format", help="mcap, ros1, ros2 or images."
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
    import shutil

    import cv2

    from vservo_cli.builtin import resolve
    from vservo_cli.geometry import to_pose
    from vservo_cli.io.atomic import write_bytes
    from vservo_cli.io.camera_file import write_camera
    from vservo_cli.io.recording import RecordingWriter
    from vservo_cli.io.rig_file import write_rig
    from vservo_cli.io.tables import POSE_COLUMNS, write_csv
    from vservo_cli.loop import run
    from vservo_cli.scenario import load_scenario, truth

    sc = load_scenario(scenario, set_)
    out = Path(out)
    target_path = out / RECORDINGS[fmt]
    if target_path.exists():
        raise VservoError(f"{target_path}: already exists; synth never overwrites a recording")
    world = truth(sc)
    cam, true_rig, robot = world.camera, world.rig, world.robot
    writer = None if fmt == "images" else RecordingWriter(target_path, "ros2" if fmt == "ros2" else fmt)
    poses, joints, heads = [], [], []

    def record(k, t, image, cc_M_oc, q, pan, tilt):
        if writer is None:
            write_bytes(target_path / f"image.{k:04d}.png", cv2.imencode(".png", image)[1].tobytes())
        else:
            writer.add_image("/camera/image_raw", t, image)
            writer.add_camera_info("/camera/camera_info", t, cam)
            writer.add_joint_state("/pantilt/joint_states", t, ["pan", "tilt"], [pan, tilt])
            writer.add_pose("/truth/target_pose", t, cc_M_oc, "camera")
            writer.add_joint_state("/truth/joint_states", t, robot.joint_names, q)
        tr, tu = to_pose(cc_M_oc)
        poses.append([k, t, *tr, *tu, len(robot.joint_names), 0.0, "ok"])
        joints.append([k, t, *q, 0, "ok"])
        heads.append([k, pan, tilt])

    ticks = ticker(sc.max_iterations, "synth")

    def record_and_tick(*frame):
        record(*frame)
        next(ticks)

    try:
        result = run(sc, images=True, recorder=record_and_tick)
    finally:
        ticks.close()
        if writer is not None:
            writer.close()
    if not poses:
        shutil.rmtree(target_path, ignore_errors=True)
        raise VservoError(f"{scenario}: the run recorded nothing ({result.status})")
    write_camera(cam, out / "camera.yaml", "ros", name=sc.name)
    shutil.copyfile(resolve(sc.target, "targets", ".yaml"), out / "target.yaml")
    write_rig(true_rig, out / "rig.yaml", f"the true rig of scenario {sc.name}")
    params = {"scenario": scenario, "set": set_, "format": fmt}
    write_csv(out / "pantilt.csv", ["frame", "pan", "tilt"], heads, [], params)
    write_csv(out / "truth_poses.csv", POSE_COLUMNS, poses, [], params)
    write_csv(
        out / "truth_joints.csv",
        ["frame", "t", *[f"q{i}" for i in range(robot.nq)], "branch", "status"],
        joints,
        [],
        params,
    )
    if json_out:
        emit_json({"recording": str(target_path), "frames": len(poses), "status": result.status})
    else:
        info(f"wrote {target_path} and its truth: {len(poses)} frames ({result.status})")
