"""Tier 1: the C twins of the disturbance-rejecting variants (control.c, observers.c) against Python.

Every comparison is exact (bit for bit, NaN equal to NaN), as in tests/test_native_control.py:
the extended-state observer (observers.c), the stiffness-matched surface, the reference model and
the variants' law (control.c), and multi-step runs of the C FMU part (HOSMCController_initialize /
_step on a ctypes mirror of HOSMCControllerInstance) against the Python HOSMC driven as
ehsfmu.fmi.adapter.SampledController drives it, comparing every output and the whole controller
state after every step, for every variant, observer, output limit, sampling compensation and
measurement interpolation, with and without RK4 sub-steps.
"""
from __future__ import annotations

import ctypes
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehsfmu.fmi.native_edition import to_ctypes
from ehsfmu.models.control import HOSMC, model_jerk, robust_law, surface_gains
from ehsfmu.models.interfaces import failure_message
from ehsfmu.models.observers import (extended_observer_gains, extended_observer_rhs, extended_uncertain_observer_rhs,
                                     oil_column_stiffness)
from ehsfmu.models.parameters import ActuatorParameters, ControllerParameters, PlantParameters
from ehsfmu.models.plant import ChamberVolumeError, Plant
from ehsfmu.models.reference import sine_reference
from native_hosmc import (D, D3, D4, FMU_PROTOTYPES, MESSAGE_SIZE, P_A, P_C, P_D, SIZE, STATUS,
                          HOSMCControllerInstance, actuators, assert_identical, bind, message_buffer, python_call,
                          resolved_controller)
from sizes import examples

@pytest.fixture(scope="module")
def c(native_models):
    """The library with the prototypes of the variants' functions in observers.h and control.h."""
    status = STATUS
    return bind(native_models, {**FMU_PROTOTYPES,
        "oil_column_stiffness": (status, [P_A, P_D, ctypes.c_char_p, SIZE]),
        "extended_observer_gains": (status, [D, D, P_A, ctypes.c_int, P_D, ctypes.c_char_p, SIZE]),
        "extended_observer_rhs": (status, [P_D, D, D, P_A, P_D, P_D, ctypes.c_char_p, SIZE]),
        "extended_uncertain_observer_rhs": (status, [P_D, D, D, P_A, P_D, P_D, ctypes.c_char_p, SIZE]),
        "surface_gains": (status, [P_C, P_D, ctypes.c_char_p, SIZE]),
        "model_jerk": (D, [P_D, P_D, D]),
        "robust_law": (status, [P_D, P_D, P_D, D, D, D, P_D, P_C, P_D, P_D, ctypes.c_char_p, SIZE]),
    })


# ---- strategies ------------------------------------------------------------------------------

def controllers(variant=st.sampled_from([1, 2]), eps=st.floats(1e-3, 0.1), max_step=st.floats(1e-6, 1e-2),
                x0=st.floats(-5e3, 5e3)):
    return st.builds(
        resolved_controller, nominal=actuators, observer=st.sampled_from([0, 1]), eps=eps,
        a=st.floats(0.1, 100.0), Gamma=st.floats(0.0, 1e4), switching=st.sampled_from([0, 1, 2]),
        switching_gain=st.floats(0.0, 1e7), boundary_layer=st.floats(1e-2, 1e4), saturate_output=st.booleans(),
        Vmax=st.floats(0.1, 20.0), sampling_compensation=st.booleans(), xhat1_0=x0,
        xhat2_0=st.floats(-1e4, 1e4), xhat3_0=x0, max_step=max_step, disturbance_rejection=variant,
        surface_damping=st.floats(0.05, 3.0), integral_pole=st.floats(0.1, 1e3), eso_pole=st.floats(1.0, 1e4),
        disturbance_pole=st.floats(0.1, 1e3), interpolate_measurement=st.booleans())


@st.composite
def estimates(draw, actuator):
    """(x1, x2, x3) with x1 mostly inside the open force interval of `actuator`, sometimes outside."""
    low, high = actuator.force_limits
    x1 = draw(st.one_of(st.floats(0.999 * low, 0.999 * high),
                        st.floats(-5.0 * high, 5.0 * high), st.sampled_from([low, high])))
    return (x1, draw(st.floats(-1e5, 1e5)), draw(st.floats(-3e4, 3e4)))


references = st.tuples(st.floats(-3e3, 3e3), st.floats(-1e4, 1e4), st.floats(-1e5, 1e5), st.floats(-1e6, 1e6))
finite = st.floats(-1e6, 1e6)


# ---- observers.c: the extended-state observer ---------------------------------------------------

@settings(max_examples=examples(300), deadline=None)
@given(actuator=actuators, eso_pole=st.floats(1e-3, 1e5), disturbance_pole=st.floats(1e-3, 1e5),
       chain=st.booleans())
def test_extended_observer_gains_are_bit_identical(c, actuator, eso_pole, disturbance_pole, chain):
    value, gains, message = D(), D4(), message_buffer()
    assert c.oil_column_stiffness(to_ctypes(actuator), ctypes.byref(value), message, MESSAGE_SIZE) == 0
    assert_identical([value.value], [oil_column_stiffness(actuator)])
    assert c.extended_observer_gains(eso_pole, disturbance_pole, to_ctypes(actuator), int(chain), gains, message,
                                     MESSAGE_SIZE) == 0
    assert_identical(gains, extended_observer_gains(eso_pole, disturbance_pole, actuator, chain))


@pytest.mark.parametrize("uncertain", [False, True], ids=["eq8", "eq34"])
@settings(max_examples=examples(300), deadline=None)
@given(data=st.data(), actuator=actuators, gains=st.tuples(*[st.floats(-1e12, 1e12)] * 4), y=finite,
       u=st.floats(-50.0, 50.0), disturbance=st.floats(-1e9, 1e9))
def test_extended_observer_rhs_is_bit_identical(c, uncertain, data, actuator, gains, y, u, disturbance):
    """Right-hand sides of (8) and (34) extended, exact; outside the force interval the same message."""
    state = (*data.draw(estimates(actuator)), disturbance)
    native, python = ((c.extended_uncertain_observer_rhs, extended_uncertain_observer_rhs) if uncertain
                      else (c.extended_observer_rhs, extended_observer_rhs))
    out, message = D4(), message_buffer()
    status = native(D4(*state), y, u, to_ctypes(actuator), D4(*gains), out, message, MESSAGE_SIZE)
    expected_status, expected = python_call(python, 0.0, state, y, u, actuator, gains)
    assert status == expected_status
    if status == 0:
        assert_identical(out, expected)
    else:
        assert message.value.decode() == expected


# ---- control.c: surface, reference model, law -------------------------------------------------

@settings(max_examples=examples(300), deadline=None)
@given(p=controllers())
def test_surface_gains_are_bit_identical(c, p):
    out, message = D3(), message_buffer()
    assert c.surface_gains(to_ctypes(p), out, message, MESSAGE_SIZE) == 0
    assert_identical(out, surface_gains(p))


@settings(max_examples=examples(300), deadline=None)
@given(model=st.tuples(finite, finite, finite), reference=references, a=st.floats(0.1, 100.0))
def test_model_jerk_is_bit_identical(c, model, reference, a):
    assert_identical([c.model_jerk(D3(*model), D4(*reference), a)], [model_jerk(model, reference, a)])


@settings(max_examples=examples(500), deadline=None)
@given(data=st.data(), p=controllers(), reference=references, model=st.tuples(finite, finite, finite), y=finite,
       sigma=st.floats(-10.0, 10.0), disturbance=st.floats(-1e9, 1e9))
def test_robust_law_is_bit_identical(c, data, p, reference, model, y, sigma, disturbance):
    """The variants' law on drawn estimates, every switching law: exact, failures with the Python message."""
    z = data.draw(estimates(p.nominal))
    surface = surface_gains(p)
    u, s, message = D(), D(), message_buffer()
    status = c.robust_law(D3(*z), D3(*model), D4(*reference), y, sigma, disturbance, D3(*surface), to_ctypes(p),
                          ctypes.byref(u), ctypes.byref(s), message, MESSAGE_SIZE)
    expected_status, expected = python_call(robust_law, z, model, reference, y, sigma, disturbance, surface, p)
    assert status == expected_status
    if status == 0:
        assert_identical((u.value, s.value), expected)
    else:
        assert message.value.decode() == expected


# ---- control.c: the FMU part against HOSMC driven as SampledController drives it --------------

def controller_state(model: HOSMC):
    p = model.params
    gains = model.gains if p.disturbance_rejection != 2 else (0.0,) * 3
    eso = model.gains if p.disturbance_rejection == 2 else (0.0,) * 4
    base = HOSMC(ControllerParameters(nominal=p.nominal, observer=p.observer, eps=p.eps)).gains
    return (*model.estimate, *(base if p.disturbance_rejection == 2 else gains), model.v_in, model.s,
            model.u_applied, model.last_step, model.measurement, model.disturbance, model.sigma, *model.model,
            *model.reference, model.error, *model.surface, *eso, model.limited, model.pending)


def native_state(instance: HOSMCControllerInstance):
    k = instance.controller
    return (*k.estimate, *k.gains, k.v_in, k.s, k.u_applied, k.last_step, k.measurement, k.disturbance, k.sigma,
            *k.model, *k.reference, k.error, *k.surface, *k.eso_gains, k.limited, k.pending)


def run_both(c, params: ControllerParameters, step: float, steps: int, inputs):
    """Initialize and step the C FMU part and the Python HOSMC side by side, comparing after each call.

    ``inputs(k, v_in)`` gives (F_meas, F_ref, dF_ref, d2F_ref, d3F_ref) for the k-th sampling instant,
    ``v_in`` being the voltage held since the last one (None at k = 0). Returns the number of completed
    steps (a numerical failure ends the run, in both alike), the controller state before the last step
    and after it.
    """
    instance = HOSMCControllerInstance()
    instance.params = to_ctypes(params)
    message = message_buffer()

    def set_inputs(k, v_in=None):
        values = inputs(k, v_in)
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
        try:
            values = set_inputs(k + 1, io.Vin)
        except ChamberVolumeError:  # the closed loop of a drawn set drove the plant to a cylinder end
            return k, before if k else None, native_state(instance)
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
    """The sine reference and a measured force that lags it, with a ripple (open loop)."""
    def inputs(k, v_in=None):
        t = k * step
        reference = sine_reference(t, offset, amplitude, omega)
        measured = offset + amplitude * math.sin(omega * (t - lag)) + ripple * math.sin(97.0 * t)
        return (measured, *reference)
    return inputs


def closed_loop_inputs(offset, amplitude, omega, step, actuator=None):
    """The sine reference and the force of the paper's plant driven by the held voltage (closed loop).

    The variants' gains are far above what an open-loop measurement can take for long; in the loop
    both editions see the same plant output as long as their voltages are identical."""
    plant = Plant(PlantParameters(actuator=actuator or ActuatorParameters()))

    def inputs(k, v_in=None):
        if v_in is not None:
            plant.advance(step, v_in)
        return (plant.outputs()["F"], *sine_reference(k * step, offset, amplitude, omega))
    return inputs


OPTIONS = [dict(disturbance_rejection=v, observer=o, switching=w, saturate_output=sat, sampling_compensation=comp,
                interpolate_measurement=foh)
           for v in (1, 2) for o in (0, 1) for w in (0, 2) for sat in (False, True) for comp in (False, True)
           for foh in (False, True)]


def _option_id(o):
    return ("dr{disturbance_rejection}-obs{observer}-sw{switching}-sat{saturate_output:d}"
            "-comp{sampling_compensation:d}-foh{interpolate_measurement:d}").format(**o)


#: Every option at h = max_step, 1.5 max_step and 2.5 max_step, where the variants' loop is stable
#: (with the sampling compensation only up to 1.5e-4 s).
OPTION_STEPS = [pytest.param(o, step, 1e-4, id=f"{_option_id(o)}-{name}") for o in OPTIONS
                for step, name in ((1e-4, "h=max"), (1.5e-4, "h=1.5max"), (2.5e-4, "h=2.5max"))
                if not (o["sampling_compensation"] and step > 1.5e-4)]


@pytest.mark.parametrize("options,step,max_step", OPTION_STEPS)
def test_variant_fmu_runs_bit_identical_with_every_option(c, options, step, max_step):
    """200 steps of the C FMU part and the Python HOSMC in closed loop with the paper's plant, every option,
    with and without sub-steps: exact.

    Vmax = 2 V keeps the output at its limit for part of the run (the integral's anti-windup). The steps
    stay where the variants' loop is stable (ehsfmu.models.control: h < 1/omega_0, with the sampling
    compensation h <= 1.5e-4 s)."""
    params = ControllerParameters(Vmax=2.0, xhat1_0=1000.0, xhat2_0=50.0, xhat3_0=1010.0, max_step=max_step,
                                  **options)
    assert run_both(c, params, step, 200, closed_loop_inputs(1200.0, 200.0, 2.0, step))[0] == 200


@settings(max_examples=examples(40), deadline=None)
@given(params=controllers(eps=st.floats(5e-3, 5e-2), max_step=st.floats(2e-5, 2e-4), x0=st.floats(-2e3, 4e3)),
       step=st.floats(5e-5, 1e-3), offset=st.floats(0.0, 3000.0), amplitude=st.floats(0.0, 500.0),
       omega=st.floats(0.0, 20.0), closed=st.booleans())
def test_variant_fmu_runs_bit_identical_on_drawn_parameters(c, params, step, offset, amplitude, omega, closed):
    """200 steps on drawn parameter sets and step sizes (also above max_step: sub-steps), in closed loop
    with the paper's plant or on an open-loop measurement: exact (a drawn set may fail numerically:
    then both fail at the same step with the same message)."""
    inputs = (closed_loop_inputs if closed else synthetic_inputs)(offset, amplitude, omega, step)
    run_both(c, params, step, 200, inputs)


@pytest.mark.parametrize("variant", [1, 2])
def test_variant_initialization_failure_is_the_python_message(c, variant):
    """An initial estimate outside the force interval: the first law evaluation fails as in Python."""
    params = ControllerParameters(xhat1_0=2.0e4, disturbance_rejection=variant)
    assert run_both(c, params, 1e-3, 1, synthetic_inputs(1200.0, 200.0, 2.0, 1e-3))[0] == 0


@pytest.mark.parametrize("interpolate", [False, True])
@pytest.mark.parametrize("variant", [1, 2])
@pytest.mark.parametrize("observer", [0, 1])
def test_variant_step_failure_is_discard_with_the_state_unchanged(c, variant, observer, interpolate):
    """A measurement far outside the force interval drives the observer into the singularity: MODEL_DISCARD
    with the Python message, and the controller state of before the failing call, in both."""
    params = ControllerParameters(disturbance_rejection=variant, observer=observer,
                                  interpolate_measurement=interpolate, xhat1_0=1000.0, xhat3_0=1000.0)
    normal = synthetic_inputs(1200.0, 200.0, 2.0, 1e-3)

    def inputs(k, v_in=None):
        return normal(k) if k == 0 else (1e6, *normal(k)[1:])

    completed, before, after = run_both(c, params, 1e-3, 5, inputs)
    assert completed < 5
    if interpolate:  # the interpolated integration fails in sample, after advance moved the reference model
        assert after[:3] == before[:3]
    else:
        assert after == before
