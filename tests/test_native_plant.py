"""Tier 1: the C plants (plant.c, plant_hf.c) against their Python twins.

Every function is bit-identical to its Python twin: same order of operations and the
same libm (``x ** 2`` is libm's ``pow`` in both, which is not always ``x * x``), so the
comparisons are exact (:func:`assert_twin`: same bits, NaN for NaN, and the sign of a
zero), and, where Python raises an ``ArithmeticError`` (the chamber-volume
singularity, a float division by zero right next to it, an overflowing ``A1 ** 2``),
the C function returns MODEL_DISCARD with the same message text.
"""
from __future__ import annotations

import ctypes
import dataclasses
import math
import types

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from ehsfmu.models.interfaces import failure_message
from ehsfmu.fmi.native_edition import ctypes_structure, to_ctypes
from ehsfmu.models.interfaces import INTERFACES
from ehsfmu.models.parameters import ActuatorParameters, PlantHFParameters, PlantParameters
from ehsfmu.models.plant import (Plant, coupling_gains, g1, g2, plant_input, pressure_rhs, reduced_from_pressure,
                                 reduced_rhs)
from ehsfmu.models.plant_hf import (PlantHF, _bulk_modulus, _valve_command, edge_coefficients, hf_rhs, orifice,
                                    rest_pressures)
from sizes import examples

OK, DISCARD, ERROR = 0, 1, 2
D = ctypes.c_double
DP = ctypes.POINTER(ctypes.c_double)
MESSAGE = 1024

Actuator = ctypes_structure(ActuatorParameters)
PlantStruct = ctypes_structure(PlantParameters)
PlantHFStruct = ctypes_structure(PlantHFParameters)


def _signals(name: str):
    """The ctypes twin of ``<name>Signals`` (generated signals.h): inputs, then outputs."""
    return type(f"{name}Signals", (ctypes.Structure,),
                {"_fields_": [(signal[0], D) for signal in INTERFACES[name].signals]})


class EHSPlantInstance(ctypes.Structure):
    _fields_ = [("io", _signals("EHSPlant")), ("params", PlantStruct), ("state", D * 4)]


class EHSPlantHFInstance(ctypes.Structure):
    _fields_ = [("io", _signals("EHSPlantHF")), ("params", PlantHFStruct), ("state", D * 6), ("edges", D * 4)]


_SIGNATURES = {
    "actuator_gamma": (D, [ctypes.POINTER(Actuator)]),
    "actuator_force_limits": (None, [ctypes.POINTER(Actuator), DP]),
    "coupling_gains": (ctypes.c_int, [D, ctypes.POINTER(Actuator), DP, ctypes.c_char_p, ctypes.c_size_t]),
    "plant_g1": (ctypes.c_int, [D, ctypes.POINTER(Actuator), DP, ctypes.c_char_p, ctypes.c_size_t]),
    "plant_g2": (ctypes.c_int, [D, ctypes.POINTER(Actuator), DP, ctypes.c_char_p, ctypes.c_size_t]),
    "plant_input": (D, [D, D, ctypes.POINTER(Actuator)]),
    "reduced_rhs": (ctypes.c_int, [DP, D, ctypes.POINTER(Actuator), D, D, DP, ctypes.c_char_p, ctypes.c_size_t]),
    "pressure_rhs": (ctypes.c_int, [DP, D, ctypes.POINTER(Actuator), D, D, DP, ctypes.c_char_p, ctypes.c_size_t]),
    "reduced_from_pressure": (None, [DP, ctypes.POINTER(Actuator), DP]),
    "plant_reset": (None, [ctypes.POINTER(PlantStruct), DP]),
    "plant_valve_voltage": (D, [ctypes.POINTER(PlantStruct), D]),
    "plant_advance": (ctypes.c_int, [ctypes.POINTER(PlantStruct), DP, D, D, D, D, ctypes.c_char_p,
                                     ctypes.c_size_t]),
    "plant_outputs": (None, [ctypes.POINTER(PlantStruct), DP, DP]),
    "EHSPlant_initialize": (ctypes.c_int, [ctypes.POINTER(EHSPlantInstance), D, ctypes.c_char_p, ctypes.c_size_t]),
    "EHSPlant_step": (ctypes.c_int, [ctypes.POINTER(EHSPlantInstance), D, D, ctypes.c_char_p, ctypes.c_size_t]),
    "orifice": (D, [D, D]),
    "rest_pressures": (None, [ctypes.POINTER(PlantHFStruct), DP]),
    "edge_coefficients": (ctypes.c_int, [ctypes.POINTER(PlantHFStruct), DP, ctypes.c_char_p, ctypes.c_size_t]),
    "hf_valve_command": (D, [D, ctypes.POINTER(PlantHFStruct)]),
    "hf_bulk_modulus": (D, [D, ctypes.POINTER(PlantHFStruct)]),
    "hf_rhs": (ctypes.c_int, [DP, D, ctypes.POINTER(PlantHFStruct), DP, D, D, DP, ctypes.c_char_p,
                              ctypes.c_size_t]),
    "plant_hf_reset": (None, [ctypes.POINTER(PlantHFStruct), DP]),
    "plant_hf_advance": (ctypes.c_int, [ctypes.POINTER(PlantHFStruct), DP, DP, D, D, D, D, ctypes.c_char_p,
                                        ctypes.c_size_t]),
    "plant_hf_outputs": (None, [ctypes.POINTER(PlantHFStruct), DP, DP]),
    "EHSPlantHF_initialize": (ctypes.c_int, [ctypes.POINTER(EHSPlantHFInstance), D, ctypes.c_char_p,
                                             ctypes.c_size_t]),
    "EHSPlantHF_step": (ctypes.c_int, [ctypes.POINTER(EHSPlantHFInstance), D, D, ctypes.c_char_p,
                                       ctypes.c_size_t]),
}


@pytest.fixture(scope="module")
def lib(native_models):
    for name, (restype, argtypes) in _SIGNATURES.items():
        function = getattr(native_models, name)
        function.restype, function.argtypes = restype, argtypes
    return native_models


# ---- comparison helpers ----

def same(a: float, b: float) -> bool:
    """Bit-identical doubles: equal with the same sign (of a zero too), or both NaN."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


def relative_difference(a: float, b: float) -> float:
    if same(a, b):
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    return abs(a - b) / max(abs(a), abs(b))


def assert_twin(c_values, py_values):
    """Bit-identical (which implies the relative difference <= 1e-12 that the port promises)."""
    c_values, py_values = tuple(c_values), tuple(py_values)
    assert len(c_values) == len(py_values)
    assert max(map(relative_difference, c_values, py_values), default=0.0) <= 1e-12, (c_values, py_values)
    assert all(map(same, c_values, py_values)), (c_values, py_values)


def python_outcome(function, *args):
    """("ok", result) or ("discard", message) for an ArithmeticError, as the FMUs see it."""
    try:
        return "ok", function(*args)
    except ArithmeticError as error:
        return "discard", failure_message(error)


def c_outcome(status: int, message, values):
    assert status in (OK, DISCARD), (status, message.value)
    return ("ok", tuple(values)) if status == OK else ("discard", message.value.decode())


def assert_same_outcome(c, py):
    if currently_in_test_context():  # --hypothesis-show-statistics: how often each outcome was drawn
        event(py[0] if py[0] == "ok" else f"discard: {py[1].split(' at ')[0]}")
    assert c[0] == py[0], (c, py)
    if c[0] == "ok":
        assert_twin(c[1], py[1])
    else:
        assert c[1] == py[1]


def array(values):
    return (D * len(values))(*values)


def ulps(x: float, k: int) -> float:
    for _ in range(abs(k)):
        x = math.nextafter(x, math.copysign(math.inf, k))
    return x


# ---- strategies ----

def scaled(default: float, low: float = 0.5, high: float = 2.0):
    """Log-uniform around a default: ``default * [low, high]``."""
    return st.floats(math.log(low), math.log(high)).map(lambda e: default * math.exp(e))


def maybe_zero(default: float):
    return st.one_of(st.just(0.0), scaled(default))


actuators = st.builds(ActuatorParameters, beta_e=scaled(1.5e9), K=scaled(3.7e-6), A1=scaled(2.463e-3),
                      A2=scaled(1.455e-3), V01=scaled(3.079e-4), V02=scaled(1.820e-4), m=scaled(6.0),
                      c=maybe_zero(500.0), ks=scaled(1.206e5))


@st.composite
def near_interval(draw, low: float, high: float):
    """A value inside (low, high), within a few ULP of either end (inside or out), or outside."""
    kind = draw(st.sampled_from(["inside", "edge", "edge", "outside"]))
    if kind == "inside" and math.nextafter(low, math.inf) < high:
        return draw(st.floats(low, high, exclude_min=True, exclude_max=True))
    bound = draw(st.sampled_from([low, high]))
    if kind == "edge":
        return ulps(bound, draw(st.integers(-8, 8)))
    return bound * draw(st.floats(1.0, 3.0))


@st.composite
def actuator_and_force(draw):
    a = draw(actuators)
    return a, draw(near_interval(*a.force_limits))


@st.composite
def actuator_and_position(draw):
    a = draw(actuators)
    return a, draw(near_interval(-a.V01 / a.A1, a.V02 / a.A2))


voltages = st.floats(-20.0, 20.0)
rates = st.one_of(st.just(0.0), st.just(-0.0), st.floats(-1e6, 1e6))
disturbance1 = st.floats(-1e3, 1e3)
disturbance2 = st.floats(-1e4, 1e4)
pressures = st.floats(-1e6, 4e7)


@st.composite
def plant_parameters(draw):
    a = draw(actuators)
    low, high = a.force_limits
    return PlantParameters(actuator=a, L0=draw(st.floats(0.5 * low / a.ks, 0.5 * high / a.ks)),
                           v0=draw(st.floats(-0.01, 0.01)), P1_0=draw(st.floats(-1e6, 5e6)),
                           P2_0=draw(st.floats(-1e6, 5e6)), saturate_valve=draw(st.booleans()),
                           Vmax=draw(st.floats(1.0, 20.0)), max_step=draw(st.sampled_from([1e-4, 5e-5, 2e-4])))


@st.composite
def plant_hf_parameters(draw):
    a = draw(actuators)
    low, high = -a.V01 / a.A1, a.V02 / a.A2
    L_min, L_max = draw(st.floats(0.2, 0.95)) * low, draw(st.floats(0.2, 0.95)) * high
    Ps = draw(scaled(21e6, 0.1, 1.5))
    return PlantHFParameters(
        actuator=a, Ps=Ps, Pt=draw(maybe_zero(1e5)), valve_input_range=draw(scaled(10.0)),
        valve_dynamics=draw(st.booleans()), valve_bandwidth=draw(scaled(2.0 * math.pi * 100.0)),
        valve_damping=draw(scaled(0.7)), linear_flow=draw(st.booleans()), laminar_pressure=draw(scaled(1e5)),
        leakage=draw(maybe_zero(1.7e-13)), coulomb_friction=draw(maybe_zero(100.0)),
        stribeck_velocity=draw(scaled(1e-3)), cavitation_pressure=draw(scaled(1e5)),
        relief_coefficient=draw(maybe_zero(1e-10)), L_min=L_min, L_max=L_max,
        stop_stiffness=draw(scaled(1e8)), stop_damping=draw(maybe_zero(5e4)),
        L0=draw(st.floats(L_min, L_max)), v0=draw(st.floats(-0.05, 0.05)), start_at_rest=draw(st.booleans()),
        P1_0=draw(st.floats(0.0, Ps)), P2_0=draw(st.floats(0.0, Ps)), max_step=draw(st.sampled_from([1e-4, 5e-5])))


# ---- plant.c: actuator, eq. (4), eq. (1)-(3) ----

@settings(max_examples=examples(200), deadline=None)
@given(a=actuators)
def test_gamma_and_force_limits_are_bit_identical(lib, a):
    limits = (D * 2)()
    lib.actuator_force_limits(to_ctypes(a), limits)
    assert_twin(limits, a.force_limits)
    assert_twin([lib.actuator_gamma(to_ctypes(a))], [a.gamma])


@settings(max_examples=examples(500), deadline=None)
@given(case=actuator_and_force())
def test_coupling_gains_are_bit_identical_and_fail_with_the_python_message(lib, case):
    """Bit-identical g1, g2 inside the force limits; near and beyond them the same discard and message."""
    a, x1 = case
    gains, message = (D * 2)(), ctypes.create_string_buffer(MESSAGE)
    status = lib.coupling_gains(x1, to_ctypes(a), gains, message, MESSAGE)
    assert_same_outcome(c_outcome(status, message, gains), python_outcome(coupling_gains, x1, a))
    for c_function, py_function in ((lib.plant_g1, g1), (lib.plant_g2, g2)):
        value = D()
        status = c_function(x1, to_ctypes(a), ctypes.byref(value), message, MESSAGE)
        py = python_outcome(py_function, x1, a)
        assert_same_outcome(c_outcome(status, message, [value.value]), (py[0], (py[1],)) if py[0] == "ok" else py)


def test_coupling_gains_message_text(lib):
    a = ActuatorParameters()
    message = ctypes.create_string_buffer(MESSAGE)
    x1 = a.force_limits[1]
    assert lib.coupling_gains(x1, to_ctypes(a), (D * 2)(), message, MESSAGE) == DISCARD
    assert message.value.decode() == (
        "ChamberVolumeError: chamber volume vanished at force F = 15085.360824742269 N: the model is valid only for "
        "-15076.2 < F < 15085.4 N (V1 = 0.000616 m3, V2 = 0 m3)")
    assert python_outcome(coupling_gains, x1, a) == ("discard", message.value.decode())


def test_an_overflowing_area_squared_is_pythons_overflow_error(lib):
    """``A1 ** 2`` raises OverflowError in Python (an ArithmeticError): the C gains discard with its text."""
    a = ActuatorParameters(A1=1e200)
    message = ctypes.create_string_buffer(MESSAGE)
    status = lib.coupling_gains(0.0, to_ctypes(a), (D * 2)(), message, MESSAGE)
    assert c_outcome(status, message, ()) == python_outcome(coupling_gains, 0.0, a)
    assert status == DISCARD and message.value == b"OverflowError: (34, 'Numerical result out of range')"



def test_area_squares_are_libm_pow_as_in_python(lib):
    """``A ** 2`` in Python is libm's pow, which differs from ``A * A`` in the last bit for about
    0.1 % of arguments (and GCC would fold ``pow(A, 2.0)`` into ``A * A``): areas where it does."""
    import random

    rng = random.Random(2024)
    areas = []
    while len(areas) < 40:
        area = 2.463e-3 * math.exp(rng.uniform(-1.0, 1.0))
        if area ** 2 != area * area:
            areas.append(area)
    message = ctypes.create_string_buffer(MESSAGE)
    for A1, A2 in zip(areas[::2], areas[1::2]):
        a = ActuatorParameters(A1=A1, A2=A2)
        for x1 in (0.0, 0.5 * a.force_limits[0], 0.5 * a.force_limits[1]):
            gains = (D * 2)()
            assert lib.coupling_gains(x1, to_ctypes(a), gains, message, MESSAGE) == OK
            assert_twin(gains, coupling_gains(x1, a))

@settings(max_examples=examples(200), deadline=None)
@given(a=actuators, v_in=voltages, rate=rates)
def test_plant_input_is_bit_identical(lib, a, v_in, rate):
    assert_twin([lib.plant_input(v_in, rate, to_ctypes(a))], [plant_input(v_in, rate, a)])


@settings(max_examples=examples(500), deadline=None)
@given(case=actuator_and_force(), x2=rates, x3=st.floats(-1e5, 1e5), v_in=voltages, d1=disturbance1,
       d2=disturbance2)
def test_reduced_rhs_is_bit_identical(lib, case, x2, x3, v_in, d1, d2):
    """Eq. (4)/(31): bit-identical, and the same discard and message at the singularity."""
    a, x1 = case
    dx, message = (D * 3)(), ctypes.create_string_buffer(MESSAGE)
    status = lib.reduced_rhs(array([x1, x2, x3]), v_in, to_ctypes(a), d1, d2, dx, message, MESSAGE)
    assert_same_outcome(c_outcome(status, message, dx),
                        python_outcome(reduced_rhs, 0.0, (x1, x2, x3), v_in, a, d1, d2))


@settings(max_examples=examples(1000), deadline=None)
@given(case=actuator_and_position(), v=st.floats(-2.0, 2.0), P1=pressures, P2=pressures, v_in=voltages,
       d1=disturbance1, d2=disturbance2)
def test_pressure_rhs_is_bit_identical(lib, case, v, P1, P2, v_in, d1, d2):
    """Eq. (1)-(3): bit-identical; within ULPs of a chamber end the same ChamberVolumeError or
    ZeroDivisionError (the Python check is on ks L, so it can pass with V1 = 0) as a discard."""
    a, L = case
    state = (L, v, P1, P2)
    dstate, message = (D * 4)(), ctypes.create_string_buffer(MESSAGE)
    status = lib.pressure_rhs(array(state), v_in, to_ctypes(a), d1, d2, dstate, message, MESSAGE)
    assert_same_outcome(c_outcome(status, message, dstate), python_outcome(pressure_rhs, 0.0, state, v_in, a, d1, d2))


def test_pressure_rhs_zero_volume_that_passes_the_force_check_is_a_chamber_volume_error(lib):
    """A state where V1 = 0 but ks V01 + A1 (ks L) > 0: the check is on the volume divided by, not on the
    force, so both editions raise the ChamberVolumeError (once a ZeroDivisionError in this few-ULP band)."""
    a = ActuatorParameters(beta_e=1685732122.2316558, K=6.551479217765254e-06, A1=0.0024792143540922577,
                           A2=0.0010720566246795583, V01=0.00044049581323229103, V02=0.0002148034195975853,
                           m=4.231126827807845, c=887.3618584446414, ks=237075.5699232972)
    state = (-0.17767556585222122, 0.1, 1e6, 1e6)
    assert a.V01 + a.A1 * state[0] == 0.0
    message = ctypes.create_string_buffer(MESSAGE)
    status = lib.pressure_rhs(array(state), 1.0, to_ctypes(a), 0.0, 0.0, (D * 4)(), message, MESSAGE)
    assert a.ks * a.V01 + a.A1 * (a.ks * state[0]) > 0.0
    text = ("ChamberVolumeError: chamber volume vanished at force F = -42122.536035859666 N: the model is valid only "
            "for -42122.5 < F < 47501.8 N (V1 = 0 m3, V2 = 0.000405 m3)")
    assert python_outcome(pressure_rhs, 0.0, state, 1.0, a) == ("discard", text)
    assert (status, message.value.decode()) == (DISCARD, text)


@settings(max_examples=examples(200), deadline=None)
@given(a=actuators, L=st.floats(-0.2, 0.2), v=st.floats(-2.0, 2.0), P1=pressures, P2=pressures)
def test_reduced_from_pressure_is_bit_identical(lib, a, L, v, P1, P2):
    x = (D * 3)()
    lib.reduced_from_pressure(array([L, v, P1, P2]), to_ctypes(a), x)
    assert_twin(x, reduced_from_pressure((L, v, P1, P2), a))


# ---- plant.c: the stepping model ----

@settings(max_examples=examples(200), deadline=None)
@given(params=plant_parameters(), v_in=st.floats(-40.0, 40.0))
def test_valve_voltage_is_bit_identical(lib, params, v_in):
    assert_twin([lib.plant_valve_voltage(to_ctypes(params), v_in)], [Plant(params).valve_voltage(v_in)])


def _inputs(k: int, amplitude: float, omega: float, offset: float) -> float:
    return offset + amplitude * math.sin(omega * k)


@settings(max_examples=examples(40), deadline=None)
@given(params=plant_parameters(), step=st.sampled_from([1e-3, 5e-4, 2e-4, 1.5e-4, 1e-4, 3e-5]),
       amplitude=st.floats(0.0, 15.0), omega=st.floats(0.0, 1.0), offset=st.floats(-5.0, 5.0),
       d1=disturbance1, d2=disturbance2)
def test_plant_advance_over_100_steps_is_bit_identical(lib, params, step, amplitude, omega, offset, d1, d2):
    """Plant.advance with RK4 sub-steps, 100 communication steps: same state bits after every step
    (and the same outputs), or the same discard at the same step."""
    plant, c_params = Plant(params), to_ctypes(params)
    state, outputs = (D * 4)(), (D * 7)()
    message = ctypes.create_string_buffer(MESSAGE)
    lib.plant_reset(c_params, state)
    assert_twin(state, plant.state)
    for k in range(100):
        v_in = _inputs(k, amplitude, omega, offset)
        status = lib.plant_advance(c_params, state, step, v_in, d1, d2, message, MESSAGE)
        py = python_outcome(plant.advance, step, v_in, d1, d2)
        assert_same_outcome(c_outcome(status, message, ()), (py[0], ()) if py[0] == "ok" else py)
        if status != OK:
            break
        assert_twin(state, plant.state)
        lib.plant_outputs(c_params, state, outputs)
        assert_twin(outputs, plant.outputs().values())


# ---- plant.c: FMU EHSPlant ----

def _plant_instance(params: PlantParameters) -> EHSPlantInstance:
    instance = EHSPlantInstance()
    instance.params = to_ctypes(params)
    return instance


def _io(instance, names):
    return [getattr(instance.io, name) for name in names]


@settings(max_examples=examples(30), deadline=None)
@given(params=plant_parameters(), step=st.sampled_from([1e-3, 2e-4, 1e-4]), amplitude=st.floats(0.0, 15.0),
       omega=st.floats(0.0, 1.0), offset=st.floats(-5.0, 5.0), d1=disturbance1, d2=disturbance2)
def test_ehsplant_fmu_publishes_what_the_python_adapter_publishes(lib, params, step, amplitude, omega, offset,
                                                                   d1, d2):
    """SteppedPlant: outputs at initialization, then advance(h, Vin, d1, d2) and outputs per doStep."""
    instance, message = _plant_instance(params), ctypes.create_string_buffer(MESSAGE)
    assert lib.EHSPlant_initialize(ctypes.byref(instance), 0.0, message, MESSAGE) == OK
    model = Plant(params)
    outputs = model.outputs()
    assert_twin(_io(instance, outputs), outputs.values())
    for k in range(50):
        instance.io.Vin, instance.io.d1, instance.io.d2 = _inputs(k, amplitude, omega, offset), d1, d2
        status = lib.EHSPlant_step(ctypes.byref(instance), k * step, step, message, MESSAGE)
        py = python_outcome(model.advance, step, instance.io.Vin, d1, d2)
        assert_same_outcome(c_outcome(status, message, ()), (py[0], ()) if py[0] == "ok" else py)
        if status != OK:
            break
        outputs = model.outputs()
        assert_twin(_io(instance, outputs), outputs.values())


def test_ehsplant_step_into_the_singularity_discards_with_the_python_message(lib):
    params = PlantParameters()
    instance, message = _plant_instance(params), ctypes.create_string_buffer(MESSAGE)
    assert lib.EHSPlant_initialize(ctypes.byref(instance), 0.0, message, MESSAGE) == OK
    model = Plant(params)
    instance.io.Vin = 1e4
    for k in range(100):
        status = lib.EHSPlant_step(ctypes.byref(instance), k * 1e-3, 1e-3, message, MESSAGE)
        py = python_outcome(model.advance, 1e-3, 1e4)
        assert_same_outcome(c_outcome(status, message, ()), (py[0], ()) if py[0] == "ok" else py)
        if status != OK:
            break
    assert status == DISCARD and message.value.startswith(b"ChamberVolumeError: chamber volume vanished at force F = ")


@st.composite
def invalid_initial_positions(draw):
    a = draw(actuators)
    low, high = a.force_limits
    bound = draw(st.sampled_from([low / a.ks, high / a.ks]))
    kind = draw(st.sampled_from(["edge", "outside", "inside"]))
    L0 = (ulps(bound, draw(st.integers(-4, 4))) if kind == "edge" else bound * draw(st.floats(1.0, 10.0))
          if kind == "outside" else bound * draw(st.floats(0.0, 1.0)))
    return a, L0


@settings(max_examples=examples(300), deadline=None)
@given(case=invalid_initial_positions())
def test_ehsplant_initialize_checks_l0_with_the_python_message(lib, case):
    """PlantParameters.__post_init__'s L0 check: the same verdict (at the edges too) and the same ValueError text."""
    a, L0 = case
    instance = EHSPlantInstance()
    instance.params = to_ctypes(PlantParameters(actuator=a))
    instance.params.L0 = L0
    message = ctypes.create_string_buffer(MESSAGE)
    status = lib.EHSPlant_initialize(ctypes.byref(instance), 0.0, message, MESSAGE)
    try:
        PlantParameters(actuator=a, L0=L0)
    except ValueError as error:
        assert (status, message.value.decode()) == (ERROR, failure_message(error))
    else:
        assert status == OK


def test_ehsplant_l0_message_text(lib):
    instance = _plant_instance(PlantParameters())
    instance.params.L0 = 0.5
    message = ctypes.create_string_buffer(MESSAGE)
    assert lib.EHSPlant_initialize(ctypes.byref(instance), 0.0, message, MESSAGE) == ERROR
    assert message.value.decode() == ("L0 = 0.5 is invalid: allowed range -0.12501 < L0 < 0.125086 m "
                                      "(both chamber volumes positive)")


# ---- plant_hf.c ----

@settings(max_examples=examples(300), deadline=None)
@given(delta_p=st.one_of(st.floats(-1e8, 1e8), st.just(0.0), st.just(-0.0), st.floats(-1.0, 1.0)),
       laminar=scaled(1e5, 1e-6, 10.0))
def test_orifice_is_bit_identical(lib, delta_p, laminar):
    assert_twin([lib.orifice(delta_p, laminar)], [orifice(delta_p, laminar)])


@settings(max_examples=examples(200), deadline=None)
@given(params=plant_hf_parameters())
def test_rest_pressures_and_edge_coefficients_are_bit_identical(lib, params):
    rest, edges, message = (D * 2)(), (D * 4)(), ctypes.create_string_buffer(MESSAGE)
    lib.rest_pressures(to_ctypes(params), rest)
    assert_twin(rest, rest_pressures(params))
    status = lib.edge_coefficients(to_ctypes(params), edges, message, MESSAGE)
    assert_same_outcome(c_outcome(status, message, edges), python_outcome(edge_coefficients, params))


def _zero_drop_fields() -> dict:
    """Ps = 2 Pt with A1 = 2 A2: the rest pressure P1 equals Pt, so k_AT would divide by orifice(0) = 0."""
    return dict(actuator=ActuatorParameters(A1=2e-3, A2=1e-3), Ps=2e5, Pt=1e5)


def test_a_vanishing_rest_pressure_drop_is_refused_with_both_pressures_named(lib):
    """PlantHFParameters refuses the set (Python and the C initialization, the same text); the edge
    coefficients on their own still divide as Python does (ZeroDivisionError, a discard)."""
    fields = _zero_drop_fields()
    text = ("Ps = 200000.0, Pt = 100000.0 are invalid: allowed Ps > 2 * Pt (gamma = A1/A2 = 2: both rest "
            "pressures between Pt and Ps)")
    with pytest.raises(ValueError) as error:
        PlantHFParameters(**fields)
    assert str(error.value) == text
    instance = _plant_hf_instance(PlantHFParameters())
    instance.params.actuator = to_ctypes(fields["actuator"])
    instance.params.Ps, instance.params.Pt = fields["Ps"], fields["Pt"]
    message = ctypes.create_string_buffer(MESSAGE)
    assert lib.EHSPlantHF_initialize(ctypes.byref(instance), 0.0, message, MESSAGE) == ERROR
    assert message.value.decode() == text
    unchecked = types.SimpleNamespace(**{f.name: getattr(PlantHFParameters(), f.name)
                                         for f in dataclasses.fields(PlantHFParameters)})
    unchecked.__dict__.update(fields)
    status = lib.edge_coefficients(ctypes.byref(instance.params), (D * 4)(), message, MESSAGE)
    assert python_outcome(edge_coefficients, unchecked) == ("discard", "ZeroDivisionError: float division by zero")
    assert (status, message.value) == (DISCARD, b"ZeroDivisionError: float division by zero")


@settings(max_examples=examples(300), deadline=None)
@given(params=plant_hf_parameters(), v_in=st.floats(-40.0, 40.0),
       pressure=st.one_of(pressures, st.just(0.0), st.just(-0.0), st.floats(-10.0, 10.0)))
def test_valve_command_and_bulk_modulus_are_bit_identical(lib, params, v_in, pressure):
    c_params = to_ctypes(params)
    assert_twin([lib.hf_valve_command(v_in, c_params)], [_valve_command(v_in, params)])
    assert_twin([lib.hf_bulk_modulus(pressure, c_params)], [_bulk_modulus(pressure, params)])


@st.composite
def hf_states(draw, params):
    a = params.actuator
    L = draw(st.one_of(near_interval(-a.V01 / a.A1, a.V02 / a.A2), near_interval(params.L_min, params.L_max)))
    return (L, draw(st.one_of(st.just(0.0), st.floats(-1.0, 1.0))), draw(pressures), draw(pressures),
            draw(st.one_of(st.sampled_from([-1.0, 1.0, 0.0]), st.floats(-1.2, 1.2))),
            draw(st.one_of(st.just(0.0), st.floats(-100.0, 100.0))))


@settings(max_examples=examples(1000), deadline=None)
@given(data=st.data(), v_in=voltages, d1=disturbance1, d2=disturbance2)
def test_hf_rhs_is_bit_identical(lib, data, v_in, d1, d2):
    """hf_rhs on states across both chamber ends and both end stops, spool at and beyond its stroke:
    bit-identical, and the same discard and ChamberVolumeError message where a volume vanishes."""
    params = data.draw(plant_hf_parameters())
    state = data.draw(hf_states(params))
    py_edges = python_outcome(edge_coefficients, params)
    if py_edges[0] != "ok":
        return
    dstate, message = (D * 6)(), ctypes.create_string_buffer(MESSAGE)
    status = lib.hf_rhs(array(state), v_in, to_ctypes(params), array(py_edges[1]), d1, d2, dstate, message,
                        MESSAGE)
    assert_same_outcome(c_outcome(status, message, dstate),
                        python_outcome(hf_rhs, 0.0, state, v_in, params, py_edges[1], d1, d2))


def test_hf_rhs_message_text(lib):
    params = PlantHFParameters()
    message = ctypes.create_string_buffer(MESSAGE)
    state = (-0.2, 0.0, 1e7, 1e7, 0.0, 0.0)
    status = lib.hf_rhs(array(state), 0.0, to_ctypes(params), array(edge_coefficients(params)), 0.0, 0.0,
                        (D * 6)(), message, MESSAGE)
    assert (status, message.value.decode()) == (DISCARD, (
        "ChamberVolumeError: chamber volume vanished at L = -0.2 m (V1 = -0.000185 m3, V2 = 0.000473 m3): "
        "the end stops at -0.1 and 0.1 m did not hold the piston"))
    assert python_outcome(hf_rhs, 0.0, state, 0.0, params, edge_coefficients(params)) == \
        ("discard", message.value.decode())


@settings(max_examples=examples(40), deadline=None)
@given(params=plant_hf_parameters(), step=st.sampled_from([1e-3, 5e-4, 2e-4, 1e-4, 3e-5]),
       amplitude=st.floats(0.0, 15.0), omega=st.floats(0.0, 1.0), offset=st.floats(-5.0, 5.0),
       d1=disturbance1, d2=disturbance2)
def test_plant_hf_advance_over_100_steps_is_bit_identical(lib, params, step, amplitude, omega, offset, d1, d2):
    """PlantHF.advance (6 states: RK4's general form), spool clipping included: same state bits after
    every step, or the same discard at the same step."""
    try:
        plant = PlantHF(params)
    except ZeroDivisionError:
        return
    c_params, edges = to_ctypes(params), array(plant.edges)
    state, outputs = (D * 6)(), (D * 8)()
    message = ctypes.create_string_buffer(MESSAGE)
    lib.plant_hf_reset(c_params, state)
    assert_twin(state, plant.state)
    for k in range(100):
        v_in = _inputs(k, amplitude, omega, offset)
        status = lib.plant_hf_advance(c_params, edges, state, step, v_in, d1, d2, message, MESSAGE)
        py = python_outcome(plant.advance, step, v_in, d1, d2)
        assert_same_outcome(c_outcome(status, message, ()), (py[0], ()) if py[0] == "ok" else py)
        if status != OK:
            break
        assert_twin(state, plant.state)
        lib.plant_hf_outputs(c_params, state, outputs)
        assert_twin(outputs, plant.outputs().values())


def test_plant_hf_spool_saturates_and_its_rate_is_reset_as_in_python(lib):
    """A full-scale step drives the spool into its stroke limit: the clip path of advance."""
    params = PlantHFParameters(valve_damping=0.3)
    plant, c_params, edges = PlantHF(params), to_ctypes(params), array(edge_coefficients(params))
    state, message = (D * 6)(), ctypes.create_string_buffer(MESSAGE)
    lib.plant_hf_reset(c_params, state)
    clipped = 0
    for k in range(400):
        v_in = 30.0 if (k // 100) % 2 == 0 else -30.0
        assert lib.plant_hf_advance(c_params, edges, state, 1e-4, v_in, 0.0, 0.0, message, MESSAGE) == OK
        plant.advance(1e-4, v_in)
        assert_twin(state, plant.state)
        clipped += abs(plant.state[4]) == 1.0 and plant.state[5] == 0.0
    assert clipped > 10


# ---- plant_hf.c: FMU EHSPlantHF ----

def _plant_hf_instance(params: PlantHFParameters) -> EHSPlantHFInstance:
    instance = EHSPlantHFInstance()
    instance.params = to_ctypes(params)
    return instance


@settings(max_examples=examples(30), deadline=None)
@given(params=plant_hf_parameters(), step=st.sampled_from([1e-3, 2e-4, 1e-4]), amplitude=st.floats(0.0, 15.0),
       omega=st.floats(0.0, 1.0), offset=st.floats(-5.0, 5.0), d1=disturbance1, d2=disturbance2)
def test_ehsplanthf_fmu_publishes_what_the_python_adapter_publishes(lib, params, step, amplitude, omega, offset,
                                                                     d1, d2):
    instance, message = _plant_hf_instance(params), ctypes.create_string_buffer(MESSAGE)
    status = lib.EHSPlantHF_initialize(ctypes.byref(instance), 0.0, message, MESSAGE)
    try:
        model = PlantHF(params)
    except ZeroDivisionError as error:
        assert (status, message.value.decode()) == (ERROR, failure_message(error))
        return
    assert status == OK
    assert_twin(instance.edges, model.edges)
    outputs = model.outputs()
    assert_twin(_io(instance, outputs), outputs.values())
    for k in range(50):
        instance.io.Vin, instance.io.d1, instance.io.d2 = _inputs(k, amplitude, omega, offset), d1, d2
        status = lib.EHSPlantHF_step(ctypes.byref(instance), k * step, step, message, MESSAGE)
        py = python_outcome(model.advance, step, instance.io.Vin, d1, d2)
        assert_same_outcome(c_outcome(status, message, ()), (py[0], ()) if py[0] == "ok" else py)
        if status != OK:
            break
        outputs = model.outputs()
        assert_twin(_io(instance, outputs), outputs.values())


@st.composite
def hf_cross_field_cases(draw):
    """PlantHFParameters whose fields are each valid, with Ps, Pt, L_min, L_max, L0 drawn across their cross checks."""
    a = draw(actuators)
    low, high = -a.V01 / a.A1, a.V02 / a.A2
    Pt = draw(maybe_zero(1e5))
    Ps = draw(st.one_of(st.just(Pt), st.floats(0.5 * Pt, 2.0 * Pt), scaled(21e6)))
    Ps = Ps if Ps > 0.0 else 1e5  # a valid field on its own (Pt = 0)
    L_min = draw(st.one_of(near_interval(low, 0.5 * low), st.floats(2.0 * low, 0.0)))
    L_max = draw(st.one_of(near_interval(0.5 * high, high), st.floats(L_min, 2.0 * high)))
    L0 = draw(st.floats(2.0 * low, 2.0 * high) if not L_min < L_max else
              st.one_of(near_interval(L_min, L_max), st.floats(2.0 * low, 2.0 * high)))
    return dict(actuator=a, Ps=Ps, Pt=Pt, L_min=L_min, L_max=L_max, L0=L0)


@settings(max_examples=examples(500), deadline=None)
@given(case=hf_cross_field_cases())
def test_ehsplanthf_initialize_does_the_cross_checks_with_the_python_messages(lib, case):
    """PlantHFParameters.__post_init__: Ps > Pt, L_min/L_max inside the chambers, L0 between the stops;
    the first failing check's ValueError text, MODEL_ERROR."""
    instance = _plant_hf_instance(PlantHFParameters())
    instance.params.actuator = to_ctypes(case["actuator"])
    for name in ("Ps", "Pt", "L_min", "L_max", "L0"):
        setattr(instance.params, name, case[name])
    message = ctypes.create_string_buffer(MESSAGE)
    status = lib.EHSPlantHF_initialize(ctypes.byref(instance), 0.0, message, MESSAGE)
    try:
        PlantHF(PlantHFParameters(**case))
    except ValueError as error:
        assert (status, message.value.decode()) == (ERROR, failure_message(error))
    except ZeroDivisionError as error:
        assert (status, message.value.decode()) == (ERROR, failure_message(error))
    else:
        assert status == OK


@pytest.mark.parametrize("changes, text", [
    (dict(Ps=1000.0), "Ps = 1000.0, Pt = 100000.0 are invalid: allowed Ps > 1.69278 * Pt (gamma = A1/A2 = "
                      "1.69278: both rest pressures between Pt and Ps)"),
    (dict(Ps=1.5e5), "Ps = 150000.0, Pt = 100000.0 are invalid: allowed Ps > 1.69278 * Pt (gamma = A1/A2 = "
                     "1.69278: both rest pressures between Pt and Ps)"),
    (dict(L_min=-0.2), "L_min = -0.2, L_max = 0.1 are invalid: allowed -0.12501 < L_min < L_max < 0.125086 m "
                       "(both chambers keep a volume)"),
    (dict(L0=0.15), "L0 = 0.15 is invalid: allowed range L_min <= L0 <= L_max (-0.1 .. 0.1 m)"),
])
def test_ehsplanthf_cross_check_message_texts(lib, changes, text):
    instance = _plant_hf_instance(PlantHFParameters())
    for name, value in changes.items():
        setattr(instance.params, name, value)
    message = ctypes.create_string_buffer(MESSAGE)
    assert lib.EHSPlantHF_initialize(ctypes.byref(instance), 0.0, message, MESSAGE) == ERROR
    assert message.value.decode() == text
    with pytest.raises(ValueError) as info:
        PlantHFParameters(**changes)
    assert str(info.value) == text


def _run_hf_fmu(lib, params: PlantHFParameters, inputs, step: float):
    """EHSPlantHF_step against PlantHF.advance along ``inputs``; the last (status, message)."""
    instance, message = _plant_hf_instance(params), ctypes.create_string_buffer(MESSAGE)
    assert lib.EHSPlantHF_initialize(ctypes.byref(instance), 0.0, message, MESSAGE) == OK
    model = PlantHF(params)
    status = OK
    for k, v_in in enumerate(inputs):
        instance.io.Vin = v_in
        status = lib.EHSPlantHF_step(ctypes.byref(instance), k * step, step, message, MESSAGE)
        py = python_outcome(model.advance, step, v_in, 0.0, 0.0)
        assert_same_outcome(c_outcome(status, message, ()), (py[0], ()) if py[0] == "ok" else py)
        if status != OK:
            break
        outputs = model.outputs()
        assert_twin(_io(instance, outputs), outputs.values())
    return status, message.value.decode(), model


def test_ehsplanthf_long_run_into_the_end_stop_is_bit_identical(lib):
    """Full opening either way into stops 1 mm out (both reached, 0.3 mm deep), 6000 steps."""
    params = PlantHFParameters(L_max=0.001, L_min=-0.001)
    inputs = [10.0 if (k // 1500) % 2 == 0 else -10.0 for k in range(6000)]
    status, _, model = _run_hf_fmu(lib, params, inputs, 1e-4)
    assert status == OK and -0.002 < model.state[0] < 0.002


def test_ehsplanthf_without_end_stops_discards_at_the_singularity_with_the_python_message(lib):
    params = PlantHFParameters(actuator=ActuatorParameters(K=3.7e-5), stop_stiffness=1e-9, stop_damping=0.0,
                               L_max=0.12)
    status, message, _ = _run_hf_fmu(lib, params, [10.0] * 2000, 1e-3)
    assert status == DISCARD and message.startswith("ChamberVolumeError: chamber volume vanished at L = ")
