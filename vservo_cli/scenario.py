"""Scenario files: what a closed-loop run is — robot, rig, camera, target, task, gains, noise, plant.

A scenario is YAML validated by pydantic: unknown keys and wrong types are errors naming the key.
``extends: NAME`` starts from another scenario (built-in or a path) and overrides it key by key;
``--set key.path=value`` overrides any field afterwards (the value is read as YAML: 0.2, true, [1, 2]).
"""

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from vservo_cli.builtin import builtin_dir, resolve
from vservo_cli.errors import VservoError


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _three(v: list[float]) -> list[float]:
    if len(v) != 3:
        raise ValueError(f"expected 3 numbers, got {len(v)}")
    return v


class PoseModel(_Strict):
    t: list[float] = [0.0, 0.0, 0.0]
    thetau: list[float] = [0.0, 0.0, 0.0]
    _check = field_validator("t", "thetau")(_three)


class CameraModel(_Strict):
    px: float = Field(gt=0)
    py: float = Field(gt=0)
    u0: float
    v0: float
    width: int = Field(gt=0)
    height: int = Field(gt=0)


class HeadModel(_Strict):
    pan_axis: list[float]
    tilt_axis: list[float]
    pan_M_tilt: PoseModel
    tilt_M_c: PoseModel
    _check = field_validator("pan_axis", "tilt_axis")(_three)


class RigModel(_Strict):
    pt_M_m: PoseModel
    e_M_o: PoseModel
    pantilt: HeadModel


class RigErrorModel(_Strict):
    """The believed rig is the true one composed with these errors: pt_M_m·Δ, e_M_o·Δ."""

    pt_M_m: PoseModel = PoseModel()
    e_M_o: PoseModel = PoseModel()


class SegmentModel(_Strict):
    """A piece of a velocity task: this velocity for this long (in the task's frame, unless given)."""

    duration_s: float = Field(gt=0)
    frame: Literal["object", "camera", "reference"] | None = None
    velocity_mm_s: list[float] = [0.0, 0.0, 0.0]
    rotation_deg_s: list[float] = [0.0, 0.0, 0.0]
    _check = field_validator("velocity_mm_s", "rotation_deg_s")(_three)


class StepModel(_Strict):
    """A displacement to make once the previous goal is reached (section 2.3.3)."""

    frame: Literal["object", "camera", "reference"] = "object"
    translation_mm: list[float] = [0.0, 0.0, 0.0]
    rotation_deg: list[float] = [0.0, 0.0, 0.0]
    _check = field_validator("translation_mm", "rotation_deg")(_three)


class TaskModel(_Strict):
    """displacement: (translation_mm, rotation_deg) in ``frame``; image: the pose seen when the arm was
    at ``learn_q`` (an image to reach); velocity: ``segments`` followed ``repeat`` times. ``then``
    lists displacements made after the first goal, each once the previous is reached."""

    kind: Literal["displacement", "image", "velocity"]
    frame: Literal["object", "camera", "reference"] = "object"
    translation_mm: list[float] = [0.0, 0.0, 0.0]
    rotation_deg: list[float] = [0.0, 0.0, 0.0]
    learn_q: list[float] | None = None
    segments: list[SegmentModel] = []
    repeat: int = Field(default=1, ge=1)
    then: list[StepModel] = []
    _check = field_validator("translation_mm", "rotation_deg")(_three)


class GainModel(_Strict):
    at_zero: float = Field(default=1.2, gt=0)
    at_infinity: float = Field(default=0.4, gt=0)
    slope_at_zero: float = Field(default=8.0, ge=0)
    pantilt: float = Field(default=1.5, ge=0)
    pantilt_mu: float = Field(default=0.02, ge=0)


class PlantModel(_Strict):
    gain_error: float = Field(default=0.05, ge=0)
    dead_band: float = Field(default=1e-4, ge=0)
    saturation: float = Field(default=0.5, gt=0)
    lag: float = Field(default=0.04, ge=0)
    delay_steps: int = Field(default=0, ge=0)
    noise: float = Field(default=1e-4, ge=0)


class ConvergenceModel(_Strict):
    """Converged when the error, averaged over the last ``iterations``, is below both thresholds."""

    translation_mm: float = Field(default=1.0, gt=0)
    rotation_deg: float = Field(default=0.2, gt=0)
    iterations: int = Field(default=10, ge=1)


class Scenario(_Strict):
    name: str
    description: str = ""
    suite: list[str] = []
    robot: str
    ee_frame: str | None = None
    target: str
    camera: CameraModel
    camera_error: float = Field(default=0.0, gt=-1.0)
    rig: RigModel
    rig_error: RigErrorModel = RigErrorModel()
    q0: list[float]
    pantilt0: list[float] = [0.0, 0.0]
    task: TaskModel
    gains: GainModel = GainModel()
    plant: PlantModel = PlantModel()
    pixel_noise: float = Field(default=0.3, ge=0)
    seed: int = 0
    dt: float = Field(default=0.04, gt=0)
    max_iterations: int = Field(default=1000, ge=1)
    convergence: ConvergenceModel = ConvergenceModel()
    pantilt_control: bool = True
    measured_q: bool = False  # use the plant's true q instead of the estimate (the paper's "measured q" rows)
    feedforward: bool = True  # velocity tasks: the feed-forward term of eq. (27)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _read(name_or_path: str | Path, seen: tuple = ()) -> dict:
    path = resolve(name_or_path, "scenarios", ".yaml")
    if path in seen:
        raise VservoError(f"{path}: 'extends' goes round in a circle")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise VservoError(f"{path}: cannot read scenario ({str(e).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise VservoError(f"{path}: a scenario is a mapping of keys")
    base = doc.pop("extends", None)
    return _merge(_read(base, (*seen, path)), doc) if base else doc


def apply_set(doc: dict, assignment: str) -> dict:
    """``key.path=value`` set into the scenario's mapping (the value read as YAML); a number in the
    path indexes a list, so ``rig_error.pt_M_m.t.0=0.02`` moves one coordinate."""
    key, sep, text = assignment.partition("=")
    if not sep or not key:
        raise VservoError(f"--set {assignment!r}: expected key.path=value")
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        raise VservoError(f"--set {assignment!r}: the value is not valid YAML") from None
    parts = key.strip().split(".")
    node = doc
    for i, p in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                raise VservoError(f"--set {key}: {p} is not an index of a list of {len(node)}")
            if last:
                node[int(p)] = value
            else:
                node = node[int(p)]
        elif isinstance(node, dict):
            if last:
                node[p] = value
            else:
                node = node.setdefault(p, {})
        else:
            raise VservoError(f"--set {key}: {'.'.join(parts[:i])} holds a value, not keys")
    return doc


def load_scenario(name_or_path: str | Path, overrides: list[str] = ()) -> Scenario:
    """A built-in scenario or a file, with ``--set`` overrides, validated."""
    doc = _read(name_or_path)
    for assignment in overrides:
        doc = apply_set(doc, assignment)
    return validate(doc, str(name_or_path))


def validate(doc: dict, where: str) -> Scenario:
    try:
        return Scenario.model_validate(doc)
    except ValidationError as e:
        err = e.errors()[0]
        key = ".".join(str(p) for p in err["loc"])
        msg = "unknown key" if err["type"] == "extra_forbidden" else err["msg"]
        raise VservoError(f"{where}: {key}: {msg}") from None


def builtin_scenarios() -> list[tuple[str, str, list[str]]]:
    """(name, description, suites) of every built-in scenario (files starting with _ are bases)."""
    out = []
    for path in sorted(builtin_dir("scenarios").glob("*.yaml")):
        if path.name.startswith("_"):
            continue
        sc = load_scenario(path)
        out.append((path.stem, sc.description, sc.suite))
    return out


def suite(name: str) -> list[str]:
    names = [n for n, _, suites in builtin_scenarios() if name in suites]
    if not names:
        raise VservoError(f"no built-in suite {name!r}")
    return names
