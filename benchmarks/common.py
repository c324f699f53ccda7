"""The benchmark convention: each script prints a table and writes JSON to benchmarks/results/."""

import compileall
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"

# Processes are timed as a user's installation runs them: `pip install` compiles the package's
# byte code, so the children may cache it (an environment's PYTHONDONTWRITEBYTECODE, set on some
# machines, would have every start compile vservo's sources again: 50 ms of each command here).
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
compileall.compile_dir(Path(__file__).resolve().parent.parent / "vservo_cli", quiet=1)


def time_call(fn: Callable[[], object], repeat: int = 7, min_time: float = 0.05) -> float:
    """Median seconds per call over ``repeat`` batches, each long enough to be timed reliably."""
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        if time.perf_counter() - t0 >= min_time:
            break
        n *= 2
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter() - t0) / n)
    return float(np.median(samples))


def report(name: str, columns: list[str], rows: list[list[object]], **extra: object) -> None:
    """Print ``rows`` as an aligned table and write them with the machine's description as JSON."""
    cells = [columns] + [[f"{c:.4g}" if isinstance(c, float) else str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(columns))]
    for k, r in enumerate(cells):
        print("  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)))
        if k == 0:
            print("  ".join("-" * w for w in widths))
    RESULTS.mkdir(exist_ok=True)
    out = {
        "benchmark": name,
        "machine": {
            "python": platform.python_version(),
            "processor": platform.machine(),
            "system": platform.system(),
        },
        "columns": columns,
        "rows": rows,
        **extra,
    }
    (RESULTS / f"{name}.json").write_text(json.dumps(out, indent=2) + "\n")
    print(f"\nwrote {RESULTS / (name + '.json')}")


_CHILD = "_VSERVO_BENCH_PURE_CHILD"


def on_both_paths(script: str, measure: Callable[[], dict[str, float]]) -> tuple[dict, dict]:
    """``measure()`` here, on the compiled kernels, and in a child process on their pure-Python
    references (VSERVO_PURE_PYTHON=1: vservo_cli/kernels/python.py), both in the same run.
    In that child this prints the figures as JSON and exits."""
    if os.environ.get(_CHILD):
        print(json.dumps(measure()))
        sys.exit(0)
    here = measure()
    env = {**os.environ, "VSERVO_PURE_PYTHON": "1", _CHILD: "1"}
    child = subprocess.run(
        [sys.executable, script, *sys.argv[1:]], env=env, capture_output=True, text=True, check=True
    )
    return here, json.loads(child.stdout.strip().splitlines()[-1])


def kernels() -> str:
    """Which kernels this process runs, for the tables' headers."""
    from vservo_cli import kernels as k

    return "compiled" if k.active() == "compiled" else "pure Python (the extension is not built)"


VISP_SOURCES = Path(__file__).resolve().parent / "visp"


def visp_program(source: str, libraries: list[str], build_dir: Path) -> Path | None:
    """benchmarks/visp/<source> compiled against Debian's libvisp-dev (its headers live under the
    multiarch include directory), or None where ViSP or a C++ compiler is missing."""
    try:
        arch = subprocess.run(["gcc", "-print-multiarch"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return None
    include = Path("/usr/include") / arch
    if not (include / "visp3" / "core" / "vpConfig.h").exists():
        return None
    exe = build_dir / Path(source).stem
    cmd = ["g++", "-O2", "-o", str(exe), str(VISP_SOURCES / source), f"-I{include}"]
    built = subprocess.run([*cmd, *(f"-l{lib}" for lib in libraries)], capture_output=True, text=True)
    return exe if built.returncode == 0 else None
