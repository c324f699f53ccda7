"""The feature-level loop in one compiled call (`experiment.compiled_loop`, `kernels/native/loop.c`)
against the per-run loop it stands for: run for run the same status and iteration count, the same
true error within 1e-9 m and 1e-9 rad, the same displacements and path measures, on the draws of a
tolerance study (every source drawn at once, each run its own noise)."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from vservo_cli import kernels
from vservo_cli.experiment import compiled_loop
from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.experiment.sweep.jobs import Outcome
from vservo_cli.experiment.tolerance import SOURCES, make_task

ROBOTS = Path(__file__).resolve().parents[2] / "datasets" / "robots"


@pytest.fixture
def handed_back(monkeypatch) -> list:
    """The runs the kernel handed back to the per-run loop, as the test goes."""
    back, iterate = [], compiled_loop.iterate

    def counted(*args):
        status = iterate(*args)
        back.append(status is None)
        return status

    monkeypatch.setattr(compiled_loop, "iterate", counted)
    return back


def assert_same(a: Outcome, b: Outcome) -> None:
    assert (a.status, a.iterations, a.converged, a.unreachable_iterations) == (
        b.status, b.iterations, b.converged, b.unreachable_iterations,
    )  # fmt: skip
    true = [[1e-3 * o.error_mm, np.radians(o.error_deg)] for o in (a, b)]  # m, rad; NaN alike without a goal
    np.testing.assert_allclose(*true, rtol=0, atol=1e-9)
    for x, y in ((a.achieved, b.achieved), (a.true_achieved, b.true_achieved)):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-6)  # mm and degrees
    np.testing.assert_allclose(dataclasses.astuple(a.path), dataclasses.astuple(b.path), rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", ["paper-table1", "paper-table2-trans"])
def test_the_compiled_loop_is_the_per_run_loop_on_a_studys_draws(name, backend, handed_back):
    """50 draws of the Saltelli design (camera, head, rig, arm, target, latency, plant, each run its
    own noise): the same outcome through the compiled loop as through the per-run loop; on the
    compiled kernels none is handed back, on the NumPy ones the loop is the per-run one."""
    jobs = make_task(name, [], 8, 0, SOURCES).sobol_jobs()[:50]
    assert len(jobs) == 50
    for job in jobs:
        sc = load_scenario(job.scenario, params=job.params)
        assert_same(Outcome.of(run(sc)), Outcome.of(run(sc, compiled=True)))
    assert handed_back == ([False] * 50 if backend == "compiled" else [])


def test_a_urdf_arm_solved_numerically_is_the_same(tmp_path, backend, handed_back):
    """The paper's arm as a URDF of another name, so that its inverse model is the numeric one (the
    kernels' damped least squares on its chain) rather than the closed form: five seeds alike."""
    urdf = tmp_path / "gantry-copy.urdf"
    urdf.write_text((ROBOTS / "gantry6.urdf").read_text().replace('name="gantry6"', 'name="gantry-copy"', 1))
    for seed in range(1, 6):
        sc = load_scenario("paper-table2-trans", [f"robot={urdf}", f"seed={seed}"])
        assert not sc.robot.endswith("gantry6")
        assert_same(Outcome.of(run(sc)), Outcome.of(run(sc, compiled=True)))
    assert handed_back == ([False] * 5 if backend == "compiled" else [])


@pytest.mark.parametrize(
    "sets",
    [
        ["errors.latency=0.05", "plant.delay_steps=2", "plant.lag=0.08", "plant.noise=0.002", "plant.dead_band=0.0005"],
        ["feature_noise=gaussian", "servo.filter_frames=12", "convergence.iterations=20"],
        ["pantilt_control=false", "pixel_noise=0"],
    ],
)
def test_the_plant_the_noise_and_the_filter_are_the_same(sets, handed_back):
    """What the study's draws leave at their defaults: a latency between the plant's steps, a delayed,
    lagging, noisy arm with a dead band; i.i.d. Gaussian noise with the final-pose filter on; a fixed
    head and no noise at all: three seeds each, the same outcome, none handed back."""
    if "compiled" not in kernels.available():
        pytest.skip("the compiled kernels are not built")
    with kernels.using("compiled"):
        for seed in range(1, 4):
            sc = load_scenario("paper-table2-trans", [*sets, f"seed={seed}"])
            assert_same(Outcome.of(run(sc)), Outcome.of(run(sc, compiled=True)))
    assert handed_back == [False] * 3


@pytest.mark.parametrize("law", ["ibvs", "2.5d"])
@pytest.mark.parametrize("name", ["paper-table1", "paper-table2-trans"])
def test_ibvs_and_two_and_a_half_d_are_the_per_run_loops(name, law, backend, handed_back):
    """The other laws on 50 draws of the report's "Which law?" design (its Saltelli draws, the law
    set): IBVS towards the learnt image (paper-table1) or the believed target at the goal, 2½-D by
    its reference point and rotation; the same outcomes through the kernel, none handed back."""
    jobs = make_task(name, [f"law={law}"], 8, 0, SOURCES).sobol_jobs()[:50]
    for job in jobs:
        sc = load_scenario(job.scenario, params=job.params)
        assert_same(Outcome.of(run(sc)), Outcome.of(run(sc, compiled=True)))
    assert handed_back == ([False] * 50 if backend == "compiled" else [])


@pytest.mark.parametrize("depth", ["desired", "mean"])
def test_ibvss_other_depths_are_the_same(depth, handed_back):
    """IBVS's interaction matrix at the desired depths, and the mean of the two matrices: three
    seeds each, the same outcome, none handed back."""
    if "compiled" not in kernels.available():
        pytest.skip("the compiled kernels are not built")
    with kernels.using("compiled"):
        for seed in range(1, 4):
            sc = load_scenario("paper-table2-trans", ["law=ibvs", f"servo.ibvs_depth={depth}", f"seed={seed}"])
            assert_same(Outcome.of(run(sc)), Outcome.of(run(sc, compiled=True)))
    assert handed_back == [False] * 3


def test_what_it_does_not_do_runs_through_the_per_run_loop(handed_back):
    """Rendered frames (the image pipeline), a velocity task and tags: their iterations never given
    to the kernel (the head's centring before them may be), each run as the per-run loop makes it."""
    cases = [
        ("paper-velocity-rectangle", ["max_iterations=60"], False),
        ("paper-table2-trans-tags", ["max_iterations=60"], False),
        ("paper-table2-trans", ["max_iterations=8"], True),
    ]
    for name, sets, images in cases:
        sc = load_scenario(name, sets)
        assert_same(Outcome.of(run(sc, images=images)), Outcome.of(run(sc, images=images, compiled=True)))
    assert handed_back == []
