"""The interaction matrices of IBVS and 2½-D against finite differences of the projection, computed
here from scratch: the target moved by a small twist, its dots projected by X/Z."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vservo_cli.control import hybrid, ibvs

H = 1e-7  # the step of the central differences


def moved(c_M_o: np.ndarray, twist: np.ndarray, h: float) -> np.ndarray:
    """The target after moving for h with the twist (v, ω), in the camera frame about its origin."""
    step = np.eye(4)
    step[:3, :3] = Rotation.from_rotvec(twist[3:] * h).as_matrix()
    step[:3, 3] = twist[:3] * h
    return step @ c_M_o


def scene(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    c_M_o = np.eye(4)
    c_M_o[:3, :3] = Rotation.from_rotvec(rng.uniform(-0.6, 0.6, 3)).as_matrix()
    c_M_o[:3, 3] = [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(0.6, 1.5)]
    return c_M_o, rng.uniform(-0.08, 0.08, (6, 3)), rng.normal(size=6)


def xy(c_M_o: np.ndarray, o_P: np.ndarray) -> np.ndarray:
    c_P = o_P @ c_M_o[:3, :3].T + c_M_o[:3, 3]
    return c_P[:, :2] / c_P[:, 2:]


@pytest.mark.parametrize("seed", range(5))
def test_the_point_interaction_matrix_is_the_projections_derivative(seed):
    """ṡ = −L (v, ω) for the target's twist (the camera's own motion reversed), to 1e-6."""
    c_M_o, o_P, twist = scene(seed)
    Z = (o_P @ c_M_o[:3, :3].T + c_M_o[:3, 3])[:, 2]
    numeric = (xy(moved(c_M_o, twist, H), o_P) - xy(moved(c_M_o, twist, -H), o_P)).ravel() / (2 * H)
    L = ibvs.point_interaction(xy(c_M_o, o_P), Z)
    np.testing.assert_allclose(-L @ twist, numeric, atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_the_2_5d_interaction_matrix_is_the_features_derivative(seed):
    """ė = L (v, ω) for (x, y, log Z/Z*, θu(c_R_o c_R_o*ᵀ)), the rotation error up to 1 rad, to 1e-6."""
    c_M_o, o_P, twist = scene(seed)
    c_M_od, _, _ = scene(seed + 100)
    o_P_r = o_P.mean(axis=0)
    e, c_P_r = hybrid.features(c_M_o, c_M_od, o_P_r)
    plus, _ = hybrid.features(moved(c_M_o, twist, H), c_M_od, o_P_r)
    minus, _ = hybrid.features(moved(c_M_o, twist, -H), c_M_od, o_P_r)
    np.testing.assert_allclose(hybrid.interaction(c_P_r, e[3:]) @ twist, (plus - minus) / (2 * H), atol=1e-6)


def test_the_2_5d_law_moves_the_reference_point_straight_and_turns_about_θu():
    """With its own twist the reference point's image error shrinks along itself (ė_t = −λ e_t) and
    the rotation error keeps its axis: the decoupling of Malis et al., checked by differences."""
    c_M_o, o_P, _ = scene(7)
    c_M_od, _, _ = scene(8)
    o_P_r = o_P.mean(axis=0)
    e, c_P_r = hybrid.features(c_M_o, c_M_od, o_P_r)
    twist = hybrid.hybrid_law(e, c_P_r, c_M_o[:3, 3], 0.5)
    about_camera = np.concatenate([twist[:3] - np.cross(twist[3:], c_M_o[:3, 3]), twist[3:]])
    plus, _ = hybrid.features(moved(c_M_o, about_camera, H), c_M_od, o_P_r)
    minus, _ = hybrid.features(moved(c_M_o, about_camera, -H), c_M_od, o_P_r)
    np.testing.assert_allclose((plus - minus) / (2 * H), -0.5 * e, atol=1e-6)


def test_the_image_law_reduces_the_feature_error_as_asked():
    """(V, Ω) from `image_law` makes ṡ = −λ (s − s*) in the least-squares sense: with as many
    features as the twist has (three dots), exactly, to 1e-6."""
    c_M_o, o_P, _ = scene(3)
    c_M_od, _, _ = scene(4)
    o_P = o_P[:3]
    s, s_d = xy(c_M_o, o_P), xy(c_M_od, o_P)
    Z = (o_P @ c_M_o[:3, :3].T + c_M_o[:3, 3])[:, 2]
    e = (s - s_d).ravel()
    twist = ibvs.image_law(ibvs.point_interaction(s, Z), e, c_M_o[:3, 3], 0.5)
    about_camera = np.concatenate([twist[:3] - np.cross(twist[3:], c_M_o[:3, 3]), twist[3:]])
    rate = (xy(moved(c_M_o, about_camera, H), o_P) - xy(moved(c_M_o, about_camera, -H), o_P)).ravel() / (
        2 * H
    )
    np.testing.assert_allclose(rate, -0.5 * e, atol=1e-6)
