"""Battery FMU: a storage with the flywheels' bus interface, for comparison (docs/model.md §18).

Input ``P_ref`` (the bus regulator's storage command, W, > 0 charging), held over each
step; the battery takes what its SOC limits allow (vscmg/core/power.py ``Battery``).
Outputs after ``do_step(t, h)``: ``P_taken`` = the bus power it took over [t, t + h]
(like Plant.P_W), the stored energy ``E``, ``SOC`` = E / capacity and ``SOC_usable``
(0 at SOC_min, 1 at SOC_max; what PowerSystem.SOC_storage reads).  No feedthrough.
"""

from ..core import power
from ..fmu import WorkbenchSlave, check_finite


class Battery(WorkbenchSlave):
    MODEL = "Battery"
    description = "Battery energy storage: capacity, charge and discharge efficiency, SOC limits and specific " \
                  "energy, behind the same bus interface as the flywheels"

    def declare(self, io):
        io.real("capacity", "parameter", [""], "W.h", "Capacity [Wh]", start=1500.0)
        io.real("eta_charge", "parameter", [""], "1", "Charge efficiency (stored / taken from the bus), 0..1",
                start=power.battery_default("eta_charge"))
        io.real("eta_discharge", "parameter", [""], "1", "Discharge efficiency (given to the bus / drawn from "
                "storage), 0..1", start=power.battery_default("eta_discharge"))
        io.real("SOC_min", "parameter", [""], "1", "Lowest state of charge (depth-of-discharge limit), 0..1",
                start=power.battery_default("soc_min"))
        io.real("SOC_max", "parameter", [""], "1", "Highest state of charge, 0..1",
                start=power.battery_default("soc_max"))
        io.real("SOC_init", "parameter", [""], "1", "State of charge at the start time, 0..1",
                start=power.battery_default("soc_init"))
        io.real("specific_energy", "parameter", [""], "W.h/kg", "Specific energy of the battery assembly [Wh/kg] "
                "(mass = capacity / specific energy)", start=power.battery_default("specific_energy"))
        self.command = io.real("P_ref", "input", [""], "W", "Storage power command [W], > 0 charging "
                               "(PowerSystem.P_ref)")
        self.P_taken = io.real("P_taken", "output", [""], "W", "Bus power taken over the last step [W], > 0 "
                               "charging (0 before the first step)")
        self.E = io.real("E", "output", [""], "J", "Stored energy [J]", display_unit="Wh")
        self.SOC = io.real("SOC", "output", [""], "1", "State of charge E / capacity")
        self.SOC_usable = io.real("SOC_usable", "output", [""], "1", "State of charge within the limits: 0 at "
                                  "SOC_min, 1 at SOC_max")
        self.mass = io.real("mass", "output", [""], "kg", "Battery mass [kg]: capacity / specific energy")

    def configure(self):
        v = self.io.value
        check_finite(self.io)
        self.battery = power.Battery(float(v("capacity")[0]) * power.WH, float(v("eta_charge")[0]),
                               float(v("eta_discharge")[0]), float(v("SOC_min")[0]), float(v("SOC_max")[0]),
                               float(v("SOC_init")[0]), float(v("specific_energy")[0]))

    def initialize(self):
        self.battery.reset()
        self.P_taken[0] = 0.0
        self._publish()

    def _publish(self):
        b = self.battery
        self.E[0], self.SOC[0], self.SOC_usable[0], self.mass[0] = b.energy, b.soc, b.usable, b.mass

    def advance(self, current_time, step_size):
        try:
            self.P_taken[0] = self.battery.take(float(self.command[0]), step_size)
        except ValueError as exc:
            raise ValueError(f"{self.MODEL}: at t = {current_time:.9g} s: {exc}") from None
        self._publish()
