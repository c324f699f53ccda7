"""The rig's calibration (section 2.1): pt_M_m and e_M_o from poses of the target at known joint
values, A_i = X B_i Y solved by OpenCV's robot-world/hand-eye method and refined over every pose,
with its covariance and a bootstrap."""

import contextlib
from dataclasses import dataclass

import numpy as np

from vservo_cli.core.errors import VservoError
from vservo_cli.core.geometry import from_pose, inverse, thetau, to_pose
from vservo_cli.robot.model import fk


@dataclass
class RigCalibration:
    """pt_M_m and e_M_o solving pt_M_c_i · c_M_o_i = pt_M_m · m_M_e_i · e_M_o, and each pose's residual."""

    pt_M_m: np.ndarray
    e_M_o: np.ndarray
    residual_mm: np.ndarray
    residual_deg: np.ndarray
    covariance: np.ndarray | None = None  # 12×12 of the errors Δ of pt_M_m and e_M_o (RIG_PARAMETERS)


# The rig's uncertainty is written as that of right-composed errors, believed = true · Δ, Δ = (t, θu),
# as a scenario's errors.rig are: its σ are directly tolerances.rig.
RIG_PARAMETERS = tuple(f"{x}.{k}.{i}" for x in ("pt_M_m", "e_M_o") for k in ("t", "thetau") for i in range(3))


def _rotation_axis_spread(B: list[np.ndarray]) -> tuple[float, float]:
    """The largest rotation (rad) of the B_i relative to the first, and the largest angle between
    the axes of those relative rotations that turn by more than 5° (rad, folded to [0, π/2]):
    linear in the poses, then one vectorised product of the axes (was every pair of pairs)."""
    tus = np.array([thetau(B[0][:3, :3].T @ b[:3, :3]) for b in B[1:]]).reshape(-1, 3)
    angles = np.linalg.norm(tus, axis=1)
    axes = tus[angles > np.radians(5)] / angles[angles > np.radians(5), None]
    spread = float(np.arccos(np.clip(np.abs(axes @ axes.T), 0.0, 1.0)).max()) if len(axes) > 1 else 0.0
    return float(angles.max(initial=0.0)), spread


def rig_pairs(poses, joints: dict, head: dict | None, robot, pantilt, head_file=None):
    """The calibration run's pairs (pt_M_c · c_M_o, m_M_e(q)) of section 2.1's loop: every frame that
    has a pose and known joint values; returns them and their frames. ``head`` maps a frame to its
    (pan, tilt) (None: the head at (0, 0)); a frame missing from it is an error naming ``head_file``."""
    A, B, frames = [], [], []
    for p in poses:
        q = joints.get(p.frame)
        if p.c_M_o is None or q is None or not np.all(np.isfinite(q)):
            continue
        if head is not None and p.frame not in head:
            raise VservoError(f"{head_file}: no head angles for frame {p.frame}")
        pan, tilt = (0.0, 0.0) if head is None else head[p.frame]
        A.append(pantilt.pt_M_c(pan, tilt) @ p.c_M_o)
        B.append(fk(robot, q))
        frames.append(p.frame)
    return A, B, frames


def calibrate_rig(A: list[np.ndarray], B: list[np.ndarray]) -> RigCalibration:
    """Solve A_i = X B_i Y for X = pt_M_m and Y = e_M_o, with A_i = pt_M_c_i · c_M_o_i (head odometry
    and measured pose) and B_i = m_M_e_i (forward kinematics of the known joints).

    OpenCV's robot-world/hand-eye solver (Shah's method) gives the start, written as
    A_i⁻¹ X = Y⁻¹ B_i⁻¹; a least-squares refinement over all the poses' full residuals follows.
    Fewer than 3 poses, or poses that do not turn about two different axes, are refused.
    """
    import cv2
    from scipy.optimize import least_squares


    if len(A) < 3:
        raise VservoError(f"{len(A)} poses: the rig needs at least 3 (better 10 or more)")
    for what, poses in (("the arm's poses", B), ("the target's measured poses", A)):
        largest, spread = _rotation_axis_spread(poses)
        if largest < np.radians(10) or spread < np.radians(10):
            raise VservoError(
                f"{what} are too similar (largest relative turn {np.degrees(largest):.1f}°, axes at most "
                f"{np.degrees(spread):.1f}° apart): turn the end effector about two different axes by 10° or more"
                + (", and check that the poses are of the same frames as the joints" if poses is A else "")
            )
    Ai = [inverse(a) for a in A]  # "world to camera" in OpenCV's words: here pt → o
    Bi = [inverse(b) for b in B]  # "base to gripper": here m → e
    try:
        R_b2w, t_b2w, R_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(
            [a[:3, :3].copy() for a in Ai],
            [a[:3, 3].reshape(3, 1).copy() for a in Ai],
            [b[:3, :3].copy() for b in Bi],
            [b[:3, 3].reshape(3, 1).copy() for b in Bi],
        )
    except cv2.error as e:  # the poses and the joints tell no rig that fits both
        reason = str(e).strip().splitlines()[-1].split(") ", 1)[-1]
        raise VservoError(f"{len(A)} poses: no rig fits the poses and the joints together (OpenCV: {reason})") from None
    X0 = np.eye(4)
    X0[:3, :3], X0[:3, 3] = R_b2w, t_b2w.ravel()
    Y0_inv = np.eye(4)
    Y0_inv[:3, :3], Y0_inv[:3, 3] = R_g2c, t_g2c.ravel()

    scale = max(np.median([np.linalg.norm(a[:3, 3]) for a in A]), 1e-3)  # metres per radian in the cost

    def unpack(p):
        return from_pose(p[:3], p[3:6]), from_pose(p[6:9], p[9:12])

    def residuals(p):
        X, Y = unpack(p)
        out = []
        for a, b in zip(A, B, strict=True):
            E = inverse(X @ b @ Y) @ a
            out.append(np.concatenate([E[:3, 3], scale * thetau(E[:3, :3])]))
        return np.concatenate(out)

    p0 = np.concatenate([*to_pose(X0), *to_pose(inverse(Y0_inv))])
    fit = least_squares(residuals, p0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    X, Y = unpack(fit.x)
    res = fit.fun.reshape(-1, 6)
    return RigCalibration(
        X,
        Y,
        1e3 * np.linalg.norm(res[:, :3], axis=1),
        np.degrees(np.linalg.norm(res[:, 3:], axis=1) / scale),
        _rig_covariance(fit, unpack),
    )


def _rig_covariance(fit, unpack) -> np.ndarray | None:
    """Covariance of the rig's right-composed errors from the refinement, robust to what the
    residuals are: the sandwich (JᵀJ)⁻¹ S (JᵀJ)⁻¹ with S built from each pose's score g_i = J_iᵀ r_i,
    so that a pose's six residuals may have any covariance of their own (a pose is far less certain
    along the line of sight than across it) and consecutive frames may be correlated (Newey-West
    weights over ``_hac_lags`` neighbours); then carried from the parameters (t, θu) of pt_M_m and
    e_M_o to Δ = true⁻¹ · believed. (One noise variance per residual kind, the usual σ²(JᵀJ)⁻¹,
    gave σ between 0.4 and 1.7 times the scatter of repeated calibrations on rendered runs.)"""
    n, p = fit.fun.size // 6, fit.x.size
    if 6 * n <= p or n < 3:
        return None
    J = fit.jac.reshape(n, 6, p)
    g = np.einsum("nkp,nk->np", J, fit.fun.reshape(n, 6))
    S = g.T @ g
    lags = _hac_lags(n)
    for lag in range(1, lags + 1):
        G = g[lag:].T @ g[:-lag]
        S += (1 - lag / (lags + 1)) * (G + G.T)
    try:
        H_inv = np.linalg.inv(fit.jac.T @ fit.jac)
    except np.linalg.LinAlgError:
        return None
    m = 6 * n  # the small-sample factor of a covariance clustered by pose
    cov_p = n / (n - 1) * (m - 1) / (m - p) * H_inv @ S @ H_inv
    X, Y = unpack(fit.x)
    T, h = np.zeros((12, 12)), 1e-7
    for i in range(12):
        dX, dY = unpack(fit.x + h * np.eye(12)[i])
        T[:, i] = np.concatenate([*to_pose(inverse(X) @ dX), *to_pose(inverse(Y) @ dY)]) / h
    return T @ cov_p @ T.T


def _hac_lags(n: int) -> int:
    """How many neighbouring frames the covariance lets correlate: Newey and West's rule of thumb."""
    return int(4 * (n / 100) ** (2 / 9))


def rig_std(covariance: np.ndarray) -> dict[str, float]:
    """σ of each rig error (RIG_PARAMETERS: m and rad) from its covariance."""
    return dict(zip(RIG_PARAMETERS, np.sqrt(np.diag(covariance)).tolist(), strict=True))


def bootstrap_rig(
    A: list[np.ndarray], B: list[np.ndarray], fit: RigCalibration, n: int, seed: int = 0
) -> np.ndarray:
    """σ of the rig errors (RIG_PARAMETERS) over ``n`` refits on the frames drawn with replacement:
    an estimate that assumes nothing of the residuals' distribution, to check the covariance by."""
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n):
        pick = rng.integers(len(A), size=len(A))
        with contextlib.suppress(VservoError):  # a draw of too similar poses is skipped
            c = calibrate_rig([A[i] for i in pick], [B[i] for i in pick])
            draws.append(
                np.concatenate(
                    [*to_pose(inverse(fit.pt_M_m) @ c.pt_M_m), *to_pose(inverse(fit.e_M_o) @ c.e_M_o)]
                )
            )
    return np.std(draws, axis=0, ddof=1) if len(draws) > 1 else np.full(12, np.nan)
