"""Dot tracking speed on ViSP's mire-2 (501 frames, five dots), reading included and excluded.

Run: python benchmarks/bench_tracking.py   (needs Debian's visp-images-data)
Target: read + track of the five dots at least as fast as ViSP's C++ vpDot2 here, about 0.24 ms a frame.
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report

from vservo_cli.io.sources import open_source
from vservo_cli.io.tables import read_init
from vservo_cli.target import load_target
from vservo_cli.tracking import track_sequence

ROOT = Path(__file__).resolve().parent.parent
PATTERN = "/usr/share/visp-images-data/ViSP-images/mire-2/image.%04d.pgm"


def best_of(fn, runs: int = 3) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    if not Path(PATTERN % 1).exists():
        sys.exit("needs ViSP's image set: apt-get install -y visp-images-data")
    target, init = load_target("mire2"), read_init(ROOT / "calib" / "mire2-init.csv")
    frames = list(open_source(PATTERN).frames)
    n = len(frames)
    read = best_of(lambda: list(open_source(PATTERN).frames))
    only = best_of(lambda: list(track_sequence(frames, target, None, init)))
    both = best_of(lambda: list(track_sequence(open_source(PATTERN).frames, target, None, init)))
    model = best_of(lambda: list(track_sequence(frames, target, _camera(), init)))
    rows = [
        ["read", read / n * 1e3, n / read],
        ["track (image only)", only / n * 1e3, n / only],
        ["read + track", both / n * 1e3, n / both],
        ["track, model-based (pose per frame)", model / n * 1e3, n / model],
    ]
    report(
        "tracking",
        ["what", "ms_per_frame", "frames_per_s"],
        rows,
        frames=n,
        target="read + track ≤ 0.24 ms per frame (ViSP vpDot2)",
        ratio_to_target=float(np.round(both / n / 0.24e-3, 2)),
    )


def _camera():
    from vservo_cli.io.camera_file import read_camera

    return read_camera(ROOT / "calib" / "mire2.ros.yaml")


if __name__ == "__main__":
    main()
