"""`vservo tolerance`: Sobol indices against their closed form, budgets, resumption, Dask."""

import csv
import json
import math

import numpy as np
import pytest

from tests.conftest import run_vservo
from vservo_cli.scenario import load_scenario
from vservo_cli.sweep import Outcome
from vservo_cli.tolerance import Task, Variable, params, sensitivity, variables


def analytic_task(samples: int) -> Task:
    """Four unit normal inputs in three groups: camera {x1, x4}, rig {x2}, head {x3}."""
    from SALib.sample import sobol

    vs = [
        Variable("camera", "x1", 1.0),
        Variable("rig", "x2", 1.0),
        Variable("head", "x3", 1.0),
        Variable("camera", "x4", 1.0),
    ]
    task = Task("f", "f", [], vs, 0, 0, np.zeros((0, 4)), np.zeros((0, 4)))
    task.sobol = sobol.sample(task.problem(), samples, calc_second_order=False, seed=3)
    return task


def test_sobol_indices_match_their_closed_form():
    """Y = x1 + x4 + x2 + x1·x3 with unit normals: Var Y = 4, so camera {x1, x4} has S1 = 1/2 and
    ST = 3/4, rig S1 = ST = 1/4, head S1 = 0 and ST = 1/4 (its only effect is the interaction)."""
    task = analytic_task(2**14)
    x1, x2, x3, x4 = task.sobol.T
    y = x1 + x4 + x2 + x1 * x3
    rows = sensitivity(task, [Outcome("converged", True, error_mm=v, error_deg=v) for v in y], seed=1)
    got = {r["source"]: (r["S1"], r["ST"]) for r in rows if r["output"] == "translation_mm"}
    expected = {"camera": (0.5, 0.75), "rig": (0.25, 0.25), "head": (0.0, 0.25)}
    for source, (s1, st) in expected.items():
        assert got[source] == pytest.approx((s1, st), abs=0.03), source


def test_every_error_of_the_tolerances_is_drawn_and_lands_in_the_scenario():
    """The draws cover every source with its σ, and a run's overrides validate as a scenario whose
    errors are exactly the drawn values (the scenario's own camera_error and rig_error replaced)."""
    sc = load_scenario("paper-table2-trans")
    vs = variables(sc, 6, 23)
    assert {v.source for v in vs} == {"camera", "head", "rig", "arm", "target", "latency", "plant"}
    assert (
        len([v for v in vs if v.source == "arm"]) == 6 * 7
        and len([v for v in vs if v.source == "target"]) == 23 * 3 + 1
    )
    values = {v.column: 0.5 * v.sigma for v in vs}
    p = params(values, 6, 23)
    drawn = load_scenario("paper-table2-trans", [f"{k}={json.dumps(v)}" for k, v in p.items()])
    assert drawn.camera_error == 0 and drawn.rig_error.e_M_o.thetau == [0, 0, 0]
    assert drawn.errors.camera.px == pytest.approx(0.05) and drawn.errors.rig.pt_M_m.t[2] == pytest.approx(
        0.015
    )
    assert drawn.errors.arm.origins[5].thetau[1] == pytest.approx(0.0015) and drawn.plant.gains[
        3
    ] == pytest.approx(1.025)
    assert drawn.errors.target.offsets[22][2] == pytest.approx(
        0.00025
    ) and drawn.errors.latency == pytest.approx(0.01)


def read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


TOLERANCE = [
    "tolerance",
    "paper-table2-trans",
    "--samples",
    "2",
    "--only",
    "camera",
    "--only",
    "rig",
    "--seed",
    "5",
]


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("tolerance")
    r = run_vservo(*TOLERANCE, "--workers", "2", "--out", out, "--json")
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout)


def test_tolerance_writes_results_sensitivity_budget_and_a_reading(small_study):
    """A small study (camera and rig only, 2 base samples) writes every file with its columns: a row
    per run with the drawn errors and the true error; S1/ST per source; a budget per source, and the
    reading names the camera: on this task a wrong focal length is what moves the 300 mm move."""
    out, summary = small_study
    rows = read(out / "results.csv")
    assert list(rows[0])[:3] == ["task", "sample", "errors.camera.px"] and "error_mm" in rows[0]
    assert len([r for r in rows if r["sample"].startswith("sobol-")]) == 2 * (2 + 2)
    assert all(math.isfinite(float(r["error_mm"])) for r in rows)
    sens = read(out / "sensitivity.csv")
    assert {(r["source"], r["output"]) for r in sens} == {
        (s, o) for s in ("camera", "rig") for o in ("translation_mm", "rotation_deg")
    }
    budget = {r["source"]: r for r in read(out / "budget.csv")}
    assert set(budget) == {"camera", "rig"} and list(next(iter(budget.values())))[2:] == [
        "tolerance_scale",
        "p95_translation_mm",
        "p95_rotation_deg",
    ]
    md = (out / "tolerance.md").read_text()
    assert "## paper-table2-trans" in md and "px, py within" in md and "does not hold" in md
    assert (out / "plots" / "errors.png").stat().st_size > 10_000 and "data:image/png" in (
        out / "tolerance.html"
    ).read_text()
    assert summary["runs"] == len(rows)


def test_tolerance_is_reproducible_resumable_and_the_same_on_dask(small_study, tmp_path):
    """The same seed gives the same results.csv; run again in the same folder it makes nothing; on a
    local Dask cluster the tables are the same."""
    out, summary = small_study
    again = run_vservo(*TOLERANCE, "--workers", "2", "--out", out, "--json")
    assert again.returncode == 0 and json.loads(again.stdout) == summary
    pytest.importorskip("distributed")
    dask = run_vservo(*TOLERANCE, "--executor", "dask", "--workers", "2", "--out", tmp_path)
    assert dask.returncode == 0, dask.stderr
    for name in ("results.csv", "sensitivity.csv", "budget.csv"):
        assert (tmp_path / name).read_text() == (out / name).read_text(), name


@pytest.mark.parametrize(
    "args,needle",
    [
        (["paper-table1", "--only", "lens"], "--only lens: not a source"),
        (["paper-table1", "--only", "camera"], "needs errors from two sources or more"),
        ([], "give SCENARIO... or --suite NAME"),
        (["paper-table1", "--set", "tolerances.rig.e_M_o.t=[0,0]"], "expected 3 numbers"),
    ],
)
def test_tolerance_bad_input(tmp_path, args, needle):
    r = run_vservo("tolerance", *args, "--out", tmp_path)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
