"""Helpers shared by the pythonfmu adapters in ``fmus/``: variables from parameter dataclasses.

This is the only module of the package that imports pythonfmu. It travels inside the
FMUs with :mod:`ehsfmu.models`. The adapters register their variables from the
interface tables of :mod:`ehsfmu.models.interfaces`. It turns the fields
of a parameter dataclass into FMI parameters (start value, description and unit
from the field), and rebuilds the dataclass from the values the importer set, so
that the dataclass stays the single source of defaults and of allowed ranges.

No exception may leave an adapter: pythonfmu 0.7.0's binary turns a Python exception
into fmi2Fatal, and that path corrupts the host interpreter's memory (a later garbage
collection in the host crashes). An adapter says what went wrong by logging at the
status the call must return, and the FMU's binary (the status layer of
``native/fmi2_status_layer.c``, see :mod:`ehsfmu.fmi.pythonfmu_edition`) returns the worst status
logged during the call:

* fmi2Error: a bad parameter (at fmi2ExitInitializationMode, and every later doStep),
  a parameter set after initialization, a non-finite input, a bad communication step,
  a failure of the model's code;
* fmi2Discard: a doStep whose model step failed numerically (for example the chamber
  volume singularity) or left an output that is not finite; the state stays at the
  step's start, so the importer may retry (a shorter step, other inputs) or restore a
  saved FMU state, and the layer's fmi2Terminated is true (the FMU asks to end there).
  The same step again from the same state (the same inputs and model state, a step at
  least as long) is an fmi2Error: the models are deterministic, it would fail again,
  and a host that retries it without end (fmpy's ``simulate_fmu`` did) is stopped.
  An output that is not finite at initialization is an fmi2Error.

Without the layer (pythonfmu's binary alone) the same messages are logged, and a
refused doStep returns fmi2Discard.

In initialization mode (from fmi2EnterInitializationMode to fmi2ExitInitializationMode) a
get of an output returns what the end of initialization would give with the current
inputs and parameters (:meth:`FmuVariables.enter_initialization`), as the native edition
does: an importer may read the outputs there to set other FMUs' inputs before any FMU
leaves initialization. A parameter out of range is then an fmi2Error of the get.

Every adapter script ends with :func:`release_shipped_package`, so that several pythonfmu
FMUs load in one process, each with the copy of the package it ships.
"""
from __future__ import annotations

import math
import sys
from dataclasses import fields, is_dataclass
from functools import partial
from pathlib import Path

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from ..models.interfaces import failure_message, parameter_variables

__all__ = ["FmuVariables", "TimeSignal", "SampledController", "SteppedPlant", "SampledSensor",
           "release_shipped_package"]


class FmuVariables:
    """Registers a slave's variables and keeps their units for the model description.

    Parameters
    ----------
    slave : pythonfmu.Fmi2Slave
        The slave being built; signals are stored as its attributes.
    """

    def __init__(self, slave):
        self.slave = slave
        self.units: dict[str, str] = {}
        self.values: dict[str, object] = {}
        self.failure = "not initialized"
        self.inputs: list[str] = []
        self.signals: list[str] = []
        self.output_names: tuple[str, ...] = ()  # the signals that are not inputs, in order
        self.time = 0.0
        self.initialized = False
        #: (step size, inputs, model state) of the last discarded step, until a step succeeds.
        self.discarded: tuple | None = None
        #: In initialization mode: ``initial_outputs()`` of the slave's life cycle, and the last values it
        #: gave with what they were computed from (:meth:`enter_initialization`); None otherwise.
        self._initial_outputs = None
        self._initial_values: tuple | None = None

    def interface(self, interface) -> None:
        """Register the signals, then the parameters, of an :class:`~ehsfmu.models.interfaces.Interface`."""
        for name, causality, unit, description in interface.signals:
            self.signal(name, causality, unit, description)
        self.parameters(interface.parameters())
        self.install_accessors()

    def signal(self, name: str, causality: str, unit: str, description: str, start: float = 0.0):
        """Register a real input or output stored as ``slave.<name>``."""
        setattr(self.slave, name, float(start))
        self.signals.append(name)
        if causality == "input":
            self.inputs.append(name)
        else:
            self.output_names += (name,)
        kind = Fmi2Causality.input if causality == "input" else Fmi2Causality.output
        extra = {"initial": Fmi2Initial.exact} if causality == "output" else {}
        self.slave.register_variable(Real(name, causality=kind, variability=Fmi2Variability.continuous,
                                          description=description, **extra))
        self.units[name] = unit

    def parameters(self, defaults) -> None:
        """Register every field of ``defaults`` (nested dataclasses flattened) as a parameter."""
        kinds = {"Boolean": Boolean, "Integer": Integer, "Real": Real}
        for row in parameter_variables(defaults):
            self.values[row.name] = row.start
            getter = (lambda n=row.name: self.values[n])
            setter = (lambda v, n=row.name: self._set_parameter(n, v))
            self.slave.register_variable(kinds[row.type](
                row.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                description=row.description, getter=getter, setter=setter))
            if row.type == "Real":
                self.units[row.name] = row.unit

    def _set_parameter(self, name: str, value) -> None:
        if self.initialized:
            # variability "fixed": FMI allows no change after initialization; pythonfmu cannot
            # return fmi2Error from fmi2SetReal, so the value is ignored with an error message.
            self.slave.log(f"parameter {name} is fixed: it cannot change after initialization "
                           f"(value {value!r} ignored, {name} stays {self.values[name]!r})", Fmi2Status.error)
            return
        self.values[name] = value

    def build(self, cls):
        """The dataclass ``cls`` with the current parameter values (validated by its constructor).

        After the first call the parameters are fixed: later sets are refused with a message.
        """
        self.initialized = True
        return self.parameter_set(cls)

    def parameter_set(self, cls):
        """The dataclass ``cls`` with the current parameter values (validated), leaving them settable."""
        kwargs = {}
        for f in fields(cls):
            nested = f.default_factory() if callable(f.default_factory) else None
            if is_dataclass(nested):
                kwargs[f.name] = self.parameter_set(type(nested))
            else:
                kwargs[f.name] = self.values[f.name]
        return cls(**kwargs)

    def install_accessors(self) -> None:
        """Replace the slave's ``get_real``/``set_real`` with direct lookups.

        pythonfmu's versions type-check every variable on every call; these are the
        per-step cost of an FMU whose model is cheap. Call after all registrations.
        """
        slave = self.slave
        getters, setters = {}, {}
        for reference, variable in slave.vars.items():
            if not isinstance(variable, Real):
                continue
            if variable.name in self.values:
                getters[reference], setters[reference] = variable.getter, variable.setter
            else:
                getters[reference] = partial(getattr, slave, variable.name)
                setters[reference] = partial(setattr, slave, variable.name)
        outputs = {reference: variable.name for reference, variable in slave.vars.items()
                   if variable.name in self.output_names}

        def get_real(references):
            return [getters[r]() for r in references]

        def get_real_in_initialization(references):
            if not any(r in outputs for r in references):
                return get_real(references)
            values = self._initialization_outputs()
            if values is None:  # logged as an error: the call's status
                return get_real(references)
            return [values[outputs[r]] if r in outputs else getters[r]() for r in references]

        def set_real(references, values):
            for r, value in zip(references, values):
                setters[r](value)

        self._get_real = {False: get_real, True: get_real_in_initialization}
        slave.get_real = get_real
        slave.set_real = set_real

    def enter_initialization(self, initial_outputs) -> None:
        """Initialization mode: a get of an output returns what the end of initialization would give.

        Until :meth:`leave_initialization`, ``slave.get_real`` of an output returns the values of
        ``initial_outputs()``, computed from the current inputs, parameters and time on a model of
        its own (nothing of the slave changes: the end of initialization computes the same values
        again), once per change of them. A failure (a parameter out of range, the model's own
        checks, an output that is not finite) is logged at error level, the message the end of
        initialization would log, and the get returns the stored values.

        Parameters
        ----------
        initial_outputs : callable
            ``initial_outputs() -> dict`` of every output's value at the end of initialization;
            raises what that initialization would raise.
        """
        self._initial_outputs, self._initial_values = initial_outputs, None
        self.slave.get_real = self._get_real[True]

    def leave_initialization(self) -> None:
        """The end of initialization mode: gets return the slave's own values again."""
        self._initial_outputs, self._initial_values = None, None
        self.slave.get_real = self._get_real[False]

    def _initialization_outputs(self) -> dict[str, float] | None:
        """The outputs of :meth:`enter_initialization` for the current inputs and parameters, or None."""
        slave = self.slave
        basis = (tuple(getattr(slave, name) for name in self.inputs), tuple(self.values.items()), self.time)
        if self._initial_values is not None and self._initial_values[0] == basis:
            return self._initial_values[1]
        try:
            values = self._initial_outputs()
            overflow = next((f"output {name} = {value!r} is not finite at t = {self.time!r} s (a numerical "
                             "overflow)" for name, value in values.items() if not math.isfinite(value)), None)
        except Exception as error:  # no exception may reach pythonfmu (module docstring)
            overflow = failure_message(error)
        if overflow is not None:
            self._initial_values = None
            self.slave.log(f"the outputs cannot be computed in initialization mode: {overflow}", Fmi2Status.error)
            return None
        self._initial_values = (basis, values)
        return values

    def install_state(self, holder, names: tuple[str, ...]) -> None:
        """Make fmi2GetFMUstate/fmi2SetFMUstate save and restore everything a step depends on.

        pythonfmu's own state holds only the registered variables; the models' internal
        states (plant, observer, integrator) live in ``holder.<name>`` for ``name`` in
        ``names``. A state is a dict that holds those objects with a shallow copy of their
        attributes (all immutable: tuples, floats, frozen parameter sets), the signals, the
        parameter values, the FMU's time and its failure, if any.
        """
        slave = self.slave

        def snapshot(item):
            if item is None or not hasattr(item, "__dict__") or is_dataclass(item):
                return item, None
            return item, dict(item.__dict__)

        def get_state():
            return {"signals": {n: getattr(slave, n) for n in self.signals}, "values": dict(self.values),
                    "time": self.time, "failure": self.failure, "initialized": self.initialized,
                    "held": {n: snapshot(getattr(holder, n)) for n in names}}

        def set_state(state):
            try:
                for name, value in state["signals"].items():
                    setattr(slave, name, value)
                self.values.clear()
                self.values.update(state["values"])
                self.time, self.failure = state["time"], state["failure"]
                self.initialized = state["initialized"]
                for name, (item, attributes) in state["held"].items():
                    if attributes is not None:
                        item.__dict__.clear()
                        item.__dict__.update(attributes)
                    setattr(holder, name, item)
            except Exception as error:  # no exception may reach pythonfmu (module docstring)
                self.fail(error)

        slave._get_fmu_state = get_state
        slave._set_fmu_state = set_state

    def begin_step(self, current_time: float, step_size: float) -> bool:
        """Check a doStep request and the inputs; log the reason and return False to refuse it.

        Refused: a step size that is not positive and finite, a step that does not start
        at the FMU's current time, and any input that is NaN or infinite. The state is
        left as it was, so the importer may retry (fmi2Discard).
        """
        if not (step_size > 0.0 and math.isfinite(step_size)):
            return self._refuse(f"communication step size = {step_size!r} is invalid: allowed range > 0, finite")
        if abs(current_time - self.time) > 1e-9 * max(1.0, abs(self.time)):
            return self._refuse(f"doStep at t = {current_time!r} s, but the FMU is at t = {self.time!r} s")
        slave = self.slave
        for name in self.inputs:
            value = getattr(slave, name)
            if not math.isfinite(value):
                return self._refuse(f"input {name} = {value!r} is invalid: allowed range finite")
        return True

    def end_step(self, current_time: float, step_size: float) -> None:
        self.time = current_time + step_size

    def outputs(self) -> dict[str, float]:
        """The current values of the slave's outputs, by name."""
        slave = self.slave
        return {name: getattr(slave, name) for name in self.output_names}

    def non_finite_output(self, time: float) -> str | None:
        """Why the outputs cannot be returned with OK (one that is not finite at ``time``), or None."""
        slave, isfinite = self.slave, math.isfinite  # every doStep: no dict built here
        for name in self.output_names:
            value = getattr(slave, name)
            if not isfinite(value):
                return f"output {name} = {value!r} is not finite at t = {time!r} s (a numerical overflow)"
        return None

    def restore_outputs(self, values: dict[str, float]) -> None:
        for name, value in values.items():
            setattr(self.slave, name, value)

    def published(self, publish) -> dict[str, float]:
        """The outputs ``publish()`` writes onto the slave; the slave's own outputs are left as they were."""
        saved = self.outputs()
        try:
            publish()
            return self.outputs()
        finally:
            self.restore_outputs(saved)

    def guarded_step(self, current_time: float, step_size: float, advance, undo=None, state=None) -> bool:
        """One doStep: the checks of :meth:`begin_step`, ``advance()``, the FMU's new time.

        A failure of ``advance`` is logged, never raised (module docstring): an
        ``ArithmeticError`` (a numerical failure) at discard level, anything else at
        error level; ``undo()`` then puts the model back at the step's start. A step
        that repeats the last discarded one (:meth:`repeats_discarded`) is refused at
        error level without running the model.

        Parameters
        ----------
        current_time, step_size : float
            The doStep's arguments.
        advance : callable
            ``advance()`` steps the model and publishes its outputs.
        undo : callable, optional
            ``undo()`` puts the model back as it was before ``advance``.
        state : object, optional
            The model's state at the step's start, compared with ``==`` (its parts by
            identity first, as Python's containers do): what the same step from the same
            state means, with the inputs.
        """
        if not self.begin_step(current_time, step_size):
            return False
        if self.discarded is not None and self.repeats_discarded(step_size, self._inputs(), state):
            return self._refuse(f"doStep from t = {current_time!r} s by {step_size!r} s repeats a discarded step "
                                "from the same state: the model cannot continue from here (a shorter step, other "
                                "inputs or an earlier FMU state may)")
        outputs = self.outputs()
        try:
            advance()
        except Exception as error:  # no exception may reach pythonfmu (module docstring)
            if undo is not None:
                undo()
            self.restore_outputs(outputs)
            numerical = isinstance(error, ArithmeticError)
            self.discarded = (step_size, self._inputs(), state) if numerical else None
            self.fail(error, Fmi2Status.discard if numerical else Fmi2Status.error)
            return False
        overflow = self.non_finite_output(current_time + step_size)
        if overflow is not None:  # never returned with OK: a numerical failure of the step
            if undo is not None:
                undo()
            self.restore_outputs(outputs)
            self.discarded = (step_size, self._inputs(), state)
            self.failure = overflow
            self.slave.log(overflow, Fmi2Status.discard)
            return False
        self.discarded = None
        self.end_step(current_time, step_size)
        return True

    def _inputs(self) -> tuple:
        slave = self.slave  # the step does not change them: the same before and after advance()
        return tuple(getattr(slave, name) for name in self.inputs)

    def repeats_discarded(self, step_size: float, inputs: tuple, state) -> bool:
        """Whether a step of ``step_size`` from ``inputs`` and ``state`` repeats the last discarded step.

        The same step is one at least as long as the discarded one, with equal inputs and
        model state (a discard puts the model back, so its start time is the FMU's time,
        checked by :meth:`begin_step`). The models are deterministic: it would fail again.
        A state that cannot be compared is taken as another state.

        Parameters
        ----------
        step_size : float
            The communication step asked for.
        inputs : tuple of float
            The slave's inputs, in the interface's order.
        state : object
            The model's state at the step's start, as :meth:`guarded_step` gets it.

        Returns
        -------
        bool
            True if the step must be refused.
        """
        if self.discarded is None:
            return False
        discarded_step, discarded_inputs, discarded_state = self.discarded
        try:
            return bool(step_size >= discarded_step and inputs == discarded_inputs and state == discarded_state)
        except Exception:  # no exception may reach pythonfmu (module docstring)
            return False

    def initialized_outputs_finite(self, outputs: dict[str, float]) -> bool:
        """After initialization: False (outputs put back, the failure logged as an error) if one is not finite."""
        overflow = self.non_finite_output(self.time)
        if overflow is None:
            return True
        self.restore_outputs(outputs)
        self.failure = overflow
        self.slave.log(overflow, Fmi2Status.error)
        return False

    def _refuse(self, message: str) -> bool:
        self.slave.log(message, Fmi2Status.error)
        return False

    def fail(self, error: Exception, status: Fmi2Status = Fmi2Status.error) -> None:
        """Log ``error`` at ``status``, the status the current FMI call then returns.

        A ``ValueError`` is a user's bad value and its message says everything; other
        errors are named by their type.
        """
        self.failure = failure_message(error)
        self.slave.log(self.failure, status)

    def refuse_step(self) -> bool:
        """Log why the slave cannot step (failed initialization) at error level; returns False."""
        self.slave.log(f"cannot step: initialization failed: {self.failure}", Fmi2Status.error)
        return False



class TimeSignal:
    """Life cycle of a slave whose outputs are a function of time only: ``signal(t, params)``.

    Used by composition, not as a base class: pythonfmu's runtime looks the slave class
    up in the adapter module, and a second Fmi2Slave subclass there makes the second
    instantiation in a process crash. Outputs are published for the start time at the
    end of initialization and for ``t + h`` after each step, exact on any time grid.

    Parameters
    ----------
    slave : pythonfmu.Fmi2Slave
        The adapter; its outputs are stored as its attributes.
    interface : ehsfmu.models.interfaces.Interface
        Outputs (in the order ``signal`` returns them) and parameter dataclass.
    signal : callable
        ``signal(t, params) -> tuple`` of output values.
    """

    def __init__(self, slave, interface, signal):
        self.slave, self.parameters, self.signal = slave, interface.parameters, signal
        self.names = [name for name, _, _ in interface.outputs]
        self.variables = FmuVariables(slave)
        self.variables.interface(interface)
        self.params = None
        self.variables.install_state(self, ("params",))

    def setup(self, start_time: float) -> None:
        self.variables.time = start_time

    def enter_initialization(self) -> None:
        self.variables.enter_initialization(self._initial_outputs)

    def _initial_outputs(self) -> dict[str, float]:
        """What :meth:`initialize` would publish, leaving the slave as it is."""
        variables = self.variables
        return variables.published(lambda: self._publish(variables.time, variables.parameter_set(self.parameters)))

    def initialize(self) -> None:
        self.variables.leave_initialization()
        outputs = self.variables.outputs()
        try:
            self.params = self.variables.build(self.parameters)
            self._publish(self.variables.time)
        except Exception as error:  # no exception may reach pythonfmu (module docstring)
            self.params = None
            self.variables.fail(error)
            return
        if not self.variables.initialized_outputs_finite(outputs):
            self.params = None

    def step(self, current_time: float, step_size: float) -> bool:
        if self.params is None:
            return self.variables.refuse_step()
        # the outputs depend on the time and the fixed parameters only: no state to compare
        return self.variables.guarded_step(current_time, step_size, lambda: self._publish(current_time + step_size))

    def _publish(self, time: float, params=None) -> None:
        """The outputs at ``time`` onto the slave, with the slave's parameters or ``params``."""
        # all or nothing: a failing signal changes no output
        values = self.signal(time, self.params if params is None else params)
        for name, value in zip(self.names, values):
            setattr(self.slave, name, value)


class _ModelLife:
    """Life cycle shared by the model-based slaves: build the model at initialization, step it.

    Subclasses define ``_advance(h)`` (one communication step of the model, with the
    slave's inputs) and ``_publish()`` (the model's outputs onto the slave). A failure at
    initialization or in a step is logged and refuses the following steps, never raised
    (module docstring).
    """

    def __init__(self, slave, interface, model):
        self.slave, self.parameters, self.model_class = slave, interface.parameters, model
        self.variables = FmuVariables(slave)
        self.variables.interface(interface)
        self.model = None
        self.variables.install_state(self, ("model",))

    def setup(self, start_time: float) -> None:
        self.variables.time = start_time

    def enter_initialization(self) -> None:
        self.variables.enter_initialization(self._initial_outputs)

    def _initial_outputs(self) -> dict[str, float]:
        """What :meth:`initialize` would publish, from a model of its own; the slave is left as it is."""
        saved_model = self.model
        try:
            self.model = self.model_class(self.variables.parameter_set(self.parameters))
            return self.variables.published(self._publish)
        finally:
            self.model = saved_model

    def initialize(self) -> None:
        self.variables.leave_initialization()
        outputs = self.variables.outputs()
        try:
            self.model = self.model_class(self.variables.build(self.parameters))
            self._publish()
        except Exception as error:  # no exception may reach pythonfmu (module docstring)
            self.model = None
            self.variables.fail(error)
            return
        if not self.variables.initialized_outputs_finite(outputs):
            self.model = None

    def step(self, current_time: float, step_size: float) -> bool:
        if self.model is None:
            return self.variables.refuse_step()
        model = self.model
        start = dict(model.__dict__)  # the model's attributes are immutable values: a shallow copy keeps them

        def advance():
            self._advance(step_size)
            self._publish()

        def undo():
            model.__dict__.clear()
            model.__dict__.update(start)

        return self.variables.guarded_step(current_time, step_size, advance, undo, start)


class SampledController(_ModelLife):
    """Life cycle of a force-controller slave around a sampled-data model (by composition).

    The model (``ehsfmu.models.control.HOSMC``, ``ehsfmu.models.backstepping.PIOBC``,
    ``ehsfmu.models.pi_control.PIForceController``) offers ``sample(y, reference) -> Vin`` and
    ``advance(h)``. At the end of initialization and of every doStep the inputs are
    sampled and Vin is computed; doStep first advances the model over the step with the
    previous sample. The slave has the interface's inputs
    (:data:`~ehsfmu.models.interfaces.CONTROLLER_INPUTS`), the output Vin and the
    diagnostic outputs after it, whose values ``publish(model)`` returns in order.

    Parameters
    ----------
    slave : pythonfmu.Fmi2Slave
    interface : ehsfmu.models.interfaces.Interface
    model : type
        The model class, built from the interface's parameter dataclass.
    publish : callable
        ``publish(model) -> tuple`` of the diagnostic values.
    warning : callable, optional
        ``warning(step_size, model) -> str | None``: the warning logged (once per initialization, after
        the first successful step it concerns) when the step lies outside the range the model was shown to
        hold at, or differs from the step the model was made for, as the native harness logs its model's
        step warning.
    """

    def __init__(self, slave, interface, model, publish, warning=None):
        self.publish = publish
        self.warning = warning
        self.warned = False
        self.names = [name for name, _, _ in interface.outputs[1:]]
        super().__init__(slave, interface, model)

    def initialize(self) -> None:
        self.warned = False
        super().initialize()

    def step(self, current_time: float, step_size: float) -> bool:
        done = super().step(current_time, step_size)
        if done and self.warning is not None and not self.warned and self.model is not None:
            message = self.warning(step_size, self.model)
            if message is not None:
                self.warned = True  # once: a host at its own fixed step would otherwise hear it every step
                self.slave.log(message, Fmi2Status.warning)
        return done

    def _advance(self, step_size: float) -> None:
        self.model.advance(step_size)

    def _publish(self) -> None:
        slave = self.slave
        slave.Vin = self.model.sample(slave.F_meas, (slave.F_ref, slave.dF_ref, slave.d2F_ref, slave.d3F_ref))
        for name, value in zip(self.names, self.publish(self.model)):
            setattr(slave, name, value)


class SteppedPlant(_ModelLife):
    """Life cycle of a plant slave around a stepping model (by composition).

    The model (``ehsfmu.models.plant.Plant``, ``ehsfmu.models.plant_hf.PlantHF``) is built from the
    parameter dataclass at the end of initialization and offers ``advance(h, Vin, d1, d2)``
    and ``outputs() -> dict``; the slave has the interface's inputs
    (:data:`~ehsfmu.models.interfaces.PLANT_INPUTS`) and outputs.
    """

    def _advance(self, step_size: float) -> None:
        slave = self.slave
        self.model.advance(step_size, slave.Vin, slave.d1, slave.d2)

    def _publish(self) -> None:
        for name, value in self.model.outputs().items():
            setattr(self.slave, name, value)


class SampledSensor(_ModelLife):
    """Life cycle of a sensor slave around a sampled model (by composition).

    The model (``ehsfmu.models.sensor.LoadCell``) offers ``advance(h)`` and ``sample(F) -> reading``
    and keeps the noise of its last sample as ``noise``. At the end of initialization and of
    every doStep the input ``F`` is sampled; the slave's outputs are ``F_meas`` (the reading)
    and ``noise``.
    """

    def _advance(self, step_size: float) -> None:
        self.model.advance(step_size)

    def _publish(self) -> None:
        slave = self.slave
        reading = self.model.sample(slave.F)
        slave.F_meas, slave.noise = reading, self.model.noise


def release_shipped_package(script: str) -> list[str]:
    """Forget the ``ehsfmu`` modules that were imported from the folder of ``script``.

    pythonfmu imports an FMU's script with the FMU's resources folder first on
    ``sys.path``, and Python then keeps the package under its name: the next pythonfmu
    FMU of the process would import its ``ehsfmu`` modules from this FMU's folder, which
    lacks nothing only as long as the importer keeps it (fmpy deletes it when the FMU is
    freed; the next FMU then fails to instantiate). Forgetting the names makes every FMU
    import the copy it ships. This FMU keeps running its own copy: its classes hold the
    modules, and nothing in the package imports after loading. An ``ehsfmu`` imported
    from elsewhere (the host's installation, a script run from the source tree) is left
    alone. ``sys.path`` is left as pythonfmu made it: pythonfmu runs the script a second
    time (compiled from its source, after the import), which needs the folder there.

    Parameters
    ----------
    script : str
        ``__file__`` of the adapter script, at the end of its imports.

    Returns
    -------
    list of str
        The module names forgotten.
    """
    folder = Path(script).resolve().parent
    shipped = [name for name, module in list(sys.modules.items())  # a copy: another thread may import meanwhile
               if (name == "ehsfmu" or name.startswith("ehsfmu."))
               and _inside(getattr(module, "__file__", None), folder)]
    for name in shipped:
        del sys.modules[name]
    return shipped


def _inside(file: str | None, folder: Path) -> bool:
    return file is not None and Path(file).resolve().is_relative_to(folder)
