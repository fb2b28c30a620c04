"""The FMI 3.0 edition of the native FMUs (harness/fmi3.c and the FMI 3.0 descriptions).

Every FMU is built for FMI 3.0 and for FMI 2.0 from the same C files; the FMI 3.0 FMU must
validate (fmpy and the standard's XSDs), declare the FMI 2.0 FMU's variables, simulate to
bit-identical outputs, keep the statuses and messages of the core, and rebuild from its
``sources/``.
"""
from __future__ import annotations

import ctypes
import math
import shlex
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
lxml_etree = pytest.importorskip("lxml.etree")

from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi3 import (FMU3Slave, fmi3Boolean, fmi3ClockUpdateCallback, fmi3Discard, fmi3Error,  # noqa: E402
                       fmi3Float64, fmi3FMUState, fmi3Int64, fmi3LockPreemptionCallback, fmi3LogMessageCallback,
                       fmi3OK, fmi3UInt8, fmi3UnlockPreemptionCallback, fmi3ValueReference)
from fmpy.validation import validate_fmu  # noqa: E402

from ehsfmu.fmi.model_description import SI_UNITS  # noqa: E402
from ehsfmu.fmi.native_edition import (CFLAGS, NativeBuildError, build_native_fmu, find_compiler,  # noqa: E402
                                       guid_of)
from ehsfmu.models.interfaces import INTERFACES  # noqa: E402

#: The complete model files first: a failure there is this harness's, not a model file in progress.
COMPLETE = ("DisturbanceSource", "ForceReference", "HOSMCController")
NAMES = [*COMPLETE, *(name for name in INTERFACES if name not in COMPLETE)]
SCHEMAS = Path(fmpy.__file__).parent / "schema" / "fmi3"
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
STOP, INTERVAL = 0.01, 1e-4

#: Non-default parameters for a second comparison (Int32 and Boolean setters included).
PARAMETERS = {
    "ForceReference": {"mode": 1, "step_time": 0.002, "prefilter_bandwidth": 300.0},
    "HOSMCController": {"switching": 2, "saturate_output": True, "Vmax": 2.0, "observer": 1},
    "PIController": {"saturate_output": False, "Kp": 0.2},
    "PIOBCController": {"saturate_output": True, "Vmax": 1.0, "k1": 2.0},
    "EHSPlant": {"saturate_valve": True, "Vmax": 0.1},
    "DisturbanceSource": {"d1_amplitude": 1e3, "omega": 600.0},
    "EHSPlantHF": {"valve_dynamics": False},
    "LoadCell": {"noise_std": 0.5, "seed": 9, "delay_samples": 3, "resolution": 0.25, "filter_cutoff": 200.0},
}


# ---- the FMUs, built once per session ----

@pytest.fixture(scope="session")
def build(tmp_path_factory):
    """``build(name, version=3)``: the native FMU of one version (built on first use, cached).

    Each FMU is built on its own, so a model file that does not compile fails only its tests.
    """
    if find_compiler() is None:
        pytest.skip("no C compiler")
    root = tmp_path_factory.mktemp("fmi3_edition")
    cache: dict = {}

    def get(name: str, version: int = 3) -> Path:
        key = (name, version)
        if key not in cache:
            try:
                cache[key] = build_native_fmu(name, root / f"fmi{version}", version)
            except NativeBuildError as error:
                cache[key] = error
        if isinstance(cache[key], NativeBuildError):
            pytest.fail(f"{name} does not build for FMI {version}.0:\n{cache[key]}")
        return cache[key]

    return get


@pytest.fixture(scope="session")
def unzipped(build, tmp_path_factory):
    """``unzipped(name)``: the extracted FMI 3.0 FMU (one folder per FMU, shared)."""
    cache: dict = {}

    def get(name: str) -> str:
        if name not in cache:
            cache[name] = extract(str(build(name)), str(tmp_path_factory.mktemp(f"unzipped_{name}")))
        return cache[name]

    return get


# ---- helpers ----

def references(description) -> dict:
    return {v.name: v.valueReference for v in description.modelVariables}


def input_signals(name: str):
    """Smooth, non-trivial inputs of the FMU on the output grid (None for sources)."""
    inputs = [signal[0] for signal in INTERFACES[name].signals if signal[1] == "input"]
    if not inputs:
        return None
    t = np.linspace(0.0, STOP, round(STOP / INTERVAL) + 1)
    w = 2 * math.pi * 20.0
    shapes = {"F_meas": 1500 * np.sin(w * t + 0.2), "F_ref": 1500 * np.sin(w * t),
              "dF_ref": 1500 * w * np.cos(w * t), "d2F_ref": -1500 * w ** 2 * np.sin(w * t),
              "d3F_ref": -1500 * w ** 3 * np.cos(w * t), "Vin": 0.3 * np.sin(2 * math.pi * 30.0 * t),
              "d1": 1e4 * np.cos(2 * math.pi * 10.0 * t), "d2": 1e3 * np.cos(2 * math.pi * 10.0 * t),
              "F": 1500 * np.sin(w * t + 0.1)}
    signals = np.zeros(len(t), dtype=[("time", np.float64)] + [(n, np.float64) for n in inputs])
    signals["time"] = t
    for n in inputs:
        signals[n] = shapes[n]
    return signals


def assert_bit_identical(a, b):
    assert a.dtype.names == b.dtype.names
    for column in a.dtype.names:
        x, y = np.ascontiguousarray(a[column]), np.ascontiguousarray(b[column])
        assert x.shape == y.shape, column
        assert np.array_equal(x.view(np.uint8), y.view(np.uint8)), f"{column}: {x} != {y}"


def simulate(path, name, start_values=None):
    """fmpy's simulation on the output grid; stopped (short result) if the time stops advancing.

    fmpy's FMI 2.0 loop retries a discarded step forever (it ends only if the FMU asks to
    terminate), hence the guard on the number of steps.
    """
    steps = []

    def step_finished(time, recorder):
        steps.append(time)
        return len(steps) <= 2 * round(STOP / INTERVAL)

    return simulate_fmu(str(path), stop_time=STOP, output_interval=INTERVAL, input=input_signals(name),
                        start_values=start_values or {}, step_finished=step_finished)


class Slave:
    """An FMI 3.0 instance through fmpy's FMU3Slave, with the logged messages and raw statuses."""

    def __init__(self, unzip_directory: str, **instantiate):
        self.description = read_model_description(unzip_directory)
        self.vr = references(self.description)
        self.messages: list[tuple[int, str, str]] = []
        self.fmu = FMU3Slave(guid=self.description.guid, unzipDirectory=unzip_directory,
                             modelIdentifier=self.description.coSimulation.modelIdentifier, instanceName="test")
        self.fmu.instantiate(logMessage=self._log, **instantiate)
        self.t = 0.0

    def _log(self, environment, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def call(self, function, *args) -> int:
        """The status of one FMI call (fmpy raises above fmi3Warning)."""
        try:
            return getattr(self.fmu, function)(self.fmu.component, *args)
        except FMICallException as error:
            return error.status

    def status(self, method, *args) -> int:
        try:
            result = getattr(self.fmu, method)(*args)
            return fmi3OK if result is None else result
        except FMICallException as error:
            return error.status

    def last(self) -> str:
        return self.messages[-1][2] if self.messages else ""

    def initialize(self, parameters=None, start_time=0.0) -> int:
        self.fmu.enterInitializationMode(startTime=start_time)
        for name, value in (parameters or {}).items():
            self.set(name, value)
        self.t = start_time
        return self.status("exitInitializationMode")

    def set(self, name: str, value) -> int:
        variable = next(v for v in self.description.modelVariables if v.name == name)
        setter = {"Float64": "setFloat64", "Int32": "setInt32", "Boolean": "setBoolean"}[variable.type]
        return self.status(setter, [variable.valueReference], [value])

    def get(self, names) -> list[float]:
        return self.fmu.getFloat64([self.vr[n] for n in names])

    def step(self, h: float, t: float | None = None) -> tuple[int, float, tuple[bool, bool, bool]]:
        """One doStep: its status, lastSuccessfulTime and the three flags."""
        flags = [fmi3Boolean(True) for _ in range(3)]
        last = fmi3Float64(-1.0)
        start = self.t if t is None else t
        status = self.call("fmi3DoStep", start, h, fmi3Boolean(False), *(ctypes.byref(f) for f in flags),
                           ctypes.byref(last))
        if status <= fmi3Discard and last.value == start + h:
            self.t = start + h
        return status, last.value, tuple(f.value for f in flags)

    @property
    def outputs(self) -> list[str]:
        return [v.name for v in self.description.modelVariables if v.causality == "output"]

    def free(self):
        self.fmu.fmi3FreeInstance(self.fmu.component)


@pytest.fixture
def slave(unzipped):
    made = []

    def make(name: str, **instantiate) -> Slave:
        made.append(Slave(unzipped(name), **instantiate))
        return made[-1]

    yield make
    for s in made:
        s.free()


# ---- validation and descriptions ----

@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validates_the_fmu(build, name):
    assert validate_fmu(str(build(name))) == []


@pytest.mark.parametrize("name", NAMES)
def test_descriptions_validate_against_the_fmi3_schemas(build, name):
    with zipfile.ZipFile(build(name)) as archive:
        for member, xsd in (("modelDescription.xml", "fmi3ModelDescription.xsd"),
                            ("sources/buildDescription.xml", "fmi3BuildDescription.xsd")):
            schema = lxml_etree.XMLSchema(file=str(SCHEMAS / xsd))
            document = lxml_etree.fromstring(archive.read(member))
            assert schema.validate(document), f"{member}: {schema.error_log}"


@pytest.mark.parametrize("name", NAMES)
def test_build_description_lists_every_c_file_and_the_flags(build, name):
    with zipfile.ZipFile(build(name)) as archive:
        root = lxml_etree.fromstring(archive.read("sources/buildDescription.xml"))
        c_files = sorted(Path(n).name for n in archive.namelist() if n.startswith("sources/") and n.endswith(".c"))
    assert root.get("fmiVersion") == "3.0"
    (configuration,) = root.findall("BuildConfiguration")
    assert configuration.get("modelIdentifier") == name
    (files,) = configuration.findall("SourceFileSet")
    assert files.get("language") == "C99"
    assert files.get("compilerOptions").split() == list(CFLAGS)
    assert sorted(f.get("name") for f in files.findall("SourceFile")) == c_files
    assert [d.get("name") for d in files.findall("IncludeDirectory")] == ["."]
    assert f"{name}_model.c" in c_files and "fmi3.c" in c_files and "fmi2.c" not in c_files


@pytest.mark.parametrize("name", NAMES)
def test_model_description_attributes(build, name):
    description = read_model_description(str(build(name)))
    interface = INTERFACES[name]
    assert description.fmiVersion == "3.0"
    assert description.guid == guid_of(interface)  # the instantiation token
    assert description.modelName == name and description.description == interface.description
    assert description.variableNamingConvention == "structured"
    assert description.modelExchange is None and description.scheduledExecution is None
    cs = description.coSimulation
    assert cs.modelIdentifier == name
    assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate  # fmpy keeps the FMI 2.0 spelling
    assert not cs.hasEventMode and not cs.needsExecutionTool and not cs.canBeInstantiatedOnlyOncePerProcess
    assert not cs.providesIntermediateUpdate and not cs.canReturnEarlyAfterIntermediateUpdate
    with zipfile.ZipFile(build(name)) as archive:
        root = lxml_etree.fromstring(archive.read("modelDescription.xml"))
    categories = [(c.get("name"), c.get("description")) for c in root.find("LogCategories")]
    assert [c[0] for c in categories] == ["logStatusWarning", "logStatusDiscard", "logStatusError",
                                          "logStatusFatal", "logAll"]
    assert all("fmi2" not in c[1] for c in categories)
    # the units: SI base units as in the FMI 2.0 description
    for unit in root.find("UnitDefinitions"):
        base = unit.find("BaseUnit")
        exponents = tuple(int(base.get(k, "0")) for k in ("kg", "m", "s", "A"))
        assert exponents == SI_UNITS[unit.get("name")]


@pytest.mark.parametrize("name", NAMES)
def test_variables_are_the_fmi2_fmus(build, name):
    fmi2 = read_model_description(str(build(name, 2)))
    fmi3 = read_model_description(str(build(name)))
    interface = INTERFACES[name]
    (independent,) = [v for v in fmi3.modelVariables if v.causality == "independent"]
    assert (independent.name, independent.type, independent.valueReference, independent.start) == \
        ("time", "Float64", len(interface.variables()), None)
    variables3 = [v for v in fmi3.modelVariables if v.causality != "independent"]

    def row(v, type_map=None):
        return (v.name, v.valueReference, v.causality, v.variability, (type_map or {}).get(v.type, v.type),
                v.unit, v.description, v.start, v.initial)

    assert [row(v) for v in variables3] == [row(v, TYPES) for v in fmi2.modelVariables]
    expected = [(v.name, reference, v.causality, v.variability, TYPES[v.type], v.unit or None, v.description)
                for reference, v in enumerate(interface.variables())]
    assert [row(v)[:7] for v in variables3] == expected
    for v3, v in zip(variables3, interface.variables()):
        if v.causality == "output":  # calculated at initialization: no start value
            assert v3.start is None and v3.initial == "calculated", v.name
            continue
        start = {"true": True, "false": False}.get(v3.start, v3.start)
        assert type(v.start)(float(start) if v.type == "Real" else start) == v.start, v.name
    assert [u.variable.valueReference for u in fmi3.outputs] == \
        [v.valueReference for v in variables3 if v.causality == "output"]
    assert all(u.dependencies == [] for u in fmi3.outputs)
    assert [(u.variable.name, [d.name for d in u.dependencies]) for u in fmi3.initialUnknowns] == \
        [(u.variable.name, [d.name for d in u.dependencies]) for u in fmi2.initialUnknowns]
    assert {u.name for u in fmi3.unitDefinitions} == {u.name for u in fmi2.unitDefinitions} | {"s"}


# ---- simulation: the FMI 3.0 FMU computes what the FMI 2.0 FMU computes ----

@pytest.mark.parametrize("name", NAMES)
def test_simulation_is_bit_identical_to_fmi2(build, name):
    fmi2, fmi3 = simulate(build(name, 2), name), simulate(build(name), name)
    assert len(fmi3) == round(STOP / INTERVAL) + 1
    assert_bit_identical(fmi2, fmi3)
    assert any(np.any(fmi3[c] != 0.0) for c in fmi3.dtype.names[1:]), "trivial outputs: nothing compared"


@pytest.mark.parametrize("name", NAMES)
def test_simulation_with_parameters_is_bit_identical_to_fmi2(build, name):
    parameters = PARAMETERS[name]
    fmi2, fmi3 = (simulate(build(name, 2), name, parameters), simulate(build(name), name, parameters))
    assert_bit_identical(fmi2, fmi3)
    assert any(not np.array_equal(simulate(build(name), name)[c], fmi3[c]) for c in fmi3.dtype.names[1:]), \
        "the parameters changed nothing"


#: The sampled-data design of HOSMCController (design = 1), with its options off the defaults.
SAMPLED_DESIGN = [{"design": 1},
                  {"design": 1, "reference_derivatives": 2, "valve_bandwidth": 600.0, "implicit_switching_gain": 50.0,
                   "saturate_output": True, "Vmax": 2.0, "observer": 1}]


@pytest.mark.parametrize("parameters", SAMPLED_DESIGN, ids=["design1", "design1-options"])
def test_the_sampled_design_is_bit_identical_to_fmi2(build, parameters):
    """HOSMCController with design = 1 (sampled_control.c): the FMI 3.0 build computes what the FMI 2.0 build
    computes, and not what design 0 computes."""
    name = "HOSMCController"
    fmi2, fmi3 = simulate(build(name, 2), name, parameters), simulate(build(name), name, parameters)
    assert len(fmi3) == round(STOP / INTERVAL) + 1
    assert_bit_identical(fmi2, fmi3)
    assert not np.array_equal(simulate(build(name), name)["Vin"], fmi3["Vin"]), "design = 1 changed nothing"


# ---- instantiation ----

def test_instantiation_checks_the_token_and_refuses_event_mode(unzipped):
    directory = unzipped("HOSMCController")
    description = read_model_description(directory)
    messages = []

    def log(environment, status, category, message):
        messages.append((status, category.decode(), message.decode()))

    fmu = FMU3Slave(guid="{not-the-token}", unzipDirectory=directory, modelIdentifier="HOSMCController")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=log)
    assert messages[-1] == (fmi3Error, "logStatusError", "fmi3InstantiateCoSimulation: the instantiation token "
                            f"is not this FMU's ({description.guid})")

    fmu = FMU3Slave(guid=description.guid, unzipDirectory=directory, modelIdentifier="HOSMCController")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=log, eventModeUsed=True)
    assert messages[-1][2] == ("fmi3InstantiateCoSimulation: eventModeUsed = true, but HOSMCController has no "
                               "event mode (hasEventMode = false)")

    callback = fmi3LogMessageCallback(log)
    for function, extra in (("fmi3InstantiateModelExchange", ()),
                            ("fmi3InstantiateScheduledExecution",
                             (fmi3ClockUpdateCallback(), fmi3LockPreemptionCallback(),
                              fmi3UnlockPreemptionCallback()))):
        instance = getattr(fmu, function)(b"me", description.guid.encode(), b"", False, False, None, callback, *extra)
        assert not instance
        assert messages[-1] == (fmi3Error, "logStatusError", "HOSMCController supports co-simulation only")

    fmu.instantiate(logMessage=log, earlyReturnAllowed=True)  # early return may be allowed: never used
    fmu.fmi3FreeInstance(fmu.component)


def test_version_and_exported_symbols(build, unzipped):
    directory = Path(unzipped("HOSMCController"))
    library = directory / "binaries" / "x86_64-linux" / "HOSMCController.so"
    slave = Slave(str(directory))
    try:
        assert slave.fmu.getVersion() == "3.0"
    finally:
        slave.free()
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    run = subprocess.run([nm, "-D", "--defined-only", str(library)], capture_output=True, text=True, check=True)
    exported = sorted(line.split()[-1] for line in run.stdout.splitlines() if line.split()[-2] in "TDBR")
    bound = sorted(n for n in dir(FMU3Slave) if n.startswith("fmi3"))
    assert exported == bound  # exactly the functions fmpy binds, nothing else


# ---- statuses and messages (fmi3Error / fmi3Discard through FMU3Slave) ----

def test_bad_parameter_fails_initialization_and_every_step(slave):
    s = slave("HOSMCController")
    assert s.set("eps", -1.0) == fmi3OK
    assert s.initialize() == fmi3Error
    assert s.messages[-1] == (fmi3Error, "logStatusError", "eps = -1.0 is invalid: allowed range > 0, finite")
    for _ in range(2):
        status, last, flags = s.step(1e-4)
        assert status == fmi3Error and last == 0.0 and flags == (False, False, False)
        assert s.last() == "cannot step: initialization failed: eps = -1.0 is invalid: allowed range > 0, finite"


def test_bad_parameter_set_in_initialization_mode(slave):
    s = slave("HOSMCController")
    assert s.initialize({"eps": -1.0}) == fmi3Error
    assert s.last() == "eps = -1.0 is invalid: allowed range > 0, finite"


def test_invalid_integer_choice_fails_initialization(slave):
    s = slave("HOSMCController")
    assert s.initialize({"switching": 7}) == fmi3Error
    assert s.last().startswith("switching = 7 is invalid: allowed")


def test_parameter_set_after_initialization_is_refused_and_kept(slave):
    s = slave("HOSMCController")
    assert s.initialize() == fmi3OK
    before = s.get(["eps"])
    assert s.set("eps", 2.0) == fmi3Error
    assert s.last().startswith("parameter eps is fixed: it cannot change after initialization (value 2.0 ignored")
    assert s.get(["eps"]) == before
    assert s.set("saturate_output", True) == fmi3Error
    assert s.last().startswith("parameter saturate_output is fixed")
    assert s.set("switching", 1) == fmi3Error
    assert s.last().startswith("parameter switching is fixed")
    assert s.step(1e-4)[0] == fmi3OK  # the instance stays usable


def test_nan_input_is_refused(slave):
    s = slave("HOSMCController")
    assert s.initialize() == fmi3OK
    assert s.step(1e-4)[0] == fmi3OK
    assert s.set("F_meas", float("nan")) == fmi3OK
    status, last, _ = s.step(1e-4)
    assert status == fmi3Error and last == 1e-4
    assert s.last() == "input F_meas = nan is invalid: allowed range finite"
    assert s.set("F_meas", 0.0) == fmi3OK
    assert s.step(1e-4)[0] == fmi3OK


@pytest.mark.parametrize("h, text", [(0.0, "0.0"), (-1e-3, "-0.001"), (float("inf"), "inf"),
                                     (float("nan"), "nan")])
def test_bad_step_size_is_refused(slave, h, text):
    s = slave("DisturbanceSource")
    assert s.initialize() == fmi3OK
    status, last, _ = s.step(h)
    assert status == fmi3Error and last == 0.0
    assert s.last() == f"communication step size = {text} is invalid: allowed range > 0, finite"
    assert s.step(1e-4)[0] == fmi3OK


def test_step_from_another_time_is_refused(slave):
    s = slave("DisturbanceSource")
    assert s.initialize(start_time=0.5) == fmi3OK
    status, last, _ = s.step(1e-3, t=0.0)
    assert status == fmi3Error and last == 0.5
    assert s.last() == "doStep at t = 0.0 s, but the FMU is at t = 0.5 s"
    assert s.step(1e-3)[0] == fmi3OK and s.t == 0.501


def test_plant_discards_a_failing_step_and_keeps_its_state(slave):
    s = slave("EHSPlant")
    assert s.initialize() == fmi3OK
    assert s.set("Vin", 1e6) == fmi3OK
    h = 1e-4
    for _ in range(10000):
        before = s.get(s.outputs)
        start = s.t
        status, last, flags = s.step(h)
        if status != fmi3OK:
            break
        assert last == start + h
    else:
        pytest.fail("no discard with Vin = 1e6")
    assert status == fmi3Discard and flags == (False, True, False)  # terminateSimulation: it cannot go on
    assert last == start  # lastSuccessfulTime: the step's start
    assert s.messages[-1][:2] == (fmi3Discard, "logStatusDiscard") and "chamber volume" in s.last()
    after = s.get(s.outputs)
    assert all(math.isfinite(x) for x in after) and after == before
    assert s.fmu.getFloat64([s.vr["time"]]) == [start]
    # the importer may retry from the step's start with a smaller step
    assert s.step(h / 1000)[0] in (fmi3OK, fmi3Discard)


def test_life_cycle_errors_name_the_function(slave):
    s = slave("DisturbanceSource")
    assert s.status("exitInitializationMode") == fmi3Error
    assert s.last() == "fmi3ExitInitializationMode is not allowed when the FMU is instantiated"
    assert s.status("enterStepMode") == fmi3Error
    assert s.initialize() == fmi3OK
    assert s.status("enterStepMode") == fmi3OK
    assert s.status("enterInitializationMode") == fmi3Error
    assert s.last() == "fmi3EnterInitializationMode is not allowed when the FMU is stepping"
    assert s.status("terminate") == fmi3OK
    assert s.set("d1_amplitude", 1.0) == fmi3Error
    assert s.last() == "fmi3SetFloat64 is not allowed when the FMU is terminated"
    assert s.status("reset") == fmi3OK
    assert s.set("d1_amplitude", 1.0) == fmi3OK and s.initialize() == fmi3OK and s.step(1e-3)[0] == fmi3OK


def test_start_time_must_be_finite(slave):
    s = slave("DisturbanceSource")
    assert s.status("enterInitializationMode", None, float("inf")) == fmi3Error
    assert s.last() == "start time = inf is invalid: allowed range finite"


# ---- variable access ----

def test_values_must_match_value_references(slave):
    s = slave("HOSMCController")
    vr = (fmi3ValueReference * 2)(s.vr["eps"], s.vr["Vin"])
    values = (fmi3Float64 * 3)()
    assert s.call("fmi3GetFloat64", vr, 2, values, 3) == fmi3Error
    assert s.last() == "fmi3GetFloat64: 3 values for 2 value references (every variable of this FMU is a scalar)"
    assert s.call("fmi3SetFloat64", vr, 2, values, 1) == fmi3Error
    booleans = (fmi3Boolean * 2)()
    assert s.call("fmi3GetBoolean", vr, 1, booleans, 2) == fmi3Error
    assert s.call("fmi3GetFloat64", vr, 2, values, 2) == fmi3OK


def test_int32_and_boolean_round_trip(slave):
    s = slave("HOSMCController")
    names = ["saturate_output", "sampling_compensation"]
    refs = [s.vr[n] for n in names]
    assert s.fmu.getBoolean(refs) == [False, False]
    s.fmu.setBoolean(refs, [True, False])
    assert s.fmu.getBoolean(refs) == [True, False]
    s.fmu.setBoolean(refs[::-1], [True, False])
    assert s.fmu.getBoolean(refs) == [False, True]
    s.fmu.setInt32([s.vr["switching"], s.vr["observer"]], [2, 1])
    assert s.fmu.getInt32([s.vr["switching"], s.vr["observer"]]) == [2, 1]
    # the core's type check
    assert s.status("getInt32", [s.vr["saturate_output"]]) == fmi3Error
    assert s.last() == f"variable saturate_output (value reference {s.vr['saturate_output']}) is Boolean, not Integer"
    assert s.status("getFloat64", [999]) == fmi3Error and s.last() == "no variable has value reference 999"


def test_many_booleans_pass_the_fixed_buffer(slave):
    s = slave("EHSPlantHF")
    names = ["valve_dynamics", "linear_flow", "start_at_rest"]
    refs = [s.vr[n] for n in names] * 30  # 90 values: several chunks of the stack buffer
    pattern = [bool(i % 3 == 2) for i in range(len(refs))]  # the last write of each variable wins
    s.fmu.setBoolean(refs, pattern)
    assert s.fmu.getBoolean(refs) == pattern


def test_time_is_the_independent_variable(slave):
    s = slave("DisturbanceSource")
    time_vr = s.vr["time"]
    assert time_vr == len(INTERFACES["DisturbanceSource"].variables())
    assert s.initialize(start_time=0.25) == fmi3OK
    assert s.step(1e-3)[0] == fmi3OK
    values = s.fmu.getFloat64([s.vr["d1"], time_vr, s.vr["d2"], time_vr])
    assert values[1] == values[3] == 0.251 and values[0] == s.get(["d1"])[0]
    assert s.status("setFloat64", [time_vr], [1.0]) == fmi3Error
    assert s.last() == f"variable time (value reference {time_vr}) is the independent variable: it cannot be set"
    assert s.fmu.getFloat64([time_vr]) == [0.251]


def test_types_without_variables(slave):
    s = slave("HOSMCController")
    empty = (fmi3ValueReference * 0)()
    refs = (fmi3ValueReference * 1)(0)
    assert s.call("fmi3GetInt64", empty, 0, (fmi3Int64 * 0)(), 0) == fmi3OK
    assert s.call("fmi3GetUInt8", refs, 1, (fmi3UInt8 * 1)(), 1) == fmi3Error
    assert s.last() == "no UInt8 variable has value reference 0"
    assert s.status("getString", [3]) == fmi3Error and s.last() == "no String variable has value reference 3"
    assert s.status("setFloat32", [0], [1.0]) == fmi3Error and s.last() == "no Float32 variable has value reference 0"


@pytest.mark.parametrize("function, args", [
    ("fmi3EnterEventMode", ()), ("fmi3EnterConfigurationMode", ()), ("fmi3EvaluateDiscreteStates", ()),
    ("fmi3EnterContinuousTimeMode", ()), ("fmi3SetTime", (0.0,)),
    ("fmi3GetNumberOfContinuousStates", (ctypes.byref(ctypes.c_size_t()),)),
    ("fmi3ActivateModelPartition", (0, 0.0)),
])
def test_unsupported_functions_are_errors(slave, function, args):
    s = slave("DisturbanceSource")
    assert s.call(function, *args) == fmi3Error
    assert s.messages[-1][:2] == (fmi3Error, "logStatusError")
    assert function in s.last() and "is not supported by this FMU" in s.last()


# ---- FMU states ----

def _run(s: Slave, steps: int, h: float = 1e-4):
    for _ in range(steps):
        assert s.step(h)[0] == fmi3OK
    return s.get(s.outputs)


def bits(values):
    return np.array(values, dtype=np.float64).view(np.uint64).tolist()


@pytest.mark.parametrize("name", ["HOSMCController", "EHSPlant", "PIOBCController"])
def test_fmu_state_round_trip_is_bit_identical(slave, name):
    s = slave(name)
    assert s.initialize() == fmi3OK
    for n in s.description.modelVariables:
        if n.causality == "input":
            s.set(n.name, 0.1 * (1 + n.valueReference))
    _run(s, 20)
    state = s.fmu.getFMUState()
    t0, saved = s.t, s.get(s.outputs)
    later = _run(s, 30)
    assert bits(later) != bits(saved)
    s.fmu.setFMUState(state)
    s.t = t0
    assert bits(s.get(s.outputs)) == bits(saved)
    assert s.fmu.getFloat64([s.vr["time"]]) == [t0]
    assert bits(_run(s, 30)) == bits(later)

    # serialized, then deserialized into a new state of another instance
    data = s.fmu.serializeFMUState(state)
    s.fmu.freeFMUState(state)
    other = slave(name)
    restored = other.fmu.deserializeFMUState(data)
    other.fmu.setFMUState(restored)
    other.t = t0
    assert bits(other.get(other.outputs)) == bits(saved)
    assert bits(_run(other, 30)) == bits(later)
    # deserialized into an existing state (of this instance: a state belongs to the instance that made it)
    mine = s.fmu.getFMUState()
    s.fmu.deserializeFMUState(data, mine)
    s.fmu.setFMUState(mine)
    assert bits(s.get(s.outputs)) == bits(saved)
    s.fmu.freeFMUState(mine)
    other.fmu.freeFMUState(restored)


def test_serialized_state_of_another_model_is_refused(slave):
    plant, controller = slave("EHSPlant"), slave("HOSMCController")
    state = plant.fmu.getFMUState()
    data = plant.fmu.serializeFMUState(state)
    plant.fmu.freeFMUState(state)
    with pytest.raises(FMICallException):
        controller.fmu.deserializeFMUState(data)
    assert controller.last().startswith(f"the serialized FMU state ({len(data)} bytes) is not a state of "
                                        "HOSMCController")
    buffer = ctypes.create_string_buffer(4)
    assert controller.call("fmi3SerializeFMUState", controller.fmu.getFMUState(),
                           ctypes.cast(buffer, ctypes.POINTER(ctypes.c_uint8)), 4) == fmi3Error
    assert "bytes given" in controller.last()
    assert controller.call("fmi3SetFMUState", fmi3FMUState()) == fmi3Error
    assert controller.last() == "fmi3SetFMUState: no state given"


# ---- a build from the FMU's sources/ ----

def _with_binary(build, name, tmp_path, compile_command) -> Path:
    """A copy of the FMU (extracted) whose binary was compiled from its sources/ by ``compile_command``."""
    unzipped = Path(extract(str(build(name)), str(tmp_path / "fmu")))
    sources = tmp_path / "sources"
    shutil.copytree(unzipped / "sources", sources)
    run = subprocess.run(compile_command(sources), cwd=sources, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    binary = unzipped / "binaries" / "x86_64-linux" / f"{name}.so"
    rebuilt = sources / f"{name}.so"
    assert rebuilt.is_file()
    binary.unlink()
    shutil.copy(rebuilt, binary)
    return unzipped


def _readme_command(name):
    def command(sources: Path):
        text = (sources / "README.txt").read_text()
        (line,) = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("cc -shared")]
        words = shlex.split(line)
        assert words[-3:-1] == ["-o", f"{name}.so"]
        return [find_compiler(), *words[1:]]
    return command


def _build_description_command(name):
    def command(sources: Path):
        root = lxml_etree.parse(str(sources / "buildDescription.xml")).getroot()
        (files,) = root.find("BuildConfiguration").findall("SourceFileSet")
        return [find_compiler(), "-shared", *files.get("compilerOptions").split(),
                *(f"-I{d.get('name')}" for d in files.findall("IncludeDirectory")),
                *(f.get("name") for f in files.findall("SourceFile")), "-o", f"{name}.so",
                *(f"-l{lib.get('name')}" for lib in root.find("BuildConfiguration").findall("Library"))]
    return command


@pytest.mark.parametrize("name", ["HOSMCController", "EHSPlant"])
@pytest.mark.parametrize("how", ["README.txt", "buildDescription.xml"])
def test_source_build_gives_identical_outputs(build, tmp_path, name, how):
    command = _readme_command(name) if how == "README.txt" else _build_description_command(name)
    rebuilt = _with_binary(build, name, tmp_path, command)
    assert validate_fmu(str(rebuilt)) == []
    assert_bit_identical(simulate(build(name), name), simulate(rebuilt, name))
