"""THE SIMULATOR: the true camera, rig, head, arm and plant, and how the camera sees the target.

The world holds the truth of a scenario (`sim.truth.Truth`) and nothing the controller believes.
It measures — the dots projected through the true camera with what the real tracker adds to them
(`ProjectedDots`), or rendered and followed by the real tracker (`TrackedImages`) — and applies the
controller's commands to the plant. Only the recorder and the judge read its truth.
"""

import copy
from collections import deque
from dataclasses import replace

import numpy as np

from vservo_cli import kernels
from vservo_cli.control.messages import Command, Measurement
from vservo_cli.core.camera import Camera, project
from vservo_cli.core.geometry import inverse
from vservo_cli.core.names import JOINT_LIMIT
from vservo_cli.core.target import Target, visible
from vservo_cli.robot.model import fk
from vservo_cli.sim import centroid_noise
from vservo_cli.sim.plant import ArmPlant, HeadPlant
from vservo_cli.sim.render import RenderOptions, render
from vservo_cli.sim.truth import Truth
from vservo_cli.sim.water import Water
from vservo_cli.vision.tags import TagTracker
from vservo_cli.vision.tracking import MEASURED, DotTracker

EDGE_ON_COS = 0.25  # a dot seen more nearly edge-on than this is not measured
MARGIN_PX = 3.0  # nor one this close to the image border
MISTAKEN_PX = 2.0  # a feature measured farther than this from its true image is another thing's
SHAPE_PX = 1.0  # ProjectedDots computes the dots' ellipses again once one has moved this far,
SHAPE_RAD = 0.01  # or the target has turned this far (an element of c_R_o) since


class ProjectedDots:
    """The tracker idealised: each visible dot's projection, with what the real tracker adds to it.

    ``feature_noise`` ``model`` (the default): what the tracker makes of a dot rendered with image
    noise ``noise_px`` (the scenario's pixel_noise, `TrackedImages`' level), drawn from the model
    fitted on rendered frames (`sim.centroid_noise`): the centroid of the dot's ellipse, the
    rendering's error about it (as measured at 0.3, whatever the noise: it does not grow with it;
    correlated along the dot's path) and the image noise's (in proportion to ``noise_px``); a tag's
    corners, which it was not fitted on, get i.i.d. Gaussian noise of σ ``noise_px``. ``gaussian``:
    every point i.i.d. Gaussian noise of σ ``noise_px``, as before the model. Either way ``noise_px``
    0 is the projections themselves, and the draws come from one stream seeded by ``seed``.
    """

    def __init__(self, noise_px: float, seed: int, feature_noise: str = "model"):
        self.noise_px, self.rng, self.feature_noise = noise_px, np.random.default_rng(seed), feature_noise
        self.image = None
        self.state: np.ndarray | None = None  # per target row: where last seen, its error's state, its ellipse
        self.shape: np.ndarray | None = None  # whether the ellipses were computed, and c_R_o then

    def __call__(
        self, world: "World", c_M_o: np.ndarray, noise: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """The target's rows seen and their pixels."""
        rows, uv = seen(world.camera, world.target, c_M_o)
        sigma = self.noise_px if noise else 0.0
        target = world.target
        dots = len(rows) and (target.n_dots == len(target.ids) or np.any(rows < target.n_dots))
        if self.feature_noise == "model" and sigma and dots:
            return rows, uv + self._tracked(world.camera, target, c_M_o, rows, uv)
        return rows, uv + (self.rng.normal(0.0, sigma, (len(rows), 2)) if sigma else 0.0)

    def _tracked(self, cam: Camera, target: Target, c_M_o: np.ndarray, rows: np.ndarray, uv: np.ndarray) -> np.ndarray:
        """What the tracker adds to the projections ``uv`` of ``rows``, by the model (`kernels.dot_noise`,
        its state carried on; the dots' ellipses computed again once one has moved SHAPE_PX or the target
        has turned SHAPE_RAD: a dot's ellipse changes over tens of pixels and degrees); a tag's corners:
        Gaussian."""
        if self.state is None:
            self.state, self.shape = np.zeros((len(target.ids), kernels.STATE_COLUMNS)), np.zeros(kernels.SHAPE_SIZE)
            self.state[:, :2] = np.nan  # never seen
        draws = self.rng.standard_normal((4, len(rows)))
        all_dots = target.n_dots == len(target.ids)
        dots = slice(None) if all_dots else rows < target.n_dots
        added = kernels.dot_noise(
            centroid_noise.load().kernel_parameters, cam.px, cam.py, self.noise_px, target.discs,
            np.ascontiguousarray(c_M_o), rows[dots].astype(float), np.ascontiguousarray(uv[dots]),
            np.ascontiguousarray(draws[:, dots]), self.state, self.shape, SHAPE_PX, SHAPE_RAD,
        )  # fmt: skip
        if all_dots:
            return added
        out = self.noise_px * draws[:2].T  # a tag's corners
        out[dots] = added
        return out

    def fresh(self) -> "ProjectedDots":
        """The observer of a separate view (the image to reach, learnt elsewhere in time): its noise
        stream the same one going on, its dots' rendering errors their own."""
        other = copy.copy(self)
        other.state = other.shape = None
        return other


def seen(cam: Camera, target: Target, c_M_o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of the dots the camera sees (facing it, within the image) and their projections,
    refracted through the camera's housing when it has one."""
    if cam.housing is None:
        return kernels.seen(cam, target.xyz, target.normal, c_M_o, MARGIN_PX, EDGE_ON_COS)
    c_P = target.xyz @ c_M_o[:3, :3].T + c_M_o[:3, 3]
    return kernels.seen_of(cam, c_P, target.normal @ c_M_o[:3, :3].T, project(cam, c_P), MARGIN_PX, EDGE_ON_COS)


class TrackedImages:
    """Each frame rendered with the true camera and followed by the real, model-based tracker
    (which believes ``tracker_camera``), started from the first frame's dots as an operator clicks."""

    def __init__(self, target: Target, tracker_camera: Camera, pixel_noise: float, seed: int, water: Water | None = None):
        self.tracker = TagTracker(target) if target.tags else DotTracker(target, tracker_camera)
        noise = 2.0 * pixel_noise / 0.3 if pixel_noise else 0.0
        self.options = RenderOptions(noise=noise, texture=20.0, texture_seed=seed, water=water)
        self.seed, self.frames, self.shot = seed, 0, None  # the last frame rendered, with its truth
        self.missed = 0  # frames where the tracker measured fewer features than the camera saw
        self.mistaken = 0  # features measured farther than MISTAKEN_PX from where they truly are
        self.args = (target, tracker_camera, pixel_noise, seed, water)

    @property
    def image(self) -> np.ndarray | None:
        return None if self.shot is None else self.shot.image

    def fresh(self) -> "TrackedImages":
        """The observer of a separate view (the image to reach, learnt elsewhere in time): a tracker
        started afresh on its frame, as an operator clicks the dots there; the same scene, its
        frames' noise drawn apart."""
        other = TrackedImages(*self.args)
        other.frames = 1_000_000
        return other

    def __call__(self, world: "World", c_M_o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:

        shot = render(world.target, world.camera, c_M_o, replace(self.options, seed=self.seed + self.frames, frame=self.frames))
        self.frames += 1
        self.shot = shot
        in_view = shot.visible & visible(world.target, c_M_o, EDGE_ON_COS)
        if not world.target.tags and not self.tracker.dots:
            self.tracker.start(shot.image, np.flatnonzero(in_view), shot.centroids[in_view])
        uv, _, status = self.tracker.step(shot.image)
        rows = np.array([r for r, st in enumerate(status) if st in MEASURED], dtype=int)
        measured = np.zeros(len(in_view), dtype=bool)
        measured[rows] = True
        self.missed += bool(np.any(in_view & ~measured))
        off = np.hypot(*(uv[rows] - shot.centroids[rows]).T)
        self.mistaken += int(np.sum(~(off <= MISTAKEN_PX)))  # NaN: measured where no dot is seen
        return rows, uv[rows]


class World:
    """The arm on its plant, the head, the camera and the target, as they truly are."""

    def __init__(self, truth: Truth, observer=None, instrumented: bool = False):
        """``observer`` measures the dots (default: projected with the truth's pixel noise);
        ``instrumented`` puts the arm's q in every measurement (the paper's "measured q")."""
        self.truth, self.camera, self.target, self.rig = truth, truth.camera, truth.target, truth.rig
        self.robot = truth.robot
        self.ids = np.array(self.target.ids, dtype=int)
        self.projected = ProjectedDots(truth.pixel_noise, truth.seed, truth.feature_noise)
        self.observer = observer or self.projected
        self.instrumented = instrumented
        self.arm = ArmPlant(
            truth.q0,
            self.robot.lower,
            self.robot.upper,
            truth.plant,
            truth.seed,
            truth.plant_gains,
        )
        self.states: deque[tuple[float, np.ndarray, float, float]] = deque()  # (t, q, pan, tilt) kept for the latency
        self.delivered: Measurement | None = None  # the last measurement the controller got
        self.head = HeadPlant(*truth.pantilt0)
        self._arm_pose: tuple = (None, None)  # q's bytes and m_M_e at it

    @property
    def image(self) -> np.ndarray | None:
        """The last rendered frame (None when the dots are projected)."""
        return self.observer.image

    def arm_pose(self) -> np.ndarray:
        """m_M_e of the arm now, truly (not to be changed: it is kept while q stays the same, as the
        measurement, the log and the centring of the head ask for it again)."""
        key = self.arm.q.tobytes()
        if key != self._arm_pose[0]:
            self._arm_pose = (key, fk(self.robot, self.arm.q))
        return self._arm_pose[1]

    def c_M_o(self) -> np.ndarray:
        """The target in the camera frame now: cc_M_oc, the truth."""
        return self._c_M_o(self.arm_pose(), self.head.pan, self.head.tilt)

    def _c_M_o(self, m_M_e: np.ndarray, pan: float, tilt: float) -> np.ndarray:
        pt_M_c = self.rig.pantilt.pt_M_c(pan, tilt)
        return inverse(pt_M_c) @ self.rig.pt_M_m @ m_M_e @ self.rig.e_M_o

    def seen_rows(self) -> np.ndarray:
        """The rows of the target's dots the camera truly sees now."""
        return seen(self.camera, self.target, self.c_M_o())[0]

    def measure(self, t: float) -> Measurement:
        """What the controller gets at time t: the scene as it was at t − latency, in continuous
        time — the arm's q and the head's angles interpolated between the plant's steps, which
        integrate constant rates over each period — seen through the observer, with the head's
        odometry of that instant and that instant as its stamp (before the start: the first state)."""
        q, pan, tilt = self.arm.q.copy(), self.head.pan, self.head.tilt
        self.states.append((t, q, pan, tilt))
        at = max(t - self.truth.latency, self.states[0][0])
        while len(self.states) > 1 and self.states[1][0] <= at:
            self.states.popleft()
        if len(self.states) > 1 and at > self.states[0][0]:  # between two steps
            (t0, q0, pan0, tilt0), (t1, q1, pan1, tilt1) = self.states[0], self.states[1]
            w = (at - t0) / (t1 - t0)
            q, pan, tilt = q0 + w * (q1 - q0), pan0 + w * (pan1 - pan0), tilt0 + w * (tilt1 - tilt0)
        elif at < t:  # exactly at an earlier step
            _, q, pan, tilt = self.states[0]
        m_M_e = self.arm_pose() if at == t else fk(self.robot, q)
        self.delivered = self._measurement(at, *self.observer(self, self._c_M_o(m_M_e, pan, tilt)), q, pan, tilt)
        return self.delivered

    def snapshot(self, t: float) -> Measurement:
        """One view of now through a fresh observer, no latency: the learning step's."""
        return self._measurement(t, *self.observer.fresh()(self, self.c_M_o()))

    def project(self, t: float, noise: bool = True) -> Measurement:
        """The dots projected (noise-free with ``noise=False``): the operator's view when centring
        the head and learning an image, whatever the observer."""
        return self._measurement(t, *self.projected(self, self.c_M_o(), noise))

    def _measurement(self, t: float, rows: np.ndarray, uv: np.ndarray, q: np.ndarray | None = None,
                     pan: float | None = None, tilt: float | None = None) -> Measurement:  # fmt: skip
        """The dots seen, with the head's odometry and (instrumented) the arm's q of the instant
        they were seen: now unless given."""
        q = self.arm.q if q is None else q
        pan, tilt = (self.head.pan, self.head.tilt) if pan is None else (pan, tilt)
        return Measurement(t, self.ids[rows], uv, pan, tilt, q.copy() if self.instrumented else None)

    def place(self, q: np.ndarray, pan: float, tilt: float) -> None:
        """Put the arm and the head somewhere at once (the learning step happens elsewhere in time)."""
        self.arm.q = np.asarray(q, dtype=float).copy()
        self.head.pan, self.head.tilt = pan, tilt

    def apply(self, cmd: Command, dt: float) -> str | None:
        """Send a command for one period; ``joint-limit`` when a joint ran into its stop."""
        self.arm.step(cmd.qdot, dt)
        self.head.step(cmd.head_rates, dt)
        return JOINT_LIMIT if self.arm.at_limit.any() else None
