"""The study's rounds: the Sobol designs grown until their indices are known well enough, then the
floor, the tolerances and the budget searches, every round in parallel into one resumable table."""

from pathlib import Path

from vservo_cli.experiment.sweep.executors import execute
from vservo_cli.experiment.sweep.jobs import Job, Outcome
from vservo_cli.experiment.sweep.store import ResultStore
from vservo_cli.experiment.tolerance.budget import BISECTIONS, NEGLIGIBLE, Budget, Search
from vservo_cli.experiment.tolerance.design import Task
from vservo_cli.experiment.tolerance.statistics import p95, p95_interval, sensitivity, within
from vservo_cli.io.atomic import locked

HALF_WIDTH = 0.1  # the design grows until every ST's 95 % interval is this narrow, or to its cap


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
    decided: dict[tuple[str, str], Budget | Search] = {}  # in the tasks' and their sources' order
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
                decided[(t.name, source)] = Search(t, source, target)
                decided[(t.name, source)].record(1.0, p95(at_tolerance))
    searches = {key: d for key, d in decided.items() if isinstance(d, Search)}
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
