"""The PIOBC packages run to their stop in Jacobi engines; the paper's gains stay reproducible, named.

Jacobi stepping (our ``--algorithm jacobi``, libcosim, OMSimulator, fmpy's ``simulate_ssp``) adds a step
of delay at every connection of the loop (two with the sensor). The reconstructed PIOBC with the paper's
gains cannot hold it; the packages bind the gains ``ehsfmu tune`` found at 1e-4 s instead
(:mod:`ehsfmu.studies.piobc_sets`), and carry the paper's set as ``resources/<scenario>/PIOBC_paper.ssv``.
"""
from __future__ import annotations

import re
import subprocess
import sys
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from ehsfmu.cosim.libcosim_engine import libcosim_available, simulate_ssp_libcosim
from ehsfmu.cosim.master import CoSimulationError, simulate_ssp
from ehsfmu.cosim.ssp import read_parameter_file, read_ssp
from ehsfmu.studies.baselines import tuned_piobc
from ehsfmu.studies.metrics import tracking_metrics
from ehsfmu.studies.piobc_sets import PAPER_FIELDS, paper_piobc
from sizes import sized

pytestmark = pytest.mark.fmu

STEMS = ("EHSForceControl_PIOBC", "EHSForceControlHF_PIOBC")
SCENARIOS = ("fig3", "fig6", "uncertain", "saturated")
PAPER_FILE = {"EHSForceControl_PIOBC": "PIOBC_paper.ssv", "EHSForceControlHF_PIOBC": "PIOBC_HF_paper.ssv"}
BOUND = {"EHSForceControl_PIOBC": "PIOBC.ssv", "EHSForceControlHF_PIOBC": "PIOBC_HF.ssv"}
MAX_ERROR = re.compile(r"^max \|e\| after 2 s = (\S+) N", re.M)
needs_libcosim = pytest.mark.skipif(not libcosim_available(), reason="libcosimpy is not installed")


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", *map(str, args)], capture_output=True,
                          text=True, timeout=600)


def _max_error(result) -> float:
    return tracking_metrics(result["time"], result["reference.F_ref"], result["plant.F"],
                            result["controller.Vin"]).max_error


def _value(value):
    """A parameter's value, from a set's text or a Python value: a bool or a float."""
    if isinstance(value, str) and value in ("true", "false"):
        return value == "true"
    return value if isinstance(value, bool) else float(value)


# --- the parameter sets -------------------------------------------------------------------

@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("bound", BOUND.values())
def test_the_bound_set_is_the_tuned_piobc_limited_to_the_valve(root, scenario, bound):
    values = {name: value for name, (_, value) in read_ssp_set(root / "ssp" / scenario / bound).items()}
    tuned = {name.split(".", 1)[1]: value for name, value in tuned_piobc(1e-4).items()}
    assert {name: _value(values[name]) for name in tuned} == {name: _value(value) for name, value in tuned.items()}
    assert _value(values["saturate_output"]) is True and _value(values["Vmax"]) == 10.0
    assert "PIOBC" in ET.parse(root / "ssp" / scenario / bound).getroot().get("description")


def read_ssp_set(path):
    from fmpy.ssp.ssd import read_ssv

    return {p.name: (p.type, p.value) for p in read_ssv(str(path)).parameters}


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("stem", STEMS)
def test_the_papers_set_of_every_scenario_is_the_fmus_defaults(root, scenario, stem):
    values = read_parameter_file(root / "ssp" / scenario / PAPER_FILE[stem])
    limited = stem.startswith("EHSForceControlHF") or scenario == "saturated"
    assert list(values) == [f"controller.{name}" for name in PAPER_FIELDS]
    assert {name: _value(value) for name, value in values.items()} == paper_piobc(limited)
    assert paper_piobc()["controller.k1"] == 1.5 and paper_piobc()["controller.control_time_unit"] == 0.06


@pytest.mark.parametrize("stem", STEMS)
def test_the_package_says_what_the_papers_gains_do_under_jacobi(root, stem):
    description = ET.parse(root / "ssp" / f"{stem}.ssd").getroot().get("description")
    assert "Jacobi" in description and "paper's gains" in description
    assert "resources/SCENARIO/PIOBC_paper.ssv" in description and PAPER_FILE[stem] in description
    assert "0.2205 s" in description and "parameter_set" in description  # fmpy's simulate_ssp: no bindings


# --- Jacobi through the command line --------------------------------------------------------

def _documented(root) -> dict:
    """docs/baselines.md's table of the PIOBC packages: ``{(stem, scenario): (Gauss-Seidel, Jacobi)}`` as printed."""
    page = (root / "docs" / "baselines.md").read_text()
    rows = re.findall(r"^\| `(\w+)\.ssp`, (\w+) \| (\S+) \| (\S+) \|$", page, re.M)
    return {(stem, scenario): (gauss_seidel, jacobi) for stem, scenario, gauss_seidel, jacobi in rows}


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("stem", STEMS)
def test_every_piobc_package_runs_to_its_stop_under_jacobi_as_the_baselines_page_says(root, built, stem, scenario):
    package = built / "ssp" / "native" / f"{stem}.ssp"
    printed = {}
    for algorithm in ("jacobi", "gauss-seidel"):
        run = _cli(package, "--scenario", scenario, "--algorithm", algorithm)
        assert run.returncode == 0, run.stderr
        assert f"100000 steps of 0.0001 s, {algorithm}" in run.stdout  # the SSD's 10 s at its step
        printed[algorithm] = MAX_ERROR.search(run.stdout).group(1)
    assert _documented(root)[(stem, scenario)] == (printed["gauss-seidel"], printed["jacobi"])


@pytest.mark.parametrize("edition", ["", "fmi3"])
def test_the_other_editions_run_it_under_jacobi_past_where_the_papers_gains_fail(built, edition):
    package = built / "ssp" / edition / "EHSForceControl_PIOBC.ssp"
    stop = 10.0 if edition else sized(0.5, 10.0)  # the pythonfmu FMUs step in Python
    run = _cli(package, "--scenario", "fig3", "--algorithm", "jacobi", "--stop", stop)
    assert run.returncode == 0, run.stderr


@pytest.mark.parametrize("step, failure", [(1e-4, "0.2205"), (2.5e-5, "0.50305")])
def test_the_papers_gains_fail_under_jacobi_where_the_description_says(built, step, failure):
    package = built / "ssp" / "native" / "EHSForceControl_PIOBC.ssp"
    try:
        simulate_ssp(package, "fig3", paper_piobc(), step=step, stop=1.0, algorithm="jacobi")
    except CoSimulationError as error:
        assert error.time == pytest.approx(float(failure), abs=step / 2)
        assert "ChamberVolumeError" in str(error)
    else:
        raise AssertionError("the paper's gains ran under Jacobi")


# --- the paper's set reproduces its Gauss-Seidel numbers -------------------------------------

def test_the_papers_file_is_what_the_studies_set(built, root):
    """``--parameters .../PIOBC_paper.ssv`` and :func:`paper_piobc` give the same run, and not the default's."""
    package = built / "ssp" / "native" / "EHSForceControl_PIOBC.ssp"
    from_file = simulate_ssp(package, "fig3", read_parameter_file(root / "ssp" / "fig3" / "PIOBC_paper.ssv"), stop=2.5)
    explicit = simulate_ssp(package, "fig3", paper_piobc(), stop=2.5)
    np.testing.assert_array_equal(from_file["plant.F"], explicit["plant.F"])
    default = simulate_ssp(package, "fig3", stop=2.5)
    assert _max_error(explicit) > 100.0 * _max_error(default)


def test_the_papers_gains_in_gauss_seidel_are_the_figures_row(built, root):
    """The figures' PIOBC rows set the paper's gains, so their numbers (the README's) do not move."""
    from ehsfmu.studies.figures import figure_jobs

    native = built / "ssp" / "native"
    jobs = figure_jobs(native / "EHSForceControl.ssp", step=1e-4, stop=10.0)
    assert jobs["fig3 co-simulation, PIOBC"].parameters == paper_piobc()
    assert jobs["fig3 co-simulation, HF plant, PIOBC"].parameters == paper_piobc(limited=True)
    run = _cli(native / "EHSForceControl_PIOBC.ssp", "--scenario", "fig3", "--parameters",
               root / "ssp" / "fig3" / "PIOBC_paper.ssv")
    assert run.returncode == 0, run.stderr
    assert MAX_ERROR.search(run.stdout).group(1) == "108.7"  # README: "never (PIOBC 108.7 N)"


# --- libcosim ------------------------------------------------------------------------------

@needs_libcosim
@pytest.mark.parametrize("stem", STEMS)
def test_libcosim_runs_every_piobc_package_to_its_stop_as_the_jacobi_master(built, stem):
    package = built / "ssp" / "native" / f"{stem}.ssp"
    stop = read_ssp(package).stop_time
    theirs = simulate_ssp_libcosim(package, "fig3")
    assert theirs["time"][-1] == pytest.approx(stop, abs=1e-9)
    ours = simulate_ssp(package, "fig3", algorithm="jacobi")
    np.testing.assert_array_equal(theirs["time"], ours["time"])
    force = ours["plant.F"][1:]
    fraction = np.sqrt(np.mean((force - theirs["plant.F"][1:]) ** 2)) / np.sqrt(np.mean(force ** 2))
    assert fraction < 1e-10, fraction
    assert _max_error(theirs) == pytest.approx(_max_error(ours), rel=1e-6)
