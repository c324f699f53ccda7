"""The judge, the one place where belief and truth meet: the achieved displacement measured as the
paper did, with the robot's odometry (forward kinematics of the plant's q and the hand-measured
e_M_o, section 3.2) and the true error."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vservo_cli.control.messages import Measurement
from vservo_cli.core.camera import project
from vservo_cli.core.geometry import homogeneous, inverse, rotation, thetau
from vservo_cli.core.names import OBJECT, REFERENCE
from vservo_cli.experiment.scenario import ImageTask, Setup, VelocityTask
from vservo_cli.robot.model import fk


def displacement(frame: str, m_M_a: np.ndarray, m_M_b: np.ndarray, m_M_ci: np.ndarray) -> np.ndarray:
    """(ΔT mm, ΔR as θu deg) taking pose a to pose b, expressed as the task's ``frame`` defines it
    (eqs. (11)-(15)): in the initial object frame, the initial camera frame or the reference frame."""
    if frame == OBJECT:
        a_M_b = inverse(m_M_a) @ m_M_b
        dT, dR = a_M_b[:3, 3], a_M_b[:3, :3]
    else:
        R = np.eye(3) if frame == REFERENCE else m_M_ci[:3, :3].T
        dT = R @ (m_M_b[:3, 3] - m_M_a[:3, 3])
        dR = R @ m_M_b[:3, :3] @ m_M_a[:3, :3].T @ R.T
    return np.concatenate([1e3 * dT, np.degrees(thetau(dR))])


class Judge:
    """The achieved and desired displacements, and the error between them, as measured with
    ``e_M_o``: the hand-measured (believed) one is the paper's way (section 3.2, the robot's
    odometry); the true one gives the true error. The plant's q goes through the true arm; the
    desired pose is the task's displacement made exactly from the start, in the true initial camera
    frame."""

    def __init__(self, setup: Setup, task, view: Measurement, q_start: np.ndarray, e_M_o: np.ndarray):
        self.robot, self.e_M_o = setup.true.robot, e_M_o
        rig = setup.true.rig
        self.frame = task.frame
        self.m_M_ci = inverse(rig.pt_M_m) @ rig.pantilt.pt_M_c(view.pan, view.tilt)
        self.m_M_oi = self.odometry(q_start)
        self.m_M_od = None if isinstance(task, VelocityTask) else self._goal(task)
        self.desired = None if self.m_M_od is None else self.achieved(self.m_M_od)

    def odometry(self, q: np.ndarray) -> np.ndarray:
        return fk(self.robot, q) @ self.e_M_o

    def _goal(self, task) -> np.ndarray:
        """The pose the task ends at. A velocity segment after the goals counts as the displacement
        it asks for (velocity × duration: exact for a translation or a rotation alone)."""
        image = isinstance(task, ImageTask)
        m_M_o = self.odometry(np.array(task.learn_q, dtype=float)) if image else self.m_M_oi
        steps = [(s.frame, np.array(s.translation_mm), np.array(s.rotation_deg))
                 for s in ([] if image else [task]) + list(task.then)]  # fmt: skip
        steps += [(s.frame or task.frame, s.duration_s * np.array(s.velocity_mm_s),
                   s.duration_s * np.array(s.rotation_deg_s)) for s in getattr(task, "then_velocity", [])]  # fmt: skip
        for frame, translation_mm, rotation_deg in steps:
            dT, dR = translation_mm / 1e3, rotation(np.radians(rotation_deg))
            if frame == OBJECT:
                m_M_o = m_M_o @ homogeneous(dR, dT)
            else:
                R = np.eye(3) if frame == REFERENCE else self.m_M_ci[:3, :3]
                m_M_o = homogeneous(R @ dR @ R.T @ m_M_o[:3, :3], m_M_o[:3, 3] + R @ dT)
        return m_M_o

    def achieved(self, m_M_o: np.ndarray) -> np.ndarray:
        """The displacement from the start to m_M_o (as the odometry gives it)."""
        return displacement(self.frame, self.m_M_oi, m_M_o, self.m_M_ci)

    def error(self, q: np.ndarray) -> tuple[float, float]:
        """How far the target at q is from the goal: (mm, deg of the rotation between them)."""
        if self.m_M_od is None:
            return math.nan, math.nan
        m_M_o = self.odometry(q)
        d_M_o = inverse(self.m_M_od) @ m_M_o
        return 1e3 * float(np.linalg.norm(m_M_o[:3, 3] - self.m_M_od[:3, 3])), math.degrees(
            float(np.linalg.norm(thetau(d_M_o[:3, :3])))
        )


@dataclass(frozen=True)
class PathMeasures:
    """How a run went to its goal, the measures Gans, Corke and Hutchinson compare laws by (ICRA
    2002), all on the truth: NaN where a run has no path (it never moved) or the camera no size."""

    path_mm: float = math.nan  # the length of the target's path
    excess_path_mm: float = math.nan  # beyond the straight line from its start to its end
    border_px: float = math.nan  # the smallest margin of any dot's image to the image border (< 0: out)
    retreat_mm: float = math.nan  # the target's farthest range from the camera beyond its start's and end's
    joint_margin: float = math.nan  # the nearest approach to a joint limit, a fraction of that joint's range


def path_measures(truth, trajectory: list[np.ndarray], head: list[tuple[float, float]], q: list[np.ndarray],
                  c_M_o: np.ndarray | None = None) -> PathMeasures:  # fmt: skip
    """The path measures of a run from its true target poses m_M_o, the head's true angles and the
    plant's q at each iteration, seen by the true camera on the true rig (``truth``; ``c_M_o``, the
    target in the camera at each iteration, where the caller has it)."""
    if not trajectory:
        return PathMeasures()
    m_M_o = np.array(trajectory)
    T = m_M_o[:, :3, 3]
    path = float(np.linalg.norm(np.diff(T, axis=0), axis=1).sum())
    rig, cam, target = truth.rig, truth.camera, truth.target
    if c_M_o is None:
        c_M_o = np.array([inverse(rig.pantilt.pt_M_c(pan, tilt)) @ rig.pt_M_m for pan, tilt in head]) @ m_M_o
    ranges = np.linalg.norm(c_M_o[:, :3, 3], axis=1)
    border = math.nan
    if cam.width and cam.height:
        c_P = target.xyz @ c_M_o[:, :3, :3].transpose(0, 2, 1) + c_M_o[:, None, :3, 3]  # (k, n, 3)
        uv = project(cam, c_P.reshape(-1, 3))
        border = float(np.minimum(uv, [cam.width - 1, cam.height - 1] - uv).min())
    robot = truth.robot
    bounded = ~np.asarray(robot.continuous, dtype=bool) if len(robot.continuous) else np.ones(robot.nq, dtype=bool)
    span = (robot.upper - robot.lower)[bounded]
    Q = np.array(q)[:, bounded]
    margin = float((np.minimum(Q - robot.lower[bounded], robot.upper[bounded] - Q) / span).min()) if span.size else math.nan
    return PathMeasures(
        1e3 * path, 1e3 * (path - float(np.linalg.norm(T[-1] - T[0]))), border,
        1e3 * max(0.0, float(ranges.max() - max(ranges[0], ranges[-1]))), margin,
    )  # fmt: skip
