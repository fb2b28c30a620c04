"""Tier 1: the sampled-data design told its sensor (ehsfmu.models.sampled_control), in closed loop with the paper's
plant and a noisy or delayed reading.

The design told nothing is today's design whatever its estimator's settings; told the noise, it tracks the
plant's true force better than told nothing and drives the valve less; told the delay, it removes the
d·h·|dF_ref/dt| floor that a controller tracking the delayed reading keeps.
"""
import math

import numpy as np
import pytest

from ehsfmu.models.parameters import ControllerParameters, PlantParameters
from ehsfmu.models.plant import Plant
from ehsfmu.models.reference import sine_reference
from ehsfmu.models.sampled_control import SampledHOSMC, told_sensor

FIG6 = (1000.0, 300.0, 5.0)


def closed_loop(params, noise=0.0, delay=0, step=1e-3, stop=4.0, seed=0):
    """(true max |e| after 2 s, TV(Vin) after 2 s, max |Vin| after 2 s, the Vin samples) on Fig. 6."""
    controller, plant = SampledHOSMC(params), Plant(PlantParameters())
    samples = round(stop / step)
    readings = (noise * np.random.default_rng(seed).standard_normal(samples + 1)).tolist()
    past = [plant.outputs()["F"]] * (delay + 1)
    worst = travel = peak = 0.0
    voltages = []
    for k in range(samples + 1):
        t = k * step
        force = plant.outputs()["F"]
        past = [force, *past[:-1]]
        reference = sine_reference(t, *FIG6)
        v = controller.sample(past[-1] + readings[k], reference)
        if t >= 2.0:
            worst = max(worst, abs(reference[0] - force))
            travel += abs(v - voltages[-1]) if voltages and k * step > 2.0 else 0.0
            peak = max(peak, abs(v))
        voltages.append(v)
        controller.advance(step)
        plant.advance(step, v)
    return worst, travel, peak, voltages


def test_told_nothing_the_estimator_settings_change_nothing():
    """sigma = 0 and d = 0: the estimator never runs, so its drift setting leaves every voltage as it was."""
    today = ControllerParameters(design=1, saturate_output=True)
    other = ControllerParameters(design=1, saturate_output=True, disturbance_drift=1e5)
    assert not told_sensor(today)
    assert closed_loop(today, stop=2.5)[3] == closed_loop(other, stop=2.5)[3]


def test_told_the_noise_it_tracks_the_true_force_better_and_moves_the_valve_less():
    """sigma = 0.5 N at 1 ms: told, within 0.5 N (docs: 0.40 N worst over the seeds and both figures) and
    never at the ±10 V limit after the start; told nothing, over 0.8 N with several times the valve travel."""
    told = closed_loop(ControllerParameters(design=1, saturate_output=True, sensor_noise=0.5), noise=0.5)
    blind = closed_loop(ControllerParameters(design=1, saturate_output=True), noise=0.5)
    assert told[0] < 0.5 and told[2] < 10.0
    assert blind[0] > 0.8 and blind[1] > 3.0 * told[1]


def test_told_the_delay_it_tracks_the_true_force_not_the_delayed_reading():
    """d = 2 samples at 1 ms, no noise: told, the prediction over the delay keeps the true error at the perfect
    sensor's order (below 0.01 N); a controller tracking the delayed reading sits near d h max|dF_ref/dt| = 3 N
    or worse."""
    told = closed_loop(ControllerParameters(design=1, saturate_output=True, measurement_delay=2), delay=2)
    blind = closed_loop(ControllerParameters(design=1, saturate_output=True), delay=2)
    assert told[0] < 0.01
    assert blind[0] > 1.0 or not math.isfinite(blind[0])


@pytest.mark.parametrize("step", [2e-4, 2e-3])
def test_told_a_rig_chain_it_holds_at_other_steps(step):
    """sigma 0.5 N and one sample of delay at 0.2 and 2 ms: within 1 N, never at the limit after the start."""
    params = ControllerParameters(design=1, saturate_output=True, sensor_noise=0.5, measurement_delay=1)
    worst, _, peak, _ = closed_loop(params, noise=0.5, delay=1, step=step, stop=3.0)
    assert worst < 1.0 and peak < 10.0
