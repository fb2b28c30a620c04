"""FMI 2.0 co-simulation adapter of ehsfmu.plant_hf.PlantHF (equations in that module).

Same interface as EHSPlant (inputs Vin, d1, d2; outputs F, dF, Fh, L, v, P1, P2, with
absolute pressures here) plus the spool position xv.
"""
from pythonfmu import Fmi2Slave

from ehsfmu.fmu_adapter import SteppedPlant
from ehsfmu.parameters import PlantHFParameters
from ehsfmu.plant_hf import PlantHF

OUTPUTS = (("F", "N", "measured load force"), ("dF", "N/s", "force rate"),
           ("Fh", "N", "hydraulic force P1*A1 - P2*A2"), ("L", "m", "rod displacement"),
           ("v", "m/s", "rod velocity"), ("P1", "Pa", "head-side pressure (absolute)"),
           ("P2", "Pa", "rod-side pressure (absolute)"), ("xv", "1", "spool position, -1 .. 1"))


class EHSPlantHF(Fmi2Slave):
    description = ("Single-rod electrohydraulic actuator with servo-valve dynamics, orifice flows, supply "
                   "pressure, leakage, friction and end stops")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.plant = SteppedPlant(self, PlantHFParameters, PlantHF, OUTPUTS)
        self.variables = self.plant.variables

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.plant.setup(start_time)

    def exit_initialization_mode(self):
        self.plant.initialize()

    def do_step(self, current_time, step_size):
        return self.plant.step(current_time, step_size)
