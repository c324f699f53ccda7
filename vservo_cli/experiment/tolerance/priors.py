"""Priors from calibration files: the camera's, the housing's and the rig's errors as `vservo calibrate`
estimated them (the covariances in the files' .meta.json)."""

from pathlib import Path

import numpy as np

from vservo_cli.core.errors import VservoError
from vservo_cli.experiment.tolerance.errors import Correlated
from vservo_cli.io.atomic import read_calibration_meta, sidecar
from vservo_cli.io.camera_file import read_camera
from vservo_cli.vision.housing_calibration import FREE


def _field(doc: dict, key: str, kind: type):
    """``doc["calibration"][key]`` when it is of ``kind``, else its empty value (a count of 0)."""
    calibration = doc.get("calibration")
    value = calibration.get(key) if isinstance(calibration, dict) else None
    return value if isinstance(value, kind) and not isinstance(value, bool) else kind()


def from_files(camera_file, rig_file) -> list[Correlated]:
    """The camera's and the rig's errors as their calibrations estimated them: the covariances that
    `vservo calibrate intrinsics` and `vservo calibrate rig` write into the files' .meta.json."""

    def meta(path: Path, what: str) -> tuple[dict, list[str], np.ndarray]:
        """The sidecar, its covariance's parameter names and its square matrix."""
        doc, where = read_calibration_meta(path), sidecar(path)
        cov = doc.get("covariance") if isinstance(doc, dict) else None
        if not isinstance(cov, dict):
            raise VservoError(f"{where}: no covariance: make {path} with `vservo calibrate {what}`")
        names = cov.get("parameters")
        try:
            matrix = np.array(cov.get("matrix"), dtype=float)
        except (TypeError, ValueError):
            matrix = np.empty(0)
        if not (isinstance(names, list) and all(isinstance(n, str) for n in names)
                and matrix.shape == (len(names), len(names)) and np.isfinite(matrix).all()):  # fmt: skip
            raise VservoError(f"{where}: the covariance is not a finite square matrix over named parameters")
        return doc, names, matrix

    out = []
    if camera_file is not None:
        path = Path(camera_file)
        (doc, names, cov), cam = meta(path, "intrinsics"), read_camera(path)
        if cam.fisheye:  # its k1-k4 are not the errors.camera.distortion of a scenario's pinhole
            raise VservoError(f"{path}: a fisheye's calibration; a scenario's camera is a pinhole, which its "
                              "k1-k4 do not describe")  # fmt: skip
        columns = {k: f"errors.camera.{k}" for k in ("px", "py", "u0", "v0")}
        columns |= {k: f"errors.camera.distortion.{i}" for i, k in enumerate(("k1", "k2", "p1", "p2", "k3"))}
        keep = [i for i, n in enumerate(names) if n in columns]
        relative = ("px", "py", "u0", "v0")  # their errors are relative
        scale = np.array([1 / getattr(cam, names[i]) if names[i] in relative else 1.0 for i in keep])
        images = _field(doc, "images", list)
        used = sum(isinstance(r, dict) and r.get("status") == "used" for r in images)
        if keep:
            intrinsics = cov[np.ix_(keep, keep)] * np.outer(scale, scale)
            out.append(Correlated("camera", [columns[names[i]] for i in keep], intrinsics, used, str(path)))
        housing = [i for i, n in enumerate(names) if n.startswith("housing.")]
        if housing and cam.housing is not None:
            A, housing_columns = _housing_errors(cam.housing, [names[i] for i in housing])
            out.append(Correlated("housing", housing_columns, A @ cov[np.ix_(housing, housing)] @ A.T, used, str(path)))
    if rig_file is not None:
        path = Path(rig_file)
        doc, names, cov = meta(path, "rig")
        poses = _field(doc, "poses", int)
        out.append(Correlated("rig", [f"errors.rig.{n}" for n in names], cov, poses, str(path)))
    return out


def _housing_errors(h, names: list[str]) -> tuple[np.ndarray, list[str]]:
    """The linear map from a housing calibration's parameters (`vision.housing_calibration.FREE`,
    named housing.*) to the scenario's errors.housing columns, and those columns: the distance and
    the dome's offset as they are; the flat port's normal components (x, y; z follows on the unit
    sphere) to the θu that turns the normal by as much, θu = n × δn, of which the two components a
    tolerance study varies."""
    if names != [f"housing.{p}" for p in FREE.get(h.kind, ())]:
        raise VservoError(f"a {h.kind} housing's covariance over {', '.join(names)}: not one `vservo calibrate intrinsics --housing` writes")
    if h.kind == "flat":
        n = np.array(h.normal)
        dn = np.array([[1.0, 0.0], [0.0, 1.0], [-n[0] / n[2], -n[1] / n[2]]])  # δn per δnx, δny
        A = np.zeros((3, 3))
        A[0, 0] = 1.0
        A[1:, 1:] = np.cross(n, dn.T).T[:2]  # column j: n × (δn of the j-th component)
        return A, ["errors.housing.distance", "errors.housing.normal.0", "errors.housing.normal.1"]
    return np.eye(3), [f"errors.housing.offset.{i}" for i in range(3)]
