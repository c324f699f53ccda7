"""IBVS and 2½-D closed through the head, the rig and the estimated joints as the paper's PBVS is:
each brings each paper task to its goal, judged on the true error."""

import dataclasses
import functools
import json

import numpy as np
import pytest

from vservo_cli.control import ibvs
from vservo_cli.core.camera import project
from vservo_cli.core.errors import VservoError
from vservo_cli.core.geometry import inverse, thetau
from vservo_cli.experiment import tolerance as tol
from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import build, load_scenario

PAPER_TASKS = ["paper-table1", "paper-table2-trans", "paper-table2-rot", "paper-table2-full"]
LAWS = ["pbvs", "ibvs", "2.5d"]
# noise-free, an exact plant, and a stopping rule tight enough that the law, not the rule, ends the run
EXACT = {"pixel_noise": 0, "plant.noise": 0, "plant.dead_band": 0, "max_iterations": 3000,
         "convergence.translation_mm": 0.05, "convergence.rotation_deg": 0.005}  # fmt: skip


@functools.cache
def calibrated(name: str) -> dict:
    """The task with every calibration perfect, as the tolerance study's floor makes it."""
    return tol.make_task(name, [], 2, 0, tol.SOURCES).draws("floor", {}, runs=1)[0].params


def scenario(name: str, **values):
    return load_scenario(name, [f"{k}={json.dumps(v)}" for k, v in {**calibrated(name), **EXACT, **values}.items()])


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("name", PAPER_TASKS)
def test_every_law_brings_every_paper_task_to_its_goal(name, law):
    """Noise-free and calibrated: within 1 mm / 0.1° of the goal on the true error."""
    r = run(scenario(name, law=law))
    assert r.converged, r.status
    assert r.true_error[0] < 1.0 and r.true_error[1] < 0.1, r.true_error


@pytest.mark.parametrize("error", [-0.2, 0.2])
def test_ibvs_reaches_the_learnt_image_with_the_intrinsics_off(error, monkeypatch):
    """Table 1's image to reach, the intrinsics off by ±20 %: IBVS ends with its image error (each
    dot's, in the believed camera's pixels) under 0.5 px, at the pose the calibrated run reaches
    (1 mm / 0.1°, the true poses)."""
    errors = []
    law = ibvs.image_law

    def image_law(L, e, c_T_o, gain):  # the law itself, its feature error kept
        errors.append(e.reshape(-1, 2))
        return law(L, e, c_T_o, gain)

    monkeypatch.setattr(ibvs, "image_law", image_law)
    sc = scenario("paper-table1", law="ibvs", camera_error=error)
    r = run(sc)
    assert r.converged, r.status
    cam = build(sc).believed.camera
    assert np.linalg.norm(errors[-1] * [cam.px, cam.py], axis=1).max() < 0.5
    reference = run(scenario("paper-table1", law="ibvs"))
    d = inverse(reference.trajectory[-1]) @ r.trajectory[-1]
    assert 1e3 * np.linalg.norm(d[:3, 3]) < 1.0 and np.degrees(np.linalg.norm(thetau(d[:3, :3]))) < 0.1


def test_the_2_5d_reference_point_moves_along_a_straight_image_line():
    """A pure translation (Table 2's 300 mm), noise-free, the head still: the image of 2½-D's
    reference point (the dots' centroid, through the true camera) stays within 1 px of the line from
    where it starts to where it ends."""
    sc = scenario("paper-table2-trans", law="2.5d", pantilt_control=False)
    path = []

    def image_of_centroid(k, t, world):
        c_M_o = world.c_M_o()
        path.append(project(world.camera, c_M_o[:3, :3] @ world.target.xyz.mean(axis=0) + c_M_o[:3, 3])[0])

    assert run(sc, recorder=image_of_centroid).converged
    P = np.array(path)
    along = (P[-1] - P[0]) / np.linalg.norm(P[-1] - P[0])
    assert np.linalg.norm(P[-1] - P[0]) > 10  # it moves
    assert np.abs((P - P[0]) @ np.array([-along[1], along[0]])).max() < 1.0


def test_an_unknown_law_is_refused_naming_the_choices():
    with pytest.raises(VservoError, match="law") as e:
        load_scenario("paper-table1", ["law=vbvs"])
    assert "ibvs" in str(e.value) and "2.5d" in str(e.value)


def test_the_path_measures_against_the_frames_projected_by_opencv():
    """Each measure recomputed here from the world at every frame (the true camera pose, the dots
    projected by cv2.projectPoints, the plant's q against the URDF's limits)."""
    import cv2

    sc = scenario("paper-table2-full", law="ibvs", **{"convergence.translation_mm": 1.0})
    frames = []
    r = run(sc, recorder=lambda k, t, w: frames.append((w.c_M_o(), w.arm_pose() @ w.rig.e_M_o, w.arm.q.copy(), w)))
    world = frames[0][3]
    cam, robot = world.camera, world.robot
    K = np.array([[cam.px, 0, cam.u0], [0, cam.py, cam.v0], [0, 0, 1]])
    border = min(
        np.minimum(uv, [cam.width - 1, cam.height - 1] - uv).min()
        for uv in (cv2.projectPoints(world.target.xyz, cv2.Rodrigues(c_M_o[:3, :3])[0], c_M_o[:3, 3], K, None)[0][:, 0]
                   for c_M_o, *_ in frames)
    )  # fmt: skip
    T = np.array([m_M_o[:3, 3] for _, m_M_o, *_ in frames])
    path = np.linalg.norm(np.diff(T, axis=0), axis=1).sum()
    ranges = np.array([np.linalg.norm(c_M_o[:3, 3]) for c_M_o, *_ in frames])
    Q = np.array([q for *_, q, _ in frames])
    margin = (np.minimum(Q - robot.lower, robot.upper - Q) / (robot.upper - robot.lower)).min()
    expected = [1e3 * path, 1e3 * (path - np.linalg.norm(T[-1] - T[0])), border,
                1e3 * max(0.0, ranges.max() - max(ranges[0], ranges[-1])), margin]  # fmt: skip
    np.testing.assert_allclose(dataclasses.astuple(r.path), expected, rtol=1e-9, atol=1e-9)


def test_ibvs_retreats_on_a_rotation_where_pbvs_and_2_5d_do_not():
    """Chaumette's camera retreat (1998), measured: on Table 2's rotation, noise-free and calibrated,
    IBVS pulls the target more than 10 mm away from the camera and off the straight path; PBVS and
    2½-D, which servo the rotation apart, stay within 1 mm of both."""
    path = {law: run(scenario("paper-table2-rot", law=law)).path for law in LAWS}
    assert path["ibvs"].retreat_mm > 10 and path["ibvs"].excess_path_mm > 10, path["ibvs"]
    for law in ("pbvs", "2.5d"):
        assert path[law].retreat_mm < 1 and path[law].excess_path_mm < 1, (law, path[law])


def test_the_papers_law_is_the_default_and_a_study_draws_alike_for_every_law():
    """Without `law` a run is the paper's PBVS, to the bit; a tolerance study with `--set law=…` draws
    the very errors and noise of the PBVS one, so laws are compared on the same draws."""
    from vservo_cli.experiment.sweep.jobs import Job, run_one

    assert run_one(Job("paper-table2-full", {"seed": 3})) == run_one(Job("paper-table2-full", {"seed": 3, "law": "pbvs"}))
    studies = {law: tol.make_task("paper-table1", [f"law={law}"], 2, 0, tol.SOURCES) for law in LAWS}
    draws = {law: t.draws("tolerances", dict.fromkeys(t.calibrations, 1.0)) for law, t in studies.items()}
    for law in LAWS:
        assert [j.labels for j in draws[law]] == [j.labels for j in draws["pbvs"]]
        assert all({**a.params, "law": "pbvs"} == b.params for a, b in zip(draws[law], draws["pbvs"], strict=True))
