"""The servo laws of sections 2.2–2.6: position control, velocity control, the pan/tilt head.

Poses are homogeneous matrices named by their frames (the paper's notation); twists are (V, Ω),
translation first, in the manipulator's reference frame F_m unless their name says otherwise.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from vservo_cli.core.geometry import cross, damped_least_squares, homogeneous, rotation, thetau
from vservo_cli.core.names import CAMERA, OBJECT, REFERENCE


def position_law(
    m_M_oc: np.ndarray, m_M_od: np.ndarray, gain: float, e: np.ndarray | None = None
) -> np.ndarray:
    """Reference-frame twist (V, Ω) of the target, eq. (5).

    The error is P − P_d = (m_T_oc − m_T_od, θu of od_R_oc), `feature_error` (``e`` when the caller
    has it already); rotation and translation are decoupled.
    """
    if e is None:
        e = feature_error(m_M_oc, m_M_od)
    return np.concatenate([-gain * e[:3], -gain * m_M_oc[:3, :3] @ e[3:]])


def feature_error(m_M_oc: np.ndarray, m_M_od: np.ndarray) -> np.ndarray:
    """P − P_d of eqs. (3)/(17): (m_T_oc − m_T_od, θu of od_R_oc)."""
    return np.concatenate([m_M_oc[:3, 3] - m_M_od[:3, 3], thetau(m_M_od[:3, :3].T @ m_M_oc[:3, :3])])


def effector_twist(m_R_ec: np.ndarray, e_T_o: np.ndarray, object_twist: np.ndarray) -> np.ndarray:
    """The end effector's twist from the target's, the matrix of eqs. (9) and (27):
    V_e = V_o + m_R_ec [e_T_o]× ec_R_m Ω, Ω unchanged (the target is rigidly held)."""
    V, W = object_twist[:3], object_twist[3:]
    return np.concatenate([V + m_R_ec @ cross(e_T_o, m_R_ec.T @ W), W])


def joint_velocities(J: np.ndarray, effector: np.ndarray, damping: float = 1e-6) -> np.ndarray:
    """q̇ = J⁻¹(q) times the effector twist, eq. (9); damped near a singularity instead of exploding."""
    return damped_least_squares(J, effector, damping, relative=True)


# ---------------------------------------------------------------------------------------------
# Desired positions, section 2.3.3


def desired_pose(
    frame: str, ci_M_oi: np.ndarray, ci_R_m: np.ndarray, dT: np.ndarray, dR: np.ndarray
) -> np.ndarray:
    """ci_M_od, the desired target pose in the initial camera frame, from a displacement (ΔT, ΔR) in
    the initial camera frame (11)(12), the reference frame (13)(14) or the initial object frame (15)."""
    if frame == CAMERA:
        return homogeneous(dR @ ci_M_oi[:3, :3], ci_M_oi[:3, 3] + dT)
    if frame == REFERENCE:
        m_R_oi = ci_R_m.T @ ci_M_oi[:3, :3]
        return homogeneous(ci_R_m @ dR @ m_R_oi, ci_M_oi[:3, 3] + ci_R_m @ dT)
    if frame == OBJECT:
        return ci_M_oi @ homogeneous(dR, dT)
    raise ValueError(f"unknown frame {frame!r} (camera, reference, object)")


def desired_in_current_camera(cc_M_pt: np.ndarray, pt_M_ci: np.ndarray, ci_M_od: np.ndarray) -> np.ndarray:
    """cc_M_od = cc_M_pt · pt_M_ci · ci_M_od, eq. (10): where the goal is seen as the head moves."""
    return cc_M_pt @ pt_M_ci @ ci_M_od


# ---------------------------------------------------------------------------------------------
# Velocity control, section 2.4


def advance_trajectory(
    frame: str, ci_M_of: np.ndarray, ci_R_m: np.ndarray, V: np.ndarray, W: np.ndarray, dt: float
) -> np.ndarray:
    """ci_M_of(t + Δt) from ci_M_of(t) and the operator's velocity (V, Ω = ω v) in ``frame``:
    object (21)(22), camera (23)(24) or reference (25)(26). ΔR is section 2.4.2's rotation by ωΔt
    about v, i.e. exp([Ω Δt]×)."""
    dR = rotation(np.asarray(W, dtype=float) * dt)
    return desired_pose(frame, ci_M_of, ci_R_m, np.asarray(V) * dt, dR)


def velocity_in_reference(
    frame: str, twist: np.ndarray, m_R_cc: np.ndarray, m_R_oc: np.ndarray
) -> np.ndarray:
    """(V, Ω) in F_m from the frame the operator gave it in: camera (28), object (29) or reference."""
    R = {CAMERA: m_R_cc, OBJECT: m_R_oc, REFERENCE: np.eye(3)}[frame]
    return np.concatenate([R @ twist[:3], R @ twist[3:]])


def velocity_law(
    m_M_oc: np.ndarray, m_M_of: np.ndarray, gain: float, feedforward: np.ndarray, e: np.ndarray | None = None
) -> np.ndarray:
    """The target's reference-frame twist of eq. (27): −λ (P − P_d(t)) of eq. (17), plus the
    trajectory's own velocity (V, Ω) in F_m, which removes the tracking lag."""
    return position_law(m_M_oc, m_M_of, gain, e) + feedforward


# ---------------------------------------------------------------------------------------------
# Pan/tilt, section 2.6


def centring_error(X: float, Y: float) -> np.ndarray:
    """e = L⁺ (P − P_d) for the centre of gravity P = (X, Y) and P_d = 0, eqs. (32) and (33)."""
    d = 1.0 + X * X + Y * Y
    return np.array([Y / d, -X / d])


@dataclass
class CentringLaw:
    """T_k = −λ₂ e_k − (∂e/∂t)_k with the integrator of eq. (34), (33): the camera's rotation velocity
    (ω_x, ω_y) that keeps the target's centre of gravity at the image centre.

    The estimate of the target's own motion accumulates the error, μ Σ_j e_j, with the sign that makes
    it act with the proportional term: a target moving steadily leaves no lasting offset.
    """

    gain: float
    mu: float
    total: np.ndarray = field(init=False, default_factory=lambda: np.zeros(2))

    def __call__(self, X: float, Y: float) -> np.ndarray:
        e = centring_error(X, Y)
        self.total = self.total + e
        return -self.gain * e - self.mu * self.total


# ---------------------------------------------------------------------------------------------
# Gains


@dataclass(frozen=True)
class AdaptiveGain:
    """λ(x) = a·exp(−b x) + c set by λ(0), λ(∞) and the slope λ′(0) (its magnitude), as in the paper's
    experiments: a high gain near the goal for a fast end, a low one far from it for a gentle start.
    λ(0) = λ(∞) gives a fixed gain."""

    at_zero: float
    at_infinity: float
    slope_at_zero: float

    def __call__(self, x: float) -> float:
        a = self.at_zero - self.at_infinity
        if a == 0:
            return self.at_zero
        b = self.slope_at_zero / a
        return a * math.exp(-b * x) + self.at_infinity
