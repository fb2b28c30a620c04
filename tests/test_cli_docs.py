"""What the docs show a new user, run as they show it: the Python API example and the figures they state."""
from __future__ import annotations

import csv
import re

import numpy as np
import pytest

from ehsfmu.fmi.pythonfmu_edition import FMU_SCRIPTS

pytestmark = pytest.mark.fmu


def _blocks(page: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", page, re.S | re.M)


def test_the_python_api_example_runs_and_prints_what_the_page_shows(root, built, tmp_path, monkeypatch, capsys):
    page = (root / "docs" / "python-api.md").read_text()
    (code,), (shown,) = _blocks(page, "python"), _blocks(page, "text")
    (tmp_path / "ssp").symlink_to(built / "ssp")  # the page's paths, relative to the project folder
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(code, "docs/python-api.md", "exec"), namespace)
    assert capsys.readouterr().out == shown
    with open(tmp_path / "run.csv") as handle:
        rows = list(csv.reader(handle))
    assert len(rows) == 1 + namespace["written"].rows == 1 + 10001
    assert rows[0][:2] == ["time", "reference.F_ref"] and float(rows[-1][0]) == pytest.approx(10.0)
    in_memory, streamed = namespace["metrics"], namespace["streamed"].metrics
    assert in_memory.max_error <= 0.01  # the integral variant's bound on the realistic actuator
    assert streamed.max_error == pytest.approx(in_memory.max_error, rel=1e-12)


def test_fmpy_simulate_ssp_discards_the_piobc_package_at_its_step_and_a_quarter_and_runs_it_at_a_tenth(built):
    from fmpy.ssp.simulation import simulate_ssp as fmpy_simulate_ssp

    package = str(built / "ssp" / "native" / "EHSForceControl_PIOBC.ssp")
    for step in (1e-4, 2.5e-5):  # Jacobi, with the sensor's step of delay too
        with pytest.raises(Exception, match="discard"):
            fmpy_simulate_ssp(package, stop_time=1.0, step_size=step)
    result = fmpy_simulate_ssp(package, stop_time=1.0, step_size=1e-5)
    # fmpy adds its steps up: 100000 or 100001 rows, to 1 s within a step
    assert result["time"][-1] == pytest.approx(1.0, abs=1.5e-5) and np.all(np.isfinite(result["plant.F"]))


def test_the_cross_check_replay_differs_by_what_the_page_states(root, built):
    """fmpy's simulate_fmu replaying the cross-check inputs of every native FMU: the largest difference
    from the references, and where it is, as docs/import-into-other-tools.md states them."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    page = (root / "docs" / "import-into-other-tools.md").read_text()
    stated = re.search(r"differs from the references by at most (\S+) \((\w+)'s `(\w+)`", page)
    worst = (0.0, None, None)
    for name in FMU_SCRIPTS:
        folder = built / "fmus" / "cross-check" / name
        options = dict(line.split(", ") for line in (folder / f"{name}_ref.opt").read_text().splitlines())
        reference = read_csv(str(folder / f"{name}_ref.csv"))
        inputs = folder / f"{name}_in.csv"
        result = simulate_fmu(str(built / "fmus" / "native" / f"{name}.fmu"), start_time=float(options["StartTime"]),
                              stop_time=float(options["StopTime"]), output_interval=float(options["StepSize"]),
                              input=read_csv(str(inputs)) if inputs.exists() else None,
                              output=list(reference.dtype.names[1:]))
        for column in reference.dtype.names[1:]:
            worst = max(worst, (float(np.abs(result[column] - reference[column]).max()), name, column))
    assert (float(f"{worst[0]:.3g}"), worst[1], worst[2]) == (float(stated[1]), stated[2], stated[3])


# --- what an importer meets: the import pages -----------------------------------------------------

def _importer_loop(folder, step: float, stop: float, parameters: dict) -> dict:
    """A hand-written fmpy loop as an importer writes it: the native EHSPlant and HOSMCController alone, only
    F_meas and F_ref set before each doStep (fig3's reference), Vin to the plant after it."""
    import math

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    def slave(name):
        description = read_model_description(str(folder / f"{name}.fmu"))
        fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(folder / f"{name}.fmu")),
                        modelIdentifier=description.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        return fmu, {v.name: v for v in description.modelVariables}

    (plant, at_plant), (controller, at_controller) = slave("EHSPlant"), slave("HOSMCController")
    for name, value in parameters.items():
        variable = at_controller[name]
        setter = {"Integer": controller.setInteger, "Boolean": controller.setBoolean}.get(variable.type,
                                                                                          controller.setReal)
        setter([variable.valueReference], [value])
    for fmu in (plant, controller):
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    inputs = [at_controller["F_meas"].valueReference, at_controller["F_ref"].valueReference]
    force, errors, voltages = plant.getReal([at_plant["F"].valueReference])[0], [], []
    steps = round(stop / step)
    try:
        for k in range(steps + 1):
            t = k * step
            reference = 1200.0 + 200.0 * math.sin(2.0 * t)
            errors.append(reference - force)
            if k == steps:
                break
            controller.setReal(inputs, [force, reference])
            controller.doStep(t, step)
            voltages.append(controller.getReal([at_controller["Vin"].valueReference])[0])
            plant.setReal([at_plant["Vin"].valueReference], [voltages[-1]])
            plant.doStep(t, step)
            force = plant.getReal([at_plant["F"].valueReference])[0]
    except Exception:  # the plant's fmi2Discard, as fmpy raises it
        return {"failed_at": t}
    finally:
        for fmu in (plant, controller):
            fmu.terminate()
            fmu.freeInstance()
    time, errors, voltages = np.arange(steps + 1) * step, np.abs(errors), np.array(voltages)
    return {"max_error": errors[time >= 2.0].max(), "peak_vin": np.abs(voltages).max(),
            "travel": np.abs(np.diff(voltages[time[:-1] >= 2.0])).sum()}


def test_the_import_pages_lead_with_design_1_and_state_what_an_importers_loop_measures(root, built):
    folder = built / "fmus" / "native"
    sampled = _importer_loop(folder, 1e-3, 10.0, {"design": 1, "saturate_output": True})
    unlimited = _importer_loop(folder, 1e-3, 10.0, {"design": 1})
    paper = _importer_loop(folder, 1e-3, 10.0, {})
    assert sampled["peak_vin"] <= 10.0 and "failed_at" in paper
    editions, importing = (" ".join((root / "docs" / name).read_text().split())
                           for name in ("editions.md", "import-into-other-tools.md"))
    for page in (editions, importing):
        assert f"max |e| after 2 s = {sampled['max_error']:.2g} N with the valve within ±10 V" in page
        assert f"at 1 ms the plant fails at t = {paper['failed_at']:.4g} s" in page
        assert "`design = 1`" in page and "needs only `F_meas` and `F_ref`" in page
    assert f"(TV(Vin) after 2 s {sampled['travel']:.3g} V)" in editions
    assert f"design 1 asks up to {unlimited['peak_vin']:.3g} V in the first step" in editions
    assert importing.index("## At the importer's step") < importing.index("## The pythonfmu FMUs in a host")


def test_the_value_references_of_the_import_table_are_the_native_fmus(root, built):
    from fmpy import read_model_description

    variables = {v.name: v for v in read_model_description(str(built / "fmus" / "native" /
                                                                "HOSMCController.fmu")).modelVariables}
    section = (root / "docs" / "editions.md").read_text().split("## Importing the native controller")[1]
    rows = re.findall(r"^\| `(\w+)` \| (\d+) \| (\w+) \|", section, re.M)
    assert {name for name, _, _ in rows} >= {"F_meas", "F_ref", "Vin", "design", "saturate_output", "Vmax"}
    for name, reference, causality in rows:
        assert (int(reference), causality) == (variables[name].valueReference, variables[name].causality), name


def test_the_piobc_package_runs_under_jacobi_and_its_papers_gains_fail_where_the_import_page_says(root, built):
    """The package binds the gains tuned at 1e-4 s (they run in every engine); the paper's set, applied from its
    file, fails under Jacobi at the times the page gives."""
    import subprocess
    import sys

    page = " ".join((root / "docs" / "import-into-other-tools.md").read_text().split())
    package = built / "ssp" / "native" / "EHSForceControl_PIOBC.ssp"
    paper = ("--parameters", root / "ssp" / "fig3" / "PIOBC_paper.ssv")

    def simulate(*args):
        return subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(package), *map(str, args)],
                              capture_output=True, text=True, timeout=900)

    failures = []
    for step in (1e-4, 2.5e-5):
        run = simulate(*paper, "--algorithm", "jacobi", "--step", step, "--stop", 1)
        assert run.returncode == 1 and "plant failed in doStep" in run.stderr, run.stderr
        failures.append(re.search(r"at t = (\S+) s", run.stderr)[1])
    assert f"at h = 1e-4 s the plant leaves the chamber volumes' range at t = {failures[0]} s, at 2.5e-5 s at " \
           f"{failures[1]} s" in page
    errors = {}
    for label, options in (("jacobi", ("--algorithm", "jacobi")), ("gauss-seidel", ()),
                           ("libcosim", ("--engine", "libcosim"))):
        run = simulate(*options)
        assert run.returncode == 0, run.stderr
        errors[label] = re.search(r"max \|e\| after 2 s = (\S+) N", run.stdout)[1]
    assert errors["libcosim"] == errors["jacobi"]
    assert f"max |e| after 2 s {errors['jacobi']} N on fig3 (Gauss-Seidel: {errors['gauss-seidel']} N)" in page
