"""The report's runs repeated, each its own noise: Table 1's rows through the report's pipeline, and
the tolerance study's floor (every calibration perfect) again through the image pipeline, against
which its feature-level p95 is checked, statistics beside statistics."""

import numpy as np

from vservo_cli.experiment import tolerance as tol
from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.experiment.sweep.jobs import Job, Outcome
from vservo_cli.experiment.tolerance.statistics import p95, p95_interval
from vservo_cli.reporting.paper import TABLE1, row_params

TABLE1_RUNS = 20  # runs a row of Table 1: its verdict a fraction with an interval, not one run
FLOOR_RUNS = 50  # image runs a tolerance task's floor is checked on
TABLE1_SEEDS = 20_000  # Table 1's runs' seeds start here: none shares one (the plant's and the image's noise)
# with a run of the tables or the band
# Each run's camera has its principal point at its own place between two pixels (uniform ±0.5 px,
# from its seed; the controller believes it as the scenario says). Without it every image run's first
# frame is the same picture: the renderer's error there (about two thirds of the tracker's, a
# function of where each dot falls between the pixels) is one draw shared by all runs, and the image
# pipeline's statistics are conditional on it, where the feature-level model draws it for each run.
SUBPIXEL = 0.5


def _own_camera(name: str, seed: int) -> dict:
    """The principal point of run ``seed``, SUBPIXEL about the scenario's."""
    cam = load_scenario(name).camera
    du, dv = np.random.default_rng([seed, 17]).uniform(-SUBPIXEL, SUBPIXEL, 2)
    return {"camera.u0": round(cam.u0 + du, 6), "camera.v0": round(cam.v0 + dv, 6)}


def table1_jobs(runs: int, images: bool) -> dict[str, list[Job]]:
    """Each row of Table 1 ``runs`` times, the row's own settings on the scenario's, each run its own
    seed and principal point; the rows share them run for run (common random numbers: two rows
    differ by their calibration error, not by luck)."""
    seeds = range(TABLE1_SEEDS, TABLE1_SEEDS + runs)
    return {
        label: [
            Job(name, {**row_params(sets),
                       **_own_camera(name, seed), "seed": seed},
                images=images, labels={"block": "table1", "row": label, "run": i})
            for i, seed in enumerate(seeds)
        ]
        for label, name, sets in TABLE1
    }  # fmt: skip


def floor_jobs(tasks: tuple[str, ...], runs: int = FLOOR_RUNS, images: bool = True) -> dict[str, list[Job]]:
    """The first ``runs`` runs of each task's floor as the tolerance study makes it (every
    calibration perfect, the plant's gains exact; the same draws, seeds and all), through the image
    pipeline (``images``), each image run with its own principal point."""
    out = {}
    for name in tasks:
        floor = tol.make_task(name, [], 2, 0, tol.SOURCES).draws("floor", {}, runs=runs)
        out[name] = [
            Job(name, {**j.params, **(_own_camera(name, j.params["seed"]) if images else {})}, images=images,
                labels={"block": "floor", "row": name, "run": i})
            for i, j in enumerate(floor)
        ]  # fmt: skip
    return out


def floor_check(images: list[Outcome], floor) -> list[str]:
    """The feature-level floor (a budget row: its p95 and interval) beside the image pipeline's p95
    over ``images``, with its distribution-free interval: one sentence, the verdict per output."""
    got, (t, r) = p95(images), p95_interval(images)
    inside = [lo <= x <= hi for x, (lo, hi) in zip(floor.p95, (t, r), strict=True)]
    verdict = ("lies within the image pipeline's interval on both" if all(inside) else
               "does not lie within the image pipeline's interval on "
               + " and ".join(o for o, ok in zip(("the translation", "the rotation"), inside, strict=True) if not ok))  # fmt: skip
    return [
        f"The feature-level floor checked against the image pipeline: over {len(images)} image-pipeline runs with "
        f"every calibration perfect (each its own noise and principal point) the p95 is {got[0]:.2f} mm "
        f"({t[0]:.2f}–{t[1]:.2f}) / {got[1]:.3f}° ({r[0]:.3f}–{r[1]:.3f}); the study's floor, {floor.p95[0]:.2f} mm / "
        f"{floor.p95[1]:.3f}° over {floor.runs} feature-level runs, {verdict}"
    ]
