"""Joints from poses, eq. (31): the target's pose in the camera, through the rig and the inverse
geometric model, to q, frame after frame, with its σ and the changes of posture flagged."""

import warnings
from dataclasses import dataclass

import numpy as np

from vservo_cli.core.errors import VservoWarning
from vservo_cli.core.geometry import from_pose, to_pose
from vservo_cli.core.names import BRANCH_JUMP as BRANCH_JUMP_STATUS
from vservo_cli.core.names import NO_HEAD, NO_POSE, OK
from vservo_cli.robot.head import Rig, m_M_ec
from vservo_cli.robot.ik import ik
from vservo_cli.robot.model import Robot


@dataclass(frozen=True)
class JointResult:
    """One frame's joint estimate, or why there is none; ``std`` from the pose's standard deviations."""

    q: np.ndarray | None
    status: str  # ok, no-pose, unreachable, singular, not-converged
    branch: int | None = None
    std: np.ndarray | None = None
    solutions: int = 0  # how many the inverse geometric model had


BRANCH_JUMP = 1.0  # rad (or m) of one joint between two frames: a change of posture, not a motion


def estimate_joints(robot: Robot, rig: Rig, frames, q0: np.ndarray | None = None):
    """q from each frame's pose and head angles: eq. (31) then eq. (30).

    ``frames`` yields (cc_M_oc or None, pan, tilt (both None: no head reading then), σ of (t, θu) or
    None). The first frame takes the
    solution nearest ``q0`` (the operator's choice) or, without it, nearest the middle of the joint
    ranges, with a warning when there are several; later frames the one nearest the previous q. A
    solution more than BRANCH_JUMP from the previous frame's in some joint is ``branch-jump``: the
    arm cannot have moved so far, the inverse model has changed posture (give --q0).
    """
    previous = None
    for k, (cc_M_oc, pan, tilt, std) in enumerate(frames):
        if cc_M_oc is None:
            yield JointResult(None, NO_POSE)
            continue
        if pan is None:  # no head reading near the image's stamp
            yield JointResult(None, NO_HEAD)
            continue
        result = joints_from_pose(robot, m_M_ec(rig, pan, tilt, cc_M_oc), previous, q0)
        if result.q is None:
            yield result
            continue
        if previous is None and q0 is None and result.solutions > 1:
            warnings.warn(
                f"frame {k}: {result.solutions} solutions of the inverse geometric model; "
                "taking the one nearest the middle of the joint ranges (give --q0 to choose)",
                VservoWarning,
                stacklevel=2,
            )
        sigma = None if std is None else _joint_std(robot, rig, pan, tilt, cc_M_oc, result.q, std)
        status = result.status
        if previous is not None and status == OK and np.abs(result.q - previous).max() > BRANCH_JUMP:
            status = (
                BRANCH_JUMP_STATUS  # the nearest solution is another posture: not a motion between frames
            )
        previous = result.q
        yield JointResult(result.q, status, result.branch, sigma, result.solutions)


def joints_from_pose(
    robot: Robot, m_M_e: np.ndarray, previous: np.ndarray | None, q0: np.ndarray | None = None
) -> JointResult:
    """One frame's q from the end effector's pose, eq. (30): the solution nearest the previous
    frame's q, or nearest ``q0`` (the operator's choice of branch) when there is none yet."""
    solution = ik(robot, m_M_e, previous if previous is not None else q0)
    if not solution.solutions:
        return JointResult(None, solution.status)
    return JointResult(
        solution.solutions[0], solution.status, solution.branches[0], None, len(solution.solutions)
    )


def _joint_std(robot, rig, pan, tilt, cc_M_oc, q, std, h: float = 1e-6) -> np.ndarray | None:
    """σ of q from σ of the pose's (t, θu), by central differences of the inverse model."""
    t, tu = to_pose(cc_M_oc)
    p = np.concatenate([t, tu])
    D = np.zeros((robot.nq, 6))
    for i in range(6):
        qs = []
        for sign in (1, -1):
            pp = p.copy()
            pp[i] += sign * h
            sol = ik(robot, m_M_ec(rig, pan, tilt, from_pose(pp[:3], pp[3:])), q)
            if not sol.solutions:
                return None
            qs.append(sol.solutions[0])
        D[:, i] = (qs[0] - qs[1]) / (2 * h)
    return np.sqrt((D**2) @ (np.asarray(std) ** 2))
