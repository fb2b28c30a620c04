"""FMI 2.0 co-simulation adapter of ehsfmu.plant.Plant (equations in that module)."""
from pythonfmu import Fmi2Slave

from ehsfmu.fmu_adapter import SteppedPlant
from ehsfmu.parameters import PlantParameters
from ehsfmu.plant import Plant

OUTPUTS = (("F", "N", "measured load force"), ("dF", "N/s", "force rate"),
           ("Fh", "N", "hydraulic force P1*A1 - P2*A2"), ("L", "m", "rod displacement"),
           ("v", "m/s", "rod velocity"), ("P1", "Pa", "head-side pressure"),
           ("P2", "Pa", "rod-side pressure"))


class EHSPlant(Fmi2Slave):
    description = "Single-rod electrohydraulic actuator with a spring load, eq. (1)-(4), (31)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.plant = SteppedPlant(self, PlantParameters, Plant, OUTPUTS)
        self.variables = self.plant.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.plant.setup(start_time)

    def exit_initialization_mode(self):
        self.plant.initialize()

    def do_step(self, current_time, step_size):
        return self.plant.step(current_time, step_size)
