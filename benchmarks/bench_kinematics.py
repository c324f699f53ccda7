"""Inverse geometric model: microseconds per solve, closed form and numeric (warm-started).

Run: python benchmarks/bench_kinematics.py
Targets: closed form ≤ 20 µs; numeric warm-started ≤ 200 µs median on a 6-dof arm.
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report

from vservo_cli.kinematics import fk, ik, ik_numeric, load_robot


def per_solve(robot, solve, n: int = 2000, seed: int = 1) -> tuple[float, float]:
    """Median and 90th percentile µs of one solve, over random reachable poses."""
    rng = np.random.default_rng(seed)
    times = []
    for _ in range(n):
        q = rng.uniform(robot.lower, robot.upper)
        M = fk(robot, q)
        start = np.clip(q + rng.normal(0, 0.05, robot.nq), robot.lower, robot.upper)
        t0 = time.perf_counter()
        solve(M, start)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6), float(np.percentile(times, 90) * 1e6)


def main() -> None:
    rows = []
    for name in ("gantry6", "rov-arm6"):
        robot = load_robot(name)
        rows.append(
            [name, "closed form, all branches", *per_solve(robot, lambda M, s, r=robot: ik(r, M, s)), "≤ 20"]
        )
        rows.append(
            [
                name,
                "numeric, warm start",
                *per_solve(robot, lambda M, s, r=robot: ik_numeric(r, M, s), 500),
                "≤ 200",
            ]
        )
    report("kinematics", ["robot", "solver", "median_us", "p90_us", "target_us"], rows)


if __name__ == "__main__":
    main()
