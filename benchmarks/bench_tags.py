"""Tag detection and pose speed: the time a frame takes to find a target's tags (OpenCV's
ArucoDetector, then the edge-fitted corners) and pose it, and the dots' tracker beside it.

Run: python benchmarks/bench_tags.py
Target (issue 28): detection + pose ≤ 2 ms a frame at 640×480 with 4 tags (the tag plate, rendered);
also ViSP's real AprilTag.pgm (12 tags) where Debian's visp-images-data is installed. Where Debian's
libvisp-dev is installed, ViSP's own vpDetectorAprilTag (detection and each tag's pose,
benchmarks/visp/apriltag_pose.cpp) is timed on the same images beside it.
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report, time_call, visp_program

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


def visp_ms(program: Path | None, image: Path, size: float, cam: tuple[float, float, float, float]) -> float | None:
    """ViSP's vpDetectorAprilTag on ``image``: the median milliseconds of 21 detections with poses."""
    if program is None:
        return None
    out = subprocess.run([str(program), str(image), str(size), *map(str, cam), "21"], capture_output=True, text=True)
    return float(out.stdout.split()[0]) if out.returncode == 0 else None


def main() -> None:
    import cv2

    folder = Path(tempfile.mkdtemp())
    program = visp_program("apriltag_pose.cpp", ["visp_detection", "visp_core"], folder)
    rows = []
    plate = load_target("tag-plate")
    image = plate_frame()
    cv2.imwrite(str(folder / "plate.pgm"), image)
    visp = visp_ms(program, folder / "plate.pgm", 0.04, (CAM.px, CAM.py, CAM.u0, CAM.v0))
    rows.append(["tag plate, 4 tags, 640×480 (rendered)", "whole image", 1e3 * per_frame(image, plate, False), visp, "≤ 2"])
    rows.append(["tag plate, 4 tags, 640×480 (rendered)", "previous region", 1e3 * per_frame(image, plate, True), visp, "≤ 2"])
    if APRILTAG.exists():
        pgm = cv2.imread(str(APRILTAG), cv2.IMREAD_GRAYSCALE)
        (folder / "t.yaml").write_text("name: visp\ntags:\n" + "".join(f"  - {{id: {i}, family: 36h11, size: 0.053}}\n" for i in range(8, 20)))
        twelve = load_target(folder / "t.yaml")
        theirs = visp_ms(program, APRILTAG, 0.053, (615.1674805, 615.1675415, 312.1889954, 243.4373779))
        rows.append(["ViSP AprilTag.pgm, 12 tags, 640×480", "whole image, detection alone",
                     1e3 * time_call(lambda: detect_tags(pgm, twelve)), theirs, "—"])  # fmt: skip
    report("tags", ["image", "search", "ms_per_frame", "visp_ms_per_frame", "target_ms"], rows,
           visp="vpDetectorAprilTag, detection and poses" if program else "libvisp-dev not installed")  # fmt: skip


if __name__ == "__main__":
    main()
