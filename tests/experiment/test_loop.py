"""The closed loop on the built-in scenarios, against the paper's Tables 1-2 and Figs. 6-7."""

import dataclasses
import json

import numpy as np
import pytest

from tests.helpers import run_vservo
from vservo_cli.core.camera import project
from vservo_cli.core.geometry import homogeneous
from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import load_scenario, truth
from vservo_cli.robot.model import fk

IDEAL = [
    "pixel_noise=0",
    "plant.gain_error=0",
    "plant.noise=0",
    "plant.dead_band=0",
    "plant.lag=0",
    "rig_error.pt_M_m.t=[0,0,0]",
    "rig_error.pt_M_m.thetau=[0,0,0]",
    "rig_error.e_M_o.t=[0,0,0]",
    "rig_error.e_M_o.thetau=[0,0,0]",
    "convergence.translation_mm=0.01",
    "convergence.rotation_deg=0.001",
    "max_iterations=4000",
    "errors.head={}",
]


def achieved(name, *sets):
    r = run(load_scenario(name, list(sets)))
    assert r.converged, r.status
    return r


@pytest.mark.parametrize(
    "name", ["paper-table2-trans", "paper-table2-rot", "paper-table2-full", "paper-table1"]
)
def test_perfect_calibration_reaches_the_desired_displacement(backend, name):
    """No noise, no calibration error, an ideal plant: the achieved displacement is the desired one
    within 0.1 mm and 0.01°."""
    r = achieved(name, *IDEAL)
    np.testing.assert_allclose(r.achieved[:3], r.desired[:3], atol=0.1)
    np.testing.assert_allclose(r.achieved[3:], r.desired[3:], atol=0.01)


@pytest.mark.parametrize("error", [-0.4, 0.0, 0.4])
def test_image_to_reach_is_independent_of_focal_error(error):
    """Table 1: with the learnt image as the goal, calibration errors of ±40 % leave no bias: within
    5 mm / 1° without image noise, and within the table's worst (8 mm / 4°) with the default noise.
    At −40 % some estimates fall outside the joint ranges: those runs steer on (on_unreachable=hold)."""
    hold = ["on_unreachable=hold"] if error < -0.3 else []
    clean = achieved("paper-table1", f"camera_error={error}", "pixel_noise=0", *hold)
    assert np.abs(clean.achieved[:3] - clean.desired[:3]).max() < 5
    assert np.abs(clean.achieved[3:] - clean.desired[3:]).max() < 1
    noisy = achieved("paper-table1", f"camera_error={error}", *hold)
    assert np.abs(noisy.achieved[:3] - noisy.desired[:3]).max() < 8
    assert np.abs(noisy.achieved[3:] - noisy.desired[3:]).max() < 4


def test_an_estimate_out_of_reach_stops_the_run_unless_held():
    """At −40 % calibration error the estimated q leaves gantry6's joint ranges: by default the run
    stops there (`unreachable`, counted); with on_unreachable=hold it goes on and counts every such
    iteration, each marked in the time series."""
    stopped = run(load_scenario("paper-table1", ["camera_error=-0.4", "pixel_noise=0"]))
    assert stopped.status == "unreachable" and not stopped.converged
    assert stopped.unreachable_iterations == 1
    held = run(load_scenario("paper-table1", ["camera_error=-0.4", "pixel_noise=0", "on_unreachable=hold"]))
    assert held.converged and held.unreachable_iterations >= 1
    assert held.series.status.count("unreachable") == held.unreachable_iterations
    assert held.iterations > stopped.iterations


def test_focal_error_biases_the_translation_as_in_table2():
    """Table 2: a wrong focal length scales the 300 mm move by about 1 / (1 + E): +40 % shortest,
    −20 % longest; and estimated q does as well as measured q (within 3 mm)."""
    moves = {
        e: achieved("paper-table2-trans", f"camera_error={e}").achieved[0] for e in (-0.2, 0.0, 0.2, 0.4)
    }
    assert moves[0.4] < moves[0.2] < moves[0.0] < moves[-0.2]
    for e, tx in moves.items():
        assert tx == pytest.approx(300 / (1 + e), rel=0.05), e
    estimated = achieved("paper-table2-full").achieved
    measured = achieved("paper-table2-full", "measured_q=true").achieved
    assert np.abs(estimated[:3] - measured[:3]).max() < 3 and np.abs(estimated[3:] - measured[3:]).max() < 0.5


def rectangle_error(r) -> float:
    """Largest distance (mm) between the achieved target and the trajectory of(t) it follows."""
    sc = load_scenario("paper-velocity-rectangle")
    del sc
    achieved_ = np.array([M[:3, 3] for M in r.trajectory])
    wanted = np.array([M[:3, 3] for M in r.reference])
    offset = wanted[0] - achieved_[0]  # the believed and the true frames differ by a constant
    return float(1e3 * np.linalg.norm(achieved_ - wanted + offset, axis=1).max())


def test_velocity_control_follows_the_rectangle_and_feedforward_helps():
    """Fig. 7: the rectangle and the turn are followed with a bounded tracking error, which the
    feed-forward term of eq. (27) shrinks (compared with it off)."""
    with_ff = run(load_scenario("paper-velocity-rectangle"))
    without = run(load_scenario("paper-velocity-rectangle", ["feedforward=false"]))
    assert with_ff.status == without.status == "done"
    assert rectangle_error(with_ff) < 12
    assert rectangle_error(with_ff) < 0.5 * rectangle_error(without)


def test_the_head_keeps_the_target_centred_and_without_it_the_target_is_lost():
    """A 400 mm move downwards: the head keeps the dots' centre of gravity near the image centre; with
    pantilt_control=false the same move takes the target out of the image."""
    move = ["task.frame=reference", "task.translation_mm=[0,0,-400]", "task.rotation_deg=[0,0,0]"]
    r = achieved("paper-table2-trans", *move)
    world = truth(load_scenario("paper-table2-trans", move))
    true, cam = world.rig, world.camera
    worst = 0.0
    for pan, tilt, m_M_o in zip(r.series.pan, r.series.tilt, r.trajectory, strict=True):
        c_M_o = np.linalg.inv(true.pantilt.pt_M_c(pan, tilt)) @ true.pt_M_m @ m_M_o
        worst = max(worst, float(np.linalg.norm(project(cam, c_M_o[:3, 3])[0] - [cam.u0, cam.v0])))
    assert worst < 120
    lost = run(load_scenario("paper-table2-trans", [*move, "pantilt_control=false"]))
    assert lost.status == "target-lost"


def test_peg_in_hole_aligns_within_the_clearance_then_inserts(backend):
    """Section 3.3 as the paper does it: the learnt image of the peg (5 cm radius) held 20 mm above
    the post (4 cm) is reached by position control, then velocity control slides it 70 mm along its
    axis. Judged truly at every iteration: the approach stays above the post's top, the run ends
    done, the peg went over the post by the 50 mm asked, used less than the 10 mm of clearance and
    never cut the post; the same run with the peg tilted 15° more (about its rim) would use about
    51 mm · sin 15° ≈ 13 mm more, and the judge calls it a collision."""
    from vservo_cli.experiment.peg import insertion

    sc = load_scenario("paper-peg-in-hole")
    r = run(sc)
    judged = insertion(sc, r)
    assert r.status == "done" and r.velocity_from is not None and r.velocity_from > 50
    assert judged.profile[0][: r.velocity_from].max() < 0  # the approach: the rim above the post's top
    assert judged.inserted and judged.depth_mm >= 50 and judged.worst_mm < 5 and judged.clearance_mm == 10
    assert judged.collided_at is None and judged.status == "inserted"
    tilt = np.radians(15.0)
    turn = np.eye(4)
    turn[:3, :3] = [[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]]
    tilted = dataclasses.replace(r, trajectory=[M @ turn for M in r.trajectory])
    worse = insertion(sc, tilted)
    assert not worse.inserted and worse.worst_mm > 12 and worse.status == "collided"


def test_a_path_through_the_post_is_a_collision():
    """A peg brought in sideways 15 mm below the post's top: beside the post (axis 122 mm off) it is
    clear; the iteration its wall reaches the post (offset under 50 + 40 mm) is `collided`, although
    it ends centred over the post, deep enough."""
    from vservo_cli.experiment.peg import insertion
    from vservo_cli.experiment.scenario import build

    sc = load_scenario("paper-peg-in-hole")
    setup = build(sc)
    learnt = fk(setup.true.robot, np.array(sc.task.learn_q)) @ setup.true.rig.e_M_o
    below = (sc.peg.above_mm + 15.0) / 1e3  # along the post's -z from the learnt pose
    offsets_mm = np.linspace(122.0, 2.0, 25)
    path = [learnt @ homogeneous(np.eye(3), np.array([x / 1e3, 0.0, -below])) for x in offsets_mm]
    path += [learnt @ homogeneous(np.eye(3), np.array([0.0, 0.0, -(sc.peg.above_mm + 55.0) / 1e3]))]
    r = dataclasses.replace(run(load_scenario("paper-peg-in-hole", ["max_iterations=1"])), trajectory=path)
    judged = insertion(sc, r)
    first_cut = int(np.argmax(offsets_mm < 90.0))
    assert judged.status == "collided" and judged.collided_at == first_cut and not judged.inserted
    assert judged.depth_mm == pytest.approx(55.0)


@pytest.mark.slow
def test_images_and_feature_level_loops_agree(backend):
    """With rendered images and the real tracker the 300 mm move lands where the feature-level loop does."""
    features = achieved("paper-table2-trans").achieved
    images = run(load_scenario("paper-table2-trans"), images=True)
    assert images.converged
    assert np.abs(images.achieved[:3] - features[:3]).max() < 5
    assert np.abs(images.achieved[3:] - features[3:]).max() < 1


def test_rov_arm_scenario_converges():
    """The rov-arm6 scenario, with its hydraulic-like plant, reaches its goal within 10 mm / 2°."""
    r = achieved("rov-arm6-reach")
    assert np.abs(r.achieved[:3] - r.desired[:3]).max() < 10
    assert np.abs(r.achieved[3:] - r.desired[3:]).max() < 2


@pytest.mark.slow
def test_replay_cli_writes_the_run(tmp_path):
    """`vservo replay` writes timeseries.csv, summary.json (the odometry's reading and, beside it, the
    true final error the run's judge computes) and the Fig. 6 plot."""
    r = run_vservo(
        "replay", "paper-table2-rot", "--set", "camera_error=0.2", "--out", tmp_path / "run", "--json"
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary == json.loads(r.stdout)
    assert summary["converged"] and summary["desired"]["rz_deg"] == pytest.approx(30)
    assert abs(summary["achieved"]["rz_deg"] - 30) < 3
    assert (tmp_path / "run" / "fig6.png").stat().st_size > 10_000
    header = (tmp_path / "run" / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:8] == ["k", "t", "e0", "e1", "e2", "e3", "e4", "e5"]
    assert header[-3 - 6 :] == [*(f"qhat{i}" for i in range(6)), "pan", "tilt", "status"]
    assert summary["unreachable_iterations"] == 0
    judged = run(load_scenario("paper-table2-rot", ["camera_error=0.2"])).true_error
    assert (summary["true_error"]["error_mm"], summary["true_error"]["error_deg"]) == pytest.approx(judged, rel=1e-12)
    assert f"true error {judged[0]:.2f} mm" in run_vservo("replay", "paper-table2-rot", "--set", "camera_error=0.2",
                                                          "--out", tmp_path / "again").stderr  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize(
    "args,needle",
    [
        (["nosuch"], "nosuch: no such file, nor a built-in scenario"),
        (["paper-table1", "--set", "gains.speed=2"], "gains.speed: unknown key"),
        (["paper-table1", "--set", "pixel_noise=loud"], "pixel_noise: Input should be a valid number"),
        (["paper-table1", "--set", "camera_error"], "expected key.path=value"),
        (["bad.yaml"], "task: Input should be a valid dictionary"),
    ],
)
def test_replay_bad_scenarios(tmp_path, args, needle):
    """Bad scenarios and overrides: exit 2 and one line naming the key."""
    (tmp_path / "bad.yaml").write_text("extends: paper-table1\nname: bad\ntask: null\n")
    r = run_vservo("replay", *args, "--out", tmp_path / "o", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-table1", "paper-fig6"])
def test_the_tracker_in_the_loop_measures_what_the_camera_truly_sees(name):
    """Through the image pipeline (rendered frames, the model-based tracker): in every frame of an
    image to reach and of a camera-frame move with the head turning, each dot the controller gets
    is one the camera truly sees, however obliquely but not edge-on (the tracker judges that by its
    estimated pose: to 0.01 of its cosine's floor), within 0.3 px of the projection of its true centre."""
    from vservo_cli import kernels
    from vservo_cli.sim.world import MARGIN_PX
    from vservo_cli.vision.dots import TrackerOptions

    worst, frames = [0.0], [0]

    def check(k, t, world):
        T = world.target
        floor = TrackerOptions().min_measured_facing - 0.01
        rows, uv = kernels.seen(world.camera, T.xyz, T.normal, world.c_M_o(), MARGIN_PX, floor)
        true = dict(zip(np.array(world.target.ids)[rows].tolist(), uv, strict=True))
        m = world.delivered
        assert set(m.ids.tolist()) <= set(true), (k, sorted(set(m.ids.tolist()) - set(true)))
        worst[0] = max(
            [
                worst[0],
                *(float(np.linalg.norm(u - true[i])) for i, u in zip(m.ids.tolist(), m.uv, strict=True)),
            ]
        )
        frames[0] += 1

    r = run(load_scenario(name), images=True, recorder=check)
    assert r.converged and frames[0] == r.iterations > 100
    assert worst[0] < 0.3, worst[0]


def test_the_true_displacement_is_the_odometry_s_without_the_believed_e_M_o():
    """Table 2's 300 mm move (feature level): the odometry reads it through the believed e_M_o (its
    fitted 9° yaw turns x into y: ty ≈ 47 mm), the true displacement through the true one: its
    distance from the desired is the true error (within 1e-6 mm), the odometry's is 40 mm or more."""
    r = run(load_scenario("paper-table2-trans"))
    true_off = np.linalg.norm(r.true_achieved[:3] - r.desired[:3])
    assert true_off == pytest.approx(r.true_error[0], abs=1e-6)
    assert np.linalg.norm(r.achieved[:3] - r.desired[:3]) > 40 > 10 > true_off
