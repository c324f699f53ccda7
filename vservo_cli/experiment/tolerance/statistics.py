"""The statistics of a study's runs: each run's true error, Sobol's indices per source, the 95th
percentile with its distribution-free interval."""

import math
import warnings

import numpy as np

from vservo_cli.experiment.sweep.jobs import Outcome
from vservo_cli.experiment.tolerance.design import Task

OUTPUTS = ("translation_mm", "rotation_deg")

def true_errors(outcomes: list[Outcome]) -> np.ndarray:
    """(n, 2): each run's true translation (mm) and rotation (deg) error; a run that never started
    counts as infinitely wrong (it is never silently dropped)."""
    return np.array(
        [[o.error_mm, o.error_deg] if math.isfinite(o.error_mm) else [math.inf, math.inf] for o in outcomes]
    )


def sensitivity(task: Task, outcomes: list[Outcome], seed: int) -> list[dict]:
    """Sobol's S1 and ST with their confidence intervals (a bootstrap seeded by ``seed`` ≥ 1: SALib
    leaves 0 unseeded), per source and output."""
    from SALib.analyze import sobol

    Y = true_errors(outcomes)
    rows = []
    for j, output in enumerate(OUTPUTS):
        finite = np.isfinite(Y[:, j])
        worst = 10 * Y[finite, j].max() if finite.any() else 1.0  # a run that never started: far off
        y = np.where(finite, Y[:, j], worst)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            S = sobol.analyze(task.problem(), y, calc_second_order=False, seed=seed)
        for g, name in enumerate(dict.fromkeys(task.problem()["groups"])):  # SALib's order of the groups
            rows.append({"task": task.name, "source": name, "output": output,
                         "S1": float(S["S1"][g]), "S1_conf": float(S["S1_conf"][g]),
                         "ST": float(S["ST"][g]), "ST_conf": float(S["ST_conf"][g])})  # fmt: skip
    return rows


def p95(outcomes: list[Outcome]) -> tuple[float, float]:
    Y = true_errors(outcomes)
    return float(np.percentile(Y[:, 0], 95)), float(np.percentile(Y[:, 1], 95))


def p95_interval(outcomes: list[Outcome]) -> tuple[tuple[float, float], tuple[float, float]]:
    """The 95 % interval of each 95th percentile, distribution-free: the order statistics between
    which the true percentile lies with 95 % probability (the binomial count of runs below it)."""
    from scipy.stats import binom

    Y = np.sort(true_errors(outcomes), axis=0)
    n = len(Y)
    lo, hi = int(binom.ppf(0.025, n, 0.95)), int(binom.ppf(0.975, n, 0.95)) + 1
    lo, hi = max(lo - 1, 0), min(hi - 1, n - 1)  # 1-based order statistics → rows
    return (float(Y[lo, 0]), float(Y[hi, 0])), (float(Y[lo, 1]), float(Y[hi, 1]))


def within(p: tuple[float, float], target: tuple[float, float]) -> bool:
    """Both 95th percentiles within the target."""
    return p[0] <= target[0] and p[1] <= target[1]
