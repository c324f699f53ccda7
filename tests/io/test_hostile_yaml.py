"""YAML read with its aliases, nesting and keys bounded (issue 26): a billion laughs, a deep nest,
a key given twice or a target of too many dots is exit 2 with one line, at once."""

import time
from pathlib import Path

import pytest

from tests.helpers import run_vservo

ROOT = Path(__file__).resolve().parents[2]
LAUGHS = "".join(
    f"l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * 9) if k else ', '.join(['lol'] * 9)}]\n" for k in range(9)
)


def one_line_exit_2(r, needle: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, r.stderr


@pytest.fixture
def tracks(tmp_path) -> Path:
    path = tmp_path / "tracks.csv"
    path.write_text("frame,t,dot,u,v,area,status\n0,0.0,0,100,100,20,tracked\n")
    return path


@pytest.mark.parametrize(
    "text,needle",
    [
        (LAUGHS + "image_width: 640\n", "more than 100000 values once its aliases are expanded"),
        ("image_width: " + "[" * 100_000 + "]" * 100_000 + "\n", "nested more than 100 levels deep"),
        ("image_width: 640\nimage_width: 320\n", "key 'image_width' given twice"),
    ],
    ids=["billion-laughs", "deep", "duplicate-key"],
)
def test_a_hostile_camera_file_is_refused_at_once(tracks, tmp_path, text, needle):
    camera = tmp_path / "cam.yaml"
    camera.write_text(text)
    start = time.time()
    r = run_vservo("pose", tracks, "--target", "mire2", "--camera", camera, "--out", tmp_path / "p.csv")
    one_line_exit_2(r, needle)
    assert time.time() - start < 30


def test_a_scenario_with_a_key_twice_is_refused(tmp_path):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("extends: paper-table2-trans\nmax_iterations: 3\nmax_iterations: 4\n")
    r = run_vservo("replay", scenario, "--out", tmp_path / "r")
    one_line_exit_2(r, "key 'max_iterations' given twice")


def test_a_target_of_too_many_dots_is_refused(tracks, tmp_path):
    target = tmp_path / "t.yaml"
    target.write_text("dots:\n" + "".join(f"- {{id: {k}, xyz: [{k * 1e-4}, 0, 0]}}\n" for k in range(10_001)))
    r = run_vservo("pose", tracks, "--target", target, "--camera", ROOT / "calib" / "mire2.ros.yaml",
                   "--out", tmp_path / "p.csv")  # fmt: skip
    one_line_exit_2(r, "10001 dots; a target has at most 10000")
