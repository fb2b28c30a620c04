"""FMI 2.0 co-simulation adapter of ehsfmu.models.disturbance (equations in that module).

Variables: ``INTERFACES["DisturbanceSource"]`` of ehsfmu.models.interfaces.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.fmi.adapter import TimeSignal, release_shipped_package
from ehsfmu.models.disturbance import disturbance_signal
from ehsfmu.models.interfaces import INTERFACES

INTERFACE = INTERFACES["DisturbanceSource"]


class DisturbanceSource(Fmi2Slave):
    description = INTERFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.source = TimeSignal(self, INTERFACE, disturbance_signal)
        self.variables = self.source.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.source.setup(start_time)

    def enter_initialization_mode(self):
        self.source.enter_initialization()

    def exit_initialization_mode(self):
        self.source.initialize()

    def do_step(self, current_time, step_size):
        return self.source.step(current_time, step_size)


release_shipped_package(__file__)  # the next pythonfmu FMU of this process imports its own copy
