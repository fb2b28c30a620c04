"""Tier 3: what hosts and fuzzing found at the edges of the native harness, on both FMI versions.

Each test drives a native FMU built from this checkout (FMI 2.0 and FMI 3.0, through fmpy's
``FMU2Slave``/``FMU3Slave`` or ``simulate_fmu``) and, where the same input reaches it, the
pythonfmu edition's adapter in-process:

- a host that retries a discarded step is not left looping (fmpy's ``simulate_fmu`` ends);
- the sub-steps of one doStep are bounded in every sub-stepping model;
- a step may not end at an infinite time or past a defined stop time;
- a signal of a huge argument, an output that is not finite: never OK;
- terminate once, after initialization; an instance name is required;
- FMU states belong to their instance and are freed with it; a deserialized state is checked.
"""
from __future__ import annotations

import ctypes
import math
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import initialized_adapter as _slave
from conftest import load_adapter

from ehsfmu.fmi.native_edition import build_native_fmu, find_compiler
from ehsfmu.models.integrators import MAX_SUBSTEPS

pytestmark = [pytest.mark.fmu, pytest.mark.skipif(find_compiler() is None, reason="no C compiler: no native edition")]

VERSIONS = (2, 3)
OK, DISCARD, ERROR = 0, 2, 3
DBL_MAX = sys.float_info.max
#: The models that sub-step a communication step (max_step), with their inputs held.
SUBSTEPPING = ("EHSPlant", "EHSPlantHF", "HOSMCController", "PIOBCController")


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    """``native(name, version)``: the path of the native FMU, built once per module."""
    folder = tmp_path_factory.mktemp("native_robustness")
    built = {}

    def path(name: str, version: int) -> Path:
        if (name, version) not in built:
            built[name, version] = build_native_fmu(name, folder / f"fmi{version}", version)
        return built[name, version]

    return path


class Native:
    """One instance of a native FMU driven call by call; every call returns its status, the log is kept."""

    count = 0

    def __init__(self, path: Path, version: int, name: str | None = None):
        from fmpy import extract, read_model_description

        description = read_model_description(str(path))
        self.version = version
        self.refs = {v.name: v.valueReference for v in description.modelVariables}
        self.types = {v.name: v.type for v in description.modelVariables}
        self.outputs = [v.name for v in description.modelVariables if v.causality == "output"]
        self.log: list[tuple[int, str]] = []
        Native.count += 1
        self.name = name or f"robust{Native.count}"
        identifier = description.coSimulation.modelIdentifier
        unzipped = extract(str(path))
        if version == 2:
            from fmpy.fmi2 import FMU2Slave

            from ehsfmu.cosim.instances import log_for, shared_callbacks

            self.fmu = FMU2Slave(guid=description.guid, unzipDirectory=unzipped, modelIdentifier=identifier,
                                 instanceName=self.name)
            self._fmi2_log = log_for(self.name)
            self.callbacks = shared_callbacks()
            self.fmu.instantiate(loggingOn=False, callbacks=self.callbacks)
        else:
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(guid=description.guid, unzipDirectory=unzipped, modelIdentifier=identifier,
                                 instanceName=self.name)

            def log_message(environment, status, category, message):
                self.log.append((status, message.decode(errors="replace")))

            self.fmu.instantiate(loggingOn=False, logMessage=log_message)

    def messages(self, at_least: int = ERROR) -> list[str]:
        log = [(s, m) for s, _, m in self._fmi2_log] if self.version == 2 else self.log
        return [m for s, m in log if s >= at_least]

    def clear(self):
        (self._fmi2_log if self.version == 2 else self.log).clear()

    def call(self, method, *args):
        """The status of ``self.fmu.<method>(*args)`` (fmpy raises for Discard and worse)."""
        from fmpy.fmi1 import FMICallException

        try:
            getattr(self.fmu, method)(*args)
        except FMICallException as error:
            return error.status
        return OK

    def setup(self, start=0.0, stop=None):
        if self.version == 2:
            return self.call("setupExperiment", None, start, stop)
        self._start, self._stop = start, stop
        return OK

    def enter(self):
        if self.version == 2:
            return self.call("enterInitializationMode")
        return self.call("enterInitializationMode", None, getattr(self, "_start", 0.0), getattr(self, "_stop", None))

    def start(self, start=0.0, stop=None, **values):
        self.setup(start, stop)
        assert self.enter() == OK, self.messages()
        self.set(**values)
        return self.call("exitInitializationMode")

    def set(self, **values):
        statuses = []
        for name, value in values.items():
            kind = self.types[name]
            if kind == "Real" or kind == "Float64":
                method = "setReal" if self.version == 2 else "setFloat64"
            elif kind == "Boolean":
                method = "setBoolean"
            else:
                method = "setInteger" if self.version == 2 else "setInt32"
            statuses.append(self.call(method, [self.refs[name]], [value]))
        return max(statuses, default=OK)

    def get(self, *names):
        get = self.fmu.getReal if self.version == 2 else self.fmu.getFloat64
        return get([self.refs[n] for n in names])

    def step(self, t, h):
        return self.call("doStep", t, h)

    def terminated(self) -> bool:
        """FMI 2.0: the FMU's request to end the simulation (fmi2Terminated) after the last step."""
        from fmpy.fmi2 import fmi2Terminated

        return bool(self.fmu.getBooleanStatus(fmi2Terminated))

    def step3(self, t, h):
        """FMI 3.0 doStep: (status, terminateSimulation, lastSuccessfulTime) from the raw call."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64

        event, end, early, last = fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()
        function = self.fmu.dll.fmi3DoStep
        status = function(self.fmu.component, ctypes.c_double(t), ctypes.c_double(h), fmi3Boolean(True),
                          ctypes.byref(event), ctypes.byref(end), ctypes.byref(early), ctypes.byref(last))
        return status, bool(end.value), last.value

    def serialized(self) -> bytes:
        if self.version == 2:
            state = self.fmu.getFMUstate()
            data = self.fmu.serializeFMUstate(state)
            self.fmu.freeFMUstate(state)
        else:
            state = self.fmu.getFMUState()
            data = self.fmu.serializeFMUState(state)
            self.fmu.freeFMUState(state)
        return bytes(data)

    def deserialize(self, data: bytes):
        """(status, state or None) of deserializing ``data``."""
        method = "deSerializeFMUstate" if self.version == 2 else "deserializeFMUState"
        from fmpy.fmi1 import FMICallException

        try:
            return OK, getattr(self.fmu, method)(data)
        except FMICallException as error:
            return error.status, None

    def close(self):
        self.call("terminate")
        if self.version == 2:
            self.fmu.fmi2FreeInstance(self.fmu.component)
        else:
            self.fmu.fmi3FreeInstance(self.fmu.component)


def _errors(slave, at_least=3):
    return [m.msg for m in slave.log_queue if int(m.status) >= at_least]


# --- item 3: a host that retries a discarded step is stopped ----------------------------------

@pytest.mark.parametrize("version", VERSIONS)
def test_fmpy_simulate_fmu_on_the_plant_driven_into_the_singularity_ends_with_a_clear_message(native, version):
    """EHSPlant with Vin = 1e6 V reaches the cylinder end within a few ms: fmpy's simulate_fmu ends
    (FMI 2.0: fmi2Terminated after the discard, the rows up to the failure; FMI 3.0: the discard
    raises) and prints the FMU's message; before, FMI 2.0 retried the step without end."""
    script = f"""
from fmpy import simulate_fmu
try:
    result = simulate_fmu({str(native("EHSPlant", version))!r}, start_values={{"Vin": 1e6}}, stop_time=0.01,
                          output_interval=1e-4, timeout=60)
    print("rows", len(result), "last", repr(float(result["time"][-1])))
except Exception as error:
    print("raised", error)
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "ChamberVolumeError: chamber volume vanished" in run.stdout
    if version == 2:
        words = run.stdout.split()
        rows, last = int(words[words.index("rows") + 1]), float(words[words.index("last") + 1])
        assert 2 <= rows < 100 and 0.0 < last < 0.01
    else:
        assert "raised fmi3DoStep failed with status 2" in run.stdout


@pytest.mark.parametrize("version", VERSIONS)
def test_a_discarded_step_asks_to_end_and_its_retry_from_the_same_state_is_an_error(native, version):
    fmu = Native(native("EHSPlant", version), version)
    assert fmu.start() == OK
    fmu.set(Vin=1e6)
    k = 0
    while (status := fmu.step(k * 1e-4, 1e-4)) == OK:
        k += 1
        assert k < 100
    assert status == DISCARD and not fmu.messages(ERROR)
    if version == 2:
        assert fmu.terminated()
    t = k * 1e-4
    fmu.clear()
    assert fmu.step(t, 1e-4) == ERROR
    assert fmu.messages() == [f"doStep from t = {t!r} s by 0.0001 s repeats a discarded step from the same "
                              "state: the model cannot continue from here (a shorter step, other inputs or an "
                              "earlier FMU state may)"]
    # the same step at a start time the FMU accepts as its own (within its tolerance) is the same step
    # (a finding of the call-sequence fuzzer: it was computed, and discarded, again)
    nearby = t + 1e-12 * max(1.0, t)
    fmu.clear()
    assert fmu.step(nearby, 2e-4) == ERROR
    assert "repeats a discarded step from the same state" in fmu.messages()[-1]
    # a shorter step is computed (it may fail again: a discard, not this error); so are other inputs
    shorter = fmu.step(t, 1e-6)
    assert shorter in (OK, DISCARD)
    t = t + 1e-6 if shorter == OK else t
    fmu.set(Vin=-1e6)
    assert fmu.step(t, 1e-4) in (OK, DISCARD)
    fmu.close()


def test_fmi3_discard_reports_terminate_simulation_and_the_last_successful_time(native):
    fmu = Native(native("EHSPlant", 3), 3)
    assert fmu.start() == OK
    fmu.set(Vin=1e6)
    k = 0
    while True:
        status, end, last = fmu.step3(k * 1e-4, 1e-4)
        if status != OK:
            break
        assert not end
        k += 1
    assert (status, end, last) == (DISCARD, True, pytest.approx(k * 1e-4, abs=1e-15))
    fmu.close()


# --- items 6 and 10: bounded sub-steps ---------------------------------------------------------

@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", SUBSTEPPING)
def test_a_step_beyond_the_sub_step_bound_is_refused_at_once_naming_step_and_max_step(native, version, name):
    fmu = Native(native(name, version), version)
    assert fmu.start() == OK
    before = fmu.get(*fmu.outputs)
    assert fmu.step(0.0, 1e6) == ERROR
    assert fmu.messages() == ["communication step size = 1000000.0 is invalid with max_step = 0.0001: allowed range "
                              f"<= {MAX_SUBSTEPS} * max_step = 10.0 s (at most {MAX_SUBSTEPS} RK4 sub-steps per step)"]
    assert fmu.get(*fmu.outputs) == before
    assert fmu.step(0.0, 10.0) in (OK, DISCARD)  # the bound itself runs (the model may fail on its own)
    fmu.close()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", SUBSTEPPING)
def test_a_subnormal_max_step_is_refused_at_the_first_step(native, version, name):
    fmu = Native(native(name, version), version)
    assert fmu.start(max_step=4.9e-324) == OK
    assert fmu.step(0.0, 1e-3) == ERROR
    assert fmu.messages() == ["communication step size = 0.001 is invalid with max_step = 5e-324: allowed range <= "
                              f"{MAX_SUBSTEPS} * max_step = {MAX_SUBSTEPS * 5e-324!r} s (at most {MAX_SUBSTEPS} RK4 sub-steps per step)"]
    fmu.close()


@pytest.mark.parametrize("name", SUBSTEPPING)
def test_the_pythonfmu_edition_refuses_the_same_steps_with_the_same_message(native, name):
    slave, _ = _slave(name)
    assert slave.do_step(0.0, 1e6) is False
    assert _errors(slave)[-1] == ("communication step size = 1000000.0 is invalid with max_step = 0.0001: allowed "
                                  f"range <= {MAX_SUBSTEPS} * max_step = 10.0 s (at most {MAX_SUBSTEPS} RK4 "
                                  "sub-steps per step)")
    slave, _ = _slave(name, max_step=4.9e-324)
    assert slave.do_step(0.0, 1e-3) is False
    assert "max_step = 5e-324" in _errors(slave)[-1]


# --- item 10: end time, stop time, huge arguments, non-finite outputs ---------------------------

@pytest.mark.parametrize("version", VERSIONS)
def test_a_step_ending_at_an_infinite_time_is_refused_and_the_state_stays_good(native, version):
    fmu = Native(native("PIController", version), version)
    assert fmu.start(start=DBL_MAX) == OK
    assert fmu.step(DBL_MAX, DBL_MAX) == ERROR
    assert fmu.messages() == ["doStep from t = 1.7976931348623157e+308 s by 1.7976931348623157e+308 s ends at "
                              "t = inf s: allowed range finite"]
    status, state = fmu.deserialize(fmu.serialized())
    assert status == OK, fmu.messages()
    fmu.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_a_step_past_the_defined_stop_time_is_refused(native, version):
    fmu = Native(native("EHSPlant", version), version)
    assert fmu.start(stop=2e-4) == OK
    assert fmu.step(0.0, 1e-4) == OK and fmu.step(1e-4, 1e-4) == OK  # to the stop time exactly
    assert fmu.step(2e-4, 1e-4) == ERROR
    assert fmu.messages() == ["doStep to t = 0.00030000000000000003 s is past the stop time 0.0002 s the importer "
                              "defined"]
    fmu.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_a_stop_time_before_the_start_time_is_refused(native, version):
    fmu = Native(native("EHSPlant", version), version)
    status = fmu.setup(1.0, 0.5) if version == 2 else (fmu.setup(1.0, 0.5), fmu.enter())[1]
    assert status == ERROR
    assert fmu.messages() == ["stop time = 0.5 is invalid: allowed range >= start time = 1.0, finite"]


@pytest.mark.parametrize("version", VERSIONS)
def test_disturbance_source_of_a_huge_argument_is_an_error_not_nan(native, version):
    """cos(1e300 * 1e10) = cos(inf): Python raises ValueError "math domain error"; C returned NaN with OK."""
    fmu = Native(native("DisturbanceSource", version), version)
    assert fmu.start(start=1e10, omega=1e300) == ERROR
    assert fmu.messages() == ["math domain error"]
    slave = load_adapter("DisturbanceSource")(instance_name="DisturbanceSource")
    refs = {v.name: vr for vr, v in slave.vars.items()}
    slave.set_real([refs["omega"]], [1e300])
    slave.setup_experiment(1e10, None, None)
    slave.exit_initialization_mode()
    assert _errors(slave) == ["math domain error"]


@pytest.mark.parametrize("version", VERSIONS)
def test_an_output_that_is_not_finite_is_never_returned_with_ok(native, version):
    """dF_ref = DBL_MAX gives Vin = inf in the law: refused at initialization (error) and after a step
    (discard, outputs of the step's start kept)."""
    fmu = Native(native("HOSMCController", version), version)
    assert fmu.start(dF_ref=DBL_MAX) == ERROR
    assert "is not finite at t = 0.0 s (a numerical overflow)" in fmu.messages()[-1]
    fmu.close()
    fmu = Native(native("HOSMCController", version), version)
    assert fmu.start() == OK
    before = fmu.get(*fmu.outputs)
    fmu.set(dF_ref=DBL_MAX)
    assert fmu.step(0.0, 1e-4) == DISCARD
    assert "is not finite at t = 0.0001 s (a numerical overflow)" in fmu.messages(DISCARD)[-1]
    assert fmu.get(*fmu.outputs) == before
    fmu.close()


def test_the_pythonfmu_edition_never_returns_a_non_finite_output_with_ok():
    slave, refs = _slave("HOSMCController")
    outputs = [vr for vr, v in slave.vars.items() if v.causality.name == "output"]
    before = slave.get_real(outputs)
    slave.set_real([refs["dF_ref"]], [DBL_MAX])
    assert slave.do_step(0.0, 1e-4) is False
    assert slave.get_real(outputs) == before
    assert all(math.isfinite(v) for v in slave.get_real(outputs))
    assert _errors(slave, at_least=2)


@pytest.mark.parametrize("version", VERSIONS)
def test_planthf_refuses_supply_and_tank_pressures_whose_rest_pressures_leave_them(native, version):
    fmu = Native(native("EHSPlantHF", version), version)
    assert fmu.start(Ps=1.5e5) == ERROR
    assert fmu.messages() == ["Ps = 150000.0, Pt = 100000.0 are invalid: allowed Ps > 1.69278 * Pt (gamma = A1/A2 = "
                              "1.69278: both rest pressures between Pt and Ps)"]
    slave, _ = _slave("EHSPlantHF", Ps=1.5e5)
    assert _errors(slave) == fmu.messages()


# --- item 10: life cycle, instance names, FMU states --------------------------------------------

@pytest.mark.parametrize("version", VERSIONS)
def test_terminate_is_allowed_once_and_only_after_initialization(native, version):
    fmu = Native(native("PIController", version), version)
    assert fmu.call("terminate") == ERROR  # right after instantiation
    assert fmu.messages()[-1].endswith("Terminate is not allowed when the FMU is instantiated")
    fmu.setup()
    assert fmu.enter() == OK
    assert fmu.call("terminate") == ERROR  # in initialization mode
    assert fmu.call("exitInitializationMode") == OK
    assert fmu.call("terminate") == OK
    assert fmu.call("terminate") == ERROR  # twice
    assert fmu.messages()[-1].endswith("Terminate is not allowed when the FMU is terminated")
    fmu.fmu.fmi2FreeInstance(fmu.fmu.component) if version == 2 else fmu.fmu.fmi3FreeInstance(fmu.fmu.component)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", [None, b"", b"   ", b"\t\n"])
def test_a_null_or_blank_instance_name_is_refused_with_a_message(native, version, name):
    """FMI 2.0 and 3.0 ask for a non-empty instance name (it names the instance in every message)."""
    from fmpy import extract, read_model_description

    path = native("PIController", version)
    description = read_model_description(str(path))
    library = ctypes.CDLL(str(next(Path(extract(str(path))).glob("binaries/*/PIController.so"))))
    messages = []
    if version == 2:
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: messages.append(msg))
        library.fmi2Instantiate.restype = ctypes.c_void_p
        component = library.fmi2Instantiate(name, 1, description.guid.encode(), None, ctypes.byref(callbacks), 0, 0)
    else:
        from fmpy.fmi3 import fmi3LogMessageCallback

        logger = fmi3LogMessageCallback(lambda env, status, cat, msg: messages.append(msg))
        library.fmi3InstantiateCoSimulation.restype = ctypes.c_void_p
        component = library.fmi3InstantiateCoSimulation(name, description.guid.encode(), None, False, False, False,
                                                        False, None, ctypes.c_size_t(0), None, logger, None)
    assert component is None
    assert len(messages) == 1 and b"instanceName = " in messages[0] and b"non-empty, non-blank" in messages[0]


@pytest.mark.parametrize("version", VERSIONS)
def test_a_state_of_another_instance_is_refused(native, version):
    path = native("PIController", version)
    first, second = Native(path, version), Native(path, version)
    get = "getFMUstate" if version == 2 else "getFMUState"
    state = getattr(first.fmu, get)()
    assert second.call("setFMUstate" if version == 2 else "setFMUState", state) == ERROR
    assert second.messages()[-1].endswith("the state given is not an FMU state of this instance of PIController")
    assert first.call("setFMUstate" if version == 2 else "setFMUState", state) == OK
    first.close()
    second.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_free_instance_frees_the_states_the_host_kept(native, version):
    """300 instantiations, each with 100 states the host never frees: unless FreeInstance frees
    them, the process keeps 30000 states (tens of MB)."""
    path = native("EHSPlantHF", version)
    script = f"""
import resource, sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from test_native_robustness import Native
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20
fmu = Native({str(path)!r}, {version})
fmu.start()
size = len(fmu.serialized())
fmu.close()
def cycle():
    if {version} == 2:
        fmu.fmu.instantiate(callbacks=fmu.callbacks)
        states = [fmu.fmu.getFMUstate() for _ in range(100)]
        fmu.fmu.fmi2FreeInstance(fmu.fmu.component)
    else:
        fmu.fmu.instantiate(logMessage=lambda *args: None)
        states = [fmu.fmu.getFMUState() for _ in range(100)]
        fmu.fmu.fmi3FreeInstance(fmu.fmu.component)
for _ in range(20):
    cycle()
start = rss()
for _ in range(300):
    cycle()
print(size * 30000 / 2**20, rss() - start)
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    would_leak, grew = map(float, run.stdout.split()[-2:])
    assert would_leak > 20.0 and grew < would_leak / 10


def _field_offset(first: bytes, second: bytes, a: bytes, b: bytes) -> int:
    """The one offset where ``first`` holds ``a`` and ``second`` holds ``b``."""
    offsets = [i for i in range(len(first) - len(a) + 1) if first[i:i + len(a)] == a and second[i:i + len(b)] == b]
    assert len(offsets) == 1, offsets
    return offsets[0]


def _patched(data: bytes, offset: int, value: bytes) -> bytes:
    return data[:offset] + value + data[offset + len(value):]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name, parameter, kind, good, other, damaged, text", [
    ("EHSPlant", "beta_e", "d", 1.5e9, 1.6e9, 0.0, "beta_e = 0.0 is invalid: allowed range > 0, finite"),
    ("EHSPlant", "m", "d", 6.0, 7.0, 0.0, "m = 0.0 is invalid: allowed range > 0, finite"),
    ("EHSPlant", "max_step", "d", 1e-4, 2e-4, 0.0, "max_step = 0.0 is invalid: allowed range > 0, finite"),
    ("HOSMCController", "switching", "i", 1, 2, 64, "switching = 64 is invalid: allowed "),
    ("HOSMCController", "saturate_output", "i", 0, 1, 2, "Boolean saturate_output = 2 (allowed 0 or 1)"),
    ("EHSPlantHF", "Ps", "d", 21e6, 22e6, 1.5e5, "Ps = 150000.0, Pt = 100000.0 are invalid"),
])
def test_deserialization_checks_the_models_data(native, version, name, parameter, kind, good, other, damaged, text):
    """A serialized state whose parameter is out of its range, whose Boolean is not 0/1 or whose
    parameters fail the model's checks is refused, naming it; before, it was restored and stepped to
    NaN outputs (or hung with max_step = 0)."""
    states = []
    for value in (good, other):
        fmu = Native(native(name, version), version)
        assert fmu.start(**{parameter: value}) == OK, fmu.messages()
        states.append(fmu.serialized())
        fmu.close()
    offset = _field_offset(*states, struct.pack("<" + kind, good), struct.pack("<" + kind, other))
    fmu = Native(native(name, version), version)
    assert fmu.start() == OK
    assert fmu.deserialize(states[0])[0] == OK  # the untouched state is accepted
    fmu.clear()
    status, state = fmu.deserialize(_patched(states[0], offset, struct.pack("<" + kind, damaged)))
    assert (status, state) == (ERROR, None)
    assert fmu.messages()[-1].startswith(f"the serialized FMU state of {name} is damaged")
    assert text in fmu.messages()[-1]
    fmu.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_a_serialized_state_with_bytes_after_the_guid_is_refused(native, version):
    """Fuzzing found a state whose GUID field had a byte changed after the GUID's end: it was
    accepted and serialized back to other bytes. The header must be exactly what the FMU writes."""
    from fmpy import read_model_description

    path = native("PIOBCController", version)
    fmu = Native(path, version)
    assert fmu.start() == OK
    data = fmu.serialized()
    guid = read_model_description(str(path)).guid.encode()
    magic = b"ehsfmu-state 1\0"
    assert data.startswith(magic + guid + b"\0")
    tail = len(magic) + len(guid) + 1
    status, state = fmu.deserialize(_patched(data, tail, bytes([data[tail] ^ 0xCE])))
    assert (status, state) == (ERROR, None)
    assert "is not a state of PIOBCController" in fmu.messages()[-1]
    assert fmu.deserialize(data)[0] == OK
    fmu.close()
