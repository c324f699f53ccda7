"""The report's answer to the paper's open question (section 3.4): the tasks of Tables 1 and 2 under
water, behind a flat and a dome port, the controller keeping the camera's in-air calibration."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from vservo_cli.core.camera import pixel_to_normalized, project
from vservo_cli.core.geometry import thetau
from vservo_cli.core.housing import rays
from vservo_cli.core.names import IMAGES
from vservo_cli.core.target import visible
from vservo_cli.experiment.loop import centre_head
from vservo_cli.experiment.scenario import build, camera_of, load_scenario, servo_of
from vservo_cli.experiment.scenario.build import water_of
from vservo_cli.experiment.sweep.jobs import Job, Outcome
from vservo_cli.reporting.canvas import figure, panel, save
from vservo_cli.reporting.findings import CRITERION
from vservo_cli.reporting.paper import TABLE1, TABLE2, row_params
from vservo_cli.reporting.variants import HEADER, outcome_row
from vservo_cli.sim.water import PRESETS
from vservo_cli.sim.world import EDGE_ON_COS, MISTAKEN_PX, TrackedImages, World
from vservo_cli.vision.calibration import underwater_pinhole
from vservo_cli.vision.pose import estimate_pose

# each task's calibrated row in air, and its runs behind each port in each water (`underwater-*`)
PORTS = ("flat", "dome")
# (water, what the controller believes of the housing): its in-air calibration, the housing itself and a
# calibration under water, in clear and in turbid water
CONDITIONS = tuple((water, belief) for water in ("clear", "turbid") for belief in ("in-air", "refractive", "in-water"))
WATERS = ("clear", "turbid")
# each condition is run with the scenario's own seed and these (the image noise and the marine snow
# drawn anew): its verdict is a count of runs with its interval, not one run's word
SEEDS = (2, 3, 4, 5)
HOLDS = 0.8  # a condition holds where its 95 % interval puts 80 % of its runs or more within the criterion
ALPHA = 0.05  # the interval's: 95 %, two-sided (Clopper-Pearson)
# the fewest runs with which a condition can hold: all of them within, (α/2)^(1/n) ≥ HOLDS
CAP = math.ceil(math.log(ALPHA / 2) / math.log(HOLDS))
ROUND = 4  # runs added at a time to a condition its runs leave undecided, up to CAP (seeds 6, 7, …)
UNDERWATER_ROWS = [
    ("paper-table1", TABLE1[0][2], "underwater-table1"),
    ("paper-table2-trans", TABLE2["paper-table2-trans"][0][1], "underwater-table2-trans"),
]


def _scenario(prefix: str, port: str, water: str, belief: str = "in-air") -> str:
    return f"{prefix}-{port}" + ("" if water == "clear" else f"-{water}") + ("" if belief == "in-air" else f"-{belief}")


def _seeded(sets: list[str]) -> list[list[str]]:
    """A condition's runs: the scenario's own seed (its table row), then each of `SEEDS`."""
    return [sets, *([*sets, f"seed={seed}"] for seed in SEEDS)]


def underwater_runs() -> list[tuple[str, list[str], str]]:
    """The runs the section needs beyond the tables' (its first round): each task behind each port in
    each condition, through the images, with each seed."""
    return [
        (_scenario(prefix, port, *condition), seeded, IMAGES)
        for _, sets, prefix in UNDERWATER_ROWS for port in PORTS for condition in CONDITIONS for seeded in _seeded(sets)
    ]  # fmt: skip


def first_round(results: dict) -> dict[tuple[str, str], list[Outcome]]:
    """Each condition's runs of the first round, from the report's ``results``, by (task's scenario
    prefix, port, water, belief)."""
    return {
        (prefix, port, *condition): [results[(_scenario(prefix, port, *condition), tuple(s), IMAGES)]
                                     for s in _seeded(sets)]
        for _, sets, prefix in UNDERWATER_ROWS for port in PORTS for condition in CONDITIONS
    }  # fmt: skip


def next_round(runs: dict[tuple, list[Outcome]]) -> dict[tuple, list[Job]]:
    """The next ROUND runs of each condition that needs them (`undecided`), seeds following its last:
    the runs go where they can still change a verdict's word."""
    sets = {prefix: sets for _, sets, prefix in UNDERWATER_ROWS}
    return {
        key: [Job(_scenario(*key), {**row_params(sets[key[0]]), "seed": seed}, images=True)
              for seed in _seeds_after(made)]
        for key, made in runs.items() if undecided(made)
    }  # fmt: skip


def _seeds_after(made: list[Outcome]) -> range:
    """The seeds of a condition's next round: those after `SEEDS`' last, one a run, up to CAP runs."""
    first = SEEDS[-1] + len(made) - len(SEEDS)
    return range(first, first + min(ROUND, CAP - len(made)))


def undecided(runs: list[Outcome]) -> bool:
    """Whether more runs could decide the condition (`_open`)."""
    return _open(_met(runs), len(runs))


def _open(met: int, n: int) -> bool:
    """``met`` of ``n`` runs leave a condition "not decided", and some count of the runs left to CAP
    would decide it."""
    return _word(met, n) == "not decided" and any(_word(met + k, CAP) != "not decided" for k in range(CAP - n + 1))


def false_miss(p: float = HOLDS) -> float:
    """The chance that a condition whose runs meet the criterion with probability ``p`` is said not
    to hold, its runs looked at after each round (`next_round`'s rule): the cost of the looks, beside
    one look's α/2."""
    alive = {0: 1.0}  # runs met so far → probability, over the conditions still running
    n, said = 0, 0.0
    batches = [1 + len(SEEDS), *([ROUND] * CAP)]
    for batch in batches:
        batch = min(batch, CAP - n)
        if batch <= 0:
            break
        grown: dict[int, float] = {}
        for met, w in alive.items():
            for k in range(batch + 1):
                grown[met + k] = grown.get(met + k, 0.0) + w * math.comb(batch, k) * p**k * (1 - p) ** (batch - k)
        n += batch
        alive = {}
        for met, w in grown.items():
            if _word(met, n) == "does not hold":
                said += w
            elif _open(met, n):
                alive[met] = w
    return said


def plot_water(path: Path, scenario: str = "underwater-table1-flat") -> dict[str, tuple[int, int]]:
    """The first frame of the underwater task (the head centred, behind its port) in air and in each
    water preset, as the loop's own observer renders and tracks it (`sim.world.TrackedImages`), with
    the dots it measured within 2 px of their true image (green +) and the others in view (red ×):
    ``path``. Returns each condition's (dots measured so, dots in view)."""
    sc = load_scenario(scenario)
    setup = build(sc)
    world = World(setup.true)
    centre_head(world, servo_of(sc, setup.believed), sc.dt)
    c_M_o, target, cam = world.c_M_o(), world.target, world.camera
    conditions = [("in air", None), *((name, replace(PRESETS[name], seed=sc.seed)) for name in PRESETS)]
    plt, fig, ax = figure(1, len(conditions), (3.6 * len(conditions), 3.2))
    counts = {}
    for a, (label, water) in zip(ax, conditions, strict=True):
        observer = TrackedImages(target, setup.believed.camera, sc.pixel_noise, sc.seed, water)
        rows, uv = observer(world, c_M_o)
        shot = observer.shot
        in_view = np.flatnonzero(shot.visible & visible(target, c_M_o, EDGE_ON_COS))
        good = {int(r): u for r, u in zip(rows, uv, strict=True) if np.hypot(*(u - shot.centroids[r])) <= MISTAKEN_PX}
        bad = [r for r in in_view if r not in good]
        counts[label] = (len(good), len(in_view))
        panel(a, shot.image, cam, f"{label}: {len(good)} of {len(in_view)} dots")
        if good:
            a.plot(*np.array(list(good.values())).T, "+", color="lime", ms=7, mew=1.2)
        if bad:
            a.plot(*shot.centroids[bad].T, "x", color="red", ms=7, mew=1.2)
        a.set_xlim(0, cam.width)
        a.set_ylim(cam.height, 0)
    fig.suptitle(f"{scenario}: the first frame in air and in each water preset", fontsize=10)
    save(plt, fig, path)
    return counts


def _pinhole_error(cam, belief, depth: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A plane filling the image ``depth`` metres in front of ``cam``, each of its points on a pixel's
    ray through the true port: the pixels (u, v grids), each one's error under ``belief`` after the
    pose `estimate_pose` gives (what a rigid motion cannot absorb), and that pose."""
    u, v = np.meshgrid(np.linspace(0, cam.width - 1, 33), np.linspace(0, cam.height - 1, 25))
    uv = np.c_[u.ravel(), v.ravel()]
    origin, direction = rays(cam.housing, pixel_to_normalized(cam, uv))
    c_P = origin + ((depth - origin[:, 2]) / direction[:, 2])[:, None] * direction  # the plane, posed at I
    c_M_o = estimate_pose(c_P, uv, belief).c_M_o
    error = np.hypot(*(project(belief, c_P @ c_M_o[:3, :3].T + c_M_o[:3, 3]) - uv).T).reshape(u.shape)
    return u, v, error, c_M_o


PINHOLE_RANGES = (0.3, 0.5, 1.0, 2.0, 3.0)  # m: where the in-water pinhole's error is measured


def pinhole_by_range() -> dict[str, list[float]]:
    """The in-water pinhole's largest error (px) after its pose of a plane filling the image at each of
    `PINHOLE_RANGES`, behind each port: how far from its calibration's range it holds."""
    out = {}
    for port in PORTS:
        cam = camera_of(load_scenario(f"underwater-table1-{port}").camera)
        out[port] = [float(_pinhole_error(cam, underwater_pinhole(cam), z)[2].max()) for z in PINHOLE_RANGES]
    return out


def plot_pinhole_error(path: Path, depth: float) -> dict[str, tuple[float, float, float]]:
    """What believing a pinhole costs across the image: a plane filling the image ``depth`` metres in
    front of the camera, each of its points on a pixel's ray through the true port (`core.housing`),
    posed by the in-air calibration and by the pinhole calibrated under water (`underwater_pinhole`)
    as `estimate_pose` poses it (the pose absorbs what a rigid motion can), behind the underwater
    scenarios' flat and dome ports; each pixel's remaining error as a map: ``path``. Returns each
    panel's largest remaining error (px) and how far its pose lies from the true one (mm, deg)."""
    panels, found = [], {}
    for port in PORTS:
        cam = camera_of(load_scenario(f"underwater-table1-{port}").camera)
        for label, belief in (("in-air", replace(cam, housing=None)), ("in-water", underwater_pinhole(cam))):
            u, v, error, c_M_o = _pinhole_error(cam, belief, depth)
            title = f"{port} port, {label} pinhole"
            panels.append((title, u, v, error))
            found[title] = (float(error.max()), 1e3 * float(np.linalg.norm(c_M_o[:3, 3])),
                            float(np.degrees(np.linalg.norm(thetau(c_M_o[:3, :3])))))  # fmt: skip
    plt, fig, ax = figure(1, len(panels), (3.4 * len(panels), 3.0))
    for a, (title, u, v, error) in zip(ax, panels, strict=True):
        shown = a.contourf(u, v, error, levels=12, cmap="viridis")
        fig.colorbar(shown, ax=a, shrink=0.8, label="px")
        a.set_ylim(v.max(), 0)
        a.set_aspect("equal")
        a.set_title(f"{title}: ≤ {error.max():.2g} px", fontsize=9)
        a.set_xticks([])
        a.set_yticks([])
    fig.suptitle(f"A pinhole's reprojection error after its best pose of a plane {depth:.2f} m away, through each port",
                 fontsize=10)  # fmt: skip
    save(plt, fig, path)
    return found


def underwater_section(results: dict, conditions: dict[tuple, list[Outcome]], plots: Path) -> list[str]:
    """The section's lines: the runs in air and behind each port in clear and turbid water, in how
    many of each condition's runs (``conditions``: `first_round`'s, grown by `next_round`'s) 5 mm / 1°
    holds on the true error, what the tracker missed and mistook, and the 300 mm move's bias against
    300 / (1 + E) with the in-air belief's E behind the flat port (1/n − 1: the water's index scales
    the true focal length by n), and the pictures of each water (water.png in ``plots``) and of a
    pinhole's error (pinhole.png)."""
    clear, turbid = load_scenario("underwater-table1-flat").water, load_scenario("underwater-table1-flat-turbid").water
    counts = plot_water(plots / "water.png")
    lines = [
        "## Under water",
        "",
        "![water](plots/water.png)",
        "",
        "water.png: the flat port's first frame in air and in each preset, the dots the tracker measured (green +) "
        "and those it missed or measured more than 2 px off (red ×): "
        + "; ".join(f"{label} {good} of {n}" for label, (good, n) in counts.items()) + ".",
        "",
        "The paper leaves it open (section 3.4): \"the method has not been tested in underwater condition\". "
        "Here the true camera looks through a port into sea water (n = 1.34) — a flat one (glass 10 mm thick, "
        "20 mm from the camera centre) or a 50 mm dome whose centre the camera centre misses by a few "
        "millimetres (`underwater-*`). Each ray is refracted exactly at both surfaces of the port "
        "(`core/housing.py`); the water attenuates the light with range, adds its veil, blurs and carries "
        f"marine snow (`sim/water.py`): {_water(clear)} (clear), {_water(turbid)} (turbid). The controller "
        "believes the camera's in-air calibration (`believed_camera: in-air`), or the housing itself, its "
        "poses computed through the port (`refractive`), or the pinhole a calibration under water finds "
        "(`in-water`: Lavest 2000's; here fitted to noise-free views of a board at the tasks' range through the port). Through the "
        "image pipeline; five runs a condition, more where they leave its verdict open.",
        "",
        *HEADER,
    ]
    verdicts, tracker = [], []
    made = sum(map(len, conditions.values()))
    for task, sets, prefix in UNDERWATER_ROWS:
        lines.append(outcome_row(task, "in air", results[(task, tuple(sets), IMAGES)]))
        for port in PORTS:
            for water, belief in CONDITIONS:
                runs = conditions[(prefix, port, water, belief)]
                lines.append(outcome_row(task, f"{port} port, {water}, {belief}", runs[0]))
                verdicts.append(f"| `{task}` | {port} | {water} | {belief} | " + " | ".join(_verdict(runs)) + " |")
                tracker += [(water, outcome) for outcome in runs]
    lines += [
        "",
        f"Each condition's row is the scenario's own seed; its verdict counts that run and {len(SEEDS)} more, the "
        "image noise and the marine snow drawn anew (seeds " + ", ".join(map(str, SEEDS)) + "), with the 95 % "
        "interval (Clopper-Pearson) of the fraction of such runs that end within 5 mm / 1° on the true error, "
        f"and the worst of them. A condition holds where that interval's lower end is {100 * HOLDS:.0f} % or more "
        f"(which takes {CAP} of {CAP} runs), does not where its upper end is below {100 * HOLDS:.0f} %, and is not "
        f"decided between. Where its runs leave it not decided, {ROUND} more are run at a time (seeds "
        f"{SEEDS[-1] + 1}, {SEEDS[-1] + 2}, …) until it is decided, it has {CAP} runs, or no count of the runs left to "
        f"{CAP} could decide it; {made} runs in all. Looking after each round makes \"does not hold\" a little likelier "
        f"for a condition that truly meets it in {100 * HOLDS:.0f} % of its runs: {100 * false_miss():.1f} %, "
        f"against one look's {100 * ALPHA / 2:.1f} %.",
        "",
        "| task | port | water | belief | runs within 5 mm / 1° | 95 % interval | the worst |",
        "|---|---|---|---|---|---|---|",
        *verdicts,
        "",
    ]
    for water in WATERS:
        missed = [o.missed_frames for w, o in tracker if w == water and o.missed_frames is not None]
        mistaken = [o.mistaken_features for w, o in tracker if w == water and o.mistaken_features is not None]
        if missed and mistaken:
            lines.append(
                f"- In {water} water the tracker missed a feature in view in {sum(missed)} frames and measured "
                f"{sum(mistaken)} features more than 2 px from where they were, over the {len(missed)} runs (at most "
                f"{max(missed)} frames and {max(mistaken)} features in a run)."
            )
    sets = tuple(UNDERWATER_ROWS[1][1])
    flat = results[("underwater-table2-trans-flat", sets, IMAGES)]
    n = load_scenario("underwater-table2-trans-flat").camera.housing.medium_index
    e = 1 / n - 1
    if flat.true_achieved is not None and math.isfinite(flat.true_achieved[0]):
        true_x = flat.true_achieved[0]
        lines.append(
            f"- The 300 mm move behind the flat port, the controller believing the in-air calibration: the target "
            f"truly moves {true_x:.1f} mm along x, against n · 300 = 300/(1+E) = {300 / (1 + e):.1f} mm with "
            f"E = 1/n − 1 = {100 * e:+.1f} %, the focal error the water's index makes ({100 * (true_x * (1 + e) / 300 - 1):+.1f} "
            "% from it): the paper's Table 2 bias, with the water's index for the error. The odometry, reading the move "
            f"through the believed e_M_o (its fitted yaw: see \"Fitted\"), says {flat.achieved[0]:.1f} mm."
        )
        others = {b: results[(_scenario("underwater-table2-trans", "flat", "clear", b), sets, IMAGES)] for b in ("refractive", "in-water")}
        moved = [f"{o.true_achieved[0]:.1f} mm ({b}; {o.achieved[0]:.1f} by the odometry, true error {o.error_mm:.1f} mm)"
                 for b, o in others.items() if o.true_achieved and o.achieved]  # fmt: skip
        removed = all(o.error_mm <= CRITERION[0] for o in others.values())
        lines.append(
            f"- The same move believing the housing truly moves {' and '.join(moved)}, against {flat.error_mm:.1f} mm "
            "of true error with the in-air belief: the specific calibration and pose computation the paper foresaw "
            f"(section 3.4, [Lavest 00]) {'remove' if removed else 'do not remove'} the index's bias."
        )
    sc = load_scenario("underwater-table1-flat")
    depth = float(World(build(sc).true).c_M_o()[2, 3])
    found = plot_pinhole_error(plots / "pinhole.png", depth)
    lines += [
        "",
        "![pinhole](plots/pinhole.png)",
        "",
        f"pinhole.png: a plane filling the image {depth:.2f} m away (the task's range), seen through each port and "
        "posed by each belief's pinhole; the map is what the pose cannot absorb. "
        + "; ".join(f"{k}: up to {px:.2g} px, the pose {mm:.1f} mm and {deg:.2f}° off" for k, (px, mm, deg) in found.items())
        + ". The in-water pinhole is fitted on views of a board at the tasks' range; away from it the port's rays, "
        "which meet in no one point, show (its largest error after its pose, px):",
        "",
        "| port | " + " | ".join(f"{z:g} m" for z in PINHOLE_RANGES) + " |",
        "|---" * (len(PINHOLE_RANGES) + 1) + "|",
        *(f"| {port} | " + " | ".join(f"{e:.2g}" for e in errors) + " |" for port, errors in pinhole_by_range().items()),
    ]
    return [*lines, ""]


def _met(runs: list[Outcome]) -> int:
    """How many runs end within 5 mm / 1° on the true error (NaN: not met)."""
    return sum(o.error_mm <= CRITERION[0] and o.error_deg <= CRITERION[1] for o in runs)


def _interval(met: int, n: int) -> tuple[float, float]:
    """The exact (Clopper-Pearson) 1 − ALPHA interval of a fraction ``met`` of ``n``."""
    ci = binomtest(met, n).proportion_ci(1 - ALPHA, method="exact")
    return float(ci.low), float(ci.high)


def _word(met: int, n: int) -> str:
    """It holds where the interval's lower end is `HOLDS` or more (CAP of CAP runs at the least),
    does not where its upper end is below, and is not decided by its runs between."""
    low, high = _interval(met, n)
    return "holds" if low >= HOLDS else "does not hold" if high < HOLDS else "not decided"


def _verdict(runs: list[Outcome]) -> tuple[str, str, str]:
    """How many of a condition's runs end within 5 mm / 1° on the true error, the 95 % interval of
    that fraction and the worst run: the cells of its row."""
    met = _met(runs)
    low, high = _interval(met, len(runs))
    worst = max(runs, key=lambda o: (not math.isfinite(o.error_mm), o.error_mm / CRITERION[0] + o.error_deg / CRITERION[1]))
    return (f"{_word(met, len(runs))}: {met} of {len(runs)} runs", f"{100 * low:.0f}–{100 * high:.0f} %",
            f"{worst.error_mm:.1f} mm, {worst.error_deg:.2f}°")  # fmt: skip


def _water(model) -> str:
    """A scenario's water in a few words, its preset's values with the scenario's changes."""
    w = water_of(model, 0)
    return (f"attenuation {w.attenuation:g}/m, a veil of {w.backscatter:g} grey levels, blur {w.blur:g} px a metre, "
            f"{w.snow} snow particles a frame, the lamp's light {100 * w.lighting:.0f} % lower at the corners")  # fmt: skip
