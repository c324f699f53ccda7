"""The offline driver and the judge: world → servo → world, and what was achieved.

`run` builds the scenario's world (the truth) and servo (the belief), settles the head, learns the
image to reach if there is one, starts the servo and then, each period, measures, steps the servo,
logs and applies its command. The judge measures the achieved displacement as the paper did, with
the robot's odometry: forward kinematics of the plant's q and the hand-measured e_M_o (section 3.2).
"""

import math
from dataclasses import dataclass, field

import numpy as np

from vservo_cli.control.messages import Command, Measurement
from vservo_cli.control.servo import Servo
from vservo_cli.core.geometry import homogeneous, inverse, rotation, thetau
from vservo_cli.core.names import MAX_ITERATIONS, OBJECT, OK, REFERENCE, SUCCESS
from vservo_cli.experiment.scenario import ImageTask, Scenario, Setup, VelocityTask, build, servo_of
from vservo_cli.robot.model import fk
from vservo_cli.sim.world import TrackedImages, World

SETTLE_ITERATIONS = 300


@dataclass
class TimeSeries:
    """One entry per iteration: the command and the state it was computed in."""

    n: int  # joints
    k: list[int] = field(default_factory=list)
    t: list[float] = field(default_factory=list)
    error: list[np.ndarray] = field(default_factory=list)  # P − P_d (m, rad)
    twist: list[np.ndarray] = field(default_factory=list)  # (V, Ω) of the target in F_m
    qdot: list[np.ndarray] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)  # the plant's (the truth)
    q_hat: list[np.ndarray] = field(default_factory=list)  # the servo's estimate
    pan: list[float] = field(default_factory=list)
    tilt: list[float] = field(default_factory=list)
    status: list[str] = field(default_factory=list)

    def add(self, k: int, t: float, m: Measurement, cmd: Command, q: np.ndarray) -> None:
        self.k.append(k)
        self.t.append(t)
        self.error.append(cmd.error)
        self.twist.append(cmd.twist)
        self.qdot.append(cmd.qdot)
        self.q.append(q)
        self.q_hat.append(cmd.q_hat)
        self.pan.append(m.pan)
        self.tilt.append(m.tilt)
        self.status.append(cmd.status)

    def __len__(self) -> int:
        return len(self.k)

    @property
    def columns(self) -> list[str]:
        joints = range(self.n)
        return [
            "k", "t", *(f"e{i}" for i in range(6)), *(f"v{i}" for i in range(6)),
            *(f"qdot{i}" for i in joints), *(f"q{i}" for i in joints), *(f"qhat{i}" for i in joints),
            "pan", "tilt", "status",
        ]  # fmt: skip

    def rows(self) -> list[list]:
        """timeseries.csv's rows, in ``columns`` order."""
        parts = zip(self.k, self.t, self.error, self.twist, self.qdot, self.q, self.q_hat, strict=True)
        return [
            [k, t, *e, *v, *qd, *q, *qh, pan, tilt, st]
            for (k, t, e, v, qd, q, qh), pan, tilt, st in zip(
                parts, self.pan, self.tilt, self.status, strict=True
            )
        ]


@dataclass
class LoopResult:
    """The run: its time series, and what was asked and what was achieved (tx_mm … rz_deg in the
    task's frame, by the robot's odometry)."""

    series: TimeSeries = field(repr=False)
    status: str = MAX_ITERATIONS
    converged: bool = False
    desired: np.ndarray | None = None
    achieved: np.ndarray | None = None
    unreachable_iterations: int = 0
    true_error: tuple[float, float] = (math.nan, math.nan)  # (mm, deg) from the goal, measured truly
    trajectory: list[np.ndarray] = field(default_factory=list, repr=False)  # the true m_M_o over time
    progress: list[np.ndarray] = field(
        default_factory=list, repr=False
    )  # the displacement so far, as `achieved`
    reference: list[np.ndarray] = field(default_factory=list, repr=False)  # the goal or of(t), as believed
    velocity_from: int | None = None  # the first iteration on the velocity law (a peg's insertion)
    views: list[np.ndarray] = field(default_factory=list, repr=False)  # cc_M_od, eq. (10): the goal as the
    # current camera is believed to see it, to draw the desired position on the image (Figs. 3-4)

    @property
    def iterations(self) -> int:
        return len(self.series)


def displacement(frame: str, m_M_a: np.ndarray, m_M_b: np.ndarray, m_M_ci: np.ndarray) -> np.ndarray:
    """(ΔT mm, ΔR as θu deg) taking pose a to pose b, expressed as the task's ``frame`` defines it
    (eqs. (11)-(15)): in the initial object frame, the initial camera frame or the reference frame."""
    if frame == OBJECT:
        a_M_b = inverse(m_M_a) @ m_M_b
        dT, dR = a_M_b[:3, 3], a_M_b[:3, :3]
    else:
        R = np.eye(3) if frame == REFERENCE else m_M_ci[:3, :3].T
        dT = R @ (m_M_b[:3, 3] - m_M_a[:3, 3])
        dR = R @ m_M_b[:3, :3] @ m_M_a[:3, :3].T @ R.T
    return np.concatenate([1e3 * dT, np.degrees(thetau(dR))])


class Judge:
    """The achieved and desired displacements, and the error between them, as measured with
    ``e_M_o``: the hand-measured (believed) one is the paper's way (section 3.2, the robot's
    odometry); the true one gives the true error. The plant's q goes through the true arm; the
    desired pose is the task's displacement made exactly from the start, in the true initial camera
    frame."""

    def __init__(self, setup: Setup, task, view: Measurement, q_start: np.ndarray, e_M_o: np.ndarray):
        self.robot, self.e_M_o = setup.true.robot, e_M_o
        rig = setup.true.rig
        self.frame = task.frame
        self.m_M_ci = inverse(rig.pt_M_m) @ rig.pantilt.pt_M_c(view.pan, view.tilt)
        self.m_M_oi = self.odometry(q_start)
        self.m_M_od = None if isinstance(task, VelocityTask) else self._goal(task)
        self.desired = None if self.m_M_od is None else self.achieved(self.m_M_od)

    def odometry(self, q: np.ndarray) -> np.ndarray:
        return fk(self.robot, q) @ self.e_M_o

    def _goal(self, task) -> np.ndarray:
        """The pose the task ends at. A velocity segment after the goals counts as the displacement
        it asks for (velocity × duration: exact for a translation or a rotation alone)."""
        image = isinstance(task, ImageTask)
        m_M_o = self.odometry(np.array(task.learn_q, dtype=float)) if image else self.m_M_oi
        steps = [(s.frame, np.array(s.translation_mm), np.array(s.rotation_deg))
                 for s in ([] if image else [task]) + list(task.then)]  # fmt: skip
        steps += [(s.frame or task.frame, s.duration_s * np.array(s.velocity_mm_s),
                   s.duration_s * np.array(s.rotation_deg_s)) for s in getattr(task, "then_velocity", [])]  # fmt: skip
        for frame, translation_mm, rotation_deg in steps:
            dT, dR = translation_mm / 1e3, rotation(np.radians(rotation_deg))
            if frame == OBJECT:
                m_M_o = m_M_o @ homogeneous(dR, dT)
            else:
                R = np.eye(3) if frame == REFERENCE else self.m_M_ci[:3, :3]
                m_M_o = homogeneous(R @ dR @ R.T @ m_M_o[:3, :3], m_M_o[:3, 3] + R @ dT)
        return m_M_o

    def achieved(self, m_M_o: np.ndarray) -> np.ndarray:
        """The displacement from the start to m_M_o (as the odometry gives it)."""
        return displacement(self.frame, self.m_M_oi, m_M_o, self.m_M_ci)

    def error(self, q: np.ndarray) -> tuple[float, float]:
        """How far the target at q is from the goal: (mm, deg of the rotation between them)."""
        if self.m_M_od is None:
            return math.nan, math.nan
        m_M_o = self.odometry(q)
        d_M_o = inverse(self.m_M_od) @ m_M_o
        return 1e3 * float(np.linalg.norm(m_M_o[:3, 3] - self.m_M_od[:3, 3])), math.degrees(
            float(np.linalg.norm(thetau(d_M_o[:3, :3])))
        )


@dataclass(frozen=True)
class Insertion:
    """How a peg-in-hole run went in (section 3.3), measured truly: how deep the peg went over the
    post, and the most of the radial clearance it used while over it."""

    depth_mm: float
    required_mm: float  # the depth asked for (scenario peg.depth_mm)
    worst_mm: float  # the most of the radial clearance used while over the post
    clearance_mm: float
    inserted: bool  # the whole depth reached, the clearance never exceeded
    profile: tuple[np.ndarray, np.ndarray] = field(repr=False, default=())  # `insertion_profile`'s


def insertion_profile(sc: Scenario, result: LoopResult) -> tuple[np.ndarray, np.ndarray]:
    """Per iteration, measured truly: how far (mm) the peg's rim (the target's origin) is below the
    post's top, along the post's axis, and how much of the radial clearance its wall uses there —
    the axis' offset at the rim plus the overlap times the sine of the tilt. The post's axis is the
    true target's z at the learnt position, its top level with the target's origin there."""
    setup = build(sc)
    post = fk(setup.true.robot, np.array(sc.task.learn_q, dtype=float)) @ setup.true.rig.e_M_o
    depth, used = [], []
    for m_M_o in result.trajectory:
        p_M_o = inverse(post) @ m_M_o
        d = -1e3 * p_M_o[2, 3]  # the insertion goes along the post's -z
        tilt = math.acos(min(1.0, abs(p_M_o[2, 2])))
        depth.append(d)
        used.append(1e3 * math.hypot(*p_M_o[:2, 3]) + max(d, 0.0) * math.sin(tilt))
    return np.array(depth), np.array(used)


def insertion(sc: Scenario, result: LoopResult) -> Insertion:
    """Judge the insertion (section 3.3) from the start of its velocity-controlled phase: while the
    peg is over the post, it must use no more than the clearance (peg radius − post radius), and it
    must go the depth asked. A run that never got to insert went 0 mm in."""
    clearance = sc.peg.peg_radius_mm - sc.peg.post_radius_mm
    depth, used = insertion_profile(sc, result)
    start = len(depth) if result.velocity_from is None else result.velocity_from
    over = depth[start:] > 0
    deepest = float(depth[start:][over].max()) if over.any() else 0.0
    worst = float(used[start:][over].max()) if over.any() else 0.0
    inserted = deepest >= sc.peg.depth_mm and worst <= clearance
    return Insertion(deepest, sc.peg.depth_mm, worst, clearance, inserted, (depth, used))


def centre_head(world: World, servo: Servo, dt: float) -> None:
    """Turn the head until the target is centred, the arm still, as the operator does first."""
    for _ in range(SETTLE_ITERATIONS):
        rates = servo.centring_rates(world.project(0.0, noise=False))
        if rates is None:
            break
        world.head.step(rates, dt)


def learn(world: World, servo: Servo, sc: Scenario) -> Measurement:
    """The learning step of an image to reach: the arm at learn_q, the head centred on it, the view
    recorded (by the run's observer: tracked in a rendered frame at image level); then the arm and
    the head back where they were."""
    q, pan, tilt = world.arm.q.copy(), world.head.pan, world.head.tilt
    world.place(np.array(sc.task.learn_q, dtype=float), pan, tilt)
    centre_head(world, servo, sc.dt)
    learnt = world.snapshot(0.0)
    world.place(q, pan, tilt)
    return learnt


def run(sc: Scenario, images: bool = False, recorder=None) -> LoopResult:
    """Run a scenario to convergence (or its end, or a failure); with ``images`` the camera's frames
    are rendered and the real tracker finds the dots.

    ``recorder(k, t, world)`` is called with each frame measured, before the servo's step: the
    world's truth and rendered image are what `vservo synth` records.
    """
    setup = build(sc)
    servo = servo_of(sc, setup.believed)
    observer = None
    if images:
        observer = TrackedImages(setup.true.target, setup.believed.camera, sc.pixel_noise, sc.seed)
    world = World(setup.true, observer, instrumented=sc.measured_q)
    result = LoopResult(TimeSeries(setup.true.robot.nq))
    if sc.pantilt_control:  # the run starts with the target centred
        centre_head(world, servo, sc.dt)
    first = world.measure(0.0)
    learnt = learn(world, servo, sc) if isinstance(sc.task, ImageTask) and len(first.ids) else None
    result.status = servo.start(first, learnt)
    view = learnt or first
    judge = Judge(setup, sc.task, view, setup.true.q0, setup.believed.rig.e_M_o)
    if result.status == OK:
        result.status = _iterate(sc, world, servo, judge, first, recorder, result)
    result.converged = result.status in SUCCESS
    result.unreachable_iterations = servo.state.unreachable_iterations if servo.state else 0
    result.achieved = judge.achieved(judge.odometry(world.arm.q))
    result.desired = judge.desired
    result.true_error = Judge(setup, sc.task, view, setup.true.q0, setup.true.rig.e_M_o).error(world.arm.q)
    return result


def _iterate(sc, world: World, servo: Servo, judge: Judge, first, recorder, result: LoopResult) -> str:
    """measure → step → log → apply, until the servo is done or something stops the run."""
    true_e_M_o = world.rig.e_M_o
    for k in range(sc.max_iterations):
        t = k * sc.dt
        m = first if k == 0 else world.measure(t)  # with latency, m was captured earlier than t
        q = world.arm.q.copy()
        if recorder is not None:
            recorder(k, t, world)
        cmd = servo.step(m)
        if cmd.done and servo.state.status not in SUCCESS:  # stopped without a law: nothing to log
            return servo.state.status
        result.series.add(k, t, m, cmd, q)
        m_M_e = world.arm_pose()  # at q: once for both, the truth and the odometry's reading of it
        result.trajectory.append(m_M_e @ true_e_M_o)
        result.progress.append(judge.achieved(m_M_e @ judge.e_M_o))
        result.reference.append(cmd.reference)
        result.views.append(cmd.cc_M_od)
        if result.velocity_from is None and servo.state.following:
            result.velocity_from = k
        if cmd.done:
            return servo.state.status
        stopped = world.apply(cmd, sc.dt)
        if stopped:
            return stopped
    return MAX_ITERATIONS
