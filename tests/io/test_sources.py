"""Image sources: patterns, ranges, and the frame numbering of DESIGN (0-based as read)."""

import cv2
import numpy as np
import pytest

from vservo_cli.core.errors import VservoError
from vservo_cli.io.recording import open_source


@pytest.fixture
def numbered(tmp_path):
    """image.0001.pgm … image.0007.pgm with image.0004 missing; each image's grey level is its number."""
    for k in (1, 2, 3, 5, 6, 7):
        cv2.imwrite(str(tmp_path / f"image.{k:04d}.pgm"), np.full((8, 8), 10 * k, np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    return tmp_path


def test_pattern_frames_are_numbered_as_read(numbered):
    """A printf pattern reads its files in number order, gaps skipped; frame is the 0-based position
    and t = frame / fps, whatever the file numbers."""
    src = open_source(str(numbered / "image.%04d.pgm"))
    frames = list(src.frames)
    assert src.count == 6 and [f.index for f in frames] == list(range(6))
    assert [int(f.image[0, 0]) for f in frames] == [10, 20, 30, 50, 60, 70]
    assert [f.t for f in frames] == pytest.approx([k / 25 for k in range(6)])


def test_first_and_last_select_a_range(numbered):
    """--first 2 --last 4 gives the third to fifth images read, keeping their positions."""
    src = open_source(numbered, first=2, last=4)
    frames = list(src.frames)
    assert src.count == 3 and [f.index for f in frames] == [2, 3, 4]
    assert [int(f.image[0, 0]) for f in frames] == [30, 50, 60]
    with pytest.raises(VservoError, match="not a range"):
        open_source(numbered, first=4, last=2)


def test_folder_ignores_other_files_and_refuses_an_empty_one(numbered, tmp_path_factory):
    """A folder source takes its images only; a folder without images is exit 2 naming it."""
    assert open_source(numbered).count == 6
    empty = tmp_path_factory.mktemp("empty")
    with pytest.raises(VservoError, match="holds neither images nor a ROS 2 bag") as e:
        open_source(empty)
    assert e.value.exit_code == 2 and str(empty) in str(e.value)


def test_a_source_is_iterable_once_and_says_so_on_a_second_pass(visp_images):
    """`for frame in open_source(...)` reads the frames; their stream is spent after one pass, and a
    second one is refused by name instead of giving nothing."""
    src = open_source(str(visp_images / "mire-2" / "image.%04d.pgm"), last=4)
    assert [f.index for f in src] == [0, 1, 2, 3, 4]
    with pytest.raises(VservoError, match="its frames were read already; open the source again"):
        iter(src)
