"""Robot models through Pinocchio: a URDF (or a built-in name) loaded once, its forward kinematics
and its Jacobian.

``fk`` gives m_M_e, the end-effector frame in the manipulator base frame F_m; ``jacobian`` maps q̇ to
the end-effector twist (v of its origin, ω) with base-frame axes, which eq. (9) inverts.
"""

import functools
import math
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from vservo_cli import kernels
from vservo_cli.core.builtin import resolve
from vservo_cli.core.captured import NativeStderr
from vservo_cli.core.errors import VservoError, VservoWarning
from vservo_cli.core.files import read_text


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
    continuous: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # no limits: it turns on
    closed_form: bool = True  # the URDF as written: a built-in's closed form holds (not when perturbed)
    locked: dict[str, float] = field(default_factory=dict)  # the joints held (--lock, or off the chain) and at what

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def middle(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    @functools.cached_property
    def base_link(self) -> str:
        """The URDF's root link: the first body on the universe (F_m, which fk's poses are in)."""
        return next(
            f.name for f in self.model.frames if "BODY" in str(f.type) and _parent_joint(f) == 0
        ).removesuffix(":link")

    @functools.cached_property
    def chain(self):
        """The joints from the base to the end effector as the kernels' `Chain`, or None where one
        of them is no plain revolute or prismatic joint (a mimic: Pinocchio computes it)."""
        return serial_chain(self.model, self.frame_id)

    @functools.cached_property
    def search_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The bounds the numeric inverse model keeps q within: the limits, none for a continuous joint."""
        return np.where(self.continuous, -np.inf, self.lower), np.where(self.continuous, np.inf, self.upper)

    @functools.cached_property
    def turn(self) -> np.ndarray:
        """2π for a revolute joint, 0 for a prismatic one (float64, contiguous)."""
        return 2 * math.pi * np.asarray(self.revolute, dtype=float)


def load_robot(name_or_path: str | Path, ee_frame: str | None = None, lock: dict[str, float] | None = None) -> Robot:
    """A URDF file, or a built-in robot (gantry6, rov-arm6); the end effector is ``ee_frame``, or
    the frame that ends the arm's chain (`end_effectors`), refused when that is not unique.

    Continuous joints are revolute over [-π, π] to Pinocchio and turn on past them for the
    solvers (`continuous`; ik unwraps them to the nearest turn). A mimic joint follows its leader (Pinocchio's
    mimic support: it has no coordinate of q). Joints that do not move the end effector (a gripper's
    fingers) are locked at their neutral values, saying which; ``lock`` holds more joints at the
    values given (a 7-joint arm solved as a 6-joint one). A link that shares its name with a joint is
    ``NAME:link``.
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
    name, model, frame_id, lower, upper, joints, revolute, continuous, locked, held_at = _parsed_robot(
        str(path), stat.st_mtime_ns, stat.st_size, ee_frame, tuple(sorted((lock or {}).items()))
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
        continuous,
        closed_form=not lock,  # a held joint leaves fewer than the closed form's six
        locked=dict(held_at),
    )


@functools.lru_cache(maxsize=32)
def _parsed_robot(path_str: str, mtime_ns: int, size: int, ee_frame: str | None, lock: tuple = ()):
    """One URDF parsed once per version of it (every run of a sweep loads the same robots); its model
    is copied before anything perturbs it, and its arrays are read-only, as they are shared."""
    import pinocchio as pin

    path = Path(path_str)
    text, turning = _prepared_urdf(path)
    log = NativeStderr()  # urdfdom writes its reasons to the process's stderr from C++
    try:
        with log:
            model = pin.buildModelFromXML(text, True)  # mimic joints follow their leader: no coordinate
    except Exception as e:  # Pinocchio raises ValueError or RuntimeError with a multi-line message
        model, failure = None, str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
    finally:
        log.close()
    if model is None:
        # urdfdom's first reason instead of Pinocchio's summary
        reasons = [line.split("Error:", 1)[1].strip() for line in log.lines if "Error:" in line]
        raise VservoError(
            f"{path}: not a URDF that Pinocchio can load ({reasons[0] if reasons else failure})"
        )
    if model.nq != model.nv:
        raise VservoError(
            f"{path}: spherical or free-flyer joints are not supported (nq={model.nq}, nv={model.nv})"
        )
    if model.nq == 0:
        raise VservoError(f"{path}: the robot has no joint")
    frame_id = _frame(model, path, ee_frame, text)
    model, frame_id, locked, held_at = _lock_off_chain(pin, model, frame_id, path, dict(lock))
    if model.nq == 0:
        raise VservoError(f"{path}: no joint is left to move {model.frames[frame_id].name} (locked, or off its chain)")
    if model.nq > 6:
        if locked:  # the error is not kept: said at every load that meets it
            warnings.warn(locked, VservoWarning, stacklevel=3)
        moving = [model.names[i] for i in _moving(model)]
        raise VservoError(
            f"{path}: {model.nq} joints move {model.frames[frame_id].name} ({', '.join(moving)}); a pose fixes "
            "6, the rest would drift unseen along the null space: vservo solves arms of 6 joints or fewer "
            "(hold one with --lock JOINT=VALUE, or lock: in a scenario)"
        )
    lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    # URDFs without limits give ±1.8e308: keep the solver in a sensible range
    lower = np.where(np.isfinite(lower) & (lower > -1e6), lower, -math.pi)
    upper = np.where(np.isfinite(upper) & (upper < 1e6), upper, math.pi)
    revolute = np.array([model.joints[i].shortname().startswith("JointModelR") for i in _moving(model)])
    for a in (lower, upper, revolute):
        a.flags.writeable = False
    joints = tuple(model.names[i] for i in _moving(model))
    continuous = np.array([n in turning for n in joints], dtype=bool)
    continuous.flags.writeable = False
    return model.name or path.stem, model, frame_id, lower, upper, joints, revolute, continuous, locked, held_at


MAX_URDF_JOINTS = 256  # beyond it no arm; Pinocchio's parser crashes on chains of thousands


def _check_tree(path: Path, root: ET.Element) -> None:
    """A URDF is a tree of at most MAX_URDF_JOINTS joints: a link with two parents, or a chain that
    comes back to itself, is exit 2 naming it, before Pinocchio (or the search for the end
    effector) walks it for ever."""
    joints = root.findall("joint")
    if len(joints) > MAX_URDF_JOINTS:
        raise VservoError(f"{path}: {len(joints)} joints; vservo loads URDFs of at most {MAX_URDF_JOINTS}")
    for j in joints:
        axis = j.find("axis")
        if j.get("type") != "fixed" and axis is not None:
            try:
                xyz = [float(x) for x in axis.get("xyz", "1 0 0").split()]
            except ValueError:
                xyz = []
            if len(xyz) != 3 or not all(math.isfinite(x) for x in xyz) or not any(xyz):
                raise VservoError(f"{path}: joint {j.get('name')}'s axis {axis.get('xyz')!r} is no direction (three finite numbers, not all zero)")
    parent: dict[str, str] = {}
    for j in joints:
        child, up = j.find("child"), j.find("parent")
        if child is None or up is None:
            continue  # Pinocchio names the fault
        name = child.get("link")
        if name in parent:
            raise VservoError(f"{path}: link {name} is the child of two joints; a URDF is a tree")
        parent[name] = up.get("link")
    for start in parent:
        seen, link = {start}, parent[start]
        while link in parent:
            if link in seen:
                raise VservoError(f"{path}: the joints form a cycle through link {link}; a URDF is a tree")
            seen.add(link)
            link = parent[link]


def _prepared_urdf(path: Path) -> tuple[str, set[str]]:
    """The URDF's text as the inverse models need it, and its continuous joints' names: each made
    revolute over [-π, π] for Pinocchio (which would give it two coordinates, cos and sin; the
    solvers let it turn on past them, `Robot.continuous`), and
    a link that shares its name with a joint renamed NAME:link (Pinocchio's reduction of the model
    looks joints up by name alone, and fails on such a pair)."""
    try:
        text = read_text(path, "URDF")
    except (OSError, UnicodeDecodeError) as e:
        raise VservoError(f"{path}: cannot read ({e})") from None
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return text, set()  # Pinocchio names the fault
    _check_tree(path, root)
    joints = {j.get("name") for j in root.iter("joint")}
    shared = {link.get("name") for link in root.iter("link")} & joints
    continuous = [j for j in root.iter("joint") if j.get("type") == "continuous"]
    turning = {j.get("name") for j in continuous}
    if not shared and not continuous:
        return text, turning
    for joint in continuous:
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
        limit.set("lower", repr(-math.pi))
        limit.set("upper", repr(math.pi))
    for link in root.iter("link"):
        if link.get("name") in shared:
            link.set("name", f"{link.get('name')}:link")
    for joint in root.iter("joint"):
        for end in (joint.find("parent"), joint.find("child")):
            if end is not None and end.get("link") in shared:
                end.set("link", f"{end.get('link')}:link")
    return ET.tostring(root, encoding="unicode"), turning


FINGER = re.compile(r"finger|jaw|knuckle|thumb|claw", re.IGNORECASE)
GRIPPER = re.compile(f"gripper|{FINGER.pattern}", re.IGNORECASE)


def end_effectors(text: str) -> list[str]:
    """The links that may end the arm, by rule. A gripper's joint — one with a mimic tag (even one
    declared fixed: it moves with the gripper), or a moving joint whose name says gripper, finger,
    jaw, knuckle, thumb or claw — moves what hangs from it: those links are none of the arm's. Of
    the others, the arm's chain is the joints that move every leaf moved at all; a candidate is moved
    by that chain alone, has no child that is, and is no finger hung from the chain by fixed joints
    (a name with finger, jaw, knuckle, thumb or claw on its way)."""
    root = ET.fromstring(text)
    up = {j.find("child").get("link"): j for j in root.findall("joint") if j.find("child") is not None}

    def gripper_joint(joint) -> bool:
        return joint.find("mimic") is not None or (joint.get("type") != "fixed" and bool(GRIPPER.search(joint.get("name", ""))))

    def in_gripper(link: str) -> bool:
        while link in up:
            if gripper_joint(up[link]):
                return True
            link = up[link].find("parent").get("link")
        return False

    links = [link.get("name") for link in root.findall("link") if not in_gripper(link.get("name"))]
    below: dict[str, list[str]] = {}
    for child in links:
        if child in up:
            below.setdefault(up[child].find("parent").get("link"), []).append(child)

    def moved_by(link: str) -> frozenset[str]:
        joints = set()
        while link in up:
            joint = up[link]
            if joint.get("type") != "fixed":
                joints.add(joint.get("name"))
            link = joint.find("parent").get("link")
        return frozenset(joints)

    def names_on_arm(link: str, arm: set[str]) -> list[str]:
        """The links and joints from ``link`` up to where the arm's last joint moves it."""
        names = [link]
        while link in up and (parent := up[link].find("parent").get("link")) in arm:
            names += [up[link].get("name"), parent]
            link = parent
        return names

    moving_leaves = [moved_by(link) for link in links if link not in below and moved_by(link)]
    if not moving_leaves:
        return []
    chain = frozenset.intersection(*moving_leaves)
    if not chain:  # limbs apart (two arms, legs): no one chain
        return []
    arm = {link for link in links if moved_by(link) == chain}
    return [
        link for link in links
        if link in arm and not any(c in arm for c in below.get(link, []))
        and not any(FINGER.search(n) for n in names_on_arm(link, arm))
    ]  # fmt: skip


def _frame(model, path: Path, ee_frame: str | None, text: str) -> int:
    """The end effector's frame: the one named, or the one `end_effectors` finds alone; a name
    shared by a joint and a link is asked about (NAME:joint or NAME:link)."""
    if ee_frame is None:
        try:
            found = end_effectors(text)
        except (ET.ParseError, AttributeError):  # a joint without parent or child: Pinocchio took it
            found = []
        bodies = [i for i, f in enumerate(model.frames) if f.name in found and "BODY" in str(f.type)]
        if len(bodies) == 1:
            return bodies[0]
        if not bodies:
            names = ", ".join(dict.fromkeys(f.name for f in model.frames[1:] if "BODY" in str(f.type)))
            raise VservoError(f"{path}: no link ends the arm alone; name it with --ee-frame (links: {names})")
        raise VservoError(
            f"{path}: which link is the end effector? {', '.join(model.frames[i].name for i in bodies)} "
            "each end the arm; name one with --ee-frame"
        )
    name, _, kind = ee_frame.partition(":")
    renamed = [i for i, f in enumerate(model.frames) if f.name == f"{name}:link"]  # by _prepared_urdf
    if kind == "link" and renamed:
        return renamed[0]
    matches = [i for i, f in enumerate(model.frames) if f.name == name] + ([] if kind else renamed)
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


def _lock_off_chain(pin, model, frame_id: int, path: Path, held: dict[str, float]):
    """Lock the joints that are not between the base and the end effector (at their neutral
    values), and the ``held`` ones at the values given; (model, frame, what to warn of or None, the
    locked joints of one coordinate and their values, as a JointState names them)."""
    frame = model.frames[frame_id]
    chain = set(model.supports[_parent_joint(frame)])
    unknown = [n for n in held if not model.existJointName(n)]
    if unknown:
        names = ", ".join(model.names[i] for i in _moving(model))
        raise VservoError(f"--lock {unknown[0]}: no such joint in {path} (joints: {names})")
    q = pin.neutral(model)
    for name, value in held.items():
        joint = model.joints[model.getJointId(name)]
        if joint.nq != 1:
            raise VservoError(f"--lock {name}: a joint of one coordinate is held, not a {joint.shortname()}")
        lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        if not lo <= value <= hi:
            raise VservoError(f"--lock {name}={value:g}: beyond the joint's limits [{lo:g}, {hi:g}]")
        q[joint.idx_q] = value
    lock = [j for j in range(1, model.njoints) if j not in chain or model.names[j] in held]
    if not lock:
        return model, frame_id, None, ()
    at = tuple((model.names[j], _angle(q, model.joints[j])) for j in lock if model.joints[j].nq in (1, 2))
    off = [model.names[j] for j in lock if model.names[j] not in held]
    said = (
        f"{path}: locked {', '.join(off)} at the neutral position: not between the base and {frame.name}"
        if off else None
    )  # fmt: skip
    reduced = pin.buildReducedModel(model, lock, q)
    return reduced, reduced.getFrameId(frame.name, frame.type), said, at


def _angle(q: np.ndarray, joint) -> float:
    """A joint's value in q: its coordinate, or a continuous joint's angle from its (cos, sin)."""
    if joint.nq == 2:
        return math.atan2(float(q[joint.idx_q + 1]), float(q[joint.idx_q]))
    return float(q[joint.idx_q])


def _parent_joint(frame) -> int:
    """A frame's joint (Pinocchio 3 names it parentJoint, 2 parent)."""
    return frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent


def _moving(model) -> list[int]:
    """The joints that have a coordinate of q, in its order (a mimic joint follows its leader's)."""
    return [i for i in range(1, model.njoints) if model.joints[i].nq]


def perturbed(robot: Robot, origins: list[np.ndarray], offsets: list[float]) -> Robot:
    """The same arm with each joint's placement in its parent composed with ``origins[i]`` and its
    zero moved by ``offsets[i]`` (fk_b(q) moves joint i as the original would at q_i + offset):
    an arm model with the errors of one drawn from its datasheet. Its inverse model is numeric."""
    import pinocchio as pin

    model = robot.model.copy()
    for i, o_M, offset in zip(_moving(model), origins, offsets, strict=True):
        joint = model.joints[i]
        q = pin.neutral(model)
        q[joint.idx_q] = offset
        data = joint.createData()
        joint.calc(data, q)
        model.jointPlacements[i] = model.jointPlacements[i] * pin.SE3(o_M) * data.M
    return replace(robot, model=model, data=model.createData(), closed_form=False)


AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def serial_chain(model, frame_id: int):
    """The kernels' Chain of the joints that move frame ``frame_id`` (see `Robot.chain`)."""
    frame = model.frames[frame_id]
    path, j = [], _parent_joint(frame)
    while j > 0:
        path.append(j)
        j = model.parents[j]
    placements, axes, prismatic, index = [], [], [], []
    for j in reversed(path):
        joint, kind = model.joints[j], model.joints[j].shortname().removeprefix("JointModel")
        if kind[:1] in "RP" and kind[1:] in AXES:
            axis = AXES[kind[1:]]
        elif kind in ("RevoluteUnaligned", "PrismaticUnaligned"):
            axis = tuple(joint.extract().axis)
        else:
            return None
        placements.append(model.jointPlacements[j].homogeneous)
        axes.append(axis)
        prismatic.append(float(kind.startswith("P")))
        index.append(float(joint.idx_q))
    return kernels.chain(np.reshape(placements, (-1, 4, 4)), np.reshape(axes, (-1, 3)), np.array(prismatic),
                         np.array(index), frame.placement.homogeneous)  # fmt: skip


def fk(robot: Robot, q: np.ndarray) -> np.ndarray:
    """m_M_e: the end-effector frame in the base frame at joint values q."""
    import pinocchio as pin

    pin.forwardKinematics(robot.model, robot.data, np.asarray(q, dtype=float))
    return pin.updateFramePlacement(robot.model, robot.data, robot.frame_id).homogeneous  # a new array


def jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """6 x n: q̇ → (v of the end-effector origin, ω), both with the base frame's axes."""
    import pinocchio as pin

    J = pin.computeFrameJacobian(  # a new array
        robot.model, robot.data, np.asarray(q, dtype=float), robot.frame_id, pin.LOCAL_WORLD_ALIGNED
    )
    return J.reshape(6, robot.nq)  # eigenpy gives a one-joint arm's 6 x 1 as a vector
