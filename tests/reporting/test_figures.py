"""The paper's figures of the image (Figs. 3-5) and of Fig. 6's camera-frame displacement: what they
draw checked against the geometry, not only that they are drawn."""

import numpy as np
import pytest

from vservo_cli.core.camera import project
from vservo_cli.core.geometry import inverse
from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import build, load_scenario
from vservo_cli.reporting.figures import plot_fig3_4, plot_fig5
from vservo_cli.reporting.scenes import FIG5_DISPLACEMENT_M, fig3_run, fig5_desired, fig5_shifts


def test_fig6_reaches_its_camera_frame_displacement():
    """paper-fig6, (50, 50, -300) mm and (20, 15, -30)° in the initial camera frame with the head
    turning, converges; what the odometry measures is within 10 mm and 1° of it on every axis (the
    scenario's rig errors and the head's model errors are what is left)."""
    r = run(load_scenario("paper-fig6"))
    assert r.status == "converged"
    np.testing.assert_allclose(r.desired, [50, 50, -300, 20, 15, -30], atol=1e-9)
    d = np.abs(np.array(r.achieved) - r.desired)
    assert d[:3].max() < 10 and d[3:].max() < 1, d


def test_the_desired_position_moves_in_the_image_only_when_the_head_turns():
    """Eq. (10): with the head fixed the goal as the current camera sees it stays where the first
    frame puts it; with the head's control it moves, and at the end the dots are on it (within what
    the convergence threshold of 3 mm allows at 1 m: a few pixels)."""
    sc = load_scenario("paper-fig6")
    belief = build(sc).believed
    cam, target = belief.camera, belief.target

    def centre(view):
        return project(cam, view[:3, 3])[0]

    fixed = run(load_scenario("paper-fig6", ["pantilt_control=false"]))
    assert max(np.abs(v - fixed.views[0]).max() for v in fixed.views) < 1e-12
    turning = run(sc)
    assert np.linalg.norm(centre(turning.views[-1]) - centre(turning.views[0])) > 20
    last = turning.views[-1]
    want = project(cam, target.xyz @ last[:3, :3].T + last[:3, 3])
    pan, tilt = turning.series.pan[-1], turning.series.tilt[-1]
    true = build(sc).true
    c_M_o = inverse(true.rig.pantilt.pt_M_c(pan, tilt)) @ true.rig.pt_M_m @ turning.trajectory[-1]
    seen = project(true.camera, true.target.xyz @ c_M_o[:3, :3].T + c_M_o[:3, 3])
    assert np.median(np.linalg.norm(seen - want, axis=1)) < 8


@pytest.mark.slow
def test_fig5_a_wrong_focal_scales_the_planned_depth(tmp_path):
    """Fig. 5: with the believed camera right (the paper scenarios' camera is believed without
    error), the desired position of a -500 mm move along the optical axis is the true target moved
    500 mm nearer (to 1e-6); a focal believed (1 + E) times too long puts the target about (1 + E)
    times too far (within 5 %: the principal point, scaled too, turns the line of sight), and the
    desired position moves by tens of pixels."""
    sc = load_scenario("paper-fig6")
    image, target, cases = fig5_desired(sc)
    by = {e: (cam, c_M_od) for e, cam, c_M_od in cases}
    c_M_od0 = by[0.0][1]
    setup = build(sc)
    from vservo_cli.experiment.loop import centre_head
    from vservo_cli.experiment.scenario import servo_of
    from vservo_cli.sim.world import World

    world = World(setup.true)
    centre_head(world, servo_of(sc, setup.believed), sc.dt)
    true = world.c_M_o()
    move = np.eye(4)
    move[2, 3] = FIG5_DISPLACEMENT_M
    np.testing.assert_allclose(c_M_od0, move @ true, atol=1e-6)
    for e in (-0.4, 0.4):
        z = by[e][1][2, 3] - FIG5_DISPLACEMENT_M  # the pose before the move
        assert abs(z / true[2, 3] - (1 + e)) < 0.05 * (1 + e), (e, z, true[2, 3])
    plot_fig5(image, target, cases, tmp_path)
    shifts = dict(fig5_shifts(target, cases))
    assert shifts[0.0] == 0.0 and shifts[-0.4] > 30 and shifts[0.4] > 30
    assert (tmp_path / "fig5.png").stat().st_size > 20_000


@pytest.mark.slow
def test_figs_3_and_4_are_drawn_from_an_image_level_run(tmp_path):
    """Figs. 3-4 come from paper-fig6 run through the renderer and the tracker: it converges, the
    desired position moves as the head turns, and both plots are written."""
    out = fig3_run()
    plot_fig3_4(out, tmp_path)
    assert out.status == "converged" and out.iterations > 50 and out.moved_px > 20
    for name in ("fig3.png", "fig4.png"):
        assert (tmp_path / name).stat().st_size > 20_000


def test_a_failed_runs_plots_say_so():
    """The run of paper-table2-full at -30 % stops without an inverse-model solution: its plots'
    title says FAILED and how; a converged run's title is its name alone."""
    from vservo_cli.reporting.figures import run_title

    failed = run(load_scenario("paper-table2-full", ["camera_error=-0.3"]))
    assert run_title(failed, "full -30 %") == "full -30 % — FAILED: unreachable"
    held = run(load_scenario("paper-table2-full", ["camera_error=-0.3", "on_unreachable=hold"]))
    title = run_title(held, "held")
    assert (
        held.unreachable_iterations > 0
        and f"({held.unreachable_iterations} iterations unreachable, held)" in title
    )
    assert run_title(run(load_scenario("paper-table2-rot")), "rot") == "rot"
