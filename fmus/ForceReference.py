"""FMI 2.0 co-simulation adapter of ehsfmu.reference (equations in that module)."""
from pythonfmu import Fmi2Slave

from ehsfmu.fmu_adapter import FmuVariables
from ehsfmu.parameters import ReferenceParameters
from ehsfmu.reference import reference_signal

OUTPUTS = (("F_ref", "N", "desired force"), ("dF_ref", "N/s", "its first derivative"),
           ("d2F_ref", "N/s2", "its second derivative"), ("d3F_ref", "N/s3", "its third derivative"))


class ForceReference(Fmi2Slave):
    description = "Desired force: sine or prefiltered step, with three analytic derivatives"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.variables = FmuVariables(self)
        for name, unit, description in OUTPUTS:
            self.variables.signal(name, "output", unit, description)
        self.variables.parameters(ReferenceParameters())
        self.variables.install_accessors()
        self.params = None
        self.start_time = 0.0

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.start_time = self.variables.time = start_time

    def exit_initialization_mode(self):
        try:
            self.params = self.variables.build(ReferenceParameters)
        except ValueError as error:
            self.variables.fail(error)
            return
        self._publish(self.start_time)

    def do_step(self, current_time, step_size):
        if self.params is None:
            return self.variables.refuse_step()
        if not self.variables.begin_step(current_time, step_size):
            return False
        self._publish(current_time + step_size)
        self.variables.end_step(current_time, step_size)
        return True

    def _publish(self, time):
        self.F_ref, self.dF_ref, self.d2F_ref, self.d3F_ref = reference_signal(time, self.params)
