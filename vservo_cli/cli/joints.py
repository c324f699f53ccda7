"""`vservo joints`: the arm's joint values from the target's poses, through the inverse geometric model."""

import warnings
from pathlib import Path

import typer

from vservo_cli.cli.common import (
    BASE_FRAME_HELP,
    CAMERA_FRAME_HELP,
    TARGET_FRAME_HELP,
    all_or_nothing,
    emit_json,
    finite,
    info,
    loaded,
    parse_locks,
    progress,
    refuse_overwriting_inputs,
    refuse_same_outputs,
)
from vservo_cli.core.errors import FAILED, VservoError, VservoWarning
from vservo_cli.core.names import BASE_FRAME, NO_HEAD, TARGET_FRAME


@all_or_nothing
def joints(
    poses: Path = typer.Argument(..., metavar="POSES.csv", help="poses.csv from `vservo pose`."),
    robot: str = typer.Option(..., help="URDF file, or a built-in robot (gantry6, rov-arm6)."),
    ee_frame: str | None = typer.Option(
        None, help="End-effector frame of the URDF (default: the one link that ends the arm's chain, fingers aside)."
    ),
    rig: Path = typer.Option(..., help="Rig file: pt_M_m, e_M_o and the pan/tilt head."),
    pantilt: Path | None = typer.Option(
        None,
        help="Head angles: CSV 'frame, pan, tilt' (rad), or a recording "
        "with a sensor_msgs/JointState topic. Without it the head is at (0, 0).",
    ),
    topic: str | None = typer.Option(None, help="JointState topic of the --pantilt recording."),
    pan_joint: str = typer.Option("pan", help="The pan joint's name in the --pantilt JointState."),
    tilt_joint: str = typer.Option("tilt", help="The tilt joint's name in the --pantilt JointState."),
    q0: str | None = typer.Option(
        None, help="Joint values 'q0,q1,...' near the first frame's solution (the branch)."
    ),
    max_skew: float = typer.Option(
        0.005, min=0, callback=finite, help="A --pantilt recording: the head's angles are interpolated at each image's stamp "
        "from the JointState messages around it; a frame whose nearest message is further than this (s) is "
        "no-head (the head may have moved meanwhile, which would go into the pose)."
    ),
    lock: list[str] = typer.Option(
        [], metavar="JOINT=VALUE", help="Hold a joint at a value (repeat): a 7-joint arm solved as a 6-joint one."
    ),
    out: Path = typer.Option(..., help="joints.csv to write."),
    mcap: Path | None = typer.Option(
        None,
        help="Also an MCAP for Foxglove / rviz, at the images' stamps: /vservo/joint_states (the URDF's joint "
        "names), /vservo/target_pose, /tf pantilt_base → camera → target, and /tf_static pantilt_base → the "
        "URDF's base link (pt_M_m) and its end effector → target_on_arm (e_M_o).",
    ),
    camera_frame: str | None = typer.Option(None, help=CAMERA_FRAME_HELP),
    base_frame: str = typer.Option(BASE_FRAME, help=BASE_FRAME_HELP),
    target_frame: str = typer.Option(TARGET_FRAME, help=TARGET_FRAME_HELP),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Estimate q in every frame: q = f⁻¹(m_M_ec) with m_M_ec from eq. (31).

    Writes joints.csv (frame, t, stamp_ns, q0 … q{n-1}, branch, status, then σ of each joint when poses.csv has
    standard deviations). Status ok, no-pose, no-head, unreachable, singular, not-converged or branch-jump
    (q more than 1 rad from the previous frame's in a joint: another posture of the arm, give
    --q0); no solution in any frame is exit 1.

    \b
    Example:
      vservo joints poses.csv --robot gantry6 --rig calib/rig.yaml --pantilt pantilt.csv --out joints.csv
    """
    from vservo_cli.io.pantilt import head_angles
    from vservo_cli.io.recording import TfFrames, recorded_frame, write_joints_mcap
    from vservo_cli.io.rig_file import read_rig
    from vservo_cli.io.tables import read_poses, write_joints
    from vservo_cli.robot.joints import estimate_joints
    from vservo_cli.robot.model import load_robot

    loaded()

    refuse_same_outputs(out=out, mcap=mcap)
    refuse_overwriting_inputs(out, poses, rig, pantilt, robot)
    if mcap is not None:
        refuse_overwriting_inputs(mcap, poses, rig, pantilt, robot)
    held = parse_locks(lock)
    arm = load_robot(robot, ee_frame, held)
    the_rig = read_rig(rig)
    start = _parse_q0(q0, arm.nq) if q0 is not None else None
    rows_in = read_poses(poses)
    head = head_angles(pantilt, topic, rows_in, (pan_joint, tilt_joint), max_skew)
    angles = [head(r) for r in rows_in]
    frames = ((r.c_M_o, *(a or (None, None)), r.std) for r, a in zip(rows_in, angles, strict=True))
    results = list(progress(estimate_joints(arm, the_rig, frames, start), len(rows_in), "joints"))
    inputs = [Path(poses), Path(rig)] + ([Path(pantilt)] if pantilt and Path(pantilt).is_file() else [])
    params = {"robot": robot, "ee_frame": arm.frame_name, "joints": arm.joint_names, "locked": arm.locked,
              "q0": q0, "lock": held, "topic": topic,
              "pan_joint": pan_joint, "tilt_joint": tilt_joint, "max_skew": max_skew}  # fmt: skip
    write_joints(out, rows_in, results, arm.nq, inputs, params)
    if mcap is not None and rows_in:
        tf = TfFrames(recorded_frame(poses, camera_frame), base_frame, target_frame)
        links = (arm.base_link, arm.frame_name.removesuffix(":link"))  # the URDF's names, as Foxglove's
        write_joints_mcap(mcap, arm.joint_names, links, the_rig, rows_in, angles, results, tf, arm.locked)
    counts = {s: sum(r.status == s for r in results) for s in sorted({r.status for r in results})}
    if counts.get(NO_HEAD):
        warnings.warn(f"{pantilt}: {counts[NO_HEAD]} frames had no head reading within --max-skew {max_skew:g} s "
                      "of their stamp (no-head)", VservoWarning, stacklevel=1)  # fmt: skip
    if json_out:
        emit_json({"frames": len(results), "statuses": counts, "joints": arm.joint_names, "ee_frame": arm.frame_name})
    else:
        info(f"wrote {out}: " + ", ".join(f"{k} {s}" for s, k in counts.items())
             + f" (the end effector {arm.frame_name}; joints {', '.join(arm.joint_names)})")  # fmt: skip
    if not any(r.q is not None for r in results):
        raise VservoError(f"{poses}: no frame gave joint values ({', '.join(counts)})", FAILED)


def _parse_q0(text: str, n: int):
    import numpy as np

    try:
        q = np.array([float(x) for x in text.replace(" ", "").split(",") if x != ""])
    except ValueError:
        raise VservoError(f"--q0 {text!r}: expected {n} comma-separated numbers") from None
    if len(q) != n:
        raise VservoError(f"--q0 has {len(q)} values; the robot has {n} joints")
    if not np.isfinite(q).all():
        raise VservoError(f"--q0 {text!r}: every joint value must be a finite number")
    return q
