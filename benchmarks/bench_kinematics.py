"""Inverse geometric model: microseconds per solve, closed form and numeric (warm-started).

Run: python benchmarks/bench_kinematics.py
Targets (issue 14): closed form with its branch selection ≤ 8 µs on gantry6 and ≤ 20 µs on
rov-arm6 (33 and 52 µs before it on the machine that set them); numeric warm-started ≤ 200 µs.
Measured on the compiled kernels beside the pure-Python ones (the code before them) in one run.
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import kernels, on_both_paths, report

from vservo_cli.robot.ik import ik, ik_numeric
from vservo_cli.robot.model import fk, load_robot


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


TARGET_US = {"gantry6": 8, "rov-arm6": 20}


def measure() -> dict[str, float]:
    out = {}
    for name in ("gantry6", "rov-arm6"):
        robot = load_robot(name)
        out[f"{name} closed"] = per_solve(robot, lambda M, s, r=robot: ik(r, M, s))
        out[f"{name} numeric"] = per_solve(robot, lambda M, s, r=robot: ik_numeric(r, M, s), 500)
    return out


def main() -> None:
    here, python = on_both_paths(__file__, measure)
    rows = []
    for name in ("gantry6", "rov-arm6"):
        for solver, key, target in (
            ("closed form, all branches", "closed", f"≤ {TARGET_US[name]}"),
            ("numeric, warm start", "numeric", "≤ 200"),
        ):
            k = f"{name} {key}"
            rows.append([name, solver, *here[k], *python[k], target])
    report(
        "kinematics",
        ["robot", "solver", "median_us", "p90_us", "median_us_python", "p90_us_python", "target_us"],
        rows,
        kernels=kernels(),
    )


if __name__ == "__main__":
    main()
