"""The head's odometry per frame: from a CSV ``frame, pan, tilt`` or a recording's JointState topic."""

from pathlib import Path

import numpy as np

from vservo_cli.errors import VservoError


def head_angles(pantilt: Path | None, topic: str | None, rows):
    """A function from a pose row (its ``frame`` and ``t``) to the head's (pan, tilt) then: the CSV's
    row of that frame, or the last JointState message at or before t; (0, 0) without a source."""
    from vservo_cli.io.tables import check_head_angles, read_pantilt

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
    from vservo_cli.io.sources import read_joint_states

    states = read_joint_states(pantilt, topic)
    if not states:
        raise VservoError(f"{pantilt}: the JointState topic has no message")
    for t, angles in states:
        check_head_angles(*angles[:2], f"{pantilt}: the JointState at t = {t!r}")
    times = np.array([t for t, _ in states])

    def at(r):
        k = int(
            np.clip(np.searchsorted(times, r.t + 1e-9) - 1, 0, len(times) - 1)
        )  # the last message at or before t
        return tuple(float(x) for x in states[k][1])

    return at
