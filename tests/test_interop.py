"""Tier 3: the artefacts in other tools — SSP schemas, libcosim, fmpy's SSP runner, a C host, cross-check."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest

from ehsfmu.fmi.pythonfmu_edition import FMU_SCRIPTS, STATUS_LAYER_INNER
from ehsfmu.cosim.libcosim_engine import libcosim_available, simulate_ssp_libcosim
from ehsfmu.cosim.master import simulate_ssp
from ehsfmu.cosim.ssp import read_ssp
from doc_numbers import printed_interval
from sizes import sized

pytestmark = pytest.mark.fmu

PACKAGES = ("EHSForceControl", "EHSForceControl_PIOBC", "EHSForceControl_PI")
needs_libcosim = pytest.mark.skipif(not libcosim_available(), reason="libcosimpy is not installed")


# --- SSP conformance ----------------------------------------------------------------------

def _schema(name):
    import fmpy
    from lxml import etree

    folder = Path(fmpy.__file__).parent / "ssp" / "schema"
    return etree.XMLSchema(etree.parse(str(folder / name)))


def test_every_ssd_and_ssv_validates_against_the_ssp_1_0_schemas(root):
    from lxml import etree

    ssd_schema = _schema("SystemStructureDescription.xsd")
    ssv_schema = _schema("SystemStructureParameterValues.xsd")
    documents = sorted((root / "ssp").glob("*.ssd")) + sorted((root / "ssp").glob("*/*.ssv"))
    # eight SSDs; per scenario eight sets (the sensor's included), the two HF controller sets, the two
    # sampled-data sets and the two PIOBC paper's sets
    assert len(documents) == 8 + 4 * 14
    for path in documents:
        schema = ssd_schema if path.suffix == ".ssd" else ssv_schema
        document = etree.parse(str(path))
        assert schema.validate(document), f"{path.relative_to(root)}: {schema.error_log}"


def test_a_schema_violation_is_detected(root, tmp_path):
    from lxml import etree

    broken = (root / "ssp" / "EHSForceControl.ssd").read_text().replace('kind="input"', 'kind="sideways"', 1)
    assert not _schema("SystemStructureDescription.xsd").validate(etree.fromstring(broken.encode()))


def test_every_scenario_has_a_parameter_set_for_every_binding(built):
    for stem in PACKAGES:
        package = built / "ssp" / f"{stem}.ssp"
        with zipfile.ZipFile(package) as archive:
            names = set(archive.namelist())
        system = read_ssp(package)
        for scenario in system.scenarios:
            chosen = read_ssp(package, scenario)
            assert all(c.parameters for c in chosen.components), (stem, scenario)
        assert {f"resources/{s}/{c}.ssv" for s in system.scenarios
                for c in ("reference", "plant", "disturbance")} <= names


# --- FMU state ----------------------------------------------------------------------------

def _instantiate(built, name):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = str(built / "fmus" / f"{name}.fmu")
    description = read_model_description(path)
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(path),
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return description, fmu


STATE_CASES = {
    "EHSPlant": ({"Vin": 3.0}, ["F", "dF", "Fh", "P1", "P2"]),
    "EHSPlantHF": ({"Vin": 3.0}, ["F", "dF", "Fh", "P1", "P2", "xv"]),
    "HOSMCController": ({"F_ref": 1200.0, "dF_ref": 400.0, "d3F_ref": -1600.0}, ["Vin", "xhat1", "xhat2", "xhat3", "s"]),
    "PIOBCController": ({"F_ref": 1200.0, "dF_ref": 400.0}, ["Vin", "xhat1", "xhat2", "xhat3", "sigma"]),
    "PIController": ({"F_ref": 1200.0}, ["Vin", "e", "integral"]),
    "ForceReference": ({}, ["F_ref", "dF_ref"]),
    "DisturbanceSource": ({}, ["d1", "d2"]),
    "LoadCell": ({"F": 0.0}, ["F_meas", "noise"]),
}


@pytest.mark.parametrize("name", FMU_SCRIPTS)
def test_get_and_set_fmu_state_rolls_back_every_internal_state(built, name):
    description, fmu = _instantiate(built, name)
    assert description.coSimulation.canGetAndSetFMUstate
    refs = {v.name: v.valueReference for v in description.modelVariables}
    inputs, outputs = STATE_CASES[name]
    h = 1e-4

    def steps(first, count):
        rows = []
        for k in range(first, first + count):
            values = dict(inputs)
            if "F_ref" in inputs and name != "ForceReference":
                values["F_meas"] = 5.0 * k
            if name == "LoadCell":
                values["F"] = 5.0 * k
            fmu.setReal([refs[n] for n in values], list(values.values()))
            fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            rows.append(fmu.getReal([refs[n] for n in outputs]))
        return rows

    steps(0, 40)
    state = fmu.getFMUstate()
    first = steps(40, 30)
    later = steps(70, 5)
    fmu.setFMUstate(state)
    again = steps(40, 30)
    fmu.freeFMUstate(state)
    assert again == first
    assert later[0] != first[0]
    fmu.terminate()


# --- libcosim -----------------------------------------------------------------------------

#: docs/import-into-other-tools.md: on fig3 libcosim's force is the master's Jacobi run's to rounding, a fraction
#: of the RMS of F below these bounds (measured over (0, 5] s: 9.0e-15, 9.4e-16, 2.9e-11 for the PIOBC at
#: h = 1.25e-5 s; ten times that, as rounding differs with the run's length); it differs from the default
#: Gauss-Seidel run by LIBCOSIM_GAUSS_SEIDEL of the RMS of F, by LIBCOSIM_GAUSS_SEIDEL_LARGEST N at most (HOSMC).
LIBCOSIM_JACOBI_BOUND = {"EHSForceControl": 1e-13, "EHSForceControl_PI": 1e-14, "EHSForceControl_PIOBC": 1e-10}
LIBCOSIM_GAUSS_SEIDEL = "4.4e-4"
LIBCOSIM_GAUSS_SEIDEL_LARGEST = "2.06"
DOCS_HORIZON = 5.0


def _energy(x) -> float:
    return float(np.sqrt(np.sum(np.asarray(x) ** 2)))


def _check_against_the_docs(difference, force, stated: str, stop: float, force_over_the_docs_horizon) -> None:
    """The difference of two runs' forces against the docs' fraction of the RMS of F over (0, 5] s.

    At the docs' horizon: the fraction, to the digits printed (half a unit of the last one). Over
    a shorter run (the reduced size): the sum of squares of the difference over (0, T] is part of
    that over (0, 5], which the docs bound by (stated)^2 times the sum of squares of F over (0, 5]
    (``force_over_the_docs_horizon``, the same run to 5 s): the shorter run's difference can only be
    smaller, so the bound is the docs' own and no looser.
    """
    low, high = printed_interval(stated)
    if stop == DOCS_HORIZON:
        fraction = np.sqrt(np.mean(difference ** 2)) / np.sqrt(np.mean(force ** 2))
        assert low <= fraction < high, (fraction, stated)
    else:
        assert _energy(difference) < high * _energy(force_over_the_docs_horizon()), stated


@needs_libcosim
@pytest.mark.parametrize("stem", PACKAGES)
def test_libcosim_runs_every_package_and_matches_the_jacobi_master(built, stem):
    """To rounding (docs: 9.0e-15, 9.4e-16, 2.9e-11 of the RMS of F), and 4.4e-4 from Gauss-Seidel.

    Both engines step the same FMUs with the same Jacobi scheme, and both initialize with FMI's
    ordinary sequence, the outputs read in initialization mode: what is left comes from libcosim's
    times, kept in integer nanoseconds, which put the reference one or two ulps off ours and the loop
    carries that. (Before the FMUs computed their outputs in initialization mode, libcosim started the
    plant with Vin = 0 and differed by 7.4e-5 of the RMS, 0.44 N at most.)
    """
    package = built / "ssp" / f"{stem}.ssp"
    # Jacobi adds a step of delay at each of the loop's connections; PIOBC diverges with them at the packages'
    # 1e-4 s (and, with the sensor's, at 2.5e-5 s). The pythonfmu FMUs step in Python (~50 us a step in each
    # engine): 1e4 steps of each at the reduced size.
    step = 1.25e-5 if stem == "EHSForceControl_PIOBC" else None
    stop = sized(0.125 if stem == "EHSForceControl_PIOBC" else 1.0, DOCS_HORIZON)
    ours = simulate_ssp(package, "fig3", stop=stop, step=step, algorithm="jacobi")
    theirs = simulate_ssp_libcosim(package, "fig3", stop=stop, step=step)
    assert theirs.dtype.names == ours.dtype.names
    assert np.all(np.isnan(theirs[0].tolist()[1:]))
    np.testing.assert_array_equal(theirs["time"], ours["time"])
    force, reference = ours["plant.F"][1:], theirs["plant.F"][1:]
    fraction = np.sqrt(np.mean((force - reference) ** 2)) / np.sqrt(np.mean(force ** 2))
    assert fraction < LIBCOSIM_JACOBI_BOUND[stem], fraction
    if stem == "EHSForceControl":
        # the same package's native FMUs (bit for bit the pythonfmu ones, test_native_fmus) to the docs' 5 s
        native = built / "ssp" / "native" / f"{stem}.ssp"
        gauss_seidel = simulate_ssp(package, "fig3", stop=stop)["plant.F"][1:]
        _check_against_the_docs(gauss_seidel - reference, gauss_seidel, LIBCOSIM_GAUSS_SEIDEL, stop,
                                lambda: simulate_ssp(native, "fig3", stop=DOCS_HORIZON)["plant.F"][1:])
        low, high = printed_interval(LIBCOSIM_GAUSS_SEIDEL_LARGEST)  # at t = 0.1532 s, inside every run here
        assert low <= np.abs(gauss_seidel - reference).max() < high
    # libcosim's times are ours to an ulp: the reference to two ulps (4.2e-16 relative at most, measured)
    np.testing.assert_allclose(theirs["reference.F_ref"][1:], ours["reference.F_ref"][1:], rtol=4.5e-16, atol=0)


@needs_libcosim
def test_libcosim_applies_another_scenario_and_overrides(built):
    package = built / "ssp" / "EHSForceControl.ssp"
    run = simulate_ssp_libcosim(package, "fig6", {"disturbance.d1_amplitude": "5"}, stop=0.01)
    time = run["time"][1:]
    np.testing.assert_allclose(run["reference.F_ref"][1:], 1000.0 + 300.0 * np.sin(5.0 * time), rtol=1e-12)
    np.testing.assert_allclose(run["disturbance.d1"][1:], 5.0 * np.cos(time), rtol=1e-12)


@needs_libcosim
def test_cli_simulates_with_libcosim(built, tmp_path):
    target = tmp_path / "run.csv"
    run = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(built / "ssp" / "EHSForceControl.ssp"),
                          "--engine", "libcosim", "--stop", "0.05", "--output", str(target)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "jacobi (libcosim)" in run.stdout
    assert target.read_text().splitlines()[0].startswith("time,reference.F_ref")
    bad = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(built / "ssp" / "EHSForceControl.ssp"),
                          "--engine", "libcosim", "--algorithm", "gauss-seidel"], capture_output=True, text=True)
    assert bad.returncode == 1 and "libcosim's fixed-step algorithm is jacobi" in bad.stderr


@needs_libcosim
def test_a_bad_parameter_under_libcosim_is_one_clear_error_not_an_abort(built, tmp_path):
    # libcosimpy itself aborts the process when fmi2ExitInitializationMode returns fmi2Error
    run = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(built / "ssp" / "EHSForceControl.ssp"),
                          "--engine", "libcosim", "--set", "plant.L0=1", "--stop", "0.01"],
                         capture_output=True, text=True)
    # (a value outside its field's own range never gets this far: the command line refuses it, exit 2)
    assert run.returncode == 1, run.stderr
    lines = run.stderr.strip().splitlines()
    assert lines[-1] == ("ehsfmu simulate: error: plant failed in exitInitializationMode at t = 0 s: "
                         "L0 = 1.0 is invalid: allowed range -0.12501 < L0 < 0.125086 m (both chamber volumes positive)")
    assert "Traceback" not in run.stderr


# --- fmpy's own SSP runner ----------------------------------------------------------------

@pytest.mark.parametrize("stem", PACKAGES)
def test_fmpy_simulate_ssp_loads_and_runs_every_package(built, stem):
    from fmpy.ssp.simulation import simulate_ssp as fmpy_simulate_ssp

    result = fmpy_simulate_ssp(str(built / "ssp" / f"{stem}.ssp"), stop_time=0.01, step_size=1e-4)
    names = result.dtype.names
    assert {"reference.F_ref", "plant.F", "controller.Vin"} <= set(names)
    assert len(result) >= 100 and np.all(np.isfinite(result["plant.F"]))
    # It ignores the SSD's parameter bindings: the disturbance runs with the FMU's defaults.
    assert np.abs(result["disturbance.d1"]).max() > 0.0


# --- a non-Python host ----------------------------------------------------------------------

def _layer_in(fmu: Path) -> bool:
    with zipfile.ZipFile(fmu) as archive:
        return f"binaries/linux64/{STATUS_LAYER_INNER}" in archive.namelist()


@pytest.fixture(scope="module")
def c_host(tmp_path_factory, root):
    """The C host of tests/c_host, compiled with the system compiler."""
    import fmpy

    if shutil.which("gcc") is None:
        pytest.skip("needs gcc")
    host = tmp_path_factory.mktemp("c_host") / "fmi2_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-O1", "-std=c99", "-D_POSIX_C_SOURCE=200809L", f"-I{headers}", "-o", str(host),
                    str(root / "tests" / "c_host" / "fmi2_host.c"), "-ldl"], check=True)
    return host


def _c_host_command(c_host, fmu: Path, folder: Path, inputs, outputs, parameters=None):
    from fmpy import read_model_description

    description = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    zipfile.ZipFile(fmu).extractall(folder)
    library = folder / "binaries" / "linux64" / f"{description.coSimulation.modelIdentifier}.so"
    command = [str(c_host), str(library), description.guid, (folder / "resources").as_uri(), "1e-4",
               ",".join(str(refs[n]) for n in inputs), ",".join(str(refs[n]) for n in outputs)]
    if parameters:
        command.append(",".join(f"{refs[n]}={v!r}" for n, v in parameters.items()))
    return command


def _without_python_environment():
    """The environment of a host that knows nothing of Python."""
    return {k: v for k, v in os.environ.items()
            if not k.startswith(("PYTHON", "VIRTUAL_ENV", "EHSFMU_")) and k != "LD_PRELOAD"}


CONTROLLER_IN = ["F_meas", "F_ref", "dF_ref", "d2F_ref", "d3F_ref"]


def test_a_c_host_without_python_reproduces_the_python_host_controller_output(built, c_host, tmp_path):
    fmu = built / "fmus" / "HOSMCController.fmu"
    assert _layer_in(fmu), "the build machine has a C compiler: the FMU's binary must be the status layer"
    outputs = ["Vin", "xhat1", "xhat2", "xhat3", "s"]
    python_host = simulate_ssp(built / "ssp" / "EHSForceControl.ssp", "fig3", stop=0.3)
    feed = "\n".join(" ".join(repr(float(python_host[f"controller.{n}"][k])) for n in CONTROLLER_IN)
                     for k in range(len(python_host)))
    command = _c_host_command(c_host, fmu, tmp_path / "fmu", CONTROLLER_IN, outputs)
    # No LD_PRELOAD, no PYTHONPATH: the FMU loads its Python runtime and finds numpy itself.
    run = subprocess.run(command, input=feed, capture_output=True, text=True, env=_without_python_environment())
    assert run.returncode == 0, run.stderr
    got = np.array([[float(x) for x in line.split(",")] for line in run.stdout.split()])
    expected = np.column_stack([python_host[f"controller.{n}"] for n in outputs])
    assert got.shape == expected.shape
    # bit for bit, as docs/import-into-other-tools.md states: the host prints %.17g, which reads back
    # to the same double, and both hosts drive the same FMU binary with the same inputs
    assert got.tobytes() == expected.tobytes()


def test_a_c_host_gets_fmi2error_with_the_message_for_a_bad_parameter_and_a_nan_input(built, c_host, tmp_path):
    fmu = built / "fmus" / "HOSMCController.fmu"
    feed = "0 1200 0 0 0\n" * 3
    env = _without_python_environment()
    bad = _c_host_command(c_host, fmu, tmp_path / "a", CONTROLLER_IN, ["Vin"], {"eps": -0.01})
    run = subprocess.run(bad, input=feed, capture_output=True, text=True, env=env)
    assert run.returncode == 7, run.stderr
    assert "fmi2ExitInitializationMode returned 3" in run.stderr
    assert "eps = -0.01 is invalid: allowed range > 0, finite" in run.stderr

    good = _c_host_command(c_host, fmu, tmp_path / "b", CONTROLLER_IN, ["Vin"])
    run = subprocess.run(good, input=feed + "nan 1200 0 0 0\n", capture_output=True, text=True, env=env)
    assert run.returncode == 9, run.stderr
    assert "fmi2DoStep failed at step 3: 3" in run.stderr and "input F_meas = nan is invalid" in run.stderr
    assert len(run.stdout.split()) == 3  # the rows before the failure were written


def test_an_fmu_moved_to_a_machine_without_its_build_python_uses_the_systems_libpython(built, c_host, tmp_path):
    import numpy as np_module

    from ehsfmu.fmi.pythonfmu_edition import compile_status_layer

    elsewhere = tmp_path / "build-machine"
    layer = compile_status_layer(tmp_path, libpython=str(elsewhere / "lib" / "libpython3.11.so.1.0"),
                                 python=str(elsewhere / "bin" / "python"))
    fmu = built / "fmus" / "HOSMCController.fmu"
    feed = "0 1200 0 0 0\n" * 20
    here = subprocess.run(_c_host_command(c_host, fmu, tmp_path / "here", CONTROLLER_IN, ["Vin", "xhat1"]),
                          input=feed, capture_output=True, text=True, env=_without_python_environment())
    assert here.returncode == 0, here.stderr
    command = _c_host_command(c_host, fmu, tmp_path / "moved", CONTROLLER_IN, ["Vin", "xhat1"])
    shutil.copy(layer, command[1])
    # the machine's libpython3.11 is found by its soname; numpy through PYTHONPATH, as Python documents
    env = dict(_without_python_environment(), LD_LIBRARY_PATH=sysconfig.get_config_var("LIBDIR"),
               PYTHONPATH=str(Path(np_module.__file__).resolve().parents[1]))
    moved = subprocess.run(command, input=feed, capture_output=True, text=True, env=env)
    assert moved.returncode == 0, moved.stderr
    assert moved.stdout == here.stdout and len(moved.stdout.split()) == 20


def test_a_c_host_is_told_when_the_python_runtime_cannot_be_found(built, c_host, tmp_path):
    fmu = built / "fmus" / "HOSMCController.fmu"
    command = _c_host_command(c_host, fmu, tmp_path / "fmu", CONTROLLER_IN, ["Vin"])
    env = dict(_without_python_environment(), EHSFMU_LIBPYTHON=str(tmp_path / "libpython-missing.so"))
    run = subprocess.run(command, input="0 0 0 0 0\n", capture_output=True, text=True, env=env)
    assert run.returncode == 4
    assert "libpython-missing.so cannot be loaded" in run.stderr and "set EHSFMU_LIBPYTHON" in run.stderr


# --- cross-check reference results -------------------------------------------------------

@pytest.mark.parametrize("name", FMU_SCRIPTS)
def test_fmpy_reproduces_the_cross_check_reference_of_every_fmu(built, name):
    from fmpy import simulate_fmu
    from fmpy.util import read_csv, validate_result

    folder = built / "fmus" / "cross-check" / name
    options = dict(line.split(", ") for line in (folder / f"{name}_ref.opt").read_text().splitlines())
    reference = read_csv(str(folder / f"{name}_ref.csv"))
    inputs = folder / f"{name}_in.csv"
    signals = read_csv(str(inputs)) if inputs.exists() else None
    assert (signals is None) == (name in ("ForceReference", "DisturbanceSource"))
    result = simulate_fmu(str(built / "fmus" / f"{name}.fmu"), start_time=float(options["StartTime"]),
                          stop_time=float(options["StopTime"]), output_interval=float(options["StepSize"]),
                          input=signals, output=list(reference.dtype.names[1:]))
    assert len(result) == len(reference)
    assert validate_result(result, reference) == 0
    for column in reference.dtype.names[1:]:
        scale = max(1.0, np.abs(reference[column]).max())
        assert np.abs(result[column] - reference[column]).max() <= 1e-9 * scale, column
