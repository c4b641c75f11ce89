"""Run an exported SSP in one of the Python FMI hosts, as a user of that host would, and save what
it computed: ``python -m tests.interop.host_runner HOST SSP SET STOP STEP OUT.npz [PLANT]`` (PLANT:
the component playing the plant, ``Plant`` unless given; ``TorquePlant`` in the torque-input sets).

Each host runs in its own process (a C++ exception inside libcosim aborts the process; a host's
own messages go to this process's output, which the test reads).  ``OUT.npz`` holds ``time``
(the communication points after each step, t_1 .. t_n), one array per recorded output and, where
the host reads parameters back, ``parameter:<Component.variable>`` for the selectors of
``READ_BACK``.  Form of the set each host needs (README, "Using the FMUs in other FMI tools"):

* fmpy ``simulate_ssp``: reads no binding; the set is passed (``read_ssv`` of resources/SET.ssv);
* libcosim: applies the per-component bindings of the exported SSP by itself;
* ecos: applies them when ``init`` names the set.
"""

from __future__ import annotations

import sys

import numpy as np


def state(plant: str = "Plant") -> list[str]:
    """The plant's state outputs, the columns every host comparison uses."""
    return [f"{plant}.beta[{i}]" for i in range(4)] + [f"{plant}.omega[{i}]" for i in (1, 2, 3)] + [
        f"{plant}.{name}[{j}]" for name in ("gamma", "gamma_dot", "Omega") for j in range(1, 5)]


STATE = state()
RECORDED = STATE + ["Reference.beta_r[0]", "Reference.beta_r[1]", "Controller.inputs_valid"]
INTEGERS = {"Controller.inputs_valid"}
READ_BACK = ("Controller.law", "WheelMotors.model", "GimbalMotors.model", "Sensors.model", "Reference.mode")
"""Integer parameters read back from the host after the run (what the set changes between sets)."""


def run_fmpy(ssp: str, name: str, stop: float, step: float) -> dict[str, np.ndarray]:
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    ps = read_ssv(ssp, resource=f"resources/{name}.ssv")
    result = simulate_ssp(ssp, stop_time=stop, step_size=step, parameter_set=ps)
    out = {"time": result["time"] + step}  # fmpy labels a row with the time its step started
    out.update({c: np.asarray(result[c], dtype=float) for c in RECORDED})
    return out


def run_libcosim(ssp: str, name: str, stop: float, step: float) -> dict[str, np.ndarray]:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    nanoseconds = round(step * 1e9)
    execution = CosimExecution.from_ssp_file(ssp, step_size=nanoseconds)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    where = {}
    for column in RECORDED + list(READ_BACK):
        component, variable = column.split(".", 1)
        index = execution.slave_index_from_instance_name(component)
        references = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        where[column] = (index, references[variable])
    steps = round(stop / step)
    rows = np.zeros((steps, len(RECORDED)))
    for k in range(steps):
        if not execution.step():
            raise RuntimeError(f"libcosim: step {k + 1} failed: {execution.status()}")
        for j, column in enumerate(RECORDED):
            index, reference = where[column]
            read = observer.last_integer_values if column in INTEGERS else observer.last_real_values
            rows[k, j] = read(index, [reference])[0]
    out = {"time": (np.arange(steps) + 1) * step}
    out.update({c: rows[:, j] for j, c in enumerate(RECORDED)})
    for column in READ_BACK:
        index, reference = where[column]
        out[f"parameter:{column}"] = np.array(observer.last_integer_values(index, [reference])[0])
    return out


def run_ecos(ssp: str, name: str, stop: float, step: float) -> dict[str, np.ndarray]:
    from ecospy import EcosSimulation

    simulation = EcosSimulation(step_size=step, ssp_path=ssp)
    simulation.init(0.0, name)
    steps = round(stop / step)
    rows = np.zeros((steps, len(RECORDED)))
    ids = [c.replace(".", "::", 1) for c in RECORDED]
    for k in range(steps):
        simulation.step()
        for j, (column, identifier) in enumerate(zip(RECORDED, ids, strict=True)):
            rows[k, j] = simulation.get_integer(identifier) if column in INTEGERS else simulation.get_real(identifier)
    out = {"time": (np.arange(steps) + 1) * step}
    out.update({c: rows[:, j] for j, c in enumerate(RECORDED)})
    for column in READ_BACK:
        out[f"parameter:{column}"] = np.array(simulation.get_integer(column.replace(".", "::", 1)))
    simulation.terminate()
    return out


HOSTS = {"fmpy": run_fmpy, "libcosim": run_libcosim, "ecos": run_ecos}


def main(argv: list[str]) -> int:
    host, ssp, name, stop, step, out, *plant = argv
    if plant:  # record that plant's state instead of the Plant's
        RECORDED[:len(STATE)] = state(plant[0])
    result = HOSTS[host](ssp, name, float(stop), float(step))
    np.savez(out, **result)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
