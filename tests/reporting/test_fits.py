"""Fits declared as data: each one's value is the scenario's, and the report's "Fitted" is made from
the declarations, so that changing one changes the text."""

from vservo_cli.experiment.scenario import load_scenario
from vservo_cli.reporting.fits import Row, fits, fitted_paragraph, rows


def value_at(sc, key: str):
    node = sc.model_dump(mode="json")
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def test_every_declared_fit_is_the_scenarios_value():
    declared = fits()
    assert [f.key for f in declared] == ["rig_error.e_M_o.thetau.2"]
    for f in declared:
        for block in {r.block for r in rows()}:
            assert value_at(load_scenario(block), f.key) == f.value


def test_the_fitted_paragraph_follows_the_declarations():
    (fit,) = fits()
    moved = {fit.key: [r for r in rows() if r.block == "paper-table2-trans"]}
    text = fitted_paragraph([fit], moved)
    assert "`rig_error.e_M_o.thetau.2` = -0.16 (was -0.01; commit 0979681)" in text
    assert "it moves 5 of the 21 rows" in text and "Table 2 paper-table2-trans: all 5 rows" in text
    other = fit.model_copy(update={"key": "rig_error.pt_M_m.t.1", "why": "another reason", "commit": "abc1234"})
    changed = fitted_paragraph([other], {other.key: [Row("Table 1", "paper-table1", "actual", ())]})
    assert "`rig_error.pt_M_m.t.1`" in changed and "another reason" in changed and "commit abc1234" in changed
    assert "it moves 1 of the 21 rows" in changed and "(Table 1: `actual`)" in changed
    assert "every number is a prediction" in fitted_paragraph([], {})


def test_the_fitted_noise_model_is_named_with_what_it_bears_on():
    """The centroid model is data fitted on image runs: the report names its file, its fit's runs and
    command, and which figures it moves (every one at feature level; none of the image tables)."""
    from vservo_cli.reporting.fits import noise_fit_sentence

    images, features = noise_fit_sentence("images"), noise_fit_sentence("features")
    for text in (images, features):
        assert "`datasets/noise/centroid.yaml`" in text and "`python benchmarks/fit_centroid_noise.py`" in text
        assert "`paper-table1, every calibration perfect, seeds 1-4`" in text
    assert "no row of Tables 1-2" in images and "every figure of this report" in features
