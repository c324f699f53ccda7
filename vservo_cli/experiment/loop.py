"""The offline driver: world → servo → world.

`run` builds the scenario's world (the truth) and servo (the belief), settles the head, learns the
image to reach if there is one, starts the servo and then, each period, measures, steps the servo,
logs and applies its command; the judge (`experiment.judge`) says what was achieved.
"""

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from vservo_cli.control.messages import Command, Measurement
from vservo_cli.control.servo import Servo
from vservo_cli.core.names import MAX_ITERATIONS, OK, SUCCESS
from vservo_cli.experiment import compiled_loop
from vservo_cli.experiment.judge import Judge, PathMeasures, path_measures
from vservo_cli.experiment.scenario import ImageTask, Scenario, build, servo_of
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
    true_achieved: np.ndarray | None = None  # the displacement the target truly made (true arm, true e_M_o)
    missed_frames: int = 0  # frames whose tracker measured fewer features than were in view (images)
    mistaken: int = 0  # features measured more than MISTAKEN_PX from their true image (images)
    trajectory: list[np.ndarray] = field(default_factory=list, repr=False)  # the true m_M_o over time
    head: list[tuple[float, float]] = field(default_factory=list, repr=False)  # the head's true angles then
    path: PathMeasures = field(default_factory=PathMeasures)  # how it got there, measured truly
    arm: list[np.ndarray] = field(default_factory=list, repr=False)  # the true m_M_e over time
    judge: Judge | None = field(default=None, repr=False)  # the odometry's, which `progress` reads
    reference: list[np.ndarray] = field(default_factory=list, repr=False)  # the goal or of(t), as believed
    velocity_from: int | None = None  # the first iteration on the velocity law (a peg's insertion)
    views: list[np.ndarray] = field(default_factory=list, repr=False)  # cc_M_od, eq. (10): the goal as the
    # current camera is believed to see it, to draw the desired position on the image (Figs. 3-4)
    seen_from: np.ndarray | None = field(default=None, repr=False)  # the true cc_M_o over time, where the
    # compiled loop gave it (else the path's measures compute it from the head's angles)

    @property
    def iterations(self) -> int:
        return len(self.series)

    @functools.cached_property
    def progress(self) -> list[np.ndarray]:
        """The displacement so far at each iteration, as `achieved` (by the odometry): for the plots,
        so computed only when one asks."""
        return [self.judge.achieved(m_M_e @ self.judge.e_M_o) for m_M_e in self.arm]



def centre_head(world: World, servo: Servo, dt: float, sc: Scenario | None = None) -> None:
    """Turn the head until the target is centred, the arm still, as the operator does first (with
    ``sc``, through the compiled kernel where it does this run's)."""
    if sc is not None and compiled_loop.centres(world, servo) and compiled_loop.centre_head(sc, world, servo, SETTLE_ITERATIONS):
        return
    for _ in range(SETTLE_ITERATIONS):
        rates = servo.centring_rates(world.project(0.0, noise=False))
        if rates is None:
            break
        world.head.step(rates, dt)



def learn(world: World, servo: Servo, sc: Scenario, compiled: bool = False) -> Measurement:
    """The learning step of an image to reach: the arm at learn_q, the head centred on it, the view
    recorded (by the run's observer: tracked in a rendered frame at image level); then the arm and
    the head back where they were."""
    q, pan, tilt = world.arm.q.copy(), world.head.pan, world.head.tilt
    world.place(np.array(sc.task.learn_q, dtype=float), pan, tilt)
    centre_head(world, servo, sc.dt, sc if compiled else None)
    learnt = world.snapshot(0.0)
    world.place(q, pan, tilt)
    return learnt



def run(sc: Scenario, images: bool = False, recorder=None, compiled: bool = False) -> LoopResult:
    """Run a scenario to convergence (or its end, or a failure); with ``images`` the camera's frames
    are rendered and the real tracker finds the dots.

    ``recorder(k, t, world)`` is called with each frame measured, before the servo's step: the
    world's truth and rendered image are what `vservo synth` records. ``compiled``: the iterations
    in one compiled call where the run is of the kind it does (`experiment.compiled_loop`), the
    result then holding what a sweep's outcome reads (the status, the true q, head and target pose
    of each iteration, where it ended), not the commands and estimates for the plots.
    """
    setup = build(sc)
    servo = servo_of(sc, setup.believed)
    observer = None
    if images:
        observer = TrackedImages(setup.true.target, setup.believed.camera, sc.pixel_noise, sc.seed, setup.true.water)
    world = World(setup.true, observer, instrumented=sc.measured_q)
    result = LoopResult(TimeSeries(setup.true.robot.nq))
    if sc.pantilt_control:  # the run starts with the target centred
        centre_head(world, servo, sc.dt, sc if compiled else None)
    first = world.measure(0.0)
    learnt = learn(world, servo, sc, compiled) if isinstance(sc.task, ImageTask) and len(first.ids) else None
    result.status = servo.start(first, learnt)
    view = learnt or first
    judge = Judge(setup, sc.task, view, setup.true.q0, setup.believed.rig.e_M_o)
    result.judge = judge
    if result.status == OK:
        fast = compiled and recorder is None and compiled_loop.supported(world, servo)
        status = compiled_loop.iterate(sc, world, servo, first, result) if fast else None
        if fast and status is None:  # handed back: the per-run loop runs it, from the start
            return run(sc, images, recorder)
        result.status = status or _iterate(sc, world, servo, first, recorder, result)
    result.converged = result.status in SUCCESS
    result.unreachable_iterations = servo.state.unreachable_iterations if servo.state else 0
    result.achieved = judge.achieved(judge.odometry(world.arm.q))
    result.desired = judge.desired
    truth = Judge(setup, sc.task, view, setup.true.q0, setup.true.rig.e_M_o)
    result.true_error = truth.error(world.arm.q)
    result.true_achieved = truth.achieved(truth.odometry(world.arm.q))
    result.missed_frames = observer.missed if observer is not None else 0
    result.mistaken = observer.mistaken if observer is not None else 0
    result.path = path_measures(setup.true, result.trajectory, result.head, result.series.q, result.seen_from)
    return result



def _iterate(sc, world: World, servo: Servo, first, recorder, result: LoopResult) -> str:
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
        m_M_e = world.arm_pose()  # at q: the truth, and the odometry's reading of it for `progress`
        result.trajectory.append(m_M_e @ true_e_M_o)
        result.head.append((world.head.pan, world.head.tilt))
        result.arm.append(m_M_e)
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
