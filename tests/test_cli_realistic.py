"""The realistic actuator's packages as a user meets them: a variant selected alone gives the documented result.

The packages ``EHSForceControlHF*.ssp`` limit the controller's output to the valve's ±10 V: HOSMC and
PIOBC bind ``resources/<scenario>/<kind>_HF.ssv``, their kind's set plus ``saturate_output`` and
``Vmax`` (one set per component, which every SSP tool applies: libcosim reads only the first binding
of a component), and the PI's defaults are that limit already. The paper's package does not limit
the output, so the reproduction of the paper is unchanged; the PIOBC package binds a tuned set, limited
(it runs under Jacobi stepping), and its paper's set (``PIOBC_paper.ssv``) leaves the output unlimited.
"""
from __future__ import annotations

import re
import subprocess
import sys
from xml.etree import ElementTree as ET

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


@pytest.mark.parametrize("scenario", ["fig3", "fig6", "uncertain"])
def test_the_papers_packages_leave_the_output_unlimited(native, scenario):
    controller = read_ssp(native / "EHSForceControl.ssp", scenario).component("controller").parameters
    assert "saturate_output" not in controller
    assert scenario_parameters(native / "EHSForceControl.ssp", scenario).controller.saturate_output is False


@pytest.mark.parametrize("scenario", ["fig3", "fig6", "uncertain"])
def test_the_piobc_package_limits_its_tuned_default_and_the_papers_set_does_not(root, native, scenario):
    """PIOBC's package binds the set tuned to run under Jacobi (±10 V); the paper's set, unlimited, is its own file."""
    from ehsfmu.cosim.ssp import read_parameter_file

    package = native / "EHSForceControl_PIOBC.ssp"
    assert scenario_parameters(package, scenario).controller.saturate_output is True
    paper = read_parameter_file(root / "ssp" / scenario / "PIOBC_paper.ssv")
    assert scenario_parameters(package, scenario, paper).controller.saturate_output is False


def test_the_papers_fig3_metrics_are_those_of_the_unlimited_setting(native):
    package = native / "EHSForceControl.ssp"
    default = simulate_ssp(package, "fig3")
    unlimited = simulate_ssp(package, "fig3", {"controller.saturate_output": False})
    for column in ("plant.F", "controller.Vin"):
        np.testing.assert_array_equal(default[column], unlimited[column])
    assert np.abs(default["controller.Vin"]).max() > 20.0  # the paper's peak, above the valve's range


@pytest.mark.parametrize("edition", ["", "native", "fmi3"])
def test_the_variables_state_the_requirement_in_every_edition(built, edition):
    fmu = built / "fmus" / edition / "HOSMCController.fmu"
    if not fmu.is_file():
        pytest.skip(f"the {edition} edition was not built (no C compiler)")
    texts = {v.name: v.description for v in read_model_description(str(fmu)).modelVariables}
    assert "saturate_output" in texts["disturbance_rejection"]
    assert "disturbance_rejection 1 and 2 need it" in texts["saturate_output"]


@pytest.mark.parametrize("kind", ["HOSMC", "PIOBC"])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_each_hf_set_is_its_kinds_set_with_the_valves_range(root, kind, scenario):
    from fmpy.ssp.ssd import read_ssv

    def values(name):
        path = root / "ssp" / scenario / f"{name}.ssv"
        description = ET.parse(path).getroot().get("description")
        return description, {p.name: (p.type, p.value) for p in read_ssv(str(path)).parameters}

    (description, hf), (_, own) = values(f"{kind}_HF"), values(kind)
    assert hf == {**own, "saturate_output": ("Boolean", "true"), "Vmax": ("Real", "10")}
    assert "+-10 V" in description and description.endswith("the HF packages bind this set")
    plant = values("plantHF")[1]
    assert float(plant["valve_input_range"][1]) == float(hf["Vmax"][1])


def test_the_realistic_actuator_figure_runs_the_variants_as_a_user_selects_them(native):
    from ehsfmu.studies.figures import HF_VARIANTS, figure_jobs

    jobs = figure_jobs(native / "EHSForceControl.ssp", step=1e-4, stop=3.0)
    names = [name for name in jobs if name.startswith("fig3 co-simulation, HF plant, ")]
    tuned, sampled = "tuned PI (ehsfmu tune at this h)", "sampled-data HOSMC (design 1)"
    assert [n.rsplit(", ", 1)[1] for n in names] == ["HOSMC", *HF_VARIANTS, "PIOBC", "PI", tuned, sampled]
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
    # the fair rows: both beat the classical PI; on fig3 alone the PI tuned at 0.1 ms is as good as the
    # sampled-data design on this plant (its worst is on fig6: docs/sampled-data-control.md)
    assert max(errors[sampled], errors[tuned]) * 10.0 < errors["PI"]


def test_libcosim_reading_the_hf_package_itself_applies_the_valves_range(native):
    from ehsfmu.cosim.libcosim_engine import libcosim_available, simulate_ssp_libcosim

    if not libcosim_available():
        pytest.skip("libcosimpy is not installed")
    result = simulate_ssp_libcosim(native / "EHSForceControlHF.ssp", "fig3", {"controller.disturbance_rejection": 1},
                                   stop=2.5)
    voltage = result["controller.Vin"][1:]  # the first row is before libcosim's initialization
    assert np.abs(voltage).max() == 10.0
    # libcosim steps Jacobi: the master's Jacobi run of the same package, limit included, to rounding
    jacobi = simulate_ssp(native / "EHSForceControlHF.ssp", "fig3", {"controller.disturbance_rejection": 1},
                          stop=2.5, algorithm="jacobi")
    scale = np.sqrt(np.mean(jacobi["plant.F"][1:] ** 2))
    assert np.sqrt(np.mean((result["plant.F"][1:] - jacobi["plant.F"][1:]) ** 2)) <= 1e-10 * scale
    steady = result["time"][1:] >= 2.0
    # within the documented Gauss-Seidel bound but for Jacobi's two steps of delay (sensor and controller)
    assert np.abs(result["reference.F_ref"][1:] - result["plant.F"][1:])[steady].max() <= 3 * DOCUMENTED[1][0]
