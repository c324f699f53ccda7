"""Homogeneous matrices, θu rotations, skew matrices and twist transforms (SI units, radians).

Notation as in the paper: ``a_M_b`` maps coordinates in frame b to frame a, so
``a_M_b @ b_M_c`` is ``a_M_c``. Twists are (v, ω), translation first.
"""


import numpy as np

from vservo_cli import kernels
from vservo_cli.kernels import L_omega, cross, homogeneous, skew

# The SE(3) algebra the compiled kernels share with their NumPy references is defined once, there.
__all__ = [
    "L_omega", "compose", "cross", "damped_least_squares", "from_pose", "homogeneous", "inverse", "rotation",
    "skew", "thetau", "to_pose",
]  # fmt: skip


def rotation(thetau: np.ndarray) -> np.ndarray:
    """Rotation matrix of the vector θu (Rodrigues), exact for every angle including 0."""
    return kernels.rotation(thetau)


def thetau(R: np.ndarray) -> np.ndarray:
    """The θu vector of a rotation matrix, θ in [0, π], exact near 0 and near π (of each of a stack
    (k,3,3): (k,3))."""
    return kernels.thetau(R)


def from_pose(t: np.ndarray, thetau_: np.ndarray) -> np.ndarray:
    """a_M_b from the translation a_T_b and the θu vector of a_R_b."""
    return homogeneous(kernels.rotation(thetau_), t)


def to_pose(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, θu) of a homogeneous matrix, or of each of a stack (k,4,4): the inverse of `from_pose`."""
    return M[..., :3, 3].copy(), kernels.thetau(M[..., :3, :3])


def inverse(a_M_b: np.ndarray) -> np.ndarray:
    """b_M_a, using Rᵀ rather than a general inverse."""
    return kernels.inverse(a_M_b)


def damped_least_squares(J: np.ndarray, v: np.ndarray, damping: float, relative: bool = False) -> np.ndarray:
    """Jᵀ (J Jᵀ + λ I)⁻¹ v with λ = ``damping``, or damping · tr(J Jᵀ)/rows when ``relative``: a
    solve that stays finite near a singularity (LinAlgError when J Jᵀ + λ I is singular all the
    same, as NumPy says)."""
    return kernels.damped_least_squares(J, v, damping, relative)


def compose(*Ms: np.ndarray) -> np.ndarray:
    """The product a_M_b @ b_M_c @ … of a chain of homogeneous matrices."""
    out = np.eye(4)
    for M in Ms:
        out = out @ M
    return out
