"""FMI 2.0 co-simulation adapter of ehsfmu.reference (equations in that module)."""
from pythonfmu import Fmi2Slave

from ehsfmu.fmu_adapter import TimeSignal
from ehsfmu.parameters import ReferenceParameters
from ehsfmu.reference import reference_signal

OUTPUTS = (("F_ref", "N", "desired force"), ("dF_ref", "N/s", "its first derivative"),
           ("d2F_ref", "N/s2", "its second derivative"), ("d3F_ref", "N/s3", "its third derivative"))


class ForceReference(Fmi2Slave):
    description = "Desired force: sine or prefiltered step, with three analytic derivatives"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.source = TimeSignal(self, ReferenceParameters, OUTPUTS, reference_signal)
        self.variables = self.source.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.source.setup(start_time)

    def exit_initialization_mode(self):
        self.source.initialize()

    def do_step(self, current_time, step_size):
        return self.source.step(current_time, step_size)
