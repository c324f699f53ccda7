"""How rough may the calibration be? Error draws from the tolerances, Sobol sensitivity, the floor,
budgets, yield and an allocation.

Each run draws every error of a source — camera, head, rig, arm, target, latency, plant, and under
water the believed housing and the water's index — from the scenario's ``tolerances`` (each number
the σ of a normal error; latency half-normal; each joint's velocity gain 1 + N(0, σ)) and its own
noise, and runs the task in closed loop; its outcome is the true error at the end (true arm, true
e_M_o). Over a Saltelli design grouped by source (the noise one of them), Sobol's first-order and
total indices say which matters. The floor (every calibration perfect) says what no calibration can
mend, decomposed by removing the pixel noise, the plant's imperfections or the stopping rule's
looseness in turn; each source's inverse sensitivity is the scale of its tolerance at which, alone,
the 95th percentile reaches the target; an allocation of scales meets a yield target at the least
cost, confirmed by fresh runs.
"""

import math
from dataclasses import dataclass

from vservo_cli.core.errors import VservoError
from vservo_cli.experiment.scenario import load_scenario, suite
from vservo_cli.experiment.tolerance.budget import BISECTIONS, BOTTOM, NEGLIGIBLE, TOP, Row, allocate
from vservo_cli.experiment.tolerance.design import BUDGET_RUNS, NOISE, Task, make_task, seed_of
from vservo_cli.experiment.tolerance.errors import SOURCES, Correlated, Variable, params, variables
from vservo_cli.experiment.tolerance.priors import from_files
from vservo_cli.experiment.tolerance.statistics import (
    OUTPUTS,
    Yield,
    p95,
    p95_interval,
    sensitivity,
    true_errors,
    within,
    yield_of,
)
from vservo_cli.experiment.tolerance.study import CONFIRMATION_RUNS, HALF_WIDTH, Study, floors, study

__all__ = [
    "BISECTIONS", "BOTTOM", "BUDGET_RUNS", "CONFIRMATION_RUNS", "HALF_WIDTH", "NEGLIGIBLE", "NOISE",
    "OUTPUTS", "SOURCES", "TOP", "Correlated", "Row", "Study", "StudyPlan", "Task", "Variable", "Yield",
    "allocate", "check_target", "floors", "from_files", "make_task", "p95", "p95_interval", "params",
    "parse_compensate", "parse_costs", "plan_study", "seed_of", "sensitivity", "study", "true_errors", "variables", "within",
    "yield_of",
]  # fmt: skip


def check_target(target_mm: float, target_deg: float) -> tuple[float, float]:
    """The precision to reach, refused before any planning unless both are positive and finite."""
    for name, value in (("--target-mm", target_mm), ("--target-deg", target_deg)):
        if not (math.isfinite(value) and value > 0):
            raise VservoError(f"{name} {value}: a target is a positive, finite error")
    return target_mm, target_deg


def parse_costs(texts: list[str], yield_target: float) -> dict[str, float]:
    """``--cost SOURCE=C`` (the relative cost of halving a source's σ) as a dict, and ``--yield``,
    refused before any planning: a known source, a positive finite cost, a yield in (0, 1)."""
    if not (0 < yield_target < 1):
        raise VservoError(f"--yield {yield_target}: a fraction of the systems, between 0 and 1")
    costs = {}
    for text in texts:
        source, _, value = text.partition("=")
        if source not in SOURCES:
            raise VservoError(f"--cost {text}: not a source ({', '.join(SOURCES)})")
        try:
            costs[source] = float(value)
        except ValueError:
            costs[source] = math.nan
        if not (math.isfinite(costs[source]) and costs[source] > 0):
            raise VservoError(f"--cost {text}: a cost is a positive number, SOURCE=C")
    return costs


def parse_compensate(texts: list[str]) -> dict[str, tuple[float, float]]:
    """``--compensate KEY=LO:HI`` as a dict of ranges, refused before any planning unless each is a
    range of finite numbers (whether KEY names a setting is checked against each scenario)."""
    out = {}
    for text in texts:
        key, _, span = text.partition("=")
        lo, _, hi = span.partition(":")
        try:
            bounds = (float(lo), float(hi))
        except ValueError:
            bounds = (math.nan, math.nan)
        if not key or not all(math.isfinite(b) for b in bounds) or bounds[0] > bounds[1]:
            raise VservoError(f"--compensate {text}: expected KEY=LO:HI with LO ≤ HI, e.g. servo.filter_frames=1:30")
        out[key] = bounds
    return out


@dataclass(frozen=True)
class StudyPlan:
    """The scenarios a study takes, their tasks, and what was decided on the way, in words."""

    names: list[str]
    tasks: list[Task]
    notes: list[str]


def plan_study(
    scenarios: list[str], suite_name: str | None, sets: list[str], samples: int, seed: int, only: tuple[str, ...],
    tolerance_files: list, budget_runs: int = BUDGET_RUNS, compensate: dict | None = None,
) -> StudyPlan:  # fmt: skip
    """`vservo tolerance`'s tasks: the scenarios named and those of a suite (its velocity tasks, which
    have no goal to miss, left out), each drawn from ``only`` the sources given (all by default),
    with the camera's and the rig's errors drawn from calibration files where given ("-": none)."""
    unknown = [s for s in only if s not in SOURCES]
    if unknown:
        raise VservoError(f"--only {unknown[0]}: not a source ({', '.join(SOURCES)})")
    if samples < 2:
        raise VservoError("--samples: at least 2")
    names, notes = list(scenarios), []
    for name in suite(suite_name) if suite_name else []:
        if load_scenario(name).task.kind == "velocity":
            notes.append(f"{name}: a velocity task, left out of the study")
        else:
            names.append(name)
    if not names:
        raise VservoError("give SCENARIO... or --suite NAME")
    files = [None if str(f) == "-" else f for f in tolerance_files]
    correlated = from_files(*files) if files else []
    notes += [
        f"{c.source}: errors drawn from {c.origin} ({c.count} {'poses' if c.source == 'rig' else 'images'})"
        for c in correlated
    ]
    tasks = [
        make_task(n, sets, samples, seed, tuple(only) or SOURCES, correlated, budget_runs, compensate) for n in names
    ]
    return StudyPlan(names, tasks, notes)
