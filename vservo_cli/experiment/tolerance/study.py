"""The study's rounds, every round in parallel into one resumable table: the Sobol designs grown until
their indices are known well enough; the floor (every calibration perfect) with each cause that is
no calibration's removed in turn, and the tolerances, from draws of their own; each source's inverse
sensitivity; an allocation, confirmed by fresh runs."""

import math
from dataclasses import dataclass, field
from pathlib import Path

from vservo_cli.experiment.sweep.executors import execute
from vservo_cli.experiment.sweep.jobs import Job, Outcome
from vservo_cli.experiment.sweep.store import ResultStore
from vservo_cli.experiment.tolerance.budget import BOTTOM, NEGLIGIBLE, TOP, Row, Search, allocate, ratio
from vservo_cli.experiment.tolerance.design import Task, setting_text
from vservo_cli.experiment.tolerance.statistics import p95, p95_interval, sensitivity, yield_of
from vservo_cli.io.atomic import locked

HALF_WIDTH = 0.1  # the design grows until every ST's 95 % interval is this narrow, or to its cap
CONFIRMATION_RUNS = 400  # the fresh runs that confirm an allocation
CONFIRMATIONS = 3  # tries, each tightening every scale by SHRINK, before an allocation is said not met
SHRINK = 0.8
FRESH = 1_000_000  # the confirmations' draws start here: none is a draw of the search


def floors(task: Task) -> dict[str, dict]:
    """The floor and the floor with each cause that is no calibration's removed in turn: the pixel
    noise, the plant's imperfections (gain error, dead band, lag, delay, noise), and the stopping
    rule made ten times tighter; the overrides of each."""
    c = task.convergence
    ideal = {"plant.dead_band": 0.0, "plant.lag": 0.0, "plant.delay_steps": 0, "plant.noise": 0.0, "plant.gain_error": 0.0}
    strict = {"convergence.translation_mm": c.translation_mm / 10, "convergence.rotation_deg": c.rotation_deg / 10}
    return {"floor": {}, "floor-no-noise": {"pixel_noise": 0.0}, "floor-ideal-plant": ideal, "floor-strict-stop": strict}


@dataclass
class Study:
    """What a study found: its runs, the indices, budget.csv's rows, and per task whether the floor
    met the target."""

    store: ResultStore
    sensitivity: list[dict]
    rows: list[Row]
    target: tuple[float, float]
    yield_target: float
    floor_meets: dict[str, bool] = field(default_factory=dict)
    confirmations: dict[str, list[Job]] = field(default_factory=dict)  # each task's allocation's fresh runs

    def of(self, task: str, kind: str, source: str = "") -> Row | None:
        return next((r for r in self.rows if r.task == task and r.kind == kind and r.source == source), None)


def study(
    tasks: list[Task],
    store_path,
    target: tuple[float, float],
    workers: int,
    executor: str = "local",
    scheduler: str | None = None,
    progress=None,
    max_samples: int | None = None,
    yield_target: float = 0.95,
    cost: dict[str, float] | None = None,
) -> Study:
    """Run the Sobol designs, doubling each task's base samples until every ST's 95 % interval is
    within ±HALF_WIDTH or ``max_samples`` (default: the samples asked, no growth) is reached; then
    per task, each from draws of its own (each run its own noise): the floors, the tolerances and
    their yield; where the floor meets the target, each source's inverse sensitivity and an
    allocation meeting ``yield_target`` at the least ``cost`` (relative cost of halving a source's
    σ; 1 by default), confirmed by CONFIRMATION_RUNS fresh runs. The table's folder is held
    meanwhile: a second study there is exit 2 at once."""
    with locked(Path(store_path).parent):
        return _study(tasks, store_path, target, workers, executor, scheduler, progress, max_samples, yield_target,
                      cost or {})  # fmt: skip


def _study(tasks, store_path, target, workers, executor, scheduler, progress, max_samples, yield_target, cost):
    jobs = [j for t in tasks for j in t.sobol_jobs()]
    columns = list(dict.fromkeys(k for j in jobs for k in j.labels if k not in ("task", "sample")))
    store = ResultStore(store_path, ["task", "sample"], jobs, columns)

    def run(new: list[Job]) -> None:
        store.extend(new)
        execute(store, workers, executor, scheduler, progress and (lambda job, outcome: progress()))

    def outcomes(js: list[Job]) -> list[Outcome]:
        return [store.outcome(j) for j in js]

    def row(t: Task, kind: str, js: list[Job], **kw) -> Row:
        o = outcomes(js)
        return Row(t.name, kind, p95=p95(o), interval=p95_interval(o), runs=len(o), **kw)

    run([])
    cap = {t.name: max(max_samples or 0, t.samples) for t in tasks}
    sens = {t.name: sensitivity(t, outcomes(t.sobol_jobs()), seed=1) for t in tasks}
    while wide := [t for t in tasks
                   if t.samples < cap[t.name] and max(r["ST_conf"] for r in sens[t.name]) > HALF_WIDTH]:  # fmt: skip
        for t in wide:
            t.grow(min(2 * t.samples, cap[t.name]))
        run([j for t in wide for j in t.sobol_jobs()])
        sens.update({t.name: sensitivity(t, outcomes(t.sobol_jobs()), seed=1) for t in wide})

    at_tolerances = {t.name: t.draws("tolerances", dict.fromkeys(t.calibrations, 1.0)) for t in tasks}
    floor_jobs = {(t.name, kind): t.draws(kind, {}, extra) for t in tasks for kind, extra in floors(t).items()}
    run([*(j for js in at_tolerances.values() for j in js), *(j for js in floor_jobs.values() for j in js)])
    result = Study(store, [r for t in tasks for r in sens[t.name]], [], target, yield_target)
    for t in tasks:
        result.rows += [row(t, kind, floor_jobs[(t.name, kind)], scale=0.0) for kind in floors(t)]
        tol = at_tolerances[t.name]
        result.rows.append(row(t, "yield", tol, source="all", scale=1.0, yield_=yield_of(outcomes(tol), target)))
        result.floor_meets[t.name] = ratio(result.of(t.name, "floor").p95, target) <= 1

    for t in (t for t in tasks if not result.floor_meets[t.name] and t.compensators):
        setting, found = _compensate(t, target, run, outcomes)
        result.rows.append(found)
        if ratio(found.p95, target) <= 1:  # the rest of the study under that setting
            t.setting = setting
            result.floor_meets[t.name] = True
            tol = t.draws("tolerances", dict.fromkeys(t.calibrations, 1.0))
            run(tol)
            result.rows.append(row(t, "yield", tol, source="all", setting=t.setting_text, scale=1.0,
                                   yield_=yield_of(outcomes(tol), target)))  # fmt: skip

    searches = {}
    for t in (t for t in tasks if result.floor_meets[t.name]):
        for s in t.calibrations:
            upper = max(r["ST_hi"] for r in sens[t.name] if r["source"] == s)
            searches[(t.name, s)] = (t, Search(target), upper < NEGLIGIBLE)
    while pending := {key: k for key, (_, search, small) in searches.items() if (k := _next(search, small)) is not None}:
        run([j for (name, s), k in pending.items() for j in searches[(name, s)][0].draws(f"source-{s}-x{k:.6g}", {s: k})])
        for (name, s), k in pending.items():
            t, search, _ = searches[(name, s)]
            o = outcomes(t.draws(f"source-{s}-x{k:.6g}", {s: k}))
            search.record(k, p95(o), p95_interval(o))
    for (name, s), (t, search, small) in searches.items():
        k = search.crossing(0)
        at = _nearest(search.points, k)
        o = outcomes(t.draws(f"source-{s}-x{at:.6g}", {s: at}))
        note = "negligible: within the target at the top of the range, not searched further" if small else ""
        result.rows.append(Row(name, "source", s, t.setting_text, k, p95(o), p95_interval(o), runs=len(o),
                               scale_interval=(search.crossing(2), search.crossing(1)), note=note))  # fmt: skip

    for t in (t for t in tasks if result.floor_meets[t.name]):
        inverse = {r.source: r.scale if r.scale is not None else 0.0 for r in result.rows
                   if r.task == t.name and r.kind == "source"}  # fmt: skip
        if any(k == 0.0 for k in inverse.values()):
            result.rows.append(Row(t.name, "allocation", note=f"a source misses the target even at its smallest "
                                   f"scale searched, ×1/{1 / BOTTOM:g}: no allocation"))  # fmt: skip
            continue
        rows, result.confirmations[t.name] = _confirmed(t, inverse, cost, target, yield_target, run, outcomes)
        result.rows += rows
    return result


def candidates(lo: float, hi: float, today: float) -> list[float]:
    """The values a compensator is tried at: its range's ends, their geometric mean (arithmetic
    where the range reaches 0), today's value; whole numbers for a whole-numbered setting."""
    mid = math.sqrt(lo * hi) if lo > 0 else (lo + hi) / 2
    values = [lo, mid, hi] + ([today] if lo <= today <= hi else [])
    if isinstance(today, int):
        values = [float(round(v)) for v in values]
    return sorted(set(values))


def _compensate(t: Task, target, run, outcomes) -> tuple[dict, Row]:
    """The compensators' setting that brings the floor (every calibration perfect) within the target
    at the least cost in iterations, searched one compensator at a time from today's setting over
    `candidates` (each point its own runs: t.runs, each its own noise); where none meets the target,
    the one with the lowest floor. Returns it and its compensated-floor row."""

    def jobs(setting: dict) -> list[Job]:
        return t.draws(f"compensated-floor@{setting_text(setting)}", {}, setting)

    def cost(setting: dict) -> tuple[bool, float]:
        o = outcomes(jobs(setting))
        r = ratio(p95(o), target)
        return (r > 1, sum(x.iterations for x in o) / len(o) if r <= 1 else r)

    setting = {k: today for k, (_, _, today) in t.compensators.items()}
    for key, (lo, hi, today) in t.compensators.items():
        trials = [{**setting, key: int(v) if isinstance(today, int) else v} for v in candidates(lo, hi, today)]
        run([j for s in trials for j in jobs(s)])
        setting = min(trials, key=cost)
    o = outcomes(jobs(setting))
    meets = ratio(p95(o), target) <= 1
    note = (f"mean iterations {sum(x.iterations for x in o) / len(o):.0f}; "
            + ("the least in iterations of those searched that meet the target" if meets else
               "no setting searched meets the target: the lowest floor reached"))  # fmt: skip
    return setting, Row(t.name, "compensated-floor", "", setting_text(setting), 0.0, p95(o), p95_interval(o),
                        runs=len(o), note=note)  # fmt: skip


def _nearest(points, k: float | None) -> float:
    """The evaluated scale nearest the crossing ``k`` (in log scale), whose runs a row shows."""
    want = 1.0 if k is None else TOP if k == math.inf else max(k, 1e-9)
    return min(points, key=lambda x: abs(math.log(x / want)))


def _next(search: Search, small: bool) -> float | None:
    """The next scale of a source's search; a negligible source is run at TOP once, no more."""
    if small:
        return None if search.points else TOP
    return search.next_scale()


def _confirmed(t: Task, inverse, cost, target, yield_target, run, outcomes) -> tuple[list[Row], list[Job]]:
    """The allocation of ``inverse``, each try confirmed by CONFIRMATION_RUNS fresh runs, every
    scale tightened by SHRINK while the yield's interval's low end misses ``yield_target``: a row a
    source with its scale and the confirmation's, and the confirmation's runs."""
    margin = 1.0
    for attempt in range(CONFIRMATIONS):
        scales = allocate(inverse, cost, margin)
        js = t.draws(f"allocation-{attempt}", scales, runs=CONFIRMATION_RUNS, first=FRESH + attempt * CONFIRMATION_RUNS)
        run(js)
        o = outcomes(js)
        y = yield_of(o, target)
        if y.lo >= yield_target or attempt == CONFIRMATIONS - 1:
            note = "met" if y.lo >= yield_target else f"does not hold after {CONFIRMATIONS} tries"
            return [*(Row(t.name, "allocation", s, t.setting_text, k) for s, k in scales.items()),
                    Row(t.name, "allocation", "all", t.setting_text, None, p95(o), p95_interval(o), y, runs=len(o),
                        note=note)], js  # fmt: skip
        margin *= SHRINK**2
    raise AssertionError("unreachable")
