"""`vservo track --poses` on a long sequence, as a user runs it, beside ViSP's C++ doing the same.

Run: python benchmarks/bench_long_sequence.py   (needs Debian's visp-images-data; ViSP's program is
built where libvisp-dev and g++ are)
The sequence: mire-2's 501 frames played forth and back, five times each way (5 010 frames, a folder
of links). Targets (issue 36): the whole process within 1.0× ViSP's (benchmarks/visp/track_pose.cpp:
vpDot2 + vpPose; 3.70× when the issue was written), and the start-up to the first frame within 0.25 s
of `python -c pass` (a one-frame `vservo track` less the bare interpreter). Each figure is the best
of its runs, vservo's and ViSP's taken in turn in the one run, so that both see the same machine.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import report, visp_program

from vservo_cli.io.camera_file import read_camera
from vservo_cli.io.target_file import load_target

ROOT = Path(__file__).resolve().parent.parent
MIRE = Path("/usr/share/visp-images-data/ViSP-images/mire-2")
FRAMES, PASSES = 501, 10  # mire-2's frames; forth, back, forth … ten passes
ROUNDS = 3  # each process timed this many times, vservo's and ViSP's in turn


def sequence(folder: Path) -> str:
    """The long sequence as links in ``folder``; its printf pattern."""
    order = [k for p in range(PASSES) for k in (range(1, FRAMES + 1) if p % 2 == 0 else range(FRAMES, 0, -1))]
    for n, k in enumerate(order, 1):
        (folder / f"image.{n:05d}.pgm").symlink_to(MIRE / f"image.{k:04d}.pgm")
    return str(folder / "image.%05d.pgm")


def seconds(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    if not (MIRE / "image.0001.pgm").exists():
        sys.exit("needs ViSP's image set: apt-get install -y visp-images-data")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "seq").mkdir()
        pattern = sequence(tmp / "seq")
        target, cam = load_target("mire2"), read_camera(ROOT / "calib" / "mire2.ros.yaml")
        init = str(ROOT / "calib" / "mire2-init.csv")
        track = ["vservo", "-q", "track", pattern, "--target", "mire2", "--camera", str(ROOT / "calib" / "mire2.ros.yaml"),
                 "--init", init, "--out", str(tmp / "tracks.csv"), "--poses", str(tmp / "poses.csv")]  # fmt: skip
        exe = visp_program("track_pose.cpp", ["visp_vision", "visp_blob", "visp_core"], tmp)
        visp = None
        if exe is not None:
            model = tmp / "model.csv"
            model.write_text("dot,x,y,z\n" + "".join(f"{i},{x},{y},{z}\n" for i, (x, y, z) in zip(target.ids, target.xyz, strict=True)))
            visp = [str(exe), pattern, "1", str(FRAMES * PASSES), init, str(model),
                    *(repr(v) for v in (cam.px, cam.py, cam.u0, cam.v0)), str(tmp / "visp.csv")]  # fmt: skip
        subprocess.run(track, check=True)  # once before timing: the byte-code cached, the links in the page cache
        times: dict[str, list[float]] = {"vservo": [], "visp": [], "bare": [], "one frame": []}
        for _ in range(ROUNDS):
            times["vservo"].append(seconds(track))
            if visp:
                times["visp"].append(seconds(visp))
            times["bare"].append(seconds([sys.executable, "-c", "pass"]))
            times["one frame"].append(seconds([*track, "--last", "0"]))
        best = {k: min(v) for k, v in times.items() if v}
    n = FRAMES * PASSES
    startup = best["one frame"] - best["bare"]
    rows = [["vservo track --poses, whole process", best["vservo"], best["vservo"] / n * 1e3, ""],
            ["start-up to the first frame (one frame, less python -c pass)", startup, "", "≤ 0.25 s"]]  # fmt: skip
    if "visp" in best:
        rows.insert(1, ["ViSP's C++ (vpDot2 + vpPose), whole process", best["visp"], best["visp"] / n * 1e3, ""])
        rows.append(["vservo / ViSP", best["vservo"] / best["visp"], "", "≤ 1.0× (3.70× before)"])
    report("long_sequence", ["what", "s or ratio", "ms_per_frame", "target"], rows, frames=n, times=times)
    if "visp" not in best:
        print("ViSP's C++ not measured: needs Debian's libvisp-dev (apt-get install -y libvisp-dev) and g++")


if __name__ == "__main__":
    main()
