"""FMI 2.0 co-simulation adapter of ehsfmu.disturbance (equations in that module)."""
from pythonfmu import Fmi2Slave

from ehsfmu.disturbance import disturbance_signal
from ehsfmu.fmu_adapter import FmuVariables
from ehsfmu.parameters import DisturbanceParameters

OUTPUTS = (("d1", "N/s2", "mismatched disturbance on d2F/dt2, eq. (31)"),
           ("d2", "N/s", "matched disturbance on dFh/dt, eq. (31)"))


class DisturbanceSource(Fmi2Slave):
    description = "Disturbances d1 = A1 cos(omega t), d2 = A2 cos(omega t) of eq. (31)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.variables = FmuVariables(self)
        for name, unit, description in OUTPUTS:
            self.variables.signal(name, "output", unit, description)
        self.variables.parameters(DisturbanceParameters())
        self.variables.install_accessors()
        self.params = None
        self.start_time = 0.0

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.start_time = self.variables.time = start_time

    def exit_initialization_mode(self):
        try:
            self.params = self.variables.build(DisturbanceParameters)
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
        self.d1, self.d2 = disturbance_signal(time, self.params)
