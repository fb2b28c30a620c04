"""Tier 3: the native FMI 2.0 edition is the pythonfmu edition without Python.

The native FMUs (the C models of ``native/models/`` behind ``harness/instance.c`` and
``harness/fmi2.c``, in ``fmus/native/`` and the packages ``ssp/native/``) must

- co-simulate every scenario of every package to the pythonfmu edition's results, and
  replay the cross-check references;
- declare the pythonfmu FMUs' variables, validate, and run in fmpy, fmpy's SSP runner and libcosim;
- keep FMI 2.0's FMU state, its serialization and variable communication steps;
- need no Python: no libpython, only fmi2 symbols, a C host in an environment without Python;
- run clean under AddressSanitizer and UndefinedBehaviorSanitizer in that C host;
- keep no memory over instantiate/free cycles and no state shared between instances;
- rebuild from the ``sources/`` they ship to the same outputs.
"""
from __future__ import annotations

import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import threading
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from ehsfmu.build import EDITIONS as EDITION_FOLDERS
from ehsfmu.cosim.libcosim_engine import libcosim_available, simulate_ssp_libcosim
from ehsfmu.cosim.master import CoSimulationError, simulate_ssp
from ehsfmu.cosim.ssp import read_ssp
from ehsfmu.fmi.native_edition import build_native_editions, compile_line, find_compiler, fmi_headers
from ehsfmu.fmi.toolchains import HOST
from ehsfmu.fmi.pythonfmu_edition import FMU_SCRIPTS
from sizes import sized

pytestmark = [pytest.mark.fmu, pytest.mark.skipif(find_compiler() is None, reason="no C compiler: no native edition")]

NAMES = FMU_SCRIPTS
PACKAGES = ("EHSForceControl", "EHSForceControl_PIOBC", "EHSForceControl_PI", "EHSForceControlHF",
            "EHSForceControlHF_PIOBC", "EHSForceControlHF_PI")
SCENARIOS = ("fig3", "fig6", "uncertain", "saturated")
EDITIONS = ("pythonfmu", "native")
#: The sanitizers of the native FMUs and of the C host that loads them.
SANITIZE = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all")
SANITIZER_REPORT = re.compile(r"AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer|runtime error:")
#: The functions of an FMI 2.0 co-simulation FMU (fmi2Functions.h, common and co-simulation).
FMI2_CS_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep",
    "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus",
    "fmi2GetStringStatus"}
#: Inputs held during the FMU-level runs below, per FMU.
INPUTS = {"EHSPlant": {"Vin": 1.5, "d1": 5.0, "d2": 50.0}, "EHSPlantHF": {"Vin": 1.5, "d1": 5.0, "d2": 50.0},
          "HOSMCController": {"F_meas": 900.0, "F_ref": 1200.0, "dF_ref": 400.0, "d3F_ref": -1600.0},
          "PIOBCController": {"F_meas": 0.0, "F_ref": 10.0, "dF_ref": 0.0},
          "PIController": {"F_meas": 900.0, "F_ref": 1200.0}, "ForceReference": {}, "DisturbanceSource": {},
          "LoadCell": {"F": 1200.0}}
#: Parameters of the state test below where the defaults would leave a state out (the sensor's noise
#: counter, filter and delay line).
STATE_PARAMETERS = {"LoadCell": {"noise_std": 0.5, "seed": 5, "filter_cutoff": 100.0, "delay_samples": 4}}
#: Length of the FMU-level runs: PIOBC on its own, without the plant that damps it, diverges
#: (its voltage reaches the chamber singularity of its plant model after some 40 ms).
STOP = {"PIOBCController": 0.03}


def _fmu(built, name, edition="native") -> Path:
    return built / "fmus" / EDITION_FOLDERS[edition] / f"{name}.fmu"


def _package(built, stem="EHSForceControl", edition="native") -> Path:
    return built / "ssp" / EDITION_FOLDERS[edition] / f"{stem}.ssp"


def _status_of(call, *args):
    from fmpy.fmi1 import FMICallException

    try:
        call(*args)
    except FMICallException as error:
        return error.status
    return 0


class _Fmu:
    """A built FMU through fmpy's FMU2Slave, initialized, with its log messages collected.

    Every instance of one FMU file shares one extraction, so one loaded copy of its library.
    """

    count = 0
    unzipped: dict = {}

    def __init__(self, path: Path, **parameters):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        from ehsfmu.cosim.instances import log_for, shared_callbacks

        self.description = read_model_description(str(path))
        self.refs = {v.name: v.valueReference for v in self.description.modelVariables}
        self.types = {v.name: v.type for v in self.description.modelVariables}
        self.outputs = [v.name for v in self.description.modelVariables if v.causality == "output"]
        _Fmu.count += 1
        self.name = f"native{_Fmu.count}"
        self.log = log_for(self.name)
        if str(path) not in _Fmu.unzipped:
            _Fmu.unzipped[str(path)] = extract(str(path))
        self.fmu = FMU2Slave(guid=self.description.guid, unzipDirectory=_Fmu.unzipped[str(path)],
                             modelIdentifier=self.description.coSimulation.modelIdentifier, instanceName=self.name)
        self.fmu.instantiate(loggingOn=False, callbacks=shared_callbacks())
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**parameters)
        self.fmu.exitInitializationMode()

    def set(self, **values):
        """Set variables by name, each with the setter of its type (Real, Integer, Boolean)."""
        setters = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean}
        for name, value in values.items():
            setters[self.types[name]]([self.refs[name]], [value])

    def get(self, *names):
        return self.fmu.getReal([self.refs[n] for n in names or self.outputs])

    def steps(self, first, count, h=1e-4):
        """``count`` steps from ``first * h`` with the inputs of :data:`INPUTS`; the outputs after each."""
        rows = []
        inputs = INPUTS[self.description.coSimulation.modelIdentifier]
        for k in range(first, first + count):
            if inputs:
                self.set(**{n: v + (0.5 * k if n in ("F_meas", "F") else 0.0) for n, v in inputs.items()})
            self.fmu.doStep(k * h, h)
            rows.append(self.get())
        return rows

    def close(self):
        self.fmu.terminate()
        self.fmu.fmi2FreeInstance(self.fmu.component)


# --- 1. both editions through the master ------------------------------------------------------

def _run(package, scenario, **options):
    """The master's result, or its CoSimulationError (holding the rows up to the failure)."""
    try:
        return simulate_ssp(package, scenario, **options)
    except CoSimulationError as error:
        return error


def _assert_alike(pythonfmu, native):
    """Same columns, times and values, bit for bit (docs/editions.md: the editions are bit-identical)."""
    assert native.dtype.names == pythonfmu.dtype.names
    np.testing.assert_array_equal(native["time"], pythonfmu["time"])
    for column in pythonfmu.dtype.names[1:]:
        np.testing.assert_array_equal(native[column], pythonfmu[column], err_msg=column)
    assert native.tobytes() == pythonfmu.tobytes()


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("stem", PACKAGES)
def test_every_scenario_of_every_package_co_simulates_alike_in_both_editions(built, stem, scenario):
    stop = sized(0.25, 1.0)  # 2500 steps at the reduced size
    pythonfmu, native = (_run(_package(built, stem, edition), scenario, stop=stop) for edition in EDITIONS)
    if isinstance(pythonfmu, CoSimulationError):
        # the reconstructed PIOBC drives its model of the HF plant into the chamber singularity
        assert isinstance(native, CoSimulationError), f"the native edition ran where pythonfmu failed: {pythonfmu}"
        assert str(native) == str(pythonfmu)
        assert (native.component, native.time) == (pythonfmu.component, pythonfmu.time)
        pythonfmu, native = pythonfmu.result, native.result
        assert len(native) > 100
    assert not isinstance(native, CoSimulationError), str(native)
    _assert_alike(pythonfmu, native)


def test_the_full_fig3_run_of_hosmc_is_bit_identical_in_both_editions(built):
    pythonfmu, native = (simulate_ssp(_package(built, edition=edition), "fig3") for edition in EDITIONS)
    assert len(native) == 100001  # the SSD's default experiment: 10 s at 1e-4 s
    assert pythonfmu.tobytes() == native.tobytes()  # bit for bit: the README's main job runs the native one


# --- 2. the cross-check references ------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_the_native_fmu_replays_the_cross_check_reference(built, name):
    from fmpy import simulate_fmu
    from fmpy.util import read_csv, validate_result

    folder = built / "fmus" / "cross-check" / name
    options = dict(line.split(", ") for line in (folder / f"{name}_ref.opt").read_text().splitlines())
    reference = read_csv(str(folder / f"{name}_ref.csv"))
    inputs = folder / f"{name}_in.csv"
    result = simulate_fmu(str(_fmu(built, name)), start_time=float(options["StartTime"]),
                          stop_time=float(options["StopTime"]), output_interval=float(options["StepSize"]),
                          input=read_csv(str(inputs)) if inputs.exists() else None,
                          output=list(reference.dtype.names[1:]))
    assert len(result) == len(reference)
    assert validate_result(result, reference) == 0
    for column in reference.dtype.names[1:]:
        scale = max(1.0, np.abs(reference[column]).max())
        assert np.abs(result[column] - reference[column]).max() <= 1e-9 * scale, column
        if column == "F":
            assert np.abs(result[column] - reference[column]).max() <= 1e-6


# --- 3. the model descriptions, fmpy, fmpy's SSP runner, libcosim -----------------------------

def _start(variable):
    """The start value as a number: the editions write it differently ('0' and '0.0')."""
    if variable.start is None:
        return None
    return {"Real": float, "Integer": int}.get(variable.type, lambda text: text in ("true", "1"))(variable.start)


def _declared(description):
    return [(v.name, v.valueReference, v.causality, v.variability, v.type, v.unit, v.description, v.initial,
             _start(v)) for v in description.modelVariables]


@pytest.mark.parametrize("name", NAMES)
def test_the_native_fmu_validates_and_declares_the_variables_of_the_pythonfmu_fmu(built, name):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(_fmu(built, name))) == []
    pythonfmu, native = (read_model_description(str(_fmu(built, name, edition))) for edition in EDITIONS)
    assert _declared(native) == _declared(pythonfmu)
    assert [u.name for u in native.unitDefinitions] == [u.name for u in pythonfmu.unitDefinitions]
    assert [o.variable.name for o in native.outputs] == [o.variable.name for o in pythonfmu.outputs]
    assert native.coSimulation.modelIdentifier == pythonfmu.coSimulation.modelIdentifier == name
    cs = native.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and cs.canHandleVariableCommunicationStepSize
    assert not cs.needsExecutionTool and not cs.canBeInstantiatedOnlyOncePerProcess


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_simulates_the_native_fmu_to_the_pythonfmu_fmus_outputs(built, name):
    from fmpy import simulate_fmu

    stop = STOP.get(name, 0.05)
    runs = [simulate_fmu(str(_fmu(built, name, edition)), stop_time=stop, step_size=1e-4, output_interval=1e-4,
                         start_values=INPUTS[name]) for edition in EDITIONS]
    assert runs[1].dtype.names == runs[0].dtype.names and len(runs[1]) == round(stop / 1e-4) + 1
    for column in runs[0].dtype.names:
        assert np.all(np.isfinite(runs[1][column]))
        np.testing.assert_array_equal(runs[1][column], runs[0][column], err_msg=column)  # bit for bit


@pytest.mark.parametrize("stem", PACKAGES)
def test_fmpy_simulate_ssp_runs_every_native_package(built, stem):
    from fmpy.ssp.simulation import simulate_ssp as fmpy_simulate_ssp

    result = fmpy_simulate_ssp(str(_package(built, stem)), stop_time=0.01, step_size=1e-4)
    assert {"reference.F_ref", "plant.F", "controller.Vin"} <= set(result.dtype.names)
    assert len(result) >= 100 and np.all(np.isfinite(result["plant.F"]))
    assert np.abs(result["disturbance.d1"]).max() > 0.0  # fmpy ignores the bindings, as for pythonfmu
    if stem == "EHSForceControl":
        pythonfmu = fmpy_simulate_ssp(str(_package(built, stem, "pythonfmu")), stop_time=0.01, step_size=1e-4)
        for column in pythonfmu.dtype.names:
            np.testing.assert_array_equal(result[column], pythonfmu[column], err_msg=column)  # bit for bit


@pytest.mark.skipif(not libcosim_available(), reason="libcosimpy is not installed")
def test_libcosim_runs_the_native_fig3_package_and_matches_the_jacobi_master(built):
    package = _package(built)
    ours = simulate_ssp(package, "fig3", stop=1.0, algorithm="jacobi")
    theirs = simulate_ssp_libcosim(package, "fig3", stop=1.0)
    assert theirs.dtype.names == ours.dtype.names
    assert np.all(np.isnan(theirs[0].tolist()[1:]))
    np.testing.assert_array_equal(theirs["time"], ours["time"])
    force, reference = ours["plant.F"][1:], theirs["plant.F"][1:]
    # the same scheme and initialization: rounding apart (tests/test_interop.py, docs/import-into-other-tools.md)
    assert np.sqrt(np.mean((force - reference) ** 2)) < 1e-13 * np.sqrt(np.mean(force ** 2))
    # the same FMU at the same instants, but libcosim hands it times it keeps in integer nanoseconds: a time
    # one ulp off ours gives a reference one ulp off (1.9e-16 relative at most, measured), never more
    np.testing.assert_allclose(theirs["reference.F_ref"][1:], ours["reference.F_ref"][1:], rtol=4.5e-16, atol=0)
    # and libcosim sees the same FMUs in both editions
    pythonfmu = simulate_ssp_libcosim(_package(built, edition="pythonfmu"), "fig3", stop=0.05)
    for column in pythonfmu.dtype.names:
        np.testing.assert_array_equal(theirs[column][:len(pythonfmu)], pythonfmu[column], err_msg=column)


# --- 4. FMU state, serialization, variable steps ---------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_a_serialized_state_restores_another_instance_bit_identically(built, name):
    parameters = STATE_PARAMETERS.get(name, {})
    first = _Fmu(_fmu(built, name), **parameters)
    first.steps(0, 40)
    state = first.fmu.getFMUstate()
    serialized = first.fmu.serializeFMUstate(state)
    first.fmu.freeFMUstate(state)
    at_state = first.get()
    later = first.steps(40, 30)

    second = _Fmu(_fmu(built, name), **parameters)  # a fresh instance, at t = 0
    second.steps(0, 3)
    restored = second.fmu.deSerializeFMUstate(serialized)
    second.fmu.setFMUstate(restored)
    assert second.get() == at_state
    assert second.fmu.serializeFMUstate(restored) == serialized
    second.fmu.freeFMUstate(restored)
    assert second.steps(40, 30) == later
    assert later[-1] != at_state
    first.close()
    second.close()


def test_deserializing_garbage_is_fmi2error_with_a_message(built):
    plant, controller = _Fmu(_fmu(built, "EHSPlant")), _Fmu(_fmu(built, "HOSMCController"))
    state = plant.fmu.getFMUstate()
    serialized = plant.fmu.serializeFMUstate(state)
    plant.fmu.freeFMUstate(state)
    state = controller.fmu.getFMUstate()
    other = controller.fmu.serializeFMUstate(state)
    controller.fmu.freeFMUstate(state)
    size = len(serialized)
    guid = plant.description.guid
    header = len(b"ehsfmu-state 1\0") + 64
    wrong_size = bytearray(serialized)
    wrong_size[header:header + 8] = (size - header - 8 + 1).to_bytes(8, sys.byteorder)
    damaged = bytearray(serialized)
    damaged[header + 8:header + 12] = (1000).to_bytes(4, sys.byteorder)  # the phase of the life cycle
    cases = [(bytes(np.random.default_rng(3).integers(0, 256, size, dtype=np.uint8)),
              f"the serialized FMU state ({size} bytes) is not a state of EHSPlant {guid}"),
             (b"", f"the serialized FMU state (0 bytes) is not a state of EHSPlant {guid}"),
             (serialized[:-1], f"the serialized FMU state ({size - 1} bytes) is not a state of EHSPlant {guid}"),
             (other, f"the serialized FMU state ({len(other)} bytes) is not a state of EHSPlant {guid}"),
             (bytes(wrong_size), f"the serialized FMU state has {size - header - 8 + 1} bytes of state, EHSPlant "
                                 f"has {size - header - 8}"),
             (bytes(damaged), "the serialized FMU state of EHSPlant is damaged (its life cycle is invalid)")]
    before = plant.get()
    for garbage, message in cases:
        plant.log.clear()
        assert _status_of(plant.fmu.deSerializeFMUstate, garbage) == 3
        assert [m for s, _, m in plant.log if s == 3] == [message]
    assert plant.get() == before
    restored = plant.fmu.deSerializeFMUstate(serialized)  # the instance still takes a good state
    plant.fmu.setFMUstate(restored)
    plant.fmu.freeFMUstate(restored)
    assert plant.steps(0, 5)[-1] != before
    plant.close()
    controller.close()


@pytest.mark.parametrize("name", ["EHSPlant", "EHSPlantHF"])
def test_one_step_of_ten_max_steps_equals_ten_steps_of_max_step(built, name):
    one, many = _Fmu(_fmu(built, name)), _Fmu(_fmu(built, name))
    max_step = one.fmu.getReal([one.refs["max_step"]])[0]
    for fmu in (one, many):
        fmu.set(Vin=2.0, d1=5.0, d2=50.0)
    one.fmu.doStep(0.0, 10 * max_step)
    for k in range(10):
        many.fmu.doStep(k * max_step, max_step)
    assert one.get() == many.get()  # bit-identical: 10 sub-steps of exactly max_step
    one.close()
    many.close()


#: HOSMCController's sampled-data design (design = 1, sampled_control.c) with options off their defaults.
SAMPLED = {"design": 1, "reference_derivatives": 2, "valve_bandwidth": 600.0, "implicit_switching_gain": 50.0,
           "saturate_output": True, "Vmax": 2.0}


def test_the_sampled_design_s_serialized_state_restores_another_instance_bit_identically(built):
    """design = 1 keeps its state in the instance's SampledHOSMC member: FMU state and serialization carry it."""
    first = _Fmu(_fmu(built, "HOSMCController"), **SAMPLED)
    first.steps(0, 40, h=1e-3)
    state = first.fmu.getFMUstate()
    serialized = first.fmu.serializeFMUstate(state)
    first.fmu.freeFMUstate(state)
    at_state = first.get()
    later = first.steps(40, 30, h=1e-3)
    second = _Fmu(_fmu(built, "HOSMCController"), **SAMPLED)
    second.steps(0, 3, h=1e-3)
    restored = second.fmu.deSerializeFMUstate(serialized)
    second.fmu.setFMUstate(restored)
    second.fmu.freeFMUstate(restored)
    assert second.get() == at_state
    assert second.steps(40, 30, h=1e-3) == later
    assert later[-1] != at_state
    default = _Fmu(_fmu(built, "HOSMCController"))
    assert default.steps(0, 70, h=1e-3)[-1] != later[-1]  # design = 1 ran, not design 0
    for fmu in (first, second, default):
        fmu.close()


def _variable_step_traces(built, name: str, sizes: list[float], **parameters) -> list[np.ndarray]:
    """The outputs after each step of ``sizes`` (the host's time summed, as a variable-step host does), per
    edition (EDITIONS' order), with the FMU's test inputs and ``parameters``."""
    rows = []
    for edition in EDITIONS:
        fmu = _Fmu(_fmu(built, name, edition), **parameters)
        fmu.set(**INPUTS[name])
        t, trace = 0.0, []
        for h in sizes:
            fmu.fmu.doStep(t, h)
            t += h
            trace.append(fmu.get())
        rows.append(np.array(trace))
        fmu.close()
    return rows


def test_the_sampled_design_over_variable_steps_gives_the_pythonfmu_fmus_outputs(built):
    """design = 1 takes its feedback period from the first step; later steps of other sizes (with RK4
    sub-steps) run the same in both editions, bit for bit."""
    rows = _variable_step_traces(built, "HOSMCController", [1e-3, 3e-4, 2e-3, 1e-3, 7e-4, 1.5e-3] * 4, **SAMPLED)
    assert np.all(np.isfinite(rows[1]))
    assert np.array_equal(rows[1].view(np.uint64), rows[0].view(np.uint64))


@pytest.mark.parametrize("name", ["EHSPlant", "HOSMCController", "PIOBCController"])
def test_variable_communication_steps_with_sub_steps_give_the_pythonfmu_fmus_outputs(built, name):
    rows = _variable_step_traces(built, name, [1e-4, 3e-4, 2.5e-5, 1e-3, 7e-5, 1e-4, 4.5e-4, 2e-4] * 3)
    assert np.all(np.isfinite(rows[1]))
    np.testing.assert_array_equal(rows[1], rows[0])  # bit for bit


# --- 5. no Python: the binaries and a C host -------------------------------------------------

@pytest.fixture(scope="module")
def unpacked(built, tmp_path_factory):
    """Every native FMU unzipped: {name: (folder, library, model description)}."""
    from fmpy import read_model_description

    root = tmp_path_factory.mktemp("native_unpacked")
    out = {}
    for name in NAMES:
        zipfile.ZipFile(_fmu(built, name)).extractall(root / name)
        out[name] = (root / name, root / name / "binaries" / "linux64" / f"{name}.so",
                     read_model_description(str(_fmu(built, name))))
    return out


def test_the_native_binaries_link_no_python_and_export_only_the_fmi2_functions(unpacked):
    for name, (_, library, _) in unpacked.items():
        dynamic = subprocess.run(["readelf", "-d", str(library)], capture_output=True, text=True, check=True).stdout
        needed = re.findall(r"\(NEEDED\)\s+Shared library: \[(.+?)\]", dynamic)
        assert needed and set(needed) <= {"libm.so.6", "libc.so.6"}, (name, needed)
        linked = subprocess.run(["ldd", str(library)], capture_output=True, text=True, check=True).stdout
        assert "python" not in linked.lower(), (name, linked)
        symbols = subprocess.run(["nm", "-D", "--defined-only", str(library)], capture_output=True, text=True,
                                 check=True).stdout.split()
        exported = set(symbols[2::3])
        assert exported == FMI2_CS_FUNCTIONS, (name, exported ^ FMI2_CS_FUNCTIONS)


def _compile_host(source: Path, target: Path, flags=()):
    headers = fmi_headers(2)[0].parent
    command = [find_compiler(), "-O1", "-g", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Wextra", "-Werror",
               *flags, f"-I{headers}", "-o", str(target), str(source), "-ldl", "-lm"]
    run = subprocess.run(command, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return target


@pytest.fixture(scope="module")
def hosts(root, tmp_path_factory):
    """The C programs of tests/c_host: {"host", "calls", "host_asan", "calls_asan"}."""
    folder = tmp_path_factory.mktemp("native_hosts")
    programs = {}
    for program in ("host", "calls"):
        source = root / "tests" / "c_host" / f"fmi2_{program}.c"
        programs[program] = _compile_host(source, folder / program)
        programs[f"{program}_asan"] = _compile_host(source, folder / f"{program}_asan", SANITIZE)
    return programs


def _without_python_environment(**extra):
    """The environment of a host that knows nothing of Python."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PYTHON", "VIRTUAL_ENV", "EHSFMU_", "CONDA")) and k not in ("LD_PRELOAD",
                                                                                             "LD_LIBRARY_PATH")}
    env.update(extra)
    return env


def _parameter_argument(refs, parameters):
    """The C host's PARAMETERS argument for an SSV's parameter set."""
    items = []
    for name, (kind, text) in parameters.items():
        if kind == "Integer":
            items.append(f"i:{refs[name]}={int(text)}")
        elif kind == "Boolean":
            items.append(f"b:{refs[name]}={int(text.strip().lower() in ('1', 'true'))}")
        else:
            items.append(f"{refs[name]}={float(text)!r}")
    return ",".join(items)


def _replay_in_the_c_host(host, package, scenario, result, folder: Path, env):
    """Each component of the package alone in the C host, fed the inputs the master gave it.

    Returns {component: (completed process, outputs it wrote, outputs the master recorded)}.
    """
    from fmpy import read_model_description

    system = read_ssp(package, scenario)
    runs = {}
    with zipfile.ZipFile(package) as archive:
        for component in system.components:
            fmu = folder / f"{component.name}.fmu"
            fmu.write_bytes(archive.read(component.source))
            description = read_model_description(str(fmu))
            refs = {v.name: v.valueReference for v in description.modelVariables}
            unzipped = folder / component.name
            zipfile.ZipFile(fmu).extractall(unzipped)
            inputs, outputs = component.connector_names("input"), component.connector_names("output")
            library = unzipped / "binaries" / "linux64" / f"{description.coSimulation.modelIdentifier}.so"
            command = [str(host), str(library), description.guid, (unzipped / "resources").as_uri(),
                       repr(float(result["time"][1])), ",".join(str(refs[n]) for n in inputs),
                       ",".join(str(refs[n]) for n in outputs)]
            if component.parameters:
                command.append(_parameter_argument(refs, component.parameters))
            columns = [result[f"{component.name}.{n}"] for n in inputs]
            feed = "".join(" ".join(repr(float(c[k])) for c in columns) + "\n" for k in range(len(result)))
            run = subprocess.run(command, input=feed, capture_output=True, text=True, env=env)
            got = np.array([[float(x) for x in line.split(",")] for line in run.stdout.split()])
            expected = np.column_stack([result[f"{component.name}.{n}"] for n in outputs])
            runs[component.name] = (run, got, expected)
    return runs


def test_a_c_host_without_python_reproduces_the_masters_fig3_run_bit_identically(built, hosts, tmp_path):
    package = _package(built)
    result = simulate_ssp(package, "fig3", stop=0.5)
    env = _without_python_environment()
    assert not any(k.startswith("PYTHON") for k in env)
    runs = _replay_in_the_c_host(hosts["host"], package, "fig3", result, tmp_path, env)
    assert set(runs) == {"reference", "controller", "plant", "sensor", "disturbance"}
    for component, (run, got, expected) in runs.items():
        assert run.returncode == 0, (component, run.stderr)
        assert got.shape == expected.shape == (5001, expected.shape[1]), component
        np.testing.assert_array_equal(got, expected, err_msg=component)


def _calls_command(program, unpacked, name, cycles=1, discard=None):
    """fmi2_calls on one unpacked native FMU, with its first input, output and Real parameter."""
    folder, library, description = unpacked[name]
    variables = description.modelVariables
    first_input = next((v.valueReference for v in variables if v.causality == "input"), None)
    first_output = next(v.valueReference for v in variables if v.causality == "output")
    parameter = next(v.valueReference for v in variables if v.causality == "parameter" and v.type == "Real")
    command = [str(program), str(library), description.guid, (folder / "resources").as_uri(),
               "-" if first_input is None else str(first_input), str(first_output), str(parameter), str(cycles)]
    return command + ([repr(discard)] if discard is not None else [])


@pytest.mark.parametrize("name", NAMES)
def test_bad_calls_from_a_c_host_get_fmi2error_with_a_message_and_never_crash(unpacked, hosts, name):
    command = _calls_command(hosts["calls"], unpacked, name, discard=1e6 if name == "EHSPlant" else None)
    run = subprocess.run(command, capture_output=True, text=True, env=_without_python_environment())
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr
    assert "FAIL" not in run.stdout and run.stdout.count("\nok ") > 100
    assert (name == "EHSPlant") == ("ok the failure is discarded" in run.stdout)


# --- 6. sanitizers ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def sanitized(tmp_path_factory):
    """Every native FMU built with AddressSanitizer and UndefinedBehaviorSanitizer: {name: fmu}."""
    folder = tmp_path_factory.mktemp("native_asan")
    fmus = build_native_editions({2: folder}, SANITIZE, (HOST,))  # each C file compiled once, for all of them
    return {fmu.stem: fmu for fmu in fmus}


def _sanitizer_environment():
    return _without_python_environment(ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:abort_on_error=0",
                                       UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")


FAULTS = r"""
#include <stdlib.h>
#include <string.h>
int main(int argc, char **argv) {
    char *p = malloc(8);
    int fault = argc > 1 ? atoi(argv[1]) : 0;
    if (fault == 0) { p = NULL; return 0; }                           /* a leak */
    if (fault == 1) { memset(p, 0, 8); int r = p[argc + 7]; free(p); return r; } /* a read past the end */
    free(p);
    return 1 << (argc + 40);                                          /* a shift too large */
}
"""


def test_the_sanitizers_report_what_they_should(tmp_path):
    """A control for the sanitizer tests: the same flags and environment catch a leak, an overflow, UB."""
    source = tmp_path / "faults.c"
    source.write_text(FAULTS)
    program = tmp_path / "faults"
    subprocess.run([find_compiler(), "-std=c99", "-O0", *SANITIZE, "-o", str(program), str(source)], check=True)
    for fault, report in (("0", "LeakSanitizer"), ("1", "AddressSanitizer: heap-buffer-overflow"),
                          ("2", "runtime error: shift exponent")):
        run = subprocess.run([str(program), fault], capture_output=True, text=True, env=_sanitizer_environment())
        assert run.returncode != 0 and report in run.stderr, (fault, run.returncode, run.stderr[-2000:])


def test_fig3_runs_clean_under_the_sanitizers_in_the_c_host(built, sanitized, hosts, tmp_path):
    from ehsfmu.cosim.ssp import pack_ssp

    package = pack_ssp(Path(__file__).resolve().parents[1] / "ssp" / "EHSForceControl.ssd",
                       next(iter(sanitized.values())).parent, tmp_path / "asan.ssp")
    result = simulate_ssp(_package(built), "fig3", stop=0.5)
    runs = _replay_in_the_c_host(hosts["host_asan"], package, "fig3", result, tmp_path, _sanitizer_environment())
    for component, (run, got, expected) in runs.items():
        assert not SANITIZER_REPORT.search(run.stderr), (component, run.stderr[-4000:])
        assert run.returncode == 0, (component, run.stderr[-2000:])
        np.testing.assert_array_equal(got, expected, err_msg=component)


@pytest.mark.parametrize("name", NAMES)
def test_the_bad_input_paths_run_clean_under_the_sanitizers(sanitized, hosts, tmp_path, name):
    """Every bad call of fmi2_calls, 20 instantiate/free cycles, leaks checked at the end."""
    zipfile.ZipFile(sanitized[name]).extractall(tmp_path / name)
    from fmpy import read_model_description

    unpacked = {name: (tmp_path / name, tmp_path / name / "binaries" / "linux64" / f"{name}.so",
                       read_model_description(str(sanitized[name])))}
    command = _calls_command(hosts["calls_asan"], unpacked, name, cycles=20,
                             discard=1e6 if name == "EHSPlant" else None)
    run = subprocess.run(command, capture_output=True, text=True, env=_sanitizer_environment())
    assert not SANITIZER_REPORT.search(run.stderr + run.stdout), run.stderr[-4000:]
    assert run.returncode == 0 and "FAIL" not in run.stdout, run.stdout[-3000:]


@pytest.mark.parametrize("name,parameter,value,feed,code,messages", [
    ("HOSMCController", "eps", -0.01, "0 1200 0 0 0\n" * 3, 7,
     ["fmi2ExitInitializationMode returned 3", "eps = -0.01 is invalid: allowed range > 0, finite"]),
    ("HOSMCController", None, None, "0 1200 0 0 0\n" * 3 + "nan 1200 0 0 0\n", 9,
     ["fmi2DoStep failed at step 3: 3", "input F_meas = nan is invalid: allowed range finite"]),
    ("EHSPlant", "V01", 0.0, "0 0 0\n" * 3, 7, ["V01 = 0.0 is invalid: allowed range > 0, finite"]),
    ("EHSPlant", None, None, "0 0 0\n" + "1e6 0 0\n" * 100, 9,
     ["fmi2DoStep failed at step", ": 2", "ChamberVolumeError: chamber volume vanished"])])
def test_the_c_host_gets_the_fmus_errors_under_the_sanitizers(sanitized, hosts, tmp_path, name, parameter, value,
                                                               feed, code, messages):
    from fmpy import read_model_description

    description = read_model_description(str(sanitized[name]))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    zipfile.ZipFile(sanitized[name]).extractall(tmp_path)
    inputs = [v.name for v in description.modelVariables if v.causality == "input"]
    command = [str(hosts["host_asan"]), str(tmp_path / "binaries" / "linux64" / f"{name}.so"), description.guid,
               (tmp_path / "resources").as_uri(), "1e-4", ",".join(str(refs[n]) for n in inputs),
               str(next(v.valueReference for v in description.modelVariables if v.causality == "output"))]
    if parameter is not None:
        command.append(f"{refs[parameter]}={value!r}")
    run = subprocess.run(command, input=feed, capture_output=True, text=True, env=_sanitizer_environment())
    assert not SANITIZER_REPORT.search(run.stderr), run.stderr[-4000:]
    assert run.returncode == code, run.stderr
    for message in messages:
        assert message in run.stderr, run.stderr


def test_the_sampled_design_runs_clean_under_the_sanitizers_and_computes_the_python_model(sanitized, hosts,
                                                                                        tmp_path):
    """HOSMCController with design = 1 (sampled_control.c) in the sanitized build, 500 steps of 1 ms in the C
    host: no report, and every output the Python SampledHOSMC's, bit for bit (the sanitizers change no
    arithmetic). The derivative inputs are unconnected (zero) for the first half: backward differences, then
    the inputs (reference_derivatives = 0)."""
    from fmpy import read_model_description

    from ehsfmu.models.parameters import ControllerParameters
    from ehsfmu.models.reference import sine_reference
    from ehsfmu.models.sampled_control import SampledHOSMC

    name, h, steps = "HOSMCController", 1e-3, 500
    values = {"design": 1, "saturate_output": True, "Vmax": 4.0, "valve_bandwidth": 600.0,
              "implicit_switching_gain": 20.0}
    description = read_model_description(str(sanitized[name]))
    variables = {v.name: v for v in description.modelVariables}
    zipfile.ZipFile(sanitized[name]).extractall(tmp_path)
    inputs = [v.name for v in description.modelVariables if v.causality == "input"]
    outputs = [v.name for v in description.modelVariables if v.causality == "output"]
    parameters = ",".join(f"i:{variables[k].valueReference}={v}" if variables[k].type == "Integer" else
                          f"b:{variables[k].valueReference}={int(v)}" if variables[k].type == "Boolean" else
                          f"{variables[k].valueReference}={v!r}" for k, v in values.items())
    rows = []
    for k in range(steps + 1):
        reference = sine_reference(k * h, 1200.0, 200.0, 2.0)
        measured = 1150.0 + 200.0 * math.sin(2.0 * (k * h - 0.05))
        rows.append((measured, *(reference if k >= steps // 2 else (reference[0], 0.0, 0.0, 0.0))))
    command = [str(hosts["host_asan"]), str(tmp_path / "binaries" / "linux64" / f"{name}.so"), description.guid,
               (tmp_path / "resources").as_uri(), repr(h), ",".join(str(variables[n].valueReference) for n in inputs),
               ",".join(str(variables[n].valueReference) for n in outputs), parameters]
    feed = "".join(" ".join(repr(x) for x in row) + "\n" for row in rows)
    run = subprocess.run(command, input=feed, capture_output=True, text=True, env=_sanitizer_environment())
    assert not SANITIZER_REPORT.search(run.stderr), run.stderr[-4000:]
    assert run.returncode == 0, run.stderr[-2000:]
    got = np.array([[float(x) for x in line.split(",")] for line in run.stdout.split()])
    model = SampledHOSMC(ControllerParameters(**values))
    expected = []
    for k, row in enumerate(rows):
        if k:
            model.advance(h)
        expected.append((model.sample(row[0], row[1:]), *model.state_estimate(), model.s))
    assert inputs == ["F_meas", "F_ref", "dF_ref", "d2F_ref", "d3F_ref"] and outputs[0] == "Vin"
    assert got.shape == (steps + 1, 5)
    assert np.array_equal(got.view(np.uint64), np.array(expected).view(np.uint64))
    assert model.derivatives_seen == 1 and np.ptp(got[:, 0]) > 0.1


# --- 7. memory and threads --------------------------------------------------------------------

def test_1000_instantiate_free_cycles_of_each_native_fmu_keep_the_memory(built):
    script = """
import json, resource, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20

growth = {}
for path in sys.argv[1:]:
    description = read_model_description(path)
    name = description.coSimulation.modelIdentifier
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(path), modelIdentifier=name, instanceName=name)

    def cycle():
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        for k in range(5):
            fmu.doStep(k * 1e-4, 1e-4)
        state = fmu.getFMUstate()
        fmu.setFMUstate(fmu.deSerializeFMUstate(fmu.serializeFMUstate(state), state))
        fmu.freeFMUstate(state)
        fmu.terminate()
        fmu.fmi2FreeInstance(fmu.component)

    for _ in range(100):
        cycle()
    start = rss()
    for _ in range(1000):
        cycle()
    growth[name] = rss() - start
    fmu.freeLibrary()
print(json.dumps(growth))
"""
    run = subprocess.run([sys.executable, "-c", script, *(str(_fmu(built, n)) for n in NAMES)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-3000:]
    growth = json.loads(run.stdout.splitlines()[-1])
    assert set(growth) == set(NAMES)
    assert all(megabytes <= 5.0 for megabytes in growth.values()), growth


def _closed_loop(built, force, steps, barrier=None):
    """Plant and HOSMC controller in a loop of ``steps`` steps of 1e-4 s towards ``force``: the force trace."""
    plant, controller = _Fmu(_fmu(built, "EHSPlant")), _Fmu(_fmu(built, "HOSMCController"))
    set_plant, set_controller = plant.fmu.setReal, controller.fmu.setReal
    plant_in, plant_out = [plant.refs["Vin"]], [plant.refs["F"]]
    controller_in = [controller.refs[n] for n in ("F_meas", "F_ref")]
    controller_out = [controller.refs["Vin"]]
    trace = np.empty((steps, 2))
    voltage = 0.0
    if barrier is not None:
        barrier.wait()
    for k in range(steps):
        set_plant(plant_in, [voltage])
        plant.fmu.doStep(k * 1e-4, 1e-4)
        measured = plant.fmu.getReal(plant_out)[0]
        set_controller(controller_in, [measured, force])
        controller.fmu.doStep(k * 1e-4, 1e-4)
        voltage = controller.fmu.getReal(controller_out)[0]
        trace[k] = measured, voltage
    plant.close()
    controller.close()
    return trace


def test_two_loops_in_two_threads_give_what_they_give_one_after_the_other(built):
    steps = 3000
    alone = [_closed_loop(built, force, steps) for force in (1200.0, 800.0)]
    barrier = threading.Barrier(2)
    together = [None, None]

    def work(index, force):
        together[index] = _closed_loop(built, force, steps, barrier)

    threads = [threading.Thread(target=work, args=(i, f)) for i, f in enumerate((1200.0, 800.0))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert alone[0].tobytes() != alone[1].tobytes()
    assert together[0].tobytes() == alone[0].tobytes() and together[1].tobytes() == alone[1].tobytes()


# --- 8. rebuilt from its sources --------------------------------------------------------------

def _rebuild(built, name, folder: Path) -> Path:
    """The FMU with a binary compiled by the command in its sources/README.txt."""
    zipfile.ZipFile(_fmu(built, name)).extractall(folder)
    readme = (folder / "sources" / "README.txt").read_text()
    line = next(text.strip() for text in readme.splitlines() if text.strip().startswith("cc -shared"))
    assert line == compile_line(name, 2)
    command = shlex.split(line)
    command[0] = shutil.which("cc") or find_compiler()
    binary = folder / "sources" / f"{name}.so"
    run = subprocess.run(command, cwd=folder / "sources", capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert binary.is_file()
    rebuilt = folder / f"{name}.fmu"
    inside = f"binaries/linux64/{name}.so"
    with zipfile.ZipFile(_fmu(built, name)) as source, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as out:
        for item in source.namelist():
            out.writestr(item, binary.read_bytes() if item == inside else source.read(item))
    return rebuilt


#: The FMUs rebuilt from their sources: the loop of the paper (every FMU compiles the same model files).
REBUILT = ("EHSPlant", "HOSMCController")


def test_an_fmu_rebuilt_from_its_own_sources_gives_the_shipped_binarys_outputs(built, tmp_path):
    from fmpy import simulate_fmu

    with ThreadPoolExecutor(max_workers=len(REBUILT)) as pool:
        rebuilt = dict(zip(REBUILT, pool.map(lambda n: _rebuild(built, n, tmp_path / n), REBUILT)))
    for name, fmu in rebuilt.items():
        stop = STOP.get(name, 0.05)
        shipped, fresh = (simulate_fmu(str(path), stop_time=stop, step_size=1e-4, output_interval=1e-4,
                                       start_values=INPUTS[name]) for path in (_fmu(built, name), fmu))
        assert len(fresh) == round(stop / 1e-4) + 1 and fresh.tobytes() == shipped.tobytes(), name
