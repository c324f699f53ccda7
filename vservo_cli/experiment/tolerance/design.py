"""A task's study design: its variables, the Saltelli design grouped by source (Sobol's sequence, grown
by doubling), and the Monte Carlo draws of the floors, budgets and yields, each as a run of the sweep.

Every run draws its own noise. The noise (the pixel noise's and the plant's draws, set by the run's
seed) is an input of the design like the calibrations: the source ``noise``, one uniform variable
u ∈ [0, 1) whose value is the run's seed, carried through Saltelli's A, B and AB rows, so its share
is an index beside the others' and theirs are averaged over noise draws. A Monte Carlo draw i has
its own seed too, shared by the rows that scale the same draw (common random numbers: two rows of
a draw differ by what they scale, not by luck); two draws never share one.
"""

import functools
import warnings
import zlib
from dataclasses import dataclass, field

import numpy as np

from vservo_cli.core.errors import VservoError
from vservo_cli.experiment.scenario import load_scenario, truth
from vservo_cli.experiment.scenario.schema import compensated
from vservo_cli.experiment.sweep.jobs import Job
from vservo_cli.experiment.tolerance.errors import SOURCES, Variable, housing_variables, params, variables
from vservo_cli.io.schema import load_yaml

BUDGET_RUNS = 200  # the runs behind each Monte Carlo figure (a floor, a budget's point, a yield)
NOISE = Variable("noise", "noise", 1.0)  # u ∈ [0, 1): the run's seed, whence its pixel and plant noise


def setting_text(setting: dict) -> str:
    """Compensators' values as budget.csv writes them: key=value joined by ;."""
    return ";".join(f"{k}={v:g}" for k, v in setting.items())


def seed_of(u: float) -> int:
    """The run's seed of a noise draw u ∈ [0, 1)."""
    return int(u * 2**32) % 2**32


@dataclass
class Task:
    """A scenario's study: its variables (the noise last), Sobol design and Monte Carlo draws."""

    name: str
    scenario: str
    sets: list[str]
    variables: list[Variable]
    n_joints: int
    n_dots: int
    sobol: np.ndarray  # rows of the Saltelli design, in σ units
    runs: int  # the runs behind each Monte Carlo figure
    convergence: object = None  # the scenario's convergence thresholds
    correlated: dict = field(default_factory=dict)  # source → Correlated, drawn by its factor
    made: dict = field(default_factory=dict, repr=False)  # the jobs made so far, by design and scale
    samples: int = 0  # the Saltelli design's base samples
    seed: int = 0
    compensators: dict = field(default_factory=dict)  # key -> (lo, hi, today's value): what may be adjusted
    setting: dict = field(default_factory=dict)  # the compensators' values the Monte Carlo runs carry

    @property
    def setting_text(self) -> str:
        return setting_text(self.setting)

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
        """The design's sources, the noise included."""
        return [s for s in (*SOURCES, NOISE.source) if any(v.source == s for v in self.variables)]

    @property
    def calibrations(self) -> list[str]:
        """The sources a team can calibrate: every source but the noise."""
        return [s for s in self.groups if s != NOISE.source]

    def problem(self) -> dict:
        return {
            "num_vars": len(self.variables),
            "names": [v.column for v in self.variables],
            "groups": [v.source for v in self.variables],
            "bounds": [[0.0, 1.0] if v is NOISE else [0.0, v.sigma] for v in self.variables],
            "dists": ["unif" if v is NOISE else "norm" for v in self.variables],
        }

    def job(self, sample: str, values: np.ndarray, extra: dict | None = None) -> Job:
        """One run with these errors and noise (``values`` in the variables' order, the noise's u
        last) and the ``extra`` overrides (an ideal plant, no pixel noise, a setting)."""
        drawn = {v.column: float(x) for v, x in zip(self.variables, values, strict=True)}
        seed = seed_of(drawn.pop(NOISE.column))
        for c in self.correlated.values():  # its variables are unit normals z: the errors are L z
            z = np.array([drawn.pop(f"{c.source}:z{i}") for i in range(len(c.columns))])
            drawn.update(zip(c.columns, map(float, c.factor @ z), strict=True))
        p = {**self.overrides, **params(drawn, self.n_joints, self.n_dots), **(extra or {}), "seed": seed}
        return Job(self.scenario, p, labels={"task": self.name, "sample": sample, **drawn, "seed": seed})

    @functools.cached_property
    def overrides(self) -> dict:
        """The task's own --set values, read once."""
        return {k: load_yaml(v) for k, v in (a.split("=", 1) for a in self.sets)}

    def sobol_jobs(self) -> list[Job]:
        """The Saltelli design's runs (made once: the study reads them several times)."""
        if "sobol" not in self.made:
            self.made["sobol"] = [self.job(f"sobol-{i}", row) for i, row in enumerate(self.sobol)]
        return self.made["sobol"]

    def draws(self, tag: str, scales: dict[str, float], extra: dict | None = None, runs: int | None = None,
              first: int = 0) -> list[Job]:  # fmt: skip
        """The Monte Carlo runs ``tag``: draws ``first`` … ``first + runs − 1`` (``runs`` by default
        the task's), each draw's errors with each source's scaled by ``scales`` (a source not named is
        perfect), its own noise, the task's compensated setting and the ``extra`` overrides. Made once:
        the study reads them often."""
        n = self.runs if runs is None else runs
        extra = {**self.setting, **(extra or {})}
        tag = f"{tag}@{self.setting_text}" if self.setting else tag
        if tag not in self.made:
            k = np.array([scales.get(v.source, 0.0) for v in self.variables[:-1]])
            sigma = np.array([v.sigma for v in self.variables[:-1]])
            self.made[tag] = [
                self.job(f"{tag}-{i}", np.append(z * sigma * k, u), extra)
                for i, (z, u) in ((i, self.draw(i)) for i in range(first, first + n))
            ]
        return self.made[tag]

    def draw(self, i: int) -> tuple[np.ndarray, float]:
        """Monte Carlo draw i: its standard normal errors and its noise u, always the same, from
        (the study's seed, the task, i)."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, zlib.crc32(self.name.encode()), i]))
        return rng.standard_normal(len(self.variables) - 1), float(rng.random())


def make_task(
    scenario: str, sets: list[str], samples: int, seed: int, only: tuple[str, ...], correlated=(),
    budget_runs: int = BUDGET_RUNS, compensate: dict | None = None,
) -> Task:  # fmt: skip
    """A scenario's study (its velocity tasks refused); ``compensate`` (key → (lo, hi)) adds to or
    replaces the scenario's own compensators."""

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
    if not vs:
        raise VservoError(f"{scenario}: no error to draw: every tolerance of the sources asked is zero (--only, tolerances)")
    vs.append(NOISE)
    task = Task(sc.name, scenario, list(sets), vs, n_joints, n_dots, np.zeros((0, len(vs))), budget_runs,
                sc.convergence, correlated, seed=seed)  # fmt: skip
    task.grow(samples)
    ranges = {**sc.compensators, **(compensate or {})}
    try:
        task.compensators = {k: (float(lo), float(hi), compensated(sc, k)) for k, (lo, hi) in ranges.items()}
    except ValueError as e:
        raise VservoError(f"--compensate {e}".replace("compensators.", "")) from None
    return task
