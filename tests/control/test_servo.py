"""The controller as a component: it sees only its belief and measurements, and any world can drive it."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import run_vservo
from vservo_cli.control.messages import Measurement
from vservo_cli.core.camera import project
from vservo_cli.core.geometry import inverse, thetau
from vservo_cli.core.target import visible
from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import load_scenario, servo_of, truth
from vservo_cli.robot.model import fk
from vservo_cli.sim.render import RenderOptions, render
from vservo_cli.sim.world import World

ROOT = Path(__file__).resolve().parents[2]


def test_a_controller_built_by_hand_loads_nothing_of_the_simulator():
    """A Servo built from the controller's own types (as a live arm's driver builds it) loads no
    module of the simulator, the experiments or the scenario schema (the static side of this is
    tests/test_layers.py)."""
    code = (
        "import sys, numpy as np\n"
        "from vservo_cli.control.params import Belief, Convergence, Gains, Step, DisplacementTask\n"
        "from vservo_cli.control.servo import Servo\n"
        "from vservo_cli.core.camera import Camera\n"
        "from vservo_cli.io.rig_file import read_rig\n"
        "from vservo_cli.io.target_file import load_target\n"
        "from vservo_cli.robot.model import load_robot\n"
        "belief = Belief(Camera(800, 800, 320, 240, 640, 480), read_rig('calib/rig.yaml'), load_robot('gantry6'),"
        " load_target('cylinder'))\n"
        "Servo(belief, DisplacementTask(translation_mm=(0, 0, 100)), Gains(), Convergence(), period=0.04)\n"
        "print(' '.join(m for m in sys.modules if m.startswith('vservo_cli.')))\n"
    )
    loaded = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    ).stdout.split()
    assert "vservo_cli.control.servo" in loaded
    assert not [m for m in loaded if m.split(".")[1] in ("sim", "experiment", "reporting", "cli")], loaded


def outside_simulator(sc, steps: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    """A world written here, not the package's: the true arm integrating q̇ exactly, the true
    camera projecting the dots, a head that turns as told. Returns the target's true pose in F_m at
    the start and at the end."""
    true = truth(sc)
    q, pan, tilt = true.q0.copy(), 0.0, 0.0

    def m_M_o():
        return fk(true.robot, q) @ true.rig.e_M_o

    def seen(t):
        c_M_o = inverse(true.rig.pantilt.pt_M_c(pan, tilt)) @ true.rig.pt_M_m @ m_M_o()
        rows = np.flatnonzero(visible(true.target, c_M_o, 0.25))
        uv = project(true.camera, true.target.xyz[rows] @ c_M_o[:3, :3].T + c_M_o[:3, 3])
        return Measurement(t, np.array(true.target.ids)[rows], uv, pan, tilt)

    servo = servo_of(sc)
    start = m_M_o()
    assert servo.start(seen(0.0)) == "ok"
    for k in range(1, steps):
        cmd = servo.step(seen(k * sc.dt))
        if cmd.done:
            break
        q = q + cmd.qdot * sc.dt
        pan, tilt = pan + cmd.head_rates[0] * sc.dt, tilt + cmd.head_rates[1] * sc.dt
    assert servo.state.status == "converged"
    return start, m_M_o()


@pytest.mark.parametrize("head", ["true", "false"])
def test_an_outside_simulator_reaches_the_move_through_the_api(backend, head):
    """Driven only through Servo, Measurement and Command, noise-free, the 300 mm move along the
    target's x is made within 1 mm and 0.2° in the true object frame, with the head turning or not
    (the rough rig cancels for an object-frame task: the dots are the truth)."""
    sc = load_scenario(
        "paper-table2-trans",
        [
            "pixel_noise=0",
            f"pantilt_control={head}",
            "convergence.translation_mm=0.05",
            "convergence.rotation_deg=0.01",
        ],
    )
    start, end = outside_simulator(sc)
    oi_M_o = inverse(start) @ end
    np.testing.assert_allclose(1e3 * oi_M_o[:3, 3], [300, 0, 0], atol=1.0)
    assert np.degrees(np.linalg.norm(thetau(oi_M_o[:3, :3]))) < 0.2


class WorldAsRig:
    """The simulated world standing in for a live rig: camera images rendered with the true camera,
    the head's odometry, and commands sent to the plant."""

    def __init__(self, sc):
        self.world = World(truth(sc))
        self.frames = 0

    def grab(self) -> np.ndarray:
        w = self.world
        self.frames += 1
        return render(w.target, w.camera, w.c_M_o(), RenderOptions(texture=20.0, seed=self.frames)).image

    def head_angles(self) -> tuple[float, float]:
        return self.world.head.pan, self.world.head.tilt

    def send(self, qdot, head_rates, dt) -> None:
        self.world.arm.step(qdot, dt)
        self.world.head.step(head_rates, dt)


@pytest.mark.slow
def test_the_docs_driver_runs_as_written():
    """The docs' driver for a live arm (docs/python-api.md) — images, the tracker, servo.step — run
    with the simulated world as the rig, makes the move the offline loop makes (within 5 mm / 1°)."""
    page = (ROOT / "docs" / "python-api.md").read_text()
    code = next(b for b in re.findall(r"```python\n(.*?)```", page, re.S) if "rig.grab()" in b)
    sc = load_scenario("paper-table2-trans", ["pixel_noise=0"])
    rig = WorldAsRig(sc)
    start = fk(rig.world.robot, rig.world.arm.q)
    namespace = {"rig": rig, "print": lambda *a: None}
    exec(compile(code, "docs/python-api.md", "exec"), namespace)
    assert namespace["servo"].state.status == "converged"
    believed_e_M_o = namespace["servo"].belief.rig.e_M_o  # the offline loop's judge measures with it
    oi_M_o = inverse(start @ believed_e_M_o) @ fk(rig.world.robot, rig.world.arm.q) @ believed_e_M_o
    offline = run(load_scenario("paper-table2-trans", ["pixel_noise=0", "pantilt_control=false"]))
    np.testing.assert_allclose(1e3 * oi_M_o[:3, 3], offline.achieved[:3], atol=5)
    np.testing.assert_allclose(np.degrees(thetau(oi_M_o[:3, :3])), offline.achieved[3:], atol=1)


def test_measured_q_comes_in_the_measurement():
    """An instrumented arm passes q in its measurements and the servo uses it as is: every q̂ of
    the time series is the plant's q of that iteration."""
    r = run(load_scenario("paper-table2-rot", ["measured_q=true", "pixel_noise=0"]))
    assert r.converged
    np.testing.assert_array_equal(np.array(r.series.q_hat), np.array(r.series.q))


@pytest.mark.parametrize(
    "override,needle",
    [
        ("task={kind: velocity}", "task.segments: missing key"),
        ("task={kind: image}", "task.learn_q: missing key"),
        ("task={kind: image, learn_q: [0,0,0,0,0.5,0], segments: []}", "task.segments: unknown key"),
        ("task={kind: displacement, learn_q: [0,0,0,0,0.5,0]}", "task.learn_q: unknown key"),
        ("task={kind: turn}", "does not match any of the expected tags"),
        ("on_unreachable=skip", "on_unreachable: Input should be 'stop' or 'hold'"),
    ],
)
def test_a_task_is_one_of_three_kinds(tmp_path, override, needle):
    """The task is a tagged union: a velocity task without segments, an image without learn_q, or a
    key of another kind is exit 2 naming the key."""
    r = run_vservo("replay", "paper-table2-trans", "--set", override, "--out", tmp_path)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_the_goal_as_the_current_camera_sees_it():
    """Command.cc_M_od (eq. (10)) is where the believed goal m_M_od is seen through the believed
    head at the measured angles: the same pose as eq. (7)'s goal brought into the current camera."""
    sc = load_scenario("paper-table2-full", ["pixel_noise=0"])
    world = World(truth(sc))
    servo = servo_of(sc)
    assert servo.start(world.measure(0.0)) == "ok"
    world.head.pan, world.head.tilt = 0.05, -0.03  # the head has turned since the start
    cmd = servo.step(world.measure(sc.dt))
    rig = servo.belief.rig
    cc_M_pt = inverse(rig.pantilt.pt_M_c(0.05, -0.03))
    np.testing.assert_allclose(cmd.cc_M_od, cc_M_pt @ rig.pt_M_m @ cmd.reference, atol=1e-12)


