"""The underwater section's rounds: a condition grows only while more runs could change its verdict's
word, and the cost of looking after each round is what a simulation of the rule finds."""

import numpy as np
import pytest
from scipy.stats import binomtest

from vservo_cli.experiment.sweep.jobs import Outcome
from vservo_cli.reporting import underwater as uw

MET = Outcome("converged", True, error_mm=1.0, error_deg=0.1)
MISSED = Outcome("converged", True, error_mm=9.0, error_deg=0.1)
NEVER = Outcome("error: no features")  # a run that never started meets nothing (NaN errors)


def word(met: int, n: int) -> str:
    ci = binomtest(met, n).proportion_ci(0.95, method="exact")
    return "holds" if ci.low >= 0.8 else "does not hold" if ci.high < 0.8 else "not decided"


def test_the_cap_is_the_fewest_runs_that_can_hold():
    """17: 17 of 17 puts the exact interval's lower end at 80.5 %, 16 of 16 at 79.4 %."""
    assert uw.CAP == 17
    assert word(17, 17) == "holds" and word(16, 16) == "not decided"


@pytest.mark.parametrize(
    ("runs", "seeds"),
    [
        ([MET] * 5, [6, 7, 8, 9]),  # 48-100 %: open, and 17 of 17 would hold
        ([MET] * 4 + [MISSED], [6, 7, 8, 9]),  # 4 of 17 would not hold
        ([MISSED] * 5, []),  # does not hold already (0-52 %)
        ([NEVER] * 5, []),
        ([MET] * 12 + [MISSED], []),  # 12 to 16 of 17: not decided whatever comes
        ([MET] * 8 + [MISSED], [10, 11, 12, 13]),  # 8 of 17 would not hold
        ([MET] * 13, [14, 15, 16, 17]),
        ([MET] * 17, []),
    ],
)
def test_a_condition_grows_only_while_its_word_can_change(runs, seeds):
    more = uw.next_round({("underwater-table1", "flat", "clear", "in-air"): runs})
    got = [j.params["seed"] for js in more.values() for j in js]
    assert got == seeds
    for j in (j for js in more.values() for j in js):
        assert j.scenario == "underwater-table1-flat" and j.images
    met = sum(o is MET for o in runs)
    assert uw._verdict(runs)[0] == f"{word(met, len(runs))}: {met} of {len(runs)} runs"


def test_looking_after_each_round_costs_what_a_simulation_of_the_rule_finds():
    """The exact chance of "does not hold" for a condition met with probability p, against 200 000
    conditions simulated round by round with the interval computed by SciPy's binomtest."""
    words = {(m, n): word(m, n) for n in range(1, 18) for m in range(n + 1)}
    rng = np.random.default_rng(3)
    for p in (0.7, 0.8, 0.9):
        trials = rng.random((200_000, 17)) < p
        said = np.zeros(len(trials), bool)
        alive = np.ones(len(trials), bool)
        for n in (5, 9, 13, 17):
            met = trials[:, :n].sum(axis=1)
            for m in np.unique(met[alive]):
                rows = alive & (met == m)
                w = words[(int(m), n)]
                if w == "does not hold":
                    said[rows] = True
                if w != "not decided" or not any(words[(int(m) + k, 17)] != "not decided" for k in range(18 - n)):
                    alive[rows] = False
        assert uw.false_miss(p) == pytest.approx(said.mean(), abs=3e-3)
    assert 0.025 < uw.false_miss() < 0.035
