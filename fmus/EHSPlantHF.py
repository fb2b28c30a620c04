"""FMI 2.0 co-simulation adapter of ehsfmu.models.plant_hf.PlantHF (equations in that module).

Variables: ``INTERFACES["EHSPlantHF"]`` of ehsfmu.models.interfaces.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.fmi.adapter import SteppedPlant, release_shipped_package
from ehsfmu.models.interfaces import INTERFACES
from ehsfmu.models.plant_hf import PlantHF

INTERFACE = INTERFACES["EHSPlantHF"]


class EHSPlantHF(Fmi2Slave):
    description = INTERFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.plant = SteppedPlant(self, INTERFACE, PlantHF)
        self.variables = self.plant.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.plant.setup(start_time)

    def enter_initialization_mode(self):
        self.plant.enter_initialization()

    def exit_initialization_mode(self):
        self.plant.initialize()

    def do_step(self, current_time, step_size):
        return self.plant.step(current_time, step_size)


release_shipped_package(__file__)  # the next pythonfmu FMU of this process imports its own copy
