"""The closed loop's speed: feature-level iterations per second, and the image-level loop's frames per second.

Run: python benchmarks/bench_loop.py
Target: ≥ 5,000 feature-level iterations per second on one core (gantry6).
"""

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report

from vservo_cli.loop import run
from vservo_cli.scenario import load_scenario


def rate(name: str, images: bool, sets: list[str]) -> tuple[int, float]:
    sc = load_scenario(name, sets)
    t0 = time.perf_counter()
    r = run(sc, images=images)
    return r.iterations, r.iterations / (time.perf_counter() - t0)


def main() -> None:
    rows = []
    for name in ("paper-table2-trans", "paper-table2-full", "rov-arm6-reach"):
        n, per_s = rate(name, False, ["max_iterations=400"])
        rows.append([name, "features", n, per_s, 1e3 / per_s])
    n, per_s = rate("paper-table2-trans", True, ["max_iterations=60"])
    rows.append(["paper-table2-trans", "images (render + track)", n, per_s, 1e3 / per_s])
    report(
        "loop",
        ["scenario", "loop", "iterations", "per_second", "ms_each"],
        rows,
        target="≥ 5000 feature-level iterations per second on gantry6",
    )


if __name__ == "__main__":
    main()
