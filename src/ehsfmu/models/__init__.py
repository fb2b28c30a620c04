"""The pure models: physics, observers, control laws, signals, the load cell and their parameter sets.

Standard library and numpy only: no FMI, scipy or matplotlib import. These modules are
the reference implementation of the paper's equations (each module's docstring states
them with the paper's equation numbers); they travel inside the pythonfmu FMUs, and the
native edition (:mod:`ehsfmu.fmi.native`) is tested against them.
"""
