"""FMI 2.0 co-simulation adapter of ehsfmu.control.HOSMC (equations in that module).

At the end of initialization and of every doStep the inputs are sampled and Vin is
computed; doStep first integrates the observer over the step with the previous sample.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.control import HOSMC
from ehsfmu.fmu_adapter import SampledController
from ehsfmu.parameters import ControllerParameters

DIAGNOSTICS = (("xhat1", "N", "estimate of F"), ("xhat2", "N/s", "estimate of dF/dt"),
               ("xhat3", "N", "estimate of P1*A1 - P2*A2"), ("s", "N/s2", "estimated sliding surface, eq. (13)"))


def _diagnostics(model):
    return (*model.state_estimate(), model.s)


class HOSMCController(Fmi2Slave):
    description = "High-gain observer (8) and sliding-mode force law (22)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.controller = SampledController(self, ControllerParameters, HOSMC, DIAGNOSTICS, _diagnostics)
        self.variables = self.controller.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.controller.setup(start_time)

    def exit_initialization_mode(self):
        self.controller.initialize()

    def do_step(self, current_time, step_size):
        return self.controller.step(current_time, step_size)
