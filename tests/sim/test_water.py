"""Water in the rendered image (sim/water.py) against the image-formation model computed here, pixel by
pixel: attenuation and veil with range, the lamp's fall-off, forward blur as a convolution, marine
snow where its particles are; and the scenario's `water:` block."""

import math
from dataclasses import replace

import numpy as np
import pytest

from vservo_cli.core.camera import Camera
from vservo_cli.core.geometry import from_pose
from vservo_cli.io.target_file import load_target
from vservo_cli.sim.render import RenderOptions, render
from vservo_cli.sim.water import PRESETS, SCENE_RANGE, Water, snow_particles

CAM = Camera(800.0, 800.0, 319.5, 239.5, 640, 480)
TARGET = load_target("mire2")
POSE = from_pose(np.array([0.01, -0.02, 1.2]), np.array([0.0, 0.0, 0.3]))
PLAIN = RenderOptions(scene=110.0, dot=235.0, backing=20.0)


def shot(water: Water | None, frame: int = 0, **options):
    return render(TARGET, CAM, POSE, RenderOptions(**{**PLAIN.__dict__, **options, "water": water, "frame": frame}))


def seen(level: float, water: Water, distance: float) -> float:
    """I = J e^(−c r) + B∞ (1 − e^(−c r)): what the model says a level in air becomes at range r."""
    keep = math.exp(-water.attenuation * distance)
    return level * keep + water.backscatter * (1 - keep)


def test_attenuation_and_veil_follow_the_range():
    """A dot's centre at the target's range, the scene at twice it, the backing between the dots:
    each the model's grey level to the rounding (0.5)."""
    water = Water(attenuation=0.8, backscatter=70.0)
    image, truth = shot(water).image, shot(None)
    r = float(np.linalg.norm(POSE[:3, 3]))
    centre = np.round(truth.centres[np.argmax(truth.areas)]).astype(int)  # the big dot's centre pixel
    assert abs(image[centre[1], centre[0]] - seen(235.0, water, r)) <= 0.5
    assert abs(image[5, 5] - seen(110.0, water, SCENE_RANGE * r)) <= 0.5
    backing = np.round(truth.centres[np.argmax(truth.areas)] + [0, 2.0 * np.sqrt(truth.areas.max() / np.pi)]).astype(int)
    assert abs(image[backing[1], backing[0]] - seen(20.0, water, r)) <= 0.5


def test_the_lamp_falls_off_to_the_corners():
    """No attenuation: the scene keeps its level at the image's centre and loses ``lighting`` of it
    at the corners (a quadratic fall-off: a quarter of that half-way out)."""
    image = shot(Water(lighting=0.4)).image.astype(float)
    assert abs(image[0, 0] - 110.0 * 0.6) <= 0.5 and abs(image[479, 639] - 110.0 * 0.6) <= 0.5
    assert abs(image[120, 160] - 110.0 * (1 - 0.4 * 0.25)) <= 1.0


def test_forward_scatter_blurs_by_its_sigma_a_metre_without_moving_a_dot():
    """Blur σ = blur · range: inside its black backing, the big dot's light keeps its centroid (within
    0.02 px) and its variance grows by σ² along each axis (a Gaussian convolution adds its own)."""
    r = float(np.linalg.norm(POSE[:3, 3]))
    truth = shot(None)
    k = np.argmax(truth.areas)
    radius = math.sqrt(truth.areas[k] / math.pi)
    v, u = np.mgrid[0:480, 0:640]
    inside = np.hypot(u - truth.centres[k][0], v - truth.centres[k][1]) < 1.9 * radius

    def moments(image):
        w = (image.astype(float) - 20.0) * inside
        mu, mv = (w * u).sum() / w.sum(), (w * v).sum() / w.sum()
        return np.array([mu, mv]), np.array([(w * (u - mu) ** 2).sum(), (w * (v - mv) ** 2).sum()]) / w.sum()

    (c0, var0), (c1, var1) = moments(shot(None, supersample=8).image), moments(shot(Water(blur=1.0), supersample=8).image)
    assert np.all(np.abs(c1 - c0) < 0.02)
    np.testing.assert_allclose(var1 - var0, (1.0 * r) ** 2, rtol=0.1)


def test_marine_snow_drifts_and_lights_its_particles():
    """The particles are the seed's, in every frame, each moved by its own drift; each one lies on
    a spot brighter than the veil by at least half its brightness (where it is not on another)."""
    water = Water(snow=25, seed=7)
    a, b = snow_particles(480, 640, 25, 7, 3), snow_particles(480, 640, 25, 7, 4)
    np.testing.assert_array_equal(a, snow_particles(480, 640, 25, 7, 3))
    step = np.mod(b[:, :2] - a[:, :2] + [320, 240], [640, 480]) - [320, 240]
    assert np.all(np.hypot(*step.T) < 8) and np.all(np.hypot(*step.T) > 0)
    assert not np.array_equal(snow_particles(480, 640, 25, 8, 3), a)
    image = shot(water, frame=3).image.astype(float) - shot(None).image.astype(float)
    lit = [image[int(v), int(u)] >= 0.4 * bright for u, v, _, bright in a]
    assert sum(lit) >= 0.9 * len(lit)


def test_the_presets_lose_contrast_from_clear_to_turbid():
    """At the same range, a dot's contrast against its backing falls from clear to coastal to turbid,
    and turbid water's veil lifts the black backing above 60 grey levels."""
    truth = shot(None)
    k = np.argmax(truth.areas)
    u, v = np.round(truth.centres[k]).astype(int)
    out = np.round(truth.centres[k] + [0, 2.0 * np.sqrt(truth.areas[k] / np.pi)]).astype(int)
    contrast = []
    for name in ("clear", "coastal", "turbid"):
        image = shot(replace(PRESETS[name], snow=0)).image
        contrast.append(int(image[v, u]) - int(image[out[1], out[0]]))
        backing = int(image[out[1], out[0]])
    assert contrast[0] > contrast[1] > contrast[2] > 20
    assert backing > 60


def test_the_scenario_gives_its_water_to_the_truth_alone():
    """`water: {preset: turbid, snow: 0}`: the preset's values but the one given, the scenario's seed;
    the controller's belief has no water; an unknown key or a negative value is refused, naming it."""
    from vservo_cli.core.errors import VservoError
    from vservo_cli.experiment.scenario import load_scenario
    from vservo_cli.experiment.scenario.build import build

    sc = load_scenario("underwater-table1-flat-turbid", ["water.snow=0", "seed=4"])
    setup = build(sc)
    assert setup.true.water == replace(PRESETS["turbid"], snow=0, seed=4)
    assert not hasattr(setup.believed, "water")
    assert build(load_scenario("paper-table1")).true.water is None
    for bad, message in (("water.snow=-1", "water.snow"), ("water.depth=3", "water.depth: unknown key")):
        with pytest.raises(VservoError, match=message):
            load_scenario("underwater-table1-flat", [bad])
