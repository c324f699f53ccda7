"""The head's odometry per frame: from a CSV ``frame, pan, tilt`` or a recording's JointState topic."""

from pathlib import Path

import numpy as np

from vservo_cli.core.errors import VservoError
from vservo_cli.io.recording import read_joint_states
from vservo_cli.io.tables import check_head_angles, read_joint_table, read_pantilt

MAX_SKEW_S = 0.005  # a head reading further than this from an image's stamp is not taken for it


def head_angles(pantilt: Path | None, topic: str | None, rows, joints: tuple[str, str] = ("pan", "tilt"),
                max_skew: float = MAX_SKEW_S):  # fmt: skip
    """A function from a pose row (its ``frame`` and ``t``) to the head's (pan, tilt) then: the CSV's
    row of that frame, or, from a recording, the angles at the row's stamp interpolated linearly
    between the JointState messages around it (the head's ``joints`` found by name) — None when the
    nearest message is more than ``max_skew`` away (the head moved meanwhile: taking the last one
    puts its motion into the pose); (0, 0) without a source."""
    if pantilt is None:
        if topic is not None:
            raise VservoError("--topic names a JointState topic of the --pantilt recording: give --pantilt")
        return lambda r: (0.0, 0.0)
    if Path(pantilt).suffix.lower() == ".csv":
        table = read_pantilt(pantilt)
        missing = [r.frame for r in rows if r.frame not in table]
        if missing:
            raise VservoError(f"{pantilt}: no head angles for frame {missing[0]}")
        return lambda r: table[r.frame]

    states = read_joint_states(pantilt, topic, joints)
    if not states:
        raise VservoError(f"{pantilt}: the JointState topic has no message")
    for t, angles in states:
        check_head_angles(*angles[:2], f"{pantilt}: the JointState at t = {t / 1e9!r}")
    times = np.array([t for t, _ in states], dtype=np.int64)  # integer ns: the skew compared exactly
    values = np.array([np.asarray(a[:2], dtype=float) for _, a in states])
    since = (times - times[0]) / 1e9  # seconds from the first message: interpolated without an epoch's rounding
    skew = round(max_skew * 1e9)

    def at(r):
        k = int(np.searchsorted(times, r.stamp_ns))  # the messages around the stamp: k - 1 and k
        if min(abs(int(times[i]) - r.stamp_ns) for i in (k - 1, k) if 0 <= i < len(times)) > skew:
            return None
        return tuple(float(np.interp((r.stamp_ns - int(times[0])) / 1e9, since, values[:, j])) for j in range(2))

    return at


def arm_joints(path: Path, topic: str | None, names: list[str], rows) -> dict[int, np.ndarray]:
    """The arm's known joint values per pose row's frame: a CSV ``frame, q0 …`` or, from a
    recording's JointState topic, the joints named as in the URDF, the last message at or before
    each row's time."""
    if Path(path).suffix.lower() == ".csv":
        return read_joint_table(path, len(names))

    states = read_joint_states(path, topic, tuple(names))
    if not states:
        raise VservoError(f"{path}: the JointState topic has no message")
    latest = _latest(states)
    return {r.frame: latest(r.stamp_ns) for r in rows if r.stamp_ns >= states[0][0] - STAMP_TOLERANCE_NS}


def _latest(states):
    """Stamp (ns) → the values of the last (stamp, values) at or before it (the first before they start)."""
    times = np.array([t for t, _ in states], dtype=np.int64)

    def at(t_ns: int):
        # "at" within a microsecond: a table of an older vservo has its stamps from float seconds
        k = int(np.clip(np.searchsorted(times, t_ns + STAMP_TOLERANCE_NS, side="right") - 1, 0, len(times) - 1))
        return np.asarray(states[k][1], dtype=float)

    return at


STAMP_TOLERANCE_NS = 1000
