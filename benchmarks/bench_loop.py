"""The closed loop's speed: feature-level iterations per second, and the image-level loop's frames per second.

Run: python benchmarks/bench_loop.py
Targets (issue 14): ≥ 5,000 feature-level iterations per second on one core, set-up included
(800–1300 before it on the machine that set the target; the rows "compiled loop" run the iterations
in one compiled call, as sweeps and studies do, issue 36), and ≥ 150 image-level frames per second
(30 before); behind a flat or a dome port (issue 27), ≥ 30 image-level frames per second, in clear
and turbid water, the in-air belief and the refractive one (each pose through the port). Measured
on the compiled kernels beside the pure-Python ones in the same run.
"""

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import kernels, on_both_paths, report

from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import load_scenario

LOOPS = {"features": "features", "compiled": "features, compiled loop", "images": "images (render + track)"}


def rate(name: str, loop: str, sets: list[str]) -> tuple[int, float]:
    sc = load_scenario(name, sets)
    t0 = time.perf_counter()
    r = run(sc, images=loop == "images", compiled=loop == "compiled")
    return r.iterations, r.iterations / (time.perf_counter() - t0)


RUNS = [
    ("paper-table2-trans", "features", ["max_iterations=400"]),
    ("paper-table2-full", "features", ["max_iterations=400"]),
    ("rov-arm6-reach", "features", ["max_iterations=400"]),
    ("paper-table2-trans", "compiled", ["max_iterations=400"]),
    ("paper-table2-full", "compiled", ["max_iterations=400"]),
    ("rov-arm6-reach", "compiled", ["max_iterations=400"]),
    ("paper-table2-trans", "images", ["max_iterations=60"]),
    ("underwater-table2-trans-flat", "images", ["max_iterations=60"]),
    ("underwater-table2-trans-dome", "images", ["max_iterations=60"]),
    ("underwater-table2-trans-flat-turbid", "images", ["max_iterations=60"]),
    ("underwater-table2-trans-flat-refractive", "images", ["max_iterations=60"]),
    ("underwater-table2-trans-dome-refractive", "images", ["max_iterations=60"]),
]


def measure() -> dict[str, list]:
    rate("paper-table2-trans", "features", ["max_iterations=5"])  # imports and first calls, not counted
    return {f"{name} {loop}": list(rate(name, loop, sets)) for name, loop, sets in RUNS}


def main() -> None:
    here, python = on_both_paths(__file__, measure)
    rows = []
    for name, loop, _ in RUNS:
        (n, per_s), (_, per_s_python) = here[f"{name} {loop}"], python[f"{name} {loop}"]
        target = ("≥ 30" if name.startswith("underwater") else "≥ 150") if loop == "images" else "≥ 5000"
        rows.append([name, LOOPS[loop], n, per_s, per_s_python, target])
    report(
        "loop",
        ["scenario", "loop", "iterations", "per_second", "per_second_python", "target"],
        rows,
        kernels=kernels(),
    )


if __name__ == "__main__":
    main()
