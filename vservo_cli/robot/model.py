"""Robot models through Pinocchio, the inverse geometric model (section 2.5), and the pan/tilt head.

``fk`` gives m_M_e, the end-effector frame in the manipulator base frame F_m; ``jacobian`` maps q̇ to
the end-effector twist (v of its origin, ω) with base-frame axes, which eq. (9) inverts. The inverse
geometric model q = f⁻¹(m_M_e), eq. (30), is closed-form for the built-in robots (every branch) and
numeric (damped least squares on SE(3)) for any other URDF.
"""

import contextlib
import functools
import math
import os
import sys
import tempfile
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from vservo_cli.core.builtin import resolve
from vservo_cli.core.errors import VservoError, VservoWarning
from vservo_cli.core.geometry import damped_least_squares, homogeneous, inverse, rotation
from vservo_cli.core.names import BRANCH_JUMP as BRANCH_JUMP_STATUS
from vservo_cli.core.names import NO_POSE, NOT_CONVERGED, OK, SINGULAR, UNREACHABLE
from vservo_cli.kernels import native

SINGULAR_SIN = 1e-3  # |sin| of a wrist or elbow angle under which the solution is called singular


@dataclass
class Robot:
    """A kinematic model: Pinocchio's model and data, the end-effector frame, and the joint limits."""

    name: str
    model: object
    data: object
    frame_id: int
    frame_name: str
    lower: np.ndarray
    upper: np.ndarray
    joint_names: list[str] = field(default_factory=list)
    revolute: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    closed_form: bool = True  # the URDF as written: a built-in's closed form holds (not when perturbed)

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def middle(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    @functools.cached_property
    def turn(self) -> np.ndarray:
        """2π for a revolute joint, 0 for a prismatic one (float64, contiguous)."""
        return 2 * math.pi * np.asarray(self.revolute, dtype=float)

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))


def load_robot(name_or_path: str | Path, ee_frame: str | None = None) -> Robot:
    """A URDF file, or a built-in robot (gantry6, rov-arm6); the end effector defaults to the last frame.

    Continuous joints become revolute over [-π, π]. Joints that do not move the end effector (a
    gripper's fingers, mimic joints on a branch) are locked at their neutral values, saying which.
    An arm left with more than 6 joints is refused: a pose does not fix its posture. A ``.xacro``
    is refused with the command that expands it.
    """
    path = resolve(name_or_path, "robots", ".urdf")
    if path.suffix == ".xacro" or path.name.endswith(".urdf.xacro"):
        raise VservoError(
            f"{path}: a xacro file; expand it first: xacro {path} > {path.stem.removesuffix('.urdf')}.urdf"
        )
    try:
        stat = path.stat()
    except OSError as e:
        raise VservoError(f"{path}: cannot read the robot ({str(e).splitlines()[0]})") from None
    name, model, frame_id, lower, upper, joints, revolute, locked = _parsed_robot(
        str(path), stat.st_mtime_ns, stat.st_size, ee_frame
    )
    if locked:  # said at every load, parsed or not
        warnings.warn(locked, VservoWarning, stacklevel=2)
    # its own Data (Pinocchio's work space): a scenario's truth and belief compute apart
    return Robot(
        name,
        model,
        model.createData(),
        frame_id,
        model.frames[frame_id].name,
        lower,
        upper,
        list(joints),
        revolute,
    )


@functools.lru_cache(maxsize=32)
def _parsed_robot(path_str: str, mtime_ns: int, size: int, ee_frame: str | None):
    """One URDF parsed once per version of it (every run of a sweep loads the same robots); its model
    is copied before anything perturbs it, and its arrays are read-only, as they are shared."""
    import pinocchio as pin

    path = Path(path_str)
    with _captured_stderr() as log:
        try:
            model = pin.buildModelFromXML(_bounded_continuous(path))
        except Exception as e:  # Pinocchio raises ValueError or RuntimeError with a multi-line message
            model, failure = None, str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
    if model is None:
        # urdfdom writes its reason on stderr from C++: give its first line instead of Pinocchio's summary
        reasons = [line.split("Error:", 1)[1].strip() for line in log() if "Error:" in line]
        raise VservoError(
            f"{path}: not a URDF that Pinocchio can load ({reasons[0] if reasons else failure})"
        )
    if model.nq != model.nv:
        raise VservoError(
            f"{path}: spherical or free-flyer joints are not supported (nq={model.nq}, nv={model.nv})"
        )
    if model.nq == 0:
        raise VservoError(f"{path}: the robot has no joint")
    frame_id = _frame(model, path, ee_frame)
    model, frame_id, locked = _lock_off_chain(pin, model, frame_id, path)
    if model.nq > 6:
        if locked:  # the error is not kept: said at every load that meets it
            warnings.warn(locked, VservoWarning, stacklevel=3)
        moving = [model.names[i] for i in range(1, model.njoints)]
        raise VservoError(
            f"{path}: {model.nq} joints move {model.frames[frame_id].name} ({', '.join(moving)}); a pose fixes "
            "6, the rest would drift unseen along the null space: vservo solves arms of 6 joints or fewer"
        )
    lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    # URDFs without limits give ±1.8e308: keep the solver in a sensible range
    lower = np.where(np.isfinite(lower) & (lower > -1e6), lower, -math.pi)
    upper = np.where(np.isfinite(upper) & (upper < 1e6), upper, math.pi)
    revolute = np.array(
        [model.joints[i].shortname().startswith("JointModelR") for i in range(1, model.njoints)]
    )
    for a in (lower, upper, revolute):
        a.flags.writeable = False
    joints = tuple(model.names[i] for i in range(1, model.njoints))
    return model.name or path.stem, model, frame_id, lower, upper, joints, revolute, locked


def _bounded_continuous(path: Path) -> str:
    """The URDF's text, each continuous joint made revolute over [-π, π] (Pinocchio would give it
    two coordinates, cos and sin, which the inverse models here do not handle)."""
    import xml.etree.ElementTree as ET

    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise VservoError(f"{path}: cannot read ({e})") from None
    if 'type="continuous"' not in text and "type='continuous'" not in text:
        return text
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return text  # Pinocchio names the fault
    for joint in root.iter("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
            limit.set("lower", repr(-math.pi))
            limit.set("upper", repr(math.pi))
    return ET.tostring(root, encoding="unicode")


def _frame(model, path: Path, ee_frame: str | None) -> int:
    """The end effector's frame: the last one, or the one named; a name shared by a joint and a
    link is asked about (NAME:joint or NAME:link)."""
    if ee_frame is None:
        return len(model.frames) - 1
    name, _, kind = ee_frame.partition(":")
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if kind:
        wanted = {"joint": ("JOINT", "FIXED_JOINT"), "link": ("BODY",)}.get(kind)
        if wanted is None:
            raise VservoError(f"--ee-frame {ee_frame}: the kind after ':' is joint or link")
        matches = [i for i in matches if str(model.frames[i].type).rsplit(".", 1)[-1] in wanted]
    if not matches:
        names = ", ".join(dict.fromkeys(f.name for f in model.frames[1:]))
        raise VservoError(f"{path}: no frame {ee_frame!r} (frames: {names})")
    if len(matches) > 1:
        raise VservoError(f"{path}: {name!r} names both a joint and a link; give {name}:joint or {name}:link")
    return matches[0]


def _lock_off_chain(pin, model, frame_id: int, path: Path):
    """Lock (at their neutral values) the joints that are not between the base and the end effector;
    (model, frame, what to warn of or None)."""
    frame = model.frames[frame_id]
    parent = frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent
    chain = set(model.supports[parent])
    lock = [j for j in range(1, model.njoints) if j not in chain]
    if not lock:
        return model, frame_id, None
    said = (
        f"{path}: locked {', '.join(model.names[j] for j in lock)} at the neutral position: not between the base and "
        f"{frame.name}"
    )
    reduced = pin.buildReducedModel(model, lock, pin.neutral(model))
    return reduced, reduced.getFrameId(frame.name, frame.type), said


def perturbed(robot: Robot, origins: list[np.ndarray], offsets: list[float]) -> Robot:
    """The same arm with each joint's placement in its parent composed with ``origins[i]`` and its
    zero moved by ``offsets[i]`` (fk_b(q) moves joint i as the original would at q_i + offset):
    an arm model with the errors of one drawn from its datasheet. Its inverse model is numeric."""
    import pinocchio as pin

    model = robot.model.copy()
    for i, (o_M, offset) in enumerate(zip(origins, offsets, strict=True), start=1):
        joint = model.joints[i]
        q = pin.neutral(model)
        q[joint.idx_q] = offset
        data = joint.createData()
        joint.calc(data, q)
        model.jointPlacements[i] = model.jointPlacements[i] * pin.SE3(o_M) * data.M
    return replace(robot, model=model, data=model.createData(), closed_form=False)


@contextlib.contextmanager
def _captured_stderr():
    """Collect what C++ code writes on file descriptor 2 meanwhile; yields a function giving its lines."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        lines: list[str] = []
        try:
            yield lambda: lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode("utf-8", "replace").splitlines())


def fk(robot: Robot, q: np.ndarray) -> np.ndarray:
    """m_M_e: the end-effector frame in the base frame at joint values q."""
    import pinocchio as pin

    pin.forwardKinematics(robot.model, robot.data, np.asarray(q, dtype=float))
    return pin.updateFramePlacement(robot.model, robot.data, robot.frame_id).homogeneous  # a new array


def jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """6 x n: q̇ → (v of the end-effector origin, ω), both with the base frame's axes."""
    import pinocchio as pin

    return pin.computeFrameJacobian(  # a new array
        robot.model, robot.data, np.asarray(q, dtype=float), robot.frame_id, pin.LOCAL_WORLD_ALIGNED
    )


# ---------------------------------------------------------------------------------------------
# Inverse geometric model


@dataclass(frozen=True)
class IKSolution:
    """Every solution within the joint limits, nearest first, with the number of its branch in the
    closed form (the same number means the same shoulder, elbow and wrist configuration), or why
    there is none."""

    solutions: list[np.ndarray]
    status: str  # ok, unreachable, singular, not-converged
    branches: list[int] = field(default_factory=list)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def ik_gantry6(m_M_e: np.ndarray, q_near: np.ndarray | None = None) -> tuple[list[np.ndarray], bool]:
    """Closed form for gantry6: R = Rz(q4) Rx(q5) Rz(q6) (Z-X-Z, two branches ±q5), then the prismatic
    joints from the flange position less the 7 cm wrist offset. Returns the branches and whether the
    wrist is singular (q5 ≈ 0: q4 and q6 turn about one axis)."""
    R, p = m_M_e[:3, :3], m_M_e[:3, 3]
    xyz = p + 0.07 * R[:, 2]  # the flange hangs 7 cm below the q5 axis, along the flange's z
    c5 = float(np.clip(R[2, 2], -1.0, 1.0))
    s5 = math.sqrt(max(0.0, 1.0 - c5 * c5))
    if s5 < 1e-9:  # only q4 + q6 is defined: keep q4 where it was (or at 0) and turn q6
        total = math.atan2(R[1, 0], R[0, 0])
        q4 = 0.0 if q_near is None else float(q_near[3])
        splits = [(q4, _wrap(total - q4)), (_wrap(total), 0.0), (0.0, _wrap(total))]
        return [np.array([*xyz, a, math.acos(c5), b]) for a, b in splits], True
    out = []
    for s in (s5, -s5):
        q4 = math.atan2(R[0, 2] / s, -R[1, 2] / s)
        q6 = math.atan2(R[2, 0] / s, R[2, 1] / s)
        out.append(np.array([*xyz, q4, math.atan2(s, c5), q6]))
    return out, s5 < SINGULAR_SIN


def ik_rov_arm6(m_M_e: np.ndarray, q_near: np.ndarray | None = None) -> tuple[list[np.ndarray], bool]:
    """Closed form for rov-arm6: the wrist centre fixes q1 (two shoulder branches) and q2, q3 (elbow up
    and down); the wrist's X-Y-X angles follow from R_03ᵀ R (two branches): eight solutions."""
    d1, a2, a3, d6 = 0.2, 0.5, 0.45, 0.1
    R = m_M_e[:3, :3].tolist()
    wx, wy, wz = (m_M_e[i, 3] - d6 * R[i][0] for i in range(3))  # the wrist centre
    out, singular = [], False
    rho = math.sqrt(wx * wx + wy * wy)  # not math.hypot: its own rounding, which C's libm does not share
    singular |= rho < 1e-4
    for shoulder in (1.0, -1.0):
        q1 = math.atan2(shoulder * wy, shoulder * wx) if rho > 1e-12 else 0.0
        X, Z = shoulder * rho, d1 - wz
        c3 = (X * X + Z * Z - a2 * a2 - a3 * a3) / (2 * a2 * a3)
        if abs(c3) > 1.0 + 1e-12:
            continue
        c3 = max(-1.0, min(1.0, c3))
        s3_abs = math.sqrt(max(0.0, 1 - c3 * c3))
        singular |= s3_abs < SINGULAR_SIN
        c1, s1 = math.cos(q1), math.sin(q1)
        for s3 in (s3_abs, -s3_abs) if s3_abs > 0 else (0.0,):
            q3 = math.atan2(s3, c3)
            q2 = math.atan2(Z, X) - math.atan2(a3 * s3, a2 + a3 * c3)
            ca, sa = math.cos(q2 + q3), math.sin(q2 + q3)
            # the rows of R_03ᵀ, R_03 = Rz(q1) Ry(q2 + q3), against the columns of R: M = R_03ᵀ R
            r0, r1, r2 = (c1 * ca, s1 * ca, -sa), (-s1, c1, 0.0), (c1 * sa, s1 * sa, ca)

            def m(row, j, R=R):
                return row[0] * R[0][j] + row[1] * R[1][j] + row[2] * R[2][j]

            c5 = max(-1.0, min(1.0, m(r0, 0)))
            s5_abs = math.sqrt(max(0.0, 1 - c5 * c5))
            singular |= s5_abs < SINGULAR_SIN
            if s5_abs < 1e-9:  # only q4 + q6 is defined: keep q4 where it was (or at 0)
                q4 = 0.0 if q_near is None else float(q_near[3])
                out.append([q1, q2, q3, q4, math.acos(c5), math.atan2(m(r2, 1), m(r1, 1)) - q4])
                continue
            m10, m20, m01, m02 = m(r1, 0), m(r2, 0), m(r0, 1), m(r0, 2)
            for s5 in (s5_abs, -s5_abs):
                out.append(
                    [
                        q1,
                        q2,
                        q3,
                        math.atan2(m10 / s5, -m20 / s5),
                        math.atan2(s5, c5),
                        math.atan2(m01 / s5, m02 / s5),
                    ]
                )
    Q = (np.array(out).reshape(-1, 6) + math.pi) % (2 * math.pi) - math.pi
    return list(Q), singular


def _compiled(kernel):
    """A closed form by its compiled twin (vservo_cli/_kernels.c): the branches as rows of an array."""

    def solve(m_M_e: np.ndarray, q_near: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
        out = np.empty((8, 6))
        near = None if q_near is None else float(q_near[3])
        count, singular = kernel(np.ascontiguousarray(m_M_e, dtype=float), near, out)
        return out[:count], singular

    return solve


CLOSED_FORMS = (
    {("gantry6", "flange"): ik_gantry6, ("rov-arm6", "flange"): ik_rov_arm6}
    if native is None
    else {
        ("gantry6", "flange"): _compiled(native.ik_gantry6),
        ("rov-arm6", "flange"): _compiled(native.ik_rov_arm6),
    }
)


def ik(robot: Robot, m_M_e: np.ndarray, q_near: np.ndarray | None = None, tol: float = 1e-10) -> IKSolution:
    """q = f⁻¹(m_M_e), eq. (30): all solutions within the joint limits, nearest ``q_near`` first."""
    solver = CLOSED_FORMS.get((robot.name, robot.frame_name)) if robot.closed_form else None
    if solver is None:
        return ik_numeric(robot, m_M_e, robot.middle if q_near is None else q_near)
    branches, singular = solver(m_M_e, q_near)
    Q, keep = _select(robot, branches, robot.middle if q_near is None else q_near)
    if not keep:
        return IKSolution([], UNREACHABLE)
    return IKSolution([Q[i] for i in keep], SINGULAR if singular else OK, keep)  # rows: no fancy-index copy


def _select(robot: Robot, branches, ref: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """The branches as rows moved into the joint limits, and those within them, nearest ``ref`` first."""
    if native is None:
        return _select_python(robot, branches, ref)
    Q = np.ascontiguousarray(branches, dtype=float)
    if not len(Q):
        return Q, []
    return Q, native.ik_select(
        Q, robot.lower, robot.upper, robot.turn, np.ascontiguousarray(ref, dtype=float)
    )


def _select_python(robot: Robot, branches, ref: np.ndarray) -> tuple[np.ndarray, list[int]]:
    if not len(branches):
        return np.zeros((0, robot.nq)), []
    Q = _into_limits(robot, np.array(branches))
    keep = np.flatnonzero(np.all((Q >= robot.lower - 1e-9) & (Q <= robot.upper + 1e-9), axis=1))
    keep = keep[np.argsort(np.linalg.norm(Q[keep] - ref, axis=1), kind="stable")]
    return Q, keep.tolist()


def _into_limits(robot: Robot, Q: np.ndarray) -> np.ndarray:
    """Each row of Q with its revolute joints moved by a turn where that brings them within the limits."""
    turn = 2 * math.pi * robot.revolute
    up = (Q < robot.lower - 1e-9) & (Q + turn <= robot.upper + 1e-9)
    down = (Q > robot.upper + 1e-9) & (Q - turn >= robot.lower - 1e-9)
    return Q + turn * up - turn * down


def ik_numeric(
    robot: Robot,
    m_M_e: np.ndarray,
    q0: np.ndarray,
    tol: float = 1e-10,
    max_iterations: int = 100,
    restarts: int = 8,
    seed: int = 0,
) -> IKSolution:
    """Damped least squares on SE(3) with Pinocchio's log6 error, from ``q0`` then from random starts.

    A run that stalls with the error still large means the pose is out of reach from there; when
    every start stalls the answer is ``unreachable``; when the iteration limit stops a run that was
    still progressing, ``not-converged``.
    """
    import pinocchio as pin

    rng = None  # made on the first restart: most solves need none, and making one costs 20 µs
    target = pin.SE3(m_M_e)
    stalled = True
    starts = [np.clip(np.asarray(q0, dtype=float), robot.lower, robot.upper)]
    for attempt in range(restarts + 1):
        if attempt:
            rng = rng or np.random.default_rng(seed)
            starts.append(rng.uniform(robot.lower, robot.upper))
        q = starts[-1].copy()
        lam = 1e-6
        err = None
        for _ in range(max_iterations):
            pin.framesForwardKinematics(robot.model, robot.data, q)
            e = pin.log6(robot.data.oMf[robot.frame_id].actInv(target)).vector
            en = float(e @ e)
            if en < tol * tol:
                return IKSolution([q], OK if _well_conditioned(robot, q) else SINGULAR, [0])
            J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.frame_id, pin.LOCAL)
            if err is not None and en > err:
                lam *= 10
            else:
                lam = max(lam / 10, 1e-9)
            err = en
            dq = damped_least_squares(J, e, lam)
            q_new = np.minimum(np.maximum(q + dq, robot.lower), robot.upper)
            step = q_new - q
            if math.sqrt(step @ step) < 1e-12:
                break  # stalled at a limit or a local minimum with the error still there
            q = q_new
        else:
            stalled = False
    return IKSolution([], UNREACHABLE if stalled else NOT_CONVERGED)


def _well_conditioned(robot: Robot, q: np.ndarray) -> bool:
    s = np.linalg.svd(jacobian(robot, q), compute_uv=False)
    return bool(s[-1] > 1e-4 * s[0])


# ---------------------------------------------------------------------------------------------
# The pan/tilt head and the rig


@dataclass(frozen=True)
class PanTilt:
    """pt_M_c(pan, tilt) = R(pan_axis, a) · pan_M_tilt · R(tilt_axis, b) · tilt_M_c, where the joint
    angles (a, b) = scale · (pan, tilt) + offset come from the encoders' readings (pan, tilt)."""

    pan_axis: np.ndarray
    tilt_axis: np.ndarray
    pan_M_tilt: np.ndarray
    tilt_M_c: np.ndarray
    offset: tuple[float, float] = (0.0, 0.0)
    scale: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        for name in ("pan_axis", "tilt_axis", "pan_M_tilt", "tilt_M_c"):  # as the compiled kernel takes them
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))

    def angles(self, pan: float, tilt: float) -> tuple[float, float]:
        """The joint angles of the encoders' readings."""
        return self.scale[0] * pan + self.offset[0], self.scale[1] * tilt + self.offset[1]

    def pt_M_c(self, pan: float, tilt: float) -> np.ndarray:
        # A closed loop asks for the same angles several times an iteration: the last answer is kept
        # (outside the dataclass's fields, so equality and replace() ignore it).
        last = self.__dict__.get("_last")
        if last is not None and last[0] == pan and last[1] == tilt:
            return last[2].copy()
        a, b = self.angles(pan, tilt)
        if native is not None:
            M = np.empty((4, 4))
            native.pantilt(self.pan_axis, a, self.pan_M_tilt, self.tilt_axis, b, self.tilt_M_c, M)
        else:
            M = (
                homogeneous(rotation(a * self.pan_axis), np.zeros(3))
                @ self.pan_M_tilt
                @ homogeneous(rotation(b * self.tilt_axis), np.zeros(3))
                @ self.tilt_M_c
            )
        object.__setattr__(self, "_last", (pan, tilt, M))
        return M.copy()


@dataclass(frozen=True)
class Rig:
    """The rough extrinsics of section 2.1: pt_M_m and e_M_o hand-measured, the head's model."""

    pt_M_m: np.ndarray
    e_M_o: np.ndarray
    pantilt: PanTilt


def m_M_ec(rig: Rig, pan: float, tilt: float, cc_M_oc: np.ndarray) -> np.ndarray:
    """The end effector in F_m from the pose, eq. (31): m_M_pt · pt_M_cc · cc_M_oc · oc_M_ec."""
    return inverse(rig.pt_M_m) @ rig.pantilt.pt_M_c(pan, tilt) @ cc_M_oc @ inverse(rig.e_M_o)


# ---------------------------------------------------------------------------------------------
# Joints from vision, frame after frame


@dataclass(frozen=True)
class JointResult:
    """One frame's joint estimate, or why there is none; ``std`` from the pose's standard deviations."""

    q: np.ndarray | None
    status: str  # ok, no-pose, unreachable, singular, not-converged
    branch: int | None = None
    std: np.ndarray | None = None
    solutions: int = 0  # how many the inverse geometric model had


BRANCH_JUMP = 1.0  # rad (or m) of one joint between two frames: a change of posture, not a motion


def estimate_joints(robot: Robot, rig: Rig, frames, q0: np.ndarray | None = None):
    """q from each frame's pose and head angles: eq. (31) then eq. (30).

    ``frames`` yields (cc_M_oc or None, pan, tilt, σ of (t, θu) or None). The first frame takes the
    solution nearest ``q0`` (the operator's choice) or, without it, nearest the middle of the joint
    ranges, with a warning when there are several; later frames the one nearest the previous q. A
    solution more than BRANCH_JUMP from the previous frame's in some joint is ``branch-jump``: the
    arm cannot have moved so far, the inverse model has changed posture (give --q0).
    """
    previous = None
    for k, (cc_M_oc, pan, tilt, std) in enumerate(frames):
        if cc_M_oc is None:
            yield JointResult(None, NO_POSE)
            continue
        result = joints_from_pose(robot, m_M_ec(rig, pan, tilt, cc_M_oc), previous, q0)
        if result.q is None:
            yield result
            continue
        if previous is None and q0 is None and result.solutions > 1:
            warnings.warn(
                f"frame {k}: {result.solutions} solutions of the inverse geometric model; "
                "taking the one nearest the middle of the joint ranges (give --q0 to choose)",
                VservoWarning,
                stacklevel=2,
            )
        sigma = None if std is None else _joint_std(robot, rig, pan, tilt, cc_M_oc, result.q, std)
        status = result.status
        if previous is not None and status == OK and np.abs(result.q - previous).max() > BRANCH_JUMP:
            status = (
                BRANCH_JUMP_STATUS  # the nearest solution is another posture: not a motion between frames
            )
        previous = result.q
        yield JointResult(result.q, status, result.branch, sigma, result.solutions)


def joints_from_pose(
    robot: Robot, m_M_e: np.ndarray, previous: np.ndarray | None, q0: np.ndarray | None = None
) -> JointResult:
    """One frame's q from the end effector's pose, eq. (30): the solution nearest the previous
    frame's q, or nearest ``q0`` (the operator's choice of branch) when there is none yet."""
    solution = ik(robot, m_M_e, previous if previous is not None else q0)
    if not solution.solutions:
        return JointResult(None, solution.status)
    return JointResult(
        solution.solutions[0], solution.status, solution.branches[0], None, len(solution.solutions)
    )


def _joint_std(robot, rig, pan, tilt, cc_M_oc, q, std, h: float = 1e-6) -> np.ndarray | None:
    """σ of q from σ of the pose's (t, θu), by central differences of the inverse model."""
    from vservo_cli.core.geometry import from_pose, to_pose

    t, tu = to_pose(cc_M_oc)
    p = np.concatenate([t, tu])
    D = np.zeros((robot.nq, 6))
    for i in range(6):
        qs = []
        for sign in (1, -1):
            pp = p.copy()
            pp[i] += sign * h
            sol = ik(robot, m_M_ec(rig, pan, tilt, from_pose(pp[:3], pp[3:])), q)
            if not sol.solutions:
                return None
            qs.append(sol.solutions[0])
        D[:, i] = (qs[0] - qs[1]) / (2 * h)
    return np.sqrt((D**2) @ (np.asarray(std) ** 2))
