"""The sensor study (sensor.md, sensor.png): true-force metrics, the PI tuned for the sensor, verdicts.

Small on purpose: 3 s runs at h = 1e-3 s, one perturbed plant and one hold-out plant, the native packages.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from ehsfmu.cosim.master import simulate_ssp
from ehsfmu.studies.baselines import tuned_pi
from ehsfmu.studies.sensor_study import (DESIGN, PI, PI_IDEAL, pi_overrides, plot_sensor, sensor_study,
                                         sensor_table, travel_ratio)
from ehsfmu.studies.sensors import SENSOR_CONDITIONS

pytestmark = pytest.mark.fmu

STOP, STEP = 3.0, 1e-3


@pytest.fixture(scope="module")
def native(built):
    folder = built / "ssp" / "native"
    if not (folder / "EHSForceControl_Sampled.ssp").is_file():
        pytest.skip("the native edition was not built (no C compiler)")
    return folder


@pytest.fixture(scope="module")
def points(native):
    return sensor_study(native, conditions=("ideal", "noisy"), steps=(STEP,), seeds=2, draws=1, holdout=1, stop=STOP)


def test_every_condition_has_the_design_and_a_pi_and_noise_has_its_realisations(points):
    assert [(p.condition, p.form) for p in points] == [("ideal", DESIGN), ("ideal", PI), ("noisy", DESIGN),
                                                       ("noisy", pi_overrides(STEP, "noisy")[0])]
    ideal, noisy = points[0], points[2]
    assert {r for _, r in ideal.travels} == {0}            # no noise: one realisation is all there is
    assert {r for _, r in noisy.travels} == {0, 1}
    assert {name for name, _ in noisy.travels} == {"fig3", "fig6", "uncertain", "HF fig3", "HF fig6", "draw 0",
                                                   "hold-out 0"}


def test_the_error_is_the_plant_s_true_force_not_the_reading(points, native):
    # the design's nominal worst under the noisy sensor, recomputed from one run's plant.F, realisation 0
    noisy = points[2]
    from ehsfmu.studies.tuning import default_cases, with_sensor
    case = next(c for c in with_sensor(default_cases(native / "EHSForceControl_Sampled.ssp", 1, 0), "noisy", seed=0)
                if c.name == "fig3")
    result = simulate_ssp(case.ssp, scenario="fig3", parameters=case.parameters(), step=STEP, stop=STOP)
    after = result["time"] > 2.0
    true = np.max(np.abs(result["reference.F_ref"] - result["plant.F"])[after])
    reading = np.max(np.abs(result["reference.F_ref"] - result["sensor.F_meas"])[after])
    assert true != reading                                  # the two differ under noise
    assert true <= noisy.nominal                            # fig3 realisation 0 is one of the nominal cases
    assert noisy.nominal >= max(true, 0.0)


def test_the_pi_is_the_one_tuned_for_the_sensor_or_says_it_is_not():
    assert pi_overrides(1e-3, "ideal") == (PI, tuned_pi(1e-3))
    untuned = [name for name in SENSOR_CONDITIONS if pi_overrides(2e-4, name)[0] == PI_IDEAL]
    for name in untuned:
        with pytest.raises(ValueError):
            tuned_pi(2e-4, name)


def test_the_table_and_the_figure(points, tmp_path):
    text = sensor_table(points, draws=1, seeds=2, holdout=1)
    assert "| ideal | 0.001 |" in text and "| noisy | 0.001 |" in text
    assert "1 hold-out draws" in text
    for p in points:
        assert f"{p.nominal:.3g}" in text or math.isinf(p.nominal)
    path = tmp_path / "sensor.png"
    plot_sensor(points, path)
    assert path.stat().st_size > 10_000


def test_the_travel_ratio_compares_the_same_case_and_realisation(points):
    design, pi = points[2], points[3]
    ratio = travel_ratio(design, pi)
    expected = max(design.travels[k] / pi.travels[k] for k in design.travels)
    assert ratio == expected and ratio > 0.0


README_ROWS = {"noise 0.5 N": "noisy", "2 steps of delay": "delayed"}


def test_the_readme_s_sensor_table_is_measured_on_the_nominal_cases_and_the_realistic_actuator(native, root):
    """The README's 1 ms rows for a noisy and a delayed sensor, nominal and realistic columns, to its digits
    (the draws' columns come from benchmarks/bench_sensor.py)."""
    import re

    text = (root / "README.md").read_text(encoding="utf-8")
    measured = sensor_study(native, conditions=tuple(README_ROWS.values()), steps=(1e-3,), seeds=3, draws=0)
    for label, condition in README_ROWS.items():
        row = re.search(rf"^\| {re.escape(label)} \| (.*)$", text, re.MULTILINE).group(1).split(" | ")
        design, pi = (p for p in measured if p.condition == condition)
        for cell, group in zip(row[:2], ("nominal", "realistic")):
            shown_design, shown_pi = (float(v.split()[0]) for v in cell.split(" / "))
            assert f"{design.worst(group):.3g}" == f"{shown_design:.3g}", (label, group, design.worst(group))
            assert f"{pi.worst(group):.3g}" == f"{shown_pi:.3g}", (label, group, pi.worst(group))
