"""Image-based visual servoing (IBVS) of a target held by the arm, watched by a fixed camera.

The features are the dots' normalised image coordinates s = (x, y); the interaction matrix of a
point (Chaumette and Hutchinson, "Visual servo control I", 2006, eq. (11)) is written for a moving
camera. Eye-to-hand it is the target that moves: a target twist (v, ω) in the camera frame, about
the camera's origin, moves the dots as the camera's twist (−v, −ω) would, so ṡ = −L (v, ω), and the
law ṡ = −λ (s − s*) asks (v, ω) = λ L⁺ (s − s*).
"""

from typing import Literal

import numpy as np

from vservo_cli.core.geometry import cross

Depth = Literal["current", "desired", "mean"]


def point_interaction(xy: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """L (2N×6) of N points at normalised coordinates ``xy`` (N×2) and depths ``Z`` (N): ṡ = L v_c
    for the camera's twist v_c = (v, ω) in its own frame, the points still."""
    x, y = xy[:, 0], xy[:, 1]
    inv = 1.0 / Z
    L = np.zeros((2 * len(xy), 6))
    L[0::2] = np.column_stack([-inv, 0 * x, x * inv, x * y, -(1 + x * x), y])
    L[1::2] = np.column_stack([0 * x, -inv, y * inv, 1 + y * y, -x * y, -x])
    return L


def interaction(rule: Depth, s: np.ndarray, Z: np.ndarray, s_d: np.ndarray, Z_d: np.ndarray) -> np.ndarray:
    """The L the law inverts: at the current features and the current pose estimate's depths, at the
    desired ones, or the mean of the two, ½ (L + L*) (Chaumette and Hutchinson 2006, section V-B)."""
    if rule == "current":
        return point_interaction(s, Z)
    if rule == "desired":
        return point_interaction(s_d, Z_d)
    return 0.5 * (point_interaction(s, Z) + point_interaction(s_d, Z_d))


def image_law(L: np.ndarray, e: np.ndarray, c_T_o: np.ndarray, gain: float) -> np.ndarray:
    """The target's twist in the camera frame (V of its origin, Ω) that drives the feature error
    e = s − s* (2N) to zero: (v, ω) = λ L⁺ e about the camera's origin, moved to the target's origin
    c_T_o, V = v + ω × c_T_o."""
    v_w = gain * np.linalg.lstsq(L, e, rcond=None)[0]
    v, w = v_w[:3], v_w[3:]
    return np.concatenate([v + cross(w, c_T_o), w])
