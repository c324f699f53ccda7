"""AprilTag 3's own families (tagStandard41h12, tagStandard52h13, tagCircle21h7, tagCircle49h12,
tagCustom48h12): printed from the AprilTag 3 library's tables, read back by that library's own
decoder (pupil-apriltags' build of it), and found and posed as well as OpenCV's 36h11 is."""

import numpy as np
import pytest

from tests.vision.test_tags import angle, facing, tag_target_text
from vservo_cli.core.camera import Camera
from vservo_cli.core.target import APRILTAG3_FAMILIES, family_name
from vservo_cli.io.target_file import load_target
from vservo_cli.sim.render import RenderOptions, _print, render
from vservo_cli.vision import apriltag3
from vservo_cli.vision.pose import cramer_rao, estimate_pose
from vservo_cli.vision.tags import detect_tags

CAMERA = Camera(800.0, 800.0, 320.0, 240.0, 640, 480)
SPELLED = {  # as the AprilTag library names them
    "APRILTAG_STANDARD41H12": "tagStandard41h12",
    "APRILTAG_STANDARD52H13": "tagStandard52h13",
    "APRILTAG_CIRCLE21H7": "tagCircle21h7",
    "APRILTAG_CIRCLE49H12": "tagCircle49h12",
    "APRILTAG_CUSTOM48H12": "tagCustom48h12",
}
# (total cells across, cells the detected square spans, data bits), from the AprilTag 3 paper's
# families (Krogius et al., IROS 2019) and the library's headers
GEOMETRY = {
    "APRILTAG_STANDARD41H12": (9, 5, 41),
    "APRILTAG_STANDARD52H13": (10, 6, 52),
    "APRILTAG_CIRCLE21H7": (9, 5, 21),
    "APRILTAG_CIRCLE49H12": (11, 5, 49),
    "APRILTAG_CUSTOM48H12": (10, 6, 48),
}


def one_tag(family: str, tag_id: int, printed_m: float = 0.16):
    """A target of one tag of ``family`` whose print (its paper margin included) is ``printed_m``
    across, so that every family covers the same part of the image."""
    printed, span = _print(family_name(family), tag_id)
    size = printed_m * span / printed.shape[0]
    return load_target(tag_target_text(family, f"  - {{id: {tag_id}, family: {family}, size: {size!r}}}\n"))


def test_the_families_are_named_as_the_library_names_them():
    assert set(APRILTAG3_FAMILIES) == set(SPELLED)
    for name, spelled in SPELLED.items():
        assert family_name(spelled) == family_name(spelled.removeprefix("tag")) == name


@pytest.mark.parametrize("family", APRILTAG3_FAMILIES)
def test_a_print_is_its_layout_and_the_library_decodes_it(family):
    """Each family's print: its size and its cells (data bits, the black ring around the white one,
    and for the circle families and tagCustom48h12 the unused cells as paper) as the library's
    tables give them; rendered square-on at 1 m, the library's decoder reads tags 0, 1 and the last
    back as themselves, and nothing else."""
    total, span, bits = GEOMETRY[family]
    lay = apriltag3.layout(family)
    assert (lay.total_width, lay.width_at_border, len(lay.bit_xy)) == (total, span, bits)
    square = apriltag3.cells(family, 0)
    start = (total - span) // 2
    rings = np.zeros((total, total), dtype=bool)
    rings[start - 1 : total - start + 1, start - 1 : total - start + 1] = True
    rings[start + 1 : total - start - 1, start + 1 : total - start - 1] = False
    data = np.zeros((total, total), dtype=bool)
    data[lay.bit_xy[:, 1] + start, lay.bit_xy[:, 0] + start] = True
    assert not (rings & data).any()  # the data never lies on the rings
    assert np.all(square[start - 1, start - 1 : total - start + 1] == 0) and np.all(square[start, start:total - start] == 255)
    unused = ~rings & ~data
    assert np.all(square[unused] == 255)
    assert unused.sum() == {"APRILTAG_CIRCLE21H7": 20, "APRILTAG_CIRCLE49H12": 32, "APRILTAG_CUSTOM48H12": 4}.get(family, 0)
    for tag_id in (0, 1, len(lay.codes) - 1):
        target = one_tag(family, tag_id)
        image = render(target, CAMERA, facing([0.0, 0.0, 1.0], [0.0, 0.0, 0.0]), RenderOptions(noise=1.0)).image
        assert [i for i, _ in apriltag3.detect(image, family)] == [tag_id]
    with pytest.raises(ValueError, match=f"no tag {len(lay.codes)}"):
        apriltag3.cells(family, len(lay.codes))


def found_and_posed(family: str, seed: int = 3):
    """Twelve views of one tag from 0.5 to 3 m, turned up to 0.4 rad each way, rendered with 2 grey
    levels of noise: the corners' errors, and the pose's RMS errors with 0.3 px Gaussian noise added
    to the corners found over the Cramér–Rao bound of that noise (translation, rotation)."""
    rng = np.random.default_rng(seed)
    poses = [facing([*rng.uniform(-0.03, 0.03, 2), z], rng.uniform(-0.4, 0.4, 3)) for z in np.linspace(0.5, 3.0, 12)]
    target = one_tag(family, 11)
    errors, ratios = [], []
    for k, c_M_o in enumerate(poses):
        shot = render(target, CAMERA, c_M_o, RenderOptions(noise=2.0, seed=k))
        found = detect_tags(shot.image, target)
        assert list(found.corners) == [11], f"view {k} at {c_M_o[2, 3]:.2f} m"
        uv = found.corners[11]
        errors.append(uv - shot.centres)
        bound = cramer_rao(target.xyz, c_M_o, CAMERA, 0.3)
        err_t, err_r = [], []
        for _ in range(40):
            p = estimate_pose(target.xyz, uv + rng.normal(0, 0.3, uv.shape), CAMERA, previous=c_M_o).c_M_o
            err_t.append(np.sum((p[:3, 3] - c_M_o[:3, 3]) ** 2))
            err_r.append(angle(p[:3, :3] @ c_M_o[:3, :3].T) ** 2)
        ratios.append([np.mean(err_t) / np.trace(bound[:3, :3]), np.mean(err_r) / np.trace(bound[3:, 3:])])
    return np.array(errors), np.sqrt(np.mean(ratios, axis=0))


@pytest.fixture(scope="module")
def classic():
    """36h11 (OpenCV's detector and print) on the same views: what the new families are held to."""
    return found_and_posed("36h11")


@pytest.mark.parametrize("family", APRILTAG3_FAMILIES)
def test_every_family_is_found_and_posed_as_36h11_is(family, classic):
    """From 0.5 to 3 m every view's tag is found, its corners within 0.05 px RMS of their
    projections (36h11's: 0.036) and never 0.15 px off; the pose from them, with 0.3 px of noise, is
    within 1.1 × the Cramér–Rao bound, as 36h11's is."""
    errors, ratio = found_and_posed(family)
    classic_errors, classic_ratio = classic
    rms = np.sqrt(np.mean(np.square(errors)))
    assert rms < 0.05 and np.abs(errors).max() < 0.15, (rms, np.abs(errors).max())
    assert rms < 1.3 * np.sqrt(np.mean(np.square(classic_errors)))
    assert np.all(ratio < 1.1) and np.all(classic_ratio < 1.1), (ratio, classic_ratio)


def test_the_square_is_refined_in_the_negative():
    """AprilTag 3's square is light in a dark ring: its edges refined in the image's negative come
    nearer the truth than the library's own corners (over the twelve views, RMS)."""
    family = "APRILTAG_STANDARD41H12"
    rng = np.random.default_rng(5)
    target = one_tag(family, 4)
    refined, library = [], []
    for k, z in enumerate(np.linspace(0.5, 3.0, 12)):
        c_M_o = facing([*rng.uniform(-0.03, 0.03, 2), z], rng.uniform(-0.4, 0.4, 3))
        shot = render(target, CAMERA, c_M_o, RenderOptions(noise=2.0, seed=k))
        refined.append(detect_tags(shot.image, target).corners[4] - shot.centres)
        library.append(apriltag3.detect(shot.image, family)[0][1] - shot.centres)
    rms = [float(np.sqrt(np.mean(np.square(e)))) for e in (refined, library)]
    assert rms[0] < 0.85 * rms[1], rms
