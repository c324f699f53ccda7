"""The rig calibration's covariance against repeated calibrations: is its σ the σ you get?

Run: python benchmarks/bench_rig_calibration.py [--seeds 24] [--workers 2]
Each seed is a whole calibration as a user makes it: `vservo synth rig-calibration` (rendered
images, the seed's noise) → `track` → `pose` → `calibrate rig`. Over the seeds it compares, for each
of the 12 rig parameters, the scatter of the fitted rig with the σ its covariance predicted
(target: within 30 %), and reports the error from the truth that all seeds share (the pose
pipeline's bias, which no covariance of one run can see). About 25 s per seed and core.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report

from vservo_cli.core.geometry import inverse, to_pose
from vservo_cli.io.rig_file import read_rig
from vservo_cli.robot.calibration import RIG_PARAMETERS


def calibrate(seed: int, root: Path) -> tuple[np.ndarray, np.ndarray]:
    """One seed's calibration: the fitted rig's error from the truth and its covariance's σ."""
    d = root / f"seed{seed}"
    steps = [
        ["synth", "rig-calibration", "--set", f"seed={seed}", "--out", d],
        ["track", d / "recording.mcap", "--target", d / "target.yaml", "--camera", d / "camera.yaml",
         "--out", d / "tracks.csv"],
        ["pose", d / "tracks.csv", "--target", d / "target.yaml", "--camera", d / "camera.yaml",
         "--out", d / "poses.csv"],
        ["calibrate", "rig", d / "poses.csv", "--joints", d / "truth_joints.csv", "--robot", "gantry6",
         "--rig", d / "rig.yaml", "--pantilt", d / "pantilt.csv", "--out", d / "fitted-rig.yaml"],
    ]  # fmt: skip
    for args in steps:
        subprocess.run(["vservo", "-q", *map(str, args)], check=True, capture_output=True)
    truth, fitted = read_rig(d / "rig.yaml"), read_rig(d / "fitted-rig.yaml")
    error = np.concatenate(
        [*to_pose(inverse(truth.pt_M_m) @ fitted.pt_M_m), *to_pose(inverse(truth.e_M_o) @ fitted.e_M_o)]
    )
    meta = json.loads((d / "fitted-rig.meta.json").read_text())
    return error, np.sqrt(np.diag(np.array(meta["covariance"]["matrix"])))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=24, help="calibrations to repeat (first seed 1)")
    ap.add_argument("--workers", type=int, default=2, help="calibrations at once")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(args.workers) as pool:
        done = list(pool.map(lambda s: calibrate(s, Path(tmp)), range(1, args.seeds + 1)))
    errors, sigmas = np.array([e for e, _ in done]), np.array([s for _, s in done])
    scatter = errors.std(axis=0, ddof=1)
    predicted = np.sqrt(np.mean(sigmas**2, axis=0))
    bias = errors.mean(axis=0)
    unit = [1e3] * 3 + [float(np.degrees(1))] * 3
    rows = [
        [name, "mm" if ".t." in name else "deg", float(scatter[i] * u), float(predicted[i] * u),
         float(scatter[i] / predicted[i]), float(bias[i] * u), float(abs(bias[i]) / predicted[i])]
        for i, (name, u) in enumerate(zip(RIG_PARAMETERS, unit * 2, strict=True))
    ]  # fmt: skip
    ratio = scatter / predicted
    verdict = "holds" if np.all(np.abs(ratio - 1) <= 0.3) else "does not hold"
    report(
        "rig_calibration",
        ["parameter", "unit", "scatter", "sigma_cov", "scatter/sigma", "shared_bias", "|bias|/sigma"],
        rows,
        seeds=args.seeds,
        target="scatter within 30 % of the covariance's σ for every parameter",
        verdict=verdict,
    )
    print(f"\nscatter/σ {ratio.min():.2f}–{ratio.max():.2f} over {args.seeds} seeds: within 30 % {verdict}")
    print(
        f"the error all seeds share is up to {np.max(np.abs(bias) / predicted):.1f} σ: "
        "a bias of the pose pipeline that the covariance of one calibration does not contain"
    )


if __name__ == "__main__":
    main()
