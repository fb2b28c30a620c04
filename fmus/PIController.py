"""FMI 2.0 co-simulation adapter of ehsfmu.pi_control.PIForceController (equations in that module).

Same interface as HOSMCController; the reference's derivatives are accepted and unused.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.fmu_adapter import SampledController
from ehsfmu.parameters import PIParameters
from ehsfmu.pi_control import PIForceController

DIAGNOSTICS = (("e", "N", "sampled force error F_ref - F_meas"),
               ("integral", "V", "state of the integrator"))


def _diagnostics(model):
    return (model.error, model.integral)


class PIController(Fmi2Slave):
    description = "Industrial PI force loop with output limit and anti-windup"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.controller = SampledController(self, PIParameters, PIForceController, DIAGNOSTICS, _diagnostics)
        self.variables = self.controller.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.controller.setup(start_time)

    def exit_initialization_mode(self):
        self.controller.initialize()

    def do_step(self, current_time, step_size):
        return self.controller.step(current_time, step_size)
