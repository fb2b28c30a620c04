"""The realistic actuator's packages as a user meets them: a variant selected alone gives the documented result.

The packages ``EHSForceControlHF*.ssp`` limit the controller's output to the valve's ±10 V
(``resources/<scenario>/valve_range.ssv``, bound after the controller's own set); the paper's
packages do not, so the reproduction of the paper is unchanged.
"""
from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
from fmpy import read_model_description

from ehsfmu.cosim.master import simulate_ssp
from ehsfmu.cosim.ssp import read_ssp
from ehsfmu.studies.metrics import tracking_metrics
from ehsfmu.studies.scenarios import scenario_parameters

pytestmark = pytest.mark.fmu

#: What docs/robustness.md states for the variants on the realistic actuator (fig3, h = 1e-4 s, 10 s):
#: max |e| after 2 s within these bounds, and at least this many times below the PI's.
DOCUMENTED = {1: (0.01, 100.0), 2: (0.25, 20.0)}
SCENARIOS = ("fig3", "fig6", "saturated", "uncertain")
STEMS = ("EHSForceControlHF", "EHSForceControlHF_PIOBC", "EHSForceControlHF_PI")
MAX_ERROR = re.compile(r"^max \|e\| after 2 s = (\S+) N", re.M)


def _cli_max_error(*args) -> float:
    run = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", *map(str, args)], capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    return float(MAX_ERROR.search(run.stdout).group(1))


def _max_error(result) -> float:
    return tracking_metrics(result["time"], result["reference.F_ref"], result["plant.F"],
                            result["controller.Vin"]).max_error


@pytest.fixture(scope="module")
def native(built):
    return built / "ssp" / "native"


@pytest.fixture(scope="module")
def pi_on_hf(native):
    return _cli_max_error(native / "EHSForceControlHF_PI.ssp")


@pytest.mark.parametrize("variant", sorted(DOCUMENTED))
def test_a_variant_selected_alone_on_the_hf_package_gives_the_documented_result(native, pi_on_hf, variant):
    bound, factor = DOCUMENTED[variant]
    error = _cli_max_error(native / "EHSForceControlHF.ssp", "--set", f"controller.disturbance_rejection={variant}")
    assert error <= bound
    assert error * factor <= pi_on_hf


@pytest.mark.parametrize("variant", sorted(DOCUMENTED))
def test_the_hf_default_is_the_valve_range_and_without_it_the_variant_is_lost(native, variant):
    package = native / "EHSForceControlHF.ssp"
    chosen = {"controller.disturbance_rejection": variant}
    default = simulate_ssp(package, "fig3", chosen)
    explicit = simulate_ssp(package, "fig3", {**chosen, "controller.saturate_output": True,
                                              "controller.Vmax": 10.0})
    unlimited = simulate_ssp(package, "fig3", {**chosen, "controller.saturate_output": False})
    np.testing.assert_array_equal(default["plant.F"], explicit["plant.F"])
    assert np.abs(default["controller.Vin"]).max() == 10.0
    assert _max_error(unlimited) > 100.0 * _max_error(default)  # what a user got before


@pytest.mark.parametrize("stem", STEMS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_hf_package_limits_its_controller_to_the_valves_range_in_every_scenario(native, stem, scenario):
    package = native / f"{stem}.ssp"
    chosen = scenario_parameters(package, scenario)
    plant = read_ssp(package, scenario).component("plant").parameters
    assert chosen.controller.saturate_output is True
    assert chosen.controller.Vmax == float(plant["valve_input_range"][1])


@pytest.mark.parametrize("stem", ["EHSForceControl", "EHSForceControl_PIOBC"])
@pytest.mark.parametrize("scenario", ["fig3", "fig6", "uncertain"])
def test_the_papers_packages_leave_the_output_unlimited(native, stem, scenario):
    controller = read_ssp(native / f"{stem}.ssp", scenario).component("controller").parameters
    assert "saturate_output" not in controller
    assert scenario_parameters(native / f"{stem}.ssp", scenario).controller.saturate_output is False


def test_the_papers_fig3_metrics_are_those_of_the_unlimited_setting(native):
    package = native / "EHSForceControl.ssp"
    default = simulate_ssp(package, "fig3")
    unlimited = simulate_ssp(package, "fig3", {"controller.saturate_output": False})
    for column in ("plant.F", "controller.Vin"):
        np.testing.assert_array_equal(default[column], unlimited[column])
    assert np.abs(default["controller.Vin"]).max() > 20.0  # the paper's peak, above the valve's range


def test_the_variables_and_the_parameter_set_state_the_requirement(built, root):
    description = read_model_description(str(built / "fmus" / "native" / "HOSMCController.fmu"))
    texts = {v.name: v.description for v in description.modelVariables}
    assert "saturate_output" in texts["disturbance_rejection"]
    assert "disturbance_rejection 1 and 2 need it" in texts["saturate_output"]
    for scenario in SCENARIOS:
        ssv = (root / "ssp" / scenario / "valve_range.ssv").read_text()
        assert "+-10 V" in ssv and "disturbance-rejecting variants of HOSMC need it" in ssv


def test_the_realistic_actuator_figure_runs_the_variants_as_a_user_selects_them(native):
    from ehsfmu.studies.figures import HF_VARIANTS, figure_jobs

    jobs = figure_jobs(native / "EHSForceControl.ssp", step=1e-4, stop=3.0)
    names = [name for name in jobs if name.startswith("fig3 co-simulation, HF plant, ")]
    assert [n.rsplit(", ", 1)[1] for n in names] == ["HOSMC", *HF_VARIANTS, "PIOBC", "PI"]
    errors = {}
    for name in names:
        job = jobs[name]
        assert job.in_table  # a row of metrics.md
        run = job.run()
        steady = run["time"] >= 2.0
        errors[name.rsplit(", ", 1)[1]] = np.abs(run["r"] - run["F"])[steady].max()
    assert set(HF_VARIANTS["HOSMC integral (1)"]) == {"controller.disturbance_rejection"}
    for variant in HF_VARIANTS:
        assert errors[variant] * 20.0 <= errors["PI"] <= errors["HOSMC"]
