"""geometry.py against SciPy's Rotation and Pinocchio's exp3/log3, on random and edge-case rotations."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from vservo_cli.core.geometry import (
    L_omega,
    compose,
    from_pose,
    inverse,
    rotation,
    skew,
    thetau,
    to_pose,
)

rng = np.random.default_rng(7)
vectors = (
    st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3)
    .filter(lambda v: np.linalg.norm(v) > 1e-12)
    .map(np.array)
)
angles = st.floats(0.0, np.pi, allow_nan=False)


def edge_thetaus() -> list[np.ndarray]:
    """Angles at 0, tiny, at π/2 where the branch changes, and at and just below π."""
    axes = [np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([1.0, -2.0, 0.5]) / np.sqrt(5.25)]
    out = [np.zeros(3)]
    for u in axes:
        for theta in (
            1e-12,
            1e-8,
            1e-5,
            1e-3,
            np.pi / 2 - 1e-9,
            np.pi / 2 + 1e-9,
            np.pi - 1e-6,
            np.pi - 1e-9,
            np.pi,
        ):
            out.append(theta * u)
    return out


@given(vectors, angles)
def test_rotation_matches_scipy(axis, theta):
    """rotation(θu) is SciPy's rotation vector matrix for every axis and angle."""
    tu = theta * axis / np.linalg.norm(axis)
    np.testing.assert_allclose(rotation(tu), Rotation.from_rotvec(tu).as_matrix(), atol=1e-14)


@given(vectors, st.floats(0.0, np.pi - 1e-6, allow_nan=False))
def test_thetau_inverts_rotation(axis, theta):
    """thetau(rotation(θu)) == θu below π (at π the sign of the axis is free)."""
    tu = theta * axis / np.linalg.norm(axis)
    np.testing.assert_allclose(thetau(rotation(tu)), tu, atol=1e-12)


@pytest.mark.parametrize("tu", edge_thetaus(), ids=lambda t: f"{np.linalg.norm(t):.3g}")
def test_thetau_exact_at_edges(tu):
    """Near 0 and near π the round trip keeps its digits; at π either axis sign is right."""
    got = thetau(rotation(tu))
    if np.linalg.norm(tu) > np.pi - 1e-8:
        assert np.linalg.norm(got - tu) < 1e-7 or np.linalg.norm(got + tu) < 1e-7
    else:
        np.testing.assert_allclose(got, tu, atol=1e-12, rtol=1e-9)
    np.testing.assert_allclose(rotation(got), rotation(tu), atol=1e-12)


@pytest.mark.parametrize("tu", edge_thetaus(), ids=lambda t: f"{np.linalg.norm(t):.3g}")
def test_agrees_with_pinocchio_exp3_log3(tu):
    """Pinocchio's exp3 gives the same matrix and its log3 the same vector (up to the sign at π)."""
    np.testing.assert_allclose(rotation(tu), pin.exp3(tu), atol=1e-14)
    R = pin.exp3(tu)
    got, ref = thetau(R), pin.log3(R)
    assert min(np.linalg.norm(got - ref), np.linalg.norm(got + ref)) < 1e-7


def test_thetau_matches_scipy_on_random_rotations():
    """On a thousand random rotations θu equals SciPy's rotation vector."""
    for R in Rotation.random(1000, random_state=3):
        np.testing.assert_allclose(thetau(R.as_matrix()), R.as_rotvec(), atol=1e-12)


def test_homogeneous_inverse_and_compose():
    """inverse(a_M_b) @ a_M_b is I; from_pose and to_pose invert each other; compose chains."""
    for _ in range(100):
        t, tu = rng.normal(size=3), Rotation.random(random_state=rng.integers(1 << 30)).as_rotvec()
        a_M_b = from_pose(t, tu)
        np.testing.assert_allclose(inverse(a_M_b) @ a_M_b, np.eye(4), atol=1e-13)
        np.testing.assert_allclose(inverse(a_M_b), np.linalg.inv(a_M_b), atol=1e-12)
        t2, tu2 = to_pose(a_M_b)
        np.testing.assert_allclose(t2, t, atol=1e-15)
        np.testing.assert_allclose(tu2, tu, atol=1e-12)
        b_M_c = from_pose(rng.normal(size=3), rng.normal(size=3))
        np.testing.assert_allclose(compose(a_M_b, b_M_c, inverse(b_M_c)), a_M_b, atol=1e-12)


def test_skew_is_cross_product():
    """[v]× w == v × w."""
    v, w = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(skew(v) @ w, np.cross(v, w), atol=1e-15)


@pytest.mark.parametrize("theta", [0.0, 1e-9, 1e-5, 1e-4, 0.3, 1.5, 3.0])
def test_L_omega_fixed_point(theta):
    """L_ω θu = θu (the property eq. (4) relies on)."""
    tu = theta * np.array([0.48, -0.6, 0.64])
    np.testing.assert_allclose(L_omega(tu) @ tu, tu, atol=1e-15)


@pytest.mark.parametrize("theta", [1e-6, 0.4, 2.0, 3.0])
def test_L_omega_is_the_derivative_of_thetau(theta):
    """d(θu)/dt of R(t) = exp([ω]× t) R0 equals L_ω ω (central differences), and matches Pinocchio's Jlog3
    for the body-frame velocity R0ᵀω."""
    R0 = rotation(theta * np.array([0.0, 0.6, 0.8]))
    w = np.array([0.3, -0.2, 0.5])
    h = 1e-6
    d = (thetau(rotation(h * w) @ R0) - thetau(rotation(-h * w) @ R0)) / (2 * h)
    np.testing.assert_allclose(d, L_omega(thetau(R0)) @ w, atol=1e-7)
    np.testing.assert_allclose(L_omega(thetau(R0)) @ w, pin.Jlog3(R0) @ (R0.T @ w), atol=1e-9)
