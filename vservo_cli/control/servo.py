"""THE CONTROLLER: what the controller of an uninstrumented arm sees and does (sections 2-3).

A `Servo` knows only what it believes — the camera, rig, head, arm model and target of a `Belief` —
and the task and gains. Each `Measurement` (the dots seen, the head's odometry, and q only on an
instrumented arm) gives one `Command`: the target's pose (section 3.1, warm-started), q by the
inverse geometric model (eqs. (30)(31), the solution nearest the previous), the position law (5) or
the velocity law (27), the joint velocities (9), and the head's rates (32)-(34). It imports nothing
of the simulator: a live arm drives it exactly as `vservo_cli.experiment.loop` does.
"""

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from vservo_cli import kernels
from vservo_cli.control import hybrid, ibvs
from vservo_cli.control import laws as control
from vservo_cli.control.messages import Command, Measurement
from vservo_cli.control.params import Belief, Convergence, Gains, ImageTask, Step, Task, VelocityTask
from vservo_cli.core.camera import pixel_to_normalized, project
from vservo_cli.core.geometry import inverse, rotation, thetau
from vservo_cli.core.names import CONVERGED, DIVERGED, DONE, HYBRID, LAWS, OK, PBVS, TARGET_LOST
from vservo_cli.robot.joints import joints_from_pose
from vservo_cli.robot.model import fk, jacobian
from vservo_cli.vision.pose import PoseResult, estimate_pose

DIVERGED_MM = 5e3  # an error this large means the loop has run away
SLOW = 3.0  # the final-pose filter acts once the mean believed error is within this many stopping thresholds


@dataclass(frozen=True)
class Plan:
    """The goals planned from the first view: the desired poses m_M_od in turn (eq. (7)), or the
    segments of a velocity task; with the initial camera pt_M_ci and ci_R_m they are defined in."""

    goals: list[np.ndarray]  # m_M_od, eq. (7)
    ci_goals: list[np.ndarray]  # the same in the initial camera frame, ci_M_od
    segments: list
    pt_M_ci: np.ndarray
    ci_R_m: np.ndarray


@dataclass
class ServoState:
    """What the controller carries from one iteration to the next."""

    t: float  # time of the last measurement
    c_M_o: np.ndarray  # the last pose: the next one's warm start
    ci_M_of: np.ndarray  # velocity control: the trajectory's point of(t), eq. (20) at the start
    q_hat: np.ndarray | None = None
    goal: int = 0
    segment: int = 0
    segment_time: float = 0.0
    following: bool = False  # on the velocity law: a velocity task, or the segments after the goals
    recent: deque = field(default_factory=deque)  # (mm, deg) errors of the last iterations
    poses: deque = field(default_factory=deque)  # the last estimated m_M_oc, for the final-pose filter
    unreachable_iterations: int = 0
    status: str = OK


class Servo:
    """The position-based servo of an uninstrumented arm watched by a pan/tilt camera.

    The final-pose filter (``filter_frames`` N > 1; 1, the default, is the paper's servo): once the
    arm moves slowly — the believed error, averaged over the stopping rule's window, within SLOW
    times its thresholds — the position law (5) is fed the mean of the last N estimated poses
    m_M_oc (translations averaged, rotations averaged about the latest as θu) instead of the last
    one. Near the goal the arm's motion is then driven by a pose whose noise is about √N times
    smaller, so it comes to rest nearer the goal; the price is a lag of about N/2 frames, so more
    iterations. It sees only the servo's own estimates; it restarts at each new goal.

    The law that reaches a goal (``law``): the paper's position-based one (5), or image-based
    (`control.ibvs`) or 2½-D (`control.hybrid`); each gives the target's twist, closed through the
    head, the rig and the estimated joints by eq. (9) alike, with the same adaptive gain of the
    believed pose error and the same stopping rule. Velocity segments follow eq. (27) whatever the
    law. IBVS's desired image is the learnt one for an image to reach, else the believed target's
    at the desired pose, eq. (10): the calibration enters it as it enters the paper's P_d.
    """

    def __init__(
        self,
        belief: Belief,
        task: Task,
        gains: Gains,
        convergence: Convergence,
        *,
        period: float,
        q0: np.ndarray | None = None,
        pantilt_control: bool = True,
        feedforward: bool = True,
        on_unreachable: str = "stop",
        filter_frames: int = 1,
        law: str = PBVS,
        ibvs_depth: ibvs.Depth = "current",
    ):
        """``period`` is the control period (the trajectory's look-ahead on the first step); ``q0``
        picks the inverse model's first branch (the operator's choice); ``on_unreachable``: ``stop``
        when an estimate has no solution, or ``hold`` and steer on with the last one's Jacobian;
        ``filter_frames``: the final-pose filter's window (1: off); ``law``: pbvs, ibvs or 2.5d;
        ``ibvs_depth``: the depths of IBVS's interaction matrix (current, desired or mean)."""
        if filter_frames < 1:
            raise ValueError("filter_frames: at least 1")
        if law not in LAWS:
            raise ValueError(f"law: {law!r}, expected one of {', '.join(LAWS)}")
        self.law, self.ibvs_depth = law, ibvs_depth
        self._learnt: dict[int, np.ndarray] = {}  # an image to reach: each learnt dot in F_ci
        self.filter_frames = int(filter_frames)
        self.belief, self.task, self.gains, self.convergence = belief, task, gains, convergence
        self.period, self.q0 = period, None if q0 is None else np.asarray(q0, dtype=float)
        self.pantilt_control, self.feedforward, self.on_unreachable = (
            pantilt_control,
            feedforward,
            on_unreachable,
        )
        self.gain = control.AdaptiveGain(gains.at_zero, gains.at_infinity, gains.slope_at_zero)
        self.centring = control.CentringLaw(gains.pantilt, gains.pantilt_mu)
        self.settling = control.CentringLaw(gains.pantilt, 0.0)  # the operator's centring, no integrator
        self.m_M_pt, self.o_M_e = inverse(belief.rig.pt_M_m), inverse(belief.rig.e_M_o)  # fixed: once
        self.rows = {d: k for k, d in enumerate(belief.target.ids)}
        self._seen: tuple = (None, None)  # the last ids seen (dtype, bytes), their model points
        self.plan: Plan | None = None
        self.state: ServoState | None = None
        self.first: Measurement | None = None

    # -----------------------------------------------------------------------------------------

    def pose(self, m: Measurement, previous: np.ndarray | None = None, covariance: bool = True) -> PoseResult:
        """cc_M_oc from the dots seen, with the believed camera and target (section 3.1)."""
        ids = np.asarray(m.ids)
        key = (ids.dtype.str, ids.tobytes())
        if key != self._seen[0]:  # the dots seen change rarely: their model points are kept
            try:
                rows = [self.rows[int(i)] for i in ids]
            except KeyError:
                rows = self.belief.target.index(ids)  # raises, naming the dot the target has not
            self._seen = (key, self.belief.target.xyz[rows])
        return estimate_pose(
            self._seen[1], m.uv, self.belief.camera, previous=previous, covariance=covariance
        )

    @property
    def learnt(self) -> dict[int, np.ndarray]:
        """An image to reach: each learnt dot's point in F_ci, by its id (empty otherwise)."""
        return self._learnt

    @property
    def status(self) -> str:
        """How the servo stands: ``not-started`` before `start`, ``ok`` while it runs, then how it
        ended (``converged``, ``done``, or why it stopped)."""
        return self.state.status if self.state is not None else "not-started"

    def start(self, first: Measurement, learnt: Measurement | None = None) -> str:
        """Plan the goals from the first view (an image to reach from ``learnt``, the view at the
        learnt position); returns ``ok``, or ``target-lost`` when a view gives no pose."""
        r = self.pose(first)
        if r.status != OK:
            return TARGET_LOST
        view, ci_M_oi = first, r.c_M_o
        if isinstance(self.task, ImageTask):
            if learnt is None:
                raise ValueError("an image to reach needs the measurement at the learnt position")
            at_learnt = self.pose(learnt)
            if at_learnt.status != OK:
                return TARGET_LOST
            view, ci_M_oi = learnt, at_learnt.c_M_o
            xy = pixel_to_normalized(self.belief.camera, learnt.uv)
            o_P = self.belief.target.xyz[[self.rows[int(i)] for i in learnt.ids]]
            ci_P = o_P @ ci_M_oi[:3, :3].T + ci_M_oi[:3, 3]  # the learnt dots, by their pose
            if self.belief.camera.housing is None:  # on the rays they were seen on, at those depths
                ci_P = np.column_stack([xy, np.ones(len(xy))]) * ci_P[:, 2:]
            self._learnt = dict(zip(map(int, learnt.ids), ci_P, strict=True))
        self.plan, self.first = self._plan(view, ci_M_oi), first
        following = isinstance(self.task, VelocityTask)  # of(0) = oi, eq. (20)
        self.state = ServoState(first.t - self.period, r.c_M_o, r.c_M_o, following=following)
        return OK

    def _plan(self, view: Measurement, ci_M_oi: np.ndarray) -> Plan:
        """The desired poses of section 2.3.3: (11)-(15) in the initial camera frame, then eq. (7)."""
        pt_M_ci = self.belief.rig.pantilt.pt_M_c(view.pan, view.tilt)
        ci_R_m = (inverse(pt_M_ci) @ self.belief.rig.pt_M_m)[:3, :3]
        task = self.task
        if isinstance(task, VelocityTask):
            return Plan([], [], [s for _ in range(task.repeat) for s in task.segments], pt_M_ci, ci_R_m)
        segments = list(task.then_velocity) if isinstance(task, ImageTask) else []
        ci_goals = [ci_M_oi] if isinstance(task, ImageTask) else []
        steps: list[Step] = ([] if isinstance(task, ImageTask) else [task]) + list(task.then)
        ci_M_prev = ci_M_oi
        for step in steps:
            dT, dR = np.array(step.translation_mm) / 1e3, rotation(np.radians(step.rotation_deg))
            ci_goals.append(control.desired_pose(step.frame, ci_M_prev, ci_R_m, dT, dR))  # (11)-(15)
            ci_M_prev = ci_goals[-1]
        goals = [self.m_M_pt @ pt_M_ci @ ci_M_od for ci_M_od in ci_goals]  # eq. (7)
        return Plan(goals, ci_goals, segments, pt_M_ci, ci_R_m)

    # -----------------------------------------------------------------------------------------

    def step(self, m: Measurement) -> Command:
        """One iteration: pose, q̂, the law, q̇ by eq. (9) and the head's rates."""
        st = self.state
        if st is None:
            raise RuntimeError("Servo.step before Servo.start")
        dt, st.t = m.t - st.t, m.t
        if m is not self.first:  # the first view's pose is the one start() estimated
            r = self.pose(m, previous=st.c_M_o, covariance=False)
            if r.status != OK:
                return self._stop(TARGET_LOST)
            st.c_M_o = r.c_M_o
        pt_M_cc = self.belief.rig.pantilt.pt_M_c(m.pan, m.tilt)
        m_M_oc = self.m_M_pt @ pt_M_cc @ st.c_M_o  # eq. (6) inverted
        status, stop = self._joints(m, m_M_oc)
        if stop:
            return self._stop(status)
        if st.following:
            e, twist, reference = self._velocity_law(m_M_oc, pt_M_cc, dt)
        elif self.law == PBVS:
            e, twist, reference = self._position_law(self._filtered(m_M_oc))
        else:
            e, twist, reference = self._feature_law(m, m_M_oc, pt_M_cc)
        robot = self.belief.robot
        m_R_ec = fk(robot, st.q_hat)[:3, :3]
        e_T_o = self.belief.rig.e_M_o[:3, 3]
        qdot = control.joint_velocities(
            jacobian(robot, st.q_hat), control.effector_twist(m_R_ec, e_T_o, twist)
        )  # (9)
        rates = (
            self.head_rates(m, pt_M_cc, self.centring) if self.pantilt_control and len(m.uv) else np.zeros(2)
        )
        e_mm, e_deg = 1e3 * math.sqrt(e[:3] @ e[:3]), math.degrees(math.sqrt(e[3:] @ e[3:]))
        if not np.isfinite(qdot).all() or e_mm > DIVERGED_MM:
            return self._stop(DIVERGED)
        ci_M_od = st.ci_M_of if st.following else self.plan.ci_goals[st.goal]
        cc_M_od = control.desired_in_current_camera(inverse(pt_M_cc), self.plan.pt_M_ci, ci_M_od)  # (10)
        finished = self._finished(e_mm, e_deg)
        if finished:
            st.status = finished
        return Command(qdot, rates, e, twist, st.q_hat.copy(), status, bool(finished), reference, cc_M_od)

    def _joints(self, m: Measurement, m_M_oc: np.ndarray) -> tuple[str, bool]:
        """q̂ = f⁻¹(m_M_ec), eqs. (30)(31), nearest the previous (or the operator's q0), or the
        measured q of an instrumented arm when the measurement has it; (status, whether to stop)."""
        st = self.state
        if m.q is not None:
            st.q_hat = np.asarray(m.q, dtype=float).copy()
            return OK, False
        result = joints_from_pose(self.belief.robot, m_M_oc @ self.o_M_e, st.q_hat, self.q0)  # (31)
        if result.q is not None:
            st.q_hat = result.q
            return result.status, False
        # no solution (out of the joint ranges): the paper's servo fails there; hold steers on with
        # the last q̂'s Jacobian
        st.unreachable_iterations += 1
        return result.status, st.q_hat is None or self.on_unreachable != "hold"

    def _filtered(self, m_M_oc: np.ndarray) -> np.ndarray:
        """The pose the position law is fed: the last estimate, or once the arm moves slowly the mean
        of the last ``filter_frames`` estimates (see the class)."""
        st, c, n = self.state, self.convergence, self.filter_frames
        if n == 1:
            return m_M_oc
        st.poses.append(m_M_oc)
        if len(st.poses) > n:
            st.poses.popleft()
        slow = len(st.recent) == c.iterations and all(
            sum(r[k] for r in st.recent) / len(st.recent) < SLOW * limit
            for k, limit in ((0, c.translation_mm), (1, c.rotation_deg))
        )
        if not slow or len(st.poses) < 2:
            return m_M_oc
        R = m_M_oc[:3, :3]
        mean = np.eye(4)
        mean[:3, :3] = R @ rotation(np.mean([thetau(R.T @ M[:3, :3]) for M in st.poses], axis=0))
        mean[:3, 3] = np.mean([M[:3, 3] for M in st.poses], axis=0)
        return mean

    def _position_law(self, m_M_oc: np.ndarray):
        m_M_od = self.plan.goals[self.state.goal]
        e = control.feature_error(m_M_oc, m_M_od)
        return e, control.position_law(m_M_oc, m_M_od, self.gain(math.sqrt(e @ e)), e), m_M_od  # (5)

    def _feature_law(self, m: Measurement, m_M_oc: np.ndarray, pt_M_cc: np.ndarray):
        """IBVS or 2½-D towards the goal: the target's twist in the current camera frame, turned into
        F_m; the error logged and judged is P − P_d (3) as for the paper's law."""
        st = self.state
        m_M_od = self.plan.goals[st.goal]
        e = control.feature_error(m_M_oc, m_M_od)
        gain = self.gain(math.sqrt(e @ e))
        cc_M_od = control.desired_in_current_camera(
            inverse(pt_M_cc), self.plan.pt_M_ci, self.plan.ci_goals[st.goal]
        )  # (10): the goal as the current camera sees it
        if self.law == HYBRID:
            e_c, c_P_r = hybrid.features(st.c_M_o, cc_M_od, self.belief.target.xyz.mean(axis=0))
            c_twist = hybrid.hybrid_law(e_c, c_P_r, st.c_M_o[:3, 3], gain)
        else:
            s, o_P, cc_P_d = self._image_features(m, pt_M_cc, cc_M_od)
            cam = self.belief.camera  # behind a port, the dots' images as the measured ones are read
            s_d = pixel_to_normalized(cam, project(cam, cc_P_d)) if cam.housing else cc_P_d[:, :2] / cc_P_d[:, 2:]
            Z = o_P @ st.c_M_o[2, :3] + st.c_M_o[2, 3]
            L = ibvs.interaction(self.ibvs_depth, s, Z, s_d, cc_P_d[:, 2])
            c_twist = ibvs.image_law(L, (s - s_d).ravel(), st.c_M_o[:3, 3], gain)
        m_R_cc = self.m_M_pt[:3, :3] @ pt_M_cc[:3, :3]
        return e, np.concatenate([m_R_cc @ c_twist[:3], m_R_cc @ c_twist[3:]]), m_M_od

    def _image_features(self, m: Measurement, pt_M_cc: np.ndarray, cc_M_od: np.ndarray):
        """IBVS's features s (N×2, normalised) of the dots seen, their model points, and the desired
        points in the current camera frame (N×3), whose image is s*: for an image to reach (its first
        goal) the learnt dots carried by the head's motion since (at the learnt angles, the learnt
        image itself; behind a port, the learnt pose's), else the believed target at the desired pose cc_M_od, eq. (10)."""
        ids = [int(i) for i in m.ids]
        s = pixel_to_normalized(self.belief.camera, m.uv)
        if self._learnt and self.state.goal == 0:
            keep = [k for k, i in enumerate(ids) if i in self._learnt]
            cc_M_ci = inverse(pt_M_cc) @ self.plan.pt_M_ci
            ci_P = np.array([self._learnt[ids[k]] for k in keep])
            o_P = self.belief.target.xyz[[self.rows[ids[k]] for k in keep]]
            return s[keep], o_P, ci_P @ cc_M_ci[:3, :3].T + cc_M_ci[:3, 3]
        o_P = self.belief.target.xyz[[self.rows[i] for i in ids]]
        return s, o_P, o_P @ cc_M_od[:3, :3].T + cc_M_od[:3, 3]

    def _velocity_law(self, m_M_oc: np.ndarray, pt_M_cc: np.ndarray, dt: float):
        """Eq. (27) along the trajectory of(t), advanced by (21)-(26), its velocity by (28)(29)."""
        st, plan = self.state, self.plan
        segments = plan.segments
        seg = segments[min(st.segment, len(segments) - 1)]
        frame = seg.frame or self.task.frame
        moving = st.segment < len(segments)
        V = np.array(seg.velocity_mm_s) / 1e3 if moving else np.zeros(3)
        W = np.radians(seg.rotation_deg_s) if moving else np.zeros(3)
        st.ci_M_of = control.advance_trajectory(frame, st.ci_M_of, plan.ci_R_m, V, W, dt)  # (21)-(26)
        m_M_of = self.m_M_pt @ plan.pt_M_ci @ st.ci_M_of  # eq. (18)
        twist_f = control.velocity_in_reference(
            frame, np.concatenate([V, W]), (self.m_M_pt @ pt_M_cc)[:3, :3], m_M_of[:3, :3]
        )  # (28)(29)
        e = control.feature_error(m_M_oc, m_M_of)
        ff = twist_f if self.feedforward else np.zeros(6)
        twist = control.velocity_law(m_M_oc, m_M_of, self.gain(math.sqrt(e @ e)), ff, e)  # (27)
        st.segment_time += dt
        if moving and st.segment_time >= seg.duration_s - 1e-9:
            st.segment, st.segment_time = st.segment + 1, 0.0
        return e, twist, m_M_of

    def _finished(self, e_mm: float, e_deg: float) -> str | None:
        """Position control: the error, averaged over the last iterations (so judged against the
        noise), under the thresholds reaches the goal, then the next; velocity: the trajectory over."""
        st, c = self.state, self.convergence
        if st.following:
            return DONE if st.segment >= len(self.plan.segments) and st.segment_time >= 0.5 else None
        st.recent.append((e_mm, e_deg))
        if len(st.recent) > c.iterations:
            st.recent.popleft()
        mean_mm, mean_deg = (sum(r[k] for r in st.recent) / len(st.recent) for k in (0, 1))
        if len(st.recent) == c.iterations and mean_mm < c.translation_mm and mean_deg < c.rotation_deg:
            if st.goal + 1 < len(self.plan.goals):
                st.goal, st.recent, st.poses = st.goal + 1, deque(), deque()
                return None
            if self.plan.segments:  # then velocity control, from the goal reached: of(0) = its pose
                st.following, st.ci_M_of = True, self.plan.ci_goals[-1]
                return None
            return CONVERGED
        return None

    def _stop(self, status: str) -> Command:
        st = self.state
        st.status = status
        n = self.belief.robot.nq
        nan6 = np.full(6, np.nan)
        return Command(np.zeros(n), np.zeros(2), nan6, nan6, st.q_hat, st.status, True)

    # -----------------------------------------------------------------------------------------
    # The head, section 2.6

    def head_rates(
        self, m: Measurement, pt_M_cc: np.ndarray, law: control.CentringLaw, centre: np.ndarray | None = None
    ) -> np.ndarray:
        """Pan and tilt rates that centre the dots' centre of gravity (``centre``, in pixels, when the
        caller has it), eqs. (32)-(34), through the believed head model (pt_M_cc: the camera at the
        measured angles)."""
        head = self.belief.rig.pantilt
        centre = m.uv.sum(axis=0) / len(m.uv) if centre is None else centre  # their mean
        X, Y = pixel_to_normalized(self.belief.camera, centre)[0]
        omega = law(X, Y)
        pan = head.angles(m.pan, m.tilt)[0]
        return kernels.head_rates(
            omega, pt_M_cc, pan, head.pan_axis, head.pan_M_tilt, head.tilt_axis, *head.scale
        )

    def centring_rates(self, m: Measurement, tolerance_px: float = 0.2) -> np.ndarray | None:
        """The rates that bring the target to the image centre with the arm still, as an operator
        centres the head before learning or starting; None once centred (or with nothing seen)."""
        cam = self.belief.camera
        if not len(m.uv):
            return None
        centre = m.uv.sum(axis=0) / len(m.uv)
        du, dv = centre[0] - cam.u0, centre[1] - cam.v0
        if math.sqrt(du * du + dv * dv) < tolerance_px:
            return None
        return self.head_rates(m, self.belief.rig.pantilt.pt_M_c(m.pan, m.tilt), self.settling, centre)
