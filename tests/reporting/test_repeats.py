"""The report's repeated runs: Table 1's rows over seeds of their own, shared row for row, and the
feature-level floor set beside the image pipeline's p95 and its interval."""

import numpy as np
import pytest

from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.experiment.sweep.jobs import Outcome
from vservo_cli.experiment.tolerance import Row
from vservo_cli.reporting.paper import TABLE1
from vservo_cli.reporting.repeats import SUBPIXEL, floor_check, floor_jobs, table1_jobs


def test_table1_rows_run_on_seeds_of_their_own_shared_row_for_row():
    """20 runs a row, each its own seed and principal point (within ±0.5 px of the scenario's), the
    same seeds and principal points in every row (common random numbers), the row's own settings
    on top; none shares a seed with the floor's runs."""
    jobs = table1_jobs(20, images=True)
    assert list(jobs) == [label for label, _, _ in TABLE1]
    cam = load_scenario("paper-table1").camera
    first = jobs["actual"]
    seeds = [j.params["seed"] for j in first]
    assert len(set(seeds)) == 20 and all(j.images for js in jobs.values() for j in js)
    for (_, _, sets), js in zip(TABLE1, jobs.values(), strict=True):
        assert [j.params["seed"] for j in js] == seeds
        assert [j.params["camera.u0"] for j in js] == [j.params["camera.u0"] for j in first]
        assert all(j.params.get("camera_error") == (float(sets[0].split("=")[1]) if sets else None) for j in js)
    u0 = np.array([j.params["camera.u0"] for j in first]) - cam.u0
    assert np.abs(u0).max() <= SUBPIXEL and u0.std() > 0.1
    floor = floor_jobs(("paper-table1",))["paper-table1"]
    assert not {j.params["seed"] for j in floor} & set(seeds)


def test_the_floors_image_runs_are_the_studys_floor_runs():
    """The image runs the floor is checked on are the tolerance study's own floor draws (every error
    zero, the plant's gains exact, the same seeds), through the images, each with its principal
    point moved; at feature level they are the study's floor itself."""
    from vservo_cli.experiment import tolerance as tol

    study = tol.make_task("paper-table1", [], 8, 0, tol.SOURCES).draws("floor", {})
    images = floor_jobs(("paper-table1",), runs=50)["paper-table1"]
    features = floor_jobs(("paper-table1",), runs=200, images=False)["paper-table1"]
    assert [j.params for j in features] == [j.params for j in study] and not any(j.images for j in features)
    assert len(images) == 50 and all(j.images for j in images)
    for image, drawn in zip(images, study, strict=False):
        moved = {k: v for k, v in image.params.items() if drawn.params.get(k) != v}
        assert set(moved) == {"camera.u0", "camera.v0"} and image.params["seed"] == drawn.params["seed"]
    assert images[0].params["plant.gains"] == [1.0] * 6 and images[0].params["errors"]["camera"]["px"] == 0


def _outcomes(mm: np.ndarray, deg: np.ndarray) -> list[Outcome]:
    return [Outcome("converged", True, error_mm=float(a), error_deg=float(b)) for a, b in zip(mm, deg, strict=True)]


@pytest.mark.parametrize(
    ("floor", "verdict"),
    [
        ((2.4, 0.6), "lies within the image pipeline's interval on both"),
        ((2.4, 0.5), "does not lie within the image pipeline's interval on the rotation"),
        ((1.0, 0.5), "does not lie within the image pipeline's interval on the translation and the rotation"),
    ],
)
def test_the_floor_check_says_where_the_feature_level_floor_lies(floor, verdict):
    """50 image runs with errors 0.05, 0.10, …, 2.50 mm and a quarter of that in degrees: their p95 is
    2.38 mm, its order-statistic interval the 44th to the 50th run, 2.20–2.50 mm; a feature-level
    floor inside both intervals lies within, one outside either is said not to, naming the output."""
    mm = 0.05 * np.arange(1, 51)
    images = _outcomes(mm, mm / 4)
    row = Row("paper-table1", "floor", p95=floor, runs=200)
    sentence = floor_check(images, row)[0]
    assert "the p95 is 2.38 mm (2.20–2.50) / 0.594° (0.550–0.625)" in sentence
    assert sentence.endswith(verdict) and "over 50 image-pipeline runs" in sentence and "200 feature-level" in sentence
