"""How rough may the calibration be? Error draws from the tolerances, Sobol sensitivity, budgets.

Each run draws every error of a source — camera, head, rig, arm, target, latency, plant, and under
water the believed housing and the water's index — from the
scenario's ``tolerances`` (each number the σ of a normal error; latency half-normal; each joint's
velocity gain 1 + N(0, σ)) and runs the task in closed loop; its outcome is the true error at the
end (true arm, true e_M_o). Over a Saltelli design grouped by source, Sobol's first-order and total
indices say which calibration matters; a bisection on each source's scale factor, the others at
their tolerances and common random numbers throughout, gives the tolerance that keeps the
95th-percentile error within the target.
"""

import math
from dataclasses import dataclass

from vservo_cli.core.errors import VservoError
from vservo_cli.experiment.scenario import load_scenario, suite
from vservo_cli.experiment.tolerance.budget import BISECTIONS, BOTTOM, NEGLIGIBLE, TOP, Budget
from vservo_cli.experiment.tolerance.design import BUDGET_RUNS, Task, make_task
from vservo_cli.experiment.tolerance.errors import SOURCES, Correlated, Variable, params, variables
from vservo_cli.experiment.tolerance.priors import from_files
from vservo_cli.experiment.tolerance.statistics import (
    OUTPUTS,
    p95,
    p95_interval,
    sensitivity,
    true_errors,
    within,
)
from vservo_cli.experiment.tolerance.study import HALF_WIDTH, study

__all__ = [
    "BISECTIONS", "BOTTOM", "BUDGET_RUNS", "HALF_WIDTH", "NEGLIGIBLE", "OUTPUTS", "SOURCES", "TOP", "Budget",
    "Correlated", "StudyPlan", "Task", "Variable", "check_target", "from_files", "make_task", "p95",
    "p95_interval", "params", "plan_study", "sensitivity", "study", "true_errors", "variables", "within",
]  # fmt: skip


def check_target(target_mm: float, target_deg: float) -> tuple[float, float]:
    """The precision to reach, refused before any planning unless both are positive and finite."""
    for name, value in (("--target-mm", target_mm), ("--target-deg", target_deg)):
        if not (math.isfinite(value) and value > 0):
            raise VservoError(f"{name} {value}: a target is a positive, finite error")
    return target_mm, target_deg


@dataclass(frozen=True)
class StudyPlan:
    """The scenarios a study takes, their tasks, and what was decided on the way, in words."""

    names: list[str]
    tasks: list[Task]
    notes: list[str]


def plan_study(
    scenarios: list[str], suite_name: str | None, sets: list[str], samples: int, seed: int, only: tuple[str, ...],
    tolerance_files: list, budget_runs: int = BUDGET_RUNS,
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
        make_task(n, sets, samples, seed, tuple(only) or SOURCES, correlated, budget_runs) for n in names
    ]
    return StudyPlan(names, tasks, notes)
