"""The closed loop: acquire → pose → q by the inverse geometric model → law → command → plant.

One iteration sees the target through the virtual camera (the true intrinsics and rig: projected
dots with pixel noise, or with ``images`` a rendered frame and the real tracker), estimates the pose
with the believed camera, the joints with the believed rig (eq. (31), (30)), applies the position
law (5)(9) or the velocity law (27), and steps the plant; the head centres the target (32)-(34).
The plant's q measures what was achieved, as the instrumented robot of section 3.2 did.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from vservo_cli import control
from vservo_cli.camera import Camera, pixel_to_normalized, project, with_error
from vservo_cli.geometry import from_pose, homogeneous, inverse, rotation, thetau
from vservo_cli.kinematics import PanTilt, Rig, fk, ik, jacobian, load_robot, m_M_ec
from vservo_cli.plant import ActuatorModel, ArmPlant, HeadPlant
from vservo_cli.pose import estimate_pose
from vservo_cli.scenario import PoseModel, Scenario
from vservo_cli.target import load_target, visible


def _pose(p: PoseModel) -> np.ndarray:
    return from_pose(np.array(p.t), np.array(p.thetau))


def rigs(sc: Scenario) -> tuple[Rig, Rig]:
    """The true rig and the one the controller believes (the true one composed with the errors)."""
    head = PanTilt(
        np.array(sc.rig.pantilt.pan_axis, float) / np.linalg.norm(sc.rig.pantilt.pan_axis),
        np.array(sc.rig.pantilt.tilt_axis, float) / np.linalg.norm(sc.rig.pantilt.tilt_axis),
        _pose(sc.rig.pantilt.pan_M_tilt),
        _pose(sc.rig.pantilt.tilt_M_c),
    )
    true = Rig(_pose(sc.rig.pt_M_m), _pose(sc.rig.e_M_o), head)
    believed = Rig(true.pt_M_m @ _pose(sc.rig_error.pt_M_m), true.e_M_o @ _pose(sc.rig_error.e_M_o), head)
    return true, believed


def displacement(frame: str, m_M_a: np.ndarray, m_M_b: np.ndarray, m_M_ci: np.ndarray) -> np.ndarray:
    """(ΔT mm, ΔR as θu deg) taking pose a to pose b, expressed as the task's ``frame`` defines it
    (eqs. (11)-(15)): in the initial object frame, the initial camera frame or the reference frame."""
    if frame == "object":
        a_M_b = inverse(m_M_a) @ m_M_b
        dT, dR = a_M_b[:3, 3], a_M_b[:3, :3]
    else:
        R = m_M_ci[:3, :3].T if frame == "camera" else np.eye(3)
        dT = R @ (m_M_b[:3, 3] - m_M_a[:3, 3])
        dR = R @ m_M_b[:3, :3] @ m_M_a[:3, :3].T @ R.T
    return np.concatenate([1e3 * dT, np.degrees(thetau(dR))])


@dataclass
class LoopResult:
    """The run: one row per iteration, and what was asked and what was achieved."""

    columns: list[str]
    rows: list[list] = field(default_factory=list)
    status: str = "max-iterations"
    converged: bool = False
    iterations: int = 0
    desired: np.ndarray | None = None  # tx_mm … rz_deg in the task's frame, by the robot's odometry
    achieved: np.ndarray | None = None
    trajectory: list[np.ndarray] = field(default_factory=list)  # the true m_M_o over time
    progress: list[np.ndarray] = field(
        default_factory=list
    )  # the displacement achieved so far, as `achieved`
    reference: list[np.ndarray] = field(
        default_factory=list
    )  # the goal (position) or of(t) (velocity), believed


class _World:
    """The virtual camera on the true rig looking at the target on the plant."""

    def __init__(self, sc: Scenario, robot, target, true_rig: Rig, rng):
        self.sc, self.robot, self.target, self.rig, self.rng = sc, robot, target, true_rig, rng
        c = sc.camera
        self.cam = Camera(c.px, c.py, c.u0, c.v0, c.width, c.height)

    def m_M_o(self, q: np.ndarray) -> np.ndarray:
        return fk(self.robot, q) @ self.rig.e_M_o

    def c_M_o(self, q: np.ndarray, pan: float, tilt: float) -> np.ndarray:
        return inverse(self.rig.pantilt.pt_M_c(pan, tilt)) @ self.rig.pt_M_m @ self.m_M_o(q)

    def observe(self, q, pan, tilt, tracker=None, noise=True):
        """Rows of the visible dots and their pixels (noisy), as the tracker would give them."""
        c_M_o = self.c_M_o(q, pan, tilt)
        if tracker is not None:
            return tracker(c_M_o)
        uv = project(self.cam, self.target.xyz @ c_M_o[:3, :3].T + c_M_o[:3, 3])
        margin = 3.0
        seen = visible(self.target, c_M_o, 0.25) & np.all(
            (uv >= margin) & (uv <= [self.cam.width - 1 - margin, self.cam.height - 1 - margin]), axis=1
        )
        rows = np.flatnonzero(seen)
        sigma = self.sc.pixel_noise if noise else 0.0
        return rows, uv[rows] + (self.rng.normal(0.0, sigma, (len(rows), 2)) if sigma else 0.0)


def _head_rates(
    believed: Rig, cam_b: Camera, centring, uv: np.ndarray, pan: float, pt_M_cc: np.ndarray
) -> np.ndarray:
    """Pan and tilt rates from the centring law, eqs. (32)-(34), through the head's model
    (pt_M_cc is the camera at the current angles, pan the current pan)."""
    X, Y = pixel_to_normalized(cam_b, uv.mean(axis=0, keepdims=True))[0]
    omega = centring(X, Y)
    pan_R = homogeneous(rotation(pan * believed.pantilt.pan_axis), np.zeros(3))
    c_R_tilt = (inverse(pt_M_cc) @ pan_R @ believed.pantilt.pan_M_tilt)[:3, :3]
    return control.head_rates(
        omega, pt_M_cc[:3, :3].T, c_R_tilt, believed.pantilt.pan_axis, believed.pantilt.tilt_axis
    )


def centre_head(sc: Scenario, world: "_World", believed: Rig, cam_b: Camera, q, pan: float, tilt: float):
    """The head angles that centre the target with the arm still at q, as the head's own loop finds
    them (the operator learns and starts with the target centred)."""
    head = HeadPlant(pan, tilt)
    centring = control.CentringLaw(sc.gains.pantilt, 0.0)
    for _ in range(300):
        _, uv = world.observe(q, head.pan, head.tilt, noise=False)
        if not len(uv):
            break
        if np.linalg.norm(uv.mean(axis=0) - [cam_b.u0, cam_b.v0]) < 0.2:
            break
        pt_M_c = believed.pantilt.pt_M_c(head.pan, head.tilt)
        head.step(_head_rates(believed, cam_b, centring, uv, head.pan, pt_M_c), sc.dt)
    return head.pan, head.tilt


def image_observer(world: "_World", cam_b: Camera):
    """``--images``: render each frame with the true camera and follow the dots with the real,
    model-based tracker (it believes the controller's camera), started from the first frame's dots."""
    from vservo_cli.render import RenderOptions, render
    from vservo_cli.tracking import MEASURED, DotTracker

    tracker = DotTracker(world.target, cam_b)
    frames = iter(range(1 << 30))
    options = RenderOptions(
        noise=2.0 * world.sc.pixel_noise / 0.3 if world.sc.pixel_noise else 0.0, texture=20.0
    )

    def observe(c_M_o):
        k = next(frames)
        shot = observe.last = render(
            world.target, world.cam, c_M_o, RenderOptions(**{**options.__dict__, "seed": world.sc.seed + k})
        )
        if not tracker.dots:  # the operator's clicks: the dots seen in the first image
            rows = np.flatnonzero(shot.visible & visible(world.target, c_M_o, 0.25))
            tracker.start(shot.image, rows, shot.centroids[rows])
        uv, _, status = tracker.step(shot.image)
        rows = np.array([r for r, st in enumerate(status) if st in MEASURED], dtype=int)
        return rows, uv[rows]

    observe.last = None
    return observe


def _goals(sc: Scenario, world: "_World", q0, pan0, tilt0, ci_M_oi_est, believed: Rig, cam_b: Camera):
    """The successive desired poses m_M_od as the controller believes them (eq. (7)), and the true
    final pose they stand for (to tell the desired displacement by the robot's odometry)."""
    task = sc.task
    if task.kind == "image":  # the learning step, with the head centred on the learnt position
        pan0, tilt0 = centre_head(sc, world, believed, cam_b, np.array(task.learn_q, float), pan0, tilt0)
    pt_M_ci = believed.pantilt.pt_M_c(pan0, tilt0)
    m_M_pt_b = inverse(believed.pt_M_m)
    ci_R_m = (inverse(pt_M_ci) @ believed.pt_M_m)[:3, :3]
    m_M_ci_true = inverse(world.rig.pt_M_m) @ world.rig.pantilt.pt_M_c(pan0, tilt0)
    odometry = _odometry(world, believed)
    goals, truth = [], odometry(q0)
    if task.kind == "image":
        # the learning step: the pose seen, with the believed camera, when the arm was at learn_q
        q_learn = np.array(task.learn_q, dtype=float)
        rows, uv = world.observe(q_learn, pan0, tilt0)
        learnt = estimate_pose(world.target.xyz[rows], uv, cam_b)
        if learnt.status != "ok":
            raise ValueError(f"the image to reach gives no pose ({learnt.status})")
        goals.append(m_M_pt_b @ pt_M_ci @ learnt.c_M_o)
        truth = odometry(q_learn)
        ci_M_prev = learnt.c_M_o
    else:
        ci_M_prev = ci_M_oi_est
    steps = [] if task.kind == "image" else [task]
    steps += list(task.then) if task.kind != "velocity" else []
    for step in steps:
        dT = np.array(step.translation_mm) / 1e3
        dR = rotation(np.radians(step.rotation_deg))
        ci_M_od = control.desired_pose(step.frame, ci_M_prev, ci_R_m, dT, dR)  # (11)-(15)
        goals.append(m_M_pt_b @ pt_M_ci @ ci_M_od)  # eq. (7)
        truth = _true_step(step.frame, truth, m_M_ci_true, dT, dR)
        ci_M_prev = ci_M_od
    return goals, truth, m_M_ci_true, ci_R_m, pt_M_ci


def _odometry(world: "_World", believed: Rig):
    """The target's pose as the robot's odometry gives it: forward kinematics of the plant's q and
    the hand-measured e_M_o, as the paper measured its achieved displacements (section 3.2)."""
    return lambda q: fk(world.robot, q) @ believed.e_M_o


def _true_step(frame, m_M_o, m_M_ci, dT, dR):
    """The same displacement applied to the true pose, as a perfectly calibrated system would."""
    if frame == "object":
        return m_M_o @ homogeneous(dR, dT)
    R = m_M_ci[:3, :3] if frame == "camera" else np.eye(3)
    return homogeneous(R @ dR @ R.T @ m_M_o[:3, :3], m_M_o[:3, 3] + R @ dT)


def run(sc: Scenario, images: bool = False, recorder=None) -> LoopResult:
    """Run a scenario to convergence (or its end, or a failure), returning the time series; with
    ``images`` the camera's frames are rendered and the real tracker finds the dots.

    ``recorder(k, t, image, cc_M_oc, q, pan, tilt)`` is called with each iteration's truth (and its
    rendered image, or None without ``images``), which is what `vservo synth` records.
    """
    robot = load_robot(sc.robot, sc.ee_frame)
    target = load_target(sc.target)
    true_rig, believed = rigs(sc)
    rng = np.random.default_rng(sc.seed)
    world = _World(sc, robot, target, true_rig, rng)
    cam_b = with_error(world.cam, sc.camera_error)
    n = robot.nq
    columns = [
        "k",
        "t",
        *[f"e{i}" for i in range(6)],
        *[f"v{i}" for i in range(6)],
        *[f"qdot{i}" for i in range(n)],
        *[f"q{i}" for i in range(n)],
        "pan",
        "tilt",
        "status",
    ]
    result = LoopResult(columns)
    q0 = np.array(sc.q0, dtype=float)
    if len(q0) != n:
        raise ValueError(f"q0 has {len(q0)} values; {sc.robot} has {n} joints")
    plant = ArmPlant(q0, robot.lower, robot.upper, ActuatorModel(**sc.plant.model_dump()), sc.seed)
    head = HeadPlant(*sc.pantilt0)
    if sc.pantilt_control:  # the run starts with the target centred
        head.pan, head.tilt = centre_head(sc, world, believed, cam_b, q0, head.pan, head.tilt)

    track = image_observer(world, cam_b) if images else None
    rows, uv = world.observe(plant.q, head.pan, head.tilt, track)
    first = estimate_pose(target.xyz[rows], uv, cam_b)
    if first.status != "ok":
        result.status = "target-lost"
        return result
    goals, truth, m_M_ci_true, ci_R_m, pt_M_ci = _goals(
        sc, world, q0, head.pan, head.tilt, first.c_M_o, believed, cam_b
    )
    odometry = _odometry(world, believed)
    m_M_oi_measured = odometry(q0)
    frame = sc.task.frame
    gain = control.AdaptiveGain(sc.gains.at_zero, sc.gains.at_infinity, sc.gains.slope_at_zero)
    centring = control.CentringLaw(sc.gains.pantilt, sc.gains.pantilt_mu)
    m_M_pt_b = inverse(believed.pt_M_m)
    e_T_o = believed.e_M_o[:3, 3]

    # velocity control: the trajectory of(t), from ci_M_of(0) = ci_M_oi (20)
    segments = (
        [s for _ in range(sc.task.repeat) for s in sc.task.segments] if sc.task.kind == "velocity" else []
    )
    ci_M_of = first.c_M_o
    seg_index, seg_time = 0, 0.0
    goal_index, recent = 0, []
    c_M_o_est, q_hat = first.c_M_o, None
    status = "max-iterations"
    for k in range(sc.max_iterations):
        if k:
            rows, uv = world.observe(plant.q, head.pan, head.tilt, track)
            r = estimate_pose(target.xyz[rows], uv, cam_b, previous=c_M_o_est, covariance=False)
            if r.status != "ok":
                status = "target-lost"
                break
            c_M_o_est = r.c_M_o
        if recorder is not None:
            recorder(
                k,
                k * sc.dt,
                track.last.image if track else None,
                world.c_M_o(plant.q, head.pan, head.tilt),
                plant.q.copy(),
                head.pan,
                head.tilt,
            )
        pt_M_cc = believed.pantilt.pt_M_c(head.pan, head.tilt)
        row_status = "ok"
        if sc.measured_q:
            q_hat = plant.q.copy()
        else:
            sol = ik(
                robot, m_M_ec(believed, head.pan, head.tilt, c_M_o_est), q_hat if q_hat is not None else q0
            )
            if sol.solutions:
                q_hat, row_status = sol.solutions[0], "ok"
            elif q_hat is None:
                status = "unreachable"
                break
            else:  # the estimate is out of the joint ranges: the Jacobian of the last one still steers
                row_status = "unreachable"
        m_M_oc = m_M_pt_b @ pt_M_cc @ c_M_o_est  # eq. (6) inverted
        if segments:
            seg = segments[min(seg_index, len(segments) - 1)]
            seg_frame = seg.frame or frame
            V = np.array(seg.velocity_mm_s) / 1e3 if seg_index < len(segments) else np.zeros(3)
            W = np.radians(seg.rotation_deg_s) if seg_index < len(segments) else np.zeros(3)
            ci_M_of = control.advance_trajectory(seg_frame, ci_M_of, ci_R_m, V, W, sc.dt)  # (21)-(26)
            m_M_of = m_M_pt_b @ pt_M_ci @ ci_M_of  # eq. (18)
            twist_f = control.velocity_in_reference(
                seg_frame, np.concatenate([V, W]), (m_M_pt_b @ pt_M_cc)[:3, :3], m_M_of[:3, :3]
            )  # (28)(29)
            e = control.feature_error(m_M_oc, m_M_of)
            ff = twist_f if sc.feedforward else np.zeros(6)
            twist = control.velocity_law(m_M_oc, m_M_of, gain(float(np.linalg.norm(e))), ff)  # eq. (27)
            result.reference.append(m_M_of)
            seg_time += sc.dt
            if seg_index < len(segments) and seg_time >= seg.duration_s - 1e-9:
                seg_index, seg_time = seg_index + 1, 0.0
        else:
            m_M_od = goals[goal_index]
            e = control.feature_error(m_M_oc, m_M_od)
            twist = control.position_law(m_M_oc, m_M_od, gain(float(np.linalg.norm(e))))  # eq. (5)
            result.reference.append(m_M_od)
        m_R_ec = fk(robot, q_hat)[:3, :3]
        qdot = control.joint_velocities(
            jacobian(robot, q_hat), control.effector_twist(m_R_ec, e_T_o, twist)
        )  # (9)
        rates = np.zeros(2)
        if sc.pantilt_control and len(uv):
            rates = _head_rates(believed, cam_b, centring, uv, head.pan, pt_M_cc)
        e_mm, e_deg = 1e3 * np.linalg.norm(e[:3]), math.degrees(np.linalg.norm(e[3:]))
        if not np.all(np.isfinite(qdot)) or e_mm > 5e3:
            status = "diverged"
            break
        result.rows.append([k, k * sc.dt, *e, *twist, *qdot, *plant.q, head.pan, head.tilt, row_status])
        m_M_e = fk(robot, plant.q)  # once for both: the truth, and the odometry's reading of it
        result.trajectory.append(m_M_e @ true_rig.e_M_o)
        result.progress.append(displacement(frame, m_M_oi_measured, m_M_e @ believed.e_M_o, m_M_ci_true))
        if not segments:
            # judged against the noise: the error averaged over the last iterations is small
            recent.append((e_mm, e_deg))
            window = recent[-sc.convergence.iterations :]
            mean_mm, mean_deg = np.mean(window, axis=0)
            if (
                len(window) == sc.convergence.iterations
                and mean_mm < sc.convergence.translation_mm
                and mean_deg < sc.convergence.rotation_deg
            ):
                if goal_index + 1 < len(goals):
                    goal_index, recent = goal_index + 1, []
                else:
                    status = "converged"
                    break
        elif seg_index >= len(segments) and seg_time >= 0.5:
            status = "done"
            break
        plant.step(qdot, sc.dt)
        head.step(rates, sc.dt)
        if np.any(plant.at_limit):
            status = "joint-limit"
            break
    result.iterations = len(result.rows)
    result.status = status
    result.converged = status in ("converged", "done")
    result.achieved = displacement(frame, m_M_oi_measured, odometry(plant.q), m_M_ci_true)
    result.desired = displacement(frame, m_M_oi_measured, truth, m_M_ci_true) if not segments else None
    return result
