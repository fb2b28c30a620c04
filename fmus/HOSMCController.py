"""FMI 2.0 co-simulation adapter of ehsfmu.models.control.HOSMC (equations in that module).

The paper's controller, or the sampled-data design (ehsfmu.models.sampled_control) with ``design = 1``.
At the end of initialization and of every doStep the inputs are sampled and Vin is
computed; doStep first advances the model over the step with the previous sample.
Variables: ``INTERFACES["HOSMCController"]`` of ehsfmu.models.interfaces.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.fmi.adapter import SampledController, release_shipped_package
from ehsfmu.models.sampled_control import controller_model, controller_step_warning
from ehsfmu.models.interfaces import INTERFACES

INTERFACE = INTERFACES["HOSMCController"]


def _diagnostics(model):
    return (*model.state_estimate(), model.s)


class HOSMCController(Fmi2Slave):
    description = INTERFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.controller = SampledController(self, INTERFACE, controller_model, _diagnostics, controller_step_warning)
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
