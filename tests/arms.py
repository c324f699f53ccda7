"""Arms for the joints tests: a 6-dof URDF of another structure than the built-ins, a rig, a smooth
joint path, and the files of a run along it (poses, pan/tilt, commanded joints, rig)."""

import csv
from pathlib import Path

import numpy as np

from vservo_cli.core.geometry import from_pose, inverse, to_pose
from vservo_cli.io.rig_file import write_rig
from vservo_cli.io.tables import POSE_COLUMNS, STD_COLUMNS
from vservo_cli.robot.head import PanTilt, Rig
from vservo_cli.robot.model import fk

POSE_HEADER = [*POSE_COLUMNS, *STD_COLUMNS]

# A 6-dof arm of another structure than the built-ins: an offset shoulder, a non-spherical wrist.
OTHER_URDF = """<?xml version="1.0"?>
<robot name="offset6">
  <link name="l0"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="l5"/><link name="l6"/>
  <link name="tool"/>
  <joint name="a" type="revolute"><parent link="l0"/><child link="l1"/><origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.05 0.1 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="c" type="prismatic"><parent link="l2"/><child link="l3"/><origin xyz="0.4 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.3" effort="1" velocity="1"/></joint>
  <joint name="d" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="0.1 0 0.03"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="e" type="revolute"><parent link="l4"/><child link="l5"/><origin xyz="0.08 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="f" type="revolute"><parent link="l5"/><child link="l6"/><origin xyz="0.06 0.02 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="t" type="fixed"><parent link="l6"/><child link="tool"/><origin xyz="0.05 0 0" rpy="0.3 0 0"/></joint>
</robot>
"""


def rig_for_tests() -> Rig:
    head = PanTilt(
        np.array([0.0, 0, 1]),
        np.array([1.0, 0, 0]),
        from_pose(np.array([0, 0, 0.08]), np.zeros(3)),
        from_pose(np.array([0.0, 0.03, 0.05]), np.array([-np.pi / 2, 0, 0])),
    )
    return Rig(
        from_pose(np.array([0.1, 1.4, 0.2]), np.array([0.05, -0.02, 1.5])),
        from_pose(np.array([0.01, -0.02, 0.09]), np.array([0.1, 0.2, -0.3])),
        head,
    )


def write_run(folder: Path, robot, qs, heads, std=1e-4):
    """poses.csv, pantilt.csv, commanded.csv and rig.yaml of a run along ``qs`` with the head at ``heads``."""
    rig = rig_for_tests()
    write_rig(rig, folder / "rig.yaml")
    with (
        open(folder / "poses.csv", "w", newline="") as f,
        open(folder / "pantilt.csv", "w", newline="") as g,
        open(folder / "commanded.csv", "w", newline="") as h,
    ):
        pw, gw, hw = csv.writer(f), csv.writer(g), csv.writer(h)
        pw.writerow(POSE_HEADER)
        gw.writerow(["frame", "pan", "tilt"])
        hw.writerow(["frame", *[f"q{i}" for i in range(robot.nq)]])
        for k, (q, (pan, tilt)) in enumerate(zip(qs, heads, strict=True)):
            cc_M_oc = inverse(rig.pantilt.pt_M_c(pan, tilt)) @ rig.pt_M_m @ fk(robot, q) @ rig.e_M_o
            t, tu = to_pose(cc_M_oc)
            pw.writerow(
                [
                    k,
                    k / 25,
                    k * 40_000_000,
                    *(repr(float(x)) for x in t),
                    *(repr(float(x)) for x in tu),
                    8,
                    0.1,
                    "ok",
                    *[std] * 6,
                ]
            )
            gw.writerow([k, repr(float(pan)), repr(float(tilt))])
            hw.writerow([k, *(repr(float(x)) for x in q)])
    return rig


def trajectory(robot, n=60, centre=None):
    """A smooth joint path and head motion; ``centre`` keeps it clear of the arm's singularities."""
    centre = 0.5 * (robot.lower + robot.upper) if centre is None else centre
    span = 0.12 * (robot.upper - robot.lower)
    qs = [centre + span * np.sin(np.arange(1, robot.nq + 1) * 0.04 * k + 0.3) for k in range(n)]
    heads = [(0.15 * np.sin(0.05 * k), 0.1 * np.cos(0.04 * k)) for k in range(n)]
    return qs, heads


def read_q(path: Path, n: int):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return rows, np.array([[float(r[f"q{i}"]) for i in range(n)] for r in rows])
