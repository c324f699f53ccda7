"""Hostile input, third pass (issue 41): no fork storm, no unbounded count, no alias bomb in --vary,
no URDF walked for ever; each refused with one line before any run, or bounded and said."""

import os
from pathlib import Path

import pytest

from tests.helpers import read_csv, run_vservo

pytestmark = pytest.mark.slow  # the hostile suite runs in the slow tier (the README's command runs it)

ROOT = Path(__file__).resolve().parents[2]
BOMB = "[&a [x,x,x,x,x,x,x,x,x], " + ", ".join(
    f"&{b} [{', '.join([f'*{a}'] * 9)}]" for a, b in zip("abcdef", "bcdefg", strict=True)
) + "]"  # 9^7 = 4.8 million values once expanded


def one_line_exit_2(r, needle: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, r.stderr


@pytest.mark.parametrize(
    "args",
    [["sweep", "paper-table2-trans", "--vary", "seed=1,2"], ["tolerance", "paper-table2-trans"], ["report"]],
)
@pytest.mark.parametrize("workers", ["1000000000", "1" + "0" * 30])
def test_absurd_workers_are_refused_before_a_process_is_forked(tmp_path, args, workers):
    """--workers 10^9 forked about 100 processes a second; 10^30 was an OverflowError."""
    r = run_vservo(*args, "--workers", workers, "--out", tmp_path / "o")
    one_line_exit_2(r, f"'--workers': {workers} is not in the range 1<=x<=1024")
    assert not (tmp_path / "o").exists()


def test_more_workers_than_cores_run_as_many_as_the_cores_and_say_so(tmp_path):
    """--workers 1000 on a 2-run sweep: the runs are made (no more processes than the cores or the
    runs), and a line says how many run at once; the results are those of one worker."""
    args = ["sweep", "paper-table2-trans", "--vary", "camera_error=0,0.1", "--vary", "max_iterations=5"]
    many = run_vservo(*args, "--workers", "1000", "--out", tmp_path / "many")
    one = run_vservo(*args, "--workers", "1", "--out", tmp_path / "one")
    assert many.returncode == one.returncode == 0, many.stderr
    cores = os.cpu_count() or 1
    assert f"--workers 1000: this machine has {cores} cores, so at most {cores} runs at a time" in many.stderr
    assert read_csv(tmp_path / "many" / "results.csv") == read_csv(tmp_path / "one" / "results.csv")


def test_an_alias_bomb_in_a_vary_value_is_refused(tmp_path):
    """--vary reads its values with --set's bounded loader: a billion-laughs list is refused at once."""
    r = run_vservo("sweep", "paper-table2-trans", "--vary", f"seed={BOMB}", "--out", tmp_path / "o")
    one_line_exit_2(r, "more than 100000 values once its aliases are expanded")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["tolerance", "paper-table2-trans", "--samples", "1000000000"], "'--samples': 1000000000 is not in the range 2<=x<=16384"),
        (["tolerance", "paper-table2-trans", "--samples", "8", "--max-samples", "2"], "--samples 8: more than --max-samples 2"),
        (["tolerance", "paper-table2-trans", "--budget-runs", "1000000000"], "'--budget-runs': 1000000000 is not in the range"),
        (["report", "--band-samples", "1000000000000"], "'--band-samples': 1000000000000 is not in the range 0<=x<=4096"),
        (["report", "--repeats", "1000000"], "'--repeats': 1000000 is not in the range 0<=x<=1000"),
        (["replay", "paper-table2-trans", "--set", "plant.delay_steps=1000000000"], "plant.delay_steps: Input should be less than or equal to 10000"),
    ],
)  # fmt: skip
def test_unbounded_counts_are_refused_before_anything_is_allocated(tmp_path, args, needle):
    r = run_vservo(*args, "--out", tmp_path / "o")
    one_line_exit_2(r, needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("count", ["1000000000", "-1"])
def test_calibrate_rigs_bootstrap_is_bounded(tmp_path, count):
    r = run_vservo("calibrate", "rig", tmp_path / "poses.csv", "--joints", tmp_path / "j.csv", "--robot", "gantry6",
                   "--out", tmp_path / "rig.yaml", "--bootstrap", count)  # fmt: skip
    one_line_exit_2(r, f"'--bootstrap': {count} is not in the range 0<=x<=10000")


def _urdf(joints: list[tuple[str, str]], links: int) -> str:
    axis = '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
    return ('<robot name="r">' + "".join(f'<link name="l{i}"/>' for i in range(links)) + "".join(
        f'<joint name="j{k}" type="revolute"><parent link="{a}"/><child link="{b}"/>{axis}</joint>'
        for k, (a, b) in enumerate(joints)) + "</robot>")  # fmt: skip


@pytest.mark.parametrize(
    ("joints", "links", "needle"),
    [
        ([("l0", "l1"), ("l1", "l2"), ("l2", "l1")], 3, "link l1 is the child of two joints; a URDF is a tree"),
        ([("l1", "l2"), ("l2", "l1")], 3, "the joints form a cycle through link l2"),
        ([(f"l{i}", f"l{i + 1}") for i in range(5000)], 5001, "5000 joints; vservo loads URDFs of at most 256"),
    ],
    ids=["two parents", "a loop", "5000 joints"],
)
def test_a_urdf_that_is_no_tree_or_too_long_is_refused_before_pinocchio(tmp_path, joints, links, needle):
    """A kinematic cycle looped for ever in the search for the end effector; 5 000 joints crashed
    Pinocchio's parser (rc −11)."""
    urdf = tmp_path / "r.urdf"
    urdf.write_text(_urdf(joints, links))
    poses = tmp_path / "poses.csv"
    poses.write_text("frame,t,stamp_ns,tx,ty,tz,tux,tuy,tuz,n_points,rms_px,status\n")
    r = run_vservo("joints", poses, "--robot", urdf, "--rig", ROOT / "calib" / "rig.yaml", "--out", tmp_path / "j.csv")
    one_line_exit_2(r, needle)


@pytest.mark.parametrize(
    ("scenario", "assignment", "key"),
    [
        ("paper-table2-trans", "plant.noise=.nan", "plant.noise"),
        ("paper-table2-trans", "plant.gain_error=.inf", "plant.gain_error"),
        ("paper-table2-trans", "plant.gains=[1, 1, .nan, 1, 1, 1]", "plant.gains.2"),
        ("paper-table2-trans", "plant.dead_band=.inf", "plant.dead_band"),
        ("paper-table2-trans", "plant.saturation=.inf", "plant.saturation"),
        ("paper-table2-trans", "plant.lag=.nan", "plant.lag"),
        ("paper-table2-trans", "pantilt0=[.nan, 0]", "pantilt0.0"),
        ("paper-table2-trans", "errors.arm.offsets=[.inf, 0, 0, 0, 0, 0]", "errors.arm.offsets.0"),
        ("paper-table2-trans", "errors.latency=.inf", "errors.latency"),
        ("paper-table2-trans", "errors.target.scale=-1", "errors.target.scale"),
        ("paper-table2-trans", "errors.target.scale=.nan", "errors.target.scale"),
        ("paper-table2-trans", "errors.target.dots=.inf", "errors.target.dots"),
        ("paper-table2-trans", "errors.housing.distance=.inf", "errors.housing.distance"),
        ("paper-table2-trans", "camera.width=1", "camera.width"),
        ("paper-table2-trans", "camera.height=100000", "camera.height"),
        ("paper-table2-trans", "camera.housing={kind: flat, normal: [1, 0, 0]}", "camera.housing.normal"),
        ("paper-table2-trans", "camera.housing={kind: flat, normal: [0, 0, -1]}", "camera.housing.normal"),
        ("paper-table2-trans", "camera.housing={kind: flat, thickness: .inf}", "camera.housing.thickness"),
        ("paper-table2-trans", "camera.housing={kind: flat, distance: 1e9}", "camera.housing.distance"),
        ("paper-table2-trans", "camera.housing={kind: dome, radius: .inf}", "camera.housing.radius"),
        ("paper-peg-in-hole", "peg.peg_radius_mm=.inf", "peg.peg_radius_mm"),
        ("paper-table1", "task.learn_q=[.nan, 0, 0, 0, 0, 0]", "task.learn_q.0"),
        ("paper-table1", "task.learn_q=[0, 0]", "task.learn_q has 2 values; gantry6 has 6 joints"),
    ],
)  # fmt: skip
def test_every_number_of_a_scenario_is_finite_and_in_range(tmp_path, scenario, assignment, key):
    """A NaN, an infinity or a value out of its stated range is exit 2 naming the key, before the
    loop runs (these ran to a loop status, exit 1, or crashed the renderer)."""
    r = run_vservo("replay", scenario, "--set", assignment, "--out", tmp_path / "o")
    one_line_exit_2(r, key)
    assert not (tmp_path / "o").exists()


def test_a_joint_axis_of_zeros_is_refused(tmp_path):
    """`<axis xyz="0 0 0"/>` gave the same results as the axis it replaced (Pinocchio's default)."""
    urdf = tmp_path / "r.urdf"
    urdf.write_text(_urdf([("l0", "l1")], 2).replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'))
    poses = tmp_path / "poses.csv"
    poses.write_text("frame,t,stamp_ns,tx,ty,tz,tux,tuy,tuz,n_points,rms_px,status\n")
    r = run_vservo("joints", poses, "--robot", urdf, "--rig", ROOT / "calib" / "rig.yaml", "--out", tmp_path / "j.csv")
    one_line_exit_2(r, "joint j0's axis '0 0 0' is no direction")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["synth", "paper-table2-trans", "--start-time", "nan"], "'--start-time': nan is not a finite number"),
        (["synth", "calibration", "--noise", "nan"], "'--noise': nan is not a finite number"),
        (["tolerance", "paper-table2-trans", "--target-mm", "inf"], "'--target-mm': inf is not a finite number"),
        (["tolerance", "paper-table2-trans", "--yield", "nan"], "'--yield': nan is not a finite number"),
    ],
)
def test_a_number_option_that_is_not_finite_is_refused(tmp_path, args, needle):
    """click's ranges let NaN through (every comparison with it is false): each float option checks."""
    r = run_vservo(*args, "--out", tmp_path / "o")
    one_line_exit_2(r, needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("option", "value"), [("--image-scale", "nan"), ("--image-scale", "inf"), ("--topic", "/cam")])
def test_track_refuses_a_scale_that_is_not_finite_and_a_topic_without_a_recording(tmp_path, visp_images, option, value):
    r = run_vservo("track", visp_images / "mire-2" / "image.%04d.pgm", "--target", "mire2", option, value,
                   "--out", tmp_path / "t.csv")  # fmt: skip
    one_line_exit_2(r, "not a finite number" if option == "--image-scale" else "is no recording")


@pytest.mark.parametrize(("q0", "needle"), [("", "--q0 has 0 values"), ("nan,0,0,0,0,0", "finite")])
def test_joints_refuses_an_empty_or_nan_q0(tmp_path, q0, needle):
    poses = tmp_path / "poses.csv"
    poses.write_text("frame,t,stamp_ns,tx,ty,tz,tux,tuy,tuz,n_points,rms_px,status\n")
    r = run_vservo("joints", poses, "--robot", "gantry6", "--rig", ROOT / "calib" / "rig.yaml", "--q0", q0,
                   "--max-skew", "0.01", "--out", tmp_path / "j.csv")  # fmt: skip
    one_line_exit_2(r, needle)


@pytest.fixture(scope="module")
def poses(tmp_path_factory, visp_images) -> Path:
    """poses.csv of mire-2's first three frames."""
    d = tmp_path_factory.mktemp("poses")
    cam = ROOT / "calib" / "mire2.ros.yaml"
    assert run_vservo("track", visp_images / "mire-2" / "image.%04d.pgm", "--target", "mire2", "--camera", cam,
                      "--init", ROOT / "calib" / "mire2-init.csv", "--last", "3", "--out", d / "t.csv",
                      "--poses", d / "p.csv").returncode == 0  # fmt: skip
    return d / "p.csv"


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--ee-frame", "base_link"], "no joint is left to move base_link"),
        ([x for j in ("x", "y", "z", "q4", "q5", "q6") for x in ("--lock", f"{j}=0")], "no joint is left to move flange"),
        (["--lock", "x=1e9"], "--lock x=1e+09: beyond the joint's limits [-0.7, 0.65]"),
    ],
    ids=["the base as the end effector", "every joint locked", "a lock beyond the limits"],
)
def test_an_arm_with_no_joint_left_is_refused(poses, tmp_path, extra, needle):
    """These were ValueErrors of the kernels (a 0-joint arm, a 5-joint arm through the 6-joint closed form)."""
    r = run_vservo("joints", poses, "--robot", "gantry6", "--rig", ROOT / "calib" / "rig.yaml", *extra,
                   "--out", tmp_path / "j.csv")  # fmt: skip
    one_line_exit_2(r, needle)


def test_a_held_joint_is_solved_numerically_not_by_the_six_joint_closed_form(poses, tmp_path):
    """gantry6 with x held: a 5-joint arm, its frames solved (or not) by the numeric inverse model,
    each a status, exit 0 or 1, never the kernel's shape error."""
    r = run_vservo("joints", poses, "--robot", "gantry6", "--rig", ROOT / "calib" / "rig.yaml", "--lock", "x=0",
                   "--out", tmp_path / "j.csv")  # fmt: skip
    assert r.returncode in (0, 1) and "internal error" not in r.stderr, r.stderr
    assert len(read_csv(tmp_path / "j.csv")) == len(read_csv(poses))


def test_sweep_into_the_current_folder_and_report_of_another_suite(tmp_path):
    """`sweep … --out .` (the lock file was named from ''), `report --suite underwater` (an internal
    ValueError), an `extends:` chain of 100 files (RecursionError at 1 500)."""
    r = run_vservo("sweep", "paper-table2-trans", "--vary", "max_iterations=3", "--out", ".", cwd=tmp_path)
    assert r.returncode in (0, 1) and len(read_csv(tmp_path / "results.csv")) == 1, r.stderr
    assert not list(tmp_path.parent.glob(f".{tmp_path.name}.lock"))
    one_line_exit_2(run_vservo("report", "--suite", "underwater", "--out", tmp_path / "r"),
                    "--suite underwater: only the paper suite has tables to lay out")  # fmt: skip
    for i in range(100):
        (tmp_path / f"e{i}.yaml").write_text(f"extends: {tmp_path / f'e{i + 1}.yaml'}\n")
    (tmp_path / "e100.yaml").write_text("extends: paper-table2-trans\n")
    one_line_exit_2(run_vservo("replay", tmp_path / "e0.yaml", "--out", tmp_path / "o"), "'extends' goes more than 32 files deep")


ROS_CAMERA = (ROOT / "calib" / "mire2.ros.yaml").read_text()


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ("image_width: 384", "image_width: 0", "image_width 0: a whole number of pixels from 1 to 65536"),
        ("image_width: 384", "image_width: 1000000000000", "image_width 1000000000000: a whole number"),
        ("image_width: 384", f"image_width: {2**63}", "a whole number of pixels"),
        ("image_height: 288", "image_height: 288.5", "image_height 288.5: a whole number"),
        ("image_width: 384", "image_width: wide", "image_width 'wide': a whole number"),
        ("0.0, 0.0, 1.0]", "0.0, 0.0, 0.0]", "the camera matrix's last two rows must be"),
        ("data: [0.0, 0.0, 0.0, 0.0, 0.0]", "data: [1.0e+300, 0.0, 0.0, 0.0, 0.0]", "each a finite number within ±1000"),
        ("data: [0.0, 0.0, 0.0, 0.0, 0.0]", "data: [.nan, 0.0, 0.0, 0.0, 0.0]", "each a finite number within ±1000"),
    ],
)  # fmt: skip
def test_a_camera_file_with_nonsense_numbers_is_refused(tmp_path, old, new, needle):
    """These passed `pose` (an image 0 or 10^12 wide, K[2,2] = 0; k1 = 1e300 gave the poses of k1 = 0)."""
    assert old in ROS_CAMERA
    camera = tmp_path / "c.yaml"
    camera.write_text(ROS_CAMERA.replace(old, new))
    tracks = tmp_path / "t.csv"
    tracks.write_text("frame,t,dot,u,v,area,status\n0,0.0,1,100,100,20,tracked\n")
    r = run_vservo("pose", tracks, "--target", "mire2", "--camera", camera, "--out", tmp_path / "p.csv")
    one_line_exit_2(r, needle)


def test_a_visp_camera_file_with_nonsense_numbers_is_refused(tmp_path):
    """The same in a ViSP XML: a negative focal length, a width of 0.5."""
    xml = ("<?xml version=\"1.0\"?><root><camera><name>c</name><image_width>{w}</image_width><image_height>288</image_height>"
           "<model><type>perspectiveProjWithoutDistortion</type><px>{px}</px><py>820</py><u0>192</u0><v0>144</v0></model>"
           "</camera></root>")  # fmt: skip
    tracks = tmp_path / "t.csv"
    tracks.write_text("frame,t,dot,u,v,area,status\n0,0.0,1,100,100,20,tracked\n")
    for (w, px), needle in (((384, -820), "positive focal lengths"), ((0.5, 820), "image_width '0.5': a whole number")):
        camera = tmp_path / "c.xml"
        camera.write_text(xml.format(w=w, px=px))
        r = run_vservo("pose", tracks, "--target", "mire2", "--camera", camera, "--out", tmp_path / "p.csv")
        one_line_exit_2(r, needle)


POSES_HEADER = "frame,t,stamp_ns,tx,ty,tz,tux,tuy,tuz,n_points,rms_px,status\n"


def _joints(tmp_path: Path, body: str):
    poses = tmp_path / "poses.csv"
    poses.write_text(POSES_HEADER + body)
    return run_vservo("joints", poses, "--robot", "gantry6", "--rig", ROOT / "calib" / "rig.yaml", "--out", tmp_path / "j.csv")


def test_an_ok_pose_that_is_not_finite_is_said_not_dropped_silently(tmp_path):
    """A poses.csv row with status ok and a NaN became a frame without a pose, unsaid: now a warning
    names its line, and the frame is read as no pose."""
    r = _joints(tmp_path, "0,0.0,0,0.1,0,0.8,0,0,0,10,0.1,ok\n1,0.04,40000000,nan,0,0.8,0,0,0,10,0.1,ok\n")
    assert "poses.csv:3: frame 1 is ok but its pose is not finite; read as no pose" in r.stderr, r.stderr
    rows = read_csv(tmp_path / "j.csv")
    assert [row["status"] for row in rows][1] != "ok"


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("-1,0.0,0,0.1,0,0.8,0,0,0,10,0.1,ok\n", "poses.csv:2: frame -1: frames count from 0"),
        ("0,1.0,0,0.1,0,0.8,0,0,0,10,0.1,ok\n1,0.5,40000000,0.1,0,0.8,0,0,0,10,0.1,ok\n",
         "poses.csv:3: t = 0.5 comes before the previous frame's (1.0)"),
    ],
    ids=["a negative frame", "t backwards, stamp_ns forwards"],
)  # fmt: skip
def test_a_poses_table_with_a_negative_frame_or_time_going_back_is_refused(tmp_path, body, needle):
    one_line_exit_2(_joints(tmp_path, body), needle)


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("-1,0.0,0,1,100,100,20,tracked\n", "tracks.csv:2: frame -1: frames count from 0"),
        ("0,1.0,0,1,100,100,20,tracked\n1,0.5,40000000,1,100,100,20,tracked\n", "tracks.csv:3: t = 0.5 comes before"),
    ],
    ids=["a negative frame", "t backwards, stamp_ns forwards"],
)
def test_a_tracks_table_with_a_negative_frame_or_time_going_back_is_refused(tmp_path, body, needle):
    tracks = tmp_path / "tracks.csv"
    tracks.write_text("frame,t,stamp_ns,dot,u,v,area,status\n" + body)
    r = run_vservo("pose", tracks, "--target", "mire2", "--camera", ROOT / "calib" / "mire2.ros.yaml", "--out", tmp_path / "p.csv")
    one_line_exit_2(r, needle)


def test_a_pantilt_table_with_a_negative_frame_is_refused(tmp_path):
    pantilt = tmp_path / "pantilt.csv"
    pantilt.write_text("frame,pan,tilt\n-1,0.0,0.0\n")
    poses = tmp_path / "poses.csv"
    poses.write_text(POSES_HEADER + "0,0.0,0,0.1,0,0.8,0,0,0,10,0.1,ok\n")
    r = run_vservo("joints", poses, "--robot", "gantry6", "--rig", ROOT / "calib" / "rig.yaml", "--pantilt", pantilt,
                   "--out", tmp_path / "j.csv")  # fmt: skip
    one_line_exit_2(r, "pantilt.csv:2: frame -1: frames count from 0")


@pytest.mark.parametrize("what", ["fifo", "device"])
def test_a_fifo_or_a_device_among_calibration_images_is_refused_at_once(tmp_path, visp_images, what):
    """A FIFO in the images' folder, or /dev/zero among the files, hung `calibrate intrinsics` (its
    inputs were hashed before their kind was checked)."""
    views = tmp_path / "g"
    views.mkdir()
    (views / "grid36-01.pgm").write_bytes((visp_images / "calibration" / "grid36-01.pgm").read_bytes())
    if what == "fifo":
        os.mkfifo(views / "fifo.pgm")
        given, needle = [views], "fifo.pgm: a FIFO, not a file; an image is read from a regular file"
    else:
        given, needle = [views / "grid36-01.pgm", "/dev/zero"], "/dev/zero: a character device, not a file"
    r = run_vservo("calibrate", "intrinsics", *given, "--pattern", "circles", "--rows", "6", "--cols", "6",
                   "--spacing", "0.034", "--out", tmp_path / "c.yaml")  # fmt: skip
    one_line_exit_2(r, needle)


def test_calibrate_rig_on_one_pose_repeated_is_a_sentence(tmp_path):
    """50 copies of one measured pose against 50 postures of the arm: OpenCV's hand-eye solver failed
    inside ('determinant(R) is null'); the poses' spread is checked as the arm's is."""
    import numpy as np

    rng = np.random.default_rng(0)
    poses, joints = tmp_path / "poses.csv", tmp_path / "joints.csv"
    poses.write_text(POSES_HEADER + "".join(f"{k},{k * 0.04},{k * 40_000_000},0.1,0.02,0.8,0.1,0.2,0.3,10,0.1,ok\n"
                                            for k in range(50)))  # fmt: skip
    joints.write_text("frame,q0,q1,q2,q3,q4,q5\n" + "".join(
        f"{k},{','.join(f'{x:.4f}' for x in rng.uniform(-0.3, 0.3, 6))}\n" for k in range(50)))  # fmt: skip
    r = run_vservo("calibrate", "rig", poses, "--joints", joints, "--robot", "gantry6", "--rig",
                   ROOT / "calib" / "rig.yaml", "--out", tmp_path / "rig.yaml")  # fmt: skip
    one_line_exit_2(r, "the target's measured poses are too similar (largest relative turn 0.0°")


@pytest.mark.parametrize(
    "args",
    [
        ["track", "{loop}", "--target", "mire2", "--out", "{tmp}/t.csv"],
        ["track", "{mire2}", "--target", "{loop}", "--out", "{tmp}/t.csv"],
        ["track", "{mire2}", "--target", "mire2", "--camera", "{loop}", "--out", "{tmp}/t.csv"],
        ["joints", "{poses}", "--robot", "{loop}", "--rig", "{rig}", "--out", "{tmp}/j.csv"],
        ["joints", "{poses}", "--robot", "gantry6", "--rig", "{loop}", "--out", "{tmp}/j.csv"],
        ["joints", "{poses}", "--robot", "gantry6", "--rig", "{rig}", "--pantilt", "{loop}", "--out", "{tmp}/j.csv"],
        ["joints", "{poses}", "--robot", "gantry6", "--rig", "{rig}", "--out", "{loop}"],
    ],
    ids=["track source", "target", "camera", "robot", "rig", "pantilt", "joints --out"],
)
def test_a_symlink_loop_as_any_input_or_output_is_a_sentence(tmp_path, visp_images, args):
    """`RuntimeError: Symlink loop` from the check of outputs against inputs, for every kind."""
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    poses = tmp_path / "poses.csv"
    poses.write_text(POSES_HEADER + "0,0.0,0,0.1,0,0.8,0,0,0,10,0.1,ok\n")
    names = {"loop": tmp_path / "a", "tmp": tmp_path, "mire2": visp_images / "mire-2" / "image.%04d.pgm",
             "poses": poses, "rig": ROOT / "calib" / "rig.yaml"}  # fmt: skip
    one_line_exit_2(run_vservo(*(a.format(**names) for a in args)), "a symlink loop, not a file")


def test_a_max_skew_that_is_not_finite_and_a_dot_of_infinite_radius_are_refused(tmp_path):
    poses = tmp_path / "poses.csv"
    poses.write_text(POSES_HEADER + "0,0.0,0,0.1,0,0.8,0,0,0,10,0.1,ok\n")
    r = run_vservo("joints", poses, "--robot", "gantry6", "--rig", ROOT / "calib" / "rig.yaml", "--max-skew", "nan",
                   "--out", tmp_path / "j.csv")  # fmt: skip
    one_line_exit_2(r, "'--max-skew': nan is not a finite number")
    target = tmp_path / "t.yaml"
    target.write_text("dots:\n  - {id: 0, xyz: [0, 0, 0], radius: .inf}\n")
    tracks = tmp_path / "tracks.csv"
    tracks.write_text("frame,t,dot,u,v,area,status\n0,0.0,0,100,100,20,tracked\n")
    r = run_vservo("pose", tracks, "--target", target, "--camera", ROOT / "calib" / "mire2.ros.yaml", "--out", tmp_path / "p.csv")
    one_line_exit_2(r, "dots.0.radius: Input should be a finite number")
