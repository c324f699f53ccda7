"""The error model of a tolerance study: the scalar errors each source draws (every number of the
scenario's ``tolerances`` the σ of a normal error; latency half-normal; each joint's velocity gain
1 + N(0, σ)), the ones a calibration's covariance draws together, and one run's overrides."""

import functools
from dataclasses import dataclass

import numpy as np

SOURCES = ("camera", "head", "rig", "arm", "target", "latency", "plant", "housing", "water")

@dataclass(frozen=True)
class Correlated:
    """A source's errors drawn together from a calibration's covariance: the columns they set, their
    covariance (in the columns' units) and how many images or poses that calibration used."""

    source: str
    columns: list[str]
    covariance: np.ndarray
    count: int
    origin: str  # the file it came from

    @functools.cached_property
    def factor(self) -> np.ndarray:
        """L with L Lᵀ = covariance (a positive semi-definite one too)."""
        w, V = np.linalg.eigh(self.covariance)
        return V * np.sqrt(np.clip(w, 0.0, None))


@dataclass(frozen=True)
class Variable:
    """One scalar error: its source, the column that names it (a scenario key path) and its σ."""

    source: str
    column: str
    sigma: float


def _pose(prefix: str, source: str, tol) -> list[Variable]:
    return [Variable(source, f"{prefix}.t.{i}", s) for i, s in enumerate(tol.t)] + [
        Variable(source, f"{prefix}.thetau.{i}", s) for i, s in enumerate(tol.thetau)
    ]


def variables(sc, n_joints: int, n_dots: int, only: tuple[str, ...] = SOURCES) -> list[Variable]:
    """Every error drawn for ``sc`` (those with σ > 0, of the sources in ``only``)."""
    t = sc.tolerances
    cam = t.camera
    out = [Variable("camera", "errors.camera.px", cam.px)]  # the focal length's ε_f
    out += [Variable("camera", "errors.camera.aspect", cam.aspect)] if cam.py is None else []
    out += [Variable("camera", "errors.camera.py", cam.py)] if cam.py is not None else []
    out += [Variable("camera", f"errors.camera.{k}", getattr(cam, k)) for k in ("u0", "v0")]
    out += [Variable("camera", f"errors.camera.distortion.{i}", s) for i, s in enumerate(t.camera.distortion)]
    out += _pose("errors.head.pan_M_tilt", "head", t.head.pan_M_tilt)
    out += _pose("errors.head.tilt_M_c", "head", t.head.tilt_M_c)
    out += [
        Variable("head", f"errors.head.{a}.{i}", s)
        for a in ("pan_axis", "tilt_axis")
        for i, s in enumerate(getattr(t.head, a))
    ]
    out += [
        Variable("head", f"errors.head.{k}", getattr(t.head, k))
        for k in ("pan_offset", "tilt_offset", "pan_scale", "tilt_scale")
    ]
    out += _pose("errors.rig.pt_M_m", "rig", t.rig.pt_M_m) + _pose("errors.rig.e_M_o", "rig", t.rig.e_M_o)
    for j in range(n_joints):
        out += _pose(f"errors.arm.origins.{j}", "arm", t.arm.origins)
        out.append(Variable("arm", f"errors.arm.offsets.{j}", t.arm.offsets))
    out += [
        Variable("target", f"errors.target.offsets.{d}.{i}", t.target.dots)
        for d in range(n_dots)
        for i in range(3)
    ]
    out.append(Variable("target", "errors.target.scale", t.target.scale))
    out.append(Variable("latency", "errors.latency", t.latency))
    out += [Variable("plant", f"plant.gains.{j}", t.plant.gain_error) for j in range(n_joints)]
    out += housing_variables(sc)
    return [v for v in out if v.sigma > 0 and v.source in only]


def housing_variables(sc) -> list[Variable]:
    """The believed housing's errors, where the controller believes one (a refractive belief): the
    port's distance and tilt (flat) or the dome's centre (dome), and the water's index, or where the
    index is made from the sea water, the salinity and temperature it is made from."""
    kind, t = sc.camera.housing.kind, sc.tolerances.housing
    if kind == "none" or sc.believed_camera != "refractive":
        return []
    if kind == "flat":
        out = [Variable("housing", "errors.housing.distance", t.distance)]
        out += [Variable("housing", f"errors.housing.normal.{i}", t.normal) for i in range(2)]
    else:
        out = [Variable("housing", f"errors.housing.offset.{i}", t.offset) for i in range(3)]
    if sc.camera.housing.seawater is not None:
        return [*out, Variable("water", "errors.housing.salinity", t.salinity),
                Variable("water", "errors.housing.temperature", t.temperature)]  # fmt: skip
    return [*out, Variable("water", "errors.housing.medium_index", t.medium_index)]


def params(values: dict[str, float], n_joints: int, n_dots: int) -> dict:
    """The overrides of one run: the drawn errors as the scenario's ``errors`` tree (replacing the
    scenario's own, and its camera_error and rig_error), and each joint's plant gain."""

    def pose(prefix: str) -> dict:
        return {k: [values.get(f"{prefix}.{k}.{i}", 0.0) for i in range(3)] for k in ("t", "thetau")}

    def get(key: str) -> float:
        return values.get(key, 0.0)

    px = get("errors.camera.px")  # py follows it through the aspect ratio unless drawn on its own
    py = get("errors.camera.py") if "errors.camera.py" in values else (1 + px) * (1 + get("errors.camera.aspect")) - 1
    errors = {
        "camera": {"px": px, "py": py, **{k: get(f"errors.camera.{k}") for k in ("u0", "v0")},
                   "distortion": [get(f"errors.camera.distortion.{i}") for i in range(5)]},
        "head": {"pan_M_tilt": pose("errors.head.pan_M_tilt"), "tilt_M_c": pose("errors.head.tilt_M_c"),
                 **{a: [get(f"errors.head.{a}.{i}") for i in range(3)] for a in ("pan_axis", "tilt_axis")},
                 **{k: get(f"errors.head.{k}") for k in ("pan_offset", "tilt_offset", "pan_scale", "tilt_scale")}},
        "rig": {"pt_M_m": pose("errors.rig.pt_M_m"), "e_M_o": pose("errors.rig.e_M_o")},
        "arm": {"origins": [pose(f"errors.arm.origins.{j}") for j in range(n_joints)],
                "offsets": [get(f"errors.arm.offsets.{j}") for j in range(n_joints)]},
        "target": {"scale": get("errors.target.scale"),
                   "offsets": [[get(f"errors.target.offsets.{d}.{i}") for i in range(3)] for d in range(n_dots)]},
        "latency": abs(get("errors.latency")),
    }  # fmt: skip
    out = {"camera_error": 0.0, "rig_error": {}, "errors": errors}
    if any(k.startswith("plant.gains.") for k in values):
        out["plant.gains"] = [1.0 + get(f"plant.gains.{j}") for j in range(n_joints)]
    return out
