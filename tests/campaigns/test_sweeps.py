"""Parameter sweeps of a study (vscmg.campaigns.sweeps) and the tables they give."""

import pytest

from vscmg.campaigns.campaign import Campaign
from vscmg.campaigns.study import load_study
from vscmg.errors import StudyError


def _study(sweep, variants=None):
    doc = {"name": "sweep", "base": {"stop": 1.0}, "sweep": sweep}
    if variants is not None:
        doc["variant"] = variants
    return load_study(doc)


def test_a_grid_is_every_combination_and_a_zip_the_pairs():
    grid = _study({"values": {"Controller.k": [300.0, 350.0], "Controller.c": [40.0, 50.0, 60.0]}})
    assert [v["name"] for v in grid.variants] == [f"sweep-{i}" for i in range(6)]
    assert grid.variants[4]["set"] == {"Controller.k": 350.0, "Controller.c": 50.0}
    assert grid.variants[4]["label"] == "Controller.k=350.0, Controller.c=50.0"
    pairs = _study({"kind": "zip", "values": {"Controller.k": [300.0, 350.0], "Controller.c": [40.0, 50.0]}})
    assert [v["set"] for v in pairs.variants] == [{"Controller.k": 300.0, "Controller.c": 40.0},
                                                  {"Controller.k": 350.0, "Controller.c": 50.0}]


def test_each_variant_is_swept_with_its_own_values_kept():
    study = _study({"values": {"Controller.k": [300.0, 350.0]}},
                   [{"name": "law1", "set": {"Controller.law": 1}}, {"name": "law2", "set": {"Controller.law": 2}}])
    assert [v["name"] for v in study.variants] == ["law1-0", "law1-1", "law2-0", "law2-1"]
    assert study.variants[3]["set"] == {"Controller.law": 2, "Controller.k": 350.0}


@pytest.mark.parametrize("sweep, words", [
    ({"kind": "zip", "values": {"Controller.k": [1.0, 2.0], "Controller.c": [1.0]}},
     'kind = "zip" needs lists of one length; got Controller.k: 2, Controller.c: 1'),
    ({"values": {"k": [1.0]}}, "'k' is not a Component.variable name"),
    ({"values": {"Controller.k": []}}, "'Controller.k' must be a non-empty array"),
    ({"values": {"Controller.k": [float("nan")]}}, "'Controller.k' must be a non-empty array of numbers"),
    ({"kind": "cube", "values": {"Controller.k": [1.0]}}, "kind: must be one of grid, zip"),
    ({"value": {"Controller.k": [1.0]}}, "unknown entry 'value'"),
    ({"values": {f"Controller.p{i}": list(range(10)) for i in range(6)}}, "the grid has 1000000 points"),
])
def test_a_bad_sweep_is_one_line_naming_the_entry(sweep, words):
    with pytest.raises(StudyError, match="study file '<dict sweep>': \\[sweep\\]") as info:
        _study(sweep)
    assert words in str(info.value)


def test_the_summary_has_a_column_per_swept_parameter(system_ssp, tmp_path):
    study = _study({"kind": "zip", "values": {"Controller.k": [300.0, 350.0], "Controller.law": [1, 2]}})
    campaign = Campaign(study, system_ssp, tmp_path / "out")
    assert campaign.table_columns()[:6] == ["run", "variant", "status", "overrides", "Controller.k", "Controller.law"]
    frame = campaign.to_pandas()  # before any run: every run pending
    assert list(frame.index) == ["sweep-0", "sweep-1"] and list(frame["Controller.k"]) == [300.0, 350.0]
    assert list(frame["Controller.law"]) == [1, 2] and set(frame["status"]) == {"pending"}


def test_a_campaign_shows_its_table_in_jupyter(system_ssp, tmp_path):
    study = _study({"values": {"Controller.k": [300.0, 350.0]}})
    page = Campaign(study, system_ssp, tmp_path / "out")._repr_html_()
    assert "study sweep: 0 of 2 runs finished, 0 failed" in page and "<table" in page and "Controller.k" in page
