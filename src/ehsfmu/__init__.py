"""ehsfmu: force control of a single-rod electrohydraulic servo actuator as FMI co-simulation components.

Subpackages, from the bottom up (imports only go downward):

``models``
    Pure physics and control laws with their parameter sets and FMU interfaces
    (standard library and numpy only); they travel inside the pythonfmu FMUs.
``fmi``
    pythonfmu adapter helpers, the builds of the FMU editions, native code.
``cosim``
    SSP packages and the co-simulation masters; knows no model.
``studies``
    Continuous-time truth, scenarios, metrics, comparisons, figures, convergence, sweeps.

The CLI (:mod:`ehsfmu.cli`) and the build of every edition (:mod:`ehsfmu.build`) sit
on top. The entry points users call are importable from here; they load on first use,
so that ``import ehsfmu.models`` (inside an FMU) pulls in nothing else.
"""
__version__ = "0.1.0"

_ENTRY_POINTS = {
    "CoSimulation": "ehsfmu.cosim.master", "CoSimulationError": "ehsfmu.cosim.master",
    "ParameterError": "ehsfmu.cosim.master", "simulate_ssp": "ehsfmu.cosim.master",
    "write_csv": "ehsfmu.cosim.master", "read_ssp": "ehsfmu.cosim.ssp", "SspError": "ehsfmu.cosim.ssp",
    "build_all": "ehsfmu.build", "tracking_metrics": "ehsfmu.studies.metrics",
    "simulate_closed_loop": "ehsfmu.studies.continuous", "PreparedSystem": "ehsfmu.cosim.prepared",
}

__all__ = ["__version__", *_ENTRY_POINTS]


def __getattr__(name):
    if name in _ENTRY_POINTS:
        import importlib

        return getattr(importlib.import_module(_ENTRY_POINTS[name]), name)
    raise AttributeError(f"module 'ehsfmu' has no attribute {name!r}")
