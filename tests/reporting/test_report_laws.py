"""The "Which law?" section: its intervals, and a reading that ranks laws only where they part."""

import math

import numpy as np
import pytest
from scipy.stats import binom

from vservo_cli.core.names import LAWS
from vservo_cli.experiment.judge import PathMeasures
from vservo_cli.experiment.sweep.jobs import Outcome
from vservo_cli.reporting.laws import law_rows, law_section, median_interval
from vservo_cli.reporting.tolerance import TOLERANCE_TASKS


@pytest.mark.parametrize("n", [10, 20, 50, 101])
def test_the_median_interval_is_the_tightest_order_statistics_holding_95_percent(n):
    """Between the (k+1)-th smallest and the (k+1)-th largest of n values lies the median with
    probability 1 − 2 P(Bin(n, ½) ≤ k) (k below it, or k above): at least 95 %, and under 95 % one
    rank further in."""
    values = list(range(n))
    lo, hi = median_interval(values[::-1])
    k = lo
    assert hi == n - 1 - k
    assert 1 - 2 * binom.cdf(k, n, 0.5) >= 0.95 > 1 - 2 * binom.cdf(k + 1, n, 0.5)


def outcomes(nearer: tuple[str, str, str] | None, runs: int = 20) -> dict:
    """Every row and law alike (true errors about 2 mm / 0.5°), but ``nearer`` (task, row, law)
    ending ten times nearer in rotation."""
    rng = np.random.default_rng(5)
    out = {}
    for name, label, _ in law_rows():
        for law in LAWS:
            scale = 0.1 if (name, label, law) == nearer else 1.0
            out[(name, label, law)] = [
                Outcome("converged", True, 100, error_mm=2 + rng.normal(0, 0.2), error_deg=scale * (0.5 + rng.normal(0, 0.05)),
                        path=PathMeasures(300.0, 1.0, 100.0, 0.0, 0.3))
                for _ in range(runs)
            ]  # fmt: skip
    return out


def test_the_reading_names_a_law_only_where_the_intervals_part():
    lines = law_section(outcomes(("paper-table1", "actual", "ibvs")))
    told = [line for line in lines if "ends nearest," in line]
    assert len(told) == 1 and told[0].startswith("- paper-table1, actual, by the true rotation error: IBVS ends nearest"), told
    assert any("one law ends nearest on 0 of 15 rows; on none do the intervals part." in line for line in lines)
    alike = law_section(outcomes(None))
    assert not [line for line in alike if "ends nearest," in line]
    assert not [line for line in alike if "pulls the target back" in line]


def test_the_section_tables_every_row_and_law():
    lines = law_section(outcomes(None, runs=5))
    rows = [line for line in lines if line.startswith("| paper-")]
    assert len(rows) == len(law_rows()) * len(LAWS) == 45
    assert rows[0].startswith("| paper-table1 | actual | pbvs | 5/5 (48–100 %) | ")
    assert math.isclose(float(rows[0].split("|")[5].split("/")[0]), 2.0, abs_tol=0.3)


def test_the_sources_are_ranked_for_each_law_where_their_intervals_part():
    """Given runs of IBVS's Saltelli design whose error is the camera's drawn error alone, the
    reading ranks the camera first, apart from every other source."""
    from vservo_cli.reporting.laws import study_task

    t = study_task("paper-table2-trans", "ibvs")
    camera = [k for k, v in enumerate(t.variables) if v.source == "camera"]
    runs = [Outcome("converged", True, 100, error_mm=1 + 50 * float(np.abs(row[camera]).sum()), error_deg=0.1,
                    path=PathMeasures(300.0, 1.0, 100.0, 0.0, 0.3)) for row in t.sobol]  # fmt: skip
    rows = outcomes(None, runs=5)
    yields = {(name, "yield", law): rows[("paper-table1", "actual", law)] for name in TOLERANCE_TASKS for law in LAWS}
    made = {**rows, **yields, ("paper-table2-trans", "sobol", "ibvs"): runs}
    ranked = [line for line in law_section(made) if line.startswith("- paper-table2-trans, IBVS, the sources by ST (translation")]
    assert len(ranked) == 1 and ranked[0].split(": ", 1)[1].startswith("camera "), ranked
    assert " > " in ranked[0].split("camera ", 1)[1].split(")", 1)[1][:4], ranked  # the camera alone in its tier
