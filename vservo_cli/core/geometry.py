"""Homogeneous matrices, θu rotations, skew matrices and twist transforms (SI units, radians).

Notation as in the paper: ``a_M_b`` maps coordinates in frame b to frame a, so
``a_M_b @ b_M_c`` is ``a_M_c``. Twists are (v, ω), translation first.
"""

import math

import numpy as np

from vservo_cli.kernels import native

# Below this angle the closed forms lose digits and their Taylor series take over.
_SMALL = 1e-4


def skew(v: np.ndarray) -> np.ndarray:
    """The matrix [v]× with [v]× w = v × w."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors (np.cross costs ten times more on vectors this small)."""
    (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _sinc(x: float) -> float:
    """sin(x) / x, exact at 0 (NumPy's sinc is sin(πx) / (πx))."""
    return math.sin(x) / x if abs(x) > 1e-8 else 1.0 - x * x / 6.0


def rotation(thetau: np.ndarray) -> np.ndarray:
    """Rotation matrix of the vector θu (Rodrigues), exact for every angle including 0; the compiled
    kernel computes the same lines (a loop asks several times an iteration)."""
    x, y, z = thetau
    if native is not None:
        R = np.empty((3, 3))
        native.rotation(x, y, z, R)
        return R
    return _rotation_python(float(x), float(y), float(z))


def _rotation_python(x: float, y: float, z: float) -> np.ndarray:
    theta = math.sqrt(x * x + y * y + z * z)
    a = _sinc(theta)
    h = _sinc(theta / 2)
    b = 0.5 * (h * h)  # (1 − cos θ) / θ², keeping its digits as θ → 0 (h * h: rounded once, as in C)
    return np.array(
        [
            [1 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
            [b * x * y + a * z, 1 - b * (x * x + z * z), b * y * z - a * x],
            [b * x * z - a * y, b * y * z + a * x, 1 - b * (x * x + y * y)],
        ]
    )


def thetau(R: np.ndarray) -> np.ndarray:
    """The θu vector of a rotation matrix, θ in [0, π], exact near 0 and near π.

    sin θ·u comes from the skew part of R and cos θ from its trace; near π, where sin θ vanishes,
    the axis comes from the symmetric part (1 − cos θ) u uᵀ instead. (Compiled when it can be.)
    """
    if native is not None:
        out = np.empty(3)
        native.thetau(np.ascontiguousarray(R, dtype=float), out)
        return out
    s = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    sin_theta = math.sqrt(s @ s)
    theta = math.atan2(sin_theta, c)
    if c > 0.0:  # θ < π/2: the skew part is well conditioned
        return s / _sinc(theta)
    B = 0.5 * (R + R.T) - c * np.eye(3)  # (1 − cos θ) u uᵀ
    j = int(np.argmax(np.diag(B)))
    u = B[:, j] / np.sqrt(B[j, j] * (1.0 - c))
    if u @ s < 0.0:
        u = -u
    return theta * u


_IDENTITY4 = np.eye(4)


def homogeneous(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The 4x4 matrix [[R, t], [0, 1]]."""
    M = _IDENTITY4.copy()  # half the cost of np.eye(4), called several times an iteration
    M[:3, :3] = R
    M[:3, 3] = t
    return M


def from_pose(t: np.ndarray, thetau_: np.ndarray) -> np.ndarray:
    """a_M_b from the translation a_T_b and the θu vector of a_R_b."""
    return homogeneous(rotation(thetau_), t)


def to_pose(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, θu) of a homogeneous matrix: the inverse of `from_pose`."""
    return M[:3, 3].copy(), thetau(M[:3, :3])


def inverse(a_M_b: np.ndarray) -> np.ndarray:
    """b_M_a, using Rᵀ rather than a general inverse."""
    if native is not None:
        out = np.empty((4, 4))
        native.inverse(np.ascontiguousarray(a_M_b, dtype=float), out)
        return out
    R, t = a_M_b[:3, :3], a_M_b[:3, 3]
    return homogeneous(R.T, -R.T @ t)


def damped_least_squares(J: np.ndarray, v: np.ndarray, damping: float, relative: bool = False) -> np.ndarray:
    """Jᵀ (J Jᵀ + λ I)⁻¹ v with λ = ``damping``, or damping · tr(J Jᵀ)/rows when ``relative``: a
    solve that stays finite near a singularity (compiled for six rows; LinAlgError when J Jᵀ + λ I
    is singular all the same, as NumPy says)."""
    if native is not None and len(J) == 6:
        x = np.empty(J.shape[1])
        J, v = np.ascontiguousarray(J, dtype=float), np.ascontiguousarray(v, dtype=float)
        if native.damped_least_squares(J, v, damping, relative, x):
            return x
    JJt = J @ J.T
    lam = damping * np.trace(JJt) / len(JJt) if relative else damping
    return J.T @ np.linalg.solve(JJt + lam * np.eye(len(JJt)), v)


def compose(*Ms: np.ndarray) -> np.ndarray:
    """The product a_M_b @ b_M_c @ … of a chain of homogeneous matrices."""
    out = np.eye(4)
    for M in Ms:
        out = out @ M
    return out


def twist_transform(a_M_b: np.ndarray) -> np.ndarray:
    """The 6x6 matrix that maps a twist (v, ω) expressed in b at b's origin to one in a at a's origin.

    ``a_V_b = [[a_R_b, [a_T_b]× a_R_b], [0, a_R_b]]``.
    """
    R, t = a_M_b[:3, :3], a_M_b[:3, 3]
    V = np.zeros((6, 6))
    V[:3, :3] = R
    V[:3, 3:] = skew(t) @ R
    V[3:, 3:] = R
    return V


def L_omega(thetau_: np.ndarray) -> np.ndarray:
    """The L_ω of eq. (4) (Malis 99): d(θu)/dt = L_ω ω, with L_ω θu = θu.

    L_ω = I − θ/2 [u]× + (1 − sinc θ / sinc²(θ/2)) [u]×², for R(t) moving as dR/dt = [ω]× R.
    """
    w = np.asarray(thetau_, dtype=float)
    theta = float(np.linalg.norm(w))
    W = skew(w)
    if theta < _SMALL:
        k = 1.0 / 12.0 + theta**2 / 720.0  # series of (1 − sinc θ / sinc²(θ/2)) / θ²
    else:
        k = (1.0 - _sinc(theta) / _sinc(theta / 2) ** 2) / theta**2
    return np.eye(3) - 0.5 * W + k * (W @ W)


def L_omega_inv(thetau_: np.ndarray) -> np.ndarray:
    """The inverse of eq. (4)'s L_ω in closed form: I + θ/2 sinc²(θ/2) [u]× + (1 − sinc θ) [u]×²."""
    w = np.asarray(thetau_, dtype=float)
    theta = float(np.linalg.norm(w))
    W = skew(w)
    if theta < _SMALL:
        k = 1.0 / 6.0 - theta**2 / 120.0  # series of (1 − sinc θ) / θ²
    else:
        k = (1.0 - _sinc(theta)) / theta**2
    return np.eye(3) + 0.5 * _sinc(theta / 2) ** 2 * W + k * (W @ W)
