"""The tuning page (``ehsfmu app``): tune a loaded closed loop in the browser, see it redrawn, export it.

Top layer beside the command line: it uses :mod:`ehsfmu.cosim` (loaded systems, packages),
:mod:`ehsfmu.studies` (metrics, worker pool, continuous truth) and :mod:`ehsfmu.models`
(parameter ranges); only the CLI imports it. Needs the ``[app]`` extra (Dash, Plotly).
"""
