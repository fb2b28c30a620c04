"""Tier 1: the sampled-data design (ehsfmu.models.sampled_control) as pure Python.

Each property of the module docstring checked against an independent computation: the closed-loop
poles of the slow model against numpy's eigenvalues, the implicit reaching law against the
inclusion it solves, the backward differences against a cubic's exact derivatives, the averaged
ramp against the two-tap average, and the closed loop against the paper's plant.
"""
import math

import numpy as np
import pytest

from ehsfmu.models.control import HOSMC
from ehsfmu.models.observers import oil_column_stiffness
from ehsfmu.models.parameters import ControllerParameters, PlantParameters
from ehsfmu.models.plant import Plant
from ehsfmu.models.sampled_control import (VALIDATED_STEPS, SampledHOSMC, backward_derivatives, controller_model,
                                           feedback_schedule, held_feedback, implicit_gains, implicit_reaching,
                                           slow_gain, step_warning)

SAMPLED = ControllerParameters(design=1, saturate_output=True)


def test_the_design_parameter_picks_the_model():
    assert type(controller_model(ControllerParameters())) is HOSMC
    assert type(controller_model(SAMPLED)) is SampledHOSMC


@pytest.mark.parametrize("step, samples", [(1e-4, 10), (2e-4, 5), (5e-4, 2), (1e-3, 1), (2e-3, 1), (3e-4, 3)])
def test_feedback_period_is_the_longest_within_nine_tenths_of_the_oil_columns_half_period(step, samples):
    oscillation = math.pi / math.sqrt(oil_column_stiffness(SAMPLED.nominal))
    assert oscillation == pytest.approx(1.122e-3, rel=1e-3)
    m, period, averaging = feedback_schedule(step, SAMPLED)
    assert m == samples and period == samples * step
    assert period <= 0.9 * oscillation or samples == 1
    assert averaging == (step < 1.5 * oscillation)


@pytest.mark.parametrize("period", [1e-4, 1e-3, 2e-3, 1e-2])
@pytest.mark.parametrize("valve", [0.0, 2 * math.pi * 100])
def test_slow_model_closed_loop_has_the_implicit_euler_poles(period, valve):
    """The slow model e+ = e - g v with the law's v: eigenvalues 1/(1 + T Gamma) and 1/(1 + T lambda) twice."""
    p = ControllerParameters(design=1, valve_bandwidth=valve)
    beta1, beta2, gamma, lam = implicit_gains(period, p)
    delay = period + (4 * p.valve_damping / valve if valve else 0.0)
    assert lam == pytest.approx(p.sampled_bandwidth / delay)
    reach = 1.0 / (1.0 + period * gamma)
    # state (e, sigma1, sigma2); g v = predicted - reach * s (rho = 0)
    s_row = np.array([1.0, beta1, beta2])
    predicted_row = np.array([1.0 + beta1, beta1 + beta2, beta2])
    gv = predicted_row - reach * s_row
    transition = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]])
    transition[0] -= gv
    poles = np.sort(np.linalg.eigvals(transition).real)
    surface_pole = 1.0 / (1.0 + period * lam)
    assert poles == pytest.approx(np.sort([reach, surface_pole, surface_pole]), abs=2e-6)
    assert np.all(np.abs(np.linalg.eigvals(transition)) < 1.0)


@pytest.mark.parametrize("s", [-5.0, -0.01, 0.0, 0.004, 0.02, 3.0])
def test_implicit_reaching_solves_the_inclusion(s):
    """s+ (1 + T Gamma) in s - T rho Sgn(s+): s+ = 0 inside the dead zone, never past zero."""
    period, gamma, rho = 1e-3, 400.0, 10.0
    nxt = implicit_reaching(s, period, gamma, rho)
    if nxt == 0.0:
        assert abs(s) <= period * rho
    else:
        assert nxt * s > 0 and abs(nxt) < abs(s)
        assert nxt * (1 + period * gamma) == pytest.approx(s - period * rho * math.copysign(1.0, nxt))
    assert implicit_reaching(s, period, gamma, 0.0) == pytest.approx(s / (1 + period * gamma))


def test_backward_differences_are_exact_on_a_cubic():
    coefficients = (1200.0, -37.0, 5.5, 2.25)
    step, t = 1e-3, 0.3

    def cubic(x):
        return sum(c * x ** k for k, c in enumerate(coefficients))

    samples = [cubic(t - k * step) for k in range(4)]
    r0, r1, r2, r3 = backward_derivatives(samples, step)
    exact = (cubic(t), coefficients[1] + 2 * coefficients[2] * t + 3 * coefficients[3] * t * t,
             2 * coefficients[2] + 6 * coefficients[3] * t, 6 * coefficients[3])
    assert (r0, r1, r2) == pytest.approx(exact[:3], rel=1e-6, abs=1e-3)
    # the third difference of samples near 1200 keeps about 1e-13 * 1200 * 8 / h**3 of rounding: ~1e-3
    assert r3 == pytest.approx(exact[3], abs=1e-2)


@pytest.mark.parametrize("samples", [1, 2, 5, 10])
def test_averaged_ramp_averages_to_the_two_tap_average(samples):
    latest, previous = 0.7, -0.2
    values = [held_feedback(latest, previous, i, samples) for i in range(samples)]
    assert sum(values) / samples == pytest.approx(0.5 * (latest + previous))
    assert all(abs(b - a) <= abs(latest - previous) / samples * (1 + 1e-12) for a, b in zip(values, values[1:]))


def test_slow_gain_is_the_flow_gain_of_the_docs():
    assert slow_gain(0.0, SAMPLED.nominal) == pytest.approx(181, rel=0.01)


def _loop(step, stop=4.0, params=SAMPLED, omega=2.0, offset=1200.0, amplitude=200.0, inputs=True):
    controller, plant = controller_model(params), Plant(PlantParameters())
    worst, variation, last, peak = 0.0, 0.0, None, 0.0
    for k in range(round(stop / step) + 1):
        t = k * step
        force = plant.outputs()["F"]
        wave, rate = math.sin(omega * t), math.cos(omega * t)
        r = offset + amplitude * wave
        derivatives = (amplitude * omega * rate, -amplitude * omega ** 2 * wave, -amplitude * omega ** 3 * rate)
        v = controller.sample(force, (r, *derivatives) if inputs else (r, 0.0, 0.0, 0.0))
        peak = max(peak, abs(v))
        if t >= 2.0:
            worst = max(worst, abs(r - force))
            variation += abs(v - last) if last is not None else 0.0
            last = v
        controller.advance(step)
        plant.advance(step, v)
    return worst, variation, peak


@pytest.mark.parametrize("step, bound", [(1e-3, 2e-4), (2e-3, 2e-3)])
def test_closed_loop_on_the_paper_plant_tracks_within_the_docs_figures(step, bound):
    """Fig. 3 on the paper's plant: 6.6e-5 N at 1 ms, 8.6e-4 N at 2 ms (docs/sampled-data-control.md)."""
    worst, variation, peak = _loop(step)
    assert worst < bound
    assert peak <= 10.0
    assert variation < 1.5 * 9.3  # the reference's need over 2-4 s is about 9.2 V


def test_estimated_derivatives_track_as_the_inputs_do():
    """With only F_ref connected (the derivatives 0), the estimate from its samples gives the same tracking."""
    with_inputs = _loop(1e-3, stop=3.0)[0]
    without = _loop(1e-3, stop=3.0, inputs=False)[0]
    assert without == pytest.approx(with_inputs, rel=0.05)


def test_auto_takes_the_inputs_once_a_derivative_is_not_zero():
    controller = SampledHOSMC(SAMPLED)
    controller.sample(0.0, (1200.0, 0.0, 0.0, 0.0))
    assert controller.derivatives_seen == 0
    controller.advance(1e-3)
    controller.sample(0.0, (1200.0, 400.0, 0.0, 0.0))
    assert controller.derivatives_seen == 1


def test_a_failed_sample_changes_nothing():
    controller = SampledHOSMC(SAMPLED)
    controller.sample(1000.0, (1200.0, 0.0, 0.0, 0.0))
    controller.advance(1e-3)
    before = dict(controller.__dict__)
    with pytest.raises(ArithmeticError):
        controller.sample(1e9, (1e9, 1.0, 0.0, 0.0))  # beyond the chamber volumes: coupling gains fail
    assert controller.__dict__ == before


@pytest.mark.parametrize("design, rejection, step, warned", [
    (1, 0, 1e-3, False), (1, 0, 1e-4, False), (1, 0, 2e-3, False), (1, 0, 5e-5, True), (1, 0, 5e-3, True),
    (0, 0, 1e-4, False), (0, 0, 1e-3, True), (0, 1, 5e-4, True), (0, 2, 1e-4, False)])
def test_step_warning_names_the_range_where_the_form_holds(design, rejection, step, warned):
    p = ControllerParameters(design=design, disturbance_rejection=rejection)
    message = step_warning(step, p)
    assert (message is not None) == warned
    if warned:
        form = "sampled-data" if design else {0: "paper", 1: "integral", 2: "extended-state observer"}[rejection]
        high = VALIDATED_STEPS[form][1]
        assert f"{high:g} s" in message and repr(step) in message
