"""FMI 2.0 co-simulation adapter of ehsfmu.models.sensor.LoadCell (equations in that module).

At the end of initialization and of every doStep the input F is sampled and the reading
F_meas published; doStep first tells the model the step that ends at that sample.
Variables: ``INTERFACES["LoadCell"]`` of ehsfmu.models.interfaces.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.fmi.adapter import SampledSensor, release_shipped_package
from ehsfmu.models.interfaces import INTERFACES
from ehsfmu.models.sensor import LoadCell as LoadCellModel

INTERFACE = INTERFACES["LoadCell"]


class LoadCell(Fmi2Slave):
    description = INTERFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.sensor = SampledSensor(self, INTERFACE, LoadCellModel)
        self.variables = self.sensor.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.sensor.setup(start_time)

    def enter_initialization_mode(self):
        self.sensor.enter_initialization()

    def exit_initialization_mode(self):
        self.sensor.initialize()

    def do_step(self, current_time, step_size):
        return self.sensor.step(current_time, step_size)


release_shipped_package(__file__)  # the next pythonfmu FMU of this process imports its own copy
