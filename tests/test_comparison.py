"""Tier 3: the controllers swapped by the SSD alone, and the paper's comparison claims."""
from __future__ import annotations

import copy
import csv
import subprocess
import sys
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from ehsfmu.studies.comparison import compare_systems
from ehsfmu.studies.controllers import CONTROLLERS, controller_kind
from ehsfmu.cosim.master import CoSimulation, simulate_ssp
from ehsfmu.studies.metrics import time_into_band, tracking_metrics
from ehsfmu.cosim.ssp import NS, read_ssp
from ehsfmu.studies.piobc_sets import paper_piobc

pytestmark = pytest.mark.fmu

PACKAGES = {"HOSMC": "EHSForceControl", "PIOBC": "EHSForceControl_PIOBC", "PI": "EHSForceControl_PI"}
#: What the paper's claims set on each package: PIOBC with the paper's gains (its package binds a set tuned to run
#: under Jacobi stepping, ehsfmu.studies.piobc_sets), the others their package's own.
PAPERS = {"HOSMC": {}, "PIOBC": paper_piobc(), "PI": {}}


def _controller_element(root):
    return next(c for c in root.iter(f"{{{NS['ssd']}}}Component") if c.get("name") == "controller")


def _without_controller(root):
    root = copy.deepcopy(root)
    root.attrib.pop("description")  # the PIOBC package's adds what its default set is and why (test below)
    elements = root.find("ssd:System/ssd:Elements", NS)
    elements.remove(_controller_element(root))
    return ET.tostring(root)


def _interface(controller):
    return [ET.tostring(c) for c in controller.findall("ssd:Connectors/ssd:Connector", NS)
            if c.get("kind") in ("input", "output") and c.get("name") in
            ("F_meas", "F_ref", "dF_ref", "d2F_ref", "d3F_ref", "Vin")]


def test_the_ssds_differ_only_in_the_controller_component(root):
    trees = {kind: ET.parse(root / "ssp" / f"{stem}.ssd").getroot() for kind, stem in PACKAGES.items()}
    reference = trees["HOSMC"]
    for kind, tree in trees.items():
        assert _without_controller(tree) == _without_controller(reference), kind
        controller = _controller_element(tree)
        assert controller_kind(controller.get("source")).name == kind
        assert _interface(controller) == _interface(_controller_element(reference))
        assert len(_interface(controller)) == 6
        bindings = [(b.get("source"), b.get("prefix")) for b in controller.iter(f"{{{NS['ssd']}}}ParameterBinding")]
        assert bindings == [(f"resources/fig3/{kind}.ssv", None)]
    descriptions = {kind: tree.get("description") for kind, tree in trees.items()}
    assert descriptions["PI"] == descriptions["HOSMC"]
    assert descriptions["PIOBC"].startswith(descriptions["HOSMC"] + "; ")


@pytest.fixture(scope="module")
def runs(built):
    """Every controller on both sinusoidal references, 10 s at the packages' own step."""
    return {(kind, scenario): simulate_ssp(built / "ssp" / "native" / f"{stem}.ssp", scenario, PAPERS[kind], stop=10.0)
            for kind, stem in PACKAGES.items() for scenario in ("fig3", "fig6")}


def _metrics(result, band_start=2.0):
    return tracking_metrics(result["time"], result["reference.F_ref"], result["plant.F"],
                            result["controller.Vin"], window=band_start)


def _estimation_error(result, start=2.0):
    steady = result["time"] >= start
    return np.abs(result["plant.F"] - result["controller.xhat1"])[steady].max()


def test_the_three_packages_run_through_the_same_master(built):
    for kind, stem in PACKAGES.items():
        with CoSimulation(built / "ssp" / "native" / f"{stem}.ssp", "fig3") as cosim:
            assert controller_kind(cosim.system.component("controller").source) is CONTROLLERS[kind]
            result = cosim.run(stop=0.01)
        assert result["time"][-1] == pytest.approx(0.01)
        assert np.all(np.isfinite(result["controller.Vin"])) and result["plant.F"][-1] > 0.0


@pytest.mark.parametrize("scenario", ["fig3", "fig6"])
def test_ho_estimates_the_force_better_than_the_pio_after_the_transient(runs, scenario):
    ho, pio = _estimation_error(runs[("HOSMC", scenario)]), _estimation_error(runs[("PIOBC", scenario)])
    assert ho < 0.75 * pio


def test_hosmc_reaches_the_1_percent_band_sooner_than_piobc_on_fig3(runs):
    hosmc, piobc = _metrics(runs[("HOSMC", "fig3")]), _metrics(runs[("PIOBC", "fig3")])
    assert hosmc.time_into_1pct < 1.0
    assert np.isnan(piobc.time_into_1pct) or piobc.time_into_1pct > hosmc.time_into_1pct
    assert hosmc.max_error < 0.1 * piobc.max_error


def test_on_fig6_neither_reaches_1_percent_at_this_step_and_hosmc_reaches_5_percent_sooner(runs):
    hosmc, piobc = runs[("HOSMC", "fig6")], runs[("PIOBC", "fig6")]
    for result in (hosmc, piobc):
        assert np.isnan(_metrics(result).time_into_1pct)

    def into_5_percent(result):
        error = result["reference.F_ref"] - result["plant.F"]
        return time_into_band(result["time"], error, result["reference.F_ref"], 0.05)

    assert into_5_percent(hosmc) < 1.0
    assert np.isnan(into_5_percent(piobc)) or into_5_percent(piobc) > into_5_percent(hosmc)


def test_on_fig6_at_a_quarter_of_the_step_hosmc_reaches_1_percent_and_piobc_does_not(built):
    results = {kind: simulate_ssp(built / "ssp" / "native" / f"{PACKAGES[kind]}.ssp", "fig6", PAPERS[kind], step=2.5e-5,
                                  stop=4.0)
               for kind in ("HOSMC", "PIOBC")}
    hosmc, piobc = _metrics(results["HOSMC"]), _metrics(results["PIOBC"])
    assert hosmc.time_into_1pct < 1.0
    assert np.isnan(piobc.time_into_1pct) or piobc.time_into_1pct > hosmc.time_into_1pct


def test_piobc_papers_time_unit_gives_the_peak_voltage_of_hosmc(runs):
    hosmc, piobc = _metrics(runs[("HOSMC", "fig3")]), _metrics(runs[("PIOBC", "fig3")])
    assert piobc.peak_vin == pytest.approx(hosmc.peak_vin, rel=0.05)


def test_the_pi_loop_stays_in_its_limit_and_tracks_fig3_within_1_percent(runs):
    pi = runs[("PI", "fig3")]
    metrics = _metrics(pi)
    assert metrics.peak_vin == pytest.approx(10.0)
    assert metrics.max_error < 0.01 * pi["reference.F_ref"].min()
    assert np.all(pi["controller.e"][pi["time"] >= 2.0] != 0.0)


def test_compare_gives_the_metrics_of_each_run(built, runs):
    packages = [(built / "ssp" / "native" / f"{stem}.ssp", PAPERS[kind]) for kind, stem in PACKAGES.items()]
    rows = compare_systems(packages, "fig3", stop=10.0)
    assert [row.controller for row in rows] == list(PACKAGES)
    for row, kind in zip(rows, PACKAGES):
        assert row.error is None
        # assert_array_equal treats NaN as equal to NaN (a run that never reaches the band)
        np.testing.assert_array_equal(list(row.metrics.as_dict().values()),
                                      list(_metrics(runs[(kind, "fig3")]).as_dict().values()))


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "ehsfmu.cli", *map(str, args)], capture_output=True, text=True)


def test_cli_compare_prints_a_row_per_system_and_writes_csv(built, tmp_path):
    packages = [built / "ssp" / "native" / f"{stem}.ssp" for stem in PACKAGES.values()]
    target = tmp_path / "table.csv"
    run = _cli("compare", *packages, "--scenario", "fig6", "--stop", "2.5", "--output", target)
    assert run.returncode == 0, run.stderr
    table = [line for line in run.stdout.splitlines() if line.startswith("| EHSForceControl")]
    assert [line.split("|")[2].strip() for line in table] == list(PACKAGES)
    with open(target) as handle:
        rows = list(csv.DictReader(handle))
    assert [r["controller"] for r in rows] == list(PACKAGES)
    expected = _metrics(simulate_ssp(packages[2], "fig6", stop=2.5))
    assert float(rows[2]["max_error"]) == expected.max_error


def test_cli_compare_keeps_the_other_rows_when_one_system_fails(built):
    packages = [built / "ssp" / "native" / f"{stem}.ssp" for stem in ("EHSForceControl", "EHSForceControl_PI")]
    run = _cli("compare", *packages, "--stop", "2.1", "--set", "controller.eps=0.02")
    assert run.returncode == 1
    lines = [line for line in run.stdout.splitlines() if line.startswith("| EHSForceControl")]
    assert "| HOSMC |" in lines[0] and "failed" not in lines[0]
    assert "failed: controller.eps: controller has no parameter or input 'eps'" in lines[1]


def test_scenario_parameters_of_a_baseline_package_build_its_dataclass(built):
    from ehsfmu.studies.scenarios import scenario_parameters

    for kind, stem in PACKAGES.items():
        chosen = scenario_parameters(built / "ssp" / "native" / f"{stem}.ssp", "saturated")
        assert isinstance(chosen.controller, CONTROLLERS[kind].parameters)
        assert chosen.controller.saturate_output is True
    assert read_ssp(built / "ssp" / "native" / "EHSForceControl_PIOBC.ssp").scenarios == ["fig3", "fig6", "saturated",
                                                                                  "uncertain"]
