"""Tier 3: the FMI 3.0 packages (ssp/fmi3/, SSP 2.0) through the master equal the native FMI 2.0 and the pythonfmu runs.

Their SSP 1.0 copies (ssp/fmi3/ssp1/) are tested in ``test_ssp1_copies.py``; here only through the command line.
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from ehsfmu.build import SSP1_COPIES
from ehsfmu.cosim.master import CoSimulation, CoSimulationError

PACKAGES = ("EHSForceControl", "EHSForceControl_PIOBC", "EHSForceControl_PI", "EHSForceControlHF",
            "EHSForceControlHF_PIOBC", "EHSForceControlHF_PI")
SCENARIOS = ("fig3", "fig6", "uncertain", "saturated")


def _run(package, scenario, stop=1.0, parameters=None):
    with CoSimulation(package, scenario, parameters) as cosim:
        try:
            return cosim.run(step=1e-4, stop=stop), None
        except CoSimulationError as error:  # the reconstructed PIOBC fails on the HF plant: same in both
            return error.result, str(error)


@pytest.mark.fmu
@pytest.mark.parametrize("package", PACKAGES)
def test_every_scenario_on_fmi3_equals_the_native_fmi2_run(built, fmi3, package):
    for scenario in SCENARIOS:
        (three, failure3), (two, failure2) = (_run(fmi3 / f"{package}.ssp", scenario),
                                              _run(built / "ssp" / "native" / f"{package}.ssp", scenario))
        assert failure3 == failure2 and len(three) == len(two) > 1, (scenario, failure3, failure2)
        assert three.dtype.names == two.dtype.names
        assert np.abs(three["plant.F"] - two["plant.F"]).max() <= 1e-9, scenario
        assert three.tobytes() == two.tobytes(), scenario  # in fact bit-identical


@pytest.mark.fmu
def test_fig3_on_fmi3_equals_the_pythonfmu_run(built, fmi3):
    three, _ = _run(fmi3 / "EHSForceControl.ssp", "fig3", stop=2.0)
    python, _ = _run(built / "ssp" / "EHSForceControl.ssp", "fig3", stop=2.0)
    assert three.dtype.names == python.dtype.names
    assert three.tobytes() == python.tobytes()  # the three editions are bit-identical (docs/editions.md)


@pytest.mark.fmu
def test_simulate_on_fmi3_prints_the_native_result_and_reports_bad_values_in_one_line(built, fmi3):
    def simulate(package, *extra):
        return subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(package), "--scenario", "fig3",
                               "--stop", "3", *extra], capture_output=True, text=True)

    three, two = simulate(fmi3 / "EHSForceControl.ssp"), simulate(built / "ssp" / "native" / "EHSForceControl.ssp")
    assert three.returncode == two.returncode == 0
    assert three.stdout.splitlines()[-1] == two.stdout.splitlines()[-1]
    copy = simulate(built / "ssp" / SSP1_COPIES["fmi3"] / "EHSForceControl.ssp")  # the same FMUs as SSP 1.0
    assert copy.returncode == 0 and copy.stdout.splitlines()[-1] == three.stdout.splitlines()[-1], copy.stderr
    bad = simulate(fmi3 / "EHSForceControl.ssp", "--set", "plant.L0=1")  # in its field's range, refused by the plant
    assert bad.returncode == 1 and bad.stderr.count("\n") == 1
    assert ("plant failed in exitInitializationMode at t = 0 s: L0 = 1.0 is invalid: allowed range -0.12501 < L0 < "
            "0.125086 m (both chamber volumes positive)") in bad.stderr


@pytest.mark.fmu
def test_the_fmi3_packages_validate_against_the_ssp2_schemas_and_read_in_every_scenario(fmi3):
    import zipfile
    from pathlib import Path

    from lxml import etree

    from ehsfmu.cosim.ssp import read_ssp

    schema = etree.XMLSchema(file=str(Path(__file__).with_name("data") / "ssp2" / "SystemStructureDescription.xsd"))
    for package in PACKAGES:
        with zipfile.ZipFile(fmi3 / f"{package}.ssp") as archive:
            ssd = etree.fromstring(archive.read("SystemStructure.ssd"))
        assert ssd.get("version") == "2.0" and schema.validate(ssd), (package, str(schema.error_log))
        for scenario in SCENARIOS:
            assert read_ssp(fmi3 / f"{package}.ssp", scenario).scenario == scenario
