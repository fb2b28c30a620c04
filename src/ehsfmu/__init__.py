"""ehsfmu: force control of a single-rod electrohydraulic servo actuator as FMI co-simulation components.

The pure models (``parameters``, ``plant``, ``observers``, ``control``, ``reference``)
need only the standard library and numpy; they travel inside the FMUs.
"""
__version__ = "0.1.0"
