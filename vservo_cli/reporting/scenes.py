"""What the figures of the image show, computed apart from their drawing: the frames of an image-level
run of Figs. 3-4 with each one's tracked pose and desired position, Fig. 5's desired positions under
calibration errors, and the peg-in-hole run of Fig. 8, judged."""

from dataclasses import dataclass

import numpy as np

from vservo_cli.control.messages import Measurement
from vservo_cli.core.camera import Camera, project, with_error
from vservo_cli.core.target import Target, visible
from vservo_cli.experiment.loop import LoopResult, centre_head, run
from vservo_cli.experiment.peg import Insertion, insertion
from vservo_cli.experiment.scenario import Scenario, build, load_scenario, servo_of
from vservo_cli.sim.render import RenderOptions, render
from vservo_cli.sim.world import World
from vservo_cli.vision.pose import estimate_pose

FIG3_SCENARIO = "paper-fig6"  # a camera-frame displacement with the head turning, as in Fig. 3
FIG5_ERRORS = (-0.4, 0.0, 0.4)
FIG5_DISPLACEMENT_M = -0.5  # along the optical axis: the paper's -500 mm


def desired_dots(cam: Camera, target: Target, c_M_o: np.ndarray) -> dict[int, np.ndarray]:
    """The target's dots that face the camera, projected at pose c_M_o, by id."""
    rows = np.flatnonzero(visible(target, c_M_o))
    uv = project(cam, target.xyz[rows] @ c_M_o[:3, :3].T + c_M_o[:3, 3])
    return dict(zip(np.array(target.ids)[rows].tolist(), uv, strict=True))


@dataclass(frozen=True)
class View:
    """One frame as Figs. 3-4 show it: the image, the dots the tracker measured, the target's pose
    from them (None where it cannot be computed) and, where asked, the desired position's dots."""

    image: np.ndarray
    uv: np.ndarray
    c_M_o: np.ndarray | None
    desired: dict[int, np.ndarray] | None
    ids: list[int]


def view(frame: tuple[np.ndarray, Measurement], c_M_od, cam: Camera, target: Target) -> View:
    """A frame (its image and measurement) with its tracked pose and, unless ``c_M_od`` is None, the
    desired position's dots projected through the believed camera and target."""
    image, m = frame
    ids = np.array(target.ids)
    rows = [int(np.flatnonzero(ids == i)[0]) for i in m.ids]
    pose = estimate_pose(target.xyz[rows], m.uv, cam)
    desired = desired_dots(cam, target, c_M_od) if c_M_od is not None else None
    return View(image, m.uv, pose.c_M_o, desired, m.ids.tolist())


@dataclass(frozen=True)
class Fig3Run:
    """Figs. 3-4's run through the image pipeline: how it ended, the frames shown and how far (px) the
    desired position's centre moved in the image as the head turned."""

    scenario: str
    status: str
    iterations: int
    camera: Camera
    shown: list[tuple[str, View]]  # Fig. 3's frames, titled
    initial: tuple[View, View, View]  # Fig. 4's (a), (b) and (c)
    last: int  # the iteration of Fig. 4 (c)
    moved_px: float


def fig3_run(scenario: str = FIG3_SCENARIO) -> Fig3Run:
    """Run ``scenario`` through the image pipeline, recording its frames: four of them for Fig. 3, and
    for Fig. 4 the initial position, the desired position without the head's control (as the first
    frame shows it) and with it (moved as the head turned)."""
    sc = load_scenario(scenario)
    belief = build(sc).believed
    cam, target = belief.camera, belief.target
    frames = {}
    r = run(
        sc, images=True, recorder=lambda k, t, world: frames.__setitem__(k, (world.image, world.delivered))
    )
    n = len(r.views)
    if n == 0:
        return Fig3Run(scenario, r.status, 0, cam, [], (), 0, float("nan"))
    picks = sorted({0, n // 3, 2 * n // 3, n - 1})
    shown = [(f"iteration {k} (t = {r.series.t[k]:.1f} s)", view(frames[k], r.views[k], cam, target)) for k in picks]
    initial = (
        view(frames[0], None, cam, target),
        view(frames[0], r.views[0], cam, target),
        view(frames[n - 1], r.views[n - 1], cam, target),
    )

    def centre(c_M_od) -> np.ndarray:
        return project(cam, c_M_od[:3, 3])[0]

    moved = float(np.linalg.norm(centre(r.views[-1]) - centre(r.views[0])))
    return Fig3Run(scenario, r.status, n, cam, shown, initial, n - 1, moved)


def fig5_desired(sc, errors=FIG5_ERRORS) -> tuple[np.ndarray, Target, list[tuple[float, Camera, np.ndarray]]]:
    """The scenario's first frame (rendered, the head centred), the believed target and, per
    calibration error E, the camera believed with E and the desired pose of a -500 mm move along
    its optical axis, planned from the pose that camera computes from the dots."""
    setup = build(sc)
    world = World(setup.true)
    centre_head(world, servo_of(sc, setup.believed), sc.dt)
    image = render(world.target, world.camera, world.c_M_o(), RenderOptions(texture=20.0)).image
    m = world.project(0.0, noise=False)
    target = setup.believed.target
    rows = [int(np.flatnonzero(np.array(target.ids) == i)[0]) for i in m.ids]
    out = []
    for e in errors:
        cam = with_error(setup.believed.camera, e)
        c_M_o = estimate_pose(target.xyz[rows], m.uv, cam).c_M_o
        move = np.eye(4)
        move[2, 3] = FIG5_DISPLACEMENT_M
        out.append((e, cam, move @ c_M_o))
    return image, target, out


def fig5_shifts(target: Target, cases) -> list[tuple[float, float]]:
    """(E, the desired dots' mean distance in px from those of E = 0) for each of `fig5_desired`'s
    cases."""
    dots = {e: desired_dots(cam, target, c_M_od) for e, cam, c_M_od in cases}
    base = dots[0.0]
    return [
        (e, float(np.mean([np.linalg.norm(d[i] - base[i]) for i in d if i in base]))) for e, d in dots.items()
    ]


def insertion_run(scenario: str = "paper-peg-in-hole", images: bool = True) -> tuple[Scenario, LoopResult, Insertion]:
    """Section 3.3's run, through the image pipeline unless ``images`` is false, and its insertion
    judged truly at every iteration."""
    sc = load_scenario(scenario)
    r = run(sc, images=images)
    return sc, r, insertion(sc, r)
