"""FMI 2.0 co-simulation adapter of ehsfmu.control.HOSMC (equations in that module).

At the end of initialization and of every doStep the inputs are sampled and Vin is
computed; doStep first integrates the observer over the step with the previous sample.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.control import HOSMC
from ehsfmu.fmu_adapter import FmuVariables
from ehsfmu.parameters import ControllerParameters

INPUTS = (("F_meas", "N", "measured force"), ("F_ref", "N", "desired force"),
          ("dF_ref", "N/s", "first derivative of the desired force"),
          ("d2F_ref", "N/s2", "second derivative of the desired force"),
          ("d3F_ref", "N/s3", "third derivative of the desired force"))
OUTPUTS = (("Vin", "V", "valve voltage"), ("xhat1", "N", "estimate of F"),
           ("xhat2", "N/s", "estimate of dF/dt"), ("xhat3", "N", "estimate of P1*A1 - P2*A2"),
           ("s", "N/s2", "estimated sliding surface, eq. (13)"))


class HOSMCController(Fmi2Slave):
    description = "High-gain observer (8) and sliding-mode force law (22)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.variables = FmuVariables(self)
        for name, unit, description in INPUTS:
            self.variables.signal(name, "input", unit, description)
        for name, unit, description in OUTPUTS:
            self.variables.signal(name, "output", unit, description)
        self.variables.parameters(ControllerParameters())
        self.variables.install_accessors()
        self.model = None

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.variables.time = start_time

    def exit_initialization_mode(self):
        try:
            self.model = HOSMC(self.variables.build(ControllerParameters))
            self._control()
        except (ValueError, ArithmeticError) as error:
            self.model = None
            self.variables.fail(error)

    def do_step(self, current_time, step_size):
        if self.model is None:
            return self.variables.refuse_step()
        if not self.variables.begin_step(current_time, step_size):
            return False
        try:
            self.model.advance(step_size)
            self._control()
        except Exception as error:  # no exception may reach pythonfmu (see ehsfmu.fmu_adapter)
            self.variables.fail(error)
            return False
        self.variables.end_step(current_time, step_size)
        return True

    def _control(self):
        model = self.model
        self.Vin = model.sample(self.F_meas, (self.F_ref, self.dF_ref, self.d2F_ref, self.d3F_ref))
        self.xhat1, self.xhat2, self.xhat3 = model.state_estimate()
        self.s = model.s
