r"""Fixed-step co-simulation master for SSP packages, on fmpy's FMI 2.0 and 3.0 co-simulation APIs.

The master knows no model: it reads the SSD (components, connections, parameter
bindings, default experiment), instantiates each component's FMU, applies the
parameters, and moves values along the connections. A run has four phases, one
method each: :meth:`CoSimulation._instantiate`, :meth:`CoSimulation._initialize`
(bindings, scenario, ``--set`` values, initialization mode in stepping order), the step
loop :meth:`CoSimulation._step_loop`, and :meth:`CoSimulation._finish`.

Time grid: :math:`t_k = t_0 + k\,h`, :math:`k = 0, \ldots, N` with
:math:`N = \mathrm{round}((t_{end} - t_0)/h)`; every FMU is stepped from :math:`t_k`
with step :math:`h`, and every connector is observed at every :math:`t_k`. The rows
go to sinks (:mod:`ehsfmu.cosim.results`) block by block, so a run's memory does not
grow with its length; :meth:`CoSimulation.run` keeps them in an array,
:meth:`CoSimulation.stream` writes them to a file, both optionally every
``output_interval`` only.

Algorithms (per communication step :math:`t_k \to t_{k+1}`):

``gauss-seidel`` (default)
    Components step one after the other; just before a component steps, its inputs
    are set from the newest outputs of their sources (those that already stepped give
    values at :math:`t_{k+1}`, the others at :math:`t_k`). The order is a topological
    order of the connections. Where connections form a loop, the loop is broken at a
    component whose outputs depend on none of its inputs: one none of whose outputs
    lists an input among its dependencies in the model description's
    ``InitialUnknowns`` (an output not listed there has ``initial="exact"`` and depends
    on nothing; a listed one without a ``dependencies`` attribute depends on every
    input). Such a component computes its outputs from its own state, so stepping it
    first loses nothing, while a component that samples its inputs (a sensor, a
    controller) wants them fresh. Among those, and if there is none among all
    components of the loop, the one with the fewest connected inputs steps first, ties
    broken by SSD order. With the project's systems this is reference, disturbance,
    plant, sensor, controller: the plant integrates over the step with the voltage held
    from :math:`t_k`, the sensor samples the force at :math:`t_{k+1}`, then the
    controller sees the reading and the reference at :math:`t_{k+1}`. (The rule of
    fewest connected inputs alone would step the sensor, with one input, first: a step
    of delay.)
``jacobi``
    All inputs are set from the outputs at :math:`t_k`, then all components step.
    Every connection then carries the value of the step before: the controller's
    reading at :math:`t_{k+1}` is the sensor's at :math:`t_k`, which sampled the plant's
    force of :math:`t_{k-1}`, so a sensor between plant and controller adds one step of
    delay to the loop.

Initialization is FMI's ordinary sequence: every component enters initialization mode
and gets its parameters, inputs are set from the outputs read in initialization mode in
stepping order, then every component leaves initialization mode.
"""
from __future__ import annotations

import math
import shutil
import tempfile
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import stepper
from .instances import create_instance, exit_process, extracted, fmus_loaded
from .results import ArraySink, Decimated, file_sink, write_csv
from .ssp import SspError, SystemDescription, read_ssp

__all__ = ["CoSimulationError", "ParameterError", "FmuWarning", "CoSimulation", "TimeGrid", "simulate_ssp", "write_csv",
           "gauss_seidel_order", "outputs_independent_of_inputs",
           "package_model_descriptions", "exit_process", "fmus_loaded", "MAX_STEPS", "MAX_ARRAY_BYTES"]

ALGORITHMS = ("gauss-seidel", "jacobi")
#: Rows handed to the sinks at a time: the master's memory for results, whatever the run's length.
BLOCK_ROWS = 4096
#: Most communication steps of one run (about a day of simulated time at 10 kHz).
MAX_STEPS = 10 ** 9
#: Largest result :meth:`CoSimulation.run` keeps in memory; longer runs use :meth:`CoSimulation.stream`.
MAX_ARRAY_BYTES = 4 * 2 ** 30

#: FMI 3.0 variable types by the SSP 1.0 connector type that carries them.
_SSP_TYPES = {"Float64": "Real", "Float32": "Real", "Int32": "Integer", "Real": "Real", "Integer": "Integer",
              "Boolean": "Boolean",
              "Enumeration": "Enumeration"}


class FmuWarning(UserWarning):
    """A message an FMU logged with status Warning (a run that goes on), named by its instance."""


class CoSimulationError(RuntimeError):
    """An FMU failed during the run; :attr:`result` holds the rows recorded up to the failure."""

    def __init__(self, message: str, component: str | None = None, time: float | None = None,
                 result: np.ndarray | None = None):
        super().__init__(message)
        self.component = component
        self.time = time
        self.result = result


class ParameterError(ValueError):
    """A parameter assignment names an unknown variable or has a value of the wrong type."""


def gauss_seidel_order(system: SystemDescription, descriptions: dict | None = None) -> list[str]:
    """Stepping order of the components for Gauss-Seidel (see module docstring).

    ``descriptions`` maps component names to their fmpy model descriptions; by default they
    are read from the package (``system.path``).
    """
    names = [c.name for c in system.components]
    if descriptions is None:
        descriptions = package_model_descriptions(system)
    state_driven = {n for n in names if outputs_independent_of_inputs(descriptions[n])}
    feeders = {n: set() for n in names}
    connected_inputs = {n: 0 for n in names}
    for c in system.connections:
        if c.start_element != c.end_element:
            feeders[c.end_element].add(c.start_element)
        connected_inputs[c.end_element] += 1
    order: list[str] = []
    remaining = list(names)
    while remaining:
        ready = [n for n in remaining if feeders[n] <= set(order)]
        if not ready:  # a loop: break it at a component driven by its state, else by the fewest inputs
            candidates = [n for n in remaining if n in state_driven] or remaining
            ready = [min(candidates, key=lambda n: (connected_inputs[n], names.index(n)))]
        order.append(ready[0])
        remaining.remove(ready[0])
    return order


def outputs_independent_of_inputs(description) -> bool:
    """Whether no output of an FMU depends on an input in its model description's ``InitialUnknowns``.

    An output not listed there is ``initial="exact"`` (it depends on nothing); a listed one
    without ``dependencies`` depends on every known, inputs included (FMI 2.0 section 2.2.8,
    FMI 3.0 section 2.4.8).
    """
    inputs = {v.name for v in description.modelVariables if v.causality == "input"}
    for unknown in description.initialUnknowns:
        if unknown.variable.causality != "output":
            continue
        if unknown.dependencies is None:
            if inputs:
                return False
        elif any(v.name in inputs for v in unknown.dependencies):
            return False
    return True


def package_model_descriptions(system: SystemDescription) -> dict:
    """The fmpy model description of every component's FMU, read from the package ``system.path``."""
    import io

    from fmpy import read_model_description

    with zipfile.ZipFile(system.path) as archive:
        return {c.name: read_model_description(io.BytesIO(archive.read(c.source))) for c in system.components}


def _ssp_type(variable) -> str:
    return _SSP_TYPES.get(variable.type, variable.type)


def _raise_status(what, status):
    raise RuntimeError(f"{what} returned status {status}")


def _parse_boolean(text: str) -> bool:
    lowered = str(text).strip().lower()
    if lowered in ("1", "true"):
        return True
    if lowered in ("0", "false"):
        return False
    raise ValueError(text)


_PARSERS = {"Real": float, "Integer": int, "Boolean": _parse_boolean, "Enumeration": int}


def _exact_value(kind: str, value, label: str):
    """A number given for a variable of FMI type ``kind``: Integer and Enumeration take whole numbers,
    Boolean true/false or 0/1, Real any number; anything else is a ParameterError."""
    if kind == "Real":
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif kind == "Boolean":
        if isinstance(value, bool) or (isinstance(value, (int, float)) and value in (0, 1)):
            return bool(value)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        if isinstance(value, int) or (math.isfinite(value) and value == int(value)):
            return int(value)
    elif isinstance(value, bool):
        return int(value)
    raise ParameterError(f"{label} = {value!r} is not a valid {kind}")


def parse_value(kind: str, value, label: str):
    """``value`` (text, or a Python number) as a value of the FMI type ``kind``; ParameterError if it is not one.

    ``kind`` is the model description's type (FMI 3.0 names map to FMI 2.0 ones): Real, Integer,
    Boolean (``true``/``false``/``1``/``0``) or Enumeration (an item's number).
    """
    kind = _SSP_TYPES.get(kind, kind)
    if kind not in _PARSERS:
        raise ParameterError(f"{label}: unsupported type {kind}")
    if not isinstance(value, str):
        if hasattr(value, "item"):  # a numpy scalar
            value = value.item()
        return _exact_value(kind, value, label)
    try:
        return _PARSERS[kind](value.strip())
    except ValueError:
        raise ParameterError(f"{label} = {value!r} is not a valid {kind}") from None


class _DeferredInterrupt:
    """Ctrl-C during a run takes effect between two blocks of rows, after the sinks took the block.

    So a file streamed by a run that is interrupted ends with the last complete block, and the
    sinks' counts are exact. Only in the main thread, and only over Python's default handler.
    """

    def __init__(self):
        self.pending, self._previous = False, None

    def _handler(self, signum, frame):
        self.pending = True

    def defer(self) -> None:
        import signal
        import threading

        self.pending = False
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._previous = signal.signal(signal.SIGINT, self._handler)

    def check(self) -> None:
        if self.pending:
            self.pending = False
            raise KeyboardInterrupt

    def restore(self) -> None:
        if self._previous is not None:
            import signal

            signal.signal(signal.SIGINT, self._previous)
            self._previous = None
        self.check()


_interrupted = _DeferredInterrupt()


@dataclass(frozen=True)
class TimeGrid:
    r"""The communication points :math:`t_k = t_0 + k h`, :math:`k = 0..n`, and the recorded ones.

    ``every``: record :math:`t_k` for :math:`k` a multiple of ``every`` (``output_interval / h``).
    """

    t0: float
    h: float
    n: int
    every: int = 1

    @property
    def stop(self) -> float:
        return self.t0 + self.n * self.h

    @property
    def recorded(self) -> int:
        """Number of recorded rows."""
        return self.n // self.every + 1

    @classmethod
    def of(cls, t0: float, h: float, t_end: float, output_interval: float | None = None) -> "TimeGrid":
        """Check and build a grid; ``ValueError`` naming the bad value and its allowed range."""
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"step = {h!r} is invalid: allowed range > 0, finite")
        if not (math.isfinite(t_end) and t_end > t0):
            raise ValueError(f"stop = {t_end!r} is invalid: must be finite and > start time {t0!r}")
        steps = (t_end - t0) / h
        if steps > MAX_STEPS:
            raise ValueError(f"stop - start = {t_end - t0:g} s at step {h:g} s is {steps:.3g} steps: allowed at "
                             f"most {MAX_STEPS:.0e} steps per run")
        n = int(round(steps))
        if n < 1 or abs(t0 + n * h - t_end) > 1e-9 * max(1.0, abs(t_end)):
            raise ValueError(f"stop - start = {t_end - t0!r} s is not a whole number of steps of {h!r} s")
        every = 1
        if output_interval is not None:
            ratio = output_interval / h if math.isfinite(output_interval) else math.nan
            every = int(round(ratio)) if math.isfinite(ratio) else 0
            if not (output_interval > 0 and every >= 1 and abs(ratio - every) <= 1e-9 * max(1.0, ratio)):
                raise ValueError(f"output interval = {output_interval!r} is invalid: allowed a whole positive "
                                 f"multiple of the step {h!r} s")
        return cls(t0, h, n, every)


class CoSimulation:
    """A loaded system, ready to run.

    Parameters
    ----------
    ssp : path
        The ``.ssp`` package.
    scenario : str, optional
        Name of a scenario of the package (default: the SSD's bindings).
    parameters : dict, optional
        ``{"component.variable": value}`` applied after the SSP's parameter bindings.
    """

    #: Whether runs may use the compiled step loop (:mod:`ehsfmu.cosim.stepper`) where the FMUs suit it.
    compiled = True

    def __init__(self, ssp, scenario: str | None = None, parameters: dict | None = None):
        self.system = read_ssp(ssp, scenario)
        self.parameters = dict(parameters or {})
        self._workdir = Path(tempfile.mkdtemp(prefix="ehsfmu_cosim_"))
        self._model_descriptions = {}
        try:
            with zipfile.ZipFile(self.system.path) as archive:
                for component in self.system.components:
                    self._model_descriptions[component.name] = self._read_fmu(archive, component)
        finally:
            # the copies are read and extracted (instances.extracted, removed at the process's exit): nothing
            # reads them again, and a process that never closes the system (a worker's prepared package, an
            # exit by exit_process) would leave them behind
            shutil.rmtree(self._workdir, ignore_errors=True)
        self._check_parameters()

    # ---- loading -------------------------------------------------------------------------

    def _read_fmu(self, archive, component):
        from fmpy import read_model_description

        fmu_path = self._workdir / f"{component.name}.fmu"
        with archive.open(component.source) as source, open(fmu_path, "wb") as target:
            shutil.copyfileobj(source, target)
        try:
            description = read_model_description(str(fmu_path))
        except Exception as error:
            raise SspError(f"{self.system.path.name}: component {component.name!r}: "
                           f"{component.source} is not a valid FMU: {error}") from None
        if description.coSimulation is None:
            raise SspError(f"{component.source} does not support co-simulation")
        unzipped = extracted(fmu_path)
        variables = {v.name: v for v in description.modelVariables}
        for connector, kind in component.connectors.items():
            variable = variables.get(connector)
            if variable is None:
                raise SspError(f"{self.system.path.name}: connector {component.name}.{connector} "
                               f"does not exist in {component.source}")
            if kind in ("input", "output", "parameter") and variable.causality != kind:
                raise SspError(f"{self.system.path.name}: connector {component.name}.{connector} is "
                               f"{kind} in the SSD but {variable.causality} in {component.source}")
            declared = component.types.get(connector)
            if declared and declared != _ssp_type(variable):
                raise SspError(f"{self.system.path.name}: connector {component.name}.{connector} is "
                               f"{declared} in the SSD but {variable.type} in {component.source}")
        return description, unzipped, variables

    def _check_parameters(self):
        self._check_connections()
        self._assignments = self._scenario_assignments()
        self._override(self._assignments, self.parameters)

    def _check_connections(self):
        for c in self.system.connections:
            start_type = _ssp_type(self._model_descriptions[c.start_element][2][c.start_connector])
            end_type = _ssp_type(self._model_descriptions[c.end_element][2][c.end_connector])
            if start_type != end_type or start_type != "Real":
                raise SspError(f"connection {c.start_element}.{c.start_connector} ({start_type}) -> "
                               f"{c.end_element}.{c.end_connector} ({end_type}): only Real-to-Real "
                               "connections are supported")

    def _scenario_assignments(self) -> dict:
        """Per component ``{name: (variable, value)}`` of the SSD's bindings and the scenario."""
        assignments = {c.name: {} for c in self.system.components}
        for component in self.system.components:
            for name, (kind, text) in component.parameters.items():
                self._assign(assignments, component.name, name, text,
                             f"scenario {self.system.scenario}: {component.name}.{name}")
        return assignments

    def _override(self, assignments: dict, parameters: dict) -> None:
        """Add ``{"component.variable": value}`` to ``assignments``; ParameterError for a bad one."""
        for key, value in parameters.items():
            if not isinstance(key, str) or "." not in key:
                raise ParameterError(f"parameter {key!r}: expected component.variable")
            component, name = key.split(".", 1)
            if component not in assignments:
                raise ParameterError(f"parameter {key!r}: no component {component!r} (components: "
                                     f"{', '.join(assignments)})")
            self._assign(assignments, component, name, value, key)

    def _assign(self, assignments, component, name, value, label):
        variables = self._model_descriptions[component][2]
        variable = variables.get(name)
        if variable is None or variable.causality not in ("parameter", "input"):
            choices = sorted(v.name for v in variables.values() if v.causality in ("parameter", "input"))
            raise ParameterError(f"{label}: {component} has no parameter or input {name!r} "
                                 f"(it has: {', '.join(choices)})")
        assignments[component][name] = (variable, parse_value(variable.type, value, label))

    @property
    def columns(self) -> list[str]:
        """Recorded columns: per component its inputs, then its outputs, as ``component.connector``."""
        return [f"{c.name}.{n}" for c in self.system.components
                for kind in ("input", "output") for n in c.connector_names(kind)]

    def grid(self, step=None, stop=None, start=None, output_interval=None) -> TimeGrid:
        """The time grid of a run (defaults from the SSD's default experiment)."""
        t0 = self.system.start_time if start is None else float(start)
        h = float(step) if step is not None else (self.system.step_size or 1e-4)
        t_end = float(stop) if stop is not None else (self.system.stop_time or 10.0)
        return TimeGrid.of(t0, h, t_end, output_interval)

    # ---- running -------------------------------------------------------------------------

    def run(self, step: float | None = None, stop: float | None = None, algorithm: str = "gauss-seidel",
            start: float | None = None, output_interval: float | None = None, sinks=(),
            progress=None) -> np.ndarray:
        """Co-simulate and return a structured array with ``time`` and every connector.

        ``output_interval`` keeps every such interval only (a whole multiple of the
        step); ``sinks`` see every step's rows as well (for example streaming metrics).
        ``progress(steps_done)`` is called after each block.

        Raises
        ------
        ValueError
            For a bad step, stop time or output interval, or a result too large for memory
            (:data:`MAX_ARRAY_BYTES`; use :meth:`stream`).
        CoSimulationError
            If an FMU fails; its ``result`` holds the rows recorded up to the failure.
        """
        grid = self.grid(step, stop, start, output_interval)
        size = grid.recorded * (len(self.columns) + 1) * 8
        if size > MAX_ARRAY_BYTES:
            raise ValueError(f"the result of {grid.recorded} rows would take {size / 2 ** 30:.3g} GiB: allowed at "
                             f"most {MAX_ARRAY_BYTES / 2 ** 30:g} GiB in memory; write it to a file "
                             "(--output, CoSimulation.stream) or record less often (output interval)")
        array = ArraySink(grid.recorded)
        try:
            self.execute(grid, algorithm, [Decimated(array, grid.every), *sinks], progress)
        except CoSimulationError as error:
            error.result = array.result
            raise
        return array.result

    def stream(self, path, step: float | None = None, stop: float | None = None, algorithm: str = "gauss-seidel",
               start: float | None = None, output_interval: float | None = None, sinks=(), progress=None):
        """Co-simulate writing the rows to ``path`` (CSV, or Parquet for ``.parquet``) as they come.

        Memory stays bounded whatever the run's length. Returns the file's sink (its
        ``rows`` counts the rows written). On a failure or an interruption the file is
        complete up to the last row written, and the exception says how many.
        """
        grid = self.grid(step, stop, start, output_interval)
        writer = Decimated(file_sink(path), grid.every)
        try:
            self.execute(grid, algorithm, [writer, *sinks], progress)
        except (CoSimulationError, KeyboardInterrupt) as error:
            error.rows_written = writer.rows
            raise
        return writer.sink

    def execute(self, grid: TimeGrid, algorithm: str, sinks, progress=None) -> None:
        """Run the four phases on ``grid``, handing every step's rows to ``sinks``."""
        if algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm {algorithm!r}: choose one of {', '.join(ALGORITHMS)}")
        columns = ["time", *self.columns]
        row, block = self._buffers(grid)
        order = self._order(algorithm)
        opened = []
        instances = {}
        completed = False
        try:
            _interrupted.defer()
            for sink in sinks:
                sink.open(columns)
                opened.append(sink)
            instances = self._instantiate(row, grid)
            plans = self._initialize(instances, order, row, grid)
            compiled = self._compiled_loop(plans, algorithm == "gauss-seidel", row, block)
            if compiled is not None:
                self._compiled_step_loop(compiled, row, block, grid, sinks, progress)
            else:
                self._step_loop(plans, algorithm == "gauss-seidel", row, block, grid, sinks, progress)
            completed = True
        finally:
            try:
                self._finish(instances, opened, completed)
            finally:
                _interrupted.restore()

    def _buffers(self, grid: TimeGrid):
        """The row buffer (every connector, ``time`` first) and the block of rows for the sinks."""
        width = len(self.columns) + 1
        return np.zeros(width), np.empty((min(BLOCK_ROWS, grid.n + 1), width))

    def _order(self, algorithm: str) -> list[str]:
        return (gauss_seidel_order(self.system, {n: d for n, (d, _, _) in self._model_descriptions.items()})
                if algorithm == "gauss-seidel"
                else [c.name for c in self.system.components])

    def _instantiate(self, row: np.ndarray, grid: TimeGrid, instances: dict | None = None) -> dict:
        """Phase 1: one instance per component, with views of its connectors in ``row``, into ``instances``.

        ``instances`` is filled as they are created, so the caller can free those created before a failure.
        """
        column_of = {name: j for j, name in enumerate(self.columns, start=1)}
        instances = {} if instances is None else instances
        for component in self.system.components:
            description, unzipped, variables = self._model_descriptions[component.name]
            inputs, outputs = component.connector_names("input"), component.connector_names("output")
            instance = create_instance(
                description, component.name, description, unzipped,
                [variables[n].valueReference for n in inputs], [variables[n].valueReference for n in outputs], row,
                column_of[f"{component.name}.{inputs[0]}"] if inputs else 0,
                column_of[f"{component.name}.{outputs[0]}"] if outputs else 0)
            instances[component.name] = instance
            instance.create(grid.t0, grid.stop)
        self._column_of = column_of
        return instances

    def _initialize(self, instances: dict, order: list[str], row: np.ndarray, grid: TimeGrid) -> list:
        """Phase 2: the FMI initialization sequence; the loop's plan per component.

        Every instance enters initialization mode and gets its parameters, and its outputs
        are read there (the FMUs compute them from their inputs and parameters); then,
        component after component in stepping order, its inputs are set from the newest of
        those outputs and its own outputs are read again; then every instance leaves
        initialization mode and the outputs at the start time are read. A source that comes
        later in the order gives the outputs it computed from its start inputs: for the
        project's FMUs the final ones, since in initialization mode only the sensor's and the
        controllers' outputs depend on inputs, both come after their sources in the order, and
        only the plant, whose outputs depend on none there, takes a controller's output.

        A plan is ``(instance, direct, scaled)``: the connections into the instance as
        (target, source) columns, and those with a factor or offset as
        (target, source, factor, offset).
        """
        column_of, t0 = self._column_of, grid.t0
        feeds = {name: [] for name in instances}
        for c in self.system.connections:
            feeds[c.end_element].append((column_of[f"{c.end_element}.{c.end_connector}"],
                                         column_of[f"{c.start_element}.{c.start_connector}"], c.factor, c.offset))
        for instance in instances.values():
            instance.bind()
            self._call(instance, t0, "enterInitializationMode", instance.enter_initialization, t0, grid.stop)
            self._apply_parameters(instance, t0)
        unreadable = {}  # instance name: why its outputs could not be read in initialization mode
        for instance in instances.values():
            if instance.n_in:
                self._status(instance, t0, "getReal", instance.get_inputs())
            self._initial_outputs(instance, t0, unreadable)
        for name in order:
            instance = instances[name]
            for target, source, factor, offset in feeds[name]:
                row[target] = factor * row[source] + offset
            if instance.n_in:
                self._status(instance, t0, "setReal", instance.set_inputs())
            self._initial_outputs(instance, t0, unreadable)
        for name in order:
            instance = instances[name]
            self._call(instance, t0, "exitInitializationMode", instance.exit_initialization)
        for name, detail in unreadable.items():  # initialization ended well, yet an output was refused before
            raise CoSimulationError(f"{name} failed in getReal in initialization mode at t = {t0:.6g} s: {detail}",
                                    component=name, time=t0)
        for name in order:
            self._status(instances[name], t0, "getReal", instances[name].get_outputs())
        return [(instances[n], [(t, s) for t, s, f, o in feeds[n] if f == 1.0 and o == 0.0],
                 [(t, s, f, o) for t, s, f, o in feeds[n] if not (f == 1.0 and o == 0.0)]) for n in order]

    def _initial_outputs(self, instance, t0: float, unreadable: dict) -> None:
        """Read ``instance``'s outputs in initialization mode; a refusal goes into ``unreadable``.

        An FMU refuses them for the reason its exitInitializationMode then fails with (a
        parameter out of range, for the project's FMUs): the run stops there, at the call
        the standard gives that failure to, with the FMU's message. Only if every FMU then
        leaves initialization is the refused read itself the error.
        """
        try:
            self._status(instance, t0, "getReal", instance.get_outputs())
        except CoSimulationError as error:
            unreadable.setdefault(instance.name, str(error).split(": ", 1)[-1])

    def _step_loop(self, plans, gauss_seidel: bool, row, block, grid: TimeGrid, sinks, progress) -> None:
        """Phase 3: the communication steps; rows go to ``sinks`` a block at a time.

        This is the hot path, written for speed: locals for everything the loop touches,
        the raw FMI functions, and status checks only when a call returned non-zero or
        the FMU logged something. It is long because splitting it costs a Python call
        per step and component.
        """
        status = self._status
        t0, h, n_steps = grid.t0, grid.h, grid.n
        size = len(block)
        row[0] = t0
        block[0] = row
        filled, first = 1, 0  # rows in the block, and the step index of its first row
        steps = np.arange(size)
        try:
            for k in range(n_steps):
                t = t0 + k * h
                if gauss_seidel:
                    for instance, direct, scaled in plans:
                        for target, source in direct:
                            row[target] = row[source]
                        for target, source, factor, offset in scaled:
                            row[target] = factor * row[source] + offset
                        if instance.n_in:
                            code = instance.set_inputs()
                            if code:
                                status(instance, t, "setReal", code)
                        code = instance.do_step(t, h)
                        if code or instance.log:
                            status(instance, t, "doStep", code)
                        code = instance.get_outputs()
                        if code:
                            status(instance, t, "getReal", code)
                else:
                    for _, direct, scaled in plans:
                        for target, source in direct:
                            row[target] = row[source]
                        for target, source, factor, offset in scaled:
                            row[target] = factor * row[source] + offset
                    for instance, _, _ in plans:
                        if instance.n_in:
                            code = instance.set_inputs()
                            if code:
                                status(instance, t, "setReal", code)
                        code = instance.do_step(t, h)
                        if code or instance.log:
                            status(instance, t, "doStep", code)
                    for instance, _, _ in plans:
                        code = instance.get_outputs()
                        if code:
                            status(instance, t, "getReal", code)
                row[0] = t0 + (k + 1) * h
                block[filled] = row
                filled += 1
                if filled == size:
                    for sink in sinks:
                        sink.consume(first + steps, block)
                    first += filled
                    filled = 0
                    if progress is not None:
                        progress(first)
                    _interrupted.check()
        finally:
            # rows up to the last complete step, also when a step failed or the run was interrupted
            if filled:
                for sink in sinks:
                    sink.consume(first + steps[:filled], block[:filled])
                if progress is not None:
                    progress(first + filled)

    def _compiled_loop(self, plans, gauss_seidel: bool, row, block):
        """The compiled step loop (:mod:`ehsfmu.cosim.stepper`) if these FMUs may use it, else None."""
        if not self.compiled or not stepper.suits(d for d, _, _ in self._model_descriptions.values()):
            return None
        lib = stepper.library()
        return None if lib is None else stepper.CompiledLoop(lib, plans, gauss_seidel, row, block)

    def _compiled_step_loop(self, loop, row, block, grid: TimeGrid, sinks, progress) -> None:
        """Phase 3 in C: blocks of steps; after each, the sinks, the logs, and the failure if any."""
        t0, h, n_steps = grid.t0, grid.h, grid.n
        size = len(block)
        steps = np.arange(size)
        row[0] = t0
        block[0] = row
        filled, first, k = 1, 0, 0  # rows in the block, step index of its first row, next step
        while True:
            count = min(size - filled, n_steps - k)
            done = loop.run(t0, h, k, count, filled) if count else 0
            filled, k = filled + done, k + done
            if filled == size or done < count or k == n_steps:
                for sink in sinks:
                    sink.consume(first + steps[:filled], block[:filled])
                first, filled = first + filled, 0
                if progress is not None:
                    progress(first)
                _interrupted.check()
            if done < count:
                failure = loop.failure
                instance = loop.instances[failure.instance]
                for other in loop.instances:  # the others' warnings of the block come before the failure
                    if other is not instance and other.log and all(level < 3 for level, _, _ in other.log):
                        self._status(other, t0 + failure.step * h, "doStep", 0)
                self._status(instance, t0 + failure.step * h, stepper.CALLS[failure.call], failure.status)
                raise CoSimulationError(f"{instance.name} failed in {stepper.CALLS[failure.call]} at "
                                        f"t = {t0 + failure.step * h:.6g} s: status {failure.status}",
                                        component=instance.name, time=t0 + failure.step * h)
            for instance in loop.instances:  # messages of a block: errors end the run, warnings are passed on
                if instance.log:
                    self._status(instance, t0 + k * h, "doStep", 0)
            if k == n_steps:
                return

    def _finish(self, instances: dict, sinks, completed: bool = True) -> None:
        """Phase 4: terminate and free every instance, close the sinks (``completed``: the run ended well)."""
        for instance in instances.values():
            instance.terminate_and_free()
        for sink in sinks:
            sink.close()

    def _status(self, instance, time, what, status):
        """Raise if an FMI call returned an error status or the FMU logged an error; pass its warnings on."""
        if status > 1 or any(s >= 3 for s, _, _ in instance.log):
            self._call(instance, time, what, _raise_status, what, status)
        for level, _, message in instance.log:
            if level == 1:
                warnings.warn(f"{instance.name}: {message}", FmuWarning, stacklevel=2)
        instance.log.clear()

    def _apply_parameters(self, instance, time):
        for name, (variable, value) in self._assignments[instance.name].items():
            if variable.type not in _SSP_TYPES:
                raise ParameterError(f"{instance.name}.{name}: unsupported type {variable.type}")
            self._call(instance, time, f"set {name}", instance.set_parameter, variable, value)

    @staticmethod
    def _call(instance, time, what, function, *args):
        try:
            value = function(*args)
            # An FMU that cannot return fmi2Error (pythonfmu) reports through its log.
            if not instance.log or all(status < 3 for status, _, _ in instance.log):
                instance.log.clear()
                return value
            raise RuntimeError(f"{what} logged an error")
        except Exception as error:
            # The model's own error message comes before the wrapper's generic fatal one.
            by_status = {}
            for status, _, message in instance.log:
                by_status.setdefault(status, []).append(message)
            messages = by_status.get(3) or by_status.get(2) or by_status.get(4) or [str(error)]
            detail = "; ".join(messages)
            instance.log.clear()
            raise CoSimulationError(f"{instance.name} failed in {what} at t = {time:.6g} s: {detail}",
                                    component=instance.name, time=time) from None

    def close(self):
        shutil.rmtree(self._workdir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def simulate_ssp(ssp, scenario=None, parameters=None, step=None, stop=None, algorithm="gauss-seidel",
                 output_interval=None) -> np.ndarray:
    """Load, run and release a system in one call; see :class:`CoSimulation`."""
    with CoSimulation(ssp, scenario, parameters) as cosim:
        return cosim.run(step=step, stop=stop, algorithm=algorithm, output_interval=output_interval)
