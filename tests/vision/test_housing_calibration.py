"""The housing calibrated from underwater views of a board (vision/housing_calibration.py), on point
sets projected through the true housing (`core.housing`, itself checked against a vector Snell ray
trace) with Gaussian noise, and on ray-traced images of the board (sim/render.py's render_board).

"0.3 px noise" is the points' RMS error, as a calibration's RMS reprojection error counts it: σ of
0.3/√2 px on each coordinate."""

from dataclasses import replace

import numpy as np
import pytest

from vservo_cli.core.camera import Camera, project
from vservo_cli.core.housing import Housing
from vservo_cli.sim.render import RenderOptions, render_board
from vservo_cli.vision.calibration import CALIBRATION_BOARD, board_views, detect
from vservo_cli.vision.housing_calibration import fit_housing, housing_parameters

AIR = Camera(1000.0, 1000.0, 320.0, 240.0, 640, 480)  # the paper scenarios' camera
TRUE = {
    "flat": Housing("flat", 1.34, distance=0.02, thickness=0.01, normal=(0.02, -0.01, 1.0)),
    "dome": Housing("dome", 1.34, radius=0.05, offset=(0.002, -0.001, 0.003)),
}
# where a fit starts: the maker's figures, a flat port 1 cm off and square to the lens, a centred dome
START = {"flat": Housing("flat", 1.34, distance=0.03, thickness=0.01), "dome": Housing("dome", 1.34, radius=0.05)}
NOISE = 0.3 / np.sqrt(2)
B_P = CALIBRATION_BOARD.object_points()


def calibrate(port: str, seed: int, views: int = 20):
    """A fit to ``views`` noisy views of the calibration board through the true port."""
    cam = replace(AIR, housing=TRUE[port])
    rng = np.random.default_rng(1000 + seed)
    pixels = [project(cam, B_P @ M[:3, :3].T + M[:3, 3]) + rng.normal(0, NOISE, (len(B_P), 2))
              for M in board_views(cam, CALIBRATION_BOARD, views, seed)]  # fmt: skip
    return fit_housing(B_P, pixels, AIR, START[port])


def tilt_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_a_flat_port_is_recovered_from_twenty_views(seed):
    """20 views at 0.3 px, the fit started 1 cm and 1.3° off: d0 within 1 mm (0.1-0.7 mm over 20
    seeds, σ 0.35 mm), the normal within 0.2° (at most 0.1°), the reprojection RMS ≤ 0.35 px (the
    noise's 0.30)."""
    fit = calibrate("flat", seed)
    assert abs(fit.housing.distance - TRUE["flat"].distance) <= 1e-3
    assert tilt_deg(np.array(fit.housing.normal), np.array(TRUE["flat"].normal)) <= 0.2
    assert fit.rms_px <= 0.35
    assert fit.view_rms_px.shape == (20,) and np.all(fit.view_rms_px < 0.35)


def test_a_dome_s_offset_is_recovered():
    """The camera centre's offset from the dome's centre, started at the centre: within 0.2 mm on each
    axis (σ 0.02-0.03 mm; a dome bends every ray that misses its centre, so it shows well)."""
    fit = calibrate("dome", 0)
    assert np.abs(np.array(fit.housing.offset) - TRUE["dome"].offset).max() <= 2e-4
    assert fit.rms_px <= 0.35


@pytest.mark.slow
@pytest.mark.parametrize("port", sorted(TRUE))
def test_the_covariance_agrees_with_the_scatter_over_seeds(port):
    """30 calibrations, each of its own views and noise: the mean σ of d0 and of the normal's tilt
    (flat), of each offset component (dome), over the estimates' scatter about the truth, within
    0.7-1.4; and the truth within 1 mm / 0.2° of every estimate."""
    fits = [calibrate(port, seed) for seed in range(30)]
    error = np.array([housing_parameters(f.housing) for f in fits]) - housing_parameters(TRUE[port])
    if port == "flat":
        sigma = np.array([[np.sqrt(f.covariance[0, 0]), np.radians(f.tilt_std_deg)] for f in fits])
        scatter = np.array([np.sqrt(np.mean(error[:, 0] ** 2)), np.sqrt(np.mean(np.sum(error[:, 1:] ** 2, axis=1)))])
        assert np.abs(error[:, 0]).max() <= 1e-3
        assert np.degrees(np.linalg.norm(error[:, 1:], axis=1)).max() <= 0.2
    else:
        sigma = np.array([np.sqrt(np.diag(f.covariance)) for f in fits])
        scatter = np.sqrt(np.mean(error**2, axis=0))
    ratio = sigma.mean(axis=0) / scatter
    assert np.all((ratio >= 0.7) & (ratio <= 1.4)), ratio


@pytest.mark.parametrize("port", ["none", "flat", "dome"])
def test_the_rendered_board_s_corners_are_where_the_port_projects_them(port):
    """Ray-traced views of the board (noise σ = 2 grey levels), in air and through each port: the
    corners OpenCV finds lie within 0.15 px RMS of the board's points projected through the camera
    (0.05-0.13 px here), in the board's order or its half-turn's (a chessboard's two readings)."""
    cam = replace(AIR, housing=TRUE.get(port))
    for k, c_M_b in enumerate(board_views(cam, CALIBRATION_BOARD, 2, 7)):
        image = render_board(CALIBRATION_BOARD, cam, c_M_b, RenderOptions(noise=2.0, seed=k))
        found = detect(image, CALIBRATION_BOARD)
        truth = project(cam, B_P @ c_M_b[:3, :3].T + c_M_b[:3, 3])
        assert found is not None
        rms = min(np.sqrt(np.mean(np.sum((p - truth) ** 2, axis=1))) for p in (found, found[::-1]))
        assert rms <= 0.15, (k, rms)


def test_a_view_of_the_board_keeps_its_margin_in_the_image():
    """`board_views`: every view's board, its margin of one square included, in the image, the
    board tilted at most 60° from facing the camera."""
    cam = replace(AIR, housing=TRUE["flat"])
    s, c, r = CALIBRATION_BOARD.spacing, CALIBRATION_BOARD.cols, CALIBRATION_BOARD.rows
    margin = np.array([[-2, -2, 0], [c + 1, -2, 0], [c + 1, r + 1, 0], [-2, r + 1, 0]]) * s
    for c_M_b in board_views(cam, CALIBRATION_BOARD, 20, 4):
        uv = project(cam, margin @ c_M_b[:3, :3].T + c_M_b[:3, 3])
        assert np.all((uv >= 0) & (uv <= [639, 479]))
        assert np.degrees(np.arccos(c_M_b[2, 2])) <= 60 + 1e-9


def noisy_views(port: str, seed: int = 0, views: int = 20) -> list[np.ndarray]:
    cam = replace(AIR, housing=TRUE[port])
    rng = np.random.default_rng(1000 + seed)
    return [project(cam, B_P @ M[:3, :3].T + M[:3, 3]) + rng.normal(0, NOISE, (len(B_P), 2))
            for M in board_views(cam, CALIBRATION_BOARD, views, seed)]  # fmt: skip


@pytest.mark.parametrize("scale", [1.05, pytest.param(0.95, marks=pytest.mark.slow)])
def test_a_wrong_in_air_focal_length_is_refined_with_the_flat_port(scale):
    """The in-air focal length 5 % off: held, the fit puts the port on its bound at the lens (+5 %) or
    twice as far as it is (−5 %, 41 mm), at an RMS of 0.5 px that no refusal catches; refined with
    the port, d0 within 1 mm and px, py within 1 px of the truth (σ 0.2 px), the RMS the noise's."""
    pixels = noisy_views("flat")
    wrong = replace(AIR, px=AIR.px * scale, py=AIR.py * scale)
    held = fit_housing(B_P, pixels, wrong, START["flat"])
    assert held.on_bound == (("distance",) if scale > 1 else ())
    assert abs(held.housing.distance - TRUE["flat"].distance) > 0.015
    refined = fit_housing(B_P, pixels, wrong, START["flat"], refine_intrinsics=True)
    assert abs(refined.housing.distance - TRUE["flat"].distance) <= 1e-3 and refined.on_bound == ()
    assert abs(refined.camera.px - AIR.px) < 1.0 and abs(refined.camera.py - AIR.py) < 1.0
    assert refined.std["px"] < 0.5 and refined.rms_px <= 0.35
    assert refined.parameters == ("distance", "normal.x", "normal.y", "px", "py", "u0", "v0")


@pytest.mark.slow
def test_a_wrong_in_air_focal_length_is_refined_with_the_dome():
    """Behind the dome the focal length 5 % off, held, moves the camera centre 9 mm along the axis
    (3 mm is true) at an RMS of 0.31 px; refined, the offset within 0.5 mm and px within 3 px (σ 1.1)."""
    pixels = noisy_views("dome")
    wrong = replace(AIR, px=AIR.px * 1.05, py=AIR.py * 1.05)
    held = fit_housing(B_P, pixels, wrong, START["dome"])
    assert abs(held.housing.offset[2] - TRUE["dome"].offset[2]) > 0.005
    refined = fit_housing(B_P, pixels, wrong, START["dome"], refine_intrinsics=True)
    assert np.abs(np.array(refined.housing.offset) - TRUE["dome"].offset).max() <= 5e-4
    assert abs(refined.camera.px - AIR.px) < 3.0 and refined.rms_px <= 0.35


@pytest.mark.slow
def test_a_port_of_two_layers_is_calibrated_with_its_layers():
    """A flat port with a 6 mm protective window (index 1.52) beyond its glass, the layers known: d0
    within 1 mm (0.26 mm here, σ 0.34), the RMS the noise's."""
    true = Housing("flat", 1.34, distance=0.02, thickness=0.01, normal=(0.02, -0.01, 1.0), outer_layers=((0.006, 1.52),))
    cam = replace(AIR, housing=true)
    rng = np.random.default_rng(1000)
    pixels = [project(cam, B_P @ M[:3, :3].T + M[:3, 3]) + rng.normal(0, NOISE, (len(B_P), 2))
              for M in board_views(cam, CALIBRATION_BOARD, 20, 0)]  # fmt: skip
    start = Housing("flat", 1.34, distance=0.03, thickness=0.01, outer_layers=((0.006, 1.52),))
    fit = fit_housing(B_P, pixels, AIR, start)
    assert abs(fit.housing.distance - true.distance) <= 1e-3 and fit.housing.outer_layers == true.outer_layers
    assert fit.rms_px <= 0.35
