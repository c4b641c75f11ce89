"""FMI 2.0 lets a host read every output in Initialization Mode (ModelStructure/InitialUnknowns):
each FMU's outputs there are finite and the same as after fmi2ExitInitializationMode, for the
parameters of every shipped set, whether the host sets them before or inside that mode."""

import math

import pytest
from fmpy import read_model_description

from vscmg.cosim.configuration import typed_value as _typed
from vscmg.cosim.fmi import Slave
from vscmg.cosim.ssp import read_parameter_set, read_system
from vscmg.system import workbench


def parameters_of(system_ssp, fmus, name: str) -> dict[str, dict]:
    """The set's values per component, typed as the FMUs declare them."""
    variables = {c: {v.name: v for v in read_model_description(str(f)).modelVariables} for c, f in fmus.items()}
    out: dict[str, dict] = {}
    for full, _, text in read_parameter_set(read_system(system_ssp), name):
        component, variable = full.split(".", 1)
        out.setdefault(component, {})[variable] = _typed(variables[component][variable], text, full)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("when", ["before", "inside"])
@pytest.mark.parametrize("name", workbench.PARAMETER_SETS)
def test_outputs_are_valid_in_initialization_mode(system_ssp, fmus, name, when):
    values = parameters_of(system_ssp, fmus, name)
    for component, fmu in fmus.items():
        with Slave(fmu, instance_name=component) as slave:
            outputs = slave.names("output")
            given = values.get(component, {})
            if when == "before":  # as fmpy's simulate_ssp does
                slave.set_values(given)
            slave.enter_initialization_mode(0.0, 1000.0)
            if when == "inside":  # as the workbench's master and OMSimulator do
                slave.set_values(given)
            during = slave.get_values(outputs)
            slave.exit_initialization_mode()
            after = slave.get_values(outputs)
        bad = {k: v for k, v in during.items() if isinstance(v, float) and not math.isfinite(v)}
        assert bad == {}, (component, bad)
        assert during == after, (component, {k: (during[k], after[k]) for k in outputs if during[k] != after[k]})
        if component == "Plant":  # the initial state, not zeros
            assert during["beta[0]"] ** 2 + during["beta[1]"] ** 2 + during["beta[2]"] ** 2 + \
                during["beta[3]"] ** 2 == pytest.approx(1.0)
