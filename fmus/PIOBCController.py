"""FMI 2.0 co-simulation adapter of ehsfmu.models.backstepping.PIOBC (equations in that module).

A reconstruction of the paper's baseline (its reference [26]), not the original design;
same interface as HOSMCController: it can replace it in an SSP by changing the component.
At the end of initialization and of every doStep the inputs are sampled and Vin is
computed; doStep first advances the model over the step with the previous sample.
Variables: ``INTERFACES["PIOBCController"]`` of ehsfmu.models.interfaces.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.fmi.adapter import SampledController, release_shipped_package
from ehsfmu.models.backstepping import PIOBC
from ehsfmu.models.interfaces import INTERFACES

INTERFACE = INTERFACES["PIOBCController"]


def _diagnostics(model):
    return (*model.state_estimate(), model.integral)


class PIOBCController(Fmi2Slave):
    description = INTERFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.controller = SampledController(self, INTERFACE, PIOBC, _diagnostics)
        self.variables = self.controller.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.controller.setup(start_time)

    def enter_initialization_mode(self):
        self.controller.enter_initialization()

    def exit_initialization_mode(self):
        self.controller.initialize()

    def do_step(self, current_time, step_size):
        return self.controller.step(current_time, step_size)


release_shipped_package(__file__)  # the next pythonfmu FMU of this process imports its own copy
