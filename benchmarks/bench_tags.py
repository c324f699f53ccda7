"""Tag detection and pose speed: the time a frame takes to find a target's tags (OpenCV's
ArucoDetector, then the edge-fitted corners) and pose it, and the dots' tracker beside it.

Run: python benchmarks/bench_tags.py
Target (issue 28): detection + pose ≤ 2 ms a frame at 640×480 with 4 tags (the tag plate, rendered);
also ViSP's real AprilTag.pgm (12 tags) where Debian's visp-images-data is installed. ViSP's own
vpDetectorAprilTag is not timed beside it yet: benchmarks/visp/ has no AprilTag program so far.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report, time_call

from vservo_cli.core.camera import Camera
from vservo_cli.core.geometry import from_pose
from vservo_cli.io.target_file import load_target
from vservo_cli.sim.render import RenderOptions, render
from vservo_cli.vision.pose import estimate_pose
from vservo_cli.vision.tags import TagTracker, detect_tags

APRILTAG = Path("/usr/share/visp-images-data/ViSP-images/AprilTag/AprilTag.pgm")
CAM = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)


def plate_frame() -> np.ndarray:
    """The tag plate at 0.5 m, turned a little, with the image noise of the report's runs."""
    c_M_o = from_pose(np.array([0.01, -0.02, 0.5]), np.array([0.2, 0.3, 0.05])) @ np.diag([1.0, -1.0, -1.0, 1.0])
    return render(load_target("tag-plate"), CAM, c_M_o, RenderOptions(noise=2.0, texture=20.0)).image


def per_frame(image: np.ndarray, target, tracking: bool) -> float:
    """Seconds a frame: the tags found (the whole image, or from the previous frame's region as a
    sequence has it) and the pose of every corner found."""
    tracker = TagTracker(target)
    tracker.step(image)

    def once():
        if tracking:
            uv, _, status = tracker.step(image)
            rows = [k for k, s in enumerate(status) if s == "tracked"]
            points, pixels = target.xyz[rows], uv[rows]
        else:
            found = detect_tags(image, target)
            points = np.vstack([target.xyz[4 * k : 4 * k + 4] for k, t in enumerate(target.tags) if t.id in found.corners])
            pixels = np.vstack([found.corners[t.id] for t in target.tags if t.id in found.corners])
        estimate_pose(points, pixels, CAM)

    return time_call(once)


def main() -> None:
    rows = []
    plate = load_target("tag-plate")
    image = plate_frame()
    rows.append(["tag plate, 4 tags, 640×480 (rendered)", "whole image", 1e3 * per_frame(image, plate, False), "≤ 2"])
    rows.append(["tag plate, 4 tags, 640×480 (rendered)", "previous region", 1e3 * per_frame(image, plate, True), "≤ 2"])
    if APRILTAG.exists():
        import tempfile

        import cv2

        visp = cv2.imread(str(APRILTAG), cv2.IMREAD_GRAYSCALE)
        folder = Path(tempfile.mkdtemp())
        (folder / "t.yaml").write_text("name: visp\ntags:\n" + "".join(f"  - {{id: {i}, family: 36h11, size: 0.053}}\n" for i in range(8, 20)))
        twelve = load_target(folder / "t.yaml")
        start = 1e3 * time_call(lambda: detect_tags(visp, twelve))
        rows.append(["ViSP AprilTag.pgm, 12 tags, 640×480", "detection alone, whole image", start, "—"])
    report("tags", ["image", "search", "ms_per_frame", "target_ms"], rows)


if __name__ == "__main__":
    main()
