"""`vservo calibrate`: intrinsic calibration of the camera."""

from pathlib import Path
from typing import Literal

import typer

from vservo_cli.cli.common import (
    all_or_nothing,
    emit_json,
    finite,
    info,
    parse_locks,
    refuse_folder_outputs,
    refuse_overwriting_inputs,
)
from vservo_cli.core.errors import VservoError
from vservo_cli.core.files import resolved

app = typer.Typer(help="Calibrate the camera.", no_args_is_help=True)


@app.command("intrinsics")
@all_or_nothing
def intrinsics(
    images: list[Path] = typer.Argument(
        ..., metavar="IMAGES...", help="Images of the pattern (files or folders)."
    ),
    pattern: Literal["chessboard", "circles", "acircles"] = typer.Option(
        ..., help="chessboard, circles (symmetric grid) or acircles (asymmetric)."
    ),
    rows: int = typer.Option(
        ..., help="Inner corners per column (chessboard) or circles per column (grids)."
    ),
    cols: int = typer.Option(..., help="Inner corners per row (chessboard) or circles per row (grids)."),
    spacing: float = typer.Option(
        ..., callback=finite, help="Corner or circle spacing in metres (acircles: half the in-row gap)."
    ),
    out: Path = typer.Option(..., help="Camera file to write."),
    fmt: Literal["ros", "opencv", "visp"] = typer.Option(
        "ros", "--format", help="ros, opencv (.xml or .yaml by --out) or visp."
    ),
    distortion: Literal["none", "radial", "plumb_bob", "rational", "visp"] = typer.Option(
        "plumb_bob",
        help="none, radial (k1 k2), plumb_bob (k1 k2 p1 p2 k3), rational, or visp (ViSP's kud, kdu: "
        "k1 alone fitted, kdu its inverse).",
    ),
    model: Literal["pinhole", "fisheye"] = typer.Option(
        "pinhole", help="pinhole (with --distortion's terms) or fisheye: the equidistant (Kannala-Brandt) lens "
        "of cv2.fisheye, k1-k4 (written as ROS's equidistant, OpenCV's fisheye_model, ViSP's "
        "ProjWithKannalaBrandtDistortion).",
    ),
    overlay: Path | None = typer.Option(None, help="Folder for each image with the detected pattern drawn."),
    camera_name: str = typer.Option(
        "camera", help="The camera's name in the file (ROS camera_name, ViSP <name>)."
    ),
    housing: Literal["flat", "dome"] | None = typer.Option(
        None, help="Under water: calibrate the port the images were taken through — flat (its distance d0 "
        "and normal) or dome (the camera centre's offset from its centre); needs --in-air.",
    ),
    in_air: Path | None = typer.Option(
        None, "--in-air", metavar="CAMERA", help="With --housing: the camera's in-air calibration, whose "
        "intrinsics are kept (a housing block of the same kind in it is the fit's start and its fixed parts).",
    ),
    medium_index: float | None = typer.Option(None, min=1.0, max=2.0, callback=finite, help="With --housing: the water's index (default 1.333)."),
    glass_index: float | None = typer.Option(None, min=1.0, max=3.0, callback=finite, help="With --housing: the port glass's index (default 1.49)."),
    thickness: float | None = typer.Option(None, min=0.0, max=0.2, callback=finite, help="With --housing: the port's glass thickness, m (default 0.01)."),
    radius: float | None = typer.Option(None, min=0.001, max=1.0, callback=finite, help="With --housing dome: the dome's inner radius, m (default 0.05)."),
    layers: str | None = typer.Option(None, metavar="T:N,…", help="With --housing flat: a port of several "
        "parallel layers, each THICKNESS:INDEX (m, its index) from the camera out, the glass first; instead of "
        "--thickness and --glass-index. E.g. 0.008:1.49,0.003:1.52."),
    refine_intrinsics: bool = typer.Option(False, "--refine-intrinsics", help="With --housing: fit px, py, u0 and v0 "
        "with the port (the camera written with them) rather than keep --in-air's; either way their shift from "
        "--in-air's is reported, and warned of beyond 4σ."),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Calibrate px, py, u0, v0 and distortion from views of a planar pattern; or, under water with
    --housing, the port in front of a camera calibrated in air.

    Prints the intrinsics (or the housing) with their standard deviations, the RMS reprojection
    error overall and per image, and which images were rejected and why. Fewer than 3 usable images
    is exit 1. With --housing the intrinsics and distortion of --in-air are kept (--distortion does
    not apply) and the housing is written into the camera file's housing block (ros or opencv), its
    covariance into the .meta.json.

    \b
    Example:
      vservo calibrate intrinsics /usr/share/visp-images-data/ViSP-images/calibration/grid36-0*.pgm
      --pattern circles --rows 6 --cols 6 --spacing 0.034 --out camera.yaml
    A fisheye lens:
      vservo calibrate intrinsics views/ --pattern chessboard --rows 6 --cols 9 --spacing 0.025
      --model fisheye --out fisheye.yaml
    Under water (a set `vservo synth calibration` made):
      vservo calibrate intrinsics tank/images --pattern chessboard --rows 24 --cols 32 --spacing 0.0025
      --housing flat --in-air tank/camera_in_air.yaml --out camera_flat.yaml
    """
    from vservo_cli.experiment.calibrate import calibrate_camera_files, calibrate_housing_files
    from vservo_cli.io import images as image_files
    from vservo_cli.vision.calibration import Board

    if model == "fisheye" and distortion != "plumb_bob":
        raise VservoError(f"--distortion {distortion} is a pinhole's: a fisheye's lens is its k1-k4 (--model fisheye alone)")
    if model == "fisheye" and housing is not None:
        raise VservoError("--model fisheye calibrates a camera in air; --housing keeps --in-air's model")
    distortion = "fisheye" if model == "fisheye" else distortion
    if (housing is None) != (in_air is None):
        raise VservoError("--housing and --in-air go together: the port is calibrated in front of an in-air calibration")
    if refine_intrinsics and housing is None:
        raise VservoError("--refine-intrinsics refines the in-air intrinsics with a port: it needs --housing and --in-air")
    refuse_folder_outputs(overlay)
    board = Board(pattern, rows, cols, spacing)
    views = image_files.expand(images)
    refuse_overwriting_inputs(out, *views, in_air)
    if overlay is not None and resolved(overlay) in {resolved(v).parent for v in views}:
        raise VservoError(f"--overlay {overlay}: that folder holds the images calibrated from; draw them elsewhere")
    parameters = {"pattern": pattern, "rows": rows, "cols": cols, "spacing": spacing, "distortion": distortion,
                  "format": fmt}  # fmt: skip
    if housing is not None:
        fixed = {"medium_index": medium_index, "glass_index": glass_index, "thickness": thickness, "radius": radius}
        if layers is not None:
            fixed |= _layers(layers, housing, thickness, glass_index)
        parameters |= {"housing": housing, "in_air": str(in_air), "refine_intrinsics": refine_intrinsics, **fixed}
        result, summary = calibrate_housing_files(images, board, in_air, housing, fixed, out, fmt, camera_name,
                                                  overlay, parameters, refine_intrinsics)  # fmt: skip
        if json_out:
            emit_json(summary)
        else:
            _print_housing(result)
            info(f"wrote {out}")
        return
    result, summary = calibrate_camera_files(images, board, distortion, out, fmt, camera_name, overlay, parameters)
    if json_out:
        emit_json(summary)
        return
    cam = result.camera
    s = result.std
    print(f"px = {cam.px:.3f} ± {s['px']:.3f}   py = {cam.py:.3f} ± {s['py']:.3f}")
    print(f"u0 = {cam.u0:.3f} ± {s['u0']:.3f}   v0 = {cam.v0:.3f} ± {s['v0']:.3f}")
    if cam.dist:
        print("distortion: " + "  ".join(f"{k}={v:.5g}" for k, v in summary["distortion"].items()))
    print(f"RMS reprojection error: {result.rms_px:.3f} px")
    for r in result.images:
        print(f"  {r.name}: {r.rms_px:.3f} px" if r.status == "used" else f"  {r.name}: rejected, {r.status}")
    info(f"wrote {out}")


def _layers(text: str, housing: str, thickness: float | None, glass_index: float | None) -> dict:
    """--layers T:N,… as the housing's glass and outer layers; exit 2 naming what is wrong."""
    import math

    from vservo_cli.core.housing import MAX_LAYERS

    if housing != "flat":
        raise VservoError(f"--layers: a {housing} port has none (a flat port's parallel layers)")
    if thickness is not None or glass_index is not None:
        raise VservoError("--layers and --thickness or --glass-index both given: the glass is the first layer")
    out = []
    for item in text.split(","):
        t, sep, n = item.partition(":")
        try:
            pair = (float(t), float(n))
        except ValueError:
            pair = (math.nan, math.nan)
        if not (sep and 0 < pair[0] <= 0.2 and 1.0 <= pair[1] <= 3.0):
            raise VservoError(f"--layers {item}: give THICKNESS:INDEX, 0 < thickness ≤ 0.2 m, 1 ≤ index ≤ 3")
        out.append(pair)
    if len(out) > MAX_LAYERS:
        raise VservoError(f"--layers: {len(out)} layers, at most {MAX_LAYERS}")
    return {"thickness": out[0][0], "glass_index": out[0][1], "outer_layers": tuple(out[1:])}


def _print_housing(result) -> None:
    fit = result.fit
    h, s = fit.housing, fit.std
    if h.kind == "flat":
        print(f"flat port: d0 = {1e3 * h.distance:.2f} ± {1e3 * s['distance']:.2f} mm, normal "
              f"({h.normal[0]:.4f}, {h.normal[1]:.4f}, {h.normal[2]:.4f}) ± {fit.tilt_std_deg:.3f}°, "
              f"{fit.tilt_deg:.2f}° from the optical axis")  # fmt: skip
    else:
        offset = "  ".join(f"{1e3 * x:.2f} ± {1e3 * s[f'offset.{a}']:.2f}" for x, a in zip(h.offset, "xyz", strict=True))
        print(f"dome port (radius {1e3 * h.radius:.1f} mm): the camera centre off its centre by {offset} mm")
    shift = "   ".join(f"{k} {v['shift']:+.2f} px ({v['sigmas']:+.1f}σ)" for k, v in result.intrinsics_shift.items())
    print(f"intrinsics {'refined' if fit.camera is not None else 'freed to check'}, from the in-air file's: {shift}")
    print(f"RMS reprojection error: {result.rms_px:.3f} px")
    for r in result.images:
        print(f"  {r.name}: {r.rms_px:.3f} px" if r.status == "used" else f"  {r.name}: rejected, {r.status}")


@app.command("rig")
@all_or_nothing
def rig(
    poses: Path = typer.Argument(..., metavar="POSES.csv", help="Measured target poses (`vservo pose`)."),
    joints: Path = typer.Option(
        ...,
        help="Known joint values per frame: CSV 'frame, q0, q1, ...', or a recording whose JointState "
        "names the URDF's joints (matched to the poses by time).",
    ),
    joints_topic: str | None = typer.Option(None, help="The JointState topic of a --joints recording."),
    robot: str = typer.Option(..., help="URDF file, or a built-in robot (gantry6, rov-arm6)."),
    ee_frame: str | None = typer.Option(
        None, help="End-effector frame of the URDF (default: the one link that ends the arm's chain, fingers aside)."
    ),
    lock: list[str] = typer.Option(
        [], metavar="JOINT=VALUE", help="Hold a joint at a value (repeat), as `vservo joints --lock`."
    ),
    rig_in: Path = typer.Option(..., "--rig", help="Rough rig file: its pan/tilt head model is kept."),
    pantilt: Path | None = typer.Option(
        None, help="Head angles: CSV 'frame, pan, tilt' (rad); default (0, 0)."
    ),
    out: Path = typer.Option(..., help="Rig file to write."),
    bootstrap: int = typer.Option(
        0, min=0, max=10_000, help="Also refit on this many resamplings of the frames (σ to compare)."
    ),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Print each pose's residual too."),
    json_out: bool = typer.Option(False, "--json", help="Print a machine-readable summary on stdout."),
) -> None:
    """Calibrate pt_M_m and e_M_o from a calibration run (robot-world / hand-eye).

    The rig file's .meta.json holds the fit's covariance of pt_M_m's and e_M_o's errors (12×12,
    right-composed: believed = true · Δ, as a scenario's errors.rig), which `vservo tolerance
    --tolerances-from` draws from; their σ are printed in mm and degrees.

    Each frame pairs a measured pose cc_M_oc with known joint values and head angles:
    pt_M_c · c_M_o = pt_M_m · m_M_e(q) · e_M_o. Prints the residuals' median, 95th percentile and
    worst pose (each pose's with --verbose); refuses fewer than 3 poses or poses that do not turn
    about two different axes.

    \b
    Example:
      vservo calibrate rig poses.csv --joints commanded.csv --robot gantry6 --rig calib/rig.yaml --out rig.yaml
    """
    import numpy as np

    from vservo_cli.experiment.calibrate import calibrate_rig_files

    refuse_overwriting_inputs(out, poses, joints, rig_in, pantilt, robot)
    run = calibrate_rig_files(poses, joints, joints_topic, robot, ee_frame, rig_in, pantilt, out, bootstrap,
                              parse_locks(lock))  # fmt: skip
    summary = run.summary
    if json_out:
        emit_json(summary)
        return
    mm, deg = run.residual_mm, run.residual_deg
    worst = int(np.argmax(mm))
    print(f"{summary['poses']} poses; residual median {np.median(mm):.3f} mm / {np.median(deg):.4f} deg, "
          f"95th percentile {np.percentile(mm, 95):.3f} mm / {np.percentile(deg, 95):.4f} deg, "
          f"worst frame {run.frames[worst]} ({mm[worst]:.3f} mm / {deg[worst]:.4f} deg)")  # fmt: skip
    if verbose:
        for f, a, b in zip(run.frames, mm, deg, strict=True):
            print(f"  frame {f}: {a:.3f} mm  {b:.4f} deg")
    for name, key in (("σ (covariance)", "std"), ("σ (bootstrap)", "bootstrap_std")):
        if summary.get(key):
            print(f"{name}: " + "  ".join(_sigma_text(x, summary[key]) for x in ("pt_M_m", "e_M_o")))
    info(f"wrote {out} (the end effector {summary['ee_frame']})")


def _sigma_text(x: str, std: dict[str, float]) -> str:
    import numpy as np

    t = [1e3 * std[f"{x}.t.{i}"] for i in range(3)]
    r = [float(np.degrees(std[f"{x}.thetau.{i}"])) for i in range(3)]
    return f"{x}: t {t[0]:.2f} {t[1]:.2f} {t[2]:.2f} mm, θu {r[0]:.3f} {r[1]:.3f} {r[2]:.3f} deg"
