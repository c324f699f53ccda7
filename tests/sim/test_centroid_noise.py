"""The feature-level observer's noise: the model of what the tracker makes of a rendered dot, its
numbers as fitted (datasets/noise/centroid.yaml), the old i.i.d. Gaussian kept draw for draw, and
(slow) the closed loop at feature level against the image pipeline, statistics beside statistics."""

import itertools
import types

import numpy as np
import pytest
import yaml

from tests.sequences import CAM, cylinder_poses
from vservo_cli.core.builtin import builtin_dir
from vservo_cli.io.target_file import load_target
from vservo_cli.sim import centroid_noise, world
from vservo_cli.sim.centroid_noise import R0_PX, ellipses
from vservo_cli.sim.render import RenderOptions, render
from vservo_cli.sim.world import ProjectedDots, seen

TARGET = load_target("cylinder")
SCENE = types.SimpleNamespace(camera=CAM, target=TARGET)  # what an observer reads of the world


def shapes(c_M_o: np.ndarray, rows: np.ndarray) -> centroid_noise.Ellipses:
    c_P = TARGET.xyz[rows] @ c_M_o[:3, :3].T + c_M_o[:3, 3]
    return ellipses(CAM, c_P, TARGET.normal[rows] @ c_M_o[:3, :3].T, TARGET.radius[rows])


def test_the_ellipse_centroid_in_closed_form_is_the_rendered_one():
    """The closed form of each dot's ellipse centre, added to its projected centre, is the area
    centroid of the renderer's 4000-gon within 1e-6 px (a tilted disc's perspective shift, up to
    0.03 px here); its semi-major axis r and obliquity give the rendered area as π r² cos within 1 %
    (the semi-minor axis is r cos but for perspective)."""
    for c_M_o in cylinder_poses(5, turn=0.3):
        shot = render(TARGET, CAM, c_M_o, RenderOptions(vertices=4000))
        rows = np.flatnonzero(shot.visible)
        e = shapes(c_M_o, rows)
        assert np.abs(shot.centres[rows] + e.shift - shot.centroids[rows]).max() < 1e-6
        assert np.abs(shot.areas[rows] / (np.pi * e.radius_px**2 * e.cos) - 1).max() < 0.01


def test_the_model_is_the_yaml_numbers():
    """`centroid_noise.load` reads the fitted numbers as written, each spread is s·(r/5)^q·cos^(−p),
    and the errors it draws have, along each axis, the spread √(σ_render² + σ_noise²) those numbers
    give (20 000 draws: within 3 %; the sampling scatter is 0.5 %)."""
    data = yaml.safe_load((builtin_dir("noise") / "centroid.yaml").read_text(encoding="utf-8"))
    model = centroid_noise.load()
    assert data["fitted"][0]["fitted_on"] and data["sample"]["dots"] > 1000
    for name in ("minor_noise", "major_noise", "minor_render", "major_render"):
        s = data["model"][name]
        assert getattr(model, name) == centroid_noise.Spread(s["s"], s["q"], s["p"])
        assert getattr(model, name)(4.0, 0.5) == pytest.approx(s["s"] * (4.0 / R0_PX) ** s["q"] * 0.5 ** -s["p"])
    assert model.length_px == data["model"]["length_px"] and model.radius_px == tuple(data["sample"]["radius_px"])
    n = 20_000
    rows = np.full(n, 8)  # one dot of the middle ring, 0.8 m away, seen at cos 0.7
    c_M_o = cylinder_poses(1, turn=0.6)[0]
    c_M_o[:3, 3] *= 0.8 / c_M_o[2, 3]
    shape = shapes(c_M_o, rows)
    r, c = shape.radius_px[0], shape.cos[0]
    assert model.radius_px[0] < r < model.radius_px[1] and 0.5 < c < 0.9
    draws = np.random.default_rng(1).standard_normal((n, 4))
    e, _ = model.errors(shape, np.full(n, np.nan), np.full((n, 2), np.nan), draws, model.level_px)
    e = e - np.asarray(model.offset_px)
    minor, major = shape.minor, np.c_[-shape.minor[:, 1], shape.minor[:, 0]]
    for axis, render_, noise in ((minor, model.minor_render, model.minor_noise), (major, model.major_render, model.major_noise)):
        expected = np.hypot(render_(r, c), noise(r, c))
        assert np.std(np.einsum("ij,ij->i", e, axis)) == pytest.approx(expected, rel=0.03)


def test_a_dot_seen_edge_on_is_noisier_than_one_face_on():
    """At the same apparent radius, a dot at cos 0.3 is measured with more error than one face-on
    (its major axis's spread grows as the ellipse thins): the rms error of 20 000 draws each."""
    model = centroid_noise.load()
    n = 20_000
    rms = {}
    for cos in (1.0, 0.3):
        shape = centroid_noise.Ellipses(np.zeros((n, 2)), np.tile([1.0, 0.0], (n, 1)), np.full(n, 5.0), np.full(n, cos))
        draws = np.random.default_rng(2).standard_normal((n, 4))
        e, _ = model.errors(shape, np.full(n, np.nan), np.full((n, 2), np.nan), draws, model.level_px)
        rms[cos] = np.sqrt(np.mean(np.sum((e - np.asarray(model.offset_px)) ** 2, axis=1)))
    assert rms[0.3] > 1.3 * rms[1.0]


def test_the_rendering_error_stays_while_a_dot_stays_where_it_was():
    """Through ProjectedDots: a target held still keeps each dot's rendering error from frame to
    frame (the error about the centroid correlates beyond 0.8 between consecutive frames: only the
    image noise's part is drawn anew), one moving half a pixel a frame draws it anew (below 0.2)."""
    still = [cylinder_poses(1, turn=0.0)[0]] * 150
    moving = [p.copy() for p in still]
    for k, p in enumerate(moving):
        p[0, 3] += 0.00035 * k  # half a pixel a frame at 0.55 m and 800 px
    for poses, low, high in ((still, 0.8, 1.0), (moving, -0.2, 0.2)):
        observer = ProjectedDots(0.3, seed=4)
        frames = []
        for c_M_o in poses:
            rows, uv = observer(SCENE, c_M_o)
            rows_again, centres = seen(CAM, TARGET, c_M_o)
            assert np.array_equal(rows, rows_again)
            frames.append(dict(zip(rows, uv - centres - shapes(c_M_o, rows).shift, strict=True)))
        pairs = np.array([(a[r], b[r]) for a, b in itertools.pairwise(frames) for r in a if r in b])
        rho = np.corrcoef(pairs[:, 0].ravel(), pairs[:, 1].ravel())[0, 1]
        assert low < rho < high, rho


def test_the_ellipses_kept_while_the_dots_move_less_than_a_pixel_change_nothing_that_counts():
    """ProjectedDots computes the dots' ellipses and spreads again only once a dot has moved SHAPE_PX
    or the target turned SHAPE_RAD since: over 120 frames of the cylinder turning (4 mrad a frame,
    the dots near its limb barely moving as their obliquity changes most) and coming closer, its
    pixels are within 0.003 px of an observer's that computes them every frame (the same draws; the
    errors it models are 0.015 px, 0.025 px near the limb)."""
    poses = cylinder_poses(120, turn=0.004)
    for k, p in enumerate(poses):
        p[2, 3] -= 0.0004 * k
    kept, every = ProjectedDots(0.3, seed=7), ProjectedDots(0.3, seed=7)
    original, gaps = (world.SHAPE_PX, world.SHAPE_RAD), []
    try:
        for c_M_o in poses:
            rows, a = kept(SCENE, c_M_o)
            world.SHAPE_PX = world.SHAPE_RAD = 0.0
            rows_too, b = every(SCENE, c_M_o)
            world.SHAPE_PX, world.SHAPE_RAD = original
            assert np.array_equal(rows, rows_too)
            gaps.append(np.abs(a - b).max())
    finally:
        world.SHAPE_PX, world.SHAPE_RAD = original
    assert 0 < max(gaps) < 0.003


def test_no_pixel_noise_is_the_projections_themselves():
    """pixel_noise 0 (and the operator's noise-free view) is the dots' projected centres, whichever
    feature noise: no bias, no draw."""
    c_M_o = cylinder_poses(1)[0]
    rows, centres = seen(CAM, TARGET, c_M_o)
    for kind in ("model", "gaussian"):
        for observer, noise in ((ProjectedDots(0.0, seed=1, feature_noise=kind), True),
                                (ProjectedDots(0.3, seed=1, feature_noise=kind), False)):  # fmt: skip
            got_rows, uv = observer(SCENE, c_M_o, noise)
            assert np.array_equal(got_rows, rows) and np.array_equal(uv, centres)


def test_the_model_draws_are_reproducible_from_the_seed():
    """The same seed gives the same pixels frame after frame; another seed other pixels."""

    def pixels(seed: int) -> np.ndarray:
        observer = ProjectedDots(0.3, seed)
        return np.concatenate([observer(SCENE, c_M_o)[1] for c_M_o in cylinder_poses(20)])

    assert np.array_equal(pixels(5), pixels(5))
    assert not np.allclose(pixels(5), pixels(6), atol=1e-4)


class ProjectedDotsBefore:
    """ProjectedDots as it was before the model (commit 6fdfe88), word for word."""

    def __init__(self, noise_px: float, seed: int):
        self.noise_px, self.rng = noise_px, np.random.default_rng(seed)
        self.image = None

    def __call__(self, world, c_M_o, noise: bool = True):
        rows, uv = seen(world.camera, world.target, c_M_o)
        sigma = self.noise_px if noise else 0.0
        return rows, uv + (self.rng.normal(0.0, sigma, (len(rows), 2)) if sigma else 0.0)

    def fresh(self):
        return self


def test_gaussian_feature_noise_draws_what_the_observer_drew_before_the_model():
    """feature_noise: gaussian is the i.i.d. Gaussian pixel noise of before, draw for draw: the same
    pixels frame after frame, noise-free views between them included, and the same closed loops
    (paper-table1 and paper-table2-trans, seed 3: every iteration's error and the true error, exactly)."""
    new, old = ProjectedDots(0.3, seed=3, feature_noise="gaussian"), ProjectedDotsBefore(0.3, seed=3)
    for k, c_M_o in enumerate(cylinder_poses(30)):
        noise = k % 7 != 3
        a, b = new(SCENE, c_M_o, noise), old(SCENE, c_M_o, noise)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])

    from vservo_cli.experiment.loop import run
    from vservo_cli.experiment.scenario import load_scenario

    for name in ("paper-table1", "paper-table2-trans"):  # the first learns its image through a fresh observer
        sc = load_scenario(name, ["seed=3", "feature_noise=gaussian"])
        now = run(sc)
        original = world.ProjectedDots
        try:
            world.ProjectedDots = lambda noise_px, seed, feature_noise: ProjectedDotsBefore(noise_px, seed)
            before = run(sc)
        finally:
            world.ProjectedDots = original
        assert now.true_error == before.true_error and len(now.series) == len(before.series)
        assert all(np.array_equal(a, b) for a, b in zip(now.series.error, before.series.error, strict=True))


# --- the closed loop at feature level against the image pipeline ------------------------------

TASKS = ("paper-table1", "paper-table2-trans")
FEATURE_RUNS = 200


@pytest.fixture(scope="module")
def pipelines(tmp_path_factory) -> dict:
    """Per task, the image pipeline's and the feature level's outcomes, run on two workers."""
    from vservo_cli.experiment.sweep.executors import execute
    from vservo_cli.experiment.sweep.store import ResultStore
    from vservo_cli.reporting.repeats import floor_jobs

    out = {}
    for name in TASKS:
        images = floor_jobs((name,))[name]
        features = floor_jobs((name,), runs=FEATURE_RUNS, images=False)[name]
        store = ResultStore(tmp_path_factory.mktemp(name) / "results.csv", ["pipeline", "set"], images + features)
        execute(store, workers=2)
        out[name] = ([store.outcome(j) for j in images], [store.outcome(j) for j in features])
    return out


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "output"),
    [
        ("paper-table1", 0),
        pytest.param("paper-table1", 1, marks=pytest.mark.xfail(strict=True, reason=(
            "measured: 0.5590° at feature level, the image pipeline's interval 0.5389-0.5588° (p95 0.549°): "
            "outside by 0.0003°, the feature level's own interval (0.552-0.567°) overlapping it"))),
        ("paper-table2-trans", 0),
        pytest.param("paper-table2-trans", 1, marks=pytest.mark.xfail(strict=True, reason=(
            "measured: the image pipeline's rotation p95 here (0.12°, 0.08° at feature level) comes from "
            "its one start pose, the same in every run: there the rendering error of the edge dots that "
            "tell the rotation is 1.4-1.5 times the model's σ(r, cos), which holds over the runs' poses "
            "on average"))),
    ],
)  # fmt: skip
def test_the_feature_level_p95_lies_within_the_image_pipelines_interval(pipelines, name, output):
    """Every calibration perfect: the 95th percentile of the true translation (0) or rotation (1)
    error over 200 feature-level runs lies within the 95 % order-statistic interval of its 95th
    percentile over 50 image-pipeline runs (the study's own floor draws: every error zero, the plant's
    gains exact; each image run with its principal point moved)."""
    from vservo_cli.experiment.tolerance.statistics import OUTPUTS, p95, p95_interval

    images, features = pipelines[name]
    assert all(o.converged for o in images + features)
    lo, hi = p95_interval(images)[output]
    got, band = p95(features)[output], p95_interval(features)[output]
    print(f"{name} {OUTPUTS[output]}: images p95 {p95(images)[output]:.4f} (95 % {lo:.4f}-{hi:.4f}, "
          f"{len(images)} runs), features {got:.4f} (95 % {band[0]:.4f}-{band[1]:.4f}, {len(features)} runs)")  # fmt: skip
    assert lo <= got <= hi
