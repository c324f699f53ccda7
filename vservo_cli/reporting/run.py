"""A run's folder, as `vservo replay` writes it: timeseries.csv, summary.json and its plots."""

import dataclasses
import json
import math
from pathlib import Path

from vservo_cli.io.atomic import write_text
from vservo_cli.io.tables import write_csv
from vservo_cli.reporting.figures import plot_run
from vservo_cli.reporting.tables import AXES


def _number(x: float) -> float | None:
    """A JSON number, None where there is none (a run that never started)."""
    return float(x) if math.isfinite(x) else None


def write_run(result, sc, out: Path, parameters: dict) -> dict:
    """A run's folder: timeseries.csv, summary.json and its plots; returns the summary. Beside the
    achieved displacement as the odometry reads it (through the believed e_M_o), the displacement the
    target truly made and the arm's true final error from its goal (the true arm, the true e_M_o)."""

    out = Path(out)
    write_csv(out / "timeseries.csv", result.series.columns, result.series.rows(), [], parameters)
    summary = {
        "scenario": sc.name,
        "set": list(parameters.get("set", [])),
        "desired": None
        if result.desired is None
        else dict(zip(AXES, map(float, result.desired), strict=True)),
        "achieved": dict(zip(AXES, map(float, result.achieved), strict=True)),  # as the odometry reads it
        "true_achieved": None  # as the target truly moved (the true arm, the true e_M_o)
        if result.true_achieved is None
        else dict(zip(AXES, map(float, result.true_achieved), strict=True)),
        "true_error": {"error_mm": _number(result.true_error[0]), "error_deg": _number(result.true_error[1])},
        "converged": result.converged,
        "iterations": result.iterations,
        "status": result.status,
        "unreachable_iterations": result.unreachable_iterations,
        "path": {k: _number(v) for k, v in dataclasses.asdict(result.path).items()},  # measured truly
    }
    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    plot_run(result, sc, out, title=f"{sc.name} {' '.join(parameters.get('set', []))}")
    return summary
