"""The budget: each source's inverse sensitivity — the scale of its tolerance at which, alone (the
others perfect), the 95th percentile reaches the target — and an allocation of scales over the
sources that meets a yield target at the least cost, as optical tolerancing tools do for a lens."""

import math
from dataclasses import dataclass, field

from vservo_cli.experiment.tolerance.statistics import Yield

TOP, BOTTOM = 4.0, 1 / 64  # the search range of a tolerance's scale factor
BISECTIONS = 2  # bisections in log scale once the crossing is bracketed
NEGLIGIBLE = 0.05  # a source whose ST interval stays below this is searched at TOP only


@dataclass
class Row:
    """One row of budget.csv: what was run (``kind``: a floor, a source's inverse sensitivity, the
    yield at the tolerances, the allocation), at which scale of the tolerances, and what came out —
    each 95th percentile with its distribution-free interval, and the yield where one is asked."""

    task: str
    kind: str
    source: str = ""
    setting: str = ""  # the compensators' values, key=value joined by ;
    scale: float | None = None  # the tolerances' factor (a source's, or every source's)
    p95: tuple[float, float] = (math.nan, math.nan)
    interval: tuple[tuple[float, float], tuple[float, float]] = ((math.nan,) * 2,) * 2
    yield_: Yield | None = None
    scale_interval: tuple[float | None, float | None] = (None, None)  # a source's: where the p95's interval crosses
    runs: int = 0
    note: str = ""  # why not searched, or how the search ended


def ratio(p: tuple[float, float], target: tuple[float, float]) -> float:
    """How far a pair of errors is from the target, the binding one: max(mm / mm target, deg / deg
    target); 1 is on the target."""
    return max(p[0] / target[0], p[1] / target[1])


class Search:
    """The inverse sensitivity of one source: its scale k where the p95 with that source alone
    (the others perfect) reaches the target. From k = 1 upwards to TOP, or downwards to BOTTOM,
    by factors of 2 until the crossing is bracketed, then BISECTIONS in log scale, then further out
    until the crossings of the p95's interval's ends are bracketed too; each is read off in log-log
    between its bracketing points (the p95 of a source alone grows as a power of its scale)."""

    def __init__(self, target: tuple[float, float]):
        self.target = target
        self.points: dict[float, tuple[float, float, float]] = {}  # k -> ratio of p95, of its lo, of its hi
        self.bisections = 0

    def record(self, k: float, p95: tuple[float, float], interval) -> None:
        (tl, th), (rl, rh) = interval
        self.points[k] = (ratio(p95, self.target), ratio((tl, rl), self.target), ratio((th, rh), self.target))

    def next_scale(self) -> float | None:
        """The next scale to run, None once the search is over."""
        if not self.points:
            return 1.0
        meets = sorted(k for k, r in self.points.items() if r[0] <= 1)
        misses = sorted(k for k, r in self.points.items() if r[0] > 1)
        if not misses:
            return None if meets[-1] >= TOP else min(2 * meets[-1], TOP)
        if not meets:
            return None if misses[0] <= BOTTOM else max(misses[0] / 2, BOTTOM)
        above = [k for k in misses if k > meets[-1]]
        if above and self.bisections < BISECTIONS:
            self.bisections += 1
            return math.sqrt(meets[-1] * above[0])
        ks = sorted(self.points)  # then far enough each way that the interval's ends are bracketed too
        if self.crossing(2) is None and ks[0] > BOTTOM:
            return max(ks[0] / 2, BOTTOM)
        if self.crossing(1) is None and ks[-1] < TOP:
            return min(ks[-1] * 2, TOP)
        return None

    def crossing(self, which: int) -> float | None:
        """The scale where ratio ``which`` (0 the p95, 1 its interval's low end, 2 its high end)
        crosses 1, in log-log between the evaluated points that bracket it; TOP or more: math.inf;
        below BOTTOM: 0.0; None where the points do not bracket it."""
        ks = sorted(self.points)
        r = [self.points[k][which] for k in ks]
        if all(x <= 1 for x in r):
            return math.inf if ks[-1] >= TOP else None
        if r[0] > 1:
            return 0.0 if ks[0] <= BOTTOM else None
        for (k0, r0), (k1, r1) in zip(zip(ks, r, strict=True), zip(ks[1:], r[1:], strict=True), strict=False):
            if r0 <= 1 < r1:
                if r0 <= 0:
                    return k1
                slope = (math.log(r1) - math.log(r0)) / (math.log(k1) - math.log(k0))
                return k0 * math.exp(-math.log(r0) / slope) if slope > 0 else k0
        return None


@dataclass
class Allocation:
    """Scales of the sources' tolerances meeting the target together: each source's share of what
    the floor leaves, (k/k*)² = its cost over the costs' sum, minimises Σ cost · log2(1/k) (the cost
    of halving a σ, `--cost`) under Σ (k/k*)² ≤ margin, where k* is its inverse sensitivity: the
    errors of independent sources add in quadrature. A source that alone reaches the target even at
    TOP (k* ≥ TOP, not known further) is held at its tolerance, k = 1, and takes at most (1/TOP)² of
    the margin: loosened to TOP together, such sources were seen to add up past the target."""

    scales: dict[str, float]
    margin: float = 1.0
    confirmations: list[Yield] = field(default_factory=list)


def allocate(inverse: dict[str, float], cost: dict[str, float], margin: float = 1.0) -> dict[str, float]:
    """The scales of `Allocation` for the inverse sensitivities ``inverse`` (math.inf: within the
    target at TOP) and costs ``cost``."""
    free = {s: k for s, k in inverse.items() if math.isfinite(k) and k > 0}
    scales = {s: 1.0 for s in inverse if s not in free}
    margin = max(margin - len(scales) / TOP**2, 0.0)
    while free:
        total = sum(cost.get(s, 1.0) for s in free)
        trial = {s: k * math.sqrt(margin * cost.get(s, 1.0) / total) for s, k in free.items()}
        capped = {s for s, k in trial.items() if k >= TOP}
        if not capped:
            scales |= trial
            break
        for s in capped:  # held at TOP, it takes (TOP/k*)² of the margin
            scales[s] = TOP
            margin -= (TOP / free.pop(s)) ** 2
        margin = max(margin, 0.0)
    return scales
