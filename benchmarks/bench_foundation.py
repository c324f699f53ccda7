"""Start-up time of `vservo --help` and the cost of the geometry primitives.

Run: python benchmarks/bench_foundation.py
Target: `vservo --help` ≤ 40 ms beyond `python -c pass` on the same machine (issue 29; 80-120 ms when
it was written), both with byte code cached as an installation has it.
"""

import shutil
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from common import report, time_call

from vservo_cli.core.geometry import L_omega, compose, from_pose, inverse, rotation, thetau


def process_times(a: list[str], b: list[str], runs: int = 31) -> tuple[float, float, float]:
    """Median wall times of fresh processes of ``a`` and of ``b``, and the median of their
    differences, the two run in turn (the machine's drift falls on both alike)."""
    samples = []
    for _ in range(runs):
        pair = []
        for cmd in (a, b):
            t0 = time.perf_counter()
            subprocess.run(cmd, capture_output=True, check=True)
            pair.append(time.perf_counter() - t0)
        samples.append(pair)
    x = np.array(samples)
    return float(np.median(x[:, 0])), float(np.median(x[:, 1])), float(np.median(x[:, 1] - x[:, 0]))


def help_command() -> list[str]:
    """`vservo --help` through the console script (pyenv's shims are shell scripts: the real entry
    point beside the interpreter)."""
    real = __import__("pathlib").Path(sys.executable).with_name("vservo")
    if real.exists():
        return [str(real), "--help"]
    exe = shutil.which("vservo")
    return [exe, "--help"] if exe else [sys.executable, "-m", "vservo_cli", "--help"]


def main() -> None:
    tu = np.array([0.3, -0.5, 1.1])
    R = rotation(tu)
    M = from_pose(np.array([0.1, 0.2, 0.3]), tu)
    bare, whole, beyond = process_times([sys.executable, "-c", "pass"], help_command())
    rows = [
        ["python -c pass (process)", bare * 1e3, "ms", ""],
        ["vservo --help (process)", whole * 1e3, "ms", ""],
        ["vservo --help beyond python -c pass", beyond * 1e3, "ms", "≤ 40"],
    ]
    for name, fn in [
        ("rotation(θu)", lambda: rotation(tu)),
        ("thetau(R)", lambda: thetau(R)),
        ("from_pose(t, θu)", lambda: from_pose(tu, tu)),
        ("inverse(M)", lambda: inverse(M)),
        ("compose(M, M, M)", lambda: compose(M, M, M)),
        ("L_omega(θu)", lambda: L_omega(tu)),
    ]:
        rows.append([name, time_call(fn) * 1e6, "µs", ""])
    report("foundation", ["what", "time", "unit", "target"], rows)


if __name__ == "__main__":
    main()
