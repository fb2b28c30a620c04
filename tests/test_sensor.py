"""The load cell (ehsfmu.models.sensor) and its C twin (sensor.c), bit for bit.

The pure model: a pass-through with every parameter zero, the noise's statistics and its
dependence on (seed, k) alone, the filter, the ADC's range and step, the delay. The C twin:
the noise generator and every reading of a run equal to the Python model's, bit for bit,
over drawn parameter sets, through the FMU part (LoadCell_initialize / LoadCell_step on a
ctypes mirror of LoadCellInstance) as the native harness drives it.
"""
from __future__ import annotations

import ctypes
import math
import random
import re
import struct
import zipfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehsfmu.fmi.native_edition import ctypes_structure, to_ctypes
from ehsfmu.models.parameters import LoadCellParameters
from ehsfmu.models.sensor import GOLDEN_GAMMA, LoadCell, noise_key, noise_sample, splitmix64
from sizes import examples

MAX_DELAY = 16


def bits(x: float) -> bytes:
    return struct.pack("<d", x)


def run(params: LoadCellParameters, forces, step: float = 1e-3) -> list[float]:
    """The readings of ``forces`` at samples 0, 1, ... (the first at initialization, then after each step)."""
    cell = LoadCell(params)
    readings = [cell.sample(forces[0])]
    for force in forces[1:]:
        cell.advance(step)
        readings.append(cell.sample(force))
    return readings


# ---- the pure model ------------------------------------------------------------------------------

def test_splitmix64_is_the_published_generator():
    """The finalizer with the increment gives splitmix64's stream: its first outputs from seed 0 are known
    (Vigna's reference: 0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F)."""
    stream = [splitmix64(n * GOLDEN_GAMMA) for n in (1, 2, 3)]
    assert stream == [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F]


forces = st.lists(st.floats(-2e4, 2e4, allow_nan=False) | st.sampled_from([0.0, -0.0, 5e-324]), min_size=1,
                  max_size=50)


@settings(max_examples=examples(200), deadline=None)
@given(forces=forces)
def test_all_zero_parameters_pass_the_force_through_bit_for_bit(forces):
    assert [bits(r) for r in run(LoadCellParameters(), forces)] == [bits(f) for f in forces]


def test_noise_is_a_standard_gaussian_scaled_by_noise_std():
    n = 200_000
    readings = run(LoadCellParameters(noise_std=0.5, seed=7), [1200.0] * n)
    errors = [r - 1200.0 for r in readings]
    mean = sum(errors) / n
    std = math.sqrt(sum((e - mean) ** 2 for e in errors) / (n - 1))
    assert abs(mean) < 4 * 0.5 / math.sqrt(n)               # 4 standard errors of the mean
    assert abs(std / 0.5 - 1.0) < 4 / math.sqrt(2 * n)       # 4 standard errors of the std
    inside = sum(abs(e) < 0.5 for e in errors) / n          # one sigma: 68.27 %
    assert abs(inside - 0.6827) < 0.005
    lag1 = sum(a * b for a, b in zip(errors, errors[1:])) / ((n - 1) * std ** 2)
    assert abs(lag1) < 4 / math.sqrt(n)                      # white at the samples


def test_noise_sample_k_depends_on_seed_and_k_alone():
    key = noise_key(3)
    forward = [noise_sample(key, k) for k in range(100)]
    backward = [noise_sample(key, k) for k in reversed(range(100))][::-1]
    assert forward == backward
    assert forward != [noise_sample(noise_key(4), k) for k in range(100)]
    cell = LoadCell(LoadCellParameters(noise_std=1.0, seed=3))
    assert [cell.sample(0.0) if cell.advance(1e-3) is None else None for _ in range(100)] == forward


def test_a_saved_state_gives_the_same_readings_again():
    params = LoadCellParameters(noise_std=0.3, seed=11, filter_cutoff=200.0, resolution=0.1, delay_samples=3)
    cell = LoadCell(params)
    cell.sample(5.0)
    for k in range(1, 40):
        cell.advance(1e-3)
        cell.sample(5.0 + k)
    saved = dict(cell.__dict__)
    rest = []
    for k in range(40, 80):
        cell.advance(1e-3)
        rest.append(cell.sample(5.0 + k))
    cell.__dict__.clear()
    cell.__dict__.update(saved)
    again = []
    for k in range(40, 80):
        cell.advance(1e-3)
        again.append(cell.sample(5.0 + k))
    assert again == rest
    assert rest == run(params, [5.0 + k for k in range(80)])[40:]


@pytest.mark.parametrize("d", [1, 2, 5, MAX_DELAY])
def test_a_delay_of_d_samples_is_exactly_d_steps(d):
    forces = [float(k * k) for k in range(60)]
    readings = run(LoadCellParameters(delay_samples=d), forces)
    assert readings == [forces[max(k - d, 0)] for k in range(60)]


def test_quantization_gives_the_nearest_multiple_ties_to_even():
    q = 0.25
    readings = run(LoadCellParameters(resolution=q), [1.1, 1.125, 1.375, -0.13, 2.0, -1.0])
    assert readings == [1.0, 1.0, 1.5, -0.25, 2.0, -1.0]
    rng = random.Random(5)
    for _ in range(1000):
        f = rng.uniform(-2e4, 2e4)
        (r,) = run(LoadCellParameters(resolution=40000.0 / 2 ** 16), [f])
        n = round(r / (40000.0 / 2 ** 16))
        assert abs(r - n * (40000.0 / 2 ** 16)) <= 1e-9 * abs(r)
        assert abs(r - f) <= 0.5 * 40000.0 / 2 ** 16 * (1 + 1e-12)


def test_bias_and_full_scale_clip_the_reading():
    readings = run(LoadCellParameters(bias=2.0, full_scale=100.0), [0.0, 97.0, 99.0, 500.0, -101.0, -1e4])
    assert readings == [2.0, 99.0, 100.0, 100.0, -99.0, -100.0]


def test_the_filter_is_the_exact_first_order_step_response():
    fc, h = 50.0, 1e-3
    readings = run(LoadCellParameters(filter_cutoff=fc), [0.0] + [1.0] * 30, step=h)
    a = math.exp(-2 * math.pi * fc * h)
    assert readings[0] == 0.0
    for k in range(1, 31):
        assert readings[k] == pytest.approx(1.0 - a ** k, rel=1e-13, abs=1e-15)
    # a filter of infinite cutoff is none, and adds no delay
    assert run(LoadCellParameters(filter_cutoff=1e6), [0.0, 1.0, 2.0]) == [0.0, 1.0, 2.0]


@pytest.mark.parametrize("field, value", [("seed", -1), ("seed", 2 ** 31), ("delay_samples", 17),
                                          ("delay_samples", -1), ("noise_std", -0.1), ("resolution", math.nan),
                                          ("filter_cutoff", math.inf), ("full_scale", -1.0)])
def test_bad_parameters_are_refused_naming_the_variable_and_range(field, value):
    with pytest.raises(ValueError, match=rf"^{field} = .* is invalid: allowed range "):
        LoadCellParameters(**{field: value})


# ---- the C twin ------------------------------------------------------------------------------------

class LoadCellState(ctypes.Structure):
    _fields_ = [("key", ctypes.c_uint64), ("count", ctypes.c_uint64), ("step", ctypes.c_double),
                ("filtered", ctypes.c_double), ("delay_line", ctypes.c_double * MAX_DELAY),
                ("noise", ctypes.c_double), ("reading", ctypes.c_double)]


class LoadCellSignals(ctypes.Structure):
    _fields_ = [("F", ctypes.c_double), ("F_meas", ctypes.c_double), ("noise", ctypes.c_double)]


class LoadCellInstance(ctypes.Structure):
    _fields_ = [("io", LoadCellSignals), ("params", ctypes_structure(LoadCellParameters)),
                ("sensor", LoadCellState)]


@pytest.fixture(scope="module")
def c(native_models):
    lib = native_models
    lib.splitmix64.restype, lib.splitmix64.argtypes = ctypes.c_uint64, [ctypes.c_uint64]
    lib.noise_key.restype, lib.noise_key.argtypes = ctypes.c_uint64, [ctypes.c_uint64]
    lib.noise_sample.restype, lib.noise_sample.argtypes = ctypes.c_double, [ctypes.c_uint64, ctypes.c_uint64]
    for name in ("LoadCell_initialize", "LoadCell_step"):
        getattr(lib, name).restype = ctypes.c_int
    lib.LoadCell_initialize.argtypes = [ctypes.POINTER(LoadCellInstance), ctypes.c_double, ctypes.c_char_p,
                                        ctypes.c_size_t]
    lib.LoadCell_step.argtypes = [ctypes.POINTER(LoadCellInstance), ctypes.c_double, ctypes.c_double,
                                  ctypes.c_char_p, ctypes.c_size_t]
    return lib


@settings(max_examples=examples(300), deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), k=st.integers(0, 2 ** 40))
def test_c_noise_is_bit_identical(c, seed, k):
    key = noise_key(seed)
    assert c.noise_key(seed) == key
    assert c.splitmix64(key + k) == splitmix64(key + k)
    assert bits(c.noise_sample(key, k)) == bits(noise_sample(key, k))


def test_c_noise_is_bit_identical_over_a_long_run(c):
    key = noise_key(12345)
    assert all(bits(c.noise_sample(key, k)) == bits(noise_sample(key, k)) for k in range(100_000))


def c_run(c, params: LoadCellParameters, forces, step: float) -> list[tuple[float, float]]:
    """(F_meas, noise) of the C FMU part after initialization and after each step."""
    m = LoadCellInstance()
    m.params = to_ctypes(params)
    message = ctypes.create_string_buffer(256)
    out = []
    for k, force in enumerate(forces):
        m.io.F = force
        status = (c.LoadCell_initialize(ctypes.byref(m), 0.0, message, 256) if k == 0 else
                  c.LoadCell_step(ctypes.byref(m), (k - 1) * step, step, message, 256))
        assert status == 0, message.value
        out.append((m.io.F_meas, m.io.noise))
    return out


parameter_sets = st.builds(
    LoadCellParameters,
    noise_std=st.sampled_from([0.0, 0.1, 0.5, 2.0]) | st.floats(0.0, 1e3),
    seed=st.integers(0, 2 ** 31 - 1),
    resolution=st.sampled_from([0.0, 40000.0 / 2 ** 16, 0.01]) | st.floats(0.0, 1e2),
    full_scale=st.sampled_from([0.0, 2e4, 1e3]),
    delay_samples=st.integers(0, MAX_DELAY),
    bias=st.sampled_from([0.0, -3.0]) | st.floats(-1e3, 1e3),
    filter_cutoff=st.sampled_from([0.0, 100.0, 2e3]) | st.floats(0.0, 1e5))


@settings(max_examples=examples(200), deadline=None)
@given(params=parameter_sets, forces=forces, step=st.sampled_from([1e-4, 1e-3]) | st.floats(1e-6, 1e-1))
def test_c_readings_are_bit_identical(c, params, forces, step):
    cell = LoadCell(params)
    expected = []
    for k, force in enumerate(forces):
        if k:
            cell.advance(step)
        expected.append((bits(cell.sample(force)), bits(cell.noise)))
    assert [(bits(r), bits(n)) for r, n in c_run(c, params, forces, step)] == expected


def test_c_pass_through_is_bit_for_bit(c):
    forces = [0.0, -0.0, 1200.0, -5e-324, 1.7976931348623157e308, 1e-300]
    assert [bits(r) for r, _ in c_run(c, LoadCellParameters(), forces, 1e-4)] == [bits(f) for f in forces]


def test_c_quantizing_an_infinite_reading_fails_as_python_does(c):
    params = LoadCellParameters(bias=1.7976931348623157e308, resolution=1.0)
    with pytest.raises(ValueError, match="math domain error"):
        run(params, [1.7976931348623157e308])
    m = LoadCellInstance()
    m.params = to_ctypes(params)
    m.io.F = 1.7976931348623157e308
    message = ctypes.create_string_buffer(256)
    assert c.LoadCell_initialize(ctypes.byref(m), 0.0, message, 256) == 2  # MODEL_ERROR
    assert message.value == b"math domain error"


# ---- the FMUs: the same numbers in every edition -------------------------------------------------

EDITION_FOLDERS = {"pythonfmu": "", "native": "native", "fmi3": "fmi3"}


class SensorFmu:
    """The built LoadCell FMU of one edition, driven call by call through fmpy on the grid t_k = k h."""

    count = 0

    def __init__(self, built, edition: str, parameters: dict):
        from fmpy import extract, read_model_description

        from ehsfmu.fmi.native_edition import find_compiler

        path = built / "fmus" / EDITION_FOLDERS[edition] / "LoadCell.fmu"
        if not path.is_file():
            if find_compiler() is not None:
                pytest.fail(f"{path} is missing though a C compiler exists")
            pytest.skip(f"{edition} was not built (no C compiler)")
        description = read_model_description(str(path))
        self.refs = {v.name: v.valueReference for v in description.modelVariables}
        self.types = {v.name: v.type for v in description.modelVariables}
        self.version = 3 if edition == "fmi3" else 2
        self.messages: list[tuple[int, str]] = []
        SensorFmu.count += 1
        name = f"sensor{SensorFmu.count}"
        if self.version == 2:
            from fmpy.fmi2 import FMU2Slave

            from ehsfmu.cosim.instances import log_for, shared_callbacks

            self.log = log_for(name)
            self.fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(path)), modelIdentifier="LoadCell",
                                 instanceName=name)
            self.fmu.instantiate(loggingOn=True, callbacks=shared_callbacks())
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            from fmpy.fmi3 import FMU3Slave

            self.log = []
            self.fmu = FMU3Slave(guid=description.guid, unzipDirectory=extract(str(path)), modelIdentifier="LoadCell",
                                 instanceName=name)
            self.fmu.instantiate(logMessage=lambda env, status, category, message:
                                 self.log.append((status, category, message.decode())))
            self.fmu.enterInitializationMode(startTime=0.0)
        for key, value in parameters.items():
            setter = {"Real": "setReal", "Float64": "setFloat64", "Integer": "setInteger", "Int32": "setInt32"}
            getattr(self.fmu, setter[self.types[key]])([self.refs[key]], [value])
        self.k = 0

    def _set(self, name, value):
        (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)([self.refs[name]], [value])

    def _get(self, *names):
        return (self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)([self.refs[n] for n in names])

    def initialize(self, force: float) -> tuple[float, float]:
        self._set("F", force)
        self.fmu.exitInitializationMode()
        return tuple(self._get("F_meas", "noise"))

    def step(self, force: float, h: float) -> tuple[float, float]:
        self._set("F", force)
        self.fmu.doStep(self.k * h, h)  # pythonfmu's own time is checked against t_k = k h
        self.k += 1
        return tuple(self._get("F_meas", "noise"))

    def save(self):
        return self.fmu.getFMUstate() if self.version == 2 else self.fmu.getFMUState()

    def restore(self, state, k: int):
        (self.fmu.setFMUstate if self.version == 2 else self.fmu.setFMUState)(state)
        self.k = k

    def errors(self) -> list[str]:
        return [entry[-1] for entry in self.log if entry[0] >= 3]

    def close(self):
        if self.version == 2:
            self.fmu.fmi2FreeInstance(self.fmu.component)  # the library stays loaded (pythonfmu)
        else:
            self.fmu.freeInstance()


RIG = {"noise_std": 0.5, "seed": 42, "resolution": 40000.0 / 2 ** 16, "full_scale": 2e4, "delay_samples": 2,
       "bias": 0.25, "filter_cutoff": 300.0}


def forces_of(n: int) -> list[float]:
    return [1200.0 + 200.0 * math.sin(2.0 * k * 1e-3) for k in range(n)]


def python_readings(parameters: dict, forces, h: float) -> list[tuple[float, float]]:
    cell = LoadCell(LoadCellParameters(**parameters))
    out = []
    for k, force in enumerate(forces):
        if k:
            cell.advance(h)
        out.append((cell.sample(force), cell.noise))
    return out


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITION_FOLDERS)
@pytest.mark.parametrize("parameters", [{}, {"noise_std": 0.5, "seed": 7}, RIG], ids=["ideal", "noisy", "rig"])
def test_every_edition_gives_the_python_model_s_readings_bit_for_bit(built, edition, parameters):
    h, forces = 1e-3, forces_of(400)
    fmu = SensorFmu(built, edition, parameters)
    try:
        readings = [fmu.initialize(forces[0])] + [fmu.step(f, h) for f in forces[1:]]
    finally:
        fmu.close()
    assert [tuple(map(bits, r)) for r in readings] == [tuple(map(bits, r)) for r in python_readings(parameters,
                                                                                                  forces, h)]


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITION_FOLDERS)
def test_a_state_restored_mid_run_gives_the_same_readings_again(built, edition):
    h, forces = 1e-3, forces_of(200)
    fmu = SensorFmu(built, edition, RIG)
    try:
        fmu.initialize(forces[0])
        first = [fmu.step(f, h) for f in forces[1:100]]
        state = fmu.save()
        rest = [fmu.step(f, h) for f in forces[100:]]
        fmu.restore(state, 99)
        again = [fmu.step(f, h) for f in forces[100:]]
    finally:
        fmu.close()
    assert again == rest
    assert first + rest == python_readings(RIG, forces, h)[1:]


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITION_FOLDERS)
@pytest.mark.parametrize("name, value, allowed", [("seed", -1, ">= 0 and <= 2147483647"),
                                                  ("delay_samples", 17, ">= 0 and <= 16"),
                                                  ("noise_std", -0.5, ">= 0 and <= 1e+06, finite")])
def test_bad_parameter_values_are_an_error_naming_the_variable_and_its_range(built, edition, name, value, allowed):
    from fmpy.fmi1 import FMICallException

    fmu = SensorFmu(built, edition, {name: value})
    try:
        with pytest.raises(FMICallException) as failure:
            fmu.initialize(1200.0)
        assert failure.value.status == 3  # fmi2Error / fmi3Error
        assert f"{name} = {value!r} is invalid: allowed range {allowed}" in fmu.errors()
    finally:
        fmu.close()


# ---- the packages: a perfect sensor changes nothing ----------------------------------------------

def without_sensor(ssp: Path, target: Path) -> Path:
    """A copy of the package ``ssp`` without its sensor, ``plant.F`` wired to ``controller.F_meas``."""
    with zipfile.ZipFile(ssp) as source, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as out:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                text = data.decode()
                text, removed = re.subn(r'\s*<ssd:Component name="sensor".*?</ssd:Component>', "", text, flags=re.S)
                text, unwired = re.subn(r'\s*<ssd:Connection startElement="sensor"[^>]*/>', "", text)
                text = text.replace('endElement="sensor" endConnector="F"',
                                    'endElement="controller" endConnector="F_meas"')
                assert removed == unwired == 1
                data = text.encode()
            out.writestr(item, data)
    return target


@pytest.mark.fmu
@pytest.mark.parametrize("edition, stop", [("pythonfmu", 0.5), ("native", 10.0), ("fmi3", 10.0)])
def test_fig3_with_a_perfect_sensor_equals_fig3_without_it_bit_for_bit(built, tmp_path, edition, stop):
    from ehsfmu.cosim.master import gauss_seidel_order, simulate_ssp
    from ehsfmu.cosim.ssp import read_ssp

    package = built / "ssp" / EDITION_FOLDERS[edition] / "EHSForceControl.ssp"
    if not package.is_file():
        SensorFmu(built, edition, {})  # fails with a compiler, skips without
    before = without_sensor(package, tmp_path / "before.ssp")
    assert gauss_seidel_order(read_ssp(before)) == ["reference", "disturbance", "plant", "controller"]
    with_sensor = simulate_ssp(package, "fig3", stop=stop)
    without = simulate_ssp(before, "fig3", stop=stop)
    for column in without.dtype.names:
        assert bits_of(with_sensor[column]) == bits_of(without[column]), column
    assert bits_of(with_sensor["sensor.F_meas"]) == bits_of(with_sensor["plant.F"])
    assert not with_sensor["sensor.noise"].any()


def bits_of(column) -> bytes:
    import numpy as np

    return np.ascontiguousarray(column, dtype=np.float64).tobytes()


@pytest.mark.fmu
def test_every_package_steps_the_sensor_between_plant_and_controller(root, built):
    from ehsfmu.cosim.master import gauss_seidel_order
    from ehsfmu.cosim.ssp import read_ssp

    packages = sorted((built / "ssp").glob("**/*.ssp"))
    assert len(packages) == 4 * len(list((root / "ssp").glob("*.ssd")))  # pythonfmu, native, fmi3 and its copies
    for package in packages:
        system = read_ssp(package)
        assert gauss_seidel_order(system) == ["reference", "disturbance", "plant", "sensor", "controller"], package
        wires = {(c.start_element, c.start_connector, c.end_element, c.end_connector) for c in system.connections}
        assert {("plant", "F", "sensor", "F"), ("sensor", "F_meas", "controller", "F_meas")} <= wires
        assert not any(c.start_element == "plant" and c.end_element == "controller" for c in system.connections)


@pytest.mark.fmu
def test_a_noisy_sensor_in_the_loop_feeds_the_controller_its_reading(native_ssp):
    """The controller gets the reading, the metrics' column plant.F stays the true force."""
    from ehsfmu.cosim.master import simulate_ssp

    result = simulate_ssp(native_ssp, "fig3", stop=0.2, parameters={"sensor.noise_std": 0.5, "sensor.seed": 3,
                                                                     "sensor.delay_samples": 1})
    assert bits_of(result["controller.F_meas"]) == bits_of(result["sensor.F_meas"])
    expected = python_readings({"noise_std": 0.5, "seed": 3, "delay_samples": 1}, list(result["plant.F"]), 1e-4)
    assert [bits(r) for r, _ in expected] == [bits(r) for r in result["sensor.F_meas"]]
    assert not (result["sensor.F_meas"] == result["plant.F"]).all()
