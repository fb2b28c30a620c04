"""Tier 1: the C observers (observers.c) and sliding-mode controller (control.c) against their Python twins.

Every comparison here is exact (bit for bit, NaN equal to NaN): the C files compute what
ehsfmu.models.observers and ehsfmu.models.control compute, operation by operation, with
the same libm pow, and the Python Lyapunov solve gives exactly the [3, 3, 1] the C file
uses. The multi-step runs drive the C FMU part (HOSMCController_initialize/_step on a
ctypes mirror of HOSMCControllerInstance) and the Python HOSMC exactly as
ehsfmu.fmi.adapter.SampledController drives it, and compare every output and the whole
controller state after every step.
"""
from __future__ import annotations

import ctypes
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehsfmu.models.interfaces import failure_message
from ehsfmu.fmi.native_edition import to_ctypes
from ehsfmu.models.control import (HOSMC, _law, estimate_in_x, predict_reference, sliding_mode_control,
                                   sliding_mode_control_q, switching_term, valve_voltage)
from ehsfmu.models.observers import (chain_observer_gains, high_gain_observer_gains, high_gain_observer_rhs,
                                     pio_gains, pio_rhs, uncertain_observer_rhs)
from ehsfmu.models.parameters import ControllerParameters
from ehsfmu.models.reference import sine_reference
from native_hosmc import (D, D3, D4, FMU_PROTOTYPES, MESSAGE_SIZE, P_A, P_C, P_D, SIZE, STATUS,
                          HOSMCControllerInstance, actuators, assert_identical, bind, message_buffer, python_call,
                          resolved_controller)
from sizes import examples



class PioGains(ctypes.Structure):
    _fields_ = [("proportional", D3), ("integral", D3)]


@pytest.fixture(scope="module")
def c(native_models):
    """The library with the prototypes of observers.h and control.h."""
    status = STATUS
    return bind(native_models, {**FMU_PROTOTYPES,
        "high_gain_observer_gains": (None, [D, P_A, P_D]),
        "high_gain_observer_rhs": (status, [P_D, D, D, P_A, P_D, P_D, ctypes.c_char_p, SIZE]),
        "chain_observer_gains": (None, [D, P_D]),
        "uncertain_observer_rhs": (status, [P_D, D, D, P_A, P_D, P_D, ctypes.c_char_p, SIZE]),
        "pio_gains": (None, [P_D, P_D, D, P_A, ctypes.POINTER(PioGains)]),
        "pio_rhs": (status, [P_D, D, D, P_A, ctypes.POINTER(PioGains), P_D, ctypes.c_char_p, SIZE]),
        "switching_term": (D, [D, P_C]),
        "sliding_mode_law": (status, [D, D, D, P_D, P_C, P_D, P_D, ctypes.c_char_p, SIZE]),
        "sliding_mode_control": (status, [P_D, P_D, P_C, P_D, P_D, ctypes.c_char_p, SIZE]),
        "sliding_mode_control_q": (status, [P_D, P_D, P_C, P_D, P_D, ctypes.c_char_p, SIZE]),
        "predict_reference": (None, [P_D, D, P_D]),
        "valve_voltage": (D, [D, D, P_C]),
        "estimate_in_x": (None, [P_D, P_C, P_D]),
    })


# ---- strategies: valid parameter sets, estimates, references -------------------------------

def controllers(eps=st.floats(1e-4, 1.0), max_step=st.floats(1e-6, 1e-2), x0=st.floats(-5e3, 5e3)):
    """Parameter sets of the paper's law: design 0 (the FMU part below drives HOSMC; design 1, SampledHOSMC,
    is tests/test_native_sampled.py's), disturbance_rejection 0 (tests/test_robust_native.py's variants)."""
    return st.builds(
        resolved_controller, nominal=actuators, observer=st.sampled_from([0, 1]), eps=eps,
        a=st.floats(0.1, 100.0), Gamma=st.floats(0.0, 1e4), switching=st.sampled_from([0, 1, 2]),
        switching_gain=st.floats(0.0, 1e7), boundary_layer=st.floats(1e-2, 1e4), saturate_output=st.booleans(),
        Vmax=st.floats(0.1, 20.0), sampling_compensation=st.booleans(), xhat1_0=x0,
        xhat2_0=st.floats(-1e4, 1e4), xhat3_0=x0, max_step=max_step, disturbance_rejection=st.just(0),
        design=st.just(0))


@st.composite
def estimates(draw, actuator):
    """(x1, x2, x3) with x1 mostly inside the open force interval of `actuator`, sometimes outside."""
    low, high = actuator.force_limits
    x1 = draw(st.one_of(st.floats(0.999 * low, 0.999 * high),
                        st.floats(-5.0 * high, 5.0 * high), st.sampled_from([low, high])))
    return (x1, draw(st.floats(-1e5, 1e5)), draw(st.floats(-3e4, 3e4)))


references = st.tuples(st.floats(-3e3, 3e3), st.floats(-1e4, 1e4), st.floats(-1e5, 1e5), st.floats(-1e6, 1e6))
finite = st.floats(-1e6, 1e6)
anything = st.floats(allow_nan=True, allow_infinity=True)


# ---- observers.c ---------------------------------------------------------------------------

@settings(max_examples=examples(300), deadline=None)
@given(eps=st.floats(1e-6, 10.0), actuator=actuators)
def test_observer_gains_are_bit_identical(c, eps, actuator):
    """theta of eq. (8) and theta_q of (34): exact ([3, 3, 1] is what numpy's solve gives)."""
    theta = D3()
    c.high_gain_observer_gains(eps, to_ctypes(actuator), theta)
    assert_identical(theta, high_gain_observer_gains(eps, actuator))
    c.chain_observer_gains(eps, theta)
    assert_identical(theta, chain_observer_gains(eps))


@pytest.mark.parametrize("uncertain", [False, True], ids=["eq8", "eq34"])
@settings(max_examples=examples(300), deadline=None)
@given(data=st.data(), actuator=actuators, eps=st.floats(1e-4, 1.0), y=finite, u=st.floats(-50.0, 50.0))
def test_observer_rhs_is_bit_identical(c, uncertain, data, actuator, eps, y, u):
    """Right-hand sides (8) and (34), exact; outside the force interval the same ChamberVolumeError text."""
    xhat = data.draw(estimates(actuator))
    if uncertain:
        gains, native, python = chain_observer_gains(eps), c.uncertain_observer_rhs, uncertain_observer_rhs
    else:
        gains, native, python = high_gain_observer_gains(eps, actuator), c.high_gain_observer_rhs, \
            high_gain_observer_rhs
    out, message = D3(), message_buffer()
    status = native(D3(*xhat), y, u, to_ctypes(actuator), D3(*gains), out, message, MESSAGE_SIZE)
    expected_status, expected = python_call(python, 0.0, xhat, y, u, actuator, gains)
    assert status == expected_status
    if status == 0:
        assert_identical(out, expected)
    else:
        assert message.value.decode() == expected


@settings(max_examples=examples(300), deadline=None)
@given(data=st.data(), actuator=actuators, time_unit=st.floats(1e-5, 1.0),
       proportional=st.tuples(*[st.floats(0.0, 10.0)] * 3), integral=st.tuples(*[st.floats(0.0, 1e5)] * 3),
       sigma=st.floats(-10.0, 10.0), y=finite, u=st.floats(-50.0, 50.0))
def test_pio_gains_and_rhs_are_bit_identical(c, data, actuator, time_unit, proportional, integral, sigma, y, u):
    """PIO gains (ell, iota) and right-hand side, exact."""
    gains = PioGains()
    c.pio_gains(D3(*proportional), D3(*integral), time_unit, to_ctypes(actuator), gains)
    expected_gains = pio_gains(proportional, integral, time_unit, actuator)
    assert_identical((*gains.proportional, *gains.integral), (*expected_gains[0], *expected_gains[1]))
    state = (*data.draw(estimates(actuator)), sigma)
    out, message = D4(), message_buffer()
    status = c.pio_rhs(D4(*state), y, u, to_ctypes(actuator), gains, out, message, MESSAGE_SIZE)
    expected_status, expected = python_call(pio_rhs, 0.0, state, y, u, actuator, expected_gains)
    assert status == expected_status
    if status == 0:
        assert_identical(out, expected)
    else:
        assert message.value.decode() == expected


# ---- control.c: the law and its pieces -----------------------------------------------------

@settings(max_examples=examples(500), deadline=None)
@given(p=controllers(), s=st.one_of(anything, st.sampled_from([0.0, -0.0, 1e-300, -1e-300])))
def test_switching_term_is_bit_identical(c, p, s):
    """w(s) of every switching law (linear, sign, saturation), exact, NaN and infinities included."""
    boundary = (p.boundary_layer, -p.boundary_layer, 0.5 * p.boundary_layer)
    for value in (s, *boundary):
        assert_identical([c.switching_term(value, to_ctypes(p))], [switching_term(value, p)])


@pytest.mark.parametrize("law", ["law", "x", "q"])
@settings(max_examples=examples(300), deadline=None)
@given(data=st.data(), p=controllers(), reference=references)
def test_laws_are_bit_identical(c, law, data, p, reference):
    """Law (22) on z (_law), on xhat (sliding_mode_control) and (37) on qhat, with every switching law: exact."""
    estimate = data.draw(estimates(p.nominal))
    u, s, message = D(), D(), message_buffer()
    ref, cp = D4(*reference), to_ctypes(p)
    if law == "law":
        status = c.sliding_mode_law(*estimate, ref, cp, ctypes.byref(u), ctypes.byref(s), message, MESSAGE_SIZE)
        expected_status, expected = python_call(_law, *estimate, reference, p)
    elif law == "x":
        status = c.sliding_mode_control(D3(*estimate), ref, cp, ctypes.byref(u), ctypes.byref(s), message,
                                        MESSAGE_SIZE)
        expected_status, expected = python_call(sliding_mode_control, estimate, reference, p)
    else:
        status = c.sliding_mode_control_q(D3(*estimate), ref, cp, ctypes.byref(u), ctypes.byref(s), message,
                                          MESSAGE_SIZE)
        expected_status, expected = python_call(sliding_mode_control_q, estimate, reference, p)
    assert status == expected_status
    if status == 0:
        assert_identical((u.value, s.value), expected)
    else:
        assert message.value.decode() == expected


@settings(max_examples=examples(300), deadline=None)
@given(reference=references, dt=st.one_of(st.floats(0.0, 1e-2), st.floats(0.0, 10.0)))
def test_predict_reference_is_bit_identical(c, reference, dt):
    out = D4()
    c.predict_reference(D4(*reference), dt, out)
    assert_identical(out, predict_reference(reference, dt))


@settings(max_examples=examples(500), deadline=None)
@given(p=controllers(), u=st.one_of(st.floats(-1e3, 1e3), anything),
       rate=st.one_of(st.floats(-1e4, 1e4), st.sampled_from([0.0, -0.0, -1e-300])))
def test_valve_voltage_is_bit_identical(c, p, u, rate):
    """Vin by the sign of the rate (u/gamma when retracting), clipped or not: exact."""
    for value in (u, p.Vmax, -p.Vmax, 1.5 * p.Vmax, -1.5 * p.Vmax):
        assert_identical([c.valve_voltage(value, rate, to_ctypes(p))], [valve_voltage(value, rate, p)])


@settings(max_examples=examples(300), deadline=None)
@given(p=controllers(), estimate=st.tuples(finite, finite, finite))
def test_estimate_in_x_is_bit_identical(c, p, estimate):
    out = D3()
    c.estimate_in_x(D3(*estimate), to_ctypes(p), out)
    assert_identical(out, estimate_in_x(estimate, p))


# ---- control.c: the FMU part against HOSMC driven as SampledController drives it -----------

def controller_state(model: HOSMC):
    return (*model.estimate, *model.gains, model.v_in, model.s, model.u_applied, model.last_step, model.measurement)


def native_state(instance: HOSMCControllerInstance):
    k = instance.controller
    sampled = instance.sampled  # design 0 leaves design 1's member as the harness zeroed it
    assert not any(bytes(sampled)), "design 0 wrote into the SampledHOSMC member"
    return (*k.estimate, *k.gains, k.v_in, k.s, k.u_applied, k.last_step, k.measurement)


def run_both(c, params: ControllerParameters, step: float, steps: int, inputs):
    """Initialize and step the C FMU part and the Python HOSMC side by side, comparing after each call.

    ``inputs(k)`` gives (F_meas, F_ref, dF_ref, d2F_ref, d3F_ref) for the k-th sampling instant.
    Returns the number of completed steps (a numerical failure ends the run, in both alike), the
    controller state before the last step and after it.
    """
    instance = HOSMCControllerInstance()
    instance.params = to_ctypes(params)
    message = message_buffer()

    def set_inputs(k):
        values = inputs(k)
        for name, value in zip(("F_meas", "F_ref", "dF_ref", "d2F_ref", "d3F_ref"), values):
            setattr(instance.io, name, value)
        return values

    def publish(model, values):  # SampledController._publish with HOSMCController's diagnostics
        vin = model.sample(values[0], values[1:])
        return (vin, *model.state_estimate(), model.s)

    model = None
    values = set_inputs(0)
    try:
        model = HOSMC(params)
        expected = (0, publish(model, values))
    except ArithmeticError as error:
        expected = (1, failure_message(error))
    status = c.HOSMCController_initialize(ctypes.byref(instance), 0.0, message, MESSAGE_SIZE)
    assert status == expected[0]
    if status != 0:
        assert message.value.decode() == expected[1]
        return 0, None, None
    io = instance.io
    assert_identical((io.Vin, io.xhat1, io.xhat2, io.xhat3, io.s), expected[1])
    assert_identical(native_state(instance), controller_state(model))
    for k in range(steps):
        values = set_inputs(k + 1)
        before = native_state(instance)
        try:
            model.advance(step)
            expected = (0, publish(model, values))
        except ArithmeticError as error:
            expected = (1, failure_message(error))
        status = c.HOSMCController_step(ctypes.byref(instance), k * step, step, message, MESSAGE_SIZE)
        assert status == expected[0], f"step {k}"
        if status != 0:  # the same message, and the same partial state (the harness restores it)
            assert message.value.decode() == expected[1]
            assert_identical(native_state(instance), controller_state(model))
            return k, before, native_state(instance)
        assert_identical((io.Vin, io.xhat1, io.xhat2, io.xhat3, io.s), expected[1])
        assert_identical(native_state(instance), controller_state(model))
    return steps, before, native_state(instance)


def synthetic_inputs(offset, amplitude, omega, step, lag=0.05, ripple=20.0):
    """The sine reference and a measured force that lags it, with a ripple."""
    def inputs(k):
        t = k * step
        reference = sine_reference(t, offset, amplitude, omega)
        measured = offset + amplitude * math.sin(omega * (t - lag)) + ripple * math.sin(97.0 * t)
        return (measured, *reference)
    return inputs


OPTIONS = [dict(observer=o, switching=w, saturate_output=sat, sampling_compensation=comp)
           for o in (0, 1) for w in (0, 1, 2) for sat in (False, True) for comp in (False, True)]


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: "obs{observer}-sw{switching}-sat{saturate_output:d}"
                                                           "-comp{sampling_compensation:d}".format(**o))
@pytest.mark.parametrize("step,max_step", [(1e-4, 1e-4), (1e-3, 1e-4), (2.5e-4, 1e-4)],
                         ids=["h=max", "h=10max", "h=2.5max"])
def test_hosmc_fmu_runs_bit_identical_with_every_option(c, options, step, max_step):
    """200 steps of the C FMU part and the Python HOSMC, every option, with and without sub-steps: exact."""
    params = ControllerParameters(Vmax=2.0, xhat1_0=1000.0, xhat2_0=50.0, xhat3_0=1010.0, max_step=max_step,
                                  **options)
    assert run_both(c, params, step, 200, synthetic_inputs(1200.0, 200.0, 2.0, step))[0] == 200


@settings(max_examples=examples(40), deadline=None)
@given(params=controllers(eps=st.floats(5e-3, 5e-2), max_step=st.floats(2e-5, 2e-4), x0=st.floats(-2e3, 4e3)),
       step=st.floats(5e-5, 1e-3), offset=st.floats(0.0, 3000.0), amplitude=st.floats(0.0, 500.0),
       omega=st.floats(0.0, 20.0))
def test_hosmc_fmu_runs_bit_identical_on_drawn_parameters(c, params, step, offset, amplitude, omega):
    """200 steps on drawn parameter sets and step sizes (also above max_step: sub-steps): exact."""
    run_both(c, params, step, 200, synthetic_inputs(offset, amplitude, omega, step))


@pytest.mark.parametrize("changes, text", [
    (dict(eps=1e-300), "eps = 1e-300 is invalid: allowed range eps >= max_step = 0.0001 s (the observer's RK4 "
                       "sub-step must resolve its poles; lower max_step for a smaller eps)"),
    (dict(eps=5e-5, design=1), "eps = 5e-05 is invalid: allowed range eps >= max_step = 0.0001 s (the observer's "
                               "RK4 sub-step must resolve its poles; lower max_step for a smaller eps)"),
    (dict(eps=1e-3, max_step=2e-3), "eps = 0.001 is invalid: allowed range eps >= max_step = 0.002 s (the "
                                    "observer's RK4 sub-step must resolve its poles; lower max_step for a smaller "
                                    "eps)"),
    (dict(disturbance_rejection=2, eso_pole=1e300), "eso_pole = 1e+300 is invalid: allowed range eso_pole <= "
                                                    "1/max_step = 10000 1/s (the observer's RK4 sub-step must "
                                                    "resolve its poles; lower max_step for a faster pole)"),
])
def test_hosmc_cross_checks_are_the_python_messages(c, changes, text):
    """ControllerParameters' cross checks (eps against max_step, eso_pole against 1/max_step): the
    ValueError text in Python, MODEL_ERROR with the same text from the C initialization."""
    with pytest.raises(ValueError) as info:
        ControllerParameters(**changes)
    assert str(info.value) == text
    instance, message = HOSMCControllerInstance(), message_buffer()
    instance.params = to_ctypes(ControllerParameters())
    for name, value in changes.items():
        setattr(instance.params, name, value)
    model_error = 2  # ModelStatus MODEL_ERROR of model.h: a failed construction is an error, not a discard
    assert c.HOSMCController_initialize(ctypes.byref(instance), 0.0, message, MESSAGE_SIZE) == model_error
    assert message.value.decode() == text


def test_hosmc_cross_checks_pass_at_their_limits():
    """eps = max_step and eso_pole = 1/max_step are allowed; an unused eso_pole is not checked."""
    ControllerParameters(eps=1e-4, max_step=1e-4)
    ControllerParameters(disturbance_rejection=2, eso_pole=1e4, max_step=1e-4)
    ControllerParameters(disturbance_rejection=1, eso_pole=1e300)


def test_hosmc_initialization_failure_is_the_python_message(c):
    """An initial estimate outside the force interval: the first law evaluation fails as in Python."""
    params = ControllerParameters(xhat1_0=2.0e4)
    assert run_both(c, params, 1e-3, 1, synthetic_inputs(1200.0, 200.0, 2.0, 1e-3))[0] == 0


@pytest.mark.parametrize("compensation", [False, True])
@pytest.mark.parametrize("observer", [0, 1])
def test_hosmc_step_failure_is_discard_with_the_python_message(c, observer, compensation):
    """A measurement far outside the force interval (sampled at the first step) drives the observer
    into the singularity in the second step: MODEL_DISCARD with the Python message, the estimate left
    as it was (with sampling compensation the half-step prediction of the first step fails already)."""
    params = ControllerParameters(observer=observer, sampling_compensation=compensation, xhat1_0=1000.0,
                                  xhat3_0=1000.0)
    normal = synthetic_inputs(1200.0, 200.0, 2.0, 1e-3)

    def inputs(k):
        return normal(k) if k == 0 else (1e6, *normal(k)[1:])

    completed, before, after = run_both(c, params, 1e-3, 5, inputs)
    if compensation:  # step 0 failed after its advance, in the prediction of sample
        assert completed == 0 and after[9] == 1e-3  # last_step
    else:  # step 1 failed in its advance: the estimate is that of before the step
        assert completed == 1 and after[:3] == before[:3]
