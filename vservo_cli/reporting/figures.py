"""The paper's figures of the image: Figs. 3-4 (a run's frames, the tracked dots, the target frame and
the desired position as the head turns), Fig. 5 (where the desired position projects under a
calibration error), and the peg-in-hole's insertion (section 3.3, Fig. 8) judged by its clearance.

What is drawn is what the controller has: the dots the tracker measured, the pose it computes from
them and its desired position cc_M_od (eq. (10)) projected through the believed camera and target;
the image is the world's rendered frame.
"""

from pathlib import Path

import numpy as np

from vservo_cli.core.camera import Camera, project, with_error
from vservo_cli.core.target import Target, visible
from vservo_cli.reporting.report import _figure, _save
from vservo_cli.vision.pose import estimate_pose

FIG3_SCENARIO = "paper-fig6"  # a camera-frame displacement with the head turning, as in Fig. 3
FIG5_ERRORS = (-0.4, 0.0, 0.4)
FIG5_DISPLACEMENT_M = -0.5  # along the optical axis: the paper's -500 mm


def _draw_dots(a, cam: Camera, target: Target, c_M_o: np.ndarray, style: str, label: str):
    """The target's dots that face the camera, projected at pose c_M_o; returns them by id."""
    rows = np.flatnonzero(visible(target, c_M_o))
    uv = project(cam, target.xyz[rows] @ c_M_o[:3, :3].T + c_M_o[:3, 3])
    a.plot(uv[:, 0], uv[:, 1], style, color="red", ms=7, mew=1.5, label=label)
    return dict(zip(np.array(target.ids)[rows].tolist(), uv, strict=True))


def _draw_frame(a, cam: Camera, c_M_o: np.ndarray, length: float = 0.04) -> None:
    """The target frame's axes (x red, y green, z blue) at pose c_M_o."""
    ends = project(cam, c_M_o[:3, 3] + np.vstack([np.zeros(3), length * c_M_o[:3, :3].T]))
    for i, colour in enumerate(("red", "lime", "deepskyblue")):
        a.plot(*np.array([ends[0], ends[1 + i]]).T, "-", color=colour, lw=2)


def _panel(a, image: np.ndarray, cam: Camera, title: str) -> None:
    a.imshow(image, cmap="gray", vmin=0, vmax=255)
    a.plot([0, cam.width, cam.width, 0, 0], [0, 0, cam.height, cam.height, 0], "k-", lw=0.8)
    a.set_title(title, fontsize=9)
    a.set_xticks([])
    a.set_yticks([])


def _zoom(a, cam: Camera, points: list[np.ndarray], margin: float = 60.0) -> None:
    """Frame the drawn points (the desired position may lie outside the image), within 25 % of the
    image's size beyond its borders."""
    p = np.vstack([q for q in points if len(q)])
    lo = np.maximum(p.min(axis=0) - margin, [-0.25 * cam.width, -0.25 * cam.height])
    hi = np.minimum(p.max(axis=0) + margin, [1.25 * cam.width, 1.25 * cam.height])
    side = max(hi - lo) / 2  # square, so that the views compare
    mid = (lo + hi) / 2
    a.set_xlim(mid[0] - side, mid[0] + side)
    a.set_ylim(mid[1] + side, mid[1] - side)


def _view(a, frame, view, cam: Camera, target: Target, title: str, desired: bool = True):
    """One frame: the tracked dots (green), the target frame from their pose, and the desired
    position (red +) with the links from each dot to where it should be (green lines). Returns the
    pixels drawn."""
    image, m = frame
    _panel(a, image, cam, title)
    ids = np.array(target.ids)
    rows = [int(np.flatnonzero(ids == i)[0]) for i in m.ids]
    a.plot(m.uv[:, 0], m.uv[:, 1], "o", color="lime", ms=7, fillstyle="none", mew=1.5, label="tracked dots")
    pose = estimate_pose(target.xyz[rows], m.uv, cam)
    if pose.c_M_o is not None:
        _draw_frame(a, cam, pose.c_M_o)
    drawn = [m.uv]
    if desired and view is not None:
        want = _draw_dots(a, cam, target, view, "+", "desired position")
        drawn += [np.array(list(want.values())).reshape(-1, 2)]
        for i, uv in zip(m.ids.tolist(), m.uv, strict=True):
            if i in want:
                a.plot([uv[0], want[i][0]], [uv[1], want[i][1]], "-", color="lime", lw=0.8)
    return drawn


def plot_fig3_4(folder: Path, scenario: str = FIG3_SCENARIO) -> dict:
    """Run ``scenario`` through the image pipeline and draw Fig. 3 (four frames of the run) as
    fig3.png and Fig. 4 (the initial position; the desired position without the head's control, as
    the first frame shows it; and with it, moved as the head turned) as fig4.png. Returns the run's
    status, iterations and how far (px) the desired position's centre moved in the image."""
    from vservo_cli.experiment.loop import run
    from vservo_cli.experiment.scenario import build, load_scenario

    sc = load_scenario(scenario)
    belief = build(sc).believed
    cam, target = belief.camera, belief.target
    frames = {}
    r = run(
        sc, images=True, recorder=lambda k, t, world: frames.__setitem__(k, (world.image, world.delivered))
    )
    n = len(r.views)
    if n == 0:
        return {"status": r.status, "iterations": 0, "moved_px": float("nan")}
    picks = sorted({0, n // 3, 2 * n // 3, n - 1})
    plt, fig, ax = _figure(1, len(picks), (4.2 * len(picks), 4.2))
    drawn = []
    for a, k in zip(ax, picks, strict=True):
        drawn += _view(a, frames[k], r.views[k], cam, target, f"iteration {k} (t = {r.series.t[k]:.1f} s)")
    for a in ax:
        _zoom(a, cam, drawn)
    ax[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Fig. 3 — {scenario}: tracking, and the manipulator and the head controlled", fontsize=10)
    _save(plt, fig, Path(folder) / "fig3.png")

    plt, fig, ax = _figure(1, 3, (12.6, 3.8))
    _view(ax[0], frames[0], None, cam, target, "(a) initial position", desired=False)
    _view(ax[1], frames[0], r.views[0], cam, target, "(b) desired position, no pan/tilt control")
    _view(
        ax[2],
        frames[n - 1],
        r.views[n - 1],
        cam,
        target,
        f"(c) desired position with pan/tilt control (it. {n - 1})",
    )
    ax[1].legend(fontsize=7, loc="lower left")
    fig.suptitle("Fig. 4 — the head's control moves the desired position in the image", fontsize=10)
    _save(plt, fig, Path(folder) / "fig4.png")

    def centre(view) -> np.ndarray:
        return project(cam, view[:3, 3])[0]

    return {
        "status": r.status,
        "iterations": n,
        "moved_px": float(np.linalg.norm(centre(r.views[-1]) - centre(r.views[0]))),
    }


def fig5_desired(sc, errors=FIG5_ERRORS) -> tuple[np.ndarray, Target, list[tuple[float, Camera, np.ndarray]]]:
    """The scenario's first frame (rendered, the head centred), the believed target and, per
    calibration error E, the camera believed with E and the desired pose of a -500 mm move along
    its optical axis, planned from the pose that camera computes from the dots."""
    from vservo_cli.control.servo import Servo
    from vservo_cli.experiment.loop import centre_head
    from vservo_cli.experiment.scenario import build
    from vservo_cli.sim.render import RenderOptions, render
    from vservo_cli.sim.world import World

    setup = build(sc)
    world = World(setup.true)
    centre_head(world, Servo.from_scenario(sc, setup.believed), sc.dt)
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


def plot_fig5(folder: Path, scenario: str = FIG3_SCENARIO) -> list[tuple[float, float]]:
    """Fig. 5 as fig5.png: the desired position of a -500 mm move along the optical axis, drawn on
    the first frame, for each calibration error of FIG5_ERRORS. Returns (E, the desired dots' mean
    distance in px from those of E = 0)."""
    from vservo_cli.experiment.scenario import load_scenario

    image, target, cases = fig5_desired(load_scenario(scenario))
    plt, fig, ax = _figure(1, len(cases), (4.2 * len(cases), 3.6))
    dots = {}
    for a, (e, cam, c_M_od) in zip(ax, cases, strict=True):
        _panel(a, image, cam, f"calibration {100 * e:+.0f} %")
        dots[e] = _draw_dots(a, cam, target, c_M_od, "+", "desired position")
        a.set_xlim(-0.25 * cam.width, 1.25 * cam.width)
        a.set_ylim(1.25 * cam.height, -0.25 * cam.height)
    ax[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(
        "Fig. 5 — calibration errors move the desired position (-500 mm along the optical axis)", fontsize=10
    )
    _save(plt, fig, Path(folder) / "fig5.png")
    base = dots[0.0]
    return [
        (e, float(np.mean([np.linalg.norm(d[i] - base[i]) for i in d if i in base]))) for e, d in dots.items()
    ]


def plot_insertion(folder: Path, scenario: str = "paper-peg-in-hole", images: bool = True):
    """Section 3.3 (Fig. 8), through the image pipeline unless ``images`` is false, as insertion.png:
    over the run, how far the peg's rim is over the post, and the radial clearance its wall uses,
    against the clearance. Returns the run's status and its `loop.Insertion`."""
    from vservo_cli.experiment.loop import insertion, run
    from vservo_cli.experiment.scenario import load_scenario

    sc = load_scenario(scenario)
    r = run(sc, images=images)
    judged = insertion(sc, r)
    depth, used = judged.profile
    t = np.array(r.series.t)
    plt, fig, ax = _figure(1, 2, (11, 4))
    ax[0].plot(t, depth)
    ax[0].axhline(sc.peg.depth_mm, color="k", ls="--", lw=1, label=f"required depth ({sc.peg.depth_mm:g} mm)")
    ax[0].set(xlabel="time (s)", ylabel="mm", title="peg's rim below the post's top")
    ax[1].plot(t, used)
    ax[1].axhline(
        judged.clearance_mm, color="r", ls="--", lw=1, label=f"clearance ({judged.clearance_mm:g} mm)"
    )
    ax[1].set(xlabel="time (s)", ylabel="mm", title="radial clearance used (axis offset + depth · sin tilt)")
    ax[1].set_ylim(0, max(3 * judged.clearance_mm, 1.0))
    for a in ax:
        if r.velocity_from is not None:
            a.axvline(t[r.velocity_from], color="grey", lw=1, label="insertion starts (velocity control)")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    how = "through the image pipeline" if images else "feature level"
    fig.suptitle(f"{scenario} {how}: {'inserted' if judged.inserted else 'not inserted'}", fontsize=10)
    _save(plt, fig, Path(folder) / "insertion.png")
    return r.status, judged
