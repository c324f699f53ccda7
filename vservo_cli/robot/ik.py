"""The inverse geometric model q = f⁻¹(m_M_e), eq. (30): closed-form for the built-in arms, numeric
(damped least squares on SE(3)) for any other URDF, the branch nearest a reference."""

import math
from dataclasses import dataclass, field

import numpy as np

from vservo_cli import kernels
from vservo_cli.core.geometry import damped_least_squares
from vservo_cli.core.names import NOT_CONVERGED, OK, SINGULAR, UNREACHABLE
from vservo_cli.robot.model import Robot, jacobian


@dataclass(frozen=True)
class IKSolution:
    """Every solution within the joint limits, nearest first, with the number of its branch in the
    closed form (the same number means the same shoulder, elbow and wrist configuration), or why
    there is none."""

    solutions: list[np.ndarray]
    status: str  # ok, unreachable, singular, not-converged
    branches: list[int] = field(default_factory=list)


WELL_CONDITIONED = 1e-4  # σ_min / σ_max above which a solution is not called singular
CROWDED = 1e-2  # σ_min / σ_max below which the numeric model looks for nearer solutions
AROUND, SPREAD = 8, 0.2  # how many more starts, and how far from the reference (rad or m)
TWIN, TWIN_MIN = 0.05, 1e-6  # a second solution this near (L2) makes the choice uncertain: singular

# The built-in arms whose inverse model has a closed form (every branch), by (robot, frame): the
# kernels' ik_gantry6 and ik_rov_arm6.
CLOSED_FORMS = {("gantry6", "flange"): "ik_gantry6", ("rov-arm6", "flange"): "ik_rov_arm6"}


def ik(robot: Robot, m_M_e: np.ndarray, q_near: np.ndarray | None = None, tol: float = 1e-10) -> IKSolution:
    """q = f⁻¹(m_M_e), eq. (30): all solutions within the joint limits, nearest ``q_near`` first."""
    closed_form = CLOSED_FORMS.get((robot.name, robot.frame_name)) if robot.closed_form else None
    ref = robot.middle if q_near is None else q_near
    if closed_form is None:
        return ik_numeric(robot, m_M_e, ref)
    branches = getattr(kernels, closed_form)(m_M_e, q_near)
    Q, keep = kernels.ik_select(branches.Q, robot.lower, robot.upper, robot.turn, np.ascontiguousarray(ref, float))
    if not keep:
        return IKSolution([], UNREACHABLE)
    return IKSolution([Q[i] for i in keep], SINGULAR if branches.singular else OK, keep)  # rows: no fancy-index copy


def ik_numeric(
    robot: Robot,
    m_M_e: np.ndarray,
    q0: np.ndarray,
    tol: float = 1e-10,
    max_iterations: int = 100,
    restarts: int = 8,
    seed: int = 0,
) -> IKSolution:
    """Damped least squares on SE(3) with Pinocchio's log6 error, from ``q0`` then from random starts.

    A run that stalls with the error still large means the pose is out of reach from there; when
    every start stalls the answer is ``unreachable``; when the iteration limit stops a run that was
    still progressing, ``not-converged``. Each start runs in the kernels (`kernels.dls_chain`) on the
    robot's serial chain, or through Pinocchio where the chain holds a joint they do not model. Near
    a singularity the solution kept is the nearest of several descents (`_nearest`).
    """
    rng = None  # made on the first restart: most solves need none, and making one costs 20 µs
    stalled = True
    lower, upper = robot.search_limits
    ref = np.asarray(q0, dtype=float)
    start = np.minimum(np.maximum(ref, lower), upper)
    target = np.ascontiguousarray(m_M_e, dtype=float)
    for attempt in range(restarts + 1):
        if attempt:
            rng = rng or np.random.default_rng(seed)
            start = rng.uniform(robot.lower, robot.upper)  # a continuous joint's over one turn
        q, code, ratio = _solve(robot, target, start, tol, max_iterations)
        if code == kernels.CONVERGED:
            q = _near(robot, q, ref)
            if ratio < CROWDED:  # other solutions may lie nearer the reference than this one
                return _nearest(robot, target, ref, q, ratio, tol, max_iterations, seed)
            return IKSolution([q], OK if ratio > WELL_CONDITIONED else SINGULAR, [0])
        stalled &= code == kernels.STALLED
    return IKSolution([], UNREACHABLE if stalled else NOT_CONVERGED)


def _near(robot: Robot, q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """q with each continuous joint on the turn nearest the reference."""
    if not robot.continuous.any():
        return q
    return np.where(robot.continuous, ref + np.remainder(q - ref + math.pi, 2 * math.pi) - math.pi, q)


def _solve(robot: Robot, target: np.ndarray, start: np.ndarray, tol: float, max_iterations: int):
    """One damped-least-squares descent from ``start``: (q, code, σ_min/σ_max at q)."""
    lower, upper = robot.search_limits
    if robot.chain is not None:
        return kernels.dls_chain(robot.chain, target, start, lower, upper, tol, max_iterations)
    q, code = _dls_pinocchio(robot, target, start, lower, upper, tol, max_iterations)
    return q, code, _conditioning(robot, q) if code == kernels.CONVERGED else math.nan


def _nearest(robot: Robot, target, ref, q, ratio: float, tol: float, max_iterations: int, seed: int) -> IKSolution:
    """Near a singularity the descent from the reference may end on a solution other than the one
    nearest it: descents from `AROUND` more starts about the reference, each `SPREAD` rad away in
    its own direction, and the converged solution nearest the reference is kept (``singular``
    where another lies within `TWIN` of it, or the Jacobian is as ill-conditioned as
    WELL_CONDITIONED)."""
    rng = np.random.default_rng(seed)
    directions = rng.standard_normal((AROUND, len(ref)))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    lower, upper = robot.search_limits
    found = [(q, ratio)]
    for d in directions:
        start = np.minimum(np.maximum(ref + SPREAD * d, lower), upper)
        p, code, r = _solve(robot, target, start, tol, max_iterations)
        if code == kernels.CONVERGED:
            found.append((_near(robot, p, ref), r))
    found.sort(key=lambda f: float(np.linalg.norm(f[0] - ref)))
    best, best_ratio = found[0]
    twin = any(TWIN_MIN < np.linalg.norm(p - best) < TWIN for p, _ in found[1:])
    return IKSolution([best], SINGULAR if twin or best_ratio <= WELL_CONDITIONED else OK, [0])


def _dls_pinocchio(robot: Robot, m_M_e, q, lower, upper, tol: float, max_iterations: int) -> tuple[np.ndarray, int]:
    """`kernels.dls_chain` through Pinocchio's kinematics, for a chain the kernels do not model."""
    import pinocchio as pin

    target = pin.SE3(m_M_e)
    q, lam, err = q.copy(), 1e-6, None
    for _ in range(max_iterations):
        pin.framesForwardKinematics(robot.model, robot.data, q)
        e = pin.log6(robot.data.oMf[robot.frame_id].actInv(target)).vector
        en = float(e @ e)
        if en < tol * tol:
            return q, kernels.CONVERGED
        J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.frame_id, pin.LOCAL).reshape(6, -1)
        lam = lam * 10 if err is not None and en > err else max(lam / 10, 1e-9)
        err = en
        q_new = np.minimum(np.maximum(q + damped_least_squares(J, e, lam), lower), upper)
        step = q_new - q
        if math.sqrt(step @ step) < 1e-12:
            return q, kernels.STALLED  # at a limit or a local minimum with the error still there
        q = q_new
    return q, kernels.EXHAUSTED


def _conditioning(robot: Robot, q: np.ndarray) -> float:
    """σ_min / σ_max of the Jacobian at q."""
    s = np.linalg.svd(jacobian(robot, q), compute_uv=False)
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0
