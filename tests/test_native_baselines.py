"""Tier 1: the C baseline controllers and the force reference against their Python twins.

backstepping.c (PIOBC), pi_control.c (PIForceController) and reference.c against
ehsfmu.models.backstepping, ehsfmu.models.pi_control and ehsfmu.models.reference, called
through ctypes. Every comparison is exact (bit for bit, NaN equal to NaN): the C files do
the Python operations in the Python order, on the same libm (Python's ``x ** 2`` is libm's
pow, which the C files call at run time instead of letting the compiler fold it into
``x*x``, see reference.c). The PIOBC results are exact as long as plant.c's coupling_gains
and observers.c's pio_gains / pio_rhs are; ``RTOL`` (1e-12) is the bound the comparisons
would fall back to, unused while everything agrees bit for bit.

The multi-step runs drive the C FMU parts (``<FMU>_initialize`` / ``<FMU>_step`` on ctypes
mirrors of the instance structs) and the pythonfmu adapters of ``fmus/`` in-process (the
Python models as ehsfmu.fmi.adapter.SampledController and TimeSignal drive them) with the
same inputs, and compare every output after initialization and after every step, and the
failures (status and message) where the Python model raises.
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import fields

import pytest
from conftest import load_adapter
from hypothesis import event, given, settings
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

from ehsfmu.models.interfaces import failure_message
from ehsfmu.fmi.native_edition import ctypes_structure, to_ctypes
from ehsfmu.models.backstepping import PIOBC, backstepping_control, error_matrix
from ehsfmu.models.interfaces import INTERFACES, parameter_variables
from ehsfmu.models.parameters import (ActuatorParameters, PIOBCParameters, PIParameters, PlantParameters,
                                      ReferenceParameters)
from ehsfmu.models.pi_control import PIForceController
from ehsfmu.models.plant import ChamberVolumeError, Plant
from ehsfmu.models.reference import reference_signal, sine_reference, step_reference
from sizes import examples

RTOL = 1e-12
MESSAGE_SIZE = 1024
OK, DISCARD, ERROR = 0, 1, 2

D = ctypes.c_double
D3, D4 = D * 3, D * 4
P_D = ctypes.POINTER(D)
SIZE = ctypes.c_size_t
Actuator = ctypes_structure(ActuatorParameters)
PIOBCParams = ctypes_structure(PIOBCParameters)
PIParams = ctypes_structure(PIParameters)
ReferenceParams = ctypes_structure(ReferenceParameters)


def signals_structure(name):
    """The C struct <name>Signals of the generated signals.h: inputs then outputs, all doubles."""
    members = [(n, D) for n, *_ in INTERFACES[name].signals] or [("unused", D)]
    return type(f"{name}Signals", (ctypes.Structure,), {"_fields_": members})


class PioGains(ctypes.Structure):
    """PioGains of observers.h."""
    _fields_ = [("proportional", D3), ("integral", D3)]


class PIOBCState(ctypes.Structure):
    """The C struct PIOBC of backstepping.h."""
    _fields_ = [("gains", PioGains), ("estimate", D4), ("v_in", D), ("u_applied", D), ("measurement", D)]


class PIState(ctypes.Structure):
    """The C struct PIForceController of pi_control.h."""
    _fields_ = [("integral", D), ("error", D), ("v_in", D), ("limited", ctypes.c_int), ("filtered", D),
                ("filtered_before", D), ("filter_coefficient", D), ("started", ctypes.c_int)]


class PIOBCControllerInstance(ctypes.Structure):
    _fields_ = [("io", signals_structure("PIOBCController")), ("params", PIOBCParams), ("controller", PIOBCState)]


class PIControllerInstance(ctypes.Structure):
    _fields_ = [("io", signals_structure("PIController")), ("params", PIParams), ("controller", PIState)]


class ForceReferenceInstance(ctypes.Structure):
    _fields_ = [("io", signals_structure("ForceReference")), ("params", ReferenceParams)]


INSTANCES = {"PIOBCController": PIOBCControllerInstance, "PIController": PIControllerInstance,
             "ForceReference": ForceReferenceInstance}


@pytest.fixture(scope="module")
def c(native_models):
    """The library with the prototypes of backstepping.h, pi_control.h and reference.h."""
    lib = native_models
    status, text = ctypes.c_int, ctypes.c_char_p
    P_B, P_PI, P_R = ctypes.POINTER(PIOBCParams), ctypes.POINTER(PIParams), ctypes.POINTER(ReferenceParams)
    P_SB, P_SPI = ctypes.POINTER(PIOBCState), ctypes.POINTER(PIState)
    prototypes = {
        "sine_reference": (None, [D, D, D, D, P_D]),
        "step_reference": (None, [D, D, D, D, D, P_D]),
        "reference_signal": (None, [D, P_R, P_D]),
        "error_matrix": (None, [P_B, ctypes.POINTER(D3 * 3)]),
        "backstepping_control": (status, [P_D, P_D, P_B, P_D, text, SIZE]),
        "piobc_init": (None, [P_SB, P_B]),
        "piobc_reset": (None, [P_SB, P_B]),
        "piobc_voltage": (status, [P_B, P_D, P_D, P_D, text, SIZE]),
        "piobc_sample": (status, [P_SB, P_B, D, P_D, text, SIZE]),
        "piobc_advance": (status, [P_SB, P_B, D, text, SIZE]),
        "pi_controller_reset": (None, [P_SPI]),
        "pi_controller_voltage": (ctypes.c_int, [P_PI, D, D, P_D]),
        "pi_controller_filtered": (D, [P_SPI, P_PI, D]),
        "pi_controller_sample": (D, [P_SPI, P_PI, D, P_D]),
        "pi_controller_advance": (None, [P_SPI, P_PI, D]),
    }
    for name, instance in INSTANCES.items():
        prototypes[f"{name}_initialize"] = (status, [ctypes.POINTER(instance), D, text, SIZE])
        prototypes[f"{name}_step"] = (status, [ctypes.POINTER(instance), D, D, text, SIZE])
    for name, (restype, argtypes) in prototypes.items():
        function = getattr(lib, name)
        function.restype, function.argtypes = restype, argtypes
    return lib


def message_buffer():
    return ctypes.create_string_buffer(MESSAGE_SIZE)


def same(actual, expected) -> bool:
    """Bit-for-bit equality of floats, NaN equal to NaN (and -0.0 told from 0.0)."""
    actual, expected = float(actual), float(expected)
    if math.isnan(expected):
        return math.isnan(actual)
    return actual == expected and math.copysign(1.0, actual) == math.copysign(1.0, expected)


def assert_same(actual, expected):
    actual, expected = list(actual), list(expected)
    assert len(actual) == len(expected)
    assert all(same(a, e) for a, e in zip(actual, expected)), (actual, expected)


# --- strategies -------------------------------------------------------------------------------

def factor(low=0.5, high=2.0):
    return st.floats(low, high, allow_nan=False)


@st.composite
def actuators(draw, low=0.5, high=2.0):
    """The paper's actuator with every field scaled by a factor in [low, high]."""
    default = ActuatorParameters()
    return ActuatorParameters(**{f.name: getattr(default, f.name) * draw(factor(low, high))
                                 for f in fields(default)})


@st.composite
def piobc_parameters(draw, spread=2.0):
    d = PIOBCParameters()
    low, high = 1.0 / spread, spread
    nominal = draw(actuators(low, high))
    f_low, f_high = nominal.force_limits
    return PIOBCParameters(
        nominal=nominal,
        L1_1=d.L1_1 * draw(factor(low, high)), L1_2=d.L1_2 * draw(factor(low, high)),
        L1_3=d.L1_3 * draw(factor(low, high)),
        L2_1=draw(st.sampled_from([0.0, 1e-3, -1e-3])), L2_2=draw(st.sampled_from([0.0, 1e-4])),
        L2_3=d.L2_3 * draw(factor(low, high)),
        k1=draw(st.floats(0.2, 5.0)), k2=draw(st.floats(0.2, 5.0)), k3=draw(st.floats(0.2, 5.0)),
        observer_time_unit=d.observer_time_unit * draw(factor(low, high)),
        control_time_unit=draw(st.floats(0.01, 1.0)),
        saturate_output=draw(st.booleans()), Vmax=draw(st.floats(0.5, 30.0)),
        xhat1_0=draw(st.floats(0.3 * f_low, 0.3 * f_high)), xhat2_0=draw(st.floats(-1e4, 1e4)),
        xhat3_0=draw(st.floats(-3000.0, 3000.0)),
        max_step=draw(st.floats(2e-5, 2e-4)))


pi_parameters = st.builds(PIParameters, Kp=st.floats(0.0, 1.0), Ki=st.floats(0.0, 10.0),
                          saturate_output=st.booleans(), Vmax=st.floats(0.1, 30.0),
                          filter_cutoff=st.one_of(st.just(0.0), st.floats(1e-3, 1e5)))

reference_parameters = st.builds(
    ReferenceParameters, mode=st.sampled_from([0, 1]), offset=st.floats(-5000.0, 5000.0),
    amplitude=st.floats(-3000.0, 3000.0), omega=st.floats(0.0, 200.0), step_time=st.floats(0.0, 5.0),
    prefilter_bandwidth=st.floats(1e-2, 1e3))

forces = st.floats(-5000.0, 5000.0)
references = st.tuples(st.floats(-5000.0, 5000.0), st.floats(-1e5, 1e5), st.floats(-1e7, 1e7),
                       st.floats(-1e9, 1e9))


@st.composite
def estimates(draw, p: ActuatorParameters, fraction=0.99):
    """(xhat1, xhat2, xhat3) with xhat1 inside the force limits of p."""
    low, high = p.force_limits
    return (draw(st.floats(fraction * low, fraction * high)), draw(st.floats(-1e5, 1e5)),
            draw(st.floats(-2e4, 2e4)))


# --- reference.c ------------------------------------------------------------------------------

@settings(max_examples=examples(500), deadline=None)
@given(t=st.floats(-10.0, 1e4), offset=forces, amplitude=forces, omega=st.floats(0.0, 1e3))
def test_sine_reference_is_bit_identical(c, t, offset, amplitude, omega):
    out = D4()
    c.sine_reference(t, offset, amplitude, omega, out)
    assert_same(out, sine_reference(t, offset, amplitude, omega))


@settings(max_examples=examples(500), deadline=None)
@given(step_time=st.floats(0.0, 100.0), after=st.one_of(st.just(0.0), st.floats(-10.0, 10.0), st.floats(0.0, 1e-3)),
       offset=forces, amplitude=forces, bandwidth=st.floats(1e-3, 1e4))
def test_step_reference_is_bit_identical_before_at_and_after_the_step(c, step_time, after, offset, amplitude,
                                                                       bandwidth):
    t = step_time + after
    out = D4()
    c.step_reference(t, offset, amplitude, step_time, bandwidth, out)
    expected = step_reference(t, offset, amplitude, step_time, bandwidth)
    assert_same(out, expected)
    if t <= step_time:
        assert tuple(out) == (offset, 0.0, 0.0, 0.0)


@settings(max_examples=examples(500), deadline=None)
@given(p=reference_parameters, t=st.floats(0.0, 100.0))
def test_reference_signal_is_bit_identical_in_both_modes(c, p, t):
    out = D4()
    c.reference_signal(t, ctypes.byref(to_ctypes(p)), out)
    assert_same(out, reference_signal(t, p))


def test_the_squares_are_libm_pow_as_in_python(c):
    """x ** 2 in Python is glibc's pow, which is not x*x for every x; the C file must call pow too."""
    omega = 94906297.0  # an argument where glibc's pow(x, 2) and x*x differ in the last bit
    if omega ** 2 == omega * omega:
        pytest.skip("this libm's pow(x, 2) is x*x here")
    out = D4()
    c.sine_reference(0.25, 0.0, 1.0, omega, out)
    assert_same(out, sine_reference(0.25, 0.0, 1.0, omega))
    c.step_reference(1.0, 0.0, 1.0, 0.0, omega, out)
    assert_same(out, step_reference(1.0, 0.0, 1.0, 0.0, omega))


# --- backstepping.c ---------------------------------------------------------------------------

@settings(max_examples=examples(100), deadline=None)
@given(p=piobc_parameters())
def test_error_matrix_is_the_python_one(c, p):
    matrix = (D3 * 3)()
    c.error_matrix(ctypes.byref(to_ctypes(p)), ctypes.byref(matrix))
    assert [tuple(row) for row in matrix] == [tuple(row) for row in error_matrix(p)]


@settings(max_examples=examples(500), deadline=None)
@given(data=st.data(), p=piobc_parameters(), reference=references)
def test_backstepping_control_is_bit_identical(c, data, p, reference):
    xhat = data.draw(estimates(p.nominal))
    u, message = D(), message_buffer()
    assert c.backstepping_control(D3(*xhat), D4(*reference), ctypes.byref(to_ctypes(p)), ctypes.byref(u),
                                  message, MESSAGE_SIZE) == OK
    assert same(u.value, backstepping_control(xhat, reference, p))


@settings(max_examples=examples(100), deadline=None)
@given(data=st.data(), p=piobc_parameters(), reference=references, beyond=st.floats(1.0, 3.0),
       side=st.sampled_from([0, 1]))
def test_backstepping_control_fails_where_a_chamber_volume_vanishes(c, data, p, reference, beyond, side):
    xhat = list(data.draw(estimates(p.nominal)))
    xhat[0] = p.nominal.force_limits[side] * beyond
    with pytest.raises(ChamberVolumeError) as error:
        backstepping_control(xhat, reference, p)
    u, message = D(), message_buffer()
    assert c.backstepping_control(D3(*xhat), D4(*reference), ctypes.byref(to_ctypes(p)), ctypes.byref(u),
                                  message, MESSAGE_SIZE) == DISCARD
    assert failure_message(error.value) in message.value.decode()


def test_backstepping_control_fails_like_python_where_the_time_unit_squared_underflows(c):
    p = PIOBCParameters(control_time_unit=1e-170)
    with pytest.raises(ZeroDivisionError) as error:
        backstepping_control((1000.0, 0.0, 1000.0), (1200.0, 0.0, 0.0, 0.0), p)
    u, message = D(), message_buffer()
    assert c.backstepping_control(D3(1000.0, 0.0, 1000.0), D4(1200.0, 0.0, 0.0, 0.0), ctypes.byref(to_ctypes(p)),
                                  ctypes.byref(u), message, MESSAGE_SIZE) == DISCARD
    assert message.value.decode() == failure_message(error.value)


def _python_piobc_state(model: PIOBC):
    return [*model.estimate, model.v_in, model.u_applied, model.measurement]


def _c_piobc_state(state: PIOBCState):
    return [*state.estimate, state.v_in, state.u_applied, state.measurement]


@settings(max_examples=examples(200), deadline=None)
@given(data=st.data(), p=piobc_parameters(), reference=references, measured=forces)
def test_piobc_voltage_and_sample_are_bit_identical(c, data, p, reference, measured):
    """_voltage with the sign of xhat2 (retracting: u = gamma Vin) and the saturation, and sample."""
    estimate = data.draw(estimates(p.nominal))
    out, message = (D * 2)(), message_buffer()
    assert c.piobc_voltage(ctypes.byref(to_ctypes(p)), D3(*estimate), D4(*reference), out, message,
                           MESSAGE_SIZE) == OK
    model = PIOBC(p)
    assert_same(out, model._voltage(estimate, reference))
    model.estimate = (*estimate, 0.5)
    state = PIOBCState()
    c.piobc_init(ctypes.byref(state), ctypes.byref(to_ctypes(p)))
    state.estimate = D4(*estimate, 0.5)
    assert c.piobc_sample(ctypes.byref(state), ctypes.byref(to_ctypes(p)), measured, D4(*reference), message,
                          MESSAGE_SIZE) == OK
    assert_same([state.v_in], [model.sample(measured, reference)])
    assert_same(_c_piobc_state(state), _python_piobc_state(model))


@settings(max_examples=examples(100), deadline=None)
@given(p=piobc_parameters(), reference=references, measured=st.floats(-3000.0, 3000.0),
       steps=st.lists(st.floats(1e-6, 2e-3), min_size=1, max_size=8))
def test_piobc_init_sample_and_advance_are_bit_identical(c, p, reference, measured, steps):
    """pio_gains at init, then sample and advance (RK4 sub-steps of at most max_step, steps up to 100x longer)."""
    model = PIOBC(p)
    params, state, message = to_ctypes(p), PIOBCState(), message_buffer()
    c.piobc_init(ctypes.byref(state), ctypes.byref(params))
    assert_same([*state.gains.proportional, *state.gains.integral], [*model.gains[0], *model.gains[1]])
    assert_same(_c_piobc_state(state), _python_piobc_state(model))
    for step in steps:
        try:
            model.sample(measured, reference)
            model.advance(step)
        except ChamberVolumeError as error:
            status = c.piobc_sample(ctypes.byref(state), ctypes.byref(params), measured, D4(*reference), message,
                                    MESSAGE_SIZE)
            if status == OK:
                status = c.piobc_advance(ctypes.byref(state), ctypes.byref(params), step, message, MESSAGE_SIZE)
            assert status == DISCARD and failure_message(error) in message.value.decode()
            return
        assert c.piobc_sample(ctypes.byref(state), ctypes.byref(params), measured, D4(*reference), message,
                              MESSAGE_SIZE) == OK
        assert c.piobc_advance(ctypes.byref(state), ctypes.byref(params), step, message, MESSAGE_SIZE) == OK
        assert_same(_c_piobc_state(state), _python_piobc_state(model))


def test_piobc_gains_square_the_time_unit_with_libm_pow_as_python(c):
    """pio_gains divides by observer_time_unit ** 2, libm's pow in Python; at this time unit glibc's
    pow(x, 2) is not x*x, so a C pio_gains whose pow(x, 2.0) the compiler folded into x*x differs."""
    unit = 0.0018017
    assert unit ** 2 != unit * unit
    p = PIOBCParameters(observer_time_unit=unit)
    state = PIOBCState()
    c.piobc_init(ctypes.byref(state), ctypes.byref(to_ctypes(p)))
    gains = PIOBC(p).gains
    assert_same([*state.gains.proportional, *state.gains.integral], [*gains[0], *gains[1]])


@pytest.mark.parametrize("max_step, step", [(1e-320, 1e-3), (1e-4, 1e6), (1e-9, 1.0)])
def test_piobc_advance_refuses_more_than_the_bounded_sub_steps_like_python(c, max_step, step):
    """A subnormal max_step (infinite ratio) or a huge step: a ValueError naming step and max_step, MODEL_ERROR."""
    p = PIOBCParameters(max_step=max_step)
    model = PIOBC(p)
    with pytest.raises(ValueError, match=r"^communication step size = .* is invalid with max_step = ") as error:
        model.advance(step)
    params, state, message = to_ctypes(p), PIOBCState(), message_buffer()
    c.piobc_init(ctypes.byref(state), ctypes.byref(params))
    before = _c_piobc_state(state)
    assert c.piobc_advance(ctypes.byref(state), ctypes.byref(params), step, message, MESSAGE_SIZE) == ERROR
    assert message.value.decode() == failure_message(error.value)
    assert _c_piobc_state(state) == before


# --- pi_control.c -----------------------------------------------------------------------------

PI_STATE = ("integral", "error", "v_in", "limited", "filtered", "filtered_before", "filter_coefficient", "started")


def _python_pi_state(model: PIForceController):
    return [getattr(model, name) for name in PI_STATE]


def _c_pi_state(state: PIState):
    return [getattr(state, name) for name in PI_STATE]


@settings(max_examples=examples(500), deadline=None)
@given(p=pi_parameters, integral=st.floats(-50.0, 50.0), error=forces)
def test_pi_voltage_is_bit_identical_with_its_limit_flag(c, p, integral, error):
    v_in = D()
    limited = c.pi_controller_voltage(ctypes.byref(to_ctypes(p)), integral, error, ctypes.byref(v_in))
    expected = PIForceController(p)._voltage(integral, error)
    assert same(v_in.value, expected[0]) and limited == expected[1]


@settings(max_examples=examples(300), deadline=None)
@given(p=pi_parameters, cycles=st.lists(st.tuples(forces, references, st.floats(1e-6, 1e-1)), min_size=1,
                                        max_size=30))
def test_pi_sample_and_advance_are_bit_identical_with_saturation_and_anti_windup(c, p, cycles):
    model, params, state = PIForceController(p), to_ctypes(p), PIState()
    c.pi_controller_reset(ctypes.byref(state))
    assert _c_pi_state(state) == _python_pi_state(model)
    for measured, reference, step in cycles:
        v_in = c.pi_controller_sample(ctypes.byref(state), ctypes.byref(params), measured, D4(*reference))
        assert same(v_in, model.sample(measured, reference))
        assert_same(_c_pi_state(state), _python_pi_state(model))
        c.pi_controller_advance(ctypes.byref(state), ctypes.byref(params), step)
        model.advance(step)
        assert_same(_c_pi_state(state), _python_pi_state(model))


@settings(max_examples=examples(300), deadline=None)
@given(cutoff=st.floats(1e-3, 1e5), cycles=st.lists(st.tuples(forces, st.floats(1e-6, 1e-1)), min_size=1,
                                                    max_size=30))
def test_pi_filter_of_the_reading_is_bit_identical(c, cutoff, cycles):
    p = PIParameters(filter_cutoff=cutoff)
    model, params, state = PIForceController(p), to_ctypes(p), PIState()
    c.pi_controller_reset(ctypes.byref(state))
    for measured, step in cycles:
        assert same(c.pi_controller_filtered(ctypes.byref(state), ctypes.byref(params), measured),
                    model._filtered(measured))
        c.pi_controller_sample(ctypes.byref(state), ctypes.byref(params), measured, D4(1200.0, 0.0, 0.0, 0.0))
        model.sample(measured, (1200.0, 0.0, 0.0, 0.0))
        c.pi_controller_advance(ctypes.byref(state), ctypes.byref(params), step)
        model.advance(step)
        assert_same(_c_pi_state(state), _python_pi_state(model))


def test_pi_filter_starts_at_the_first_reading_and_follows_at_the_step_s_coefficient(c):
    cutoff, step = 50.0, 1e-3
    p = PIParameters(Kp=1.0, Ki=0.0, saturate_output=False, filter_cutoff=cutoff)
    params, state = to_ctypes(p), PIState()
    c.pi_controller_reset(ctypes.byref(state))
    reference = D4(0.0, 0.0, 0.0, 0.0)
    assert c.pi_controller_sample(ctypes.byref(state), ctypes.byref(params), 100.0, reference) == -100.0
    c.pi_controller_advance(ctypes.byref(state), ctypes.byref(params), step)
    a = math.exp(-2.0 * math.pi * cutoff * step)
    assert state.filter_coefficient == a and 0.0 < a < 1.0
    first = c.pi_controller_sample(ctypes.byref(state), ctypes.byref(params), 0.0, reference)
    assert first == -(a * 100.0) and c.pi_controller_sample(ctypes.byref(state), ctypes.byref(params), 0.0,
                                                            reference) == first  # sampled twice: the same
    c.pi_controller_advance(ctypes.byref(state), ctypes.byref(params), step)
    assert c.pi_controller_sample(ctypes.byref(state), ctypes.byref(params), 0.0, reference) == -(a * (a * 100.0))


def test_pi_integrator_freezes_only_while_the_error_pushes_into_the_limit(c):
    p = PIParameters(Kp=0.1, Ki=2.0, Vmax=10.0)
    params, state = to_ctypes(p), PIState()
    c.pi_controller_reset(ctypes.byref(state))
    reference = D4(1200.0, 0.0, 0.0, 0.0)
    assert c.pi_controller_sample(ctypes.byref(state), ctypes.byref(params), 0.0, reference) == 10.0
    assert state.limited == 1
    c.pi_controller_advance(ctypes.byref(state), ctypes.byref(params), 1e-3)
    assert state.integral == 0.0  # winding up: frozen
    state.integral = 5.0
    assert c.pi_controller_sample(ctypes.byref(state), ctypes.byref(params), 1300.0, reference) == -5.0
    assert state.limited == 0
    c.pi_controller_advance(ctypes.byref(state), ctypes.byref(params), 1e-3)
    assert state.integral == 5.0 + 2.0 * -100.0 * 1e-3
    assert c.pi_controller_sample(ctypes.byref(state), ctypes.byref(params), 1400.0, reference) == -10.0
    state.integral = 50.0  # limited high by the integrator alone, the error pulls back: integrates
    assert c.pi_controller_sample(ctypes.byref(state), ctypes.byref(params), 1300.0, reference) == 10.0
    c.pi_controller_advance(ctypes.byref(state), ctypes.byref(params), 1e-3)
    assert state.integral == 50.0 + 2.0 * -100.0 * 1e-3


# --- the FMU parts against the pythonfmu adapters ----------------------------------------------

def _set_parameters(slave, refs, params):
    for row in parameter_variables(params):
        reference = refs[row.name]
        if row.type == "Boolean":
            slave.set_boolean([reference], [row.start])
        elif row.type == "Integer":
            slave.set_integer([reference], [row.start])
        else:
            slave.set_real([reference], [row.start])


class Twins:
    """One FMU in both editions: the pythonfmu adapter in-process and the C FMU part on a ctypes instance."""

    def __init__(self, c, name, params, start_time):
        self.c, self.name = c, name
        self.inputs = [n for n, *_ in INTERFACES[name].inputs]
        self.outputs = [n for n, *_ in INTERFACES[name].outputs]
        self.slave = load_adapter(name)(instance_name="twin")
        self.refs = {v.name: vr for vr, v in self.slave.vars.items()}
        _set_parameters(self.slave, self.refs, params)
        self.slave.setup_experiment(start_time, None, None)
        self.instance = INSTANCES[name]()
        self.instance.params = to_ctypes(params)
        self.message = message_buffer()
        self.start_time = start_time

    def set_inputs(self, values):
        self.slave.set_real([self.refs[n] for n in self.inputs], list(values))
        for name, value in zip(self.inputs, values):
            setattr(self.instance.io, name, value)

    def python_outputs(self):
        return self.slave.get_real([self.refs[n] for n in self.outputs])

    def c_outputs(self):
        return [getattr(self.instance.io, n) for n in self.outputs]

    def _python_failure(self, before):
        log = self.slave.log_queue
        return log[-1].msg if len(log) > before else None

    def initialize(self):
        """(Python failure message or None, C status)"""
        before = len(self.slave.log_queue)
        self.slave.enter_initialization_mode()
        self.slave.exit_initialization_mode()
        status = getattr(self.c, f"{self.name}_initialize")(ctypes.byref(self.instance), self.start_time,
                                                             self.message, MESSAGE_SIZE)
        return self._python_failure(before), status

    def step(self, time, step_size):
        before = len(self.slave.log_queue)
        ok = self.slave.do_step(time, step_size)
        backup = bytes(self.instance)
        status = getattr(self.c, f"{self.name}_step")(ctypes.byref(self.instance), time, step_size, self.message,
                                                       MESSAGE_SIZE)
        if status != OK:  # the harness restores the instance as it was before the step
            ctypes.memmove(ctypes.byref(self.instance), backup, len(backup))
        return (None if ok else self._python_failure(before)), status

    def assert_failure_agrees(self, python_failure, status):
        """A failure of the Python model: the C part fails with the same text."""
        assert status == DISCARD, (python_failure, self.message.value)
        assert python_failure.endswith(self.message.value.decode()), (python_failure, self.message.value)

    #: How :meth:`run` ended: every step taken, the Python model failed (and the C part with the same
    #: message, at the same step), or the test's own plant of a closed loop left its force range.
    COMPLETED, MODEL_FAILED, PLANT_LEFT_RANGE = "completed", "model failed", "plant left its range"

    def run(self, steps, inputs):
        """Initialize, then step with h = steps[k]; the inputs ``inputs(t, outputs)`` (outputs: the Python
        edition's last outputs) are set at initialization and before each step. Every output is compared
        after initialization and after every step. Returns the number of steps taken and compared; how
        the run ended is ``self.outcome`` (also a hypothesis event, so ``--hypothesis-show-statistics``
        shows how often each happens)."""
        t = self.start_time
        if self.inputs:
            self.set_inputs(inputs(t, None))
        python_failure, status = self.initialize()
        if python_failure is not None:
            self.assert_failure_agrees(python_failure, status)
            return self._ended(self.MODEL_FAILED, 0)
        assert status == OK, self.message.value
        assert_same(self.c_outputs(), self.python_outputs())
        for k, h in enumerate(steps):
            if self.inputs:
                try:
                    self.set_inputs(inputs(t, self.python_outputs()))
                except ChamberVolumeError:  # the plant of a closed loop left its force range
                    return self._ended(self.PLANT_LEFT_RANGE, k)
            python_failure, status = self.step(t, h)
            if python_failure is not None:
                self.assert_failure_agrees(python_failure, status)
                return self._ended(self.MODEL_FAILED, k)
            assert status == OK, self.message.value
            assert_same(self.c_outputs(), self.python_outputs())
            t = t + h
        return self._ended(self.COMPLETED, len(steps))

    def _ended(self, outcome: str, steps: int) -> int:
        self.outcome = outcome
        try:
            event(f"{self.name}: {outcome}")
        except InvalidArgument:  # not inside a hypothesis test
            pass
        return steps


def synthetic_inputs(offset, amplitude, reference_params):
    """Controller inputs at t: a measured force with a slow and a fast component, the reference signal."""
    def inputs(t, outputs):
        measured = offset + amplitude * math.sin(3.0 * t) + 0.1 * amplitude * math.sin(40.0 * t + 1.0)
        return (measured, *reference_signal(t, reference_params))
    return inputs


class ClosedLoop:
    """Controller inputs at t from a Python plant driven by the Python edition's Vin (the same inputs
    then go to both editions), and the sine reference."""

    def __init__(self, plant_params=None, reference_params=None):
        self.plant = Plant(plant_params or PlantParameters())
        self.reference = reference_params or ReferenceParameters()
        self.time = None

    def __call__(self, t, outputs):
        if outputs is not None:
            self.plant.advance(t - self.time, outputs[0])
        self.time = t
        return (self.plant.outputs()["F"], *reference_signal(t, self.reference))


step_sizes = st.one_of(st.sampled_from([1e-4, 1e-3, 2.5e-4]), st.floats(1e-5, 2e-3))


@settings(max_examples=examples(30), deadline=None)
@given(p=reference_parameters, start=st.floats(0.0, 10.0), h=st.floats(1e-4, 1e-1))
def test_force_reference_fmu_runs_bit_identical(c, p, start, h):
    """200 steps of the TimeSignal: outputs at the start time, then at t + h after each step."""
    assert Twins(c, "ForceReference", p, start).run([h] * 200, None) == 200


@settings(max_examples=examples(30), deadline=None)
@given(p=pi_parameters, start=st.floats(0.0, 5.0), h=step_sizes, offset=st.floats(0.0, 2000.0),
       amplitude=st.floats(0.0, 500.0), closed=st.booleans())
def test_pi_controller_fmu_runs_bit_identical(c, p, start, h, offset, amplitude, closed):
    """200 steps of the SampledController with the sine reference (saturation on or off), the measured
    force synthetic or from a plant in closed loop."""
    twins = Twins(c, "PIController", p, start)
    inputs = ClosedLoop() if closed else synthetic_inputs(offset, amplitude, ReferenceParameters())
    steps = twins.run([h] * 200, inputs)
    # the PI model has no failure of its own: all 200 steps, unless the closed loop's plant (the test's,
    # not the twins') leaves its force range, and then only after steps that were compared
    assert twins.outcome == Twins.COMPLETED and steps == 200 or (
        closed and twins.outcome == Twins.PLANT_LEFT_RANGE and steps >= 1), (twins.outcome, steps)


@settings(max_examples=examples(30), deadline=None)
@given(p=piobc_parameters(spread=1.25), start=st.floats(0.0, 5.0), h=step_sizes, offset=st.floats(500.0, 1500.0),
       amplitude=st.floats(0.0, 300.0), closed=st.booleans())
def test_piobc_controller_fmu_runs_bit_identical(c, p, start, h, offset, amplitude, closed):
    """200 steps of the SampledController with the sine reference, steps up to 100x max_step, the
    measured force synthetic (the observer then drifts, as its input is not the force's) or from a
    plant in closed loop; a failure of the Python model, if any, is the C part's at the same step,
    with the same message."""
    twins = Twins(c, "PIOBCController", p, start)
    inputs = ClosedLoop() if closed else synthetic_inputs(offset, amplitude, ReferenceParameters())
    steps = twins.run([h] * 200, inputs)
    # an early end is the Python model's failure reproduced by the C part (checked in run), or the test's
    # plant leaving its range after compared steps: never a run that compared nothing and passed
    assert (twins.outcome == Twins.COMPLETED and steps == 200 or twins.outcome == Twins.MODEL_FAILED
            or (closed and twins.outcome == Twins.PLANT_LEFT_RANGE and steps >= 1)), (twins.outcome, steps)


@pytest.mark.parametrize("h", [1e-4, 3.3e-4, 2e-3])
def test_piobc_controller_fmu_with_the_defaults_runs_bit_identical(c, h):
    """The default PIOBC (the paper's gains) in closed loop with the plant for 200 steps, h below, at and
    above max_step = 1e-4 (up to 20 sub-steps)."""
    twins = Twins(c, "PIOBCController", PIOBCParameters(), 0.0)
    assert twins.run([h] * 200, ClosedLoop()) == 200


@pytest.mark.parametrize("h", [1e-4, 1e-3])
def test_pi_controller_fmu_with_the_defaults_saturates_like_python(c, h):
    """The default PI loop from a zero measurement: saturated at first (anti-windup), then not."""
    twins = Twins(c, "PIController", PIParameters(), 0.0)

    def inputs(t, outputs):
        return (min(1200.0, 1e5 * t) + 50.0 * math.sin(30.0 * t), *reference_signal(t, ReferenceParameters()))

    assert twins.run([h] * 200, inputs) == 200


@pytest.mark.parametrize("h", [1e-3, 7e-3])
def test_force_reference_fmu_step_mode_crosses_the_step_time_bit_identical(c, h):
    p = ReferenceParameters(mode=1, step_time=0.1, prefilter_bandwidth=50.0)
    twins = Twins(c, "ForceReference", p, 0.0)
    assert twins.run([h] * 200, None) == 200
    assert twins.c_outputs()[0] != p.offset


def test_piobc_controller_fmu_fails_at_initialization_like_python(c):
    """An initial estimate beyond the force limits: the law's coupling_gains fails at the first sample."""
    p = PIOBCParameters(xhat1_0=2e4)
    twins = Twins(c, "PIOBCController", p, 0.0)
    twins.set_inputs(synthetic_inputs(1200.0, 0.0, ReferenceParameters())(0.0, None))
    python_failure, status = twins.initialize()
    assert python_failure is not None and "chamber volume vanished" in python_failure
    twins.assert_failure_agrees(python_failure, status)


@pytest.mark.parametrize("unit", [1e-170, 1e160])
def test_piobc_controller_fmu_fails_at_initialization_where_python_pio_gains_raises(c, unit):
    """observer_time_unit ** 2 underflows to 0 (ZeroDivisionError) or overflows (OverflowError) in Python."""
    twins = Twins(c, "PIOBCController", PIOBCParameters(observer_time_unit=unit), 0.0)
    python_failure, status = twins.initialize()
    assert python_failure is not None
    twins.assert_failure_agrees(python_failure, status)


@pytest.mark.parametrize("mode,omega,bandwidth,expected", [
    (0, 1e200, 50.0, DISCARD),   # omega ** 2 overflows: OverflowError
    (1, 2.0, 1e120, DISCARD),    # bandwidth ** 3 overflows after the step: OverflowError
    (0, 1e308, 50.0, ERROR),     # math.sin(omega * t) of an infinite argument: ValueError
])
def test_force_reference_fails_where_the_python_signal_raises(c, mode, omega, bandwidth, expected):
    """The Python TimeSignal lets these exceptions reach pythonfmu; the C part fails with their text."""
    p = ReferenceParameters(mode=mode, omega=omega, prefilter_bandwidth=bandwidth, step_time=0.0)
    t = 10.0
    with pytest.raises((ArithmeticError, ValueError)) as error:
        reference_signal(t, p)
    instance, message = ForceReferenceInstance(), message_buffer()
    instance.params = to_ctypes(p)
    assert c.ForceReference_initialize(ctypes.byref(instance), t, message, MESSAGE_SIZE) == expected
    assert message.value.decode() == failure_message(error.value)
    if mode == 1:  # before the step the signal is the offset, no power is taken
        assert c.ForceReference_initialize(ctypes.byref(instance), 0.0, message, MESSAGE_SIZE) == OK
        assert reference_signal(0.0, p) == (instance.io.F_ref, instance.io.dF_ref, instance.io.d2F_ref,
                                            instance.io.d3F_ref)
