"""The statistics of a study's runs: each run's true error, Sobol's indices per source with their
percentile-bootstrap intervals, the 95th percentile with its distribution-free interval, and the
yield (the fraction of runs within the target) with its exact interval."""

import math
import warnings
from dataclasses import dataclass

import numpy as np

from vservo_cli.experiment.sweep.jobs import Outcome
from vservo_cli.experiment.tolerance.design import Task

OUTPUTS = ("translation_mm", "rotation_deg")
RESAMPLES = 1000  # the bootstrap's resamples behind each index's interval

def true_errors(outcomes: list[Outcome]) -> np.ndarray:
    """(n, 2): each run's true translation (mm) and rotation (deg) error; a run that never started
    counts as infinitely wrong (it is never silently dropped)."""
    return np.array(
        [[o.error_mm, o.error_deg] if math.isfinite(o.error_mm) else [math.inf, math.inf] for o in outcomes]
    )


def sensitivity(task: Task, outcomes: list[Outcome], seed: int) -> list[dict]:
    """Sobol's S1 and ST per source and output, each with its 95 % percentile-bootstrap interval
    (``_lo``, ``_hi``; ``_conf`` its half-width) from RESAMPLES resamples seeded by ``seed`` ≥ 1
    (SALib leaves 0 unseeded)."""
    from SALib.analyze import sobol

    Y = true_errors(outcomes)
    rows = []
    for j, output in enumerate(OUTPUTS):
        finite = np.isfinite(Y[:, j])
        worst = 10 * Y[finite, j].max() if finite.any() else 1.0  # a run that never started: far off
        y = np.where(finite, Y[:, j], worst)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            S = sobol.analyze(task.problem(), y, calc_second_order=False, seed=seed, num_resamples=RESAMPLES,
                              keep_resamples=True)  # fmt: skip
        for g, name in enumerate(dict.fromkeys(task.problem()["groups"])):  # SALib's order of the groups
            row = {"task": task.name, "source": name, "output": output}
            for k in ("S1", "ST"):
                draws = S[f"{k}_conf_all"][:, g]
                lo, hi = np.nanpercentile(draws, [2.5, 97.5]) if np.isfinite(draws).any() else (math.nan, math.nan)
                row |= {k: float(S[k][g]), f"{k}_conf": float((hi - lo) / 2), f"{k}_lo": float(lo), f"{k}_hi": float(hi)}
            rows.append(row)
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


@dataclass(frozen=True)
class Yield:
    """The fraction of runs within the target (both errors), with its exact 95 % interval
    (Clopper-Pearson) and the counts it comes from."""

    value: float
    lo: float
    hi: float
    met: int
    runs: int


def yield_of(outcomes: list[Outcome], target: tuple[float, float]) -> Yield:
    from scipy.stats import binomtest

    Y = true_errors(outcomes)
    met = int(np.sum((Y[:, 0] <= target[0]) & (Y[:, 1] <= target[1])))
    ci = binomtest(met, len(Y)).proportion_ci(0.95, method="exact")
    return Yield(met / len(Y), float(ci.low), float(ci.high), met, len(Y))
