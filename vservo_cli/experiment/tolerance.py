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

import functools
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from vservo_cli.core.errors import VservoError
from vservo_cli.core.files import read_text
from vservo_cli.experiment.scenario import load_scenario, suite, truth
from vservo_cli.experiment.sweep.executors import execute
from vservo_cli.experiment.sweep.jobs import Job, Outcome
from vservo_cli.experiment.sweep.store import ResultStore
from vservo_cli.io.atomic import locked
from vservo_cli.io.camera_file import read_camera
from vservo_cli.vision.housing_calibration import FREE

SOURCES = ("camera", "head", "rig", "arm", "target", "latency", "plant", "housing", "water")


OUTPUTS = ("translation_mm", "rotation_deg")


TOP, BOTTOM = 4.0, 1 / 16  # the budget's search range of a tolerance's scale factor


BISECTIONS = 3


HALF_WIDTH = 0.1  # the design grows until every ST's 95 % interval is this narrow, or to its cap
BUDGET_RUNS = 200  # the runs behind each budget's 95th percentile
NEGLIGIBLE = 0.05  # a source whose ST interval stays below this is not searched for a budget


@dataclass(frozen=True)
class Correlated:
    """A source's errors drawn together from a calibration's covariance: the columns they set, their
    covariance (in the columns' units) and how many images or poses that calibration used."""

    source: str
    columns: list[str]
    covariance: np.ndarray
    count: int
    origin: str  # the file it came from

    @functools.cached_property
    def factor(self) -> np.ndarray:
        """L with L Lᵀ = covariance (a positive semi-definite one too)."""
        w, V = np.linalg.eigh(self.covariance)
        return V * np.sqrt(np.clip(w, 0.0, None))


@dataclass(frozen=True)
class Variable:
    """One scalar error: its source, the column that names it (a scenario key path) and its σ."""

    source: str
    column: str
    sigma: float


def _pose(prefix: str, source: str, tol) -> list[Variable]:
    return [Variable(source, f"{prefix}.t.{i}", s) for i, s in enumerate(tol.t)] + [
        Variable(source, f"{prefix}.thetau.{i}", s) for i, s in enumerate(tol.thetau)
    ]


def variables(sc, n_joints: int, n_dots: int, only: tuple[str, ...] = SOURCES) -> list[Variable]:
    """Every error drawn for ``sc`` (those with σ > 0, of the sources in ``only``)."""
    t = sc.tolerances
    cam = t.camera
    out = [Variable("camera", "errors.camera.px", cam.px)]  # the focal length's ε_f
    out += [Variable("camera", "errors.camera.aspect", cam.aspect)] if cam.py is None else []
    out += [Variable("camera", "errors.camera.py", cam.py)] if cam.py is not None else []
    out += [Variable("camera", f"errors.camera.{k}", getattr(cam, k)) for k in ("u0", "v0")]
    out += [Variable("camera", f"errors.camera.distortion.{i}", s) for i, s in enumerate(t.camera.distortion)]
    out += _pose("errors.head.pan_M_tilt", "head", t.head.pan_M_tilt)
    out += _pose("errors.head.tilt_M_c", "head", t.head.tilt_M_c)
    out += [
        Variable("head", f"errors.head.{a}.{i}", s)
        for a in ("pan_axis", "tilt_axis")
        for i, s in enumerate(getattr(t.head, a))
    ]
    out += [
        Variable("head", f"errors.head.{k}", getattr(t.head, k))
        for k in ("pan_offset", "tilt_offset", "pan_scale", "tilt_scale")
    ]
    out += _pose("errors.rig.pt_M_m", "rig", t.rig.pt_M_m) + _pose("errors.rig.e_M_o", "rig", t.rig.e_M_o)
    for j in range(n_joints):
        out += _pose(f"errors.arm.origins.{j}", "arm", t.arm.origins)
        out.append(Variable("arm", f"errors.arm.offsets.{j}", t.arm.offsets))
    out += [
        Variable("target", f"errors.target.offsets.{d}.{i}", t.target.dots)
        for d in range(n_dots)
        for i in range(3)
    ]
    out.append(Variable("target", "errors.target.scale", t.target.scale))
    out.append(Variable("latency", "errors.latency", t.latency))
    out += [Variable("plant", f"plant.gains.{j}", t.plant.gain_error) for j in range(n_joints)]
    out += _housing(sc)
    return [v for v in out if v.sigma > 0 and v.source in only]


def _housing(sc) -> list[Variable]:
    """The believed housing's errors, where the controller believes one (a refractive belief): the
    port's distance and tilt (flat) or the dome's centre (dome), and the water's index."""
    kind, t = sc.camera.housing.kind, sc.tolerances.housing
    if kind == "none" or sc.believed_camera != "refractive":
        return []
    if kind == "flat":
        out = [Variable("housing", "errors.housing.distance", t.distance)]
        out += [Variable("housing", f"errors.housing.normal.{i}", t.normal) for i in range(2)]
    else:
        out = [Variable("housing", f"errors.housing.offset.{i}", t.offset) for i in range(3)]
    return [*out, Variable("water", "errors.housing.medium_index", t.medium_index)]


def params(values: dict[str, float], n_joints: int, n_dots: int) -> dict:
    """The overrides of one run: the drawn errors as the scenario's ``errors`` tree (replacing the
    scenario's own, and its camera_error and rig_error), and each joint's plant gain."""

    def pose(prefix: str) -> dict:
        return {k: [values.get(f"{prefix}.{k}.{i}", 0.0) for i in range(3)] for k in ("t", "thetau")}

    def get(key: str) -> float:
        return values.get(key, 0.0)

    px = get("errors.camera.px")  # py follows it through the aspect ratio unless drawn on its own
    py = get("errors.camera.py") if "errors.camera.py" in values else (1 + px) * (1 + get("errors.camera.aspect")) - 1
    errors = {
        "camera": {"px": px, "py": py, **{k: get(f"errors.camera.{k}") for k in ("u0", "v0")},
                   "distortion": [get(f"errors.camera.distortion.{i}") for i in range(5)]},
        "head": {"pan_M_tilt": pose("errors.head.pan_M_tilt"), "tilt_M_c": pose("errors.head.tilt_M_c"),
                 **{a: [get(f"errors.head.{a}.{i}") for i in range(3)] for a in ("pan_axis", "tilt_axis")},
                 **{k: get(f"errors.head.{k}") for k in ("pan_offset", "tilt_offset", "pan_scale", "tilt_scale")}},
        "rig": {"pt_M_m": pose("errors.rig.pt_M_m"), "e_M_o": pose("errors.rig.e_M_o")},
        "arm": {"origins": [pose(f"errors.arm.origins.{j}") for j in range(n_joints)],
                "offsets": [get(f"errors.arm.offsets.{j}") for j in range(n_joints)]},
        "target": {"scale": get("errors.target.scale"),
                   "offsets": [[get(f"errors.target.offsets.{d}.{i}") for i in range(3)] for d in range(n_dots)]},
        "latency": abs(get("errors.latency")),
    }  # fmt: skip
    out = {"camera_error": 0.0, "rig_error": {}, "errors": errors}
    if any(k.startswith("plant.gains.") for k in values):
        out["plant.gains"] = [1.0 + get(f"plant.gains.{j}") for j in range(n_joints)]
    return out


def _field(doc: dict, key: str, kind: type):
    """``doc["calibration"][key]`` when it is of ``kind``, else its empty value (a count of 0)."""
    calibration = doc.get("calibration")
    value = calibration.get(key) if isinstance(calibration, dict) else None
    return value if isinstance(value, kind) and not isinstance(value, bool) else kind()


def from_files(camera_file, rig_file) -> list[Correlated]:
    """The camera's and the rig's errors as their calibrations estimated them: the covariances that
    `vservo calibrate intrinsics` and `vservo calibrate rig` write into the files' .meta.json."""

    def meta(path: Path, what: str) -> tuple[dict, list[str], np.ndarray]:
        """The sidecar, its covariance's parameter names and its square matrix."""
        sidecar = path.with_name(path.stem + ".meta.json")
        try:
            doc = json.loads(read_text(sidecar, "calibration sidecar"))
        except (OSError, ValueError, RecursionError) as e:
            reason = "nested too deeply" if isinstance(e, RecursionError) else e
            raise VservoError(f"{sidecar}: cannot read the calibration's sidecar ({reason})") from None
        cov = doc.get("covariance") if isinstance(doc, dict) else None
        if not isinstance(cov, dict):
            raise VservoError(f"{sidecar}: no covariance: make {path} with `vservo calibrate {what}`")
        names = cov.get("parameters")
        try:
            matrix = np.array(cov.get("matrix"), dtype=float)
        except (TypeError, ValueError):
            matrix = np.empty(0)
        if not (isinstance(names, list) and all(isinstance(n, str) for n in names)
                and matrix.shape == (len(names), len(names)) and np.isfinite(matrix).all()):  # fmt: skip
            raise VservoError(f"{sidecar}: the covariance is not a finite square matrix over named parameters")
        return doc, names, matrix

    out = []
    if camera_file is not None:
        path = Path(camera_file)
        (doc, names, cov), cam = meta(path, "intrinsics"), read_camera(path)
        columns = {k: f"errors.camera.{k}" for k in ("px", "py", "u0", "v0")}
        columns |= {k: f"errors.camera.distortion.{i}" for i, k in enumerate(("k1", "k2", "p1", "p2", "k3"))}
        keep = [i for i, n in enumerate(names) if n in columns]
        relative = ("px", "py", "u0", "v0")  # their errors are relative
        scale = np.array([1 / getattr(cam, names[i]) if names[i] in relative else 1.0 for i in keep])
        images = _field(doc, "images", list)
        used = sum(isinstance(r, dict) and r.get("status") == "used" for r in images)
        if keep:
            intrinsics = cov[np.ix_(keep, keep)] * np.outer(scale, scale)
            out.append(Correlated("camera", [columns[names[i]] for i in keep], intrinsics, used, str(path)))
        housing = [i for i, n in enumerate(names) if n.startswith("housing.")]
        if housing and cam.housing is not None:
            A, housing_columns = _housing_errors(cam.housing, [names[i] for i in housing])
            out.append(Correlated("housing", housing_columns, A @ cov[np.ix_(housing, housing)] @ A.T, used, str(path)))
    if rig_file is not None:
        path = Path(rig_file)
        doc, names, cov = meta(path, "rig")
        poses = _field(doc, "poses", int)
        out.append(Correlated("rig", [f"errors.rig.{n}" for n in names], cov, poses, str(path)))
    return out


def _housing_errors(h, names: list[str]) -> tuple[np.ndarray, list[str]]:
    """The linear map from a housing calibration's parameters (`vision.housing_calibration.FREE`,
    named housing.*) to the scenario's errors.housing columns, and those columns: the distance and
    the dome's offset as they are; the flat port's normal components (x, y; z follows on the unit
    sphere) to the θu that turns the normal by as much, θu = n × δn, of which the two components a
    tolerance study varies."""
    if names != [f"housing.{p}" for p in FREE.get(h.kind, ())]:
        raise VservoError(f"a {h.kind} housing's covariance over {', '.join(names)}: not one `vservo calibrate intrinsics --housing` writes")
    if h.kind == "flat":
        n = np.array(h.normal)
        dn = np.array([[1.0, 0.0], [0.0, 1.0], [-n[0] / n[2], -n[1] / n[2]]])  # δn per δnx, δny
        A = np.zeros((3, 3))
        A[0, 0] = 1.0
        A[1:, 1:] = np.cross(n, dn.T).T[:2]  # column j: n × (δn of the j-th component)
        return A, ["errors.housing.distance", "errors.housing.normal.0", "errors.housing.normal.1"]
    return np.eye(3), [f"errors.housing.offset.{i}" for i in range(3)]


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
    correlated = {c.source: c for c in correlated if c.source in only and (c.source != "housing" or _housing(sc))}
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


@dataclass
class Budget:
    task: str
    source: str
    scale: float  # the tolerance's factor that keeps the 95th percentile within the target (0: none does)
    p95: tuple[float, float]  # at that factor
    meets: bool  # whether any factor in the search range met the target
    interval: tuple[tuple[float, float], tuple[float, float]] = ((math.nan,) * 2,) * 2  # the p95s' 95 % intervals
    why: str = ""  # not searched: "floor" (every source perfect misses), "negligible" (ST interval below NEGLIGIBLE)


def study(
    tasks: list[Task],
    store_path,
    target: tuple[float, float],
    workers: int,
    executor: str = "local",
    scheduler: str | None = None,
    progress=None,
    max_samples: int | None = None,
) -> tuple[ResultStore, list[dict], list[Budget], dict]:
    """Run the Sobol designs, doubling each task's base samples until every ST's 95 % interval is
    within ±HALF_WIDTH or ``max_samples`` (default: the samples asked, no growth) is reached; then
    the budgets, each from the task's budget runs (each its own pixel noise): the floor (every
    source perfect) and the tolerances first, then a bisection for each source that matters — none when the floor itself misses the
    target, and none for a source whose ST interval stays below NEGLIGIBLE. Every round runs in
    parallel, all in one resumable results table; returns it, the sensitivity rows, the budgets
    and each task's floor (the 95th percentiles with every calibration perfect, and their
    intervals: what the noise, the plant and the stopping rule leave). The table's folder is held
    meanwhile: a second study there is exit 2 at once."""
    with locked(Path(store_path).parent):
        return _study(tasks, store_path, target, workers, executor, scheduler, progress, max_samples)


def _study(tasks, store_path, target, workers, executor, scheduler, progress, max_samples):
    jobs = [j for t in tasks for j in t.sobol_jobs()]
    columns = list(dict.fromkeys(k for j in jobs for k in j.labels if k not in ("task", "sample")))
    store = ResultStore(store_path, ["task", "sample"], jobs, columns)

    def run(new: list[Job]) -> None:
        store.extend(new)
        execute(store, workers, executor, scheduler, progress and (lambda job, outcome: progress()))

    def outcomes(js: list[Job]) -> list[Outcome]:
        return [store.outcome(j) for j in js]

    run([])
    cap = {t.name: max(max_samples or 0, t.samples) for t in tasks}
    sens = {t.name: sensitivity(t, outcomes(t.sobol_jobs()), seed=1) for t in tasks}
    while wide := [t for t in tasks
                   if t.samples < cap[t.name] and max(r["ST_conf"] for r in sens[t.name]) > HALF_WIDTH]:  # fmt: skip
        for t in wide:
            t.grow(min(2 * t.samples, cap[t.name]))
        run([j for t in wide for j in t.sobol_jobs()])
        sens.update({t.name: sensitivity(t, outcomes(t.sobol_jobs()), seed=1) for t in wide})
    run([j for t in tasks for k in (1.0, 0.0) for j in t.budget_jobs(None, k)])
    floors: dict = {}
    decided: dict[tuple[str, str], Budget | _Search] = {}  # in the tasks' and their sources' order
    for t in tasks:
        at_tolerance = outcomes(t.budget_jobs(None, 1.0))
        perfect = outcomes(t.budget_jobs(None, 0.0))
        floors[t.name] = (p95(perfect), p95_interval(perfect))
        for source in t.groups:
            upper = max(r["ST"] + r["ST_conf"] for r in sens[t.name] if r["source"] == source)
            if not within(floors[t.name][0], target):
                decided[(t.name, source)] = Budget(t.name, source, 0.0, floors[t.name][0], False, floors[t.name][1],
                                                   "floor")  # fmt: skip
            elif upper < NEGLIGIBLE:
                p = p95(at_tolerance)
                meets = within(p, target)
                decided[(t.name, source)] = Budget(t.name, source, 1.0 if meets else 0.0, p, meets,
                                                   p95_interval(at_tolerance), "negligible")  # fmt: skip
            else:
                decided[(t.name, source)] = _Search(t, source, target)
                decided[(t.name, source)].record(1.0, p95(at_tolerance))
    searches = {key: d for key, d in decided.items() if isinstance(d, _Search)}
    for _ in range(BISECTIONS + 2):
        pending = {key: s.next_scale() for key, s in searches.items()}
        pending = {key: k for key, k in pending.items() if k is not None}
        if not pending:
            break
        run([j for (name, source), k in pending.items() for j in searches[(name, source)].task.budget_jobs(source, k)])
        for (name, source), k in pending.items():
            search = searches[(name, source)]
            search.record(k, p95(outcomes(search.task.budget_jobs(source, k))))
    budgets = [d if isinstance(d, Budget) else d.result(p95_interval(outcomes(d.task.budget_jobs(d.source, d.chosen()))))
               for d in decided.values()]  # fmt: skip
    return store, [row for t in tasks for row in sens[t.name]], budgets, floors


def within(p: tuple[float, float], target: tuple[float, float]) -> bool:
    """Both 95th percentiles within the target."""
    return p[0] <= target[0] and p[1] <= target[1]


class _Search:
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
    names, notes = list(scenarios), []
    for name in suite(suite_name) if suite_name else []:
        if load_scenario(name).task.kind == "velocity":
            notes.append(f"{name}: a velocity task, left out of the study")
        else:
            names.append(name)
    if not names:
        raise VservoError("give SCENARIO... or --suite NAME")
    unknown = [s for s in only if s not in SOURCES]
    if unknown:
        raise VservoError(f"--only {unknown[0]}: not a source ({', '.join(SOURCES)})")
    if samples < 2:
        raise VservoError("--samples: at least 2")
    files = [None if str(f) == "-" else f for f in tolerance_files]
    correlated = from_files(*files) if files else []
    notes += [
        f"{c.source}: errors drawn from {c.origin} ({c.count} {'poses' if c.source == 'rig' else 'images'})"
        for c in correlated
    ]
    tasks = [make_task(n, sets, samples, seed, tuple(only) or SOURCES, correlated, budget_runs) for n in names]
    return StudyPlan(names, tasks, notes)
