"""FMI 2.0 co-simulation adapter of ehsfmu.plant_hf.PlantHF (equations in that module).

Same interface as EHSPlant (inputs Vin, d1, d2; outputs F, dF, Fh, L, v, P1, P2, with
absolute pressures here) plus the spool position xv.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.fmu_adapter import FmuVariables
from ehsfmu.parameters import PlantHFParameters
from ehsfmu.plant_hf import PlantHF

OUTPUTS = (("F", "N", "measured load force"), ("dF", "N/s", "force rate"),
           ("Fh", "N", "hydraulic force P1*A1 - P2*A2"), ("L", "m", "rod displacement"),
           ("v", "m/s", "rod velocity"), ("P1", "Pa", "head-side pressure (absolute)"),
           ("P2", "Pa", "rod-side pressure (absolute)"), ("xv", "1", "spool position, -1 .. 1"))


class EHSPlantHF(Fmi2Slave):
    description = ("Single-rod electrohydraulic actuator with servo-valve dynamics, orifice flows, supply "
                   "pressure, leakage, friction and end stops")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.variables = FmuVariables(self)
        self.variables.signal("Vin", "input", "V", "valve voltage")
        self.variables.signal("d1", "input", "N/s2", "mismatched disturbance on d2F/dt2, eq. (31)")
        self.variables.signal("d2", "input", "N/s", "matched disturbance on dFh/dt, eq. (31)")
        for name, unit, description in OUTPUTS:
            self.variables.signal(name, "output", unit, description)
        self.variables.parameters(PlantHFParameters())
        self.variables.install_accessors()
        self.model = None
        self.variables.install_state(self, ("model",))

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.variables.time = start_time

    def exit_initialization_mode(self):
        try:
            self.model = PlantHF(self.variables.build(PlantHFParameters))
        except ValueError as error:
            self.variables.fail(error)
            return
        self._publish()

    def do_step(self, current_time, step_size):
        if self.model is None:
            return self.variables.refuse_step()
        if not self.variables.begin_step(current_time, step_size):
            return False
        try:
            self.model.advance(step_size, self.Vin, self.d1, self.d2)
        except Exception as error:  # no exception may reach pythonfmu (see ehsfmu.fmu_adapter)
            self.variables.fail(error)
            return False
        self._publish()
        self.variables.end_step(current_time, step_size)
        return True

    def _publish(self):
        for name, value in self.model.outputs().items():
            setattr(self, name, value)
