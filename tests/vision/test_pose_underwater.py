"""Poses through a housing (vision/pose.py's refracted_pose) and the underwater pinhole (Lavest's),
against the refraction of core/housing.py and against the pinhole pose in air on the same renders."""

from dataclasses import replace

import numpy as np
import pytest

from vservo_cli.core.camera import Camera, project
from vservo_cli.core.geometry import from_pose, thetau
from vservo_cli.core.housing import Housing
from vservo_cli.io.target_file import load_target
from vservo_cli.sim.render import RenderOptions, render
from vservo_cli.vision.calibration import underwater_pinhole
from vservo_cli.vision.dots import TrackerOptions, measure
from vservo_cli.vision.pose import estimate_pose

AIR = Camera(800.0, 800.0, 319.5, 239.5, 640, 480)
HOUSINGS = {
    "flat": Housing("flat", 1.34, distance=0.02, thickness=0.01, normal=(0.02, -0.01, 1.0)),
    "dome": Housing("dome", 1.34, radius=0.05, offset=(0.002, 0.0, 0.003)),
}
TARGET = load_target("mire2")


def poses(n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        z = rng.uniform(0.7, 1.4)
        M = from_pose(np.array([*rng.uniform(-0.12, 0.12, 2) * z, z]), rng.normal(0, 0.35, 3))
        if M[2, 2] > 0.5:  # the plate facing the camera, within 60°
            out.append(M)
    return out


def error(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3])), float(np.degrees(np.linalg.norm(thetau(A[:3, :3].T @ B[:3, :3]))))


@pytest.mark.parametrize("port", sorted(HOUSINGS))
def test_a_pose_through_the_port_is_exact_on_exact_pixels(port):
    """The dots' centres projected through the port: the pose recovered to 1e-9 from scratch and
    warm; a pinhole, even with the port's paraxial focal length, is millimetres off."""
    cam = replace(AIR, housing=HOUSINGS[port])
    for M in poses(10, 3):
        uv = project(cam, TARGET.xyz @ M[:3, :3].T + M[:3, 3])
        cold, warm = estimate_pose(TARGET.xyz, uv, cam), estimate_pose(TARGET.xyz, uv, cam, previous=M @ from_pose(np.full(3, 0.003), np.full(3, 0.01)))
        for r in (cold, warm):
            assert r.status == "ok" and np.abs(r.c_M_o - M).max() < 1e-9
    n = HOUSINGS[port].medium_index if port == "flat" else 1.0
    pinhole = estimate_pose(TARGET.xyz, uv, Camera(AIR.px * n, AIR.py * n, AIR.u0, AIR.v0, 640, 480))
    assert error(pinhole.c_M_o, M)[0] > 1e-3


@pytest.mark.parametrize("port", sorted(HOUSINGS))
def test_a_robust_pose_through_the_port_drops_the_wrong_point(port):
    """One of the plate's five points 15 px from its image (a snow particle taken for a dot): the
    robust pose through the port drops that point and is exact on the others, from scratch and warm;
    the pose of all of them is off or diverged."""
    cam = replace(AIR, housing=HOUSINGS[port])
    o_P = TARGET.xyz
    for M in poses(5, 8):
        uv = project(cam, o_P @ M[:3, :3].T + M[:3, 3])
        uv[2] += [15.0, -4.0]
        for previous in (None, M @ from_pose(np.full(3, 0.002), np.full(3, 0.01))):
            r = estimate_pose(o_P, uv, cam, previous=previous, robust=True)
            assert r.status == "ok" and r.dropped == 2 and np.abs(r.c_M_o - M).max() < 1e-8
        plain = estimate_pose(o_P, uv, cam)
        assert plain.status != "ok" or np.abs(plain.c_M_o - M).max() > 1e-3


@pytest.mark.parametrize("port", sorted(HOUSINGS))
def test_behind_the_port_the_pose_is_as_good_as_in_air(port):
    """Rendered frames (noise σ = 3 grey levels, the dots measured as the tracker does) of 40 poses:
    the 95th percentiles of the translation and rotation errors of the pose through the port within
    1.2 x those of the pinhole pose on the same scenes in air."""
    water = replace(AIR, housing=HOUSINGS[port])
    errors = {"air": [], "water": []}
    for k, M in enumerate(poses(40, 11)):
        for where, cam in (("air", AIR), ("water", water)):
            shot = render(TARGET, cam, M, RenderOptions(noise=3.0, seed=k))
            rows = np.flatnonzero(shot.visible)
            uv = []
            for r in rows:
                m = measure(shot.image, shot.centroids[r], 12.0, 230.0, 20.0, None, TrackerOptions())
                uv.append(m.uv if m is not None else [np.nan, np.nan])
            uv = np.array(uv)
            ok = np.all(np.isfinite(uv), axis=1)
            result = estimate_pose(TARGET.xyz[rows[ok]], uv[ok], cam)
            errors[where].append(error(result.c_M_o, M))
    p95 = {w: np.percentile(np.array(e), 95, axis=0) for w, e in errors.items()}
    assert np.all(p95["water"] <= 1.2 * p95["air"]), p95


def test_the_underwater_pinhole_is_lavest_s():
    """Behind a flat port the calibrated focal length is the lens's times about the index (within
    3 %) and its radial distortion pincushion (k1 > 0); behind a centred dome, the lens's own (0.5 %)
    without distortion to speak of. On poses it was not fitted on, the pinhole's own pose of the
    port's pixels reprojects them within 0.5 px (0.001-0.015 here) yet lies up to 2 cm from the true
    pose (11 mm and 0.47° here, the tilted port's): what believing a pinhole costs."""
    flat = underwater_pinhole(replace(AIR, housing=HOUSINGS["flat"]))
    assert flat.housing is None and flat.px == pytest.approx(1.34 * AIR.px, rel=0.03) and flat.dist[0] > 0
    dome = underwater_pinhole(replace(AIR, housing=Housing("dome", 1.34, radius=0.05)))
    assert dome.px == pytest.approx(AIR.px, rel=0.005) and max(abs(c) for c in dome.dist[:5]) < 1e-3
    # on poses it was not fitted on, the pinhole's own pose of the port's pixels reprojects them
    # this closely, but lands that far from the true pose: the error of believing a pinhole
    cam = replace(AIR, housing=HOUSINGS["flat"])
    rms, off = [], []
    for M in poses(10, 5):
        r = estimate_pose(TARGET.xyz, project(cam, TARGET.xyz @ M[:3, :3].T + M[:3, 3]), flat)
        rms.append(r.rms_px)
        off.append(error(r.c_M_o, M)[0])
    assert 0 < max(rms) < 0.5 and max(off) < 0.02, (rms, off)


def test_the_scenario_s_belief_of_the_housing():
    """`believed_camera`: in-air drops the housing (the lens's calibration), refractive keeps the
    true one, in-water is the underwater pinhole; the world's camera keeps its housing in all."""
    from vservo_cli.experiment.scenario import build, load_scenario

    seen = {}
    for belief in ("in-air", "refractive", "in-water"):
        setup = build(load_scenario("underwater-table2-trans-flat", [f"believed_camera={belief}"]))
        assert setup.true.camera.housing is not None and setup.true.camera.housing.kind == "flat"
        seen[belief] = setup.believed.camera
    assert seen["in-air"].housing is None and seen["in-air"].px == seen["refractive"].px
    assert seen["refractive"].housing == build(load_scenario("underwater-table2-trans-flat")).true.camera.housing
    assert seen["in-water"].housing is None and seen["in-water"].px == pytest.approx(1.34 * seen["in-air"].px, rel=0.03)


def test_the_in_water_pinhole_holds_near_its_calibration_range_only():
    """The report's table of the in-water pinhole by range (a plane filling the image at 0.3-3 m,
    seen through each underwater scenario's port, posed by the pinhole): behind the flat port its
    largest error is 0.48 px at 0.3 m, ten times its 0.019-0.07 px at 1-2 m, where it was fitted;
    behind the dome (the camera centre a few mm off its centre) it stays 0.04 px at every range."""
    from vservo_cli.reporting.underwater import PINHOLE_RANGES, pinhole_by_range

    by = pinhole_by_range()
    flat, dome = (dict(zip(PINHOLE_RANGES, by[p], strict=True)) for p in ("flat", "dome"))
    assert flat[0.3] > 0.4 and flat[0.3] > 5 * max(flat[1.0], flat[2.0])
    assert max(dome.values()) < 0.05 and max(dome.values()) < 1.2 * min(dome.values())
