"""A task's study design: its variables, the Saltelli design grouped by source (Sobol's sequence, grown
by doubling), and the budget's draws (common random numbers), each as a run of the sweep."""

import functools
import warnings
from dataclasses import dataclass, field

import numpy as np
import yaml

from vservo_cli.core.errors import VservoError
from vservo_cli.experiment.scenario import load_scenario, truth
from vservo_cli.experiment.sweep.jobs import Job
from vservo_cli.experiment.tolerance.errors import SOURCES, Variable, housing_variables, params, variables

BUDGET_RUNS = 200  # the runs behind each budget's 95th percentile


@dataclass
class Task:
    """A scenario's study: its variables, Sobol design and budget draws (common random numbers)."""

    name: str
    scenario: str
    sets: list[str]
    variables: list[Variable]
    n_joints: int
    n_dots: int
    sobol: np.ndarray  # rows of the Saltelli design, in σ units
    normals: np.ndarray  # the budget's standard normal draws, one row per run
    convergence: object = None  # the scenario's convergence thresholds
    correlated: dict = field(default_factory=dict)  # source → Correlated, drawn by its factor
    made: dict = field(default_factory=dict, repr=False)  # the jobs made so far, by design and scale
    samples: int = 0  # the Saltelli design's base samples
    seed: int = 0

    def grow(self, samples: int) -> None:
        """The design with ``samples`` base samples: Sobol's sequence extends, so the rows made so
        far stay the first ones (and their runs are kept)."""
        from SALib.sample import sobol

        with warnings.catch_warnings():  # SALib warns when N is not a power of 2; the user chose N
            warnings.simplefilter("ignore")
            self.sobol = sobol.sample(self.problem(), samples, calc_second_order=False, seed=self.seed)
        self.samples = samples
        self.made.pop("sobol", None)

    def sigma(self, column: str) -> float | None:
        """The σ of one error column, from the tolerances or from a calibration's covariance."""
        for c in self.correlated.values():
            if column in c.columns:
                return float(np.sqrt(c.covariance[c.columns.index(column), c.columns.index(column)]))
        return next((v.sigma for v in self.variables if v.column == column), None)

    @property
    def groups(self) -> list[str]:
        return [s for s in SOURCES if any(v.source == s for v in self.variables)]

    def problem(self) -> dict:
        return {
            "num_vars": len(self.variables),
            "names": [v.column for v in self.variables],
            "groups": [v.source for v in self.variables],
            "bounds": [[0.0, v.sigma] for v in self.variables],
            "dists": ["norm"] * len(self.variables),
        }

    def job(self, sample: str, values: np.ndarray, seed: int | None = None) -> Job:
        """One run with these errors; ``seed`` its own noise (the scenario's when None)."""
        drawn = {v.column: float(x) for v, x in zip(self.variables, values, strict=True)}
        for c in self.correlated.values():  # its variables are unit normals z: the errors are L z
            z = np.array([drawn.pop(f"{c.source}:z{i}") for i in range(len(c.columns))])
            drawn.update(zip(c.columns, map(float, c.factor @ z), strict=True))
        p = {**self.overrides, **params(drawn, self.n_joints, self.n_dots)}
        if seed is not None:
            p["seed"] = seed
        return Job(self.scenario, p, labels={"task": self.name, "sample": sample, **drawn})

    @functools.cached_property
    def overrides(self) -> dict:
        """The task's own --set values, read once."""
        return {k: yaml.safe_load(v) for k, v in (a.split("=", 1) for a in self.sets)}

    def sobol_jobs(self) -> list[Job]:
        """The Saltelli design's runs (made once: the study reads them several times)."""
        if "sobol" not in self.made:
            self.made["sobol"] = [self.job(f"sobol-{i}", row) for i, row in enumerate(self.sobol)]
        return self.made["sobol"]

    def budget_jobs(self, source: str | None, scale: float) -> list[Job]:
        """The budget's runs with ``source``'s errors scaled (None: every source's), made once."""
        tag = f"{source or 'all'}x{scale:.6g}"
        if tag not in self.made:
            k = np.array([scale if source in (None, v.source) else 1.0 for v in self.variables])
            sigma = np.array([v.sigma for v in self.variables])
            self.made[tag] = [  # run i draws its own pixel noise, the same at every scale
                self.job(f"budget-{tag}-{i}", z * sigma * k, seed=self.seed + i) for i, z in enumerate(self.normals)
            ]
        return self.made[tag]


def make_task(
    scenario: str, sets: list[str], samples: int, seed: int, only: tuple[str, ...], correlated=(),
    budget_runs: int = BUDGET_RUNS,
) -> Task:  # fmt: skip

    sc = load_scenario(scenario, sets)
    if sc.task.kind == "velocity":
        raise VservoError(
            f"{scenario}: a velocity task has no goal to miss; a tolerance study needs a position task"
        )
    world = truth(sc)
    n_joints, n_dots = world.robot.nq, len(world.target.ids)
    correlated = {c.source: c for c in correlated if c.source in only and (c.source != "housing" or housing_variables(sc))}
    if "housing" in correlated:
        kind = "flat" if "errors.housing.distance" in correlated["housing"].columns else "dome"
        if kind != sc.camera.housing.kind:
            raise VservoError(f"{scenario}: its camera is behind a {sc.camera.housing.kind} port; "
                              f"{correlated['housing'].origin} calibrated a {kind} one")  # fmt: skip
    vs = [v for v in variables(sc, n_joints, n_dots, only) if v.source not in correlated]
    vs += [
        Variable(c.source, f"{c.source}:z{i}", 1.0)
        for c in correlated.values()
        for i in range(len(c.columns))
    ]
    if len({v.source for v in vs}) < 2:
        raise VservoError(
            f"{scenario}: a Sobol analysis needs errors from two sources or more (--only, tolerances)"
        )
    empty = np.zeros((0, len(vs)))
    task = Task(sc.name, scenario, list(sets), vs, n_joints, n_dots, empty, empty, sc.convergence, correlated,
                seed=seed)  # fmt: skip
    task.grow(samples)
    task.normals = np.random.default_rng([seed, 11]).standard_normal((budget_runs, len(vs)))
    return task
