"""What travels between the controller and the arm: the Measurement it gets each frame and the
Command it sends back."""

from typing import NamedTuple

import numpy as np


class Measurement(NamedTuple):
    """One frame as the controller gets it: the ids of the target's dots seen and their pixels (n×2),
    the head's angles (its odometry, rad), the time (s), and q only for an instrumented arm."""

    t: float
    ids: np.ndarray
    uv: np.ndarray
    pan: float
    tilt: float
    q: np.ndarray | None = None


class Command(NamedTuple):
    """What to send: joint velocities and head rates (SI units), with what they came from — the
    feature error P − P_d (3)/(17), the target's twist (V, Ω) in F_m, the estimated q and the goal
    m_M_od (or the trajectory point m_M_of) as believed, and where the current camera sees it
    (``cc_M_od``, eq. (10): to draw the desired position on the image as the head turns).

    ``status`` is this iteration's: the inverse model's (``ok``, ``singular``; ``unreachable`` or
    ``not-converged`` when it had no solution and the servo held the last q̂), or why the servo
    stopped without a law (``target-lost``, ``unreachable``, ``not-converged``, ``diverged``). ``done``: stop sending; ``Servo.state.status`` then says how the servo ended."""

    qdot: np.ndarray
    head_rates: np.ndarray
    error: np.ndarray
    twist: np.ndarray
    q_hat: np.ndarray | None
    status: str
    done: bool
    reference: np.ndarray | None = None
    cc_M_od: np.ndarray | None = None  # the goal as the current camera sees it, eq. (10)
