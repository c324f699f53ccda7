"""Dot tracking speed on ViSP's mire-2 (501 frames, five dots), reading included and excluded.

Run: python benchmarks/bench_tracking.py   (needs Debian's visp-images-data)
Targets: read + track of the five dots at least as fast as ViSP's C++ vpDot2 here, about 0.24 ms a
frame; read + model-based track + pose ≤ 0.2 ms a frame (issue 14; 0.8–1.0 before it on the machine
that set the target). Also the whole `vservo track … --poses` process against `track` then `pose`.
Measured on the compiled kernels beside the pure-Python ones in the same run.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import kernels, on_both_paths, report

from vservo_cli.io.sources import open_source
from vservo_cli.io.tables import read_init
from vservo_cli.names import MEASURED
from vservo_cli.pose import estimate_poses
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


def measure() -> dict[str, float]:
    """Seconds for the whole sequence: each stage in-process (best of three), and the commands."""
    target, init = load_target("mire2"), read_init(ROOT / "calib" / "mire2-init.csv")
    frames = list(open_source(PATTERN).frames)
    cam = _camera()

    def with_poses():
        results = list(track_sequence(open_source(PATTERN).frames, target, cam, init))
        used = [[s in MEASURED for s in r.status] for r in results]
        inputs = ((target.xyz[m], r.uv[m]) for r, m in zip(results, used, strict=True))
        return list(estimate_poses(inputs, cam))

    return {
        "n": len(frames),
        "read": best_of(lambda: list(open_source(PATTERN).frames)),
        "track": best_of(lambda: list(track_sequence(frames, target, None, init))),
        "read + track": best_of(
            lambda: list(track_sequence(open_source(PATTERN).frames, target, None, init))
        ),
        "track, model-based": best_of(lambda: list(track_sequence(frames, target, cam, init))),
        "read + model-based track + pose": best_of(with_poses),
        "vservo track --poses (process)": best_of(lambda: _vservo("--poses"), 2),
        "vservo track, then vservo pose (processes)": best_of(lambda: _vservo("then pose"), 2),
    }


def _vservo(how: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        common = ["--target", "mire2", "--camera", str(ROOT / "calib" / "mire2.ros.yaml")]
        track = ["vservo", "-q", "track", PATTERN, *common, "--init", str(ROOT / "calib" / "mire2-init.csv"),
                 "--out", f"{tmp}/tracks.csv"]  # fmt: skip
        if how == "--poses":
            subprocess.run([*track, "--poses", f"{tmp}/poses.csv"], check=True)
        else:
            subprocess.run(track, check=True)
            subprocess.run(
                ["vservo", "-q", "pose", f"{tmp}/tracks.csv", *common, "--out", f"{tmp}/p.csv"], check=True
            )


TARGETS_MS = {"read + track": "≤ 0.24 (ViSP vpDot2)", "read + model-based track + pose": "≤ 0.2"}


def main() -> None:
    if not Path(PATTERN % 1).exists():
        sys.exit("needs ViSP's image set: apt-get install -y visp-images-data")
    here, python = on_both_paths(__file__, measure)
    n = here.pop("n")
    python.pop("n")
    rows = [[what, here[what] / n * 1e3, python[what] / n * 1e3, TARGETS_MS.get(what, "")] for what in here]
    report(
        "tracking",
        ["what", "ms_per_frame", "ms_per_frame_python", "target_ms"],
        rows,
        frames=n,
        kernels=kernels(),
    )


def _camera():
    from vservo_cli.io.camera_file import read_camera

    return read_camera(ROOT / "calib" / "mire2.ros.yaml")


if __name__ == "__main__":
    main()
