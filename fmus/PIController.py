"""FMI 2.0 co-simulation adapter of ehsfmu.models.pi_control.PIForceController (equations in that module).

Same interface as HOSMCController; the reference's derivatives are accepted and unused.
At the end of initialization and of every doStep the inputs are sampled and Vin is
computed; doStep first advances the model over the step with the previous sample.
Variables: ``INTERFACES["PIController"]`` of ehsfmu.models.interfaces.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.fmi.adapter import SampledController, release_shipped_package
from ehsfmu.models.pi_control import PIForceController
from ehsfmu.models.interfaces import INTERFACES

INTERFACE = INTERFACES["PIController"]


def _diagnostics(model):
    return (model.error, model.integral)


class PIController(Fmi2Slave):
    description = INTERFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.controller = SampledController(self, INTERFACE, PIForceController, _diagnostics)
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
