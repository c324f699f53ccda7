"""Pose estimation: accuracy against the Cramér–Rao bound, and microseconds per frame.

Run: python benchmarks/bench_pose.py [--frames 1000]
Targets: RMS translation and rotation errors of dementhon-lm within 5 % of the Cramér–Rao bound;
a warm-started 4-dot pose in ≤ 10 µs in-process (issue 14; ViSP's C++ Lowe took 15–24 µs then), measured
on the compiled kernels beside the pure-Python ones in the same run, and beside ViSP's vpPose (Lowe,
warm) built from benchmarks/visp/pose_speed.cpp where Debian's libvisp-dev is installed.
"""

import argparse
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import kernels, on_both_paths, report, time_call, visp_program

from vservo_cli.core.camera import Camera, project
from vservo_cli.core.geometry import from_pose, thetau
from vservo_cli.vision.pose import cramer_rao, estimate_pose

CAM = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)
C_M_O = from_pose(np.array([0.03, -0.02, 0.9]), np.array([0.3, -0.4, 0.2]))


def target(n: int, planar: bool, rng) -> np.ndarray:
    a = 2 * np.pi * (np.arange(n) + rng.uniform(-0.25, 0.25, n)) / n
    r = rng.uniform(0.04, 0.08, n)
    z = np.zeros(n) if planar else rng.uniform(-0.05, 0.05, n)
    return np.stack([r * np.cos(a), r * np.sin(a), z], axis=1)


def efficiency(planar: bool, frames: int, sigma: float = 0.5) -> list:
    rng = np.random.default_rng(11)
    o_P = target(8, planar, rng)
    clean = project(CAM, o_P @ C_M_O[:3, :3].T + C_M_O[:3, 3])
    errs = []
    for _ in range(frames):
        r = estimate_pose(o_P, clean + rng.normal(0, sigma, clean.shape), CAM)
        errs.append(
            (
                np.linalg.norm(r.c_M_o[:3, 3] - C_M_O[:3, 3]),
                np.linalg.norm(thetau(r.c_M_o[:3, :3].T @ C_M_O[:3, :3])),
            )
        )
    crb = cramer_rao(o_P, C_M_O, CAM, sigma)
    rms_t, rms_r = np.sqrt(np.mean(np.square(errs), axis=0))
    bound_t, bound_r = math.sqrt(np.trace(crb[:3, :3])), math.sqrt(np.trace(crb[3:, 3:]))
    return [
        "planar" if planar else "non-planar",
        frames,
        rms_t * 1e3,
        bound_t * 1e3,
        rms_t / bound_t,
        math.degrees(rms_r),
        math.degrees(bound_r),
        rms_r / bound_r,
    ]


def speed() -> dict[str, float]:
    """µs per pose, warm-started and from scratch, for 4, 8 and 20 dots; OpenCV's for comparison."""
    out = {}
    for n in (4, 8, 20):
        rng = np.random.default_rng(n)
        o_P = target(n, True, rng)
        uv = project(CAM, o_P @ C_M_O[:3, :3].T + C_M_O[:3, 3]) + rng.normal(0, 0.3, (n, 2))
        out[f"warm {n}"] = 1e6 * time_call(lambda o_P=o_P, uv=uv: estimate_pose(o_P, uv, CAM, previous=C_M_O))
        out[f"scratch {n}"] = 1e6 * time_call(lambda o_P=o_P, uv=uv: estimate_pose(o_P, uv, CAM))
        out[f"cv2 sqpnp {n}"] = 1e6 * time_call(
            lambda o_P=o_P, uv=uv: cv2.solvePnP(o_P, uv, CAM.K, None, flags=cv2.SOLVEPNP_SQPNP)
        )
    return out


def visp_lowe() -> dict[int, float]:
    """µs of ViSP's warm-started vpPose (Lowe) for 4, 8 and 20 points (benchmarks/visp/pose_speed.cpp),
    or nothing where ViSP is not installed."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        exe = visp_program("pose_speed.cpp", ["visp_vision", "visp_core"], Path(tmp))
        if exe is None:
            return {}
        return {n: float(subprocess.run([str(exe), str(n)], capture_output=True, text=True, check=True).stdout)
                for n in (4, 8, 20)}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1000, help="noisy frames per accuracy row")
    args = ap.parse_args()
    here, python = on_both_paths(__file__, speed)
    visp = visp_lowe()
    rows = [
        [n, here[f"warm {n}"], python[f"warm {n}"], here[f"scratch {n}"], python[f"scratch {n}"],
         here[f"cv2 sqpnp {n}"], visp.get(n, ""), "≤ 10" if n == 4 else ""]
        for n in (4, 8, 20)
    ]  # fmt: skip
    report(
        "pose_speed",
        [
            "points",
            "warm_us",
            "warm_us_python",
            "scratch_us",
            "scratch_us_python",
            "cv2_sqpnp_us",
            "visp_lowe_us",
            "target_warm_us",
        ],
        rows,
        kernels=kernels(),
        target="warm 4-dot pose ≤ 10 µs (issue 14; 230–290 µs before it on the machine that set the target)",
    )
    if not visp:
        print(
            "ViSP's vpPose not measured: needs Debian's libvisp-dev (apt-get install -y libvisp-dev) and g++"
        )
    print()
    acc = [efficiency(False, args.frames), efficiency(True, args.frames)]
    report(
        "pose_accuracy",
        ["target", "frames", "rms_t_mm", "crb_t_mm", "ratio_t", "rms_r_deg", "crb_r_deg", "ratio_r"],
        acc,
        sigma_px=0.5,
        target_ratio="within 5 % of 1",
    )


if __name__ == "__main__":
    main()
