"""The servo laws, each against what its equation promises."""

import numpy as np
import pytest

from vservo_cli.control import laws as control
from vservo_cli.core.geometry import from_pose, homogeneous, inverse, rotation, thetau

rng = np.random.default_rng(9)


def random_pose(scale=0.3):
    return from_pose(rng.normal(0, scale, 3), rng.normal(0, 0.5, 3))


def test_position_law_decays_the_error_exponentially_and_decoupled():
    """Integrating eq. (5) for 1 s at gain λ leaves e·exp(−λ) of both errors, the translation on a
    straight line and the rotation about a fixed axis (geodesic)."""
    m_M_od, m_M_oc = random_pose(), random_pose()
    e0 = control.feature_error(m_M_oc, m_M_od)
    dt, lam = 1e-4, 2.0
    M = m_M_oc.copy()
    for _ in range(int(1 / dt)):
        V = control.position_law(M, m_M_od, lam)
        M = homogeneous(rotation(V[3:] * dt) @ M[:3, :3], M[:3, 3] + V[:3] * dt)  # twist in F_m, about o
    e1 = control.feature_error(M, m_M_od)
    np.testing.assert_allclose(e1, e0 * np.exp(-lam), rtol=2e-3, atol=1e-6)


def test_effector_twist_moves_the_effector_with_the_target():
    """Eq. (9)'s matrix: the effector twist that moves the rigidly held target with the wanted twist."""
    m_M_e = random_pose()
    e_T_o = np.array([0.02, -0.05, 0.1])
    target = rng.normal(size=6)
    V_e = control.effector_twist(m_M_e[:3, :3], e_T_o, target)
    # the target's origin moves as a point of the effector's body: v_o = v_e + ω × (m_R_e e_T_o)
    np.testing.assert_allclose(V_e[:3] + np.cross(V_e[3:], m_M_e[:3, :3] @ e_T_o), target[:3], atol=1e-12)
    np.testing.assert_allclose(V_e[3:], target[3:])


def test_joint_velocities_invert_a_regular_jacobian():
    """q̇ = J⁻¹ V of eq. (9) for a well-conditioned J, and a bounded answer at a singular one."""
    J = np.eye(6) + 0.3 * rng.normal(size=(6, 6))
    V = rng.normal(size=6)
    np.testing.assert_allclose(J @ control.joint_velocities(J, V), V, rtol=1e-4, atol=1e-6)
    J[:, 5] = J[:, 4]
    assert np.all(np.isfinite(control.joint_velocities(J, V)))


@pytest.mark.parametrize("frame", ["camera", "reference", "object"])
def test_desired_pose_applies_the_displacement_in_its_frame(frame):
    """(11)-(15): the desired pose differs from the initial one by ΔT, ΔR expressed in that frame."""
    ci_M_oi, ci_M_m = random_pose(), random_pose()
    ci_R_m = ci_M_m[:3, :3]
    dT, dR = rng.normal(0, 0.1, 3), rotation(rng.normal(0, 0.3, 3))
    ci_M_od = control.desired_pose(frame, ci_M_oi, ci_R_m, dT, dR)
    if frame == "object":
        np.testing.assert_allclose(inverse(ci_M_oi) @ ci_M_od, homogeneous(dR, dT), atol=1e-12)
    else:
        R = np.eye(3) if frame == "camera" else ci_R_m
        np.testing.assert_allclose(ci_M_od[:3, 3] - ci_M_oi[:3, 3], R @ dT, atol=1e-12)
        np.testing.assert_allclose(ci_M_od[:3, :3] @ ci_M_oi[:3, :3].T, R @ dR @ R.T, atol=1e-12)


def test_trajectory_update_integrates_the_velocity():
    """(21)-(26): advancing of(t) for 1 s at (V, Ω) in the object frame moves it by V t and turns it
    by Ω t about the moving frame's own axes."""
    ci_M_of = random_pose()
    V, W = np.array([0.05, 0.0, 0.0]), np.array([0.0, 0.0, 0.3])
    M = ci_M_of
    for _ in range(100):
        M = control.advance_trajectory("object", M, np.eye(3), V, W, 0.01)
    delta = inverse(ci_M_of) @ M
    np.testing.assert_allclose(thetau(delta[:3, :3]), W, atol=1e-12)
    assert np.linalg.norm(delta[:3, 3]) == pytest.approx(0.05 * 2 * np.sin(0.15) / 0.3, rel=1e-3)  # an arc


def test_centring_error_is_the_inverse_interaction_matrix():
    """e = L⁻¹ P for the L of eq. (32): the closed form of section 2.6 equals the matrix inverse."""
    for X, Y in rng.normal(0, 0.4, (20, 2)):
        L = np.array([[X * Y, -(1 + X * X)], [1 + Y * Y, -X * Y]])
        np.testing.assert_allclose(control.centring_error(X, Y), np.linalg.solve(L, [X, Y]), atol=1e-12)


def test_centring_law_integrator_removes_a_steady_offset():
    """A target drifting at constant speed in the image: the proportional law alone leaves a lag, the
    integrator of eq. (34) takes it to zero."""

    def final_offset(mu: float) -> float:
        law, dt = control.CentringLaw(gain=1.5, mu=mu), 0.04
        P = np.array([0.05, -0.03])
        for _ in range(3000):
            X, Y = P
            L = np.array([[X * Y, -(1 + X * X)], [1 + Y * Y, -X * Y]])
            P = P + dt * (L @ law(X, Y) + [0.01, 0.005])  # the camera turns at ω; the target drifts
        return float(np.linalg.norm(P))

    assert final_offset(0.0) > 2e-3
    assert final_offset(0.02) < 1e-4


def test_adaptive_gain_meets_its_three_settings():
    """λ(0), λ(∞) and the slope λ'(0) are what was asked; λ(0) = λ(∞) is a fixed gain."""
    g = control.AdaptiveGain(4.0, 0.4, 30.0)
    assert g(0) == pytest.approx(4.0) and g(1e6) == pytest.approx(0.4)
    assert (g(1e-7) - g(0)) / 1e-7 == pytest.approx(-30.0, rel=1e-4)
    assert control.AdaptiveGain(1.0, 1.0, 5.0)(3.0) == 1.0


def test_head_rates_reproduce_the_camera_rotation(backend):
    """Pan and tilt rates of eqs. (32)-(34) whose combined rotation has the wanted (ω_x, ω_y) in the
    camera frame, through a head with tilted axes and encoder scales."""
    from vservo_cli import kernels
    from vservo_cli.robot.head import PanTilt

    head = PanTilt(
        np.array([0.0, 0.0, 1.0]), np.array([0.05, 1.0, 0.0]) / np.hypot(0.05, 1.0),
        from_pose(np.array([0.01, 0.0, 0.05]), np.array([0.01, -0.02, 0.0])),
        from_pose(np.array([0.0, 0.03, 0.02]), np.array([-1.5, 0.02, 0.01])), (0.0, 0.0), (1.02, 0.98),
    )  # fmt: skip
    for _ in range(20):
        pan, tilt = rng.uniform(-1.5, 1.5, 2)
        omega = rng.normal(0, 0.2, 2)
        pt_M_cc = head.pt_M_c(pan, tilt)
        a = head.angles(pan, tilt)[0]
        r = kernels.head_rates(omega, pt_M_cc, a, head.pan_axis, head.pan_M_tilt, head.tilt_axis, *head.scale)
        c_R_pt = pt_M_cc[:3, :3].T
        c_R_tilt = c_R_pt @ rotation(a * head.pan_axis) @ head.pan_M_tilt[:3, :3]
        joint = r * np.array(head.scale)  # the joints' rates, from the encoders'
        w = joint[0] * c_R_pt @ head.pan_axis + joint[1] * c_R_tilt @ head.tilt_axis
        np.testing.assert_allclose(w[:2], omega, atol=1e-12)


def test_desired_pose_in_the_current_camera_is_the_reference_frame_goal():
    """Eq. (10) re-expresses the goal in the current camera frame as the head moves; it is the same
    target pose as eq. (7)'s m_M_od seen through the current camera."""
    pt_M_m, pt_M_ci, pt_M_cc, ci_M_od = random_pose(), random_pose(), random_pose(), random_pose()
    m_M_od = inverse(pt_M_m) @ pt_M_ci @ ci_M_od  # eq. (7)
    cc_M_od = control.desired_in_current_camera(inverse(pt_M_cc), pt_M_ci, ci_M_od)  # eq. (10)
    np.testing.assert_allclose(cc_M_od, inverse(pt_M_cc) @ pt_M_m @ m_M_od, atol=1e-12)
