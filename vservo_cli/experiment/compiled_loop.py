"""The feature-level loop's iterations in one compiled call (`kernels/native/loop.c`), where a run is
of the kind it does: projected dots (no tags, no housing), the position-based law, IBVS or 2½-D
towards goals (no velocity segments), the arm's q estimated, its model a serial chain. `iterate` packs the
world's and the servo's state as `experiment.loop._iterate` leaves them after the start, runs the
kernel, and puts back what the judge reads; it returns None where the kernel hands the run back
(a pose to start again from scratch, an inverse model's restarts, …): the caller then runs it
through the per-run loop, which is the reference the parity tests hold this one to.
"""

import math
import weakref

import numpy as np

from vservo_cli import kernels
from vservo_cli.control.laws import CentringLaw
from vservo_cli.control.params import VelocityTask
from vservo_cli.control.servo import Servo
from vservo_cli.core.names import (
    CONVERGED,
    DIVERGED,
    HYBRID,
    IBVS,
    JOINT_LIMIT,
    MAX_ITERATIONS,
    PBVS,
    TARGET_LOST,
)
from vservo_cli.robot.head import PanTilt
from vservo_cli.robot.ik import CLOSED_FORMS
from vservo_cli.sim import centroid_noise
from vservo_cli.sim.world import EDGE_ON_COS, MARGIN_PX, SHAPE_PX, SHAPE_RAD, ProjectedDots, World
from vservo_cli.vision import pose

STATUSES = (CONVERGED, MAX_ITERATIONS, TARGET_LOST, DIVERGED, JOINT_LIMIT)  # loop.c's LOOP_CONVERGED …
DONE, DRAWS = 0, 2  # what the kernel says (1: the run handed back)
IK_MODES = {None: 0, "ik_gantry6": 1, "ik_rov_arm6": 2}
NOISE_MODES = {"gaussian": 1, "model": 2}
LAW_CODES = {PBVS: 0, IBVS: 1, HYBRID: 2}
DEPTH_CODES = {"current": 0, "desired": 1, "mean": 2}  # control.ibvs.Depth
FIRST_DRAWS = 200  # iterations' worth of the dots' normals drawn at first; more when the kernel asks


def supported(world: World, servo: Servo) -> bool:
    """Whether the compiled loop runs this run's iterations (else the per-run loop does, as always)."""
    return (
        centres(world, servo)
        and not isinstance(servo.task, VelocityTask)
        and not servo.plan.segments
        and not servo.state.following
    )


def centres(world: World, servo: Servo) -> bool:
    """Whether the compiled kernels centre this run's head (`experiment.loop.centre_head`)."""
    truth, belief, target = world.truth, servo.belief, world.target
    return (
        kernels.compiled_loop() is not None
        and isinstance(world.observer, ProjectedDots)
        and not world.instrumented
        and not target.tags
        and truth.camera.housing is None
        and belief.camera.housing is None
        and tuple(belief.target.ids) == tuple(target.ids)
        and servo.law in LAW_CODES
        and servo.ibvs_depth in DEPTH_CODES
        and truth.robot.chain is not None
        and belief.robot.chain is not None
        and belief.robot.nq == truth.robot.nq
        and servo.q0 is not None
    )


def iterate(sc, world: World, servo: Servo, first, result) -> str | None:
    """`experiment.loop._iterate` through the kernel: the run's status, its log in ``result``, the
    world's arm and head where they ended; None when the kernel hands the run back."""
    loop = kernels.compiled_loop()
    p = _packed(sc, world, servo, goals=True)
    state = _flat(_state(sc, world, servo))
    nq, dots = world.robot.nq, len(world.target.ids)
    per = (4 if world.projected.feature_noise == "model" else 2) * dots
    rng = world.projected.rng
    draws = rng.standard_normal(per * min(FIRST_DRAWS, sc.max_iterations))
    plant = world.arm.model
    arm_draws = world.arm.rng.standard_normal(nq * sc.max_iterations) if plant.noise else np.zeros(0)
    log = np.empty((sc.max_iterations, nq + 34))
    ids = np.asarray(first.ids)
    rows = np.array([servo.rows[int(i)] for i in ids], dtype=float)
    first_flat = np.concatenate([[first.t, first.pan, first.tilt, len(ids)], rows, np.ravel(first.uv)])
    while True:
        code, status = loop(p, state, first_flat, draws, arm_draws, log)
        if code != DRAWS:
            break
        draws = np.concatenate([draws, rng.standard_normal(len(draws))])
    if code != DONE:
        return None
    done = int(state[-2])
    head = (2 + world.arm.model.delay_steps) * nq + 1  # read_state's q, applied, queue, then the head
    world.arm.q = state[: nq].copy()
    world.head.pan, world.head.tilt = float(state[head]), float(state[head + 1])
    series = result.series
    series.k.extend(range(done))
    series.q.extend(log[:done, :nq].copy())
    result.head.extend(map(tuple, log[:done, nq : nq + 2].tolist()))
    result.trajectory.extend(log[:done, nq + 2 : nq + 18].reshape(-1, 4, 4).copy())
    result.seen_from = log[:done, nq + 18 :].reshape(-1, 4, 4).copy()
    return STATUSES[status]


def centre_head(sc, world: World, servo: Servo, iterations: int) -> bool:
    """`experiment.loop.centre_head` through the kernel; False (the head as it was) where the
    caller's is to run instead."""
    head = np.array([world.head.pan, world.head.tilt])
    if not kernels.compiled_centre()(_packed(sc, world, servo, goals=False), world.arm.q, head, iterations):
        return False
    world.head.pan, world.head.tilt = float(head[0]), float(head[1])
    return True


def _flat(parts: list) -> np.ndarray:
    return np.concatenate([np.ravel(np.asarray(x, dtype=float)) for x in parts])


_PACKED: "weakref.WeakKeyDictionary[World, tuple[np.ndarray, int]]" = weakref.WeakKeyDictionary()


def _packed(sc, world: World, servo: Servo, goals: bool) -> np.ndarray:
    """loop.c's constants of this run, packed once (the head is centred once or twice before the
    loop): without the plan before the servo has made it, then with it at the end — the goals
    (m_M_od each), the head's pose pt_M_ci, the goals in F_ci, and each dot's learnt point in F_ci
    (an image to reach: 1, x, y, z; else 0s)."""
    dots = len(world.target.ids)
    if world not in _PACKED:
        parts = _constants(sc, world, servo)
        at = sum(np.size(x) for x in parts[: next(i for i, x in enumerate(parts) if x is GOALS)])
        _PACKED[world] = (_flat([0.0 if x is GOALS else x for x in parts]), at)
    p, at = _PACKED[world]
    if not goals:
        return np.concatenate([p, np.zeros(16 + 4 * dots)])
    plan, learnt = servo.plan, np.zeros((dots, 4))
    for k, i in enumerate(servo.belief.target.ids):
        if int(i) in servo.learnt:
            learnt[k] = [1.0, *servo.learnt[int(i)]]
    p = np.concatenate([p, np.ravel(plan.goals), np.ravel(plan.pt_M_ci), np.ravel(plan.ci_goals), np.ravel(learnt)])
    p[at] = len(plan.goals)
    return p


def _head(h: PanTilt) -> list:
    return [h.pan_axis, h.pan_M_tilt, h.tilt_axis, h.tilt_M_c, h.offset, h.scale]


GOALS = object()  # where the goals' count goes in the constants


def _constants(sc, world: World, servo: Servo) -> list:
    """loop.c's read_run, in its order, but for the goals (`_packed`)."""
    truth, belief, plant, gains = world.truth, servo.belief, world.arm.model, servo.gains
    true_robot, robot = truth.robot, belief.robot
    closed = CLOSED_FORMS.get((robot.name, robot.frame_name)) if robot.closed_form else None
    lower, upper = robot.search_limits
    alpha = 1.0 - math.exp(-sc.dt / plant.lag) if plant.lag > 0 else 0.0
    projected = world.projected
    return [
        sc.dt, sc.max_iterations, truth.latency,
        true_robot.nq, len(true_robot.chain.placements), len(robot.chain.placements), len(world.target.ids),
        projected.noise_px, NOISE_MODES[projected.feature_noise], SHAPE_PX, SHAPE_RAD, MARGIN_PX, EDGE_ON_COS,
        truth.camera.kernel_parameters, [truth.camera.width, truth.camera.height], world.rig.pt_M_m, world.rig.e_M_o,
        *_head(world.rig.pantilt),
        belief.camera.kernel_parameters, *_head(belief.rig.pantilt), servo.m_M_pt, servo.o_M_e, belief.rig.e_M_o[:3, 3],
        plant.dead_band, plant.saturation, alpha, plant.noise, plant.delay_steps, world.head.limit, world.head.rate_limit,
        gains.at_zero, gains.at_infinity, gains.slope_at_zero, gains.pantilt, gains.pantilt_mu,
        servo.convergence.translation_mm, servo.convergence.rotation_deg, servo.convergence.iterations,
        servo.filter_frames, servo.pantilt_control, IK_MODES[closed], 1.0, GOALS,
        pose._RANK_TOL, pose._RESTART_RMS_PX, 1e-10, 100, LAW_CODES[servo.law], DEPTH_CODES[servo.ibvs_depth],
        world.arm.lower, world.arm.upper, world.arm.gains,
        robot.lower, robot.upper, lower, upper, robot.turn, robot.continuous, robot.middle, servo.q0,
        world.target.xyz, world.target.normal, world.target.discs, belief.target.xyz, belief.target.xyz.mean(axis=0),
        centroid_noise.load().kernel_parameters, true_robot.chain.packed, robot.chain.packed,
    ]  # fmt: skip  (then the goals, m_M_od each: `_packed`)


def _capacity(sc, world: World) -> int:
    return math.ceil(world.truth.latency / sc.dt) + 3


def _state(sc, world: World, servo: Servo) -> list:
    """loop.c's read_state, in its order, from the objects as the start left them."""
    nq, arm, st = world.robot.nq, world.arm, servo.state
    states = np.zeros((_capacity(sc, world), 3 + nq))
    for i, (t, q, pan, tilt) in enumerate(world.states):
        states[i] = [t, *q, pan, tilt]
    projected = world.projected
    dots = len(world.target.ids)
    dot_state = projected.state if projected.state is not None else np.zeros((dots, kernels.STATE_COLUMNS))
    shape = projected.shape if projected.shape is not None else np.zeros(kernels.SHAPE_SIZE)
    window, frames = servo.convergence.iterations, servo.filter_frames
    recent = np.zeros((window, 2))
    recent[: len(st.recent)] = list(st.recent) or np.zeros((0, 2))
    poses = np.zeros((frames, 16))
    poses[: len(st.poses)] = [np.ravel(M) for M in st.poses] or np.zeros((0, 16))
    law: CentringLaw = servo.centring
    return [
        arm.q, arm.applied, [0.0], np.ravel(list(arm.queue)) if arm.queue else [],
        [world.head.pan, world.head.tilt], [0.0, len(world.states)], states,
        dot_state, shape, [0.0, 0.0],
        st.c_M_o, st.q_hat if st.q_hat is not None else np.zeros(nq), [st.q_hat is not None], [st.goal],
        [len(st.recent)], recent, [len(st.poses)], poses,
        law.total, [st.unreachable_iterations], [0.0], [0.0], [st.t],
    ]  # fmt: skip
