"""One run of a sweep (a scenario and its overrides) and what it gave, run here or in a worker."""

import json
import math
from collections.abc import Callable
from dataclasses import astuple, dataclass, field, fields
from pathlib import Path

from vservo_cli.core.errors import VservoError
from vservo_cli.core.names import FEATURES, IMAGES
from vservo_cli.experiment.judge import PathMeasures
from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import load_scenario

AXES = ("tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg")
PATH = tuple(f.name for f in fields(PathMeasures))  # how a run got there: path_mm … joint_margin



OUTCOME = (
    *AXES, *(f"desired_{a}" for a in AXES), "iterations", "converged", "status", "unreachable_iterations",
    "error_mm", "error_deg", "missed_frames", "mistaken_features", *PATH, *(f"true_{a}" for a in AXES),
)  # fmt: skip
# columns an older vservo's results lack: read as unknown
SINCE_LATER = ("missed_frames", "mistaken_features", *PATH, *(f"true_{a}" for a in AXES))



@dataclass(frozen=True)
class Job:
    """One run: a scenario and its overrides; ``figures`` a folder for its plots, drawn by ``plot``
    (a module-level function, so that the job pickles: ``plot(result, scenario, folder, suffix)``);
    ``images``: through the image pipeline (rendered frames, the real tracker and pose), not the
    projected dots."""

    scenario: str
    params: dict
    figures: str | None = None
    plot: Callable | None = None
    images: bool = False
    labels: dict = field(default_factory=dict)  # columns of its own (a tolerance run's task, sample, draws)

    def sets(self) -> list[str]:
        return [f"{k}={json.dumps(v)}" for k, v in self.params.items()]

    def cell(self, key: str) -> str:
        """The run's cell in a results table: a label, ``scenario``, ``set`` (every override, as
        JSON) or one varied key's value, as JSON: compared as written, so 1e-05 matches 1e-05."""
        if key in self.labels:
            v = self.labels[key]
            return v if isinstance(v, str) else _cell(v) if isinstance(v, float) else json.dumps(v)
        if key == "scenario":
            return self.scenario
        if key == "set":
            return json.dumps(self.params, sort_keys=True)
        if key == "pipeline":
            return IMAGES if self.images else FEATURES
        return json.dumps(self.params[key])



@dataclass(frozen=True)
class Outcome:
    """What one run gave: the displacements (tx_mm … rz_deg; None when the run never started), how
    it ended, and how many of its iterations had no inverse-geometric solution."""

    status: str
    converged: bool = False
    iterations: int = 0
    achieved: tuple[float, ...] | None = None
    desired: tuple[float, ...] | None = None
    unreachable_iterations: int = 0
    error_mm: float = math.nan  # the true distance from the goal (true arm, true e_M_o)
    error_deg: float = math.nan
    missed_frames: int | None = None  # frames whose tracker measured fewer features than were in view
    mistaken_features: int | None = None  # features measured more than 2 px from their true image
    path: PathMeasures = field(default_factory=PathMeasures)  # how it got there, measured truly
    true_achieved: tuple[float, ...] | None = None  # the displacement truly made (true arm, true e_M_o)

    @classmethod
    def of(cls, r) -> "Outcome":
        """From a loop result."""
        return cls(
            r.status,
            r.converged,
            r.iterations,
            None if r.achieved is None else tuple(map(float, r.achieved)),
            None if r.desired is None else tuple(map(float, r.desired)),
            r.unreachable_iterations,
            *map(float, r.true_error),
            r.missed_frames,
            r.mistaken,
            r.path,
            None if r.true_achieved is None else tuple(map(float, r.true_achieved)),
        )

    def cells(self) -> dict[str, str]:
        nan = (math.nan,) * 6
        values = [*(self.achieved or nan), *(self.desired or nan)]
        out = {k: _cell(v) for k, v in zip(OUTCOME[:12], values, strict=True)}
        return {
            **out,
            "iterations": str(self.iterations),
            "converged": str(self.converged),
            "status": self.status,
            "unreachable_iterations": str(self.unreachable_iterations),
            "error_mm": _cell(self.error_mm),
            "error_deg": _cell(self.error_deg),
            "missed_frames": "" if self.missed_frames is None else str(self.missed_frames),
            "mistaken_features": "" if self.mistaken_features is None else str(self.mistaken_features),
            **{k: _cell(v) for k, v in zip(PATH, astuple(self.path), strict=True)},
            **{f"true_{a}": _cell(v) for a, v in zip(AXES, self.true_achieved or nan, strict=True)},
        }

    @classmethod
    def from_cells(cls, row: dict[str, str]) -> "Outcome":
        """Read back from results.csv; a row that does not parse is a ValueError."""

        def axes(prefix: str) -> tuple[float, ...] | None:
            values = tuple(float(row.get(f"{prefix}{a}") or "nan") for a in AXES)
            return None if all(math.isnan(v) for v in values) else values

        if row.get("converged") not in ("True", "False") or not row.get("status"):
            raise ValueError("not a finished row")
        return cls(
            row["status"],
            row["converged"] == "True",
            int(row["iterations"]),
            axes(""),
            axes("desired_"),
            int(row.get("unreachable_iterations") or 0),
            float(row.get("error_mm") or "nan"),
            float(row.get("error_deg") or "nan"),
            int(row["missed_frames"]) if row.get("missed_frames") else None,
            int(row["mistaken_features"]) if row.get("mistaken_features") else None,
            PathMeasures(*(float(row.get(k) or "nan") for k in PATH)),
            axes("true_"),
        )



def run_one(job: Job) -> Outcome:
    """One run; a failure is an outcome with its status, never an exception."""
    try:
        sc = load_scenario(job.scenario, params=job.params)
        r = run(sc, images=job.images, compiled=job.plot is None)  # a plot reads the commands and estimates
        if job.figures and job.plot is not None:
            job.plot(r, sc, Path(job.figures), f"-{sc.name}")
        return Outcome.of(r)
    except VservoError as e:
        return Outcome(f"error: {e}"[:200])
    except Exception as e:  # the sweep records the failure and goes on
        return Outcome(f"error: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"[:200])



def run_many(jobs: list[Job]) -> list[Outcome]:
    """Several runs in one task (Dask)."""
    return [run_one(j) for j in jobs]



def _cell(v: float) -> str:
    """Shortest text that reads back as the same float: a resumed run is the run."""
    return "" if math.isnan(v) else repr(float(v))
