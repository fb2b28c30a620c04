"""Bad inputs, bad steps, life cycle and faults: clear messages, no crash, nothing lost."""
from __future__ import annotations

import math
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from conftest import initialized_adapter as _slave
from conftest import load_adapter
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ehsfmu.build import EDITIONS as EDITION_FOLDERS
from ehsfmu.models.integrators import rk4_advance
from ehsfmu.cosim.master import CoSimulation, CoSimulationError, simulate_ssp
from ehsfmu.models.observers import high_gain_observer_gains, high_gain_observer_rhs
from ehsfmu.models.parameters import ActuatorParameters
from ehsfmu.models.plant import plant_input, pressure_rhs, reduced_from_pressure, reduced_rhs
from ehsfmu.cosim.ssp import SspError, read_ssp
from sizes import examples


#: The FMI 2.0 editions of the FMUs: the FMU-level tests below run on both, which must give the
#: same statuses and the same messages (pythonfmu-only matters stay pythonfmu-only).
EDITIONS = ("pythonfmu", "native")


def _fmu_path(built, name, edition="pythonfmu"):
    """The built FMU ``name`` of ``edition`` (``fmus/<Model>.fmu``, ``fmus/native/<Model>.fmu``)."""
    return built / "fmus" / EDITION_FOLDERS[edition] / f"{name}.fmu"


def _package(built, edition="pythonfmu", stem="EHSForceControl"):
    """The SSP package ``stem`` of ``edition`` (``ssp/<stem>.ssp``, ``ssp/native/<stem>.ssp``)."""
    return built / "ssp" / EDITION_FOLDERS[edition] / f"{stem}.ssp"


def _last_error(slave):
    return slave.log_queue[-1].msg


# --- bad inputs and bad steps (adapters in-process) -----------------------------------------

@pytest.mark.parametrize("name,variable", [("EHSPlant", "Vin"), ("EHSPlant", "d2"),
                                           ("HOSMCController", "F_meas"), ("HOSMCController", "d3F_ref")])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_are_refused_with_the_input_named(name, variable, value):
    slave, refs = _slave(name)
    outputs = [vr for vr, v in slave.vars.items() if v.causality.name == "output"]
    before = slave.get_real(outputs)
    slave.set_real([refs[variable]], [value])
    assert slave.do_step(0.0, 1e-4) is False
    assert f"input {variable} = {value!r} is invalid: allowed range finite" in _last_error(slave)
    assert slave.get_real(outputs) == before  # the state is kept, outputs never NaN
    slave.set_real([refs[variable]], [0.0])
    assert slave.do_step(0.0, 1e-4) is True  # a retry with a good input works


@pytest.mark.parametrize("name", ["EHSPlant", "HOSMCController", "ForceReference", "DisturbanceSource"])
@pytest.mark.parametrize("step", [0.0, -1e-4, math.inf, math.nan])
def test_bad_step_sizes_are_refused(name, step):
    slave, _ = _slave(name)
    assert slave.do_step(0.0, step) is False
    assert "communication step size" in _last_error(slave) and "allowed range > 0" in _last_error(slave)


@pytest.mark.parametrize("name", ["EHSPlant", "HOSMCController", "ForceReference"])
def test_a_step_not_starting_at_the_current_time_is_refused(name):
    slave, _ = _slave(name)
    assert slave.do_step(0.0, 1e-3) is True
    assert slave.do_step(0.5, 1e-3) is False
    assert "doStep at t = 0.5 s, but the FMU is at t = 0.001 s" in _last_error(slave)
    assert slave.do_step(1e-3, 1e-3) is True


def test_a_huge_step_is_sub_stepped():
    one, refs = _slave("EHSPlant", Vin=0.5)
    many, _ = _slave("EHSPlant", Vin=0.5)
    assert one.do_step(0.0, 1.0) is True
    for k in range(10):
        assert many.do_step(k * 0.1, 0.1) is True
    names = ["F", "dF", "P1", "P2"]
    np.testing.assert_allclose(one.get_real([refs[n] for n in names]), many.get_real([refs[n] for n in names]),
                               rtol=1e-8, atol=1e-6)


@pytest.mark.parametrize("name,parameter,value", [("HOSMCController", "eps", 0.5), ("EHSPlant", "ks", 1.0),
                                                  ("PIOBCController", "k1", 9.0), ("PIController", "Kp", 1.0),
                                                  ("ForceReference", "amplitude", 1.0)])
def test_setting_a_parameter_after_initialization_is_refused_by_name(name, parameter, value):
    slave, refs = _slave(name)
    before = slave.get_real([refs[parameter]])
    slave.set_real([refs[parameter]], [value])
    assert f"parameter {parameter} is fixed: it cannot change after initialization" in _last_error(slave)
    assert slave.log_queue[-1].status.name == "error"
    assert slave.get_real([refs[parameter]]) == before


def test_vin_far_beyond_the_valve_range_is_discarded_with_a_message_and_finite_outputs():
    slave, refs = _slave("EHSPlant")
    outputs = [vr for vr, v in slave.vars.items() if v.causality.name == "output"]
    slave.set_real([refs["Vin"]], [1e6])
    k = 0
    while slave.do_step(k * 1e-4, 1e-4):
        k += 1
        assert k < 50, "a million volts should drive the piston to the cylinder end within 5 ms"
    assert "ChamberVolumeError: chamber volume vanished" in _last_error(slave)
    assert all(math.isfinite(v) for v in slave.get_real(outputs))
    assert slave.do_step(k * 1e-4, 1e-4) is False  # the state stays at the last valid one: a retry fails too


def test_step_before_initialization_is_refused():
    slave = load_adapter("HOSMCController")(instance_name="early")
    assert slave.do_step(0.0, 1e-4) is False
    assert "cannot step: initialization failed: not initialized" in _last_error(slave)


def test_two_instances_of_an_adapter_are_independent():
    first, refs = _slave("HOSMCController", eps=0.01, F_ref=1200.0)
    second, _ = _slave("HOSMCController", eps=0.05, F_ref=1200.0)
    alone, _ = _slave("HOSMCController", eps=0.01, F_ref=1200.0)
    for k in range(50):
        for slave in (first, second, alone):
            slave.set_real([refs["F_meas"]], [2.0 * k])
            slave.do_step(k * 1e-4, 1e-4)
    names = [refs[n] for n in ("Vin", "xhat1", "xhat2", "xhat3")]
    assert first.get_real(names) == alone.get_real(names) != second.get_real(names)


# --- built FMUs through fmpy ----------------------------------------------------------------

class _RawFmu:
    """A built FMU driven call by call through fmpy, with its log messages collected."""

    count = 0

    def __init__(self, built, name, logging_on=True, edition="pythonfmu"):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        from ehsfmu.cosim.instances import log_for as _log_for, shared_callbacks as _shared_callbacks

        path = str(_fmu_path(built, name, edition))
        description = read_model_description(path)
        self.refs = {v.name: v.valueReference for v in description.modelVariables}
        self.outputs = [v.name for v in description.modelVariables if v.causality == "output"]
        _RawFmu.count += 1
        instance = f"raw{_RawFmu.count}"
        self.log = _log_for(instance)
        self.fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(path), modelIdentifier=name,
                             instanceName=instance)
        self.fmu.instantiate(loggingOn=logging_on, callbacks=_shared_callbacks())
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()

    def set(self, **values):
        for name, value in values.items():
            self.fmu.setReal([self.refs[name]], [value])

    def status(self, call, *args):
        """The status of one call, with the log cleared before it."""
        self.log.clear()
        return _status_of(call, *args)

    def get(self, *names):
        return self.fmu.getReal([self.refs[n] for n in names])

    def errors(self):
        return [message for status, _, message in self.log if status >= 3]

    def close(self):
        _status_of(self.fmu.terminate)  # an error before initialization (FMI 2.0 allows it after)
        self.fmu.fmi2FreeInstance(self.fmu.component)


def _status_of(call, *args):
    from fmpy.fmi1 import FMICallException

    try:
        call(*args)
    except FMICallException as error:
        return error.status
    return 0


BAD_PARAMETERS = [("HOSMCController", "eps", 0.0), ("HOSMCController", "a", -1.0),
                  ("HOSMCController", "Gamma", -0.5), ("HOSMCController", "eps", math.nan),
                  ("EHSPlant", "m", 0.0), ("EHSPlant", "ks", -1.0), ("EHSPlant", "beta_e", math.inf),
                  ("EHSPlant", "K", 0.0), ("EHSPlant", "A1", -math.inf), ("EHSPlant", "V01", 0.0),
                  ("EHSPlant", "c", -1.0), ("EHSPlantHF", "Ps", math.nan), ("PIOBCController", "k1", math.nan),
                  ("PIController", "Kp", -math.inf), ("ForceReference", "amplitude", math.inf)]


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
@pytest.mark.parametrize("name,parameter,value", BAD_PARAMETERS)
def test_a_bad_parameter_set_raw_gives_fmi2error_at_initialization_naming_it(built, edition, name, parameter, value):
    raw = _RawFmu(built, name, logging_on=False, edition=edition)  # errors reach the logger with debug logging off
    raw.set(**{parameter: value})
    assert _status_of(raw.fmu.exitInitializationMode) == 3
    assert any(f"{parameter} = {value!r} is invalid: allowed range" in m for m in raw.errors()), raw.log
    raw.log.clear()
    assert _status_of(raw.fmu.doStep, 0.0, 1e-4) == 3
    assert "cannot step: initialization failed" in raw.errors()[-1]
    raw.close()


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_bad_calls_on_a_built_fmu_return_fmi2error_with_a_message(built, edition):
    raw = _RawFmu(built, "HOSMCController", edition=edition)
    assert _status_of(raw.fmu.exitInitializationMode) == 0
    assert _status_of(raw.fmu.doStep, 0.0, 0.0) == 3
    assert "communication step size = 0.0 is invalid" in raw.errors()[-1]
    assert _status_of(raw.fmu.doStep, 0.5, 1e-4) == 3
    assert "doStep at t = 0.5 s, but the FMU is at t = 0.0 s" in raw.errors()[-1]
    assert _status_of(raw.fmu.setReal, [raw.refs["eps"]], [0.5]) == 3
    assert "parameter eps is fixed" in raw.errors()[-1] and raw.get("eps") == [0.01]
    raw.set(F_meas=math.nan)
    assert _status_of(raw.fmu.doStep, 0.0, 1e-4) == 3
    assert "input F_meas = nan is invalid: allowed range finite" in raw.errors()[-1]
    raw.set(F_meas=0.0, F_ref=1200.0)
    raw.log.clear()
    assert _status_of(raw.fmu.doStep, 0.0, 1e-4) == 0 and not raw.errors()
    raw.close()


def _started(built, name, edition, **values):
    raw = _RawFmu(built, name, edition=edition)
    raw.set(**values)
    assert _status_of(raw.fmu.exitInitializationMode) == 0, raw.log
    raw.log.clear()
    return raw


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
@pytest.mark.parametrize("name,variable", [("EHSPlant", "Vin"), ("EHSPlant", "d2"), ("EHSPlantHF", "d1"),
                                           ("HOSMCController", "F_meas"), ("PIOBCController", "d3F_ref"),
                                           ("PIController", "F_ref")])
def test_a_non_finite_input_is_refused_by_the_fmu_with_the_input_named(built, edition, name, variable):
    raw = _started(built, name, edition)
    before = raw.get(*raw.outputs)
    for value in (math.nan, math.inf, -math.inf):
        raw.set(**{variable: value})
        assert raw.status(raw.fmu.doStep, 0.0, 1e-4) == 3
        assert raw.errors() == [f"input {variable} = {value!r} is invalid: allowed range finite"]
        assert raw.get(*raw.outputs) == before  # the state is kept, outputs never NaN
    raw.set(**{variable: 0.0})
    assert raw.status(raw.fmu.doStep, 0.0, 1e-4) == 0 and not raw.errors()  # a retry with a good input works
    raw.close()


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
@pytest.mark.parametrize("name", ["EHSPlant", "HOSMCController", "ForceReference", "DisturbanceSource"])
def test_bad_step_sizes_and_times_are_refused_by_the_fmu(built, edition, name):
    raw = _started(built, name, edition)
    for step in (0.0, -1e-4, math.inf, math.nan):
        assert raw.status(raw.fmu.doStep, 0.0, step) == 3
        assert raw.errors() == [f"communication step size = {step!r} is invalid: allowed range > 0, finite"]
    assert raw.status(raw.fmu.doStep, 0.0, 1e-3) == 0
    assert raw.status(raw.fmu.doStep, 0.5, 1e-3) == 3
    assert raw.errors() == ["doStep at t = 0.5 s, but the FMU is at t = 0.001 s"]
    assert raw.status(raw.fmu.doStep, 1e-3, 1e-3) == 0
    raw.close()


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
@pytest.mark.parametrize("name,parameter,value,setter,shown", [
    ("HOSMCController", "eps", 0.5, "setReal", "value 0.5 ignored, eps stays 0.01"),
    ("EHSPlant", "ks", 1.0, "setReal", "value 1.0 ignored, ks stays 120600.0"),
    ("PIOBCController", "k1", 9.0, "setReal", "value 9.0 ignored, k1 stays 1.5"),
    ("PIController", "Kp", 1.0, "setReal", "value 1.0 ignored, Kp stays 0.136"),
    ("ForceReference", "amplitude", 1.0, "setReal", "value 1.0 ignored, amplitude stays 200.0"),
    ("HOSMCController", "observer", 1, "setInteger", "value 1 ignored, observer stays 0"),
    ("EHSPlant", "saturate_valve", True, "setBoolean", "value True ignored, saturate_valve stays False")])
def test_setting_a_parameter_of_the_fmu_after_initialization_is_refused_by_name(built, edition, name, parameter,
                                                                                 value, setter, shown):
    raw = _started(built, name, edition)
    getter = getattr(raw.fmu, setter.replace("set", "get"))
    before = getter([raw.refs[parameter]])
    assert raw.status(getattr(raw.fmu, setter), [raw.refs[parameter]], [value]) == 3
    assert raw.errors() == [f"parameter {parameter} is fixed: it cannot change after initialization ({shown})"]
    assert getter([raw.refs[parameter]]) == before
    raw.close()


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_a_step_of_the_fmu_before_initialization_is_refused(built, edition):
    raw = _RawFmu(built, "HOSMCController", edition=edition)
    assert raw.status(raw.fmu.doStep, 0.0, 1e-4) == 3
    assert raw.errors() == ["cannot step: initialization failed: not initialized"]
    raw.close()


def _call_record(built, name, edition):
    """Statuses and messages of one sequence of good and bad calls on an FMU, and its outputs."""
    from fmpy import read_model_description

    description = read_model_description(str(_fmu_path(built, name, edition)))
    raw = _RawFmu(built, name, edition=edition)
    fmu, record = raw.fmu, []

    def call(label, function, *args):
        status = raw.status(function, *args)
        record.append((label, status, [(s, m) for s, _, m in raw.log]))

    inputs = [v for v in description.modelVariables if v.causality == "input"]
    outputs = [v.valueReference for v in description.modelVariables if v.causality == "output"]
    call("exitInitializationMode", fmu.exitInitializationMode)
    for step in (0.0, -1e-4, math.nan, math.inf):
        call(f"doStep(0, {step})", fmu.doStep, 0.0, step)
    call("doStep(0.5, 1e-4)", fmu.doStep, 0.5, 1e-4)
    for variable in description.modelVariables:
        if variable.causality == "parameter":
            setter, value = {"Real": (fmu.setReal, 1.0), "Integer": (fmu.setInteger, 1),
                             "Boolean": (fmu.setBoolean, True)}[variable.type]
            call(f"set {variable.name}", setter, [variable.valueReference], [value])
    for variable in inputs:
        for value in (math.nan, -math.inf):
            fmu.setReal([variable.valueReference], [value])
            call(f"doStep with {variable.name} = {value}", fmu.doStep, 0.0, 1e-4)
        fmu.setReal([variable.valueReference], [0.0])
    for k, variable in enumerate(inputs):
        fmu.setReal([variable.valueReference], [0.5 + k])
    for k in range(20):
        call(f"doStep {k}", fmu.doStep, k * 1e-4, 1e-4)
        record.append((f"outputs {k}", fmu.getReal(outputs)))
    bad = _RawFmu(built, name, edition=edition)
    first = next(v for v in description.modelVariables if v.causality == "parameter" and v.type == "Real")
    bad.fmu.setReal([first.valueReference], [math.nan])
    for label, function, args in (("bad exitInitializationMode", bad.fmu.exitInitializationMode, ()),
                                  ("bad doStep", bad.fmu.doStep, (0.0, 1e-4))):
        record.append((label, bad.status(function, *args), [(s, m) for s, _, m in bad.log]))
    raw.close()
    bad.close()
    return record


@pytest.mark.fmu
@pytest.mark.parametrize("name", ["EHSPlant", "EHSPlantHF", "HOSMCController", "PIOBCController", "PIController",
                                  "ForceReference", "DisturbanceSource"])
def test_both_editions_give_the_same_statuses_messages_and_outputs(built, name):
    pythonfmu, native = (_call_record(built, name, edition) for edition in EDITIONS)
    assert [row[0] for row in pythonfmu] == [row[0] for row in native]
    for ours, theirs in zip(pythonfmu, native):
        assert ours == theirs
    assert sum(1 for row in native if len(row) == 3 and row[1] == 3) >= 7


@pytest.mark.fmu
def test_the_native_edition_also_refuses_what_pythonfmu_lets_through(built):
    """Calls out of FMI 2.0's life cycle and wrong variables: pythonfmu accepts the first (or
    fails fatally on the second), the native harness returns fmi2Error with a message."""
    raw = _RawFmu(built, "EHSPlant", edition="native")
    assert raw.status(raw.fmu.setReal, [raw.refs["F"]], [1.0]) == 3
    assert raw.errors() == ["variable F is an output: it cannot be set"]
    assert raw.status(raw.fmu.getReal, [1000]) == 3
    assert raw.errors() == ["no variable has value reference 1000"]
    assert raw.status(raw.fmu.getInteger, [raw.refs["F"]]) == 3
    assert raw.errors() == ["variable F (value reference 3) is Real, not Integer"]
    assert raw.status(raw.fmu.exitInitializationMode) == 0
    assert raw.status(raw.fmu.enterInitializationMode) == 3
    assert raw.errors() == ["fmi2EnterInitializationMode is not allowed when the FMU is stepping"]
    assert raw.status(raw.fmu.setupExperiment, None, 0.0) == 3
    assert raw.errors() == ["fmi2SetupExperiment is not allowed when the FMU is stepping"]
    assert raw.status(raw.fmu.terminate) == 0
    assert raw.status(raw.fmu.doStep, 0.0, 1e-4) == 3
    assert raw.errors() == ["doStep is not allowed when the FMU is terminated"]
    assert raw.status(raw.fmu.setReal, [raw.refs["Vin"]], [1.0]) == 3
    assert raw.errors() == ["fmi2SetReal is not allowed when the FMU is terminated"]
    raw.fmu.fmi2FreeInstance(raw.fmu.component)


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_a_step_into_the_chamber_singularity_is_discarded_and_a_saved_state_lets_the_host_retry(built, edition):
    from ctypes import byref

    from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Real

    raw = _RawFmu(built, "EHSPlant", edition=edition)
    raw.fmu.exitInitializationMode()
    at_rest = raw.fmu.getFMUstate()
    outputs = ("F", "dF", "Fh", "P1", "P2")
    first = raw.get(*outputs)
    raw.set(Vin=1e6)
    k = 0
    while not (status := _status_of(raw.fmu.doStep, k * 1e-4, 1e-4)):
        k += 1
        assert k < 50, "a million volts should drive the piston to the cylinder end within 5 ms"
    assert status == 2  # fmi2Discard: nothing of the step was kept
    assert "ChamberVolumeError: chamber volume vanished" in "; ".join(m for s, _, m in raw.log if s == 2)
    last = fmi2Real()
    assert raw.fmu.fmi2GetRealStatus(raw.fmu.component, fmi2LastSuccessfulTime, byref(last)) == 0
    assert last.value == pytest.approx(k * 1e-4, abs=1e-12)
    assert all(math.isfinite(v) for v in raw.get(*outputs))
    raw.fmu.setFMUstate(at_rest)
    assert raw.get(*outputs) == first
    raw.set(Vin=0.0)
    assert _status_of(raw.fmu.doStep, 0.0, 1e-4) == 0
    assert all(math.isfinite(v) for v in raw.get(*outputs))
    raw.fmu.freeFMUstate(at_rest)
    raw.close()


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_nan_on_an_input_stops_the_run_with_the_input_named(built, edition, tmp_path):
    changed = _rewrite_ssd(_package(built, edition), tmp_path,
                           b'<ssd:Connection startElement="disturbance" startConnector="d1" endElement="plant" '
                           b'endConnector="d1"/>', b"")
    with CoSimulation(changed, "fig3", {"plant.d1": math.nan}) as cosim:
        with pytest.raises(CoSimulationError, match=r"plant failed in doStep at t = 0 s: input d1 = nan is invalid"):
            cosim.run(step=1e-4, stop=1e-2)


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_instantiate_and_free_1000_times_without_memory_growth(built, edition):
    ssp = _package(built, edition)
    script = f"""
import resource
from ehsfmu.cosim.master import CoSimulation
cosim = CoSimulation({str(ssp)!r}, "fig3")
cosim.run(step=1e-4, stop=2e-4)
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20
start = rss()
for _ in range(250):  # four FMUs each: 1000 instantiate/free
    cosim.run(step=1e-4, stop=2e-4)
print(rss() - start)
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]  # a plain exit after 1000 cycles, too
    assert float(run.stdout.split()[-1]) < 40.0


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_two_systems_in_one_process_stay_independent(built, edition):
    ssp = _package(built, edition)
    first = CoSimulation(ssp, "fig3")
    second = CoSimulation(ssp, "fig6")
    a1 = first.run(step=1e-4, stop=0.05)
    b = second.run(step=1e-4, stop=0.05)
    a2 = first.run(step=1e-4, stop=0.05)
    assert a1.tobytes() == a2.tobytes() and a1.tobytes() != b.tobytes()
    first.close()
    second.close()


def _rewrite_ssd(ssp, tmp_path, old: bytes, new: bytes):
    target = tmp_path / "changed.ssp"
    with zipfile.ZipFile(ssp) as source, zipfile.ZipFile(target, "w") as out:
        for item in source.namelist():
            data = source.read(item)
            if item == "SystemStructure.ssd":
                assert old in data
                data = data.replace(old, new)
            out.writestr(item, data)
    return target


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_a_connection_of_mismatched_types_is_one_clear_error(built, edition, tmp_path):
    changed = _rewrite_ssd(_package(built, edition), tmp_path, b'<ssd:Connector name="F_meas" kind="input"><ssc:Real unit="N"/>',
                           b'<ssd:Connector name="F_meas" kind="input"><ssc:Integer/>')
    with pytest.raises(SspError, match=r"sensor.F_meas \(Real\) -> controller.F_meas \(Integer\) connects different types"):
        read_ssp(changed)


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_an_ssv_with_a_bad_value_fails_with_the_fmus_message(built, edition, tmp_path):
    target = tmp_path / "bad.ssp"
    with zipfile.ZipFile(_package(built, edition)) as source, zipfile.ZipFile(target, "w") as out:
        for item in source.namelist():
            data = source.read(item)
            if item == "resources/fig3/HOSMC.ssv":
                data = data.replace(b'name="a"><ssv:Real value="10"', b'name="a"><ssv:Real value="-3"')
            out.writestr(item, data)
    run = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(target), "--stop", "0.01"],
                         capture_output=True, text=True)
    assert run.returncode == 1
    assert run.stderr.strip().count("\n") == 0
    assert "controller failed in exitInitializationMode" in run.stderr and "a = -3.0 is invalid" in run.stderr


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_a_bad_set_with_an_output_file_reports_the_fmus_error_and_writes_the_header(built, edition, tmp_path):
    ssp = _package(built, edition)
    target = tmp_path / "run.csv"
    # a value within its field's declared range that the plant refuses with the others (a range of its own
    # field is refused by the command line before any run, exit 2: the test below)
    run = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(ssp), "--set", "plant.L0=1",
                          "--stop", "0.01", "--output", str(target)], capture_output=True, text=True)
    assert run.returncode == 1
    assert run.stderr.strip() == ("ehsfmu simulate: error: plant failed in exitInitializationMode at t = 0 s: "
                                  "L0 = 1.0 is invalid: allowed range -0.12501 < L0 < 0.125086 m (both chamber volumes "
                                  f"positive); the 0 rows before it are in {target}")
    assert target.read_text().splitlines() == [target.read_text().splitlines()[0]]
    assert target.read_text().startswith("time,reference.F_ref,")


@pytest.mark.fmu
@pytest.mark.parametrize("value, says", [("plant.ks=-1", "--set plant.ks = -1.0 is invalid: allowed range > 0, finite"),
                                         ("sensor.delay_samples=17", "--set sensor.delay_samples = 17 is invalid: "
                                                                     "allowed range >= 0 and <= 16")])
def test_a_set_value_outside_its_declared_range_is_exit_2_before_any_run(built, value, says, tmp_path):
    target = tmp_path / "run.csv"
    run = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(_package(built, "native")), "--set",
                          value, "--stop", "0.01", "--output", str(target)], capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.strip() == f"ehsfmu simulate: error: {says}", run.stderr
    assert not target.exists()


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_a_disturbance_that_drives_the_plant_into_the_singularity_keeps_the_rows(built, edition, tmp_path):
    ssp = _package(built, edition)
    out = tmp_path / "partial.csv"
    run = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(ssp), "--stop", "2",
                          "--set", "disturbance.d2_amplitude=5e7", "--output", str(out)],
                         capture_output=True, text=True)
    assert run.returncode == 1 and "plant failed in doStep" in run.stderr and "chamber volume" in run.stderr
    rows = np.genfromtxt(out, delimiter=",", names=True)
    assert len(rows) > 10 and np.all(np.isfinite(rows["plantF"]))


# --- property tests on the pure models ------------------------------------------------------

def _scaled(name):
    default = getattr(ActuatorParameters(), name)
    return st.floats(0.5 * default, 1.5 * default)


actuators = st.builds(ActuatorParameters, **{n: _scaled(n) for n in
                                             ("beta_e", "K", "A1", "A2", "V01", "V02", "m", "c", "ks")})


@settings(max_examples=examples(60), deadline=None)
@given(p=actuators, fraction=st.floats(-0.95, 0.95), rate=st.floats(-2e4, 2e4),
       fh=st.floats(-2e4, 2e4), v_in=st.floats(-30, 30), d1=st.floats(-50, 50), d2=st.floats(-500, 500))
def test_random_valid_states_give_finite_derivatives_and_both_models_agree(p, fraction, rate, fh, v_in, d1, d2):
    # Both forms switch the valve flows on the sign of the rate; a subnormal rate whose velocity
    # rate/ks underflows to zero switches one form and not the other.
    assume((rate < 0.0) == (rate / p.ks < 0.0))
    low, high = p.force_limits
    force = fraction * (high if fraction > 0 else -low)
    x = (force, rate, fh)
    reduced = reduced_rhs(0.0, x, v_in, p, d1, d2)
    assert all(math.isfinite(v) for v in reduced)
    pressure_state = (force / p.ks, rate / p.ks, fh / p.A1, 0.0)
    dL, dv, dP1, dP2 = pressure_rhs(0.0, pressure_state, v_in, p, d1, d2)
    mapped = (p.ks * dL, p.ks * dv, p.A1 * dP1 - p.A2 * dP2)
    np.testing.assert_allclose(mapped, reduced, rtol=1e-9, atol=1e-6 * (1 + max(map(abs, reduced))))
    assert reduced_from_pressure(pressure_state, p) == pytest.approx(x, rel=1e-12, abs=1e-9)


@settings(max_examples=examples(15), deadline=None)
@given(error=st.tuples(st.floats(-100, 100), st.floats(-2000, 2000), st.floats(-100, 100)))
def test_the_observer_error_decays_for_random_initial_errors(error):
    p = ActuatorParameters()
    theta = high_gain_observer_gains(0.01, p)

    def joint(t, state, v_in):
        x, xhat = state[:3], state[3:]
        return reduced_rhs(t, x, v_in, p) + high_gain_observer_rhs(t, xhat, x[0], plant_input(v_in, x[1], p), p, theta)

    state = (0.0, 0.0, 0.0, *error)
    for k in range(5000):
        state = rk4_advance(joint, state, 1e-4, 1, (1.0,))
    initial = max(abs(e) for e in error) + 1.0
    assert abs(state[0] - state[3]) < 1e-3 * initial


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_reset_then_rerun_is_bit_identical(built, edition):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = str(_fmu_path(built, "EHSPlant", edition))
    description = read_model_description(path)
    refs = {v.name: v.valueReference for v in description.modelVariables}
    outputs = [refs[n] for n in ("F", "dF", "Fh", "P1", "P2")]
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(path), modelIdentifier="EHSPlant",
                    instanceName="reset")
    fmu.instantiate()
    runs = []
    for _ in range(2):
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([refs["ks"]], [1.1e5])
        fmu.exitInitializationMode()
        trace = []
        for k in range(200):
            fmu.setReal([refs["Vin"]], [2.0 * math.sin(k * 0.01)])
            fmu.doStep(k * 1e-4, 1e-4)
            trace.append(fmu.getReal(outputs))
        runs.append(np.array(trace))
        fmu.terminate()
        fmu.reset()
    fmu.freeInstance()
    assert runs[0].tobytes() == runs[1].tobytes() and np.abs(runs[0]).max() > 0


# --- FMUs without the status layer ----------------------------------------------------------

def test_without_a_working_compiler_the_build_warns_and_keeps_pythonfmus_binary(tmp_path, monkeypatch):
    from ehsfmu.fmi.pythonfmu_edition import compile_status_layer

    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    with pytest.warns(UserWarning, match="the FMUs keep pythonfmu's binary"):
        assert compile_status_layer(tmp_path) is None


@pytest.mark.fmu
def test_an_fmu_with_pythonfmus_binary_alone_reports_a_bad_parameter_in_its_log(root, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from ehsfmu.fmi.pythonfmu_edition import STATUS_LAYER_INNER, build_fmu
    from ehsfmu.cosim.instances import log_for as _log_for, shared_callbacks as _shared_callbacks

    fmu = build_fmu(root / "fmus" / "HOSMCController.py", tmp_path, status_layer=None)
    assert f"binaries/linux64/{STATUS_LAYER_INNER}" not in zipfile.ZipFile(fmu).namelist()
    description = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    log = _log_for("plain")
    slave = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="HOSMCController",
                      instanceName="plain")
    slave.instantiate(loggingOn=True, callbacks=_shared_callbacks())
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([refs["eps"]], [-0.5])
    assert _status_of(slave.exitInitializationMode) == 0  # pythonfmu's binary: the error is in the log only
    assert any(s == 3 and "eps = -0.5 is invalid" in m for s, _, m in log)
    assert _status_of(slave.doStep, 0.0, 1e-4) == 2
    slave.terminate()
    slave.fmi2FreeInstance(slave.component)
