"""Dot tracking speed on ViSP's mire-2 (501 frames, five dots), reading included and excluded.

Run: python benchmarks/bench_tracking.py   (needs Debian's visp-images-data)
Targets: read + track of the five dots at least as fast as ViSP's C++ vpDot2 here, about 0.24 ms a
frame; read + model-based track + pose ≤ 0.30 ms a frame (issue 29; 0.68 when it was written, 0.8–1.0
before issue 14). Also the whole `vservo track … --poses` process against `track` then `pose`,
and against ViSP's own C++ doing the same (benchmarks/visp/track_pose.cpp: vpDot2 and vpPose), built
here where Debian's libvisp-dev is installed: ≤ 2× its time (4.0× when issue 29 was written, 8.7× before
issue 14), with the poses of the two compared. Measured on the compiled kernels beside the pure-Python ones in the same run.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import kernels, on_both_paths, report, visp_program

from vservo_cli.core.names import MEASURED
from vservo_cli.io.recording import open_source
from vservo_cli.io.tables import read_init
from vservo_cli.io.target_file import load_target
from vservo_cli.vision.pose import estimate_poses
from vservo_cli.vision.tracking import track_sequence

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


COMMON = ["--target", "mire2", "--camera", str(ROOT / "calib" / "mire2.ros.yaml")]


def _track_command(tmp: str, poses: bool) -> list[str]:
    """`vservo track` on mire-2 into tmp/tracks.csv, and with ``poses`` its poses into tmp/poses.csv."""
    track = ["vservo", "-q", "track", PATTERN, *COMMON, "--init", str(ROOT / "calib" / "mire2-init.csv"),
             "--out", f"{tmp}/tracks.csv"]  # fmt: skip
    return [*track, "--poses", f"{tmp}/poses.csv"] if poses else track


def _vservo(how: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        if how == "--poses":
            subprocess.run(_track_command(tmp, poses=True), check=True)
        else:
            subprocess.run(_track_command(tmp, poses=False), check=True)
            subprocess.run(
                ["vservo", "-q", "pose", f"{tmp}/tracks.csv", *COMMON, "--out", f"{tmp}/p.csv"], check=True
            )


TARGETS_MS = {"read + track": "≤ 0.24 (ViSP vpDot2)", "read + model-based track + pose": "≤ 0.30"}


def against_visp(vservo_s: float) -> dict[str, float] | None:
    """Seconds of ViSP's whole process on mire-2 (best of three), their ratio to ``vservo_s`` (the
    table's `vservo track --poses` process), and how far apart the two's poses are (mm, degrees:
    median and worst); None without ViSP."""
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        exe = visp_program("track_pose.cpp", ["visp_vision", "visp_blob", "visp_core"], Path(tmp))
        if exe is None:
            return None
        target, cam = load_target("mire2"), _camera()
        model = Path(tmp) / "model.csv"
        model.write_text(
            "dot,x,y,z\n"
            + "".join(f"{i},{x},{y},{z}\n" for i, (x, y, z) in zip(target.ids, target.xyz, strict=True))
        )
        n = len(list(open_source(PATTERN).frames))
        args = [str(exe), PATTERN, "1", str(n), str(ROOT / "calib" / "mire2-init.csv"), str(model)]
        args += [repr(v) for v in (cam.px, cam.py, cam.u0, cam.v0)] + [f"{tmp}/visp.csv"]
        visp = best_of(lambda: subprocess.run(args, check=True))
        subprocess.run(_track_command(tmp, poses=True), check=True)  # its poses, to compare
        a = np.genfromtxt(f"{tmp}/visp.csv", delimiter=",", names=True)
        b = np.genfromtxt(f"{tmp}/poses.csv", delimiter=",", names=True, dtype=None, encoding=None)
        dt = np.linalg.norm([a[k] - b[k] for k in ("tx", "ty", "tz")], axis=0) * 1e3
        dr = np.degrees(np.linalg.norm([a[k] - b[k] for k in ("tux", "tuy", "tuz")], axis=0))
    return {"frames": n, "visp_s": visp, "vservo_s": vservo_s, "ratio": vservo_s / visp, "mm_median": float(np.median(dt)),
            "mm_max": float(dt.max()), "deg_median": float(np.median(dr)), "deg_max": float(dr.max())}  # fmt: skip


def main() -> None:
    if not Path(PATTERN % 1).exists():
        sys.exit("needs ViSP's image set: apt-get install -y visp-images-data")
    here, python = on_both_paths(__file__, measure)
    n = here.pop("n")
    python.pop("n")
    rows = [[what, here[what] / n * 1e3, python[what] / n * 1e3, TARGETS_MS.get(what, "")] for what in here]
    visp = against_visp(here["vservo track --poses (process)"])
    if visp is not None:
        rows.append(["ViSP's C++ (vpDot2 + vpPose), process", visp["visp_s"] / n * 1e3, "", ""])
    report(
        "tracking",
        ["what", "ms_per_frame", "ms_per_frame_python", "target_ms"],
        rows,
        frames=n,
        kernels=kernels(),
        visp=visp,
    )
    if visp is None:
        print("ViSP's C++ not measured: needs Debian's libvisp-dev (apt-get install -y libvisp-dev) and g++")
    else:
        print(
            f"vservo track --poses / ViSP's C++, whole processes: {visp['ratio']:.2f}× (target ≤ 2×); their"
            f" poses differ by {visp['mm_median']:.2f} mm, {visp['deg_median']:.3f}° (median),"
            f" {visp['mm_max']:.2f} mm, {visp['deg_max']:.3f}° (worst)"
        )


def _camera():
    from vservo_cli.io.camera_file import read_camera

    return read_camera(ROOT / "calib" / "mire2.ros.yaml")


if __name__ == "__main__":
    main()
