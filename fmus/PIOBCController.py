"""FMI 2.0 co-simulation adapter of ehsfmu.backstepping.PIOBC (equations in that module).

A reconstruction of the paper's baseline (its reference [26]), not the original design.
Same interface as HOSMCController: it can replace it in an SSP by changing the component.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.backstepping import PIOBC
from ehsfmu.fmu_adapter import SampledController
from ehsfmu.parameters import PIOBCParameters

DIAGNOSTICS = (("xhat1", "N", "estimate of F"), ("xhat2", "N/s", "estimate of dF/dt"),
               ("xhat3", "N", "estimate of P1*A1 - P2*A2"),
               ("sigma", "N.s", "integral of the output error y - xhat1"))


def _diagnostics(model):
    return (*model.state_estimate(), model.integral)


class PIOBCController(Fmi2Slave):
    description = "PI observer and backstepping force law (reconstruction of the paper's baseline [26])"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.controller = SampledController(self, PIOBCParameters, PIOBC, DIAGNOSTICS, _diagnostics)
        self.variables = self.controller.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.controller.setup(start_time)

    def exit_initialization_mode(self):
        self.controller.initialize()

    def do_step(self, current_time, step_size):
        return self.controller.step(current_time, step_size)
