"""Tier 3: the controller FMU warns once when the host's step lies outside the range its form was shown to hold.

In every edition (pythonfmu, native FMI 2.0, native FMI 3.0), through the project's master and through
fmpy's own FMU classes (the status doStep returns): one warning naming the range, at the first step, then
silence; none inside the range.
"""
import re
import subprocess
import sys
import warnings

import pytest

from ehsfmu.cosim.master import FmuWarning, simulate_ssp
from ehsfmu.models.sampled_control import VALIDATED_STEPS

pytestmark = pytest.mark.fmu

FOLDERS = {"pythonfmu": "", "native": "native", "fmi3": "fmi3"}


def _package(built, edition, name):
    folder = built / "ssp" / FOLDERS[edition]
    return folder / f"{name}.ssp"


def _warnings_of(package, step, stop, parameters=None):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        simulate_ssp(package, "fig3", parameters, step=step, stop=stop)
    return [str(w.message) for w in caught if issubclass(w.category, FmuWarning)]


@pytest.mark.parametrize("edition", FOLDERS)
def test_the_sampled_design_warns_once_outside_its_range_and_never_inside(built, edition):
    package = _package(built, edition, "EHSForceControl_Sampled")
    low, high = VALIDATED_STEPS["sampled-data"]
    outside = _warnings_of(package, 5e-3, 0.05)
    assert len(outside) == 1
    assert outside[0].startswith("controller: communication step size = 0.005 s lies outside")
    assert f"{low:g} .. {high:g} s" in outside[0]
    assert _warnings_of(package, 1e-3, 0.05) == []


@pytest.mark.parametrize("edition", FOLDERS)
def test_the_papers_law_warns_beyond_the_step_it_holds_at(built, edition):
    package = _package(built, edition, "EHSForceControl")
    high = VALIDATED_STEPS["paper"][1]
    assert _warnings_of(package, 1e-4, 0.01) == []
    beyond = _warnings_of(package, 5e-4, 0.01)
    assert len(beyond) == 1 and f"(paper) was shown to hold: up to {high:g} s" in beyond[0]


def test_the_command_line_prints_the_warning_as_one_line(built):
    package = _package(built, "native", "EHSForceControl_Sampled")
    done = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(package), "--step", "5e-3",
                           "--stop", "0.05"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if "warning" in line]
    assert len(lines) == 1
    assert re.match(r"ehsfmu simulate: warning: controller: communication step size = 0\.005 s lies outside", lines[0])


@pytest.mark.parametrize("version", [2, 3])
def test_do_step_returns_warning_once_then_ok(built, version):
    """fmpy's raw FMI calls: the first doStep at 5 ms returns Warning (1), the next ones OK (0)."""
    from ctypes import byref

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2True
    from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64

    path = built / "fmus" / ("native" if version == 2 else "fmi3") / "HOSMCController.fmu"
    description = read_model_description(str(path))
    common = dict(guid=description.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=description.coSimulation.modelIdentifier, instanceName="warned")
    design = next(v for v in description.modelVariables if v.name == "design").valueReference
    if version == 2:
        fmu = FMU2Slave(**common)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setInteger([design], [1])
        fmu.exitInitializationMode()
        statuses = [fmu.fmi2DoStep(fmu.component, k * 5e-3, 5e-3, fmi2True) for k in range(3)]
    else:
        fmu = FMU3Slave(**common)
        fmu.instantiate()
        fmu.enterInitializationMode(startTime=0.0)
        fmu.setInt32([design], [1])
        fmu.exitInitializationMode()
        flags = [fmi3Boolean() for _ in range(3)]
        last = fmi3Float64()
        statuses = [fmu.fmi3DoStep(fmu.component, k * 5e-3, 5e-3, fmi3Boolean(True), *(byref(f) for f in flags),
                                   byref(last)) for k in range(3)]
    fmu.terminate()
    fmu.freeInstance()
    assert [int(s) for s in statuses] == [1, 0, 0]


#: A host that changes its step: three steps of 0.5 ms, then 1 ms (FMI 2.0, fmpy's raw calls; its default
#: logger prints each message as "[WARNING] ..."): the statuses, then the messages, one a line.
_CHANGING_HOST = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2True

path = sys.argv[1]
description = read_model_description(path)
fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(path), instanceName="changing",
                modelIdentifier=description.coSimulation.modelIdentifier)
fmu.instantiate(loggingOn=True)
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.setInteger([next(v for v in description.modelVariables if v.name == "design").valueReference], [1])
fmu.exitInitializationMode()
statuses, t = [], 0.0
for h in (5e-4, 5e-4, 5e-4, 1e-3, 1e-3):
    statuses.append(int(fmu.fmi2DoStep(fmu.component, t, h, fmi2True)))
    t += h
fmu.terminate()
fmu.freeInstance()
print("statuses", *statuses)
"""


@pytest.mark.parametrize("edition", ["pythonfmu", "native"])
def test_a_host_that_changes_the_step_of_the_sampled_design_is_told_once(built, edition):
    """The design keeps the period, gains and derivative estimates of its first step: a later step that
    differs returns Warning once, naming both steps, in both FMI 2.0 editions (the same text)."""
    path = built / "fmus" / FOLDERS[edition] / "HOSMCController.fmu"
    done = subprocess.run([sys.executable, "-c", _CHANGING_HOST, str(path)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[-1] == "statuses 0 0 0 1 0", done.stdout
    warned = [line for line in lines if line.startswith("[WARNING]")]
    assert len(warned) == 1, done.stdout
    assert "communication step size = 0.001 s differs from the first, 0.0005 s, which the sampled-data design" in \
        warned[0]


def test_the_step_change_warning_is_the_python_text(built):
    """controller_step_warning against HOSMCController_step_warning through the native FMU's log, and the
    paper's law (which makes nothing for its first step) never warns of a change."""
    from ehsfmu.models.parameters import ControllerParameters
    from ehsfmu.models.sampled_control import SampledHOSMC, controller_model, controller_step_warning

    model = SampledHOSMC(ControllerParameters(design=1))
    model.sample(0.0, (1200.0, 0.0, 0.0, 0.0))
    model.advance(5e-4)
    assert controller_step_warning(5e-4, model) is None
    text = controller_step_warning(1e-3, model)
    path = built / "fmus" / "native" / "HOSMCController.fmu"
    done = subprocess.run([sys.executable, "-c", _CHANGING_HOST, str(path)], capture_output=True, text=True,
                          timeout=120)
    assert f"[WARNING] {text}" in done.stdout.splitlines(), done.stdout
    paper = controller_model(ControllerParameters())
    paper.sample(0.0, (1200.0, 0.0, 0.0, 0.0))
    paper.advance(1e-4)
    assert controller_step_warning(1e-4 / 2, paper) is None
