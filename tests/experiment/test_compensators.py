"""What a team may adjust besides its calibration: the servo's final-pose filter, and the ranges of
the settings `vservo tolerance` may search, checked where they are declared."""

from collections import deque

import numpy as np
import pytest

from vservo_cli.control.servo import ServoState
from vservo_cli.core.errors import VservoError
from vservo_cli.core.geometry import from_pose, thetau
from vservo_cli.experiment.scenario import load_scenario, servo_of


def test_the_final_pose_filter_averages_the_last_poses_once_the_arm_moves_slowly():
    """Off until the believed error's mean is within SLOW times the thresholds; then the law is fed
    the mean of the last N poses: translations averaged, rotations averaged about the latest."""
    sc = load_scenario("paper-table2-trans", ["servo.filter_frames=4"])
    servo = servo_of(sc)
    servo.state = ServoState(0.0, np.eye(4), np.eye(4))
    poses = [from_pose(np.array([0.01 * k, 0.0, 1.0]), np.array([0.0, 0.0, 0.01 * k])) for k in range(4)]
    assert servo._filtered(poses[0]) is poses[0]  # moving: the raw pose
    servo.state.recent = deque([(0.1, 0.01)] * sc.convergence.iterations)
    for M in poses[1:-1]:
        servo._filtered(M)
    mean = servo._filtered(poses[-1])
    np.testing.assert_allclose(mean[:3, 3], [0.015, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(thetau(mean[:3, :3]), [0.0, 0.0, 0.015], atol=1e-12)


def test_without_the_filter_the_law_sees_the_last_pose():
    servo = servo_of(load_scenario("paper-table2-trans"))
    servo.state = ServoState(0.0, np.eye(4), np.eye(4), recent=deque([(0.0, 0.0)] * 10))
    M = from_pose(np.array([0.1, 0.2, 1.0]), np.array([0.1, 0.0, 0.0]))
    assert servo.filter_frames == 1 and servo._filtered(M) is M


@pytest.mark.parametrize(
    "compensators,needle",
    [
        ("{convergence.translationmm: [0.3, 3.0]}", "compensators.convergence.translationmm: no such setting"),
        ("{convergence.translation_mm: [3, 0.3]}", "is not a range (lo above hi)"),
        ("{servo.filter_frames: [1.5, 3]}", "an integer setting takes integer bounds"),
        ("{pantilt_control: [0, 1]}", "compensators.pantilt_control: not a number"),
        ("{convergence.iterations: [5]}", "compensators.convergence.iterations"),
    ],
)
def test_a_compensator_must_name_a_number_and_a_range(compensators, needle):
    with pytest.raises(VservoError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        load_scenario("paper-table1", [f"compensators={compensators}"])


def test_the_paper_tasks_declare_their_compensators():
    """The tolerance study's two tasks carry the ranges it searches, each holding today's setting."""
    from vservo_cli.experiment.scenario.schema import compensated

    for name in ("paper-table1", "paper-table2-trans"):
        sc = load_scenario(name)
        assert set(sc.compensators) == {"convergence.translation_mm", "convergence.rotation_deg",
                                        "convergence.iterations", "servo.filter_frames"}  # fmt: skip
        for key, (lo, hi) in sc.compensators.items():
            assert lo <= compensated(sc, key) <= hi, key


def test_a_compensator_range_on_the_command_line_is_checked_before_planning():
    from vservo_cli.experiment.tolerance import parse_compensate

    assert parse_compensate(["servo.filter_frames=1:30", "convergence.translation_mm=0.3:3"]) == {
        "servo.filter_frames": (1.0, 30.0), "convergence.translation_mm": (0.3, 3.0)}  # fmt: skip
    for bad in ("servo.filter_frames=30:1", "servo.filter_frames", "=1:2", "gains.at_zero=a:b"):
        with pytest.raises(VservoError, match="expected KEY=LO:HI"):
            parse_compensate([bad])


def test_the_values_a_compensator_is_tried_at():
    from vservo_cli.experiment.tolerance.study import candidates

    assert candidates(0.3, 3.0, 3.0) == pytest.approx([0.3, 0.9486833, 3.0])
    assert candidates(1, 30, 1) == [1.0, 5.0, 30.0] and candidates(0.0, 2.0, 0.5) == [0.0, 0.5, 1.0, 2.0]


@pytest.mark.slow
def test_where_the_floor_misses_the_compensators_are_searched_and_the_answer_said(tmp_path):
    """paper-table2-trans's floor (p95 2.5 mm, set by its 3 mm stop) misses 2 mm / 1°: the study
    searches its declared compensators one at a time (each point its own runs), writes the
    compensated-floor row with the setting it found, and says in words whether any setting meets the
    target, with the lowest floor."""
    from vservo_cli.experiment import tolerance as tol
    from vservo_cli.reporting.tolerance import reading

    tasks = [tol.make_task("paper-table2-trans", [], 2, 0, ("camera", "rig"), budget_runs=20,
                           compensate={"convergence.iterations": (5.0, 20.0)})]  # fmt: skip
    found = tol.study(tasks, tmp_path / "results.csv", (2.0, 1.0), 2)
    row = found.of("paper-table2-trans", "compensated-floor")
    assert row is not None and row.runs == 20 and "convergence.iterations=" in row.setting
    assert set(tasks[0].compensators) >= {"convergence.translation_mm", "servo.filter_frames", "convergence.iterations"}
    words = " ".join(reading(tasks[0], found))
    if found.floor_meets["paper-table2-trans"]:
        assert f"the setting {row.setting} brings the floor within 2 mm / 1°" in words
    else:
        assert f"no setting brings the floor within 2 mm / 1°: the lowest, p95 {row.p95[0]:.1f} mm" in words


@pytest.mark.slow
def test_under_a_compensated_setting_the_budgets_and_the_allocation_are_written(tmp_path):
    """A floor that misses 1.5 mm at today's stop and meets it with a tighter one: the yield, the
    source's budget and the allocation carry that setting, and the files are written from their runs
    (the allocation's yield curve from its own confirmation)."""
    from vservo_cli.experiment import tolerance as tol
    from vservo_cli.reporting.tolerance import write

    sets = ["compensators={}", "tolerances.camera.px=0.005"]
    tasks = [tol.make_task("paper-table2-trans", sets, 2, 0, ("camera",), budget_runs=20,
                           compensate={"convergence.translation_mm": (0.3, 3.0)})]  # fmt: skip
    found = tol.study(tasks, tmp_path / "results.csv", (1.5, 3.0), 2)
    compensated = found.of("paper-table2-trans", "compensated-floor")
    assert compensated.p95[0] <= 1.5 and found.floor_meets["paper-table2-trans"]
    later = [r for r in found.rows if r.kind in ("source", "allocation") or (r.kind == "yield" and r.setting)]
    assert later and all(r.setting == compensated.setting for r in later)
    assert len(found.confirmations["paper-table2-trans"]) == tol.CONFIRMATION_RUNS
    write(tmp_path, tasks, found, {"seed": 0, "samples": 2})
    assert (tmp_path / "plots" / "yield-paper-table2-trans.png").stat().st_size > 10_000
