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
import struct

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
                ("filtered", ctypes.c_double), ("delay_line", ctypes.c_double * MAX_DELAY), ("head", ctypes.c_int),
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
