"""The dot tracker on rendered sequences with known truth."""

import cv2
import numpy as np
import pytest

from tests.sequences import CAM, cylinder_poses, plate_poses, rendered
from vservo_cli.core.errors import VservoError
from vservo_cli.io.recording import Frame
from vservo_cli.io.target_file import load_target
from vservo_cli.sim.render import RenderOptions
from vservo_cli.vision.autoinit import find_correspondence
from vservo_cli.vision.tracking import track_sequence

PLATE, CYLINDER = load_target("mire2"), load_target("cylinder")


def worst_error(results, truth) -> float:
    return max(
        np.nanmax(np.linalg.norm(r.uv - t.centroids, axis=1)) for r, t in zip(results, truth, strict=True)
    )


def test_clean_centroids_within_a_tenth_of_a_pixel(backend):
    """On clean anti-aliased images every dot's centroid is within 0.1 px of the rendered ellipse's."""
    frames, truth = rendered(PLATE, plate_poses(40))
    results = list(track_sequence(frames, PLATE, None, (np.array(PLATE.ids), truth[0].centroids)))
    assert {s for r in results for s in r.status} == {"tracked"}
    assert worst_error(results, truth) < 0.1


def test_noisy_blurred_textured_centroids_within_a_fifth_of_a_pixel():
    """With grey-level noise σ = 3, a 0.8 px blur and a textured scene, within 0.2 px."""
    frames, truth = rendered(PLATE, plate_poses(40), RenderOptions(noise=3, blur=0.8, texture=30))
    results = list(track_sequence(frames, PLATE, None, (np.array(PLATE.ids), truth[0].centroids)))
    assert {s for r in results for s in r.status} == {"tracked"}
    assert worst_error(results, truth) < 0.2


def test_illumination_change_is_followed():
    """The image darkening by half over the sequence loses no dot (thresholds adapt frame to frame)."""
    frames, truth = rendered(PLATE, plate_poses(30))
    frames = [Frame(f.index, f.stamp_ns, (f.image * (1 - f.index / 60)).astype(np.uint8), f.name) for f in frames]
    results = list(track_sequence(frames, PLATE, None, (np.array(PLATE.ids), truth[0].centroids)))
    assert {s for r in results for s in r.status} == {"tracked"}
    assert worst_error(results, truth) < 0.15


def test_occluded_dot_is_predicted_then_reacquired_where_it_is(backend):
    """A dot covered for five frames is `predicted` by the pose of the others, then `reacquired` at its
    true place and `tracked` after."""
    frames, truth = rendered(PLATE, plate_poses(30))
    for k in range(10, 15):
        image = frames[k].image.copy()
        cv2.circle(image, tuple(int(c) for c in truth[k].centroids[1]), 12, 20, -1)
        frames[k] = Frame(k, frames[k].stamp_ns, image, frames[k].name)
    results = list(track_sequence(frames, PLATE, CAM, (np.array(PLATE.ids), truth[0].centroids)))
    assert [r.status[1] for r in results[8:18]] == ["tracked"] * 2 + ["predicted"] * 5 + ["reacquired"] + [
        "tracked"
    ] * 2
    for r, t in zip(results[10:15], truth[10:15], strict=True):
        assert np.linalg.norm(r.uv[1] - t.centroids[1]) < 1.0
    assert np.linalg.norm(results[15].uv[1] - truth[15].centroids[1]) < 0.1


def test_a_dot_merged_with_a_snow_particle_is_predicted_not_measured(backend):
    """A bright particle stuck to a dot's side for five frames (its blob half again as large, its
    centroid pulled 2-3 px off): the dot is `predicted` by the pose of the others, within 1 px, and
    not `tracked` where the merged blob's centroid lies; once the particle has gone, `reacquired`."""
    frames, truth = rendered(PLATE, plate_poses(30))
    for k in range(10, 15):
        image = frames[k].image.copy()
        r = np.sqrt(truth[k].areas[1] / np.pi)
        centre = truth[k].centroids[1] + [1.5 * r, 0.0]
        cv2.circle(image, tuple(int(c) for c in centre), int(0.75 * r), 235, -1)
        frames[k] = Frame(k, frames[k].stamp_ns, image, frames[k].name)
    results = list(track_sequence(frames, PLATE, CAM, (np.array(PLATE.ids), truth[0].centroids)))
    assert [r.status[1] for r in results[9:17]] == ["tracked"] + ["predicted"] * 5 + ["reacquired", "tracked"]
    for r, t in zip(results[10:15], truth[10:15], strict=True):
        assert np.linalg.norm(r.uv[1] - t.centroids[1]) < 1.0
    assert {s for r in results for s in (*r.status[:1], *r.status[2:])} == {"tracked"}


@pytest.mark.slow
def test_cylinder_dots_turning_away_are_hidden_and_come_back(backend):
    """The cylinder turning about its axis: no dot is reported measured while it faces away, dots
    coming round are picked up again, within 1 px of the truth (noise σ = 2)."""
    frames, truth = rendered(CYLINDER, cylinder_poses(60), RenderOptions(noise=2, texture=30))
    results = list(track_sequence(frames, CYLINDER, CAM))
    measured_hidden, errors, came_back = 0, [], set()
    for r, t in zip(results, truth, strict=True):
        for k, s in enumerate(r.status):
            if s in ("tracked", "reacquired"):
                if not t.visible[k]:
                    measured_hidden += 1
                else:
                    errors.append(np.linalg.norm(r.uv[k] - t.centroids[k]))
            if s == "reacquired":
                came_back.add(k)
    assert measured_hidden == 0
    assert max(errors) < 1.0 and np.median(errors) < 0.05
    assert len(came_back) >= 8  # a turn of 3.5 rad brings round most of the dots


def test_undecodable_frame_loses_the_dots_for_that_frame_only():
    """A frame that cannot be decoded is a warning naming it and has every dot lost; the next frame
    reacquires them all."""
    frames, truth = rendered(PLATE, plate_poses(12))
    frames[5] = Frame(5, frames[5].stamp_ns, None, "frame 5", "cannot decode the image")
    with pytest.warns(UserWarning, match="frame 5: cannot decode the image; its dots are lost"):
        results = list(track_sequence(frames, PLATE, None, (np.array(PLATE.ids), truth[0].centroids)))
    assert set(results[5].status) == {"lost"}
    assert set(results[6].status) == {"reacquired"}
    assert {s for r in results[7:] for s in r.status} == {"tracked"}
    assert worst_error(results[6:], truth[6:]) < 0.1


@pytest.mark.slow
def test_auto_init_finds_the_asymmetric_cylinder(backend):
    """Without clicks the correspondence of the cylinder's dots is found from the first frame alone."""
    frames, truth = rendered(CYLINDER, cylinder_poses(1), RenderOptions(noise=2, texture=30))
    found = find_correspondence(frames[0].image, CYLINDER, CAM)
    assert len(found.rows) >= 8
    np.testing.assert_allclose(found.uv, truth[0].centroids[found.rows], atol=0.2)


def test_auto_init_reports_a_symmetric_target_as_ambiguous():
    """The mire-2 plate looks the same turned by 90°: auto init says so instead of guessing."""
    frames, _ = rendered(PLATE, plate_poses(1))
    with pytest.raises(VservoError, match="ambiguous") as e:
        find_correspondence(frames[0].image, PLATE, CAM)
    assert e.value.exit_code == 1


def test_edge_on_dots_clicked_beside_a_neighbour_start_on_their_own_blobs():
    """At the peg's learnt pose two of the cylinder's dots are seen nearly edge-on beside a
    neighbour: each click starts its own dot, within 0.5 px of its true centroid (with a blob's fill
    taken against its bounding box, those thin oblique ellipses failed it, the clicks found the
    neighbour's blob, and the learnt image was 30 mm and 10° off)."""
    from vservo_cli.core.target import visible
    from vservo_cli.experiment.loop import centre_head
    from vservo_cli.experiment.scenario import build, load_scenario, servo_of
    from vservo_cli.sim.render import render
    from vservo_cli.sim.world import EDGE_ON_COS, World
    from vservo_cli.vision.tracking import DotTracker

    sc = load_scenario("paper-peg-in-hole")
    setup = build(sc)
    world = World(setup.true)
    world.place(np.array(sc.task.learn_q), 0.0, 0.0)
    centre_head(world, servo_of(sc, setup.believed), sc.dt)
    shot = render(world.target, world.camera, world.c_M_o(), RenderOptions(texture=20.0))
    rows = np.flatnonzero(shot.visible & visible(world.target, world.c_M_o(), EDGE_ON_COS))
    tracker = DotTracker(world.target, setup.believed.camera)
    tracker.start(shot.image, rows, shot.centroids[rows])
    started = np.array(sorted(tracker.dots))
    np.testing.assert_array_equal(started, rows)
    error = [np.linalg.norm(tracker.dots[r].uv - shot.centroids[r]) for r in started]
    assert max(error) < 0.5, dict(zip(started.tolist(), error, strict=True))


def test_two_clicks_on_one_blob_start_one_dot():
    """Two clicks that find one blob (the second 3 px from the first dot's centroid, for another
    dot): the blob is started once, for the click nearer to it."""
    from vservo_cli.core.geometry import from_pose
    from vservo_cli.sim.render import render
    from vservo_cli.vision.tracking import DotTracker

    target = load_target("mire2")
    shot = render(target, CAM, from_pose(np.array([0.0, 0.0, 0.8]), np.array([0.1, 0.0, 0.0])), RenderOptions())
    k = int(np.argmax(shot.areas))
    other = (k + 1) % len(target.ids)
    tracker = DotTracker(target, CAM)
    tracker.start(shot.image, np.array([k, other]), np.array([shot.centroids[k], shot.centroids[k] + [3.0, 0.0]]))
    assert sorted(tracker.dots) == [k]
    assert np.linalg.norm(tracker.dots[k].uv - shot.centroids[k]) < 0.1
