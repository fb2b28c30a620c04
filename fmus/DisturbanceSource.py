"""FMI 2.0 co-simulation adapter of ehsfmu.disturbance (equations in that module)."""
from pythonfmu import Fmi2Slave

from ehsfmu.disturbance import disturbance_signal
from ehsfmu.fmu_adapter import TimeSignal
from ehsfmu.parameters import DisturbanceParameters

OUTPUTS = (("d1", "N/s2", "mismatched disturbance on d2F/dt2, eq. (31)"),
           ("d2", "N/s", "matched disturbance on dFh/dt, eq. (31)"))


class DisturbanceSource(Fmi2Slave):
    description = "Disturbances d1 = A1 cos(omega t), d2 = A2 cos(omega t) of eq. (31)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.source = TimeSignal(self, DisturbanceParameters, OUTPUTS, disturbance_signal)
        self.variables = self.source.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.source.setup(start_time)

    def exit_initialization_mode(self):
        self.source.initialize()

    def do_step(self, current_time, step_size):
        return self.source.step(current_time, step_size)
