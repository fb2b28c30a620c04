r"""A prepared system: an SSP package read, its FMUs extracted, loaded and instantiated once, run many times.

:class:`~ehsfmu.cosim.master.CoSimulation` reads the package, extracts the FMUs and
instantiates them for one run. A study, a tuning page or a Monte-Carlo draw runs the same
package hundreds of times with other parameters; :class:`PreparedSystem` pays the package
once and keeps the instances between runs:

- first run: the instances are created as by the master (fmi2Instantiate / fmi3InstantiateCoSimulation);
- every run ends with fmi2Terminate / fmi3Terminate; the next one starts with fmi2Reset /
  fmi3Reset (and FMI 2.0's setupExperiment), which puts every variable back to its start
  value, then applies the package's bindings, the scenario and the run's parameters, exactly
  as a fresh :class:`~ehsfmu.cosim.master.CoSimulation` does;
- a run that failed (an FMU error, an interrupt, anything raised) frees every instance: the
  next run instantiates anew, so an FMU left in an error state is never reused;
- the row buffer, the block of rows, the value references and the compiled loop's plan are
  built once per instantiation.

So a run gives the same rows, bit for bit, as ``CoSimulation(ssp, scenario, parameters).run(...)``
on the same grid (the time grid :math:`t_k = t_0 + k h` and the algorithms are the master's).
FMUs whose reset does not restore their state would break that: pythonfmu 0.7.0's binary
re-creates its Python slave on reset, which does (tested); any other FMU is taken at its word.

Parameters are checked before any FMU call: an unknown ``component.variable``, a value that is not
of the variable's FMI type (Real, Integer, Boolean, Enumeration) or outside a declared min/max
raises :class:`~ehsfmu.cosim.master.ParameterError`. A value that only the FMU can judge (the
native FMUs check their ranges when they leave initialization mode) raises
:class:`InitializationError`, which is both a ``ParameterError`` and a ``CoSimulationError``.

Threads: one system's runs are serialised by a lock (a run waits for the one in progress). For
runs in parallel, prepare one system per process (:mod:`ehsfmu.studies.pool` does): the
pythonfmu FMUs hold one Python interpreter per process, and the FMI 2.0 logger routes
messages by instance name within a process.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from .master import BLOCK_ROWS, CoSimulation, CoSimulationError, ParameterError, TimeGrid, parse_value
from .ssp import read_ssp

__all__ = ["PreparedSystem", "Tunable", "InitializationError"]

#: FMI type names of FMI 3.0 model descriptions, by the FMI 2.0 name :attr:`Tunable.type` uses.
_TYPE_NAMES = {"Float64": "Real", "Float32": "Real", "Int32": "Integer", "Int64": "Integer", "Real": "Real",
               "Integer": "Integer", "Boolean": "Boolean", "Enumeration": "Enumeration", "String": "String"}


class InitializationError(CoSimulationError, ParameterError):
    """An FMU refused the run's parameters while leaving initialization mode (before the first step)."""


@dataclass(frozen=True)
class Tunable:
    """A parameter or input of one component, as its model description declares it.

    ``type`` is ``Real``, ``Integer``, ``Boolean`` or ``Enumeration`` (FMI 3.0 names mapped);
    ``start``, ``min``, ``max`` are of that type, ``None`` where the description has none;
    ``value`` is what a run uses unless told otherwise (the package's or scenario's binding, else ``start``).
    """

    component: str
    name: str
    type: str
    causality: str
    unit: str | None
    description: str | None
    start: object
    min: object
    max: object
    value: object

    @property
    def key(self) -> str:
        """``component.name``, as runs take it in ``parameters``."""
        return f"{self.component}.{self.name}"


def _typed(kind: str, text, label: str):
    if text is None or text == "":
        return None
    try:
        return parse_value(kind, text, label) if kind in ("Real", "Integer", "Boolean", "Enumeration") else text
    except ParameterError:
        return text


class _Shared:
    """What the views of one package share: the instances, the buffers, the compiled plans and the lock."""

    def __init__(self, width: int):
        self.lock = threading.RLock()
        self.instances: dict | None = None
        self.row = np.zeros(width)
        self.block = np.empty((BLOCK_ROWS, width))
        self.loops: dict = {}
        self.views: dict = {}
        self.closed = False


class PreparedSystem(CoSimulation):
    """An SSP package ready for many runs; see the module docstring.

    Parameters
    ----------
    ssp : path
        The ``.ssp`` package.
    scenario : str, optional
        Name of a scenario of the package (default: the SSD's bindings). Other scenarios of the
        same package: :meth:`scenario`.

    Examples
    --------
    >>> with PreparedSystem("ssp/native/EHSForceControl.ssp", "fig3") as system:  # doctest: +SKIP
    ...     for eps in (0.02, 0.01, 0.005):
    ...         result = system.run(parameters={"controller.eps": eps}, stop=5.0)
    """

    def __init__(self, ssp, scenario: str | None = None, *, _parent: "PreparedSystem | None" = None):
        if _parent is None:
            super().__init__(ssp, scenario)
            self._shared = _Shared(len(self.columns) + 1)
            self._owner = True
        else:
            self.system = read_ssp(_parent.system.path, scenario)
            self.parameters = {}
            self._workdir = _parent._workdir
            self._model_descriptions = _parent._model_descriptions
            self._check_connections()
            self._assignments = self._scenario_assignments()
            self._shared = _parent._shared
            self._owner = False
        self._scenario_values = self._assignments
        self._tunables = self._read_tunables()
        self._phase = "instantiation"

    # ---- what the package offers ----------------------------------------------------------

    def _read_tunables(self) -> list[Tunable]:
        tunables = []
        for component in self.system.components:
            bound = self._scenario_values[component.name]
            for variable in self._model_descriptions[component.name][2].values():
                if variable.causality not in ("parameter", "input"):
                    continue
                kind = _TYPE_NAMES.get(str(variable.type), str(variable.type))
                label = f"{component.name}.{variable.name}"
                start = _typed(kind, variable.start, label)
                tunables.append(Tunable(
                    component.name, variable.name, kind, str(variable.causality), _unit(variable),
                    variable.description, start, _typed(kind, variable.min, label), _typed(kind, variable.max, label),
                    bound[variable.name][1] if variable.name in bound else start))
        return tunables

    @property
    def columns(self) -> list[str]:
        """Recorded columns, as :attr:`CoSimulation.columns` (the same for every scenario of the package)."""
        if getattr(self, "_columns", None) is None:
            self._columns = CoSimulation.columns.fget(self)
        return self._columns

    @property
    def lock(self) -> threading.RLock:
        """The lock that serialises the runs of this package's views (re-entrant: a holder may run)."""
        return self._shared.lock

    @property
    def tunables(self) -> list[Tunable]:
        """Every parameter and input of every component, in SSD and model-description order."""
        return list(self._tunables)

    def scenario(self, name: str | None) -> "PreparedSystem":
        """The same package with scenario ``name``: the FMUs and instances are shared, nothing is re-extracted."""
        if name == self.system.scenario:
            return self
        views = self._shared.views
        if name not in views:
            views[name] = PreparedSystem(self.system.path, name, _parent=self)
        return views[name]

    # ---- runs ------------------------------------------------------------------------------

    def _with(self, parameters) -> dict:
        """The assignments of a run: the scenario's, then ``parameters``, every one checked."""
        assignments = {component: dict(values) for component, values in self._scenario_values.items()}
        self._override(assignments, dict(parameters or {}))
        for component, values in assignments.items():
            for name, (variable, value) in values.items():
                _check_declared_range(f"{component}.{name}", variable, value)
        return assignments

    def check(self, parameters: dict) -> dict:
        """``{"component.variable": value}`` with each value of its variable's FMI type, as a run would use it.

        Raises ParameterError (one line) for an unknown name, a value not of the variable's type or
        outside a declared range; touches no FMU.
        """
        assignments = self._with(parameters)
        typed = {}
        for key in parameters:
            component, name = key.split(".", 1)
            typed[key] = assignments[component][name][1]
        return typed

    def run(self, parameters: dict | None = None, step: float | None = None, stop: float | None = None,
            output_interval: float | None = None, sinks=(), progress=None, algorithm: str = "gauss-seidel",
            start: float | None = None) -> np.ndarray:
        """One run with ``parameters`` (``{"component.variable": value}``); as :meth:`CoSimulation.run`.

        Raises
        ------
        ParameterError
            Before any FMU call, for an unknown name, a value of the wrong type or outside a declared range;
            :class:`InitializationError` when an FMU refuses a value at initialization.
        CoSimulationError
            If an FMU fails; its ``result`` holds the rows up to the failure.
        """
        with self._shared.lock:
            self._assignments = self._with(parameters)
            return self._guarded(CoSimulation.run, self, step=step, stop=stop, algorithm=algorithm, start=start,
                                 output_interval=output_interval, sinks=sinks, progress=progress)

    def stream(self, path, parameters: dict | None = None, step: float | None = None, stop: float | None = None,
               output_interval: float | None = None, sinks=(), progress=None, algorithm: str = "gauss-seidel",
               start: float | None = None):
        """One run written to ``path`` as it goes (CSV, or Parquet); as :meth:`CoSimulation.stream`."""
        with self._shared.lock:
            self._assignments = self._with(parameters)
            return self._guarded(CoSimulation.stream, self, path, step=step, stop=stop, algorithm=algorithm,
                                 start=start, output_interval=output_interval, sinks=sinks, progress=progress)

    def _guarded(self, method, *args, **kwargs):
        if self._shared.closed:
            raise ValueError(f"{self.system.path.name}: the prepared system is closed")
        self._phase = "instantiation"
        try:
            return method(*args, **kwargs)
        except InitializationError:
            raise
        except CoSimulationError as error:
            if self._phase != "initialization":
                raise
            refused = InitializationError(str(error), error.component, error.time, error.result)
            refused.rows_written = getattr(error, "rows_written", 0)
            raise refused from None
        finally:
            self._assignments = self._scenario_values

    # ---- the master's phases, with instances kept --------------------------------------------

    def _buffers(self, grid: TimeGrid):
        shared = self._shared
        shared.row[:] = 0.0
        return shared.row, shared.block[:min(BLOCK_ROWS, grid.n + 1)]

    def _instantiate(self, row: np.ndarray, grid: TimeGrid) -> dict:
        shared = self._shared
        self._column_of = {name: j for j, name in enumerate(self.columns, start=1)}
        if shared.instances is not None:
            try:
                for instance in shared.instances.values():
                    instance.reset(grid.t0, grid.stop)
                return shared.instances
            except Exception:
                self._free_instances()
        shared.instances, shared.loops = {}, {}
        return super()._instantiate(row, grid, shared.instances)

    def _initialize(self, instances, order, row, grid):
        self._phase = "initialization"
        plans = super()._initialize(instances, order, row, grid)
        self._phase = "stepping"
        return plans

    def _compiled_loop(self, plans, gauss_seidel: bool, row, block):
        loops = self._shared.loops
        key = (gauss_seidel, len(block), self.compiled)
        if key not in loops:
            loops[key] = super()._compiled_loop(plans, gauss_seidel, row, block)
        return loops[key]

    def _finish(self, instances: dict, sinks, completed: bool = True) -> None:
        try:
            if completed:
                try:
                    for instance in self._shared.instances.values():
                        instance.terminate()
                except Exception:
                    self._free_instances()
            else:
                self._free_instances()
        finally:
            for sink in sinks:
                sink.close()

    def _free_instances(self) -> None:
        shared = self._shared
        for instance in (shared.instances or {}).values():
            if instance.fmu is not None and getattr(instance.fmu, "component", None):
                instance.terminate_and_free()
        shared.instances, shared.loops = None, {}

    def close(self) -> None:
        """Free the instances and remove the extracted package (the views of :meth:`scenario` with it)."""
        if not self._owner:
            return
        with self._shared.lock:
            if not self._shared.closed:
                self._free_instances()
                self._shared.closed = True
                super().close()


def _unit(variable):
    unit = getattr(variable, "unit", None)
    if unit is None and getattr(variable, "declaredType", None) is not None:
        unit = getattr(variable.declaredType, "unit", None)
    return unit


def _check_declared_range(label: str, variable, value) -> None:
    """ParameterError if ``value`` lies outside the variable's declared min/max (Real, Integer)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    kind = _TYPE_NAMES.get(str(variable.type), str(variable.type))
    low, high = (_typed(kind, variable.min, label), _typed(kind, variable.max, label))
    if isinstance(value, float) and math.isnan(value):
        raise ParameterError(f"{label} = nan is invalid")
    if (isinstance(low, (int, float)) and value < low) or (isinstance(high, (int, float)) and value > high):
        raise ParameterError(f"{label} = {value!r} is invalid: allowed range [{low}, {high}]")
