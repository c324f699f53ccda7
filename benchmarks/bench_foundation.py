"""Start-up time of `vservo --help` and the cost of the geometry primitives.

Run: python benchmarks/bench_foundation.py
Target: `vservo --help` ≤ 0.10 s (issue 14; heavy libraries are imported only by the commands that use them).
"""

import shutil
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from common import report, time_call

from vservo_cli.core.geometry import L_omega, compose, from_pose, inverse, rotation, thetau


def help_time(runs: int = 10) -> float:
    """Median wall time of a fresh `vservo --help` process (the console script, not a shell shim)."""
    exe = shutil.which("vservo") or sys.executable
    cmd = [exe, "--help"] if exe != sys.executable else [sys.executable, "-m", "vservo_cli", "--help"]
    # pyenv's shims are shell scripts; time the real entry point beside the interpreter.
    real = __import__("pathlib").Path(sys.executable).with_name("vservo")
    if real.exists():
        cmd = [str(real), "--help"]
    samples = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True)
        samples.append(time.perf_counter() - t0)
    return float(np.median(samples))


def main() -> None:
    tu = np.array([0.3, -0.5, 1.1])
    R = rotation(tu)
    M = from_pose(np.array([0.1, 0.2, 0.3]), tu)
    rows = [["vservo --help (process)", help_time() * 1e3, "ms", "≤ 100"]]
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
