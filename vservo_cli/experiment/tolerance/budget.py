"""The budget search: for each source that matters, the largest scale factor of its tolerance that
keeps both 95th percentiles within the target, the others at their tolerances."""

import math
from dataclasses import dataclass

from vservo_cli.experiment.tolerance.design import Task
from vservo_cli.experiment.tolerance.statistics import within

TOP, BOTTOM = 4.0, 1 / 16  # the budget's search range of a tolerance's scale factor


BISECTIONS = 3
NEGLIGIBLE = 0.05  # a source whose ST interval stays below this is not searched for a budget

@dataclass
class Budget:
    task: str
    source: str
    scale: float  # the tolerance's factor that keeps the 95th percentile within the target (0: none does)
    p95: tuple[float, float]  # at that factor
    meets: bool  # whether any factor in the search range met the target
    interval: tuple[tuple[float, float], tuple[float, float]] = ((math.nan,) * 2,) * 2  # the p95s' 95 % intervals
    why: str = ""  # not searched: "floor" (every source perfect misses), "negligible" (ST interval below NEGLIGIBLE)


class Search:
    """Bisection in log scale for the largest factor of one source's tolerance that keeps both
    95th percentiles within the target, the other sources at their tolerances: from 1 upwards to
    ``TOP`` when the tolerances already meet it; else downwards, once a perfect calibration of this
    source (factor 0) is known to meet it at all."""

    def __init__(self, task: Task, source: str, target: tuple[float, float]):
        self.task, self.source, self.target = task, source, target
        self.p: dict[float, tuple[float, float]] = {}
        self.lo: float | None = None  # the largest factor known to meet the target
        self.hi: float | None = None  # the smallest known not to
        self.steps = 0

    def record(self, scale: float, p: tuple[float, float]) -> None:
        self.p[scale] = p
        if within(p, self.target):
            self.lo = scale if self.lo is None else max(self.lo, scale)
        else:
            self.hi = scale if self.hi is None else min(self.hi, scale)
        self.steps += scale not in (0.0, BOTTOM, 1.0, TOP)

    def next_scale(self) -> float | None:
        if self.lo is None:
            return None if 0.0 in self.p else 0.0
        if self.hi is None:
            return None if TOP in self.p else TOP
        if self.lo == 0.0:  # only perfection met it so far: does the bottom of the range?
            return None if BOTTOM in self.p else BOTTOM
        if self.steps >= BISECTIONS:
            return None
        return math.sqrt(self.lo * self.hi)

    def chosen(self) -> float:
        """The factor the budget reports: the largest that meets the target, else a perfect one."""
        return 0.0 if self.lo is None else self.lo

    def result(self, interval) -> Budget:
        k = self.chosen()  # lo None: even a perfect calibration of this source leaves the others above
        return Budget(self.task.name, self.source, k, self.p[k], self.lo is not None, interval)
