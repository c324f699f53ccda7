"""Every error the paper names, modelled: what each does to the servo, and what it cannot do."""

import itertools

import numpy as np
import pytest

from vservo_cli.core.camera import Camera
from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import believed, load_scenario, truth
from vservo_cli.sim.world import World

TIGHT = [
    "pixel_noise=0",
    "convergence.translation_mm=0.05",
    "convergence.rotation_deg=0.01",
    "max_iterations=4000",
]
# an arm drawn from a datasheet that is a centimetre and a degree off at every joint
ARM = [
    "errors.arm.origins=" + str([{"t": [0.01, -0.01, 0.01], "thetau": [0.017, -0.017, 0.017]}] * 6),
    "errors.arm.offsets=[0.01,0.01,0.01,0.017,0.017,0.017]",
]
HEAD = [
    "errors.head.tilt_M_c.thetau=[0.03,-0.02,0.02]",
    "errors.head.pan_M_tilt.t=[0.01,0.01,0]",
    "errors.head.pan_offset=0.02",
    "errors.head.tilt_scale=0.05",
]
RIG = ["errors.rig.pt_M_m.t=[0.03,-0.02,0.02]", "errors.rig.pt_M_m.thetau=[0.03,0.02,-0.03]"]
EXACT_RIG = [
    "rig_error={}",
    "errors={}",
]  # the paper scenarios' rough rig and head removed: q̂ then depends on the arm model only


def achieved(name, *sets):
    r = run(load_scenario(name, [*TIGHT, *sets]))
    assert r.converged, r.status
    return r


def assert_same_end(a, b, mm=1.0, deg=0.2):
    assert np.abs(a.achieved[:3] - b.achieved[:3]).max() < mm, (a.achieved, b.achieved)
    assert np.abs(a.achieved[3:] - b.achieved[3:]).max() < deg, (a.achieved, b.achieved)


@pytest.mark.parametrize("name", ["paper-table1", "paper-table2-full"])
def test_arm_model_errors_only_change_the_way_not_the_end(name):
    """An image to reach and an object-frame displacement end where they end with an exact arm
    model (within 1 mm / 0.2°), with every joint's placement a centimetre and a degree off — while
    the estimated q is visibly wrong: the arm model only shapes the path (eq. (9)'s Jacobian)."""
    exact, rough = achieved(name, *EXACT_RIG), achieved(name, *EXACT_RIG, *ARM)
    assert_same_end(exact, rough)
    q_error = np.abs(np.array(rough.series.q_hat) - np.array(rough.series.q)).max(axis=0)
    assert q_error[:3].max() > 0.03 and q_error[3:].max() > 0.05  # 3 cm, 3°: q̂ is not the arm's q
    assert np.abs(np.array(exact.series.q_hat)[-1] - np.array(exact.series.q)[-1]).max() < 2e-3


def test_a_head_model_error_moves_the_pantilt_run_only():
    """With the head turning, its model's errors (a placement, an encoder's zero and scale) change
    where an object-frame move ends; with the head fixed they are a constant of the rig and cancel."""
    turning = achieved("paper-table2-full"), achieved("paper-table2-full", *HEAD)
    assert np.abs(turning[0].achieved - turning[1].achieved).max() > 2.0
    assert_same_end(*(achieved("paper-table2-full", "pantilt_control=false", *h) for h in ([], HEAD)))


def test_a_base_error_cancels_in_the_object_frame_not_in_the_reference_frame():
    """A hand-measured pt_M_m 3 cm and 2° off cancels for a displacement in the initial object frame
    (vision sees the target itself) and not for one in the reference frame, which it rotates."""
    assert_same_end(achieved("paper-table2-full"), achieved("paper-table2-full", *RIG))
    ref = ["task.frame=reference"]
    a, b = achieved("paper-table2-full", *ref), achieved("paper-table2-full", *ref, *RIG)
    assert (
        np.abs(a.achieved[:3] - b.achieved[:3]).max() > 5
        and np.abs(a.achieved[3:] - b.achieved[3:]).max() > 1
    )


def test_the_believed_half_is_the_truth_composed_with_the_errors():
    """Each error lands in the believed object it names, and the truth keeps the scenario's values."""
    sets = [
        "errors={}",
        "errors.camera.px=0.1",
        "errors.camera.v0=-0.05",
        "camera_error=0.2",
        "errors.camera.distortion=[0.05,0,0,0,0]",
        "errors.head.pan_scale=0.02",
        "errors.head.tilt_offset=0.01",
        "errors.target.scale=0.01",
        "errors.target.dots=0.001",
        *ARM,
    ]
    sc = load_scenario("paper-table2-trans", sets)
    b, t = believed(sc), truth(sc)
    assert t.camera == Camera(1000.0, 1000.0, 320.0, 240.0, 640, 480)
    assert (b.camera.px, b.camera.py, b.camera.u0, b.camera.v0) == pytest.approx((1300, 1200, 384, 276))
    assert b.camera.dist == pytest.approx((0.05, 0, 0, 0, 0))
    assert b.rig.pantilt.angles(0.5, 0.2) == pytest.approx((0.51, 0.21))
    offsets = b.target.xyz - 1.01 * t.target.xyz
    assert 0.0005 < offsets.std() < 0.0015 and np.abs(offsets).max() < 0.005
    q = np.array([0.1, -0.1, 0.05, 0.3, 0.6, -0.2])
    from vservo_cli.robot.model import fk

    moved = np.linalg.norm(fk(b.robot, q)[:3, 3] - fk(t.robot, q)[:3, 3])
    assert 0.02 < moved < 0.2 and not b.robot.closed_form and t.robot.closed_form


def test_latency_delivers_old_frames_and_makes_the_arm_overshoot():
    """errors.latency: the controller gets the frame captured that long ago (with its own stamp);
    at 0.8 s the 300 mm move overshoots by more than 10 mm, where without latency it never does."""
    sc = load_scenario("paper-table2-trans", ["pixel_noise=0", "errors.latency=0.12"])
    world = World(truth(sc))
    stamps = [world.measure(k * sc.dt).t for k in range(6)]
    np.testing.assert_allclose(stamps, [0.0, 0.0, 0.0, 0.0, 0.04, 0.08])

    def overshoot(latency):
        r = run(load_scenario("paper-table2-trans", ["pixel_noise=0", f"errors.latency={latency}"]))
        assert r.converged
        return max(p[0] for p in r.progress) - r.achieved[0]

    assert overshoot(0.0) < 0.5 and overshoot(0.8) > 10


def test_latency_acts_in_continuous_time():
    """The image is the scene at t − latency, the arm and head interpolated between plant steps:
    stamps fall between frames, and on Table 2's move the true path departs from the latency-free
    one by more the older the image, over 0–80 ms (1 ms and 39 ms no longer give the same run)."""
    sc = load_scenario("paper-table2-trans", ["pixel_noise=0", "errors.latency=0.013"])
    world = World(truth(sc))
    np.testing.assert_allclose([world.measure(k * sc.dt).t for k in range(3)], [0.0, 0.027, 0.067])

    def path(latency):
        r = run(load_scenario("paper-table2-trans", ["pixel_noise=0", f"errors.latency={latency}"]))
        assert r.converged
        return np.array([M[:3, 3] for M in r.trajectory])

    free = path(0.0)

    def departure(latency):
        T = path(latency)
        n = min(len(T), len(free))
        return float(np.sqrt(np.mean(np.sum((T[:n] - free[:n]) ** 2, axis=1))))

    latencies = [0.001, 0.005, 0.01, 0.02, 0.039, 0.06, 0.08]
    rms = [departure(L) for L in latencies]
    assert rms[0] > 0 and all(b > a for a, b in itertools.pairwise(rms)), rms


@pytest.mark.slow
@pytest.mark.parametrize(
    "override,needle",
    [
        ("errors.arm.offsets=[0.1,0.2]", "errors.arm.offsets: 2 entries; gantry6 has 6 joints"),
        ("errors.camera.px=-1.5", "makes px non-positive"),
        ("errors.camera.distortion=[0.1]", "expected 5 finite numbers"),
        ("errors.latency=-0.1", "errors.latency: Input should be greater than or equal to 0"),
        ("tolerances.camera.px=-0.1", "tolerances.camera.px: Input should be greater than or equal to 0"),
        ("tolerances.rig.e_M_o.t=[0.01,-1,0]", "a tolerance is a σ"),
        ("plant.gains=[1,1]", "plant.gains: 2 values; gantry6 has 6 joints"),
    ],
)
def test_bad_errors_name_their_key(tmp_path, override, needle):
    """A wrong error or tolerance is exit 2, one line naming the key."""
    from tests.helpers import run_vservo

    r = run_vservo("replay", "paper-table2-trans", "--set", override, "--out", tmp_path)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
