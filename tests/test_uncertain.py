"""Issue claims of Sec. V-B, the sampling compensation and the saturated valve."""
from __future__ import annotations

import numpy as np
import pytest

from ehsfmu.studies.continuous_compiled import solve_closed_loop
from ehsfmu.models.control import HOSMC, estimate_in_x, predict_reference, sliding_mode_control, sliding_mode_control_q
from ehsfmu.models.disturbance import disturbance_signal
from ehsfmu.cosim.master import simulate_ssp
from ehsfmu.studies.metrics import tracking_metrics
from ehsfmu.models.observers import chain_observer_gains
from ehsfmu.models.parameters import ControllerParameters, DisturbanceParameters
from ehsfmu.models.reference import sine_reference

DISTURBANCE = DisturbanceParameters()


def _uncertain(**controller):
    return solve_closed_loop(controller=ControllerParameters(observer=1, **controller), disturbance=DISTURBANCE,
                             stop_time=6.0)


def test_disturbances_are_those_of_eq_31():
    assert disturbance_signal(0.0, DISTURBANCE) == (10.0, 100.0)
    assert disturbance_signal(np.pi, DISTURBANCE) == pytest.approx((-10.0, -100.0))


def test_chain_gains_are_3_3_1_scaled():
    assert chain_observer_gains(0.01) == pytest.approx((300.0, 3e4, 1e6), rel=1e-12)


def test_law_37_equals_law_22_on_the_same_state():
    p = ControllerParameters()
    x = (1100.0, 250.0, 1150.0)
    q = (x[0], x[1], (p.nominal.ks * (x[2] - x[0]) - p.nominal.c * x[1]) / p.nominal.m)
    reference = sine_reference(0.4, 1200.0, 200.0, 2.0)
    assert sliding_mode_control_q(q, reference, p) == pytest.approx(sliding_mode_control(x, reference, p),
                                                                    rel=1e-12)
    assert estimate_in_x(q, ControllerParameters(observer=1)) == pytest.approx(x, rel=1e-12)


def test_reference_prediction_is_exact_for_a_cubic():
    reference = (1.0, 2.0, 3.0, 4.0)
    dt = 0.3
    exact = 1 + 2 * dt + 3 * dt ** 2 / 2 + 4 * dt ** 3 / 6
    assert predict_reference(reference, dt) == pytest.approx((exact, 2 + 3 * dt + 2 * dt ** 2, 3 + 4 * dt, 4.0))


def test_estimation_error_shrinks_monotonically_with_eps():
    errors = []
    for eps in (0.05, 0.02, 0.01, 0.005):
        run = _uncertain(eps=eps)
        errors.append(np.abs(run.estimation_error[run.time >= 2.0]).max())
    assert all(a > b for a, b in zip(errors, errors[1:])), errors


def test_time_into_the_1_percent_band_shrinks_as_gamma_grows():
    times = []
    for gamma in (10.0, 100.0, 1000.0):
        run = _uncertain(Gamma=gamma)
        times.append(tracking_metrics(run.time, run.reference[:, 0], run.x[:, 0], run.v_in).time_into_1pct)
    assert all(a > b for a, b in zip(times, times[1:])), times


def test_both_observers_keep_the_disturbed_continuous_loop_within_1_newton():
    nominal = solve_closed_loop(controller=ControllerParameters(observer=0), disturbance=DISTURBANCE, stop_time=6.0)
    for run in (nominal, _uncertain()):
        assert np.abs(run.error[run.time >= 2.0]).max() < 1.0


def test_compensation_off_by_default_keeps_the_papers_law():
    controller = HOSMC(ControllerParameters())
    compensated = HOSMC(ControllerParameters(sampling_compensation=True))
    reference = sine_reference(0.0, 1200.0, 200.0, 2.0)
    for model in (controller, compensated):
        model.sample(0.0, reference)
        model.advance(1e-4)
    assert controller.sample(10.0, reference) != compensated.sample(10.0, reference)
    fresh = HOSMC(ControllerParameters(sampling_compensation=True))
    assert fresh.sample(0.0, reference) == HOSMC(ControllerParameters()).sample(0.0, reference)


@pytest.mark.fmu
@pytest.mark.parametrize("scenario,target,paper_low", [("fig3", 0.5, 2.5), ("uncertain", 0.6, 2.8)])
def test_sampling_compensation_meets_its_target(native_ssp, scenario, target, paper_low):
    def max_error(parameters):
        run = simulate_ssp(native_ssp, scenario, parameters, step=1e-4, stop=5.0)
        return np.abs(run["reference.F_ref"] - run["plant.F"])[run["time"] >= 2.0].max()

    assert max_error({"controller.sampling_compensation": True}) <= target
    assert max_error({}) >= paper_low


@pytest.mark.fmu
def test_uncertain_scenario_wires_the_disturbance_source(native_ssp):
    run = simulate_ssp(native_ssp, "uncertain", step=1e-4, stop=0.5)
    np.testing.assert_allclose(run["plant.d1"][:-1], 10 * np.cos(run["time"][:-1]), atol=1e-9)
    np.testing.assert_allclose(run["plant.d2"][:-1], 100 * np.cos(run["time"][:-1]), atol=1e-9)


@pytest.mark.fmu
def test_saturated_valve_hits_the_limit_early_and_recovers(native_ssp):
    run = simulate_ssp(native_ssp, "saturated", step=1e-4, stop=4.0)
    v_in, time = run["controller.Vin"], run["time"]
    assert np.abs(v_in).max() == pytest.approx(10.0)
    first = time[np.argmax(np.abs(v_in) >= 10.0 - 1e-12)]
    assert 0.005 < first < 0.1
    assert np.all(np.abs(run["plant.Vin"]) <= 10.0 + 1e-12)
    assert np.abs(v_in[time >= 1.0]).max() < 10.0
    assert np.abs(run["reference.F_ref"] - run["plant.F"])[time >= 2.0].max() < 4.0


@pytest.mark.fmu
def test_limit_protects_the_plant_from_observer_peaking(native_ssp):
    from ehsfmu.studies.figures import PRELOAD

    limited = simulate_ssp(native_ssp, "saturated", PRELOAD, step=1e-4, stop=1.0)
    free = simulate_ssp(native_ssp, "fig3", PRELOAD, step=1e-4, stop=1.0)
    assert np.abs(limited["controller.xhat2"]).max() > 3000.0  # the estimate peaks
    assert np.abs(free["controller.Vin"]).max() > 50.0  # without the limit the peak reaches the valve
    assert free["plant.F"].max() > 2000.0 > 1450.0 > limited["plant.F"].max()
