"""The same SSP packages in an independent engine: libcosim (Open Simulation Platform), via libcosimpy.

libcosim reads the package itself: components, connections, the component-level
parameter bindings (the default scenario) and the ``osp:FixedStepAlgorithm`` step.
This module adds only what the project's master offers on top:

- another scenario: the package is copied with the SSD's binding sources moved from
  ``resources/<default>/`` to ``resources/<scenario>/`` (what :func:`ehsfmu.cosim.ssp.read_ssp`
  does when it reads), so libcosim applies that scenario's parameter sets;
- overrides ``component.variable=value``, as initial values;
- a result with the master's columns, recorded after every step (libcosim's time is
  an integer number of nanoseconds, so the grid is exact). The row at the start time is
  NaN: libcosim initialises the FMUs inside its first step, so nothing can be observed
  before it. Inputs are recorded as the step that ends at the row's time used them.

libcosimpy 0.0.6 aborts the whole process when an FMU returns fmi2Error from
``fmi2ExitInitializationMode`` (libcosim throws the error in a worker thread, where
nothing catches it), which is what these FMUs do for a bad parameter. So the system
is first initialized, and stepped once, in the project's master with the same
scenario and overrides: a bad parameter is then the master's one clear error.

libcosim's fixed-step algorithm steps all components from the outputs of the previous
communication point and then transfers them: it corresponds to the master's
``jacobi`` algorithm, not to its default Gauss-Seidel. libcosimpy is optional
(``pip install ehsfmu[libcosim]``).
"""
from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from .master import CoSimulation, CoSimulationError, ParameterError, parse_value
from .ssp import SspError, read_ssp

__all__ = ["simulate_ssp_libcosim", "libcosim_available"]

_TYPES = {0: "Real", 1: "Integer", 2: "String", 3: "Boolean"}


def libcosim_available() -> bool:
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        return False
    return True


def _with_scenario(ssp: Path, default: str | None, scenario: str | None, workdir: Path) -> Path:
    if scenario is None or scenario == default:
        return ssp
    target = workdir / ssp.name
    with zipfile.ZipFile(ssp) as source, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as out:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                data = data.replace(f'source="resources/{default}/'.encode(), f'source="resources/{scenario}/'.encode())
            out.writestr(item, data)
    return target


def simulate_ssp_libcosim(ssp, scenario: str | None = None, parameters: dict | None = None,
                          step: float | None = None, stop: float | None = None) -> np.ndarray:
    """Co-simulate ``ssp`` in libcosim; same arguments and result layout as :func:`ehsfmu.cosim.master.simulate_ssp`.

    Raises
    ------
    SspError, ParameterError, CoSimulationError
        As the master does; ``ImportError`` with the install command if libcosimpy is missing.
    """
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy._internal import get_last_error_message
    except ImportError:
        raise ImportError("the libcosim engine needs libcosimpy: pip install 'ehsfmu[libcosim]'") from None

    system = read_ssp(ssp, scenario)
    bound = {name for c in system.components for name in c.parameters}
    default = None if not bound else read_ssp(ssp).scenario
    h = step if step is not None else (system.step_size or 1e-4)
    t_end = stop if stop is not None else (system.stop_time or 10.0)
    step_ns = int(round(h * 1e9))
    if step_ns <= 0 or abs(step_ns * 1e-9 - h) > 1e-15 * max(1.0, h):
        raise ValueError(f"step = {h!r} is invalid for libcosim: a positive whole number of nanoseconds")
    n_steps = int(round((t_end - system.start_time) / h))
    if n_steps < 1:
        raise ValueError(f"stop = {t_end!r} is invalid: must be after the start time {system.start_time!r}")

    with CoSimulation(ssp, scenario, parameters) as check:  # see the module docstring
        check.run(step=h, stop=system.start_time + h)

    log_output_level(CosimLogLevel.ERROR)
    workdir = Path(tempfile.mkdtemp(prefix="ehsfmu_libcosim_"))
    try:
        package = _with_scenario(Path(ssp), default, system.scenario if scenario else None, workdir)
        try:
            execution = CosimExecution.from_ssp_file(str(package), step_size=step_ns)
        except AssertionError:
            raise SspError(f"{Path(ssp).name}: libcosim cannot load the package: {get_last_error_message()}") from None
        index = {info.name.decode(): info.index for info in execution.slave_infos()}
        variables = {name: {v.name.decode(): v for v in execution.slave_variables(i)} for name, i in index.items()}

        for key, value in (parameters or {}).items():
            component, _, name = key.partition(".")
            variable = variables.get(component, {}).get(name)
            if variable is None:
                raise ParameterError(f"parameter {key!r}: no such component or variable in {Path(ssp).name}")
            kind = _TYPES.get(variable.type, "Real")
            parsed = parse_value(kind, value, key)
            setter = {"Real": execution.real_initial_value, "Integer": execution.integer_initial_value,
                      "Boolean": execution.boolean_initial_value}[kind]
            setter(index[component], variable.reference, parsed)

        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
        columns = [(c.name, n) for c in system.components for kind in ("input", "output")
                   for n in c.connector_names(kind)]
        by_component = {}
        for j, (component, name) in enumerate(columns, start=1):
            by_component.setdefault(component, ([], []))
            by_component[component][0].append(j)
            by_component[component][1].append(variables[component][name].reference)
        dtype = [("time", "f8")] + [(f"{c}.{n}", "f8") for c, n in columns]
        result = np.zeros(n_steps + 1, dtype=dtype)
        plain = result.view(np.float64).reshape(n_steps + 1, len(dtype))
        plain[:, 0] = system.start_time + np.arange(n_steps + 1) * h
        # libcosim initialises inside its first step: nothing is observable at the start time.
        plain[0, 1:] = np.nan
        for k in range(1, n_steps + 1):
            if not execution.step():
                error = CoSimulationError(f"libcosim failed at t = {plain[k - 1, 0]:.6g} s: "
                                          f"{get_last_error_message()}", time=float(plain[k - 1, 0]))
                error.result = result[:k].copy()
                raise error
            for component, (positions, references) in by_component.items():
                plain[k, positions] = observer.last_real_values(index[component], references)
        return result
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
