"""Tier 1 and 3: the sampled-data design (design = 1) in C (sampled_control.c) against its Python twin.

Every comparison is exact (bit for bit, NaN equal to NaN), as in tests/test_native_control.py:

- each function of sampled_control.c against the function of ehsfmu.models.sampled_control of the
  same name, on drawn arguments, failures with the Python exception's message (ZeroDivisionError,
  OverflowError, ChamberVolumeError, the ValueError of too many RK4 sub-steps);
- the controller SampledHOSMC on drawn states: its sample and advance give the Python values and
  the whole Python state; on failure neither changes anything;
- the C FMU part (HOSMCController_initialize/_step with design = 1) and the Python SampledHOSMC driven
  as ehsfmu.fmi.adapter.SampledController drives it, in closed loop with the paper's plant, 2000 steps
  per option set, every output and the whole state after every step;
- the built FMUs (pythonfmu, native FMI 2.0 and FMI 3.0) with design = 1 through fmpy, each in closed
  loop with its own copy of the plant: the same outputs, bit for bit, at every step;
- the continuous closed loop (Python and C) refuses design = 1;
- with a told sensor (sensor_noise > 0, measurement_delay > 0): the force estimator's bandwidth, its Riccati
  gains (and those against scipy's discrete Riccati solution), its update and prediction over the delay, and
  the closed loops with a noisy, delayed reading.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ehsfmu.build import EDITIONS as EDITION_FOLDERS
from ehsfmu.fmi.native_edition import find_compiler, to_ctypes
from ehsfmu.models.interfaces import failure_message
from ehsfmu.models.observers import oil_column_stiffness
from ehsfmu.models.parameters import ActuatorParameters, ControllerParameters, PlantParameters
from ehsfmu.models.plant import ChamberVolumeError, Plant
from ehsfmu.models.reference import sine_reference
from ehsfmu.models.sampled_control import (SampledHOSMC, backward_derivatives, controller_model, estimator_bandwidth,
                                           estimator_gains, estimator_limited_gains, feedback_schedule,
                                           feedforward, held_feedback, implicit_gains, implicit_reaching,
                                           slow_gain, start_transient_rhs, step_warning, told_sensor)
from native_hosmc import (D, D3, D4, FMU_PROTOTYPES, MESSAGE_SIZE, P_A, P_C, P_D, SIZE, STATUS, Controller,
                          HOSMCControllerInstance, HOSMCControllerSignals, HOSMCState, SampledHOSMCState, actuators,
                          assert_identical, bind, bits, message_buffer, resolved_controller)
from sizes import examples, sized

#: SAMPLED_MAX_DELAY of sampled_control.h: the longest measurement_delay (the field's range).
MAX_DELAY = ControllerParameters.__dataclass_fields__["measurement_delay"].metadata["high"]


#: The whole C struct SampledHOSMC (native_hosmc's mirror, the force estimator's fields included).
SampledState = SampledHOSMCState


class ControllerInstance(ctypes.Structure):
    """The C struct HOSMCControllerInstance of control.h with the whole SampledHOSMC."""
    _fields_ = [("io", HOSMCControllerSignals), ("params", Controller), ("controller", HOSMCState),
                ("sampled", SampledState)]


def fmu(instance: ControllerInstance):
    """``instance`` as the FMU part's argument type (its prefix mirror in native_hosmc)."""
    return ctypes.cast(ctypes.pointer(instance), ctypes.POINTER(HOSMCControllerInstance))


P_S = ctypes.POINTER(SampledState)
P_INT = ctypes.POINTER(ctypes.c_int)
#: The controller's state, attribute by attribute (Python's SampledHOSMC, C's SampledHOSMC).
FIELDS = ("estimate", "gains", "v_in", "s", "u_applied", "measurement", "samples", "step", "history",
          "derivatives_seen", "deviation", "sums", "feedback", "previous_feedback", "limited", "estimator", "filtered",
          "rates", "force_estimate")
#: The outputs of HOSMCController after Vin: _diagnostics(model) = (*state_estimate(), s).
OUTPUTS = ("Vin", "xhat1", "xhat2", "xhat3", "s")
OK, DISCARD, ERROR = 0, 1, 2


@pytest.fixture(scope="module")
def c(native_models):
    """The library with the prototypes of sampled_control.h and the FMU part of control.h."""
    status, text = STATUS, ctypes.c_char_p
    return bind(native_models, {**FMU_PROTOTYPES,
        "start_transient_rhs": (None, [P_D, D, P_D]),
        "feedback_schedule": (status, [D, P_C, P_D, P_D, P_INT, text, SIZE]),
        "held_feedback": (D, [D, D, D, D]),
        "implicit_gains": (None, [D, P_C, P_D]),
        "implicit_reaching": (D, [D, D, D, D]),
        "slow_gain": (status, [D, P_A, P_D, text, SIZE]),
        "feedforward": (status, [P_D, P_C, P_D, text, SIZE]),
        "backward_derivatives": (status, [P_D, D, P_D, text, SIZE]),
        "step_warning": (ctypes.c_int, [D, P_C, text, SIZE]),
        "sampled_hosmc_build": (status, [P_S, P_C, text, SIZE]),
        "sampled_hosmc_reset": (None, [P_S, P_C]),
        "sampled_hosmc_state_estimate": (None, [P_S, P_C, P_D]),
        "sampled_hosmc_reference": (status, [P_S, P_C, P_D, ctypes.c_int, P_D, text, SIZE]),
        "sampled_hosmc_feedback": (status, [P_S, P_C, D, D, P_D, P_D, P_D, text, SIZE]),
        "sampled_hosmc_sample": (status, [P_S, P_C, D, P_D, P_D, text, SIZE]),
        "sampled_hosmc_advance": (status, [P_S, P_C, D, text, SIZE]),
        "told_sensor": (ctypes.c_int, [P_C]),
        "estimator_bandwidth": (status, [D, P_C, P_D, text, SIZE]),
        "estimator_gains": (None, [D, D, P_D]),
        "estimator_limited_gains": (None, [D, D, P_C, P_D]),
        "sampled_hosmc_estimate": (None, [P_S, P_C, D, P_D, P_D]),
    })


# ---- helpers ---------------------------------------------------------------------------------

def call(function, *args):
    """(status, result or message) of a Python call as the C functions report it: an ArithmeticError is
    MODEL_DISCARD, a ValueError MODEL_ERROR, each with the FMU's text of the exception."""
    try:
        return OK, function(*args)
    except ArithmeticError as error:
        return DISCARD, failure_message(error)
    except ValueError as error:
        return ERROR, failure_message(error)


def python_state(model: SampledHOSMC) -> list:
    """Every attribute as a flat list; the rates (measurement_delay + 1 of them) padded with C's zeros."""
    values = []
    for name in FIELDS:
        value = getattr(model, name)
        if name == "rates":
            value = (*value, *(0.0,) * (MAX_DELAY + 1 - len(value)))
        values.extend(value if isinstance(value, tuple) else (value,))
    return values


def native_state(state: SampledHOSMCState) -> list:
    values = []
    for name in FIELDS:
        value = getattr(state, name)
        values.extend((value,) if isinstance(value, (int, float)) else tuple(value))
    return values


def assert_same_state(state: SampledHOSMCState, model: SampledHOSMC):
    """Every attribute equal, bit for bit, the integers as integers."""
    native, python = native_state(state), python_state(model)
    assert [bits(v) for v in native] == [bits(float(v)) for v in python], (native, python)
    assert (state.samples, state.derivatives_seen, state.limited) == \
        (model.samples, model.derivatives_seen, model.limited)


def to_native(model: SampledHOSMC) -> SampledHOSMCState:
    """The C struct holding the Python controller's state."""
    state = SampledState()
    for name in FIELDS:
        value = getattr(model, name)
        if isinstance(value, tuple):
            getattr(state, name)[:len(value)] = value
        else:
            setattr(state, name, value)
    return state


def check(status, message, expected, native_values=None):
    """The C call's status and (on success) values, or (on failure) message, are the Python call's."""
    assert status == expected[0], (status, message.value, expected)
    if status == OK:
        if native_values is not None:
            assert_identical(native_values, expected[1] if isinstance(expected[1], tuple) else (expected[1],))
    else:
        assert message.value.decode() == expected[1]


# ---- strategies ----------------------------------------------------------------------------

steps = st.one_of(st.floats(1e-5, 5e-3), st.sampled_from([1e-5, 1e-4, 5e-4, 1e-3, 2e-3, 5e-3]))
valve_bandwidths = st.one_of(st.just(0.0), st.floats(1.0, 1e4), st.sampled_from([600.0, 1e-170]))


# a told sensor half of the time: noise, delay or both (sigma down to where the bandwidth hits its cap or 0)
sensor_noises = st.one_of(st.just(0.0), st.just(0.0), st.floats(1e-3, 10.0), st.sampled_from([1e-300, 0.5, 1e4]))
measurement_delays = st.one_of(st.just(0), st.integers(0, MAX_DELAY))


def sampled_controllers(max_step=st.floats(1e-6, 1e-2), x0=st.floats(-5e3, 5e3), valve=valve_bandwidths,
                        eps=st.floats(1e-3, 0.1)):
    """Valid parameter sets of design 1 over every option (1e-170 rad/s: w*w underflows, Python's
    ZeroDivisionError in the valve's feedforward)."""
    return st.builds(
        resolved_controller, nominal=actuators, observer=st.sampled_from([0, 1]), eps=eps,
        a=st.floats(0.1, 100.0), saturate_output=st.booleans(), Vmax=st.floats(0.1, 20.0), xhat1_0=x0,
        xhat2_0=st.floats(-1e4, 1e4), xhat3_0=x0, max_step=max_step, design=st.just(1),
        sampled_bandwidth=st.floats(1e-3, 1.0), reaching_ratio=st.floats(1e-3, 100.0),
        implicit_switching_gain=st.one_of(st.just(0.0), st.floats(0.0, 1e5)),
        reference_derivatives=st.sampled_from([0, 1, 2]), valve_bandwidth=valve,
        valve_damping=st.floats(1e-3, 3.0), sensor_noise=sensor_noises, measurement_delay=measurement_delays,
        disturbance_drift=st.one_of(st.just(300.0), st.floats(1e-3, 1e6)))


@st.composite
def forces(draw, actuator):
    """A force mostly inside the open force interval of ``actuator``, sometimes outside or at its ends."""
    low, high = actuator.force_limits
    return draw(st.one_of(st.floats(0.999 * low, 0.999 * high), st.floats(0.999 * low, 0.999 * high),
                          st.floats(-5.0 * high, 5.0 * high), st.sampled_from([low, high])))


@st.composite
def sampled_states(draw, p: ControllerParameters) -> SampledHOSMC:
    """A Python SampledHOSMC of ``p`` in a drawn state (every attribute)."""
    model = SampledHOSMC(p)
    low, high = p.nominal.force_limits
    inside = st.floats(0.9 * low, 0.9 * high)
    model.estimate = (draw(inside), draw(st.floats(-1e5, 1e5)), draw(st.floats(-3e4, 3e4)))
    model.v_in, model.s = draw(st.floats(-20.0, 20.0)), draw(st.floats(-1e6, 1e6))
    model.u_applied = draw(st.floats(-30.0, 30.0))
    model.measurement = draw(inside)
    model.samples = draw(st.one_of(st.integers(0, 4), st.integers(0, 10 ** 7)))
    model.step = draw(st.one_of(st.just(0.0), steps))
    model.history = tuple(draw(st.floats(-3e3, 3e3)) for _ in range(3))
    model.derivatives_seen = draw(st.sampled_from([0, 1]))
    model.deviation = (draw(st.floats(-2e3, 2e3)), draw(st.floats(-1e5, 1e5)), draw(st.floats(-1e7, 1e7)))
    model.sums = (draw(st.floats(-1e3, 1e3)), draw(st.floats(-1e6, 1e6)))
    model.feedback, model.previous_feedback = draw(st.floats(-20.0, 20.0)), draw(st.floats(-20.0, 20.0))
    model.limited = draw(st.sampled_from([-1, 0, 1]))
    model.estimator = (draw(st.floats(0.0, 1.0)), draw(st.floats(0.0, 1e3)), draw(st.floats(0.0, 1e5)))
    model.filtered = (draw(inside), draw(st.floats(-1e3, 1e3)), draw(st.floats(-1e5, 1e5)))
    model.rates = tuple(draw(st.floats(-1e4, 1e4)) for _ in model.rates)
    model.force_estimate = draw(inside)
    return model


references = st.tuples(st.floats(-3e3, 3e3), st.floats(-1e4, 1e4), st.floats(-1e5, 1e5), st.floats(-1e6, 1e6))
# the derivative inputs unconnected (zero) half of the time: what reference_derivatives 0 and 2 are for
sampled_references = st.one_of(references, st.tuples(st.floats(-3e3, 3e3), st.just(0.0), st.just(0.0), st.just(0.0)))
finite = st.floats(-1e6, 1e6)


# ---- the module's functions ------------------------------------------------------------------

@settings(max_examples=examples(300), deadline=None)
@given(deviation=st.tuples(finite, finite, finite), pole=st.floats(0.0, 1e3))
def test_start_transient_rhs_is_bit_identical(c, deviation, pole):
    out = D3()
    c.start_transient_rhs(D3(*deviation), pole, out)
    assert_identical(out, start_transient_rhs(0.0, deviation, pole))


def native_schedule(c, step, p):
    samples, period, averaging, message = D(), D(), ctypes.c_int(), message_buffer()
    status = c.feedback_schedule(step, to_ctypes(p), ctypes.byref(samples), ctypes.byref(period),
                                 ctypes.byref(averaging), message, MESSAGE_SIZE)
    return status, message, (samples.value, period.value, bool(averaging.value))


@settings(max_examples=examples(500), deadline=None)
@given(p=sampled_controllers(),
       step=st.one_of(steps, st.floats(1e-9, 1.0), st.sampled_from([0.0, 5e-324, 1e-300, 1e300])))
def test_feedback_schedule_is_bit_identical(c, p, step):
    """(M, T, averaging) for every step; a zero step is ZeroDivisionError, a step so short that T_osc/h
    overflows is round()'s OverflowError, as in Python."""
    status, message, native = native_schedule(c, step, p)
    expected = call(feedback_schedule, step, p)
    check(status, message, expected)
    if status == OK:
        samples, period, averaging = expected[1]
        assert type(samples) is int
        assert_identical(native[:2], (float(samples), period))
        assert native[2] == averaging


def _exact_hits(numerator: float, ratio: float):
    """The double h nearest to numerator/ratio for which numerator / h == ratio exactly, or None."""
    step = numerator / ratio
    for _ in range(8):  # the neighbours of the nearest double, towards the exact value
        if numerator / step == ratio:
            return step
        step = math.nextafter(step, math.inf if numerator / step > ratio else -math.inf)
    return None


def test_feedback_schedule_is_bit_identical_at_the_jumps_of_m(c):
    """M is an integer function of T_osc/h: where the ratio (T_osc/h or 0.9 T_osc/h) is exactly an integer or
    a half-integer, the rounding rule decides (Python's round() is half-to-even, math.floor() exact at the
    integer), and one double further M may jump. C gives Python's M and T there, and on both sides."""
    p = ControllerParameters(design=1)
    oscillation = math.pi / math.sqrt(oil_column_stiffness(p.nominal))
    points = []
    for numerator in (oscillation, 0.9 * oscillation):
        for k in range(1, 60):
            for ratio in (float(k), k + 0.5):
                step = _exact_hits(numerator, ratio)
                if step is not None:
                    points += [math.nextafter(step, -math.inf), step, math.nextafter(step, math.inf)]
    assert len(points) >= 3 * 100  # the test sees exact hits, not near misses
    counts = []
    for step in points:
        status, _, (samples, period, averaging) = native_schedule(c, step, p)
        expected = feedback_schedule(step, p)
        assert status == OK
        assert samples == expected[0] and bits(period) == bits(expected[1]) and averaging == expected[2], step
        counts.append(samples)
    jumps = sum(counts[i] != counts[i + 1] for i in range(0, len(counts) - 1, 3)) + \
        sum(counts[i + 1] != counts[i + 2] for i in range(0, len(counts) - 2, 3))
    assert jumps >= 20  # M changes across many of these points: the rule's edges are what is compared


@settings(max_examples=examples(300), deadline=None)
@given(latest=st.floats(-50.0, 50.0), previous=st.floats(-50.0, 50.0), data=st.data(),
       samples=st.one_of(st.integers(1, 20), st.integers(1, 10 ** 9)))
def test_held_feedback_is_bit_identical(c, latest, previous, data, samples):
    """The ramp from v_{j-1} to v_j across a period, at every sample of it (Python's ints as C's doubles)."""
    within = data.draw(st.integers(0, samples - 1))
    for k in {0, within, samples - 1}:
        assert_identical([c.held_feedback(latest, previous, float(k), float(samples))],
                         [held_feedback(latest, previous, k, samples)])


@settings(max_examples=examples(300), deadline=None)
@given(p=sampled_controllers(), period=st.floats(1e-6, 1e-1))
def test_implicit_gains_are_bit_identical(c, p, period):
    out = D4()
    c.implicit_gains(period, to_ctypes(p), out)
    assert_identical(out, implicit_gains(period, p))


@settings(max_examples=examples(500), deadline=None)
@given(s=st.one_of(finite, st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0])),
       period=st.floats(1e-6, 1e-1), Gamma=st.floats(0.0, 1e5), rho=st.one_of(st.just(0.0), st.floats(0.0, 1e6)))
def test_implicit_reaching_is_bit_identical(c, s, period, Gamma, rho):
    """s_{j+1} inside and outside the dead zone, on its edges +-T rho, zero, NaN and infinities."""
    dead = period * rho
    for value in (s, dead, -dead, math.nextafter(dead, math.inf), -math.nextafter(dead, math.inf)):
        assert_identical([c.implicit_reaching(value, period, Gamma, rho)],
                         [implicit_reaching(value, period, Gamma, rho)])


@settings(max_examples=examples(300), deadline=None)
@given(data=st.data(), actuator=actuators)
def test_slow_gain_is_bit_identical(c, data, actuator):
    """k_v(F) inside the force interval, ChamberVolumeError with the Python text outside."""
    force = data.draw(forces(actuator))
    value, message = D(), message_buffer()
    status = c.slow_gain(force, to_ctypes(actuator), ctypes.byref(value), message, MESSAGE_SIZE)
    check(status, message, call(slow_gain, force, actuator), [value.value])


@settings(max_examples=examples(500), deadline=None)
@given(data=st.data(), p=sampled_controllers())
def test_feedforward_is_bit_identical(c, data, p):
    """u_ff with and without the valve's terms (valve_bandwidth 0 and > 0, ZeroDivisionError where w^2
    underflows), ChamberVolumeError outside the force interval."""
    model = (data.draw(forces(p.nominal)), *data.draw(st.tuples(st.floats(-1e4, 1e4), st.floats(-1e6, 1e6),
                                                                 st.floats(-1e8, 1e8))))
    u, message = D(), message_buffer()
    status = c.feedforward(D4(*model), to_ctypes(p), ctypes.byref(u), message, MESSAGE_SIZE)
    check(status, message, call(feedforward, model, p), [u.value])


@settings(max_examples=examples(500), deadline=None)
@given(samples=st.tuples(*[st.floats(-3e3, 3e3)] * 4),
       step=st.one_of(steps, st.floats(1e-120, 1e-100), st.sampled_from([0.0, 1e-110, 5e-324])))
def test_backward_derivatives_are_bit_identical(c, samples, step):
    """Newton's backward differences; ZeroDivisionError where h^3 (or h) underflows to zero, as in Python."""
    out, message = D4(), message_buffer()
    status = c.backward_derivatives(D4(*samples), step, out, message, MESSAGE_SIZE)
    check(status, message, call(backward_derivatives, samples, step), out)


def test_backward_derivatives_are_exact_for_a_cubic(c):
    """The estimate the FMU uses for an F_ref-only host: a cubic's derivatives at the newest sample."""
    h = 1e-3

    def cubic(t):
        return 1200.0 + 5.0 * t + 30.0 * t * t + 400.0 * t ** 3

    samples, out, message = [cubic(-k * h) for k in range(4)], D4(), message_buffer()
    assert c.backward_derivatives(D4(*samples), h, out, message, MESSAGE_SIZE) == OK
    assert list(out) == pytest.approx([1200.0, 5.0, 60.0, 2400.0], rel=1e-6)


@settings(max_examples=examples(300), deadline=None)
@given(design=st.sampled_from([0, 1]), variant=st.sampled_from([0, 1, 2]),
       step=st.one_of(steps, st.floats(1e-7, 1.0), st.sampled_from([1e-4, 2e-3, 1e-4 * (1.0 + 1e-9), 2e-3 * 1.01])))
def test_step_warning_is_the_python_text(c, design, variant, step):
    p = ControllerParameters(design=design, disturbance_rejection=variant)
    message = message_buffer()
    written = c.step_warning(step, to_ctypes(p), message, MESSAGE_SIZE)
    expected = step_warning(step, p)
    assert (message.value.decode() if written else None) == expected


def test_step_warning_names_the_range_of_each_form(c):
    message = message_buffer()
    assert c.step_warning(5e-3, to_ctypes(ControllerParameters(design=1)), message, MESSAGE_SIZE) == 1
    assert message.value.decode().endswith("(sampled-data) was shown to hold: 0.0001 .. 0.002 s")
    assert c.step_warning(1e-3, to_ctypes(ControllerParameters(disturbance_rejection=2)), message, MESSAGE_SIZE)
    assert message.value.decode().endswith("(extended-state observer) was shown to hold: up to 0.0002 s")
    assert c.step_warning(1e-3, to_ctypes(ControllerParameters(design=1)), message, MESSAGE_SIZE) == 0


# ---- the force estimator of a told sensor -----------------------------------------------------

@settings(max_examples=examples(300), deadline=None)
@given(p=sampled_controllers())
def test_told_sensor_is_the_python_test(c, p):
    assert c.told_sensor(to_ctypes(p)) == int(told_sensor(p))


@settings(max_examples=examples(500), deadline=None)
@given(p=sampled_controllers(), step=st.one_of(steps, st.floats(1e-9, 1.0), st.sampled_from([0.0, -1e-3, 5e-324])))
def test_estimator_bandwidth_is_bit_identical(c, p, step):
    """omega_f for every step: the balance of noise and drift, its cap, the cap alone without noise; a zero or
    too short step fails as feedback_schedule does, a negative one as math.sqrt does."""
    value, message = D(), message_buffer()
    status = c.estimator_bandwidth(step, to_ctypes(p), ctypes.byref(value), message, MESSAGE_SIZE)
    check(status, message, call(estimator_bandwidth, step, p), [value.value])


@settings(max_examples=examples(200), deadline=None)
@given(p=sampled_controllers(), step=st.sampled_from([1e-4, 2e-4, 5e-4, 1e-3, 2e-3]))
def test_estimator_gains_are_bit_identical(c, p, step):
    bandwidth = estimator_bandwidth(step, p)
    out = D3()
    c.estimator_gains(step, bandwidth, out)
    assert_identical(out, estimator_gains(step, bandwidth))


@pytest.mark.parametrize("step", [1e-4, 2e-4, 5e-4, 1e-3, 2e-3])
@pytest.mark.parametrize("noise", [0.0, 0.1, 0.5, 2.0])
def test_estimator_gains_are_the_steady_state_kalman_gains(c, step, noise):
    """The iterated Riccati equation against scipy's discrete algebraic Riccati solution of the same model."""
    from scipy.linalg import solve_discrete_are

    p = ControllerParameters(design=1, sensor_noise=noise, measurement_delay=1)
    bandwidth = estimator_bandwidth(step, p)
    transition = np.array([[1.0, step, 0.0], [0.0, 1.0, step], [0.0, 0.0, 1.0]])
    reading = np.array([[1.0, 0.0, 0.0]])
    process = np.diag([0.0, 0.0, (bandwidth ** 3 * step) ** 2])
    prior = solve_discrete_are(transition.T, reading.T, process, np.eye(1))
    expected = (prior @ reading.T).ravel() / (prior[0, 0] + 1.0)
    out = D3()
    c.estimator_gains(step, bandwidth, out)
    assert list(out) == pytest.approx(expected, rel=1e-6)
    # the estimator's error poles: inside the unit circle, none slower than its bandwidth allows
    closed = (np.eye(3) - np.outer(expected, reading)) @ transition
    radii = np.abs(np.linalg.eigvals(closed))
    assert np.all(radii < 1.0)
    assert np.all(radii <= math.exp(-0.4 * bandwidth * step))


def test_estimator_bandwidth_falls_with_the_noise_and_is_capped(c):
    """omega_f = (6 D / (sigma sqrt h))^(2/7): a quarter-power-like fall with sigma, the cap 0.1/T without noise."""
    step = 1e-3
    values = [estimator_bandwidth(step, ControllerParameters(design=1, sensor_noise=s)) for s in (0.1, 0.5, 2.0)]
    assert values[0] > values[1] > values[2]
    assert values[1] / values[2] == pytest.approx(4.0 ** (2.0 / 7.0))
    assert estimator_bandwidth(step, ControllerParameters(design=1, measurement_delay=2)) == pytest.approx(100.0)
    assert estimator_bandwidth(step, ControllerParameters(design=1, sensor_noise=1e-9)) == pytest.approx(100.0)


@settings(max_examples=examples(300), deadline=None)
@given(p=sampled_controllers(), period=st.floats(1e-6, 1e-1), bandwidth=st.floats(0.0, 1e4))
def test_estimator_limited_gains_are_bit_identical(c, p, period, bandwidth):
    out = D4()
    c.estimator_limited_gains(period, bandwidth, to_ctypes(p), out)
    expected = estimator_limited_gains(period, bandwidth, p)
    assert_identical(out, expected)
    assert expected[3] == min(implicit_gains(period, p)[3], bandwidth)


@settings(max_examples=examples(300), deadline=None)
@given(data=st.data(), p=sampled_controllers(), reading=st.floats(-3e3, 3e3))
def test_estimate_is_bit_identical(c, data, p, reading):
    """The update with the reading at its instant and the prediction over the delay, on drawn states."""
    model = data.draw(sampled_states(p))
    state, filtered, force = to_native(model), D3(), D()
    c.sampled_hosmc_estimate(ctypes.byref(state), to_ctypes(p), reading, filtered, ctypes.byref(force))
    expected = model._estimate(reading)
    assert_identical((*filtered, force.value), (*expected[0], expected[1]))


def test_the_prediction_over_the_delay_is_the_slow_model():
    """With an exact slow model (no noise, a constant force-rate error) the estimate at the reading's instant
    and its prediction over d samples of inputs are the slow model's force then and now."""
    p = ControllerParameters(design=1, measurement_delay=3)
    model = SampledHOSMC(p)
    model.step, model.samples = 1e-3, 10
    model.estimator = estimator_gains(1e-3, estimator_bandwidth(1e-3, p))
    model.filtered, model.rates = (1000.0, 5.0, 0.0), (40.0, 30.0, 20.0, 10.0)
    # the reading is the force 3 samples ago: 1000 + h (10 + 5)
    estimate, now = model._estimate(1000.0 + 1e-3 * 15.0)
    assert estimate == pytest.approx((1000.015, 5.0, 0.0), abs=1e-12)
    assert now == pytest.approx(1000.015 + 1e-3 * (20.0 + 30.0 + 40.0 + 3 * 5.0), abs=1e-12)


# ---- SampledHOSMC on drawn states --------------------------------------------------------------

@settings(max_examples=examples(300), deadline=None)
@given(p=sampled_controllers())
def test_build_reset_and_state_estimate_are_the_python_constructors(c, p):
    """The state after SampledHOSMC(p) (gains, initial estimate of either observer) and its estimate."""
    state, message, x = SampledState(), message_buffer(), D3()
    assert c.sampled_hosmc_build(ctypes.byref(state), to_ctypes(p), message, MESSAGE_SIZE) == OK
    model = SampledHOSMC(p)
    assert_same_state(state, model)
    c.sampled_hosmc_state_estimate(ctypes.byref(state), to_ctypes(p), x)
    assert_identical(x, model.state_estimate())
    drawn = SampledHOSMC(p)
    drawn.samples, drawn.step, drawn.sums, drawn.limited = 7, 1e-3, (1.0, 2.0), 1
    drawn.estimator, drawn.filtered, drawn.force_estimate = (0.1, 2.0, 30.0), (1.0, 2.0, 3.0), 4.0
    drawn.rates = tuple(range(1, len(drawn.rates) + 1))
    dirty = to_native(drawn)
    c.sampled_hosmc_reset(ctypes.byref(dirty), to_ctypes(p))
    drawn.reset()
    assert_same_state(dirty, drawn)


@settings(max_examples=examples(300), deadline=None)
@given(data=st.data(), p=sampled_controllers(), reference=sampled_references, seen=st.sampled_from([0, 1]))
def test_reference_is_bit_identical(c, data, p, reference, seen):
    """The reference and its derivatives for each reference_derivatives mode (inputs, backward differences,
    zero before four samples or before the first step)."""
    model = data.draw(sampled_states(p))
    state, out, message = to_native(model), D4(), message_buffer()
    status = c.sampled_hosmc_reference(ctypes.byref(state), to_ctypes(p), D4(*reference), seen, out, message,
                                       MESSAGE_SIZE)
    check(status, message, call(model._reference, reference, seen), out)


@settings(max_examples=examples(300), deadline=None)
@given(data=st.data(), p=sampled_controllers(), error=st.floats(-1e3, 1e3))
def test_feedback_is_bit_identical(c, data, p, error):
    """(v_j, sums, lambda^2 s_j) of the implicit law, the anti-windup of each limit flag, with the sign term
    or without; ChamberVolumeError where the reference model leaves the force interval."""
    model = data.draw(sampled_states(p))
    assume(model.step > 0.0)
    force = data.draw(forces(p.nominal))
    state, v, sums, s, message = to_native(model), D(), (D * 2)(), D(), message_buffer()
    status = c.sampled_hosmc_feedback(ctypes.byref(state), to_ctypes(p), error, force, ctypes.byref(v), sums,
                                      ctypes.byref(s), message, MESSAGE_SIZE)
    expected = call(model._feedback, error, force)
    check(status, message, expected)
    if status == OK:
        assert_identical((v.value, *sums, s.value), (expected[1][0], *expected[1][1], expected[1][2]))


@settings(max_examples=examples(500), deadline=None)
@given(data=st.data(), p=sampled_controllers(), reference=sampled_references)
def test_sample_is_bit_identical_and_a_failure_changes_nothing(c, data, p, reference):
    """sample() on drawn states: the voltage and the whole state after it as in Python; where it fails
    (the reference model or a measured force outside the force interval, a vanished divisor) the same
    message, and neither controller has changed."""
    model = data.draw(sampled_states(p))
    measured = data.draw(forces(p.nominal))
    state, v_in, message = to_native(model), D(), message_buffer()
    before = python_state(model)
    status = c.sampled_hosmc_sample(ctypes.byref(state), to_ctypes(p), measured, D4(*reference), ctypes.byref(v_in),
                                    message, MESSAGE_SIZE)
    expected = call(model.sample, measured, reference)
    check(status, message, expected, [v_in.value])
    assert_same_state(state, model)
    if status != OK:
        assert python_state(model) == before


@settings(max_examples=examples(300), deadline=None)
@given(data=st.data(), p=sampled_controllers(max_step=st.floats(1e-5, 1e-3)), step=steps)
def test_advance_is_bit_identical_and_a_failure_changes_nothing(c, data, p, step):
    """advance() over steps of 1e-5 .. 5e-3 s (with RK4 sub-steps where h > max_step); the first advance
    fixes the step. An observer driven out of the force interval fails as in Python, state unchanged."""
    model = data.draw(sampled_states(p))
    model.measurement = data.draw(st.one_of(st.just(model.measurement), forces(p.nominal)))
    state, message = to_native(model), message_buffer()
    before = python_state(model)
    status = c.sampled_hosmc_advance(ctypes.byref(state), to_ctypes(p), step, message, MESSAGE_SIZE)
    check(status, message, call(model.advance, step))
    assert_same_state(state, model)
    if status != OK:
        assert python_state(model) == before


def test_too_many_sub_steps_is_the_python_value_error_and_changes_nothing(c):
    p = ControllerParameters(design=1, max_step=1e-8)
    model = SampledHOSMC(p)
    model.sample(1000.0, (1200.0, 400.0, 0.0, 0.0))
    state, message = to_native(model), message_buffer()
    before = python_state(model)
    status = c.sampled_hosmc_advance(ctypes.byref(state), to_ctypes(p), 2e-3, message, MESSAGE_SIZE)
    with pytest.raises(ValueError) as raised:
        model.advance(2e-3)
    assert status == ERROR
    assert message.value.decode() == str(raised.value)
    assert "communication step size = 0.002 is invalid with max_step = 1e-08" in str(raised.value)
    assert python_state(model) == before
    assert_same_state(state, model)


@pytest.mark.parametrize("where", ["first sample", "feedback"])
def test_a_chamber_volume_failure_in_sample_is_the_python_message_and_changes_nothing(c, where):
    """A measured force beyond the cylinder's end: at the first sample the reference model starts there
    (the feedforward fails); later the reference model's own value fails in the feedback's slow gain.
    The derivative inputs are non-zero, so the failed sample must not have recorded them either."""
    p = ControllerParameters(design=1)
    model = SampledHOSMC(p)
    beyond = 2.0 * p.nominal.force_limits[1]
    reference = (1200.0, 400.0, -800.0, 1600.0)
    if where == "feedback":
        model.sample(1000.0, (1200.0, 0.0, 0.0, 0.0))
        model.advance(1e-3)
        model.deviation = (beyond, 0.0, 0.0)  # the reference model beyond the end (a drawn state)
    state, v_in, message = to_native(model), D(), message_buffer()
    before = python_state(model)
    status = c.sampled_hosmc_sample(ctypes.byref(state), to_ctypes(p), beyond if where == "first sample" else 1000.0,
                                    D4(*reference), ctypes.byref(v_in), message, MESSAGE_SIZE)
    with pytest.raises(ChamberVolumeError) as raised:
        model.sample(beyond if where == "first sample" else 1000.0, reference)
    assert status == DISCARD
    assert message.value.decode() == failure_message(raised.value)
    assert message.value.decode().startswith("ChamberVolumeError: ")
    assert python_state(model) == before and model.derivatives_seen == 0
    assert_same_state(state, model)


# ---- the FMU part in closed loop: HOSMCController_initialize/_step with design = 1 ----------------

def run_loop(c, params: ControllerParameters, step: float, steps: int, offset=1200.0, amplitude=200.0, omega=2.0,
             derivatives=True, plant_actuator=None, noise=0.0, delay=0):
    """The C FMU part and the Python model of the adapter (controller_model) in closed loop with the paper's
    plant, as SampledController drives them: every output and the whole controller state compared after
    initialization and after every step. ``derivatives`` False leaves dF_ref .. d3F_ref unconnected (zero).

    ``noise`` [N] and ``delay`` [samples]: the reading is the plant's force ``delay`` samples ago plus seeded
    Gaussian noise of that standard deviation.

    Returns the number of steps completed (a numerical failure ends the run, in both alike, with the same
    message and state) and the Python model.
    """
    plant = Plant(PlantParameters(actuator=plant_actuator or ActuatorParameters()))
    instance = ControllerInstance()
    instance.params = to_ctypes(params)
    message = message_buffer()
    model = controller_model(params)
    assert isinstance(model, SampledHOSMC)

    readings = (noise * np.random.default_rng(7).standard_normal(steps + 1)).tolist()
    forces = [plant.outputs()["F"]] * (delay + 1)

    def inputs(k):
        reference = sine_reference(k * step, offset, amplitude, omega)
        forces[:] = [plant.outputs()["F"], *forces[:-1]]
        values = (forces[-1] + readings[k], *(reference if derivatives else (reference[0], 0.0, 0.0, 0.0)))
        for name, value in zip(("F_meas", "F_ref", "dF_ref", "d2F_ref", "d3F_ref"), values):
            setattr(instance.io, name, value)
        return values

    def publish(values):  # SampledController._publish with HOSMCController's _diagnostics
        v_in = model.sample(values[0], values[1:])
        return (v_in, *model.state_estimate(), model.s)

    def compare(status, expected):
        assert status == expected[0]
        if status != OK:
            assert message.value.decode() == expected[1]
        else:
            assert_identical([getattr(instance.io, name) for name in OUTPUTS], expected[1])
        assert_same_state(instance.sampled, model)

    values = inputs(0)
    expected = call(publish, values)
    compare(c.HOSMCController_initialize(fmu(instance), 0.0, message, MESSAGE_SIZE), expected)
    if expected[0] != OK:
        return 0, model
    assert_identical(instance.controller.estimate, (0.0, 0.0, 0.0))  # design 0's member is left alone
    for k in range(steps):
        try:
            plant.advance(step, instance.io.Vin)
        except ChamberVolumeError:  # a drawn set drove the plant to a cylinder end
            return k, model
        values = inputs(k + 1)
        snapshot = dict(model.__dict__)  # the adapter's undo (SampledController.step)

        def advance_and_publish():
            model.advance(step)
            return publish(values)

        expected = call(advance_and_publish)
        status = c.HOSMCController_step(fmu(instance), k * step, step, message, MESSAGE_SIZE)
        if expected[0] != OK:
            assert status == expected[0] and message.value.decode() == expected[1], f"step {k}"
            model.__dict__.update(snapshot)  # the harness restores the C instance too: not compared here
            return k, model
        compare(status, expected)
    return steps, model


OPTIONS = [dict(reference_derivatives=r, saturate_output=sat, valve_bandwidth=w, implicit_switching_gain=rho,
                observer=o)
           for r in (0, 1, 2) for sat in (False, True) for w in (0.0, 600.0) for rho, o in ((0.0, 0), (50.0, 1))]


def _option_id(o):
    return "rd{reference_derivatives}-sat{saturate_output:d}-w{valve_bandwidth:g}-rho{implicit_switching_gain:g}" \
           "-obs{observer}".format(**o)


@pytest.mark.parametrize("options", OPTIONS, ids=_option_id)
@pytest.mark.parametrize("step", [1e-3, 2e-4], ids=["h=1ms", "h=0.2ms"])
def test_the_fmu_part_runs_bit_identical_in_closed_loop(c, options, step):
    """2000 steps of the C FMU part and the Python SampledHOSMC around the paper's plant, every option, with
    and without RK4 sub-steps (max_step = 1e-4 s): exact. Vmax = 3 V puts the start at the limit
    (anti-windup); reference_derivatives 0 runs with the derivative inputs unconnected for the first half
    (backward differences), then connected."""
    params = ControllerParameters(design=1, Vmax=3.0, xhat1_0=1000.0, xhat3_0=1010.0, **options)
    steps = sized(2000, 4000)
    completed, model = run_loop(c, params, step, steps, derivatives=options["reference_derivatives"] != 2)
    assert completed == steps
    assert model.samples == steps + 1 and model.step == step
    if options["reference_derivatives"] != 2:
        assert model.derivatives_seen == 1


SENSORS = [dict(sensor_noise=0.5), dict(measurement_delay=2), dict(sensor_noise=0.6, measurement_delay=1),
           dict(sensor_noise=2.0, measurement_delay=16, disturbance_drift=5e3)]


@pytest.mark.parametrize("options", OPTIONS[::5], ids=_option_id)
@pytest.mark.parametrize("sensor", SENSORS, ids=lambda s: "-".join(f"{k}{v:g}" for k, v in s.items()))
@pytest.mark.parametrize("step", [1e-3, 2e-4], ids=["h=1ms", "h=0.2ms"])
def test_the_fmu_part_with_a_told_sensor_runs_bit_identical_in_closed_loop(c, options, sensor, step):
    """2000 steps with a noisy, delayed reading, the design told it: exact, the estimator's state included."""
    params = ControllerParameters(design=1, Vmax=3.0, xhat1_0=1000.0, xhat3_0=1010.0, **options, **sensor)
    steps = sized(2000, 4000)
    completed, model = run_loop(c, params, step, steps, derivatives=options["reference_derivatives"] != 2,
                                noise=sensor.get("sensor_noise", 0.0), delay=sensor.get("measurement_delay", 0))
    assert completed == steps
    assert model.estimator[0] > 0.0 and len(model.rates) == params.measurement_delay + 1


def test_reference_derivatives_auto_switches_to_the_inputs_when_they_appear(c):
    """reference_derivatives = 0: backward differences while the derivative inputs are zero (a host that
    connects F_ref only), the inputs from the first sample where one is non-zero; both in C and Python."""
    params = ControllerParameters(design=1)
    half = sized(500, 1000)
    completed, model = run_loop(c, params, 1e-3, half, derivatives=False)
    assert completed == half and model.derivatives_seen == 0
    completed, model = run_loop(c, params, 1e-3, half, derivatives=True)
    assert completed == half and model.derivatives_seen == 1


def test_the_fmu_part_tracks_the_reference_at_a_millisecond(c):
    """Not only identical: the design does its job at h = 1 ms on the paper's plant (fig3's sine), the step
    where the paper's law diverges."""
    params = ControllerParameters(design=1)
    step, steps = 1e-3, 3000
    completed, model = run_loop(c, params, step, steps)
    assert completed == steps
    # the last sample's measured force against the reference sampled with it
    assert abs(model.measurement - model.history[0]) < 1.0, (model.measurement, model.history[0])


@settings(max_examples=examples(30), deadline=None)
@given(params=sampled_controllers(max_step=st.floats(2e-5, 2e-4), x0=st.floats(0.0, 2.5e3),
                                  valve=st.one_of(st.just(0.0), st.floats(100.0, 5e3))),
       step=steps, offset=st.floats(0.0, 3000.0), amplitude=st.floats(0.0, 500.0), omega=st.floats(0.0, 20.0),
       derivatives=st.booleans())
def test_the_fmu_part_runs_bit_identical_on_drawn_parameters(c, params, step, offset, amplitude, omega, derivatives):
    """200 steps in closed loop on drawn parameter sets and steps of 1e-5 .. 5e-3 s: exact (a drawn set may
    fail numerically: then both fail at the same step with the same message)."""
    run_loop(c, params, step, 200, offset, amplitude, omega, derivatives)


def test_the_fmu_part_of_design_0_is_unchanged_by_the_sampled_member(c):
    """design = 0 still runs HOSMC in `controller` and leaves `sampled` as it was (zero)."""
    instance = ControllerInstance()
    instance.params = to_ctypes(ControllerParameters(xhat1_0=1000.0))
    instance.io.F_meas, instance.io.F_ref = 1000.0, 1200.0
    message = message_buffer()
    assert c.HOSMCController_initialize(fmu(instance), 0.0, message, MESSAGE_SIZE) == OK
    assert c.HOSMCController_step(fmu(instance), 0.0, 1e-4, message, MESSAGE_SIZE) == OK
    assert instance.controller.last_step == 1e-4 and instance.controller.estimate[0] != 0.0
    assert native_state(instance.sampled) == native_state(SampledState())


# ---- the built FMUs: pythonfmu, native FMI 2.0, native FMI 3.0 with design = 1 ------------------

class EditionLoop:
    """One built HOSMCController FMU through fmpy (FMU2Slave or FMU3Slave), parameters set by type."""

    def __init__(self, path, version: int, parameters: dict, inputs: dict):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        from ehsfmu.cosim.instances import shared_callbacks

        description = read_model_description(str(path))
        self.variables = {v.name: v for v in description.modelVariables}
        self.version = version
        self.unzipped = extract(str(path))
        common = dict(guid=description.guid, unzipDirectory=self.unzipped,
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName=f"sampled{version}")
        if version == 2:
            self.fmu = FMU2Slave(**common)
            self.fmu.instantiate(callbacks=shared_callbacks())
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu = FMU3Slave(**common)
            self.fmu.instantiate()
            self.fmu.enterInitializationMode(startTime=0.0)
        for name, value in {**parameters, **inputs}.items():
            self.set(name, value)
        self.fmu.exitInitializationMode()

    def set(self, name, value):
        variable = self.variables[name]
        kind = variable.type
        if self.version == 2:
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean}[kind]
        else:
            setter = {"Float64": self.fmu.setFloat64, "Int32": self.fmu.setInt32, "Boolean": self.fmu.setBoolean}[kind]
        setter([variable.valueReference], [value])

    def outputs(self):
        refs = [self.variables[name].valueReference for name in OUTPUTS]
        return list(self.fmu.getReal(refs) if self.version == 2 else self.fmu.getFloat64(refs))

    def step(self, t, h):
        self.fmu.doStep(t, h)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


EDITIONS = (("pythonfmu", 2), ("native", 2), ("fmi3", 3))


@pytest.mark.fmu
@pytest.mark.skipif(find_compiler() is None, reason="no C compiler: no native edition")
@pytest.mark.parametrize("parameters,step", [
    ({"design": 1}, 1e-3),
    ({"design": 1, "reference_derivatives": 2, "saturate_output": True, "Vmax": 3.0, "valve_bandwidth": 600.0,
      "implicit_switching_gain": 50.0, "observer": 1}, 2e-3),
    ({"design": 1, "reference_derivatives": 0, "max_step": 5e-5}, 2.5e-4),
], ids=["defaults-1ms", "options-2ms", "auto-substeps-0.25ms"])
def test_the_built_fmus_with_design_1_are_bit_identical_in_every_edition(built, parameters, step):
    """300 steps of each edition's HOSMCController.fmu with design = 1 through fmpy, each in closed loop with
    its own copy of the paper's plant (so a difference anywhere would show in every later step): Vin,
    xhat1..3 and s equal bit for bit in the pythonfmu, native FMI 2.0 and native FMI 3.0 builds."""
    derivatives = parameters.get("reference_derivatives", 0) != 2
    traces = []
    for edition, version in EDITIONS:
        path = built / "fmus" / EDITION_FOLDERS[edition] / "HOSMCController.fmu"
        plant = Plant(PlantParameters())

        def inputs(k):
            reference = sine_reference(k * step, 1200.0, 200.0, 2.0)
            derivative = reference[1:] if derivatives else (0.0, 0.0, 0.0)
            return dict(F_meas=plant.outputs()["F"], F_ref=reference[0], dF_ref=derivative[0],
                        d2F_ref=derivative[1], d3F_ref=derivative[2])

        fmu = EditionLoop(path, version, parameters, inputs(0))
        rows = [fmu.outputs()]
        for k in range(300):
            plant.advance(step, rows[-1][0])
            for name, value in inputs(k + 1).items():
                fmu.set(name, value)
            fmu.step(k * step, step)
            rows.append(fmu.outputs())
        fmu.close()
        traces.append(np.array(rows))
    pythonfmu, native, fmi3 = traces
    assert np.all(np.isfinite(pythonfmu))
    assert np.array_equal(native.view(np.uint64), pythonfmu.view(np.uint64))
    assert np.array_equal(fmi3.view(np.uint64), pythonfmu.view(np.uint64))
    assert np.ptp(pythonfmu[:, 0]) > 0.1  # the voltage moved: something was compared


# ---- the continuous closed loop has no design 1 -----------------------------------------------

def test_the_python_continuous_loop_refuses_design_1():
    from ehsfmu.studies.continuous import NO_CONTINUOUS_FORM, closed_loop_rhs, simulate_closed_loop
    from ehsfmu.models.parameters import ReferenceParameters

    with pytest.raises(ValueError, match="no continuous-time form") as raised:
        simulate_closed_loop(controller=ControllerParameters(design=1), stop_time=0.01)
    assert str(raised.value) == NO_CONTINUOUS_FORM
    with pytest.raises(ValueError, match="no continuous-time form"):
        closed_loop_rhs(PlantParameters(), ControllerParameters(design=1), ReferenceParameters())
    closed_loop_rhs(PlantParameters(), ControllerParameters(), ReferenceParameters())  # design 0 runs


def test_the_compiled_continuous_loop_leaves_design_1_to_the_reference_which_refuses_it():
    """compiled_supports is False for design 1: the compiled solve refuses it before any C runs, and the
    solve that picks one (solve_closed_loop) passes it to the reference, whose ValueError says why."""
    from ehsfmu.studies.continuous import NO_CONTINUOUS_FORM
    from ehsfmu.studies.continuous_compiled import compiled_closed_loop, compiled_supports, solve_closed_loop

    assert not compiled_supports(PlantParameters(), ControllerParameters(design=1))
    assert compiled_supports(PlantParameters(), ControllerParameters())
    with pytest.raises(ValueError, match="no compiled form"):
        compiled_closed_loop(controller=ControllerParameters(design=1), stop_time=0.01)
    with pytest.raises(ValueError) as raised:
        solve_closed_loop(controller=ControllerParameters(design=1), stop_time=0.01)
    assert NO_CONTINUOUS_FORM in str(raised.value)
