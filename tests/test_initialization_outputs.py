"""Outputs in Initialization Mode: every FMU of every edition computes them from its inputs and parameters.

FMI lets an importer read the calculated outputs (the ``InitialUnknowns``) between
enterInitializationMode and exitInitializationMode, and importers that initialize a system
do so: they set every FMU's inputs from the outputs read there, then let all FMUs leave
initialization. Here each of the 24 FMUs (8 models, the pythonfmu edition and the native FMI
2.0 and 3.0 editions) is driven through fmpy: parameters and inputs set to values that are
not their defaults, every output read in initialization mode, then again after
exitInitializationMode; the two must be the same doubles. And a host of its own that runs
the ordinary sequence over a whole package gets the master's result bit for bit.
"""
from __future__ import annotations

import math
import shutil
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

from ehsfmu.cosim.instances import log_for, shared_callbacks
from doc_numbers import is_printed_as
from ehsfmu.cosim.master import CoSimulationError, gauss_seidel_order, parse_value, simulate_ssp
from ehsfmu.cosim.ssp import read_ssp
from ehsfmu.fmi.pythonfmu_edition import FMU_SCRIPTS

EDITIONS = {"pythonfmu": "fmus", "native": "fmus/native", "fmi3": "fmus/fmi3"}

#: Parameters whose defaults leave a plant at rest with zero outputs: other values make them compute.
STARTING_STATE = {"L0": 2e-3, "v0": 1e-2}


def _float_bits(values) -> list[int]:
    return np.asarray(values, dtype=np.float64).view(np.int64).tolist()


class Driven:
    """One FMU instance through fmpy's FMI 2.0 or 3.0 co-simulation class, with its messages."""

    def __init__(self, path, name: str):
        self.directory = extract(str(path))
        self.description = read_model_description(self.directory)
        self.fmi3 = self.description.fmiVersion.startswith("3")
        self.variables = {v.name: v for v in self.description.modelVariables if v.causality != "independent"}
        self.messages: list[tuple[int, str]] = []
        if self.fmi3:
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(guid=self.description.guid, unzipDirectory=self.directory,
                                 modelIdentifier=self.description.coSimulation.modelIdentifier, instanceName=name)

            def log_message(environment, status, category, message):
                self.messages.append((status, message.decode()))

            self.fmu.instantiate(loggingOn=True, logMessage=log_message)
        else:
            from fmpy.fmi2 import FMU2Slave

            self.fmu = FMU2Slave(guid=self.description.guid, unzipDirectory=self.directory,
                                 modelIdentifier=self.description.coSimulation.modelIdentifier, instanceName=name)

            self._log = log_for(name)  # fmpy's logger proxy is one per process: messages by instance name
            self.fmu.instantiate(loggingOn=True, callbacks=shared_callbacks())

    @property
    def errors(self) -> list[str]:
        """The messages logged with status Error."""
        logged = self.messages if self.fmi3 else [(status, message) for status, _, message in self._log]
        return [message for status, message in logged if status == 3]

    def names(self, causality: str) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == causality]

    def enter(self, t0: float = 0.0, stop: float = 1.0) -> None:
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=t0, stopTime=stop)
        else:
            self.fmu.setupExperiment(startTime=t0, stopTime=stop)
            self.fmu.enterInitializationMode()

    def get(self, names) -> list[float]:
        references = [self.variables[n].valueReference for n in names]
        return list(self.fmu.getFloat64(references) if self.fmi3 else self.fmu.getReal(references))

    def set(self, values: dict) -> None:
        for name, value in values.items():
            variable = self.variables[name]
            kind = variable.type
            if kind in ("Real", "Float64"):
                (self.fmu.setFloat64 if self.fmi3 else self.fmu.setReal)([variable.valueReference], [value])
            elif kind in ("Integer", "Int32", "Enumeration"):
                (self.fmu.setInt32 if self.fmi3 else self.fmu.setInteger)([variable.valueReference], [int(value)])
            else:
                self.fmu.setBoolean([variable.valueReference], [bool(value)])

    def do_step(self, t: float, h: float) -> None:
        self.fmu.doStep(t, h)

    def free(self) -> None:
        try:
            self.fmu.terminate()
        except FMICallException:
            pass
        self.fmu.freeInstance()
        shutil.rmtree(self.directory, ignore_errors=True)


def _fmu_path(built, edition: str, name: str):
    return built / EDITIONS[edition] / f"{name}.fmu"


def _other_parameters(fmu: Driven) -> dict:
    """Every Real parameter moved off its default (a nonzero one by 3 %, the starting state set), others kept."""
    values = {}
    for name in fmu.names("parameter"):
        variable = fmu.variables[name]
        if variable.type not in ("Real", "Float64"):
            continue
        start = float(variable.start)
        if name in STARTING_STATE:
            values[name] = STARTING_STATE[name]
        elif start != 0.0 and math.isfinite(start):
            values[name] = start * 1.03
    return values


def _inputs(fmu: Driven, scale: float = 1.0) -> dict:
    """Each input a distinct value that is not its default of 0."""
    return {name: scale * (37.5 + 11.0 * k) for k, name in enumerate(fmu.names("input"))}


EVERY_FMU = [(edition, name) for edition in EDITIONS for name in FMU_SCRIPTS]


@pytest.mark.parametrize("edition, name", EVERY_FMU, ids=[f"{e}-{n}" for e, n in EVERY_FMU])
def test_every_output_read_in_initialization_mode_is_its_value_after_initialization(built, edition, name):
    fmu = Driven(_fmu_path(built, edition, name), f"{name}_{edition}")
    try:
        outputs = fmu.names("output")
        fmu.enter()
        at_defaults = fmu.get(outputs)
        fmu.set(_other_parameters(fmu))
        fmu.set(_inputs(fmu))
        in_initialization = fmu.get(outputs)
        again = fmu.get(outputs)
        fmu.fmu.exitInitializationMode()
        after = fmu.get(outputs)
    finally:
        fmu.free()
    assert all(math.isfinite(v) for v in in_initialization)
    assert _float_bits(in_initialization) == _float_bits(after), dict(zip(outputs, zip(in_initialization, after)))
    assert _float_bits(again) == _float_bits(in_initialization)
    assert any(v != 0.0 for v in in_initialization), dict(zip(outputs, in_initialization))
    # computed from the values set, not from those at entering initialization mode
    assert _float_bits(at_defaults) != _float_bits(in_initialization)
    assert not fmu.errors


@pytest.mark.parametrize("edition, name", EVERY_FMU, ids=[f"{e}-{n}" for e, n in EVERY_FMU])
def test_the_initial_unknowns_declare_the_inputs_each_output_depends_on_in_initialization_mode(
        built, edition, name):
    """An output never changes with an input it is not declared to depend on, and does with one it is.

    A declaration may be wider than one parameter set needs (HOSMCController's Vin depends on
    F_meas in its sampled-data design only), so an output with declared inputs must change with
    at least one of them.
    """
    fmu = Driven(_fmu_path(built, edition, name), f"{name}_{edition}_deps")
    try:
        description = fmu.description
        dependencies = {}
        for unknown in description.initialUnknowns:
            dependencies[unknown.variable.name] = {v.name for v in unknown.dependencies}
        outputs, inputs = fmu.names("output"), fmu.names("input")
        assert set(dependencies) == set(outputs)
        assert all(fmu.variables[n].initial == "calculated" for n in outputs)
        fmu.enter()
        fmu.set(_other_parameters(fmu))
        base_inputs = _inputs(fmu)
        fmu.set(base_inputs)
        base = dict(zip(outputs, _float_bits(fmu.get(outputs))))
        moves = {output: set() for output in outputs}
        for changed in inputs:
            fmu.set({changed: base_inputs[changed] * 1.7 + 5.0})
            moved = dict(zip(outputs, _float_bits(fmu.get(outputs))))
            fmu.set({changed: base_inputs[changed]})
            for output in outputs:
                if moved[output] != base[output]:
                    moves[output].add(changed)
        assert dict(zip(outputs, _float_bits(fmu.get(outputs)))) == base  # the inputs back: the values back
        for output in outputs:
            declared = dependencies[output] & set(inputs)
            assert moves[output] <= declared, (output, moves[output], declared)
            assert bool(moves[output]) == bool(declared), (output, moves[output], declared)
    finally:
        fmu.free()


@pytest.mark.parametrize("edition", EDITIONS)
def test_a_parameter_out_of_range_is_an_error_of_the_get_in_initialization_mode(built, edition):
    fmu = Driven(_fmu_path(built, edition, "HOSMCController"), f"bad_{edition}")
    try:
        fmu.enter()
        fmu.set({"eps": -1.0, "F_ref": 1200.0})
        assert fmu.get(["eps", "F_ref"]) == [-1.0, 1200.0]  # parameters and inputs read as they are
        with pytest.raises(FMICallException):
            fmu.get(["Vin"])
        expected = ("the outputs cannot be computed in initialization mode: eps = -1.0 is invalid: "
                    "allowed range > 0, finite")
        assert expected in fmu.errors, fmu.errors
        fmu.set({"eps": 0.01})
        assert fmu.get(["Vin"])[0] != 0.0  # a valid value again: computed
        fmu.set({"eps": -1.0})
        with pytest.raises(FMICallException):
            fmu.fmu.exitInitializationMode()
        assert "eps = -1.0 is invalid: allowed range > 0, finite" in fmu.errors, fmu.errors
    finally:
        fmu.free()


# --- a host of its own: the ordinary initialization sequence over a package ----------------------------


def _ordinary_host(package, scenario: str, step: float, stop: float) -> dict[str, np.ndarray]:
    """Gauss-Seidel co-simulation of ``package`` by a host that initializes as FMI importers do.

    Every FMU enters initialization mode and gets the package's parameter bindings; then the
    inputs are set from the outputs read in initialization mode, pass after pass, until no
    value changes (a consistent initial point); then all FMUs leave initialization mode. In
    each step the FMUs step in the master's order, and as soon as one has stepped its outputs
    go to the inputs they feed: the first step of each FMU uses the inputs set in
    initialization mode. Returns every connector per communication point.
    """
    system = read_ssp(package, scenario)
    fmus, folder = {}, package.parent / f"host-{package.stem}"
    folder.mkdir(exist_ok=True)
    try:
        with zipfile.ZipFile(system.path) as archive:
            for component in system.components:
                target = folder / f"{component.name}.fmu"
                target.write_bytes(archive.read(component.source))
                fmus[component.name] = Driven(target, f"host_{component.name}")
        outgoing = {c.name: [] for c in system.components}
        for c in system.connections:
            outgoing[c.start_element].append(c)
        values = {}

        def read_and_pass_on(name):
            """Read ``name``'s outputs and set the inputs they feed; whether an input changed."""
            outputs = system.component(name).connector_names("output")
            values.update({f"{name}.{o}": v for o, v in zip(outputs, fmus[name].get(outputs))})
            changed = False
            for c in outgoing[name]:
                value = c.factor * values[f"{name}.{c.start_connector}"] + c.offset
                key = f"{c.end_element}.{c.end_connector}"
                if _float_bits([values.get(key, math.nan)]) != _float_bits([value]):
                    fmus[c.end_element].set({c.end_connector: value})
                    values[key], changed = value, True
            return changed

        for component in system.components:
            fmu = fmus[component.name]
            fmu.enter(system.start_time, stop)
            fmu.set({n: parse_value(fmu.variables[n].type, text, n) for n, (_, text) in component.parameters.items()})
            for name in component.connector_names("input"):
                values[f"{component.name}.{name}"] = fmu.get([name])[0]
        for _ in range(len(fmus) + 1):  # without an algebraic loop, one pass per FMU at most
            if not any([read_and_pass_on(c.name) for c in system.components]):
                break
        else:
            raise AssertionError("the initial values do not settle")
        for fmu in fmus.values():
            fmu.fmu.exitInitializationMode()
        initial = dict(values)
        assert not any([read_and_pass_on(c.name) for c in system.components])
        assert _float_bits(list(values.values())) == _float_bits(list(initial.values()))  # nothing moved at exit
        rows = [dict(values)]
        order = gauss_seidel_order(system)
        inputs = {name: [f"{name}.{i}" for i in system.component(name).connector_names("input")] for name in order}
        for k in range(int(round((stop - system.start_time) / step))):
            used = {}  # a row holds the inputs the step that ends at its time used, as the master's do
            for name in order:
                used.update({key: values[key] for key in inputs[name]})
                fmus[name].do_step(system.start_time + k * step, step)
                read_and_pass_on(name)
            rows.append({**values, **used})
    finally:
        for fmu in fmus.values():
            fmu.free()
        shutil.rmtree(folder, ignore_errors=True)
    return {key: np.array([row[key] for row in rows]) for key in rows[0]}


@pytest.mark.parametrize("edition", ["pythonfmu", "native", "fmi3"])
def test_a_host_running_the_ordinary_sequence_gets_the_masters_result(built, tmp_path, edition):
    """Bit for bit, but for the inputs the master sets in initialization mode before their source's output.

    The master sets the inputs once, in its stepping order: the plant's Vin there is still the
    start value when the controller computes its voltage. The plant's first step uses the
    controller's voltage in both (the master sets every input before a step).
    """
    folder = {"pythonfmu": built / "ssp", "native": built / "ssp" / "native", "fmi3": built / "ssp" / "fmi3"}[edition]
    package = tmp_path / "EHSForceControl.ssp"
    shutil.copy(folder / "EHSForceControl.ssp", package)
    step, stop = 1e-4, 0.02
    ours = simulate_ssp(package, "fig3", step=step, stop=stop)
    theirs = _ordinary_host(package, "fig3", step, stop)
    assert theirs["reference.F_ref"][0] == 1200.0  # docs/fmu-interfaces.md's examples
    assert is_printed_as(theirs["controller.Vin"][0], "0.0902"), theirs["controller.Vin"][0]
    assert theirs["plant.Vin"][0] == theirs["controller.Vin"][0]  # the plant's first step uses it
    system = read_ssp(package, "fig3")
    position = {name: k for k, name in enumerate(gauss_seidel_order(system))}
    set_before_their_source = {f"{c.end_element}.{c.end_connector}" for c in system.connections
                               if position[c.start_element] > position[c.end_element]}
    assert set_before_their_source == {"plant.Vin"}
    for column in ours.dtype.names[1:]:
        first = 1 if column in set_before_their_source else 0
        assert _float_bits(theirs[column][first:]) == _float_bits(ours[column][first:]), column
    assert np.abs(theirs["plant.F"]).max() > 1.0  # the plant moved: the comparison is not of zeros


@pytest.mark.parametrize("edition", ["pythonfmu", "native", "fmi3"])
def test_the_master_reports_a_parameter_out_of_range_at_exit_initialization_mode(built, edition):
    """The FMU refuses the outputs in initialization mode first; the master names the standard's call."""
    folder = {"pythonfmu": built / "ssp", "native": built / "ssp" / "native", "fmi3": built / "ssp" / "fmi3"}[edition]
    with pytest.raises(CoSimulationError) as failure:
        simulate_ssp(folder / "EHSForceControl.ssp", "fig3", {"controller.eps": -1.0}, step=1e-4, stop=1e-3)
    assert str(failure.value) == ("controller failed in exitInitializationMode at t = 0 s: eps = -1.0 is invalid: "
                                  "allowed range > 0, finite")
    assert failure.value.component == "controller"
