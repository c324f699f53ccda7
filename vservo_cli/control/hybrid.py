"""2½-D visual servoing (Malis, Chaumette and Boudet, "2 1/2 D visual servoing", IEEE T-RA 1999) of
a target held by the arm, watched by a fixed camera.

The features, from the pose estimate: a reference point of the target — its dots' centroid — by its
normalised image coordinates and log depth, e_t = (x − x*, y − y*, log Z/Z*), and the rotation from
the desired to the current target orientation in the camera frame, e_r = θu(c_R_o · c_R_o*ᵀ). Its
interaction matrix is upper block-triangular: the rotation is decoupled from the translation, and
the reference point, driven by e_t alone, moves along a straight line in the image.
"""

import numpy as np

from vservo_cli.core.geometry import L_omega, cross, skew, thetau


def features(c_M_o: np.ndarray, c_M_od: np.ndarray, o_P_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """e = (x − x*, y − y*, log Z/Z*, θu(c_R_o c_R_odᵀ)) of the reference point o_P_r (in the target
    frame) and the target's orientation; with the current point c_P_r."""
    c_P_r = c_M_o[:3, :3] @ o_P_r + c_M_o[:3, 3]
    c_P_d = c_M_od[:3, :3] @ o_P_r + c_M_od[:3, 3]
    e_t = np.array([c_P_r[0] / c_P_r[2] - c_P_d[0] / c_P_d[2], c_P_r[1] / c_P_r[2] - c_P_d[1] / c_P_d[2],
                    np.log(c_P_r[2] / c_P_d[2])])  # fmt: skip
    return np.concatenate([e_t, thetau(c_M_o[:3, :3] @ c_M_od[:3, :3].T)]), c_P_r


def interaction(c_P_r: np.ndarray, e_r: np.ndarray) -> np.ndarray:
    """L (6×6) of the target's twist (v, ω) in the camera frame about the camera's origin: ė = L (v, ω).

    The reference point moves as Ṗ = v + ω × P, and (x, y, log Z) as A Ṗ with
    A = [[1, 0, −x], [0, 1, −y], [0, 0, 1]] / Z; the rotation error as L_ω ω (Malis 1999)."""
    X, Y, Z = c_P_r
    A = np.array([[1.0, 0.0, -X / Z], [0.0, 1.0, -Y / Z], [0.0, 0.0, 1.0]]) / Z
    L = np.zeros((6, 6))
    L[:3, :3], L[:3, 3:], L[3:, 3:] = A, -A @ skew(c_P_r), L_omega(e_r)
    return L


def hybrid_law(e: np.ndarray, c_P_r: np.ndarray, c_T_o: np.ndarray, gain: float) -> np.ndarray:
    """The target's twist in the camera frame (V of its origin, Ω) with ė = −λ e: (v, ω) = −λ L⁻¹ e
    about the camera's origin, moved to the target's origin c_T_o, V = v + ω × c_T_o."""
    v_w = -gain * np.linalg.solve(interaction(c_P_r, e[3:]), e)
    v, w = v_w[:3], v_w[3:]
    return np.concatenate([v + cross(w, c_T_o), w])
