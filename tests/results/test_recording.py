"""A run's Result as the tools users already use read it (vscmg.results.recording)."""

import numpy as np
import pytest

from vscmg.cosim.service import run


@pytest.fixture(scope="module")
def short_run(system_ssp):
    return run(system_ssp, stop=1.0, set={"Controller.k": 350}, supervised=False)


def test_to_pandas_keeps_every_value_with_its_unit_and_description(short_run):
    frame = short_run.to_pandas()
    assert frame.index.name == "time" and len(frame) == len(short_run.data)
    assert list(frame.columns) == [c for c in short_run.columns if c != "time"]
    np.testing.assert_array_equal(frame["Plant.omega[1]"].to_numpy(), short_run["Plant.omega[1]"])
    assert frame.attrs["units"]["Plant.omega[1]"] == "rad/s"
    assert "Body rate" in frame.attrs["descriptions"]["Plant.omega[1]"]
    assert frame.attrs["run"]["overrides"] == {"Controller.k": 350}
    assert frame._mgr.nblocks == 1  # one block: no "highly fragmented" frame


def test_a_choice_of_outputs_by_column_signal_or_component(short_run):
    frame = short_run.to_pandas(["Plant.beta", "Controller.delta", "Sensors"])  # in the run's column order
    assert list(frame.columns) == [c for c in short_run.columns if c.startswith(("Plant.beta[", "Sensors."))
                                   or c == "Controller.delta"]
    assert {"Plant.beta[0]", "Plant.beta[3]", "Controller.delta", "Sensors.omega_m[1]"} <= set(frame.columns)
    with pytest.raises(KeyError, match="no column, signal or component 'Plant.nope'"):
        short_run.to_pandas(["Plant.nope"])


def test_to_xarray_has_the_time_coordinate_and_the_attributes(short_run):
    pytest.importorskip("xarray", reason="the analysis extra (pip install vscmg-workbench[analysis])")
    ds = short_run.to_xarray("Plant")
    assert ds["time"].attrs["units"] == "s" and ds.sizes["time"] == len(short_run.data)
    assert ds["Plant.omega[1]"].attrs["units"] == "rad/s"
    np.testing.assert_array_equal(ds["Plant.gamma[1]"].values, short_run["Plant.gamma[1]"])


def test_a_result_shows_itself_in_jupyter(short_run):
    page = short_run._repr_html_()
    assert page.startswith("<div><b>") and "attitude_error_final_deg" in page and "Controller.k=350" in page
    assert page.count('<img src="data:image/png;base64,') == 1  # the response figure, inline
