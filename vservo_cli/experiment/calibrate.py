"""Calibration runs, files in and files out: the camera's intrinsics from images of a pattern
(`vservo calibrate intrinsics`) and the rig from measured poses at known joints (`vservo calibrate
rig`), each written with its covariance in the file's .meta.json."""

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vservo_cli.core.errors import VservoError
from vservo_cli.core.housing import Housing
from vservo_cli.io import images as image_files
from vservo_cli.io.atomic import read_calibration_meta, sha256, write_bytes, write_meta
from vservo_cli.io.camera_file import housing_block, read_camera, refuse_housing_in, write_camera
from vservo_cli.io.pantilt import arm_joints
from vservo_cli.io.rig_file import read_rig, write_rig
from vservo_cli.io.tables import read_pantilt, read_poses
from vservo_cli.robot.calibration import RIG_PARAMETERS, bootstrap_rig, calibrate_rig, rig_pairs, rig_std
from vservo_cli.robot.head import Rig
from vservo_cli.robot.model import load_robot
from vservo_cli.vision.calibration import Board, IntrinsicCalibration, calibrate_intrinsics
from vservo_cli.vision.housing_calibration import HousingCalibration, HousingFit, calibrate_housing


def calibrate_camera_files(
    images: list[Path], board: Board, distortion: str, out: Path, fmt: str, camera_name: str,
    overlay: Path | None, parameters: dict,
) -> tuple[IntrinsicCalibration, dict]:  # fmt: skip
    """The intrinsics from the pattern's images (files or folders, each view once), written to the
    camera file ``out`` in ``fmt`` (a ViSP file holds both of ViSP's models: the one without
    distortion a fit of its own), the images with the pattern drawn into ``overlay``; returns the
    calibration and its summary."""
    paths = image_files.expand(images)
    _refuse_repeated(paths)
    views = [(str(p), image_files.read_image(p)[0]) for p in paths]
    result = calibrate_intrinsics(views, board, distortion)
    without = (
        calibrate_intrinsics(views, board, "none").camera if fmt == "visp" and distortion != "none" else None
    )
    if overlay is not None:  # first: an overlay that cannot be written leaves no camera file
        _write_overlays(overlay, paths, board, result)
    write_camera(result.camera, out, fmt, camera_name, without)
    summary = _summary(result)
    write_meta(out, paths, parameters, calibration=summary, covariance=result.covariance)
    return result, summary


def calibrate_housing_files(
    images: list[Path], board: Board, in_air: Path, kind: str, fixed: dict[str, float], out: Path, fmt: str,
    camera_name: str, overlay: Path | None, parameters: dict, refine_intrinsics: bool = False,
) -> tuple[HousingCalibration, dict]:  # fmt: skip
    """The housing (``kind`` flat or dome) from underwater images of the pattern, the intrinsics of
    the in-air camera file ``in_air`` (refined with it where ``refine_intrinsics`` asks; their σ from
    its .meta.json where it has one); its nominal housing, where the file's ``housing:`` block is of
    that kind, or the defaults, with ``fixed`` (medium_index, glass_index, thickness, radius) over it,
    is where the fit starts and what it holds fixed. Written to ``out`` as `calibrate_camera_files`
    writes, the housing's covariance in the .meta.json, with the parameters the fit ended on a bound
    of and each intrinsic's shift from the in-air file's."""
    refuse_housing_in(fmt)  # before any image is read
    paths = image_files.expand(images)
    _refuse_repeated(paths)
    camera = read_camera(in_air)
    nominal = camera.housing if camera.housing is not None and camera.housing.kind == kind else Housing(kind)
    start = replace(nominal, **{k: v for k, v in fixed.items() if v is not None})
    views = [(str(p), image_files.read_image(p)[0]) for p in paths]
    result = calibrate_housing(views, board, replace(camera, housing=None), start,
                               refine_intrinsics=refine_intrinsics, in_air_std=_calibration_std(Path(in_air)))  # fmt: skip
    if overlay is not None:
        _write_overlays(overlay, paths, board, result)
    write_camera(result.camera, out, fmt, camera_name)
    summary = _summary(result) | {
        "housing": _housing_summary(result.fit),
        "refined_intrinsics": refine_intrinsics,
        "on_bound": [f"housing.{k}" for k in result.fit.on_bound],
        "intrinsics_shift": result.intrinsics_shift,
    }
    write_meta(out, [*paths, Path(in_air)], parameters, calibration=summary, covariance=result.covariance)
    return result, summary


def _calibration_std(camera_file: Path) -> dict[str, float]:
    """The intrinsics' σ that `vservo calibrate intrinsics` wrote beside a camera file; none where
    the file has no such sidecar."""
    try:
        doc = read_calibration_meta(camera_file)
    except VservoError:
        return {}
    std = doc.get("calibration", {}).get("std", {}) if isinstance(doc, dict) else {}
    return {k: float(v) for k, v in std.items() if k in ("px", "py", "u0", "v0") and isinstance(v, int | float)} \
        if isinstance(std, dict) else {}


def _housing_summary(fit: HousingFit) -> dict:
    """The calibrated housing's block and, for a flat port, its normal's tilt from the optical axis and that tilt's σ."""
    out = housing_block(fit.housing)
    if fit.housing.kind == "flat":
        out |= {"tilt_deg": fit.tilt_deg, "tilt_std_deg": fit.tilt_std_deg}
    return out


def _refuse_repeated(paths: list[Path]) -> None:
    """The same view twice weighs it twice and shrinks the σ as if it were new evidence: refused."""
    first: dict[str, Path] = {}
    for p in paths:
        digest = sha256(p)
        if digest in first:
            raise VservoError(f"{p}: the same image as {first[digest]}; give each view once")
        first[digest] = p


def _summary(result: IntrinsicCalibration | HousingCalibration) -> dict:
    cam = result.camera
    names = ("k1", "k2", "k3", "k4") if cam.fisheye else ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")
    return {
        "camera": {
            "px": cam.px,
            "py": cam.py,
            "u0": cam.u0,
            "v0": cam.v0,
            "width": cam.width,
            "height": cam.height,
            **({"model": "fisheye"} if cam.fisheye else {}),
        },
        "distortion": dict(zip(names, cam.dist, strict=False)),
        "std": result.std,
        "rms_px": result.rms_px,
        "images": [{"name": r.name, "status": r.status, "rms_px": r.rms_px} for r in result.images],
    }


def _write_overlays(folder: Path, paths: list[Path], board, result) -> None:
    import cv2

    for path, r in zip(paths, result.images, strict=True):
        image, _ = image_files.read_image(path, color=True)
        if image is None:
            continue
        if r.points is not None:
            cv2.drawChessboardCorners(image, board.size, r.points.reshape(-1, 1, 2).astype(np.float32), True)
        label = f"{r.rms_px:.3f} px RMS" if r.status == "used" else f"rejected: {r.status}"
        cv2.putText(image, label, (10, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 255), 2, cv2.LINE_AA)
        write_bytes(folder / (path.stem + ".png"), cv2.imencode(".png", image)[1].tobytes())


@dataclass(frozen=True)
class RigRun:
    """A rig calibration: the frames paired, each one's residual, and the summary written beside it."""

    frames: list
    residual_mm: np.ndarray
    residual_deg: np.ndarray
    summary: dict


def calibrate_rig_files(
    poses: Path, joints: Path, joints_topic: str | None, robot: str, ee_frame: str | None, rig_in: Path,
    pantilt: Path | None, out: Path, bootstrap: int, lock: dict[str, float] | None = None,
) -> RigRun:  # fmt: skip
    """pt_M_m and e_M_o from measured poses at known joint values (a CSV or a recording's JointState)
    and head angles, written to the rig file ``out`` with the rough rig's head model, its σ (and
    ``bootstrap`` resamplings' σ) and covariance in its .meta.json; ``lock`` holds joints as
    `load_robot` does."""
    arm = load_robot(robot, ee_frame, lock)
    rough = read_rig(rig_in)
    head = read_pantilt(pantilt) if pantilt else None
    measured = read_poses(poses)
    known = arm_joints(joints, joints_topic, arm.joint_names, measured)
    A, B, frames = rig_pairs(measured, known, head, arm, rough.pantilt, pantilt)
    result = calibrate_rig(A, B)
    note = (
        f"vservo calibrate rig from {poses} and {joints}, {len(A)} poses;\n"
        f"residuals: median {np.median(result.residual_mm):.3f} mm, {np.median(result.residual_deg):.4f} deg"
    )
    write_rig(Rig(result.pt_M_m, result.e_M_o, rough.pantilt), out, note)
    summary = {
        "poses": len(A),
        "ee_frame": arm.frame_name,
        "residual_mm": dict(zip(map(str, frames), result.residual_mm.tolist(), strict=True)),
        "residual_deg": dict(zip(map(str, frames), result.residual_deg.tolist(), strict=True)),
        "std": rig_std(result.covariance) if result.covariance is not None else {},
    }
    if bootstrap:
        summary["bootstrap_std"] = dict(zip(RIG_PARAMETERS, bootstrap_rig(A, B, result, bootstrap).tolist(), strict=True))
    covariance = None if result.covariance is None else {"parameters": list(RIG_PARAMETERS), "matrix": result.covariance.tolist()}
    inputs = [p for p in (poses, joints, rig_in, pantilt) if p and Path(p).is_file()]
    write_meta(out, inputs, {"robot": robot, "ee_frame": arm.frame_name, "lock": lock or {}}, calibration=summary, covariance=covariance)
    return RigRun(frames, result.residual_mm, result.residual_deg, summary)
