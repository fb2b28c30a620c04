"""Tier 1: the pure models, checked against formulas, each other and scipy."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from ehsfmu.studies.continuous import simulate_closed_loop
from ehsfmu.studies.continuous_compiled import solve_closed_loop
from ehsfmu.models.control import HOSMC, sliding_mode_control, switching_term, valve_voltage
from ehsfmu.models.integrators import rk4_advance
from ehsfmu.studies.metrics import time_into_band, total_variation, tracking_metrics
from ehsfmu.models.observers import high_gain_observer_gains, high_gain_observer_rhs, lyapunov_gain_vector
from ehsfmu.models.parameters import (ActuatorParameters, ControllerParameters, PlantParameters,
                               ReferenceParameters)
from ehsfmu.models.plant import (ChamberVolumeError, Plant, coupling_gains, g1, g2, plant_input,
                          pressure_rhs, reduced_from_pressure, reduced_rhs)
from ehsfmu.models.reference import reference_signal, sine_reference, step_reference

P = ActuatorParameters()


# --- parameters -----------------------------------------------------------------------------

def test_defaults_are_the_papers_values():
    assert (P.beta_e, P.K, P.A1, P.A2, P.V01, P.V02, P.m, P.c, P.ks) == (
        1.5e9, 3.7e-6, 2.463e-3, 1.455e-3, 3.079e-4, 1.820e-4, 6.0, 500.0, 1.206e5)
    assert P.gamma == pytest.approx(2.463 / 1.455)
    c = ControllerParameters()
    assert (c.eps, c.a, c.Gamma, c.switching) == (0.01, 10.0, 1000.0, 0)


@pytest.mark.parametrize("name", ["beta_e", "K", "A1", "A2", "V01", "V02", "m", "ks"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_non_positive_physical_parameters_are_rejected_by_name(name, value):
    with pytest.raises(ValueError, match=rf"^{name} = .* allowed range > 0"):
        ActuatorParameters(**{name: value})


def test_damping_may_be_zero_but_not_negative():
    assert ActuatorParameters(c=0.0).c == 0.0
    with pytest.raises(ValueError, match=r"^c = -1.0 is invalid: allowed range >= 0"):
        ActuatorParameters(c=-1.0)


@pytest.mark.parametrize("field,value", [("eps", 0.0), ("eps", -0.01), ("a", 0.0), ("Gamma", -1.0),
                                         ("max_step", 0.0), ("eps", math.nan), ("switching", 7)])
def test_invalid_controller_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=rf"^{field} = "):
        ControllerParameters(**{field: value})


def test_initial_displacement_outside_the_cylinder_is_rejected():
    with pytest.raises(ValueError, match=r"^L0 = 0.2 is invalid"):
        PlantParameters(L0=0.2)


# --- plant ----------------------------------------------------------------------------------

def test_g1_g2_match_eq_4():
    x1 = 830.0
    head, rod = P.ks * P.V01 + P.A1 * x1, P.ks * P.V02 - P.A2 * x1
    assert g1(x1, P) == pytest.approx(P.beta_e * P.A1 ** 2 / head + P.beta_e * P.A2 ** 2 / rod, rel=1e-14)
    assert g2(x1, P) == pytest.approx(P.beta_e * P.A1 * P.K * P.ks / head
                                      + P.beta_e * P.A2 * P.K * P.ks / (rod * P.gamma), rel=1e-14)


def test_direction_dependent_input():
    assert plant_input(2.0, -1.0, P) == pytest.approx(2.0 * P.gamma)
    assert plant_input(2.0, 0.0, P) == 2.0
    assert plant_input(2.0, 1.0, P) == 2.0


@pytest.mark.parametrize("velocity", [-0.03, 0.02])
@pytest.mark.parametrize("disturbance", [(0.0, 0.0), (10.0, 100.0)])
def test_reduced_model_is_the_pressure_model(velocity, disturbance):
    rng = np.random.default_rng(1)
    for _ in range(20):
        state = (rng.uniform(-0.05, 0.05), velocity, rng.uniform(-5e6, 5e6), rng.uniform(-5e6, 5e6))
        v_in = rng.uniform(-20, 20)
        dL, dv, dP1, dP2 = pressure_rhs(0.0, state, v_in, P, *disturbance)
        mapped = (P.ks * dL, P.ks * dv, P.A1 * dP1 - P.A2 * dP2)
        reduced = reduced_rhs(0.0, reduced_from_pressure(state, P), v_in, P, *disturbance)
        np.testing.assert_allclose(mapped, reduced, rtol=1e-9, atol=1e-6)


def test_reduced_and_pressure_trajectories_agree():
    pressure = (0.0, 0.0, 0.0, 0.0)
    reduced = (0.0, 0.0, 0.0)
    for k in range(2000):
        v_in = 3.0 * math.sin(40.0 * k * 1e-4)
        pressure = rk4_advance(pressure_rhs, pressure, 1e-4, 1, (v_in, P, 0.0, 0.0))
        reduced = rk4_advance(reduced_rhs, reduced, 1e-4, 1, (v_in, P, 0.0, 0.0))
    np.testing.assert_allclose(reduced_from_pressure(pressure, P), reduced, rtol=1e-7, atol=1e-6)


@pytest.mark.parametrize("force", [-1.6e4, 1.6e4])
def test_chamber_volume_singularity_is_an_error_not_a_nan(force):
    with pytest.raises(ChamberVolumeError, match="chamber volume vanished"):
        reduced_rhs(0.0, (force, 0.0, 0.0), 1.0, P)
    with pytest.raises(ChamberVolumeError, match="valid only for"):
        pressure_rhs(0.0, (force / P.ks, 0.0, 0.0, 0.0), 1.0, P)
    with pytest.raises(ChamberVolumeError):
        coupling_gains(force, P)


def test_plant_substeps_and_saturation():
    coarse = Plant(PlantParameters(max_step=1e-4))
    fine = Plant(PlantParameters(max_step=2.5e-5))
    for _ in range(100):
        coarse.advance(1e-4, 2.0)
        for _ in range(4):
            fine.advance(2.5e-5, 2.0)
    one_call = Plant(PlantParameters(max_step=2.5e-5))
    for _ in range(100):
        one_call.advance(1e-4, 2.0)
    assert one_call.state == pytest.approx(fine.state, rel=1e-12, abs=1e-12)
    assert coarse.outputs()["F"] == pytest.approx(fine.outputs()["F"], rel=1e-4)
    limited = Plant(PlantParameters(saturate_valve=True, Vmax=10.0))
    assert limited.valve_voltage(25.0) == 10.0 and limited.valve_voltage(-25.0) == -10.0
    assert Plant(PlantParameters()).valve_voltage(25.0) == 25.0


def test_rk4_is_fourth_order():
    def decay(t, x, rate):
        return (-rate * x[0],)
    errors = [abs(rk4_advance(decay, (1.0,), 1.0, n, (5.0,))[0] - math.exp(-5.0)) for n in (20, 40)]
    assert 14.0 < errors[0] / errors[1] < 18.0


# --- observer -------------------------------------------------------------------------------

def test_lyapunov_gain_vector_is_3_3_1_and_agrees_with_scipy():
    np.testing.assert_allclose(lyapunov_gain_vector(), [3.0, 3.0, 1.0], rtol=1e-12)
    A = np.diag([1.0, 1.0], 1)
    C = np.array([[1.0, 0.0, 0.0]])
    shifted = (A + 0.5 * np.eye(3)).T
    P_scipy = scipy.linalg.solve_continuous_lyapunov(shifted, C.T @ C)
    residual = P_scipy + A.T @ P_scipy + P_scipy @ A - C.T @ C
    np.testing.assert_allclose(residual, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.solve(P_scipy, C.T).ravel(), lyapunov_gain_vector(), rtol=1e-10)


@pytest.mark.parametrize("eps", [0.005, 0.01, 0.05])
def test_observer_gains_are_those_of_eq_8(eps):
    theta = high_gain_observer_gains(eps, P)
    assert theta == pytest.approx((3 / eps, 3 / eps ** 2, P.m / (P.ks * eps ** 3)), rel=1e-12)


@pytest.mark.parametrize("eps", [0.005, 0.01, 0.05])
def test_observer_error_poles(eps):
    """Linearised at rest, the error has a real pole near -3/eps and keeps the oil-column mode.

    The oil-column mode (about 2800 rad/s) is faster than 1/eps, so the triple pole at
    -1/eps of the pure integrator chain does not appear in this plant's observer error.
    """
    theta = np.array(high_gain_observer_gains(eps, P))
    g1_0, _ = coupling_gains(0.0, P)
    jacobian = np.array([[0.0, 1.0, 0.0], [-P.ks / P.m, -P.c / P.m, P.ks / P.m], [0.0, -g1_0, 0.0]])
    poles = np.linalg.eigvals(jacobian - np.outer(theta, [1.0, 0.0, 0.0]))
    real = poles[np.abs(poles.imag) < 1e-6].real
    oil = poles[poles.imag > 1e-6][0]
    assert np.all(poles.real < 0)
    assert real[0] == pytest.approx(-3.0 / eps, rel=0.05)
    assert abs(oil) == pytest.approx(abs(np.linalg.eigvals(jacobian)).max(), rel=0.02)


def test_observer_converges_on_the_true_plant():
    eps = 0.01
    theta = high_gain_observer_gains(eps, P)

    def joint(t, state, v_in):
        x, xhat = state[:3], state[3:]
        u = plant_input(v_in, x[1], P)
        return reduced_rhs(t, x, v_in, P) + high_gain_observer_rhs(t, xhat, x[0], u, P, theta)

    state = (0.0, 0.0, 0.0, 50.0, -400.0, 30.0)
    # the oil-column mode in the error decays at about 42 /s only: give it 1 s
    for k in range(10000):
        state = rk4_advance(joint, state, 1e-4, 1, (1.0 + 0.5 * math.sin(20.0 * k * 1e-4),))
    assert abs(state[0] - state[3]) < 1e-6 * 50.0


# --- control law ----------------------------------------------------------------------------

def _s_and_sdot(x, reference, v_in):
    ks_m, c_m = P.ks / P.m, P.c / P.m
    r, dr, d2r, d3r = reference
    a = ControllerParameters().a
    dx = reduced_rhs(0.0, x, v_in, P)
    z3 = -ks_m * x[0] - c_m * x[1] + ks_m * x[2]
    dz3 = -ks_m * dx[0] - c_m * dx[1] + ks_m * dx[2]
    s = a * a * (r - x[0]) + 2 * a * (dr - x[1]) + (d2r - z3)
    sdot = a * a * (dr - x[1]) + 2 * a * (d2r - z3) + (d3r - dz3)
    return s, sdot


@pytest.mark.parametrize("x", [(1100.0, 300.0, 1150.0), (1300.0, -250.0, 1280.0)])
def test_linear_law_gives_sdot_equal_minus_gamma_s_on_the_true_state(x):
    p = ControllerParameters()
    reference = sine_reference(0.3, 1200.0, 200.0, 2.0)
    u, s = sliding_mode_control(x, reference, p)
    v_in = valve_voltage(u, x[1], p)
    s_true, sdot = _s_and_sdot(x, reference, v_in)
    assert s == pytest.approx(s_true, rel=1e-12)
    assert sdot == pytest.approx(-p.Gamma * s, rel=1e-8)


def test_law_uses_the_third_derivative_of_the_reference():
    p = ControllerParameters()
    x = (1000.0, 10.0, 1000.0)
    u0, _ = sliding_mode_control(x, (1200.0, 0.0, 0.0, 0.0), p)
    u1, _ = sliding_mode_control(x, (1200.0, 0.0, 0.0, 1.0e4), p)
    assert u1 - u0 == pytest.approx(1.0e4 * P.m / (P.ks * g2(x[0], P)), rel=1e-10)


def test_switching_terms():
    linear = ControllerParameters(Gamma=1000.0)
    sign = ControllerParameters(switching=1, switching_gain=5e6)
    layer = ControllerParameters(switching=2, switching_gain=5e6, boundary_layer=100.0)
    assert switching_term(2.0, linear) == 2000.0
    assert switching_term(-1e-9, sign) == -5e6 and switching_term(3.0, sign) == 5e6
    assert switching_term(0.0, sign) == 0.0
    assert switching_term(50.0, layer) == 2.5e6 and switching_term(-500.0, layer) == -5e6


def test_valve_voltage_divides_by_gamma_when_retracting_and_clips():
    p = ControllerParameters()
    assert valve_voltage(3.0, -1.0, p) == pytest.approx(3.0 / P.gamma)
    assert valve_voltage(3.0, 1.0, p) == 3.0
    limited = ControllerParameters(saturate_output=True, Vmax=10.0)
    assert valve_voltage(30.0, 1.0, limited) == 10.0
    assert valve_voltage(-30.0, 1.0, limited) == -10.0


def test_hosmc_observer_sees_the_clipped_input():
    controller = HOSMC(ControllerParameters(saturate_output=True, Vmax=1.0))
    controller.sample(0.0, (5000.0, 0.0, 0.0, 1e9))
    assert controller.v_in == 1.0 and controller.u_applied == 1.0


# --- references -----------------------------------------------------------------------------

@pytest.mark.parametrize("signal", [
    lambda t: sine_reference(t, 1200.0, 200.0, 2.0),
    lambda t: step_reference(t, 100.0, 500.0, 0.1, 50.0),
])
def test_reference_derivatives_match_finite_differences(signal):
    h = 1e-5
    for t in (0.13, 0.2, 0.37, 1.1):
        for order in range(3):
            numeric = (signal(t + h)[order] - signal(t - h)[order]) / (2 * h)
            assert numeric == pytest.approx(signal(t)[order + 1], rel=1e-5, abs=1e-3)


def test_step_reference_starts_smooth_and_settles():
    assert step_reference(0.1, 100.0, 500.0, 0.1, 50.0) == (100.0, 0.0, 0.0, 0.0)
    assert step_reference(0.1 + 1e-9, 100.0, 500.0, 0.1, 50.0)[0] == pytest.approx(100.0)
    assert step_reference(2.0, 100.0, 500.0, 0.1, 50.0)[0] == pytest.approx(600.0, rel=1e-12)
    assert reference_signal(0.5, ReferenceParameters(mode=1, offset=0.0, amplitude=1.0, step_time=0.0,
                                                     prefilter_bandwidth=50.0))[0] > 0.9


# --- continuous closed loop (the truth) -----------------------------------------------------

#: max |e| after 2 s of the continuous loop as README.md and docs/reproducing-the-paper.md state it [N].
CONTINUOUS_MAX_ERROR = {"fig3": 5.4e-5, "fig6": 5.0e-5}


@pytest.fixture(scope="module", params=[("fig3", 1200.0, 200.0, 2.0), ("fig6", 1000.0, 300.0, 5.0)],
                ids=["fig3", "fig6"])
def continuous(request):
    name, offset, amplitude, omega = request.param
    # the compiled solve of the same equations (test_continuous_compiled: equal to the scipy one on both)
    return name, solve_closed_loop(reference=ReferenceParameters(offset=offset, amplitude=amplitude, omega=omega),
                                   stop_time=10.0)


def test_continuous_loop_tracks_to_the_error_the_docs_state(continuous):
    """max |e| after 2 s is the README's 5.4e-5 N (Fig. 3) and 5.0e-5 N (Fig. 6), to the digits printed.

    Tolerance: half a unit of the last printed digit (+-0.05e-5 N), nothing more. The value is
    the solver's at rtol = atol = 1e-8 (4.5e-8 of the 1200 N force): the docs say CVODE and
    scipy's DOP853 differ in its third digit, and sampling it every 1e-3 s here rather than
    every 1e-4 s as the figures do moves it in the third digit too; the second digit is what
    the docs claim and what this test holds. The law read literally (the second derivative of
    the reference for its third) leaves 0.02 N (test below).
    """
    name, solution = continuous
    measured = np.abs(solution.error[solution.time >= 2.0]).max()
    stated = CONTINUOUS_MAX_ERROR[name]
    assert stated - 0.05e-5 <= measured < stated + 0.05e-5, (name, measured)


def test_continuous_observer_error_is_below_2e_12_newton_after_0_2_s(continuous):
    """docs/reproducing-the-paper.md: "the observer's error in F is below 2e-12 N after 0.2 s".

    The bound is the docs' own: with the exact model the high-gain observer (8) follows the
    plant's force to rounding (one unit in the last place of 1200 N is 2.3e-13 N).
    """
    _, solution = continuous
    assert np.abs(solution.estimation_error[solution.time >= 0.2]).max() < 2e-12


def test_continuous_loop_needs_the_erratum():
    """Read literally (y_d'' where y_d''' belongs), the law leaves a visible error."""
    import ehsfmu.studies.continuous as continuous_module

    original = continuous_module.reference_signal

    def literal(t, p):
        r, dr, d2r, _ = original(t, p)
        return (r, dr, d2r, d2r)

    continuous_module.reference_signal = literal
    try:
        literal_run = simulate_closed_loop(stop_time=4.0, output_step=1e-3)
    finally:
        continuous_module.reference_signal = original
    assert np.abs(literal_run.error[literal_run.time >= 2.0]).max() > 1e-2


# --- metrics --------------------------------------------------------------------------------

def test_metrics_on_synthetic_signals():
    t = np.linspace(0.0, 4.0, 401)
    r = np.full_like(t, 100.0)
    f = r - np.where(t < 1.0, 10.0, 0.5 * np.sin(10 * t))
    v = np.where(t < 3.0, 0.0, 2.0)
    m = tracking_metrics(t, r, f, v)
    assert m.max_error == pytest.approx(0.5, rel=1e-3)
    assert m.rms_error == pytest.approx(0.5 / math.sqrt(2), rel=0.05)
    assert m.time_into_1pct == pytest.approx(1.0)
    assert m.peak_vin == 2.0 and m.total_variation_vin == 2.0
    assert total_variation([0, 1, -1, 0]) == 4.0
    assert math.isnan(time_into_band(t, np.ones_like(t) * 5, r))


@pytest.mark.parametrize("size", [3, 4, 5])
def test_unrolled_rk4_equals_the_generic_one(size):
    from ehsfmu.models.integrators import _rk4_any

    def linear(t, x, scale):
        return tuple(scale * (i + 1) * xi - 0.1 * x[(i + 1) % len(x)] for i, xi in enumerate(x))

    state = tuple(0.3 * (i + 1) for i in range(size))
    fast = rk4_advance(linear, state, 0.01, 7, (-2.0,))
    generic = _rk4_any(linear, state, 0.01, 7, (-2.0,))
    assert fast == pytest.approx(generic, rel=1e-14, abs=1e-15)
