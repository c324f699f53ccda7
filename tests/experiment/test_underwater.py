"""The world behind a port: the controller believing the camera's in-air calibration under water."""

import numpy as np
import pytest

from vservo_cli.core.camera import Camera, project
from vservo_cli.core.housing import Housing, normalized
from vservo_cli.experiment.loop import run
from vservo_cli.experiment.scenario import load_scenario

FLAT = ["camera.housing.kind=flat", "camera.housing.distance=0.005", "camera.housing.thickness=0.005"]


def test_a_camera_with_a_housing_projects_through_it():
    """Camera.project through a housing is the in-air pixel of `housing.normalized`'s ray."""
    port = Housing("flat", distance=0.02, thickness=0.01)
    cam = Camera(800.0, 800.0, 320.0, 240.0, 640, 480, housing=port)
    c_P = np.array([[0.1, -0.05, 1.0], [-0.2, 0.1, 2.0]])
    xy = normalized(port, c_P)
    np.testing.assert_allclose(project(cam, c_P), np.c_[320 + 800 * xy[:, 0], 240 + 800 * xy[:, 1]], atol=1e-9)


@pytest.mark.slow
def test_the_in_air_calibration_behind_a_flat_port_is_a_focal_error():
    """The paper's 300 mm move (Table 2) behind a thin flat port, the controller believing the in-air
    pinhole: the water's index scales the true focal length by n, so the belief is a calibration
    error E = 1/n − 1 = −25 %, and the arm moves as it does in air with that error (within 3 %),
    about 300/(1 + E) = 400 mm, not 300 — the paper's Table 2 bias, under water."""
    port = run(load_scenario("paper-table2-trans", FLAT))
    n = 1.333
    in_air = run(load_scenario("paper-table2-trans", [f"camera_error={1 / n - 1}"]))
    assert port.converged and in_air.converged
    assert port.achieved[0] == pytest.approx(in_air.achieved[0], rel=0.03)
    assert port.achieved[0] == pytest.approx(300 * n, rel=0.05)


@pytest.mark.slow
def test_the_image_pipeline_sees_through_the_port_too():
    """Rendered behind the flat port (each dot's outline refracted point by point) and followed by
    the real tracker, the 300 mm move comes out as the projected dots give it (within 2 %)."""
    features = run(load_scenario("paper-table2-trans", FLAT))
    images = run(load_scenario("paper-table2-trans", FLAT), images=True)
    assert images.converged and images.achieved[0] == pytest.approx(features.achieved[0], rel=0.02)


def test_the_believed_housing_and_the_water_are_tolerance_sources():
    """Where the controller believes the housing (refractive), `vservo tolerance` draws its errors:
    the flat port's distance and tilt, the dome's centre, the water's index — each group its own
    source; with the in-air belief (nothing believed of a housing) none."""
    from vservo_cli.experiment import tolerance as tol

    flat = tol.make_task("underwater-table2-trans-flat-refractive", [], 8, 0, tol.SOURCES)
    columns = {v.column: (v.source, v.sigma) for v in flat.variables}
    assert columns["errors.housing.distance"] == ("housing", 0.003)
    assert columns["errors.housing.normal.0"] == columns["errors.housing.normal.1"] == ("housing", 0.01)
    assert columns["errors.housing.medium_index"] == ("water", 0.003)
    assert {"housing", "water"} <= set(flat.groups)
    dome = tol.make_task("underwater-table2-trans-dome-refractive", [], 8, 0, tol.SOURCES)
    assert {v.column for v in dome.variables if v.source == "housing"} == {f"errors.housing.offset.{i}" for i in range(3)}
    in_air = tol.make_task("underwater-table2-trans-flat", [], 8, 0, tol.SOURCES)
    assert not {"housing", "water"} & set(in_air.groups)


def test_a_housing_error_is_the_believed_housing_s_alone():
    """errors.housing: the believed port 4 mm farther, tilted by 0.02 rad about x, in water of index
    +0.01; the world's housing untouched."""
    from vservo_cli.experiment.scenario import build

    sets = ["errors.housing.distance=0.004", "errors.housing.normal=[0.02,0,0]", "errors.housing.medium_index=0.01"]
    setup = build(load_scenario("underwater-table2-trans-flat-refractive", sets))
    true, believed = setup.true.camera.housing, setup.believed.camera.housing
    assert believed.distance == pytest.approx(true.distance + 0.004) and true.distance == 0.02
    assert believed.medium_index == pytest.approx(true.medium_index + 0.01)
    tilt = np.degrees(np.arccos(np.clip(np.dot(believed.normal, true.normal), -1, 1)))
    assert tilt == pytest.approx(np.degrees(0.02), rel=1e-6)


SEA = """extends: paper-table2-trans
name: sea
camera: {housing: {kind: flat, seawater: {salinity: 35, temperature: 15, wavelength: 530}}}
believed_camera: refractive
"""


def test_the_water_s_index_from_its_salinity_and_temperature(tmp_path):
    """camera.housing.seawater makes the index (Quan and Fry's equation, `core.seawater`); the believed
    water's salinity and temperature errors move the believed index by what the equation says, the
    world's untouched; they are then the tolerance study's water source, at a CTD's ±0.5 ‰ / ±0.5 °C;
    an index given beside the sea water is refused by name."""
    from vservo_cli.core import seawater
    from vservo_cli.core.errors import VservoError
    from vservo_cli.experiment import tolerance as tol
    from vservo_cli.experiment.scenario import build

    path = tmp_path / "sea.yaml"
    path.write_text(SEA)
    setup = build(load_scenario(path, ["errors.housing.temperature=5", "errors.housing.salinity=-2"]))
    assert setup.true.camera.housing.medium_index == seawater.index(35, 15, 530)
    assert setup.believed.camera.housing.medium_index == seawater.index(33, 20, 530)
    columns = {v.column: (v.source, v.sigma) for v in tol.make_task(str(path), [], 8, 0, tol.SOURCES).variables}
    assert columns["errors.housing.salinity"] == columns["errors.housing.temperature"] == ("water", 0.5)
    assert "errors.housing.medium_index" not in columns
    with pytest.raises(VservoError, match="medium_index and seawater"):
        load_scenario(path, ["camera.housing.medium_index=1.34"])
    with pytest.raises(VservoError, match=r"need camera\.housing\.seawater"):
        build(load_scenario("underwater-table2-trans-flat-refractive", ["errors.housing.temperature=5"]))


def test_five_degrees_of_water_do_not_move_the_arm_5_mm(tmp_path):
    """The issue's question, at feature level (no pixel noise, so that the water alone differs): the
    controller believing the water 5 °C warmer than it is (an index 4e-4 off) ends the 300 mm move
    behind the flat port within 0.5 mm of where it truly ends believing the right water (and not in
    the same place: the index is in the loop)."""
    path = tmp_path / "sea.yaml"
    path.write_text(SEA)
    quiet = ["pixel_noise=0"]
    right, warm = (run(load_scenario(path, [*quiet, f"errors.housing.temperature={dt}"])) for dt in (0, 5))
    assert right.converged and warm.converged
    apart = np.linalg.norm(warm.trajectory[-1][:3, 3] - right.trajectory[-1][:3, 3])  # the true end poses
    assert 1e-3 * 0.01 < apart < 1e-3 * 0.5
